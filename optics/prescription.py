"""Real lenses: a multi-element prescription, read from the formats lens designers publish, and its first-order
(paraxial) optics.

A prescription is a list of refracting surfaces from the object side to the film (lengths in metres here, in
millimetres in every file format):

* ``radius_m``: signed radius of curvature R (c = 1/R; 0 in a file, or inf here, is a plane). R > 0: the centre
  of curvature lies towards the film (the optical designer's convention, light travelling left to right);
* ``thickness_m``: axial distance to the next surface (the last surface's is the back focal distance to the film,
  set by focusing);
* ``glass``: the medium after the surface (None: air);
* ``semi_aperture_m``: clear radius; a ray outside it is blocked (mechanical vignetting);
* ``stop``: the aperture stop (a plane in air; its radius is set from the f-number).

First-order optics (paraxial, ray-transfer matrices in reduced angles n u [1, ch. 2-3]): refraction at curvature c
between indices n and n' is [[1, 0], [-(n' - n) c, 1]], transfer over t in index n is [[1, t / n], [0, 1]]; the
system matrix [[A, B], [C, D]] from the first surface to the last gives

    EFL = -1 / C,  BFL = -A / C (last surface to the rear focal point),  FFL = D / C ... (sign: see below)
    entrance pupil: the stop imaged by the surfaces before it, at B_f / A_f behind the first surface, radius r_s / A_f
    exit pupil: the stop imaged by the surfaces after it, at -B_r / D_r behind the last surface, radius r_s / |D_r|

where [[A_f, B_f], [C_f, D_f]] runs from the first surface to the stop and [[A_r, B_r], [C_r, D_r]] from the stop
to the last surface. f-number N = EFL / EPD at infinity; working f-number N_w = 1 / (2 |u'|) of the paraxial
marginal ray from the on-axis object point at the focus distance.

Focusing moves the whole lens (unit focusing): the last thickness t_b is the paraxial image distance of an
object at the focus distance s measured from the film plane (the distance scale of a real lens), so
s = s_o + T + t_b with T the lens's length and s_o the object's distance from the first surface; the image
condition t_b (C s_o + D) = -(A s_o + B) is a quadratic in t_b.

Dispersion: every glass is a function n(lambda): a catalogue glass by its Sellmeier equation (camsim.optics.lens
.GLASSES, or the ``opticalglass`` package's catalogues where it is installed), or (n_d, V_d) by the two-term Cauchy
fit through n_d and n_F - n_C; a glass given by n alone (pbrt-v4's format) has none.

[1] W. J. Smith, Modern Optical Engineering, 4th ed., McGraw-Hill 2008.
[2] M. Pharr, W. Jakob, G. Humphreys, Physically Based Rendering, 4th ed., sec. 5.3 ("Realistic cameras"): the
    lens file format of pbrt-v4 (radius, thickness, index, aperture diameter, mm; radius 0 marks the stop;
    src/pbrt/cameras.cpp, RealisticCamera).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from . import lens as lens_math

MM = 1e-3
DESIGN_WAVELENGTH_NM = lens_math.LAMBDA_D_NM
MAX_FILE_BYTES = 1 << 20
MIN_ABBE = 10.0   # below this the Cauchy fit's index falls under 1 in the visible: no glass disperses so much


@dataclass(frozen=True)
class Glass:
    """An optical glass: ``name`` (a catalogue name, or a label), and either a Sellmeier glass of
    camsim.optics.lens.GLASSES / the ``opticalglass`` catalogues, or (n_d, V_d); V_d = inf: no dispersion."""

    name: str
    n_d: float
    v_d: float = math.inf
    catalogue: str | None = None   # 'camsim' (lens_math.GLASSES) or an opticalglass catalogue name

    def index(self, wavelength_nm) -> np.ndarray:
        lam = np.asarray(wavelength_nm, dtype=np.float64)
        if self.catalogue == "camsim":
            return lens_math.refractive_index(lam, self.name)
        if self.catalogue is not None:   # opticalglass's rindex takes one wavelength at a time
            g = _catalogue_glass(self.name, self.catalogue)
            return np.array([g.rindex(float(v)) for v in lam.ravel()], dtype=np.float64).reshape(lam.shape)
        if not math.isfinite(self.v_d):
            return np.full(lam.shape, self.n_d)
        return lens_math.refractive_index(lam, (self.n_d, self.v_d))


def glass_by_name(name: str) -> Glass:
    """A catalogue glass: camsim's own (N-BK7, F2, N-SF11, fused_silica) or, where the ``opticalglass`` package is
    installed, any glass of its catalogues (Schott, Ohara, Hoya, CDGM, Hikari, Sumita), given as 'N-SK16' or
    'Schott:N-SK16'. Raises ValueError naming the glass if there is none."""
    if name in lens_math.GLASSES:
        g = lens_math.GLASSES[name]
        return Glass(name, g["n_d"], g["V_d"], "camsim")
    catalogue, _, glass = name.rpartition(":")
    try:
        import opticalglass.glassfactory as gf
    except ImportError:
        raise ValueError(f"unknown glass {name!r}: camsim knows {', '.join(lens_math.GLASSES)}; give n_d and V_d "
                         f"instead, or install 'opticalglass' for the Schott, Ohara, Hoya and CDGM catalogues") \
            from None
    catalogues = [catalogue] if catalogue else list(gf._cat_names)
    for cat in catalogues:
        try:
            g = _catalogue_glass(glass, cat)
        except Exception:  # noqa: BLE001 - opticalglass raises its own GlassNotFoundError (or KeyError) per catalogue
            continue
        n_d, n_f, n_c = (g.rindex(v) for v in (lens_math.LAMBDA_D_NM, lens_math.LAMBDA_F_NM, lens_math.LAMBDA_C_NM))
        return Glass(glass, float(n_d), float((n_d - 1) / (n_f - n_c)), cat)
    raise ValueError(f"unknown glass {name!r} (not in camsim's glasses nor in the catalogues {', '.join(catalogues)})")


def _catalogue_glass(name: str, catalogue: str):
    import warnings

    import opticalglass.glassfactory as gf

    with warnings.catch_warnings():  # its spreadsheet reader's pandas deprecations are not the user's business
        warnings.simplefilter("ignore")
        return gf.create_glass(name, catalogue)


NUMPY_OPS = SimpleNamespace(sqrt=lambda v: np.sqrt(np.maximum(v, 0.0)), where=np.where)


def asphere_sag(r2, c, k, coefficients, ops):
    """(z, dz/d(r^2), 1 - (1 + k) c^2 r^2: the conic's domain where >= 0) of the even asphere
    z = c r^2 / (1 + sqrt(1 - (1 + k) c^2 r^2)) + sum_i A_2i r^2i at r^2; arithmetic, ``ops.sqrt`` (clamped at 0)
    and ``ops.where`` only, so numpy and Dr.Jit share it. dz/d(r^2) = c / (2 sqrt(...)) + sum_i i A_2i r^2(i-1)."""
    domain = 1.0 - (1.0 + k) * c * c * r2
    q = ops.sqrt(domain)
    z, slope, power = c * r2 / (1.0 + q), 0.5 * c / ops.where(q > 0.0, q, 1.0), 1.0
    for j, a in enumerate(coefficients):   # A_2(j+1) r^2(j+1), d/d(r^2) = (j + 1) A r^2j
        slope = slope + (j + 1) * a * power
        power = power * r2
        z = z + a * power
    return z, slope, domain


@dataclass(frozen=True)
class Surface:
    """One refracting surface (or the stop). Lengths in metres; ``radius_m`` inf for a plane."""

    radius_m: float
    thickness_m: float
    semi_aperture_m: float
    glass: Glass | None = None
    stop: bool = False
    # an even asphere: sag z(r) = c r^2 / (1 + sqrt(1 - (1 + k) c^2 r^2)) + sum_i A_2i r^2i, ``conic`` k and
    # ``aspheric_m`` (A_2, A_4, ...) in m^(1 - 2i) (Zemax's EVENASPH, whose PARM 1 is the r^2 term)
    conic: float = 0.0
    aspheric_m: tuple[float, ...] = ()

    @property
    def curvature(self) -> float:
        return 0.0 if math.isinf(self.radius_m) else 1.0 / self.radius_m

    @property
    def aspheric(self) -> bool:
        return self.conic != 0.0 or any(self.aspheric_m)

    @property
    def paraxial_curvature(self) -> float:
        """c + 2 A_2: the curvature of the sag at the vertex (what first-order optics sees)."""
        return self.curvature + 2.0 * (self.aspheric_m[0] if self.aspheric_m else 0.0)

    def sag_m(self, r):
        """z(r) of the surface at radius r from the axis (``asphere_sag``; inside the clear aperture, which
        ``_check`` keeps within a conic's domain)."""
        r2 = np.asarray(r, np.float64) ** 2
        return asphere_sag(r2, self.curvature, self.conic, self.aspheric_m, NUMPY_OPS)[0]

    def index(self, wavelength_nm) -> np.ndarray:
        lam = np.asarray(wavelength_nm, dtype=np.float64)
        return np.ones(lam.shape) if self.glass is None else self.glass.index(lam)


@dataclass(frozen=True)
class Prescription:
    """A lens: its surfaces (object side first), a name and where it comes from."""

    surfaces: tuple[Surface, ...]
    name: str = "lens"
    source: str = ""

    def __post_init__(self):
        _check(self)

    @property
    def stop_index(self) -> int:
        return next(i for i, s in enumerate(self.surfaces) if s.stop)

    @property
    def length_m(self) -> float:
        """Axial length T from the first surface to the last (without the back focal distance)."""
        return float(sum(s.thickness_m for s in self.surfaces[:-1]))

    @property
    def back_distance_m(self) -> float:
        return self.surfaces[-1].thickness_m

    def indices(self, wavelength_nm: float = DESIGN_WAVELENGTH_NM) -> np.ndarray:
        """[len(surfaces) + 1] refractive indices: object space (air), then after each surface."""
        return np.array([1.0] + [float(s.index(wavelength_nm)) for s in self.surfaces])

    def vertices_m(self) -> np.ndarray:
        """z of each surface's vertex, the first at 0, increasing toward the film; the film at vertices[-1] + t_b."""
        return np.concatenate([[0.0], np.cumsum([s.thickness_m for s in self.surfaces[:-1]])])

    # --- first-order optics ---------------------------------------------------------------------------------

    def matrix(self, start: int = 0, stop: int | None = None, wavelength_nm: float = DESIGN_WAVELENGTH_NM):
        """Ray-transfer matrix (y, n u) from just before surface ``start`` to just after surface ``stop - 1``."""
        stop = len(self.surfaces) if stop is None else stop
        n = self.indices(wavelength_nm)
        m = np.eye(2)
        for i in range(start, stop):
            if i > start:
                m = np.array([[1.0, self.surfaces[i - 1].thickness_m / n[i]], [0.0, 1.0]]) @ m
            m = np.array([[1.0, 0.0], [-(n[i + 1] - n[i]) * self.surfaces[i].paraxial_curvature, 1.0]]) @ m
        return m

    def first_order(self, wavelength_nm: float = DESIGN_WAVELENGTH_NM) -> "FirstOrder":
        (a, b), (c, d) = self.matrix(wavelength_nm=wavelength_nm)
        if abs(c) < 1e-12:
            raise ValueError(f"lens {self.name!r} is afocal (no focal length)")
        k = self.stop_index
        r_stop = self.surfaces[k].semi_aperture_m
        # Front group: surfaces before the stop, then the air gap to the stop plane.
        front = np.array([[1.0, self.surfaces[k - 1].thickness_m], [0.0, 1.0]]) @ self.matrix(0, k, wavelength_nm) \
            if k > 0 else np.eye(2)
        rear = self.matrix(k + 1, None, wavelength_nm) @ np.array([[1.0, self.surfaces[k].thickness_m], [0.0, 1.0]]) \
            if k + 1 < len(self.surfaces) else np.eye(2)
        efl = -1.0 / c
        enp_z = front[0, 1] / front[0, 0]
        enp_r = r_stop / abs(front[0, 0])
        exp_z = -rear[0, 1] / rear[1, 1]
        exp_r = r_stop / abs(rear[1, 1])
        return FirstOrder(efl_m=efl, bfl_m=-a / c, ffl_m=d / c, entrance_pupil_m=enp_z, entrance_pupil_diameter_m=2 *
                          enp_r, exit_pupil_m=exp_z, exit_pupil_diameter_m=2 * exp_r, f_number=efl / (2 * enp_r),
                          length_m=self.length_m, wavelength_nm=wavelength_nm)

    def image_distance_m(self, object_distance_m: float, wavelength_nm: float = DESIGN_WAVELENGTH_NM) -> float:
        """Paraxial image distance behind the last surface of an object ``object_distance_m`` in front of the
        first surface (inf: the back focal distance)."""
        (a, b), (c, d) = self.matrix(wavelength_nm=wavelength_nm)
        if math.isinf(object_distance_m):
            return -a / c
        return -(a * object_distance_m + b) / (c * object_distance_m + d)

    # --- making a lens for a camera ---------------------------------------------------------------------------

    def scaled(self, focal_length_m: float) -> "Prescription":
        """Every length times focal_length / EFL: the same design at another focal length."""
        k = focal_length_m / self.first_order().efl_m
        # z'(r) = k z(r / k): A_2i r^2i scales by k^(1 - 2i)
        return replace(self, surfaces=tuple(replace(s, radius_m=s.radius_m * k, thickness_m=s.thickness_m * k,
                                                    semi_aperture_m=s.semi_aperture_m * k,
                                                    aspheric_m=tuple(a * k ** (-1 - 2 * i)
                                                                     for i, a in enumerate(s.aspheric_m)))
                                            for s in self.surfaces))

    def max_stop_radius_m(self) -> float:
        """The largest stop the mount allows: the stop's own clear radius in the file (wide open)."""
        return self.surfaces[self.stop_index].semi_aperture_m

    def stopped_to(self, f_number: float) -> "Prescription":
        """The stop radius that gives f-number N = EFL / EPD at infinity (the entrance pupil scales with the
        stop, r_EP = r_s / A_f). Raises ValueError if N is faster than the lens wide open."""
        fo = self.first_order()
        wide_open = fo.f_number
        if f_number < wide_open * (1 - 1e-9):
            raise ValueError(f"camera.f_number: {f_number:g} is faster than the lens {self.name!r} wide open "
                             f"(f/{wide_open:.3g}); use f_number >= {wide_open:.3g}")
        k = self.stop_index
        radius = self.surfaces[k].semi_aperture_m * wide_open / f_number
        surfaces = list(self.surfaces)
        surfaces[k] = replace(surfaces[k], semi_aperture_m=radius)
        return replace(self, surfaces=tuple(surfaces))

    def focused(self, focus_distance_m: float) -> "Prescription":
        """The lens moved (unit focusing) so that an object ``focus_distance_m`` from the film plane is in
        paraxial focus at the design wavelength; inf focuses at infinity (t_b = BFL)."""
        (a, b), (c, d) = self.matrix()
        if abs(c) < 1e-12:
            raise ValueError(f"camera.lens: the lens {self.name!r} is afocal (no focal length): it forms no image")
        if c > 0:
            raise ValueError(f"camera.lens: the lens {self.name!r} diverges (EFL {-1 / c / MM:.4g} mm): it forms "
                             f"no real image on a film")
        if math.isinf(focus_distance_m):
            t_b = -a / c
            if t_b <= 0:
                raise ValueError(f"camera.lens: the lens {self.name!r} focuses {t_b / MM:.4g} mm inside its last "
                                 f"surface: there is no room for a film")
        else:
            d0 = focus_distance_m - self.length_m       # s_o = d0 - t_b
            # C t^2 - (C d0 + D - A) t - (A d0 + B) = 0 (the image condition with s_o = d0 - t)
            p, q, r = c, -(c * d0 + d - a), -(a * d0 + b)
            disc = q * q - 4 * p * r
            roots = [] if disc < 0 else [(-q + sgn * math.sqrt(disc)) / (2 * p) for sgn in (1, -1)]
            bfl = -a / c
            roots = [t for t in roots if t > 0 and d0 - t > 0]
            if not roots:
                closest = self._closest_focus_m()
                raise ValueError(f"camera.focus_distance_m: the lens {self.name!r} cannot focus at "
                                 f"{focus_distance_m:g} m from the film (the closest it focuses by moving the "
                                 f"whole lens is {closest:.4g} m)")
            t_b = min(roots, key=lambda t: abs(t - bfl))
        surfaces = list(self.surfaces)
        surfaces[-1] = replace(surfaces[-1], thickness_m=float(t_b))
        return replace(self, surfaces=tuple(surfaces))

    def _closest_focus_m(self) -> float:
        """Least film-to-object distance with a real image: s = s_o + T + t_b(s_o), minimised over s_o > 0."""
        so = np.geomspace(1e-4, 1e4, 4000)
        t = np.array([self.image_distance_m(x) for x in so])
        total = np.where((t > 0), so + self.length_m + t, np.inf)
        return float(total.min())

    def with_back_distance(self, t_b: float) -> "Prescription":
        surfaces = list(self.surfaces)
        surfaces[-1] = replace(surfaces[-1], thickness_m=float(t_b))
        return replace(self, surfaces=tuple(surfaces))

    def working_f_number(self, focus_distance_m: float) -> float:
        """1 / (2 |u'|) of the paraxial marginal ray from the on-axis object point at the focus distance (from
        the film) through the rim of the entrance pupil; at infinity, the f-number."""
        fo = self.first_order()
        if math.isinf(focus_distance_m):
            return fo.f_number
        s_o = focus_distance_m - self.length_m - self.back_distance_m   # object to the first surface
        u0 = (fo.entrance_pupil_diameter_m / 2) / (s_o + fo.entrance_pupil_m)
        _, u = self.matrix() @ np.array([s_o * u0, u0])
        return 1.0 / (2.0 * abs(u))


@dataclass(frozen=True)
class FirstOrder:
    """Paraxial data at one wavelength. Positions in metres: ``entrance_pupil_m`` from the first surface,
    ``exit_pupil_m`` from the last, positive toward the film; ``bfl_m`` from the last surface to the rear focal
    point; ``ffl_m`` from the first surface to the front focal point, positive toward the film (so negative for
    a front focal point in front of the lens)."""

    efl_m: float
    bfl_m: float
    ffl_m: float
    entrance_pupil_m: float
    entrance_pupil_diameter_m: float
    exit_pupil_m: float
    exit_pupil_diameter_m: float
    f_number: float
    length_m: float
    wavelength_nm: float

    def as_mm_dict(self) -> dict:
        return {"efl_mm": self.efl_m / MM, "bfl_mm": self.bfl_m / MM, "ffl_mm": self.ffl_m / MM,
                "entrance_pupil_mm": self.entrance_pupil_m / MM,
                "entrance_pupil_diameter_mm": self.entrance_pupil_diameter_m / MM,
                "exit_pupil_mm": self.exit_pupil_m / MM, "exit_pupil_diameter_mm": self.exit_pupil_diameter_m / MM,
                "f_number": self.f_number, "length_mm": self.length_m / MM, "wavelength_nm": self.wavelength_nm}


# --- checks ---------------------------------------------------------------------------------------------------

def _check(p: Prescription) -> None:
    s = p.surfaces
    if len(s) < 2:
        raise ValueError(f"lens {p.name!r}: a prescription needs at least two surfaces, got {len(s)}")
    stops = [i for i, x in enumerate(s) if x.stop]
    if len(stops) != 1:
        raise ValueError(f"lens {p.name!r}: a prescription needs exactly one aperture stop, got {len(stops)}")
    for i, x in enumerate(s):
        values = (x.radius_m, x.thickness_m, x.semi_aperture_m)
        if any(math.isnan(v) for v in values) or math.isinf(x.thickness_m) or math.isinf(x.semi_aperture_m):
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: radius, thickness and aperture must be finite "
                             f"numbers, got {values}")
        if x.semi_aperture_m <= 0:
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: the aperture must be > 0, got "
                             f"{2 * x.semi_aperture_m / MM:g} mm")
        if x.thickness_m < 0 and i < len(s) - 1:
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: negative thickness {x.thickness_m / MM:g} mm")
        if not all(math.isfinite(v) for v in (x.conic, *x.aspheric_m)):
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: the conic and aspheric coefficients must be "
                             f"finite numbers, got {x.conic}, {list(x.aspheric_m)}")
        if (1 + x.conic) * x.curvature ** 2 * x.semi_aperture_m ** 2 > 1 + 1e-9:
            what = "a sphere's cap" if x.conic == 0 else f"a conic of k = {x.conic:g}"
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: |radius| {abs(x.radius_m) / MM:g} mm is smaller "
                             f"than the semi-aperture {x.semi_aperture_m / MM:g} mm allows (not {what})")
        if x.glass is not None and not (1.0 < x.glass.n_d < 4.0):
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: index {x.glass.n_d:g} outside (1, 4)")
        if x.glass is not None and not (MIN_ABBE <= x.glass.v_d):
            raise ValueError(f"lens {p.name!r}, surface {i + 1}: Abbe number V_d {x.glass.v_d:g} below {MIN_ABBE:g} "
                             f"(optical glasses have 17-95)")
    k = stops[0]
    if s[k].glass is not None or (k > 0 and s[k - 1].glass is not None):
        raise ValueError(f"lens {p.name!r}: the aperture stop (surface {k + 1}) must be in air on both sides; a "
                         f"stop on a glass surface is a separate plane with air around it")
    if s[-1].glass is not None:
        raise ValueError(f"lens {p.name!r}: the last surface must leave the light in air (the film is in air)")


