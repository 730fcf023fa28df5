"""Config -> the objects each stage takes, in one place: the lens, the sensor and its noise model, the views, the
spectral set-up (wavelength grid, film bands, illuminant, the colour pipeline's inputs), the pipeline steps, the
DNG tags, the ground truth. ``camsim run``, every study and command, and ``camsim validate`` build through
``assemble``, which turns every construction error into a config error naming the key, and adds what a run would
find out only later: targets behind the camera (``views_of``), a run that cannot fit in memory
(``camsim.limits``), the board out of view and exposure that clips (``camsim.checks``).

Nothing here imports Mitsuba; the render set-up (the Mitsuba scene) is ``camsim.capture``'s.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from camsim.calibrate import camera_model
from camsim.optics import boards as board_geometry
from camsim.optics import poses, projection, spectra
from camsim.optics import targets as target_geometry
from camsim.optics.thin_lens import ThinLensCamera
from camsim.sensor import demosaic_generic, dng, isp
from camsim.sensor import pipeline as sensor_pipeline
from camsim.sensor.cfa import BAYER_PATTERNS, pattern_array
from camsim.sensor.model import SensorModel
from camsim.sensor.noise_model import NoiseModel

from . import checks, limits, seeds
from . import config as cfgmod


@dataclass(frozen=True)
class ConfigView:
    """One camera pose as the config gives it: name, R (world -> camera), t (m), and where it came from in the
    config (its key, for messages); the truth's ``calibrate.camera_model.View`` is its name and pose."""

    name: str
    R: np.ndarray
    t: np.ndarray
    key: tuple


