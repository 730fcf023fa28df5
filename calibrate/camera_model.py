"""Camera model shared by ground truth and estimates: camera.json (camsim schema) and OpenCV FileStorage YAML with
the node names of OpenCV's calibration sample (camera.yml); the other tools' formats (ROS camera_info, Kalibr,
mrcal, COLMAP) are written by ``calibrate.exports``.

Pinhole camera with OpenCV's 5-coefficient Brown-Conrady distortion [1, 2] (``distortion_model``
brown_conrady, the default: a file without the key is one), dist = [k1, k2, p1, p2, k3]:

    X_c = R X_w + t                      (R world -> camera, t in metres; camera x right, y down, z forward)
    x = X_c / Z_c,  y = Y_c / Z_c,       r^2 = x^2 + y^2
    x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y' = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
    u = fx x' + cx,  v = fy y' + cy     (pixels; (0, 0) is the centre of the top-left pixel)

or the Kannala-Brandt fisheye [3] of cv2.fisheye (``distortion_model`` kannala_brandt; Kalibr's pinhole-equi,
ROS's equidistant, COLMAP's OPENCV_FISHEYE), dist = [k1, k2, k3, k4]:

    theta = atan2(sqrt(X_c^2 + Y_c^2), Z_c),   theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
    (x', y') = theta_d (X_c, Y_c) / sqrt(X_c^2 + Y_c^2),   u = fx x' + cx,  v = fy y' + cy

camera.json is written with sorted keys and Python's float repr (the shortest text that reads back to the same
float64), so reading gives the same bits and the same model always gives a byte-identical file. Its format is
the JSON Schema (draft 2020-12) shipped beside this module, camera.schema.json (``SCHEMA_PATH``, ``json_schema()``).

[1] D. C. Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 444-462, 1966.
[2] OpenCV calib3d documentation, "Camera Calibration and 3D Reconstruction".
[3] J. Kannala, S. S. Brandt, "A generic camera model and calibration method for conventional, wide-angle, and
    fish-eye lenses", IEEE TPAMI 28(8), 1335-1340, 2006.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from camsim.optics import projection

from . import jsonio, models

MAX_IMAGE_SIZE_PX = 65535
BROWN_CONRADY, KANNALA_BRANDT = "brown_conrady", "kannala_brandt"
# distortion_model -> the coefficient names of dist (OpenCV's order) and the calibrate.models model that projects it.
DISTORTION_MODELS = {BROWN_CONRADY: (("k1", "k2", "p1", "p2", "k3"), "k1k2p1p2k3"),
                     KANNALA_BRANDT: (models.FISHEYE_ORDER, "fisheye")}
_OPTIONAL = ("distortion_model", "lens", "pixel_pitch_um", "fov_deg", "depth_of_field", "board")
_REQUIRED = ("image_size", "K", "dist")
SCHEMA_PATH = Path(__file__).with_name("camera.schema.json")
SCHEMA_ID = "urn:camsim:camera-schema:0.1"   # camera.json has no version key (the reader refuses unknown keys)


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of camera.json, as shipped in camera.schema.json."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _numbers(value, shape: tuple, what: str, vector: bool = False) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` with finite entries (not booleans or text), else ValueError;
    ``vector`` also takes a row or column of that many values (OpenCV's (1, 5) and (3, 1))."""
    try:
        array = np.asarray(value, dtype=np.float64)
        if vector and array.size == shape[0] and max(array.shape, default=0) == array.size:
            array = array.reshape(shape)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape or not np.all(np.isfinite(array)) or _has_non_number(value):
        raise ValueError(f"{what} must be {' x '.join(map(str, shape))} finite numbers; got {_short(value)}")
    return array


def _has_non_number(value) -> bool:
    """A boolean or text anywhere in ``value`` (numpy would read True as 1 and "640" as 640.0)."""
    return isinstance(value, (bool, str, bytes)) or (isinstance(value, (list, tuple))
                                                     and any(_has_non_number(v) for v in value))


