"""The scene configuration: pydantic models (defaults, units and limits documented in the JSON Schema), loading
from YAML with errors that name the file, line and key path, and the checks a schema cannot express.

Every number is finite (``.nan`` and ``.inf`` are refused), booleans are not numbers, and every physical quantity
has the range a real camera can have. Files the config names (a sensitivity CSV, a chart correction) resolve
relative to the config's folder. Checks that need the assembled camera (views in front of it, the board in view,
memory) are in ``camsim.assemble``.
"""
from __future__ import annotations

import json
import math
import re
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import (BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, ValidationInfo, field_serializer,
                      field_validator, model_validator)

from camsim.calibrate import jsonio
from camsim.optics import boards as board_geometry
from camsim.optics import lens as lens_math
from camsim.optics import poses
from camsim.optics.thin_lens import ThinLensCamera
from camsim.sensor import defaults as sensor_defaults

from . import yamlio

Component = Annotated[float, Field(ge=-1e6, le=1e6)]
Direction = tuple[Component, Component, Component]
FNumber = Annotated[float, Field(ge=0.5, le=1000)]  # 0.5: the limit of a lens in air (NA 1)
Positive = Annotated[float, Field(gt=0)]
# A name that becomes a file or folder name: letters, digits, '_', '-', '.', starting with a letter or digit.
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
SAFE_NAME_RULE = ("1-64 characters: letters, digits, '_', '-' and '.', starting with a letter or digit (it "
                  "becomes a file name)")
ABSOLUTE_ZERO_C = -273.15
SCHEMA_ID = "urn:camsim:config-schema:0.1"  # a name, not a download location: editors take the file path


class ConfigError(ValueError):
    """A config that cannot be used; ``lines`` holds one message per problem, ``str()`` joins them."""

    def __init__(self, *lines: str):
        super().__init__("\n".join(lines))
        self.lines = list(lines)


class Problem(ValueError):
    """A validator's complaint about the key ``path`` below the model that raises it (so the message can name
    that key and its line rather than the model)."""

    def __init__(self, path: tuple, message: str):
        super().__init__(message)
        self.path = tuple(path)


def _accepts_bool(annotation) -> bool:
    """Whether a field type admits true/false (bool, a model, a dict or Any somewhere in it)."""
    if annotation is bool or annotation is typing.Any or annotation is dict:
        return True
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return True
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return any(isinstance(a, bool) for a in typing.get_args(annotation))
    if origin is dict:
        return True
    return any(_accepts_bool(a) for a in typing.get_args(annotation) if not isinstance(a, (int, float, str)))


def _has_bool(value) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(_has_bool(v) for v in value)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_as_numbers(cls, data):
        if isinstance(data, dict):
            for key, value in data.items():
                field = cls.model_fields.get(key)
                if field is not None and _has_bool(value) and not _accepts_bool(field.annotation):
                    raise Problem((key,), "true/false is not allowed here (YAML reads yes/no/on/off as booleans "
                                  "too; quote a name that is one)")
        return data


def _config_file(value: str, info: ValidationInfo, what: str) -> Path:
    """A file named in the config, resolved relative to the config's folder; it must exist."""
    base = (info.context or {}).get("base_dir")
    path = Path(value).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if not path.is_file():
        raise ValueError(f"{what} {value!r} not found" + (f" (looked for {path})" if str(path) != value else ""))
    return path.resolve()


