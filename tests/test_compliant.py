"""Compliant joints: limits, momentum balance, strut modes, conditioning, TOML format."""

import math
import warnings

import numpy as np
import pytest

from conftest import assert_transfer_close
from hexlin.description.joints import PLANAR, SPHERICAL, UNIVERSAL, JointStiffness, joint_from_dict
from hexlin.engines.constrained import ConditioningWarning, linearize_compliant
from hexlin.studies.prototype import prototype_study, shear_sweep
from hexlin.errors import ModelError
from hexlin.description.geometry import TABLE2_STRUT as S
from hexlin.description.geometry import preset
from hexlin.engines import LinearModel, linearize
from hexlin.conventions import MOTIONS
from hexlin.description.model import Link, Manipulator, Payload
from hexlin.studies.planar_joint import table5_joint

F = np.logspace(0, 3, 121)
K, L = S.k, S.L


def db(H):
    return 20 * np.log10(np.abs(H))


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@pytest.mark.parametrize("name", ["hexapod1", "hexapod3", "bipod"])
@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_exact_ideal_joints_reproduce_the_core_engine(name, bc):
    # independent derivations: Lagrange in the pin motion vs constrained Newton-Euler
    m = preset(name).with_bc(bc)
    ideal, comp = linearize(m), linearize_compliant(m)
    assert isinstance(comp, LinearModel) and comp.coordinates == ideal.coordinates
    for key in ("M", "C", "K", "B", "Wq", "Wv", "Wa", "link_Wq", "link_Wv", "link_Wa"):
        a, b = getattr(comp, key), getattr(ideal, key)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), key
    H1, H2 = comp.transfer_matrix(F).H, ideal.transfer_matrix(F).H
    assert np.abs(H1 - H2).max() <= 1e-9 * np.abs(H2).max()


RATIO = 1e6  # joint stiffness / strut stiffness (rotations: / k L^2)


@pytest.mark.parametrize("target, joint", [
    ("pin-pin", JointStiffness(axial=None, shear=RATIO * K, bending=0.0, torsion=0.0)),
    ("pin-slider", JointStiffness(axial=RATIO * K, shear=0.0, bending=RATIO * K * L * L,
                                  torsion=0.0)),
])
def test_converges_to_the_ideal_limits(target, joint):
    m = preset("hexapod2")
    ideal = linearize(m.with_bc(target))
    comp = linearize_compliant(m, base_joint=joint)
    assert comp.n == 6 + 6 * (2 if target == "pin-pin" else 3)
    Hi, Hc = ideal.transfer_matrix(F).H, comp.transfer_matrix(F).H
    live = np.abs(Hi).max(0) > 1e-6 * np.abs(Hi).max()  # symmetry zeros are round-off
    assert np.abs(db(Hc) - db(Hi))[:, live].max() < 0.05
    fi, fc = ideal.natural_frequencies(), comp.natural_frequencies()[:6]
    assert np.abs(fc / fi - 1).max() < 1e-3
    # the error is O(1 / ratio): ten times stiffer is ten times closer
    stiffer = linearize_compliant(m, base_joint=joint.replace(
        **({"shear": 10 * RATIO * K} if target == "pin-pin" else
           {"axial": 10 * RATIO * K, "bending": 10 * RATIO * K * L * L})))
    e1 = np.abs(db(Hc) - db(Hi))[:, live].max()
    e2 = np.abs(db(stiffer.transfer_matrix(F).H) - db(Hi))[:, live].max()
    assert e2 == pytest.approx(e1 / 10, rel=0.1)


