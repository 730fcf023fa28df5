"""The work of ``camsim calibrate colour``: colour calibration from a ColorChecker image.

SOURCE is a run folder of ``scenes/colorchecker.yaml`` (the chart is located from the known scene layout in
``truth/colorchecker.json``; the raw DNG is developed here) or a photo: a camera raw file (developed linearly from
its mosaic with its as-shot white balance) or a linear 16-bit TIFF/PNG in camera RGB, the chart found by cv2.mcc
(``--detect``) or given by its four outer corners (``--corners``). Writes colour.json, patches.csv,
colour_correction.json (usable by the pipeline's chart steps), chart.png, delta_e.png; for a run also
demosaic_quality.csv (CPSNR and Delta E 2000 of every demosaicing method against the rendered full-colour truth).
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from camsim.calibrate import jsonio
from camsim.sensor.demosaic import METHODS

MODELS = ("3x3", "root_polynomial")
CROP_PX = 8
NEUTRAL_WHITE = 18
# The charts whose reference chromaticities colour-science ships (its short aliases left out).
CHARTS = ("BabelColor Average", "ColorChecker 1976", "ColorChecker 2005", "ColorChecker24 - Before November 2014",
          "ColorChecker24 - After November 2014")


@dataclass
class Chart:
    """A located chart: the image in linear camera RGB, the patches' polygons and where the outputs go."""

    source: Path
    rgb: np.ndarray
    polygons: list
    inputs: list
    out_dir: Path
    demosaic: str
    shading: str                 # cos4 or none, as applied
    study: list | None = None    # the demosaic study's rows (runs only)


@dataclass
class Fit:
    """The chart's patch means and the colour-correction models fitted to its reference."""

    chart: str
    white_balance: str
    camera: np.ndarray           # patch means (white balanced by the chart when asked)
    counts: np.ndarray
    chart_gains: np.ndarray
    reference: np.ndarray        # reference XYZ (adapted to D65)
    names: list
    results: list                # calibrate.colour.evaluate, one per MODELS


def read_raw(path: Path):
    """(mosaic DN, Bayer name, black, white, as-shot WB gains G = 1) from a camera raw file via rawpy."""
    import rawpy

    try:
        with rawpy.imread(str(path)) as raw:
            mosaic = raw.raw_image_visible.copy()
            desc = raw.color_desc.decode()
            pattern = "".join(desc[i] for i in raw.raw_pattern.ravel()).replace("G2", "G")
            black = float(np.mean(raw.black_level_per_channel))
            white = float(raw.white_level)
            wb = np.array(raw.camera_whitebalance[:3], np.float64)
    except (rawpy.LibRawError, OSError) as exc:
        raise ValueError(f"{path}: cannot be read as a camera raw file ({exc})") from None
    pattern = pattern.replace("RGBG", "RGGB")  # LibRaw calls the second green G too
    return mosaic, pattern, black, white, wb / wb[1]


def develop_raw(path: Path, method: str):
    """White-balanced (as shot) linear camera RGB of a raw file, demosaiced by ``method``."""
    from camsim.sensor import isp
    from camsim.sensor.demosaic import demosaic

    mosaic, pattern, black, white, gains = read_raw(path)
    x = isp.apply_white_balance(isp.normalise_raw(mosaic, black, white), gains, pattern)
    return demosaic(x, pattern, method).astype(np.float64), gains


def load_linear_image(path: Path):
    import cv2

    from camsim.calibrate.images import read_image

    try:
        img = read_image(path)
    except ValueError:  # empty, or not an image
        img = None
    if img is None or img.ndim != 3 or img.dtype != np.uint16:
        raise ValueError(f"{path}: expected a 16-bit linear RGB TIFF/PNG, or a camera raw file")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float64) / 65535


