"""Output folders: ``--out`` replaces only an earlier camsim output, never destroys a user's files, never leaves a
moment without a result, keeps the earlier one when the new run fails, and nothing is written outside it."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from camsim import cache, outdir
from conftest import ROOT, refused, snapshot, tiny_config, write_config


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working folder (the current directory) with the tiny config in its own folder."""
    (tmp_path / "cfg").mkdir()
    write_config(tmp_path / "cfg" / "scene.yaml", tiny_config())
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run(out, *extra):
    from camsim.cli import main

    return main(["run", "cfg/scene.yaml", "--out", str(out), "--quiet", *extra])


def test_new_folder_and_missing_parents_are_created(work, capsys):
    assert run("runs/a/b") == 0
    out = work / "runs" / "a" / "b"
    assert (out / "status.json").is_file() and json.loads((out / "status.json").read_text()) == {"status": "ok"}
    manifest = json.loads((out / outdir.MANIFEST).read_text())
    assert manifest["command"] == "run"
    assert sorted(manifest["files"]) == sorted(p.relative_to(out).as_posix() for p in out.rglob("*")
                                               if p.is_file() and p.name != outdir.MANIFEST)
    assert [p.name for p in (work / "runs" / "a").iterdir()] == ["b"]  # no staging folder left beside it


def test_empty_folder_is_used(work):
    (work / "empty").mkdir()
    assert run("empty") == 0 and (work / "empty" / "images" / "v.png").is_file()


def test_earlier_run_is_replaced_whole(work, capsys):
    assert run("out") == 0
    stale = work / "out" / "images" / "old_view.png"
    (work / "out" / "images" / "v.png").rename(stale)  # a file of the earlier run only ...
    manifest = json.loads((work / "out" / outdir.MANIFEST).read_text())
    manifest["files"] = [f.replace("images/v.png", "images/old_view.png") for f in manifest["files"]]
    (work / "out" / outdir.MANIFEST).write_text(json.dumps(manifest))  # ... that its manifest lists
    assert run("out", "--seed", "9") == 0
    assert not stale.exists() and (work / "out" / "images" / "v.png").is_file()
    assert "seed: 9" in (work / "out" / "config.resolved.yaml").read_text()
    assert sorted(p.name for p in work.iterdir()) == ["cfg", "out"]


def test_replacing_exchanges_the_two_folders_atomically(work, monkeypatch):
    """The earlier run stays at --out until the new one takes its place in one exchange (renameat2)."""
    assert run("out") == 0
    seen = []
    exchange = outdir._exchange

    def watch(a, b):
        seen.append((Path(a).name, (Path(b) / outdir.MANIFEST).is_file(), (Path(a) / outdir.MANIFEST).is_file()))
        return exchange(a, b)

    monkeypatch.setattr(outdir, "_exchange", watch)
    assert run("out", "--seed", "4") == 0
    assert len(seen) == 1 and seen[0][0].startswith(".out.camsim-staging-") and seen[0][1:] == (True, True)
    assert "seed: 4" in (work / "out" / "config.resolved.yaml").read_text()


@pytest.mark.parametrize("name, make, expected", [
    ("user folder", lambda p: (p.mkdir(), (p / "thesis.tex").write_text("years of work")),
     "is a folder that is not a camsim output and not empty"),
    ("file", lambda p: p.write_text("precious"), "is a file, not a folder"),
    ("symlink", lambda p: (p.parent.joinpath("real").mkdir(), p.symlink_to(p.parent / "real")),
     "is a symbolic link"),
    ("fifo", lambda p: os.mkfifo(p), "is a file, not a folder"),
])
def test_what_is_not_a_camsim_output_is_refused(work, capsys, name, make, expected):
    make(work / "out")
    before = snapshot(work)
    refused(["run", "cfg/scene.yaml", "--out", "out", "--quiet"], capsys, expected)
    assert snapshot(work) == before


def test_earlier_run_with_a_users_file_is_refused(work, capsys):
    assert run("out") == 0
    (work / "out" / "notes.txt").write_text("my notes")
    (work / "out" / "images" / "marked.png").write_bytes(b"x")
    before = snapshot(work)
    line = refused(["run", "cfg/scene.yaml", "--out", "out"], capsys, "holds files camsim did not write")
    assert "images/marked.png" in line and "notes.txt" in line
    assert snapshot(work) == before


