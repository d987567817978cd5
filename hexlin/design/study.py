"""Design studies: TOML study files, sampling, optimisers, the Pareto set, outputs.

A study file (documented in the README) names a starting model, parameter ranges or
value lists, objectives, constraints and a search (``grid``, ``sobol``, ``lhs``,
``differential_evolution``, ``nsga2``). :func:`run_study` evaluates it chunk by chunk
(every finished chunk is written atomically to ``OUT/chunks/``, so an interrupted study
resumes), then writes ``results.parquet``, ``pareto.csv``, the best designs as model
TOML files and figures, all or nothing.

A run holds a lock on ``OUT`` from start to end (``OUT/.hexlin-design.lock``), records
what its chunks were made from and which chunk files it wrote in ``OUT/chunks/study.json``
and the outputs it wrote in ``OUT/.hexlin-design.json``: only files recorded there are
ever replaced or removed.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io as _stringio
import json
import math
import os
import re
import sys
import warnings
from pathlib import Path

import numpy as np

from ..errors import SHOWN_PATH_LIMIT, ModelError, ModelWarning, shown
from ..description.model import MAX_NAME_LENGTH
from ..description.toml import model_from_dict, model_toml, parse_toml, read_text
from ..files import atomic_write_all, figure_writer, json_writer, run_lock, text_writer
from ..plot import plain_text
from ..progress import Progress

from .batch import DesignBase, build, check_parameter_names, design_base
from .core import chunk_bounds, run_chunks
from .metrics import (MAX_BAND_POINTS, METRICS, OPTIONAL_GROUPS, VALID_METRICS, MetricOptions,
                      metric_options)
from .results import DesignTable, require

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass

SEARCHES = ("grid", "sobol", "lhs", "differential_evolution", "nsga2")
STUDY_KEYS = ("model", "bc", "parameters", "objectives", "constraints", "search", "metrics",
              "output", "name", "budget")
SEARCH_KEYS = ("method", "budget", "seed", "chunk_size", "points", "population")
CONSTRAINT = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=|<|>)\s*"
                        r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*$")
PENALTY = 1e12
OPTIMISERS = ("differential_evolution", "nsga2")

#: The chunks' record in ``OUT/chunks/`` (what they were made from, which files a run wrote).
RECORD = "study.json"
RECORD_FORMAT = 2
#: The record of the outputs a run wrote in ``OUT`` (only those are ever removed).
MANIFEST = ".hexlin-design.json"
#: Held (flock) by a run from start to end.
LOCK = ".hexlin-design.lock"
#: Largest record read (bytes).
MAX_RECORD_BYTES = 16 * 2 ** 20
OUTPUT_NAME = re.compile(r"^(?:results\.parquet|pareto\.csv|best_[1-9][0-9]*\.toml|"
                         r"(?:pareto|parallel|bode|geometry|trade|pareto_margins)\.png)$")
CHUNK_NAME = re.compile(r"^chunk-([0-9]{6,})\.parquet$")
#: What each part of :meth:`Study.fingerprint` is, for a refused ``--resume``.
CHANGED = {"designs": "the study's parameters, search or objectives changed",
           "model": "the study's base model changed",
           "metrics": "the metric options changed"}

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


def _path(path) -> str:
    """A path in a message, whole (its end names the file)."""
    return shown(os.fspath(path), SHOWN_PATH_LIMIT)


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


def _number(value, field):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ModelError(f"{field}: must be a finite number, got {shown(value)}")
    return float(value)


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
        return Parameter(name, values=tuple(_number(v, f"{field}.values") for v in values))
    if name == "bc":
        raise ModelError(f"{field}: bc takes values = [\"pin-slider\", \"pin-pin\"], not a range")
    bounds = spec["range"]
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise ModelError(f"{field}: a range must be [lo, hi], got {shown(bounds)}")
    lo, hi = (_number(v, field) for v in bounds)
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

    search = data.get("search", {})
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

    budget_opts = None
    if "budget" in data:
        from .budget_metrics import budget_table

        budget_opts = budget_table(data["budget"], path.parent, base.manipulator)
    judged = () if budget_opts is None else budget_opts.columns

    objectives = []
    entries = data.get("objectives", [])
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

    constraints = []
    entries = data.get("constraints", [])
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

    metrics_table = data.get("metrics", {})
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
        fmin, fmax = (_number(v, "metrics.band_hz") for v in band[:2])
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
    if method == "grid":
        size = grid_size(parameters, points)
        if size > MAX_DESIGNS:
            raise ModelError(f"search.points: the grid has {size} designs, more than the "
                             f"{MAX_DESIGNS} accepted; lower search.points or give fewer "
                             "values")
        if "budget" in search and size > budget:
            raise ModelError(f"search.budget: the grid has {size} designs, more than the "
                             f"budget {budget}; lower search.points or raise the budget")
        budget = size
    return Study(path=path, text=text, base=base, bc=bc, parameters=parameters,
                 objectives=tuple(objectives), constraints=tuple(constraints), method=method,
                 budget=budget, seed=seed, chunk_size=chunk_size, points=points,
                 population=population, options=options, best=best, name=name)


def storage_estimate(study: Study) -> int:
    """Bytes a study's outputs take on disk, estimated before it runs.

    Every design row holds its parameters and metrics as 8-byte numbers, ``valid`` and
    ``reason`` (about 17 bytes when empty), once in ``chunks/`` and once in
    ``results.parquet`` (Parquet's compression only lowers this).

    Parameters
    ----------
    study : Study

    Returns
    -------
    int
    """
    row = 8 * (len(study.parameters) + len(study.options.columns)) + 17
    return 2 * row * study.budget


def check_storage(study: Study, out) -> None:
    """Refuse a study whose outputs (:func:`storage_estimate`) exceed the free disk space
    of the output folder (or of its nearest existing parent).

    Parameters
    ----------
    study : Study
    out : path-like
        The ``--out`` folder.

    Raises
    ------
    ModelError
        ``search.budget: 1000000000 designs need about 880 GB in ...; 71 GB free ...``.
    """
    import shutil

    folder = Path(out).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    need = storage_estimate(study)
    if need > free:
        raise ModelError(f"search.budget: {study.budget} designs need about "
                         f"{need / 1e9:.3g} GB for chunks/ and results.parquet in "
                         f"{str(out)!r}, but only {free / 1e9:.3g} GB are free there; lower "
                         "search.budget or choose another --out")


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


def _with_bc(study: Study, params: dict) -> dict:
    if study.bc is not None:
        n = len(next(iter(params.values())))
        params = dict(params, bc=np.full(n, study.bc, dtype=object))
    return params


def sample_chunks(study: Study):
    """The designs of a sampling study (grid, sobol, lhs), chunk by chunk.

    Parameters
    ----------
    study : Study

    Yields
    ------
    (int, dict)
        Chunk index and its parameter arrays.
    """
    d = len(study.parameters)
    bounds = chunk_bounds(study.budget, study.chunk_size)
    if study.method == "grid":
        axes = [p.grid(study.points) for p in study.parameters]
        shape = [len(a) for a in axes]
        for k, (s, e) in enumerate(bounds):
            index = np.unravel_index(np.arange(s, e), shape)
            yield k, {p.name: axes[j][index[j]] for j, p in enumerate(study.parameters)}
        return
    from scipy.stats import qmc
    if study.method == "sobol":
        sampler = qmc.Sobol(d, scramble=True, rng=study.seed)
        for k, (s, e) in enumerate(bounds):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # balance properties need powers of two
                u = sampler.random(e - s)
            yield k, {p.name: p.from_unit(u[:, j]) for j, p in enumerate(study.parameters)}
        return
    u_all = qmc.LatinHypercube(d, rng=study.seed).random(study.budget)
    for k, (s, e) in enumerate(bounds):
        yield k, {p.name: p.from_unit(u_all[s:e, j]) for j, p in enumerate(study.parameters)}


def read_record(path, field: str):
    """A JSON record hexlin wrote (``chunks/study.json``, ``.hexlin-design.json``).

    Read through :func:`hexlin.io.files.read_text` (a regular file, at most
    :data:`MAX_RECORD_BYTES`, UTF-8): a FIFO, ``/dev/zero`` or a folder is refused
    before anything is read.

    Parameters
    ----------
    path : path-like
        The record.
    field : str
        The option it belongs to, for the message (``--out``, ``--resume``).

    Returns
    -------
    dict or None
        The JSON object, or None if there is no file.

    Raises
    ------
    ModelError
        One line naming the file, e.g. ``--resume: 'out/chunks/study.json' is not a
        hexlin record (not JSON: ...); move it away or choose another --out``.
    """
    if not os.path.lexists(path):
        return None
    text = read_text(path, field, MAX_RECORD_BYTES)

    def refuse(why):
        return ModelError(f"{field}: {_path(path)} is not a hexlin record ({why}); "
                          "move it away or choose another --out")

    try:
        data = json.loads(text)
    except ValueError as error:
        raise refuse(f"not JSON: {str(error)[:80]}") from None
    except RecursionError:
        raise refuse("not JSON: nested too deeply") from None
    if not isinstance(data, dict):
        raise refuse(f"a JSON {type(data).__name__}, not an object")
    return data


def _chunk_record(data, path, field):
    """The chunk keys a valid ``study.json`` lists (a set), its fingerprint and whether
    its run finished; an earlier hexlin's record (``sha256`` only) gives no keys."""
    if data is None:
        return set(), None, True
    if data.get("format") != RECORD_FORMAT:
        if isinstance(data.get("sha256"), str):  # hexlin before the chunk records
            return set(), None, True
        raise ModelError(f"{field}: {_path(path)} is not a hexlin record (format "
                         f"{shown(data.get('format'))}, expected {RECORD_FORMAT}); move it "
                         "away or choose another --out")
    fingerprint, spans, complete = (data.get("fingerprint"), data.get("chunks"),
                                    data.get("complete"))
    good = (isinstance(fingerprint, dict) and isinstance(complete, bool)
            and isinstance(spans, list) and all(isinstance(v, str) for v in fingerprint.values())
            and all(isinstance(span, list) and len(span) == 2
                    and all(type(k) is int for k in span) and 0 <= span[0] < span[1]
                    for span in spans))
    if not good:
        raise ModelError(f"{field}: {_path(path)} is not a hexlin record (bad "
                         "fingerprint, chunks or complete); move it away or choose another "
                         "--out")
    keys = set()
    for a, b in spans:
        keys.update(range(a, b))
    return keys, fingerprint, complete


def _spans(keys) -> list:
    """Sorted keys as ``[start, stop)`` spans (the record stays small)."""
    spans = []
    for k in sorted(keys):
        if spans and spans[-1][1] == k:
            spans[-1][1] = k + 1
        else:
            spans.append([k, k + 1])
    return spans


def _params_digest(params: dict) -> str:
    """SHA-256 of a chunk's parameter columns (names and values)."""
    h = hashlib.sha256()
    for name in sorted(params):
        values = np.asarray(params[name])
        h.update(f"{name}\0{len(values)}\0".encode())
        if values.dtype == object or values.dtype.kind in "US":
            h.update("\0".join(map(str, values)).encode())
        else:
            h.update(np.ascontiguousarray(values, dtype=float).tobytes())
    return h.hexdigest()


class ChunkStore:
    """Finished chunks as Parquet files in ``OUT/chunks/`` (atomic, resumable).

    ``chunks/study.json`` records what the chunks are made from
    (:meth:`Study.fingerprint`), the chunk files this store wrote and whether the run
    finished; only recorded files are reused, replaced or removed.

    Parameters
    ----------
    folder : path-like
        The ``chunks`` folder.
    study : Study
    resume : bool
        Reuse the recorded chunks of an earlier run of the same study. Without it, the
        chunks of a finished run are removed and a new run starts; an interrupted run's
        are kept and the run is refused (continue it with ``--resume``).

    Raises
    ------
    ModelError
        A record that is not hexlin's, chunks of another study (``--resume``, naming what
        changed), an interrupted run's chunks (no ``--resume``), or a chunk file the
        record does not list.
    """

    def __init__(self, folder, study: Study, resume: bool):
        self.folder = Path(folder)
        self.study = study
        self.pq = require("pyarrow.parquet")
        self.pa = require("pyarrow")
        self.meta = self.folder / RECORD
        self.fingerprint = study.fingerprint()
        field = "--resume" if resume else "--out"
        recorded, fingerprint, complete = _chunk_record(read_record(self.meta, field),
                                                        self.meta, field)
        shown_folder = _path(self.folder)
        if resume:
            if not os.path.lexists(self.meta):
                raise ModelError(f"--resume: {shown_folder} holds no chunks of a study; "
                                 "run without --resume")
            if fingerprint is None:
                raise ModelError(f"--resume: the chunks in {shown_folder} were made by an "
                                 "earlier hexlin that did not record their model; move them "
                                 "away and run without --resume, or change --out")
            self._check_fingerprint(fingerprint, shown_folder)
        on_disk = self._files()
        for key, path in sorted(on_disk.items()):
            if key not in recorded:
                raise ModelError(f"--out: {_path(path)} is not a chunk file that "
                                 f"{_path(self.meta)} records hexlin writing; move it "
                                 "away or choose another --out")
        if not resume:
            left = sorted(set(on_disk) & recorded)
            if left and not complete:
                raise ModelError(f"--out: {shown_folder} holds {len(left)} chunks of an "
                                 "interrupted run; continue it with --resume, or move the "
                                 "folder away (or choose another --out) to start over")
            for key in left:  # a finished run's: results.parquet holds them
                on_disk[key].unlink()
            recorded = set()
        self.recorded = recorded
        self.expected = {}
        self.reused = 0
        self.folder.mkdir(parents=True, exist_ok=True)
        self._write_record(complete=False)

    def _check_fingerprint(self, old, shown_folder):
        new = self.fingerprint
        reasons = [CHANGED[k] for k in CHANGED if old.get(k) != new[k]]
        if old.get("hexlin") != new["hexlin"]:
            reasons.append(f"they were made by hexlin {shown(old.get('hexlin'))}, this is "
                           f"hexlin {new['hexlin']}")
        if reasons:
            what = "model" if reasons == [CHANGED["model"]] else "study"
            raise ModelError(f"--resume: the chunks in {shown_folder} were made from a "
                             f"different {what} ({'; '.join(reasons)}); run without --resume "
                             "or change --out")

    def _files(self) -> dict:
        """Chunk files in the folder, by key."""
        if not self.folder.is_dir():
            return {}
        out = {}
        for path in self.folder.iterdir():
            match = CHUNK_NAME.match(path.name)
            if match:
                out[int(match.group(1))] = path
        return out

    def record(self, complete: bool, keys=None) -> dict:
        """The content of ``chunks/study.json``.

        Parameters
        ----------
        complete : bool
            The run finished (its outputs are written).
        keys : iterable of int, optional
            The chunk files listed (default: every one this store wrote or reused).

        Returns
        -------
        dict
        """
        return {"format": RECORD_FORMAT, "study": str(self.study.path),
                "fingerprint": self.fingerprint,
                "chunks": _spans(self.recorded if keys is None else keys),
                "complete": complete}

    def _write_record(self, complete: bool) -> None:
        text = json.dumps(self.record(complete), indent=1) + "\n"
        self._atomic(self.meta, lambda tmp: Path(tmp).write_text(text))

    def path(self, key: int) -> Path:
        """File of chunk ``key``.

        Parameters
        ----------
        key : int
            0-based chunk index: chunks are numbered in the order the study evaluates
            them (a sampling study's blocks of ``chunk_size`` designs, an optimiser's
            successive batches).

        Returns
        -------
        Path
            ``folder / "chunk-NNNNNN.parquet"``, the index zero-padded to 6 digits.
        """
        return self.folder / f"chunk-{key:06d}.parquet"

    @staticmethod
    def _atomic(path, write):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            write(tmp)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()

    def load(self, key: int, params: dict):
        """The stored columns of chunk ``key`` if it holds exactly ``params``, else None.

        Only a chunk file the record lists is read.

        Parameters
        ----------
        key : int
        params : dict

        Returns
        -------
        dict or None
        """
        path = self.path(key)
        if key not in self.recorded or not path.exists():
            return None
        try:
            table = DesignTable.from_arrow(self.pq.read_table(path))
        except Exception:
            return None
        for name, values in params.items():
            if name not in table or len(table[name]) != len(values):
                return None
            stored = table[name]
            if values.dtype == object or stored.dtype == object:
                if list(stored) != list(values):
                    return None
            elif not np.array_equal(stored, values):
                return None
        self.reused += 1
        self.expected[key] = _params_digest(params)
        return {k: table[k] for k in table.columns if k not in params}

    def save(self, key: int, params: dict, columns: dict) -> None:
        """Write chunk ``key`` atomically (temporary name, then rename).

        The record lists the file before it is written, so that no chunk file of this
        run is ever unrecorded.

        Parameters
        ----------
        key : int
        params, columns : dict
        """
        table = DesignTable({**params, **columns}).to_arrow()
        if key not in self.recorded:
            self.recorded.add(key)
            self._write_record(complete=False)
        self._atomic(self.path(key), lambda tmp: self.pq.write_table(table, tmp))
        self.expected[key] = _params_digest(params)

    def verify(self, key: int, table=None) -> None:
        """Check that chunk ``key`` still holds the designs this run evaluated.

        Parameters
        ----------
        key : int
        table : pyarrow.Table, optional
            The chunk, if already read (else its parameter columns are read).

        Raises
        ------
        ModelError
            ``--out: 'OUT/chunks/chunk-000003.parquet' no longer holds ...``.
        """
        path = self.path(key)
        names = self.study_parameter_names()
        try:
            if table is None:
                table = self.pq.read_table(path, columns=names)
            params = DesignTable.from_arrow(table.select(names)).to_dict()
            same = _params_digest(params) == self.expected.get(key)
        except Exception:  # missing, unreadable, other columns
            same = False
        if not same:
            raise ModelError(f"--out: {_path(path)} no longer holds the designs this "
                             "run evaluated (did another run write into the folder?); "
                             "nothing was written, run again")

    def study_parameter_names(self) -> list:
        """Names of the parameter columns of every chunk (with ``bc`` if it is fixed)."""
        names = [p.name for p in self.study.parameters]
        return names + (["bc"] if self.study.bc is not None else [])

    def keys(self) -> list:
        """Indices of the stored chunks, sorted."""
        return sorted(self._files())


def _violation(table_cols: dict, constraints) -> np.ndarray:
    """Sum of constraint violations (0 where all hold); NaN metrics count as violated."""
    total = None
    for name, op, bound in constraints:
        v = np.asarray(table_cols[name], dtype=float)
        if op in ("<=", "<"):
            amount = v - bound
        else:
            amount = bound - v
        if op in ("<", ">"):
            amount = np.where(amount == 0, 1e-300, amount)
        amount = np.where(np.isnan(amount), np.inf, np.maximum(amount, 0.0))
        total = amount if total is None else total + amount
    return total


def feasible(columns: dict, constraints) -> np.ndarray:
    """Valid designs that satisfy every constraint.

    Parameters
    ----------
    columns : mapping
        Column name -> array (``valid`` and the constrained metrics).
    constraints : sequence of (str, str, float)

    Returns
    -------
    ndarray of bool
    """
    ok = np.asarray(columns["valid"], bool).copy()
    if constraints:
        ok &= _violation(columns, constraints) == 0
    return ok


def objective_matrix(columns: dict, objectives) -> np.ndarray:
    """Objectives as a matrix to minimise (maximised metrics negated).

    Parameters
    ----------
    columns : mapping
    objectives : sequence of (str, str)

    Returns
    -------
    ndarray, shape (N, n_objectives)
    """
    return np.column_stack([(-1.0 if goal == "maximize" else 1.0)
                            * np.asarray(columns[name], dtype=float)
                            for name, goal in objectives])


def pareto_mask(F: np.ndarray) -> np.ndarray:
    """Non-dominated rows of ``F`` (minimisation); equal rows are all kept.

    Parameters
    ----------
    F : ndarray, shape (N, k)

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    F = np.asarray(F, dtype=float)
    N, k = F.shape
    mask = np.zeros(N, bool)
    if N == 0:
        return mask
    if k == 1:
        return F[:, 0] == F[:, 0].min()
    order = np.lexsort(F.T[::-1])  # by f1, then f2, ...
    if k == 2:  # sorted by f1: non-dominated iff f2 beats every smaller f1 (vectorised)
        f = F[order]
        start = np.searchsorted(f[:, 0], f[:, 0], side="left")  # first of each f1 tie
        running = np.minimum.accumulate(f[:, 1])
        before = np.where(start > 0, running[np.maximum(start - 1, 0)], np.inf)
        keep = (f[:, 1] == f[start, 1]) & (f[:, 1] < before)
        mask[order[keep]] = True
        return mask
    front = np.zeros((0, k))
    front_idx = np.zeros(0, int)
    for start in range(0, N, 2048):
        idx = order[start:start + 2048]
        cand = F[idx]
        pool = np.vstack([front, cand])
        pool_idx = np.concatenate([front_idx, idx])
        le = np.all(pool[:, None, :] <= pool[None, :, :], axis=2)
        lt = np.any(pool[:, None, :] < pool[None, :, :], axis=2)
        dominated = np.any(le & lt, axis=0)
        front, front_idx = pool[~dominated], pool_idx[~dominated]
    mask[front_idx] = True
    return mask


def hypervolume_2d(F: np.ndarray, reference) -> float:
    """Hypervolume (area) dominated by 2-objective points, up to ``reference`` (minimise).

    Parameters
    ----------
    F : ndarray, shape (N, 2)
    reference : sequence of 2 float

    Returns
    -------
    float
    """
    F = np.asarray(F, dtype=float)
    F = F[np.all(F < np.asarray(reference), axis=1)]
    if not len(F):
        return 0.0
    F = F[pareto_mask(F)]
    F = F[np.argsort(F[:, 0])]
    xs = np.append(F[1:, 0], reference[0])
    return float(np.sum((xs - F[:, 0]) * (reference[1] - F[:, 1])))


class _Evaluator:
    """Evaluates parameter chunks for a study, through the chunk store and progress."""

    def __init__(self, study, store, executor, progress):
        self.study, self.store = study, store
        self.executor, self.progress = executor, progress
        self.key = 0

    def run(self, chunks, keep: bool = True):
        """Evaluate chunks of parameters (one chunk key each, in order), streaming.

        Stored chunks are reused; the others go to the executor as the iterator
        yields them, with a bounded number in flight. Returns ``[(params, columns)]``
        in order when ``keep``, else an empty list (sampling studies).
        """
        results = {}

        def jobs():
            for params in chunks:
                key = self.key
                self.key += 1
                stored = self.store.load(key, params) if self.store else None
                if stored is not None:
                    if keep:
                        results[key] = (params, stored)
                    self.progress.update(len(next(iter(params.values()))), computed=False)
                else:
                    yield key, params

        def done(key, params, columns):
            if self.store:
                self.store.save(key, params, columns)
            if keep:
                results[key] = (params, columns)
            self.progress.update(len(columns["valid"]))

        run_chunks(self.study.base, jobs(), self.study.options, self.executor, done)
        return [results[k] for k in sorted(results)]

    def evaluate(self, params: dict) -> dict:
        """All columns of a set of designs, split into chunks of ``chunk_size``."""
        n = len(next(iter(params.values())))
        parts = self.run([{k: v[s:e] for k, v in params.items()}
                          for s, e in chunk_bounds(n, self.study.chunk_size)])
        out = dict(params)
        for name in parts[0][1]:
            out[name] = np.concatenate([c[name] for _, c in parts])
        return out


def _designs_from_x(study: Study, X: np.ndarray) -> dict:
    """Optimiser variables (ranges in value, lists as indices) to parameter arrays."""
    params = {}
    for j, p in enumerate(study.parameters):
        if p.values:
            index = np.clip(np.floor(X[:, j]).astype(int), 0, len(p.values) - 1)
            params[p.name] = np.array(p.values, dtype=object if p.name == "bc" else float)[index]
        elif p.log:
            params[p.name] = np.exp(X[:, j])
        else:
            params[p.name] = X[:, j].astype(float)
    return _with_bc(study, params)


def _bounds(study: Study):
    out = []
    for p in study.parameters:
        if p.values:
            out.append((0.0, len(p.values) - 1e-9))
        elif p.log:
            out.append((math.log(p.lo), math.log(p.hi)))
        else:
            out.append((p.lo, p.hi))
    return out


def _penalised(study: Study, cols: dict) -> np.ndarray:
    f = objective_matrix(cols, study.objectives)[:, 0]
    bad = ~np.asarray(cols["valid"], bool) | ~np.isfinite(f)
    if study.constraints:
        v = _violation(cols, study.constraints)
        over = v > 0
        f = np.where(over, PENALTY * (1 + np.minimum(v, 1e6)), f)
    return np.where(bad, 10 * PENALTY, f)


def _run_differential_evolution(study, evaluator):
    from scipy.optimize import differential_evolution
    bounds = _bounds(study)
    d = len(bounds)
    popsize = max(1, study.population // d)
    maxiter = max(1, study.budget // (popsize * d) - 1)

    def func(x):
        X = np.atleast_2d(x.T) if x.ndim == 2 else x[None, :]
        cols = evaluator.evaluate(_designs_from_x(study, X))
        return _penalised(study, cols)

    integrality = [bool(p.values) for p in study.parameters]
    differential_evolution(func, bounds, vectorized=True, updating="deferred", rng=study.seed,
                           popsize=popsize, maxiter=maxiter, tol=1e-10, atol=0, polish=False,
                           integrality=integrality if any(integrality) else None)


def _run_nsga2(study, evaluator):
    require("pymoo")
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    bounds = np.array(_bounds(study))
    n_obj = len(study.objectives)
    n_constr = len(study.constraints) + 1
    problem = Problem(n_var=len(bounds), n_obj=n_obj, n_ieq_constr=n_constr,
                      xl=bounds[:, 0], xu=bounds[:, 1])
    algorithm = NSGA2(pop_size=study.population)
    generations = max(1, study.budget // study.population)
    algorithm.setup(problem, termination=("n_gen", generations), seed=study.seed,
                    verbose=False)
    while algorithm.has_next():
        pop = algorithm.ask()
        X = pop.get("X")
        cols = evaluator.evaluate(_designs_from_x(study, X))
        F = objective_matrix(cols, study.objectives)
        valid = np.asarray(cols["valid"], bool) & np.all(np.isfinite(F), axis=1)
        F = np.where(valid[:, None], F, 1e30)
        G = [np.where(valid, -1.0, 1.0)]
        for name, op, bound in study.constraints:
            v = np.asarray(cols[name], dtype=float)
            g = v - bound if op in ("<=", "<") else bound - v
            G.append(np.where(valid, g, 1.0))
        pop.set("F", F, "G", np.column_stack(G))
        algorithm.tell(infills=pop)


def choose_best(columns: dict, study: Study, mask: np.ndarray) -> list:
    """Row indices of the designs written as model files.

    One objective: the ``best`` lowest (highest for maximize) feasible designs. Several:
    the best design of each objective on the Pareto set, then the compromise (least
    normalised distance to the ideal point), then further Pareto designs.

    Parameters
    ----------
    columns : dict
    study : Study
    mask : ndarray of bool
        The Pareto set.

    Returns
    -------
    list of int
    """
    if study.best == 0 or not mask.any() or not study.objectives:
        return []
    idx = np.flatnonzero(mask)
    F = objective_matrix({k: v[idx] for k, v in columns.items()}, study.objectives)
    if len(study.objectives) == 1:
        feas = np.flatnonzero(feasible(columns, study.constraints))
        f = objective_matrix({k: v[feas] for k, v in columns.items()}, study.objectives)[:, 0]
        return [int(i) for i in feas[np.argsort(f, kind="stable")[:study.best]]]
    chosen = []
    for j in range(F.shape[1]):
        chosen.append(int(idx[np.argmin(F[:, j])]))
    span = np.ptp(F, axis=0)
    span[span == 0] = 1.0
    distance = np.linalg.norm((F - F.min(axis=0)) / span, axis=1)
    for i in np.argsort(distance, kind="stable"):
        chosen.append(int(idx[i]))
    unique = []
    for i in chosen:
        if i not in unique:
            unique.append(i)
    return unique[:study.best]


def _row(columns: dict, study: Study, i: int) -> dict:
    row = {p.name: columns[p.name][i] for p in study.parameters}
    if study.bc is not None:
        row["bc"] = study.bc
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}


def _figures(study, columns, shown_mask, mask, chosen, chosen_rows, models, start, out):
    """``(path, writer)`` pairs of the figures (``columns``: the retained designs)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    writers = []

    def saver(make):
        return figure_writer(make, dpi=100)

    names = [m for m, _ in study.objectives] or ["isotropy", "moment_plateau_db"]
    shown = np.flatnonzero(shown_mask)

    def front():
        fig, ax = plt.subplots(figsize=(6, 4.5))
        if len(names) >= 2:
            x, y = names[0], names[1]
        else:
            x, y = study.parameters[0].name, names[0]
        if x == "bc" or y == "bc":
            x = y = names[0]
        ax.scatter(columns[x][shown], columns[y][shown], s=4, color="0.7", label="feasible")
        if len(names) >= 2:
            ax.scatter(columns[x][mask], columns[y][mask], s=12, color="tab:blue",
                       label="Pareto set")
        if chosen:
            ax.scatter(columns[x][chosen], columns[y][chosen], s=50, marker="*",
                       color="tab:red", label="chosen")
        if x in start and y in start:
            ax.scatter([start[x]], [start[y]], s=60, marker="D", color="k", label="start")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(plain_text(f"{study.name}: {study.method}"))
        ax.legend(fontsize=8)
        fig.tight_layout()
        return fig

    writers.append((out / "pareto.png", saver(front)))
    if len(study.objectives) > 2 and mask.any():
        def parallel():
            fig, ax = plt.subplots(figsize=(7, 4.5))
            F = np.column_stack([columns[n][mask] for n in names])
            lo, hi = F.min(axis=0), F.max(axis=0)
            span = np.where(hi > lo, hi - lo, 1.0)
            for row in (F - lo) / span:
                ax.plot(range(len(names)), row, color="tab:blue", alpha=0.3, lw=0.8)
            ax.set_xticks(range(len(names)), names, rotation=20, fontsize=8)
            ax.set_ylabel("normalised over the Pareto set")
            ax.set_title("Pareto set, parallel coordinates")
            fig.tight_layout()
            return fig
        writers.append((out / "parallel.png", saver(parallel)))
    if chosen:
        from ..plot import plot_geometries
        from ..engines import linearize
        from ..plot import plot_transfer_matrix

        f = np.logspace(-1, 3, 200)

        def bode():
            start_model = study.base.manipulator
            if study.bc is not None:
                start_model = start_model.with_bc(study.bc)
            responses = [linearize(start_model).transfer_matrix(f)]
            labels = ["start"]
            for k, m in zip(chosen_rows, models):
                responses.append(linearize(m).transfer_matrix(f))
                labels.append(f"design {k}")
            return plot_transfer_matrix(responses, labels=labels,
                                        title=f"{study.name}: chosen designs against the start")

        def geometry():  # one scale for every design, the legend below the drawings
            return plot_geometries(models, titles=[f"design {k}" for k in chosen_rows])

        writers.append((out / "bode.png", saver(bode)))
        writers.append((out / "geometry.png", saver(geometry)))
    if study.options.budget is not None:
        writers += _budget_figures(study, columns, shown_mask, mask, start, out, saver)
    return writers


def _budget_figure_columns(study) -> set:
    """The columns the budget's decision figures read (none without a budget)."""
    if study.options.budget is None:
        return set()
    ranges = [p.name for p in study.parameters if p.is_range][:2]
    return {"margin_db", *ranges} | ({"bc"} if any(p.name == "bc" for p in study.parameters)
                                     else set())


def _budget_figures(study, columns, shown_mask, mask, start, out, saver) -> list:
    """The decision figures of a study judged by a budget: ``trade.png`` (the worst margin
    against the first one or two range parameters, per BC, with the pass line) and
    ``pareto_margins.png`` (the objectives coloured by the margin)."""
    from .figures import plot_pareto_margins, plot_trade

    ranges = [p.name for p in study.parameters if p.is_range]
    shown = {k: np.asarray(v)[shown_mask] for k, v in columns.items()}
    writers = []
    if ranges:
        writers.append((out / "trade.png", saver(lambda: plot_trade(
            shown, ranges[0], ranges[1] if len(ranges) > 1 else None,
            title=f"{study.name}: worst margin against the design"))))
    names = [m for m, _ in study.objectives]
    if len(names) >= 2:
        x, y = names[0], names[1]
    elif names and ranges:
        x, y = ranges[0], names[0]
    else:
        return writers
    writers.append((out / "pareto_margins.png", saver(lambda: plot_pareto_margins(
        shown, x, y, pareto=np.asarray(mask)[shown_mask], start=start,
        title=f"{study.name}: {study.method}, coloured by the worst margin"))))
    return writers


def _csv_text(columns: dict, rows, labels) -> str:
    """CSV of some rows; the first column ``row`` is ``labels`` (rows of results.parquet)."""
    buffer = _stringio.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["row"] + list(columns))
    for i, label in zip(rows, labels):
        out = [str(int(label))]
        for name in columns:
            v = columns[name][i]
            out.append(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v))
        writer.writerow(out)
    return buffer.getvalue()


