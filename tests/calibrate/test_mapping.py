"""Image mapping against analytic answers: a distorted line grid is straight after undistortion, backward mapping
leaves no holes and forward mapping does, the look-up table sends pinhole projections to the distorted ones,
identity maps, rectification with alpha, affine warps; and the ``camsim undistort`` command."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from camsim.calibrate import lines, mapping, projection
from camsim.calibrate.camera_model import CameraModel

W, H = 640, 480
# A wide machine-vision lens: about 10 % barrel at the image corner (40 px), slight decentring.
K = np.array([[600.0, 0.0, 322.5], [0.0, 600.0, 237.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.25, 0.08, 0.0008, -0.0005, -0.01])
SPACING_PX, WIDTH_PX, ANGLE_DEG, CONTRAST = 32.0, 3.0, 2.0, 0.9


@pytest.fixture(scope="module")
def model():
    return CameraModel((W, H), K, DIST)


def _bar(d, width):
    """Box-filtered coverage of a bar of ``width`` px by a 1 px pixel at distance d from the bar's centre."""
    return np.clip(np.minimum(d + 0.5, width / 2) - np.maximum(d - 0.5, -width / 2), 0.0, None)


def _grid_rows_cols(u, v):
    """Rotated-frame coordinates (s along the grid's columns, r along its rows) of ideal pixels."""
    a = np.radians(ANGLE_DEG)
    du, dv = u - W / 2, v - H / 2
    return du * np.cos(a) + dv * np.sin(a), -du * np.sin(a) + dv * np.cos(a)


def _grid(u, v):
    """Pinhole image of dark ink lines (every SPACING_PX px, WIDTH_PX wide, grid turned by ANGLE_DEG) on white:
    the union of the lines covers 1 - (1 - h)(1 - v)."""
    s, r = _grid_rows_cols(u, v)
    ds = (s + SPACING_PX / 2) % SPACING_PX - SPACING_PX / 2
    dr = (r + SPACING_PX / 2) % SPACING_PX - SPACING_PX / 2
    return (1 - CONTRAST * _bar(ds, WIDTH_PX)) * (1 - CONTRAST * _bar(dr, WIDTH_PX))


def _grid_crossings():
    """Ideal pixel positions of the grid's crossings."""
    a = np.radians(ANGLE_DEG)
    k = np.arange(-12, 13) * SPACING_PX
    s, r = (m.ravel() for m in np.meshgrid(k, k))
    return np.stack([W / 2 + s * np.cos(a) - r * np.sin(a), H / 2 + s * np.sin(a) + r * np.cos(a)], axis=1)


@pytest.fixture(scope="module")
def distorted_grid(model):
    """What the distorted camera records: each of 2x2 samples per pixel is sent through the exact inverse of
    the distortion (undistortPoints to convergence) to the pinhole image; 16-bit."""
    o = np.array([-0.25, 0.25])
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    acc = np.zeros((H, W))
    for oy in o:
        for ox in o:
            ideal = projection.undistort_pixels(model, np.stack([(u + ox).ravel(), (v + oy).ravel()], 1), K)
            acc += _grid(ideal[:, 0], ideal[:, 1]).reshape(H, W)
    return np.rint(acc / 4 * 65535).astype(np.uint16)


@pytest.fixture(scope="module")
def lut(model):
    return mapping.undistort_map(model)


def _inner_valid(lut, margin_px=5):
    return cv2.erode(lut.valid.astype(np.uint8), np.ones((2 * margin_px + 1,) * 2, np.uint8)).astype(bool)


def test_line_measure_on_the_pinhole_image_is_straight():
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    result = lines.straightness(_grid(u, v))
    assert len(result.lines) >= 30
    assert result.max_deviation_px < 0.05  # the detector's own floor on a sharp, box-filtered grid


@pytest.mark.parametrize("interpolation", ["bilinear", "bicubic", "lanczos"])
def test_distorted_grid_lines_are_straight_after_undistortion(distorted_grid, lut, interpolation):
    before = lines.straightness(distorted_grid)
    after = lines.straightness(lut.apply(distorted_grid, interpolation), mask=_inner_valid(lut))
    assert before.max_deviation_px > 5.0  # the barrel lens bends the outer lines by several pixels
    assert len(after.lines) >= 30 and sum(len(l.points) for l in after.lines) > 10000
    assert after.max_deviation_px < 0.1, after.max_deviation_px


