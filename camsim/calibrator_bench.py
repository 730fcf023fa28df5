"""The calibrator benchmark (benchmarks/calibrators.py): a fixed suite of hard cases, each rendered by camsim over
several seeds (each seed its own poses, render and sensor noise: a lab repeating the calibration), calibrated by
every tool from the same detected corners, and scored against the truth by ``camsim score`` (camsim.score).

Calibrators (CALIBRATORS): camsim's own solver (the run's calibration/camera.json, the config's
``calibration.model``: ``auto``, by BIC, except the fisheye case's ``fisheye``) and with ``auto_pinhole`` on the
same corners (geometric.choose_model: it keeps the terms whose omission could move the pinhole); OpenCV's
``calibrateCameraExtended`` with its default five coefficients and with CALIB_RATIONAL_MODEL (each written as
OpenCV FileStorage with its ``std_deviations_intrinsics``); OpenCV's fisheye module (``cv2.fisheye.calibrate``,
CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW; it states no uncertainty); mrcal (LENSMODEL_OPENCV8 by
``mrcal-calibrate-cameras`` on camsim's corners, its std from its own Jacobian: camsim.mrcal_solve), run by a
Python that has mrcal (its wheels are for Python 3.12+; ``mrcal_python``), or reported as not installed. Every tool
sees the same corners (calibration/corners.json: camsim's detections), so the table compares the solvers and their
stated uncertainty, not their detectors.

Per case and tool: how many seeds gave an estimate, the projection error over the image against the truth's ray
of each pixel (RMS and worst corner: median and worst over the seeds), and the coverage of the tool's stated
uncertainty: over every (seed, parameter) with a std, the fraction with |estimate - truth| <= 1, 2, 3 std, against
68.3 / 95.4 / 99.7 % for an honest, unbiased tool. Parameters are fx, fy, cx, cy and the distortion coefficients
where the estimate's model is the truth's kind (score._parameter_rows: extra rational terms against 0); the real
lens's truth is a fitted model, not the lens, so its case has no parameter coverage, only the projection error
against the lens's ray map.
"""
from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from camsim.calibrate import coverage
from camsim.calibrate.estimate import read_all

from . import dataset, score

CALIBRATORS = ("camsim", "camsim_pinhole", "opencv", "opencv_rational", "opencv_fisheye", "mrcal")
STOPPED: list[int] = []   # signals the driver received: a failure after one is the signal's, not the case's
LEVELS = tuple(f"{k:g}" for k in coverage.LEVELS)   # "1", "2", "3": the keys coverage.aggregate writes
MRCAL_LENSMODEL = "LENSMODEL_OPENCV8"


@dataclass(frozen=True)
class Case:
    """A hard case: dotted-key overrides of the base scene (scenes/calibration_checkerboard.yaml at the size's
    resolution) and what makes it hard."""

    what: str
    overrides: dict = field(default_factory=dict)
    exact_truth: bool = True   # False: the truth's parameters are a fit (a real lens), no parameter coverage


