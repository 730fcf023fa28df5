"""The camera in the formats other calibration and reconstruction tools read, and the corners of every view.

Every writer takes the intrinsics in camsim's (OpenCV's) convention: K with (0, 0) the centre of the top-left
pixel, and either OpenCV's Brown-Conrady coefficients ``dist`` [k1, k2, p1, p2, k3 (, k4, k5, k6)] or, with
``fisheye=True``, the Kannala-Brandt coefficients [k1, k2, k3, k4] of ``cv2.fisheye``
(theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), r = f theta_d). A format that cannot
hold the model exactly is not written; ``write_camera_exports`` says why in its ``skipped`` entry.

- ROS ``camera_info`` YAML (camera_calibration_parsers' layout; ``ros_camera_info``, ``write_ros_yaml``):
  distortion_model ``plumb_bob`` (5 coefficients), ``rational_polynomial`` (8) or ``equidistant`` (the 4 KB
  coefficients, the name ROS's image_geometry uses for cv2.fisheye); P = [K | 0]. Same pixel convention as OpenCV.
- ROS stereo camera_info (``ros_stereo_camera_info``): a rig's pair as left.yaml and right.yaml, each with its
  rectification R and P = [K' | (Tx, 0, 0)] from cv2.stereoRectify, Tx = -fx' B on the right.
- Kalibr camchain YAML [1]: ``cam0`` with camera_model ``pinhole``, intrinsics [fu, fv, pu, pv], resolution
  [W, H], distortion_model ``radtan`` [k1, k2, r1, r2] (OpenCV's k1, k2, p1, p2; no k3, so a model with k3 != 0
  is skipped) or ``equidistant`` [k1, k2, k3, k4] (cv2.fisheye's). Kalibr measures corners with OpenCV (the same
  pixel convention), as mrcal-from-kalibr's plain conversion also shows. A rig's chain
  (``kalibr_rig_camchain``) gives cam1.. their ``T_cn_cnm1`` (camera n-1's coordinates to camera n's).
- COLMAP ``cameras.txt`` [2]: ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS``, model ``OPENCV`` (fx fy cx cy k1 k2 p1 p2)
  when k3 = 0, ``FULL_OPENCV`` (fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6, radial (1 + k1 r^2 + k2 r^4 + k3 r^6) /
  (1 + k4 r^2 + k5 r^4 + k6 r^6)) otherwise, ``OPENCV_FISHEYE`` (fx fy cx cy k1 k2 k3 k4) for KB. COLMAP puts the
  centre of the top-left pixel at (0.5, 0.5): cx_colmap = cx + 0.5, cy_colmap = cy + 0.5.
- mrcal ``.cameramodel`` [3]: a Python dict literal with ``lensmodel`` LENSMODEL_OPENCV4 (k1 k2 p1 p2), _OPENCV5
  (+ k3), _OPENCV8 (+ k4 k5 k6) or _OPENCV12 (+ the thin-prism s1 s2 s3 s4), ``intrinsics`` [fx, fy, cx, cy,
  distortion...], ``imagersize`` [W, H] and ``extrinsics`` rt_cam_ref (Rodrigues vector, translation: reference
  -> camera; zeros: the camera is the reference). mrcal's OpenCV models are OpenCV's projection with OpenCV's pixel
  convention (mrcal-from-ros and mrcal-from-kalibr copy the numbers unchanged [3]). mrcal has no Kannala-Brandt model:
  fisheye is skipped.

Corners (``write_corners``): for every view the detected corners (ids, pixels) and the true projection of every
board corner in front of the camera and inside the image, with the board's object points, as ``corners.json``
and one row per (view, id) in ``corners.csv``; also the coverage map (cells of an image grid with a detected
corner) so a camsim dataset can benchmark another calibrator.

[1] Kalibr wiki, "Supported models" and "Multiple camera calibration" (camchain.yaml: camera_model, intrinsics,
    distortion_model, distortion_coeffs, resolution, rostopic).
[2] COLMAP, src/colmap/sensor/models.h (OpenCVCameraModel, FullOpenCVCameraModel, OpenCVFisheyeCameraModel) and
    the documentation's "Output Format" (cameras.txt) and "Camera Models" pages (pixel centre convention).
[3] mrcal documentation, "Camera model file formats" and "Lens models" (https://mrcal.secretsauce.net/
    cameramodels.html, lensmodels.html); mrcal-from-ros(1), mrcal-from-kalibr(1).
"""
from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path

