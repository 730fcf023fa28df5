"""The full noise and readout chain of a pixel, in physical order, fused and chunked for speed.

For a pixel with mean signal mu_e [e-] (photo-electrons the scene sends, after the CFA), in order:

1. PRNU (photo-response non-uniformity, a gain map fixed per sensor and seed):
   mu'_e = mu_e g,  g = 1 + s_p N_pix + s_r N_row + s_c N_col  (N standard normal: one value per pixel,
   per row, per column; EMVA 1288 Release 4.0 section 8 splits the non-uniformity the same way), g >= 0.
2. Dark current with its temperature dependence, doubling every T_d kelvin (EMVA 1288 R4.0 section 7.3):
   I_d(T) = I_ref 2^((T - T_ref) / T_d) [e-/s],  mu_d = I_d(T) t [e-]; hot pixels (a fraction f_hot of
   the pixels, fixed per sensor) carry a dark current k_hot times larger.
3. Exact shot noise of signal and dark together: n_e ~ Poisson(mu'_e + mu_d) (a sum of independent Poisson
   variables is Poisson; ``numpy.random.Generator.poisson`` is exact at every mean, no Gaussian approximation).
   numpy draws means below about 9.2e18 only; a mean above SATURATING_MEAN_E = 2^60 (1.15e18 e-) is drawn at
   2^60, which changes nothing after step 4: P(Poisson(2^60) < N_fw) = 0 in float64 for any full well below
   1e17 e- (the config allows 1e8), so such a pixel is full (the light of a sun in the lens, hours of exposure).
4. Full-well saturation: n_e <- min(n_e, N_fw) (the photodiode holds no more charge).
5. Readout, referred to the input in electrons: n <- n_e + o + r_row + r, with
   o the DSNU offset map (fixed per sensor and seed, o = d_p N_pix + d_r N_row + d_c N_col [e-]),
   r_row ~ N(0, sigma_row^2) temporal row noise (one draw per row per frame, shared by the row), and
   r read noise, Gaussian N(0, sigma_r^2) or Tukey lambda (Wei et al., "A Physics-based Noise Formation Model
   for Extreme Low-light Raw Denoising", CVPR 2020): r = sigma_r Q_lambda(U) / sd(lambda),
   Q_lambda(u) = (u^lambda - (1 - u)^lambda) / lambda (lambda = 0: log(u / (1 - u))), U ~ U(0, 1), scaled so
   sigma_r stays the standard deviation (lambda > -1/2, where the variance exists).
6. Analog gain and ADC: DN = clip(rint(K n) + b, 0, 2^bits - 1), K = K_base ISO / ISO_base [DN/e-]
   (``sensor.adc``): ADC clipping at the top code is a separate limit from the full well. With
   ``quantise=False`` (analysis only) DN = clip(K n + b, 0, 2^bits - 1) as float32, without the rounding and
   its 1/12 DN^2 of noise.

Every component has a switch (``NoiseModel`` fields; a source switched off adds its mean, not its noise).
Random streams: fixed-pattern maps come from ``SeedSequence([fpn_seed, FPN_STREAM])`` alone, so they are the
same for every frame of one sensor; the frame's generator is spawned into shot / read / row streams, each split
into row chunks of a fixed height (independent of the thread count), so results are bit-identical however many
threads run.
"""
from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy import special

FPN_STREAM = 0x46504E  # "FPN": the fixed-pattern stream key under the sensor's seed
CHUNK_ROWS = 16
SATURATING_MEAN_E = float(2 ** 60)  # step 3: a mean this high saturates any full well; numpy's limit is ~9.2e18
READ_NOISE_DISTRIBUTIONS = ("gaussian", "tukey_lambda")