@dataclass(frozen=True)
class Colour:
    """The spectral side of the camera: wavelength grid [nm], the sensor's film band weights [n_wl, C] and their
    scale [e-/J], the illuminant's relative spectrum, the camera-RGB quantum efficiency [n_wl, 3] (for a non-Bayer
    tile: its channels mapped to RGB), the tile's channels and that map (None for Bayer or no mosaic), and the
    as-shot white balance gains and colour matrix (None for a monochrome sensor)."""

    wavelengths: np.ndarray
    band_weights: np.ndarray
    band_scale: float
    illuminant: np.ndarray
    qe_rgb: np.ndarray
    tile_channels: tuple | None
    to_rgb: np.ndarray | None
    wb_gains: np.ndarray | None
    ccm: np.ndarray | None

    @property
    def bands(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The film's (wavelengths, weights) pairs, one per sensor channel."""
        return [(self.wavelengths, self.band_weights[:, c]) for c in range(self.band_weights.shape[1])]

    @property
    def spectral(self) -> tuple:
        """(wavelengths, QE, illuminant) for the pipeline's as-shot white balance and sensitivity CCM."""
        return (self.wavelengths, self.qe_rgb, self.illuminant)


@dataclass(frozen=True)
class Assembly:
    """Everything a config builds, before anything is rendered."""

    cfg: cfgmod.Config
    lens: ThinLensCamera
    sensor: SensorModel
    views: list[ConfigView]
    colour: Colour
    steps: list[dict]
    chart: dict | None
    dng_tags: dict | None
    warnings: list[str] = field(default_factory=list)
    user: object | None = None  # the user's scene (scene: block; renderer.user_scene.UserScene: the Mitsuba scene
    #                             loaded in the run's variant, the digest of what was loaded), or None

    @property
    def truth(self) -> camera_model.CameraModel:
        return truth_model(self.cfg, self.lens, self.views)

    @property
    def board(self) -> cfgmod.CheckerboardTarget | None:
        return self.cfg.board

    @property
    def saturation_dn(self) -> float:
        return sensor_pipeline.saturation_dn(self.sensor)

    @property
    def calibrates(self) -> bool:
        return self.cfg.calibration.enabled and self.board is not None

    def develop(self, frame, out_stem=None):
        """The configured pipeline on a RawFrame: its PipelineState. ``out_stem`` None skips the output steps.
        The raw is normalised by the level where the pixels saturate (sensor.pipeline.saturation_dn, the DNG's
        WhiteLevel), not the ADC's maximum, as a raw developer reading the DNG does: a clipped white is 1.0."""
        raw, pattern, names = frame.dn, frame.cfa_pattern, frame.channel_names
        if self.colour.to_rgb is not None:  # a non-Bayer tile: demosaic to camera RGB in DN, then no mosaic
            raw = demosaic_generic.mosaic_to_rgb_dn(raw, pattern, frame.black_level_dn, self.colour.tile_channels,
                                                    self.colour.to_rgb)
            pattern, names = None, ("R", "G", "B")
        steps = self.steps if out_stem is not None else [s for s in self.steps
                                                         if s["step"] not in sensor_pipeline.OUTPUT_STEPS]
        return sensor_pipeline.run_steps(sensor_pipeline.PipelineState(
            image=raw, pattern=pattern, black_level_dn=frame.black_level_dn, white_level_dn=self.saturation_dn,
            channel_names=names, spectral=self.colour.spectral, chart=self.chart, out_stem=out_stem), steps)

    def preview(self, frame):
        """The developed sRGB uint8 image of a RawFrame, written nowhere (a study's contact sheet)."""
        return isp.to_srgb8(sensor_pipeline.squeeze_mono(self.develop(frame).image))


def lens_of(cfg: cfgmod.Config) -> ThinLensCamera:
    cam = cfg.camera
    px, py = cam.pitch_um
    ca, stop = cam.chromatic_aberration, cam.vignetting_stop
    lens = ThinLensCamera(
        focal_length_m=cam.focal_length_mm * 1e-3, f_number=cam.f_number, focus_distance_m=cam.focus_distance_m,
        pixel_pitch_m=(px * 1e-6, py * 1e-6), resolution=tuple(cam.resolution),
        principal_point_offset_px=tuple(cam.principal_point_offset_px), pinhole=cam.pinhole,
        distortion=cam.distortion_coefficients,
        glass=None if ca is None or ca.glass is None else ca.glass.glass,
        lateral_ca_per_100nm=0.0 if ca is None else ca.lateral_ca_per_100nm,
        vignetting_stop_m=None if stop is None else (stop.radius_mm * 1e-3, stop.distance_mm * 1e-3),
        fisheye=cam.fisheye_coefficients)
    return lens if cam.lens is None else cam.lens.camera(lens)


def noise_model_of(cfg: cfgmod.Config) -> NoiseModel:
    s = cfg.sensor
    return NoiseModel(
        temperature_c=s.temperature_c, dark_reference_temperature_c=s.dark_reference_temperature_c,
        dark_doubling_k=s.dark_doubling_k, prnu_pixel=s.prnu_pixel_percent / 100, prnu_row=s.prnu_row_percent / 100,
        prnu_column=s.prnu_column_percent / 100, dsnu_pixel_e=s.dsnu_pixel_e, dsnu_row_e=s.dsnu_row_e,
        dsnu_column_e=s.dsnu_column_e, row_noise_e=s.row_noise_e, read_noise_distribution=s.read_noise_distribution,
        tukey_lambda=s.tukey_lambda, hot_pixel_fraction=s.hot_pixel_fraction,
        hot_pixel_dark_factor=s.hot_pixel_dark_factor, fpn_seed=cfg.seed)


def sensor_of(cfg: cfgmod.Config) -> SensorModel:
    s, cam = cfg.sensor, cfg.camera
    px, py = cam.pitch_um
    cfa = None if s.architecture != "cfa" or s.cfa is None else (
        s.cfa if isinstance(s.cfa, str) else tuple(tuple(row) for row in s.cfa))
    try:
        return SensorModel(
            resolution=tuple(cam.resolution), pixel_pitch_m=(px * 1e-6, py * 1e-6), sensitivities=s.sensitivities,
            peak_qe=s.peak_qe, cfa_pattern=cfa, full_well_e=s.full_well_e, read_noise_e=s.read_noise_e,
            dark_current_e_per_s=s.dark_current_e_per_s, base_gain_dn_per_e=s.base_gain_dn_per_e,
            base_iso=s.base_iso, iso=s.iso, adc_bits=s.adc_bits, black_level_dn=s.black_level_dn,
            shot_noise=s.shot_noise, read_noise=s.read_noise, dark_noise=s.dark_noise, noise_model=noise_model_of(cfg),
            architecture=s.architecture)
    except ValueError:  # the CFA asks for channels the sensitivities do not have
        from camsim.sensor.sensitivities import quantum_efficiency

        have = quantum_efficiency([550.0], s.sensitivities)[1]
        tile = sorted(set(np.asarray(pattern_array(cfa)).ravel()) - set(have) - {"W", "C"})
        raise cfg.error(("sensor", "cfa"), f"the CFA needs channels {', '.join(tile)}, which sensitivities "
                        f"{s.sensitivities!r} does not have (it has {', '.join(have)}); a monochrome sensor takes "
                        "cfa: null") from None


def views_of(cfg: cfgmod.Config, lens: ThinLensCamera, others=()) -> list[ConfigView]:
    """Every view's pose, with the physical checks: every target in front of the lens. ``others``: (lens, R, t)
    of more cameras fixed to this one (a rig: X_other = R X_this + t); generated views show the board to all."""
    if cfg.views.poses is not None:
        dumped = [t.model_dump() for t in cfg.targets]
        views = []
        for i, p in enumerate(cfg.views.poses):
            R, t = p.pose()
            key = ("views", "poses", i)
            for k, target in enumerate(dumped):
                depth = (target_geometry.target_outline_world(target) @ R.T + t)[:, 2]
                if depth.max() <= lens.focal_length_m:
                    raise cfg.error(key, f"target {k} ({target['type']}) is behind the camera (nearest point at "
                                    f"z = {depth.max():.3f} m in the camera frame)")
                if depth.min() <= lens.focal_length_m:
                    raise cfg.error(key, f"target {k} ({target['type']}) reaches behind the lens (z = "
                                    f"{depth.min():.3f} m); move the camera back")
            views.append(ConfigView(p.name or f"view_{i:03d}", R, t, key))
        return views
    gen = cfg.views.generate
    board = cfg.corner_target.model_dump()
    # The squares must stay inside the image (the detector needs them); the white margin may be cut.
    outline = target_geometry.target_outline_world(board, pattern_only=True)
    (w, h), m = lens.resolution, gen.margin_px
    corners = target_geometry.target_points_world(board)
    fraction = 1.0 if board["type"] == "checkerboard" else (gen.min_visible_fraction or 0.5)

    def inside(uv, size=(w, h)):
        return np.all((uv >= m) & (uv <= [size[0] - 1 - m, size[1] - 1 - m]), axis=-1)

    def sees(lens_, R, t):
        if fraction < 1.0:  # a coded board may be cut by the image border: enough of its corners must show
            uv, z = projection.project_lens(lens_, R, t, corners)
            return bool(np.all(z > lens_.focal_length_m) and inside(uv, lens_.resolution).mean() >= fraction)
        uv, z = projection.project_lens(lens_, R, t, outline)
        return bool(np.all(z > lens_.focal_length_m) and np.all(inside(uv, lens_.resolution)))

    def accept(R, t):
        return sees(lens, R, t) and all(sees(lens_, Ro @ R, Ro @ t + to) for lens_, Ro, to in others)

    def cells(R, t):
        uv, _ = projection.project_lens(lens, R, t, corners)
        return board_geometry.coverage_map(uv[inside(uv)], (w, h), gen.coverage_grid)

    # generate_views looks at a board facing world -z: it works in the board's rotated frame F (X_world = Rm X_F),
    # whose poses (R_F, t) are (R_F Rm^T, t) in the world.
    Rm = target_geometry.target_to_world(board)[:3, :3]
    rotated = any(board.get("rotation_deg", ()))
    world = (lambda R: R @ Rm.T) if rotated else (lambda R: R)
    try:
        found = poses.generate_views(gen.count, Rm.T @ outline.mean(axis=0) if rotated else outline.mean(axis=0),
                                     gen.distance_m, gen.max_tilt_deg,
                                     gen.max_roll_deg, gen.look_at_jitter_m, seeds.stage_rng(cfg.seed, "views"),
                                     lambda R, t: accept(world(R), t),
                                     cells=(lambda R, t: cells(world(R), t)) if gen.coverage else None)
    except ValueError as exc:
        rig = f" (the board must show whole in all {len(others) + 1} cameras of the rig)" if others else ""
        raise cfg.error(("views", "generate"), f"{exc}{rig}{_why_no_views(cfg, lens, board, outline)}") from None
    return [ConfigView(f"view_{i:03d}", world(R), t, ("views", "generate")) for i, (R, t) in enumerate(found)]


def _why_no_views(cfg, lens, board, outline) -> str:
    """The likely reason no generated view keeps the board in the image: its size at the farthest distance."""
    gen = cfg.views.generate
    Rm = target_geometry.target_to_world(board)[:3, :3]   # facing the board's printed side (its -z)
    R, t = poses.look_at(outline.mean(axis=0) + Rm @ [0.0, 0.0, -gen.distance_m[1]], outline.mean(axis=0),
                         up=Rm @ [0.0, -1.0, 0.0])
    # its size through K alone: a fitted distortion's polynomial means nothing far outside the image
    cam = np.asarray(outline, np.float64) @ R.T + np.reshape(t, 3)
    uv = cam[:, :2] / cam[:, 2:] * np.diag(lens.K)[:2]
    span = uv.max(axis=0) - uv.min(axis=0)
    (w, h), m = lens.resolution, gen.margin_px
    if span[0] > w - 2 * m or span[1] > h - 2 * m:
        return (f" (facing the camera at {gen.distance_m[1]:g} m the board's squares span {span[0]:.0f} x "
                f"{span[1]:.0f} px, more than the {w:.0f} x {h:.0f} px image less margin_px {m:g})")
    return ""


def truth_model(cfg: cfgmod.Config, lens: ThinLensCamera, views: list[ConfigView]) -> camera_model.CameraModel:
    """truth/camera.json: the lens's K and its distortion, Brown-Conrady [k1, k2, p1, p2, k3] or, for a fisheye,
    kannala_brandt [k1, k2, k3, k4] (what the renderer's projection, optics.projection.project_lens, uses)."""
    board = cfg.board
    fisheye = lens.fisheye is not None
    return camera_model.CameraModel(
        image_size=tuple(lens.resolution), K=lens.K,
        dist=np.array(lens.fisheye if fisheye else lens.distortion, dtype=np.float64),
        distortion_model=camera_model.KANNALA_BRANDT if fisheye else camera_model.BROWN_CONRADY,
        views=[camera_model.View(name=v.name, R=v.R, t=v.t) for v in views],
        lens=lens.lens_record(), pixel_pitch_um=[p * 1e6 for p in lens.pixel_pitch_m], fov_deg=lens.fov_deg(),
        depth_of_field=lens.depth_of_field(cfg.camera.circle_of_confusion_um * 1e-6),
        board=None if board is None else {"inner_corners": list(board.inner_corners), "square_mm": board.square_mm,
                                          "position_m": list(board.position_m),
                                          "rotation_deg": list(board.rotation_deg)})


def colorchecker_truth(cfg: cfgmod.Config, lens: ThinLensCamera, views: list[ConfigView]) -> dict | None:
    """Where each ColorChecker patch lands in each view: its four corners in pixels (OpenCV convention, through
    the lens's distortion), from the known scene layout; None without a colorchecker target."""
    import colour

    charts = [t.model_dump() for t in cfg.targets if t.type == "colorchecker"]
    if not charts:
        return None
    chart = charts[0]
    corners = target_geometry.colorchecker_patches_world(chart)
    out = {"chart": chart["chart"], "patch_names": list(colour.SDS_COLOURCHECKERS[chart["chart"]]),
           "illuminant": cfg.illumination.illuminant, "views": {}}
    for v in views:
        uv, _ = projection.project_lens(lens, v.R, v.t, corners.reshape(-1, 3))
        out["views"][v.name] = uv.reshape(corners.shape[0], 4, 2).round(4).tolist()
    return out


def colour_of(cfg: cfgmod.Config, sensor: SensorModel) -> Colour:
    wavelengths = spectra.wavelength_grid(cfg.render.wavelength_step_nm)
    weights, band_scale = sensor.bands(wavelengths)
    if not np.all(weights.max(axis=0) > 0):
        raise cfg.error(("sensor", "sensitivities"), "a channel has no response between 360 and 830 nm")
    illuminant = spectra.illuminant_spd(cfg.illumination.illuminant, wavelengths, 1.0)
    qe = sensor.quantum_efficiency(wavelengths)[0]
    names, to_rgb = None, None
    if sensor.cfa_pattern is not None:
        tile = pattern_array(sensor.cfa_pattern)
        if not any(np.array_equal(tile, b) for b in BAYER_PATTERNS.values()):
            # Any other tile: its channels mapped to the sensitivities' R, G, B (they come first in every set).
            names = demosaic_generic.pattern_channels(tile)
            qe_tile = qe[:, [sensor.channel_names.index(c) for c in names]]
            to_rgb = demosaic_generic.channels_to_rgb_matrix(qe_tile, names, qe[:, :3])
            qe = qe_tile @ to_rgb.T
    if len(sensor.channel_names) == 1:
        return Colour(wavelengths, weights, band_scale, illuminant, qe, None, None, None, None)
    if "G" not in sensor.channel_names[:3] or qe.shape[1] != 3:
        raise cfg.error(("sensor", "sensitivities"), f"a colour camera needs R, G and B channels; "
                        f"{cfg.sensor.sensitivities!r} gives {list(sensor.channel_names)}")
    channel_names = ("R", "G", "B")
    wb = isp.illuminant_white_balance_gains(wavelengths, qe, illuminant, channel_names)
    ccm = isp.fit_ccm(*isp.chart_colours(wavelengths, qe, illuminant)[:2])
    return Colour(wavelengths, weights, band_scale, illuminant, qe, names, to_rgb, wb, ccm)


def steps_of(cfg: cfgmod.Config, sensor: SensorModel) -> list[dict]:
    """The pipeline steps: pipeline.steps or the default list, with the highlights step of pipeline.highlights
    (sensor.pipeline.with_highlights) and the sensor's saturation level (sensor.pipeline.saturation_dn: the
    full well, below the white level on a full-well-limited sensor) for it."""
    channels = len(sensor.channel_names)
    steps = cfg.pipeline.steps or sensor_pipeline.default_steps(cfg.pipeline.demosaic, channels,
                                                                 cfg.pipeline.highlights)
    try:
        sensor_pipeline.validate_steps(steps, channels=channels)
    except sensor_pipeline.StepError as exc:
        raise cfg.error(("pipeline", "steps", exc.index) + exc.key, str(exc)) from None
    steps = sensor_pipeline.with_highlights(steps, cfg.pipeline.highlights, sensor_pipeline.saturation_dn(sensor))
    sensor_pipeline.validate_steps(steps, channels=channels)
    if not any(step["step"] == "demosaic" for step in steps):
        raise cfg.error(("pipeline", "steps"), "needs a demosaic step (geometry is measured on its camera RGB)")
    bayer = sensor.cfa_pattern is not None and any(np.array_equal(pattern_array(sensor.cfa_pattern), b)
                                                   for b in BAYER_PATTERNS.values())
    methods = {s.get("method", cfg.pipeline.demosaic) for s in steps if s["step"] == "demosaic"}
    if sensor.cfa_pattern is not None and not bayer and methods - {"generic", "bilinear"} and (
            "demosaic" in cfg.pipeline.model_fields_set or cfg.pipeline.steps is not None):
        raise cfg.error(("pipeline", "demosaic"), f"{sorted(methods)[0]} works on Bayer tiles; the CFA "
                        f"{cfg.sensor.cfa} is demosaiced by the generic method (leave pipeline.demosaic out)")
    return steps


def dng_tags_of(cfg: cfgmod.Config, lens: ThinLensCamera, sensor: SensorModel, colour: Colour) -> dict | None:
    """The DNG tags every view shares, or None when no DNG is written (output.dng off, or a CFA the writer does not
    export); the per-view ones (exposure time, ISO, NoiseProfile) come with each frame (``sensor.dng.write_frame``).
    Model and UniqueCameraModel name the sensor: "camsim PRESET" for a sensor.preset, else "camsim SENSITIVITIES CFA PITCH um". WhiteLevel is
    where the pixels saturate (sensor.pipeline.saturation_dn: the full well less 4 sigma of the readout noise when
    it fills before the ADC's maximum), so a raw developer clips, and with it neutralises, what the sensor
    clipped, as camsim's own highlights step does."""
    if not cfg.output.dng or not dng.supports_pattern(sensor.cfa_pattern):
        return None
    wl, qe, illum = colour.spectral
    s = cfg.sensor
    if s.preset is not None:
        name = s.preset
    else:
        sens = s.sensitivities
        sens = sens.replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0] if sens.lower().endswith(".csv") else sens
        (px, py), tile = cfg.camera.pitch_um, "".join(np.asarray(pattern_array(sensor.cfa_pattern)).ravel())
        name = f"{sens} {tile} {px:g} um" if px == py else f"{sens} {tile} {px:g}x{py:g} um"
    f_mm, n = lens.focal_length_m * 1e3, lens.f_number
    matrix, neutral = dng.xyz_to_camera_matrix(wl, qe, illum), dng.as_shot_neutral(wl, qe, illum)
    return {"color_matrix": matrix, "calibration_illuminant": cfg.illumination.illuminant,
            "as_shot_neutral": neutral, "forward_matrix": dng.forward_matrix(matrix, neutral), "f_number": n,
            "focal_length_mm": f_mm, "camera_model": f"camsim {name}",
            "lens_model": f"camsim {'pinhole' if cfg.camera.pinhole else 'thin lens'} {f_mm:g} mm f/{n:g}",
            "lens_info": (f_mm, f_mm, n, n), "pixel_pitch_m": tuple(sensor.pixel_pitch_m),
            "datetime_original": cfg.output.datetime_original,
            "white_level_dn": int(sensor_pipeline.saturation_dn(sensor))}  # = Assembly.saturation_dn


