"""The figures of the depth-of-field study (``camsim.studies.dof``): blur against object distance, MTF50 against
f-number, the scene's depth-edge blur against its c map, the c maps and the contact sheet."""
from __future__ import annotations

import numpy as np

from . import common


def plot_depth_edges(path, edge_rows):
    fig, axes = common.figure(1, 1, size=(5.5, 4.6))
    ax = axes[0, 0]
    p = np.array([r["c_predicted_px"] for r in edge_rows], float)
    m = np.array([r["c_measured_px"] for r in edge_rows], float)
    n = np.array([r["f_number"] for r in edge_rows], float)
    top = float(np.nanmax(np.r_[p, m])) * 1.1 if np.isfinite(np.r_[p, m]).any() else 1.0
    x = np.array([0.0, top])
    ax.plot(x, x, "k-", lw=1, label="measured = c map")
    ax.fill_between(x, 0.97 * x, 1.03 * x, color="0.85", label="+-3 %")
    sc = ax.scatter(p, m, c=np.log2(n), cmap="viridis", s=28, edgecolors="k", linewidths=0.5, zorder=3)
    cb = fig.colorbar(sc, ax=ax)
    cb.set_ticks(np.log2(sorted(set(n))), labels=[f"f/{v:g}" for v in sorted(set(n))])
    ax.set(xlim=(0, top), ylim=(0, top), xlabel="c map at the near side, A d1 |1/z - 1/s| (px)",
           ylabel="measured blur circle (disc-ESF fit, px)",
           title="Blur at the scene's depth edges against the c map")
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def plot_coc_maps(path, coc_maps, edges, cfg):
    """The c map of every (f-number, focus) at the first ISO, with the measured depth edges boxed."""
    from matplotlib.patches import Rectangle

    coc_px = cfg.camera.circle_of_confusion_um / cfg.camera.pixel_pitch_um
    f_numbers = list(dict.fromkeys(st.f_number for st, _ in coc_maps))
    keys = list(dict.fromkeys((st.focal_length_mm, st.focus_distance_m) for st, _ in coc_maps))
    h, w = coc_maps[0][1].shape
    fig, axes = common.figure(len(keys), len(f_numbers), size=(3.2, 3.2 * h / w + 0.5))
    vmax = max(float(np.nanpercentile(c, 95)) for _, c in coc_maps) or 1.0
    for st, c in coc_maps:
        ax = axes[keys.index((st.focal_length_mm, st.focus_distance_m)), f_numbers.index(st.f_number)]
        im = ax.imshow(c, cmap="magma", vmin=0, vmax=vmax, interpolation="nearest")
        ax.contour(np.nan_to_num(c, nan=np.inf) <= coc_px, levels=[0.5], colors="c", linewidths=0.6)
        for e in edges:
            ax.add_patch(Rectangle((e.cols.start - 0.5, e.rows.start - 0.5), e.cols.stop - e.cols.start,
                                   e.rows.stop - e.rows.start, fill=False, ec="lime", lw=0.8))
        ax.set_title(f"f={st.focal_length_mm:g}mm f/{st.f_number:g} s={st.focus_distance_m:g}m", fontsize=7)
        ax.axis("off")
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label="blur circle c (px); cyan: c <= CoC")
    common.save_figure(fig, path, dpi=110)


def _panels(study, cfg):
    return [(f, s) for f in (study.focal_lengths_mm or [cfg.camera.focal_length_mm]) for s in study.focus_distances_m]


def _log_ticks(ax, values):
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_xticks(values, [f"{v:g}" for v in values])
    ax.xaxis.set_minor_formatter(NullFormatter())


