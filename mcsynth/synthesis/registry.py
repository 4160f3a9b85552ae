"""The engine registry: ``get_engine(name)`` and ``available_engines()``.

Each engine lives in a module that exposes an
:class:`~mcsynth.engines.base.Engine` instance named ``ENGINE``: the
``explicit``, ``sat`` and ``smt`` engines in this package (they solve a
game with :mod:`mcsynth.engines` and then extract, verify and explain
here), ``bdd`` and ``auto`` in :mod:`mcsynth.engines`.  They are imported
lazily, by module name, so that a missing optional solver only matters
when its engine is asked for.
``explicit`` is the library's default and the reference the others are
checked against; ``auto`` (the portfolio of :mod:`mcsynth.engines.auto`)
is ``mcsynth synth``'s.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import cast

from mcsynth.engines.base import Engine
from mcsynth.errors import McsynthError

__all__ = ["get_engine", "available_engines", "ENGINE_MODULES", "DEFAULT_ENGINE"]

DEFAULT_ENGINE = "explicit"

# engine name -> module that defines ENGINE
ENGINE_MODULES: dict[str, str] = {
    "explicit": "mcsynth.synthesis.explicit",
    "sat": "mcsynth.synthesis.sat",
    "smt": "mcsynth.synthesis.smt",
    "bdd": "mcsynth.engines.bdd",
    "auto": "mcsynth.engines.auto",
}


def available_engines() -> list[str]:
    """Names of the engines whose modules exist in this installation."""
    out = []
    for name, mod in ENGINE_MODULES.items():
        try:
            found = importlib.util.find_spec(mod) is not None
        except ImportError:
            found = False
        if found:
            out.append(name)
    return out


def get_engine(name: str | None = None) -> Engine:
    """The engine called ``name`` (default ``explicit``); a clear error otherwise."""
    name = name or DEFAULT_ENGINE
    have = available_engines()
    if name not in ENGINE_MODULES or name not in have:
        raise McsynthError(f'unknown engine "{name}"; the available engines are: '
                           + (", ".join(have) or "none"))
    try:
        mod = importlib.import_module(ENGINE_MODULES[name])
    except ImportError as e:
        raise McsynthError(f'engine "{name}" cannot be loaded here ({e}); the available '
                           f'engines are: {", ".join(have)}') from None
    engine = getattr(mod, "ENGINE", None)
    if engine is None:
        raise McsynthError(f'engine module {ENGINE_MODULES[name]} defines no ENGINE')
    return cast(Engine, engine)
