"""Calibration of OpenCV's sample photos (left camera, 13 views) against OpenCV's published result.

left_intrinsics.yml was made by OpenCV's calibration sample: classic detector, cornerSubPix with
winSize = Size(11, 11) (23 x 23 px) and a 0.1 px stopping step, flags = 2 (CALIB_FIX_ASPECT_RATIO). Our
"classic" detector defaults to those settings. The SB detector finds different corners on these JPEGs and
disagrees with the published intrinsics by several of OpenCV's standard deviations (fx by about 4 px = 7 sigma);
its tests below check what it does reach instead.
"""
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from camsim.calibrate.camera_model import CameraModel, View
from camsim.calibrate.detect import detect_checkerboard
from camsim.calibrate.images import load_gray
from camsim.calibrate.pipeline import calibrate_detections, calibrate_images
from conftest import reference_data

DATA = reference_data("opencv_stereo", expect="left_intrinsics.yml")
PATHS = sorted(DATA.glob("left*.jpg"))
if len(PATHS) != 13:
    pytest.fail(f"reference data incomplete: {len(PATHS)} of OpenCV's 13 left*.jpg in {DATA}", pytrace=False)
NAMES = [p.stem for p in PATHS]


def published() -> dict:
    fs = cv2.FileStorage(str(DATA / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    try:
        return {
            "K": fs.getNode("camera_matrix").mat(),
            "dist": fs.getNode("distortion_coefficients").mat().reshape(-1),
            "rms": fs.getNode("avg_reprojection_error").real(),
            "per_view": fs.getNode("per_view_reprojection_errors").mat().reshape(-1),
            "extrinsics": fs.getNode("extrinsic_parameters").mat(),
            "size": (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())),
            "flags": int(fs.getNode("flags").real()),
        }
    finally:
        fs.release()


@pytest.fixture(scope="module")
def truth_json(tmp_path_factory) -> Path:
    """The published calibration as a camera.json; its 13 frames are the images in sorted order."""
    pub = published()
    views = [View(n, cv2.Rodrigues(e[:3])[0], e[3:]) for n, e in zip(NAMES, pub["extrinsics"])]
    path = tmp_path_factory.mktemp("truth") / "camera.json"
    CameraModel(pub["size"], pub["K"], pub["dist"], views).write_json(path)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory, truth_json):
    pub = published()
    assert pub["flags"] == cv2.CALIB_FIX_ASPECT_RATIO
    return {det: (calibrate_images(PATHS, (9, 6), 25.0, out_dir=tmp_path_factory.mktemp(det), truth=truth_json,
                                   fix_aspect_ratio=True, detector=det, progress=False))
            for det in ("classic", "sb")}


def test_classic_matches_published_within_3_sigma(runs):
    rows = {r.parameter: r for r in runs["classic"].rows}
    for name in ("fx", "cx", "cy", "k1", "k2", "p1", "p2", "k3"):
        assert abs(rows[name].error_over_std) < 3, (name, rows[name])
    # fy is tied to fx (aspect ratio fixed at 1), and gets the same std.
    assert rows["fy"].estimate == rows["fx"].estimate and rows["fy"].std == rows["fx"].std > 0


def test_classic_rms_and_per_view_errors_match_published(runs):
    pub = published()
    res = runs["classic"].result
    # The published value comes from an older OpenCV build. With the sample's settings the corners and the
    # LM solution agree to float32 precision, so 0.005 px (1.3 %) leaves room for rounding only; the 0.1 px
    # cornerSubPix stopping step would allow far more if the coarse detector had changed (eps 1e-3 instead
    # gives 0.409 px).
    assert abs(res.rms_px - pub["rms"]) < 0.005
    assert len(res.per_view_rms_px) == 13 and res.names == NAMES
    np.testing.assert_allclose(res.per_view_rms_px, pub["per_view"], atol=0.02)
    assert [n for n, o in zip(res.names, res.outliers) if o] == ["left02"]


def test_left02_outlier_comes_from_the_23px_subpix_window():
    """With an 11 x 11 px cornerSubPix window the outer corners of the foreshortened left02 board stay put."""
    images = [load_gray(p) for p in PATHS]
    corners = [detect_checkerboard(g, (9, 6), "classic", subpix_half_window_px=5) for g in images]
    run = calibrate_detections(corners, (640, 480), (9, 6), 25.0, names=NAMES, fix_aspect_ratio=True)
    assert not run.result.outliers.any()
    assert run.result.rms_px < 0.25
    assert run.result.per_view_rms_px[NAMES.index("left02")] < 0.25


def test_sb_detects_all_views_in_the_same_canonical_order_as_classic(runs):
    sb, classic = runs["sb"].result, runs["classic"].result
    assert sb.names == NAMES and not runs["sb"].skipped
    for name, c_sb, c_cl in zip(NAMES, sb.corners, classic.corners):
        assert np.median(np.linalg.norm(c_sb - c_cl, axis=1)) < 0.5, name
    assert sb.rms_px < 0.3 and not sb.outliers.any()


def test_extrinsics_match_published(runs):
    rows = {r.parameter: r for r in runs["classic"].rows}
    assert rows["rotation error max"].estimate < 0.05        # deg
    assert rows["translation error max"].estimate < 0.1      # mm
    assert runs["classic"].projection_rms_px < 0.1           # px


def test_result_files_exist_and_parse(runs):
    for det, run in runs.items():
        assert set(run.files) == {"geometric.json", "camera.yml", "camera_ros.yaml", "camera.json"}
        g = json.loads(run.files["geometric.json"].read_text())
        assert g["images"] == NAMES and len(g["views"]) == 13 and len(g["comparison"]) == 13
        assert g["rms_px"] == run.result.rms_px
        fs = cv2.FileStorage(str(run.files["camera.yml"]), cv2.FILE_STORAGE_READ)
        np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), run.result.K)
        assert fs.getNode("extrinsic_parameters").mat().shape == (13, 6)
        assert fs.getNode("nframes").real() == 13
        fs.release()
        model = CameraModel.read_json(run.files["camera.json"])
        np.testing.assert_array_equal(model.K, run.result.K)
        assert [v.name for v in model.views] == NAMES
        assert "left02" in run.summary()
