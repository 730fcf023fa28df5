"""The joint solve of rigs of three or more cameras (calibrate.stereo.rig_calibrate, camsim.rig): its Jacobian and
the pair propagation against central differences, its predicted std against a Monte Carlo over noisy corners of a
known 4-camera rig in which some cameras miss some views or part of the board, the joint std against the pairwise
solve's, and a rendered 3-camera rig against the truth.

Monte Carlo: the board corners of a known rig are projected with OpenCV's camera model (a corner outside a
camera's image, or dropped on purpose, is not observed), Gaussian noise of 0.1 px is added and the rig is solved
TRIALS times. Coverage: the errors over the predicted std of every extrinsic (camera k from camera 0, the derived
pairs and the baselines) must fall within 1, 2, 3 std as often as a normal variable's (68.3, 95.4, 99.7 %),
within four binomial standard errors counted over trials (one trial's errors are correlated); the errors whitened
by the full extrinsic covariance (independent N(0, 1) if it is right) the same, counted over every component.
Spread: per extrinsic parameter, RMS error / RMS predicted std must lie within the chi-square(TRIALS) limits of a
sample's (two-sided 0.1 %, Bonferroni over the parameters); pooled over the whitened components, chi-square of
their count.
"""
from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from scipy import stats

from camsim.calibrate import stereo
from camsim.cli import main
from camsim.optics import poses
from conftest import ci_sized_config, write_config
from stereo_support import central_differences, rig_views

OBJ = np.array([[i * 0.025, j * 0.025, 0.0] for j in range(6) for i in range(9)])
SIZE = (640, 480)
INTRINSICS = [  # each camera's own model: k1 k2; k1 k2; k1 alone; k1 k2 p1 p2
    (np.array([[1070.0, 0, 322], [0, 1068, 238], [0, 0, 1]]), np.array([-0.1, 0.05, 0.0, 0.0, 0.0])),
    (np.array([[1095.0, 0, 318], [0, 1096, 243], [0, 0, 1]]), np.array([-0.08, 0.03, 0.0, 0.0, 0.0])),
    (np.array([[1120.0, 0, 330], [0, 1118, 236], [0, 0, 1]]), np.array([-0.05, 0.0, 0.0, 0.0, 0.0])),
    (np.array([[1050.0, 0, 316], [0, 1052, 244], [0, 0, 1]]), np.array([-0.09, 0.04, 2e-4, -1e-4, 0.0])),
]
RIG = [(np.eye(3), np.zeros(3))] + [poses.yaw_pitch_roll(p, a) for p, a in (
    ([0.08, 0.0, 0.0], [-3.0, 0.5, 0.2]), ([0.04, -0.05, 0.0], [-1.5, 2.5, 0.0]),
    ([-0.07, 0.01, 0.01], [3.0, -0.5, -0.3]))]
# (camera, view, corners kept): a view a camera misses (None: all), or sees only part of (a coded board's way).
DROPPED = [(0, 5, None), (2, 2, None), (3, 0, None), (1, 6, OBJ[:, 0] < 0.11)]
TRIALS = 40


def _views(rng, n=8):
    return rig_views(rng, n, spread_m=0.15, distance_m=(0.55, 0.7))


def _truth_pixels(views, cameras=4):
    """[camera][view] (N, 2) true corners, NaN where not observed (outside the image or DROPPED)."""
    out = []
    for c in range(cameras):
        (K, d), (R_c, T_c) = INTRINSICS[c], RIG[c]
        per_view = []
        for R, t in views:
            uv = cv2.projectPoints(OBJ, cv2.Rodrigues(R_c @ R)[0], R_c @ t + T_c, K, d)[0].reshape(-1, 2)
            uv[~((uv >= 0).all(axis=1) & (uv <= np.subtract(SIZE, 1)).all(axis=1))] = np.nan
            per_view.append(uv)
        out.append(per_view)
    for c, v, keep in DROPPED:
        if c < cameras and v < len(views):
            out[c][v] = None if keep is None else np.where(keep[:, None], out[c][v], np.nan)
    return out


def _noisy(rng, truth, sigma=0.1):
    return [[None if uv is None else uv + rng.normal(0, sigma, uv.shape) for uv in per_view] for per_view in truth]


def _start(cameras):
    """Each camera's own calibration: the truth, a little off."""
    off = np.array([[1.002, 1, 1], [1, 0.998, 1], [1, 1, 1]])
    return [(K * off, d) for K, d in INTRINSICS[:cameras]]


