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

from ..conventions import group_signals, magnitude_db
from ..description.model import Manipulator
from ..design.batch import (DesignBase, assemble_valid, batch_first_order, batch_response,
                            batchable, build, check_parameter_names, design_base,
                            link_parameter)
from ..engines import linearize
from ..engines.model import LinearModel
from ..engines.linalg import first_order
from ..errors import ModelError, ModelWarning, shown
from .measured import (DEFAULT_MIN_COHERENCE, DEFAULT_NOISE_FLOOR, entry_floor, load_measured,
                       used_points)
from .modal import identify_modes, model_modes, pair_modes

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

_PAYLOAD_INPUTS = group_signals("payload_wrench", 0, "input")
_BASE_OUTPUTS = group_signals("base_wrench", 0)
_MOTION_OUTPUTS = group_signals("payload_motion", 0)


def as_base(model) -> DesignBase:
    """The :class:`~hexlin.design.batch.DesignBase` of a preset, file, Manipulator or model.

    Parameters
    ----------
    model : str, path-like, Manipulator, LinearModel or DesignBase

    Returns
    -------
    DesignBase
    """
    if isinstance(model, LinearModel):
        model = model.manipulator
    return design_base(model)


def parameter_value(base: DesignBase, name: str) -> float:
    """The starting model's value of a design parameter (``strut.k``, ``link3.c``, ...).

    Parameters
    ----------
    base : DesignBase
    name : str

    Returns
    -------
    float
    """
    m = base.manipulator
    check_parameter_names(base, [name])
    link = link_parameter(name)
    if link is not None:
        return float(getattr(m.links[link[0]].strut, link[1]))
    group, _, key = name.partition(".")
    if group == "strut":
        values = [getattr(link.strut, key) for link in m.links]
        if max(values) != min(values):
            raise ModelError(f"parameters.{name}: the links' values differ "
                             f"({min(values):g}-{max(values):g}); name them per link "
                             f"(link1.{key}, ...)")
        return float(values[0])
    if name == "payload.mass":
        return float(m.payload.mass)
    if name in ("payload.Ixx", "payload.Iyy", "payload.Izz"):
        i = ("Ixx", "Iyy", "Izz").index(key)
        return float(m.payload.inertia[i, i])
    if name == "payload.cm_offset":
        return 0.0
    if group == "hexapod" and key in base.hexapod:
        return float(base.hexapod[key])
    if group == "joint" and base.joint and key in base.joint:
        return float(base.joint[key])
    raise ModelError(f"parameters.{name}: not a number the update can vary (give its "
                     "starting value in x0)")


def _fast(base: DesignBase, names, tests) -> bool:
    """Whether the batched engine computes every measured entry."""
    if not batchable(base, names):
        return False
    return all(set(t.inputs) <= set(_PAYLOAD_INPUTS)
               and set(t.outputs) <= set(_BASE_OUTPUTS) | set(_MOTION_OUTPUTS) for t in tests)


