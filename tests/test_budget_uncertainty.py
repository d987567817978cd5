"""Issue 24 item 4: the budget with the updated parameters' uncertainty."""

import json

import numpy as np
import pytest

from hexlin.budget.core import budget
from hexlin.budget.uncertainty import budget_uncertainty, read_correlation, sample_parameters
from hexlin.cli.budget import main
from hexlin.design.batch import build, design_base
from hexlin.errors import ModelError

#: A tonal source near the axial mode of Hexapod 2 (3.58 Hz): its line is sensitive to k.
SOURCES = ('[[sources]]\nkind = "tonal"\nname = "pump"\nfundamental_hz = 4.0\n'
           'position = [0.0, 0.1, 0.0]\n[[sources.harmonics]]\norder = 1\n'
           'force = [0.02, 0.0, 0.05]\n')


def correlation(std_k, std_m=0.0, rho=0.0):
    cov = [[std_k ** 2, rho * std_k * std_m], [rho * std_k * std_m, std_m ** 2]]
    return {"parameters": {"strut.k": {"initial": 5000.0, "updated": 5000.0, "std": std_k},
                           "payload.mass": {"initial": 25.0, "updated": 25.0, "std": std_m}},
            "covariance": {"names": ["strut.k", "payload.mass"], "matrix": cov},
            "unidentifiable": []}


@pytest.fixture
def sources(tmp_path):
    path = tmp_path / "sources.toml"
    path.write_text(SOURCES)
    return path


def test_samples_have_the_covariance():
    names, mean, cov = read_correlation(correlation(200.0, 0.5, -0.6))
    X = sample_parameters(mean, cov, 20000, seed=1)
    assert np.allclose(X.mean(axis=0), mean, rtol=0, atol=5 * np.sqrt(np.diag(cov) / 20000))
    # sample covariance to its sampling error (~ sqrt(2/N) relative on the diagonal)
    assert np.allclose(np.cov(X.T), cov, rtol=0, atol=0.05 * np.sqrt(np.outer(*[np.diag(cov)] * 2)))


def test_no_uncertainty_gives_the_nominal_budget_at_every_percentile(sources):
    u = budget_uncertainty("hexapod2", sources, correlation(0.0), samples=3,
                           band_hz=(1, 100), points=60)
    for axis, s in u.to_dict()["results"][0]["band_rms"].items():
        assert s["p5"] == s["p50"] == s["p95"] == pytest.approx(s["nominal"], rel=1e-12)


def test_percentiles_bracket_the_nominal_and_follow_the_samples(sources):
    u = budget_uncertainty("hexapod2", sources, correlation(250.0), samples=12, seed=3,
                           band_hz=(1, 100), points=60)
    fz = u.to_dict()["results"][0]["band_rms"]["Fz"]
    assert fz["p5"] < fz["nominal"] < fz["p95"]
    # the 5th percentile is between the two lowest sampled budgets' values, computed alone
    k = u.values[:, 0]
    values = sorted(budget(build(design_base("hexapod2"), {"strut.k": x, "payload.mass": 25.0}),
                           sources, band_hz=(1, 100), points=60).results[0].band_rms["Fz"]
                    for x in k)
    assert values[0] <= fz["p5"] <= values[1] and values[-2] <= fz["p95"] <= values[-1]


def test_cli_writes_the_uncertainty_and_refuses_a_bad_file(sources, tmp_path, capsys):
    path = tmp_path / "correlation.json"
    path.write_text(json.dumps(correlation(250.0, 0.3)))
    out = tmp_path / "out"
    assert main(["hexapod2", "--sources", str(sources), "--band", "1", "100", "--points", "60",
                 "--uncertainty", str(path), "--samples", "4", "--no-plot",
                 "--out", str(out)]) == 0
    data = json.loads((out / "budget_uncertainty.json").read_text())
    assert data["samples"] == 4 and data["percentiles"] == [5, 50, 95]
    assert set(data["results"][0]["band_rms"]["Fx"]) == {"nominal", "p5", "p50", "p95"}
    bad = tmp_path / "bad.json"
    bad.write_text('{"parameters": {}}')
    out2 = tmp_path / "out2"
    assert main(["hexapod2", "--sources", str(sources), "--uncertainty", str(bad),
                 "--out", str(out2)]) == 2
    err = capsys.readouterr().err
    assert "covariance" in err and len(err.strip().splitlines()) == 1
    assert not out2.exists() or not any(out2.iterdir())