def _truth_theta(result, views):
    """The true theta in the layout of ``result.parameter_names``."""
    values = {}
    for c, (cam, (K, d)) in enumerate(zip(result.cameras, INTRINSICS)):
        values.update({f"{cam}.{p}": v for p, v in zip(("fx", "fy", "cx", "cy"), K[[0, 1, 0, 1], [0, 1, 2, 2]])})
        values.update({f"{cam}.{p}": v for p, v in zip(stereo.DIST_NAMES, d)})
        if c > 0:
            r, T = cv2.Rodrigues(RIG[c][0])[0].ravel(), RIG[c][1]
            values.update({f"{cam}.{p}": v for p, v in zip(("rx", "ry", "rz", "tx", "ty", "tz"), np.r_[r, T])})
    for name, (R, t) in zip(result.views, views):
        values.update({f"{name}.{p}": v for p, v in zip(("rx", "ry", "rz", "tx", "ty", "tz"),
                                                         np.r_[cv2.Rodrigues(R)[0].ravel(), t])})
    return np.array([values[n] for n in result.parameter_names])


def _pair_truth(j, k):
    R = RIG[k][0] @ RIG[j][0].T
    return np.r_[cv2.Rodrigues(R)[0].ravel(), RIG[k][1] - R @ RIG[j][1]]


def test_joint_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    views = _views(rng, 3)
    truth = _truth_pixels(views, cameras=3)
    truth[0][1], truth[2][0] = None, np.where((OBJ[:, 1] < 0.07)[:, None], truth[2][0], np.nan)  # + DROPPED's
    corners = _noisy(rng, truth)
    layout = stereo._Layout(tuple(d for _, d in INTRINSICS[:3]), tuple(np.flatnonzero(d) for _, d in INTRINSICS[:3]))
    obs = [[(c, OBJ[np.isfinite(corners[c][v]).all(axis=1)], corners[c][v][np.isfinite(corners[c][v]).all(axis=1)])
            for c in range(3) if corners[c][v] is not None] for v in range(3)]
    theta = [np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], d[np.flatnonzero(d)]] for K, d in INTRINSICS[:3]]
    theta += [np.r_[cv2.Rodrigues(R)[0].ravel(), T] for R, T in RIG[1:3]]
    theta += [np.r_[cv2.Rodrigues(R)[0].ravel(), t] for R, t in views]
    theta = np.concatenate(theta)
    _, J = stereo._residuals_and_jacobian(theta, layout, obs)
    fd = central_differences(lambda x: stereo.residuals(x, layout, obs), theta)
    scale = np.abs(fd).max(axis=0)
    assert np.all(scale > 0)  # every parameter, the partly seen views' included, moves some residual
    assert np.max(np.abs(J - fd) / scale) < 1e-5


def test_pair_propagation_matches_finite_differences():
    rng = np.random.default_rng(5)
    x = np.r_[rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3)]
    r, T, G_j, G_k = stereo._relative(x[:3], x[3:6], x[6:9], x[9:])
    R = cv2.Rodrigues(x[6:9])[0] @ cv2.Rodrigues(x[:3])[0].T
    np.testing.assert_allclose(cv2.Rodrigues(r)[0], R, atol=1e-14)
    np.testing.assert_allclose(T, x[9:] - R @ x[3:6], atol=1e-14)
    fd = np.empty((6, 12))
    for i in range(12):
        up, down = x.copy(), x.copy()
        up[i] += 1e-6
        down[i] -= 1e-6
        fd[:, i] = (np.r_[stereo._relative(*up.reshape(4, 3))[:2]] - np.r_[stereo._relative(*down.reshape(4, 3))[:2]]
                    ).ravel() / 2e-6
    np.testing.assert_allclose(np.hstack([G_j, G_k]), fd, atol=1e-8)


