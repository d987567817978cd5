"""Signals and plants (issue 11): base motion, strut actuators and sensors, interop.

The checks are physics, each against something derived independently of the maps it
tests: reciprocity (base-motion transmissibility is the transpose of the force
transmissibility, a different derivation in each engine), statics (K^-1, rigid motion
with the base, J K^-1 w with J derived here), the spring law of the load cell,
collocated pole-zero interlacing, and the closed-form IFF root locus.
"""

import dataclasses
import math

import numpy as np
import pytest
import scipy.io
import scipy.linalg
import scipy.optimize
from hypothesis import HealthCheck, given, settings

from conftest import PRESET_HEXAPODS, random_manipulators
from hexlin.conventions import INPUT_GROUPS, OUTPUT_GROUPS, group_signals
from hexlin.description.geometry import TABLE2_STRUT, preset
from hexlin.description.model import Link, Manipulator
from hexlin.engines import linearize
from hexlin.engines.model import LinearModel
from hexlin.errors import ModelError
from hexlin.studies.planar_joint import table5_joint

F = np.array([0.3, 2.0, 17.0, 400.0])


def compliant_hexapod2():
    """Hexapod 2 with the Table 5 planar joint at every base joint (constrained engine)."""
    m = preset("hexapod2")
    return dataclasses.replace(m, links=tuple(dataclasses.replace(link, joint=table5_joint())
                                              for link in m.links))


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def undamped(manipulator):
    links = tuple(dataclasses.replace(link, strut=dataclasses.replace(link.strut, c=0.0))
                  for link in manipulator.links)
    return dataclasses.replace(manipulator, links=links)


MODELS = {f"{name}/{bc}": (lambda name=name, bc=bc: preset(name).with_bc(bc))
          for name in PRESET_HEXAPODS for bc in ("pin-slider", "pin-pin")}
MODELS["hexapod2/table5-joint"] = compliant_hexapod2


# --- reciprocity ---------------------------------------------------------------------

def reciprocity_error(model, frequency_hz=F):
    """max |T - H_s^T| / max |H| per frequency, H_s with space-frame payload inputs."""
    H = model.transfer_matrix(frequency_hz).H
    R = model.manipulator.payload.rotation
    Hs = H @ scipy.linalg.block_diag(R, R).T
    T = model.transfer_matrix(frequency_hz, inputs="base_motion", outputs="payload_motion").H
    return (np.abs(T - np.swapaxes(Hs, 1, 2)).max(axis=(1, 2))
            / np.abs(Hs).max(axis=(1, 2))).max()


@pytest.mark.parametrize("key", MODELS)
def test_reciprocity_base_motion_is_the_transposed_force_transmissibility(key):
    model = linearize(MODELS[key]())
    assert reciprocity_error(model) < 1e-10


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators())
def test_reciprocity_random_geometries(manipulator):
    assert reciprocity_error(linearize(manipulator)) < 1e-10


@pytest.mark.parametrize("key", MODELS)
def test_reciprocity_also_holds_for_the_full_plant(key):
    """Every work-conjugate pair at once: payload wrench / payload motion, strut force /
    elongation, base motion / base wrench (the force ON the base, so that the base block,
    the dynamic stiffness seen from the base, is symmetric too)."""
    model = linearize(MODELS[key]())
    R = model.manipulator.payload.rotation
    A = model.transfer_matrix(F, inputs=["payload_wrench", "strut_force", "base_motion"],
                              outputs=["payload_motion", "strut_elongation",
                                       "base_wrench"]).H
    A[:, :, :6] = A[:, :, :6] @ scipy.linalg.block_diag(R, R).T
    nl = model.n_links
    blocks = [slice(0, 6), slice(6, 6 + nl), slice(6 + nl, 12 + nl)]
    for a in blocks:
        for b in blocks:
            x, y = A[:, a, b], np.swapaxes(A[:, b, a], 1, 2)
            assert np.abs(x - y).max() < 1e-10 * np.abs(x).max(), (a, b)


@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_the_axial_only_base_moment_is_not_reciprocal(name):
    """The paper's mu_r,G (joint_moments=False) is not the moment conjugate to the base
    rotation for pin-slider links: their planar joints' couples do work."""
    slider = linearize(preset(name), joint_moments=False)
    assert reciprocity_error(slider) > 1e-2
    # pin-pin: spherical joints carry no couple, both definitions agree
    assert reciprocity_error(linearize(preset(name).with_bc("pin-pin"),
                                       joint_moments=False)) < 1e-10


# --- compliance and statics ------------------------------------------------------------

