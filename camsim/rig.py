"""``camsim run`` of a config with a ``rig:`` block: a stereo or multi-camera rig.

Every view of the config is a pose of the rig's first camera (its reference, camera a); camera i sits at the
pose ``rig.cameras[i]`` gives relative to it, with its own camera: and sensor: keys. Camera i's view pose is then

    R_i = R_ia R_a,  t_i = R_ia t_a + t_ia,   with (R_ia, t_ia) = poses.yaw_pitch_roll(position_m, yaw_pitch_roll_deg)

(the first camera's frame playing the world: X_i = R_ia X_a + t_ia). Each camera is an ordinary run into its own
folder (``DIR/NAME/``: images, calibration, truth), with its own seed (the config's for the first, derived for the
others, so no two cameras share noise), and calibrates on its own; then every other camera's extrinsics relative
to the first are recovered from the views both detected the board in (``calibrate.stereo``) and compared with the
truth: ``rig.json`` and ``summary.txt`` in DIR. Boards: a checkerboard (every view sees all its corners, so the
corners pair up by index).
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from camsim.optics import poses
from camsim.optics.targets import object_points, target_points_world

from . import assemble, outdir, seeds
from . import config as cfgmod


@dataclasses.dataclass
class RigCamera:
    name: str
    cfg: cfgmod.Config
    R: np.ndarray      # R_ia: camera a's frame -> this camera's
    t: np.ndarray      # t_ia, metres


@dataclasses.dataclass
class RigResult:
    out_dir: Path
    cameras: dict           # name: RunResult
    pairs: dict             # name: the rig.json record of its extrinsics relative to the first camera
    summary: str


def _pose_config(name: str, R: np.ndarray, t: np.ndarray) -> dict:
    """A views.poses entry whose look-at pose is (R, t): centre C = -R^T t, axis R^T e_z, up -R^T e_y."""
    C = -R.T @ t
    return {"name": name, "position_m": C.tolist(), "look_at_m": (C + R[2]).tolist(), "up": (-R[1]).tolist()}


def camera_seed(seed: int, index: int) -> int:
    if index == 0:
        return seed
    return int(seeds.stage_sequence(seed, "rig", index).generate_state(1, np.uint64)[0]) & (2 ** 63 - 1)


def cameras_of(cfg: cfgmod.Config) -> list[RigCamera]:
    """Each rig camera's own config (views as explicit poses) and its pose relative to the first camera."""
    base = cfg.model_dump()
    first = _with(cfg, base, cfg.rig.cameras[0], 0, None)
    relative = [poses.yaw_pitch_roll(cam.position_m, cam.yaw_pitch_roll_deg) for cam in cfg.rig.cameras]
    others = [(assemble.lens_of(_with(cfg, base, cam, i, None)), *relative[i])
              for i, cam in enumerate(cfg.rig.cameras) if i > 0]
    views = assemble.views_of(first, assemble.lens_of(first), others)
    out = []
    for i, cam in enumerate(cfg.rig.cameras):
        R_ia, t_ia = relative[i]
        poses_i = [_pose_config(v.name, R_ia @ v.R, R_ia @ v.t + t_ia) for v in views]
        out.append(RigCamera(cam.name, _with(cfg, base, cam, i, poses_i), R_ia, t_ia))
    return out


def _with(cfg, base: dict, cam, index: int, view_poses) -> cfgmod.Config:
    data = {**base, "rig": None, "seed": camera_seed(cfg.seed, index), "name": f"{cfg.name}-{cam.name}",
            "camera": {**base["camera"], **cam.camera}, "sensor": {**base["sensor"], **cam.sensor}}
    if view_poses is not None:
        data["views"] = {"poses": view_poses}
    out = cfgmod.Config.model_validate(data)
    out._source, out._lines = cfg._source, cfg._lines
    return out