CASES = {
    "baseline": Case("the default scene: 20 views of the 9x6 board at 0.35-0.6 m"),
    "few_views": Case("4 views", {"views.generate.count": 4}),
    "centre_only": Case("the board only near the image centre: 0.9-1.2 m, focused at 1 m, tilt <= 30 deg",
                        {"views.generate.distance_m": [0.9, 1.2], "views.generate.max_tilt_deg": 30,
                         "views.generate.look_at_jitter_m": 0.01, "camera.focus_distance_m": 1.0}),
    "strong_barrel": Case("4 mm lens with OpenCV's sample distortion (9 % barrel at the corners), 0.18-0.32 m",
                          {"camera.focal_length_mm": 4.0, "camera.distortion": "opencv_sample",
                           "camera.focus_distance_m": 0.28, "views.generate.distance_m": [0.18, 0.32]}),
    "fisheye_195": Case("the TUM VI 195 deg fisheye (Kannala-Brandt), 1.7 mm: 100 deg at the image corners; "
                        "camsim fits calibration.model fisheye",
                        {"camera.focal_length_mm": 1.7, "camera.distortion": "tum_vi_cam0",
                         "camera.focus_distance_m": 0.18, "views.generate.distance_m": [0.12, 0.25],
                         "calibration.model": "fisheye"}),
    "defocus": Case("f/2 focused at 2 m, a quarter of the exposure: blur circles of 5-10 px on the board at "
                    "0.6-0.35 m", {"camera.f_number": 2.0, "camera.focus_distance_m": 2.0,
                                   "sensor.exposure_time_s": 0.01}),
    "motion_blur": Case("the camera moving at 0.2 m/s along the board during the 10 ms exposure of the 640x480 "
                        "camera: 2 mm, 4-6 px of blur",
                        {"motion.camera.linear_velocity_m_per_s": [0.2, 0.0, 0.0]}),
    "rolling_shutter": Case("rolling shutter, 30 us a row (14.4 ms a 480-row frame), the camera moving along "
                            "the board at 0.1 m/s: 1.4 mm, 3-4 px of skew over the frame; 0.25 ms exposure at "
                            "20000 lux",
                            {"sensor.shutter": {"type": "rolling", "line_time_s": 30e-6},
                             "motion.camera.linear_velocity_m_per_s": [0.1, 0.0, 0.0],
                             "sensor.exposure_time_s": 0.001, "illumination.illuminance_lux": 20000}),
    "low_light": Case("20 lux instead of 500: whites at 3 % of full well", {"illumination.illuminance_lux": 20}),
    "charuco_partial": Case("a 10x7 ChArUco board, each view showing >= 40 % of its corners",
                            {"targets": [{"type": "charuco", "squares": [10, 7], "square_mm": 25,
                                          "marker_mm": 18.75}],
                             "views.generate.min_visible_fraction": 0.4, "views.generate.coverage": True}),
    "real_lens": Case("the double Gauss (optics/lenses/dgauss_50mm) scaled to 8 mm f/4, traced exactly; the "
                      "truth is its ray map; rendered adaptively as the real-lens scene is (a dispersive lens "
                      "traces one wavelength a ray: at 32 spp its render noise is 46x the photon noise)",
                      {"camera.lens": {"prescription": "dgauss_50mm"},
                       "render": {"spp": "auto", "max_spp": 128, "corner_max_spp": 4096}}, exact_truth=False),
}

# size: resolution, pixel pitch (same field of view as the scene's 1280x960 at 3.75 um), the most views, spp
SIZES = {"full": ((640, 480), 7.5, 20, 32), "ci": ((640, 480), 7.5, 8, 32)}


def case_config(base: dict, name: str, size: str = "full") -> dict:
    """The base scene (a dict of scenes/calibration_checkerboard.yaml) made into case ``name`` at ``size``: fixed
    spp, then the case's overrides (camsim.overrides.set_path; values for the scene's 3.75 um camera, a case may
    render adaptively instead), then the resolution and pitch of SIZES (exposure scaled to keep electrons per
    pixel), views capped, no DNG, raw PNG or radiance EXR (the benchmark reads only the corners)."""
    from .overrides import set_path

    (w, h), pitch, max_views, spp = SIZES[size]
    cfg = copy.deepcopy(base)
    cfg["name"] = f"bench_{name}"
    cfg["render"] = {"spp": spp}
    for dotted, value in CASES[name].overrides.items():
        set_path(cfg, tuple(dotted.split(".")), copy.deepcopy(value))
    cfg["sensor"]["exposure_time_s"] /= (pitch / cfg["camera"]["pixel_pitch_um"]) ** 2
    cfg["camera"].update(resolution=[w, h], pixel_pitch_um=pitch)
    cfg["views"]["generate"]["count"] = min(cfg["views"]["generate"]["count"], max_views)
    cfg.setdefault("output", {}).update(dng=False, radiance_exr=False, raw_png=False)
    return cfg


