"""Issue 24 item 5: ``python -m hexlin.correlate`` and its correlation.json contract."""

import json

import numpy as np
import pytest

from hexlin import load_model
from hexlin.cli.bode import main as bode_main
from hexlin.cli.correlate import main
from hexlin.design.batch import build, design_base
from hexlin.engines import linearize
from hexlin.results import FrequencyResponse

TRUTH = {"link2.k": 5250.0, "payload.mass": 25.6}


@pytest.fixture(scope="module")
def tests_on_disk(tmp_path_factory):
    """A dynamometer test (payload wrench to base wrench) and a compliance test (payload
    wrench to payload motion) of a built Hexapod 2, 1 % noise, .npz and UFF 58."""
    folder = tmp_path_factory.mktemp("tests")
    model = linearize(build(design_base("hexapod2"), TRUTH))
    f = np.geomspace(0.5, 30, 80)
    rng = np.random.default_rng(7)
    paths = []
    for name, outputs, suffix in (("dynamometer", "base_wrench", ".npz"),
                                  ("compliance", "payload_motion", ".uff")):
        fr = model.transfer_matrix(f, inputs="payload_wrench", outputs=outputs)
        noise = 0.01 * (rng.standard_normal(fr.H.shape) + 1j * rng.standard_normal(fr.H.shape))
        paths.append(FrequencyResponse(f, fr.H * (1 + noise), label=name, inputs=fr.inputs,
                                       outputs=fr.outputs).save(folder / (name + suffix)))
    return paths


@pytest.mark.slow
def test_cli_draws_the_overlays_and_the_mac(tests_on_disk, tmp_path, capsys):
    pytest.importorskip("pyuff")
    out = tmp_path / "out"
    status = main(["hexapod2", "--measured", *map(str, tests_on_disk), "--parameters",
                   "link2.k", "--out", str(out)])
    assert status == 0, capsys.readouterr().err
    assert {p.name for p in out.iterdir()} == {"correlation.json", "updated.toml",
                                                "correlation.png", "correlation_2.png",
                                                "mac.png"}


def test_cli_writes_the_contract_and_a_model_bode_reads(tests_on_disk, tmp_path, capsys):
    pytest.importorskip("pyuff")
    out = tmp_path / "out"
    status = main(["hexapod2", "--measured", *map(str, tests_on_disk), "--parameters",
                   *TRUTH, "--band", "0.5", "30", "--out", str(out), "--no-plot"])
    assert status == 0, capsys.readouterr().err
    assert {p.name for p in out.iterdir()} == {"correlation.json", "updated.toml"}
    data = json.loads((out / "correlation.json").read_text())
    assert set(data["parameters"]) == set(TRUTH) and data["unidentifiable"] == []
    for name, p in data["parameters"].items():
        assert set(p) == {"initial", "updated", "std"}
        assert abs(p["updated"] - TRUTH[name]) < 3 * p["std"]
    assert data["frf_error_db"]["after"] < data["frf_error_db"]["before"]
    assert len(data["modes"]) >= 8 and all(
        {"model_hz", "measured_hz", "mac"} <= set(m) for m in data["modes"])
    assert min(m["mac"] for m in data["modes"]) > 0.95
    assert max(abs(m["measured_hz"] / m["model_hz"] - 1) for m in data["modes"]) < 1e-2
    # the updated model is a model file that python -m hexlin.bode reads
    assert bode_main([str(out / "updated.toml"), "--no-plot", "--points", "20",
                      "--out", str(tmp_path / "bode")]) == 0
    assert (tmp_path / "bode" / "bode.json").is_file()
    updated = linearize(load_model(out / "updated.toml"))
    assert updated.manipulator.links[1].strut.k == pytest.approx(
        data["parameters"]["link2.k"]["updated"], rel=1e-12)


@pytest.mark.parametrize("extra, field", [
    (["--parameters", "strut.kk"], "strut.kk"),
    (["--parameters", "link9.c"], "link9.c"),
    (["--band", "100", "200"], "100-200 Hz"),
    (["--band", "5", "1"], "--band"),
])
def test_cli_bad_input_is_one_line_and_nothing_is_written(tests_on_disk, tmp_path, capsys,
                                                          extra, field):
    out = tmp_path / "out"
    status = main(["hexapod2", "--measured", str(tests_on_disk[0]), *extra, "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and field in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists() or not any(out.iterdir())


def test_cli_nan_in_a_measured_file_is_named(tmp_path, capsys):
    f = np.geomspace(1, 10, 10)
    H = np.ones((10, 1, 1), complex)
    H[4] = np.nan
    path = FrequencyResponse(f, H, inputs=("payload_Fz",), outputs=("base_Fz",)).save(
        tmp_path / "t.npz")
    assert main(["hexapod2", "--measured", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "t.npz" in err and "base_Fz / payload_Fz" in err and "nan" in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_cli_modes_adds_the_frequency_residuals(tests_on_disk, tmp_path, capsys):
    """``--modes``: the paired modes' frequencies fitted beside the FRFs, listed in
    correlation.json's mode_residuals (the contract's keys kept); a bad STD is one line."""
    out = tmp_path / "out"
    status = main(["hexapod2", "--measured", str(tests_on_disk[0]), "--parameters", *TRUTH,
                   "--modes", "2e-3", "--out", str(out), "--no-plot"])
    assert status == 0, capsys.readouterr().err
    data = json.loads((out / "correlation.json").read_text())
    assert {"parameters", "modes", "frf_error_db", "unidentifiable"} <= set(data)
    assert data["mode_residuals"] and all(m["frequency_std"] == 2e-3
                                          for m in data["mode_residuals"])
    for name, p in data["parameters"].items():
        assert abs(p["updated"] - TRUTH[name]) < 3 * p["std"]
    bad = tmp_path / "bad"
    assert main(["hexapod2", "--measured", str(tests_on_disk[0]), "--parameters", "link2.k",
                 "--modes", "5", "--out", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "--modes" in err and len(err.strip().splitlines()) == 1
    assert not bad.exists() or not any(bad.iterdir())
