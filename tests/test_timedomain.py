"""Time-domain validation: nonlinear equations, ramp, steady state, sweeps and executors."""

import concurrent.futures
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hexlin.errors import ModelError
from hexlin.symbolic import codegen
from conftest import PRESET_HEXAPODS
from hexlin.description.geometry import preset
from hexlin.engines import linearize
from hexlin.conventions import MOTIONS
from hexlin.description.model import Link, Manipulator, Payload, Strut
from hexlin.timedomain import (NonlinearModel, plan_run, ramped_sine, simulate,
                               steady_state, validate, validation_records)
from hexlin.timedomain.run import integrate

BCS = ("pin-slider", "pin-pin")
BACKENDS = (pytest.param("compiled", marks=pytest.mark.skipif(
    not codegen.numba_available(), reason="numba not installed")), "numpy")


def db(x):
    return 20 * np.log10(np.abs(x))


def random_model(seed, bc=None):
    """A random 7-link manipulator with a rotated, non-diagonal payload."""
    rng = np.random.default_rng(seed)
    links = []
    for i in range(7):
        azimuth = 2 * math.pi * (i + rng.uniform(-0.3, 0.3)) / 7
        pin = [0.25 * math.cos(azimuth), 0.25 * math.sin(azimuth), rng.uniform(-0.05, 0.08)]
        direction = [rng.normal(), rng.normal(), -abs(rng.normal()) - 0.8]
        strut = Strut(L=float(rng.uniform(0.15, 0.5)), k=float(rng.uniform(1e3, 1e4)),
                      c=float(rng.uniform(0, 20)), eta_t=float(rng.uniform(0.4, 1.0)),
                      m_t=float(rng.uniform(0.05, 1.0)), I_t=float(rng.uniform(1e-4, 5e-3)),
                      eta_b=float(rng.uniform(0, 0.5)), m_b=float(rng.uniform(0.05, 1.0)),
                      I_b=float(rng.uniform(1e-4, 5e-3)))
        links.append(Link(pin=pin, direction=direction, strut=strut,
                          bc=bc or BCS[int(rng.integers(2))]))
    inertia = np.diag(rng.uniform(0.3, 1.5, 3))
    inertia[0, 1] = inertia[1, 0] = 0.05
    payload = Payload(mass=float(rng.uniform(5, 50)), inertia=inertia.tolist(),
                      orientation=[0.7, -0.4, 1.9])
    return Manipulator(payload=payload, links=links, reference_point=[0.01, -0.02, -0.3],
                       name="random")


# --------------------------------------------------------------------------------------
# Equations of motion
# --------------------------------------------------------------------------------------

def _jacobian(model):
    f = lambda y: model.derivative(y[:, None], np.zeros((6, 1)))[:, 0]  # noqa: E731
    J, h = np.zeros((12, 12)), 1e-7
    for k in range(12):
        e = np.zeros(12)
        e[k] = h
        J[:, k] = (f(e) - f(-e)) / (2 * h)
    return J


@pytest.mark.slow
@pytest.mark.parametrize("bc", BCS)
@pytest.mark.parametrize("which", ["hexapod3", "bipod", "random"])
def test_linearisation_of_the_nonlinear_rhs_is_the_linear_model(which, bc):
    manipulator = random_model(3, bc) if which == "random" else preset(which).with_bc(bc)
    model, linear = NonlinearModel(manipulator), linearize(manipulator)
    T = model.linear_map()
    A_nonlinear = T @ _jacobian(model) @ np.linalg.inv(T)
    A, Bu, _, _ = linear._first_order(linear.Wq, linear.Wv, linear.Wa)
    free = [MOTIONS.index(c) for c in linear.coordinates]
    sel = free + [6 + i for i in free]
    assert np.abs(A_nonlinear[np.ix_(sel, sel)] - A).max() <= 1e-6 * np.abs(A).max()
    # the input map too: y' = ... + dy'/dw w
    g = lambda w: model.derivative(np.zeros((12, 1)), w[:, None])[:, 0]  # noqa: E731
    B_nonlinear = T @ np.array([g(e) for e in np.eye(6)]).T
    assert np.allclose(B_nonlinear[sel], Bu, rtol=1e-9, atol=1e-12 * np.abs(Bu).max())
    # locked coordinates never accelerate
    locked = [6 + i for i in range(6) if i not in free]
    assert np.abs(A_nonlinear[locked]).max(initial=0.0) < 1e-12


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("bc", BCS)
@pytest.mark.slow
def test_rhs_at_sub_nanometre_motions_is_the_linear_model(bc, backend):
    """At a 0.1 nm pin motion the nonlinear terms are 1e-10 of the linear ones, so the
    right-hand side must be the linear model's ``A y`` to that level: the pin
    displacements and the strut compression keep their digits (no ``R u^b - P_0`` or
    ``L - |L n - u|`` cancellation, which loses |P_0| / |u| ~ 1e9 of round-off here)."""
    manipulator = random_model(3, bc)  # rotated payload: R0 is not the identity
    model, linear = NonlinearModel(manipulator, backend=backend), linearize(manipulator)
    T = model.linear_map()
    A, _, _, _ = linear._first_order(linear.Wq, linear.Wv, linear.Wa)
    A_states = np.linalg.solve(T, A @ T)
    rng = np.random.default_rng(7)
    w_n = linear.natural_frequencies().max() * 2 * np.pi
    for _ in range(4):
        y = model.state_scales(1e-10, 1e-10 / manipulator.pin_radius, w_n) \
            * rng.normal(size=12)
        expected = A_states @ y
        got = model.rhs(0.0, y, lambda t: np.zeros(6))
        assert np.abs(got - expected).max() <= 1e-8 * np.abs(expected).max()
    assert np.array_equal(model.rhs(0.0, np.zeros(12), lambda t: np.zeros(6)), np.zeros(12))


