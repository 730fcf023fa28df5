"""Bias of Mitsuba's samplers as camsim renders with them: the mean of many independent renders of each sampler and
sample count against an ``independent``-sampler reference at many more samples, per region, with standard errors
from the renders' own scatter (tests/sampler_bias_support.py has the scenes and the statistics).

Scenes: the Cornell box with camsim's camera in it, from the box's own viewpoint (``cornell``), with its materials
under a glossy coating (``glossy``) or its floor close up (``floor``: every pixel on the surface where the
stratified sampler's bias is largest against the noise), path traced (``path6``: max_depth 6; ``path8``: camsim's
default max_depth 8, rr_depth 5) or ``direct``; and the default scene's checkerboard under camsim's distant light
(``board``; ``blurred``: at f/1.4 focused at 2 m), ``direct`` as camsim renders its targets. A count is ``N`` (one
pass of N samples) or ``2xN`` (camsim's noise budget: two passes of N, seeds seed ^ k x PASS_SEED_STRIDE,
averaged). Counts a sampler would round (stratified: squares, ldsampler: powers of 4, multijitter: a x b with
a = floor(sqrt n), orthogonal: squares of primes) are skipped for it.

Printed per row: scene, integrator, sampler, count, region, bias of the region mean (sum of the channels) in % of
the reference, its standard error (test and reference together: var(m) / R + var(q) / Q from the renders'
scatter), t = bias / SE, the largest |t| of the single channels, then the rms bias of single pixels in % of the
region's mean and its t (``sampler_bias_support.pixel_bias``: biases of either sign within a region, such as the
two sides of a blurred edge, cancel in its mean; one-sided: a negative t means nothing, and heavy-tailed path
traced noise makes it conservative). Then a summary: each row's largest |t| against the Bonferroni limit of a
family-wise false alarm of 1e-3 (Student t, Welch-Satterthwaite degrees of freedom), BIASED beyond it.

``--why`` also prints how correlated the dimensions each integrand reads are for each sampler and count
(``dimension_correlation``), and for ``stratified`` how often two dimensions' strata differ by exactly their
dimension gap (never, when N is a power of two) or repeat N dimensions apart (mostly).

    python benchmarks/sampler_bias.py                  # floor (path8) and board (direct), 4, 2x16, 2x36: ~5 min
    python benchmarks/sampler_bias.py --scenes cornell --integrators path8 direct --counts 4 16 2x16 64 2x64 \
        --renders 32 --reference-renders 48 --reference-factor 8 --size 48 --save /tmp/bias.json --why
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

INTEGRATORS = {"direct": ("direct", 8, 5), "path6": ("path", 6, 5), "path8": ("path", 8, 5)}


def uses_as_given(sampler: str, n: int) -> bool:
    from camsim.renderer.render import sample_count_problem

    if sampler == "orthogonal":  # a prime squared
        k = math.isqrt(n)
        return k * k == n and k >= 2 and all(k % p for p in range(2, math.isqrt(k) + 1))
    return sample_count_problem(sampler, n) is None


def parse_count(text: str) -> tuple[int, int]:
    """'16' -> (16, 1); '2x16' -> (32, 2): (total spp, passes)."""
    if "x" in text:
        passes, n = (int(v) for v in text.split("x"))
        return passes * n, passes
    return int(text), 1


def why(mi, samplers, counts) -> None:
    import sampler_bias_support as sb

    print("\nCorrelation of the sample dimensions each integrand reads (sampler_bias_support.dimension_correlation: "
          "the largest chi^2/dof of the 8 x 8 histograms of pairs, 524288 samples; independent numbers 1.0-1.7)")
    print(f"{'sampler':<12} {'N':>4}  {'camera: pixel, lens, wavelength':>34}  {'+ light (direct)':>24}  "
          f"{'every dimension (path)':>24}")
    for sampler in samplers:
        for n in sorted({spp // passes for spp, passes in map(parse_count, counts)}):
            if uses_as_given(sampler, n):
                c = sb.dimension_correlation(mi, sampler, n)
                cells = [f"{c[k][0]:8.1f} {'(' + ','.join(c[k][1]) + ')':>15}" for k in ("camera", "direct", "all")]
                print(f"{sampler:<12} {n:>4}  {cells[0]:>34}  {cells[1]:>24}  {cells[2]:>24}")
    for n in (4, 16, 64):
        c = sb.stratified_coincidence(mi, n, n + 4)
        near = np.mean([c[a, a + d] for d in range(1, min(n, 8)) for a in range(4)])
        print(f"stratified {n:>3}: strata of dimensions a, b = a + d differ by exactly d (mod N) in {near:.4f} of "
              f"the samples for d = 1..{min(n, 8) - 1}, in {np.mean([c[a, a + n] for a in range(4)]):.4f} for "
              f"d = N (independent strata: {1 / n:.4f})")


def scene_config(scene: str, integrator: str, size: int, board_width: int) -> dict:
    import sampler_bias_support as sb

    kind, depth, rr = INTEGRATORS[integrator]
    if scene in ("board", "blurred"):
        return sb.board_config(board_width, kind, scene == "blurred")
    if scene == "floor":
        return sb.floor_config(size, kind, depth, rr)
    return sb.cornell_config(size, kind, depth, rr, glossy=scene == "glossy")


def main() -> None:
    import sampler_bias_support as sb
    from scipy import stats

    from camsim.renderer import variant

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="+", default=["floor", "board"],
                   choices=["cornell", "glossy", "floor", "board", "blurred"],
                   help="cornell: the box from its own viewpoint; glossy: the same with its materials coated "
                        "(plastic: two lobes); floor: its floor close up; board: the default scene; blurred: the "
                        "board at f/1.4 focused at 2 m")
    p.add_argument("--integrators", nargs="+", default=None, choices=list(INTEGRATORS),
                   help="default: path8 for the Cornell box scenes, direct for the boards")
    p.add_argument("--samplers", nargs="+", default=list(sb.SAMPLERS), choices=list(sb.SAMPLERS))
    p.add_argument("--counts", nargs="+", default=["4", "2x16", "2x36"], help="N or 2xN (two passes of N)")
    p.add_argument("--renders", type=int, default=16, help="independent renders per sampler and count")
    p.add_argument("--reference-renders", type=int, default=16)
    p.add_argument("--reference-factor", type=float, default=16.0,
                   help="reference samples / the most samples any one row takes in all")
    p.add_argument("--size", type=int, default=24, help="Cornell box scenes: px across")
    p.add_argument("--board-width", type=int, default=64, help="board scenes: px across (3/4 of it high)")
    p.add_argument("--why", action="store_true", help="also the samplers' dimension correlations")
    p.add_argument("--save", type=Path, help="write every row's region means to this JSON file")
    a = p.parse_args()
    mi = variant.select()
    counts = [parse_count(c) for c in a.counts]
    print(f"{mi.variant()}; {a.renders} renders per row; reference: independent sampler, {a.reference_renders} "
          f"renders, >= {a.reference_factor:g}x the samples of the largest row")
    header = (f"{'scene':<8} {'integrator':<10} {'sampler':<12} {'spp':>6} {'region':<14} {'bias %':>8} "
              f"{'SE %':>7} {'t':>7} {'max|t| ch':>9} {'px rms %':>9} {'px t':>7}")
    saved, verdicts = [], []
    for scene in a.scenes:
        for ig in a.integrators or (["direct"] if scene in ("board", "blurred") else ["path8"]):
            t0 = time.perf_counter()
            study = sb.Study(mi, scene_config(scene, ig, a.size, a.board_width))
            rows = [(s, spp, passes) for s in a.samplers for spp, passes in counts
                    if uses_as_given(s, spp // passes)]
            most = max(spp for _, spp, _ in rows) * a.renders
            ref_spp = math.ceil(a.reference_factor * most / a.reference_renders)
            ref = study.measure(sb.REFERENCE_SAMPLER, ref_spp, sb.seed_list("reference", a.reference_renders))
            print(f"\n{scene}, {ig}: regions (pixels) " + ", ".join(
                f"{n} ({np.count_nonzero(study.labels == k + 1)})" for k, n in enumerate(study.names))
                + f"; reference {a.reference_renders} x {ref_spp} spp ({time.perf_counter() - t0:.0f} s)")
            print(header)
            for sampler, spp, passes in rows:
                m = study.measure(sampler, spp, sb.seed_list("test", a.renders, salt=spp), passes)
                (_, _, t, dof), (rb, rse, ts, _) = sb.compare(m.means, ref.means)
                rms, tp = sb.pixel_bias(m, ref, study.labels, len(study.names))
                label = f"{passes}x{spp // passes}" if passes > 1 else str(spp)
                for g, name in enumerate(study.names):
                    print(f"{scene:<8} {ig:<10} {sampler:<12} {label:>6} {name:<14} {100 * rb[g]:+8.3f} "
                          f"{100 * rse[g]:7.3f} {ts[g]:+7.2f} {np.abs(t[g]).max():9.2f} {100 * rms[g]:9.3f} "
                          f"{tp[g]:+7.2f}", flush=True)
                # Bonferroni over the row's region-channel means and its regions' pixel statistics
                k = sb.critical_t(np.nanmin(dof), t.size, 1e-3)
                kp = stats.norm.isf(1e-3 / len(tp))
                worst = max(np.nanmax(np.abs(t)) / k, np.max(tp) / kp)
                verdicts.append((scene, ig, sampler, label, np.nanmax(np.abs(t)), k, np.max(tp), kp,
                                 "BIASED" if worst > 1 else ""))
                saved.append({"scene": scene, "integrator": ig, "sampler": sampler, "spp": spp, "passes": passes,
                              "regions": study.names, "test": m.means.tolist(), "reference_spp": ref_spp,
                              "reference": ref.means.tolist(), "pixel_rms": rms.tolist(), "pixel_t": tp.tolist()})
    print("\nSummary: the largest |t| of a row's region-channel means against the Bonferroni limit for a family-wise "
          "false alarm of 1e-3 (Welch t), and the largest pixel-level t (one-sided, normal limit)")
    print(f"{'scene':<8} {'integrator':<10} {'sampler':<12} {'spp':>6} {'max|t|':>7} {'limit':>6} {'px t':>7} "
          f"{'limit':>6}")
    for scene, ig, sampler, label, t, k, tp, kp, verdict in verdicts:
        print(f"{scene:<8} {ig:<10} {sampler:<12} {label:>6} {t:7.2f} {k:6.2f} {tp:+7.2f} {kp:6.2f}  {verdict}")
    if a.why:
        why(mi, a.samplers, a.counts)
    if a.save:
        a.save.write_text(json.dumps(saved))


if __name__ == "__main__":
    main()
