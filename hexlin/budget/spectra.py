"""Transmitted spectra: the base's response to the lines of a source, harmonic waterfalls.

All functions work on a :class:`hexlin.engines.model.LinearModel` (or on H arrays) and are
vectorised: a waterfall over ``n_speeds x n_lines`` evaluates H with one
``transfer_matrix`` call on the flattened frequency grid and contracts it with the line
wrenches by ``einsum``. The statistics of the spectra (CSDs, RMS, insertion loss,
envelopes, margins) are in :mod:`hexlin.budget.statistics` (re-exported here).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..conventions import OUTPUTS
from ..engines.modal import ModalForm
from ..kinematics import skew
# the spectral statistics, re-exported: ``hexlin.budget.spectra.band_rms`` etc. stay importable
from .statistics import (ROUNDOFF, _drop_roundoff, band_rms, check_band,  # noqa: F401
                         cumulative_rms, drop_roundoff, envelope, insertion_loss_db,
                         margin_db, mask_level, nearest_mode, output_csd, power_scale,
                         sweep_envelope)


def hard_mount_matrix(manipulator) -> np.ndarray:
    """The base wrench about G per unit payload wrench when the payload is hard-mounted.

    The body-frame wrench ``[F, T]`` at the CM (the space-frame origin) passes straight
    to the base: force ``R F`` and moment about G ``R T + (0 - G) x R F``, with ``R``
    the payload rotation (body to space). It is the zero-frequency limit of H.

    Parameters
    ----------
    manipulator : Manipulator
        Supplies ``payload.rotation`` and ``reference_point`` (G, space frame).

    Returns
    -------
    ndarray, shape (6, 6)
    """
    R = np.asarray(manipulator.payload.rotation, dtype=float)
    G = np.asarray(manipulator.reference_point, dtype=float)
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    out[3:, :3] = skew(-G) @ R
    return out


def transfer_on(model, frequency_hz) -> np.ndarray:
    """H on any array of frequencies (one ``transfer_matrix`` call on the unique ones).

    Frequencies <= 0 (a wheel at rest) get H = 0.

    Parameters
    ----------
    model : LinearModel or the coupled plant of :func:`hexlin.budget.core.analyse`
        Anything whose ``transfer_matrix(f).H`` maps the payload wrench to the outputs.
    frequency_hz : array_like
        Any shape.

    Returns
    -------
    ndarray, complex
        Shape ``(*frequency_hz.shape, n_out, 6)``: H at each frequency (``n_out = 6``
        base outputs on rigid ground).
    """
    f = np.asarray(frequency_hz, dtype=float)
    flat = f.ravel()
    positive = flat > 0
    n_out = len(getattr(model, "outputs", OUTPUTS))
    out = np.zeros((flat.size, n_out, 6), dtype=complex)
    if np.any(positive):
        unique, inverse = np.unique(flat[positive], return_inverse=True)
        out[positive] = model.transfer_matrix(unique).H[inverse]
    return out.reshape(*f.shape, n_out, 6)


def line_response(H, wrenches) -> np.ndarray:
    """Complex output amplitudes of lines: ``H @ w`` over any leading shape.

    Parameters
    ----------
    H : ndarray, shape (..., n_out, 6)
    wrenches : ndarray, shape (..., 6)

    Returns
    -------
    ndarray, shape (..., n_out), complex
    """
    return np.einsum("...ab,...b->...a", H, wrenches)


#: Points (speeds x lines) per block of the modal line evaluation.
_BLOCK_POINTS = 2048


#: The modal forms computed so far: ``id(model) -> (weak reference, form)``, each entry
#: dropped with its model (models are immutable; a waterfall per speed range or source
#: reuses its model's form instead of a new eigen-decomposition).
_MODAL_FORMS: dict = {}


def modal_form(model):
    """The model's :class:`~hexlin.engines.modal.ModalForm` for line evaluations.

    From the public ``state_space_matrices()`` (the matrices of ``state_space()``, without
    importing python-control): ``H(s) w = C V (s - lambda)^-1 V^-1 B w + D w``, its
    condition the LU's 1-norm estimate (``"1-norm estimate"``). Computed once per model
    (kept while the model lives).

    Parameters
    ----------
    model : LinearModel

    Returns
    -------
    tuple or None
        ``(poles, CV, VinvB, D)``, or None when the eigenvector matrix is
        ill-conditioned or the model has no state space (``state_space_matrices()`` returns
        None: a coupled frf structure); then callers evaluate H itself.
    """
    key = id(model)
    known = _MODAL_FORMS.get(key)
    if known is not None and known[0]() is model:
        return known[1]
    form = _modal_form(model)
    try:
        ref = weakref.ref(model, lambda _, key=key: _MODAL_FORMS.pop(key, None))
    except TypeError:  # not weakly referenceable: not kept
        return form
    _MODAL_FORMS[key] = (ref, form)
    return form


def _modal_form(model):
    matrices = model.state_space_matrices()
    if matrices is None:  # a coupled frf structure: no state space
        return None
    A, B, C, D = (np.asarray(x, dtype=float) for x in matrices)
    form = ModalForm.of(A, B, C, D, estimate="1-norm estimate")
    if not form.accepted:
        return None
    return form.poles, form.outputs, form.inputs, form.direct


def response_to_lines(model, frequency_hz, unit_wrenches, scale=None, modal=None,
                      progress=None, where=None):
    """``H(f) w`` for many lines without forming the 6x6 H at each frequency.

    The wrench is projected on the modes first (``V^-1 B w``, once per line), so each
    (speed, line) point costs one division per pole and a 6 x n product: this is what
    makes a waterfall over speeds x harmonics cheap.

    Parameters
    ----------
    model : LinearModel
    frequency_hz : ndarray, shape (n_s, n_l)
        Line frequencies (Hz); <= 0 gives 0 (a wheel at rest).
    unit_wrenches : ndarray, shape (n_l, 6), complex
        CM wrench of each line per unit ``scale``.
    scale : ndarray, shape (n_s,), optional
        Factor per row (``Omega^2`` for a wheel); default 1.
    modal : tuple, optional
        :func:`modal_form` of the model, if already computed.
    progress : callable, optional
        ``progress(points)`` after each block of (speed, line) points.
    where : ndarray of bool, shape (n_s, n_l), optional
        The points to evaluate (the others are 0); default all. Only the pole pairs'
        evaluation skips the others (:func:`_paired_lines`); what it saves is theirs.

    Returns
    -------
    ndarray, shape (n_s, n_l, n_out), complex
    """
    f = np.asarray(frequency_hz, dtype=float)
    w = np.asarray(unit_wrenches, dtype=complex)
    scale = np.ones(f.shape[0]) if scale is None else np.asarray(scale, dtype=float)
    modal = modal_form(model) if modal is None else modal
    if modal is None:  # no modal form (near-defective, a residual, FRFs): H itself
        if progress is None:
            H = transfer_on(model, f)
            return line_response(H, scale[:, None, None] * w[None])
        parts = []  # in blocks of speeds, to report progress
        blocks = max(1, -(-f.size // (4 * _BLOCK_POINTS)))
        for rows in np.array_split(np.arange(f.shape[0]), min(blocks, f.shape[0])):
            H = transfer_on(model, f[rows])
            parts.append(line_response(H, scale[rows, None, None] * w[None]))
            progress(len(rows) * f.shape[1])
        return np.concatenate(parts)
    poles, CV, VinvB, D = modal
    participation = w @ VinvB.T                                  # (n_l, n)
    n_s, n_l = f.shape
    direct = w @ D.T
    first, second, single = _conjugate_pairs(poles)
    if len(first):  # the oscillatory poles two at a time, in real arithmetic (a new array)
        y = _paired_lines(f, poles[first], CV[:, first] * participation[:, None, first],
                          CV[:, second] * participation[:, None, second],
                          None if single.size else progress, where)
    else:
        y = np.zeros((n_s, n_l, CV.shape[0]), dtype=complex)
        if not single.size and progress is not None:
            progress(f.size)
    if single.size:  # real (or unpaired) poles: one complex division each
        # blocks of speeds keep the temporaries in cache; within a block everything is one
        # array operation and one BLAS product (no loop over speeds or lines)
        p_single, CV_single = participation[:, single], CV[:, single]
        block = max(1, _BLOCK_POINTS // max(n_l, 1))
        for start in range(0, n_s, block):
            rows = slice(start, start + block)
            q = (2j * np.pi * f[rows])[..., None] - poles[single]   # (b, n_l, n)
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(p_single[None], q, out=q)
            part = y[rows]
            part += (q.reshape(-1, q.shape[-1]) @ CV_single.T).reshape(part.shape)
            if progress is not None:
                progress(part.shape[0] * n_l)
    y += direct[None]
    y *= scale[:, None, None]
    y[f <= 0] = 0.0
    if where is not None:
        y[~np.asarray(where, dtype=bool)] = 0.0
    return y


def _pair_reciprocals(w, modulus, sigma, g):
    """``g = [Re 1/d, Im 1/d]`` (in place) with ``d = (|p| - w)(|p| + w) - 2 j w Re p``
    for each angular frequency ``w`` (rows) and pole pair (columns)."""
    K = modulus.shape[0]
    for s in range(w.shape[0]):
        for k in range(K):
            re = (modulus[k] - w[s]) * (modulus[k] + w[s])
            im = (-2.0 * w[s]) * sigma[k]
            size = re * re + im * im
            g[s, k] = re / size
            g[s, K + k] = -im / size


def _pair_reciprocals_numpy(w, modulus, sigma, g):
    """:func:`_pair_reciprocals` by array operations (the same operations in the same
    order: the same bits)."""
    K = modulus.shape[0]
    re = (modulus[None, :] - w[:, None]) * (modulus[None, :] + w[:, None])
    im = (-2.0 * w)[:, None] * sigma[None, :]
    size = re * re + im * im
    np.divide(re, size, out=g[:, :K])
    np.divide(-im, size, out=g[:, K:])


#: Pair reciprocals (frequencies times pole pairs) a process computes by array operations
#: before it takes the compiled kernel: importing numba and loading the kernel from its
#: cache costs about 0.9 s, which one budget's few million reciprocals never pay back
#: (the command line), a design study's thousands of budgets do.
COMPILED_PAIRS_WORK = 50_000_000
_KERNEL: list = []
_PAIRS_DONE = [0]


def _reciprocal_kernel(work: int = 0):
    """:func:`_pair_reciprocals` by array operations, and compiled by numba (one fused pass
    instead of eight array passes: the same bits) when available once this process has
    computed :data:`COMPILED_PAIRS_WORK` of them; ``work``: this call's."""
    _PAIRS_DONE[0] += work
    if _KERNEL:
        return _KERNEL[0]
    if _PAIRS_DONE[0] < COMPILED_PAIRS_WORK:
        return _pair_reciprocals_numpy
    from ..symbolic.codegen import numba_available

    kernel = _pair_reciprocals_numpy
    if numba_available():
        import numba

        kernel = numba.njit(cache=True, error_model="numpy")(_pair_reciprocals)
    _KERNEL.append(kernel)
    return kernel


