"""Spinning rotors (issue 23): gyroscopic payloads and wheels on their bearings.

Every check is physics against something derived apart from the code it tests: the model
without rotors (0 rpm), conservation (a gyroscopic term does no work: purely imaginary
eigenvalues of the general first-order matrix, not the Hermitian form the code uses),
reciprocity with the speed reversed, the closed form of a symmetric rotor on an isotropic
rocking spring, the rigid rotor as the limit of stiff bearings, and a finite-difference
linearisation of Euler's equation with the rotor's angular momentum.
"""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from conftest import assert_transfer_close
from hexlin.conventions import OUTPUT_GROUPS
from hexlin.description.geometry import preset
from hexlin.description.rotors import Rotor
from hexlin.description.toml import load_model, model_toml
from hexlin.engines import linearize
from hexlin.engines.spinning import spinning_modes, whirl_labels
from hexlin.errors import ModelError
from hexlin.studies.planar_joint import table5_joint

F = np.array([0.3, 2.0, 3.1, 17.0, 400.0])
BEARING = {"radial": 5e6, "axial": 8e6, "rocking": 4e4}
INPUTS = ["payload_wrench", "strut_force", "base_motion"]


def rigid_wheel(**kw):
    return Rotor(**{"name": "RW1", "polar_inertia": 0.05, "axis": [0.0, 0.0, 1.0], **kw})


def bearing_wheel(**kw):
    values = dict(name="RW1", polar_inertia=0.05, axis=[0.0, 0.0, 1.0], mass=3.0,
                  transverse_inertia=0.03, position=[0.0, 0.01, 0.05], bearing=BEARING,
                  bearing_damping={"radial": 50.0, "axial": 80.0, "rocking": 2.0})
    values.update(kw)
    return Rotor(**values)


def compliant(manipulator):
    return dataclasses.replace(manipulator, links=tuple(
        dataclasses.replace(link, joint=table5_joint()) for link in manipulator.links))


def undamped(manipulator):
    links = tuple(dataclasses.replace(link, strut=dataclasses.replace(link.strut, c=0.0))
                  for link in manipulator.links)
    rotors = tuple(dataclasses.replace(r, bearing_damping=(0.0, 0.0, 0.0))
                   if r.on_bearings else r for r in manipulator.rotors)
    return dataclasses.replace(manipulator, links=links, rotors=rotors)


BASES = {"pin-slider": lambda: preset("hexapod2"),
         "pin-pin": lambda: preset("hexapod2").with_bc("pin-pin"),
         "compliant": lambda: compliant(preset("hexapod2"))}
WHEELS = {"rigid": rigid_wheel, "bearings": bearing_wheel}


def with_rotor(base, wheel, **kw):
    return dataclasses.replace(BASES[base](), rotors=(WHEELS[wheel](**kw),))


# --- 0 rpm ----------------------------------------------------------------------------

@pytest.mark.parametrize("base", BASES)
def test_zero_speed_is_the_model_without_rotors_for_every_output_group(base):
    """A rigid rotor at rest adds nothing: every input group to every output group, both
    linearised at 0 rpm and brought back to 0 rpm from a speed by at_speed."""
    plain = linearize(BASES[base]())
    spun = linearize(with_rotor(base, "rigid", speed_rpm=2500.0))
    for model in (linearize(with_rotor(base, "rigid")), spun.at_speed(0.0)):
        for group in OUTPUT_GROUPS:
            expected = plain.transfer_matrix(F, inputs=INPUTS, outputs=group).H
            actual = model.transfer_matrix(F, inputs=INPUTS, outputs=group).H
            assert_transfer_close(actual, expected, 1e-12)
        np.testing.assert_allclose(model.natural_frequencies(), plain.natural_frequencies(),
                                   rtol=1e-12)
        A0 = plain.state_space_matrices(inputs=INPUTS)
        for X, Y in zip(model.state_space_matrices(inputs=INPUTS), A0):
            assert np.abs(X - Y).max() <= 1e-12 * max(np.abs(Y).max(), 1.0)


def test_at_speed_derives_nothing_and_keeps_every_other_matrix():
    model = linearize(with_rotor("pin-slider", "bearings"))
    fast = model.at_speed({"RW1": 4000.0})
    assert fast.M is model.M and fast.K is model.K and fast.Wq is model.Wq
    assert fast.rotor_speed_rpm == {"RW1": 4000.0}
    G = fast.C - model.C
    np.testing.assert_allclose(G, -G.T, atol=1e-15 * np.abs(G).max())
    assert np.abs(G).max() > 0


# --- conservation ---------------------------------------------------------------------

