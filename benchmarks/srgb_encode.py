"""camsim's 8-bit sRGB encoding (a table lookup on the float's bits) against colour-science's
``cctf_encoding`` rounded to 8 bits (the baseline, ``isp.to_srgb8_reference``), on one developed view's worth of
linear sRGB; checks the two agree on every pixel and prints the times and their ratio.

    python benchmarks/srgb_encode.py [--size 1280 960] [--repeats 7]
"""
from __future__ import annotations

import argparse

import numpy as np
from _timing import interleaved_medians


def main():
    from camsim.sensor import isp

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=(1280, 960))
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    w, h = a.size
    linear = np.random.default_rng(0).uniform(-0.05, 1.1, (h, w, 3)).astype(np.float32)
    isp.to_srgb8(linear)  # the tables, built once per process
    med = interleaved_medians({"colour-science (baseline)": lambda k: isp.to_srgb8_reference(linear),
                               "camsim table lookup": lambda k: isp.to_srgb8(linear)}, a.repeats)
    assert np.array_equal(isp.to_srgb8(linear), isp.to_srgb8_reference(linear))
    for k, v in med.items():
        print(f"{k:26s} {v * 1e3:7.1f} ms  {w * h * 3 / v / 1e6:6.1f} M values/s")
    base, ours = med.values()
    print(f"speed ratio camsim / colour-science: {base / ours:.2f}x (identical output, {w}x{h}x3, median of "
          f"{a.repeats})")


if __name__ == "__main__":
    main()
