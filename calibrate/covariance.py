"""Covariance of a calibration's parameters from the Jacobian of its residuals at the solution.

The parameters are theta = [fx, fy, cx, cy, the model's free coefficients, then per view rvec (3), t (3)], less
those held fixed (flags, ``fix``); with a fixed aspect ratio fx = a fy, fy alone is free and fx's column is folded
into it. At the least-squares solution of min sum || u_obs - pi(theta) ||^2, with J = d pi / d theta (2N x n, from
cv2.projectPoints / cv2.fisheye.projectPoints), the Gauss-Newton covariance is [1, sec. 5.2.3 and A6; 2]

    Cov(theta) = sigma^2 (J^T J)^-1,        sigma^2 = RSS / (2N - n)

(the residual variance per coordinate, with the n free parameters' degrees of freedom taken out). The normal
matrix is inverted after column equilibration, J = J_s S with S = diag(|J_j|): Cov = sigma^2 S^-1 (J_s^T J_s)^-1
S^-1, so that the condition number measures how well the data separate the parameters, not their units (fx in
pixels against k3 against metres of translation). The inverse is the full inverse through the eigendecomposition
of J_s^T J_s, not a pseudo-inverse that drops the weakest direction (OpenCV's stdDeviationsIntrinsics does that
and underestimates the std of k3 by orders of magnitude when the data cannot determine it). A direction whose
eigenvalue is below RANK_TOL x the largest is numerically absent: the data cannot determine the parameters that
make it up, their std is infinite, and ``undetermined`` names them.

An intrinsic is also reported as poorly determined when its variance inflation factor among the intrinsics
(the poses marginalised), VIF_j = C_jj [C^-1]_jj with C the intrinsic block of (J_s^T J_s)^-1, exceeds VIF_LIMIT:
its std is more than sqrt(VIF_LIMIT) times what it would be if the other intrinsics were known, i.e. the data
explain almost all of its effect by the other intrinsics (its multiple correlation with them is
sqrt(1 - 1/VIF)); such a coefficient is fitted noise that makes the model extrapolate.

[1] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision", 2nd ed., 2004.
[2] mrcal documentation, "Projection uncertainty" (the covariance of the solution from the Jacobian at it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import models

POSE_PARAMETERS = ("rx", "ry", "rz", "tx", "ty", "tz")   # a view's parameters: 'view.rx' ... 'view.tz'
RANK_TOL = 1e-13      # eigenvalue of the equilibrated normal matrix below this x the largest: no information
VIF_LIMIT = 1e4       # std inflated > 100x by correlation with the other parameters: poorly determined
CORRELATION_LIMIT = 0.95


@dataclass
class Covariance:
    """The covariance of the free parameters ``names`` (intrinsics first, then per-view 'view.rx' ... 'view.tz'),
    sigma^2, the equilibrated normal matrix's condition number (largest / smallest eigenvalue), the free intrinsic
    names, the strongly correlated intrinsic pairs, and the parameters the data do not determine."""

    names: list[str]
    cov: np.ndarray
    sigma2: float
    dof: int
    condition: float
    rank: int
    intrinsic_names: list[str]
    correlated: list[tuple[str, str, float]] = field(default_factory=list)
    undetermined: list[str] = field(default_factory=list)
    poorly_determined: list[tuple[str, float]] = field(default_factory=list)
    vif: dict[str, float] = field(default_factory=dict)
    columns: dict = field(default_factory=dict)       # name -> column of the full Jacobian layout (for tests)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.cov), 0, None))

    @property
    def n_intrinsics(self) -> int:
        return len(self.intrinsic_names)

    @property
    def intrinsics_cov(self) -> np.ndarray:
        n = self.n_intrinsics
        return self.cov[:n, :n]

    def warnings(self) -> list[str]:
        """One line per problem: undetermined parameters, then poorly determined ones."""
        out = []
        if self.undetermined:
            out.append(f"the calibration data cannot determine {', '.join(self.undetermined)} (the normal matrix "
                       f"is singular, condition {self.condition:.3g}); fix them (calibration.fix) or choose a "
                       "model without them (calibration.model), or add views that constrain them")
        if self.poorly_determined:
            names = ", ".join(f"{n} (std inflated {np.sqrt(v):.0f}x by correlation)" for n, v in self.poorly_determined)
            out.append(f"the calibration data hardly determine {names}; their estimates are mostly noise traded "
                       "against the other parameters: fix them (calibration.fix) or use calibration.model: auto")
        return out

    def to_dict(self) -> dict:
        return {"condition_number": self.condition, "rank": self.rank, "n_free": len(self.names),
                "sigma_px": float(np.sqrt(self.sigma2)), "dof": self.dof,
                "correlations_above_0.95": [{"a": a, "b": b, "correlation": c} for a, b, c in self.correlated],
                "undetermined": list(self.undetermined),
                "poorly_determined": [{"parameter": n, "vif": v} for n, v in self.poorly_determined],
                "vif": dict(self.vif)}


def free_intrinsics(model: models.Model, held: set[str], aspect_fixed: bool) -> list[str]:
    """The free intrinsic names in theta's order: fx (unless tied to fy), fy, cx, cy, the free coefficients."""
    names = [n for n in models.K_NAMES if n not in held and not (aspect_fixed and n == "fx")]
    return names + [c for c in model.coefficients if c not in held]