def test_a_parameter_the_model_does_not_have_is_refused(sources):
    data = correlation(10.0)
    data["covariance"]["names"] = ["link9.k", "payload.mass"]
    data["parameters"]["link9.k"] = data["parameters"].pop("strut.k")
    with pytest.raises(ModelError, match="link9.k"):
        budget_uncertainty("hexapod2", sources, data, samples=2)


def test_batched_samples_give_the_per_sample_percentiles(sources):
    """The samples' models through the batched engine (one assemble, responses solved for
    blocks of samples) against one linearize per sample: the same band RMS percentiles
    (1e-9 relative) and worst margins, for both boundary conditions."""
    from hexlin.budget.uncertainty import sample_models
    from hexlin.design.batch import DesignModel

    data = correlation(250.0, 0.4, -0.3)
    data["parameters"]["link3.c"] = {"initial": 7.2, "updated": 7.2, "std": 0.5}
    data["covariance"] = {"names": ["strut.k", "payload.mass", "link3.c"],
                          "matrix": [[250.0 ** 2, -30.0, 0.0], [-30.0, 0.16, 0.0],
                                     [0.0, 0.0, 0.25]]}
    requirement = {"band_rms": {"Fz": 1e-3, "Mx": 1e-4}}
    options = dict(samples=5, seed=4, band_hz=(1, 100), points=80, bc="both",
                   requirement=requirement)
    batched = budget_uncertainty("hexapod2", sources, data, **options)
    serial = budget_uncertainty("hexapod2", sources, data, batched=False, **options)
    models = sample_models(design_base("hexapod2"), ["strut.k", "payload.mass", "link3.c"],
                           batched.values, "both")
    assert len(models) == 10 and all(isinstance(m, DesignModel) for m in models)
    a, b = batched.to_dict()["results"], serial.to_dict()["results"]
    assert [r["label"] for r in a] == [r["label"] for r in b] and len(a) == 2
    for ra, rb in zip(a, b):
        largest = max(s["nominal"] for s in rb["band_rms"].values())
        for axis, s in rb["band_rms"].items():
            for key, value in s.items():
                # round-off axes of the symmetric design: against a floor of the largest
                assert abs(ra["band_rms"][axis][key] - value) <= \
                    1e-9 * abs(value) + 1e-12 * largest, (axis, key)
        for axis, s in rb["worst_margin_db"].items():
            for key, value in s.items():
                assert ra["worst_margin_db"][axis][key] == pytest.approx(value, abs=1e-9)


def test_batched_design_model_is_the_linear_model():
    """DesignModel's H, state space and modes against linearize of the same design."""
    from hexlin.design.batch import design_models
    from hexlin.engines import linearize

    base = design_base("hexapod2")
    params = {"link2.k": np.array([5200.0, 4800.0]), "payload.Izz": np.array([1.1, 0.9])}
    f = np.geomspace(0.5, 500, 40)
    for i, model in enumerate(design_models(base, params)):
        exact = linearize(build(base, {k: v[i] for k, v in params.items()}))
        H, H0 = model.transfer_matrix(f), exact.transfer_matrix(f)
        assert H.inputs == H0.inputs and H.outputs == H0.outputs
        floor = 1e-12 * np.abs(H0.H).max()
        assert np.all(np.abs(H.H - H0.H) <= 1e-9 * np.abs(H0.H) + floor)
        for x, y in zip(model.state_space_matrices(), exact.state_space_matrices()):
            assert np.allclose(x, y, rtol=1e-10, atol=1e-12 * np.abs(y).max())
        assert np.allclose(model.modes().frequencies_hz, exact.modes().frequencies_hz,
                           rtol=1e-10, atol=0)


def test_batched_partial_fractions_equal_the_direct_solve(monkeypatch):
    """batch_transfer's partial fractions against its fallback, the direct solve of
    (s^2 M + s C + K) (every design sent there when the condition limit is 0)."""
    import hexlin.design.batch as batch
    import hexlin.engines.batched as batched

    base = design_base("hexapod2")
    arrays = batch.assemble(base, {"strut.k": np.array([4000.0, 5000.0, 6500.0]),
                                   "link4.c": np.array([3.0, 7.2, 20.0])})
    f = np.geomspace(0.1, 1000, 50)
    modal = batch.batch_transfer(arrays, f)
    monkeypatch.setattr(batched, "MODAL_CONDITION_LIMIT", 0.0)
    direct = batch.batch_transfer(arrays, f)
    assert np.array_equal(direct, batch.batch_response(arrays, f)[1])
    floor = 1e-12 * np.abs(direct).max(axis=(1, 2, 3))[:, None, None, None]
    assert np.all(np.abs(modal - direct) <= 1e-9 * np.abs(direct) + floor)