def rigid_with_base(model):
    """Payload CM translation and rotation when the whole thing moves with the base."""
    g = model.manipulator.reference_point
    return np.block([[np.eye(3), skew(g)], [np.zeros((3, 3)), np.eye(3)]])


@pytest.mark.parametrize("key", MODELS)
def test_compliance_at_dc_is_K_inverse_and_base_motion_carries_the_payload(key):
    model = linearize(MODELS[key]())
    f0 = [1e-9]
    C = model.transfer_matrix(f0, outputs="payload_motion").H[0]
    n6 = 6
    expected = np.linalg.solve(model.K, model.B)[:n6]
    assert np.abs(C - expected).max() < 1e-8 * np.abs(expected).max()
    T = model.transfer_matrix(f0, inputs="base_motion", outputs="payload_motion").H[0]
    assert np.abs(T - rigid_with_base(model)).max() < 1e-8
    # statics exactly: a rigid motion with the base loads no spring
    rigid = np.zeros((model.n, 6))
    rigid[:6] = rigid_with_base(model)
    if model.n > 6:  # joint deformations follow from the payload's motion
        rigid[6:] = -np.linalg.solve(model.K[6:, 6:], model.K[6:, :6] @ rigid[:6]
                                     + model.plant.Kz[6:])
    residual = model.K @ rigid + model.plant.Kz
    assert np.abs(residual).max() < 1e-9 * np.abs(model.plant.Kz).max()


def strut_jacobian(manipulator):
    """Elongation per payload motion, by hand: -n . (pin displacement)."""
    return np.array([-np.r_[link.direction, np.cross(link.pin, link.direction)]
                     for link in manipulator.links])


@pytest.mark.parametrize("key", MODELS)
def test_elongation_at_dc_is_J_K_inverse_w(key):
    model = linearize(MODELS[key]())
    e = model.transfer_matrix([1e-9], outputs="strut_elongation").H[0]
    J = np.zeros((model.n_links, model.n))
    J[:, :6] = strut_jacobian(model.manipulator)
    for i in range(model.n_links):  # a compliant base joint: its axial give adds
        name = f"link{i + 1}.base_axial"
        if name in model.coordinates:
            J[i, model.coordinates.index(name)] = 1.0
    expected = J @ np.linalg.solve(model.K, model.B)
    assert np.abs(e - expected).max() < 1e-8 * np.abs(expected).max()


# --- strut sensors ---------------------------------------------------------------------

INPUTS = ["payload_wrench", "strut_force", "base_motion"]


def test_pin_slider_base_force_is_the_sum_of_the_load_cells():
    model = linearize(preset("hexapod3"))
    r = model.transfer_matrix(F, inputs=INPUTS, outputs=["base_wrench", "strut_force_sensor"])
    n = np.array([link.direction for link in model.manipulator.links])
    force, cells = r.H[:, :3], r.H[:, 6:]
    assert np.abs(force - np.einsum("ik,fij->fkj", n, cells)).max() < 1e-12 * np.abs(force).max()


@pytest.mark.parametrize("key", ["hexapod3/pin-pin", "hexapod2/table5-joint"])
def test_pin_pin_load_cells_miss_the_shear_of_the_strut_pieces(key):
    model = linearize(MODELS[key]())
    outs = ["base_wrench", "strut_force_sensor", "link_base_force"]
    r = model.transfer_matrix(F, inputs=INPUTS, outputs=outs)
    nl = model.n_links
    n = np.array([link.direction for link in model.manipulator.links])
    force, cells = r.H[:, :3], r.H[:, 6:6 + nl]
    per_link = r.H[:, 6 + nl:].reshape(len(F), nl, 3, -1)
    shear = np.einsum("iab,fibj->fiaj", np.eye(3) - n[:, :, None] * n[:, None, :], per_link)
    difference = force - np.einsum("ik,fij->fkj", n, cells)
    assert np.abs(difference).max() > 1e-3 * np.abs(force).max()  # not axial only
    assert np.abs(difference - shear.sum(1)).max() < 1e-12 * np.abs(force).max()


