"""A lens from lensfun's database [1] on the thin-lens camera (the fast path): its measured distortion, lateral
colour (TCA) and vignetting, in lensfun's own conventions, so that lensfun's correction of a rendered image undoes
exactly what the render applied.

Coordinates (lensfun 0.3, libs/lensfun/modifier.cpp, lfModifier::lfModifier): the origin is the image centre. For
distortion and TCA the unit of the radius r is half the short side of the calibration sensor,

    U = 21.633 mm / (c_cal sqrt(a^2 + 1))          (21.633 mm: half the 36 x 24 mm diagonal; c_cal the calibration's
                                                    crop factor, a its aspect ratio: 3:2 unless the database says)

and for vignetting half its diagonal, U_v = 21.633 mm / c_cal. lensfun measures an image between its outer pixel
centres, so a W x H image of pitch p is, for lensfun, a sensor of crop factor 43.267 mm / (p hypot(W - 1, H - 1))
(``crop_factor_for_lensfun``); with that, U and U_v are fixed lengths on the sensor, as the models need.

Distortion, undistorted radius r_u (an ideal pinhole's) to distorted r_d (where the lens images it):

    poly3    r_d = r_u (1 - k1 + k1 r_u^2)
    poly5    r_d = r_u (1 + k1 r_u^2 + k2 r_u^4)
    ptlens   r_d = r_u (a r_u^3 + b r_u^2 + c r_u + 1 - a - b - c)

each r_d = r_u sum_i c_i r_u^i, i = 0..4 (``radial_coefficients``), inverted by Newton's method (a fixed number of
steps, so the same code runs in the camera plugin's kernel). TCA: the red and blue images against the green one,
both at distorted positions, r_c = r_g (b_c r_g^2 + c_c r_g + v_c) (poly3), r_c = v_c r_g (linear). A spectral
renderer needs it per wavelength: the relative scale is interpolated in wavelength by the parabola through the
blue, green and red channels' centroid wavelengths (``TCA_WAVELENGTHS_NM``; outside them it is held at the end
values), so a channel recorded by a sensor like the calibrating camera's is scaled, to first order, as lensfun
measured. Vignetting (pa, the model of Hugin's calibrations [2]): relative illumination at distorted radius r
(unit U_v), V = 1 + k1 r^2 + k2 r^4 + k3 r^6; lensfun corrects by dividing by it. It was measured on photographs,
so it holds all of the lens's fall-off: it replaces the thin lens's cos^4 / det J rather than multiplying it.

[1] lensfun, https://lensfun.github.io, database and libs/lensfun (modifier.cpp, mod-coord.cpp, mod-subpix.cpp,
    mod-color.cpp), read through lensfunpy (https://github.com/letmaik/lensfunpy).
[2] P. d'Angelo, "Radiometric alignment and vignetting calibration", ICVS 2007 (Hugin's vignetting model).
"""
from __future__ import annotations

import difflib
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .real_lens import FittedRadialLens, fit_radial_truth
from .thin_lens import ThinLensCamera

FULL_FRAME_HALF_DIAGONAL_M = math.hypot(36.0, 24.0) / 2 * 1e-3
NEWTON_STEPS = 8        # fixed count; tests/optics/test_lensfun.py shows < 1e-9 of the radius for the tested lenses
# Signal-weighted centroid wavelengths (nm) of the blue, green and red channels of camsim's default sensor (the
# measured Nikon D5100 sensitivities, NPL) under D65, standing in for the calibrating camera's
# (tests/optics/test_lensfun.py recomputes them).
TCA_WAVELENGTHS_NM = (473.0, 530.0, 597.0)