def test_nearest_interpolation_is_visibly_worse(distorted_grid, lut):
    nearest = lines.straightness(lut.apply(distorted_grid, "nearest"), mask=_inner_valid(lut))
    bilinear = lines.straightness(lut.apply(distorted_grid, "bilinear"), mask=_inner_valid(lut))
    assert nearest.rms_deviation_px > 3 * bilinear.rms_deviation_px


def test_undistorted_grid_crossings_are_the_pinhole_projection(distorted_grid, lut):
    """Crossings of the fitted lines of the undistorted image against the ideal (pinhole) crossings, where
    the crossing is in the measured part of the image (not extrapolated from a short line piece)."""
    inner = _inner_valid(lut)
    result = lines.straightness(lut.apply(distorted_grid, "bilinear"), mask=inner)
    horizontal = [l for l in result.lines if abs(l.direction[0]) > abs(l.direction[1])]
    vertical = [l for l in result.lines if abs(l.direction[0]) <= abs(l.direction[1])]
    truth = _grid_crossings()
    errors = []
    for a in horizontal:
        for b in vertical:
            # centre_a + s dir_a = centre_b + r dir_b
            s, _ = np.linalg.solve(np.stack([a.direction, -b.direction], 1), b.centre - a.centre)
            p = a.centre + s * a.direction
            u, v = np.rint(p).astype(int)
            if 0 <= u < W and 0 <= v < H and inner[v, u]:
                errors.append(np.min(np.linalg.norm(truth - p, axis=1)))
    errors = np.array(errors)
    assert len(errors) > 200
    assert errors.max() < 0.05, errors.max()


def test_lut_sends_pinhole_projections_to_distorted_ones(model, lut):
    """World points: the map at their pinhole projection holds their distorted projection (within 0.05 px,
    float32 map interpolated bilinearly); undistorting the distorted projection gives the pinhole one."""
    rng = np.random.default_rng(1)
    pts = np.c_[rng.uniform(-0.5, 0.5, (400, 2)), rng.uniform(0.8, 1.2, 400)]
    zero = np.zeros(3)
    distorted = cv2.projectPoints(pts, zero, zero, K, DIST)[0].reshape(-1, 2)
    pinhole = cv2.projectPoints(pts, zero, zero, K, np.zeros(5))[0].reshape(-1, 2)
    inside = np.all((distorted >= 0) & (distorted <= [W - 1, H - 1]), axis=1) & \
        np.all((pinhole >= 0) & (pinhole <= [W - 2, H - 2]), axis=1)
    p = pinhole[inside].astype(np.float32).reshape(-1, 1, 2)
    looked_up = np.stack([cv2.remap(m, p[..., 0], p[..., 1], cv2.INTER_LINEAR).reshape(-1)
                          for m in (lut.map_x, lut.map_y)], 1)
    assert inside.sum() > 300
    assert np.abs(looked_up - distorted[inside]).max() < 0.05
    back = projection.undistort_pixels(model, distorted, K)
    assert np.abs(back - pinhole).max() < 1e-6


def test_backward_mapping_has_no_holes_forward_mapping_has(model, lut):
    ones = np.full((H, W), 1000, np.uint16)
    backward = lut.apply(ones, "bilinear")
    assert np.all(backward[lut.valid] == 1000)          # every footprint pixel is filled, with the right value
    fwd = mapping.forward_map(model).apply(ones)
    assert fwd.hole_count > 0.01 * lut.valid.sum()       # stretched periphery: output pixels nobody writes
    assert np.all(fwd.image[fwd.holes] == 0) and np.all(fwd.image[lut.valid & ~fwd.holes] == 1000)
    assert fwd.holes.sum() == np.count_nonzero(fwd.holes & fwd.valid)
    # The holes sit where the mapping stretches: the outer ring, not the centre.
    r = np.hypot(*np.meshgrid(np.arange(W) - K[0, 2], np.arange(H) - K[1, 2]))
    assert fwd.holes[r < 80].sum() == 0 and fwd.holes[r > 250].mean() > 0.05


def test_forward_mapping_of_a_pinhole_camera_has_no_holes():
    pinhole = CameraModel((W, H), K, np.zeros(5))
    fwd = mapping.forward_map(pinhole).apply(np.arange(W * H, dtype=np.float32).reshape(H, W))
    assert fwd.hole_count == 0 and np.array_equal(fwd.image, np.arange(W * H, dtype=np.float32).reshape(H, W))


