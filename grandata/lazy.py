"""Lazy attributes of a package (SPEC 1 style, as ``lazy_loader.attach``): a name is
imported from its module the first time it is read, so that ``import grandata.<stage>`` and
checking a scene import neither numba nor xarray (issue 25, item 3).

One helper for every package of grandata that re-exports its modules' names
(:mod:`grandata.events`, :mod:`grandata.measures`, :mod:`grandata.models`,
:mod:`grandata.regime`): each says where its names live and takes its module-level
``__getattr__`` and ``__dir__`` from :func:`attach`.
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["attach"]


def attach(package: str, where: Mapping[str, str]
           ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for the package ``package`` (its ``__name__``).

    Parameters
    ----------
    package
        The package's ``__name__``; its module must be in :data:`sys.modules` (it is, while
        its ``__init__`` runs).
    where
        Public name -> the relative module that defines it (``{"analyze": ".analysis"}``).

    Returns
    -------
    __getattr__, __dir__
        ``__getattr__(name)`` imports a listed name from its module and caches it on the
        package (set through the module's own ``__setattr__``), else a submodule of that
        name, else raises AttributeError; ``__dir__()`` lists the package's globals and
        every listed name.
    """
    def __getattr__(name: str) -> Any:
        if name in where:
            value = getattr(importlib.import_module(where[name], package), name)
            setattr(sys.modules[package], name, value)
            return value
        try:
            return importlib.import_module(f".{name}", package)  # a submodule
        except ModuleNotFoundError as exc:
            if exc.name != f"{package}.{name}":
                raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *where})

    return __getattr__, __dir__
