"""The numpy-only camera physics every stage shares (no renderer, no stage imports): the thin lens and the camera
equation (``thin_lens``), lens aberrations (``lens``: distortion, dispersion, lateral CA, vignetting stop),
diffraction (``diffraction``), world -> pixel projection (``projection``), poses (``poses``), time and motion
(``motion``), spectra and photometry (``spectra``) and the geometry of camsim's targets (``targets``)."""
