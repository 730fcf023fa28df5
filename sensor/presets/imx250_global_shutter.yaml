# Machine-vision global-shutter sensor: Sony IMX250 (Pregius, 5.1 MP, 3.45 um), monochrome, 12-bit readout.
# Sources (each number below cites one):
#  [1] Teledyne DALSA, "Genie Nano Series GigE Vision Camera" user manual, Sony sensor models, "Specifications:
#      M2450" (Sony IMX250): resolution 2464 x 2056, pixel 3.45 x 3.45 um, full well 10.7 ke- (standard design,
#      12-bit), output dynamic range 75.46 dB.
#  [2] EMVA 1288 Release 4.0, section 6.5: DR = mu_e.sat / sigma_d, so sigma_d = 10700 e- / 10^(75.46 / 20)
#      = 1.81 e- (the temporal dark noise implied by [1]).
#  [3] Sony Pregius marketing and camera makers' EMVA reports put the peak QE of the second generation near
#      70 %; no single report was available offline, so peak_qe is an assumption (flagged, not a citation).
camera:
  resolution: [2464, 2056]       # [1]
  pixel_pitch_um: 3.45           # [1]
sensor:
  sensitivities: mono
  cfa: null
  architecture: cfa
  peak_qe: 0.70                  # [3] assumption
  full_well_e: 10700             # [1]
  read_noise_e: 1.81             # [2]
  adc_bits: 12                   # [1] 12-bit standard design
  base_gain_dn_per_e: 0.3827     # (2^12 - 1 - 0) / 10700: full well at the top code, as the 12-bit design of [1]
  black_level_dn: 0