@pytest.mark.parametrize("name", ["hexapod2", "hexapod3"])
def test_momentum_balance(name):
    m = preset(name)
    top = JointStiffness(axial=None, shear=None, bending=0.5, torsion=3.0,
                         bending_damping=1e-3)
    base = table5_joint(shear_damping=0.3, bending_damping=0.01)
    model = linearize_compliant(m, base_joint=base, top_joint=top)
    f = np.array([0.3, 3.0, 17.0, 120.0, 900.0])
    H = model.transfer_matrix(f).H
    p, h = model.momenta(f)
    s = 2j * np.pi * f[:, None, None]
    R0 = m.payload.rotation
    F_in = np.hstack([R0, np.zeros((3, 3))])
    T_in = np.hstack([np.zeros((3, 3)), R0])
    force = F_in - s * p
    moment = T_in + skew(-m.reference_point) @ F_in - s * h
    assert np.abs(H[:, :3] - force).max() <= 1e-9 * np.abs(force).max()
    assert np.abs(H[:, 3:] - moment).max() <= 1e-9 * np.abs(moment).max()


def clamped_strut(locked=MOTIONS):
    link = Link(pin=[0.1, 0.05, 0.0], direction=[0.3, -0.2, -1.0], strut=S)
    return Manipulator(payload=Payload(25.0, [1, 1, 1]), links=[link], locked=locked)


def test_strut_modes_with_clamped_payload_match_hand_calculation():
    joint = JointStiffness(axial=2e5, shear=(700.0, 1500.0), bending=(40.0, 90.0),
                           torsion=2.0)
    model = linearize_compliant(clamped_strut(), base_joint=joint)
    # tilt about the pin: J_P w^2 = k_shear,a L^2 + k_bending,b (rotation about b moves
    # the base along a); axial: m_b w^2 = k + k_axial
    J_P = S.I_t + S.I_b + S.m_t * ((1 - S.eta_t) * L) ** 2 + S.m_b * ((1 - S.eta_b) * L) ** 2
    expected = sorted([math.sqrt((700 * L * L + 90) / J_P), math.sqrt((1500 * L * L + 40) / J_P),
                       math.sqrt((S.k + 2e5) / S.m_b)])
    got = model.natural_frequencies() * 2 * np.pi
    assert got == pytest.approx(expected, rel=1e-10)
    assert set(model.coordinates) == {"link1.base_axial", "link1.base_shear_b",
                                      "link1.base_bending_b"}


def test_massless_spin_is_condensed_exactly():
    joint = JointStiffness(axial=2e5, shear=700.0, bending=40.0, torsion=2.0)
    m = clamped_strut()
    u = linearize_compliant(m, base_joint=joint)  # universal top: spin fixed
    s = linearize_compliant(m, base_joint=joint, top_joint=SPHERICAL)  # spin massless
    assert s.condensed == ("link1.base_torsion",)
    assert s.natural_frequencies() == pytest.approx(u.natural_frequencies(), rel=1e-10)
    # torsion free at both ends: the spin is idle and simply dropped
    idle = linearize_compliant(m, base_joint=joint.replace(torsion=0.0), top_joint=SPHERICAL)
    assert idle.n == 3
    # condense=False keeps the singular-M model; its H is the same
    hexa = preset("hexapod2")
    soft_top = UNIVERSAL.replace(torsion=3.0)
    a = linearize_compliant(hexa, base_joint=table5_joint(), top_joint=soft_top)
    with pytest.warns(ConditioningWarning, match="singular"):
        b = linearize_compliant(hexa, base_joint=table5_joint(), top_joint=soft_top,
                                condense=False)
    assert b.n == a.n + 6
    Ha, Hb = a.transfer_matrix(F).H, b.transfer_matrix(F).H
    assert np.abs(Ha - Hb).max() <= 1e-9 * np.abs(Hb).max()
    a.state_space()  # nonsingular M after condensation
    with pytest.raises(ModelError, match="poles: the mass matrix is singular"):
        b.poles()


def test_damped_massless_coordinate_warns():
    # massless struts: the bottom piece between k || c and the base axial spring is a
    # first-order element; condensation can only be approximate
    m = preset("hexapod2").massless()
    with pytest.warns(ConditioningWarning, match="damping"):
        linearize_compliant(m, base_joint=PLANAR.replace(axial=1e5))