def test_joint_std_matches_monte_carlo_and_beats_pairwise():
    rng = np.random.default_rng(11)
    views = _views(rng)
    truth = _truth_pixels(views)
    # Every camera misses something, and the views it sees in full with camera 0 are the pairwise solve's.
    for c in range(1, 4):
        full = [v for v in range(len(views)) if truth[0][v] is not None and truth[c][v] is not None
                and np.isfinite(truth[0][v]).all() and np.isfinite(truth[c][v]).all()]
        assert 3 <= len(full) < len(views), (c, full)
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    z, z_baseline, white, errors, variances, std_ratio = [], [], [], [], [], []
    for trial in range(TRIALS):
        corners = _noisy(rng, truth)
        res = stereo.rig_calibrate(OBJ, corners, _start(4), SIZE)
        if trial == 0:  # everything is recovered: intrinsics, extrinsics and the views' poses
            z_all = (res.theta - _truth_theta(res, views)) / np.sqrt(np.diag(res.cov))
            print(f"\n all {z_all.size} parameters: worst error {np.abs(z_all).max():.2f} std, "
                  f"rms {res.rms_px:.4f} px, condition {res.condition:.3g}")
            assert np.abs(z_all).max() < 5 and abs(res.rms_px - 0.1) < 0.005
        for j, k in pairs:
            p = res.pair(j, k)
            std = np.r_[p.std_rvec, p.std_T]
            z.append((np.r_[p.rvec, p.T] - _pair_truth(j, k)) / std)
            z_baseline.append((p.baseline_m - np.linalg.norm(_pair_truth(j, k)[3:])) / p.std_baseline_m)
            if j == 0:  # the pairwise solve of the views both see in full
                both = [v for v in range(len(views)) if corners[0][v] is not None and corners[k][v] is not None
                        and np.isfinite(corners[0][v]).all() and np.isfinite(corners[k][v]).all()]
                alone = stereo.stereo_calibrate(OBJ, [corners[0][v] for v in both], [corners[k][v] for v in both],
                                                *_start(4)[0], *_start(4)[k], SIZE)
                std_ratio.append(std / np.r_[alone.std_rvec, alone.std_T])
        ext = np.arange(res.extrinsics_start, res.extrinsics_start + 18)
        e = res.theta[ext] - np.concatenate([_pair_truth(0, k) for k in (1, 2, 3)])
        white.append(np.linalg.solve(np.linalg.cholesky(res.cov[np.ix_(ext, ext)]), e))
        errors.append(e)
        variances.append(np.diag(res.cov)[ext])

    for label, values, n in (("marginal", np.abs(np.r_[np.concatenate(z), z_baseline]), TRIALS),
                             ("whitened", np.abs(np.concatenate(white)), len(white) * 18)):
        for k, p in ((1, 0.6827), (2, 0.9545), (3, 0.9973)):
            frac = float(np.mean(values <= k))
            se = math.sqrt(p * (1 - p) / n)
            print(f" {label}: within {k} std {100 * frac:.1f} % of {values.size} (expected {100 * p:.1f} +- "
                  f"{100 * se:.1f} %, n = {n})")
            assert abs(frac - p) < 4 * se + 1e-9

    ratio = np.sqrt(np.mean(np.square(errors), axis=0) / np.mean(variances, axis=0))
    alpha = 1e-3 / ratio.size
    lo, hi = (math.sqrt(stats.chi2.ppf(q, TRIALS) / TRIALS) for q in (alpha / 2, 1 - alpha / 2))
    white = np.concatenate(white)
    pooled = math.sqrt(np.mean(white ** 2))
    lo_w, hi_w = (math.sqrt(stats.chi2.ppf(q, white.size) / white.size) for q in (5e-4, 1 - 5e-4))
    print(f" spread / std per extrinsic: {ratio.min():.3f} .. {ratio.max():.3f} (limits {lo:.3f} .. {hi:.3f}); "
          f"whitened pooled {pooled:.3f} (limits {lo_w:.3f} .. {hi_w:.3f})")
    assert np.all((ratio > lo) & (ratio < hi)) and lo_w < pooled < hi_w

    # The joint solve's std of camera k from camera 0 against the pairwise solve's (mean over trials, which
    # averages out the two residual variances' sampling noise).
    std_ratio = np.mean(np.reshape(std_ratio, (TRIALS, 3, 6)), axis=0)
    print(f" joint / pairwise std (camera 1, 2, 3; r then T): {np.round(std_ratio, 3).tolist()}")
    assert np.all(std_ratio <= 1.0)


def test_two_cameras_are_the_stereo_solve():
    """rig_calibrate of two cameras is stereo_calibrate's solve; and a camera that shares too few views is named."""
    rng = np.random.default_rng(2)
    views = _views(rng, 4)
    corners = _noisy(rng, _truth_pixels(views, cameras=2))
    full = [v for v in range(4) if all(c[v] is not None and np.isfinite(c[v]).all() for c in corners)]
    pair = stereo.stereo_calibrate(OBJ, [corners[0][v] for v in full], [corners[1][v] for v in full],
                                   *_start(2)[0], *_start(2)[1], SIZE)
    joint = stereo.rig_calibrate(OBJ, [[c[v] for v in full] for c in corners], _start(2), SIZE).pair(0, 1)
    assert np.array_equal(pair.rvec, joint.rvec) and np.array_equal(pair.T, joint.T)
    assert np.array_equal(pair.cov, joint.cov)
    lonely = [corners[0], corners[1], [corners[1][0]] + [None] * 3]
    with pytest.raises(ValueError, match="camera 2 shares fewer than 2 views"):
        stereo.rig_calibrate(OBJ, lonely, _start(3), SIZE)


