"""The JSON Schema describes what the config accepts: the shipped file is the one ``camsim schema`` prints, every
shipped scene names it for editors and passes it, and so does every YAML example in the README (the loader too)."""
from __future__ import annotations

import copy
import json
import re

import jsonschema
import pytest
import yaml

from camsim import config
from conftest import ROOT, small_calibration_config

SCHEMA_FILE = ROOT / "camsim" / "config.schema.json"
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_shipped_schema_is_current():
    assert json.loads(SCHEMA_FILE.read_text()) == config.json_schema(), \
        "regenerate it: camsim schema > camsim/config.schema.json"
    schema = config.json_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema" and schema["$id"] == config.SCHEMA_ID


@pytest.mark.parametrize("scene", SCENES, ids=[s.name for s in SCENES])
def test_shipped_scene_names_the_schema_and_passes_it(validator, scene):
    first = scene.read_text().splitlines()[0]
    m = re.fullmatch(r"# yaml-language-server: \$schema=(\S+)", first)
    assert m and (scene.parent / m.group(1)).resolve() == SCHEMA_FILE.resolve(), first
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(yaml.safe_load(scene.read_text()))]
    assert not errors
    config.load(scene)


def _merge(base: dict, part: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in part.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def test_readme_examples_pass_the_schema_and_the_loader(validator):
    blocks = re.findall(r"```yaml\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert blocks
    for block in blocks:
        data = _merge(small_calibration_config(), yaml.safe_load(block))
        assert not [e.message for e in validator.iter_errors(data)], block
        config.parse(data)


@pytest.mark.parametrize("edits", [
    {"camera": {"distortion": "opencv_sample"}},
    {"camera": {"distortion": {"k1": -0.1, "p2": 0.001}}},
    {"camera": {"chromatic_aberration": {"glass": "F2"}}},
    {"camera": {"chromatic_aberration": {"glass": {"n_d": 1.62, "V_d": 36.4}}}},
    {"camera": {"pixel_pitch_um": [3.75, 4.0]}},
    {"sensor": {"cfa": [["R", "G"], ["W", "B"]]}},
    {"sensor": {"cfa": None, "sensitivities": "mono"}},
    {"render": {"spp": "auto"}},
])
def test_shorthands_pass_both(validator, edits):
    data = _merge(small_calibration_config(), edits)
    assert not [e.message for e in validator.iter_errors(data)]
    config.parse(data)


@pytest.mark.parametrize("edits", [
    {"camera": {"f_number": True}},
    {"camera": {"distortion": "nosuch"}},
    {"camera": {"zoom": 2}},
    {"sensor": {"temperature_c": -300}},
    {"render": {"spp": 0}},
    {"name": "../x"},
])
def test_what_the_schema_refuses_the_loader_refuses(validator, edits):
    data = _merge(small_calibration_config(), edits)
    assert list(validator.iter_errors(data))
    with pytest.raises(config.ConfigError):
        config.parse(data)
