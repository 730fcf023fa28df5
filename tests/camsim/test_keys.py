"""The render cache's keys are the truth of what was rendered (camsim.keys), checked as properties:

* every leaf of a config (each number, flag, choice and list entry of the resolved config of several base configs
  that switch on distortion, chromatic aberration, a stop, a spectral cube, motion, a rolling shutter, auto
  exposure, generated views, a user scene with a lux meter and a sensitivity file) is changed in turn, and the keys
  of every render a run asks for (films, truth maps, cubes, the meter) are compared with the base's: a leaf that
  can change a render must change a key, and a sensor or pipeline setting must change none. The list of
  render-free settings below is this test's own; a new config key is therefore taken to change the render until
  it is listed here.
* the band curves enter by their values (a curve changed with the same band count changes the key), files by
  their bytes (one byte changed in place, the size kept, changes the key).

The renders themselves are replaced by constant films here (the keys are made before a render), so the whole
property runs without drawing a sample.
"""
from __future__ import annotations

import copy
import re
import typing

import numpy as np
import pytest
import yaml
from pydantic import BaseModel

from conftest import tiny_config, write_config

# Settings that no render depends on: the sensor after the charge is collected (gain, noise, ADC, the CFA's
# layout), the pipeline, outputs, calibration, the flat-field procedure, reporting (circle of confusion),
# diffraction (applied to the film after the render), a view's name, and the variant 'auto' (on this machine the
# same variant as llvm_ad_spectral), the sensor's architecture (a 3-chip or stacked sensor records the same
# channel integrals as a CFA one; only the mosaic differs). Regular expressions over dotted key paths.
RENDER_FREE = [
    r"name", r"sensor\.(cfa|iso|base_iso|base_gain_dn_per_e|full_well_e|read_noise_e|dark_current_e_per_s|adc_bits"
    r"|black_level_dn|shot_noise|read_noise|dark_noise|temperature_c|dark_reference_temperature_c|dark_doubling_k"
    r"|prnu_\w+|dsnu_\w+|row_noise_e|read_noise_distribution|tukey_lambda|hot_pixel_\w+|architecture)",
    r"pipeline\..*", r"output\..*", r"calibration\..*", r"flat_field\..*",
    r"camera\.(circle_of_confusion_um|diffraction)", r"views\.poses\.\d+\.name", r"render\.variant",
]
# Free only while nothing moves: the film is then the same for every exposure time and shutter.
STATIC_FREE = [r"sensor\.exposure_time_s", r"sensor\.shutter\..*", r"motion\.subframes", r"motion\.camera\.end_time_s"]
# Changes that keep the physics of every base: pose 0 of each looks along the z axis from a point on it, so its
# look-at point moved along z, or its up vector scaled or tilted toward z, is the same pose; max_spp is a bound
# of spp: auto, as is min_spp, and every base gives spp as a number.
SAME_PHYSICS = [r"views\.poses\.0\.(look_at_m\.2|up\.[12])", r"views\.poses\.\d+\.up\.1",
                r"render\.(max|min|corner_max)_spp"]
# Values a generic change cannot produce (free text, or a choice the default resolves to): the other value to try.
ALTERNATES = {"sensor.cfa": "BGGR", "sensor.sensitivities": "Sigma SDMerill (NPL)", "illumination.illuminant": "A",
              "targets.0.illuminant": "A", "targets.1.illuminant": "A", "name": "other",
              "views.poses.0.name": "other", "views.poses.1.name": "other", "pipeline.demosaic": "bilinear",
              "output.datetime_original": "2001:02:03 04:05:06",
              # auto renders the bases' passes of 1 with the independent sampler: the other choice is multijitter
              "render.sampler": "multijitter", "render.quality": "draft"}
# Leaves no change of their own can make valid: a target's type (the other types need other keys), a fisheye
# coefficient of a Brown-Conrady lens, the scene's file (another scene is another base) and camera_from_scene (it
# has no sensor), a rolling shutter's type (the others refuse its line time), calibration (the bases have no
# board in every view), a moving camera in a scene whose unit is not the metre (refused).
UNCHANGEABLE = [r"targets\.\d+\.type", r"camera\.distortion\.k4", r"scene\.(file|camera_from_scene)",
                r"sensor\.shutter\.type", r"calibration\.enabled", r"motion\.camera\.linear_velocity_m_per_s\.\d"]


