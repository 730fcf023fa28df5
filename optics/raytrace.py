"""Exact (real-ray) tracing through a prescription (camsim.optics.prescription), and what lens designers measure
with it: real chief rays, distortion, spot sizes and relative illumination against field.

Lens coordinates: z along the optical axis toward the film, the first surface's vertex at z = 0; x, y across.
A surface with curvature c and vertex z_i is the sphere c (x^2 + y^2 + (z - z_i)^2) - 2 (z - z_i) = 0 (a plane for
c = 0). A ray p + t d (|d| = 1, p relative to the vertex) meets it where c t^2 - 2 B t + C = 0 with
B = d_z - c p.d, C = c |p|^2 - 2 p_z; the root on the cap through the vertex is

    t = C / (B + s sqrt(B^2 - c C)),   s = +1 travelling toward the film, -1 away from it   (exact for c = 0)

and the unit normal there is (c x, c y, c (z - z_i) - 1) (unit because the point is on the sphere). Refraction is
Snell's law in vector form [1]: with cos i = -n.d (n turned against d), eta = n_1 / n_2,
k = 1 - eta^2 (1 - cos^2 i), d' = eta d + (eta cos i - sqrt k) n; k < 0 is total internal reflection (the ray is
lost). A ray outside a surface's clear aperture (or the stop) is lost.

``trace`` uses arithmetic, ``sqrt`` and ``where`` only (passed in ``ops``), so the same code runs on numpy float64
arrays (the analyses and tests) and on Dr.Jit arrays in the camera plugin's kernel (one unrolled loop over the
surfaces, per-ray indices for per-ray wavelengths).

[1] A. S. Glassner (ed.), An Introduction to Ray Tracing, Academic Press 1989, ch. 6 (Heckbert's refraction).
[2] W. J. Smith, Modern Optical Engineering, 4th ed., sec. 10 (distortion, relative illumination).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .prescription import DESIGN_WAVELENGTH_NM, NUMPY_OPS as NUMPY, Prescription, asphere_sag


ASPHERE_NEWTON_STEPS = 8   # from the base sphere's hit (tests/optics/test_prescription_asphere.py: < 1e-12 m)
ASPHERE_TOLERANCE_M = 1e-7  # a ray whose sag equation is not met this closely after them is lost


@dataclass(frozen=True)
class Geometry:
    """What the tracer needs of a lens, as plain numbers: vertex z, curvature, clear radius^2, stop flags, and
    for even aspheres (None: all spherical) each surface's conic and (A_2, A_4, ...) coefficients."""

    z: tuple[float, ...]
    curvature: tuple[float, ...]
    radius_sq: tuple[float, ...]
    stop: tuple[bool, ...]
    film_z: float
    conic: tuple | None = None
    aspheric: tuple | None = None
    asphere: tuple[bool, ...] | None = None    # which surfaces are aspheric (structural: a kernel per pattern)

    @classmethod
    def of(cls, lens: Prescription) -> "Geometry":
        z = lens.vertices_m()
        aspheric = any(s.aspheric for s in lens.surfaces)
        return cls(tuple(float(v) for v in z), tuple(s.curvature for s in lens.surfaces),
                   tuple(s.semi_aperture_m ** 2 for s in lens.surfaces), tuple(s.stop for s in lens.surfaces),
                   float(z[-1] + lens.back_distance_m),
                   tuple(s.conic for s in lens.surfaces) if aspheric else None,
                   tuple(tuple(s.aspheric_m) for s in lens.surfaces) if aspheric else None,
                   tuple(s.aspheric for s in lens.surfaces) if aspheric else None)

    def part(self, start: int = 0, stop: int | None = None, open_apertures: bool = False) -> "Geometry":
        """Surfaces start..stop - 1 (the same film), their clear apertures removed if ``open_apertures``."""
        cut = slice(start, stop)
        n = len(self.z[cut])
        return Geometry(self.z[cut], self.curvature[cut], (math.inf,) * n if open_apertures else self.radius_sq[cut],
                        self.stop[cut], self.film_z, None if self.conic is None else self.conic[cut],
                        None if self.aspheric is None else self.aspheric[cut],
                        None if self.asphere is None else self.asphere[cut])

    def is_aspheric(self, i: int) -> bool:
        return self.asphere is not None and self.asphere[i]


