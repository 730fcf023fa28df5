"""Comparison of an estimated camera model with a ground truth (both in the camera.json schema).

Per parameter: error = estimate - truth and error / std, the error in units of the estimate's standard
deviation (|error/std| < 3 for a consistent estimate, if corner noise is the only error source). Per view:
rotation error = angle of R_est R_true^T, translation error = |t_est - t_true|, views matched by name.

Single-parameter errors can mislead: fx, cx and k1..k3 are correlated, and a 1 px error in fx can be offset
by distortion over most of the image. ``projection_rms`` compares what matters, where each model sends the
same rays over the whole image.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from .camera_model import CameraModel
from .geometric import INTRINSIC_NAMES, GeometricResult

UNITS = {"fx": "px", "fy": "px", "cx": "px", "cy": "px"}


@dataclass(frozen=True)
class Row:
    """One compared quantity. ``std`` and ``error_over_std`` are NaN where no std is known."""

    parameter: str
    truth: float
    estimate: float
    error: float
    std: float
    error_over_std: float
    unit: str

    def to_dict(self) -> dict:
        return asdict(self)


def compare(estimate: CameraModel | GeometricResult, truth: CameraModel) -> list[Row]:
    """Rows for fx, fy, cx, cy, then the distortion coefficients when the estimate's model is the truth's
    (``coefficients_comparable``): Brown-Conrady k1, k2, p1, p2, k3 (an estimate's ``dist``, its std; a rational
    or thin-prism one: also k4.. s4 against 0) or Kannala-Brandt k1..k4; none when the models differ (a
    Brown-Conrady estimate of a fisheye or the reverse: ``projection_rms`` compares them). Then the mean and max
    rotation (deg) and translation (mm) errors over the views whose names appear in both (none if no name
    matches). The std is the estimate's own (calibrate.covariance), NaN for a CameraModel estimate."""
    if isinstance(estimate, GeometricResult):
        std = estimate.std
        model = estimate.to_camera_model()
    else:
        std = {}
        model = estimate
    K_values = (model.K[0, 0], model.K[1, 1], model.K[0, 2], model.K[1, 2])
    K_truth = (truth.K[0, 0], truth.K[1, 1], truth.K[0, 2], truth.K[1, 2])
    rows = [_row(name, t, e, std.get(name, np.nan), UNITS[name])
            for name, t, e in zip(INTRINSIC_NAMES[:4], K_truth, K_values)]
    if coefficients_comparable(model, truth):
        rows += [_row(name, t, e, std.get(name, np.nan), "")
                 for name, t, e in zip(truth.coefficient_names, truth.dist, model.dist)]
        if isinstance(estimate, GeometricResult) and not model.fisheye:
            # The model's coefficients beyond k3 (rational, thin prism) against the truth's 0.
            rows += [_row(name, 0.0, value, estimate.std[name], "")
                     for name, value in list(estimate.values.items())[len(INTRINSIC_NAMES):]]

    truth_views = {v.name: v for v in truth.views}
    pairs = [(v, truth_views[v.name]) for v in model.views if v.name in truth_views]
    if pairs:
        rot_deg = np.array([np.degrees(np.linalg.norm(cv2.Rodrigues(e.R @ t.R.T)[0])) for e, t in pairs])
        trans_mm = np.array([np.linalg.norm(e.t - t.t) * 1e3 for e, t in pairs])
        for label, values, unit in (("rotation error", rot_deg, "deg"), ("translation error", trans_mm, "mm")):
            rows.append(_row(f"{label} mean ({len(pairs)} views)", 0.0, values.mean(), np.nan, unit))
            rows.append(_row(f"{label} max", 0.0, values.max(), np.nan, unit))
    return rows


def _row(name: str, truth: float, estimate: float, std: float, unit: str) -> Row:
    error = float(estimate - truth)
    z = error / std if np.isfinite(std) and std > 0 else np.nan
    return Row(name, float(truth), float(estimate), error, float(std), float(z), unit)