def _base_configs(tmp_path):
    """name -> (config document, patterns of the settings it leaves without effect, patterns of render-free
    settings that change a render in it)."""
    rich = tiny_config(**{
        "render.spp": 2, "illumination.illuminance_lux": 300.0,
        "camera.distortion": {"k1": -0.1, "k2": 0.02, "p1": 0.001, "p2": -0.001, "k3": 0.0},
        "camera.chromatic_aberration": {"glass": {"n_d": 1.5168, "V_d": 64.17}, "lateral_ca_per_100nm": 0.002},
        "camera.vignetting_stop": {"radius_mm": 6.0, "distance_mm": 10.0},
        "render.spectral_cube": {"bands": 4, "range_nm": [420.0, 700.0], "spp": 1},
        "render.integrator": {"type": "path", "max_depth": 3, "rr_depth": 2},
        "targets": [{"type": "emitter", "size_m": [2.0, 2.0], "position_m": [0.0, 0.0, 1.2], "luminance_cd_m2": 50},
                    {"type": "checkerboard", "inner_corners": [4, 3], "square_mm": 40, "margin_squares": 1,
                     "position_m": [-0.1, -0.08, 1.0]}]})
    rich["views"]["poses"].append({"name": "w", "position_m": [0.02, 0.01, 0.0], "look_at_m": [0.0, 0.0, 1.0]})
    moving = tiny_config(**{
        "render.spp": 2, "sensor.shutter": {"type": "rolling", "line_time_s": 2e-5},
        "sensor.auto_exposure": {"mode": "mean", "target_fraction": 0.4},
        "motion.camera.linear_velocity_m_per_s": [0.01, 0.0, 0.0],
        "motion.camera.angular_velocity_deg_per_s": [0.0, 1.0, 0.0], "motion.subframes": 2,
        "targets": [{"type": "emitter", "size_m": [0.5, 0.5], "position_m": [0.0, 0.0, 1.0],
                     "velocity_m_per_s": [0.0, 0.02, 0.0]}]})
    generate = tiny_config(**{"render.spp": 2, "illumination.illuminance_lux": 300.0, "camera.resolution": [64, 48],
                              "camera.pixel_pitch_um": 20.0,
                              "targets": [{"type": "checkerboard", "inner_corners": [4, 3], "square_mm": 40,
                                           "margin_squares": 1}]})
    del generate["views"]["poses"]
    generate["views"]["generate"] = {"count": 2, "distance_m": [2.0, 2.5], "max_tilt_deg": 20, "margin_px": 2}
    scene = tmp_path / "scene"
    scene.mkdir()
    (scene / "room.xml").write_text(ROOM_XML)
    csv = tmp_path / "qe.csv"
    csv.write_text(_sensitivity_csv())
    user = tiny_config(**{"render.spp": 2, "sensor.sensitivities": str(csv), "targets": [],
                          "scene": {"file": str(scene / "room.xml"), "unit_m": 0.5,
                                    "emitters": {"meter": {"position_m": [0.0, -0.5, 0.0], "normal": [0.0, 1.0, 0.0],
                                                           "illuminance_lux": 200.0}}},
                          "views": {"poses": [{"name": "v", "position_m": [0.0, 0.0, 0.8],
                                               "look_at_m": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]}]}})
    # Per base, the settings it leaves without effect: the direct integrator (integrator auto with camsim's
    # targets alone) has no depths; a rolling shutter no curtain; mean metering no percentile or centre weight;
    # camsim's light at 0 lux (off) no spectrum or direction; the generated views' acceptance margin and
    # coverage grid, changed this little, draw the same views.
    # And the render-free settings that do change a render there: auto exposure meters the diffracted film
    # against the full well, through the CFA or without one, and when something moves the exposure time it
    # picks changes the film.
    direct = [r"render\.integrator\.(type|max_depth|rr_depth)"]
    dark = [r"illumination\.(illuminant|direction\.\d)"]
    metering = [r"camera\.diffraction", r"sensor\.(full_well_e|architecture)"]
    return {"rich": (rich, STATIC_FREE, []),
            "moving": (moving, direct + dark + [r"motion\.camera\.end_time_s", r"sensor\.shutter\.curtain_travel_s",
                                         r"sensor\.auto_exposure\.(percentile|centre_sigma_fraction)"], metering),
            "generate": (generate, STATIC_FREE + direct + [r"views\.generate\.(margin_px|coverage_grid\.\d)"], []),
            "user": (user, STATIC_FREE + dark, [])}