def _short(value) -> str:
    text = json.dumps(np.asarray(value).tolist() if isinstance(value, np.ndarray) else value, default=str) \
        if isinstance(value, (list, tuple, np.ndarray)) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def to_plain(value):
    """numpy arrays and scalars -> lists, floats and ints; non-finite floats -> None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [to_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def json_text(data: dict) -> str:
    """Deterministic JSON (sorted keys, indent 2, float repr, trailing newline)."""
    return json.dumps(to_plain(data), sort_keys=True, indent=2, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike, data: dict) -> None:
    """``json_text(data)`` into ``path`` (camsim's commands write into a staging folder that appears whole)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json_text(data), encoding="utf-8")


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


@dataclass
class View:
    """One view's extrinsics: X_cam = R X_world + t, R 3x3 world -> camera, t in metres."""

    name: str
    R: np.ndarray
    t: np.ndarray

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"views: a view name must be a non-empty string; got {self.name!r}")
        self.R = _numbers(self.R, (3, 3), f"view {self.name!r}: R")
        self.t = _numbers(self.t, (3,), f"view {self.name!r}: t", vector=True)
        if np.abs(self.R).max() > 1 + 1e-6 or not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6) \
                or not np.linalg.det(self.R) > 0:
            raise ValueError(f"view {self.name!r}: R must be a rotation (orthonormal, determinant +1)")

    @property
    def rvec(self) -> np.ndarray:
        """Rodrigues rotation vector (rad) of R."""
        return cv2.Rodrigues(self.R)[0].reshape(3)


