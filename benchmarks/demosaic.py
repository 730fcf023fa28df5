"""Demosaicing speed: ms per megapixel for every method in sensor.demosaic.METHODS, and camsim's own Malvar 2004
and Menon 2007 against colour-demosaicing's (the library baseline), in the same run, on the same mosaic.

Prints, per method, the fastest of --repeats runs in ms/MP (the run least disturbed by other processes, as
timeit advises; own and baseline runs alternate so both see the same machine); for the two own methods also the
baseline's time, the speed ratio and the CPSNR of both against the full-colour truth (they must agree within
0.1 dB: the same algorithm). The test image: random-coloured tiles (sharp edges) under smooth shading, with mild noise.

    python benchmarks/demosaic.py [--width 2048 --height 1536 --repeats 5]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def scene(height, width, seed=0):
    """Random-coloured 24 px tiles (sharp edges, like a chart) times a smooth shading, plus 1 % noise."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    tiles = rng.uniform(0.05, 0.9, (height // 24 + 1, width // 24 + 1, 3)).astype(np.float32)
    rgb = tiles[(y // 24).astype(int), (x // 24).astype(int)] * (0.8 + 0.2 * np.sin(x / 97 + y / 61))[..., None]
    return rgb + rng.normal(0, 0.01, rgb.shape).astype(np.float32)


def timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.min(times)), out


def timed_pair(fn_a, fn_b, repeats):
    """Fastest of ``repeats`` alternating runs of each: (seconds_a, out_a, seconds_b, out_b)."""
    a, b = [], []
    for _ in range(repeats):
        a.append(timed(fn_a, 1))
        b.append(timed(fn_b, 1))
    return min(t for t, _ in a), a[-1][1], min(t for t, _ in b), b[-1][1]


def cpsnr_db(estimate, truth, crop=8):
    err = (np.asarray(estimate, np.float64) - truth)[crop:-crop, crop:-crop]
    return 10 * np.log10(1.0 / np.mean(err ** 2))


def main(argv=None):
    import colour_demosaicing as cd

    from camsim.sensor.cfa import mosaic
    from camsim.sensor.demosaic import METHODS, demosaic

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=2048)
    p.add_argument("--height", type=int, default=1536)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--pattern", default="RGGB")
    args = p.parse_args(argv)
    truth = scene(args.height, args.width)
    cfa = mosaic(truth, args.pattern)
    mp = args.width * args.height / 1e6
    print(f"{args.width}x{args.height} {args.pattern} mosaic ({mp:.2f} MP), fastest of {args.repeats} runs; "
          f"CPSNR against the truth with an 8 px border cropped")
    print(f"{'method':<14}{'ms/MP':>10}{'CPSNR dB':>10}")
    for method in sorted(METHODS):
        seconds, out = timed(lambda: demosaic(cfa, args.pattern, method), args.repeats)
        print(f"{method:<14}{seconds * 1e3 / mp:>10.1f}{cpsnr_db(out, truth):>10.2f}")
    print()
    print(f"{'own vs colour-demosaicing':<28}{'camsim ms/MP':>14}{'baseline ms/MP':>16}{'speed-up':>10}"
          f"{'dCPSNR dB':>11}{'max |diff|':>12}")
    baselines = {"malvar2004": cd.demosaicing_CFA_Bayer_Malvar2004, "menon2007": cd.demosaicing_CFA_Bayer_Menon2007}
    cfa64 = cfa.astype(np.float64)
    for method, baseline in baselines.items():
        own_s, own, ref_s, ref = timed_pair(lambda: demosaic(cfa, args.pattern, method),
                                            lambda: baseline(cfa64, args.pattern), args.repeats)
        d_db = cpsnr_db(own, truth) - cpsnr_db(ref, truth)
        print(f"{method:<28}{own_s * 1e3 / mp:>14.1f}{ref_s * 1e3 / mp:>16.1f}{ref_s / own_s:>9.1f}x"
              f"{d_db:>+11.4f}{np.abs(own - ref).max():>12.2e}")


if __name__ == "__main__":
    main()
