"""A camera estimate read from any format camsim writes (and the tools that share them), for scoring against a
truth: camsim's camera.json (with its geometric.json's full model and std where it sits beside it), OpenCV's
FileStorage (YAML, JSON or XML: camera_matrix, distortion_coefficients, image_width/height, fisheye_model,
std_deviations_intrinsics), ROS camera_info YAML (plumb_bob, rational_polynomial, equidistant), a Kalibr camchain
(pinhole with radtan or equidistant), an mrcal .cameramodel (LENSMODEL_PINHOLE, _OPENCV4/5/8/12) and a COLMAP
cameras.txt (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV, OPENCV_FISHEYE; its pixel
centres at +0.5, converted to OpenCV's).

Every estimate becomes K, a ``calibrate.models`` model with its full coefficient vector (OpenCV's order, or
Kannala-Brandt's), the image size, the views it carries (name, R, t; camsim's files only) and the std of its
parameters where the file holds them (camsim's own covariance; OpenCV's stdDeviationsIntrinsics). A file that
cannot be read, or a lens model camsim cannot project (mrcal's splined models, OpenCV's tilted sensor), is a
ValueError naming the file and what is allowed; a file with several cameras (a rig's camchain or cameras.txt) is
read camera by camera (``read_all``).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import jsonio, models
from .camera_model import CameraModel, View

MAX_BYTES = 16 * 1024 * 1024   # an estimate is a few kB; refuse to parse anything this large
FORMATS = ("camsim camera.json", "OpenCV FileStorage", "ROS camera_info", "Kalibr camchain", "mrcal .cameramodel",
           "COLMAP cameras.txt")


@dataclass
class Estimate:
    """One camera: ``K`` 3x3, ``model`` (calibrate.models) and its ``coefficients`` in the model's order,
    ``image_size`` (W, H), ``views`` (name, R, t) where the file has them, ``std`` by parameter name (fx, fy, cx,
    cy, k1, ...) where it has them, what ``source`` it was read as, and its ``name``."""

    K: np.ndarray
    model: models.Model
    coefficients: np.ndarray
    image_size: tuple[int, int]
    source: str
    name: str = "cam0"
    views: list[View] = field(default_factory=list)
    std: dict = field(default_factory=dict)
    T_cn_cnm1: np.ndarray | None = None   # a rig's camera: the 4x4 from the previous camera's frame to this one's

    def project_camera(self, points) -> np.ndarray:
        """Pixels (N, 2) of camera-frame points (N, 3)."""
        return models.project(self.model, self.K, self.coefficients, np.asarray(points, np.float64))

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.views]

    @property
    def R(self) -> list[np.ndarray]:
        return [v.R for v in self.views]

    @property
    def t(self) -> list[np.ndarray]:
        return [v.t for v in self.views]

    def parameters(self) -> dict[str, float]:
        """fx, fy, cx, cy and the model's coefficients by name."""
        k = self.K
        return {"fx": float(k[0, 0]), "fy": float(k[1, 1]), "cx": float(k[0, 2]), "cy": float(k[1, 2]),
                **dict(zip(self.model.coefficients, (float(v) for v in self.coefficients)))}


def _brown(dist, where: str) -> tuple[models.Model, np.ndarray]:
    """OpenCV's 4, 5, 8 or 12 coefficients as the smallest camsim model that holds them."""
    d = np.asarray(dist, np.float64).reshape(-1)
    if not np.all(np.isfinite(d)):
        raise ValueError(f"{where}: the distortion coefficients must be finite numbers; got {d.tolist()}")
    if d.size in (4, 5):
        return models.get("k1k2p1p2k3"), np.r_[d, np.zeros(5 - d.size)]
    if d.size == 8:
        return models.get("rational"), d
    if d.size == 12:
        return models.get("thin_prism"), d
    raise ValueError(f"{where}: {d.size} distortion coefficients; camsim scores OpenCV's 4, 5, 8 or 12 (the 14 of "
                     "the tilted sensor model are not supported)")


def _fisheye(dist, where: str) -> tuple[models.Model, np.ndarray]:
    d = np.asarray(dist, np.float64).reshape(-1)
    if d.size != 4 or not np.all(np.isfinite(d)):
        raise ValueError(f"{where}: a Kannala-Brandt (equidistant) camera has 4 finite coefficients; got "
                         f"{d.tolist()}")
    return models.get("fisheye"), d