def trace(geom: Geometry, origin, direction, indices, alive, backward: bool = False, ops=NUMPY):
    """Trace rays through every surface: toward the film (``backward`` False, from object space) or from the
    film out to object space (True). ``origin``, ``direction``: (x, y, z) lens coordinates, |direction| = 1;
    ``indices``: len(surfaces) + 1 refractive indices (object space, then after each surface), numbers or
    per-ray arrays; ``alive``: the rays still carried. Returns the last surface's hit point, the refracted
    direction and ``alive`` (False where a ray missed a surface, hit outside a clear aperture or was totally
    internally reflected)."""
    with np.errstate(all="ignore"):  # numpy: a lost ray's NaN or inf is expected (Dr.Jit ignores this)
        return _trace(geom, origin, direction, indices, alive, backward, ops)


def _trace(geom, origin, direction, indices, alive, backward, ops):
    (ox, oy, oz), (dx, dy, dz) = origin, direction
    order = range(len(geom.z) - 1, -1, -1) if backward else range(len(geom.z))
    sign = -1.0 if backward else 1.0
    for i in order:
        c = geom.curvature[i]
        pz = oz - geom.z[i]
        b = dz - c * (ox * dx + oy * dy + pz * dz)
        cc = c * (ox * ox + oy * oy + pz * pz) - 2.0 * pz
        disc = b * b - c * cc
        t = cc / (b + sign * ops.sqrt(disc))
        if geom.is_aspheric(i):
            # from the base sphere's hit (the vertex plane's where the ray misses the sphere), Newton on the sag
            t = ops.where(disc >= 0.0, t, -pz / dz)
            (ox, oy, pz), t, slope, ok = _asphere_hit((ox, oy, pz), (dx, dy, dz), t, c, geom.conic[i],
                                                     geom.aspheric[i], ops)
            alive = alive & ok & (t >= -1e-12)
        else:
            alive = alive & (disc >= 0.0) & (t >= -1e-12)
            ox, oy, pz = ox + t * dx, oy + t * dy, pz + t * dz
        oz = pz + geom.z[i]
        alive = alive & (ox * ox + oy * oy <= geom.radius_sq[i])
        n1, n2 = (indices[i + 1], indices[i]) if backward else (indices[i], indices[i + 1])
        if geom.stop[i] or (isinstance(n1, float) and isinstance(n2, float) and n1 == n2):
            continue
        if geom.is_aspheric(i):
            # the unit normal (2 z' x, 2 z' y, -1) / |.|, z' = dz/d(r^2): oriented as the sphere's (-z at the vertex)
            inv = 1.0 / ops.sqrt(4.0 * slope * slope * (ox * ox + oy * oy) + 1.0)
            nx, ny, nz = 2.0 * slope * ox * inv, 2.0 * slope * oy * inv, -inv
        else:
            nx, ny, nz = c * ox, c * oy, c * pz - 1.0
        cos_i = -(nx * dx + ny * dy + nz * dz)
        flip = ops.where(cos_i < 0.0, -1.0, 1.0)
        nx, ny, nz, cos_i = nx * flip, ny * flip, nz * flip, cos_i * flip
        eta = n1 / n2
        k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
        alive = alive & (k >= 0.0)
        g = eta * cos_i - ops.sqrt(k)
        dx, dy, dz = eta * dx + g * nx, eta * dy + g * ny, eta * dz + g * nz
    return (ox, oy, oz), (dx, dy, dz), alive


