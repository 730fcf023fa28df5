"""The sensor as one object: its parameters, the film bands it gives the renderer, and exposure to a RawFrame.

expose(): mean electrons mu = G B_c band_scale A_pix t (radiometry) -> CFA sampling -> PRNU -> + dark mean
I_d(T) t -> Poisson -> min(., full well) -> + DSNU + row noise + read noise -> DN = clip(round(K n) + black)
(EMVA 1288 model; every step and its equation in ``sensor.noise_model``). The mosaic is sampled before the
noise, so each pixel draws noise only for the one channel it records.
Architectures: a CFA mosaic; ``cfa_pattern=None`` records every channel at every pixel, which is a 3-chip
camera (a prism splits the light onto three imagers: independent fixed-pattern maps per channel) or a stacked
Foveon-type sensor (three layers per pixel; "Sigma SDMerill (NPL)" sensitivities), ``architecture`` names which.
"""

from dataclasses import asdict, dataclass, field

import numpy as np

from . import adc, defaults, noise_model, radiometry
from .cfa import mosaic, pattern_array
from .noise_model import NoiseModel
from .sensitivities import quantum_efficiency
from .spectral import electrons_per_joule


@dataclass
class RawFrame:
    """One exposure. dn: uint16 [H, W] mosaic, or [H, W, C] without a CFA (C = 1 for mono).

    electrons_mean: float32 [H, W, C] mean signal electrons of every channel at every pixel, before dark current
    and noise (the ground truth behind ``dn``), or None. metadata: exposure settings and the sensor parameters.
    """

    dn: np.ndarray
    cfa_pattern: str | None
    channel_names: tuple
    black_level_dn: int
    white_level_dn: int
    gain_dn_per_e: float
    electrons_mean: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)


