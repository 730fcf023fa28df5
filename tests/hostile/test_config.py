"""Hostile config values: every value a camera cannot have is refused by ``camsim validate`` and ``camsim run`` with
one line naming its own key (file:line, key path, what is allowed), exit status 2, nothing written.

Two fully populated configs (every optional section filled in) are mutated leaf by leaf: every number becomes NaN,
infinity, +-1e308, a boolean and a word; every name becomes a number, an empty string and a path; then a list of
hand-made cases checks the physics, the names that become files and the checks that need the assembled camera."""
from __future__ import annotations

import copy

import pytest
import yaml

from camsim import config as cfgmod
from conftest import refused, small_calibration_config, snapshot, tiny_config, with_overrides, write_config

PYDANTIC_INTERNALS = ("constrained-", "function-after", "function-before", "tagged-union", "Input should",
                      "(and ", "(top level)", "literal[", "tuple[", ".str:", "lax-or-strict", "[type=", "pydantic")


def generated_base() -> dict:
    """The CI calibration scene with every optional camera, sensor, render, motion and flat-field key set."""
    cfg = small_calibration_config()
    cfg["camera"].update({"principal_point_offset_px": [2.5, -1.5], "distortion": {"k1": -0.05, "k2": 0.01,
                          "p1": 0.001, "p2": -0.0005, "k3": 0.0},
                          "chromatic_aberration": {"glass": {"n_d": 1.6, "V_d": 40.0}, "lateral_ca_per_100nm": 0.001},
                          "vignetting_stop": {"radius_mm": 5.0, "distance_mm": 10.0}})
    cfg["sensor"].update({"base_iso": 100, "base_gain_dn_per_e": 0.39, "temperature_c": 30.0,
                          "dark_reference_temperature_c": 25.0, "dark_doubling_k": 7.0, "prnu_pixel_percent": 1.0,
                          "prnu_row_percent": 0.2, "prnu_column_percent": 0.2, "dsnu_pixel_e": 1.0,
                          "dsnu_row_e": 0.5, "dsnu_column_e": 0.5, "row_noise_e": 0.5, "tukey_lambda": 0.1,
                          "hot_pixel_fraction": 0.001, "hot_pixel_dark_factor": 20.0,
                          "shutter": {"type": "rolling", "line_time_s": 1e-5, "curtain_travel_s": 0.003},
                          "auto_exposure": {"mode": "percentile", "target_fraction": 0.8, "percentile": 98.0,
                                            "centre_sigma_fraction": 0.3, "max_exposure_time_s": 0.1}})
    cfg["illumination"]["direction"] = [0.1, 0.0, 1.0]
    cfg["targets"][0].update({"position_m": [0.0, 0.0, 0.0], "rotation_deg": [0.0, 0.0, 0.0],
                              "velocity_m_per_s": [0.0, 0.01, 0.0], "white_reflectance": 0.85,
                              "black_reflectance": 0.04})
    cfg["views"]["generate"].update({"max_roll_deg": 10.0})
    cfg["render"].update({"max_spp": 512, "wavelength_step_nm": 5.0,
                          "spectral_cube": {"bands": 4, "range_nm": [420.0, 680.0], "spp": 16}})
    cfg["motion"] = {"camera": {"linear_velocity_m_per_s": [0.01, 0.0, 0.0],
                                "angular_velocity_deg_per_s": [0.0, 1.0, 0.0]}, "subframes": 2}
    cfg["flat_field"] = {"levels": 20, "linear_fill": 0.9, "saturation_levels": 10, "max_fill": 1.2,
                         "spatial_frames": 4, "spatial_fill": 0.5}
    return cfg