def run_study(study: Study, out, executor=None, resume: bool = False, stream=None,
              figures: bool = True) -> dict:
    """Run a study and write its outputs into ``out``.

    The run holds ``OUT/.hexlin-design.lock`` from start to end (a second run into the
    same folder is refused at once). The final files are written all or nothing; only
    then are the files an earlier run recorded writing (``OUT/.hexlin-design.json``)
    and this run does not write removed. Nothing else in ``out`` is touched.

    Parameters
    ----------
    study : Study
    out : path-like
        Output folder: ``chunks/`` (kept after the run, see :class:`ChunkStore`), then
        ``results.parquet``, ``pareto.csv``, ``best_<k>.toml``, ``pareto.png``,
        ``parallel.png`` (more than two objectives), ``bode.png``, ``geometry.png``.
    executor : concurrent.futures.Executor or distributed.Client, optional
    resume : bool
        Reuse the finished chunks of an earlier, interrupted run.
    stream : file, optional
        Progress output (default stderr).
    figures : bool
        Draw the PNG figures (False: the tables and model files only; the figures an
        earlier run wrote are then removed with its other outputs).

    Returns
    -------
    dict
        ``designs`` (count), ``pareto`` (row indices), ``best`` (row indices), ``files``,
        ``reused_chunks``.

    Raises
    ------
    ModelError
        Another run holds the folder, a record in it is not hexlin's, its chunks are of
        another study (``--resume``) or of an interrupted run (without ``--resume``).
    """
    pq = require("pyarrow.parquet")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ModelError(f"--out: {_path(out)} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    with run_lock(out / LOCK, "hexlin.design"):
        return _run_locked(pq, study, out, executor, resume, stream, figures)


def _recorded_outputs(out: Path) -> list:
    """Names of the outputs an earlier run recorded writing in ``out`` (only hexlin's)."""
    path = out / MANIFEST
    data = read_record(path, "--out")
    if data is None:
        return []
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ModelError(f"--out: {_path(path)} is not a hexlin record (files must be a "
                         "list of names); move it away or choose another --out")
    return [f for f in files if OUTPUT_NAME.match(f)]


def _run_locked(pq, study, out, executor, resume, stream, figures=True) -> dict:
    earlier = _recorded_outputs(out)  # refused now if unreadable, not after the run
    store = ChunkStore(out / "chunks", study, resume)
    progress = Progress("hexlin.design", study.budget, "designs", stream=stream)
    evaluator = _Evaluator(study, store, executor, progress)
    try:
        if study.method in ("grid", "sobol", "lhs"):
            evaluator.run((_with_bc(study, params) for _, params in sample_chunks(study)),
                          keep=False)
        elif study.method == "differential_evolution":
            _run_differential_evolution(study, evaluator)
        else:
            _run_nsga2(study, evaluator)
    finally:
        progress.close()
    keys = list(range(evaluator.key))
    for k in keys:  # each chunk still holds what this run evaluated
        store.verify(k)
    paths = [store.path(k) for k in keys]
    schema = pq.read_schema(paths[0])
    union, shown_mask, mask, n_total = _summarise(pq, paths, study)
    chosen_local = choose_best(union, study, mask)
    chosen = [int(union["row"][i]) for i in chosen_local]
    wanted_rows = np.sort(union["row"][mask])
    if len(wanted_rows) > 100000:
        wanted_rows = wanted_rows[:100000]
    rows_needed = np.union1d(wanted_rows, chosen).astype(int)
    full = _rows_from_chunks(pq, paths, rows_needed)
    pareto_cols = {k: v for k, v in full.items()}
    index_of = {int(r): j for j, r in enumerate(rows_needed)}

    def write_parquet(tmp):
        writer = pq.ParquetWriter(tmp, schema)
        try:
            for k, p in zip(keys, paths):
                chunk = pq.read_table(p)
                store.verify(k, chunk)
                writer.write_table(chunk)
        finally:
            writer.close()

    writers = [(out / "results.parquet", write_parquet)]
    pareto_rows = [index_of[int(r)] for r in wanted_rows]
    pareto_text = _csv_text(pareto_cols, pareto_rows, wanted_rows)
    writers.append((out / "pareto.csv", text_writer(pareto_text)))
    start_model = study.base.manipulator
    if study.bc is not None:
        start_model = start_model.with_bc(study.bc)
    chosen_models = []
    for rank, r in enumerate(chosen):
        j = index_of[int(r)]
        model = build(study.base, _row(full, study, j))
        chosen_models.append(model)
        model = dataclasses.replace(model, name=f"{study.name}-best{rank + 1}")
        summary = ", ".join(f"{m} = {float(full[m][j]):.6g}" for m, _ in study.objectives)
        text = model_toml(model, comment=f"{study.name}: results.parquet row {r}; {summary}")
        model_from_dict(parse_toml(text, f"best_{rank + 1}.toml", "model"))  # it must load back
        writers.append((out / f"best_{rank + 1}.toml", text_writer(text)))
    if figures:
        writers += _figures(study, union, shown_mask, mask, chosen_local, chosen,
                            chosen_models, _start_metrics(study, start_model), out)
    files = [Path(p) for p, _ in writers]
    names = [p.name for p in files]
    records = [(out / MANIFEST, json_writer({"format": 1, "files": names})),
               (store.meta, json_writer(store.record(complete=True, keys=keys)))]
    atomic_write_all(writers + records)
    # only now, with the new set in place: what earlier runs recorded and this one did not
    stale = [out / name for name in earlier if name not in names]
    stale += [store.path(k) for k in sorted(store.recorded - set(keys))]
    for path in stale:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as error:
            warnings.warn(f"--out: could not remove {_path(path)} of an earlier run: "
                          f"{error.strerror}", ModelWarning, stacklevel=2)
    return {"designs": n_total, "pareto": wanted_rows.tolist(), "best": chosen,
            "files": [str(p) for p in files], "reused_chunks": store.reused}


def _start_metrics(study, start_model) -> dict:
    """The metrics of the study's start model, for the figures ({} if it has none):
    evaluated with the study's own metric options (``evaluation_hz``, the band, the
    budget), as every design is."""
    from .core import evaluate_chunk

    cols = evaluate_chunk(design_base(start_model),
                          {"payload.mass": np.array([start_model.payload.mass])},
                          study.options)
    if not cols["valid"][0]:
        return {}
    start = {k: v[0] for k, v in cols.items() if k not in ("valid", "reason")}
    # the start's own parameter values, for a figure whose axis is a parameter
    for p in study.parameters:
        group, _, field = p.name.partition(".")
        values = set()
        if group == "strut":
            values = {getattr(link.strut, field) for link in start_model.links}
        elif group == "hexapod" and study.base.hexapod and field in study.base.hexapod:
            values = {study.base.hexapod[field]}
        elif p.name == "payload.mass":
            values = {start_model.payload.mass}
        if len(values) == 1:
            start[p.name] = float(values.pop())
    return start


def _summarise(pq, paths, study, sample: int = 20000):
    """One pass over the chunk files with bounded memory: the Pareto set, the best
    designs of a single objective and a sample of feasible designs for the figures.

    Returns ``(columns, shown, pareto, n)``: the needed columns (plus ``row``, the row of
    results.parquet) of the retained designs, masks over them, and the design count.
    """
    first = study.parameters[0].name
    names = [m for m, _ in study.objectives] or ["isotropy", "moment_plateau_db"]
    needed = sorted({"valid", *names, *(c[0] for c in study.constraints)}
                    | ({first} if len(study.objectives) < 2 and first != "bc" else set())
                    | _budget_figure_columns(study))
    counts = [pq.read_metadata(p).num_rows for p in paths]
    n_total = int(sum(counts))
    rng = np.random.default_rng(0)
    front = top = None
    samples = []
    offset = 0
    for p, n in zip(paths, counts):
        t = DesignTable.from_arrow(pq.read_table(p, columns=needed)).to_dict()
        t["row"] = np.arange(offset, offset + n)
        offset += n
        ok = feasible(t, study.constraints)
        if study.objectives:
            F = objective_matrix(t, study.objectives)
            ok &= np.all(np.isfinite(F), axis=1)
        good = np.flatnonzero(ok)
        take = min(len(good), max(1, int(round(sample * n / n_total))))
        samples.append(DesignTable(t).rows(np.sort(rng.choice(good, take, replace=False))))
        if not study.objectives or not len(good):
            continue
        cand = DesignTable(t).rows(good)
        front = cand if front is None else DesignTable.concat([front, cand])
        front = front.rows(pareto_mask(objective_matrix(front.to_dict(), study.objectives)))
        if len(study.objectives) == 1 and study.best:
            top = cand if top is None else DesignTable.concat([top, cand])
            f = objective_matrix(top.to_dict(), study.objectives)[:, 0]
            top = top.rows(np.sort(np.argsort(f, kind="stable")[:study.best]))
    parts = samples + [x for x in (front, top) if x is not None]
    union = DesignTable.concat(parts)
    rows, first_index = np.unique(union["row"], return_index=True)
    union = union.rows(first_index).to_dict()
    shown = np.isin(rows, np.concatenate([s["row"] for s in samples]))
    pareto = np.isin(rows, front["row"]) if front is not None else np.zeros(len(rows), bool)
    return union, shown, pareto, n_total


def _rows_from_chunks(pq, paths, rows) -> dict:
    """All columns of some global rows, reading one chunk file at a time."""
    parts, start = [], 0
    rows = np.asarray(rows, int)
    for p in paths:
        n = pq.read_metadata(p).num_rows
        local = rows[(rows >= start) & (rows < start + n)] - start
        if len(local):
            t = DesignTable.from_arrow(pq.read_table(p))
            parts.append(t.rows(local))
        start += n
    if not parts:
        t = DesignTable.from_arrow(pq.read_table(paths[0]))
        return t.rows(np.zeros(0, int)).to_dict()
    return DesignTable.concat(parts).to_dict()


def read_results(path) -> DesignTable:
    """A study's ``results.parquet`` as a :class:`DesignTable`.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    DesignTable
    """
    pq = require("pyarrow.parquet")
    return DesignTable.from_arrow(pq.read_table(path))


__all__ = ["MAX_BEST", "MAX_CHUNK_SIZE", "MAX_DESIGNS", "MAX_GRID_POINTS", "MAX_POPULATION",
           "SEARCHES", "ChunkStore", "Parameter", "Study", "check_storage", "choose_best",
           "feasible", "grid_size", "hypervolume_2d", "load_study", "model_toml",
           "objective_matrix", "pareto_mask", "read_results", "run_study", "sample_chunks",
           "storage_estimate"]
