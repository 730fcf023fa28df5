"""The scene configuration: pydantic models (defaults, units and limits documented in the JSON Schema), loading
from YAML with errors that name the file, line and key path, and the checks a schema cannot express.

Every number is finite (``.nan`` and ``.inf`` are refused), booleans are not numbers, and every physical quantity
has the range a real camera can have. Files the config names (a sensitivity CSV, a chart correction) resolve
relative to the config's folder. Checks that need the assembled camera are run by ``camsim.assemble``: views in
front of it (``views_of``), the board in view and exposure (``camsim.checks``), memory (``camsim.limits``).

One module per section of the config: ``camera`` (lens, views, motion, rig), ``sensor``, ``scene`` (illumination
and a Mitsuba scene), ``targets``, ``render`` (render, output, pipeline), ``calibration`` (calibration,
flat_field); ``root`` holds the whole ``Config``, ``base`` the strict base model and the document a config was
read from, ``errors`` the messages and ``loader`` the reading, the resolved YAML and the JSON Schema. The names
below are the package's interface.
"""
from __future__ import annotations

from .base import SAFE_NAME, SAFE_NAME_RULE, Documented, Problem, Strict
from .calibration import CalibrationConfig, FlatFieldConfig
from .camera import (CameraConfig, CameraMotionConfig, ChromaticAberrationConfig, DistortionConfig, FNumber,
                     GenerateViews, GlassConfig, MotionConfig, PoseConfig, RigCameraConfig, RigConfig, ViewsConfig,
                     VignettingStopConfig)
from .errors import ConfigError, error_lines, format_loc, located
from .loader import SCHEMA_ID, json_schema, load, non_finite, parse, read_document, resolved_yaml, with_seed
from .render import (IntegratorConfig, OutputConfig, PipelineConfig, RenderConfig, SpectralCubeConfig,
                     read_chart_correction)
from .root import Config
from .scene import IlluminationConfig, MeterConfig, SceneConfig, SceneEmittersConfig
from .sensor import AutoExposureConfig, SensorConfig, ShutterConfig, load_sensor_preset, sensor_presets
from .targets import (AprilGridTarget, CharucoTarget, CheckerboardTarget, ColorCheckerTarget, EdgeTarget,
                      EmitterTarget, Target)

__all__ = [
    "SAFE_NAME", "SAFE_NAME_RULE", "Documented", "Problem", "Strict",
    "CalibrationConfig", "FlatFieldConfig",
    "CameraConfig", "CameraMotionConfig", "ChromaticAberrationConfig", "DistortionConfig", "FNumber", "GenerateViews",
    "GlassConfig", "MotionConfig", "PoseConfig", "RigCameraConfig", "RigConfig", "ViewsConfig", "VignettingStopConfig",
    "ConfigError", "error_lines", "format_loc", "located",
    "SCHEMA_ID", "json_schema", "load", "non_finite", "parse", "read_document", "resolved_yaml", "with_seed",
    "IntegratorConfig", "OutputConfig", "PipelineConfig", "RenderConfig", "SpectralCubeConfig", "read_chart_correction",
    "Config",
    "IlluminationConfig", "MeterConfig", "SceneConfig", "SceneEmittersConfig",
    "AutoExposureConfig", "SensorConfig", "ShutterConfig", "load_sensor_preset", "sensor_presets",
    "AprilGridTarget", "CharucoTarget", "CheckerboardTarget", "ColorCheckerTarget", "EdgeTarget", "EmitterTarget",
    "Target",
]
