"""Campbell diagrams and the CLIs at speed (issue 23 item 3 and the contract).

Crossings are checked against the closed form of a symmetric rotor on an isotropic rocking
spring (the harmonic line meets a whirl branch where both equations hold, solvable by
hand), and for independence from the sampling; the CLIs against the library.
"""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexlin.campbell import campbell
from hexlin.cli.bode import main as bode_main
from hexlin.cli.campbell import main as campbell_main
from hexlin.description.geometry import preset
from hexlin.description.rotors import Rotor
from hexlin.description.toml import model_toml
from hexlin.engines import linearize


def wheel_model(**kw):
    return dataclasses.replace(preset("hexapod2"), rotors=(
        Rotor(name="RW1", polar_inertia=0.05, axis=[0.0, 0.0, 1.0], **kw),))


def rocking_only():
    man = dataclasses.replace(wheel_model().massless(), locked=("x", "y", "z", "rz"))
    return man


def test_crossings_match_the_closed_form_of_the_rocking_rotor():
    """On f = n Omega / (2 pi) (Omega in rad/s, n the harmonic), the whirl branches
    I w^2 -+ h w - k = 0 with h = J Omega, w = n Omega give Omega^2 (I n^2 -+ J n) = k:
    Omega = sqrt(k / (n (I n -+ J))); forward exists only when I n > J."""
    model = linearize(rocking_only())
    k, It = model.K[0, 0], model.M[0, 0]
    J = 0.05
    diagram = campbell(model, np.linspace(0.0, 3000.0, 31), harmonics=[1, 2])
    for n in (1.0, 2.0):
        found = {c["whirl"]: c for c in diagram.crossings if c["harmonic"] == n}
        backward = math.sqrt(k / (n * (It * n + J))) * 30 / math.pi
        forward = math.sqrt(k / (n * (It * n - J))) * 30 / math.pi
        assert set(found) == {"forward", "backward"}
        assert abs(found["backward"]["speed_rpm"] / backward - 1) < 1e-9
        assert abs(found["forward"]["speed_rpm"] / forward - 1) < 1e-9
        assert abs(found["forward"]["frequency_hz"] - n * forward / 60) < 1e-9 * forward


def test_crossings_do_not_depend_on_the_sampling():
    model = linearize(wheel_model())
    coarse = campbell(model, np.linspace(0.0, 6000.0, 13), harmonics=[1, 2, 3])
    fine = campbell(model, np.linspace(0.0, 6000.0, 401), harmonics=[1, 2, 3])
    assert len(coarse.crossings) == len(fine.crossings) > 10
    for a, b in zip(coarse.crossings, fine.crossings):
        assert (a["harmonic"], a["mode"]) == (b["harmonic"], b["mode"])
        assert abs(a["speed_rpm"] - b["speed_rpm"]) < 1e-7 * b["speed_rpm"]


def test_campbell_frequencies_are_the_model_at_each_speed():
    man = wheel_model()
    speeds = np.array([-2000.0, 0.0, 1500.0, 4000.0])
    diagram = campbell(man, speeds)
    model = linearize(man)
    for speed, row in zip(speeds, diagram.natural_frequencies_hz):
        np.testing.assert_allclose(row, model.at_speed(speed).natural_frequencies(),
                                   rtol=1e-12)
        assert np.all(np.diff(row) >= 0)


def test_without_rotors_nothing_whirls():
    diagram = campbell(preset("hexapod2"), [0.0, 1000.0])
    assert set(diagram.whirl.ravel()) == {"none"}
    np.testing.assert_allclose(diagram.natural_frequencies_hz[1],
                               linearize(preset("hexapod2")).natural_frequencies(), rtol=1e-10)


def test_campbell_cli_writes_the_contract(tmp_path, capsys):
    path = tmp_path / "wheel.toml"
    path.write_text(model_toml(wheel_model()))
    out = tmp_path / "out"
    assert campbell_main([str(path), "--speed-rpm", "0", "3000", "--points", "31",
                          "--harmonics", "1", "2", "--out", str(out)]) == 0
    data = json.loads((out / "campbell.json").read_text())
    assert len(data["speed_rpm"]) == 31
    assert np.shape(data["natural_frequencies_hz"]) == (31, 6)
    assert np.shape(data["whirl"]) == (31, 6)
    assert set(np.ravel(data["whirl"])) <= {"forward", "backward", "none"}
    for c in data["crossings"]:
        assert {"harmonic", "mode", "speed_rpm", "frequency_hz"} <= set(c)
        assert abs(c["frequency_hz"] - c["harmonic"] * c["speed_rpm"] / 60) < 1e-9
    assert (out / "campbell.png").stat().st_size > 10000
    assert "harmonic" in capsys.readouterr().out


