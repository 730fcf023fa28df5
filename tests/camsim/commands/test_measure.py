"""``camsim measure``: pixels of one view -> points on a known plane and their distances, written as JSON and CSV;
bad input refused in one line (the inverse projection itself: tests/calibrate/test_projection.py)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from camsim.calibrate import projection
from camsim.calibrate.camera_model import CameraModel, View

from projection_support import DIST, GROUND, K, distorted_model, ground_view, look_at  # noqa: F401 (fixture)


def test_measure_command(ground_view, tmp_path, capsys):
    from camsim.cli import main

    ground_view["truth"].write_json(tmp_path / "camera.json")
    pixels = ground_view["corners"][[0, 6, 27]]
    args = ["measure", "--camera", str(tmp_path / "camera.json"), "--view", "ground", "--pixels",
            *[f"{float(u)!r},{float(v)!r}" for u, v in pixels], "--json", str(tmp_path / "m.json"), "--csv", str(tmp_path / "m.csv")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "distances [m]" in out and "P2" in out
    data = json.loads((tmp_path / "m.json").read_text())
    expected, _ = projection.pixels_to_plane(ground_view["truth"], "ground", pixels, GROUND)
    assert np.allclose([p["position_m"] for p in data["points"]], expected, atol=1e-12)
    assert data["distances_m"][0][1] == pytest.approx(6 * 0.2, rel=0.005)   # corners 0 and 6: 1.2 m apart
    rows = (tmp_path / "m.csv").read_text().splitlines()
    assert rows[0].startswith("point,u_px,v_px,x_m,y_m,z_m,range_m,distance_to_P0_m") and len(rows) == 4


@pytest.mark.parametrize("extra, message", [
    (["--pixels", "10;20"], "--pixels: expected 'u,v'"),
    (["--pixels", "700,20"], "--pixels: (700.0, 20.0) is outside the 640x480 image"),
    (["--pixels", "10,20", "--view", "nope"], "view 'nope' is not in the camera model; views: ground"),
    (["--pixels", "10,20", "--plane", "q=1"], "--plane must be"),
])
def test_measure_command_bad_input(tmp_path, capsys, extra, message):
    from camsim.cli import main

    distorted_model().write_json(tmp_path / "camera.json")
    assert main(["measure", "--camera", str(tmp_path / "camera.json")] + extra) == 2
    assert message in capsys.readouterr().err


def test_measure_command_single_view_default_and_a_ray_above_the_horizon(tmp_path, capsys):
    from camsim.cli import main

    R, t = look_at((0.0, 0.0, -1.3), (0.0, 5.0, -1.3))   # looking level: the horizon runs through the centre
    CameraModel((640, 480), K, DIST, [View("level", R, t)]).write_json(tmp_path / "camera.json")
    assert main(["measure", "--camera", str(tmp_path / "camera.json"), "--pixels", "320,100", "320,400",
                 "--json", str(tmp_path / "m.json")]) == 0
    assert "ray misses the plane" in capsys.readouterr().out
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["points"][0]["range_m"] is None and data["points"][0]["position_m"] == [None, None, None]
    # 162.5 px below the principal point: the ray dips atan(y) below the horizon, y undistorted from v.
    y = projection.undistort_pixels(CameraModel((640, 480), K, DIST), np.array([[320.0, 400.0]]))[0, 1]
    assert data["points"][1]["position_m"][1] == pytest.approx(1.3 / y, rel=1e-9)