@dataclass(frozen=True)
class LensfunProfile:
    """One lens of lensfun's database, its calibration interpolated at one focal length, f-number and distance."""

    maker: str
    model: str
    crop_factor: float                # of the calibration sensor
    aspect_ratio: float               # of the calibration sensor, long over short side
    focal_length_mm: float
    f_number: float
    distance_m: float
    distortion_model: str | None      # poly3, poly5, ptlens
    distortion_terms: tuple[float, ...] = ()
    tca_model: str | None = None      # linear, poly3
    tca_terms: tuple[float, ...] = ()  # lensfun's order: vr, vb, cr, cb, br, bb
    vignetting_terms: tuple[float, float, float] | None = None   # pa: k1, k2, k3

    @property
    def unit_m(self) -> float:
        """U: lensfun's unit radius for distortion and TCA on the sensor (half the calibration's short side)."""
        return FULL_FRAME_HALF_DIAGONAL_M / (self.crop_factor * math.hypot(self.aspect_ratio, 1.0))

    @property
    def vignetting_unit_m(self) -> float:
        """U_v: lensfun's unit radius for vignetting (half the calibration sensor's diagonal)."""
        return FULL_FRAME_HALF_DIAGONAL_M / self.crop_factor

    def coefficients(self) -> tuple[float, ...]:
        """(c0 .. c4) of r_d = r_u sum c_i r_u^i in lensfun's unit (identity without distortion data)."""
        return radial_coefficients(self.distortion_model, self.distortion_terms)

    def tca_channel(self, channel: str) -> tuple[float, float, float]:
        """(v, c, b) of r_c = r_g (v + c r_g + b r_g^2) for channel 'R' or 'B' ((1, 0, 0) without TCA data)."""
        if self.tca_model is None:
            return (1.0, 0.0, 0.0)
        i = 0 if channel == "R" else 1
        t = self.tca_terms
        return (t[i], 0.0, 0.0) if self.tca_model == "linear" else (t[i], t[2 + i], t[4 + i])

    def record(self) -> dict:
        return {"maker": self.maker, "model": self.model, "calibration_crop_factor": self.crop_factor,
                "calibration_aspect_ratio": self.aspect_ratio, "interpolated_at": {
                    "focal_length_mm": self.focal_length_mm, "f_number": self.f_number, "distance_m": self.distance_m},
                "distortion": None if self.distortion_model is None else
                {"model": self.distortion_model, "terms": list(self.distortion_terms)},
                "tca": None if self.tca_model is None else {"model": self.tca_model, "terms": list(self.tca_terms)},
                "vignetting": None if self.vignetting_terms is None else
                {"model": "pa", "terms": list(self.vignetting_terms)},
                "unit_mm": self.unit_m * 1e3, "vignetting_unit_mm": self.vignetting_unit_m * 1e3}


def radial_coefficients(model: str | None, terms) -> tuple[float, float, float, float, float]:
    """lensfun's distortion models as r_d = r_u (c0 + c1 r_u + c2 r_u^2 + c3 r_u^3 + c4 r_u^4)."""
    if model is None:
        return (1.0, 0.0, 0.0, 0.0, 0.0)
    if model == "poly3":
        k1 = terms[0]
        return (1.0 - k1, 0.0, k1, 0.0, 0.0)
    if model == "poly5":
        return (1.0, 0.0, terms[0], 0.0, terms[1])
    if model == "ptlens":
        a, b, c = terms[:3]
        return (1.0 - a - b - c, c, b, a, 0.0)
    raise ValueError(f"lensfun distortion model {model!r} is not one of poly3, poly5, ptlens")


def scaled(coefficients, scale: float) -> tuple[float, ...]:
    """The same map in a unit ``scale`` times smaller (r' = r / scale): c_i' = c_i scale^i."""
    return tuple(c * scale ** i for i, c in enumerate(coefficients))


def radial_factor(r, c):
    """sum_i c_i r^i = r_d / r_u (Horner; arithmetic only, for numpy and Dr.Jit)."""
    return c[0] + r * (c[1] + r * (c[2] + r * (c[3] + r * c[4])))


def radial(r, c):
    """r_d = r sum_i c_i r^i."""
    return r * radial_factor(r, c)


def radial_derivative(r, c):
    """d/dr of ``radial``: sum_i (i + 1) c_i r^i."""
    return c[0] + r * (2.0 * c[1] + r * (3.0 * c[2] + r * (4.0 * c[3] + r * 5.0 * c[4])))


def radial_inverse(r_d, c, steps: int = NEWTON_STEPS):
    """r with ``radial(r, c)`` = r_d: ``steps`` Newton iterations from r_d / c0."""
    r = r_d * (1.0 / c[0])
    for _ in range(steps):
        r = r - (radial(r, c) - r_d) / radial_derivative(r, c)
    return r


def lagrange_weights(wavelength_nm):
    """Weights (blue, green, red) of the parabola through TCA_WAVELENGTHS_NM at the wavelength (arithmetic only;
    clamp the wavelength to the blue..red span first)."""
    lb, lg, lr = TCA_WAVELENGTHS_NM
    lam = wavelength_nm
    return ((lam - lg) * (lam - lr) / ((lb - lg) * (lb - lr)), (lam - lb) * (lam - lr) / ((lg - lb) * (lg - lr)),
            (lam - lb) * (lam - lg) / ((lr - lb) * (lr - lg)))


