"""What the calibration commands do with the renders: the geometric calibration of a run (calibration) and the
EMVA 1288 flat-field sequence of ``camsim calibrate radiometric`` (flat_field).
"""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from .base import Problem, Strict

class CalibrationConfig(Strict):
    enabled: bool = Field(True, description="Calibrate the camera from the rendered checkerboard views.")
    detector: Literal["sb", "classic"] = Field("sb", description="Corner detector.")
    fix_aspect_ratio: bool = Field(False, description="Constrain fx / fy.")
    per_channel: bool = Field(False, description="Also calibrate the raw R, G, B planes separately and report "
                                                 "their relative magnification (lateral chromatic aberration).")
    model: Literal["auto", "auto_pinhole", "k1k2", "k1k2p1p2", "k1k2p1p2k3", "rational", "thin_prism",
                   "fisheye"] = Field(
        "auto", description="Distortion model fitted (calibrate.models): k1k2, k1k2p1p2, k1k2p1p2k3 (OpenCV's 5 "
                            "coefficients), rational (k1-k6, p1, p2), thin_prism (5 coefficients + s1-s4), fisheye "
                            "(Kannala-Brandt k1-k4, cv2.fisheye); auto: the model of least BIC among those whose every "
                            "parameter the data determine (stated in the summary): the Brown-Conrady ones, and "
                            "fisheye too when a corner lies 60 degrees or more off axis under a fisheye fit (the "
                            "data's, never the truth's, field of view); auto_pinhole: of the same chain the "
                            "smallest whose left-out terms move no pinhole parameter (fx, fy, cx, cy) by 1 of its "
                            "std (keeps p1, p2 that BIC drops while cx, cy absorb them; README, Model choice).")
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
        candidates = models.AUTO_CANDIDATES if self.model in models.AUTO_CHOICES else (self.model,)
        try:
            if self.model in models.AUTO_CHOICES:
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


class FlatFieldConfig(Strict):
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