def demosaic_study(run_dir: Path, view: str, progress: bool):
    """CPSNR and Delta E 2000 of every demosaicing method against the renderer's full-colour truth, noise-free
    and at the run's noise. Truth: the run's sensor model applied to the rendered channel integrals
    (render/VIEW.exr) without noise, in white-balanced camera RGB normalised to the white level; the noisy mosaic
    is the run's own frame (same seed stream). Delta E through the sensitivities' CCM to linear sRGB."""
    from tqdm import tqdm

    from camsim.calibrate import colour as cc
    from camsim.sensor import io as sensor_io
    from camsim.sensor import isp
    from camsim.sensor.cfa import mosaic
    from camsim.sensor.demosaic import demosaic

    from . import assemble, config, seeds

    cfg = config.load(run_dir / "config.resolved.yaml")
    asm = assemble.assemble(cfg)
    lens, sensor = asm.lens, asm.sensor
    integrals = sensor_io.read_channel_integrals(run_dir / "render" / f"{view}.exr", sensor.channel_names)
    index = [v.name for v in asm.views].index(view)
    frame = sensor.expose(integrals, 1.0, lens.irradiance_factor, cfg.sensor.exposure_time_s,
                          seeds.stage_rng(cfg.seed, "sensor", index))
    gains, ccm = asm.colour.wb_gains, asm.colour.ccm
    scale = frame.gain_dn_per_e / (frame.white_level_dn - frame.black_level_dn)
    truth = frame.electrons_mean * np.float32(scale) * gains
    dark_dn = frame.metadata["dark_mean_e"] * frame.gain_dn_per_e  # the developer's black includes the dark mean
    noisy = isp.apply_white_balance(isp.normalise_raw(frame.dn, frame.black_level_dn + dark_dn,
                                                      frame.white_level_dn - dark_dn), gains, frame.cfa_pattern)
    clean = mosaic(truth, frame.cfa_pattern)
    truth_srgb = isp.apply_ccm(truth, ccm)
    rows = []
    for method in tqdm(sorted(METHODS), desc="demosaic study", disable=None if progress else True, file=sys.stderr):
        row = {"method": method}
        for label, cfa in (("noise_free", clean), ("noisy", noisy)):
            out = demosaic(cfa.astype(np.float32), frame.cfa_pattern, method)
            row[f"cpsnr_db_{label}"] = cc.cpsnr_db(out, truth, 1.0, CROP_PX)
            row[f"delta_e_2000_{label}"] = cc.mean_delta_e_2000_image(isp.apply_ccm(out, ccm), truth_srgb, CROP_PX)
        rows.append(row)
    return rows


def open_run(source: Path, view: str | None, out: Path | None, method: str, shading: str | None, study: bool,
             progress: bool) -> Chart:
    """The chart of a colorchecker run's view: its DNG developed by ``method``, the patches from the truth,
    cos4 shading divided out unless ``shading`` is none; ``study``: with the demosaic study."""
    from camsim.calibrate import colour as cc
    from camsim.optics.thin_lens import cos4_falloff

    from . import outdir

    truth_path = source / "truth" / "colorchecker.json"
    if not truth_path.is_file():
        raise ValueError(f"{source}: not a run of a colorchecker scene (no truth/colorchecker.json)")
    try:
        truth = jsonio.loads(truth_path.read_text(encoding="utf-8"))
        views = truth["views"]
    except (UnicodeDecodeError, ValueError, KeyError, TypeError):
        raise ValueError(f"{truth_path}: not a colorchecker truth file") from None
    view = view or sorted(views)[0]
    if view not in views:
        raise ValueError(f"--view: {view!r} not in the run; allowed: {', '.join(sorted(views))}")
    inputs = [truth_path, source / "raw" / f"{view}.dng"]
    out_dir = outdir.check(out or source / "calibration" / "colour", inputs)
    rgb, _ = develop_raw(inputs[1], method)
    polygons = cc.check_polygons(views[view], rgb.shape)
    shading = shading or "cos4"
    if shading == "cos4":
        K = json.loads((source / "truth" / "camera.json").read_text())["K"]
        rgb = rgb / cos4_falloff(rgb.shape, K)[..., None]
    rows = demosaic_study(source, view, progress) if study else None
    return Chart(source, rgb, polygons, inputs, out_dir, method, shading, rows)


def open_photo(source: Path, out: Path | None, method: str, corners, detect: bool, shading: str | None) -> Chart:
    """The chart of a photo (camera raw developed by ``method``, or linear 16-bit RGB), located by its four
    ``corners`` or by cv2.mcc (``detect``)."""
    from camsim.calibrate import colour as cc
    from camsim.calibrate.images import RAW_SUFFIXES

    from . import outdir

    inputs = [source]
    out_dir = outdir.check(out or Path("colour"), inputs)
    if source.suffix.lower() in RAW_SUFFIXES:
        rgb, _ = develop_raw(source, method)
    else:
        rgb = load_linear_image(source)
    if corners is not None:
        polygons = cc.check_polygons(cc.layout_polygons(corners), rgb.shape)
    elif detect:
        polygons = cc.check_polygons(cc.detect_polygons(rgb), rgb.shape)
    else:
        raise ValueError("a photo needs --detect (cv2.mcc) or --corners (the patch area's four corners)")
    if shading == "cos4":
        raise ValueError("--shading cos4 needs a run's true camera matrix; for photos flat-field first")
    return Chart(source, rgb, polygons, inputs, out_dir, method, shading or "none")