def _conjugate_pairs(poles):
    """Indices ``(first, second, single)``: ``poles[second] == conj(poles[first])`` exactly
    with ``Im poles[first] > 0``, and the poles left over (real or unpaired)."""
    poles = np.asarray(poles)
    up = np.flatnonzero(poles.imag > 0)
    down = np.flatnonzero(poles.imag < 0)
    key = {complex(p): i for i, p in zip(down, poles[down])}
    first, second = [], []
    for i in up:
        j = key.pop(complex(np.conj(poles[i])), None)
        if j is not None:
            first.append(i)
            second.append(j)
    paired = np.zeros(len(poles), dtype=bool)
    paired[first] = paired[second] = True
    return (np.array(first, dtype=int), np.array(second, dtype=int),
            np.flatnonzero(~paired))


def _paired_lines(f, poles, R1, R2, progress=None, where=None):
    """``sum_k R1_k / (s - p_k) + R2_k / (s - conj p_k)`` at ``s = 2 pi j f`` per line.

    One pair over its common denominator: ``(s (R1 + R2) - (R1 conj p + R2 p)) / d`` with
    ``d = (s - p)(s - conj p) = (|p| - w)(|p| + w) - 2 j w Re p`` (no cancellation at a
    resonance), so each (speed, line) point costs one real reciprocal per pair and one
    real BLAS product: half the poles and no complex division.

    Parameters
    ----------
    f : ndarray, shape (n_s, n_l)
    poles : ndarray, shape (K,)
        One pole of each pair (Im > 0).
    R1, R2 : ndarray, shape (n_l, n_out, K)
        Residues of each line at ``poles`` and at their conjugates.
    progress : callable, optional
    where : ndarray of bool, shape (n_s, n_l), optional
        The points to evaluate; the others are left 0.

    Returns
    -------
    ndarray, shape (n_s, n_l, n_out), complex
    """
    n_s, n_l = f.shape
    n_out, K = R1.shape[1], len(poles)
    A = R1 + R2                                                  # (n_l, n_out, K)
    B = R1 * np.conj(poles) + R2 * poles
    # [Re P, Im P] = [Re g, Im g] @ [[Re M, Im M], [-Im M, Re M]] for P = g M, M = A or B
    blocks = np.empty((n_l, 2 * K, 4 * n_out))
    for col, M in ((0, A), (2 * n_out, B)):
        Mt = np.swapaxes(M, 1, 2)                                # (n_l, K, n_out)
        blocks[:, :K, col:col + n_out] = Mt.real
        blocks[:, :K, col + n_out:col + 2 * n_out] = Mt.imag
        blocks[:, K:, col:col + n_out] = -Mt.imag
        blocks[:, K:, col + n_out:col + 2 * n_out] = Mt.real
    modulus, sigma = np.abs(poles), poles.real
    reciprocals = _reciprocal_kernel(n_s * n_l * K)
    y = np.zeros((n_s, n_l, n_out), dtype=complex)
    buffer = np.empty((n_s, 2 * K))
    for i in range(n_l):
        rows = slice(None) if where is None else np.flatnonzero(where[:, i])
        w = 2 * np.pi * f[rows, i]
        g = buffer[:len(w)]
        with np.errstate(divide="ignore", invalid="ignore"):
            reciprocals(w, modulus, sigma, g)
        out = g @ blocks[i]                                      # (n, 4 n_out)
        P_re, P_im = out[:, :n_out], out[:, n_out:2 * n_out]
        Q_re, Q_im = out[:, 2 * n_out:3 * n_out], out[:, 3 * n_out:]
        # s P - Q, s = j w
        y[rows, i] = (-w[:, None] * P_im - Q_re) + 1j * (w[:, None] * P_re - Q_im)
        if progress is not None:
            progress(n_s)
    return y


