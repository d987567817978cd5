"""Helpers users of Simscape-style toolboxes expect (issue 26 item 15): transmissibility,
compliance and decentralised strut feedback (IFF, DVF), each against an independent form
of the same quantity."""

import dataclasses

import control
import numpy as np
import pytest

import hexlin
from hexlin.errors import ModelError
from hexlin.kinematics import skew

F = np.logspace(-1, 3, 40)


def response(system, f=F):
    """``[n_f, n_out, n_in]`` of a python-control system."""
    return np.moveaxis(control.frequency_response(system, 2 * np.pi * np.asarray(f)).complex,
                       -1, 0)


def with_struts(model, **fields):
    return dataclasses.replace(model, links=tuple(
        dataclasses.replace(link, strut=dataclasses.replace(link.strut, **fields))
        for link in model.links))


@pytest.mark.parametrize("name", ["hexapod2", "hexapod3"])
def test_transmissibility_and_compliance_at_low_frequency(name):
    """Well below the modes the payload follows the base rigidly (its CM moves by
    ``d + theta x (CM - G)``) and the compliance is the static ``K^-1 B``."""
    model = hexlin.linearize(hexlin.preset(name))
    T = model.transmissibility([1e-5])
    assert T.inputs[0] == "base_x" and T.outputs[0] == "payload_x"
    rigid = np.eye(6)
    rigid[:3, 3:] = skew(model.manipulator.reference_point)
    np.testing.assert_allclose(T.H[0], rigid, rtol=0, atol=1e-9)
    C = model.compliance([1e-5])
    assert C.inputs[0] == "payload_Fx" and C.outputs[-1] == "payload_rz"
    static = np.linalg.solve(model.K, model.B)
    assert np.abs(C.H[0] - static).max() < 1e-6 * np.abs(static).max()
    same = model.transfer_matrix(F, inputs="base_motion", outputs="payload_motion").H
    np.testing.assert_array_equal(model.transmissibility(F).H, same)


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_dvf_is_a_dashpot_in_parallel_with_each_strut(bc):
    """Direct velocity feedback of the elongation rate with gain g equals struts with
    damping c + g, for the paper's H and for the motion transmissibility."""
    manipulator = hexlin.preset("hexapod2").with_bc(bc)
    g = 30.0
    damped = hexlin.linearize(with_struts(manipulator, c=manipulator.links[0].strut.c + g))
    model = hexlin.linearize(manipulator)
    for inputs, outputs in (("payload_wrench", "base_wrench"),
                            ("base_acceleration", "payload_motion")):
        closed = hexlin.closed_loop(model, "dvf", g, inputs=inputs, outputs=outputs)
        expected = damped.transfer_matrix(F, inputs=inputs, outputs=outputs).H
        assert np.abs(response(closed) - expected).max() <= 1e-10 * np.abs(expected).max()
        assert list(closed.input_labels) == list(
            damped.transfer_matrix([1.0], inputs=inputs).inputs)


def test_iff_turns_each_massless_strut_into_a_maxwell_element():
    """On massless, undamped struts the load cell reads ``N = -k e + u`` and IFF sets
    ``u = -(g/s) N``, so ``N = -k s / (s + g) e``: a spring in series with a dashpot."""
    manipulator = with_struts(hexlin.preset("hexapod2").massless(), c=0.0)
    model = hexlin.linearize(manipulator)
    g = 40.0
    closed = hexlin.closed_loop(model, "iff", g, inputs="payload_wrench",
                                outputs=["strut_force_sensor", "strut_elongation"])
    R = response(closed)
    force, elongation = R[:, :6], R[:, 6:]
    s = 2j * np.pi * F[:, None, None]
    k = manipulator.links[0].strut.k
    maxwell = -k * s / (s + g) * elongation
    assert np.abs(force - maxwell).max() <= 1e-10 * np.abs(force).max()
    assert closed.nstates == 12 + 6 and closed.state_labels[-1] == "strut6_iff"


def test_iff_damps_every_payload_mode_and_zero_gain_is_passive():
    model = hexlin.linearize(hexlin.preset("hexapod2"))
    omega = 2 * np.pi * model.natural_frequencies()
    worst = []
    for g in np.geomspace(0.5, 4, 12) * omega.max():
        poles = hexlin.closed_loop(model, "iff", g).poles()
        poles = poles[np.abs(poles) > 0.2 * omega.min()]   # not the integrators' drift
        worst.append(np.min(-poles.real / np.abs(poles)))
    assert max(worst) > 0.9
    passive = hexlin.closed_loop(model, "iff", 0.0)
    expected = model.transfer_matrix(F).H
    assert np.abs(response(passive) - expected).max() <= 1e-10 * np.abs(expected).max()
    per_strut = hexlin.closed_loop(model, "dvf", [10.0, 0, 0, 0, 0, 0])
    assert per_strut.ninputs == 6


@pytest.mark.parametrize("kwargs, words", [
    (dict(law="pid", gain=1.0), "law: must be one of iff, dvf, got 'pid'"),
    (dict(law="iff", gain=-1.0), "gain: must be finite and >= 0"),
    (dict(law="iff", gain=[1.0, 2.0]), "gain: must be a number >= 0 or one per strut (6)"),
    (dict(law="dvf", gain=1.0, inputs="strut_force"), "inputs: the struts' actuators"),
    (dict(law="dvf", gain=1.0, outputs="strut9_force_sensor"), "strut9_force_sensor"),
])
def test_bad_feedback_arguments_name_the_field(kwargs, words):
    model = hexlin.linearize(hexlin.preset("hexapod2"))
    with pytest.raises(ModelError, match=None) as caught:
        hexlin.closed_loop(model, **kwargs)
    assert words in str(caught.value)
