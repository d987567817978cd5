"""The study file: reading and validating it (:func:`load_study`), its parameters
(:class:`Parameter`), the validated :class:`Study` and its fingerprint (what the chunks of
a run are made from, for ``--resume``).

The format is documented in ``docs/file_formats.rst``; :mod:`hexlin.design.study` runs a
study.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from pathlib import Path

import numpy as np

from ..errors import ModelError, shown
from ..description.model import MAX_NAME_LENGTH
from ..description.toml import parse_toml, read_text
from ..validation import number

from .batch import DesignBase, check_parameter_names, design_base
from .metrics import (MAX_BAND_POINTS, METRICS, OPTIONAL_GROUPS, VALID_METRICS, MetricOptions,
                      metric_options)

SEARCHES = ("grid", "sobol", "lhs", "differential_evolution", "nsga2")
STUDY_KEYS = ("model", "bc", "parameters", "objectives", "constraints", "search", "metrics",
              "output", "name", "budget")
SEARCH_KEYS = ("method", "budget", "seed", "chunk_size", "points", "population")
CONSTRAINT = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=|<|>)\s*"
                        r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*$")
OPTIMISERS = ("differential_evolution", "nsga2")

#: Most designs of a study (``search.budget``, or the size of a grid): a design row takes
#: about 440 bytes in ``chunks/`` and again in ``results.parquet``, so 10 million designs
#: are about 9 GB on disk (a Sobol study of 1e9 designs would need 880 GB).
MAX_DESIGNS = 10_000_000
#: Most designs per chunk (``search.chunk_size``): a chunk's parameters and metrics are
#: held in memory (and sent to a worker) whole, about 100 MB at this size.
MAX_CHUNK_SIZE = 200_000
#: Most points per range of a grid (``search.points``).
MAX_GRID_POINTS = 10_000
#: Most designs per generation of an optimiser (``search.population``).
MAX_POPULATION = 100_000
#: Most best designs written as model files and drawn in the figures (``output.best``).
MAX_BEST = 100


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One study parameter: a range ``[lo, hi]`` (optionally log-spaced) or a value list.

    Attributes
    ----------
    name : str
    lo, hi : float
        Range bounds (ranges only).
    values : tuple
        The values of a list parameter (empty for a range).
    log : bool
        Sample the range uniformly in log.
    """

    name: str
    lo: float = 0.0
    hi: float = 0.0
    values: tuple = ()
    log: bool = False

    @property
    def is_range(self) -> bool:
        """True for a range, False for a value list."""
        return not self.values

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map numbers in [0, 1) to parameter values.

        Parameters
        ----------
        u : ndarray

        Returns
        -------
        ndarray
        """
        if self.values:
            index = np.clip((u * len(self.values)).astype(int), 0, len(self.values) - 1)
            return np.array(self.values, dtype=object if self.name == "bc" else float)[index]
        if self.log:
            return np.exp(np.log(self.lo) + u * (np.log(self.hi) - np.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def grid(self, points: int) -> np.ndarray:
        """The grid values of this parameter.

        Parameters
        ----------
        points : int
            Points of a range.

        Returns
        -------
        ndarray
        """
        if self.values:
            return np.array(self.values, dtype=object if self.name == "bc" else float)
        if self.log:
            return np.geomspace(self.lo, self.hi, points)
        return np.linspace(self.lo, self.hi, points)


@dataclasses.dataclass(frozen=True)
class Study:
    """A validated study file.

    Attributes
    ----------
    path : pathlib.Path
    text : str
        The file's text.
    base : DesignBase
    bc : str or None
    parameters : tuple of Parameter
    objectives : tuple of (str, str)
        (metric, ``"minimize"`` or ``"maximize"``).
    constraints : tuple of (str, str, float)
        (metric, operator, bound).
    method : str
    budget : int
    seed : int
    chunk_size : int
    points : int
    population : int
    options : MetricOptions
    best : int
        Number of best designs written as model files.
    name : str
    """

    path: Path
    text: str
    base: DesignBase
    bc: str | None
    parameters: tuple
    objectives: tuple
    constraints: tuple
    method: str
    budget: int
    seed: int
    chunk_size: int
    points: int
    population: int
    options: MetricOptions
    best: int
    name: str

    def fingerprint(self) -> dict:
        """What the designs and their metrics are computed from, part by part.

        ``designs``: the parameters, ``bc`` and search (with the objectives and
        constraints of an optimiser, which steer it); ``model``: the resolved starting
        model (its ``to_dict`` without the name, the ``[hexapod]`` and ``[joint]`` tables,
        whether G was given); ``metrics``: the metric options; ``hexlin``: the version.
        ``name`` and ``[output]`` are not part of it: they change no chunk.

        Returns
        -------
        dict
            ``designs``, ``model``, ``metrics`` (SHA-256, hex) and ``hexlin`` (version).
        """
        from .. import __version__
        designs = {"parameters": [dataclasses.asdict(p) for p in self.parameters],
                   "bc": self.bc, "method": self.method, "budget": self.budget,
                   "seed": self.seed, "chunk_size": self.chunk_size, "points": self.points,
                   "population": self.population}
        if self.method in OPTIMISERS:
            designs.update(objectives=self.objectives, constraints=self.constraints)
        model = dict(self.base.manipulator.to_dict())
        model.pop("name")
        model = {"manipulator": model, "hexapod": self.base.hexapod, "joint": self.base.joint,
                 "explicit_reference": self.base.explicit_reference}
        o = self.options
        metrics = {"groups": o.groups, "user": [name for name, _ in o.user],
                   "evaluation_hz": o.evaluation_hz, "band_hz": o.band_hz,
                   "joint_moments": o.joint_moments}
        if o.budget is not None:  # without one the fingerprint is that of earlier versions
            metrics["budget"] = o.budget.digest
        return {"designs": _sha256(designs), "model": _sha256(model),
                "metrics": _sha256(metrics), "hexlin": str(__version__)}

    @property
    def digest(self) -> str:
        """SHA-256 of :meth:`fingerprint` (identifies the chunks for ``--resume``)."""
        return _sha256(self.fingerprint())


def _canonical(value):
    """Plain JSON data with every number a float (``5000`` and ``5000.0`` alike)."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return repr(float(value))
    return repr(value)


