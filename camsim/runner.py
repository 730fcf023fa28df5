"""One run: config -> assembly -> per view render, sensor, images -> ground truth -> calibration -> report, written
into a staging folder that appears at ``--out`` when the run is done (``camsim.outdir``)."""
from __future__ import annotations

import json
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from camsim.calibrate import camera_model, exports, pipeline
from camsim.calibrate import per_channel as per_channel_mod
from camsim.calibrate.detect import detect_checkerboard
from camsim.optics import lens as lens_math
from camsim.optics.targets import target_points_world
from camsim.renderer import exr, render, truth_maps
from camsim.sensor import dng, noise_model
from camsim.sensor import io as sensor_io

from . import assemble, board_outputs, capture, corner_noise, html_report, keys, limits, measurements, noise_budget
from . import outdir
from . import report, seeds
from . import resume as journals
from .log import warn
from . import config as cfgmod


WORKERS = min(2, noise_model.usable_cores())


@dataclass
class RunResult:
    out_dir: Path
    views: list[str]
    timings_s: dict = field(default_factory=dict)
    calibration: object | None = None
    render_noise: dict = field(default_factory=dict)
    render_rays: int = 0   # camera rays the film renders drew (their throughput: render_rays / render_s)
    scene: dict = field(default_factory=dict)  # with a scene: block: its source, unit, integrator, meter, luminance
    renders: dict = field(default_factory=dict)  # render cache and resume journal: hits, misses (renders made)
    calibration_summary: str = ""  # the calibration's table, formatted once: summary.txt and the printed summary


def channel_calibration(asm: assemble.Assembly, corners_per_view, names, out_dir: Path) -> str:
    """Calibrate the rendered R, G, B channel integrals separately (calibrate.per_channel); write
    per_channel.json and return the summary table, with the magnification the configured lateral CA predicts:
    M_c = m_c / m_G - 1, m_c the mean of m(lambda) weighted by the channel's signal (band weight x illuminant,
    the board's reflectance being flat)."""
    lens, colour, board = asm.lens, asm.colour, asm.board
    m = [lens_math.mean_magnification(colour.wavelengths, colour.band_weights[:, c] * colour.illuminant,
                                      lens.lateral_ca_per_100nm) for c in range(colour.band_weights.shape[1])]
    channels = tuple(asm.sensor.channel_names)
    expected = {c: m[k] / m[channels.index("G")] - 1.0 for k, c in enumerate(channels)}
    result = per_channel_mod.calibrate_channels(corners_per_view, tuple(lens.resolution), channels,
                                                tuple(board.inner_corners), board.square_mm, names=names)
    camera_model.write_json(out_dir / "per_channel.json", {
        "reference": result.reference, "lateral_ca_per_100nm": lens.lateral_ca_per_100nm,
        "magnification_expected": expected, "magnification_from_focal_length": result.magnification_from_focal_length,
        "magnification_from_corners": result.magnification_from_corners,
        "channels": {c: {"K": r.K, "dist": r.dist, "std": r.std, "rms_px": r.rms_px}
                     for c, r in result.results.items()}})
    return result.summary(expected)


def _write_view(staging: Path, asm: assemble.Assembly, name: str, integrals, frame):
    """The view's files: radiance EXR, raw PNG and DNG, the developed images (pipeline steps) and the 16-bit
    linear gray image calibration measures; returns the gray image (uint16), its path and the developed state."""
    cfg = asm.cfg
    state = asm.develop(frame, out_stem=staging / "images" / name)
    if cfg.output.radiance_exr:
        sensor_io.write_channel_integrals(staging / "render" / f"{name}.exr",
                                          integrals * np.float32(asm.colour.band_scale), asm.sensor.channel_names)
    if cfg.output.raw_png:
        sensor_io.write_png16(staging / "raw" / f"{name}.png", frame.dn)
    if asm.dng_tags is not None:
        dng.write_frame(staging / "raw" / f"{name}.dng", frame, asm.sensor, **asm.dng_tags)
    # Geometry is measured on linear gray from white-balanced camera RGB: the colour correction's negative terms
    # amplify demosaicing error at sharp edges (corner error 0.17 px RMS on the sRGB image, 0.05 px on this one,
    # measured on the default scene).
    path = staging / "images" / "gray" / f"{name}.png"
    gray16 = corner_noise.gray16(state)
    sensor_io.write_png16(path, gray16)
    return gray16, path, state


