"""The whole config: ``Config`` holds one model per section (camsim.config.camera, sensor, scene, targets,
render, calibration), fills the keys a sensor preset gives, and checks what spans sections (a DNG's size, views or
a scene's own camera, the rig's cameras, the sampler for these sample counts).
"""
from __future__ import annotations

from typing import Annotated

from pydantic import Field, ValidationError, field_validator, model_validator

from .base import SAFE_NAME, SAFE_NAME_RULE, Documented, Problem, safe_name
from .calibration import CalibrationConfig, FlatFieldConfig
from .camera import CameraConfig, MotionConfig, RigConfig, ViewsConfig
from .errors import ConfigError, located
from .render import OutputConfig, PipelineConfig, RenderConfig
from .scene import IlluminationConfig, SceneConfig
from .sensor import SensorConfig, load_sensor_preset, sensor_presets
from .targets import CORNER_TARGETS, AprilGridTarget, CharucoTarget, CheckerboardTarget, Target

# No docstring: the JSON Schema takes a model's docstring as its description, and the config's has none.
class Config(Documented):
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

    @field_validator("name")
    @classmethod
    def _safe(cls, name):
        return safe_name(name)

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
        return located(self.source_file, self.line_map, tuple(path), message)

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
        fewest = self.render_pass_counts()[0]
        if self.render.spp == "auto" and self.render.max_spp < fewest and self.render.sampler != "independent":
            raise Problem(("render", "max_spp"), f"must be at least {fewest} here: spp: auto's fewest samples per "
                          f"pixel, one pass of the fewest that the sampler renders without correlated dimensions "
                          f"for this integrator and lights (render.sampler: independent allows fewer); got "
                          f"{self.render.max_spp}")
        return self

    def render_pass_counts(self) -> list[int]:
        """Samples per pass of the renders the config asks for: the film's passes (with spp: auto, its fewest:
        min_spp raised to the fewest that the sampler's dimensions read here need, camsim.adaptive.base_pass) and
        the spectral cube's single pass."""
        from camsim.renderer.render import MULTIJITTER_MIN, dimensions_read

        r = self.render
        least = MULTIJITTER_MIN[dimensions_read(self.integrator, self.area_lights)]
        counts = [max(r.min_spp, least) if r.spp == "auto" else r.spp // (2 if r.noise_budget else 1)]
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
