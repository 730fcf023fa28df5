"""Truth of a real lens or a lensfun lens (camera.lens): its ray map, how well each camera model fits it, and how
far a calibration's estimate projects from it.

The ray map: for each pixel, the real chief ray (through the stop's centre, design wavelength) seen from the
camera's origin (the entrance pupil's centre) where it meets the plane at the focus distance, as the normalised
point (x, y) = (X / Z, Y / Z) (camsim.optics.real_lens.chief_ray_map; the lens is rotationally symmetric, so one
radial profile, interpolated at each pixel's film radius, gives the whole map). Each model of calibrate.models is
fitted to it (K and the model's free coefficients, least squares on the pixel residuals of a grid over the
image), so a run tells which model this lens needs and where the others fail; an estimate is scored by projecting
the map's points with it. Beside it, the centroid of each pixel's blur (camsim.optics.real_lens.centroid_map:
coma and spherical aberration move it off the chief ray) and, for a lens that disperses, both per sensor channel.
A lensfun lens's map is its distortion inverted (camsim.optics.lensfun; the thin lens behind it has no blur off
the chief ray, so its centroid is the chief ray).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from camsim.calibrate import models
from camsim.optics.real_lens import FittedRadialLens

FIT_MODELS = ("k1k2", "fisheye", "k1k2p1p2k3", "rational", "thin_prism")   # by their free coefficients
GRID = 48          # fit and scoring grid: GRID x GRID * H / W points over the image, its edges included
NEEDS_PX = 0.05    # a model "fits" the lens when its worst residual over the image is below this
RINGS = 8          # rings of the distance from the image centre the residual is reported in


def ray_map(cam: FittedRadialLens, u, v, profile=None):
    """Normalised (x, y) of the real chief ray of pixels (u, v) (OpenCV pixel coordinates)."""
    return cam.ray_map(u, v, profile)


def _grid(cam: FittedRadialLens):
    w, h = cam.resolution
    nu, nv = GRID, max(2, round(GRID * h / w))
    u, v = np.meshgrid(np.linspace(-0.5, w - 0.5, nu), np.linspace(-0.5, h - 0.5, nv))
    return u.ravel(), v.ravel()


def fit(cam: FittedRadialLens, model_name: str, u, v, x, y) -> dict:
    """Least squares of ``model_name`` (K and its free coefficients) to the map: pixels (u, v) from (x, y, 1)."""
    from scipy.optimize import least_squares

    model = models.get(model_name)
    free = [model.coefficients.index(n) for n in model.free]
    pts = np.stack([x, y, np.ones_like(x)], 1)
    K0 = cam.K

    def unpack(p):
        K = np.array([[p[0], 0, p[2]], [0, p[1], p[3]], [0, 0, 1.0]])
        c = np.zeros(model.n_coefficients)
        c[free] = p[4:]
        return K, c

    def residual(p):
        K, c = unpack(p)
        uv = models.project(model, K, c, pts)
        return np.r_[uv[:, 0] - u, uv[:, 1] - v]

    columns = [6, 7, 8, 9] + [10 + k for k in free]   # fx, fy, cx, cy, the free coefficients

    def jacobian(p):
        K, c = unpack(p)
        J = models.project(model, K, c, pts, jacobian=True)[1][:, columns]
        return np.r_[J[0::2], J[1::2]]

    # the model's analytic Jacobian, not MINPACK's differences: those made the fit of a model the lens leaves
    # degenerate (rational: numerator and denominator) land on a point that moved with the process's memory layout
    p0 = np.r_[K0[0, 0], K0[1, 1], K0[0, 2], K0[1, 2], np.zeros(len(free))]
    sol = least_squares(residual, p0, jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    K, c = unpack(sol.x)
    res = np.hypot(*residual(sol.x).reshape(2, -1))
    # where in the image it fails: the largest residual in each of RINGS rings of the distance from the image
    # centre (the lens is round), and the distance beyond which it leaves more than NEEDS_PX
    w, h = cam.resolution
    radius = np.hypot(u - 0.5 * (w - 1), v - 0.5 * (h - 1))
    edges = np.linspace(0.0, radius.max() * (1 + 1e-12), RINGS + 1)
    ring = np.digitize(radius, edges) - 1
    worst = [float(res[ring == k].max()) if np.any(ring == k) else 0.0 for k in range(RINGS)]
    bad = radius[res > NEEDS_PX]
    return {"model": model_name, "K": K.tolist(), "coefficients": dict(zip(model.coefficients, c.tolist())),
            "residual_rms_px": float(np.sqrt(np.mean(res ** 2))), "residual_max_px": float(res.max()),
            "ring_outer_radius_px": [float(e) for e in edges[1:]], "ring_residual_max_px": worst,
            "fails_beyond_px": float(bad.min()) if bad.size else None}


def fit_all(cam: FittedRadialLens) -> dict:
    u, v = _grid(cam)
    x, y = ray_map(cam, u, v)
    fits = [fit(cam, name, u, v, x, y) for name in FIT_MODELS]
    good = [f["model"] for f in fits if f["residual_max_px"] < NEEDS_PX]
    return {"lens": cam.lens_name, "design_wavelength_nm": cam.design_wavelength_nm,
            "focus_distance_m": cam.focus_distance_m, "grid_points": int(u.size), "needs_below_px": NEEDS_PX,
            "fits": fits, "fit_within": good, "needs": good[0] if good else None}


def fits_text(result: dict) -> str:
    rows = ", ".join(f"{f['model']} {f['residual_rms_px']:.3g} px RMS (worst {f['residual_max_px']:.3g}"
                     + (f", above {result['needs_below_px']} px beyond {f['fails_beyond_px']:.0f} px from the centre"
                        if f.get("fails_beyond_px") is not None else "") + ")"
                     for f in result["fits"])
    need = f"within {result['needs_below_px']} px everywhere: {', '.join(result['fit_within'])}, so this lens needs " \
        f"{result['needs']} (the fewest coefficients)" if result["needs"] else \
        f"no model fits it within {result['needs_below_px']} px everywhere"
    lens = result["lens"] if result["lens"].startswith("lensfun") else f"real lens {result['lens']}"
    return f"{lens}: each model fitted to its chief rays over the image: {rows}; {need}"


def score(cam: FittedRadialLens, model_name: str, K, coefficients) -> dict:
    """Projection error of an estimate against the real lens's ray map over the image (px)."""
    u, v = _grid(cam)
    x, y = ray_map(cam, u, v)
    uv = models.project(models.get(model_name), np.asarray(K, float), np.asarray(coefficients, float),
                        np.stack([x, y, np.ones_like(x)], 1))
    err = np.hypot(uv[:, 0] - u, uv[:, 1] - v)
    return {"model": model_name, "rms_px": float(np.sqrt(np.mean(err ** 2))), "max_px": float(err.max())}