def _K(fx, fy, cx, cy, where: str) -> np.ndarray:
    values = [float(v) for v in (fx, fy, cx, cy)]
    if not all(math.isfinite(v) for v in values) or values[0] <= 0 or values[1] <= 0:
        raise ValueError(f"{where}: fx, fy, cx, cy must be finite with fx, fy > 0; got {values}")
    return np.array([[values[0], 0.0, values[2]], [0.0, values[1], values[3]], [0.0, 0.0, 1.0]])


def _size(w, h, where: str) -> tuple[int, int]:
    try:
        size = (int(w), int(h))
    except (TypeError, ValueError):
        raise ValueError(f"{where}: the image size must be two whole numbers; got {w!r}, {h!r}") from None
    if min(size) < 1 or max(size) > 1_000_000 or (float(w), float(h)) != (float(size[0]), float(size[1])):
        raise ValueError(f"{where}: the image size must be whole numbers of pixels in 1..1e6; got {w!r}, {h!r}")
    return size


def read_all(path) -> list[Estimate]:
    """Every camera in the file (ValueError naming the file for what is not a camera estimate)."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise ValueError(f"{where}: no such file (an estimate: {', '.join(FORMATS)})")
    if path.stat().st_size > MAX_BYTES:
        raise ValueError(f"{where}: {path.stat().st_size} bytes, larger than a camera estimate can be "
                         f"({MAX_BYTES // 2 ** 20} MiB)")
    raw = path.read_bytes()
    if b"\0" in raw[:4096]:
        raise ValueError(f"{where}: a binary file, not a camera estimate ({', '.join(FORMATS)})")
    text = raw.decode("utf-8", errors="replace")
    if path.suffix == ".cameramodel" or text.lstrip().startswith(("#", "{")) and "'lensmodel'" in text:
        return [_mrcal(text, where)]
    if path.name.endswith("cameras.txt") or re.match(r"\s*(#.*\n\s*)*\d+\s+[A-Z_]+\s+\d+\s+\d+", text):
        return _colmap(text, where)
    if text.lstrip().startswith(("%YAML", "<?xml", "<opencv_storage")) or "opencv-matrix" in text or \
            '"type_id"' in text:
        return [_opencv(path, where)]
    doc = _structured(text, where)
    if isinstance(doc, dict) and {"K", "dist", "image_size"} <= set(doc):
        return [_camsim(path, where)]
    if isinstance(doc, dict) and "camera_matrix" in doc and "distortion_model" in doc:
        return [_ros(doc, where)]
    if isinstance(doc, dict) and doc and all(re.fullmatch(r"cam\d+", str(k)) for k in doc):
        return _kalibr(doc, where)
    raise ValueError(f"{where}: not a camera estimate camsim reads ({', '.join(FORMATS)})")


def _no_duplicates(pairs):
    keys = [k for k, _ in pairs]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup is not None:
        raise ValueError(f"duplicate key {dup!r}")
    return dict(pairs)


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (PyYAML keeps the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _structured(text: str, where: str):
    try:
        if text.lstrip().startswith("{"):
            return jsonio.loads(text, object_pairs_hook=_no_duplicates)
        jsonio.check_depth(text)   # flow collections nest like JSON's
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except (ValueError, yaml.YAMLError) as exc:
        first = str(exc).strip().splitlines()
        raise ValueError(f"{where}: not readable YAML or JSON ({' '.join(first[:2]) if first else 'empty'})") \
            from None


def _camsim(path: Path, where: str) -> Estimate:
    model = CameraModel.read_json(path)
    spec = model.model_spec
    coefficients = np.asarray(model.dist, np.float64)
    std = {}
    geometric = path.with_name("geometric.json")
    if geometric.is_file():   # camsim's own calibration: its full model (rational, thin prism) and its std
        try:
            g = jsonio.loads(geometric.read_text())
            if np.allclose(np.asarray(g.get("K"), np.float64), model.K, rtol=0, atol=1e-9):
                spec = models.get(g["model"])
                named = dict(zip(g["coefficient_names"], g["coefficients"]))
                coefficients = np.asarray([named.get(n, 0.0) for n in spec.coefficients], np.float64)
                std = {k: float(v) for k, v in g.get("std", {}).items()}
        except (ValueError, KeyError, TypeError, AttributeError):
            raise ValueError(f"{geometric}: beside {path.name} but not camsim's geometric.json (its model, "
                             "coefficients and std)") from None
    return Estimate(model.K, spec, coefficients, model.image_size, "camsim camera.json", views=list(model.views),
                    std=std)


def _opencv(path: Path, where: str) -> Estimate:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error:
        raise ValueError(f"{where}: not a readable OpenCV FileStorage file") from None
    try:
        K, dist = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
        if K is None or dist is None or K.shape != (3, 3):
            raise ValueError(f"{where}: an OpenCV FileStorage estimate needs camera_matrix (3x3) and "
                             "distortion_coefficients")
        size = _size(fs.getNode("image_width").real(), fs.getNode("image_height").real(), where)
        fisheye = int(fs.getNode("fisheye_model").real() or 0) == 1
        std_node = next((fs.getNode(k) for k in ("std_deviations_intrinsics", "stdDeviationsIntrinsics")
                         if not fs.getNode(k).empty()), None)
        std_values = None if std_node is None else std_node.mat()
    finally:
        fs.release()
    spec, coefficients = _fisheye(dist, where) if fisheye else _brown(dist, where)
    std = {}
    if std_values is not None:   # OpenCV's order: fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tx ty
        names = ("fx", "fy", "cx", "cy", *models.BROWN_ORDER) if not fisheye else ("fx", "fy", "cx", "cy",
                                                                                    *models.FISHEYE_ORDER)
        std = {n: float(v) for n, v in zip(names, np.ravel(std_values)) if n in ("fx", "fy", "cx", "cy")
               or n in spec.coefficients}
    return Estimate(_K(K[0, 0], K[1, 1], K[0, 2], K[1, 2], where), spec, coefficients, size, "OpenCV FileStorage",
                    std=std)


def _matrix(node, where: str, key: str) -> np.ndarray:
    try:
        return np.asarray(node["data"], np.float64).reshape(int(node["rows"]), int(node["cols"]))
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{where}: {key} must be {{rows, cols, data}} with rows x cols numbers") from None


def _ros(doc: dict, where: str) -> Estimate:
    K = _matrix(doc["camera_matrix"], where, "camera_matrix")
    d = _matrix(doc.get("distortion_coefficients", {"rows": 1, "cols": 0, "data": []}), where,
                "distortion_coefficients")
    model = doc["distortion_model"]
    if model == "equidistant":
        spec, coefficients = _fisheye(d, where)
    elif model in ("plumb_bob", "rational_polynomial"):
        spec, coefficients = _brown(d, where)
    else:
        raise ValueError(f"{where}: distortion_model {model!r}; camsim scores plumb_bob, rational_polynomial and "
                         "equidistant")
    if K.shape != (3, 3):
        raise ValueError(f"{where}: camera_matrix must be 3x3")
    return Estimate(_K(K[0, 0], K[1, 1], K[0, 2], K[1, 2], where), spec, coefficients,
                    _size(doc.get("image_width"), doc.get("image_height"), where), "ROS camera_info",
                    name=str(doc.get("camera_name", "cam0")))


def _kalibr(doc: dict, where: str) -> list[Estimate]:
    out = []
    for name in sorted(doc, key=lambda k: int(k[3:])):
        cam, at = doc[name], f"{where}: {name}"
        if not isinstance(cam, dict) or cam.get("camera_model") != "pinhole":
            raise ValueError(f"{at}: camera_model {cam.get('camera_model') if isinstance(cam, dict) else cam!r}; "
                             "camsim scores Kalibr's pinhole cameras")
        try:
            fu, fv, pu, pv = (float(v) for v in cam["intrinsics"])
            w, h = cam["resolution"]
            coeffs = cam["distortion_coeffs"]
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{at}: needs intrinsics [fu, fv, pu, pv], resolution [W, H] and "
                             "distortion_coeffs") from None
        kind = cam.get("distortion_model")
        if kind == "radtan":
            spec, coefficients = _brown(coeffs, at)
        elif kind == "equidistant":
            spec, coefficients = _fisheye(coeffs, at)
        else:
            raise ValueError(f"{at}: distortion_model {kind!r}; camsim scores radtan and equidistant")
        T = None
        if "T_cn_cnm1" in cam:
            T = np.asarray(cam["T_cn_cnm1"], np.float64) if _is_matrix(cam["T_cn_cnm1"], 4, 4) else None
            if T is None or not np.all(np.isfinite(T)):
                raise ValueError(f"{at}: T_cn_cnm1 must be a 4x4 matrix of finite numbers")
        out.append(Estimate(_K(fu, fv, pu, pv, at), spec, coefficients, _size(w, h, at), "Kalibr camchain",
                            name=name, T_cn_cnm1=T))
    return out


def _is_matrix(value, rows: int, cols: int) -> bool:
    return isinstance(value, list) and len(value) == rows and all(
        isinstance(r, list) and len(r) == cols and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                       for v in r) for r in value)


MRCAL_MODELS = {"LENSMODEL_PINHOLE": 0, "LENSMODEL_OPENCV4": 4, "LENSMODEL_OPENCV5": 5, "LENSMODEL_OPENCV8": 8,
                "LENSMODEL_OPENCV12": 12}


def _mrcal(text: str, where: str) -> Estimate:
    from .exports import read_mrcal_text

    try:
        doc = read_mrcal_text(text)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    if not isinstance(doc, dict) or "lensmodel" not in doc:
        raise ValueError(f"{where}: an mrcal .cameramodel is a dict with lensmodel, intrinsics, imagersize")
    kind = str(doc["lensmodel"])
    if kind not in MRCAL_MODELS:
        raise ValueError(f"{where}: lensmodel {kind!r} cannot be scored (camsim projects "
                         f"{', '.join(MRCAL_MODELS)})")
    p = np.asarray(doc.get("intrinsics", []), np.float64).reshape(-1)
    if p.size != 4 + MRCAL_MODELS[kind]:
        raise ValueError(f"{where}: {kind} has {4 + MRCAL_MODELS[kind]} intrinsics; got {p.size}")
    spec, coefficients = _brown(p[4:] if p.size > 4 else np.zeros(5), where)
    w, h = (list(doc.get("imagersize", [])) + [None, None])[:2]
    return Estimate(_K(*p[:4], where), spec, coefficients, _size(w, h, where), "mrcal .cameramodel")


COLMAP = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 4, "RADIAL": 5, "OPENCV": 8, "FULL_OPENCV": 12,
          "OPENCV_FISHEYE": 8}


def _colmap(text: str, where: str) -> list[Estimate]:
    from .exports import read_colmap_cameras_txt

    try:
        cameras = read_colmap_cameras_txt(text)
    except (ValueError, IndexError):
        raise ValueError(f"{where}: not a COLMAP cameras.txt (CAMERA_ID MODEL WIDTH HEIGHT PARAMS...)") from None
    out = []
    for cid, (kind, w, h, p) in sorted(cameras.items()):
        at = f"{where}: camera {cid}"
        if kind not in COLMAP or len(p) != COLMAP[kind]:
            raise ValueError(f"{at}: model {kind} with {len(p)} parameters; camsim scores "
                             f"{', '.join(f'{k} ({n})' for k, n in COLMAP.items())}")
        if kind in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
            f, cx, cy, *k = p
            fx = fy = f
            dist = (k + [0.0, 0.0])[:2] + [0.0, 0.0, 0.0]
        else:
            fx, fy, cx, cy, *dist = p
        spec, coefficients = _fisheye(dist, at) if kind == "OPENCV_FISHEYE" else \
            _brown(dist if dist else [0.0] * 5, at)
        # COLMAP's pixel centres sit at +0.5: OpenCV's cx = cx_colmap - 0.5
        out.append(Estimate(_K(fx, fy, cx - 0.5, cy - 0.5, at), spec, coefficients, _size(w, h, at),
                            "COLMAP cameras.txt", name=f"camera {cid}"))
    if not out:
        raise ValueError(f"{where}: no camera in the cameras.txt")
    return out
