"""Image mapping: undistortion and rectification by backward mapping through a look-up table, a forward-mapping
counterpart that shows why backward mapping is used, and an affine warp.

Backward mapping [1]: every output pixel (u', v') of the ideal pinhole camera K' (rotated by R, for
rectification) looks up where it came from in the distorted image,

    (x, y, 1) ~ R^-1 K'^-1 (u', v', 1),   (u, v) = K (x'(x, y), y'(x, y))      (distortion of camera_model)

and the image is resampled there (nearest, bilinear, bicubic or Lanczos-4). The source positions depend only on
the camera, so they are computed once into two float32 maps (map_x, map_y) by cv2.initUndistortRectifyMap and
reused for every image (``UndistortMap``); the per-image work is one cv2.remap. The forward direction needs
the inverse of the distortion (iterative, cv2.undistortPoints) and writes each source pixel to the output pixel
nearest its ideal position: where the mapping stretches the image (the periphery of a barrel lens, any zoom-in)
output pixels receive no source pixel and stay empty, the holes ``ForwardMap`` reports.

Pixel convention: OpenCV's, (0, 0) is the centre of the top-left pixel, in source, output and maps alike.

[1] R. Szeliski, "Computer Vision: Algorithms and Applications", 2nd ed., 2022, sec. 3.6.1 (forward and inverse
    warping); OpenCV imgproc documentation, "Geometric Image Transformations".
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .camera_model import CameraModel
from .projection import undistort_pixels

INTERPOLATION = {"nearest": cv2.INTER_NEAREST, "bilinear": cv2.INTER_LINEAR, "bicubic": cv2.INTER_CUBIC,
                 "lanczos": cv2.INTER_LANCZOS4}
METHODS = ("backward", "forward")


def interpolation_flag(name: str) -> int:
    """OpenCV flag for an interpolation name in ``INTERPOLATION``."""
    try:
        return INTERPOLATION[name]
    except KeyError:
        raise ValueError(f"interpolation {name!r}; allowed: {', '.join(INTERPOLATION)}") from None


def new_camera_matrix(model: CameraModel, alpha: float, new_size: tuple[int, int] | None = None,
                      centre_principal_point: bool = False) -> np.ndarray:
    """K' of the undistorted image (cv2.getOptimalNewCameraMatrix): ``alpha`` = 0 keeps only valid pixels (the
    image is cropped to the largest rectangle inside the undistorted footprint), 1 keeps every source pixel
    (black borders appear); values between interpolate. ``new_size`` (W, H) defaults to the model's size."""
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1]; got {alpha}")
    if model.fisheye:
        raise ValueError("alpha (cv2.getOptimalNewCameraMatrix) is for a brown_conrady camera; give a kannala_brandt "
                         "camera's new camera matrix")
    size = tuple(model.image_size)
    K_new, _ = cv2.getOptimalNewCameraMatrix(model.K, model.dist, size, alpha, tuple(new_size or size),
                                             centerPrincipalPoint=centre_principal_point)
    return K_new


def _check_image(image: np.ndarray, size: tuple[int, int], what: str) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim not in (2, 3) or image.shape[1::-1] != tuple(size):
        got = f"{image.shape[1]}x{image.shape[0]}" if image.ndim in (2, 3) else f"shape {image.shape}"
        raise ValueError(f"{what}: image is {got} px but the camera model's image_size is {size[0]}x{size[1]}")
    return image


@dataclass(frozen=True)
class UndistortMap:
    """Backward-mapping look-up table: output pixel (u', v') samples the source image at (map_x, map_y)[v', u'].

    ``K_new`` is the camera matrix of the output (size ``size`` (W', H')), ``source_size`` (W, H) the size of the
    images it applies to. Build it once per camera with ``undistort_map`` and call ``apply`` for every image.
    """

    map_x: np.ndarray
    map_y: np.ndarray
    K_new: np.ndarray
    source_size: tuple[int, int]

    @property
    def valid(self) -> np.ndarray:
        """Output pixels whose source position lies on the source image (centres of the edge pixels included)."""
        w, h = self.source_size
        return (self.map_x >= 0) & (self.map_x <= w - 1) & (self.map_y >= 0) & (self.map_y <= h - 1)

    def apply(self, image: np.ndarray, interpolation: str = "bilinear", border_value: float = 0) -> np.ndarray:
        """Resample ``image`` (H, W) or (H, W, C), any OpenCV depth; the dtype is kept (integer results are
        rounded and saturated, so bicubic and Lanczos overshoot at edges is clipped). Outside the source the
        output is ``border_value``."""
        image = _check_image(image, self.source_size, "undistort")
        return cv2.remap(image, self.map_x, self.map_y, interpolation_flag(interpolation),
                         borderMode=cv2.BORDER_CONSTANT, borderValue=border_value)


