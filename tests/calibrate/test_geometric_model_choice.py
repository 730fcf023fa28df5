"""``calibration.model: auto`` and ``auto_pinhole`` (geometric.choose_model) on random cameras with small tangential
and higher-order terms, the board seen only near the image centre (0.6-1 m, 20 views): where BIC's choice leaves
the principal point or focal length biased beyond 3 of its own std, auto_pinhole keeps p1, p2, and auto's std,
which includes what the left-out terms could do (geometric.include_omitted_terms), stays honest.

Cameras as the docstring of choose_model measures them: fx 900-1400 px (fy within 0.2 %), the principal point
within 15 px of the centre, k1 -0.35..0.05, k2 -0.05..0.15, p1, p2 within 1e-3, k3 within 0.05; the corners exact
projections (cv2.projectPoints) plus 0.05 px of Gaussian noise. An honest, unbiased estimate puts one of the four
pinhole parameters beyond 3 std in at most 4 x 0.27 % = 1.1 % of the cameras (less: fx and fy correlate), so 24
cameras show it more than twice with probability below 1e-3; BIC did so in about a third of them (measured on 30
cameras x 8 noise draws: 34 %, auto 1.7 %)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import scipy.linalg

from camsim.calibrate import compare
from camsim.calibrate.camera_model import CameraModel
from camsim.calibrate.geometric import board_object_points, calibrate_camera
from camsim.optics import poses

W, H = 1280, 960
PATTERN, SQUARE_M = (9, 6), 0.025
BOARD = board_object_points(PATTERN, SQUARE_M).astype(np.float64)
CAMERAS = 24


def _camera(rng):
    f = rng.uniform(900, 1400)
    K = np.array([[f, 0, (W - 1) / 2 + rng.uniform(-15, 15)], [0, f * rng.uniform(0.998, 1.002),
                                                                (H - 1) / 2 + rng.uniform(-15, 15)], [0, 0, 1.0]])
    dist = np.array([rng.uniform(-0.35, 0.05), rng.uniform(-0.05, 0.15), rng.uniform(-1e-3, 1e-3),
                     rng.uniform(-1e-3, 1e-3), rng.uniform(-0.05, 0.05)])
    return K, dist


def _corners(K, dist, rng, n=20, distance_m=(0.6, 1.0)):
    def inside(R, t):
        uv = cv2.projectPoints(BOARD, cv2.Rodrigues(R)[0], t, K, dist)[0].reshape(-1, 2)
        return np.all((BOARD @ R.T + t)[:, 2] > 0) and np.all((uv > 20) & (uv < np.array([W, H]) - 21))

    views = poses.generate_views(n, BOARD.mean(axis=0), distance_m, 40.0, 15.0, 0.02, rng, accept=inside)
    return [cv2.projectPoints(BOARD, cv2.Rodrigues(R)[0], t, K, dist)[0].reshape(-1, 2)
            + rng.normal(0, 0.05, (len(BOARD), 2)) for R, t in views]


def _cameras():
    """(truth, noisy corners) of each of the CAMERAS random cameras."""
    for k in range(CAMERAS):
        rng = np.random.default_rng(1000 + k)
        K, dist = _camera(rng)
        yield CameraModel((W, H), K, dist), _corners(K, dist, rng)


def _max_z(result, truth, names=None, own: bool = False) -> float:
    """The largest |error| / std of ``names`` (default: every free intrinsic); with ``own`` in the chosen fit's own
    std (without the omitted terms)."""
    std = result.std_own if own and result.std_own else result.std
    names = names or result.covariance.intrinsic_names
    return max(abs(r.error) / std[r.parameter] for r in compare.compare(result, truth) if r.parameter in names)


PINHOLE = ("fx", "fy", "cx", "cy")


def test_auto_keeps_the_terms_that_would_bias_the_pinhole():
    auto_fails = bic_fails = 0
    for truth, corners in _cameras():
        auto = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model="auto_pinhole")
        auto_fails += _max_z(auto, truth, PINHOLE) > 3
        by_bic = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model="auto")
        bic_fails += _max_z(by_bic, truth, PINHOLE, own=True) > 3
        # the same fits: BIC's choice is the least BIC of auto_pinhole's table
        assert by_bic.model == min((r for r in auto.selection if r["usable"]), key=lambda r: r["bic"])["model"]
        if auto.model == "k1k2":   # kept the smaller model: its step to k1k2p1p2 moved no pinhole parameter
            assert next(r for r in auto.selection if r["model"] == "k1k2")["pinhole_shift_std"] < 1
    print(f"pinhole beyond 3 std: auto_pinhole {auto_fails}, BIC's choice in its own std {bic_fails} of {CAMERAS}")
    assert auto_fails <= 2, (auto_fails, bic_fails)
    assert bic_fails >= 3, bic_fails   # the cameras expose BIC's choice (an honest estimate: P < 1e-3)


def test_auto_std_includes_the_terms_it_leaves_out():
    """``auto`` keeps BIC's choice and widens its covariance by what the next model's terms could do
    (geometric.include_omitted_terms): every free intrinsic within 3 of that std. An honest std puts one of the
    6-8 free intrinsics beyond 3 std in about 1 - 0.9973^7 = 1.9 % of the cameras, 0.45 of 24 (Poisson: 4 or more
    with P = 0.0012); in the fit's own std BIC's choice does so far more often."""
    widened = own = 0
    for truth, corners in _cameras():
        auto = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model="auto")
        if auto.omitted_terms_of is None:   # the largest usable model: nothing left out
            assert auto.std_own is None
            continue
        big = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model=auto.omitted_terms_of)
        alone = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model=auto.model)
        assert alone.std == auto.std_own   # the own std is the fixed model's
        # the widened covariance of the shared parameters (intrinsics and poses): the own, plus the positive part of
        # the gap to the bigger fit's (in units of the own std: (A + |A|) / 2, |A| = sqrtm(A^2)), plus the shift's
        # outer product
        names = alone.covariance.names
        assert names == auto.covariance.names and set(names) <= set(big.covariance.names)
        ib = [big.covariance.names.index(n) for n in names]
        gap = big.covariance.cov[np.ix_(ib, ib)] - alone.covariance.cov
        D = np.sqrt(np.diag(alone.covariance.cov))
        g = gap / np.outer(D, D)

        def vector(fit):   # every free parameter's value by name: intrinsics, then each view's rvec and t
            poses = np.c_[fit.rvecs, fit.t].ravel()
            intrinsics = [fit.values[n] for n in fit.covariance.intrinsic_names]
            every = dict(zip(fit.covariance.names, intrinsics + list(poses)))
            return np.array([every[n] for n in names])

        d = vector(alone) - vector(big)
        expect = alone.covariance.cov + 0.5 * (g + np.real(scipy.linalg.sqrtm(g @ g))) * np.outer(D, D) + np.outer(d, d)
        scale = np.sqrt(np.outer(np.diag(expect), np.diag(expect)))
        assert np.max(np.abs(auto.covariance.cov - expect) / scale) < 1e-6
        assert [auto.std[n] for n in alone.covariance.intrinsic_names] == pytest.approx(
            np.sqrt(np.diag(expect))[:len(alone.covariance.intrinsic_names)], rel=1e-6)
        widened += _max_z(auto, truth) > 3
        own += _max_z(auto, truth, own=True) > 3
    print(f"a free intrinsic beyond 3 std: {widened} of {CAMERAS} cameras with the omitted terms, {own} without")
    assert widened <= 3, (widened, own)
    assert own >= 3, own
