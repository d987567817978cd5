"""Closed forms of the pin-pin bipod (Sec. 2.2-2.3) against the paper and the engine."""

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hexlin.errors import ModelError
from hexlin.description.geometry import PLANAR_BIPOD_LOCKS, TABLE2_STRUT, bipod_links, preset
from hexlin.engines import linearize
from hexlin.description.model import Manipulator, Payload, Strut
from hexlin.symbolic import bipod

F_GRID = np.logspace(-1, 3, 300)          # 0.1-1000 Hz
TABLE2 = bipod.parameters_from_strut(TABLE2_STRUT, 25.0)


def strut_axes(beta=math.pi / 2):
    """The paper's x_1, x_2 unit vectors in the engine's space frame (see bipod docs)."""
    h = beta / 2
    return np.array([math.sin(h), 0.0, math.cos(h)]), np.array([-math.sin(h), 0.0, math.cos(h)])


def input_direction(alpha, beta=math.pi / 2):
    h = beta / 2
    return np.array([math.sin(h - alpha), 0.0, math.cos(h - alpha)])


def bipod_model(values, beta=math.pi / 2):
    strut = Strut(**{k: v for k, v in values.items() if k != "m_p"})
    return Manipulator(payload=Payload(mass=values["m_p"], inertia=[1.0, 1.0, 1.0]),
                       links=bipod_links(strut, angle=beta), locked=PLANAR_BIPOD_LOCKS,
                       name="bipod")


def engine_response(manipulator, alpha, beta=math.pi / 2, f=F_GRID):
    """Paper-sign base-joint TF vectors [x_1, x_2] of both links and the total."""
    response = linearize(manipulator).transfer_matrix(f, links=True)
    d = input_direction(alpha, beta)
    e1, e2 = strut_axes(beta)
    basis = np.array([e1, e2])                   # orthonormal for beta = pi/2
    per_link = response.links[:, :, 0:3, 0:3] @ d    # force ON the base, (n_f, 2, 3)
    b1 = -per_link[:, 0] @ basis.T
    b2 = -per_link[:, 1] @ basis.T
    total = -(response.H[:, 0:3, 0:3] @ d) @ basis.T
    return b1, b2, total


def rel(a, b, floor=0.0):
    """Largest relative deviation of a from b over the frequency grid.

    ``floor`` (per unit input force) keeps exact zeros (lambda = 0) from dividing 0 by 0.
    """
    a, b = np.asarray(a), np.asarray(b)
    if a.ndim == 1:
        a, b = a[:, None], b[:, None]
    scale = np.maximum(np.linalg.norm(b, axis=-1), floor)
    return float(np.max(np.linalg.norm(a - b, axis=-1) / scale))


bipod_values = st.fixed_dictionaries({
    "L": st.floats(0.1, 0.6), "k": st.floats(1e3, 2e4), "c": st.floats(0.0, 30.0),
    "eta_t": st.floats(0.3, 1.0), "m_t": st.floats(0.0, 2.0), "I_t": st.floats(0.0, 1e-2),
    "eta_b": st.floats(0.0, 0.6), "m_b": st.floats(0.0, 2.0), "I_b": st.floats(0.0, 1e-2),
    "m_p": st.floats(5.0, 60.0)})


# ----------------------------------------------------------------- Table 2 numbers

def test_table2_lambda_and_plateau():
    c = bipod.coefficients(TABLE2)
    assert c["m_dyn"] == pytest.approx(26.1, rel=1e-14)
    assert c["I_s"] == pytest.approx(0.0323, rel=1e-13)
    assert round(c["lambda"], 6) == 5.436e-3
    assert round(20 * math.log10(c["lambda"]), 1) == -45.3
    # exact arithmetic: lambda = 26.1 * 0.09 / (0.0323 + 25.6 * 0.09) - 1 = 0.0127 / 2.3363
    exact = Fraction("26.1") * Fraction("0.09") / (Fraction("0.0323") + Fraction("25.6")
                                                   * Fraction("0.09")) - 1
    assert c["lambda"] == pytest.approx(float(exact), rel=1e-12)
    assert exact == Fraction(127, 23363)