def waterfall(model, source, speeds_rpm=None, progress=None, band_hz=None):
    """Transmitted amplitudes of a wheel's lines over its speeds (vectorised).

    Parameters
    ----------
    model : LinearModel
    source : WheelSource
    speeds_rpm : array_like, optional
        Default: the source's sweep.
    progress : callable, optional
        ``progress(points)`` as blocks of (speed, line) points are done.
    band_hz : (float, float), optional
        Evaluate only the lines in this band (the amplitudes of the others are 0); default
        all.

    Returns
    -------
    frequency_hz : ndarray, shape (n_speeds, n_lines)
    amplitude : ndarray, shape (n_speeds, n_lines, n_out)
        ``|H(f) w|`` per output: base force (N) and moment about G (N m), then, on a
        structure, its accelerations.
    hard : ndarray, shape (n_speeds, n_lines, 6)
        The same source hard-mounted (:func:`hard_mount_matrix`).
    """
    f = source.line_frequencies_hz(speeds_rpm)
    speeds = source.speeds_rpm if speeds_rpm is None else np.asarray(speeds_rpm, dtype=float)
    omega2 = (speeds * (2.0 * np.pi / 60.0)) ** 2
    unit = np.array([line.wrench for line in source.lines])
    where = None if band_hz is None else (f >= band_hz[0]) & (f <= band_hz[1])
    amp = _drop_roundoff(np.abs(response_to_lines(model, f, unit, omega2, progress=progress,
                                                  where=where)),
                         ROUNDOFF, getattr(model, "output_groups", None))
    hard_unit = np.abs(unit @ hard_mount_matrix(model.manipulator).T)
    return f, amp, _scaled_roundoff(omega2, hard_unit)


def _scaled_roundoff(scale, unit):
    """``drop_roundoff(scale[:, None, None] * unit[None])`` without the pass over speeds.

    The outputs dropped are those of ``drop_roundoff(unit)`` when no output lies within
    1e-12 (relative) of its line's threshold, far above the rounding of the products;
    otherwise (or with a non-finite value) the full pass decides.
    """
    threshold = ROUNDOFF * unit.max(axis=-1, keepdims=True)
    if (np.isfinite(scale).all() and np.isfinite(unit).all()
            and not (np.abs(unit - threshold) <= 1e-12 * threshold).any()):
        return scale[:, None, None] * (unit * (unit > threshold))[None]
    return drop_roundoff(scale[:, None, None] * unit[None])


__all__ = ["OUTPUTS", "hard_mount_matrix", "line_response", "transfer_on", "waterfall"]
