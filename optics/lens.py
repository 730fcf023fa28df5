"""Lens aberrations of the simulated camera: Brown-Conrady distortion and its inversion, dispersion of the lens
glass (longitudinal chromatic aberration), lateral chromatic aberration and mechanical vignetting.

The array functions use arithmetic only (plus a ``sqrt`` argument where needed), so the same code runs on numpy
float64 arrays (the ground truth, the tests) and on Dr.Jit arrays inside the camera plugin's kernel.

Distortion (OpenCV's convention [1, 2], normalised coordinates x = X/Z, y = Y/Z, r^2 = x^2 + y^2):

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y

A film sample sits at a distorted position; the ray leaves along the undistorted direction, found by Newton's
method on the 2x2 system D(x, y) = (x_d, y_d) with the analytic Jacobian, a fixed number of steps (a fixed-length
loop unrolls into one kernel; no data-dependent branch). The irradiance of a distorting lens is that of the
ideal one divided by the areal magnification det J of D (the same flux lands on det J times the area), so the
plugin weights each sample by cos^4(theta) / det J with theta the field angle of the undistorted ray.

Dispersion: the thin lens of focal length f_d at the d line (587.56 nm) has, by the lensmaker's equation
1/f = (n - 1)(1/R1 - 1/R2), f(lambda) = f_d (n_d - 1) / (n(lambda) - 1) [3]. The sensor stays at d_1 set for
f_d, so a wavelength focuses the object plane 1/s(lambda) = 1/f(lambda) - 1/d_1 (longitudinal CA). n(lambda):
Sellmeier equation with the manufacturer's coefficients for catalogue glasses [4, 5], or, for a glass given only
by n_d and the Abbe number V_d = (n_d - 1) / (n_F - n_C), the two-term Cauchy fit n = A + B / lambda^2 through
n_d and n_F - n_C (F 486.13 nm, C 656.27 nm) [3].

Lateral CA: the image of a wavelength is scaled about the principal point by the relative magnification
m(lambda) = 1 + c (lambda - 587.56 nm) / 100 nm, c = ``lateral_ca_per_100nm`` (dimensionless per 100 nm);
scaling the image by m spreads the same flux over m^2 the area, so the weight carries 1 / m^2.

Mechanical vignetting: a circular stop of radius r_v at distance z_v in front of the lens (object side). The
bundle from the pupil (radius a) toward the focus-plane point of a chief ray with direction (x, y, 1) crosses
the stop plane as a disc of radius a |1 - z_v / s| centred at z_v (x, y); rays outside the stop are lost, so
the transmitted fraction is the overlap area of that disc and the stop over the disc's area [6].

[1] D. C. Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 444-462, 1966.
[2] OpenCV calib3d documentation, "Camera Calibration and 3D Reconstruction".
[3] E. Hecht, Optics, 5th ed., sec. 3.5.1 (dispersion, Cauchy) and 6.3.2 (chromatic aberrations).
[4] SCHOTT optical glass data sheets (N-BK7, F2, N-SF11: Sellmeier B1-B3, C1-C3 in um^2; n_d, V_d).
[5] I. H. Malitson, "Interspecimen comparison of the refractive index of fused silica", JOSA 55, 1205, 1965.
[6] E. W. Weisstein, "Circle-Circle Intersection", MathWorld (lens-shaped overlap area of two circles).
"""
from __future__ import annotations

import math

import numpy as np

LAMBDA_D_NM = 587.5618   # helium d line: design wavelength of n_d, V_d and f_d
LAMBDA_F_NM = 486.1327   # hydrogen F line
LAMBDA_C_NM = 656.2725   # hydrogen C line
NEWTON_STEPS = 6         # fixed count; tests/optics/test_lens.py shows convergence to < 1e-6 px for every preset

