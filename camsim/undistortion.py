"""The work of ``camsim undistort``: undistort (and rectify) images with a camera model.

The look-up table is built once for the camera and reused for every image (calibrate.mapping); each output keeps
its input's file type, size of the new camera, channels and bit depth (8/16-bit PNG and TIFF, 32-bit float
TIFF, 8-bit JPEG at quality 95) and is written to OUT/<input name>. OUT/camera.json is the camera of
the undistorted images (K', no distortion, the same views), for measuring on them. The outputs appear together
(``camsim.outdir``): an image that fails leaves no other behind. ``--method forward`` splats the
source pixels instead (for comparison) and also writes OUT/holes/<stem>.png, 255 where no source pixel landed.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from camsim.calibrate import jsonio

SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg")
PNG_COMPRESSION = 6  # fixed, so the bytes do not depend on OpenCV's default


def read_new_camera(path: Path, default_size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]]:
    """(K', output size) from a --new-camera JSON file: a 3x3 matrix, or an object with 'K' (and 'image_size')."""
    from camsim.calibrate.camera_model import CameraModel

    try:
        data = jsonio.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(f"--new-camera {path}: cannot read it ({e.strerror or e})") from None
    except (UnicodeDecodeError, ValueError) as e:
        raise ValueError(f"--new-camera {path}: not JSON ({str(e).splitlines()[0]})") from None
    if isinstance(data, dict):
        if "K" not in data:
            raise ValueError(f"--new-camera {path}: needs a 3x3 matrix or an object with 'K'")
        data, size = data["K"], data.get("image_size", default_size)
    else:
        size = default_size
    try:
        camera = CameraModel(size, data, np.zeros(5))
    except ValueError as e:
        raise ValueError(f"--new-camera {path}: {e}") from None
    return camera.K, camera.image_size


def read_image(path: Path) -> np.ndarray:
    from camsim.calibrate.images import read_image as decode

    image = decode(path)
    if image.dtype not in (np.uint8, np.uint16, np.float32):
        raise ValueError(f"{path}: pixel type {image.dtype}; allowed: 8- or 16-bit integer, 32-bit float")
    return image


def write_image(path: Path, image: np.ndarray) -> None:
    import cv2

    suffix = path.suffix.lower()
    params = {".png": [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION],
              ".jpg": [cv2.IMWRITE_JPEG_QUALITY, 95], ".jpeg": [cv2.IMWRITE_JPEG_QUALITY, 95]}.get(suffix, [])
    ok, data = cv2.imencode(suffix, image, params)
    if not ok:
        raise ValueError(f"{path}: OpenCV cannot write a {image.dtype} image as {suffix}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.tobytes())


def check_inputs(images: list[Path]) -> list[str]:
    """The output names (the inputs' file names), after refusing missing, unsupported and same-named inputs."""
    names, seen = [], {}
    for path in images:
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file")
        if path.suffix.lower() not in SUFFIXES:
            raise ValueError(f"{path}: unsupported file type {path.suffix!r}; allowed: {' '.join(SUFFIXES)}")
        if path.name.lower() in seen:
            raise ValueError(f"{path} and {seen[path.name.lower()]} would both be written as {path.name}")
        seen[path.name.lower()] = path
        names.append(path.name)
    return names


def new_camera(model, alpha: float | None, new_camera_path: Path | None):
    """(K', output size): the model's own, cv2.getOptimalNewCameraMatrix's at ``alpha``, or a --new-camera file's."""
    from camsim.calibrate import mapping

    K_new, size = model.K, tuple(model.image_size)
    if alpha is not None:
        K_new = mapping.new_camera_matrix(model, alpha)
    elif new_camera_path is not None:
        K_new, size = read_new_camera(new_camera_path, size)
    return K_new, size


def build_map(model, K_new, size, method: str):
    """(the look-up table (backward) or forward map, seconds it took to build)."""
    from camsim.calibrate import mapping

    t0 = time.perf_counter()
    lut = mapping.undistort_map(model, K_new, size) if method == "backward" else mapping.forward_map(model, K_new,
                                                                                                    size)
    return lut, time.perf_counter() - t0


def undistort_all(staging: Path, lut, images: list[Path], names: list[str], method: str, interpolation: str,
                  progress: bool) -> tuple[float, list[float]]:
    """Every image undistorted into ``staging`` (forward: with its holes); (ms per image, the forward map's hole
    fractions)."""
    from tqdm import tqdm

    hole_fractions = []
    t0 = time.perf_counter()
    for path, name in tqdm(list(zip(images, names)), desc=f"undistort ({method})", unit="image",
                           disable=None if progress else True, file=sys.stderr):
        image = read_image(path)
        try:
            if method == "backward":
                result = lut.apply(image, interpolation)
            else:
                fwd = lut.apply(image)
                result = fwd.image
                hole_fractions.append(fwd.hole_fraction)
                write_image(staging / "holes" / f"{Path(name).stem}.png", fwd.holes.astype(np.uint8) * 255)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        write_image(staging / name, result)
    return 1e3 * (time.perf_counter() - t0) / len(names), hole_fractions


def write_camera(path: Path, model, K_new, size) -> None:
    """camera.json of the undistorted images: K', no distortion, the same views."""
    dataclasses.replace(model, image_size=size, K=K_new, dist=np.zeros(5)).write_json(path)


def summary_text(out: Path, count: int, K_new, size, method: str, build_s: float, per_image_ms: float,
                 hole_fractions: list[float]) -> str:
    how = "look-up table" if method == "backward" else "forward map"
    text = (f"{count} image(s) -> {out}/ ({size[0]}x{size[1]} px, fx' = {K_new[0, 0]:.2f} px, "
            f"fy' = {K_new[1, 1]:.2f} px, c' = ({K_new[0, 2]:.2f}, {K_new[1, 2]:.2f}) px; "
            f"{how} built once in {1e3 * build_s:.1f} ms, {per_image_ms:.1f} ms per image)")
    if hole_fractions:
        text += (f"\nforward mapping holes: {100 * np.mean(hole_fractions):.2f} % of the footprint "
                 f"(masks in {out / 'holes'}/)")
    return text
