"""The scene configuration: pydantic models (defaults and units documented in the JSON Schema), loading from
YAML with errors that name the key path and line, and the physical checks a schema cannot express."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from camsim.optics import lens as lens_math

from . import yamlio

BAYER = ("RGGB", "BGGR", "GRBG", "GBRG")
Vec3 = tuple[float, float, float]
Positive = Annotated[float, Field(gt=0)]


class ConfigError(ValueError):
    """A config that cannot be used; ``str()`` is the one-line message shown to the user."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DistortionConfig(_Strict):
    """Brown-Conrady distortion in OpenCV's convention (normalised coordinates, dimensionless coefficients);
    the same numbers appear as ``dist`` [k1, k2, p1, p2, k3] in truth/camera.json. A preset name may be given
    alone (``distortion: opencv_sample``) as shorthand for ``{preset: opencv_sample}``."""

    preset: Literal[tuple(lens_math.DISTORTION_PRESETS)] | None = Field(
        None, description="Coefficients of a published calibration (renderer.lens.DISTORTION_PRESETS lists "
                          "the source of each); excludes k1..k3.")
    k1: float = Field(0.0, description="Radial r^2 coefficient (dimensionless; < 0 barrel, > 0 pincushion).")
    k2: float = Field(0.0, description="Radial r^4 coefficient (dimensionless).")
    p1: float = Field(0.0, description="Tangential (decentering) coefficient p1 (dimensionless).")
    p2: float = Field(0.0, description="Tangential (decentering) coefficient p2 (dimensionless).")
    k3: float = Field(0.0, description="Radial r^6 coefficient (dimensionless).")

    @model_validator(mode="before")
    @classmethod
    def _preset_shorthand(cls, data):
        return {"preset": data} if isinstance(data, str) else data

    @model_validator(mode="after")
    def _preset_or_coefficients(self):
        if self.preset is not None and any((self.k1, self.k2, self.p1, self.p2, self.k3)):
            raise ValueError("give either a preset or coefficients k1, k2, p1, p2, k3, not both")
        return self

    @property
    def coefficients(self) -> tuple[float, float, float, float, float]:
        """[k1, k2, p1, p2, k3] (OpenCV order)."""
        if self.preset is not None:
            return lens_math.preset_distortion(self.preset)
        return (self.k1, self.k2, self.p1, self.p2, self.k3)


class GlassConfig(_Strict):
    """The lens glass: a catalogue name (Sellmeier equation), or n_d and V_d (Cauchy fit through n_d and
    n_F - n_C). A name may be given alone (``glass: N-BK7``) as shorthand for ``{name: N-BK7}``."""

    name: Literal[tuple(lens_math.GLASSES)] | None = Field(None, description="Catalogue glass (renderer.lens."
                                                                             "GLASSES).")
    n_d: Annotated[float, Field(gt=1, lt=3)] | None = Field(None, description="Refractive index at 587.56 nm "
                                                                              "(d line), dimensionless.")
    V_d: Annotated[float, Field(gt=5, lt=150)] | None = Field(None, description="Abbe number (n_d - 1) / (n_F "
                                                                                "- n_C), dimensionless.")

    @model_validator(mode="before")
    @classmethod
    def _name_shorthand(cls, data):
        return {"name": data} if isinstance(data, str) else data

    @model_validator(mode="after")
    def _name_or_constants(self):
        if (self.name is None) == (self.n_d is None or self.V_d is None):
            raise ValueError("give either a glass name or both n_d and V_d")
        return self

    @property
    def glass(self) -> str | tuple[float, float]:
        """What renderer.lens takes: the name or (n_d, V_d)."""
        return self.name if self.name is not None else (self.n_d, self.V_d)


class ChromaticAberrationConfig(_Strict):
    """Chromatic aberration. Either part on makes the renderer trace one wavelength per ray (hero wavelength)."""

    glass: GlassConfig | None = Field(
        None, description="Lens glass, longitudinal CA: f(lambda) = f_d (n_d - 1)/(n(lambda) - 1), the sensor "
                          "at d1 for 587.6 nm. A catalogue name (Sellmeier) or {n_d, V_d}; null: none.")
    lateral_ca_per_100nm: float = Field(
        0.0, description="Lateral CA: relative image magnification per 100 nm, m(lambda) = 1 + c (lambda - "
                         "587.6 nm) / 100 nm (e.g. 0.002: red 656 nm imaged 0.14 % larger than the d line).")


class VignettingStopConfig(_Strict):
    """Mechanical vignetting: a circular stop (lens hood, front barrel) in front of the lens."""

    radius_mm: Positive = Field(description="Stop radius, millimetres.")
    distance_mm: Positive = Field(description="Distance of the stop in front of the lens, millimetres.")