def _plain_data(value):
    """A mi.load_dict entry as YAML/JSON data: a transform as its 4x4 matrix, an array as a list, any other
    object by its type name (the record of a Python-made scene; rebuilding it needs the Python API)."""
    if isinstance(value, dict):
        return {str(k): _plain_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_data(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, "matrix"):
        return {"matrix": np.asarray(value.matrix, dtype=np.float64).reshape(4, 4).tolist()}
    try:
        return np.asarray(value, dtype=np.float64).tolist()
    except (TypeError, ValueError):
        return f"<{type(value).__name__}>"


def _nonzero_vector(vector):
    """A direction or normal: any length but zero."""
    if not math.hypot(*vector) > 1e-9:
        raise ValueError(f"must not be the zero vector; got {list(vector)}")
    return vector


class DistortionConfig(_Strict):
    """Lens distortion in normalised coordinates (dimensionless coefficients). ``model: brown_conrady`` (default):
    OpenCV's convention, the same numbers as ``dist`` [k1, k2, p1, p2, k3] in truth/camera.json.
    ``model: kannala_brandt``: a fisheye, r = f theta_d with theta_d = theta (1 + k1 theta^2 + k2 theta^4 +
    k3 theta^6 + k4 theta^8) (cv2.fisheye, Kalibr's equidistant; fields of view to 180 degrees and beyond). A
    preset name may be given alone (``distortion: opencv_sample``) as shorthand for ``{preset: opencv_sample}``;
    a fisheye preset (camsim.optics.lens.FISHEYE_PRESETS) implies kannala_brandt."""

    model: Literal["brown_conrady", "kannala_brandt"] | None = Field(
        None, description="brown_conrady (k1, k2, p1, p2, k3) or kannala_brandt (fisheye: k1..k4); default: the "
                          "preset's model, else brown_conrady.")
    preset: Literal[tuple(lens_math.DISTORTION_PRESETS) + tuple(lens_math.FISHEYE_PRESETS)] | None = Field(
        None, description="Coefficients of a published calibration (camsim.optics.lens.DISTORTION_PRESETS and "
                          "FISHEYE_PRESETS list the source of each); excludes k1..k4.")
    k1: Annotated[float, Field(ge=-10, le=10)] = Field(0.0, description="Radial r^2 coefficient (dimensionless; "
                                                                         "< 0 barrel, > 0 pincushion); fisheye: "
                                                                         "theta^3.")
    k2: Annotated[float, Field(ge=-100, le=100)] = Field(0.0, description="Radial r^4 coefficient; fisheye: "
                                                                           "theta^5.")
    p1: Annotated[float, Field(ge=-1, le=1)] = Field(0.0, description="Tangential (decentering) coefficient p1.")
    p2: Annotated[float, Field(ge=-1, le=1)] = Field(0.0, description="Tangential (decentering) coefficient p2.")
    k3: Annotated[float, Field(ge=-1000, le=1000)] = Field(0.0, description="Radial r^6 coefficient; fisheye: "
                                                                             "theta^7.")
    k4: Annotated[float, Field(ge=-1000, le=1000)] = Field(0.0, description="Fisheye theta^9 coefficient "
                                                                             "(kannala_brandt only).")

    @model_validator(mode="after")
    def _preset_or_coefficients(self):
        if self.preset is not None and any((self.k1, self.k2, self.p1, self.p2, self.k3, self.k4)):
            raise ValueError("give either a preset or coefficients k1, k2, p1, p2, k3, k4, not both")
        preset_model = None if self.preset is None else \
            "kannala_brandt" if self.preset in lens_math.FISHEYE_PRESETS else "brown_conrady"
        if self.model is not None and preset_model is not None and self.model != preset_model:
            raise Problem(("model",), f"preset {self.preset!r} is a {preset_model} calibration; got model "
                          f"{self.model!r}")
        if self.fisheye and (self.p1 or self.p2):
            raise Problem(("p1",), "kannala_brandt has no tangential terms; remove p1 and p2")
        if not self.fisheye and self.k4:
            raise Problem(("k4",), "is a kannala_brandt (fisheye) coefficient; set model: kannala_brandt")
        return self

    @property
    def fisheye(self) -> bool:
        return (self.model or ("kannala_brandt" if self.preset in lens_math.FISHEYE_PRESETS else None)) \
            == "kannala_brandt"

    @property
    def coefficients(self) -> tuple[float, float, float, float, float]:
        """[k1, k2, p1, p2, k3] (OpenCV order); zeros for a fisheye (see ``kannala_brandt``)."""
        if self.fisheye:
            return (0.0,) * 5
        if self.preset is not None:
            return lens_math.preset_distortion(self.preset)
        return (self.k1, self.k2, self.p1, self.p2, self.k3)

    @property
    def kannala_brandt(self) -> tuple[float, float, float, float] | None:
        """[k1, k2, k3, k4] of a fisheye (cv2.fisheye order), None for Brown-Conrady."""
        if not self.fisheye:
            return None
        if self.preset is not None:
            return tuple(lens_math.FISHEYE_PRESETS[self.preset]["kb"])
        return (self.k1, self.k2, self.k3, self.k4)


class GlassConfig(_Strict):
    """The lens glass: a catalogue name (Sellmeier equation), or n_d and V_d (Cauchy fit through n_d and
    n_F - n_C). A name may be given alone (``glass: N-BK7``) as shorthand for ``{name: N-BK7}``."""

    name: Literal[tuple(lens_math.GLASSES)] | None = Field(None, description="Catalogue glass (camsim.optics."
                                                                             "lens.GLASSES).")
    n_d: Annotated[float, Field(gt=1, lt=3)] | None = Field(None, description="Refractive index at 587.56 nm "
                                                                              "(d line), dimensionless.")
    V_d: Annotated[float, Field(gt=5, lt=150)] | None = Field(None, description="Abbe number (n_d - 1) / (n_F "
                                                                                "- n_C), dimensionless.")

    @model_validator(mode="after")
    def _name_or_constants(self):
        if (self.name is None) == (self.n_d is None or self.V_d is None):
            raise ValueError("give either a glass name or both n_d and V_d")
        return self

    @property
    def glass(self) -> str | tuple[float, float]:
        """What camsim.optics.lens takes: the name or (n_d, V_d)."""
        return self.name if self.name is not None else (self.n_d, self.V_d)


class ChromaticAberrationConfig(_Strict):
    """Chromatic aberration. Either part on makes the renderer trace one wavelength per ray (hero wavelength)."""

    glass: GlassConfig | Literal[tuple(lens_math.GLASSES)] | None = Field(
        None, description="Lens glass, longitudinal CA: f(lambda) = f_d (n_d - 1)/(n(lambda) - 1), the sensor "
                          "at d1 for 587.6 nm. A catalogue name (Sellmeier) or {n_d, V_d}; null: none.")
    lateral_ca_per_100nm: Annotated[float, Field(ge=-0.1, le=0.1)] = Field(
        0.0, description="Lateral CA: relative image magnification per 100 nm, m(lambda) = 1 + c (lambda - "
                         "587.6 nm) / 100 nm (e.g. 0.002: red 656 nm imaged 0.14 % larger than the d line).")

    @field_validator("glass", mode="after")
    @classmethod
    def _glass_shorthand(cls, glass):
        return GlassConfig(name=glass) if isinstance(glass, str) else glass


class VignettingStopConfig(_Strict):
    """Mechanical vignetting: a circular stop (lens hood, front barrel) in front of the lens."""

    radius_mm: Annotated[float, Field(gt=0, le=1e4)] = Field(description="Stop radius, millimetres.")
    distance_mm: Annotated[float, Field(gt=0, le=1e4)] = Field(description="Distance of the stop in front of "
                                                                           "the lens, millimetres.")


class CameraConfig(_Strict):
    """Thin-lens camera. Defaults: a 1/3-inch 1280x960 machine-vision camera with 3.75 um pixels (the pixel
    format of onsemi's AR0134 and Sony's ICX445) behind an 8 mm C-mount lens at f/4 focused at 0.6 m."""

    resolution: tuple[Annotated[int, Field(ge=16, le=65535)], Annotated[int, Field(ge=16, le=65535)]] = Field(
        sensor_defaults.RESOLUTION, description="Image size [width, height] in pixels (16-65535 each; the memory "
        "a run needs is checked against the machine's).")
    pixel_pitch_um: Annotated[float, Field(ge=0.1, le=1000)] | tuple[
        Annotated[float, Field(ge=0.1, le=1000)], Annotated[float, Field(ge=0.1, le=1000)]] = Field(
        sensor_defaults.PIXEL_PITCH_UM, description="Pixel pitch in micrometres (0.1-1000); [x, y] for "
        "non-square pixels.")
    focal_length_mm: Annotated[float, Field(ge=0.1, le=1e4)] = Field(8.0, description="Focal length f in "
                                                                                      "millimetres (0.1-10000).")
    f_number: FNumber = Field(
        4.0, description="f-number N (0.5, the limit of a lens in air, to 1000); aperture diameter A = f / N.")
    focus_distance_m: Annotated[float, Field(gt=0, le=1e6)] = Field(
        0.6, description="Object distance s in focus, metres from the lens; must exceed the focal length.")
    pinhole: bool = Field(False, description="Point aperture: everything sharp, same geometry as the thin lens.")
    principal_point_offset_px: tuple[float, float] = Field(
        (0.0, 0.0), description="Optical axis offset from the sensor centre ((W-1)/2, (H-1)/2), pixels; at most "
                                "the image width (x) and height (y).")
    circle_of_confusion_um: Annotated[float, Field(gt=0, le=1e4)] = Field(
        7.5, description="Acceptable circle of confusion for the depth of field in the ground truth, "
                         "micrometres.")
    diffraction: bool = Field(False, description="Convolve each rendered channel with the Airy PSF of the aperture "
                                                 "(working f-number N d1/f), weighted over wavelength by the "
                                                 "channel's response times the scene spectrum, before the sensor "
                                                 "samples it (exact for one illuminant on grey targets); a spectral "
                                                 "cube is convolved band by band.")
    distortion: DistortionConfig | Literal[tuple(lens_math.DISTORTION_PRESETS) + tuple(lens_math.FISHEYE_PRESETS)] \
        | None = Field(None, description="Lens distortion: coefficients {k1, k2, p1, p2, k3}, a fisheye {model: "
                                         "kannala_brandt, k1..k4} or a preset name (camsim.optics.lens."
                                         "DISTORTION_PRESETS, FISHEYE_PRESETS, each from a published calibration); "
                                         "null: none.")
    chromatic_aberration: ChromaticAberrationConfig | None = Field(None, description="Chromatic aberration.")
    vignetting_stop: VignettingStopConfig | None = Field(None, description="Optional mechanical vignetting "
                                                                          "stop; natural cos^4 is always on.")

    @field_validator("distortion", mode="after")
    @classmethod
    def _distortion_shorthand(cls, distortion):
        return DistortionConfig(preset=distortion) if isinstance(distortion, str) else distortion

    @property
    def distortion_coefficients(self) -> tuple[float, float, float, float, float]:
        """[k1, k2, p1, p2, k3] of ``distortion`` (zeros without one)."""
        return (0.0,) * 5 if self.distortion is None else self.distortion.coefficients

    @property
    def fisheye_coefficients(self) -> tuple[float, float, float, float] | None:
        """Kannala-Brandt [k1, k2, k3, k4] of a fisheye ``distortion``, else None."""
        return None if self.distortion is None else self.distortion.kannala_brandt

    @property
    def pitch_um(self) -> tuple[float, float]:
        p = self.pixel_pitch_um
        return (p, p) if isinstance(p, (int, float)) else tuple(p)

    @model_validator(mode="after")
    def _physics(self):
        if self.focus_distance_m * 1e3 <= self.focal_length_mm:
            raise Problem(("focus_distance_m",), f"must be beyond the focal length ({self.focal_length_mm:g} mm = "
                          f"{self.focal_length_mm / 1e3:g} m); got {self.focus_distance_m:g}")
        (w, h), (ox, oy) = self.resolution, self.principal_point_offset_px
        if abs(ox) > w or abs(oy) > h:
            raise Problem(("principal_point_offset_px",), f"must stay within the image size ({w}, {h}) px of the "
                          f"centre; got {[ox, oy]}")
        fisheye = self.fisheye_coefficients is not None
        if fisheye and (self.chromatic_aberration is not None or self.vignetting_stop is not None):
            raise Problem(("distortion",), "a kannala_brandt fisheye renders without chromatic_aberration and "
                          "vignetting_stop (not implemented for it); remove those")
        if fisheye or any(self.distortion_coefficients):
            px, py = self.pitch_um
            K = ThinLensCamera(self.focal_length_mm * 1e-3, self.f_number, self.focus_distance_m,
                               (px * 1e-6, py * 1e-6), (w, h), (ox, oy)).K
            problem = (lens_math.kb_invertibility_error(self.fisheye_coefficients, K, (w, h)) if fisheye else None) \
                or (lens_math.invertibility_error(self.distortion_coefficients, K, (w, h))
                    if any(self.distortion_coefficients) else None)
            if problem:
                raise Problem(("distortion",), problem)
        return self


class ShutterConfig(_Strict):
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


class AutoExposureConfig(_Strict):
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


class SensorConfig(_Strict):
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
            path = _config_file(name, info, "sensitivity file")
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


class IlluminationConfig(_Strict):
    """A distant light (directional emitter) with a colour-science illuminant spectrum."""

    illuminant: str = Field("D65", description="colour-science illuminant name (D65, A, D50, FL2, ...).")
    illuminance_lux: Annotated[float, Field(ge=0, le=1e6)] = Field(500.0, description="Illuminance on a surface "
                                                                                      "facing the light, lux (0: no "
                                                                                      "light; sunlight ~1e5).")
    direction: Direction = Field((0.0, 0.0, 1.0), description="Direction the light travels, world frame (+z "
                                                                "hits targets that face -z); not zero.")

    @field_validator("illuminant")
    @classmethod
    def _known_illuminant(cls, name):
        import colour

        if name not in colour.SDS_ILLUMINANTS:
            raise ValueError(f"unknown illuminant {name!r}; allowed: colour-science names such as D65, A, D50, "
                             "E, FL2, FL11, LED-B1")
        return name

    @field_validator("illuminance_lux")
    @classmethod
    def _not_vanishing(cls, lux):
        if 0 < lux < 1e-6:
            raise ValueError(f"must be 0 (no light) or at least 1e-6 lux (starlight is 1e-4; the render's float32 "
                             f"spectra vanish below); got {lux:g}")
        return lux

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, direction):
        return _nonzero_vector(direction)


Coordinate = Annotated[float, Field(ge=-1e6, le=1e6)]
Place = tuple[Coordinate, Coordinate, Coordinate]
Angle = Annotated[float, Field(ge=-3600, le=3600)]