# Realistic Brown-Conrady coefficients [k1, k2, p1, p2, k3] (OpenCV order) from published calibrations. They are
# in normalised coordinates, so they keep their meaning on another sensor; the field of view decides how much of
# the curve the image uses (each entry gives the horizontal field of view of the camera it was measured on).
DISTORTION_PRESETS: dict[str, dict] = {
    "wide_machine_vision": {
        "dist": (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0),
        "source": "EuRoC MAV dataset, cam0 (MT9V034, 752x480, fx 458.654 px, HFOV 79 deg): Burri et al., "
                  "IJRR 35(10), 2016, sensor.yaml",
    },
    "opencv_sample": {
        "dist": (-0.26637260909660682, -0.038588898922304653, 0.0017831947042852964, -0.00028122100441115472,
                 0.23839153080878486),
        "source": "OpenCV samples/data left01-14.jpg, OpenCV's published left_intrinsics.yml (640x480, "
                  "fx 535.9 px, HFOV 62 deg); ../shared/data/opencv_stereo",
    },
    "zhang_msr": {
        "dist": (-0.228601, 0.190353, 0.0, 0.0, 0.0),
        "source": "Zhang, IEEE TPAMI 22(11) 2000, published result for his 5-image set (640x480, fx 832.5 px, "
                  "HFOV 42 deg); ../shared/data/zhang_msr",
    },
    "phone_main": {
        "dist": (0.274755274, -1.23648857, 0.000693900545, 0.00207391502, 1.84649263),
        "source": "iPhone 13 Pro Max main camera, video 1460x1080, fx 1632 px (HFOV 48 deg), OpenCV "
                  "calibration in github.com/hyotaime/opencv-camera-calibration (README)",
    },
    "rgbd_pincushion": {
        "dist": (0.262383, -0.953104, -0.005358, 0.002628, 1.163314),
        "source": "Microsoft Kinect v1 RGB camera, TUM RGB-D benchmark 'freiburg1' (640x480, fx 517.3 px, "
                  "HFOV 63 deg): Sturm et al., IROS 2012; pincushion near the axis (k1 > 0)",
    },
}

# Sellmeier n^2 = 1 + sum_i B_i L^2 / (L^2 - C_i), L in um, C_i in um^2, with the catalogue n_d and V_d.
GLASSES: dict[str, dict] = {
    "N-BK7": {"B": (1.03961212, 0.231792344, 1.01046945), "C": (0.00600069867, 0.0200179144, 103.560653),
              "n_d": 1.5168, "V_d": 64.17, "source": "SCHOTT N-BK7 data sheet"},
    "F2": {"B": (1.34533359, 0.209073176, 0.937357162), "C": (0.00997743871, 0.0470450767, 111.886764),
           "n_d": 1.62004, "V_d": 36.37, "source": "SCHOTT F2 data sheet"},
    "N-SF11": {"B": (1.73759695, 0.313747346, 1.89878101), "C": (0.013188707, 0.0623068142, 155.23629),
               "n_d": 1.78472, "V_d": 25.68, "source": "SCHOTT N-SF11 data sheet"},
    "fused_silica": {"B": (0.6961663, 0.4079426, 0.8974794), "C": (0.0684043 ** 2, 0.1162414 ** 2, 9.896161 ** 2),
                     "n_d": 1.45846, "V_d": 67.82, "source": "Malitson 1965 (JOSA 55, 1205)"},
}


# --- distortion ---------------------------------------------------------------------------------------------

def distort(x, y, dist):
    """Brown-Conrady forward map of normalised coordinates: (x_d, y_d), dist = [k1, k2, p1, p2, k3]."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)


def distortion_jacobian(x, y, dist):
    """Partial derivatives (dxd/dx, dxd/dy, dyd/dx, dyd/dy) of ``distort`` at (x, y)."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    g = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))   # d radial / d(r^2), times 2
    cross = g * x * y + 2.0 * p1 * x + 2.0 * p2 * y
    return (radial + g * x * x + 2.0 * p1 * y + 6.0 * p2 * x, cross,
            cross, radial + g * y * y + 6.0 * p1 * y + 2.0 * p2 * x)


def undistort(xd, yd, dist, steps: int = NEWTON_STEPS):
    """Undistorted normalised (x, y) with distort(x, y) = (xd, yd), and det J there (areal magnification):
    ``steps`` Newton iterations from (xd, yd), each solving the 2x2 linear system by Cramer's rule."""
    x, y = xd, yd
    for _ in range(steps):
        fx, fy = distort(x, y, dist)
        a, b, c, d = distortion_jacobian(x, y, dist)
        ex, ey = fx - xd, fy - yd
        inv_det = 1.0 / (a * d - b * c)
        x = x - (d * ex - b * ey) * inv_det
        y = y - (a * ey - c * ex) * inv_det
    a, b, c, d = distortion_jacobian(x, y, dist)
    return x, y, a * d - b * c


