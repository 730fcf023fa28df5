"""The image pipeline as a list of small steps (the config's ``pipeline.steps``), each ``f(state, **params)``.

A step reads and replaces ``state.image`` (and records what it did in ``state.record``); output steps write files
next to ``state.out_stem``. Order as in Ramanath et al. 2005 ("Color image processing pipeline", IEEE SPM 22(1)):
black level -> white balance (on the mosaic) -> demosaic -> colour correction -> encodings.

Steps: black_level; white_balance(method = as_shot | gray_world | chart); highlights(mode = clip | blend |
reconstruct, saturation_dn); demosaic(method); colour_correction (method = sensitivities | chart, model = 3x3 |
root_polynomial); linear_exr(colourspace = ACES2065-1 | sRGB); tiff16(encoding = srgb | linear); srgb_png.
``validate_steps`` checks names, parameters and their values (and that a monochrome image gets no colour step, and
that highlights comes after white_balance, and blend or reconstruct after demosaic) before anything runs. A
monochrome image ([H, W, 1]) passes black_level and demosaic and is written as grey: a one-channel EXR, a 16-bit
grey TIFF, an 8-bit grey PNG. Output files say what they hold: the EXR's ``chromaticities``, the TIFF's ICC
profile.
"""

import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path

import colour
import numpy as np
import tifffile

from . import io as sensor_io
from . import isp
from .demosaic import RGB, demosaic as demosaic_image

ROOT_POLYNOMIAL_DEGREE = 2  # Finlayson, Mackiewicz & Hurlbert 2015: 6 terms, exposure-invariant


@dataclass
class PipelineState:
    """What the steps share. image: the current image (the mosaic, then [H, W, 3]); camera_rgb: the white-balanced
    demosaiced camera RGB of the values the sensor recorded, before highlight handling (kept for geometry:
    linear gray; see ``highlights``); recorded: the white-balanced mosaic as recorded, kept by a clip before
    demosaic for camera_rgb; spectral: (wavelengths_nm, qe, illuminant) of the simulated camera, for as-shot
    white balance and the sensitivity-based CCM; chart: optional fitted chart correction {"wb_gains": [3],
    "ccm": 3x3 or None, "root_polynomial": 3x6 or None}."""

    image: np.ndarray
    pattern: object
    black_level_dn: float
    white_level_dn: float
    channel_names: tuple = RGB
    spectral: tuple | None = None
    chart: dict | None = None
    out_stem: Path | None = None
    camera_rgb: np.ndarray | None = None
    recorded: np.ndarray | None = None
    record: dict = field(default_factory=dict)


def black_level(state):
    """x = (DN - black) / (white - black)."""
    state.image = isp.normalise_raw(state.image, state.black_level_dn, state.white_level_dn)


def white_balance(state, method="as_shot"):
    """x'_c = g_c x_c on the mosaic. as_shot: g from the illuminant through the camera's sensitivities (a white
    lit by it becomes neutral); gray_world: g_c = mean_G / mean_c; chart: the gains measured on a chart's neutral
    patches (``state.chart["wb_gains"]``)."""
    if method == "as_shot":
        if state.spectral is None:
            raise ValueError("pipeline white_balance: method 'as_shot' needs the camera's sensitivities")
        gains = isp.illuminant_white_balance_gains(*state.spectral, state.channel_names)
    elif method == "gray_world":
        gains = isp.gray_world_gains(state.image, state.pattern, state.channel_names)
    else:
        if not state.chart or "wb_gains" not in state.chart:
            raise ValueError("pipeline white_balance: method 'chart' needs a fitted chart (camsim calibrate colour)")
        gains = np.asarray(state.chart["wb_gains"], np.float32)
    state.record["wb_gains"] = np.asarray(gains, np.float64).tolist()
    state.image = isp.apply_white_balance(state.image, gains, state.pattern, state.channel_names)


