"""What ``camsim lens`` prints and draws for a prescription: first-order data, and real-ray distortion, relative
illumination, spot size and chief-ray angle against field (camsim.optics.raytrace)."""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass

import numpy as np

from camsim.optics import raytrace
from camsim.optics.prescription import MM, Prescription

FIELD_FRACTIONS = (0.0, 0.25, 0.5, 0.7, 0.85, 1.0)
EDGE = 0.995   # the table's and plots' last field, inside the field where the chief ray is cut off


def max_field_rad(lens: Prescription, wavelength_nm: float | None = None) -> float:
    """Half field of view the lens covers: the largest field angle (< 89 degrees) whose real chief ray passes
    every clear aperture (bisection)."""
    wl = lens.first_order().wavelength_nm if wavelength_nm is None else wavelength_nm

    def passes(theta: float) -> bool:
        y, _, alive = raytrace.chief_ray_image(lens, np.array([theta]), wl)
        return bool(alive[0]) and bool(np.isfinite(y[0]))

    lo, hi = 0.0, math.radians(89.0)
    if passes(hi):
        return hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if passes(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class FieldRow:
    field_deg: float
    image_height_mm: float
    distortion_percent: float
    relative_illumination: float
    spot_rms_um: float
    chief_ray_angle_deg: float


def field_table(lens: Prescription, fractions=FIELD_FRACTIONS) -> list[FieldRow]:
    top = max_field_rad(lens)
    fields = np.array(fractions) * top * EDGE
    y, angle, _ = raytrace.chief_ray_image(lens, fields)
    dist = np.where(fields > 0, raytrace.distortion_percent(lens, np.where(fields > 0, fields, 1e-3)), 0.0)
    ri = raytrace.relative_illumination(lens, fields)
    spots = [raytrace.spot_rms(lens, float(f)) for f in fields]
    return [FieldRow(math.degrees(f), y_ / MM, float(d), float(r), s / 1e-6, math.degrees(a))
            for f, y_, d, r, s, a in zip(fields, y, dist, ri, spots, angle)]


def first_order_json(lens: Prescription, focus_distance_m: float) -> dict:
    fo = lens.first_order()
    data = {"name": lens.name, "source": lens.source, **fo.as_mm_dict(),
            "working_f_number": lens.working_f_number(focus_distance_m),
            "focus_distance_m": focus_distance_m if math.isfinite(focus_distance_m) else None,
            "back_distance_mm": lens.back_distance_m / MM,
            "dispersive": any(s.glass is not None and math.isfinite(s.glass.v_d) for s in lens.surfaces)}
    return {k: (float(v) if isinstance(v, (np.floating, float)) else v) for k, v in data.items()}


def text(lens: Prescription, focus_distance_m: float, rows: list[FieldRow]) -> str:
    d = first_order_json(lens, focus_distance_m)
    focus = "infinity" if d["focus_distance_m"] is None else f"{d['focus_distance_m']:g} m from the film"
    lines = [f"{lens.name}: {len(lens.surfaces)} surfaces" + (f" ({lens.source})" if lens.source else ""),
             f"  EFL {d['efl_mm']:.4f} mm, BFL {d['bfl_mm']:.4f} mm (last surface to the rear focal point), "
             f"FFL {d['ffl_mm']:.4f} mm (from the first surface, + toward the film)",
             f"  entrance pupil {d['entrance_pupil_mm']:.4f} mm behind the first surface, diameter "
             f"{d['entrance_pupil_diameter_mm']:.4f} mm; exit pupil {d['exit_pupil_mm']:.4f} mm from the last "
             f"surface, diameter {d['exit_pupil_diameter_mm']:.4f} mm",
             f"  f/{d['f_number']:.3f} at infinity, working f/{d['working_f_number']:.3f} focused at {focus} "
             f"(film {d['back_distance_mm']:.4f} mm behind the last surface); length {d['length_mm']:.3f} mm; "
             f"at {d['wavelength_nm']:.2f} nm" + ("" if d["dispersive"] else "; no dispersion (indices only)"),
             "  field deg | image height mm | distortion % | rel. illumination | spot RMS um | chief ray deg"]
    lines += [f"  {r.field_deg:9.3f} | {r.image_height_mm:15.4f} | {r.distortion_percent:12.4f} | "
              f"{r.relative_illumination:17.4f} | {r.spot_rms_um:11.2f} | {r.chief_ray_angle_deg:13.3f}"
              for r in rows]
    return "\n".join(lines)


def csv_text(rows: list[FieldRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["field_deg", "image_height_mm", "distortion_percent", "relative_illumination", "spot_rms_um",
                "chief_ray_angle_deg"])
    for r in rows:
        w.writerow([f"{r.field_deg:.6g}", f"{r.image_height_mm:.6g}", f"{r.distortion_percent:.6g}",
                    f"{r.relative_illumination:.6g}", f"{r.spot_rms_um:.6g}", f"{r.chief_ray_angle_deg:.6g}"])
    return buf.getvalue()


def json_text(lens: Prescription, focus_distance_m: float) -> str:
    return json.dumps(first_order_json(lens, focus_distance_m), indent=2) + "\n"


def plot(lens: Prescription, path) -> None:
    """lens.png: the layout with rays at three fields, distortion and relative illumination against field, and
    spot diagrams at three fields."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    top = max_field_rad(lens)
    fig = plt.figure(figsize=(12, 7.5), dpi=100)
    grid = fig.add_gridspec(2, 3)
    ax = fig.add_subplot(grid[0, :2])
    _layout(ax, lens, top)
    fields = np.linspace(0.0, top * EDGE, 25)
    ax_d = fig.add_subplot(grid[0, 2])
    dist = raytrace.distortion_percent(lens, np.maximum(fields, 1e-3))
    ax_d.plot(dist, np.degrees(fields), "C0")
    ax_d.axvline(0, color="0.6", lw=0.8)
    ax_d.set(xlabel="distortion (%)", ylabel="field (deg)", title="real-ray distortion")
    ax_r = fig.add_subplot(grid[1, 0])
    ax_r.plot(np.degrees(fields), raytrace.relative_illumination(lens, fields, n=96), "C1")
    ax_r.plot(np.degrees(fields), np.cos(fields) ** 4, "0.6", ls="--", label="cos^4")
    ax_r.set(xlabel="field (deg)", ylabel="relative illumination", ylim=(0, 1.05), title="relative illumination")
    ax_r.legend()
    for k, frac in enumerate((0.0, 0.7, 1.0)):
        a = fig.add_subplot(grid[1, 1]) if k == 0 else a
        f = frac * top * EDGE
        x, y, _ = raytrace.bundle(lens, f, n=48)
        if not x.size:
            continue
        a.plot((x - x.mean()) / 1e-6 + k * 0, (y - y.mean()) / 1e-6, ".", ms=1.5, color=f"C{k + 2}",
               label=f"{math.degrees(f):.1f} deg")
    a.set(xlabel="x (um)", ylabel="y (um)", title="spots about their centroid", aspect="equal")
    a.legend(markerscale=6, fontsize=8)
    ax_t = fig.add_subplot(grid[1, 2])
    ax_t.axis("off")
    fo = lens.first_order()
    ax_t.text(0, 1, f"{lens.name}\nEFL {fo.efl_m / MM:.3f} mm\nBFL {fo.bfl_m / MM:.3f} mm\nf/{fo.f_number:.3f}\n"
                    f"EP {fo.entrance_pupil_diameter_m / MM:.3f} mm at {fo.entrance_pupil_m / MM:.3f} mm\n"
                    f"XP {fo.exit_pupil_diameter_m / MM:.3f} mm at {fo.exit_pupil_m / MM:.3f} mm\n"
                    f"half field {math.degrees(top):.2f} deg", va="top", family="monospace")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _layout(ax, lens: Prescription, top: float) -> None:
    z = lens.vertices_m() / MM
    for i, s in enumerate(lens.surfaces):
        h = np.linspace(-s.semi_aperture_m, s.semi_aperture_m, 41)
        sag = s.sag_m(h)
        ax.plot(z[i] + sag / MM, h / MM, color="k" if not s.stop else "C3", lw=1.0 if not s.stop else 2.0)
    geom = raytrace.Geometry.of(lens)
    n = list(lens.indices())
    for k, frac in enumerate((0.0, 0.7, 1.0)):
        f = frac * top * EDGE
        origin, direction = raytrace.chief_rays(lens, np.array([f]))
        e_v = np.array([0.0, direction[2][0], -direction[1][0]])
        r = 1.2 * lens.surfaces[0].semi_aperture_m
        scan = np.linspace(-r, r, 401)
        o = tuple(origin[j][0] + scan * e_v[j] for j in range(3))
        d = tuple(np.full_like(scan, c[0]) for c in direction)
        passes = scan[raytrace.trace(geom, o, d, n, np.ones(scan.shape, bool))[2]]
        offsets = np.quantile(passes, [0.0, 0.25, 0.5, 0.75, 1.0]) if passes.size else []
        for p in offsets:
            o = tuple(np.array([origin[j][0] + p * e_v[j]]) for j in range(3))
            d = tuple(np.asarray(c, float) for c in direction)
            pts = [(o[2][0], o[1][0])]
            for j in range(len(lens.surfaces)):
                sub = geom.part(0, j + 1)
                oo, dd, alive = raytrace.trace(sub, o, d, n, np.ones(1, bool))
                if not alive[0]:
                    break
                pts.append((oo[2][0], oo[1][0]))
            else:   # draw the rays that reach the film
                pts.append((geom.film_z, raytrace.to_plane(oo, dd, geom.film_z)[1][0]))
                arr = np.array(pts) / MM
                ax.plot(arr[:, 0], arr[:, 1], color=f"C{k}", lw=0.6)
    ax.axvline(geom.film_z / MM, color="0.5", lw=1.0)
    ax.set(xlabel="z (mm)", ylabel="y (mm)", title=f"{lens.name}: layout (film at {geom.film_z / MM:.2f} mm)",
           aspect="equal")
