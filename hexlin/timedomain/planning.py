"""Run planning from the linear model: ramp time, run length and fitting window."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..engines.model import LinearModel
from ..engines.linalg import dynamic_solve
from ..engines.modal import ModalForm
from ..errors import ModelError, shown
from ..validation import number
from .signals import _HARMONICS, _fit_basis

_ROTATIONS = ("rx", "ry", "rz")


@dataclass(frozen=True)
class RunPlan:
    """Ramp, run length and fitting window of one validation point.

    Attributes
    ----------
    frequency_hz, ramp_time, duration : float
        Load frequency (Hz), ramp time t_r (s) and run length T (s).
    fit_periods : int
        Whole periods at the end of the run used for the steady-state fit.
    transient_bound : float
        Bound on the transient left in the fitting window, relative to each output's
        reference amplitude (the worst output), from the linear model.
    automatic : bool
        Whether t_r and T were chosen automatically.
    """

    frequency_hz: float
    ramp_time: float
    duration: float
    fit_periods: int
    transient_bound: float
    automatic: bool


def _reference_states(linear: LinearModel, frequency_hz: float, j: int) -> np.ndarray:
    """Steady amplitude scale of each linear state ``[q, q']`` (translations and rotations
    grouped, rotations times the mean pin radius compared with translations)."""
    s = 2j * np.pi * frequency_hz
    X = np.abs(dynamic_solve(linear.M, linear.C, linear.K, linear.B[:, j:j + 1], s)[0, :, 0])
    ell = linear.manipulator.pin_radius
    rot = np.array([c in _ROTATIONS for c in linear.coordinates])
    trans = max(X[~rot].max(initial=0.0), X[rot].max(initial=0.0) * ell)
    scale = np.where(rot, trans / ell, trans)
    scale = np.where(scale > 0, scale, 1.0)
    return np.concatenate([scale, abs(s) * scale])


def reference_amplitudes(linear: LinearModel, frequency_hz: float, j: int) -> np.ndarray:
    """The reference amplitude of each output for payload input ``j``.

    ``|H_ij|`` of the linear model, floored at 1e-3 of the column's largest entry (moments
    divided by the mean moment arm before comparing), so that entries zero by symmetry are
    measured against the column's scale.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
    j : int
        0-based payload input channel.

    Returns
    -------
    ndarray, shape (6,)
    """
    H = np.abs(linear.transfer_matrix([frequency_hz]).H[0, :, j])
    length = linear.manipulator.moment_arm
    scale = np.array([1.0] * 3 + [length] * 3)
    floor = 1e-3 * (H / scale).max() * scale
    return np.maximum(H, np.where(floor > 0, floor, 1.0))


#: Eigenvalues closer than this (relative to their modulus) are one repeated eigenvalue in
#: :func:`_modes` (the symmetric hexapods' mode pairs come out of ``eig`` 1e-16 apart).
_REPEATED = 1e-8


def _modes(linear: LinearModel, input_index: int):
    """Eigenvalues ``lambda_k``, modal inputs ``beta_k``, eigenvectors ``V`` (states) and
    ``Cy V`` (outputs) of the linear state space, for payload input ``input_index``.

    A repeated eigenvalue's eigenvectors are any basis of its eigenspace, which ``eig``
    picks from round-off; a bound summing ``|Cy v_k xi_k|`` over them would change with the
    last bits of the model (and so would the plans). Its modes are therefore merged into
    one: the input's projection on the eigenspace, ``sum_k v_k beta_k`` with ``beta = 1``
    (the others get ``beta = 0``), which is the same for every basis. The free response
    of each eigenvalue is unchanged.
    """
    A, Bu, Cy, _ = linear.first_order()
    form = ModalForm.of(A, Bu[:, input_index:input_index + 1], estimate=None)
    if form.inputs is None:
        raise ModelError("linear: the eigenvector matrix of the first-order system is "
                         "singular (a defective system); no transient bound")
    lam, V, beta = form.poles, form.vectors.copy(), form.inputs[:, 0].copy()
    merged = np.zeros(len(lam), dtype=bool)
    for k in range(len(lam)):
        if merged[k]:
            continue
        same = ~merged & (np.abs(lam - lam[k]) <= _REPEATED * max(abs(lam[k]), 1e-300))
        same[k] = False
        if same.any():
            group = np.flatnonzero(same)
            V[:, k] = V[:, k] * beta[k] + V[:, group] @ beta[group]
            beta[k] = 1.0
            V[:, group] = 0.0
            beta[group] = 0.0
            merged[group] = True
    return lam, beta, V, Cy @ V


def _ramp_residue(lam, beta, frequency_hz: float, ramp_time) -> np.ndarray:
    """``|xi_k|``: each mode's free response left at the end of a ramp of ``ramp_time``
    (see :func:`transient_bound`), shape (..., 2n); it decays as ``exp(lambda_k tau)``."""
    w = 2 * np.pi * frequency_hz
    tr = np.asarray(ramp_time, dtype=float)[..., None]

    def sine_response(nu, t):
        # eta' = lam eta + sin(nu t), eta(0) = 0
        ep = (np.exp(1j * nu * t) - np.exp(lam * t)) / (1j * nu - lam)
        em = (np.exp(-1j * nu * t) - np.exp(lam * t)) / (-1j * nu - lam)
        return (ep - em) / 2j

    def sine_steady(nu, t):
        return (np.exp(1j * nu * t) / (1j * nu - lam)
                - np.exp(-1j * nu * t) / (-1j * nu - lam)) / 2j

    shift = np.pi / tr
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = (0.5 * sine_response(w, tr) - 0.25 * sine_response(w + shift, tr)
               - 0.25 * sine_response(w - shift, tr))
        xi = beta * (eta - sine_steady(w, tr))             # (..., 2n)
    return np.where(np.isfinite(xi), np.abs(xi), np.inf)


def transient_bound(linear: LinearModel, frequency_hz: float, input_index: int,
                    ramp_time, delay, rejection=None, states: bool = False) -> np.ndarray:
    """Bound on the linear transient in each output at ``delay`` after the ramp.

    The ramp ``sin^2(pi t/(2 t_r)) sin(w t)`` is a sum of three sines, so each mode's
    response to it is known in closed form; the free response ``xi_k`` left at ``t_r``
    (the state minus the steady-state sine) then decays as ``exp(lambda_k tau)``.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
    input_index : int
        0-based payload input channel.
    ramp_time, delay : float or ndarray
        Ramp times t_r (s) and delays tau after t_r (s), broadcast together.
    rejection : ndarray, shape (2n,), optional
        Factor by which the steady-state fit suppresses each mode (default 1: the
        bound on the transient itself).
    states : bool
        Bound the transient in the linear state ``[q, q']`` instead of the outputs.

    Returns
    -------
    ndarray, shape (6, ...) or (2n, ...)
        ``sum_k |Cy v_k xi_k| exp(Re(lambda_k) tau) rejection_k`` per output (or with
        ``v_k`` per state), per unit input.
    """
    lam, beta, V, CV = _modes(linear, input_index)
    tau = np.asarray(delay, dtype=float)[..., None]
    weight = _ramp_residue(lam, beta, frequency_hz, ramp_time) * np.exp(lam.real * tau)
    if rejection is not None:
        weight = weight * rejection
    return np.moveaxis(weight @ np.abs(V if states else CV).T, -1, 0)   # sum over k


def fit_rejection(linear: LinearModel, frequency_hz: float, fit_periods: int,
                  samples_per_period: int, detrend: int, harmonics: int = 1) -> np.ndarray:
    """How much of each free mode ``exp(lambda_k t)`` leaks into the fitted phasor.

    For a unit mode starting at the window, ``|p_cos| + |p_sin|`` of its least-squares
    coefficients in the basis of :func:`steady_state`; slow modes are suppressed by
    the whole-period window and (much more) by the polynomial detrending.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
        Excitation frequency (Hz).
    fit_periods, samples_per_period : int
        Fit window length (periods) and sampling.
    detrend : int
        Degree of the polynomial trend fitted with the sine.
    harmonics : int
        Highest harmonic fitted.

    Returns
    -------
    ndarray, shape (2n,)
    """
    lam = _modes(linear, 0)[0]
    n = fit_periods * samples_per_period
    t = np.arange(n) / (samples_per_period * frequency_hz)
    pinv = np.linalg.pinv(_fit_basis(t, frequency_hz, detrend, harmonics))
    coef = pinv[:2] @ np.exp(np.outer(t, lam))
    return np.abs(coef).sum(0)


def plan_run(linear: LinearModel, frequency_hz: float, input_index: int, *,
             accuracy: float = 1e-4, ramp_time=None, duration=None, fit_periods=None,
             samples_per_period: int = 32, detrend: int = 2, motion_accuracy: float = 1e-2,
             max_duration: float = 600.0) -> RunPlan:
    """Choose the ramp time t_r and run length T of one validation point.

    Automatic choice (when ``ramp_time``/``duration`` are None): for ramps of
    ``1 ... 10^4`` periods (log grid, capped by ``max_duration``) the fit window is
    started at the first whole period after which the linear transient bound
    (:func:`transient_bound`, times the fit's rejection :func:`fit_rejection`) is
    below ``accuracy`` times every output's reference amplitude, and the ramp with the
    shortest total ``T = window start + fit window`` is taken. The payload motion's
    transient is held below ``motion_accuracy`` of its steady amplitude as well: in
    the nonlinear model its product with the steady motion lands next to the load
    frequency (at ``f +- f_mode``), where no fit can separate it, so it bounds the
    leakage of the second-order terms into the fundamental (this is what keeps
    entries that vanish by symmetry 100 dB down at 1 kHz). If none reaches the
    accuracy within ``max_duration``, the one with the smallest bound at
    ``max_duration`` is used (``RunPlan.transient_bound`` says how far off it is: an
    undamped model can rely on its ramp only).

    The reference amplitude of output ``i`` is ``|H_ij|`` from the linear model,
    floored at ``1e-3`` of the column's largest entry (moments divided by the mean
    distance of the base joints from G), so that entries zero by symmetry do not ask
    for an endless run.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
    input_index : int
        0-based payload input channel.
    accuracy : float
        Target relative size of the transient left in the fitted phasor.
    ramp_time, duration : float, optional
        Override t_r and/or T (s); with only ``ramp_time`` the run length is still
        automatic, with only ``duration`` the ramp is.
    fit_periods : int, optional
        Whole periods fitted at the end (default 4, or fewer if a given ``duration``
        leaves less after the ramp).
    samples_per_period, detrend : int
        Fit sampling and polynomial degree (see :func:`steady_state`).
    motion_accuracy : float
        Target relative size of the transient left in the payload motion.
    max_duration : float
        Longest automatic run (s).

    Returns
    -------
    RunPlan
    """
    f, accuracy, motion_accuracy, ramp_time, duration, fit_periods, max_duration = (
        _plan_options(frequency_hz, accuracy, motion_accuracy, ramp_time, duration,
                      fit_periods, max_duration, detrend))
    period = 1.0 / f
    ref = reference_amplitudes(linear, f, input_index)
    periods = fit_periods or 4
    if duration is not None and ramp_time is not None:
        if fit_periods is None:
            periods = max(1, min(4, int(math.floor((duration - ramp_time) * f + 1e-9))))
        if duration < ramp_time + periods * period * (1 - 1e-9):
            raise ModelError(f"duration: {shown(duration)} s leaves less than {periods} period(s) "
                             f"after the ramp (ramp_time = {shown(ramp_time)} s, f = {shown(f)} "
                             f"Hz)")
    window = periods * period
    rejection = fit_rejection(linear, f, periods, samples_per_period, detrend,
                              _HARMONICS if detrend else 1)

    # transient_bound of the outputs (with the fit's rejection) and of the states, each
    # relative to its reference amplitude: one modal free response for both
    lam, beta, V, CV = _modes(linear, input_index)
    per_output = rejection * np.abs(CV) / ref[:, None]                  # (6, 2n)
    per_state = (np.abs(V) / _reference_states(linear, f, input_index)[:, None]
                 * (accuracy / motion_accuracy))                          # (2n, 2n)

    def bound(weight):
        # the bound for modal free responses weight (..., 2n): the worst output or state
        flat = weight.reshape(-1, weight.shape[-1]).T                     # (2n, points)
        worst = np.maximum((per_output @ flat).max(0), (per_state @ flat).max(0))
        return worst.reshape(weight.shape[:-1])

    def decay(delay):
        return np.exp(lam.real * np.asarray(delay, dtype=float)[..., None])

    if ramp_time is not None and duration is not None:
        b = bound(_ramp_residue(lam, beta, f, np.array([ramp_time]))
                  * decay([duration - window - ramp_time]))[0]
        return RunPlan(f, ramp_time, duration, periods, float(b), False)
    if ramp_time is not None:
        candidates = np.array([ramp_time])
    else:
        candidates = np.geomspace(1.0, 1e4, 41) * period
        candidates = candidates[candidates <= max(max_duration / 2, period)]
    if duration is not None:
        # given T: the ramp with the smallest bound at the start of the window
        delay = duration - window - candidates
        valid = delay >= 0
        if not valid.any():
            raise ModelError(f"duration: {shown(duration)} s is shorter than one ramp period plus "
                             f"the fit window ({periods} periods at {shown(f)} Hz)")
        b = np.where(valid, bound(_ramp_residue(lam, beta, f, candidates)
                                  * decay(np.maximum(delay, 0.0))), np.inf)
        k = int(np.argmin(b))
        return RunPlan(f, float(candidates[k]), duration, periods, float(b[k]), True)
    return _shortest_run(f, candidates, lam, beta, bound, decay, accuracy, max_duration,
                         periods, ramp_time is None)


def _plan_options(frequency_hz, accuracy, motion_accuracy, ramp_time, duration, fit_periods,
                  max_duration, detrend):
    """:func:`plan_run`'s options, checked (ModelError naming the bad one)."""
    checked = (number(frequency_hz, "frequency_hz", strict=True),
               number(accuracy, "accuracy", strict=True),
               number(motion_accuracy, "motion_accuracy", strict=True),
               number(ramp_time, "ramp_time", strict=True, allow_none=True),
               number(duration, "duration", strict=True, allow_none=True),
               number(fit_periods, "fit_periods", strict=True, integer=True, allow_none=True),
               number(max_duration, "max_duration", strict=True))
    if isinstance(detrend, bool) or not isinstance(detrend, (int, np.integer)) or not (
            0 <= detrend <= 4):
        raise ModelError(f"detrend: must be a whole number from 0 to 4, got {shown(detrend)}")
    return checked


def _shortest_run(f, candidates, lam, beta, bound, decay, accuracy, max_duration,
                  periods, automatic_ramp):
    """:func:`plan_run`'s automatic choice: over the ramp ``candidates`` and window starts
    at whole periods after each ramp's end (log-spaced delays), the shortest run whose
    transient ``bound`` is within ``accuracy``, else the smallest bound within
    ``max_duration``."""
    period = 1.0 / f
    window = periods * period
    # window starts at whole periods n0 after the ramp's end (log-spaced delays)
    first = np.ceil(candidates * f - 1e-9)
    extra = np.unique(np.concatenate([[0], np.ceil(np.geomspace(1, max_duration * f, 300))]))
    starts = first[:, None] + extra[None, :]                      # in periods
    # the decay over delay (first - t_r / period + extra) periods, as two factors
    residue = _ramp_residue(lam, beta, f, candidates) * decay(first * period - candidates)
    b = bound(residue[:, None, :] * decay(extra * period)[None, :, :])  # (n_cand, n_delay)
    starts_s = starts * period
    ok = (b <= accuracy) & (starts_s + window <= max_duration)
    if ok.any():
        total = np.where(ok, starts_s + window, np.inf)
        k, m = np.unravel_index(int(np.argmin(total)), total.shape)
        return RunPlan(f, float(candidates[k]), float(starts_s[k, m] + window), periods,
                       float(b[k, m]), automatic_ramp)
    feasible = np.where(starts_s + window <= max_duration, b, np.inf)
    if not np.isfinite(feasible).any():
        shortest = float((first[:, None] * period + window).min())
        raise ModelError(f"frequency_hz: {f:g} Hz needs a run of at least {shortest:.3g} s "
                         f"(a ramp and {periods} fitted periods), more than max_duration = "
                         f"{max_duration:g} s; validate at frequencies above "
                         f"{(1 + periods) / max_duration:.3g} Hz, or give ramp_time and "
                         "duration explicitly")
    k, m = np.unravel_index(int(np.argmin(feasible)), feasible.shape)
    return RunPlan(f, float(candidates[k]), float(starts_s[k, m] + window), periods,
                   float(b[k, m]), automatic_ramp)
