"""Per-pixel ground truth of a view over a loaded Mitsuba scene: depth, ray length, surface normal, shape index and
the thin-lens blur-circle map, and its OpenEXR writer.

Which ray the truth refers to: for every pixel (u, v) (OpenCV convention, pixel centres at integer u, v), the
CHIEF RAY through the pixel centre and the lens centre, i.e. the ray from the camera centre C = -R^T t along the
UNDISTORTED direction of the pixel: the normalised point (x, y) with distort(x, y) = K^-1 (u, v, 1) (the ideal
thin lens's direction; without distortion simply K^-1 (u, v, 1)), direction R^T (x, y, 1) / |(x, y, 1)| in the
world; a Kannala-Brandt fisheye's at theta = theta_d^-1(|K^-1 (u, v, 1)|); a real (or lensfun) lens's from its ray
map (the real chief ray, seen from the entrance pupil's centre, not the fitted K and distortion). It is the ray
the focused lens images onto that pixel centre; the rendered pixel integrates the pixel area and the aperture
around it, so edges and blurred regions of the render are not point samples of this truth.

Frames and units: world (scene) coordinates are in scene units, X_scene = X_m / unit_m; every map is in SI and in
the OpenCV camera frame (x right, y down, z forward, X_c = R X_m + t).

Maps ([H, W] float32 unless said, row v, column u):

* ``depth_m``: z of the hit point in the OpenCV camera frame (distance along the optical axis), metres;
* ``distance_m``: length of the chief ray from C to the hit point, metres;
* ``normal`` [H, W, 3]: the GEOMETRIC surface normal si.n (not the shading normal, so no interpolated vertex
  normals or normal maps) in the OpenCV camera frame, unit length, flipped to face the camera (n . ray < 0);
* ``shape_index``: index of the hit shape in ``shape_order(scene)``, the scene's shapes sorted by Mitsuba id
  and then by bounding box (``scene.shapes()`` itself comes in a different order from one load of the same file
  to the next); float32 holding an integer; a hit on a shape inside an instanced ``shapegroup`` gets the index
  of its ``instance``. ``shape_ids`` lists the ids in that order (the EXR's ``shapeIds`` attribute);
* ``coc_px``: blur-circle diameter c = A d_1 |1/z - 1/s| (``ThinLensCamera.blur_diameter_m`` at z = depth_m) in
  pixels of the x pitch; 0 for a pinhole lens.

No surface (the chief ray hits nothing): depth_m, distance_m and coc_px are +inf, normal is (0, 0, 0) and
shape_index is -1. ``np.isfinite(maps["depth_m"])`` is the hit mask.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..optics import lens as lens_model
from ..optics.poses import camera_center

# Undistorted directions: the camera plugin's NEWTON_STEPS in float64, then UNDISTORT_STEPS for any pixel whose
# direction distort() does not send back onto its centre within UNDISTORT_TOLERANCE_PX.
UNDISTORT_STEPS = 20
UNDISTORT_TOLERANCE_PX = 1e-6

CHIEF_RAY = ("chief ray through the pixel centre (OpenCV pixel convention: centre of pixel (u, v) at integer "
             "u, v) and the lens centre, along the undistorted direction")
CHANNELS = {
    "depth.Z": ("depth_m", "depth: z of the hit point in the OpenCV camera frame (x right, y down, z forward), "
                           "metres along the optical axis; inf where the chief ray hits no surface"),
    "distance.Z": ("distance_m", "length of the chief ray from the camera centre to the hit point, metres; inf "
                                 "where it hits no surface"),
    "normal.X": ("normal", "geometric surface normal, OpenCV camera frame, unit, facing the camera; x component; "
                           "0 where no surface"),
    "normal.Y": ("normal", "as normal.X, y component (down)"),
    "normal.Z": ("normal", "as normal.X, z component (forward)"),
    "shape.index": ("shape_index", "index of the hit shape in the shapeIds attribute's list (the scene's "
                                   "shapes sorted by Mitsuba id, then bounding box; an integer stored as "
                                   "float32; the instance's index for shapes in an instanced shapegroup); -1 "
                                   "where no surface"),
    "coc.Y": ("coc_px", "thin-lens blur-circle diameter c = A d1 |1/z - 1/s| at z = depth, in pixels of the "
                        "horizontal pixel pitch; 0 for a pinhole lens; inf where no surface"),
}


def _redistortion_error_px(x, y, xd, yd, dist, K):
    xr, yr = lens_model.distort(x, y, dist)
    return np.hypot((xr - xd) * K[0, 0], (yr - yd) * K[1, 1])


def pixel_directions_camera(lens) -> np.ndarray:
    """[H*W, 3] float64 unit directions in the OpenCV camera frame of the chief rays of all pixel centres, row
    major (index v*W + u): the undistorted normalised point (x, y, 1) of each pixel, normalised; for a real or
    lensfun lens its ray map (``ray_map``: the real chief ray), for a Kannala-Brandt fisheye the direction at
    theta = theta_d^-1(r_d) along the pixel's azimuth (any theta < pi)."""
    w, h = (int(n) for n in lens.resolution)
    K = np.asarray(lens.K, np.float64)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    if hasattr(lens, "ray_map"):
        x, y = lens.ray_map(u.ravel(), v.ravel())
        d = np.stack([x, y, np.ones_like(x)], axis=1)
        return d / np.linalg.norm(d, axis=1, keepdims=True)
    xd = ((u - K[0, 2]) / K[0, 0]).ravel()
    yd = ((v - K[1, 2]) / K[1, 1]).ravel()
    if getattr(lens, "fisheye", None) is not None:
        theta_d = np.hypot(xd, yd)
        theta = lens_model.kb_theta(theta_d, tuple(float(c) for c in lens.fisheye), steps=UNDISTORT_STEPS)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(theta_d > 0, np.sin(theta) / theta_d, 1.0)
        return np.stack([xd * ratio, yd * ratio, np.cos(theta)], axis=1)
    dist = tuple(float(c) for c in lens.distortion)
    if any(dist):
        with np.errstate(all="ignore"):
            # The camera plugin's fixed Newton steps first; pixels not yet within the tolerance are redone with
            # more steps (typically none: NEWTON_STEPS converges for realistic lenses).
            x, y, det = lens_model.undistort(xd, yd, dist)
            err_px = _redistortion_error_px(x, y, xd, yd, dist, K)
            redo = ~(err_px <= UNDISTORT_TOLERANCE_PX)
            if redo.any():
                x[redo], y[redo], det[redo] = lens_model.undistort(xd[redo], yd[redo], dist, steps=UNDISTORT_STEPS)
                err_px[redo] = _redistortion_error_px(x[redo], y[redo], xd[redo], yd[redo], dist, K)
        bad = ~(np.isfinite(err_px) & (err_px <= UNDISTORT_TOLERANCE_PX) & (det > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"truth maps: the distortion {list(dist)} cannot be inverted at pixel "
                             f"({i % w}, {i // w}) (Newton residual {err_px[i]:.3g} px, det J {det[i]:.3g})")
    else:
        x, y = xd, yd
    d = np.stack([x, y, np.ones_like(x)], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def chief_rays(lens, R, t, unit_m: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(origins [N, 3], directions [N, 3]) float64, N = W*H in row-major order (index v*W + u), in WORLD (scene)
    coordinates: the chief ray of every pixel, from the camera centre C = -R^T t (metres; C / unit_m in scene
    units) through the centre of pixel (u, v) (OpenCV convention) along its undistorted direction, unit length.

    ``lens``: a ``camsim.optics.thin_lens.ThinLensCamera`` (its K, resolution and distortion are used); (R, t):
    OpenCV extrinsics, world -> camera, t in metres; ``unit_m``: metres per scene unit.
    """
    R = np.asarray(R, np.float64)
    d_world = pixel_directions_camera(lens) @ R          # rows: R^T d_cam
    d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
    origin = camera_center(R, np.asarray(t, np.float64)) / float(unit_m)
    return np.broadcast_to(origin, d_world.shape).copy(), d_world


def shape_order(scene) -> list[int]:
    """Positions in ``scene.shapes()`` sorted by (id, bounding box min, max): an order that does not change
    between loads of one scene."""
    from .user_scene import ordered_shapes

    return ordered_shapes(scene.shapes())


def _shape_indices(mi, scene, si) -> np.ndarray:
    """Index in ``shape_order(scene)`` of each hit's shape (-1 for no hit). JIT variants store a shape pointer as its
    Dr.Jit registry id, so ``reinterpret_array(UInt32, ...)`` of ``si.shape`` / ``si.instance`` is compared with
    that of ``scene.shapes_dr()`` (same order as ``scene.shapes()``); an instanced hit maps to its instance."""
    import drjit as dr

    def ids(ptr):
        return np.asarray(dr.reinterpret_array(mi.UInt32, ptr), np.int64).ravel()

    hit = ids(si.shape)
    inst = ids(si.instance)
    hit = np.where(inst != 0, inst, hit)          # 0: no shape (a null pointer)
    index = np.full(hit.shape, -1, np.int64)
    if len(scene.shapes()):
        table = ids(scene.shapes_dr())
        order = np.argsort(table, kind="stable")
        pos = np.minimum(np.searchsorted(table[order], hit), len(table) - 1)
        found = (hit != 0) & (table[order][pos] == hit)
        index[found] = order[pos[found]]
        rank = np.empty(len(table), np.int64)
        rank[shape_order(scene)] = np.arange(len(table))
        index[found] = rank[index[found]]
    return index


def truth_maps(mi, scene, lens, R, t, unit_m: float = 1.0) -> dict[str, np.ndarray]:
    """Per-pixel truth of the view (R, t) through ``lens`` over the loaded Mitsuba ``scene`` (in scene units of
    ``unit_m`` metres), from one ``scene.ray_intersect`` of the chief rays (``chief_rays``) in the active variant
    ``mi``: dict of float32 maps depth_m, distance_m, shape_index, coc_px [H, W] and normal [H, W, 3] and the
    ``shape_ids`` list that shape_index indexes; see the
    module docstring for the exact definitions, frames and the no-surface values (inf / 0 / -1).

    Only the scene's shapes matter (sensors, films, emitters without a shape are ignored), so the scene may hold
    its own sensor or none. Distances come from the hit parameter si.t (float32 in Mitsuba) times unit_m, the
    depth from the distance and the float64 camera-frame direction (depth = distance * d_z), so the relative
    precision is that of float32 whatever the scene's placement.
    """
    import drjit as dr

    w, h = (int(n) for n in lens.resolution)
    R = np.asarray(R, np.float64)
    origins, dirs = chief_rays(lens, R, t, unit_m)
    d_cam = dirs @ R.T
    ray = mi.Ray3f(mi.Point3f(np.ascontiguousarray(origins.T, np.float32)),
                   mi.Vector3f(np.ascontiguousarray(dirs.T, np.float32)))
    si = scene.ray_intersect(ray)
    dr.eval(si.t, si.n, si.shape, si.instance)
    t_hit = np.asarray(si.t, np.float64).ravel()
    valid = np.asarray(si.is_valid(), bool).ravel() & np.isfinite(t_hit)

    distance = np.where(valid, t_hit * float(unit_m), np.inf)
    depth = np.where(valid, distance * d_cam[:, 2], np.inf)

    n_world = np.asarray(si.n, np.float64).T.reshape(-1, 3)
    n_world = np.where(valid[:, None], n_world, 0.0)
    n_cam = n_world @ R.T
    norm = np.linalg.norm(n_cam, axis=1, keepdims=True)
    n_cam = np.divide(n_cam, norm, out=np.zeros_like(n_cam), where=norm > 0)
    facing = np.einsum("ij,ij->i", n_cam, d_cam)
    n_cam = np.where((facing > 0)[:, None], -n_cam, n_cam)

    index = np.where(valid, _shape_indices(mi, scene, si), -1)

    with np.errstate(divide="ignore", invalid="ignore"):
        coc = np.asarray(lens.blur_diameter_m(depth), np.float64) / float(lens.pixel_pitch_m[0])
    coc = np.where(valid, coc, np.inf)

    return {"depth_m": depth.reshape(h, w).astype(np.float32),
            "distance_m": distance.reshape(h, w).astype(np.float32),
            "normal": n_cam.reshape(h, w, 3).astype(np.float32),
            "shape_index": index.reshape(h, w).astype(np.float32),
            "coc_px": coc.reshape(h, w).astype(np.float32),
            "shape_ids": [scene.shapes()[i].id() for i in shape_order(scene)]}


def write_truth_exr(path, maps: dict[str, np.ndarray]) -> Path:
    """Write ``maps`` (from ``truth_maps``) as one float32 scanline OpenEXR, ZIP compression (lossless, no
    timestamps: the same maps give the same bytes), channels depth.Z, distance.Z, normal.X/.Y/.Z, shape.index and
    coc.Y, with string attributes: ``truthRay`` (which ray), ``cameraFrame``, ``units`` and
    ``channel.<name>`` describing each channel. Writes in place (the caller stages files)."""
    import OpenEXR

    channels = {}
    for name, (key, _) in CHANNELS.items():
        data = np.asarray(maps[key], np.float32)
        if key == "normal":
            data = data[..., "XYZ".index(name[-1])]
        channels[name] = np.ascontiguousarray(data)
    shapes = {a.shape for a in channels.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ValueError(f"write_truth_exr: maps of different or non-2D shapes {sorted(shapes)}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "truthRay": CHIEF_RAY,
              "cameraFrame": "OpenCV camera frame: x right, y down, z forward; X_c = R X_world + t",
              "units": "depth.Z, distance.Z: m; normal: unit vector; shape.index: index; coc.Y: pixels "
                       "(horizontal pitch)"}
    header.update({f"channel.{name}": text for name, (_, text) in CHANNELS.items()})
    if "shape_ids" in maps:
        header["shapeIds"] = json.dumps(list(maps["shape_ids"]))
    path = Path(path)
    OpenEXR.File(header, channels).write(str(path))
    return path
