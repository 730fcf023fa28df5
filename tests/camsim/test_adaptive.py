"""Adaptive sampling's allocation (camsim/adaptive.py) on a synthetic renderer whose pixel integrals are known
exactly: unbiased on flat, edge and dark pixels where a stopping rule that keeps its own samples is not, the
samples go where the variance is, the tiers and the report."""
import math
import sys
import zlib

import numpy as np
import pytest

from camsim import adaptive

H, W = 48, 64
WHITE = 1.0
K_E = 400.0  # electrons per unit of film value: a white pixel expects 400 e-


def coverage():
    """Per-pixel fraction c of a white surface seen: flat white (c = 1) left, an edge ramp, a dark strip (c = 2 %)
    and black (0). Each sample sees white with probability c, times a Gamma(4, 1/4) factor (the spectral
    sampling's scatter, relative std 0.5): the integral is exactly WHITE c."""
    c = np.zeros((H, W))
    c[:, :24] = 1.0
    c[:, 24:34] = np.linspace(1.0, 0.0, 10)
    c[:, 40:52] = 0.02
    return c


C = coverage()
REGIONS = {"flat": (slice(None), slice(2, 22)), "edge": (slice(None), slice(25, 33)),
           "dark": (slice(None), slice(42, 50))}


def synthetic(seed_offset=0):
    """render_pixels for ``adaptive.render``: the mean of ``spp`` samples per pixel, drawn from the pass's seed."""
    def render_pixels(pixels, spp, seed):
        rng = np.random.default_rng([seed, seed_offset])
        c = C.ravel()[pixels]
        hits = rng.binomial(spp, c)
        total = rng.gamma(np.maximum(4.0 * hits, 1e-300), 0.25) * (hits > 0)
        value = WHITE * total / spp
        return np.stack([value, value, value], axis=-1).astype(np.float32)
    return render_pixels


def seeds_of(k):
    return lambda name: zlib.crc32(f"{k}/{name}".encode()) & 0x7FFFFFFF


def k_of(_mean):
    return np.full(3, K_E)


def adaptive_mean(k, **kw):
    return adaptive.render(synthetic(k), (H, W), k_of, 0.1, 16, 512, seeds_of(k), **kw)


def keep_the_pilot(k):
    """A deliberately biased rule: stop a pixel when its own two pilot halves agree within 10 % and keep their
    mean, else render 256 more samples; the decision looks at the samples it keeps."""
    rp = synthetic(k)
    pixels = np.arange(H * W, dtype=np.uint32)
    a, b = rp(pixels, 16, 2 * k), rp(pixels, 16, 2 * k + 1)
    agree = np.abs(a - b) <= 0.1 * np.maximum((a + b) / 2, 1e-30)
    more = rp(pixels, 256, 10**6 + k)
    return np.where(agree, (a + b) / 2, more)[:, 0].reshape(H, W)


def region_z(films):
    """Per region (z, relative bias): the region's summed error of the renders' mean against the exact integral
    over its standard error (the pixels are independent: the square root of the summed squared standard errors,
    from the renders' own spread), N(0, 1) for an unbiased estimator; a per-pixel t mean would not be (its
    numerator and denominator correlate for skewed samples)."""
    films = np.asarray(films, dtype=np.float64)
    mean, var_of_mean = films.mean(axis=0), films.var(axis=0, ddof=1) / len(films)
    out = {}
    for name, sl in REGIONS.items():
        truth = WHITE * C[sl]
        out[name] = (float((mean[sl] - truth).sum() / math.sqrt(var_of_mean[sl].sum())),
                     float((mean[sl] - truth).sum() / truth.sum()))
    return out


RENDERS = 300


def test_unbiased_on_flat_edge_and_dark_pixels_where_keeping_the_pilot_is_not():
    ours = region_z([adaptive_mean(k).film[..., 0] for k in range(RENDERS)])
    biased = region_z([keep_the_pilot(k) for k in range(RENDERS)])
    for name, (z, rel) in ours.items():
        assert abs(z) < 4.5, (name, z, rel)  # 4.5 sigma: a false alarm below 1e-5 per region
    # keeping the pilot where its halves agree favours the halves that drew few white samples (dark: low by
    # half) and, at the edge, the halves of similar coverage: both far outside the same bound
    assert biased["dark"][0] < -4.5 and biased["dark"][1] < -0.1
    assert abs(biased["edge"][0]) > 4.5


