"""The rolling-shutter line delay (calibrate.rolling_shutter) from camsim's own renders: six frames of the board
while the camera slides sideways at 0.4 m/s 0.8 m in front of it (frames 50 ms apart, rows 30 us apart: 7.8 px
of skew over the frame, 1 ms exposure), rendered with the rolling shutter, the corners detected by the run; the
estimate against the configured line time, within 3 of its std (Kalibr's synthetic check: 33.97 against 34 us)."""
from __future__ import annotations

import json

import numpy as np

from camsim.calibrate import rolling_shutter as rs
from camsim.calibrate.camera_model import CameraModel
from conftest import small_calibration_config, write_config

PERIOD_S, LINE_S, EXPOSURE_S, SPEED = 0.05, 30e-6, 1e-3, 0.4


def test_the_line_delay_of_a_rendered_rolling_shutter(tmp_path):
    from camsim.cli import main

    cfg = small_calibration_config(name="rolling_sequence")
    # facing the board (centre (0.1, 0.0625) m) from 0.8 m, sliding across it 2 cm a frame
    cfg["views"] = {"poses": [{"name": f"frame_{k:02d}", "position_m": [0.05 + SPEED * k * PERIOD_S, 0.0625, -0.8],
                               "yaw_pitch_roll_deg": [0, 0, 0]} for k in range(6)]}
    cfg["camera"]["focus_distance_m"] = 0.8
    cfg["motion"] = {"camera": {"linear_velocity_m_per_s": [SPEED, 0.0, 0.0]}}
    cfg["sensor"]["shutter"] = {"type": "rolling", "line_time_s": LINE_S}
    cfg["sensor"]["exposure_time_s"] = EXPOSURE_S
    cfg["illumination"]["illuminance_lux"] = 5000
    cfg["render"] = {"spp": 32}
    path = write_config(tmp_path / "c.yaml", cfg)
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", "--no-cache"]) == 0
    doc = json.loads((tmp_path / "run" / "calibration" / "corners.json").read_text())
    truth = CameraModel.read_json(tmp_path / "run" / "truth" / "camera.json")
    frames = [(v["detected"]["ids"], v["detected"]["uv"]) if v["detected"] else None for v in doc["views"]]
    fit = rs.estimate(frames, np.asarray(doc["object_points_m"]), truth.K, truth.dist, frame_period_s=PERIOD_S,
                      exposure_time_s=EXPOSURE_S)
    print(f"line time {fit.line_time_s * 1e6:.3f} +- {fit.std_s * 1e6:.3f} us, rms {fit.rms_px:.3f} px, velocity "
          f"{fit.velocity_m_per_s}")
    assert abs(fit.line_time_s - LINE_S) < 3 * fit.std_s, (fit.line_time_s, fit.std_s)
    assert fit.std_s < 0.02 * LINE_S
    np.testing.assert_allclose(fit.velocity_m_per_s, [SPEED, 0.0, 0.0], atol=0.02)
    # the command gives the same, beside the run's own line time
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["calibrate", "rolling-shutter", str(tmp_path / "run"), "--frame-period-s", str(PERIOD_S),
                     "--json"]) == 0
    result = json.loads(buffer.getvalue())
    assert result["line_time_s"] == fit.line_time_s and result["truth_line_time_s"] == LINE_S