# --- file formats ---------------------------------------------------------------------------------------------

def read(path: str | Path) -> Prescription:
    """A prescription file: pbrt-v4's lens format (``.dat``, or any text of four numbers per line), ISET's lens
    JSON (``.json``), a Zemax file (``.zmx``); camsim's YAML is read by camsim.lenses. Raises ValueError naming the
    file and line."""
    path = Path(path)
    try:
        if not path.is_file():
            raise ValueError(f"camera.lens.prescription: {path} is not a regular file")
        with open(path, "rb") as f:   # bounded: a device or a growing file never reads without end
            data = f.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ValueError(f"camera.lens.prescription: {path} is larger than {MAX_FILE_BYTES >> 10} KiB; not a "
                             f"lens prescription")
    except OSError as exc:
        raise ValueError(f"camera.lens.prescription: cannot read {path}: {exc.strerror or exc}") from None
    if b"\0" in data[:4096]:
        raise ValueError(f"camera.lens.prescription: {path} is a binary file, not a lens prescription")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"camera.lens.prescription: {path} is not UTF-8 text") from None
    suffix = path.suffix.lower()
    name = path.name.removesuffix(path.suffix)
    if suffix == ".json":
        return from_iset_json(text, name=name, where=str(path))
    if suffix in (".yaml", ".yml"):
        raise ValueError(f"{path}: camsim's YAML prescriptions are read by camsim.lenses.read")
    if suffix == ".zmx":
        return from_zemax(text, name=name, where=str(path))
    return from_pbrt(text, name=name, where=str(path))


