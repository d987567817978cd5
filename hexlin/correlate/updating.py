"""Model updating: weighted least squares of the model's FRFs on measured ones.

The residual of a used point (see :func:`hexlin.correlate.measured.used_points`) is the
relative complex difference ``1 - H_model / H_test``: to first order its real part is
the difference of natural-log magnitudes and its imaginary part the phase difference
(rad), but it stays bounded where a model entry is near zero (a symmetric design's
cross terms) and has no phase wrap. For a relative measurement noise ``H_test = H (1 +
e)``, small ``e`` with independent real and imaginary parts of standard deviation
``sigma``, both parts have the standard deviation ``sigma`` at every point and every
entry, whatever its level or units: equal weights are the noise model. The parameters
are fitted in scaled form ``x / x0``; their covariance is ``s^2 (J^T J)^-1`` at the
solution, with ``J`` the Jacobian in the scaled parameters and ``s^2`` the residuals'
sum of squares over (points - parameters).

The Jacobian is by central differences over one batch of perturbed designs, evaluated
together: by the batched engine (:func:`hexlin.design.batch.assemble`) when every
measured input is a payload force or torque and every output a base force or moment
or a payload motion, otherwise one exact model per design.

Optionally (``modes=True`` or a relative standard deviation) the paired modes add one
residual each: the modes identified from each test
(:func:`~hexlin.correlate.modal.identify_modes`) are paired with the starting model's by MAC
(:func:`~hexlin.correlate.modal.pair_modes`; pairs with a MAC of at least
:data:`MODE_MIN_MAC`), and the residual
is the relative frequency error ``(f_model / f_test - 1) / std_f``, ``f_model`` the
``|pole| / 2 pi`` of the design's paired poles (the same poles, followed in the order of
``|pole|``; a repeated mode by their mean). ``std_f`` is the identified frequencies'
relative standard deviation, default :data:`DEFAULT_FREQUENCY_STD`. The FRF residuals
are then whitened by their scale ``s`` (estimated from them and refined once at the
solution), so that both kinds count by their noise, and the covariance is ``(J_w^T
J_w)^-1`` of the whitened Jacobian. ``frf=False`` fits the paired modes alone (the
weights are then taken as known: no scale factor).

Parameters the tests cannot identify are found from the singular values of the scaled
Jacobian: a direction whose singular value is below ``rcond`` times the largest is not
determined. Its parameters are named in a :class:`~hexlin.errors.ModelWarning` with the
combination, listed in :attr:`UpdateResult.unidentifiable`, and the combination is held
at its starting value (a penalty on that direction) while the others are fitted.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..conventions import magnitude_db
from ..description.model import Manipulator
from ..design.batch import build, check_parameter_names
from ..engines import linearize
from ..errors import ModelError, ModelWarning, shown
from .measured import (DEFAULT_MIN_COHERENCE, DEFAULT_NOISE_FLOOR, entry_floor, load_measured,
                       used_points)
from .modal import identify_modes, model_modes, pair_modes
# the model's side, re-exported (``hexlin.correlate.updating.predict`` stays importable)
from .prediction import as_base, model_poles, parameter_value, predict

#: Relative step of the central differences in the scaled parameters.
STEP = 1e-4
#: Singular values of the scaled Jacobian below this fraction of the largest are
#: directions the tests do not determine.
RCOND = 1e-6

#: Relative standard deviation of an identified natural frequency when ``modes=True``:
#: 0.1 %, some five times the scatter of the frequencies identified from Hexapod 2's
#: 6x6 FRFs with 1 % noise on 60 points over 0.5-30 Hz (2e-4).
DEFAULT_FREQUENCY_STD = 1e-3
#: Pairs of modes below this MAC give no frequency residual (a repeated mode against
#: one of the two it splits into pairs at about 0.5).
MODE_MIN_MAC = 0.9

def _mode_pairs(base, names, start, tests):
    """Per paired mode: (indices of its poles in
    :func:`~hexlin.correlate.prediction.model_poles`, its dict)."""
    start_model = linearize(build(base, dict(zip(names, start))))
    hz0 = model_poles(base, names, start[None])[0]
    out = []
    for t in tests:
        for pair in pair_modes(model_modes(start_model, t), identify_modes(t)):
            if pair["mac"] < MODE_MIN_MAC:
                continue
            index = np.argsort(np.abs(hz0 - pair["model_hz"]))[:pair["multiplicity"]]
            out.append((np.sort(index), dict(pair, test=t.label)))
    if not out:
        raise ModelError(f"modes: no mode identified from the tests pairs with the model's "
                         f"at a MAC of {MODE_MIN_MAC} or more; fit the FRFs alone "
                         "(modes=False)")
    return out


def _frequency_std(modes):
    """The identified frequencies' relative std of ``modes`` (None: no mode residuals)."""
    if modes is None or modes is False:
        return None
    if modes is True:
        return DEFAULT_FREQUENCY_STD
    try:
        value = float(modes)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(modes, (str, bytes)) or not (math.isfinite(value) and 0 < value < 1):
        raise ModelError(f"modes: must be True, False or the identified frequencies' "
                         f"relative standard deviation in (0, 1), got {shown(modes)}")
    return value


