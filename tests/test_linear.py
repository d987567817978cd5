"""Physics of the linear engine: the paper's tables, symmetry, momentum balance, limits."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from conftest import PRESET_HEXAPODS, assert_transfer_close, random_manipulators
from hexlin.description.geometry import TABLE2_STRUT, hexapod_links, preset
from hexlin.engines import linearize
from hexlin.conventions import MOTIONS
from hexlin.description.model import Manipulator
from hexlin.symbolic import codegen
from hexlin.symbolic import links as symbolic_links

# Table 4 (Hz): in-plane 1, in-plane 2 (each a pair), z translation, z rotation.
TABLE4 = {"hexapod1": (2.17, 3.31, 2.90, 5.46), "hexapod2": (2.46, 3.57, 3.57, 5.46),
          "hexapod3": (1.55, 4.42, 3.90, 3.79)}


def classify_modes(modes):
    """Split the six modes into (in-plane pairs sorted, z translation, z rotation)."""
    shapes = np.abs(modes.shapes)
    z = int(np.argmax(shapes[2] / shapes.max(0)))
    rz = int(np.argmax(shapes[5] / shapes.max(0)))
    rest = sorted(f for j, f in enumerate(modes.frequencies_hz) if j not in (z, rz))
    return rest, modes.frequencies_hz[z], modes.frequencies_hz[rz]


@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_table4_natural_frequencies_within_one_percent(name):
    modes = linearize(preset(name)).modes()
    in_plane, z, rz = classify_modes(modes)
    assert len(in_plane) == 4
    assert in_plane[0] == pytest.approx(in_plane[1], rel=1e-9)  # degenerate pairs
    assert in_plane[2] == pytest.approx(in_plane[3], rel=1e-9)
    printed = TABLE4[name]
    for got, want in zip((in_plane[0], in_plane[2], z, rz), printed):
        assert got == pytest.approx(want, rel=0.01)


def test_hexapod1_is_cube_corner():
    links = preset("hexapod1").links
    directions = np.array([link.direction for link in links])
    distinct = []
    for d in directions:
        if not any(np.allclose(d, e, atol=1e-12) for e in distinct):
            distinct.append(d)
    assert len(distinct) == 3
    gram = np.array(distinct) @ np.array(distinct).T
    np.testing.assert_allclose(gram, np.eye(3), atol=1e-12)
    for e in distinct:
        assert sum(np.allclose(d, e, atol=1e-12) for d in directions) == 2
    r_t = [float(np.linalg.norm(link.pin[:2])) for link in links]
    r_b = [float(np.linalg.norm(link.base_joint[:2])) for link in links]
    np.testing.assert_allclose(r_t, 0.245, rtol=1e-12)
    # 0.245 m is the cube's L sqrt(2/3) = 0.24495 m rounded: r_b = r_t to that rounding,
    # and exactly for the exact cube
    np.testing.assert_allclose(r_b, 0.245, rtol=2e-4)
    cube = hexapod_links(TABLE2_STRUT, r_t=0.3 * math.sqrt(2 / 3), beta=math.pi / 2,
                         gamma=math.atan(math.sqrt(2)))
    np.testing.assert_allclose([np.linalg.norm(link.base_joint[:2]) for link in cube],
                               0.3 * math.sqrt(2 / 3), rtol=1e-12)


ALLOWED = {(1, 1), (2, 2), (3, 3), (4, 4), (5, 5), (6, 6), (1, 5), (2, 4), (4, 2), (5, 1)}
FREQ = np.logspace(-1, 3, 60)


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_symmetric_hexapods_have_only_the_allowed_entries(name, bc):
    H = linearize(preset(name).with_bc(bc)).transfer_matrix(FREQ).H
    scale = np.abs(H).max(axis=(1, 2))[:, None]
    for i in range(1, 7):
        for j in range(1, 7):
            rel = np.abs(H[:, i - 1, j - 1]) / scale[:, 0]
            if (i, j) in ALLOWED:
                assert rel.max() > 1e-6, f"H{i}{j} should be nonzero"
            else:
                assert rel.max() < 1e-12, f"H{i}{j} should vanish, got {rel.max():.2e}"
    np.testing.assert_allclose(H[:, 0, 0], H[:, 1, 1], rtol=1e-10)
    np.testing.assert_allclose(H[:, 3, 3], H[:, 4, 4], rtol=1e-10)
    np.testing.assert_allclose(np.abs(H[:, 0, 4]), np.abs(H[:, 1, 3]), rtol=1e-10)
    np.testing.assert_allclose(np.abs(H[:, 3, 1]), np.abs(H[:, 4, 0]), rtol=1e-10)


def test_chiral_geometry_shows_the_forbidden_entries():
    """Turning the base joints about z (same sense) keeps 3-fold symmetry, breaks the mirror."""
    base = preset("hexapod2")
    twist = 0.2
    c, s = math.cos(twist), math.sin(twist)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    links = []
    for link in base.links:
        chord = rz @ link.base_joint - link.pin
        strut = dataclasses.replace(link.strut, L=float(np.linalg.norm(chord)))
        links.append(dataclasses.replace(link, direction=chord, strut=strut))
    chiral = Manipulator(payload=base.payload, links=links, name="chiral")
    H = linearize(chiral).transfer_matrix(FREQ).H
    scale = np.abs(H).max(axis=(1, 2))
    rel = lambda i, j: (np.abs(H[:, i - 1, j - 1]) / scale).max()  # noqa: E731
    for i, j in [(6, 3), (3, 6), (1, 4), (4, 1), (5, 5)]:
        assert rel(i, j) > 1e-4, f"H{i}{j} should appear for a chiral hexapod"


# --- momentum balance, from hand-derived strut kinematics (independent of the output maps)

def piece_kinematics(link):
    """Velocity maps of the strut pieces from the pin velocity, derived by hand.

    Returns (V_top, V_bottom, W_omega, r_top, r_bottom): velocities = V @ v_pin,
    strut angular velocity = W @ v_pin, rest positions relative to the payload CM.
    """
    n, L, s = link.direction, link.strut.L, link.strut
    Q = np.eye(3) - np.outer(n, n)
    if link.bc == "pin-slider":  # the strut translates: top with the pin, bottom across
        V_top, V_bottom, W = np.eye(3), Q, np.zeros((3, 3))
    else:  # the strut turns about its base joint: e' = -Q v / L
        V_top, V_bottom = np.outer(n, n) + s.eta_t * Q, s.eta_b * Q
        skew_n = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
        W = -skew_n @ Q / L
    base = link.base_joint
    return V_top, V_bottom, W, base - s.eta_t * L * n, base - s.eta_b * L * n


def momentum_residuals(manipulator, frequency_hz):
    model = linearize(manipulator)
    response = model.transfer_matrix(frequency_hz)
    free = [MOTIONS.index(m) for m in model.coordinates]
    g = manipulator.reference_point
    payload = manipulator.payload
    R0 = payload.rotation
    worst = 0.0
    for k, f in enumerate(frequency_hz):
        s = 2j * math.pi * f
        X = np.zeros((6, 6), complex)
        X[free] = np.linalg.solve(s * s * model.M + s * model.C + model.K, model.B)
        velocity = s * X  # payload [v_cm; omega] per unit input (space frame)
        p = payload.mass * velocity[:3]
        h = np.cross(-g, payload.mass * velocity[:3].T).T + payload.inertia_space @ velocity[3:]
        for link in manipulator.links:
            v_pin = velocity[:3] + np.cross(velocity[3:].T, link.pin).T
            V_top, V_bottom, W, r_top, r_bottom = piece_kinematics(link)
            st = link.strut
            p_top, p_bottom = st.m_t * V_top @ v_pin, st.m_b * V_bottom @ v_pin
            p += p_top + p_bottom
            h += (np.cross(r_top - g, p_top.T).T + np.cross(r_bottom - g, p_bottom.T).T
                  + (st.I_t + st.I_b) * W @ v_pin)
        f_in = np.hstack([R0, np.zeros((3, 3))])
        t_in = np.hstack([np.zeros((3, 3)), R0])
        force = f_in - s * p
        moment = t_in + np.cross(-g, f_in.T).T - s * h
        expected = np.vstack([force, moment])
        H = response.H[k]
        worst = max(worst, np.abs(H - expected).max() / np.abs(expected).max())
    return worst


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_momentum_balance_presets(name, bc):
    assert momentum_residuals(preset(name).with_bc(bc), [0.3, 2.0, 17.0, 400.0]) < 1e-9


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators())
def test_momentum_balance_random_geometries(manipulator):
    assert momentum_residuals(manipulator, [0.5, 5.0, 60.0, 900.0]) < 1e-9


# --- limits

@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_massless_struts_make_the_two_bcs_identical(name):
    light = preset(name).massless()
    Hs = linearize(light.with_bc("pin-slider")).transfer_matrix(FREQ).H
    Hp = linearize(light.with_bc("pin-pin")).transfer_matrix(FREQ).H
    np.testing.assert_allclose(Hp, Hs, rtol=0, atol=1e-12 * np.abs(Hs).max())


def slope_db_per_decade(model, i, j, f1, f2):
    H = model.transfer_matrix([f1, f2]).H[:, i - 1, j - 1]
    return 20 * (np.log10(abs(H[1])) - np.log10(abs(H[0]))) / np.log10(f2 / f1)


@pytest.mark.parametrize("name", PRESET_HEXAPODS)
def test_real_struts_plateau_for_pin_pin_and_roll_off_for_pin_slider(name):
    pin_pin = linearize(preset(name).with_bc("pin-pin"))
    pin_slider = linearize(preset(name))
    corner = TABLE2_STRUT.k / (2 * math.pi * TABLE2_STRUT.c)  # ~110 Hz
    for i in (1, 3):
        assert abs(slope_db_per_decade(pin_pin, i, i, 200.0, 1000.0)) < 1.0
        assert abs(slope_db_per_decade(pin_pin, i, i, 1e3, 1e5)) < 0.01
        assert slope_db_per_decade(pin_slider, i, i, 300 * corner, 3000 * corner) == \
            pytest.approx(-20.0, abs=0.1)
    undamped = dataclasses.replace(TABLE2_STRUT, c=0.0)
    geometry = {"hexapod1": dict(beta=math.pi / 2, gamma=math.atan(math.sqrt(2))),
                "hexapod2": dict(beta=math.pi / 2, gamma=math.pi / 2),
                "hexapod3": dict(beta=2 * math.pi / 5, gamma=3 * math.pi / 5,
                                 phi_t=math.pi / 6)}[name]
    links = hexapod_links(undamped, r_t=0.245, cm_below=0.03, **geometry)
    model = linearize(Manipulator(payload=preset(name).payload, links=links))
    for i in (1, 3):
        assert slope_db_per_decade(model, i, i, 1e2, 1e4) == pytest.approx(-40.0, abs=0.1)


def test_bipod_plateau_is_the_closed_form_lambda():
    """Sec. 2.3: for an input along strut 1 the shear reaction at B2 tends to lambda."""
    bipod = preset("bipod")
    s = TABLE2_STRUT
    m_p = bipod.payload.mass
    m_dyn = m_p + s.m_t + s.eta_t * s.m_t + s.eta_b * s.m_b
    I_s = s.I_t + s.I_b + (s.m_t * s.eta_t ** 2 + s.m_b * s.eta_b ** 2) * s.L ** 2
    lam = m_dyn * s.L ** 2 / (I_s + (m_p + s.m_t) * s.L ** 2) - 1
    assert lam == pytest.approx(5.436e-3, rel=1e-4)
    n1 = bipod.links[0].direction
    response = linearize(bipod).transfer_matrix([1e4, 1e6], links=True)
    shear = response.links[:, 1, :3, :3] @ n1 @ n1  # B2 force along x1 per unit input along x1
    assert abs(shear[-1]) == pytest.approx(lam, rel=1e-6)
    assert 20 * math.log10(abs(shear[-1])) == pytest.approx(-45.3, abs=0.05)
    slider = linearize(bipod.with_bc("pin-slider")).transfer_matrix([1e6], links=True)
    assert abs(slider.links[0, 1, :3, :3] @ n1 @ n1) < 1e-6 * lam


# --- linearisation against finite differences of the nonlinear link equations

@pytest.mark.slow
@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_symbolic_linearisation_equals_finite_differences(bc):
    rng = np.random.default_rng(3)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    params = [*n, *rng.normal(size=3) * 0.2, *rng.normal(size=3) * 0.2,
              0.3, 5e3, 7.2, 0.7, 0.6, 2.5e-3, 0.2, 0.4, 1.9e-3]
    num = codegen.numeric_nonlinear(bc)
    lin = symbolic_links.derive(bc)
    values = {getattr(lin.symbols, name): v for name, v in zip(symbolic_links.PARAMETERS, params)}
    M0 = np.array(lin.M0.subs(values), dtype=float)
    K0 = np.array(lin.K0.subs(values), dtype=float)
    C0 = np.array(lin.C0.subs(values), dtype=float)
    F = [np.array(m.subs(values), dtype=float) for m in lin.force_uva]
    Cp = [np.array(m.subs(values), dtype=float) for m in lin.couple_uva]
    eps = 1e-6
    zero = np.zeros(3)

    def h(u, v):
        return num.pin_dynamics(*params, *u, *v)[1][:, 0]

    def wrench(u, v, a):
        force, couple = num.base_wrench(*params, *u, *v, *a)
        return force[:, 0], couple[:, 0]

    for k in range(3):
        e = np.eye(3)[k] * eps
        np.testing.assert_allclose((h(e, zero) - h(-e, zero)) / (2 * eps), K0[:, k],
                                   atol=1e-6 * np.abs(K0).max())
        np.testing.assert_allclose((h(zero, e) - h(zero, -e)) / (2 * eps), C0[:, k],
                                   atol=1e-6 * np.abs(C0).max() + 1e-12)
        for which, (Fm, Cm) in enumerate(zip(F, Cp)):
            args = [zero, zero, zero]
            args[which] = e
            plus = wrench(*args)
            args[which] = -e
            minus = wrench(*args)
            scale = max(np.abs(Fm).max(), np.abs(Cm).max(), 1.0)
            np.testing.assert_allclose((plus[0] - minus[0]) / (2 * eps), Fm[:, k],
                                       atol=1e-6 * scale)
            np.testing.assert_allclose((plus[1] - minus[1]) / (2 * eps), Cm[:, k],
                                       atol=1e-6 * scale)
    M_rest = num.pin_dynamics(*params, *zero, *zero)[0]
    np.testing.assert_allclose(M_rest, M0, rtol=1e-12, atol=1e-15)


def test_pin_slider_base_wrench_matches_the_paper_with_one_minus_eta_s():
    """Axial force only (eq. f_out) and couple (1 - eta_s) L m_s n x a (Sec. 4.3; see
    docs/paper_notes.rst)."""
    strut = dataclasses.replace(TABLE2_STRUT, eta_t=0.55, eta_b=0.1)  # eta_s != 0.5
    lin = symbolic_links.derive("pin-slider")
    n = np.array([0.3, -0.5, -0.8])
    n /= np.linalg.norm(n)
    values = {getattr(lin.symbols, k): v for k, v in zip(
        symbolic_links.PARAMETERS, [*n, 0, 0, 0, 0, 0, 0, *strut.to_dict().values()])}
    Fu, Fv, Fa = (np.array(m.subs(values), dtype=float) for m in lin.force_uva)
    Ca = np.array(lin.couple_uva[2].subs(values), dtype=float)
    np.testing.assert_allclose(Fu, strut.k * np.outer(n, n), atol=1e-12)
    np.testing.assert_allclose(Fv, strut.c * np.outer(n, n), atol=1e-12)
    np.testing.assert_allclose(Fa, 0, atol=1e-12)
    skew_n = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    expected = -(1 - strut.eta_s) * strut.L * strut.m_s * skew_n
    np.testing.assert_allclose(Ca, expected, atol=1e-12)


def test_state_space_matches_the_vectorised_transfer_matrix():
    import control
    model = linearize(preset("hexapod3"))
    f = np.logspace(-1, 3, 40)
    H = model.transfer_matrix(f).H
    response = control.frequency_response(model.state_space(), 2 * np.pi * f)
    Hc = np.moveaxis(response.complex, -1, 0)
    assert np.abs(Hc - H).max() <= 1e-9 * np.abs(H).max()


def test_printed_moment_definition_drops_the_joint_couples():
    physical = linearize(preset("hexapod2")).transfer_matrix([1e3]).H[0]
    printed = linearize(preset("hexapod2"), joint_moments=False).transfer_matrix([1e3]).H[0]
    assert_transfer_close(printed[None, :3], physical[None, :3], rtol=1e-12)
    # pin-slider: the plateau lives in the joint couples; without them M rolls off
    assert abs(printed[3, 3]) < 0.1 * abs(physical[3, 3])


def test_per_link_forces_sum_to_the_total():
    model = linearize(preset("hexapod3").with_bc("pin-pin"))
    response = model.transfer_matrix([0.7, 30.0], links=True)
    np.testing.assert_allclose(response.links[:, :, :3].sum(1), response.H[:, :3],
                               rtol=0, atol=1e-12 * np.abs(response.H).max())


@pytest.mark.parametrize("name", ["hexapod3", "bipod"])
def test_modal_and_direct_evaluations_agree(name):
    model = linearize(preset(name).with_bc("pin-pin"))
    f = np.logspace(-1, 5, 200)
    a = model.transfer_matrix(f, links=True, method="modal")
    b = model.transfer_matrix(f, links=True, method="solve")
    scale = np.abs(b.H).max(axis=(1, 2))[:, None, None]
    assert (np.abs(a.H - b.H) / scale).max() < 1e-11
    assert np.abs(a.links - b.links).max() < 1e-11 * np.abs(b.links).max()


def test_a_non_identity_payload_orientation_rotates_the_inputs():
    base = preset("hexapod2")
    # a quarter turn about z (psi): body x = space y; the inertia is axisymmetric
    turned = dataclasses.replace(base, payload=dataclasses.replace(
        base.payload, orientation=(math.pi / 2, 0.0, 0.0)))
    H0 = linearize(base).transfer_matrix([5.0]).H[0]
    H1 = linearize(turned).transfer_matrix([5.0]).H[0]
    # body-frame Fx now points along space y: column 1 of H1 equals column 2 of H0
    np.testing.assert_allclose(H1[:, 0], H0[:, 1], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(H1[:, 3], H0[:, 4], rtol=1e-10, atol=1e-14)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators())
def test_mass_and_stiffness_equal_the_hand_derived_energies(manipulator):
    """M from the kinetic energy of the hand-derived piece velocities, K from the springs."""
    model = linearize(manipulator)
    payload = manipulator.payload
    M = np.zeros((6, 6))
    M[:3, :3] = payload.mass * np.eye(3)
    M[3:, 3:] = payload.inertia_space
    K = np.zeros((6, 6))
    C = np.zeros((6, 6))
    for link in manipulator.links:
        d = link.pin
        J = np.hstack([np.eye(3), -np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]],
                                             [-d[1], d[0], 0]])])
        V_top, V_bottom, W, _, _ = piece_kinematics(link)
        st = link.strut
        M += J.T @ (st.m_t * V_top.T @ V_top + st.m_b * V_bottom.T @ V_bottom
                    + (st.I_t + st.I_b) * W.T @ W) @ J
        nn = np.outer(link.direction, link.direction)
        K += st.k * J.T @ nn @ J
        C += st.c * J.T @ nn @ J
    np.testing.assert_allclose(model.M, M, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(model.K, K, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(model.C, C, rtol=1e-12, atol=1e-12)