import numpy as np
import yaml

from .camera_model import CameraModel, json_text, to_plain


class Unrepresentable(ValueError):
    """The format cannot hold this camera model exactly."""


def _brown(dist) -> np.ndarray:
    """The 8 coefficients k1, k2, p1, p2, k3, k4, k5, k6 of OpenCV's 4, 5, 8 or 12 (Unrepresentable: thin-prism
    terms s1..s4 that are not zero, which none of these formats holds)."""
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    if d.size not in (4, 5, 8, 12):
        raise ValueError(f"Brown-Conrady coefficients are 4, 5, 8 or 12 numbers (OpenCV order); got {d.size}")
    if d.size == 12:
        if np.any(d[8:]):
            raise Unrepresentable("the format has no thin-prism terms (s1..s4 of this model are not zero)")
        d = d[:8]
    return np.r_[d, np.zeros(8 - d.size)] if d.size < 8 else d


def _fisheye(dist) -> np.ndarray:
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    if d.size != 4:
        raise ValueError(f"Kannala-Brandt coefficients are 4 numbers [k1, k2, k3, k4]; got {d.size}")
    return d


def yaml_text(doc: dict) -> str:
    """``doc`` as the YAML these tools read: block maps, each list on one line in flow style, Python's float repr
    (reads back to the same float64)."""
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100000)


def _matrix(m) -> dict:
    m = np.asarray(m, dtype=np.float64)
    return {"rows": int(m.shape[0]), "cols": int(m.shape[1]), "data": [float(x) for x in m.reshape(-1)]}


def ros_camera_info(K, dist, image_size, camera_name: str = "camsim", fisheye: bool = False) -> dict:
    """The camera as ROS's camera_info (camera_calibration_parsers' writeCalibrationYml), keys in the order it
    writes them: image_width, image_height, camera_name, camera_matrix (K), distortion_model plumb_bob (1x5 [k1,
    k2, p1, p2, k3]), rational_polynomial (1x8) or, for a kannala_brandt camera, equidistant (1x4 [k1, k2, k3,
    k4], cv2.fisheye's order), distortion_coefficients, rectification_matrix (identity: a monocular camera) and
    projection_matrix P = [K | 0] (3x4: the rectified image keeps K; Tx = Ty = 0). Matrices are {rows, cols,
    data} with data row-major. ``camera_name`` keeps only letters, digits and '_' (camera_info_manager's rule),
    others become '_'."""
    K = np.asarray(K, np.float64)
    if fisheye:
        model, d = "equidistant", _fisheye(dist)
    else:
        d8 = _brown(dist)
        model, d = ("plumb_bob", d8[:5]) if not np.any(d8[5:]) else ("rational_polynomial", d8)
    name = re.sub(r"[^A-Za-z0-9_]", "_", str(camera_name)) or "camera"
    return {"image_width": int(image_size[0]), "image_height": int(image_size[1]), "camera_name": name,
            "camera_matrix": _matrix(K), "distortion_model": model,
            "distortion_coefficients": _matrix(d.reshape(1, -1)), "rectification_matrix": _matrix(np.eye(3)),
            "projection_matrix": _matrix(np.c_[K, np.zeros(3)])}


def write_ros_yaml(path: str | os.PathLike, model: CameraModel, camera_name: str = "camsim", dist=None) -> None:
    """``ros_camera_info`` of ``model`` (with ``dist``: those OpenCV coefficients instead of the model's, e.g. an
    estimate's own 8) as ``yaml_text``, the file camera_calibration_parsers and camera_info_manager read (ROS 1
    and 2). Unrepresentable (nothing written) for thin-prism terms."""
    info = ros_camera_info(model.K, model.dist if dist is None else dist, model.image_size, camera_name,
                           model.fisheye)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(yaml_text(info), encoding="utf-8")


def kalibr_camchain(K, dist, image_size, fisheye: bool = False, rostopic: str = "/cam0/image_raw") -> dict:
    """Kalibr camchain with one camera, cam0 (module docstring); Unrepresentable when k3..k6 are not zero."""
    K = np.asarray(K, np.float64)
    if fisheye:
        model, d = "equidistant", _fisheye(dist)
    else:
        d8 = _brown(dist)
        if np.any(d8[4:]):
            raise Unrepresentable("Kalibr's radtan model has k1, k2, p1, p2 only; this model has k3..k6 != 0")
        model, d = "radtan", d8[:4]
    return {"cam0": {"camera_model": "pinhole", "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                                                                float(K[1, 2])],
                     "distortion_model": model, "distortion_coeffs": [float(v) for v in d],
                     "resolution": [int(image_size[0]), int(image_size[1])], "rostopic": rostopic}}


