"""``camsim undistort IMAGES... --camera camera.json``: undistort (and rectify) images with a camera model.

The look-up table is built once for the camera and reused for every image (calibrate.mapping); each output keeps
its input's file type, size of the new camera, channels and bit depth (8/16-bit PNG and TIFF, 32-bit float
TIFF, 8-bit JPEG at quality 95) and is written atomically to OUT/<input name>. OUT/camera.json is the camera of
the undistorted images (K', no distortion, the same views), for measuring on them. ``--method forward`` splats the
source pixels instead (for comparison) and also writes OUT/holes/<stem>.png, 255 where no source pixel landed.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg")
PNG_COMPRESSION = 6  # fixed, so the bytes do not depend on OpenCV's default


def add_arguments(p: argparse.ArgumentParser) -> None:
    from camsim.calibrate.mapping import INTERPOLATION, METHODS

    p.add_argument("images", nargs="+", type=Path, help="PNG/TIFF/JPEG images taken with the camera")
    p.add_argument("--camera", type=Path, required=True, help="camera.json (truth or estimate) with K and dist")
    p.add_argument("--out", type=Path, default=Path("undistorted"), help="output folder (default ./undistorted)")
    p.add_argument("--interpolation", choices=tuple(INTERPOLATION), default="bilinear",
                   help="resampling of the backward mapping (default bilinear; forward splats to the nearest pixel)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--alpha", type=float, help="new camera matrix by cv2.getOptimalNewCameraMatrix: 0 crops to "
                                               "valid pixels, 1 keeps every source pixel (default: keep K)")
    g.add_argument("--new-camera", type=Path, help="JSON with the new camera: a 3x3 matrix, or an object with "
                                                   "'K' and optionally 'image_size' [W, H] (e.g. a camera.json)")
    p.add_argument("--method", choices=METHODS, default="backward",
                   help="backward: look-up table (default); forward: splat source pixels, report the holes")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def read_new_camera(path: Path, default_size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]]:
    """(K', output size) from a --new-camera JSON file."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"--new-camera {path}: cannot read JSON ({e})") from None
    size = default_size
    if isinstance(data, dict):
        if "K" not in data:
            raise ValueError(f"--new-camera {path}: needs a 3x3 matrix or an object with 'K'; keys: {sorted(data)}")
        if "image_size" in data:
            size = tuple(int(v) for v in data["image_size"])
        data = data["K"]
    K = np.asarray(data, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"--new-camera {path}: K must be a finite 3x3 matrix with fx, fy > 0; got {data}")
    if len(size) != 2 or min(size) <= 0:
        raise ValueError(f"--new-camera {path}: image_size must be [W, H] > 0; got {list(size)}")
    return K, size


def read_image(path: Path) -> np.ndarray:
    import cv2

    # imdecode instead of imread: imread fails silently on some non-ASCII paths.
    image = cv2.imdecode(np.fromfile(path, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"{path}: cannot be decoded as an image")
    if image.dtype not in (np.uint8, np.uint16, np.float32):
        raise ValueError(f"{path}: pixel type {image.dtype}; allowed: 8- or 16-bit integer, 32-bit float")
    return image


def write_image(path: Path, image: np.ndarray) -> None:
    import cv2

    from camsim.calibrate.camera_model import atomic_target

    suffix = path.suffix.lower()
    params = {".png": [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION],
              ".jpg": [cv2.IMWRITE_JPEG_QUALITY, 95], ".jpeg": [cv2.IMWRITE_JPEG_QUALITY, 95]}.get(suffix, [])
    ok, data = cv2.imencode(suffix, image, params)
    if not ok:
        raise ValueError(f"{path}: OpenCV cannot write a {image.dtype} image as {suffix}")
    with atomic_target(path) as tmp:
        tmp.write_bytes(data.tobytes())


def _check_inputs(images: list[Path], out: Path) -> list[Path]:
    outputs, seen = [], {}
    for path in images:
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file")
        if path.suffix.lower() not in SUFFIXES:
            raise ValueError(f"{path}: unsupported file type {path.suffix!r}; allowed: {' '.join(SUFFIXES)}")
        target = out / path.name
        if target.resolve() == path.resolve():
            raise ValueError(f"{path}: the output would overwrite the input; choose another --out")
        if path.name in seen:
            raise ValueError(f"{path} and {seen[path.name]} would both be written to {target}")
        seen[path.name] = path
        outputs.append(target)
    return outputs


def main(args) -> int:
    from tqdm import tqdm

    from camsim.calibrate import mapping
    from camsim.calibrate.camera_model import CameraModel

    model = CameraModel.read_json(args.camera)
    outputs = _check_inputs(list(args.images), args.out)
    K_new, size = model.K, tuple(model.image_size)
    if args.alpha is not None:
        if not 0.0 <= args.alpha <= 1.0:
            raise ValueError(f"--alpha must be in [0, 1]; got {args.alpha}")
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
    for path, target in tqdm(list(zip(args.images, outputs)), desc=f"undistort ({args.method})", unit="image",
                             disable=args.quiet, file=sys.stderr):
        image = read_image(path)
        try:
            if args.method == "backward":
                result = lut.apply(image, args.interpolation)
            else:
                fwd = lut.apply(image)
                result = fwd.image
                hole_fractions.append(fwd.hole_fraction)
                write_image(args.out / "holes" / f"{path.stem}.png", fwd.holes.astype(np.uint8) * 255)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        write_image(target, result)
    per_image_ms = 1e3 * (time.perf_counter() - t0) / len(outputs)
    dataclasses.replace(model, image_size=size, K=K_new, dist=np.zeros(5)).write_json(args.out / "camera.json")
    how = "look-up table" if args.method == "backward" else "forward map"
    print(f"{len(outputs)} image(s) -> {args.out}/ ({size[0]}x{size[1]} px, fx' = {K_new[0, 0]:.2f} px, "
          f"fy' = {K_new[1, 1]:.2f} px, c' = ({K_new[0, 2]:.2f}, {K_new[1, 2]:.2f}) px; "
          f"{how} built once in {1e3 * build_s:.1f} ms, {per_image_ms:.1f} ms per image)")
    if hole_fractions:
        print(f"forward mapping holes: {100 * np.mean(hole_fractions):.2f} % of the footprint "
              f"(masks in {args.out / 'holes'}/)")
    return 0
