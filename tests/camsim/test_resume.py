"""Resumable runs (camsim.resume): a run killed mid-render (SIGKILL, SIGTERM) keeps the renders it finished; the
same command with --resume makes only the missing ones, and its outputs are byte-identical to an uninterrupted
run's. Without --resume an earlier journal is discarded."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from camsim import cache, resume
from camsim.cli import main
from conftest import ROOT, tiny_config, write_config

VIEWS = 16


def _config(path: Path) -> Path:
    """16 views of 96x72 px at 32 spp: about 0.15 s of rendering each, long enough to be caught mid-render."""
    cfg = tiny_config(**{"camera.resolution": [96, 72], "camera.pixel_pitch_um": 13.3, "render.spp": 32})
    cfg["views"]["poses"] = [{"name": f"v{i:02d}", "position_m": [0.002 * i, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]}
                             for i in range(VIEWS)]
    return write_config(path, cfg)


def _camsim(*args, cwd):
    return [sys.executable, "-m", "camsim.cli", *map(str, args)]


def _run(args, cwd) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    proc = subprocess.run(_camsim(*args, cwd=cwd), cwd=cwd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc, time.monotonic() - t0


def _renders(stdout: str) -> tuple[int, int]:
    line = next(l for l in stdout.splitlines() if l.startswith("renders: "))
    return int(line.split()[1]), int(line.split()[3])


def _files(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _kill_mid_render(tmp_path, config, out, sig, entries: int):
    """Start the run and send ``sig`` once its journal holds ``entries`` renders."""
    proc = subprocess.Popen(_camsim("run", config, "--out", out, "--quiet", "--no-cache", cwd=tmp_path),
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = cache.RenderStore(resume.journal_dir(out))
    deadline = time.monotonic() + 120
    while len(journal.entries()) < entries:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run did not start rendering"
        time.sleep(0.02)
    t_kill = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, t_kill


def test_sigkill_mid_render_then_resume_is_byte_identical(tmp_path, capsys):
    config = _config(tmp_path / "scene.yaml")
    t0 = time.monotonic()
    assert main(["run", str(config), "--out", str(tmp_path / "reference"), "--quiet", "--no-cache"]) == 0
    t_full = time.monotonic() - t0
    assert _renders(capsys.readouterr().out) == (2 * VIEWS, 0)
    out = tmp_path / "out"
    code, _, _ = _kill_mid_render(tmp_path, config, out, signal.SIGKILL, entries=VIEWS)  # about half the views
    assert code == -signal.SIGKILL and not out.exists()
    kept = len(cache.RenderStore(resume.journal_dir(out)).entries())
    assert VIEWS <= kept < 2 * VIEWS
    resumed, t_resume = _run(["run", config, "--out", out, "--quiet", "--no-cache", "--resume"], tmp_path)
    made, reused = _renders(resumed.stdout)
    assert (made, reused) == (2 * VIEWS - kept, kept)
    assert "removed 1 staging folder of killed runs" in resumed.stderr
    ref, got = _files(tmp_path / "reference"), _files(out)
    assert ref.keys() == got.keys() and [k for k in ref if ref[k] != got[k]] == []
    assert not resume.journal_dir(out).exists(), "the journal goes once the outputs are in place"
    with capsys.disabled():
        print(f"\nkilled after {kept} of {2 * VIEWS} renders; uninterrupted {t_full:.1f} s (in-process), resume "
              f"{t_resume:.1f} s (with the interpreter's start)")


def test_sigterm_keeps_the_journal_and_says_so(tmp_path, capsys):
    config = _config(tmp_path / "scene.yaml")
    out = tmp_path / "out"
    code, err, _ = _kill_mid_render(tmp_path, config, out, signal.SIGTERM, entries=4)
    assert code == 128 + signal.SIGTERM
    journal = resume.journal_dir(out)
    kept = len(cache.RenderStore(journal).entries())
    assert err.strip().splitlines() == [
        "camsim: error: interrupted by SIGTERM; nothing was written (an earlier output at --out is kept as it was); "
        f"{kept} renders kept in {journal}/: the same command with --resume continues from there"], err
    assert not out.exists() and not list(tmp_path.glob(".out.camsim-staging-*"))
    # Without --resume the journal is discarded (a run of another config to the same --out renders anew).
    tiny = write_config(tmp_path / "tiny.yaml", tiny_config())
    assert main(["run", str(tiny), "--out", str(out), "--quiet"]) == 0
    assert _renders(capsys.readouterr().out) == (2, 0) and not journal.exists()


def test_resume_without_a_journal_is_a_plain_run(tmp_path):
    config = write_config(tmp_path / "tiny.yaml", tiny_config())
    proc, _ = _run(["run", config, "--out", tmp_path / "out", "--quiet", "--resume"], tmp_path)
    assert _renders(proc.stdout) == (2, 0) and (tmp_path / "out" / "status.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.yaml"]


def test_a_foreign_folder_at_the_journal_name_is_refused(tmp_path, capsys):
    from conftest import refused

    config = write_config(tmp_path / "tiny.yaml", tiny_config())
    (tmp_path / ".out.camsim-resume").mkdir()
    (tmp_path / ".out.camsim-resume" / "thesis.tex").write_text("years of work")
    refused(["run", config, "--out", tmp_path / "out", "--quiet"], capsys, "is not a camsim resume journal")
    assert (tmp_path / ".out.camsim-resume" / "thesis.tex").read_text() == "years of work"


def test_a_killed_rig_resumes_byte_identical(tmp_path):
    """A rig keeps every camera's renders in one journal beside its --out."""
    cfg = yaml.safe_load((ROOT / "scenes" / "stereo_rig.yaml").read_text())
    cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [320, 240], 15.0  # same field of view
    cfg["sensor"]["exposure_time_s"] /= 16
    cfg["views"]["generate"]["count"] = 6
    cfg["output"] = {"dng": False}
    config = write_config(tmp_path / "rig.yaml", cfg)
    _run(["run", config, "--out", tmp_path / "reference", "--quiet", "--no-cache"], tmp_path)
    out = tmp_path / "out"
    code, _, _ = _kill_mid_render(tmp_path, config, out, signal.SIGKILL, entries=8)  # of 2 x 6 x 2 passes
    assert code == -signal.SIGKILL and not out.exists()
    assert 8 <= len(cache.RenderStore(resume.journal_dir(out)).entries()) < 24
    _run(["run", config, "--out", out, "--quiet", "--no-cache", "--resume"], tmp_path)
    ref, got = _files(tmp_path / "reference"), _files(out)
    assert ref.keys() == got.keys() and [k for k in ref if ref[k] != got[k]] == []
    assert not resume.journal_dir(out).exists()