@pytest.mark.parametrize("key", MODELS)
def test_load_cell_reads_spring_damper_actuator_minus_bottom_axial_inertia(key):
    """sensor = f - (k + c s) elongation - m_b s^2 n . (base joint displacement)."""
    model = linearize(MODELS[key]())
    m = model.manipulator
    nl = model.n_links
    r = model.transfer_matrix(F, inputs=INPUTS, outputs=["strut_force_sensor",
                                                         "strut_elongation"])
    s = 2j * np.pi * F[:, None, None]
    sensor, e = r.H[:, :nl], r.H[:, nl:]
    k = np.array([link.strut.k for link in m.links])[None, :, None]
    c = np.array([link.strut.c for link in m.links])[None, :, None]
    expected = -(k + c * s) * e
    expected[:, :, 6:6 + nl] += np.eye(nl)
    g = m.reference_point
    for i, link in enumerate(m.links):
        ub = link.direction @ np.hstack([np.eye(3), -skew(link.base_joint - g)])
        expected[:, i, 6 + nl:] -= link.strut.m_b * s[:, 0] ** 2 * ub
    if "table5" in key:
        # the compliant axial joint lets the bottom piece move under any input, so its
        # axial inertia enters; at DC it does not, and the spring law holds
        dc = model.transfer_matrix([1e-9], inputs=INPUTS[:2],
                                   outputs=["strut_force_sensor", "strut_elongation"]).H[0]
        want = -k[0] * dc[nl:]
        want[:, 6:] += np.eye(nl)
        assert np.abs(dc[:nl] - want).max() < 1e-6 * np.abs(want).max()
        return
    assert np.abs(sensor - expected).max() < 1e-9 * np.abs(expected).max()


# --- collocation -----------------------------------------------------------------------

def siso_zeros(sys):
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    n = A.shape[0]
    pencil = np.block([[A, B], [C, D]])
    E = np.zeros_like(pencil)
    E[:n, :n] = np.eye(n)
    z = scipy.linalg.eigvals(pencil, E)
    return z[np.isfinite(z)]


def interlace(poles, zeros, tol=1e-6):
    """Poles and zeros on the imaginary axis, alternating (coincident pairs cancel)."""
    scale = np.abs(poles).max()
    assert np.abs(poles.real).max() < 1e-8 * scale
    assert np.abs(zeros.real).max() < 1e-6 * scale
    p = sorted(w for w in poles.imag if w > tol * scale)
    z = sorted(w for w in zeros.imag if w > tol * scale)
    for w in list(p):  # cancel coincident pole-zero pairs
        near = [x for x in z if abs(x - w) < tol * scale]
        if near:
            p.remove(w)
            z.remove(near[0])
    merged = sorted([(w, "p") for w in p] + [(w, "z") for w in z])
    kinds = [t for _, t in merged]
    return all(a != b for a, b in zip(kinds, kinds[1:]))


COLLOCATED = {**MODELS, "hexapod2/massless": lambda: preset("hexapod2").massless()}


@pytest.mark.parametrize("key", COLLOCATED)
@pytest.mark.parametrize("sensor", ["force_sensor", "elongation"])
def test_collocated_actuator_and_sensor_interlace(key, sensor):
    model = linearize(undamped(COLLOCATED[key]()))
    # The Table 5 joint lets the bottom piece move axially, and the load cell sits
    # behind it: actuator and load cell are then not collocated (elongation still is),
    # and the bottom piece's mode on the joint (about 96 Hz) breaks the interlacing.
    collocated = not ("table5" in key and sensor == "force_sensor")
    for i in range(1, model.n_links + 1):
        sys = model.state_space(inputs=f"strut{i}_force", outputs=f"strut{i}_{sensor}")
        assert interlace(sys.poles(), siso_zeros(sys)) == collocated, f"strut {i}"


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators())
def test_collocation_random_geometries(manipulator):
    model = linearize(undamped(manipulator))
    for sensor in ("force_sensor", "elongation"):
        sys = model.state_space(inputs="strut1_force", outputs=f"strut1_{sensor}")
        assert interlace(sys.poles(), siso_zeros(sys))


# --- integral force feedback -------------------------------------------------------------

def massless_hexapod2(extra_parallel=0.0):
    """Hexapod 2 with identical massless undamped struts; optionally a passive massless
    strut of stiffness ``extra_parallel * k`` beside each one (same pin and direction)."""
    m = preset("hexapod2")
    strut = dataclasses.replace(TABLE2_STRUT.massless(), c=0.0)
    links = [Link(pin=link.pin, direction=link.direction, strut=strut, bc=link.bc)
             for link in m.links]
    if extra_parallel:
        passive = dataclasses.replace(strut, k=extra_parallel * strut.k)
        links += [Link(pin=link.pin, direction=link.direction, strut=passive, bc=link.bc)
                  for link in m.links]
    return Manipulator(payload=m.payload, links=links, name="iff")


def iff_loop(model, gain):
    import control
    active = [f"strut{i}" for i in range(1, 7)]
    plant = model.state_space(inputs=[f"{a}_force" for a in active],
                              outputs=[f"{a}_force_sensor" for a in active])
    controller = control.ss(np.zeros((6, 6)), np.eye(6), gain * np.eye(6), np.zeros((6, 6)))
    return control.feedback(plant, controller)  # f = -(g / s) * sensor


