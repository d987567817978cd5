"""Issue 24: correlation with measured FRFs, model updating with covariance, identifiability."""


import numpy as np
import pytest

import hexlin
from hexlin.correlate import (identify_modes, load_measured, model_modes, pair_modes, predict,
                              update, used_points)
from hexlin.design.batch import build, design_base
from hexlin.engines import linearize
from hexlin.results import FrequencyResponse
from hexlin.errors import ModelError, ModelWarning

#: The built article: per-link k and c, the payload mass and the strut pieces' masses off
#: the design (Hexapod 2: k = 5000 N/m, c = 7.2 N s/m, 25 kg, m_t = 0.6 kg, m_b = 0.4 kg).
TRUTH = {"link1.k": 5300.0, "link4.c": 8.0, "payload.mass": 26.0, "strut.m_t": 0.65,
         "strut.m_b": 0.37}
#: Relative noise of the "measurement": H (1 + e), e with real and imaginary parts of 1 %.
SIGMA = 0.01


def measured_set(model, f, sigma, seed, inputs="payload_wrench", outputs="base_wrench"):
    """The model's FRFs times exp(sigma (n1 + i n2)): log-magnitude and phase noise sigma."""
    fr = model.transfer_matrix(f, inputs=inputs, outputs=outputs)
    rng = np.random.default_rng(seed)
    noise = sigma * (rng.standard_normal(fr.H.shape) + 1j * rng.standard_normal(fr.H.shape))
    return FrequencyResponse(f, fr.H * np.exp(noise), label=f"test {seed}", inputs=fr.inputs,
                             outputs=fr.outputs)


@pytest.fixture(scope="module")
def built():
    return linearize(build(design_base("hexapod2"), TRUTH))


def test_recovery_every_parameter_within_3_std(built):
    """Acceptance 'Recovery' (first half): each parameter within 3 std of the truth."""
    f = np.geomspace(0.5, 30, 60)
    result = update("hexapod2", measured_set(built, f, SIGMA, 0), list(TRUTH))
    assert result.unidentifiable == ()
    z = (result.updated - np.array(list(TRUTH.values()))) / result.std
    assert np.all(np.abs(z) < 3), dict(zip(TRUTH, z))
    # the residuals' scale is the noise that was put in (2 parts per point, ~1e4 points)
    assert abs(result.residual_scale / SIGMA - 1) < 0.05
    assert result.frf_error_db["after"] < result.frf_error_db["before"]
    assert result.frf_error_db["after"] < 20 * np.log10(1 + 3 * SIGMA)


@pytest.mark.slow
def test_recovery_covariance_is_honest_over_50_seeds():
    """Acceptance 'Recovery' (second half): truth within 2 std in 90-98 % of the cases."""
    f = np.geomspace(0.5, 30, 25)
    names = ["link1.k", "link4.c", "payload.mass", "strut.m_t"]
    truth = np.array([TRUTH[n] for n in names])
    built = linearize(build(design_base("hexapod2"), dict(zip(names, truth))))
    inside = []
    for seed in range(50):
        r = update("hexapod2", measured_set(built, f, SIGMA, 100 + seed), names,
                   x0={"strut.m_t": 0.6 * 1.05})
        inside.append(np.abs(r.updated - truth) <= 2 * r.std)
    inside = np.array(inside)
    fraction = inside.mean()
    print(f"coverage within 2 std over 50 seeds: {fraction:.3f} (per parameter "
          f"{inside.mean(axis=0)})")
    assert 0.90 <= fraction <= 0.98


