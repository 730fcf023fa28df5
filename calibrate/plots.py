"""Plots of a geometric calibration (PNG, matplotlib's Agg canvas, no pyplot state; byte-identical for the same
data): residual vectors over the image, residual against radius, per-view RMS, the projection uncertainty map
and the actual projection error against a truth (calibrate.uncertainty)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import models

PLOTS = {"residuals.png": "residual vectors over the image, residual against radius, RMS per view",
         "uncertainty.png": "predicted projection uncertainty over the image",
         "error_vs_truth.png": "actual projection error against the truth, and its ratio to the prediction"}


def _save(fig, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", dpi=90, metadata={"Software": None})
    return path


def residuals_png(path: str | os.PathLike, result) -> Path:
    """Residual vectors (observed - projected) at each corner, magnified so the largest is 40 px long; |residual|
    against the distorted radius from the principal point, with the RMS in radius bins; RMS per view."""
    from matplotlib.figure import Figure

    obs = np.concatenate(result.corners)
    proj = np.concatenate([models.project(result.model_spec, result.K, result.coefficients, o, r, t)
                           for o, r, t in zip(result.object_points, result.rvecs, result.t)])
    res = obs - proj
    w, h = result.image_size
    fig = Figure(figsize=(14, 4.2))
    ax = fig.add_subplot(1, 3, 1)
    big = np.max(np.linalg.norm(res, axis=1)) if len(res) else 1.0
    scale = 40.0 / big if big > 0 else 1.0
    ax.quiver(obs[:, 0], obs[:, 1], res[:, 0] * scale, res[:, 1] * scale, angles="xy", scale_units="xy", scale=1,
              width=0.002, color="tab:blue")
    ax.set(xlim=(0, w - 1), ylim=(h - 1, 0), aspect="equal", xlabel="u (px)", ylabel="v (px)",
           title=f"Residuals x{scale:.0f} (largest {big:.3f} px)")
    ax = fig.add_subplot(1, 3, 2)
    radius = np.hypot(obs[:, 0] - result.K[0, 2], obs[:, 1] - result.K[1, 2])
    mag = np.linalg.norm(res, axis=1)
    ax.plot(radius, mag, ".", ms=2, color="0.6", label="corners")
    edges = np.linspace(0, radius.max() if len(radius) else 1.0, 11)
    which = np.clip(np.digitize(radius, edges) - 1, 0, 9)
    rms = [np.sqrt(np.mean(mag[which == k] ** 2)) if np.any(which == k) else np.nan for k in range(10)]
    ax.plot(0.5 * (edges[1:] + edges[:-1]), rms, "o-", color="tab:red", label="RMS in radius bins")
    ax.set(xlabel="radius from the principal point (px)", ylabel="|residual| (px)",
           title=f"Residual against radius (model {result.model})")
    ax.legend(loc="upper left")
    ax = fig.add_subplot(1, 3, 3)
    colours = ["tab:red" if o else "tab:blue" for o in result.outliers]
    ax.bar(range(len(result.names)), result.per_view_rms_px, color=colours)
    ax.set(xlabel="view", ylabel="RMS reprojection error (px)", title="RMS per view (red: outlier)")
    fig.tight_layout()
    return _save(fig, Path(path))


def _map(fig, ax, values, image_size, title, label, vmax=None, cmap="viridis"):
    w, h = image_size
    im = ax.imshow(values, extent=(0, w - 1, h - 1, 0), origin="upper", cmap=cmap, vmin=0, vmax=vmax,
                   interpolation="bilinear")
    ax.set(title=title, xlabel="u (px)", ylabel="v (px)")
    fig.colorbar(im, ax=ax, label=label, shrink=0.85)


def uncertainty_png(path: str | os.PathLike, result, summary: dict) -> Path:
    """sqrt(trace Sigma_q) over the image: at the working distance and at infinity (mean-frames, mrcal), and the
    intrinsics-only propagation; the detected corners overlaid."""
    from matplotlib.figure import Figure

    maps, d = summary["maps"], summary["working_distance_m"]
    fig = Figure(figsize=(15, 4.0))
    obs = np.concatenate(result.corners)
    for k, (key, title) in enumerate((("predicted_working", f"at the working distance {d:.3g} m"),
                                      ("predicted_infinity", "at infinity"),
                                      ("predicted_intrinsics_only", "intrinsics only, same camera ray"))):
        ax = fig.add_subplot(1, 3, k + 1)
        _map(fig, ax, maps[key], result.image_size, f"Predicted {title}", "RMS |dq| (px)")
        ax.plot(obs[:, 0], obs[:, 1], ",", color="w", alpha=0.5)
    fig.suptitle(f"Projection uncertainty (model {result.model}; white: the detected corners)")
    fig.tight_layout()
    return _save(fig, Path(path))


def error_vs_truth_png(path: str | os.PathLike, result, summary: dict) -> Path:
    """|q' - q| of the estimate against the truth at the working distance and at infinity, and their ratio to the
    predicted uncertainty at the working distance."""
    from matplotlib.figure import Figure

    maps, d = summary["maps"], summary["working_distance_m"]
    fig = Figure(figsize=(15, 4.0))
    top = max(float(np.nanmax(maps["actual_working"])), float(np.nanmax(maps["predicted_working"])))
    ax = fig.add_subplot(1, 3, 1)
    _map(fig, ax, maps["actual_working"], result.image_size, f"Actual error at {d:.3g} m", "px", top)
    ax = fig.add_subplot(1, 3, 2)
    _map(fig, ax, maps["actual_infinity"], result.image_size, "Actual error at infinity", "px")
    ax = fig.add_subplot(1, 3, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = maps["actual_working"] / maps["predicted_working"]
    _map(fig, ax, ratio, result.image_size, f"Actual / predicted at {d:.3g} m", "ratio", vmax=3.0, cmap="magma")
    fig.suptitle(f"Estimate against the truth (RMS ratio actual / predicted at {d:.3g} m: "
                 f"{summary['ratio'].get('working', float('nan')):.2f}, at infinity: "
                 f"{summary['ratio'].get('infinity', float('nan')):.2f})")
    fig.tight_layout()
    return _save(fig, Path(path))