def _relative(p: dict, q: dict) -> tuple[np.ndarray, np.ndarray]:
    """(R, T) of camera ``q`` relative to camera ``p``, both given relative to one reference (X = R X_ref + T):
    X_q = R X_p + T with R = R_q R_p^T, T = T_q - R T_p."""
    R = np.asarray(q["R"], np.float64) @ np.asarray(p["R"], np.float64).T
    return R, np.asarray(q["T"], np.float64).reshape(3) - R @ np.asarray(p["T"], np.float64).reshape(3)


def kalibr_rig_camchain(cameras: list[dict]) -> dict:
    """Kalibr camchain of a rig: ``cameras`` in chain order, each {"K", "dist", "image_size", "fisheye" (optional),
    "R", "T"} with (R, T) the camera relative to the first (X_c = R X_0 + T, metres; the first's the identity).
    cam0..camN-1 as ``kalibr_camchain`` writes cam0, rostopic /camC/image_raw, and for C >= 1 ``T_cn_cnm1``: the
    4x4 transform that takes camera C-1's coordinates to camera C's ("always with respect to the last camera in
    the chain" [1]), [[R_C R_{C-1}^T, T_C - R_C R_{C-1}^T T_{C-1}], [0, 0, 0, 1]] row by row. Unrepresentable
    when a camera's model is not radtan or equidistant."""
    chain = {}
    for c, cam in enumerate(cameras):
        entry = kalibr_camchain(cam["K"], cam["dist"], cam["image_size"], cam.get("fisheye", False),
                                f"/cam{c}/image_raw")["cam0"]
        if c:
            R, T = _relative(cameras[c - 1], cam)
            entry["T_cn_cnm1"] = [[float(v) for v in row] for row in np.r_[np.c_[R, T], [[0.0, 0.0, 0.0, 1.0]]]]
        chain[f"cam{c}"] = entry
    return chain


def ros_stereo_camera_info(a: dict, b: dict, image_size) -> dict:
    """The camera_info pair ROS's stereo tools read (camera_calibration's stereo calibrator writes it;
    image_geometry's StereoCameraModel uses it) for cameras ``a`` and ``b``, each {"name", "K", "dist", "fisheye"
    (optional), "R", "T"} relative to a common reference (X = R X_ref + T). cv2.stereoRectify (alpha 0,
    CALIB_ZERO_DISPARITY; cv2.fisheye's for two fisheye cameras) of b relative to a gives each camera its
    rectification R_i and projection P_i = [K' | (Tx, 0, 0)]: the left camera's Tx = 0, the right's Tx = -fx' B
    with B the baseline (image_geometry: baseline = -Tx / fx). The left is whichever of the two lies at smaller x
    along the rectified baseline. Returns {"left": (name, info), "right": (name, info)}; Unrepresentable for a
    pair whose baseline is mostly vertical (ROS's stereo model is horizontal)."""
    import cv2

    size = (int(image_size[0]), int(image_size[1]))

    def rectify(p, q):
        R, T = _relative(p, q)
        Kp, Kq = np.asarray(p["K"], np.float64), np.asarray(q["K"], np.float64)
        dp, dq = (np.asarray(x["dist"], np.float64).reshape(-1, 1) for x in (p, q))
        if p.get("fisheye", False) and q.get("fisheye", False):
            return cv2.fisheye.stereoRectify(Kp, dp, Kq, dq, size, R, T.reshape(3, 1), cv2.CALIB_ZERO_DISPARITY)[:4]
        if p.get("fisheye", False) or q.get("fisheye", False):
            raise Unrepresentable("a stereo pair of a fisheye and a pinhole camera has no common rectification")
        return cv2.stereoRectify(Kp, dp, Kq, dq, size, R, T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY,
                                 alpha=0)[:4]

    R1, R2, P1, P2 = rectify(a, b)
    if abs(P2[1, 3]) > abs(P2[0, 3]):
        raise Unrepresentable(f"the baseline of {a['name']} and {b['name']} is vertical; ROS's stereo camera model "
                              "is horizontal (Tx only)")
    if P2[0, 3] > 0:  # b lies to the left of a
        a, b = b, a
        R1, R2, P1, P2 = rectify(a, b)
    out = {}
    for side, cam, R_rect, P in (("left", a, R1, P1), ("right", b, R2, P2)):
        info = ros_camera_info(cam["K"], cam["dist"], size, cam["name"], cam.get("fisheye", False))
        info["rectification_matrix"], info["projection_matrix"] = _matrix(R_rect), _matrix(P)
        out[side] = (cam["name"], info)
    return out


