"""One assembly for every command: every shipped scene runs with ``camsim run`` (a mono sensor end to end
included), the studies use the run's projection (distortion included), the memory rule bounds a real run's peak,
and the numpy physics is one function per formula."""
from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import yaml

from camsim import assemble, config, limits
from conftest import ROOT, ci_sized_config, write_config

SCENES = sorted(p.name for p in (ROOT / "scenes").glob("*.yaml"))


def _runnable(scene: str) -> dict:
    """A shipped scene at CI size: a quarter of the pixels (same field of view and exposure) where it is 1280x960,
    three generated views, few samples."""
    cfg = yaml.safe_load((ROOT / "scenes" / scene).read_text())
    if cfg.get("camera", {}).get("resolution") == [1280, 960]:
        cfg = ci_sized_config(scene)
    if "generate" in cfg.get("views", {}):
        cfg["views"]["generate"]["count"] = 3
    if "scene" in cfg:  # a path-traced scene: 64 px across at the same field of view, rendering only
        (w, h), pitch = cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"]
        cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [64, 64 * h // w], pitch * w / 64
        if "file" in cfg["scene"]:  # relative to the shipped config's folder; the copy is written elsewhere
            cfg["scene"]["file"] = str(ROOT / "scenes" / cfg["scene"]["file"])
        if "generate" in cfg.get("views", {}):
            cfg["views"]["generate"]["margin_px"] = 0
        cfg.setdefault("calibration", {})["enabled"] = False
    cfg.setdefault("render", {})["spp"] = 2 if cfg["render"].get("noise_budget", True) else 4
    return cfg


@pytest.mark.parametrize("scene", SCENES)
def test_every_shipped_scene_runs(tmp_path, capsys, scene):
    from camsim.cli import main

    path = write_config(tmp_path / scene, _runnable(scene))
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err
    status = json.loads((tmp_path / "out" / "status.json").read_text())
    assert status == {"status": "ok"}
    cameras = [c["name"] for c in yaml.safe_load(path.read_text()).get("rig", {"cameras": [{"name": "."}]})["cameras"]]
    for camera in cameras:  # a rig's cameras each write a run folder
        assert list((tmp_path / "out" / camera / "images").glob("*.png")), camera


def test_mono_sensor_end_to_end(tmp_path, capsys):
    """A monochrome sensor: gray raw, 8-bit gray PNG, 16-bit linear gray, and calibration on it."""
    from camsim.cli import main

    cfg = ci_sized_config("calibration_checkerboard.yaml", **{"sensor.sensitivities": "mono", "sensor.cfa": None,
                                                              "views.generate.count": 4, "render.spp": 8})
    out = tmp_path / "out"
    assert main(["run", str(write_config(tmp_path / "m.yaml", cfg)), "--out", str(out), "--quiet"]) == 0, \
        capsys.readouterr().err
    srgb = cv2.imread(str(out / "images" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    gray = cv2.imread(str(out / "images" / "gray" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    raw = cv2.imread(str(out / "raw" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    assert srgb.dtype == np.uint8 and srgb.ndim == 2 and gray.dtype == np.uint16 and raw.ndim == 2
    assert not (out / "raw" / "view_000.dng").exists()  # DNG: CFA sensors only
    rows = {r["parameter"]: r for r in json.loads((out / "calibration" / "geometric.json").read_text())["comparison"]}
    assert abs(rows["fx"]["error"]) < 0.005 * rows["fx"]["truth"]


def test_flat_field_runs_and_calibrates(tmp_path, capsys):
    """scenes/flat_field.yaml (mono, no CFA) through camsim run, as shipped."""
    from camsim.cli import main

    assert main(["run", str(ROOT / "scenes" / "flat_field.yaml"), "--out", str(tmp_path / "ff"), "--quiet"]) == 0
    image = cv2.imread(str(tmp_path / "ff" / "images" / "flat.png"), cv2.IMREAD_UNCHANGED)
    assert image.ndim == 2 and 60 < image.mean() < 230  # about half the full well, sRGB-encoded
    assert "warning" not in capsys.readouterr().err


def test_studies_project_through_the_distortion():
    """Patch regions and blur predictions of the run's measurements and the exposure study, the colour chart's
    truth and view generation use camsim.optics.projection, which equals OpenCV's projectPoints under a
    distorting lens (where the pinhole projection is off by pixels)."""
    from camsim import measurements
    from camsim.optics import poses, projection

    cfg = config.parse(ci_sized_config("calibration_distorted.yaml"))
    lens = assemble.lens_of(cfg)
    R, t = poses.look_at([0.05, -0.03, -0.3], [0.0, 0.0, 0.0])
    pts = np.array([[x, y, 0.0] for x in np.linspace(-0.15, 0.15, 7) for y in np.linspace(-0.1, 0.1, 5)])
    reference = cv2.projectPoints(pts.reshape(-1, 1, 3), cv2.Rodrigues(R)[0], t, lens.K,
                                  np.array(lens.distortion))[0].reshape(-1, 2)
    ours = projection.project(lens.K, lens.distortion, R, t, pts)[0]
    np.testing.assert_allclose(ours, reference, atol=1e-9)
    np.testing.assert_allclose(measurements.project_points(lens, R, t, pts), reference, atol=1e-9)
    pinhole = projection.project(lens.K, (0, 0, 0, 0, 0), R, t, pts)[0]
    assert np.abs(pinhole - reference).max() > 5.0  # the distortion matters here


def test_memory_rule_bounds_a_real_run(tmp_path):
    """limits.memory_needed is above the peak resident memory of a 1280x960 run (measured in a process of its
    own: VmHWM of its own address space; getrusage's ru_maxrss would keep the high-water mark of the image it was
    forked from, the test process's, across the exec)."""
    cfg = ci_sized_config("calibration_checkerboard.yaml", **{"camera.resolution": [1280, 960],
                                                              "camera.pixel_pitch_um": 3.75, "views.generate.count": 1,
                                                              "calibration.enabled": False, "render.spp": 2})
    path = write_config(tmp_path / "big.yaml", cfg)
    code = ("import re, sys\nfrom camsim.cli import main\n"
            f"code = main(['run', {str(path)!r}, '--out', {str(tmp_path / 'o')!r}, '--quiet'])\n"
            "status = open('/proc/self/status').read()\n"
            "print(int(re.search(r'VmHWM:\\s+(\\d+) kB', status).group(1)) * 1024)\nsys.exit(code)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    peak = int(proc.stdout.strip().splitlines()[-1])
    estimate = limits.memory_needed(config.parse(cfg), 3)
    assert peak < estimate, (peak, estimate)


def test_one_function_per_formula():
    """The shared numpy physics is the only copy: the thin lens's K and the camera equation come from
    camsim.optics, and the stages use it (a second copy once drifted; the sensor takes G from the lens)."""
    from camsim.calibrate import geometric
    from camsim.optics import boards, thin_lens

    lens = thin_lens.ThinLensCamera(0.008, 4.0, 0.6, (3.75e-6, 3.75e-6), (1280, 960))
    d1 = 0.008 * 0.6 / (0.6 - 0.008)  # 1/f = 1/s + 1/d1, written out
    np.testing.assert_allclose(lens.K, [[d1 / 3.75e-6, 0, 639.5], [0, d1 / 3.75e-6, 479.5], [0, 0, 1]], rtol=1e-15)
    assert lens.irradiance_factor == pytest.approx(np.pi / (4 * 16) * (0.008 / d1) ** 2, rel=1e-15)
    np.testing.assert_array_equal(geometric.board_object_points((9, 6), 0.025),
                                  boards.object_points((9, 6), 0.025).astype(np.float32))
    cfg = config.parse(ci_sized_config("calibration_distorted.yaml"))
    assert np.array_equal(assemble.lens_of(cfg).K, assemble.truth_model(cfg, assemble.lens_of(cfg), []).K)


@pytest.mark.parametrize("rotation_deg", [[90.0, 0.0, 0.0], [30.0, -50.0, 20.0]])
def test_generated_views_find_a_turned_board(rotation_deg):
    """views.generate looks at the board's printed side wherever it faces: every corner of a board turned and
    moved away from the origin projects (OpenCV's pinhole, independently) inside the image, in front."""
    import cv2
    import numpy as np

    import camsim
    from camsim.optics.boards import object_points
    from camsim.optics.targets import rotation_from_euler_deg

    board = {"type": "checkerboard", "inner_corners": [9, 6], "square_mm": 25, "margin_squares": 1,
             "position_m": [0.3, -0.2, 1.0], "rotation_deg": rotation_deg}
    cfg = camsim.load(ROOT / "scenes" / "calibration_checkerboard.yaml", overrides={"targets": [board]})
    parts = camsim.assembly(cfg)
    Rm = rotation_from_euler_deg(*rotation_deg)
    world = object_points((9, 6), 0.025) @ Rm.T + board["position_m"]
    normal = Rm @ [0.0, 0.0, -1.0]                       # the printed side faces the board frame's -z
    assert len(parts.views) == 20
    for v in parts.views:
        uv = cv2.projectPoints(world, cv2.Rodrigues(v.R)[0], v.t, parts.lens.K, np.zeros(5))[0].reshape(-1, 2)
        assert np.all((world @ v.R.T + v.t)[:, 2] > 0)
        assert np.all((uv >= 0) & (uv <= [1279, 959]))
        centre = -v.R.T @ v.t
        assert (centre - world.mean(axis=0)) @ normal > 0  # in front of the printed side