@dataclass
class SensorModel:
    """Sensor parameters (SI units). Defaults: ``sensor.defaults``, the config's too (a 3.75 um CMOS at 12 bit:
    the full well lands at round(0.39 x 10000) + 64 = 3964 DN, below the white level 4095, at base ISO).
    The noise switches remove a noise, not a signal: with dark_noise=False the dark mean I_d t is still added."""

    resolution: tuple = defaults.RESOLUTION  # (W, H) pixels
    pixel_pitch_m: tuple = (defaults.PIXEL_PITCH_UM * 1e-6,) * 2  # (x, y), as assemble converts pixel_pitch_um
    sensitivities: str = defaults.SENSITIVITIES  # a colour.MSDS_CAMERA_SENSITIVITIES key, or "mono"
    peak_qe: float = defaults.PEAK_QE
    cfa_pattern: str | None = defaults.CFA  # a Bayer name or 2-D tile of channel letters; None: every channel
    full_well_e: float = defaults.FULL_WELL_E
    read_noise_e: float = defaults.READ_NOISE_E
    dark_current_e_per_s: float = defaults.DARK_CURRENT_E_PER_S
    base_gain_dn_per_e: float = defaults.BASE_GAIN_DN_PER_E
    base_iso: float = defaults.BASE_ISO
    iso: float = defaults.ISO
    adc_bits: int = defaults.ADC_BITS
    black_level_dn: int = defaults.BLACK_LEVEL_DN
    shot_noise: bool = True
    read_noise: bool = True
    dark_noise: bool = True
    noise_model: NoiseModel = NoiseModel()  # PRNU, DSNU, row noise, Tukey read noise, temperature, hot pixels
    architecture: str = "cfa"  # "cfa", "three_chip" or "stacked" (the last two with cfa_pattern=None)

    def __post_init__(self):
        if not 0 <= self.black_level_dn < self.white_level_dn:
            raise ValueError(f"black_level_dn: {self.black_level_dn} not in [0, {self.white_level_dn})")
        if self.cfa_pattern is not None:
            unknown = set(pattern_array(self.cfa_pattern).ravel()) - set(self.channel_names)
            if unknown:
                raise ValueError(f"cfa_pattern: channels {sorted(unknown)} not among the sensitivities' "
                                 f"{self.channel_names}")

    @property
    def channel_names(self):
        return quantum_efficiency([550.0], self.sensitivities, extra_channels=self._clear_channels)[1]

    @property
    def _clear_channels(self):
        return () if self.cfa_pattern is None else tuple(sorted(set(pattern_array(self.cfa_pattern).ravel())
                                                                - {"R", "G", "B"}))

    @property
    def dark_current_at_temperature_e_per_s(self):
        """I_d(T) = I_ref 2^((T - T_ref) / T_d) [e-/s] (``sensor.noise_model.dark_current_at``)."""
        n = self.noise_model
        return noise_model.dark_current_at(self.dark_current_e_per_s, n.temperature_c,
                                           n.dark_reference_temperature_c, n.dark_doubling_k)

    @property
    def white_level_dn(self):
        return adc.white_level_dn(self.adc_bits)

    @property
    def gain_dn_per_e(self):
        return adc.conversion_gain(self.base_gain_dn_per_e, self.iso, self.base_iso)

    @property
    def full_well_dn(self):
        return adc.full_well_dn(self.full_well_e, self.gain_dn_per_e, self.black_level_dn, self.adc_bits)

    def quantum_efficiency(self, wavelengths_nm):
        """(QE [n_wl, C] electrons per photon, channel names)."""
        return quantum_efficiency(wavelengths_nm, self.sensitivities, self.peak_qe, self._clear_channels)

    def bands(self, wavelengths_nm):
        """Film bands for the renderer: (w [n_wl, C] = QE lambda / (h c) / band_scale, max 1; band_scale [e-/J])."""
        weights = electrons_per_joule(wavelengths_nm, self.quantum_efficiency(wavelengths_nm)[0])
        band_scale = float(weights.max())
        return weights / band_scale, band_scale

    def expose(self, band_integrals, band_scale, irradiance_factor_sr, exposure_time_s, rng, keep_electrons_mean=True,
               threads=None):
        """Band integrals [H, W, C] (as rendered with ``bands``) through a lens of ``irradiance_factor_sr`` (its
        camera equation's G, ``ThinLensCamera.irradiance_factor``) -> RawFrame; all draws from ``rng``, the same
        for any number of ``threads`` (None: the cores)."""
        width, height = self.resolution
        expected = (height, width, len(self.channel_names))
        if np.shape(band_integrals) != expected:
            raise ValueError(f"band_integrals: shape {np.shape(band_integrals)}, expected (H, W, C) = {expected}")
        bad = np.count_nonzero(np.isnan(band_integrals) | (band_integrals < 0))
        if bad:  # +inf is light beyond any full well (it saturates); NaN and negative light are no light at all
            raise ValueError(f"the rendered radiance is NaN or negative in {bad} of {np.size(band_integrals)} values "
                             "(radiance is a number >= 0: a NaN or negative value in the scene's lights, materials "
                             "or geometry?)")
        area = radiometry.pixel_area_m2(*self.pixel_pitch_m)
        optics = (band_scale, irradiance_factor_sr, area, exposure_time_s)
        electrons_mean = radiometry.mean_electrons(band_integrals, *optics) if keep_electrons_mean else None
        if self.cfa_pattern is None:
            signal = electrons_mean if keep_electrons_mean else radiometry.mean_electrons(band_integrals, *optics)
        else:  # mosaic first: the scale then touches one channel per pixel (the same float32 products)
            signal = radiometry.mean_electrons(mosaic(band_integrals, self.cfa_pattern, self.channel_names), *optics)
        dark_mean_e = self.dark_current_at_temperature_e_per_s * exposure_time_s
        # One child stream per noise source: switching one off leaves the other's draws unchanged.
        dn = noise_model.simulate(
            signal, rng, dark_mean_e=dark_mean_e, full_well_e=self.full_well_e, read_noise_e=self.read_noise_e,
            gain_dn_per_e=self.gain_dn_per_e, black_level_dn=self.black_level_dn,
            white_level_dn=self.white_level_dn, noise=self.noise_model, shot_noise=self.shot_noise,
            dark_noise=self.dark_noise, read_noise_on=self.read_noise, threads=threads)
        metadata = {"exposure_time_s": exposure_time_s, "iso": self.iso, "irradiance_factor_sr": irradiance_factor_sr,
                    "band_scale": band_scale, "dark_mean_e": dark_mean_e, "full_well_dn": self.full_well_dn,
                    "sensor": asdict(self)}
        return RawFrame(dn=dn, cfa_pattern=self.cfa_pattern, channel_names=self.channel_names,
                        black_level_dn=self.black_level_dn, white_level_dn=self.white_level_dn,
                        gain_dn_per_e=self.gain_dn_per_e,
                        electrons_mean=electrons_mean, metadata=metadata)