def plot_blur(path, long_rows, lens0, study, cfg):
    panels = _panels(study, cfg)
    from matplotlib import colormaps

    fig, axes = common.figure(1, len(panels), size=(6.0, 4.2))
    axes = axes[0]
    iso0 = (study.isos or [cfg.sensor.iso])[0]
    colours = colormaps["viridis"](np.linspace(0, 0.9, len(study.f_numbers)))
    z_all = [r["object_distance_m"] for r in long_rows]
    z = np.geomspace(min(z_all) * 0.8, max(z_all) * 1.25, 400)
    for ax, (f, s) in zip(axes, panels):
        for colour, n in zip(colours, study.f_numbers):
            lens = common.lens_at(lens0, f, n, s)
            ax.plot(z, lens.blur_diameter_m(z) / lens.pixel_pitch_m[0], color=colour, lw=1.2, label=f"f/{n:g}")
            pts = [r for r in long_rows if r["focal_length_mm"] == f and r["focus_distance_m"] == s
                   and r["f_number"] == n and r["iso"] == iso0]
            ax.plot([r["object_distance_m"] for r in pts], [r["blur_measured_px"] for r in pts], "o", color=colour,
                    ms=5, mec="k", mew=0.5)
        coc_px = cfg.camera.circle_of_confusion_um / (lens0.pixel_pitch_m[0] * 1e6)
        ax.axhline(coc_px, color="0.4", ls=":", lw=1)
        ax.text(z[0], coc_px, " circle of confusion", va="bottom", fontsize=8, color="0.3")
        ax.axvline(s, color="0.4", ls="--", lw=1)
        _log_ticks(ax, sorted({float(f"{r['object_distance_m']:.2g}") for r in long_rows}))
        ax.set(xlabel="object distance z (m)", ylabel="blur-circle diameter (px)",
               title=f"f = {f:g} mm focused at {s:g} m: lines thin lens c = A d1 |1/z - 1/s|,\n"
                     "dots measured (disc-ESF fit; includes diffraction and the pixel)")
        ax.title.set_fontsize(9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def plot_mtf50(path, long_rows, study, cfg):
    panels = _panels(study, cfg)
    from matplotlib import colormaps

    fig, axes = common.figure(1, len(panels), size=(6.0, 4.2))
    axes = axes[0]
    iso0 = (study.isos or [cfg.sensor.iso])[0]
    depths = sorted({r["object_distance_m"] for r in long_rows})
    colours = colormaps["plasma"](np.linspace(0, 0.85, len(depths)))
    for ax, (f, s) in zip(axes, panels):
        for colour, z in zip(colours, depths):
            pts = sorted((r for r in long_rows if r["focal_length_mm"] == f and r["focus_distance_m"] == s
                          and r["object_distance_m"] == z and r["iso"] == iso0), key=lambda r: r["f_number"])
            n = np.array([r["f_number"] for r in pts])
            m = np.array([r["mtf50_cy_px"] for r in pts])
            ax.plot(n, [r["mtf50_predicted_cy_px"] for r in pts], "--", color=colour, lw=0.8)
            ax.plot(n, m, "o-", color=colour, ms=4, label=f"z = {z:g} m")
            if np.any(np.isfinite(m)):
                best = int(np.nanargmax(m))
                if 0 < best < len(n) - 1:
                    ax.plot(n[best], m[best], "*", color=colour, ms=14, mec="k")
        _log_ticks(ax, study.f_numbers)
        ax.set(xlabel="f-number N", ylabel="MTF50 (cycles/pixel)",
               title=f"f = {f:g} mm focused at {s:g} m: measured (dots), thin lens x diffraction x pixel (dashed);"
                     f"\n* = optimum aperture (defocus falls as 1/N, diffraction grows as N)")
        ax.title.set_fontsize(9)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def contact_sheet(path, thumbs, settings, f_numbers):
    """One row per (focal length, focus distance, ISO), one column per f-number, each image titled."""
    row_keys = list(dict.fromkeys((st.focal_length_mm, st.focus_distance_m, st.iso) for st in settings))
    columns = len(f_numbers)
    h, w = thumbs[0].shape[:2]
    fig, axes = common.figure(len(row_keys), columns, size=(2.2, 2.2 * h / w + 0.45))
    for ax in axes.ravel():
        ax.axis("off")
    for img, st in zip(thumbs, settings):
        ax = axes[row_keys.index((st.focal_length_mm, st.focus_distance_m, st.iso)), f_numbers.index(st.f_number)]
        ax.imshow(img, interpolation="nearest", cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=255)
        ax.set_title(st.label.replace(" ISO", "\nISO"), fontsize=7)
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)
