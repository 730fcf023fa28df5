# yaml-language-server: $schema=../camsim/config.schema.json
# Colour calibration scene: the 24-patch ColorChecker (colour-science's BabelColor average spectral
# reflectances, 40 mm patches) under CIE D50 at 500 lux (the illuminant the reference chromaticities are given
# for), seen square-on from 0.75 m by the default 8 mm f/4 camera at 640x480 with 7.5 um pixels (the field of
# view of the 1280x960 3.75 um sensor), Nikon 5100 (NPL) sensitivities, ISO 400 (moderate noise).
# Calibrate with: camsim calibrate colour RUN_DIR
name: colorchecker
seed: 11
camera:
  resolution: [640, 480]
  pixel_pitch_um: 7.5
  focal_length_mm: 8.0
  f_number: 4.0
  focus_distance_m: 0.75
sensor:
  sensitivities: Nikon 5100 (NPL)
  cfa: RGGB
  exposure_time_s: 0.0025     # white patch at ~60 % of full well at ISO 400
  iso: 400
illumination:
  illuminant: D50
  illuminance_lux: 500
targets:
  - type: colorchecker
    chart: BabelColor Average
    patch_mm: 40
    gap_mm: 7
views:
  poses:
    - position_m: [0.0, 0.0, -0.75]
      look_at_m: [0.0, 0.0, 0.0]
render:
  spp: 128                     # two passes of 64; their difference measures the render noise
pipeline:
  demosaic: menon2007