CHANNEL_STEP_NM = 25.0   # the wavelengths a channel's map is averaged over


def channel_profiles(cam: FittedRadialLens, channels) -> dict:
    """{channel: (chief-ray profile, centroid profile)} of a dispersive lens, each the channel's signal-weighted
    mean over wavelengths CHANNEL_STEP_NM apart of the profile at that wavelength (where a detector finds the
    channel's image, to first order): ``channels`` is [(name, wavelengths_nm, signal)], signal = the film band's
    weight times the illuminant."""
    lo = min(float(wl[np.asarray(w) > 1e-3 * np.max(w)].min()) for _, wl, w in channels)
    hi = max(float(wl[np.asarray(w) > 1e-3 * np.max(w)].max()) for _, wl, w in channels)
    grid = np.arange(lo, hi + 0.5 * CHANNEL_STEP_NM, CHANNEL_STEP_NM)
    per = [(cam.radial_profile(wavelength_nm=float(wl)), cam.centroid_profile(wavelength_nm=float(wl)))
           for wl in grid]
    out = {}
    for name, wl, w in channels:
        s = np.interp(grid, wl, w)
        s = s / s.sum()
        mean = lambda k: (per[0][k][0], sum(si * p[k][1] for si, p in zip(s, per)))  # noqa: E731
        out[name] = (mean(0), mean(1))
    return out