def predict(base: DesignBase, names, X, tests) -> list:
    """The model's FRFs of designs ``X`` at the measured sets' frequencies and entries.

    Parameters
    ----------
    base : DesignBase
        The starting model.
    names : sequence of str
        Parameter names (columns of ``X``).
    X : array_like, shape (N, p)
        Parameter values of N designs.
    tests : sequence of FrequencyResponse
        The measured sets (their frequencies, inputs and outputs are used).

    Returns
    -------
    list of ndarray, shape (N, n_f, n_out, n_in), complex
        One per test.
    """
    X = np.atleast_2d(np.asarray(X, float))
    names = list(names)
    if names and _fast(base, names, tests):
        arrays = assemble_valid(base, names, X)
        coords = list(arrays["coordinates"])
        solved = {}  # tests on one grid share the solve and the base wrench
        out = []
        for t in tests:
            key = (np.asarray(t.frequency_hz).tobytes(), t.inputs)
            if key not in solved:
                solved[key] = batch_response(arrays, t.frequency_hz,
                                             [_PAYLOAD_INPUTS.index(i) for i in t.inputs])
            Q, base_wrench = solved[key]
            Y = np.zeros(Q.shape[:2] + (len(t.outputs), len(t.inputs)), complex)
            for r, name in enumerate(t.outputs):
                if name in _BASE_OUTPUTS:
                    Y[:, :, r] = base_wrench[:, :, _BASE_OUTPUTS.index(name)]
                elif name[len("payload_"):] in coords:
                    Y[:, :, r] = Q[:, :, coords.index(name[len("payload_"):])]
            out.append(Y)
        return out
    out = [np.empty((len(X), len(t.frequency_hz), len(t.outputs), len(t.inputs)), complex)
           for t in tests]
    for n, x in enumerate(X):
        model = linearize(build(base, dict(zip(names, x))))
        for Y, t in zip(out, tests):
            Y[n] = model.transfer_matrix(t.frequency_hz, inputs=list(t.inputs),
                                         outputs=list(t.outputs)).H
    return out


def model_poles(base: DesignBase, names, X) -> np.ndarray:
    """``|pole| / 2 pi`` (Hz) of the designs ``X``, upper half plane, sorted.

    Through the batched engine (one :func:`~hexlin.design.batch.assemble`, batched
    eigenvalues of the first-order form) for ideal joints and no ``joint.*``
    parameter, otherwise one exact model per design.

    Parameters
    ----------
    base : DesignBase
    names : sequence of str
    X : array_like, shape (N, p)

    Returns
    -------
    ndarray, shape (N, n_poles)
    """
    X = np.atleast_2d(np.asarray(X, float))
    names = list(names)
    if names and batchable(base, names):
        poles = np.linalg.eigvals(batch_first_order(assemble_valid(base, names, X))[0])
    else:
        poles = np.array([np.linalg.eigvals(first_order(
            m.M, m.C, m.K, m.B, m.Wq, m.Wv, m.Wa)[0]) for m in (
            linearize(build(base, dict(zip(names, x)))) for x in X)])
    hz = np.sort(np.where(poles.imag > 0, np.abs(poles), np.inf), axis=1) / (2 * np.pi)
    return hz[:, :int(np.isfinite(hz[0]).sum())]