@dataclass
class ViewOutput:
    """What the sensor stage made of one view: the gray image's path, the board corners found in it (and per
    channel of the render), and its CPU time."""

    path: Path
    corners: np.ndarray | None = None
    channel_corners: list | None = None
    seconds: float = 0.0
    detection: object | None = None   # a ChArUco / AprilGrid board's corners (camsim.board_outputs)
    measurements: dict | None = None  # SNR, blur and MTF50, Delta E of the view's targets (camsim.measurements)
    corner_noise: dict | None = None  # the render's and the sensor's corner noise (camsim.corner_noise)


def _sensor_stage(staging: Path, camera: capture.Camera, asm: assemble.Assembly, index: int, name: str, integrals,
                  exposure_time_s: float, per_channel: bool, chart_polygons=None, halves=None,
                  adaptive=None) -> ViewOutput:
    """Expose, develop and write one view, and find the board in it: all of it numpy, OpenCV and encoders that
    release the GIL, so it runs on a worker thread while the next view renders. ``halves``: spp: auto's two half
    films, for the render's share of the corner noise (``camsim.corner_noise``); ``adaptive``: its
    ``AdaptiveFilm``, whose samples and ratio maps it writes."""
    t0 = time.perf_counter()
    cfg = asm.cfg
    if adaptive is not None:
        sensor_io.write_exr(staging / "render" / f"{name}_samples.exr",
                            np.stack([adaptive.spp_map.astype(np.float32), adaptive.ratio_map], axis=-1),
                            ("spp", "budget_ratio"),
                            attributes={"camsim": "spp: samples per pixel in the estimate; budget_ratio: render "
                                                  "variance / photon shot-noise variance achieved, pooled over 5x5 "
                                                  "pixels of the same CFA channel"})
    # One noise thread: the run's parallelism is the worker threads and the render (same draws for any count).
    frame = camera.expose(integrals, asm.lens, exposure_time_s, seeds.stage_rng(cfg.seed, "sensor", index),
                          keep_electrons_mean=False, threads=1)
    gray16, path, state = _write_view(staging, asm, name, integrals, frame)
    out = ViewOutput(path)
    if measurements.measurable(cfg):
        out.measurements = measurements.view_measurements(asm, asm.views[index], integrals, frame, state,
                                                          exposure_time_s, chart_polygons)
    if asm.calibrates:
        # The array the PNG holds (lossless): what calibrate_images would read back from the file.
        out.corners = detect_checkerboard(gray16, tuple(asm.board.inner_corners), cfg.calibration.detector)
        if halves is not None:
            out.corner_noise = corner_noise.view_corner_noise(asm, index, integrals, halves, exposure_time_s,
                                                              out.corners)
        if per_channel:
            out.channel_corners = per_channel_mod.detect_channels(integrals, tuple(asm.board.inner_corners),
                                                                  cfg.calibration.detector)
    elif board_outputs.coded_target(asm) is not None:
        out.detection = board_outputs.detect(asm, gray16)
    out.seconds = time.perf_counter() - t0
    return out


def run(cfg: cfgmod.Config, out_dir: Path, progress: bool = True, config_path: Path | None = None,
        cache=None, journal: bool = False, resume: bool = False, journal_store=None) -> RunResult:
    """Execute a validated config; every output appears in ``out_dir`` at once when the run is done, or is kept
    with status 'failed' when calibration fails after the views were rendered (outdir.RunFailed).

    ``cache``: a ``camsim.cache.RenderStore`` renders are looked up in and kept in (None: none). ``journal``:
    keep every render in the resume journal beside ``out_dir`` until the outputs are in place (``camsim.resume``);
    ``resume``: continue from an earlier interrupted run's journal. Neither changes a byte of the outputs.
    ``journal_store``: a journal the caller keeps instead (a rig's, beside its own ``--out``)."""
    t_start = time.perf_counter()
    inputs = keys.config_inputs(cfg, config_path)
    out_dir = outdir.check(out_dir, inputs)
    asm = assemble.assemble(cfg)
    warn(asm.warnings)
    existing = next(p for p in [out_dir, *out_dir.parents] if p.exists())
    own_journal = journal_store is None and (journal or resume)
    limits.check_disk(cfg, len(asm.sensor.channel_names), len(asm.views), existing,
                      journal=own_journal or journal_store is not None)
    from . import cache as cache_mod

    if own_journal:
        journal_store = open_journal_store(out_dir, resume)
    store = cache_mod.Stores(journal_store, cache)
    with kept_on_failure(journal_store):
        result = _run(cfg, out_dir, progress, inputs, asm, store, t_start, own_journal)
    if own_journal:
        journals.discard(out_dir)
    return result


