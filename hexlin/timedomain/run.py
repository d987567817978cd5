"""One time-domain run: integrate the nonlinear model under a ramped sine, fit the steady state.

Excitation, run length and steady state
---------------------------------------
One payload force or torque component (body frame) follows the ramped sine of Sec. 5.1,
``y(t) = sin^2(pi t / (2 t_r)) sin(w t)`` for ``t <= t_r``, then ``sin(w t)``.

The ramp time ``t_r`` and run length ``T`` are chosen automatically from the linear
model (both overridable, see :func:`plan_run`): the linear response to the ramp is
known in closed form in modal coordinates, so the free (transient) response left at
``t_r`` is computed exactly for every mode; it decays at the modal rate
``Re(lambda_k) = -zeta_k omega_k``. The fit window starts at the first whole period at
which the transient that can still reach the fitted phasor (each mode weighted by how
much of it the fit lets through, :func:`fit_rejection`) is below ``accuracy`` (default
1e-4, about 0.001 dB) of every output's steady amplitude (floored at 1e-3 of the
column's largest, so that entries zero by symmetry do not ask for an endless run), and
the payload motion's transient below ``motion_accuracy`` (1e-2) of its steady motion.
Among ramps of 1 to 10^4 periods the one giving the shortest run wins: a long ramp
excites the modes little, a short one leaves more transient to decay.

The steady state is a least-squares fit over the last whole ``fit_periods`` (default 4)
periods, sampled uniformly (``samples_per_period``, default 32) (:func:`steady_state`):
``b cos(w t) + c sin(w t)`` plus a polynomial of degree ``detrend`` (default 2, which
absorbs what is left of modes well below the load frequency over the short window)
plus harmonics 2-4 (so that the harmonics made by the nonlinearity cannot leak into the
fundamental through the polynomial). Then ``H = (c + i b) / amplitude``, the phasor of
:mod:`hexlin.engines` (output ``Im(H e^{i w t})`` for input ``sin(w t)``). With
``detrend=0`` the fit is ``a + b cos + c sin``, which on whole periods with uniform
samples is exactly the DFT bin of the fundamental (a test checks it); the detrended fit
is what lets high-frequency points run for a few dozen periods instead of thousands.

Integration uses :func:`scipy.integrate.solve_ivp`'s methods with ``rtol = 1e-9`` and
``max_step = 1 / (10 f)`` as in the paper, and absolute tolerances scaled to the
expected amplitude of each state (from the linear model), since at 1 kHz the payload
moves by nanometres. The default method is :data:`DEFAULT_METHOD` (see
``benchmarks/bench_timedomain.py`` for the comparison); :func:`integrate` drives its
ODEPACK routine without ``solve_ivp``'s per-step Python loop, with the same results bit
for bit.

Warm start (``start="steady"``, not the paper's procedure)
----------------------------------------------------------
Optionally a run begins on the linear model's steady state at t = 0 under the plain
``sin(w t)`` (no ramp) and the last ``fit_periods`` of ``settle_periods + fit_periods``
periods are fitted. The transient left is then only the difference between the
nonlinear and the linear steady state (second order in the small amplitude), so a few
periods replace the ramp and the decay of the modes it excites. It agrees with the
ramped start to far better than 0.01 dB (a test), but it assumes what the ramp checks
(that the linear steady state is the attractor), so the ramp stays the default.

Back ends
---------
``RunOptions(backend=...)``: ``"compiled"`` (numba kernels generated from the SymPy
expressions, :func:`hexlin.symbolic.codegen.compiled`), ``"numpy"``, or ``"auto"``
(compiled when numba is installed). They agree to round-off; H differs by the
integrator's sensitivity to round-off (below 1e-6 dB at rtol 1e-9, 1e-8 dB at 1e-11).

Examples
--------
>>> from hexlin.description.geometry import preset
>>> from hexlin.timedomain import validate
>>> result = validate(preset("hexapod1"), [5.0, 50.0], ["Fz"], executor="serial",
...                   progress=False)                          # doctest: +SKIP
>>> result.records()                                           # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import LSODA, solve_ivp

from ..conventions import INPUTS, MOTIONS
from ..description.model import Manipulator
from ..engines.model import LinearModel
from ..engines.linalg import dynamic_solve
from ..errors import ModelError, shown
from ..kinematics import cross
from ..validation import number
from .models import _cached
from .backends import BACKENDS
from .planning import RunPlan, plan_run
from .signals import ramped_sine, steady_state

#: The solve_ivp method used by default: the fastest at rtol = 1e-9 in
#: ``benchmarks/bench_timedomain.py`` (the paper used MATLAB's ode113, a variable-order
#: Adams method; LSODA's Adams mode is its closest relative in SciPy).
DEFAULT_METHOD = "LSODA"

#: Relative tolerance of the integrator (Sec. 5.1).
DEFAULT_RTOL = 1e-9

#: How a run starts (:class:`RunOptions` ``start``).
STARTS = ("ramp", "steady")


def _parse_channels(values, names, what: str) -> list:
    """Channel names (``"Fx"``) or 1-based indices -> sorted 0-based indices."""
    if values is None:
        return list(range(6))
    if isinstance(values, (str, int, np.integer)):
        values = [values]
    out = []
    for value in values:
        if isinstance(value, str) and value in names:
            out.append(names.index(value))
        elif (isinstance(value, (int, np.integer)) and not isinstance(value, bool)
              and 1 <= value <= 6):
            out.append(int(value) - 1)
        else:
            raise ModelError(f"{what}: unknown channel {shown(value)}; valid: "
                             f"{', '.join(names)} or 1-6")
    return sorted(set(out))


@dataclass
class Run:
    """One time-domain run: a ramped sine on one input channel.

    Attributes
    ----------
    plan : RunPlan
    input_index : int
        0-based payload input channel (``INPUTS``).
    amplitude : float
        Input amplitude (N or N m).
    H : ndarray, complex, shape (6,)
        Column ``input_index`` of H from the steady state (per unit input).
    offset, residual : ndarray, shape (6,)
        Mean and fit residual RMS of each output (absolute units).
    t, y, outputs : ndarray
        Samples of the fit window: times (ns,), states (12, ns), outputs (6, ns).
    nfev : int
        Right-hand-side evaluations.
    wall_time : float
        Seconds spent integrating.
    method : str
    """

    plan: RunPlan
    input_index: int
    amplitude: float
    H: np.ndarray
    offset: np.ndarray
    residual: np.ndarray
    t: np.ndarray
    y: np.ndarray
    outputs: np.ndarray
    nfev: int
    wall_time: float
    method: str


def _payload_motion(linear: LinearModel, X: np.ndarray) -> np.ndarray:
    """The six payload motions (zero where locked) of linear coordinates X."""
    out = np.zeros(6, dtype=X.dtype)
    for value, name in zip(X, linear.coordinates):
        if name in MOTIONS:
            out[MOTIONS.index(name)] = value
    return out


def _state_scales(model, linear: LinearModel, f: float, j: int,
                  amplitude: float) -> np.ndarray:
    """Expected amplitude of each state component (for the absolute tolerance)."""
    # (X per unit input times the amplitude actually used)
    X = _payload_motion(linear, dynamic_solve(
        linear.M, linear.C, linear.K, linear.B[:, j:j + 1], 2j * np.pi * f)[0, :, 0] * amplitude)
    ell = model.length
    trans = np.abs(X[:3]).max()
    rot = np.abs(X[3:]).max()
    trans, rot = max(trans, rot * ell), max(rot, trans / ell)
    if trans == 0:
        trans, rot = 1e-12, 1e-12 / ell
    return model.state_scales(trans, rot, 2 * np.pi * f)


#: Pin motion (m) that the automatic input amplitude aims at: small enough that the
#: geometric nonlinearity changes H by far less than 1e-4 dB, large against round-off.
SMALL_MOTION = 1e-5


def automatic_amplitude(linear: LinearModel, frequency_hz: float, input_index: int) -> float:
    """Input amplitude (N or N m) giving a linear steady pin motion of SMALL_MOTION, at most 1.

    1 N (the paper's unit input) is deep in the linear range except near resonances,
    where 1 N m of torque on the Sec. 5.2 payload turns it by tens of mrad: there the
    time-domain H differs from the linear one by a genuine nonlinear 0.1 dB.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
        Excitation frequency (Hz).
    input_index : int
        0-based payload input (Fx, Fy, Fz, Tx, Ty, Tz).

    Returns
    -------
    float
    """
    s = 2j * np.pi * frequency_hz
    X = _payload_motion(linear, dynamic_solve(
        linear.M, linear.C, linear.K, linear.B[:, input_index:input_index + 1], s)[0, :, 0])
    pins = np.array([link.pin for link in linear.manipulator.links]).T
    motion = np.abs(X[:3, None] + cross(X[3:, None], pins)).max()
    return float(min(1.0, SMALL_MOTION / motion)) if motion > 0 else 1.0


@dataclass(frozen=True)
class RunOptions:
    """How a time-domain run is made; every field has the paper's (Sec. 5.1) default.

    Parameters
    ----------
    amplitude : float, optional
        Input amplitude (N or N m); H is per unit input. Default: the
        :func:`automatic_amplitude` (a 10 um pin motion, at most 1), which validates
        the linear model in its own range; give ``amplitude=1.0`` for the paper's unit
        input, or more to see the nonlinearity.
    method : str
        ``solve_ivp`` method.
    rtol : float
        Relative tolerance (1e-9 as in the paper); absolute tolerances are ``rtol``
        times the expected amplitude of each state.
    accuracy : float
        Allowed transient left in the fitting window, relative (see :func:`plan_run`).
    ramp_time, duration : float, optional
        Ramp time t_r and run length (s); default from the linear model.
    fit_periods : int, optional
        Whole periods fitted at the end of the run; default from the linear model.
    samples_per_period : int
        Uniform samples per period in the fit window (>= 4).
    detrend : int
        Polynomial degree fitted beside the sine (:func:`steady_state`), 0-4.
    joint_moments : bool
        Physical total base moment (see :class:`NonlinearModel`).
    max_step : float, optional
        Largest integrator step (s); default ``1 / (10 f)`` (Sec. 5.1).
    start : str
        ``"ramp"`` (default): from rest under the ramped sine (the paper's procedure).
        ``"steady"``: a warm start, a departure from the paper: the run begins on the
        linear model's steady state under the plain sine (no ramp) and the last
        ``fit_periods`` of ``settle_periods + fit_periods`` periods are fitted. What is
        left to decay is only the difference between the nonlinear and the linear
        steady state, which is second order in the (small) amplitude.
    settle_periods : int
        Periods integrated before the fit window with ``start="steady"`` (default 4).
    backend : str
        Right-hand side: ``"auto"`` (compiled when numba is installed), ``"compiled"``
        or ``"numpy"`` (see :class:`NonlinearModel`).
    """

    amplitude: float | None = None
    method: str = DEFAULT_METHOD
    rtol: float = DEFAULT_RTOL
    accuracy: float = 1e-4
    ramp_time: float | None = None
    duration: float | None = None
    fit_periods: int | None = None
    samples_per_period: int = 32
    detrend: int = 2
    joint_moments: bool = True
    max_step: float | None = None
    start: str = "ramp"
    settle_periods: int = 4
    backend: str = "auto"

    def __post_init__(self):
        for name in ("amplitude", "ramp_time", "duration", "max_step"):
            object.__setattr__(self, name, number(getattr(self, name), name, strict=True,
                                                  allow_none=True))
        object.__setattr__(self, "rtol", number(self.rtol, "rtol", strict=True))
        object.__setattr__(self, "accuracy", number(self.accuracy, "accuracy", strict=True))
        object.__setattr__(self, "fit_periods", number(self.fit_periods, "fit_periods",
                                                       strict=True, integer=True,
                                                       allow_none=True))
        spp = number(self.samples_per_period, "samples_per_period", strict=True, integer=True)
        if spp < 4:
            raise ModelError(f"samples_per_period: must be a whole number >= 4, got {spp}")
        object.__setattr__(self, "samples_per_period", spp)
        if not isinstance(self.method, str):
            raise ModelError(f"method: must be a solve_ivp method name, got {shown(self.method)}")
        if (isinstance(self.detrend, bool) or not isinstance(self.detrend, (int, np.integer))
                or not 0 <= self.detrend <= 4):
            raise ModelError(f"detrend: must be a whole number from 0 to 4, got "
                             f"{shown(self.detrend)}")
        if self.start not in STARTS:
            raise ModelError(f"start: must be one of {', '.join(STARTS)}, got {self.start!r}")
        object.__setattr__(self, "settle_periods", number(
            self.settle_periods, "settle_periods", strict=True, integer=True))
        if self.backend not in BACKENDS:
            raise ModelError(f"backend: must be one of {', '.join(BACKENDS)}, got "
                             f"{self.backend!r}")
        if not isinstance(self.joint_moments, (bool, np.bool_)):
            raise ModelError(f"joint_moments: must be True or False, got "
                             f"{shown(self.joint_moments)}")

    @classmethod
    def of(cls, options=None, **changes) -> RunOptions:
        """``options`` (default: the defaults) with ``changes`` applied.

        Parameters
        ----------
        options : RunOptions, optional
            The starting options.
        **changes
            Field values, as keyword arguments.

        Returns
        -------
        RunOptions
        """
        if options is None:
            options = cls()
        elif not isinstance(options, cls):
            raise ModelError(f"options: must be a RunOptions, got {type(options).__name__}")
        unknown = sorted(set(changes) - set(cls.__dataclass_fields__))
        if unknown:
            raise ModelError(f"{unknown[0]}: unknown run option; valid: "
                             + ", ".join(cls.__dataclass_fields__))
        return dataclasses.replace(options, **changes) if changes else options

    def plan(self, linear: LinearModel, frequency_hz: float, input_index: int) -> RunPlan:
        """The :func:`plan_run` of one point with these options.

        Parameters
        ----------
        linear : LinearModel
            The linear model of the manipulator.
        frequency_hz : float
            Load frequency (Hz).
        input_index : int
            0-based payload input.

        Returns
        -------
        RunPlan
        """
        if self.start == "steady":
            periods = self.fit_periods or 4
            duration = self.duration or (self.settle_periods + periods) / frequency_hz
            return RunPlan(float(frequency_hz), 0.0, float(duration), int(periods), 0.0,
                           self.duration is None)
        return plan_run(linear, frequency_hz, input_index, accuracy=self.accuracy,
                        ramp_time=self.ramp_time, duration=self.duration,
                        fit_periods=self.fit_periods,
                        samples_per_period=self.samples_per_period, detrend=self.detrend)


def steady_start(nonlinear, linear: LinearModel, frequency_hz: float, input_index: int,
                 amplitude: float) -> np.ndarray:
    """The state at t = 0 of the linear steady response to ``amplitude sin(w t)``.

    Parameters
    ----------
    nonlinear : NonlinearModel or CompliantNonlinearModel
    linear : LinearModel
    frequency_hz : float
    input_index : int
        0-based payload input.
    amplitude : float

    Returns
    -------
    ndarray, shape (nonlinear.n_states,)
    """
    w = 2 * np.pi * frequency_hz
    X = dynamic_solve(linear.M, linear.C, linear.K, linear.B[:, input_index:input_index + 1],
                      1j * w)[0, :, 0] * amplitude
    # q(t) = Im(X e^{i w t}): q(0) = Im X, q'(0) = w Re X
    q, qdot = X.imag, w * X.real
    if hasattr(nonlinear, "state_from_compliant"):
        return nonlinear.state_from_compliant(linear, q, qdot)
    # the payload's free motions first, then the coordinates of rotors on their bearings
    payload = [c for c in linear.coordinates if c in MOTIONS]
    q6, qdot6, n = np.zeros(6), np.zeros(6), len(payload)
    free = [MOTIONS.index(c) for c in payload]
    q6[free], qdot6[free] = q[:n], qdot[:n]
    return nonlinear.state_from_linear(q6, qdot6, q[n:], qdot[n:])


def _lsoda_internals(solver):
    """The ODEPACK wrapper under scipy's ``LSODA`` solver, or None if its layout is unknown."""
    integrator = getattr(getattr(solver, "_lsoda_solver", None), "_integrator", None)
    needed = ("call_args", "rwork", "iwork", "run", "success")
    if integrator is None or not all(hasattr(integrator, a) for a in needed):
        return None
    return integrator


def integrate(fun, y0: np.ndarray, duration: float, t_eval: np.ndarray, method: str,
              rtol: float, atol, max_step: float):
    """The states at ``t_eval`` of ``y' = fun(t, y)``, ``y(0) = y0``, as ``solve_ivp`` gives them.

    For ``method="LSODA"`` the ODEPACK routine that ``solve_ivp`` wraps is driven
    without ``solve_ivp``'s Python loop around every step: the first step is the one
    ``solve_ivp`` takes (one step towards ``duration``, which is also the critical time
    not to pass, so the initial step size is the same), then the solver runs inside
    ODEPACK to the step that passes the next sample (``itask = 4``, the same step-size
    decisions as ``solve_ivp``'s one step at a time, ``itask = 5``), where the samples
    in that step are read from the step's Nordsieck array exactly as scipy's LSODA dense
    output does. The states
    are bit for bit those of ``solve_ivp(..., t_eval=t_eval)`` (a test checks); what
    is left per step is the right-hand side and one Python call per evaluation (a
    compiled validation point runs about twice as fast as through ``solve_ivp``).
    Other methods, or a scipy whose LSODA wrapper has another layout, go through
    ``solve_ivp``.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)`` -> ndarray, shape (n,).
    y0 : ndarray, shape (n,)
        State at t = 0.
    duration : float
        End of the run (s); the integrator never steps past it.
    t_eval : ndarray, shape (ns,)
        Increasing sample times in [0, duration).
    method : str
        ``solve_ivp`` method.
    rtol : float
        Relative tolerance.
    atol : float or ndarray, shape (n,)
        Absolute tolerances.
    max_step : float
        Largest step (s).

    Returns
    -------
    y : ndarray, shape (n, ns)
        States at ``t_eval``.
    nfev : int
        Right-hand-side evaluations.
    message : str or None
        Why the integration failed, None if it did not.
    """
    solver = integrator = None
    if method == "LSODA":
        solver = LSODA(fun, 0.0, y0, duration, rtol=rtol, atol=atol, max_step=max_step)
        integrator = _lsoda_internals(solver)
    if integrator is None:
        sol = solve_ivp(fun, (0.0, duration), y0, method=method, t_eval=t_eval, rtol=rtol,
                        atol=atol, max_step=max_step)
        return sol.y, int(sol.nfev), None if sol.success else sol.message
    rwork, iwork = integrator.rwork, integrator.iwork
    # MXSTEP: steps allowed in one call (solve_ivp makes one per call, so it never binds)
    iwork[5] = np.iinfo(np.int32).max
    n = len(y0)
    ys = np.empty((n, len(t_eval)))
    y, t, k, itask, tout = np.array(y0, dtype=float), 0.0, 0, 5, duration
    uround = np.finfo(float).eps
    while k < len(t_eval):
        integrator.call_args[2] = itask
        y, t = integrator.run(fun, lambda: None, y, t, tout, (), ())
        if not integrator.success:
            istate = getattr(integrator, "istate", None)
            return ys, int(iwork[11]), (f"LSODA stopped with istate {istate}: "
                                        + getattr(integrator, "messages", {}).get(istate, ""))
        # the step reached TCUR (rwork[12]); solve_ivp's step ends at the critical time
        # itself when ODEPACK says it was hit (the same test)
        t_step, h = rwork[12], rwork[11]
        if abs(t_step - duration) <= 100 * uround * (abs(t_step) + abs(h)):
            t_step = duration
        k_new = int(np.searchsorted(t_eval, t_step, side="right"))
        if k_new > k:
            # scipy's LsodaDenseOutput of the step: the same operations on the same
            # C-ordered copy of the Nordsieck array, without the objects around them
            order = int(iwork[13])
            yh = np.ascontiguousarray(rwork[20:20 + (order + 1) * n].reshape(order + 1, n).T)
            if iwork[14] < order:
                yh[:, -1] *= (h / rwork[10]) ** order
            x = ((t_eval[k:k_new] - t_step) / h) ** np.arange(order + 1)[:, None]
            ys[:, k:k_new] = np.dot(yh, x)
            k = k_new
        itask = 4
        tout = t_eval[min(k, len(t_eval) - 1)]
    return ys, int(iwork[11]), None


def simulate(model: Manipulator, frequency_hz: float, input, options: RunOptions | None = None,
             **changes) -> Run:
    """Integrate the nonlinear model under a ramped sine and extract the steady state.

    Parameters
    ----------
    model : Manipulator
        The model description (ideal joints).
    frequency_hz : float
        Load frequency (Hz).
    input : str or int
        Payload channel (body frame): ``Fx, Fy, Fz, Tx, Ty, Tz`` or 1-6.
    options : RunOptions, optional
        How the run is made (default: the paper's procedure).
    **changes
        Any :class:`RunOptions` field, e.g. ``rtol=1e-10`` or ``amplitude=1.0``.

    Returns
    -------
    Run
    """
    f = number(frequency_hz, "frequency_hz", strict=True)
    options = RunOptions.of(options, **changes)
    (j,) = _parse_channels(input, INPUTS, "input")
    nonlinear, linear = _cached(model, options.joint_moments, options.backend)
    amplitude = options.amplitude
    if amplitude is None:
        amplitude = automatic_amplitude(linear, f, j)
    plan = options.plan(linear, f, j)
    samples_per_period, rtol, method = options.samples_per_period, options.rtol, options.method
    w, tr = 2 * np.pi * f, plan.ramp_time
    unit = np.zeros(6)
    unit[j] = amplitude

    def forcing(t):
        if t < tr and tr > 0:
            return unit * (math.sin(math.pi * t / (2 * tr)) ** 2 * math.sin(w * t))
        return unit * math.sin(w * t)

    T = plan.duration
    n_samples = plan.fit_periods * samples_per_period
    t_eval = T - plan.fit_periods / f + np.arange(n_samples) / (samples_per_period * f)
    atol = rtol * _state_scales(nonlinear, linear, f, j, amplitude)
    start = time.perf_counter()
    y0 = np.zeros(nonlinear.n_states)
    if options.start == "steady":
        y0 = steady_start(nonlinear, linear, f, j, amplitude)
    fun = getattr(nonlinear, "ramped_rhs", lambda *a: None)(unit, w, tr)
    if fun is None:
        def fun(t, y):
            return nonlinear.rhs(t, y, forcing)
    y, nfev, message = integrate(fun, y0, T, t_eval, method, rtol, atol,
                                 options.max_step or 1.0 / (10 * f))
    wall = time.perf_counter() - start
    if message is not None:
        raise ModelError(f"integration failed at {shown(f)} Hz, input {INPUTS[j]}: {message}")
    if tr > 0:
        wrench = unit[:, None] * ramped_sine(t_eval, f, tr)[None, :]
    else:
        wrench = unit[:, None] * np.sin(w * t_eval)[None, :]
    out = nonlinear.outputs(y, wrench)
    phasor, offset, residual = steady_state(t_eval, out, f, options.detrend)
    return Run(plan=plan, input_index=j, amplitude=amplitude, H=phasor / amplitude,
               offset=offset, residual=residual, t=t_eval, y=y, outputs=out,
               nfev=nfev, wall_time=wall, method=method)


def _run_task(task: dict) -> dict:
    """Worker entry point (module level, picklable): one (frequency, input) run."""
    run = simulate(task["model"], task["frequency_hz"], task["input"] + 1, task["options"])
    return {"key": task["key"], "H": run.H, "ramp_time": run.plan.ramp_time,
            "duration": run.plan.duration, "transient_bound": run.plan.transient_bound,
            "nfev": run.nfev, "wall_time": run.wall_time, "residual": run.residual}
