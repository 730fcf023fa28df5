"""camsim from Python: load the default scene at a smaller size, look at the lens and sensor it builds, run it,
and compare the calibrated focal length with the truth.

    .venv/bin/python examples/calibrate_from_python.py runs/example     # about 10 s on 2 cores
"""
import logging
import sys
from pathlib import Path

import camsim

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "calibration_checkerboard.yaml"


def main(out: str) -> int:
    logging.basicConfig(format="%(name)s: %(levelname)s: %(message)s")  # camsim's warnings, if any
    # 640x480 pixels of 7.5 um: the same field of view as the shipped 1280x960 x 3.75 um; 4x the pixel area, so a
    # quarter of the exposure time gives the same electrons per pixel. 32 samples per pixel: a quick look.
    cfg = camsim.load(SCENE, overrides={"camera.resolution": [640, 480], "camera.pixel_pitch_um": 7.5,
                                        "sensor.exposure_time_s": 0.01, "views.generate.count": 8,
                                        "render.spp": 32})
    parts = camsim.assembly(cfg)
    lens, sensor = parts.lens, parts.sensor
    near_far = lens.depth_of_field(cfg.camera.circle_of_confusion_um * 1e-6)
    print(f"lens: f = {lens.focal_length_m * 1e3:g} mm at f/{lens.f_number:g}, focused at {lens.focus_distance_m} m "
          f"(sensor at {lens.image_distance_m * 1e3:.3f} mm), sharp from {near_far['near_m']:.3f} to "
          f"{near_far['far_m']:.3f} m")
    print(f"sensor: {sensor.resolution[0]}x{sensor.resolution[1]} px of {sensor.pixel_pitch_m[0] * 1e6:g} um, "
          f"full well {sensor.full_well_e:g} e-, {sensor.gain_dn_per_e:.3f} DN/e-; {len(parts.views)} views")

    result = camsim.run(cfg, out)
    estimate = result.calibration.result
    fx_true = parts.truth.K[0, 0]
    fx, fx_std = estimate.K[0, 0], estimate.std["fx"]
    print(f"fx: truth {fx_true:.2f} px, estimate {fx:.2f} +- {fx_std:.2f} px "
          f"({(fx - fx_true) / fx_std:+.1f} standard deviations); RMS reprojection {estimate.rms_px:.3f} px")
    print(f"outputs in {result.out_dir}/ (open report.html)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "runs/example"))
