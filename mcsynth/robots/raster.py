"""A small RGB rasterizer and PNG encoder for map pictures, in numpy alone.

The flow's ``paths.png`` (the map with each robot's path) is drawn here
instead of with matplotlib, whose import alone costs more than the rest
of writing a design directory.  Shapes (rectangles, thick polylines,
discs, stars, crosses) are drawn into a supersampled float canvas and
box-filtered down, which anti-aliases their edges; text is drawn
afterwards, at the final resolution, with a 5x8 bitmap font drawn for
this module (one glyph per printable ASCII letter, digit and the usual
punctuation).

The PNG encoder writes the signature, ``IHDR`` (8-bit RGB), one zlib
``IDAT`` stream of scanlines each prefixed by filter type 0 (none), and
``IEND``; every chunk carries its CRC-32 (PNG specification, ISO/IEC
15948, sections 5 and 11).  :func:`decode_png` reads back what
:func:`encode_png` writes (tests use it).
"""

from __future__ import annotations

import struct
import zlib
from typing import Sequence

import numpy as np

__all__ = ["Canvas", "encode_png", "decode_png", "hex_color", "text_width", "GLYPH_W",
           "GLYPH_H", "ADVANCE"]

Color = tuple[float, float, float]

GLYPH_W, GLYPH_H = 5, 8
ADVANCE = GLYPH_W + 1          # pixels from one character to the next

# Each glyph: eight rows of five pixels, '#' ink, '.' paper; rows 0-6 hold
# capitals and digits, row 7 the descenders of g, j, p, q, y and the comma.
_FONT_ROWS = """
0 .###. #...# #..## #.#.# ##..# #...# .###. .....
1 ..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###. .....
2 .###. #...# ....# ...#. ..#.. .#... ##### .....
3 ##### ...#. ..#.. ...#. ....# #...# .###. .....
4 ...#. ..##. .#.#. #..#. ##### ...#. ...#. .....
5 ##### #.... ####. ....# ....# #...# .###. .....
6 ..##. .#... #.... ####. #...# #...# .###. .....
7 ##### ....# ...#. ..#.. .#... .#... .#... .....
8 .###. #...# #...# .###. #...# #...# .###. .....
9 .###. #...# #...# .#### ....# ...#. .##.. .....
A .###. #...# #...# ##### #...# #...# #...# .....
B ####. #...# #...# ####. #...# #...# ####. .....
C .###. #...# #.... #.... #.... #...# .###. .....
D ###.. #..#. #...# #...# #...# #..#. ###.. .....
E ##### #.... #.... ####. #.... #.... ##### .....
F ##### #.... #.... ####. #.... #.... #.... .....
G .###. #...# #.... #.### #...# #...# .#### .....
H #...# #...# #...# ##### #...# #...# #...# .....
I .###. ..#.. ..#.. ..#.. ..#.. ..#.. .###. .....
J ..### ...#. ...#. ...#. ...#. #..#. .##.. .....
K #...# #..#. #.#.. ##... #.#.. #..#. #...# .....
L #.... #.... #.... #.... #.... #.... ##### .....
M #...# ##.## #.#.# #.#.# #...# #...# #...# .....
N #...# #...# ##..# #.#.# #..## #...# #...# .....
O .###. #...# #...# #...# #...# #...# .###. .....
P ####. #...# #...# ####. #.... #.... #.... .....
Q .###. #...# #...# #...# #.#.# #..#. .##.# .....
R ####. #...# #...# ####. #.#.. #..#. #...# .....
S .#### #.... #.... .###. ....# ....# ####. .....
T ##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#.. .....
U #...# #...# #...# #...# #...# #...# .###. .....
V #...# #...# #...# #...# #...# .#.#. ..#.. .....
W #...# #...# #...# #.#.# #.#.# #.#.# .#.#. .....
X #...# #...# .#.#. ..#.. .#.#. #...# #...# .....
Y #...# #...# .#.#. ..#.. ..#.. ..#.. ..#.. .....
Z ##### ....# ...#. ..#.. .#... #.... ##### .....
a ..... ..... .###. ....# .#### #...# .#### .....
b #.... #.... #.##. ##..# #...# #...# ####. .....
c ..... ..... .###. #.... #.... #...# .###. .....
d ....# ....# .##.# #..## #...# #...# .#### .....
e ..... ..... .###. #...# ##### #.... .###. .....
f ..##. .#..# .#... ###.. .#... .#... .#... .....
g ..... ..... .#### #...# #...# .#### ....# .###.
h #.... #.... #.##. ##..# #...# #...# #...# .....
i ..#.. ..... .##.. ..#.. ..#.. ..#.. .###. .....
j ...#. ..... ..##. ...#. ...#. ...#. #..#. .##..
k #.... #.... #..#. #.#.. ##... #.#.. #..#. .....
l .##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###. .....
m ..... ..... ##.#. #.#.# #.#.# #...# #...# .....
n ..... ..... #.##. ##..# #...# #...# #...# .....
o ..... ..... .###. #...# #...# #...# .###. .....
p ..... ..... ####. #...# #...# ####. #.... #....
q ..... ..... .##.# #..## #...# .#### ....# ....#
r ..... ..... #.##. ##..# #.... #.... #.... .....
s ..... ..... .###. #.... .###. ....# ####. .....
t .#... .#... ###.. .#... .#... .#..# ..##. .....
u ..... ..... #...# #...# #...# #..## .##.# .....
v ..... ..... #...# #...# #...# .#.#. ..#.. .....
w ..... ..... #...# #...# #.#.# #.#.# .#.#. .....
x ..... ..... #...# .#.#. ..#.. .#.#. #...# .....
y ..... ..... #...# #...# #...# .#### ....# .###.
z ..... ..... ##### ...#. ..#.. .#... ##### .....
: ..... ..... .##.. ..... ..... .##.. ..... .....
_ ..... ..... ..... ..... ..... ..... ##### .....
- ..... ..... ..... .###. ..... ..... ..... .....
( ...#. ..#.. .#... .#... .#... ..#.. ...#. .....
) .#... ..#.. ...#. ...#. ...#. ..#.. .#... .....
. ..... ..... ..... ..... ..... .##.. .##.. .....
, ..... ..... ..... ..... ..... .##.. ..#.. .#...
/ ....# ...#. ...#. ..#.. .#... .#... #.... .....
? .###. #...# ....# ...#. ..#.. ..... ..#.. .....
* ..... ..#.. #.#.# .###. #.#.# ..#.. ..... .....
= ..... ..... ##### ..... ##### ..... ..... .....
+ ..... ..#.. ..#.. ##### ..#.. ..#.. ..... .....
> .#... ..#.. ...#. ....# ...#. ..#.. .#... .....
< ...#. ..#.. .#... #.... .#... ..#.. ...#. .....
! ..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#.. .....
# .#.#. .#.#. ##### .#.#. ##### .#.#. .#.#. .....
' ..#.. ..#.. .#... ..... ..... ..... ..... .....
[ .###. .#... .#... .#... .#... .#... .###. .....
] .###. ...#. ...#. ...#. ...#. ...#. .###. .....
% ##..# ##.#. ...#. ..#.. .#... .#.## #..## .....
"""

