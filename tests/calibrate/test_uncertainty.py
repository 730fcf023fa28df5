"""camsim's own calibration covariance, projection uncertainty and model choice, checked against independent math:
finite-difference Jacobians of a numpy projection, the plain inverse of J^T J, and the Monte Carlo spread of
estimates over independent noise draws of synthetic corners (no renderer)."""
import cv2
import numpy as np
import pytest

from camsim.calibrate import coverage, models, uncertainty
from camsim.calibrate.camera_model import CameraModel, View
from camsim.calibrate.geometric import board_object_points, calibrate_camera
from camsim.optics import projection

PATTERN = (9, 6)
SQUARE_M = 0.025
SIZE = (1280, 960)


def synthetic(K, dist, n_views=12, seed=0, z_range=(0.35, 0.6), spread=0.6, size=SIZE):
    """Board poses (R, t) and their exact corner projections through (K, dist), every corner inside the image."""
    rng = np.random.default_rng(seed)
    obj = board_object_points(PATTERN, SQUARE_M).astype(np.float64)
    centre = obj.mean(axis=0)
    views, corners = [], []
    while len(views) < n_views:
        R = cv2.Rodrigues(np.r_[rng.uniform(-0.7, 0.7, 2), rng.uniform(-np.pi, np.pi)])[0]
        z = rng.uniform(*z_range)
        target = np.r_[rng.uniform(-spread, spread, 2) * z * size[0] / 2 / K[0, 0], z]
        t = target - R @ centre
        uv, depth = projection.project(K, dist, R, t, obj)
        if uv.min() < 10 or uv[:, 0].max() > size[0] - 10 or uv[:, 1].max() > size[1] - 10 or depth.min() <= 0:
            continue
        views.append(View(f"view_{len(views):03d}", R, t))
        corners.append(uv)
    return CameraModel(size, K, dist, views), corners


K_WIDE = np.array([[1000.0, 0, 655.0], [0, 1004.0, 470.0], [0, 0, 1]])
DIST_WIDE = np.array([-0.21, 0.09, 0.0008, -0.0005, -0.02])


def _numpy_residuals(theta, n_views, obj, corners):
    """u_obs - pi(theta) with optics.projection.project (numpy, not OpenCV): theta = [fx, fy, cx, cy, k1, k2,
    p1, p2, k3, (rvec, t) per view]."""
    fx, fy, cx, cy = theta[:4]
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    out = []
    for v in range(n_views):
        pose = theta[9 + 6 * v: 15 + 6 * v]
        uv, _ = projection.project(K, theta[4:9], cv2.Rodrigues(pose[:3])[0], pose[3:], obj)
        out.append((corners[v] - uv).reshape(-1))
    return np.concatenate(out)


@pytest.mark.parametrize("name", ["k1k2p1p2k3", "rational", "thin_prism", "fisheye"])
def test_projection_jacobian_matches_central_differences(name):
    spec = models.get(name)
    rng = np.random.default_rng(3)
    coeffs = {"k1k2p1p2k3": DIST_WIDE, "rational": np.r_[DIST_WIDE, 0.01, -0.02, 0.005],
              "thin_prism": np.r_[DIST_WIDE, 0, 0, 0, 1e-3, -2e-4, 5e-4, 1e-4],
              "fisheye": np.array([0.05, -0.01, 0.003, -0.0005])}[name]
    pts = np.c_[rng.uniform(-0.2, 0.2, (20, 2)), np.zeros(20)]
    rvec, tvec = np.array([0.2, -0.1, 0.3]), np.array([0.01, -0.02, 0.5])
    _, J = models.project(spec, K_WIDE, coeffs, pts, rvec, tvec, jacobian=True)
    theta = np.r_[rvec, tvec, K_WIDE[0, 0], K_WIDE[1, 1], K_WIDE[0, 2], K_WIDE[1, 2], coeffs]

    def f(th):
        K = np.array([[th[6], 0, th[8]], [0, th[7], th[9]], [0, 0, 1]])
        return models.project(spec, K, th[10:], pts, th[:3], th[3:6]).reshape(-1)

    for j in range(len(theta)):
        h = 1e-6 * max(1.0, abs(theta[j]))
        d = np.zeros_like(theta)
        d[j] = h
        fd = (f(theta + d) - f(theta - d)) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()), err_msg=str(j))