def test_lambda_zero_for_massless_struts_symbolic():
    p, r = bipod.symbols(), bipod.derive()
    assert sp.simplify(r.lam.subs({p.m_t: 0, p.m_b: 0, p.I_t: 0, p.I_b: 0})) == 0
    assert sp.simplify(r.m_dyn.subs({p.m_t: 0, p.m_b: 0}) - p.m_p) == 0


@settings(max_examples=25, deadline=None)
@given(bipod_values)
def test_lambda_zero_for_massless_struts_numeric(values):
    values = {**values, "m_t": 0.0, "m_b": 0.0, "I_t": 0.0, "I_b": 0.0}
    assert bipod.coefficients(values)["lambda"] == 0.0
    tf = bipod.transfer_functions(values, F_GRID)
    assert np.all(tf["shear"] == 0)
    np.testing.assert_allclose(tf["total"], tf["ideal"], rtol=1e-13)


def test_high_frequency_limits():
    p, r = bipod.symbols(), bipod.derive()
    assert r.limit_axial == 0
    assert r.limit_shear == p.lam
    tf = bipod.transfer_functions(TABLE2, [1e6])
    lam = bipod.coefficients(TABLE2)["lambda"]
    assert abs(tf["shear"][0] - lam) < 1e-6 * lam
    assert abs(tf["axial"][0]) < 1e-5


def test_printed_tfs_solve_the_momentum_balances():
    r = bipod.derive()
    assert sp.cancel(bipod.full(r.tf_axial) - r.tf_axial_balance) == 0
    assert sp.cancel(bipod.full(r.tf_shear) - r.tf_shear_balance) == 0


def test_effective_mass_identity():
    # m_dyn / (lambda + 1) = m_p + m_t + I_s / L^2: the inertia the payload feels
    r = bipod.derive()
    assert sp.simplify(r.m_dyn / (r.lam + 1) - r.M_eff) == 0


# -------------------------------------------------------------- against the engine

@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.0, 0.4, math.pi / 2, 2.5, -1.1])
def test_table2_matches_engine(alpha):
    b1, b2, total = engine_response(preset("bipod"), alpha)
    tf = bipod.transfer_functions(TABLE2, F_GRID, alpha=alpha)
    assert rel(tf["b1"], b1) < 1e-9
    assert rel(tf["b2"], b2) < 1e-9
    assert rel(tf["b1"] + tf["b2"], total) < 1e-9
    major = bipod.lissajous_axes(total)[0]
    assert rel(tf["total_magnitude"], major) < 1e-9
    # the orthogonal bipod's total is along the input: a degenerate (line) ellipse
    assert rel(tf["total_magnitude"], np.abs(tf["total"])) < 1e-12


@pytest.mark.slow
def test_table2_axial_shear_match_engine_alpha0():
    b1, b2, total = engine_response(preset("bipod"), 0.0)
    tf = bipod.transfer_functions(TABLE2, F_GRID)
    assert rel(tf["axial"], b1[:, 0]) < 1e-9            # F_1 along x_1
    assert rel(tf["shear"], b2[:, 0]) < 1e-9            # F_2 along x_1 (shear of strut 2)
    assert rel(tf["total"], total[:, 0]) < 1e-9
    assert np.max(np.abs(b1[:, 1])) < 1e-12 and np.max(np.abs(b2[:, 1])) < 1e-12
    # the preset reproduces the paper's sign: F_1 -> -1 at low frequency
    assert b1[0, 0].real == pytest.approx(-1.0, abs=1e-2)


@settings(max_examples=15, deadline=None)
@given(bipod_values, st.floats(-math.pi, math.pi))
def test_random_bipods_match_engine(values, alpha):
    b1, b2, total = engine_response(bipod_model(values), alpha)
    tf = bipod.transfer_functions(values, F_GRID, alpha=alpha)
    # relative 1e-9, or absolute 1e-13 of the input force or of the largest link force
    # (the engine's round-off where the closed form is exactly 0, i.e. lambda = 0)
    floor = 1e-4 * np.maximum.reduce([np.linalg.norm(b1, axis=-1),
                                      np.linalg.norm(b2, axis=-1), np.ones(len(F_GRID))])
    assert rel(tf["b1"] + tf["b2"], total, floor) < 1e-9
    assert rel(tf["b1"], b1, floor) < 1e-9
    assert rel(tf["b2"], b2, floor) < 1e-9


