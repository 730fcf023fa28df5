"""Sensor stage of camsim: band integrals -> irradiance -> electrons -> DN mosaic, and the image pipeline.

Works on numpy arrays and small dataclasses only; never imports the renderer, calibrate or camsim.
"""

from pathlib import Path

PRESETS_DIR = Path(__file__).parent / "presets"  # sensor presets (YAML, every number's source cited in the file)
