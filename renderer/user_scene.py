"""A user's Mitsuba 3 scene (an XML file or ``mi.cornell_box()``) with camsim's camera in it.

camsim keeps the scene's geometry, materials and lights and replaces its sensor, film, sampler and integrator by
its own. Lengths: the scene is in its own units, ``unit_m`` metres each; camsim's camera and targets are in
metres and are mapped into the scene by the scale 1 / unit_m (``to_scene``), so the lens, the focus and the
pixel geometry keep their physical values. Radiance does not depend on the length unit (W m^-2 sr^-1 nm^-1 per
scene-unit area and per metre area alike, as camsim's films are ratios of radiance), so only lights defined by
intensity (points, spots) change with the unit; ``emitters.meter`` calibrates all of them against a lux meter.
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from camsim.optics import motion
from camsim.optics import spectra as spectra_math

from . import spectra

MAX_EXTENT_M = 5000.0  # a scene wider than this (in metres, at its unit_m) has the wrong unit
FLOAT32_EPS = float(np.finfo(np.float32).eps)  # Mitsuba's geometry is float32
METER_SPP = 65536
KM_LM_PER_W = 683.002  # luminous efficacy at 555 nm (CIE)


class SceneError(ValueError):
    """A scene file that cannot be used (the message names the file and what is wrong)."""


def to_scene(unit_m: float) -> np.ndarray:
    """4x4 map from metres to scene units."""
    return np.diag([1.0 / unit_m, 1.0 / unit_m, 1.0 / unit_m, 1.0])


@dataclass(frozen=True)
class UserScene:
    """A user's scene as Mitsuba loaded it: the scene, the SHA-256 of what was loaded (``digest``: every parsed
    node's plugin, id and properties after ``$parameter`` substitution and includes, and the bytes of every file
    the loader read, XML included) and those files' paths."""

    scene: object
    digest: str
    files: tuple[str, ...]


def load(mi, file: str | None, builtin: str | None, spec: dict | None = None) -> UserScene:
    """The user's scene (an XML file, a builtin, or a mi.load_dict ``spec``) loaded the way ``mi.load_file`` and
    ``mi.load_dict`` load it (parse, transform, instantiate, with the XML's folder first on a copy of the file
    resolver), with one difference: meshes are not merged, so every shape keeps its own id and bounding box
    (merging gives the scene's shapes one id and an invalid box). The digest is taken from the parser's own state
    and the files its resolver finds, the same ones the instantiation then reads: it is what was rendered, not a
    reading of the XML of camsim's own. SceneError with Mitsuba's own reason (file and line) when it cannot load."""
    parser = mi.parser
    config = parser.ParserConfig(mi.variant())
    config.merge_meshes = False
    if builtin == "cornell_box":
        source, spec = "scene.builtin", mi.cornell_box()
    elif spec is not None:
        source = "mitsuba_dict"
    else:
        source = str(Path(file))
    previous = mi.file_resolver()
    resolver = mi.FileResolver(previous)
    if spec is None:
        resolver.prepend(str(Path(file).absolute().parent))
    mi.set_file_resolver(resolver)
    try:
        state = parser.parse_dict(config, spec) if spec is not None else parser.parse_file(config, str(file))
        parser.transform_all(config, state)
        digest, files = _loaded_digest(mi, state, resolver)
        scene = parser.instantiate(config, state)
    except Exception as exc:  # noqa: BLE001 - Mitsuba raises RuntimeError or TypeError with its reason
        raise SceneError(f"{source}: {_mitsuba_reason(exc)}") from None
    finally:
        mi.set_file_resolver(previous)
    return UserScene(scene, digest, files)