def colmap_camera(K, dist, image_size, fisheye: bool = False) -> tuple[str, list[float]]:
    """(COLMAP model name, params) with COLMAP's principal point (OpenCV's + 0.5 px)."""
    K = np.asarray(K, np.float64)
    head = [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]) + 0.5, float(K[1, 2]) + 0.5]
    if fisheye:
        return "OPENCV_FISHEYE", head + [float(v) for v in _fisheye(dist)]
    d8 = _brown(dist)
    if not np.any(d8[4:]):
        return "OPENCV", head + [float(v) for v in d8[:4]]
    return "FULL_OPENCV", head + [float(v) for v in d8]


def colmap_cameras_txt(K, dist, image_size, fisheye: bool = False, camera_id: int = 1) -> str:
    """COLMAP's cameras.txt with one camera (the header COLMAP writes, then one line)."""
    model, params = colmap_camera(K, dist, image_size, fisheye)
    return ("# Camera list with one line of data per camera:\n"
            "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
            "# Number of cameras: 1\n"
            f"{camera_id} {model} {int(image_size[0])} {int(image_size[1])} " + " ".join(repr(p) for p in params)
            + "\n")


def read_colmap_cameras_txt(text: str) -> dict[int, tuple[str, int, int, list[float]]]:
    """camera_id -> (model, width, height, params) from a cameras.txt."""
    out = {}
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            f = line.split()
            out[int(f[0])] = (f[1], int(f[2]), int(f[3]), [float(v) for v in f[4:]])
    return out


def mrcal_cameramodel(K, dist, image_size, fisheye: bool = False) -> dict:
    """The mrcal .cameramodel content (module docstring); Unrepresentable for fisheye."""
    if fisheye:
        raise Unrepresentable("mrcal has no Kannala-Brandt (cv2.fisheye) lens model")
    K = np.asarray(K, np.float64)
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    d8 = _brown(d[:8] if d.size == 12 else d)
    if d.size == 12 and np.any(d[8:]):
        model = "LENSMODEL_OPENCV12"
    elif np.any(d8[5:]):
        model, d = "LENSMODEL_OPENCV8", d8
    elif d8[4] != 0:
        model, d = "LENSMODEL_OPENCV5", d8[:5]
    else:
        model, d = "LENSMODEL_OPENCV4", d8[:4]
    return {"lensmodel": model,
            "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])] + [float(v) for v in d],
            "imagersize": [int(image_size[0]), int(image_size[1])], "extrinsics": [0.0] * 6}


def mrcal_text(model: dict) -> str:
    """A .cameramodel file: a comment line, then the dict as a Python literal, one key a line (float repr)."""
    lines = ["# generated by camsim; intrinsics are fx,fy,cx,cy,distortion0,distortion1,...", "{"]
    for key in ("lensmodel", "intrinsics", "imagersize", "extrinsics"):
        value = model[key]
        text = repr(value) if isinstance(value, str) else "[ " + ", ".join(repr(v) for v in value) + " ]"
        lines.append(f"    {key!r}: {text},")
    return "\n".join(lines + ["}", ""])


def read_mrcal_text(text: str) -> dict:
    """Parse a .cameramodel (Python literal) with ast.literal_eval, as mrcal's own reader does for this format;
    ValueError for what is not a literal or nests too deep for Python's parser."""
    import ast

    try:
        return ast.literal_eval("\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#")))
    except (SyntaxError, RecursionError, MemoryError) as e:
        raise ValueError(f"not an mrcal .cameramodel literal ({type(e).__name__})") from None