@pytest.mark.parametrize("interpolation", list(mapping.INTERPOLATION))
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_identity_map_returns_the_image_and_keeps_its_type(interpolation, dtype):
    rng = np.random.default_rng(0)
    image = (rng.uniform(0, 200, (H, W, 3))).astype(dtype)
    out = mapping.undistort_map(CameraModel((W, H), K, np.zeros(5))).apply(image, interpolation)
    assert out.dtype == dtype and np.array_equal(out, image)


def test_alpha_zero_keeps_only_valid_pixels_alpha_one_keeps_every_source_pixel(model):
    crop = mapping.undistort_map(model, mapping.new_camera_matrix(model, 0.0))
    assert crop.valid.mean() > 0.999
    K1 = mapping.new_camera_matrix(model, 1.0)
    border = np.concatenate([np.c_[np.arange(W), np.zeros(W)], np.c_[np.arange(W), np.full(W, H - 1)],
                             np.c_[np.zeros(H), np.arange(H)], np.c_[np.full(H, W - 1), np.arange(H)]])
    ideal = projection.undistort_pixels(model, border, K1)
    assert np.all((ideal > -1.0) & (ideal < [W, H]))
    assert mapping.undistort_map(model, K1).valid.mean() < 0.97  # black corners appear
    with pytest.raises(ValueError, match="alpha"):
        mapping.new_camera_matrix(model, 1.5)


def test_affine_warp_moves_a_blob_where_the_matrix_says():
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    blob = np.exp(-((u - 200.0) ** 2 + (v - 150.0) ** 2) / (2 * 4.0 ** 2))
    A = mapping.affine_matrix(scale=1.2, rotation_deg=30.0, translation_px=(12.25, -7.5), centre_px=(320, 240))
    out = mapping.warp_affine(blob, A, interpolation="bicubic")
    centroid = np.array([(out * u).sum(), (out * v).sum()]) / out.sum()
    assert np.allclose(centroid, A @ [200.0, 150.0, 1.0], atol=0.01)
    rotated = A[:, :2] / 1.2
    assert np.allclose(rotated, [[np.cos(np.pi / 6), np.sin(np.pi / 6)], [-np.sin(np.pi / 6), np.cos(np.pi / 6)]])


