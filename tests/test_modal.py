"""The one modal form (hexlin.engines.modal) and the LinearSystem interface on rigid ground."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexlin.description.geometry import preset
from hexlin.description.joints import JointStiffness
from hexlin.description.rotors import Rotor
from hexlin.engines import linearize
from hexlin.engines.constrained import linearize_compliant
from hexlin.engines.modal import ModalForm
from hexlin.engines.system import LinearSystem

EPS = np.finfo(float).eps


def _models():
    m = preset("hexapod2")
    joint = JointStiffness(axial=None, shear=4e5, bending=30.0, torsion=20.0,
                           shear_damping=0.5)
    spinning = linearize(dataclasses.replace(m, rotors=(Rotor(name="RW1",
                                                              polar_inertia=0.05),)))
    return {"hexapod1": linearize(preset("hexapod1")), "hexapod3": linearize(preset("hexapod3")),
            "compliant": linearize_compliant(m, base_joint=joint),
            "spinning": spinning.at_speed(3000.0)}


@pytest.fixture(scope="module")
def models():
    return _models()


def test_every_model_on_rigid_ground_is_a_linear_system(models):
    for name, model in models.items():
        assert isinstance(model, LinearSystem), name
        assert not type(model).__abstractmethods__, name
        H = model.transfer_matrix([1.0, 10.0])
        assert H.H.shape == (2, 6, 6)
        p = model.poles()
        assert len(p) == 2 * model.n
        assert np.all(np.diff(np.abs(p)) >= -1e-12 * np.abs(p).max()), name


def test_poles_are_the_roots_of_the_dynamic_stiffness(models):
    """det(lambda^2 M + lambda C + K) = 0: the smallest singular value of the dynamic
    stiffness at each pole is round-off against its size there."""
    for name, model in models.items():
        for lam in model.poles():
            Z = lam ** 2 * model.M + lam * model.C + model.K
            sv = np.linalg.svd(Z, compute_uv=False)
            assert sv[-1] <= 1e-7 * sv[0], (name, lam)


def _diagonal(model, m, c, k):
    return dataclasses.replace(model, M=np.diag(m), C=np.diag(c), K=np.diag(k),
                               plant_source=None)


def test_damping_ratios_of_uncoupled_oscillators_are_c_over_2_sqrt_km():
    """Six uncoupled 1-DOF oscillators: zeta = c / (2 sqrt(k m)), sorted by frequency."""
    base = linearize(preset("hexapod2"))
    m = np.array([3.0, 1.5, 8.0, 0.2, 0.4, 0.1])
    k = np.array([2e3, 9e3, 1e3, 50.0, 700.0, 2e3])
    c = np.array([1.0, 20.0, 3.0, 0.5, 2.0, 0.01])
    model = _diagonal(base, m, c, k)
    order = np.argsort(np.sqrt(k / m))
    expected = (c / (2 * np.sqrt(k * m)))[order]
    assert np.allclose(model.damping_ratios(), expected, rtol=1e-12, atol=0)
    # the undamped frequencies are sqrt(k / m), the damping left out
    assert np.allclose(model.natural_frequencies(), np.sqrt(k / m)[order] / (2 * np.pi),
                       rtol=1e-12)


def test_proportional_damping_ratios_and_pole_moduli(models):
    """C = a M + b K: zeta_i = a / (2 w_i) + b w_i / 2 and |lambda_i| = w_i (the undamped
    frequency), for the rigid-ground model's undamped modes."""
    model = models["hexapod3"]
    a, b = 0.8, 2e-4
    damped = dataclasses.replace(model, C=a * model.M + b * model.K)
    w = 2 * np.pi * damped.natural_frequencies()
    assert np.allclose(damped.damping_ratios(), a / (2 * w) + b * w / 2, rtol=1e-9)
    p = damped.poles()
    assert np.allclose(np.abs(p[p.imag > 0]), w, rtol=1e-9)


def _stable(rng, n):
    """A random real state matrix with its eigenvalues in Re < -0.1."""
    A = rng.normal(size=(n, n))
    return A - (np.linalg.eigvals(A).real.max() + rng.uniform(0.1, 2.0)) * np.eye(n)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(1, 12), m=st.integers(1, 3),
       p=st.integers(1, 3), estimate=st.sampled_from(["2-norm", "1-norm", "1-norm estimate"]))
def test_modal_form_equals_the_direct_solve(seed, n, m, p, estimate):
    """H(s) = C (sI - A)^-1 B + D, to the accuracy its condition allows: the modal
    form's error is about cond(V) eps |C| |B| / dist(s, poles), the solve's cond(sI - A)
    eps |H|."""
    rng = np.random.default_rng(seed)
    A = _stable(rng, n)
    B, C, D = rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))
    form = ModalForm.of(A, B, C, D, estimate=estimate)
    if not form.accepted:
        assert form.condition > form.limit or form.inputs is None
        return
    s = 2j * np.pi * np.geomspace(1e-3, 1e3, 9)
    H = form.transfer(s)
    kappa_V = np.linalg.cond(form.vectors)
    for k, sk in enumerate(s):
        Z = sk * np.eye(n) - A
        direct = C @ np.linalg.solve(Z, B) + D
        gap = np.abs(sk - form.poles).min()
        tol = 1e3 * n * EPS * (kappa_V * np.linalg.norm(C, 2) * np.linalg.norm(B, 2) / gap
                               + np.linalg.cond(Z) * np.linalg.norm(direct, 2)
                               + np.linalg.norm(D, 2))
        assert np.abs(H[k] - direct).max() <= tol