@pytest.mark.parametrize("args, field", [
    (["--speed-rpm", "3000", "0"], "--speed-rpm"),
    (["--speed-rpm", "0", "3000", "--points", "1"], "--points"),
    (["--speed-rpm", "0", "3000", "--harmonics", "-1"], "--harmonics"),
])
def test_campbell_cli_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args,
                                                               field):
    path = tmp_path / "wheel.toml"
    path.write_text(model_toml(wheel_model()))
    out = tmp_path / "out"
    assert campbell_main([str(path), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert field in err and "\n" not in err
    assert not out.exists()


def test_campbell_cli_needs_rotors(tmp_path, capsys):
    assert campbell_main(["hexapod2", "--speed-rpm", "0", "100", "--out",
                          str(tmp_path / "o")]) == 2
    assert "has no rotors" in capsys.readouterr().err


def test_bode_at_speed_writes_rotor_speed_and_gyroscopic_frequencies(tmp_path):
    path = tmp_path / "wheel.toml"
    path.write_text(model_toml(wheel_model()))
    out = tmp_path / "out"
    assert bode_main([str(path), "--speed-rpm", "3000", "--no-plot", "--points", "50",
                      "--out", str(out)]) == 0
    data = json.loads((out / "bode.json").read_text())
    assert data["rotor_speed_rpm"] == 3000.0
    model = linearize(wheel_model()).at_speed(3000.0)
    M, K = model.M, model.K
    A = np.block([[np.zeros((6, 6)), np.eye(6)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, model.C - model.static_damping)]])
    expected = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2] / (2 * np.pi)
    np.testing.assert_allclose(data["natural_frequencies_hz"], expected, rtol=1e-9)
    assert data["natural_frequencies_hz"] == sorted(data["natural_frequencies_hz"])
    H = model.transfer_matrix(data["frequency_hz"]).magnitude_db()
    np.testing.assert_allclose(np.moveaxis(H, 0, -1), data["H_db"], atol=1e-9)
    assert data["model"]["rotors"][0]["speed_rpm"] == 3000.0


@pytest.mark.slow
def test_bode_validates_the_model_at_speed(tmp_path):
    """--validate with --speed-rpm: the time-domain points of the wheel spinning at
    3000 rpm agree with the linear model at that speed on the rocking diagonal."""
    path = tmp_path / "wheel.toml"
    path.write_text(model_toml(wheel_model()))
    out = tmp_path / "out"
    assert bode_main([str(path), "--speed-rpm", "3000", "--no-plot", "--points", "3",
                      "--fmin", "1", "--fmax", "4", "--entries", "44", "--validate", "1",
                      "--out", str(out)]) == 0
    with open(out / "bode_validation.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(abs(float(r["time_db"]) - float(r["linear_db"])) < 0.05
                        for r in rows)


