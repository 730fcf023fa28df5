"""Colour calibration from a 24-patch ColorChecker image: locate the patches, average them, fit a colour
correction (3x3, Cheung et al. 2004; root-polynomial, Finlayson et al. 2015, both via colour-science), and report
CIE Delta E 2000 per patch against the chart's reference chromaticities adapted to the output white.

Works on any linear camera-RGB image (no renderer): the patches come from a run's truth (known layout), from
OpenCV's MCC detector (cv2.mcc) on real photos, or from four manually given outer corners.
Also the image-quality metrics CPSNR and per-pixel Delta E 2000 used to compare demosaicing methods.
"""
from __future__ import annotations

import colour
import cv2
import numpy as np

SRGB = colour.RGB_COLOURSPACES["sRGB"]
OUTPUT_WHITE_XY = SRGB.whitepoint  # D65: linear sRGB's white
GRID = (6, 4)
NEUTRALS = slice(18, 24)  # white ... black
ROOT_POLYNOMIAL_DEGREE = 2


def reference_xyz(chart="BabelColor Average", output_white_xy=OUTPUT_WHITE_XY, cat="Bradford"):
    """[24, 3] XYZ (Y of the perfect white = 1) of the chart's published chromaticities (colour.CCS_COLOURCHECKERS,
    xyY under the chart's illuminant, D50 for BabelColor), adapted to ``output_white_xy`` by von Kries in the
    ``cat`` space; and the patch names."""
    data = colour.CCS_COLOURCHECKERS[chart]
    xyy = np.array(list(data.data.values()))
    xyz = colour.xyY_to_XYZ(xyy)
    adapted = colour.adaptation.chromatic_adaptation_VonKries(
        xyz, colour.xy_to_XYZ(data.illuminant), colour.xy_to_XYZ(output_white_xy), transform=cat)
    return adapted, tuple(data.data)


def xyz_to_lab(xyz, white_xy=OUTPUT_WHITE_XY):
    return colour.XYZ_to_Lab(xyz, white_xy)


def linear_srgb_to_xyz(rgb):
    return np.asarray(rgb, np.float64) @ SRGB.matrix_RGB_to_XYZ.T


def xyz_to_linear_srgb(xyz):
    return np.asarray(xyz, np.float64) @ SRGB.matrix_XYZ_to_RGB.T


def delta_e_2000(xyz_a, xyz_b, white_xy=OUTPUT_WHITE_XY):
    """CIEDE2000 (Sharma et al. 2005) between two XYZ arrays, both in CIELAB of ``white_xy``."""
    return colour.delta_E(xyz_to_lab(xyz_a, white_xy), xyz_to_lab(xyz_b, white_xy), method="CIE 2000")


# ---- locating the chart ------------------------------------------------------------------------------------------