def _asphere_hit(p, d, t, c, k, coefficients, ops):
    """Newton's method on F(t) = p_z + t d_z - z(r^2(t)) from ``t``, ASPHERE_NEWTON_STEPS steps: the hit point
    (relative to the vertex), t, dz/d(r^2) there, and whether it converged inside the conic's domain."""
    (px, py, pz), (dx, dy, dz) = p, d
    for _ in range(ASPHERE_NEWTON_STEPS):
        x, y = px + t * dx, py + t * dy
        z, slope, _ = asphere_sag(x * x + y * y, c, k, coefficients, ops)
        f = pz + t * dz - z
        t = t - f / (dz - 2.0 * slope * (x * dx + y * dy))
    x, y = px + t * dx, py + t * dy
    z, slope, domain = asphere_sag(x * x + y * y, c, k, coefficients, ops)
    f = pz + t * dz - z
    return (x, y, pz + t * dz), t, slope, (domain >= 0.0) & (f * f <= ASPHERE_TOLERANCE_M * ASPHERE_TOLERANCE_M)


def to_plane(origin, direction, z):
    """Where rays (origin, direction) cross the plane at axial position z: (x, y)."""
    (ox, oy, oz), (dx, dy, dz) = origin, direction
    with np.errstate(all="ignore"):   # a lost ray (NaN, or dz = 0) gives NaN or inf, as in trace
        t = (z - oz) / dz
        return ox + t * dx, oy + t * dy


# --- analyses (numpy) -----------------------------------------------------------------------------------------

def _indices(lens: Prescription, wavelength_nm: float) -> list[float]:
    return [float(v) for v in lens.indices(wavelength_nm)]


def chief_rays(lens: Prescription, field_rad, wavelength_nm: float = DESIGN_WAVELENGTH_NM, samples: int = 512):
    """The real chief rays of distant points at field angles ``field_rad`` (0 <= field < 90 degrees, in the y-z
    plane): the rays that cross the stop's centre. Found from the stop outward, where the problem is well posed for
    any lens (a fisheye's entrance pupil moves far with field): rays leave the stop centre at angles alpha, are
    traced back through the surfaces in front of it (apertures ignored) and come out at field theta(alpha); alpha is
    interpolated from a table of theta(alpha) and refined by Newton steps. Returns (origin, direction) in object
    space: a point on each chief ray in front of the first surface, and the unit direction toward the lens; NaN
    where no ray from the stop reaches that field."""
    field = np.atleast_1d(np.asarray(field_rad, float))
    k = lens.stop_index
    z_stop = float(lens.vertices_m()[k])
    n = _indices(lens, wavelength_nm)
    front = replace(Geometry.of(lens).part(0, k, open_apertures=True), stop=(False,) * k, film_z=0.0)

    def out(alpha):
        alpha = np.asarray(alpha, float)
        o = (np.zeros_like(alpha), np.zeros_like(alpha), np.full_like(alpha, z_stop))
        d = (np.zeros_like(alpha), -np.sin(alpha), -np.cos(alpha))
        if k == 0:
            return o, d, np.ones(alpha.shape, bool)
        return trace(front, o, d, n[:k + 1], np.ones(alpha.shape, bool), backward=True)

    with np.errstate(invalid="ignore", divide="ignore"):
        table = np.linspace(0.0, math.radians(89.9), samples)
        _, d, alive = out(table)
        theta = np.arctan2(-d[1], -d[2])
        ok = alive & np.isfinite(theta) & (-d[2] > 0)
        # the monotonic start of theta(alpha): beyond its first turn or failure the ray no longer exists
        good = np.cumprod(ok & np.concatenate([[True], np.diff(theta) > 0])).astype(bool)
        alpha = np.interp(field, theta[good], table[good], right=np.nan)
        alpha = np.where(field <= theta[good][-1], alpha, np.nan)
        for _ in range(4):
            h = 1e-7
            _, d0, _ = out(alpha)
            _, d1, _ = out(alpha + h)
            t0, t1 = np.arctan2(-d0[1], -d0[2]), np.arctan2(-d1[1], -d1[2])
            alpha = alpha - (t0 - field) * h / (t1 - t0)
        o, d, ok = out(alpha)
        theta = np.arctan2(-d[1], -d[2])
        alpha = np.where(ok & (np.abs(theta - field) < 1e-9), alpha, np.nan)   # not converged: no chief ray
        o, d, _ = out(alpha)
    direction = (-d[0], -d[1], -d[2])
    back = lens.length_m + 2 * max(s.semi_aperture_m for s in lens.surfaces)
    origin = tuple(o[j] - back * direction[j] for j in range(3))
    return origin, direction