ROOM_XML = """<scene version="3.0.0">
  <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.7"/></bsdf>
  <shape type="rectangle" id="floor"><ref id="white"/>
    <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform></shape>
  <shape type="rectangle" id="back"><ref id="white"/><transform name="to_world"><translate z="-1"/></transform></shape>
  <shape type="rectangle" id="lamp"><bsdf type="diffuse"/>
    <emitter type="area"><rgb name="radiance" value="5"/></emitter>
    <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate y="0.99"/></transform></shape>
</scene>
"""


def _sensitivity_csv() -> str:
    wl = np.arange(400, 701, 10)
    rows = [f"{w},{np.exp(-((w - 600) / 40) ** 2):.4f},{np.exp(-((w - 530) / 40) ** 2):.4f},"
            f"{np.exp(-((w - 460) / 40) ** 2):.4f}" for w in wl]
    return "wavelength_nm,R,G,B\n" + "\n".join(rows) + "\n"


class _Recorder:
    """A render store that records every key asked for and holds nothing."""

    def __init__(self):
        from camsim import cache

        self.keys, self.stats, self.corrupt = [], cache.Stats(), 0

    def get(self, key):
        self.keys.append(key)

    def put(self, key, arrays):
        pass


@pytest.fixture
def keys_of(monkeypatch):
    """keys_of(document, base_dir) -> the keys of every render a run of the document asks for, in order: each
    view's films (its noise-budget passes, auto exposure's second render when time matters), truth maps and cube,
    and the meter of a scene."""
    from camsim import assemble, capture, config, seeds
    from camsim.renderer import truth_maps, user_scene

    def film(mi, scene, request, targets, scene_params=None):  # a ramp: metering modes see different statistics
        w, h = request.lens.resolution
        ramp = np.linspace(0.5, 1.5, w * h, dtype=np.float32).reshape(h, w, 1)
        return np.repeat(1e-3 * ramp, len(request.bands), axis=2)

    monkeypatch.setattr(capture, "render_view", film)
    monkeypatch.setattr(capture, "build_scene", lambda mi, asm, user=None: mi.load_dict({"type": "scene"}))
    monkeypatch.setattr(truth_maps, "truth_maps", lambda *a, **k: {"depth_m": np.zeros((1, 1), np.float32)})
    monkeypatch.setattr(user_scene, "meter_lux", lambda *a, **k: 100.0)

    def run(doc, base_dir):
        cfg = config.parse(copy.deepcopy(doc), "probe.yaml", {}, base_dir)
        asm = assemble.assemble(cfg)
        store = _Recorder()
        cam = capture.Camera.create(asm, store)
        for i, view in enumerate(asm.views):
            _, t_exp, _ = cam.capture(asm.lens, view.R, view.t, seeds.render_seed(cfg.seed, i), label=view.name)
            cam.truth_maps(asm.lens, view.R, view.t)
            if cfg.render.spectral_cube is not None:
                cam.cube(asm.lens, view.R, view.t, i, t_exp)
        return store.keys

    return run


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, (*path, i))
    else:
        yield path, node


def _choices(path) -> list:
    """The values a Literal allows at ``path`` in the config schema (empty where it is not a Literal)."""
    from camsim import config

    def unwrap(ann):
        origin = typing.get_origin(ann)
        if origin is typing.Annotated:
            return unwrap(typing.get_args(ann)[0])
        if origin is typing.Union or type(ann).__name__ == "UnionType":
            return [a for arg in typing.get_args(ann) for a in unwrap(arg)]
        return [ann]

    current = [config.Config]
    for part in path:
        nxt = []
        for ann in (a for c in current for a in unwrap(c)):
            if isinstance(ann, type) and issubclass(ann, BaseModel) and isinstance(part, str) \
                    and part in ann.model_fields:
                nxt.append(ann.model_fields[part].annotation)
            elif typing.get_origin(ann) in (list, tuple) and isinstance(part, int):
                args = [a for a in typing.get_args(ann) if a is not Ellipsis]
                nxt += args[part:part + 1] if typing.get_origin(ann) is tuple and len(args) > 1 else args[:1]
        current = nxt
    return [v for ann in (a for c in current for a in unwrap(c)) if typing.get_origin(ann) is typing.Literal
            for v in typing.get_args(ann)]


def _changes(path, value) -> list:
    """Candidate new values of a leaf, in order of preference."""
    dotted = ".".join(map(str, path))
    if dotted in ALTERNATES:
        return [ALTERNATES[dotted]]
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, value - 1, 2 * value, 4 * value]
    if isinstance(value, float):
        return [value * 1.1, value * 0.9] if value else [0.05, -0.05]
    if isinstance(value, str):
        return [c for c in _choices(path) if c != value]
    return []


