"""The results of a sweep (``camsim.sweep``): the metric columns read from the files each cell's run wrote, the tidy
table (``results.csv``, ``results.parquet``), the plot, ``sweep.json``, ``timings.csv`` and the output folder they
appear in together, with the cells' run folders linked into it."""
from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import shutil
import typing
from pathlib import Path

if typing.TYPE_CHECKING:
    from .sweep import Sweep


# --- metrics ---------------------------------------------------------------------------------------------------

def _slug(text: str) -> str:
    text = re.sub(r"\(\d+ views?\)", "", text)
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def _json(files: dict, name: str):
    raw = files.get(name)
    if raw is None:
        return None
    try:
        return json.loads(raw)
    except ValueError:
        return None


def _lookup(data, dotted: str):
    for part in dotted.split("."):
        if isinstance(data, list) and part.isdigit() and int(part) < len(data):
            data = data[int(part)]
        elif isinstance(data, dict) and part in data:
            data = data[part]
        else:
            return None
    return data


def _measurement_columns(views: list[dict]) -> dict:
    """The run's measurements (``camsim.measurements``) as columns, each the mean over the views that measured
    it: per target k ``snr_target{k}`` and ``snr_predicted_target{k}``, ``blur_px_target{k}``,
    ``blur_predicted_px_target{k}``, ``mtf50_cy_px_target{k}``; and the chart's ``delta_e_2000_mean`` and
    ``delta_e_2000_max`` (the worst patch over the views)."""
    sums: dict[str, list] = {}
    for view in views:
        for k, m in (view.get("snr") or {}).items():
            sums.setdefault(f"snr_target{k}", []).append(m.get("snr_measured"))
            sums.setdefault(f"snr_predicted_target{k}", []).append(m.get("snr_predicted"))
        for k, m in (view.get("edges") or {}).items():
            for key, col in (("blur_px", "blur_px"), ("blur_predicted_px", "blur_predicted_px"),
                             ("mtf50_cy_px", "mtf50_cy_px")):
                sums.setdefault(f"{col}_target{k}", []).append(m.get(key))
        chart = view.get("chart") or {}
        if "delta_e_2000_mean" in chart:
            sums.setdefault("delta_e_2000_mean", []).append(chart["delta_e_2000_mean"])
            sums.setdefault("delta_e_2000_max", []).append(chart["delta_e_2000_max"])
    out = {}
    for col, values in sums.items():
        values = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
        if values:
            out[col] = max(values) if col == "delta_e_2000_max" else math.fsum(values) / len(values)
    return out


def metrics_of(files: dict[str, bytes], wanted: list[str] | None = None) -> dict:
    """The metric columns of one cell from the files its run wrote (relative path -> bytes)."""
    out: dict = {}
    status = _json(files, "status.json") or {}
    out["status"] = status.get("status", "missing")
    geo = _json(files, "calibration/geometric.json")
    if isinstance(geo, dict):
        for row in geo.get("comparison") or []:
            if not isinstance(row, dict) or "parameter" not in row:
                continue
            p = _slug(str(row["parameter"]))
            for k in ("error", "std", "error_over_std"):
                if row.get(k) is not None:
                    out[f"calib_{p}_{k}" if not p.endswith("error") or k != "error" else f"calib_{p}"] = row[k]
        for k in ("rms_px", "projection_rms_px", "truth_reprojection_rms_px"):
            if isinstance(geo.get(k), (int, float)):
                out[f"calib_{k}"] = geo[k]
        if isinstance(geo.get("outliers"), list):
            out["calib_outliers"] = len(geo["outliers"])
    exposure = _json(files, "exposure.json")
    if isinstance(exposure, dict) and exposure:
        views = [v for v in exposure.values() if isinstance(v, dict)]

        def col(k):
            return [v[k] for v in views if isinstance(v.get(k), (int, float))]

        for k, agg in (("clipped_fraction", "mean"), ("clipped_fraction", "max"), ("ev", "mean"),
                       ("exposure_time_s", "mean"), ("mean_charge_e", "mean")):
            vals = col(k)
            if vals:
                out[f"{k}_{agg}" if k == "clipped_fraction" else k] = max(vals) if agg == "max" else \
                    math.fsum(vals) / len(vals)
    measured = _json(files, "measurements.json")
    if isinstance(measured, dict) and measured:
        out.update(_measurement_columns([v for v in measured.values() if isinstance(v, dict)]))
    noise = _json(files, "render/noise_budget.json")
    if isinstance(noise, dict):
        if "spp" in noise:
            out["spp"] = noise["spp"]
        ratios = noise.get("ratio_per_view")
        if isinstance(ratios, dict) and ratios:
            out["render_noise_ratio_max"] = max(ratios.values())
    if wanted is None:
        return out
    picked = {"status": out["status"]}
    for m in wanted:
        if ":" in m:
            file, key = m.split(":", 1)
            value = _lookup(_json(files, file), key)
            picked[m] = value if isinstance(value, (int, float, str, bool)) or value is None else json.dumps(value)
        else:
            picked[m] = out.get(m)
    return picked


# --- the table -------------------------------------------------------------------------------------------------

def table(sweep: Sweep, metrics: list[dict]) -> tuple[list[str], list[list]]:
    """(columns, rows): cell, config_hash, the axes, then the metrics in the order they first appear."""
    columns = ["cell", "config_hash", *sweep.axes]
    for m in metrics:
        columns += [k for k in m if k not in columns]
    rows = [[c.name, c.config_hash, *c.values.values(), *(m.get(k) for k in columns[2 + len(sweep.axes):])]
            for c, m in zip(sweep.cells, metrics)]
    return columns, rows


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def csv_bytes(columns, rows) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_csv_value(v) for v in r])
    return buf.getvalue().encode()


