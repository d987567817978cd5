"""Peaks on a structure and the modal-truncation guard (issue 22, items 2 and 3)."""

import json
import warnings

import numpy as np
import pytest

import hexlin
from hexlin.bode import main
from hexlin.conventions import frequency_grid
from hexlin.errors import ModelWarning
from hexlin.structure import check_modes, couple
from hexlin.structure.examples import panel_modal, write_panel

#: The coupled modes' damping: a 0.1 % panel (12 modes, below 1 kHz).
ZETA = 0.001


def _dense_peaks(system, outputs, lo=10.0, hi=1000.0):
    """Each entry's largest |H| on a sweep 100 times finer than the modes' width."""
    fn, zeta = system.natural_frequencies(), system.damping_ratios()
    inside = (fn >= lo) & (fn <= hi)
    sweep = np.concatenate([np.linspace(f * (1 - 5 * z), f * (1 + 5 * z), 1001)
                            for f, z in zip(fn[inside], zeta[inside])])
    sweep = np.unique(np.concatenate([sweep, frequency_grid(lo, hi, 4000)]))
    H = system.transfer_matrix(sweep, outputs=outputs).H
    return 20 * np.log10(np.abs(H).max(axis=0)), fn[inside], zeta[inside]


@pytest.mark.slow
def test_bode_on_a_structure_reports_the_peaks_of_lightly_damped_modes(tmp_path):
    files = write_panel(tmp_path / "panel", n_modes=12, modal_damping=ZETA, residual=False)
    iso = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    system = couple(iso, files["modal"])
    truth, fn, zeta = _dense_peaks(system, "structure_acceleration")
    assert zeta.min() < 2 * ZETA and len(fn) > 5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)  # 12 modes: the guard's business
        assert main(["hexapod2", "--bc", "pin-pin", "--base", str(files["modal"]),
                     "--outputs", "structure_acceleration", "--fmin", "10", "--fmax", "1000",
                     "--out", str(tmp_path / "out")]) == 0
    doc = json.loads((tmp_path / "out" / "bode.json").read_text())
    grid = np.array(doc["frequency_hz"])
    assert np.all(np.isin(frequency_grid(10.0, 1000.0, 400), grid))  # the log grid, kept
    on_grid = np.array(doc["H_db"]).max(axis=2)
    assert np.all(np.abs(on_grid - truth) < 0.1)  # bode.csv and bode.png see the peaks
    peaks = {(p["output"], p["input"]): p for p in doc["peaks"]}
    reported = np.array([[peaks[o, i]["db"] for i in doc["inputs"]] for o in doc["outputs"]])
    assert np.all(np.abs(reported - truth) < 0.01)
    # each at a frequency where the model gives that value
    p = doc["peaks"][0]
    H = system.transfer_matrix([p["frequency_hz"]], outputs="structure_acceleration").H
    assert 20 * np.log10(abs(H[0, 0, 0])) == pytest.approx(p["db"], abs=1e-9)
    assert doc["truncation"]["modes"] == 12 and not doc["truncation"]["converged"]


@pytest.mark.slow
def test_rigid_ground_bode_json_keeps_its_grid_and_values(tmp_path):
    assert main(["hexapod2", "--bc", "pin-slider", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "bode.json").read_text())
    grid = np.logspace(-1, 3, 400)
    grid[0], grid[-1] = 0.1, 1000.0
    assert doc["frequency_hz"] == grid.tolist()
    iso = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-slider"))
    H = iso.transfer_matrix(grid).magnitude_db()
    assert np.array(doc["H_db"]) == pytest.approx(np.moveaxis(H, 0, -1), abs=1e-12)
    assert "peaks" not in doc and "truncation" not in doc


@pytest.mark.slow
def test_a_30_mode_panel_over_1_khz_is_warned_about_and_a_converged_one_is_not(tmp_path,
                                                                            capsys):
    with pytest.warns(ModelWarning, match=r"keeps 30 modes, the highest at 995 Hz, below 1\.5 "
                      r"x the top of the band 10-1000 Hz.*keep modes up to 1500 Hz"):
        info = check_modes(panel_modal(30, residual=True), (10.0, 1000.0))
    assert not info["converged"] and info["residual"]
    files = write_panel(tmp_path / "default")  # enough for 1 kHz
    converged = hexlin.structure.load_structure(files["modal"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        info = check_modes(converged, (10.0, 1000.0))
        assert check_modes(panel_modal(30), (1.0, 600.0))["converged"]
    assert info["converged"] and info["highest_mode_hz"] >= 1500 and info["modes"] == 43
    # the command line: one line, once, with --bc both too
    thirty = write_panel(tmp_path / "thirty", n_modes=30)
    args = ["hexapod2", "--bc", "both", "--outputs", "structure_acceleration", "--fmin", "10",
            "--fmax", "1000", "--points", "50"]
    assert main(args + ["--base", str(thirty["modal"]), "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("hexlin.bode: warning: structure: 'example "
                                               "panel' keeps 30 modes")
    assert main(args + ["--base", str(files["modal"]), "--out", str(tmp_path / "b")]) == 0
    assert capsys.readouterr().err == ""
    doc = json.loads((tmp_path / "b" / "bode.json").read_text())
    assert doc["truncation"]["converged"] and doc["truncation"]["modes"] == 43
    assert set(doc["alternatives"]["pin-pin"]) >= {"peaks", "mode_energy"}


def test_budget_on_a_structure_sees_the_peaks_of_lightly_damped_modes(tmp_path):
    from hexlin.budget import budget
    from hexlin.budget.sources import BroadbandSource
    from hexlin.budget.spectra import margin_db

    structure = panel_modal(12, modal_damping=ZETA)
    iso = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    S = np.zeros((2, 6, 6), dtype=complex)
    S[:, 2, 2] = 0.01 ** 2  # 0.01 N/sqrt(Hz) along z at the CM
    noise = BroadbandSource(name="noise", kind="asd", parts=((np.array([10.0, 1000.0]), S),),
                            position=np.zeros(3))
    axis = "structure_instrument_z_acceleration"
    mask = 1e-4  # m/s^2/sqrt(Hz), flat
    requirement = {"masks": {axis: {"kind": "asd", "points": [[10.0, mask], [1000.0, mask]]}}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        r = budget(iso, [noise], requirement=requirement, band_hz=(10.0, 1000.0),
                   points=400, base=structure).results[0]
    system = couple(iso, structure)
    truth, _, _ = _dense_peaks(system, "structure_acceleration")
    k = r.outputs.index(axis)
    peak_db = truth[2, 2] + 20 * np.log10(0.01)  # |H_z,Fz| x 0.01 N/sqrt(Hz)
    assert abs(20 * np.log10(r.asd[:, k].max()) - peak_db) < 0.1  # the grid sees it
    worst = r.margins[axis]["mask"]["worst"]
    assert abs(worst["margin_db"] - margin_db(mask, 10 ** (peak_db / 20))) < 0.01
    H = system.transfer_matrix([worst["frequency_hz"]], outputs="structure_acceleration").H
    assert worst["level"] == pytest.approx(abs(H[0, 2, 2]) * 0.01, rel=1e-9)
