"""Photos (or corner lists) -> geometric calibration -> comparison with a truth -> result files.

Results under out_dir: geometric.json and camera.yml (calibrate.report), camera.json (camsim schema, views
named after the image files' stems) and the plots (calibrate.plots): residuals.png, uncertainty.png (the projection
uncertainty, calibrate.uncertainty) and, with a truth, error_vs_truth.png.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .camera_model import CameraModel
from .compare import Row, compare, comparison_note, format_table, projection_rms, truth_reprojection_rms
from .detect import detect_checkerboard
from . import models, plots, uncertainty as uncertainty_mod
from .geometric import INTRINSIC_NAMES, GeometricResult, calibrate_camera, calibrate_points
from .images import load_gray
from .report import write_report


@dataclass
class CalibrationRun:
    """A finished calibration: the estimate, its comparison with the truth (if any) and what was skipped."""

    result: GeometricResult
    rows: list[Row] | None = None
    note: str | None = None   # compare.comparison_note: why the coefficients were not compared
    projection_rms_px: float | None = None
    truth_reprojection_rms_px: float | None = None   # detected corners against the truth's projection
    skipped: list[str] = field(default_factory=list)   # views without a detected board
    files: dict[str, Path] = field(default_factory=dict)
    not_written: dict[str, str] = field(default_factory=dict)   # a file the format of which cannot hold the fit: why
    uncertainty: dict | None = None   # calibrate.uncertainty.summary (maps included)

    @property
    def warnings(self) -> list[str]:
        """The covariance's warnings (parameters the data cannot determine)."""
        return list(self.result.warnings)

    def summary(self) -> str:
        r = self.result
        lines = [_model_line(r), ""]
        if self.rows is not None:
            lines += [format_table(self.rows)] + ([self.note] if self.note else []) + [""]
        else:
            units = {"fx": " [px]", "fy": " [px]", "cx": " [px]", "cy": " [px]"}
            lines += ["parameter  |      estimate |           std"]
            lines += [f"{(k + units.get(k, '')).ljust(10)} | {v:13.6g} | {r.std[k]:13.6g}" for k, v in r.values.items()]
            lines.append("")
        lines += _std_lines(r)
        if self.uncertainty is not None:
            lines += _uncertainty_lines(self.uncertainty)
        if self.projection_rms_px is not None:
            lines.append(f"projection RMS estimate vs truth over the image (same camera-frame ray): "
                         f"{self.projection_rms_px:.4f} px")
        if self.truth_reprojection_rms_px is not None:
            lines.append(f"RMS distance of detected corners from the truth's projection: "
                         f"{self.truth_reprojection_rms_px:.4f} px")
        lines.append(f"RMS reprojection error: {r.rms_px:.4f} px over {len(r.names)} views")
        width = max(len(n) for n in r.names)
        lines += [f"  {n.ljust(width)}  {e:.4f} px{'  OUTLIER' if o else ''}"
                  for n, e, o in zip(r.names, r.per_view_rms_px, r.outliers)]
        if self.skipped:
            lines.append(f"no board found in: {', '.join(self.skipped)}")
        lines += [f"{name} not written: {why}" for name, why in self.not_written.items()]
        lines += [f"warning: {w}" for w in self.warnings]
        shown = [name for name in plots.PLOTS if name in self.files]
        if shown:
            lines.append("plots: " + ", ".join(f"{name} ({plots.PLOTS[name]})" for name in shown))
        return "\n".join(lines)