class _Placed(_Strict):
    position_m: Place = Field((0.0, 0.0, 0.0), description="Origin of the target frame in the world, metres.")
    rotation_deg: tuple[Angle, Angle, Angle] = Field((0.0, 0.0, 0.0), description="Rotation about world x, y, z "
                                                                                  "(applied x first), deg.")
    velocity_m_per_s: tuple[Annotated[float, Field(ge=-1e4, le=1e4)], Annotated[float, Field(ge=-1e4, le=1e4)],
                            Annotated[float, Field(ge=-1e4, le=1e4)]] = Field(
        (0.0, 0.0, 0.0), description="Velocity during the exposure, world frame, m/s (rendered in "
                                     "motion.subframes sub-frames).")


Reflectance = Annotated[float, Field(ge=0, le=1)]
Size = Annotated[float, Field(gt=0, le=1e4)]


class CheckerboardTarget(_Placed):
    """Printed checkerboard; inner corner (i, j) at (i, j) * square in its frame, face towards -z."""

    type: Literal["checkerboard"]
    inner_corners: tuple[Annotated[int, Field(ge=2, le=200)], Annotated[int, Field(ge=2, le=200)]] = Field(
        (9, 6), description="Inner corners [columns, rows]; one even and one odd make the orientation unique.")
    square_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(25.0, description="Square size, millimetres.")
    margin_squares: Annotated[int, Field(ge=1, le=100)] = Field(1, description="White border width, in squares.")
    white_reflectance: Reflectance = Field(0.85, description="Diffuse reflectance of the white squares (flat).")
    black_reflectance: Reflectance = Field(0.04, description="Diffuse reflectance of the black squares (flat).")


class EmitterTarget(_Placed):
    """A uniform Lambertian emitter (flat field, light box) facing -z of its frame."""

    type: Literal["emitter"]
    size_m: tuple[Size, Size] = Field((1.0, 1.0), description="Width and height, metres.")
    illuminant: str = Field("D65", description="colour-science illuminant giving the spectrum.")
    luminance_cd_m2: Annotated[float, Field(ge=1e-6, le=1e9)] = Field(100.0, description="Luminance, cd/m^2 "
                                                                                         "(1e-6 to 1e9).")

    _known_illuminant = field_validator("illuminant")(IlluminationConfig._known_illuminant.__func__)


class ColorCheckerTarget(_Placed):
    """The 24-patch ColorChecker (6 columns x 4 rows, dark skin top-left, face towards -z of its frame, centred on
    its origin): each patch a diffuse rectangle with the chart's spectral reflectance from colour-science."""

    type: Literal["colorchecker"]
    chart: Literal["BabelColor Average", "ColorChecker N Ohta"] = Field(
        "BabelColor Average", description="colour-science spectral reflectance set (colour.SDS_COLOURCHECKERS).")
    patch_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(40.0, description="Patch side, millimetres.")
    gap_mm: Annotated[float, Field(ge=0, le=1e5)] = Field(7.0, description="Gap between patches, millimetres.")
    border_mm: Annotated[float, Field(ge=0, le=1e5)] = Field(12.0, description="Board border around the patches, "
                                                                               "mm.")
    background_reflectance: Reflectance = Field(
        0.03, description="Diffuse reflectance of the (black) board between the patches (flat).")


class EdgeTarget(_Placed):
    """A straight reflectance edge (the slanted-edge target of ISO 12233, and the blur-circle target): a
    rectangle facing -z of its frame, dark on the side x < y tan(edge_angle) and bright on the other."""

    type: Literal["edge"]
    size_m: tuple[Size, Size] = Field((0.2, 0.2), description="Width and height, metres.")
    edge_angle_deg: Annotated[float, Field(gt=-45, lt=45)] = Field(
        5.0, description="Angle of the edge from the target's y axis, degrees, through its centre; the rectangle "
                         "stays axis-aligned (a few degrees: the slanted edge of ISO 12233).")
    dark_reflectance: Reflectance = Field(0.05, description="Diffuse reflectance of the dark half (x < 0, flat).")
    bright_reflectance: Reflectance = Field(0.8, description="Diffuse reflectance of the bright half (x > 0, "
                                                             "flat).")


class _CodedBoard(_Placed):
    """What the coded boards share: a white border and flat black and white reflectances."""

    margin_mm: Annotated[float, Field(ge=0, le=1e5)] = Field(10.0, description="White border, millimetres (rounded "
                                                                               "to whole texels).")
    white_reflectance: Reflectance = Field(0.85, description="Diffuse reflectance of white (flat).")
    black_reflectance: Reflectance = Field(0.04, description="Diffuse reflectance of black (flat).")


class CharucoTarget(_CodedBoard):
    """OpenCV ChArUco board (cv2.aruco.CharucoBoard, OpenCV >= 4.6 layout; camsim.optics.boards): squares of side
    square_mm, the top-left one black, ArUco markers in the white squares; origin at the top-left outer corner,
    chessboard corner ids row by row. Drawn exactly: the marker cells must fall on whole texels."""

    type: Literal["charuco"]
    squares: tuple[Annotated[int, Field(ge=3, le=100)], Annotated[int, Field(ge=3, le=100)]] = Field(
        (10, 7), description="Squares [columns, rows] (OpenCV's squaresX, squaresY).")
    square_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(25.0, description="Square side, millimetres.")
    marker_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(18.75, description="Marker side, millimetres "
                                                                                "(less than square_mm).")
    dictionary: Literal[tuple(board_geometry.ARUCO_DICTIONARIES)] = Field(
        "DICT_4X4_50", description="OpenCV predefined ArUco dictionary of the markers.")
    first_id: Annotated[int, Field(ge=0, le=100000)] = Field(0, description="Id of the first marker.")

    @model_validator(mode="after")
    def _drawable(self):
        if not self.marker_mm < self.square_mm:
            raise Problem(("marker_mm",), f"must be less than square_mm ({self.square_mm:g}); got {self.marker_mm:g}")
        bits, size = board_geometry.ARUCO_DICTIONARIES[self.dictionary]
        need = self.first_id + board_geometry.charuco_marker_count(self.squares)
        if need > size:
            raise Problem(("squares",), f"needs marker ids up to {need - 1}; {self.dictionary} has {size} (ids "
                          f"0-{size - 1}): use fewer squares, a lower first_id or a larger dictionary")
        if board_geometry.charuco_texels_per_square(self.square_mm, self.marker_mm, bits) is None:
            raise Problem(("marker_mm",), f"marker_mm / square_mm = {self.marker_mm / self.square_mm:.6g} puts the "
                          f"marker's {bits + 2} cells off whole texels (up to {board_geometry.MAX_TEXELS} per square); "
                          "use a simple ratio such as 0.75 or 0.8")
        return self


class AprilGridTarget(_CodedBoard):
    """Kalibr's AprilGrid of AprilTag 36h11 tags (camsim.optics.boards: Kalibr's point order and coordinates, in
    camsim's frame (X, -Y, 0) with tag 0 at the bottom-left). Detected with OpenCV's DICT_APRILTAG_36h11."""

    type: Literal["aprilgrid"]
    tags: tuple[Annotated[int, Field(ge=1, le=100)], Annotated[int, Field(ge=1, le=100)]] = Field(
        (6, 5), description="Tags [columns, rows] (Kalibr's tagCols, tagRows).")
    tag_size_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(30.0, description="Tag side edge to edge of its "
                                                                                 "black border (Kalibr's tagSize), mm.")
    tag_spacing: Annotated[float, Field(gt=0, le=10)] = Field(0.3, description="Gap between tags as a fraction of "
                                                                               "the tag size (Kalibr's tagSpacing).")
    first_id: Annotated[int, Field(ge=0, le=586)] = Field(0, description="Id of tag 0 (36h11 has ids 0-586).")
    corner_squares: bool = Field(False, description="Draw Kalibr's black squares in the gaps' crossings. They touch "
                                                    "the tag corners: OpenCV's detector finds the tags when they are "
                                                    "large in the image and loses most when small (fisheye).")

    @model_validator(mode="after")
    def _drawable(self):
        count = self.tags[0] * self.tags[1]
        size = board_geometry.ARUCO_DICTIONARIES[board_geometry.APRILGRID_DICTIONARY][1]
        if self.first_id + count > size:
            raise Problem(("tags",), f"needs tag ids up to {self.first_id + count - 1}; AprilTag 36h11 has ids "
                          f"0-{size - 1}")
        if board_geometry.aprilgrid_texels_per_cell(self.tag_spacing) is None:
            raise Problem(("tag_spacing",), f"{self.tag_spacing:g} x 8 cells is not a whole number of texels (up to "
                          f"{board_geometry.MAX_TEXELS} per cell); use a ratio such as 0.25 or 0.3")
        return self


Target = Annotated[Union[CheckerboardTarget, EmitterTarget, ColorCheckerTarget, EdgeTarget, CharucoTarget,
                         AprilGridTarget], Field(discriminator="type")]
TARGET_TYPES = {"checkerboard": CheckerboardTarget, "emitter": EmitterTarget, "colorchecker": ColorCheckerTarget,
                "edge": EdgeTarget, "charuco": CharucoTarget, "aprilgrid": AprilGridTarget}
CORNER_TARGETS = ("checkerboard", "charuco", "aprilgrid")


def _safe_name(name: str | None) -> str | None:
    if name is not None and not SAFE_NAME.fullmatch(name):
        raise ValueError(f"{name!r} is not a usable name; a name is {SAFE_NAME_RULE}")
    return name


