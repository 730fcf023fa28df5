"""Result files of a geometric calibration.

- geometric.json: the estimate (``model``, its ``coefficients``; ``dist`` always the 5 Brown-Conrady ones) with
  camsim's own standard deviations (``std``; 0 for a parameter held fixed, listed in ``fixed``), OpenCV's for
  comparison only (``std_opencv``), the covariance's condition number, strong correlations and undetermined
  parameters (``covariance``), ``auto``'s model selection table, the projection uncertainty (``uncertainty``:
  calibrate.uncertainty), per-view errors and outlier flags, and, when a truth was given, the comparison rows
  (error and error/std per parameter) and the projection RMS.
- camera.yml: OpenCV FileStorage, the node names of OpenCV's calibration sample; distortion_coefficients are the
  fit's own (5, 8 for rational, 12 for thin_prism: what cv2's functions take).
- camera_ros.yaml: ROS camera_info YAML (camera_calibration_parsers' keys and order; exports.write_ros_yaml):
  plumb_bob, rational_polynomial (a rational fit's 8) or equidistant; not written for a thin-prism fit.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import exports
from .camera_model import write_json
from .compare import Row
from . import geometric
from .geometric import GeometricResult

# The YAML conventions of the estimate and their files: ``write_report(yaml=...)`` takes a key or "both".
YAML_FILES = {"opencv": "camera.yml", "ros": "camera_ros.yaml"}
YAML_CHOICES = (*YAML_FILES, "both")


def geometric_dict(result: GeometricResult, rows: list[Row] | None = None,
                   projection_rms_px: float | None = None, truth_reprojection_rms_px: float | None = None,
                   uncertainty: dict | None = None) -> dict:
    from .geometric import INTRINSIC_NAMES

    d = {
        "image_size": list(result.image_size),
        "pattern": list(result.pattern),
        "square_m": result.square_m,
        "flags": result.flags,
        "images": list(result.names),
        "K": result.K,
        "dist": result.dist,
        "estimate": result.values,
        "std": result.std,
        "model": result.model,
        "coefficients": result.coefficients,
        "coefficient_names": list(result.model_spec.coefficients),
        "fixed": list(result.fixed),
        "std_opencv": None if result.std_opencv is None else dict(zip(INTRINSIC_NAMES, result.std_opencv)),
        "covariance": None if result.covariance is None else result.covariance.to_dict(),
        "warnings": list(result.warnings),
        "rms_px": result.rms_px,
        "outliers": [n for n, o in zip(result.names, result.outliers) if o],
        "views": [
            {"name": n, "rms_px": e, "outlier": o, "rvec": r, "t": t, "std_rvec": sr, "std_t": st}
            for n, e, o, r, t, sr, st in zip(result.names, result.per_view_rms_px, result.outliers,
                                             result.rvecs, result.t, result.std_rvecs, result.std_t)
        ],
    }
    if result.selection is not None:
        d["model_selection"] = {"criterion": "BIC", "candidates": result.selection} \
            if result.selection_criterion == "bic" else {"criterion": "pinhole_shift",
                                                         "bound_std": geometric.SHIFT_BOUND,
                                                         "candidates": result.selection}
        # std (and the covariance) hold what the next model's terms could do (geometric.include_omitted_terms)
        d["model_selection"]["std_includes_omitted_terms_of"] = result.omitted_terms_of
        d["model_selection"]["std_own"] = result.std_own
    if result.dist_approximation_rms_px is not None:
        d["dist_approximation_rms_px"] = result.dist_approximation_rms_px
    if uncertainty is not None:
        d["uncertainty"] = uncertainty
    if rows is not None:
        d["comparison"] = [r.to_dict() for r in rows]
    if projection_rms_px is not None:
        d["projection_rms_px"] = projection_rms_px
    if truth_reprojection_rms_px is not None:
        d["truth_reprojection_rms_px"] = truth_reprojection_rms_px
    return d


def write_report(out_dir: str | os.PathLike, result: GeometricResult, rows: list[Row] | None = None,
                 projection_rms_px: float | None = None,
                 truth_reprojection_rms_px: float | None = None, yaml: str = "both",
                 uncertainty: dict | None = None, camera_name: str = "camsim",
                 not_written: dict | None = None) -> dict[str, Path]:
    """Write geometric.json and the estimate's YAML (``yaml``: "opencv" camera.yml, "ros" camera_ros.yaml, or
    "both") into ``out_dir``; return their paths by name. Both YAML files hold the fit's own coefficients
    (``GeometricResult.opencv_dist``: a rational fit's 8 as ROS's rational_polynomial), not camera.json's
    5-coefficient approximation; a file that cannot hold the fit is left out and ``not_written`` gets its name
    and why."""
    if yaml not in YAML_CHOICES:
        raise ValueError(f"yaml must be one of {', '.join(YAML_CHOICES)}; got {yaml!r}")
    out = Path(out_dir)
    paths = {"geometric.json": out / "geometric.json"}
    write_json(paths["geometric.json"], geometric_dict(result, rows, projection_rms_px, truth_reprojection_rms_px,
                                                             uncertainty))
    model = result.to_camera_model()
    dist = None if result.model_spec.fisheye else result.opencv_dist
    if yaml in ("opencv", "both"):
        paths["camera.yml"] = out / YAML_FILES["opencv"]
        model.write_opencv_yaml(paths["camera.yml"], dist=dist, extra={
            "flags": result.flags,
            "avg_reprojection_error": result.rms_px,
            "per_view_reprojection_errors": result.per_view_rms_px.reshape(-1, 1),
            "distortion_model": result.model,
            "model_coefficients": np.asarray(result.coefficients, dtype=np.float64).reshape(-1, 1),
        })
    if yaml in ("ros", "both"):
        try:
            exports.write_ros_yaml(out / YAML_FILES["ros"], model, camera_name, dist=dist)
            paths["camera_ros.yaml"] = out / YAML_FILES["ros"]
        except exports.Unrepresentable as exc:
            if not_written is not None:
                not_written[YAML_FILES["ros"]] = f"ROS camera_info: {exc}"
    return paths