class CameraConfig(_Strict):
    """Thin-lens camera. Defaults: a 1/3-inch 1280x960 machine-vision camera with 3.75 um pixels (the pixel
    format of onsemi's AR0134 and Sony's ICX445) behind an 8 mm C-mount lens at f/4 focused at 0.6 m."""

    resolution: tuple[Annotated[int, Field(ge=16)], Annotated[int, Field(ge=16)]] = Field(
        (1280, 960), description="Image size [width, height] in pixels.")
    pixel_pitch_um: Positive | tuple[Positive, Positive] = Field(
        3.75, description="Pixel pitch in micrometres; [x, y] for non-square pixels.")
    focal_length_mm: Positive = Field(8.0, description="Focal length f in millimetres.")
    f_number: Positive = Field(4.0, description="f-number N; aperture diameter A = f / N.")
    focus_distance_m: Positive = Field(0.6, description="Object distance s in focus, metres from the lens; "
                                                        "must exceed the focal length.")
    pinhole: bool = Field(False, description="Point aperture: everything sharp, same geometry as the thin lens.")
    principal_point_offset_px: tuple[float, float] = Field(
        (0.0, 0.0), description="Optical axis offset from the sensor centre ((W-1)/2, (H-1)/2), pixels.")
    circle_of_confusion_um: Positive = Field(7.5, description="Acceptable circle of confusion for the depth of "
                                                              "field in the ground truth, micrometres.")
    diffraction: bool = Field(False, description="Convolve each rendered channel with the Airy PSF of the aperture "
                                                 "(working f-number N d1/f), weighted over wavelength by the "
                                                 "channel's response times the scene spectrum, before the sensor "
                                                 "samples it (exact for one illuminant on grey targets); a spectral "
                                                 "cube is convolved band by band.")
    distortion: DistortionConfig | None = Field(
        None, description="Lens distortion: coefficients {k1, k2, p1, p2, k3} or a preset name (renderer.lens."
                          "DISTORTION_PRESETS, each from a published calibration); null: none.")
    chromatic_aberration: ChromaticAberrationConfig | None = Field(None, description="Chromatic aberration.")
    vignetting_stop: VignettingStopConfig | None = Field(None, description="Optional mechanical vignetting "
                                                                          "stop; natural cos^4 is always on.")

    @property
    def distortion_coefficients(self) -> tuple[float, float, float, float, float]:
        """[k1, k2, p1, p2, k3] of ``distortion`` (zeros without one)."""
        return (0.0,) * 5 if self.distortion is None else self.distortion.coefficients

    @model_validator(mode="after")
    def _distortion_invertible(self):
        if any(self.distortion_coefficients):
            f, s = self.focal_length_mm * 1e-3, self.focus_distance_m
            d1 = f * s / (s - f)
            (w, h), (px, py) = self.resolution, self.pitch_um
            ox, oy = self.principal_point_offset_px
            K = [[d1 / (px * 1e-6), 0, 0.5 * (w - 1) + ox], [0, d1 / (py * 1e-6), 0.5 * (h - 1) + oy], [0, 0, 1]]
            problem = lens_math.invertibility_error(self.distortion_coefficients, K, (w, h))
            if problem:
                raise ValueError(f"distortion: {problem}")
        return self

    @property
    def pitch_um(self) -> tuple[float, float]:
        p = self.pixel_pitch_um
        return (p, p) if isinstance(p, (int, float)) else tuple(p)

    @field_validator("focus_distance_m")
    @classmethod
    def _focus_beyond_focal_length(cls, s, info):
        f_mm = info.data.get("focal_length_mm")
        if f_mm is not None and s * 1e3 <= f_mm:
            raise ValueError(f"must be beyond the focal length ({f_mm} mm = {f_mm / 1e3} m)")
        return s