def tca_blend(wavelength_nm, blue, red, clip):
    """(v, c, b) of the image at ``wavelength_nm`` against the green one: the parabola in wavelength through
    ``blue`` (at TCA_WAVELENGTHS_NM[0]), green (1, 0, 0) and ``red``, the wavelength held to the blue..red span by
    ``clip`` (np.clip or dr.clip: numpy and the kernel share it)."""
    lb, _, lr = TCA_WAVELENGTHS_NM
    w = lagrange_weights(clip(wavelength_nm, lb, lr))
    return tuple(w[0] * b + w[1] * g + w[2] * r for b, g, r in zip(blue, (1.0, 0.0, 0.0), red))


def tca_coefficients(profile: LensfunProfile, wavelength_nm):
    """``tca_blend`` of the profile's blue and red terms (numpy)."""
    return tca_blend(np.asarray(wavelength_nm, np.float64), profile.tca_channel("B"), profile.tca_channel("R"),
                     np.clip)


def relative_illumination(r_v, k):
    """V = 1 + k1 r^2 + k2 r^4 + k3 r^6 (lensfun's pa model; r in U_v)."""
    r2 = r_v * r_v
    return 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2]))


def crop_factor_for_lensfun(pixel_pitch_m: float, resolution) -> float:
    """The crop factor to give lensfun for a W x H image of square pixels of this pitch (its diagonal measured
    between the outer pixel centres, as lensfun does)."""
    w, h = resolution
    return 2 * FULL_FRAME_HALF_DIAGONAL_M / (pixel_pitch_m * math.hypot(w - 1, h - 1))


def monotone_error(c, r_max: float) -> str | None:
    """None if r_d(r_u) rises up to the distorted radius r_max (lensfun's unit), else a one-line reason."""
    r = np.linspace(0.0, 4.0 * r_max / max(c[0], 1e-3) + 1.0, 40001)
    rd, slope = radial(r, c), radial_derivative(r, c)
    rising = slope > 0
    stop = len(r) if rising.all() else int(np.argmin(rising))
    if stop == 0 or rd[:stop].max() < r_max:
        top = 0.0 if stop == 0 else rd[:stop].max()
        return (f"its distortion folds the image over: r_d(r_u) stops rising at r_d = {top:.4f}, inside the image "
                f"(its corner at r_d = {r_max:.4f}, lensfun's units)")
    return None


# --- the database ---------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def _database():
    try:
        import lensfunpy
    except ImportError:
        raise ValueError("camera.lens.lensfun: needs the lensfunpy package (pip install lensfunpy)") from None
    return lensfunpy, lensfunpy.Database()


def _aspect_ratio(lensfunpy, maker: str, model: str, crop: float) -> float:
    """The calibration sensor's aspect ratio from the database files (lensfunpy does not expose it): 1.5 unless
    the lens's entry has an <aspect-ratio>."""
    import xml.etree.ElementTree as ET

    for path in sorted((Path(lensfunpy.__file__).parent / "db_files").glob("*.xml")):
        if model.split(" ")[0] not in path.read_text(encoding="utf-8", errors="replace"):
            continue
        for lens in ET.parse(path).getroot().iter("lens"):
            names = [m.text for m in lens.findall("model")]
            crop_el, ar = lens.find("cropfactor"), lens.find("aspect-ratio")
            if model in names and (lens.findtext("maker") or "") == maker and crop_el is not None \
                    and abs(float(crop_el.text) - crop) < 1e-4 and ar is not None:
                text = ar.text.strip()
                if ":" in text:
                    a, b = (float(v) for v in text.split(":"))
                    return max(a, b) / min(a, b)
                return float(text)
    return 1.5


