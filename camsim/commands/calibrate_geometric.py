"""``camsim calibrate [geometric] IMAGES... --board 9x6 --square-mm 25``: Zhang calibration of a camera from
photos of a checkerboard (JPEG/PNG/TIFF or camera raw), no renderer needed; with ``--truth camera.json`` the
estimate is compared with a known camera. ``--model`` picks the distortion model (default auto: least BIC among
the models the data determine; calibrate.models), ``--fix`` holds parameters. Writes geometric.json, camera.json,
with ``--plots`` the plots (residuals.png, uncertainty.png, with a truth error_vs_truth.png) and the YAML of
``--yaml`` (camera.yml, OpenCV FileStorage; camera_ros.yaml, ROS camera_info; default both) to ``--out``."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
from ..outdir import path_argument


def _board(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d{1,3})[xX](\d{1,3})", text)
    if not m or min(int(m.group(1)), int(m.group(2))) < 2:
        raise argparse.ArgumentTypeError(f"must be COLSxROWS of inner corners, 2..999 each, e.g. 9x6; got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _square(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and 0 < value <= 1e5):
        raise argparse.ArgumentTypeError(f"must be the square size in millimetres, > 0 and at most 1e5; got {text!r}")
    return value


MODEL_CHOICES = ("auto", "auto_pinhole", "k1k2", "k1k2p1p2", "k1k2p1p2k3", "rational", "thin_prism", "fisheye")
FIXABLE = ("cx", "cy", "k1", "k2", "k3", "k4", "k5", "k6", "p1", "p2", "s1", "s2", "s3", "s4")


def _fix(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in FIXABLE]
    if not names or bad or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of distinct names among "
                                         f"{', '.join(FIXABLE)}, e.g. k3 or p1,p2; got {text!r}")
    return names


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("images", nargs="+", type=Path, help="JPEG/PNG/TIFF or camera raw files, one view each")
    p.add_argument("--board", type=_board, default=(9, 6), help="inner corners COLSxROWS (default 9x6)")
    p.add_argument("--square-mm", type=_square, default=25.0, help="square size in mm (default 25)")
    p.add_argument("--out", type=path_argument, default=Path("calibration"),
                   help="output folder (default ./calibration; replaced only when it holds an earlier camsim output)")
    p.add_argument("--truth", type=Path, help="camera.json to compare the estimate with")
    p.add_argument("--fix-aspect-ratio", action="store_true", help="constrain fx/fy (OpenCV FIX_ASPECT_RATIO)")
    p.add_argument("--detector", choices=("sb", "classic"), default="sb")
    p.add_argument("--model", choices=MODEL_CHOICES, default="auto",
                   help="distortion model (default auto: least BIC among the models whose parameters the data "
                        "determine; auto_pinhole: keeping the terms whose omission could move fx, fy, cx, cy; "
                        "k1k2p1p2k3 is OpenCV's default 5 coefficients)")
    p.add_argument("--fix", type=_fix, default=(), help="parameters held fixed, comma-separated (e.g. k3, or p1,p2, "
                                                        "or cx,cy: at the image centre)")
    p.add_argument("--yaml", choices=("opencv", "ros", "both"), default="both",
                   help="YAML of the estimate: opencv (camera.yml, OpenCV FileStorage), ros (camera_ros.yaml, ROS "
                        "camera_info) or both (default)")
    p.add_argument("--plots", action="store_true",
                   help="also write residuals.png, uncertainty.png and, with --truth, error_vs_truth.png")
    p.add_argument("--quiet", action="store_true")


def main(args) -> int:
    from camsim.calibrate import images, pipeline
    from camsim.calibrate.camera_model import CameraModel

    from .. import outdir

    images.check_images(list(args.images))
    truth = None if args.truth is None else CameraModel.read_json(args.truth)
    inputs = list(args.images) + ([args.truth] if args.truth else [])
    out = outdir.check(args.out, inputs)
    with outdir.staged(out, "calibrate", inputs) as staging:
        result = pipeline.calibrate_images(args.images, pattern=args.board, square_mm=args.square_mm,
                                           out_dir=staging, truth=truth, fix_aspect_ratio=args.fix_aspect_ratio,
                                           detector=args.detector, progress=not args.quiet, yaml=args.yaml,
                                           model=args.model, fix=args.fix, plots_out=args.plots)
    from ..log import warn

    warn(result.warnings)
    print(result.summary())
    print(f"results written to {out}/")
    return 0
