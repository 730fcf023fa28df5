"""``camsim score ESTIMATE --truth RUN``: a camera estimate from any calibrator, in any format camsim writes
(camera.json, OpenCV FileStorage, ROS camera_info, Kalibr camchain, mrcal .cameramodel, COLMAP cameras.txt),
against a run's ground truth (camsim.score): projection error over the image, per-parameter errors, in units of
the estimate's std where it has one; a rig's camchain against a rig's run. ``--json`` prints the result for
scripts; ``--out DIR`` writes score.json, projection_error.csv and projection_error.png."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("estimate", help="the estimate: camera.json, an OpenCV .yml/.json/.xml, ROS camera_info .yaml, "
                                    "a Kalibr camchain .yaml, an mrcal .cameramodel or a COLMAP cameras.txt")
    p.add_argument("--truth", required=True, help="the run folder whose truth/ to score against (a rig's run "
                                                  "folder for a rig's camchain), or a truth camera.json")
    p.add_argument("--camera", help="which camera of an estimate that holds several (cam1, 'camera 2', ...)")
    p.add_argument("--json", action="store_true", help="print the result as JSON and nothing else")
    p.add_argument("--out", type=path_argument, help="folder for score.json, projection_error.csv and "
                                                     "projection_error.png")


def main(args) -> int:
    from .. import outdir, score

    result = score.score_file(args.estimate, args.truth, args.camera)
    if args.json:
        print(score.json_text(result), end="")
        return 0
    inputs = [Path(args.estimate), Path(args.truth)]
    out = outdir.check(args.out, inputs) if args.out else None
    if out is not None:
        with outdir.staged(out, "score", inputs) as staging:
            (staging / "score.json").write_text(score.json_text(result))
            (staging / "projection_error.csv").write_text(score.csv_text(result))
            score.plot(result, staging / "projection_error.png")
    print(score.text(result))
    if out is not None:
        print(f"  wrote {out}/score.json, projection_error.csv, projection_error.png")
    return 0