@functools.lru_cache(maxsize=64)
def lookup(model: str, maker: str | None, focal_length_mm: float, f_number: float, distance_m: float,
           crop_factor: float) -> LensfunProfile:
    """The lens named ``model`` (lensfun's model string, case-insensitive; ``maker`` narrows it) interpolated at
    the camera's settings. Of several calibrations of the same name, the one whose crop factor is nearest the
    camera's. Raises ValueError naming the key at fault."""
    lensfunpy, db = _database()
    want = model.casefold()
    found = [lens for lens in db.lenses if lens.model.casefold() == want
             and (maker is None or lens.maker.casefold() == maker.casefold())]
    if not found:
        close = [] if len(model) > 200 else \
            difflib.get_close_matches(model, sorted({lens.model for lens in db.lenses}), n=3, cutoff=0.5)
        hint = f"; close: {', '.join(repr(c) for c in close)}" if close else ""
        who = f" by {maker!r}" if maker else ""
        shown = model if len(model) <= 80 else model[:77] + "..."
        raise ValueError(f"camera.lens.lensfun: no lens {shown!r}{who} in lensfun's database "
                         f"({len(db.lenses)} lenses){hint}")
    lens = min(found, key=lambda ln: abs(math.log(ln.crop_factor / crop_factor)))
    if lens.type != lensfunpy.LensType.RECTILINEAR:
        kind = lens.type.name.lower().replace("_", " ")
        raise ValueError(f"camera.lens.lensfun: {lens.model!r} is a {kind} lens; the thin-lens camera takes "
                         "rectilinear lenses from lensfun only")
    lo, hi = lens.min_focal, lens.max_focal
    if lo and hi and not (lo * 0.999 <= focal_length_mm <= hi * 1.001):
        span = f"{lo:g} mm" if lo == hi else f"{lo:g}-{hi:g} mm"
        raise ValueError(f"camera.focal_length_mm: {lens.model!r} has a focal length of {span}; got "
                         f"{focal_length_mm:g}")
    if lens.min_aperture and f_number < lens.min_aperture * 0.999:
        raise ValueError(f"camera.f_number: {lens.model!r} opens to f/{lens.min_aperture:g} at most; got "
                         f"{f_number:g}")
    dist = lens.interpolate_distortion(focal_length_mm)
    tca = lens.interpolate_tca(focal_length_mm)
    vig = lens.interpolate_vignetting(focal_length_mm, f_number, distance_m)
    if dist is None and tca is None and vig is None:
        raise ValueError(f"camera.lens.lensfun: {lens.model!r} has no distortion, TCA or vignetting calibration "
                         "in lensfun's database")
    return LensfunProfile(
        maker=lens.maker, model=lens.model, crop_factor=float(lens.crop_factor),
        aspect_ratio=_aspect_ratio(lensfunpy, lens.maker, lens.model, lens.crop_factor),
        focal_length_mm=float(focal_length_mm), f_number=float(f_number), distance_m=float(distance_m),
        distortion_model=None if dist is None else dist.model.name.lower(),
        distortion_terms=() if dist is None else tuple(float(v) for v in dist.terms),
        tca_model=None if tca is None else tca.model.name.lower(),
        tca_terms=() if tca is None else tuple(float(v) for v in tca.terms),
        vignetting_terms=None if vig is None else tuple(float(v) for v in vig.terms[:3]))