def damping(pole):
    return -pole.real / abs(pole)


def test_iff_without_parallel_stiffness_follows_s2_plus_g_s_plus_omega2():
    """Closed loop per mode: s (s^2 + g s + omega_i^2) = 0 (the zeros are at the origin)."""
    model = linearize(massless_hexapod2())
    omega = 2 * np.pi * model.natural_frequencies()
    for gain in (0.5 * omega[0], 1.3 * omega[0], 3 * omega[-1]):
        poles = iff_loop(model, gain).poles()
        predicted = np.concatenate([np.roots([1, gain, w * w]) for w in omega])
        big = poles[np.abs(poles) > 1e-6 * omega[0]]
        assert len(big) == 12
        for p in predicted:
            assert np.abs(big - p).min() < 1e-8 * omega[-1]
    # damping ratio g / (2 omega_i): critical (1) at g = 2 omega_i
    poles = iff_loop(model, 2 * omega[0]).poles()
    assert max(damping(p) for p in poles if abs(p + omega[0]) < 1e-3 * omega[0]) \
        == pytest.approx(1.0, abs=1e-6)


def test_iff_with_parallel_stiffness_matches_preumonts_closed_form():
    """Passive struts in parallel (k_p = 4 k): each mode follows the single-mode IFF locus
    s^3 + g s^2 + omega^2 s + g z^2 = 0 with z^2 = omega^2 k_p / (k + k_p); maximum damping
    (omega - z) / (2 z) at g = omega sqrt(omega / z) (Preumont, Vibration Control of Active
    Structures, IFF section), read off the full MIMO closed loop."""
    alpha = 4.0
    model = linearize(massless_hexapod2(alpha))
    omega = 2 * np.pi * model.natural_frequencies()
    zeta = omega * math.sqrt(alpha / (1 + alpha))
    for gain in (0.3 * omega[0], omega[2], 2 * omega[-1]):
        poles = iff_loop(model, gain).poles()
        for w, z in zip(omega, zeta):
            for p in np.roots([1, gain, w * w, gain * z * z]):
                assert np.abs(poles - p).min() < 1e-7 * omega[-1]
    for j in sorted({0, 2, 5}):  # an in-plane pair, the z/in-plane pair, the z rotation
        w, z = omega[j], zeta[j]

        def mode_damping(log_gain):
            gain = math.exp(log_gain)
            target = [r for r in np.roots([1, gain, w * w, gain * z * z]) if r.imag > 0][0]
            poles = iff_loop(model, gain).poles()
            return -damping(poles[np.abs(poles - target).argmin()])
        best = scipy.optimize.minimize_scalar(mode_damping, bounds=(math.log(0.3 * w),
                                                                    math.log(3 * w)),
                                              method="bounded", options={"xatol": 1e-6})
        assert -best.fun == pytest.approx((w - z) / (2 * z), rel=0.01)
        assert math.exp(best.x) == pytest.approx(w * math.sqrt(w / z), rel=0.01)


# --- interop -------------------------------------------------------------------------

@pytest.mark.parametrize("key", ["hexapod3/pin-pin", "hexapod2/table5-joint"])
def test_to_frd_agrees_with_control_frequency_response(key):
    import control
    model = linearize(MODELS[key]())
    f = np.logspace(-1, 3, 50)
    ins = ["payload_wrench", "strut_force", "base_acceleration"]
    outs = ["base_wrench", "payload_motion", "strut_force_sensor", "piece_velocity",
            "payload_acceleration", "link_joint_couple"]
    fr = model.transfer_matrix(f, inputs=ins, outputs=outs)
    frd = fr.to_frd()
    sys = model.state_space(inputs=["payload_wrench", "strut_force", "base_motion"],
                            outputs=outs)
    ref = control.frequency_response(sys, 2 * np.pi * f)
    assert list(frd.input_labels) == list(sys.input_labels) == list(fr.inputs)
    assert list(frd.output_labels) == list(sys.output_labels) == list(fr.outputs)
    # per entry, relative to its own size; entries that vanish by symmetry (round-off,
    # below 1e-6 of their output's largest entry) relative to that largest entry
    entry = np.abs(ref.complex).max(axis=-1, keepdims=True)
    row = entry.max(axis=1, keepdims=True) + 1e-300
    scale = np.where(entry > 1e-6 * row, entry, row)
    assert (np.abs(frd.complex - ref.complex) / scale).max() < 1e-9
    assert sys.name == model.manipulator.name


