"""The default sensor, defined once: ``sensor.model.SensorModel``'s defaults and the config's (``sensor:`` and
``camera.pixel_pitch_um`` / ``camera.resolution`` in ``camsim.config``) are these values, so a script that builds a
``SensorModel()`` and a config that leaves the sensor out get the same physics. Illustrative, roughly a 3.75 um
CMOS at 12 bit: the full well lands at round(0.39 x 10000) + 64 = 3964 DN, below the white level 4095, at base ISO.
"""
RESOLUTION = (1280, 960)         # (W, H) pixels
PIXEL_PITCH_UM = 3.75
SENSITIVITIES = "Nikon 5100 (NPL)"
PEAK_QE = 0.5
CFA = "RGGB"
FULL_WELL_E = 10000              # electrons
READ_NOISE_E = 4.0               # electrons rms
DARK_CURRENT_E_PER_S = 10.0      # electrons per second at the reference temperature
BASE_GAIN_DN_PER_E = 0.39        # DN per electron at base ISO
BASE_ISO = 100
ISO = 100
ADC_BITS = 12
BLACK_LEVEL_DN = 64