def parquet_bytes(columns, rows) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = []
    for j, _ in enumerate(columns):
        values = [r[j] for r in rows]
        if any(isinstance(v, (list, dict)) for v in values):
            values = [None if v is None else json.dumps(v) for v in values]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays.append(pa.array([None if v is None else _csv_value(v) for v in values]))
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_arrays(arrays, names=list(columns)), sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def plot_png(sweep: Sweep, columns, rows) -> bytes | None:
    """The plot: block's figure (x axis against a metric, one line per hue value) as PNG bytes."""
    if not sweep.plot:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, y, hue = sweep.plot["x"], sweep.plot["y"], sweep.plot.get("hue")
    if y not in columns:
        return None
    ix, iy = columns.index(x), columns.index(y)
    ih = columns.index(hue) if hue else None
    groups: dict = {}
    for r in rows:
        if isinstance(r[iy], (int, float)) and r[iy] is not None:
            groups.setdefault(json.dumps(r[ih]) if ih is not None else "", {}).setdefault(json.dumps(r[ix]),
                                                                                        []).append(r[iy])
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    for label, by_x in groups.items():
        xs = sorted(by_x, key=lambda s: json.loads(s))
        ax.plot([json.loads(s) for s in xs], [math.fsum(by_x[s]) / len(by_x[s]) for s in xs], "o-",
                label=f"{hue} = {json.loads(label)}" if hue else None)
        for s in xs:
            if len(by_x[s]) > 1:
                ax.plot([json.loads(s)] * len(by_x[s]), by_x[s], ".", color=ax.lines[-1].get_color(), alpha=0.4)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"camsim sweep {sweep.name}" + (" (mean over the other axes; dots: cells)" if len(sweep.axes) >
                                                  (2 if hue else 1) else ""), fontsize=9)
    if hue:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def sweep_record(sweep: Sweep) -> dict:
    return {"name": sweep.name, "source": sweep.source, "mode": sweep.mode, "axes": sweep.axes, "set": sweep.fixed,
            "metrics": sweep.metrics, "plot": sweep.plot,
            "cells": [{"cell": c.name, "config_hash": c.config_hash, "values": c.values} for c in sweep.cells]}


TIMING_KEYS = ["worker", "seconds", "render_s", "render_rays", "sensor_s", "calibrate_s", "total_s", "renders_made",
               "renders_reused", "resumed"]


def _link_tree(src: Path, dst: Path) -> None:
    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link)


def write(out: Path, sweep: Sweep, session) -> list[dict]:
    """The sweep's output folder from the engine ``session``'s cells, all in ``out`` at once; the cells' metrics."""
    from . import outdir
    from .log import warn

    metrics = [metrics_of(session.files(c.name), sweep.metrics) for c in sweep.cells]
    columns, rows = table(sweep, metrics)
    with outdir.staged(out, "sweep", sweep.inputs) as staging:
        (staging / "cells").mkdir()
        for c in sweep.cells:
            _link_tree(session.folder(c.name), staging / "cells" / c.name)
        (staging / "results.csv").write_bytes(csv_bytes(columns, rows))
        (staging / "results.parquet").write_bytes(parquet_bytes(columns, rows))
        (staging / "sweep.json").write_text(json.dumps(sweep_record(sweep), indent=1) + "\n")
        png = plot_png(sweep, columns, rows)
        if png is not None:
            (staging / "plot.png").write_bytes(png)
        elif sweep.plot:
            warn([f"{sweep.source}: plot.y: no cell has the metric {sweep.plot['y']!r} (columns: "
                  f"{', '.join(columns[2 + len(sweep.axes):])}); no plot.png"])
        t_rows = [[c.name, c.config_hash, *(session.records.get(c.name, {}).get(k) for k in TIMING_KEYS)]
                  for c in sweep.cells]
        (staging / "timings.csv").write_bytes(csv_bytes(["cell", "config_hash", *TIMING_KEYS], t_rows))
    return metrics


def summary_line(sweep: Sweep, session, metrics: list[dict], out: Path, wall_s: float) -> str:
    from .report import throughput_text

    failed = sum(1 for m in metrics if m.get("status") != "ok")
    done = session.resumed
    records = [session.records.get(c.name, {}) for c in sweep.cells]
    render_s = sum(r.get("render_s") or 0.0 for r in records)  # summed over the cells, which may run side by side
    rays = sum(r.get("render_rays") or 0 for r in records)
    drafts = sum(1 for c in sweep.cells if (c.data.get("render") or {}).get("quality") == "draft")
    mark = (f"DRAFT (render.quality: draft in {drafts} of {len(sweep.cells)} cells: a first look, not a "
            "measurement) " if drafts else "")
    return (f"{mark}camsim sweep '{sweep.name}': {len(sweep.cells)} cells"
            + (f" ({done} from the interrupted sweep)" if done else "")
            + (f", {failed} failed (status column)" if failed else "")
            + f", renders: {session.made} made, {session.reused} reused -> {out}/ (results.csv, results.parquet"
            + (", plot.png" if sweep.plot else "") + f"); wall time {wall_s:.1f} s (render {render_s:.1f} s"
            + throughput_text(render_s, rays) + ")")
