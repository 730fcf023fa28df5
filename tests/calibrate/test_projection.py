"""Inverse projection (calibrate.projection): pixel -> ray -> point on a plane against analytic answers, and on a
rendered view of a large checkerboard lying on the ground, whose corners are detected in the image and located in
3D with the true and with the calibrated camera model."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from camsim.calibrate import projection
from camsim.calibrate.camera_model import CameraModel, View

from projection_support import BOARD, CAMERA_POSITION_M, GROUND, K, distorted_model, ground_view  # noqa: F401 (fixture)


def test_rays_and_plane_points_invert_the_projection():
    model = distorted_model()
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
