"""A run's board outputs beside the calibration core's: coded-board (ChArUco, AprilGrid) detection per view, the
detected and true corners of every view (calibration/corners.json, .csv), the camera in other tools' formats
(calibrate.exports: Kalibr camchain, COLMAP cameras.txt, mrcal .cameramodel; ROS camera_info is written by the
run already), for the truth and the estimate; and the calibration from a coded board's partial views
(``calibrate``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from camsim.calibrate import boards as board_detect
from camsim.calibrate import exports
from camsim.optics import projection
from camsim.optics.targets import target_points_world

CODED = ("charuco", "aprilgrid")


def coded_target(asm) -> dict | None:
    """The first corner target as a dict when it is a ChArUco or AprilGrid board (and calibration is on)."""
    t = asm.cfg.corner_target
    return t.model_dump() if t is not None and t.type in CODED and asm.cfg.calibration.enabled else None


def detect(asm, gray16: np.ndarray):
    """The coded board's detection in a view (calibrate.boards.BoardDetection or None)."""
    return board_detect.detect_board(gray16, coded_target(asm))


def _truth_uv(asm, target: dict) -> list[np.ndarray]:
    """Per view, the truth's projection of every board corner (NaN behind the camera)."""
    pts = target_points_world(target)
    lens, out = asm.lens, []
    for v in asm.views:
        uv, z = projection.project_lens(lens, v.R, v.t, pts)
        out.append(np.where((z > 0)[:, None], uv, np.nan))
    return out


def write(staging: Path, asm, outputs, calibration=None, grid=(8, 6)) -> list[str]:
    """Write the board outputs (module docstring) into the run's staging folder; returns summary lines."""
    cfg, lens = asm.cfg, asm.lens
    target = cfg.corner_target.model_dump() if cfg.corner_target is not None else None
    lines = []
    truth = asm.truth
    exports.write_camera_exports(staging / "truth", truth, cfg.name, skip=("camera_ros.yaml",))
    if target is None or not cfg.calibration.enabled:
        return lines
    names = [v.name for v in asm.views]
    if target["type"] in CODED:
        found = [None if o.detection is None else (o.detection.ids, o.detection.corners) for o in outputs]
    else:
        n = len(target_points_world(target))
        found = [None if o.corners is None else (np.arange(n), o.corners) for o in outputs]
    obj = target_points_world({**target, "position_m": (0, 0, 0), "rotation_deg": (0, 0, 0)})
    records = exports.corner_records(names, found, _truth_uv(asm, target), obj, tuple(lens.resolution), grid)
    exports.write_corners(staging / "calibration", records)
    lines.append(f"corners: {sum(f is not None for f in found)} of {len(found)} views with corners, coverage "
                 f"{100 * records['coverage']['fraction']:.0f} % of a {grid[0]}x{grid[1]} image grid "
                 "(calibration/corners.json, corners.csv)")
    if calibration is not None:  # the fit's own coefficients (a fisheye's are its camera.json model's)
        result = calibration.result
        done = exports.write_camera_exports(staging / "calibration", result.to_camera_model(), cfg.name,
                                            dist=None if result.model_spec.fisheye else result.opencv_dist,
                                            skip=("camera_ros.yaml",))
        lines += [f"{name} not written: {why}" for name, why in done["skipped"].items()]
    return lines


def calibrate(staging: Path, asm, outputs):
    """The calibration core (calibrate.pipeline.calibrate_point_detections: camsim's covariance, model choice,
    uncertainty, plots) on a coded board's partial views, compared with the assembly's truth (written as
    truth/camera.json; a fisheye's kannala_brandt coefficients included)."""
    from camsim.calibrate import pipeline

    cfg, lens = asm.cfg, asm.lens
    return pipeline.calibrate_point_detections(
        [o.detection for o in outputs], tuple(lens.resolution), names=[o.path.stem for o in outputs],
        out_dir=staging / "calibration", truth=asm.truth,
        fix_aspect_ratio=cfg.calibration.fix_aspect_ratio, model=cfg.calibration.model,
        fix=tuple(cfg.calibration.fix), plots_out=True, camera_name=cfg.name)

