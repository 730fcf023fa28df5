"""Hostile sweeps and schedulers (camsim.sweep, camsim.engine, camsim.distributed): a range of 1e9 values, more
cells than a sweep takes, a metric file outside the cell, a --scheduler that is no address (an empty one too) or
a server that is no Dask scheduler are each one line, exit status 2, before anything runs and without Dask's
traceback; a LocalCluster keeps its scratch and lock files beside --out, not in $TMPDIR; a sweep of many cells
says how long it will take."""
from __future__ import annotations

import gc
import socket
import threading
import tracemalloc

import pytest
import yaml

from camsim import config as cfgmod
from camsim import resume
from camsim import sweep as sweep_mod
from conftest import refused, snapshot, tiny_config, write_config


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_config(tmp_path / "base.yaml", tiny_config(**{"output.dng": False}))
    return tmp_path


def sweep_file(folder, **doc):
    path = folder / "sweep.yaml"
    path.write_text(yaml.safe_dump({"base": "base.yaml", "axes": {"seed": [1, 2]}, **doc}, sort_keys=False))
    return path


def test_a_huge_range_is_refused_before_it_is_made(work):
    """range(0, 1e9) as a list is 8 GB of pointers (and 28 GB of ints); it is counted, not made."""
    tracemalloc.start()
    try:
        with pytest.raises(cfgmod.ConfigError, match="axes.seed: range has 1000000000 values; a sweep has at most "
                                                     "10000 cells"):
            sweep_mod.parse({"base": "base.yaml", "axes": {"seed": {"range": [0, 10 ** 9]}}}, "s.yaml",
                            base_dir=work)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10 << 20, peak


@pytest.mark.parametrize("axes, expected", [
    ({"seed": {"range": [0, 10 ** 9]}}, "axes.seed: range has 1000000000 values; a sweep has at most 10000 cells"),
    ({"seed": {"range": [10 ** 30, 0, -1]}}, "range has 1000000000000000000000000000000 values"),  # len() overflows
    ({"seed": {"range": [0, 101]}, "sensor.iso": {"range": [1, 101]}},
     "axes: gives 10100 cells; a sweep has at most 10000 (each cell is a camsim run: split the sweep or thin an axis)"),
])
def test_too_many_cells_are_one_line(work, capsys, axes, expected):
    path = sweep_file(work, axes=axes)
    before = snapshot(work)
    refused(["sweep", path, "--out", "out", "--serial"], capsys, expected)
    assert snapshot(work) == before


@pytest.mark.parametrize("metric", ["../secret.json:x", "../../../../etc/hostname:x", "/etc/passwd:x",
                                    "calibration/../../secret.json:x", "./status.json:status", "a//b.json:x",
                                    ":x", "sub\\..\\..\\secret.json:x"])
def test_a_metric_file_outside_the_cell_is_refused(work, capsys, metric):
    (work / "secret.json").write_text('{"x": 42}')
    path = sweep_file(work, metrics=[metric])
    before = snapshot(work)
    line = refused(["sweep", path, "--out", "out", "--serial"], capsys, "sweep.yaml:")
    assert "metrics[0]:" in line and "is not a file of the cell's run folder" in line, line
    assert snapshot(work) == before


@pytest.mark.parametrize("address", ["", " ", "foo", "tcp://foo", "inproc://x", "http://host:8786", "host:0",
                                     "host:99999", "://host:8786", "tcp://host:8786/path"])
def test_a_scheduler_that_is_no_address_is_refused_at_once(work, capsys, monkeypatch, address):
    """Refused by the argument parser: the sweep file is never read, no Dask client is made (Dask's Client, once
    made for 'foo', waited 10 s and printed a traceback from its __del__), and an empty one never means local."""
    monkeypatch.setattr(sweep_mod, "load", lambda *a: pytest.fail("the sweep was read"))
    refused(["sweep", sweep_file(work), "--out", "out", "--scheduler", address], capsys,
            "argument --scheduler: ")
    gc.collect()
    assert capsys.readouterr().err == ""
    assert not (work / "out").exists() and not resume.journal_dir(work / "out").exists()


@pytest.fixture
def silent_server():
    """A TCP port that accepts connections and never says a word (Dask's Client would wait for its handshake
    forever); ``close`` hangs up at once instead."""
    server = socket.create_server(("127.0.0.1", 0))
    held, stop = [], threading.Event()

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join()
    for conn in held:
        conn.close()
    server.close()


def test_a_server_that_is_no_dask_scheduler_is_one_line(work, capsys, silent_server):
    address = f"tcp://127.0.0.1:{silent_server}"
    refused(["sweep", sweep_file(work), "--out", "out", "--scheduler", address], capsys,
            f"--scheduler {address}: no Dask scheduler answers (no Dask handshake within 5 s)")
    gc.collect()
    assert capsys.readouterr().err == ""
    assert not (work / "out").exists() and not resume.journal_dir(work / "out").exists()


def test_the_local_cluster_writes_nothing_in_tmpdir(tmp_path, monkeypatch):
    """Dask's scheduler and nannies make 'dask-scratch-space' with purge.lock and global.lock under its
    temporary-directory, by default $TMPDIR: they go to the folder the engine gives (the journal's)."""
    import tempfile

    from camsim import distributed

    fresh = tmp_path / "tmp"
    fresh.mkdir()
    monkeypatch.setenv("TMPDIR", str(fresh))
    monkeypatch.setattr(tempfile, "tempdir", str(fresh))
    executor = distributed.local_cluster(1, tmp_path / "journal" / "dask")
    try:
        assert executor.workers == 1
    finally:
        executor.close()
    assert list(fresh.iterdir()) == []
    assert (tmp_path / "journal" / "dask" / "dask-scratch-space").is_dir()


def test_many_cells_say_how_long_they_take(work, capsys, monkeypatch):
    """From engine.MANY_CELLS cells to run (lowered to 2 here), the first cell's time gives the estimate."""
    from camsim import engine
    from camsim.cli import main

    monkeypatch.setattr(engine, "MANY_CELLS", 2)
    assert main(["sweep", str(sweep_file(work)), "--out", "out", "--serial", "--quiet", "--no-cache"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if "the first cell took" in line]
    assert len(lines) == 1 and lines[0].startswith("camsim: sweep sweep: the first cell took "), lines
    assert lines[0].endswith(" on 1 worker") and "at that pace the 2 cells take about " in lines[0], lines


def test_a_sweep_that_cannot_fit_on_the_disk_is_refused_before_it_runs(work, capsys, monkeypatch):
    """The cells' runs (limits.disk_needed each) are kept in the journal beside --out as they finish: their sum
    must fit in what the file system has free, checked before the first cell."""
    import shutil

    from camsim import limits

    path = sweep_file(work)
    need = sum(c.disk_bytes for c in sweep_mod.load(path).cells)
    assert need == 2 * limits.disk_needed(cfgmod.load(work / "base.yaml"), 3, 1)
    usage = shutil.disk_usage(work)
    monkeypatch.setattr(limits.shutil, "disk_usage", lambda p: usage._replace(free=need - 1))
    before = snapshot(work)
    refused(["sweep", path, "--out", "out", "--serial"], capsys,
            f"sweep.yaml: the 2 cells write up to {limits._gib(need)} (kept in the resume journal beside --out as "
            f"they finish); . has {limits._gib(need - 1)} free")
    assert snapshot(work) == before
