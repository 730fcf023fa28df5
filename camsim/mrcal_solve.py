"""mrcal's calibration and its own uncertainty, run as a script under a Python that has mrcal (its wheels are for
Python 3.12+; camsim's own Python may be older, so camsim runs this file in a subprocess and it imports nothing of
camsim):

    python3.12 mrcal_solve.py calibrate CORNERS.vnl OUTDIR LENSMODEL FOCAL_PX SPACING_M WIDTH_N HEIGHT_N W_PX H_PX
    python3.12 mrcal_solve.py std MODEL.cameramodel

``calibrate`` runs ``mrcal-calibrate-cameras`` (beside that Python) on the corners file (camsim.dataset.
mrcal_corners: camsim's own detections); both print one JSON line: the .cameramodel and the standard deviation of
each intrinsic by mrcal's own noise model [1], from the model's optimization_inputs: the solve's Jacobian J
(packed state, mrcal.optimizer_callback, regularisation rows included as mrcal's projection_uncertainty includes
them), Var(b_packed) = sigma^2 (J^T J)^-1 with sigma the RMS of the inlier board residuals (mrcal's observed pixel
uncertainty, per coordinate), unpacked by the state's scale (mrcal.unpack_state of ones): Var(b) = D Var D.
A failure prints {"error": its last line}.

[1] D. Kogan, mrcal documentation, "Projection uncertainty" (the covariance of the optimized state).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

# mrcal's intrinsics vector: fx fy cx cy, then the model's coefficients in OpenCV's order
OPENCV_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")


def intrinsics_std(path: str) -> dict:
    """{"cameramodel", "std": {name: std}, "observed_pixel_uncertainty_px"} of a .cameramodel with its
    optimization_inputs (module docstring)."""
    import mrcal

    inputs = mrcal.cameramodel(path).optimization_inputs()
    if inputs is None:
        return {"error": f"{path} holds no optimization_inputs (mrcal writes them with the calibration)"}
    packed, x, J, _ = mrcal.optimizer_callback(**inputs)
    n_board = mrcal.num_measurements_boards(**inputs)
    inlier = np.repeat(np.asarray(inputs["observations_board"])[..., 2].ravel() > 0, 2)
    sigma = float(np.sqrt(np.mean(x[:n_board][inlier] ** 2)))
    scale = np.ones(packed.size)
    mrcal.unpack_state(scale, **inputs)
    n = mrcal.num_states_intrinsics(**inputs)
    var = sigma ** 2 * np.diag(np.linalg.inv((J.T @ J).toarray()))[:n] * scale[:n] ** 2
    names = ("fx", "fy", "cx", "cy", *OPENCV_NAMES)[:n]
    return {"cameramodel": str(path), "std": {k: float(np.sqrt(v)) for k, v in zip(names, var)},
            "observed_pixel_uncertainty_px": sigma}


def calibrate(vnl, outdir, lensmodel, focal, spacing, width_n, height_n, width_px, height_px) -> dict:
    tool = Path(sys.executable).parent / "mrcal-calibrate-cameras"
    done = subprocess.run([sys.executable, str(tool), "--corners-cache", vnl, "--lensmodel", lensmodel, "--focal",
                           focal, "--object-spacing", spacing, "--object-width-n", width_n, "--object-height-n",
                           height_n, "--imagersize", width_px, height_px, "--outdir", outdir, "*"],
                          capture_output=True, text=True)
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()
        return {"error": lines[-1] if lines else f"mrcal-calibrate-cameras exit {done.returncode}"}
    return intrinsics_std(str(Path(outdir) / "camera-0.cameramodel"))


def main(argv: list[str]) -> int:
    modes = {"calibrate": (calibrate, 9), "std": (intrinsics_std, 1)}
    if not argv or argv[0] not in modes or len(argv) - 1 != modes[argv[0]][1]:
        print(json.dumps({"error": "usage: mrcal_solve.py calibrate VNL OUTDIR LENSMODEL FOCAL SPACING W_N H_N W H "
                                   "| std MODEL"}))
        return 2
    try:
        result = modes[argv[0]][0](*argv[1:])
    except Exception as exc:   # mrcal's own errors: one line for camsim to report
        result = {"error": f"{type(exc).__name__}: {str(exc).strip().splitlines()[-1] if str(exc).strip() else ''}"}
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
