"""Microvibration budget (issue 13): physics checks of hexlin.budget.

Each test compares the frequency-domain budget with an independent computation: the
time domain through the model's StateSpace (Parseval, harmonics), the wrench moved by
hand (equivalent wrench), H S H^H by hand (cross-spectra), and limits (hard mount below
the first mode, the damper's -20 dB/dec for massless pin-slider struts).
"""

import dataclasses

import numpy as np
import pytest
import scipy.signal

from hexlin.budget import budget, spectra
from hexlin.budget.sources import BroadbandSource, sources_from_dict, wheel_frame
from hexlin.description.geometry import preset
from hexlin.conventions import OUTPUTS
from hexlin.engines import linearize
from hexlin.errors import ModelError
from hexlin.kinematics import transport
from hexlin.timedomain import steady_state


@pytest.fixture(scope="module")
def hexapod2():
    return linearize(preset("hexapod2"))


def asd_source(levels, band, name="noise", position=(0.0, 0.0, 0.0)):
    """A flat, uncorrelated ASD source (levels per payload input, N/sqrt(Hz))."""
    f = np.array(band, dtype=float)
    S = np.zeros((2, 6, 6), dtype=complex)
    for k, level in levels.items():
        S[:, k, k] = level ** 2
    return BroadbandSource(name=name, kind="asd", parts=((f, S),), position=np.array(position))


def wheel(position, speeds_rpm, **components):
    entry = {"kind": "wheel", "name": "w", "position": list(position), "axis": [0.3, -0.2, 1.0],
             "speeds_rpm": list(speeds_rpm), "coefficient_speed_unit": "rad/s"}
    entry.update(components)
    return sources_from_dict({"sources": [entry]})[0]


# ----------------------------------------------------------------------------------
# Parseval against the time domain
# ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_parseval_against_time_domain(hexapod2):
    """A random realisation of the ASD through the StateSpace: RMS within 3 %, Welch ASD
    within 1 dB of the frequency-domain result over the band.

    The noise is a random-phase realisation (fixed seed): every FFT bin has exactly the
    ASD's amplitude and a uniformly random phase, so the check tests the chain (scaling,
    H, integration) rather than the chi-square scatter of one periodogram. It is periodic
    (period 16 s); three periods are simulated and the last one is used, by when the
    payload modes (2.5 Hz, damping ratio ~1 %, time constant ~6 s) have decayed.
    """
    band = (10.0, 400.0)
    levels = {0: 0.01, 5: 0.002}  # Fx and Tz, N/sqrt(Hz) and N m/sqrt(Hz)
    result = budget(hexapod2, [asd_source(levels, band)], band_hz=band, points=4000).results[0]
    fs, period = 4000.0, 16.0
    n = int(fs * period)
    rng = np.random.default_rng(1)
    fk = np.fft.rfftfreq(n, 1 / fs)
    u = np.zeros((n, 6))
    for k, level in levels.items():
        psd = np.where((fk >= band[0]) & (fk <= band[1]), level ** 2, 0.0)
        u[:, k] = np.fft.irfft(np.sqrt(psd * fs * n / 2) * np.exp(2j * np.pi * rng.random(fk.size)),
                               n=n)
    assert np.sqrt(np.mean(u[:, 0] ** 2)) == pytest.approx(0.01 * np.sqrt(390.0), rel=1e-3)
    ss = hexapod2.state_space()
    t = np.arange(3 * n) / fs
    _, y, _ = scipy.signal.lsim((ss.A, ss.B, ss.C, ss.D), np.tile(u, (3, 1)), t)
    y = y[-n:]
    for k, axis in ((0, "Fx"), (4, "My"), (5, "Mz")):
        rms = np.sqrt(np.mean(y[:, k] ** 2))
        assert rms == pytest.approx(result.band_rms[axis], rel=0.03), axis
        fw, pw = scipy.signal.welch(y[:, k], fs=fs, nperseg=1024)
        inside = (fw >= band[0] + 2 * fs / 1024) & (fw <= band[1] - 2 * fs / 1024)
        computed = np.interp(fw[inside], result.frequency_hz, result.asd[:, k])
        error_db = 10 * np.log10(pw[inside]) - 20 * np.log10(computed)
        assert np.abs(error_db).max() < 1.0, (axis, np.abs(error_db).max())
    # the cumulative RMS ends at the band RMS (band = grid)
    assert result.cumulative_rms[-1, 0] == pytest.approx(result.band_rms["Fx"], rel=1e-9)