@pytest.mark.parametrize("out, expected", [
    ("", "argument --out: must name a folder or file; got an empty name"),
    ("   ", "argument --out: must name a folder or file"),
    (".", "is the current folder or one above it"),
    ("./", "is the current folder or one above it"),
    ("x/..", "is the current folder or one above it"),
    ("..", "is the current folder or one above it"),
    ("/", "is the current folder or one above it"),
    ("cfg", "holds the input"),
    ("cfg/..", "is the current folder or one above it"),
])
def test_out_at_or_above_the_current_or_config_folder(work, capsys, out, expected):
    before = snapshot(work)
    refused(["run", "cfg/scene.yaml", "--out", out, "--quiet"], capsys, expected)
    assert snapshot(work) == before


def test_out_above_the_config_elsewhere(tmp_path, capsys, monkeypatch):
    (tmp_path / "elsewhere" / "deep").mkdir(parents=True)
    cfg = write_config(tmp_path / "elsewhere" / "deep" / "scene.yaml", tiny_config())
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    refused(["run", cfg, "--out", tmp_path / "elsewhere"], capsys, "holds the input")
    assert cfg.is_file()


def test_a_failing_run_keeps_the_earlier_output(work, capsys, monkeypatch):
    assert run("out") == 0
    before = snapshot(work)
    from camsim import runner as run_module

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "_write_view", boom)
    refused(["run", "cfg/scene.yaml", "--out", "out", "--quiet"], capsys,
            "interrupted by SIGINT; nothing was written (an earlier output at --out is kept as it was)", status=130)
    after = snapshot(work)
    journal = ".out.camsim-resume"  # the renders it made, kept for --resume (tests/camsim/test_resume.py)
    assert journal in after
    assert {k: v for k, v in after.items() if k.split("/")[0] != journal} == before  # the earlier run whole, no staging


def test_a_failing_run_removes_the_parents_it_created(work, capsys, monkeypatch):
    from camsim import runner as run_module

    monkeypatch.setattr(run_module, "_write_view", lambda *a, **k: 1 / 0)
    refused(["run", "cfg/scene.yaml", "--out", "new/deeper/out", "--quiet"], capsys, "internal error "
            "(ZeroDivisionError", status=1)
    # What it had rendered is kept for --resume (tests/camsim/test_resume.py) in its journal beside --out, and
    # with it the parents it needs; nothing else.
    assert sorted(p.name for p in work.iterdir()) == ["cfg", "new"]
    assert sorted(p.relative_to(work).as_posix() for p in (work / "new").rglob("*") if cache.SUBDIR not in p.parts) == [
        "new/deeper", "new/deeper/.out.camsim-resume", "new/deeper/.out.camsim-resume/journal.json"]