def test_model_against_its_own_frfs_gives_mac_1_and_no_frequency_error():
    """Acceptance 'Correlation': MAC 1, frequency error 0 (1e-6), identified modes 1e-4."""
    model = linearize(hexlin.preset("hexapod2"))
    fr = model.transfer_matrix(np.geomspace(1, 10, 200))
    found, own = identify_modes(fr), model_modes(model, fr)
    assert list(found.multiplicity) == list(own.multiplicity) == [2, 1, 2, 1]
    undamped = np.unique(np.round(model.natural_frequencies(), 6))
    # the identified poles are the model's (|pole| is not the undamped frequency: the
    # damping is not proportional; the two agree to the damping's second order)
    assert np.allclose(found.frequencies_hz, own.frequencies_hz, rtol=1e-4, atol=0)
    assert np.allclose(own.frequencies_hz, undamped, rtol=5e-2)
    pairs = pair_modes(own, found)
    assert len(pairs) == 4
    for p in pairs:
        assert abs(p["mac"] - 1) < 1e-6 and abs(p["frequency_error"]) < 1e-6


def test_correlate_without_parameters_on_the_models_own_frfs():
    """correlate() with nothing to update: no error, MAC 1, the contract's keys."""
    from hexlin.correlate import correlate

    fr = linearize(hexlin.preset("hexapod2")).transfer_matrix(np.geomspace(1, 10, 120))
    data = correlate("hexapod2", fr).to_dict()
    assert data["frf_error_db"] == {"before": 0.0, "after": 0.0}
    assert data["parameters"] == {} and data["unidentifiable"] == []
    assert all(abs(m["mac"] - 1) < 1e-6 and abs(m["frequency_error"]) < 1e-6
               for m in data["modes"])


def test_a_modified_article_lowers_the_mac_and_shifts_the_frequencies():
    """A modified model's modes pair with the test's by MAC < 1 and a frequency error."""
    base = design_base("hexapod2")
    test = linearize(build(base, {"link1.k": 7000.0})).transfer_matrix(np.geomspace(1, 10, 200))
    model = linearize(hexlin.preset("hexapod2"))
    pairs = pair_modes(model_modes(model, test), identify_modes(test))
    errors = [abs(p["frequency_error"]) for p in pairs]
    assert max(errors) > 1e-3 and min(p["mac"] for p in pairs) < 0.999


def test_batched_prediction_equals_the_exact_models():
    """predict's batched engine (payload wrench to base wrench and payload motion) against
    linearize + transfer_matrix of the same designs."""
    base = design_base("hexapod2")
    f = np.geomspace(0.3, 300, 17)
    tests = [FrequencyResponse(f, np.zeros((17, 6, 6)), inputs=g_in, outputs=g_out)
             for g_in, g_out in (
                 (hexlin.conventions.group_signals("payload_wrench", 6, "input"),
                  hexlin.conventions.group_signals("base_wrench", 6)),
                 (("payload_Fz", "payload_Tx"),
                  hexlin.conventions.group_signals("payload_motion", 6)))]
    names = ["link2.k", "link5.m_b", "payload.Izz"]
    X = np.array([[5100.0, 0.45, 1.3], [4700.0, 0.3, 0.9]])
    batched = predict(base, names, X, tests)
    for n, x in enumerate(X):
        model = linearize(build(base, dict(zip(names, x))))
        for t, Y in zip(tests, batched):
            exact = model.transfer_matrix(f, inputs=list(t.inputs), outputs=list(t.outputs)).H
            floor = 1e-12 * np.abs(exact).max()
            assert np.all(np.abs(Y[n] - exact) <= 1e-9 * np.abs(exact) + floor)


