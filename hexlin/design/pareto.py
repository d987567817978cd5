"""The designs a study keeps: feasibility under its constraints, the objectives to
minimise, the Pareto set, its 2-objective hypervolume and the best designs chosen from it.
"""

from __future__ import annotations

import numpy as np

from .study_file import Study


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


__all__ = ["choose_best", "feasible", "hypervolume_2d", "objective_matrix", "pareto_mask"]
