"""``camsim calibrate rolling-shutter RUN --frame-period-s T``: the line delay of a rolling shutter from a run
whose views are frames of one steady camera motion, T apart (calibrate.rolling_shutter): the corners the run
detected, the camera's intrinsics (the run's truth, or ``--camera`` an estimate's camera.json) and the
exposure time from the run's exposure.json; printed beside the run's own line time (its truth) in units of the
estimate's std. ``--json`` prints it for scripts."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds; got {text!r}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", help="a run folder whose views are the frames of one motion, in order")
    p.add_argument("--frame-period-s", type=_positive, required=True, help="time from one frame's start to the "
                                                                            "next's, seconds")
    p.add_argument("--camera", help="the camera's intrinsics (a camera.json; default: the run's truth)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def main(args) -> int:
    import numpy as np

    from camsim.calibrate import rolling_shutter
    from camsim.calibrate.camera_model import CameraModel

    run = Path(args.run)
    corners, exposure = run / "calibration" / "corners.json", run / "exposure.json"
    if not corners.is_file() or not exposure.is_file():
        raise ValueError(f"{run}: not a run folder with calibration/corners.json and exposure.json")
    camera = CameraModel.read_json(Path(args.camera) if args.camera else run / "truth" / "camera.json")
    doc, shots = json.loads(corners.read_text()), json.loads(exposure.read_text())
    views = [v for v in doc["views"] if v["name"] in shots]
    frames = [(v["detected"]["ids"], v["detected"]["uv"]) if v["detected"] else None for v in views]
    times = {shots[v["name"]]["exposure_time_s"] for v in views}
    if len(times) != 1:
        raise ValueError(f"{exposure}: the frames' exposure times differ ({sorted(times)}); one motion has one")
    fit = rolling_shutter.estimate(frames, np.asarray(doc["object_points_m"]), camera.K, camera.dist,
                                   model=camera.model_spec.name, frame_period_s=args.frame_period_s,
                                   exposure_time_s=times.pop())
    truth = shots[views[0]["name"]].get("line_time_s")
    result = {"line_time_s": fit.line_time_s, "std_s": fit.std_s, "truth_line_time_s": truth,
              "error_over_std": (fit.line_time_s - truth) / fit.std_s if truth is not None else None,
              "velocity_m_per_s": fit.velocity_m_per_s.tolist(),
              "angular_velocity_rad_per_s": fit.angular_velocity_rad_per_s.tolist(), "rms_px": fit.rms_px,
              "corners": fit.corners, "frames": sum(f is not None for f in frames)}
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    line = f"line time {fit.line_time_s * 1e6:.3f} +- {fit.std_s * 1e6:.3f} us from {result['frames']} frames " \
           f"({fit.corners} corners, {fit.rms_px:.3f} px RMS)"
    if truth is not None:
        line += f"; the run's {truth * 1e6:.3f} us: error {(fit.line_time_s - truth) * 1e6:+.3f} us " \
                f"({result['error_over_std']:+.2f} std)"
    print(line)
    return 0
