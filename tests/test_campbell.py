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