ZEMAX_UNITS = {"MM": 1e-3, "CM": 1e-2, "IN": 0.0254, "METER": 1.0, "M": 1.0}


def from_zemax(text: str, name: str = "lens", where: str = "lens file") -> Prescription:
    """A sequential Zemax OpticStudio file (.zmx, text): ``UNIT``, then ``SURF`` blocks with ``CURV`` (1 / length),
    ``DISZ`` (thickness to the next surface), ``GLAS`` (a catalogue name, whose n_d and V_d follow it in the file,
    or a model glass ``MODEL``/``___BLANK`` with n_d and V_d), ``CLAP`` (circular aperture: its maximum radius)
    or else ``DIAM`` (semi-diameter), ``STOP``, ``CONI`` (conic constant) and, for ``TYPE EVENASPH``, ``PARM i``
    (the coefficient of r^2i, i = 1..8) [Zemax OpticStudio User Manual, "ZMX file format", "Even Asphere"]. Surface
    0 is the object and the last the image; the surfaces between are the lens. Standard (spherical or conic) and
    even aspheric surfaces are traced; any other type is refused, as are mirrors and coordinate breaks."""
    unit, blocks = 1e-3, []
    for number, line in enumerate(text.splitlines(), 1):
        words = line.split()
        if not words:
            continue
        if words[0] == "UNIT" and len(words) > 1:
            if words[1] not in ZEMAX_UNITS:
                raise ValueError(f"{where}, line {number}: unknown UNIT {words[1]!r}")
            unit = ZEMAX_UNITS[words[1]]
        elif words[0] == "SURF":
            blocks.append({"line": number})
        elif blocks and words[0] == "PARM" and len(words) > 2:
            try:
                blocks[-1].setdefault("PARM", {})[int(words[1])] = (number, words[2:])
            except ValueError:
                raise ValueError(f"{where}, line {number}: PARM needs an integer index, got {words[1]!r}") from None
        elif blocks:
            blocks[-1].setdefault(words[0], (number, words[1:]))
    if len(blocks) < 4:
        raise ValueError(f"{where}: not a Zemax lens (fewer than two surfaces between the object and the image)")
    surfaces = []
    for b in blocks[1:-1]:
        at = f"{where}, line {b['line']}"
        kind = b.get("TYPE", (0, ["STANDARD"]))[1]
        if kind[:1] not in (["STANDARD"], ["EVENASPH"]):
            raise ValueError(f"{at}: surface type {' '.join(kind)!r} is not supported (camsim traces standard "
                             f"spherical, conic and even aspheric surfaces)")
        conic = _zemax_number(b["CONI"], at) if "CONI" in b else 0.0
        # EVENASPH: PARM i is the coefficient of r^2i in lens units^(1 - 2i)
        parms = b.get("PARM", {}) if kind[:1] == ["EVENASPH"] else {}
        if any(not 1 <= i <= 8 for i in parms):
            raise ValueError(f"{at}: EVENASPH takes PARM 1 to 8 (r^2 to r^16), got PARM {sorted(parms)[-1]}")
        aspheric = [_zemax_number(parms[i], at) * unit ** (1 - 2 * i) if i in parms else 0.0
                    for i in range(1, 1 + max(parms, default=0))]
        while aspheric and aspheric[-1] == 0.0:
            aspheric.pop()
        curvature = _zemax_number(b.get("CURV", (0, ["0"])), at) / unit
        thickness = _zemax_number(b.get("DISZ", (0, ["0"])), at) * unit
        # a circular aperture (CLAP min max) is the clear radius; else the semi-diameter DIAM
        semi = (_zemax_number((0, b["CLAP"][1][1:2]), at) if "CLAP" in b else
                _zemax_number(b["DIAM"], at) if "DIAM" in b else 0.0) * unit
        glass = _zemax_glass(b["GLAS"], at) if "GLAS" in b else None
        surfaces.append(Surface(math.inf if curvature == 0 else 1.0 / curvature, thickness, semi, glass,
                                stop="STOP" in b, conic=conic, aspheric_m=tuple(aspheric)))
    return Prescription(tuple(surfaces), name=name, source=f"Zemax file {name}")


