"""Photos (or corner lists) -> geometric calibration -> comparison with a truth -> result files.

Results under out_dir: geometric.json and camera.yml (calibrate.report) and camera.json (camsim schema, views
named after the image files' stems).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .camera_model import CameraModel
from .compare import Row, compare, format_table, projection_rms, truth_reprojection_rms
from .detect import detect_checkerboard
from .geometric import GeometricResult, calibrate_camera
from .images import load_gray
from .report import write_report


@dataclass
class CalibrationRun:
    """A finished calibration: the estimate, its comparison with the truth (if any) and what was skipped."""

    result: GeometricResult
    rows: list[Row] | None = None
    projection_rms_px: float | None = None
    truth_reprojection_rms_px: float | None = None   # detected corners against the truth's projection
    skipped: list[str] = field(default_factory=list)   # views without a detected board
    files: dict[str, Path] = field(default_factory=dict)

    def summary(self) -> str:
        r = self.result
        lines = []
        if self.rows is not None:
            lines += [format_table(self.rows), ""]
        else:
            units = {"fx": " [px]", "fy": " [px]", "cx": " [px]", "cy": " [px]"}
            lines += ["parameter  |      estimate |           std"]
            lines += [f"{(k + units.get(k, '')).ljust(10)} | {v:13.6g} | {r.std[k]:13.6g}" for k, v in r.values.items()]
            lines.append("")
        if self.projection_rms_px is not None:
            lines.append(f"projection RMS estimate vs truth over the image: {self.projection_rms_px:.4f} px")
        if self.truth_reprojection_rms_px is not None:
            lines.append(f"RMS distance of detected corners from the truth's projection: "
                         f"{self.truth_reprojection_rms_px:.4f} px")
        lines.append(f"RMS reprojection error: {r.rms_px:.4f} px over {len(r.names)} views")
        width = max(len(n) for n in r.names)
        lines += [f"  {n.ljust(width)}  {e:.4f} px{'  OUTLIER' if o else ''}"
                  for n, e, o in zip(r.names, r.per_view_rms_px, r.outliers)]
        if self.skipped:
            lines.append(f"no board found in: {', '.join(self.skipped)}")
        return "\n".join(lines)


def calibrate_images(paths: list[str | os.PathLike], pattern: tuple[int, int] = (9, 6), square_mm: float = 25.0,
                     out_dir: str | os.PathLike | None = None, truth_path: str | os.PathLike | None = None,
                     fix_aspect_ratio: bool = False, detector: str = "sb", progress: bool = True,
                     flags: int = 0, yaml: str = "both") -> CalibrationRun:
    """Load each image (calibrate.images.load_gray), detect the board (``detector`` "sb" or "classic"),
    calibrate from the images where it was found and compare with the camera.json at ``truth_path``; ``yaml``
    as in ``calibrate_detections``."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no images given")
    corners, image_size = [], None
    for p in tqdm(paths, desc="detecting board", unit="image", disable=None if progress else True):
        image = load_gray(p)
        size = (image.shape[1], image.shape[0])
        if image_size is not None and size != image_size:
            raise ValueError(f"{p}: image size {size[0]}x{size[1]} differs from the first image's "
                             f"{image_size[0]}x{image_size[1]}; one calibration needs one image size")
        image_size = size
        corners.append(detect_checkerboard(image, pattern, detector))
    return calibrate_detections(corners, image_size, pattern, square_mm, names=[p.stem for p in paths],
                                out_dir=out_dir, truth=truth_path, fix_aspect_ratio=fix_aspect_ratio, flags=flags,
                                yaml=yaml)


def calibrate_detections(corners_per_view: list[np.ndarray | None], image_size: tuple[int, int],
                         pattern: tuple[int, int] = (9, 6), square_mm: float = 25.0, names: list[str] | None = None,
                         out_dir: str | os.PathLike | None = None,
                         truth: CameraModel | str | os.PathLike | None = None, fix_aspect_ratio: bool = False,
                         flags: int = 0, yaml: str = "both") -> CalibrationRun:
    """Calibrate from corners found elsewhere ((nx * ny, 2) px in canonical order, None where no board was
    found); ``truth`` is a CameraModel or a camera.json path; ``yaml``: which YAML conventions of the estimate
    ``out_dir`` gets (report.write_report: "opencv", "ros" or "both")."""
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(len(corners_per_view))]
    if len(names) != len(corners_per_view):
        raise ValueError(f"{len(names)} names for {len(corners_per_view)} views")
    skipped = [n for n, c in zip(names, corners_per_view) if c is None]
    used = [(n, c) for n, c in zip(names, corners_per_view) if c is not None]
    if len(used) < 3:
        raise ValueError(f"a board was found in {len(used)} of {len(names)} views; calibration needs at least 3"
                         + (f" (not found in: {', '.join(skipped)})" if skipped else ""))
    result = calibrate_camera([c for _, c in used], image_size, pattern, square_mm * 1e-3, flags=flags,
                              fix_aspect_ratio=fix_aspect_ratio, names=[n for n, _ in used])
    run = CalibrationRun(result, skipped=skipped)
    if truth is not None:
        truth_model = truth if isinstance(truth, CameraModel) else CameraModel.read_json(truth)
        run.rows = compare(result, truth_model)
        run.projection_rms_px = projection_rms(result, truth_model)
        run.truth_reprojection_rms_px = truth_reprojection_rms(result, truth_model)
    if out_dir is not None:
        run.files = write_report(out_dir, result, run.rows, run.projection_rms_px, run.truth_reprojection_rms_px,
                                 yaml=yaml)
        run.files["camera.json"] = Path(out_dir) / "camera.json"
        result.to_camera_model().write_json(run.files["camera.json"])
    return run
