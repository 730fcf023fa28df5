"""The shipped lab scene (scenes/lab_bench.yaml: camsim's board and ColorChecker on a path-traced lab bench,
scenes/lab/lab_bench.xml with its mesh scenes/lab/mug.obj) at CI size, end to end.

The CI version is the shipped one (640x480 pixels of 7.5 um) with 8 of the 20 generated views and a fixed 72 spp
(two passes of 36, the fewest that render.sampler auto path traces with multijitter) instead of spp: auto's up to
512. The run must calibrate to the default scene's bars: fx within 0.2 % of the truth, cx and cy within 1 px, the
truth's projection within 0.05 px RMS of the detected corners; and its per-pixel truth must put the board where the
truth's camera sees it. Measured here (seed 7, 2 cores, render 250 s against 201 s for 16 views of 32 spp at
4f4d3d9): fx -0.031 % (-1.46 std), cx -0.05 px, cy -0.05 px, truth reprojection 0.035 px, render noise 0.50 x the
photon shot-noise variance at mid-grey.
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from camsim.cli import main

import yaml

from conftest import ROOT, assert_default_bars, with_overrides, write_config

SCENE = "lab_bench.yaml"
VIEWS = 8


def _ci_config(**overrides) -> dict:
    cfg = with_overrides(yaml.safe_load((ROOT / "scenes" / SCENE).read_text()), overrides)
    # scene.file is relative to the shipped config's folder; the CI copy is written elsewhere.
    cfg["scene"]["file"] = str(ROOT / "scenes" / cfg["scene"]["file"])
    return cfg


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("lab_run")
    cfg = _ci_config(**{"name": "ci_lab_bench", "views.generate.count": VIEWS, "render.spp": 72})
    config = write_config(work / SCENE, cfg)
    assert main(["run", str(config), "--out", str(work / "out"), "--quiet"]) == 0
    return work / "out"


@pytest.mark.heavy
def test_lab_scene_calibrates_to_the_default_bars(lab_run):
    """The default scene's bars (conftest.assert_default_bars), the truth's projection within 0.05 px RMS of the
    detected corners, every view calibrated."""
    assert json.loads((lab_run / "status.json").read_text()) == {"status": "ok"}
    data = assert_default_bars(lab_run)
    assert data["truth_reprojection_rms_px"] < 0.05, data["truth_reprojection_rms_px"]
    # every view calibrated (the objects round the board hide none of its squares in these views)
    assert len(data["views"]) == VIEWS and not data["outliers"]

    # The lights were scaled to the meter's 500 lux, and the scene's own record says how.
    scene = json.loads((lab_run / "render" / "scene.json").read_text())
    assert scene["integrator"] == "path" and scene["source"].endswith("lab_bench.xml")
    meter = scene["meter"]
    assert meter["requested_lux"] == 500
    assert meter["scale"] * meter["measured_unscaled_lux"] == pytest.approx(500, rel=1e-9)
    assert scene["emission_scale"] == meter["scale"]
    assert (lab_run / "truth" / "colorchecker.json").is_file()


def _read_truth(path: Path) -> dict[str, np.ndarray]:
    import OpenEXR

    return {name: np.asarray(ch.pixels, np.float64) for name, ch in OpenEXR.File(str(path)).channels().items()}


def _bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    u, v = uv[:, 0], uv[:, 1]
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    return ((1 - fu) * (1 - fv) * image[v0, u0] + fu * (1 - fv) * image[v0, u0 + 1]
            + (1 - fu) * fv * image[v0 + 1, u0] + fu * fv * image[v0 + 1, u0 + 1])


@pytest.mark.heavy
def test_lab_truth_depth_is_the_board_plane(lab_run):
    """truth/view_000_truth.exr at the board's corners: the depth map (z in the OpenCV camera frame, chief ray
    through each pixel centre) equals (R X + t)_z of each corner X (truth/camera.json), within 1e-3 relative
    (interpolated at the corner's projection); at the pixel centres next to the corners it equals the depth of
    the board plane along their chief rays within float32 precision, with the board's normal, one shape."""
    exr = lab_run / "truth" / "view_000_truth.exr"
    assert exr.is_file()
    maps = _read_truth(exr)
    model = json.loads((lab_run / "truth" / "camera.json").read_text())
    K, dist = np.array(model["K"]), np.array(model["dist"])
    view = next(v for v in model["views"] if v["name"] == "view_000")
    R, t = np.array(view["R"]), np.array(view["t"])
    nx, ny = model["board"]["inner_corners"]
    s = model["board"]["square_mm"] * 1e-3
    assert model["board"]["position_m"] == [0, 0, 0] and model["board"]["rotation_deg"] == [0, 0, 0]
    j, i = np.mgrid[0:ny, 0:nx]
    X = np.stack([i.ravel() * s, j.ravel() * s, np.zeros(nx * ny)], axis=1)   # board frame = world frame
    Xc = X @ R.T + t
    uv = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, dist)[0].reshape(-1, 2)
    h, w = maps["depth.Z"].shape
    assert (w, h) == tuple(model["image_size"])
    assert np.all((uv >= 1) & (uv <= [w - 2, h - 2]))

    depth = maps["depth.Z"]
    np.testing.assert_allclose(_bilinear(depth, uv), Xc[:, 2], rtol=1e-3)

    # At the four pixel centres round each corner: the plane n . X_c = d of the board (n = R (0, 0, -1), its
    # face towards the camera) along the chief ray K^-1 (u, v, 1) (no distortion in this scene).
    assert not np.any(dist)
    n = R @ np.array([0.0, 0.0, -1.0])
    d = n @ t
    pix = np.concatenate([np.floor(uv) + offset for offset in ([0, 0], [1, 0], [0, 1], [1, 1])]).astype(int)
    rays = np.c_[(pix[:, 0] - K[0, 2]) / K[0, 0], (pix[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(pix))]
    plane_depth = d / (rays @ n)
    got = depth[pix[:, 1], pix[:, 0]]
    np.testing.assert_allclose(got, plane_depth, rtol=2e-6)
    normal = np.stack([maps[f"normal.{c}"][pix[:, 1], pix[:, 0]] for c in "XYZ"], axis=1)
    np.testing.assert_allclose(normal, np.broadcast_to(n, normal.shape), atol=1e-5)
    shapes = maps["shape.index"][pix[:, 1], pix[:, 0]]
    assert np.all(shapes == shapes[0]) and shapes[0] >= 0
    # Round the board the view sees the table (another shape; the views look down, so every pixel hits a surface).
    assert np.isfinite(depth).all() and np.any(maps["shape.index"] != shapes[0])


def test_lab_scene_validates_and_its_sensor_gives_a_view(tmp_path, capsys):
    """The shipped config validates without warnings; with scene.camera_from_scene the XML's thin-lens sensor
    gives the one view (its pose, and its focus distance when the config sets none)."""
    import camsim

    assert main(["validate", str(ROOT / "scenes" / SCENE)]) == 0
    assert "warning" not in capsys.readouterr().err

    cfg = _ci_config()
    del cfg["views"], cfg["camera"]["focus_distance_m"]
    cfg["scene"]["camera_from_scene"] = True
    cfg["calibration"]["enabled"] = False
    asm = camsim.assembly(camsim.load(cfg))
    assert [v.name for v in asm.views] == ["view_000"]
    R, t = asm.views[0].R, asm.views[0].t
    origin, target = np.array([0.35, 0.55, -0.5]), np.array([0.1, 0.0625, 0.0])   # the XML's lookat
    np.testing.assert_allclose(-R.T @ t, origin, atol=1e-5)
    forward = (target - origin) / np.linalg.norm(target - origin)
    np.testing.assert_allclose(R[2], forward, atol=1e-5)
    assert R[1] @ np.array([0.0, 0.0, -1.0]) < 0   # world up (-z) is up in the image (OpenCV y down)
    assert asm.lens.focus_distance_m == pytest.approx(0.742, rel=1e-6)
