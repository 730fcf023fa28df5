"""Geometric calibration from views of a planar target (Zhang's method [1] as implemented by OpenCV).

cv2.calibrateCameraExtended (cv2.fisheye.calibrate for the fisheye model) initialises K from the plane
homographies, then minimises with Levenberg-Marquardt the reprojection error
sum_v sum_i || u_vi - pi(K, dist, R_v, t_v; X_i) ||^2 over K, the distortion model's free coefficients
(calibrate.models) and the per-view poses. The standard deviations are camsim's own (calibrate.covariance):
sigma^2 (J^T J)^-1 from the Jacobian at the solution, column-equilibrated and fully inverted, sigma^2 = RSS /
(2 N - n_free). They assume independent, equal corner noise and say nothing about detector bias; OpenCV's own
stdDeviationsIntrinsics (a pseudo-inverse of the unscaled normal matrix, which drops the weakest direction) is
kept as ``std_opencv`` for comparison only. ``model="auto"`` chooses the model by BIC, ``"auto_pinhole"`` by what
leaving terms out could do to the pinhole (choose_model).

RMS errors are per corner: sqrt(sum ||residual||^2 / N), overall and per view (OpenCV's convention).

[1] Z. Zhang, "A flexible new technique for camera calibration", IEEE TPAMI 22(11), 1330-1334, 2000.
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from camsim.optics.lens import kb_theta
from camsim.optics.boards import object_points

from . import covariance, models
from .camera_model import BROWN_CONRADY, KANNALA_BRANDT, CameraModel, View
from .covariance import Covariance

INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
# Flags that leave the 5-coefficient model or need an initial K that this interface does not take.
_REJECTED_FLAGS = {
    "CALIB_RATIONAL_MODEL": cv2.CALIB_RATIONAL_MODEL,
    "CALIB_THIN_PRISM_MODEL": cv2.CALIB_THIN_PRISM_MODEL,
    "CALIB_TILTED_MODEL": cv2.CALIB_TILTED_MODEL,
    "CALIB_USE_INTRINSIC_GUESS": cv2.CALIB_USE_INTRINSIC_GUESS,
}


@dataclass
class GeometricResult:
    """Calibration estimate with camsim's own standard deviations (calibrate.covariance: the Jacobian of the
    residuals at the solution, column-equilibrated, full inverse, scaled by the residual variance). Per-view
    arrays are indexed like ``names``.

    ``dist`` is always [k1, k2, p1, p2, k3] (geometric.json; camera.json and camera.yml of a Brown-Conrady fit):
    the model's own coefficients for the Brown-Conrady models up to 5 coefficients, else (rational, thin_prism,
    fisheye) the 5-coefficient model closest to it over the image (``dist_approximation_rms_px`` says how close);
    a fisheye fit's camera.json is kannala_brandt with its own coefficients (``to_camera_model``);
    ``coefficients`` is the model's own vector (models.MODELS[model].coefficients). ``std_intrinsics`` holds the
    std of INTRINSIC_NAMES (0 for a parameter held fixed or not in the model, NaN for the Brown coefficients of a
    fisheye model);
    ``std`` / ``values`` are keyed by the model's parameter names. ``std_opencv``: OpenCV's
    stdDeviationsIntrinsics for INTRINSIC_NAMES, kept for comparison only (None for fisheye)."""

    image_size: tuple[int, int]
    pattern: tuple[int, int]
    square_m: float
    flags: int
    names: list[str]
    K: np.ndarray                 # 3x3, px
    dist: np.ndarray              # [k1, k2, p1, p2, k3]
    std_intrinsics: np.ndarray    # std of INTRINSIC_NAMES (px, then dimensionless), own covariance
    rvecs: np.ndarray             # (n, 3) Rodrigues vectors, rad
    R: np.ndarray                 # (n, 3, 3) world -> camera
    t: np.ndarray                 # (n, 3) m
    std_rvecs: np.ndarray         # (n, 3) rad
    std_t: np.ndarray             # (n, 3) m
    per_view_rms_px: np.ndarray   # (n,)
    rms_px: float
    outliers: np.ndarray          # (n,) bool, flag_outliers(per_view_rms_px)
    corners: list[np.ndarray]     # the (N, 2) detections used, px
    model: str = "k1k2p1p2k3"
    coefficients: np.ndarray | None = None
    fixed: tuple[str, ...] = ()   # intrinsic names held: by the model, ``fix`` or flags (their std is 0)
    std_model: dict | None = None  # std of every model parameter (``std``)
    std_opencv: np.ndarray | None = None
    covariance: Covariance | None = None
    object_points: list[np.ndarray] | None = None
    selection: list[dict] | None = None   # model: auto: every candidate's BIC, and which was chosen
    selection_criterion: str = "bic"   # how auto chose: "bic" (auto) or "pinhole_shift" (auto_pinhole)
    omitted_terms_of: str | None = None   # auto: the std includes what this bigger model's terms could do
    std_own: dict | None = None           # ... and this was the std of the chosen model's fit alone
    dist_approximation_rms_px: float | None = None
    warnings: list[str] = field(default_factory=list)

    def __post_init__(self):
        if self.coefficients is None:
            self.coefficients = np.asarray(self.dist, dtype=np.float64).reshape(-1)[:5].copy()

    @property
    def model_spec(self) -> models.Model:
        return models.get(self.model)

    @property
    def parameter_names(self) -> list[str]:
        """fx, fy, cx, cy and the model's coefficients (Brown models: at least k1, k2, p1, p2, k3)."""
        return list(models.K_NAMES) + list(self.model_spec.coefficients)

    @property
    def std(self) -> dict[str, float]:
        if self.std_model is not None:
            return dict(self.std_model)
        return dict(zip(INTRINSIC_NAMES, map(float, self.std_intrinsics)))

    @property
    def values(self) -> dict[str, float]:
        return dict(zip(self.parameter_names, map(float, np.r_[self.K[0, 0], self.K[1, 1], self.K[0, 2],
                                                               self.K[1, 2], self.coefficients])))

    @property
    def opencv_dist(self) -> np.ndarray:
        """The fit's own distortion as OpenCV's distCoeffs: 5, 8 or 12 Brown-Conrady coefficients (k1, k2, p1, p2,
        k3 [, k4, k5, k6 [, s1, s2, s3, s4]]) or a fisheye's 4 Kannala-Brandt ones. cv2's functions project with
        it exactly as the fit does; ``dist`` is the nearest 5-coefficient model (camera.json's)."""
        return np.asarray(self.coefficients, dtype=np.float64).reshape(-1).copy()

    def to_camera_model(self) -> CameraModel:
        """camera.json of the estimate: a fisheye fit as kannala_brandt with its own 4 coefficients, any other as
        Brown-Conrady ``dist``."""
        fisheye = self.model_spec.fisheye
        return CameraModel(
            self.image_size, self.K, self.coefficients if fisheye else self.dist,
            [View(n, R, t) for n, R, t in zip(self.names, self.R, self.t)],
            board={"inner_corners": list(self.pattern), "square_mm": self.square_m * 1e3},
            distortion_model=KANNALA_BRANDT if fisheye else BROWN_CONRADY,
        )

    def project_camera(self, points_camera: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of camera-frame points (N, 3) through the fitted model (its own coefficients)."""
        return models.project(self.model_spec, self.K, self.coefficients, points_camera)

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Normalized image points (N, 2) of ``pixels`` through the fitted model."""
        return models.unproject(self.model_spec, self.K, self.coefficients, pixels)


def board_object_points(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """Inner corner (i, j) at (i * square, j * square, 0) m, row-major: index k = j * nx + i (N x 3;
    camsim.optics.boards.object_points) in float32, the type OpenCV's calibration takes; every calibration and
    comparison uses these rounded points, so the estimates do not depend on who built the board."""
    return object_points(pattern, square_m).astype(np.float32)


@contextlib.contextmanager
def single_threaded():
    """One thread for BLAS (threadpoolctl) and OpenCV while estimating: the sums of the solver then run in one
    order, so the same corners give the same bits on any number of cores."""
    from threadpoolctl import threadpool_limits

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        cv2.setNumThreads(threads)


def flag_outliers(per_view_rms_px: np.ndarray, factor: float = 3.0, z: float = 5.0) -> np.ndarray:
    """Views whose RMS error exceeds max(factor * median, median + z * 1.4826 * MAD).

    1.4826 * MAD estimates the standard deviation of Gaussian data robustly [2]. The factor of the median sets
    the floor: well-detected views differ in blur and scale, so their RMS errors spread by up to about 2x
    (0.16-0.46 px in OpenCV's sample set), while a failed detection or a model breakdown gives several times
    the median (left02.jpg there: 6x).

    [2] P. J. Rousseeuw, C. Croux, "Alternatives to the median absolute deviation", JASA 88(424), 1993.
    """
    e = np.asarray(per_view_rms_px, dtype=np.float64)
    med = np.median(e)
    mad = np.median(np.abs(e - med))
    return e > max(factor * med, med + z * 1.4826 * mad)


def calibrate_camera(corners_per_view: list[np.ndarray], image_size: tuple[int, int], pattern: tuple[int, int],
                     square_m: float, flags: int = 0, fix_aspect_ratio: bool = False,
                     names: list[str] | None = None, model: str = "k1k2p1p2k3", fix=()) -> GeometricResult:
    """Calibrate K, the distortion ``model`` (calibrate.models; "auto": choose_model) and one pose per view from
    canonical-order corners.

    ``image_size`` (W, H) px; ``pattern`` (nx, ny) inner corners; ``square_m`` square side in metres;
    ``flags`` cv2.CALIB_* (FIX_PRINCIPAL_POINT, ZERO_TANGENT_DIST, FIX_K1..3, ...); ``fix`` names held
    (models.check_fix: cx with cy at the image centre, coefficients at 0). ``fix_aspect_ratio`` adds
    CALIB_FIX_ASPECT_RATIO with fx / fy = 1: OpenCV then estimates fy and sets fx = fy, so the std of fx is that
    of fy (times the ratio).
    """
    nx, ny = pattern
    n_views = len(corners_per_view)
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(n_views)]
    if len(names) != n_views:
        raise ValueError(f"{len(names)} names for {n_views} views")
    image_points = []
    for name, c in zip(names, corners_per_view):
        c = np.asarray(c, dtype=np.float64).reshape(-1, 2)
        if len(c) != nx * ny:
            raise ValueError(f"view {name!r}: {len(c)} corners, pattern {nx}x{ny} needs {nx * ny}")
        image_points.append(c)
    obj = board_object_points(pattern, square_m).astype(np.float64)
    return calibrate_points([obj] * n_views, image_points, image_size, flags=flags, fix_aspect_ratio=fix_aspect_ratio,
                            names=names, model=model, fix=fix, pattern=(nx, ny), square_m=square_m)


def calibrate_points(object_points: list[np.ndarray], image_points: list[np.ndarray], image_size: tuple[int, int],
                     flags: int = 0, fix_aspect_ratio: bool = False, names: list[str] | None = None,
                     model: str = "k1k2p1p2k3", fix=(), pattern: tuple[int, int] = (0, 0),
                     square_m: float = 0.0) -> GeometricResult:
    """calibrate_camera for any planar target: per view the target's points (N, 3, z = 0, metres) and where they
    were seen (N, 2, px). ``pattern`` and ``square_m`` only describe the board in the result files."""
    n_views = len(image_points)
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(n_views)]
    if n_views < 3:
        raise ValueError(f"calibration needs at least 3 views of the board, got {n_views}")
    bad = [name for name, value in _REJECTED_FLAGS.items() if flags & value]
    if bad:
        raise ValueError(f"flags {bad} are not supported: choose the distortion model with model= "
                         f"({', '.join(models.MODEL_CHOICES)}); K is initialised from the homographies")
    if model in models.AUTO_CHOICES:
        return choose_model(object_points, image_points, image_size, flags, fix_aspect_ratio, names, fix,
                            pattern, square_m, criterion=models.AUTO_CHOICES[model])
    spec = models.get(model)
    fix = models.check_fix(spec, fix)
    if spec.fisheye and fix_aspect_ratio:
        raise ValueError("the fisheye model (cv2.fisheye.calibrate) cannot fix the aspect ratio")
    return _fit(spec, fix, object_points, image_points, image_size, flags, fix_aspect_ratio, names, pattern,
                square_m)