@pytest.mark.parametrize("suffix", [".mat", ".npz"])
def test_saved_plant_reproduces_H_and_keeps_names(tmp_path, suffix):
    model = linearize(compliant_hexapod2())
    path = model.save(tmp_path / f"plant{suffix}", inputs="strut_force",
                      outputs=["strut_force_sensor", "link3_Fx"])
    if suffix == ".mat":
        data = scipy.io.loadmat(path)
        names = {k: [str(np.squeeze(x)) for x in np.ravel(data[k])]
                 for k in ("input_names", "output_names", "state_names")}
    else:
        data = dict(np.load(path))
        names = {k: list(data[k]) for k in ("input_names", "output_names", "state_names")}
    A, B, C, D = (data[k] for k in "ABCD")
    f = np.array([0.5, 5.0, 50.0])
    H = np.array([C @ np.linalg.solve(2j * np.pi * x * np.eye(len(A)) - A, B) + D for x in f])
    ref = model.transfer_matrix(f, inputs="strut_force",
                                outputs=["strut_force_sensor", "link3_Fx"])
    assert np.abs(H - ref.H).max() < 1e-9 * np.abs(ref.H).max()
    assert names["input_names"] == list(ref.inputs)
    assert names["output_names"] == list(ref.outputs)
    assert names["state_names"][:6] == ["x", "y", "z", "rx", "ry", "rz"]
    np.testing.assert_array_equal(data["M_mass"], model.M)
    np.testing.assert_array_equal(data["K_stiffness"], model.K)
    assert not list(tmp_path.glob(".*"))  # no temporary left behind


# --- names, defaults and errors --------------------------------------------------------

def test_defaults_are_unchanged_and_names_index_the_response():
    model = linearize(preset("hexapod2"))
    fr = model.transfer_matrix(F)
    assert fr.H.shape == (len(F), 6, 6)
    assert fr.outputs[2] == "base_Fz" and fr.inputs[2] == "payload_Fz"
    np.testing.assert_array_equal(fr.response("base_Fz", "payload_Fz"), fr.H[:, 2, 2])
    solve = model.transfer_matrix(F, method="solve").H
    assert np.abs(fr.H - solve).max() < 1e-11 * np.abs(solve).max()
    sys = model.state_space(links=True)
    assert sys.output_labels[:4] == ["link1_Fx", "link1_Fy", "link1_Fz", "link1_Cx"]
    one = model.transfer_matrix(F, inputs="strut2_force", outputs="strut2_elongation")
    assert one.inputs == ("strut2_force",) and one.outputs == ("strut2_elongation",)
    np.testing.assert_allclose(
        one.H[:, 0, 0],
        model.transfer_matrix(F, inputs="strut_force", outputs="strut_elongation").H[:, 1, 1],
        rtol=1e-13)


def test_every_group_has_names_of_its_size():
    for groups, kind in ((INPUT_GROUPS, "input"), (OUTPUT_GROUPS, "output")):
        for g in groups:
            names = group_signals(g, 7, kind)
            assert len(names) == len(set(names))
            assert len(names) in (6, 7, 21)
    model = linearize(preset("hexapod1"))
    fr = model.transfer_matrix([1.0], inputs=list(INPUT_GROUPS), outputs=list(OUTPUT_GROUPS))
    assert fr.H.shape == (1, 6 + 6 + 6 * 5 + 18 + 18, 6 + 6 + 6 + 6)
    assert np.all(np.isfinite(fr.H))


@pytest.mark.parametrize("spec, kind", [("payload_wrnch", "inputs"), ("strut7_force", "inputs"),
                                        ("base_wrench,bogus", "outputs")])
def test_unknown_signal_is_one_line_naming_it_and_the_valid_ones(spec, kind):
    model = linearize(preset("hexapod2"))
    with pytest.raises(ModelError) as info:
        model.transfer_matrix(F, **{kind: spec})
    message = str(info.value)
    assert "\n" not in message
    assert spec.split(",")[-1] in message
    groups = INPUT_GROUPS if kind == "inputs" else OUTPUT_GROUPS
    assert all(g in message for g in groups)
    with pytest.raises(ModelError):
        model.transfer_matrix(F)["base_Fz", "nothing"]


def test_signals_guide_documents_every_signal_group():
    import pathlib
    guide = pathlib.Path(__file__).resolve().parents[1] / "docs" / "guide" / "signals.md"
    section = guide.read_text().split("# Signals and plants", 1)[1].split("\n## ", 1)[0]
    for group in (*INPUT_GROUPS, *OUTPUT_GROUPS):
        assert f"| `{group}` |" in section, group


