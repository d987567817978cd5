"""python -m hexlin.bode: the JSON contract, CSV, figure and errors."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import assert_db_close
from hexlin.cli.bode import main
from hexlin.description.geometry import preset
from hexlin.engines import linearize


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hexlin.bode", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.mark.slow
def test_default_run_writes_the_contract(tmp_path):
    result = run_cli("--points", "30", "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert "Natural frequencies" in result.stdout and "pin-pin" in result.stdout
    doc = json.loads((tmp_path / "out" / "bode.json").read_text())
    assert doc["bc"] == "pin-slider" and doc["struts"] == "real"
    f = np.array(doc["frequency_hz"])
    assert len(f) == 30 and f[0] == 0.1 and f[-1] == 1000.0
    assert np.allclose(np.diff(np.log10(f)), np.log10(f[1] / f[0]))
    H_db = np.array(doc["H_db"])
    assert H_db.shape == (6, 6, 30)
    assert np.array(doc["H_phase_deg"]).shape == (6, 6, 30)
    expected = linearize(preset("hexapod2")).transfer_matrix(f)
    assert_db_close(np.moveaxis(H_db, -1, 0), expected.magnitude_db(), 1e-9)
    assert doc["natural_frequencies_hz"] == sorted(doc["natural_frequencies_hz"])
    assert len(doc["model"]["links"]) == 6
    assert "pin-pin" in doc["alternatives"]
    assert (tmp_path / "out" / "bode.png").stat().st_size > 10000
    with open(tmp_path / "out" / "bode.csv") as stream:
        rows = list(csv.reader(stream))
    assert len(rows) == 31 and rows[0][0] == "frequency_hz"


@pytest.mark.slow
def test_options_and_exact_zeros(tmp_path):
    code = main(["bipod", "--bc", "pin-slider", "--massless", "--fmin", "1", "--fmax", "100",
                 "--points", "5", "--entries", "11,33,13", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads((tmp_path / "bode.json").read_text())
    assert doc["bc"] == "pin-slider" and doc["struts"] == "massless"
    assert doc["frequency_hz"][0] == 1.0 and doc["frequency_hz"][-1] == 100.0
    # the locked bipod transmits nothing for a y input: exact zeros are -400 dB
    assert doc["H_db"][1][1] == [-400.0] * 5
    assert "alternatives" not in doc


@pytest.mark.slow
def test_moments_option_gives_the_printed_definition(tmp_path):
    assert main(["hexapod2", "--moments", "axial", "--points", "3", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "bode.json").read_text())
    model = linearize(preset("hexapod2"), joint_moments=False)
    expected = model.transfer_matrix(doc["frequency_hz"]).magnitude_db()
    assert_db_close(np.moveaxis(np.array(doc["H_db"]), -1, 0), expected, 1e-9)


@pytest.mark.parametrize("args, words", [
    (["--fmin", "0"], "--fmin"),
    (["--fmin", "10", "--fmax", "5"], "--fmax"),
    (["--points", "1"], "--points"),
    (["--entries", "17"], "--entries"),
    (["--bc", "weld"], "--bc"),
    (["nosuchmodel"], "neither a preset"),
    (["--fmin", "nan"], "--fmin"),
])
def test_bad_input_is_one_line_and_nonzero(tmp_path, args, words):
    result = run_cli(*args, "--out", str(tmp_path / "o"))
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr
    assert not (tmp_path / "o").exists()


def test_bad_model_file_is_one_line(tmp_path):
    model = tmp_path / "m.toml"
    model.write_text('[payload]\nmass = -1\ninertia = [1, 1, 1]\n[[links]]\npin = [0, 0, 0]\n'
                     'direction = [0, 0, -1]\n')
    result = run_cli(str(model), "--out", str(tmp_path / "o"))
    assert result.returncode == 2
    assert result.stderr.strip() == ("hexlin.bode: error: payload.mass: must be a finite "
                                     "number > 0, got -1.0")


def test_help_explains_every_option():
    result = run_cli("--help")
    assert result.returncode == 0
    for option in ("--bc", "--massless", "--fmin", "--fmax", "--points", "--entries",
                   "--moments", "--out"):
        assert option in result.stdout


@pytest.mark.slow
def test_validate_adds_time_domain_points(tmp_path):
    # 10 Hz, not 1 Hz: the bipod's run there is a quarter as long (3 s against 11 s)
    result = run_cli("bipod", "--entries", "11", "--validate", "2", "--fmin", "10",
                     "--fmax", "100", "--points", "20", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    doc = json.loads((tmp_path / "bode.json").read_text())
    records = doc["validation"]
    assert [r["frequency_hz"] for r in records] == [10.0, 100.0]
    for r in records:
        assert r["entry"] == "H11" and r["bc"] == "pin-pin"
        assert abs(r["time_db"] - r["linear_db"]) < 0.1
    with open(tmp_path / "bode_validation.csv") as stream:
        assert len(list(csv.reader(stream))) == 3


@pytest.mark.slow
def test_output_path_problems_are_one_line_and_replace_nothing(tmp_path):
    target = tmp_path / "afile"
    target.write_text("keep")
    result = run_cli("--points", "3", "--out", str(target))
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert target.read_text() == "keep"
    out = tmp_path / "o"
    (out / "bode.json").mkdir(parents=True)
    result = run_cli("--points", "3", "--out", str(out))
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["bode.json"]  # nothing else written


@pytest.mark.slow
def test_compliant_models_reject_bc_and_time_domain(tmp_path):
    model = tmp_path / "j.toml"
    model.write_text(
        "[payload]\nmass = 25.0\ninertia = [0.7608, 0.7608, 0.48]\n"
        "[strut]\nL = 0.3\nk = 5.0e3\nc = 7.2\n"
        "[joint]\nkind = \"planar\"\nshear = 500.0\n"
        "[hexapod]\nr_t = 0.245\nbeta = 1.5707963267948966\ngamma = 1.5707963267948966\n")
    for extra in (["--bc", "both"], ["--validate", "1"]):
        result = run_cli(str(model), "--points", "3", *extra, "--out", str(tmp_path / "o"))
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert main([str(model), "--points", "3", "--out", str(tmp_path / "ok")]) == 0


@pytest.mark.slow
def test_inputs_and_outputs_choose_the_plant(tmp_path):
    code = main(["hexapod2", "--bc", "pin-pin", "--inputs", "base_motion", "--outputs",
                 "payload_motion,strut_force_sensor", "--points", "7",
                 "--entries", "payload_z/base_z,11", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads((tmp_path / "bode.json").read_text())
    assert doc["inputs"] == [f"base_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]
    assert doc["outputs"][:3] == ["payload_x", "payload_y", "payload_z"]
    assert doc["outputs"][6:] == [f"strut{i}_force_sensor" for i in range(1, 7)]
    H_db = np.array(doc["H_db"])
    assert H_db.shape == (12, 6, 7)  # [n_out][n_in][n]
    model = linearize(preset("hexapod2").with_bc("pin-pin"))
    expected = model.transfer_matrix(doc["frequency_hz"], inputs="base_motion",
                                     outputs=["payload_motion", "strut_force_sensor"])
    assert_db_close(np.moveaxis(H_db, -1, 0), expected.magnitude_db(), 1e-9)
    with open(tmp_path / "bode.csv") as stream:
        header = next(csv.reader(stream))
    assert "payload_z/base_z_db" in header and len(header) == 1 + 2 * 12 * 6


@pytest.mark.slow
def test_default_json_carries_the_signal_names(tmp_path):
    assert main(["hexapod1", "--points", "3", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "bode.json").read_text())
    assert doc["inputs"] == ["payload_Fx", "payload_Fy", "payload_Fz", "payload_Tx",
                             "payload_Ty", "payload_Tz"]
    assert doc["outputs"][2] == "base_Fz" and np.array(doc["H_db"]).shape == (6, 6, 3)


@pytest.mark.slow
@pytest.mark.parametrize("args, needle", [
    (["--inputs", "base_wobble"], "'base_wobble'"),
    (["--outputs", "payload_motion,strut9_elongation"], "'strut9_elongation'"),
    (["--outputs", "payload_motion", "--entries", "payload_q/payload_Fx"], "'payload_q'"),
])
def test_unknown_signal_is_one_line_and_nothing_is_written(tmp_path, args, needle):
    result = run_cli("hexapod2", "--points", "3", "--out", str(tmp_path / "out"), *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("hexlin.bode: error:")
    assert "valid" in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_compliant_models_validate_in_the_time_domain(tmp_path):
    """--validate takes compliant joints (issue 14): the planar joint with compliant shear
    and real struts; the time-domain points agree with the linear model."""
    model = tmp_path / "j.toml"
    model.write_text(
        "[payload]\nmass = 25.0\ninertia = [0.7608, 0.7608, 0.48]\n"
        "[strut]\nL = 0.3\nk = 5.0e3\nc = 7.2\neta_t = 0.7\nm_t = 0.6\nI_t = 0.0025\n"
        "eta_b = 0.2\nm_b = 0.4\nI_b = 0.0019\n"
        "[joint]\nkind = \"planar\"\nshear = 500.0\n"
        "[hexapod]\nr_t = 0.245\nbeta = 1.5707963267948966\ngamma = 1.5707963267948966\n")
    out = tmp_path / "o"
    # two entries of the diagonal (a force and a moment) at one point, 100 Hz
    assert main([str(model), "--points", "3", "--fmin", "10", "--fmax", "1000",
                 "--entries", "11,66", "--validate", "1", "--out", str(out)]) == 0
    with open(out / "bode_validation.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    diag = [r for r in rows if r["entry"][1] == r["entry"][2]]
    assert diag and all(abs(float(r["time_db"]) - float(r["linear_db"])) < 0.01 for r in diag)