@dataclass(frozen=True)
class NoiseModel:
    """Parameters of the noise components beyond shot noise, dark mean, full well and Gaussian read noise
    (those stay on ``SensorModel``). Defaults switch every extra component off, which reproduces the plain
    EMVA 1288 model."""

    temperature_c: float = 25.0  # sensor temperature [deg C]
    dark_reference_temperature_c: float = 25.0  # temperature at which dark_current_e_per_s is given [deg C]
    dark_doubling_k: float = 7.0  # dark current doubles every this many kelvin [K]
    prnu_pixel: float = 0.0  # PRNU standard deviations, fractions of the signal [1]
    prnu_row: float = 0.0
    prnu_column: float = 0.0
    dsnu_pixel_e: float = 0.0  # DSNU offset standard deviations [e-]
    dsnu_row_e: float = 0.0
    dsnu_column_e: float = 0.0
    row_noise_e: float = 0.0  # temporal row noise standard deviation [e-]
    read_noise_distribution: str = "gaussian"  # or "tukey_lambda"
    tukey_lambda: float = 0.0  # Tukey lambda shape (> -0.5); 0 is the logistic distribution
    hot_pixel_fraction: float = 0.0  # fraction of hot pixels [1]
    hot_pixel_dark_factor: float = 50.0  # their dark current / the others' [1]
    quantise: bool = True  # False: float32 DN without rounding (for analysis; raw files need True)
    fpn_seed: int = 0  # the sensor instance: fixed-pattern maps depend on this seed only

    def __post_init__(self):
        if self.read_noise_distribution not in READ_NOISE_DISTRIBUTIONS:
            raise ValueError(f"read_noise_distribution: {self.read_noise_distribution!r}; allowed: "
                             f"{list(READ_NOISE_DISTRIBUTIONS)}")
        if self.tukey_lambda <= -0.5:
            raise ValueError(f"tukey_lambda: {self.tukey_lambda} must exceed -0.5 (finite variance)")
        if self.dark_doubling_k <= 0:
            raise ValueError(f"dark_doubling_k: {self.dark_doubling_k} must be > 0")
        if not 0 <= self.hot_pixel_fraction <= 1:
            raise ValueError(f"hot_pixel_fraction: {self.hot_pixel_fraction} not in [0, 1]")

    @property
    def has_prnu(self):
        return bool(self.prnu_pixel or self.prnu_row or self.prnu_column)

    @property
    def has_dsnu(self):
        return bool(self.dsnu_pixel_e or self.dsnu_row_e or self.dsnu_column_e)


def dark_current_at(dark_current_e_per_s, temperature_c, reference_temperature_c, doubling_k):
    """I_d(T) = I_ref 2^((T - T_ref) / T_d) [e-/s]."""
    return dark_current_e_per_s * 2.0 ** ((temperature_c - reference_temperature_c) / doubling_k)


def tukey_lambda_sd(lam):
    """Standard deviation of the standard Tukey lambda distribution, lambda > -1/2:
    Var = 2 / lambda^2 (1 / (1 + 2 lambda) - Gamma(lambda + 1)^2 / Gamma(2 lambda + 2)); pi / sqrt(3) at 0."""
    if abs(lam) < 1e-6:
        return np.pi / np.sqrt(3.0)
    var = 2.0 / lam**2 * (1.0 / (1.0 + 2.0 * lam) - special.gamma(lam + 1.0) ** 2 / special.gamma(2.0 * lam + 2.0))
    return float(np.sqrt(var))


def tukey_lambda_quantile(u, lam):
    """Q_lambda(u) = (u^lambda - (1 - u)^lambda) / lambda, log(u / (1 - u)) at lambda = 0."""
    if abs(lam) < 1e-6:
        return np.log(u) - np.log1p(-u)
    return (u**lam - (1.0 - u) ** lam) / lam


def read_noise(shape, sigma_e, rng, distribution="gaussian", lam=0.0):
    """Zero-mean read noise of standard deviation ``sigma_e`` [e-], float32: Gaussian or Tukey lambda."""
    if distribution == "gaussian":
        out = rng.standard_normal(shape, dtype=np.float32)
        out *= np.float32(sigma_e)
        return out
    # Uniform on the open interval (0, 1): random() is in [0, 1), so reflect 0 to 1 - 2^-53 > 0.
    u = 1.0 - rng.random(shape)
    return (tukey_lambda_quantile(u, lam) * (sigma_e / tukey_lambda_sd(lam))).astype(np.float32)


def _split_parts(rng, shape, pixel, row, column):
    """pixel N_pix + row N_row + column N_col for an [H, W] or [H, W, C] map (independent per channel), float32."""
    height, width = shape[:2]
    extra = shape[2:]
    out = np.zeros(shape, np.float32)
    p_rng, r_rng, c_rng = rng.spawn(3)
    if pixel:
        out += np.float32(pixel) * p_rng.standard_normal(shape, dtype=np.float32)
    if row:
        out += np.float32(row) * r_rng.standard_normal((height, 1) + extra, dtype=np.float32)
    if column:
        out += np.float32(column) * c_rng.standard_normal((1, width) + extra, dtype=np.float32)
    return out


@dataclass(frozen=True)
class FixedPattern:
    """Fixed-pattern maps of one sensor instance: gain g (PRNU, None if off), offset o [e-] (DSNU, None if
    off), hot-pixel mask (None if off). Read-only arrays."""

    gain: np.ndarray | None
    offset_e: np.ndarray | None
    hot: np.ndarray | None