@pytest.mark.slow
@pytest.mark.parametrize("which", ["hexapod2", "random"])
def test_single_state_rhs_equals_batched_equations(which):
    manipulator = random_model(5) if which == "random" else preset(which)
    model = NonlinearModel(manipulator)
    rng = np.random.default_rng(0)
    y, w = rng.normal(size=(12, 4)) * 0.05, rng.normal(size=(6, 4))
    batch = model.derivative(y, w)
    for s in range(4):
        single = model.rhs(0.0, y[:, s], lambda t: w[:, s])
        assert np.allclose(single, batch[:, s], rtol=1e-12, atol=1e-12 * np.abs(batch).max())


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("which, bc", [("hexapod1", "pin-slider"), ("bipod", "pin-pin")])
@pytest.mark.slow
def test_undamped_unforced_model_conserves_energy(which, bc, backend):
    from scipy.integrate import solve_ivp
    manipulator = preset(which).with_bc(bc)
    manipulator = dataclasses.replace(manipulator, links=tuple(
        dataclasses.replace(link, strut=dataclasses.replace(link.strut, c=0.0))
        for link in manipulator.links))
    model = NonlinearModel(manipulator, backend=backend)
    f_low = linearize(manipulator).natural_frequencies().min()
    # a finite displacement: 2 mm, 1 mm, 3 mm and 10 mrad about each axis (locks kept)
    q = np.array([2e-3, 1e-3, 3e-3, 1e-2, -1e-2, 1e-2])
    q[[MOTIONS.index(m) for m in manipulator.locked]] = 0.0
    y0 = model.state_from_linear(q, np.zeros(6))
    # a hundred periods of the slowest mode compiled; ten on the numpy path, whose
    # right-hand side is the compiled one to 1e-13 (test_compiled.py) and many times
    # slower (the drift, an integration error, grows with the run: ten periods hold
    # it to the same bound more tightly)
    t_end = (100 if backend == "compiled" else 10) / f_low
    sol = solve_ivp(model.rhs, (0, t_end), y0, method="DOP853", rtol=1e-10, atol=1e-13,
                    args=(lambda t: np.zeros(6),), t_eval=np.linspace(0, t_end, 2001))
    assert sol.success
    energy = model.energy(sol.y)
    drift = np.abs(energy - energy[0]).max() / energy[0]
    assert drift < 1e-6, drift
    # the motion is not trivial: the payload swings through its whole range
    assert energy[0] > 0 and np.ptp(sol.y[0]) > 1e-3


@pytest.mark.parametrize("t_eval", [
    np.arange(64) / 64 + 2.0, np.concatenate([[0.0, 0.01], 3.0 - np.geomspace(0.5, 1e-4, 40)])])
