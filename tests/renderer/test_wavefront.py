"""renderer/wavefront.py: rendering a list of pixels is Mitsuba's own render of them (the same sampler draws in
the same order, the same film integrals), whatever the thread count."""
import numpy as np

from camsim.renderer import render, wavefront

from sampler_bias_support import Study, board_config


def test_all_pixels_are_mitsubas_render_to_the_ulp(mi):
    study = Study(mi, board_config(48, defocus=True), pilot_spp=4, pilot_renders=1)
    sensor = study.sensor("multijitter", 16)
    reference = render.render(mi, study.scene, sensor, 77)
    h, w, c = reference.shape
    ours = wavefront.render_pixels(mi, study.scene, sensor, np.arange(h * w), 16, 77).reshape(h, w, c)
    # The same samples; only the order of the 16-term sums may differ (Mitsuba's film accumulates in its own
    # order): at most a few ulps of the value, 16 terms x 2^-24 relative each.
    assert np.all(np.abs(ours - reference) <= 16 * np.spacing(np.maximum(np.abs(reference), 1e-30)))
    assert np.mean(ours == reference) > 0.5 and reference.max() > 0


def test_a_subset_is_its_pixels_of_a_render_and_thread_count_does_not_change_a_byte(mi):
    import drjit as dr

    study = Study(mi, board_config(48), pilot_spp=4, pilot_renders=1)
    sensor = study.sensor("multijitter", 16)
    pixels = np.arange(0, 48 * 36, 7)
    before = dr.thread_count()
    try:
        runs = []
        for threads in (1, before, 3):
            dr.set_thread_count(threads)
            runs.append(wavefront.render_pixels(mi, study.scene, sensor, pixels, 16, 5).tobytes())
    finally:
        dr.set_thread_count(before)
    assert runs[0] == runs[1] == runs[2]
    # a launch of a subset draws its own sequences: equal in distribution, so close to the full render's pixels
    # (edges differ by their Monte Carlo noise; the squares' interiors, most pixels, by well under 1 %)
    full = render.render(mi, study.scene, sensor, 5).reshape(-1, 3)[pixels]
    sub = np.frombuffer(runs[0], dtype=np.float32).reshape(-1, 3)
    assert np.median(np.abs(sub - full) / np.maximum(full, 1e-12)) < 0.01


def test_long_lists_are_cut_into_launches(mi, monkeypatch):
    study = Study(mi, board_config(32), pilot_spp=4, pilot_renders=1)
    sensor = study.sensor("independent", 4)
    pixels = np.arange(32 * 24)
    whole = wavefront.render_pixels(mi, study.scene, sensor, pixels, 4, 9)
    monkeypatch.setattr(wavefront, "MAX_WAVEFRONT", 4 * 100)  # 100 pixels per launch: 8 launches
    cut = wavefront.render_pixels(mi, study.scene, sensor, pixels, 4, 9)
    assert cut.shape == whole.shape and np.array_equal(cut[:100], whole[:100])  # the first launch's seed
    assert not np.array_equal(cut[100:200], whole[100:200])  # the next its own
    assert wavefront.render_pixels(mi, study.scene, sensor, pixels[:0], 4, 9).shape == (0, 3)