def highlights(state, mode="clip", saturation_dn=None):
    """What white balance does to clipped raw values, which would otherwise turn clipped whites magenta (the
    gains lift the less amplified clipped channels above the most amplified ones). The raw saturation level
    ``saturation_dn`` (default: the white level; camsim.assemble gives the sensor's full well less its noise)
    becomes s = (sat - black) / (white - black), and channel c's white-balanced saturation level S_c = g_c s
    (the gains of the white_balance step before; 1 without one). Modes, after dcraw / LibRaw's -H:

    clip (-H 0; before or after demosaic): every value is clipped at L = min_c S_c, the largest value every
    channel can record, so a pixel saturated in all channels becomes neutral (L, L, L); an image whose white-
    balanced values all lie below L is unchanged, bit for bit. blend (-H 2; after demosaic):
    ``isp.blend_highlights``, pixels above L keep their lightness R + G + B and take the chroma of their values
    clipped at L. reconstruct (after demosaic): ``isp.reconstruct_highlights``, clipped channels (at or above
    0.99 S_c) rebuilt from the unclipped ones with the colour ratios of the unclipped surroundings; pixels clipped
    in every channel become neutral, at their brightest channel or the brightness of the rebuilt rim around them.
    blend and reconstruct leave pixels below L (blend) or with no clipped channel (reconstruct) as they are.

    The step is colour rendering: it changes ``state.image`` only, never ``state.camera_rgb``, the image geometry
    is measured on. Clipping a channel at L where the sensor recorded more (a red or blue photosite below its
    own saturation S_c next to a saturated green one) flattens the edges of clipped squares unevenly, colour by
    colour: on a distorted 800x600 camera with whites at 180 % of the full well (16 views, 32 spp), corners
    from camera RGB clipped before demosaic lie 0.121 px RMS from the truth's projection, 0.103 px clipped after
    it, 0.080 px from the recorded values (0.040 px for all three at 70 %). A clip before demosaic therefore keeps
    the recorded mosaic for the demosaic step's camera RGB."""
    black, white = state.black_level_dn, state.white_level_dn
    sat = white if saturation_dn is None else saturation_dn
    # the same float32 arithmetic as isp.normalise_raw and apply_white_balance: a raw value at the saturation
    # level lands exactly on s, and its white-balanced value exactly on S_c
    s = (np.float32(sat) - np.float32(black)) / np.float32(white - black)
    gains = state.record.get("wb_gains", np.ones(len(state.channel_names)))
    levels = np.asarray(gains, dtype=np.float32) * s
    level = levels.min()
    if mode == "clip":
        if state.camera_rgb is None and state.image.max() > level:  # before demosaic, something to clip
            state.recorded = state.image
        state.image = isp.clip_highlights(state.image, level)
    else:
        if state.image.ndim != 3 or state.image.shape[2] != 3:
            raise ValueError(f"pipeline highlights: mode {mode!r} needs demosaiced RGB (place it after demosaic)")
        state.image = (isp.blend_highlights(state.image, level) if mode == "blend"
                       else isp.reconstruct_highlights(state.image, levels))
    state.record["highlights"] = {"mode": mode, "saturation": float(s), "clip_levels": levels.tolist()}


def saturation_dn(sensor, sigmas=4.0):
    """The raw level at which a pixel of ``sensor`` (a SensorModel) counts as saturated: the ADC's white level
    when it clips first, else the full well in DN less ``sigmas`` standard deviations of the noise added after
    the full-well limit (read, row and DSNU noise, and rounding: sensor.noise_model), rounded down to a whole DN,
    so that saturated pixels, scattered by that noise, lie above it."""
    full, white = sensor.full_well_dn, sensor.white_level_dn
    if full >= white:
        return float(white)
    n = sensor.noise_model
    electrons = [sensor.read_noise_e if sensor.read_noise else 0.0, n.row_noise_e, n.dsnu_pixel_e, n.dsnu_row_e,
                 n.dsnu_column_e]
    sigma_dn = math.sqrt(sum(e * e for e in electrons) * sensor.gain_dn_per_e ** 2 + 1.0 / 12.0)
    return float(max(sensor.black_level_dn + 1, math.floor(full - sigmas * sigma_dn)))  # a whole DN (the DNG's)


def demosaic(state, method="opencv"):
    """Any method of sensor.demosaic.METHODS; the result is kept as ``state.camera_rgb``, or that of the recorded
    mosaic a highlights clip kept (``highlights``). Without a mosaic (3-chip, stacked, mono, or a tile already
    demosaiced by sensor.demosaic_generic) the image passes through."""
    def develop(image):
        return image if state.pattern is None else demosaic_image(image, state.pattern, method)

    state.image = develop(state.image)
    state.camera_rgb = state.image if state.recorded is None else develop(state.recorded)
    state.recorded = None


def colour_correction(state, method="sensitivities", model="3x3"):
    """Camera RGB -> linear sRGB. sensitivities: fitted on the ColorChecker's spectra through the simulated
    camera (isp.chart_colours; 3x3 white-preserving, or root-polynomial degree 2 by colour-science's
    Finlayson 2015); chart: the correction measured on a rendered or photographed chart."""
    if method == "sensitivities":
        if state.spectral is None:
            raise ValueError("pipeline colour_correction: method 'sensitivities' needs the camera's sensitivities")
        camera, target = isp.chart_colours(*state.spectral)[:2]
        if model == "3x3":
            state.image = isp.apply_ccm(state.image, isp.fit_ccm(camera, target))
        else:
            matrix = colour.matrix_colour_correction(camera, target, method="Finlayson 2015",
                                                     degree=ROOT_POLYNOMIAL_DEGREE)
            state.image = apply_root_polynomial(state.image, matrix)
    else:
        key = "ccm" if model == "3x3" else "root_polynomial"
        if not state.chart or state.chart.get(key) is None:
            raise ValueError(f"pipeline colour_correction: method 'chart' needs a fitted {model} correction")
        matrix = np.asarray(state.chart[key])
        state.image = (isp.apply_ccm(state.image, matrix) if model == "3x3"
                       else apply_root_polynomial(state.image, matrix))


