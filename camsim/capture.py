"""One exposure in time through the renderer: the Mitsuba scene of an assembly, renders with the noise budget's
passes, the config's shutter and motion, sub-frame renders of moving targets, auto exposure, the exposure record
(EV, clipping). ``Camera`` is what ``camsim run``, the studies and the radiometric calibration render and expose
with.

The rendered film is the time average of the radiance over each pixel's shutter window. It depends on the
exposure time (and the shutter's line time) only when something moves -- the camera (``motion.camera``) or a
target (``velocity_m_per_s``); otherwise every exposure time and line time gives the same film. ISO never enters
the render (it is gain after the charge is collected), and the f-number enters only through the aperture radius
(depth of field). Every render is made from a ``camsim.keys.FilmRequest`` (``render_view`` takes nothing else),
and the render cache (``camsim.cache``) keeps it under the digest of that request and the scene's key
(``camsim.keys``), so renders that two settings share are made once.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field

import numpy as np

from camsim.renderer import render
from camsim.renderer import scene as scene_builder
from camsim.renderer.motion import plugin_properties
from camsim.sensor import exposure as exposure_math
from camsim.sensor import radiometry
from camsim.sensor.cfa import mosaic

from . import adaptive, cache, diffraction, keys, noise_budget, seeds
from . import config as cfgmod
from .assemble import Assembly

CORNER_RADIUS_PX = 12  # a board corner's detection reads this far (cornerSubPix's half window 11 px, + 1)
PASS_SEED_STRIDE = 0x2545F49  # pass k of a view renders with its seed ^ (k x this): independent passes


def _sensors(mi, scene, request: keys.FilmRequest, targets: list[dict], scene_params=None):
    """(sensor, seed) of each render whose films sum to ``request``'s: one static render when nothing moves (the
    kernel without any time dependence), else one per sub-frame of its time window (1 when only the camera
    moves), the moving targets placed at the sub-frame's middle while it renders (and back at 0 after)."""
    rq = request
    if rq.time is None:
        yield render.make_sensor(mi, rq.lens, rq.R, rq.t, rq.bands, rq.spp, rq.sampler, rq.irradiance_weight,
                                 unit_m=rq.unit_m), rq.seed
        return
    moving = any(any(tg.get("velocity_m_per_s", (0.0, 0.0, 0.0))) for tg in targets)
    scene_dict = {"targets": targets}
    if moving and scene_params is None:
        scene_params = mi.traverse(scene)
    for k, window in enumerate(rq.time.shutter.subframe_windows(rq.time.subframes)):
        if moving:
            scene_builder.place_targets(mi, scene_params, scene_dict, 0.5 * (window[0] + window[1]))
        yield (render.make_sensor(mi, rq.lens, rq.R, rq.t, rq.bands, rq.spp, rq.sampler, rq.irradiance_weight,
                                  motion=plugin_properties(rq.time.camera_motion, rq.time.shutter, window),
                                  unit_m=rq.unit_m), rq.seed if k == 0 else (rq.seed + 7919 * k) & 0x7FFFFFFF)
    if moving:
        scene_builder.place_targets(mi, scene_params, scene_dict, 0.0)


def render_view(mi, scene, request: keys.FilmRequest, targets: list[dict], scene_params=None):
    """The film [H, W, C] of ``request`` in ``scene`` (whose camsim targets are ``targets``, as the scene was built
    from): the sum of its renders (``_sensors``)."""
    total = None
    for sensor, seed in _sensors(mi, scene, request, targets, scene_params):
        film = render.render(mi, scene, sensor, seed)
        total = film if total is None else total + film
    return total


def render_view_pixels(mi, scene, request: keys.FilmRequest, targets: list[dict], pixels, scene_params=None):
    """The film values [len(pixels), C] of the flat pixel indices ``pixels`` of ``request`` (``render_view`` on
    those pixels only: ``renderer.wavefront``)."""
    from camsim.renderer import wavefront

    total = None
    for sensor, seed in _sensors(mi, scene, request, targets, scene_params):
        part = wavefront.render_pixels(mi, scene, sensor, pixels, request.spp, seed)
        total = part if total is None else total + part
    return total


def variant_of(cfg: cfgmod.Config) -> str:
    """The Mitsuba variant ``cfg``'s renders run on in this process (``render.variant: auto`` resolved), for the
    resolved config a command writes."""
    from camsim.renderer import variant

    return variant.select(cfg.render.variant).variant()