def layout_polygons(outer_corners_px, patch_over_pitch=40 / 47):
    """[24, 4, 2] patch corners from the four outer corners of the patch area (top-left of patch 1, top-right of
    patch 6, bottom-right of patch 24, bottom-left of patch 19, in pixels), through the homography of the chart
    plane; patches of side ``patch_over_pitch`` x the patch pitch (40 mm in 47 mm on the X-Rite chart)."""
    cols, rows = GRID
    gap = 1 - patch_over_pitch
    width, height = cols - gap, rows - gap  # patch area in units of the pitch
    src = np.array([[0, 0], [width, 0], [width, height], [0, height]], np.float64)
    homography = cv2.getPerspectiveTransform(src.astype(np.float32), np.asarray(outer_corners_px, np.float32))
    k = np.arange(cols * rows)
    x0, y0 = (k % cols).astype(float), (k // cols).astype(float)
    s = patch_over_pitch
    corners = np.stack([np.stack([x0, y0], 1), np.stack([x0 + s, y0], 1), np.stack([x0 + s, y0 + s], 1),
                        np.stack([x0, y0 + s], 1)], axis=1)
    return cv2.perspectiveTransform(corners.reshape(-1, 1, 2), homography).reshape(24, 4, 2)


def detect_polygons(rgb):
    """[24, 4, 2] patch corners found by OpenCV's Macbeth ColorChecker detector (cv2.mcc, MCC24) on an image
    (linear or encoded RGB; scaled to 8 bit for the detector). Raises ValueError when no chart is found."""
    if not hasattr(cv2, "mcc"):
        raise ValueError("chart detection needs OpenCV's mcc module (opencv-contrib); give --corners instead")
    img = np.asarray(rgb, np.float64)
    img8 = np.clip(img / max(np.percentile(img, 99.5), 1e-12), 0, 1)
    img8 = (colour.cctf_encoding(img8, function="sRGB") * 255).astype(np.uint8)
    detector = cv2.mcc.CCheckerDetector_create()
    detector.setColorChartType(cv2.mcc.MCC24)
    if not detector.process(cv2.cvtColor(img8, cv2.COLOR_RGB2BGR), 1):
        raise ValueError("no ColorChecker found by cv2.mcc; give the chart's four outer corners with --corners")
    checker = detector.getListColorChecker()[0]
    boxes = np.asarray(checker.getColorCharts(), np.float64).reshape(-1, 4, 2)
    if boxes.shape[0] != 24:
        raise ValueError(f"cv2.mcc found {boxes.shape[0]} patches, expected 24")
    return boxes


def check_polygons(polygons, image_shape) -> np.ndarray:
    """``polygons`` [24, 4, 2] if every patch is a finite, convex quadrilateral of at least 4 px^2 inside the
    image, else ValueError."""
    polygons = np.asarray(polygons, np.float64)
    h, w = image_shape[:2]
    if polygons.shape != (24, 4, 2) or not np.all(np.isfinite(polygons)):
        raise ValueError("the chart's patch corners must be 24 x 4 finite (x, y) pixels")
    if np.any(polygons < -0.5) or np.any(polygons[..., 0] > w - 0.5) or np.any(polygons[..., 1] > h - 0.5):
        raise ValueError(f"the chart reaches outside the {w}x{h} image")
    following = np.roll(polygons, -1, axis=1)  # each corner's successor
    edges = following - polygons
    turn = np.roll(edges, -1, axis=1)
    cross = edges[:, :, 0] * turn[:, :, 1] - edges[:, :, 1] * turn[:, :, 0]
    area = 0.5 * np.abs(np.sum(polygons[:, :, 0] * following[:, :, 1] - following[:, :, 0] * polygons[:, :, 1],
                               axis=1))
    if np.any(area < 4.0) or not np.all((cross > 0).all(axis=1) | (cross < 0).all(axis=1)):
        raise ValueError("the chart's patches are degenerate (smaller than 2x2 px, or corners that fold over); "
                         "give the four outer corners in the order top-left, top-right, bottom-right, bottom-left")
    return polygons


def check_neutrals(camera_rgb) -> None:
    """ValueError unless the neutral row (white to black, patches 19-24) gets darker patch by patch and spans at
    least a factor 5, as on every ColorChecker (reflectance 0.9 to 0.03): otherwise the patches were not found."""
    grey = np.asarray(camera_rgb, np.float64)[NEUTRALS].mean(axis=1)
    if not (np.all(np.diff(grey) < 0) and grey[-1] > 0 and grey[0] > 5 * grey[-1]) and not (
            grey[-1] <= 0 < grey[0] and np.all(np.diff(grey) < 0)):
        raise ValueError("no ColorChecker at the given place: the neutral row (white to black) does not get darker "
                         f"patch by patch (means {np.round(grey, 4).tolist()}); check the corners and their order")


def patch_means(image, polygons, shrink=0.6):
    """[K, C] mean of ``image`` inside each polygon shrunk about its centre to ``shrink`` of its size (keeps clear
    of blurred edges), and [K] pixel counts."""
    image = np.asarray(image, np.float64)
    means, counts = [], []
    for poly in np.asarray(polygons, np.float64):
        centre = poly.mean(axis=0)
        inner = centre + shrink * (poly - centre)
        mask = np.zeros(image.shape[:2], np.uint8)
        cv2.fillPoly(mask, [np.rint(inner * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        sel = mask.astype(bool)
        if not sel.any():
            raise ValueError("a chart patch covers no pixel; the chart is too small or outside the image")
        means.append(image[sel].mean(axis=0))
        counts.append(int(sel.sum()))
    return np.array(means), np.array(counts)


# ---- fitting ------------------------------------------------------------------------------------------------------

def chart_white_balance(camera_rgb):
    """g_c = G / c of the summed neutral patches (white to black): the chart's grey axis becomes neutral."""
    neutral = np.asarray(camera_rgb)[NEUTRALS].sum(axis=0)
    return neutral[1] / neutral


def fit_correction(camera_rgb, target_rgb, model="3x3"):
    """Least-squares colour correction camera RGB -> target linear RGB (colour.matrix_colour_correction):
    "3x3": Cheung 2004 with 3 terms (a plain 3x3 matrix); "root_polynomial": Finlayson 2015 degree 2 (6 terms:
    R, G, B, sqrt(RG), sqrt(GB), sqrt(RB)), invariant to exposure."""
    if model == "3x3":
        return colour.matrix_colour_correction(camera_rgb, target_rgb, method="Cheung 2004", terms=3)
    if model == "root_polynomial":
        return colour.matrix_colour_correction(camera_rgb, target_rgb, method="Finlayson 2015",
                                               degree=ROOT_POLYNOMIAL_DEGREE)
    raise ValueError(f"colour model: unknown {model!r}; allowed: 3x3, root_polynomial")


def apply_correction(camera_rgb, matrix, model="3x3"):
    rgb = np.asarray(camera_rgb, np.float64)
    if model == "3x3":
        return rgb @ np.asarray(matrix).T
    flat = np.clip(rgb.reshape(-1, 3), 0, None)
    expanded = colour.characterisation.polynomial_expansion_Finlayson2015(flat, ROOT_POLYNOMIAL_DEGREE, True)
    return (expanded @ np.asarray(matrix).T).reshape(rgb.shape)


def evaluate(camera_rgb, reference, model):
    """Fit on all patches and report Delta E 2000 per patch; and cross-validated: fit on the even-numbered
    patches, test on the odd ones, and the other way round (each patch tested once by a fit that never saw it).
    reference: [24, 3] XYZ in the output white. Returns a dict."""
    target = xyz_to_linear_srgb(reference)
    matrix = fit_correction(camera_rgb, target, model)
    fitted = apply_correction(camera_rgb, matrix, model)
    de = delta_e_2000(linear_srgb_to_xyz(fitted), reference)
    held_out = np.empty(len(camera_rgb))
    for train in (slice(0, None, 2), slice(1, None, 2)):
        idx = np.arange(len(camera_rgb))[train]
        test = np.setdiff1d(np.arange(len(camera_rgb)), idx)
        m = fit_correction(camera_rgb[idx], target[idx], model)
        held_out[test] = delta_e_2000(linear_srgb_to_xyz(apply_correction(camera_rgb[test], m, model)),
                                      reference[test])
    return {"model": model, "matrix": np.asarray(matrix).tolist(), "delta_e_2000": de.tolist(),
            "mean": float(de.mean()), "max": float(de.max()), "cv_delta_e_2000": held_out.tolist(),
            "cv_mean": float(held_out.mean()), "cv_max": float(held_out.max()), "corrected_linear_srgb": fitted}


# ---- image metrics ------------------------------------------------------------------------------------------------

def cpsnr_db(estimate, truth, peak=1.0, crop_px=8):
    """Colour PSNR: 10 log10(peak^2 / MSE) with the MSE over all three channels of the image cropped by
    ``crop_px`` on every side."""
    c = crop_px
    err = (np.asarray(estimate, np.float64) - np.asarray(truth, np.float64))[c:-c or None, c:-c or None]
    return float(10 * np.log10(peak ** 2 / np.mean(err ** 2)))


def mean_delta_e_2000_image(linear_srgb, truth_linear_srgb, crop_px=8):
    """Mean per-pixel CIEDE2000 between two linear-sRGB images (CIELAB of D65, Y = 1 white), cropped."""
    c = crop_px
    a = np.asarray(linear_srgb, np.float64)[c:-c or None, c:-c or None].reshape(-1, 3)
    b = np.asarray(truth_linear_srgb, np.float64)[c:-c or None, c:-c or None].reshape(-1, 3)
    return float(delta_e_2000(linear_srgb_to_xyz(a), linear_srgb_to_xyz(b)).mean())


# ---- plots --------------------------------------------------------------------------------------------------------

def plot_chart(path, rendered_rgb, corrected_rgb, reference_rgb, title=""):
    """Three swatch charts side by side (linear sRGB in, sRGB-encoded for display): as rendered (white balanced,
    camera RGB), corrected, reference."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    for ax, rgb, name in zip(axes, (rendered_rgb, corrected_rgb, reference_rgb),
                             ("as rendered (camera RGB)", "corrected", "reference")):
        swatch = np.asarray(rgb, np.float64).reshape(GRID[1], GRID[0], 3)
        ax.imshow(colour.cctf_encoding(np.clip(swatch, 0, 1), function="sRGB"), interpolation="nearest")
        ax.set_title(name)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_delta_e(path, names, results):
    """Per-patch Delta E 2000 bars, one bar group per model, means as dashed lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 4))
    x = np.arange(len(names))
    width = 0.8 / len(results)
    for i, r in enumerate(results):
        bars = ax.bar(x + (i - (len(results) - 1) / 2) * width, r["delta_e_2000"], width,
                      label=f"{r['model']}: mean {r['mean']:.2f}, max {r['max']:.2f} "
                            f"(cross-validated mean {r['cv_mean']:.2f})")
        ax.axhline(r["mean"], color=bars.patches[0].get_facecolor(), ls="--", lw=1)
    ax.set_xticks(x, names, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("Delta E 2000")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