def _loaded_digest(mi, state, resolver) -> tuple[str, tuple[str, ...]]:
    """(SHA-256 over the nodes reachable from the parser state's root and the bytes of every file they name,
    those files). A node is hashed from its type, plugin, id and every property in name order; a reference by
    its node's hash (so a merged node counts wherever it is used); a string property that the resolver finds as a
    file by the file's path and bytes; the parsed XML files by their bytes."""
    Type = mi.Properties.Type
    memo: dict[int, str] = {}
    files: dict[str, str] = {}

    def file_entry(path: Path) -> list:
        key = str(path)
        if key not in files:
            files[key] = hashlib.sha256(path.read_bytes()).hexdigest()
        return [key, files[key]]

    def node(index: int) -> str:
        if index in memo:
            return memo[index]
        memo[index] = "cycle"  # the parser refuses cycles; this only keeps a broken state from recursing
        props = state.nodes[index].props
        items = []
        for name in sorted(props.keys()):
            kind, value = props.type(name), props[name]
            if kind == Type.ResolvedReference:
                value = ["node", node(value.index())]
            elif kind == Type.Transform:
                value = np.asarray(value.matrix, dtype=np.float64).tolist()
            elif kind == Type.Spectrum:
                value = [list(map(float, value.wavelengths)), list(map(float, value.values))]
            elif kind in (Type.Vector, Type.Color):
                value = [float(v) for v in value]
            elif kind == Type.String:
                found = Path(str(resolver.resolve(value)))
                value = [value, *file_entry(found)] if found.is_file() else value
            elif kind not in (Type.Bool, Type.Integer, Type.Float):
                value = [str(kind), str(value)]
            items.append([name, str(kind), value])
        text = json.dumps([str(state.nodes[index].type), props.plugin_name(), props.id(), items],
                          separators=(",", ":"))
        memo[index] = hashlib.sha256(text.encode()).hexdigest()
        return memo[index]

    root = node(0)
    for parsed in state.files:
        file_entry(Path(str(parsed)).absolute())
    listed = sorted(files)
    digest = hashlib.sha256(json.dumps([root, [[f, files[f]] for f in listed]]).encode()).hexdigest()
    return digest, tuple(listed)


def _is_transform(value) -> bool:
    return "Transform" in type(value).__name__  # mi.ScalarTransform4f, AffineTransform4f, ...


def _numbers(value) -> np.ndarray | None:
    """A traversed parameter's numbers (float64), None for what is not numeric (flags, transforms, text)."""
    if isinstance(value, bool) or _is_transform(value):
        return None
    try:
        return np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        return None


def _named(kind: str, name: str) -> str:
    if name and not re.fullmatch(r"object_\d+", name):
        return f"{kind} {name!r}"
    return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind} without an id"


def _key_text(key: str) -> str:
    """A traversed parameter's key for a message: Mitsuba names an object without an id by its address."""
    m = re.fullmatch(r"object_\d+\.(.+)", key)
    return key if m is None else f"{m[1]} of an object without an id"


def _emitter_names(scene) -> dict:
    """{emitter: the name messages use}: an area light by its shape's id, another light by its own id."""
    names = {e: _named("emitter", e.id()) for e in scene.emitters()}
    for shape in scene.shapes():
        if shape.emitter() is not None:
            names[shape.emitter()] = f"the area light of {_named('shape', shape.id())}"
    return names


# The parameters that scale what an emitter emits (Mitsuba's names: radiance, irradiance, intensity; an envmap's
# data and scale); Float-valued ones are spectra values or factors, never an RGB upsampling's coefficients.
_EMISSION = ("radiance", "irradiance", "intensity", "data", "scale")


def _is_float(value) -> bool:
    """A spectrum's values, a one-channel bitmap's texels or a factor; not an RGB's upsampling coefficients (a
    Color3f, or the three channels of an RGB bitmap, which a spectral variant stores as coefficients)."""
    name = type(value).__name__
    return name in ("Float", "float") or (name == "TensorXf" and (len(value.shape) < 3 or value.shape[-1] == 1))


def _emission(mi, emitter) -> dict[str, np.ndarray]:
    params = mi.traverse(emitter)
    return {key: _numbers(params[key]) for key in params.keys() if key.split(".")[0] in _EMISSION
            and not key.endswith(("wavelengths", "range")) and _is_float(params[key])}


