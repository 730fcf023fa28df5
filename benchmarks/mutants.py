"""The curated physics mutants of ``benchmarks/mutation.py``: each a plausible bug (id, the file, the exact code
``old`` that occurs once in it and the ``new`` that replaces it, the tests that must catch it, and what it does)."""
from __future__ import annotations

OWN = [
    {"id": "camera-wavelength-strata-0.3", "path": "renderer/camera.py",
     "old": "u = sample1 if self.hero_wavelength else sample1 * 0.25",
     "new": "u = sample1 if self.hero_wavelength else sample1 * 0.3",
     "tests": ["tests/test_wavelength_sampling.py"],
     "what": "wavelength lanes (u + j) / 4 become overlapping, (0.3 u + j / 4) mod 1: biased band integrals"},
    {"id": "camera-hero-quartered", "path": "renderer/camera.py",
     "old": "u = sample1 if self.hero_wavelength else sample1 * 0.25",
     "new": "u = sample1 * 0.25",
     "tests": ["tests/test_wavelength_sampling.py"],
     "what": "the hero wavelength (dispersion, lateral CA) samples only the first quarter of the CDF"},
    {"id": "camera-hero-weight-3", "path": "renderer/camera.py",
     "old": "weight *= mi.Spectrum(4.0, 0.0, 0.0, 0.0)",
     "new": "weight *= mi.Spectrum(3.0, 0.0, 0.0, 0.0)",
     "tests": ["tests/test_wavelength_sampling.py", "tests/test_lens.py"],
     "what": "the hero lane's weight is not 4 x (it stands for four lanes): 25 % dark with lateral CA"},
    {"id": "camera-cos2-instead-of-cos4", "path": "renderer/camera.py",
     "old": "weight *= dr.square(cos2)",
     "new": "weight *= cos2",
     "tests": ["tests/test_render_physics.py"],
     "what": "natural vignetting cos^2 instead of cos^4 of the chief ray"},
    {"id": "cube-band-ramp-outside", "path": "renderer/render.py",
     "old": "wl = np.array([lo - half, lo + half, hi - half, hi + half])",
     "new": "wl = np.array([lo - 2 * half, lo, hi, hi + 2 * half])",
     "tests": ["tests/test_render_physics.py::test_spectral_cube_exr_layout_and_values"],
     "what": "the spectral cube's edge ramps outside the box (the old bug): each band integrates to 1.001"},
    {"id": "noise-budget-no-chi2-median", "path": "camsim/noise_budget.py",
     "old": "typical = float(np.median(var_of_mean / m_sq) / (stats.chi2.median(n - 1) / (n - 1)))",
     "new": "typical = float(np.median(var_of_mean / m_sq))",
     "tests": ["tests/test_emva1288.py::test_noise_budget_relative_variance_and_auto_spp"],
     "what": "the median of a two-sample variance estimate taken as its mean: render noise reported 2.2x low"},
    {"id": "noise-budget-variance-not-of-mean", "path": "camsim/noise_budget.py",
     "old": "var_of_mean = dev_sq / np.float32((n - 1) * n)",
     "new": "var_of_mean = dev_sq / np.float32(n - 1)",
     "tests": ["tests/test_emva1288.py::test_noise_budget_relative_variance_and_auto_spp"],
     "what": "the variance of one pass reported as that of the film (the mean of two): 2x high"},
    {"id": "noise-gaussian-shot-with-dark", "path": "sensor/noise_model.py",
     "old": "            mu += dark_map\n            e = shot_rngs[i].poisson(mu).astype(np.float32)",
     "new": "            mu += dark_map\n            e = np.rint(shot_rngs[i].normal(mu, np.sqrt(mu))).clip(0).astype(np.float32)",
     "tests": ["tests/test_noise_model.py"],
     "what": "shot noise as a rounded Gaussian of the same variance on the branch every run takes (dark noise on)"},
    {"id": "noise-full-well-after-read-noise", "path": "sensor/noise_model.py",
     "old": ("        np.minimum(e, fw, out=e)\n"
             "        if fpn.offset_e is not None:\n"
             "            e += fpn.offset_e[rows]\n"
             "        if row_e is not None:\n"
             "            e += row_e[rows]\n"
             "        if read_noise_on and read_noise_e > 0:\n"
             "            e += read_noise(e.shape, read_noise_e, read_rngs[i], noise.read_noise_distribution, "
             "noise.tukey_lambda)\n"),
     "new": ("        if fpn.offset_e is not None:\n"
             "            e += fpn.offset_e[rows]\n"
             "        if row_e is not None:\n"
             "            e += row_e[rows]\n"
             "        if read_noise_on and read_noise_e > 0:\n"
             "            e += read_noise(e.shape, read_noise_e, read_rngs[i], noise.read_noise_distribution, "
             "noise.tukey_lambda)\n"
             "        np.minimum(e, fw, out=e)\n"),
     "tests": ["tests/test_noise_model.py"],
     "what": "the full-well clip after read noise and DSNU: saturated pixels lose their read noise and offset"},
    {"id": "emva-sigma-d-keeps-quantisation", "path": "calibrate/emva1288.py",
     "old": "sigma_d = _sqrt(var_dark0 - QUANTISATION_VAR_DN2) / k",
     "new": "sigma_d = _sqrt(var_dark0) / k",
     "tests": ["tests/test_emva1288.py"],
     "what": "sigma_d keeps the 1/12 DN^2 quantisation variance: dark noise 1.6 % high at K = 0.39 DN/e-"},
    {"id": "emva-dynamic-range-db-10", "path": "calibrate/emva1288.py",
     "old": "dynamic_range_db=float(20 * np.log10(mu_p_sat / mu_p_min))",
     "new": "dynamic_range_db=float(10 * np.log10(mu_p_sat / mu_p_min))",
     "tests": ["tests/test_emva1288.py"],
     "what": "the dynamic range in dB as a power ratio (10 log10) instead of an amplitude ratio"},
    {"id": "emva-snr-max-db-20", "path": "calibrate/emva1288.py",
     "old": "snr_max_db=float(10 * np.log10(mu_e_sat))",
     "new": "snr_max_db=float(20 * np.log10(mu_e_sat))",
     "tests": ["tests/test_emva1288.py"],
     "what": "SNR_max in dB from mu_e.sat as an amplitude: 20 log10 mu_e.sat instead of 20 log10 sqrt(mu_e.sat)"},
    {"id": "srgb8-threshold-off-by-one", "path": "sensor/isp.py",
     "old": "    out += x >= next_threshold[index]",
     "new": "    out += x > next_threshold[index]",
     "tests": ["tests/test_sensor.py"],
     "what": "the 8-bit sRGB table rounds values exactly on a code boundary down"},
]