def invertibility_error(dist, K, image_size, tolerance_px: float = 1e-3) -> str | None:
    """None if the camera plugin can invert ``dist`` over the image, else a one-line reason. Two checks:

    * the radial part maps radius one-to-one up to the undistorted radius of the farthest image corner (r_d(r)
      increasing; past its maximum the lens folds the image over);
    * with the tangential terms, every pixel of a grid over the image (every 8th pixel and the border) inverts
      in the kernel's NEWTON_STEPS Newton steps to a point that ``distort`` sends back within ``tolerance_px``
      and where the areal magnification det J is positive (det J <= 0: the image folds over there).
    """
    k1, k2, _, _, k3 = dist
    K = np.asarray(K, dtype=np.float64)
    w, h = image_size
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=float)
    rd_max = np.max(np.hypot((corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1]))
    r = np.linspace(0.0, 4.0 * rd_max + 1.0, 20001)
    rd = r * (1 + k1 * r ** 2 + k2 * r ** 4 + k3 * r ** 6)
    rising = np.diff(rd) > 0
    stop = len(rising) if rising.all() else int(np.argmin(rising))
    if rd[: stop + 1].max() < rd_max:
        return (f"the radial distortion folds over inside the image: r_d(r) stops increasing at r_d = "
                f"{rd[: stop + 1].max():.4f}, below the image corner's r_d = {rd_max:.4f} (normalised)")
    u, v = np.meshgrid(np.unique(np.r_[np.arange(0, w, 8), w - 1]), np.unique(np.r_[np.arange(0, h, 8), h - 1]))
    xd, yd = (u.ravel() - K[0, 2]) / K[0, 0], (v.ravel() - K[1, 2]) / K[1, 1]
    with np.errstate(all="ignore"):
        x, y, det = undistort(xd, yd, dist)
        xr, yr = distort(x, y, dist)
        error_px = np.hypot((xr - xd) * K[0, 0], (yr - yd) * K[1, 1])
    bad = ~(error_px <= tolerance_px) | ~(det > 0)
    if np.any(bad):
        i = int(np.argmax(bad))
        why = "folds the image over (det J <= 0)" if error_px[i] <= tolerance_px else \
            f"cannot be inverted in {NEWTON_STEPS} Newton steps (residual {error_px[i]:.3g} px)"
        return f"the distortion {why} at pixel ({u.ravel()[i]:.0f}, {v.ravel()[i]:.0f}); the tangential or " \
               "radial terms are too strong for this field of view"
    return None


def preset_distortion(name: str) -> tuple[float, ...]:
    return tuple(DISTORTION_PRESETS[name]["dist"])


# --- dispersion -----------------------------------------------------------------------------------------------

def refractive_index(wavelength_nm, glass: str | tuple[float, float]) -> np.ndarray:
    """n(lambda) of a catalogue glass (Sellmeier) or of (n_d, V_d) (two-term Cauchy fit, see the module doc)."""
    lam = np.asarray(wavelength_nm, dtype=np.float64)
    if isinstance(glass, str):
        g = GLASSES[glass]
        l2 = (lam * 1e-3) ** 2
        return np.sqrt(1.0 + sum(b * l2 / (l2 - c) for b, c in zip(g["B"], g["C"])))
    n_d, v_d = glass
    b = (n_d - 1.0) / v_d / (LAMBDA_F_NM ** -2 - LAMBDA_C_NM ** -2)
    return n_d - b / LAMBDA_D_NM ** 2 + b / lam ** 2


def glass_nd_vd(glass: str | tuple[float, float]) -> tuple[float, float]:
    """(n_d, V_d) of the glass computed from its dispersion formula."""
    n_d, n_f, n_c = refractive_index([LAMBDA_D_NM, LAMBDA_F_NM, LAMBDA_C_NM], glass)
    return float(n_d), float((n_d - 1.0) / (n_f - n_c))


def power_ratio(wavelength_nm, glass) -> np.ndarray:
    """f_d / f(lambda) = (n(lambda) - 1) / (n_d - 1): relative refractive power of the thin lens."""
    n_d = refractive_index(LAMBDA_D_NM, glass)
    return (refractive_index(wavelength_nm, glass) - 1.0) / (n_d - 1.0)


