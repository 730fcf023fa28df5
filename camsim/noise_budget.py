"""Monte Carlo noise budget: the render's own variance must not pose as sensor noise.

A view is rendered as P = 2 independent passes (different sampler seeds) of spp / 2 samples each and averaged;
the per-pixel variance of the average is estimated from the passes,
    Var[B] ~ (B_1 - B_2)^2 / 4                    (P = 2: sample variance / P),
and expressed relative to the signal, r = Var[B] / B^2 per pixel. In electrons, a pixel of mean signal S has
render variance r S^2 and photon shot-noise variance S, so their ratio at mid-grey S_mid is
    rho = c S_mid,      S_mid = 0.18 x the full well [e-] (middle grey when white is near clipping),
with c the typical r: the median of r over the lit pixels divided by the median of chi^2_{P-1} / (P-1) (the
two-pass estimate of a variance is chi^2-distributed; 0.455 for P = 2). The median describes the flat regions
where noise is measured; pixels on edges (sub-pixel coverage noise) are reported separately as the
signal-weighted mean c_mean = sum Var[B] / sum B^2.
rho < alpha^2 (``render.noise_budget``, 0.1 by default) keeps render noise under sqrt(1 + alpha^2) - 1 of the
total noise standard deviation (4.9 % at 0.1). This is the check of a fixed ``render.spp``; ``spp: auto`` samples
each pixel against its own shot noise instead (``camsim.adaptive``).
Measured on the default checkerboard scene at 320x240 (2 views, benchmarks/sampler_noise.py), render.sampler
auto: 8 spp (two passes of 4, independent) gives rho = 4.7, 32 spp (two of 16, multijitter) 0.010 (0.20
including edge pixels); the stratified sampler, refused now for its bias, gave 0.52 and 0.011 (0.32).
"""
from __future__ import annotations

import numpy as np

TARGET_RATIO = 0.1  # alpha^2 of render.noise_budget: true
MID_GREY_FRACTION = 0.18
PASSES = 2


def relative_variance(passes) -> tuple[float, float]:
    """(c, c_mean) from [P, H, W, C] independent passes: the typical (median-based, unbiased for chi^2 scatter)
    relative variance of their mean, and sum Var / sum mean^2 over the lit pixels.

    Computed in float32 on values divided by their peak (relative quantities: no overflow, and a 1.2 MP view
    costs 0.1 s instead of the 0.4 s of float64 ``var``); the sums accumulate in float64."""
    from scipy import stats

    passes = np.asarray(passes, dtype=np.float32)
    n = passes.shape[0]
    mean = passes.mean(axis=0)
    peak = float(mean.max())
    lit = mean > 1e-6 * peak if peak > 0 else mean > 0
    if not np.any(lit):
        return 0.0, 0.0
    m = mean[lit] / np.float32(peak)
    dev_sq = sum(np.square(p[lit] / np.float32(peak) - m) for p in passes)  # (n - 1) x sample variance
    var_of_mean = dev_sq / np.float32((n - 1) * n)
    m_sq = np.square(m)
    typical = float(np.median(var_of_mean / m_sq) / (stats.chi2.median(n - 1) / (n - 1)))
    return typical, float(var_of_mean.sum(dtype=np.float64) / m_sq.sum(dtype=np.float64))


def shot_noise_ratio(c, mid_grey_e) -> float:
    """rho = c S_mid: render variance over photon shot-noise variance at mid-grey."""
    return float(c * mid_grey_e)


def render_with_budget(render_pass, spp, mid_grey_e):
    """Render ``PASSES`` passes of spp / PASSES samples (``render_pass(spp_per_pass, k)`` -> [H, W, C]); return
    (their mean, c, rho, rho from the signal-weighted mean c_mean)."""
    per_pass = max(1, spp // PASSES)
    passes = [render_pass(per_pass, k) for k in range(PASSES)]
    c, c_mean = relative_variance(passes)
    # PASSES = 2: the float32 sum halved is the exact mean rounded once, as a float64 mean cast to float32.
    mean = (passes[0] + passes[1]) * np.float32(0.5)
    return mean, c, shot_noise_ratio(c, mid_grey_e), shot_noise_ratio(c_mean, mid_grey_e)
