# yaml-language-server: $schema=../camsim/config.schema.json
# EMVA 1288 flat field (camsim calibrate radiometric): a uniform equal-energy (CIE E) emitter fills the view of a
# monochrome 640x480 imager behind a 100 mm lens at f/8 (corner cos^4 falloff 0.09 %, so the field is flat to
# well below the configured PRNU). Rendered once; the irradiation series is made by the exposure time.
# Sensor: the default 3.75 um pixel with every noise component the characterisation measures switched on.
name: flat_field
seed: 11
camera:
  resolution: [640, 480]
  pixel_pitch_um: 3.75
  focal_length_mm: 100.0
  f_number: 8.0
  focus_distance_m: 2.0
sensor:
  sensitivities: mono
  cfa: null
  peak_qe: 0.6
  exposure_time_s: 0.004         # camsim run: about half the full well (the EMVA series sets its own times)
  full_well_e: 10000
  read_noise_e: 4.0
  row_noise_e: 1.0
  dark_current_e_per_s: 50.0
  temperature_c: 32.0             # 7 K above the reference: dark current doubles to 100 e-/s
  dark_reference_temperature_c: 25.0
  dark_doubling_k: 7.0
  prnu_pixel_percent: 1.0
  prnu_row_percent: 0.3
  prnu_column_percent: 0.4
  dsnu_pixel_e: 3.0
  dsnu_row_e: 1.0
  dsnu_column_e: 1.5
  base_gain_dn_per_e: 0.39
  adc_bits: 12
  black_level_dn: 64
illumination:
  illuminance_lux: 0              # only the emitter
targets:
  - type: emitter
    size_m: [0.5, 0.5]
    position_m: [0.0, 0.0, 2.0]
    illuminant: E
    luminance_cd_m2: 2000.0
views:
  poses:
    - name: flat
      position_m: [0.0, 0.0, 0.0]
      look_at_m: [0.0, 0.0, 2.0]
render:
  spp: 8                          # two passes of 4 (the render noise is measured from them)
calibration:
  enabled: false
flat_field:
  levels: 60
  linear_fill: 0.9
  saturation_levels: 40
  max_fill: 1.2
  spatial_frames: 16
  spatial_fill: 0.5
