# Full-frame DSLR / mirrorless sensor: Sony IMX157 class (Sony A7, A99; 24 MP, 5.97 um), RGGB, 14-bit.
# Source: F. Herb, "Sony Exmor Sensoren: Datenblattrekonstruktion IMX157", fhotolab.fherb.de, 2016-09-07:
#   pixel 5.97 um; full well 32,691 e-, temporal dark noise 6.83 e-, QE 77 % at 525 nm and gain 0.51 (taken from
#   Point Grey's EMVA 1288 data of the same-design IMX174, whose pixel area 34.3 um^2 is within 4 % of it).
#   Resolution 6000 x 4000 is the Sony A7's raw size; a 14-bit ADC is the camera's raw depth.
# That page's gain 0.51 is e-/DN at the IMX174's 12-bit output; at 14 bit the full well maps to
# 16383 DN: K = (16383 - 512) / 32691 = 0.4855 DN/e- (black level 512 DN, Sony's 14-bit raw black level).
camera:
  resolution: [6000, 4000]
  pixel_pitch_um: 5.97
sensor:
  sensitivities: Nikon 5100 (NPL)
  cfa: RGGB
  peak_qe: 0.77
  full_well_e: 32691
  read_noise_e: 6.83
  adc_bits: 14
  black_level_dn: 512
  base_gain_dn_per_e: 0.4855
