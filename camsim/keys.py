"""What a result depends on, defined once: the render cache's keys, the sweeps' render groups and the resume
journals' cell keys all derive from the functions here, so a new input cannot enter one and miss another.

* A **film** is keyed by its ``FilmRequest``: every value the render function (``camsim.capture.render_view``) is
  given besides the Mitsuba scene -- the lens, the pose, the sensor's band curves (by their values, never their
  count), spp, seed, the sampler that renders (auto resolved), the cos^4 weight, the scene unit and, only when
  something moves during the exposure, the shutter and the camera's motion. The render function reads nothing else,
  so nothing else can change a film.
* The **scene** part of every render key (``scene_inputs``, with the versions in ``scene_key``): camsim's targets
  and light, the integrator, the wavelength grid, and a user's scene by the digest of what Mitsuba loaded
  (``renderer.user_scene.UserScene.digest``: the parser's state and the bytes of every file it read).
* A sweep cell's **render group** (a scheduling hint: cells likely to share renders run one after another) is the
  digest of the films its views will ask for first (``plan_digest``), made by the same ``film_request``.
* A **cell** of a sweep or study is finished in the resume journal only under the digest of its fully resolved
  inputs (``inputs_digest``): the resolved config, the bytes of every file it reads, the user's scene as loaded
  and camsim's own version and source. An edited input runs the cell again.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from camsim.optics import motion
from camsim.optics.thin_lens import ThinLensCamera

from camsim.renderer import render
from camsim.renderer import scene as scene_builder

from . import cache, seeds
from . import config as cfgmod
from .outdir import camsim_version

if TYPE_CHECKING:  # annotations only: the assembly imports the modules that import this one
    from .assemble import Assembly


@dataclass(frozen=True)
class TimeWindow:
    """The exposure in time of a film whose radiance changes during it: the shutter (kind, exposure and line
    time), the camera's motion from the view's pose, and the sub-frame renders when targets move (1 otherwise)."""

    shutter: motion.Shutter
    camera_motion: motion.CameraMotion
    subframes: int


@dataclass(frozen=True)
class FilmRequest:
    """Everything one film render takes besides the scene (module docstring): its key."""

    lens: ThinLensCamera
    R: np.ndarray
    t: np.ndarray
    bands: tuple      # ((wavelengths [nm], weights), ...), one per film channel
    spp: int
    seed: int
    sampler: str
    irradiance_weight: bool
    unit_m: float     # metres per scene unit
    time: TimeWindow | None = None   # None: nothing moves, the film is the same for every exposure time


def shutter_of(cfg: cfgmod.Config, exposure_time_s: float) -> motion.Shutter:
    sh = cfg.sensor.shutter
    return motion.Shutter.create(sh.type, exposure_time_s, cfg.camera.resolution[1], sh.line_time_s,
                                 sh.frame_readout_s, sh.curtain_travel_s)


def camera_motion_of(cfg: cfgmod.Config, R: np.ndarray, t: np.ndarray, exposure_time_s: float) -> motion.CameraMotion:
    """The camera's motion for a view whose pose at t = 0 is (R, t)."""
    cam = cfg.motion.camera
    if cam.end_pose is not None:
        R1, t1 = cam.end_pose.pose()
        return motion.CameraMotion.from_poses(R, t, R1, t1, cam.end_time_s or exposure_time_s)
    return motion.CameraMotion(tuple(cam.linear_velocity_m_per_s),
                               tuple(math.radians(w) for w in cam.angular_velocity_deg_per_s))


def moving_targets(cfg: cfgmod.Config) -> list[int]:
    return [i for i, tg in enumerate(cfg.targets) if any(tg.velocity_m_per_s)]


def time_matters(cfg: cfgmod.Config) -> bool:
    """Whether the film depends on the exposure time: something moves during the exposure."""
    cam = cfg.motion.camera
    return bool(cam.end_pose is not None or any(cam.linear_velocity_m_per_s) or any(cam.angular_velocity_deg_per_s)
                or moving_targets(cfg))


def unit_m(cfg: cfgmod.Config) -> float:
    """Metres per unit of the scene rendered (1 for camsim's targets alone)."""
    return cfg.scene.unit_m if cfg.scene is not None else 1.0


def sampler_of(cfg: cfgmod.Config, spp: int) -> str:
    """The Mitsuba sampler that renders a pass of ``spp`` samples (render.sampler, auto resolved for the
    integrator and lights: ``renderer.render.sampler_for``)."""
    return render.sampler_for(cfg.render.sampler, cfg.integrator, spp, cfg.area_lights)


def film_request(cfg: cfgmod.Config, lens: ThinLensCamera, R, t, bands, spp: int, seed: int,
                 exposure_time_s: float, irradiance_weight: bool = True) -> FilmRequest:
    """The request of one film of ``cfg``'s camera: the time window only when ``time_matters``."""
    time = None
    if time_matters(cfg):
        time = TimeWindow(shutter_of(cfg, exposure_time_s), camera_motion_of(cfg, R, t, exposure_time_s),
                          cfg.motion.subframes if moving_targets(cfg) else 1)
    return FilmRequest(lens, np.asarray(R, dtype=np.float64), np.asarray(t, dtype=np.float64),
                       tuple((np.asarray(w, dtype=np.float64), np.asarray(v, dtype=np.float64)) for w, v in bands),
                       int(spp), int(seed), sampler_of(cfg, spp), bool(irradiance_weight), unit_m(cfg), time)