def run(cfg: cfgmod.Config, out_dir: Path, progress: bool = True, config_path: Path | None = None,
        cache=None) -> RigResult:
    """Run every camera of the rig into DIR/NAME, then recover and check the extrinsics (module docstring)."""
    from camsim.calibrate import stereo

    from . import runner

    board = cfg.board
    if board is None or not cfg.calibration.enabled:
        raise cfg.error(("rig",), "a rig calibrates its extrinsics from a checkerboard target with calibration "
                        "enabled")
    inputs = runner.config_inputs(cfg, config_path)
    cameras = cameras_of(cfg)
    results, pairs = {}, {}
    with outdir.staged(out_dir, "run rig", inputs) as staging:
        for cam in cameras:
            results[cam.name] = runner.run(cam.cfg, staging / cam.name, progress=progress, cache=cache)
        first = cameras[0]
        ref = results[first.name].calibration.result
        obj = object_points(board.inner_corners, board.square_mm * 1e-3)
        board_world = target_points_world(board.model_dump())
        ref_poses = {p.name: assemble.pose_of(p) for p in first.cfg.views.poses}
        lines = [f"camsim run '{cfg.name}': a rig of {len(cameras)} cameras -> {out_dir}/"]
        for cam in cameras[1:]:
            other = results[cam.name].calibration.result
            shared = [n for n in ref.names if n in other.names]
            ia = [ref.names.index(n) for n in shared]
            ib = [other.names.index(n) for n in shared]
            res = stereo.stereo_calibrate(obj, [ref.corners[k] for k in ia], [other.corners[k] for k in ib], ref.K,
                                          ref.dist, other.K, other.dist, cfg.camera.resolution, names=shared)
            truth_r = _rvec(cam.R)
            points_a = [board_world @ ref_poses[n][0].T + ref_poses[n][1] for n in shared]
            (Ka, da), (Kb, db) = res.intrinsics  # as the joint solve refined them, with R and T
            depth = stereo.rectified_depth(res, Ka, da, Kb, db, cfg.camera.resolution,
                                           [ref.corners[k] for k in ia], [other.corners[k] for k in ib], points_a)
            err_r, err_t = res.rvec - truth_r, res.T - cam.t
            baseline = float(np.linalg.norm(cam.t))
            record = {
                "views": shared, "rms_px": res.rms_px, "condition": res.condition,
                "truth": {"rvec_rad": truth_r.tolist(), "T_m": cam.t.tolist(), "baseline_m": baseline},
                "estimate": {"rvec_rad": res.rvec.tolist(), "T_m": res.T.tolist(), "baseline_m": res.baseline_m,
                             "rvec_opencv_rad": res.rvec_opencv.tolist(), "T_opencv_m": res.T_opencv.tolist()},
                "std": {"rvec_rad": res.std_rvec.tolist(), "T_m": res.std_T.tolist(),
                        "baseline_m": res.std_baseline_m},
                "error": {"rvec_rad": err_r.tolist(), "T_m": err_t.tolist(), "baseline_m": res.baseline_m - baseline,
                          "rotation_deg": stereo.rotation_angle_deg(res.R, cam.R)},
                "error_over_std": {"rvec": (err_r / res.std_rvec).tolist(), "T": (err_t / res.std_T).tolist(),
                                   "baseline": (res.baseline_m - baseline) / res.std_baseline_m},
                "rectification": depth,
            }
            pairs[cam.name] = record
            worst = max(abs(v) for v in record["error_over_std"]["rvec"] + record["error_over_std"]["T"])
            lines.append(
                f"{cam.name} from {first.name} ({len(shared)} views): baseline {res.baseline_m * 1e3:.3f} mm "
                f"(truth {baseline * 1e3:.3f}, error {(res.baseline_m - baseline) * 1e6:+.1f} um = "
                f"{record['error_over_std']['baseline']:+.2f} std), rotation error "
                f"{record['error']['rotation_deg'] * 3600:.1f} arcsec; worst extrinsic error {worst:.2f} std; "
                f"rectified rows {depth['rectified_row_rms_px']:.3f} px RMS, depth from disparity "
                f"{100 * depth['depth_rel_error_rms']:.3f} % RMS (corner noise alone "
                f"{100 * depth['depth_rel_error_expected_rms']:.3f} %)")
        summary = "\n".join(lines)
        (staging / "rig.json").write_text(json.dumps({"reference": first.name, "pairs": pairs}, indent=2) + "\n")
        (staging / "summary.txt").write_text(summary + "\n")
        (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg), encoding="utf-8")
    results = {k: dataclasses.replace(r, out_dir=Path(out_dir) / k) for k, r in results.items()}
    return RigResult(Path(out_dir), results, pairs, summary)


def _rvec(R: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.Rodrigues(np.asarray(R, np.float64))[0].ravel()

