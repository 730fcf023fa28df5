"""Radiometry from rendered band integrals to mean collected electrons.

Camera equation (thin lens, paraxial; DESIGN.md, and e.g. Ray, "Applied Photographic Optics", ch. 9):
E(lambda) = pi L(lambda) / (4 N^2) (f / d1)^2 cos^4(theta). The cos^4 factor is already inside the rendered
band integrals (interfaces.md), so only the on-axis factor G = pi / (4 N^2) (f / d1)^2 is applied here, as the
lens holds it (``optics.thin_lens.ThinLensCamera.irradiance_factor``): the sensor never rebuilds it.
"""

import numpy as np


def pixel_area_m2(pitch_x_m, pitch_y_m):
    """A_pix = p_x p_y [m^2] (100 % fill factor; microlens losses belong in QE)."""
    return pitch_x_m * pitch_y_m


def mean_electrons(band_integrals, band_scale, irradiance_factor_sr, pixel_area_m2, exposure_time_s):
    """Mean signal electrons mu_c = G * (B_c band_scale) * A_pix * t, before dark current and noise; G the lens's
    ``irradiance_factor_sr``.

    ``band_integrals`` [H, W, C] as rendered (B_c / band_scale, see interfaces.md); true B_c is in
    electrons s^-1 m^-2 sr^-1, so mu_c is in electrons. The scalar is formed in float64 (it spans ~1e-20..1e20)
    and applied once in float32.
    """
    scale = irradiance_factor_sr * band_scale * pixel_area_m2 * exposure_time_s
    return np.asarray(band_integrals, dtype=np.float32) * np.float32(scale)
