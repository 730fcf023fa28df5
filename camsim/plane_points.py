"""The work of ``camsim measure``: pixels of one view -> 3D points on a known plane and the distances between them
(calibrate.projection), as a record, its printed tables, its CSV, and the test that a file is an earlier output.

Pixels are in OpenCV's convention ((0, 0) is the centre of the top-left pixel) of the distorted image as taken;
the camera model (truth or estimate) undistorts them.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from camsim.calibrate import jsonio


def parse_pixel(text: str) -> tuple[float, float]:
    try:
        u, v = (float(s) for s in text.split(","))
    except ValueError:
        raise ValueError(f"--pixels: expected 'u,v' in pixels, e.g. 412.5,300; got {text!r}") from None
    if not (np.isfinite(u) and np.isfinite(v)):
        raise ValueError(f"--pixels: {text!r} is not finite")
    return u, v


def measure(model, view_name: str | None, pixels: np.ndarray, plane) -> dict:
    """Result record: the view, plane, per point pixel / position_m / range_m (None where the ray misses the
    plane) and the distances_m matrix."""
    from camsim.calibrate.projection import pairwise_distances, pixels_to_plane

    if view_name is None:
        if len(model.views) != 1:
            names = ", ".join(v.name for v in model.views) or "none"
            raise ValueError(f"--view is needed: the camera model has {len(model.views)} views ({names})")
        view_name = model.views[0].name
    w, h = model.image_size
    for u, v in pixels:
        if not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
            raise ValueError(f"--pixels: ({u}, {v}) is outside the {w}x{h} image")
    points, ranges = pixels_to_plane(model, view_name, pixels, plane)
    return {"view": view_name, "plane": {"point_m": list(plane.point), "normal": list(plane.normal)},
            "points": [{"pixel": [float(u), float(v)], "position_m": p.tolist(), "range_m": float(r)}
                       for (u, v), p, r in zip(pixels, points, ranges)],
            "distances_m": pairwise_distances(points).tolist()}


def format_tables(result: dict) -> str:
    fmt = lambda x: "-" if not np.isfinite(x) else f"{x:.4f}"  # noqa: E731
    lines = [f"view {result['view']}, plane through {result['plane']['point_m']} with normal "
             f"{result['plane']['normal']} (world frame, metres)",
             f"{'point':>5} | {'u [px]':>9} | {'v [px]':>9} | {'X [m]':>9} | {'Y [m]':>9} | {'Z [m]':>9} | "
             f"{'range [m]':>9}"]
    for i, p in enumerate(result["points"]):
        x, y, z = p["position_m"]
        note = "" if np.isfinite(p["range_m"]) else "  (ray misses the plane)"
        lines.append(f"{'P' + str(i):>5} | {p['pixel'][0]:9.2f} | {p['pixel'][1]:9.2f} | {fmt(x):>9} | {fmt(y):>9} | "
                     f"{fmt(z):>9} | {fmt(p['range_m']):>9}{note}")
    d = np.asarray(result["distances_m"])
    if len(d) > 1:
        lines += ["", "distances [m]", "      " + "".join(f"{'P' + str(j):>9}" for j in range(len(d)))]
        lines += [f"{'P' + str(i):>5} " + "".join(f"{fmt(x):>9}" for x in row) for i, row in enumerate(d)]
    return "\n".join(lines)


CSV_HEADER = ["point", "u_px", "v_px", "x_m", "y_m", "z_m", "range_m"]
JSON_KEYS = {"view", "plane", "points", "distances_m", "camera"}


def _our_json(path: Path) -> bool:
    try:
        data = jsonio.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and set(data) == JSON_KEYS


def _our_csv(path: Path) -> bool:
    try:
        with path.open(encoding="utf-8") as f:
            return f.readline().startswith(",".join(CSV_HEADER))
    except (OSError, UnicodeDecodeError):
        return False


def to_csv(result: dict) -> str:
    n = len(result["points"])
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_HEADER + [f"distance_to_P{j}_m" for j in range(n)])
    for i, p in enumerate(result["points"]):
        writer.writerow([f"P{i}", *p["pixel"], *p["position_m"], p["range_m"], *result["distances_m"][i]])
    return buf.getvalue()


def check_outputs(json_path: Path | None, csv_path: Path | None, camera: Path) -> None:
    """ValueError unless each output is new or an earlier output of measure, and none names the camera file or
    the other output."""
    from . import outdir

    for path, ours in ((json_path, _our_json), (csv_path, _our_csv)):
        if path is not None:
            outdir.check_file(path, ours)
            if Path(path).resolve() == Path(camera).resolve():
                raise ValueError(f"{path}: is the --camera file; name a new file")
    if json_path is not None and csv_path is not None and Path(json_path).resolve() == Path(csv_path).resolve():
        raise ValueError("--json and --csv name the same file")