def residual_jacobian(model: models.Model, K: np.ndarray, coefficients: np.ndarray, rvecs: np.ndarray,
                      tvecs: np.ndarray, object_points: list[np.ndarray], image_points: list[np.ndarray],
                      intrinsic_names: list[str], aspect_fixed: bool = False):
    """(residuals u_obs - pi (2N,), J = d pi / d theta (2N, n)) for the free parameters: ``intrinsic_names``
    (free_intrinsics) then 6 per view. With ``aspect_fixed`` fx = (fx / fy) fy, so fy's column is
    a dpi/dfx + dpi/dfy with a = fx / fy."""
    n_views = len(rvecs)
    layout = {n: 6 + k for k, n in enumerate(models.K_NAMES)}
    layout.update({c: 10 + k for k, c in enumerate(model.coefficients)})
    ratio = K[0, 0] / K[1, 1]
    n_int = len(intrinsic_names)
    rows, residuals = [], []
    for v in range(n_views):
        uv, J = models.project(model, K, coefficients, object_points[v], rvecs[v], tvecs[v], jacobian=True)
        residuals.append((np.asarray(image_points[v], dtype=np.float64).reshape(-1, 2) - uv).reshape(-1))
        block = np.zeros((J.shape[0], n_int + 6 * n_views))
        for k, name in enumerate(intrinsic_names):
            col = J[:, layout[name]]
            if aspect_fixed and name == "fy":
                col = ratio * J[:, layout["fx"]] + col
            block[:, k] = col
        block[:, n_int + 6 * v: n_int + 6 * v + 6] = J[:, :6]
        rows.append(block)
    return np.concatenate(residuals), np.concatenate(rows)


def covariance_from_jacobian(J: np.ndarray, residuals: np.ndarray, names: list[str],
                             n_intrinsics: int) -> Covariance:
    """Cov = sigma^2 (J^T J)^-1 by column equilibration and the full inverse through the eigendecomposition (module
    docstring), with its condition number, rank, intrinsic correlations above 0.95 and the VIF of every
    intrinsic."""
    J = np.asarray(J, dtype=np.float64)
    n_obs, n = J.shape
    dof = n_obs - n
    if dof <= 0:
        raise ValueError(f"{n_obs} residuals for {n} free parameters: nothing left to estimate the noise from")
    rss = float(residuals @ residuals)
    sigma2 = rss / dof
    scale = np.linalg.norm(J, axis=0)
    zero = scale == 0
    scale[zero] = 1.0
    Js = J / scale
    H = Js.T @ Js
    w, V = np.linalg.eigh(H)
    w_max = float(w[-1]) if w.size else 0.0
    absent = w <= RANK_TOL * w_max
    rank = int(np.sum(~absent))
    condition = float(w_max / w[0]) if w[0] > 0 else float("inf")
    inv_w = np.where(absent, 0.0, 1.0 / np.where(absent, 1.0, w))
    Hinv = (V * inv_w) @ V.T
    cov = sigma2 * Hinv / np.outer(scale, scale)
    undetermined_mask = zero.copy()
    if absent.any():
        # a parameter belongs to a missing direction when that eigenvector has weight on it
        weight = np.sum(V[:, absent] ** 2, axis=1)
        undetermined_mask |= weight > 1e-6
    undetermined = [names[k] for k in np.flatnonzero(undetermined_mask)]
    if undetermined:
        idx = np.flatnonzero(undetermined_mask)
        cov[idx, :] = np.nan
        cov[:, idx] = np.nan
        cov[idx, idx] = np.inf
    out = Covariance(names=list(names), cov=cov, sigma2=sigma2, dof=dof, condition=condition, rank=rank,
                     intrinsic_names=list(names[:n_intrinsics]), undetermined=undetermined)
    d = np.sqrt(np.diag(cov)[:n_intrinsics])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov[:n_intrinsics, :n_intrinsics] / np.outer(d, d)
    for a in range(n_intrinsics):
        for b in range(a + 1, n_intrinsics):
            if np.isfinite(corr[a, b]) and abs(corr[a, b]) > CORRELATION_LIMIT:
                out.correlated.append((names[a], names[b], float(corr[a, b])))
    if n_intrinsics and not undetermined:
        # VIF within the intrinsics, the poses marginalised: C_jj [C^-1]_jj for the intrinsic block C of the
        # (equilibrated) inverse, 1 / (1 - R_j^2) with R_j the multiple correlation of parameter j with the other
        # intrinsics. (Against the poses too, cx and cy always look weak: a principal-point shift is nearly a
        # tilt of every pose, which the views still separate.)
        C = Hinv[:n_intrinsics, :n_intrinsics]
        info = np.linalg.inv(C)
        for k in range(n_intrinsics):
            vif = float(C[k, k] * info[k, k])
            out.vif[names[k]] = vif
            if vif > VIF_LIMIT:
                out.poorly_determined.append((names[k], vif))
    return out
