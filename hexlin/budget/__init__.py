"""Microvibration budget: real disturbance sources in, transmitted base wrench out.

Sources acting on the payload (reaction wheels with the harmonic empirical model, tonal
sources, broadband ASD/CSD from CSV or UFF 58 files) are moved to the payload CM
(``[F, T + r x F]``), passed through H of each model and boundary condition, and
reduced to base force and moment spectra, waterfalls, band RMS, insertion loss
against the hard-mounted source and margins against a requirement.

>>> from hexlin.budget import budget, example_path
>>> b = budget("hexapod2", example_path("wheel_sources.toml"), bc="both")  # doctest: +SKIP
>>> b.results[0].band_rms["Fx"]                                             # doctest: +SKIP

On a structure (``base=``, ``--base FILE``) the base wrench is the coupled one at G, the
structure's accelerations (an instrument) are outputs too, and every result carries the
rigid-base budget beside it (``rigid_base``).

Command line: ``python -m hexlin.budget MODEL --sources SOURCES.toml [--base STRUCTURE.toml]
--out DIR``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ModelError, shown
from ..lazy import lazy_attributes
from .defaults import DEFAULT_BAND_HZ, DEFAULT_POINTS

#: Public name -> module that defines it, loaded on first use (``import hexlin.budget``
#: and the command line's ``--help`` load no SciPy).
_LAZY = {
    "on_structure": "core", "analyse": "core", "budget": "core", "frequency_grid": "core",
    "Mask": "requirement", "Requirement": "requirement", "load_requirement": "requirement",
    "requirement_from_dict": "requirement",
    "Budget": "results", "BudgetResult": "results", "TonalResult": "results",
    "WaterfallResult": "results", "read_budget_json": "results",
    "BroadbandSource": "sources", "Line": "sources", "TonalSource": "sources",
    "WheelSource": "sources", "equivalent_wrench": "sources", "load_sources": "sources",
    "sources_from_dict": "sources",
}

#: Submodules reachable as attributes (``hexlin.budget.spectra``), loaded on first use.
_SUBMODULES = ("core", "defaults", "plot", "requirement", "results", "sources", "spectra",
               "statistics", "uncertainty")

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .core import analyse, budget, frequency_grid, on_structure
    from .requirement import Mask, Requirement, load_requirement, requirement_from_dict
    from .results import Budget, BudgetResult, TonalResult, WaterfallResult, read_budget_json
    from .sources import (BroadbandSource, Line, TonalSource, WheelSource, equivalent_wrench,
                          load_sources, sources_from_dict)

DATA = Path(__file__).resolve().parent / "data"


def example_names() -> list:
    """Names of the example files shipped in ``hexlin/budget/data`` (for
    :func:`example_path`, and ``example:NAME`` on the command lines).

    Returns
    -------
    list of str
        Sorted.
    """
    return sorted(p.name for p in DATA.iterdir()
                  if p.is_file() and p.suffix in (".toml", ".csv"))


def example_path(name: str) -> Path:
    """Path of an example file shipped in ``hexlin/budget/data``.

    Parameters
    ----------
    name : str
        E.g. ``wheel_sources.toml``, ``wheel_requirement.toml``, ``broadband_asd.csv``
        (:func:`example_names` lists them).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ModelError
        For a name that is not one of :func:`example_names`.
    """
    names = example_names()
    if name not in names:
        raise ModelError(f"example: unknown example file {shown(name, 40)}; valid: "
                         + ", ".join(names))
    return DATA / name


__all__ = ["DEFAULT_BAND_HZ", "DEFAULT_POINTS", "BroadbandSource", "Budget", "BudgetResult",
           "Line", "Mask", "Requirement", "TonalResult", "TonalSource",
           "WaterfallResult", "WheelSource", "analyse", "budget", "equivalent_wrench",
           "example_names", "example_path", "frequency_grid", "load_requirement", "load_sources",
           "on_structure", "read_budget_json", "requirement_from_dict", "sources_from_dict"]

__getattr__, __dir__ = lazy_attributes(globals(), _LAZY, _SUBMODULES)