def chief_ray_image(lens: Prescription, field_rad, wavelength_nm: float = DESIGN_WAVELENGTH_NM, image_z=None):
    """(height on the film (or ``image_z``), angle of incidence on it in radians, alive) of the real chief ray of a
    distant point at each field angle (clear apertures applied)."""
    field = np.atleast_1d(np.asarray(field_rad, float))
    geom = Geometry.of(lens)
    o, d = chief_rays(lens, np.abs(field), wavelength_nm)
    with np.errstate(invalid="ignore"):
        o, d, alive = trace(geom, o, d, _indices(lens, wavelength_nm), np.isfinite(o[1]))
        _, y = to_plane(o, d, geom.film_z if image_z is None else image_z)
        angle = np.arctan2(d[1], d[2])
    sign = np.where(field < 0, -1.0, 1.0)
    return np.where(alive, y * sign, np.nan), np.where(alive, angle * sign, np.nan), alive


def distortion_percent(lens: Prescription, field_rad, wavelength_nm: float = DESIGN_WAVELENGTH_NM, image_z=None):
    """Real-ray distortion 100 (y - y_p) / y_p of a distant point: y the real chief ray's height on the image
    plane, y_p = EFL tan(field) its paraxial height [2] (a ray travelling toward +y lands at +y: the image of a
    point below the axis, inverted)."""
    field = np.atleast_1d(np.asarray(field_rad, float))
    y, _, _ = chief_ray_image(lens, field, wavelength_nm, image_z)
    y_p = lens.first_order(wavelength_nm).efl_m * np.tan(field)
    return 100.0 * (y - y_p) / y_p


def _beam(lens: Prescription, geom: Geometry, origin, direction, u, v, wavelength_nm, image_z):
    """Rays parallel to the chief ray (origin, direction), offset by (u, v) in the plane perpendicular to it
    (u along x, v in the meridional plane); their film points and which pass."""
    dx, dy, dz = (float(c[0]) for c in direction)
    e_v = np.array([0.0, dz, -dy])          # perpendicular to the direction, in the y-z plane
    o = (origin[0][0] + u, origin[1][0] + v * e_v[1], origin[2][0] + v * e_v[2])
    d = (np.full_like(u, dx), np.full_like(u, dy), np.full_like(u, dz))
    with np.errstate(invalid="ignore"):
        o, d, alive = trace(geom, o, d, _indices(lens, wavelength_nm), np.ones(u.shape, bool))
        x, y = to_plane(o, d, geom.film_z if image_z is None else image_z)
    return x, y, alive