@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("wheel", WHEELS)
def test_undamped_at_speed_the_eigenvalues_are_purely_imaginary(base, wheel):
    """The general (non-symmetric) first-order matrix of the state space, undamped, at
    speed: every eigenvalue on the imaginary axis to 1e-10 of its size, and their moduli
    are the gyroscopic natural frequencies of the Hermitian form."""
    model = linearize(undamped(with_rotor(base, wheel, speed_rpm=3000.0)))
    A = model.state_space_matrices()[0]
    poles = np.linalg.eigvals(A)
    assert np.abs(poles.real).max() <= 1e-10 * np.abs(poles).max()
    imaginary = np.sort(np.abs(poles.imag))[::2] / (2 * np.pi)
    np.testing.assert_allclose(imaginary, model.natural_frequencies(), rtol=1e-9)
    # the speed moved the modes (the gyroscopic term is there at all)
    assert not np.allclose(model.natural_frequencies(),
                           model.at_speed(0.0).natural_frequencies(), rtol=1e-3)


def test_rigid_rotor_term_is_the_linearised_euler_equation():
    """Finite differences of Euler's equation d/dt (I w + h) = T with h carried by the
    body (dh/dt = w x h): the torque at rate theta' is -(theta' x h), i.e. C theta'."""
    speed = 3000.0
    man = with_rotor("pin-slider", "rigid", speed_rpm=speed)
    model = linearize(man)
    plain = linearize(BASES["pin-slider"]())
    h = 0.05 * speed * math.pi / 30 * np.array([0.0, 0.0, 1.0])

    def torque(omega):  # the gyroscopic torque that the structure must supply
        return np.cross(omega, h)
    step = 1e-6
    J = np.column_stack([(torque(step * e) - torque(-step * e)) / (2 * step)
                         for e in np.eye(3)])
    np.testing.assert_allclose((model.C - plain.C)[3:, 3:], J, atol=1e-9 * np.abs(J).max())


# --- reciprocity ----------------------------------------------------------------------

@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("wheel", WHEELS)
def test_gyroscopic_reciprocity_with_the_speed_reversed(base, wheel):
    """T(Omega) = T(-Omega)^T for every work-conjugate pair: payload wrench / payload
    motion (both space frame), strut force / elongation, base motion / base wrench."""
    model = linearize(with_rotor(base, wheel, speed_rpm=3000.0))
    R = model.manipulator.payload.rotation
    outputs = ["payload_motion", "strut_elongation", "base_wrench"]

    def plant(m):
        A = m.transfer_matrix(F, inputs=INPUTS, outputs=outputs).H
        A[:, :, :6] = A[:, :, :6] @ scipy.linalg.block_diag(R, R).T
        return A
    forward, backward = plant(model), plant(model.at_speed(-3000.0))
    x, y = forward, np.swapaxes(backward, 1, 2)
    assert np.abs(x - y).max() < 1e-10 * np.abs(x).max()
    # and it is not plain reciprocity: the speed breaks the symmetry
    assert np.abs(x - np.swapaxes(forward, 1, 2)).max() > 1e-6 * np.abs(x).max()


# --- limits ---------------------------------------------------------------------------

def rocking_only():
    """Hexapod 2, massless struts, translations and the twist locked: the payload rocks
    about x and y on an isotropic rocking spring."""
    man = dataclasses.replace(preset("hexapod2").massless(), locked=("x", "y", "z", "rz"))
    return dataclasses.replace(man, rotors=(rigid_wheel(),))


def test_rigid_rotor_on_isotropic_rocking_spring_matches_the_closed_form():
    """I_t w^2 -+ h w - k = 0: w = (+-h + sqrt(h^2 + 4 I_t k)) / (2 I_t); the forward
    whirl tends to the nutation frequency h / I_t, the backward to zero (as k / h)."""
    model = linearize(rocking_only())
    K, M = model.K, model.M
    assert abs(K[0, 1]) <= 1e-12 * K[0, 0] and abs(K[0, 0] - K[1, 1]) <= 1e-12 * K[0, 0]
    k, It = K[0, 0], M[0, 0]
    speeds = np.array([100.0, 3000.0, 3e4, 3e5, 3e6])
    f = spinning_modes(model, speeds, vectors=True)
    labels = whirl_labels(model, f[1], speeds)
    for speed, found, label in zip(speeds, f[0], labels):
        h = 0.05 * speed * math.pi / 30
        root = math.sqrt(h * h + 4 * It * k)
        expected = np.array([(root - h) / (2 * It), (root + h) / (2 * It)]) / (2 * math.pi)
        np.testing.assert_allclose(found, expected, rtol=1e-10)
        assert list(label) == ["backward", "forward"]
    h = 0.05 * speeds[-1] * math.pi / 30
    small = It * k / h ** 2        # the relative distance from the asymptotes
    assert small < 1e-5
    assert abs(f[0][-1, 1] * 2 * math.pi / (h / It) - 1) < 2 * small
    assert abs(f[0][-1, 0] * 2 * math.pi / (k / h) - 1) < 2 * small


