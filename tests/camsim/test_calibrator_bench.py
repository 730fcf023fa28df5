"""The calibrator benchmark (camsim.calibrator_bench, benchmarks/calibrators.py) in its CI form: the cases are
valid configs, OpenCV's and camsim's estimates of a rendered run are scored as independent code scores them
(cv2.projectPoints of the truth's rays; the run's own comparison), coverage is counted as a plain loop counts it,
and the script runs end to end on two cases (one where OpenCV's rectilinear models break: the 195 deg fisheye)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from camsim import calibrator_bench as bench
from camsim import score

ROOT = Path(__file__).resolve().parents[2]
BASE = yaml.safe_load((ROOT / "scenes" / "calibration_checkerboard.yaml").read_text())
MRCAL = ROOT / ".venv-mrcal" / "bin" / "python"


@pytest.mark.parametrize("size", sorted(bench.SIZES))
def test_every_case_is_a_valid_config(size):
    from camsim import config

    for name, case in bench.CASES.items():
        cfg = config.parse(bench.case_config(BASE, name, size), f"{name}.yaml")
        (w, h), pitch, max_views, spp = bench.SIZES[size]
        assert tuple(cfg.camera.resolution) == (w, h) and cfg.camera.pixel_pitch_um == pitch
        assert cfg.views.generate.count == min(case.overrides.get("views.generate.count", 20), max_views)
        # the field of view and the electrons per pixel of the scene's 1280x960 at 3.75 um
        assert w * pitch == 1280 * 3.75
        expected_t = case.overrides.get("sensor.exposure_time_s", 0.04) * (3.75 / pitch) ** 2
        assert cfg.sensor.exposure_time_s == pytest.approx(expected_t, rel=1e-12)
    fisheye = config.parse(bench.case_config(BASE, "fisheye_195", size), "f.yaml")
    assert fisheye.camera.distortion.preset == "tum_vi_cam0" and fisheye.calibration.model == "fisheye"


@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory):
    run, error, said = bench.render_run(bench.case_config(BASE, "baseline", "ci"), 1,
                                        tmp_path_factory.mktemp("bench"))
    assert run is not None, error
    assert said == []   # the CI form renders within camsim's own render-noise budget
    return run


def test_opencv_estimate_scores_as_cv2_projects_the_truth(baseline_run):
    """The score of OpenCV's estimate against independent code: the truth (the default scene: no distortion) sends
    pixel (u, v) along K_t^-1 (u, v, 1); cv2.projectPoints through the estimate's K and coefficients puts it back;
    RMS of the distance over score's grid. And its fx z from the std OpenCV returned."""
    out = baseline_run.parent / "opencv.yml"
    path, extra = bench.calibrate_opencv(baseline_run, out)
    row = bench.record("baseline", 1, "opencv", bench.score_estimate(path, baseline_run), extra=extra)
    truth = json.loads((baseline_run / "truth" / "camera.json").read_text())
    assert not any(truth["dist"]), "the default scene's lens has no distortion"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    K, dist, std = (fs.getNode(k).mat() for k in ("camera_matrix", "distortion_coefficients",
                                                   "std_deviations_intrinsics"))
    fs.release()
    u, v, _ = score._grid((640, 480))
    rays = np.linalg.solve(np.asarray(truth["K"]), np.stack([u, v, np.ones_like(u)]).astype(np.float64)).T
    uv = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, dist)[0].reshape(-1, 2)
    rms = math.sqrt(np.mean(np.sum((uv - np.stack([u, v], 1)) ** 2, axis=1)))
    assert row["rms_px"] == pytest.approx(rms, abs=1e-6)
    assert row["parameters"]["fx"]["z"] == pytest.approx((K[0, 0] - truth["K"][0][0]) / std[0, 0], rel=1e-9)
    assert set(row["parameters"]) == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    assert row["reprojection_rms_px"] < 0.2   # the corners' own residual: the fit converged


def test_camsim_estimate_scores_as_the_run_compares_it(baseline_run):
    row = bench.record("baseline", 1, "camsim",
                       bench.score_estimate(baseline_run / "calibration" / "camera.json", baseline_run))
    own = {r["parameter"]: r for r in json.loads((baseline_run / "calibration" / "geometric.json").read_text())
           ["comparison"]}
    for name, p in row["parameters"].items():
        assert p["error"] == pytest.approx(own[name]["error"], abs=1e-9 * max(1.0, abs(own[name]["truth"])))
        assert p["std"] == pytest.approx(own[name]["std"], rel=1e-9)