def bundle(lens: Prescription, field_rad: float, n: int = 64, wavelength_nm: float = DESIGN_WAVELENGTH_NM,
           image_z=None):
    """The rays of a distant point at one field angle that pass the lens: a coarse square grid over a disc that
    holds every ray that can pass (the first surface's reach), then an n x n grid over the box of the rays that
    passed (padded by two coarse cells). Returns their (x, y) on the film and the beam's area (m^2, perpendicular
    to the rays) that passes: the count times the cell area."""
    geom = Geometry.of(lens)
    origin, direction = chief_rays(lens, np.array([abs(field_rad)]), wavelength_nm)
    if not np.isfinite(origin[1][0]):
        return np.zeros(0), np.zeros(0), 0.0
    c = lens.surfaces[0].curvature
    a0 = lens.surfaces[0].semi_aperture_m
    reach = 1.2 * (a0 + abs(c * a0 * a0 / (1 + math.sqrt(max(1 - (c * a0) ** 2, 0.0)))))
    coarse = 48
    while True:   # the chief ray passes, so a box small enough around it holds rays that pass
        step = 2 * reach / coarse
        g = (np.arange(coarse) + 0.5) * step - reach
        u, v = (a.ravel() for a in np.meshgrid(g, g))
        _, _, alive = _beam(lens, geom, origin, direction, u, v, wavelength_nm, image_z)
        if alive.any() or reach < 1e-7:
            break
        reach /= 8
    if not alive.any():
        return np.zeros(0), np.zeros(0), 0.0
    lo_u, hi_u = u[alive].min() - 2 * step, u[alive].max() + 2 * step
    lo_v, hi_v = v[alive].min() - 2 * step, v[alive].max() + 2 * step
    gu = lo_u + (np.arange(n) + 0.5) * (hi_u - lo_u) / n
    gv = lo_v + (np.arange(n) + 0.5) * (hi_v - lo_v) / n
    u, v = (a.ravel() for a in np.meshgrid(gu, gv))
    x, y, alive = _beam(lens, geom, origin, direction, u, v, wavelength_nm, image_z)
    cell = (hi_u - lo_u) * (hi_v - lo_v) / n ** 2
    sign = -1.0 if field_rad < 0 else 1.0
    return x[alive], sign * y[alive], float(alive.sum() * cell)


def spot_rms(lens: Prescription, field_rad: float, n: int = 64, wavelength_nm: float = DESIGN_WAVELENGTH_NM,
             image_z=None) -> float:
    """RMS radius (m) of the spot of a distant point about its centroid, over the rays of ``bundle``."""
    x, y, _ = bundle(lens, field_rad, n, wavelength_nm, image_z)
    return float(np.sqrt(np.mean((x - x.mean()) ** 2 + (y - y.mean()) ** 2))) if x.size else math.nan


def relative_illumination(lens: Prescription, field_rad, n: int = 128, wavelength_nm: float = DESIGN_WAVELENGTH_NM,
                          image_z=None) -> np.ndarray:
    """Image irradiance of a uniform distant scene at each field angle relative to the axis [2]: the flux of the
    beam that passes, L A_p(theta) dOmega with dOmega = sin(theta) dtheta dphi, lands on the image area
    y(theta) y'(theta) dtheta dphi (y the real chief ray's height), so E(theta) / E(0) = A_p(theta) sin(theta) /
    (y y') / (A_p(0) / y'(0)^2). y' by central differences of the real chief ray."""
    field = np.atleast_1d(np.asarray(field_rad, float))
    area = np.array([bundle(lens, float(t), n, wavelength_nm, image_z)[2] for t in field])
    step = 1e-5
    y_plus, _, _ = chief_ray_image(lens, field + step, wavelength_nm, image_z)
    y_minus, _, _ = chief_ray_image(lens, field - step, wavelength_nm, image_z)
    y, _, _ = chief_ray_image(lens, field, wavelength_nm, image_z)
    # central differences; one-sided at the edge of the field, where the ray beyond it is blocked
    dy = np.where(np.isfinite(y_plus), (y_plus - y_minus) / (2 * step), (y - y_minus) / step)
    area0 = bundle(lens, 0.0, n, wavelength_nm, image_z)[2]
    dy0 = (chief_ray_image(lens, np.array([step]), wavelength_nm, image_z)[0][0] -
           chief_ray_image(lens, np.array([-step]), wavelength_nm, image_z)[0][0]) / (2 * step)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(field > 0, area * np.sin(field) / np.abs(y * dy), area / dy ** 2)
    return ratio / (area0 / dy0 ** 2)