def test_real_photos_board_rows_are_straight_after_undistortion():
    """OpenCV's sample photos (left*.jpg) undistorted with OpenCV's published calibration of them: the rows
    and columns of detected corners bend by 1.3-3.1 px before and lie on straight lines within the corner noise
    after (the published RMS reprojection error of this set is 0.39 px)."""
    from camsim.calibrate.detect import detect_checkerboard
    from camsim.calibrate.images import load_gray
    from conftest import reference_data

    data = reference_data("opencv_stereo", expect="left*.jpg")
    fs = cv2.FileStorage(str(data / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    model = CameraModel((640, 480), fs.getNode("camera_matrix").mat(),
                        fs.getNode("distortion_coefficients").mat().ravel())
    fs.release()
    lut = mapping.undistort_map(model)
    before, after = [], []
    for path in sorted(data.glob("left*.jpg"))[::3]:  # 5 of the 13 (detection is the slow part)
        image = load_gray(path)
        before.append(lines.grid_straightness(detect_checkerboard(image, (9, 6)), (9, 6)).max_deviation_px)
        after.append(lines.grid_straightness(detect_checkerboard(lut.apply(image, "bicubic"), (9, 6)),
                                             (9, 6)).max_deviation_px)
    assert len(before) == 5 and min(before) > 1.2
    assert max(after) < 0.4, after


def test_bad_input_is_refused(lut):
    with pytest.raises(ValueError, match="image_size is 640x480"):
        lut.apply(np.zeros((240, 320), np.uint8))
    with pytest.raises(ValueError, match="allowed: nearest, bilinear, bicubic, lanczos"):
        lut.apply(np.zeros((H, W), np.uint8), "spline")


def test_undistort_command_reuses_one_map_and_keeps_bit_depth(tmp_path, model, lut, distorted_grid, capsys):
    from camsim.cli import main

    model.write_json(tmp_path / "camera.json")
    colour8 = np.dstack([(distorted_grid >> 8).astype(np.uint8)] * 3)
    cv2.imwrite(str(tmp_path / "a.png"), distorted_grid)
    cv2.imwrite(str(tmp_path / "b.tif"), colour8)
    out = tmp_path / "out"
    assert main(["undistort", str(tmp_path / "a.png"), str(tmp_path / "b.tif"), "--camera",
                 str(tmp_path / "camera.json"), "--out", str(out), "--interpolation", "bicubic", "--quiet"]) == 0
    a = cv2.imread(str(out / "a.png"), cv2.IMREAD_UNCHANGED)
    b = cv2.imread(str(out / "b.tif"), cv2.IMREAD_UNCHANGED)
    assert a.dtype == np.uint16 and np.array_equal(a, lut.apply(distorted_grid, "bicubic"))
    assert b.dtype == np.uint8 and b.shape == (H, W, 3) and np.array_equal(b, lut.apply(colour8, "bicubic"))
    assert "2 image(s)" in capsys.readouterr().out
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == [".camsim.json"]  # no temporary left
    # The undistorted camera: a pixel of the undistorted image gives the ray its source pixel gives.
    undistorted = CameraModel.read_json(out / "camera.json")
    assert np.array_equal(undistorted.K, K) and not undistorted.dist.any()
    source = np.array([[20.0, 30.0], [600.0, 400.0], [322.5, 237.5]])
    rays = projection.pixels_to_rays_camera(model, source)
    ideal = projection.undistort_pixels(model, source, K)
    assert np.allclose(projection.pixels_to_rays_camera(undistorted, ideal), rays, atol=1e-12)


def test_undistort_command_alpha_new_camera_and_forward(tmp_path, model, distorted_grid, capsys):
    import json

    from camsim.cli import main

    model.write_json(tmp_path / "camera.json")
    cv2.imwrite(str(tmp_path / "a.png"), distorted_grid)
    base = ["undistort", str(tmp_path / "a.png"), "--camera", str(tmp_path / "camera.json"), "--quiet"]
    assert main(base + ["--out", str(tmp_path / "crop"), "--alpha", "0"]) == 0
    crop = cv2.imread(str(tmp_path / "crop" / "a.png"), cv2.IMREAD_UNCHANGED)
    expected = mapping.undistort_map(model, mapping.new_camera_matrix(model, 0.0)).apply(distorted_grid)
    assert np.array_equal(crop, expected)
    K_half = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])
    (tmp_path / "K.json").write_text(json.dumps({"K": K_half.tolist(), "image_size": [320, 240]}))
    assert main(base + ["--out", str(tmp_path / "half"), "--new-camera", str(tmp_path / "K.json")]) == 0
    assert cv2.imread(str(tmp_path / "half" / "a.png"), cv2.IMREAD_UNCHANGED).shape == (240, 320)
    assert main(base + ["--out", str(tmp_path / "fwd"), "--method", "forward"]) == 0
    holes = cv2.imread(str(tmp_path / "fwd" / "holes" / "a.png"), cv2.IMREAD_UNCHANGED)
    assert holes.dtype == np.uint8 and 0.01 < (holes == 255).mean() < 0.5
    assert "forward mapping holes" in capsys.readouterr().out


@pytest.mark.parametrize("extra, message", [
    (["--alpha", "2"], "--alpha: must be a number in [0, 1]; got '2'"),
    (["--new-camera", "missing.json"], "--new-camera missing.json: cannot read it"),
])
def test_undistort_command_bad_arguments(tmp_path, model, capsys, extra, message, monkeypatch):
    from camsim.cli import main

    monkeypatch.chdir(tmp_path)
    model.write_json(tmp_path / "camera.json")
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((H, W), np.uint8))
    assert main(["undistort", "a.png", "--camera", "camera.json", "--quiet"] + extra) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "undistorted").exists()


def test_undistort_command_refuses_a_wrong_image_size(tmp_path, model, capsys):
    from camsim.cli import main

    model.write_json(tmp_path / "camera.json")
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((240, 320), np.uint8))
    assert main(["undistort", str(tmp_path / "small.png"), "--camera", str(tmp_path / "camera.json"),
                 "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "small.png: undistort: image is 320x240 px but the camera model's image_size is 640x480" in err
    assert not (tmp_path / "o").exists()
    assert main(["undistort", str(tmp_path / "small.png"), "--camera", str(tmp_path / "camera.json"),
                 "--interpolation", "spline"]) == 2
    assert "invalid choice: 'spline'" in capsys.readouterr().err
