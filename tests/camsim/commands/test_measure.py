"""Inverse projection: pixel -> ray -> point on a plane against analytic answers, and on a rendered view of a
large checkerboard lying on the ground, whose corners are detected in the image and located in 3D with the
true and with the calibrated camera model; and the ``camsim measure`` command."""
from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from camsim.calibrate import projection
from camsim.calibrate.camera_model import CameraModel, View

K = np.array([[600.0, 0.0, 322.5], [0.0, 600.0, 237.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.25, 0.08, 0.0008, -0.0005, -0.01])
GROUND = projection.Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
BOARD = {"type": "checkerboard", "inner_corners": (7, 4), "square_mm": 200.0, "margin_squares": 1,
         "white_reflectance": 0.85, "black_reflectance": 0.04, "position_m": (0.0, 0.0, 0.0),
         "rotation_deg": (0.0, 0.0, 0.0)}
CAMERA_POSITION_M, LOOK_AT_M = (0.6, -2.8, -1.3), (0.6, 0.35, 0.0)   # 1.3 m above the ground (up is -z)


def _look_at(position, target):
    """R, t of a camera at ``position`` looking at ``target`` with the world's -z up in the image."""
    z = np.subtract(target, position) / np.linalg.norm(np.subtract(target, position))
    x = np.cross((0.0, 0.0, 1.0), z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ np.asarray(position)


def _distorted_model():
    R, t = _look_at(CAMERA_POSITION_M, LOOK_AT_M)
    return CameraModel((640, 480), K, DIST, [View("ground", R, t)])


def test_rays_and_plane_points_invert_the_projection():
    model = _distorted_model()
    rng = np.random.default_rng(2)
    world = np.c_[rng.uniform(-0.5, 1.7, 300), rng.uniform(-0.3, 1.2, 300), np.zeros(300)]
    pixels = model.project(world, 0)
    points, ranges = projection.pixels_to_plane(model, "ground", pixels, GROUND)
    assert np.abs(points - world).max() < 1e-9
    assert np.allclose(ranges, np.linalg.norm(world - CAMERA_POSITION_M, axis=1), atol=1e-9)
    origin, rays = projection.pixels_to_rays_world(model, "ground", pixels)
    assert np.allclose(origin, CAMERA_POSITION_M) and np.allclose(np.linalg.norm(rays, axis=1), 1.0)
    cam = projection.pixels_to_rays_camera(model, pixels)
    assert np.allclose(cam @ model.views[0].R, rays)   # d_w = R^T d_c
    # The principal point looks along the optical axis.
    assert np.allclose(projection.pixels_to_rays_camera(CameraModel((640, 480), K, np.zeros(5)),
                                                        K[:2, 2][None]), [[0, 0, 1]])


def test_plane_parsing_and_rays_that_miss():
    assert projection.Plane.parse("z=0") == GROUND
    assert projection.Plane.parse("y = 1.5") == projection.Plane((0.0, 1.5, 0.0), (0.0, 1.0, 0.0))
    assert projection.Plane.parse("0,0,1:0,1,1") == projection.Plane((0.0, 0.0, 1.0), (0.0, 1.0, 1.0))
    for bad in ("w=1", "1,2,3", "z=abc"):
        with pytest.raises(ValueError, match="--plane must be"):
            projection.Plane.parse(bad)
    with pytest.raises(ValueError, match="--plane must be"):
        projection.Plane.parse("1,2:3,4,5")
    with pytest.raises(ValueError, match="normal must not be zero"):
        projection.Plane.parse("0,0,0:0,0,0")
    # A ray going up (towards -z, away from the ground) and one parallel to it never meet it.
    points, lam = projection.intersect_plane(np.array([0.0, 0.0, -1.0]), np.array([[0, 0, -1.0], [1.0, 0, 0]]),
                                             GROUND)
    assert np.all(np.isnan(lam)) and np.all(np.isnan(points))
    assert np.allclose(projection.pairwise_distances(np.array([[0, 0, 0], [3.0, 4, 0]])), [[0, 5], [5, 0]])


@pytest.fixture(scope="module")
def ground_view(mi, small_run):
    """The CI calibration run's camera (same K), stopped down to f/8, 1.3 m above a 7x4 checkerboard of 20 cm
    squares lying on the ground 3.1-3.7 m away; rendered, exposed and developed like a run's views, corners
    detected in the linear gray image."""
    from camsim.calibrate.detect import detect_checkerboard
    from camsim import config
    from camsim.assemble import lens_of, sensor_of
    from camsim.optics import spectra
    from camsim.optics.targets import target_points_world
    from camsim.renderer import render, scene
    from camsim.sensor import isp

    cfg = config.load(small_run / "scene.yaml")
    base_lens = lens_of(cfg)
    lens = dataclasses.replace(base_lens, f_number=8.0)
    assert np.array_equal(lens.K, base_lens.K)
    sensor = sensor_of(cfg)
    wavelengths = spectra.wavelength_grid(cfg.render.wavelength_step_nm)
    weights, band_scale = sensor.bands(wavelengths)
    sc = scene.build(mi, {"illumination": cfg.illumination.model_dump(), "targets": [BOARD]}, wavelengths)
    R, t = _look_at(CAMERA_POSITION_M, LOOK_AT_M)
    cam = render.make_sensor(mi, lens, R, t, [(wavelengths, weights[:, c]) for c in range(weights.shape[1])], 16)
    integrals = render.render(mi, sc, cam, seed=11)
    frame = sensor.expose(integrals, band_scale, lens.irradiance_factor,
                          4 * cfg.sensor.exposure_time_s, np.random.default_rng(5), keep_electrons_mean=False)
    illum = spectra.illuminant_spd(cfg.illumination.illuminant, wavelengths, 1.0)
    wb = isp.illuminant_white_balance_gains(wavelengths, sensor.quantum_efficiency(wavelengths)[0], illum,
                                            sensor.channel_names)
    rgb = isp.develop(frame.dn, frame.cfa_pattern, frame.black_level_dn, frame.white_level_dn, wb_gains=wb,
                      channel_names=frame.channel_names)
    gray = np.clip(rgb.mean(axis=2) * 65535.0 + 0.5, 0, 65535).astype(np.uint16)
    corners = detect_checkerboard(gray, BOARD["inner_corners"])
    assert corners is not None, "the ground board was not detected"
    truth = CameraModel.read_json(small_run / "out" / "truth" / "camera.json")
    estimate = CameraModel.read_json(small_run / "out" / "calibration" / "camera.json")
    return {"corners": corners, "world": target_points_world(BOARD), "R": R, "t": t,
            "truth": CameraModel(truth.image_size, truth.K, truth.dist, [View("ground", R, t)]),
            "estimate": CameraModel(estimate.image_size, estimate.K, estimate.dist, [View("ground", R, t)])}


def _relative_errors(model, ground_view):
    points, ranges = projection.pixels_to_plane(model, "ground", ground_view["corners"], GROUND)
    true_ranges = np.linalg.norm(ground_view["world"] - CAMERA_POSITION_M, axis=1)
    return np.linalg.norm(points - ground_view["world"], axis=1) / true_ranges, points


def test_ground_points_recovered_with_the_true_model(ground_view):
    rel, points = _relative_errors(ground_view["truth"], ground_view)
    ranges = np.linalg.norm(ground_view["world"] - CAMERA_POSITION_M, axis=1)
    assert ranges.min() > 3.0 and ranges.max() > 3.6  # a few metres away
    assert np.all(np.abs(points[:, 2]) < 1e-12)         # on the plane
    assert rel.max() < 0.005, rel.max()
    true_d = projection.pairwise_distances(ground_view["world"])
    d = projection.pairwise_distances(points)
    far = true_d > 0.5
    assert np.abs(d[far] / true_d[far] - 1).max() < 0.005


def test_ground_points_with_the_calibrated_model(ground_view):
    """Calibrated intrinsics (the CI calibration run) with the rig's pose: reported; bounded by 1 %."""
    rel_true, _ = _relative_errors(ground_view["truth"], ground_view)
    rel_est, _ = _relative_errors(ground_view["estimate"], ground_view)
    print(f"\nground points, error / range: true model mean {rel_true.mean():.5f} max {rel_true.max():.5f}; "
          f"calibrated model mean {rel_est.mean():.5f} max {rel_est.max():.5f}")
    assert rel_est.max() < 0.01


def test_ground_points_with_a_pose_from_four_surveyed_marks(ground_view):
    """The usual field set-up: the pose comes from solvePnP on four surveyed marks (the board's outer inner
    corners) with the calibrated intrinsics; the other 24 corners are measured."""
    nx, ny = BOARD["inner_corners"]
    marks = np.array([0, nx - 1, nx * (ny - 1), nx * ny - 1])
    rest = np.setdiff1d(np.arange(nx * ny), marks)
    est = ground_view["estimate"]
    ok, rvec, tvec = cv2.solvePnP(ground_view["world"][marks], ground_view["corners"][marks], est.K, est.dist,
                                  flags=cv2.SOLVEPNP_IPPE)
    assert ok
    model = CameraModel(est.image_size, est.K, est.dist, [View("ground", cv2.Rodrigues(rvec)[0], tvec)])
    points, _ = projection.pixels_to_plane(model, "ground", ground_view["corners"][rest], GROUND)
    ranges = np.linalg.norm(ground_view["world"][rest] - CAMERA_POSITION_M, axis=1)
    rel = np.linalg.norm(points - ground_view["world"][rest], axis=1) / ranges
    print(f"\npose from 4 marks, calibrated intrinsics: error / range mean {rel.mean():.5f} max {rel.max():.5f}")
    assert rel.max() < 0.01


def test_measure_command(ground_view, tmp_path, capsys):
    from camsim.cli import main

    ground_view["truth"].write_json(tmp_path / "camera.json")
    pixels = ground_view["corners"][[0, 6, 27]]
    args = ["measure", "--camera", str(tmp_path / "camera.json"), "--view", "ground", "--pixels",
            *[f"{float(u)!r},{float(v)!r}" for u, v in pixels], "--json", str(tmp_path / "m.json"), "--csv", str(tmp_path / "m.csv")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "distances [m]" in out and "P2" in out
    data = json.loads((tmp_path / "m.json").read_text())
    expected, _ = projection.pixels_to_plane(ground_view["truth"], "ground", pixels, GROUND)
    assert np.allclose([p["position_m"] for p in data["points"]], expected, atol=1e-12)
    assert data["distances_m"][0][1] == pytest.approx(6 * 0.2, rel=0.005)   # corners 0 and 6: 1.2 m apart
    rows = (tmp_path / "m.csv").read_text().splitlines()
    assert rows[0].startswith("point,u_px,v_px,x_m,y_m,z_m,range_m,distance_to_P0_m") and len(rows) == 4


@pytest.mark.parametrize("extra, message", [
    (["--pixels", "10;20"], "--pixels: expected 'u,v'"),
    (["--pixels", "700,20"], "--pixels: (700.0, 20.0) is outside the 640x480 image"),
    (["--pixels", "10,20", "--view", "nope"], "view 'nope' is not in the camera model; views: ground"),
    (["--pixels", "10,20", "--plane", "q=1"], "--plane must be"),
])
def test_measure_command_bad_input(tmp_path, capsys, extra, message):
    from camsim.cli import main

    _distorted_model().write_json(tmp_path / "camera.json")
    assert main(["measure", "--camera", str(tmp_path / "camera.json")] + extra) == 2
    assert message in capsys.readouterr().err


def test_measure_command_single_view_default_and_a_ray_above_the_horizon(tmp_path, capsys):
    from camsim.cli import main

    R, t = _look_at((0.0, 0.0, -1.3), (0.0, 5.0, -1.3))   # looking level: the horizon runs through the centre
    CameraModel((640, 480), K, DIST, [View("level", R, t)]).write_json(tmp_path / "camera.json")
    assert main(["measure", "--camera", str(tmp_path / "camera.json"), "--pixels", "320,100", "320,400",
                 "--json", str(tmp_path / "m.json")]) == 0
    assert "ray misses the plane" in capsys.readouterr().out
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["points"][0]["range_m"] is None and data["points"][0]["position_m"] == [None, None, None]
    # 162.5 px below the principal point: the ray dips atan(y) below the horizon, y undistorted from v.
    y = projection.undistort_pixels(CameraModel((640, 480), K, DIST), np.array([[320.0, 400.0]]))[0, 1]
    assert data["points"][1]["position_m"][1] == pytest.approx(1.3 / y, rel=1e-9)
