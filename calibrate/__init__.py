"""Calibration of a camera from photos of a target (simulated or real), and comparison with a ground truth.

Works on real photos without a renderer: nothing here imports Mitsuba, ``renderer``, ``sensor`` or ``camsim``.
Modules: ``camera_model`` (camera.json / OpenCV YAML), ``images`` (loading), ``detect`` (checkerboard corners),
``geometric`` (Zhang calibration), ``compare`` (estimate vs truth), ``report`` (result files), ``pipeline``;
``mapping`` (undistortion look-up tables, forward mapping, affine warps), ``lines`` (line straightness),
``projection`` (pixels -> rays -> points on a plane).
"""