def assemble(cfg: cfgmod.Config) -> Assembly:
    """Build everything a run of ``cfg`` needs before it renders; ConfigError naming the key for what cannot be
    built (and for a run that cannot fit in memory)."""
    lens = lens_of(cfg)
    sensor = sensor_of(cfg)
    limits.check_memory(cfg, len(sensor.channel_names))
    colour = colour_of(cfg, sensor)
    steps = steps_of(cfg, sensor)
    chart = None if cfg.pipeline.chart_correction is None else cfgmod.read_chart_correction(
        cfg.pipeline.chart_correction)
    user = None
    if cfg.scene is not None:
        user, scene_view = load_user_scene(cfg)
        if scene_view is not None:
            R, t, focus = scene_view
            if focus is not None and "focus_distance_m" not in cfg.camera.model_fields_set:
                lens = dataclasses.replace(lens, focus_distance_m=focus)
            views = [ConfigView("view_000", R, t, ("scene", "camera_from_scene"))]
    if cfg.views is not None:
        views = views_of(cfg, lens)
    asm = Assembly(cfg, lens, sensor, views, colour, steps, chart, dng_tags_of(cfg, lens, sensor, colour),
                   user=user)
    asm.warnings.extend(cfg.locate(("render", "sampler"), message) for kind, message in cfg.sampler_problems()
                        if kind == "warning")
    asm.warnings.extend(checks.check_views(asm))
    asm.warnings.extend(checks.check_exposure(asm))
    return asm


