"""Bias of Mitsuba's samplers as camsim uses them, measured: shared by tests/renderer/test_render_sampler_bias.py and
benchmarks/sampler_bias.py.

A scene is a small camsim config: the Cornell box with camsim's camera in it (from the box's viewpoint, its
floor close up, or with its materials coated), path traced or direct, or the default scene's checkerboard under
camsim's distant light (in focus, or blurred at f/1.4). It is assembled and rendered through camsim's own code:
the scene ``capture.build_scene`` builds, the camera plugin and film ``renderer.render.make_sensor`` makes, and
for the two-pass scheme ``noise_budget.render_with_budget`` with the passes' seeds seed ^ (k x PASS_SEED_STRIDE)
(``capture.Camera._passes``). Nothing here checks camsim's validation: every sampler and count can be measured.

Statistics. A configuration (sampler, spp or two passes of spp / 2) is rendered R times with independent seeds;
the reference is Q renders with the ``independent`` sampler (unbiased: every number an independent uniform one)
at many more samples each. Regions (pixels of one surface, edges, dark pixels) come from a separate pilot render
(its own seeds), so choosing them does not select the reference's noise. Two standard errors of a region mean:

* ``compare``, from the renders' scatter: each render's region mean is one independent draw, so
  bias = mean(m) - mean(q), SE^2 = var(m) / R + var(q) / Q (ddof 1), t with Welch-Satterthwaite degrees of
  freedom (any correlation between a render's pixels is in the scatter): the benchmark's;
* ``pixel_z``, from the pixels' scatter: pixels are independent (each has its own sampler sequence), so the
  region mean's variance is the sum of its pixels' variances of the mean (each from its R films) / n^2, close to
  normal from few films when n is large: the tests'.

``pixel_bias`` adds the rms bias of single pixels (biases of either sign within a region cancel in its mean).
``dimension_correlation`` and ``stratified_coincidence`` measure the samplers themselves: why they are biased.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

SAMPLERS = ("independent", "stratified", "multijitter", "ldsampler", "orthogonal")
REFERENCE_SAMPLER = "independent"
# Seeds: SeedSequence-derived 31-bit values, one stream per purpose, so that no two renders share a seed and no
# two seeds differ by a small multiple of the sample count (Mitsuba seeds a pixel's permutations with seed + spp x
# pixel index: seeds spp apart would give neighbouring pixels the same strata).
PURPOSE = {"test": 11, "reference": 12, "pilot": 13}


def seed_list(purpose: str, count: int, salt: int = 0) -> list[int]:
    """``count`` 31-bit Mitsuba seeds of their own for ``purpose`` (and ``salt``: e.g. the sample count)."""
    state = np.random.SeedSequence([PURPOSE[purpose], salt]).generate_state(count)
    return [int(v & 0x7FFFFFFF) for v in state]


def cornell_config(size: int, integrator: str = "path", max_depth: int = 6, rr_depth: int = 5,
                   glossy: bool = False) -> dict:
    """Mitsuba's Cornell box through camsim's camera (its own viewpoint, f/5.6 focused at 3.9 m: the shipped
    scenes/cornell_box.yaml at ``size`` x ``size`` px, same field of view), lights at their own scale. ``glossy``:
    its three diffuse materials under a smooth dielectric coating (``plastic``: two lobes, chosen by a 1D sample)."""
    scene = {"builtin": "cornell_box"}
    if glossy:
        from camsim.renderer import variant

        box = variant.select().cornell_box()
        for name in ("white", "green", "red"):
            box[name] = {"type": "plastic", "diffuse_reflectance": box[name]["reflectance"]}
        scene = {"mitsuba_dict": box}
    return {"name": "sampler_bias_cornell", "seed": 5,
            "scene": {**scene, "unit_m": 1.0, "camera_from_scene": True, "emitters": {"scale": 1.0}},
            "camera": {"resolution": [size, size], "pixel_pitch_um": 22.34 * 256 / size, "focal_length_mm": 8.0,
                       "f_number": 5.6, "focus_distance_m": 3.9},
            "sensor": {"exposure_time_s": 0.01},
            "render": {"spp": 2, "integrator": {"type": integrator, "max_depth": max_depth, "rr_depth": rr_depth}},
            "calibration": {"enabled": False}, "output": {"dng": False}}


def floor_config(size: int, integrator: str = "path", max_depth: int = 8, rr_depth: int = 5) -> dict:
    """The Cornell box's floor seen close up (an 8 degree field of view from outside the box, aimed at the free
    floor in front of the tall box), so that every pixel sees the one surface: the box's floor is where the
    stratified sampler's bias is largest relative to the noise (+0.8 % at two passes of 16, path traced)."""
    cfg = cornell_config(size, integrator, max_depth, rr_depth)
    cfg["scene"]["camera_from_scene"] = False
    cfg["camera"].update(pixel_pitch_um=2e3 * 8.0 * math.tan(math.radians(4.0)) / size, focus_distance_m=2.6)
    cfg["views"] = {"poses": [{"name": "floor", "position_m": [-0.5, 0.3, 2.8], "look_at_m": [-0.5, -1.0, 0.6],
                               "up": [0.0, 1.0, 0.0]}]}
    return cfg


