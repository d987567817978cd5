"""One modal form: the partial fractions of a first-order system, batched.

A state space ``x' = A x + B u``, ``y = C x + D u`` with a diagonalisable ``A = V diag(
lambda) V^-1`` has the transfer matrix

    H(s) = C V (s - lambda)^-1 V^-1 B + D = sum_k R_k / (s - lambda_k) + D,

with residues ``R_k = (C v_k) (V^-1 B)_k``. :class:`ModalForm` holds the poles
``lambda``, the output projections ``C V``, the input projections ``V^-1 B``, the exact
direct part ``D``, one condition number of ``V`` and whether it is accepted against one
limit (:data:`hexlin.engines.linalg.MODAL_CONDITION_LIMIT`, and optionally the pole
spread against :data:`~hexlin.engines.linalg.MODAL_SPREAD_LIMIT`), over an optional
leading axis of systems (a batch of designs). Every place that diagonalises a system on
rigid ground builds it here: the linear model's evaluation
(:class:`hexlin.engines.model.LinearModel`), the design batch's metrics
(:class:`hexlin.design.metrics.Batch`), the budget's line evaluation
(:func:`hexlin.budget.spectra.modal_form`) and the time-domain run planning
(:mod:`hexlin.timedomain.planning`).

The condition number is measured the way each caller measured it before this form
existed (its accept/refuse decision on a given system is unchanged): ``"2-norm"`` (the
singular values of ``V``; the linear model), ``"1-norm"`` (``||V||_1 ||V^-1||_1`` from
the inverse, batched; the design metrics), ``"1-norm estimate"`` (LAPACK's ``gecon`` on
the LU factors that also give ``V^-1 B``, O(n^2) after the factorisation; the budget's
lines) or None (no check: the run planning bounds its own accuracy). Every estimate is
held against the one limit, inclusive (the design metrics refused a condition number
equal to the limit; no double-precision estimate lands on 1e6 exactly). The three
estimates differ by at most a factor ``n`` (the state count), so one of them for every
caller would move the decision on systems within that factor of the limit: a change of
numbers that this form leaves to a change of its own.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError, shown
from . import linalg
from .linalg import lu_solve_condition

#: The ways :class:`ModalForm` measures the condition of the eigenvector matrix.
CONDITION_ESTIMATES = ("2-norm", "1-norm", "1-norm estimate", None)


@dataclass(frozen=True)
class ModalForm:
    """Partial fractions ``H(s) = C V (s - lambda)^-1 V^-1 B + D`` of a state space.

    Arrays carry an optional leading axis of systems (``...`` below: none, or ``N``).
    Build it with :meth:`of`.

    Attributes
    ----------
    poles : ndarray, shape (..., n), complex
        Eigenvalues ``lambda`` of ``A`` (rad/s), in the eigensolver's order.
    vectors : ndarray, shape (..., n, n), complex
        Eigenvectors ``V`` (columns).
    outputs : ndarray, shape (..., p, n), complex
        Output projections ``C V`` (``V`` itself when ``C`` is None).
    inputs : ndarray, shape (..., n, m), complex, or None
        Input projections ``V^-1 B`` (None where ``V`` could not be solved with).
    direct : ndarray, shape (..., p, m)
        The exact direct part ``D`` (the limit of H as s -> infinity).
    condition : ndarray, shape (...)
        Condition number of ``V`` in the form's ``estimate`` (inf: singular; 1 on a
        row that was not decomposed).
    accepted : ndarray of bool, shape (...)
        Where the partial fractions are used: ``condition <= limit`` (and the pole
        spread within ``spread_limit`` if one is given) on a decomposed row.
    limit : float
        The condition limit (:data:`hexlin.engines.linalg.MODAL_CONDITION_LIMIT` when
        the form was built).
    estimate : str or None
        How ``condition`` was measured (:data:`CONDITION_ESTIMATES`).
    """

    poles: np.ndarray
    vectors: np.ndarray
    outputs: np.ndarray
    inputs: np.ndarray | None
    direct: np.ndarray
    condition: np.ndarray
    accepted: np.ndarray
    limit: float
    estimate: str | None

    @classmethod
    def of(cls, A, B, C=None, D=None, *, estimate="2-norm", spread_limit=None,
           rows=None, checked=True) -> ModalForm:
        """The modal form of ``(A, B, C, D)``, each with an optional leading axis.

        Parameters
        ----------
        A : ndarray, shape (..., n, n)
            State matrix (real or complex).
        B : ndarray, shape (..., n, m)
            Input matrix.
        C : ndarray, shape (..., p, n), optional
            Output matrix; None: the states themselves (``outputs = V``).
        D : ndarray, shape (..., p, m), optional
            Direct part; default zero.
        estimate : {"2-norm", "1-norm", "1-norm estimate", None}
            How the condition of ``V`` is measured (module docstring); None: no check
            (every row accepted, condition NaN).
        spread_limit : float, optional
            Also refuse a system whose :func:`~hexlin.engines.linalg.pole_spread`
            exceeds this (the linear model passes
            :data:`~hexlin.engines.linalg.MODAL_SPREAD_LIMIT`).
        rows : ndarray of bool, shape (N,), optional
            Batched: the systems to decompose (besides those with a non-finite ``A``,
            which are never decomposed); the others get poles 0, ``V = I`` and are
            not accepted.
        checked : bool or "fallback"
            With ``estimate="1-norm estimate"``: False accepts any solvable ``V`` (no
            limit) after scaling the rows of ``V`` and ``B`` (the states) to a largest
            entry of one, for a caller that measures the form's accuracy itself (the
            coupled system's probes), the condition that of the scaled ``V``;
            ``"fallback"`` takes the checked solve where it is within the limit and the
            scaled one elsewhere (one eigendecomposition for both), the condition that
            of ``V``.

        Returns
        -------
        ModalForm

        Raises
        ------
        numpy.linalg.LinAlgError
            If the eigendecomposition of an unbatched ``A`` fails (a non-finite ``A``).
        """
        if estimate not in CONDITION_ESTIMATES:
            raise ModelError(f"estimate: must be one of {CONDITION_ESTIMATES}, got "
                             f"{shown(estimate)}")
        A = np.asarray(A)
        batched = A.ndim == 3
        if batched:
            poles, V, live = _batched_eig(A, rows)
        else:
            poles, V = np.linalg.eig(A)
            live = np.array(True)
        B = np.asarray(B)
        limit = float(linalg.MODAL_CONDITION_LIMIT)
        inputs, condition, within = _projections(V, B, estimate, batched, limit, checked)
        outputs = V if C is None else np.asarray(C) @ V
        if D is None:
            D = np.zeros((*outputs.shape[:-1], B.shape[-1]))
        accepted = live & within
        if spread_limit is not None:
            spread = (np.array([linalg.pole_spread(p) for p in poles]) if batched
                      else linalg.pole_spread(poles))
            accepted = accepted & ~(spread > spread_limit)
        if inputs is None:
            accepted = np.zeros_like(accepted)
        return cls(poles=poles, vectors=V, outputs=outputs, inputs=inputs,
                   direct=np.asarray(D), condition=condition, accepted=accepted,
                   limit=limit, estimate=estimate)

    @property
    def batched(self) -> bool:
        """Whether the form has a leading axis of systems."""
        return self.poles.ndim == 2

    @functools.cached_property
    def residues(self) -> np.ndarray:
        """``R_k = (C v_k) (V^-1 B)_k``, flattened: shape (..., n, p * m).

        Returns
        -------
        ndarray, complex
        """
        CV, W = self.outputs, self.inputs
        R = np.swapaxes(CV, -1, -2)[..., :, :, None] * W[..., :, None, :]
        return R.reshape(*R.shape[:-2], -1)

    def transfer(self, s, rows=None) -> np.ndarray:
        """``H(s) = sum_k R_k / (s - lambda_k) + D`` on the Laplace variables ``s``.

        Parameters
        ----------
        s : array_like, shape (n_f,)
            Complex Laplace variables (``2 j pi f``).
        rows : array_like of bool or int, optional
            Batched: the systems to evaluate (default: the accepted ones).

        Returns
        -------
        ndarray, shape (n_f, p, m), or (n_rows, n_f, p, m) batched; complex
        """
        s = np.atleast_1d(np.asarray(s))
        p, m = self.outputs.shape[-2], self.inputs.shape[-1]
        if not self.batched:
            w = 1.0 / (s[:, None] - self.poles[None, :])
            return (w @ self.residues).reshape(len(s), p, m) + self.direct
        rows = self.accepted if rows is None else rows
        poles, residues = self.poles[rows], self.residues[rows]
        w = 1.0 / (s[None, :, None] - poles[:, None, :])
        return (w @ residues).reshape(-1, len(s), p, m) + self.direct[rows][:, None]


def _batched_eig(A, rows):
    """Poles and eigenvectors of a stack of ``A``, on the finite (and selected) rows
    only: one overflowing system (or the placeholder of an invalid design) would make
    ``eig`` refuse the whole stack. The others: poles 0, ``V = I``."""
    N, n = A.shape[0], A.shape[1]
    live = np.all(np.isfinite(A), axis=(1, 2))
    if rows is not None:
        live = np.asarray(rows, bool) & live
    if live.all():
        poles, V = np.linalg.eig(A)
        return poles, V, live
    poles = np.zeros((N, n), complex)
    V = np.broadcast_to(np.eye(n, dtype=complex), (N, n, n)).copy()
    if live.any():
        poles[live], V[live] = np.linalg.eig(A[live])
    return poles, V, live


def _projections(V, B, estimate, batched, limit, checked):
    """``(V^-1 B, condition of V, condition within limit)`` as ``estimate`` measures it.

    A system whose ``V`` cannot be solved with has condition inf, is not within the
    limit and (batched) NaN projections; unbatched, ``V^-1 B`` is then None.
    """
    if estimate == "1-norm estimate":
        return _estimated(V, B, batched, limit, checked)
    if estimate == "1-norm":
        Vinv = np.linalg.inv(V)
        condition = (np.abs(V).sum(axis=-2).max(axis=-1)
                     * np.abs(Vinv).sum(axis=-2).max(axis=-1))
        condition = np.where(np.isfinite(condition), condition, np.inf)
        return Vinv @ B, condition, condition <= limit
    shape = V.shape[:-2]
    if estimate is None:
        condition, within = np.full(shape, np.nan), np.ones(shape, bool)
    else:
        condition = np.linalg.cond(V)
        condition = np.where(np.isnan(condition), np.inf, condition)
        within = condition <= limit
    try:
        X = np.linalg.solve(V, B)
    except np.linalg.LinAlgError:
        if not batched:
            return None, np.inf, np.array(False)
        X = np.full(np.broadcast_shapes(V.shape[:-1], B.shape[:-2]) + B.shape[-1:],
                    np.nan, complex)  # one singular V: the others solved alone
        for k in range(len(V)):
            try:
                X[k] = np.linalg.solve(V[k], B[k] if B.ndim == 3 else B)
            except np.linalg.LinAlgError:
                condition[k], within[k] = np.inf, False
    return X, condition, within


def _estimated(V, B, batched, limit, checked):
    """The ``"1-norm estimate"`` projections
    (:func:`~hexlin.engines.linalg.lu_solve_condition`), system by system; ``checked``
    False: the rows of ``V`` and ``B`` first scaled to a largest entry of one and no
    limit (as :func:`~hexlin.engines.linalg.modal_solve` with ``checked=False``)."""
    Vs = V if batched else V[None]
    Bs = np.broadcast_to(B, (len(Vs), *B.shape[-2:])).astype(complex)
    X = np.full((*Vs.shape[:-1], B.shape[-1]), np.nan, complex)
    rcond = np.zeros(len(Vs))
    within = np.zeros(len(Vs), bool)
    for k, (v, b) in enumerate(zip(Vs, Bs)):
        if checked:
            x, rcond[k] = lu_solve_condition(v, b)
            within[k] = x is not None and rcond[k] * limit >= 1  # as modal_solve decides
            if within[k] or (x is not None and checked != "fallback"):
                X[k] = x
                continue
            if checked != "fallback":
                continue
        scale = np.abs(v).max(axis=1)
        if not np.all(scale > 0):
            continue
        x, r = lu_solve_condition(v / scale[:, None], b / scale[:, None])
        if x is not None:
            X[k], within[k] = x, True
            rcond[k] = rcond[k] if checked else r
    with np.errstate(divide="ignore"):
        condition = 1.0 / rcond
    if batched:
        return X, condition, within
    solved = np.isfinite(X[0]).all()
    return (X[0] if solved else None), condition[0], within[0]