# --- lateral chromatic aberration -----------------------------------------------------------------------------

def lateral_magnification(wavelength_nm, lateral_ca_per_100nm: float):
    """m(lambda) = 1 + c (lambda - 587.56 nm) / 100 nm: relative image scale of a wavelength."""
    return 1.0 + lateral_ca_per_100nm * (wavelength_nm - LAMBDA_D_NM) / 100.0


def mean_magnification(wavelength_nm, spectral_weight, lateral_ca_per_100nm: float) -> float:
    """Signal-weighted mean of m(lambda) for a channel: sum m w / sum w on a wavelength grid (the scale at which
    a corner detector finds the channel's image, to first order in c)."""
    w = np.asarray(spectral_weight, dtype=np.float64)
    return float(np.sum(lateral_magnification(np.asarray(wavelength_nm, float), lateral_ca_per_100nm) * w) / w.sum())


# --- mechanical vignetting ------------------------------------------------------------------------------------

def circle_overlap_area(r1, r2, d):
    """Area common to two discs of radii r1, r2 whose centres are d apart (MathWorld's lens formula)."""
    r1, r2, d = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (r1, r2, d)))
    out = np.where(d <= np.abs(r1 - r2), math.pi * np.minimum(r1, r2) ** 2, 0.0)
    part = (d > np.abs(r1 - r2)) & (d < r1 + r2)
    if np.any(part):
        a, b, s = r1[part], r2[part], d[part]
        t1 = a * a * np.arccos(np.clip((s * s + a * a - b * b) / (2 * s * a), -1, 1))
        t2 = b * b * np.arccos(np.clip((s * s + b * b - a * a) / (2 * s * b), -1, 1))
        t3 = 0.5 * np.sqrt(np.maximum((-s + a + b) * (s + a - b) * (s - a + b) * (s + a + b), 0.0))
        out = out.copy()
        out[part] = t1 + t2 - t3
    return out


def vignetting_fraction(tan_field, pupil_radius_m: float, focus_distance_m: float, stop_radius_m: float,
                        stop_distance_m: float):
    """Fraction of the pupil's bundle for a chief ray at tan(field angle) ``tan_field`` that passes a stop of
    radius r_v at distance z_v: overlap(a |1 - z_v/s|, r_v, z_v tan) / (pi a^2 (1 - z_v/s)^2)."""
    bundle = pupil_radius_m * abs(1.0 - stop_distance_m / focus_distance_m)
    centre = stop_distance_m * np.asarray(tan_field, dtype=np.float64)
    return circle_overlap_area(bundle, stop_radius_m, centre) / (math.pi * bundle ** 2)


# --- fisheye: Kannala-Brandt -------------------------------------------------------------------------------------
#
# Kannala and Brandt's generic model [7] as OpenCV's cv2.fisheye and Kalibr's "equidistant" use it: a ray at angle
# theta from the optical axis, azimuth phi, lands at normalised radius
#
#     r_d = theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)      (equidistant: r = f theta_d)
#
# i.e. pixel (u, v) = (f_x theta_d cos phi + c_x, f_y theta_d sin phi + c_y). theta may reach and pass 90 degrees
# (a 180-degree or wider field of view): nothing in the mapping divides by cos theta. The inverse (film point ->
# ray) is Newton's method on theta_d(theta) = r_d from theta = r_d, a fixed number of steps, as for Brown-Conrady.
#
# Radiometry: the flux from a scene solid angle dOmega = sin theta dtheta dphi through an entrance pupil of
# projected area A_p(theta) lands on the image area dA = f^2 theta_d theta_d'(theta) dtheta dphi, so the image
# irradiance is E = L A_p(theta) sin theta / (f^2 theta_d theta_d'). camsim's fisheye has a pupil that faces the
# field (the disc perpendicular to each chief ray, A_p = A: a fisheye's entrance pupil turns towards the field,
# and a pupil fixed in the lens plane would see nothing at 90 degrees), so relative to the axis
#
#     E(theta) / E(0) = sin theta / (theta_d theta_d'(theta))                                            [8]
#
# (the ideal equidistant fisheye, k = 0: sin theta / theta, 0.64 at 90 degrees; the same pupil behind the
# rectilinear mapping r = f tan theta would give cos^3 theta, and a pupil fixed in the lens plane the thin lens's
# cos^4 theta).
#
# [7] J. Kannala, S. S. Brandt, "A generic camera model and calibration method for conventional, wide-angle, and
#     fish-eye lenses", IEEE TPAMI 28(8), 1335-1340, 2006.
# [8] S. F. Ray, Applied Photographic Optics, 3rd ed., sec. 44 (illumination of fisheye images; the cos^4 law as
#     the rectilinear case of image irradiance = L x pupil area x dOmega / dA).