def test_the_two_engines_derive_the_same_plant():
    """Lagrange in (pin, base joint, base rotation) against constrained Newton-Euler with
    the ground as a moving body: exact ideal joints give the same maps."""
    from hexlin.engines.constrained import linearize_compliant
    for bc in ("pin-slider", "pin-pin"):
        m = preset("hexapod3").with_bc(bc)
        a, b = linearize_compliant(m).plant, linearize(m).plant
        for key in ("Mz", "Cz", "Kz", "Bf", "elong_q", "elong_z", "piece_q", "piece_z",
                    "link_f"):
            x, y = getattr(a, key), getattr(b, key)
            assert np.abs(x - y).max() <= 1e-12 * max(np.abs(y).max(), 1.0), key
        for x, y in zip(a.link_z, b.link_z):
            assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max()


def test_condensed_massless_coordinates_keep_the_plant_exact():
    """A top joint soft in torsion makes the strut spins massless coordinates, condensed
    statically: reciprocity and the state space still hold."""
    import warnings

    import control

    from hexlin.description.joints import JointStiffness
    from hexlin.engines.constrained import linearize_compliant
    top = JointStiffness(axial=None, shear=None, bending=0.5, torsion=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = linearize_compliant(preset("hexapod2"), base_joint=table5_joint(),
                                    top_joint=top)
    assert model.condensed
    assert reciprocity_error(model) < 1e-10
    f = np.logspace(0, 2, 7)
    outs = ["strut_force_sensor", "strut_elongation", "link_base_force"]
    fr = model.transfer_matrix(f, inputs=["strut_force", "base_acceleration"], outputs=outs)
    sys = model.state_space(inputs=["strut_force", "base_motion"], outputs=outs)
    ref = np.moveaxis(control.frequency_response(sys, 2 * np.pi * f).complex, -1, 0)
    assert np.abs(fr.H - ref).max() < 1e-9 * np.abs(ref).max()


@pytest.mark.parametrize("key", MODELS)
def test_geophone_reads_the_pin_velocity_along_the_strut(key):
    """The top piece hangs on the pin's universal joint: its axial velocity, > 0 away
    from the base, is -n . (pin velocity), the pin moving with the payload."""
    model = linearize(MODELS[key]())
    nl = model.n_links
    r = model.transfer_matrix(F, inputs=INPUTS, outputs=["piece_velocity", "payload_motion",
                                                         "payload_acceleration"])
    s = 2j * np.pi * F[:, None, None]
    geophone, motion, acceleration = r.H[:, :nl], r.H[:, nl:nl + 6], r.H[:, nl + 6:]
    pin_rows = np.array([-link.direction @ np.hstack([np.eye(3), -skew(link.pin)])
                         for link in model.manipulator.links])
    expected = s * np.einsum("ik,fkj->fij", pin_rows, motion)
    assert np.abs(geophone - expected).max() < 1e-10 * np.abs(expected).max()
    assert np.abs(acceleration - s ** 2 * motion).max() < 1e-10 * np.abs(acceleration).max()


def dense_output_rows(self, outputs, inputs):
    """``LinearModel._output_rows`` the dense way (the assembly before issue 25): the
    actuator rows as one ``(n_links, 9, n_links)`` array, every group whole, then
    picked; the reference for the per-link blocks."""
    P, nl, n = self.plant, self.n_links, self.n
    dense = np.zeros((nl, 9, nl))
    dense[np.arange(nl), :, np.arange(nl)] = P.link_f
    S = self._selection() if P.payload is None else P.payload
    o, z6, znl = np.zeros((6, n)), np.zeros((6, 6)), np.zeros((nl, nl))
    e0, e6 = np.zeros((nl, n)), np.zeros((nl, 6))

    def total(W):
        moment = W[:, 6:9].sum(0) + (W[:, 3:6].sum(0) if self.joint_moments else 0.0)
        return np.vstack([W[:, 0:3].sum(0), moment])

    def sensor(W):
        return np.einsum("ij,ijk->ik", P.directions, W[:, 0:3])

    def per_link(rows):
        return tuple(W[:, rows].reshape(-1, W.shape[-1]) for W in (
            self.link_Wq, self.link_Wv, self.link_Wa, *P.link_z, dense))
    groups = {
        "base_wrench": (self.Wq, self.Wv, self.Wa, *(total(W) for W in P.link_z),
                        total(dense)),
        "payload_motion": (S, o, o, z6, z6, z6, np.zeros((6, nl))),
        "payload_acceleration": (o, o, S, z6, z6, z6, np.zeros((6, nl))),
        "strut_elongation": (P.elong_q, e0, e0, P.elong_z, e6, e6, znl),
        "strut_elongation_rate": (e0, P.elong_q, e0, e6, P.elong_z, e6, znl),
        "piece_velocity": (e0, P.piece_q, e0, e6, P.piece_z, e6, znl),
        "strut_force_sensor": tuple(sensor(W) for W in (
            self.link_Wq, self.link_Wv, self.link_Wa, *P.link_z, dense)),
        "link_base_force": per_link(slice(0, 3)),
        "link_joint_couple": per_link(slice(3, 6)),
    }
    rows = [np.array([groups[g][k][i] for g, i, _ in outputs]) for k in range(7)]
    struts = [i if g == "strut_force" else -1 for g, i, _ in inputs]
    rows[6] = np.where(np.array(struts) >= 0, rows[6][:, np.maximum(struts, 0)], 0.0)
    return tuple(rows)


ALL_INPUTS = ["payload_wrench", "strut_force", "base_motion"]


def assert_same_plants(model, monkeypatch):
    """H and the state space of every plant of ``model`` against the same model (fresh,
    no caches) with :func:`dense_output_rows`."""
    outputs = list(OUTPUT_GROUPS)
    a = model.transfer_matrix(F, inputs=ALL_INPUTS, outputs=outputs)
    sa = model.state_space(inputs=ALL_INPUTS, outputs=outputs)
    with monkeypatch.context() as patch:
        patch.setattr(LinearModel, "_output_rows", dense_output_rows)
        twin = dataclasses.replace(model)
        b = twin.transfer_matrix(F, inputs=ALL_INPUTS, outputs=outputs)
        sb = twin.state_space(inputs=ALL_INPUTS, outputs=outputs)
    nl = model.n_links
    out_groups = [g for g in outputs for _ in group_signals(g, nl)]
    in_groups = [g for g in ALL_INPUTS for _ in group_signals(g, nl, "input")]
    for go in outputs:
        rows = [i for i, g in enumerate(out_groups) if g == go]
        for gi in ALL_INPUTS:
            cols = [j for j, g in enumerate(in_groups) if g == gi]
            x, y = a.H[:, rows][:, :, cols], b.H[:, rows][:, :, cols]
            assert np.abs(x - y).max() <= 1e-13 * np.abs(y).max(), (go, gi)
    for x, y in ((sa.A, sb.A), (sa.B, sb.B), (sa.C, sb.C), (sa.D, sb.D)):
        assert np.abs(x - y).max() <= 1e-13 * np.abs(y).max()


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators())
def test_per_link_blocks_give_the_dense_plants_random_geometries(manipulator):
    """Every plant (all input groups to all output groups, H and the state space) from
    the per-link actuator blocks equals the one from the dense n_links x 9 x n_links map."""
    with pytest.MonkeyPatch.context() as monkeypatch:
        assert_same_plants(linearize(manipulator), monkeypatch)