class ShutterConfig(_Strict):
    """When each pixel row integrates: row r opens at r x line time and stays open for the exposure time."""

    type: Literal["global", "rolling", "mechanical"] = Field(
        "global", description="global: one window for all rows; rolling: row r opens at r x line time; "
                              "mechanical: a focal-plane shutter whose curtains cross the rows in curtain_travel_s.")
    line_time_s: Positive | None = Field(None, description="Rolling shutter: delay between rows, seconds.")
    frame_readout_s: Positive | None = Field(None, description="Rolling shutter: time to read all rows, seconds "
                                                               "(line time = frame_readout_s / rows).")
    curtain_travel_s: Positive = Field(0.003, description="Mechanical shutter: curtain travel time across the "
                                                          "sensor height, seconds (about 3 ms for a 35 mm "
                                                          "focal-plane shutter).")

    @model_validator(mode="after")
    def _line_time(self):
        given = [k for k in ("line_time_s", "frame_readout_s") if getattr(self, k) is not None]
        if self.type == "rolling" and len(given) != 1:
            raise ValueError("a rolling shutter needs exactly one of line_time_s or frame_readout_s")
        if self.type != "rolling" and given:
            raise ValueError(f"{given[0]} applies to a rolling shutter only (type is {self.type})")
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
    centre_sigma_fraction: Positive = Field(0.25, description="Centre-weighted metering: Gaussian sigma as a "
                                                              "fraction of the image diagonal.")
    max_exposure_time_s: Positive | None = Field(None, description="Longest exposure time allowed, seconds.")


class SensorConfig(_Strict):
    """Image sensor. Default values are representative of a 3.75 um global-shutter CMOS pixel of the
    AR0134 class (12-bit ADC); they are typical magnitudes for this pixel size, not one datasheet's figures."""

    sensitivities: str = Field(
        "Nikon 5100 (NPL)", description="Channel spectral sensitivities: a colour-science measured camera "
        "('Nikon 5100 (NPL)', 'Sigma SDMerill (NPL)' = stacked Foveon-type layers), 'mono', 'silicon' (silicon "
        "QE x model dye filters x IR cut), or a CSV file (wavelength_nm, one column per channel, header row).")
    peak_qe: Annotated[float, Field(gt=0, le=1)] = Field(0.5, description="Quantum efficiency at the peak of "
                                                                          "the most sensitive channel (e-/photon).")
    cfa: str | list[list[str]] | None = Field(
        "RGGB", description="Colour filter array: a Bayer order (RGGB, BGGR, GRBG, GBRG), RGBW, RCCC, XTRANS, a "
        "custom tile as a list of rows of channel letters (R, G, B, W, C), or null (every channel at every pixel).")
    architecture: Literal["cfa", "three_chip", "stacked"] = Field(
        "cfa", description="cfa: one imager behind the CFA; three_chip: a prism onto three imagers (no mosaic, "
        "independent fixed patterns per channel); stacked: three layers per pixel (Foveon-type, no mosaic; use "
        "sensitivities 'Sigma SDMerill (NPL)'). The last two ignore cfa.")
    exposure_time_s: Positive = Field(0.01, description="Exposure time, seconds.")
    iso: Positive = Field(100, description="ISO setting; analog gain = iso / base_iso.")
    base_iso: Positive = Field(100, description="ISO at unity analog gain.")
    base_gain_dn_per_e: Positive = Field(0.39, description="Conversion gain at base ISO, DN per electron.")
    full_well_e: Positive = Field(10000, description="Full-well capacity, electrons.")
    read_noise_e: Annotated[float, Field(ge=0)] = Field(4.0, description="Read noise (Gaussian), electrons rms.")
    dark_current_e_per_s: Annotated[float, Field(ge=0)] = Field(10.0, description="Dark current, e-/s/pixel.")
    adc_bits: Annotated[int, Field(ge=8, le=16)] = Field(12, description="ADC bit depth.")
    black_level_dn: Annotated[int, Field(ge=0)] = Field(64, description="Black level offset, DN.")
    shot_noise: bool = Field(True, description="Poisson photon (and dark-current) shot noise.")
    read_noise: bool = Field(True, description="Gaussian read noise.")
    dark_noise: bool = Field(True, description="Dark current.")
    shutter: ShutterConfig = Field(ShutterConfig(), description="Shutter model: the exposure window of each row.")
    auto_exposure: AutoExposureConfig | None = Field(None, description="Auto exposure: choose exposure_time_s "
                                                                       "from the render (metering).")
    temperature_c: float = Field(25.0, description="Sensor temperature, deg C.")
    dark_reference_temperature_c: float = Field(25.0, description="Temperature at which dark_current_e_per_s "
                                                                  "holds, deg C.")
    dark_doubling_k: Positive = Field(7.0, description="Dark current doubles every this many kelvin, K.")
    prnu_pixel_percent: Annotated[float, Field(ge=0, le=50)] = Field(
        0.0, description="PRNU (gain non-uniformity) per pixel, percent of the signal (rms).")
    prnu_row_percent: Annotated[float, Field(ge=0, le=50)] = Field(0.0, description="PRNU per row, percent (rms).")
    prnu_column_percent: Annotated[float, Field(ge=0, le=50)] = Field(0.0, description="PRNU per column, percent.")
    dsnu_pixel_e: Annotated[float, Field(ge=0)] = Field(0.0, description="DSNU (dark offset non-uniformity) per "
                                                                         "pixel, electrons rms.")
    dsnu_row_e: Annotated[float, Field(ge=0)] = Field(0.0, description="DSNU per row, electrons rms.")
    dsnu_column_e: Annotated[float, Field(ge=0)] = Field(0.0, description="DSNU per column, electrons rms.")
    row_noise_e: Annotated[float, Field(ge=0)] = Field(0.0, description="Temporal row noise (one offset per row "
                                                                        "per frame), electrons rms.")
    read_noise_distribution: Literal["gaussian", "tukey_lambda"] = Field(
        "gaussian", description="Read noise shape; tukey_lambda is heavy-tailed (Wei et al. CVPR 2020), "
                                "read_noise_e stays its standard deviation.")
    tukey_lambda: Annotated[float, Field(gt=-0.5)] = Field(0.0, description="Tukey lambda shape (dimensionless; "
                                                                            "0 logistic, < 0 heavier tails).")
    hot_pixel_fraction: Annotated[float, Field(ge=0, le=1)] = Field(0.0, description="Fraction of hot pixels.")
    hot_pixel_dark_factor: Annotated[float, Field(ge=1)] = Field(50.0, description="Dark current of a hot pixel "
                                                                                   "/ that of the others.")
    preset: str | None = Field(None, description="Sensor preset (sensor/presets/NAME.yaml, sources cited there): "
                               "its values fill the keys this config leaves out (camera pixel pitch and resolution "
                               "included).")

    @field_validator("sensitivities")
    @classmethod
    def _known_sensitivities(cls, name):
        import colour

        if name in ("mono", "silicon") or name in colour.MSDS_CAMERA_SENSITIVITIES or name.lower().endswith(".csv"):
            return name
        raise ValueError(f"unknown sensitivities {name!r}; allowed: {list(colour.MSDS_CAMERA_SENSITIVITIES)}, "
                         "'mono', 'silicon' or a .csv file")

    @field_validator("cfa")
    @classmethod
    def _known_cfa(cls, cfa):
        from camsim.sensor.cfa import PATTERNS

        if isinstance(cfa, str) and cfa not in PATTERNS:
            raise ValueError(f"unknown CFA {cfa!r}; allowed: {list(PATTERNS)}, a list of rows, or null")
        if isinstance(cfa, list):
            if not cfa or len({len(r) for r in cfa}) != 1 or not cfa[0]:
                raise ValueError("a custom CFA is a non-empty list of equally long rows of channel letters")
            bad = {c for r in cfa for c in r} - set("RGBWC")
            if bad:
                raise ValueError(f"custom CFA letters {sorted(bad)} not among R, G, B, W, C")
        return cfa

    @field_validator("black_level_dn")
    @classmethod
    def _black_below_white(cls, black, info):
        white = 2 ** info.data.get("adc_bits", 16) - 1
        if black >= white:
            raise ValueError(f"must be below the white level 2^adc_bits - 1 = {white}")
        return black