def open_journal_store(out_dir: Path, resume: bool):
    """The resume journal of ``out_dir`` as a render store without a size limit (``camsim.resume``)."""
    from . import cache as cache_mod

    folder, _ = journals.open_journal(out_dir, "run", resume)
    return cache_mod.RenderStore(folder, None, marker=(journals.MARKER, journals.marker_text("run")),
                                 label=("resume journal", "keeping renders for --resume"))


def kept_on_failure(journal_store):
    """On failure, note how many renders ``journal_store`` (None: none) keeps, for the interruption's message."""
    return journals.kept_on_failure(journal_store.root if journal_store else Path(),
                                    lambda: journal_store is not None and len(journal_store.entries()) and
                                    f"{len(journal_store.entries())} renders")


def _run(cfg, out_dir, progress, inputs, asm, store, t_start, own_journal: bool = True) -> RunResult:
    try:
        camera = capture.Camera.create(asm, store)
        return _run_views(cfg, out_dir, progress, inputs, asm, camera, t_start)
    except outdir.RunFailed:
        if own_journal:
            journals.discard(out_dir)  # the outputs are in place (status failed): nothing left to resume
        raise


def _run_views(cfg, out_dir, progress, inputs, asm, camera, t_start) -> RunResult:
    views = asm.views
    result = RunResult(out_dir=Path(out_dir), views=[v.name for v in views], render_noise=camera.noise)
    timings = {"render_s": 0.0}
    per_channel = cfg.calibration.per_channel and asm.calibrates
    with outdir.staged(out_dir, "run", inputs) as staging:
        for sub in ("truth", "render", "raw", "images", "images/gray"):
            (staging / sub).mkdir()
        (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, capture.variant_of(cfg)),
                                                       encoding="utf-8")
        chart_truth = _write_truth(staging, asm)
        result.scene = _scene_record(cfg, camera)
        outputs, exposure_records = _render_and_expose(staging, asm, camera, chart_truth, result.scene, timings,
                                                       per_channel, progress)
        timings["sensor_s"] = sum(o.seconds for o in outputs)
        for view, o in zip(views, outputs):
            if o.corner_noise is not None:
                camera.noise["adaptive_per_view"][view.name]["corner_noise"] = o.corner_noise
        _write_records(staging, asm, outputs, exposure_records, result.scene)
        _write_noise_budget(staging, camera.noise)
        t0 = time.perf_counter()
        result.calibration, result.calibration_summary = _calibrate(staging, asm, outputs, per_channel)
        if result.calibration is not None:
            timings["calibrate_s"] = time.perf_counter() - t0
        board_lines = board_outputs.write(staging, asm, outputs, result.calibration)
        if board_lines:
            with open(staging / "calibration" / "summary.txt", "a", encoding="utf-8") as f:
                f.write("\n".join(board_lines) + "\n")
        html_report.write(staging, f"camsim run '{cfg.name}'",
                          summary=report.html_summary(cfg, len(views), camera.noise, camera.mi.variant()))
    timings["total_s"] = time.perf_counter() - t_start
    result.timings_s = timings
    result.render_rays = camera.samples
    if camera.store is not None:
        result.renders = {**camera.store.stats.as_dict(), "corrupt": camera.store.corrupt}
    return result


def _write_truth(staging: Path, asm: assemble.Assembly):
    """truth/: the camera (JSON, OpenCV and ROS YAML) and a ColorChecker's patches per view; returns the latter
    (None without a chart)."""
    cfg, truth = asm.cfg, asm.truth
    truth.write_json(staging / "truth" / "camera.json")
    truth.write_opencv_yaml(staging / "truth" / "camera.yml")
    exports.write_ros_yaml(staging / "truth" / "camera_ros.yaml", truth, camera_name=cfg.name)
    if cfg.camera.lens is not None:
        from . import lens_truth

        colour = asm.colour
        lens_truth.write(staging / "truth", asm.lens, [
            (name, colour.wavelengths, colour.band_weights[:, c] * colour.illuminant)
            for c, name in enumerate(asm.sensor.channel_names)])
    chart_truth = assemble.colorchecker_truth(cfg, asm.lens, asm.views)
    if chart_truth is not None:
        (staging / "truth" / "colorchecker.json").write_text(json.dumps(chart_truth, indent=1) + "\n")
    return chart_truth