# ----------------------------------------------------------------------------------
# Harmonics against the time domain
# ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_harmonics_against_time_domain(hexapod2):
    """One wheel speed, four harmonics (radial and axial force and torque) off the CM:
    the StateSpace simulation fitted by the validator's steady_state gives each
    harmonic's transmitted amplitude within 0.1 dB of the waterfall."""
    r = np.array([0.08, -0.05, 0.04])
    coef = {"radial_force": [[1.0, 2e-7]], "axial_force": [[2.0, 5e-8]],
            "radial_torque": [[3.0, 1e-8]], "axial_torque": [[4.0, 4e-9]]}
    src = wheel(r, [3000.0], **coef)
    f, amp, _ = spectra.waterfall(hexapod2, src)
    omega = 3000.0 * 2 * np.pi / 60  # rad/s, 50 rev/s
    # 80 s: the payload modes (time constant ~6 s) decay to ~1e-6 of their start-up
    # transient, which would otherwise leak into the smallest lines
    fs, duration = 10000.0, 80.0
    t = np.arange(int(fs * duration)) / fs
    a, u, v = wheel_frame([0.3, -0.2, 1.0])
    # the physical signals, written independently of the complex-amplitude convention
    force, torque = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    for h, c, kind in ((1.0, 2e-7, "rf"), (2.0, 5e-8, "af"), (3.0, 1e-8, "rt"), (4.0, 4e-9, "at")):
        phase = h * omega * t
        radial = np.outer(np.cos(phase), u) + np.outer(np.sin(phase), v)
        axial = np.outer(np.cos(phase), a)
        value = c * omega ** 2 * (radial if kind[0] == "r" else axial)
        if kind[1] == "f":
            force += value
        else:
            torque += value
    wrench = np.hstack([force, torque + np.cross(r, force)])
    ss = hexapod2.state_space()
    _, y, _ = scipy.signal.lsim((ss.A, ss.B, ss.C, ss.D), wrench, t)
    window = t >= duration - 1.0  # 50 whole periods of the 50 Hz fundamental
    worst = 0.0
    for i, h in enumerate((1.0, 2.0, 3.0, 4.0)):
        phasor, _, _ = steady_state(t[window], y[window].T, h * omega / (2 * np.pi))
        measured = np.abs(phasor)
        for k, axis in enumerate(OUTPUTS):
            if amp[0, i, k] < 1e-6 * amp[0, i].max():
                continue
            error = 20 * np.log10(measured[k] / amp[0, i, k])
            worst = max(worst, abs(error))
            assert abs(error) < 0.1, (h, axis, error)
    print("harmonics worst dB", worst)
    assert f[0].tolist() == pytest.approx([50.0, 100.0, 150.0, 200.0])


# ----------------------------------------------------------------------------------
# Equivalent wrench
# ----------------------------------------------------------------------------------

def test_force_off_the_cm_equals_force_plus_moment_at_the_cm(hexapod2):
    r = np.array([0.12, -0.07, 0.09])
    speeds = np.linspace(100.0, 6000.0, 7)
    off = wheel(r, speeds, radial_force=[[1.0, 3e-7], [2.7, 1e-8]])
    at_cm = wheel([0.0, 0.0, 0.0], speeds, radial_force=[[1.0, 3e-7], [2.7, 1e-8]])
    f = off.line_frequencies_hz()
    H = spectra.transfer_on(hexapod2, f)
    F = at_cm.line_wrenches()[..., :3]               # force at the CM, same amplitude
    moved = np.concatenate([F, np.cross(r, F)], axis=-1)
    expected = np.einsum("kiab,kib->kia", H, moved)
    got = spectra.line_response(H, off.line_wrenches())
    assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))
    _, amp, _ = spectra.waterfall(hexapod2, off)
    assert np.max(np.abs(amp - np.abs(expected))) <= 1e-12 * np.max(np.abs(expected))
    # and the moment really matters: without r x F the result differs
    bare = np.einsum("kiab,kib->kia", H, np.concatenate([F, 0 * F], axis=-1))
    assert np.max(np.abs(got - bare)) > 1e-3 * np.max(np.abs(expected))