def load_user_scene(cfg: cfgmod.Config):
    """(the user's scene as ``renderer.user_scene.UserScene``, (R, t, focus distance or None) of its sensor with
    camera_from_scene else None):
    loaded in the run's Mitsuba variant; ConfigError for a file Mitsuba cannot load (its reason, with the file's
    line), numbers it cannot render with (``user_scene.check_values``), a scene far too large for its unit_m, one
    without any light or whose lights all emit nothing, or camera_from_scene without a sensor."""
    from camsim.renderer import user_scene, variant

    sc = cfg.scene
    mi = variant.select(cfg.render.variant)
    key = ("scene", "file" if sc.file is not None else "builtin" if sc.builtin is not None else "mitsuba_dict")
    try:
        loaded = user_scene.load(mi, sc.file, sc.builtin, sc.mitsuba_dict)
        user = loaded.scene
        user_scene.check_values(mi, user, f"scene {sc.source}")
        user_scene.check_extent(user, sc.unit_m, f"scene {sc.source}")
    except user_scene.SceneError as exc:
        raise cfg.error(key if "across" not in str(exc) else ("scene", "unit_m"), str(exc)) from None
    lit = "illumination" in cfg.model_fields_set and cfg.illumination.illuminance_lux > 0
    if not lit and not any(t.type == "emitter" for t in cfg.targets):
        if not user.emitters():
            raise cfg.error(key, "the scene has no light (no emitter in it, no emitter target and no "
                            "illumination:); every image would be black")
        dark = user_scene.dark_emitters(mi, user)
        if len(dark) == len(user.emitters()):
            raise cfg.error(key, f"the scene's lights all emit nothing ({', '.join(dark[:3])}"
                            f"{f' and {len(dark) - 3} more' if len(dark) > 3 else ''}: radiance or scale 0), and "
                            "there is no emitter target and no illumination:; every image would be black")
    if not sc.camera_from_scene:
        return loaded, None
    pose = user_scene.sensor_pose(mi, user, sc.unit_m)
    if pose is None:
        raise cfg.error(("scene", "camera_from_scene"), "the scene has no sensor to take the view from; give "
                        "views: instead")
    return loaded, pose
