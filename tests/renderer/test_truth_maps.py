"""Per-pixel truth maps (renderer.truth_maps) against ray-plane intersections written out here in numpy."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from camsim.optics.poses import look_at, rotation_from_euler_deg
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer.truth_maps import CHANNELS, chief_rays, truth_maps, write_truth_exr

W, H = 64, 48
EYE, TARGET = np.array([0.05, -0.03, -0.1]), np.array([0.0, 0.0, 0.5])


def make_lens(**kw):
    args = dict(focal_length_m=0.008, f_number=4.0, focus_distance_m=0.6, pixel_pitch_m=(30e-6, 30e-6),
                resolution=(W, H))
    args.update(kw)
    return ThinLensCamera(**args)


def plane_matrix(centre, euler_deg, half_size, scale=1.0):
    """4x4 to_world of a Mitsuba rectangle ([-1, 1]^2 in local xy, normal +z): scale * (T R S)."""
    m = np.eye(4)
    m[:3, :3] = rotation_from_euler_deg(*euler_deg) @ np.diag([half_size[0], half_size[1], 1.0])
    m[:3, 3] = centre
    return np.diag([scale, scale, scale, 1.0]) @ m


def rectangle(mi, matrix):
    return {"type": "rectangle", "to_world": mi.ScalarTransform4f(matrix.tolist())}


def analytic_plane(matrix, rays):
    """Ray length s (metres, inf off the rectangle), inside mask with a margin, for world rays in metres."""
    o, d = rays
    p0, a = matrix[:3, 3], matrix[:3, :3]
    n = np.cross(a[:, 0], a[:, 1])
    n /= np.linalg.norm(n)
    s = ((p0 - o) @ n) / (d @ n)
    local = np.linalg.solve(a, (o + s[:, None] * d - p0).T).T
    inside = (s > 0) & (np.abs(local[:, 0]) <= 1) & (np.abs(local[:, 1]) <= 1)
    margin = (np.abs(local[:, 0]) < 0.97) & (np.abs(local[:, 1]) < 0.97)
    clear = (np.abs(local[:, 0]) > 1.03) | (np.abs(local[:, 1]) > 1.03) | (s < 0)
    return np.where(inside, s, np.inf), inside & margin, clear, n


PLANE = dict(centre=[0.01, 0.005, 0.55], euler_deg=(25.0, -35.0, 10.0), half_size=(0.03, 0.045))


@pytest.fixture(scope="module")
def pose():
    return look_at(EYE, TARGET)


def test_tilted_plane_depth_distance_normal_index(mi, pose):
    R, t = pose
    lens = make_lens()
    m = plane_matrix(**PLANE)
    maps = truth_maps(mi, mi.load_dict({"type": "scene", "plane": rectangle(mi, m)}), lens, R, t)
    assert maps["depth_m"].shape == (H, W) and maps["normal"].shape == (H, W, 3)
    assert all(a.dtype == np.float32 for k, a in maps.items() if k != "shape_ids")
    assert maps["shape_ids"] == ["plane"]  # the one shape, by its dict key

    rays = chief_rays(lens, R, t)
    s, on, off, n = analytic_plane(m, rays)
    assert on.sum() > 300 and off.sum() > 300       # the plane covers part of the image, not all of it
    depth = s * (rays[1] @ R.T)[:, 2]
    got_depth, got_dist = maps["depth_m"].ravel(), maps["distance_m"].ravel()
    np.testing.assert_allclose(got_depth[on], depth[on], rtol=1e-4)
    np.testing.assert_allclose(got_dist[on], s[on], rtol=1e-4)
    assert np.isinf(got_depth[off]).all() and np.isinf(got_dist[off]).all()
    assert (got_depth[on] > 0).all()

    n_cam = R @ n
    n_cam = -n_cam if n_cam @ (R @ rays[1][on][0]) > 0 else n_cam   # facing the camera
    np.testing.assert_allclose(maps["normal"].reshape(-1, 3)[on], np.broadcast_to(n_cam, (on.sum(), 3)),
                               atol=1e-5)
    assert (maps["normal"].reshape(-1, 3)[off] == 0).all()
    idx = maps["shape_index"].ravel()
    assert (idx[on] == 0).all() and (idx[off] == -1).all()


def test_scene_units(mi, pose):
    R, t = pose
    lens = make_lens()
    metres = truth_maps(mi, mi.load_dict({"type": "scene", "plane": rectangle(mi, plane_matrix(**PLANE))}),
                        lens, R, t)
    cm = truth_maps(mi, mi.load_dict({"type": "scene",
                                      "plane": rectangle(mi, plane_matrix(**PLANE, scale=100.0))}),
                    lens, R, t, unit_m=0.01)
    on = np.isfinite(metres["depth_m"]) & np.isfinite(cm["depth_m"])
    assert on.sum() > 300
    assert (np.isfinite(metres["depth_m"]) != np.isfinite(cm["depth_m"])).sum() <= 2   # edge pixels at most
    np.testing.assert_allclose(cm["depth_m"][on], metres["depth_m"][on], rtol=1e-5)
    np.testing.assert_allclose(cm["distance_m"][on], metres["distance_m"][on], rtol=1e-5)
    np.testing.assert_allclose(cm["normal"][on], metres["normal"][on], atol=1e-5)
    origins, _ = chief_rays(lens, R, t, unit_m=0.01)
    np.testing.assert_allclose(origins[0], EYE * 100.0, rtol=1e-12)


def test_coc_map(mi, pose):
    R, t = pose
    scene = mi.load_dict({"type": "scene", "plane": rectangle(mi, plane_matrix(**PLANE))})
    lens = make_lens(f_number=2.0)
    maps = truth_maps(mi, scene, lens, R, t)
    z = maps["depth_m"].astype(np.float64)
    hit = np.isfinite(z)
    f, s = 0.008, 0.6
    d1 = f * s / (s - f)
    expect = (f / 2.0) * d1 * np.abs(1.0 / z[hit] - 1.0 / s) / 30e-6
    np.testing.assert_allclose(maps["coc_px"][hit], expect, rtol=1e-5)
    assert expect.max() > 2 * expect.min() > 0.05                # the tilt spans a range of blur
    assert np.isinf(maps["coc_px"][~hit]).all()
    pin = truth_maps(mi, scene, make_lens(f_number=2.0, pinhole=True), R, t)
    assert (pin["coc_px"][hit] == 0).all()
    np.testing.assert_array_equal(pin["depth_m"], maps["depth_m"])


def test_two_shapes_and_instance(mi, pose):
    R, t = pose
    lens = make_lens()
    near = plane_matrix(centre=[-0.02, 0.0, 0.45], euler_deg=(0, 20, 0), half_size=(0.03, 0.03))
    far = plane_matrix(centre=[0.02, 0.01, 0.6], euler_deg=(-15, 0, 5), half_size=(0.05, 0.05))
    scene = mi.load_dict({"type": "scene", "near": rectangle(mi, near), "far": rectangle(mi, far)})
    index = {name: i for i, name in enumerate(sorted(s.id() for s in scene.shapes()))}  # ids sort the index
    maps = truth_maps(mi, scene, lens, R, t)
    rays = chief_rays(lens, R, t)
    s_near, on_near, off_near, _ = analytic_plane(near, rays)
    s_far, on_far, off_far, _ = analytic_plane(far, rays)
    idx = maps["shape_index"].ravel()
    near_wins = on_near & (s_near + 1e-3 < s_far)
    far_only = on_far & off_near
    assert near_wins.sum() > 100 and far_only.sum() > 100 and (off_near & off_far).sum() > 100
    assert (idx[near_wins] == index["near"]).all()
    assert (idx[far_only] == index["far"]).all()
    assert (idx[off_near & off_far] == -1).all()

    # A shape inside an instanced shapegroup maps to its instance's index.
    group = {"type": "shapegroup", "r": rectangle(mi, plane_matrix(centre=[0, 0, 0], euler_deg=(0, 0, 0),
                                                                   half_size=(1.0, 1.0)))}
    scene2 = mi.load_dict({"type": "scene", "group": group, "far": rectangle(mi, far),
                           "inst": {"type": "instance", "shapegroup": {"type": "ref", "id": "group"},
                                    "to_world": mi.ScalarTransform4f(near.tolist())}})
    index2 = {name: i for i, name in enumerate(sorted(s.id() for s in scene2.shapes()))}
    idx2 = truth_maps(mi, scene2, lens, R, t)["shape_index"].ravel()
    assert (idx2[near_wins] == index2["inst"]).all() and (idx2[far_only] == index2["far"]).all()


def test_exr_round_trip(mi, pose, tmp_path):
    import OpenEXR

    R, t = pose
    maps = truth_maps(mi, mi.load_dict({"type": "scene", "plane": rectangle(mi, plane_matrix(**PLANE))}),
                      make_lens(), R, t)
    path = write_truth_exr(tmp_path / "truth.exr", maps)
    again = write_truth_exr(tmp_path / "again.exr", maps)
    assert path.read_bytes() == again.read_bytes()
    f = OpenEXR.File(str(path))
    ch = f.channels()
    assert set(ch) == set(CHANNELS) == {"depth.Z", "distance.Z", "normal.X", "normal.Y", "normal.Z",
                                        "shape.index", "coc.Y"}
    for name, (key, _) in CHANNELS.items():
        want = maps[key][..., "XYZ".index(name[-1])] if key == "normal" else maps[key]
        assert ch[name].pixels.dtype == np.float32
        np.testing.assert_array_equal(ch[name].pixels, want)
    header = f.header()
    assert "chief ray through the pixel centre" in header["truthRay"]
    assert "OpenCV" in header["cameraFrame"] and "m" in header["units"]
    assert all(f"channel.{name}" in header for name in CHANNELS)


def test_distorted_chief_rays_project_to_pixel_centres(pose):
    R, t = pose
    dist = (-0.2, 0.05, 0.0, 0.0, 0.0)
    lens = ThinLensCamera(focal_length_m=0.004, f_number=4.0, focus_distance_m=0.6, pixel_pitch_m=(30e-6, 30e-6),
                          resolution=(W, H), distortion=dist)
    o, d = chief_rays(lens, R, t)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    rvec, _ = cv2.Rodrigues(R)
    uv, _ = cv2.projectPoints(o + 0.7 * d, rvec, np.asarray(t, float), lens.K, np.asarray(dist, float))
    v, u = np.mgrid[0:H, 0:W]
    expect = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    err = np.abs(uv.reshape(-1, 2) - expect).max()
    assert err < 1e-6, err
    # the undistorted direction differs from the ideal one (the distortion is not negligible here)
    _, d0 = chief_rays(make_lens(focal_length_m=0.004), R, t)
    assert np.degrees(np.arccos(np.clip(np.sum(d0[0] * d[0]), -1, 1))) > 0.1


def test_folding_distortion_is_refused(pose):
    R, t = pose
    lens = ThinLensCamera(focal_length_m=0.002, f_number=4.0, focus_distance_m=0.6, pixel_pitch_m=(30e-6, 30e-6),
                          resolution=(W, H), distortion=(-1.5, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="cannot be inverted at pixel"):
        chief_rays(lens, R, t)


def test_fisheye_chief_rays_are_the_kannala_brandt_inverse(pose):
    """A Kannala-Brandt fisheye (the TUM VI preset, 195 deg lens) on a sensor that reaches 100 deg off the axis:
    each chief ray, projected by cv2.fisheye with the same K and coefficients, lands on its pixel centre (the
    pinhole direction would be pixels off, and undefined past 90 deg)."""
    from camsim.optics.lens import FISHEYE_PRESETS

    R, t = pose
    kb = FISHEYE_PRESETS["tum_vi_cam0"]["kb"]
    lens = make_lens(focal_length_m=0.0007, fisheye=kb)
    o, d = chief_rays(lens, R, t)
    cam = (o + d) @ R.T + np.asarray(t, float)          # a point on each ray, in the camera frame
    assert np.degrees(np.arccos(cam[:, 2] / np.linalg.norm(cam, axis=1))).max() > 90
    ahead = cam[:, 2] > 0.05                              # cv2.fisheye projects points in front of the camera
    uv, _ = cv2.fisheye.projectPoints(cam[ahead].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), lens.K,
                                      np.asarray(kb, float))
    v, u = np.mgrid[0:H, 0:W]
    expect = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)[ahead]
    assert np.abs(uv.reshape(-1, 2) - expect).max() < 1e-6


def test_a_real_lens_truth_ray_is_its_ray_map(pose):
    """Through a real lens the truth maps follow the lens's own chief rays (its ray map), not the fitted K and
    distortion."""
    from camsim import lens_truth, lenses
    from camsim.optics.real_lens import RealLensCamera

    R, t = pose
    lens = RealLensCamera.for_camera(make_lens(focal_length_m=0.003, pixel_pitch_m=(60e-6, 60e-6)),
                                     lenses.read("fisheye_10mm"))
    o, d = chief_rays(lens, R, t)
    cam = d @ R.T
    v, u = np.mgrid[0:H, 0:W]
    x, y = lens_truth.ray_map(lens, u.ravel(), v.ravel())
    np.testing.assert_allclose(cam[:, 0] / cam[:, 2], x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cam[:, 1] / cam[:, 2], y, rtol=1e-12, atol=1e-15)
