"""camsim sweep (camsim.sweep): axes over config keys checked against the schema before anything runs (one line,
exit 2, naming the cell and key), one row per cell with its config hash and the metrics its run wrote, CSV and
Parquet that agree, cells differing only in sensor settings reuse renders, and a sweep killed with SIGKILL
resumes to the same bytes."""
from __future__ import annotations

import hashlib
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from camsim import config, resume
from camsim.cli import main
from conftest import refused, tiny_config, write_config


def _base(tmp_path: Path, **overrides) -> Path:
    return write_config(tmp_path / "base.yaml", tiny_config(**{"output.dng": False, **overrides}))


def _sweep(tmp_path: Path, doc: dict, name="sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _files(folder: Path, skip=("timings.csv",)) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name not in skip}


@pytest.mark.parametrize("doc, expected", [
    ({"axes": {"camera.f_nmber": [1.4, 2]}},
     "sweep.yaml:3: axes.camera.f_nmber: camera.f_nmber is not a config key (camera has: resolution, "),
    ({"axes": {"camera.f_number.x": [1.4]}}, "camera.f_number.x is not a config key (camera.f_number is a value"),
    ({"axes": {"camera.f_number": []}}, "sweep.yaml:3: axes.camera.f_number: is empty; give at least one value"),
    ({"axes": {}}, "axes: is empty"),
    ({"axes": {"seed": {"range": [3, 3]}}}, "axes.seed: is empty"),
    ({"axes": {"seed": {"range": [0, 1.5]}}}, "range must be [start, stop] or [start, stop, step], integers"),
    ({"axes": {"sensor.iso": [100, 200], "camera.f_number": [2, 0.1]}},
     "sweep.yaml: cell 1 of 4 (sensor.iso=100, camera.f_number=0.1): camera.f_number: must be >= 0.5; got 0.1"),
    ({"mode": "zip", "axes": {"sensor.iso": [100, 200], "seed": [1]}},
     "zip needs axes of equal length; got sensor.iso: 2, seed: 1"),
    ({"axes": {"seed": [1]}, "colour": 1}, "sweep.yaml:5: colour: unknown key (allowed here: name, base, set,"),
    ({"axes": {"views.poses.4.name": ["x"]}}, "views.poses[4]: the base config has no such entry"),
    ({"axes": {"sensor.iso": [100]}, "set": {"render.spp": 3}}, "cell 0 of 1 (sensor.iso=100): render.spp: must be even"),
    ({"axes": {"camera.resolution": [[32, 24], [32, 24.0]]}}, "is the same config as cell 0"),
])
def test_bad_sweeps_are_refused_before_anything_runs(tmp_path, capsys, doc, expected):
    _base(tmp_path)
    sweep = _sweep(tmp_path, {"base": "base.yaml", **doc})
    line = refused(["sweep", sweep, "--out", tmp_path / "out", "--serial"], capsys)
    assert expected in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.yaml", "sweep.yaml"]


def test_missing_base_and_bad_options(tmp_path, capsys):
    sweep = _sweep(tmp_path, {"base": "nope.yaml", "axes": {"seed": [1]}})
    refused(["sweep", sweep, "--out", tmp_path / "out"], capsys, "base: config file 'nope.yaml' not found")
    _base(tmp_path)
    sweep = _sweep(tmp_path, {"base": "base.yaml", "axes": {"seed": [1]}})
    refused(["sweep", sweep, "--out", tmp_path / "out", "--workers", "0"], capsys, "--workers must be 1-4096")
    refused(["sweep", sweep, "--out", tmp_path / "out", "--serial", "--workers", "2"], capsys,
            "not allowed with argument")


def test_a_serial_sweep_writes_one_row_per_cell(tmp_path, capsys):
    import pyarrow.parquet as pq

    _base(tmp_path)
    sweep = _sweep(tmp_path, {"base": "base.yaml", "axes": {"camera.f_number": [2.0, 4.0],
                                                             "sensor.iso": [100, 400]},
                              "plot": {"x": "sensor.iso", "y": "mean_charge_e", "hue": "camera.f_number"}})
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--serial", "--quiet",
                 "--cache", str(tmp_path / "cache")]) == 0
    out = capsys.readouterr().out
    # Two f-numbers render (2 passes each); the ISO cells reuse those renders.
    assert "4 cells, renders: 4 made, 4 reused" in out, out
    # Its throughput counts the rays drawn: two f-numbers' renders of 32 x 24 pixels at 2 spp (the ISO cells drew
    # none).
    assert re.search(r"wall time [0-9.]+ s \(render [0-9.]+ s at [0-9.e+]+ Mrays/s \(0\.003072 M camera rays\)\)",
                     out), out
    lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:5] == ["cell", "config_hash", "camera.f_number", "sensor.iso", "status"]
    assert [l.split(",")[:5] for l in lines[1:]] == [
        [f"cell_000{i}", *_hash(tmp_path / "out" / "cells" / f"cell_000{i}"), f, iso, "ok"]
        for i, (f, iso) in enumerate([("2.0", "100"), ("2.0", "400"), ("4.0", "100"), ("4.0", "400")])]
    table = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [r["cell"] for r in table] == ["cell_0000", "cell_0001", "cell_0002", "cell_0003"]
    charge = header.index("mean_charge_e")
    assert [r["mean_charge_e"] for r in table] == [float(l.split(",")[charge]) for l in lines[1:]]
    # f/2 collects four times the light of f/4 (same exposure), whatever the ISO.
    assert table[0]["mean_charge_e"] == pytest.approx(4 * table[2]["mean_charge_e"], rel=0.02)
    assert (tmp_path / "out" / "plot.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "out" / "cells" / "cell_0003" / "images" / "v.png").is_file()
    assert not resume.journal_dir(tmp_path / "out").exists()


def test_a_sweep_with_draft_cells_says_so(tmp_path, capsys):
    _base(tmp_path)
    sweep = _sweep(tmp_path, {"base": "base.yaml", "axes": {"render.quality": ["draft", "final"]}})
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--serial", "--quiet", "--no-cache"]) == 0
    assert "DRAFT (render.quality: draft in 1 of 2 cells: a first look, not a measurement) camsim sweep" in \
        capsys.readouterr().out


def _hash(cell: Path) -> list[str]:
    """The SHA-256 of the cell's resolved config as configured: its config.resolved.yaml with the variant that ran
    put back to the configured one (auto)."""
    from camsim import capture

    text = (cell / "config.resolved.yaml").read_text()
    ran = f"  variant: {capture.variant_of(config.parse(tiny_config()))}\n"
    assert text.count(ran) == 1
    return [hashlib.sha256(text.replace(ran, "  variant: auto\n").encode()).hexdigest()]


def _slow_sweep(tmp_path: Path) -> Path:
    cfg = tiny_config(**{"output.dng": False, "camera.resolution": [96, 72], "camera.pixel_pitch_um": 13.3,
                         "render.spp": 32})
    cfg["views"]["poses"] = [{"name": f"v{i}", "position_m": [0.002 * i, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]}
                             for i in range(2)]
    write_config(tmp_path / "base.yaml", cfg)
    return _sweep(tmp_path, {"base": "base.yaml", "axes": {"seed": {"range": [0, 4]}}})


def test_sigkill_mid_sweep_then_resume_is_byte_identical(tmp_path):
    sweep = _slow_sweep(tmp_path)
    cmd = [sys.executable, "-m", "camsim.cli", "sweep", str(sweep), "--serial", "--quiet", "--no-cache"]
    assert main(["sweep", str(sweep), "--serial", "--quiet", "--no-cache", "--out", str(tmp_path / "reference")]) == 0
    out = tmp_path / "out"
    proc = subprocess.Popen([*cmd, "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    cells = resume.journal_dir(out) / "cells"
    deadline = time.monotonic() + 120
    while len([p for p in cells.glob("cell_*")]) < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert not out.exists()
    kept = len(list(cells.glob("cell_*")))
    again = subprocess.run([*cmd, "--out", str(out), "--resume"], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"4 cells ({kept} from the interrupted sweep)" in again.stdout
    ref_files, got = _files(tmp_path / "reference"), _files(out)
    assert ref_files.keys() == got.keys() and [k for k in got if got[k] != ref_files[k]] == []
    resumed = [l.split(",")[-1] for l in (out / "timings.csv").read_text().splitlines()[1:]]
    assert resumed.count("true") == kept


def test_the_shipped_sweep_is_valid():
    from camsim import sweep

    from conftest import ROOT

    s = sweep.load(ROOT / "scenes" / "sweeps" / "views_fnumber.yaml")
    assert len(s.cells) == 18 and s.plot["y"] == "calib_projection_rms_px"
    assert s.cells[-1].values == {"camera.f_number": 8.0, "views.generate.count": 20, "seed": 2}
