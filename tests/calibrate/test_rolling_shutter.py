"""calibrate.rolling_shutter against corners projected here from the model it states (camsim.optics.motion's
rolling shutter and steady motion) with Gaussian noise: the line delay comes back within 3 of its own std, and
over seeds its errors in units of that std scatter like a unit normal."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from camsim.calibrate import models
from camsim.calibrate import rolling_shutter as rs
from camsim.calibrate.geometric import board_object_points

K = np.array([[1081.0, 0.0, 319.5], [0.0, 1081.0, 239.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.1, 0.05, 0.0, 0.0, 0.0])
OBJ = board_object_points((9, 6), 0.025).astype(np.float64)
LINE_S, EXPOSURE_S, PERIOD_S = 30e-6, 1e-3, 0.05


def _frames(rng, sigma=0.05, n=6, velocity=(0.4, 0.05, 0.0), omega=(0.0, 0.2, 0.1)):
    """Corners of n frames: row v's time k T + v t_line + T_exp / 2, solved for the row it lands in (fixed
    point), camera centre c0 + v tau, rotation C0 Exp(w tau)."""
    C0 = np.eye(3)
    c0 = np.array([0.06, 0.06, -0.55])
    frames = []
    for k in range(n):
        v_row = np.full(len(OBJ), 240.0)
        for _ in range(20):
            tau = k * PERIOD_S + v_row * LINE_S + EXPOSURE_S / 2
            C = C0 @ rs._exp_many(tau[:, None] * np.asarray(omega))
            Xc = np.einsum("nji,nj->ni", C, OBJ - (c0 + tau[:, None] * np.asarray(velocity)))
            uv = models.project(models.get("k1k2p1p2k3"), K, DIST, Xc)
            v_row = uv[:, 1]
        frames.append((np.arange(len(OBJ)), uv + rng.normal(0, sigma, uv.shape)))
    return frames


def test_the_line_delay_comes_back_within_its_std():
    fit = rs.estimate(_frames(np.random.default_rng(0)), OBJ, K, DIST, frame_period_s=PERIOD_S,
                      exposure_time_s=EXPOSURE_S)
    assert abs(fit.line_time_s - LINE_S) < 3 * fit.std_s, (fit.line_time_s, fit.std_s)
    assert fit.std_s < 0.01 * LINE_S          # a measurement, not a guess: under 1 % of the delay
    np.testing.assert_allclose(fit.velocity_m_per_s, [0.4, 0.05, 0.0], atol=0.01)
    assert fit.rms_px == pytest.approx(0.05 * math.sqrt(2), rel=0.15)


def test_its_std_is_honest_over_seeds():
    """40 noise draws: the errors over the reported std have a standard deviation within the chi-square 99 % band
    of 1 for 40 samples (0.76-1.25), and the mean within 3 / sqrt(40)."""
    z = []
    for seed in range(40):
        fit = rs.estimate(_frames(np.random.default_rng(100 + seed)), OBJ, K, DIST, frame_period_s=PERIOD_S,
                          exposure_time_s=EXPOSURE_S)
        z.append((fit.line_time_s - LINE_S) / fit.std_s)
    z = np.array(z)
    assert 0.76 < z.std(ddof=1) < 1.25 and abs(z.mean()) < 3 / math.sqrt(len(z)), (z.mean(), z.std(ddof=1))


def test_too_few_frames_are_refused():
    frames = _frames(np.random.default_rng(1), n=2)
    with pytest.raises(ValueError, match="at least 3 frames"):
        rs.estimate(frames + [None], OBJ, K, DIST, frame_period_s=PERIOD_S)
