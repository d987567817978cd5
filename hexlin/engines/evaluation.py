"""Evaluation of H(s) on a linear model: the exact partial fractions (the modal form
of :mod:`hexlin.engines.modal`, with the polynomial part from the expansion at
infinity), the QZ pencil and the dense solve when that form is refused, and the
crossover between the relative and absolute forms of base-motion columns.

:class:`Evaluation` is a base class of :class:`hexlin.engines.model.LinearModel`; its
methods run on the model's working coordinates (``_working``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

from ..errors import ModelError
from .linalg import DENSE_SOLVE_LIMIT, MODAL_SPREAD_LIMIT, _merged_groups, first_order
from .modal import ModalForm


class Evaluation:
    """The evaluation fallbacks of :class:`hexlin.engines.model.LinearModel`: the modal
    form (cached), the QZ pencil (cached) and the dense solve."""

    @functools.cached_property
    def _modal(self):
        """Eigen-decomposition of the first-order system, or None if ill-conditioned.

        ``(poles, phi, psi)``: ``(s^2 M + s C + K)^-1 = phi (s - poles)^-1 psi``.
        """
        w = self._working
        n = w.n
        try:
            A = first_order(w.M, w.C, w.K, w.B, w.Wq, w.Wv, w.Wa)[0]
            B = np.vstack([np.zeros((n, n)), np.linalg.inv(w.M)])
            form = ModalForm.of(A, B, estimate="2-norm", spread_limit=MODAL_SPREAD_LIMIT)
        except np.linalg.LinAlgError:
            return None
        if not form.accepted:
            return None
        return form.poles, form.vectors[:n], form.inputs

    @functools.cached_property
    def _laurent(self):
        """``G2, G3, G4`` of ``(s^2 M + s C + K)^-1 = G2 / s^2 + G3 / s^3 + G4 / s^4 + ...``."""
        w = self._working
        Minv = np.linalg.inv(w.M)
        A1, A0 = Minv @ w.C, Minv @ w.K
        return Minv, -A1 @ Minv, (A1 @ A1 - A0) @ Minv

    def _evaluate(self, s, inputs, outputs, method="auto"):
        """``Y(s)``, shape (n_f, n_out, n_in), in the model's working coordinates.

        Base-motion columns have two exact forms: relative to the rigid motion with the
        base (accurate below the modes, where the payload follows the base) and absolute
        (accurate above them, where it stays still); each frequency takes the better one,
        switching at the geometric mean of the slowest and fastest poles.
        """
        w = self._working
        modal = self._modal if method != "solve" else None
        form, shared = w._route(inputs, outputs, modal)
        if form is not None:
            return w._evaluate_form(s, inputs, outputs, form, modal)
        low = np.abs(s) < self._crossover
        k = int(np.count_nonzero(low))
        if k == len(s) or k == 0:
            return w._evaluate_form(s, inputs, outputs, k > 0, modal)
        Y = np.empty((len(s), len(outputs), len(inputs)), complex)
        if not low[:k].all():
            for index, relative in ((low, True), (~low, False)):
                Y[index] = w._evaluate_form(s[index], inputs, outputs, relative, modal)
        elif shared is None:  # ascending grid: each form written into its rows, no copies
            w._evaluate_form(s[:k], inputs, outputs, True, modal, out=Y[:k])
            w._evaluate_form(s[k:], inputs, outputs, False, modal, out=Y[k:])
        else:  # one basis for the grid, one product per form on its rows (and columns)
            shift, powers, relative, absolute = shared
            basis = _basis(s, modal[0], shift, powers)
            flat = Y.reshape(len(s), -1)
            np.matmul(basis[:k, :len(relative)], relative, out=flat[:k])
            np.matmul(basis[k:, :len(absolute)], absolute, out=flat[k:])
        return Y

    def _route(self, inputs, outputs, modal):
        """``(form, shared)``: how :meth:`_evaluate` takes a plant, cached per plant.

        ``form`` True or False: the relative or the absolute form at every frequency (no
        base-motion columns, dampers that load under rigid motion, or no modal form);
        None: each frequency the better one, and ``shared`` the one basis of both forms
        (:func:`_shared_group`) or None.
        """
        cache = self.__dict__.setdefault("_route_cache", {})
        key = (tuple(inputs), tuple(outputs), modal is not None)
        route = cache.get(key)
        if route is None:
            base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
            if not base:
                route = (True, None)
            elif not self._rigid[1]:
                route = (False, None)
            elif modal is None:
                route = (True, None)
            else:
                route = (None, _shared_group(self._prepared(inputs, outputs, True, modal)[0],
                                             self._prepared(inputs, outputs, False, modal)[0],
                                             len(inputs)))
            cache[key] = route
        return route

    def _modal_bound(self, inputs, outputs, method, f) -> float:
        """An upper bound on ``|Y|`` over the grid ``f`` (Hz) where ``Y`` comes from the
        modal form (inf elsewhere): on ``s = 2 j pi f``, ``|1 / (s - lambda)| <=
        1 / |Re lambda|`` and ``|s^p|`` is largest at an end of the grid, so each entry
        is at most the sum over basis terms of these times the largest coefficient."""
        w = self._working
        if method == "solve" or w._modal is None:
            return math.inf
        cache = w.__dict__.setdefault("_bound_cache", {})
        key = (tuple(inputs), tuple(outputs))
        terms = cache.get(key)
        if terms is None:  # per group: the sum over poles of max |coefficient| / |Re
            poles = w._modal[0]  # lambda| and (power, max |coefficient|) per power of s
            damping = np.abs(poles.real)
            base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
            terms = []
            for relative in ((True, False) if base else (True,)):
                for _, shift, powers, coefs in w._prepared(inputs, outputs, relative,
                                                           w._modal)[0]:
                    size = np.abs(coefs).max(axis=1) if coefs.size else np.zeros(len(coefs))
                    fractions = (float(np.sum(size[:len(poles)] / damping))
                                 if np.all(damping > 0) and not shift else math.inf)
                    terms.append((fractions, list(zip(powers, size[len(poles):].tolist()))))
            cache[key] = terms
        s_low, s_high = 2 * math.pi * float(f.min()), 2 * math.pi * float(f.max())
        bound = 0.0
        for fractions, powers in terms:
            for power, size in powers:
                fractions += size * max(s_low ** power, s_high ** power)
            bound = max(bound, fractions)
        return bound

    @functools.cached_property
    def _crossover(self) -> float:
        """|s| where base-motion columns switch from the relative to the absolute form."""
        size = np.abs(self._modal[0])
        size = size[size > 0]
        return math.sqrt(size.min() * size.max())

    def _prepared(self, inputs, outputs, relative, modal):
        """Coefficients of ``Y(s)`` in a basis of functions of s, cached per plant.

        Returns ``(groups, solve_parts)``: per group of input columns sharing a power of
        s, ``(columns, q, powers, coefficients)`` with
        ``Y[:, :, columns] = [s^q / (s - poles), s^(p + q) for p in powers] @ coefficients``.
        """
        cache = self.__dict__.setdefault("_prepared_cache", {})
        key = (tuple(inputs), tuple(outputs), relative, modal is not None)
        if key in cache:
            return cache[key]
        rows = self._output_rows(outputs, inputs)
        Wq, Wv, Wa = rows[:3]
        F0, F1, F2, kinds, index = self._input_columns(inputs, relative)
        D = self._direct(rows, kinds, index, relative)
        base = np.array([k in ("base_motion", "base_acceleration") for k in kinds], bool)
        p, m = len(outputs), len(inputs)
        terms = {}  # power of s -> (p, m) coefficient
        for k in range(3):  # direct terms
            powers = np.where(base, k - 2, k) if relative else np.full(m, k)
            for power in set(powers.tolist()):
                block = np.where(powers == power, D[k], 0.0)
                terms[power] = terms.get(power, 0.0) + block
        residues = None
        if modal is not None:
            poles, phi, psi = modal
            Wphi = Wq @ phi + (Wv @ phi) * poles + (Wa @ phi) * poles ** 2
            psiF = psi @ F0 + poles[:, None] * (psi @ F1) + poles[:, None] ** 2 * (psi @ F2)
            residues = Wphi.T[:, :, None] * psiF[:, None, :]
            G2, G3, G4 = self._laurent
            P = [Wa @ (G2 @ F0 + G3 @ F1 + G4 @ F2) + Wv @ (G2 @ F1 + G3 @ F2) + Wq @ G2 @ F2,
                 Wa @ (G2 @ F1 + G3 @ F2) + Wv @ G2 @ F2, Wa @ G2 @ F2]
            for power, block in enumerate(P):
                terms[power] = terms.get(power, 0.0) + block
        q = np.zeros(m, int)
        for j, kind in enumerate(kinds):
            if kind == "base_motion" and relative:
                q[j] = 2
            elif kind == "base_acceleration" and not relative:
                q[j] = -2
        groups = []
        for qq in sorted(set(q.tolist())):
            cols = np.flatnonzero(q == qq)
            local = {}
            res = None if residues is None else residues[:, :, cols]
            shift = qq
            if qq == 2 and res is not None:
                # s^2 / (s - l) = s + l + l^2 / (s - l): no extra pass over the grid
                local[1] = res.sum(0)
                local[0] = (poles[:, None, None] * res).sum(0)
                res = poles[:, None, None] ** 2 * res
                shift = 0
            for power, block in terms.items():
                block = np.broadcast_to(np.asarray(block), (p, m))[:, cols]
                local[power + qq] = local.get(power + qq, 0.0) + block
            live = [power for power, block in sorted(local.items()) if np.any(block != 0)]
            coefs = [np.asarray(local[power]).reshape(1, -1) for power in live]
            if res is not None:
                coefs.insert(0, res.reshape(len(res), -1))
            groups.append((cols, shift, [power - shift for power in live],
                           np.vstack(coefs) if coefs else np.zeros((0, p * len(cols)))))
        groups = _merged_groups(groups, 0 if residues is None else len(poles), p)
        result = (groups, (rows, F0, F1, F2, D, q, terms))
        cache[key] = result
        return result

    @functools.cached_property
    def _pencil(self):
        """Generalised Schur (QZ) form of the first-order pencil, done once.

        With ``x = [q, q']``, ``(s E - A) x = [0; R]`` for ``E = diag(I, M)`` and
        ``A = [[0, I], [-K, -C]]`` (no ``M^-1``: the pencil keeps the conditioning of
        M, C and K); ``E = Q BB Z^H``, ``A = Q AA Z^H`` with BB, AA upper triangular.
        """
        n = self.n
        E = scipy.linalg.block_diag(np.eye(n), self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-self.K, -self.C]])
        AA, BB, Q, Z = scipy.linalg.qz(A, E, output="complex")
        return AA, BB, Q.conj().T[:, n:], Z[:n]

    def _pencil_solve(self, s, R):
        """``(s^2 M + s C + K)^-1 R(s)`` for every ``s``: one triangular solve per
        frequency on the cached QZ form, O(n^2) each (the fallback when the modal form
        is ill-conditioned)."""
        AA, BB, Qb, Zq = self._pencil
        rhs = Qb @ R
        Y = np.empty(rhs.shape, complex)
        for k, sk in enumerate(s):
            shifted = sk * BB - AA
            if not np.all(np.diag(shifted)):
                raise ModelError("frequency_hz: the dynamic stiffness s^2 M + s C + K is "
                                 f"singular at {abs(sk) / (2 * math.pi):g} Hz (a pole)")
            Y[k] = scipy.linalg.solve_triangular(shifted, rhs[k], check_finite=False)
        return Zq @ Y

    def _evaluate_form(self, s, inputs, outputs, relative, modal, out=None, damping=None):
        """``Y(s)`` in one form; the modal form writes into ``out`` (C-contiguous,
        shape (n_f, n_out, n_in)) when given; ``damping`` (n_s, n, n), with ``modal``
        None: the damping matrix of each point (a rotor at each point's speed) in place
        of ``C``."""
        groups, (rows, F0, F1, F2, D, q, terms) = self._prepared(inputs, outputs, relative,
                                                                   modal)
        p, m = len(outputs), len(inputs)
        ss = s[:, None, None]
        if modal is None:
            Wq, Wv, Wa = rows[:3]
            R = F0 + ss * F1 + ss ** 2 * F2
            if self.n > DENSE_SOLVE_LIMIT and damping is None:
                X = self._pencil_solve(s, R)
            else:
                C = self.C if damping is None else damping
                try:
                    X = np.linalg.solve(ss ** 2 * self.M + ss * C + self.K, R)
                except np.linalg.LinAlgError:
                    raise ModelError("frequency_hz: the dynamic stiffness s^2 M + s C + K is "
                                     "singular at one of the frequencies") from None
            Y = (Wq + ss * Wv + ss ** 2 * Wa) @ X
            for power, block in terms.items():
                Y = Y + ss ** power * block
            return Y * ss ** q
        Y = np.empty((len(s), p, m), complex) if out is None else out
        for cols, qq, powers, coefs in groups:
            basis = _basis(s, modal[0], qq, powers)
            if len(cols) == m and Y.flags.c_contiguous:  # one product, written in place
                np.matmul(basis, coefs, out=Y.reshape(len(s), p * m))
            else:
                Y[:, :, cols] = (basis @ coefs).reshape(len(s), p, len(cols))
        return Y


def _basis(s, poles, shift, powers):
    """The modal basis ``[s^shift / (s - poles), s^(power + shift) for power in powers]``
    at every ``s``, shape (n_s, n_poles + n_powers), complex (the rows of
    :meth:`Evaluation._prepared`'s coefficients)."""
    n = len(poles)
    basis = np.empty((len(s), n + len(powers)), complex)
    fractions = basis[:, :n]
    np.subtract(s[:, None], poles[None, :], out=fractions)
    np.divide(1.0, fractions, out=fractions)
    if shift:
        fractions *= s[:, None] ** shift
    for k, power in enumerate(powers):
        basis[:, n + k] = s ** (power + shift)
    return basis


def _shared_group(relative, absolute, m):
    """``(shift, powers, relative coefficients, absolute coefficients)`` when both forms
    of a plant are one group over all ``m`` columns on one basis: the same shift, and
    one form's powers the first of the other's (``powers``, the longer list). The basis
    then serves the whole grid, each form's product its rows and its leading columns;
    else None."""
    if len(relative) != 1 or len(absolute) != 1:
        return None
    (cols_r, shift_r, powers_r, coefs_r), (cols_a, shift_a, powers_a, coefs_a) = (
        relative[0], absolute[0])
    powers = max(powers_r, powers_a, key=len)
    if (len(cols_r) != m or len(cols_a) != m or shift_r != shift_a
            or powers[:len(powers_r)] != powers_r or powers[:len(powers_a)] != powers_a):
        return None
    return shift_r, powers, coefs_r, coefs_a
