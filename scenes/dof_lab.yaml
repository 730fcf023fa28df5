# yaml-language-server: $schema=../camsim/config.schema.json
# Depth of field in a real scene: the lab bench (scenes/lab/lab_dof.xml: lab_bench.xml plus a dark instrument case
# standing on the table and a softbox lighting it) through a 16 mm lens at 0.82 m from the case, 0.12 m above the
# table, rolled 4 deg so that the case's vertical edges are slanted in the image. The sweep covers f/1.4 to f/4
# focused on the case (0.82 m) and beyond it (2 m). Besides the contact sheet and the depth-of-field table, the
# study finds the scene's measurable depth edges from the per-pixel truth (the case's edges against the back wall
# 1.65 m away) and measures their blur against the c map c = A d1 |1/z - 1/s| at the near side.
#   camsim study dof scenes/dof_lab.yaml --out runs/dof_lab
name: dof_lab
seed: 13
scene:
  file: lab/lab_dof.xml
  unit_m: 1.0
  emitters:               # a lux meter on the case's front face reads 500 lux
    meter: {position_m: [0.05, 0.1805, -0.1], normal: [0.0, 1.0, 0.0], illuminance_lux: 500}
camera:
  resolution: [640, 480]
  pixel_pitch_um: 7.5
  focal_length_mm: 16.0
  f_number: 2.0           # the sweep sets N and the focus distance
  focus_distance_m: 0.82
  circle_of_confusion_um: 7.5   # one pixel
sensor:
  sensitivities: Nikon 5100 (NPL)
  peak_qe: 0.5
  cfa: RGGB
  exposure_time_s: 0.002  # at f/1.4 (the first setting); keep_exposure scales it for the others
  iso: 100
  full_well_e: 10000
  read_noise_e: 4.0
  adc_bits: 12
  black_level_dn: 64
views:
  poses:
    - {name: case, position_m: [0.05, 1.0, -0.12], look_at_m: [0.05, 0.18, -0.11], up: [0.0698, 0.0, -0.9976]}
render:
  spp: auto               # the depth edges the study measures as their shot noise needs, the rest a preview
  max_spp: 162            # (study.sampling: measured); the measured edges' cap: at least the 144 spp of a uniform study
  integrator: {type: path, max_depth: 5}
calibration:
  enabled: false
study:
  f_numbers: [1.4, 2, 4]
  focus_distances_m: [0.82, 2.0]