def _fit(spec: models.Model, fix: tuple[str, ...], object_points, image_points, image_size, flags: int,
         fix_aspect_ratio: bool, names, pattern, square_m) -> GeometricResult:
    n_views = len(image_points)
    size = tuple(int(v) for v in image_size)
    obj = [np.asarray(o, dtype=np.float64).reshape(-1, 3) for o in object_points]
    img = [np.asarray(c, dtype=np.float64).reshape(-1, 2) for c in image_points]
    flags = int(flags) | models.opencv_flags(spec, fix)
    if fix_aspect_ratio:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    std_opencv = None
    with single_threaded():
        if spec.fisheye:
            rms, K, coeffs, rvecs, tvecs = cv2.fisheye.calibrate(
                [o.reshape(-1, 1, 3) for o in obj], [c.reshape(-1, 1, 2) for c in img], size, np.eye(3),
                np.zeros(4), flags=flags, criteria=CRITERIA)
        else:
            K0 = np.eye(3)  # with FIX_ASPECT_RATIO OpenCV keeps fx / fy of this matrix: 1
            rms, K, coeffs, rvecs, tvecs, std_int, _, _ = cv2.calibrateCameraExtended(
                [o.astype(np.float32) for o in obj], [c.astype(np.float32).reshape(-1, 1, 2) for c in img], size,
                K0, np.zeros(spec.n_coefficients), flags=flags, criteria=CRITERIA)
            std_opencv = std_int.reshape(-1)[:9].copy()
            if flags & cv2.CALIB_FIX_ASPECT_RATIO:
                std_opencv[0] = std_opencv[1] * K[0, 0] / K[1, 1]
    coeffs = np.asarray(coeffs, dtype=np.float64).reshape(-1)[:spec.n_coefficients]
    rvecs = np.array([np.asarray(r, dtype=np.float64).reshape(3) for r in rvecs])
    tvecs = np.array([np.asarray(t, dtype=np.float64).reshape(3) for t in tvecs])
    held = models.held_by_flags(spec, flags) | set(fix)
    aspect = bool(flags & cv2.CALIB_FIX_ASPECT_RATIO) and not spec.fisheye
    free = covariance.free_intrinsics(spec, held, aspect)
    residuals, J = covariance.residual_jacobian(spec, K, coeffs, rvecs, tvecs, obj, img, free, aspect)
    pose_names = [f"{n}.{p}" for n in names for p in covariance.POSE_PARAMETERS]
    with single_threaded():   # one summation order: the same bits on any number of cores
        cov = covariance.covariance_from_jacobian(J, residuals, free + pose_names, len(free))
    param_std, std_int, pose_std = _stds(spec, K, cov, aspect)
    per_view = np.array([np.sqrt(np.mean(np.sum(r ** 2, axis=1))) for r in np.split(
        residuals.reshape(-1, 2), np.cumsum([len(c) for c in img])[:-1])])
    dist5 = models.to_brown5(spec, coeffs)
    approx = None
    if dist5 is None:
        dist5, approx = brown5_approximation(spec, K, coeffs, size)
    result = GeometricResult(
        image_size=size, pattern=tuple(int(v) for v in pattern), square_m=float(square_m), flags=int(flags),
        names=list(names), K=np.asarray(K, dtype=np.float64), dist=dist5, std_intrinsics=std_int, rvecs=rvecs,
        R=np.array([cv2.Rodrigues(r)[0] for r in rvecs]), t=tvecs, std_rvecs=pose_std[:, :3].copy(),
        std_t=pose_std[:, 3:].copy(), per_view_rms_px=per_view, rms_px=float(rms), outliers=flag_outliers(per_view),
        corners=img, model=spec.name, coefficients=coeffs,
        fixed=tuple(n for n in (*models.K_NAMES, *spec.coefficients) if n in held),
        std_model=param_std, std_opencv=std_opencv, covariance=cov, object_points=obj,
        dist_approximation_rms_px=approx)
    result.warnings = cov.warnings()
    return result


