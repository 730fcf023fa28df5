# yaml-language-server: $schema=../camsim/config.schema.json
# Dolly zoom (perspective versus viewpoint): a bright card (the subject, 8 x 4 cm) 1.5 m in front of a dimmer
# panel (the background, 50 x 38 cm). The camera starts 0.6 m from the subject at 8 mm and backs away to 3 m
# while zooming to 40 mm, focused on the subject: the subject keeps its size in the image, the background grows
# 2.3x and the field of view narrows from 33 to 7 degrees. Pinhole aperture, so the sizes are read on sharp edges.
# Run: camsim study dolly scenes/dolly_zoom.yaml [--out DIR]
name: dolly_zoom
seed: 5
camera:
  resolution: [320, 240]
  pixel_pitch_um: 15
  focal_length_mm: 8.0         # replaced per frame
  f_number: 8.0                # sets the exposure (irradiance) even with the pinhole geometry
  focus_distance_m: 0.6        # replaced per frame: focus follows the subject
  pinhole: true
sensor:
  exposure_time_s: 0.01
illumination:
  illuminance_lux: 0           # the two emitters are the scene
targets:
  - type: emitter              # 0: subject
    size_m: [0.08, 0.04]
    luminance_cd_m2: 150
    position_m: [0.0, 0.0, 0.0]
  - type: emitter              # 1: background, 1.5 m behind
    size_m: [0.5, 0.38]
    luminance_cd_m2: 40
    illuminant: A
    position_m: [0.0, 0.0, 1.5]
views:
  poses:
    - name: dolly
      position_m: [0.0, 0.0, -0.6]     # the direction of the dolly: along this line, towards the subject
      look_at_m: [0.0, 0.0, 0.0]
render:
  spp: 16
  noise_budget: false           # one pass of spp
calibration:
  enabled: false
study:
  focal_lengths_mm: [8, 40]
  frames: 12
  subject_distance_m: 0.6
  subject_target: 0
  background_target: 1
  gif_frame_s: 0.15