def test_very_stiff_joints_are_accurate_and_ill_conditioning_warns():
    m = preset("hexapod2")
    ideal = linearize(m.with_bc("pin-pin"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        extreme = linearize_compliant(m, base_joint=SPHERICAL.replace(shear=1e20 * K))
    assert np.abs(extreme.transfer_matrix(F).H - ideal.transfer_matrix(F).H).max() \
        <= 1e-9 * np.abs(ideal.transfer_matrix(F).H).max()
    assert extreme.natural_frequencies()[:6] == pytest.approx(ideal.natural_frequencies(),
                                                              rel=1e-9)
    # Two stiff springs that leave only a soft combined motion (payload and strut
    # rotating about the base joint against a soft bending k_b): the soft stiffness is
    # a difference of huge numbers. Exact answer: J_B w^2 = k_b.
    link = Link(pin=[0, 0, -0.1], direction=[0, 0, -1], strut=S)
    m1 = Manipulator(payload=Payload(25.0, [0.7608, 0.7608, 0.48]), links=[link],
                     locked=("y", "z", "rx", "rz"))
    k_b = 50.0
    J_B = (0.7608 + 25 * 0.4 ** 2 + S.I_t + S.m_t * (S.eta_t * L) ** 2 + S.I_b
           + S.m_b * (S.eta_b * L) ** 2)
    f0 = math.sqrt(k_b / J_B) / (2 * math.pi)

    def build(r):
        return linearize_compliant(
            m1, base_joint=JointStiffness(axial=None, shear=r * K, bending=k_b, torsion=0),
            top_joint=UNIVERSAL.replace(bending=r * K * L * L))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = build(1e4)
    assert ok.natural_frequencies()[0] == pytest.approx(f0, rel=1e-5)
    with pytest.warns(ConditioningWarning, match="ill-conditioned"):
        bad = build(1e12)
    assert bad.condition_number > 1e10
    with pytest.raises(ModelError, match="double precision"):
        build(1e16)


def test_bad_joints_raise_model_errors():
    m = preset("hexapod2")
    with pytest.raises(ModelError, match="links\\[0\\]"):  # rigid torsion path
        linearize_compliant(m, base_joint=PLANAR.replace(torsion=None))
    with pytest.raises(ModelError, match="mechanism"):  # strut swings freely
        linearize_compliant(m, base_joint=SPHERICAL.replace(shear=0.0))
    with pytest.raises(ModelError, match="shear"):
        JointStiffness(axial=1.0, shear=-2.0, bending=0.0, torsion=0.0)
    with pytest.raises(ModelError, match="axial_damping"):
        JointStiffness(axial=None, shear=1.0, bending=0.0, torsion=0.0, axial_damping=1.0)
    with pytest.raises(ModelError, match="base_joint"):
        linearize_compliant(m, base_joint=[PLANAR])


def test_joint_from_dict():
    t5 = joint_from_dict({"axial": 140e3, "shear": 500.0, "bending": 83.0, "torsion": 1.83})
    assert t5 == table5_joint()
    j = joint_from_dict({"kind": "planar", "shear": [100.0, 200.0], "axial": "rigid",
                         "torsion": "free", "shear_damping": 2.0})
    assert j.stiffness == (math.inf, 100.0, 200.0, math.inf, math.inf, 0.0)
    assert j.damping[1:3] == (2.0, 2.0)
    assert joint_from_dict(j.to_dict()) == j
    assert joint_from_dict({"axial": float("inf"), "shear": 0, "bending": "rigid",
                            "torsion": 0}).kind == "planar"
    for data, field in [({"axial": 1.0}, "joint.shear"),
                        ({"kind": "planar", "shear": -1.0}, "joint.shear"),
                        ({"kind": "slider"}, "joint.kind"),
                        ({"kind": "planar", "stiff": 1.0}, "joint.stiff"),
                        ({"kind": "planar", "bending": [1.0]}, "joint.bending"),
                        ({"kind": "planar", "torsion": "soft"}, "joint.torsion"),
                        ({"kind": "spherical", "shear": True}, "joint.shear")]:
        with pytest.raises(ModelError, match=field.replace(".", "\\.")):
            joint_from_dict(data)
    with pytest.raises(ModelError, match="links\\[2\\]\\.joint\\.axial"):
        joint_from_dict({"axial": "x", "shear": 0, "bending": 0, "torsion": 0},
                        where="links[2].joint")


def test_prototype_study_and_shear_sweep():
    st = prototype_study(np.logspace(0, 3, 241))
    assert st.strut_modes_hz["tilt"] == pytest.approx(10.02, abs=0.05)
    assert st.strut_modes_hz["axial"] == pytest.approx(
        math.sqrt((S.k + 140e3) / S.m_b) / (2 * math.pi), rel=1e-3)
    for e in ("H11", "H33"):
        assert st.payload_band_hz < st.departure_hz["prototype"][e] < 12.0
        assert st.dominant[e] == "bending"
        # bending ideal pushes the departure up to the axial joint resonance band
        assert st.departure_hz["bending ideal"][e] > 30.0
    # above the axial resonance the compliant joint isolates better than the ideal slider
    i = -1
    assert db(st.H["prototype"]["H11"][i]) < db(st.H["pin-slider"]["H11"][i]) - 20
    sw = shear_sweep(np.logspace(3, 6, 7))
    assert sw.tilt_hz[:5] == pytest.approx(sw.tilt_formula_hz[:5], rel=1e-3)
    assert sw.slope_db_per_decade["H11"] == pytest.approx(20.0, abs=1.0)
    assert sw.slope_db_per_decade["H33"] == pytest.approx(20.0, abs=1.0)
    big = sw.shear >= 1e4
    assert np.abs(sw.H11_db - sw.law_db["H11"])[big].max() < 1.5


def test_toml_joint_tables_reach_the_compliant_engine(tmp_path):
    """A [joint] table in a model file gives the same model as linearize_compliant."""

    from hexlin.engines.constrained import linearize_compliant
    from hexlin.description.geometry import preset
    from hexlin.description.toml import load_model
    from hexlin.description.joints import JointStiffness
    from hexlin.engines import linearize

    path = tmp_path / "proto.toml"
    path.write_text(
        "[payload]\nmass = 25.0\ninertia = [0.7608, 0.7608, 0.48]\n"
        "[strut]\nL = 0.3\nk = 5.0e3\nc = 7.2\neta_t = 0.7\nm_t = 0.6\nI_t = 2.5e-3\n"
        "eta_b = 0.2\nm_b = 0.4\nI_b = 1.9e-3\n"
        "[joint]\naxial = 140e3\nshear = 500.0\nbending = 83.0\ntorsion = 1.83\n"
        "[hexapod]\nr_t = 0.245\nbeta = 1.5707963267948966\ngamma = 1.5707963267948966\n"
        "cm_below = 0.03\n")
    model = load_model(path)
    joint = JointStiffness(axial=140e3, shear=500.0, bending=83.0, torsion=1.83)
    assert all(link.joint == joint for link in model.links)
    a = linearize(model)
    b = linearize_compliant(preset("hexapod2"), base_joint=joint)
    assert a.coordinates == b.coordinates
    f = [1.0, 10.0, 100.0]
    assert_transfer_close(a.transfer_matrix(f).H, b.transfer_matrix(f).H, rtol=1e-12)
    assert model.to_dict()["links"][0]["joint"]["shear"] == 500.0


def test_bad_joint_field_names_the_link():
    import pytest

    from hexlin.errors import ModelError
    from hexlin.description.toml import model_from_dict

    data = {"payload": {"mass": 1.0, "inertia": [1, 1, 1]},
            "strut": {"L": 0.3, "k": 1e3},
            "links": [{"pin": [0, 0, 0], "direction": [0, 0, -1],
                       "joint": {"kind": "planar", "shear": -1.0}}]}
    with pytest.raises(ModelError, match=r"links\[0\]\.joint\.shear"):
        model_from_dict(data)
