"""Sweeps of time-domain runs on any executor: the validation of H (Sec. 5.1)."""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..conventions import (INPUT_GROUPS, INPUTS, OUTPUT_GROUPS, OUTPUTS, check_frequencies,
                           entry_name, magnitude_db)
from ..description.model import Manipulator
from ..engines import linearize
from ..engines.model import LinearModel
from ..errors import ModelError
from ..progress import Progress
from ..results.response import entry_positions
from .planning import reference_amplitudes
from .run import RunOptions, _parse_channels, _run_task


#: The integration's global error in a time-domain H entry, in units of ``rtol`` times the
#: output's reference amplitude (:meth:`ValidationResult.error_bound`). Measured on Hexapod 1
#: (1 and 31.6 Hz, Fx and Fz columns) against runs at rtol 1e-12: at most 2.1 rtol.
INTEGRATION_ERROR_FACTOR = 100.0

#: The signal names of the validated matrix's rows and columns.
_OUTPUT_NAMES = OUTPUT_GROUPS["base_wrench"][0]
_INPUT_NAMES = INPUT_GROUPS["payload_wrench"][0]


@dataclass
class ValidationResult:
    """Time-domain H entries beside the linear ones.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_f,)
    inputs, outputs : list of int
        0-based columns run and rows reported.
    H_time : ndarray, complex, shape (n_f, 6, 6)
        Time-domain H; NaN where not computed (other columns, or an interrupted sweep).
    H_linear : ndarray, complex, shape (n_f, 6, 6)
    computed : ndarray of bool, shape (n_f, 6)
        Which (frequency, input) runs finished.
    complete : bool
        False if the sweep was interrupted (Ctrl-C): only the finished points are in.
    info : dict
        Per run ``(i_f, input)``: ramp time, duration, transient bound, nfev, wall time.
    label : str
    linear : LinearModel
    options : RunOptions
        How the runs were made (their ``rtol`` enters :meth:`error_bound`).
    """

    frequency_hz: np.ndarray
    inputs: list
    outputs: list
    H_time: np.ndarray
    H_linear: np.ndarray
    computed: np.ndarray
    complete: bool
    info: dict = field(default_factory=dict)
    label: str = ""
    linear: LinearModel | None = None
    options: RunOptions | None = None

    def entries(self) -> list:
        """The reported entries as ``(output, input)`` signal names, column by column.

        Returns
        -------
        list of (str, str)
            E.g. ``("base_Fx", "payload_Fx")``.
        """
        return [(_OUTPUT_NAMES[i], _INPUT_NAMES[j]) for j in self.inputs for i in self.outputs]

    def _pairs(self, entries) -> list:
        """0-based ``(row, column)`` of ``(output, input)`` names (default: :meth:`entries`)."""
        names = self.entries() if entries is None else list(entries)
        return [(i - 1, j - 1) for i, j in entry_positions(names, _OUTPUT_NAMES, _INPUT_NAMES)]

    def noise_floor(self) -> np.ndarray:
        """Entries whose linear value is exactly zero (symmetric zeros), shape (n_f, 6, 6):
        their time-domain value is round-off, at the noise floor, not a measurement."""
        return self.H_linear == 0

    def difference_db(self) -> np.ndarray:
        """Time-domain minus linear magnitude (dB), shape (n_f, 6, 6).

        NaN where the point was not run, and where the linear entry is exactly zero (see
        :meth:`noise_floor`): a difference to -400 dB would only measure round-off.
        """
        diff = magnitude_db(self.H_time) - magnitude_db(self.H_linear)
        return np.where(self.noise_floor(), np.nan, diff)

    def error_bound(self) -> np.ndarray:
        """How far each time-domain entry may lie from the exact steady-state phasor.

        The sum of the transient left in the fitting window (each run's
        ``transient_bound``, which :func:`~hexlin.timedomain.plan_run` holds below its
        ``accuracy``) and the integration's own error (taken as
        :data:`INTEGRATION_ERROR_FACTOR` times ``rtol``), both relative to the output's
        reference amplitude (the linear ``|H_ij|``, floored at 1e-3 of the column's
        largest entry, moments over the mean moment arm). It is not a bound on the
        difference to the linear model, which also holds the nonlinearity: it is how
        well the time domain computes its own result, so two runs of the same point
        (another library release, another back end, another step sequence) agree within
        the sum of their bounds. It is a bound for the entries that carry signal: an entry
        the linear model has zero by symmetry comes out of the time domain as the leakage
        of the nonlinear terms (the transient's products with the steady motion, held down
        by the plan's ``motion_accuracy``; about 100 dB or more below the column).

        Returns
        -------
        ndarray, shape (n_f, 6, 6)
            Absolute bound per entry (the units of H); NaN where the point was not run.
        """
        rtol = (self.options or RunOptions()).rtol
        bound = np.full(self.H_time.shape, np.nan)
        for (k, j), run in self.info.items():
            reference = reference_amplitudes(self.linear, self.frequency_hz[k], j)
            bound[k, :, j] = (run["transient_bound"] + INTEGRATION_ERROR_FACTOR * rtol) * reference
        return bound

    def records(self, entries=None) -> list:
        """``[{entry, frequency_hz, time_db, linear_db, noise_floor}]`` of the finished points.

        ``noise_floor`` is true where the linear entry is exactly zero; ``entry`` is the
        paper's name of the entry (``"H11"``): these are ``bode.json``'s ``validation``
        records.

        Parameters
        ----------
        entries : sequence of (str, str), optional
            ``(output, input)`` signal names, e.g. ``("base_Fz", "payload_Fz")``
            (default: every reported entry).

        Returns
        -------
        list of dict
        """
        out = []
        for i, j in self._pairs(entries):
            for k, f in enumerate(self.frequency_hz):
                if not self.computed[k, j]:
                    continue
                out.append({"entry": entry_name(i + 1, j + 1), "frequency_hz": float(f),
                            "time_db": float(magnitude_db(self.H_time[k, i, j])),
                            "linear_db": float(magnitude_db(self.H_linear[k, i, j])),
                            "noise_floor": bool(self.H_linear[k, i, j] == 0)})
        return out

    def plot(self, entries=None, n_points: int = 400, **kwargs):
        """Linear ``|H|`` curves (dB against Hz, log axis) with time-domain markers.

        The markers take their curve's colour; the phase panels (drawn by default for up
        to three entries) carry the time-domain phase too.

        Parameters
        ----------
        entries : sequence of (str, str), optional
            ``(output, input)`` signal names (default: every reported entry).
        n_points : int
            Points of each linear curve.
        **kwargs
            Passed to :func:`hexlin.plot.plot_transfer_matrix` (``phase``, ``ax``,
            ``frequency_limits_hz``...).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plot import plot_transfer_matrix

        pairs = self._pairs(entries)
        f = self.frequency_hz
        curves = self.linear.transfer_matrix(np.geomspace(f.min() / 2, f.max() * 2, n_points))
        markers = [{"entry": (i + 1, j + 1), "frequency_hz": f[self.computed[:, j]],
                    "db": magnitude_db(self.H_time[self.computed[:, j], i, j]),
                    "phase_deg": np.degrees(np.angle(self.H_time[self.computed[:, j], i, j])),
                    "label": "time domain", "response": 0}
                   for i, j in pairs]
        return plot_transfer_matrix(
            [curves], entries=[(i + 1, j + 1) for i, j in pairs], labels=["linear"],
            markers=markers, title=self.label + ("" if self.complete else " (incomplete)"),
            **kwargs)


def _worker_signals():
    """Pool workers leave Ctrl-C to the parent (which keeps the finished points and stops
    them) and die quietly on SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def _interrupts_held():
    """Ignore Ctrl-C and SIGTERM while cleaning up after one (a second one must not
    abandon the finished points or leave workers behind)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT,
                                                                      signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _execute(tasks, executor, max_workers, cost, collect, computed, bar) -> bool:
    """Run the sweep's ``tasks`` where :func:`validate` says, passing each result to
    ``collect``; False if interrupted (Ctrl-C or SIGTERM: the finished runs are kept)."""
    finished = False
    own_pool = None
    if executor is None:
        own_pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=max_workers or os.cpu_count() or 1, initializer=_worker_signals)
        executor = own_pool
    elif hasattr(executor, "get_executor") and hasattr(executor, "scheduler_info"):
        executor = executor.get_executor()  # a dask.distributed Client
    futures = []
    try:
        if executor == "serial":
            for task in tasks:
                collect(_run_task(task))
        else:
            # submit the expensive runs first so the pool ends evenly
            order = sorted(tasks, key=lambda t: -cost[t["key"]])
            futures = [executor.submit(_run_task, task) for task in order]
            pending = list(futures)
            while pending:
                if all(isinstance(x, concurrent.futures.Future) for x in pending):
                    done, _ = concurrent.futures.wait(
                        pending, timeout=0.5, return_when=concurrent.futures.FIRST_COMPLETED)
                else:
                    time.sleep(0.05)
                    done = [x for x in pending if x.done()]
                for x in done:
                    collect(x.result())
                pending = [x for x in pending if x not in done]
        finished = True
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep what has finished
        with _interrupts_held():
            for x in futures:
                if x.done() and not x.cancelled():
                    try:
                        result = x.result()
                    except BaseException:  # a worker hit by the same signal
                        continue
                    if not computed[result["key"]]:
                        collect(result)
                elif own_pool is None:
                    x.cancel()  # another executor: drop what has not started
            bar.show("(interrupted)")
    finally:
        if own_pool is not None:
            with _interrupts_held():
                if finished:
                    own_pool.shutdown(wait=True)
                else:
                    # stop the workers first: the pool then fails its futures itself (no
                    # cancelled future for its manager thread to trip over)
                    for process in list((getattr(own_pool, "_processes", None) or {}).values()):
                        process.terminate()
                    own_pool.shutdown(wait=True)
    return finished


def validate(model: Manipulator, frequencies_hz, inputs, outputs=None, executor=None,
             options: RunOptions | None = None, *, progress: bool = True, max_workers=None,
             **changes) -> ValidationResult:
    """Time-domain validation of the transfer matrix at discrete frequencies.

    Every (frequency, input) pair is an independent run of :func:`simulate`; all six
    outputs come from each run.

    Parameters
    ----------
    model : Manipulator
        The model description (ideal joints).
    frequencies_hz : array_like
        Frequencies (Hz), > 0.
    inputs : str, int or sequence
        Payload channels (body frame): ``Fx, Fy, Fz, Tx, Ty, Tz`` or 1-6.
    outputs : sequence, optional
        Base channels to report (``Fx ... Mz`` or 1-6); default all six.
    executor : concurrent.futures.Executor, dask Client, "serial" or None
        Where the runs execute. None: a local ``ProcessPoolExecutor`` on all cores
        (``max_workers``), shut down afterwards. Any object with ``submit(fn, arg)``
        returning futures with ``done()``/``result()`` works (a dask
        ``Client.get_executor()`` or the ``Client`` itself); ``"serial"`` runs in this
        process. Results do not depend on the executor.
    options : RunOptions, optional
        How each run is made (default: the paper's procedure).
    progress : bool
        Show a progress bar with ETA on stderr.
    max_workers : int, optional
        Size of the default pool (default: all cores).
    **changes
        Any :class:`RunOptions` field, e.g. ``rtol=1e-10``.

    Returns
    -------
    ValidationResult
        On Ctrl-C (KeyboardInterrupt) the finished points are kept and the result is
        marked ``complete=False``.
    """
    if not isinstance(model, Manipulator):
        raise ModelError(f"model: must be a Manipulator, got {type(model).__name__}")
    f = check_frequencies(frequencies_hz, "frequencies_hz")
    cols = _parse_channels(inputs, INPUTS, "inputs")
    rows = _parse_channels(outputs, OUTPUTS, "outputs")
    options = RunOptions.of(options, **changes)
    linear = linearize(model, joint_moments=options.joint_moments)
    # plan every point here, so that a bad value fails before any work is sent
    plans = {(k, j): options.plan(linear, fk, j) for k, fk in enumerate(f) for j in cols}
    tasks = [{"key": (k, j), "model": model, "frequency_hz": float(f[k]), "input": j,
              "options": options} for k in range(len(f)) for j in cols]
    # expected cost ~ number of steps: T * max(10 f, rate of the fastest mode)
    f_top = float(linear.natural_frequencies().max())
    cost = {t["key"]: plans[t["key"]].duration * max(10 * t["frequency_hz"], 20 * f_top)
            for t in tasks}
    H_time = np.full((len(f), 6, 6), np.nan + 0j)
    computed = np.zeros((len(f), 6), dtype=bool)
    info: dict = {}
    bar = Progress("validate", len(tasks), "points", work=sum(cost.values()),
                   enabled=bool(progress))
    bar.show()

    def collect(result):
        k, j = result["key"]
        H_time[k, :, j] = result["H"]
        computed[k, j] = True
        info[(k, j)] = {name: result[name] for name in
                        ("ramp_time", "duration", "transient_bound", "nfev", "wall_time")}
        bar.update(1, work=cost[(k, j)])

    complete = _execute(tasks, executor, max_workers, cost, collect, computed, bar)
    H_linear = linear.transfer_matrix(f).H
    return ValidationResult(frequency_hz=f, inputs=cols, outputs=rows, H_time=H_time,
                            H_linear=H_linear, computed=computed, complete=complete,
                            info=info, label=model.name, linear=linear, options=options)


def validation_records(model_or_result, frequencies_hz=None, entries=None, **kwargs) -> list:
    """The ``validation`` list of ``bode.json``: ``[{entry, frequency_hz, time_db, linear_db}]``.

    Parameters
    ----------
    model_or_result : Manipulator or ValidationResult
        A finished (possibly interrupted) result, or a model to validate now.
    frequencies_hz : array_like, optional
        Frequencies (Hz) when a model is given (e.g. ``np.geomspace(1, 1000, N)``).
    entries : sequence of (str, str), optional
        ``(output, input)`` signal names, e.g. ``("base_Fz", "payload_Fz")``; with a
        model, the runs cover their input columns (default: the diagonal).
    **kwargs
        Passed to :func:`validate` (executor, progress, ...).

    Returns
    -------
    list of dict
        Only finished points; ``validate(...).complete`` says whether all are there.
    """
    if isinstance(model_or_result, ValidationResult):
        return model_or_result.records(entries)
    if frequencies_hz is None:
        raise ModelError("frequencies_hz: required when a model is given")
    names = list(entries) if entries is not None else list(zip(_OUTPUT_NAMES, _INPUT_NAMES))
    pairs = entry_positions(names, _OUTPUT_NAMES, _INPUT_NAMES)
    result = validate(model_or_result, frequencies_hz, sorted({j for _, j in pairs}),
                      outputs=sorted({i for i, _ in pairs}), **kwargs)
    return result.records(names)
