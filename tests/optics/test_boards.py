"""ChArUco and AprilGrid boards: geometry against OpenCV's CharucoBoard and Kalibr's published formulas, the
drawn texture against OpenCV's own drawing and detector, and rendered boards detected where the truth's
projection of the object points says (the checkerboard test's half-pixel convention: cv2.projectPoints of the
known world points with the truth K, OpenCV pixel centres), also when the image border cuts the board."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from camsim.calibrate import boards as detect
from camsim.optics import boards as geometry
from camsim.optics import poses as pose, spectra
from camsim.optics.targets import target_points_world
from camsim.optics.thin_lens import ThinLensCamera
from conftest import refused, tiny_config, write_config

FLAT = {"position_m": (0, 0, 0), "rotation_deg": (0, 0, 0), "white_reflectance": 0.85, "black_reflectance": 0.04}
CHARUCO = {**FLAT, "type": "charuco", "squares": (10, 7), "square_mm": 25.0, "marker_mm": 18.75,
           "dictionary": "DICT_4X4_50", "first_id": 0, "margin_mm": 10.0}
APRILGRID = {**FLAT, "type": "aprilgrid", "tags": (6, 5), "tag_size_mm": 30.0, "tag_spacing": 0.3, "first_id": 0,
             "margin_mm": 10.0, "corner_squares": False}
CHECKER = {**FLAT, "type": "checkerboard", "inner_corners": (9, 6), "square_mm": 25.0, "margin_squares": 1}


def test_dictionary_table_matches_opencv():
    for name, (bits, count) in geometry.ARUCO_DICTIONARIES.items():
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        assert (d.markerSize, d.bytesList.shape[0]) == (bits, count), name


@pytest.mark.parametrize("squares,ratio,dictionary", [((10, 7), 0.75, "DICT_4X4_50"), ((5, 8), 0.8, "DICT_6X6_250"),
                                                      ((7, 7), 0.7, "DICT_5X5_100")])
def test_charuco_geometry_is_opencvs(squares, ratio, dictionary):
    s, m = 0.03, 0.03 * ratio
    board = cv2.aruco.CharucoBoard(squares, s, m, cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)))
    np.testing.assert_allclose(geometry.charuco_corner_points(squares, s), board.getChessboardCorners(), atol=1e-7)
    np.testing.assert_allclose(geometry.charuco_marker_corners(squares, s, m), np.array(board.getObjPoints()),
                               atol=1e-7)
    assert list(board.getIds().ravel()) == list(range(geometry.charuco_marker_count(squares)))


@pytest.mark.parametrize("ratio,dictionary", [(0.75, "DICT_4X4_50"), (0.8, "DICT_6X6_250")])
def test_charuco_texture_is_opencvs_drawing(ratio, dictionary):
    """Our texel-exact texture equals OpenCV's generateImage at the same scale (every texel, margin off)."""
    from camsim.renderer.targets import charuco_mask

    target = {**CHARUCO, "squares": (5, 7), "marker_mm": 25.0 * ratio, "dictionary": dictionary, "margin_mm": 0.0}
    k = round(target["square_mm"] * 1e-3 / geometry.board_texel_m(target))
    board = detect.charuco_board(target)
    ours = charuco_mask(target)
    theirs = board.generateImage((5 * k, 7 * k), marginSize=0, borderBits=1) > 127
    assert ours.shape == theirs.shape
    assert np.array_equal(ours > 0.5, theirs), np.argwhere((ours > 0.5) != theirs)[:5]