# --------------------------------------------------------------------- Lissajous

parts = st.floats(-10, 10).filter(lambda x: x == 0 or abs(x) > 1e-6)
complex_2vectors = st.lists(st.tuples(parts, parts),
                            min_size=2, max_size=2).map(
    lambda v: np.array([complex(a, b) for a, b in v]))


@settings(max_examples=60, deadline=None)
@given(complex_2vectors)
def test_lissajous_major_axis_is_max_over_period(v):
    t = np.linspace(0.0, 2 * math.pi, 40001)
    trace = np.real(v[:, None] * np.exp(1j * t))            # (2, n_t)
    radius = np.linalg.norm(trace, axis=0)
    major, minor = bipod.lissajous_axes(v)
    scale = max(np.linalg.norm(v), 1e-300)
    assert major == pytest.approx(radius.max(), rel=1e-7, abs=1e-12 * scale)
    # the sampled minimum of a near-line ellipse is only first-order accurate
    assert minor == pytest.approx(radius.min(), rel=1e-6, abs=1e-4 * scale)
    assert radius.max() <= major * (1 + 1e-12) + 1e-300
    # singular values of [Re v, Im v]
    sv = np.linalg.svd(np.column_stack([v.real, v.imag]), compute_uv=False)
    assert major == pytest.approx(sv[0], rel=1e-10, abs=1e-12 * scale)


def test_lissajous_symbolic_matches_numeric():
    v1, v2 = sp.symbols("v1 v2")
    expr = sp.lambdify((v1, v2), bipod.lissajous_major_expr(v1, v2), "numpy")
    rng = np.random.default_rng(3)
    v = rng.normal(size=(20, 2)) + 1j * rng.normal(size=(20, 2))
    np.testing.assert_allclose(expr(v[:, 0], v[:, 1]), bipod.lissajous_axes(v)[0],
                               rtol=1e-13)


def test_lissajous_of_non_degenerate_ellipse_against_engine():
    # A non-orthogonal massless bipod: total force not along the input, a true ellipse
    beta, alpha = 2 * math.pi / 3, 0.3
    values = {**TABLE2, "m_t": 0.0, "m_b": 0.0, "I_t": 0.0, "I_b": 0.0}
    manipulator = bipod_model(values, beta=beta)
    response = linearize(manipulator).transfer_matrix(F_GRID)
    total = -(response.H[:, 0:3, 0:3] @ input_direction(alpha, beta))[:, [0, 2]]
    s = 2j * math.pi * F_GRID
    args = [values[n] for n in bipod.PARAMETERS]
    vector = np.stack(bipod.numeric().tf_ideal_vector(*args, s, beta, alpha), axis=-1)
    # vector is in the (x_1, normal) Cartesian frame of strut 1; rotate to space (x, z)
    e1 = strut_axes(beta)[0][[0, 2]]
    normal = np.array([-e1[1], e1[0]])        # e_1 turned towards e_2 by pi/2 in (x, z)
    space = vector[:, :1] * e1 + vector[:, 1:] * normal
    assert rel(space, total) < 1e-9
    major, minor = bipod.lissajous_axes(space)
    assert np.max(minor / major) > 1e-3       # really an ellipse, not a line
    assert rel(major, bipod.lissajous_axes(total)[0]) < 1e-9


# -------------------------------------------------------- massless idealisation

@pytest.mark.slow
def test_orthogonal_massless_direction_independent_symbolic():
    assert bipod.is_direction_independent(sp.pi / 2)
    assert bipod.is_direction_independent(math.pi / 2)
    assert not bipod.is_direction_independent(sp.pi / 3)
    p, r = bipod.symbols(), bipod.derive()
    ortho = {p.beta: sp.pi / 2}
    assert sp.simplify(r.k_bar.subs(ortho) - p.k) == 0
    assert sp.simplify(r.c_bar.subs(ortho) - p.c) == 0
    assert sp.simplify(r.tf_ideal_aligned.subs(ortho) - r.tf_ideal.subs(ortho)) == 0