def test_calibration_that_fails_after_rendering_keeps_the_images(work, capsys):
    """An overexposed board renders, then no corner is found: the images stay, status.json says why, exit 1."""
    from conftest import small_calibration_config

    cfg = small_calibration_config(**{"sensor.exposure_time_s": 3.0, "views.generate.count": 3,
                                      "camera.resolution": [160, 120], "camera.pixel_pitch_um": 30.0,
                                      "render.spp": 2})
    write_config(work / "cfg" / "over.yaml", cfg)
    from camsim.cli import main

    assert main(["run", "cfg/over.yaml", "--out", "over", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    errors = [e for e in err if e.startswith("camsim: error:")]
    assert len(errors) == 1 and "calibration failed: a board was found in 0 of 3 views" in errors[0]
    assert "what was done is kept in over/ (status.json)" in errors[0]
    status = json.loads((work / "over" / "status.json").read_text())
    assert status["status"] == "failed" and status["stage"] == "calibration"
    assert len(list((work / "over" / "images").glob("view_*.png"))) == 3
    assert run("over") == 0  # a failed run is a camsim output too: the next run may replace it


def test_stale_staging_of_a_killed_run_is_removed(work, capsys):
    dead = 2 ** 22 + 12345  # beyond the default pid_max: no such process
    stale = work / f".out.camsim-staging-{dead}-1-0123abcd"
    (stale / "render").mkdir(parents=True)
    (stale / "render" / "big.exr").write_bytes(b"\0" * 100_000)
    mine = work / f".out.camsim-staging-{os.getpid()}-{outdir._start_ticks(os.getpid())}-89abcdef"
    mine.mkdir()
    lookalike = work / ".out.camsim-staging-notmine"
    lookalike.mkdir()
    assert run("out") == 0
    assert "camsim: removed 1 staging folder of killed runs in . (0.1 MB)" in capsys.readouterr().err
    assert not stale.exists() and mine.exists() and lookalike.exists()


def test_measure_outputs_replace_only_their_own(tmp_path, capsys, monkeypatch):
    import numpy as np

    from camsim.calibrate.camera_model import CameraModel, View
    from camsim.cli import main

    monkeypatch.chdir(tmp_path)
    CameraModel((640, 480), [[500, 0, 320], [0, 500, 240], [0, 0, 1]], np.zeros(5),
                [View("v", np.diag([1.0, -1.0, -1.0]), [0, 0, 2])]).write_json(tmp_path / "camera.json")
    args = ["measure", "--camera", "camera.json", "--pixels", "320,240", "300,200"]
    assert main(args + ["--json", "m.json", "--csv", "m.csv"]) == 0
    assert main(args + ["--json", "m.json", "--csv", "m.csv"]) == 0  # its own earlier output: replaced
    (tmp_path / "mine.json").write_text('{"precious": true}')
    capsys.readouterr()
    refused(args + ["--json", "mine.json"], capsys, "mine.json exists and was not written by this camsim command")
    assert (tmp_path / "mine.json").read_text() == '{"precious": true}'
    refused(args + ["--json", "camera.json"], capsys, "camera.json exists and was not written")
    (tmp_path / "folder").mkdir()
    refused(args + ["--csv", "folder"], capsys, "folder is not a plain file")
    refused(args + ["--json", ""], capsys, "argument --json: must name a folder or file")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


AUDIT = r"""
import os, sys, json
from pathlib import Path
written = []
def hook(event, args):
    if event == "open" and args[0] is not None and not isinstance(args[0], int):
        mode = args[1] or "r"
        if isinstance(mode, str) and any(c in mode for c in "wax+"):
            written.append(os.path.abspath(args[0]))
        elif isinstance(args[2], int) and args[2] & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            written.append(os.path.abspath(args[0]))
    elif event in ("os.rename", "os.replace"):
        written.append(os.path.abspath(args[1]))
    elif event in ("os.mkdir", "os.remove", "os.rmdir", "shutil.rmtree"):
        written.append(os.path.abspath(args[0]))
sys.addaudithook(hook)
from camsim.cli import main
code = main(sys.argv[1:])
Path(os.environ["AUDIT_LOG"]).write_text(json.dumps(written))
sys.exit(code)
"""


def test_every_path_a_run_writes_lies_under_out(tmp_path):
    """The run (in a process of its own, its Python-level writes audited, and the whole tree compared before and
    after) touches nothing outside --out but its own staging folder beside it; caches of Dr.Jit and matplotlib
    go to the home folder, which is a separate, throwaway folder here."""
    home = tmp_path / "home"
    home.mkdir()
    (tmp_path / "cfg").mkdir()
    cfg = tiny_config(**{"render.spectral_cube": {"bands": 2, "range_nm": [450, 650], "spp": 1}})
    cfg["views"]["poses"].append({"name": "w", "position_m": [0.01, 0, 0], "look_at_m": [0, 0, 1]})
    write_config(tmp_path / "cfg" / "scene.yaml", cfg)
    out = tmp_path / "results" / "out"
    before = snapshot(tmp_path)
    env = {**os.environ, "HOME": str(home), "MPLCONFIGDIR": str(home / "mpl"), "AUDIT_LOG": str(home / "log")}
    proc = subprocess.run([sys.executable, "-c", AUDIT, "run", str(tmp_path / "cfg" / "scene.yaml"), "--out",
                           str(out), "--quiet"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    written = json.loads((home / "log").read_text())
    assert written, "the audit saw the run's writes"
    staging = str(out.parent / f".{out.name}.camsim-")
    outside = [p for p in written if not (p == str(out) or p.startswith(str(out) + os.sep) or p.startswith(staging)
                                          or p.startswith(str(home)) or p == str(out.parent))]
    assert not outside, outside
    after = snapshot(tmp_path)
    changed = {p for p in set(before) | set(after) if before.get(p) != after.get(p)}
    allowed = {"results", "results/out", "home"}
    assert all(p in allowed or p.startswith(("results/out/", "home/")) for p in changed), sorted(changed)
    assert (out / "render" / "w_spectral.exr").is_file()


def test_outdir_rules_in_every_command(tmp_path, capsys, monkeypatch):
    """The same refusals, before any work, in every command that writes a folder."""
    import cv2
    import numpy as np

    from camsim.calibrate.camera_model import CameraModel

    monkeypatch.chdir(tmp_path)
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "keep.txt").write_text("keep")
    (tmp_path / "file.txt").write_text("keep")
    scenes = ROOT / "scenes"
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((48, 64), np.uint8))
    cv2.imwrite(str(tmp_path / "b.png"), np.full((48, 64), 9, np.uint8))
    CameraModel((64, 48), [[50, 0, 32], [0, 50, 24], [0, 0, 1]], np.zeros(5)).write_json(tmp_path / "cam.json")
    commands = [["run", scenes / "flat_field.yaml"], ["calibrate", "radiometric", scenes / "flat_field.yaml"],
                ["study", "dof", scenes / "dof_study.yaml"], ["study", "exposure", scenes / "exposure_study.yaml"],
                ["study", "dolly", scenes / "dolly_zoom.yaml"], ["calibrate", "a.png", "b.png"],
                ["undistort", "a.png", "--camera", "cam.json"]]
    before = snapshot(tmp_path)
    for argv in commands:
        refused(argv + ["--out", "user"], capsys, "is a folder that is not a camsim output and not empty")
        refused(argv + ["--out", "."], capsys, "is the current folder or one above it")
        refused(argv + ["--out", "file.txt"], capsys, "is a file, not a folder")
        refused(argv + ["--out", ""], capsys, "argument --out: must name a folder or file")
    assert snapshot(tmp_path) == before


def _journal_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def test_the_disk_estimate_counts_the_resume_journal(work, capsys, monkeypatch):
    """Outputs that fit, with the renders the journal keeps beside them that do not: refused before rendering,
    naming both (the journal once filled the disk after the render, with an unnamed 'No space left on device')."""
    import shutil

    from camsim import config, limits

    cfg = config.load(work / "cfg" / "scene.yaml")
    outputs, kept = limits.disk_needed(cfg, 3, 1), limits.journal_needed(cfg, 3, 1)
    usage = shutil.disk_usage(work)
    monkeypatch.setattr(limits.shutil, "disk_usage", lambda p: usage._replace(free=outputs + kept // 2))
    before = snapshot(work)
    refused(["run", "cfg/scene.yaml", "--out", "out", "--quiet"], capsys,
            f"camera.resolution: 1 view of 32 x 24 px write up to {limits._gib(outputs)} and keep "
            f"{limits._gib(kept)} of renders for --resume beside them until they are in place")
    assert snapshot(work) == before


@pytest.mark.parametrize("full", [OSError(28, os.strerror(28), "render/v.exr"),
                                  RuntimeError('Failed to write pixel data to image file "render/v.exr". '
                                               f'{os.strerror(28)}.')],
                         ids=["OSError", "OpenEXR's RuntimeError"])
def test_a_disk_that_fills_during_the_run_is_one_line(work, capsys, monkeypatch, full):
    """The file system fills up while the outputs are written: one line naming the folder, exit 2, nothing
    half-written at --out, and the renders kept for --resume (named), which the journal estimate bounds."""
    from camsim import config, limits
    from camsim import runner as run_module

    def no_space(*a, **k):
        raise full

    monkeypatch.setattr(run_module, "_write_view", no_space)
    line = refused(["run", "cfg/scene.yaml", "--out", "out", "--quiet"], capsys,
                   f".: the file system is full ({os.strerror(28)}; ")
    assert "while writing the outputs of --out out, which were removed again; free some space and run the " \
           "command again; 2 renders kept in .out.camsim-resume/: the same command with --resume continues" in line
    assert sorted(p.name for p in work.iterdir()) == [".out.camsim-resume", "cfg"]
    cfg = config.load(work / "cfg" / "scene.yaml")
    kept, bound = _journal_bytes(work / ".out.camsim-resume"), limits.journal_needed(cfg, 3, 1)
    assert kept <= bound <= kept + 2 * limits.ENTRY_HEADER_BYTES, (kept, bound)  # two film passes, two headers


def test_a_full_disk_while_a_cell_enters_the_journal_leaves_no_part_of_it(tmp_path, monkeypatch):
    from pathlib import Path as PathType

    from camsim import engine

    session = engine.Session(tmp_path / "journal", None, None, "sweep")
    session.cells_dir.mkdir(parents=True)
    write_bytes, calls = PathType.write_bytes, []

    def second_write_fails(self, data):
        calls.append(self)
        if len(calls) == 2:
            raise OSError(28, os.strerror(28), str(self))
        return write_bytes(self, data)

    monkeypatch.setattr(PathType, "write_bytes", second_write_fails)
    with pytest.raises(outdir.OutError, match=r"journal/cells: the file system is full .* while writing the files "
                                              r"of cell_0000 into the resume journal, which were removed again"):
        session._write_cell("cell_0000", {"a.json": b"{}", "images/b.png": b"x"})
    assert list(session.cells_dir.iterdir()) == []