def test_covariance_equals_plain_inverse_of_finite_difference_jacobian():
    """sigma^2 (J^T J)^-1 with J by central differences of a numpy projection, inverted directly (well conditioned),
    against calibrate.covariance (OpenCV's analytic Jacobian, equilibrated eigen-inverse)."""
    truth, corners = synthetic(K_WIDE, DIST_WIDE, n_views=6, seed=2)
    rng = np.random.default_rng(5)
    noisy = [c + rng.normal(0, 0.1, c.shape) for c in corners]
    res = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="k1k2p1p2k3")
    obj = board_object_points(PATTERN, SQUARE_M).astype(np.float64)
    theta = np.r_[res.K[0, 0], res.K[1, 1], res.K[0, 2], res.K[1, 2], res.coefficients,
                  np.concatenate([np.r_[r, t] for r, t in zip(res.rvecs, res.t)])]
    r0 = _numpy_residuals(theta, 6, obj, noisy)
    J = np.empty((len(r0), len(theta)))
    for j in range(len(theta)):
        h = 1e-7 * max(1.0, abs(theta[j]))
        d = np.zeros_like(theta)
        d[j] = h
        J[:, j] = -(_numpy_residuals(theta + d, 6, obj, noisy) - _numpy_residuals(theta - d, 6, obj, noisy)) / (2 * h)
    sigma2 = r0 @ r0 / (len(r0) - len(theta))
    cov = sigma2 * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(res.covariance.cov, cov, rtol=2e-4, atol=1e-12 * np.abs(cov).max())
    assert res.covariance.sigma2 == pytest.approx(sigma2, rel=1e-6)
    # OpenCV's std agrees here, where nothing is ill-conditioned
    np.testing.assert_allclose(res.std_intrinsics, res.std_opencv, rtol=1e-3)


