"""camsim dataset: each format read back by its tool's own reader (rosbags for Kalibr's bag, OpenCV's FileStorage
for the image list, COLMAP's cameras.txt layout, mrcal's corners.vnl columns), holding the run's images, corners
and truth exactly."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from camsim.calibrate import exports
from camsim.calibrate.camera_model import CameraModel
from camsim.cli import main
from conftest import refused


@pytest.fixture(scope="module")
def run(small_run):
    return small_run / "out"


def _dataset(run, tmp_path, fmt):
    out = tmp_path / fmt
    assert main(["dataset", str(run), "--format", fmt, "--out", str(out)]) == 0
    assert (out / "truth" / "camera.json").read_bytes() == (run / "truth" / "camera.json").read_bytes()
    return out


def test_kalibr_bag_and_target(run, tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore

    out = _dataset(run, tmp_path, "kalibr")
    store = get_typestore(Stores.ROS1_NOETIC)
    truth = CameraModel.read_json(run / "truth" / "camera.json")
    grays = sorted((run / "images" / "gray").glob("*.png"))
    images, infos = [], []
    with Reader(out / "data.bag") as reader:
        for conn, stamp, raw in reader.messages():
            msg = store.deserialize_ros1(raw, conn.msgtype)
            (images if conn.topic == "/cam0/image_raw" else infos).append((stamp, msg))
    assert len(images) == len(infos) == len(grays)
    for (stamp, msg), path in zip(images, grays):
        assert msg.encoding == "mono8" and msg.header.frame_id == "cam0"
        np.testing.assert_array_equal(np.asarray(msg.data).reshape(msg.height, msg.width),
                                      cv2.imread(str(path), cv2.IMREAD_UNCHANGED) >> 8)
    np.testing.assert_allclose(np.asarray(infos[0][1].K).reshape(3, 3), truth.K, rtol=0, atol=0)
    # frame k stamped at its first row's mid-exposure: 1 s + k 0.1 s + T_exp / 2 (a global shutter: every row)
    shots = json.loads((run / "exposure.json").read_text())
    expected = [round((1.0 + k * 0.1 + 0.5 * shots[p.stem]["exposure_time_s"]) * 1e9) for k, p in enumerate(grays)]
    assert [s for s, _ in images] == expected == [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                                                  for _, m in images]
    import yaml

    chain = yaml.safe_load((out / "camchain.yaml").read_text())["cam0"]
    assert chain["line_delay_nanoseconds"] == 0 and chain["intrinsics"] == truth.K[[0, 1, 0, 1], [0, 1, 2, 2]].tolist()

    target = yaml.safe_load((out / "checkerboard.yaml").read_text())
    assert target == {"target_type": "checkerboard", "targetCols": 9, "targetRows": 6, "rowSpacingMeters": 0.025,
                      "colSpacingMeters": 0.025}


def test_kalibr_rolling_shutter_row_times(run, tmp_path):
    """A rolling-shutter run (its exposure.json says 30 us a row): every row's mid-exposure, in Kalibr's convention
    (the stamp is row 0's; row y at stamp + line_delay y), computed here from camsim's shutter (row y opens
    y line times after row 0 and stays open T_exp) and the frame period given."""
    pytest.importorskip("rosbags")
    import shutil

    import yaml

    rolling = tmp_path / "rolling"
    shutil.copytree(run, rolling)
    shots = json.loads((rolling / "exposure.json").read_text())
    for shot in shots.values():
        shot.update(shutter="rolling", line_time_s=30e-6)
    (rolling / "exposure.json").write_text(json.dumps(shots))
    out = tmp_path / "kalibr"
    assert main(["dataset", str(rolling), "--format", "kalibr", "--out", str(out), "--frame-period-s", "0.05"]) == 0
    assert yaml.safe_load((out / "camchain.yaml").read_text())["cam0"]["line_delay_nanoseconds"] == 30000
    assert yaml.safe_load((out / "rolling_shutter.yaml").read_text())["line_delay_nanoseconds"] == 30000
    rows = [line.split(",") for line in (out / "row_times.csv").read_text().splitlines()[1:]]
    names = sorted(shots)
    height = CameraModel.read_json(run / "truth" / "camera.json").image_size[1]
    assert len(rows) == len(names) * height
    for name, row, t in rows[:: 97]:
        k, y = names.index(name.removesuffix(".png")), int(row)
        opens = 1.0 + 0.05 * k + 30e-6 * y
        assert float(t) == pytest.approx(opens + 0.5 * shots[name.removesuffix(".png")]["exposure_time_s"], abs=1e-9)


def test_mrcal_corners_are_camsims_detections(run, tmp_path):
    out = _dataset(run, tmp_path, "mrcal")
    rows = [line.split() for line in (out / "corners.vnl").read_text().splitlines()]
    assert rows[0] == ["#", "filename", "x", "y", "level"]
    doc = json.loads((run / "calibration" / "corners.json").read_text())
    for view in doc["views"]:
        mine = np.array([[float(r[1]), float(r[2])] for r in rows[1:] if r[0] == f"images/{view['name']}.png"])
        np.testing.assert_array_equal(mine, np.asarray(view["detected"]["uv"])[np.argsort(view["detected"]["ids"])])
        assert (out / "images" / f"{view['name']}.png").is_file()


def test_colmap_and_opencv(run, tmp_path):
    truth = CameraModel.read_json(run / "truth" / "camera.json")
    out = _dataset(run, tmp_path, "colmap")
    ((model, w, h, params),) = exports.read_colmap_cameras_txt((out / "cameras.txt").read_text()).values()
    assert (w, h) == truth.image_size and params[2] == truth.K[0, 2] + 0.5 and params[0] == truth.K[0, 0]
    args = (out / "colmap_args.txt").read_text().split()
    assert args[args.index("--ImageReader.camera_model") + 1] == model
    assert [float(v) for v in args[args.index("--ImageReader.camera_params") + 1].split(",")] == params
    out = _dataset(run, tmp_path, "opencv")
    fs = cv2.FileStorage(str(out / "imagelist.yaml"), cv2.FILE_STORAGE_READ)
    node = fs.getNode("images")
    names = [node.at(i).string() for i in range(node.size())]
    fs.release()
    assert len(names) == len(list((run / "images" / "gray").glob("*.png")))
    assert all((out / n).is_file() for n in names)


def test_bad_sources_are_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    refused(["dataset", tmp_path / "empty", "--format", "mrcal", "--out", tmp_path / "d"], capsys,
            "not a calibration run's folder")
    assert not (tmp_path / "d").exists()
    refused(["dataset", tmp_path / "empty", "--format", "bag", "--out", tmp_path / "d"], capsys, "invalid choice")
    for period in ("nan", "-1", "0", "1e9", "inf"):
        refused(["dataset", tmp_path / "empty", "--format", "kalibr", "--out", tmp_path / "d", "--frame-period-s",
                 period], capsys, "--frame-period-s: must be a time in seconds")
    refused(["dataset", tmp_path / "empty", "--format", "mrcal", "--out", tmp_path / "d", "--frame-period-s", "0.1"],
            capsys, "--frame-period-s is for --format kalibr")
    (tmp_path / "c.yaml").write_text("camera: {f_number: 0}\ntargets: [{type: checkerboard}]\nviews: {generate: {}}\n")
    refused(["dataset", tmp_path / "c.yaml", "--format", "mrcal", "--out", tmp_path / "d"], capsys, "camera.f_number")
    assert not (tmp_path / "d").exists()