def _stds(spec: models.Model, K: np.ndarray, cov: covariance.Covariance, aspect: bool):
    """(std of every model parameter, std of INTRINSIC_NAMES, (n_views, 6) pose std) from the covariance."""
    std = cov.std
    free = cov.intrinsic_names
    param_std = {n: 0.0 for n in (*models.K_NAMES, *spec.coefficients)}
    param_std.update(dict(zip(free, map(float, std[:len(free)]))))
    if aspect:
        param_std["fx"] = param_std["fy"] * K[0, 0] / K[1, 1]
    if spec.fisheye:
        std_int = np.r_[[param_std[n] for n in models.K_NAMES], np.full(5, np.nan)]
    else:
        std_int = np.array([param_std.get(n, 0.0) for n in INTRINSIC_NAMES])
    return param_std, std_int, std[len(free):].reshape(-1, 6)


def bic(result: GeometricResult) -> float:
    """Bayesian information criterion of a fit with Gaussian corner noise of unknown variance [3]:
    BIC = m ln(RSS / m) + k ln(m), m = 2N residuals, k = free parameters (intrinsics and poses)."""
    cov = result.covariance
    m = cov.dof + len(cov.names)
    rss = cov.sigma2 * cov.dof
    return float(m * np.log(rss / m) + len(cov.names) * np.log(m))


