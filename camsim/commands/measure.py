"""``camsim measure --camera camera.json --view NAME --pixels "u,v" ...``: pixels of one view -> 3D points on a
known plane (default the ground z = 0) and the distances between them (``camsim.plane_points``).

Prints a table of positions and ranges and one of pairwise distances; ``--json`` and ``--csv`` write them too (to a
temporary name, then renamed; an existing file is replaced only when it is an earlier output of this command).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--camera", type=Path, required=True, help="camera.json with K, dist and the view's R, t")
    p.add_argument("--view", help="view name in camera.json (may be left out when it has one view)")
    p.add_argument("--pixels", nargs="+", required=True, metavar="U,V", help="pixel positions, e.g. 412.5,300")
    p.add_argument("--plane", default="z=0", help="'x=A', 'y=A', 'z=A' (metres) or 'PX,PY,PZ:NX,NY,NZ' "
                                                  "(a point and the normal, world frame); default z=0")
    p.add_argument("--json", type=path_argument, help="write the points and distances as JSON")
    p.add_argument("--csv", type=path_argument, help="write one row per point (and its distances to the others) as CSV")


def main(args) -> int:
    import numpy as np

    from camsim.calibrate.camera_model import CameraModel, json_text
    from camsim.calibrate.projection import Plane

    from .. import outdir, plane_points

    plane = Plane.parse(args.plane)
    pixels = np.array([plane_points.parse_pixel(s) for s in args.pixels], dtype=np.float64)
    model = CameraModel.read_json(args.camera)
    plane_points.check_outputs(args.json, args.csv, args.camera)
    result = plane_points.measure(model, args.view, pixels, plane)
    result["camera"] = str(args.camera)
    print(plane_points.format_tables(result))
    if args.json is not None:
        outdir.write_file(args.json, json_text(result))
    if args.csv is not None:
        outdir.write_file(args.csv, plane_points.to_csv(result))
    return 0