def test_bode_speed_needs_rotors(tmp_path, capsys):
    assert bode_main(["hexapod2", "--speed-rpm", "100", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hexlin.bode: --speed-rpm:") or "--speed-rpm" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("other_rpm", [0.0, 700.0])
def test_each_crossing_is_where_the_line_meets_the_model_at_that_speed(other_rpm):
    """RW1 swept with RW2 at rest (the crossings in closed form) or turning (root finding
    between samples): at every crossing speed the model's own natural frequency of the
    named mode is the line's frequency, 1e-9 relative."""
    from hexlin.campbell import crossings
    from hexlin.engines.spinning import spinning_modes

    man = dataclasses.replace(preset("hexapod2"), rotors=(
        Rotor(name="RW1", polar_inertia=0.05, axis=[0.0, 0.0, 1.0]),
        Rotor(name="RW2", polar_inertia=0.02, axis=[1.0, 0.0, 0.0], speed_rpm=other_rpm)))
    model = linearize(man)
    speeds = np.linspace(-4000.0, 4000.0, 81)
    found = crossings(model, speeds, spinning_modes(model, speeds, rotor="RW1"), [1, 2],
                      rotor="RW1")
    assert len(found) > 10
    for c in found:
        at = model.at_speed({"RW1": c["speed_rpm"]}).natural_frequencies()[c["mode"] - 1]
        assert abs(at - c["frequency_hz"]) <= 1e-9 * c["frequency_hz"]
        assert c["frequency_hz"] == pytest.approx(c["harmonic"] * abs(c["speed_rpm"]) / 60)


# --- the closed form of a gyroscopic term of rank two against the general eigensolver ---

BEARING = {"radial": 5e6, "axial": 8e6, "rocking": 4e4}


def rotor_cases():
    """One rigid rotor (pin-slider, pin-pin, a tilted axis, free-spinning), two rigid
    rotors on different axes (one momentum: rank two still), one rotor on bearings."""
    z = dict(name="RW1", polar_inertia=0.05, axis=[0.0, 0.0, 1.0])
    bearing = dict(z, mass=3.0, transverse_inertia=0.03, position=[0.0, 0.01, 0.05],
                   bearing=BEARING, bearing_damping={"radial": 50.0, "axial": 80.0,
                                                     "rocking": 2.0})
    h2 = preset("hexapod2")
    return {
        "pin-slider": dataclasses.replace(h2, rotors=(Rotor(**z),)),
        "pin-pin": dataclasses.replace(h2.with_bc("pin-pin"), rotors=(Rotor(**z),)),
        "tilted": dataclasses.replace(h2, rotors=(Rotor(**dict(z, axis=[0.3, -0.2, 0.9])),)),
        "free-spin": dataclasses.replace(h2, rotors=(
            Rotor(**dict(z, axis=[0.0, 0.6, 0.8], free_spin=True)),)),
        "two-axes": dataclasses.replace(h2, rotors=(
            Rotor(**z), Rotor(name="RW2", polar_inertia=0.02, axis=[1.0, 0.0, 0.0]))),
        "bearings": dataclasses.replace(h2, rotors=(Rotor(**bearing),)),
    }


def general_path(model, speeds):
    """Frequencies and shapes of the batched skew reduction / Hermitian eigensolver."""
    from hexlin.engines.gyroscopic import gyroscopic_modes

    G = (np.asarray(speeds) * math.pi / 30)[:, None, None] * sum(model.gyroscopic)[None]
    return gyroscopic_modes(model.M, model.K, G, vectors=True)


def assert_frequencies_close(actual, expected):
    """1e-10 relative, with a floor of round-off of the largest (the general path's
    absolute accuracy)."""
    floor = 1e-13 * np.abs(expected).max(axis=-1, keepdims=True)
    assert np.all(np.abs(actual - expected) <= 1e-10 * np.abs(expected) + floor)


@pytest.mark.parametrize("case", list(rotor_cases()))
def test_campbell_is_the_general_eigensolver_for_every_kind_of_rotor(case):
    """The closed form (rank two: one momentum, or one rotor on bearings) gives the
    general path's frequencies and, from its own mode vectors, the same whirl."""
    from hexlin.engines.spinning import whirl_labels

    model = linearize(rotor_cases()[case])
    speeds = np.linspace(-7000.0, 7000.0, 2 * 71)  # not through 0: every speed turns
    diagram = campbell(model, speeds)
    f, shapes = general_path(model, speeds)
    assert_frequencies_close(diagram.natural_frequencies_hz, f)
    np.testing.assert_array_equal(diagram.whirl, whirl_labels(model, shapes, speeds))
    assert {"forward", "backward"} <= set(diagram.whirl.ravel())


@pytest.mark.parametrize("case", ["pin-slider", "tilted", "two-axes"])
def test_rigid_rotor_whirl_is_the_sign_of_the_frequency_slope(case):
    """Krein signature: for a rigid rotor ``d sigma / d Omega = sigma z^H i G_1 z / (sigma
    z^H M z + z^H K z / sigma)`` (positive denominator), so a forward whirl rises with
    the speed and a backward one falls; the slopes from central differences of the
    general path's frequencies, the labels from the closed form's vectors."""
    model = linearize(rotor_cases()[case])
    speeds = np.linspace(150.0, 6000.0, 130)          # the closed form (CLOSED_FORM_BATCH)
    labels = campbell(model, speeds).whirl
    step = 1e-4 * speeds
    slope = (general_path(model, speeds + step)[0] - general_path(model, speeds - step)[0])
    assert np.all(slope[labels == "forward"] > 0)
    assert np.all(slope[labels == "backward"] < 0)
    assert (labels == "forward").sum() > 100 and (labels == "backward").sum() > 100


def random_rank_two_system(seed, n, degenerate):
    """Random positive definite M, K (rest frequencies in pairs when ``degenerate``) and
    a skew G_1 = u v^T - v u^T."""
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(1.0, 30.0, n))
    if degenerate:
        w[1::2] = w[0::2][: n // 2]
    T = rng.normal(size=(n, n)) + n * np.eye(n)             # q = T eta, eta modal
    Ti = np.linalg.inv(T)
    M = Ti.T @ Ti
    K = Ti.T @ np.diag(np.sort(w) ** 2) @ Ti
    u, v = rng.normal(size=n), rng.normal(size=n)
    G1 = rng.uniform(0.05, 2.0) * (np.outer(u, v) - np.outer(v, u))
    return (M + M.T) / 2, (K + K.T) / 2, G1


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 8), degenerate=st.booleans())
def test_rank_two_closed_form_is_the_general_eigensolver(seed, n, degenerate):
    """Random mass, stiffness (distinct or paired rest frequencies) and rank-two
    gyroscopic term: the frequencies of the closed form are those of the batched skew
    reduction (1e-10 relative), each vector solves the quadratic problem, has unit
    energy, and is the general path's up to phase where the frequency is simple."""
    from hexlin.engines.gyroscopic import gyroscopic_modes
    from hexlin.engines.rank_two import CLOSED_FORM_BATCH, proportional_modes

    M, K, G1 = random_rank_two_system(seed, n, degenerate)
    omega = np.random.default_rng(seed).uniform(-60.0, 60.0, CLOSED_FORM_BATCH + 8)
    omega[3] = 0.0
    f, q = proportional_modes(M, K, G1, omega, vectors=True)
    f_ref, q_ref = gyroscopic_modes(M, K, omega[:, None, None] * G1[None], vectors=True)
    assert_frequencies_close(f, f_ref)
    assert_frequencies_close(proportional_modes(M, K, G1, omega), f_ref)
    w = 2 * math.pi * f
    Q = (K[None, None] - (w ** 2)[:, :, None, None] * M[None, None]
         + 1j * (w * omega[:, None])[:, :, None, None] * G1[None, None])
    residual = np.abs(Q @ np.swapaxes(q, 1, 2)[..., None])[..., 0].max(axis=-1)
    # against the size of the terms (a large gyroscopic term: nutation far above W)
    size = (np.abs(K).max() + w ** 2 * np.abs(M).max()
            + np.abs(w * omega[:, None]) * np.abs(G1).max())
    assert np.all(residual <= 1e-9 * size * np.abs(q).max(axis=1))
    Mq = M @ q
    energy = (np.einsum("sik,sik->sk", q.conj(), K @ q)
              + w ** 2 * np.einsum("sik,sik->sk", q.conj(), Mq)).real
    np.testing.assert_allclose(energy, 1.0, rtol=1e-9)
    overlap = np.abs(np.einsum("sik,sik->sk", q_ref.conj(), Mq)) / np.sqrt(
        np.einsum("sik,sik->sk", q_ref.conj(), M @ q_ref).real
        * np.einsum("sik,sik->sk", q.conj(), Mq).real)
    gap = np.minimum(np.diff(f, axis=1, prepend=-np.inf), np.diff(f, axis=1, append=np.inf))
    simple = gap > 1e-3 * f
    np.testing.assert_allclose(overlap[simple], 1.0, atol=1e-8)