def check_values(mi, scene, source: str) -> None:
    """SceneError for numbers a scene cannot render with, found in what Mitsuba loaded (``mi.traverse``): a NaN or
    infinite parameter (a film of NaN ends the sensor stage), a negative emission or reflectance (light is never
    negative; an RGB's upsampling coefficients, which may be, are not looked at), a to_world transform that is
    not finite or singular (a scale of 0, a matrix of rank below 3: float32 cannot invert it; the smallest
    singular value at most FLOAT32_EPS of the largest) and a shape of no area."""
    params = mi.traverse(scene)
    for key in params.keys():
        value = params[key]
        if _is_transform(value):
            m = np.asarray(value.matrix, dtype=np.float64)
            n = int(round(math.sqrt(m.size)))
            m = m.reshape(n, n)  # 4x4 in 3-D, 3x3 for a texture's 2-D to_uv
            s = np.linalg.svd(m[:-1, :-1], compute_uv=False) if np.all(np.isfinite(m)) else None
            if s is None or not s[-1] > FLOAT32_EPS * s[0]:
                raise SceneError(f"{source}: {_key_text(key)} is a singular or non-finite transform (a scale of 0 "
                                 f"or a matrix of rank below 3 flattens the object; singular values "
                                 f"{'not finite' if s is None else np.round(s, 6).tolist()})")
            continue
        numbers = _numbers(value)
        if numbers is not None and not np.all(np.isfinite(numbers)):
            bad = numbers[~np.isfinite(numbers)][0]
            raise SceneError(f"{source}: {_key_text(key)} holds {bad} (every number of a scene must be finite)")
        if numbers is not None and re.search(r"(reflectance|transmittance|base_color)\.(value|values|data)$", key) \
                and _is_float(value) and np.any(numbers < 0):
            raise SceneError(f"{source}: {_key_text(key)} is {numbers.min():g}; a reflectance is never negative")
    names = _emitter_names(scene)
    for emitter in scene.emitters():
        for key, numbers in _emission(mi, emitter).items():
            if np.any(numbers < 0):
                raise SceneError(f"{source}: {names[emitter]}: {key} is {numbers.min():g}; emitted light is never "
                                 "negative")
    for shape in scene.shapes():
        try:
            area = float(np.ravel(shape.surface_area())[0])
        except RuntimeError:  # an instance: Mitsuba has no area for it (its shapes were checked above)
            continue
        if not area > 0:
            raise SceneError(f"{source}: {_named('shape', shape.id())} has surface area {area:g}: a zero scale or "
                             "radius collapses it (it would render as nothing and has no truth)")


def dark_emitters(mi, scene) -> list[str]:
    """Names of the scene's emitters that emit nothing: every emission value 0, or an emission scale of 0."""
    names, out = _emitter_names(scene), []
    for emitter in scene.emitters():
        emission = _emission(mi, emitter)
        if emission and (any(not v.any() for k, v in emission.items() if k.split(".")[-1] == "scale")
                         or not any(v.any() for v in emission.values())):
            out.append(names[emitter])
    return out


def _mitsuba_reason(exc: Exception) -> str:
    text = " ".join(str(exc).split())
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    return text[:400] or type(exc).__name__


def composed(mi, user, extra: dict, unit_m: float, integrator: dict):
    """The scene camsim renders: the user's shapes (with their area lights) and other lights, ``extra`` (camsim's
    targets and light as Mitsuba dict entries, in metres: moved into scene units here) and ``integrator``."""
    spec = {"type": "scene", "integrator": integrator}
    # Mitsuba lists a loaded scene's shapes in an order that changes from load to load: sorted here (and keyed
    # by their own ids, which the dict keys replace), the composed scene and its truth maps are the same each run.
    shapes = user.shapes()
    for rank, i in enumerate(ordered_shapes(shapes)):
        name = shapes[i].id()
        key = name if name and name not in spec and name not in extra else f"user_shape_{rank}"
        spec[key] = shapes[i]
    emitters = [e for e in user.emitters() if not mi.has_flag(e.flags(), mi.EmitterFlags.Surface)]
    for i in sorted(range(len(emitters)), key=lambda i: emitters[i].id()):  # area lights come with their shapes
        spec[f"user_emitter_{i}"] = emitters[i]
    scale = to_scene(unit_m)
    for key, entry in extra.items():
        if isinstance(entry, dict) and "to_world" in entry:
            entry = {**entry, "to_world": mi.ScalarTransform4f(scale) @ entry["to_world"]}
        spec[key] = entry
    return mi.load_dict(spec)


def ordered_shapes(shapes) -> list[int]:
    """Positions of ``shapes`` sorted by (id, bounding box): the same for every load of one scene."""
    def key(i):
        box = shapes[i].bbox()
        return (shapes[i].id(), tuple(float(v) for v in box.min), tuple(float(v) for v in box.max))

    return sorted(range(len(shapes)), key=key)


def extent_m(scene, unit_m: float) -> float:
    """The largest side of the scene's bounding box (its finite shapes), metres."""
    box = scene.bbox()
    if not box.valid():  # no shape with a finite extent (lights only): nothing to measure
        return 0.0
    size = np.array(box.max) - np.array(box.min)
    return float(np.max(size)) * unit_m if np.all(np.isfinite(size)) else math.inf


