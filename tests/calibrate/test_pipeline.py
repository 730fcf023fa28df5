"""calibrate without photos: synthetic corners and a checkerboard image drawn with numpy."""
import json

import cv2
import numpy as np
import pytest

from camsim.calibrate.camera_model import CameraModel
from camsim.calibrate.compare import compare, format_table, projection_rms
from camsim.calibrate.detect import canonical_corner_order, detect_checkerboard
from camsim.calibrate.geometric import board_object_points, flag_outliers
from camsim.calibrate.images import load_gray
from camsim.calibrate.pipeline import calibrate_detections

from calibration_support import DIST_TRUE, K_TRUE, PATTERN, SIZE, SQUARE_M, model_with_everything, synthetic_views

def test_recovers_synthetic_camera_within_3_sigma():
    truth, corners = synthetic_views()
    noise_px = 0.1
    rng = np.random.default_rng(1)
    noisy = [c + rng.normal(0, noise_px, c.shape) for c in corners]
    run = calibrate_detections(noisy, SIZE, PATTERN, SQUARE_M * 1e3, names=[v.name for v in truth.views],
                               truth=truth)
    # Errors computed here against the known K_TRUE, DIST_TRUE over the estimate's own std, not read from
    # calibrate.compare's rows; the rows must agree with them (the same float64 subtraction and division).
    res = run.result
    estimate = np.r_[res.K[0, 0], res.K[1, 1], res.K[0, 2], res.K[1, 2], res.dist]
    error = estimate - np.r_[K_TRUE[0, 0], K_TRUE[1, 1], K_TRUE[0, 2], K_TRUE[1, 2], DIST_TRUE]
    z = error / res.std_intrinsics
    assert np.all(np.abs(z) < 3), z
    for row, name, e, value in zip(run.rows[:9], ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"), error, z):
        assert row.parameter == name
        assert row.error == pytest.approx(e, rel=1e-12, abs=1e-15), row
        assert row.error_over_std == pytest.approx(value, rel=1e-12, abs=1e-12), row
    # Per-corner RMS of 2-D Gaussian noise, less the degrees of freedom the fit absorbs.
    n_obs = 2 * sum(len(c) for c in corners)
    n_par = 9 + 6 * len(corners)
    expected = noise_px * np.sqrt(2 * (n_obs - n_par) / n_obs)
    assert abs(run.result.rms_px - expected) < 0.05 * expected
    # Poses within 4 of their std per component (96 of them; 3 would be exceeded by chance ~25 % of the time).
    t_true = np.array([v.t for v in truth.views])
    assert np.all(np.abs(res.t - t_true) < 4 * res.std_t)
    angle_rad = [np.linalg.norm(cv2.Rodrigues(R @ v.R.T)[0]) for R, v in zip(res.R, truth.views)]
    assert np.all(angle_rad < 4 * np.linalg.norm(res.std_rvecs, axis=1))
    # The same camera ray lands ~std(fx, cx, cy) apart (0.6 px here): no pose is re-fitted in the comparison.
    assert 0 < run.projection_rms_px < 3 * res.std_intrinsics[:4].max()
    assert not run.result.outliers.any()


def test_compare_identical_is_zero_and_projection_rms_sees_perturbation():
    truth, _ = synthetic_views(3)
    rows = compare(truth, truth)
    assert all(r.error == 0 for r in rows)
    assert projection_rms(truth, truth) == 0.0
    perturbed = CameraModel(SIZE, K_TRUE + np.diag([0.5, 0.5, 0]), DIST_TRUE, truth.views)
    assert projection_rms(perturbed, truth) > 0.1
    # fx up by 1 % and k1 compensating: small single-parameter story, still a visible projection difference.
    K = K_TRUE.copy()
    K[0, 0] *= 1.01
    assert projection_rms(CameraModel(SIZE, K, DIST_TRUE + [0.02, 0, 0, 0, 0]), truth) > 0.5
    table = format_table(rows)
    assert table.splitlines()[0].split(" | ")[0].strip() == "parameter"
    assert "error/std" in table.splitlines()[0] and len(table.splitlines()) == len(rows) + 2


def test_camera_json_round_trip_is_exact_and_byte_identical(tmp_path):
    model = model_with_everything()
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    model.write_json(a)
    back = CameraModel.read_json(a)
    assert back.to_dict() == model.to_dict()
    np.testing.assert_array_equal(back.K, model.K)
    np.testing.assert_array_equal(back.dist, model.dist)
    for v, w in zip(back.views, model.views):
        np.testing.assert_array_equal(v.R, w.R)
        np.testing.assert_array_equal(v.t, w.t)
    back.write_json(b)
    assert a.read_bytes() == b.read_bytes()
    model.write_json(a)
    assert a.read_bytes() == b.read_bytes()
    assert list(json.loads(a.read_text())) == sorted(json.loads(a.read_text()))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]  # no temporaries left behind


