"""Byte-identity of everything camsim writes: every shipped scene run small, the SHA-256 of every output file.

    python benchmarks/output_hashes.py record HASHES.json [--python PY] [--only NAME ...] [--keep DIR]
    python benchmarks/output_hashes.py compare A.json B.json

``record`` makes a small version of each config in scenes/ (and of the shipped sweep), runs it with the command a
user would (``camsim run``; ``camsim study dof|exposure|dolly`` for a study; ``camsim calibrate radiometric`` for
the flat field, ``camsim calibrate colour`` on the ColorChecker run, ``camsim calibrate coverage`` (2 trials, one
render) on the checkerboard's config, and ``camsim calibrate``, ``undistort`` and ``measure`` on the distorted run's
images and cameras; ``camsim sweep``), all serially and without the render cache, in one folder whatever the
checkout (``$TMPDIR/camsim-output-hashes``: outputs that name a file agree), and writes {job: {relative path:
SHA-256}}. ``--python`` runs the commands with another checkout's interpreter (its editable install), so the same
jobs give the hashes of that checkout: a refactoring that must not change a byte records both and compares them.
``compare`` prints each job's files that differ, are new or are missing, and exits 1 if any.

Small: the image at a quarter of its width (at least 64 px; pixels 4x larger, exposure 16x shorter: the same
field of view and electrons per pixel), at most 3 generated views, spp 8 (spp: auto capped at its 32-spp pilot),
a study's lists cut to 2 entries and a dolly zoom to 3 frames, the sweep to 2 cells (spp: auto capped at 36
where the scene's sampler needs one pass of 36). Files that hold wall times
(a study's summary.txt and the report.html that lists its size, a sweep's timings.csv) are left out.
"""
from __future__ import annotations

import argparse
import copy
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
TIMED = {"summary.txt", "report.html", "timings.csv"}


def _fewest_pass(cfg: dict) -> int:
    """spp: auto's fewest samples per pixel for this config (camsim.config's render_pass_counts)."""
    from camsim import config

    trial = copy.deepcopy(cfg)
    trial["render"]["max_spp"] = 4096
    try:
        return config.parse(trial).render_pass_counts()[0]
    except config.ConfigError:   # another problem: the run reports it
        return 0


