"""The work of ``camsim calibrate radiometric``: EMVA 1288 (Release 4.0) characterisation of the simulated
sensor from a rendered flat field, compared with the configured truth.

The flat field (a uniform emitter filling the view, ``scenes/flat_field.yaml``) is rendered once; the irradiation
series is made by the exposure time, which for a uniform, constant emitter is exact (mu_p = Phi t with the photon
rate Phi fixed). Each exposure gets a frame pair and a dark pair at the same time (so the dark frames span all
the exposure times, which gives the dark current), and the non-uniformity uses ``flat_field.spatial_frames``
frames at ``spatial_fill`` of saturation plus as many dark frames. The photons per pixel mu_p are what a lab
measures with a calibrated radiometer: mu_p = pi / (4 N^2) (f / d1)^2 <cos^4 theta> A t int L(lambda) lambda /
(h c) dlambda, from the emitter's spectral radiance. The truth for eta is the photon-weighted QE of the
sensor, eta = int L lambda QE dlambda / int L lambda dlambda.
"""
from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

TOLERANCES_PERCENT = {"K_dn_per_e": 1.0, "eta": 2.0, "sigma_d_e": 5.0, "saturation_capacity_e": 2.0,
                      "dsnu_e": 10.0, "prnu_percent": 10.0, "dark_current_e_per_s": 5.0}


def exposure_series(t_sat_s, ff):
    """Exposure times [s]: ``levels`` linear steps up to linear_fill t_sat, then ``saturation_levels`` up to
    max_fill t_sat."""
    linear = np.arange(1, ff.levels + 1) / ff.levels * ff.linear_fill
    fine = np.linspace(ff.linear_fill, ff.max_fill, ff.saturation_levels + 1)[1:]
    return np.concatenate([linear, fine]) * t_sat_s


def expected_saturation_e(sensor, signal_e_per_s, times_s, shape):
    """EMVA 1288 saturation capacity the configured model implies: the mean signal electrons at the exposure
    (of ``times_s``) that maximises the expected temporal variance. With PRNU the brightest pixels reach the
    full well first, so the variance peaks below mu_e = N_fw: E over the gain map g of
    Var[min(Poisson(g mu_e + mu_d), N_fw)] in closed form (truncated Poisson moments), on a 256-bin histogram
    of the sensor's own g."""
    from scipy import stats

    from camsim.sensor.noise_model import fixed_pattern

    fw = sensor.full_well_e
    white_e = (sensor.white_level_dn - sensor.black_level_dn) / sensor.gain_dn_per_e
    cap = min(fw, white_e)
    gain = fixed_pattern(sensor.noise_model, shape).gain
    counts, edges = np.histogram(np.ones(1) if gain is None else gain, bins=256)
    g = 0.5 * (edges[1:] + edges[:-1])
    w = counts / counts.sum()
    n = np.floor(cap)
    variances = []
    for t in times_s:
        lam = g * signal_e_per_s * t + sensor.dark_current_at_temperature_e_per_s * t
        # truncated Poisson moments: E[X 1{X <= n-1}] = lam F(n-2), E[X^2 1{X <= n-1}] = lam^2 F(n-3) + lam F(n-2)
        cdf = stats.poisson.cdf
        tail = stats.poisson.sf(n - 1, lam)
        m1 = lam * cdf(n - 2, lam) + n * tail
        m2 = lam**2 * cdf(n - 3, lam) + lam * cdf(n - 2, lam) + n**2 * tail
        variances.append(float(np.dot(w, m2 - m1**2)))
    return float(signal_e_per_s * times_s[int(np.argmax(variances))])


def truth_of(sensor, eta, saturation_e=None):
    """Configured values in EMVA 1288 terms (what the characterisation should recover); ``saturation_e`` the
    model's EMVA saturation point (``expected_saturation_e``), else the full well (or the ADC's top code)."""
    n = sensor.noise_model
    white_e = (sensor.white_level_dn - sensor.black_level_dn) / sensor.gain_dn_per_e
    return {
        "full_well_e": float(min(sensor.full_well_e, white_e)),
        "K_dn_per_e": sensor.gain_dn_per_e, "eta": eta,
        # the t -> 0 temporal dark noise: read noise and temporal row noise (dark shot noise vanishes at t = 0)
        "sigma_d_e": float(np.hypot(sensor.read_noise_e, n.row_noise_e)),
        "saturation_capacity_e": float(min(sensor.full_well_e, white_e)) if saturation_e is None else saturation_e,
        "dark_current_e_per_s": sensor.dark_current_at_temperature_e_per_s,
        "dsnu_e": float(np.sqrt(n.dsnu_pixel_e**2 + n.dsnu_row_e**2 + n.dsnu_column_e**2)),
        "dsnu_row_e": n.dsnu_row_e, "dsnu_column_e": n.dsnu_column_e, "dsnu_pixel_e": n.dsnu_pixel_e,
        "prnu_percent": 100 * float(np.sqrt(n.prnu_pixel**2 + n.prnu_row**2 + n.prnu_column**2)),
        "prnu_row_percent": 100 * n.prnu_row, "prnu_column_percent": 100 * n.prnu_column,
        "prnu_pixel_percent": 100 * n.prnu_pixel,
    }