# --- from the film: what the camera plugin samples ------------------------------------------------------------

def rear_rays(lens: Prescription, film_xy, rear_xy, wavelength_nm: float = DESIGN_WAVELENGTH_NM):
    """Rays from film points (x, y on the film plane) toward points (x, y) on the last surface's vertex plane,
    traced out of the lens: (origin, direction, alive) in object space, and the geometric factor
    cos^4(theta) / dz^2 of each (theta from the axis, dz the film-to-plane distance), so that the film irradiance
    per unit scene radiance is E / L = integral over the plane of alive cos^4 / dz^2 dA."""
    geom = Geometry.of(lens)
    o, d = film_rays(geom, film_xy, rear_xy)
    o, d_out, alive = trace(geom, o, d, _indices(lens, wavelength_nm), np.ones(o[0].shape, bool), backward=True)
    dz = geom.z[-1] - geom.film_z
    return o, d_out, alive, d[2] ** 4 / dz ** 2     # cos(theta) = -d_z


def film_rays(geom: Geometry, film_xy, rear_xy):
    """(origin, unit direction) of rays from film points (x, y) toward points (x, y) on the last surface's
    vertex plane, lens coordinates."""
    fx, fy, px, py = np.broadcast_arrays(*(np.asarray(v, float) for v in (*film_xy, *rear_xy)))
    dz = geom.z[-1] - geom.film_z                       # negative: toward the lens
    vx, vy = px - fx, py - fy
    norm = np.sqrt(vx * vx + vy * vy + dz * dz)
    return (fx, fy, np.full(fx.shape, geom.film_z)), (vx / norm, vy / norm, dz / norm)


def _grid_boxes(boxes, n: int):
    """Midpoints of an n x n grid over each box [k, 4] (x0, y0, x1, y1): x, y [k, n * n] and the cells [k, 2]."""
    boxes = np.asarray(boxes, float)
    t = (np.arange(n) + 0.5) / n
    tx, ty = (a.ravel() for a in np.meshgrid(t, t))
    size = boxes[:, 2:] - boxes[:, :2]
    return boxes[:, :1] + tx * size[:, :1], boxes[:, 1:2] + ty * size[:, 1:2], size / n


def _passing(lens, radii, gx, gy, wavelength_nm):
    r = np.broadcast_to(np.asarray(radii, float)[:, None], gx.shape)
    _, _, alive, factor = rear_rays(lens, (r, np.zeros(gx.shape)), (gx, gy), wavelength_nm)
    return alive, factor


def passing_boxes(lens: Prescription, film_radii_m, wavelength_nm: float = DESIGN_WAVELENGTH_NM,
                  grid: int = 32, fine: int = 48) -> np.ndarray:
    """[k, 4] boxes (x0, y0, x1, y1) on the last surface's vertex plane holding the rays from film points at radii
    r (on the +x axis) that pass the lens (NaN where none do): a grid over 1.5 semi-apertures around the axis;
    where no ray passes (a small stop), grids 8 times smaller about the paraxial aim at the exit pupil's centre
    until some do; then a grid over the box found, padded by two cells, and its passing rays' box padded by two of
    its cells."""
    radii = np.atleast_1d(np.asarray(film_radii_m, float))
    geom = Geometry.of(lens)
    z_last = geom.z[-1]
    z_xp = z_last + lens.first_order(wavelength_nm).exit_pupil_m
    aim = radii * (1 - (geom.film_z - z_last) / (geom.film_z - z_xp))
    half = np.full(radii.shape, 1.5 * lens.surfaces[-1].semi_aperture_m)
    centre = np.zeros(radii.shape)
    found = np.full((radii.size, 4), np.nan)
    todo = np.ones(radii.shape, bool)
    while todo.any():
        k = np.nonzero(todo)[0]
        gx, gy, cell = _grid_boxes(np.stack([centre[k] - half[k], -half[k], centre[k] + half[k], half[k]], 1), grid)
        alive, _ = _passing(lens, radii[k], gx, gy, wavelength_nm)
        hit = alive.any(axis=1)
        for j in np.nonzero(hit)[0]:
            found[k[j]] = _padded_box(gx[j], gy[j], cell[j], alive[j])
        todo[k[hit]] = False
        todo[k[~hit][half[k[~hit]] < 1e-9]] = False            # nothing passes at all
        miss = k[~hit]
        half[miss], centre[miss] = half[miss] / 8, aim[miss]
    ok = np.isfinite(found[:, 0])
    if ok.any():
        k = np.nonzero(ok)[0]
        gx, gy, cell = _grid_boxes(found[k], fine)
        alive, _ = _passing(lens, radii[k], gx, gy, wavelength_nm)
        for j in range(k.size):
            found[k[j]] = _padded_box(gx[j], gy[j], cell[j], alive[j])
    return found