class IlluminationConfig(_Strict):
    """A distant light (directional emitter) with a colour-science illuminant spectrum."""

    illuminant: str = Field("D65", description="colour-science illuminant name (D65, A, D50, FL2, ...).")
    illuminance_lux: Annotated[float, Field(ge=0)] = Field(500.0, description="Illuminance on a surface facing "
                                                                              "the light, lux (0: no light).")
    direction: Vec3 = Field((0.0, 0.0, 1.0), description="Direction the light travels, world frame (+z hits "
                                                         "targets that face -z).")

    @field_validator("illuminant")
    @classmethod
    def _known_illuminant(cls, name):
        import colour

        if name not in colour.SDS_ILLUMINANTS:
            raise ValueError(f"unknown illuminant {name!r}; allowed: colour-science names such as D65, A, D50, "
                             "E, FL2, FL11, LED-B1")
        return name


class _Placed(_Strict):
    position_m: Vec3 = Field((0.0, 0.0, 0.0), description="Origin of the target frame in the world, metres.")
    rotation_deg: Vec3 = Field((0.0, 0.0, 0.0), description="Rotation about world x, y, z (applied x first), deg.")
    velocity_m_per_s: Vec3 = Field((0.0, 0.0, 0.0), description="Velocity during the exposure, world frame, m/s "
                                                                "(rendered in motion.subframes sub-frames).")


