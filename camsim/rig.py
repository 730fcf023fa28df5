"""``camsim run`` of a config with a ``rig:`` block: a stereo or multi-camera rig.

Every view of the config is a pose of the rig's first camera (its reference, camera a); camera i sits at the
pose ``rig.cameras[i]`` gives relative to it, with its own camera: and sensor: keys. Camera i's view pose is then

    R_i = R_ia R_a,  t_i = R_ia t_a + t_ia,   with (R_ia, t_ia) = poses.yaw_pitch_roll(position_m, yaw_pitch_roll_deg)

(the first camera's frame playing the world: X_i = R_ia X_a + t_ia). Each camera is an ordinary run into its own
folder (``DIR/NAME/``: images, calibration, truth), with its own seed (the config's for the first, derived for the
others, so no two cameras share noise), and calibrates on its own; then one joint bundle adjustment of all the
cameras (``calibrate.stereo.rig_calibrate``: every camera's intrinsics, the extrinsics of the others relative to
the first and every view's pose, from every view any camera detected the board in) recovers the extrinsics, which
are compared with the truth: every camera relative to the first (with the rectification and depth check of that
pair) and every other pair derived from them with its covariance propagated (``rig.json``, ``summary.txt`` in
DIR). Boards: a checkerboard (a detected view has all its corners, so the corners pair up by index).
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from camsim.optics import poses
from camsim.optics.boards import object_points
from camsim.optics.targets import target_points_world

from . import assemble, capture, keys, outdir, report, seeds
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
    between: dict           # 'NAME_K from NAME_J': the record of camera k relative to camera j (j, k > 0)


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
    out.read_from(cfg.source_file, cfg.line_map)
    return out


def run(cfg: cfgmod.Config, out_dir: Path, progress: bool = True, config_path: Path | None = None,
        cache=None, journal: bool = False, resume: bool = False) -> RigResult:
    """Run every camera of the rig into DIR/NAME, then recover and check the extrinsics (module docstring).
    ``journal``, ``resume``: as for one run (``camsim.runner.run``), with one journal beside ``out_dir`` that
    keeps every camera's renders (their keys differ by the camera's lens and pose)."""
    from . import resume as journals
    from . import runner

    board = cfg.board
    if board is None or not cfg.calibration.enabled:
        raise cfg.error(("rig",), "a rig calibrates its extrinsics from a checkerboard target with calibration "
                        "enabled")
    inputs = keys.config_inputs(cfg, config_path)
    cameras = cameras_of(cfg)
    for cam in cameras:
        if cam.cfg.camera.fisheye_coefficients is not None:
            raise cfg.error(("rig",), f"camera {cam.name!r} has a fisheye lens: the joint solve of a rig holds "
                            "Brown-Conrady cameras only")
    out_dir = outdir.check(out_dir, inputs)
    journal_store = runner.open_journal_store(out_dir, resume) if journal or resume else None
    with runner.kept_on_failure(journal_store):
        result = _run(cfg, cameras, out_dir, inputs, progress, cache, journal_store)
    if journal_store is not None:
        journals.discard(out_dir)
    return result


def _run(cfg, cameras, out_dir, inputs, progress, cache, journal_store) -> RigResult:
    from camsim.calibrate import stereo

    from . import runner

    board = cfg.board
    results, pairs = {}, {}
    with outdir.staged(out_dir, "run rig", inputs) as staging:
        for cam in cameras:
            results[cam.name] = runner.run(cam.cfg, staging / cam.name, progress=progress, cache=cache,
                                           journal_store=journal_store)
        first = cameras[0]
        calibs = [results[cam.name].calibration.result for cam in cameras]
        obj = object_points(board.inner_corners, board.square_mm * 1e-3)
        board_world = target_points_world(board.model_dump())
        ref_poses = {p.name: p.pose() for p in first.cfg.views.poses}
        used = [n for n in ref_poses if any(n in c.names for c in calibs)]
        corners = [[c.corners[c.names.index(n)] if n in c.names else None for n in used] for c in calibs]
        joint = stereo.rig_calibrate(obj, corners, [(c.K, c.dist) for c in calibs], cfg.camera.resolution,
                                     names=used, cameras=[cam.name for cam in cameras])
        # the file names no folder
        lines = [f"{report.draft_mark(cfg)}camsim run '{cfg.name}': a rig of {len(cameras)} cameras",
                 f"joint solve of {len(cameras)} cameras over {len(used)} views: residual {joint.rms_px:.3f} px "
                 f"RMS, condition {joint.condition:.3g}"]
        for k, cam in enumerate(cameras[1:], start=1):
            res = joint.pair(0, k)
            record = _record(res, cam.R, cam.t)
            both = [used.index(n) for n in res.views]
            points_a = [board_world @ ref_poses[n][0].T + ref_poses[n][1] for n in res.views]
            (Ka, da), (Kb, db) = res.intrinsics  # as the joint solve refined them, with R and T
            depth = stereo.rectified_depth(res, Ka, da, Kb, db, cfg.camera.resolution,
                                           [corners[0][v] for v in both], [corners[k][v] for v in both], points_a)
            record["rectification"] = depth
            pairs[cam.name] = record
            lines.append(f"{cam.name} from {first.name} ({len(res.views)} views): {_line(record)}; rectified rows "
                         f"{depth['rectified_row_rms_px']:.3f} px RMS, depth from disparity "
                         f"{100 * depth['depth_rel_error_rms']:.3f} % RMS (corner noise alone "
                         f"{100 * depth['depth_rel_error_expected_rms']:.3f} %)")
        between = {}
        for j, cam_j in enumerate(cameras[1:], start=1):
            for k, cam_k in enumerate(cameras[j + 1:], start=j + 1):
                R = cam_k.R @ cam_j.R.T
                record = _record(joint.pair(j, k), R, cam_k.t - R @ cam_j.t)
                between[f"{cam_k.name} from {cam_j.name}"] = record
                lines.append(f"{cam_k.name} from {cam_j.name} (derived): {_line(record)}")
        lines += _rig_files(staging, cameras, joint)
        summary = "\n".join(lines)
        solve = {"cameras": joint.cameras, "views": joint.views, "rms_px": joint.rms_px,
                 "condition": joint.condition, "seen": {c: [n for n, s in zip(joint.views, row) if s]
                                                        for c, row in zip(joint.cameras, joint.seen)}}
        (staging / "rig.json").write_text(json.dumps({"reference": first.name, "solve": solve, "pairs": pairs,
                                                      "between": between}, indent=2) + "\n")
        (staging / "summary.txt").write_text(summary + "\n")
        (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, capture.variant_of(cfg)),
                                                       encoding="utf-8")
    results = {k: dataclasses.replace(r, out_dir=Path(out_dir) / k) for k, r in results.items()}
    # The time goes to the terminal only, as a run's does: summary.txt stays the same bytes for the same config.
    render_s = sum(r.timings_s.get("render_s", 0.0) for r in results.values())
    summary = (summary.replace("\n", f" -> {out_dir}/\n", 1) + f"\ntime: render {render_s:.1f} s"
               + report.throughput_text(render_s, sum(r.render_rays for r in results.values()))
               + f" for the {len(cameras)} cameras")
    return RigResult(Path(out_dir), results, pairs, summary, between)


def _rig_files(staging: Path, cameras: list[RigCamera], joint) -> list[str]:
    """The rig in the formats that hold more than one camera, in ``calibration/`` (the joint solve's intrinsics
    and extrinsics) and ``truth/`` (each camera's truth/camera.json and its configured pose): Kalibr's
    camchain.yaml of all the cameras and, for the first camera with each other one, ROS's stereo camera_info
    (``ros_stereo_LEFT_RIGHT/left.yaml``, ``right.yaml``). The summary's line: what was written, what not and why."""
    import cv2

    from camsim.calibrate import exports
    from camsim.calibrate.camera_model import CameraModel

    truth = [CameraModel.read_json(staging / cam.name / "truth" / "camera.json") for cam in cameras]
    size = truth[0].image_size
    sets = {"calibration": [{"name": cam.name, "K": K, "dist": d, "image_size": size, "R": cv2.Rodrigues(r)[0],
                             "T": T} for cam, (K, d), r, T in zip(cameras, joint.intrinsics, joint.rvecs, joint.T)],
            "truth": [{"name": cam.name, "K": m.K, "dist": m.dist, "fisheye": m.fisheye, "image_size": m.image_size,
                       "R": cam.R, "T": cam.t} for cam, m in zip(cameras, truth)]}
    written, missing = [], []
    for folder, cams in sets.items():
        docs = {}
        try:
            docs["camchain.yaml"] = exports.kalibr_rig_camchain(cams)
        except exports.Unrepresentable as exc:
            missing.append(f"{folder}/camchain.yaml: {exc}")
        for other in cams[1:]:
            try:
                pair = exports.ros_stereo_camera_info(cams[0], other, size)
            except exports.Unrepresentable as exc:
                missing.append(f"{folder}/ros_stereo of {cams[0]['name']} and {other['name']}: {exc}")
                continue
            sub = f"ros_stereo_{pair['left'][0]}_{pair['right'][0]}"
            docs.update({f"{sub}/{side}.yaml": info for side, (_, info) in pair.items()})
        for name, doc in docs.items():
            (staging / folder / name).parent.mkdir(parents=True, exist_ok=True)
            (staging / folder / name).write_text(exports.yaml_text(doc), encoding="utf-8")
            written.append(f"{folder}/{name}")
    return ([f"rig files: {', '.join(written)}"] if written else []) + [f"not written: {m}" for m in missing]


def _record(res, R_true: np.ndarray, T_true: np.ndarray) -> dict:
    """rig.json's record of one camera pair: truth, estimate (and the start), std, error, error / std."""
    from camsim.calibrate import stereo

    truth_r = _rvec(R_true)
    err_r, err_t = res.rvec - truth_r, res.T - T_true
    baseline = float(np.linalg.norm(T_true))
    return {
        "views": res.views, "rms_px": res.rms_px, "condition": res.condition,
        "truth": {"rvec_rad": truth_r.tolist(), "T_m": T_true.tolist(), "baseline_m": baseline},
        "estimate": {"rvec_rad": res.rvec.tolist(), "T_m": res.T.tolist(), "baseline_m": res.baseline_m,
                     "rvec_opencv_rad": res.rvec_opencv.tolist(), "T_opencv_m": res.T_opencv.tolist()},
        "std": {"rvec_rad": res.std_rvec.tolist(), "T_m": res.std_T.tolist(), "baseline_m": res.std_baseline_m},
        "error": {"rvec_rad": err_r.tolist(), "T_m": err_t.tolist(), "baseline_m": res.baseline_m - baseline,
                  "rotation_deg": stereo.rotation_angle_deg(res.R, R_true)},
        "error_over_std": {"rvec": (err_r / res.std_rvec).tolist(), "T": (err_t / res.std_T).tolist(),
                           "baseline": (res.baseline_m - baseline) / res.std_baseline_m},
    }


def _line(record: dict) -> str:
    z = record["error_over_std"]
    worst = max(abs(v) for v in z["rvec"] + z["T"])
    est, truth, err = record["estimate"], record["truth"], record["error"]
    return (f"baseline {est['baseline_m'] * 1e3:.3f} mm (truth {truth['baseline_m'] * 1e3:.3f}, error "
            f"{err['baseline_m'] * 1e6:+.1f} um = {z['baseline']:+.2f} std), rotation error "
            f"{err['rotation_deg'] * 3600:.1f} arcsec; worst extrinsic error {worst:.2f} std")


def _rvec(R: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.Rodrigues(np.asarray(R, np.float64))[0].ravel()