SHIFT_BOUND = 1.0   # auto keeps a smaller model when its omitted terms move no pinhole parameter by 1 of its std


def omitted_shift(small: GeometricResult, big: GeometricResult) -> float:
    """Bound on how far the terms that ``big`` adds to ``small`` move the pinhole parameters (fx, fy, cx, cy free
    in both), in ``small``'s own std: max_i (|theta_s,i - theta_b,i| + sqrt(max(V_b,ii - V_s,ii, 0))) / sqrt(V_s,ii).
    Were the extra terms 0, the difference theta_s - theta_b would have covariance V_b - V_s (Hausman [4]: the
    smaller model efficient, both consistent), so |difference| plus one std of it bounds the bias that leaving
    them out puts in theta_s,i. Terms that trade against a pinhole parameter (p1, p2 against cx, cy) inflate
    V_b,ii and give a large bound even where the residuals cannot tell them from 0; terms that do not (k3 beside
    k1, k2) give a small one unless the data move K with them.

    [4] J. A. Hausman, "Specification tests in econometrics", Econometrica 46(6), 1251-1271, 1978."""
    ns, nb = small.covariance.intrinsic_names, big.covariance.intrinsic_names
    vs, vb = np.diag(small.covariance.intrinsics_cov), np.diag(big.covariance.intrinsics_cov)
    worst = 0.0
    for name in models.K_NAMES:
        if name in ns and name in nb:
            var_s, var_b = vs[ns.index(name)], vb[nb.index(name)]
            if not (np.isfinite(var_s) and np.isfinite(var_b) and var_s > 0):
                return math.inf
            shift = abs(small.values[name] - big.values[name]) + math.sqrt(max(var_b - var_s, 0.0))
            worst = max(worst, shift / math.sqrt(var_s))
    return float(worst)