def simulate_sequence(sensor, integrals, band_scale, lens, photon_rate, ff, seed, progress=False):
    """The flat-field frames: (PhotonTransfer, bright stack, dark stack, exposure of the spatial frames)."""
    from tqdm import tqdm

    from camsim.calibrate import emva1288
    from camsim.sensor import radiometry

    from . import seeds

    area = radiometry.pixel_area_m2(*sensor.pixel_pitch_m)
    rate_e = float(radiometry.mean_electrons(integrals, band_scale, lens.irradiance_factor, area, 1.0).mean())
    if rate_e <= 0:
        raise ValueError("flat field: the rendered emitter gives no signal; check targets[0] and the view")
    t_sat = sensor.full_well_e / rate_e
    times = exposure_series(t_sat, ff)
    dark = np.zeros_like(integrals)
    frame = 0

    def expose(bands, t):
        nonlocal frame
        frame += 1
        out = sensor.expose(bands, band_scale, lens.irradiance_factor, float(t),
                            seeds.stage_rng(seed, "sensor", frame), keep_electrons_mean=False).dn
        return out[..., 0] if out.ndim == 3 else out

    bright_pairs, dark_pairs = [], []
    total = len(times) + ff.spatial_frames
    bar = tqdm(total=total, desc="flat field", unit="exposure", disable=None if progress else True, file=sys.stderr)
    for t in times:
        bright_pairs.append((expose(integrals, t), expose(integrals, t)))
        dark_pairs.append((expose(dark, t), expose(dark, t)))
        bar.update()
    ptc = emva1288.photon_transfer(times, photon_rate * times, bright_pairs, dark_pairs)
    t_spatial = ff.spatial_fill * t_sat
    bright_stack, dark_stack = [], []
    for _ in range(ff.spatial_frames):
        bright_stack.append(expose(integrals, t_spatial))
        dark_stack.append(expose(dark, t_spatial))
        bar.update()
    bar.close()
    return ptc, np.stack(bright_stack), np.stack(dark_stack), t_spatial, bright_pairs, dark_pairs


class FlatField(NamedTuple):
    """The rendered flat field and what the lab would know of it."""

    sensor: object
    lens: object
    integrals: np.ndarray        # [H, W, C] as rendered
    band_scale: float
    photon_rate: float           # photons / s / pixel (the radiometer's mu_p / t)
    eta: float                   # the photon-weighted QE truth
    nonuniformity: float         # the render's relative rms non-uniformity (render noise + vignetting)
    render_ratio: float          # render variance / shot-noise variance at mid-grey


def render_flat_field(cfg) -> FlatField:
    """Render the flat field once."""
    from scipy.constants import c, h

    from camsim.optics import spectra
    from camsim.optics.thin_lens import cos4_falloff
    from camsim.sensor import radiometry

    from . import assemble, capture, seeds

    emitters = [t for t in cfg.targets if t.type == "emitter"]
    if not emitters:
        raise cfg.error(("targets",), "the flat field needs an emitter target (type: emitter)")
    asm = assemble.assemble(cfg)
    lens, sensor = asm.lens, asm.sensor
    if sensor.cfa_pattern is not None or len(sensor.channel_names) != 1:
        raise cfg.error(("sensor", "cfa"), "EMVA 1288 here analyses a monochrome imager; set cfa: null "
                        "and sensitivities: mono")
    cam = capture.Camera.create(asm)
    view = asm.views[0]
    # Two independent passes: the render's own variance is measured, not assumed (camsim.noise_budget).
    integrals = cam.film(lens, view.R, view.t, seeds.render_seed(cfg.seed, 0), cfg.sensor.exposure_time_s,
                         label=view.name)
    render_ratio = cam.noise.get("ratio_per_view", {}).get(view.name, float("nan"))
    wl = asm.colour.wavelengths
    emitter = emitters[0]
    radiance = spectra.illuminant_spd(emitter.illuminant, wl, emitter.luminance_cd_m2)  # W m^-2 sr^-1 nm^-1
    photons_per_joule = wl * 1e-9 / (h * c)
    # mean cos^4 of the chief rays over the pixel centres (the plugin's natural vignetting)
    cos4 = float(cos4_falloff(lens.resolution[::-1], lens.K).mean())
    geometry = lens.irradiance_factor * cos4 * radiometry.pixel_area_m2(*sensor.pixel_pitch_m)
    photon_rate = geometry * float(np.trapezoid(radiance * photons_per_joule, wl))
    qe = sensor.quantum_efficiency(wl)[0][:, 0]
    eta = float(np.trapezoid(radiance * photons_per_joule * qe, wl) / np.trapezoid(radiance * photons_per_joule, wl))
    rendered_nonuniformity = float(integrals.std() / integrals.mean())
    return FlatField(sensor, lens, integrals, asm.colour.band_scale, photon_rate, eta, rendered_nonuniformity,
                     render_ratio)