KB_NEWTON_STEPS = 8      # fixed count; tests/optics/test_projection_fisheye.py: < 1e-9 rad for every preset

# Published Kannala-Brandt calibrations [k1, k2, k3, k4] (cv2.fisheye / Kalibr "equidistant" order).
FISHEYE_PRESETS: dict[str, dict] = {
    "tum_vi_cam0": {
        "kb": (0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182),
        "source": "TUM VI visual-inertial dataset, cam0 (uEye UI-3241LE-M-GL, 195 deg lens, 512x512 px, "
                  "fx 190.978 px): Schubert et al., IROS 2018, camchain 'equidistant' (dataset-calib-cam*_512_16)",
    },
}


def kb_theta_d(theta, kb):
    """theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)."""
    k1, k2, k3, k4 = kb
    t2 = theta * theta
    return theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))


def kb_theta_d_derivative(theta, kb):
    """d theta_d / d theta = 1 + 3 k1 theta^2 + 5 k2 theta^4 + 7 k3 theta^6 + 9 k4 theta^8."""
    k1, k2, k3, k4 = kb
    t2 = theta * theta
    return 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))


def kb_theta(theta_d, kb, steps: int = KB_NEWTON_STEPS):
    """theta with kb_theta_d(theta) = theta_d: ``steps`` Newton iterations from theta = theta_d."""
    theta = theta_d
    for _ in range(steps):
        theta = theta - (kb_theta_d(theta, kb) - theta_d) / kb_theta_d_derivative(theta, kb)
    return theta


def kb_relative_irradiance(theta, kb):
    """E(theta) / E(0) = sin theta / (theta_d theta_d') (numpy), 1 on the axis (the limit theta -> 0)."""
    theta = np.asarray(theta, np.float64)
    td = kb_theta_d(theta, kb)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(theta > 0, np.sin(theta) / (td * kb_theta_d_derivative(theta, kb)), 1.0)


def kb_project(K, kb, R, t, points_world) -> tuple[np.ndarray, np.ndarray]:
    """(pixels [N, 2], depth Z_c [N]) of world points through the Kannala-Brandt camera (any theta < pi)."""
    K = np.asarray(K, dtype=np.float64)
    cam = np.asarray(points_world, np.float64).reshape(-1, 3) @ np.asarray(R, np.float64).T + np.reshape(t, 3)
    rho = np.hypot(cam[:, 0], cam[:, 1])
    theta = np.arctan2(rho, cam[:, 2])
    td = kb_theta_d(theta, np.asarray(kb, np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(rho > 0, td / rho, 0.0)
    return np.stack([K[0, 0] * cam[:, 0] * scale + K[0, 2], K[1, 1] * cam[:, 1] * scale + K[1, 2]], 1), cam[:, 2]


def kb_invertibility_error(kb, K, image_size) -> str | None:
    """None if theta_d(theta) rises monotonically up to the image corner's theta_d (the kernel's inverse is
    unique there), else a one-line reason."""
    K = np.asarray(K, np.float64)
    w, h = image_size
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    td_max = np.max(np.hypot((corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1]))
    theta = np.linspace(0.0, math.pi, 20001)
    td = kb_theta_d(theta, np.asarray(kb, np.float64))
    rising = np.diff(td) > 0
    stop = len(rising) if rising.all() else int(np.argmin(rising))
    if rising.all() and td[-1] < td_max:
        return (f"the image corner's theta_d = {td_max:.4f} needs a field angle beyond 180 deg (theta_d(pi) = "
                f"{td[-1]:.4f}): use a longer focal length or fewer or smaller pixels")
    if td[: stop + 1].max() < td_max:
        return (f"theta_d(theta) stops increasing at theta_d = {td[: stop + 1].max():.4f} (theta = "
                f"{math.degrees(theta[stop]):.1f} deg), below the image corner's theta_d = {td_max:.4f}")
    return None
