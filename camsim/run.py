"""One run: config -> views -> render -> sensor -> images -> ground truth -> calibration -> report."""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from camsim.calibrate import camera_model, pipeline
from camsim.calibrate import per_channel as per_channel_mod
from camsim.optics import poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import exr, render
from camsim.optics import lens as lens_math
from camsim.renderer import scene as scene_builder
from camsim.optics import targets as targets_math
from camsim.sensor import dng
from camsim.sensor import io as sensor_io
from camsim.sensor import demosaic_generic, isp
from camsim.sensor import pipeline as sensor_pipeline
from camsim.sensor.model import SensorModel
from camsim.sensor.noise_model import NoiseModel

from . import config as cfgmod
from . import capture, fsutil, noise_budget, seeds


@dataclass
class RunResult:
    out_dir: Path
    views: list[str]
    timings_s: dict = field(default_factory=dict)
    calibration: object | None = None
    render_noise: dict = field(default_factory=dict)


def lens_of(cfg: cfgmod.Config) -> ThinLensCamera:
    cam = cfg.camera
    px, py = cam.pitch_um
    return ThinLensCamera(
        focal_length_m=cam.focal_length_mm * 1e-3, f_number=cam.f_number, focus_distance_m=cam.focus_distance_m,
        pixel_pitch_m=(px * 1e-6, py * 1e-6), resolution=tuple(cam.resolution),
        principal_point_offset_px=tuple(cam.principal_point_offset_px), pinhole=cam.pinhole,
        **lens_aberrations(cam))


def lens_aberrations(cam: cfgmod.CameraConfig) -> dict:
    """ThinLensCamera keyword arguments of the configured distortion, chromatic aberration and stop."""
    ca, stop = cam.chromatic_aberration, cam.vignetting_stop
    glass = None if ca is None or ca.glass is None else ca.glass.glass
    return {"distortion": cam.distortion_coefficients, "glass": glass,
            "lateral_ca_per_100nm": 0.0 if ca is None else ca.lateral_ca_per_100nm,
            "vignetting_stop_m": None if stop is None else (stop.radius_mm * 1e-3, stop.distance_mm * 1e-3)}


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
    return SensorModel(
        resolution=tuple(cam.resolution), pixel_pitch_m=(px * 1e-6, py * 1e-6), sensitivities=s.sensitivities,
        peak_qe=s.peak_qe, cfa_pattern=cfa, full_well_e=s.full_well_e, read_noise_e=s.read_noise_e,
        dark_current_e_per_s=s.dark_current_e_per_s, base_gain_dn_per_e=s.base_gain_dn_per_e, base_iso=s.base_iso,
        iso=s.iso, adc_bits=s.adc_bits, black_level_dn=s.black_level_dn, shot_noise=s.shot_noise,
        read_noise=s.read_noise, dark_noise=s.dark_noise, noise_model=noise_model_of(cfg),
        architecture=s.architecture)


@dataclass(frozen=True)
class RenderSetup:
    """What every render of a config needs: the wavelength grid, the sensor's band weights [n_wl, C] and their
    scale (``SensorModel.bands``), the bands as (wavelengths, weights) pairs for the film, and the Mitsuba scene."""

    wavelengths: np.ndarray
    weights: np.ndarray
    band_scale: float
    bands: list
    scene: object


def render_setup(mi, cfg: cfgmod.Config, sensor: SensorModel) -> RenderSetup:
    wavelengths = spectra.wavelength_grid(cfg.render.wavelength_step_nm)
    weights, band_scale = sensor.bands(wavelengths)
    bands = [(wavelengths, weights[:, c]) for c in range(weights.shape[1])]
    scene = scene_builder.build(mi, {"illumination": cfg.illumination.model_dump(),
                                     "targets": [t.model_dump() for t in cfg.targets]}, wavelengths)
    return RenderSetup(wavelengths, weights, band_scale, bands, scene)