@pytest.mark.parametrize("free_spin", [False, True])
def test_stiff_bearings_tend_to_the_rigid_rotor_as_one_over_stiffness(free_spin):
    """A rotor at the payload CM on bearings s times stiffer: its modes go to the rigid
    rotor's (payload mass and inertia including the rotor's) with an error ~ 1 / s. With
    ``free_spin`` the two routes differ: on bearings the rotor body simply does not turn
    with its housing about the axis; rigid, its polar inertia leaves the payload's."""
    base = preset("hexapod2")
    wheel = bearing_wheel(position=[0.0, 0.0, 0.0], speed_rpm=3000.0, free_spin=free_spin)
    inertia = base.payload.inertia + np.diag([0.03, 0.03, 0.05])
    lumped = dataclasses.replace(base, payload=dataclasses.replace(
        base.payload, mass=base.payload.mass + 3.0, inertia=inertia),
        rotors=(rigid_wheel(speed_rpm=3000.0, free_spin=free_spin),))
    reference = linearize(lumped).natural_frequencies()
    errors = []
    for s in (1e2, 1e3, 1e4):
        stiff = dataclasses.replace(wheel, bearing={k: s * v for k, v in BEARING.items()})
        found = linearize(dataclasses.replace(base, rotors=(stiff,))).natural_frequencies()
        errors.append(np.abs(found[:6] / reference - 1).max())
    assert errors[-1] < 1e-4
    for coarse, fine in zip(errors, errors[1:]):
        assert 7 < coarse / fine < 13, errors


def test_whirl_labels_follow_the_spin_sign():
    model = linearize(with_rotor("pin-slider", "rigid"))
    speeds = np.array([-3000.0, 0.0, 3000.0])
    f, shapes = spinning_modes(model, speeds, vectors=True)
    labels = whirl_labels(model, shapes, speeds)
    np.testing.assert_allclose(f[0], f[2], rtol=1e-12)
    assert list(labels[0]) == list(labels[2])
    assert set(labels[1]) == {"none"}
    assert {"forward", "backward", "none"} == set(labels[2])
    # the axial (z) and twist (rz) modes do not whirl
    plain = linearize(BASES["pin-slider"]()).modes()
    axial = [j for j in range(6) if plain.describe(j) in ("translation along z",
                                                          "rotation about z")]
    for j in axial:
        assert labels[2][np.argmin(np.abs(f[2] - plain.frequencies_hz[j]))] == "none"


# --- the description ------------------------------------------------------------------

def test_rotors_round_trip_through_toml(tmp_path):
    man = dataclasses.replace(preset("hexapod2"), rotors=(bearing_wheel(),
                              Rotor(name="RW2", polar_inertia=0.02, axis=[1, 0, 0])))
    path = tmp_path / "wheel.toml"
    path.write_text(model_toml(man))
    back = load_model(path)
    assert back == man
    assert back.rotors[1].axis.tolist() == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("entry, field", [
    ({"polar_inertia": -0.05}, "rotors.RW1.polar_inertia"),
    ({"axis": [0.0, 0.0, 0.0]}, "rotors.RW1.axis"),
    ({"polar_inertia": 0.07, "transverse_inertia": 0.03, "mass": 3.0,
      "bearing": BEARING}, "rotors.RW1.polar_inertia"),
    ({"polar_inertia": 5.0}, "rotors.RW1.polar_inertia"),
    ({"mass": 3.0, "transverse_inertia": 0.03}, "rotors.RW1.bearing"),
    ({"bearing": {"radial": 1.0, "axial": 1.0}, "mass": 3.0, "transverse_inertia": 0.03},
     "rotors.RW1.bearing.rocking"),
    ({"free_spin": True, "polar_inertia": 0.48}, "rotors.RW1.free_spin"),
    ({"free_spin": 1}, "rotors.RW1.free_spin"),
    ({"spin": 3.0}, "rotors[0]"),
])
def test_bad_rotors_are_one_line_naming_the_field(tmp_path, entry, field):
    """Negative inertia, a zero axis, principal moments breaking the triangle inequality,
    a rigid rotor bigger than the payload about its axis, incomplete bearings, a
    free-spinning rigid rotor as big as the payload about its axis (Hexapod 2's
    I_zz = 0.48 kg m^2: nothing would be left to carry), a free_spin that is not a bool."""
    table = {"name": "RW1", "polar_inertia": 0.05}
    table.update(entry)
    text = model_toml(preset("hexapod2")) + "\n[[rotors]]\n" + "\n".join(
        f"{k} = {v!r}".replace("'", '"').replace("True", "true") if not isinstance(v, dict)
        else f"{k} = {{ " + ", ".join(f"{a} = {b}" for a, b in v.items()) + " }"
        for k, v in table.items()) + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as error:
        load_model(path)
    message = str(error.value)
    assert message.startswith(field) and "\n" not in message


def test_at_speed_of_an_unknown_rotor_names_it():
    model = linearize(with_rotor("pin-slider", "rigid"))
    with pytest.raises(ModelError, match=r"^speed_rpm: no rotor named 'RW9'"):
        model.at_speed({"RW9": 100.0})
    with pytest.raises(ModelError, match=r"^speed_rpm: this model has no rotors"):
        linearize(preset("hexapod2")).at_speed(100.0)


def test_duplicate_rotor_names_are_refused():
    with pytest.raises(ModelError, match=r"^rotors.name: 'RW1' is used twice"):
        dataclasses.replace(preset("hexapod2"), rotors=(rigid_wheel(), rigid_wheel()))


# --- the time domain ------------------------------------------------------------------