def test_fixed_aspect_covariance_equals_plain_inverse_of_finite_difference_jacobian():
    """With the aspect ratio fixed theta = [fy, cx, cy, k1, k2, p1, p2, k3, poses] and fx = a fy (a = fx / fy of
    the estimate): sigma^2 (J^T J)^-1 with J by central differences of the numpy projection of fx = a fy, inverted
    directly, against calibrate.covariance (OpenCV's analytic Jacobian with fy's column a dpi/dfx + dpi/dfy);
    fx's reported std is a times fy's. Tolerance as in the free-aspect test above (finite differences and the
    equilibrated inverse: 2e-4). Without fx's share in fy's column the covariance misses how u depends on fy: fy's
    std reads 0.21 px instead of 1.55 here."""
    k = np.array([[1002.0, 0, 655.0], [0, 1002.0, 470.0], [0, 0, 1]])
    truth, corners = synthetic(k, DIST_WIDE, n_views=6, seed=2)
    rng = np.random.default_rng(5)
    noisy = [c + rng.normal(0, 0.1, c.shape) for c in corners]
    res = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="k1k2p1p2k3", fix_aspect_ratio=True)
    assert res.covariance.names[:8] == ["fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
    a = res.K[0, 0] / res.K[1, 1]
    obj = board_object_points(PATTERN, SQUARE_M).astype(np.float64)

    def residuals(theta):  # theta without fx: the numpy projection of fx = a fy
        return _numpy_residuals(np.r_[a * theta[0], theta], 6, obj, noisy)

    theta = np.r_[res.K[1, 1], res.K[0, 2], res.K[1, 2], res.coefficients,
                  np.concatenate([np.r_[r, t] for r, t in zip(res.rvecs, res.t)])]
    r0 = residuals(theta)
    J = np.empty((len(r0), len(theta)))
    for j in range(len(theta)):
        h = 1e-7 * max(1.0, abs(theta[j]))
        d = np.zeros_like(theta)
        d[j] = h
        J[:, j] = -(residuals(theta + d) - residuals(theta - d)) / (2 * h)
    cov = r0 @ r0 / (len(r0) - len(theta)) * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(res.covariance.cov, cov, rtol=2e-4, atol=1e-12 * np.abs(cov).max())
    assert res.std["fx"] == pytest.approx(a * np.sqrt(cov[0, 0]), rel=2e-4)
    assert res.std["fy"] == pytest.approx(np.sqrt(cov[0, 0]), rel=2e-4)


def _monte_carlo(K, dist, model, trials, noise_px=0.1, n_views=10, seed=0, fix=(), **kw):
    truth, corners = synthetic(K, dist, n_views=n_views, seed=seed, **kw)
    rng = np.random.default_rng(seed + 100)
    results = [calibrate_camera([c + rng.normal(0, noise_px, c.shape) for c in corners], truth.image_size, PATTERN,
                                SQUARE_M, names=[v.name for v in truth.views], model=model, fix=fix)
               for _ in range(trials)]
    return truth, results


def test_reported_std_and_projection_uncertainty_match_monte_carlo():
    """Over T independent noise draws: the spread of each intrinsic equals its reported std (the sample std of T
    Gaussian draws has relative standard error 1/sqrt(2 (T - 1))), coverage fractions lie within binomial bounds
    for T draws, and sqrt(mean actual RMS^2) / sqrt(mean predicted RMS^2) of the projection is 1 for every
    definition of calibrate.uncertainty."""
    T = 150
    truth, results = _monte_carlo(K_WIDE, DIST_WIDE, "k1k2p1p2k3", T, n_views=8)
    names = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
    est = np.array([[r.values[n] for n in names] for r in results])
    std = np.array([[r.std[n] for n in names] for r in results])
    true = np.r_[K_WIDE[0, 0], K_WIDE[1, 1], K_WIDE[0, 2], K_WIDE[1, 2], DIST_WIDE]
    ratio = est.std(axis=0, ddof=1) / np.sqrt(np.mean(std ** 2, axis=0))
    tol = 4 / np.sqrt(2 * (T - 1))
    assert np.all(np.abs(ratio - 1) < tol), dict(zip(names, ratio))
    recs = [coverage.trial_record(r, truth) for r in results]
    agg = coverage.aggregate(recs)
    for level, (lo, hi) in agg["pooled"]["bounds_99.8"].items():
        assert lo <= agg["pooled"]["fractions"][level] <= hi, (level, agg["pooled"])
    for key, p in agg["projection"].items():
        # per trial actual RMS^2 is a quadratic form in ~9 Gaussian errors (relative std < 1); mean of T
        assert abs(p["ratio"] - 1) < 3 / np.sqrt(T) + 0.05, (key, p)
    # mean-frames uncertainty is below the intrinsics-only one: a common pose tilt absorbs the principal point
    assert agg["projection"]["working"]["predicted_rms_px"] < agg["projection"]["intrinsics_only"]["predicted_rms_px"]


def test_narrow_field_k3_std_is_right_where_opencv_is_not():
    """A 25 mm lens on a 1/3-inch sensor (about 8 degrees of field): k3 is nearly undetermined. Its Monte Carlo
    spread matches camsim's std; OpenCV's pseudo-inverse std is far smaller than the spread."""
    K = np.array([[6700.0, 0, 640.0], [0, 6700.0, 480.0], [0, 0, 1]])
    T = 60
    truth, results = _monte_carlo(K, np.zeros(5), "k1k2p1p2k3", T, noise_px=0.05, n_views=10,
                                  z_range=(1.2, 2.0), spread=0.5)
    k3 = np.array([r.values["k3"] for r in results])
    own = np.sqrt(np.mean([r.std["k3"] ** 2 for r in results]))
    ocv = np.sqrt(np.mean([r.std_opencv[8] ** 2 for r in results]))
    assert abs(k3.std(ddof=1) / own - 1) < 5 / np.sqrt(2 * (T - 1)), (k3.std(ddof=1), own, ocv)
    assert k3.std(ddof=1) / ocv > 3, (k3.std(ddof=1), own, ocv)


def test_model_choice_fixed_and_undetermined_parameters():
    truth, corners = synthetic(K_WIDE, np.zeros(5), n_views=12, seed=4)
    rng = np.random.default_rng(9)
    noisy = [c + rng.normal(0, 0.05, c.shape) for c in corners]
    auto = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="auto")
    assert auto.model == "k1k2" and auto.selection and not auto.warnings
    assert [c["model"] for c in auto.selection if c["chosen"]] == ["k1k2"]
    # fixed: std 0, not in the covariance
    fixed = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="k1k2p1p2k3", fix=("k3", "cx", "cy"))
    assert fixed.std["k3"] == 0 and fixed.values["k3"] == 0 and fixed.std["cx"] == 0
    assert {"k3", "cx", "cy"} <= set(fixed.fixed) and not {"k3", "cx", "cy"} & set(fixed.covariance.names)
    assert fixed.K[0, 2] == pytest.approx((SIZE[0] - 1) / 2) and fixed.K[1, 2] == pytest.approx((SIZE[1] - 1) / 2)
    # the rational model on a distortion-free lens: numerator and denominator cancel, k1-k6 undetermined
    rational = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="rational")
    assert set(rational.covariance.undetermined) >= {"k1", "k4"} and rational.warnings
    assert "k4" in rational.warnings[0] and np.isinf(rational.std["k4"])
    with pytest.raises(ValueError, match="p1 can only be fixed together with p2"):
        calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="k1k2p1p2", fix=("p1",))
    with pytest.raises(ValueError, match="cannot fix 'k3' in model 'k1k2'"):
        calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="k1k2", fix=("k3",))
    # distorted: auto keeps the 5 coefficients, and dist stays the 5 OpenCV ones for every model
    truth_d, corners_d = synthetic(K_WIDE, DIST_WIDE, n_views=12, seed=4)
    noisy_d = [c + rng.normal(0, 0.05, c.shape) for c in corners_d]
    auto_d = calibrate_camera(noisy_d, SIZE, PATTERN, SQUARE_M, model="auto")
    assert auto_d.model == "k1k2p1p2k3" and auto_d.dist.shape == (5,)
    # auto_pinhole: the distortion-free lens still gets p1, p2 (any the data allow would move cx, cy by more than
    # 1 of k1k2's std: they nearly double the principal point's std); on the distorted one k3 (-0.02) moves no
    # pinhole parameter by 1 std, so it stays out though BIC takes it
    pin = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="auto_pinhole")
    shift = {c["model"]: c.get("pinhole_shift_std") for c in pin.selection}
    assert pin.model == "k1k2p1p2" and shift["k1k2"] > 1 > shift["k1k2p1p2"] and not pin.warnings
    assert pin.std_own["cx"] > 1.5 * auto.std_own["cx"] and pin.selection_criterion == "pinhole_shift"
    # auto's std includes what p1, p2 could do: at least the std of the fit with them free ((C_b - C_s)_+ >= C_b - C_s)
    assert auto.omitted_terms_of == "k1k2p1p2" and pin.omitted_terms_of == "k1k2p1p2k3"
    assert all(auto.std[n] >= pin.std_own[n] * (1 - 1e-12) for n in ("fx", "fy", "cx", "cy", "k1", "k2"))
    pin_d = calibrate_camera(noisy_d, SIZE, PATTERN, SQUARE_M, model="auto_pinhole")
    rows = {c["model"]: c for c in pin_d.selection}
    assert pin_d.model == "k1k2p1p2" and rows["k1k2p1p2"]["pinhole_shift_std"] < 1
    assert rows["k1k2p1p2k3"]["bic"] < rows["k1k2p1p2"]["bic"]
    fish = calibrate_camera(noisy, SIZE, PATTERN, SQUARE_M, model="fisheye")
    assert fish.dist.shape == (5,) and fish.dist_approximation_rms_px < 0.05 and len(fish.coefficients) == 4


