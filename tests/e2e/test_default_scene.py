"""A CI-sized run of the default scene, end to end: calibration against the truth, and reproducibility."""
from __future__ import annotations

import filecmp
import json
from pathlib import Path

import numpy as np
import pytest

from camsim.cli import main

from conftest import assert_default_bars, small_calibration_config, write_config


def _rows(run_dir: Path) -> dict:
    data = json.loads((run_dir / "out" / "calibration" / "geometric.json").read_text())
    return {row["parameter"]: row for row in data["comparison"]}


def test_run_writes_every_output(small_run):
    out = small_run / "out"
    for rel in ["config.resolved.yaml", "truth/camera.json", "truth/camera.yml", "truth/camera_ros.yaml",
                "calibration/geometric.json", "calibration/camera.yml", "calibration/camera_ros.yaml",
                "calibration/camera.json", "images/view_000.png", "raw/view_000.png", "render/view_000.exr",
                "report.html"]:
        assert (out / rel).is_file(), rel
    assert not [p for p in small_run.iterdir() if p.name.startswith(".")]  # no staging left behind
    truth = json.loads((out / "truth" / "camera.json").read_text())
    assert truth["image_size"] == [640, 480] and len(truth["views"]) == 20
    assert truth["depth_of_field"]["near_m"] < 0.6 < truth["depth_of_field"]["far_m"]


def test_calibration_recovers_the_camera(small_run):
    """The errors computed here from the files, not read from calibrate.compare's rows: the estimate's K and dist
    (calibration/camera.json) minus the truth's (truth/camera.json), over the estimate's std (geometric.json);
    the comparison rows in geometric.json must then agree with these to rounding."""
    data = assert_default_bars(small_run / "out")
    assert data["rms_px"] < 0.2


def _same_files(first: Path, second: Path) -> list[str]:
    """The relative paths that differ in content or exist on one side only."""
    files = {p.relative_to(first) for p in first.rglob("*") if p.is_file()}
    other = {p.relative_to(second) for p in second.rglob("*") if p.is_file()}
    return sorted(str(f) for f in files ^ other) + sorted(
        str(f) for f in files & other if not filecmp.cmp(first / f, second / f, shallow=False))


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """The CI-sized default scene with 4 views instead of 20 (reproducibility needs runs, not many views), its
    sensor stage on two worker threads even where one core is usable."""
    from camsim import runner as run_mod

    work = tmp_path_factory.mktemp("short_run")
    config = write_config(work / "scene.yaml", small_calibration_config(**{"views.generate.count": 4}))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_mod, "WORKERS", 2)
        assert main(["run", str(config), "--out", str(work / "out"), "--quiet"]) == 0
    return work


def test_same_seed_gives_identical_bytes_with_one_worker_thread(short_run, tmp_path, monkeypatch):
    """Same config and seed, run again with the sensor stage on one worker thread instead of two (the threads
    finish views in any order): every file the same, byte for byte."""
    from camsim import runner as run_mod

    monkeypatch.setattr(run_mod, "WORKERS", 1)
    assert main(["run", str(short_run / "scene.yaml"), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert _same_files(short_run / "out", tmp_path / "again") == []


def test_another_seed_changes_the_images(short_run, tmp_path):
    import cv2

    assert main(["run", str(short_run / "scene.yaml"), "--out", str(tmp_path / "other"), "--seed", "8",
                 "--quiet"]) == 0
    a = cv2.imread(str(short_run / "out" / "raw" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    b = cv2.imread(str(tmp_path / "other" / "raw" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    assert a.shape == b.shape and not np.array_equal(a, b)


def test_calibrating_the_written_images_gives_the_runs_estimate(small_run, tmp_path):
    """The run detects corners on the in-memory gray images; calibrating the PNGs it wrote gives the same."""
    out = small_run / "out"
    images = sorted((out / "images" / "gray").glob("*.png"))
    assert main(["calibrate", "geometric", *map(str, images), "--out", str(tmp_path / "cal"),
                 "--truth", str(out / "truth" / "camera.json")]) == 0
    run_est = json.loads((out / "calibration" / "camera.json").read_text())
    file_est = json.loads((tmp_path / "cal" / "camera.json").read_text())
    assert run_est["K"] == file_est["K"] and run_est["dist"] == file_est["dist"]
