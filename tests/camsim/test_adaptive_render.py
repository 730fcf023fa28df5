"""spp: auto through Mitsuba (camsim.capture.Camera.adaptive_film): the mean of many adaptive renders is the
uniform reference's at 16x the samples on flat, edge and dark pixels, where a stopping rule that keeps the
samples it decided on is not; the allocation settings are part of the render cache's key."""
import numpy as np
import pytest

import dataclasses

from camsim import capture
from camsim.renderer import wavefront

from sampler_bias_support import Renders, Study, board_config, pixel_bias, pixel_z, seed_list

Z = 4.5  # per region and channel: a false alarm below 1e-5 each


def _study(mi, max_spp=128):
    cfg = board_config(64, defocus=True)
    cfg["render"].update(spp="auto", max_spp=max_spp)
    return Study(mi, cfg, pilot_spp=64)


def _renders(films) -> Renders:
    films = np.asarray(films, dtype=np.float64)
    return Renders(None, films.sum(axis=0), np.square(films).sum(axis=0), len(films))


def test_adaptive_mean_is_the_uniform_reference_where_keeping_the_pilot_is_biased(mi):
    study = _study(mi)
    cam = capture.Camera(study.asm, mi, study.scene)
    lens, view = study.asm.lens, study.view
    # A short exposure (the white squares ~2.5e4 e-), at which the flat pixels' need is below the cap and the
    # allocation varies from pixel to pixel (at the scene's own, ~10^7 e-, nearly every pixel sits at its cap)
    t_exp = 6e-5
    results = [cam.adaptive_film(lens, view.R, view.t, s, t_exp) for s in seed_list("test", 12, salt=26)]
    spp_mean = np.mean([r.record["spp_mean"] for r in results])
    assert 16 < spp_mean < 128  # it did allocate: more than its floor, less than its cap on average
    reference = study.measure("independent", int(16 * spp_mean), seed_list("reference", 3, salt=26))
    bias, se, z = pixel_z(_renders([r.film for r in results]), reference, study.labels, len(study.names))
    assert set(study.names) >= {"white squares", "edges", "dark"}  # flat, edge and dark pixels
    assert np.all(np.abs(z) < Z), dict(zip(study.names, z.round(2).tolist()))
    # nor single pixels biased either way (the two sides of an edge, which a region's mean hides)
    _, t = pixel_bias(_renders([r.film for r in results]), reference, study.labels, len(study.names))
    assert np.all(t < Z), dict(zip(study.names, t.round(2).tolist()))

    # Keep the pilot where its own two halves of 4 samples agree within 10 %, else 64 more samples: the decision
    # looks at the samples it keeps; at an edge it keeps the halves that drew alike, more often those nearer 0 or
    # 1 of the coverage (biases of either sign, measured 1.4 % rms per edge pixel).
    h, w = lens.resolution[1], lens.resolution[0]
    pixels = np.arange(h * w)

    def keep_the_pilot(seed):
        one = lambda n, s: wavefront.render_pixels(mi, study.scene, study.sensor("multijitter", n), pixels, n, s)
        a, b = one(4, seed), one(4, seed ^ 0x5151)
        agree = np.abs(a - b) <= 0.1 * np.maximum((a + b) / 2, 1e-30)
        return np.where(agree, (a + b) / 2, one(64, seed ^ 0x7777)).reshape(h, w, -1)

    biased = [keep_the_pilot(s) for s in seed_list("test", 24, salt=27)]
    _, tb = pixel_bias(_renders(biased), reference, study.labels, len(study.names))
    assert tb[study.names.index("edges")] > Z, dict(zip(study.names, tb.round(2).tolist()))


def test_the_allocation_settings_are_in_the_cache_key(mi, tmp_path):
    from camsim import cache

    study = _study(mi, max_spp=64)
    stores = cache.Stores(cache.RenderStore(tmp_path / "cache"))
    lens, view = study.asm.lens, study.view
    cam = capture.Camera(study.asm, mi, study.scene, store=stores)
    first = cam.adaptive_film(lens, view.R, view.t, 3, 0.04)
    again = capture.Camera(study.asm, mi, study.scene, store=stores).adaptive_film(lens, view.R, view.t, 3, 0.04)
    assert again.film.tobytes() == first.film.tobytes() and stores.stats.hits == 1
    assert again.spp_map.tobytes() == first.spp_map.tobytes() and again.record == first.record

    for change in ({"max_spp": 128}, {"noise_budget": 0.05}, {"min_spp": 25}):
        cfg = study.asm.cfg.model_copy(update={"render": study.asm.cfg.render.model_copy(update=change)})
        asm = dataclasses.replace(study.asm, cfg=cfg)
        hits = stores.stats.hits
        capture.Camera(asm, mi, study.scene, store=stores).adaptive_film(lens, view.R, view.t, 3, 0.04)
        assert stores.stats.hits == hits, change  # a new render, not the first one's


def test_a_moving_camera_is_sampled_over_its_shutter(mi):
    # The camera pans at 200 deg/s (11 px of blur) during the 40 ms exposure under a rolling shutter: the
    # adaptive film (16-64 spp) is the time average, as a uniform render of the same request is: it differs from
    # a 256-spp uniform render by about what a 64-spp uniform render does (their Monte Carlo noise), and from the
    # static film by several times that.
    cfg = board_config(48)
    cfg["render"].update(spp="auto", max_spp=64)
    cfg["motion"] = {"camera": {"angular_velocity_deg_per_s": [0.0, 200.0, 0.0]}}
    cfg["sensor"]["shutter"] = {"type": "rolling", "line_time_s": 2e-5}
    study = Study(mi, cfg, pilot_spp=4, pilot_renders=1)
    cam = capture.Camera(study.asm, mi, study.scene)
    lens, view = study.asm.lens, study.view
    t_exp = study.asm.cfg.sensor.exposure_time_s
    moving = cam.adaptive_film(lens, view.R, view.t, 11, t_exp).film
    request = capture.keys.film_request(study.asm.cfg, lens, view.R, view.t, study.asm.colour.bands, 256, 12, t_exp)
    targets = capture.keys.scene_parts(study.asm.cfg)[0]["targets"]
    uniform = capture.render_view(mi, study.scene, request, targets)
    at_cap = capture.render_view(mi, study.scene, dataclasses.replace(request, spp=64, seed=13), targets)
    static_cfg = board_config(48)
    static_cfg["render"].update(spp="auto", max_spp=64)
    static = Study(mi, static_cfg, pilot_spp=4, pilot_renders=1)
    still = capture.Camera(static.asm, mi, static.scene).adaptive_film(lens, view.R, view.t, 11, t_exp).film
    rel = lambda x, y: np.abs(x - y).mean() / y.mean()
    noise = rel(at_cap, uniform)
    assert rel(moving, uniform) < 1.5 * noise and rel(still, uniform) > 3 * noise
    assert moving.mean() == pytest.approx(uniform.mean(), rel=0.01)  # the same light, blurred
