"""``camsim score``: a camera estimate from any calibrator (calibrate.estimate reads the formats) against a run's
ground truth.

Projection error over the image: on a grid of pixels spanning the truth's image (GRID points across, its edges
included) the truth's ray of each pixel (its camera.json model's, or, for a real or lensfun lens, the lens's own
ray map, truth/ray_map.exr: the chief ray at the focus distance) is projected by the estimate; the error is the
pixel distance from where the truth put it: RMS, mean, worst, at the centre and the worst corner, and a map.
This compares the same camera-frame ray, so the distance to the scene does not enter for a central camera; where
the estimate carries views named as the truth's (camsim's camera.json) the error is also given through the board
frames (``calibrate.uncertainty.actual_error``: each view's pose error included) at the working distance (the
truth views' mean distance) and at infinity. Per parameter: estimate - truth for fx, fy, cx, cy and, where the
models match (Brown-Conrady against Brown-Conrady, the estimate's extra rational or thin-prism terms against 0,
Kannala-Brandt against Kannala-Brandt), each coefficient; in units of the estimate's std where its file holds
one. A rig's estimate (a Kalibr camchain of all its cameras) is scored camera by camera against
RUN/<camera>/truth, and its T_cn_cnm1 against the truth's camchain: rotation angle, translation and baseline
errors, and for camsim's own rig calibration (RIG/calibration/camchain.yaml, rig.json beside its folder) the same
in units of the joint solve's std.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from camsim.calibrate import stereo, uncertainty
from camsim.calibrate.camera_model import CameraModel
from camsim.calibrate.estimate import Estimate, read_all

MRCAL_PYTHON_ENV = "CAMSIM_MRCAL_PYTHON"
GRID = 48   # pixels across the image the error is evaluated on (rows in proportion)


@dataclass
class Truth:
    """A run's truth of one camera: its camera.json model and, for a real lens, the ray map (X/Z, Y/Z per
    pixel, [H, W] each)."""

    model: CameraModel
    where: str
    ray_map: tuple[np.ndarray, np.ndarray] | None = None
    ray_map_infinity: tuple[np.ndarray, np.ndarray] | None = None   # a real lens's chief rays from infinity

    def rays(self, u, v, at_infinity: bool = False) -> np.ndarray:
        """(N, 3) camera-frame rays (x, y, 1) of integer pixels (u, v); NaN rows where the truth has none."""
        maps = self.ray_map_infinity if at_infinity else self.ray_map
        if maps is not None:
            x, y = (m[v, u].astype(np.float64) for m in maps)
        else:
            xy = self.model.unproject(np.stack([u, v], 1).astype(np.float64))
            x, y = xy[:, 0], xy[:, 1]
        return np.stack([x, y, np.ones_like(x)], 1)


def load_truth(path) -> Truth:
    """The truth of a run folder (RUN/truth/camera.json, and RUN/truth/ray_map.exr where the run has a real lens)
    or of a camera.json given directly."""
    path = Path(path)
    camera_json = path / "truth" / "camera.json" if path.is_dir() else path
    if path.is_dir() and not camera_json.is_file() and (path / "rig.json").is_file():
        raise ValueError(f"{path}: a rig's run; its cameras' truths are {path}/<camera>/truth (score a rig's "
                         "camchain against the rig folder with a camchain estimate)")
    if not camera_json.is_file():
        raise ValueError(f"{path}: no truth here (a run folder with truth/camera.json, or a camera.json)")
    try:
        model = CameraModel.read_json(camera_json)
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{camera_json}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    ray_map_path = camera_json.with_name("ray_map.exr")
    ray_map = None
    if ray_map_path.is_file():
        import OpenEXR

        with OpenEXR.File(str(ray_map_path)) as f:
            ch = f.channels()
            ray_map = (np.asarray(ch["ray.X"].pixels), np.asarray(ch["ray.Y"].pixels))
            infinity = (np.asarray(ch["infinity.ray.X"].pixels), np.asarray(ch["infinity.ray.Y"].pixels)) \
                if "infinity.ray.X" in ch else None
        if ray_map[0].shape != (model.image_size[1], model.image_size[0]):
            raise ValueError(f"{ray_map_path}: {ray_map[0].shape[1]}x{ray_map[0].shape[0]} px, not the truth's "
                             f"{model.image_size[0]}x{model.image_size[1]}")
        return Truth(model, str(camera_json), ray_map, infinity)
    return Truth(model, str(camera_json), ray_map)


def _grid(size) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    w, h = size
    nu, nv = GRID, max(2, round(GRID * h / w))
    u, v = np.meshgrid(np.round(np.linspace(0, w - 1, nu)).astype(int), np.round(np.linspace(0, h - 1, nv)).astype(int))
    return u.ravel(), v.ravel(), (nv, nu)


def _figures(err: np.ndarray, u, v, size) -> dict:
    """``uncertainty.map_figures`` of the error magnitudes (centre and corners: the finite grid points nearest
    them) and how many points have a ray."""
    w, h = size
    ok = np.isfinite(err)
    e, uu, vv = err[ok], u[ok], v[ok]
    centre = int(np.argmin((uu - (w - 1) / 2) ** 2 + (vv - (h - 1) / 2) ** 2))
    corners = [int(np.argmin((uu - cu) ** 2 + (vv - cv) ** 2)) for cu in (0, w - 1) for cv in (0, h - 1)]
    return {**uncertainty.map_figures(e, e[centre], e[corners]), "points": int(ok.sum())}


def _parameter_rows(est: Estimate, truth: CameraModel) -> tuple[list[dict], str | None]:
    """Rows {parameter, truth, estimate, error, std, error_over_std} and a note when the coefficients differ in
    kind."""
    t = {"fx": truth.K[0, 0], "fy": truth.K[1, 1], "cx": truth.K[0, 2], "cy": truth.K[1, 2]}
    note = None
    if est.model.fisheye == truth.fisheye:
        t.update(dict(zip(truth.coefficient_names, (float(v) for v in truth.dist))))
        t.update({n: 0.0 for n in est.model.coefficients if n not in t})   # rational / thin-prism terms: truth 0
    else:
        note = (f"distortion coefficients not comparable: the estimate is {est.model.name}, the truth "
                f"{truth.distortion_model}; K and the projection are compared")
    values = est.parameters()
    rows = []
    for name, truth_value in t.items():
        if name not in values:
            continue
        error = values[name] - float(truth_value)
        std = est.std.get(name, math.nan)
        rows.append({"parameter": name, "truth": float(truth_value), "estimate": values[name], "error": error,
                     "std": std, "error_over_std": error / std if std > 0 else math.nan})
    return rows, note


def score(est: Estimate, truth: Truth) -> dict:
    """The score of one camera (module doc)."""
    if tuple(est.image_size) != tuple(truth.model.image_size):
        raise ValueError(f"the estimate's image size {est.image_size[0]}x{est.image_size[1]} differs from the "
                         f"truth's {truth.model.image_size[0]}x{truth.model.image_size[1]} ({truth.where})")
    u, v, shape = _grid(truth.model.image_size)

    def errors(at_infinity: bool = False):
        rays = truth.rays(u, v, at_infinity)
        ahead = np.all(np.isfinite(rays), axis=1)
        uv = np.full((len(u), 2), np.nan)
        with np.errstate(all="ignore"):
            uv[ahead] = est.project_camera(rays[ahead])
        return uv - np.stack([u, v], 1)

    d = errors()
    err = np.hypot(d[:, 0], d[:, 1])
    rows, note = _parameter_rows(est, truth.model)
    out = {"estimate": {"source": est.source, "name": est.name, "model": est.model.name},
           "truth": truth.where, "truth_rays": "the lens's ray map (truth/ray_map.exr)" if truth.ray_map is not None
           else f"its camera.json model ({truth.model.distortion_model})",
           "image_size": list(truth.model.image_size),
           "projection_error": {"same_camera_ray": _figures(err, u, v, truth.model.image_size)},
           "parameters": rows, "note": note,
           "map": {"u": u.tolist(), "v": v.tolist(), "du": d[:, 0].tolist(), "dv": d[:, 1].tolist(),
                   "shape": list(shape)}}
    if truth.ray_map_infinity is not None:   # a real lens: the same camera ray from infinity differs
        di = errors(at_infinity=True)
        out["projection_error"]["same_camera_ray_from_infinity"] = _figures(np.hypot(di[:, 0], di[:, 1]), u, v,
                                                                            truth.model.image_size)
    shared = [n for n in est.names if n in {view.name for view in truth.model.views}]
    if shared and truth.ray_map is None:
        pixels = np.stack([u, v], 1).astype(np.float64)
        distance = float(np.mean([np.linalg.norm(view.t) for view in truth.model.views]))
        for label, dist in ((f"board_frames_at_{distance:.3g}_m", distance), ("board_frames_at_infinity",
                                                                                uncertainty.INFINITY)):
            e = uncertainty.actual_error(est, truth.model, pixels, dist, frames=True)
            out["projection_error"][label] = {**_figures(np.hypot(e[:, 0], e[:, 1]), u, v, truth.model.image_size),
                                              "views": len(shared)}
    return out


def _pose_error(est_T: np.ndarray, truth_T: np.ndarray) -> dict:
    R_e, t_e, R_t, t_t = est_T[:3, :3], est_T[:3, 3], truth_T[:3, :3], truth_T[:3, 3]
    return {"rotation_error_deg": stereo.rotation_angle_deg(R_e, R_t),
            "translation_error_mm": float(np.linalg.norm(t_e - t_t) * 1e3),
            "baseline_error_mm": float((np.linalg.norm(t_e) - np.linalg.norm(t_t)) * 1e3),
            "baseline_truth_mm": float(np.linalg.norm(t_t) * 1e3)}


def mrcal_solve(python: str, *args: str, timeout_s: float = 600) -> dict:
    """camsim.mrcal_solve run under ``python`` (a Python that has mrcal) with ``args`` ("std MODEL" or
    "calibrate ..."): its JSON answer; ValueError with mrcal's own line where it fails."""
    import subprocess

    script = Path(__file__).with_name("mrcal_solve.py")
    try:
        done = subprocess.run([python, str(script), *args], capture_output=True, text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ValueError(f"{python}: {exc}") from None
    lines = done.stdout.strip().splitlines()
    try:
        result = json.loads(lines[-1])
    except (IndexError, ValueError):
        err = done.stderr.strip().splitlines()
        raise ValueError(f"{python}: {err[-1] if err else 'no answer from mrcal_solve.py'}") from None
    if "error" in result:
        raise ValueError(f"mrcal: {result['error']}")
    return result


def _mrcal_uncertainty(est: Estimate, path) -> str:
    """Fill an mrcal estimate's std from mrcal itself where ``$CAMSIM_MRCAL_PYTHON`` names a Python with mrcal
    and the file holds its optimization_inputs; the line that says which."""
    python = os.environ.get(MRCAL_PYTHON_ENV)
    if not python:
        return (f"mrcal's uncertainty not computed: set {MRCAL_PYTHON_ENV} to a Python that has mrcal "
                "(./setup.sh --mrcal makes .venv-mrcal/bin/python)")
    try:
        est.std = {k: v for k, v in mrcal_solve(python, "std", str(path))["std"].items() if k in est.parameters()}
    except ValueError as exc:
        return f"mrcal's uncertainty not computed: {exc}"
    return "std: mrcal's own (its optimization_inputs: sigma^2 (J^T J)^-1 of the solve)"


def score_file(estimate_path, truth_path, camera: str | None = None) -> dict:
    """Score every camera the estimate holds against the truth: one camera against a run (``camera`` picks one
    of several), all of a rig's against a rig folder. An mrcal estimate's std is mrcal's own where
    ``$CAMSIM_MRCAL_PYTHON`` names a Python that has mrcal (``_mrcal_uncertainty``)."""
    estimates = read_all(estimate_path)
    notes = {id(e): _mrcal_uncertainty(e, estimate_path) for e in estimates if e.source == "mrcal .cameramodel"}
    truth_path = Path(truth_path)
    if camera is not None:
        picked = [e for e in estimates if e.name == camera]
        if not picked:
            raise ValueError(f"{estimate_path}: no camera {camera!r} (it holds {', '.join(e.name for e in estimates)})")
        estimates = picked
    if truth_path.is_dir() and (truth_path / "rig.json").is_file() and len(estimates) > 1:
        return _score_rig(estimates, truth_path, str(estimate_path))
    if len(estimates) > 1:
        raise ValueError(f"{estimate_path}: holds {len(estimates)} cameras ({', '.join(e.name for e in estimates)}) "
                         f"and {truth_path} is one camera's truth: give --camera NAME")
    scored = score(estimates[0], load_truth(truth_path))
    if id(estimates[0]) in notes:
        scored["uncertainty"] = notes[id(estimates[0])]
    return {"cameras": [scored]}


def _score_rig(estimates: list[Estimate], rig: Path, where: str) -> dict:
    truth_chain = rig / "truth" / "camchain.yaml"
    try:
        names = [str(n) for n in json.loads((rig / "rig.json").read_text())["solve"]["cameras"]]
    except (ValueError, KeyError, TypeError):
        raise ValueError(f"{rig / 'rig.json'}: not a camsim rig.json (solve.cameras lists the rig's cameras)") from None
    if len(estimates) != len(names):
        raise ValueError(f"{where}: {len(estimates)} cameras, but the rig {rig} has {len(names)} "
                         f"({', '.join(names)})")
    truths = read_all(truth_chain) if truth_chain.is_file() else None
    stds = _rig_std(Path(where))
    cameras, extrinsics = [], []
    for k, (est, name) in enumerate(zip(estimates, names)):
        est.name = name
        cameras.append(score(est, load_truth(rig / name)))
        if k and truths is not None and len(truths) == len(names) and truths[k].T_cn_cnm1 is not None:
            if est.T_cn_cnm1 is None:
                raise ValueError(f"{where}: camera {k} has no T_cn_cnm1 (a rig's camchain gives every camera after "
                                 "the first its pose from the one before)")
            pose = {"camera": name, "from": names[k - 1], **_pose_error(est.T_cn_cnm1, truths[k].T_cn_cnm1)}
            if stds is not None and k < len(stds):
                pose.update(_pose_error_over_std(est.T_cn_cnm1, truths[k].T_cn_cnm1, stds[k]))
            extrinsics.append(pose)
    return {"cameras": cameras, "extrinsics": extrinsics}


def _rig_std(estimate: Path) -> list[dict | None] | None:
    """For camsim's own rig calibration (RIG/calibration/camchain.yaml with RIG/rig.json beside its folder): the
    std of each chain step's extrinsics (rig.json: camera 1 from the first in ``pairs``, the others ``between``),
    index = the camera's place in the chain; None for any other estimate."""
    rig_json = estimate.parent.parent / "rig.json"
    if estimate.name != "camchain.yaml" or estimate.parent.name != "calibration" or not rig_json.is_file():
        return None
    try:
        doc = json.loads(rig_json.read_text())
        names = [str(n) for n in doc["solve"]["cameras"]]
        records = [None, *(doc["pairs"].get(names[1]) if k == 1 else doc["between"].get(f"{names[k]} from "
                                                                                         f"{names[k - 1]}")
                           for k in range(1, len(names)))]
        return [r and r["std"] for r in records]
    except (ValueError, KeyError, TypeError, IndexError, AttributeError):
        raise ValueError(f"{rig_json}: not a camsim rig.json (pairs and between hold each pair's std)") from None


def _pose_error_over_std(est_T: np.ndarray, truth_T: np.ndarray, std: dict | None) -> dict:
    """The chain step's errors in the estimate's std (rig.json's convention: the Rodrigues vectors' difference,
    the translation's, the baseline's)."""
    import cv2

    if not std:
        return {}
    d_r = cv2.Rodrigues(est_T[:3, :3])[0].ravel() - cv2.Rodrigues(truth_T[:3, :3])[0].ravel()
    d_t = est_T[:3, 3] - truth_T[:3, 3]
    d_b = float(np.linalg.norm(est_T[:3, 3]) - np.linalg.norm(truth_T[:3, 3]))
    return {"rvec_error_over_std": (d_r / np.asarray(std["rvec_rad"], np.float64)).tolist(),
            "translation_error_over_std": (d_t / np.asarray(std["T_m"], np.float64)).tolist(),
            "baseline_error_over_std": d_b / float(std["baseline_m"])}


def text(result: dict) -> str:
    lines = []
    for cam in result["cameras"]:
        e = cam["estimate"]
        lines.append(f"{e['name']} ({e['source']}, model {e['model']}) against {cam['truth']} "
                     f"(the truth's rays: {cam['truth_rays']})")
        for label, f in cam["projection_error"].items():
            lines.append(f"  projection error, {label.replace('_', ' ')}: {f['rms_px']:.4f} px RMS, worst "
                         f"{f['max_px']:.4f} px, centre {f['centre_px']:.4f}, worst corner {f['worst_corner_px']:.4f} "
                         f"({f['points']} points)")
        for key in ("note", "uncertainty"):
            if cam.get(key):
                lines.append("  " + cam[key])
        lines.append("  parameter |        truth |     estimate |        error |          std | error/std")
        for r in cam["parameters"]:
            std = f"{'held':>12s} | {'':9s}" if r["std"] == 0 else f"{r['std']:12.4g} | {r['error_over_std']:9.3g}"
            lines.append(f"  {r['parameter']:9s} | {r['truth']:12.6g} | {r['estimate']:12.6g} | {r['error']:12.4g} | "
                         + std)
    for x in result.get("extrinsics", []):
        lines.append(f"{x['camera']} from {x['from']}: rotation {x['rotation_error_deg']:.4f} deg, translation "
                     f"{x['translation_error_mm']:.3f} mm, baseline {x['baseline_error_mm']:+.3f} mm of "
                     f"{x['baseline_truth_mm']:.2f} mm" + (
                         f"; in its std: rotation vector {_triple(x['rvec_error_over_std'])}, translation "
                         f"{_triple(x['translation_error_over_std'])}, baseline {x['baseline_error_over_std']:+.2f}"
                         if "baseline_error_over_std" in x else ""))
    return "\n".join(lines)


def _triple(values) -> str:
    return "(" + ", ".join(f"{v:+.2f}" for v in values) + ")"


def plot(result: dict, path: Path) -> None:
    """projection_error.png: each camera's error magnitude over the image (same camera-frame ray) with its
    vectors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cams = result["cameras"]
    fig, axes = plt.subplots(1, len(cams), figsize=(6.4 * len(cams), 4.6), layout="constrained", squeeze=False)
    for ax, cam in zip(axes[0], cams):
        m = cam["map"]
        nv, nu = m["shape"]
        u, v = (np.asarray(m[k], float).reshape(nv, nu) for k in ("u", "v"))
        du, dv = (np.asarray(m[k], float).reshape(nv, nu) for k in ("du", "dv"))
        mag = np.hypot(du, dv)
        im = ax.pcolormesh(u, v, mag, shading="nearest", cmap="viridis")
        step = max(1, nu // 16)
        ax.quiver(u[::step, ::step], v[::step, ::step], du[::step, ::step], dv[::step, ::step], color="w",
                  angles="xy")
        ax.set_xlim(u.min(), u.max())
        ax.set_ylim(v.max(), v.min())
        ax.set_aspect("equal")
        f = cam["projection_error"]["same_camera_ray"]
        ax.set_title(f"{cam['estimate']['name']}: {f['rms_px']:.3f} px RMS, worst {f['max_px']:.3f} px", fontsize=9)
        fig.colorbar(im, ax=ax, label="projection error, px")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def csv_text(result: dict) -> str:
    lines = ["camera,u_px,v_px,du_px,dv_px,error_px"]
    for cam in result["cameras"]:
        m = cam["map"]
        for u, v, du, dv in zip(m["u"], m["v"], m["du"], m["dv"]):
            lines.append(f"{cam['estimate']['name']},{u},{v},{du:.6g},{dv:.6g},{math.hypot(du, dv):.6g}")
    return "\n".join(lines) + "\n"


def _plain(value):
    """NaN (no std) as null: strict JSON."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return None if isinstance(value, float) and not math.isfinite(value) else value


def json_text(result: dict) -> str:
    """The result without the per-point map (the CSV holds it)."""
    slim = {**result, "cameras": [{k: v for k, v in c.items() if k != "map"} for c in result["cameras"]]}
    return json.dumps(_plain(slim), indent=1, allow_nan=False) + "\n"