def test_aprilgrid_points_follow_kalibrs_formulas():
    """Kalibr's createGridPoints and computeObservation, restated: point r*2C + c at ((c//2)(1+s)T + (c%2)T,
    (r//2)(1+s)T + (r%2)T) in Kalibr's frame (y up); tag id's corners BL, BR, TR, TL = base, base+1,
    base+2C+1, base+2C with base = (id // C) 2C 2 + (id % C) 2."""
    tags, T, s = (3, 2), 0.05, 0.25
    kal = geometry.aprilgrid_points_kalibr(tags, T, s)
    assert np.allclose(kal[[0, 1, 2, 6, 7, 11, 12]], [[0, 0, 0], [T, 0, 0], [(1 + s) * T, 0, 0], [0, T, 0],
                                                      [T, T, 0], [2 * (1 + s) * T + T, T, 0], [0, (1 + s) * T, 0]])
    cols = 2 * tags[0]
    for tag in range(tags[0] * tags[1]):
        base = (tag // (cols // 2)) * cols * 2 + (tag % (cols // 2)) * 2
        bl, br, tr, tl = base, base + 1, base + cols + 1, base + cols
        assert list(geometry.aprilgrid_tag_point_indices(tags)[tag]) == [tl, tr, br, bl]
        # BL has the smallest Kalibr x and y of the tag, TR the largest
        assert np.allclose(kal[tr, :2] - kal[bl, :2], [T, T])
    np.testing.assert_array_equal(geometry.aprilgrid_points(tags, T, s), kal * [1, -1, 1])


def test_aprilgrid_texture_detects_with_opencv_where_the_geometry_says():
    """OpenCV's AprilTag 36h11 detector on the texture itself (upscaled, sharp) finds every tag with its id,
    its corners on the object points mapped to texels (texel i spans [i, i+1): pixel centre i, edge i - 0.5)."""
    from camsim.renderer.targets import aprilgrid_mask

    target = {**APRILGRID, "tags": (4, 3), "margin_mm": 20.0}
    mask = aprilgrid_mask(target)
    up = 4
    img = (np.kron(mask, np.ones((up, up))) * 255).astype(np.uint8)
    quads, ids, _ = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)) \
        .detectMarkers(img)
    assert sorted(ids.ravel()) == list(range(12))
    texel = geometry.board_texel_m(target)
    x0, _, y0, _ = geometry.board_extent_m(target)
    pts = geometry.aprilgrid_points(target["tags"], 0.03, 0.3)
    idx = geometry.aprilgrid_tag_point_indices(target["tags"])
    for q, i in zip(np.asarray(quads).reshape(-1, 4, 2), ids.ravel()):
        expect = ((pts[idx[i], :2] - [x0, y0]) / texel) * up - 0.5
        np.testing.assert_allclose(q, expect, atol=1.0)   # OpenCV's contour corners, unrefined: within a pixel


@pytest.mark.parametrize("kind", ["charuco", "aprilgrid"])
def test_drawn_board_with_a_first_id_detects_with_its_ids(kind):
    """The texture alone (upscaled, sharp): every corner found, with the ids and object points first_id gives."""
    from camsim.renderer.targets import aprilgrid_mask, charuco_mask

    target = {**(CHARUCO if kind == "charuco" else APRILGRID), "first_id": 7}
    mask = charuco_mask(target) if kind == "charuco" else aprilgrid_mask(target)
    img = (np.kron(mask, np.ones((4, 4))) * 255).astype(np.uint8)
    det = detect.detect_board(np.pad(img, 20, constant_values=255), target)
    n = len(geometry.target_object_points(target))
    assert det is not None and list(det.ids) == list(range(n))


def test_board_config_is_checked(tmp_path, capsys):
    bad = [({"type": "charuco", "marker_mm": 30}, "marker_mm: must be less than square_mm"),
           ({"type": "charuco", "squares": [20, 20]}, "DICT_4X4_50 has 50"),
           ({"type": "charuco", "marker_mm": 18.7}, "whole texels"),
           ({"type": "charuco", "dictionary": "DICT_9X9"}, "dictionary"),
           ({"type": "aprilgrid", "tag_spacing": 0.3333}, "tag_spacing"),
           ({"type": "aprilgrid", "first_id": 580}, "tags: needs tag ids up to")]
    for target, words in bad:
        cfg = tiny_config(targets=[target])
        line = refused(["validate", write_config(tmp_path / "c.yaml", cfg)], capsys, words)
        assert "targets.0" in line or "targets[0]" in line, line


# --- rendered ------------------------------------------------------------------------------------------------

def _render_gray(mi, target, R, t, lens):
    from camsim.renderer import render, scene

    wl = spectra.wavelength_grid()
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 500, "direction": (0, 0, 1)},
                          "targets": [target]}, wl)
    img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=16), seed=5)
    return np.clip(img[..., 0] / img.max() * 65535, 0, 65535).astype(np.uint16)


LENS = ThinLensCamera(0.008, 4.0, 0.6, (7.5e-6, 7.5e-6), (640, 480))
OFFSETS = [(0.1, 0.0625, -0.6), (0.33, 0.2, -0.5), (-0.15, -0.05, -0.55)]


def _views(target):
    centre = target_points_world(target).mean(axis=0)
    return [pose.look_at(centre + np.array(o) - [0.1125, 0.0625, 0.0], centre) for o in OFFSETS]


def _residuals(mi, target):
    """Detected minus true projection for the three views, concatenated (N, 2), and the corner counts."""
    from camsim.calibrate.detect import detect_checkerboard

    pts = target_points_world(target)
    out, counts = [], []
    for R, t in _views(target):
        gray = _render_gray(mi, target, R, t, LENS)
        proj = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, LENS.K, None)[0].reshape(-1, 2)
        if target["type"] == "checkerboard":
            found = detect_checkerboard(gray, (9, 6))
            if np.abs(found - proj).mean() > np.abs(found[::-1] - proj).mean():
                found = found[::-1]
            out.append(found - proj)
        else:
            det = detect.detect_board(gray, target)
            every = geometry.charuco_corner_points(target["squares"], 0.025) if target["type"] == "charuco" else \
                geometry.aprilgrid_points(target["tags"], 0.03, 0.3)
            assert np.array_equal(det.object_points, every[det.ids])
            out.append(det.corners - proj[det.ids])
        counts.append(len(out[-1]))
    return np.concatenate(out), counts


