"""Radiometric characterisation by the photon-transfer method, EMVA Standard 1288 Release 4.0 (linear model).

Inputs are plain arrays (DN frames from a camera or from camsim) and the mean number of photons per pixel mu_p
of each exposure (from the lab's radiometry). No renderer is involved: this runs on real frames.

Temporal (section 6; a pair of frames A, B per exposure and a dark pair at the same exposure time):
    mu_y = (<A> + <B>) / 2,   sigma_y^2 = (<(A - B)^2> - (<A> - <B>)^2) / 2     (eqs. of sec. 6.1)
    saturation: the exposure of maximum sigma_y^2 (mu_p.sat);
    fits over 0 .. 70 % of mu_y.sat - mu_y.dark (least squares through the origin):
        sigma_y^2 - sigma_y.dark^2 = K (mu_y - mu_y.dark)         -> system gain K [DN/e-]
        mu_y - mu_y.dark = R mu_p                                  -> responsivity R [DN/photon], eta = R / K
    sigma_y.dark^2: at t -> 0, the intercept of a straight line through sigma_y.dark^2(t) (dark shot noise grows
    with t); sigma_d = sqrt(sigma_y.dark^2 - 1/12) / K [e-] (1/12 DN^2: uniform quantisation noise).
    mu_e.sat = eta mu_p.sat; SNR_max = sqrt(mu_e.sat); mu_p.min from SNR = 1 in the linear model,
    eta mu_p = sigma_d.tot^2 + eta mu_p under the square root: mu_e.min = 1/2 + sqrt(1/4 + sigma_d.tot^2)
    (sigma_d.tot = sigma_y.dark / K); DR = mu_p.sat / mu_p.min.
Dark current (section 7.3): mu_y.dark(t) = mu_y.dark(0) + K mu_I t -> mu_I = slope / K [e-/s]; also from the
    variance, sigma_y.dark^2(t) = sigma_y.dark^2(0) + K^2 mu_I t (valid without dark non-uniformity).
Spatial non-uniformity (section 8; L frames averaged at ~50 % saturation and L dark frames), image M rows x N
    columns, <y> the average image, sigma^2_stack the mean over pixels of the temporal variance of the stack:
    s_y^2 = var(<y>) - sigma^2_stack / L;
    s_y.cav^2 = 1/N sum_n (mu_y[n] - mu_y)^2 - sigma^2_stack / (L M)   (column means mu_y[n]);
    s_y.rav^2 = 1/M sum_m (mu_y[m] - mu_y)^2 - sigma^2_stack / (L N)   (row means mu_y[m]);
    s_y.col^2 = (MN - M) / (MN - M - N) s_y.cav^2 - N / (MN - M - N) (s_y^2 - s_y.rav^2)
    s_y.row^2 = (MN - N) / (MN - M - N) s_y.rav^2 - M / (MN - M - N) (s_y^2 - s_y.cav^2)
    s_y.pixel^2 = MN / (MN - M - N) (s_y^2 - s_y.cav^2 - s_y.rav^2)
    DSNU_1288 = s_y.dark / K [e-];  PRNU_1288 = sqrt(s_y.50^2 - s_y.dark^2) / (mu_y.50 - mu_y.dark) [%],
    each also for the row, column and pixel parts.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

QUANTISATION_VAR_DN2 = 1.0 / 12.0
FIT_FRACTION = 0.7


def temporal_stats(frame_a, frame_b):
    """(mu_y, sigma_y^2) of a frame pair [DN, DN^2], in float64."""
    a = np.asarray(frame_a, dtype=np.float64)
    b = np.asarray(frame_b, dtype=np.float64)
    mean_a, mean_b = a.mean(), b.mean()
    diff = a - b
    return 0.5 * (mean_a + mean_b), 0.5 * (np.mean(diff * diff) - (mean_a - mean_b) ** 2)


@dataclass
class SpatialStats:
    """Spatial variances of an averaged stack [DN^2] (section 8), and its mean mu_y [DN]."""

    mean: float
    total: float
    column: float
    row: float
    pixel: float


def spatial_stats(stack):
    """``stack`` [L, M, N] of frames at one exposure -> SpatialStats (temporal noise removed)."""
    stack = np.asarray(stack, dtype=np.float64)
    n_frames, m, n = stack.shape
    avg = stack.mean(axis=0)
    var_stack = stack.var(axis=0, ddof=1).mean()
    mu = avg.mean()
    s2 = avg.var(ddof=1) - var_stack / n_frames
    s2_cav = np.mean((avg.mean(axis=0) - mu) ** 2) - var_stack / (n_frames * m)
    s2_rav = np.mean((avg.mean(axis=1) - mu) ** 2) - var_stack / (n_frames * n)
    d = m * n - m - n
    col = (m * n - m) / d * s2_cav - n / d * (s2 - s2_rav)
    row = (m * n - n) / d * s2_rav - m / d * (s2 - s2_cav)
    pix = m * n / d * (s2 - s2_cav - s2_rav)
    return SpatialStats(float(mu), float(s2), float(col), float(row), float(pix))


def _slope_through_origin(x, y):
    return float(np.dot(x, y) / np.dot(x, x))


def _sqrt(v):
    return float(np.sqrt(v)) if v > 0 else float("nan")


@dataclass
class Emva1288Result:
    """Every figure of the characterisation (units in the names)."""

    K_dn_per_e: float
    responsivity_dn_per_photon: float
    eta: float
    sigma_y_dark_dn: float
    sigma_d_e: float
    mu_p_sat: float
    saturation_capacity_e: float
    snr_max: float
    snr_max_db: float
    mu_p_min: float
    mu_e_min: float
    dynamic_range: float
    dynamic_range_db: float
    dark_current_e_per_s: float
    dark_current_variance_e_per_s: float
    dsnu_e: float
    dsnu_row_e: float
    dsnu_column_e: float
    dsnu_pixel_e: float
    prnu_percent: float
    prnu_row_percent: float
    prnu_column_percent: float
    prnu_pixel_percent: float
    fit_points: int
    saturation_index: int

    def as_dict(self):
        return asdict(self)


@dataclass
class PhotonTransfer:
    """Per-exposure statistics: exposure time [s], mu_p [photons/pixel], mu_y, sigma_y^2, dark mean and
    variance [DN, DN^2], each an array over the exposures (sorted by mu_p)."""

    exposure_time_s: np.ndarray
    mu_p: np.ndarray
    mu_y: np.ndarray
    var_y: np.ndarray
    mu_y_dark: np.ndarray
    var_y_dark: np.ndarray


def photon_transfer(exposure_times_s, mu_p, bright_pairs, dark_pairs):
    """Statistics of the temporal series: ``bright_pairs`` / ``dark_pairs`` are (A, B) frames per exposure."""
    stats = np.array([temporal_stats(*p) for p in bright_pairs])
    dark = np.array([temporal_stats(*p) for p in dark_pairs])
    order = np.argsort(mu_p)
    return PhotonTransfer(np.asarray(exposure_times_s, float)[order], np.asarray(mu_p, float)[order],
                          stats[order, 0], stats[order, 1], dark[order, 0], dark[order, 1])


def saturation_index(var_y):
    """Index of the maximum temporal variance (the saturation point of section 6.5)."""
    return int(np.argmax(var_y))


def analyse(ptc: PhotonTransfer, bright_stack, dark_stack) -> Emva1288Result:
    """The EMVA 1288 figures from a photon-transfer series and the two spatial stacks (module docstring)."""
    i_sat = saturation_index(ptc.var_y)
    signal = ptc.mu_y - ptc.mu_y_dark
    fit = (signal <= FIT_FRACTION * signal[i_sat]) & (signal > 0)
    fit[i_sat:] = False
    k = _slope_through_origin(signal[fit], (ptc.var_y - ptc.var_y_dark)[fit])
    r = _slope_through_origin(ptc.mu_p[fit], signal[fit])
    eta = r / k
    times = ptc.exposure_time_s
    if np.unique(times).size > 2:
        var_slope, var_dark0 = np.polyfit(times, ptc.var_y_dark, 1)
        mean_slope = np.polyfit(times, ptc.mu_y_dark, 1)[0]
    else:
        var_slope, var_dark0, mean_slope = float("nan"), float(ptc.var_y_dark[0]), float("nan")
    sigma_y_dark = _sqrt(var_dark0)
    sigma_d = _sqrt(var_dark0 - QUANTISATION_VAR_DN2) / k
    mu_p_sat = float(ptc.mu_p[i_sat])
    mu_e_sat = eta * mu_p_sat
    mu_e_min = 0.5 + np.sqrt(0.25 + (sigma_y_dark / k) ** 2)
    mu_p_min = mu_e_min / eta
    bright, dark = spatial_stats(bright_stack), spatial_stats(dark_stack)
    contrast = bright.mean - dark.mean

    def prnu(part):
        return 100.0 * _sqrt(getattr(bright, part) - getattr(dark, part)) / contrast

    return Emva1288Result(
        K_dn_per_e=k, responsivity_dn_per_photon=r, eta=eta, sigma_y_dark_dn=sigma_y_dark, sigma_d_e=sigma_d,
        mu_p_sat=mu_p_sat, saturation_capacity_e=mu_e_sat, snr_max=float(np.sqrt(mu_e_sat)),
        snr_max_db=float(10 * np.log10(mu_e_sat)), mu_p_min=float(mu_p_min), mu_e_min=float(mu_e_min),
        dynamic_range=mu_p_sat / mu_p_min, dynamic_range_db=float(20 * np.log10(mu_p_sat / mu_p_min)),
        dark_current_e_per_s=float(mean_slope / k), dark_current_variance_e_per_s=float(var_slope / k**2),
        dsnu_e=_sqrt(dark.total) / k, dsnu_row_e=_sqrt(dark.row) / k, dsnu_column_e=_sqrt(dark.column) / k,
        dsnu_pixel_e=_sqrt(dark.pixel) / k, prnu_percent=prnu("total"), prnu_row_percent=prnu("row"),
        prnu_column_percent=prnu("column"), prnu_pixel_percent=prnu("pixel"), fit_points=int(fit.sum()),
        saturation_index=i_sat)


def snr_model(mu_p, eta, sigma_d_e, k_dn_per_e, dsnu_e=0.0, prnu_fraction=0.0):
    """SNR(mu_p) = eta mu_p / sqrt(sigma_d^2 + sigma_q^2 / K^2 + eta mu_p + DSNU^2 + PRNU^2 (eta mu_p)^2)
    (EMVA 1288 R4.0 eq. for the total SNR with spatial non-uniformity)."""
    mu_e = eta * np.asarray(mu_p, dtype=np.float64)
    return mu_e / np.sqrt(sigma_d_e**2 + QUANTISATION_VAR_DN2 / k_dn_per_e**2 + mu_e + dsnu_e**2
                          + (prnu_fraction * mu_e) ** 2)


def _save(fig, path):
    """The figure as a PNG put in place whole (``camsim.atomic``)."""
    from camsim import atomic

    atomic.write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))


def plot(ptc: PhotonTransfer, result: Emva1288Result, out_dir):
    """PTC, SNR versus photons with the model curve, mean signal versus photons with the fit (PNG files).
    Returns the paths written."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    signal = ptc.mu_y - ptc.mu_y_dark
    noise = ptc.var_y - ptc.var_y_dark
    fit_max = FIT_FRACTION * signal[result.saturation_index]
    paths = []

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(signal, noise, "o", ms=3, label="measured")
    x = np.linspace(0, fit_max, 50)
    ax.plot(x, result.K_dn_per_e * x, "-", label=f"fit K = {result.K_dn_per_e:.4f} DN/e-")
    ax.axvline(signal[result.saturation_index], color="grey", ls=":", label="saturation")
    ax.set(xlabel="mu_y - mu_y.dark [DN]", ylabel="sigma_y^2 - sigma_y.dark^2 [DN^2]",
           title="Photon transfer curve (EMVA 1288)")
    ax.legend()
    paths.append(out_dir / "photon_transfer.png")
    _save(fig, paths[-1])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ok = (ptc.var_y > 0) & (np.arange(ptc.mu_p.size) <= result.saturation_index)  # past saturation SNR is moot
    ax.loglog(ptc.mu_p[ok], signal[ok] / np.sqrt(ptc.var_y[ok]), "o", ms=3, label="measured (temporal)")
    mp = np.logspace(np.log10(max(result.mu_p_min / 2, 1e-3)), np.log10(result.mu_p_sat), 200)
    ax.loglog(mp, snr_model(mp, result.eta, result.sigma_d_e, result.K_dn_per_e), "-", label="model")
    ax.loglog(mp, np.sqrt(result.eta * mp), ":", label="ideal (shot noise only)")
    ax.axvline(result.mu_p_min, color="grey", ls="--", label="mu_p.min (SNR = 1)")
    ax.set(xlabel="mu_p [photons/pixel]", ylabel="SNR", title="SNR versus irradiation")
    ax.legend()
    paths.append(out_dir / "snr.png")
    _save(fig, paths[-1])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(ptc.mu_p, signal, "o", ms=3, label="measured")
    xp = np.linspace(0, fit_max / result.responsivity_dn_per_photon, 50)
    ax.plot(xp, result.responsivity_dn_per_photon * xp, "-",
            label=f"fit R = {result.responsivity_dn_per_photon:.4f} DN/photon (eta = {result.eta:.4f})")
    ax.set(xlabel="mu_p [photons/pixel]", ylabel="mu_y - mu_y.dark [DN]", title="Sensitivity (linear fit)")
    ax.legend()
    paths.append(out_dir / "sensitivity.png")
    _save(fig, paths[-1])
    plt.close(fig)
    return paths
