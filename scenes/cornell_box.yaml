# yaml-language-server: $schema=../camsim/config.schema.json
# Mitsuba's Cornell box (mi.cornell_box()) through camsim's physical camera, path traced in absolute units: the
# lights are scaled so that a lux meter on the middle of the floor, facing up, reads 100 lux (a dim living room),
# and the camera takes the scene's own viewpoint (its perspective sensor at 3.9 units, a unit taken as 1 m here).
#   camsim run scenes/cornell_box.yaml --out runs/cornell_box
# 256x256 pixels of 22.4 um behind an 8 mm lens: the scene sensor's 39.3 deg field of view.
name: cornell_box
seed: 5
scene:
  builtin: cornell_box
  unit_m: 1.0
  camera_from_scene: true
  emitters:
    meter: {position_m: [0.0, -0.99, 0.0], normal: [0.0, 1.0, 0.0], illuminance_lux: 100}
camera:
  resolution: [256, 256]
  pixel_pitch_um: 22.34
  focal_length_mm: 8.0
  f_number: 5.6
  focus_distance_m: 3.9
sensor:
  exposure_time_s: 0.01
render:
  spp: auto                    # path tracing: adaptive, each pixel as many samples as its shot noise needs
  max_spp: 8192
  integrator: {type: path, max_depth: 8}
calibration:
  enabled: false