def generic_rgb_matrix(sensor: SensorModel, wavelengths, qe):
    """(None, None) for a Bayer mosaic or no mosaic; else the tile's channels and M [3, C] (camera RGB = M x)
    for the generic demosaic path."""
    from camsim.sensor.cfa import BAYER_PATTERNS, pattern_array

    if sensor.cfa_pattern is None:
        return None, None
    tile = pattern_array(sensor.cfa_pattern)
    if any(np.array_equal(tile, t) for t in BAYER_PATTERNS.values()):
        return None, None
    names = demosaic_generic.pattern_channels(tile)
    qe_tile = qe[:, [sensor.channel_names.index(c) for c in names]]
    target = qe[:, :3]  # the sensitivities' R, G, B (they come first in every channel set)
    return names, demosaic_generic.channels_to_rgb_matrix(qe_tile, names, target)


def _project(lens: ThinLensCamera, R, t, points_world):
    cam = points_world @ R.T + t
    xd, yd = lens_math.distort(cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2], lens.distortion)
    K = lens.K
    return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1), cam[:, 2]


def resolve_views(cfg: cfgmod.Config, lens: ThinLensCamera) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, R, t) per view, with the physical checks: every target in front of the lens."""
    targets = [t.model_dump() for t in cfg.targets]
    outlines = [targets_math.target_outline_world(t) for t in targets]
    views = []
    if cfg.views.poses is not None:
        for i, p in enumerate(cfg.views.poses):
            R, t = (pose.look_at(p.position_m, p.look_at_m, p.up) if p.look_at_m is not None
                    else pose.yaw_pitch_roll(p.position_m, p.yaw_pitch_roll_deg))
            for k, outline in enumerate(outlines):
                depth = (outline @ R.T + t)[:, 2]
                if depth.max() <= lens.focal_length_m:
                    raise cfg.error(("views", "poses", i), f"target {k} ({targets[k]['type']}) is behind the "
                                    f"camera (nearest point at z = {depth.max():.3f} m in the camera frame)")
                if depth.min() <= lens.focal_length_m:
                    raise cfg.error(("views", "poses", i), f"target {k} ({targets[k]['type']}) reaches behind "
                                    f"the lens (z = {depth.min():.3f} m); move the camera back")
            views.append((p.name or f"view_{i:03d}", R, t))
        return views
    gen = cfg.views.generate
    board = next(t for t in targets if t["type"] == "checkerboard")
    # The squares must stay inside the image (the detector needs them); the white margin may be cut.
    outline = targets_math.target_outline_world(board, pattern_only=True)
    centre = outline.mean(axis=0)
    (w, h), m = lens.resolution, gen.margin_px

    def accept(R, t):
        uv, z = _project(lens, R, t, outline)
        return bool(np.all(z > lens.focal_length_m) and np.all((uv >= m) & (uv <= [w - 1 - m, h - 1 - m])))

    rng = seeds.stage_rng(cfg.seed, "views")
    try:
        poses = pose.generate_views(gen.count, centre, gen.distance_m, gen.max_tilt_deg, gen.max_roll_deg,
                                    gen.look_at_jitter_m, rng, accept)
    except ValueError as exc:
        raise cfg.error(("views", "generate"), str(exc)) from None
    return [(f"view_{i:03d}", R, t) for i, (R, t) in enumerate(poses)]


def truth_model(cfg: cfgmod.Config, lens: ThinLensCamera, views) -> camera_model.CameraModel:
    board = next((t for t in cfg.targets if t.type == "checkerboard"), None)
    return camera_model.CameraModel(
        image_size=tuple(lens.resolution), K=lens.K, dist=np.array(lens.distortion, dtype=np.float64),
        views=[camera_model.View(name=n, R=R, t=t) for n, R, t in views],
        lens=lens.lens_record(), pixel_pitch_um=[p * 1e6 for p in lens.pixel_pitch_m], fov_deg=lens.fov_deg(),
        depth_of_field=lens.depth_of_field(cfg.camera.circle_of_confusion_um * 1e-6),
        board=None if board is None else {"inner_corners": list(board.inner_corners), "square_mm": board.square_mm,
                                          "position_m": list(board.position_m),
                                          "rotation_deg": list(board.rotation_deg)})


def colorchecker_truth(cfg: cfgmod.Config, lens: ThinLensCamera, views) -> dict | None:
    """Where each ColorChecker patch lands in each view: its four corners in pixels (OpenCV convention; the
    truth has no distortion), from the known scene layout; None without a colorchecker target."""
    import colour

    charts = [t.model_dump() for t in cfg.targets if t.type == "colorchecker"]
    if not charts:
        return None
    chart = charts[0]
    corners = targets_math.colorchecker_patches_world(chart)
    out = {"chart": chart["chart"], "patch_names": list(colour.SDS_COLOURCHECKERS[chart["chart"]]),
           "illuminant": cfg.illumination.illuminant, "views": {}}
    for name, R, t in views:
        uv, _ = _project(lens, R, t, corners.reshape(-1, 3))
        out["views"][name] = uv.reshape(corners.shape[0], 4, 2).round(4).tolist()
    return out

def channel_calibration(cfg, lens, board, corners_per_view, names, sensor, wavelengths, illum, out_dir) -> str:
    """Calibrate the rendered R, G, B channel integrals separately (calibrate.per_channel); write
    per_channel.json and return the summary table, with the magnification the configured lateral CA predicts:
    M_c = m_c / m_G - 1, m_c the mean of m(lambda) weighted by the channel's signal (band weight x illuminant,
    the board's reflectance being flat)."""
    weights, _ = sensor.bands(wavelengths)
    m = [lens_math.mean_magnification(wavelengths, weights[:, c] * illum, lens.lateral_ca_per_100nm)
         for c in range(weights.shape[1])]
    channels = tuple(sensor.channel_names)
    expected = {c: m[k] / m[channels.index("G")] - 1.0 for k, c in enumerate(channels)}
    result = per_channel_mod.calibrate_channels(corners_per_view, tuple(lens.resolution), channels,
                                                tuple(board.inner_corners), board.square_mm, names=names)
    camera_model.write_json_atomic(out_dir / "per_channel.json", {
        "reference": result.reference, "lateral_ca_per_100nm": lens.lateral_ca_per_100nm,
        "magnification_expected": expected, "magnification_from_focal_length": result.magnification_from_focal_length,
        "magnification_from_corners": result.magnification_from_corners,
        "channels": {c: {"K": r.K, "dist": r.dist, "std": r.std, "rms_px": r.rms_px} for c, r in result.results.items()}})
    return result.summary(expected)


