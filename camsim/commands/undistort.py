"""``camsim undistort IMAGES... --camera camera.json``: undistort (and rectify) images with a camera model
(``camsim.undistortion``); the outputs (OUT/<input name>, OUT/camera.json of the new camera, with ``--method
forward`` OUT/holes/) appear together."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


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


def main(args) -> int:
    from camsim.calibrate.camera_model import CameraModel

    from .. import outdir, undistortion

    model = CameraModel.read_json(args.camera)
    names = undistortion.check_inputs(list(args.images))
    inputs = [*args.images, args.camera] + ([args.new_camera] if args.new_camera else [])
    out = outdir.check(args.out, inputs)
    K_new, size = undistortion.new_camera(model, args.alpha, args.new_camera)
    lut, build_s = undistortion.build_map(model, K_new, size, args.method)
    with outdir.staged(out, "undistort", inputs) as staging:
        per_image_ms, holes = undistortion.undistort_all(staging, lut, args.images, names, args.method,
                                                         args.interpolation, not args.quiet)
        undistortion.write_camera(staging / "camera.json", model, K_new, size)
    print(undistortion.summary_text(out, len(names), K_new, size, args.method, build_s, per_image_ms, holes))
    return 0
