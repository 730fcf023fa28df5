"""The image sensor: its pixels, noise and fixed patterns, the shutter, auto exposure, and the presets of
sensor/presets whose values fill the keys a config leaves out.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from camsim.sensor import defaults as sensor_defaults

from .. import yamlio
from .base import Problem, Strict, config_file

ABSOLUTE_ZERO_C = -273.15


class ShutterConfig(Strict):
    """When each pixel row integrates: row r opens at r x line time and stays open for the exposure time."""

    type: Literal["global", "rolling", "mechanical"] = Field(
        "global", description="global: one window for all rows; rolling: row r opens at r x line time; "
                              "mechanical: a focal-plane shutter whose curtains cross the rows in curtain_travel_s.")
    line_time_s: Annotated[float, Field(gt=0, le=1)] | None = Field(
        None, description="Rolling shutter: delay between rows, seconds.")
    frame_readout_s: Annotated[float, Field(gt=0, le=60)] | None = Field(
        None, description="Rolling shutter: time to read all rows, seconds (line time = frame_readout_s / rows).")
    curtain_travel_s: Annotated[float, Field(gt=0, le=10)] = Field(
        0.003, description="Mechanical shutter: curtain travel time across the sensor height, seconds (about 3 ms "
                           "for a 35 mm focal-plane shutter).")

    @model_validator(mode="after")
    def _line_time(self):
        given = [k for k in ("line_time_s", "frame_readout_s") if getattr(self, k) is not None]
        if self.type == "rolling" and len(given) != 1:
            raise Problem(("type",), "a rolling shutter needs exactly one of line_time_s or frame_readout_s")
        if self.type != "rolling" and given:
            raise Problem((given[0],), f"applies to a rolling shutter only (type is {self.type})")
        return self


class AutoExposureConfig(Strict):
    """Choose the exposure time for the configured f-number so that a metering statistic of the expected signal
    reaches target_fraction of the full well."""

    mode: Literal["mean", "percentile", "centre_weighted"] = Field(
        "mean", description="mean: average metering; percentile: highlight metering (the given percentile); "
                            "centre_weighted: Gaussian-weighted mean about the image centre.")
    target_fraction: Annotated[float, Field(gt=0, le=1)] | None = Field(
        None, description="Metered signal as a fraction of the full well (default 0.18 for mean and "
                          "centre_weighted, 0.9 for percentile).")
    percentile: Annotated[float, Field(gt=0, le=100)] = Field(99.0, description="Percentile for highlight "
                                                                                "metering, percent.")
    centre_sigma_fraction: Annotated[float, Field(gt=0, le=10)] = Field(
        0.25, description="Centre-weighted metering: Gaussian sigma as a fraction of the image diagonal.")
    max_exposure_time_s: Annotated[float, Field(gt=0, le=3600)] | None = Field(
        None, description="Longest exposure time allowed, seconds.")


class SensorConfig(Strict):
    """Image sensor. Default values are representative of a 3.75 um global-shutter CMOS pixel of the
    AR0134 class (12-bit ADC); they are typical magnitudes for this pixel size, not one datasheet's figures."""

    sensitivities: str = Field(
        sensor_defaults.SENSITIVITIES, description="Channel spectral sensitivities: a colour-science measured camera "
        "('Nikon 5100 (NPL)', 'Sigma SDMerill (NPL)' = stacked Foveon-type layers), 'mono', 'silicon' (silicon "
        "QE x model dye filters x IR cut), or a CSV file (relative to the config's folder: wavelength_nm, one "
        "column per channel, header row).")
    peak_qe: Annotated[float, Field(gt=0, le=1)] = Field(
        sensor_defaults.PEAK_QE, description="Quantum efficiency at the peak of the most sensitive channel "
        "(e-/photon).")
    cfa: str | list[list[str]] | None = Field(
        sensor_defaults.CFA, description="Colour filter array: a Bayer order (RGGB, BGGR, GRBG, GBRG), RGBW, "
        "RCCC, XTRANS, a custom tile as a list of rows of channel letters (R, G, B, W, C), or null (every channel at "
        "every pixel).")
    architecture: Literal["cfa", "three_chip", "stacked"] = Field(
        "cfa", description="cfa: one imager behind the CFA; three_chip: a prism onto three imagers (no mosaic, "
        "independent fixed patterns per channel); stacked: three layers per pixel (Foveon-type, no mosaic; use "
        "sensitivities 'Sigma SDMerill (NPL)'). The last two ignore cfa.")
    exposure_time_s: Annotated[float, Field(gt=0, le=3600)] = Field(0.01, description="Exposure time, seconds.")
    iso: Annotated[float, Field(ge=1, le=1e6)] = Field(sensor_defaults.ISO, description="ISO setting; analog "
                                                       "gain = iso / base_iso.")
    base_iso: Annotated[float, Field(ge=1, le=1e6)] = Field(sensor_defaults.BASE_ISO,
                                                            description="ISO at unity analog gain.")
    base_gain_dn_per_e: Annotated[float, Field(gt=0, le=1000)] = Field(
        sensor_defaults.BASE_GAIN_DN_PER_E, description="Conversion gain at base ISO, DN per electron.")
    full_well_e: Annotated[float, Field(ge=1, le=1e8)] = Field(sensor_defaults.FULL_WELL_E,
                                                               description="Full-well capacity, electrons.")
    read_noise_e: Annotated[float, Field(ge=0, le=1e4)] = Field(sensor_defaults.READ_NOISE_E,
                                                                description="Read noise, electrons rms.")
    dark_current_e_per_s: Annotated[float, Field(ge=0, le=1e9)] = Field(
        sensor_defaults.DARK_CURRENT_E_PER_S, description="Dark current, e-/s/pixel.")
    adc_bits: Annotated[int, Field(ge=8, le=16)] = Field(sensor_defaults.ADC_BITS, description="ADC bit depth.")
    black_level_dn: Annotated[int, Field(ge=0, le=65534)] = Field(sensor_defaults.BLACK_LEVEL_DN,
                                                                  description="Black level offset, DN.")
    shot_noise: bool = Field(True, description="Poisson photon (and dark-current) shot noise.")
    read_noise: bool = Field(True, description="Read noise.")
    dark_noise: bool = Field(True, description="Dark current.")
    shutter: ShutterConfig = Field(ShutterConfig(), description="Shutter model: the exposure window of each row.")
    auto_exposure: AutoExposureConfig | None = Field(None, description="Auto exposure: choose exposure_time_s "
                                                                       "from the render (metering).")
    temperature_c: Annotated[float, Field(gt=ABSOLUTE_ZERO_C, le=200)] = Field(
        25.0, description="Sensor temperature, deg C (above absolute zero, at most 200).")
    dark_reference_temperature_c: Annotated[float, Field(gt=ABSOLUTE_ZERO_C, le=200)] = Field(
        25.0, description="Temperature at which dark_current_e_per_s holds, deg C.")
    dark_doubling_k: Annotated[float, Field(ge=1, le=100)] = Field(7.0, description="Dark current doubles every "
                                                                                    "this many kelvin, K (1-100).")
    prnu_pixel_percent: Annotated[float, Field(ge=0, le=50)] = Field(
        0.0, description="PRNU (gain non-uniformity) per pixel, percent of the signal (rms).")
    prnu_row_percent: Annotated[float, Field(ge=0, le=50)] = Field(0.0, description="PRNU per row, percent (rms).")
    prnu_column_percent: Annotated[float, Field(ge=0, le=50)] = Field(0.0, description="PRNU per column, percent.")
    dsnu_pixel_e: Annotated[float, Field(ge=0, le=1e4)] = Field(0.0, description="DSNU (dark offset "
                                                                                 "non-uniformity) per pixel, e- rms.")
    dsnu_row_e: Annotated[float, Field(ge=0, le=1e4)] = Field(0.0, description="DSNU per row, electrons rms.")
    dsnu_column_e: Annotated[float, Field(ge=0, le=1e4)] = Field(0.0, description="DSNU per column, electrons rms.")
    row_noise_e: Annotated[float, Field(ge=0, le=1e4)] = Field(0.0, description="Temporal row noise (one offset "
                                                                                "per row per frame), electrons rms.")
    read_noise_distribution: Literal["gaussian", "tukey_lambda"] = Field(
        "gaussian", description="Read noise shape; tukey_lambda is heavy-tailed (Wei et al. CVPR 2020), "
                                "read_noise_e stays its standard deviation.")
    tukey_lambda: Annotated[float, Field(gt=-0.5, le=10)] = Field(0.0, description="Tukey lambda shape "
                                                                                   "(dimensionless; 0 logistic, < 0 "
                                                                                   "heavier tails).")
    hot_pixel_fraction: Annotated[float, Field(ge=0, le=1)] = Field(0.0, description="Fraction of hot pixels.")
    hot_pixel_dark_factor: Annotated[float, Field(ge=1, le=1e6)] = Field(50.0, description="Dark current of a hot "
                                                                                           "pixel / the others'.")
    preset: str | None = Field(None, description="Sensor preset, a name from sensor/presets (sources cited in each "
                               "file): its values fill the keys this config leaves out (camera pixel pitch and "
                               "resolution included).")

    @field_validator("sensitivities")
    @classmethod
    def _known_sensitivities(cls, name, info: ValidationInfo):
        import colour

        if name in ("mono", "silicon") or name in colour.MSDS_CAMERA_SENSITIVITIES:
            return name
        if name.lower().endswith(".csv"):
            path = config_file(name, info, "sensitivity file")
            _check_sensitivity_csv(path)
            return str(path)
        raise ValueError(f"unknown sensitivities {name!r}; allowed: {list(colour.MSDS_CAMERA_SENSITIVITIES)}, "
                         "'mono', 'silicon' or a .csv file")

    @field_validator("cfa")
    @classmethod
    def _known_cfa(cls, cfa):
        from camsim.sensor.cfa import PATTERNS

        if isinstance(cfa, str) and cfa not in PATTERNS:
            raise ValueError(f"unknown CFA {cfa!r}; allowed: {list(PATTERNS)}, a list of rows, or null")
        if isinstance(cfa, list):
            if not cfa or len({len(r) for r in cfa}) != 1 or not cfa[0] or len(cfa) > 16 or len(cfa[0]) > 16:
                raise ValueError("a custom CFA is a non-empty list of equally long rows of channel letters, at most "
                                 "16 x 16")
            bad = {c for r in cfa for c in r} - set("RGBWC")
            if bad:
                raise ValueError(f"custom CFA letters {sorted(bad)} not among R, G, B, W, C")
        return cfa

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, name):
        if name is not None and name not in sensor_presets():
            raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(sensor_presets())}")
        return name

    @model_validator(mode="after")
    def _black_below_white(self):
        white = 2 ** self.adc_bits - 1
        if self.black_level_dn >= white:
            raise Problem(("black_level_dn",), f"must be below the white level 2^adc_bits - 1 = {white}; got "
                          f"{self.black_level_dn}")
        doublings = (self.temperature_c - self.dark_reference_temperature_c) / self.dark_doubling_k
        if doublings > 0 and self.dark_current_e_per_s > 0 and \
                math.log2(self.dark_current_e_per_s) + doublings > math.log2(1e9):
            raise Problem(("temperature_c",), f"makes the dark current {self.dark_current_e_per_s:g} x 2^{doublings:.3g} "
                          f"e-/s, more than 1e9 e-/s (it doubles every dark_doubling_k = {self.dark_doubling_k:g} K)")
        return self


