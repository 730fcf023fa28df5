# camsim sweep scenes/sweeps/views_fnumber.yaml --out runs/views_fnumber
#
# Calibration accuracy against the number of views and the f-number: the default calibration scene
# (../calibration_checkerboard.yaml: 8 mm at 0.6 m, 9x6 board) at CI size (640x480, 7.5 um pixels), every view
# auto-exposed (99th percentile at 70 % of full well, so f/2.8 does not clip and f/8 is not starved), three seeds
# per setting (new random views and noise). The table, results.csv / results.parquet, has one row per cell:
# the error, std and error/std of every intrinsic against the truth, the RMS of the estimate's projection against
# the truth's over the image (calib_projection_rms_px), reprojection RMS, clipping and EV. plot.png draws the
# projection error against the view count, one line per f-number (mean over seeds; dots: the seeds).
# 18 cells; the ISO of a sensor-only sweep would reuse every render from the render cache.
name: views_fnumber
base: ../calibration_checkerboard.yaml
set:
  camera.resolution: [640, 480]
  camera.pixel_pitch_um: 7.5
  render.spp: 32                   # the base asks 128 (0.025 px corner noise); 32 keeps the sweep to minutes
  sensor.auto_exposure: {mode: percentile, percentile: 99, target_fraction: 0.7}
  output.radiance_exr: false       # the sweep's folder stays small (raw PNG and DNG, developed images, truth)
mode: product
axes:
  camera.f_number: [2.8, 8.0]
  views.generate.count: [6, 12, 20]
  seed: {range: [0, 3]}
plot: {x: views.generate.count, y: calib_projection_rms_px, hue: camera.f_number}
