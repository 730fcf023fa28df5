"""Colour filter arrays: which channel each photosite records.

A pattern is a small 2-D array of channel letters tiled over the sensor, its element [0, 0] at the top-left pixel
(OpenCV pixel convention). The four Bayer orders are named by their top-left 2x2 block read row by row
(Bayer, US patent 3,971,065). Any 2-D letter array works (custom patterns from the config); ``PATTERNS`` adds
named non-Bayer tiles: RGBW (one green of the Bayer 2x2 made clear, "W"), RCCC (automotive: one red, three clear
"C"; e.g. onsemi AR0231AT), and Fujifilm's X-Trans 6x6 (the layout dcraw/LibRaw and darktable use: 20 G, 8 R,
8 B per tile, every row and column holding all three colours).
"""

import numpy as np

BAYER_PATTERNS = {
    "RGGB": (("R", "G"), ("G", "B")),
    "BGGR": (("B", "G"), ("G", "R")),
    "GRBG": (("G", "R"), ("B", "G")),
    "GBRG": (("G", "B"), ("R", "G")),
}

PATTERNS = {
    **BAYER_PATTERNS,
    "RGBW": (("R", "G"), ("W", "B")),
    "RCCC": (("R", "C"), ("C", "C")),
    "XTRANS": (("G", "G", "R", "G", "G", "B"),
               ("G", "G", "B", "G", "G", "R"),
               ("B", "R", "G", "R", "B", "G"),
               ("G", "G", "B", "G", "G", "R"),
               ("G", "G", "R", "G", "G", "B"),
               ("R", "B", "G", "B", "R", "G")),
}


def pattern_array(pattern):
    """The pattern tile as a 2-D array of channel letters: a name in ``PATTERNS`` or any 2-D array-like of
    letters."""
    if isinstance(pattern, str):
        if pattern not in PATTERNS:
            raise ValueError(f"cfa pattern: unknown name {pattern!r}; allowed: {list(PATTERNS)}")
        pattern = PATTERNS[pattern]
    tile = np.asarray(pattern, dtype=str)
    if tile.ndim != 2:
        raise ValueError(f"cfa pattern: expected a 2-D tile of channel letters, got shape {tile.shape}")
    return tile


def channel_index_map(pattern, shape, channel_names=("R", "G", "B")):
    """[H, W] int array: index into ``channel_names`` of the channel recorded at each pixel."""
    tile = pattern_array(pattern)
    unknown = set(tile.ravel()) - set(channel_names)
    if unknown:
        raise ValueError(f"cfa pattern: channels {sorted(unknown)} not in channel_names {tuple(channel_names)}")
    tile_index = np.vectorize(list(channel_names).index, otypes=[np.intp])(tile)
    height, width = shape
    reps = (-(-height // tile.shape[0]), -(-width // tile.shape[1]))
    return np.tile(tile_index, reps)[:height, :width]


def pattern_mask(pattern, shape, channel_names=("R", "G", "B")):
    """[H, W, C] bool: mask[..., c] is True where the pixel records channel c."""
    index = channel_index_map(pattern, shape, channel_names)
    return index[..., None] == np.arange(len(channel_names))


def mosaic(channels, pattern="RGGB", channel_names=("R", "G", "B")):
    """Sample a full-channel image [H, W, C] through the CFA: raw[y, x] = channels[y, x, c(y, x)].

    One strided copy per tile position (the tile has a few to 36 of them): no [H, W] index map is built."""
    channels = np.asarray(channels)
    tile = pattern_array(pattern)
    unknown = set(tile.ravel()) - set(channel_names)
    if unknown:
        raise ValueError(f"cfa pattern: channels {sorted(unknown)} not in channel_names {tuple(channel_names)}")
    out = np.empty(channels.shape[:2], channels.dtype)
    th, tw = tile.shape
    for dy in range(th):
        for dx in range(tw):
            out[dy::th, dx::tw] = channels[dy::th, dx::tw, list(channel_names).index(tile[dy, dx])]
    return out