def include_omitted_terms(small: GeometricResult, big: GeometricResult) -> None:
    """Widen the covariance of ``small`` (chosen by ``auto``) by what the terms ``big`` adds could do to the
    parameters both share (intrinsics and poses), so that its std holds the error of leaving them out, not only
    the noise [5]:

        C_s  <-  C_s + (C_b - C_s)_+ + d d^T       on the shared parameters, d = theta_s - theta_b

    With the extra terms left out, theta_s is biased by b and its mean squared error matrix is C_s + b b^T; d
    estimates b with covariance C_b - C_s (Hausman [4]: the bigger model consistent, the smaller efficient), so
    E[d d^T] = b b^T + (C_b - C_s), and the second (C_b - C_s) (its negative eigenvalues, noise of the two fits,
    dropped, in units of the own std) is the uncertainty of that estimate of b. The poses are part of it: a
    principal point the left-out terms move comes with the poses that compensate it, so the projection
    uncertainty at the working distance (uncertainty, mrcal's mean frames) stays what the data support.

    Measured on 30 random cameras x 8 noise draws (the docstring of choose_model), every free intrinsic of BIC's
    choice within 1/2/3 std: with the fit's own std 62.6/89.6/96.5 % (20 views at 0.3-0.6 m), 63.7/89.7/97.3 %
    (8 views), 63.3/88.4/94.6 % (the board near the centre); with this one 74.7/95.8/99.7, 74.0/95.0/99.7 and
    72.9/96.0/99.8 % (68.3/95.4/99.7 % expected); the std 1.01x the own in the median, up to 4-5x for cx, cy
    where p1, p2 are left out (the default scene).

    [5] H. Leeb, B. M. Poetscher, "Model selection and inference: facts and fiction", Econometric Theory 21(1),
        21-59, 2005 (inference after model selection that ignores the selection is not honest)."""
    cs, cb = small.covariance, big.covariance
    shared = [n for n in cs.names if n in cb.names]
    i_s = [cs.names.index(n) for n in shared]
    i_b = [cb.names.index(n) for n in shared]
    d = _parameter_vector(small, shared) - _parameter_vector(big, shared)
    own = cs.cov[np.ix_(i_s, i_s)]
    scale = np.sqrt(np.outer(np.diag(own), np.diag(own)))   # the positive part taken unit-free (in own std)
    gap = (cb.cov[np.ix_(i_b, i_b)] - own) / scale
    w, U = np.linalg.eigh(0.5 * (gap + gap.T))
    widened = cs.cov.copy()
    widened[np.ix_(i_s, i_s)] += (U * np.clip(w, 0, None)) @ U.T * scale + np.outer(d, d)
    small.std_own = dict(small.std)
    small.omitted_terms_of = big.model
    small.covariance = replace(cs, cov=widened)
    aspect = bool(small.flags & cv2.CALIB_FIX_ASPECT_RATIO) and not small.model_spec.fisheye
    small.std_model, small.std_intrinsics, pose_std = _stds(small.model_spec, small.K, small.covariance, aspect)
    small.std_rvecs, small.std_t = pose_std[:, :3].copy(), pose_std[:, 3:].copy()


