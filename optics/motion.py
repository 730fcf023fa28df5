"""Time in the render: the shutter's exposure window of each pixel row and the camera pose during the exposure.

Time t = 0 is the instant row 0 starts integrating. A shutter gives row r the window
[r t_line, r t_line + T] for exposure time T:

* global:      t_line = 0 (every row shares one window);
* rolling:     t_line given, or t_line = t_readout / H for a frame readout time t_readout over H rows;
* mechanical:  a focal-plane shutter whose two curtains cross the H rows in t_travel each: t_line = t_travel / H
  (the slit between them gives every row the same T).

The camera moves rigidly: centre c(t) = c_0 + v t (world, m/s) and camera-to-world rotation
C(t) = C_0 Exp([w]_x t) with w the angular velocity in the camera's own frame (rad/s). A constant body-frame
rate is exactly the slerp between two orientations, q(s) = q_0 (q_0^-1 q_1)^s with s = t / t_1 and
w = Log(C_0^T C_1) / t_1 (Shoemake 1985, "Animating rotation with quaternion curves", SIGGRAPH), so two poses
and velocities are one description. The rotation of a vector by r = w t is Rodrigues' formula
v' = v cos(theta) + (k x v) sin(theta) + k (k . v)(1 - cos(theta)), theta = |r|, k = r / theta (numpy reference;
per ray, Dr.Jit's quaternions do the same).

Object motion is rendered in sub-frames: the frame's span [0, (H - 1) t_line + T] is cut into K equal intervals,
objects are placed at each interval's mid-time, and each ray's time is drawn uniformly from the intersection of
its row's window with the interval, weighted by the intersection's length over T; the K renders sum to the
exposure. With K = 1 and no object motion the weight is 1 everywhere.

These numpy functions are the reference; ``camsim.renderer.motion`` holds what the camera plugin evaluates per
ray (Dr.Jit).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SHUTTERS = ("global", "rolling", "mechanical")


@dataclass(frozen=True)
class Shutter:
    """Exposure windows of the rows: row r integrates over [r line_time_s, r line_time_s + exposure_time_s]."""

    kind: str
    exposure_time_s: float
    line_time_s: float = 0.0
    rows: int = 1

    def __post_init__(self):
        if self.kind not in SHUTTERS:
            raise ValueError(f"shutter: must be one of {', '.join(SHUTTERS)}; got {self.kind!r}")
        if self.kind == "global" and self.line_time_s != 0:
            raise ValueError("shutter: a global shutter has line_time_s = 0")

    @classmethod
    def create(cls, kind: str, exposure_time_s: float, rows: int, line_time_s: float | None = None,
               frame_readout_s: float | None = None, curtain_travel_s: float | None = None) -> "Shutter":
        """The shutter with its line time: given, or frame readout (rolling) / curtain travel (mechanical) over
        the rows."""
        if kind == "global":
            line = 0.0
        elif kind == "rolling":
            line = line_time_s if line_time_s is not None else frame_readout_s / rows
        else:
            line = curtain_travel_s / rows
        return cls(kind, exposure_time_s, float(line), rows)

    @property
    def frame_span_s(self) -> float:
        """From the first row opening to the last row closing."""
        return (self.rows - 1) * self.line_time_s + self.exposure_time_s

    def subframe_windows(self, count: int) -> list[tuple[float, float]]:
        """K equal intervals covering the frame span, for object motion."""
        edges = np.linspace(0.0, self.frame_span_s, count + 1)
        return [(float(a), float(b)) for a, b in zip(edges[:-1], edges[1:])]


def rotation_vector_rotate(vectors: np.ndarray, rotation_vector: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: rotate ``vectors`` [..., 3] by the rotation vector r (axis r/|r|, angle |r|)."""
    r = np.asarray(rotation_vector, float)
    theta = float(np.linalg.norm(r))
    v = np.asarray(vectors, float)
    if theta == 0.0:
        return v.copy()
    k = r / theta
    return (v * math.cos(theta) + np.cross(k, v) * math.sin(theta)
            + np.outer(v @ k, k).reshape(v.shape) * (1.0 - math.cos(theta)))


def rotation_matrix(rotation_vector: np.ndarray) -> np.ndarray:
    """3x3 matrix Exp([r]_x) (columns: the rotated basis vectors)."""
    return rotation_vector_rotate(np.eye(3), rotation_vector).T


def rotation_log(Rm: np.ndarray) -> np.ndarray:
    """Rotation vector r with Exp([r]_x) = R (angle in [0, pi])."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(Rm).as_rotvec()


@dataclass(frozen=True)
class CameraMotion:
    """Rigid camera motion: ``linear_velocity_m_per_s`` of the centre in the world frame and
    ``angular_velocity_rad_per_s`` in the camera's own OpenCV frame (x right, y down, z forward)."""

    linear_velocity_m_per_s: tuple = (0.0, 0.0, 0.0)
    angular_velocity_rad_per_s: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def from_poses(cls, R0, t0, R1, t1, duration_s: float) -> "CameraMotion":
        """The constant-rate motion taking pose (R0, t0) at t = 0 to (R1, t1) at ``duration_s`` (slerp + lerp).
        R, t are OpenCV extrinsics (world -> camera)."""
        c0, c1 = -R0.T @ t0, -R1.T @ t1
        # C1 = C0 Exp(r) with C = R^T camera-to-world -> Exp(r) = R0 R1^T.
        r = rotation_log(R0 @ R1.T)
        return cls(tuple(map(float, (c1 - c0) / duration_s)), tuple(map(float, r / duration_s)))

    def pose_at(self, R0: np.ndarray, t0: np.ndarray, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Extrinsics (R, t) at ``time_s``: C(t) = C_0 Exp([w]_x t), c(t) = c_0 + v t."""
        c = -R0.T @ t0 + np.asarray(self.linear_velocity_m_per_s) * time_s
        C = R0.T @ rotation_matrix(np.asarray(self.angular_velocity_rad_per_s) * time_s)
        return C.T, -C.T @ c
