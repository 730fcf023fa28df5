"""``camsim calibrate colour SOURCE``: colour calibration from a ColorChecker image.

SOURCE is a run folder of ``scenes/colorchecker.yaml`` (the chart is located from the known scene layout in
``truth/colorchecker.json``; the raw DNG is developed here) or a photo: a camera raw file (developed linearly from
its mosaic with its as-shot white balance) or a linear 16-bit TIFF/PNG in camera RGB, the chart found by cv2.mcc
(``--detect``) or given by its four outer corners (``--corners``). Writes colour.json, patches.csv,
colour_correction.json (usable by the pipeline's chart steps), chart.png, delta_e.png; for a run also
demosaic_quality.csv (CPSNR and Delta E 2000 of every demosaicing method against the rendered full-colour truth).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from camsim.calibrate import jsonio
from camsim.sensor.demosaic import METHODS
from ..outdir import path_argument

MODELS = ("3x3", "root_polynomial")
CROP_PX = 8
# The charts whose reference chromaticities colour-science ships (its short aliases left out).
CHARTS = ("BabelColor Average", "ColorChecker 1976", "ColorChecker 2005", "ColorChecker24 - Before November 2014",
          "ColorChecker24 - After November 2014")


def _corners(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 8 or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError("must be 8 finite numbers x,y of the patch area's top-left, top-right, "
                                         f"bottom-right, bottom-left corners (pixels); got {text!r}")
    return np.array(values).reshape(4, 2)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", type=Path, help="run folder, camera raw file, or linear 16-bit TIFF/PNG")
    p.add_argument("--view", default=None, help="view of a run (default: the first)")
    p.add_argument("--detect", action="store_true", help="find the chart with OpenCV's MCC detector (photos)")
    p.add_argument("--corners", type=_corners, help="x,y x4: outer corners of the patch area (photos)")
    p.add_argument("--chart", default="BabelColor Average", choices=CHARTS, metavar="CHART",
                   help=f"reference chromaticities (colour-science): {', '.join(CHARTS)}")
    p.add_argument("--white-balance", choices=("as_shot", "chart"), default="as_shot",
                   help="as_shot: the file's / illuminant's white; chart: the chart's neutral patches")
    p.add_argument("--demosaic", default="menon2007", choices=sorted(METHODS), metavar="METHOD",
                   help=f"demosaicing method for raw input: {', '.join(sorted(METHODS))}")
    p.add_argument("--shading", choices=("cos4", "none"), default=None,
                   help="lens-shading correction before averaging: cos4 from the run's true K (default for runs), "
                        "none (default for photos)")
    p.add_argument("--no-demosaic-study", action="store_true", help="skip the demosaic comparison of a run")
    p.add_argument("--out", type=path_argument, help="output folder (default RUN/calibration/colour or ./colour; "
                                                     "replaced only when it holds an earlier camsim output)")
    p.add_argument("--quiet", action="store_true")


def _read_raw(path: Path):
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


def _develop_raw(path: Path, method: str):
    """White-balanced (as shot) linear camera RGB of a raw file, demosaiced by ``method``."""
    from camsim.sensor import isp
    from camsim.sensor.demosaic import demosaic

    mosaic, pattern, black, white, gains = _read_raw(path)
    x = isp.apply_white_balance(isp.normalise_raw(mosaic, black, white), gains, pattern)
    return demosaic(x, pattern, method).astype(np.float64), gains


def _load_linear_image(path: Path):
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
    import OpenEXR
    from tqdm import tqdm

    from camsim.calibrate import colour as cc
    from camsim.sensor import isp
    from camsim.sensor.cfa import mosaic
    from camsim.sensor.demosaic import demosaic

    from .. import assemble, config, seeds

    cfg = config.load(run_dir / "config.resolved.yaml")
    asm = assemble.assemble(cfg)
    lens, sensor = asm.lens, asm.sensor
    channels = OpenEXR.File(str(run_dir / "render" / f"{view}.exr")).channels()
    key = "".join(sensor.channel_names)  # OpenEXR 3 groups R, G, B into one "RGB" entry
    integrals = (channels[key].pixels if key in channels else
                 np.stack([channels[c].pixels for c in sensor.channel_names], axis=2)).astype(np.float32)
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


def main(args) -> int:
    from camsim.calibrate import colour as cc
    from camsim.optics.thin_lens import cos4_falloff

    from .. import outdir

    source = args.source
    if not source.exists():
        raise FileNotFoundError(f"{source}: no such file or folder")
    is_run = source.is_dir()
    study = None
    if is_run:
        truth_path = source / "truth" / "colorchecker.json"
        if not truth_path.is_file():
            raise ValueError(f"{source}: not a run of a colorchecker scene (no truth/colorchecker.json)")
        try:
            truth = jsonio.loads(truth_path.read_text(encoding="utf-8"))
            views = truth["views"]
        except (UnicodeDecodeError, ValueError, KeyError, TypeError):
            raise ValueError(f"{truth_path}: not a colorchecker truth file") from None
        view = args.view or sorted(views)[0]
        if view not in views:
            raise ValueError(f"--view: {view!r} not in the run; allowed: {', '.join(sorted(views))}")
        inputs = [truth_path, source / "raw" / f"{view}.dng"]
        out_dir = outdir.check(args.out or source / "calibration" / "colour", inputs)
        rgb, _ = _develop_raw(inputs[1], args.demosaic)
        polygons = cc.check_polygons(views[view], rgb.shape)
        if (args.shading or "cos4") == "cos4":
            K = json.loads((source / "truth" / "camera.json").read_text())["K"]
            rgb = rgb / cos4_falloff(rgb.shape, K)[..., None]
        if not args.no_demosaic_study:
            study = demosaic_study(source, view, not args.quiet)
    else:
        from camsim.calibrate.images import RAW_SUFFIXES

        inputs = [source]
        out_dir = outdir.check(args.out or Path("colour"), inputs)
        if source.suffix.lower() in RAW_SUFFIXES:
            rgb, _ = _develop_raw(source, args.demosaic)
        else:
            rgb = _load_linear_image(source)
        if args.corners is not None:
            polygons = cc.check_polygons(cc.layout_polygons(args.corners), rgb.shape)
        elif args.detect:
            polygons = cc.check_polygons(cc.detect_polygons(rgb), rgb.shape)
        else:
            raise ValueError("a photo needs --detect (cv2.mcc) or --corners (the patch area's four corners)")
        if args.shading == "cos4":
            raise ValueError("--shading cos4 needs a run's true camera matrix; for photos flat-field first")
    camera, counts = cc.patch_means(rgb, polygons)
    cc.check_neutrals(camera)
    if args.white_balance == "chart":
        chart_gains = cc.chart_white_balance(camera)
        camera = camera * chart_gains
    else:
        chart_gains = np.ones(3)
    reference, names = cc.reference_xyz(args.chart)
    results = [cc.evaluate(camera, reference, model) for model in MODELS]

    reference_rgb = cc.xyz_to_linear_srgb(reference)
    summary = {"source": str(source), "chart": args.chart, "output_white": "D65 (linear sRGB)",
               "white_balance": args.white_balance, "demosaic": args.demosaic,
               "shading": args.shading or ("cos4" if is_run else "none"),
               "patch_pixels": counts.tolist(), "patch_names": list(names),
               "models": [{k: v for k, v in r.items() if k != "corrected_linear_srgb"} for r in results]}
    if study is not None:
        summary["demosaic_quality"] = {"crop_px": CROP_PX, "rows": study}
    with outdir.staged(out_dir, "calibrate colour", inputs) as staging:
        (staging / "colour.json").write_text(json.dumps(summary, indent=1) + "\n")
        (staging / "colour_correction.json").write_text(json.dumps(
            {"wb_gains": chart_gains.tolist(), "ccm": results[0]["matrix"], "root_polynomial": results[1]["matrix"]},
            indent=1) + "\n")
        lines = ["patch," + ",".join(f"delta_e_2000_{r['model']},cv_delta_e_2000_{r['model']}" for r in results)]
        for k, name in enumerate(names):
            lines.append(f"{name}," + ",".join(f"{r['delta_e_2000'][k]:.4f},{r['cv_delta_e_2000'][k]:.4f}"
                                               for r in results))
        (staging / "patches.csv").write_text("\n".join(lines) + "\n")
        if study is not None:
            keys = list(study[0])
            text = ",".join(keys) + "\n" + "".join(",".join(f"{r[k]:.4f}" if isinstance(r[k], float) else r[k]
                                                             for k in keys) + "\n" for r in study)
            (staging / "demosaic_quality.csv").write_text(text)
        exposure = reference[NEUTRAL_WHITE, 1] / max(cc.linear_srgb_to_xyz(camera)[NEUTRAL_WHITE, 1], 1e-12)
        cc.plot_chart(staging / "chart.png", camera * exposure, results[1]["corrected_linear_srgb"], reference_rgb,
                      title=f"{source.name}: as rendered (white balanced), root-polynomial corrected, reference")
        cc.plot_delta_e(staging / "delta_e.png", names, results)

    print(f"colour calibration of {source} ({args.chart}, reference adapted to D65, Delta E 2000)")
    print(f"{'model':<18}{'mean':>8}{'max':>8}{'cv mean':>10}{'cv max':>9}")
    for r in results:
        print(f"{r['model']:<18}{r['mean']:>8.3f}{r['max']:>8.3f}{r['cv_mean']:>10.3f}{r['cv_max']:>9.3f}")
    if study is not None:
        print(f"\ndemosaicing against the rendered truth ({CROP_PX} px border cropped)")
        print(f"{'method':<14}{'CPSNR clean':>12}{'dE clean':>10}{'CPSNR noisy':>13}{'dE noisy':>10}")
        for r in study:
            print(f"{r['method']:<14}{r['cpsnr_db_noise_free']:>12.2f}{r['delta_e_2000_noise_free']:>10.3f}"
                  f"{r['cpsnr_db_noisy']:>13.2f}{r['delta_e_2000_noisy']:>10.3f}")
    print(f"results written to {out_dir}/")
    return 0


NEUTRAL_WHITE = 18