def test_camera_json_bad_input_names_the_problem(tmp_path):
    d = model_with_everything().to_dict()
    with pytest.raises(ValueError, match="focal_length"):
        CameraModel.from_dict({**d, "focal_length": 8})
    with pytest.raises(ValueError, match="dist"):
        CameraModel.from_dict({**d, "dist": [0.1, 0.2]})
    with pytest.raises(ValueError, match="missing"):
        CameraModel.from_dict({k: v for k, v in d.items() if k != "K"})


def test_opencv_yaml_reads_back(tmp_path):
    model = model_with_everything()
    path = tmp_path / "camera.yml"
    model.write_opencv_yaml(path, extra={"avg_reprojection_error": 0.25})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.yml"]  # no temporary left behind
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), model.K)
    np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().reshape(-1), model.dist)
    ext = fs.getNode("extrinsic_parameters").mat()
    np.testing.assert_allclose(ext[:, 3:], [v.t for v in model.views])
    np.testing.assert_allclose(cv2.Rodrigues(ext[1, :3])[0], model.views[1].R, atol=1e-12)
    assert fs.getNode("square_size").real() == 0.025 and fs.getNode("avg_reprojection_error").real() == 0.25
    assert fs.getNode("image_width").real() == SIZE[0]
    fs.release()
    np.testing.assert_allclose(model.project(board_object_points(PATTERN, SQUARE_M), 0),
                               cv2.projectPoints(board_object_points(PATTERN, SQUARE_M).astype(float),
                                                 model.views[0].rvec, model.views[0].t, model.K, model.dist)[0]
                               .reshape(-1, 2))


def test_outlier_rule_on_opencv_published_per_view_errors():
    published = [0.1930, 1.1820, 0.1732, 0.1934, 0.1596, 0.1797, 0.2310, 0.2420, 0.2963, 0.1672, 0.2020,
                 0.3810, 0.1744]
    assert np.flatnonzero(flag_outliers(published)).tolist() == [1]


# -- detection on a drawn checkerboard -------------------------------------------------------------------------

IMG_W, IMG_H = 400, 300


def board_homography():
    """Board coordinates in squares (origin at the board's outer corner next to black square (0, 0)) -> px."""
    nx, ny = PATTERN
    board = np.float32([[0, 0], [nx + 1, 0], [nx + 1, ny + 1], [0, ny + 1]])
    image = np.float32([[70, 62], [328, 48], [342, 238], [58, 226]])  # mild perspective and rotation
    return cv2.getPerspectiveTransform(board, image)


def draw_board(ss=8) -> np.ndarray:
    """Checkerboard with square (a, b) black when a + b is even, on white paper, rendered by averaging
    ss x ss point samples per pixel (OpenCV convention: pixel x covers [x - 0.5, x + 0.5])."""
    nx, ny = PATTERN
    Hinv = np.linalg.inv(board_homography())
    s = (np.arange(IMG_W * ss) + 0.5) / ss - 0.5
    u, v = np.meshgrid(s, (np.arange(IMG_H * ss) + 0.5) / ss - 0.5)
    p = Hinv @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    bx, by = p[0] / p[2], p[1] / p[2]
    inside = (bx >= 0) & (bx < nx + 1) & (by >= 0) & (by < ny + 1)
    black = inside & ((np.floor(bx) + np.floor(by)) % 2 == 0)
    fine = np.where(black, 0.1, 0.9).reshape(IMG_H * ss, IMG_W * ss)
    img = fine.reshape(IMG_H, ss, IMG_W, ss).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), 0.7)   # a little optics; symmetric, so corners do not move
    return np.round(img * 255).astype(np.uint8)


