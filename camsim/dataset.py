"""``camsim dataset``: a run's rendered views as the input other calibration tools read, with the truth beside.

From a run folder (its images/gray/*.png, the 16-bit linear gray images calibration measures, its
calibration/corners.json and truth/):

* ``kalibr``: ``data.bag``, a ROS 1 bag (the ``rosbags`` package) of ``/cam0/image_raw`` (sensor_msgs/Image,
  mono8: the gray image's top 8 bits) and ``/cam0/camera_info`` (the truth's K and distortion), frame k stamped
  at its first row's mid-exposure, ``FIRST_STAMP_S + k T + T_exp / 2`` (T the frame period, ``frame_period_s``),
  and ``checkerboard.yaml``, Kalibr's target file (target_type checkerboard, targetCols / targetRows the inner
  corners, row/colSpacingMeters the square) [1]; ``rolling_shutter.yaml`` (the line delay) and ``row_times.csv``
  (every row's mid-exposure time), and ``camchain.yaml``, the truth as Kalibr's camchain with the line delay
  (where radtan or equidistant can hold it): Kalibr's rolling-shutter model [5] observes a
  point imaged at row y at stamp + line_delay * y, and camsim's rolling shutter opens row y at y line times
  after row 0 (exposure.json's line_time_s; 0 for a global shutter, whose rows share the stamp);
* ``mrcal``: ``corners.vnl``, mrcal's corners file (``# filename x y level``, one row per board corner in the
  board's row-major order, ``- - -`` for a view without detections; level 0: full weight) of camsim's own
  detections, and ``images/`` for mrcal's own detector (mrgingham) [2];
* ``colmap``: ``images/`` and ``cameras.txt`` holding the truth's intrinsics (COLMAP's half-pixel convention), with
  ``colmap_args.txt``, the ImageReader options that fix them (``--ImageReader.camera_model``, ``camera_params``,
  ``single_camera``) [3];
* ``opencv``: ``images/`` and ``imagelist.yaml``, the image list OpenCV's calibration sample reads
  (``calibration -w=9 -h=6 -s=0.025 imagelist.yaml``) [4].

Every dataset carries ``truth/`` (the run's, copied) so the tool's result can be scored (``camsim score``).

[1] Kalibr wiki, "Calibration targets" and "Bag format". [2] mrcal documentation, "mrcal-calibrate-cameras" and
"Corners". [3] COLMAP documentation, "Command-line interface" (feature_extractor, ImageReader). [4] OpenCV
samples/cpp/calibration.cpp (imagelist_creator's format). [5] L. Oth, P. Furgale, L. Kneip, R. Siegwart, "Rolling
shutter camera calibration", CVPR 2013 (Kalibr's kalibr_calibrate_rs_cameras; aslam_cameras' RollingShutter:
temporal offset = line delay x the keypoint's row; camchain key ``line_delay_nanoseconds`` as the rolling-shutter
camera-IMU fork of Kalibr reads it).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

FORMATS = ("kalibr", "mrcal", "colmap", "opencv")
FRAME_PERIOD_S = 0.1
FIRST_STAMP_S = 1.0


def _run_parts(run: Path) -> tuple[list[Path], dict]:
    images = sorted((run / "images" / "gray").glob("*.png"))
    corners = run / "calibration" / "corners.json"
    if not images or not corners.is_file() or not (run / "truth" / "camera.json").is_file():
        raise ValueError(f"{run}: not a calibration run's folder (it needs images/gray/*.png, "
                         "calibration/corners.json and truth/camera.json: a run of a config with a board)")
    return images, json.loads(corners.read_text())


def _gray8(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return (img >> 8).astype(np.uint8) if img.dtype == np.uint16 else img.astype(np.uint8)


def _copy_images(images: list[Path], out: Path) -> list[str]:
    (out / "images").mkdir()
    names = []
    for p in images:
        shutil.copyfile(p, out / "images" / p.name)
        names.append(f"images/{p.name}")
    return names


def write(run, fmt: str, out: Path, frame_period_s: float = FRAME_PERIOD_S) -> list[str]:
    """Write the ``fmt`` dataset of ``run`` into ``out`` (an empty staging folder); returns the files written.
    ``frame_period_s``: the time from one view's start to the next's (Kalibr's stamps)."""
    run = Path(run)
    if fmt not in FORMATS:
        raise ValueError(f"--format: {fmt!r}; allowed: {', '.join(FORMATS)}")
    images, corners = _run_parts(run)
    shutil.copytree(run / "truth", out / "truth")
    from camsim.calibrate.camera_model import CameraModel

    truth = CameraModel.read_json(run / "truth" / "camera.json")
    board = truth.board or {}
    if fmt == "kalibr":
        return _kalibr(images, truth, board, out, _timing(run, images, frame_period_s))
    if fmt == "mrcal":
        names = _copy_images(images, out)
        (out / "corners.vnl").write_text(mrcal_corners(names, corners))
        return ["corners.vnl", "images/"]
    if fmt == "colmap":
        return _colmap(images, truth, out)
    import cv2

    names = _copy_images(images, out)
    fs = cv2.FileStorage(str(out / "imagelist.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.startWriteStruct("images", cv2.FILE_NODE_SEQ)
    for n in names:
        fs.write("", n)
    fs.endWriteStruct()
    fs.release()
    return ["imagelist.yaml", "images/"]


def mrcal_corners(names: list[str], corners: dict) -> str:
    """corners.vnl: each view's board corners in the board's order (camsim's ids), level 0; a view with no
    detection as one ``- - -`` row."""
    by_view = {v["name"]: v for v in corners["views"]}
    n = len(corners["object_points_m"])
    lines = ["# filename x y level"]
    for name in names:
        view = by_view.get(Path(name).stem)
        detected = (view or {}).get("detected") or {}
        if not detected.get("ids"):
            lines.append(f"{name} - - -")
            continue
        at = dict(zip(detected["ids"], detected["uv"]))
        for i in range(n):
            lines.append(f"{name} {at[i][0]!r} {at[i][1]!r} 0" if i in at else f"{name} - - -")
    return "\n".join(lines) + "\n"


def _timing(run: Path, images: list[Path], frame_period_s: float) -> tuple[list[float], float]:
    """(each image's stamp: its first row's mid-exposure, s; the line delay, s) from the run's exposure.json."""
    path = run / "exposure.json"
    shots = json.loads(path.read_text()) if path.is_file() else {}
    stamps, delays = [], set()
    for k, image in enumerate(images):
        shot = shots.get(image.stem) or {}
        stamps.append(FIRST_STAMP_S + k * frame_period_s + 0.5 * float(shot.get("exposure_time_s") or 0.0))
        delays.add(float(shot.get("line_time_s") or 0.0))
    if len(delays) > 1:
        raise ValueError(f"{path}: the views' line times differ ({sorted(delays)}); one camera has one")
    if any(b <= a for a, b in zip(stamps, stamps[1:])):
        raise ValueError(f"--frame-period-s {frame_period_s:g}: the frames' stamps would not increase (a frame "
                         "period shorter than the exposure times' differences)")
    return stamps, delays.pop() if delays else 0.0


def row_times_csv(names: list[str], stamps: list[float], line_delay_s: float, rows: int) -> str:
    """row_times.csv: image, row, the row's mid-exposure time (s): stamp + line_delay * row."""
    lines = ["image,row,mid_exposure_s"]
    for name, stamp in zip(names, stamps):
        lines += [f"{name},{y},{stamp + line_delay_s * y:.9f}" for y in range(rows)]
    return "\n".join(lines) + "\n"


def _kalibr(images, truth, board, out: Path, timing: tuple[list[float], float]) -> list[str]:
    try:
        from rosbags.rosbag1 import Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ValueError("--format kalibr: needs the rosbags package (pip install rosbags)") from None
    from camsim.calibrate import exports

    store = get_typestore(Stores.ROS1_NOETIC)
    Image, CameraInfo = store.types["sensor_msgs/msg/Image"], store.types["sensor_msgs/msg/CameraInfo"]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    RoI = store.types["sensor_msgs/msg/RegionOfInterest"]
    info = exports.ros_camera_info(truth.K, truth.dist, truth.image_size, "cam0", truth.fisheye)
    with Writer(out / "data.bag") as writer:
        image_conn = writer.add_connection("/cam0/image_raw", Image.__msgtype__, typestore=store)
        info_conn = writer.add_connection("/cam0/camera_info", CameraInfo.__msgtype__, typestore=store)
        for k, path in enumerate(images):
            img = _gray8(path)
            stamp_ns = int(round(timing[0][k] * 1e9))
            header = Header(seq=k, stamp=Time(sec=stamp_ns // 10 ** 9, nanosec=stamp_ns % 10 ** 9), frame_id="cam0")
            msg = Image(header=header, height=img.shape[0], width=img.shape[1], encoding="mono8", is_bigendian=0,
                        step=img.shape[1], data=np.ascontiguousarray(img).reshape(-1))
            writer.write(image_conn, stamp_ns, store.serialize_ros1(msg, Image.__msgtype__))
            cam = CameraInfo(header=header, height=img.shape[0], width=img.shape[1],
                             distortion_model=info["distortion_model"],
                             D=np.asarray(info["distortion_coefficients"]["data"], np.float64),
                             K=np.asarray(info["camera_matrix"]["data"], np.float64),
                             R=np.asarray(info["rectification_matrix"]["data"], np.float64),
                             P=np.asarray(info["projection_matrix"]["data"], np.float64), binning_x=0, binning_y=0,
                             roi=RoI(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
            writer.write(info_conn, stamp_ns, store.serialize_ros1(cam, CameraInfo.__msgtype__))
    nx, ny = board.get("inner_corners", (0, 0))
    square = float(board.get("square_mm", 0.0)) * 1e-3
    (out / "checkerboard.yaml").write_text(exports.yaml_text({
        "target_type": "checkerboard", "targetCols": int(nx), "targetRows": int(ny),
        "rowSpacingMeters": square, "colSpacingMeters": square}))
    written = ["data.bag", "checkerboard.yaml", "rolling_shutter.yaml", "row_times.csv"]
    delay_ns = round(timing[1] * 1e9, 6)
    (out / "rolling_shutter.yaml").write_text(exports.yaml_text({
        "line_delay_nanoseconds": delay_ns, "rows": int(truth.image_size[1]),
        "stamp": "the first row's mid-exposure", "row_time": "stamp + line_delay * row (Kalibr's RollingShutter)"}))
    (out / "row_times.csv").write_text(row_times_csv([p.name for p in images], timing[0], timing[1],
                                                     truth.image_size[1]))
    try:
        chain = exports.kalibr_camchain(truth.K, truth.dist, truth.image_size, truth.fisheye)
    except exports.Unrepresentable:   # k3.. != 0: Kalibr's radtan cannot hold the truth (truth/ still has it)
        return written
    chain["cam0"]["line_delay_nanoseconds"] = delay_ns
    (out / "camchain.yaml").write_text(exports.yaml_text(chain))
    return [*written, "camchain.yaml"]


def _colmap(images, truth, out: Path) -> list[str]:
    from camsim.calibrate import exports

    _copy_images(images, out)
    (out / "cameras.txt").write_text(exports.colmap_cameras_txt(truth.K, truth.dist, truth.image_size,
                                                                 truth.fisheye))
    model, params = exports.colmap_camera(truth.K, truth.dist, truth.image_size, truth.fisheye)
    (out / "colmap_args.txt").write_text(
        f"--ImageReader.camera_model {model} --ImageReader.camera_params {','.join(repr(p) for p in params)} "
        "--ImageReader.single_camera 1\n")
    return ["cameras.txt", "colmap_args.txt", "images/"]