@pytest.mark.slow
def test_free_gyrostat_conserves_angular_momentum_and_energy():
    """A payload with a spinning rotor on struts too soft to matter, set nutating: over
    100 nutation periods R (I w + h) and w . I w / 2 stay put to 1e-8 (the -w x h term
    of Euler's equation; with its sign wrong the momentum would not be conserved)."""
    import scipy.integrate

    from hexlin.kinematics import rotation_321
    from hexlin.timedomain.nonlinear import NonlinearModel

    base = preset("hexapod2").massless()
    soft = tuple(dataclasses.replace(link, strut=dataclasses.replace(link.strut, k=1e-9,
                                                                     c=0.0))
                 for link in base.links[:1])  # one soft strut: the body is free
    man = dataclasses.replace(base, links=soft, rotors=(rigid_wheel(speed_rpm=3000.0),))
    model = NonlinearModel(man, backend="numpy")
    h = model.rotor_momentum
    inertia = model.inertia
    nutation = np.linalg.norm(h) / inertia[0, 0]
    y0 = np.zeros(12)
    y0[9:12] = [0.02 * nutation, -0.01 * nutation, 0.5]

    def momentum(y):
        R = man.payload.rotation @ rotation_321(y[3:6])
        return R @ (inertia @ y[9:12] + h)
    end = 100 * 2 * math.pi / nutation
    sol = scipy.integrate.solve_ivp(lambda t, y: model.rhs_numpy(t, y, lambda t: np.zeros(6)),
                                    (0.0, end), y0, method="DOP853", rtol=1e-12, atol=1e-14,
                                    dense_output=False, t_eval=np.linspace(0, end, 201))
    assert sol.success
    L = np.array([momentum(y) for y in sol.y.T])
    E = np.array([0.5 * y[9:12] @ inertia @ y[9:12] for y in sol.y.T])
    assert np.abs(L - L[0]).max() < 1e-8 * np.linalg.norm(L[0])
    assert np.abs(E - E[0]).max() < 1e-8 * E[0]
    # the body did nutate: the angular velocity turned about the momentum
    assert np.ptp(sol.y[9]) > 0.02 * nutation


@pytest.mark.slow
def test_linear_model_at_speed_agrees_with_the_nonlinear_one():
    """A payload torque about x at 3000 rpm: the time domain (the rotor spinning in the
    nonlinear equations) gives the linear model's H44 and its gyroscopic cross term H54 to
    0.05 dB; at rest H54 would be some 20 dB lower."""
    from hexlin.timedomain import validate

    man = with_rotor("pin-slider", "rigid", speed_rpm=3000.0)
    result = validate(man, [2.0], ["Tx"], executor="serial", progress=False)
    difference = result.difference_db()[0]
    assert abs(difference[3, 3]) < 0.05 and abs(difference[4, 3]) < 0.05
    at_rest = linearize(man).at_speed(0.0).transfer_matrix([2.0]).H[0]
    assert abs(result.H_linear[0][4, 3]) > 3 * abs(at_rest[4, 3])


def test_time_domain_refuses_what_it_does_not_carry():
    from hexlin.timedomain.nonlinear import NonlinearModel, rotor_momentum

    with pytest.raises(ModelError,
                       match=r"^rotors.RW1.bearing: the compliant-joint time domain carries"):
        rotor_momentum(with_rotor("pin-slider", "bearings"))  # (the compliant engine's)
    with pytest.raises(ModelError, match=r"^locked: a rotor on its bearings"):
        NonlinearModel(dataclasses.replace(with_rotor("pin-slider", "bearings"),
                                           locked=("x",)))
    for wheel in WHEELS:
        model = NonlinearModel(with_rotor("pin-slider", wheel, speed_rpm=100.0),
                               backend="numpy")
        assert model.n_states == {"rigid": 12, "bearings": 24}[wheel]


def _compiled(man):
    """The compiled time-domain model of ``man`` (the compliant one for compliant joints),
    or a skip without numba."""
    from hexlin.symbolic.codegen import numba_available
    from hexlin.timedomain import nonlinear_model

    if not numba_available():
        pytest.skip("numba not installed")
    return nonlinear_model(man, backend="compiled")


@pytest.mark.slow
@pytest.mark.parametrize("base", ["pin-slider", "pin-pin", "compliant"])
def test_without_speed_the_compiled_kernels_give_the_numbers_without_rotors(base):
    """A rigid rotor at 0 rpm adds h = 0 to the kernels' Euler equation: the right-hand
    sides (and the ramped kernel's) are those of the model without rotors, bit for bit."""
    plain, at_rest = _compiled(BASES[base]()), _compiled(with_rotor(base, "rigid"))
    rng = np.random.default_rng(3)
    for _ in range(4):
        y, w = rng.normal(size=plain.n_states) * 0.05, rng.normal(size=6)
        np.testing.assert_array_equal(at_rest.rhs(0.0, y, lambda t: w),
                                      plain.rhs(0.0, y, lambda t: w))
    if base != "compliant":
        ramped = [m.ramped_rhs(w, 20.0, 0.1) for m in (at_rest, plain)]
        for t in (0.02, 0.3):
            np.testing.assert_array_equal(ramped[0](t, y), ramped[1](t, y))