def fit(chart: Chart, reference_chart: str, white_balance: str) -> Fit:
    """Patch means (white balanced by the chart's neutrals when ``white_balance`` is chart) and every model of
    MODELS fitted to the reference of ``reference_chart``."""
    from camsim.calibrate import colour as cc

    camera, counts = cc.patch_means(chart.rgb, chart.polygons)
    cc.check_neutrals(camera)
    if white_balance == "chart":
        chart_gains = cc.chart_white_balance(camera)
        camera = camera * chart_gains
    else:
        chart_gains = np.ones(3)
    reference, names = cc.reference_xyz(reference_chart)
    results = [cc.evaluate(camera, reference, model) for model in MODELS]
    return Fit(reference_chart, white_balance, camera, counts, chart_gains, reference, names, results)


def write(staging: Path, chart: Chart, fit: Fit) -> None:
    """colour.json, colour_correction.json, patches.csv, demosaic_quality.csv (a run's study), chart.png and
    delta_e.png into ``staging``."""
    from camsim.calibrate import colour as cc

    results, study = fit.results, chart.study
    summary = {"source": str(chart.source), "chart": fit.chart, "output_white": "D65 (linear sRGB)",
               "white_balance": fit.white_balance, "demosaic": chart.demosaic, "shading": chart.shading,
               "patch_pixels": fit.counts.tolist(), "patch_names": list(fit.names),
               "models": [{k: v for k, v in r.items() if k != "corrected_linear_srgb"} for r in results]}
    if study is not None:
        summary["demosaic_quality"] = {"crop_px": CROP_PX, "rows": study}
    (staging / "colour.json").write_text(json.dumps(summary, indent=1) + "\n")
    (staging / "colour_correction.json").write_text(json.dumps(
        {"wb_gains": fit.chart_gains.tolist(), "ccm": results[0]["matrix"], "root_polynomial": results[1]["matrix"]},
        indent=1) + "\n")
    (staging / "patches.csv").write_text(_patches_csv(fit))
    if study is not None:
        keys = list(study[0])
        text = ",".join(keys) + "\n" + "".join(",".join(f"{r[k]:.4f}" if isinstance(r[k], float) else r[k]
                                                         for k in keys) + "\n" for r in study)
        (staging / "demosaic_quality.csv").write_text(text)
    exposure = fit.reference[NEUTRAL_WHITE, 1] / max(cc.linear_srgb_to_xyz(fit.camera)[NEUTRAL_WHITE, 1], 1e-12)
    cc.plot_chart(staging / "chart.png", fit.camera * exposure, results[1]["corrected_linear_srgb"],
                  cc.xyz_to_linear_srgb(fit.reference),
                  title=f"{chart.source.name}: as rendered (white balanced), root-polynomial corrected, reference")
    cc.plot_delta_e(staging / "delta_e.png", fit.names, results)


def _patches_csv(fit: Fit) -> str:
    """Per patch the Delta E 2000 of every model, fitted and cross-validated."""
    lines = ["patch," + ",".join(f"delta_e_2000_{r['model']},cv_delta_e_2000_{r['model']}" for r in fit.results)]
    for k, name in enumerate(fit.names):
        lines.append(f"{name}," + ",".join(f"{r['delta_e_2000'][k]:.4f},{r['cv_delta_e_2000'][k]:.4f}"
                                           for r in fit.results))
    return "\n".join(lines) + "\n"


def summary_text(chart: Chart, fit: Fit) -> str:
    """The models' Delta E table and, for a run, the demosaic study's."""
    lines = [f"colour calibration of {chart.source} ({fit.chart}, reference adapted to D65, Delta E 2000)",
             f"{'model':<18}{'mean':>8}{'max':>8}{'cv mean':>10}{'cv max':>9}"]
    for r in fit.results:
        lines.append(f"{r['model']:<18}{r['mean']:>8.3f}{r['max']:>8.3f}{r['cv_mean']:>10.3f}{r['cv_max']:>9.3f}")
    if chart.study is not None:
        lines += [f"\ndemosaicing against the rendered truth ({CROP_PX} px border cropped)",
                  f"{'method':<14}{'CPSNR clean':>12}{'dE clean':>10}{'CPSNR noisy':>13}{'dE noisy':>10}"]
        for r in chart.study:
            lines.append(f"{r['method']:<14}{r['cpsnr_db_noise_free']:>12.2f}{r['delta_e_2000_noise_free']:>10.3f}"
                         f"{r['cpsnr_db_noisy']:>13.2f}{r['delta_e_2000_noisy']:>10.3f}")
    return "\n".join(lines)
