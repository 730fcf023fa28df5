"""Camera model shared by ground truth and estimates: camera.json (camsim schema) and OpenCV FileStorage YAML.

Pinhole camera with OpenCV's 5-coefficient Brown-Conrady distortion [1, 2]:

    X_c = R X_w + t                      (R world -> camera, t in metres; camera x right, y down, z forward)
    x = X_c / Z_c,  y = Y_c / Z_c,       r^2 = x^2 + y^2
    x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y' = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
    u = fx x' + cx,  v = fy y' + cy     (pixels; (0, 0) is the centre of the top-left pixel)

camera.json is written with sorted keys and Python's float repr (the shortest text that reads back to the same
float64), so reading gives the same bits and the same model always gives a byte-identical file.

[1] D. C. Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 444-462, 1966.
[2] OpenCV calib3d documentation, "Camera Calibration and 3D Reconstruction".
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

_OPTIONAL = ("lens", "pixel_pitch_um", "fov_deg", "depth_of_field", "board")
_REQUIRED = ("image_size", "K", "dist")


@contextlib.contextmanager
def atomic_target(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path`` (os.replace is atomic on one
    file system), on error remove it, so readers never see a half-written file. The suffix is kept, because
    cv2.FileStorage picks its format from it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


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


def write_json_atomic(path: str | os.PathLike, data: dict) -> None:
    """Deterministic JSON (sorted keys, indent 2, float repr, trailing newline), written atomically."""
    text = json.dumps(to_plain(data), sort_keys=True, indent=2, allow_nan=False) + "\n"
    with atomic_target(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


@dataclass
class View:
    """One view's extrinsics: X_cam = R X_world + t, R 3x3 world -> camera, t in metres."""

    name: str
    R: np.ndarray
    t: np.ndarray

    def __post_init__(self):
        self.R = np.asarray(self.R, dtype=np.float64)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        if self.R.shape != (3, 3) or self.t.shape != (3,):
            raise ValueError(f"view {self.name!r}: R must be 3x3 and t 3 values, got {self.R.shape}, {self.t.shape}")

    @property
    def rvec(self) -> np.ndarray:
        """Rodrigues rotation vector (rad) of R."""
        return cv2.Rodrigues(self.R)[0].reshape(3)


@dataclass
class CameraModel:
    """Intrinsics (image_size (W, H) px, K 3x3 px, dist [k1, k2, p1, p2, k3]), per-view extrinsics and the
    optional physical description of the camera.json schema (docs/interfaces.md)."""

    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    views: list[View] = field(default_factory=list)
    lens: dict | None = None
    pixel_pitch_um: list[float] | None = None
    fov_deg: dict | None = None
    depth_of_field: dict | None = None
    board: dict | None = None

    def __post_init__(self):
        self.image_size = tuple(int(v) for v in self.image_size)
        self.K = np.asarray(self.K, dtype=np.float64)
        self.dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if len(self.image_size) != 2 or min(self.image_size) <= 0:
            raise ValueError(f"image_size must be [W, H] with positive values, got {list(self.image_size)}")
        if self.K.shape != (3, 3):
            raise ValueError(f"K must be 3x3, got shape {self.K.shape}")
        if self.dist.shape != (5,):
            raise ValueError(f"dist must be [k1, k2, p1, p2, k3] (5 values), got {self.dist.size}")

    def to_dict(self) -> dict:
        d = {
            "image_size": list(self.image_size),
            "K": self.K,
            "dist": self.dist,
            "views": [{"name": v.name, "R": v.R, "t": v.t} for v in self.views],
        }
        d.update({k: getattr(self, k) for k in _OPTIONAL if getattr(self, k) is not None})
        return to_plain(d)

    @classmethod
    def from_dict(cls, d: dict) -> "CameraModel":
        allowed = set(_REQUIRED) | {"views"} | set(_OPTIONAL)
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise ValueError(f"camera model: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        missing = [k for k in _REQUIRED if k not in d]
        if missing:
            raise ValueError(f"camera model: missing key(s) {missing}")
        views = []
        for i, v in enumerate(d.get("views", [])):
            if not {"name", "R", "t"} <= set(v):
                raise ValueError(f"camera model: views[{i}] needs 'name', 'R' and 't', has {sorted(v)}")
            views.append(View(v["name"], v["R"], v["t"]))
        return cls(d["image_size"], d["K"], d["dist"], views, **{k: d.get(k) for k in _OPTIONAL})

    def write_json(self, path: str | os.PathLike) -> None:
        write_json_atomic(path, self.to_dict())

    @classmethod
    def read_json(cls, path: str | os.PathLike) -> "CameraModel":
        try:
            d = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: cannot read a camera model: {e}") from e
        try:
            return cls.from_dict(d)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from e

    def write_opencv_yaml(self, path: str | os.PathLike, extra: dict | None = None) -> None:
        """OpenCV FileStorage YAML with the node names of OpenCV's calibration sample: image_width/height,
        camera_matrix, distortion_coefficients (5x1), nframes and extrinsic_parameters (one row
        [rvec, tvec] per view, rad and metres), board_width/height and square_size (m) when the board is
        known, view_names, then ``extra`` (name -> number or array) as given."""
        with atomic_target(path) as tmp:
            fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
            try:
                fs.write("image_width", self.image_size[0])
                fs.write("image_height", self.image_size[1])
                if self.board is not None:
                    fs.write("board_width", int(self.board["inner_corners"][0]))
                    fs.write("board_height", int(self.board["inner_corners"][1]))
                    fs.write("square_size", float(self.board["square_mm"]) * 1e-3)
                fs.write("camera_matrix", self.K)
                fs.write("distortion_coefficients", self.dist.reshape(5, 1))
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
        """Pixel positions (N, 2) of world points (N, 3, metres) seen in view ``view_index``."""
        v = self.views[view_index]
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 1, 3)
        uv, _ = cv2.projectPoints(pts, v.rvec, v.t, self.K, self.dist)
        return uv.reshape(-1, 2)