def _set(doc, path, value):
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def test_every_config_leaf_changes_a_render_key_or_is_render_free(tmp_path, keys_of):
    from camsim import config

    bases = _base_configs(tmp_path)
    wrong, untried, tried = [], [], 0
    for name, (doc, extra_free, affecting) in bases.items():
        base_cfg = config.parse(copy.deepcopy(doc), f"{name}.yaml", {}, tmp_path)
        resolved = yaml.safe_load(config.resolved_yaml(base_cfg))
        reference = keys_of(resolved, tmp_path)
        assert reference and len(set(reference)) == len(reference), name
        free = RENDER_FREE + SAME_PHYSICS + extra_free
        for path, value in _leaves(resolved):
            if value is None:
                continue  # a feature the base leaves off: another base switches it on
            dotted = ".".join(map(str, path))
            for new in _changes(path, value):
                changed = copy.deepcopy(resolved)
                _set(changed, path, new)
                try:
                    keys = keys_of(changed, tmp_path)
                except config.ConfigError:
                    continue
                tried += 1
                expected_free = any(re.fullmatch(p, dotted) for p in free) and \
                    not any(re.fullmatch(p, dotted) for p in affecting)
                if (keys == reference) != expected_free:
                    wrong.append(f"{name}: {dotted} {value!r} -> {new!r}: "
                                 + ("changed a render key (render-free?)" if expected_free else "changed no key"))
                break
            else:
                untried.append(f"{name}: {dotted}")
    assert not wrong, "\n".join(wrong)
    assert tried > 250
    unexplained = [u for u in untried if not any(re.fullmatch(p, u.split(": ")[1]) for p in UNCHANGEABLE)]
    assert not unexplained, "no valid change found for:\n" + "\n".join(unexplained)


def test_band_curves_enter_by_their_values_not_their_count(tmp_path, keys_of):
    """Two sensitivity files with the same three channels on the same grid, differing in one value (same file
    size): different film keys; the same file again: the same keys."""
    csv = tmp_path / "qe.csv"
    text = _sensitivity_csv()
    csv.write_text(text)
    doc = tiny_config(**{"render.spp": 2, "sensor.sensitivities": str(csv)})
    first = keys_of(doc, tmp_path)
    assert keys_of(doc, tmp_path) == first
    line = next(l for l in text.splitlines() if l.startswith("600,"))
    edited = line.replace("1.0000", "0.9999")
    assert len(edited) == len(line) and edited != line
    csv.write_text(text.replace(line, edited))
    assert len(csv.read_text()) == len(text)
    second = keys_of(doc, tmp_path)
    films, truth = slice(0, 2), 2  # the view's two noise-budget passes, then its truth maps (no bands in them)
    assert len(second) == len(first) == 3 and second[truth] == first[truth]
    assert not set(second[films]) & set(first[films])


# --- entries that are not what their name says ------------------------------------------------------------------

def _swap_shape(header: bytes) -> bytes:
    m = re.search(rb'"shape":\[(\d+),(\d+),', header)
    return header.replace(m.group(0), b'"shape":[%s,%s,' % (m.group(2), m.group(1)), 1)


