"""The studies run on the sweep's execution engine (camsim.engine): their cells run serially or on Dask with the
same bytes, renders come from the render cache, and a study killed with SIGKILL resumes with --resume, running
only the cells it had not finished, to the outputs of an uninterrupted study."""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from camsim import resume
from conftest import write_config

ROOT = Path(__file__).resolve().parents[2]
TIMED = {"summary.txt"}  # the wall time; report.html lists its size


def _files(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name not in TIMED:
            data = p.read_bytes()
            if p.name == "report.html":  # its file table gives summary.txt's size, which the wall time changes
                data = re.sub(rb"summary\.txt</a></td><td>[^<]*</td><td class='n'>\d+", b"summary.txt", data)
            out[p.relative_to(folder).as_posix()] = data
    return out


def _dolly(path: Path, frames: int = 6, spp: int = 4, seed: int = 0) -> Path:
    cfg = yaml.safe_load((ROOT / "scenes" / "dolly_zoom.yaml").read_text())
    cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [96, 72], 50.0
    cfg["render"]["spp"], cfg["study"]["frames"], cfg["seed"] = spp, frames, seed
    return write_config(path, cfg)


def _camsim(*args) -> list[str]:
    return [sys.executable, "-m", "camsim.cli", *map(str, args)]


def _ok(argv, cwd) -> subprocess.CompletedProcess:
    proc = subprocess.run(_camsim(*argv), cwd=cwd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_a_study_from_the_render_cache_gives_the_same_bytes(tmp_path, capsys):
    from camsim.cli import main

    config = _dolly(tmp_path / "d.yaml", frames=3)
    store = tmp_path / "cache"
    argv = ["study", "dolly", str(config), "--serial", "--quiet"]
    assert main([*argv, "--no-cache", "--out", str(tmp_path / "plain")]) == 0
    assert "renders: 3 made, 0 from the render cache" in capsys.readouterr().out
    assert main([*argv, "--cache", str(store), "--out", str(tmp_path / "cold")]) == 0
    assert "renders: 3 made, 0 from the render cache" in capsys.readouterr().out
    assert main([*argv, "--cache", str(store), "--out", str(tmp_path / "warm")]) == 0
    assert "renders: 0 made, 3 from the render cache" in capsys.readouterr().out
    plain = _files(tmp_path / "plain")
    assert len(plain) > 5 and _files(tmp_path / "cold") == plain == _files(tmp_path / "warm")


def _kill_after(config: Path, out: Path, cells: int, cwd: Path) -> int:
    """Start the study and SIGKILL it once its journal holds ``cells`` finished cells; how many it holds."""
    proc = subprocess.Popen(_camsim("study", "dolly", config, "--serial", "--quiet", "--no-cache", "--out", out),
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    records = resume.journal_dir(out) / "timings"
    deadline = time.monotonic() + 120
    while not records.is_dir() or len(list(records.glob("*.json"))) < cells:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the study finished no cell"
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert not out.exists()
    return len(list(records.glob("*.json")))


def test_sigkill_mid_study_then_resume_runs_only_the_missing_cells(tmp_path):
    config = _dolly(tmp_path / "d.yaml", frames=8, spp=64)
    _ok(["study", "dolly", config, "--serial", "--quiet", "--no-cache", "--out", tmp_path / "reference"], tmp_path)
    out = tmp_path / "out"
    kept = _kill_after(config, out, 3, tmp_path)
    assert 3 <= kept < 8
    done = _ok(["study", "dolly", config, "--serial", "--quiet", "--no-cache", "--resume", "--out", out], tmp_path)
    assert f"{8 - kept} of 8 cells to run ({kept} finished earlier)" in done.stderr
    assert f"renders: {8 - kept} made" in done.stdout and f"{kept} of 8 cells from the interrupted study" in done.stdout
    assert _files(out) == _files(tmp_path / "reference")
    assert not resume.journal_dir(out).exists()


def test_resume_runs_again_the_cells_of_a_changed_config(tmp_path):
    """A journal's cells are keyed by everything they depend on: after an edit, --resume runs every cell."""
    config = _dolly(tmp_path / "d.yaml", frames=8, spp=64)
    assert _kill_after(config, tmp_path / "out", 2, tmp_path) >= 2
    _dolly(config, frames=8, spp=64, seed=1)
    again = _ok(["study", "dolly", config, "--serial", "--quiet", "--no-cache", "--resume", "--out",
                 tmp_path / "out"], tmp_path)
    assert "8 of 8 cells to run" in again.stderr and "renders: 8 made" in again.stdout
    assert "interrupted" not in again.stdout


@pytest.mark.heavy  # a LocalCluster of two worker processes starts
def test_a_study_on_a_local_cluster_gives_the_serial_bytes(tmp_path):
    cfg = yaml.safe_load((ROOT / "scenes" / "dof_study.yaml").read_text())
    cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [160, 120], cfg["camera"]["pixel_pitch_um"] * 8
    cfg["render"]["spp"] = 4
    cfg["study"].update(f_numbers=[2, 8], focus_distances_m=[0.6, 1.2], isos=[100, 800])
    config = write_config(tmp_path / "dof.yaml", cfg)
    _ok(["study", "dof", config, "--serial", "--quiet", "--no-cache", "--out", tmp_path / "serial"], tmp_path)
    dask = _ok(["study", "dof", config, "--workers", "2", "--quiet", "--no-cache", "--out", tmp_path / "dask"],
               tmp_path)
    assert "4 of 4 cells to run, on an embedded LocalCluster with 2 worker processes" in dask.stderr
    serial = _files(tmp_path / "serial")
    assert len(serial) > 5 and _files(tmp_path / "dask") == serial


@pytest.mark.parametrize("extra, message", [
    (["--workers", "0"], "--workers must be 1-4096; got 0"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler tcp://127.0.0.1:1: no Dask scheduler answers"),
    (["--serial", "--workers", "2"], "argument --workers: not allowed with argument --serial"),
    (["--cache", "c", "--no-cache"], "--cache and --no-cache exclude each other"),
])
def test_bad_engine_arguments_are_one_line_and_write_nothing(tmp_path, capsys, extra, message):
    from camsim.cli import main

    config = _dolly(tmp_path / "d.yaml", frames=2)
    assert main(["study", "dolly", str(config), "--out", str(tmp_path / "out"), "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.yaml"]