@functools.lru_cache(maxsize=4)
def fixed_pattern(noise: NoiseModel, shape: tuple) -> FixedPattern:
    """The maps of ``noise`` for a frame of ``shape``: a function of (parameters, seed, shape) only."""
    prnu_rng, dsnu_rng, hot_rng = np.random.default_rng(np.random.SeedSequence([noise.fpn_seed, FPN_STREAM])).spawn(3)
    gain = offset = hot = None
    if noise.has_prnu:
        gain = _split_parts(prnu_rng, shape, noise.prnu_pixel, noise.prnu_row, noise.prnu_column)
        gain += np.float32(1.0)
        np.maximum(gain, 0, out=gain)
    if noise.has_dsnu:
        offset = _split_parts(dsnu_rng, shape, noise.dsnu_pixel_e, noise.dsnu_row_e, noise.dsnu_column_e)
    if noise.hot_pixel_fraction > 0:
        hot = hot_rng.random(shape, dtype=np.float32) < np.float32(noise.hot_pixel_fraction)
    for a in (gain, offset, hot):
        if a is not None:
            a.flags.writeable = False
    return FixedPattern(gain, offset, hot)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one)."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def simulate(signal_e, rng, *, dark_mean_e, full_well_e, read_noise_e, gain_dn_per_e, black_level_dn, white_level_dn,
             noise=NoiseModel(), shot_noise=True, dark_noise=True, read_noise_on=True, threads=None):
    """Mean signal electrons [H, W] or [H, W, C] (after the CFA) -> DN uint16 of the same shape, steps 1-6 above
    (float32 with ``noise.quantise`` off).

    ``rng`` is spawned into shot / read / row streams; each is split into chunks of ``CHUNK_ROWS`` rows that run
    on a thread pool (numpy's generators release the GIL), so the result does not depend on ``threads``.
    """
    signal_e = np.asarray(signal_e, dtype=np.float32)
    shape = signal_e.shape
    height = shape[0]
    fpn = fixed_pattern(noise, shape)
    shot_rng, read_rng, row_rng = rng.spawn(3)
    n_chunks = -(-height // CHUNK_ROWS)
    shot_rngs, read_rngs = shot_rng.spawn(n_chunks), read_rng.spawn(n_chunks)
    row_e = None
    if noise.row_noise_e and read_noise_on:
        row_e = np.float32(noise.row_noise_e) * row_rng.standard_normal((height, 1) + shape[2:], dtype=np.float32)
    dark = np.float32(dark_mean_e)
    hot_dark = np.float32(dark_mean_e * (noise.hot_pixel_dark_factor - 1.0))
    k, black = np.float32(gain_dn_per_e), np.float32(black_level_dn)
    fw, white = np.float32(full_well_e), np.float32(white_level_dn)
    out = np.empty(shape, np.uint16 if noise.quantise else np.float32)

    def chunk(i):
        rows = slice(i * CHUNK_ROWS, min((i + 1) * CHUNK_ROWS, height))
        mu = signal_e[rows] * fpn.gain[rows] if fpn.gain is not None else signal_e[rows].copy()
        # dark current (plus the hot pixels' excess), noisy or as its mean
        if fpn.hot is not None:
            dark_map = dark + hot_dark * fpn.hot[rows]
        else:
            dark_map = dark
        if shot_noise and dark_noise:
            mu += dark_map
            e = shot_rngs[i].poisson(np.minimum(mu, SATURATING_MEAN_E)).astype(np.float32)
        elif shot_noise:
            e = shot_rngs[i].poisson(np.minimum(mu, SATURATING_MEAN_E)).astype(np.float32) + dark_map
        elif dark_noise:
            e = mu + shot_rngs[i].poisson(np.broadcast_to(dark_map, mu.shape)).astype(np.float32)
        else:
            e = mu + dark_map
        np.minimum(e, fw, out=e)
        if fpn.offset_e is not None:
            e += fpn.offset_e[rows]
        if row_e is not None:
            e += row_e[rows]
        if read_noise_on and read_noise_e > 0:
            e += read_noise(e.shape, read_noise_e, read_rngs[i], noise.read_noise_distribution, noise.tukey_lambda)
        e *= k
        if noise.quantise:
            np.rint(e, out=e)
        e += black
        np.clip(e, 0, white, out=e)
        out[rows] = e

    threads = min(usable_cores(), 8) if threads is None else threads
    if threads == 1 or n_chunks == 1:
        for i in range(n_chunks):
            chunk(i)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(chunk, range(n_chunks)))
    return out