def test_a_product_of_parameters_is_named_unidentifiable():
    """Acceptance 'Identifiability': the same scale on k, c and the payload mass leaves a
    transmissibility test (massless strut pieces) unchanged; the ratios are still fitted."""
    massless = {"strut.m_t": 0.0, "strut.m_b": 0.0, "strut.I_t": 0.0, "strut.I_b": 0.0}
    base = design_base(build(design_base("hexapod2"), massless))
    truth = {"strut.k": 5500.0, "strut.c": 7.0, "payload.mass": 25.0}
    model = linearize(build(base, truth))
    f = np.geomspace(0.5, 20, 40)
    test = measured_set(model, f, 0.002, 3, inputs="base_z", outputs="payload_z")
    with pytest.warns(ModelWarning, match="combination") as caught:
        r = update(base, test, list(truth))
    message = str(caught[0].message)
    assert all(name in message for name in truth)
    assert set(r.unidentifiable) == set(truth)
    assert np.all(np.isnan(r.std))
    x = dict(zip(r.names, r.updated))
    assert abs(x["strut.k"] / x["payload.mass"] / (5500 / 25) - 1) < 1e-2
    assert abs(x["strut.c"] / x["payload.mass"] / (7.0 / 25) - 1) < 5e-2
    # the undetermined common scale stayed where it started (relative changes sum to 0
    # along the null direction: k, c and mass started at 5000, 7.2, 25)
    start = np.array([5000.0, 7.2, 25.0])
    v = np.ones(3) / np.sqrt(3)
    assert abs(v @ (r.updated / start - 1)) < 1e-6


def test_a_parameter_no_entry_depends_on_is_named_and_the_others_fitted(built):
    """Acceptance 'Identifiability': payload.Izz from a test under payload Fx and Fz only
    (the symmetric hexapod's rz mode is not excited by them) is named; k, c, mass are
    fitted (the x-ry mode with the fixed Iyy sets their common scale)."""
    base = design_base("hexapod2")
    truth = {"strut.k": 5300.0, "strut.c": 8.0, "payload.mass": 26.0}
    model = linearize(build(base, truth))
    test = measured_set(model, np.geomspace(0.5, 30, 60), SIGMA, 5,
                        inputs=["payload_Fx", "payload_Fz"], outputs="base_wrench")
    with pytest.warns(ModelWarning, match="payload.Izz"):
        r = update("hexapod2", test, [*truth, "payload.Izz"])
    assert r.unidentifiable == ("payload.Izz",)
    assert r.combinations == ("+1.00 payload.Izz",)
    assert r.updated[-1] == r.initial[-1]
    z = (r.updated[:3] - np.array(list(truth.values()))) / r.std[:3]
    assert np.all(np.abs(z) < 3)


def test_coherence_and_the_noise_floor_leave_points_out(tmp_path):
    """Low-coherence points and round-off entries are not used; coherence survives .npz."""
    model = linearize(hexlin.preset("hexapod2"))
    fr = model.transfer_matrix(np.geomspace(1, 10, 30))
    coherence = np.ones(fr.H.shape)
    coherence[:5] = 0.5
    measured = FrequencyResponse(fr.frequency_hz, fr.H, inputs=fr.inputs, outputs=fr.outputs,
                                 coherence=coherence)
    path = measured.save(tmp_path / "test.npz")
    back = FrequencyResponse.load(path)
    assert np.array_equal(back.coherence, coherence)
    use = used_points(back)
    assert not use[:5].any()
    # H12 of the symmetric hexapod is zero to round-off: never used; H11 always
    assert not use[:, 0, 1].any() and use[5:, 0, 0].all()
    difference = back - fr
    assert np.abs(difference.H).max() == 0 and difference.inputs == fr.inputs


def _one_line(error):
    assert "\n" not in str(error.value)
    return str(error.value)