def test_lsoda_driver_gives_the_states_of_solve_ivp_bit_for_bit(t_eval):
    # a forced oscillator beside a stiff mode: LSODA switches to BDF (Jacobians) on the
    # way; samples at t = 0, several per step, and in the last step (clipped to T)
    def fun(t, y):
        return np.array([y[1], -40.0 * y[0] - 0.3 * y[1] + math.sin(7.0 * t),
                         -2e4 * (y[2] - math.cos(3.0 * t))])

    T, y0, atol = 3.0, np.array([0.0, 0.1, 1.0]), 1e-9 * np.array([0.03, 0.2, 1.0])
    sol = solve_ivp(fun, (0.0, T), y0, method="LSODA", t_eval=t_eval, rtol=1e-9, atol=atol,
                    max_step=0.05)
    y, nfev, message = integrate(fun, y0, T, t_eval, "LSODA", 1e-9, atol, 0.05)
    assert sol.success and sol.njev > 0 and message is None
    assert np.array_equal(y, sol.y)
    assert 0 < nfev <= sol.nfev
    # any other method is solve_ivp's
    y, _, message = integrate(fun, y0, T, t_eval, "Radau", 1e-6, 1e-9, 0.05)
    assert message is None and np.array_equal(y, solve_ivp(
        fun, (0.0, T), y0, method="Radau", t_eval=t_eval, rtol=1e-6, atol=1e-9,
        max_step=0.05).y)


# --------------------------------------------------------------------------------------
# Excitation and steady state
# --------------------------------------------------------------------------------------

def test_ramped_sine_is_the_paper_excitation():
    f, tr = 0.8, 59.1
    t = np.array([0.0, tr / 2, tr, tr + 0.3, 100.0])
    expected = np.array([0.0, 0.5 * math.sin(2 * math.pi * f * tr / 2),
                         math.sin(2 * math.pi * f * tr), math.sin(2 * math.pi * f * (tr + 0.3)),
                         math.sin(2 * math.pi * f * 100.0)])
    assert np.allclose(ramped_sine(t, f, tr), expected, atol=1e-15)
    # smooth: the envelope's slope vanishes at 0 and t_r
    eps = 1e-6
    assert abs(ramped_sine(tr - eps, f, tr) - math.sin(2 * math.pi * f * (tr - eps))) < 1e-9


def test_least_squares_steady_state_equals_dft_on_whole_periods():
    f, spp, periods = 7.3, 32, 5
    t = 11.0 / f + np.arange(spp * periods) / (spp * f)   # whole periods, uniform samples
    w = 2 * np.pi * f
    H = 0.37 * np.exp(1j * 0.9)
    signal = (1.5 + np.imag(H * np.exp(1j * w * t)) + 0.2 * np.sin(2 * w * t + 0.3)
              + 0.05 * np.cos(5 * w * t))
    phasor, offset, _ = steady_state(t, signal, f)
    # DFT bin of the fundamental (bin number = number of periods): X_K = N H e^{iwt0}/(2i)
    spectrum = np.fft.rfft(signal) / len(t)
    dft = 2j * spectrum[periods] * np.exp(-1j * w * t[0])
    assert abs(phasor - H) < 1e-13 and abs(offset - 1.5) < 1e-13
    assert abs(dft - H) < 1e-13
    assert abs(phasor - dft) < 1e-13
    # a slow decaying transient: the plain fit (= DFT) is spoiled, the detrended one not
    slow = 0.3 * np.exp(-0.2 * t) * np.cos(2 * np.pi * 0.1 * t)
    plain, _, _ = steady_state(t, signal + slow, f)
    detrended, _, _ = steady_state(t, signal + slow, f, detrend=2)
    assert abs(plain - H) > 1e-2 * abs(H) and abs(detrended - H) < 1e-3 * abs(H)
    assert abs(detrended - H) < abs(plain - H) / 20
    # with the harmonics in the basis the detrended fit still recovers a periodic signal
    assert abs(steady_state(t, signal, f, detrend=2, harmonics=5)[0] - H) < 1e-12


def test_automatic_plan_bounds_the_transient():
    linear = linearize(preset("hexapod3"))
    plans = [plan_run(linear, f, 1) for f in (1.0, 100.0, 1000.0)]
    assert all(p.transient_bound <= 1e-4 and p.automatic for p in plans)
    # near the modes the run lasts many periods of the slowest mode; at 1 kHz less than one
    slowest = 1 / linearize(preset("hexapod3")).natural_frequencies().min()
    assert plans[0].duration > 10 * slowest and plans[2].duration < slowest
    fixed = plan_run(linear, 0.8, 1, ramp_time=59.1, duration=180.0)
    assert (fixed.ramp_time, fixed.duration, fixed.automatic) == (59.1, 180.0, False)
    with pytest.raises(ModelError, match="duration"):
        plan_run(linear, 0.8, 1, ramp_time=59.1, duration=59.5)


