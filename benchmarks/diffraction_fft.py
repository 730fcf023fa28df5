"""Diffraction convolution: camsim's OTF product on the DFT grid (optics.diffraction.apply_diffraction) against
the library baseline scipy.signal.fftconvolve with the sampled channel PSF, on a 1280x960x3 image; prints both
times, the ratio, and each one's error on a slanted edge's MTF against the analytic diffraction MTF.

The sampled PSF is the baseline's weak point at small f-numbers: a PSF narrower than a pixel aliases (its DTFT is
sum_m OTF(f - m)), while the OTF product is exact below Nyquist.  Run: python benchmarks/diffraction_fft.py
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import fftconvolve

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from camsim.calibrate import mtf
from camsim.optics.diffraction import diffraction_otf  # noqa: E402
from camsim.optics import diffraction  # noqa: E402

PITCH = 3.75e-6
WL = np.array([550.0])


def sampled_psf_convolution(img, n):
    r = int(np.ceil(10 * diffraction.airy_first_zero_m(WL.max() * 1e-9, n) / PITCH)) + 8
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    psf = diffraction.airy_psf(np.hypot(x, y) * PITCH, WL[0] * 1e-9, n)
    psf /= psf.sum()
    padded = np.pad(img, ((r, r), (r, r), (0, 0)), mode="reflect")
    return np.stack([fftconvolve(padded[..., c], psf, mode="valid") for c in range(img.shape[2])], axis=2)


def edge_image(shape=(960, 1280)):
    t = np.tan(np.radians(5))
    y, x = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    # pixel-integrated sharp edge: the covered fraction along the normal (exact for a box pixel, small slant)
    d = (x - 640.3 - t * (y - 480)) * np.cos(np.arctan(t))
    return np.repeat(np.clip(d + 0.5, 0, 1)[..., None], 3, axis=2)


def main():
    img = edge_image()
    for n in (2.0, 8.0):
        t0 = time.perf_counter()
        ours = diffraction.apply_diffraction(img, (PITCH, PITCH), n, WL, np.ones((1, 3)))
        t1 = time.perf_counter()
        base = sampled_psf_convolution(img, n)
        t2 = time.perf_counter()
        f_lim = min(0.5, 0.5 * PITCH / (WL[0] * 1e-9 * n))
        errors = []
        for out in (ours, base):
            res = mtf.slanted_edge_mtf(out[400:560, 560:720, 1])
            f = res.frequency_cy_px
            band = (f > 0) & (f <= f_lim)
            model = diffraction_otf(f[band], WL[0] * 1e-9 / PITCH, n) * mtf.pixel_aperture_mtf(f[band])
            errors.append(np.max(np.abs(res.mtf[band] / model - 1)))
        print(f"f/{n:g}: OTF product {t1 - t0:.3f} s, scipy fftconvolve (sampled PSF) {t2 - t1:.3f} s, "
              f"ratio {(t2 - t1) / (t1 - t0):.2f}x; max MTF error up to {f_lim:.2f} cy/px: "
              f"{100 * errors[0]:.2f} % vs {100 * errors[1]:.2f} %")


if __name__ == "__main__":
    main()