def posed_base() -> dict:
    """Explicit poses, an end pose, and every other target type with all their keys."""
    cfg = tiny_config()
    cfg["illumination"] = {"illuminant": "D50", "illuminance_lux": 300.0, "direction": [0.0, 0.0, 1.0]}
    cfg["targets"] = [
        {"type": "emitter", "size_m": [2.0, 2.0], "position_m": [0.0, 0.0, 1.0], "luminance_cd_m2": 50.0,
         "illuminant": "A"},
        {"type": "edge", "size_m": [0.1, 0.1], "position_m": [0.0, 0.0, 0.9], "edge_angle_deg": 5.0,
         "dark_reflectance": 0.05, "bright_reflectance": 0.8},
        {"type": "colorchecker", "position_m": [0.0, 0.0, 0.95], "patch_mm": 10.0, "gap_mm": 2.0, "border_mm": 3.0,
         "background_reflectance": 0.03}]
    cfg["views"] = {"poses": [{"name": "a", "position_m": [0.0, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0],
                               "up": [0.0, -1.0, 0.0]},
                              {"name": "b", "position_m": [0.01, 0.0, 0.0], "yaw_pitch_roll_deg": [1.0, 2.0, 3.0]}]}
    cfg["motion"] = {"camera": {"end_pose": {"position_m": [0.0, 0.01, 0.0], "yaw_pitch_roll_deg": [0.5, 0.0, 0.0]},
                                "end_time_s": 0.005}}
    return cfg