def build_scene(mi, asm: Assembly):
    """The Mitsuba scene of an assembly's targets and light, tabulated on its wavelength grid, inside the user's
    loaded scene (``asm.user``, ``renderer.user_scene.load``) for a config with a scene: block."""
    parts, integrator = keys.scene_parts(asm.cfg)
    user = None if asm.user is None else asm.user.scene
    return scene_builder.build(mi, parts, asm.colour.wavelengths, integrator, user, keys.unit_m(asm.cfg))


def meter_scale(mi, cfg: cfgmod.Config, user, wavelengths_nm) -> tuple[float, dict | None]:
    """(factor every render is multiplied by, the meter's record): scene.emitters.scale, or the ratio of the
    requested to the measured illuminance at scene.emitters.meter (radiance is linear in every light's
    emission, so scaling the film is scaling every light). 1 and None without a scene."""
    if cfg.scene is None:
        return 1.0, None
    em = cfg.scene.emitters
    if em.meter is None:
        return (em.scale if em.scale is not None else 1.0), None
    from camsim.renderer import user_scene

    parts, integrator = keys.scene_parts(cfg)
    extra = scene_builder.entries(mi, parts, wavelengths_nm)
    measured = user_scene.meter_lux(mi, user, extra, cfg.scene.unit_m, em.meter.position_m, em.meter.normal,
                                    integrator, wavelengths_nm, seed=seeds.render_seed(cfg.seed, 999_983))
    if not measured > 0:
        raise cfg.error(("scene", "emitters", "meter"), f"the meter at {list(em.meter.position_m)} m facing "
                        f"{list(em.meter.normal)} sees no light (it reads {measured:.3g} lux); move or turn it")
    scale = em.meter.illuminance_lux / measured
    return scale, {"requested_lux": em.meter.illuminance_lux, "measured_unscaled_lux": measured, "scale": scale}


def channel_rate_e_per_s(sensor, lens, integrals, band_scale) -> np.ndarray:
    """Expected signal electrons per second of every channel at every pixel [H, W, C] (the camera equation)."""
    return radiometry.mean_electrons(integrals, band_scale, lens.irradiance_factor,
                                     radiometry.pixel_area_m2(*sensor.pixel_pitch_m), 1.0)


def signal_rate_e_per_s(sensor, lens, integrals, band_scale) -> np.ndarray:
    """Expected signal electrons per second that each pixel records (through the CFA) [H, W]."""
    rate = channel_rate_e_per_s(sensor, lens, integrals, band_scale)
    return rate.mean(axis=2) if sensor.cfa_pattern is None else mosaic(rate, sensor.cfa_pattern,
                                                                       sensor.channel_names)


def expected_charge_e(sensor, lens, integrals, band_scale, exposure_time_s) -> np.ndarray:
    """Expected collected charge (signal + dark at the sensor's temperature) per pixel [H, W], before noise and
    clipping."""
    dark = sensor.dark_current_at_temperature_e_per_s * exposure_time_s
    return signal_rate_e_per_s(sensor, lens, integrals, band_scale) * exposure_time_s + dark


def auto_exposure_time(cfg: cfgmod.Config, sensor, lens, integrals, band_scale) -> float:
    ae = cfg.sensor.auto_exposure
    kw = {"percentile": ae.percentile} if ae.mode == "percentile" else (
        {"sigma_fraction": ae.centre_sigma_fraction} if ae.mode == "centre_weighted" else {})
    return exposure_math.auto_exposure_time(signal_rate_e_per_s(sensor, lens, integrals, band_scale),
                                            sensor.full_well_e, ae.mode, ae.target_fraction, ae.max_exposure_time_s,
                                            **kw)