@dataclasses.dataclass(frozen=True)
class UpdateResult:
    """The updated parameters, their covariance and what the tests could not determine.

    Attributes
    ----------
    names : tuple of str
    initial, updated, std : ndarray, shape (p,)
        Starting and updated values and standard deviations (SI units); ``std`` is NaN
        for a parameter in :attr:`unidentifiable`.
    covariance : ndarray, shape (p, p)
        Of the updated values (SI units), over the determined directions.
    unidentifiable : tuple of str
        Parameters in a direction the tests do not determine.
    combinations : tuple of str
        Those directions, as relative changes (``+0.58 strut.k +0.58 payload.mass``).
    residual_scale : float
        ``s``, the FRF residuals' standard deviation (the relative noise of the tests);
        with ``frf=False`` the mode residuals' RMS in units of their std.
    frf_error_db : dict
        ``{"before": e0, "after": e1}``: median absolute dB difference over used points.
    manipulator : Manipulator
        The updated model.
    measured : tuple of FrequencyResponse
        The measured sets as used (cut to the band).
    masks : tuple of ndarray
        The points used, per set.
    nfev : int
        Residual evaluations of the optimiser.
    mode_residuals : tuple of dict
        The paired modes that gave a frequency residual: ``{"test", "model_hz",
        "measured_hz", "mac", "multiplicity", "updated_hz", "frequency_std"}``
        (``model_hz`` the starting model's, ``updated_hz`` the updated one's); empty
        without ``modes``.
    """

    names: tuple
    initial: np.ndarray
    updated: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    unidentifiable: tuple
    combinations: tuple
    residual_scale: float
    frf_error_db: dict
    manipulator: Manipulator
    measured: tuple
    masks: tuple
    nfev: int
    mode_residuals: tuple = ()

    def parameters(self) -> dict:
        """``{name: {"initial", "updated", "std"}}`` (``std`` None where undetermined).

        Returns
        -------
        dict
        """
        return {n: {"initial": float(a), "updated": float(b),
                    "std": None if not math.isfinite(s) else float(s)}
                for n, a, b, s in zip(self.names, self.initial, self.updated, self.std)}


def _residuals(tests, masks, predicted):
    parts = []
    for t, mask, Y in zip(tests, masks, predicted):
        r = 1 - Y[:, mask] / t.H[mask]                           # (N, used)
        parts += [r.real, r.imag]
    return np.concatenate(parts, axis=1)


def frf_error_db(tests, masks, predicted, noise_floor: float = DEFAULT_NOISE_FLOOR) -> float:
    """Median absolute dB difference of test and model over the points used.

    The points are the update's (``masks``: points below the test's noise floor
    relative to their entry's peak, entries below the floor, low coherence are out),
    less those where both the test and the model are below the entry's noise floor
    (:func:`hexlin.correlate.measured.entry_floor`: a cross term that is zero by
    symmetry in the model and noise in the test; they would count as 0 dB). The model
    counts at least at the floor: an entry the test shows above its floor but a
    symmetric model has only as round-off (a cross term the built article's scatter
    makes) differs by the test's level over the floor, at most ``-20
    log10(noise_floor)`` dB, not by the 250 dB of the round-off.

    Parameters
    ----------
    tests : sequence of FrequencyResponse
    masks : sequence of ndarray of bool
        The points used (:func:`hexlin.correlate.measured.used_points`).
    predicted : sequence of ndarray, shape (N, n_f, n_out, n_in)
        The model's responses (the first design is compared).
    noise_floor : float
        Relative floor, as for ``used_points``.

    Returns
    -------
    float
        0 when no point is left to compare.
    """
    diff = []
    for t, m, Y in zip(tests, masks, predicted):
        floor = entry_floor(t, noise_floor)[None]
        test, model = np.abs(t.H), np.abs(Y[0])
        keep = m & ((test >= floor) | (model >= floor))
        ratio = np.maximum(test, floor) / np.maximum(model, floor)
        diff.append(np.abs(magnitude_db(ratio))[keep])
    diff = np.concatenate(diff)
    return float(np.median(diff)) if diff.size else 0.0


