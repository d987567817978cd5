"""Design studies at scale: batched evaluation of many designs, metrics, studies.

- :func:`evaluate` (``hexlin.design.evaluate(model, parameters, metrics=None, bc=None,
  executor=None)``): one row per design, vectorised over designs and links;
- :mod:`hexlin.design.metrics`: the metric definitions;
- :mod:`hexlin.design.budget_metrics`: designs judged by a microvibration budget
  (:func:`budget_options`, the ``[budget]`` table of a study);
- :mod:`hexlin.design.study`: TOML study files, sampling, optimisers, the Pareto set;
  ``python -m hexlin.design STUDY.toml --out DIR``.

Parquet output, NSGA-II and pandas need the ``design`` extra
(``pip install "hexlin[design]"``); :func:`evaluate` itself needs only numpy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: Public name -> module that defines it, loaded on first use (``import hexlin.design``
#: and the command line's ``--help`` load no SciPy).
_LAZY = {"PARAMETERS": "batch", "evaluate": "core", "METRICS": "metrics", "Batch": "metrics",
         "DesignTable": "results", "budget_options": "budget_metrics"}

#: Submodules reachable as attributes (``hexlin.design.metrics``), loaded on first use.
_SUBMODULES = ("batch", "budget_metrics", "core", "figures", "metrics", "results", "study")

__all__ = ["PARAMETERS", "METRICS", "Batch", "DesignTable", "budget_options", "evaluate"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .batch import PARAMETERS
    from .budget_metrics import budget_options
    from .core import evaluate
    from .metrics import METRICS, Batch
    from .results import DesignTable


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    from ..errors import shown

    raise AttributeError(f"module 'hexlin.design' has no attribute {shown(name)}")


def __dir__():
    return sorted(set(globals()) | set(__all__) | set(_SUBMODULES))