def exposure_record(cfg: cfgmod.Config, lens, sensor, film, band_scale, exposure_time_s, R, t) -> dict:
    shutter = keys.shutter_of(cfg, exposure_time_s)
    cam_motion = keys.camera_motion_of(cfg, R, t, exposure_time_s)
    charge = expected_charge_e(sensor, lens, film, band_scale, exposure_time_s)
    return {
        "f_number": lens.f_number, "exposure_time_s": exposure_time_s, "iso": sensor.iso,
        "ev": float(exposure_math.exposure_value(lens.f_number, exposure_time_s)),
        "auto_exposure": None if cfg.sensor.auto_exposure is None else cfg.sensor.auto_exposure.mode,
        "shutter": shutter.kind, "line_time_s": shutter.line_time_s, "frame_span_s": shutter.frame_span_s,
        "camera_velocity_m_per_s": list(cam_motion.linear_velocity_m_per_s),
        "camera_angular_velocity_rad_per_s": list(cam_motion.angular_velocity_rad_per_s),
        "mean_charge_e": float(charge.mean()),
        "clipped_fraction": exposure_math.clipped_fraction(charge, sensor.full_well_e, sensor.gain_dn_per_e,
                                                           sensor.black_level_dn, sensor.white_level_dn),
    }


@dataclass
class Camera:
    """An assembly with its Mitsuba scene: renders (honouring render.spp, the noise budget's two passes and
    spp: auto), diffraction, auto exposure and the sensor, for any lens setting and pose.

    ``noise`` collects the render-noise record: the spp used, and per rendered film the ratio of render variance
    to photon shot-noise variance at mid-grey (``camsim.noise_budget``), or with spp: auto the allocation's
    record (``camsim.adaptive``) and its median ratio at each pixel's own signal."""

    asm: Assembly
    mi: object
    scene: object
    scene_params: object = None
    spp: int | None = None
    noise: dict = field(default_factory=dict)
    emission_scale: float = 1.0   # every render times this (scene.emitters: meter or scale)
    meter: dict | None = None     # the lux meter's record
    store: object = None          # camsim.cache.Stores: renders looked up and kept by their render key
    _scene_key: dict | None = None
    samples: int = 0              # camera rays drawn by film renders (throughput: samples / render_s)
    render_s: float = 0.0         # seconds spent drawing them (renders from the cache take none)
    last_adaptive: object = None  # the last spp: auto film's camsim.adaptive.AdaptiveFilm (spp map, halves)

    def count_render(self, started: float, rays: int) -> None:
        """A fresh render begun at ``started`` (time.perf_counter()) that drew ``rays`` camera rays: its seconds
        and rays join the throughput (render_s, samples)."""
        self.render_s += time.perf_counter() - started
        self.samples += int(rays)

    @classmethod
    def create(cls, asm: Assembly, store=None) -> "Camera":
        """``store``: a ``camsim.cache.Stores`` that renders are looked up in and kept in (None: render all)."""
        from camsim.renderer import variant

        mi = variant.select(asm.cfg.render.variant)
        user = None if asm.user is None else asm.user.scene
        scene = build_scene(mi, asm)
        camera = cls(asm, mi, scene, mi.traverse(scene) if keys.moving_targets(asm.cfg) else None, store=store)
        camera.emission_scale, camera.meter = camera._cached(
            lambda: meter_scale(mi, asm.cfg, user, asm.colour.wavelengths), asm.cfg.scene is not None
            and asm.cfg.scene.emitters.meter is not None)
        if asm.cfg.render.spp != "auto":
            camera.spp = asm.cfg.render.spp
            camera.noise["spp"] = camera.spp
        return camera

    @property
    def cfg(self) -> cfgmod.Config:
        return self.asm.cfg

    @property
    def unit_m(self) -> float:
        """Metres per unit of the scene rendered (1 for the targets alone)."""
        return keys.unit_m(self.cfg)

    @property
    def budget(self) -> bool:
        """Two passes for a fixed spp (spp: auto has its own: ``adaptive_film``)."""
        return self.cfg.render.noise_budget is not False

    @property
    def mid_grey_e(self) -> float:
        return noise_budget.MID_GREY_FRACTION * self.asm.sensor.full_well_e

    def render_key_of(self, kind: str, **parts) -> str:
        """The render cache's key (``camsim.keys``) of a ``kind`` of render with its own ``parts``."""
        if self._scene_key is None:
            self._scene_key = keys.scene_key(self.mi, self.asm)
        return cache.digest({"kind": kind, "scene": self._scene_key, **parts})

    def _cached(self, make, wanted: bool = True):
        """(emission scale, meter record) from the store, else made by ``make`` and stored."""
        if self.store is None or not wanted:
            return make()
        key = self.render_key_of("meter", meter=self.cfg.scene.emitters.model_dump(mode="json"),
                                 seed=seeds.render_seed(self.cfg.seed, 999_983))
        hit = self.store.get(key)
        if hit is not None:
            return float(hit["scale"][()]), json.loads(hit["record"].tobytes().decode())
        scale, record = make()
        self.store.put(key, {"scale": np.array(scale, dtype=np.float64),
                             "record": np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)})
        return scale, record

    def render_pass(self, lens, R, t, spp: int, seed: int, exposure_time_s: float, bands=None,
                    irradiance_weight: bool = True):
        """One render of ``spp`` samples (no noise budget): the film [H, W, C]; from the render cache when
        ``store`` holds it."""
        request = keys.film_request(self.cfg, lens, R, t, bands or self.asm.colour.bands, spp, seed,
                                    exposure_time_s, irradiance_weight)
        key = film = None
        if self.store is not None:
            key = self.render_key_of("film", request=request)
            hit = self.store.get(key)
            film = None if hit is None else hit["film"]
        if film is None:
            t0 = time.perf_counter()
            film = render_view(self.mi, self.scene, request, keys.scene_parts(self.cfg)[0]["targets"],
                               self.scene_params)
            self.count_render(t0, int(spp) * lens.resolution[0] * lens.resolution[1])
            if key is not None:
                self.store.put(key, {"film": film})
        return film if self.emission_scale == 1.0 else film * np.float32(self.emission_scale)

    def truth_maps(self, lens, R, t) -> dict:
        """Per-pixel truth of one view (``renderer.truth_maps``), from the store when it holds them."""
        from camsim.renderer import truth_maps

        if self.store is None:
            return truth_maps.truth_maps(self.mi, self.scene, lens, R, t, self.unit_m)
        key = self.render_key_of("truth", lens=dataclasses.asdict(lens), R=np.asarray(R, dtype=np.float64),
                                 t=np.asarray(t, dtype=np.float64), unit_m=self.unit_m)
        hit = self.store.get(key)
        if hit is None:
            hit = truth_maps.truth_maps(self.mi, self.scene, lens, R, t, self.unit_m)
            self.store.put(key, hit)
        return hit

    def brightest_luminance(self, lens, R, t, seed: int, exposure_time_s: float) -> float:
        """The brightest luminance the view sees, cd/m^2: the 99.9th percentile of a 16-spp radiance render
        weighted by K_m V(lambda) at about 160 px across (a scene's light is only known once it renders)."""
        from camsim.optics import spectra

        w, h = lens.resolution
        f = max(1, round(w / 160))
        small = dataclasses.replace(lens, resolution=(max(1, w // f), max(1, h // f)),
                           pixel_pitch_m=(lens.pixel_pitch_m[0] * w / max(1, w // f),
                                          lens.pixel_pitch_m[1] * h / max(1, h // f)),
                           principal_point_offset_px=(0.0, 0.0))
        wl = self.asm.colour.wavelengths
        band = [(wl, 683.002 * spectra.photopic_efficiency(wl))]
        film = self.render_pass(small, R, t, 16, seed ^ 0x1F1F1F, exposure_time_s, bands=band,
                                irradiance_weight=False)
        return float(np.percentile(film, 99.9))

    def _passes(self, lens, R, t, seed, exposure_time_s):
        return lambda n, k: self.render_pass(lens, R, t, n, seed ^ (PASS_SEED_STRIDE * k), exposure_time_s)

    def film(self, lens, R, t, seed: int, exposure_time_s: float, label: str | None = None, corners_px=None,
             preview=None):
        """The channel film of one exposure, undiffracted: render.spp samples, as two passes whose difference
        measures the render noise when the budget is on (recorded under ``label``); spp: auto samples each pixel
        as its shot noise needs (``adaptive_film``; ``corners_px``: a calibration board's corners; ``preview``:
        the pixels nothing is measured on)."""
        if self.cfg.render.spp == "auto":
            return self.adaptive_film(lens, R, t, seed, exposure_time_s, label, corners_px, preview).film
        self.noise["sampler"] = keys.sampler_of(self.cfg, self.spp // noise_budget.PASSES if self.budget else self.spp)
        self.noise["alpha2"] = self.cfg.render.budget_fraction
        if not self.budget:
            return self.render_pass(lens, R, t, self.spp, seed, exposure_time_s)
        film, _, ratio, ratio_mean = noise_budget.render_with_budget(self._passes(lens, R, t, seed, exposure_time_s),
                                                                     self.spp, self.mid_grey_e)
        if label is not None:
            self.noise.setdefault("ratio_per_view", {})[label] = ratio
            self.noise.setdefault("ratio_incl_edges_per_view", {})[label] = ratio_mean
        return film

    def _electrons_per_unit(self, lens, exposure_time_s):
        """k [C]: expected electrons per unit of film value in each channel, at ``exposure_time_s`` or, with auto
        exposure, at the time it meters from the pilot's film (the sensor's camera equation is linear)."""
        sensor, band_scale = self.asm.sensor, self.asm.colour.band_scale

        def k_of(pilot_mean):
            t_exp = exposure_time_s
            if self.cfg.sensor.auto_exposure is not None:
                t_exp = auto_exposure_time(self.cfg, sensor, lens, pilot_mean.astype(np.float32), band_scale)
            eye = np.eye(pilot_mean.shape[-1])[:, None, :]
            return np.diagonal(channel_rate_e_per_s(sensor, lens, eye, band_scale)[:, 0, :]) * t_exp
        return k_of

    def _channel_map(self, lens):
        """[H, W] the channel index each pixel records through the CFA, None without one."""
        names = self.asm.sensor.channel_names
        if self.asm.sensor.cfa_pattern is None or self.asm.colour.to_rgb is not None:
            return None
        w, h = lens.resolution
        return mosaic(np.broadcast_to(np.arange(len(names), dtype=np.int64), (h, w, len(names))),
                      self.asm.sensor.cfa_pattern, names)

    def adaptive_film(self, lens, R, t, seed: int, exposure_time_s: float, label: str | None = None,
                      corners_px=None, preview=None):
        """``camsim.adaptive.AdaptiveFilm`` of one exposure (spp: auto), from the render cache when it holds it;
        its record goes into ``noise`` under ``label``. Pixels within CORNER_RADIUS_PX of ``corners_px`` (a
        calibration board's projected inner corners, [N, 2]) may take up to render.corner_max_spp samples, the
        others up to render.max_spp; ``preview`` [H, W] bool: pixels nothing is measured on, render.min_spp
        samples per pixel in blocks (``adaptive.render``)."""
        cfg = self.cfg
        alpha2, rc = cfg.render.budget_fraction, cfg.render
        w, h = lens.resolution
        cap_map = None
        if corners_px is not None and rc.corner_max_spp not in (None, rc.max_spp):
            cap_map = adaptive.corner_caps((h, w), corners_px, CORNER_RADIUS_PX, rc.max_spp, rc.corner_max_spp)
        request = keys.film_request(cfg, lens, R, t, self.asm.colour.bands, 0, seed, exposure_time_s)
        least = render.MULTIJITTER_MIN[render.dimensions_read(cfg.integrator, cfg.area_lights)]
        square = keys.sampler_of(cfg, least) != "independent"
        n0 = adaptive.base_pass("multijitter" if square else "independent", least if square else 1, rc.min_spp)
        k_of = self._electrons_per_unit(lens, exposure_time_s)
        # What the allocation depends on besides the film request: the electrons per film unit (with auto
        # exposure, the metering that sets them from the pilot), what each pixel records, the caps.
        electrons = cfg.sensor.model_dump(mode="json") if cfg.sensor.auto_exposure is not None else \
            np.asarray(k_of(np.zeros((1, 1, len(self.asm.sensor.channel_names)))), dtype=np.float64)
        settings = {"alpha2": alpha2, "n0": n0, "max_spp": rc.max_spp, "method": adaptive.METHOD,
                    "cfa": self.asm.sensor.cfa_pattern, "channels": list(self.asm.sensor.channel_names),
                    "electrons": electrons, "caps": None if cap_map is None else cache.digest(cap_map)}
        if preview is not None:  # only then: the keys of films without one stay as they were
            settings["preview"] = [cache.digest(np.asarray(preview, bool)), rc.min_spp, adaptive.PREVIEW_BLOCK]
        key = None
        if self.store is not None:
            key = self.render_key_of("adaptive", request=request, settings=settings)
            hit = self.store.get(key)
            if hit is not None:
                result = adaptive.AdaptiveFilm(hit["film"], hit["half_a"], hit["half_b"], hit["spp"], hit["ratio"],
                                               json.loads(hit["record"].tobytes().decode()))
                return self._record_adaptive(result, label)
        targets = keys.scene_parts(cfg)[0]["targets"]
        scale = np.float32(self.emission_scale)

        def render_pixels(pixels, spp, pass_seed):
            rq = dataclasses.replace(request, spp=int(spp), seed=int(pass_seed), sampler=keys.sampler_of(cfg, spp))
            values = render_view_pixels(self.mi, self.scene, rq, targets, pixels, self.scene_params)
            return values if scale == 1.0 else values * scale

        t0 = time.perf_counter()
        result = adaptive.render(render_pixels, (h, w), k_of, alpha2, n0, rc.max_spp,
                                 lambda name: seeds.pass_seed(seed, name), self._channel_map(lens), square, cap_map,
                                 preview, rc.min_spp)
        self.count_render(t0, result.record["samples"] + result.record["pilot_samples"])
        if key is not None:
            self.store.put(key, {"film": result.film, "half_a": result.half_a, "half_b": result.half_b,
                                 "spp": result.spp_map, "ratio": result.ratio_map,
                                 "record": np.frombuffer(json.dumps(result.record).encode(), dtype=np.uint8)})
        return self._record_adaptive(result, label)

    def _record_adaptive(self, result, label):
        self.noise["spp"] = "auto"
        self.noise["sampler"] = keys.sampler_of(self.cfg, result.record["base_pass_spp"])
        self.noise["alpha2"] = result.record["alpha2"]
        if label is not None:
            self.noise.setdefault("adaptive_per_view", {})[label] = result.record
            self.noise.setdefault("ratio_per_view", {})[label] = result.record["ratio_median"]
        self.last_adaptive = result
        return result

    def diffracted(self, lens, film):
        """``film`` convolved with each channel's Airy PSF when ``camera.diffraction`` is on."""
        if not self.cfg.camera.diffraction:
            return film
        return diffraction.apply_to_channels(self.cfg, lens, film, self.asm.colour.wavelengths,
                                             self.asm.colour.band_weights)

    def capture(self, lens, R, t, seed: int, label: str | None = None, corners_px=None):
        """(film, exposure time, exposure record) of one view: render, meter (auto exposure; a second render at
        the chosen time when time matters), and EV, shutter and clipping for the record; ``corners_px``: a
        calibration board's projected corners (spp: auto samples them up to render.corner_max_spp)."""
        cfg, sensor, band_scale = self.cfg, self.asm.sensor, self.asm.colour.band_scale
        t_exp = cfg.sensor.exposure_time_s
        film = self.diffracted(lens, self.film(lens, R, t, seed, t_exp, label, corners_px))
        if cfg.sensor.auto_exposure is not None:
            t_exp = auto_exposure_time(cfg, sensor, lens, film, band_scale)
            if keys.time_matters(cfg):
                film = self.diffracted(lens, self.film(lens, R, t, seed, t_exp, label, corners_px))
        return film, t_exp, exposure_record(cfg, lens, sensor, film, band_scale, t_exp, R, t)

    def cube(self, lens, R, t, view_index: int, exposure_time_s: float):
        """The spectral radiance cube of one view, time-averaged over the same exposure as the channel film (with
        ``camera.diffraction``, each band convolved with its own Airy PSF)."""
        cc = self.cfg.render.spectral_cube
        _, bands = render.spectral_cube_bands(cc.range_nm, cc.bands)
        cube = self.render_pass(lens, R, t, cc.spp, seeds.render_seed(self.cfg.seed, view_index) ^ 0x5A5A5A5,
                                exposure_time_s, bands=bands, irradiance_weight=False)
        if not self.cfg.camera.diffraction:
            return cube
        from camsim.optics import spectra

        return diffraction.apply_to_cube(self.cfg, lens, cube, spectra.box_bands(cc.range_nm, cc.bands)[1],
                                         self.asm.colour.wavelengths)

    def expose(self, film, lens, exposure_time_s: float, rng, iso: float | None = None, keep_electrons_mean=True,
               threads=None):
        """RawFrame of ``film`` through the sensor (at ``iso``, default the configured one)."""
        sensor = self.asm.sensor if iso is None else dataclasses.replace(self.asm.sensor, iso=iso)
        return sensor.expose(film, self.asm.colour.band_scale, lens.irradiance_factor, exposure_time_s, rng,
                             keep_electrons_mean=keep_electrons_mean, threads=threads)