def comparison_rows(truth, result):
    rows = []
    for key, tol in TOLERANCES_PERCENT.items():
        t, r = truth[key], result[key]
        err = 100 * (r - t) / t if t else float("nan")
        rows.append({"quantity": key, "truth": t, "recovered": r, "error_percent": err, "tolerance_percent": tol,
                     "ok": bool(abs(err) <= tol) if t else None})
    rows.append({"quantity": "full_well_e (vs saturation_capacity_e)", "truth": truth["full_well_e"],
                 "recovered": result["saturation_capacity_e"],
                 "error_percent": 100 * (result["saturation_capacity_e"] / truth["full_well_e"] - 1),
                 "tolerance_percent": None, "ok": None})
    for key in ("dsnu_row_e", "dsnu_column_e", "dsnu_pixel_e", "prnu_row_percent", "prnu_column_percent",
                "prnu_pixel_percent"):
        t, r = truth[key], result[key]
        rows.append({"quantity": key, "truth": t, "recovered": r,
                     "error_percent": 100 * (r - t) / t if t else float("nan"), "tolerance_percent": None,
                     "ok": None})
    return rows


def summary_text(rows, result):
    lines = [f"{'quantity':<40}{'truth':>14}{'recovered':>14}{'error %':>10}{'tol %':>8}  ok"]
    for r in rows:
        tol = "" if r["tolerance_percent"] is None else f"{r['tolerance_percent']:.0f}"
        ok = "" if r["ok"] is None else ("yes" if r["ok"] else "NO")
        lines.append(f"{r['quantity']:<40}{r['truth']:>14.6g}{r['recovered']:>14.6g}{r['error_percent']:>10.3f}"
                     f"{tol:>8}  {ok}")
    lines.append(f"SNR_max {result['snr_max']:.1f} ({result['snr_max_db']:.2f} dB), DR {result['dynamic_range_db']:.2f}"
                 f" dB, mu_p.min {result['mu_p_min']:.2f} photons, mu_p.sat {result['mu_p_sat']:.1f} photons")
    return "\n".join(lines)


def characterise(cfg, progress: bool = False) -> dict:
    """Render the flat field, take the EMVA 1288 sequence and analyse it; the record emva1288.json holds, with the
    comparison rows and the photon transfer (``ptc``) kept beside it for the outputs."""
    from camsim.calibrate import emva1288

    ff = render_flat_field(cfg)
    ptc, bright, dark, t_spatial, _, _ = simulate_sequence(ff.sensor, ff.integrals, ff.band_scale, ff.lens,
                                                           ff.photon_rate, cfg.flat_field, cfg.seed, progress)
    result = emva1288.analyse(ptc, bright, dark).as_dict()
    signal_rate = ptc.mu_p[-1] / ptc.exposure_time_s[-1] * ff.eta  # true signal electrons per second (mean pixel)
    truth = truth_of(ff.sensor, ff.eta, expected_saturation_e(ff.sensor, signal_rate, ptc.exposure_time_s,
                                                              bright.shape[1:]))
    return {"result": result, "truth": truth, "rows": comparison_rows(truth, result), "ptc": ptc,
            "photon_rate": ff.photon_rate, "spatial_exposure_s": t_spatial, "nonuniformity": ff.nonuniformity,
            "render_ratio": ff.render_ratio}


def report_text(record: dict) -> str:
    """summary.txt: the truth-against-recovered table and the rendered flat field's own non-uniformity."""
    return summary_text(record["rows"], record["result"]) + \
        f"\nrendered flat-field non-uniformity (render noise + vignetting): " \
        f"{100 * record['nonuniformity']:.4f} % rms; render variance / shot-noise " \
        f"variance at mid-grey {100 * record['render_ratio']:.2g} %"


def write(staging: Path, cfg, record: dict, text: str) -> None:
    """config.resolved.yaml, emva1288.json, truth_vs_recovered.csv, summary.txt (``text``) and the EMVA plots into
    ``staging``."""
    from camsim.calibrate import emva1288

    from . import capture
    from . import config as cfgmod

    (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, capture.variant_of(cfg)),
                                                   encoding="utf-8")
    ptc, result = record["ptc"], record["result"]
    (staging / "emva1288.json").write_text(json.dumps(
        {"result": result, "truth": record["truth"], "photons_per_pixel_per_s": record["photon_rate"],
         "spatial_exposure_s": record["spatial_exposure_s"], "rendered_nonuniformity": record["nonuniformity"],
         "render_variance_ratio_mid_grey": record["render_ratio"],
         "photon_transfer": {k: np.asarray(v).tolist() for k, v in vars(ptc).items()}}, indent=2) + "\n")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(record["rows"][0]))
    writer.writeheader()
    writer.writerows(record["rows"])
    (staging / "truth_vs_recovered.csv").write_text(buf.getvalue())
    (staging / "summary.txt").write_text(text + "\n")
    emva1288.plot(ptc, emva1288.Emva1288Result(**result), staging)