def _scene_record(cfg, camera) -> dict:
    """render/scene.json of a scene: block (filled with each view's brightest luminance as it renders)."""
    return {} if cfg.scene is None else {"source": cfg.scene.source, "unit_m": cfg.scene.unit_m,
                                         "integrator": cfg.integrator, "emission_scale": camera.emission_scale,
                                         "meter": camera.meter}


def _render_view(staging: Path, asm: assemble.Assembly, camera, i: int, view, scene_record: dict, cube_centres):
    """Render view ``i`` and write what is written beside the render (the spectral cube at ``cube_centres``, truth
    maps; the scene's brightest luminance into ``scene_record``): (integrals, exposure time, exposure record)."""
    cfg, lens = asm.cfg, asm.lens
    corners_px = None
    if asm.calibrates and cfg.render.spp == "auto":
        corners_px = asm.truth.project(target_points_world(asm.board.model_dump()), i)
    integrals, exposure_time_s, record = camera.capture(lens, view.R, view.t, seeds.render_seed(cfg.seed, i),
                                                        label=view.name, corners_px=corners_px)
    if cube_centres is not None:
        exr.write_spectral(staging / "render" / f"{view.name}_spectral.exr",
                           camera.cube(lens, view.R, view.t, i, exposure_time_s), cube_centres)
    if cfg.scene is not None:
        scene_record.setdefault("brightest_luminance_cd_m2", {})[view.name] = \
            camera.brightest_luminance(lens, view.R, view.t, seeds.render_seed(cfg.seed, i), exposure_time_s)
    if cfg.writes_truth_maps:
        truth_maps.write_truth_exr(staging / "truth" / f"{view.name}_truth.exr",
                                   camera.truth_maps(lens, view.R, view.t))
    return integrals, exposure_time_s, record


def _render_and_expose(staging, asm, camera, chart_truth, scene_record, timings, per_channel, progress):
    """Every view rendered here and its sensor stage on worker threads: (ViewOutputs in view order, exposure
    records). The sensor stage of view i runs while view i + 1 renders; at most WORKERS + 1 views wait, which
    bounds memory. Each view's noise has its own seed stream, so the order of completion does not change a byte."""
    cfg, views = asm.cfg, asm.views
    exposure_records, pending, black = {}, [], []
    cube = cfg.render.spectral_cube
    cube_centres = None if cube is None else render.spectral_cube_bands(cube.range_nm, cube.bands)[0]
    bar = tqdm(views, desc=f"render {camera.mi.variant()}", unit="view", disable=None if progress else True,
               file=sys.stderr)
    with ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="camsim-sensor") as pool:
        try:
            for i, view in enumerate(bar):
                t0 = time.perf_counter()
                integrals, exposure_time_s, exposure_records[view.name] = _render_view(staging, asm, camera, i, view,
                                                                                       scene_record, cube_centres)
                if cfg.scene is not None and not integrals.any():
                    black.append(view.name)
                timings["render_s"] += time.perf_counter() - t0
                if camera.store is not None:
                    bar.set_postfix_str(f"{camera.store.stats.hits} cached", refresh=False)
                while len(busy := [f for f in pending if not f.done()]) > WORKERS:
                    wait(busy, return_when=FIRST_COMPLETED)
                af = camera.last_adaptive if cfg.render.spp == "auto" else None
                halves = None
                if asm.calibrates and af is not None:
                    halves = (camera.diffracted(asm.lens, af.half_a), camera.diffracted(asm.lens, af.half_b))
                pending.append(pool.submit(_sensor_stage, staging, camera, asm, i, view.name, integrals,
                                           exposure_time_s, per_channel,
                                           chart_truth["views"][view.name] if chart_truth else None, halves, af))
                for f in pending:
                    if f.done() and f.exception() is not None:
                        raise f.exception()
            t0 = time.perf_counter()
            outputs = [f.result() for f in pending]
            timings["sensor_wait_s"] = time.perf_counter() - t0
        except BaseException:
            for f in pending:
                f.cancel()
            raise
    bar.close()
    if black:  # a scene's light is known once it renders (the targets' is checked before: check_exposure)
        warn([f"in {len(black)} of {len(views)} views no light reaches the camera ({', '.join(black[:3])}"
              f"{f' and {len(black) - 3} more' if len(black) > 3 else ''}): the render is 0 in every pixel, "
              "every image black; check where the scene's lights shine (a rectangle emits on its +z side "
              "only) and what the views see"])
    return outputs, exposure_records


