"""Hostile numbers in what a scene file holds and in what the sensor is given: a light of radiance NaN, infinity,
-1 or 0, a transform of scale 0 or a singular matrix are refused by ``camsim validate`` and ``camsim run`` before
anything renders (one line naming the scene's parameter, exit status 2, nothing written); a scene whose light
reaches the camera nowhere is a warning; light beyond anything numpy's Poisson sampler takes saturates the pixel
instead of ending the run, and a film of NaN or negative radiance is one line."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from camsim.optics.thin_lens import irradiance_factor
from camsim.sensor.noise_model import SATURATING_MEAN_E, NoiseModel, simulate
from conftest import refused, snapshot, tiny_config, with_overrides, write_config

WALL = '<scale value="0.5"/><translate z="1.0"/>'


def scene_xml(radiance="1.0", wall=WALL, facing=True, reflectance="0.5", extra=""):
    """A grey wall 1 m in front of the camera at the origin and a small area light between them that shines at it
    (a rectangle faces and emits towards its +z); ``facing``: the wall turned to face the camera, else the camera
    sees its back (one-sided, black) and no light reaches the camera."""
    turn = '<rotate y="1" angle="180"/>' if facing else ""
    return (f'<scene version="3.0.0">\n'
            f'  <shape type="rectangle" id="wall">\n'
            f'    <transform name="to_world">{turn}{wall}</transform>\n'
            f'    <bsdf type="diffuse"><spectrum name="reflectance" value="{reflectance}"/></bsdf>\n'
            f'  </shape>\n'
            f'  <shape type="rectangle" id="lamp">\n'
            f'    <transform name="to_world"><scale value="0.2"/><translate z="0.5" x="0.3"/></transform>\n'
            f'    <emitter type="area"><spectrum name="radiance" value="{radiance}"/></emitter>\n'
            f'  </shape>{extra}\n'
            f'</scene>\n')


def scene_config(tmp_path, xml: str, **overrides):
    (tmp_path / "s.xml").write_text(xml)
    cfg = tiny_config(**{"output.dng": False})
    cfg.pop("illumination")  # the scene's lights alone
    cfg["targets"] = []
    cfg["scene"] = {"file": "s.xml"}
    return write_config(tmp_path / "scene.yaml", with_overrides(cfg, overrides))


BAD_SCENES = {  # name: (scene file, words of the one line)
    "radiance nan": (scene_xml(radiance="nan"), ["scene.file", "lamp.emitter.radiance.value holds nan"]),
    "radiance inf": (scene_xml(radiance="inf"), ["lamp.emitter.radiance.value holds inf"]),
    "radiance -1": (scene_xml(radiance="-1"), ["area light of shape 'lamp'", "is -1", "never negative"]),
    "radiance 0": (scene_xml(radiance="0"), ["the scene's lights all emit nothing", "shape 'lamp'",
                                             "every image would be black"]),
    "scale 0": (scene_xml(wall='<scale value="0"/><translate z="1.0"/>'),
                ["wall.to_world is a singular or non-finite transform"]),
    "scale 0 on one axis": (scene_xml(wall='<scale x="0.5" y="0" z="1"/><translate z="1.0"/>'),
                            ["wall.to_world is a singular", "singular values [1.0, 0.5, 0.0]"]),
    "singular matrix": (scene_xml(wall='<matrix value="1 0 0 0  2 0 0 0  0 0 1 1  0 0 0 1"/>'),
                        ["wall.to_world is a singular"]),
    "matrix of nan": (scene_xml(wall='<matrix value="nan 0 0 0  0 1 0 0  0 0 1 1  0 0 0 1"/>'),
                      ["wall.to_world is a singular or non-finite transform", "not finite"]),
    "reflectance -0.5": (scene_xml(reflectance="-0.5"), ["wall.bsdf.reflectance.value is -0.5; a reflectance is "
                                                         "never negative"]),
    "reflectance 1e39": (scene_xml(reflectance="1e39"), ["wall.bsdf.reflectance.value holds inf"]),  # > float32
    "point light at nan": (scene_xml(extra='<emitter type="point"><point name="position" x="nan" y="0" z="0"/>'
                                           '</emitter>'), ["position of an object without an id holds nan"]),
    "point light of -5": (scene_xml(extra='<emitter type="point"><spectrum name="intensity" value="-5"/>'
                                          '</emitter>'),
                          ["an emitter without an id: intensity.value is -5; emitted light is never negative"]),
}


@pytest.mark.parametrize("case", list(BAD_SCENES))
def test_bad_scene_numbers_are_refused_before_rendering(mi, tmp_path, capsys, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    xml, words = BAD_SCENES[case]
    config = scene_config(tmp_path, xml)
    before = snapshot(tmp_path)
    for argv in (["validate", config], ["run", config, "--out", tmp_path / "out", "--quiet"]):
        line = refused(argv, capsys)
        assert all(w in line for w in words), (words, line)
        assert line.startswith(f"camsim: error: {config}:")
    assert snapshot(tmp_path) == before  # no output, no journal, no staging


def test_a_dark_light_is_fine_when_another_light_shines(mi, tmp_path, capsys):
    """Radiance 0 is a light switched off: with the distant light of illumination: the scene renders."""
    from camsim.cli import main

    config = scene_config(tmp_path, scene_xml(radiance="0"), **{"illumination.illuminance_lux": 500})
    assert main(["validate", str(config)]) == 0, capsys.readouterr().err


def test_a_scene_whose_light_misses_the_camera_is_a_warning(mi, tmp_path, capsys):
    """The camera sees the back of the lit wall: a legal scene, every pixel 0, said in one warning; the wall turned
    to face the camera says nothing of the kind."""
    from camsim.cli import main

    for name, facing in (("back", False), ("front", True)):
        folder = tmp_path / name
        folder.mkdir()
        config = scene_config(folder, scene_xml(facing=facing))
        assert main(["run", str(config), "--out", str(folder / "out"), "--quiet"]) == 0
        err = capsys.readouterr().err
        warned = [line for line in err.splitlines() if "no light reaches the camera" in line]
        assert len(warned) == int(not facing), err
        if not facing:
            assert warned[0].startswith("camsim: warning: in 1 of 1 views no light reaches the camera (v)")


def test_light_beyond_numpy_poisson_saturates(tmp_path, capsys):
    """A mean far above what numpy's Poisson sampler takes (about 9.2e18; here 2e22 e-: 1e9 cd/m^2 at f/0.5 for
    an hour on 1 mm pixels) once ended the run after rendering ('lam value too large'). The photodiode holds the
    full well N_fw whatever arrives, so every pixel reads DN = rint(K N_fw) + black exactly (read noise off)."""
    from camsim.cli import main

    cfg = tiny_config(**{"camera.pixel_pitch_um": 1000.0, "camera.f_number": 0.5, "sensor.exposure_time_s": 3600,
                         "sensor.read_noise": False, "output.dng": False})
    cfg["targets"][0]["luminance_cd_m2"] = 1e9
    config = write_config(tmp_path / "bright.yaml", cfg)
    assert main(["run", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0, capsys.readouterr().err
    import imageio.v3 as iio

    resolved = yaml.safe_load((tmp_path / "out" / "config.resolved.yaml").read_text())["sensor"]
    dn = iio.imread(tmp_path / "out" / "raw" / "v.png")
    full = round(resolved["base_gain_dn_per_e"] * resolved["full_well_e"]) + resolved["black_level_dn"]
    assert np.all(dn == full), (np.unique(dn), full)


def test_saturating_means_give_the_full_well():
    """Means at and far above SATURATING_MEAN_E, infinity included, read the full well (N_fw = 1e8, the config's
    largest: P(Poisson(2^60) < 1e8) is 0 in float64); the mean-50 pixels beside them stay near 50 (within 10
    sigma = 71)."""
    full_well = 1e8
    signal = np.full((4, 4), 50.0, np.float32)
    signal[0, :4] = [SATURATING_MEAN_E, 1e19, 1e30, np.inf]
    dn = simulate(signal, np.random.default_rng(5), dark_mean_e=0.0, full_well_e=full_well, read_noise_e=0.0,
                  gain_dn_per_e=1.0, black_level_dn=0, white_level_dn=2 ** 32, noise=NoiseModel(quantise=False),
                  dark_noise=False, read_noise_on=False)
    assert np.all(dn[0] == np.float32(full_well))
    assert np.all(np.abs(dn[1:] - 50) < 10 * np.sqrt(50))


@pytest.mark.parametrize("bad", [np.nan, -1.0])
def test_a_film_of_nan_or_negative_radiance_is_one_line(bad):
    from camsim.sensor.model import SensorModel

    sensor = SensorModel(resolution=(4, 3), pixel_pitch_m=(5e-6, 5e-6), cfa_pattern=None, sensitivities="mono")
    film = np.ones((3, 4, 1), np.float32)
    film[1, 2, 0] = bad
    with pytest.raises(ValueError, match=r"^the rendered radiance is NaN or negative in 1 of 12 values"):
        sensor.expose(film, 1e18, irradiance_factor(2.0, 8e-3, 8.1e-3), 0.01, np.random.default_rng(0))


def test_a_chain_of_1500_named_xml_files_is_no_recursion_error(mi, tmp_path, capsys):
    """Mitsuba ignores a <default> nobody references and bounds its own includes at 15 levels (validate reports
    'Exceeded maximum include recursion depth of 15'), so validate accepts this scene; the run must then render
    it (exit 0) or refuse it in one line (exit 2), never end in a RecursionError (camsim's own walk of the XML
    for the render key once followed every such name; the key now comes from what Mitsuba loaded)."""
    from camsim.cli import main

    xml = scene_xml().replace('<scene version="3.0.0">', '<scene version="3.0.0"><default name="filename" '
                                                          'value="inc_1.xml"/>')
    config = scene_config(tmp_path, xml)
    for i in range(1, 1501):
        link = f'<default name="filename" value="inc_{i + 1}.xml"/>' if i < 1500 else ""
        (tmp_path / f"inc_{i}.xml").write_text(f'<scene version="3.0.0">{link}</scene>')
    assert main(["validate", str(config)]) == 0
    code = main(["run", str(config), "--out", str(tmp_path / "out"), "--quiet"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("camsim: error:")]
    assert code == 0 or (code == 2 and len(err) == 1), (code, err)
