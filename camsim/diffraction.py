"""Diffraction in a run: the scene spectrum that weights the Airy PSF, and its application to the rendered channel
integrals and spectral cube (``camsim.optics.diffraction`` holds the optics and says which form is exact)."""
from __future__ import annotations

import numpy as np

from camsim.optics import diffraction, spectra
from camsim.optics.thin_lens import ThinLensCamera

from . import config as cfgmod


def scene_spectrum(cfg: cfgmod.Config, wavelengths_nm: np.ndarray) -> np.ndarray:
    """Relative spectral power of the scene's light: the illuminant when the light reaches reflective targets,
    else the first emitter's spectrum. With grey targets under one illuminant (or emitters of one spectrum) the
    scene radiance is this spectrum times a grey image, the case in which the channel PSF is exact. A scene file's
    lights have spectra camsim does not read: there (and with no emitter target) the illumination's illuminant
    (default D65) stands for them."""
    reflective = any(t.type != "emitter" for t in cfg.targets)
    emitter = next((t for t in cfg.targets if t.type == "emitter"), None)
    if (cfg.illumination.illuminance_lux > 0 and reflective) or emitter is None:
        return spectra.illuminant_spd(cfg.illumination.illuminant, wavelengths_nm, 1.0)
    return spectra.illuminant_spd(emitter.illuminant, wavelengths_nm, 1.0)


def apply_to_channels(cfg: cfgmod.Config, lens: ThinLensCamera, integrals: np.ndarray,
                      wavelengths_nm: np.ndarray, band_weights: np.ndarray) -> np.ndarray:
    """Channel integrals [H, W, C] convolved with each channel's PSF: Airy(lambda) weighted by the channel's
    film band weight (the sensor's electrons-per-joule response) times the scene spectrum."""
    weights = diffraction.channel_weights(wavelengths_nm, band_weights, scene_spectrum(cfg, wavelengths_nm))
    return diffraction.apply_diffraction(integrals, lens.pixel_pitch_m, lens.working_f_number, wavelengths_nm,
                                         weights)


def apply_to_cube(cfg: cfgmod.Config, lens: ThinLensCamera, cube: np.ndarray, edges_nm: np.ndarray,
                  wavelengths_nm: np.ndarray) -> np.ndarray:
    """Spectral cube [H, W, bands] convolved band by band with the band's PSF (Airy over the band, weighted by
    the scene spectrum within it)."""
    wl, weights = diffraction.band_weights(edges_nm, wavelengths_nm, scene_spectrum(cfg, wavelengths_nm))
    return diffraction.apply_diffraction(cube, lens.pixel_pitch_m, lens.working_f_number, wl, weights)