class PoseConfig(_Strict):
    """One camera pose: a position and either a point to look at or yaw/pitch/roll."""

    name: str | None = Field(None, description="View name (default view_NNN): " + SAFE_NAME_RULE + "; unique.",
                             json_schema_extra={"pattern": f"^{SAFE_NAME.pattern}$"})
    position_m: Place = Field(description="Camera (lens) position in the world, metres.")
    look_at_m: Place | None = Field(None, description="Point the optical axis passes through.")
    up: Direction = Field((0.0, -1.0, 0.0), description="World direction that appears up in the image (look_at); not "
                                                   "parallel to the view.")
    yaw_pitch_roll_deg: tuple[Angle, Angle, Angle] | None = Field(
        None, description="Yaw about camera y, pitch about x, roll about z, degrees, from axes aligned with the "
                          "world.")

    @field_validator("name")
    @classmethod
    def _safe(cls, name):
        return _safe_name(name)

    @model_validator(mode="after")
    def _one_orientation(self):
        if (self.look_at_m is None) == (self.yaw_pitch_roll_deg is None):
            raise ValueError("give exactly one of look_at_m or yaw_pitch_roll_deg")
        if self.look_at_m is not None:
            view = np.subtract(self.look_at_m, self.position_m)
            if not np.linalg.norm(view) > 1e-9:
                raise Problem(("look_at_m",), "equals position_m")
            if np.linalg.norm(np.cross(view / np.linalg.norm(view), self.up)) < 1e-9:  # as poses.look_at
                raise Problem(("up",), f"must not be zero or parallel to the view direction {view.tolist()}")
        return self

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of this pose (world to camera, OpenCV axes): look-at or yaw/pitch/roll."""
        if self.look_at_m is not None:
            return poses.look_at(self.position_m, self.look_at_m, self.up)
        return poses.yaw_pitch_roll(self.position_m, self.yaw_pitch_roll_deg)


class GenerateViews(_Strict):
    """Random views around the first checkerboard target, reproducible from the run seed."""

    count: Annotated[int, Field(ge=1, le=500)] = Field(12, description="Number of views.")
    distance_m: tuple[Annotated[float, Field(gt=0, le=1e4)], Annotated[float, Field(gt=0, le=1e4)]] = Field(
        (0.45, 0.75), description="Camera distance range [min, max], metres.")
    max_tilt_deg: Annotated[float, Field(ge=0, lt=80)] = Field(40.0, description="Largest angle between the "
                                                                                  "view axis and the target normal.")
    max_roll_deg: Annotated[float, Field(ge=0, le=180)] = Field(15.0, description="Largest roll, degrees.")
    look_at_jitter_m: Annotated[float, Field(ge=0, le=1e3)] = Field(0.02, description="Aim point jitter, metres.")
    margin_px: Annotated[float, Field(ge=0, le=1e4)] = Field(20.0, description="Keep the checkerboard's squares "
                                                                               "this far inside the image, pixels.")
    coverage: bool = Field(False, description="Aim for corners over the whole image: each view is the best of 16 "
                                              "random ones, the one adding the most coverage_grid cells no "
                                              "earlier view put corners in (greedy set cover).")
    coverage_grid: tuple[Annotated[int, Field(ge=1, le=100)], Annotated[int, Field(ge=1, le=100)]] = Field(
        (8, 6), description="Cells [columns, rows] over the image for coverage and its report.")
    min_visible_fraction: Annotated[float, Field(gt=0, le=1)] | None = Field(
        None, description="ChArUco/AprilGrid: least fraction of the board's corners inside the image (partly "
                          "visible boards; default 0.5); a checkerboard is always whole (1).")

    @model_validator(mode="after")
    def _ordered(self):
        if self.distance_m[0] > self.distance_m[1]:
            raise Problem(("distance_m",), f"must be [min, max]; got {list(self.distance_m)}")
        return self


class ViewsConfig(_Strict):
    poses: list[PoseConfig] | None = Field(None, description="Explicit camera poses (1-500).", max_length=500)
    generate: GenerateViews | None = Field(None, description="Generated poses (used when poses is absent).")

    @model_validator(mode="after")
    def _one_source(self):
        if (self.poses is None) == (self.generate is None):
            raise ValueError("give exactly one of views.poses or views.generate")
        if self.poses is not None and not self.poses:
            raise Problem(("poses",), "is empty; give at least one pose")
        seen: dict[str, int] = {}
        for i, p in enumerate(self.poses or []):
            name = (p.name or f"view_{i:03d}").lower()  # file names: unique also on case-insensitive disks
            if name in seen:
                raise Problem(("poses", i, "name"), f"{p.name or name!r} is already the name of views.poses"
                              f"[{seen[name]}]; view names must be unique (case-insensitively: they name files)")
            if name.endswith("_spectral"):
                raise Problem(("poses", i, "name"), "must not end in '_spectral' (render/NAME_spectral.exr is the "
                              "spectral cube of view NAME)")
            seen[name] = i
        return self


class SpectralCubeConfig(_Strict):
    bands: Annotated[int, Field(ge=1, le=200)] = Field(30, description="Number of equal-width bands.")
    range_nm: tuple[Annotated[float, Field(ge=360, le=830)], Annotated[float, Field(ge=360, le=830)]] = Field(
        (400.0, 700.0), description="Wavelength range, nm (within Mitsuba's 360-830 nm).")
    spp: Annotated[int, Field(ge=1, le=65536)] = Field(64, description="Samples per pixel for the cube (it needs "
                                                                       "more; one pass).")

    @model_validator(mode="after")
    def _ordered(self):
        if self.range_nm[0] >= self.range_nm[1]:
            raise Problem(("range_nm",), f"must be [low, high]; got {list(self.range_nm)}")
        return self


class IntegratorConfig(_Strict):
    """Mitsuba's light transport: ``direct`` (one bounce: exact for camsim's flat targets under its directional
    light), ``path`` (unidirectional path tracing, interreflection) or ``volpath`` (path tracing through media)."""

    type: Literal["auto", "direct", "path", "volpath"] = Field(
        "auto", description="auto: path with a scene: block, else direct.")
    max_depth: Annotated[int, Field(ge=-1, le=1024)] = Field(
        8, description="Longest path, in vertices (Mitsuba's max_depth; -1 unbounded; path and volpath).")
    rr_depth: Annotated[int, Field(ge=1, le=1024)] = Field(
        5, description="Depth at which Russian roulette starts ending paths (path and volpath).")


class RenderConfig(_Strict):
    spp: Annotated[int, Field(ge=1, le=65536)] | Literal["auto"] = Field(
        32, description="Samples per pixel for the channel integrals, the total of both passes when noise_budget "
        "is on (each pass must be a count the sampler uses as it is: stratified a square, ldsampler a power of 4, "
        "multijitter a product a x b with a = floor(sqrt(n)); any for auto and independent); auto: the fewest that "
        "keep the render's Monte Carlo variance below 10 % of the photon shot-noise variance at mid-grey "
        "(camsim.noise_budget).")
    noise_budget: bool = Field(True, description="Render each view as two independent half-spp passes (their "
                               "mean is the film) and report render variance / shot-noise variance at mid-grey per "
                               "view, warning above 10 % (always on with spp: auto).")
    max_spp: Annotated[int, Field(ge=2, le=65536)] = Field(1024, description="Upper limit of spp: auto.")
    sampler: Literal["auto", "independent", "stratified", "multijitter", "ldsampler"] = Field(
        "auto", description="Mitsuba sampler. auto: multijitter where the dimensions the render reads are "
        "independent (from 16 samples per pass under camsim's distant light, 20 with area lights and the direct "
        "integrator, 36 for path and volpath), else independent; multijitter below those counts warns. stratified "
        "and ldsampler correlate their dimensions and are refused (biases measured: camsim.renderer.render).")
    variant: Literal["auto", "llvm_ad_spectral", "cuda_ad_spectral"] = Field(
        "auto", description="Mitsuba variant; auto picks CUDA when a GPU is usable.")
    wavelength_step_nm: Annotated[float, Field(ge=0.1, le=20)] = Field(5.0, description="Tabulation step of "
                                                                                        "spectra, nm (0.1-20).")
    spectral_cube: SpectralCubeConfig | None = Field(None, description="Also write an N-band spectral radiance "
                                                                       "cube (OpenEXR, Fichet et al. 2021 layout).")
    integrator: IntegratorConfig = Field(IntegratorConfig(), description="Light transport (Mitsuba integrator).")

    @model_validator(mode="after")
    def _sample_counts(self):
        from camsim.renderer.render import BIASED, sample_count_problem

        def counts(n):  # a biased sampler is refused above 1 per pass (Config.sampler_problems): no count advice
            return None if self.sampler in BIASED and n > 1 else sample_count_problem(self.sampler, n)

        if self.spp != "auto":
            passes = 2 if self.noise_budget else 1
            if self.spp % passes:
                raise Problem(("spp",), f"must be even with noise_budget on (two passes of spp/2); got {self.spp}")
            problem = counts(self.spp // passes)
            if problem:
                per = " per pass (noise_budget: two passes of spp/2)" if passes == 2 else ""
                raise Problem(("spp",), f"{self.spp} gives {self.spp // passes}{per}, but {problem}")
        if self.spectral_cube is not None:
            problem = counts(self.spectral_cube.spp)
            if problem:
                raise Problem(("spectral_cube", "spp"), f"{self.spectral_cube.spp}: {problem}")
        return self


EXIF_DATETIME = r"^\d{4}:\d\d:\d\d \d\d:\d\d:\d\d$"  # EXIF 2.3 DateTimeOriginal, 'YYYY:MM:DD HH:MM:SS'
DEFAULT_DATETIME_ORIGINAL = "2000:01:01 00:00:00"


class OutputConfig(_Strict):
    radiance_exr: bool = Field(True, description="Write the rendered channel integrals as OpenEXR.")
    raw_png: bool = Field(True, description="Write the raw mosaic as 16-bit PNG (the sRGB PNG is always written).")
    dng: bool = Field(True, description="Write the raw mosaic as a DNG per view (raw/view_NNN.dng; Bayer CFAs, "
                                        "at least 22x22 px, which camera-raw readers need).")
    truth_maps: bool | None = Field(
        None, description="Write per-pixel truth per view (truth/view_NNN_truth.exr: depth along the optical axis, "
        "ray length, normal, shape index and blur-circle diameter of the chief ray through each pixel centre); "
        "default on with a scene: block, off for the targets alone (their geometry is in camera.json).")
    datetime_original: str = Field(
        DEFAULT_DATETIME_ORIGINAL, description="The DNGs' EXIF DateTimeOriginal, 'YYYY:MM:DD HH:MM:SS' (colons, "
        "not dashes); a fixed default so that a rerun writes the same bytes.",
        json_schema_extra={"pattern": EXIF_DATETIME})

    @field_validator("datetime_original")
    @classmethod
    def _exif_datetime(cls, value):
        import datetime

        try:
            if not re.fullmatch(EXIF_DATETIME, value):
                raise ValueError
            datetime.datetime.strptime(value, "%Y:%m:%d %H:%M:%S")
        except ValueError:
            raise ValueError(f"must be a date and time 'YYYY:MM:DD HH:MM:SS' (EXIF DateTimeOriginal), e.g. "
                             f"{DEFAULT_DATETIME_ORIGINAL!r}; got {value!r}") from None
        return value


class CalibrationConfig(_Strict):
    enabled: bool = Field(True, description="Calibrate the camera from the rendered checkerboard views.")
    detector: Literal["sb", "classic"] = Field("sb", description="Corner detector.")
    fix_aspect_ratio: bool = Field(False, description="Constrain fx / fy.")
    per_channel: bool = Field(False, description="Also calibrate the raw R, G, B planes separately and report "
                                                 "their relative magnification (lateral chromatic aberration).")
    model: Literal["auto", "k1k2", "k1k2p1p2", "k1k2p1p2k3", "rational", "thin_prism", "fisheye"] = Field(
        "auto", description="Distortion model fitted (calibrate.models): k1k2, k1k2p1p2, k1k2p1p2k3 (OpenCV's 5 "
                            "coefficients), rational (k1-k6, p1, p2), thin_prism (5 coefficients + s1-s4), fisheye "
                            "(Kannala-Brandt k1-k4, cv2.fisheye); auto: the model of least BIC among those whose every "
                            "parameter the data determine (stated in the summary): the Brown-Conrady ones, and "
                            "fisheye too when a corner lies 60 degrees or more off axis under a fisheye fit (the "
                            "data's, never the truth's, field of view).")
    fix: list[Literal["cx", "cy", "k1", "k2", "k3", "k4", "k5", "k6", "p1", "p2", "s1", "s2", "s3", "s4"]] = Field(
        [], description="Parameters held fixed (no std, excluded from the covariance): distortion coefficients at "
                        "0, cx with cy at the image centre; p1 only with p2 and s1-s4 together (OpenCV's rule); "
                        "each must be free in the model (with auto: in one of its candidates).", max_length=14)

    @model_validator(mode="after")
    def _fix_fits_model(self):
        from camsim.calibrate import models

        if len(set(self.fix)) != len(self.fix):
            raise Problem(("fix",), f"names a parameter twice: {list(self.fix)}")
        if self.model == "fisheye" and self.fix_aspect_ratio:
            raise Problem(("fix_aspect_ratio",), "the fisheye model (cv2.fisheye.calibrate) cannot fix the aspect "
                          "ratio; set it to false or choose another calibration.model")
        candidates = models.AUTO_CANDIDATES if self.model == "auto" else (self.model,)
        try:
            if self.model == "auto":
                every = set().union(*(models.fixable(models.get(c)) for c in candidates))
                bad = [n for n in self.fix if n not in every]
                if bad:
                    raise ValueError(f"cannot fix {', '.join(bad)}: not in any model auto chooses from")
                for n in self.fix:
                    missing = [m for m in models.FIX_GROUPS.get(n, ()) if m not in self.fix]
                    if missing:
                        raise ValueError(f"{n} can only be fixed together with {', '.join(missing)}")
            else:
                models.check_fix(models.get(self.model), self.fix)
        except ValueError as exc:
            raise Problem(("fix",), f"{exc} (calibration.model is {self.model})") from None
        return self


class PipelineConfig(_Strict):
    """How each view is developed (sensor/pipeline.py): the steps in order, each a small function."""

    demosaic: str = Field("opencv", description="Demosaicing method, a key of sensor.demosaic.METHODS: bilinear, "
                                                "opencv, opencv_ea, opencv_vng, malvar2004, menon2007, libraw_ahd, "
                                                "libraw_dcb, libraw_dht, libraw_aahd, libraw_vng, libraw_ppg, "
                                                "generic.")
    steps: list[dict] | None = Field(None, description="Explicit step list, e.g. [{step: black_level}, {step: "
                                                        "white_balance, method: as_shot}, {step: demosaic}, "
                                                        "{step: colour_correction, method: sensitivities}, "
                                                        "{step: srgb_png}]; default: that list (for a mono sensor "
                                                        "black_level, demosaic, srgb_png), with the highlights "
                                                        "step of pipeline.highlights.", max_length=64)
    highlights: Literal["clip", "blend", "reconstruct"] = Field(
        "clip", description="What white balance does to clipped raw values (else clipped whites turn magenta), "
                            "after dcraw's -H: clip (-H 0): every white-balanced value clipped at the smallest "
                            "white-balanced saturation level L (the most every channel can record), so saturated "
                            "pixels become neutral; values below L stay as they are; blend (-H 2): pixels above L "
                            "keep their lightness and take the chroma of their values clipped at L; reconstruct: "
                            "clipped channels rebuilt from the unclipped ones with the colour ratios of the "
                            "unclipped surroundings, neutral where every channel clipped. A "
                            "highlights step goes right after white_balance (clip) or after demosaic (blend, "
                            "reconstruct), also into a pipeline.steps list that has white_balance and no "
                            "highlights step of its own.")
    chart_correction: str | None = Field(
        None, description="colour_correction.json written by `camsim calibrate colour` (white-balance gains, 3x3 "
                          "and root-polynomial matrices) for the steps with method: chart; relative to the "
                          "config's folder.")

    @field_validator("demosaic")
    @classmethod
    def _known_method(cls, name):
        from camsim.sensor.demosaic import METHODS

        if name not in METHODS:
            raise ValueError(f"unknown demosaic method {name!r}; allowed: {', '.join(sorted(METHODS))}")
        return name

    @field_validator("steps")
    @classmethod
    def _known_steps(cls, steps):
        from camsim.sensor import pipeline

        if steps is not None:
            try:
                pipeline.validate_steps(steps)
            except pipeline.StepError as exc:
                raise Problem((exc.index,) + exc.key, str(exc)) from None
        return steps

    @field_validator("chart_correction")
    @classmethod
    def _chart_file(cls, name, info: ValidationInfo):
        if name is None:
            return None
        path = _config_file(name, info, "chart correction")
        read_chart_correction(path)
        return str(path)

    @model_validator(mode="after")
    def _chart_steps_need_file(self):
        uses_chart = [i for i, step in enumerate(self.steps or []) if step.get("method") == "chart"]
        if uses_chart and self.chart_correction is None:
            raise Problem(("steps", uses_chart[0], "method"), "chart needs pipeline.chart_correction (a "
                          "colour_correction.json from camsim calibrate colour)")
        own = [(i, step.get("mode", "clip")) for i, step in enumerate(self.steps or [])
               if step.get("step") == "highlights"]
        if own and "highlights" in self.model_fields_set and own[0][1] != self.highlights:
            raise Problem(("highlights",), f"is {self.highlights}, but pipeline.steps[{own[0][0]}] is a highlights "
                          f"step with mode {own[0][1]}; set one of them")
        return self


def read_chart_correction(path: str | Path) -> dict:
    """A colour_correction.json: {"wb_gains": [3] > 0, "ccm": 3x3, "root_polynomial": 3x6}, finite; ValueError."""
    try:
        data = jsonio.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a colour_correction.json ({str(exc).splitlines()[0]})") from None
    shapes = {"wb_gains": (3,), "ccm": (3, 3), "root_polynomial": (3, 6)}
    if not isinstance(data, dict) or set(data) != set(shapes):
        raise ValueError(f"{path}: a colour_correction.json has the keys {sorted(shapes)}")
    for key, shape in shapes.items():
        try:
            value = np.asarray(data[key], dtype=np.float64)
        except (TypeError, ValueError):
            value = np.zeros(0)
        if value.shape != shape or not np.all(np.isfinite(value)) or (key == "wb_gains" and np.any(value <= 0)):
            raise ValueError(f"{path}: {key} must be {' x '.join(map(str, shape))} finite numbers"
                             + (" > 0" if key == "wb_gains" else ""))
    return data


class CameraMotionConfig(_Strict):
    """Camera motion during the exposure (t = 0 when row 0 opens): velocities, or a second pose reached at
    end_time_s (constant-rate slerp of the rotation, linear in position)."""

    linear_velocity_m_per_s: tuple[Annotated[float, Field(ge=-1e4, le=1e4)], Annotated[float, Field(ge=-1e4, le=1e4)],
                                   Annotated[float, Field(ge=-1e4, le=1e4)]] = Field(
        (0.0, 0.0, 0.0), description="Velocity of the lens centre, world frame, m/s.")
    angular_velocity_deg_per_s: tuple[Annotated[float, Field(ge=-1e5, le=1e5)],
                                      Annotated[float, Field(ge=-1e5, le=1e5)],
                                      Annotated[float, Field(ge=-1e5, le=1e5)]] = Field(
        (0.0, 0.0, 0.0), description="Angular velocity about the camera's own axes (x right, y down, z forward), "
                                     "deg/s.")
    end_pose: PoseConfig | None = Field(None, description="Pose at end_time_s (instead of velocities); the view's "
                                                          "pose is the pose at t = 0.")
    end_time_s: Annotated[float, Field(gt=0, le=3600)] | None = Field(None, description="Time of end_pose, seconds "
                                                                                        "(default: the exposure "
                                                                                        "time).")

    @model_validator(mode="after")
    def _one_description(self):
        moving = any(self.linear_velocity_m_per_s) or any(self.angular_velocity_deg_per_s)
        if self.end_pose is not None and moving:
            raise Problem(("end_pose",), "give either velocities or end_pose, not both")
        if self.end_time_s is not None and self.end_pose is None:
            raise Problem(("end_time_s",), "needs end_pose")
        return self


class MotionConfig(_Strict):
    camera: CameraMotionConfig = Field(CameraMotionConfig(), description="Camera motion during the exposure.")
    subframes: Annotated[int, Field(ge=1, le=1024)] = Field(
        1, description="Sub-frames for moving targets (targets[].velocity_m_per_s): objects are placed at each "
                       "sub-frame's mid-time; camera motion is continuous within each.")


class FlatFieldConfig(_Strict):
    """EMVA 1288 flat-field sequence (``camsim calibrate radiometric``). The uniform emitter is rendered once and
    the irradiation series is made by the exposure time (exact for a uniform, constant source); exposure times
    are fractions of the time t_sat at which the mean signal reaches the full well (the lab's metering)."""

    levels: Annotated[int, Field(ge=8, le=400)] = Field(
        60, description="Exposures spaced linearly up to linear_fill x t_sat (a frame pair and a dark pair each).")
    linear_fill: Annotated[float, Field(gt=0, le=1)] = Field(0.9, description="Upper end of the linear series, "
                                                                              "fraction of t_sat.")
    saturation_levels: Annotated[int, Field(ge=0, le=400)] = Field(
        40, description="Extra exposures between linear_fill and max_fill x t_sat (finer saturation point).")
    max_fill: Annotated[float, Field(gt=1, le=3)] = Field(1.2, description="Longest exposure, fraction of t_sat.")
    spatial_frames: Annotated[int, Field(ge=2, le=400)] = Field(
        16, description="Frames averaged for the non-uniformity (at spatial_fill, and as many dark frames).")
    spatial_fill: Annotated[float, Field(gt=0, lt=1)] = Field(0.5, description="Exposure of the spatial frames, "
                                                                               "fraction of t_sat.")


class MeterConfig(_Strict):
    """A virtual lux meter: every light in the scene is scaled so that it reads ``illuminance_lux``."""

    position_m: Place = Field(description="Where the meter sits, metres (world frame, as targets and views).")
    normal: Direction = Field(description="The way the meter faces (its receiving side); not zero.")
    illuminance_lux: Annotated[float, Field(gt=0, le=1e6)] = Field(description="What it must read, lux.")

    @field_validator("normal")
    @classmethod
    def _nonzero(cls, normal):
        return _nonzero_vector(normal)


class SceneEmittersConfig(_Strict):
    """Absolute radiometry of a scene file's lights (their values are unitless in most files)."""

    meter: MeterConfig | None = Field(None, description="Scale every light so a lux meter reads a given "
                                                        "illuminance (measured in the spectral variant, V(lambda)).")
    scale: Annotated[float, Field(gt=0, le=1e30)] | None = Field(
        None, description="Take the scene's emitted radiance as W m^-2 sr^-1 nm^-1 times this factor.")

    @model_validator(mode="after")
    def _one(self):
        if self.meter is not None and self.scale is not None:
            raise ValueError("give either meter or scale, not both")
        return self


class SceneConfig(_Strict):
    """A Mitsuba 3 scene to put the camera in (camsim replaces its sensor, film, sampler and integrator)."""

    file: str | None = Field(None, description="Mitsuba 3 XML scene, relative to the config's folder (its meshes, "
                                               "textures and includes relative to the XML, as Mitsuba does).")
    builtin: Literal["cornell_box"] | None = Field(None, description="A scene Mitsuba ships: cornell_box "
                                                                     "(mi.cornell_box()).")
    mitsuba_dict: dict[str, Any] | None = Field(None, description="A scene in mi.load_dict form ({'type': 'scene', "
                                                                 "...}); from the Python API, where its entries "
                                                                 "may hold Mitsuba objects (transforms).")
    unit_m: Annotated[float, Field(ge=1e-6, le=1e3)] = Field(
        1.0, description="Length of one scene unit, metres (0.01 for a scene in centimetres), from a micrometre to a "
                         "kilometre: camsim's metres become 1 / unit_m scene units in Mitsuba's float32 geometry.")
    camera_from_scene: bool = Field(False, description="Take the view (and the focus distance, when the scene "
                                                       "sets one) from the scene's own sensor instead of views:.")
    emitters: SceneEmittersConfig = Field(SceneEmittersConfig(), description="Absolute units for its lights "
                                                                             "(default: scale 1).")

    @field_validator("file")
    @classmethod
    def _exists(cls, value, info: ValidationInfo):
        return None if value is None else str(_config_file(value, info, "scene file"))

    @field_validator("mitsuba_dict")
    @classmethod
    def _scene_dict(cls, value):
        if value is not None and value.get("type") != "scene":
            raise ValueError("a mi.load_dict scene: its 'type' must be 'scene'")
        return value

    @field_serializer("mitsuba_dict")
    def _plain(self, value):
        return None if value is None else _plain_data(value)

    @model_validator(mode="after")
    def _one_source(self):
        if sum(v is not None for v in (self.file, self.builtin, self.mitsuba_dict)) != 1:
            raise ValueError("give one of a scene file:, a builtin: scene or a mitsuba_dict:")
        return self

    @property
    def source(self) -> str:
        """The scene's name in messages and records."""
        return self.file or self.builtin or "mitsuba_dict"


class RigCameraConfig(_Strict):
    """One camera of a rig: its pose relative to the first camera and what differs from the config's camera:
    and sensor: blocks."""

    name: str = Field(description="Camera name (its output folder): " + SAFE_NAME_RULE + "; unique in the rig.",
                      json_schema_extra={"pattern": f"^{SAFE_NAME.pattern}$"})
    position_m: Place = Field((0.0, 0.0, 0.0), description="Lens centre in the FIRST camera's frame (OpenCV: x "
                                                          "right, y down, z forward), metres; the first: 0.")
    yaw_pitch_roll_deg: tuple[Angle, Angle, Angle] = Field(
        (0.0, 0.0, 0.0), description="Orientation in the first camera's frame: yaw about y, pitch about x, roll "
                                     "about z, degrees (as a view's yaw_pitch_roll_deg); the first: 0.")
    camera: dict[str, Any] = Field({}, description="camera: keys that differ from the config's (focal_length_mm, "
                                                    "distortion, ...).")
    sensor: dict[str, Any] = Field({}, description="sensor: keys that differ from the config's (no preset).")

    @field_validator("name")
    @classmethod
    def _safe(cls, name):
        return _safe_name(name)


class RigConfig(_Strict):
    """Cameras with known extrinsics: every view renders every camera, each camera is calibrated on its own and
    the extrinsics are recovered (camsim.rig)."""

    cameras: list[RigCameraConfig] = Field(min_length=2, max_length=8, description="The cameras; the first is "
                                           "the rig's reference (views: give its poses).")

    @model_validator(mode="after")
    def _reference_and_names(self):
        first = self.cameras[0]
        if any(first.position_m) or any(first.yaw_pitch_roll_deg):
            raise Problem(("cameras", 0), "the first camera is the rig's frame: position_m and yaw_pitch_roll_deg "
                          "must be 0")
        names = [c.name for c in self.cameras]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise Problem(("cameras", i, "name"), f"{name!r} is used twice")
        for i, cam in enumerate(self.cameras):
            if "preset" in cam.sensor:
                raise Problem(("cameras", i, "sensor", "preset"), "a rig camera takes sensor keys, not a preset")
        return self


class Config(_Strict):
    name: str = Field("camsim", description="Run name: " + SAFE_NAME_RULE + ".",
                      json_schema_extra={"pattern": f"^{SAFE_NAME.pattern}$"})
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = Field(0, description="Master seed; every stage derives its "
                                                                           "own stream.")
    camera: CameraConfig = CameraConfig()
    sensor: SensorConfig = SensorConfig()
    illumination: IlluminationConfig = IlluminationConfig()
    scene: SceneConfig | None = Field(None, description="A Mitsuba 3 scene the targets and the camera are put "
                                                       "in (default: the targets alone in a black void).")
    targets: list[Target] = Field([], max_length=1000, description="Targets in the scene (at least one without "
                                                                   "a scene: block).")
    views: ViewsConfig | None = Field(None, description="Camera poses (required unless scene.camera_from_scene).")
    render: RenderConfig = RenderConfig()
    output: OutputConfig = OutputConfig()
    pipeline: PipelineConfig = PipelineConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    motion: MotionConfig = MotionConfig()
    study: dict | None = Field(None, description="Settings of a `camsim study ...` command (checked by that "
                                                 "command, by validate and by run, which does not sweep).")
    flat_field: FlatFieldConfig = Field(FlatFieldConfig(), description="EMVA 1288 flat-field sequence "
                                        "(camsim calibrate radiometric).")
    rig: RigConfig | None = Field(None, description="A stereo or multi-camera rig: cameras with known extrinsics "
                                                    "relative to the first, all rendered from every view.")
    _source: str = PrivateAttr("<config>")
    _lines: dict = PrivateAttr(default_factory=dict)

    @field_validator("name")
    @classmethod
    def _safe(cls, name):
        return _safe_name(name)

    @property
    def corner_target(self) -> CheckerboardTarget | CharucoTarget | AprilGridTarget | None:
        """The first checkerboard, ChArUco or AprilGrid target (what views.generate aims at), or None."""
        return next((t for t in self.targets if t.type in CORNER_TARGETS), None)

    @property
    def board(self) -> CheckerboardTarget | None:
        """The first checkerboard target (what views.generate aims at and calibration measures), or None."""
        return next((t for t in self.targets if t.type == "checkerboard"), None)

    def locate(self, path: tuple, message: str) -> str:
        """'file:line: key.path: message' for key ``path`` of this config (a warning, or an error's text)."""
        return located(self._source, self._lines, tuple(path), message)

    def error(self, path: tuple, message: str) -> ConfigError:
        """A ConfigError for a problem found after validation (physics, geometry) at key ``path``."""
        return ConfigError(self.locate(path, message))

    @model_validator(mode="before")
    @classmethod
    def _apply_sensor_preset(cls, data):
        """sensor.preset NAME: the preset's camera and sensor values fill the keys the config leaves out."""
        if not isinstance(data, dict) or not isinstance(data.get("sensor"), dict):
            return data
        name = data["sensor"].get("preset")
        if not isinstance(name, str) or name not in sensor_presets():
            return data  # SensorConfig names the problem
        preset = load_sensor_preset(name)
        data = dict(data)
        for section in ("camera", "sensor"):
            if data.get(section) is None or isinstance(data.get(section), dict):
                data[section] = {**preset.get(section, {}), **(data.get(section) or {})}
        return data

    @model_validator(mode="after")
    def _cross_checks(self):
        from camsim.sensor.dng import MIN_SIZE_PX

        if self.output.dng and min(self.camera.resolution) < MIN_SIZE_PX:
            raise Problem(("output", "dng"), f"camera-raw readers need images of at least {MIN_SIZE_PX}x{MIN_SIZE_PX}"
                          f" px; camera.resolution is {list(self.camera.resolution)} (set output.dng: false)")
        if self.scene is None and not self.targets:
            raise Problem(("targets",), "needs at least one target (or a scene: block to render)")
        from_scene = self.scene is not None and self.scene.camera_from_scene
        if self.views is None and not from_scene:
            raise Problem(("views",), "is required (the camera poses), unless scene.camera_from_scene is true")
        if self.views is not None and from_scene:
            raise Problem(("views",), "scene.camera_from_scene takes the view from the scene's sensor; remove views: "
                          "or set camera_from_scene: false")
        if self.scene is not None and self.scene.unit_m != 1.0:
            cam = self.motion.camera
            if any(cam.linear_velocity_m_per_s) or any(getattr(t, "velocity_m_per_s", (0, 0, 0)) for t in self.targets):
                raise Problem(("scene", "unit_m"), "moving cameras and targets are simulated in metres; with a scene "
                              "in other units (unit_m not 1) only turning (angular_velocity_deg_per_s) is supported")
        if self.views is not None and self.views.generate is not None and self.corner_target is None:
            raise Problem(("views", "generate"), "aims at the first checkerboard target; none is configured (nor a "
                          "charuco or aprilgrid target)")
        if self.views is not None and self.views.generate is not None and \
                self.views.generate.min_visible_fraction not in (None, 1.0) and self.corner_target.type == "checkerboard":
            raise Problem(("views", "generate", "min_visible_fraction"), "a checkerboard is detected only whole (1); "
                          "partly visible boards need a charuco or aprilgrid target")
        if self.rig is not None:
            self._check_rig()
        for kind, message in self.sampler_problems():
            if kind == "error":
                raise Problem(("render", "sampler"), message)
        return self

    def render_pass_counts(self) -> list[int]:
        """Samples per pass of the renders the config asks for: the film's passes (with spp: auto, the pilot's,
        the fewest auto renders) and the spectral cube's single pass."""
        from camsim.noise_budget import PASSES, PILOT_SPP

        r = self.render
        counts = [PILOT_SPP // PASSES if r.spp == "auto" else r.spp // (PASSES if r.noise_budget else 1)]
        return counts + ([r.spectral_cube.spp] if r.spectral_cube is not None else [])

    @property
    def area_lights(self) -> bool:
        """Whether the direct integrator samples area lights here: a scene's lights, or an emitter target lighting
        another target (camsim's distant light is a delta light; emitter targets reflect nothing)."""
        kinds = {t.type for t in self.targets}
        return self.scene is not None or ("emitter" in kinds and len(kinds) > 1)

    def sampler_problems(self) -> list[tuple[str, str]]:
        """("error" or "warning", message) for render.sampler with this integrator and these sample counts
        (camsim.renderer.render.sampler_problem): what it biases and what is allowed instead."""
        from camsim.renderer.render import MULTIJITTER_MIN, dimensions_read, sampler_problem

        least = MULTIJITTER_MIN[dimensions_read(self.integrator, self.area_lights)]
        out = []
        for n in sorted(set(self.render_pass_counts())):
            problem = sampler_problem(self.render.sampler, self.integrator, n, self.area_lights)
            if problem is not None and problem[0] not in [kind for kind, _ in out]:
                kind, why = problem
                out.append((kind, f"{why}; use auto (the default), independent, or "
                                  f"multijitter with at least {least} samples per pass"))
        return out

    def _check_rig(self):
        """Each rig camera's camera: and sensor: blocks (the config's with its keys) must validate."""
        if self.views is None or (self.scene is not None and self.scene.camera_from_scene):
            raise Problem(("rig",), "the rig's first camera takes its poses from views: (not camera_from_scene)")
        for i, cam in enumerate(self.rig.cameras):
            for part, model in (("camera", CameraConfig), ("sensor", SensorConfig)):
                try:
                    model.model_validate({**getattr(self, part).model_dump(), **getattr(cam, part)})
                except ValidationError as exc:
                    first = exc.errors()[0]
                    raise Problem(("rig", "cameras", i, part, *first["loc"]),
                                  f"{first['msg']}; got {first.get('input')!r}") from None
        if self.motion.camera.end_pose is not None:
            raise Problem(("rig",), "a rig moves as one: give motion.camera as velocities, not an end_pose")

    @property
    def writes_truth_maps(self) -> bool:
        """Whether a run writes per-pixel truth maps: output.truth_maps, by default with a scene: block."""
        return self.output.truth_maps if self.output.truth_maps is not None else self.scene is not None

    @property
    def integrator(self) -> str:
        """The integrator a render uses: render.integrator.type, auto resolved (path with a scene, else direct)."""
        kind = self.render.integrator.type
        return ("path" if self.scene is not None else "direct") if kind == "auto" else kind


def sensor_presets() -> list[str]:
    """Names of the presets in sensor/presets (NAME.yaml; each file cites the source of every number)."""
    from camsim.sensor import PRESETS_DIR

    return sorted(p.stem for p in Path(PRESETS_DIR).glob("*.yaml"))


def load_sensor_preset(name: str) -> dict:
    from camsim.sensor import PRESETS_DIR

    return yamlio.read_document(Path(PRESETS_DIR) / f"{name}.yaml")[0]


# --- error messages -------------------------------------------------------------------------------------------

# Error types that only say the input has another type than one branch of a union wanted.
_TYPE_ERRORS = {"float_type", "float_parsing", "int_type", "int_parsing", "int_from_float", "string_type",
                "list_type", "tuple_type", "dict_type", "model_type", "model_attributes_type", "bool_type",
                "bool_parsing", "none_required", "literal_error", "is_instance_of"}


def format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def located(source: str, lines: dict, path: tuple, message: str) -> str:
    """'source:line: key.path: message' (line of the deepest key of ``path`` the document has)."""
    line = yamlio.line_of(lines, path)
    where = f"{source}:{line}" if line else source
    return f"{where}: {format_loc(path)}: {message}" if path else f"{where}: {message}"


def _walk_loc(loc: tuple, data, err_type: str) -> tuple[tuple, int | None]:
    """(path in the document, how many of its keys precede the first union tag, or None): pydantic's locations
    also name union branches ('constrained-float', 'tuple[...]', 'checkerboard') that are no keys of the
    document."""
    path, node, tag_at = [], data, None
    for k, part in enumerate(loc):
        last = k == len(loc) - 1
        if isinstance(node, dict) and part in node:
            node = node[part]
            path.append(part)
        elif isinstance(node, (list, tuple)) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
            path.append(part)
        elif last and err_type in ("missing", "extra_forbidden") and isinstance(part, str):
            path.append(part)
        elif isinstance(part, str) and node is not None:
            tag_at = len(path) if tag_at is None else tag_at
        else:
            path.append(part)
            node = None
    return tuple(path), tag_at


def _what(err: dict) -> str:
    """What a pydantic error asks for, in the config's words."""
    kind, ctx, msg = err["type"], err.get("ctx", {}), err["msg"]
    simple = {
        "finite_number": "must be a finite number (not .nan or .inf)", "float_type": "must be a number",
        "float_parsing": "must be a number", "int_type": "must be a whole number",
        "int_parsing": "must be a whole number", "int_from_float": "must be a whole number",
        "bool_type": "must be true or false", "bool_parsing": "must be true or false",
        "string_type": "must be text", "list_type": "must be a list", "tuple_type": "must be a list",
        "dict_type": "must be a mapping of keys", "model_type": "must be a mapping of keys",
        "model_attributes_type": "must be a mapping of keys", "missing": "required key is missing",
        "extra_forbidden": "unknown key", "none_required": "must be null",
    }
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()))
        return f"must be {op} {bound:g}" if isinstance(bound, float) else f"must be {op} {bound}"
    if kind in ("too_short", "too_long"):
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        if lo is not None and lo == hi:
            return f"must have {lo} entries"
        return f"must have at least {lo} entries" if kind == "too_short" else f"must have at most {hi} entries"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected', '')}"
    if kind == "union_tag_invalid":
        return f"type must be one of {', '.join(TARGET_TYPES)}; got {ctx.get('tag')!r}"
    if kind == "union_tag_not_found":
        return f"needs a type: one of {', '.join(TARGET_TYPES)}"
    if kind == "value_error":
        error = ctx.get("error")
        return str(error) if error is not None else msg.removeprefix("Value error, ")
    return simple.get(kind, msg[0].lower() + msg[1:] if msg else kind)