def _write_records(staging: Path, asm: assemble.Assembly, outputs, exposure_records: dict, scene_record: dict):
    """exposure.json, measurements.json (when the targets are measured) and render/scene.json (a scene)."""
    (staging / "exposure.json").write_text(json.dumps(exposure_records, indent=2) + "\n")
    if measurements.measurable(asm.cfg):
        (staging / "measurements.json").write_text(json.dumps(
            {v.name: o.measurements for v, o in zip(asm.views, outputs)}, indent=1) + "\n")
    if scene_record:
        (staging / "render" / "scene.json").write_text(json.dumps(scene_record, indent=2) + "\n")


def _write_noise_budget(staging: Path, noise: dict) -> None:
    """render/noise_budget.json, warning about the views whose render variance is over the budget (a fixed spp;
    spp: auto reports per view what it met: report.run_summary)."""
    ratios = noise.get("ratio_per_view")
    if not ratios:
        return
    noise["max_ratio"] = max(ratios.values())
    alpha2 = noise.get("alpha2", noise_budget.TARGET_RATIO)
    if "adaptive_per_view" in noise:
        loud = [v for v, r in noise["adaptive_per_view"].items()
                if r.get("corner_noise") and r["corner_noise"]["render_px"] >= r["corner_noise"]["sensor_px"]]
        if loud:
            warn([f"in {len(loud)} views ({', '.join(loud[:3])}{' ...' if len(loud) > 3 else ''}) the render's own "
                  "corner noise is at least the sensor's (render/noise_budget.json, corner_noise): raise "
                  "render.max_spp"])
        (staging / "render" / "noise_budget.json").write_text(json.dumps(noise, indent=2))
        return
    over = [r for r in ratios.values() if r > alpha2]
    if over:
        span = f"{100 * min(over):.0f}" if round(100 * min(over)) == round(100 * max(over)) else \
            f"{100 * min(over):.0f}-{100 * max(over):.0f}"
        warn([f"in {len(over)} of {len(ratios)} views the render's own variance is "
              f"{span} % of the photon shot-noise variance at mid-grey "
              f"(limit {100 * alpha2:.0f} %); raise render.spp or use spp: auto"])
    (staging / "render" / "noise_budget.json").write_text(json.dumps(noise, indent=2))


def _real_lens_lines(staging: Path, asm: assemble.Assembly, calibration) -> str:
    """The estimate scored against the real lens's ray map (calibration/ray_map_error.json), beside how well each
    model fits the lens (truth/lens_models.json)."""
    from . import lens_truth

    r = calibration.result
    scored = lens_truth.score(asm.lens, r.model, r.K, r.coefficients)
    (staging / "calibration" / "ray_map_error.json").write_text(json.dumps(scored, indent=1) + "\n")
    fits = json.loads((staging / "truth" / "lens_models.json").read_text())
    return (f"projection error of the estimate ({r.model}) against the lens's ray map over the image: "
            f"{scored['rms_px']:.4f} px RMS, worst {scored['max_px']:.4f} px\n" + lens_truth.fits_text(fits))


def _calibrate(staging: Path, asm: assemble.Assembly, outputs, per_channel: bool):
    """(the calibration from the views' detections (a checkerboard, or a coded target's), its summary) with
    summary.txt written; (None, "") when the config has no board to calibrate on. A failure is the run's
    StageFailed."""
    cfg = asm.cfg
    extra = ""
    try:
        if asm.calibrates:
            board, names = asm.board, [o.path.stem for o in outputs]
            calibration = pipeline.calibrate_detections(
                [o.corners for o in outputs], tuple(asm.lens.resolution), tuple(board.inner_corners),
                board.square_mm, names=names, out_dir=staging / "calibration",
                truth=asm.truth, fix_aspect_ratio=cfg.calibration.fix_aspect_ratio,
                model=cfg.calibration.model, fix=tuple(cfg.calibration.fix), plots_out=True,
                camera_name=cfg.name)
            warn(calibration.warnings)
            if per_channel:
                extra = "\n" + channel_calibration(asm, [o.channel_corners for o in outputs], names,
                                                    staging / "calibration") + "\n"
        elif board_outputs.coded_target(asm) is not None:
            calibration = board_outputs.calibrate(staging, asm, outputs)
            warn(calibration.warnings)
        else:
            return None, ""
    except (ValueError, cv2.error) as exc:
        raise outdir.StageFailed("calibration", str(exc).strip().splitlines()[-1]) from None
    summary = calibration.summary()
    if cfg.camera.lens is not None and asm.calibrates:
        summary += "\n" + _real_lens_lines(staging, asm, calibration)
    (staging / "calibration" / "summary.txt").write_text(summary + "\n" + extra)
    return calibration, summary
