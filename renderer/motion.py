"""Time in the camera plugin: the plugin properties of a moving camera and a shutter window, and the per-ray
(Dr.Jit) time sample and rotation. The model and its numpy reference are in ``camsim.optics.motion``."""
from __future__ import annotations


from ..optics.motion import CameraMotion, Shutter
from .pose import CV_TO_MITSUBA


def plugin_properties(motion: CameraMotion, shutter: Shutter, window_s: tuple[float, float] | None = None) -> dict:
    """Camera-plugin properties for a moving camera and/or a shutter window (``window_s``: a sub-frame)."""
    lo, hi = window_s if window_s is not None else (0.0, shutter.frame_span_s)
    return {"motion": True, "shutter_open": 0.0, "shutter_close": 1.0,
            "velocity_m_per_s": [float(v) for v in motion.linear_velocity_m_per_s],
            "angular_velocity_rad_per_s": [float(v) for v in CV_TO_MITSUBA @ motion.angular_velocity_rad_per_s],
            "exposure_time_s": float(shutter.exposure_time_s), "line_time_s": float(shutter.line_time_s),
            "window_open_s": float(lo), "window_close_s": float(hi)}


# ---- Dr.Jit (per ray) ----

def ray_time(u, row, line_time_s, exposure_time_s, window_open_s, window_close_s):
    """(time, weight) of a ray of pixel row ``row`` for a uniform sample ``u`` in [0, 1): uniform over the
    intersection of the row's window [row t_line, row t_line + T] with the sub-frame window, weighted by the
    intersection's length over T."""
    import drjit as dr

    row_open = row * line_time_s
    lo = dr.maximum(row_open, window_open_s)
    hi = dr.minimum(row_open + exposure_time_s, window_close_s)
    length = dr.maximum(hi - lo, 0.0)
    return dr.fma(u, length, lo), length / exposure_time_s


def rotate(v, rotation_vector):
    """``v`` rotated by the rotation vector r (axis r/|r|, angle |r|) with Dr.Jit's unit quaternion
    q = (sin(|r|/2) r/|r|, cos(|r|/2)) applied as q v q* (the same rotation as Rodrigues' formula; r = 0 gives
    the identity)."""
    import drjit as dr

    backend = dr.cuda if dr.backend_v(v) == dr.JitBackend.CUDA else dr.llvm
    module = backend.ad if dr.is_diff_v(v) else backend
    angle = dr.norm(rotation_vector)
    axis = module.Array3f(rotation_vector / dr.maximum(angle, 1e-30))
    q = dr.rotate(module.Quaternion4f, axis, angle)
    return type(v)(dr.quat_apply(q, module.Array3f(v)))
