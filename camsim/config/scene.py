"""The light on the scene: camsim's distant light (illumination), and a Mitsuba 3 scene to put the camera in
(scene: a file, a builtin or a mi.load_dict) with the absolute units of its lights.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_serializer, field_validator, model_validator

from .base import Direction, Place, Strict, config_file

def _plain_data(value):
    """A mi.load_dict entry as YAML/JSON data: a transform as its 4x4 matrix, an array as a list, any other
    object by its type name (the record of a Python-made scene; rebuilding it needs the Python API)."""
    if isinstance(value, dict):
        return {str(k): _plain_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_data(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, "matrix"):
        return {"matrix": np.asarray(value.matrix, dtype=np.float64).reshape(4, 4).tolist()}
    try:
        return np.asarray(value, dtype=np.float64).tolist()
    except (TypeError, ValueError):
        return f"<{type(value).__name__}>"


def _nonzero_vector(vector):
    """A direction or normal: any length but zero."""
    if not math.hypot(*vector) > 1e-9:
        raise ValueError(f"must not be the zero vector; got {list(vector)}")
    return vector


class IlluminationConfig(Strict):
    """A distant light (directional emitter) with a colour-science illuminant spectrum."""

    illuminant: str = Field("D65", description="colour-science illuminant name (D65, A, D50, FL2, ...).")
    illuminance_lux: Annotated[float, Field(ge=0, le=1e6)] = Field(500.0, description="Illuminance on a surface "
                                                                                      "facing the light, lux (0: no "
                                                                                      "light; sunlight ~1e5).")
    direction: Direction = Field((0.0, 0.0, 1.0), description="Direction the light travels, world frame (+z "
                                                                "hits targets that face -z); not zero.")

    @field_validator("illuminant")
    @classmethod
    def _known_illuminant(cls, name):
        import colour

        if name not in colour.SDS_ILLUMINANTS:
            raise ValueError(f"unknown illuminant {name!r}; allowed: colour-science names such as D65, A, D50, "
                             "E, FL2, FL11, LED-B1")
        return name

    @field_validator("illuminance_lux")
    @classmethod
    def _not_vanishing(cls, lux):
        if 0 < lux < 1e-6:
            raise ValueError(f"must be 0 (no light) or at least 1e-6 lux (starlight is 1e-4; the render's float32 "
                             f"spectra vanish below); got {lux:g}")
        return lux

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, direction):
        return _nonzero_vector(direction)


class MeterConfig(Strict):
    """A virtual lux meter: every light in the scene is scaled so that it reads ``illuminance_lux``."""

    position_m: Place = Field(description="Where the meter sits, metres (world frame, as targets and views).")
    normal: Direction = Field(description="The way the meter faces (its receiving side); not zero.")
    illuminance_lux: Annotated[float, Field(gt=0, le=1e6)] = Field(description="What it must read, lux.")

    @field_validator("normal")
    @classmethod
    def _nonzero(cls, normal):
        return _nonzero_vector(normal)


class SceneEmittersConfig(Strict):
    """Absolute radiometry of a scene file's lights (their values are unitless in most files)."""

    meter: MeterConfig | None = Field(None, description="Scale every light so a lux meter reads a given "
                                                        "illuminance (measured in the spectral variant, V(lambda)).")
    scale: Annotated[float, Field(gt=0, le=1e30)] | None = Field(
        None, description="Take the scene's emitted radiance as W m^-2 sr^-1 nm^-1 times this factor.")

    @model_validator(mode="after")
    def _one(self):
        if self.meter is not None and self.scale is not None:
            raise ValueError("give either meter or scale, not both")
        return self


class SceneConfig(Strict):
    """A Mitsuba 3 scene to put the camera in (camsim replaces its sensor, film, sampler and integrator)."""

    file: str | None = Field(None, description="Mitsuba 3 XML scene, relative to the config's folder (its meshes, "
                                               "textures and includes relative to the XML, as Mitsuba does).")
    builtin: Literal["cornell_box"] | None = Field(None, description="A scene Mitsuba ships: cornell_box "
                                                                     "(mi.cornell_box()).")
    mitsuba_dict: dict[str, Any] | None = Field(None, description="A scene in mi.load_dict form ({'type': 'scene', "
                                                                 "...}); from the Python API, where its entries "
                                                                 "may hold Mitsuba objects (transforms).")
    unit_m: Annotated[float, Field(ge=1e-6, le=1e3)] = Field(
        1.0, description="Length of one scene unit, metres (0.01 for a scene in centimetres), from a micrometre to a "
                         "kilometre: camsim's metres become 1 / unit_m scene units in Mitsuba's float32 geometry.")
    camera_from_scene: bool = Field(False, description="Take the view (and the focus distance, when the scene "
                                                       "sets one) from the scene's own sensor instead of views:.")
    emitters: SceneEmittersConfig = Field(SceneEmittersConfig(), description="Absolute units for its lights "
                                                                             "(default: scale 1).")

    @field_validator("file")
    @classmethod
    def _exists(cls, value, info: ValidationInfo):
        return None if value is None else str(config_file(value, info, "scene file"))

    @field_validator("mitsuba_dict")
    @classmethod
    def _scene_dict(cls, value):
        if value is not None and value.get("type") != "scene":
            raise ValueError("a mi.load_dict scene: its 'type' must be 'scene'")
        return value

    @field_serializer("mitsuba_dict")
    def _plain(self, value):
        return None if value is None else _plain_data(value)

    @model_validator(mode="after")
    def _one_source(self):
        if sum(v is not None for v in (self.file, self.builtin, self.mitsuba_dict)) != 1:
            raise ValueError("give one of a scene file:, a builtin: scene or a mitsuba_dict:")
        return self

    @property
    def source(self) -> str:
        """The scene's name in messages and records."""
        return self.file or self.builtin or "mitsuba_dict"