def test_broadband_source_off_the_cm_is_transported():
    r = np.array([0.1, 0.2, -0.05])
    src = asd_source({0: 1.0, 1: 0.5}, (1.0, 100.0), position=r)
    S = src.csd([10.0])[0]
    T = transport(r).T
    S0 = np.diag([1.0, 0.25, 0, 0, 0, 0]).astype(complex)
    assert np.allclose(S, T @ S0 @ T.T, atol=1e-15)
    assert abs(S[5, 0]) > 0  # Tz correlated with Fx through r x F


# ----------------------------------------------------------------------------------
# Cross-spectra
# ----------------------------------------------------------------------------------

def test_output_csd_hermitian_psd_and_diagonal_matches_per_axis(hexapod2):
    f = np.logspace(0, 3, 300)
    H = hexapod2.transfer_matrix(f).H
    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6)) + 1j * rng.standard_normal((6, 6))
    S_in = np.broadcast_to(A @ A.conj().T, (len(f), 6, 6))   # correlated input
    S_out = spectra.output_csd(H, S_in)
    scale = np.abs(S_out).max(axis=(1, 2))
    herm = np.abs(S_out - np.conj(np.swapaxes(S_out, 1, 2))).max(axis=(1, 2))
    assert np.all(herm <= 1e-12 * scale)
    eig = np.linalg.eigvalsh(0.5 * (S_out + np.conj(np.swapaxes(S_out, 1, 2))))
    assert np.all(eig >= -1e-10 * scale[:, None])
    # uncorrelated axes: diagonal = sum_j |H_ij|^2 S_jj, per axis
    levels = {0: 0.3, 2: 0.1, 3: 0.02, 5: 0.05}
    result = budget(hexapod2, [asd_source(levels, (1.0, 1000.0))], points=300).results[0]
    Hr = hexapod2.transfer_matrix(result.frequency_hz).H
    per_axis = sum(np.abs(Hr[:, :, j]) ** 2 * lev ** 2 for j, lev in levels.items())
    assert np.allclose(result.asd ** 2, per_axis, rtol=1e-10, atol=0)
    assert np.allclose(np.real(np.einsum("fii->fi", result.csd)), per_axis, rtol=1e-10)


# ----------------------------------------------------------------------------------
# Limits
# ----------------------------------------------------------------------------------

def test_hard_mount_is_the_zero_frequency_limit_of_H(hexapod2):
    H0 = hexapod2.transfer_matrix([1e-5]).H[0]
    assert np.allclose(H0, spectra.hard_mount_matrix(hexapod2.manipulator), atol=1e-6)
    # a rotated payload: body-frame inputs, space-frame outputs about G
    m = preset("hexapod2")
    m = dataclasses.replace(m, payload=dataclasses.replace(m.payload, orientation=(0.3, 0.2, 0.1)))
    H0 = linearize(m).transfer_matrix([1e-5]).H[0]
    hard = spectra.hard_mount_matrix(m)
    assert not np.allclose(hard[:3, :3], np.eye(3))
    assert np.allclose(H0, hard, atol=1e-6)