def write_camera_exports(out_dir: str | os.PathLike, model: CameraModel, name: str = "camsim", dist=None,
                         skip=()) -> dict:
    """Write camera_ros.yaml (ROS), camchain.yaml (Kalibr), cameras.txt (COLMAP) and camera.cameramodel (mrcal)
    into ``out_dir`` for ``model`` (its distortion_model: Brown-Conrady, or the kannala_brandt fisheye; with
    ``dist``, 4-12 Brown-Conrady coefficients in OpenCV's order instead of a Brown-Conrady model's dist), leaving
    out the file names in ``skip``. Returns {"files": {name: path}, "skipped": {name: reason}}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fisheye = model.fisheye
    if fisheye and dist is not None:
        raise ValueError("dist replaces a Brown-Conrady model's coefficients; this model is kannala_brandt")
    K, size = model.K, model.image_size
    dist = model.dist if dist is None else dist
    files, skipped = {}, {}
    writers = {
        "camera_ros.yaml": lambda: yaml_text(ros_camera_info(K, dist, size, name, fisheye)),
        "camchain.yaml": lambda: yaml_text(kalibr_camchain(K, dist, size, fisheye)),
        "cameras.txt": lambda: colmap_cameras_txt(K, dist, size, fisheye),
        "camera.cameramodel": lambda: mrcal_text(mrcal_cameramodel(K, dist, size, fisheye)),
    }
    for fname, make in writers.items():
        if fname in skip:
            continue
        try:
            text = make()
        except Unrepresentable as exc:
            skipped[fname] = str(exc)
            continue
        (out / fname).write_text(text, encoding="utf-8")
        files[fname] = out / fname
    return {"files": files, "skipped": skipped}


# --- corners ------------------------------------------------------------------------------------------------

CSV_COLUMNS = ("view", "id", "X_m", "Y_m", "Z_m", "u_detected_px", "v_detected_px", "u_true_px", "v_true_px")


def corner_records(names, detections, truth_uv, object_points, image_size, grid=(8, 6)) -> dict:
    """The corners document: per view ``name``, ``detected`` {ids, uv} (None: nothing found), ``true`` {ids, uv}
    (the truth's projection of the board corners in front of the camera and inside the image), and the
    detected corners' coverage map over a ``grid`` (cols, rows) of the image and its fraction.

    ``detections``: per view (ids (N,), uv (N, 2)) or None; ``truth_uv``: per view (M, 2) pixels of every object
    point (NaN where behind the camera); ``object_points``: (M, 3) board-frame metres, index = id."""
    from camsim.optics.boards import coverage_map

    w, h = image_size
    views, all_uv = [], []
    for name, det, uv in zip(names, detections, truth_uv):
        uv = np.asarray(uv, np.float64)
        ok = np.isfinite(uv).all(axis=1) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) \
            & (uv[:, 1] <= h - 0.5)
        record = {"name": name, "true": {"ids": np.nonzero(ok)[0], "uv": uv[ok]}, "detected": None}
        if det is not None:
            ids, duv = np.asarray(det[0], np.int64), np.asarray(det[1], np.float64).reshape(-1, 2)
            record["detected"] = {"ids": ids, "uv": duv}
            all_uv.append(duv)
        views.append(record)
    covered = coverage_map(all_uv, (w, h), grid)
    return to_plain({"image_size": [int(w), int(h)], "pixel_convention": "OpenCV: (0, 0) is the centre of the "
                     "top-left pixel", "object_points_m": np.asarray(object_points, np.float64),
                     "coverage": {"grid": list(grid), "fraction": float(covered.mean()),
                                  "cells": covered.astype(int)}, "views": views})


def corners_csv(records: dict) -> str:
    """One row per (view, id) that was detected or is truly visible; empty fields where one of them is missing."""
    obj = np.asarray(records["object_points_m"], np.float64)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for v in records["views"]:
        true = dict(zip(v["true"]["ids"], v["true"]["uv"]))
        det = dict(zip(v["detected"]["ids"], v["detected"]["uv"])) if v["detected"] else {}
        for i in sorted(set(true) | set(det)):
            d, t = det.get(i), true.get(i)
            writer.writerow([v["name"], i, *(repr(float(c)) for c in obj[i]),
                             *(("", "") if d is None else (repr(float(d[0])), repr(float(d[1])))),
                             *(("", "") if t is None else (repr(float(t[0])), repr(float(t[1]))))])
    return buf.getvalue()


def write_corners(out_dir: str | os.PathLike, records: dict) -> dict[str, Path]:
    """corners.json (``corner_records``) and corners.csv into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "corners.json").write_text(json_text(records), encoding="utf-8")
    (out / "corners.csv").write_text(corners_csv(records), encoding="utf-8")
    return {"corners.json": out / "corners.json", "corners.csv": out / "corners.csv"}