@pytest.mark.slow
@pytest.mark.parametrize("base, wheel", [("pin-slider", "rigid"), ("pin-pin", "rigid"),
                                         ("pin-slider", "bearings"), ("pin-pin", "bearings")])
def test_compiled_rhs_at_speed_is_the_numpy_one(base, wheel):
    """A tilted wheel at 3000 rpm (rigid: its h is several times the payload's I w at these
    rates; on its bearings: beside a second one, free-spinning, at -2000 rpm): the compiled
    right-hand side and the ramped kernel equal the numpy one at random states to
    round-off (1e-12 of the largest entry of the payload's and of each rotor's rates),
    and the rotors are in both (the same states without them differ by far more)."""
    from hexlin.timedomain.nonlinear import NonlinearModel

    tilted = WHEELS[wheel](speed_rpm=3000.0, axis=np.array([0.0, 0.6, 0.8]))
    rotors = (tilted,) if wheel == "rigid" else (tilted, bearing_wheel(
        name="RW2", polar_inertia=0.02, transverse_inertia=0.012, mass=1.0,
        axis=[1.0, 0.0, 0.0], position=[0.05, 0.0, -0.02], speed_rpm=-2000.0,
        free_spin=True))
    man = dataclasses.replace(BASES[base](), rotors=rotors)
    compiled, reference = _compiled(man), NonlinearModel(man, backend="numpy")
    assert NonlinearModel(man).backend == "compiled"  # auto: compiled for every rotor
    still = _compiled(BASES[base]())
    blocks = [slice(0, 12)] + [slice(j, j + 12) for j in range(12, compiled.n_states, 12)]
    rng = np.random.default_rng(7)
    for _ in range(5):
        y, w = rng.normal(size=compiled.n_states) * 0.05, rng.normal(size=6)
        a, b = compiled.rhs(0.0, y, lambda t: w), reference.rhs(0.0, y, lambda t: w)
        ramped = compiled.ramped_rhs(w, 20.0, 0.0)(0.01, y)
        c = reference.rhs(0.0, y, lambda t: w * math.sin(20.0 * 0.01))
        for k in blocks:
            assert np.abs(a[k] - b[k]).max() <= 1e-12 * np.abs(b[k]).max()
            assert np.abs(ramped[k] - c[k]).max() <= 1e-12 * np.abs(c[k]).max()
        alone = still.rhs(0.0, y[:12], lambda t: w)
        assert np.abs(alone - b[:12]).max() > 1e-3 * np.abs(b[:12]).max()


@pytest.mark.slow
def test_compliant_time_domain_at_speed_agrees_with_the_linear_model_at_speed():
    """Hexapod 2 on the Table 5 base joint with a rigid wheel at 3000 rpm, a payload
    torque about x at 2 Hz (near the rocking modes the rotor splits): the compliant time
    domain gives the compliant linear model's H44 and its gyroscopic cross term H54 to
    0.05 dB; at rest H54 would be some 20 dB lower."""
    from hexlin.timedomain import validate

    man = with_rotor("compliant", "rigid", speed_rpm=3000.0)
    result = validate(man, [2.0], ["Tx"], executor="serial", progress=False, start="steady")
    difference = result.difference_db()[0]
    assert abs(difference[3, 3]) < 0.05 and abs(difference[4, 3]) < 0.05
    at_rest = linearize(man).at_speed(0.0).transfer_matrix([2.0]).H[0]
    assert abs(result.H_linear[0][4, 3]) > 3 * abs(at_rest[4, 3])


def test_on_a_structure_the_rotor_enters_the_coupled_plant():
    """``--base``: the coupled system of the model with a rigid rotor at 0 rpm is the one
    without rotors; at speed its rocking pair splits (and a rotor on bearings couples)."""
    from hexlin.structure import couple
    from hexlin.structure.examples import panel

    structure = panel()
    plain = couple(linearize(BASES["pin-slider"]()), structure)
    rest = couple(linearize(with_rotor("pin-slider", "rigid")), structure)
    assert_transfer_close(rest.transfer_matrix(F).H, plain.transfer_matrix(F).H, 1e-10)
    for wheel in WHEELS:
        spun = couple(linearize(with_rotor("pin-slider", wheel, speed_rpm=3000.0)), structure)
        H = spun.transfer_matrix(F).H
        assert np.all(np.isfinite(H))
        assert np.abs(H - plain.transfer_matrix(F).H).max() > 1e-3 * np.abs(H).max()


