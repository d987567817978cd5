"""hexlin: vibration transmission of hexapod isolation platforms and parallel manipulators.

The public API, importable from the package and loaded on first use (``import hexlin``
loads no SymPy, SciPy or Matplotlib):

- :func:`preset` and :func:`load_model`: the paper's models, or a TOML file;
  :class:`Manipulator`, :class:`Link`, :class:`Payload`, :class:`Strut`,
  :class:`JointStiffness`: the model description;
- :func:`linearize`: the :class:`LinearModel` (``.transfer_matrix(f_hz, inputs=...,
  outputs=...)`` -> :class:`FrequencyResponse` (named signals, ``.to_frd()``),
  ``.modes()`` -> :class:`Modes`, ``.state_space(inputs=..., outputs=...)``,
  ``.save("plant.mat")``, ``.high_frequency_limit()``); the signal groups are in
  :mod:`hexlin.conventions` (``INPUT_GROUPS``, ``OUTPUT_GROUPS``);
- :func:`closed_loop`: decentralised strut feedback (IFF, DVF) closed around any plant;
- :func:`validate`: the nonlinear time-domain check of chosen H entries;
- :class:`Rotor` (``[[rotors]]``): spinning wheels in the payload, ``model.at_speed(rpm)``;
  :func:`campbell`: natural frequencies and whirl over speed, harmonic crossings;
- :mod:`hexlin.design` (batched design studies), :mod:`hexlin.budget` (microvibration
  budgets) and :mod:`hexlin.structure` (the isolator on a structure);
- :class:`ModelError`: every invalid input.

The layers, in the order data flows (each imports only those before it):
``conventions``/``kinematics``/``plot`` -> ``description`` -> ``symbolic`` -> ``engines``
-> ``mobility``/``timedomain``/``studies`` -> ``cli``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import ModelError
from .lazy import lazy_attributes

__version__ = "0.1.0"

#: Public name -> module that defines it.
_LAZY = {
    "preset": "description.geometry", "load_model": "description.toml",
    "Manipulator": "description.model", "Link": "description.model",
    "Payload": "description.model", "Strut": "description.model",
    "JointStiffness": "description.joints",
    "linearize": "engines", "LinearModel": "engines.model",
    "FrequencyResponse": "results", "Modes": "results", "Spectrum": "results",
    "validate": "timedomain.sweep", "closed_loop": "engines.feedback",
    "campbell": "campbell", "Rotor": "description.rotors",
}

#: The analysis packages, also loaded on first use (``hexlin.design.evaluate(...)``).
_SUBPACKAGES = ("design", "budget", "structure", "correlate")

__all__ = ["FrequencyResponse", "JointStiffness", "LinearModel", "Link", "Manipulator",
           "ModelError", "Modes", "Payload", "Rotor", "Spectrum", "Strut", "budget", "campbell",
           "closed_loop", "correlate", "design",
           "linearize",
           "load_model", "preset", "structure", "validate"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .description.geometry import preset
    from .description.joints import JointStiffness
    from .description.model import Link, Manipulator, Payload, Strut
    from .description.toml import load_model
    from .engines import linearize
    from .engines.model import LinearModel
    from .results import FrequencyResponse, Modes, Spectrum
    from .campbell import campbell
    from .description.rotors import Rotor
    from .engines.feedback import closed_loop
    from .timedomain.sweep import validate

__getattr__, __dir__ = lazy_attributes(globals(), _LAZY, _SUBPACKAGES)