SENSOR = [{'id': 'sensor-dark-temperature-sign',
  'path': 'sensor/noise_model.py',
  'old': '    return dark_current_e_per_s * 2.0 ** ((temperature_c - reference_temperature_c) / doubling_k)\n',
  'new': '    return dark_current_e_per_s * 2.0 ** ((reference_temperature_c - temperature_c) / doubling_k)\n',
  'tests': ['tests/test_noise_model.py::test_dark_current_doubles_every_doubling_temperature'],
  'what': 'sign error in the Arrhenius-style doubling law: dark current halves (instead of doubles) every T_d '
          'kelvin above the reference temperature, so a hot sensor looks cooler than a cold one'},
 {'id': 'sensor-tukey-read-noise-unnormalised',
  'path': 'sensor/noise_model.py',
  'old': '    return (tukey_lambda_quantile(u, lam) * (sigma_e / tukey_lambda_sd(lam))).astype(np.float32)\n',
  'new': '    return (tukey_lambda_quantile(u, lam) * sigma_e).astype(np.float32)\n',
  'tests': ['tests/test_noise_model.py::test_tukey_lambda_shape_recovered_from_a_dark_frame'],
  'what': 'missing correction: Tukey-lambda read noise scaled by sigma_r without dividing by the standard Tukey '
          'SD, so the read-noise standard deviation is sd(lambda) x sigma_r (1.81x at lambda = 0)'},
 {'id': 'sensor-fpn-row-part-along-columns',
  'path': 'sensor/noise_model.py',
  'old': '        out += np.float32(row) * r_rng.standard_normal((height, 1) + extra, dtype=np.float32)\n',
  'new': '        out += np.float32(row) * r_rng.standard_normal((1, width) + extra, dtype=np.float32)\n',
  'tests': ['tests/test_noise_model.py::test_fixed_pattern_parts_have_their_configured_sigma'],
  'what': 'row/column axis mix-up in the fixed-pattern split: the per-row PRNU/DSNU component is drawn as one '
          'value per column, so row banding vanishes and column banding gets the row sigma added'},
 {'id': 'sensor-analog-gain-before-read-noise',
  'path': 'sensor/noise_model.py',
  'old': '        if read_noise_on and read_noise_e > 0:\n'
         '            e += read_noise(e.shape, read_noise_e, read_rngs[i], noise.read_noise_distribution, '
         'noise.tukey_lambda)\n'
         '        e *= k\n',
  'new': '        e *= k\n'
         '        if read_noise_on and read_noise_e > 0:\n'
         '            e += read_noise(e.shape, read_noise_e, read_rngs[i], noise.read_noise_distribution, '
         'noise.tukey_lambda)\n',
  'tests': ['tests/test_noise_model.py::test_tukey_lambda_shape_recovered_from_a_dark_frame',
            'tests/test_sensor.py::test_read_noise_draws_independent_of_shot_switch'],
  'what': 'gain applied in the wrong place: the conversion gain K multiplies the charge before the read noise is '
          'added, so read noise (specified in e-) lands in DN and no longer scales with ISO'},
 {'id': 'adc-iso-gain-inverted',
  'path': 'sensor/adc.py',
  'old': '    return base_gain_dn_per_e * iso / base_iso\n',
  'new': '    return base_gain_dn_per_e * base_iso / iso\n',
  'tests': ['tests/test_sensor.py::test_adc_gain_black_level_and_clipping'],
  'what': 'inverted ISO ratio in the conversion gain: doubling ISO halves K [DN/e-] instead of doubling it, so '
          'higher ISO gives darker raw frames'},
 {'id': 'adc-full-well-dn-without-black',
  'path': 'sensor/adc.py',
  'old': '    return int(min(np.rint(full_well_e * gain_dn_per_e) + black_level_dn, white_level_dn(adc_bits)))\n',
  'new': '    return int(min(np.rint(full_well_e * gain_dn_per_e), white_level_dn(adc_bits)))\n',
  'tests': ['tests/test_sensor.py::test_adc_gain_black_level_and_clipping',
            'tests/test_sensor.py::test_full_well_clipping',
            'tests/test_noise_model.py::test_full_well_and_adc_clip_are_separate_limits'],
  'what': 'missing black-level offset in the raw saturation level: the reported full-well DN is black_level_dn '
          "too low, so real saturated pixels sit above the metadata's saturation code"},
 {'id': 'radiometry-band-scale-divided',
  'path': 'sensor/radiometry.py',
  'old': '    scale = (irradiance_factor(f_number, focal_length_m, image_distance_m) * band_scale * '
         'pixel_area_m2\n',
  'new': '    scale = (irradiance_factor(f_number, focal_length_m, image_distance_m) / band_scale * '
         'pixel_area_m2\n',
  'tests': ['tests/test_sensor.py::test_mean_electrons_flat_band_image',
            'tests/test_sensor.py::test_band_convention_matches_photon_count'],
  'what': 'inverted band-normalisation convention: the rendered band integrals (B_c / band_scale) are divided by '
          'band_scale again instead of multiplied back, so the electron count is off by band_scale^2'},
 {'id': 'exposure-ev-fnumber-not-squared',
  'path': 'sensor/exposure.py',
  'old': '    return np.log2(np.asarray(f_number, float) ** 2 / np.asarray(exposure_time_s, float))\n',
  'new': '    return np.log2(np.asarray(f_number, float) / np.asarray(exposure_time_s, float))\n',
  'tests': ['tests/test_exposure_motion.py::test_exposure_value_stops'],
  'what': 'wrong exponent in EV = log2(N^2 / t): with N instead of N^2 a full stop of aperture (sqrt 2 in N) '
          'counts as half a stop, breaking reciprocity between aperture and shutter'},
 {'id': 'exposure-centre-weight-half-pixel',
  'path': 'sensor/exposure.py',
  'old': '    return np.exp(-(((x - 0.5 * (w - 1)) ** 2 + (y - 0.5 * (h - 1)) ** 2) / (2.0 * sigma * sigma)))\n',
  'new': '    return np.exp(-(((x - 0.5 * w) ** 2 + (y - 0.5 * h) ** 2) / (2.0 * sigma * sigma)))\n',
  'tests': ['tests/test_exposure_motion.py::test_auto_exposure_modes_hit_their_targets'],
  'what': 'off-by-one (half pixel) in the centre-weighted metering centre: the Gaussian is centred at (W/2, H/2) '
          'instead of the pixel-centre midpoint ((W-1)/2, (H-1)/2), biasing the metered exposure'},
 {'id': 'isp-gray-world-equal-photosite-counts',
  'path': 'sensor/isp.py',
  'old': '                 / np.bincount(index, minlength=len(channel_names)))\n',
  'new': '                 / (index.size / len(channel_names)))\n',
  'tests': ['tests/test_sensor.py::test_white_balance_makes_illuminant_white_neutral'],
  'what': "biased gray-world estimator on a mosaic: each channel's sum is divided by N/C as if every channel had "
          'the same number of photosites; on Bayer the greens (half the sites) are over-counted and R/B gains '
          'come out 2x too large'},
 {'id': 'isp-ccm-not-transposed',
  'path': 'sensor/isp.py',
  'old': '    return np.linalg.solve(kkt, rhs)[:3].T\n',
  'new': '    return np.linalg.solve(kkt, rhs)[:3]\n',
  'tests': ['tests/test_sensor.py::test_ccm_on_colorchecker',
            'tests/test_sensor.py::test_develop_grey_card_end_to_end'],
  'what': 'swapped order (missing transpose) of the white-preserving constrained CCM: the KKT solution m (a @ m = '
          't) is returned as M instead of m^T, so rgb @ M.T applies the transposed matrix, colours are wrong and '
          'white is no longer preserved'},
 {'id': 'cfa-mosaic-transposed-tile',
  'path': 'sensor/cfa.py',
  'old': '            out[dy::th, dx::tw] = channels[dy::th, dx::tw, list(channel_names).index(tile[dy, dx])]\n',
  'new': '            out[dy::th, dx::tw] = channels[dy::th, dx::tw, list(channel_names).index(tile[dx, dy])]\n',
  'tests': ['tests/test_sensor.py::test_mosaic_picks_pattern_channel',
            'tests/test_noise_model.py::test_mosaic_matches_index_map_for_every_named_pattern'],
  'what': 'row/column swap in the CFA tile lookup: each photosite records the channel of the transposed tile '
          '(GRBG behaves as GBRG, X-Trans and RGBW scrambled; RGGB/BGGR unaffected), so colours swap'},
 {'id': 'spectral-qe-peak-of-grid',
  'path': 'sensor/spectral.py',
  'old': '    return peak_qe * relative / table.max(), names\n',
  'new': '    return peak_qe * relative / relative.max(), names\n',
  'tests': ['tests/test_sensor.py::test_quantum_efficiency_scaling_and_mono'],
  'what': 'QE normalised by the peak of the requested wavelength grid instead of the tabulated peak: QE then '
          'depends on the sampling (a coarse grid that misses the peak inflates every channel; a grid outside the '
          'table gives 0/0)'},
 {'id': 'demosaic-bayer-green-phases-swapped',
  'path': 'sensor/demosaic_bayer.py',
  'old': '    return {"R": (ry, rx), "B": (by, bx), "Gr": (ry, 1 - rx), "Gb": (by, 1 - bx)}\n',
  'new': '    return {"R": (ry, rx), "B": (by, bx), "Gr": (1 - ry, rx), "Gb": (1 - by, bx)}\n',
  'tests': ['tests/test_dng_demosaic.py::test_own_malvar_menon_equal_colour_demosaicing',
            'tests/test_dng_demosaic.py::test_every_method_every_bayer_order'],
  'what': "off-by-one in the Bayer phase offsets: 'green in the red row' is taken one row down (the green in the "
          'red column), swapping Gr and Gb, so Malvar/Menon interpolate R and B along the wrong axis at green '
          'sites (colour fringing)'},
 {'id': 'model-dark-mean-ignores-temperature',
  'path': 'sensor/model.py',
  'old': '        dark_mean_e = self.dark_current_at_temperature_e_per_s * exposure_time_s\n',
  'new': '        dark_mean_e = self.dark_current_e_per_s * exposure_time_s\n',
  'tests': ['tests/test_noise_model.py::test_dark_current_doubles_every_doubling_temperature'],
  'what': 'missing temperature correction: the exposure uses the reference-temperature dark current, so the dark '
          'charge does not grow with sensor temperature (4x too little at T_ref + 2 T_d)'}]

