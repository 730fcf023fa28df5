"""What a run makes of each view: the render (samples, sampler, integrator, a spectral cube), the files it
writes (output), and how each view is developed (pipeline, with a chart correction from ``camsim calibrate
colour``).
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from camsim.calibrate import jsonio
from camsim.noise_budget import TARGET_RATIO

from .base import Problem, Strict, config_file

class SpectralCubeConfig(Strict):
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


class IntegratorConfig(Strict):
    """Mitsuba's light transport: ``direct`` (one bounce: exact for camsim's flat targets under its directional
    light), ``path`` (unidirectional path tracing, interreflection) or ``volpath`` (path tracing through media)."""

    type: Literal["auto", "direct", "path", "volpath"] = Field(
        "auto", description="auto: path with a scene: block, else direct.")
    max_depth: Annotated[int, Field(ge=-1, le=1024)] = Field(
        8, description="Longest path, in vertices (Mitsuba's max_depth; -1 unbounded; path and volpath).")
    rr_depth: Annotated[int, Field(ge=1, le=1024)] = Field(
        5, description="Depth at which Russian roulette starts ending paths (path and volpath).")


DRAFT_SPP = 4


class RenderConfig(Strict):
    spp: Annotated[int, Field(ge=1, le=65536)] | Literal["auto"] = Field(
        32, description="Samples per pixel for the channel integrals, the total of both passes when noise_budget "
        "is on (each pass must be a count the sampler uses as it is: stratified a square, ldsampler a power of 4, "
        "multijitter a product a x b with a = floor(sqrt(n)); any for independent); auto: adaptive sampling, each "
        "pixel as many samples as keep its render variance below noise_budget x its own photon shot-noise "
        "variance, from min_spp to max_spp (camsim.adaptive).")
    # A strict bool: 0 and 1 are numbers, not false and true (as true is never a number), nor is "yes" (a quoted
    # word) true. The number is read as every other one (1e-3, which YAML 1.1 reads as a string, too).
    noise_budget: Annotated[bool, Field(strict=True)] | Annotated[float, Field(gt=0, le=1)] = Field(
        True, description="The render's variance allowed, as a fraction alpha^2 in (0, 1] of the photon shot-noise "
        "variance; true: 0.1 (render noise at most 0.32x the shot noise, the total noise up by at most 4.9 %); a "
        "number is the fraction itself (1 is alpha^2 = 1.0, not true; 0 is refused: false turns it off). With a "
        "fixed spp each view renders as two independent half-spp passes (their mean is the film) and the ratio at "
        "mid-grey is reported per view, warning above it; false: one pass, nothing measured (not with spp: auto, "
        "which allocates samples to the budget per pixel).")
    min_spp: Annotated[int, Field(ge=1, le=65536)] = Field(
        16, description="Fewest samples per pixel of spp: auto (raised to the sampler's fewest unbiased samples per "
        "pass and to a square: multijitter's strata).")
    max_spp: Annotated[int, Field(ge=2, le=65536)] = Field(1024, description="Most samples per pixel of spp: auto "
                                                                             "(pixels that reach it unmet are "
                                                                             "counted).")
    corner_max_spp: Annotated[int, Field(ge=2, le=65536)] | None = Field(
        None, description="Most samples per pixel of spp: auto within 12 px of a calibration board's projected inner "
        "corners, where the corners are detected (the render's share of the corner noise: "
        "render/noise_budget.json corner_noise); default max_spp.")
    quality: Literal["final", "draft"] = Field(
        "final", description="draft: a first look in seconds (4 spp, one pass, no noise budget; every output is "
        "marked draft); `camsim run --preview` sets it.")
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

    @property
    def budget_fraction(self) -> float | None:
        """alpha^2: the render variance allowed per unit of shot-noise variance (None: noise_budget false)."""
        if self.noise_budget is False:
            return None
        return TARGET_RATIO if self.noise_budget is True else float(self.noise_budget)

    @model_validator(mode="after")
    def _draft(self):
        """quality: draft renders 4 spp in one pass (the independent sampler with sampler: auto), the spectral
        cube too, nothing measured."""
        if self.quality == "draft":
            object.__setattr__(self, "spp", DRAFT_SPP)
            object.__setattr__(self, "noise_budget", False)
            if self.spectral_cube is not None:
                object.__setattr__(self.spectral_cube, "spp", DRAFT_SPP)
        return self

    @model_validator(mode="after")
    def _sample_counts(self):
        from camsim.renderer.render import BIASED, sample_count_problem

        def counts(n):  # a biased sampler is refused above 1 per pass (Config.sampler_problems): no count advice
            return None if self.sampler in BIASED and n > 1 else sample_count_problem(self.sampler, n)

        if self.spp == "auto" and self.noise_budget is False:
            raise Problem(("noise_budget",), "spp: auto allocates samples to the noise budget, so it cannot be false "
                          "(give true, a fraction in (0, 1], or a fixed spp)")
        if self.spp == "auto" and self.min_spp > self.max_spp:  # named: the one the config sets (min_spp if both)
            if "min_spp" in self.model_fields_set:
                raise Problem(("min_spp",), f"must be at most max_spp ({self.max_spp}); got {self.min_spp}")
            raise Problem(("max_spp",), f"must be at least min_spp ({self.min_spp}, its default); got {self.max_spp}")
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


class OutputConfig(Strict):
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


class PipelineConfig(Strict):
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
        path = config_file(name, info, "chart correction")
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
