"""Writers for raw mosaics and developed images: 16-bit PNG, 8-bit sRGB PNG, float32 OpenEXR (with header
attributes saying what the channels hold), and the ICC profiles the 16-bit TIFFs embed.

Encoders run with fixed settings and no timestamps, so the same input gives identical bytes. The writers write in
place: camsim's commands write into a staging folder that appears as a whole when they are done (camsim.outdir),
which is what keeps a failed or interrupted run from leaving half-written files.
"""

import hashlib
import struct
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
    """Encode with OpenCV, write with Python: a write that fails says why (errno; cv2.imwrite only says False)."""
    ok, data = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION,
                                            cv2.IMWRITE_PNG_STRATEGY, PNG_STRATEGY, cv2.IMWRITE_PNG_FILTER, PNG_FILTER])
    if not ok:
        raise ValueError(f"OpenCV could not encode {path} as PNG")
    Path(path).write_bytes(data.tobytes())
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


def write_exr(path, image, channel_names=("R", "G", "B"), attributes=None):
    """Float32 scanline OpenEXR, RLE compression (lossless), one named channel per plane of [H, W, C] ([H, W]: one).

    ``attributes``: extra header attributes {name: value} as the OpenEXR package types them (a str is a string
    attribute, a tuple of 8 floats under "chromaticities" the standard chromaticities). Without them the file
    says nothing about its channels (and holds no ``chromaticities``: readers then assume Rec. 709 primaries).
    OpenEXR 3.x API: OpenEXR.File(header, {name: [H, W] float32 array}).write(path).
    """
    image = np.asarray(image, dtype=np.float32)
    planes = image[..., None] if image.ndim == 2 else image
    if planes.ndim != 3 or planes.shape[2] != len(channel_names):
        raise ValueError(f"write_exr: image {image.shape} does not match channel names {tuple(channel_names)}")
    channels = {name: np.ascontiguousarray(planes[..., c]) for c, name in enumerate(channel_names)}
    header = {"compression": EXR_COMPRESSION, "type": OpenEXR.scanlineimage}
    clash = set(attributes or ()) & set(header)
    if clash:
        raise ValueError(f"write_exr: attributes {sorted(clash)} are set by the writer")
    header.update(attributes or {})
    OpenEXR.File(header, channels).write(str(path))
    return Path(path)


# What render/view_NNN.exr holds: the sensor's channel integrals (README "What a run does"), not colour, so the
# file carries no ``chromaticities``; the three string attributes say what it is instead. Its channels are named
# sensor_R, sensor_G, ...: channels named R, G, B (or Y) without chromaticities are Rec. 709 colour (luminance) to
# OpenEXR's readers, which group and display them as such.
CHANNEL_INTEGRAL_QUANTITY = ("sensor channel integrals B_c = integral of L(lambda) cos^4(theta) QE_c(lambda) "
                             "lambda / (h c) dlambda (L spectral radiance, QE_c the channel's quantum efficiency); "
                             "not colour")
CHANNEL_INTEGRAL_UNITS = "electrons s^-1 m^-2 sr^-1"


def channel_integral_attributes(channel_names):
    """Header attributes of a channel-integral EXR: quantity, units and the sensor's channel names (comma
    separated, in the order of its channels), all OpenEXR string attributes."""
    return {"quantity": CHANNEL_INTEGRAL_QUANTITY, "units": CHANNEL_INTEGRAL_UNITS,
            "sensorChannels": ",".join(channel_names)}


def channel_integral_names(channel_names) -> tuple[str, ...]:
    """The EXR channel of each sensor channel: sensor_R for R (not R, which readers take for Rec. 709 red)."""
    return tuple(f"sensor_{name}" for name in channel_names)


def write_channel_integrals(path, integrals, channel_names):
    """The rendered channel integrals B_c [H, W, C] (electrons s^-1 m^-2 sr^-1), one EXR channel per sensor
    channel (``channel_integral_names``), with ``channel_integral_attributes``."""
    return write_exr(path, integrals, channel_integral_names(channel_names),
                     attributes=channel_integral_attributes(channel_names))


def read_channel_integrals(path, channel_names) -> np.ndarray:
    """The channel integrals [H, W, C] float32 of ``write_channel_integrals``'s file, in ``channel_names``' order;
    ValueError naming the channels a file lacks."""
    channels = OpenEXR.File(str(path), separate_channels=True).channels()
    names = channel_integral_names(channel_names)
    missing = [n for n in names if n not in channels]
    if missing:
        raise ValueError(f"{path}: no channel {', '.join(missing)} (has {', '.join(sorted(channels))})")
    return np.stack([channels[n].pixels for n in names], axis=2).astype(np.float32)