def _check_sensitivity_csv(path: Path) -> None:
    """A sensitivity table: a header, then rows of wavelength_nm (increasing, 300-1200) and non-negative values."""
    try:
        text = path.read_text(encoding="utf-8")
        header = text.splitlines()[0].split(",") if text.strip() else []
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a sensitivity CSV ({str(exc).splitlines()[0]})") from None
    if table.shape[1] < 2 or len(header) != table.shape[1] or table.shape[0] < 2:
        raise ValueError(f"{path}: needs a header row and columns wavelength_nm, channel... with at least 2 rows")
    if not np.all(np.isfinite(table)) or np.any(table[:, 1:] < 0) or not table[:, 1:].max() > 0:
        raise ValueError(f"{path}: values must be finite, non-negative and not all zero")
    if np.any(np.diff(table[:, 0]) <= 0) or table[0, 0] < 300 or table[-1, 0] > 1200:
        raise ValueError(f"{path}: wavelengths must increase within 300-1200 nm")
    if any(not h.strip() or h.strip()[0].upper() not in "RGBWCY" for h in header[1:]):
        raise ValueError(f"{path}: channel names must start with R, G, B, W, C or Y; got {header[1:]}")


def sensor_presets() -> list[str]:
    """Names of the presets in sensor/presets (NAME.yaml; each file cites the source of every number)."""
    from camsim.sensor import PRESETS_DIR

    return sorted(p.stem for p in Path(PRESETS_DIR).glob("*.yaml"))


def load_sensor_preset(name: str) -> dict:
    from camsim.sensor import PRESETS_DIR

    return yamlio.read_document(Path(PRESETS_DIR) / f"{name}.yaml")[0]


