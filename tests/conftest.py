"""Shared fixtures: small, fast versions of the shipped scenes, so the suite stays within CI's budget."""
from __future__ import annotations

import copy
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
# The render cache (camsim.cache) is off unless a test names its folder (--cache DIR), so tests that compare two
# renders really render twice, and it never writes into the user's ~/.cache (subprocesses inherit both).
os.environ["CAMSIM_NO_CACHE"] = "1"
os.environ["CAMSIM_CACHE_DIR"] = str(Path(tempfile.gettempdir()) / f"camsim-test-cache-{os.getpid()}")


def reference_data(*parts: str, expect: str = "*") -> Path:
    """A folder of ../shared/data (DESIGN.md, "Reference data") that holds files matching ``expect``; a test that
    needs it fails with the path and what was looked for when it is missing, rather than skipping unseen."""
    path = SHARED.joinpath("data", *parts)
    if not any(path.glob(expect)):
        pytest.fail(f"reference data missing: no {expect} in {path} (the project's ../shared/data, DESIGN.md)",
                    pytrace=False)
    return path


def pytest_collection_modifyitems(items):
    """Every test that renders through Mitsuba (it takes the ``mi`` fixture) is marked ``gpu``: it must also pass
    on cuda_ad_spectral, where benchmarks/gpu_check.sh runs it."""
    for item in items:
        if "mi" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.gpu)


def small_calibration_config(**overrides) -> dict:
    """The default calibration scene at 640x480 with 7.5 um pixels (same field of view and exposure), at 32 spp
    (the shipped 128 buys corner noise the CI-size bars do not need)."""
    return ci_sized_config("calibration_checkerboard.yaml", **{"name": "ci_calibration", "render.spp": 32,
                                                                **overrides})


def ci_sized_config(scene: str, **overrides) -> dict:
    """A shipped 1280x960, 3.75 um scene at 640x480 with 7.5 um pixels (same field of view and exposure), with
    dotted-key overrides (``"camera.f_number": 8``)."""
    cfg = yaml.safe_load((ROOT / "scenes" / scene).read_text())
    cfg["camera"]["resolution"] = [640, 480]
    cfg["camera"]["pixel_pitch_um"] = 7.5
    cfg["sensor"]["exposure_time_s"] /= 4  # 4x the pixel area: same electrons per pixel
    return with_overrides(cfg, overrides)


def with_overrides(cfg: dict, overrides: dict) -> dict:
    """``cfg`` with dotted-key overrides applied (``{"camera.f_number": 8}``), missing sections created."""
    for dotted, value in overrides.items():
        node = cfg
        *head, last = dotted.split(".")
        for key in head:
            node = node.setdefault(key, {})
        node[last] = value
    return cfg


def write_config(path: Path, cfg: dict) -> Path:
    path.write_text(yaml.safe_dump(copy.deepcopy(cfg), sort_keys=False))
    return path


@pytest.fixture(scope="session")
def mi():
    from camsim.renderer import variant

    return variant.select()


@pytest.fixture(scope="session")
def small_run(tmp_path_factory):
    """One CI-sized end-to-end run, shared by the calibration and reproducibility tests."""
    from camsim.cli import main

    work = tmp_path_factory.mktemp("small_run")
    config = write_config(work / "scene.yaml", small_calibration_config())
    assert main(["run", str(config), "--out", str(work / "out"), "--quiet"]) == 0
    return work


def tiny_config(**overrides) -> dict:
    """The smallest config that renders: one view of a uniform emitter at 32x24 px, 2 spp, no calibration (for
    tests of what happens around a run rather than in it)."""
    cfg = {"name": "tiny", "seed": 3, "camera": {"resolution": [32, 24], "pixel_pitch_um": 40.0},
           "sensor": {"exposure_time_s": 0.005},
           "illumination": {"illuminance_lux": 0},
           "targets": [{"type": "emitter", "size_m": [2.0, 2.0], "position_m": [0.0, 0.0, 1.0]}],
           "views": {"poses": [{"name": "v", "position_m": [0.0, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]}]},
           "render": {"spp": 2}, "calibration": {"enabled": False}}
    return with_overrides(cfg, overrides)


def snapshot(root: Path) -> dict:
    """{relative path: (size, mtime_ns)} of everything below ``root`` (folders with size -1), hidden files too."""
    out = {}
    for p in sorted(Path(root).rglob("*")):
        st = p.lstat()
        out[p.relative_to(root).as_posix()] = (-1 if p.is_dir() else st.st_size, st.st_mtime_ns)
    return out


def refused(argv, capsys, contains: str | None = None, status: int = 2) -> str:
    """Run the CLI in-process; assert exit ``status`` with exactly one stderr line 'camsim: error: ...' and no
    traceback; return that line."""
    from camsim.cli import main

    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("camsim: warning:")]
    assert code == status, (code, err)
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("camsim: error: "), err
    if contains is not None:
        assert contains in lines[0], lines[0]
    return lines[0]


INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


def _camera_json_intrinsics(path: Path) -> np.ndarray:
    """[fx, fy, cx, cy, k1, k2, p1, p2, k3] of a camera.json."""
    model = json.loads(Path(path).read_text())
    K = np.array(model["K"], dtype=np.float64)
    return np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], np.array(model["dist"], dtype=np.float64)]


def assert_default_bars(out: Path) -> dict:
    """A run's calibration meets the default scene's bars, with the errors computed here from the files (the
    estimate's calibration/camera.json minus truth/camera.json, over geometric.json's std), not read from
    calibrate.compare's rows: fx, fy within 0.2 %, cx, cy within 1 px, every free intrinsic within 3 std, parameters
    held by the model exactly at the truth's 0 with std 0; the comparison rows of geometric.json must agree with
    these to rounding. Returns geometric.json."""
    truth = _camera_json_intrinsics(out / "truth" / "camera.json")
    error = _camera_json_intrinsics(out / "calibration" / "camera.json") - truth
    data = json.loads((out / "calibration" / "geometric.json").read_text())
    std = np.array([data["std"][name] for name in INTRINSIC_NAMES])
    held = np.array([name in data["fixed"] for name in INTRINSIC_NAMES])  # held by calibration.model / fix: std 0
    assert np.all((std == 0) == held) and np.all(error[held] == 0)  # held at the truth's 0 (no distortion)
    z = error / np.where(held, np.nan, std)
    assert abs(error[0]) < 0.002 * truth[0] and abs(error[1]) < 0.002 * truth[1], error[:2] / truth[:2]
    assert abs(error[2]) < 1.0 and abs(error[3]) < 1.0, error[2:4]
    for name, value, h in zip(INTRINSIC_NAMES, z, held):
        assert h or abs(value) < 3.0, (name, value)
    rows = {row["parameter"]: row for row in data["comparison"]}
    for name, e, value, h in zip(INTRINSIC_NAMES, error, z, held):  # the report: the same float64 operations
        assert rows[name]["error"] == pytest.approx(e, rel=1e-12, abs=1e-15), (name, rows[name])
        if not h:
            assert rows[name]["error_over_std"] == pytest.approx(value, rel=1e-12, abs=1e-12), (name, rows[name])
    return data
