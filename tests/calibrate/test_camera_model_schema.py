"""camera.json has a JSON Schema of its own (calibrate/camera.schema.json, shipped in the wheel): the files camsim
writes pass it (a run's truth and estimate, an estimate from corners, a truth with every optional lens key), the
schema names exactly the keys the reader takes, and broken files (a key missing, a wrong shape, a wrong type) fail."""
from __future__ import annotations

import copy
import json
import tomllib

import numpy as np
import pytest

jsonschema = pytest.importorskip("jsonschema")

from camsim.calibrate import camera_model  # noqa: E402
from camsim.calibrate.camera_model import CameraModel  # noqa: E402
from camsim.calibrate.pipeline import calibrate_detections  # noqa: E402
from camsim.optics.thin_lens import ThinLensCamera  # noqa: E402
from conftest import ROOT, small_calibration_config  # noqa: E402
from calibration_support import PATTERN, SIZE, SQUARE_M, model_with_everything, synthetic_views  # noqa: E402


@pytest.fixture(scope="module")
def schema() -> dict:
    return camera_model.json_schema()


@pytest.fixture(scope="module")
def validator(schema):
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def errors(validator, data) -> list[str]:
    return [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(data)]


def test_schema_is_shipped_with_the_package(schema):
    assert camera_model.SCHEMA_PATH == ROOT / "calibrate" / "camera.schema.json"
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"] == camera_model.SCHEMA_ID
    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "camera.schema.json" in package_data["camsim.calibrate"]


def test_schema_names_the_keys_the_reader_takes(schema):
    assert set(schema["properties"]) == {*camera_model._REQUIRED, "views", *camera_model._OPTIONAL}
    assert schema["required"] == list(camera_model._REQUIRED)
    assert schema["additionalProperties"] is False
    for name, prop in schema["properties"].items():
        assert prop.get("description"), name


def test_schema_covers_every_key_the_lens_writes(schema):
    """The optics' records (lens, field of view, depth of field) with every optional key set: the schema lists
    each key, and requires exactly those written without options."""
    props = schema["properties"]
    plain = ThinLensCamera(0.008, 4.0, 0.6, (3.75e-6, 3.75e-6), (1280, 960))
    full = ThinLensCamera(0.008, 4.0, 0.6, (3.75e-6, 3.75e-6), (1280, 960), glass=(1.62, 36.4),
                          lateral_ca_per_100nm=0.002, vignetting_stop_m=(0.0025, 0.008))
    from camsim import lenses
    from camsim.optics.real_lens import RealLensCamera

    real = RealLensCamera.for_camera(plain, lenses.read("dgauss_50mm")).lens_record()
    assert set(props["lens"]["properties"]) == set(full.lens_record()) | {"real_lens", "lensfun"}
    assert set(props["lens"]["required"]) == set(plain.lens_record()) == set(real) - {"real_lens"}
    assert set(props["lens"]["properties"]["real_lens"]["properties"]) == set(real["real_lens"])
    assert set(props["lens"]["properties"]["real_lens"]["properties"]["fit"]["properties"]) == \
        set(real["real_lens"]["fit"])
    lensfunpy = pytest.importorskip("lensfunpy")
    from camsim.optics.lensfun import LensfunCamera

    assert lensfunpy
    lf = LensfunCamera.for_camera(ThinLensCamera(0.05, 4.0, 2.0, (30e-6, 30e-6), (1200, 800)),
                                  "Canon EF 50mm f/1.8 MkII").lens_record()
    assert set(props["lens"]["properties"]["lensfun"]["properties"]) == set(lf["lensfun"]) == \
        set(props["lens"]["properties"]["lensfun"]["required"])
    assert set(lf) - {"lensfun"} == set(plain.lens_record())
    assert set(props["lens"]["properties"]["vignetting_stop"]["properties"]) == set(
        full.lens_record()["vignetting_stop"])
    assert set(props["fov_deg"]["required"]) == set(props["fov_deg"]["properties"]) == set(plain.fov_deg())
    dof = plain.depth_of_field(7.5e-6)
    assert set(props["depth_of_field"]["required"]) == set(props["depth_of_field"]["properties"]) == set(dof)


def test_a_runs_truth_and_estimate_pass(validator, small_run):
    for rel in ("truth/camera.json", "calibration/camera.json"):
        data = json.loads((small_run / "out" / rel).read_text())
        assert not errors(validator, data), rel
        CameraModel.from_dict(data)
    truth = json.loads((small_run / "out" / "truth" / "camera.json").read_text())
    assert {"lens", "pixel_pitch_um", "fov_deg", "depth_of_field", "board"} <= set(truth)