def test_insertion_loss_tends_to_zero_below_the_first_mode(hexapod2):
    f1 = hexapod2.natural_frequencies()[0]
    src = asd_source({0: 1.0, 1: 1.0, 2: 1.0, 3: 0.1, 4: 0.1, 5: 0.1}, (1e-4, 10.0))
    result = budget(hexapod2, [src], band_hz=(1e-3, 0.3 * f1), points=200).results[0]
    il = result.insertion_loss_db
    low = result.frequency_hz < 0.01 * f1
    assert np.abs(il[low]).max() < 1e-3
    # tends to 0: |IL| decreases towards low frequency, and is not ~0 near the mode
    assert np.abs(il[0]).max() < np.abs(il[-1]).max()
    wheel_src = wheel([0.1, 0, 0.05], [0.1, 1.0], radial_force=[[1.0, 1e-7]])
    _, amp, hard = spectra.waterfall(hexapod2, wheel_src)
    assert np.abs(spectra.insertion_loss_db(hard, amp)).max() < 1e-2
    # well above the modes the isolator attenuates (least for the pin-slider moments,
    # which keep a plateau from the planar joints' couples)
    high = budget(hexapod2, [src.__class__(name="hf", kind="asd", parts=(
        (np.array([50.0, 500.0]), src.parts[0][1]),))], band_hz=(50.0, 500.0), points=50)
    assert min(high.results[0].insertion_loss_band_db.values()) > 10


def _slope_db_per_decade(f, asd, lo, hi):
    sel = (f >= lo) & (f <= hi)
    return np.polyfit(np.log10(f[sel]), 20 * np.log10(asd[sel]), 1)[0]


def test_massless_pin_slider_rolls_off_at_the_damper_slope():
    """Massless struts, pin-slider: well above the modes and above the spring/damper
    corner k / (2 pi c) ~ 110 Hz the base force is c v with v = F / (m s), so a flat
    input ASD gives -20 dB/dec; real pin-pin struts plateau instead."""
    band = (1.0, 1e4)
    flat = asd_source({0: 1.0, 2: 1.0}, band)
    m = preset("hexapod2")
    ideal = budget(m.massless().with_bc("pin-slider"), [flat], band_hz=band,
                   points=400).results[0]
    for k in (0, 2):
        slope = _slope_db_per_decade(ideal.frequency_hz, ideal.asd[:, k], 2000.0, 1e4)
        assert slope == pytest.approx(-20.0, abs=0.2), (OUTPUTS[k], slope)
        # below the corner the spring adds to the roll-off
        assert _slope_db_per_decade(ideal.frequency_hz, ideal.asd[:, k], 20.0, 60.0) < -25
    real = budget(m.with_bc("pin-pin"), [flat], points=400).results[0]
    assert _slope_db_per_decade(real.frequency_hz, real.asd[:, 0], 300.0, 1000.0) > -5.0


# ----------------------------------------------------------------------------------
# Units and bookkeeping
# ----------------------------------------------------------------------------------

def test_band_rms_of_a_line_is_amplitude_over_root_two(hexapod2):
    src = sources_from_dict({"sources": [{"kind": "tonal", "fundamental_hz": 30.0,
                                          "harmonics": [{"order": 1, "force": [0.0, 0.0, 2.0]}]}]})
    result = budget(hexapod2, src).results[0]
    amp = result.tonals[0].amplitude[0]
    assert result.band_rms["Fz"] == pytest.approx(amp[2] / np.sqrt(2), rel=1e-12)
    assert result.band_rms_hard["Fz"] == pytest.approx(2.0 / np.sqrt(2), rel=1e-12)


def test_wheel_coefficient_units():
    base = {"kind": "wheel", "axis": [0, 0, 1], "speeds_rpm": [3000.0]}
    rad = sources_from_dict({"sources": [dict(base, radial_force=[[1.0, 1e-7]])]})[0]
    c_rpm = 1e-7 * (60 / (2 * np.pi)) ** -2  # N/rpm^2
    rpm = sources_from_dict({"sources": [dict(base, radial_force=[[1.0, c_rpm]],
                                              coefficient_speed_unit="rpm")]})[0]
    w = 3000.0 * 2 * np.pi / 60
    assert np.allclose(rad.line_wrenches(), rpm.line_wrenches(), rtol=1e-12)
    # radial amplitude C Omega^2 on each of two orthogonal directions in quadrature
    F = rad.line_wrenches()[0, 0, :3]
    assert np.linalg.norm(F.real) == pytest.approx(1e-7 * w ** 2)
    assert np.linalg.norm(F.imag) == pytest.approx(1e-7 * w ** 2)
    assert abs(np.dot(F.real, F.imag)) < 1e-20
    assert rad.line_frequencies_hz()[0, 0] == pytest.approx(50.0)