class CheckerboardTarget(_Placed):
    """Printed checkerboard; inner corner (i, j) at (i, j) * square in its frame, face towards -z."""

    type: Literal["checkerboard"]
    inner_corners: tuple[Annotated[int, Field(ge=2)], Annotated[int, Field(ge=2)]] = Field(
        (9, 6), description="Inner corners [columns, rows]; one even and one odd make the orientation unique.")
    square_mm: Positive = Field(25.0, description="Square size, millimetres.")
    margin_squares: Annotated[int, Field(ge=1)] = Field(1, description="White border width, in squares.")
    white_reflectance: Annotated[float, Field(ge=0, le=1)] = Field(0.85, description="Diffuse reflectance of the "
                                                                                     "white squares (flat).")
    black_reflectance: Annotated[float, Field(ge=0, le=1)] = Field(0.04, description="Diffuse reflectance of the "
                                                                                     "black squares (flat).")


class EmitterTarget(_Placed):
    """A uniform Lambertian emitter (flat field, light box) facing -z of its frame."""

    type: Literal["emitter"]
    size_m: tuple[Positive, Positive] = Field((1.0, 1.0), description="Width and height, metres.")
    illuminant: str = Field("D65", description="colour-science illuminant giving the spectrum.")
    luminance_cd_m2: Positive = Field(100.0, description="Luminance, cd/m^2.")

    _known_illuminant = field_validator("illuminant")(IlluminationConfig._known_illuminant.__func__)


class ColorCheckerTarget(_Placed):
    """The 24-patch ColorChecker (6 columns x 4 rows, dark skin top-left, face towards -z of its frame, centred on
    its origin): each patch a diffuse rectangle with the chart's spectral reflectance from colour-science."""

    type: Literal["colorchecker"]
    chart: Literal["BabelColor Average", "ColorChecker N Ohta"] = Field(
        "BabelColor Average", description="colour-science spectral reflectance set (colour.SDS_COLOURCHECKERS).")
    patch_mm: Positive = Field(40.0, description="Patch side, millimetres.")
    gap_mm: Annotated[float, Field(ge=0)] = Field(7.0, description="Gap between patches, millimetres.")
    border_mm: Annotated[float, Field(ge=0)] = Field(12.0, description="Board border around the patches, mm.")
    background_reflectance: Annotated[float, Field(ge=0, le=1)] = Field(
        0.03, description="Diffuse reflectance of the (black) board between the patches (flat).")


class EdgeTarget(_Placed):
    """A straight reflectance edge (the slanted-edge target of ISO 12233, and the blur-circle target): a
    rectangle facing -z of its frame, dark on the side x < y tan(edge_angle) and bright on the other."""

    type: Literal["edge"]
    size_m: tuple[Positive, Positive] = Field((0.2, 0.2), description="Width and height, metres.")
    edge_angle_deg: Annotated[float, Field(gt=-45, lt=45)] = Field(
        5.0, description="Angle of the edge from the target's y axis, degrees, through its centre; the rectangle "
                         "stays axis-aligned (a few degrees: the slanted edge of ISO 12233).")
    dark_reflectance: Annotated[float, Field(ge=0, le=1)] = Field(0.05, description="Diffuse reflectance of the "
                                                                                    "dark half (x < 0, flat).")
    bright_reflectance: Annotated[float, Field(ge=0, le=1)] = Field(0.8, description="Diffuse reflectance of the "
                                                                                     "bright half (x > 0, flat).")


Target = Annotated[Union[CheckerboardTarget, EmitterTarget, ColorCheckerTarget, EdgeTarget], Field(discriminator="type")]


class PoseConfig(_Strict):
    """One camera pose: a position and either a point to look at or yaw/pitch/roll."""

    name: str | None = Field(None, description="View name (default view_NNN).")
    position_m: Vec3 = Field(description="Camera (lens) position in the world, metres.")
    look_at_m: Vec3 | None = Field(None, description="Point the optical axis passes through.")
    up: Vec3 = Field((0.0, -1.0, 0.0), description="World direction that appears up in the image (look_at).")
    yaw_pitch_roll_deg: Vec3 | None = Field(None, description="Yaw about camera y, pitch about x, roll about z, "
                                                              "degrees, from axes aligned with the world.")

    @model_validator(mode="after")
    def _one_orientation(self):
        if (self.look_at_m is None) == (self.yaw_pitch_roll_deg is None):
            raise ValueError("give exactly one of look_at_m or yaw_pitch_roll_deg")
        if self.look_at_m is not None and math.dist(self.look_at_m, self.position_m) == 0:
            raise ValueError("look_at_m equals position_m")
        return self