def _null_directions(J, rcond):
    """Right singular vectors of J whose singular value is below rcond x the largest."""
    if J.shape[0] > J.shape[1]:  # the same singular values, without an m x m factor
        J = np.linalg.qr(J, mode="r")
    _, sv, Vt = np.linalg.svd(J)
    sv = np.concatenate([sv, np.zeros(Vt.shape[0] - len(sv))])
    top = sv.max() if sv.size else 0.0
    small = sv <= rcond * top if top > 0 else np.ones(len(sv), bool)
    return Vt[small], sv[small] / (top if top > 0 else 1.0)


def _combination(v, names) -> str:
    v = v / np.abs(v).max() * (1 if v[np.abs(v).argmax()] > 0 else -1)
    v = v / np.linalg.norm(v)
    return " ".join(f"{x:+.2f} {n}" for x, n in zip(v, names) if abs(x) >= 0.05)


def _check_bounds(names, x0, bounds):
    lo, hi = np.empty(len(names)), np.empty(len(names))
    bounds = dict(bounds or {})
    unknown = [n for n in bounds if n not in names]
    if unknown:
        raise ModelError(f"bounds.{unknown[0]}: not one of the parameters ({', '.join(names)})")
    for k, (n, x) in enumerate(zip(names, x0)):
        pair = bounds.get(n, (x / 10, x * 10) if x > 0 else (-np.inf, np.inf))
        try:
            a, b = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ModelError(f"bounds.{n}: must be (low, high), got {shown(pair)}") from None
        if not a < b or not a <= x <= b:
            raise ModelError(f"bounds.{n}: must be low < high around the start {x:g}, got "
                             f"({a:g}, {b:g})")
        lo[k], hi[k] = a, b
    return lo, hi


def _check_update(base, parameters, x0, modes, frf):
    """The parameter names, their starting values and the modes' relative std, checked."""
    names = list(parameters) if not isinstance(parameters, str) else [parameters]
    if not names:
        raise ModelError("parameters: name at least one parameter to update")
    if len(set(names)) != len(names):
        raise ModelError("parameters: a name is given twice")
    check_parameter_names(base, names)
    if "bc" in names:
        raise ModelError("parameters.bc: the boundary condition is not a number; it cannot "
                         "be updated")
    frequency_std = _frequency_std(modes)
    if not isinstance(frf, bool):
        raise ModelError(f"frf: must be True or False, got {shown(frf)}")
    if not frf and frequency_std is None:
        raise ModelError("frf: False fits the paired modes alone; give modes=True (or the "
                         "frequencies' relative std)")
    x0 = dict(x0 or {})
    for n in x0:
        if n not in names:
            raise ModelError(f"x0.{n}: not one of the parameters ({', '.join(names)})")
    start = np.array([float(x0[n]) if n in x0 else parameter_value(base, n) for n in names])
    if not np.all(np.isfinite(start)):
        raise ModelError("x0: starting values must be finite")
    return names, start, frequency_std


