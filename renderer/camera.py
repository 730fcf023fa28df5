"""The physical camera as a Mitsuba sensor plugin: an ideal thin lens (or a pinhole) in front of a pixel grid.

Geometry, in the OpenCV camera frame (x right, y down, z forward) with the lens at the origin:

* a film position (u, v) in OpenCV pixels maps to the chief-ray direction ((u - c_x) p_x, (v - c_y) p_y, d_1),
  where p is the pixel pitch and d_1 = f s / (s - f) the image distance of the thin lens focused at s
  (Gaussian lens equation 1/f = 1/s + 1/d_1), so f_x = d_1 / p_x: focusing changes the field of view;
* every ray from that film point through a point on the aperture disc (radius A/2, A = f / N) passes through the
  point of the focus plane z = s that the chief ray reaches (the thin lens images that plane sharply);
* the ray weight is cos^4(theta) of the chief ray (film point through the lens centre), so the film records the
  pupil-averaged radiance times the natural vignetting, <L> cos^4(theta), and the sensor applies the paraxial
  camera equation E = pi / (4 N^2) (f / d_1)^2 <L> cos^4(theta) (DESIGN.md). Weighting each ray by its own
  cos^4 instead would give the irradiance behind a flat disc aperture, which on axis is smaller by
  1 / (1 + (A / 2 d_1)^2) (1.5 % at f/4, 11 % at f/1.4): real lenses obey the sine condition, not that.

Mitsuba's sensor frame has x left and y up; ``to_world`` follows that convention (see ``renderer.pose``), and the
OpenCV film coordinates are flipped to it here, in one place. Every number that can change between renders is
held as an opaque Dr.Jit value so a new camera setting reuses the compiled kernel.

Fisheye (``fisheye`` with ``kb1``..``kb4``): the Kannala-Brandt projection r = f theta_d, theta_d = theta (1 + k1
theta^2 + ... + k4 theta^8), inverted by Newton's method in the kernel, fields of view to 180 degrees and beyond
(``_sample_fisheye_ray``); it is its own kernel, so the other paths do not change.

Lens aberrations (``camsim.optics.lens``, each optional; without any of them the kernel is exactly the ideal lens's):
the film point is a distorted position, inverted by Newton iterations to the undistorted chief ray (Brown-Conrady
``k1 k2 k3 p1 p2``), first divided by the lateral-CA magnification m(lambda) (``lateral_ca_per_100nm``); the
glass's dispersion (``power_ratio_table``: (n(lambda) - 1) / (n_d - 1) on a wavelength grid) moves the plane of
best focus to 1/s(lambda) = 1/f(lambda) - 1/d_1; a stop (``stop_radius_m`` at ``stop_distance_m`` in front of
the lens) removes the rays that miss it. With distortion or lateral CA the weight is cos^4(theta) / (det J m^2)
(the flux of the ideal lens spread over the distorted, magnified area). Wavelength-dependent geometry needs one
wavelength per ray: Mitsuba's spectral variants carry four per ray, so with dispersion or lateral CA only the
first (hero) wavelength keeps a weight, times 4 (an unbiased estimate of the same four-lane mean).

A lensfun lens (``camsim.optics.lensfun``, ``lensfun_*``) on the same path: the film point is the hero wavelength's
image; the TCA's radial map (its coefficients a parabola in wavelength) is inverted to the green image, lensfun's
radial distortion to the undistorted chief ray (Newton on the radius, det J = (r_d / r) dr_d/dr for each), and its
measured relative illumination V at the film point replaces cos^4 / det J as the weight.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

from ..optics import lens as lens_math
from ..optics import lensfun as lensfun_math
from ..optics import raytrace
from . import motion as motion_math

PLUGIN_NAME = "camsim_camera"
_DRJIT_OPS = type("DrJitOps", (), {"sqrt": staticmethod(lambda v: dr.sqrt(dr.maximum(v, 0.0))),
                                   "where": staticmethod(dr.select)})()


class PhysicalCamera(mi.Sensor):
    """Thin-lens (``aperture_radius_m`` > 0) or pinhole camera with principal-point offset and non-square pixels.

    Properties: ``image_distance_m``, ``focus_distance_m``, ``aperture_radius_m`` (0: pinhole),
    ``pitch_x_m``, ``pitch_y_m``, ``cx_px``, ``cy_px`` (OpenCV convention), ``irradiance_weight`` (apply cos^4;
    off for a plain radiance image), ``to_world``, ``film``, ``sampler``; optional aberrations: ``k1``, ``k2``,
    ``p1``, ``p2``, ``k3`` (OpenCV distortion), ``lateral_ca_per_100nm``, ``power_ratio_table`` (comma-separated
    (n - 1)/(n_d - 1) from ``power_ratio_start_nm`` every ``power_ratio_step_nm``, with ``focal_length_m`` f_d),
    ``stop_radius_m`` and ``stop_distance_m`` (mechanical vignetting). With ``motion`` (and ``shutter_open`` 0,
    ``shutter_close`` 1, so the integrator passes a uniform time sample): ``velocity_m_per_s``,
    ``angular_velocity_rad_per_s`` (sensor frame), ``exposure_time_s``, ``line_time_s``, ``window_open_s``,
    ``window_close_s`` (see ``renderer.motion``); without it the kernel has no time dependence at all.
    """

    def __init__(self, props: mi.Properties):
        super().__init__(props)
        d1, focus = props.get("image_distance_m"), props.get("focus_distance_m")
        pitch = (props.get("pitch_x_m"), props.get("pitch_y_m"))
        principal_point = (props.get("cx_px"), props.get("cy_px"))
        film = self.film()
        size, offset = film.crop_size(), film.crop_offset()
        # position sample in [0, 1]^2 of the crop -> film point in Mitsuba's sensor frame (x left, y up): OpenCV
        # pixel u = sample * size + offset - 0.5 (Mitsuba puts the first pixel centre at 0.5, OpenCV at 0),
        # x_cv = (u - c) p, and x_mitsuba = -x_cv, folded into one affine map.
        self.film_scale = dr.opaque(mi.Vector2f, [-size[i] * pitch[i] for i in range(2)])
        self.film_offset = dr.opaque(mi.Vector2f, [-(offset[i] - 0.5 - principal_point[i]) * pitch[i]
                                                   for i in range(2)])
        self.image_distance = dr.opaque(mi.Float, d1)
        self.focus_distance = dr.opaque(mi.Float, focus)
        self.focus_over_d1 = dr.opaque(mi.Float, focus / d1)
        self.aperture_radius = dr.opaque(mi.Float, props.get("aperture_radius_m", 0.0))
        self.irradiance_weight = props.get("irradiance_weight", True)
        self.m_needs_sample_3 = True
        self._init_aberrations(props, d1, focus)
        self.motion = props.get("motion", False)
        # to_world scales metres into the units of a user's scene: directions need normalising after it
        self.scaled = props.get("scaled_to_scene", False)
        if self.motion:
            self.rows, self.row_offset = dr.opaque(mi.Float, size[1]), dr.opaque(mi.Float, offset[1])
            self.velocity = dr.opaque(mi.Vector3f, list(props.get("velocity_m_per_s")))
            self.angular_velocity = dr.opaque(mi.Vector3f, list(props.get("angular_velocity_rad_per_s")))
            self.shutter = [dr.opaque(mi.Float, props.get(k)) for k in
                            ("line_time_s", "exposure_time_s", "window_open_s", "window_close_s")]

    def _init_aberrations(self, props, d1, focus):
        """Optional lens aberrations. Which are on is structural (a different kernel); their values are opaque."""
        dist = [props.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")]
        self.distortion = any(v != 0.0 for v in dist)
        self.dist = [dr.opaque(mi.Float, v) for v in dist]
        lateral = props.get("lateral_ca_per_100nm", 0.0)
        self.lateral_ca = lateral != 0.0
        self.lateral_per_nm = dr.opaque(mi.Float, lateral / 100.0)
        table = props.get("power_ratio_table", "")
        self.dispersion = bool(table)
        if self.dispersion:
            values = [float(v) for v in table.split(",")]
            self.power_table = mi.Float(values)
            dr.make_opaque(self.power_table)
            self.table_last = dr.opaque(mi.UInt32, len(values) - 2)
            self.table_start = dr.opaque(mi.Float, props.get("power_ratio_start_nm"))
            self.table_inv_step = dr.opaque(mi.Float, 1.0 / props.get("power_ratio_step_nm"))
            self.inv_focal_length_d = dr.opaque(mi.Float, 1.0 / props.get("focal_length_m"))
        self.inv_d1 = dr.opaque(mi.Float, 1.0 / d1)
        self.inv_focus = dr.opaque(mi.Float, 1.0 / focus)
        stop_radius = props.get("stop_radius_m", 0.0)
        self.stop = stop_radius > 0.0
        self.stop_radius_sq = dr.opaque(mi.Float, stop_radius ** 2)
        self.stop_distance = dr.opaque(mi.Float, props.get("stop_distance_m", 0.0))
        self._init_lensfun(props)
        self.hero_wavelength = self.dispersion or self.lateral_ca or self.lensfun_tca
        self.aberrated = self.distortion or self.hero_wavelength or self.stop or self.lensfun_distortion \
            or self.lensfun_vignetting
        # Fisheye (Kannala-Brandt): a different projection, so a different kernel; off, nothing above changes.
        self.fisheye = props.get("fisheye", False)
        self.kb = [dr.opaque(mi.Float, props.get(k, 0.0)) for k in ("kb1", "kb2", "kb3", "kb4")]
        self.real_lens = props.get("real_lens", False)
        if self.real_lens:
            self._init_real_lens(props)

    def _init_lensfun(self, props):
        """A lensfun profile in the plugin's units (``optics.lensfun.LensfunCamera.kernel_properties``); each part
        present is structural, its coefficients opaque."""
        def coefficients(key):
            text = props.get(key, "")
            return [dr.opaque(mi.Float, float(v)) for v in text.split(",")] if text else None

        self.lf_distortion = coefficients("lensfun_distortion")
        self.lensfun_distortion = self.lf_distortion is not None
        self.lf_tca = [coefficients("lensfun_tca_b"), coefficients("lensfun_tca_r")]
        self.lensfun_tca = self.lf_tca[0] is not None
        self.lf_vignetting = coefficients("lensfun_vignetting")
        self.lensfun_vignetting = self.lf_vignetting is not None

    def _lensfun_inverse(self, xd, yd, c):
        """The point (x, y) that the radial map x_d = x sum c_i r^i sends to (xd, yd), and its det J."""
        rho_d = dr.sqrt(dr.square(xd) + dr.square(yd))
        rho = lensfun_math.radial_inverse(rho_d, c)
        factor = lensfun_math.radial_factor(rho, c)
        return xd / factor, yd / factor, factor * lensfun_math.radial_derivative(rho, c)

    def _init_real_lens(self, props):
        """A prescription traced exactly (``renderer.real_lens``): surfaces, glass tables and exit-pupil bounds.
        The number of surfaces, which is the stop and whether the glasses disperse are structural; every value is
        opaque."""
        def floats(key):
            return [float(v) for v in props.get(key).split(",")]

        z, curvature, radius_sq = floats("lens_z_m"), floats("lens_curvature"), floats("lens_radius_sq_m2")
        stops = [v == "1" for v in props.get("lens_stop").split(",")]
        aspheric = {}
        if props.has_property("lens_conic"):   # even aspheres: which surfaces are is structural, values opaque
            conic = floats("lens_conic")
            coefficients = [[float(v) for v in a.split(",") if v] for a in props.get("lens_aspheric").split(";")]
            flags = tuple(k != 0.0 or any(a) for k, a in zip(conic, coefficients))
            aspheric = {"conic": tuple(dr.opaque(mi.Float, k) for k in conic),
                        "aspheric": tuple(tuple(dr.opaque(mi.Float, v) for v in a) for a in coefficients),
                        "asphere": flags}
        self.lens_geometry = raytrace.Geometry(
            tuple(dr.opaque(mi.Float, v) for v in z), tuple(dr.opaque(mi.Float, v) for v in curvature),
            tuple(dr.opaque(mi.Float, v) for v in radius_sq), tuple(stops), 0.0, **aspheric)
        self.lens_film_z = dr.opaque(mi.Float, props.get("lens_film_z_m"))
        self.lens_rear_z = dr.opaque(mi.Float, z[-1])
        self.lens_pupil_z = dr.opaque(mi.Float, props.get("lens_pupil_z_m"))
        self.lens_weight_scale = dr.opaque(mi.Float, props.get("lens_weight_scale"))
        # refractive index of each medium (object space, then after each surface) per wavelength, or a constant
        self.lens_media = len(z) + 1
        self.lens_dispersive = bool(props.get("lens_dispersive", False))
        table = floats("lens_index_table")
        if self.lens_dispersive:
            self.lens_table = mi.Float(table)
            dr.make_opaque(self.lens_table)
            self.lens_table_size = int(props.get("lens_table_size"))
            self.lens_table_start = dr.opaque(mi.Float, props.get("lens_table_start_nm"))
            self.lens_table_inv_step = dr.opaque(mi.Float, 1.0 / props.get("lens_table_step_nm"))
            self.hero_wavelength = True
        else:
            self.lens_indices = [dr.opaque(mi.Float, v) for v in table]
        bounds = floats("lens_bounds_m")
        self.lens_bounds = mi.Float(bounds)
        dr.make_opaque(self.lens_bounds)
        self.lens_bins = len(bounds) // 4
        self.lens_inv_bin = dr.opaque(mi.Float, self.lens_bins / props.get("lens_bounds_radius_m"))

    def sample_ray(self, time, sample1, sample2, sample3, active=True):
        # Mitsuba shifts the four wavelengths of a ray by quarters of the film's CDF: (u + j/4) mod 1. Given u/4
        # they become (u + j) / 4, one per quarter, so the sampler's stratification of u over a pixel's samples
        # stratifies the CDF in 4 spp strata instead of spp: 13x less render variance than Mitsuba's thinlens on
        # the default scene, 7x on a D65 flat field (stratified, 2 x 16 spp; benchmarks/render_noise.py). The hero
        # wavelength of a dispersive lens must cover the whole CDF on its own, so it keeps u.
        u = sample1 if self.hero_wavelength else sample1 * 0.25
        wavelengths, weight = self.sample_wavelengths(dr.zeros(mi.SurfaceInteraction3f), u, active)
        film_xy = dr.fma(sample2, self.film_scale, self.film_offset)  # on the virtual image plane z = d1
        if self.fisheye:
            return self._sample_fisheye_ray(time, wavelengths, weight, film_xy, sample2, sample3)
        if self.real_lens:
            return self._sample_real_lens_ray(time, wavelengths, weight, film_xy, sample2, sample3)
        if self.aberrated:
            return self._sample_aberrated_ray(time, wavelengths, weight, film_xy, sample2, sample3)
        # The ray through the aperture point that reaches the focus-plane point on the chief ray.
        lens = mi.warp.square_to_uniform_disk_concentric(sample3) * self.aperture_radius
        direction = dr.normalize(mi.Vector3f(film_xy.x * self.focus_over_d1 - lens.x,
                                             film_xy.y * self.focus_over_d1 - lens.y, self.focus_distance))
        ray, weight = self._world_ray(time, sample2, lens, direction, wavelengths, weight)
        if self.irradiance_weight:
            # cos^2 of the chief ray (film point to lens centre); weight by cos^4.
            d1_sq = dr.square(self.image_distance)
            cos2 = d1_sq / (dr.squared_norm(film_xy) + d1_sq)
            weight *= dr.square(cos2)
        return ray, weight

    def _sample_aberrated_ray(self, time, wavelengths, weight, film_xy, sample2, sample3):
        # Distorted normalised OpenCV coordinates of the film point (Mitsuba's x, y are OpenCV's -x, -y).
        xd, yd = -film_xy.x * self.inv_d1, -film_xy.y * self.inv_d1
        area = mi.Float(1.0)
        if self.lensfun_vignetting:
            # lensfun's measured fall-off at the film point (it holds the cos^4 and the distortion's area)
            fall_off = lensfun_math.relative_illumination(dr.sqrt(dr.square(xd) + dr.square(yd)), self.lf_vignetting)
        if self.lensfun_tca:
            # the hero wavelength's image against the green one: the parabola through blue, green and red
            c = lensfun_math.tca_blend(wavelengths[0], *self.lf_tca, dr.clip) + (0.0, 0.0)
            xd, yd, area = self._lensfun_inverse(xd, yd, c)
        if self.lensfun_distortion:
            xd, yd, det_j = self._lensfun_inverse(xd, yd, self.lf_distortion)
            area *= det_j
        if self.lateral_ca:
            m = dr.fma(wavelengths[0] - lens_math.LAMBDA_D_NM, self.lateral_per_nm, 1.0)
            xd, yd, area = xd / m, yd / m, dr.square(m)
        if self.distortion:
            x, y, det_j = lens_math.undistort(xd, yd, self.dist)
            area *= det_j
        else:
            x, y = xd, yd
        inv_s = self.inv_focus
        if self.dispersion:
            # 1/s(lambda) = 1/f(lambda) - 1/d1, 1/f(lambda) = power ratio / f_d, the ratio interpolated linearly.
            pos = (wavelengths[0] - self.table_start) * self.table_inv_step
            i = mi.UInt32(dr.clip(dr.floor(pos), 0, self.table_last))
            t = pos - mi.Float(i)
            ratio = dr.lerp(dr.gather(mi.Float, self.power_table, i), dr.gather(mi.Float, self.power_table, i + 1), t)
            inv_s = ratio * self.inv_focal_length_d - self.inv_d1
        lens = mi.warp.square_to_uniform_disk_concentric(sample3) * self.aperture_radius
        # Through the lens point toward the focus-plane point (-x, -y, 1) / inv_s of the chief ray.
        slope = mi.Vector2f(-x - lens.x * inv_s, -y - lens.y * inv_s)
        if self.stop:
            at_stop = lens + slope * self.stop_distance
            weight = dr.select(dr.squared_norm(at_stop) <= self.stop_radius_sq, weight, 0.0)
        direction = dr.normalize(mi.Vector3f(slope.x, slope.y, 1.0))
        ray, weight = self._world_ray(time, sample2, lens, direction, wavelengths, weight)
        if self.irradiance_weight:
            weight *= fall_off if self.lensfun_vignetting else \
                dr.square(dr.rcp(1.0 + dr.square(x) + dr.square(y))) / area
        if self.hero_wavelength:
            weight *= mi.Spectrum(4.0, 0.0, 0.0, 0.0)
        return ray, weight

    def _sample_fisheye_ray(self, time, wavelengths, weight, film_xy, sample2, sample3):
        """Kannala-Brandt fisheye (``camsim.optics.lens``): the film point's normalised radius is theta_d; the
        chief ray w leaves at theta = theta_d^-1 (Newton) along the film point's azimuth, so any theta < pi works
        (no division by cos theta). The entrance pupil (radius A/2) faces the field: it is the disc through the
        lens centre perpendicular to w (a fisheye's pupil turns towards the field), and the thin lens images the
        sphere of radius s sharply, so every ray from the pupil goes to the point s w. Weight: the fisheye
        irradiance sin theta / (theta_d theta_d') relative to the axis (``lens.kb_relative_irradiance``)."""
        xd, yd = -film_xy.x * self.inv_d1, -film_xy.y * self.inv_d1   # OpenCV normalised (Mitsuba x, y flipped)
        theta_d = dr.sqrt(dr.square(xd) + dr.square(yd))
        theta = lens_math.kb_theta(theta_d, self.kb)
        sin_t, cos_t = dr.sincos(theta)
        # sin(theta) / theta_d, -> 1 on the axis (theta_d'(0) = 1): the azimuth's unit vector times sin theta.
        ratio = dr.select(theta_d > 1e-7, sin_t / theta_d, 1.0)
        chief = mi.Vector3f(-xd * ratio, -yd * ratio, cos_t)           # Mitsuba frame (x left, y up, z forward)
        disc = mi.warp.square_to_uniform_disk_concentric(sample3) * self.aperture_radius
        pupil = mi.Frame3f(chief).to_world(mi.Vector3f(disc.x, disc.y, 0.0))
        direction = dr.normalize(chief * self.focus_distance - pupil)
        ray, weight = self._world_ray(time, sample2, pupil, direction, wavelengths, weight, pupil.z)
        if self.irradiance_weight:
            weight *= dr.select(theta_d > 1e-7, sin_t / (theta_d * lens_math.kb_theta_d_derivative(theta, self.kb)),
                                1.0)
        return ray, weight

    def _sample_real_lens_ray(self, time, wavelengths, weight, film_xy, sample2, sample3):
        """A real lens (``renderer.real_lens``): from the film point toward a point of the exit-pupil box of its
        radius bin on the last surface's vertex plane, rotated to the film point's azimuth, traced out through
        every surface (``optics.raytrace.trace``). Lens coordinates: z toward the film, x = OpenCV's x, y = -y;
        the film point of OpenCV pixel (u, v) is (-(u - c_x) p_x, (v - c_y) p_y) (the image is inverted), i.e.
        (film_xy.x, -film_xy.y). Weight: E / L = integral of cos^4(theta) / dz^2 dA over the plane, estimated by
        alive cos^4 / dz^2 times the box's area, times ``lens_weight_scale`` (1 / G of the camera equation the
        sensor applies, so that film x G is the irradiance)."""
        fx, fy = film_xy.x, -film_xy.y
        r = dr.sqrt(dr.square(fx) + dr.square(fy))
        i = mi.UInt32(dr.clip(dr.floor(r * self.lens_inv_bin), 0, self.lens_bins - 1))
        x0, y0 = dr.gather(mi.Float, self.lens_bounds, 4 * i), dr.gather(mi.Float, self.lens_bounds, 4 * i + 1)
        x1, y1 = dr.gather(mi.Float, self.lens_bounds, 4 * i + 2), dr.gather(mi.Float, self.lens_bounds, 4 * i + 3)
        bx, by = dr.lerp(x0, x1, sample3.x), dr.lerp(y0, y1, sample3.y)
        cos_a = dr.select(r > 0, fx / r, 1.0)
        sin_a = dr.select(r > 0, fy / r, 0.0)
        px, py = bx * cos_a - by * sin_a, bx * sin_a + by * cos_a
        dz = self.lens_rear_z - self.lens_film_z
        vx, vy = px - fx, py - fy
        inv_len = dr.rsqrt(dr.square(vx) + dr.square(vy) + dr.square(dz))
        origin = (fx, fy, mi.Float(self.lens_film_z))
        direction = (vx * inv_len, vy * inv_len, dz * inv_len)
        if self.lens_dispersive:
            pos = (wavelengths[0] - self.lens_table_start) * self.lens_table_inv_step
            j = mi.UInt32(dr.clip(dr.floor(pos), 0, self.lens_table_size - 2))
            t = pos - mi.Float(j)
            indices = [dr.lerp(dr.gather(mi.Float, self.lens_table, m * self.lens_table_size + j),
                               dr.gather(mi.Float, self.lens_table, m * self.lens_table_size + j + 1), t)
                       for m in range(self.lens_media)]
        else:
            indices = self.lens_indices
        (ox, oy, oz), (dx, dy, dzo), alive = raytrace.trace(self.lens_geometry, origin, direction, indices,
                                                            mi.Bool(True), backward=True, ops=_DRJIT_OPS)
        cos2 = dr.square(dz * inv_len)
        area = (x1 - x0) * (y1 - y0)
        weight = weight * dr.select(alive, dr.square(cos2) / dr.square(dz) * area * self.lens_weight_scale, 0.0)
        # lens -> OpenCV (x, -y, z_pupil - z) -> Mitsuba's sensor frame (x left, y up): (-x, y, z_pupil - z)
        point = mi.Vector3f(-ox, oy, self.lens_pupil_z - oz)
        dirn = dr.normalize(mi.Vector3f(-dx, dy, -dzo))
        ray, weight = self._world_ray(time, sample2, point, dirn, wavelengths, weight, point.z)
        if self.lens_dispersive:
            weight *= mi.Spectrum(4.0, 0.0, 0.0, 0.0)
        return ray, weight

    def _world_ray(self, time, sample2, lens, direction, wavelengths, weight, lens_z=None):
        """The ray from lens point ``lens`` (in the plane z = 0, or at ``lens_z``) along ``direction`` (camera
        frame) in the world, at the ray's time."""
        to_world = self.world_transform()
        z = 0.0 if lens_z is None else lens_z
        if not self.motion:
            world_direction = to_world @ direction
            if self.scaled:
                world_direction = dr.normalize(world_direction)
            return mi.Ray3f(to_world @ mi.Point3f(lens.x, lens.y, z), world_direction, time, wavelengths), weight
        # The film row gives the shutter window; the pose at the ray's time turns and shifts the ray.
        row = dr.floor(sample2.y * self.rows) + self.row_offset
        time, time_weight = motion_math.ray_time(time, row, *self.shutter)
        turn = self.angular_velocity * time
        origin = to_world @ mi.Point3f(motion_math.rotate(mi.Vector3f(lens.x, lens.y, z), turn))
        world_direction = to_world @ motion_math.rotate(direction, turn)
        if self.scaled:
            world_direction = dr.normalize(world_direction)
        ray = mi.Ray3f(origin + self.velocity * time, world_direction, time, wavelengths)
        return ray, weight * time_weight

    def sample_ray_differential(self, time, sample1, sample2, sample3, active=True):
        ray, weight = self.sample_ray(time, sample1, sample2, sample3, active)
        return mi.RayDifferential3f(ray), weight

    def bbox(self):
        return mi.ScalarBoundingBox3f(self.world_transform().translation())

    def to_string(self):
        return f"PhysicalCamera[film={self.film()}]"


def register() -> None:
    """Make ``type: camsim_camera`` available to ``mi.load_dict`` (idempotent)."""
    mi.register_sensor(PLUGIN_NAME, lambda props: PhysicalCamera(props))