# --- the camera -----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LensfunCamera(FittedRadialLens, ThinLensCamera):
    """The thin-lens camera with a lensfun lens's measured distortion, TCA and vignetting: ``lensfun`` (the model
    name) and ``lensfun_maker`` give the lens, ``profile`` its calibration looked up at the camera's focal length,
    f-number and focus distance. The kernel applies the profile itself; K and
    ``distortion`` are the truth's fit of OpenCV's radial model to the profile's distortion (the green image),
    labelled as a fit, with its residual."""

    lensfun: str | None = None
    lensfun_maker: str | None = None
    # derived in __post_init__, but a field: the render-cache key (camsim.keys) holds the calibration itself, so a
    # new lensfun database re-renders
    profile: LensfunProfile | None = field(default=None, init=False)

    def __post_init__(self):
        if self.lensfun is None:
            raise ValueError("LensfunCamera needs a lens (lensfun's model name)")
        if self.glass is not None or self.lateral_ca_per_100nm or self.vignetting_stop_m is not None \
                or self.fisheye is not None:
            raise ValueError("camera.lens: a lensfun lens has its own distortion, colour and vignetting; glass, "
                             "lateral CA, a vignetting stop or a fisheye cannot be added to it")
        px, py = self.pixel_pitch_m
        if abs(px - py) > 1e-9 * px:
            raise ValueError("camera.pixel_pitch_um: lensfun's models are for square pixels; got "
                             f"[{px * 1e6:g}, {py * 1e6:g}]")
        # looked up again whenever a setting changes (dataclasses.replace in the studies): vignetting depends on all
        object.__setattr__(self, "profile", lookup(
            self.lensfun, self.lensfun_maker, self.focal_length_m * 1e3, self.f_number, self.focus_distance_m,
            crop_factor_for_lensfun(px, self.resolution)))
        r_max = self.corner_radius_m()
        for what, c in (("distortion", self.profile.coefficients()),
                        *((f"TCA ({ch})", self.profile.tca_channel(ch) + (0.0, 0.0)) for ch in "RB")):
            problem = monotone_error(c, r_max / self.profile.unit_m)
            if problem:
                raise ValueError(f"camera.lens.lensfun: {self.profile.model!r} at {self.focal_length_m * 1e3:g} mm: "
                                 f"{what}: " + problem)
        r = np.linspace(0.0, r_max, 400)[1:]
        # lensfun's lens is rectilinear: OpenCV's radial model, whatever it leaves (a Kannala-Brandt fit to the
        # narrow field of a long lens takes huge coefficients that throw points outside the image anywhere)
        self._adopt(fit_radial_truth(self, r, self.undistorted_radius(r), f"lensfun's {self.profile.model} "
                                     "distortion", fisheye=False))

    @classmethod
    def for_camera(cls, base: ThinLensCamera, model: str, maker: str | None = None) -> "LensfunCamera":
        return cls(**{f: getattr(base, f) for f in base.__dataclass_fields__}, lensfun=model, lensfun_maker=maker)

    def undistorted_radius(self, film_radius_m, wavelength_nm: float | None = None):
        """Normalised radius x = tan(field angle) of the ray whose image lies at ``film_radius_m``: the green image
        (no TCA) by default, else the image at ``wavelength_nm`` (TCA inverted first)."""
        u = self.profile.unit_m
        r = np.asarray(film_radius_m, np.float64) / u
        if wavelength_nm is not None and self.profile.tca_model is not None:
            r = radial_inverse(r, tca_coefficients(self.profile, wavelength_nm) + (0.0, 0.0))
        return radial_inverse(r, self.profile.coefficients()) * u / self.image_distance_m

    def radial_profile(self, samples: int = 600, wavelength_nm: float | None = None):
        """(film radii r, m, and the normalised radius x(r) of the ray imaged there)."""
        r = np.linspace(0.0, self.film_radius_m(), samples)
        return r, self.undistorted_radius(r, wavelength_nm)

    # a thin lens images the focus plane sharply: every ray from a film point meets it where the chief ray does
    centroid_profile = radial_profile

    @property
    def dispersive(self) -> bool:
        return self.profile.tca_model is not None

    def relative_illumination(self, film_radius_m) -> np.ndarray:
        """E(r) / E(0): lensfun's measured V (what the kernel renders), or the thin lens's without one."""
        if self.profile.vignetting_terms is None:
            return super().relative_illumination(film_radius_m)
        return relative_illumination(np.asarray(film_radius_m, np.float64) / self.profile.vignetting_unit_m,
                                     self.profile.vignetting_terms)

    @property
    def lens_name(self) -> str:
        p = self.profile
        return f"lensfun: {p.model}" if p.model.casefold().startswith(p.maker.casefold()) else \
            f"lensfun: {p.maker} {p.model}"

    @property
    def design_wavelength_nm(self) -> float:
        return TCA_WAVELENGTHS_NM[1]

    ray_description = "the ray imaged at each pixel centre by lensfun's distortion (green image, {wavelength:.0f} " \
                      "nm), from the thin lens's centre, where it meets the plane at the focus distance {focus:g} m"
    origin_description = "the thin lens's centre"

    def kernel_properties(self) -> dict:
        """The profile in the camera plugin's units (film point / d_1): ``lensfun_distortion`` a0..a4 of
        x_d = x sum a_i x^i, ``lensfun_tca_r`` / ``_b`` (v, c, b) of x_c = x_g (v + c x_g + b x_g^2),
        ``lensfun_vignetting`` k1..k3 of V = 1 + k1 x_d^2 + k2 x_d^4 + k3 x_d^6 (see the module doc)."""
        p, d1 = self.profile, self.image_distance_m
        join = lambda values: ",".join(f"{float(v):.17g}" for v in values)  # noqa: E731
        props = {}
        if p.distortion_model is not None:
            props["lensfun_distortion"] = join(scaled(p.coefficients(), d1 / p.unit_m))
        if p.tca_model is not None:
            for ch in "RB":
                props[f"lensfun_tca_{ch.lower()}"] = join(scaled(p.tca_channel(ch), d1 / p.unit_m))
        if p.vignetting_terms is not None:
            t2 = (d1 / p.vignetting_unit_m) ** 2
            props["lensfun_vignetting"] = join(k * t2 ** (i + 1) for i, k in enumerate(p.vignetting_terms))
        return props

    def lens_record(self) -> dict:
        record = super().lens_record()
        record["lensfun"] = {**self.profile.record(), "fit": {k: v for k, v in self.fit.items() if k != "f_m"}}
        return record
