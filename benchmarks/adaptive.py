"""Adaptive sampling (``render.spp: auto``, camsim/adaptive.py) against uniform sampling, same machine, one run.

Main job: ``camsim run`` of the default scene, each run in a fresh process, one after the other:
  * baseline: the commit ``--baseline`` (default 4f4d3d9: 128 spp everywhere, the default the issue measured),
    exported with ``git archive`` (benchmarks/main_job.py);
  * adaptive: this checkout as shipped (spp: auto);
  * with ``--uniform``: this checkout with render.spp 128 (two passes of 64, multijitter: today's sampler).
in the order baseline, adaptive, [uniform,] adaptive, baseline (``--order``): a machine's speed drifts (the same kernel ran at
6.2 Mrays/s at noon and 4.4 an hour later on one machine), and the mirrored order cancels a steady drift from the
ratio of the mean times. For each run: wall and render time, camera rays drawn and Mrays/s (the baseline's rays
are views x pixels x spp), the corners' RMS distance from the truth's projection, the estimate's projection error
vs truth, warnings; then render-time ratios adaptive / baseline (and / uniform) of the mean times. Per region of the adaptive run's views (flat:
the 7 x 7 neighbourhood within 2 % of the view's white; edges: a 3 x 3 step over 30 %; dark: flat and below 10 %
of white), the samples per pixel (the pilot's share added) against the uniform 128, and the fraction of pixels
whose render variance met the budget.

Depth-of-field study in the lab scene (``--dof``): ``camsim study dof scenes/dof_lab.yaml`` with 144 spp uniform
(as shipped before spp: auto), then as shipped (spp: auto, the measured depth edges up to max_spp, the rest a
preview), wall and render time with the throughput, and the measured / predicted blur ratios of its depth edges
(depth_edges.csv, settings with c >= 2 px: range and median).

Cornell box (``--cornell``): scenes/cornell_box.yaml as shipped (spp: auto, path traced, max_spp 8192): the
fraction of pixels that met the budget and the samples drawn against uniform 8192 spp (8192 x pixels, the
count the uniform render would draw).

    python benchmarks/adaptive.py [--views 20] [--baseline 4f4d3d9] [--no-baseline] [--uniform] [--order ...]
                                  [--no-main] [--cornell] [--dof]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from main_job import ROOT, export  # noqa: E402

SCENE = "scenes/calibration_checkerboard.yaml"


def run(cmd, cwd, env) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"adaptive: {' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stderr[-2000:]}",
              file=sys.stderr)
        sys.exit(2)
    out = proc.stdout
    find = lambda pattern: (float(m.group(1)) if (m := re.search(pattern, out)) else float("nan"))
    return {"started": t0, "wall_s": wall, "render_s": find(r"time: render ([0-9.]+) s"),
            "rays": find(r"\(([0-9.e+]+) M camera rays\)") * 1e6,
            "corners_px": find(r"RMS distance of detected corners from the truth's projection: ([0-9.]+) px"),
            "projection_px": find(r"projection RMS estimate vs truth over the image \(same camera-frame ray\): "
                                  r"([0-9.]+) px"),
            "warnings": [ln for ln in proc.stderr.splitlines() if "warning" in ln],
            "summary": out}


def scene_with(path: Path, views: int, source: Path = ROOT, **render) -> Path:
    """The default scene of the checkout at ``source`` with ``views`` views and render keys set (None: removed)."""
    import yaml

    cfg = yaml.safe_load((source / SCENE).read_text())
    cfg["views"]["generate"]["count"] = views
    cfg["render"] = {**cfg["render"], **render}
    for k in [k for k, v in render.items() if v is None]:
        del cfg["render"][k]
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def regions(out: Path):
    """Per region (flat, edges, dark): (pixels, spp sum, pixels meeting the budget), over every view."""
    import OpenEXR
    from scipy import ndimage

    record = json.loads((out / "render" / "noise_budget.json").read_text())["adaptive_per_view"]
    totals = {name: np.zeros(3) for name in ("flat", "edges", "dark")}
    for view, rec in record.items():
        with OpenEXR.File(str(out / "render" / f"{view}.exr")) as f:
            film = sum(c.pixels.reshape(*c.pixels.shape[:2], -1).sum(axis=-1) for c in f.channels().values())
        with OpenEXR.File(str(out / "render" / f"{view}_samples.exr")) as f:
            spp, ratio = f.channels()["spp"].pixels, f.channels()["budget_ratio"].pixels
        white = np.percentile(film, 99)
        flat = ndimage.maximum_filter(film, 7) - ndimage.minimum_filter(film, 7) < 0.02 * white
        edges = ndimage.maximum_filter(film, 3) - ndimage.minimum_filter(film, 3) > 0.3 * white
        dark = flat & (film < 0.1 * white) & (film > 0)
        pilot = rec["pilot_samples"] / rec["pixels"]
        for name, mask in (("flat", flat & (film >= 0.1 * white)), ("edges", edges), ("dark", dark)):
            totals[name] += [mask.sum(), (spp[mask] + pilot).sum(), (ratio[mask] <= rec["alpha2"]).sum()]
    return totals


def dof_lab(tmp: Path, env, cli) -> dict:
    """{label: (wall s, blur ratios)} of the lab depth-of-field study, uniform as shipped and adaptive."""
    import csv

    import yaml

    cfg = yaml.safe_load((ROOT / "scenes" / "dof_lab.yaml").read_text())
    out = {}
    for label, render in (("uniform 144", {"spp": 144, "noise_budget": False}), ("adaptive", {})):
        path = tmp / f"dof_{label.split()[0]}.yaml"
        path.write_text(yaml.safe_dump({**cfg, "render": {**cfg["render"], **render}}, sort_keys=False))
        for name in ("lab",):  # the scene's files, relative to the config
            link = tmp / name
            if not link.exists():
                link.symlink_to(ROOT / "scenes" / name)
        t0 = time.perf_counter()
        proc = subprocess.run([*cli[:-1], "study", "dof", path, "--quiet", "--out", tmp / f"dof_{label[:3]}"],
                              cwd=ROOT, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"adaptive: the dof study ({label}) failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
            sys.exit(2)
        rows = list(csv.DictReader(open(tmp / f"dof_{label[:3]}" / "depth_edges.csv")))
        ratios = np.array([float(r["measured_over_predicted"]) for r in rows], dtype=float)
        summary = (tmp / f"dof_{label[:3]}" / "summary.txt").read_text()
        render = re.search(r"render [0-9.]+ s at [0-9.]+ Mrays/s \([^)]*\)", summary)
        spp = re.search(r"px, (.*?), diffraction", summary)
        out[label] = (time.perf_counter() - t0, ratios[np.isfinite(ratios)], render.group(0) if render else "?",
                      spp.group(1) if spp else "?")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", type=int, default=20, help="views of the default scene (20 as shipped)")
    ap.add_argument("--baseline", default="4f4d3d9")
    ap.add_argument("--no-baseline", action="store_true", help="skip the baseline commit's runs")
    ap.add_argument("--uniform", action="store_true", help="also this checkout at uniform 128 spp")
    ap.add_argument("--order", default="baseline,adaptive,adaptive,baseline",
                    help="the runs, mirrored so that a steady drift of the machine's speed cancels (e.g. "
                         "adaptive,baseline,adaptive)")
    ap.add_argument("--no-main", action="store_true", help="skip the main job's runs")
    ap.add_argument("--cornell", action="store_true", help="also the path-traced Cornell box")
    ap.add_argument("--dof", action="store_true", help="also the lab depth-of-field study")
    a = ap.parse_args()
    python, env = sys.executable, dict(os.environ, CAMSIM_NO_CACHE="1")
    cli = [python, "-P", "-m", "camsim.cli", "run"]
    with tempfile.TemporaryDirectory(prefix="camsim-adaptive-") as tmp:
        tmp = Path(tmp)
        runs, region, dof = {}, None, None
        if not a.no_main:
            order = [w for w in a.order.split(",") if not (a.no_baseline and w == "baseline")]
            if a.uniform:  # once, in the middle (12 min for 20 views)
                order.insert(len(order) // 2, "uniform")
            tree = None if a.no_baseline else export(a.baseline, tmp / "baseline")
            for k, which in enumerate(order):
                out = tmp / f"{which}{k}"
                if which == "baseline":
                    r = run([*cli, scene_with(tree / "scene.yaml", a.views, tree), "--quiet", "--out", out], tree,
                            {**env, "PYTHONPATH": str(tmp / "baseline" / "site")})
                    r["rays"] = a.views * 1280 * 960 * 128
                elif which == "uniform":
                    r = run([*cli, scene_with(tmp / "u.yaml", a.views, spp=128, max_spp=None, corner_max_spp=None),
                             "--quiet", "--out", out], ROOT, env)
                else:
                    r = run([*cli, scene_with(tmp / "a.yaml", a.views), "--quiet", "--out", out], ROOT, env)
                    region = region or regions(out)
                runs.setdefault(which, []).append(r)
        if a.dof:
            dof = dof_lab(tmp, env, cli)
        cornell = None
        if a.cornell:
            cornell = run([*cli, "scenes/cornell_box.yaml", "--quiet", "--out", tmp / "c"], ROOT, env)
            cornell["record"] = json.loads((tmp / "c" / "render" / "noise_budget.json").read_text())
    if runs:
        show_main(a, runs, region)
    if dof is not None:
        print(f"lab depth-of-field study ({os.cpu_count()} cores, one after the other):")
        for label, (t, r, render, spp) in dof.items():
            print(f"  {label:<12} wall {t:.0f} s ({t / dof['uniform 144'][0]:.3f}x), {render}; {spp}; blur ratios "
                  f"{r.min():.3f}-{r.max():.3f} (median {np.median(r):.3f}, {len(r)} measured)")
    if cornell is not None:
        show_cornell(cornell)


def show_main(a, runs, region):
    print(f"{SCENE}, {a.views} views of 1280x960, {os.cpu_count()} cores, one run after the other, in this order")
    print(f"{'':<18} {'wall s':>7} {'render s':>9} {'Mrays':>7} {'Mrays/s':>8} {'corners px':>11} "
          f"{'proj px':>8} warnings")
    rows = sorted(((k, label, r) for label, rs in runs.items() for k, r in enumerate(rs)),
                  key=lambda x: x[2]["started"])
    for k, label, r in rows:
        name = label if label == "uniform" else f"{label} {a.baseline}" if label == "baseline" else label
        print(f"{name + f' ({k + 1})':<18} {r['wall_s']:7.1f} {r['render_s']:9.1f} {r['rays'] / 1e6:7.0f} "
              f"{r['rays'] / r['render_s'] / 1e6:8.2f} {r['corners_px']:11.4f} {r['projection_px']:8.4f} "
              f"{len(r['warnings'])}")
    mean = {label: (np.mean([r["render_s"] for r in rs]), np.mean([r["rays"] for r in rs])) for label, rs in runs.items()}
    ad = mean["adaptive"]
    for label, (t, rays) in mean.items():
        if label != "adaptive":
            print(f"render time adaptive / {label} (means of their runs): {ad[0] / t:.3f} (rays {ad[1] / rays:.3f})")
    print("adaptive run, per region (all views): pixels, samples per pixel with the pilot's, x fewer than 128, "
          "budget met")
    for name, (n, spp, met) in region.items():
        if n:
            print(f"  {name:<6} {int(n):9d} px  {spp / n:7.1f} spp  {128 / (spp / n):5.2f}x  {100 * met / n:6.2f} %")
    for line in runs["adaptive"][0]["summary"].splitlines():
        if line.startswith(("adaptive sampling", "time:", "corner noise")) or "their cap" in line:
            print("  " + line)


def show_cornell(cornell):
    recs = cornell["record"]["adaptive_per_view"].values()
    pixels = sum(r["pixels"] for r in recs)
    drawn = sum(r["samples"] + r["pilot_samples"] for r in recs)
    met = sum(r["fraction_met"] * r["pixels"] for r in recs) / pixels
    print(f"Cornell box: budget met in {100 * met:.2f} % of pixels with {drawn / (8192 * pixels):.3f}x the "
          f"samples of uniform 8192 spp ({drawn / pixels:.0f} per pixel); render {cornell['render_s']:.1f} s at "
          f"{cornell['rays'] / cornell['render_s'] / 1e6:.2f} Mrays/s")


if __name__ == "__main__":
    main()
