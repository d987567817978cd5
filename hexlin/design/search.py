"""A study's search methods: the designs of a sampling study (grid, Sobol, Latin
hypercube) chunk by chunk, and the optimisers (differential evolution, NSGA-II) asking for
generations of designs; all of them evaluate through one :class:`Evaluator` (the chunk
store, the executor, the progress line).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .core import chunk_bounds, run_chunks
from .pareto import _violation, objective_matrix
from .results import require
from .study_file import Study

PENALTY = 1e12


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


class Evaluator:
    """Evaluates parameter chunks for a study, through the chunk store and progress.

    Parameters
    ----------
    study : Study
    store : ChunkStore or None
        Stored chunks are reused, new ones saved (None: nothing stored).
    executor : concurrent.futures.Executor or distributed.Client or None
    progress : Progress
    """

    def __init__(self, study, store, executor, progress):
        self.study, self.store = study, store
        self.executor, self.progress = executor, progress
        self.key = 0

    def run(self, chunks, keep: bool = True):
        """Evaluate chunks of parameters (one chunk key each, in order), streaming.

        Stored chunks are reused; the others go to the executor as the iterator
        yields them, with a bounded number in flight.

        Parameters
        ----------
        chunks : iterable of dict
            Parameter arrays of each chunk.
        keep : bool
            Return the chunks' columns (an optimiser's generation); False for a sampling
            study, whose chunks are only stored.

        Returns
        -------
        list of (dict, dict)
            ``(params, columns)`` in order when ``keep``, else empty.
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
        """All columns of a set of designs, split into chunks of ``chunk_size``.

        Parameters
        ----------
        params : dict
            Parameter name -> array, one entry per design.

        Returns
        -------
        dict
            The parameters and every metric column.
        """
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


def run_search(study: Study, evaluator: Evaluator) -> None:
    """Run a study's search, every design through ``evaluator``.

    Parameters
    ----------
    study : Study
    evaluator : Evaluator
        Its ``key`` counts the chunks evaluated, in order.
    """
    if study.method in ("grid", "sobol", "lhs"):
        evaluator.run((_with_bc(study, params) for _, params in sample_chunks(study)),
                      keep=False)
    elif study.method == "differential_evolution":
        _run_differential_evolution(study, evaluator)
    else:
        _run_nsga2(study, evaluator)


__all__ = ["Evaluator", "run_search", "sample_chunks"]
