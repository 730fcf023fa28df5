"""The work of ``camsim calibrate coverage``: a Monte Carlo check of the calibration's reported
uncertainty (calibrate.coverage) over N independent noise realisations of the config's views.

What the trials share and what they do not. By default every trial renders every view again with its own
render seeds (trial 0 with the run's own) and exposes it through the sensor with its own noise streams (photon
shot noise, dark current, read noise, ADC: numpy SeedSequence [seed, sensor stage, 1000 + trial, view]), then
develops, detects the board and calibrates: the trials share only the poses and the sensor's fixed-pattern maps
(DSNU, PRNU: a property of the sensor instance; 0 unless configured). With ``--shared-render`` the views are
rendered once and only the sensor noise is drawn anew per trial: much faster, but the render's own Monte Carlo
noise is then common to every trial. That noise is small in flat regions (the noise budget measures it at
mid-grey: about 1 % of the photon shot-noise variance at 32 spp) but not at the board's edges, where the corners
are measured: measured on a 640x480 version of the default scene, the estimates then vary by only 0.3 of their
reported std between trials (1.0 when re-rendered), so a shared render understates the spread and the coverage
it reports is not a test of the std. With the poses shared, the trials also share the corner detector's error
that depends on where each corner falls on the pixel grid (about 0.02 px RMS: cornerSubPix's bilinear resampling
and the box-filtered pixels' aliasing, reproduced on exact images made without Mitsuba): over the default
scene's 20 poses it moves fx by about +1 std in every trial, with another sign and size for other poses (five
pose sets: +1.7, -0.8, -0.2, -1.0, +1.1 std). ``--new-poses`` draws it anew with the poses: every trial after the
first is the config with a seed of its own (``seeds.trial_seed``), so the coverage is that over calibrations
of the camera, as a lab repeating the whole procedure would see it. The distortion model is chosen once (on the
first trial when the config says auto) and then fitted in every trial, so that the trials compare like with like.

Writes coverage.json (every trial and the aggregate), coverage.txt (the table) and coverage.png.
"""
from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import numpy as np

from camsim.calibrate.camera_model import json_text
from camsim.calibrate.detect import detect_checkerboard
from camsim.calibrate.geometric import calibrate_camera

from . import assemble, capture, seeds
from . import config as cfgmod

TRIAL_STREAM = 1000   # sensor-stage keys of the trials: [seed, sensor, 1000 + trial, view] (a run uses [.., view])


def _gray16(asm, frame) -> np.ndarray:
    """The 16-bit linear gray image a run calibrates on (camsim.runner._write_view), without writing files."""
    state = asm.develop(frame)
    gray = state.camera_rgb.mean(axis=2)
    return np.clip(gray * 65535.0 + 0.5, 0, 65535).astype(np.uint16)


def _render(camera, k: int | None) -> list:
    """(film, exposure time) of every view: with the run's render seeds, or (trial ``k``) with the trial's own."""
    c, out = camera.cfg, []
    for i, view in enumerate(camera.asm.views):
        seed = seeds.render_seed(c.seed, i) if k is None else seeds.render_seed(c.seed, 1_000_000 * (k + 1) + i)
        film, t_exp, _ = camera.capture(camera.asm.lens, view.R, view.t, seed, label=view.name)
        out.append((film, t_exp))
    return out


def _detect(cfg, pattern, job):
    """The board's corners in one view of one trial, exposed with the trial's own sensor noise."""
    cam, k, i, (film, t_exp) = job
    frame = cam.expose(film, cam.asm.lens, t_exp, seeds.stage_rng(cfg.seed, "sensor", TRIAL_STREAM + k, i),
                       keep_electrons_mean=False, threads=1)
    return detect_checkerboard(_gray16(cam.asm, frame), pattern, cfg.calibration.detector)


def _trial_films(cfg, camera, renders, k: int, rerender: bool, new_poses: bool):
    """(camera, films) of trial ``k``; None when the trial's own config cannot generate its views."""
    if new_poses and k > 0:  # the trial's own config: views generated from its seed, rendered with it
        try:
            trial_asm = assemble.assemble(cfgmod.with_seed(cfg, seeds.trial_seed(cfg.seed, k)))
        except cfgmod.ConfigError:  # this seed's views could not all be generated: no trial
            return None
        cam = capture.Camera.create(trial_asm)
        return cam, _render(cam, None)
    return camera, renders if not rerender or k == 0 else _render(camera, k)


def _calibrate_trial(cfg, cam, corners, pattern, model):
    """The calibration of one trial from its views' corners (None: the board in fewer than 3 views)."""
    used = [(v.name, c) for v, c in zip(cam.asm.views, corners) if c is not None]
    if len(used) < 3:
        return None, 0
    result = calibrate_camera([c for _, c in used], tuple(cam.asm.lens.resolution), pattern,
                              cam.asm.board.square_mm * 1e-3, fix_aspect_ratio=cfg.calibration.fix_aspect_ratio,
                              names=[n for n, _ in used], model=model, fix=tuple(cfg.calibration.fix))
    return result, len(used)