def _zemax_number(entry, where: str) -> float:
    number, words = entry
    try:
        value = float(words[0])
    except (ValueError, IndexError):
        raise ValueError(f"{where}: expected a number, got {' '.join(words)!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {words[0]!r}")
    return value


def _zemax_glass(entry, where: str) -> Glass | None:
    number, words = entry
    name = words[0] if words else ""
    if name == "MIRROR":
        raise ValueError(f"{where}: mirrors are not supported (camsim traces refracting lenses)")
    numbers = []
    for w in words[1:]:
        try:
            numbers.append(float(w))
        except ValueError:
            break
    given = (numbers[2], numbers[3]) if len(numbers) >= 4 and numbers[2] > 1 else None
    if name not in ("MODEL", "___BLANK"):
        try:
            return glass_by_name(name)
        except ValueError:
            if given is None:
                raise
    if given is None:
        raise ValueError(f"{where}: a model glass needs n_d and V_d")
    return Glass(name if name not in ("MODEL", "___BLANK") else f"{given[0]:.4f}/{given[1]:.1f}", given[0],
                 given[1] if given[1] > 0 else math.inf)


def from_pbrt(text: str, name: str = "lens", where: str = "lens file") -> Prescription:
    """pbrt-v4's lens format [2]: one interface per line, ``radius thickness index aperture_diameter`` in mm,
    object side first; radius 0 is the aperture stop (pbrt's rule: a plane, which does not refract), index 0 or 1
    air; '#' starts a comment. The last thickness (the film distance) is replaced when the lens is focused. The
    header comments become the source."""
    surfaces, comments = [], []
    for number, line in enumerate(text.splitlines(), 1):
        body, _, comment = line.partition("#")
        if comment.strip() and not surfaces:
            comments.append(comment.strip().strip('"'))
        words = body.split()
        if not words:
            continue
        try:
            values = [float(w) for w in words]
        except ValueError:
            raise ValueError(f"{where}, line {number}: expected four numbers (radius thickness index "
                             f"aperture, mm), got {body.strip()[:60]!r}; not a lens prescription") from None
        if len(values) != 4:
            raise ValueError(f"{where}, line {number}: expected four numbers (radius thickness index aperture, mm), "
                             f"got {len(values)}")
        radius, thickness, n, diameter = values
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{where}, line {number}: every value must be a finite number, got {body.strip()!r}")
        if n < 0 or 0 < n < 1:
            raise ValueError(f"{where}, line {number}: index {n:g} must be 0 or 1 (air) or > 1 (glass)")
        stop = radius == 0
        if stop and n > 1:
            raise ValueError(f"{where}, line {number}: radius 0 is the aperture stop, which must be in air "
                             f"(index 0 or 1), got {n:g}")
        glass = None if n in (0.0, 1.0) else Glass(f"n={n:g}", n)
        surfaces.append(Surface(radius_m=math.inf, thickness_m=thickness * MM, semi_aperture_m=diameter / 2 * MM,
                                glass=glass, stop=True) if stop else
                        Surface(radius_m=radius * MM, thickness_m=thickness * MM, semi_aperture_m=diameter / 2 * MM,
                                glass=glass))
    if not surfaces:
        raise ValueError(f"{where}: no surfaces (four numbers per line: radius thickness index aperture, mm)")
    return Prescription(tuple(surfaces), name=name, source=" ".join(comments))