def test_two_rotors_on_bearings_take_the_general_eigensolver():
    """Two rotors on bearings (rank four): no closed form, the general path's numbers."""
    from hexlin.engines.rank_two import proportional_modes
    from hexlin.engines.spinning import _unit_speed

    base = rotor_cases()["bearings"]
    second = dataclasses.replace(base.rotors[0], name="RW2", position=[0.05, 0.0, -0.05],
                                 axis=[1.0, 0.0, 0.0])
    model = linearize(dataclasses.replace(base, rotors=(base.rotors[0], second)))
    speeds = np.linspace(-3000.0, 3000.0, 40)
    w = model._working
    f = proportional_modes(w.M, w.K, _unit_speed(model), speeds * math.pi / 30)
    f_ref, _ = general_path(model, speeds)
    assert_frequencies_close(f, f_ref)


def test_at_rest_only_the_diagram_is_the_model_without_rotors():
    """Every speed 0: no coupling at all (no closed form needed), the frequencies at rest
    and no whirl."""
    diagram = campbell(wheel_model(), [0.0], harmonics=[1])
    np.testing.assert_allclose(diagram.natural_frequencies_hz[0],
                               linearize(preset("hexapod2")).natural_frequencies(), rtol=1e-12)
    assert set(diagram.whirl.ravel()) == {"none"}
