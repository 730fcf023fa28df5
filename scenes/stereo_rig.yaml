# yaml-language-server: $schema=../camsim/config.schema.json
# A stereo rig: two of the default scene's cameras (1/3-inch, 3.75 um pixels, 8 mm lenses at f/4 focused at
# 0.6 m) 100 mm apart, the right one turned 4 deg inwards (toe-in) with a lens of 8.1 mm (a spread between units).
# Twelve generated views of the rig, 0.45-0.65 m from the board, each showing the whole board to both cameras.
# Each camera is calibrated on its own (DIR/left, DIR/right), then the right camera's rotation and translation
# relative to the left are recovered from the views both detected (a joint bundle adjustment of both cameras)
# and compared with the truth, with their predicted std; rectification and depth from disparity are checked
# against the board's true depth (DIR/rig.json, DIR/summary.txt).
#   camsim run scenes/stereo_rig.yaml --out runs/stereo_rig
name: stereo_rig
seed: 7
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