def board_config(width: int, integrator: str = "direct", defocus: bool = False) -> dict:
    """The default scene (scenes/calibration_checkerboard.yaml: checkerboard under camsim's D65 distant light,
    f/4 thin lens focused at 0.6 m, Nikon sensor bands) at ``width`` x 3/4 ``width`` px, same field of view, its
    first view. ``defocus``: at f/1.4 focused at 2 m (the board 0.35-0.6 m away: blur circles of tens of px)."""
    import yaml

    from conftest import ROOT, with_overrides

    cfg = yaml.safe_load((ROOT / "scenes" / "calibration_checkerboard.yaml").read_text())
    lens = {"camera.f_number": 1.4, "camera.focus_distance_m": 2.0} if defocus else {}
    return with_overrides(cfg, {"name": "sampler_bias_board", "camera.resolution": [width, width * 3 // 4],
                                "camera.pixel_pitch_um": 3.75 * 1280 / width, "views.generate.count": 1,
                                "views.generate.margin_px": 1, "render.spp": 2,
                                "render.integrator": {"type": integrator},
                                "calibration.enabled": False, "output.dng": False, **lens})


def with_render(cfg: dict, sampler: str, spp: int) -> dict:
    """``cfg`` with render.sampler and render.spp set (a copy)."""
    import copy

    out = copy.deepcopy(cfg)
    out["render"].update(sampler=sampler, spp=spp)
    return out


class Study:
    """One scene, rendered through camsim's camera by any sampler; regions from a pilot render."""

    def __init__(self, mi, cfg: dict, pilot_spp: int = 256, pilot_renders: int = 2):
        from camsim import assemble, capture, noise_budget
        from camsim import config as cfgmod

        self.mi = mi
        self.asm = assemble.assemble(cfgmod.parse(cfg))
        self.scene = capture.build_scene(mi, self.asm)
        self.view = self.asm.views[0]
        self.mid_grey_e = noise_budget.MID_GREY_FRACTION * self.asm.sensor.full_well_e
        self._sensors: dict = {}
        pilot = np.mean([self.render(REFERENCE_SAMPLER, pilot_spp, s)
                         for s in seed_list("pilot", pilot_renders)], axis=0)
        self.labels, self.names = self._regions(pilot)

    def sensor(self, sampler: str, spp: int):
        from camsim.renderer import render

        key = (sampler, spp)
        if key not in self._sensors:
            cfg = self.asm.cfg
            self._sensors[key] = render.make_sensor(self.mi, self.asm.lens, self.view.R, self.view.t,
                                                    self.asm.colour.bands, spp, sampler, integrator=cfg.integrator,
                                                    area_lights=cfg.area_lights)
        return self._sensors[key]

    def render(self, sampler: str, spp: int, seed: int, passes: int = 1) -> np.ndarray:
        """The film [H, W, C] float64: one render of ``spp`` samples, or camsim's two passes of spp / 2 (the
        noise budget's mean)."""
        from camsim import capture, noise_budget
        from camsim.renderer import render

        if passes == 1:
            return render.render(self.mi, self.scene, self.sensor(sampler, spp), seed).astype(np.float64)
        assert passes == noise_budget.PASSES
        one = lambda n, k: render.render(self.mi, self.scene, self.sensor(sampler, n),
                                         seed ^ (capture.PASS_SEED_STRIDE * k))
        return noise_budget.render_with_budget(one, spp, self.mid_grey_e)[0].astype(np.float64)

    def measure(self, sampler: str, spp: int, seeds, passes: int = 1) -> "Renders":
        """Every render's region means and the per-pixel sums of ``len(seeds)`` renders."""
        flat = self.labels.ravel()
        counts = np.bincount(flat, minlength=len(self.names) + 1)[1:]
        means, s1, s2 = [], 0.0, 0.0
        for seed in seeds:
            film = self.render(sampler, spp, seed, passes)
            sums = np.stack([np.bincount(flat, film[..., c].ravel(), minlength=len(self.names) + 1)
                             for c in range(film.shape[-1])], axis=-1)[1:]
            means.append(sums / counts[:, None])
            s1, s2 = s1 + film, s2 + film * film
        return Renders(np.asarray(means), s1, s2, len(seeds))

    def _regions(self, pilot):
        """(label image [H, W], region names; label k is names[k - 1], 0 unused) from the truth maps and the
        pilot: per surface, edges (a 3 x 3 neighbourhood spanning two surfaces or a turn of the normal; on the
        board, a 10 % radiance step: its squares' borders) and dark pixels (the faintest tenth of the others that
        are lit at all)."""
        from scipy import ndimage

        from camsim.renderer import truth_maps

        tm = truth_maps.truth_maps(self.mi, self.scene, self.asm.lens, self.view.R, self.view.t,
                                   self.asm.cfg.scene.unit_m if self.asm.cfg.scene is not None else 1.0)
        surface, surface_names = self._surfaces(tm, pilot)
        step = lambda x: ndimage.maximum_filter(x, 3) - ndimage.minimum_filter(x, 3)
        total = pilot.sum(axis=-1)
        edge = (step(surface) > 0) | np.any([step(tm["normal"][..., i]) > 0.05 for i in range(3)], axis=0)
        if self.asm.cfg.scene is None:
            edge |= step(total) > 0.1 * ndimage.maximum_filter(total, 3)
        edge &= surface > 0
        rest = (surface > 0) & ~edge
        rest &= total > 0.01 * np.median(total[rest])  # not the shadows a direct render leaves black
        dark = rest & (total <= np.quantile(total[rest], 0.1))
        labels = np.where(edge, len(surface_names) + 1, np.where(dark, len(surface_names) + 2, surface))
        names = [*surface_names, "edges", "dark"]
        keep = [k for k in range(1, len(names) + 1) if np.count_nonzero(labels == k) >= 8]
        remap = np.zeros(len(names) + 1, int)
        remap[keep] = np.arange(1, len(keep) + 1)
        return remap[labels], [names[k - 1] for k in keep]

    def _surfaces(self, tm, pilot):
        """(surface label [H, W] (0: none), names): the Cornell box's walls, floor, ceiling and boxes from the
        hit points; the board's white and black squares from the pilot."""
        hit = np.isfinite(tm["depth_m"])
        if self.asm.cfg.scene is None:
            total = pilot.sum(axis=-1)
            white = np.quantile(total[hit], 0.95)
            labels = np.where(hit & (total > 0.5 * white), 1, np.where(hit, 2, 0))
            return labels, ["white squares", "black squares"]
        from camsim.renderer import truth_maps

        origins, dirs = truth_maps.chief_rays(self.asm.lens, self.view.R, self.view.t)
        p = (origins + dirs * np.where(hit.ravel(), tm["distance_m"].ravel(), 0.0)[:, None]).reshape(*hit.shape, 3)
        ids = np.asarray(tm["shape_ids"])[np.maximum(tm["shape_index"].astype(int), 0)]
        near = lambda a, v: np.abs(a - v) < 1e-3
        walls = {"red wall": ids == "red-wall", "green wall": ids == "green-wall",
                 "floor": near(p[..., 1], -1.0), "ceiling": near(p[..., 1], 1.0) & (ids != "light"),
                 "back wall": near(p[..., 2], -1.0)}
        labels = np.zeros(hit.shape, int)
        for k, mask in enumerate(walls.values(), start=1):
            labels[hit & mask & (labels == 0)] = k
        labels[hit & (labels == 0) & (ids != "light")] = len(walls) + 1
        return labels, [*walls, "boxes"]


@dataclasses.dataclass
class Renders:
    """R renders of one configuration: region means [R, G, C] and per-pixel sums of the films and their squares."""

    means: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    count: int

    def pixel_mean_and_var(self):
        """(per-pixel mean [H, W, C], the unbiased variance of that mean)."""
        m = self.s1 / self.count
        return m, np.maximum(self.s2 - self.count * m * m, 0.0) / (self.count * (self.count - 1))


def pixel_bias(test: Renders, reference: Renders, labels: np.ndarray, regions: int):
    """Per region [G]: (rms per-pixel bias over the region's mean, t of the bias^2): biases of either sign within
    a region (the two sides of an edge), which its mean hides. Per pixel and channel, (mean_test - mean_ref)^2 -
    var(mean_test) - var(mean_ref) (unbiased variance estimates) is an unbiased estimate of bias^2 whatever the
    noise's distribution; D sums it over the channels. Pixels are independent (each has its own sampler
    sequence), so the region mean of D has the standard error scatter / sqrt(pixels): t = mean D / SE scatters
    about 0 with unit spread when there is no bias. rms = sqrt(max(mean D, 0)) / the region's mean channel sum."""
    (ma, va), (mb, vb) = test.pixel_mean_and_var(), reference.pixel_mean_and_var()
    d = ((ma - mb) ** 2 - va - vb).sum(axis=-1)
    rms, t = np.zeros(regions), np.zeros(regions)
    level = mb.sum(axis=-1)
    for g in range(regions):
        sel = labels == g + 1
        dg = d[sel]
        rms[g] = math.sqrt(max(dg.mean(), 0.0)) / level[sel].mean()
        t[g] = dg.mean() / (dg.std(ddof=1) / math.sqrt(dg.size))
    return rms, t


def pixel_z(test: Renders, reference: Renders, labels: np.ndarray, regions: int):
    """Per region and channel [G, C]: (relative bias, its relative SE, z) of the region means of ``test`` against
    ``reference``, the SE from the pixels' own scatter: a region mean's variance is the sum of its pixels'
    variances of the mean / n^2 (sample variances over each configuration's films; pixels are independent), so
    few films suffice when the region has many pixels (the z is then close to normal)."""
    (ma, va), (mb, vb) = test.pixel_mean_and_var(), reference.pixel_mean_and_var()
    shape = (regions, ma.shape[-1])
    bias, se, level = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    for g in range(regions):
        sel = labels == g + 1
        n = np.count_nonzero(sel)
        bias[g] = (ma[sel] - mb[sel]).mean(axis=0)
        se[g] = np.sqrt((va[sel] + vb[sel]).sum(axis=0)) / n
        level[g] = mb[sel].mean(axis=0)
    return bias / level, se / level, bias / se


def compare(test: np.ndarray, reference: np.ndarray):
    """Per region and channel ([G, C] arrays, and [G] for the channel sum): (relative bias, its relative SE, t,
    Welch-Satterthwaite degrees of freedom) of the means of ``test`` [R, G, C] against ``reference`` [Q, G, C]."""
    out = []
    for a, b in ((test, reference), (test.sum(axis=-1), reference.sum(axis=-1))):
        ma, mb = a.mean(axis=0), b.mean(axis=0)
        va, vb = a.var(axis=0, ddof=1) / len(a), b.var(axis=0, ddof=1) / len(b)
        se = np.sqrt(va + vb)
        with np.errstate(divide="ignore", invalid="ignore"):
            dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
            out.append(((ma - mb) / mb, se / mb, (ma - mb) / se, dof))
    return out


def critical_t(dof, tests: int, false_alarm: float) -> np.ndarray:
    """|t| above which a two-sided test fails, Bonferroni over ``tests`` comparisons: the family-wise chance of
    a false failure is at most ``false_alarm``."""
    from scipy import stats

    return stats.t.isf(false_alarm / (2 * tests), dof)


# The order in which camsim's renders draw sample dimensions (Mitsuba 3.9.1, src/render/integrator.cpp and
# src/integrators/path.cpp): pixel (2D), lens (2D), wavelength (1D), then per bounce the light (2D), the BSDF's
# lobe choice (1D) and direction (2D), Russian roulette (1D); 7 bounces here.
DIMENSIONS = ["2d", "2d", "1d"] + ["2d", "1d", "2d", "1d"] * 7
READ = {"camera": 3, "direct": 4, "all": len(DIMENSIONS)}  # how many dimensions each integrand reads


def sample_dimensions(mi, sampler: str, spp: int, samples: int, seed: int = 1) -> tuple[list[str], np.ndarray]:
    """(names, values [variables, pixels x spp]) of the dimensions in DIMENSIONS order, drawn as Mitsuba's
    integrators draw them from a sampler seeded for a wavefront of spp samples per pixel; a 2D dimension d gives
    the variables 'dx' and 'dy'."""
    s = mi.load_dict({"type": sampler, "sample_count": spp})
    s.set_samples_per_wavefront(spp)
    s.seed(seed, max(256, samples // spp) * spp)
    names, values = [], []
    for d, kind in enumerate(DIMENSIONS):
        if kind == "1d":
            names.append(str(d))
            values.append(np.asarray(s.next_1d()))
        else:
            v = np.asarray(s.next_2d())
            names += [f"{d}x", f"{d}y"]
            values += [v[0], v[1]]
    return names, np.array(values)


def dimension_correlation(mi, sampler: str, spp: int, samples: int = 524288, bins: int = 8) -> dict:
    """{"camera" | "direct" | "all": (largest chi^2/dof, its pair)}: the 8 x 8 histograms of every pair of
    variables from different dimensions among those each integrand reads (renderer.render.dimensions_read)
    against uniform. Independent numbers give 1.0-1.7 for the largest of these (524288 samples); a stratified
    sampler's even spread lowers the typical value below 1."""
    names, u = sample_dimensions(mi, sampler, spp, samples)
    b = np.minimum((u * bins).astype(int), bins - 1)
    dim = [int(n.rstrip("xy")) for n in names]
    expected = u.shape[1] / bins ** 2
    out = {}
    for key, count in READ.items():
        best = (0.0, None)
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                if dim[i] < count and dim[j] < count and dim[i] != dim[j]:
                    h = np.bincount(b[i] * bins + b[j], minlength=bins * bins)
                    c = float(np.sum((h - expected) ** 2 / expected) / (bins * bins - 1))
                    best = max(best, (c, (names[i], names[j])), key=lambda x: x[0])
        out[key] = best
    return out


def stratified_coincidence(mi, spp: int, dims: int, pixels: int = 4096, seed: int = 1) -> np.ndarray:
    """[dims, dims] the fraction of samples whose strata of dimension a and b (the index floor(u spp) of each
    sample's 1D value, ``next_1d``) differ by exactly b - a modulo spp; independent strata would give 1 / spp."""
    s = mi.load_dict({"type": "stratified", "sample_count": spp})
    s.set_samples_per_wavefront(spp)
    s.seed(seed, pixels * spp)
    strata = np.array([np.floor(np.asarray(s.next_1d()) * spp).astype(int) for _ in range(dims)])
    diff = (strata[None, :, :] - strata[:, None, :]) % spp
    expected = (np.arange(dims)[None, :] - np.arange(dims)[:, None]) % spp
    return np.mean(diff == expected[..., None], axis=-1)


