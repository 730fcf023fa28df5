# yaml-language-server: $schema=../camsim/config.schema.json
# Distorted-lens calibration run: the default camera body (1/3-inch, 1280x960, 3.75 um pixels) behind a 4 mm
# wide-angle lens whose distortion is that of the lens in OpenCV's sample calibration photos (preset
# opencv_sample: k1 -0.266, k2 -0.039, p1 0.0018, p2 -0.0003, k3 0.238, measured at the same 62 deg horizontal
# field of view), so the coefficients apply at the field they were measured over: 9 % barrel at the corners.
# 20 generated views of a 9x6 checkerboard (25 mm squares) at 0.2-0.35 m, D65 at 500 lux.
name: calibration_distorted
seed: 7
camera:
  resolution: [1280, 960]
  pixel_pitch_um: 3.75
  focal_length_mm: 4.0
  f_number: 4.0
  focus_distance_m: 0.28
  circle_of_confusion_um: 7.5      # two pixels
  distortion: opencv_sample
sensor:
  sensitivities: Nikon 5100 (NPL)
  peak_qe: 0.5
  cfa: RGGB
  exposure_time_s: 0.04      # whites at ~70 % of full well
  iso: 100
  full_well_e: 10000
  read_noise_e: 4.0
  dark_current_e_per_s: 10.0
  adc_bits: 12
  black_level_dn: 64
illumination:
  illuminant: D65
  illuminance_lux: 500
targets:
  - type: checkerboard
    inner_corners: [9, 6]
    square_mm: 25
    margin_squares: 1
views:
  generate:
    count: 20
    distance_m: [0.18, 0.32]
    max_tilt_deg: 45
    look_at_jitter_m: 0.06
    margin_px: 10
render:
  spp: 32                      # two passes of 16; their difference measures the render noise