def render_run(cfg: dict, seed: int, work: Path) -> tuple[Path | None, str, list[str]]:
    """``camsim run`` of ``cfg`` (camsim.api.run) at ``seed`` into ``work``/run, the config beside it as
    config.yaml; (run folder or None, the error's first line or "", the run's warnings: kept with its scores, not
    printed between the progress bar's lines). The render cache is the run's (``$CAMSIM_CACHE_DIR``, else the
    default)."""
    import logging

    from . import api
    from .log import logger

    work.mkdir(parents=True, exist_ok=True)
    (work / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")
    out, said = work / "run", []
    keep = logging.Handler(logging.WARNING)
    keep.emit = lambda record: said.append(record.getMessage())
    logger.addHandler(keep)
    propagate, logger.propagate = logger.propagate, False
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            api.run(cfg, out, seed=seed)
    except Exception as exc:   # a case that cannot run at this seed is a result, not the benchmark's end
        if STOPPED:   # a signal wrapped by the renderer's callback
            raise
        text = str(exc).strip().splitlines()
        return None, text[0] if text else type(exc).__name__, said
    finally:
        logger.removeHandler(keep)
        logger.propagate = propagate
    if not (out / "calibration" / "corners.json").is_file():
        return None, "the run wrote no calibration/corners.json (no board detected)", said
    return out, "", said


def _views_for(run: Path, tool: str):
    """board_observations of a run that a tool needs at least 3 views of, else ValueError saying so."""
    obj, img, size, doc = board_observations(run)
    if len(obj) < 3:
        raise ValueError(f"the board in {len(obj)} views ({tool} needs 3)")
    return obj, img, size, doc


def board_observations(run: Path) -> tuple[list[np.ndarray], list[np.ndarray], tuple[int, int], dict]:
    """(object points per view [N, 3], image points per view [N, 2], image size, corners.json) of the views with
    at least 6 detected corners (fewer cannot constrain a view's pose and the intrinsics)."""
    doc = json.loads((run / "calibration" / "corners.json").read_text())
    board = np.asarray(doc["object_points_m"], np.float64)
    obj, img = [], []
    for view in doc["views"]:
        det = view.get("detected") or {}
        if len(det.get("ids") or ()) >= 6:
            obj.append(board[np.asarray(det["ids"])])
            img.append(np.asarray(det["uv"], np.float64))
    return obj, img, tuple(doc["image_size"]), doc


def _write_opencv(path: Path, K, dist, size, std=None, fisheye: bool = False) -> Path:
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(size[0]))
    fs.write("image_height", int(size[1]))
    fs.write("camera_matrix", np.asarray(K, np.float64))
    fs.write("distortion_coefficients", np.asarray(dist, np.float64).reshape(-1, 1))
    if fisheye:
        fs.write("fisheye_model", 1)
    if std is not None:
        fs.write("std_deviations_intrinsics", np.asarray(std, np.float64).reshape(-1, 1))
    fs.release()
    return path


def calibrate_camsim_pinhole(run: Path, out: Path) -> tuple[Path, dict]:
    """camsim's solver with ``model: auto_pinhole`` (``auto`` where the run's config fits another model, e.g.
    the fisheye case's ``fisheye``: that one) on the run's corners, written as camsim writes a calibration
    (camera.json with geometric.json beside: its full model and std)."""
    from camsim.calibrate import report
    from camsim.calibrate.geometric import calibrate_points

    obj, img, size, _ = _views_for(run, "camsim")
    configured = yaml.safe_load((run / "config.resolved.yaml").read_text()).get("calibration", {}).get("model")
    result = calibrate_points(obj, img, size, model="auto_pinhole" if configured in (None, "auto") else configured)
    out.mkdir(parents=True, exist_ok=True)
    report.write_report(out, result, yaml="opencv")
    result.to_camera_model().write_json(out / "camera.json")
    return out / "camera.json", {"reprojection_rms_px": result.rms_px}


def calibrate_opencv(run: Path, out: Path, rational: bool = False) -> tuple[Path, dict]:
    """OpenCV's calibrateCameraExtended (default flags, or CALIB_RATIONAL_MODEL) on the run's corners, written
    as FileStorage with its std_deviations_intrinsics."""
    import cv2

    obj, img, size, _ = _views_for(run, "OpenCV")
    flags = cv2.CALIB_RATIONAL_MODEL if rational else 0
    rms, K, dist, _, _, std, _, _ = cv2.calibrateCameraExtended(
        [o.astype(np.float32) for o in obj], [i.astype(np.float32) for i in img], size, None, None, flags=flags)
    n = 8 if rational else 5
    return _write_opencv(out, K, dist.ravel()[:n], size, std.ravel()[:4 + n]), {"reprojection_rms_px": float(rms)}


