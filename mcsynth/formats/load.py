"""Reading and writing spec files in any supported format, chosen by extension.

=============  ==========================  ======  ======
format         extensions                  read    write
=============  ==========================  ======  ======
``native``     ``.mcs``                    yes     yes
``gr1c``       ``.spc``                    yes     yes
``slugs``      ``.structuredslugs``        yes     yes
``slugsin``    ``.slugsin``                yes     yes
``spectra``    ``.spectra``                yes     no
``spin``       ``.ltl``, ``.pml``          no      yes
=============  ==========================  ======  ======

Every reader returns a :class:`~mcsynth.logic.spec.Module`; the peer formats
hold one contract each.  Files are written through a temp file and a
rename, so a failed conversion never leaves half a file behind.
"""

from __future__ import annotations

import errno
from pathlib import Path
from stat import S_ISDIR
from typing import Callable

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.spec import Contract, GR1Spec, Module

from mcsynth.formats._common import atomic_write

__all__ = ["FORMATS", "READABLE", "format_of", "load_module", "dumps_module", "save_module",
           "pick_contract", "parse_module", "readable_extensions"]

FORMATS = ("native", "gr1c", "slugs", "slugsin", "spin")  # written
READABLE = ("native", "gr1c", "slugs", "slugsin", "spectra")
_KNOWN = FORMATS + ("spectra",)
_EXT = {
    ".mcs": "native", ".spc": "gr1c", ".structuredslugs": "slugs",
    ".structureslugs": "slugs", ".slugsin": "slugsin", ".ltl": "spin", ".pml": "spin",
    ".spectra": "spectra",
}
_ALIASES = {"mcs": "native", "spc": "gr1c", "structuredslugs": "slugs", "ltl": "spin"}


def format_of(path: str | Path, fmt: str | None = None) -> str:
    """The format named by ``fmt`` or, failing that, by the extension of ``path``."""
    if fmt is not None:
        f = _ALIASES.get(fmt.lower(), fmt.lower())
        if f not in _KNOWN:
            raise SpecError(f'unknown format "{fmt}"; the formats are {", ".join(_KNOWN)}')
        return f
    ext = Path(path).suffix.lower()
    if ext in _EXT:
        return _EXT[ext]
    raise SpecError(f'cannot tell the format of "{path}" from its extension; known extensions: '
                    + ", ".join(sorted(_EXT)))


def readable_extensions() -> list[str]:
    """The extensions :func:`load_module` reads (``.ltl`` and ``.pml`` are written only)."""
    return sorted(e for e, f in _EXT.items() if f in READABLE)


def parse_module(text: str, fmt: str = "native", filename: str = "<stdin>") -> Module:
    """Parse spec ``text`` in readable format ``fmt`` (``show -`` reads standard input)."""
    f = format_of("", fmt)
    if f == "native":
        from mcsynth.logic.parser import parse_text
        return parse_text(text, filename)
    if f == "gr1c":
        from mcsynth.formats.gr1c import parse_gr1c
        return parse_gr1c(text, filename)
    if f == "slugs":
        from mcsynth.formats.slugs import parse_structuredslugs
        return parse_structuredslugs(text, filename)
    if f == "slugsin":
        from mcsynth.formats.slugs import parse_slugsin
        return parse_slugsin(text, filename)
    raise SpecError(f"mcsynth writes {f} files but does not read them; it reads "
                    + ", ".join(READABLE))


# the errors for which Path.exists() says "no such file" instead of raising
_MISSING = frozenset({errno.ENOENT, errno.ENOTDIR, errno.EBADF, errno.ELOOP})


def load_module(path: str | Path, fmt: str | None = None) -> Module:
    """Read a spec file (format from ``fmt`` or the extension)."""
    p = Path(path)
    f = _EXT.get(p.suffix.lower()) if fmt is None else None
    if f is None and fmt is None:
        raise SpecError(f'cannot tell the format of "{path}" from its extension; mcsynth reads '
                        + ", ".join(readable_extensions()))
    if f is None:
        f = format_of(path, fmt)
    # one stat for what p.exists() and p.is_dir() would ask in two (a bench
    # cell times this whole call)
    try:
        is_dir = S_ISDIR(p.stat().st_mode)
    except OSError as e:
        if e.errno not in _MISSING:
            raise SpecError(f"cannot read {path}: {e.strerror or e}") from None
        raise SpecError(f"cannot read {path}: no such file") from None
    except ValueError:
        raise SpecError(f"cannot read {path}: no such file") from None
    if is_dir:
        raise SpecError(f"cannot read {path}: it is a directory")
    try:
        if f == "native":
            from mcsynth.logic.parser import parse_file
            return parse_file(p)
        if f == "gr1c":
            from mcsynth.formats.gr1c import read_gr1c
            return read_gr1c(p)
        if f == "slugs":
            from mcsynth.formats.slugs import read_structuredslugs
            return read_structuredslugs(p)
        if f == "slugsin":
            from mcsynth.formats.slugs import read_slugsin
            return read_slugsin(p)
        if f == "spectra":
            from mcsynth.formats.spectra import read_spectra
            return read_spectra(p)
    except OSError as e:
        raise SpecError(f"cannot read {path}: {e.strerror or e}") from None
    raise SpecError(f"mcsynth writes {f} files but does not read them; it reads "
                    + ", ".join(readable_extensions()))


def pick_contract(module: Module, name: str | None = None) -> Contract:
    """The contract called ``name``, or the only one when ``name`` is None."""
    if name is not None:
        try:
            return module.contract(name)
        except KeyError:
            raise SpecError(f'no contract "{name}" in {module.filename}; it has: '
                            + (", ".join(module.names) or "none")) from None
    if len(module.contracts) == 1:
        return module.contracts[0]
    if not module.contracts:
        raise SpecError("no contract in this file (a spec declares contract NAME { ... })",
                        Loc(module.filename, 1, 1))
    raise SpecError(f"{module.filename} declares {len(module.contracts)} contracts ("
                    + ", ".join(module.names) + "); choose one with --contract")


def dumps_module(obj: Module | Contract | GR1Spec, fmt: str,
                 contract: str | None = None) -> str:
    """Text of ``obj`` in format ``fmt`` (peer formats take one contract)."""
    f = format_of("", fmt)
    if f == "spectra":
        raise SpecError("mcsynth reads spectra files but does not write them")
    if f == "native":
        from mcsynth.logic.printer import format_contract, format_module
        if isinstance(obj, Module):
            if contract is None:
                return format_module(obj)
            return format_contract(pick_contract(obj, contract))
        return format_contract(obj.as_contract() if isinstance(obj, GR1Spec) else obj)
    c = pick_contract(obj, contract) if isinstance(obj, Module) else obj
    writer: Callable[[Contract | GR1Spec], str]
    if f == "gr1c":
        from mcsynth.formats.gr1c_writer import write_gr1c as writer
    elif f == "slugs":
        from mcsynth.formats.slugs import write_structuredslugs as writer
    elif f == "slugsin":
        from mcsynth.formats.slugs import write_slugsin as writer
    else:
        from mcsynth.formats.spin import write_spin as writer
    return writer(c)


def save_module(obj: Module | Contract | GR1Spec, path: str | Path, fmt: str | None = None,
                contract: str | None = None) -> str:
    """Write ``obj`` to ``path`` atomically; returns the format used."""
    f = format_of(path, fmt)
    text = dumps_module(obj, f, contract)
    try:
        atomic_write(path, text)
    except OSError as e:
        raise SpecError(f"cannot write {path}: {e.strerror or e}") from None
    return f