def test_uncertainty_map_centre_corner_and_zero_for_identical_truth():
    truth, corners = synthetic(K_WIDE, DIST_WIDE, n_views=10, seed=6)
    rng = np.random.default_rng(2)
    res = calibrate_camera([c + rng.normal(0, 0.1, c.shape) for c in corners], SIZE, PATTERN, SQUARE_M,
                           names=[v.name for v in truth.views])
    s = uncertainty.summary(res, truth)
    for key in ("working", "infinity", "intrinsics_only"):
        p = s["predicted"][key]
        assert 0 < p["centre_px"] <= p["rms_px"] <= p["max_px"] and p["worst_corner_px"] <= p["max_px"] + 1e-12
        assert s["maps"][f"predicted_{key}"].shape == (24, 32)
    # the estimate against itself as the truth: no error whatever the definition
    same = CameraModel(SIZE, res.K, res.dist, [View(n, R, t) for n, R, t in zip(res.names, res.R, res.t)])
    px, _ = uncertainty.grid(SIZE, 8)
    for frames in (True, False):
        assert np.abs(uncertainty.actual_error(res, same, px, 0.5, frames=frames)).max() < 1e-6
    # the mean-frames covariance at a pixel against finite differences of the mean-frames projection
    px1 = np.array([[100.0, 80.0]])
    cov = res.covariance
    n_int = cov.n_intrinsics

    def q_of(theta):
        K = res.K.copy()
        K[0, 0], K[1, 1], K[0, 2], K[1, 2] = theta[:4]
        coeffs = theta[4:n_int]
        xy = res.unproject(px1)
        v = np.c_[xy, 1.0]
        p = v / np.linalg.norm(v) * 0.5
        acc = np.zeros(3)
        for k in range(len(res.rvecs)):
            pose = theta[n_int + 6 * k: n_int + 6 * k + 6]
            pb = res.R[k].T @ (p[0] - res.t[k])
            acc += cv2.Rodrigues(pose[:3])[0] @ pb + pose[3:]
        return models.project(res.model_spec, K, coeffs, (acc / len(res.rvecs))[None]).reshape(-1)

    theta = np.r_[res.K[0, 0], res.K[1, 1], res.K[0, 2], res.K[1, 2], res.coefficients,
                  np.concatenate([np.r_[r, t] for r, t in zip(res.rvecs, res.t)])]
    Jq = np.empty((2, len(theta)))
    for j in range(len(theta)):
        h = 1e-7 * max(1.0, abs(theta[j]))
        d = np.zeros_like(theta)
        d[j] = h
        Jq[:, j] = (q_of(theta + d) - q_of(theta - d)) / (2 * h)
    expected = Jq @ cov.cov @ Jq.T
    got = uncertainty.projection_covariance(res, px1, 0.5)[0]
    np.testing.assert_allclose(got, expected, rtol=1e-4)