OPTICS = [{'id': 'optics-irradiance-missing-square',
  'path': 'optics/thin_lens.py',
  'old': '    return np.pi / (4.0 * f_number**2) * (focal_length_m / image_distance_m) ** 2\n',
  'new': '    return np.pi / (4.0 * f_number**2) * (focal_length_m / image_distance_m)\n',
  'tests': ['tests/test_sensor.py::test_irradiance_factor_hand_values',
            'tests/test_assembly.py::test_one_function_per_formula',
            'tests/test_render_physics.py::test_uniform_emitter_gives_camera_equation_electrons_and_cos4'],
  'what': 'Camera-equation G uses f/d1 instead of (f/d1)^2 (working f-number correction not squared): close-focus '
          'sensor irradiance too high (pi/32 instead of pi/64 at 1:1).'},
 {'id': 'optics-K-uses-f-not-d1',
  'path': 'optics/thin_lens.py',
  'old': '        d1 = self.image_distance_m\n        cx, cy = self.principal_point_px\n',
  'new': '        d1 = self.focal_length_m\n        cx, cy = self.principal_point_px\n',
  'tests': ['tests/test_optics.py::test_image_distance_and_focal_length_in_pixels',
            'tests/test_assembly.py::test_one_function_per_formula',
            'tests/test_render_physics.py::test_truth_projection_lands_on_detected_corners'],
  'what': 'Intrinsic f_x = f / p instead of d1 / p: the truth K ignores focus breathing, so ground-truth '
          'projections disagree with the render by d1/f (1.4 % scale at 0.6 m).'},
 {'id': 'optics-hyperfocal-missing-plus-f',
  'path': 'optics/thin_lens.py',
  'old': '        hyperfocal = f * f / (n * circle_of_confusion_m) + f\n',
  'new': '        hyperfocal = f * f / (n * circle_of_confusion_m)\n',
  'tests': ['tests/test_optics.py::test_blur_circle_and_depth_of_field',
            'tests/test_blur.py::test_edges_at_the_depth_of_field_limits_show_the_circle_of_confusion'],
  'what': 'Approximate hyperfocal H = f^2/(N c) mixed with the exact near/far formulas: the DoF limits no longer '
          'sit where the blur circle equals c.'},
 {'id': 'diffraction-airy-v-uses-2pi',
  'path': 'optics/diffraction.py',
  'old': '    v = np.pi * np.asarray(r_m, dtype=float) / (wavelength_m * f_number)\n',
  'new': '    v = 2.0 * np.pi * np.asarray(r_m, dtype=float) / (wavelength_m * f_number)\n',
  'tests': ['tests/test_diffraction.py::test_airy_first_zero_is_at_1_22_lambda_n',
            'tests/test_diffraction.py::test_airy_encircled_energy_is_rayleighs',
            'tests/test_diffraction.py::test_fft_convolution_of_a_point_gives_the_sampled_airy_psf'],
  'what': 'Airy argument 2 pi r/(lambda N) (NA taken as 1/N instead of 1/(2N)): first dark ring at 0.61 lambda N '
          'and the PSF no longer integrates to 1.'},
 {'id': 'diffraction-otf-missing-sqrt',
  'path': 'optics/diffraction.py',
  'old': '    return 2.0 / np.pi * (np.arccos(x) - x * np.sqrt(1.0 - x * x))\n',
  'new': '    return 2.0 / np.pi * (np.arccos(x) - x * (1.0 - x * x))\n',
  'tests': ['tests/test_diffraction.py::test_fft_convolution_of_a_point_gives_the_sampled_airy_psf',
            'tests/test_diffraction.py::test_channel_psf_equals_the_per_wavelength_sum_for_one_illuminant_on_grey'],
  'what': 'Circular-pupil OTF with x (1 - x^2) instead of x sqrt(1 - x^2): mid-frequency MTF too high by up to ~4 '
          '%, the convolved PSF no longer the Airy pattern.'},
 {'id': 'lens-jacobian-missing-factor-2',
  'path': 'optics/lens.py',
  'old': '    g = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))   # d radial / d(r^2), times 2\n',
  'new': '    g = (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))   # d radial / d(r^2), times 2\n',
  'tests': ['tests/test_lens.py::test_distortion_jacobian_matches_finite_differences',
            'tests/test_lens.py::test_newton_inversion_converges_to_a_micropixel_and_agrees_with_opencv'],
  'what': 'Chain rule d(r^2)/dx = 2x dropped in the Brown-Conrady Jacobian: wrong areal magnification det J '
          '(distorted-lens irradiance) and a Newton inversion that no longer converges in 6 steps.'},
 {'id': 'lens-overlap-kite-quarter',
  'path': 'optics/lens.py',
  'old': '        t3 = 0.5 * np.sqrt(np.maximum((-s + a + b) * (s + a - b) * (s - a + b) * (s + a + b), 0.0))\n',
  'new': '        t3 = 0.25 * np.sqrt(np.maximum((-s + a + b) * (s + a - b) * (s - a + b) * (s + a + b), 0.0))\n',
  'tests': ['tests/test_lens.py::test_circle_overlap_area_limits',
            'tests/test_lens.py::test_vignetting_stop_matches_two_circle_overlap'],
  'what': "Heron's 1/4 (one triangle) used for the kite of two triangles in the circle-circle overlap: "
          'lens-shaped area too large, mechanical vignetting under-predicted.'},
 {'id': 'camera-film-offset-no-half-pixel',
  'path': 'renderer/camera.py',
  'old': '        self.film_offset = dr.opaque(mi.Vector2f, [-(offset[i] - 0.5 - principal_point[i]) * pitch[i]\n',
  'new': '        self.film_offset = dr.opaque(mi.Vector2f, [-(offset[i] - principal_point[i]) * pitch[i]\n',
  'tests': ['tests/test_render_physics.py::test_truth_projection_lands_on_detected_corners',
            'tests/test_render_physics.py::test_principal_point_offset_and_non_square_pixels_land_where_K_says',
            'tests/test_lens.py::test_distorted_render_lands_on_the_truth_projection'],
  'what': 'Mitsuba (pixel centre at 0.5) vs OpenCV (centre at 0) half-pixel shift dropped: the rendered image is '
          'offset by half a pixel from the K [R|t] ground truth.'},
 {'id': 'camera-cos3-falloff',
  'path': 'renderer/camera.py',
  'old': '            weight *= dr.square(cos2)\n',
  'new': '            weight *= cos2 * dr.sqrt(cos2)\n',
  'tests': ['tests/test_render_physics.py::test_uniform_emitter_gives_camera_equation_electrons_and_cos4'],
  'what': 'Natural vignetting cos^3(theta) instead of cos^4(theta) in the ideal-lens ray weight: image corners '
          'too bright.'},
 {'id': 'camera-detj-multiplies',
  'path': 'renderer/camera.py',
  'old': '            weight *= dr.square(dr.rcp(1.0 + dr.square(x) + dr.square(y))) / area\n',
  'new': '            weight *= dr.square(dr.rcp(1.0 + dr.square(x) + dr.square(y))) * area\n',
  'tests': ['tests/test_lens.py::test_flat_field_falls_off_as_cos4_over_det_j'],
  'what': 'Areal magnification det J m^2 multiplied instead of divided: a barrel lens darkens its corners instead '
          'of brightening them (flux conservation inverted).'},
 {'id': 'motion-angular-velocity-no-frame-flip',
  'path': 'renderer/motion.py',
  'old': '[float(v) for v in CV_TO_MITSUBA @ motion.angular_velocity_rad_per_s]',
  'new': '[float(v) for v in motion.angular_velocity_rad_per_s]',
  'tests': ['tests/test_exposure_motion.py::test_panning_camera_blur_length_is_speed_times_time',
            'tests/test_exposure_motion.py::test_rolling_shutter_skew_is_image_speed_times_line_time'],
  'what': 'OpenCV-frame angular velocity passed to the Mitsuba-frame plugin without the x/y flip: pans and tilts '
          'turn the wrong way (blur shift and rolling-shutter skew reversed).'},
 {'id': 'motion-from-poses-world-frame-delta',
  'path': 'optics/motion.py',
  'old': '        r = rotation_log(R0 @ R1.T)\n',
  'new': '        r = rotation_log(R1.T @ R0)\n',
  'tests': ['tests/test_exposure_motion.py::test_two_poses_interpolate_by_slerp',
            'tests/test_exposure_motion.py::test_end_pose_config_reaches_the_end_pose'],
  'what': 'Swapped order: world-frame increment C1 C0^T used as the body-frame rate C0^T C1, so the camera does '
          'not reach the end pose (wrong slerp).'},
 {'id': 'poses-pitch-sign',
  'path': 'optics/poses.py',
  'old': '    c2w = _rot(1, yaw) @ _rot(0, -pitch) @ _rot(2, roll)\n',
  'new': '    c2w = _rot(1, yaw) @ _rot(0, pitch) @ _rot(2, roll)\n',
  'tests': ['tests/test_render_physics.py::test_pose_conventions'],
  'what': "Pitch sign not negated for OpenCV's y-down frame: positive pitch tilts the view up instead of down."},
 {'id': 'projection-R-not-transposed',
  'path': 'optics/projection.py',
  'old': '    cam = np.asarray(points_world, dtype=np.float64).reshape(-1, 3) @ np.asarray(R, '
         'dtype=np.float64).T\n',
  'new': '    cam = np.asarray(points_world, dtype=np.float64).reshape(-1, 3) @ np.asarray(R, dtype=np.float64)\n',
  'tests': ['tests/test_assembly.py::test_studies_project_through_the_distortion',
            'tests/test_calibrate_unit.py::test_opencv_yaml_reads_back'],
  'what': 'Row-vector product without the transpose applies R^T (camera-to-world) instead of R: ground-truth '
          'projections land in the wrong place for any rotated view.'},
 {'id': 'spectra-band-centre-is-left-edge',
  'path': 'optics/spectra.py',
  'old': '    return 0.5 * (edges[1:] + edges[:-1]), edges\n',
  'new': '    return edges[:-1], edges\n',
  'tests': ['tests/test_render_physics.py::test_spectral_cube_exr_layout_and_values'],
  'what': 'Bin-edge vs bin-centre convention: spectral-cube bands are labelled half a band width short (415 nm '
          'band written as 400 nm).'}]