def test_rendered_trinocular_rig_recovers_the_extrinsics(tmp_path, capsys):
    cfg = ci_sized_config("trinocular_rig.yaml", **{"views.generate.count": 7, "render.spp": 8,
                                                     "output.dng": False})
    config = write_config(tmp_path / "rig.yaml", cfg)
    out = tmp_path / "rig"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    assert "board" not in capsys.readouterr().err  # the generated views show the whole board to every camera
    rig = json.loads((out / "rig.json").read_text())
    names = [c["name"] for c in cfg["rig"]["cameras"]]
    assert rig["solve"]["cameras"] == names and len(rig["solve"]["views"]) == 7
    records = {**{f"{k} from {names[0]}": v for k, v in rig["pairs"].items()}, **rig["between"]}
    assert len(records) == 3
    worst = 0.0
    for label, rec in records.items():
        est, std, truth = rec["estimate"], rec["std"], rec["truth"]
        z = np.r_[np.subtract(est["rvec_rad"], truth["rvec_rad"]) / std["rvec_rad"],
                  np.subtract(est["T_m"], truth["T_m"]) / std["T_m"],
                  (est["baseline_m"] - truth["baseline_m"]) / std["baseline_m"]]
        print(f"\n {label}: baseline {est['baseline_m'] * 1e3:.3f} mm +- {std['baseline_m'] * 1e3:.3f} (truth "
              f"{truth['baseline_m'] * 1e3:.3f}), rotation error {rec['error']['rotation_deg'] * 3600:.1f} arcsec, "
              f"errors / std {np.round(z, 2).tolist()}")
        worst = max(worst, float(np.abs(z).max()))
    assert worst < 4
    # Rows agree to what the corners' noise and the rotation's std allow (at this size the rotation's std, about
    # 1e-4 rad, moves a row by f x 1e-4 ~ 0.1 px); depth from disparity to what noise and the baseline's std allow.
    f_px = cfg["camera"]["focal_length_mm"] / cfg["camera"]["pixel_pitch_um"] * 1e3
    for cam in cfg["rig"]["cameras"][1:]:
        pair = rig["pairs"][cam["name"]]
        rect, std = pair["rectification"], pair["std"]
        rows = math.hypot(math.sqrt(2) * pair["rms_px"], f_px * np.linalg.norm(std["rvec_rad"]))
        assert rect["rectified_row_rms_px"] < 4 * rows, (cam["name"], rect)
        depth = math.hypot(rect["depth_rel_error_expected_rms"], std["baseline_m"] / pair["truth"]["baseline_m"])
        assert rect["depth_rel_error_rms"] < 4 * depth, (cam["name"], rect)
    # The truth in rig.json is the config's: camera k relative to camera j from their yaw_pitch_roll poses.
    (R1, t1), (R2, t2) = (poses.yaw_pitch_roll(c["position_m"], c["yaw_pitch_roll_deg"])
                          for c in cfg["rig"]["cameras"][1:])
    between = rig["between"][f"{names[2]} from {names[1]}"]["truth"]
    np.testing.assert_allclose(between["T_m"], t2 - R2 @ R1.T @ t1, atol=1e-12)
    np.testing.assert_allclose(between["rvec_rad"], cv2.Rodrigues(R2 @ R1.T)[0].ravel(), atol=1e-12)
    # camsim score of the rig's own camchain: each chain step's errors in the joint solve's std, as rig.json has them
    from camsim import score

    scored = score.score_file(out / "calibration" / "camchain.yaml", out)["extrinsics"]
    for step, rec in zip(scored, (rig["pairs"][names[1]], rig["between"][f"{names[2]} from {names[1]}"])):
        z = rec["error_over_std"]
        np.testing.assert_allclose(step["rvec_error_over_std"], z["rvec"], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(step["translation_error_over_std"], z["T"], rtol=1e-6, atol=1e-6)
        assert step["baseline_error_over_std"] == pytest.approx(z["baseline"], rel=1e-6, abs=1e-6)
    assert "in its std: rotation vector" in score.text({"cameras": [], "extrinsics": scored})