def test_orthogonal_massless_engine_same_for_every_alpha():
    values = {**TABLE2, "m_t": 0.0, "m_b": 0.0, "I_t": 0.0, "I_b": 0.0}
    response = linearize(preset("bipod").massless()).transfer_matrix(F_GRID)
    s = 2j * math.pi * F_GRID
    args = [values[n] for n in bipod.PARAMETERS]
    reference = bipod.numeric().tf_ideal(*args, s, math.pi / 2, 0.0)
    for alpha in np.linspace(-math.pi, math.pi, 13):
        d = input_direction(alpha)
        aligned = -np.einsum("i,fij,j->f", d, response.H[:, 0:3, 0:3], d)
        assert rel(aligned, reference) < 1e-12
        assert bipod.idealised(values, math.pi / 2, alpha)["k_bar"] == pytest.approx(
            values["k"], rel=1e-14)


@pytest.mark.parametrize("beta", [math.pi / 3, 2 * math.pi / 3, 1.9])
def test_idealised_k_bar_exact_on_principal_directions(beta):
    values = {**TABLE2, "m_t": 0.0, "m_b": 0.0, "I_t": 0.0, "I_b": 0.0}
    response = linearize(bipod_model(values, beta=beta)).transfer_matrix(F_GRID)
    s = 2j * math.pi * F_GRID
    args = [values[n] for n in bipod.PARAMETERS]
    fn = bipod.numeric()
    for alpha in (beta / 2, beta / 2 + math.pi / 2):     # bisector and its normal
        d = input_direction(alpha, beta)
        aligned = -np.einsum("i,fij,j->f", d, response.H[:, 0:3, 0:3], d)
        assert rel(fn.tf_ideal(*args, s, beta, alpha), aligned) < 1e-9
        k_bar = bipod.idealised(values, beta, alpha)["k_bar"]
        stiffness = values["k"] * ((d @ strut_axes(beta)[0]) ** 2 + (d @ strut_axes(beta)[1]) ** 2)
        assert k_bar == pytest.approx(stiffness, rel=1e-12)
    # off the principal directions the 1-DOF model is only the projection; the exact
    # aligned TF depends on alpha
    a = [-np.einsum("i,fij,j->f", input_direction(x, beta), response.H[:, 0:3, 0:3],
                    input_direction(x, beta)) for x in (0.0, 0.5)]
    assert rel(a[0], a[1]) > 1e-3


# ------------------------------------------------------------------ lambda = 0

def test_lambda_zero_design_i_t_and_engine_has_no_shear_plateau():
    design = bipod.solve_lambda_zero("I_t", TABLE2)
    assert design.value == pytest.approx(0.0152, rel=1e-12)
    assert abs(design.lam) < 1e-12
    assert abs(bipod.coefficients(design.parameters)["lambda"]) < 1e-12
    manipulator = bipod_model(design.parameters)
    b1_0, b2_0, _ = engine_response(preset("bipod"), 0.0)
    for alpha in (0.0, 0.7, math.pi / 2):
        b1, b2, total = engine_response(manipulator, alpha)
        # shear = the component across each strut: x_2 for strut 1, x_1 for strut 2
        assert np.max(np.abs(b1[:, 1])) < 1e-9
        assert np.max(np.abs(b2[:, 0])) < 1e-9
        # the total rolls off like the massless bipod (no plateau)
        high = np.linalg.norm(total[-1])
        assert high < 1e-3 and high < 0.1 * abs(b2_0[-1, 0])
    assert abs(b2_0[-1, 0]) == pytest.approx(5.436e-3, rel=1e-3)   # the original has one


def test_lambda_zero_eta_t_two_roots():
    values = {**TABLE2, "I_t": 0.01}
    design = bipod.solve_lambda_zero("eta_t", values)
    assert len(design.solutions) == 2
    low, high = design.solutions
    assert low + high == pytest.approx(1.0, rel=1e-12)      # eta and 1 - eta
    assert design.value == high                             # the one closest to 0.7
    for eta in design.solutions:
        assert abs(bipod.coefficients({**values, "eta_t": eta})["lambda"]) < 1e-12


@pytest.mark.parametrize("parameter", bipod.DESIGN_PARAMETERS)
def test_lambda_zero_closed_forms_are_roots(parameter):
    p, r = bipod.symbols(), bipod.derive()
    for root in bipod.lambda_zero_solutions(parameter):
        assert sp.simplify(r.lambda_numerator.subs(getattr(p, parameter), root)) == 0