class _Fit:
    """The weighted residuals of an update in scaled parameters ``theta = x / scale``.

    The FRF residuals are divided by their scale ``sigma`` (1 without modes: the optimum
    does not depend on it), the mode residuals are in units of their std; ``null`` rows
    are the directions the tests do not determine at the start, held there by a penalty
    of weight ``weight``.
    """

    def __init__(self, base, names, start, tests, masks, pairs, frequency_std, frf):
        self.base, self.names, self.tests, self.masks = base, names, tests, masks
        self.pairs, self.frequency_std, self.frf = pairs, frequency_std, frf
        self.measured_hz = np.array([p["measured_hz"] for _, p in pairs])
        self.scale = np.where(start != 0, np.abs(start), 1.0)
        self.theta0 = start / self.scale
        self.p = len(names)
        self.sigma = 1.0
        self.weight = 1.0
        self.null = np.zeros((0, self.p))

    def frf_residuals(self, T):
        return _residuals(self.tests, self.masks,
                          predict(self.base, self.names, T * self.scale, self.tests))

    def mode_hz(self, T):
        hz = model_poles(self.base, self.names, T * self.scale)
        return np.array([hz[:, index].mean(axis=1) for index, _ in self.pairs]).T

    def residual_batch(self, T):
        parts = [self.frf_residuals(T) / self.sigma] if self.frf else []
        if self.pairs:
            parts.append((self.mode_hz(T) / self.measured_hz - 1) / self.frequency_std)
        return np.concatenate(parts, axis=1)

    def jacobian(self, theta):
        p = self.p
        h = STEP * np.maximum(np.abs(theta), 1.0)
        T = np.vstack([theta + np.diag(h), theta - np.diag(h)])
        R = self.residual_batch(T)
        return ((R[:p] - R[p:]) / (2 * h[:, None])).T

    def frf_scale(self, theta, dof):
        r = self.frf_residuals(theta[None])[0]
        return math.sqrt(float(r @ r) / max(dof, 1))

    def fun(self, theta):
        r = self.residual_batch(theta[None])[0]
        return np.concatenate([r, self.weight * (self.null @ (theta - self.theta0))])

    def jac(self, theta):
        return np.vstack([self.jacobian(theta), self.weight * self.null])

    def penalise(self):
        """The penalty's weight from the Jacobian at the start."""
        if self.null.shape[0]:
            self.weight = 1e3 * np.linalg.norm(self.jacobian(self.theta0), 2)


def _solve(fit, lo, hi, m_used, rcond, max_nfev):
    """The least-squares solution (scaled) and the residual evaluations it took."""
    from scipy.optimize import least_squares

    p = fit.p
    theta0 = fit.theta0
    if fit.pairs and fit.frf:
        fit.sigma = fit.frf_scale(theta0, m_used - p)
    fit.null = _null_directions(fit.jacobian(theta0), rcond)[0]
    fit.penalise()
    # the penalty on null directions keeps them at the start; bounds in scaled units
    bounds = (lo / fit.scale, hi / fit.scale)
    solution = least_squares(fit.fun, theta0, jac=fit.jac, bounds=bounds,
                             x_scale=1.0, max_nfev=max_nfev, method="trf")
    nfev = int(solution.nfev)
    if fit.pairs and fit.frf:  # the FRF scale at the solution, and the fit once more with it
        s_new = fit.frf_scale(solution.x, m_used - p)
        if abs(s_new / fit.sigma - 1) > 0.05:
            fit.sigma = s_new
            fit.penalise()
            solution = least_squares(fit.fun, solution.x, jac=fit.jac, bounds=bounds,
                                     x_scale=1.0, max_nfev=max_nfev, method="trf")
            nfev += int(solution.nfev)
    return solution.x, nfev


def _covariance(fit, theta, m_used, rcond):
    """The covariance of the parameters at ``theta`` over the determined directions.

    Returns the covariance (unscaled), the residual scale, the undetermined directions
    (orthonormal rows, scaled parameters) and which parameters they involve.
    """
    p = fit.p
    J = fit.jacobian(theta)
    r = fit.residual_batch(theta[None])[0]
    null2 = _null_directions(J, rcond)[0]
    null_all = np.vstack([fit.null, null2])
    if null_all.shape[0]:  # an orthonormal basis of the undetermined directions
        U, sv, _ = np.linalg.svd(null_all.T, full_matrices=False)
        null_all = U[:, sv > 0.3].T  # nearly the same direction twice counts once
    _, sv, Vt = np.linalg.svd(np.eye(p) - null_all.T @ null_all)
    keep = Vt[sv > 0.5]
    if fit.frf and not fit.pairs:  # one scale for all residuals, estimated from them
        dof = max(m_used - keep.shape[0], 1)
        s2 = float(r @ r) / dof
        residual_scale = math.sqrt(s2)
    elif fit.frf:  # whitened residuals: the FRF scale is in J already
        s2 = 1.0
        residual_scale = fit.frf_scale(theta, m_used - keep.shape[0])
    else:  # the modes alone, their std taken as known
        s2 = 1.0
        residual_scale = math.sqrt(float(r @ r) / max(len(fit.pairs) - keep.shape[0], 1))
    JK = J @ keep.T
    cov_theta = keep.T @ np.linalg.inv(JK.T @ JK) @ keep * s2 if keep.shape[0] else \
        np.zeros((p, p))
    return cov_theta * np.outer(fit.scale, fit.scale), residual_scale, null_all


