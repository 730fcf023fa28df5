"""The Python API (camsim.load, camsim.assembly, camsim.run) and the example script that uses it."""
from __future__ import annotations

import logging
import runpy
import warnings

import numpy as np
import pytest

import camsim

from conftest import ROOT, tiny_config

SCENE = ROOT / "scenes" / "calibration_checkerboard.yaml"


def test_example_script_runs(tmp_path, capsys):
    """examples/calibrate_from_python.py as a user runs it: prints the lens, the sensor and the calibrated fx
    against the truth, and leaves the run (with its report) in the folder it was given."""
    example = runpy.run_path(str(ROOT / "examples" / "calibrate_from_python.py"), run_name="example")
    assert example["main"](str(tmp_path / "example")) == 0
    printed = capsys.readouterr().out
    assert "lens: f = 8 mm at f/4" in printed and "sensor: 640x480 px of 7.5 um" in printed
    line = next(s for s in printed.splitlines() if s.startswith("fx: truth"))
    sigmas = float(line.split("(")[1].split(" standard")[0])
    assert abs(sigmas) < 4  # the estimate within 4 of its own standard deviations of the truth
    assert (tmp_path / "example" / "report.html").is_file()
    assert (tmp_path / "example" / "calibration" / "camera.json").is_file()


def test_load_applies_dotted_overrides_and_validates():
    cfg = camsim.load(SCENE, overrides={"camera.f_number": 5.6, "views.generate.count": 3})
    assert isinstance(cfg, camsim.Config) and cfg.camera.f_number == 5.6 and cfg.views.generate.count == 3
    assert camsim.load(SCENE).camera.f_number == 4.0  # the file itself is unchanged
    with pytest.raises(camsim.ConfigError, match="camera.f_number"):
        camsim.load(SCENE, overrides={"camera.f_number": float("nan")})
    with pytest.raises(camsim.ConfigError, match="camera.f_number is not a mapping"):
        camsim.load(SCENE, overrides={"camera.f_number.x": 1})
    with pytest.raises(TypeError, match="a path or a mapping"):
        camsim.load(42)
    assert camsim.load(tiny_config()).name == "tiny"  # a mapping works as well as a file


def test_assembly_gives_lens_sensor_views_and_truth():
    parts = camsim.assembly(camsim.load(SCENE))
    f, s = 8e-3, 0.6
    assert parts.lens.image_distance_m == pytest.approx(f * s / (s - f), rel=1e-12)  # thin lens, 1/f = 1/s + 1/d1
    assert parts.sensor.pixel_pitch_m == pytest.approx((3.75e-6, 3.75e-6))
    assert len(parts.views) == 20
    np.testing.assert_allclose(parts.truth.K[0, 0], f * s / (s - f) / 3.75e-6, rtol=1e-12)  # fx = d1 / pitch


def test_run_warns_through_logging_and_misuse_through_warnings(tmp_path, caplog):
    dark = tiny_config(**{"sensor.exposure_time_s": 1e-7})
    with caplog.at_level(logging.WARNING, logger="camsim"):
        result = camsim.run(dark, tmp_path / "dark")
    assert result.out_dir == tmp_path / "dark" and (tmp_path / "dark" / "status.json").is_file()
    assert any(r.name == "camsim" and "read noise" in r.getMessage() for r in caplog.records)
    study = camsim.load(ROOT / "scenes" / "dolly_zoom.yaml", overrides={
        "camera.resolution": [48, 36], "camera.pixel_pitch_um": 100.0, "render.spp": 1})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        camsim.run(study, tmp_path / "study")
    assert [w.category for w in caught] == [UserWarning] and "study" in str(caught[0].message)
    with pytest.raises(TypeError, match="a Config"):
        camsim.run(3.0, tmp_path / "x")
    with pytest.raises(camsim.OutError):
        camsim.run(dark, ROOT / "scenes")  # not a camsim output: refused, nothing touched
