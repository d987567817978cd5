"""Refactors keep the numbers: the package against the golden outputs recorded before.

``tests/golden/golden.npz`` was written by ``tests/golden/make_golden.py`` from the code as
it stood before the restructure (issue 9). Every linear model (all presets, both BCs, real
and massless struts, physical and axial moments, and the Table 5 compliant joint) must give
the same H, natural frequencies and M, C, K to 1e-12 relative. The time-domain points are an
integrated result: they are held to their recorded error bound (the transient left in the
fitting window and the integration error), not to one release's step sequence.
"""

import importlib.util
import pathlib

import numpy as np
import pytest

import hexlin

HERE = pathlib.Path(__file__).with_name("golden")
spec = importlib.util.spec_from_file_location("make_golden", HERE / "make_golden.py")
make_golden = importlib.util.module_from_spec(spec)
spec.loader.exec_module(make_golden)
GOLDEN = np.load(HERE / "golden.npz")


def _close(actual, expected, rtol):
    scale = max(np.abs(expected).max(), 1e-300)
    assert np.abs(actual - expected).max() <= rtol * scale


def _check(model, key):
    H = model.transfer_matrix(GOLDEN["grid"]).H
    _close(H, GOLDEN[f"{key}:H"], 1e-12)
    np.testing.assert_allclose(model.natural_frequencies(), GOLDEN[f"{key}:f_n"], rtol=1e-12,
                               atol=1e-9)
    for name in ("M", "C", "K"):
        _close(getattr(model, name), GOLDEN[f"{key}:{name}"], 1e-12)


@pytest.mark.parametrize("key, manipulator, joint_moments", list(make_golden.cases()),
                         ids=lambda x: x if isinstance(x, str) else "")
def test_linear_models_unchanged(key, manipulator, joint_moments):
    _check(hexlin.linearize(manipulator, joint_moments=joint_moments), key)


def test_compliant_model_unchanged():
    _check(hexlin.linearize(make_golden.compliant_case()), "compliant/table5")


@pytest.mark.slow  # the compiled time-domain kernels (COMMON rule); CI's stage 2 runs it
def test_time_domain_unchanged():
    """The recorded run and this one each lie within their own error bound of the exact
    steady state (the transient left in the window plus the integration error), so the
    entries that carry signal agree within the sum of the two bounds; an integrated result
    is never held to the step sequence of one library release. The entries the linear
    model has zero by symmetry are the leakage of the nonlinear terms, which the plan keeps
    far down: they are checked against a floor, 100 dB below their column, in both."""
    result = hexlin.validate(hexlin.preset("hexapod1"), [1.0, 31.6], ["Fx", "Fz"],
                             outputs=["Fx", "Fz"], executor="serial", progress=False)
    expected = GOLDEN["validate/H"]
    done = ~np.isnan(expected)
    assert np.array_equal(done, ~np.isnan(result.H_time))
    column = np.abs(result.H_linear).max(axis=1, keepdims=True)
    signal = done & (np.abs(result.H_linear) > 1e-9 * column)
    zero = done & ~signal
    assert signal.sum() >= 4 and zero.sum() >= 4
    gap = np.abs(result.H_time - expected)[signal]
    bound = (GOLDEN["validate/bound"] + result.error_bound())[signal]
    assert np.all(gap <= bound), (gap / bound).max()
    # the bound is not loose by orders of magnitude on the entries that carry signal
    assert bound.max() < 1e-3 * np.abs(expected[signal]).max()
    floor = 1e-5 * np.broadcast_to(column, expected.shape)[zero]
    assert np.all(np.abs(expected[zero]) < floor) and np.all(np.abs(result.H_time[zero]) < floor)


@pytest.mark.slow
def test_time_domain_integration_error_is_within_its_allowance():
    """Against a tighter-tolerance run of itself (same plan, rtol 1e-9 against 1e-11), the
    time-domain H moves by less than the integration part of the error bound."""
    from hexlin.timedomain.planning import reference_amplitudes
    from hexlin.timedomain.sweep import INTEGRATION_ERROR_FACTOR

    runs = [hexlin.validate(hexlin.preset("hexapod1"), [1.0, 31.6], ["Fx", "Fz"],
                            executor="serial", progress=False, rtol=rtol)
            for rtol in (1e-9, 1e-11)]
    loose, tight = runs
    for (k, j), run in loose.info.items():
        assert run["duration"] == tight.info[(k, j)]["duration"]
        reference = reference_amplitudes(loose.linear, loose.frequency_hz[k], j)
        allowance = INTEGRATION_ERROR_FACTOR * (1e-9 + 1e-11) * reference
        assert np.all(np.abs(loose.H_time[k, :, j] - tight.H_time[k, :, j]) <= allowance)