def shared_render(cfg: cfgmod.Config, lens: ThinLensCamera, R, t, bands, exposure_time_s: float) -> str:
    """A key that settings whose films are the same share: the digest of their film request without spp and
    seed (which the caller chooses per render)."""
    return cache.digest(film_request(cfg, lens, R, t, bands, 0, 0, exposure_time_s))


def scene_parts(cfg: cfgmod.Config):
    """(camsim's targets and light as the dict ``renderer.scene.build`` takes, the integrator spec). With a scene:
    block camsim's distant light shines only when the config sets illumination: itself (the scene has its own)."""
    lit = (cfg.scene is None or "illumination" in cfg.model_fields_set) and cfg.illumination.illuminance_lux > 0
    light = cfg.illumination.model_dump() if lit else None
    ig = cfg.render.integrator
    return ({"illumination": light, "targets": [t.model_dump() for t in cfg.targets]},
            scene_builder.integrator_spec(cfg.integrator, ig.max_depth, ig.rr_depth))


def scene_inputs(asm: Assembly) -> dict:
    """The scene every render of an assembly shares (module docstring), without the versions."""
    parts, integrator = scene_parts(asm.cfg)
    return {"scene": parts, "integrator": integrator,
            "wavelengths_nm": np.asarray(asm.colour.wavelengths, dtype=np.float64),
            "step_nm": asm.cfg.render.wavelength_step_nm,
            "user_scene": None if asm.user is None else asm.user.digest}


def scene_key(mi, asm: Assembly) -> dict:
    """``scene_inputs`` with the versions a render runs through: camsim, its renderer's and optics' source,
    Mitsuba, Dr.Jit and the variant."""
    import drjit

    return {"camsim": camsim_version(), "source": source_fingerprint(("renderer", "optics")),
            "mitsuba": mi.__version__, "drjit": drjit.__version__, "variant": mi.variant(), **scene_inputs(asm)}


def plan_digest(asm: Assembly) -> str:
    """The render group of an assembly's run (module docstring): the digest of the scene and of the first film
    each view asks for at the configured spp and exposure time (spp: auto and auto exposure resolve only when
    rendering; every cell that leaves them to the run shares those)."""
    cfg = asm.cfg
    spp = cfg.render.spp if cfg.render.spp != "auto" else 0
    films = [film_request(cfg, asm.lens, v.R, v.t, asm.colour.bands, spp, seeds.render_seed(cfg.seed, i),
                          cfg.sensor.exposure_time_s) for i, v in enumerate(asm.views)]
    return cache.digest({"scene": scene_inputs(asm), "noise_budget": cfg.render.noise_budget,
                         "spectral_cube": None if cfg.render.spectral_cube is None else
                         cfg.render.spectral_cube.model_dump(mode="json"), "films": films})


def config_inputs(cfg: cfgmod.Config, config_path: Path | None) -> list[Path]:
    """The files a run reads besides the scene's (the config and the files it names; ``--out`` must not hold
    them)."""
    files = [] if config_path is None else [Path(config_path)]
    if cfg.sensor.sensitivities.lower().endswith(".csv"):
        files.append(Path(cfg.sensor.sensitivities))
    if cfg.pipeline.chart_correction is not None:
        files.append(Path(cfg.pipeline.chart_correction))
    return files


def inputs_digest(cfg: cfgmod.Config, user, files=()) -> str:
    """The key of a cell in a resume journal (module docstring): SHA-256 over camsim's version and source, the
    resolved config, the bytes of every file it reads (``files``, e.g. the config file, and the ones the config
    names) and the user's scene as Mitsuba loaded it (``user``: the assembly's ``UserScene``, None without a
    scene: block)."""
    read = [[str(f), _bytes_digest(Path(f))] for f in [*files, *config_inputs(cfg, None)]]
    return cache.digest({"camsim": camsim_version(), "source": source_fingerprint(), "config":
                         cfgmod.resolved_yaml(cfg), "files": read,
                         "user_scene": None if user is None else user.digest})


def _bytes_digest(path: Path) -> str:
    try:
        return cache.file_digest(path)
    except OSError as exc:
        return f"unreadable: {exc.strerror or exc}"


_FINGERPRINTS: dict = {}


def source_fingerprint(packages=None) -> str:
    """SHA-256 over the source of camsim's ``packages`` (default all of them: the application and the stages),
    file names and bytes."""
    import camsim

    root = Path(camsim.__file__).parent
    if packages not in _FINGERPRINTS:
        import camsim.calibrate
        import camsim.optics
        import camsim.renderer
        import camsim.sensor

        dirs = {"camsim": [root, root / "commands", root / "studies"],
                "renderer": [Path(camsim.renderer.__file__).parent],
                "optics": [Path(camsim.optics.__file__).parent], "sensor": [Path(camsim.sensor.__file__).parent],
                "calibrate": [Path(camsim.calibrate.__file__).parent]}
        chosen = dirs if packages is None else {p: dirs[p] for p in packages}
        h = hashlib.sha256()
        for name, folders in chosen.items():
            for folder in folders:
                for f in sorted(folder.glob("*.py")):
                    h.update(f"{name}/{folder.name}/{f.name}\0".encode())
                    h.update(f.read_bytes())
        if packages is not None:  # the render source includes the module that calls the renderer
            for f in (root / "capture.py", root / "keys.py"):
                h.update(f.name.encode() + b"\0" + f.read_bytes())
        _FINGERPRINTS[packages] = h.hexdigest()
    return _FINGERPRINTS[packages]
