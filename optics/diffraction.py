"""Diffraction at the circular aperture: the Airy point spread function per wavelength, its transfer function,
and its convolution with a rendered image (FFT), before the sensor samples the image.

Fraunhofer diffraction of an aberration-free circular pupil (Born & Wolf, Principles of Optics, 8.5.2; Goodman,
Introduction to Fourier Optics, 6.3) with image-space working f-number N_w = d_1 / A = N d_1 / f (the cone that
converges on the sensor at the image distance d_1, not at f):

* PSF  h_lambda(r) = pi / (4 lambda^2 N_w^2) [2 J_1(v) / v]^2,  v = pi r / (lambda N_w)   (integral over the
  plane = 1; first zero at r = 1.2197 lambda N_w);
* OTF  H_lambda(rho) = (2/pi) (acos x - x sqrt(1 - x^2)),  x = rho lambda N_w <= 1  (0 beyond the cutoff
  rho_c = 1 / (lambda N_w)), its 2-D Fourier transform.

Which convolution is exact depends on the output (the PSF depends on wavelength, the image is not one):

* a spectral cube (narrow bands): per band, with the band's own PSF (Airy averaged over the band, weighted by
  the scene spectrum): ``band_weights``;
* the sensor's channel integrals B_c = integral w_c(lambda) (L_lambda * h_lambda) dlambda, which camsim renders
  (specfilm bands, w_c the channel's electrons-per-joule response): when the scene's spectral radiance factors
  as L_lambda(x) = S(lambda) rho(x), one illuminant S times grey reflectances rho (or emitters of one spectrum),
  B_c = (integral w_c S h_lambda dlambda / integral w_c S dlambda) * B_c^0, with B_c^0 the image rendered without
  diffraction. So convolving each channel image with its channel PSF, the Airy PSF weighted by w_c(lambda) S(lambda)
  (``channel_weights``), is exact; a band-by-band convolution of a cube would only approach it as the bands
  narrow. For coloured surfaces the factorisation fails and the channel PSF is the S-weighted approximation.

The convolution multiplies the image's discrete Fourier transform by the polychromatic OTF sampled on the DFT
frequency grid (tabulated in rho, interpolated), after reflect-padding the image by ten first-zero radii so the
periodic DFT does not wrap one border onto the other. For image content below the Nyquist frequency this is the
continuous convolution followed by the pixel sampling; content the render aliased (above Nyquist) is filtered at
its alias frequency.
"""
from __future__ import annotations

import numpy as np

AIRY_FIRST_ZERO = 1.2196698912665045  # j_{1,1} / pi: first zero of the Airy pattern in units of lambda N


def airy_first_zero_m(wavelength_m: float, f_number: float) -> float:
    """Radius of the first dark ring, 1.22 lambda N."""
    return AIRY_FIRST_ZERO * wavelength_m * f_number


def airy_psf(r_m, wavelength_m: float, f_number: float):
    """Airy irradiance PSF (per m^2, unit integral over the plane) at radius ``r_m`` metres."""
    from scipy.special import j1

    v = np.pi * np.asarray(r_m, dtype=float) / (wavelength_m * f_number)
    amplitude = np.where(v > 1e-9, 2.0 * j1(v) / np.where(v > 1e-9, v, 1.0), 1.0)
    return np.pi / (4.0 * (wavelength_m * f_number) ** 2) * amplitude ** 2


def diffraction_otf(rho_cy_per_m, wavelength_m: float, f_number: float):
    """OTF of the circular pupil at radial frequency ``rho`` (cycles per metre): real, non-negative."""
    x = np.clip(np.asarray(rho_cy_per_m, dtype=float) * wavelength_m * f_number, 0.0, 1.0)
    return 2.0 / np.pi * (np.arccos(x) - x * np.sqrt(1.0 - x * x))


def _trapezoid_weights(wavelengths_nm: np.ndarray) -> np.ndarray:
    dw = np.diff(wavelengths_nm)
    q = np.zeros_like(wavelengths_nm, dtype=float)
    q[:-1] += 0.5 * dw
    q[1:] += 0.5 * dw
    return q


def channel_weights(wavelengths_nm, response, spectrum) -> np.ndarray:
    """Quadrature weights [n_wl, C] of each wavelength in channel c's PSF: w_c(lambda) S(lambda) dlambda,
    normalised to sum 1 per channel. ``response``: [n_wl, C] channel responses (electrons per joule, any scale);
    ``spectrum``: [n_wl] the scene's spectral power shape (e.g. the illuminant)."""
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=float)
    response = np.asarray(response, dtype=float).reshape(wavelengths_nm.size, -1)
    q = response * np.asarray(spectrum, dtype=float)[:, None] * _trapezoid_weights(wavelengths_nm)[:, None]
    total = q.sum(axis=0)
    if np.any(total <= 0):
        raise ValueError("diffraction: a channel has no response to the scene spectrum")
    return q / total