def _got(value) -> str:
    text = json.dumps(value, default=str) if isinstance(value, (dict, list, tuple)) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _allowed_keys(model: type[BaseModel], loc: tuple) -> str:
    """For an unknown key at pydantic location ``loc`` below ``model``: the keys allowed at that place (parts of
    ``loc`` that are no field, union branch tags such as 'checkerboard' or 'DistortionConfig', are passed over)."""
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if part in TARGET_TYPES:
            model = TARGET_TYPES[part]
            continue
        field = model.model_fields.get(part)
        if field is None:
            continue
        stack, found = [field.annotation], None
        while stack and found is None:
            ann = stack.pop()
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                found = ann
            stack.extend(a for a in typing.get_args(ann) if not isinstance(a, (str, int, float)))
        if found is None:
            return ""
        model = found
    return ", ".join(model.model_fields)


def error_lines(exc: ValidationError, data, source: str, lines: dict, model: type[BaseModel] = None,
                prefix: tuple = ()) -> list[str]:
    """One 'source:line: key.path: what is wrong; got X' per problem of a ValidationError, union branches
    merged, in document order."""
    model = model or Config
    groups: dict[tuple, list] = {}
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        path, tag_at = _walk_loc(loc, data, err["type"])
        error = err.get("ctx", {}).get("error")
        if isinstance(error, Problem):  # a validator's own key below the model (it may be absent: a default)
            path, loc = path + error.path, loc + error.path
        # Errors from the branches of one union share the document path up to the first tag.
        groups.setdefault(path if tag_at is None else path[:tag_at], []).append((path, loc, err))
    out = []
    for key, errs in groups.items():
        # A union branch that took the input's shape and failed inside it (a mapping or list) says more than the
        # branches that wanted another type altogether.
        deeper = [e for e in errs if len(e[0]) > len(key)]
        if deeper and len(errs) > 1:
            errs = deeper
        specific = [e for e in errs if e[2]["type"] not in _TYPE_ERRORS]
        if specific and len(errs) > 1:
            errs = specific
        if len(errs) > 1 and all(e[2]["type"] in _TYPE_ERRORS for e in errs):
            wants = list(dict.fromkeys(_what(e[2]) for e in errs))
            msg = " or ".join(w.removeprefix("must be ") if i else w for i, w in enumerate(wants))
            inp = errs[0][2].get("input")
            out.append((key, f"{msg}; got {_got(inp)}"))
            continue
        for path, loc, err in errs:
            msg = _what(err)
            if err["type"] == "missing" and path and isinstance(path[-1], int):
                path, msg = path[:-1], f"has too few values (no entry [{path[-1]}])"
            elif err["type"] == "extra_forbidden":
                allowed = _allowed_keys(model, loc)
                msg += f" (allowed here: {allowed})" if allowed else ""
            elif err["type"] not in ("missing", "value_error", "union_tag_invalid", "union_tag_not_found") and \
                    "input" in err and not isinstance(err["input"], dict):
                msg += f"; got {_got(err['input'])}"
            out.append((path, msg))
    seen, result = set(), []
    for path, msg in sorted(out, key=lambda pm: yamlio.line_of(lines, prefix + pm[0]) or 0):
        text = located(source, lines, prefix + path, msg)
        if text not in seen:
            seen.add(text)
            result.append(text)
    return result


