# yaml-language-server: $schema=../camsim/config.schema.json
# Exposure study: f-number x exposure time x ISO over a scene with depth and motion. A near checkerboard in
# focus at 0.6 m, a far one at 2 m (defocus grows as the aperture opens), two uniform grey patches (bright and
# dark) for the SNR, and the camera panning at 60 deg/s during the exposure (a hand-held pan: 4.5 px of blur at
# 1/125 s). Small sensor: 320x240 pixels of 15 um (4.8 x 3.6 mm) behind an 8 mm lens.
# Run: camsim study exposure scenes/exposure_study.yaml [--out DIR]
name: exposure_study
seed: 11
camera:
  resolution: [320, 240]
  pixel_pitch_um: 15
  focal_length_mm: 8.0
  f_number: 4.0                # replaced by study.f_numbers
  focus_distance_m: 0.6
  circle_of_confusion_um: 15   # one pixel
sensor:
  exposure_time_s: 0.002       # a camsim run of this scene; the study takes study.exposure_times_s
  full_well_e: 10000
illumination:
  illuminant: D65
  illuminance_lux: 500         # white squares at 0.85 x 500 / pi = 135 cd/m^2
targets:
  - type: checkerboard         # 0: near, in focus
    inner_corners: [5, 4]
    square_mm: 25
    position_m: [-0.13, -0.08, 0.6]
  - type: checkerboard         # 1: far, out of focus
    inner_corners: [7, 5]
    square_mm: 80
    position_m: [0.12, -0.4, 2.0]
  - type: emitter              # 2: bright flat patch
    size_m: [0.08, 0.06]
    luminance_cd_m2: 100
    position_m: [0.09, 0.07, 0.59]
  - type: emitter              # 3: dark flat patch
    size_m: [0.08, 0.06]
    luminance_cd_m2: 12
    position_m: [-0.1, 0.09, 0.59]
views:
  poses:
    - name: study
      position_m: [0.0, 0.0, 0.0]
      look_at_m: [0.0, 0.0, 1.0]
motion:
  camera:
    angular_velocity_deg_per_s: [0.0, 60.0, 0.0]   # pan to the right about the camera's y axis
render:
  spp: 64                      # the measured motion blur is a sub-pixel edge shift
  noise_budget: false           # one pass of spp
calibration:
  enabled: false
study:
  f_numbers: [2.8, 4.0, 5.6, 8.0]
  exposure_times_s: [0.001, 0.002, 0.004, 0.008]
  isos: [100, 400]
  flat_patches: [2, 3]
  motion_target: 0
  depth_target: 1