@pytest.mark.parametrize("distance_m, poses", [(0.5, True), (np.inf, True), (np.inf, False)],
                         ids=["mean-frames-0.5m", "mean-frames-infinity", "intrinsics-only"])
def test_fixed_aspect_projection_covariance_against_finite_differences_of_opencv(distance_m, poses):
    """With the aspect ratio fixed only fy is free and fx = a fy (a = fx / fy of the estimate, 1 here), so a step
    of fy moves u by a x and v by y: u's share of the focal-length variance comes through fy alone. The covariance
    propagated independently of calibrate.models and calibrate.uncertainty: the pixels' rays by
    cv2.undistortPoints, the mean-frames projection (module docstring of calibrate.uncertainty) written out with
    cv2.Rodrigues and cv2.projectPoints, K built from theta with fx = a fy, its Jacobian by central differences
    over theta = [fy, cx, cy, k1, k2, p1, p2, k3, (rvec, t) per view] (h = 1e-7 max(1, |theta|): truncation
    ~h^2 and rounding ~1e-16 |q| / h, both under 1e-6 of each derivative), Sigma_q = J_q Cov(theta) J_q^T.
    Tolerance 1e-4 (the finite differences' error, with margin). Dropping fx's share (u's column a x for fy)
    leaves u's variance without fy's part and its covariances with cx and the coefficients: sigma_u at (200,
    700) px reads 0.43 px instead of 0.09 at 0.5 m, 0.24 instead of 0.44 at infinity (mean-frames)."""
    k = np.array([[1002.0, 0, 655.0], [0, 1002.0, 470.0], [0, 0, 1]])
    truth, corners = synthetic(k, DIST_WIDE, n_views=8, seed=3)
    rng = np.random.default_rng(11)
    res = calibrate_camera([c + rng.normal(0, 0.1, c.shape) for c in corners], SIZE, PATTERN, SQUARE_M,
                           fix_aspect_ratio=True, names=[v.name for v in truth.views])
    cov = res.covariance
    assert cov.intrinsic_names == ["fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
    a = res.K[0, 0] / res.K[1, 1]
    pixels = np.array([[0.0, 0.0], [SIZE[0] - 1.0, 0.0], [SIZE[0] - 1.0, SIZE[1] - 1.0], [655.0, 470.0],
                       [200.0, 700.0]])
    xy = cv2.undistortPoints(pixels.reshape(-1, 1, 2), res.K, res.dist, R=None, P=None,
                             criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-14)).reshape(-1, 2)
    v = np.c_[xy, np.ones(len(xy))]
    finite = np.isfinite(distance_m)
    p = v / np.linalg.norm(v, axis=1, keepdims=True) * distance_m if finite else v
    n_views = len(res.rvecs)

    def q_of(theta):  # (G, 2) projections of p with fx = a fy
        fy, cx, cy = theta[:3]
        K = np.array([[a * fy, 0, cx], [0, fy, cy], [0, 0, 1]])
        moved = p
        if poses:
            moved = np.zeros_like(p)
            for i in range(n_views):
                pose = theta[8 + 6 * i: 14 + 6 * i]
                board = (p - (res.t[i] if finite else 0)) @ res.R[i]      # R^T (p - t), row vectors
                moved = moved + board @ cv2.Rodrigues(pose[:3])[0].T + (pose[3:] if finite else 0)
            moved = moved / n_views
        uv, _ = cv2.projectPoints(moved, np.zeros(3), np.zeros(3), K, theta[3:8])
        return uv.reshape(-1, 2)

    theta = np.r_[res.K[1, 1], res.K[0, 2], res.K[1, 2], res.coefficients]
    if poses:
        theta = np.r_[theta, *(np.r_[r, t] for r, t in zip(res.rvecs, res.t))]
    jq = np.empty((len(p), 2, len(theta)))
    for j in range(len(theta)):
        h = 1e-7 * max(1.0, abs(theta[j]))
        d = np.zeros_like(theta)
        d[j] = h
        jq[:, :, j] = (q_of(theta + d) - q_of(theta - d)) / (2 * h)
    c = cov.cov if poses else cov.intrinsics_cov
    expected = np.einsum("gan,nm,gbm->gab", jq, c, jq)
    got = uncertainty.projection_covariance(res, pixels, distance_m, poses)
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-6 * np.abs(expected).max())