@pytest.mark.parametrize("estimate", ["2-norm", "1-norm", "1-norm estimate", None])
def test_the_batched_form_is_a_loop_of_single_forms(estimate):
    rng = np.random.default_rng(7)
    n, m, p, N = 6, 2, 3, 5
    A = np.array([_stable(rng, n) for _ in range(N)])
    A[3, 0, 0] = np.inf  # never decomposed
    B, C, D = rng.normal(size=(N, n, m)), rng.normal(size=(N, p, n)), rng.normal(size=(N, p, m))
    rows = np.array([True, True, False, True, True])  # row 2 left out by the caller
    batch = ModalForm.of(A, B, C, D, estimate=estimate, rows=rows)
    assert batch.batched and not batch.accepted[2] and not batch.accepted[3]
    s = 2j * np.pi * np.array([0.1, 3.0, 40.0])
    H = batch.transfer(s)
    live = np.flatnonzero(batch.accepted)
    assert len(H) == len(live) == 3
    for row, k in zip(H, live):
        single = ModalForm.of(A[k], B[k], C[k], D[k], estimate=estimate)
        assert bool(single.accepted)
        assert np.allclose(batch.poles[k], single.poles, rtol=1e-13, atol=0)
        if estimate is not None:
            assert batch.condition[k] == pytest.approx(float(single.condition), rel=1e-12)
        scale = np.abs(single.transfer(s)).max()
        assert np.abs(row - single.transfer(s)).max() <= 1e-12 * scale


def test_an_ill_conditioned_form_is_refused_by_every_estimate():
    """A nearly defective A (a Jordan block split by 1e-9): cond(V) ~ 1e9 > the limit."""
    A = np.array([[-1.0, 1.0], [0.0, -1.0 - 1e-9]])
    B, C = np.eye(2), np.eye(2)
    for estimate in ("2-norm", "1-norm", "1-norm estimate"):
        form = ModalForm.of(A, B, C, estimate=estimate)
        assert not form.accepted and form.condition > form.limit, estimate
    assert bool(ModalForm.of(A, B, C, estimate=None).accepted)


def test_signals_name_what_transfer_matrix_labels(models):
    """Every group the model offers evaluates, labelled by the names signals() gives."""
    model = models["compliant"]
    inputs, outputs = model.signals("input"), model.signals("output")
    assert set(inputs) == {"payload_wrench", "base_motion", "base_acceleration",
                           "strut_force"}
    for group, names in outputs.items():
        H = model.transfer_matrix([2.0], inputs="strut_force", outputs=group)
        assert H.outputs == names and H.inputs == inputs["strut_force"]
    bare = dataclasses.replace(models["hexapod1"], plant_source=None)
    assert set(bare.signals("input")) == {"payload_wrench"}
    assert bare.transfer_matrix([2.0], outputs=tuple(bare.signals("output"))).H.shape[1] == (
        6 + 2 * 3 * bare.n_links + bare.n_links)  # base wrench, link rows, sensors


def test_unchecked_estimate_is_modal_solve_unchecked():
    """checked=False: the equilibrated solve without a limit (the coupled system's probes
    judge it), the same numbers as linalg.modal_solve(checked=False), accepted where the
    checked form is refused."""
    from hexlin.engines.linalg import modal_solve

    A = np.array([[-1.0, 1.0], [0.0, -1.0 - 1e-9]])
    B, C = np.array([[1.0], [2.0]]), np.eye(2)
    form = ModalForm.of(A, B, C, estimate="1-norm estimate", checked=False)
    assert bool(form.accepted) and form.condition > 1.0
    assert not ModalForm.of(A, B, C, estimate="1-norm estimate").accepted
    assert np.array_equal(form.inputs, modal_solve(form.vectors, B.astype(complex),
                                                   checked=False))


def test_fallback_takes_the_checked_solve_within_the_limit_and_the_scaled_one_beyond():
    from hexlin.engines.linalg import modal_solve

    rng = np.random.default_rng(3)
    good = _stable(rng, 4)
    bad = np.zeros((4, 4))
    bad[:2, :2] = [[-1.0, 1.0], [0.0, -1.0 - 1e-9]]
    bad[2:, 2:] = np.diag([-2.0, -3.0])
    B = rng.normal(size=(4, 2))
    forms = ModalForm.of(np.array([good, bad]), B, estimate="1-norm estimate",
                         checked="fallback")
    assert forms.accepted.all() and forms.condition[1] > forms.limit
    assert np.array_equal(forms.inputs[0], modal_solve(forms.vectors[0], B.astype(complex)))
    assert np.array_equal(forms.inputs[1], modal_solve(forms.vectors[1], B.astype(complex),
                                                       checked=False))