def test_samples_follow_the_variance_and_the_budget_is_met():
    result = adaptive_mean(0)
    spp, rec = result.spp_map, result.record
    # A pixel needs N >= 16 r / alpha^2 samples, r = K_E V / B the ratio of one pass of 16 (V its variance, B
    # the value). One sample's variance is WHITE^2 (E[g^2] c - c^2) = WHITE^2 (1.25 c - c^2), so r = K_E WHITE
    # (1.25 - c) / 16: the flat white (c = 1) 6.25, N = 1000, above max_spp 512: the top tier.
    r16 = K_E * WHITE * 0.25 / 16
    # (the pilot's pooled estimate of r scatters as chi^2 with 9 to 25 degrees of freedom: a few per cent of the
    # pixels draw a lower tier)
    assert 16 * r16 / 0.1 > 512 and np.mean(spp[:, 2:22] == rec["tiers_spp"][-1]) > 0.9
    # black (c = 0): no variance, tier 0, from 8 px beside the dark strip (the dark strip's 8 e- are within the
    # pilot's noise of black: the flat pooling of 5 x 5 coarse points, 4 px apart, takes in the strip two of them
    # away, and each pixel the largest of its cell's corners)
    assert np.all(spp[:, 60:] == 16)
    # the dark strip (c = 2 %): r = 30.8, N = 4930: the top tier too
    r_dark = K_E * WHITE * (1.25 - 0.02) / 16
    assert 16 * r_dark / 0.1 > 512 and np.median(spp[:, 42:50]) == rec["tiers_spp"][-1]
    # the pilot: every 4th pixel, and every 2nd where the coarse points around differ (the ramp and the strip)
    coarse, fine = (2 * 16 * math.ceil(H / s) * math.ceil(W / s) for s in (adaptive.COARSE, adaptive.PILOT_STRIDE))
    assert rec["samples"] == int(spp.sum()) and coarse < rec["pilot_samples"] < fine


def test_a_pixel_that_needs_few_samples_gets_few():
    # K_E small: the flat white needs 16 r / alpha^2 = 16 x 4 x 0.25 / 16 / 0.1 = 10 samples: tier 0 (16)
    result = adaptive.render(synthetic(0), (H, W), lambda m: np.full(3, 4.0), 0.1, 16, 512, seeds_of(0))
    # A pilot cell's pooled estimate is chi^2_9 / 9 times the truth or better (chi^2_25 / 25 where the 5 x 5 coarse
    # points around are flat): above 1 / 0.625 (a second tier) with
    # probability 1 - chi2.cdf(14.4, 9) = 0.11; a pixel takes the largest of its cell's four corners, so at least
    # 1 - 4 x 0.11 = 0.56 of the pixels stay at tier 0 (union bound), and none needs more than two tiers up.
    from scipy import stats

    p_up = 1 - stats.chi2.cdf(9 * 1 / 0.625, 9)
    flat = result.spp_map[:, 2:22]
    assert np.mean(flat == 16) > 1 - 4 * p_up - 0.05 and flat.max() <= 36


def test_the_reported_ratio_is_the_true_one():
    # A flat white field of 120 x 120 px (1600 pilot cells) at K = 1 e- per unit: one pass of 16 has the ratio
    # r = K WHITE 0.25 / 16 = 0.0156 (test above), a need of 0.16 of a pass: every pixel at tier 0, whose reported
    # ratio is the pilot's estimate (the one that chose the tier: near a tier's limit it reads low, so the field
    # is far below it here). The mean of the pooled map averages the cells' chi^2_1 estimates: relative standard
    # error sqrt(2 / 1600) = 3.5 %; 4.5 sigma.
    global C
    saved, C = C, np.ones((120, 120))
    try:
        result = adaptive.render(synthetic(0), (120, 120), lambda m: np.full(3, 1.0), 0.1, 16, 512, seeds_of(5))
    finally:
        C = saved
    assert np.all(result.spp_map == 16)
    assert result.ratio_map.mean() == pytest.approx(0.25 / 16, rel=4.5 * math.sqrt(2 / 1600))


@pytest.mark.parametrize("n0,max_spp", [(16, 1024), (16, 338), (25, 800), (36, 8192)])
def test_ladder_tiers_are_square_passes_increasing_to_max(n0, max_spp):
    tiers = adaptive.ladder(n0, max_spp)
    totals = [p * n for p, n in tiers]
    assert tiers[0] == (1, n0) and totals == sorted(set(totals)) and totals[-1] <= max_spp
    assert all(math.isqrt(n) ** 2 == n for _, n in tiers)  # multijitter's a x a strata
    assert all((p == 1) == (p * n <= 4 * n0) for p, n in tiers)  # single passes to 4 n0, then two
    # consecutive tiers at most x2.3 apart (the allocation overshoots a pixel's need by at most that)
    assert max(b / a for a, b in zip(totals, totals[1:])) < 2.3


def test_base_pass_is_the_least_square_at_or_above_the_samplers_floor():
    assert adaptive.base_pass("multijitter", 16, 16) == 16
    assert adaptive.base_pass("multijitter", 20, 16) == 25
    assert adaptive.base_pass("multijitter", 36, 40) == 49
    assert adaptive.base_pass("independent", 1, 8) == 8


def test_same_seeds_same_bytes():
    a, b = adaptive_mean(3), adaptive_mean(3)
    assert a.film.tobytes() == b.film.tobytes() and a.spp_map.tobytes() == b.spp_map.tobytes()
    assert adaptive_mean(4).film.tobytes() != a.film.tobytes()