_FONT: dict[str, np.ndarray] = {}


def _glyph(ch: str) -> np.ndarray:
    """The (8, 5) bool bitmap of ``ch`` (``?`` for a character the font lacks)."""
    if not _FONT:
        _FONT[" "] = np.zeros((GLYPH_H, GLYPH_W), dtype=bool)
        for line in _FONT_ROWS.strip().splitlines():
            name, *rows = line.split(" ")
            _FONT[name] = np.array([[c == "#" for c in r] for r in rows], dtype=bool)
    return _FONT.get(ch, _FONT["?"])


def text_width(text: str, scale: int = 1) -> int:
    """Pixels ``text`` takes at ``scale`` (no trailing space)."""
    return max(0, len(text) * ADVANCE - 1) * scale


def hex_color(h: str) -> Color:
    """``#rrggbb`` as three floats in [0, 1]."""
    h = h.lstrip("#")
    return (int(h[0:2], 16) / 255.0, int(h[2:4], 16) / 255.0, int(h[4:6], 16) / 255.0)


class Canvas:
    """An RGB picture of ``width x height`` pixels, shapes supersampled ``ss`` times.

    Coordinates are floats in final pixels (x right, y down).  Shapes go
    to the supersampled layer; :meth:`text` draws on the final image, so
    it appears above every shape; :meth:`rgb` returns the uint8 array.
    """

    def __init__(self, width: int, height: int, ss: int = 3,
                 background: Color = (1.0, 1.0, 1.0)) -> None:
        self.width, self.height, self.ss = width, height, ss
        self.hi = np.empty((height * ss, width * ss, 3), dtype=np.float32)
        self.hi[:] = background
        self._texts: list[tuple[float, float, str, Color, int, str, str]] = []

    # -- shapes, on the supersampled layer
    def _box(self, x0: float, y0: float, x1: float, y1: float) -> tuple[int, int, int, int]:
        s = self.ss
        return (max(0, int(np.floor(x0 * s))), max(0, int(np.floor(y0 * s))),
                min(self.width * s, int(np.ceil(x1 * s))), min(self.height * s, int(np.ceil(y1 * s))))

    def _grid(self, bx: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre coordinates (final-pixel units) of a supersampled box."""
        x0, y0, x1, y1 = bx
        s = self.ss
        xs = (np.arange(x0, x1, dtype=np.float32) + 0.5) / s
        ys = (np.arange(y0, y1, dtype=np.float32) + 0.5) / s
        return xs[None, :], ys[:, None]

    def _paint(self, bx: tuple[int, int, int, int], mask: np.ndarray, color: Color,
               alpha: float = 1.0) -> None:
        x0, y0, x1, y1 = bx
        if x1 <= x0 or y1 <= y0 or not mask.any():
            return
        region = self.hi[y0:y1, x0:x1]
        c = np.asarray(color, dtype=np.float32)
        if alpha >= 1.0:
            region[mask] = c
        else:
            region[mask] = region[mask] * (1.0 - alpha) + c * alpha

    def rect(self, x0: float, y0: float, x1: float, y1: float, color: Color) -> None:
        """A filled axis-aligned rectangle."""
        bx = self._box(x0, y0, x1, y1)
        self.hi[bx[1]:bx[3], bx[0]:bx[2]] = color

    def disc(self, cx: float, cy: float, r: float, color: Color,
             edge: Color | None = None, edge_width: float = 1.0, alpha: float = 1.0) -> None:
        """A filled circle, optionally with an outline of ``edge_width`` pixels."""
        bx = self._box(cx - r - 1, cy - r - 1, cx + r + 1, cy + r + 1)
        xs, ys = self._grid(bx)
        d = np.hypot(xs - cx, ys - cy)
        if edge is not None:
            self._paint(bx, d <= r, edge)
            self._paint(bx, d <= r - edge_width, color, alpha)
        else:
            self._paint(bx, d <= r, color, alpha)

    def polygon(self, pts: Sequence[tuple[float, float]], color: Color) -> None:
        """A filled polygon (even-odd rule)."""
        px = np.asarray([p[0] for p in pts], dtype=np.float32)
        py = np.asarray([p[1] for p in pts], dtype=np.float32)
        bx = self._box(float(px.min()), float(py.min()), float(px.max()), float(py.max()))
        xs, ys = self._grid(bx)
        # every edge (xa, ya) -> (xb, yb) at once, as the first axis; horizontal ones cross
        # no scanline and are dropped
        xa, ya, xb, yb = np.roll(px, 1), np.roll(py, 1), px, py
        keep = ya != yb
        xa, ya, xb, yb = (a[keep][:, None, None] for a in (xa, ya, xb, yb))
        crosses = (ys > np.minimum(ya, yb)) & (ys <= np.maximum(ya, yb))
        xcut = xa + (ys - ya) * (xb - xa) / (yb - ya)
        inside = np.logical_xor.reduce(crosses & (xs < xcut), axis=0) if keep.any() else \
            np.zeros((ys.shape[0], xs.shape[1]), dtype=bool)
        self._paint(bx, inside, color)

    def star(self, cx: float, cy: float, r: float, color: Color, edge: Color,
             edge_width: float = 1.0) -> None:
        """A five-pointed star, one point up, with an outline."""
        def pts(rad: float) -> list[tuple[float, float]]:
            out = []
            for k in range(10):
                a = -np.pi / 2 + k * np.pi / 5
                rr = rad if k % 2 == 0 else rad * 0.42
                out.append((cx + rr * float(np.cos(a)), cy + rr * float(np.sin(a))))
            return out
        self.polygon(pts(r), edge)
        # the outline's width along the star's edges: an inner star that much smaller
        self.polygon(pts(max(r - 2.2 * edge_width, 0.5)), color)

    def polyline(self, pts: Sequence[tuple[float, float]], width: float, color: Color,
                 alpha: float = 1.0) -> None:
        """A thick polyline with round joins, blended once (overlaps do not darken)."""
        if not pts:
            return
        segs = {(pts[i], pts[i + 1]) for i in range(len(pts) - 1)} or {(pts[0], pts[0])}
        h = width / 2
        xs_all = [p[0] for p in pts]
        ys_all = [p[1] for p in pts]
        bx = self._box(min(xs_all) - h - 1, min(ys_all) - h - 1,
                       max(xs_all) + h + 1, max(ys_all) + h + 1)
        mask = np.zeros((bx[3] - bx[1], bx[2] - bx[0]), dtype=bool)
        s = self.ss
        for (xa, ya), (xb, yb) in segs:
            sb = self._box(min(xa, xb) - h - 1, min(ya, yb) - h - 1,
                           max(xa, xb) + h + 1, max(ya, yb) + h + 1)
            xs, ys = self._grid(sb)
            dx, dy = xb - xa, yb - ya
            ll = dx * dx + dy * dy
            t = np.zeros((1, 1), np.float32) if ll == 0 else \
                np.clip(((xs - xa) * dx + (ys - ya) * dy) / ll, 0.0, 1.0)
            near = np.hypot(xs - (xa + t * dx), ys - (ya + t * dy)) <= h
            mask[sb[1] - bx[1]:sb[3] - bx[1], sb[0] - bx[0]:sb[2] - bx[0]] |= near
        del s
        self._paint(bx, mask, color, alpha)

    def cross(self, cx: float, cy: float, r: float, width: float, color: Color) -> None:
        """An ``x`` marker: two thick diagonals of half-length ``r``."""
        self.polyline([(cx - r, cy - r), (cx + r, cy + r)], width, color)
        self.polyline([(cx - r, cy + r), (cx + r, cy - r)], width, color)

    # -- text, on the final image
    def text(self, x: float, y: float, text: str, color: Color, scale: int = 1,
             ha: str = "left", va: str = "top") -> None:
        """``text`` anchored at (x, y): ``ha`` left/center/right, ``va`` top/center/bottom."""
        self._texts.append((x, y, text, color, scale, ha, va))

    def rgb(self) -> np.ndarray:
        """The final (height, width, 3) uint8 image."""
        s = self.ss
        # the box filter as s*s strided adds (a mean over axes of a 5-D view is far slower)
        img = np.zeros((self.height, self.width, 3), dtype=np.float32)
        for i in range(s):
            for j in range(s):
                img += self.hi[i::s, j::s]
        img *= 1.0 / (s * s)
        img *= 255.0
        np.rint(img, out=img)
        out = np.clip(img, 0, 255, out=img).astype(np.uint8)
        for x, y, text, color, scale, ha, va in self._texts:
            self._blit(out, x, y, text, color, scale, ha, va)
        return out

    def png(self) -> bytes:
        return encode_png(self.rgb())

    @staticmethod
    def _blit(out: np.ndarray, x: float, y: float, text: str, color: Color, scale: int,
              ha: str, va: str) -> None:
        w = text_width(text, scale)
        h = 7 * scale                  # the cap height: descenders hang below
        left = int(round(x - (w / 2 if ha == "center" else w if ha == "right" else 0)))
        top = int(round(y - (h / 2 if va == "center" else h if va == "bottom" else 0)))
        ink = np.asarray([round(c * 255) for c in color], dtype=np.uint8)
        H, W = out.shape[:2]
        for i, ch in enumerate(text):
            g = _glyph(ch)
            if scale != 1:
                g = np.repeat(np.repeat(g, scale, axis=0), scale, axis=1)
            gx, gy = left + i * ADVANCE * scale, top
            x0, y0 = max(gx, 0), max(gy, 0)
            x1, y1 = min(gx + g.shape[1], W), min(gy + g.shape[0], H)
            if x1 <= x0 or y1 <= y0:
                continue
            sub = g[y0 - gy:y1 - gy, x0 - gx:x1 - gx]
            out[y0:y1, x0:x1][sub] = ink


# ---------------------------------------------------------------------------
# PNG


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


def encode_png(rgb: np.ndarray, level: int = 6) -> bytes:
    """An (H, W, 3) uint8 array as PNG bytes (8-bit RGB, no interlace)."""
    a = np.ascontiguousarray(rgb, dtype=np.uint8)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"encode_png wants an (H, W, 3) array, got shape {a.shape}")
    h, w = a.shape[:2]
    rows = np.zeros((h, 1 + 3 * w), dtype=np.uint8)   # column 0: filter type 0
    rows[:, 1:] = a.reshape(h, 3 * w)
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr)
            + _chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + _chunk(b"IEND", b""))


def decode_png(data: bytes) -> np.ndarray:
    """The (H, W, 3) uint8 pixels of an 8-bit RGB, non-interlaced PNG with filter 0 rows.

    Checks the signature and every chunk's CRC; a PNG using other filters,
    bit depths or colour types (not what :func:`encode_png` writes) is a
    ValueError.
    """
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, size = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        if zlib.crc32(kind + body) & 0xFFFFFFFF != crc:
            raise ValueError(f"bad CRC in chunk {kind!r}")
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if (depth, ctype, interlace) != (8, 2, 0):
                raise ValueError("only 8-bit RGB non-interlaced PNGs are read here")
            size = (h, w)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + n
    if size is None:
        raise ValueError("no IHDR chunk")
    h, w = size
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + 3 * w)
    if raw[:, 0].any():
        raise ValueError("only filter type 0 rows are read here")
    return raw[:, 1:].reshape(h, w, 3).copy()
