"""Writers for raw mosaics and developed images: 16-bit PNG, 8-bit sRGB PNG, float32 OpenEXR.

Encoders run with fixed settings and no timestamps, so the same input gives identical bytes. The writers write in
place: camsim's commands write into a staging folder that appears as a whole when they are done (camsim.outdir),
which is what keeps a failed or interrupted run from leaving half-written files.
"""

from pathlib import Path

import cv2
import numpy as np
import OpenEXR

# zlib level, strategy and row filter, fixed so the bytes do not depend on OpenCV's defaults. Huffman coding
# alone: noisy sensor images have no long repeats for LZ77 to find; the Average filter predicts a pixel from its
# left and upper neighbours. Against OpenCV's default (level 6, default strategy, adaptive filters), a 1.2 MP view:
# raw 24 vs 160 ms (1.55 vs 1.43 MB), sRGB 34 vs 420 ms (1.32 vs 1.52 MB), 16-bit gray 26 vs 170 ms (1.57 vs
# 1.61 MB).
PNG_COMPRESSION = 6
PNG_STRATEGY = cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY
PNG_FILTER = cv2.IMWRITE_PNG_FILTER_AVG
# RLE after OpenEXR's byte split and predictor: a 1.2 MP float32 render in 35 ms and 9.7 MB, against ZIP's
# 135 ms and 9.1 MB (uncompressed 14.8 MB); lossless, read by every OpenEXR reader.
EXR_COMPRESSION = OpenEXR.RLE_COMPRESSION


def _imwrite(path, image):
    if not cv2.imwrite(str(path), image, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION,
                                          cv2.IMWRITE_PNG_STRATEGY, PNG_STRATEGY, cv2.IMWRITE_PNG_FILTER, PNG_FILTER]):
        raise OSError(f"OpenCV could not write {path}")
    return Path(path)


def write_png16(path, mosaic_uint16):
    """Raw DN as they are (no scaling): a mosaic uint16 [H, W] (or [H, W, 1]) as a 16-bit greyscale PNG, a
    raw without mosaic (3-chip, stacked) uint16 [H, W, 3] in R, G, B order as a 16-bit colour PNG."""
    raw = np.asarray(mosaic_uint16)
    if raw.ndim == 3 and raw.shape[2] == 1:
        raw = raw[..., 0]
    if raw.dtype != np.uint16 or not (raw.ndim == 2 or (raw.ndim == 3 and raw.shape[2] == 3)):
        raise ValueError(f"write_png16: expected uint16 [H, W] or [H, W, 3], got {raw.dtype} {raw.shape}")
    image = raw if raw.ndim == 2 else cv2.cvtColor(raw, cv2.COLOR_RGB2BGR)
    return _imwrite(path, image)


def write_srgb_png(path, rgb8):
    """Encoded sRGB, uint8 [H, W, 3] in R, G, B order (or [H, W] grey), as an 8-bit PNG (OpenCV stores BGR)."""
    rgb8 = np.asarray(rgb8)
    if rgb8.dtype != np.uint8 or not (rgb8.ndim == 2 or (rgb8.ndim == 3 and rgb8.shape[2] == 3)):
        raise ValueError(f"write_srgb_png: expected uint8 [H, W, 3] or [H, W], got {rgb8.dtype} {rgb8.shape}")
    image = rgb8 if rgb8.ndim == 2 else cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR)
    return _imwrite(path, image)


def write_exr(path, image, channel_names=("R", "G", "B")):
    """Float32 scanline OpenEXR, RLE compression (lossless), one named channel per plane of [H, W, C] ([H, W]: one).

    OpenEXR 3.x API: OpenEXR.File(header, {name: [H, W] float32 array}).write(path).
    """
    image = np.asarray(image, dtype=np.float32)
    planes = image[..., None] if image.ndim == 2 else image
    if planes.ndim != 3 or planes.shape[2] != len(channel_names):
        raise ValueError(f"write_exr: image {image.shape} does not match channel names {tuple(channel_names)}")
    channels = {name: np.ascontiguousarray(planes[..., c]) for c, name in enumerate(channel_names)}
    header = {"compression": EXR_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))
    return Path(path)