def small(cfg: dict) -> dict:
    """A shipped config at the small size of the module docstring."""
    cfg = copy.deepcopy(cfg)
    cam = cfg.setdefault("camera", {})
    w, h = cam.get("resolution", [1280, 960])
    f = max(1, min(4, w // 64, h // 48))
    cam["resolution"] = [w // f, h // f]
    pitch = cam.get("pixel_pitch_um", 3.75)
    cam["pixel_pitch_um"] = [p * f for p in pitch] if isinstance(pitch, list) else pitch * f
    sensor = cfg.setdefault("sensor", {})
    if "exposure_time_s" in sensor:
        sensor["exposure_time_s"] = sensor["exposure_time_s"] / f ** 2
    gen = (cfg.get("views") or {}).get("generate")
    if gen:
        gen["count"] = min(gen.get("count", 20), 3)
    render = cfg.setdefault("render", {})
    if render.get("spp") == "auto":   # capped at its pilot: 32, or one pass of the fewest the sampler allows here
        render["max_spp"] = max(32, _fewest_pass(cfg))
    else:
        render["spp"] = 8 if render.get("noise_budget", True) else 4
    for cube in [render.get("spectral_cube")] if render.get("spectral_cube") else []:
        cube["spp"] = 4
    study = cfg.get("study")
    if study:
        if "exposure_times_s" in study:
            study["exposure_times_s"] = [t / f ** 2 for t in study["exposure_times_s"]]
        for key, value in study.items():
            if isinstance(value, list) and len(value) > 2 and all(isinstance(v, (int, float)) for v in value):
                study[key] = value[:2]
        if "frames" in study:
            study["frames"] = 3
    return cfg


def jobs(work: Path) -> list[tuple[str, list[str], Path]]:
    """(name, camsim arguments, output folder) of every shipped scene, its small config written into ``work``."""
    out = []
    for path in sorted((ROOT / "scenes").glob("*.yaml")):
        cfg = yaml.safe_load(path.read_text())
        scene = cfg.get("scene") or {}
        if scene.get("file"):  # the scene's folder copied into work: every checkout names the same path
            source = (path.parent / scene["file"]).resolve()
            folder = work / "scenes" / source.parent.relative_to(ROOT / "scenes")
            if not folder.exists():
                shutil.copytree(source.parent, folder)
            scene["file"] = str(folder / source.name)
        config = work / path.name
        config.write_text(yaml.safe_dump(small(cfg), sort_keys=False))
        name = path.stem
        if cfg.get("study") is not None:
            kind = "dof" if "f_numbers" in cfg["study"] and "focus_distances_m" in cfg["study"] else \
                "exposure" if "exposure_times_s" in cfg["study"] else "dolly"
            out.append((name, ["study", kind, str(config), "--serial", "--quiet"], work / "out" / name))
            continue
        out.append((name, ["run", str(config), "--quiet"], work / "out" / name))
        if name == "flat_field":
            out.append((f"{name}.radiometric", ["calibrate", "radiometric", str(config)],
                        work / "out" / f"{name}.radiometric"))
        if name == "colorchecker":
            out.append((f"{name}.colour", ["calibrate", "colour", str(work / "out" / name)],
                        work / "out" / f"{name}.colour"))
        if name == "calibration_checkerboard":
            out.append((f"{name}.coverage", ["calibrate", "coverage", str(config), "--trials", "2",
                                             "--shared-render", "--quiet"], work / "out" / f"{name}.coverage"))
        if name == "calibration_distorted":  # the commands that take a run's files
            run = work / "out" / name
            gray = [str(run / "images" / "gray" / f"view_{k:03d}.png") for k in range(3)]
            out.append((f"{name}.calibrate", ["calibrate", "geometric", *gray, "--board", "9x6", "--square-mm", "25",
                                              "--truth", str(run / "truth" / "camera.json"), "--plots"],
                        work / "out" / f"{name}.calibrate"))
            out.append((f"{name}.undistort", ["undistort", str(run / "images" / "view_000.png"), "--camera",
                                              str(run / "calibration" / "camera.json"), "--quiet"],
                        work / "out" / f"{name}.undistort"))
            measured = work / "out" / f"{name}.measure"
            out.append((f"{name}.measure", ["measure", "--camera", str(run / "truth" / "camera.json"), "--view",
                                            "view_000", "--pixels", "100.5,80", "200,150.25", "300,200",
                                            "--json", str(measured / "points.json"), "--csv",
                                            str(measured / "points.csv")], measured))
    for path in sorted((ROOT / "scenes" / "sweeps").glob("*.yaml")):
        sweep = yaml.safe_load(path.read_text())
        base = yaml.safe_load((path.parent / sweep["base"]).read_text())
        sweep["base"] = small(base)
        sweep["set"] = {k: v for k, v in (sweep.get("set") or {}).items() if not k.startswith("camera.")}
        axes = list(sweep["axes"])
        sweep["axes"] = {axes[0]: _values(sweep["axes"][axes[0]])[:2]}
        sweep.pop("plot", None)
        config = work / "sweeps" / path.name
        config.parent.mkdir(exist_ok=True)
        config.write_text(yaml.safe_dump(sweep, sort_keys=False))
        out.append((f"sweep.{path.stem}", ["sweep", str(config), "--serial", "--quiet"],
                    work / "out" / f"sweep.{path.stem}"))
    return out


def _values(spec):
    return list(range(*spec["range"])) if isinstance(spec, dict) else list(spec)


def digests(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in TIMED}


WORK = Path(tempfile.gettempdir()) / "camsim-output-hashes"  # one path for every checkout: outputs that name a
MARK = ".camsim-output-hashes"                              # file (sweep.json's source) then agree


def record(path: Path, python: str, only, keep: Path | None) -> int:
    work = keep or WORK
    if work.exists():
        if not (work / MARK).is_file():
            print(f"output_hashes: {work} exists and is not this script's folder; move it away", file=sys.stderr)
            return 2
        shutil.rmtree(work)
    (work / "out").mkdir(parents=True)
    (work / MARK).write_text("")
    result, failed = {}, []
    try:
        for name, argv, out in jobs(work):
            if only and name.split(".")[0] not in only and name not in only:
                continue
            cache = ["--no-cache"] if argv[0] in ("run", "study", "sweep") else []  # the others render uncached
            if argv[0] == "measure":  # it writes the files its arguments name
                out.mkdir(parents=True)
            cmd = [python, "-m", "camsim.cli", *argv, *cache, *([] if argv[0] == "measure" else ["--out", str(out)])]
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=work,
                                  env={**__import__("os").environ, "CAMSIM_NO_CACHE": "1"})
            print(f"{name}: exit {proc.returncode}", file=sys.stderr)
            if proc.returncode != 0:
                failed.append(f"{name}: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else '?'}")
            result[name] = {"exit": proc.returncode, "files": digests(out) if out.is_dir() else {}}
        path.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    finally:
        if keep is None:
            shutil.rmtree(work, ignore_errors=True)
    for line in failed:
        print(f"failed: {line}", file=sys.stderr)
    return 1 if failed else 0


def compare(a: Path, b: Path) -> int:
    first, second = json.loads(a.read_text()), json.loads(b.read_text())
    differ = 0
    for job in sorted(set(first) | set(second)):
        x, y = first.get(job), second.get(job)
        if x is None or y is None:
            print(f"{job}: only in {a if y is None else b}")
            differ += 1
            continue
        lines = [f"  exit {x['exit']} -> {y['exit']}"] if x["exit"] != y["exit"] else []
        for f in sorted(set(x["files"]) | set(y["files"])):
            if x["files"].get(f) != y["files"].get(f):
                lines.append(f"  {f}: " + ("new" if f not in x["files"] else "missing" if f not in y["files"]
                                          else "differs"))
        if lines:
            differ += 1
            print(f"{job}: {len(lines)} differences\n" + "\n".join(lines))
    total = len(set(first) | set(second))
    print(f"{total - differ} of {total} jobs byte-identical")
    return 1 if differ else 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="what", required=True)
    r = sub.add_parser("record")
    r.add_argument("hashes", type=Path)
    r.add_argument("--python", default=sys.executable, help="the interpreter whose camsim runs the jobs")
    r.add_argument("--only", nargs="+", help="jobs to run (scene names)")
    r.add_argument("--keep", type=Path, help="run in this folder and keep it (default: WORK, removed after)")
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = p.parse_args(argv)
    if args.what == "record":
        return record(args.hashes, args.python, args.only, args.keep)
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