def test_waterfall_envelope_and_peaks_name_harmonic_and_mode(hexapod2):
    src = wheel([0.1, 0, 0.05], np.linspace(0.0, 6000.0, 301),
                radial_force=[[1.0, 2e-7], [2.0, 1e-8]])
    result = budget(hexapod2, [src]).results[0]
    w = result.waterfalls[0]
    peak = w.peaks["Fx"]
    assert peak["harmonic"] in (1.0, 2.0) and peak["component"] == "radial_force"
    assert peak["nearest_mode"]["mode"] is not None
    inside = (w.frequency_hz >= 1.0) & (w.frequency_hz <= 1000.0)
    assert peak["amplitude"] == pytest.approx(np.where(inside, w.amplitude[..., 0], 0).max())
    # the envelope interpolates between sweep speeds: never above the largest line
    assert 0.5 * peak["amplitude"] < result.envelope[:, 0].max() <= peak["amplitude"]
    assert w.amplitude[0].max() == 0.0  # the wheel at rest transmits nothing


def test_resonant_crossings_are_added_to_the_sweep(hexapod2):
    """A coarse sweep steps over a lightly damped mode; the crossing speeds are added."""
    src = wheel([0.1, 0, 0.05], np.linspace(0.0, 6000.0, 41), radial_force=[[1.0, 2e-7]])
    fine = budget(hexapod2, [src]).results[0].waterfalls[0]
    coarse = budget(hexapod2, [src], resonance_speeds=False).results[0].waterfalls[0]
    fn = hexapod2.natural_frequencies()
    assert set(np.round(60 * fn, 9)) <= set(np.round(fine.speeds_rpm, 9))
    assert fine.peaks["Fx"]["nearest_mode"]["near_resonance"]
    assert fine.peaks["Fx"]["speed_rpm"] == pytest.approx(
        60 * fine.peaks["Fx"]["nearest_mode"]["frequency_hz"])
    assert fine.peaks["Fx"]["amplitude"] > 1.2 * coarse.peaks["Fx"]["amplitude"]


def test_modal_line_evaluation_matches_transfer_matrix(hexapod2, monkeypatch):
    src = wheel([0.1, -0.03, 0.05], np.linspace(0.0, 6000.0, 50),
                radial_force=[[1.0, 2e-7], [3.3, 1e-8]], axial_torque=[[2.0, 1e-9]])
    f = src.line_frequencies_hz()
    expected = spectra.line_response(spectra.transfer_on(hexapod2, f), src.line_wrenches())
    unit = np.array([x.wrench for x in src.lines])
    omega2 = (src.speeds_rpm * 2 * np.pi / 60) ** 2
    got = spectra.response_to_lines(hexapod2, f, unit, omega2)
    assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))
    assert spectra.modal_form(hexapod2) is spectra.modal_form(hexapod2)  # once per model
    from hexlin.engines import linalg
    # force the fallback (every modal form reads the limit from linalg when it is built)
    monkeypatch.setattr(linalg, "MODAL_CONDITION_LIMIT", 0.0)
    fresh = linearize(preset("hexapod2"))  # a model whose form was not computed yet
    assert spectra.modal_form(fresh) is None
    fallback = spectra.response_to_lines(fresh, f, unit, omega2)
    assert np.max(np.abs(fallback - expected)) <= 1e-12 * np.max(np.abs(expected))


