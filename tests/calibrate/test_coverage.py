"""`camsim calibrate coverage` in bounded form: a 640x480 version of the default camera, 6 views, re-rendered
and re-exposed in every trial; the pooled coverage fractions must lie within the binomial bounds of that many
trials (calibrate.coverage.binomial_bounds, the trials as the independent draws), the spread of the estimates
must match the reported std, and the predicted projection uncertainty the actual error."""
import json
from pathlib import Path

import numpy as np
import pytest

from camsim.calibrate import coverage
from camsim.cli import main

ROOT = Path(__file__).resolve().parents[2]
TRIALS = 12
CONFIG = """name: coverage_ci
seed: 3
camera: {resolution: [640, 480], pixel_pitch_um: 7.5, focal_length_mm: 8.0, f_number: 4.0, focus_distance_m: 0.6,
         circle_of_confusion_um: 15}
sensor: {exposure_time_s: 0.01, full_well_e: 10000, read_noise_e: 4.0}
targets: [{type: checkerboard, inner_corners: [9, 6], square_mm: 25, margin_squares: 1}]
views: {generate: {count: 6, distance_m: [0.35, 0.6], max_tilt_deg: 45, look_at_jitter_m: 0.06, margin_px: 5}}
render: {spp: 8}
calibration: {model: k1k2}
"""


@pytest.mark.heavy
def test_coverage_command_bounded(tmp_path, capsys):
    cfg = tmp_path / "coverage.yaml"
    cfg.write_text(CONFIG)
    out = tmp_path / "out"
    assert main(["calibrate", "coverage", str(cfg), "--trials", str(TRIALS), "--out", str(out), "--quiet",
                 "--new-poses"]) == 0
    text = capsys.readouterr().out
    assert "shared between trials: nothing (each trial is the config with its own seed" in text
    data = json.loads((out / "coverage.json").read_text())
    assert (out / "coverage.png").is_file() and (out / "coverage.txt").read_text().strip() in text
    agg = data["aggregate"]
    assert agg["trials"] == TRIALS and data["model"] == "k1k2"
    # independent binomial bounds, recomputed here from scipy for this N
    from scipy.stats import binom

    for level, p in coverage.EXPECTED.items():
        lo, hi = binom.ppf(0.001, TRIALS, p) / TRIALS, binom.isf(0.001, TRIALS, p) / TRIALS
        assert lo <= agg["pooled"]["fractions"][f"{level:g}"] <= hi, (level, agg["pooled"])
    # spread of T estimates over the reported std: relative standard error 1 / sqrt(2 (T - 1)); a 4-sigma band
    # pooled over the 6 intrinsics as their geometric mean (each alone would be too loose to say much)
    ratios = np.array([p["spread_ratio"] for p in agg["parameters"].values()])
    assert abs(np.exp(np.mean(np.log(ratios))) - 1) < 4 / np.sqrt(2 * (TRIALS - 1)), ratios
    for key, p in agg["projection"].items():
        assert 1 / 1.5 < p["ratio"] < 1.5, (key, p)
    # New poses every trial: no intrinsic keeps an offset; the mean of T unit normals has std 1 / sqrt(T)
    z = {n: [r["parameters"][n]["z"] for r in data["records"]] for n in data["records"][0]["parameters"]}
    for name, values in z.items():
        assert abs(np.mean(values)) < 4 / np.sqrt(len(values)), (name, np.mean(values))
