"""LibRaw's demosaicing (AHD, DCB, DHT, AAHD, and its VNG/PPG/linear) run through rawpy on an in-memory DNG.

The mosaic is mapped affinely onto the full uint16 range, wrapped in a DNG with black level 0, white level 65535
and unit white balance, and developed by LibRaw in its raw colour space with a linear transfer, no brightening,
no highlight recovery and no flip; the map is undone afterwards. So LibRaw only interpolates: the output is camera
RGB on the input's scale (quantised to 1/65535 of the input's range).
"""

import io

import numpy as np

from . import dng
from .demosaic_bayer import bayer_phases

_ALGORITHMS = {"libraw_ahd": "AHD", "libraw_dcb": "DCB", "libraw_dht": "DHT", "libraw_aahd": "AAHD",
               "libraw_vng": "VNG", "libraw_ppg": "PPG", "libraw_linear": "LINEAR"}
_TOP = 65535


def libraw_demosaic(raw, pattern, method):
    """Demosaic with LibRaw's algorithm for ``method`` (a key of ``_ALGORITHMS``)."""
    import rawpy

    phases = bayer_phases(pattern, method)
    tile = np.empty((2, 2), dtype="<U1")
    for name, (y, x) in phases.items():
        tile[y, x] = name[0]
    dng.check_size(np.shape(raw))
    raw = np.asarray(raw, dtype=np.float32)
    low, high = float(raw.min()), float(raw.max())
    span = (high - low) or 1.0
    quantised = np.rint((raw - low) * np.float32(_TOP / span)).astype(np.uint16)
    data = dng.encode_dng(quantised, tile, 0, _TOP, as_shot_neutral=(1.0, 1.0, 1.0))
    with rawpy.RawPy() as developer:
        developer.open_buffer(io.BytesIO(data))
        developer.unpack()
        rgb = developer.postprocess(
            demosaic_algorithm=getattr(rawpy.DemosaicAlgorithm, _ALGORITHMS[method]),
            output_color=rawpy.ColorSpace.raw, gamma=(1, 1), no_auto_bright=True, output_bps=16, user_flip=0,
            user_wb=[1.0, 1.0, 1.0, 1.0], user_black=0, user_sat=_TOP, highlight_mode=rawpy.HighlightMode.Clip,
            adjust_maximum_thr=0.0, four_color_rgb=False)
    return rgb.astype(np.float32) * np.float32(span / _TOP) + np.float32(low)