def test_a_truth_with_every_lens_option_passes(validator, tmp_path):
    """Assembled without rendering: glass, lateral CA, a vignetting stop, a pinhole, focus beyond the hyperfocal
    distance (far limit infinite: null in the file)."""
    from camsim import assemble
    from camsim import config as cfgmod

    raw = small_calibration_config(**{"camera.chromatic_aberration": {"glass": {"n_d": 1.62, "V_d": 36.4},
                                                                      "lateral_ca_per_100nm": 0.002},
                                      "camera.vignetting_stop": {"radius_mm": 6.0, "distance_mm": 4.0},
                                      "camera.pinhole": True, "camera.focus_distance_m": 5.0})
    truth = assemble.assemble(cfgmod.parse(raw)).truth
    truth.write_json(tmp_path / "camera.json")
    data = json.loads((tmp_path / "camera.json").read_text())
    assert data["depth_of_field"]["far_m"] is None and data["lens"]["pinhole"] is True
    assert {"glass", "lateral_ca_per_100nm", "vignetting_stop"} <= set(data["lens"])
    assert not errors(validator, data)
    glass_name = copy.deepcopy(data)
    glass_name["lens"]["glass"] = "F2"
    assert not errors(validator, glass_name)


def test_an_estimate_from_corners_passes(validator, tmp_path):
    truth, corners = synthetic_views(6)
    calibrate_detections(corners, SIZE, PATTERN, SQUARE_M * 1e3, names=[v.name for v in truth.views],
                         out_dir=tmp_path)
    data = json.loads((tmp_path / "camera.json").read_text())
    assert set(data) == {"image_size", "K", "dist", "views", "board"} and len(data["views"]) == 6
    assert not errors(validator, data)
    minimal = {k: data[k] for k in ("image_size", "K", "dist")}   # what the reader needs
    assert not errors(validator, minimal)
    CameraModel.from_dict(minimal)


def _valid() -> dict:
    d = model_with_everything().to_dict()
    d["board"] = {"inner_corners": [9, 6], "square_mm": 25.0}
    return d


def _set(path, value):
    def change(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return change


def _drop(path):
    def change(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return change


# (change, does CameraModel.from_dict refuse it too)
BROKEN = {
    "missing K": (_drop(["K"]), True),
    "missing dist": (_drop(["dist"]), True),
    "missing view t": (_drop(["views", 0, "t"]), True),
    "missing lens f_number": (_drop(["lens", "f_number"]), False),
    "missing board square_mm": (_drop(["board", "square_mm"]), False),
    "dist of 4": (_set(["dist"], [0.1, 0.0, 0.0, 0.0]), True),
    "dist of 6": (_set(["dist"], [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]), True),
    "K 3x4": (_set(["K"], [[1000.0, 0, 640, 0], [0, 1000.0, 480, 0], [0, 0, 1, 0]]), True),
    "K 2x3": (_set(["K"], [[1000.0, 0, 640], [0, 1000.0, 480]]), True),
    "K with skew": (_set(["K"], [[1000.0, 1.0, 640], [0, 1000.0, 480], [0, 0, 1]]), True),
    "K with fx 0": (_set(["K"], [[0.0, 0, 640], [0, 1000.0, 480], [0, 0, 1]]), True),
    "R 2x3": (_set(["views", 0, "R"], [[1.0, 0, 0], [0, 1.0, 0]]), True),
    "t of 2": (_set(["views", 0, "t"], [0.0, 0.5]), True),
    "image_size of 3": (_set(["image_size"], [1280, 960, 3]), True),
    "pixel_pitch_um of 1": (_set(["pixel_pitch_um"], [3.45]), False),
    "image_size as text": (_set(["image_size"], ["1280", "960"]), True),
    "image_size fractional": (_set(["image_size"], [1280.5, 960]), True),
    "K entry null": (_set(["K", 0, 0], None), True),
    "dist entry true": (_set(["dist", 0], True), True),
    "view name a number": (_set(["views", 0, "name"], 5), True),
    "views an object": (_set(["views"], {"name": "a"}), True),
    "pinhole as text": (_set(["lens", "pinhole"], "no"), False),
    "focal length as text": (_set(["lens", "focal_length_mm"], "8"), False),
    "fov as list": (_set(["fov_deg"], [60.0, 45.0, 70.0]), False),
    "inner_corners fractional": (_set(["board", "inner_corners"], [9.5, 6]), False),
    "unknown top-level key": (_set(["focal_length"], 8.0), True),
    "$schema key": (_set(["$schema"], "urn:camsim:camera-schema:0.1"), True),
    "unknown lens key": (_set(["lens", "focal_length"], 8.0), False),
    "unknown view key": (_set(["views", 0, "rvec"], [0.0, 0.0, 0.0]), False),
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_broken_files_fail(validator, name):
    change, reader_refuses = BROKEN[name]
    data = _valid()
    data["fov_deg"] = {"horizontal": 60.0, "vertical": 47.0, "diagonal": 71.0}
    data["depth_of_field"] = {"circle_of_confusion_um": 7.5, "hyperfocal_m": 2.1, "near_m": 0.47, "far_m": 0.83,
                              "total_m": 0.36}
    assert not errors(validator, data)
    CameraModel.from_dict(copy.deepcopy(data))
    change(data)
    assert errors(validator, data), name
    if reader_refuses:
        with pytest.raises(ValueError):
            CameraModel.from_dict(data)


def test_schema_checks_what_a_file_holds_not_python_objects(validator):
    """A model's dict passes after a JSON round trip, the form a reader of the file sees."""
    d = json.loads(camera_model.json_text(model_with_everything().to_dict()))
    assert not errors(validator, d)
    assert np.asarray(d["K"]).shape == (3, 3)
