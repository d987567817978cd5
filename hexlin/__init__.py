"""hexlin: vibration transmission of hexapod isolation platforms and parallel manipulators.

The main entry points, importable from the package (loaded on first use):

- :func:`preset` and :func:`load_model`: the paper's models, or a TOML file;
- :func:`linearize`: the linear model (``.transfer_matrix(f_hz)``, ``.modes()``,
  ``.state_space()``);
- :func:`validate`: the nonlinear time-domain check of chosen H entries.
"""
from .errors import ModelError
from .model import Link, Manipulator, Payload, Strut

__all__ = ["ModelError", "Link", "Manipulator", "Payload", "Strut", "preset", "load_model",
           "linearize", "validate"]
__version__ = "0.1.0"

_LAZY = {"preset": "geometry", "load_model": "io", "linearize": "linear",
         "validate": "timedomain"}


def __getattr__(name):
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'hexlin' has no attribute {name!r}")