@pytest.mark.parametrize("c, pairs, real", [(100.0, 6, 0), (400.0, 2, 8), (3e4, 0, 12)])
def test_line_evaluation_with_real_and_paired_poles_matches_transfer_matrix(c, pairs, real):
    """Struts damped from light to overdamped: the oscillatory poles two at a time, the
    real ones one at a time, and both mixed, against ``H(f) w``."""
    from hexlin.design.batch import build, design_base

    lm = linearize(build(design_base("hexapod2"), {"strut.c": c, "strut.k": 2e3}))
    first, _, single = spectra._conjugate_pairs(spectra.modal_form(lm)[0])
    assert (len(first), len(single)) == (pairs, real)
    rng = np.random.default_rng(4)
    f = rng.uniform(0.1, 900.0, (30, 2))
    unit = rng.normal(size=(2, 6)) + 1j * rng.normal(size=(2, 6))
    expected = spectra.line_response(spectra.transfer_on(lm, f), unit[None].repeat(30, 0))
    got = spectra.response_to_lines(lm, f, unit)
    assert np.max(np.abs(got - expected)) <= 1e-11 * np.max(np.abs(expected))


def test_pair_reciprocals_compiled_are_the_array_operations_bit_for_bit(monkeypatch):
    """The compiled kernel, which a process takes once it has computed
    COMPILED_PAIRS_WORK reciprocals by array operations, gives the very same bits (so
    where a process switches never shows in a result); at a resonance and far off it."""
    from hexlin.symbolic.codegen import numba_available

    monkeypatch.setattr(spectra, "_KERNEL", [])
    monkeypatch.setattr(spectra, "_PAIRS_DONE", [0])
    assert spectra._reciprocal_kernel(10) is spectra._pair_reciprocals_numpy
    assert spectra._reciprocal_kernel(spectra.COMPILED_PAIRS_WORK) is not None
    compiled = spectra._KERNEL[0]
    if numba_available():
        assert compiled is not spectra._pair_reciprocals_numpy
    rng = np.random.default_rng(7)
    modulus = rng.uniform(1.0, 5e3, 9)
    sigma = -rng.uniform(1e-3, 0.3, 9) * modulus
    w = np.concatenate([modulus, rng.uniform(0.0, 1e4, 200)])
    a, b = np.empty((len(w), 18)), np.empty((len(w), 18))
    compiled(w, modulus, sigma, a)
    spectra._pair_reciprocals_numpy(w, modulus, sigma, b)
    assert np.array_equal(a, b)


def test_waterfall_equals_its_definition_and_reuses_the_modal_form(hexapod2, monkeypatch):
    """The waterfall (modal form cached per model, round-off dropped without a pass per
    speed for the hard-mounted lines) against ``|H(f) w|`` with drop_roundoff of its own,
    bit for bit on the hard-mounted part; the eigen-decomposition is done once per model."""
    src = wheel([0.1, -0.03, 0.05], np.linspace(0.0, 6000.0, 40),
                radial_force=[[1.0, 2e-7], [3.3, 1e-8]], axial_torque=[[2.0, 1e-9]])
    f, amp, hard = spectra.waterfall(hexapod2, src)
    omega2 = (src.speeds_rpm * (2 * np.pi / 60)) ** 2  # as the waterfall rounds it
    unit = np.array([x.wrench for x in src.lines])
    expected = spectra.drop_roundoff(np.abs(spectra.line_response(
        spectra.transfer_on(hexapod2, f), omega2[:, None, None] * unit[None])))
    assert np.array_equal(amp == 0, expected == 0)
    assert np.max(np.abs(amp - expected)) <= 1e-12 * np.max(expected)
    full = spectra.drop_roundoff(omega2[:, None, None] * np.abs(
        unit @ spectra.hard_mount_matrix(hexapod2.manipulator).T)[None])
    assert np.array_equal(hard, full)
    calls = []
    eig = np.linalg.eig
    monkeypatch.setattr(np.linalg, "eig", lambda A: calls.append(A.shape) or eig(A))
    spectra.waterfall(hexapod2, src)
    assert calls == []