def test_rendered_charuco_aprilgrid_and_checkerboard_land_on_the_truth(mi):
    """Same three views, same lens. Measured (640x480, 16 spp): checkerboard 0.047 px RMS, ChArUco 0.061 px,
    AprilGrid 0.044 px (edge lines, calibrate.boards.refine_tag_corners); every corner of every view found."""
    rms = {}
    for target in (CHECKER, CHARUCO, APRILGRID):
        d, counts = _residuals(mi, target)
        n_all = len(target_points_world(target))
        assert counts == [n_all] * 3, (target["type"], counts)
        rms[target["type"]] = math.sqrt((d ** 2).sum(axis=1).mean())
        # No offset: the mean residual is within 4 standard errors of zero (and the half-pixel convention holds).
        assert np.all(np.abs(d.mean(axis=0)) < 4 * d.std(axis=0) / math.sqrt(len(d)) + 0.005), d.mean(axis=0)
    assert rms["checkerboard"] < 0.08 and rms["charuco"] < 0.1 and rms["aprilgrid"] < 0.08, rms


@pytest.mark.parametrize("target", [CHARUCO, APRILGRID], ids=["charuco", "aprilgrid"])
def test_board_cut_by_the_image_border_gives_its_visible_corners_with_right_ids(mi, target):
    pts = target_points_world(target)
    centre = pts.mean(axis=0)
    # Aim at the board's right part so its left third leaves the image.
    aim = centre + [0.06, 0.0, 0.0]
    R, t = pose.look_at(aim + [0.03, 0.02, -0.42], aim)
    proj = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, LENS.K, None)[0].reshape(-1, 2)
    inside = np.all((proj >= 0) & (proj <= [639, 479]), axis=1)
    assert 0.3 < inside.mean() < 0.9, inside.mean()
    det = detect.detect_board(_render_gray(mi, target, R, t, LENS), target)
    assert det is not None and len(det) >= 0.6 * inside.sum(), (len(det), inside.sum())
    assert np.all(inside[det.ids]), "a corner outside the image was reported"
    err = np.linalg.norm(det.corners - proj[det.ids], axis=1)
    assert err.max() < 0.6 and math.sqrt((err ** 2).mean()) < 0.25, (err.max(), err)


def test_calibrate_points_recovers_the_truth_from_cut_boards(mi):
    """Six ChArUco views, two of them cut by the border: the calibration core on per-view object points."""
    from camsim.calibrate.geometric import calibrate_points

    pts = target_points_world(CHARUCO)
    centre = pts.mean(axis=0)
    rng = np.random.default_rng(4)
    dets = []
    for k in range(6):
        shift = np.r_[rng.uniform(-0.08, 0.08, 2), 0.0] if k < 4 else np.array([0.12 * (-1) ** k, 0.0, 0.0])
        R, t = pose.look_at(centre + shift + np.r_[rng.uniform(-0.2, 0.2, 2), -0.5], centre + shift)
        dets.append(detect.detect_board(_render_gray(mi, CHARUCO, R, t, LENS), CHARUCO))
    assert sum(len(d) < len(pts) for d in dets) >= 2
    result = calibrate_points([d.object_points for d in dets], [d.corners for d in dets], LENS.resolution,
                              model="k1k2p1p2")
    assert result.rms_px < 0.12
    np.testing.assert_allclose(result.K[[0, 1, 0, 1], [0, 1, 2, 2]], LENS.K[[0, 1, 0, 1], [0, 1, 2, 2]], atol=3.0)


def test_coverage_views_cover_more_of_the_image():
    """views.generate coverage: the greedy choice among candidates covers more grid cells than plain draws."""
    from camsim.optics import projection

    corners = target_points_world(CHARUCO)
    (w, h) = LENS.resolution

    def cells(R, t):
        uv, _ = projection.project(LENS.K, LENS.distortion, R, t, corners)
        ok = np.all((uv >= 0) & (uv <= [w - 1, h - 1]), axis=1)
        return geometry.coverage_map(uv[ok], (w, h), (8, 6))

    def accept(R, t):
        uv, z = projection.project(LENS.K, LENS.distortion, R, t, corners)
        return bool(np.all(z > 0) and np.all((uv >= 0) & (uv <= [w - 1, h - 1]), axis=1).mean() >= 0.5)

    def fraction(use):
        views = pose.generate_views(6, corners.mean(0), (0.35, 0.5), 35, 10, 0.08, np.random.default_rng(9), accept,
                                    cells=cells if use else None)
        return np.any([cells(R, t) for R, t in views], axis=0).mean()

    plain, greedy = fraction(False), fraction(True)
    assert greedy > plain and greedy >= 0.85, (plain, greedy)