@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_plans_do_not_depend_on_the_last_bits_of_the_model(name):
    """The symmetric hexapods have repeated eigenvalues, whose eigenvectors ``eig`` picks
    from round-off: the plan (ramp, run length, bound) must not follow that choice."""
    import dataclasses

    model = preset(name)
    nudged = dataclasses.replace(model, links=tuple(
        dataclasses.replace(link, direction=np.nextafter(link.direction, 0.0))
        for link in model.links))
    assert not np.array_equal(nudged.links[0].direction, model.links[0].direction)
    a, b = linearize(model), linearize(nudged)
    for f in (1.0, 3.3, 31.6):
        for j in range(6):
            p, q = plan_run(a, f, j), plan_run(b, f, j)
            assert (p.ramp_time, p.duration) == (q.ramp_time, q.duration), (f, j, p, q)
            assert abs(p.transient_bound - q.transient_bound) <= 1e-6 * p.transient_bound


@pytest.mark.parametrize("bc", BCS)
def test_plan_bound_is_the_transient_bound_of_its_window(bc):
    """The plan's bound (the outputs' and states' transients summed over the modes in
    one pass over the (ramp, delay) grid) equals the public ``transient_bound`` at the
    chosen ramp and window, each output over its reference amplitude."""
    from hexlin.timedomain import planning

    linear = linearize(preset("hexapod1").with_bc(bc))
    for f, j in ((0.9, 0), (10.0, 4), (250.0, 2)):
        plan = plan_run(linear, f, j)
        delay = plan.duration - plan.fit_periods / f - plan.ramp_time
        rejection = planning.fit_rejection(linear, f, plan.fit_periods, 32, 2,
                                           planning._HARMONICS)
        outputs = planning.transient_bound(linear, f, j, plan.ramp_time, delay, rejection)
        states = planning.transient_bound(linear, f, j, plan.ramp_time, delay, states=True)
        expected = max((outputs / planning.reference_amplitudes(linear, f, j)).max(),
                       (states / planning._reference_states(linear, f, j)).max() * 1e-2)
        assert plan.transient_bound == pytest.approx(expected, rel=1e-12)
        assert plan.transient_bound <= 1e-4


# --------------------------------------------------------------------------------------
# Time domain against the linear model
# --------------------------------------------------------------------------------------

# A representative subset (the full diagonal at many frequencies is in the benchmark):
# every hexapod and BC at 1 Hz, ~32 Hz and 1 kHz; each run gives a whole column, so the
# input cycles through the six channels across the two BCs of a hexapod.
AGREEMENT_FREQUENCIES = (1.0, 31.6, 1000.0)


@pytest.fixture(scope="module")
def agreement_results():
    results = {}
    with concurrent.futures.ProcessPoolExecutor() as pool:
        futures = {}
        for h, name in enumerate(("hexapod1", "hexapod2", "hexapod3")):
            for b, bc in enumerate(BCS):
                model = preset(name).with_bc(bc)
                for k, f in enumerate(AGREEMENT_FREQUENCIES):
                    j = (3 * b + k + h) % 6
                    futures[(name, bc, f, j)] = pool.submit(simulate, model, f, j + 1)
        for key, future in futures.items():
            results[key] = future.result()
    return results


@pytest.mark.slow
def test_time_domain_agrees_with_linear_model(agreement_results):
    worst_diag = worst_off = 0.0
    for (name, bc, f, j), run in agreement_results.items():
        H = linearize(preset(name).with_bc(bc)).transfer_matrix([f]).H[0, :, j]
        diag = abs(db(run.H[j]) - db(H[j]))
        worst_diag = max(worst_diag, diag)
        assert diag < 0.1, (name, bc, f, j, diag)
        # the largest off-diagonal entry of the column (forces and moments apart)
        for rows in ((0, 1, 2), (3, 4, 5)):
            rows = [i for i in rows if i != j]
            i = max(rows, key=lambda r: abs(H[r]))
            if abs(H[i]) > 1e-6 * abs(H[j]):
                off = abs(db(run.H[i]) - db(H[i]))
                worst_off = max(worst_off, off)
                assert off < 0.1, (name, bc, f, j, i, off)
    assert worst_diag < 1e-2  # in fact far better than the 0.1 dB asked for


