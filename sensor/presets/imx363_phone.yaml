# Phone sensor: Sony IMX363 (Google Pixel 4a main camera), 12 MP, 1.4 um, RGGB, 10-bit.
# Source: ISETCam, sensor/models/sensorIMX363.m (ISET/isetcam on GitHub; the parameters of Lyu et al.,
# "Validation of image systems simulation technology using a Cornell box", arXiv:2105.04106, 2021):
#   rowcol [3024 4032], pixelsize 1.4e-6 m, quantization '10 bit', digitalblacklevel 64, digitalwhitelevel 1023,
#   wellcapacity 6000 e-, readnoise 5 e-, prnu 0.7 (percent), dsnu 0, darkvoltage 0, isounitygain 55,
#   analog gain = ISO / 55.
# Conversion gain: ISETCam sets voltage swing = whitelevel * dn2volts and conversion gain = swing / wellcapacity,
# so the full well maps to the white level at unity gain: K = 1023 DN / 6000 e- = 0.1705 DN/e-.
camera:
  resolution: [4032, 3024]
  pixel_pitch_um: 1.4
sensor:
  sensitivities: Nikon 5100 (NPL)   # ISETCam uses Sony's cf_imx490 filter file, not shipped here
  cfa: RGGB
  full_well_e: 6000
  read_noise_e: 5.0
  prnu_pixel_percent: 0.7
  dark_current_e_per_s: 0.0
  adc_bits: 10
  black_level_dn: 64
  base_iso: 55
  iso: 55
  base_gain_dn_per_e: 0.1705