@dataclass
class CameraModel:
    """Intrinsics (image_size (W, H) px, K 3x3 px, ``distortion_model`` and its ``dist``: brown_conrady [k1, k2,
    p1, p2, k3] or kannala_brandt [k1, k2, k3, k4]), per-view extrinsics and the optional physical description of
    the camera.json schema (camera.schema.json, docs/interfaces.md)."""

    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    views: list[View] = field(default_factory=list)
    lens: dict | None = None
    pixel_pitch_um: list[float] | None = None
    fov_deg: dict | None = None
    depth_of_field: dict | None = None
    board: dict | None = None
    distortion_model: str = BROWN_CONRADY

    def __post_init__(self):
        size = _numbers(self.image_size, (2,), "image_size")
        if not np.all(size == np.round(size)) or size.min() < 1 or size.max() > MAX_IMAGE_SIZE_PX:
            raise ValueError(f"image_size must be [W, H], whole numbers of pixels in 1..{MAX_IMAGE_SIZE_PX}; got "
                             f"{np.asarray(self.image_size).tolist()}")
        self.image_size = (int(size[0]), int(size[1]))
        self.K = _numbers(self.K, (3, 3), "K")
        K = self.K
        if not (K[0, 0] > 0 and K[1, 1] > 0 and K[0, 1] == K[1, 0] == K[2, 0] == K[2, 1] == 0 and K[2, 2] == 1):
            raise ValueError(f"K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0 (no skew); got "
                             f"{K.tolist()}")
        w, h = self.image_size
        if not (-w <= K[0, 2] <= 2 * w and -h <= K[1, 2] <= 2 * h and max(K[0, 0], K[1, 1]) <= 1e3 * max(w, h)):
            raise ValueError(f"K: the principal point ({K[0, 2]:g}, {K[1, 2]:g}) px or focal length "
                             f"({K[0, 0]:g}, {K[1, 1]:g}) px does not fit a {w}x{h} image")
        if not isinstance(self.distortion_model, str) or self.distortion_model not in DISTORTION_MODELS:
            raise ValueError(f"distortion_model must be one of {', '.join(DISTORTION_MODELS)}; got "
                             f"{self.distortion_model!r}")
        names = DISTORTION_MODELS[self.distortion_model][0]
        self.dist = _numbers(self.dist, (len(names),), f"dist [{', '.join(names)}] ({self.distortion_model})",
                             vector=True)

    @property
    def fisheye(self) -> bool:
        return self.distortion_model == KANNALA_BRANDT

    @property
    def model_spec(self) -> models.Model:
        """The calibrate.models model whose coefficient vector is ``dist``."""
        return models.get(DISTORTION_MODELS[self.distortion_model][1])

    @property
    def coefficient_names(self) -> tuple[str, ...]:
        return DISTORTION_MODELS[self.distortion_model][0]

    def to_dict(self) -> dict:
        d = {
            "image_size": list(self.image_size),
            "K": self.K,
            "dist": self.dist,
            "views": [{"name": v.name, "R": v.R, "t": v.t} for v in self.views],
        }
        d.update({k: getattr(self, k) for k in _OPTIONAL if getattr(self, k) is not None})
        if not self.fisheye:   # the default: files of a Brown-Conrady camera stay as they were before the key
            del d["distortion_model"]
        return to_plain(d)

    @classmethod
    def from_dict(cls, d: dict) -> "CameraModel":
        if not isinstance(d, dict):
            raise ValueError("a camera model is a JSON object with image_size, K, dist and views")
        allowed = set(_REQUIRED) | {"views"} | set(_OPTIONAL)
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise ValueError(f"camera model: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        missing = [k for k in _REQUIRED if k not in d]
        if missing:
            raise ValueError(f"camera model: missing key(s) {missing}")
        views = []
        if not isinstance(d.get("views", []), list):
            raise ValueError("camera model: views must be a list")
        for i, v in enumerate(d.get("views", [])):
            if not isinstance(v, dict) or not {"name", "R", "t"} <= set(v):
                raise ValueError(f"camera model: views[{i}] needs 'name', 'R' and 't'")
            views.append(View(v["name"], v["R"], v["t"]))
        names = [v.name for v in views]
        if len(set(names)) != len(names):
            raise ValueError(f"camera model: view names repeat ({sorted(n for n in set(names) if names.count(n) > 1)})")
        return cls(d["image_size"], d["K"], d["dist"], views, **{k: d[k] for k in _OPTIONAL if k in d})

    def write_json(self, path: str | os.PathLike) -> None:
        write_json(path, self.to_dict())

    @classmethod
    def read_json(cls, path: str | os.PathLike) -> "CameraModel":
        try:
            d = jsonio.loads(Path(path).read_text(encoding="utf-8"), parse_constant=_no_constant)
        except OSError as e:
            raise ValueError(f"{path}: cannot read a camera model ({e.strerror or e})") from None
        except (UnicodeDecodeError, ValueError) as e:
            raise ValueError(f"{path}: not a camera.json ({str(e).splitlines()[0]})") from None
        try:
            return cls.from_dict(d)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from e

    def write_opencv_yaml(self, path: str | os.PathLike, extra: dict | None = None, dist=None) -> None:
        """OpenCV FileStorage YAML with the node names of OpenCV's calibration sample: image_width/height,
        board_width/height and square_size (m) when the board is known, fisheye_model 1 for a kannala_brandt
        camera (the sample's flag for cv2.fisheye; absent: Brown-Conrady), camera_matrix,
        distortion_coefficients (5x1, a fisheye's 4x1; ``dist`` when given: an estimate's own 8 or 12), nframes
        and extrinsic_parameters (one row [rvec, tvec] per view, rad and metres), view_names, then ``extra``
        (name -> number or array) as given."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        try:
            fs.write("image_width", self.image_size[0])
            fs.write("image_height", self.image_size[1])
            if self.board is not None:
                fs.write("board_width", int(self.board["inner_corners"][0]))
                fs.write("board_height", int(self.board["inner_corners"][1]))
                fs.write("square_size", float(self.board["square_mm"]) * 1e-3)
            if self.fisheye:
                fs.write("fisheye_model", 1)
            fs.write("camera_matrix", self.K)
            fs.write("distortion_coefficients", np.asarray(self.dist if dist is None else dist,
                                                           dtype=np.float64).reshape(-1, 1))
            if self.views:
                fs.write("nframes", len(self.views))
                fs.write("extrinsic_parameters", np.array([np.r_[v.rvec, v.t] for v in self.views]))
                fs.startWriteStruct("view_names", cv2.FileNode_SEQ)
                for v in self.views:
                    fs.write("", v.name)
                fs.endWriteStruct()
            for name, value in (extra or {}).items():
                if np.ndim(value):
                    value = np.asarray(value, dtype=np.float64)
                elif isinstance(value, (bool, int, np.bool_, np.integer)):
                    value = int(value)
                elif not isinstance(value, str):
                    value = float(value)
                fs.write(name, value)
        finally:
            fs.release()

    def project(self, points_world: np.ndarray, view_index: int) -> np.ndarray:
        """Pixel positions (N, 2) of world points (N, 3, metres) seen in view ``view_index`` (optics.projection)."""
        v = self.views[view_index]
        return projection.project(self.K, self.dist, v.R, v.t, points_world, fisheye=self.fisheye)[0]

    def project_camera(self, points_camera: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of camera-frame points (N, 3) through the model (calibrate.models.project, cv2)."""
        return models.project(self.model_spec, self.K, self.dist, points_camera)

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Normalized image points (N, 2) of ``pixels`` (calibrate.models.unproject: NaN where a fisheye's ray is
        not in front of the lens plane)."""
        return models.unproject(self.model_spec, self.K, self.dist, pixels)
