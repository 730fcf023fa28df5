# yaml-language-server: $schema=../camsim/config.schema.json
# Calibration on a lab bench: the default scene's camera (8 mm lens at f/4 focused at
# 0.6 m) inside a Mitsuba 3 scene, scenes/lab/lab_bench.xml: a bench in the corner of a room (table top, matte grey
# back and side walls, floor), a small window in the back wall and a ceiling light (both D65 area lights), and on
# the table a mug (a mesh, scenes/lab/mug.obj), a can, a ball and a book. camsim's 9x6 checkerboard (25 mm
# squares) and a pocket ColorChecker lie face up on the table; 20 generated views look down at the board from
# 0.35-0.6 m (the default scene's range), tilted up to 45 deg: the board fills most of each image, round it the
# table, in some views part of the chart and, at the edges, the can or the mug. Path traced (interreflection,
# soft shadows); the scene's lights are scaled so that a lux meter lying on the middle of the board reads 500 lux
# (the default scene's light level).
#   camsim run scenes/lab_bench.yaml --out runs/lab_bench
# Scene frame (the XML says more): metres, z DOWN, the origin at the board's first inner corner (calibration
# compares with the truth in the board's frame, and views.generate looks from -z); the table top is the plane
# z = 0.001, so a target at z = 0 with rotation_deg [0, 0, 0] lies face up on it (targets face -z of their frame).
# Render noise: two area lights (a window and a ceiling light, each giving the board about half its light) and
# the walls' interreflection make the path-traced film far noisier than the default scene's distant light. spp:
# auto samples each pixel as its own photon shot noise needs (a sparse pilot of two passes of 36, then one or two
# passes of the count it asks for, multijitter: path tracing reads every dimension), up to max_spp 512 (uniform
# 72 spp measured 50 % of the photon shot-noise variance at mid-grey). So that this takes minutes,
# not an hour, the camera is the default one at half the pixels: 640x480 of 7.5 um (the same field of view), a
# quarter of the exposure time for the same electrons per pixel.
name: lab_bench
seed: 7
scene:
  file: lab/lab_bench.xml
  unit_m: 1.0
  emitters:
    meter: {position_m: [0.1, 0.0625, 0.0], normal: [0.0, 0.0, -1.0], illuminance_lux: 500}
camera:
  resolution: [640, 480]
  pixel_pitch_um: 7.5
  focal_length_mm: 8.0
  f_number: 4.0
  focus_distance_m: 0.6
  circle_of_confusion_um: 7.5      # one pixel
sensor:
  sensitivities: Nikon 5100 (NPL)
  peak_qe: 0.5
  cfa: RGGB
  exposure_time_s: 0.01            # the board's whites at ~70 % of full well (4x the pixel area of 3.75 um)
  iso: 100
  full_well_e: 10000
  read_noise_e: 4.0
  dark_current_e_per_s: 10.0
  adc_bits: 12
  black_level_dn: 64
targets:
  - type: checkerboard             # at the origin, face up: squares x in [-0.025, 0.225], y in [-0.025, 0.15] m
    inner_corners: [9, 6]
    square_mm: 25
    margin_squares: 1
  - type: colorchecker             # a pocket chart (121 x 83 mm) in front of the board, beside the can
    patch_mm: 16
    gap_mm: 3
    border_mm: 5
    position_m: [0.15, 0.25, 0.0]
views:
  generate:
    count: 20
    distance_m: [0.35, 0.6]
    max_tilt_deg: 45
    look_at_jitter_m: 0.06
    margin_px: 10
render:
  spp: auto                        # adaptive: each pixel as many samples as its shot noise needs, up to max_spp
  max_spp: 512
  integrator: {type: path, max_depth: 5}
calibration:
  enabled: true