def _model_line(r: GeometricResult) -> str:
    text = f"distortion model: {r.model} ({r.model_spec.description})"
    if r.selection:
        chosen = [c for c in r.selection if c.get("chosen")]
        if r.selection_criterion == "bic":
            rest = ", ".join(f"{c['model']} {c['bic'] - chosen[0]['bic']:+.1f}" + ("" if c["usable"] else " (weak)")
                             for c in r.selection if not c.get("chosen"))
            text += f", chosen by calibration.model auto: least BIC among the models whose parameters the data " \
                    f"determine (BIC relative to it: {rest})"
        else:
            steps = ", ".join(f"{c['model']} {c['pinhole_shift_std']:.2f}" for c in r.selection
                              if "pinhole_shift_std" in c)
            weak = ", ".join(c["model"] for c in r.selection if not c["usable"])
            text += ", chosen by calibration.model auto_pinhole: the smallest model whose parameters the data " \
                    "determine and whose left-out terms move no pinhole parameter by 1 of its std (bound, in std, " \
                    f"of each step to the next model: {steps or 'none'}" + (f"; not determined: {weak}" if weak
                                                                             else "") + ")"
            if chosen[0]["model"] == "fisheye":
                text += "; the fisheye fit's BIC beats it"
    if r.omitted_terms_of:
        extra = [n for n in models.get(r.omitted_terms_of).free if n not in r.model_spec.free]
        wider = max(r.std[n] / r.std_own[n] for n in r.std_own if r.std_own[n] > 0)
        text += f"; its std includes what leaving out {r.omitted_terms_of}'s {', '.join(extra)} could do " \
                f"(up to {wider:.2f}x the fit's own)"
    if r.fixed:
        text += f"; held fixed (no std): {', '.join(r.fixed)}"
    cov = r.covariance
    if cov is not None:
        text += f"\ncovariance: {len(cov.names)} free parameters, condition number {cov.condition:.3g} " \
                f"(column-equilibrated), sigma {np.sqrt(cov.sigma2):.4f} px"
        if cov.correlated:
            text += "; correlations above 0.95: " + ", ".join(f"{a}-{b} {c:+.3f}" for a, b, c in cov.correlated)
    return text


def _std_lines(r: GeometricResult) -> list[str]:
    """The std of camsim's covariance next to OpenCV's stdDeviationsIntrinsics (for comparison only)."""
    if r.std_opencv is None:
        return []
    own = r.std
    cells = [f"{n} {own.get(n, float('nan')):.3g}/{o:.3g}" for n, o in zip(INTRINSIC_NAMES, r.std_opencv)
             if n not in r.fixed and n in own]
    return ["std, camsim's covariance / OpenCV's stdDeviationsIntrinsics: " + ", ".join(cells)]


def _uncertainty_lines(u: dict) -> list[str]:
    lines = []
    for key, label in (("working", f"at the working distance {u['working_distance_m']:.3g} m"),
                       ("infinity", "at infinity"), ("intrinsics_only", "intrinsics only (same camera-frame ray)")):
        p = u["predicted"][key]
        line = (f"projection uncertainty {label}: centre {p['centre_px']:.3f}, RMS {p['rms_px']:.3f}, worst "
                f"corner {p['worst_corner_px']:.3f} px")
        if key in u.get("actual", {}):
            a = u["actual"][key]
            line += (f"; actual error vs truth: centre {a['centre_px']:.3f}, RMS {a['rms_px']:.3f}, worst corner "
                     f"{a['worst_corner_px']:.3f} px; ratio of RMS {u['ratio'][key]:.2f}")
        lines.append(line)
    return lines


def calibrate_images(paths: list[str | os.PathLike], pattern: tuple[int, int] = (9, 6), square_mm: float = 25.0,
                     out_dir: str | os.PathLike | None = None,
                     truth: CameraModel | str | os.PathLike | None = None,
                     fix_aspect_ratio: bool = False, detector: str = "sb", progress: bool = True,
                     flags: int = 0, yaml: str = "both", model: str = "k1k2p1p2k3", fix=(),
                     plots_out: bool = False, camera_name: str = "camsim") -> CalibrationRun:
    """Load each image (calibrate.images.load_gray), detect the board (``detector`` "sb" or "classic"),
    calibrate from the images where it was found and compare with ``truth`` (a CameraModel, or a camera.json
    path); ``yaml``, ``model``, ``fix`` and ``plots_out`` as in ``calibrate_detections``."""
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
                                out_dir=out_dir, truth=truth, fix_aspect_ratio=fix_aspect_ratio, flags=flags,
                                yaml=yaml, model=model, fix=fix, plots_out=plots_out, camera_name=camera_name)