def update(model, measured, parameters, *, x0=None, bounds=None, band_hz=None,
           noise_floor: float = DEFAULT_NOISE_FLOOR,
           min_coherence: float = DEFAULT_MIN_COHERENCE, rcond: float = RCOND,
           max_nfev: int = 50, modes=False, frf: bool = True) -> UpdateResult:
    """Fit named parameters of a model to measured FRFs (weighted least squares).

    Parameters
    ----------
    model : str, path-like, Manipulator or LinearModel
        The starting model (a preset name or a TOML file too).
    measured : FrequencyResponse, path-like or sequence of them
        Measured sets (``.npz`` or UFF 58 files; :mod:`hexlin.correlate.measured`).
    parameters : sequence of str
        Names: the design studies' (``strut.k``, ``payload.mass``, ``joint.shear``, ...)
        and per-link ones (``link3.k``, ``link3.c``, ``link3.m_t``, 1-based).
    x0 : mapping, optional
        Starting values (default the model's).
    bounds : mapping, optional
        ``{name: (low, high)}`` (default a factor 10 either side of a positive start).
    band_hz : (float, float), optional
        Compare only in this band (Hz).
    noise_floor, min_coherence : float
        Points left out (:func:`hexlin.correlate.measured.used_points`).
    rcond : float
        Relative singular value below which a direction is not determined.
    max_nfev : int
        Most residual evaluations of the optimiser.
    modes : bool or float
        Add the paired modes' relative frequency errors as residuals (see the module):
        True with the std :data:`DEFAULT_FREQUENCY_STD`, a number in (0, 1) as the
        identified frequencies' relative standard deviation, False (default) none.
    frf : bool
        Fit the FRFs (default); False fits the paired modes alone (needs ``modes``).

    Returns
    -------
    UpdateResult

    Warns
    -----
    ModelWarning
        Naming the parameters and the combination the tests do not determine.
    """
    base = as_base(model)
    names, start, frequency_std = _check_update(base, parameters, x0, modes, frf)
    lo, hi = _check_bounds(names, start, bounds)
    tests = load_measured(measured, len(base.manipulator.links), band_hz)
    masks = [used_points(t, noise_floor, min_coherence) for t in tests]
    m_used = 2 * sum(int(mask.sum()) for mask in masks) if frf else 0
    if frf and m_used <= len(names):
        raise ModelError(f"measured: only {m_used // 2} usable points for {len(names)} "
                         "parameters (check the noise floor, coherence and band)")
    pairs = [] if frequency_std is None else _mode_pairs(base, names, start, tests)
    fit = _Fit(base, names, start, tests, masks, pairs, frequency_std, frf)
    theta, nfev = _solve(fit, lo, hi, m_used, rcond, max_nfev)
    cov, residual_scale, null_all = _covariance(fit, theta, m_used, rcond)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    weak = np.zeros(fit.p, bool)
    combinations = []
    for v in null_all:
        weak |= np.abs(v) >= 0.05 * np.abs(v).max()
        combinations.append(_combination(v, names))
    std = np.where(weak, np.nan, std)
    unidentifiable = tuple(n for n, w in zip(names, weak) if w)
    if unidentifiable:
        warnings.warn(ModelWarning(
            "parameters: the tests do not determine " + "; ".join(
                f"the combination {c}" for c in combinations) + " (relative changes); "
            f"reported without a std: {', '.join(unidentifiable)}"), stacklevel=2)
    updated = theta * fit.scale
    before = frf_error_db(tests, masks, predict(base, names, start[None], tests), noise_floor)
    after = frf_error_db(tests, masks, predict(base, names, updated[None], tests),
                         noise_floor)
    updated_hz = fit.mode_hz(theta[None])[0] if pairs else ()
    mode_residuals = tuple(
        {"test": pair["test"], "model_hz": pair["model_hz"],
         "measured_hz": pair["measured_hz"], "mac": pair["mac"],
         "multiplicity": pair["multiplicity"], "updated_hz": float(f),
         "frequency_std": frequency_std}
        for (_, pair), f in zip(pairs, updated_hz))
    return UpdateResult(
        names=tuple(names), initial=start, updated=updated, std=std, covariance=cov,
        unidentifiable=unidentifiable, combinations=tuple(combinations),
        residual_scale=residual_scale, frf_error_db={"before": before, "after": after},
        manipulator=build(base, dict(zip(names, updated))), measured=tuple(tests),
        masks=tuple(masks), nfev=nfev, mode_residuals=mode_residuals)


__all__ = ["DEFAULT_FREQUENCY_STD", "MODE_MIN_MAC", "RCOND", "STEP", "UpdateResult",
           "frf_error_db", "update"]