class GenerateViews(_Strict):
    """Random views around the first target, reproducible from the run seed."""

    count: Annotated[int, Field(ge=1, le=500)] = Field(12, description="Number of views.")
    distance_m: tuple[Positive, Positive] = Field((0.45, 0.75), description="Camera distance range, metres.")
    max_tilt_deg: Annotated[float, Field(ge=0, lt=80)] = Field(40.0, description="Largest angle between the "
                                                                                  "view axis and the target normal.")
    max_roll_deg: Annotated[float, Field(ge=0, le=180)] = Field(15.0, description="Largest roll, degrees.")
    look_at_jitter_m: Annotated[float, Field(ge=0)] = Field(0.02, description="Aim point jitter, metres.")
    margin_px: Annotated[float, Field(ge=0)] = Field(20.0, description="Keep the checkerboard's squares this far "
                                                                       "inside the image, pixels.")

    @model_validator(mode="after")
    def _ordered(self):
        if self.distance_m[0] > self.distance_m[1]:
            raise ValueError(f"distance_m must be [min, max]; got {list(self.distance_m)}")
        return self


class ViewsConfig(_Strict):
    poses: list[PoseConfig] | None = Field(None, description="Explicit camera poses.")
    generate: GenerateViews | None = Field(None, description="Generated poses (used when poses is absent).")

    @model_validator(mode="after")
    def _one_source(self):
        if (self.poses is None) == (self.generate is None):
            raise ValueError("give exactly one of views.poses or views.generate")
        if self.poses is not None and not self.poses:
            raise ValueError("views.poses is empty")
        return self


class SpectralCubeConfig(_Strict):
    bands: Annotated[int, Field(ge=1, le=200)] = Field(30, description="Number of equal-width bands.")
    range_nm: tuple[Annotated[float, Field(ge=360)], Annotated[float, Field(le=830)]] = Field(
        (400.0, 700.0), description="Wavelength range, nm (within Mitsuba's 360-830 nm).")
    spp: Annotated[int, Field(ge=1)] = Field(64, description="Samples per pixel for the cube (it needs more).")

    @model_validator(mode="after")
    def _ordered(self):
        if self.range_nm[0] >= self.range_nm[1]:
            raise ValueError(f"range_nm must be [low, high]; got {list(self.range_nm)}")
        return self


class RenderConfig(_Strict):
    spp: Annotated[int, Field(ge=1, le=65536)] | Literal["auto"] = Field(
        16, description="Samples per pixel for the channel integrals; auto: the fewest that keep the render's "
        "Monte Carlo variance below 10 % of the photon shot-noise variance at mid-grey (camsim.noise_budget).")
    noise_budget: bool = Field(True, description="Render each view as two independent half-spp passes (their "
                               "mean is the film) and report render variance / shot-noise variance at mid-grey per "
                               "view, warning above 10 % (always on with spp: auto).")
    max_spp: Annotated[int, Field(ge=2, le=65536)] = Field(1024, description="Upper limit of spp: auto.")
    sampler: Literal["independent", "stratified", "multijitter", "ldsampler"] = Field(
        "stratified", description="Mitsuba sampler.")
    variant: Literal["auto", "llvm_ad_spectral", "cuda_ad_spectral"] = Field(
        "auto", description="Mitsuba variant; auto picks CUDA when a GPU is usable.")
    wavelength_step_nm: Annotated[float, Field(gt=0, le=20)] = Field(5.0, description="Tabulation step of spectra.")
    spectral_cube: SpectralCubeConfig | None = Field(None, description="Also write an N-band spectral radiance "
                                                                       "cube (OpenEXR, Fichet et al. 2021 layout).")


class OutputConfig(_Strict):
    radiance_exr: bool = Field(True, description="Write the rendered channel integrals as OpenEXR.")
    raw_png: bool = Field(True, description="Write the raw mosaic as 16-bit PNG (the sRGB PNG is always written).")
    dng: bool = Field(True, description="Write the raw mosaic as a DNG per view (raw/view_NNN.dng; Bayer CFAs, "
                                        "at least 22x22 px, which camera-raw readers need).")


class CalibrationConfig(_Strict):
    enabled: bool = Field(True, description="Calibrate the camera from the rendered checkerboard views.")
    detector: Literal["sb", "classic"] = Field("sb", description="Corner detector.")
    fix_aspect_ratio: bool = Field(False, description="Constrain fx / fy.")
    per_channel: bool = Field(False, description="Also calibrate the raw R, G, B planes separately and report "
                                                 "their relative magnification (lateral chromatic aberration).")