def leaves(node, path=()):
    """(path, value) of every scalar leaf, lists included element by element."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, path + (i,))
    else:
        yield path, node


def with_value(cfg: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(cfg)
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return out


def field_of(path: tuple) -> str:
    """The key path down to the last mapping key (list indices of a value like position_m[1] dropped)."""
    while path and isinstance(path[-1], int) and path[:-1] and not isinstance(path[-2], int) and \
            path[-2] in NUMBER_LISTS:
        path = path[:-1]
    return cfgmod.format_loc(path)


NUMBER_LISTS = {"resolution", "principal_point_offset_px", "direction", "position_m", "rotation_deg",
                "velocity_m_per_s", "inner_corners", "distance_m", "range_nm", "size_m", "look_at_m", "up",
                "yaw_pitch_roll_deg", "linear_velocity_m_per_s", "angular_velocity_deg_per_s"}
NUMBER_MUTATIONS = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, True, "abc"]
NAME_MUTATIONS = [123, "", "../../etc/passwd"]
SKIP = {("seed",), ("name",)}  # seed: any int in range is a seed (1e308, -1e308 are tested below); name: names


def mutations():
    for base_name, base in (("generated", generated_base()), ("posed", posed_base())):
        for path, value in leaves(base):
            if path in SKIP or isinstance(value, bool) or path[-1] == "type":
                continue
            if isinstance(value, (int, float)):
                for bad in NUMBER_MUTATIONS:
                    yield base_name, base, path, bad
            elif isinstance(value, str):
                for bad in NAME_MUTATIONS:
                    yield base_name, base, path, bad


CASES = list(mutations())


def test_the_mutations_cover_the_config():
    assert len({(b, p) for b, _, p, _ in CASES}) >= 100  # keys mutated
    assert len(CASES) >= 600


@pytest.mark.parametrize("base_name, base, path, bad", CASES,
                         ids=[f"{b}:{cfgmod.format_loc(p)}={v!r}" for b, _, p, v in CASES])
def test_mutated_value_is_refused_naming_its_key(tmp_path, capsys, base_name, base, path, bad):
    cfg_path = write_config(tmp_path / "scene.yaml", with_value(base, path, bad))
    line = refused(["validate", cfg_path], capsys)
    assert "scene.yaml:" in line and f": {field_of(path)}" in line, (path, line)
    assert not any(s in line for s in PYDANTIC_INTERNALS), line


# (edits, expected text) -- each config is the CI calibration scene with the dotted-key edits applied.
PHYSICS = [
    ({"camera.f_number": True}, "camera.f_number: true/false is not allowed here"),
    ({"camera.focus_distance_m": float("inf")}, "camera.focus_distance_m: must be a finite number"),
    ({"camera.focus_distance_m": 0.005}, "camera.focus_distance_m: must be beyond the focal length"),
    ({"camera.pixel_pitch_um": 1e-300}, "camera.pixel_pitch_um: must be >= 0.1"),
    ({"camera.pixel_pitch_um": [7.5, 0]}, "camera.pixel_pitch_um[1]: must be >= 0.1"),
    ({"camera.resolution": [640]}, "camera.resolution: has too few values"),
    ({"camera.resolution": [640, 480, 3]}, "camera.resolution: must have at most 2 entries"),
    ({"camera.resolution": [100000, 480]}, "camera.resolution[0]: must be <= 65535; got 100000"),
    ({"camera.resolution": [640, 8], "output.dng": False}, "camera.resolution[1]: must be >= 16; got 8"),
    ({"camera.principal_point_offset_px": [float("nan"), 0]}, "camera.principal_point_offset_px[0]: must be a finite"),
    ({"camera.principal_point_offset_px": [5000, 0]}, "camera.principal_point_offset_px: must stay within the image"),
    ({"camera.distortion": {"k1": float("nan")}}, "camera.distortion.k1: must be a finite number"),
    ({"camera.distortion": {"p1": 2}}, "camera.distortion.p1: must be <= 1"),
    ({"camera.distortion": {"p1": 0.5}}, "camera.distortion: the distortion cannot be inverted in 6 Newton steps"),
    ({"camera.distortion": {"k1": -3}}, "camera.distortion: the radial distortion folds over inside the image"),
    ({"camera.distortion": "nosuch"}, "camera.distortion: must be a mapping of keys or one of 'wide_machine_vision'"),
    ({"camera.distortion": {"preset": "opencv_sample", "k1": 0.1}}, "give either a preset or coefficients"),
    ({"camera.chromatic_aberration": {"glass": "F3"}}, "camera.chromatic_aberration.glass: must be a mapping"),
    ({"camera.chromatic_aberration": {"glass": {"n_d": 1.5}}}, "give either a glass name or both n_d and V_d"),
    ({"camera.chromatic_aberration": {"lateral_ca_per_100nm": 0.5}}, "lateral_ca_per_100nm: must be <= 0.1"),
    ({"camera.zoom_mm": 50}, "camera.zoom_mm: unknown key (allowed here: resolution"),
    ({"sensor.temperature_c": -300}, "sensor.temperature_c: must be > -273.15"),
    ({"sensor.dark_reference_temperature_c": -274}, "sensor.dark_reference_temperature_c: must be > -273.15"),
    ({"sensor.exposure_time_s": 0}, "sensor.exposure_time_s: must be > 0"),
    ({"sensor.exposure_time_s": "long"}, "sensor.exposure_time_s: must be a number; got 'long'"),
    ({"sensor.iso": 0}, "sensor.iso: must be >= 1"),
    ({"sensor.adc_bits": 20}, "sensor.adc_bits: must be <= 16"),
    ({"sensor.adc_bits": 12.5}, "sensor.adc_bits: must be a whole number"),
    ({"sensor.black_level_dn": 5000}, "sensor.black_level_dn: must be below the white level"),
    ({"sensor.peak_qe": 1.5}, "sensor.peak_qe: must be <= 1; got 1.5"),
    ({"sensor.cfa": "RGBX"}, "sensor.cfa: unknown CFA 'RGBX'"),
    ({"sensor.cfa": [["R", "Q"]]}, "custom CFA letters ['Q']"),
    ({"sensor.cfa": [["R", "G"], ["B"]]}, "equally long rows"),
    ({"sensor.cfa": True}, "sensor.cfa: true/false is not allowed"),
    ({"sensor.sensitivities": "mono"}, "sensor.cfa: the CFA needs channels B, G, R, which sensitivities 'mono'"),
    ({"sensor.sensitivities": "Canon"}, "sensor.sensitivities: unknown sensitivities 'Canon'"),
    ({"sensor.sensitivities": "missing.csv"}, "sensor.sensitivities: sensitivity file 'missing.csv' not found"),
    ({"sensor.preset": "../../x"}, "sensor.preset: unknown preset '../../x'; allowed: imx157_full_frame"),
    ({"sensor.preset": "/etc/passwd"}, "sensor.preset: unknown preset"),
    ({"sensor.shutter": {"type": "rolling"}}, "sensor.shutter.type: a rolling shutter needs exactly one of"),
    ({"sensor.shutter": {"type": "global", "line_time_s": 1e-5}}, "sensor.shutter.line_time_s: applies to a rolling"),
    ({"sensor.read_noise_distribution": "cauchy"}, "sensor.read_noise_distribution: must be one of 'gaussian'"),
    ({"illumination.illuminant": "D66"}, "illumination.illuminant: unknown illuminant 'D66'"),
    ({"illumination.direction": [0, 0, 0]}, "illumination.direction: must not be the zero vector"),
    ({"illumination.illuminance_lux": -1}, "illumination.illuminance_lux: must be >= 0"),
    ({"targets": []}, "targets: needs at least one target (or a scene: block to render)"),
    ({"targets": [{"type": "sphere"}]}, "targets[0]: type must be one of checkerboard, emitter, colorchecker, edge"),
    ({"targets": [{"square_mm": 25}]}, "targets[0]: needs a type"),
    ({"targets": [{"type": "checkerboard", "square_mm": -25}]}, "targets[0].square_mm: must be > 0; got -25"),
    ({"targets": [{"type": "checkerboard", "inner_corners": [1, 6]}]}, "targets[0].inner_corners[0]: must be >= 2"),
    ({"targets": [{"type": "checkerboard", "bogus": 1}]}, "targets[0].bogus: unknown key (allowed here:"),
    ({"targets": [{"type": "emitter"}]}, "views.generate: aims at the first checkerboard target; none is"),
    ({"targets": "checkerboard"}, "targets: must be a list"),
    ({"views": {}}, "views: give exactly one of views.poses or views.generate"),
    ({"views": {"poses": []}}, "views.poses: is empty"),
    ({"views.generate.count": 0}, "views.generate.count: must be >= 1"),
    ({"views.generate.count": 10000}, "views.generate.count: must be <= 500"),
    ({"views.generate.distance_m": [0.6, 0.35]}, "views.generate.distance_m: must be [min, max]"),
    ({"views.generate.distance_m": [0.01, 0.02]}, "views.generate: could only generate 0 of 20 views"),
    ({"camera.focal_length_mm": 200, "camera.focus_distance_m": 2.0},
     "views.generate: could only generate 0 of 20 views that keep the target in the image; widen distance_m or "
     "reduce max_tilt_deg (facing the camera at 0.6 m the board's squares span"),
    ({"render.spp": 0}, "render.spp: must be >= 1; got 0"),
    ({"render.spp": 1024, "render.sampler": "multijitter"}, "render.spp: 1024 gives 512 per pass (noise_budget: "
     "two passes of spp/2), but the multijitter sampler uses a x b, a = floor(sqrt(n)), b = ceil(n / a) per pass "
     "(Mitsuba would round 512 up to 528)"),
    ({"render.spp": 2, "render.sampler": "ldsampler"}, "render.spp: 2 gives 1 per pass (noise_budget: two passes of "
     "spp/2), but the ldsampler sampler uses a power of 4 per pass"),
    ({"render.sampler": "stratified"}, "render.sampler: the stratified sampler correlates its dimensions and biases "
     "this render (0.7 % rms on the pixels of a defocused checkerboard's edges at 16 spp); use auto (the default), "
     "independent, or multijitter with at least 16 samples per pass"),
    ({"render.sampler": "stratified", "scene": {"builtin": "cornell_box"}}, "render.sampler: the stratified sampler "
     "correlates its dimensions and biases this render (-6 % at 4 spp"),
    ({"render.spp": 33}, "render.spp: must be even with noise_budget on"),
    ({"render.spp": 16, "render.sampler": "ldsampler"}, "render.sampler: the ldsampler sampler shares one scramble "
     "between its dimensions"),
    ({"render.spp": 10, "render.sampler": "multijitter"}, "the multijitter sampler uses a x b"),
    ({"render.spp": "lots"}, "render.spp: must be a whole number or one of 'auto'; got 'lots'"),
    ({"render.spp": 1e6}, "render.spp: must be <= 65536; got 1000000.0"),
    ({"render.wavelength_step_nm": 1e-9}, "render.wavelength_step_nm: must be >= 0.1"),
    ({"render.spectral_cube": {"range_nm": [700, 400]}}, "render.spectral_cube.range_nm: must be [low, high]"),
    ({"render.spectral_cube": {"spp": 10}, "render.sampler": "multijitter"},
     "render.spectral_cube.spp: 10: the multijitter sampler uses a x b"),
    ({"render.variant": "scalar_rgb"}, "render.variant: must be one of 'auto', 'llvm_ad_spectral'"),
    ({"output.dng": "maybe"}, "output.dng: must be true or false"),
    ({"pipeline.demosaic": "magic"}, "pipeline.demosaic: unknown demosaic method 'magic'"),
    ({"pipeline.steps": [{"step": "sharpen"}]}, "pipeline.steps[0].step: unknown step 'sharpen'"),
    ({"pipeline.steps": [{"step": "demosaic", "method": "magic"}]}, "pipeline.steps[0].method: demosaic method"),
    ({"pipeline.steps": [{"step": "demosaic", "strength": 2}]}, "pipeline.steps[0].strength: unknown parameter"),
    ({"pipeline.steps": [{"step": "black_level"}, {"step": "srgb_png"}]}, "pipeline.steps: needs a demosaic step"),
    ({"pipeline.steps": [{"step": "white_balance", "method": "chart"}, {"step": "demosaic"}]},
     "pipeline.steps[0].method: chart needs pipeline.chart_correction"),
    ({"pipeline.chart_correction": "nope.json"}, "pipeline.chart_correction: chart correction 'nope.json' not found"),
    ({"sensor.cfa": "XTRANS", "pipeline.demosaic": "menon2007"}, "pipeline.demosaic: menon2007 works on Bayer tiles"),
    ({"motion.subframes": 0}, "motion.subframes: must be >= 1"),
    ({"motion.camera.end_time_s": 0.1}, "motion.camera.end_time_s: needs end_pose"),
    ({"calibration.detector": "magic"}, "calibration.detector: must be one of 'sb' or 'classic'"),
    ({"flat_field.max_fill": 0.5}, "flat_field.max_fill: must be > 1"),
    ({"seed": -1}, "seed: must be >= 0; got -1"),
    ({"seed": 2 ** 70}, "seed: must be <= 9223372036854775807"),
    ({"seed": 1.5}, "seed: must be a whole number"),
    ({"name": "../x"}, "name: '../x' is not a usable name"),
    ({"name": "/abs/run"}, "name: '/abs/run' is not a usable name"),
    ({"name": "a\nb"}, "name: 'a\\nb' is not a usable name"),
    ({"name": False}, "name: true/false is not allowed here"),
    ({"name": ".hidden"}, "name: '.hidden' is not a usable name"),
    ({"study": [1, 2]}, "study: must be a mapping of keys"),
    # Free-form parts the schema does not type: every number of the document is finite (config.non_finite).
    ({"study": {"f_numbers": [2.8, float("nan")]}}, "study.f_numbers[1]: must be a finite number (not .nan or .inf); "
                                                     "got nan"),
    ({"scene": {"mitsuba_dict": {"type": "scene", "s": {"type": "sphere", "radius": float("inf")}}}},
     "scene.mitsuba_dict.s.radius: must be a finite number (not .nan or .inf); got inf"),
    ({"rig": {"cameras": [{"name": "a"}, {"name": "b", "camera": {"f_number": float("-inf")}}]}},
     "rig.cameras[1].camera.f_number: must be a finite number (not .nan or .inf); got -inf"),
    ({"pipeline.steps": [{"step": "black_level"}, {"step": "white_balance", "method": "as_shot"},
                         {"step": "highlights", "saturation_dn": float("nan")}, {"step": "demosaic"}]},
     "pipeline.steps[2].saturation_dn: must be a finite number"),
    # A scene unit from a micrometre to a kilometre (camsim's metres become 1 / unit_m float32 scene units).
    ({"scene": {"builtin": "cornell_box", "unit_m": 1e-30}}, "scene.unit_m: must be >= 1e-06; got 1e-30"),
    ({"scene": {"builtin": "cornell_box", "unit_m": 0}}, "scene.unit_m: must be >= 1e-06; got 0"),
    ({"scene": {"builtin": "cornell_box", "unit_m": 1e4}}, "scene.unit_m: must be <= 1000; got 10000"),
]

POSES = {"position_m": [0.0, 0.0, -0.6], "look_at_m": [0.1, 0.06, 0.0]}
NAMES = [
    ([{**POSES, "name": "same"}, {**POSES, "name": "same"}], "views.poses[1].name: 'same' is already the name of"),
    ([{**POSES, "name": "Same"}, {**POSES, "name": "same"}], "(case-insensitively: they name files)"),
    ([{**POSES, "name": "view_001"}, {**POSES}], "views.poses[1].name: 'view_001' is already the name"),
    ([{**POSES, "name": "../../x"}], "views.poses[0].name: '../../x' is not a usable name"),
    ([{**POSES, "name": "/tmp/x"}], "views.poses[0].name: '/tmp/x' is not a usable name"),
    ([{**POSES, "name": "a/b"}], "views.poses[0].name: 'a/b' is not a usable name"),
    ([{**POSES, "name": "a\x1bb"}], "views.poses[0].name: 'a\\x1bb' is not a usable name"),
    ([{**POSES, "name": "x" * 65}], "is not a usable name"),
    ([{**POSES, "name": "v_spectral"}], "views.poses[0].name: must not end in '_spectral'"),
    ([{**POSES, "name": 7}], "views.poses[0].name: must be text"),
    ([{"position_m": [0, 0, 0.5], "look_at_m": [0, 0, 1]}], "views.poses[0]: target 0 (checkerboard) is behind"),
    ([{"position_m": [0, 0, -0.5]}], "views.poses[0]: give exactly one of look_at_m or yaw_pitch_roll_deg"),
    ([{"position_m": [0, 0, -0.5], "look_at_m": [0, 0, -0.5]}], "views.poses[0].look_at_m: equals position_m"),
    ([{"position_m": [0, 0, -0.5], "look_at_m": [0, 0, 0], "up": [0, 0, 1]}], "views.poses[0].up: must not be zero"),
    ([{"position_m": [0, 0, -0.5], "look_at_m": [0, 0, 0], "up": [0, 0, 0]}], "views.poses[0].up: must not be zero"),
    ([{"position_m": [float("nan"), 0, -0.5], "look_at_m": [0, 0, 0]}], "views.poses[0].position_m[0]: must be a"),
    ([{**POSES, "name": f"v{i}", "position_m": [0.1, 0.06, 0.6], "look_at_m": [0.1, 0.06, 1.0]} for i in range(3)],
     "views.poses[0]: target 0 (checkerboard) is behind the camera"),
]


def _edited(edits: dict) -> dict:
    return with_overrides(small_calibration_config(), edits)


@pytest.mark.parametrize("edits, expected", PHYSICS, ids=[m[:60] for _, m in PHYSICS])
def test_impossible_camera_is_refused(tmp_path, capsys, edits, expected):
    path = write_config(tmp_path / "scene.yaml", _edited(edits))
    line = refused(["validate", path], capsys, expected)
    assert not any(s in line for s in PYDANTIC_INTERNALS), line


@pytest.mark.parametrize("poses, expected", NAMES, ids=[m[:50] for _, m in NAMES])
def test_view_names_and_poses(tmp_path, capsys, monkeypatch, poses, expected):
    monkeypatch.chdir(tmp_path)
    cfg = {**small_calibration_config(), "views": {"poses": poses}}
    path = write_config(tmp_path / "scene.yaml", cfg)
    before = snapshot(tmp_path)
    refused(["run", path, "--out", tmp_path / "out"], capsys, expected)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("edits, key", [
    ({"camera.distortion": {"k1": float("nan")}}, "camera.distortion.k1"),
    ({"camera.principal_point_offset_px": [float("nan"), 0.0]}, "camera.principal_point_offset_px[0]"),
    ({"camera.focus_distance_m": float("inf")}, "camera.focus_distance_m"),
    ({"camera.pixel_pitch_um": 1e-300}, "camera.pixel_pitch_um"),
    ({"camera.focal_length_mm": float("nan")}, "camera.focal_length_mm"),
    ({"sensor.exposure_time_s": float("nan")}, "sensor.exposure_time_s"),
])
def test_the_wrong_key_is_not_blamed(tmp_path, capsys, edits, key):
    """These once all read 'views.generate: could only generate 0 of 6 views'."""
    line = refused(["validate", write_config(tmp_path / "scene.yaml", _edited(edits))], capsys)
    assert f": {key}: " in line and "views.generate" not in line, line


def test_every_error_is_one_line_with_its_line_number(tmp_path, capsys):
    from camsim.cli import main

    cfg = _edited({"camera.f_number": -1, "sensor.iso": 0, "render.spp": "x"})
    path = write_config(tmp_path / "scene.yaml", cfg)
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3, lines
    text = path.read_text().splitlines()
    for line, key in zip(lines, ("camera.f_number", "sensor.iso", "render.spp")):
        number = int(line.removeprefix(f"camsim: error: {path}:").split(":")[0])
        assert line.startswith(f"camsim: error: {path}:") and f": {key}: " in line, line
        assert text[number - 1].strip().startswith(key.split(".")[-1]), (line, text[number - 1])


def test_memory_limit_names_the_estimate(tmp_path, capsys):
    """A run that cannot fit is refused with its estimate before anything is rendered (limits.memory_needed)."""
    from camsim import limits

    cfg = _edited({"camera.resolution": [60000, 60000], "output.dng": False})
    need = limits.memory_needed(cfgmod.parse(_edited({"camera.resolution": [60000, 60000]})), 3)
    assert need > limits.available_memory()  # 3.6 GP x 232 B: about 780 GiB
    line = refused(["validate", write_config(tmp_path / "scene.yaml", cfg)], capsys,
                   "camera.resolution: a 60000 x 60000 px run (3 film bands) needs about")
    assert "GiB of memory; this machine has" in line


def test_files_named_in_the_config_resolve_next_to_it(tmp_path, capsys, monkeypatch):
    """A sensitivity CSV and a chart correction are found relative to the config's folder (not the current one),
    and a malformed one is one line."""
    from camsim.cli import main

    folder = tmp_path / "cfg"
    folder.mkdir()
    (folder / "qe.csv").write_text("wavelength_nm,R,G,B\n400,0.1,0.2,0.5\n550,0.2,0.9,0.2\n700,0.8,0.1,0.0\n")
    monkeypatch.chdir(tmp_path)
    path = write_config(folder / "scene.yaml", _edited({"sensor.sensitivities": "qe.csv"}))
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err
    (folder / "qe.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    refused(["validate", path], capsys, "sensor.sensitivities: ")
    (folder / "qe.csv").write_text("wavelength_nm,R,G,B\n400,0.1,nan,0.5\n550,0.2,0.9,0.2\n")
    refused(["validate", path], capsys, "values must be finite, non-negative")
    (folder / "chart.json").write_text('{"wb_gains": [1, 1, "x"], "ccm": [], "root_polynomial": []}')
    path = write_config(folder / "scene.yaml", _edited({"pipeline.chart_correction": "chart.json"}))
    refused(["validate", path], capsys, "pipeline.chart_correction: ")


def test_validate_knows_what_run_knows(tmp_path, capsys):
    """Configs that run rejects (the sensor, the pipeline, the board in view) are rejected by validate, with the
    same line, before anything is rendered."""
    from camsim.cli import main

    cases = [
        ({"sensor.sensitivities": "mono"}, "sensor.cfa: the CFA needs channels"),
        ({"sensor.sensitivities": "mono", "sensor.cfa": None,
          "pipeline.steps": [{"step": "black_level"}, {"step": "white_balance"}, {"step": "demosaic"}]},
         "pipeline.steps[1].step: white_balance needs a colour sensor"),
        ({"views": {"poses": [{"position_m": [0.1, 0.06, 0.6], "look_at_m": [0.1, 0.06, 2.0]}]}},
         "is behind the camera"),
    ]
    for edits, expected in cases:
        cfg = _edited(edits)
        path = write_config(tmp_path / "scene.yaml", cfg)
        a = refused(["validate", path], capsys, expected)
        b = refused(["run", path, "--out", tmp_path / "out"], capsys, expected)
        assert a == b and not (tmp_path / "out").exists()
    # the board seen from behind in every view (its printed face looks to -z): calibration could not run
    back = [{"name": f"v{i}", "position_m": [0.1 + 0.01 * i, 0.06, 0.5], "look_at_m": [0.1, 0.06, 0.0]}
            for i in range(4)]
    cfg = {**small_calibration_config(), "views": {"poses": back}}
    path = write_config(tmp_path / "scene.yaml", cfg)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "sees the board from behind" in err and "calibration needs the whole board in at least 3 views" in err


def test_exposure_that_clips_is_a_warning_and_the_shipped_scenes_have_none(tmp_path, capsys):
    from camsim.cli import main
    from conftest import ROOT

    path = write_config(tmp_path / "scene.yaml", _edited({"sensor.exposure_time_s": 1.0}))
    assert main(["validate", str(path)]) == 0
    err = capsys.readouterr().err
    assert "camsim: warning: " in err and "sensor.exposure_time_s: the brightest target (targets[0])" in err
    assert "% of the full well (10000 e-): it clips" in err
    for scene in sorted((ROOT / "scenes").glob("*.yaml")):
        assert main(["validate", str(scene)]) == 0
        assert "warning" not in capsys.readouterr().err, scene


def test_seed_option_is_checked(tmp_path, capsys):
    path = write_config(tmp_path / "scene.yaml", tiny_config())
    refused(["run", path, "--out", tmp_path / "o", "--seed", "-1"], capsys, "--seed must be an integer in [0, 2^63")
    refused(["run", path, "--out", tmp_path / "o", "--seed", "abc"], capsys, "argument --seed: invalid int value")
    assert not (tmp_path / "o").exists()


def test_config_copy_keeps_the_yaml(tmp_path):
    """The mutation helpers write what they mean (a guard for the generated cases above)."""
    cfg = with_value(generated_base(), ("camera", "distortion", "k1"), 0.0)
    assert yaml.safe_load(yaml.safe_dump(cfg))["camera"]["distortion"]["k1"] == 0.0
    assert cfgmod.parse(generated_base()).render.spectral_cube.bands == 4
    assert cfgmod.parse(posed_base()).views.poses[1].name == "b"
