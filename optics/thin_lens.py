"""Thin-lens geometry of the simulated camera: image distance, intrinsic matrix, field of view, depth of field.

All lengths in metres, angles in radians unless a name says otherwise. Formulas (Gaussian thin lens):

* image distance        d_1 = f s / (s - f)                     (1/f = 1/s + 1/d_1, s the focus distance)
* focal length in px    f_x = d_1 / p_x, f_y = d_1 / p_y       (the image distance, not f: focus breathing)
* aperture diameter     A = f / N
* field of view         FOV = 2 atan(d / (2 d_1)), d the sensor width, height or diagonal
* camera equation       E = G L cos^4(theta), G = pi / (4 N^2) (f / d_1)^2   (irradiance per unit radiance)
* blur circle           c(z) = A d_1 |1/z - 1/s|
* hyperfocal distance   H = f^2 / (N c) + f
* depth-of-field limits z_near = s (H - f) / (H + s - 2 f),  z_far = s (H - f) / (H - s)  (infinite for s >= H)

Reference: E. Hecht, Optics, 5th ed., ch. 5; S. F. Ray, Applied Photographic Optics, 3rd ed., ch. 6-7.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .lens import kb_theta
from .lens import vignetting_fraction as lens_vignetting


def irradiance_factor(f_number, focal_length_m, image_distance_m):
    """G = pi / (4 N^2) (f / d1)^2 [sr]: sensor irradiance per unit scene radiance on axis.

    (f / d1)^2 corrects the working f-number N d1 / f for a lens focused closer than infinity.
    """
    return np.pi / (4.0 * f_number**2) * (focal_length_m / image_distance_m) ** 2


def cos4_falloff(shape, K) -> np.ndarray:
    """[H, W] natural vignetting cos^4(theta) of each pixel's chief ray (the camera equation's field factor):
    cos^2(theta) = 1 / (1 + ((u - c_x)/f_x)^2 + ((v - c_y)/f_y)^2) at the OpenCV pixel centres (u, v)."""
    K = np.asarray(K, np.float64)
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    cos2 = 1.0 / (1.0 + ((u - K[0, 2]) / K[0, 0]) ** 2 + ((v - K[1, 2]) / K[1, 1]) ** 2)
    return cos2 ** 2


@dataclass(frozen=True)
class ThinLensCamera:
    """A thin lens focused at ``focus_distance_m`` in front of a ``resolution`` = (W, H) pixel grid.

    ``principal_point_offset_px`` shifts the optical axis from the sensor centre ((W-1)/2, (H-1)/2) in OpenCV
    pixels. ``pinhole`` keeps the geometry of the focused thin lens (same d_1, same K) but a point aperture.
    """

    focal_length_m: float
    f_number: float
    focus_distance_m: float
    pixel_pitch_m: tuple[float, float]
    resolution: tuple[int, int]
    principal_point_offset_px: tuple[float, float] = (0.0, 0.0)
    pinhole: bool = False
    # Aberrations (camsim.optics.lens): Brown-Conrady [k1, k2, p1, p2, k3]; lens glass (catalogue name or (n_d, V_d),
    # None: no dispersion); lateral CA, relative magnification per 100 nm; a vignetting stop (radius, distance) m.
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    glass: str | tuple[float, float] | None = None
    lateral_ca_per_100nm: float = 0.0
    vignetting_stop_m: tuple[float, float] | None = None
    # Kannala-Brandt fisheye [k1, k2, k3, k4] (camsim.optics.lens; r = f theta_d): None for the rectilinear lens.
    fisheye: tuple[float, float, float, float] | None = None

    @property
    def image_distance_m(self) -> float:
        f, s = self.focal_length_m, self.focus_distance_m
        return f * s / (s - f)

    @property
    def aperture_diameter_m(self) -> float:
        return self.focal_length_m / self.f_number

    @property
    def working_f_number(self) -> float:
        """Image-space f-number d_1 / A = N d_1 / f of the cone converging on the sensor (diffraction uses it)."""
        return self.f_number * self.image_distance_m / self.focal_length_m

    @property
    def aperture_radius_m(self) -> float:
        """Radius of the entrance pupil that rays are sampled over (0 for a pinhole)."""
        return 0.0 if self.pinhole else 0.5 * self.aperture_diameter_m

    @property
    def irradiance_factor(self) -> float:
        """G = pi / (4 N^2) (f / d_1)^2 [sr] of this lens (``irradiance_factor``)."""
        return irradiance_factor(self.f_number, self.focal_length_m, self.image_distance_m)

    @property
    def principal_point_px(self) -> tuple[float, float]:
        w, h = self.resolution
        return (0.5 * (w - 1) + self.principal_point_offset_px[0], 0.5 * (h - 1) + self.principal_point_offset_px[1])

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix in OpenCV's pixel convention."""
        d1 = self.image_distance_m
        cx, cy = self.principal_point_px
        return np.array([[d1 / self.pixel_pitch_m[0], 0.0, cx], [0.0, d1 / self.pixel_pitch_m[1], cy], [0, 0, 1.0]])

    @property
    def sensor_size_m(self) -> tuple[float, float]:
        return (self.resolution[0] * self.pixel_pitch_m[0], self.resolution[1] * self.pixel_pitch_m[1])

    def fov_deg(self) -> dict[str, float]:
        """Horizontal, vertical and diagonal field of view, 2 atan(d / 2 d_1), in degrees; a fisheye's 2 theta with
        theta_d(theta) = d / 2 d_1 (lens.kb_theta; may pass 180)."""
        w, h = self.sensor_size_m
        d1 = self.image_distance_m
        if self.fisheye is not None:
            fov = lambda d: math.degrees(2.0 * float(kb_theta(d / (2.0 * d1), self.fisheye)))  # noqa: E731
        else:
            fov = lambda d: math.degrees(2.0 * math.atan(d / (2.0 * d1)))  # noqa: E731
        return {"horizontal": fov(w), "vertical": fov(h), "diagonal": fov(math.hypot(w, h))}

    def corner_radius_m(self) -> float:
        """Distance of the image's farthest pixel corner from the optical axis, on the film."""
        w, h = self.resolution
        cx, cy = self.principal_point_px
        return math.hypot(max(abs(-0.5 - cx), abs(w - 0.5 - cx)) * self.pixel_pitch_m[0],
                          max(abs(-0.5 - cy), abs(h - 0.5 - cy)) * self.pixel_pitch_m[1])

    def relative_illumination(self, film_radius_m) -> np.ndarray:
        """E(r) / E(0) at film radius r: cos^4 of the chief ray, tan(theta) = r / d_1 (the natural vignetting of
        the camera equation), times the vignetting stop's transmitted fraction (distortion left out)."""
        t = np.asarray(film_radius_m, np.float64) / self.image_distance_m
        out = 1.0 / (1.0 + t * t) ** 2
        if self.vignetting_stop_m is not None and not self.pinhole:
            out = out * lens_vignetting(t, self.aperture_radius_m, self.focus_distance_m, *self.vignetting_stop_m)
        return out

    def blur_diameter_m(self, object_distance_m) -> np.ndarray:
        """Blur-circle diameter on the sensor, c = A d_1 |1/z - 1/s| (0 for a pinhole)."""
        z = np.asarray(object_distance_m, dtype=float)
        a = 0.0 if self.pinhole else self.aperture_diameter_m
        return a * self.image_distance_m * np.abs(1.0 / z - 1.0 / self.focus_distance_m)

    def depth_of_field(self, circle_of_confusion_m: float) -> dict[str, float]:
        """Hyperfocal distance and near/far limits of acceptable sharpness for circle of confusion c."""
        f, n, s = self.focal_length_m, self.f_number, self.focus_distance_m
        hyperfocal = f * f / (n * circle_of_confusion_m) + f
        near = s * (hyperfocal - f) / (hyperfocal + s - 2.0 * f)
        far = s * (hyperfocal - f) / (hyperfocal - s) if s < hyperfocal else math.inf
        return {"circle_of_confusion_um": circle_of_confusion_m * 1e6, "hyperfocal_m": hyperfocal,
                "near_m": near, "far_m": far, "total_m": far - near}

    def lens_record(self) -> dict[str, float | bool]:
        """The physical lens as written into camera.json (aberration keys only where one is configured)."""
        record = {"focal_length_mm": self.focal_length_m * 1e3, "f_number": self.f_number,
                  "focus_distance_m": self.focus_distance_m, "image_distance_mm": self.image_distance_m * 1e3,
                  "aperture_diameter_mm": self.aperture_diameter_m * 1e3, "pinhole": self.pinhole}
        if self.glass is not None:
            record["glass"] = self.glass if isinstance(self.glass, str) else {"n_d": self.glass[0],
                                                                              "V_d": self.glass[1]}
        if self.lateral_ca_per_100nm:
            record["lateral_ca_per_100nm"] = self.lateral_ca_per_100nm
        if self.vignetting_stop_m is not None:
            record["vignetting_stop"] = {"radius_mm": self.vignetting_stop_m[0] * 1e3,
                                         "distance_mm": self.vignetting_stop_m[1] * 1e3}
        return record