class PipelineConfig(_Strict):
    """How each view is developed (sensor/pipeline.py): the steps in order, each a small function."""

    demosaic: str = Field("opencv", description="Demosaicing method, a key of sensor.demosaic.METHODS: bilinear, "
                                                "opencv, opencv_ea, opencv_vng, malvar2004, menon2007, libraw_ahd, "
                                                "libraw_dcb, libraw_dht, libraw_aahd, libraw_vng, libraw_ppg.")
    steps: list[dict] | None = Field(None, description="Explicit step list, e.g. [{step: black_level}, {step: "
                                                        "white_balance, method: as_shot}, {step: demosaic}, "
                                                        "{step: colour_correction, method: sensitivities}, "
                                                        "{step: srgb_png}]; default: that list.")

    chart_correction: str | None = Field(
        None, description="colour_correction.json written by `camsim calibrate colour` (white-balance gains, 3x3 "
                          "and root-polynomial matrices) for the steps with method: chart.")

    @model_validator(mode="after")
    def _chart_steps_need_file(self):
        uses_chart = any(step.get("method") == "chart" for step in self.steps or [])
        if uses_chart and self.chart_correction is None:
            raise ValueError("steps with method: chart need pipeline.chart_correction (a colour_correction.json "
                             "from camsim calibrate colour)")
        return self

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
            pipeline.validate_steps(steps)
        return steps


class CameraMotionConfig(_Strict):
    """Camera motion during the exposure (t = 0 when row 0 opens): velocities, or a second pose reached at
    end_time_s (constant-rate slerp of the rotation, linear in position)."""

    linear_velocity_m_per_s: Vec3 = Field((0.0, 0.0, 0.0), description="Velocity of the lens centre, world "
                                                                       "frame, m/s.")
    angular_velocity_deg_per_s: Vec3 = Field((0.0, 0.0, 0.0), description="Angular velocity about the camera's "
                                                                          "own axes (x right, y down, z forward), "
                                                                          "deg/s.")
    end_pose: PoseConfig | None = Field(None, description="Pose at end_time_s (instead of velocities); the view's "
                                                          "pose is the pose at t = 0.")
    end_time_s: Positive | None = Field(None, description="Time of end_pose, seconds (default: the exposure "
                                                          "time).")

    @model_validator(mode="after")
    def _one_description(self):
        moving = any(self.linear_velocity_m_per_s) or any(self.angular_velocity_deg_per_s)
        if self.end_pose is not None and moving:
            raise ValueError("give either velocities or end_pose, not both")
        if self.end_time_s is not None and self.end_pose is None:
            raise ValueError("end_time_s needs end_pose")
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


class Config(_Strict):
    name: str = Field("camsim", description="Run name.")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="Master seed; every stage derives its own stream.")
    camera: CameraConfig = CameraConfig()
    sensor: SensorConfig = SensorConfig()
    illumination: IlluminationConfig = IlluminationConfig()
    targets: list[Target] = Field(min_length=1, description="Targets in the scene.")
    views: ViewsConfig
    render: RenderConfig = RenderConfig()
    output: OutputConfig = OutputConfig()
    pipeline: PipelineConfig = PipelineConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    motion: MotionConfig = MotionConfig()
    study: dict | None = Field(None, description="Settings of a `camsim study ...` command (checked by that "
                                                 "command); camsim run ignores them.")
    flat_field: FlatFieldConfig = Field(FlatFieldConfig(), description="EMVA 1288 flat-field sequence "
                                        "(camsim calibrate radiometric).")
    _source: str = PrivateAttr("<config>")
    _lines: dict = PrivateAttr(default_factory=dict)

    def error(self, path: tuple, message: str) -> ConfigError:
        """A ConfigError for a problem found after validation (physics, geometry) at key ``path``."""
        line = yamlio.line_of(self._lines, path)
        where = f"{self._source}:{line}" if line else self._source
        return ConfigError(f"{where}: {_format_loc(path)}: {message}")

    @model_validator(mode="before")
    @classmethod
    def _apply_sensor_preset(cls, data):
        """sensor.preset NAME: the preset's camera and sensor values fill the keys the config leaves out."""
        if not isinstance(data, dict) or not isinstance(data.get("sensor"), dict) or not data["sensor"].get("preset"):
            return data
        preset = load_sensor_preset(data["sensor"]["preset"])
        data = dict(data)
        for section in ("camera", "sensor"):
            data[section] = {**preset.get(section, {}), **(data.get(section) or {})}
        return data

    @model_validator(mode="after")
    def _dng_size(self):
        from camsim.sensor.dng import MIN_SIZE_PX

        if self.output.dng and min(self.camera.resolution) < MIN_SIZE_PX:
            raise ValueError(f"output.dng: camera-raw readers need images of at least {MIN_SIZE_PX}x{MIN_SIZE_PX} "
                             f"px; camera.resolution is {list(self.camera.resolution)} (set output.dng: false)")
        return self

    @model_validator(mode="after")
    def _generate_needs_target(self):
        if self.views.generate is not None and not any(t.type == "checkerboard" for t in self.targets):
            raise ValueError("views.generate aims at the first checkerboard target; none is configured")
        return self