DAMAGE = {
    "two entries exchanged": None,
    "dtype <f4 -> <i4 in the header": lambda d: d.replace(b'"dtype":"<f4"', b'"dtype":"<i4"', 1),
    "byte-swapped header (<f4 -> >f4)": lambda d: d.replace(b'"dtype":"<f4"', b'"dtype":">f4"', 1),
    "damaged array name": lambda d: d.replace(b'"name":"film"', b'"name":"filn"', 1),
    "height and width swapped": _swap_shape,
    "one header bit flipped": lambda d: d[:40] + bytes([d[40] ^ 0x04]) + d[41:],
    "an empty folder at the entry's path": "folder",
    "a folder with a file at the entry's path": "full folder",
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_or_odd_entry_is_rendered_again_and_reported(damage, tmp_path, capsys):
    """Each damage to a film entry on disk: the run renders that film again, says so in one line, and writes the
    bytes of a cold run; never a wrong film, never a traceback. A folder camsim did not fill is emptied only if
    empty (else left alone, and that film kept out of the cache)."""
    from camsim import cache
    from camsim.cli import main

    cfg = tiny_config(**{"render.spp": 2})
    config = write_config(tmp_path / "c.yaml", cfg)
    store = cache.RenderStore(tmp_path / "cache")
    argv = ["run", str(config), "--quiet", "--cache", str(store.root)]
    assert main([*argv, "--out", str(tmp_path / "cold")]) == 0
    capsys.readouterr()
    films = sorted(p for p, _ in store.entries() if b'"name":"film"' in p.read_bytes()[:400])
    assert len(films) == 2  # the view's two noise-budget passes
    first, second = films
    action = DAMAGE[damage]
    if action is None:
        a, b = first.read_bytes(), second.read_bytes()
        first.write_bytes(b)
        second.write_bytes(a)
    elif action in ("folder", "full folder"):
        first.unlink()
        first.mkdir()
        if action == "full folder":
            (first / "mine.txt").write_text("not camsim's")
    else:
        data = first.read_bytes()
        damaged = action(data)
        assert damaged != data
        first.write_bytes(damaged)
    assert main([*argv, "--out", str(tmp_path / "again")]) == 0
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    count = 2 if action is None else 1
    line = re.search(r"renders: (\d+) made, (\d+) reused.*", captured.out).group(0)
    assert line.startswith(f"renders: {count} made, ") and f"{count} damaged cache entr" in line, line
    cold, again = tmp_path / "cold", tmp_path / "again"
    differ = [p.relative_to(cold) for p in cold.rglob("*") if p.is_file()
              and p.read_bytes() != (again / p.relative_to(cold)).read_bytes()]
    assert differ == []
    if action == "full folder":
        assert (first / "mine.txt").read_text() == "not camsim's"
    else:
        assert first.is_file() and cache.decode(first.read_bytes(), first.name[:-len(cache.SUFFIX)])


# --- the resume journal: a cell is finished only under the digest of its inputs -------------------------------

def test_resume_runs_again_the_cells_whose_files_changed(tmp_path, capsys, monkeypatch):
    """A sweep interrupted once its cells are in the journal: --resume keeps them all; interrupted again, then its
    sensitivity file edited in place (one digit, the size kept): --resume runs every cell again and names them."""
    from camsim import sweep_results
    from camsim.cli import main

    csv = tmp_path / "qe.csv"
    csv.write_text(_sensitivity_csv())
    write_config(tmp_path / "base.yaml", tiny_config(**{"render.spp": 2, "sensor.sensitivities": "qe.csv"}))
    (tmp_path / "sweep.yaml").write_text("base: base.yaml\naxes:\n  camera.f_number: [2.8, 5.6]\n")
    real = sweep_results.metrics_of

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    def sweep(out, *extra, interrupt=False):
        monkeypatch.setattr(sweep_results, "metrics_of", interrupted if interrupt else real)  # after the cells ran
        code = main(["sweep", str(tmp_path / "sweep.yaml"), "--out", str(tmp_path / out), "--serial", "--quiet",
                     "--no-cache", *extra])
        captured = capsys.readouterr()
        assert (code != 0) == interrupt, captured.err
        return captured

    sweep("a", interrupt=True)
    kept = sweep("a", "--resume")
    assert "(2 from the interrupted sweep)" in kept.out and "had other inputs" not in kept.err
    sweep("b", interrupt=True)
    text = csv.read_text()
    line = next(l for l in text.splitlines() if l.startswith("600,"))
    csv.write_text(text.replace(line, line.replace("1.0000", "0.9999")))
    assert len(csv.read_text()) == len(text)
    again = sweep("b", "--resume")
    assert "2 of 2 cells to run" in again.err and "interrupted sweep" not in again.out
    assert "2 finished cells of the interrupted command had other inputs" in again.err
    assert "cell_0000, cell_0001" in again.err


def test_a_lensfun_lens_keys_its_calibration_not_only_its_name():
    """The render key holds the lensfun calibration the kernel applies, not only the lens's name: a new lensfun
    database must re-render."""
    import dataclasses

    import pytest

    pytest.importorskip("lensfunpy")
    from camsim import cache
    from camsim.optics.lensfun import LensfunCamera
    from camsim.optics.thin_lens import ThinLensCamera

    cam = LensfunCamera.for_camera(ThinLensCamera(0.008, 4.0, 0.6, (7.5e-6, 7.5e-6), (640, 480)),
                                   "Canon PowerShot SX220 HS & compatibles, with CHDK's DNG")
    other = dataclasses.replace(cam)
    object.__setattr__(other, "profile", dataclasses.replace(cam.profile, distortion_terms=(0.0, 0.0, 0.0)))
    assert cache.digest(cam) == cache.digest(dataclasses.replace(cam))
    assert cache.digest(cam) != cache.digest(other)