def test_bad_measured_input_is_one_line_naming_it(tmp_path):
    """Acceptance 'Bad input': names that are not signals, frequencies outside the band,
    NaN, a UFF record of another type, a parameter that does not exist."""
    model = linearize(hexlin.preset("hexapod2"))
    fr = model.transfer_matrix(np.geomspace(1, 10, 20))
    wrong = FrequencyResponse(fr.frequency_hz, fr.H, inputs=fr.inputs,
                              outputs=("base_Fq",) + fr.outputs[1:])
    with pytest.raises(ModelError) as e:
        update("hexapod2", wrong, ["strut.k"])
    assert "base_Fq" in _one_line(e)
    with pytest.raises(ModelError) as e:
        update("hexapod2", fr, ["strut.k"], band_hz=(20, 50))
    assert "20-50 Hz" in _one_line(e)
    with pytest.raises(ModelError) as e:
        update("hexapod2", FrequencyResponse(-fr.frequency_hz, fr.H), ["strut.k"])
    assert "frequency_hz" in _one_line(e) and "> 0" in _one_line(e)
    H = fr.H.copy()
    H[3, 2, 2] = np.nan
    with pytest.raises(ModelError) as e:
        update("hexapod2", FrequencyResponse(fr.frequency_hz, H), ["strut.k"])
    assert "base_Fz / payload_Fz" in _one_line(e) and "nan" in _one_line(e)
    with pytest.raises(ModelError) as e:
        update("hexapod2", fr, ["strut.kk"])
    assert "strut.kk" in _one_line(e)
    with pytest.raises(ModelError) as e:
        update("hexapod2", fr, ["link7.k"])
    assert "link7.k" in _one_line(e) and "1-6" in _one_line(e)
    pyuff = pytest.importorskip("pyuff")
    path = tmp_path / "nodes.uff"
    pyuff.UFF(str(path)).write_sets([pyuff.prepare_15(
        node_nums=[1], def_cs=[0], disp_cs=[0], color=[0], x=[0.0], y=[0.0], z=[0.0])],
        mode="overwrite")
    with pytest.raises(ModelError) as e:
        load_measured([path], 6)
    assert "type 15" in _one_line(e) and "nodes.uff" in _one_line(e)


def test_uff58_measured_set_reads_by_its_id1_names(tmp_path):
    """UFF 58 records named '<output> / <input>' read as a measured set of those signals."""
    pytest.importorskip("pyuff")
    model = linearize(hexlin.preset("hexapod2"))
    fr = model.transfer_matrix(np.geomspace(1, 10, 12), inputs="base_z",
                               outputs=["payload_z", "base_Fz"])
    back, = load_measured([fr.save(tmp_path / "shaker.uff")], 6)
    assert back.inputs == ("base_z",) and back.outputs == ("payload_z", "base_Fz")
    assert np.allclose(back.H, fr.H, rtol=1e-11, atol=0)  # UFF: 13 digits


def test_recovery_with_mode_residuals_still_within_3_std(built):
    """Item 3 with ``modes=True``: the paired modes' frequency errors beside the FRFs;
    every parameter still within 3 std of the truth, and the updated model's paired
    frequencies within 3 of their std of the identified ones."""
    from hexlin.correlate.updating import DEFAULT_FREQUENCY_STD

    f = np.geomspace(0.5, 30, 60)
    result = update("hexapod2", measured_set(built, f, SIGMA, 0), list(TRUTH), modes=True)
    assert result.unidentifiable == ()
    z = (result.updated - np.array(list(TRUTH.values()))) / result.std
    assert np.all(np.abs(z) < 3), dict(zip(TRUTH, z))
    assert abs(result.residual_scale / SIGMA - 1) < 0.05
    assert len(result.mode_residuals) >= 1
    for m in result.mode_residuals:
        assert m["mac"] >= 0.9 and m["frequency_std"] == DEFAULT_FREQUENCY_STD
        assert abs(m["updated_hz"] / m["measured_hz"] - 1) < 3 * DEFAULT_FREQUENCY_STD