def from_iset_json(text: str, name: str = "lens", where: str = "lens file") -> Prescription:
    """ISET's lens JSON (isetcam data/lens, read by isetlens' lensC.fileRead): ``{"name", "description",
    "surfaces": [{"radius", "thickness", "ior", "semi_aperture"}...]}`` in mm, object side first, the same
    meanings as pbrt's columns (radius 0: the stop; ior after the surface, 0 at the stop). ``ior`` is one number
    (n_d, no dispersion) or ``[[wavelengths nm], [indices]]`` (n_d and V_d of the two-term Cauchy fit to them).
    Aspheric surfaces (``conic_constant``, ``aspheric_coefficients`` not zero) are refused: camsim reads even
    aspheres from Zemax files and its own YAML."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("surfaces"), list):
        raise ValueError(f"{where}: an ISET lens JSON has a 'surfaces' list; not a lens prescription")
    if doc["surfaces"] and isinstance(doc["surfaces"][0], dict) and "radius_mm" in doc["surfaces"][0]:
        return from_dict(doc, where)
    surfaces = []
    for i, s in enumerate(doc["surfaces"], 1):
        at = f"{where}: surfaces[{i}]"
        if not isinstance(s, dict):
            raise ValueError(f"{at} must be an object")
        try:
            radius, thickness, semi = (_number(s[k], f"{at}.{k}") for k in ("radius", "thickness", "semi_aperture"))
        except KeyError as exc:
            raise ValueError(f"{at}: missing {exc.args[0]!r} (mm)") from None
        if _number(s.get("conic_constant", 0) or 0, f"{at}.conic_constant") != 0 or \
                any(_number(v, f"{at}.aspheric_coefficients") for v in (s.get("aspheric_coefficients") or [])):
            raise ValueError(f"{at}: aspheric surfaces in ISET's JSON are not read (write the lens as a Zemax .zmx, "
                             "EVENASPH, or camsim's .yaml with conic and aspheric_mm)")
        glass = _iset_glass(s.get("ior", 1.0), at)
        if radius == 0:
            if glass is not None:
                raise ValueError(f"{at}: radius 0 is the aperture stop, which must be in air (ior 0 or 1)")
            surfaces.append(Surface(math.inf, thickness * MM, semi * MM, None, stop=True))
        else:
            surfaces.append(Surface(radius * MM, thickness * MM, semi * MM, glass))
    return Prescription(tuple(surfaces), name=str(doc.get("name", name)), source=str(doc.get("description", "")))


def _iset_glass(ior, where) -> Glass | None:
    if isinstance(ior, list):
        if len(ior) != 2 or not all(isinstance(v, list) for v in ior) or len(ior[0]) != len(ior[1]) or \
                len(ior[0]) < 2:
            raise ValueError(f"{where}.ior: per wavelength it is [[wavelengths nm], [indices]] of equal length")
        lam = np.array([_number(v, f"{where}.ior") for v in ior[0]])
        n = np.array([_number(v, f"{where}.ior") for v in ior[1]])
        if np.any(lam <= 0) or np.any(n < 1):
            raise ValueError(f"{where}.ior: wavelengths must be > 0 nm and indices >= 1")
        # n = a + b / lambda^2 through the indices (least squares): n_d and V_d = (n_d - 1) / (n_F - n_C)
        coef = np.polyfit(lam ** -2.0, n, 1)
        n_d, n_f, n_c = np.polyval(coef, np.array([lens_math.LAMBDA_D_NM, lens_math.LAMBDA_F_NM,
                                                   lens_math.LAMBDA_C_NM]) ** -2.0)
        if n_d <= 1.0:
            raise ValueError(f"{where}.ior: indices must be > 1 for a glass")
        return Glass(f"n={n_d:.4f}", float(n_d), float((n_d - 1) / (n_f - n_c)) if n_f > n_c else math.inf)
    n = _number(ior, f"{where}.ior")
    if n in (0.0, 1.0):
        return None
    if n < 1:
        raise ValueError(f"{where}.ior: {n:g} must be 0 or 1 (air) or > 1 (glass)")
    return Glass(f"n={n:g}", n)


def from_dict(doc, where: str = "lens file") -> Prescription:
    """camsim's prescription (its YAML, parsed by the application): ``name``, ``source`` (the patent or
    catalogue), ``surfaces``: a list of ``{radius_mm, thickness_mm, semi_aperture_mm, glass}`` object side first
    (radius 0: a plane), ``glass`` a catalogue name or ``{n_d, V_d}`` (omitted: air), ``stop: true`` on the
    aperture stop, and for an even asphere ``conic`` and ``aspheric_mm`` [A2, A4, ...] (mm^(1 - 2i), Zemax's
    EVENASPH PARM 1, 2, ...)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("surfaces"), list):
        raise ValueError(f"{where}: a camsim prescription is a mapping with a 'surfaces' list")
    allowed = {"radius_mm", "thickness_mm", "semi_aperture_mm", "glass", "stop", "conic", "aspheric_mm"}
    surfaces = []
    for i, s in enumerate(doc["surfaces"], 1):
        at = f"{where}: surfaces[{i}]"
        if not isinstance(s, dict):
            raise ValueError(f"{at} must be a mapping of {', '.join(sorted(allowed))}")
        unknown = set(s) - allowed
        if unknown:
            raise ValueError(f"{at}: unknown key {sorted(unknown)[0]!r}; allowed: {', '.join(sorted(allowed))}")
        try:
            radius, thickness, semi = (_number(s[k], f"{at}.{k}") for k in
                                       ("radius_mm", "thickness_mm", "semi_aperture_mm"))
        except KeyError as exc:
            raise ValueError(f"{at}: missing {exc.args[0]}") from None
        stop = s.get("stop", False)
        if not isinstance(stop, bool):
            raise ValueError(f"{at}.stop must be true or false")
        coefficients = s.get("aspheric_mm", [])
        if not isinstance(coefficients, list) or len(coefficients) > 8:
            raise ValueError(f"{at}.aspheric_mm must be a list of up to 8 numbers (A2, A4, ... A16 in mm^(1 - 2i))")
        surfaces.append(Surface(radius_m=math.inf if radius == 0 else radius * MM, thickness_m=thickness * MM,
                                semi_aperture_m=semi * MM, glass=_glass(s.get("glass"), f"{at}.glass"), stop=stop,
                                conic=_number(s.get("conic", 0.0), f"{at}.conic", unit=""),
                                aspheric_m=tuple(_number(a, f"{at}.aspheric_mm", unit="") * MM ** (-1 - 2 * j)
                                                 for j, a in enumerate(coefficients))))
    return Prescription(tuple(surfaces), name=str(doc.get("name", "lens")), source=str(doc.get("source", "")))


def _number(value, where: str, unit: str = " (mm)") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number{unit}, got {value!r}")
    return float(value)


def _glass(value, where: str) -> Glass | None:
    if value is None or value == "air":
        return None
    if isinstance(value, str):
        try:
            return glass_by_name(value)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    if isinstance(value, dict) and set(value) <= {"n_d", "V_d", "name"} and "n_d" in value:
        n_d = _number(value["n_d"], f"{where}.n_d")
        v_d = _number(value["V_d"], f"{where}.V_d") if "V_d" in value else math.inf
        if v_d <= 0:
            raise ValueError(f"{where}.V_d must be > 0, got {v_d:g}")
        return Glass(str(value.get("name", f"{n_d:.4f}/{v_d:.1f}")), n_d, v_d)
    raise ValueError(f"{where} must be a catalogue glass name, 'air', or {{n_d, V_d}}, got {value!r}")
