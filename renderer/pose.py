"""The one conversion from OpenCV extrinsics to Mitsuba's sensor frame.

OpenCV camera frame: x right, y down, z forward. Mitsuba's sensor frame: x left, y up, z forward, i.e. the
OpenCV frame rotated 180 degrees about z.
"""
from __future__ import annotations

import numpy as np

from ..optics.poses import camera_center

CV_TO_MITSUBA = np.diag([-1.0, -1.0, 1.0])


def mitsuba_to_world(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 Mitsuba ``to_world`` (sensor frame x left, y up) for OpenCV extrinsics (R, t)."""
    cv_to_world = np.eye(4)
    cv_to_world[:3, :3] = R.T
    cv_to_world[:3, 3] = camera_center(R, t)
    return cv_to_world @ np.diag([-1.0, -1.0, 1.0, 1.0])