def _padded_box(gx, gy, cell, alive) -> list[float]:
    """The box of the grid points that pass, padded by two cells."""
    return [gx[alive].min() - 2 * cell[0], gy[alive].min() - 2 * cell[1],
            gx[alive].max() + 2 * cell[0], gy[alive].max() + 2 * cell[1]]


def exit_pupil_bounds(lens: Prescription, film_radius_m: float, bins: int = 64,
                      wavelengths_nm=(DESIGN_WAVELENGTH_NM,)) -> np.ndarray:
    """[bins, 4] boxes (x0, y0, x1, y1) on the last surface's vertex plane that hold every ray from a film point at
    radius r in bin i (r in [i, i + 1] film_radius / bins, the point on the +x axis) that passes the lens: the union
    of ``passing_boxes`` at three radii of the bin and each wavelength (pbrt-v4's exit pupil bounds [Pharr et al.,
    4th ed., sec. 5.3.3], refined so that a small stop gets a box its size). Rotating the box with the film
    point's azimuth gives the region to sample. A bin no ray passes gets an empty box (0 area)."""
    radii = np.linspace(0.0, film_radius_m, 2 * bins + 1)      # each bin's edges and middle
    pick = 2 * np.arange(bins)[:, None] + np.arange(3)          # [bins, 3] indices into radii
    per = np.stack([passing_boxes(lens, radii, wl)[pick] for wl in wavelengths_nm], 1).reshape(bins, -1, 4)
    with np.errstate(invalid="ignore"):
        boxes = np.stack([np.nanmin(per[..., 0], 1), np.nanmin(per[..., 1], 1), np.nanmax(per[..., 2], 1),
                          np.nanmax(per[..., 3], 1)], 1) if per.size else np.zeros((bins, 4))
    return np.nan_to_num(boxes, nan=0.0)


def film_irradiance_per_radiance(lens: Prescription, film_radius_m, grid: int = 400,
                                 wavelength_nm: float = DESIGN_WAVELENGTH_NM) -> np.ndarray:
    """E / L [sr] at film points (radius r on the +x axis) under a uniform scene radiance L: the integral over the
    last surface's vertex plane of alive cos^4(theta) / dz^2 dA, by the midpoint rule on a grid x grid over the
    box of the passing rays (``passing_boxes``; 0 where none pass)."""
    radii = np.atleast_1d(np.asarray(film_radius_m, float))
    boxes = passing_boxes(lens, radii, wavelength_nm)
    out = np.zeros(radii.size)
    for i, (r, box) in enumerate(zip(radii, boxes)):
        if np.isfinite(box[0]):
            gx, gy, cell = _grid_boxes(box[None], grid)
            alive, factor = _passing(lens, np.array([r]), gx, gy, wavelength_nm)
            out[i] = float(np.sum(factor[alive]) * cell[0, 0] * cell[0, 1])
    return out