def sensor_presets() -> list[str]:
    """Names of the presets in sensor/presets (NAME.yaml; each file cites the source of every number)."""
    from camsim.sensor import PRESETS_DIR

    return sorted(p.stem for p in Path(PRESETS_DIR).glob("*.yaml"))


def load_sensor_preset(name: str) -> dict:
    from camsim.sensor import PRESETS_DIR

    path = Path(PRESETS_DIR) / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"sensor.preset: unknown {name!r}; allowed: {sensor_presets()}")
    return yaml.safe_load(path.read_text())


def _format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _data_path(loc: tuple, data) -> tuple:
    """Drop pydantic's union tags (e.g. 'checkerboard') that are not keys in the document."""
    path, node = [], data
    for part in loc:
        if isinstance(node, dict) and part in node:
            node = node[part]
            path.append(part)
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
            path.append(part)
        elif isinstance(node, dict) and part not in node and isinstance(part, str) and part in (
                "checkerboard", "emitter", "colorchecker", "edge", "function-after", "tagged-union", "float",
                "tuple[float, float]"):
            continue
        elif part in ("constrained-int", "literal['auto']"):  # union tags of render.spp (int | "auto")
            continue
        else:
            path.append(part)
            node = None
    return tuple(path)


def _message(err: dict) -> str:
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if err["type"] == "extra_forbidden":
        return "unknown key"
    if err["type"] == "missing":
        return "required key is missing"
    if err["type"] == "literal_error":
        return msg.replace("Input should be", "must be one of") + f"; got {err.get('input')!r}"
    if "input" in err and err["type"] not in ("model_type",) and not isinstance(err["input"], (dict, list)):
        msg += f"; got {err['input']!r}"
    return msg


def _allowed_keys(loc: tuple) -> str:
    """For an unknown key at pydantic location ``loc``: the keys allowed at that place."""
    model = Config
    tags = {"checkerboard": CheckerboardTarget, "emitter": EmitterTarget, "colorchecker": ColorCheckerTarget,
            "edge": EdgeTarget}
    for part in loc[:-1]:
        if part in tags:
            model = tags[part]
            continue
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return ""
        stack, found = [field.annotation], None
        while stack and found is None:
            ann = stack.pop()
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                found = ann
            stack.extend(getattr(ann, "__args__", ()))
        if found is None:
            return ""
        model = found
    return ", ".join(model.model_fields)


def parse(data, source: str = "<config>", lines: dict | None = None) -> Config:
    """Validate plain data; raise ConfigError with 'source:line: key.path: what is wrong' for the first problem."""
    lines = lines or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the config must be a YAML mapping of keys (name, seed, camera, sensor, "
                          "illumination, targets, views, render, output, pipeline, calibration)")
    try:
        config = Config.model_validate(data)
        config._source, config._lines = source, lines
        return config
    except ValidationError as exc:
        err = exc.errors()[0]
        path = _data_path(tuple(err["loc"]), data)
        line = yamlio.line_of(lines, path)
        where = f"{source}:{line}" if line else source
        msg = _message(err)
        if err["type"] == "extra_forbidden":
            allowed = _allowed_keys(tuple(err["loc"]))
            msg += f" (allowed here: {allowed})" if allowed else ""
        more = f" (and {len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
        raise ConfigError(f"{where}: {_format_loc(path)}: {msg}{more}") from None


def read_document(path: str | Path) -> tuple[object, dict]:
    """(data, line map) of a YAML file, loaded safely; ConfigError naming the file (and line) if it cannot be."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config ({exc.strerror})") from None
    try:
        return yamlio.load_with_lines(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        raise ConfigError(f"{where}: not valid YAML ({getattr(exc, 'problem', None) or exc})") from None


def load(path: str | Path) -> Config:
    """Read and validate a scene config file."""
    data, lines = read_document(path)
    return parse(data, str(path), lines)


def with_seed(config: Config, seed: int) -> Config:
    """``config`` with its seed replaced (the ``--seed`` option); ConfigError for a negative seed."""
    if seed < 0:
        raise ConfigError(f"--seed must be >= 0; got {seed}")
    return parse({**config.model_dump(mode="json"), "seed": seed}, config._source, config._lines)


def resolved_yaml(config: Config) -> str:
    """The config with every default filled in, as YAML (saved with each run)."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)


def json_schema() -> dict:
    return Config.model_json_schema()
