"""The render cache (camsim.cache): a run that differs only in sensor settings reuses every render and writes the
same bytes as a cold run; the key changes with what the film depends on (f-number, seed, pose, exposure when
something moves, the scene file's bytes) and not with what it does not (ISO, exposure without motion, noise);
damaged entries are found, rendered again and replaced; a full disk turns caching off with one warning; LRU
eviction and `camsim cache info|clear` touch only camsim's entries."""
from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from camsim import cache
from camsim.cli import main
from conftest import ROOT, tiny_config, with_overrides, write_config


def _cfg(**overrides):
    cfg = tiny_config(**{"output.dng": True, **overrides})
    cfg["views"]["poses"].append({"name": "w", "position_m": [0.02, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]})
    return cfg


def _run(tmp_path, name, cfg, capsys, *extra):
    config = write_config(tmp_path / f"{name}.yaml", cfg)
    code = main(["run", str(config), "--out", str(tmp_path / name), "--quiet", *map(str, extra)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    line = next(l for l in captured.out.splitlines() if l.startswith("renders: "))
    made, reused = (int(w) for w in line.split()[1:4:2])
    return made, reused, captured.err


def _files(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_sensor_only_change_reuses_every_render_byte_identically(tmp_path, capsys):
    store = tmp_path / "cache"
    made, reused, _ = _run(tmp_path, "cold", _cfg(), capsys, "--cache", store)
    assert (made, reused) == (4, 0)  # 2 views x 2 noise-budget passes
    # ISO, exposure time (nothing moves), read noise, CFA: none of them is in the render key.
    sensor_only = _cfg(**{"sensor.iso": 400, "sensor.exposure_time_s": 0.001, "sensor.read_noise_e": 7.0,
                          "sensor.cfa": "BGGR"})
    made, reused, _ = _run(tmp_path, "warm", sensor_only, capsys, "--cache", store)
    assert (made, reused) == (0, 4)
    made, reused, _ = _run(tmp_path, "reference", sensor_only, capsys, "--no-cache")
    assert (made, reused) == (4, 0)
    warm, reference = _files(tmp_path / "warm"), _files(tmp_path / "reference")
    assert warm.keys() == reference.keys() and len(warm) > 10
    assert [k for k in warm if warm[k] != reference[k]] == []
    assert not list(tmp_path.glob(".*camsim-resume")), "the resume journal goes once the outputs are in place"


@pytest.mark.parametrize("change, overrides", [
    ("f-number", {"camera.f_number": 5.6}),
    ("seed", {"seed": 4}),
    ("spp", {"render.spp": 8}),
    ("focus", {"camera.focus_distance_m": 2.0}),
    ("target", {"targets": [{"type": "emitter", "size_m": [1.5, 2.0], "position_m": [0.0, 0.0, 1.0]}]}),
    ("exposure while the camera pans", {"motion.camera.angular_velocity_deg_per_s": [0.0, 2.0, 0.0],
                                        "sensor.exposure_time_s": 0.002}),
])
def test_what_the_film_depends_on_is_in_the_key(tmp_path, capsys, change, overrides):
    store = tmp_path / "cache"
    base = _cfg(**({"motion.camera.angular_velocity_deg_per_s": [0.0, 2.0, 0.0]} if "pans" in change else {}))
    _run(tmp_path, "a", base, capsys, "--cache", store)
    made, reused, _ = _run(tmp_path, "b", with_overrides(base, overrides), capsys, "--cache", store)
    assert made == 4 and reused == 0, change


def test_the_scene_files_bytes_are_in_the_key(tmp_path, mi):
    """A user scene is keyed by what Mitsuba loaded: lab_dof.xml includes lab_bench.xml, which names mug.obj;
    one byte of the mesh edited in place (same size) changes the key, touching nothing does not."""
    from camsim.renderer import user_scene

    lab = tmp_path / "lab"
    shutil.copytree(ROOT / "scenes" / "lab", lab)
    first = user_scene.load(mi, str(lab / "lab_dof.xml"), None)
    assert {Path(p).name for p in first.files} == {"lab_dof.xml", "lab_bench.xml", "mug.obj"}
    os.utime(lab / "mug.obj")
    assert user_scene.load(mi, str(lab / "lab_dof.xml"), None).digest == first.digest
    data = bytearray((lab / "mug.obj").read_bytes())
    at = data.index(b"v ") + 2
    data[at:at + 1] = b"9" if data[at:at + 1] != b"9" else b"8"
    (lab / "mug.obj").write_bytes(bytes(data))
    assert user_scene.load(mi, str(lab / "lab_dof.xml"), None).digest != first.digest


def test_damaged_entries_are_rendered_again_and_replaced(tmp_path, capsys):
    store = tmp_path / "cache"
    _run(tmp_path, "cold", _cfg(), capsys, "--cache", store)
    entries = sorted(cache.RenderStore(store).entries())
    assert len(entries) == 4
    flipped, cut = entries[0][0], entries[1][0]
    data = bytearray(flipped.read_bytes())
    data[-100] ^= 0x01  # one bit of the film
    flipped.write_bytes(bytes(data))
    cut.write_bytes(cut.read_bytes()[:1000])  # a partial file
    config = write_config(tmp_path / "again.yaml", _cfg())
    assert main(["run", str(config), "--out", str(tmp_path / "again"), "--quiet", "--cache", str(store)]) == 0
    out = capsys.readouterr().out
    assert "renders: 2 made, 2 reused" in out and "2 damaged cache entries rendered again" in out, out
    for path in (flipped, cut):
        key = path.name[:-len(cache.SUFFIX)]
        assert cache.decode(path.read_bytes(), key)["film"].dtype == np.float32  # replaced by whole entries
    cold, again = _files(tmp_path / "cold"), _files(tmp_path / "again")
    assert [k for k in cold if cold[k] != again[k]] == []


def test_a_full_disk_turns_the_cache_off_with_one_warning(tmp_path, capsys, monkeypatch):
    def full(path, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(cache, "_atomic_write", full)
    made, reused, err = _run(tmp_path, "full", _cfg(), capsys, "--cache", tmp_path / "cache")
    assert (made, reused) == (4, 0)
    warnings = [l for l in err.splitlines() if "No space" in l]
    assert warnings == [f"camsim: warning: resume journal {tmp_path / '.full.camsim-resume'}: No space left on "
                        "device; going on without keeping renders for --resume",
                        f"camsim: warning: render cache {tmp_path / 'cache'}: No space left on device; going on "
                        "without caching renders"], err
    monkeypatch.undo()
    _run(tmp_path, "reference", _cfg(), capsys, "--no-cache")
    full_run, reference = _files(tmp_path / "full"), _files(tmp_path / "reference")
    assert [k for k in reference if reference[k] != full_run[k]] == []


def test_lru_eviction_removes_the_least_recently_used_and_nothing_foreign(tmp_path):
    film = {"film": np.arange(2500, dtype=np.float32)}
    keys = [cache.digest({"k": i}) for i in range(4)]
    size = len(cache.encode(keys[0], film))  # every key is as long: every entry as large
    store = cache.RenderStore(tmp_path, max_bytes=3 * size)
    for i, key in enumerate(keys[:3]):
        store.put(key, film)
        os.utime(store.path(key), ns=(10**18 + i * 10**9,) * 2)
    (tmp_path / "notes.txt").write_text("mine")
    (store.entries_dir / keys[0][:2] / "mine.bin").write_bytes(b"x" * 50_000)
    assert store.get(keys[0]) is not None  # used now: the newest
    store.put(keys[3], film)
    assert [store.get(k) is not None for k in keys] == [True, False, True, True]
    assert store.size_bytes() <= 3 * size
    removed, _ = store.clear()
    assert removed == 3 and store.entries() == []
    assert (tmp_path / "notes.txt").read_text() == "mine" and (store.entries_dir / keys[0][:2] / "mine.bin").exists()


def test_entries_round_trip_and_refuse_damage():
    arrays = {"film": np.random.default_rng(1).random((3, 4, 2), dtype=np.float32), "n": np.array(3.5)}
    data = cache.encode("k", arrays)
    back = cache.decode(data, "k")
    assert list(back) == ["film", "n"] and all(np.array_equal(back[k], arrays[k]) for k in arrays)
    for bad in (data[:-1], data + b"\0", data.replace(b"camsim-render-v2", b"camsim-render-v0"), b""):
        with pytest.raises(cache.CorruptEntry):
            cache.decode(bad, "k")
    with pytest.raises(cache.CorruptEntry):
        cache.decode(data, "another key")


def test_default_folder(monkeypatch, tmp_path):
    monkeypatch.delenv("CAMSIM_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache.default_dir() == tmp_path / ".cache" / "camsim"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.default_dir() == tmp_path / "xdg" / "camsim"
    monkeypatch.setenv("CAMSIM_CACHE_DIR", str(tmp_path / "mine"))
    assert cache.default_dir() == tmp_path / "mine"
    monkeypatch.delenv("CAMSIM_NO_CACHE", raising=False)
    assert cache.resolve(None).root == tmp_path / "mine"
    monkeypatch.setenv("CAMSIM_NO_CACHE", "1")
    assert cache.resolve(None) is None and cache.resolve(tmp_path / "named").root == tmp_path / "named"


def test_cache_info_and_clear(tmp_path, capsys):
    store = tmp_path / "cache"
    _run(tmp_path, "cold", _cfg(), capsys, "--cache", store)
    (store / "README").write_text("not camsim's")
    assert main(["cache", "info", "--cache", str(store)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"render cache {store}: 4 entries, ") and " MB of 5 GB" in out, out
    assert main(["cache", "clear", "--cache", str(store)]) == 0
    assert capsys.readouterr().out.startswith(f"render cache {store}: removed 4 entries")
    assert cache.RenderStore(store).entries() == [] and (store / "README").read_text() == "not camsim's"


def test_bad_cache_options_are_one_line(tmp_path, capsys):
    from conftest import refused

    config = write_config(tmp_path / "c.yaml", _cfg())
    (tmp_path / "file").write_text("x")
    refused(["run", config, "--out", tmp_path / "o", "--cache", tmp_path / "file"], capsys, "is a file, not a folder")
    refused(["run", config, "--out", tmp_path / "o", "--cache", tmp_path / "c2", "--no-cache"], capsys,
            "exclude each other")
    refused(["run", config, "--out", tmp_path / "o", "--cache-max-gb", "0"], capsys, "must be > 0")
    assert not (tmp_path / "o").exists()
