"""Lazy attribute tables: a package's public names, each imported from the module that
defines it on first use (PEP 562), so that ``import hexlin`` or ``import hexlin.design``
loads no SymPy, SciPy or Matplotlib.

In a package's ``__init__.py`` (``hexlin.design``'s, in short)::

    _LAZY = {"evaluate": "core", "DesignTable": "results"}
    __getattr__, __dir__ = lazy_attributes(globals(), _LAZY, ("metrics", "study"))
"""

from __future__ import annotations

import importlib

from .errors import shown


def lazy_attributes(namespace: dict, table: dict, submodules=()) -> tuple:
    """The module-level ``__getattr__`` and ``__dir__`` of a package with a lazy table.

    Parameters
    ----------
    namespace : dict
        The package's ``globals()``: a name, once loaded, is stored there (the next use
        does not come back here); its ``__all__`` is read when ``dir()`` is asked.
    table : dict
        Public name -> module (relative to the package) that defines it.
    submodules : sequence of str
        Modules or subpackages reachable as attributes, imported on first use.

    Returns
    -------
    __getattr__, __dir__ : callable
        For the package's top level (``__getattr__, __dir__ = lazy_attributes(...)``);
        ``__getattr__`` raises AttributeError for any other name.
    """
    package = namespace["__name__"]

    def __getattr__(name):
        if name in table:
            value = getattr(importlib.import_module(f".{table[name]}", package), name)
            namespace[name] = value
            return value
        if name in submodules:
            return importlib.import_module(f".{name}", package)
        raise AttributeError(f"module {package!r} has no attribute {shown(name)}")

    def __dir__():
        return sorted(set(namespace) | set(namespace.get("__all__", ())) | set(submodules))

    return __getattr__, __dir__


__all__ = ["lazy_attributes"]