@settings(max_examples=40, deadline=None)
@given(bipod_values, st.sampled_from(bipod.DESIGN_PARAMETERS))
def test_lambda_zero_design_random(values, parameter):
    try:
        design = bipod.solve_lambda_zero(parameter, values)
    except ModelError as error:
        assert str(error).startswith(f"{parameter}:")
        assert "no physical" in str(error) or "any value" in str(error)
        # independent check: no admissible root on a dense scan of the range
        lo, hi = {"L": (1e-3, 10.0), "eta_t": (0.0, 1.0), "eta_b": (0.0, 1.0)}.get(
            parameter, (0.0, 10.0))
        grid = np.linspace(lo, hi, 20001)
        lam = np.array([bipod.coefficients({**values, parameter: x})["lambda"]
                        for x in grid[::400]])
        lam = np.where(np.abs(lam) < 1e-12, 0.0, lam)   # round-off is not a sign change
        assert np.all(lam >= 0) or np.all(lam <= 0)     # no sign change: no root
        return
    assert abs(design.lam) < 1e-12
    assert bipod.check_value(parameter, design.value) == design.value


def test_lambda_zero_no_physical_solution_names_parameter():
    with pytest.raises(ModelError, match=r"^m_t: no physical lambda = 0 design.*m_t = -0\.07"):
        bipod.solve_lambda_zero("m_t", TABLE2)
    with pytest.raises(ModelError, match=r"^eta_b: .*between 0 and 1"):
        bipod.solve_lambda_zero("eta_b", TABLE2)
    for name in ("k", "c", "m_p"):
        with pytest.raises(ModelError, match=rf"^{name}: lambda does not depend on {name}"):
            bipod.solve_lambda_zero(name, TABLE2)


# -------------------------------------------------------------- shear dominance

def test_shear_dominance_frequency_definition():
    for damped in (True, False):
        f_x = bipod.shear_dominance_frequency(TABLE2, damped_ideal=damped)
        key = "ideal" if damped else "ideal_undamped"
        tf = bipod.transfer_functions(TABLE2, [f_x])
        assert abs(tf["shear"][0]) == pytest.approx(abs(tf[key][0]), rel=1e-9)
        above = bipod.transfer_functions(TABLE2, np.logspace(math.log10(f_x * 1.001), 5, 400))
        assert np.all(np.abs(above["shear"]) > np.abs(above[key]))
        just_below = bipod.transfer_functions(TABLE2, [f_x * 0.999])
        assert abs(just_below["shear"][0]) < abs(just_below[key][0])
    lam = bipod.coefficients(TABLE2)["lambda"]
    estimate = math.sqrt(TABLE2["k"] / (lam * TABLE2["m_p"])) / (2 * math.pi)
    assert bipod.shear_dominance_frequency(TABLE2, damped_ideal=False) == pytest.approx(
        estimate, rel=0.01)
    massless = {**TABLE2, "m_t": 0.0, "m_b": 0.0, "I_t": 0.0, "I_b": 0.0}
    assert bipod.shear_dominance_frequency(massless) is None


# ---------------------------------------------------------------- input checking

def test_parameters_are_checked_not_evaluated():
    with pytest.raises(ModelError, match=r"^k: must be a number, got '5e3'"):
        bipod.coefficients({**TABLE2, "k": "5e3"})
    with pytest.raises(ModelError, match="unknown bipod parameter '__import__'"):
        bipod.coefficients({**TABLE2, "__import__": 1.0})
    with pytest.raises(ModelError, match=r"^eta_t: must be a number between 0 and 1"):
        bipod.coefficients({**TABLE2, "eta_t": 1.5})
    with pytest.raises(ModelError, match=r"^m_b: must be a finite number >= 0, got -1.0"):
        bipod.coefficients({**TABLE2, "m_b": -1.0})
    with pytest.raises(ModelError, match=r"^L: missing"):
        bipod.coefficients({k: v for k, v in TABLE2.items() if k != "L"})
    with pytest.raises(ModelError, match="unknown bipod parameter"):
        bipod.solve_lambda_zero("os.system('x')", TABLE2)
    with pytest.raises(ModelError, match="frequency_hz"):
        bipod.transfer_functions(TABLE2, [0.0, 1.0])
    with pytest.raises(ModelError, match="beta"):
        bipod.idealised(TABLE2, beta=math.pi)