def undistort_map(model: CameraModel, K_new: np.ndarray | None = None, new_size: tuple[int, int] | None = None,
                  R: np.ndarray | None = None) -> UndistortMap:
    """The look-up table that undistorts images of ``model`` into the pinhole camera ``K_new`` (default: the
    model's K, i.e. the same focal length and principal point without distortion), optionally rotated by the
    rectifying rotation ``R`` (3x3, source camera -> output camera), output size ``new_size`` (W, H)."""
    K_new = model.K if K_new is None else np.asarray(K_new, dtype=np.float64)
    if K_new.shape != (3, 3):
        raise ValueError(f"the new camera matrix must be 3x3; got shape {K_new.shape}")
    size = tuple(int(v) for v in (new_size or model.image_size))
    init = cv2.fisheye.initUndistortRectifyMap if model.fisheye else cv2.initUndistortRectifyMap
    map_x, map_y = init(model.K, model.dist, R, K_new, size, cv2.CV_32FC1)
    return UndistortMap(map_x, map_y, K_new.copy(), tuple(model.image_size))


def undistort(image: np.ndarray, model: CameraModel, interpolation: str = "bilinear",
              K_new: np.ndarray | None = None) -> np.ndarray:
    """One image, map built for it alone (convenience; for many images build ``undistort_map`` once)."""
    return undistort_map(model, K_new).apply(image, interpolation)


@dataclass(frozen=True)
class ForwardResult:
    """A forward-mapped image, its holes (output pixels inside the source's footprint that no source pixel
    reached), the footprint (``valid``: pixels backward mapping fills) and the hole statistics."""

    image: np.ndarray
    holes: np.ndarray
    valid: np.ndarray

    @property
    def hole_count(self) -> int:
        return int(self.holes.sum())

    @property
    def hole_fraction(self) -> float:
        """Holes over footprint pixels."""
        return self.hole_count / max(int(self.valid.sum()), 1)


@dataclass(frozen=True)
class ForwardMap:
    """Forward mapping: source pixel (u, v) goes to output pixel ``index`` (flat, row-major; -1 when it lands
    outside the output). Source pixels that land on the same output pixel are averaged."""

    index: np.ndarray
    valid: np.ndarray
    source_size: tuple[int, int]

    @property
    def size(self) -> tuple[int, int]:
        return self.valid.shape[1], self.valid.shape[0]

    def apply(self, image: np.ndarray, fill_value: float = 0) -> ForwardResult:
        image = _check_image(image, self.source_size, "forward undistort")
        w, h = self.size
        planes = image.reshape(image.shape[0] * image.shape[1], -1).astype(np.float64)
        keep = self.index >= 0
        idx = self.index[keep]
        count = np.bincount(idx, minlength=w * h)
        sums = np.stack([np.bincount(idx, planes[keep, c], minlength=w * h) for c in range(planes.shape[1])], 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(count[:, None] > 0, sums / count[:, None], fill_value)
        if np.issubdtype(image.dtype, np.integer):
            info = np.iinfo(image.dtype)
            mean = np.clip(np.rint(mean), info.min, info.max)
        out = mean.astype(image.dtype).reshape((h, w) + image.shape[2:])
        return ForwardResult(out, (count.reshape(h, w) == 0) & self.valid, self.valid)


def forward_map(model: CameraModel, K_new: np.ndarray | None = None,
                new_size: tuple[int, int] | None = None) -> ForwardMap:
    """Splat targets of every source pixel centre: its ideal position K_new (x, y, 1) (cv2.undistortPoints run
    to convergence), rounded to the nearest output pixel."""
    K_new = model.K if K_new is None else np.asarray(K_new, dtype=np.float64)
    w, h = model.image_size
    ow, oh = tuple(int(v) for v in (new_size or model.image_size))
    v, u = np.mgrid[0:h, 0:w]
    dest = np.rint(undistort_pixels(model, np.stack([u.ravel(), v.ravel()], 1).astype(np.float64), K_new))
    inside = (dest[:, 0] >= 0) & (dest[:, 0] <= ow - 1) & (dest[:, 1] >= 0) & (dest[:, 1] <= oh - 1)
    index = np.where(inside, dest[:, 1] * ow + dest[:, 0], -1).astype(np.int64)
    valid = undistort_map(model, K_new, (ow, oh)).valid
    return ForwardMap(index, valid, (w, h))


def affine_matrix(scale: float = 1.0, rotation_deg: float = 0.0, translation_px: tuple[float, float] = (0.0, 0.0),
                  centre_px: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """2x3 matrix A of the map p' = A (p, 1): scale and rotate about ``centre_px``, then translate (pixels).
    Positive ``rotation_deg`` turns the image counter-clockwise as displayed (y down; cv2.getRotationMatrix2D)."""
    A = cv2.getRotationMatrix2D(tuple(float(c) for c in centre_px), float(rotation_deg), float(scale))
    A[:, 2] += translation_px
    return A


def warp_affine(image: np.ndarray, matrix: np.ndarray, size: tuple[int, int] | None = None,
                interpolation: str = "bilinear", border_value: float = 0) -> np.ndarray:
    """Output pixel p' takes the source value at A^-1 p' (backward mapping with the inverted 2x3 ``matrix``,
    cv2.warpAffine); ``size`` (W, H) defaults to the input's; dtype kept."""
    image = np.asarray(image)
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (2, 3):
        raise ValueError(f"affine matrix must be 2x3; got shape {matrix.shape}")
    size = tuple(int(v) for v in (size or image.shape[1::-1]))
    return cv2.warpAffine(image, matrix, size, flags=interpolation_flag(interpolation),
                          borderMode=cv2.BORDER_CONSTANT, borderValue=border_value)