def test_per_link_blocks_give_the_dense_plants_compliant_joints(monkeypatch):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert_same_plants(linearize(compliant_hexapod2()), monkeypatch)


def test_plant_maps_are_built_only_for_plants_that_need_them():
    model = linearize(preset("hexapod2"))
    model.transfer_matrix(F)
    model.transfer_matrix(F, links=True)
    model.state_space()
    model.high_frequency_limit()
    model.modes()
    assert "plant" not in model.__dict__
    model.transmissibility(F)
    assert "plant" in model.__dict__


def many_links(count):
    """Hexapod 2's links repeated ``count / 6`` times, pins spread by a small scale."""
    base = preset("hexapod2")
    links = tuple(dataclasses.replace(base.links[i % 6], pin=tuple(
        np.asarray(base.links[i % 6].pin) * (1 + 1e-3 * (i // 6) / count)))
        for i in range(count))
    return dataclasses.replace(base, links=links)


def traced_peaks(manipulator):
    """Peak traced allocation (bytes) of linearize and of per-link and actuator plants."""
    import tracemalloc

    f = [1.0, 10.0]
    linearize(preset("hexapod2")).transmissibility(f)  # derivations, outside the trace
    tracemalloc.start()
    try:
        model = linearize(manipulator)
        _, linear = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        model.transfer_matrix(f, links=True)
        model.transfer_matrix(f, inputs="strut_force")
        model.transfer_matrix(f, inputs=["strut1_force", "base_motion"],
                              outputs=["strut_force_sensor", "link_base_force"])
        _, plants = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return model, linear, plants


@pytest.mark.slow
def test_thousands_of_links_make_no_links_squared_array():
    """2400 links: linearize allocates less than half of one dense n_links x n_links
    array (the dense actuator map was 9 of them), no plant map grows as n_links^2, and
    the per-link and actuator plants' memory doubles, not quadruples, with the links."""
    nl = 2400
    model, linear, plants = traced_peaks(many_links(nl))
    assert linear < nl * nl * 8 / 2, linear
    P = model.plant
    arrays = [getattr(P, f.name) for f in dataclasses.fields(P)]
    arrays = [x for a in arrays if a is not None for x in (a if isinstance(a, tuple) else (a,))]
    assert max(x.nbytes for x in arrays) <= 54 * 8 * nl  # link_z: 9 x 6 per link
    _, _, half = traced_peaks(many_links(nl // 2))
    assert plants < 3 * half, (plants, half)


TWELVE = dict(inputs=["payload_wrench", "base_motion"],
              outputs=["base_wrench", "payload_motion"])


@pytest.mark.parametrize("key", ["hexapod2/pin-slider", "hexapod3/pin-pin",
                                 "hexapod2/table5-joint"])
def test_twelve_by_twelve_plant_in_one_product_equals_the_solve(key):
    """The 12 x 12 plant (payload wrench and base motion to base wrench and payload
    motion), its column groups merged into one product per form and each form written
    into its rows of H, against the dense solve on an ascending grid across the
    crossover; on the same grid shuffled (each form on a masked subset) it is the same
    H, and so it is with each form on a basis of its own rows: both forms share one
    basis over the grid; the bound that spares the scan for non-finite values holds."""
    from conftest import assert_transfer_close
    model = linearize(MODELS[key]())
    f = np.logspace(-1, 3, 60)
    H = model.transfer_matrix(f, **TWELVE).H
    assert_transfer_close(H, model.transfer_matrix(f, method="solve", **TWELVE).H, 1e-8)
    order = np.random.default_rng(0).permutation(len(f))
    assert_transfer_close(model.transfer_matrix(f[order], **TWELVE).H, H[order], 1e-12)
    inputs, outputs = model._resolve(TWELVE["inputs"], TWELVE["outputs"])
    w, s = model._working, 2j * np.pi * f
    form, shared = w._route(inputs, outputs, model._modal)
    assert form is None and shared is not None  # split at the crossover, one basis
    k = int(np.count_nonzero(np.abs(s) < model._crossover))
    assert 0 < k < len(f)
    own = np.concatenate([w._evaluate_form(s[:k], inputs, outputs, True, model._modal),
                          w._evaluate_form(s[k:], inputs, outputs, False, model._modal)])
    assert_transfer_close(H, own, 1e-12)
    bound = model._modal_bound(inputs, outputs, "auto", f)
    assert np.abs(H).max() <= bound < 1e300
    assert model._modal_bound(inputs, outputs, "solve", f) == math.inf


def test_a_plant_is_the_same_however_its_signals_are_named():
    """The resolved signals of a plant are cached per selection: the same plant named
    by a list, a tuple or a comma-separated string is the same H with the same signal
    names; with the per-link rows asked for, and as a sub-plant of another selection,
    it is the same H to round-off (each entry the same sum), the per-link rows those
    of the per-link plant: a different selection is not taken for it."""
    from conftest import assert_transfer_close
    model = linearize(preset("hexapod2"))
    f = np.logspace(-1, 3, 30)
    T = model.transfer_matrix(f, **TWELVE)
    for inputs, outputs in ((tuple(TWELVE["inputs"]), "base_wrench, payload_motion"),
                            ("payload_wrench,base_motion", tuple(TWELVE["outputs"]))):
        again = model.transfer_matrix(f, inputs=inputs, outputs=outputs)
        np.testing.assert_array_equal(again.H, T.H)
        assert (again.inputs, again.outputs) == (T.inputs, T.outputs)
    with_links = model.transfer_matrix(f, links=True, **TWELVE)
    assert_transfer_close(with_links.H, T.H, 1e-12)
    assert with_links.links.shape == (len(f), 6, 6, 12) and T.links is None
    assert (with_links.inputs, with_links.outputs) == (T.inputs, T.outputs)
    per_link = model.transfer_matrix(f, inputs=TWELVE["inputs"],
                                     outputs=["link_base_force", "link_joint_couple"])
    rows = [18 * g + 3 * link + c for link in range(6) for g in (0, 1) for c in range(3)]
    assert_transfer_close(with_links.links.reshape(len(f), 36, 12), per_link.H[:, rows],
                          1e-12)
    other = model.transfer_matrix(f, inputs="base_motion", outputs="payload_motion")
    assert_transfer_close(other.H, T.H[:, 6:, 6:], 1e-12)
