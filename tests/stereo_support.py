"""Helpers shared by the rig tests (tests/calibrate/test_stereo.py, tests/calibrate/test_stereo_rig_joint.py)."""
import numpy as np

from camsim.optics import poses


def central_differences(f, theta: np.ndarray) -> np.ndarray:
    """The Jacobian of ``f`` at ``theta`` by central differences, steps 1e-6 of each parameter (at least 1e-8)."""
    columns = []
    for i in range(theta.size):
        h = 1e-6 * max(abs(theta[i]), 1e-2)
        up, down = theta.copy(), theta.copy()
        up[i] += h
        down[i] -= h
        columns.append((f(up) - f(down)) / (2 * h))
    return np.stack(columns, axis=1)


def rig_views(rng, n=8, spread_m=0.2, distance_m=(0.5, 0.7)):
    """``n`` random rig poses looking at the board's middle from ``distance_m`` in front, ``spread_m`` aside."""
    out = []
    for _ in range(n):
        centre = np.array([0.1, 0.06, 0.0]) + np.r_[rng.uniform(-spread_m, spread_m, 2), -rng.uniform(*distance_m)]
        out.append(poses.look_at(centre, [0.1 + rng.normal(0, 0.02), 0.06 + rng.normal(0, 0.02), 0.0]))
    return out
