"""Camera poses: OpenCV extrinsics (R world->camera, t) from look-at or yaw/pitch/roll, and generated view sets.

OpenCV camera frame: x right, y down, z forward. A point X_w maps to X_c = R X_w + t. (Mitsuba's sensor frame
is converted to in one place, ``camsim.renderer.pose``.)
"""
from __future__ import annotations

import math

import numpy as np


def look_at(position_m, target_m, up=(0.0, -1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a camera at ``position_m`` looking at ``target_m``; ``up`` is the world direction that appears
    up in the image (its projection on the image plane points to -y)."""
    c = np.asarray(position_m, float)
    z = np.asarray(target_m, float) - c
    z /= np.linalg.norm(z)
    down = -np.asarray(up, float)
    x = np.cross(down, z)
    norm = np.linalg.norm(x)
    if norm < 1e-9:
        raise ValueError("the up vector is parallel to the viewing direction")
    x /= norm
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def _rot(axis: int, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def yaw_pitch_roll(position_m, yaw_pitch_roll_deg) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) for a camera at ``position_m`` whose axes start aligned with the world axes and are turned by yaw
    (about the camera's y, down), then pitch (about its x, right), then roll (about its z, forward), degrees.
    Camera-to-world rotation: R_y(yaw) R_x(pitch) R_z(roll); positive pitch tilts the view downwards (+y)."""
    yaw, pitch, roll = (math.radians(a) for a in yaw_pitch_roll_deg)
    # Positive pitch about x (right) turns z towards -y; negate so that +pitch looks down (+y, OpenCV down).
    c2w = _rot(1, yaw) @ _rot(0, -pitch) @ _rot(2, roll)
    R = c2w.T
    return R, -R @ np.asarray(position_m, float)


def rotation_from_euler_deg(rx: float, ry: float, rz: float) -> np.ndarray:
    """Object rotation R_z R_y R_x (degrees about world x, then y, then z), for placing targets."""
    return _rot(2, math.radians(rz)) @ _rot(1, math.radians(ry)) @ _rot(0, math.radians(rx))


def camera_center(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return -R.T @ t


def generate_views(count: int, look_at_m, distance_m: tuple[float, float], max_tilt_deg: float,
                   max_roll_deg: float, look_at_jitter_m: float, rng: np.random.Generator,
                   accept=None, max_tries: int = 2000, cells=None,
                   candidates: int = 16) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random calibration views around a target centre: distance uniform in ``distance_m``, viewing direction
    tilted from the target normal (world -z side) by up to ``max_tilt_deg`` with a uniform azimuth, roll up to
    ``max_roll_deg``, aim point jittered. ``accept(R, t)`` rejects views (e.g. the board leaving the image).

    Coverage: with ``cells(R, t)`` (a boolean grid over the image, True where the view puts corners, e.g.
    ``boards.coverage_map``) each view is the best of ``candidates`` accepted random views: the one that adds
    the most cells not yet covered by the views before it (ties: the first), a greedy set cover that spreads
    corners over the whole image, image corners included, as a calibration needs to pin the distortion there."""
    centre = np.asarray(look_at_m, float)
    views: list[tuple[np.ndarray, np.ndarray]] = []
    pool: list[tuple[int, tuple[np.ndarray, np.ndarray]]] = []
    covered = None
    for _ in range(max_tries * (1 if cells is None else candidates)):
        if len(views) == count:
            return views
        if cells is not None and len(pool) == candidates:
            gain = [int(np.sum(c & ~covered)) if covered is not None else int(np.sum(c)) for c, _ in pool]
            best = int(np.argmax(gain))
            covered = pool[best][0] if covered is None else covered | pool[best][0]
            views.append(pool[best][1])
            pool = []
            continue
        tilt = math.radians(max_tilt_deg) * math.sqrt(rng.uniform())  # more views near the largest tilts
        azimuth = rng.uniform(0.0, 2.0 * math.pi)
        dist = rng.uniform(*distance_m)
        direction = np.array([math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
                              -math.cos(tilt)])
        aim = centre + rng.uniform(-look_at_jitter_m, look_at_jitter_m, 3) * np.array([1.0, 1.0, 0.0])
        R, t = look_at(aim + dist * direction, aim)
        roll = _rot(2, math.radians(rng.uniform(-max_roll_deg, max_roll_deg)))
        R, t = roll @ R, roll @ t
        if accept is None or accept(R, t):
            if cells is None:
                views.append((R, t))
            else:
                pool.append((np.asarray(cells(R, t), bool), (R, t)))
    raise ValueError(f"could only generate {len(views)} of {count} views that keep the target in the image; "
                     "widen distance_m or reduce max_tilt_deg")