def per_pixel(seed_offset=0):
    """``synthetic``'s pixels, each from its own generator: a pixel's value does not depend on which other pixels
    a pass renders (so a film whose pilot renders fewer pixels can be compared pixel by pixel)."""
    one = synthetic(seed_offset)
    return lambda pixels, spp, seed: np.concatenate(
        [one(np.array([p], np.uint32), spp, seed * 65537 + int(p)) for p in pixels]).reshape(-1, 3)


def spying(render_pixels, seeds, calls):
    """``render_pixels`` that appends (pass name, pixels, spp) of every pass to ``calls``."""
    names = {seeds(n): n for n in ("pilot_a", "pilot_b", "pilot_fine_a", "pilot_fine_b", "preview")}

    def spy(pixels, spp, seed):
        calls.append((names.get(seed, "tier"), pixels.copy(), spp))
        return render_pixels(pixels, spp, seed)
    return spy


def structured():
    """A larger coverage map with structure on every side of a box: ``coverage``'s flat, ramp and dark columns,
    a grey band, a bright bar and a thin line."""
    c = np.zeros((96, 128))
    c[:, :40], c[:, 40:60], c[:, 70:90] = 1.0, np.linspace(1.0, 0.0, 20), 0.02
    c[20:24, :], c[70:72, 30:100], c[:, 95:97] = 0.5, 1.0, 0.8
    return c


SHIPPED_MARGIN = adaptive.PREVIEW_MARGIN


@pytest.mark.parametrize("margin", [SHIPPED_MARGIN, 2])
def test_preview_pixels_take_one_pass_and_no_pilot_and_leave_the_measured_ones_alone(monkeypatch, margin):
    monkeypatch.setattr(adaptive, "PREVIEW_MARGIN", margin)
    monkeypatch.setattr(sys.modules[__name__], "C", structured())
    h, w = C.shape
    preview = np.ones((h, w), bool)
    preview[37:61, 45:85] = False  # the measured box: over the ramp's foot, the black and the dark strip (odd
    # corners: 2 x 2 blocks whose top left is measured and others not)
    seeds, calls = seeds_of(0), []
    film = adaptive.render(spying(per_pixel(), seeds, calls), (h, w), k_of, 0.1, 16, 512, seeds,
                           preview=preview, preview_spp=4)
    full = adaptive.render(per_pixel(), (h, w), k_of, 0.1, 16, 512, seeds)
    same = np.array_equal(film.spp_map[~preview], full.spp_map[~preview])
    if margin < SHIPPED_MARGIN:  # a pilot cut too close changes the measured pixels' allocation
        assert not same
        return
    # the measured pixels' samples and values are the full allocation's (the pilot points their need reads
    # were all rendered)
    assert same and np.array_equal(film.film[~preview], full.film[~preview])
    # one pass of 2 x 2 x 4 samples on the preview pixels at even rows and columns (each 2 x 2 block's top
    # left), whose value its block's preview pixels take (the measured top left's estimate where it is
    # measured); nothing estimated
    (_, pixels, spp), = [c for c in calls if c[0] == "preview"]
    top_left = np.zeros((h, w), bool)
    top_left[::2, ::2] = True
    assert spp == 16 and np.array_equal(np.sort(pixels), np.flatnonzero((preview & top_left).ravel()))
    blocks = film.film[::2, ::2].repeat(2, 0).repeat(2, 1)
    assert np.array_equal(film.film[preview], blocks[preview])
    assert np.array_equal(film.film[preview & top_left], per_pixel()(np.flatnonzero((preview & top_left).ravel()),
                                                                      16, seeds("preview")))
    assert (film.spp_map[preview] == np.where(top_left, 16, 0)[preview]).all()
    assert np.isnan(film.ratio_map[preview]).all()
    # the pilot only within PREVIEW_MARGIN of the box
    pilot = np.concatenate([p for name, p, _ in calls if name.startswith("pilot")])
    near = np.zeros((h, w), bool)
    near[37 - margin:61 + margin, 45 - margin:85 + margin] = True
    assert near.ravel()[pilot].all() and not near.all()
    rec = film.record  # the record counts only the measured pixels
    assert rec["preview_pixels"] == preview.sum() and rec["preview_spp"] == 4
    assert rec["samples"] == int(film.spp_map.astype(np.int64).sum())
    assert rec["fraction_met"] == pytest.approx(np.mean(film.ratio_map[~preview] <= 0.1), abs=1e-12)
    assert rec["pilot_samples"] < full.record["pilot_samples"]


def test_a_film_all_preview_is_one_pass():
    seeds, calls = seeds_of(1), []
    film = adaptive.render(spying(synthetic(1), seeds, calls), (H, W), k_of, 0.1, 16, 512, seeds,
                           preview=np.ones((H, W), bool), preview_spp=9)
    assert [(name, spp) for name, _, spp in calls] == [("preview", 36)]  # 2 x 2 x 9 on each block's top left
    assert np.array_equal(film.film, film.film[::2, ::2].repeat(2, 0).repeat(2, 1))
    assert film.spp_map.mean() == 9 and film.record["samples"] == 9 * H * W and film.record["pilot_samples"] == 0