def band_weights(edges_nm, spectrum_nm, spectrum, step_nm: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Wavelengths and weights [n_wl, n_bands] of each box band [edges[b], edges[b+1]] of a spectral cube,
    weighted by the scene ``spectrum`` (given on ``spectrum_nm``) within the band."""
    edges_nm = np.asarray(edges_nm, dtype=float)
    wl = np.arange(edges_nm[0] + 0.5 * step_nm, edges_nm[-1], step_nm)  # midpoints: each falls in one band
    s = np.interp(wl, spectrum_nm, spectrum)
    band = np.clip(np.searchsorted(edges_nm, wl, side="right") - 1, 0, edges_nm.size - 2)
    q = np.zeros((wl.size, edges_nm.size - 1))
    q[np.arange(wl.size), band] = np.maximum(s, 1e-300)  # a dark band still gets its own (flat) PSF
    return wl, q / q.sum(axis=0)


def polychromatic_otf(rho_cy_per_m, wavelengths_nm, weights, f_number: float) -> np.ndarray:
    """sum_lambda weights[lambda, c] H_lambda(rho): [..., C] for ``weights`` [n_wl, C]."""
    rho = np.asarray(rho_cy_per_m, dtype=float)
    weights = np.asarray(weights, dtype=float).reshape(len(wavelengths_nm), -1)
    out = np.zeros(rho.shape + (weights.shape[1],))
    for wl, w in zip(np.asarray(wavelengths_nm, float) * 1e-9, weights):
        if np.any(w > 0):
            out += diffraction_otf(rho, wl, f_number)[..., None] * w
    return out


def apply_diffraction(image: np.ndarray, pixel_pitch_m: tuple[float, float], f_number: float, wavelengths_nm,
                      weights) -> np.ndarray:
    """Convolve ``image`` [H, W, C] (or [H, W] with one weight column) with the Airy PSF of working f-number
    ``f_number``, channel c weighted over wavelength by ``weights[:, c]`` (``channel_weights``/``band_weights``).
    OTF(0) = 1 keeps the mean level. Returns float32 of the input's shape."""
    img = np.asarray(image, dtype=np.float64)
    squeeze = img.ndim == 2
    if squeeze:
        img = img[..., None]
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=float)
    weights = np.asarray(weights, dtype=float).reshape(wavelengths_nm.size, -1)
    if weights.shape[1] != img.shape[2]:
        raise ValueError(f"diffraction: {weights.shape[1]} weight columns for {img.shape[2]} image channels")
    from scipy import fft

    h, w = img.shape[:2]
    px, py = pixel_pitch_m
    radius_px = airy_first_zero_m(wavelengths_nm.max() * 1e-9, f_number) / min(px, py)
    # Pad by ten Airy radii (capped by numpy's reflect), rounded up to a fast FFT length.
    pads = []
    for n in (h, w):
        pad = int(min(np.ceil(10 * radius_px) + 8, n - 1))
        total = fft.next_fast_len(n + 2 * pad, real=True)
        pads.append((pad, total - n - pad))
    padded = np.pad(img, (pads[0], pads[1], (0, 0)), mode="reflect")
    fy = np.fft.fftfreq(padded.shape[0], d=py)[:, None]
    fx = np.fft.rfftfreq(padded.shape[1], d=px)[None, :]
    rho = np.hypot(fx, fy)
    # The OTF is radial: tabulate it on a fine rho grid once, then interpolate linearly onto the 2-D grid.
    n_table = 8193
    table = polychromatic_otf(np.linspace(0.0, rho.max(), n_table), wavelengths_nm, weights, f_number)
    pos = rho * ((n_table - 1) / rho.max())
    k = np.minimum(pos.astype(np.int64), n_table - 2)
    frac = (pos - k)[..., None]
    otf = table[k] * (1.0 - frac) + table[k + 1] * frac
    spectrum = fft.rfft2(padded, axes=(0, 1), workers=-1) * otf
    out = fft.irfft2(spectrum, s=padded.shape[:2], axes=(0, 1), workers=-1)
    out = out[pads[0][0]:pads[0][0] + h, pads[1][0]:pads[1][0] + w]
    # The Airy PSF is non-negative, so is the irradiance; the discrete product with the tabulated OTF rings by
    # ~1e-4 of the peak next to black regions, which would be negative photon counts.
    out = np.maximum(out, 0.0).astype(np.float32)
    return out[..., 0] if squeeze else out
