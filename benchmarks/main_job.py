"""The main job (``camsim run`` of the default scene) stage by stage, against a baseline commit in the same run.

Runs, each in a fresh process from a temporary output folder, one after the other on the same machine:
  * baseline: ``camsim run`` of the commit ``--baseline`` (default ee8f2aa, the code before the speed work),
    exported with ``git archive`` and imported from a temporary folder (nothing in the checkout changes);
  * camsim: ``camsim run`` of this checkout;
  * render only: this checkout's renders of the same views, nothing else (what the run's render would cost
    alone: the run's own render time includes the sensor stage's worker threads competing for the cores).
Prints each run's wall time, peak memory (the process's maximum resident set) and stages (from its summary line)
with each stage's share of the render time, the baseline / camsim ratio, and the render-only time as a share of
camsim's wall time.

    python benchmarks/main_job.py [--scene scenes/calibration_checkerboard.yaml] [--baseline ee8f2aa]
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("optics", "renderer", "sensor", "calibrate")  # camsim.<name> lives in <name>/ (pyproject package-dir)
RENDER_ONLY = """
import sys, time
from camsim import assemble, capture, seeds
from camsim import config as cfgmod
cfg = cfgmod.load(sys.argv[1])
asm = assemble.assemble(cfg)
t0 = time.perf_counter()
camera = capture.Camera.create(asm)
for i, view in enumerate(asm.views):
    camera.capture(asm.lens, view.R, view.t, seeds.render_seed(cfg.seed, i), label=view.name)
print(f"time: render {time.perf_counter() - t0:.1f} s")
"""


def fail(message: str):
    print(f"main_job: {message}", file=sys.stderr)
    sys.exit(2)


def export(rev: str, into: Path) -> Path:
    """``rev``'s tree under ``into``/tree and an import root ``into``/site whose ``camsim`` package is it."""
    tree, site = into / "tree", into / "site" / "camsim"
    tree.mkdir(parents=True)
    proc = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True)
    if proc.returncode != 0:
        fail(f"--baseline {rev}: {proc.stderr.decode(errors='replace').strip().splitlines()[-1]}")
    archive = proc.stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    site.mkdir(parents=True)
    for entry in (tree / "camsim").iterdir():
        (site / entry.name).symlink_to(entry)
    for name in PACKAGES:
        (site / name).symlink_to(tree / name)
    return tree


def timed(cmd, cwd, env) -> tuple[float, float, dict]:
    """(wall seconds, peak RSS in MiB, {stage: seconds} from the 'time:' line) of one command."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=err, text=True)
        _, status, usage = os.wait4(proc.pid, 0)  # this child's own rusage: its peak memory
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        stdout, stderr = out.read(), err.read()
    if proc.returncode != 0:
        fail(f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{stderr[-2000:]}")
    line = next((ln for ln in stdout.splitlines() if ln.startswith("time:")), "")
    stages = {m[0]: float(m[1]) for m in re.findall(r"(\w+) ([0-9.]+) s", line)}
    return wall, usage.ru_maxrss / 1024, stages


def show(label, wall, peak_mib, stages):
    render = stages.get("render")
    parts = [f"{k} {v:.1f} s" + (f" ({v / render:.2f}x render)" if render and k != "render" else "")
             for k, v in stages.items()]
    print(f"{label:<16} wall {wall:6.1f} s, peak {peak_mib:6.0f} MiB | " + ", ".join(parts))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="scenes/calibration_checkerboard.yaml")
    ap.add_argument("--baseline", default="ee8f2aa")
    a = ap.parse_args()
    python = sys.executable
    with tempfile.TemporaryDirectory(prefix="camsim-main-job-") as tmp:
        tmp = Path(tmp)
        base_tree = export(a.baseline, tmp / "baseline")
        env = dict(os.environ)
        base_env = {**env, "PYTHONPATH": str(tmp / "baseline" / "site")}
        cli = [python, "-P", "-m", "camsim.cli", "run", a.scene, "--quiet", "--out"]  # -P: not the cwd's camsim
        runs = {f"baseline {a.baseline}": timed([*cli, tmp / "b"], base_tree, base_env),
                "camsim": timed([*cli, tmp / "c"], ROOT, env),
                "render only": timed([python, "-c", RENDER_ONLY, a.scene], ROOT, env)}
    print(f"{a.scene}, {os.cpu_count()} cores; stages from each run's summary "
          f"(camsim's sensor stage runs on worker threads while the next view renders)")
    for label, run in runs.items():
        show(label, *run)
    (base_wall, _, _), (wall, _, _), (_, _, render_only) = runs.values()
    print(f"wall time baseline / camsim: {base_wall / wall:.2f}x; render alone {render_only['render']:.1f} s = "
          f"{100 * render_only['render'] / wall:.0f} % of camsim's wall time")


if __name__ == "__main__":
    main()
