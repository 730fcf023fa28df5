"""Exposure settings: exposure value, auto-exposure metering, clipping.

* Exposure value EV = log2(N^2 / t) (ISO 2720; N the f-number, t the exposure time in s). One stop is a factor
  sqrt(2) in N or 2 in t; sensor irradiance goes as 1/N^2 (camera equation, DESIGN.md) so the collected charge
  goes as t / N^2 = 2^-EV: equal EV, equal signal (reciprocity). ISO is analog gain after the charge is collected:
  it scales DN, not electrons.
* Auto exposure picks t for the given N so that a metering statistic of the expected signal charge lands at a
  target fraction of the full well. The charge is linear in t, mu = r t for the signal rate r (e-/s), so
  t = target full_well / M(r) for a statistic M that is homogeneous of degree 1:
  ``mean`` (average metering), ``percentile`` (highlight metering: the p-th percentile of the pixels),
  ``centre_weighted`` (Gaussian weights about the image centre, sigma a fraction of the image diagonal).
"""
from __future__ import annotations

import math

import numpy as np

METERING_TARGETS = {"mean": 0.18, "percentile": 0.9, "centre_weighted": 0.18}


def exposure_value(f_number, exposure_time_s):
    """EV = log2(N^2 / t)."""
    return np.log2(np.asarray(f_number, float) ** 2 / np.asarray(exposure_time_s, float))


def exposure_time_for_ev(ev, f_number):
    """t = N^2 / 2^EV."""
    return np.asarray(f_number, float) ** 2 / np.exp2(ev)


def _centre_weights(shape, sigma_fraction):
    h, w = shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    sigma = sigma_fraction * math.hypot(w, h)
    return np.exp(-(((x - 0.5 * (w - 1)) ** 2 + (y - 0.5 * (h - 1)) ** 2) / (2.0 * sigma * sigma)))


def metering_statistic(signal, method: str = "mean", percentile: float = 99.0, sigma_fraction: float = 0.25):
    """Metering statistic M of a signal image [H, W] (any linear unit): mean, p-th percentile or centre-weighted
    mean."""
    signal = np.asarray(signal, float)
    if method == "mean":
        return float(signal.mean())
    if method == "percentile":
        return float(np.percentile(signal, percentile))
    if method == "centre_weighted":
        weights = _centre_weights(signal.shape, sigma_fraction)
        return float((signal * weights).sum() / weights.sum())
    raise ValueError(f"auto_exposure.mode: must be one of {', '.join(METERING_TARGETS)}; got {method!r}")


def auto_exposure_time(signal_rate_e_per_s, full_well_e: float, method: str = "mean",
                       target_fraction: float | None = None, max_exposure_time_s: float | None = None, **kw) -> float:
    """Exposure time t = target full_well / M(r) for the signal rate r [H, W] in e-/s (clamped to the maximum)."""
    if method not in METERING_TARGETS:
        raise ValueError(f"auto_exposure.mode: must be one of {', '.join(METERING_TARGETS)}; got {method!r}")
    target = METERING_TARGETS[method] if target_fraction is None else target_fraction
    m = metering_statistic(signal_rate_e_per_s, method, **kw)
    if m <= 0:
        raise ValueError("auto exposure: the metered region receives no light")
    t = target * full_well_e / m
    return min(t, max_exposure_time_s) if max_exposure_time_s else t


def clipped_fraction(expected_e, full_well_e: float, gain_dn_per_e: float | None = None, black_level_dn: int = 0,
                     white_level_dn: int | None = None) -> float:
    """Fraction of pixels whose expected charge (signal + dark) reaches the full well, or whose expected DN
    reaches the ADC's white level."""
    expected_e = np.asarray(expected_e)
    clipped = expected_e >= full_well_e
    if gain_dn_per_e is not None and white_level_dn is not None:
        # DN >= white  <=>  e >= (white - black) / gain: one comparison, in the array's own precision
        clipped |= expected_e >= (white_level_dn - black_level_dn) / gain_dn_per_e
    return float(clipped.mean())
