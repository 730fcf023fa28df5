"""Monte Carlo coverage of a calibration's reported uncertainty: over independent noise realisations, how often
does each intrinsic lie within 1, 2, 3 reported sigma of the truth, and does the reported projection uncertainty
match the actual projection error?

For a consistent, unbiased estimate with Gaussian errors, z = (estimate - truth) / std is standard normal, so the
fractions |z| <= 1, 2, 3 are 68.27 / 95.45 / 99.73 %, and the empirical spread of the estimates over the trials
equals the reported std (ratio 1). The projection error |q' - q| at a pixel has E|q' - q|^2 = trace Sigma_q, so
over the trials sqrt(mean actual RMS^2) / sqrt(mean predicted RMS^2) should be 1 (calibrate.uncertainty).

The fractions of T trials are binomial: a fraction p has standard error sqrt(p (1 - p) / T). Pooled over the P
intrinsics the counts are not independent (fx and fy correlate at 0.97), so ``binomial_bounds`` takes T, not T P,
as the number of independent draws: conservative bounds.

This module is Mitsuba-free: it takes the per-trial calibrations (``trial_record``);
camsim.coverage_run makes them from rendered views.
"""
from __future__ import annotations

import numpy as np

from . import uncertainty

LEVELS = (1.0, 2.0, 3.0)
EXPECTED = {1.0: 0.682689492, 2.0: 0.954499736, 3.0: 0.997300204}   # P(|z| <= k) of a standard normal


def trial_record(result, truth) -> dict:
    """One trial: per free intrinsic (estimate, truth, std, z), and the predicted and actual projection RMS of
    each calibrate.uncertainty definition."""
    from .compare import compare

    rows = {r.parameter: r for r in compare(result, truth)}
    free = [n for n in result.covariance.intrinsic_names if n in rows]
    if "fy" in free and "fx" not in free and "fx" not in result.fixed:
        free = ["fx", *free]   # tied by the aspect ratio: its std is fy's times the ratio
    params = {n: {"estimate": rows[n].estimate, "truth": rows[n].truth, "std": rows[n].std,
                  "z": rows[n].error_over_std} for n in free}
    s = uncertainty.summary(result, truth, n_x=16)
    proj = {k: {"predicted_rms_px": s["predicted"][k]["rms_px"], "actual_rms_px": s["actual"][k]["rms_px"]}
            for k in s["actual"]}
    return {"model": result.model, "parameters": params, "projection": proj, "rms_px": result.rms_px}


def binomial_bounds(p: float, n: int, tail: float = 0.001) -> tuple[float, float]:
    """Fractions (low, high) outside which k / n falls with probability <= 2 ``tail`` for k ~ Binomial(n, p)."""
    from scipy.stats import binom

    return float(binom.ppf(tail, n, p) / n), float(binom.isf(tail, n, p) / n)


def aggregate(records: list[dict]) -> dict:
    """Per intrinsic and pooled: fractions within 1, 2, 3 sigma, mean z, empirical / predicted spread (std of the
    estimates over the RMS of the reported std); per projection definition: sqrt(mean actual^2) over
    sqrt(mean predicted^2)."""
    names = list(records[0]["parameters"])
    out = {"trials": len(records), "parameters": {}, "pooled": {}, "projection": {}}
    all_z = []
    for n in names:
        z = np.array([r["parameters"][n]["z"] for r in records if n in r["parameters"]], dtype=np.float64)
        est = np.array([r["parameters"][n]["estimate"] for r in records if n in r["parameters"]])
        std = np.array([r["parameters"][n]["std"] for r in records if n in r["parameters"]])
        truth = records[0]["parameters"][n]["truth"]
        all_z.append(z)
        out["parameters"][n] = {
            "truth": truth, "mean_estimate": float(est.mean()),
            "fractions": {f"{k:g}": float(np.mean(np.abs(z) <= k)) for k in LEVELS},
            "mean_z": float(z.mean()),
            "spread_ratio": float(est.std(ddof=1) / np.sqrt(np.mean(std ** 2))) if len(est) > 1 else float("nan"),
            "rms_z": float(np.sqrt(np.mean(z ** 2))),
        }
    z = np.concatenate(all_z)
    out["pooled"] = {"fractions": {f"{k:g}": float(np.mean(np.abs(z) <= k)) for k in LEVELS},
                     "expected": {f"{k:g}": EXPECTED[k] for k in LEVELS},
                     "bounds_99.8": {f"{k:g}": binomial_bounds(EXPECTED[k], len(records)) for k in LEVELS},
                     "rms_z": float(np.sqrt(np.mean(z ** 2))), "n_values": int(z.size)}
    for key in records[0]["projection"]:
        pred = np.array([r["projection"][key]["predicted_rms_px"] for r in records])
        act = np.array([r["projection"][key]["actual_rms_px"] for r in records])
        out["projection"][key] = {"predicted_rms_px": float(np.sqrt(np.mean(pred ** 2))),
                                  "actual_rms_px": float(np.sqrt(np.mean(act ** 2))),
                                  "ratio": float(np.sqrt(np.mean(act ** 2) / np.mean(pred ** 2))),
                                  "ratio_min": float(np.min(act / pred)), "ratio_max": float(np.max(act / pred))}
    return out


def format_table(agg: dict) -> str:
    """Plain-text coverage table: per intrinsic the fractions, mean z and spread ratio; pooled; projection."""
    lines = [f"coverage over {agg['trials']} trials (fractions of |estimate - truth| <= k reported sigma; "
             "expected 68.3 / 95.4 / 99.7 %)",
             f"{'parameter':<10} | {'<=1 sigma':>9} | {'<=2 sigma':>9} | {'<=3 sigma':>9} | {'mean z':>7} | "
             f"{'rms z':>6} | {'spread ratio':>12}"]
    for n, p in agg["parameters"].items():
        f = p["fractions"]
        lines.append(f"{n:<10} | {100 * f['1']:8.1f}% | {100 * f['2']:8.1f}% | {100 * f['3']:8.1f}% | "
                     f"{p['mean_z']:7.2f} | {p['rms_z']:6.2f} | {p['spread_ratio']:12.2f}")
    f, b = agg["pooled"]["fractions"], agg["pooled"]["bounds_99.8"]
    lines.append(f"{'pooled':<10} | {100 * f['1']:8.1f}% | {100 * f['2']:8.1f}% | {100 * f['3']:8.1f}% | "
                 f"{'':>7} | {agg['pooled']['rms_z']:6.2f} |")
    lines.append("binomial 99.8 % bounds for this many trials: " + ", ".join(
        f"{k} sigma {100 * lo:.1f}-{100 * hi:.1f} %" for k, (lo, hi) in b.items()))
    lines.append("projection error over the image, sqrt(mean over trials of RMS^2): predicted vs actual")
    for key, p in agg["projection"].items():
        lines.append(f"  {key:<16} predicted {p['predicted_rms_px']:.4f} px, actual {p['actual_rms_px']:.4f} px, "
                     f"ratio {p['ratio']:.2f} (single trials {p['ratio_min']:.2f}-{p['ratio_max']:.2f})")
    return "\n".join(lines)
