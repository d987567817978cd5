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

from typing import TYPE_CHECKING

from ..lazy import lazy_attributes

#: Public name -> module that defines it, loaded on first use (``import hexlin.design``
#: and the command line's ``--help`` load no SciPy).
_LAZY = {"PARAMETERS": "batch", "evaluate": "core", "METRICS": "metrics", "Batch": "metrics",
         "DesignTable": "results", "budget_options": "budget_metrics"}

#: Submodules reachable as attributes (``hexlin.design.metrics``), loaded on first use.
_SUBMODULES = ("batch", "budget_metrics", "chunks", "core", "figures", "metrics", "outputs",
               "pareto", "results", "search", "study", "study_file")

__all__ = ["PARAMETERS", "METRICS", "Batch", "DesignTable", "budget_options", "evaluate"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .batch import PARAMETERS
    from .budget_metrics import budget_options
    from .core import evaluate
    from .metrics import METRICS, Batch
    from .results import DesignTable

__getattr__, __dir__ = lazy_attributes(globals(), _LAZY, _SUBMODULES)