def apply_root_polynomial(rgb, matrix):
    """rgb_out = M phi(rgb), phi the degree-2 root-polynomial expansion (R, G, B, sqrt(RG), sqrt(GB), sqrt(RB))
    of Finlayson et al. 2015 (colour.characterisation.polynomial_expansion_Finlayson2015); negatives -> 0 first
    (the square roots need them non-negative)."""
    flat = np.clip(rgb.reshape(-1, 3), 0, None).astype(np.float64)
    expanded = colour.characterisation.polynomial_expansion_Finlayson2015(flat, ROOT_POLYNOMIAL_DEGREE, True)
    return (expanded @ np.asarray(matrix).T).reshape(rgb.shape).astype(np.float32)


def _output_path(state, suffix):
    if state.out_stem is None:
        raise ValueError("pipeline: an output step needs an output location")
    return Path(f"{state.out_stem}{suffix}")


def squeeze_mono(image):
    """A one-channel image [H, W, 1] as [H, W] (what is written as grey); any other image as it is."""
    return image[..., 0] if image.ndim == 3 and image.shape[2] == 1 else image


def linear_exr(state, colourspace="ACES2065-1"):
    """Scene-referred linear OpenEXR (float32): linear sRGB as it is, or converted to ACES2065-1 (AP0, its white
    ~D60, Bradford-adapted from D65 by colour.RGB_to_RGB), with the standard ``chromaticities`` attribute of
    those primaries and white (sensor.io.exr_chromaticities); a monochrome image as one channel "Y" (no
    chromaticities: it is the sensor's signal, not CIE luminance)."""
    image = squeeze_mono(state.image)
    if image.ndim == 2:
        sensor_io.write_exr(_output_path(state, ".exr"), image, ("Y",))
        return
    if colourspace == "ACES2065-1":
        image = colour.RGB_to_RGB(image, "sRGB", "ACES2065-1", chromatic_adaptation_transform="Bradford",
                                  apply_cctf_decoding=False, apply_cctf_encoding=False).astype(np.float32)
    sensor_io.write_exr(_output_path(state, ".exr"), image,
                        attributes={"chromaticities": sensor_io.exr_chromaticities(colourspace)})


def tiff16(state, encoding="srgb"):
    """16-bit TIFF (RGB, or grey for a monochrome image): sRGB-encoded (IEC 61966-2-1) or linear, clipped to
    [0, 1], round to nearest; the ICC profile of that encoding (sensor.io.icc_profile: sRGB, or linear sRGB;
    grey ones with the same tone curve) in tag 34675 InterColorProfile."""
    image = squeeze_mono(state.image)
    values = isp.encode_srgb(image) if encoding == "srgb" else np.clip(image, 0, 1)
    data = np.rint(values * 65535).astype(np.uint16)
    icc = sensor_io.icc_profile(encoding, grey=image.ndim == 2)
    tifffile.imwrite(_output_path(state, ".tif"), data, photometric="minisblack" if image.ndim == 2 else "rgb",
                     metadata=None, software=False, extratags=[(34675, 7, len(icc), icc, True)])


def srgb_png(state):
    """8-bit sRGB PNG (the developed image every run writes; grey for a monochrome image)."""
    sensor_io.write_srgb_png(_output_path(state, ".png"), isp.to_srgb8(squeeze_mono(state.image)))


STEPS = {f.__name__: f for f in (black_level, white_balance, highlights, demosaic, colour_correction, linear_exr,
                                 tiff16, srgb_png)}
HIGHLIGHT_MODES = ("clip", "blend", "reconstruct")
# The values each step parameter takes (the demosaic methods are the registry's).
OPTIONS = {
    ("white_balance", "method"): ("as_shot", "gray_world", "chart"),
    ("highlights", "mode"): HIGHLIGHT_MODES,
    ("colour_correction", "method"): ("sensitivities", "chart"),
    ("colour_correction", "model"): ("3x3", "root_polynomial"),
    ("linear_exr", "colourspace"): ("ACES2065-1", "sRGB"),
    ("tiff16", "encoding"): ("srgb", "linear"),
}
# Parameters that take a number (DN) rather than one of OPTIONS.
NUMBERS = {("highlights", "saturation_dn")}
COLOUR_ONLY = ("white_balance", "highlights", "colour_correction")
OUTPUT_STEPS = ("linear_exr", "tiff16", "srgb_png")


