"""Transmitted spectra: harmonic waterfalls, broadband ASD/CSD, RMS, insertion loss, margins.

All functions work on a :class:`hexlin.engines.model.LinearModel` (or on H arrays) and are
vectorised: a waterfall over ``n_speeds x n_lines`` evaluates H with one
``transfer_matrix`` call on the flattened frequency grid and contracts it with the line
wrenches by ``einsum``.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from scipy.integrate import cumulative_trapezoid

from ..errors import ModelError, shown
from ..conventions import OUTPUTS, magnitude_db

from ..engines.modal import ModalForm
from ..kinematics import skew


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
    y = np.empty((n_s, n_l, CV.shape[0]), dtype=complex)
    if len(first):  # the oscillatory poles two at a time, in real arithmetic
        y[...] = _paired_lines(f, poles[first], CV[:, first] * participation[:, None, first],
                               CV[:, second] * participation[:, None, second],
                               None if single.size else progress, where)
    else:
        y[...] = 0.0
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


_KERNEL: list = []


def _reciprocal_kernel():
    """:func:`_pair_reciprocals` compiled by numba when available (one fused pass instead
    of eight array passes), else its array form."""
    if not _KERNEL:
        from ..symbolic.codegen import numba_available

        kernel = _pair_reciprocals_numpy
        if numba_available():
            import numba

            kernel = numba.njit(cache=True, error_model="numpy")(_pair_reciprocals)
        _KERNEL.append(kernel)
    return _KERNEL[0]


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
    reciprocals = _reciprocal_kernel()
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


#: Relative level below which an output counts as round-off (zero).
ROUNDOFF = 1e-10


def drop_roundoff(amplitude, rtol: float = ROUNDOFF, groups=None) -> np.ndarray:
    """Zero the outputs below ``rtol`` times the largest output of the same line.

    A symmetric model transmits exactly nothing to some outputs (e.g. Fz from a radial
    wheel force on the axis); H evaluated in floating point gives ~1e-16 there instead.

    Parameters
    ----------
    amplitude : ndarray, shape (..., n_out)
    rtol : float
    groups : sequence of int, optional
        Sizes of consecutive output groups compared separately (outputs of different
        units: the base wrench and a structure's accelerations); default one group.

    Returns
    -------
    ndarray
    """
    return _drop_roundoff(np.array(amplitude, dtype=float), rtol, groups)


def _drop_roundoff(a, rtol, groups):
    """:func:`drop_roundoff` in place on a float array ``a`` (returned)."""
    start = 0
    for size in (groups or (a.shape[-1],)):
        part = a[..., start:start + size]
        start += size
        if not size:
            continue
        if size <= 16:  # a few outputs: their maximum by whole-array steps, not a reduction
            top = part[..., 0].copy()
            for k in range(1, size):
                np.maximum(top, part[..., k], out=top)
            top = top[..., None]
        else:
            top = part.max(axis=-1, keepdims=True)
        threshold = rtol * top
        # x * 0 on the dropped entries: branch-free, where a masked copy or a select
        # costs ten times as much on a mask of scattered round-off
        if np.isfinite(threshold).all():  # then "above it" keeps inf and nan too
            np.multiply(part, part > threshold, out=part)
        else:  # an inf stays (and nan): the budget refuses it
            np.multiply(part, ~((part <= threshold) & np.isfinite(part)), out=part)
    return a


def output_csd(H, S) -> np.ndarray:
    """Output cross-spectral density ``H S H^H`` on each frequency.

    Parameters
    ----------
    H : ndarray, shape (n_f, 6, 6)
    S : ndarray, shape (n_f, 6, 6)
        Input CSD (Hermitian PSD per frequency).

    Returns
    -------
    ndarray, shape (n_f, 6, 6), Hermitian positive semi-definite
    """
    return np.einsum("fab,fbc,fdc->fad", H, S, H.conj())


def power_scale(values, axis=None) -> np.ndarray:
    """An exact scale for squares: the power of 4 nearest above the largest ``|value|``.

    Dividing by it (and multiplying a square root by its square root) is exact in
    floating point, so a computation on ``values / scale`` gives the same bits as on
    ``values`` where that does not overflow, and a finite answer where the squares or
    the sums alone would overflow (a PSD of 1e306 N^2/Hz integrated over 1000 Hz).

    Parameters
    ----------
    values : array_like
    axis : int, optional
        Reduce along this axis only (kept, of length 1); default over all.

    Returns
    -------
    ndarray
        ``4^k`` (1 where the largest finite magnitude is 0).
    """
    a = np.abs(np.asarray(values))
    peak = np.max(np.where(np.isfinite(a), a, 0.0), axis=axis, keepdims=axis is not None,
                  initial=0.0)
    _, exponent = np.frexp(peak)
    exponent = np.clip(2 * ((exponent - 1) // 2), -1020, 1022)
    return np.where(peak > 0, np.ldexp(1.0, exponent), 1.0)


def cumulative_rms(frequency_hz, psd) -> np.ndarray:
    """``sqrt`` of the cumulative trapezoidal integral of a PSD from the first frequency.

    Parameters
    ----------
    frequency_hz : ndarray, shape (n_f,)
    psd : ndarray, shape (..., n_f)
        Power spectral density (unit^2/Hz), one-sided.

    Returns
    -------
    ndarray, shape (..., n_f)
    """
    psd = np.asarray(psd)
    scale = power_scale(psd, axis=-1)  # exact: the integral of a PSD of 1e306 stays finite
    return np.sqrt(np.clip(cumulative_trapezoid(psd / scale, frequency_hz, axis=-1,
                                                initial=0.0), 0.0, None)) * np.sqrt(scale)


def band_rms(frequency_hz, psd, band_hz) -> np.ndarray:
    """RMS over ``[fmin, fmax]`` from a PSD sampled on a grid (trapezoid).

    The PSD is interpolated linearly at the band edges when they fall between grid
    points.

    Parameters
    ----------
    frequency_hz : ndarray, shape (n_f,)
    psd : ndarray, shape (..., n_f)
    band_hz : (float, float)

    Returns
    -------
    ndarray, shape (...)
    """
    f = np.asarray(frequency_hz, dtype=float)
    lo, hi = band_hz
    inside = (f > lo) & (f < hi)
    edges = [lo, hi]
    grid = np.concatenate([[lo], f[inside], [hi]])
    psd = np.asarray(psd)
    flat = psd.reshape(-1, len(f))
    values = np.empty((flat.shape[0], len(grid)))
    for row, p in enumerate(flat):
        values[row, 1:-1] = p[inside]
        values[row, [0, -1]] = np.interp(edges, f, p, left=0.0, right=0.0)
    scale = power_scale(values, axis=-1)  # exact: the integral stays finite
    total = np.trapezoid(values / scale, grid, axis=-1)
    return (np.sqrt(np.clip(total, 0.0, None)) * np.sqrt(scale[:, 0])).reshape(psd.shape[:-1])


def insertion_loss_db(hard, isolated, rtol: float = 1e-9) -> np.ndarray:
    """Insertion loss ``20 log10(|hard-mounted| / |isolated|)`` (dB, > 0 = attenuation).

    For amplitudes (lines) pass amplitudes; for broadband pass ASDs or band RMS values.
    Values below ``rtol`` times the largest value along the last axis (the six outputs)
    count as zero (round-off); where both are zero the loss is 0 dB, where only the
    isolated one is, +400 dB.

    Parameters
    ----------
    hard, isolated : array_like
        Same shape, last axis the outputs.
    rtol : float
        Relative round-off floor.

    Returns
    -------
    ndarray
    """
    hard = np.asarray(hard, dtype=float)
    isolated = np.asarray(isolated, dtype=float)
    scale = np.maximum(hard.max(axis=-1, keepdims=True), isolated.max(axis=-1, keepdims=True))
    hard = np.where(hard > rtol * scale, hard, 0.0)
    isolated = np.where(isolated > rtol * scale, isolated, 0.0)
    both_zero = (hard == 0) & (isolated == 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(both_zero, 1.0, hard / np.where(isolated > 0, isolated, 0.0))
    return magnitude_db(ratio, bounded=True)


def envelope(line_frequency_hz, amplitude, grid_hz) -> np.ndarray:
    """Maximum line amplitude over speeds and lines per frequency bin of ``grid_hz``.

    Bins are centred on the grid points with geometric-mean edges; lines outside the
    grid's outer edges are ignored.

    Parameters
    ----------
    line_frequency_hz : ndarray, shape (...)
    amplitude : ndarray, shape (..., n_out)
    grid_hz : ndarray, shape (n_f,)

    Returns
    -------
    ndarray, shape (n_f, n_out)
    """
    g = np.asarray(grid_hz, dtype=float)
    mids = np.sqrt(g[1:] * g[:-1])
    lo = g[0] ** 2 / mids[0] if len(g) > 1 else g[0]
    hi = g[-1] ** 2 / mids[-1] if len(g) > 1 else g[-1]
    lf = np.asarray(line_frequency_hz, dtype=float).ravel()
    n_out = np.shape(amplitude)[-1]
    amp = np.asarray(amplitude).reshape(-1, n_out)
    keep = (lf >= min(lo, g[0])) & (lf <= max(hi, g[-1]))
    index = np.searchsorted(mids, lf[keep])
    out = np.zeros((len(g), n_out))
    np.maximum.at(out, index, amp[keep])
    return out


def sweep_envelope(line_frequency_hz, amplitude, grid_hz) -> np.ndarray:
    """Envelope over speed of a wheel's lines on a frequency grid.

    Each line's amplitude is a curve against its frequency ``h Omega / (2 pi)`` as the
    speed sweeps; it is interpolated (linearly) at the grid frequencies inside the
    line's frequency range and the maximum over lines is kept: the largest level any
    harmonic reaches at that frequency for some speed of the sweep.

    Parameters
    ----------
    line_frequency_hz : ndarray, shape (n_s, n_l)
        Line frequencies at each speed (Hz).
    amplitude : ndarray, shape (n_s, n_l, n_out)
    grid_hz : ndarray, shape (n_f,)

    Returns
    -------
    ndarray, shape (n_f, n_out)
    """
    g = np.asarray(grid_hz, dtype=float)
    f = np.asarray(line_frequency_hz, dtype=float)
    n_out = np.shape(amplitude)[-1]
    out = np.zeros((len(g), n_out))
    for i in range(f.shape[1]):  # one interpolation per line, vectorised over the grid
        fi = f[:, i]
        order = np.argsort(fi)
        fi, ai = fi[order], amplitude[order, i, :]
        if fi.size < 2 or fi[-1] <= fi[0]:
            out = np.maximum(out, envelope(fi, ai, g))
            continue
        # g is increasing: the grid points inside the line's range are one slice
        lo, hi = np.searchsorted(g, fi[0], "left"), np.searchsorted(g, fi[-1], "right")
        np.maximum(out[lo:hi], _interp_columns(g[lo:hi], fi, ai), out=out[lo:hi])
    return out


def _interp_columns(x, xp, fp):
    """``np.interp(x, xp, fp[:, k])`` for every column ``k`` at once, by numpy's own
    formula (the same bits); ``x`` within ``[xp[0], xp[-1]]``, ``xp`` increasing."""
    j = np.clip(np.searchsorted(xp, x, "right") - 1, 0, len(xp) - 2)
    with np.errstate(all="ignore"):
        slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])[:, None]
        out = slope * (x - xp[j])[:, None] + fp[j]
    out[x == xp[-1]] = fp[-1]
    if not np.isfinite(out).all():  # numpy's own handling of the non-finite cases
        return np.stack([np.interp(x, xp, column) for column in fp.T], axis=-1)
    return out


def nearest_mode(frequency_hz: float, modes) -> dict:
    """The natural frequency closest (in log) to ``frequency_hz`` and its motion.

    Parameters
    ----------
    frequency_hz : float
    modes : Modes
        From ``LinearModel.modes()``.

    Returns
    -------
    dict
        ``{"mode": 1-based index, "frequency_hz": ..., "motion": words,
        "near_resonance": bool}``; ``near_resonance`` is True within 20 % of the mode
        (otherwise the level is set by the isolator's roll-off or plateau, not a mode).
    """
    fn = np.asarray(modes.frequencies_hz)
    valid = fn > 0
    if not np.any(valid) or not frequency_hz > 0:
        return {"mode": None, "frequency_hz": None, "motion": None, "near_resonance": False}
    distance = np.where(valid, np.abs(np.log(np.where(valid, fn, 1.0) / frequency_hz)), np.inf)
    j = int(np.argmin(distance))
    return {"mode": j + 1, "frequency_hz": float(fn[j]), "motion": modes.describe(j),
            "near_resonance": bool(distance[j] < math.log(1.2))}


# ----------------------------------------------------------------------------------
# Requirement masks
# ----------------------------------------------------------------------------------

MASK_KINDS = ("amplitude", "asd")


def mask_level(mask_points, frequency_hz, where: str = "mask") -> np.ndarray:
    """A mask given as ``[[f, level], ...]`` interpolated log-log at ``frequency_hz``.

    Parameters
    ----------
    mask_points : ndarray, shape (n, 2)
        Increasing frequencies (Hz) and levels > 0.
    frequency_hz : array_like
        Must lie inside the mask's range.
    where : str
        Field name for the error message.

    Returns
    -------
    ndarray
    """
    pts = np.asarray(mask_points, dtype=float)
    f = np.asarray(frequency_hz, dtype=float)
    if f.size and (f.min() < pts[0, 0] * (1 - 1e-12) or f.max() > pts[-1, 0] * (1 + 1e-12)):
        raise ModelError(f"{where}: covers {pts[0, 0]:g} to {pts[-1, 0]:g} Hz, not "
                         f"{f.min():g} to {f.max():g} Hz")
    return np.exp(np.interp(np.log(f), np.log(pts[:, 0]), np.log(pts[:, 1])))


def margin_db(mask, level) -> np.ndarray:
    """Margin ``20 log10(mask / level)`` (dB; >= 0 meets the mask, 400 where level = 0).

    Parameters
    ----------
    mask, level : array_like
        Same units (N, N m, or per sqrt(Hz)).

    Returns
    -------
    ndarray
    """
    mask = np.asarray(mask, dtype=float)
    level = np.asarray(level, dtype=float)
    with np.errstate(divide="ignore"):
        ratio = np.where(level > 0, mask / np.where(level > 0, level, 1.0), np.inf)
    return magnitude_db(ratio, bounded=True)


def check_band(band_hz, name: str = "band") -> tuple:
    """Validate a frequency band ``(fmin, fmax)`` in Hz, ``0 < fmin < fmax``.

    Parameters
    ----------
    band_hz : sequence of 2 floats
    name : str
        Field name for the error message.

    Returns
    -------
    tuple of float
    """
    try:
        lo, hi = (float(x) for x in band_hz)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: must be two frequencies [fmin, fmax] in Hz, got "
                         f"{shown(band_hz)}") from None
    if not (math.isfinite(lo) and lo > 0 and math.isfinite(hi) and hi > lo):
        raise ModelError(f"{name}: must satisfy 0 < fmin < fmax (Hz, finite), got "
                         f"[{shown(lo)}, {shown(hi)}]")
    return lo, hi


__all__ = ["OUTPUTS", "band_rms", "cumulative_rms", "envelope", "hard_mount_matrix",
           "insertion_loss_db", "line_response", "margin_db", "mask_level", "nearest_mode",
           "output_csd", "power_scale", "transfer_on", "waterfall", "check_band"]