def test_drop_roundoff_equals_its_definition():
    """Against the definition written plainly (zero the finite outputs at or below rtol
    times the largest of their line and group), with infs, nans and exact zeros mixed
    in: the same array, no negative zeros."""
    rng = np.random.default_rng(0)

    def reference(a, groups):
        a = np.array(a, dtype=float)
        start = 0
        for size in (groups or (a.shape[-1],)):
            part = a[..., start:start + size]
            start += size
            if size:
                top = part.max(axis=-1, keepdims=True)
                part[(part <= spectra.ROUNDOFF * top) & np.isfinite(part)] = 0.0
        return a

    for _ in range(50):
        a = np.abs(rng.standard_normal((7, 5, 9))) * 10.0 ** rng.integers(-14, 0, (7, 5, 9))
        u = rng.random(a.shape)
        a[u < 0.03], a[(u > 0.03) & (u < 0.06)], a[u > 0.97] = np.inf, np.nan, 0.0
        for groups in (None, (6, 3), (2, 0, 7), (1, 8)):
            got = spectra.drop_roundoff(a, groups=groups)
            assert np.array_equal(got, reference(a, groups), equal_nan=True)
            assert not np.signbit(got).any()


def test_hard_mounted_roundoff_from_the_unit_wrench_equals_the_full_pass():
    """The hard-mounted lines' zeros taken from the unit wrench equal drop_roundoff of
    every speed's amplitudes, also with an output at its line's threshold (the full pass
    then decides) and at zero speed."""
    rng = np.random.default_rng(3)
    scale = np.concatenate([[0.0], rng.uniform(1.0, 1e6, 30)])
    unit = rng.uniform(0.0, 1.0, (4, 6)) * 10.0 ** rng.integers(-13, 1, (4, 6))
    for row in (unit, np.vstack([unit, [1.0, spectra.ROUNDOFF, 0.5, 0.0, 0.2, 0.1]])):
        full = spectra.drop_roundoff(scale[:, None, None] * row[None])
        assert np.array_equal(spectra._scaled_roundoff(scale, row), full)


def test_the_budgets_spectra_are_spectrum_objects_that_write_budget_json(hexapod2):
    """A result's spectra as the result family's Spectrum: the same arrays under the
    same names, budget.json's spectra written from them, a lossless dict round trip,
    the cumulative RMS reaching the band RMS."""
    from hexlin.results import Spectrum

    src = asd_source({0: 1.0, 2: 0.5, 5: 0.01}, (1.0, 300.0))
    result = budget(hexapod2, [src], band_hz=(1.0, 300.0), points=200).results[0]
    document = result.to_dict()
    for quantity in ("asd", "asd_hard", "cumulative_rms", "insertion_loss_db", "envelope",
                     "envelope_hard"):
        spectrum = result.spectrum(quantity)
        np.testing.assert_array_equal(spectrum.values, getattr(result, quantity))
        assert spectrum.names == OUTPUTS and document[quantity] == spectrum.axes()
        back = Spectrum.from_dict(spectrum.to_dict())
        np.testing.assert_array_equal(back.values, spectrum.values)
        assert (back.names, back.quantity, back.label) == (spectrum.names, quantity,
                                                           result.label)
    rms = result.spectrum("cumulative_rms")[["Fz", "Mz"]]
    assert rms.names == ("Fz", "Mz")
    np.testing.assert_array_equal(rms["Mz"], result.cumulative_rms[:, 5])
    np.testing.assert_allclose(rms.values[-1], [result.band_rms["Fz"], result.band_rms["Mz"]],
                               rtol=1e-12)
    lines = rms.plot().axes[0].get_lines()
    assert [line.get_label() for line in lines] == ["Fz", "Mz"]
    y = rms.values[:, 1]
    np.testing.assert_array_equal(lines[1].get_ydata(), np.where(y > 0, y, np.nan))  # log axis
    with pytest.raises(ModelError, match=r"^quantity: must be one of asd"):
        result.spectrum("psd")
    with pytest.raises(ModelError, match=r"^signal: 'Tq' is not one of"):
        result.spectrum()["Tq"]