def _parameter_vector(result: GeometricResult, names: list[str]) -> np.ndarray:
    """The values of the covariance's parameters ``names``: intrinsics, then 'view.rx' ... 'view.tz'."""
    values = result.values
    for view, r, t in zip(result.names, result.rvecs, result.t):
        values.update({f"{view}.{p}": v for p, v in zip(covariance.POSE_PARAMETERS, (*r, *t))})
    return np.array([values[n] for n in names])


def choose_model(object_points, image_points, image_size, flags: int = 0, fix_aspect_ratio: bool = False,
                 names=None, fix=(), pattern=(0, 0), square_m: float = 0.0,
                 candidates=models.AUTO_CANDIDATES, criterion: str = "bic") -> GeometricResult:
    """``model: auto`` and ``auto_pinhole``: fit every candidate (models.AUTO_CANDIDATES, the nested Brown-Conrady
    chain, and the fisheye model when the data are wide-angle: a corner at models.AUTO_FISHEYE_MIN_ANGLE_DEG or
    more off axis under the fisheye fit, ``max_field_angle_deg``; not with ``fix_aspect_ratio``, which cv2.fisheye
    cannot hold) and keep, among the usable fits (every free parameter determined: no undetermined and no poorly
    determined parameter, calibrate.covariance), ``fix`` applying to each candidate where it names a free
    parameter:

    * ``criterion="bic"`` (``auto``): the one of least BIC [3]. Its penalty ln(2N) per parameter (7.7 for 20 views
      of 54 corners) keeps a coefficient only when it lowers the residual sum by more than about 7.7 sigma^2, far
      beyond what fitting noise does: a coefficient that only fits noise in the middle of the image is what makes
      the model extrapolate badly into the corners the views leave empty.
    * ``criterion="pinhole_shift"`` (``auto_pinhole``): walking the chain from the smallest usable fit, the first
      whose step to the next usable one moves no pinhole parameter by SHIFT_BOUND of its own std
      (``omitted_shift``), else the largest usable; the fisheye fit replaces it where its BIC is lower (another
      projection, not nested). BIC drops p1, p2 whenever the residuals barely change without them, while cx, cy
      absorb them: on a camera with p1 = -5e-4 it chose k1k2 and cy came out 6 of its std from the truth.

    Measured on 30 random cameras (fx 900-1400 px, k1 -0.35..0.05, k2 -0.05..0.15, p1, p2 within 1e-3, k3 within
    0.05; 0.05 px corner noise, 8 noise draws each): draws with a pinhole parameter beyond 3 std, BIC ->
    pinhole_shift, 8.8 -> 1.7 % with 20 views at 0.3-0.6 m, 12.1 -> 2.1 % with 8 views, 34.2 -> 1.7 % with the board
    only near the centre; cameras whose mean projection error exceeds 1.2x the best fixed model's 4 -> 5, 6 -> 4,
    6 -> 4 of 30. On a lens without tangential terms the price is the other way round: p1, p2 nearly double the
    principal point's std, and over camsim's rendered benchmark cases (benchmarks/calibrators.py, no decentering)
    pinhole_shift's projection error is 1.1-5x BIC's where it adds p1, p2.

    Under either criterion the chosen fit's covariance (its std, its projection uncertainty) then includes what the
    next usable model's terms could do (``include_omitted_terms``): the choice is itself made from noisy data, and
    the std of a fit that treats its left-out terms as known zeros is not honest about the model it chose. Over
    the same draws every free parameter of BIC's choice lies beyond 3 of that std in 2.5 / 1.7 / 1.2 % of them,
    beyond 3 of its own in 20.4 / 16.7 / 34.6 % (an honest std: about 1 - 0.9973^7 = 1.9 %).

    [3] G. Schwarz, "Estimating the dimension of a model", Annals of Statistics 6(2), 461-464, 1978.
    """
    if criterion not in models.AUTO_CHOICES.values():
        raise ValueError(f"criterion {criterion!r}; allowed: {', '.join(models.AUTO_CHOICES.values())}")
    fix = tuple(fix or ())
    every = set().union(*(models.fixable(models.get(c)) for c in candidates))
    bad = [n for n in fix if n not in every]
    if bad:
        raise ValueError(f"cannot fix {', '.join(map(repr, bad))}; it can fix {', '.join(sorted(every))}")
    fits, table, errors = {}, [], []
    fisheye = () if fix_aspect_ratio or "fisheye" in candidates else ("fisheye",)
    for name in (*candidates, *fisheye):
        spec = models.get(name)
        own = tuple(n for n in fix if n in models.fixable(spec))
        try:
            own = models.check_fix(spec, own)
            fit = _fit(spec, own, object_points, image_points, image_size, flags, fix_aspect_ratio, names, pattern,
                       square_m)
        except (ValueError, cv2.error) as exc:
            if name not in fisheye:   # a fisheye fit that fails says only that the data are not a fisheye's
                errors.append(f"{name}: {str(exc).strip().splitlines()[-1]}")
            continue
        if name in fisheye and max_field_angle_deg(fit) < models.AUTO_FISHEYE_MIN_ANGLE_DEG:
            continue
        usable = not fit.covariance.undetermined and not fit.covariance.poorly_determined
        fits[name] = fit
        table.append({"model": name, "bic": bic(fit), "rms_px": fit.rms_px, "n_free": len(fit.covariance.names),
                      "condition_number": fit.covariance.condition, "usable": usable,
                      "reason": "" if usable else "; ".join(fit.covariance.warnings())})
    if not table:
        raise ValueError("no distortion model could be fitted: " + "; ".join(errors))
    usable = [row for row in table if row["usable"]]
    chain = [row for row in usable if not models.get(row["model"]).fisheye]
    if criterion == "pinhole_shift" and chain:
        best = chain[0]
        for row in chain[1:]:
            best["pinhole_shift_std"] = omitted_shift(fits[best["model"]], fits[row["model"]])
            if best["pinhole_shift_std"] < SHIFT_BOUND:
                break
            best = row
        wide = [row for row in usable if models.get(row["model"]).fisheye]
        if wide and wide[0]["bic"] < best["bic"]:
            best = wide[0]
    else:   # BIC; or no Brown fit usable; every candidate weak: the least BIC, with its warning
        best = min(usable or table, key=lambda row: row["bic"])
    for row in table:
        row["chosen"] = row is best
    chosen = fits[best["model"]]
    nested = [row["model"] for row in chain]
    if best["model"] in nested[:-1]:   # what the next usable model's terms could do goes into the std
        include_omitted_terms(chosen, fits[nested[nested.index(best["model"]) + 1]])
    chosen.selection, chosen.selection_criterion = table, criterion
    return chosen


