"""The one ideal engine and geometry, batched over designs: a batch of one is a row of a
batch of many, the assembly equals the symbolic per-link route, one strut-limits table."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexlin.conventions import BOUNDARY_CONDITIONS, MOTIONS
from hexlin.description import geometry
from hexlin.description.model import STRUT_FIELDS, Link, Manipulator, Payload, Strut
from hexlin.description.validate import STRUT_LIMITS, within_strut_limits
from hexlin.engines import ideal, linearize
from hexlin.errors import ModelError
from hexlin.kinematics import rotation_321
from hexlin.symbolic import codegen

MAPS = ("M", "C", "K", "B", "Wq", "Wv", "Wa")
LINK_MAPS = ("link_Wq", "link_Wv", "link_Wa")


def random_manipulator(rng, n_links=6):
    """A random ideal-joint manipulator: links anywhere below the payload, mixed BCs."""
    links = []
    for _ in range(n_links):
        d = rng.normal(size=3)
        d[2] = -abs(d[2]) - 0.2  # towards the base, below the pin
        strut = Strut(L=rng.uniform(0.05, 0.6), k=10 ** rng.uniform(2, 5),
                      c=rng.uniform(0, 30), eta_t=rng.uniform(0, 1), m_t=rng.uniform(0, 1),
                      I_t=rng.uniform(0, 5e-3), eta_b=rng.uniform(0, 1),
                      m_b=rng.uniform(0, 1), I_b=rng.uniform(0, 5e-3))
        links.append(Link(pin=rng.normal(scale=0.2, size=3), direction=d / np.linalg.norm(d),
                          strut=strut, bc=BOUNDARY_CONDITIONS[rng.integers(2)]))
    payload = Payload(mass=rng.uniform(1, 50), inertia=np.diag(rng.uniform(0.1, 2, 3)),
                      orientation=rng.uniform(-0.5, 0.5, 3))
    g = rng.normal(scale=0.1, size=3) if rng.integers(2) else None
    return Manipulator(payload=payload, links=tuple(links), reference_point=g)


def stacked(manipulators):
    """:func:`ideal.link_arrays` of several manipulators along the design axis (one
    payload orientation: the batch's)."""
    parts = [ideal.link_arrays(m) for m in manipulators]
    out = {k: np.concatenate([p[k] for p in parts]) for k in
           ("directions", "pins", "reference", "bcs", "mass", "inertia")}
    out["strut"] = {f: np.concatenate([p["strut"][f] for p in parts]) for f in STRUT_FIELDS}
    out["rotation"] = parts[0]["rotation"]
    return out


def close(a, b, rtol):
    """Equal to ``rtol`` of the array's largest entry (round-off of sums of products)."""
    scale = max(np.abs(b).max(), 1e-300)
    assert np.abs(a - b).max() <= rtol * scale


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 5), joint_moments=st.booleans())
def test_batch_of_one_is_the_row_of_the_batch(seed, n, joint_moments):
    """linearize_ideal (the batch of one) against the same manipulator as one row of a
    batch of n random ones: every matrix and per-link map, to round-off."""
    rng = np.random.default_rng(seed)
    orientation = rng.uniform(-0.5, 0.5, 3)
    models = []
    while len(models) < n:
        m = random_manipulator(rng)
        m = Manipulator(payload=Payload(mass=m.payload.mass, inertia=m.payload.inertia,
                                        orientation=orientation),
                        links=m.links, reference_point=m.reference_point)
        models.append(m)
    batch = ideal.assemble(**stacked(models), free=range(6), joint_moments=joint_moments,
                           per_link=True)
    for i, m in enumerate(models):
        try:
            one = linearize(m, joint_moments=joint_moments)
        except ModelError:  # a random geometry may leave a motion free
            assert ideal.unconstrained(batch["K"][i:i + 1], MOTIONS,
                                       np.array([m.length_scale]))[0]
            continue
        for name in MAPS + LINK_MAPS:
            close(getattr(one, name), batch[name][i], 1e-14)


def test_locked_motions_are_the_free_columns_of_the_full_assembly():
    """With locked motions the batch of one keeps the free rows and columns of the
    six-coordinate assembly."""
    rng = np.random.default_rng(3)
    m = random_manipulator(rng)
    locked = Manipulator(payload=m.payload, links=m.links, reference_point=m.reference_point,
                         locked=("y", "rz"))
    free = [MOTIONS.index(c) for c in locked.free_motions]
    full = ideal.assemble(**ideal.link_arrays(m), free=range(6), per_link=True)
    part = linearize(locked)
    ix = np.ix_(free, free)
    for name in ("M", "C", "K"):
        np.testing.assert_array_equal(getattr(part, name), full[name][0][ix])
    for name in ("Wq", "Wv", "Wa") + LINK_MAPS:
        np.testing.assert_array_equal(getattr(part, name), full[name][0][..., free])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_assembly_equals_the_symbolic_per_link_route(seed):
    """Two derivations of each link's contribution: the engine takes the generated
    pin-level matrices ``M0, C0, K0`` and base maps to payload coordinates numerically
    (``J^T X J``); :func:`hexlin.symbolic.codegen.numeric` has SymPy form the products
    ``J^T M0 J`` ... symbolically. Per link and in total, to round-off."""
    m = random_manipulator(np.random.default_rng(seed))
    engine = ideal.assemble(**ideal.link_arrays(m), free=range(6), per_link=True)
    link = {k: np.zeros((len(m.links),) + s) for k, s in
            (("M", (6, 6)), ("C", (6, 6)), ("K", (6, 6)), ("link_Wq", (9, 6)),
             ("link_Wv", (9, 6)), ("link_Wa", (9, 6)))}
    for bc, (idx, params) in ideal.link_parameters(m).items():
        parts = codegen.numeric(bc).linear(*params)
        for key, value in zip(link, parts):
            link[key][idx] = np.moveaxis(value, -1, 0)
    payload = np.zeros((6, 6))
    payload[:3, :3] = m.payload.mass * np.eye(3)
    payload[3:, 3:] = m.payload.inertia_space
    close(engine["M"][0], payload + link["M"].sum(0), 1e-13)
    for name in ("C", "K"):
        close(engine[name][0], link[name].sum(0), 1e-13)
    for name in LINK_MAPS:
        close(engine[name][0], link[name], 1e-13)
        total = engine[name.replace("link_", "")][0]
        W = link[name]
        close(total, np.vstack([W[:, 0:3].sum(0), W[:, 3:6].sum(0) + W[:, 6:9].sum(0)]), 1e-13)


