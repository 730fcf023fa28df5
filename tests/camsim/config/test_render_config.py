"""render.noise_budget (true, false, or the fraction alpha^2 in (0, 1] itself), spp: auto's min_spp and max_spp, and
render.quality: draft (what ``camsim run --preview`` sets): what each accepts and means, and the one line naming
the key for what it refuses."""
from __future__ import annotations

import pytest
import yaml

from camsim import config
from conftest import ROOT, refused, tiny_config, write_config

SCENES = sorted((ROOT / "scenes").glob("*.yaml"))


def _render(**render):
    return config.parse(tiny_config(**{f"render.{k}": v for k, v in render.items()})).render


@pytest.mark.parametrize("value, alpha2", [
    (True, 0.1),     # the default: render variance 10 % of the shot-noise variance
    (False, None),   # off: one pass, nothing measured
    (0.05, 0.05),
    (1, 1.0),        # a number is the fraction itself: 1 is alpha^2 = 1, not true
    (1.0, 1.0),
])
def test_noise_budget_values_and_their_fraction(value, alpha2):
    render = _render(noise_budget=value)
    assert render.budget_fraction == alpha2
    assert (render.noise_budget is True) == (value is True) and (render.noise_budget is False) == (value is False)


@pytest.mark.parametrize("text, alpha2", [
    ("true", 0.1), ("yes", 0.1),      # YAML's booleans (1.1 reads yes/no/on/off as booleans too)
    ("false", None), ("off", None),
    ("1", 1.0), ("0.25", 0.25),
    ("1e-3", 1e-3), ('"0.1"', 0.1),  # YAML 1.1 reads 1e-3 as a string: read as every other number of the config
])
def test_noise_budget_as_yaml_writes_it(tmp_path, text, alpha2):
    path = write_config(tmp_path / "scene.yaml", tiny_config())
    path.write_text(path.read_text().replace("render:\n", f"render:\n  noise_budget: {text}\n", 1))
    assert config.load(path).render.budget_fraction == alpha2


@pytest.mark.parametrize("value, expected", [
    (0, "render.noise_budget: must be > 0; got 0"),                      # not false: 0 is a number
    (-0.1, "render.noise_budget: must be > 0; got -0.1"),
    (1.5, "render.noise_budget: must be <= 1; got 1.5"),
    (2, "render.noise_budget: must be <= 1; got 2"),
    ("x", "render.noise_budget: must be true or false or a number; got 'x'"),
    ("true", "render.noise_budget: must be true or false or a number; got 'true'"),  # a quoted word is no boolean
    ("nan", "render.noise_budget: must be a finite number (not .nan or .inf); got 'nan'"),
    (float("nan"), "render.noise_budget: must be a finite number (not .nan or .inf); got nan"),
    (float("inf"), "render.noise_budget: must be a finite number (not .nan or .inf); got inf"),
    ([0.1], "render.noise_budget: must be true or false or a number"),
])
def test_noise_budget_refused_naming_it(tmp_path, capsys, value, expected):
    path = write_config(tmp_path / "scene.yaml", tiny_config(**{"render.noise_budget": value}))
    line = refused(["validate", path], capsys, contains=expected)
    line_no = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if "noise_budget" in text)
    assert f"scene.yaml:{line_no}: render.noise_budget" in line, line


def test_auto_needs_a_budget(tmp_path, capsys):
    path = write_config(tmp_path / "scene.yaml", tiny_config(**{"render.spp": "auto", "render.noise_budget": False}))
    refused(["validate", path], capsys, contains="render.noise_budget: spp: auto allocates samples to the noise "
                                                 "budget, so it cannot be false")


@pytest.mark.parametrize("render, expected", [
    ({"min_spp": 64, "max_spp": 32}, "render.min_spp: must be at most max_spp (32); got 64"),
    ({"max_spp": 8}, "render.max_spp: must be at least min_spp (16, its default); got 8"),  # the key the user set
    ({"min_spp": 0}, "render.min_spp: must be >= 1; got 0"),
    ({"max_spp": 1}, "render.max_spp: must be >= 2; got 1"),
    ({"min_spp": True}, "render.min_spp: true/false is not allowed here"),
])
def test_auto_spp_limits_refused_naming_the_key(tmp_path, capsys, render, expected):
    cfg = tiny_config(**{"render.spp": "auto", **{f"render.{k}": v for k, v in render.items()}})
    refused(["validate", write_config(tmp_path / "scene.yaml", cfg)], capsys, contains=expected)


def test_auto_spp_limits_may_meet():
    render = _render(spp="auto", min_spp=64, max_spp=64)
    assert (render.min_spp, render.max_spp) == (64, 64)


@pytest.mark.parametrize("render", [
    {"spp": 64, "noise_budget": 0.05},
    {"spp": "auto", "noise_budget": False},          # refused as final (no budget to allocate to); draft replaces it
    {"spp": "auto", "min_spp": 64, "max_spp": 32},   # refused as final; draft samples neither
    {"spp": 33},                                     # odd with a budget; draft is one pass of 4
])
def test_draft_is_four_spp_one_pass_no_budget(render):
    draft = _render(quality="draft", **render)
    assert (draft.spp, draft.noise_budget, draft.budget_fraction, draft.quality) == (4, False, None, "draft")


def test_draft_in_the_resolved_yaml_reads_back_as_draft():
    cfg = config.parse(tiny_config(**{"render.quality": "draft", "render.spp": 64}))
    saved = yaml.safe_load(config.resolved_yaml(cfg))["render"]
    assert (saved["quality"], saved["spp"], saved["noise_budget"]) == ("draft", 4, False)
    assert config.parse(yaml.safe_load(config.resolved_yaml(cfg))).render == cfg.render


@pytest.mark.parametrize("value", ["fast", "DRAFT", True, 4])
def test_quality_refused_naming_it(tmp_path, capsys, value):
    path = write_config(tmp_path / "scene.yaml", tiny_config(**{"render.quality": value}))
    refused(["validate", path], capsys, contains="render.quality:")


@pytest.mark.parametrize("scene", SCENES, ids=[s.name for s in SCENES])
def test_every_shipped_scene_loads_as_a_draft(scene):
    """load(draft=True) (``camsim run --preview``) sets quality: draft and keeps the scene's other render keys."""
    final, draft = config.load(scene), config.load(scene, draft=True)
    assert final.render.quality == "final"
    assert (draft.render.quality, draft.render.spp, draft.render.noise_budget) == ("draft", 4, False)
    assert draft.render.model_dump(exclude={"quality", "spp", "noise_budget"}) == \
        final.render.model_dump(exclude={"quality", "spp", "noise_budget"})
    assert draft.model_dump(exclude={"render"}) == final.model_dump(exclude={"render"})