def test_the_paired_frequencies_alone_pin_the_stiffness():
    """``frf=False``: k from the identified natural frequencies only. Noiseless, k to
    1e-6; with 1 % FRF noise within 3 std; the std is that of ``f ~ sqrt(k)`` (|pole|
    of a damped oscillator is sqrt(k/m) whatever its damping): ``2 k std_f / sqrt(n)``
    over n paired modes."""
    built = linearize(build(design_base("hexapod2"), {"strut.k": 5600.0}))
    f = np.geomspace(0.5, 30, 60)
    exact = update("hexapod2", measured_set(built, f, 0.0, 1), ["strut.k"], modes=True,
                   frf=False)
    assert abs(exact.updated[0] / 5600 - 1) < 1e-6
    n = len(exact.mode_residuals)
    assert n >= 3  # the axial, rz and two repeated modes of the symmetric design
    assert exact.std[0] == pytest.approx(2 * 5600 * 1e-3 / np.sqrt(n), rel=2e-2)
    noisy = update("hexapod2", measured_set(built, f, SIGMA, 2), ["strut.k"], modes=2e-3,
                   frf=False)
    assert abs(noisy.updated[0] - 5600) < 3 * noisy.std[0]
    m = len(noisy.mode_residuals)
    assert noisy.std[0] == pytest.approx(2 * 5600 * 2e-3 / np.sqrt(m), rel=2e-2)


def test_model_poles_batched_equal_the_exact_models():
    """The batched poles the mode residuals use against each design's exact model."""
    from hexlin.correlate.updating import model_poles
    from hexlin.engines.linalg import first_order

    base = design_base("hexapod2")
    names = ["link2.k", "strut.c", "payload.Izz"]
    X = np.array([[5100.0, 7.0, 1.3], [4700.0, 9.0, 0.9]])
    hz = model_poles(base, names, X)
    for x, row in zip(X, hz):
        m = linearize(build(base, dict(zip(names, x))))
        poles = np.linalg.eigvals(first_order(m.M, m.C, m.K, m.B, m.Wq, m.Wv, m.Wa)[0])
        exact = np.sort(np.abs(poles[poles.imag > 0])) / (2 * np.pi)
        assert np.allclose(row, exact, rtol=1e-10, atol=0)


@pytest.mark.parametrize("options, field", [
    ({"modes": "yes"}, "modes"), ({"modes": 2.0}, "modes"), ({"modes": -1e-3}, "modes"),
    ({"frf": False}, "frf"), ({"frf": 0}, "frf")])
def test_bad_mode_options_are_one_line(options, field):
    fr = linearize(hexlin.preset("hexapod2")).transfer_matrix(np.geomspace(1, 10, 20))
    with pytest.raises(ModelError) as e:
        update("hexapod2", fr, ["strut.k"], **options)
    assert _one_line(e).startswith(field)


def test_frf_error_of_a_symmetric_model_is_not_its_round_off(built):
    """frf_error_db: the built article's cross terms (above the noise floor) against a
    symmetric model whose cross terms are round-off count by the test's level over the
    floor (at most 60 dB for 1e-3), not by ~250 dB of round-off; the article against
    its own noiseless FRFs is 0; the update's mask defines the points."""
    from hexlin.correlate.measured import entry_floor
    from hexlin.correlate.updating import frf_error_db

    base = design_base("hexapod2")
    test = measured_set(built, np.geomspace(0.5, 30, 60), 0.0, 0)
    mask = used_points(test)
    start = predict(base, ["strut.k"], [[5000.0]], [test])[0]
    cross = np.abs(start[0, :, 0, 1])
    assert cross.max() < 1e-12 * np.abs(start[0, :, 0, 0]).max()  # zero by symmetry
    assert mask[:, 0, 1].any()  # ... but the article has it above the floor
    before = frf_error_db([test], [mask], [start])
    assert 0.1 < before < -20 * np.log10(1e-3)
    # a point of that entry: the test's level over the floor
    k = int(np.flatnonzero(mask[:, 0, 1])[0])
    floor = entry_floor(test)[0, 1]
    one = np.zeros_like(mask)
    one[k, 0, 1] = True
    level = max(abs(test.H[k, 0, 1]), floor)
    assert frf_error_db([test], [one], [start]) == pytest.approx(20 * np.log10(level / floor),
                                                                 rel=1e-12)
    truth = predict(base, list(TRUTH), [list(TRUTH.values())], [test])[0]
    assert frf_error_db([test], [mask], [truth]) < 1e-9