def calibrate_opencv_fisheye(run: Path, out: Path) -> tuple[Path, dict]:
    """cv2.fisheye.calibrate (CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW, as OpenCV's fisheye tutorial) on the
    run's corners; it returns no uncertainty."""
    import cv2

    obj, img, size, _ = _views_for(run, "OpenCV")
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    rms, K, D, _, _ = cv2.fisheye.calibrate([o.reshape(-1, 1, 3) for o in obj], [i.reshape(-1, 1, 2) for i in img],
                                            size, None, None, flags=flags, criteria=criteria)
    return _write_opencv(out, K, D.ravel(), size, fisheye=True), {"reprojection_rms_px": float(rms)}


def calibrate_mrcal(run: Path, out: Path, python: str) -> tuple[Path, dict]:
    """mrcal-calibrate-cameras (MRCAL_LENSMODEL) on camsim's corners, under ``python`` (camsim.mrcal_solve);
    returns the .cameramodel and mrcal's std of each intrinsic."""
    obj, _, _, doc = board_observations(run)
    board = np.asarray(doc["object_points_m"], np.float64)
    step = board[1] - board[0]
    width = int(np.sum(np.isclose(board[:, 1], board[0, 1])))
    if not (abs(step[0]) > 0 and abs(step[1]) < 1e-12 and len(board) % width == 0):
        raise ValueError("the board's corners are not a row-major grid mrcal can read")
    truth = json.loads((run / "truth" / "camera.json").read_text())
    out.mkdir(parents=True, exist_ok=True)
    names = [f"{v['name']}.png" for v in doc["views"]]
    (out / "corners.vnl").write_text(dataset.mrcal_corners(names, doc), encoding="utf-8")
    result = score.mrcal_solve(python, "calibrate", str(out / "corners.vnl"), str(out), MRCAL_LENSMODEL,
                               f"{truth['K'][0][0]:.0f}", repr(float(step[0])), str(width), str(len(board) // width),
                               *(str(v) for v in doc["image_size"]))
    return Path(result["cameramodel"]), {"std": result["std"],
                                         "observed_pixel_uncertainty_px": result["observed_pixel_uncertainty_px"]}


def mrcal_python(candidate: str | None) -> tuple[str | None, str]:
    """(a Python that imports mrcal, "") or (None, why not)."""
    if not candidate:
        return None, "not installed: mrcal's wheels are for Python 3.12+ (./setup.sh --mrcal makes .venv-mrcal " \
                     "where one is found)"
    try:
        done = subprocess.run([candidate, "-c", "import mrcal"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"{candidate}: {exc}"
    if done.returncode != 0:
        return None, f"{candidate} cannot import mrcal"
    return candidate, ""


def score_estimate(path: Path, run: Path, std: dict | None = None) -> dict:
    """``camsim score`` of one estimate file against the run (std: a tool's stated std where its file does not
    hold it, e.g. mrcal's)."""
    est = read_all(path)[0]
    if std:
        est.std = {k: float(v) for k, v in std.items() if k in est.parameters()}
    return score.score(est, score.load_truth(run))


def record(case: str, seed: int, tool: str, scored: dict | None, error: str = "", extra: dict | None = None) -> dict:
    """One row: the case, seed and tool; the estimate's model, projection error and per-parameter z (NaN where
    the tool gave no std), or the error that stopped it."""
    row = {"case": case, "seed": seed, "calibrator": tool, "error": error}
    if scored is not None:
        pe = scored["projection_error"]["same_camera_ray"]
        row.update(model=scored["estimate"]["model"], rms_px=pe["rms_px"], worst_corner_px=pe["worst_corner_px"],
                   max_px=pe["max_px"], parameters={p["parameter"]: {"error": p["error"], "std": p["std"],
                                                                     "z": p["error_over_std"]}
                                                    for p in scored["parameters"]})
    row.update(extra or {})
    return row


def run_case_seed(base: dict, case: str, seed: int, size: str, work: Path, mrcal: str | None) -> list[dict]:
    """Render the case at ``seed``, calibrate it with every tool, score each; one record per tool. The run
    folder (images) is removed afterwards: only its scores are kept."""
    run, error, said = render_run(case_config(base, case, size), seed, work)
    if run is None:
        return [record(case, seed, tool, None, f"camsim run: {error}", {"run_warnings": said})
                for tool in CALIBRATORS]
    rows = []
    for tool in CALIBRATORS:
        try:
            extra, std = {}, None
            if tool == "camsim":
                path = run / "calibration" / "camera.json"
                if not path.is_file():
                    raise ValueError("the run did not calibrate (calibration/summary.txt says why)")
            elif tool == "mrcal":
                if mrcal is None:
                    rows.append(record(case, seed, tool, None, "mrcal not available"))
                    continue
                path, extra = calibrate_mrcal(run, work / "mrcal", mrcal)
                std = extra.pop("std")
            elif tool == "camsim_pinhole":
                path, extra = calibrate_camsim_pinhole(run, work / tool)
            elif tool == "opencv_fisheye":
                path, extra = calibrate_opencv_fisheye(run, work / f"{tool}.yml")
            else:
                path, extra = calibrate_opencv(run, work / f"{tool}.yml", rational=tool == "opencv_rational")
            extra = {**extra, "run_warnings": said} if tool == "camsim" else extra
            rows.append(record(case, seed, tool, score_estimate(path, run, std), extra=extra))
        except Exception as exc:   # a tool that fails on a case is a result of the benchmark, not its end
            if STOPPED:
                raise
            text = str(exc).strip().splitlines()
            rows.append(record(case, seed, tool, None, f"{type(exc).__name__}: {text[-1] if text else ''}"))
    shutil.rmtree(work)
    return rows


def coverage_of(z: np.ndarray) -> dict:
    """Fractions of |z| <= 1, 2, 3 and the count."""
    z = np.abs(z[np.isfinite(z)])
    return {"n": int(z.size), **{k: float(np.mean(z <= float(k))) if z.size else math.nan for k in LEVELS}}


def aggregate(rows: list[dict]) -> list[dict]:
    """Per case and tool: seeds with an estimate, median / worst projection RMS and worst corner, coverage of the
    stated std (exact-truth cases only), the model fitted, the first error."""
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        for tool in CALIBRATORS:
            mine = [r for r in rows if r["case"] == case and r["calibrator"] == tool]
            if not mine:
                continue
            ok = [r for r in mine if not r["error"]]
            rms = np.array([r["rms_px"] for r in ok], np.float64)
            corner = np.array([r["worst_corner_px"] for r in ok], np.float64)
            z = np.array([p["z"] for r in ok for p in r["parameters"].values()], np.float64) \
                if CASES[case].exact_truth else np.array([])
            nan = math.nan
            out.append({"case": case, "calibrator": tool, "seeds": len(mine), "estimates": len(ok),
                        "model": ", ".join(sorted({r["model"] for r in ok})),
                        "median_rms_px": float(np.median(rms)) if ok else nan,
                        "worst_rms_px": float(np.max(rms)) if ok else nan,
                        "median_worst_corner_px": float(np.median(corner)) if ok else nan,
                        "coverage": coverage_of(z),
                        "error": next((r["error"] for r in mine if r["error"]), "")})
    return out


def pooled_coverage(rows: list[dict]) -> dict:
    """Per tool: coverage over every exact-truth case, seed and parameter with a std."""
    return {tool: coverage_of(np.array([p["z"] for r in rows if r["calibrator"] == tool and not r["error"]
                                        and CASES[r["case"]].exact_truth for p in r["parameters"].values()],
                                       np.float64)) for tool in CALIBRATORS}


def _cell(summary: dict) -> str:
    if not summary["estimates"]:
        return "fails"
    text = f"{summary['median_rms_px']:.3g} ({summary['worst_rms_px']:.3g})"
    c = summary["coverage"]
    if c["n"]:
        text += f" · {100 * c['1']:.0f}/{100 * c['2']:.0f}/{100 * c['3']:.0f} %"
    if summary["estimates"] < summary["seeds"]:
        text += f" · {summary['estimates']}/{summary['seeds']}"
    return text


def table_markdown(summaries: list[dict], pooled: dict, unavailable: dict) -> str:
    """The README's table: a row per case, a column per tool: median (worst) projection RMS px over the seeds,
    then the coverage at 1/2/3 std (expected 68/95/99.7 %), and estimates/seeds where some failed."""
    expected = "/".join(f"{100 * coverage.EXPECTED[float(k)]:.0f}" for k in LEVELS)
    lines = ["| case | " + " | ".join(CALIBRATORS) + " |", "|---|" + "---|" * len(CALIBRATORS)]
    for case in dict.fromkeys(s["case"] for s in summaries):
        cells = []
        for tool in CALIBRATORS:
            s = next((s for s in summaries if s["case"] == case and s["calibrator"] == tool), None)
            cells.append(unavailable.get(tool) and "n/a" or (_cell(s) if s else ""))
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    pooled_cells = [("n/a" if unavailable.get(t) else "no std" if not pooled[t]["n"] else
                     f"{100 * pooled[t]['1']:.0f}/{100 * pooled[t]['2']:.0f}/{100 * pooled[t]['3']:.0f} % "
                     f"of {pooled[t]['n']}") for t in CALIBRATORS]
    lines.append(f"| coverage, all exact-truth cases (expected {expected} %) | " + " | ".join(pooled_cells) + " |")
    return "\n".join(lines)


def plot(summaries: list[dict], pooled: dict, path: Path) -> None:
    """Left: median projection RMS per case and tool (log scale, bars to the worst seed); right: pooled
    coverage at 1, 2, 3 std per tool against the normal's."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cases = list(dict.fromkeys(s["case"] for s in summaries))
    fig = Figure(figsize=(12, 4.2))
    ax = fig.add_subplot(1, 2, 1)
    top = 100.0   # px: a tool broken beyond this is drawn at the top edge (a triangle), not to scale
    for k, tool in enumerate(CALIBRATORS):
        mine = {s["case"]: s for s in summaries if s["calibrator"] == tool and s["estimates"]}
        x = np.array([i + (k - 2.5) * 0.12 for i, c in enumerate(cases) if c in mine])
        med = np.array([mine[c]["median_rms_px"] for c in cases if c in mine], np.float64)
        worst = np.minimum([mine[c]["worst_rms_px"] for c in cases if c in mine], top)
        if not x.size:
            continue
        fine = med < top
        line = ax.errorbar(x[fine], med[fine], yerr=[np.zeros(fine.sum()), worst[fine] - med[fine]], fmt="o",
                           ms=4, capsize=2, label=tool)
        ax.plot(x[~fine], np.full((~fine).sum(), top), "^", ms=6, color=line[0].get_color())
    ax.set_yscale("log")
    ax.set_ylim(top=top * 1.5)
    ax.set_xticks(range(len(cases)), cases, rotation=35, ha="right", fontsize=8)
    ax.set(ylabel="projection error vs truth, RMS px",
           title=f"Median over seeds (bar: worst seed; triangle: beyond {top:g} px)")
    ax.legend(fontsize=7)
    ax = fig.add_subplot(1, 2, 2)
    tools = [t for t in CALIBRATORS if pooled[t]["n"]]
    for k, level in enumerate(LEVELS):
        ax.plot(range(len(tools)), [100 * pooled[t][level] for t in tools], "o", label=f"<= {level} std")
        ax.axhline(100 * coverage.EXPECTED[float(level)], color=f"C{k}", lw=0.8, ls="--")
    ax.set_xticks(range(len(tools)), tools, fontsize=8)
    ax.set(ylabel="% of (seed, parameter) errors", title="Coverage of each tool's own std (dashed: honest)",
           ylim=(0, 102))
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", dpi=90, metadata={"Software": None})