@pytest.mark.parametrize("case", ["rigid", "tilted", "bearings", "none"])
def test_gyroscopic_modes_are_the_first_order_eigenvalues(case):
    """The Hermitian form in the modes at rest (decoupled modes left out of it) against
    the eigenvalues of the first-order matrix [[0, I], [-M^-1 K, -M^-1 G]] at each speed,
    1e-10 relative, for a rotor along z (two modes decoupled), a tilted one (one), a
    rotor on bearings and no speed at all; each shape solves the quadratic problem."""
    import scipy.linalg

    from hexlin.engines.gyroscopic import DECOUPLED_RTOL

    axis = [0.3, -0.2, 0.9] if case == "tilted" else [0.0, 0.0, 1.0]
    man = with_rotor("pin-slider", "bearings" if case == "bearings" else "rigid")
    man = dataclasses.replace(man, rotors=(dataclasses.replace(man.rotors[0], axis=axis),))
    model = linearize(man)
    speeds = np.array([0.0, 800.0, 3000.0, 9000.0]) * (0.0 if case == "none" else 1.0)
    frequencies, shapes = spinning_modes(model, speeds, vectors=True)
    G = sum(model.gyroscopic)
    for speed, f, q in zip(speeds, frequencies, shapes):
        Gs = speed * math.pi / 30 * G
        n = model.n
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(model.M, model.K), -np.linalg.solve(model.M, Gs)]])
        lam = scipy.linalg.eigvals(A)
        expected = np.sort(np.abs(lam.imag))[1::2] / (2 * math.pi)
        assert np.abs(f - expected).max() <= 1e-10 * expected.max()
        # each shape is a mode: (K - w^2 M + i w G) q = 0
        w = 2 * math.pi * f
        residual = (model.K[None] - (w ** 2)[:, None, None] * model.M[None]
                    + 1j * w[:, None, None] * Gs[None]) @ q.T[:, :, None]
        assert np.abs(residual).max() <= 1e-9 * np.abs(model.K).max() * np.abs(q).max()
    if case in ("rigid", "tilted"):
        # the z rotor on the symmetric Hexapod 2 leaves its axial and torsion modes alone
        # (the smaller eigenproblem); a tilted one couples every mode but the axial
        # translation, which does not rotate the payload
        w2, Phi = scipy.linalg.eigh(model.K, model.M)
        g = np.abs(Phi.T @ G @ Phi).max(axis=0)
        decoupled = int(np.sum(g <= DECOUPLED_RTOL * g.max()))
        assert decoupled == {"rigid": 2, "tilted": 1}[case]


def test_free_spin_at_rest_is_the_payload_without_the_rotors_polar_inertia():
    """A free-spinning rigid rotor at 0 rpm: the payload with ``J_p a a^T`` taken out of
    its inertia and no rotor, to round-off, for every output group; the speed-held one is
    the payload as given."""
    base = preset("hexapod2")
    tilted = np.array([0.0, 0.6, 0.8])
    rotor = Rotor(name="RW1", polar_inertia=0.05, axis=tilted, free_spin=True)
    model = linearize(dataclasses.replace(base, rotors=(rotor,)))
    lighter = dataclasses.replace(base, payload=dataclasses.replace(
        base.payload, inertia=base.payload.inertia - 0.05 * np.outer(tilted, tilted)))
    reference = linearize(lighter)
    np.testing.assert_allclose(model.M, reference.M, rtol=0, atol=1e-14 * np.abs(
        reference.M).max())
    for group in OUTPUT_GROUPS:
        assert_transfer_close(model.transfer_matrix(F, outputs=group, inputs=INPUTS).H,
                              reference.transfer_matrix(F, outputs=group, inputs=INPUTS).H,
                              1e-12)
    held = linearize(dataclasses.replace(base, rotors=(dataclasses.replace(
        rotor, free_spin=False),)))
    np.testing.assert_array_equal(held.M, linearize(base).M)


def _jacobian_and_linear_eigenvalues(man):
    """Eigenvalues of the time domain's Jacobian about rest (numpy back end, central
    differences) and of the linear model's first-order matrix."""
    from hexlin.timedomain.nonlinear import NonlinearModel

    nonlinear = NonlinearModel(man, backend="numpy")
    n, h = nonlinear.n_states, 1e-7
    J = np.empty((n, n))
    for k in range(n):
        e = np.zeros((n, 1))
        e[k] = h
        J[:, k] = (nonlinear.derivative(e, np.zeros((6, 1)))
                   - nonlinear.derivative(-e, np.zeros((6, 1))))[:, 0] / (2 * h)
    model = linearize(man)
    A = np.block([[np.zeros((model.n, model.n)), np.eye(model.n)],
                  [-np.linalg.solve(model.M, model.K), -np.linalg.solve(model.M, model.C)]])
    return np.linalg.eigvals(J), np.linalg.eigvals(A)


@pytest.mark.parametrize("wheel", WHEELS)
def test_nonlinear_free_spin_linearises_to_the_linear_model(wheel):
    """``free_spin`` at 3000 rpm: the Jacobian of the time domain's equations about rest
    (central differences; a gyrostat with the carried inertia, or the rotor body whose
    bearing passes no torque about its axis) has the linear model's eigenvalues, 1e-8
    relative (on bearings, the two extra zeros are the axis' length)."""
    man = with_rotor("pin-slider", wheel, speed_rpm=3000.0, free_spin=True)
    lam, expected = _jacobian_and_linear_eigenvalues(man)
    size = np.abs(expected).max()
    assert np.sum(np.abs(lam) < 1e-6 * size) == {"rigid": 0, "bearings": 2}[wheel]
    found = lam[np.abs(lam) >= 1e-6 * size]
    assert len(found) == len(expected)
    for x in expected:
        assert np.abs(found - x).min() <= 1e-8 * abs(x)
    held = _jacobian_and_linear_eigenvalues(with_rotor("pin-slider", wheel,
                                                       speed_rpm=3000.0))[1]
    assert not np.allclose(np.sort(np.abs(expected)), np.sort(np.abs(held)), rtol=1e-6)


