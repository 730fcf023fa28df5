"""Same corners, same bits on any number of cores: the calibration's estimate and std fields do not depend on the
BLAS or OpenCV thread count (calibrate.geometric.single_threaded pins both around the solver)."""
from __future__ import annotations

import os
import subprocess
import sys

SCRIPT = r"""
import sys
import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from camsim.calibrate.camera_model import json_text
from camsim.calibrate.pipeline import calibrate_detections
from camsim.calibrate.report import geometric_dict
from camsim.optics import boards, poses, projection

threads = int(sys.argv[1])
cv2.setNumThreads(threads)
rng = np.random.default_rng(4)
K = np.array([[820.0, 0, 322.0], [0, 818.0, 241.0], [0, 0, 1]])
dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
board = boards.object_points((9, 6), 0.025)
corners = []
for i in range(12):
    eye = np.array([0.1, 0.06, 0.0]) + np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), -0.45])
    R, t = poses.look_at(eye, [0.1 + rng.uniform(-0.02, 0.02), 0.06, 0.0])
    uv, _ = projection.project(K, dist, R, t, board)
    corners.append(uv + rng.normal(0.0, 0.1, uv.shape))
with threadpool_limits(limits=threads):
    run = calibrate_detections(corners, (640, 480), (9, 6), 25.0)
sys.stdout.write(json_text(geometric_dict(run.result)))
"""


def _calibrate(threads: int) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": str(threads),
           "MKL_NUM_THREADS": str(threads)}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(threads)], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_calibration_is_bit_identical_with_one_and_two_threads():
    one, two = _calibrate(1), _calibrate(2)
    assert '"std"' in one and '"fx"' in one
    assert one == two