@settings(max_examples=40, deadline=None)
@given(beta=st.floats(0.1, 3.0), gamma=st.floats(0.1, 3.0), phi_t=st.floats(-1.0, 1.0))
def test_layout_is_the_rotation_product_of_sec_4_4(beta, gamma, phi_t):
    """The closed-form batched layout against its definition by rotation matrices,
    ``n = Rz(psi_b) Rx(gamma - pi) Rz(pi/2 + s beta/2) e_x``, ``a = Rz(psi_b + s phi_t/2)
    e_y``."""
    def rz(angle):
        return rotation_321([angle, 0.0, 0.0])

    def rx(angle):
        return rotation_321([0.0, 0.0, angle])
    a, n = geometry.layout([beta], [gamma], [phi_t])
    for b in range(3):
        psi = 2 * math.pi * b / 3
        for j, sign in enumerate((1.0, -1.0)):
            expected_n = rz(psi) @ rx(gamma - math.pi) @ rz(math.pi / 2 + sign * beta / 2) \
                @ [1.0, 0.0, 0.0]
            expected_a = rz(psi + sign * phi_t / 2) @ [0.0, 1.0, 0.0]
            np.testing.assert_allclose(n[0, 2 * b + j], expected_n, rtol=0, atol=1e-15)
            np.testing.assert_allclose(a[0, 2 * b + j], expected_a, rtol=0, atol=1e-15)


def test_resolved_lengths_close_the_base_circle_and_rows_equal_the_scalar():
    """resolve_lengths_batch: the completed lengths satisfy ``|r_t a0 + L n_xy| = r_b``
    (Fig. 9), each row is resolve_lengths of that design (the batch of one, with its
    message where the batch flags the row), and hexapod_links' pins are the rows of
    hexapod_geometry."""
    rng = np.random.default_rng(11)
    N = 400
    beta, gamma, phi_t = rng.uniform(0.2, 3, N), rng.uniform(0.2, 3, N), rng.uniform(-1, 1, N)
    r_t, r_b = rng.uniform(0.05, 0.4, N), rng.uniform(0.05, 0.5, N)
    L, rt, radius, status, a, n = geometry.resolve_lengths_batch(beta, gamma, phi_t,
                                                                 r_t=r_t, r_b=r_b)
    ok = status == geometry.RESOLVED
    assert 0 < ok.sum() < N
    np.testing.assert_allclose(radius[ok], r_b[ok], rtol=1e-12)
    pins, directions = geometry.hexapod_geometry(beta, gamma, phi_t, np.full(N, 0.03), rt,
                                                 (a, n))
    for i in range(0, N, 37):
        if not ok[i]:
            with pytest.raises(ModelError, match="no geometry with these values"):
                geometry.resolve_lengths(beta[i], gamma[i], phi_t[i], r_t=r_t[i], r_b=r_b[i])
            continue
        assert geometry.resolve_lengths(beta[i], gamma[i], phi_t[i], r_t=r_t[i],
                                        r_b=r_b[i]) == (L[i], rt[i], radius[i])
        links = geometry.hexapod_links(geometry.TABLE2_STRUT, beta=beta[i], gamma=gamma[i],
                                       phi_t=phi_t[i], cm_below=0.03, r_t=r_t[i], r_b=r_b[i])
        np.testing.assert_array_equal([link.pin for link in links], pins[i])
        np.testing.assert_array_equal([link.direction for link in links], directions[i])


@pytest.mark.parametrize("field", STRUT_FIELDS)
def test_one_strut_limits_table_for_the_model_and_the_design_checks(field):
    """A value the vectorised design check accepts is exactly one Strut accepts."""
    minimum, _, maximum = STRUT_LIMITS[field]
    values = np.array([-1.0, -1e-300, 0.0, 1e-300, 0.5, 1.0, 1.0 + 1e-15, 2.0, 1e9, np.nan])
    accepted = within_strut_limits(values, field)
    for value, ok in zip(values, accepted):
        data = dict(geometry.TABLE2_STRUT.to_dict(), **{field: float(value)})
        if ok:
            assert getattr(Strut(**data), field) == value
        else:
            with pytest.raises(ModelError, match=f"strut.{field}"):
                Strut(**data)
    assert accepted[4] and not accepted[0] and not accepted[-1]
    assert accepted[2] == (field not in ("L", "k")) and accepted[7] == (maximum is None)