def exr_chromaticities(colourspace):
    """The OpenEXR ``chromaticities`` attribute (red, green, blue, white xy) of a colour-science RGB colourspace:
    "ACES2065-1" (AP0, ACES white ~D60 (0.32168, 0.33767)) or "sRGB" (Rec. 709 primaries, D65)."""
    import colour

    space = colour.RGB_COLOURSPACES[colourspace]
    return tuple(float(v) for v in np.concatenate([np.ravel(space.primaries), np.ravel(space.whitepoint)]))


# ICC display profiles (ICC.1:2022, version 4.3: matrix/TRC), built here rather than by LittleCMS (Pillow's
# ImageCms.createProfile("sRGB")): LittleCMS stamps the creation time into the header, so a rerun would write a
# different TIFF, and it has no linear-sRGB profile. Colorants are sRGB's (IEC 61966-2-1: Rec. 709 primaries,
# D65) adapted to the PCS white D50 by Bradford, the adaptation recorded in ``chad`` (ICC.1 Annex E), as
# LittleCMS's sRGB has them; the tone curves are ``para`` functions (ICC.1 10.18).
ICC_D50 = (0.9642, 1.0, 0.8249)  # PCS illuminant, ICC.1 7.2.16
ICC_DATE = (2024, 1, 1, 0, 0, 0)  # fixed, so the bytes do not depend on when they were made
ICC_PROFILES = {  # encoding -> (description, grey description, para function type, its parameters)
    "srgb": ("sRGB IEC61966-2.1 (camsim)", "grey, sRGB tone curve (IEC 61966-2-1), D65 (camsim)", 3,
             (2.4, 1 / 1.055, 0.055 / 1.055, 1 / 12.92, 0.04045)),
    "linear": ("linear sRGB: Rec. 709 primaries, D65, gamma 1.0 (camsim)", "linear grey, D65, gamma 1.0 (camsim)", 0,
               (1.0,)),
}


def _s15f16(values):
    return b"".join(struct.pack(">i", int(round(float(v) * 65536))) for v in values)


def _mluc(text):
    utf16 = text.encode("utf-16-be")
    return b"mluc\0\0\0\0" + struct.pack(">II", 1, 12) + b"enUS" + struct.pack(">II", len(utf16), 28) + utf16


def icc_profile(encoding="srgb", grey=False):
    """ICC v4.3 display profile (bytes) of sRGB-encoded (``encoding`` "srgb") or linear ("linear") sRGB: an RGB
    matrix/TRC profile, or with ``grey`` a grey profile (kTRC) with the same tone curve and D65 white."""
    import colour

    description, grey_description, function, params = ICC_PROFILES[encoding]
    description = grey_description if grey else description
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    chad = colour.adaptation.matrix_chromatic_adaptation_VonKries(colour.xy_to_XYZ(srgb.whitepoint),
                                                                  np.array(ICC_D50), transform="Bradford")
    trc = b"para\0\0\0\0" + struct.pack(">HH", function, 0) + _s15f16(params)
    tags = [(b"desc", _mluc(description)), (b"cprt", _mluc("No copyright, use freely")),
            (b"wtpt", b"XYZ \0\0\0\0" + _s15f16(ICC_D50)), (b"chad", b"sf32\0\0\0\0" + _s15f16(chad.ravel()))]
    if grey:
        tags.append((b"kTRC", trc))
    else:
        # columns: R, G, B in PCS XYZ; the matrix from the primaries themselves (the same the EXRs' chromaticities
        # give), not IEC 61966-2-1's 4-decimal one
        colorants = chad @ colour.normalised_primary_matrix(srgb.primaries, srgb.whitepoint)
        tags += [(sig, b"XYZ \0\0\0\0" + _s15f16(colorants[:, c])) for c, sig in enumerate((b"rXYZ", b"gXYZ", b"bXYZ"))]
        tags += [(sig, trc) for sig in (b"rTRC", b"gTRC", b"bTRC")]
    offset, table, data, placed = 128 + 4 + 12 * len(tags), b"", b"", {}
    for sig, body in tags:
        if body not in placed:  # the three TRCs share one element (ICC.1 7.3.4)
            placed[body] = offset + len(data)
            data += body + b"\0" * (-len(body) % 4)
        table += sig + struct.pack(">II", placed[body], len(body))
    size = offset + len(data)
    header = (struct.pack(">I", size) + b"\0" * 4 + struct.pack(">I", 0x04300000) + b"mntr"
              + (b"GRAY" if grey else b"RGB ") + b"XYZ " + struct.pack(">6H", *ICC_DATE) + b"acsp"
              + b"\0" * 28 + _s15f16(ICC_D50) + b"\0" * 4)
    profile = bytearray(header + b"\0" * (128 - len(header)) + struct.pack(">I", len(tags)) + table + data)
    profile[84:100] = hashlib.md5(bytes(profile)).digest()  # profile ID (ICC.1 7.2.18): flags, intent, ID are 0
    return bytes(profile)