def _mode_pairs(base, names, start, tests):
    """Per paired mode: (indices of its poles in :func:`model_poles`, its dict)."""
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
    from scipy.optimize import least_squares

    base = as_base(model)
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
    lo, hi = _check_bounds(names, start, bounds)
    tests = load_measured(measured, len(base.manipulator.links), band_hz)
    masks = [used_points(t, noise_floor, min_coherence) for t in tests]
    m_used = 2 * sum(int(mask.sum()) for mask in masks) if frf else 0
    if frf and m_used <= len(names):
        raise ModelError(f"measured: only {m_used // 2} usable points for {len(names)} "
                         "parameters (check the noise floor, coherence and band)")
    pairs = [] if frequency_std is None else _mode_pairs(base, names, start, tests)
    measured_hz = np.array([p["measured_hz"] for _, p in pairs])
    scale = np.where(start != 0, np.abs(start), 1.0)
    p = len(names)
    # the FRF residuals' scale s: the mode residuals are in units of their std, the FRF
    # ones are divided by s (1 without modes: the optimum does not depend on it)
    sigma = [1.0]

    def frf_residuals(T):
        return _residuals(tests, masks, predict(base, names, T * scale, tests))

    def mode_hz(T):
        hz = model_poles(base, names, T * scale)
        return np.array([hz[:, index].mean(axis=1) for index, _ in pairs]).T

    def residual_batch(T):
        parts = [frf_residuals(T) / sigma[0]] if frf else []
        if pairs:
            parts.append((mode_hz(T) / measured_hz - 1) / frequency_std)
        return np.concatenate(parts, axis=1)

    def jacobian(theta):
        h = STEP * np.maximum(np.abs(theta), 1.0)
        T = np.vstack([theta + np.diag(h), theta - np.diag(h)])
        R = residual_batch(T)
        return ((R[:p] - R[p:]) / (2 * h[:, None])).T

    def frf_scale(theta, dof):
        r = frf_residuals(theta[None])[0]
        return math.sqrt(float(r @ r) / max(dof, 1))

    theta0 = start / scale
    if pairs and frf:
        sigma[0] = frf_scale(theta0, m_used - p)
    null = _null_directions(jacobian(theta0), rcond)[0]
    weight = [1.0]

    def fun(theta):
        r = residual_batch(theta[None])[0]
        return np.concatenate([r, weight[0] * (null @ (theta - theta0))])

    def jac(theta):
        return np.vstack([jacobian(theta), weight[0] * null])

    if null.shape[0]:
        weight[0] = 1e3 * np.linalg.norm(jacobian(theta0), 2)
    # the penalty on null directions keeps them at the start; bounds in scaled units
    solution = least_squares(fun, theta0, jac=jac, bounds=(lo / scale, hi / scale),
                             x_scale=1.0, max_nfev=max_nfev, method="trf")
    nfev = int(solution.nfev)
    if pairs and frf:  # the FRF scale at the solution, and the fit once more with it
        s_new = frf_scale(solution.x, m_used - p)
        if abs(s_new / sigma[0] - 1) > 0.05:
            sigma[0] = s_new
            if null.shape[0]:
                weight[0] = 1e3 * np.linalg.norm(jacobian(theta0), 2)
            solution = least_squares(fun, solution.x, jac=jac,
                                     bounds=(lo / scale, hi / scale), x_scale=1.0,
                                     max_nfev=max_nfev, method="trf")
            nfev += int(solution.nfev)
    theta = solution.x
    J = jacobian(theta)
    r = residual_batch(theta[None])[0]
    null2 = _null_directions(J, rcond)[0]
    null_all = np.vstack([null, null2])
    if null_all.shape[0]:  # an orthonormal basis of the undetermined directions
        U, sv, _ = np.linalg.svd(null_all.T, full_matrices=False)
        null_all = U[:, sv > 0.3].T  # nearly the same direction twice counts once
    _, sv, Vt = np.linalg.svd(np.eye(p) - null_all.T @ null_all)
    keep = Vt[sv > 0.5]
    if frf and not pairs:  # one scale for all residuals, estimated from them
        dof = max(m_used - keep.shape[0], 1)
        s2 = float(r @ r) / dof
        residual_scale = math.sqrt(s2)
    elif frf:  # whitened residuals: the FRF scale is in J already
        s2 = 1.0
        residual_scale = frf_scale(theta, m_used - keep.shape[0])
    else:  # the modes alone, their std taken as known
        s2 = 1.0
        residual_scale = math.sqrt(float(r @ r) / max(len(pairs) - keep.shape[0], 1))
    JK = J @ keep.T
    cov_theta = keep.T @ np.linalg.inv(JK.T @ JK) @ keep * s2 if keep.shape[0] else \
        np.zeros((p, p))
    cov = cov_theta * np.outer(scale, scale)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    weak = np.zeros(p, bool)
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
    updated = theta * scale
    before = frf_error_db(tests, masks, predict(base, names, start[None], tests), noise_floor)
    after = frf_error_db(tests, masks, predict(base, names, updated[None], tests),
                         noise_floor)
    updated_hz = mode_hz(theta[None])[0] if pairs else ()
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


__all__ = ["DEFAULT_FREQUENCY_STD", "MODE_MIN_MAC", "RCOND", "STEP", "UpdateResult", "as_base",
           "frf_error_db", "model_poles", "parameter_value", "predict", "update"]
