"""``camsim undistort IMAGES... --camera camera.json``: undistort (and rectify) images with a camera model.

The look-up table is built once for the camera and reused for every image (calibrate.mapping); each output keeps
its input's file type, size of the new camera, channels and bit depth (8/16-bit PNG and TIFF, 32-bit float
TIFF, 8-bit JPEG at quality 95) and is written to OUT/<input name>. OUT/camera.json is the camera of
the undistorted images (K', no distortion, the same views), for measuring on them. The outputs appear together
(``camsim.outdir``): an image that fails leaves no other behind. ``--method forward`` splats the
source pixels instead (for comparison) and also writes OUT/holes/<stem>.png, 255 where no source pixel landed.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from camsim.calibrate import jsonio

from ..outdir import path_argument

SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg")
PNG_COMPRESSION = 6  # fixed, so the bytes do not depend on OpenCV's default


def add_arguments(p: argparse.ArgumentParser) -> None:
    from camsim.calibrate.mapping import INTERPOLATION, METHODS

    p.add_argument("images", nargs="+", type=Path, help="PNG/TIFF/JPEG images taken with the camera")
    p.add_argument("--camera", type=Path, required=True, help="camera.json (truth or estimate) with K and dist")
    p.add_argument("--out", type=path_argument, default=Path("undistorted"),
                   help="output folder (default ./undistorted; replaced only when it holds an earlier camsim output)")
    p.add_argument("--interpolation", choices=tuple(INTERPOLATION), default="bilinear",
                   help="resampling of the backward mapping (default bilinear; forward splats to the nearest pixel)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--alpha", type=_alpha, help="new camera matrix by cv2.getOptimalNewCameraMatrix: 0 crops to "
                                               "valid pixels, 1 keeps every source pixel (default: keep K)")
    g.add_argument("--new-camera", type=Path, help="JSON with the new camera: a 3x3 matrix, or an object with "
                                                   "'K' and optionally 'image_size' [W, H] (e.g. a camera.json)")
    p.add_argument("--method", choices=METHODS, default="backward",
                   help="backward: look-up table (default); forward: splat source pixels, report the holes")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _alpha(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1]; got {text!r}")
    return value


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


def _check_inputs(images: list[Path]) -> list[str]:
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


def main(args) -> int:
    from tqdm import tqdm

    from camsim.calibrate import mapping
    from camsim.calibrate.camera_model import CameraModel

    from .. import outdir

    model = CameraModel.read_json(args.camera)
    names = _check_inputs(list(args.images))
    inputs = [*args.images, args.camera] + ([args.new_camera] if args.new_camera else [])
    out = outdir.check(args.out, inputs)
    K_new, size = model.K, tuple(model.image_size)
    if args.alpha is not None:
        K_new = mapping.new_camera_matrix(model, args.alpha)
    elif args.new_camera is not None:
        K_new, size = read_new_camera(args.new_camera, size)
    t0 = time.perf_counter()
    if args.method == "backward":
        lut = mapping.undistort_map(model, K_new, size)
    else:
        lut = mapping.forward_map(model, K_new, size)
    build_s = time.perf_counter() - t0
    hole_fractions = []
    t0 = time.perf_counter()
    with outdir.staged(out, "undistort", inputs) as staging:
        for path, name in tqdm(list(zip(args.images, names)), desc=f"undistort ({args.method})", unit="image",
                               disable=True if args.quiet else None, file=sys.stderr):
            image = read_image(path)
            try:
                if args.method == "backward":
                    result = lut.apply(image, args.interpolation)
                else:
                    fwd = lut.apply(image)
                    result = fwd.image
                    hole_fractions.append(fwd.hole_fraction)
                    write_image(staging / "holes" / f"{Path(name).stem}.png", fwd.holes.astype(np.uint8) * 255)
            except ValueError as e:
                raise ValueError(f"{path}: {e}") from None
            write_image(staging / name, result)
        per_image_ms = 1e3 * (time.perf_counter() - t0) / len(names)
        dataclasses.replace(model, image_size=size, K=K_new, dist=np.zeros(5)).write_json(staging / "camera.json")
    how = "look-up table" if args.method == "backward" else "forward map"
    print(f"{len(names)} image(s) -> {out}/ ({size[0]}x{size[1]} px, fx' = {K_new[0, 0]:.2f} px, "
          f"fy' = {K_new[1, 1]:.2f} px, c' = ({K_new[0, 2]:.2f}, {K_new[1, 2]:.2f}) px; "
          f"{how} built once in {1e3 * build_s:.1f} ms, {per_image_ms:.1f} ms per image)")
    if hole_fractions:
        print(f"forward mapping holes: {100 * np.mean(hole_fractions):.2f} % of the footprint "
              f"(masks in {out / 'holes'}/)")
    return 0
