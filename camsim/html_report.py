"""``report.html``: one page to look at what a run or a study made, written next to its outputs.

Built only from the files in the output folder (so it shows what was written, not what was meant): the
contact sheet of the developed views (linked, relative), the truth-vs-estimate table with standard deviations,
the per-view reprojection error, the error in standard deviations of each parameter, the exposure and
render-noise figures, with ``render.spp: auto`` the samples per pixel (``camsim.adaptive``: a map per view, their
histogram, a table), a study's plots and tables, the image files (DNG, EXR, PNG) and the resolved config.
Plots are inlined as PNG (data URIs), so the page needs nothing but its folder. A small script marks the
page once every image has loaded (``data-images-loaded`` / ``data-images-failed`` on ``<body>``), which the
browser test reads.
"""
from __future__ import annotations

import base64
import csv
import html
import io
import json
from pathlib import Path

REPORT = "report.html"
MAX_TABLE_ROWS = 200  # a study table longer than this is cut in the page (the CSV holds all of it)
MAX_SHEET_VIEWS = 60
MAX_SPP_MAPS = 24   # spp maps shown (the rest stay in render/*_samples.exr)
MAX_MAP_PX = 240    # a spp map's longer side in the page: larger images are shown as block means

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1200px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 8px 0; } td, th { padding: 3px 9px; border-bottom: 1px solid #eee; }
th { text-align: left; background: #f4f4f4; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
.sheet { display: flex; flex-wrap: wrap; gap: 6px; } .sheet figure { margin: 0; font-size: 12px; }
.sheet img { width: 220px; display: block; border: 1px solid #ccc; }
img.plot { max-width: 100%; border: 1px solid #eee; }
pre { background: #f7f7f7; padding: 10px; overflow-x: auto; font-size: 12px; }
.bad { color: #b00; font-weight: 600; }
"""
_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-loaded', ok);
  document.body.setAttribute('data-images-failed', imgs.length - ok);
});
"""


def _esc(value) -> str:
    return html.escape(str(value), quote=True)


def _num(value, digits: int = 6) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return _esc(value)


def _table(header: list[str], rows: list[list], numeric: set[int] = frozenset()) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td class='n'>{_num(v)}</td>" if i in numeric else f"<td>{_esc(v)}</td>"
                                    for i, v in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _figure_uri(fig) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _integer_ticks(ax) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _plot(uri: str, alt: str) -> str:
    return f"<img class='plot' src='{uri}' alt='{_esc(alt)}'>"


def _calibration_section(out: Path) -> str:
    path = out / "calibration" / "geometric.json"
    if not path.is_file():
        return ""
    from matplotlib.figure import Figure

    data = json.loads(path.read_text())
    rows = [[r["parameter"], r.get("unit", ""), r.get("truth"), r.get("estimate"), r.get("error"), r.get("std"),
             r.get("error_over_std")] for r in data.get("comparison", [])]
    parts = ["<h2>Calibration: truth vs estimate</h2>",
             f"<p>RMS reprojection error {data['rms_px']:.4f} px over {len(data['views'])} views"
             + (f"; outliers: {_esc(', '.join(data['outliers']))}" if data.get("outliers") else "")
             + (f"; the estimated model projects within {data['projection_rms_px']:.3f} px RMS of the true one"
                if data.get("projection_rms_px") is not None else "") + ".</p>",
             _table(["parameter", "unit", "truth", "estimate", "error", "std", "error / std"], rows,
                    numeric={2, 3, 4, 5, 6})]
    views = data["views"]
    fig = Figure(figsize=(11, 3.2))
    ax = fig.add_subplot(1, 2, 1)
    colours = ["tab:red" if v.get("outlier") else "tab:blue" for v in views]
    ax.bar(range(len(views)), [v["rms_px"] for v in views], color=colours)
    ax.set(xlabel="view", ylabel="RMS reprojection error (px)", title="Residuals per view (red: outlier)")
    _integer_ticks(ax)
    z = [(r["parameter"], r["error_over_std"]) for r in data.get("comparison", [])
         if r.get("error_over_std") is not None]
    ax = fig.add_subplot(1, 2, 2)
    if z:
        ax.axhspan(-3, 3, color="0.92")
        ax.bar(range(len(z)), [v for _, v in z], color="tab:green")
        ax.set_xticks(range(len(z)), [p for p, _ in z], rotation=45, ha="right")
    ax.axhline(0, color="k", lw=0.8)
    ax.set(ylabel="(estimate - truth) / std", title="Error in standard deviations (grey: within 3)")
    fig.tight_layout()
    parts.append(_plot(_figure_uri(fig), "residuals and uncertainty"))
    # calibrate.plots' PNGs in the run folder (residuals, projection uncertainty, error against the truth)
    parts += [f"<p><img class='plot' src='calibration/{name}' alt='{_esc(name)}'></p>"
              for name in ("residuals.png", "uncertainty.png", "error_vs_truth.png")
              if (out / "calibration" / name).is_file()]
    return "\n".join(parts)


def _exposure_section(out: Path) -> str:
    exposure = out / "exposure.json"
    budget = out / "render" / "noise_budget.json"
    if not exposure.is_file() and not budget.is_file():
        return ""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.0))
    parts = ["<h2>Exposure and render noise</h2>"]
    if exposure.is_file():
        rec = json.loads(exposure.read_text())
        names = list(rec)
        ax = fig.add_subplot(1, 2, 1)
        ax.plot(range(len(names)), [rec[n]["ev"] for n in names], "o-")
        ax.set(xlabel="view", ylabel="EV = log2(N² / t)", title="Exposure value per view")
        _integer_ticks(ax)
        first = rec[names[0]] if names else {}
        parts.append(f"<p>f/{first.get('f_number', '?')}, {1e3 * first.get('exposure_time_s', float('nan')):.3g} "
                     f"ms, ISO {first.get('iso', '?')}, {first.get('shutter', '')} shutter (first view).</p>")
    if budget.is_file():
        noise = json.loads(budget.read_text())
        ratios = noise.get("ratio_per_view", {})
        ax = fig.add_subplot(1, 2, 2)
        per_view = noise.get("adaptive_per_view")
        if per_view:
            # spp: auto has no mid-grey figure: its ratio_per_view is each view's median over the pixels, each at
            # its own signal; what it aims at is the fraction of pixels that meet the budget
            alpha2 = next(iter(per_view.values()))["alpha2"]
            ax.bar(range(len(per_view)), [100 * r["fraction_met"] for r in per_view.values()])
            ax.set(xlabel="view", ylabel="% of pixels", ylim=(0, 100),
                   title=f"Pixels with render variance <= {100 * alpha2:.0f} % of shot (spp: auto)")
            if ratios:
                parts.append(f"<p>Render variance / photon shot-noise variance at each pixel's own signal, median "
                             f"over the pixels of a view: {100 * min(ratios.values()):.2f}-"
                             f"{100 * max(ratios.values()):.2f} % (limit {100 * alpha2:.0f} %).</p>")
        else:
            ax.bar(range(len(ratios)), [100 * v for v in ratios.values()])
            ax.axhline(10, color="tab:red", ls="--", label="limit 10 %")
            ax.set(xlabel="view", ylabel="% of shot-noise variance", title=f"Render noise at mid-grey "
                                                                            f"({noise.get('spp', '?')} spp)")
            ax.legend(loc="upper right")
        _integer_ticks(ax)
    fig.tight_layout()
    parts.append(_plot(_figure_uri(fig), "exposure and render noise"))
    return "\n".join(parts)


def _block_mean(image, longest: int):
    """``image`` [H, W] as the means of s x s blocks, s the smallest stride that makes its longer side <=
    ``longest`` (the rows and columns past the last whole block dropped)."""
    s = -(-max(image.shape) // longest)
    h, w = image.shape[0] // s * s, image.shape[1] // s * s
    return image[:h, :w].reshape(h // s, s, w // s, s).mean(axis=(1, 3))


def _log_ticks(axis) -> None:
    """1-2-5 ticks, written as plain numbers, on a log axis (spp spans 16-8192, often within one decade)."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(ScalarFormatter())
    axis.set_minor_formatter(NullFormatter())


def _samples_section(out: Path) -> str:
    """spp: auto's samples per pixel, from ``render/<view>_samples.exr`` (channels ``spp``, ``budget_ratio``)
    and noise_budget.json's ``adaptive_per_view``: a map per view (log colour scale), the histogram over all
    views' pixels (one bin per sample count, log x), and per view the mean and largest spp, the pilot's samples
    per pixel (pilot_samples / pixels: they decide the allocation and are not in the estimate), the pixels whose
    budget_ratio is <= alpha^2 and those at the top tier that are not."""
    budget = out / "render" / "noise_budget.json"
    per_view = json.loads(budget.read_text()).get("adaptive_per_view") if budget.is_file() else None
    if not per_view:
        return ""
    import numpy as np
    import OpenEXR
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    maps, rows, missing, counts = {}, [], [], np.zeros(1, np.int64)
    for view, rec in per_view.items():
        path = out / "render" / f"{view}_samples.exr"
        if not path.is_file():
            missing.append(f"render/{view}_samples.exr")
            continue
        channels = OpenEXR.File(str(path)).channels()
        spp, ratio = channels["spp"].pixels, channels["budget_ratio"].pixels
        met = ratio <= rec["alpha2"]
        rows.append([view, f"{spp.mean(dtype=np.float64):.1f}", int(spp.max()),
                     f"{rec['pilot_samples'] / rec['pixels']:.2f}", f"{100 * met.mean():.2f}",
                     int(np.count_nonzero((spp >= rec["tiers_spp"][-1]) & ~met))])
        if len(maps) < MAX_SPP_MAPS:
            maps[view] = _block_mean(spp, MAX_MAP_PX)
        c = np.bincount(spp.astype(np.int64).ravel())
        counts = np.pad(counts, (0, max(0, len(c) - len(counts))))
        counts[:len(c)] += c
    parts = ["<h2>Samples per pixel</h2>",
             f"<p>render.spp: auto: each pixel takes the samples that keep its render variance under "
             f"{100 * next(iter(per_view.values()))['alpha2']:.0f} % of its own photon shot-noise variance, up to "
             f"the top tier; a sparse pilot decides and is not part of the estimate. Per-pixel counts and achieved "
             f"ratios in render/&lt;view&gt;_samples.exr.</p>"]
    if missing:
        parts.append(f"<p class='bad'>Missing: {_esc(', '.join(missing))}.</p>")
    if not rows:
        return "\n".join(parts)
    values = np.flatnonzero(counts)
    lo, hi = float(values[0]), float(max(values[-1], values[0] + 1))
    norm = LogNorm(vmin=lo, vmax=hi)
    cols = min(len(maps), 4)
    fig = Figure(figsize=(11, 2.3 * -(-len(maps) // cols) + 0.2), layout="constrained")
    axes = [fig.add_subplot(-(-len(maps) // cols), cols, k + 1) for k in range(len(maps))]
    for ax, (view, image) in zip(axes, maps.items()):
        shown = ax.imshow(image, norm=norm, cmap="viridis", interpolation="nearest")
        ax.set_title(view, fontsize=9)
        ax.set_axis_off()
    bar = fig.colorbar(shown, ax=axes, label="samples per pixel", shrink=0.9)
    _log_ticks(bar.ax.yaxis)
    parts.append(_plot(_figure_uri(fig), "samples per pixel, per view"))
    if len(per_view) - len(missing) > len(maps):
        parts.append(f"<p>{len(per_view) - len(missing) - len(maps)} more views in render/.</p>")

    # one bin per sample count (the tiers), its edges halfway between neighbours on the log axis
    logs = np.log(values)
    mid = (logs[1:] + logs[:-1]) / 2
    ends = (mid[0] - logs[0], logs[-1] - mid[-1]) if len(mid) else (0.1, 0.1)
    edges = np.exp(np.concatenate([[logs[0] - ends[0]], mid, [logs[-1] + ends[1]]]))
    total = counts.sum()
    fig = Figure(figsize=(11, 3.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.stairs(100 * counts[values] / total, edges, fill=True)
    ax.axvline(values @ counts[values] / total, color="tab:red", ls="--", label="mean")
    ax.set(xscale="log", yscale="log", xlabel="samples per pixel in the estimate", ylabel="% of pixels",
           title=f"Samples per pixel over {len(rows)} views ({total} pixels)")
    _log_ticks(ax.xaxis)
    ax.legend(loc="upper right")
    fig.tight_layout()
    parts.append(_plot(_figure_uri(fig), "histogram of samples per pixel"))
    parts.append(_table(["view", "mean spp", "max spp", "pilot spp per pixel", "% pixels meeting the budget",
                         "pixels at max spp, unmet"], rows, numeric={1, 2, 3, 4, 5}))
    return "\n".join(parts)


def _contact_sheet(out: Path) -> str:
    images = sorted((out / "images").glob("*.png")) if (out / "images").is_dir() else []
    if not images:
        return ""
    shown = images[:MAX_SHEET_VIEWS]
    figures = "".join(f"<figure><a href='{_esc(p.relative_to(out).as_posix())}'><img src='"
                      f"{_esc(p.relative_to(out).as_posix())}' alt='{_esc(p.stem)}' loading='eager'></a>"
                      f"<figcaption>{_esc(p.stem)}</figcaption></figure>" for p in shown)
    more = f"<p>{len(images) - len(shown)} more in images/.</p>" if len(images) > len(shown) else ""
    return f"<h2>Developed views (sRGB)</h2><div class='sheet'>{figures}</div>{more}"


def _study_section(out: Path) -> str:
    """A study's plots (PNG and GIF at the top of its folder and in plots/) and its CSV tables."""
    parts = []
    plots = sorted(p for folder in (out, out / "plots") if folder.is_dir() for p in folder.iterdir()
                   if p.suffix.lower() in (".png", ".gif") and p.is_file())
    if plots:
        parts.append("<h2>Plots</h2>")
        parts += [f"<p><img class='plot' src='{_esc(p.relative_to(out).as_posix())}' alt='{_esc(p.stem)}'></p>"
                  for p in plots]
    for table in sorted(out.glob("*.csv")):
        with open(table, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
        if not rows:
            continue
        header, body = rows[0], rows[1:]
        cut = f" (first {MAX_TABLE_ROWS} of {len(body)} rows)" if len(body) > MAX_TABLE_ROWS else ""
        parts.append(f"<h2>Table {_esc(table.name)}{cut}</h2>")
        parts.append(_table(header, body[:MAX_TABLE_ROWS]))
    return "\n".join(parts)


def _files_section(out: Path) -> str:
    kinds = {".dng": "raw mosaic (DNG)", ".exr": "OpenEXR", ".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF",
             ".json": "JSON", ".yml": "YAML", ".yaml": "YAML", ".csv": "CSV", ".gif": "GIF", ".txt": "text"}
    files = sorted(p for p in out.rglob("*") if p.is_file() and not p.name.startswith(".") and p.name != REPORT)
    rows = [[f"<a href='{_esc(p.relative_to(out).as_posix())}'>{_esc(p.relative_to(out).as_posix())}</a>",
             kinds.get(p.suffix.lower(), p.suffix), p.stat().st_size] for p in files]
    head = "<tr><th>file</th><th>kind</th><th>bytes</th></tr>"
    body = "".join(f"<tr><td>{r[0]}</td><td>{_esc(r[1])}</td><td class='n'>{r[2]}</td></tr>" for r in rows)
    return f"<h2>Files</h2><table><thead>{head}</thead><tbody>{body}</tbody></table>"


def write(out: Path, title: str, summary: str = "", study: bool = False) -> Path:
    """Write ``out/report.html`` from the files in ``out`` (a run's or, with ``study``, a study's staging
    folder). Nothing in it depends on the time or the folder's name: the same outputs give the same page."""
    out = Path(out)
    config = out / "config.resolved.yaml"
    if study:
        sections = [_study_section(out), _files_section(out)]
    else:
        sections = [_contact_sheet(out), _calibration_section(out), _exposure_section(out), _samples_section(out),
                    _files_section(out)]
    if config.is_file():
        sections.append(f"<h2>Config</h2><pre>{_esc(config.read_text(encoding='utf-8'))}</pre>")
    page = (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>{_esc(title)}</title>"
            f"<style>{_STYLE}</style><script>{_SCRIPT}</script></head><body>\n<h1>{_esc(title)}</h1>\n"
            + (f"<pre>{_esc(summary)}</pre>\n" if summary else "")
            + "\n".join(s for s in sections if s) + "\n</body></html>\n")
    path = out / REPORT
    path.write_text(page, encoding="utf-8")
    return path
