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
    {"id": "srgb8-threshold-off-by-one", "path": "sensor/isp.py",
     "old": "    out += x >= next_threshold[index]",
     "new": "    out += x > next_threshold[index]",
     "tests": ["tests/test_sensor.py"],
     "what": "the 8-bit sRGB table rounds values exactly on a code boundary down"},
]


MUTANTS = OWN
