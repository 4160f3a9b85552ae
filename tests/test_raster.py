"""The numpy map pictures: the PNG encoder, the bitmap font, and paths.png's pixels.

``paths.png`` is drawn without matplotlib (:mod:`mcsynth.robots.raster`);
these tests decode what it writes -- with the module's own reader and with
matplotlib's (an independent PNG decoder) -- and check the pixels where an
obstacle, a target's star and a robot's path must be.
"""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest

from mcsynth.robots.raster import (
    ADVANCE, GLYPH_H, GLYPH_W, Canvas, _FONT_ROWS, _glyph, decode_png, encode_png, hex_color,
    text_width)
from mcsynth.robots.render import ROBOT_COLORS, PathsLayout, paths_png
from mcsynth.robots.scenario import parse_scenario

TINY = '''
name = "tiny"
map = """
A . .
. # 1
. . .
"""
[robots]
r1 = "A"
[targets]
T1 = "1"
'''


def _mpl_decode(data: bytes) -> np.ndarray:
    from matplotlib.image import imread
    img = imread(io.BytesIO(data), format="png")
    return np.rint(np.asarray(img)[..., :3] * 255).astype(np.uint8)


def test_png_round_trip_and_matplotlib_agree() -> None:
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, size=(13, 21, 3), dtype=np.uint8)
    data = encode_png(img)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    # IHDR: width, height, 8-bit, colour type 2 (RGB)
    assert struct.unpack(">IIBB", data[16:26]) == (21, 13, 8, 2)
    assert np.array_equal(decode_png(data), img)
    assert np.array_equal(_mpl_decode(data), img)


def test_png_reader_rejects_a_corrupt_chunk() -> None:
    data = bytearray(encode_png(np.zeros((2, 2, 3), dtype=np.uint8)))
    data[20] ^= 0xFF                     # inside IHDR: its CRC no longer matches
    with pytest.raises(ValueError, match="CRC"):
        decode_png(bytes(data))
    with pytest.raises(ValueError):
        encode_png(np.zeros((2, 2), dtype=np.uint8))


def test_font_glyphs_are_well_formed_and_distinct() -> None:
    seen: dict[bytes, str] = {}
    for line in _FONT_ROWS.strip().splitlines():
        name, *rows = line.split(" ")
        assert len(name) == 1 and len(rows) == GLYPH_H, line
        assert all(len(r) == GLYPH_W and set(r) <= {"#", "."} for r in rows), line
        g = _glyph(name)
        assert g.any(), name
        key = g.tobytes()
        assert key not in seen, f"{name!r} draws the same as {seen.get(key)!r}"
        seen[key] = name
    assert not _glyph(" ").any()
    assert np.array_equal(_glyph("\u00e9"), _glyph("?"))   # not in the font


def test_text_is_drawn_where_it_is_anchored() -> None:
    cv = Canvas(40, 20, ss=1)
    cv.text(20, 10, "T1", (0.0, 0.0, 0.0), ha="center", va="center")
    img = cv.rgb()
    ys, xs = np.nonzero(img.sum(axis=2) == 0)
    w = text_width("T1")
    assert w == 2 * ADVANCE - 1
    assert xs.min() >= 20 - w / 2 - 1 and xs.max() <= 20 + w / 2 + 1
    assert ys.min() >= 10 - 4 and ys.max() <= 10 + 4


def test_paths_png_pixels() -> None:
    s = parse_scenario(TINY)
    g = s.grid
    cells = np.array([[0], [1], [2], [2]])       # r1: right, right, stay
    data = paths_png(s, cells, "tiny: validated", ss=3)
    img = decode_png(data)
    assert np.array_equal(img, _mpl_decode(data))
    lay = PathsLayout(g)
    assert img.shape == (lay.height, lay.width, 3)

    def px(x: float, y: float) -> np.ndarray:
        return img[int(y), int(x)].astype(int)

    # the obstacle (cell 4, the centre) is dark grey
    (obst,) = g.obstacles
    assert np.abs(px(*lay.center(obst)) - 0x44).max() <= 2
    # a free cell nothing is drawn on (6, bottom left) is white near its centre
    assert (px(*lay.center(6)) >= 250).all()
    # the target's star (cell 5) is drawn in the star colour at its centre
    star = np.array([round(255 * c) for c in hex_color("#f5b800")])
    tx, ty = lay.center(5)
    assert np.abs(px(tx, ty - 0.04 * lay.cell) - star).max() <= 3
    # r1's path: between the centres of cells 1 and 2 (off the grid line between
    # them), its colour at alpha 0.8 over white
    blue = np.array([round(255 * c) for c in hex_color(ROBOT_COLORS[0])])
    want = np.rint(0.8 * blue + 0.2 * 255)
    (ax, ay), (bx, by) = lay.center(1, lay.path_offset(0, 1)), lay.center(2, lay.path_offset(0, 1))
    assert np.abs(px(ax + 0.3 * (bx - ax), ay + 0.5) - want).max() <= 3
    # no path between cells 3 and 6 (r1 never goes down the left column)
    (cx, cy), (dx, dy) = lay.center(3), lay.center(6)
    assert (px(cx + 0.5, cy + 0.3 * (dy - cy)) >= 250).all()


def test_paths_png_marks_the_failure_and_draws_a_bare_map() -> None:
    s = parse_scenario(TINY)
    lay = PathsLayout(s.grid)
    cells = np.array([[0], [3]])
    img = decode_png(paths_png(s, cells, "tiny: deadlock at step 1", failed_robot=0))
    # the red cross over r1's last cell (3), off the path's square
    fx, fy = lay.center(3)
    r = 0.18 * lay.cell
    red = img[int(fy - r), int(fx - r)].astype(int)
    assert red[0] >= 200 and red[1] <= 60 and red[2] <= 60
    bare = decode_png(paths_png(s, None, ""))
    assert bare.shape == (PathsLayout(s.grid, title=False).height, lay.width, 3)
    # no robot colour anywhere on the bare map
    blue = np.array([round(255 * c) for c in hex_color(ROBOT_COLORS[0])])
    assert not (np.abs(bare.astype(int) - blue).max(axis=2) <= 10).any()


def test_encode_png_compresses_flat_pictures() -> None:
    img = np.full((300, 300, 3), 255, dtype=np.uint8)
    data = encode_png(img)
    assert len(data) < 2000
    assert zlib.decompress(data[data.index(b"IDAT") + 4:-16])[:1] == b"\x00"