@pytest.mark.slow  # the fixture's 18 runs use the compiled kernels
def test_entries_zero_by_symmetry_vanish(agreement_results):
    checked = 0
    for (name, bc, f, j), run in agreement_results.items():
        H = linearize(preset(name).with_bc(bc)).transfer_matrix([f]).H[0, :, j]
        for i in range(6):
            if i != j and abs(H[i]) < 1e-9 * abs(H[j]):   # zero by symmetry
                assert db(run.H[i]) < db(run.H[j]) - 100, (name, bc, f, i, j)
                checked += 1
    assert checked > 20


@pytest.mark.slow  # 44-48 s: three compiled (numba) runs, the loop's first kernel
def test_small_amplitude_is_linear_and_large_amplitude_is_not():
    """Torsion of Hexapod 1 about z: the pins swing on circles, so the struts shorten by
    ``r theta^2 / 2``: a quadratic nonlinearity that sends a vertical force at 2 f
    (absent from the linear model, growing as the amplitude squared) and shifts the
    fundamental of H_66 in proportion to the amplitude squared."""
    model, f = preset("hexapod1"), 20.0
    H_lin = linearize(model).transfer_matrix([f]).H[0, :, 5]
    runs = {A: simulate(model, f, "Tz", amplitude=A) for A in (1.0, 400.0, 800.0)}
    small = runs[1.0]
    assert abs(db(small.H[5]) - db(H_lin[5])) < 1e-3
    second = {A: abs(steady_state(r.t, r.outputs[2], 2 * f)[0]) for A, r in runs.items()}
    assert second[1.0] < 1e-3 * abs(small.H[5])
    assert second[400.0] / second[1.0] == pytest.approx(400.0 ** 2, rel=0.02)
    assert second[800.0] / second[400.0] == pytest.approx(4.0, rel=0.02)
    # the rotation angle at 800 N m is about 0.07 rad; H_66 moves by about 0.05 dB
    assert abs(runs[800.0].y[3]).max() > 0.05
    shift = {A: abs(runs[A].H[5] / H_lin[5] - 1) for A in (400.0, 800.0)}
    assert shift[400.0] > 1e-3
    assert shift[800.0] / shift[400.0] == pytest.approx(4.0, rel=0.05)


def test_unit_torque_at_resonance_is_nonlinear_and_default_amplitude_is_not():
    """Hexapod 1 at 2.07 Hz (near its 2.17 Hz rocking mode): 1 N m turns the payload by
    ~40 mrad and H_44 moves by ~0.1 dB (as the amplitude squared); the automatic
    amplitude (10 um pin motion) reproduces the linear model."""
    model, f = preset("hexapod1"), float(np.geomspace(1, 1000, 20)[2])
    H = linearize(model).transfer_matrix([f]).H[0, 3, 3]
    # the deviation at 0.1 N m is ~1e-3 dB: the runs' transient must be far below that
    # (accuracy 1e-7 of the amplitude: 1e-6 dB), not at the default 1e-4 (1e-3 dB)
    unit = simulate(model, f, "Tx", amplitude=1.0, accuracy=1e-7)
    tenth = simulate(model, f, "Tx", amplitude=0.1, accuracy=1e-7)
    auto = simulate(model, f, "Tx")
    assert abs(unit.y[3:6]).max() > 0.03
    deviation = {A: db(run.H[3]) - db(H) for A, run in ((1.0, unit), (0.1, tenth))}
    assert 0.05 < deviation[1.0] < 0.3
    assert deviation[1.0] / deviation[0.1] == pytest.approx(100, rel=0.1)
    assert auto.amplitude < 1e-2 and abs(db(auto.H[3]) - db(H)) < 1e-4


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.slow
def test_fig10_hexapod3_y_to_y_at_0p8_hz(backend):
    """The paper quotes 2.87 dB; hexlin's integrator and linear model agree elsewhere."""
    model = preset("hexapod3")
    run = simulate(model, 0.8, "Fy", amplitude=1.0, ramp_time=59.1, duration=180.0,
                   backend=backend)
    linear_db = float(db(linearize(model).transfer_matrix([0.8]).H[0, 1, 1]))
    time_db = float(db(run.H[1]))
    print(f"Fig. 10: time domain {time_db:.4f} dB, linear {linear_db:.4f} dB, paper 2.87 dB")
    assert abs(time_db - linear_db) < 1e-3
    assert linear_db == pytest.approx(2.35, abs=0.05)


# --------------------------------------------------------------------------------------
# Sweeps, executors, interruption, records
# --------------------------------------------------------------------------------------

SWEEP = dict(frequencies_hz=[200.0, 1000.0], inputs=["Fx", "Tz"])