def true_corners() -> np.ndarray:
    nx, ny = PATTERN
    j, i = np.mgrid[0:ny, 0:nx]
    return cv2.perspectiveTransform(np.stack([i.ravel() + 1.0, j.ravel() + 1.0], 1)[None], board_homography())[0]


@pytest.fixture(scope="module")
def board_image():
    return draw_board()




@pytest.mark.parametrize("method", ["sb", "classic"])
def test_detection_canonical_order_survives_180_degree_turn(board_image, method):
    truth = true_corners()
    found = detect_checkerboard(board_image, PATTERN, method)
    assert found is not None and found.shape == (54, 2) and found.dtype == np.float64
    # Measured largest errors: SB 0.11 px, classic 0.075 px. The mean error checks the pixel convention.
    assert np.abs((found - truth).mean(axis=0)).max() < 0.02
    assert np.abs(found - truth).max() < 0.15
    turned = detect_checkerboard(np.ascontiguousarray(board_image[::-1, ::-1]), PATTERN, method)
    assert turned is not None
    # The same physical corner comes first: un-turn the coordinates and compare point by point.
    np.testing.assert_allclose((IMG_W - 1, IMG_H - 1) - turned, truth, atol=0.15)
    found16 = detect_checkerboard(board_image.astype(np.uint16) * 257, PATTERN, method)
    np.testing.assert_allclose(found16, found, atol=0.05)


def test_canonical_order_from_any_detector_order(board_image):
    nx, ny = PATTERN
    truth = true_corners()
    grid = truth.reshape(ny, nx, 2)
    orders = {
        "reversed": truth[::-1],
        "transposed": grid.transpose(1, 0, 2).reshape(-1, 2),              # rows of ny corners
        "transposed reversed": grid.transpose(1, 0, 2).reshape(-1, 2)[::-1],
        "mirrored": grid[:, ::-1].reshape(-1, 2),
        "flipped rows": grid[::-1].reshape(-1, 2),
    }
    for name, pts in orders.items():
        np.testing.assert_array_equal(canonical_corner_order(pts, PATTERN, board_image), truth, err_msg=name)


def test_colour_symmetric_board_puts_first_row_on_top():
    nx, ny = 8, 6     # nx + ny even: a 180-degree turn maps the board onto itself, colours included
    j, i = np.mgrid[0:ny, 0:nx]
    grid = np.stack([100 + 20.0 * i.ravel(), 50 + 20.0 * j.ravel()], 1)
    blank = np.zeros((300, 400), np.uint8)
    np.testing.assert_array_equal(canonical_corner_order(grid[::-1], (nx, ny), blank), grid)


def test_no_board_gives_none():
    assert detect_checkerboard(np.full((120, 160), 128, np.uint8), PATTERN) is None


def test_load_gray(tmp_path, board_image):
    png16 = tmp_path / "board.png"
    cv2.imwrite(str(png16), board_image.astype(np.uint16) * 257)
    img = load_gray(png16)
    assert img.dtype == np.uint16 and img.shape == board_image.shape
    jpg = tmp_path / "colour.jpg"
    cv2.imwrite(str(jpg), np.dstack([board_image] * 3))
    assert load_gray(jpg).dtype == np.uint8 and load_gray(jpg).ndim == 2
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="broken.jpg.*allowed"):
        load_gray(bad)
    gif, dng = tmp_path / "x.gif", tmp_path / "x.dng"
    gif.write_bytes(b"GIF89a")
    dng.write_bytes(bytes(64))
    with pytest.raises(ValueError, match="unsupported"):
        load_gray(gif)
    with pytest.raises(ValueError, match="cannot be read as a camera raw"):
        load_gray(dng)
    with pytest.raises(ValueError, match="no such file"):
        load_gray(tmp_path / "missing.png")


def test_too_few_views_is_a_clear_error():
    _, corners = synthetic_views(3)
    with pytest.raises(ValueError, match="found in 2 of 3 views.*view_001"):
        calibrate_detections([corners[0], None, corners[2]], SIZE, PATTERN, 25.0)
