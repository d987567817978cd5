"""From test back to model: measured FRFs in, correlation (modes, MAC), model updating with
the parameters' covariance, and that uncertainty forward into the budget.

:func:`update` fits named parameters to measured FRFs (:mod:`hexlin.correlate.updating`);
:func:`correlate` pairs the model's modes with those identified from the tests
(:mod:`hexlin.correlate.modal`) and gives the ``correlation.json`` contract
(:mod:`hexlin.correlate.report`; the command line ``python -m hexlin.correlate``). The
budget's ``--uncertainty`` (:mod:`hexlin.budget.uncertainty`) samples the result.

>>> from hexlin.correlate import update  # doctest: +SKIP
>>> result = update("hexapod2", "dynamometer.npz", ["link3.k", "payload.mass"])  # doctest: +SKIP
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_attributes

#: Public name -> module that defines it, loaded on first use (``import hexlin.correlate``
#: loads no SciPy, SymPy or Matplotlib).
_LAZY = {
    "load_measured": "measured", "used_points": "measured",
    "ModalSet": "modal", "identify_modes": "modal", "mac_matrix": "modal",
    "model_modes": "modal", "pair_modes": "modal",
    "Correlation": "report", "correlate": "report",
    "UpdateResult": "updating", "predict": "updating", "update": "updating",
}

#: Submodules reachable as attributes (``hexlin.correlate.modal``), loaded on first use.
_SUBMODULES = ("measured", "modal", "prediction", "report", "updating")

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .measured import load_measured, used_points
    from .modal import ModalSet, identify_modes, mac_matrix, model_modes, pair_modes
    from .report import Correlation, correlate
    from .updating import UpdateResult, predict, update

__all__ = ["Correlation", "ModalSet", "UpdateResult", "correlate", "identify_modes",
           "load_measured", "mac_matrix", "model_modes", "pair_modes", "predict", "update",
           "used_points"]

__getattr__, __dir__ = lazy_attributes(globals(), _LAZY, _SUBMODULES)
