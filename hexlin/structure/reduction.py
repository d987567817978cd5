"""The sparse numerics of a finite-element structure's reduction
(:func:`hexlin.structure.reduce`): its lowest modes by shift-invert Lanczos
(``scipy.sparse.linalg.eigsh``), in slices between shifts placed by inertia counts.

The structure's ``M``, ``K`` (dense or ``scipy.sparse``, tens of thousands of DOFs) are
factorised as ``K - sigma M = L D L^T`` (SuperLU in symmetric mode, diagonal pivots): by
Sylvester's law of inertia the negative pivots count the modes below ``sigma``, so a
band's modes are counted before they are computed (and a negative pivot at a negative
shift proves ``K`` indefinite), and the same factorisation is the shift-invert operator
of a Lanczos iteration, which gives the modes nearest ``sigma`` mass-normalised.

Many modes are computed in slices: the lowest few about a shift below them, then the
spectrum above is cut at boundaries ``b_j`` placed from the modes' growth (a power law
through the counts) and refined until each slice ``(b_{j-1}, b_j]`` holds at most
:data:`SLICE_MODES` (times 1.5) modes by the exact count of its two factorisations. Each
slice is then one Lanczos run about its middle, independent of the others (in parallel
processes for a large structure: the ARPACK loop holds the GIL), and must find exactly its
counted modes: none missed, none twice.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import ModelError, shown
from ..validation import number
from .convergence import MODE_MARGIN

#: Modes a Lanczos run computes (about): more are found in slices between counted shifts
#: (a run's cost grows with the square of its basis; slices of 100 cost the least per
#: mode on the 20,000-DOF benchmark panel, and give the processes work to share).
SLICE_MODES = 100
#: Lanczos basis per wanted mode (ARPACK's ``ncv / k``; 1.5 cost less than 2 or 1.25).
BASIS_FACTOR = 1.5
#: Shift of the lowest-mode iteration, as a fraction of the mean ``K_ii / M_ii`` below
#: zero: a free structure's singular K needs a shift, and a negative one keeps every
#: mode above it (the lowest come first).
SHIFT_FRACTION = 1e-6
#: Size (DOFs x modes) from which the slices run in parallel processes (below it a
#: process's start and the matrices' transfer cost more than they save).
PARALLEL_WORK = 1_000_000


def _sparse(a):
    import scipy.sparse

    return scipy.sparse.csc_array(a)


def factor(A, field: str = "structure.K"):
    """``A = P^T L D L^T P`` of a sparse symmetric matrix with its inertia.

    Parameters
    ----------
    A : sparse or ndarray, shape (n, n)
        Symmetric.
    field : str
        Named in the message of a singular matrix.

    Returns
    -------
    tuple
        ``(lu, negative)``: the ``scipy.sparse.linalg.SuperLU`` factorisation and the
        number of negative eigenvalues of ``A`` (its negative pivots; None where SuperLU
        left the diagonal to pivot, so that the pivots are not ``D``).
    """
    import scipy.sparse.linalg

    try:
        lu = scipy.sparse.linalg.splu(_sparse(A), permc_spec="MMD_AT_PLUS_A",
                                      diag_pivot_thresh=0.0,
                                      options={"SymmetricMode": True})
    except RuntimeError:
        raise ModelError(f"{field}: the shifted matrix is singular (a factorisation met a zero "
                         "pivot)") from None
    symmetric = bool(np.all(lu.perm_r == lu.perm_c))
    return lu, int(np.sum(lu.U.diagonal() < 0)) if symmetric else None


def lowest_modes(M, K, n_modes=None, band_top_hz=None, margin: float = MODE_MARGIN,
                 workers=None):
    """The lowest modes of ``K phi = omega^2 M phi``, mass-normalised, by shift-invert
    Lanczos.

    Parameters
    ----------
    M, K : sparse or ndarray, shape (n, n)
        Mass (positive definite) and stiffness (positive semi-definite), symmetric.
    n_modes : int, optional
        How many.
    band_top_hz : float, optional
        Instead: the modes a band needs, the lowest up to the first at or above
        ``margin`` times its top (as :func:`hexlin.structure.convergence.modes_for_band`),
        counted by the inertia of ``K - (2 pi margin f)^2 M``.
    margin : float
        See ``band_top_hz``.
    workers : int, optional
        Processes that compute the slices (more than :data:`SLICE_MODES` modes); default
        the CPUs available from :data:`PARALLEL_WORK` DOFs x modes on, else this process.

    Returns
    -------
    tuple
        ``(omega2, phi)``: eigenvalues (rad^2/s^2, ascending) and mass-normalised shapes
        (n x n_modes).
    """
    import scipy.sparse.linalg

    M, K = _sparse(M), _sparse(K)
    n = M.shape[0]
    if (n_modes is None) == (band_top_hz is None):
        raise ModelError("reduce: give n_modes or band_top_hz (one of them)")
    if band_top_hz is not None:
        top = number(band_top_hz, "reduce.band_top_hz", strict=True) * margin
        _, below = factor(K - (2 * np.pi * top) ** 2 * M)
        if below is None:
            raise ModelError("reduce.band_top_hz: the modes below the band's top could not "
                             "be counted (the factorisation pivoted off the diagonal); give "
                             "n_modes")
        n_modes = below + 1
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ModelError(f"reduce.n_modes: must be a whole number >= 1, got {shown(n_modes)}")
    n_modes = int(min(n_modes, n))
    if n_modes >= n - 1 or n <= 200:  # small: every mode, dense
        import scipy.linalg

        w2, phi = scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=[0, n_modes - 1])
        return w2, phi
    d = K.diagonal() / M.diagonal()
    sigma = -SHIFT_FRACTION * max(float(np.mean(np.abs(d))), 1e-300)
    lu, negative = factor(K - sigma * M)
    if negative:
        raise ModelError(f"structure.K: must be positive semi-definite; {negative} "
                         f"eigenvalue(s) of (K, M) below {sigma:.3g} (rad/s)^2")
    if n_modes <= SLICE_MODES:
        values, vectors = _nearest(K, M, sigma, lu, n_modes)
        order = np.argsort(values)
        return values[order], vectors[:, order]
    # the lowest modes (a quarter slice: the run the others wait for) and one more: their
    # boundary goes between the two highest
    values, vectors = _nearest(K, M, sigma, lu, max(SLICE_MODES // 4, 10) + 1)
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    first = (values[-2] + values[-1]) / 2
    values, vectors = values[:-1], vectors[:, :-1]
    if workers is None:
        workers = (os.cpu_count() or 1) if n * n_modes >= PARALLEL_WORK else 1
    with _Pool(workers) as pool:
        bounds, counts = _boundaries(K, M, sigma, values, first, n_modes, pool)
        if counts[0] != len(values):
            raise _missed(sigma, first, len(values), counts[0])
        slices = pool.map(_slice, [(K, M, bounds[j], bounds[j + 1],
                                    counts[j + 1] - counts[j]) for j in range(len(bounds) - 1)])
    for (lo, hi), (mu, phi, count) in zip(zip(bounds, bounds[1:]), slices):
        if len(mu) != count:
            raise _missed(lo, hi, len(mu), count)
    values = np.concatenate([values] + [mu for mu, _, _ in slices])
    vectors = np.hstack([vectors] + [phi for _, phi, _ in slices])
    order = np.argsort(values)[:n_modes]
    return values[order], vectors[:, order]


def _hz(lam) -> float:
    return float(np.sqrt(max(lam, 0.0)) / (2 * np.pi))


def _missed(lo, hi, found, counted) -> ModelError:
    """The refusal of a slice whose Lanczos run did not find its counted modes."""
    return ModelError(f"reduce: the spectrum slice {_hz(lo):.6g}-{_hz(hi):.6g} Hz found "
                      f"{found} modes, the inertia counts {counted}; give fewer modes or "
                      "report the structure")


class _Pool:
    """``map`` over worker processes (``workers > 1``) or in this process."""

    def __init__(self, workers: int):
        self.workers, self.executor = int(workers), None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.executor is not None:
            self.executor.shutdown()

    def map(self, fn, tasks: list) -> list:
        if self.workers <= 1 or len(tasks) <= 1:
            return [fn(*task) for task in tasks]
        if self.executor is None:
            import concurrent.futures

            self.executor = concurrent.futures.ProcessPoolExecutor(self.workers)
        return list(self.executor.map(fn, *zip(*tasks)))


def _count(K, M, lam) -> tuple:
    """``(shift, modes below it)`` by the inertia of ``K - shift M``, the shift moved up
    by a millionth where the factorisation pivoted off its diagonal (no count)."""
    for _ in range(4):
        _, below = factor(K - lam * M)
        if below is not None:
            return lam, below
        lam = lam + 1e-6 * max(abs(lam), 1e-300)
    raise ModelError(f"reduce: the modes below {_hz(lam):.6g} Hz could not be counted (every "
                     "factorisation pivoted off its diagonal); give fewer modes")


def _boundaries(K, M, sigma, values, first, n_modes, pool) -> tuple:
    """Slice boundaries above the lowest slice (which ends at ``first``) and the count of
    modes below each: every slice holds 1 to 1.5 :data:`SLICE_MODES` modes, the last
    boundary has ``n_modes`` or more below it.

    A boundary is placed where the modes' count ``N(lambda - sigma) = a (lambda -
    sigma)^p`` reaches its target, ``a`` and ``p`` through the two nearest counted points
    (the lowest slice's modes at first); the proposals of a round are counted together.
    """
    half = len(values) // 2
    points = [(values[half - 1], half)]  # the lowest slice's modes: the first fit
    bounds, counts = [], []
    proposals = [first]
    for _ in range(30):
        for lam, below in pool.map(_count, [(K, M, lam) for lam in proposals]):
            at = np.searchsorted(bounds, lam)
            bounds.insert(at, lam)
            counts.insert(at, below)
        proposals = []
        if counts[-1] < n_modes:
            targets = [min(counts[-1] + SLICE_MODES * i, n_modes + SLICE_MODES // 10)
                       for i in range(1, -(-(n_modes - counts[-1]) // SLICE_MODES) + 1)]
            low = (bounds[-2], counts[-2]) if len(bounds) > 1 else points[0]
            proposals += _power_law(low, (bounds[-1], counts[-1]), sigma, targets)
        for j in range(len(bounds) - 1):
            inside = counts[j + 1] - counts[j]
            if inside > 1.5 * SLICE_MODES and counts[j] < n_modes:
                pieces = -(-inside // SLICE_MODES)
                targets = [counts[j] + inside * i / pieces for i in range(1, pieces)]
                proposals += _power_law((bounds[j], counts[j]), (bounds[j + 1], counts[j + 1]),
                                        sigma, targets)
        if not proposals:
            break
    else:
        raise ModelError("reduce: the spectrum slices did not close (no boundaries met the "
                         f"counts above {_hz(bounds[-1]):.6g} Hz); give fewer modes")
    last = int(np.searchsorted(counts, n_modes)) + 1  # the first boundary with n_modes below
    keep = [0] + [j for j in range(1, last) if counts[j] > counts[j - 1]]
    return [bounds[j] for j in keep], [counts[j] for j in keep]


def _power_law(low, high, sigma, targets) -> list:
    """The shifts where ``N = a (lambda - sigma)^p`` through ``low`` and ``high``
    (``(lambda, N)`` pairs) reaches each target count."""
    (x0, n0), (x1, n1) = (low[0] - sigma, max(low[1], 1)), (high[0] - sigma, high[1])
    p = np.log(max(n1, n0 + 1) / n0) / np.log(x1 / x0) if x1 > x0 > 0 else 1.0
    p = float(np.clip(p, 0.25, 4.0))
    return [sigma + x1 * (t / max(n1, 1)) ** (1 / p) for t in targets]


def _slice(K, M, lo, hi, count) -> tuple:
    """The modes in ``(lo, hi]`` (``count`` of them by the inertia): one Lanczos run
    about the middle for the ``count`` nearest and a few more, rerun with twice the modes
    while it found fewer. Returns ``(omega2, phi, count)``."""
    n = K.shape[0]
    middle = (lo + hi) / 2
    lu, _ = factor(K - middle * M)
    k = count + max(3, count // 25)  # the middle balances them: the nearest are the slice's
    for _ in range(3):
        k = min(k, n - 1)
        mu, phi = _nearest(K, M, middle, lu, k)
        inside = (mu > lo) & (mu <= hi)
        if np.sum(inside) >= count or k == n - 1:
            break
        k *= 2
    return mu[inside], phi[:, inside], count


def _nearest(K, M, sigma, lu, k):
    """The ``k`` eigenpairs nearest ``sigma`` by shift-invert Lanczos on ``lu``."""
    import scipy.sparse.linalg

    n = K.shape[0]
    operator = scipy.sparse.linalg.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    mu, phi = scipy.sparse.linalg.eigsh(K, k, M, sigma=sigma, which="LM", OPinv=operator,
                                        ncv=min(n, max(int(BASIS_FACTOR * k) + 1, 20)))
    return mu, phi


__all__ = ["factor", "lowest_modes"]