def plot_fits(result: dict, path: Path) -> None:
    """lens_models.png: each model's largest residual against the distance from the image centre (log scale),
    the NEEDS_PX line: where in the image each model fails this lens."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
    for f in result["fits"]:
        ax.semilogy(f["ring_outer_radius_px"], np.maximum(f["ring_residual_max_px"], 1e-6), "o-", label=f["model"])
    ax.axhline(result["needs_below_px"], color="k", ls="--", lw=0.8, label=f"{result['needs_below_px']} px")
    ax.set_xlabel("distance from the image centre (outer edge of the ring), px")
    ax.set_ylabel("largest residual in the ring, px")
    ax.set_title(f"{result['lens']}: each model fitted to the lens's ray map", fontsize=9)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(truth_dir: Path, cam: FittedRadialLens, channels=None) -> dict:
    """truth/lens_models.json (every model's fit to the ray map; lens_models.png: where each fails) and
    truth/ray_map.exr: per pixel the chief ray
    (ray.X, ray.Y) and the blur's centroid (centroid.X, centroid.Y) at the design wavelength, and for a dispersive
    lens the same per sensor channel (``channels`` as in ``channel_profiles``: R.ray.X, R.centroid.X, ...)."""
    import OpenEXR

    result = fit_all(cam)
    (truth_dir / "lens_models.json").write_text(json.dumps(result, indent=1) + "\n")
    plot_fits(result, truth_dir / "lens_models.png")
    w, h = cam.resolution
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    maps = {"ray": cam.radial_profile(), "centroid": cam.centroid_profile()}
    if getattr(cam, "prescription", None) is not None:   # a real lens's chief rays depend on the distance
        maps["infinity.ray"] = cam.radial_profile(at_infinity=True)
    if channels and cam.dispersive:
        for name, (chief, centroid) in channel_profiles(cam, channels).items():
            maps[f"{name}.ray"], maps[f"{name}.centroid"] = chief, centroid
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "truthRay": cam.ray_description.format(wavelength=result["design_wavelength_nm"],
                                                     focus=cam.focus_distance_m),
              "truthCentroid": "centroid.*: the centroid of the blur, where the rays that reach the pixel centre "
                               "come from on that plane, weighted by their share of its irradiance",
              "truthInfinity": "infinity.ray.*: the chief ray of an object at infinity (its direction)"
                               if "infinity.ray" in maps else "the lens's rays do not depend on the distance",
              "truthChannels": ("C.ray.*, C.centroid.*: the same for sensor channel C, the channel's signal-weighted "
                                f"mean over wavelengths {CHANNEL_STEP_NM:g} nm apart") if any(
                                    "." in k and not k.startswith("infinity") for k in maps) else
                               "the lens does not disperse: every channel's map is the design wavelength's",
              "cameraFrame": "OpenCV camera frame: x right, y down, z forward; origin " + cam.origin_description,
              "units": "*.X = X / Z, *.Y = Y / Z (normalised image coordinates, dimensionless)"}
    pixels = {}
    for stem, profile in maps.items():
        x, y = ray_map(cam, u, v, profile)
        pixels[f"{stem}.X"] = np.ascontiguousarray(x, np.float32)
        pixels[f"{stem}.Y"] = np.ascontiguousarray(y, np.float32)
    OpenEXR.File(header, pixels).write(str(truth_dir / "ray_map.exr"))
    return result
