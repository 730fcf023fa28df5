# yaml-language-server: $schema=../camsim/config.schema.json
# Depth-of-field study: six slanted edges (5 deg) at 0.3 to 2.4 m, side by side, seen by
# a 640x480 crop of the default 1/3-inch camera (3.75 um pixels, 8 mm lens) with diffraction on. The sweep
# covers f/1.4 to f/22 focused at 0.6 m and at 1.2 m, at ISO 100 and 800 (the second only re-exposes the same render).
#   camsim study dof scenes/dof_study.yaml --out runs/dof
name: dof_study
seed: 11
camera:
  resolution: [640, 480]
  pixel_pitch_um: 3.75
  focal_length_mm: 8.0
  f_number: 4.0              # the sweep sets N and the focus distance
  focus_distance_m: 0.6
  circle_of_confusion_um: 7.5   # two pixels
  diffraction: true
sensor:
  exposure_time_s: 0.0045    # at f/1.4 (the first setting): whites near 60 % of full well
  iso: 100
illumination:
  illuminant: D65
  illuminance_lux: 500
# Six edges, each in its own sixth of the field (the layout is in angles, so focus breathing keeps them apart);
# the nearest in the middle and the farther ones outwards, so that no target shadows another under the light,
# which travels along +z. The edges are slanted 5 deg inside axis-aligned rectangles taller than the field.
targets:
  - {type: edge, position_m: [-0.00740, 0.0, 0.3], size_m: [0.01332, 0.0866], edge_angle_deg: 5}
  - {type: edge, position_m: [0.01110, 0.0, 0.45], size_m: [0.01998, 0.1299], edge_angle_deg: 5}
  - {type: edge, position_m: [-0.04440, 0.0, 0.6], size_m: [0.02664, 0.1732], edge_angle_deg: 5}
  - {type: edge, position_m: [0.06660, 0.0, 0.9], size_m: [0.03996, 0.2597], edge_angle_deg: 5}
  - {type: edge, position_m: [-0.14800, 0.0, 1.2], size_m: [0.05328, 0.3463], edge_angle_deg: 5}
  - {type: edge, position_m: [0.29600, 0.0, 2.4], size_m: [0.10656, 0.6926], edge_angle_deg: 5}
views:
  poses:
    - {name: dof, position_m: [0, 0, 0], look_at_m: [0, 0, 1]}
render:
  spp: 64
  noise_budget: false           # one pass of spp
calibration:
  enabled: false
study:
  f_numbers: [1.4, 2, 2.8, 4, 5.6, 8, 11, 16, 22]
  focus_distances_m: [0.6, 1.2]
  isos: [100, 800]
  keep_exposure: true