def non_finite(data, path: tuple = ()) -> list[tuple[tuple, float]]:
    """(key path, value) of every NaN or infinite number anywhere in a document, free-form parts (study:,
    scene.mitsuba_dict, a rig camera's keys) included: the schema's own fields refuse them one by one, this
    covers every number at once."""
    if isinstance(data, float):
        return [] if math.isfinite(data) else [(path, data)]
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, (list, tuple)) else ()
    return [found for key, value in items for found in non_finite(value, path + (key,))]


def parse(data, source: str = "<config>", lines: dict | None = None, base_dir: str | Path | None = None) -> Config:
    """Validate plain data; raise ConfigError with one 'source:line: key.path: what is wrong' per problem.
    ``base_dir``: the folder that relative file names in the config are relative to."""
    lines = lines or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the config must be a YAML mapping of keys (name, seed, camera, sensor, "
                          "illumination, targets, views, render, output, pipeline, calibration)")
    infinite = non_finite(data)
    if infinite:
        raise ConfigError(*(located(source, lines, path, f"must be a finite number (not .nan or .inf); got {value!r}")
                            for path, value in infinite))
    try:
        config = Config.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ConfigError(*error_lines(exc, data, source, lines)) from None
    config._source, config._lines = source, lines
    return config


def read_document(path: str | Path) -> tuple[object, dict]:
    """(data, line map) of a YAML file, loaded safely; ConfigError naming the file (and line) if it cannot be."""
    try:
        return yamlio.read_document(path)
    except yamlio.DocumentError as exc:
        where = f"{path}:{exc.line}" if exc.line else str(path)
        raise ConfigError(f"{where}: {exc}") from None


