"""Analog-to-digital conversion: electrons -> digital numbers (DN).

EMVA Standard 1288 (release 4.0) linear model: mu_y = K mu_e + mu_y.dark, with the system gain K [DN/e-].
ISO is modelled as analog gain: K = K_base * ISO / ISO_base.
"""

import numpy as np


def conversion_gain(base_gain_dn_per_e, iso, base_iso):
    """K = K_base * ISO / ISO_base [DN/e-]."""
    return base_gain_dn_per_e * iso / base_iso


def white_level_dn(adc_bits):
    """Largest code of an ``adc_bits`` converter: 2^bits - 1."""
    if not 1 <= adc_bits <= 16:
        raise ValueError(f"adc_bits: {adc_bits} not in 1..16 (the raw frame is stored as uint16)")
    return 2**adc_bits - 1


def full_well_dn(full_well_e, gain_dn_per_e, black_level_dn, adc_bits):
    """DN that a full well maps to, min(round(K n_sat) + black, white): the raw saturation level.

    Below the white level the pixel saturates before the ADC does (full-well limited); equal to the white level
    means the ADC clips first (gain limited, e.g. at high ISO).
    """
    return int(min(np.rint(full_well_e * gain_dn_per_e) + black_level_dn, white_level_dn(adc_bits)))