@pytest.mark.slow
def test_free_spinning_rotor_on_bearings_conserves_the_total_angular_momentum():
    """A payload on struts too soft to matter with a free-spinning rotor on undamped
    bearings, set tumbling: over 8 nutation periods the total angular momentum about the
    system's CM (payload R I w, rotor I_t a x a' + J_p Omega a, and both bodies' m r x r')
    stays put to 1e-8. The spin rate is not a state: it is conserved (no axial torque).
    The bearing is isotropic in translation: its spring joins the housing point to the
    rotor's CM, and an anisotropic one would pass a force not along that line, whose
    couple the model leaves out (second order in the deformation)."""
    import scipy.integrate

    from hexlin.kinematics import rotation_321
    from hexlin.timedomain.nonlinear import NonlinearModel

    base = preset("hexapod2").massless()
    soft = tuple(dataclasses.replace(link, strut=dataclasses.replace(link.strut, k=1e-9,
                                                                     c=0.0))
                 for link in base.links[:1])
    wheel = bearing_wheel(speed_rpm=3000.0, free_spin=True,
                          bearing={"radial": 5e6, "axial": 5e6, "rocking": 4e4},
                          bearing_damping={"radial": 0.0, "axial": 0.0, "rocking": 0.0})
    man = dataclasses.replace(base, links=soft, rotors=(wheel,))
    model = NonlinearModel(man, backend="numpy")
    R0, rotor = man.payload.rotation, model.bearing_rotors[0]
    m_p, m_r = man.payload.mass, wheel.mass
    omega = wheel.speed_rad_s
    nutation = wheel.polar_inertia * omega / wheel.transverse_inertia

    def momentum(y):
        R = R0 @ rotation_321(y[3:6])
        x, v = y[0:3], y[6:9]                       # payload CM displacement and rate
        r, rv = rotor.rest_cm + y[12:15], y[15:18]  # rotor CM and rate
        a, av = rotor.a0 + y[18:21], y[21:24]
        a = a / np.linalg.norm(a)
        L = R @ (model.inertia @ y[9:12])
        L = L + wheel.transverse_inertia * np.cross(a, av) + wheel.polar_inertia * omega * a
        return L + m_p * np.cross(x, v) + m_r * np.cross(r, rv)
    y0 = np.zeros(model.n_states)
    y0[9:12] = [0.3, -0.2, 0.5]
    y0[6:9] = [1e-3, 0.0, -2e-3]
    end = 8 * 2 * math.pi / nutation
    sol = scipy.integrate.solve_ivp(
        lambda t, y: model.derivative(y[:, None], np.zeros((6, 1)))[:, 0], (0.0, end), y0,
        method="DOP853", rtol=1e-12, atol=1e-14, t_eval=np.linspace(0, end, 101))
    assert sol.success
    L = np.array([momentum(y) for y in sol.y.T])
    assert np.abs(L - L[0]).max() < 1e-8 * np.linalg.norm(L[0])
    assert np.ptp(sol.y[21]) > 1e-3 * nutation  # the rotor's axis did move


@pytest.mark.parametrize("speed", [0.0, 3000.0])
def test_nonlinear_rotor_on_bearings_linearises_to_the_linear_model(speed):
    """The time domain's rotor body on its bearings (numpy back end): the Jacobian of its
    equations about rest (central differences) has the linear model's eigenvalues at
    speed, 1e-8 relative (the two extra zeros are the axis' length, fixed at second
    order)."""
    man = with_rotor("pin-slider", "bearings", speed_rpm=speed)
    lam, expected = _jacobian_and_linear_eigenvalues(man)
    size = np.abs(expected).max()
    assert np.sum(np.abs(lam) < 1e-6 * size) == 2
    found = lam[np.abs(lam) >= 1e-6 * size]
    assert len(found) == len(expected)
    for x in expected:
        assert np.abs(found - x).min() <= 1e-8 * abs(x)



