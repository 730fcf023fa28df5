"""The camera: its thin lens (distortion, glass, chromatic aberration, vignetting stop), where it looks from
(views: explicit poses or generated ones), how it moves during the exposure (motion), and the cameras of a rig.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from camsim.optics import lens as lens_math
from camsim.optics import poses
from camsim.optics.thin_lens import ThinLensCamera
from camsim.sensor import defaults as sensor_defaults

from .base import SAFE_NAME, SAFE_NAME_RULE, Angle, Direction, Place, Problem, Strict, config_file, safe_name

FNumber = Annotated[float, Field(ge=0.5, le=1000)]  # 0.5: the limit of a lens in air (NA 1)


class DistortionConfig(Strict):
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


class GlassConfig(Strict):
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


class ChromaticAberrationConfig(Strict):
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


class VignettingStopConfig(Strict):
    """Mechanical vignetting: a circular stop (lens hood, front barrel) in front of the lens."""

    radius_mm: Annotated[float, Field(gt=0, le=1e4)] = Field(description="Stop radius, millimetres.")
    distance_mm: Annotated[float, Field(gt=0, le=1e4)] = Field(description="Distance of the stop in front of "
                                                                           "the lens, millimetres.")


class RealLensConfig(Strict):
    """A real lens: either a prescription traced exactly through its surfaces (camsim.optics.prescription), a
    shipped name (``camsim lens`` lists them in its README section) or a file (pbrt-v4 .dat, ISET .json, Zemax
    .zmx, camsim .yaml) relative to the config's folder, scaled to ``camera.focal_length_mm``, stopped to
    ``camera.f_number`` and focused (by moving the whole lens) on ``camera.focus_distance_m``, measured from the
    film; or a lens from lensfun's database (camsim.optics.lensfun), whose measured distortion, TCA and
    vignetting at those settings the thin-lens camera applies."""

    prescription: str | None = Field(None, description="Shipped lens name (dgauss_50mm, wide_22mm, fisheye_10mm, "
                                                       "telephoto_250mm) or a prescription file.")
    lensfun: str | None = Field(None, description="A lens model as lensfun's database names it (e.g. 'Canon EF "
                                                  "50mm f/1.8 MkII'; case-insensitive; needs lensfunpy).")
    lensfun_maker: str | None = Field(None, description="The lens maker, where lensfun has the model name under "
                                                        "several makers.")

    @field_validator("prescription", mode="after")
    @classmethod
    def _known(cls, value: str | None, info: ValidationInfo) -> str | None:
        from camsim import lenses

        if value is None or value in lenses.shipped_names():
            return value
        return str(config_file(value, info, "prescription file"))

    @model_validator(mode="after")
    def _one(self):
        if (self.prescription is None) == (self.lensfun is None):
            raise Problem(("prescription",), "give exactly one of prescription or lensfun")
        if self.lensfun_maker is not None and self.lensfun is None:
            raise Problem(("lensfun_maker",), "names the maker of a lensfun lens; give lensfun too")
        return self

    def design(self):
        from camsim import lenses

        return lenses.read(self.prescription)

    def camera(self, base: ThinLensCamera):
        """The camera with this lens on ``base``'s sensor and settings."""
        if self.lensfun is not None:
            from camsim.optics.lensfun import LensfunCamera

            return LensfunCamera.for_camera(base, self.lensfun, self.lensfun_maker)
        from camsim.optics.real_lens import RealLensCamera

        return RealLensCamera.for_camera(base, self.design())


class CameraConfig(Strict):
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
    lens: RealLensConfig | None = Field(None, description="A real lens prescription traced exactly instead of the "
                                                          "thin lens (its own distortion, colour and vignetting).")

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

    def _check_real_lens(self) -> None:
        """A real lens brings its own aberrations; it must reach the f-number, focus at the distance and cover the
        sensor (camsim.optics.real_lens builds the camera the run will use)."""
        own = [k for k in ("distortion", "chromatic_aberration", "vignetting_stop") if getattr(self, k) is not None]
        if own or (self.pinhole and self.lens.lensfun is None):
            key = own[0] if own else "pinhole"
            raise Problem((key,), "the real lens (camera.lens) has its own distortion, chromatic aberration and "
                          "vignetting; remove camera." + key)
        px, py = self.pitch_um
        base = ThinLensCamera(self.focal_length_mm * 1e-3, self.f_number, self.focus_distance_m,
                              (px * 1e-6, py * 1e-6), tuple(self.resolution), tuple(self.principal_point_offset_px))
        try:
            self.lens.camera(base)
        except ValueError as exc:
            # the message names the key at fault (camera.f_number, camera.focus_distance_m, camera.lens, ...)
            key, sep, rest = str(exc).partition(": ")
            path = tuple(key.removeprefix("camera.").split(".")) if sep and key.startswith("camera.") else \
                ("lens", "prescription" if self.lens.lensfun is None else "lensfun")
            raise Problem(path, rest if sep and key.startswith("camera.") else str(exc)) from None

    @model_validator(mode="after")
    def _physics(self):
        if self.focus_distance_m * 1e3 <= self.focal_length_mm:
            raise Problem(("focus_distance_m",), f"must be beyond the focal length ({self.focal_length_mm:g} mm = "
                          f"{self.focal_length_mm / 1e3:g} m); got {self.focus_distance_m:g}")
        (w, h), (ox, oy) = self.resolution, self.principal_point_offset_px
        if abs(ox) > w or abs(oy) > h:
            raise Problem(("principal_point_offset_px",), f"must stay within the image size ({w}, {h}) px of the "
                          f"centre; got {[ox, oy]}")
        if self.lens is not None:
            self._check_real_lens()
        fisheye = self.fisheye_coefficients is not None
        if fisheye and (self.chromatic_aberration is not None or self.vignetting_stop is not None):
            raise Problem(("distortion",), "a kannala_brandt fisheye renders without chromatic_aberration and "
                          "vignetting_stop (not implemented for it); remove those")
        if fisheye or any(self.distortion_coefficients):
            px, py = self.pitch_um
            # the K of camsim.assemble.lens_of, built here because the check belongs to the config's own keys
            K = ThinLensCamera(self.focal_length_mm * 1e-3, self.f_number, self.focus_distance_m,
                               (px * 1e-6, py * 1e-6), (w, h), (ox, oy)).K
            problem = (lens_math.kb_invertibility_error(self.fisheye_coefficients, K, (w, h)) if fisheye else None) \
                or (lens_math.invertibility_error(self.distortion_coefficients, K, (w, h))
                    if any(self.distortion_coefficients) else None)
            if problem:
                raise Problem(("distortion",), problem)
        return self


class PoseConfig(Strict):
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
        return safe_name(name)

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


class GenerateViews(Strict):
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


class ViewsConfig(Strict):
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


class CameraMotionConfig(Strict):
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


class MotionConfig(Strict):
    camera: CameraMotionConfig = Field(CameraMotionConfig(), description="Camera motion during the exposure.")
    subframes: Annotated[int, Field(ge=1, le=1024)] = Field(
        1, description="Sub-frames for moving targets (targets[].velocity_m_per_s): objects are placed at each "
                       "sub-frame's mid-time; camera motion is continuous within each.")


class RigCameraConfig(Strict):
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
        return safe_name(name)


class RigConfig(Strict):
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
