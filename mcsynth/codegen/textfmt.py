"""Fast text for large integer tables in generated code.

A strategy of the paper's 25-cell scenarios has ~200,000 transitions per
robot; formatting that many numbers one ``str()`` at a time costs seconds.
These formatters build the text with numpy byte arithmetic instead
(``tobytes().hex()`` and array reshapes; 8- and 16-bit literals are rows
of a table of every value, gathered as machine words): a C/C++
initializer list of fixed-width hexadecimal literals, or a hexadecimal
blob in Python string literals for ``bytes.fromhex``.  Both take
unsigned values only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hex_initializer", "hex_blob_lines"]

_NL = ord("\n")


def _rows(cells: np.ndarray, per_line: int, prefix: bytes = b"", suffix: bytes = b"") -> str:
    """Join a (n, w) uint8 array of cell texts, ``per_line`` cells a line."""
    n, w = cells.shape
    full = n // per_line * per_line
    parts = []
    if full:
        body = cells[:full].reshape(-1, per_line * w)
        k = body.shape[0]
        pre = np.frombuffer(prefix, dtype=np.uint8)
        suf = np.frombuffer(suffix + b"\n", dtype=np.uint8)
        lines = np.hstack([np.broadcast_to(pre, (k, pre.size)), body,
                           np.broadcast_to(suf, (k, suf.size))])
        parts.append(lines.tobytes())
    if full < n:
        parts.append(prefix + cells[full:].tobytes() + suffix + b"\n")
    return b"".join(parts).decode("ascii")


def _hex_digits(values: np.ndarray, bits: int, order: str) -> np.ndarray:
    if values.size and int(values.min()) < 0:
        raise ValueError("hex tables hold unsigned values only")
    raw = np.ascontiguousarray(values, dtype=f"{order}u{bits // 8}").tobytes()
    return np.frombuffer(raw.hex().encode("ascii"), dtype=np.uint8)


# row v: the cell text "0x..," of the 8- or 16-bit value v, NUL-padded to 8 bytes
_CELLS: dict[int, np.ndarray] = {}


def _cell_table(bits: int) -> np.ndarray:
    got = _CELLS.get(bits)
    if got is None:
        v = np.arange(1 << bits, dtype=np.int64)
        rows = np.zeros((v.size, 8), dtype=np.uint8)
        rows[:, 0], rows[:, 1] = ord("0"), ord("x")
        hexdig = np.frombuffer(b"0123456789abcdef", dtype=np.uint8)
        width = bits // 4
        for p in range(width):
            rows[:, 2 + p] = hexdig[(v >> (4 * (width - 1 - p))) & 15]
        rows[:, 2 + width] = ord(",")
        got = _CELLS[bits] = rows.view(np.uint64).reshape(-1)
    return got


def hex_initializer(values: np.ndarray, bits: int, per_line: int = 12) -> str:
    """``0x00ab,0x0c01,...`` lines (each value ``bits`` wide), for a C++ array initializer.

    8- and 16-bit values (node ids, keys) take their cells from a table of
    every value (one word gather); wider ones are spelled from their bytes.
    """
    width = bits // 4
    if values.size == 0:
        return "0\n"
    if bits <= 16:
        v = np.asarray(values).reshape(-1)
        if int(v.min()) < 0:
            raise ValueError("hex tables hold unsigned values only")
        if int(v.max()) < 1 << bits:
            raw = _cell_table(bits)[v.astype(np.intp, copy=False)].view(np.uint8).reshape(-1, 8)
            w, n = width + 3, v.shape[0]
            full = n // per_line
            # the lines: per_line cells (the first w bytes of each row) and a newline
            lines = np.empty((full, per_line * w + 1), dtype=np.uint8)
            lines[:, :-1].reshape(full, per_line, w)[:] = \
                raw[:full * per_line, :w].reshape(full, per_line, w)
            lines[:, -1] = _NL
            # decoded straight from the array's buffer (tobytes would copy it first)
            text = str(lines.data, "ascii")
            if full * per_line < n:
                text += raw[full * per_line:, :w].tobytes().decode("ascii") + "\n"
            return text
    digits = _hex_digits(values, bits, ">").reshape(-1, width)
    cells = np.empty((digits.shape[0], width + 3), dtype=np.uint8)
    cells[:, 0] = ord("0")
    cells[:, 1] = ord("x")
    cells[:, 2:2 + width] = digits
    cells[:, -1] = ord(",")
    return _rows(cells, per_line)


def hex_blob_lines(values: np.ndarray, bits: int, chars_per_line: int = 96,
                   indent: str = "    ") -> str:
    """The little-endian bytes of ``values`` as hex in consecutive Python string literals."""
    digits = _hex_digits(values, bits, "<")
    if digits.size == 0:
        return f"{indent}''\n"
    last = digits.size // chars_per_line
    head = digits[:last * chars_per_line].reshape(-1, chars_per_line) if last else \
        np.zeros((0, chars_per_line), dtype=np.uint8)
    text = _rows(head, 1, (indent + "'").encode(), b"'") if last else ""
    if digits.size % chars_per_line:
        text += f"{indent}'{digits[last * chars_per_line:].tobytes().decode('ascii')}'\n"
    return text
