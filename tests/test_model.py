"""Model description: validation messages, TOML loading, geometry parametrisation."""

import math
import textwrap

import numpy as np
import pytest

from conftest import assert_transfer_close
from hexlin.errors import ModelError
from hexlin.description.geometry import TABLE2_STRUT, hexapod_links, preset, resolve_lengths
from hexlin.description.toml import load_model, model_from_dict
from hexlin.engines import linearize
from hexlin.description.model import Link, Manipulator, Payload, Strut

GOOD = {
    "bc": "pin-slider",
    "payload": {"mass": 25.0, "inertia": [0.7608, 0.7608, 0.48]},
    "strut": TABLE2_STRUT.to_dict(),
    "hexapod": {"r_t": 0.245, "beta": math.pi / 2, "gamma": math.pi / 2, "phi_t": 0.0,
                "cm_below": 0.03},
}


def with_change(path, value):
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in GOOD.items()}
    *parents, leaf = path.split(".")
    target = data
    for key in parents:
        target = target[key]
    if value is KeyError:
        del target[leaf]
    else:
        target[leaf] = value
    return data


def test_good_description_equals_the_preset():
    a = linearize(model_from_dict(GOOD)).natural_frequencies()
    b = linearize(preset("hexapod2")).natural_frequencies()
    np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize("path, value, words", [
    ("payload.mass", KeyError, "payload.mass: missing"),
    ("strut.k", KeyError, "strut.k: missing"),
    ("payload.mass", "heavy", "payload.mass: must be a number"),
    ("payload.mass", -3.0, "payload.mass: must be a finite number > 0"),
    ("payload.mass", float("nan"), "payload.mass: must be a finite number"),
    ("payload.mass", float("inf"), "payload.mass: must be a finite number"),
    ("strut.k", -5.0e3, "strut.k: must be a finite number > 0"),
    ("strut.m_t", -0.1, "strut.m_t: must be a finite number >= 0"),
    ("strut.eta_t", 1.5, "strut.eta_t: must be between 0 and 1"),
    ("strut.eta_b", -0.2, "strut.eta_b"),
    ("strut.c", True, "strut.c: must be a number"),
    ("payload.inertia", [1.0, -1.0, 1.0], "payload.inertia: must be positive definite"),
    ("payload.inertia", [[1, 0, 0], [0, 1, 0], [0, 0, 0]], "payload.inertia: must be positive"),
    ("payload.inertia", [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "payload.inertia: must be symmetric"),
    ("payload.inertia", "big", "payload.inertia"),
    ("bc", "glued", "bc: must be one of pin-slider, pin-pin"),
    ("hexapod.beta", KeyError, "hexapod.beta: missing"),
    ("hexapod.gamma", "steep", "hexapod.gamma: must be a number"),
    ("hexapod.wobble", 1.0, "hexapod.wobble: unknown key"),
    ("payload.colour", "red", "payload.colour: unknown key"),
])
def test_bad_input_names_the_field(path, value, words):
    data = with_change(path, value)
    with pytest.raises(ModelError) as info:
        model_from_dict(data)
    assert words in str(info.value)


def explicit(links, **extra):
    data = {"payload": GOOD["payload"], "strut": GOOD["strut"], "links": links}
    data.update(extra)
    return data


@pytest.mark.parametrize("links, words", [
    ([{"pin": [0, 0, 0], "direction": [0, 0, 0]}], "links[0].direction: must be a nonzero"),
    ([{"pin": [0, 0, 0], "direction": [0, 0, -1]}, {"pin": [0, 0], "direction": [0, 0, -1]}],
     "links[1].pin: must be a list of 3 numbers"),
    ([{"pin": [0, 0, 0]}], "links[0].direction: missing"),
    ([{"pin": [0, 0, 0], "direction": [0, 0, -1], "k": 0.0}], "links[0].strut.k: must be"),
    ([{"pin": [0, 0, 0], "direction": [0, 0, -1], "bc": "weld"}], "links[0].bc: must be one"),
    ([{"pin": [0, 0, 0], "direction": [0, "down", -1]}], "links[0].direction[1]: must be a"),
    ([{"pin": [0, 0, 0], "direction": [0, 0, -1], "spring": 3}], "links[0].spring: unknown"),
])
def test_bad_links_name_the_field(links, words):
    with pytest.raises(ModelError) as info:
        model_from_dict(explicit(links))
    assert words in str(info.value)


def test_unconstrained_motion_is_named():
    # three vertical struts under the CM: nothing resists x, y or rotation about z
    links = [{"pin": [0.2 * math.cos(a), 0.2 * math.sin(a), 0.0], "direction": [0, 0, -1]}
             for a in (0.0, 2.1, 4.2)]
    with pytest.raises(ModelError) as info:
        linearize(model_from_dict(explicit(links)))
    message = str(info.value)
    assert "unconstrained" in message and ("translation along" in message or "x" in message)
    # lock the three free motions and it is accepted
    model = linearize(model_from_dict(explicit(links, locked=["x", "y", "rz"])))
    assert model.coordinates == ("z", "rx", "ry")


def test_unconstrained_rotation_about_z_is_named():
    # six struts all through the z axis cannot resist rotation about z
    links = []
    for k in range(6):
        a = k * math.pi / 3
        pin = [0.2 * math.cos(a), 0.2 * math.sin(a), 0.0]
        links.append({"pin": pin, "direction": [-pin[0], -pin[1], -0.2 - 0.1 * (k % 2)]})
    with pytest.raises(ModelError, match="rotation about z"):
        linearize(model_from_dict(explicit(links)))


def test_toml_round_trip(tmp_path):
    text = textwrap.dedent("""
        bc = "pin-pin"
        reference_point = [0.0, 0.0, -0.2]
        [payload]
        mass = 25.0
        inertia = [0.7608, 0.7608, 0.48]
        orientation = [0.0, 0.0, 0.0]
        [strut]
        L = 0.3
        k = 5.0e3
        c = 7.2
        eta_t = 0.7
        m_t = 0.6
        I_t = 2.5e-3
        eta_b = 0.2
        m_b = 0.4
        I_b = 1.9e-3
        [[links]]
        pin = [0.0, 0.0, 0.0]
        direction = [-1.0, 0.0, -1.0]
        [[links]]
        pin = [0.0, 0.0, 0.0]
        direction = [1.0, 0.0, -1.0]
        bc = "pin-slider"
        m_b = 0.5
        """)
    path = tmp_path / "two.toml"
    path.write_text("locked = [\"y\", \"rx\", \"ry\", \"rz\"]\n" + text)
    model = load_model(path)
    assert model.name == "two"
    assert [link.bc for link in model.links] == ["pin-pin", "pin-slider"]
    assert model.links[1].strut.m_b == 0.5 and model.links[0].strut.m_b == 0.4
    np.testing.assert_allclose(model.links[0].direction, [-2 ** -0.5, 0, -2 ** -0.5])
    np.testing.assert_allclose(model.reference_point, [0, 0, -0.2])
    assert linearize(model).coordinates == ("x", "z")


def test_bad_toml_files(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        load_model(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[payload\nmass = 1")
    with pytest.raises(ModelError, match="not valid TOML"):
        load_model(bad)
    with pytest.raises(ModelError, match="neither a preset"):
        load_model("hexapod9")


@pytest.mark.parametrize("name", ["hexapod1", "hexapod2", "hexapod3"])
def test_any_two_of_L_rt_rb_give_the_same_hexapod(name):
    from hexlin.description.geometry import TABLE3
    g = TABLE3[name]
    L, r_t, r_b = resolve_lengths(g["beta"], g["gamma"], g["phi_t"], L=0.3, r_t=0.245)
    for kwargs in ({"L": L, "r_b": r_b}, {"r_t": r_t, "r_b": r_b}):
        got = resolve_lengths(g["beta"], g["gamma"], g["phi_t"], **kwargs)
        np.testing.assert_allclose(got, (L, r_t, r_b), rtol=1e-12)
    links = hexapod_links(TABLE2_STRUT, r_t=r_t, r_b=r_b, beta=g["beta"], gamma=g["gamma"],
                          phi_t=g["phi_t"], cm_below=0.03)
    ref = preset(name).links
    for a, b in zip(links, ref):
        np.testing.assert_allclose(a.base_joint, b.base_joint, atol=1e-12)
    with pytest.raises(ModelError, match="inconsistent"):
        resolve_lengths(g["beta"], g["gamma"], g["phi_t"], L=0.3, r_t=0.245, r_b=0.5)


def test_python_api_validation():
    with pytest.raises(ModelError, match="strut.L"):
        Strut(L=0.0, k=1.0)
    with pytest.raises(ModelError, match="links: at least one link"):
        Manipulator(payload=Payload(mass=1.0, inertia=[1, 1, 1]), links=[])
    with pytest.raises(ModelError, match="locked: unknown motion"):
        Manipulator(payload=Payload(mass=1.0, inertia=[1, 1, 1]),
                    links=[Link(pin=[0, 0, 0], direction=[0, 0, -1], strut=TABLE2_STRUT)],
                    locked=["twist"])
    assert TABLE2_STRUT.massless().is_massless
    assert TABLE2_STRUT.eta_s == pytest.approx(0.5)


@pytest.mark.parametrize("name", ["hexapod3", "bipod"])
def test_the_resolved_model_in_bode_json_loads_back(name):
    """The ``model`` key of bode.json is itself a valid model description."""
    import json

    original = preset(name).with_bc("pin-pin")
    data = json.loads(json.dumps(original.to_dict()))
    again = model_from_dict(data)
    f = [0.5, 5.0, 500.0]
    assert_transfer_close(linearize(again).transfer_matrix(f).H,
                          linearize(original).transfer_matrix(f).H, rtol=1e-13)
    assert again.to_dict() == original.to_dict()


def test_more_bad_descriptions(tmp_path):
    with pytest.raises(ModelError, match="locked: all six"):
        linearize(model_from_dict({**GOOD, "locked": ["x", "y", "z", "rx", "ry", "rz"]}))
    with pytest.raises(ModelError, match="joint.kind: must be one of"):
        model_from_dict({**GOOD, "joint": {"kind": ["planar"]}})
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "\xff\xfe"\n')
    with pytest.raises(ModelError, match="not UTF-8"):
        load_model(bad)


def test_descriptions_compare_and_hash_by_value():
    assert preset("hexapod2") == preset("hexapod2")
    assert preset("hexapod2") != preset("hexapod1")
    assert len({preset("hexapod3"), preset("hexapod3")}) == 1


@pytest.mark.parametrize("name", ["hexapod1", "hexapod2", "hexapod3", "bipod"])
def test_presets_are_fixed_points_of_their_copies(name):
    """A model's data is normalised once, on construction: a copy with its own BC is equal."""
    m = preset(name)
    assert m.with_bc(m.bc) == m
    other = "pin-pin" if m.bc == "pin-slider" else "pin-slider"
    assert m.with_bc(other).with_bc(m.bc) == m
    assert m.massless().massless() == m.massless()


def _random_direction_vectors():
    from hypothesis import strategies as st

    component = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
    return st.tuples(component, component, component).filter(
        lambda v: 1e-3 < math.hypot(*v) and v[2] < -1e-3)


def test_with_copies_are_idempotent_for_random_models():
    from hypothesis import given, settings

    from conftest import random_manipulators

    @settings(max_examples=40, deadline=None)
    @given(random_manipulators(), _random_direction_vectors())
    def check(m, raw_direction):
        for bc in ("pin-slider", "pin-pin"):
            once = m.with_bc(bc)
            assert once.with_bc(bc) == once
            assert once.bc == bc
        if m.bc is not None:
            assert m.with_bc(m.bc) == m
        else:
            assert len(m.bcs) == 2
        assert m.massless().massless() == m.massless()
        # a direction given by the user is normalised once; its copies keep every bit
        link = Link(pin=[0.1, 0.0, 0.0], direction=raw_direction, strut=TABLE2_STRUT)
        assert abs(np.linalg.norm(link.direction) - 1.0) < 1e-15
        again = Link(pin=link.pin, direction=link.direction, strut=link.strut)
        assert np.array_equal(again.direction, link.direction)
        np.testing.assert_allclose(link.direction, np.array(raw_direction)
                                   / np.linalg.norm(raw_direction), rtol=0, atol=4e-16)

    check()


@pytest.mark.parametrize("name", ["hexapod1", "hexapod2", "hexapod3"])
def test_presets_are_written_as_hexapod_files_whose_geometry_can_be_edited(name):
    """model_toml writes a hexapod as its Sec. 4.4 parameters (Table 3 exactly) and G only
    where the user fixed it: an edited L then moves the base joints and G with them."""
    import tomllib

    from hexlin.description.geometry import TABLE3
    from hexlin.description.toml import model_toml

    model = preset(name).with_bc("pin-pin")
    data = tomllib.loads(model_toml(model))
    assert "links" not in data and "reference_point" not in data and data["bc"] == "pin-pin"
    assert {k: data["hexapod"][k] for k in TABLE3[name]} == TABLE3[name]
    assert model_from_dict(data) == model
    data["strut"]["L"] = 0.4
    longer = model_from_dict(data)
    centroid = np.mean([link.base_joint for link in longer.links], axis=0)
    np.testing.assert_allclose(longer.reference_point, centroid, rtol=0, atol=1e-15)
    assert abs(longer.reference_point[2] - model.reference_point[2]) > 0.05
    # a G the user fixed is kept
    fixed = Manipulator(payload=model.payload, links=model.links, reference_point=[0, 0, -0.1])
    assert tomllib.loads(model_toml(fixed))["reference_point"] == [0.0, 0.0, -0.1]


def test_any_sec44_hexapod_round_trips_through_its_parameters():
    import tomllib

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from hexlin.description.toml import model_toml

    @settings(max_examples=40, deadline=None)
    @given(st.floats(0.1, 0.4), st.floats(0.3, 2.8), st.floats(0.3, 2.8), st.floats(-0.8, 0.8),
           st.floats(-0.1, 0.1), st.floats(0.15, 0.5))
    def check(r_t, beta, gamma, phi_t, cm_below, L):
        strut = Strut.from_dict({"L": L}, TABLE2_STRUT)
        try:
            links = hexapod_links(strut, r_t=r_t, beta=beta, gamma=gamma, phi_t=phi_t,
                                  cm_below=cm_below)
        except ModelError:
            return
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = Manipulator(payload=Payload(mass=20.0, inertia=[0.5, 0.5, 0.4]), links=links)
            again = model_from_dict(tomllib.loads(model_toml(model)))
        assert "[hexapod]" in model_toml(model)
        for a, b in zip(again.links, model.links):
            assert np.abs(a.pin - b.pin).max() < 1e-12
            assert np.abs(a.direction - b.direction).max() < 1e-12
        assert np.abs(again.reference_point - model.reference_point).max() < 1e-12

    check()


def test_other_models_are_written_as_explicit_links():
    import tomllib

    from hexlin.description.toml import model_toml

    model = preset("hexapod2")
    links = list(model.links)
    links[2] = Link(pin=links[2].pin + [0.01, 0, 0], direction=links[2].direction,
                    strut=links[2].strut)
    odd = Manipulator(payload=model.payload, links=links)
    data = tomllib.loads(model_toml(odd))
    assert "hexapod" not in data and len(data["links"]) == 6
    assert model_from_dict(data) == odd
    assert "hexapod" not in tomllib.loads(model_toml(preset("bipod")))
