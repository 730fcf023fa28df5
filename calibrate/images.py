"""Loading photos as single-channel images for target detection, and checking that the photos of a calibration
are distinct files.

Both paths keep the sensor's pixel grid: cv2's IMREAD_UNCHANGED ignores the EXIF orientation tag and rawpy is
told not to flip (user_flip=0), so calibrated intrinsics refer to the sensor as read out, not a rotated view.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import cv2
import numpy as np

RAW_SUFFIXES = (".dng", ".nef", ".cr2", ".cr3", ".arw", ".raf", ".orf", ".rw2", ".pef", ".srw")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff")
_ALLOWED = (f"allowed: 8- or 16-bit {' '.join(IMAGE_SUFFIXES)} images, or camera raw files "
            f"{' '.join(RAW_SUFFIXES)}")


def read_image(path: str | os.PathLike) -> np.ndarray:
    """An image file as stored (cv2.IMREAD_UNCHANGED: bit depth and channels kept), ValueError if it is empty or
    cannot be decoded."""
    data = np.fromfile(path, dtype=np.uint8)  # imdecode, not imread: imread fails silently on some non-ASCII paths
    if data.size == 0:
        raise ValueError(f"{path}: the file is empty")
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    if img is None or img.size == 0:
        raise ValueError(f"{path}: cannot be decoded as an image; {_ALLOWED}")
    return img


def load_gray(path: str | os.PathLike) -> np.ndarray:
    """Read an image as a 2-D gray array, uint8 or uint16 as stored (raw files give uint16, linear).

    Raw files are developed by LibRaw (rawpy) without auto-brightening, with a linear transfer (gamma 1, 1)
    at 16 bits; colour images become gray by the ITU-R BT.601 luma weights (cv2.cvtColor).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ValueError(f"{path}: no such file; {_ALLOWED}")
    if suffix in RAW_SUFFIXES:
        return _load_raw(path)
    if suffix not in IMAGE_SUFFIXES:
        raise ValueError(f"{path}: unsupported file type {suffix!r}; {_ALLOWED}")
    img = read_image(path)
    if img.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: pixel type {img.dtype} is not supported; {_ALLOWED}")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3:
        code = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}.get(img.shape[2])
        if code is None:
            raise ValueError(f"{path}: {img.shape[2]} channels; expected 1, 3 or 4")
        img = cv2.cvtColor(img, code)
    return img


def _load_raw(path: Path) -> np.ndarray:
    import rawpy  # only needed for raw files

    try:
        with rawpy.imread(str(path)) as raw:
            rgb = raw.postprocess(no_auto_bright=True, gamma=(1, 1), output_bps=16, user_flip=0)
    except (rawpy.LibRawError, OSError) as e:
        raise ValueError(f"{path}: cannot be read as a camera raw file ({e}); {_ALLOWED}") from e
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def check_images(paths: list[Path]) -> None:
    """ValueError for a missing file, a folder, an empty file, or the same image given twice (by path or by
    content): every view must be its own photo."""
    seen: dict[str, Path] = {}
    for path in paths:
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file")
        if not path.is_file():
            raise ValueError(f"{path}: not a file")
        if path.stat().st_size == 0:
            raise ValueError(f"{path}: the file is empty")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if digest in seen:
            same = "the same file" if seen[digest].resolve() == path.resolve() else "identical images"
            raise ValueError(f"{seen[digest]} and {path} are {same}; each view must be a different photo")
        seen[digest] = path
