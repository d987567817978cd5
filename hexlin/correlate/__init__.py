"""From test back to model: measured FRFs in, correlation (modes, MAC), model updating with
the parameters' covariance, and that uncertainty forward into the budget.

:func:`update` fits named parameters to measured FRFs (:mod:`hexlin.correlate.updating`);
:func:`correlate` pairs the model's modes with those identified from the tests
(:mod:`hexlin.correlate.modal`) and writes ``correlation.json`` with the CLI
(``python -m hexlin.correlate``).
"""

from .measured import load_measured, used_points
from .modal import identify_modes, mac_matrix, model_modes, pair_modes
from .report import Correlation, correlate
from .updating import UpdateResult, predict, update

__all__ = ["Correlation", "UpdateResult", "correlate", "identify_modes", "load_measured",
           "mac_matrix", "model_modes", "pair_modes", "predict", "update", "used_points"]
