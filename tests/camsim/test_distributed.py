"""Sweeps on Dask (camsim.distributed): the embedded LocalCluster and a real `dask scheduler` with two `dask worker`
processes on localhost give the same bytes as a serial sweep; a worker killed (SIGKILL) while it runs a cell is
replaced by the other, which runs the cell again; an unreachable scheduler is one line, exit 2."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from camsim import resume
from conftest import refused, tiny_config, write_config

pytestmark = pytest.mark.heavy  # about 40 s: a LocalCluster and a scheduler with two workers start


def _files(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "timings.csv"}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Six cells of three 96x72 views (about a second each), and their serial sweep."""
    work = tmp_path_factory.mktemp("dask")
    cfg = tiny_config(**{"output.dng": False, "camera.resolution": [96, 72], "camera.pixel_pitch_um": 13.3,
                         "render.spp": 32})
    cfg["views"]["poses"] = [{"name": f"v{i}", "position_m": [0.002 * i, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]}
                             for i in range(3)]
    write_config(work / "base.yaml", cfg)
    path = work / "sweep.yaml"
    path.write_text(yaml.safe_dump({"base": "base.yaml", "axes": {"seed": {"range": [0, 3]},
                                                                    "sensor.iso": [100, 200]}}))
    serial = subprocess.run([sys.executable, "-m", "camsim.cli", "sweep", str(path), "--out", str(work / "serial"),
                             "--serial", "--quiet", "--no-cache"], capture_output=True, text=True, timeout=300)
    assert serial.returncode == 0, serial.stderr
    return path, _files(work / "serial")


def test_local_cluster_gives_the_serial_bytes(sweep, tmp_path):
    path, serial = sweep
    proc = subprocess.run([sys.executable, "-m", "camsim.cli", "sweep", str(path), "--out", str(tmp_path / "out"),
                           "--workers", "2", "--quiet", "--cache", str(tmp_path / "cache")], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "embedded LocalCluster with 2 worker processes" in proc.stderr, proc.stderr
    assert "renders: 18 made, 18 reused" in proc.stdout  # the ISO 200 cells reuse the ISO 100 cells' renders
    got = _files(tmp_path / "out")
    assert got.keys() == serial.keys() and [k for k in got if got[k] != serial[k]] == []
    workers = {l.split(",")[2] for l in (tmp_path / "out" / "timings.csv").read_text().splitlines()[1:]}
    assert len(workers) == 2, workers
    assert not list(tmp_path.glob(".out.camsim-*"))


def _dask(*args, cwd):
    return subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def test_a_worker_killed_mid_cell_is_retried_and_the_results_are_identical(sweep, tmp_path):
    from distributed import Client

    path, serial = sweep
    scheduler_file = tmp_path / "scheduler.json"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                   str(scheduler_file), cwd=tmp_path)]
    client = None
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file():
            assert procs[0].poll() is None and time.monotonic() < deadline, procs[0].communicate()
            time.sleep(0.05)
        procs += [_dask("worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1", "--no-nanny",
                        "--no-dashboard", "--local-directory", str(tmp_path / f"w{i}"), cwd=tmp_path) for i in range(2)]
        client = Client(scheduler_file=str(scheduler_file), timeout="30s")
        client.wait_for_workers(2, timeout=60)
        address = json.loads(scheduler_file.read_text())["address"]
        pids = client.run(os.getpid)  # {worker address: its process}
        out = tmp_path / "out"
        run = subprocess.Popen([sys.executable, "-m", "camsim.cli", "sweep", str(path), "--out", str(out),
                                "--scheduler", address, "--quiet", "--no-cache"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
        cells = resume.journal_dir(out) / "cells"
        killed = None
        deadline = time.monotonic() + 180
        while killed is None:
            assert run.poll() is None, run.communicate()
            assert time.monotonic() < deadline, "no worker was caught running a cell"
            busy = {w: keys for w, keys in client.processing().items() if keys}
            if list(cells.glob("cell_*")) and busy:  # the sweep is under way and a worker runs a cell
                victim, keys = next(iter(busy.items()))
                pid = pids[victim]
                os.kill(pid, signal.SIGKILL)
                killed = (pid, [k.split("-")[1] for k in keys])
            time.sleep(0.05)
        stdout, stderr = run.communicate(timeout=300)
        assert run.returncode == 0, stderr
        got = _files(out)
        assert got.keys() == serial.keys() and [k for k in got if got[k] != serial[k]] == []
        ran_on = {l.split(",")[0]: l.split(",")[2] for l in (out / "timings.csv").read_text().splitlines()[1:]}
        pid, lost = killed
        assert lost and all(not ran_on[c].endswith(f":{pid}") for c in lost), (killed, ran_on)
        assert len(client.scheduler_info()["workers"]) == 1
    finally:
        if client is not None:
            client.close()
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    write_config(tmp_path / "base.yaml", tiny_config())
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"base": "base.yaml", "axes": {"seed": [1, 2]}}))
    refused(["sweep", tmp_path / "s.yaml", "--out", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:9"], capsys,
            "--scheduler tcp://127.0.0.1:9: no Dask scheduler answers")
    assert not (tmp_path / "out").exists() and not resume.journal_dir(tmp_path / "out").exists()