def coefficients_comparable(estimate: CameraModel | GeometricResult, truth: CameraModel) -> bool:
    """Whether the estimate's distortion coefficients mean what the truth's do (the same distortion_model)."""
    if isinstance(estimate, GeometricResult):
        estimate = estimate.to_camera_model()
    return estimate.distortion_model == truth.distortion_model


def comparison_note(estimate: CameraModel | GeometricResult, truth: CameraModel) -> str | None:
    """One line saying why ``compare`` has no coefficient rows, or None when it has them."""
    if coefficients_comparable(estimate, truth):
        return None
    model = estimate.to_camera_model() if isinstance(estimate, GeometricResult) else estimate
    return (f"distortion coefficients not comparable: the estimate is {model.distortion_model}, the truth "
            f"{truth.distortion_model}; K and the projection (same camera-frame ray) are compared")


def projection_rms(estimate: CameraModel | GeometricResult, truth: CameraModel, n_grid: int = 32) -> float:
    """RMS pixel distance between where ``estimate`` and ``truth`` image the same rays, over an n_grid x n_grid
    grid of pixels spanning the truth's image (corner pixels included), whatever the two distortion models.

    Each grid pixel is undistorted with the truth into a normalized ray (x, y, 1) (a fisheye truth's pixels whose
    ray is not in front of the lens plane, theta >= 90 degrees, are left out: no such ray); both models project
    it, so the result is exactly 0 for identical models whatever the undistortion's residual. No rotation is
    fitted between the two camera frames: a principal-point error that the calibration offset by tilting
    every pose counts here in full, so expect about the std of fx, cx, cy even for a consistent estimate.
    """
    w, h = truth.image_size
    u, v = np.meshgrid(np.linspace(0, w - 1, n_grid), np.linspace(0, h - 1, n_grid))
    xy = truth.unproject(np.stack([u.ravel(), v.ravel()], axis=1))
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    rays = np.c_[xy, np.ones(len(xy))]
    # a GeometricResult projects with the fitted model itself, whatever its coefficients
    uv_est = estimate.project_camera(rays)
    uv_true = truth.project_camera(rays)
    return float(np.sqrt(np.mean(np.sum((uv_est - uv_true) ** 2, axis=1))))


def truth_reprojection_rms(estimate: GeometricResult, truth: CameraModel) -> float | None:
    """RMS pixel distance between the detected corners and the truth's projection of the board corners (the
    truth's K, dist and pose of the same-named view), over the views found in both; None if none match. The
    board frame is the world frame, as in ``compare``. With a correct renderer and truth this is the corner
    noise alone, whatever the distortion; a model error (a missing distortion term) adds to it."""
    from .geometric import board_object_points

    truth_views = {v.name: k for k, v in enumerate(truth.views)}
    obj = board_object_points(estimate.pattern, estimate.square_m).astype(np.float64)
    objs = estimate.object_points or [obj] * len(estimate.names)
    residuals = [c - truth.project(o, truth_views[n]) for n, c, o in zip(estimate.names, estimate.corners, objs)
                 if n in truth_views]
    if not residuals:
        return None
    d = np.concatenate(residuals)
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=1))))


def format_table(rows: list[Row]) -> str:
    """Aligned plain-text table: parameter [unit] | truth | estimate | error | std | error/std."""
    header = ("parameter", "truth", "estimate", "error", "std", "error/std")
    cells = [header] + [(f"{r.parameter} [{r.unit}]" if r.unit else r.parameter,
                         _num(r.truth), _num(r.estimate), _num(r.error), _num(r.std), _num(r.error_over_std, 3))
                        for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(header))]
    lines = [" | ".join(c[0].ljust(widths[0]) if i == 0 else c[i].rjust(widths[i])
                        for i in range(len(header))) for c in cells]
    lines.insert(1, "-+-".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def _num(x: float, digits: int = 6) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}g}"