def calibrate_detections(corners_per_view: list[np.ndarray | None], image_size: tuple[int, int],
                         pattern: tuple[int, int] = (9, 6), square_mm: float = 25.0, names: list[str] | None = None,
                         out_dir: str | os.PathLike | None = None,
                         truth: CameraModel | str | os.PathLike | None = None, fix_aspect_ratio: bool = False,
                         flags: int = 0, yaml: str = "both", model: str = "k1k2p1p2k3", fix=(),
                         plots_out: bool = False, camera_name: str = "camsim") -> CalibrationRun:
    """Calibrate from corners found elsewhere ((nx * ny, 2) px in canonical order, None where no board was
    found); ``truth`` is a CameraModel or a camera.json path; ``yaml``: which YAML conventions of the estimate
    ``out_dir`` gets (report.write_report: "opencv", "ros" or "both"); ``model`` the distortion model
    (calibrate.models, or "auto") and ``fix`` the parameters held (geometric.calibrate_camera); ``plots_out``
    writes the PNG plots into ``out_dir``."""
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(len(corners_per_view))]
    if len(names) != len(corners_per_view):
        raise ValueError(f"{len(names)} names for {len(corners_per_view)} views")
    skipped = [n for n, c in zip(names, corners_per_view) if c is None]
    used = [(n, c) for n, c in zip(names, corners_per_view) if c is not None]
    if len(used) < 3:
        raise ValueError(f"a board was found in {len(used)} of {len(names)} views; calibration needs at least 3"
                         + (f" (not found in: {', '.join(skipped)})" if skipped else ""))
    result = calibrate_camera([c for _, c in used], image_size, pattern, square_mm * 1e-3, flags=flags,
                              fix_aspect_ratio=fix_aspect_ratio, names=[n for n, _ in used], model=model,
                              fix=fix)
    return _finish(CalibrationRun(result, skipped=skipped), truth, out_dir, yaml, plots_out, camera_name)


def calibrate_point_detections(detections: list, image_size: tuple[int, int], names: list[str] | None = None,
                               out_dir: str | os.PathLike | None = None,
                               truth: CameraModel | str | os.PathLike | None = None, fix_aspect_ratio: bool = False,
                               yaml: str = "both", model: str = "k1k2p1p2k3", fix=(), plots_out: bool = False,
                               min_points: int = 6, pattern: tuple[int, int] = (0, 0),
                               square_mm: float = 0.0, camera_name: str = "camsim") -> CalibrationRun:
    """calibrate_detections for boards seen in part (ChArUco, AprilGrid): per view a detection with
    ``object_points`` (N, 3) m and ``corners`` (N, 2) px (calibrate.boards.BoardDetection), or None; views with
    fewer than ``min_points`` corners are skipped. ``pattern``, ``square_mm`` describe the board in the files."""
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(len(detections))]
    if len(names) != len(detections):
        raise ValueError(f"{len(names)} names for {len(detections)} views")
    skipped = [n for n, d in zip(names, detections) if d is None or len(d.corners) < min_points]
    used = [(n, d) for n, d in zip(names, detections) if n not in skipped]
    if len(used) < 3:
        raise ValueError(f"{min_points} or more corners were found in {len(used)} of {len(names)} views; "
                         "calibration needs at least 3")
    result = calibrate_points([d.object_points for _, d in used], [d.corners for _, d in used], image_size,
                              fix_aspect_ratio=fix_aspect_ratio, names=[n for n, _ in used], model=model, fix=fix,
                              pattern=pattern, square_m=square_mm * 1e-3)
    return _finish(CalibrationRun(result, skipped=skipped), truth, out_dir, yaml, plots_out, camera_name)


def _finish(run: CalibrationRun, truth, out_dir, yaml: str, plots_out: bool,
            camera_name: str = "camsim") -> CalibrationRun:
    """The comparison with the truth, the uncertainty and the files of a calibration."""
    result = run.result
    truth_model = None
    if truth is not None:
        truth_model = truth if isinstance(truth, CameraModel) else CameraModel.read_json(truth)
        run.rows = compare(result, truth_model)
        run.note = comparison_note(result, truth_model)
        run.projection_rms_px = projection_rms(result, truth_model)
        run.truth_reprojection_rms_px = truth_reprojection_rms(result, truth_model)
    if not result.covariance.undetermined:
        run.uncertainty = uncertainty_mod.summary(result, truth_model)
    if out_dir is not None:
        figures = None if run.uncertainty is None else uncertainty_mod.figures_dict(run.uncertainty)
        run.files = write_report(out_dir, result, run.rows, run.projection_rms_px, run.truth_reprojection_rms_px,
                                 yaml=yaml, uncertainty=figures, camera_name=camera_name,
                                 not_written=run.not_written)
        if plots_out:
            out = Path(out_dir)
            run.files["residuals.png"] = plots.residuals_png(out / "residuals.png", result)
            if run.uncertainty is not None:
                run.files["uncertainty.png"] = plots.uncertainty_png(out / "uncertainty.png", result, run.uncertainty)
                if "actual_working" in run.uncertainty["maps"]:
                    run.files["error_vs_truth.png"] = plots.error_vs_truth_png(out / "error_vs_truth.png", result,
                                                                               run.uncertainty)
        run.files["camera.json"] = Path(out_dir) / "camera.json"
        result.to_camera_model().write_json(run.files["camera.json"])
    return run