def run_trials(cfg, trials: int, rerender: bool = False, progress: bool = False, new_poses: bool = False) -> dict:
    """Render, then per trial expose, detect and calibrate; returns {"records", "aggregate", "render", ...}.
    ``new_poses``: every trial after the first is the config with a seed of its own (``seeds.trial_seed``): new
    generated views, renders and noise."""
    from tqdm import tqdm

    from camsim.calibrate import coverage

    if new_poses and cfg.views.generate is None:
        raise ValueError("--new-poses: the config's views must be generated (views.generate), not listed")
    asm = assemble.assemble(cfg)
    if not asm.calibrates:
        raise ValueError(f"{cfg.name}: the config has no checkerboard to calibrate on (targets, calibration)")
    camera = capture.Camera.create(asm)
    pattern = tuple(asm.board.inner_corners)
    renders = _render(camera, None)
    ratios = dict(camera.noise.get("ratio_per_view") or {})
    model = cfg.calibration.model
    records, chosen = [], None
    bar = tqdm(range(trials), desc="coverage trials", unit="trial", disable=None if progress else True,
               file=sys.stderr)
    with ThreadPoolExecutor(max_workers=2) as pool:
        for k in bar:
            trial = _trial_films(cfg, camera, renders, k, rerender, new_poses)
            if trial is None:
                continue
            cam, films = trial
            corners = list(pool.map(partial(_detect, cfg, pattern), [(cam, k, i, f) for i, f in enumerate(films)]))
            result, views_used = _calibrate_trial(cfg, cam, corners, pattern, chosen or model)
            if result is None:
                continue
            if chosen is None:
                chosen = result.model
            rec = coverage.trial_record(result, cam.asm.truth)
            rec["views_used"] = views_used
            records.append(rec)
    if len(records) < 2:
        raise ValueError(f"the board was found in at least 3 views in only {len(records)} of {trials} trials")
    shared = ("nothing (each trial is the config with its own seed: views, renders, noise, fixed-pattern maps)"
              if new_poses else "poses and sensor fixed-pattern maps" if rerender
              else "poses, the render (and its Monte Carlo noise) and the sensor's fixed-pattern maps")
    return {"records": records, "aggregate": coverage.aggregate(records), "model": chosen,
            "config_model": model, "trials_requested": trials, "rerender": bool(rerender or new_poses),
            "new_poses": bool(new_poses), "render_variance_over_shot_noise_mid_grey": ratios, "shared": shared}


def coverage_png(path: Path, result: dict) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    agg = result["aggregate"]
    z = np.concatenate([[r["parameters"][n]["z"] for r in result["records"]] for n in agg["parameters"]])
    fig = Figure(figsize=(11, 3.6))
    ax = fig.add_subplot(1, 2, 1)
    ax.hist(z, bins=np.linspace(-4, 4, 33), density=True, color="tab:blue", alpha=0.7, label="(estimate - truth) / std")
    x = np.linspace(-4, 4, 200)
    ax.plot(x, np.exp(-0.5 * x * x) / np.sqrt(2 * np.pi), "k-", label="standard normal")
    ax.set(xlabel="z", ylabel="density", title=f"Pooled z over {agg['trials']} trials")
    ax.legend(loc="upper right", fontsize=8)
    ax = fig.add_subplot(1, 2, 2)
    names = list(agg["parameters"])
    for k, level in enumerate(("1", "2", "3")):
        ax.plot(range(len(names)), [100 * agg["parameters"][n]["fractions"][level] for n in names], "o",
                label=f"<= {level} sigma")
        ax.axhline(100 * agg["pooled"]["expected"][level], color=f"C{k}", lw=0.8, ls="--")
    ax.set_xticks(range(len(names)), names)
    ax.set(ylabel="% of trials", title="Coverage per intrinsic (dashed: expected)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", dpi=90, metadata={"Software": None})


def summary_text(result: dict) -> str:
    from camsim.calibrate import coverage

    ratios = result["render_variance_over_shot_noise_mid_grey"]
    lines = [f"distortion model: {result['model']} (calibration.model {result['config_model']}, fixed for every "
             f"trial)", f"shared between trials: {result['shared']}"]
    if ratios:
        worst = max(ratios.values())
        lines.append(f"render variance / photon shot-noise variance at mid-grey: up to {100 * worst:.2g} %"
                     + ("" if result["rerender"] else " there, but far more at the board's edges: with the render "
                        "shared, expect spread ratios below 1 (re-render: leave out --shared-render)"))
    lines.append(coverage.format_table(result["aggregate"]))
    return "\n".join(lines)


def write(staging: Path, cfg, result: dict, text: str) -> None:
    """config.resolved.yaml, coverage.json (every trial and the aggregate), coverage.txt (``text``) and
    coverage.png into ``staging``."""
    (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, capture.variant_of(cfg)),
                                                   encoding="utf-8")
    (staging / "coverage.json").write_text(json_text(result), encoding="utf-8")
    (staging / "coverage.txt").write_text(text + "\n", encoding="utf-8")
    coverage_png(staging / "coverage.png", result)
