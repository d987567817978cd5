"""Spectral statistics of the budget: round-off, CSDs, RMS, insertion loss, envelopes, masks.

Functions on arrays (H, PSDs, line amplitudes, requirement masks), vectorised over the
leading axes; the line responses they reduce come from :mod:`hexlin.budget.spectra`.
"""

from __future__ import annotations

import math

import numpy as np

from ..conventions import magnitude_db
from ..errors import ModelError, shown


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
    y = psd / scale
    # the trapezoids' running sum from 0, as scipy.integrate.cumulative_trapezoid (which
    # costs this module 0.7 s of import)
    steps = np.diff(np.asarray(frequency_hz, float)) * (y[..., 1:] + y[..., :-1]) / 2.0
    integral = np.concatenate([np.zeros(y.shape[:-1] + (1,)), np.cumsum(steps, axis=-1)],
                              axis=-1)
    return np.sqrt(np.clip(integral, 0.0, None)) * np.sqrt(scale)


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


__all__ = ["MASK_KINDS", "ROUNDOFF", "band_rms", "check_band", "cumulative_rms", "drop_roundoff",
           "envelope", "insertion_loss_db", "margin_db", "mask_level", "nearest_mode",
           "output_csd", "power_scale", "sweep_envelope"]
