"""Every sampler and integrator camsim lets render is unbiased there, and the samplers it refuses are biased: the
mean of a few small renders of each configuration, through camsim's camera, film and two-pass noise budget,
against a reference of the independent sampler (unbiased by construction) at 16 times their samples.

Scenes (tests/sampler_bias_support.py): the default scene's checkerboard under camsim's distant light (the
target scene; regions: white squares, black squares, edges), and the Cornell box's floor close up, lit by the
box's area light and its walls (the path traced scene; regions: the floor and its faintest tenth): every pixel
sees the surface where the stratified sampler's bias is largest against the noise.

Statistics: per region and channel, the difference of the two means has the variance sum(var_test + var_ref)
/ n^2 over its n pixels, each pixel's variance of the mean taken from the scatter of its own films (pixels are
independent: each has its own sampler sequence), so z = difference / SE is close to normal even from a few
films. A case passes when every |z| < K, K the two-sided normal quantile that keeps the chance of a false
failure of the case below FALSE_FAILURE (Bonferroni over its region-channel comparisons: K = 4.3-4.4). Each
allowed case also asserts its power: a bias of POWER of the main region's mean would exceed K standard errors.
The refused samplers at camsim's former default count (two passes of 16) must show their bias, some |z| > K:
the check that the test can fail (the reference, sized for the allowed cases, has 8x their samples). The
allowed floor cases see a bias of 0.7 % (stratified's at two passes of 16): a sampler_for that picked stratified
for auto fails test_allowed_sampler_is_unbiased[floor-path-auto-32] (z 5.7). benchmarks/sampler_bias.py
measures all of it with larger renders; the reasons are in renderer/render.py.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import sampler_bias_support as sb

FALSE_FAILURE = 1e-4
REFERENCE_FACTOR = 16
# (scene, integrator, render.sampler, render.spp = two passes of spp / 2); auto resolves as camsim resolves it.
ALLOWED = [
    ("board", "direct", "auto", 32),          # multijitter: camsim's default for its targets
    ("board", "direct", "independent", 32),
    ("board", "path", "auto", 32),            # independent: below 36 per pass
    ("floor", "direct", "auto", 32),          # independent: an area light is sampled and 16 < 20 per pass
    ("floor", "direct", "multijitter", 40),
    ("floor", "path", "auto", 32),
    ("floor", "volpath", "auto", 32),
]
# More samples (heavy, about 40 s): multijitter at the fewest samples per pass auto picks it for path tracing.
ALLOWED_HEAVY = [("floor", "path", "multijitter", 72), ("floor", "volpath", "multijitter", 72)]
# Refused; measured on this floor at 32 x 32 px (benchmarks/sampler_bias.py): stratified +0.71 +- 0.04 %,
# ldsampler -0.83 +- 0.05 % (two passes of 16, path, max_depth 8).
REFUSED = [("floor", "path", "stratified", 32), ("floor", "path", "ldsampler", 32)]
POWER = {"board": 0.01, "floor": 0.01}   # of the main region's mean (white squares, floor)
FILMS = {"board": 4, "floor": 8}         # films per allowed configuration; the reference has 4
REFUSED_FILMS = 16
SIZE = {"board": 48, "floor": 24}        # px across


def _config(scene: str, integrator: str, size: int) -> dict:
    return sb.board_config(size, integrator) if scene == "board" else sb.floor_config(size, integrator)


@pytest.fixture(scope="module")
def studies(mi):
    """{(scene, integrator): (Study, reference Renders)} for the CI cases."""
    return _reference(mi, ALLOWED, REFUSED)


@pytest.fixture(scope="module")
def heavy_studies(mi):
    return _reference(mi, ALLOWED_HEAVY, [])


def _reference(mi, allowed, refused) -> dict:
    """{(scene, integrator): (Study, reference: 4 films of REFERENCE_FACTOR x the samples of the largest allowed
    case of that scene and integrator, films x spp / 4 each)}."""
    out = {}
    for key in sorted({case[:2] for case in allowed + refused}):
        most = max([FILMS[s] * spp for s, i, _, spp in allowed if (s, i) == key] or [32])
        study = sb.Study(mi, _config(*key, SIZE[key[0]]), pilot_spp=64)
        out[key] = study, study.measure(sb.REFERENCE_SAMPLER, REFERENCE_FACTOR * most // 4,
                                        sb.seed_list("reference", 4))
    return out


def _z(studies, scene, integrator, sampler, spp, films, size):
    """(z [G, C], relative SE [G, C], K) of ``films`` renders of two passes of spp / 2 against the reference,
    after checking how camsim treats the configuration (its warnings and errors, the sampler auto picks)."""
    from camsim import config as cfgmod
    from camsim.renderer import render

    study, ref = studies[scene, integrator]
    cfg = cfgmod.parse(sb.with_render(_config(scene, integrator, size), sampler, spp))
    assert not cfg.sampler_problems()  # neither refused nor warned
    name = render.sampler_for(sampler, cfg.integrator, spp // 2, cfg.area_lights)
    test = study.measure(name, spp, sb.seed_list("test", films, salt=spp), passes=2)
    _, rel_se, z = sb.pixel_z(test, ref, study.labels, len(study.names))
    k = stats.norm.isf(FALSE_FAILURE / (2 * z.size))
    print(f"\n{scene} {integrator} {sampler} ({name}) 2x{spp // 2}: max |z| {np.abs(z).max():.2f} (K {k:.2f}); z "
          f"{dict(zip(study.names, np.round(z, 1).tolist()))}; SE {np.round(100 * rel_se.max(axis=1), 3)} %")
    return z, rel_se, k


def _biased_z(studies, scene, integrator, sampler, spp, films):
    """z [G, C] and K of a configuration camsim refuses (rendered through the same code, validation skipped)."""
    study, ref = studies[scene, integrator]
    test = study.measure(sampler, spp, sb.seed_list("test", films, salt=spp), passes=2)
    z = sb.pixel_z(test, ref, study.labels, len(study.names))[2]
    k = stats.norm.isf(FALSE_FAILURE / (2 * z.size))
    print(f"\n{scene} {integrator} {sampler} 2x{spp // 2} (refused): max |z| {np.abs(z).max():.2f} (K {k:.2f})")
    return z, k


def _unbiased(studies, scene, integrator, sampler, spp):
    z, rel_se, k = _z(studies, scene, integrator, sampler, spp, FILMS[scene], SIZE[scene])
    assert np.all(np.abs(z) < k), z
    assert np.all(k * rel_se[0] < POWER[scene]), rel_se[0]


@pytest.mark.parametrize("scene, integrator, sampler, spp", ALLOWED, ids=["-".join(map(str, c)) for c in ALLOWED])
def test_allowed_sampler_is_unbiased(studies, scene, integrator, sampler, spp):
    _unbiased(studies, scene, integrator, sampler, spp)


@pytest.mark.heavy
@pytest.mark.parametrize("scene, integrator, sampler, spp", ALLOWED_HEAVY,
                         ids=["-".join(map(str, c)) for c in ALLOWED_HEAVY])
def test_allowed_sampler_is_unbiased_more_samples(heavy_studies, scene, integrator, sampler, spp):
    _unbiased(heavy_studies, scene, integrator, sampler, spp)


@pytest.mark.parametrize("scene, integrator, sampler, spp", REFUSED, ids=["-".join(map(str, c)) for c in REFUSED])
def test_refused_sampler_is_biased(studies, scene, integrator, sampler, spp):
    from camsim import config as cfgmod

    with pytest.raises(cfgmod.ConfigError, match=f"render.sampler: the {sampler} sampler"):
        cfgmod.parse(sb.with_render(_config(scene, integrator, SIZE[scene]), sampler, spp))
    z, k = _biased_z(studies, scene, integrator, sampler, spp, REFUSED_FILMS)
    assert np.abs(z).max() > k, z


def test_shipped_scenes_render_with_an_unbiased_sampler():
    """No shipped scene is refused or warned about its sampler: each renders with auto or a choice unbiased for
    its integrator and counts (a default must not warn)."""
    from camsim import config as cfgmod
    from conftest import ROOT

    scenes = sorted((ROOT / "scenes").glob("*.yaml"))
    assert len(scenes) >= 10
    for path in scenes:
        cfg = cfgmod.load(path)
        assert cfg.sampler_problems() == [], (path.name, cfg.sampler_problems())


def test_multijitter_below_its_count_warns_in_one_line(tmp_path, capsys):
    """An explicit multijitter that path traces passes of 16: valid, with one warning line naming render.sampler
    and its line in the file; the default (auto) gives none."""
    from camsim.cli import main
    from conftest import write_config

    for sampler, warned in (("multijitter", True), ("auto", False)):
        cfg = sb.with_render(sb.floor_config(24), sampler, 32)
        path = write_config(tmp_path / f"{sampler}.yaml", cfg)
        assert main(["validate", str(path)]) == 0
        lines = [line for line in capsys.readouterr().err.splitlines() if "render.sampler" in line]
        if not warned:
            assert lines == []
            continue
        assert len(lines) == 1 and lines[0].startswith(f"camsim: warning: {path}:"), lines
        assert "render.sampler: multijitter below 36 samples per pass (16 here) correlates a BSDF's lobe choice" \
               in lines[0] and "use auto (the default)" in lines[0], lines[0]