def test_mrcal_calibrates_the_same_corners(baseline_run, monkeypatch):
    """mrcal (where .venv-mrcal has it) on camsim's corners: its noise estimate (per coordinate) is the corners'
    residual that camsim's fit sees too (camsim's rms_px is per corner, |r|: sqrt(2) of it; within 15 %: OPENCV8
    has more coefficients than camsim's model), and its fx lies within 4 of its own std of the truth."""
    python, why = bench.mrcal_python(str(MRCAL) if MRCAL.exists() else None)
    if python is None:
        pytest.skip(f"mrcal: {why}")
    path, extra = bench.calibrate_mrcal(baseline_run, baseline_run.parent / "mrcal", python)
    row = bench.record("baseline", 1, "mrcal", bench.score_estimate(path, baseline_run, extra["std"]))
    own = json.loads((baseline_run / "calibration" / "geometric.json").read_text())
    assert extra["observed_pixel_uncertainty_px"] == pytest.approx(own["rms_px"] / math.sqrt(2), rel=0.15)
    assert row["model"] == "rational" and abs(row["parameters"]["fx"]["z"]) < 4
    # camsim score of the .cameramodel: mrcal's own std where CAMSIM_MRCAL_PYTHON names mrcal's Python
    monkeypatch.setenv("CAMSIM_MRCAL_PYTHON", python)
    scored = score.score_file(path, baseline_run)["cameras"][0]
    assert scored["uncertainty"].startswith("std: mrcal's own")
    assert {r["parameter"]: r["std"] for r in scored["parameters"]} == pytest.approx(extra["std"], rel=1e-12)
    truth_model = score.score_file(baseline_run / "truth" / "camera.cameramodel", baseline_run)["cameras"][0]
    assert "holds no optimization_inputs" in truth_model["uncertainty"]
    monkeypatch.delenv("CAMSIM_MRCAL_PYTHON")
    scored = score.score_file(path, baseline_run)["cameras"][0]
    assert "set CAMSIM_MRCAL_PYTHON" in scored["uncertainty"] and all(math.isnan(r["std"]) for r in
                                                                         scored["parameters"])


def test_coverage_and_aggregate_count_as_a_loop_does():
    rng = np.random.default_rng(5)
    rows = []
    for case in ("baseline", "real_lens"):
        for seed in range(4):
            for tool in ("camsim", "opencv_fisheye"):
                z = rng.normal(0, 1.5, 5)
                params = {f"p{i}": {"error": float(z[i]), "std": 1.0 if tool == "camsim" else math.nan,
                                    "z": float(z[i]) if tool == "camsim" else math.nan} for i in range(5)}
                rows.append({"case": case, "seed": seed, "calibrator": tool, "error": "", "model": "k1k2",
                             "rms_px": float(seed + 1), "worst_corner_px": 2.0 * (seed + 1), "parameters": params})
    rows.append({"case": "baseline", "seed": 4, "calibrator": "camsim", "error": "ValueError: no board"})
    summaries = bench.aggregate(rows)
    s = next(s for s in summaries if s["case"] == "baseline" and s["calibrator"] == "camsim")
    zs = [p["z"] for r in rows if r["case"] == "baseline" and r["calibrator"] == "camsim" and not r["error"]
          for p in r["parameters"].values()]
    for k in (1, 2, 3):
        assert s["coverage"][str(k)] == sum(abs(z) <= k for z in zs) / len(zs)
    assert (s["seeds"], s["estimates"], s["median_rms_px"], s["worst_rms_px"]) == (5, 4, 2.5, 4.0)
    assert s["error"] == "ValueError: no board"
    real = next(s for s in summaries if s["case"] == "real_lens" and s["calibrator"] == "camsim")
    assert real["coverage"]["n"] == 0   # a fitted truth: no coverage
    pooled = bench.pooled_coverage(rows)
    assert pooled["camsim"]["n"] == len(zs) and pooled["opencv_fisheye"]["n"] == 0
    table = bench.table_markdown(summaries, pooled, {"mrcal": "not installed"})
    assert table.count("\n") == 4 and "2.5 (4) · " in table and "· 4/5" in table and "no std" in table


@pytest.mark.heavy
def test_the_benchmark_script_end_to_end(tmp_path):
    """The CI form: two cases, one seed each, every tool. On the 195 deg fisheye OpenCV's rectilinear fits break
    (far beyond the fisheye fits' error); on the baseline every tool that runs gives an estimate."""
    out = tmp_path / "bench"
    args = [sys.executable, str(ROOT / "benchmarks" / "calibrators.py"), "--out", str(out), "--size", "ci",
            "--seeds", "1", "--cases", "baseline,fisheye_195", "--mrcal-python", str(MRCAL)]
    done = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=1200)
    assert done.returncode == 0, done.stderr[-2000:]
    doc = json.loads((out / "results.json").read_text())
    assert {f.name for f in out.iterdir()} >= {"results.json", "results.csv", "table.md", "calibrators.png"}
    assert not (out / "work").exists()
    rows = {(r["case"], r["calibrator"]): r for r in doc["rows"]}
    mrcal_ok = bench.mrcal_python(str(MRCAL) if MRCAL.exists() else None)[0] is not None
    for tool in bench.CALIBRATORS:
        if tool != "mrcal" or mrcal_ok:
            assert not rows["baseline", tool]["error"], rows["baseline", tool]["error"]
    assert rows["fisheye_195", "camsim"]["model"] == "fisheye"
    assert rows["fisheye_195", "opencv"]["rms_px"] > 10 * rows["fisheye_195", "camsim"]["rms_px"]
    assert (out / "table.md").read_text().startswith("| case | camsim |")
    bad = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "calibrators.py"), "--out", str(tmp_path / "x"),
                          "--cases", "baseline,../etc"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "unknown case '../etc'" in bad.stderr and not (tmp_path / "x").exists()
