"""A camera with a real lens: the prescription (camsim.optics.prescription) scaled to the configured focal length,
stopped to the f-number and focused at the focus distance, and the pinhole model that fits its real chief rays.

The camera's origin is the centre of the paraxial entrance pupil (the projection centre of the pinhole model);
the film lies ``film_distance_m`` behind it. Truth for calibration: the real chief ray of each film radius r (the
ray from the film point through the stop's centre, traced out of the lens) reaches the plane at the focus distance
at radius rho from the axis; seen from the camera's origin it has the normalised radius x = rho / Z. The truth's
K and distortion are the least-squares fit of OpenCV's radial model to r(x) over the image,

    r / p = f_px x (1 + k1 x^2 + k2 x^4 + k3 x^6)        (linear in f_px, f_px k1, f_px k2, f_px k3)

weighted by how often each radius occurs among the pixels, or, where that leaves more than 0.05 px and the
Kannala-Brandt model r / p = f_px theta (1 + k1 theta^2 + ... + k4 theta^8), theta = atan(x), fits better (a
fisheye), that one; labelled as a fit, with its residual in pixels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import raytrace
from .prescription import DESIGN_WAVELENGTH_NM, Prescription
from .thin_lens import ThinLensCamera


def chief_ray_map(lens: Prescription, film_radius_m, object_distance_m: float,
                  wavelength_nm: float = DESIGN_WAVELENGTH_NM, iterations: int = 40):
    """For film points at radii ``film_radius_m`` (on the +x axis of the film), the real chief ray (through the
    stop's centre, found by the secant method on the point it aims at on the last surface's plane) traced out of
    the lens, and where it meets the plane ``object_distance_m`` in front of the entrance pupil: returns
    (normalised radius rho / Z seen from the entrance pupil's centre, alive). Lens coordinates as in
    camsim.optics.raytrace; the image is inverted, so a film point at +r looks toward -x."""
    r = np.atleast_1d(np.asarray(film_radius_m, float))
    geom = raytrace.Geometry.of(lens)
    k = lens.stop_index
    z = lens.vertices_m()
    behind = geom.part(k, open_apertures=True)
    n = list(lens.indices(wavelength_nm))

    def stop_x(aim):
        o, d = raytrace.film_rays(geom, (r, 0.0), (aim, 0.0))
        (x, _, _), _, _ = raytrace.trace(behind, o, d, n[k:], np.ones(r.shape, bool), backward=True)
        return x

    # paraxial start: toward the exit pupil's centre
    fo = lens.first_order(wavelength_nm)
    z_xp = z[-1] + fo.exit_pupil_m
    a0 = r * (1 - (geom.film_z - z[-1]) / (geom.film_z - z_xp))
    a1 = a0 + 1e-6
    f0, f1 = stop_x(a0), stop_x(a1)
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            step = np.where(f1 != f0, f1 * (a1 - a0) / (f1 - f0), 0.0)
            a0, f0 = a1, f1
            trial = a1 - step
            f_trial = stop_x(trial)
            lost = ~np.isfinite(f_trial)          # overshot into a miss: half the step instead
            trial = np.where(lost, a1 - 0.5 * step, trial)
            f_trial = np.where(lost, stop_x(trial), f_trial)
            a1, f1 = trial, f_trial
            if np.all(np.abs(f1) < 1e-12):
                break
        (ox, _, oz), (dx, _, dz), alive, _ = raytrace.rear_rays(lens, (r, 0.0), (a1, 0.0), wavelength_nm)
        z_plane = z[0] + fo.entrance_pupil_m - object_distance_m   # lens z of the object plane
        t = (z_plane - oz) / dz
        rho = -(ox + t * dx)                                         # the inverted image: +r looks toward -x
        # it must leave toward the object and reach the plane in front (not a ray turned past 90 degrees)
        alive = alive & np.isfinite(rho) & (np.abs(f1) < 1e-9) & (dz < 0) & (t > 0)
    return rho / object_distance_m, alive


def centroid_map(lens: Prescription, film_radius_m, object_distance_m: float,
                 wavelength_nm: float = DESIGN_WAVELENGTH_NM, grid: int = 32):
    """For film points at radii ``film_radius_m`` (+x axis): the centroid of the blur, where the rays that reach the
    film point come from on the plane ``object_distance_m`` in front of the entrance pupil, each weighted by its
    share of the film irradiance (alive cos^4 / dz^2 over the last surface's plane, ``raytrace.rear_rays``),
    sampled on a ``grid`` x ``grid`` midpoint grid of the passing box (``raytrace.passing_boxes``); normalised as
    x = X / Z like ``chief_ray_map`` (the centroid's y is 0 by symmetry). NaN where no ray passes."""
    r = np.atleast_1d(np.asarray(film_radius_m, float))
    boxes = raytrace.passing_boxes(lens, r, wavelength_nm)
    s = (np.arange(grid) + 0.5) / grid
    gx = boxes[:, 0, None, None] + s[None, :, None] * (boxes[:, 2] - boxes[:, 0])[:, None, None]
    gy = boxes[:, 1, None, None] + s[None, None, :] * (boxes[:, 3] - boxes[:, 1])[:, None, None]
    (ox, _, oz), (dx, _, dz), alive, w = raytrace.rear_rays(lens, (r[:, None, None], 0.0), (gx, gy), wavelength_nm)
    z_plane = lens.vertices_m()[0] + lens.first_order(wavelength_nm).entrance_pupil_m - object_distance_m
    with np.errstate(all="ignore"):
        t = (z_plane - oz) / dz
        x = -(ox + t * dx)                                           # the inverted image, as chief_ray_map
        w = np.where(alive & np.isfinite(x) & (dz < 0) & (t > 0), w, 0.0)
        return (w * np.nan_to_num(x)).sum((1, 2)) / w.sum((1, 2)) / object_distance_m


def fit_radial(t, r_px, weight, terms: int):
    """Weighted least squares of r_px = f (t + c1 t^3 + c2 t^5 + ...), ``terms`` coefficients f, f c1, ...:
    (f, c1, c2, ...). OpenCV's radial model with t = x (x the normalised radius), Kannala-Brandt with
    t = theta = atan(x)."""
    a = np.stack([t ** (2 * i + 1) for i in range(terms)], 1) * np.sqrt(weight)[:, None]
    c, *_ = np.linalg.lstsq(a, r_px * np.sqrt(weight), rcond=None)
    return (c[0], *(c[1:] / c[0]))


FAR_M = 1e9   # "infinity" for the chief-ray map: x = rho / Z is the direction's tangent to 1e-16
BROWN_GOOD_PX = 0.05   # the truth keeps OpenCV's radial model unless it leaves more than this and K-B fits better


def fit_radial_truth(cam: ThinLensCamera, r, x, what: str, fisheye: bool = True) -> dict:
    """The truth's K and distortion: OpenCV's radial model (k1 k2 k3) fitted to the radial map film radius r (m)
    -> normalised radius x, weighted by how often each radius occurs among the pixels, or (``fisheye``) Kannala-
    Brandt where that leaves more than BROWN_GOOD_PX and K-B fits better; labelled as a fit of ``what``, with its
    residual."""
    r_max = cam.corner_radius_m()
    w, h = cam.resolution
    cx, cy = cam.principal_point_px
    v, u = np.mgrid[0:h:max(1, h // 200), 0:w:max(1, w // 200)]
    radii = np.hypot((u - cx) * cam.pixel_pitch_m[0], (v - cy) * cam.pixel_pitch_m[1]).ravel()
    radii = np.append(radii, r_max)   # the corner pixels' own corners: where the residual is largest
    weight = np.histogram(radii, bins=np.concatenate([[0.0], 0.5 * (r[1:] + r[:-1]), [r_max]]))[0] + 1e-3
    pitch = cam.pixel_pitch_m[0]
    inside = r <= radii.max()
    fits = {}
    for name, t, terms in (("k1k2k3", x, 4), ("kannala_brandt", np.arctan(x), 5)):
        f, *c = fit_radial(t, r / pitch, weight, terms)
        res = f * t * (1 + sum(ci * t ** (2 * i + 2) for i, ci in enumerate(c))) - r / pitch
        fits[name] = {"model": f"{name} fit to {what}", "f_m": float(f * pitch),
                      "coefficients": [float(v) for v in c],
                      "residual_rms_px": float(np.sqrt(np.average(res ** 2, weights=weight))),
                      "residual_max_px": float(np.abs(res[inside]).max())}
    brown, kb = fits["k1k2k3"], fits["kannala_brandt"]
    fisheye = fisheye and brown["residual_max_px"] > BROWN_GOOD_PX and kb["residual_max_px"] < brown["residual_max_px"]
    return {**(kb if fisheye else brown), "other": {k: v["residual_max_px"] for k, v in fits.items()
                                                   if v is not (kb if fisheye else brown)}}


class FittedRadialLens:
    """K and distortion of a camera whose truth is the fit (``fit_radial_truth``) to its radial ray map: the
    fitted focal length in K, the fitted coefficients as ``distortion`` or ``fisheye``."""

    def _adopt(self, fit: dict) -> None:
        object.__setattr__(self, "fit", fit)
        c = fit["coefficients"]
        if fit["model"].startswith("kannala_brandt"):
            object.__setattr__(self, "fisheye", tuple(c))
            object.__setattr__(self, "distortion", (0.0,) * 5)
        else:
            object.__setattr__(self, "fisheye", None)
            object.__setattr__(self, "distortion", (c[0], c[1], 0.0, 0.0, c[2]))

    @property
    def K(self) -> np.ndarray:
        cx, cy = self.principal_point_px
        f = self.fit["f_m"]
        return np.array([[f / self.pixel_pitch_m[0], 0.0, cx], [0.0, f / self.pixel_pitch_m[1], cy], [0, 0, 1.0]])

    def film_radius_m(self) -> float:
        """The largest distance of a pixel's corner from the optical axis (``corner_radius_m``)."""
        return self.corner_radius_m()

    def ray_map(self, u, v, profile=None):
        """Normalised (x, y) of the ray imaged at pixels (u, v) (OpenCV pixel coordinates): the radial profile
        (``radial_profile``, or the one given) interpolated at each pixel's film radius, along its azimuth."""
        r_tab, x_tab = self.radial_profile() if profile is None else profile
        cx, cy = self.principal_point_px
        dx = (np.asarray(u, float) - cx) * self.pixel_pitch_m[0]
        dy = (np.asarray(v, float) - cy) * self.pixel_pitch_m[1]
        scale = np.interp(np.hypot(dx, dy), r_tab[1:], x_tab[1:] / r_tab[1:], left=x_tab[1] / r_tab[1])
        return dx * scale, dy * scale


@dataclass(frozen=True)
class RealLensCamera(FittedRadialLens, ThinLensCamera):
    """The thin-lens camera's sensor and settings (focal length, f-number, focus distance: the sensor's camera
    equation G and the nominal depth of field keep their thin-lens meaning) behind a real lens: ``design`` scaled
    to the focal length, stopped to the f-number and focused at the focus distance (``prescription``, made again
    whenever a setting changes, e.g. by dataclasses.replace), with K and ``distortion`` from the fit of its chief
    rays (``fit``)."""

    design: Prescription | None = None

    def __post_init__(self):
        if self.design is None:
            raise ValueError("RealLensCamera needs a design (a Prescription)")
        if self.pinhole or self.glass is not None or self.lateral_ca_per_100nm or self.vignetting_stop_m is not None:
            raise ValueError("camera.lens: the real lens has its own aperture, dispersion and vignetting; a pinhole, "
                             "glass, lateral CA or vignetting stop cannot be added to it")
        lens = self.design.scaled(self.focal_length_m).stopped_to(self.f_number).focused(self.focus_distance_m)
        object.__setattr__(self, "prescription", lens)
        self._adopt(self._fit())

    @classmethod
    def for_camera(cls, base: ThinLensCamera, design: Prescription) -> "RealLensCamera":
        return cls(**{f: getattr(base, f) for f in base.__dataclass_fields__}, design=design)

    @property
    def working_f_number(self) -> float:
        """The real lens's: 1 / (2 |u'|) of the paraxial marginal ray from the focused object (diffraction)."""
        return self.prescription.working_f_number(self.focus_distance_m)

    @property
    def film_distance_m(self) -> float:
        """From the entrance pupil's centre (the camera's origin) to the film."""
        p = self.prescription
        return p.length_m + p.back_distance_m - p.first_order().entrance_pupil_m

    def _fit(self) -> dict:
        """Fit OpenCV's radial model to the chief rays at the focus distance (see the module doc)."""
        r_max = self.film_radius_m()
        r = np.linspace(0.0, r_max, 400)[1:]
        x, alive = chief_ray_map(self.prescription, r, self.focus_distance_m - self.film_distance_m)
        if not np.all(alive):
            lost = r[~alive].min()
            raise ValueError(f"camera.lens: no chief ray reaches the film beyond {lost * 1e3:.2f} mm from the axis "
                             f"(the image's corners are {r_max * 1e3:.2f} mm out): the lens does not cover this "
                             f"sensor; use a smaller camera.resolution or pixel pitch, or a longer focal length")
        return fit_radial_truth(self, r, x, "the real chief rays at the focus distance")

    def radial_profile(self, samples: int = 600, wavelength_nm: float | None = None, at_infinity: bool = False):
        """(film radii r, m, and the normalised radius x(r) of the chief ray at the focus distance, or with
        ``at_infinity`` of an object at infinity: its direction's tangent), at ``wavelength_nm`` (default the
        design wavelength)."""
        r = np.linspace(0.0, self.film_radius_m(), samples)
        x = np.zeros_like(r)
        distance = FAR_M if at_infinity else self.focus_distance_m - self.film_distance_m
        x[1:], alive = chief_ray_map(self.prescription, r[1:], distance, wavelength_nm or DESIGN_WAVELENGTH_NM)
        if not alive.all():
            raise ValueError("camera.lens: a chief ray does not reach the film inside the image")
        return r, x

    def centroid_profile(self, samples: int = 150, wavelength_nm: float | None = None):
        """(film radii r, m, and the normalised radius of the blur's centroid at the focus distance,
        ``centroid_map`` on a 64 x 64 grid: within 0.01 px of a 128 x 128 one on the double Gauss at f/2.8)."""
        r = np.linspace(0.0, self.film_radius_m(), samples)
        x = np.zeros_like(r)
        x[1:] = centroid_map(self.prescription, r[1:], self.focus_distance_m - self.film_distance_m,
                             wavelength_nm or DESIGN_WAVELENGTH_NM, grid=64)
        return r, x

    @property
    def dispersive(self) -> bool:
        return any(s.glass is not None and math.isfinite(s.glass.v_d) for s in self.prescription.surfaces)

    def relative_illumination(self, film_radius_m) -> np.ndarray:
        """E(r) / E(0) through the lens (``raytrace.film_irradiance_per_radiance``, a 200 x 200 grid; mechanical
        vignetting included), at the design wavelength."""
        r = np.atleast_1d(np.asarray(film_radius_m, np.float64))
        e = raytrace.film_irradiance_per_radiance(self.prescription, np.r_[0.0, r], grid=200)
        return e[1:] / e[0]

    @property
    def lens_name(self) -> str:
        return self.prescription.name

    @property
    def design_wavelength_nm(self) -> float:
        return self.prescription.first_order().wavelength_nm

    ray_description = "the real chief ray of each pixel centre (through the stop's centre, design wavelength " \
                      "{wavelength:.2f} nm), seen from the entrance pupil's centre where it meets the plane at the " \
                      "focus distance {focus:g} m"
    origin_description = "the entrance pupil's centre"

    def lens_record(self) -> dict:
        record = super().lens_record()
        p = self.prescription
        fo = p.first_order()
        record["real_lens"] = {
            "prescription": p.name, "source": p.source, "efl_mm": float(fo.efl_m * 1e3),
            "entrance_pupil_diameter_mm": float(fo.entrance_pupil_diameter_m * 1e3), "f_number": float(fo.f_number),
            "working_f_number": float(self.working_f_number), "film_distance_mm": float(self.film_distance_m * 1e3),
            "fit": {k: v for k, v in self.fit.items() if k != "f_m"}}
        return record