def _sha256(data) -> str:
    text = json.dumps(_canonical(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _integer(value, field, minimum=1, maximum=None):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ModelError(f"{field}: must be an integer >= {minimum}, got {shown(value)}")
    if maximum is not None and value > maximum:
        raise ModelError(f"{field}: {shown(value)} is more than the {maximum} accepted")
    return value


def _parameter(name, spec) -> Parameter:
    field = f"parameters.{name}"
    if isinstance(spec, list):
        spec = {"range": spec}
    if not isinstance(spec, dict):
        raise ModelError(f"{field}: must be a range [lo, hi] or a table with range = [lo, hi] "
                         f"or values = [...], got {shown(spec)}")
    unknown = sorted(set(spec) - {"range", "values", "log"})
    if unknown:
        raise ModelError(f"{field}.{unknown[0]}: unknown key; valid: range, values, log")
    if ("range" in spec) == ("values" in spec):
        raise ModelError(f"{field}: give exactly one of range = [lo, hi] or values = [...]")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ModelError(f"{field}.log: must be true or false, got {shown(log)}")
    if "values" in spec:
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise ModelError(f"{field}.values: must be a non-empty list, got {shown(values)}")
        if name == "bc":
            for v in values:
                if v not in ("pin-slider", "pin-pin"):
                    raise ModelError(f"{field}.values: must be pin-slider or pin-pin, "
                                     f"got {shown(v)}")
            return Parameter(name, values=tuple(values))
        return Parameter(name, values=tuple(number(v, f"{field}.values", minimum=None)
                                            for v in values))
    if name == "bc":
        raise ModelError(f"{field}: bc takes values = [\"pin-slider\", \"pin-pin\"], not a range")
    bounds = spec["range"]
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise ModelError(f"{field}: a range must be [lo, hi], got {shown(bounds)}")
    lo, hi = (number(v, field, minimum=None) for v in bounds)
    if not lo < hi:
        raise ModelError(f"{field}: empty range [{lo!r}, {hi!r}]; give [lo, hi] with lo < hi")
    if log and not lo > 0:
        raise ModelError(f"{field}: a log range needs lo > 0, got {shown(lo)}")
    return Parameter(name, lo=lo, hi=hi, log=log)


def _metric_name(name, field, budget_columns=()):
    if not isinstance(name, str) or name not in METRICS and name not in budget_columns:
        valid = VALID_METRICS + (", margin_db, margin_<output>_db, band_rms_<output> (with a "
                                 "[budget] table)")
        raise ModelError(f"{field}: unknown metric {shown(name)}; valid: {valid}")
    return name


def load_study(path) -> Study:
    """Read and validate a study file.

    Parameters
    ----------
    path : path-like
        The TOML study file; a model path in it is relative to the file.

    Returns
    -------
    Study

    Raises
    ------
    ModelError
        Naming the field, e.g. ``parameters.strut.q: unknown parameter; valid: ...``.
    """
    path = Path(path)
    text = read_text(path, "study")
    data = parse_toml(text, path, "study")
    unknown = sorted(set(data) - set(STUDY_KEYS))
    if unknown:
        raise ModelError(f"{unknown[0]}: unknown key; valid: " + ", ".join(STUDY_KEYS))
    base, bc, parameters = _model_and_parameters(data, path)
    search = data.get("search", {})
    method, budget, seed, chunk_size, points, population = _search(search)

    budget_opts = None
    if "budget" in data:
        from .budget_metrics import budget_table

        budget_opts = budget_table(data["budget"], path.parent, base.manipulator)
    judged = () if budget_opts is None else budget_opts.columns
    objectives = _objectives(data.get("objectives", []), method, judged)
    constraints = _constraints(data.get("constraints", []), judged)
    options = _options(data.get("metrics", {}), objectives, constraints, judged, budget_opts)
    best, name = _output_and_name(data, path)
    if method == "grid":
        budget = _grid_budget(parameters, points, budget, "budget" in search)
    return Study(path=path, text=text, base=base, bc=bc, parameters=parameters,
                 objectives=tuple(objectives), constraints=tuple(constraints), method=method,
                 budget=budget, seed=seed, chunk_size=chunk_size, points=points,
                 population=population, options=options, best=best, name=name)


def _model_and_parameters(data: dict, path: Path) -> tuple:
    """The study's starting model (``model``, relative to the file), ``bc`` and
    ``[parameters]``."""
    source = data.get("model", "hexapod2")
    if not isinstance(source, str):
        raise ModelError(f"model: must be a preset name or a path, got {shown(source)}")
    if source.endswith(".toml") and not os.path.isabs(source):
        source = str(path.parent / source)
    try:
        base = design_base(source)
    except ModelError as error:
        raise ModelError(f"model: {error}") from None
    bc = data.get("bc")
    if bc is not None and bc not in ("pin-slider", "pin-pin"):
        raise ModelError(f"bc: must be pin-slider or pin-pin, got {shown(bc)}")
    table = data.get("parameters")
    if not isinstance(table, dict) or not table:
        raise ModelError("parameters: missing (a [parameters] table of ranges or value lists)")
    check_parameter_names(base, table)
    if bc is not None and "bc" in table:
        raise ModelError("bc: give bc either at the top level or as a parameter, not both")
    parameters = tuple(_parameter(name, spec) for name, spec in table.items())
    return base, bc, parameters


def _search(search) -> tuple:
    """The ``[search]`` table: method, budget, seed, chunk_size, points, population."""
    if not isinstance(search, dict):
        raise ModelError(f"search: must be a table, got {shown(search)}")
    unknown = sorted(set(search) - set(SEARCH_KEYS))
    if unknown:
        raise ModelError(f"search.{unknown[0]}: unknown key; valid: " + ", ".join(SEARCH_KEYS))
    method = search.get("method", "sobol")
    if not isinstance(method, str) or method not in SEARCHES:
        raise ModelError(f"search.method: must be one of {', '.join(SEARCHES)}, "
                         f"got {shown(method)}")
    budget = _integer(search.get("budget", 1024), "search.budget", maximum=MAX_DESIGNS)
    seed = _integer(search.get("seed", 0), "search.seed", minimum=0)
    chunk_size = _integer(search.get("chunk_size", 20000), "search.chunk_size",
                          maximum=MAX_CHUNK_SIZE)
    points = _integer(search.get("points", 11), "search.points", minimum=2,
                      maximum=MAX_GRID_POINTS)
    population = _integer(search.get("population", 40), "search.population", minimum=4,
                          maximum=MAX_POPULATION)
    return method, budget, seed, chunk_size, points, population


def _objectives(entries, method: str, judged) -> list:
    """The ``[[objectives]]``: (metric, goal) pairs (``judged``: the budget's columns)."""
    objectives = []
    if not isinstance(entries, list):
        raise ModelError("objectives: must be an array of tables ([[objectives]])")
    for i, entry in enumerate(entries):
        field = f"objectives[{i}]"
        if not isinstance(entry, dict):
            raise ModelError(f"{field}: must be a table with metric and goal, got {shown(entry)}")
        unknown = sorted(set(entry) - {"metric", "goal"})
        if unknown:
            raise ModelError(f"{field}.{unknown[0]}: unknown key; valid: metric, goal")
        metric = _metric_name(entry.get("metric"), f"{field}.metric", judged)
        goal = {"minimise": "minimize", "maximise": "maximize"}.get(
            entry.get("goal", "minimize"), entry.get("goal", "minimize"))
        if goal not in ("minimize", "maximize"):
            raise ModelError(f"{field}.goal: must be minimize or maximize, got {shown(goal)}")
        objectives.append((metric, goal))
    if method in ("differential_evolution", "nsga2") and not objectives:
        raise ModelError(f"objectives: search.method = {method!r} needs at least one objective")
    if method == "differential_evolution" and len(objectives) != 1:
        raise ModelError("objectives: differential_evolution optimises one objective, got "
                         f"{len(objectives)}; use nsga2 for several")
    return objectives


def _constraints(entries, judged) -> list:
    """The ``constraints``: (metric, operator, bound) triples."""
    constraints = []
    if not isinstance(entries, list):
        raise ModelError("constraints: must be a list of strings such as \"isotropy <= 2\"")
    for i, text_c in enumerate(entries):
        field = f"constraints[{i}]"
        match = CONSTRAINT.match(text_c) if isinstance(text_c, str) else None
        if match is None:
            raise ModelError(f"{field}: cannot read {shown(text_c)}; write METRIC <= NUMBER "
                             "(or >=, <, >), e.g. \"isotropy <= 2\"")
        name, op, bound = match.groups()
        constraints.append((_metric_name(name, field, judged), op, float(bound)))
    return constraints


def _options(metrics_table, objectives, constraints, judged, budget_opts) -> MetricOptions:
    """The ``[metrics]`` table with the metrics the objectives and constraints need."""
    if not isinstance(metrics_table, dict):
        raise ModelError(f"metrics: must be a table, got {shown(metrics_table)}")
    unknown = sorted(set(metrics_table) - {"evaluation_hz", "band_hz", "extra"})
    if unknown:
        raise ModelError(f"metrics.{unknown[0]}: unknown key; valid: evaluation_hz, band_hz, "
                         "extra")
    band = metrics_table.get("band_hz")
    if band is not None:
        if (not isinstance(band, list) or len(band) != 3
                or not isinstance(band[2], int) or band[2] < 2):
            raise ModelError(f"metrics.band_hz: must be [fmin, fmax, points], got {shown(band)}")
        if band[2] > MAX_BAND_POINTS:
            raise ModelError(f"metrics.band_hz: {band[2]} points, more than the "
                             f"{MAX_BAND_POINTS} accepted")
        fmin, fmax = (number(v, "metrics.band_hz", minimum=None) for v in band[:2])
        if not 0 < fmin < fmax:
            raise ModelError(f"metrics.band_hz: need 0 < fmin < fmax, got {shown(band)}")
        band = np.geomspace(fmin, fmax, band[2])
    extra = metrics_table.get("extra", [])
    if not isinstance(extra, list):
        raise ModelError(f"metrics.extra: must be a list of metric names, got {shown(extra)}")
    for i, name in enumerate(extra):
        if not isinstance(name, str) or name not in METRICS and name not in OPTIONAL_GROUPS:
            raise ModelError(f"metrics.extra[{i}]: unknown metric {shown(name)}; valid: "
                             + VALID_METRICS)
    wanted = [m for m in list(extra) + [m for m, _ in objectives] + [c[0] for c in constraints]
              if m not in judged]
    try:
        options = metric_options(wanted, metrics_table.get("evaluation_hz", 1000.0), band,
                                 budget=budget_opts)
    except ModelError as error:
        raise ModelError(f"metrics.{error}") from None
    return options


def _output_and_name(data: dict, path: Path) -> tuple:
    """``[output]``'s ``best`` and the study's ``name`` (the file's stem by default)."""
    output = data.get("output", {})
    if not isinstance(output, dict) or sorted(set(output) - {"best"}):
        raise ModelError(f"output: must be a table with best = N, got {shown(output)}")
    best = _integer(output.get("best", 3), "output.best", minimum=0, maximum=MAX_BEST)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise ModelError(f"name: must be a string, got {shown(name)}")
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise ModelError(f"name: must be one line of printable text, got {shown(name)}")
    suffix = f"-best{max(best, 1)}"  # the best designs' model names
    if len(name) + len(suffix) > MAX_NAME_LENGTH:
        raise ModelError(f"name: at most {MAX_NAME_LENGTH - len(suffix)} characters (the "
                         f"best designs are named NAME{suffix}, at most {MAX_NAME_LENGTH}), "
                         f"got {len(name)}")
    return best, name


def _grid_budget(parameters, points: int, budget: int, budget_given: bool) -> int:
    """The designs of a grid (its size), refused above :data:`MAX_DESIGNS` or above a
    ``search.budget`` given."""
    size = grid_size(parameters, points)
    if size > MAX_DESIGNS:
        raise ModelError(f"search.points: the grid has {size} designs, more than the "
                         f"{MAX_DESIGNS} accepted; lower search.points or give fewer "
                         "values")
    if budget_given and size > budget:
        raise ModelError(f"search.budget: the grid has {size} designs, more than the "
                         f"budget {budget}; lower search.points or raise the budget")
    return size


def grid_size(parameters, points: int) -> int:
    """Number of designs of the full grid.

    Parameters
    ----------
    parameters : sequence of Parameter
    points : int
        Points per range.

    Returns
    -------
    int
    """
    return int(np.prod([len(p.values) if p.values else points for p in parameters],
                       dtype=object))


__all__ = ["MAX_BEST", "MAX_CHUNK_SIZE", "MAX_DESIGNS", "MAX_GRID_POINTS", "MAX_POPULATION",
           "SEARCHES", "Parameter", "Study", "grid_size", "load_study"]