class StepError(ValueError):
    """A step list that cannot run: ``index`` of the step and ``key`` (a parameter name, or empty)."""

    def __init__(self, index: int, key: tuple, message: str):
        super().__init__(message)
        self.index, self.key = index, key


def default_steps(demosaic_method="opencv", channels=3, highlights="clip"):
    """The run's default: black level, as-shot white balance, highlights (``highlights`` mode: clip right after
    white balance, blend or reconstruct after demosaic), demosaic, CCM from the sensitivities, sRGB PNG; for one
    channel (mono) black level, demosaic (a pass-through) and the grey PNG."""
    if channels == 1:
        return [{"step": "black_level"}, {"step": "demosaic", "method": demosaic_method}, {"step": "srgb_png"}]
    return with_highlights([{"step": "black_level"}, {"step": "white_balance", "method": "as_shot"},
                            {"step": "demosaic", "method": demosaic_method},
                            {"step": "colour_correction", "method": "sensitivities"}, {"step": "srgb_png"}],
                           highlights)


def with_highlights(steps, mode="clip", saturation_dn=None):
    """``steps`` (not changed) with a highlights step: a list that has one keeps it (``saturation_dn``, when
    given, fills it in where the step does not name one); one with a white_balance step gets {step: highlights,
    mode} right after it (clip) or after the demosaic step that follows it (blend, reconstruct); a list without
    white balance (mono) stays as it is."""
    steps = [dict(spec) for spec in steps]
    names = [spec.get("step") for spec in steps]
    if "highlights" not in names:
        if "white_balance" not in names:
            return steps
        at = len(names) - 1 - names[::-1].index("white_balance")
        if mode != "clip" and "demosaic" in names[at:]:
            at += names[at:].index("demosaic")
        steps.insert(at + 1, {"step": "highlights", "mode": mode})
    if saturation_dn is not None:
        for spec in steps:
            if spec.get("step") == "highlights":
                spec.setdefault("saturation_dn", float(saturation_dn))
    return steps


def validate_steps(steps, channels=None):
    """Raise StepError for the first step whose name, parameters or their values are unknown, or that needs
    colour when ``channels`` is 1 (a monochrome sensor)."""
    from .demosaic import METHODS

    if not isinstance(steps, (list, tuple)):
        raise StepError(0, (), "pipeline steps must be a list of {step: NAME, ...} mappings")
    for i, spec in enumerate(steps):
        name = spec.get("step") if isinstance(spec, dict) else None
        if name not in STEPS:
            raise StepError(i, ("step",), f"unknown step {name!r}; allowed: {', '.join(STEPS)}")
        allowed = list(inspect.signature(STEPS[name]).parameters)[1:]
        for key, value in spec.items():
            if key == "step":
                continue
            if key not in allowed:
                raise StepError(i, (key,), f"unknown parameter of {name}; allowed: {', '.join(allowed) or 'none'}")
            if (name, key) in NUMBERS:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 65536:
                    raise StepError(i, (key,), f"{name} {key} must be a number of DN in (0, 65536); got {value!r}")
                continue
            options = tuple(sorted(METHODS)) if (name, key) == ("demosaic", "method") else OPTIONS[(name, key)]
            if value not in options:
                raise StepError(i, (key,), f"{name} {key} must be one of {', '.join(options)}; got {value!r}")
        if channels == 1 and name in COLOUR_ONLY:
            raise StepError(i, ("step",), f"{name} needs a colour sensor; this one has one channel (mono)")
        if name == "highlights":
            names = [s.get("step") if isinstance(s, dict) else None for s in steps]
            if "white_balance" in names[i:]:
                raise StepError(i, ("step",), "highlights must come after white_balance (it works on the "
                                "white-balanced saturation levels)")
            mode = spec.get("mode", "clip")
            if mode != "clip" and "demosaic" in names[i:]:
                raise StepError(i, ("mode",), f"highlights mode {mode} works on demosaiced RGB: place it after "
                                "demosaic (mode clip works before it too)")
    return steps


def run_steps(state, steps):
    """Apply each step in order (checked by ``validate_steps`` first); returns ``state``."""
    for spec in validate_steps(steps, channels=len(state.channel_names)):
        params = {k: v for k, v in spec.items() if k != "step"}
        STEPS[spec["step"]](state, **params)
    return state