CALIBRATE = [{'id': 'emva-temporal-var-no-half',
  'path': 'calibrate/emva1288.py',
  'old': '    return 0.5 * (mean_a + mean_b), 0.5 * (np.mean(diff * diff) - (mean_a - mean_b) ** 2)',
  'new': '    return 0.5 * (mean_a + mean_b), np.mean(diff * diff) - (mean_a - mean_b) ** 2',
  'tests': ['tests/test_emva1288.py::test_temporal_stats_of_a_pair',
            'tests/test_emva1288.py::test_recovers_the_configured_truth'],
  'what': 'var(A - B) = 2 sigma_y^2 but the 1/2 is dropped: every temporal variance doubles, so K doubles and '
          'eta, saturation capacity, sigma_d, DSNU and dark current shrink.'},
 {'id': 'emva-spatial-stack-var-ddof0',
  'path': 'calibrate/emva1288.py',
  'old': 'var_stack = stack.var(axis=0, ddof=1).mean()',
  'new': 'var_stack = stack.var(axis=0).mean()',
  'tests': ['tests/test_emva1288.py::test_spatial_stats_split_row_column_pixel'],
  'what': 'biased (1/L) temporal variance of the L-frame stack: too little temporal noise sigma^2/L is removed, '
          'so s_y^2 and the pixel part of DSNU/PRNU come out high (+2 % on s_y.pixel).'},
 {'id': 'emva-spatial-row-col-axes-swapped',
  'path': 'calibrate/emva1288.py',
  'old': '    s2_cav = np.mean((avg.mean(axis=0) - mu) ** 2) - var_stack / (n_frames * m)\n'
         '    s2_rav = np.mean((avg.mean(axis=1) - mu) ** 2) - var_stack / (n_frames * n)',
  'new': '    s2_cav = np.mean((avg.mean(axis=1) - mu) ** 2) - var_stack / (n_frames * m)\n'
         '    s2_rav = np.mean((avg.mean(axis=0) - mu) ** 2) - var_stack / (n_frames * n)',
  'tests': ['tests/test_emva1288.py::test_spatial_stats_split_row_column_pixel'],
  'what': 'column means taken over the wrong axis (row means, and vice versa): the row and column non-uniformity '
          'are exchanged in the DSNU/PRNU split (and mis-corrected for temporal noise).'},
 {'id': 'emva-dark-var-polyfit-order-swapped',
  'path': 'calibrate/emva1288.py',
  'old': 'var_slope, var_dark0 = np.polyfit(times, ptc.var_y_dark, 1)',
  'new': 'var_dark0, var_slope = np.polyfit(times, ptc.var_y_dark, 1)',
  'tests': ['tests/test_emva1288.py::test_recovers_the_configured_truth',
            'tests/test_emva1288.py::test_command_end_to_end'],
  'what': 'np.polyfit returns [slope, intercept]; unpacked the other way the slope of sigma_y.dark^2(t) is taken '
          'as the t -> 0 dark variance: sigma_d, mu_e.min and DR wrong, variance dark current wrong.'},
 {'id': 'emva-mu-e-min-no-half',
  'path': 'calibrate/emva1288.py',
  'old': 'mu_e_min = 0.5 + np.sqrt(0.25 + (sigma_y_dark / k) ** 2)',
  'new': 'mu_e_min = np.sqrt(0.25 + (sigma_y_dark / k) ** 2)',
  'tests': ['tests/test_emva1288.py'],
  'what': 'the leading 1/2 of the SNR = 1 root mu_e.min = 1/2 + sqrt(1/4 + sigma_d.tot^2) is dropped: absolute '
          'sensitivity threshold 10 % low, mu_p.min low, dynamic range ~1 dB high.'},
 {'id': 'mtf-freq-axis-not-oversampled',
  'path': 'calibrate/mtf.py',
  'old': 'freq = np.fft.rfftfreq(n, d=bin_px)',
  'new': 'freq = np.fft.rfftfreq(n)',
  'tests': ['tests/test_mtf.py::test_gaussian_edge_gives_the_analytic_mtf50',
            'tests/test_mtf.py::test_point_sampled_gaussian_edge_has_no_pixel_aperture'],
  'what': 'FFT frequencies of the 4x oversampled LSF left in cycles per 1/4-px bin instead of cycles per pixel: '
          'every frequency (MTF50, lp/mm) is reported 4x too low, the bin/diff corrections mis-scaled.'},
 {'id': 'mtf50-interpolation-sign',
  'path': 'calibrate/mtf.py',
  'old': '(mtf[k - 1] - level) * (frequency[k] - frequency[k - 1]) / (mtf[k - 1] - mtf[k])',
  'new': '(level - mtf[k - 1]) * (frequency[k] - frequency[k - 1]) / (mtf[k - 1] - mtf[k])',
  'tests': ['tests/test_mtf.py::test_gaussian_edge_gives_the_analytic_mtf50',
            'tests/test_mtf.py::test_point_sampled_gaussian_edge_has_no_pixel_aperture'],
  'what': 'sign error in the linear interpolation of the 0.5 crossing: it steps back from the last sample above '
          '0.5 instead of forward, so MTF50 (and MTF10 etc.) is biased low by up to two FFT bins.'},
 {'id': 'mtf-no-estimator-filter-correction',
  'path': 'calibrate/mtf.py',
  'old': 'mtf = spectrum / spectrum[0] / (np.sinc(freq * bin_px) * h_diff)',
  'new': 'mtf = spectrum / spectrum[0]',
  'tests': ['tests/test_mtf.py::test_diffraction_limited_lens_gives_the_analytic_diffraction_mtf'],
  'what': 'the 1/4-px binning (sinc(f/4)) and central-difference (sin(pi f/2)/(pi f/2)) filters of the estimator '
          'are not divided out: the system MTF reads low, 3 % at Nyquist/2 and ~9 % at 0.42 cy/px.'},
 {'id': 'blur-second-moment-no-pixel-box',
  'path': 'calibrate/blur.py',
  'old': 'diameter_px=float(4.0 * np.sqrt(max(var - 1.0 / 12.0, 0.0)))',
  'new': 'diameter_px=float(4.0 * np.sqrt(var))',
  'tests': ['tests/test_blur.py::test_second_moment_of_a_pixelated_disc_gives_its_diameter'],
  'what': "the pixel box's 1/12 px^2 is not subtracted from the point image's second moment: the blur-circle "
          'diameter c = 4 sqrt(var) reads high (+7.7 % at 3 px, +0.7 % at 10 px).'},
 {'id': 'projection-rays-not-normalised',
  'path': 'calibrate/projection.py',
  'old': '    return rays / np.linalg.norm(rays, axis=1, keepdims=True)\n',
  'new': '    return rays\n',
  'tests': ['tests/test_measure.py::test_rays_and_plane_points_invert_the_projection'],
  'what': 'the ray (x, y, 1) is not normalised: the plane points are unchanged but lambda, reported as the '
          'distance from the camera centre, is |(x, y, 1)| times too short off-axis.'},
 {'id': 'compare-rotation-error-missing-transpose',
  'path': 'calibrate/compare.py',
  'old': 'cv2.Rodrigues(e.R @ t.R.T)[0]',
  'new': 'cv2.Rodrigues(e.R @ t.R)[0]',
  'tests': ['tests/test_calibrate_unit.py::test_compare_identical_is_zero_and_projection_rms_sees_perturbation'],
  'what': 'the relative rotation is formed as R_est R_true instead of R_est R_true^T: the reported per-view '
          'rotation error is the angle of the composed rotation, not of the difference.'},
 {'id': 'geometric-fix-aspect-std-copied-wrong-way',
  'path': 'calibrate/geometric.py',
  'old': '        std_int[0] = std_int[1] * K[0, 0] / K[1, 1]\n',
  'new': '        std_int[1] = std_int[0] * K[1, 1] / K[0, 0]\n',
  'tests': ['tests/test_calibrate_real.py::test_classic_matches_published_within_3_sigma'],
  'what': 'with the aspect ratio fixed OpenCV reports std 0 for the tied fx; propagating in the wrong direction '
          'copies that 0 onto fy: both focal-length standard deviations reported as 0.'},
 {'id': 'colour-cv-tests-on-training-patches',
  'path': 'calibrate/colour.py',
  'old': '        test = np.setdiff1d(np.arange(len(camera_rgb)), idx)\n',
  'new': '        test = idx\n',
  'tests': ['tests/test_colour_calibration.py::test_calibrate_colour_targets'],
  'what': "cross-validation leaks: each half-fit is scored on the patches it was fitted to, so the 'held-out' "
          'Delta E 2000 (cv_mean, cv_max) is optimistic, below even the full-fit mean.'}]

MUTANTS = OWN + SENSOR + OPTICS + CALIBRATE