def _sweep(executor, **kwargs):
    return validate(preset("hexapod2"), executor=executor, progress=False, **SWEEP, **kwargs)


@pytest.fixture(scope="module")
def reference_sweep():
    return _sweep(None)


def test_sweep_is_identical_on_every_executor(reference_sweep):
    assert reference_sweep.complete and reference_sweep.computed[:, [0, 5]].all()
    with concurrent.futures.ProcessPoolExecutor(max_workers=1) as pool:
        one = _sweep(pool)
    serial = _sweep("serial")
    for other in (one, serial):
        assert np.array_equal(other.H_time, reference_sweep.H_time, equal_nan=True)
    assert np.abs(reference_sweep.difference_db()[:, [0, 5], [0, 5]]).max() < 0.01


@pytest.mark.slow
def test_sweep_on_dask_local_cluster(reference_sweep):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        via_client = _sweep(client)
        via_executor = _sweep(client.get_executor())
    for result in (via_client, via_executor):
        assert np.array_equal(result.H_time, reference_sweep.H_time, equal_nan=True)


class _InterruptingExecutor:
    """Runs tasks in-process; the user presses Ctrl-C after ``after`` results."""

    def __init__(self, after):
        self.after, self.polls, self.pressed = after, 0, False

    def submit(self, fn, arg):
        return _LazyFuture(self, fn, arg)


class _LazyFuture:
    def __init__(self, owner, fn, arg):
        self.owner, self.fn, self.arg, self._result = owner, fn, arg, None

    def done(self):
        if self._result is None and not self.owner.pressed:
            if self.owner.polls >= self.owner.after:
                self.owner.pressed = True   # the signal arrives once
                raise KeyboardInterrupt
            self.owner.polls += 1
            self._result = self.fn(self.arg)
        return self._result is not None

    def result(self):
        return self._result

    def cancel(self):
        return True

    def cancelled(self):
        return False


def test_ctrl_c_keeps_finished_points(capsys):
    result = validate(preset("hexapod2"), [300.0, 1000.0], ["Fz"],
                      executor=_InterruptingExecutor(after=1), progress=True)
    assert not result.complete
    assert result.computed[:, 2].sum() == 1
    records = result.records([("base_Fz", "payload_Fz")])
    assert len(records) == 1 and set(records[0]) == {"entry", "frequency_hz", "time_db",
                                                      "linear_db", "noise_floor"}
    err = capsys.readouterr().err
    assert "ETA" in err and "interrupted" in err


def test_records_and_plot(reference_sweep):
    records = validation_records(reference_sweep, entries=[
        ("base_Fx", "payload_Fx"), ("base_Mz", "payload_Tz"), ("base_Mz", "payload_Fx")])
    assert [r["entry"] for r in records] == ["H11", "H11", "H66", "H66", "H61", "H61"]
    for r in records[:4]:
        assert abs(r["time_db"] - r["linear_db"]) < 0.01
    diagonal = [("base_Fx", "payload_Fx"), ("base_Mz", "payload_Tz")]
    fig = reference_sweep.plot(entries=diagonal)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 4  # magnitude and phase of each entry (issue 26 item 6)
    assert [ax.get_ylabel() for ax in axes].count("Phase (deg)") == 2
    assert len([ax for ax in reference_sweep.plot(entries=diagonal, phase=False).axes
                if ax.get_visible()]) == 2
    assert fig.axes[0].get_xscale() == "log"


def test_bad_input_is_a_model_error():
    model = preset("hexapod1")
    with pytest.raises(ModelError, match="inputs: unknown channel 'Fw'"):
        validate(model, [1.0], ["Fw"], executor="serial")
    with pytest.raises(ModelError, match="frequencies_hz"):
        validate(model, [-1.0], ["Fx"], executor="serial")
    with pytest.raises(ModelError, match="amplitude"):
        simulate(model, 10.0, "Fx", amplitude=0.0)
    with pytest.raises(ModelError, match="amplitude"):
        validate(model, [10.0], "Fx", amplitude=-1.0, executor="serial")
    with pytest.raises(ModelError, match="entries"):
        validation_records(model, [1.0], entries=["H11"])  # names, not the paper's H_ij
    with pytest.raises(ModelError, match="input: 'payload_Tw' is not one of"):
        validation_records(model, [1.0], entries=[("base_Fx", "payload_Tw")])
    with pytest.raises(ModelError, match="ramp_time"):
        simulate(model, 10.0, "Fx", ramp_time=-1.0)
