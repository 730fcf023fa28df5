"""Killed runs: SIGTERM, SIGHUP and Ctrl-C (SIGINT) clean up like an error (exit 128 + n, one line, nothing left,
an earlier output kept); after SIGKILL the next run in the same parent removes the staging folder it left."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from camsim import outdir
from conftest import snapshot, tiny_config, write_config


def _slow_config(path):
    """Long enough to be caught mid-render (a minute): 300 views of 160x120 at 32 spp."""
    cfg = tiny_config(**{"camera.resolution": [160, 120], "camera.pixel_pitch_um": 8.0, "render.spp": 32})
    cfg["views"]["poses"] = [{"name": f"v{i:02d}", "position_m": [0.001 * i, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]}
                             for i in range(300)]
    return write_config(path, cfg)


def _start(tmp_path, out):
    cfg = _slow_config(tmp_path / "slow.yaml")
    proc = subprocess.Popen([sys.executable, "-m", "camsim.cli", "run", str(cfg), "--out", str(out), "--quiet"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(f".{out.name}.camsim-staging-*/render/v00.exr")):  # rendering has begun
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run did not start rendering"
        time.sleep(0.05)
    return proc


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_signal_mid_run_cleans_up(tmp_path, sig):
    out = tmp_path / "out"
    write_config(tmp_path / "tiny.yaml", tiny_config())
    earlier = subprocess.run([sys.executable, "-m", "camsim.cli", "run", str(tmp_path / "tiny.yaml"), "--out",
                              str(out), "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert earlier.returncode == 0, earlier.stderr
    before = snapshot(out)
    proc = _start(tmp_path, out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err
    lines = err.strip().splitlines()
    journal = tmp_path / ".out.camsim-resume"  # the renders it finished, for --resume (tests/camsim/test_resume.py)
    assert len(lines) == 1 and lines[0].startswith(
        f"camsim: error: interrupted by {sig.name}; nothing was written (an earlier output at --out is kept as it "
        f"was); ") and lines[0].endswith(f"renders kept in {journal}/: the same command with --resume continues "
                                         "from there"), err
    assert [p.name for p in tmp_path.glob(".out.camsim-*")] == [journal.name], "the staging folder is removed"
    assert snapshot(out) == before


def test_sigkill_leaves_staging_that_the_next_run_removes(tmp_path):
    out = tmp_path / "out"
    proc = _start(tmp_path, out)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    left = list(tmp_path.glob(".out.camsim-staging-*"))
    assert len(left) == 1 and not out.exists()
    write_config(tmp_path / "tiny.yaml", tiny_config())
    again = subprocess.run([sys.executable, "-m", "camsim.cli", "run", str(tmp_path / "tiny.yaml"), "--out",
                            str(tmp_path / "other"), "--quiet"], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"camsim: removed 1 staging folder of killed runs in {tmp_path}" in again.stderr
    assert not left[0].exists() and (tmp_path / "other" / outdir.MANIFEST).is_file()


def test_a_live_runs_staging_is_not_touched(tmp_path):
    """Two runs in one parent: the second does not take the first's staging folder for a stale one."""
    out = tmp_path / "out"
    proc = _start(tmp_path, out)
    try:
        write_config(tmp_path / "tiny.yaml", tiny_config())
        other = subprocess.run([sys.executable, "-m", "camsim.cli", "run", str(tmp_path / "tiny.yaml"), "--out",
                                str(tmp_path / "other"), "--quiet"], cwd=tmp_path, capture_output=True, text=True,
                               timeout=300)
        assert other.returncode == 0 and "removed" not in other.stderr, other.stderr
        assert list(tmp_path.glob(".out.camsim-staging-*"))
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM and not os.path.exists(out)