def max_field_angle_deg(result: GeometricResult) -> float:
    """The largest angle (degrees) from the optical axis of a corner's ray under a fisheye fit: theta with
    theta_d(theta) = |((u - cx) / fx, (v - cy) / fy)| (optics.lens.kb_theta, any angle)."""
    uv = np.concatenate(result.corners)
    K = result.K
    theta_d = np.hypot((uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1])
    return float(np.degrees(np.max(kb_theta(theta_d, result.coefficients))))


def brown5_approximation(spec: models.Model, K: np.ndarray, coefficients: np.ndarray, image_size,
                         n_grid: int = 32) -> tuple[np.ndarray, float]:
    """([k1, k2, p1, p2, k3], RMS px) of the 5-coefficient Brown-Conrady model nearest to ``spec`` over an n_grid x
    n_grid grid of the image: each pixel's ray (x, y) under the model, and the least-squares coefficients of the
    (linear in them) Brown-Conrady map (x, y) -> K^-1 pixel; the RMS distance of its projection from the pixels."""
    w, h = image_size
    u, v = np.meshgrid(np.linspace(0, w - 1, n_grid), np.linspace(0, h - 1, n_grid))
    pixels = np.stack([u.ravel(), v.ravel()], axis=1)
    xy = models.unproject(spec, K, coefficients, pixels)
    ok = np.all(np.isfinite(xy), axis=1)
    x, y, px = xy[ok, 0], xy[ok, 1], pixels[ok]
    xd = (px[:, 0] - K[0, 2]) / K[0, 0]
    yd = (px[:, 1] - K[1, 2]) / K[1, 1]
    r2 = x * x + y * y
    A = np.concatenate([np.stack([x * r2, x * r2 ** 2, 2 * x * y, r2 + 2 * x * x, x * r2 ** 3], axis=1),
                        np.stack([y * r2, y * r2 ** 2, r2 + 2 * y * y, 2 * x * y, y * r2 ** 3], axis=1)])
    b = np.r_[xd - x, yd - y]
    d5 = np.linalg.lstsq(A, b, rcond=None)[0]
    uv = models.project(models.get("k1k2p1p2k3"), K, d5, np.c_[x, y, np.ones_like(x)])
    return d5, float(np.sqrt(np.mean(np.sum((uv - px) ** 2, axis=1))))
