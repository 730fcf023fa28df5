"""A run with a ChArUco board: generated views aiming for image coverage with partly visible boards, the corners
file (detected against true, ids), the exports of the truth, and the calibration from the partial views."""
from __future__ import annotations

import csv
import json

import numpy as np
import yaml

from camsim.calibrate import exports
from conftest import write_config


def _config(**extra):
    cfg = {"name": "charuco_ci", "seed": 5, "camera": {"resolution": [640, 480], "pixel_pitch_um": 7.5},
           "sensor": {"exposure_time_s": 0.01},
           "targets": [{"type": "charuco", "squares": [10, 7], "square_mm": 25, "marker_mm": 18.75}],
           "views": {"generate": {"count": 6, "coverage": True, "min_visible_fraction": 0.4,
                                  "distance_m": [0.35, 0.55]}},
           # two passes of 16: the fewest from which render.sampler auto stratifies (multijitter); passes of 4 render
           # with the independent sampler, whose edge noise puts some views' corners past 0.2 px RMS
           "render": {"spp": 32}, "output": {"dng": False}}
    cfg.update(extra)
    return cfg


def test_charuco_run_writes_corners_exports_and_calibrates_from_partial_views(tmp_path):
    from camsim.cli import main

    out = tmp_path / "run"
    assert main(["run", str(write_config(tmp_path / "c.yaml", _config())), "--out", str(out), "--quiet",
                 "--no-cache"]) == 0
    rec = json.loads((out / "calibration" / "corners.json").read_text())
    truth = json.loads((out / "truth" / "camera.json").read_text())
    K = np.array(truth["K"])
    partial = 0
    for view in rec["views"]:
        det = view["detected"]
        assert det is not None, view["name"]
        true = dict(zip(view["true"]["ids"], map(np.array, view["true"]["uv"])))
        assert set(det["ids"]) <= set(true), "a detected id is not truly visible"
        err = np.array([np.linalg.norm(np.array(uv) - true[i]) for i, uv in zip(det["ids"], det["uv"])])
        assert np.sqrt((err ** 2).mean()) < 0.2 and err.max() < 0.8, (view["name"], err.max())
        partial += len(true) < 54
    assert partial >= 1, "no view with the board cut by the border"
    assert rec["coverage"]["fraction"] >= 0.6
    rows = list(csv.DictReader((out / "calibration" / "corners.csv").open()))
    assert {r["view"] for r in rows} == {v["name"] for v in rec["views"]}
    # exports of the truth read back with the consumers' conventions (tests/calibrate/test_exports.py)
    (_, (model, w, h, params)), = exports.read_colmap_cameras_txt((out / "truth" / "cameras.txt").read_text()).items()
    assert (model, w, h) == ("OPENCV", 640, 480) and params[2] == K[0, 2] + 0.5
    cam = yaml.safe_load((out / "truth" / "camchain.yaml").read_text())["cam0"]
    assert cam["intrinsics"] == [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
    assert exports.read_mrcal_text((out / "truth" / "camera.cameramodel").read_text())["intrinsics"][:4] == \
        [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
    # The calibration core on the partial views: camsim's own std, compared with the truth like a checkerboard's.
    est = json.loads((out / "calibration" / "camera.json").read_text())
    assert np.abs(np.array(est["K"]) - K).max() < 2.0, est["K"]
    rows = {r["parameter"]: r for r in json.loads((out / "calibration" / "geometric.json").read_text())["comparison"]}
    for name in ("fx", "fy", "cx", "cy"):  # the truth within 4 of camsim's own std
        assert rows[name]["std"] > 0 and abs(rows[name]["truth"] - rows[name]["estimate"]) < 4 * rows[name]["std"]