def load(path: str | Path, seed: int | None = None) -> Config:
    """Read and validate a scene config file; ``seed`` (a command's --seed) replaces its seed."""
    data, lines = read_document(path)
    config = parse(data, str(path), lines, Path(path).parent)
    return config if seed is None else with_seed(config, seed)


def with_seed(config: Config, seed: int) -> Config:
    """``config`` with its seed replaced (the ``--seed`` option); ConfigError for a seed out of range."""
    if not 0 <= seed <= 2**63 - 1:
        raise ConfigError(f"--seed must be an integer in [0, 2^63 - 1]; got {seed}")
    return config.model_copy(update={"seed": seed})


def resolved_yaml(config: Config, variant: str | None = None, **extra) -> str:
    """The config with every default filled in, as YAML (saved with each run): run again, it renders what the
    run rendered. ``variant``: the Mitsuba variant that ran, written instead of ``auto``; ``extra`` top-level keys
    replace the config's (a study writes its validated study block)."""
    import yaml

    data = config.model_dump(mode="json")
    if variant is not None:
        data["render"]["variant"] = variant
    if config.scene is not None and "illumination" not in config.model_fields_set:
        data["illumination"]["illuminance_lux"] = 0.0  # a scene's own lights only, as in the run: camsim's is off
    return yaml.safe_dump({**data, **extra}, sort_keys=False, allow_unicode=True)


def json_schema() -> dict:
    """The config's JSON Schema (draft 2020-12), with defaults, units and ranges in the descriptions."""
    schema = Config.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID,
            **schema, "title": "camsim scene config"}
