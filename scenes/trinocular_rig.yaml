# yaml-language-server: $schema=../camsim/config.schema.json
# A trinocular rig: three of the default scene's cameras (1/3-inch, 3.75 um pixels, 8 mm lenses at f/4 focused at
# 0.6 m): left, right 100 mm to its right turned 4 deg inwards (an 8.1 mm lens), and top 50 mm right and 60 mm
# above the left one, tilted 3 deg down (a 7.9 mm lens). Twelve generated views of the rig, 0.45-0.65 m from the
# board, each showing the whole board to every camera. Each camera is calibrated on its own (DIR/NAME), then one
# joint bundle adjustment of all three (intrinsics, extrinsics, the views' poses) recovers right and top relative
# to left, and top relative to right with its covariance propagated; all are compared with the truth with their
# predicted std, and rectification and depth from disparity are checked for each camera with left
# (DIR/rig.json, DIR/summary.txt).
#   camsim run scenes/trinocular_rig.yaml --out runs/trinocular_rig
name: trinocular_rig
seed: 11
camera:
  resolution: [1280, 960]
  pixel_pitch_um: 3.75
  focal_length_mm: 8.0
  f_number: 4.0
  focus_distance_m: 0.6
  circle_of_confusion_um: 7.5      # two pixels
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
    count: 12
    distance_m: [0.45, 0.65]
    max_tilt_deg: 45
    look_at_jitter_m: 0.06
    margin_px: 10
render:
  spp: 32                      # two passes of 16; their difference measures the render noise
rig:
  cameras:
    - name: left
    - name: right
      position_m: [0.1, 0.0, 0.0]          # 100 mm to the right of the left camera (its x axis)
      yaw_pitch_roll_deg: [-4.0, 0.0, 0.0]  # turned 4 deg towards the left camera's axis
      camera: {focal_length_mm: 8.1}
    - name: top
      position_m: [0.05, -0.06, 0.0]       # 50 mm right, 60 mm up (y is down)
      yaw_pitch_roll_deg: [-2.0, 3.0, 0.0]  # towards the left camera's axis, 3 deg down
      camera: {focal_length_mm: 7.9}
