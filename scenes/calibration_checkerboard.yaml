# yaml-language-server: $schema=../camsim/config.schema.json
# Default calibration run: a 9x6 checkerboard (25 mm squares) seen from 20 generated views by a 1/3-inch
# industrial camera: 1280x960 pixels of 3.75 um (the pixel format of onsemi's AR0134 / Sony's ICX445),
# an 8 mm C-mount lens at f/4 focused at 0.6 m, D65 light at 500 lux (a bright office / lab bench).
name: calibration_checkerboard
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
    count: 20
    distance_m: [0.35, 0.6]
    max_tilt_deg: 45
    look_at_jitter_m: 0.06
    margin_px: 10
render:
  spp: auto                    # adaptive: each pixel as many samples as keep the render's variance under 10 % of
                               # its own photon shot-noise variance: 16-25 in flat regions, more at the edges
  max_spp: 128                 # the edges would need ~2700; near the corners, where they are measured,
  corner_max_spp: 768          # up to 768, so the render's corner noise stays below the sensor's own
