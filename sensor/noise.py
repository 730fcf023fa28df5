"""Temporal noise of the pixel: photon shot noise, dark-current shot noise, read noise, full-well clipping.

Noise model of EMVA Standard 1288 (release 4.0, section 2): collected electrons are Poisson with mean
mu_e + mu_d (signal plus dark, mu_d = I_d t), saturate at the full-well capacity, and the readout adds
zero-mean Gaussian noise of standard deviation sigma_r [e-]. Every draw comes from a numpy Generator that the
caller passes in, so a seed fixes the frame.
"""

import hashlib

import numpy as np


def _entropy_word(key):
    """An integer for SeedSequence: ints as they are, strings via SHA-256 (Python's hash() is salted per run)."""
    if isinstance(key, str):
        return int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:8], "little")
    return int(key)


def stage_rng(seed, *keys):
    """Generator for one stage / view: numpy.random.default_rng(SeedSequence([seed, *keys])).

    Keys (ints or strings such as "sensor", "view_003") give each consumer its own independent stream, so changing
    one stage's number of draws does not shift another's.
    """
    return np.random.default_rng(np.random.SeedSequence([_entropy_word(k) for k in (seed, *keys)]))


def dark_electrons_mean(dark_current_e_per_s, exposure_time_s):
    """mu_d = I_d t [e-]."""
    return dark_current_e_per_s * exposure_time_s


def collect_electrons(signal_mean_e, dark_mean_e, rng, shot_noise=True, dark_noise=True):
    """Collected electrons, float32: Poisson(mu_e + mu_d); a source whose noise is switched off adds its mean.

    A sum of independent Poisson variables is Poisson, so signal and dark share one exact draw
    (``Generator.poisson``, exact at every level, no Gaussian approximation).
    """
    signal = np.asarray(signal_mean_e, dtype=np.float32)
    dark = np.float32(dark_mean_e)
    if not (shot_noise or dark_noise):
        return signal + dark
    drawn_mean = (signal if shot_noise else 0) + (dark if dark_noise else 0)
    kept_mean = (0 if shot_noise else signal) + (0 if dark_noise else dark)
    return rng.poisson(drawn_mean, size=signal.shape).astype(np.float32) + kept_mean


def clip_full_well(electrons, full_well_e):
    """min(n, full_well_e): the photodiode cannot hold more charge than its full-well capacity."""
    return np.minimum(electrons, np.float32(full_well_e))


def add_read_noise(electrons, read_noise_e, rng):
    """n + N(0, sigma_r^2) per pixel, float32 (the readout chain's noise referred to the input, in electrons)."""
    return electrons + np.float32(read_noise_e) * rng.standard_normal(np.shape(electrons), dtype=np.float32)