def check_extent(scene, unit_m: float, source: str) -> None:
    size = extent_m(scene, unit_m)
    if not size <= MAX_EXTENT_M:
        raise SceneError(f"{source}: the scene is {size:.4g} m across at scene.unit_m = {unit_m:g} (more than "
                         f"{MAX_EXTENT_M:g} m); is unit_m the length of one scene unit in metres?")


def sensor_pose(mi, user, unit_m: float):
    """(R, t) in metres (OpenCV extrinsics) of the scene's first sensor, and its focus distance in metres when the
    scene sets one (a thinlens sensor), else None. None for a scene without a sensor."""
    sensors = user.sensors()
    if not sensors:
        return None
    m = np.array(sensors[0].world_transform().matrix, dtype=np.float64).reshape(4, 4)
    rot = m[:3, :3]
    scale = np.cbrt(abs(np.linalg.det(rot)))
    cv_to_world = rot / scale @ np.diag([-1.0, -1.0, 1.0])  # Mitsuba's camera frame: x left, y up, z forward
    u, _, vt = np.linalg.svd(cv_to_world)
    R = (u @ vt).T
    centre = m[:3, 3] * unit_m
    focus = None
    params = mi.traverse(sensors[0])
    for key in params.keys():
        if key.endswith("focus_distance"):
            focus = float(np.ravel(params[key])[0]) * unit_m
    return R, -R @ centre, focus


def meter_lux(mi, user, extra: dict, unit_m: float, position_m, normal, integrator: dict,
              wavelengths_nm: np.ndarray, seed: int = 0) -> float:
    """Illuminance [lux] a lux meter at ``position_m`` facing ``normal`` reads in the scene: a white Lambertian
    disk of 1 mm there (reflectance 1) seen by Mitsuba's ``radiancemeter`` from 0.1 mm in front, its film weighted
    by K_m V(lambda). A perfect diffuser lit by E reflects L = E / pi, so E_v = pi x the film value. (Mitsuba's
    ``irradiancemeter`` only gathers light its rays reach, so it never sees point, spot or distant lights; the
    disk is lit by the integrator's light sampling, every kind of light included.)"""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    # The rotation taking the disk's +z to n (about z x n; a half turn about x when n is -z).
    axis = np.cross([0.0, 0.0, 1.0], n)
    sin_angle = float(np.linalg.norm(axis))
    rotation_vector = axis / sin_angle * math.atan2(sin_angle, n[2]) if sin_angle > 1e-12 else \
        np.array([math.pi if n[2] < 0 else 0.0, 0.0, 0.0])
    rot = motion.rotation_matrix(rotation_vector)
    position = np.asarray(position_m, float) + n * 1e-6
    disk = np.eye(4)
    disk[:3, :3] = rot * 1e-3  # a 1 mm disk (metres here; composed() maps it into scene units)
    disk[:3, 3] = position
    v = KM_LM_PER_W * spectra_math.photopic_efficiency(wavelengths_nm)
    white = {"type": "disk", "to_world": mi.ScalarTransform4f(disk),
             "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 1.0}}}
    scene = composed(mi, user, {**extra, "camsim_meter_disk": white}, unit_m, integrator)
    eye = (position + n * 1e-4) / unit_m  # 0.1 mm in front, looking back at the disk's centre
    # An orthographic view of the disk's middle (0.5 mm square) with one sample in each of METER_SPP pixels, not
    # a radiancemeter's one pixel: Mitsuba adds a pixel's samples with atomics in whatever order its threads run,
    # which changes the last bits from run to run; numpy's mean over the pixels does not.
    side = int(round(math.sqrt(METER_SPP)))
    up = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    view = mi.ScalarTransform4f().look_at(origin=eye.tolist(), target=(eye - n).tolist(), up=up.tolist())
    meter = mi.load_dict({"type": "orthographic", "near_clip": 1e-7 / unit_m, "far_clip": 1e7 / unit_m,
                          "to_world": view @ mi.ScalarTransform4f().scale([0.25e-3 / unit_m, 0.25e-3 / unit_m, 1.0]),
                          "film": {"type": "specfilm", "width": side, "height": side, "rfilter": {"type": "box"},
                                   "component_format": "float32", "band": spectra.to_mitsuba(wavelengths_nm, v)},
                          "sampler": {"type": "independent", "sample_count": 1}})
    value = np.array(mi.render(scene, sensor=meter, seed=seed), dtype=np.float64)
    return math.pi * float(value.mean())