def run(cfg: cfgmod.Config, out_dir: Path, progress: bool = True) -> RunResult:
    """Execute a validated config; all outputs appear in ``out_dir`` at once when the run succeeds."""
    from camsim.renderer import variant

    t_start = time.perf_counter()
    lens = lens_of(cfg)
    sensor = sensor_of(cfg)
    views = resolve_views(cfg, lens)
    mi = variant.select(cfg.render.variant)
    setup = render_setup(mi, cfg, sensor)
    wavelengths, band_scale, bands, scene = setup.wavelengths, setup.band_scale, setup.bands, setup.scene
    illum = spectra.illuminant_spd(cfg.illumination.illuminant, wavelengths, 1.0)
    qe = sensor.quantum_efficiency(wavelengths)[0]
    tile_channels, to_rgb = generic_rgb_matrix(sensor, wavelengths, qe)
    if to_rgb is not None:  # a non-Bayer tile (RGBW, RCCC, X-Trans, custom): colour from its RGB equivalent
        qe = qe[:, [sensor.channel_names.index(c) for c in tile_channels]] @ to_rgb.T
    steps = cfg.pipeline.steps or sensor_pipeline.default_steps(cfg.pipeline.demosaic)
    if not any(step["step"] == "demosaic" for step in steps):
        raise cfg.error(("pipeline", "steps"), "needs a demosaic step (geometry is measured on its camera RGB)")
    chart = None
    if cfg.pipeline.chart_correction is not None:
        path = Path(cfg.pipeline.chart_correction)
        try:
            chart = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise cfg.error(("pipeline", "chart_correction"), f"cannot read {path} ({exc})") from None
    dng_tags = None
    if cfg.output.dng and dng.supports_pattern(sensor.cfa_pattern):  # other CFAs: no DNG CFA export here
        dng_tags = {"color_matrix": dng.xyz_to_camera_matrix(wavelengths, qe, illum),
                    "calibration_illuminant": cfg.illumination.illuminant,
                    "as_shot_neutral": dng.as_shot_neutral(wavelengths, qe, illum),
                    "f_number": lens.f_number, "iso": sensor.iso,
                    "focal_length_mm": lens.focal_length_m * 1e3}
    cube = cfg.render.spectral_cube
    if cube is not None:
        cube_centres, cube_bands = render.spectral_cube_bands(cube.range_nm, cube.bands)
    per_channel = cfg.calibration.per_channel and cfg.calibration.enabled and any(
        t.type == "checkerboard" for t in cfg.targets)
    channel_corners = []
    timings = {"render_s": 0.0, "sensor_s": 0.0}
    result = RunResult(out_dir=Path(out_dir), views=[v[0] for v in views])

    def render_pass(R, t, i, spp, k, exposure_time_s):
        """Pass k of view i; pass 0 uses the view's seed, so a single pass is the plain render."""
        return capture.render_view(mi, scene, cfg, lens, R, t, bands, spp,
                                   seeds.render_seed(cfg.seed, i) ^ (0x2545F49 * k), exposure_time_s,
                                   cfg.render.sampler)

    spp = cfg.render.spp
    budget = cfg.render.noise_budget or spp == "auto"
    mid_grey_e = noise_budget.MID_GREY_FRACTION * sensor.full_well_e
    if spp == "auto":
        spp, result.render_noise["pilot"] = noise_budget.choose_spp(
            lambda n, k: render_pass(*views[0][1:], 0, n, k, cfg.sensor.exposure_time_s), mid_grey_e,
            cfg.render.max_spp)
    result.render_noise["spp"] = spp

    with fsutil.staged_directory(Path(out_dir)) as staging:
        for sub in ("truth", "render", "raw", "images", "images/gray"):
            (staging / sub).mkdir()
        fsutil.write_text(staging / "config.resolved.yaml", cfgmod.resolved_yaml(cfg))
        truth = truth_model(cfg, lens, views)
        truth.write_json(staging / "truth" / "camera.json")
        truth.write_opencv_yaml(staging / "truth" / "camera.yml")
        chart_truth = colorchecker_truth(cfg, lens, views)
        if chart_truth is not None:
            fsutil.write_text(staging / "truth" / "colorchecker.json", json.dumps(chart_truth, indent=1) + "\n")
        image_paths, exposure_records = [], {}
        bar = tqdm(views, desc=f"render {mi.variant()}", unit="view", disable=not progress, file=sys.stderr)
        for i, (name, R, t) in enumerate(bar):
            t0 = time.perf_counter()

            def render_film(exposure_time_s, R=R, t=t, i=i, name=name):
                if not budget:
                    return render_pass(R, t, i, spp, 0, exposure_time_s)
                film, _, ratio, ratio_mean = noise_budget.render_with_budget(
                    lambda n, k: render_pass(R, t, i, n, k, exposure_time_s), spp, mid_grey_e)
                result.render_noise.setdefault("ratio_per_view", {})[name] = ratio
                result.render_noise.setdefault("ratio_incl_edges_per_view", {})[name] = ratio_mean
                return film

            integrals, exposure_time_s, exposure_records[name] = capture.capture_view(
                mi, scene, cfg, lens, sensor, R, t, bands, band_scale, i, render_film=render_film)
            if cube is not None:
                radiance = capture.render_cube(mi, scene, cfg, lens, R, t, cube_bands, i, exposure_time_s)
                exr.write_spectral(staging / "render" / f"{name}_spectral.exr", radiance, cube_centres)
            t1 = time.perf_counter()
            if per_channel:
                board = next(t for t in cfg.targets if t.type == "checkerboard")
                channel_corners.append(per_channel_mod.detect_channels(integrals, tuple(board.inner_corners),
                                                                       cfg.calibration.detector))
            frame = sensor.expose(integrals, band_scale, lens.f_number, lens.focal_length_m, lens.image_distance_m,
                                  exposure_time_s, seeds.stage_rng(cfg.seed, "sensor", i),
                                  keep_electrons_mean=False)
            raw, pattern, channel_names = frame.dn, frame.cfa_pattern, frame.channel_names
            if to_rgb is not None:  # any other tile: demosaic to camera RGB in DN, then develop without mosaic
                raw = demosaic_generic.mosaic_to_rgb_dn(raw, pattern, frame.black_level_dn, tile_channels, to_rgb)
                pattern, channel_names = None, ("R", "G", "B")
            state = sensor_pipeline.run_steps(sensor_pipeline.PipelineState(
                image=raw, pattern=pattern, black_level_dn=frame.black_level_dn,
                white_level_dn=frame.white_level_dn, channel_names=channel_names,
                spectral=(wavelengths, qe, illum), chart=chart, out_stem=staging / "images" / name), steps)
            camera_rgb = state.camera_rgb
            if cfg.output.radiance_exr:
                sensor_io.write_exr(staging / "render" / f"{name}.exr", integrals * np.float32(band_scale),
                                    list(sensor.channel_names))
            if cfg.output.raw_png:
                sensor_io.write_png16(staging / "raw" / f"{name}.png", frame.dn)
            if dng_tags is not None:
                dng.write_dng(staging / "raw" / f"{name}.dng", frame.dn, frame.cfa_pattern, frame.black_level_dn,
                              frame.white_level_dn, exposure_time_s=exposure_time_s, **dng_tags)
            # Geometry is measured on linear gray from white-balanced camera RGB: the colour correction's
            # negative terms amplify demosaicing error at sharp edges (corner error 0.17 px RMS on the sRGB
            # image, 0.05 px on this one, measured on the default scene).
            gray = camera_rgb.mean(axis=2)
            gray_png = staging / "images" / "gray" / f"{name}.png"
            sensor_io.write_png16(gray_png, np.clip(gray * 65535.0 + 0.5, 0, 65535).astype(np.uint16))
            image_paths.append(gray_png)
            timings["render_s"] += t1 - t0
            timings["sensor_s"] += time.perf_counter() - t1
        bar.close()
        fsutil.write_text(staging / "exposure.json", json.dumps(exposure_records, indent=2) + "\n")
        if result.render_noise.get("ratio_per_view"):
            ratios = result.render_noise["ratio_per_view"]
            result.render_noise["max_ratio"] = max(ratios.values())
            over = [r for r in ratios.values() if r > noise_budget.TARGET_RATIO]
            if over:
                print(f"camsim: warning: in {len(over)} of {len(ratios)} views the render's own variance is "
                      f"{100 * min(over):.0f}-{100 * max(over):.0f} % of the photon shot-noise variance at mid-grey "
                      f"(limit {100 * noise_budget.TARGET_RATIO:.0f} %); raise render.spp or use spp: auto",
                      file=sys.stderr)
            fsutil.write_text(staging / "render" / "noise_budget.json", json.dumps(result.render_noise, indent=2))

        boards = [t for t in cfg.targets if t.type == "checkerboard"]
        if cfg.calibration.enabled and boards:
            t0 = time.perf_counter()
            board = boards[0]
            result.calibration = pipeline.calibrate_images(
                image_paths, pattern=tuple(board.inner_corners), square_mm=board.square_mm,
                out_dir=staging / "calibration", truth_path=staging / "truth" / "camera.json",
                fix_aspect_ratio=cfg.calibration.fix_aspect_ratio, detector=cfg.calibration.detector,
                progress=progress)
            timings["calibrate_s"] = time.perf_counter() - t0
            summary = result.calibration.summary() + "\n"
            if per_channel:
                summary += "\n" + channel_calibration(cfg, lens, board, channel_corners, [v[0] for v in views],
                                                       sensor, wavelengths, illum, staging / "calibration") + "\n"
            fsutil.write_text(staging / "calibration" / "summary.txt", summary)
    timings["total_s"] = time.perf_counter() - t_start
    result.timings_s = timings
    return result