def test_steady_start_maps_a_rotor_on_its_bearings_to_first_order():
    """The linear steady state at 10 Hz under a payload torque, rotor on its bearings at
    3000 rpm: the state ``state_from_linear`` builds (the rotor's CM, its axis turned by
    its rocking) and the same map of the linear ``[q', q'']`` are the nonlinear
    equations' state and derivative to second order in the small amplitude (1e-3 of the
    largest rate; a wrong sign or axis would be off by the whole rocking rate)."""
    from hexlin.engines.linalg import dynamic_solve
    from hexlin.timedomain.nonlinear import NonlinearModel
    from hexlin.timedomain.run import automatic_amplitude

    man = with_rotor("pin-slider", "bearings", speed_rpm=3000.0)
    linear, nonlinear = linearize(man), NonlinearModel(man, backend="numpy")
    f, j = 10.0, 3
    w = 2 * math.pi * f
    X = dynamic_solve(linear.M, linear.C, linear.K, linear.B[:, j:j + 1], 1j * w)[0, :, 0]
    X = X * automatic_amplitude(linear, f, j)
    q, rate = X.imag, w * X.real                     # q(t) = Im(X e^{i w t}) at t = 0
    acceleration = np.linalg.solve(linear.M, -linear.C @ rate - linear.K @ q)

    def state(q, rate):
        return nonlinear.state_from_linear(q[:6], rate[:6], q[6:], rate[6:])
    y0 = state(q, rate)
    mapped = state(rate, acceleration)
    derivative = nonlinear.derivative(y0[:, None], np.zeros((6, 1)))[:, 0]
    assert np.abs(derivative - mapped).max() < 1e-3 * np.abs(mapped).max()
    assert np.abs(mapped[18:24]).max() > 0.1 * np.abs(mapped).max()  # the rocking is there
    with pytest.raises(ModelError, match=r"^start: the model has 1 rotors on their bearings"):
        nonlinear.state_from_linear(q[:6], rate[:6])


@pytest.mark.slow
def test_linear_model_at_speed_agrees_with_the_nonlinear_one_for_a_rotor_on_bearings():
    """A payload torque about x at 10 Hz with the rotor on its bearings at 3000 rpm: the
    nonlinear equations (compiled when numba is there), started on the linear steady state
    (``start="steady"``) and fitted over 3 periods after 2 more, give the linear model's
    H44 and its gyroscopic cross term H54 to 0.05 dB; the model at rest is 0.7 dB off on
    H44 and has no H54."""
    from hexlin.timedomain import validate

    man = with_rotor("pin-slider", "bearings", speed_rpm=3000.0)
    f = 10.0
    result = validate(man, [f], ["Tx"], executor="serial", progress=False, start="steady",
                      settle_periods=2, fit_periods=3)
    difference = result.difference_db()[0]
    assert abs(difference[3, 3]) < 0.05 and abs(difference[4, 3]) < 0.05
    H = result.H_time[0][:, 3]
    rest = linearize(man).at_speed(0.0).transfer_matrix([f]).H[0][:, 3]
    assert abs(20 * np.log10(abs(H[3]) / abs(rest[3]))) > 0.5
    assert abs(rest[4]) < 1e-6 * abs(H[4])


@pytest.mark.parametrize("case", ["rigid", "tilted", "bearings"])
def test_batched_gyroscopic_modes_are_those_of_the_hermitian_eigensolver(case):
    """A sweep of many speeds goes through the batched skew reduction (half-size real
    problems), a few speeds through the Hermitian eigensolver of i S at each: the same
    frequencies (1e-12 of the largest), each shape solving the quadratic problem, and
    the same whirl labels; the frequencies are the first-order eigenvalues as well."""
    from hexlin.engines.gyroscopic import SMALL_BATCH

    axis = [0.3, -0.2, 0.9] if case == "tilted" else [0.0, 0.0, 1.0]
    man = with_rotor("pin-slider", "bearings" if case == "bearings" else "rigid")
    man = dataclasses.replace(man, rotors=(dataclasses.replace(man.rotors[0], axis=axis),))
    model = linearize(man)
    speeds = np.linspace(-9000.0, 9000.0, 4 * SMALL_BATCH + 1)
    f, q = spinning_modes(model, speeds, vectors=True)
    chunks = [spinning_modes(model, part, vectors=True)
              for part in np.array_split(speeds, len(speeds) // (SMALL_BATCH - 1) + 1)]
    f_each = np.concatenate([c[0] for c in chunks])
    q_each = np.concatenate([c[1] for c in chunks])
    assert all(len(part) < SMALL_BATCH for part, _ in chunks)
    assert np.abs(f - f_each).max() <= 1e-12 * f.max()
    np.testing.assert_array_equal(whirl_labels(model, q, speeds),
                                  whirl_labels(model, q_each, speeds))
    G = sum(model.gyroscopic)
    w = 2 * math.pi * f
    Gs = (speeds * math.pi / 30)[:, None, None] * G[None]
    residual = (model.K[None, None] - (w ** 2)[:, :, None, None] * model.M[None, None]
                + 1j * w[:, :, None, None] * Gs[:, None]) @ np.swapaxes(q, 1, 2)[..., None]
    assert np.abs(residual).max() <= 1e-9 * np.abs(model.K).max() * np.abs(q).max()
    for k in (0, len(speeds) // 3, len(speeds) - 1):
        n = model.n
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(model.M, model.K), -np.linalg.solve(model.M, Gs[k])]])
        expected = np.sort(np.abs(scipy.linalg.eigvals(A).imag))[1::2] / (2 * math.pi)
        assert np.abs(f[k] - expected).max() <= 1e-10 * expected.max()
