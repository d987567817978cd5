"""``python -m hexlin.budget`` and the source/requirement file formats (issue 13)."""

import contextlib
import csv
import json
import sys

import numpy as np
import pytest

from hexlin.budget import budget, example_path, load_sources, read_budget_json
from hexlin.cli.budget import main
from hexlin.description.geometry import preset
from hexlin.conventions import OUTPUTS
from hexlin.engines import linearize

AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")


def write_csv(path, f, columns):
    names = list(columns)
    with open(path, "w") as stream:
        stream.write(",".join(["frequency_hz"] + names) + "\n")
        for i, x in enumerate(f):
            stream.write(",".join(repr(float(v)) for v in [x] + [columns[n][i] for n in names])
                         + "\n")


def asd_columns():
    # 6 significant digits: what an ASCII UFF 58 record keeps of an uneven abscissa
    f = np.array([float(f"{x:.5e}") for x in np.logspace(0, 3, 40)])
    return f, {"Fx": 0.02 * (1 + (f / 30.0) ** 2) ** -0.5, "Fz": 0.01 * np.ones_like(f),
               "Tz": 1e-3 * (f / 100.0) ** 0.5}


def write_sources(folder, body):
    path = folder / "sources.toml"
    path.write_text(body)
    return path


ASD_TOML = '[[sources]]\nkind = "asd"\nname = "bb"\nfile = "asd.csv"\n'


def test_uff58_written_by_pyuff_reproduces_the_csv_result(tmp_path):
    """The same spectra as PSD records (function type 9) in a UFF 58 file written by
    pyuff give the CSV result to the file's precision (ordinates: 12 digits)."""
    pyuff = pytest.importorskip("pyuff")
    f, cols = asd_columns()
    write_csv(tmp_path / "asd.csv", f, cols)
    records = []
    for name, asd in cols.items():
        records.append(pyuff.prepare_58(
            binary=0, func_type=9, rsp_node=1, rsp_dir=AXES.index(name) + 1, ref_node=1,
            ref_dir=AXES.index(name) + 1, data=asd ** 2, x=f, id1=f"PSD {name}",
            rsp_ent_name="wheel", ref_ent_name="wheel", abscissa_spacing=0, ord_data_type=4,
            abscissa_spec_data_type=18, ordinate_spec_data_type=13,
            orddenom_spec_data_type=13, z_axis_spec_data_type=0))
    pyuff.UFF(str(tmp_path / "psd.uff")).write_sets(records, mode="add")
    (tmp_path / "csv.toml").write_text(ASD_TOML)
    (tmp_path / "uff.toml").write_text('[[sources]]\nkind = "uff"\nname = "bb"\nfile = "psd.uff"\n')
    a = budget("hexapod2", tmp_path / "csv.toml", points=500).results[0]
    b = budget("hexapod2", tmp_path / "uff.toml", points=500).results[0]
    assert np.allclose(a.asd, b.asd, rtol=1e-9, atol=0)
    for axis in OUTPUTS:
        assert b.band_rms[axis] == pytest.approx(a.band_rms[axis], rel=1e-9)
    # units: the input ASD is N/sqrt(Hz): the hard-mounted base Fz ASD is the input's
    assert np.allclose(a.asd_hard[:, 2], 0.01, rtol=1e-12)
    assert a.band_rms_hard["Fz"] == pytest.approx(0.01 * np.sqrt(999.0), rel=1e-9)


def test_csv_is_interpolated_log_log_and_zero_outside(tmp_path):
    f = np.array([10.0, 100.0])
    write_csv(tmp_path / "asd.csv", f, {"Fx": [1.0, 0.01]})  # -40 dB/dec
    src = load_sources(write_sources(tmp_path, ASD_TOML))[0]
    S = src.csd([5.0, 10.0, np.sqrt(1000.0), 100.0, 200.0])
    assert np.sqrt(S[:, 0, 0].real) == pytest.approx([0.0, 1.0, 0.1, 0.01, 0.0], rel=1e-12)


@pytest.mark.slow
def test_cli_figures_drawn_by_a_second_process_are_those_drawn_here(tmp_path, monkeypatch):
    """hexlin.cli.common.figure_process: the waterfalls drawn by the spawned process are
    byte for byte those drawn in the command's own process, and so are the tables."""
    from hexlin.cli import common

    sources = write_sources(tmp_path, example_path("wheel_sources.toml").read_text()
                            .replace("speed_points = 200", "speed_points = 20"))
    argv = ["hexapod2", "--sources", str(sources), "--points", "200", "--out"]
    monkeypatch.setenv(common.FIGURE_PROCESS_ENV, "0")
    assert main(argv + [str(tmp_path / "here")]) == 0
    monkeypatch.delenv(common.FIGURE_PROCESS_ENV)
    pools = []
    original = common.figure_process

    @contextlib.contextmanager
    def watched(wanted, modules=()):
        with original(wanted, modules) as pool:
            pools.append(pool)
            yield pool

    monkeypatch.setattr(common, "figure_process", watched)
    assert main(argv + [str(tmp_path / "there")]) == 0
    assert len(pools) == 1 and pools[0] is not None  # the process was started
    here = sorted(p.name for p in (tmp_path / "here").iterdir())
    assert here == sorted(p.name for p in (tmp_path / "there").iterdir())
    assert "budget_waterfall_1.png" in here and "budget_lines.png" in here
    for name in here:
        assert (tmp_path / "here" / name).read_bytes() == \
            (tmp_path / "there" / name).read_bytes(), name


def test_cli_writes_budget_json_csv_and_figures(tmp_path):
    f, cols = asd_columns()
    write_csv(tmp_path / "asd.csv", f, cols)
    body = ASD_TOML + (example_path("wheel_sources.toml").read_text()
                       .replace("speed_points = 200", "speed_points = 40"))
    body += ('\n[[sources]]\nkind = "tonal"\nname = "cooler"\nfundamental_hz = 50.0\n'
             'position = [0.0, 0.1, 0.0]\n[[sources.harmonics]]\norder = 1\n'
             'force = [0.0, 0.0, 0.05]\n[[sources.harmonics]]\norder = 2\n'
             'force = [0.0, 0.0, 0.02]\nforce_phase_deg = [0.0, 0.0, 90.0]\n')
    sources = write_sources(tmp_path, body)
    req = tmp_path / "req.toml"
    req.write_text('[masks.Fx]\nkind = "asd"\npoints = [[0.5, 1e-3], [2000.0, 1e-3]]\n'
                   '[masks.Mx]\nkind = "amplitude"\npoints = [[1.0, 1e-3], [1000.0, 1e-3]]\n'
                   '[band_rms]\nFz = 0.05\n')
    out = tmp_path / "out"
    status = main(["hexapod2", "--sources", str(sources), "--requirement", str(req),
                   "--bc", "both", "--band", "1", "1000", "--points", "300", "--out", str(out)])
    assert status == 0
    names = {p.name for p in out.iterdir()}
    assert {"budget.json", "budget_spectra.csv", "budget_lines.csv", "budget_summary.csv",
            "budget_margins.csv", "budget_spectra.png", "budget_cumulative.png",
            "budget_lines.png", "budget_waterfall_1.png", "budget_waterfall_2.png"} <= names
    doc = read_budget_json(out / "budget.json")  # compact: the arrays in budget.npz
    assert [r["bc"] for r in doc["results"]] == ["pin-slider", "pin-pin"]
    for r in doc["results"]:
        assert r["band_hz"] == [1.0, 1000.0]
        assert set(r["band_rms"]) == set(OUTPUTS)
        assert all(v >= 0 for v in r["band_rms"].values())
        assert r["verdict"] in ("pass", "fail")
        assert set(r["margins"]) == {"Fx", "Mx", "Fz"}
        assert r["margins"]["Mx"]["mask"]["worst"]["source"] in ("RW1", "cooler")
        assert len(r["asd"]["Fx"]) == 300 and len(r["envelope"]["Mx"]) == 300
        assert r["waterfalls"][0]["peaks"]["Fx"]["nearest_mode"]["mode"] >= 1
    assert [s["kind"] for s in doc["sources"]] == ["asd", "wheel", "tonal"]
    assert len(doc["sources"][1]["speeds_rpm"]) == 40
    with open(out / "budget_spectra.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header[0] == "frequency_hz" and "hexapod2, pin-pin Fx_asd" in header


def _bad(tmp_path, capsys, argv):
    out = tmp_path / "out"
    status = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and err.startswith("hexlin.budget: error: ")
    assert not out.exists()
    return err


@pytest.mark.parametrize("body, field", [
    ('[[sources]]\nkind = "fan"\n', "sources[0].kind: unknown source kind 'fan'"),
    ('[[sources]]\nkind = "wheel"\naxis = [0, 0, 1]\nspeed_rpm = [-10.0, 100.0]\n'
     'radial_force = [[1.0, 1e-7]]\n', "sources[0].speed_rpm[0]: must be a finite number >= 0"),
    ('[[sources]]\nkind = "wheel"\naxis = [0, 0, 1]\nspeeds_rpm = [10.0, -1.0]\n'
     'radial_force = [[1.0, 1e-7]]\n', "sources[0].speeds_rpm[1]"),
    ('[[sources]]\nkind = "wheel"\naxis = [0, 0, 0]\nspeeds_rpm = [10.0]\n'
     'radial_force = [[1.0, 1e-7]]\n', "sources[0].axis"),
    ('[[sources]]\nkind = "asd"\nfile = "missing.csv"\n', "sources[0].file"),
    ('[[sources]]\nkind = "tonal"\nfundamental_hz = 50.0\nharmonics = [{order = 1, '
     'force = [1.0, 0.0]}]\n', "sources[0].harmonics[0].force"),
])
def test_bad_sources_one_line_exit_2_nothing_written(tmp_path, capsys, body, field):
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources", str(write_sources(tmp_path, body))])
    assert field in err


def test_csv_missing_column(tmp_path, capsys):
    (tmp_path / "asd.csv").write_text("freq,Fx\n1,0.1\n10,0.1\n")
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources",
                                  str(write_sources(tmp_path, ASD_TOML))])
    assert "sources[0].file" in err and "missing column 'frequency_hz'" in err
    (tmp_path / "asd.csv").write_text("frequency_hz\n1\n10\n")
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources",
                                  str(write_sources(tmp_path, ASD_TOML))])
    assert "missing column" in err and "Fx" in err
    (tmp_path / "asd.csv").write_text("frequency_hz,Fq\n1,0.1\n10,0.1\n")
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources",
                                  str(write_sources(tmp_path, ASD_TOML))])
    assert "unknown column 2 in the header" in err and "Fq" not in err  # no content echoed


def test_uff_record_of_the_wrong_type(tmp_path, capsys):
    pyuff = pytest.importorskip("pyuff")
    f = np.linspace(1.0, 100.0, 20)
    common = dict(binary=0, rsp_node=1, ref_node=1, ref_dir=3, data=f * 0 + 1e-4, x=f,
                  id1="x", rsp_ent_name="w", ref_ent_name="w", abscissa_spacing=0,
                  ord_data_type=4, abscissa_spec_data_type=18, ordinate_spec_data_type=13,
                  orddenom_spec_data_type=13, z_axis_spec_data_type=0)
    records = [pyuff.prepare_58(func_type=9, rsp_dir=3, **common),
               pyuff.prepare_58(func_type=1, rsp_dir=1, **common)]  # a time response
    pyuff.UFF(str(tmp_path / "bad.uff")).write_sets(records, mode="add")
    sources = write_sources(tmp_path, '[[sources]]\nkind = "uff"\nfile = "bad.uff"\n')
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources", str(sources)])
    assert "sources[0].file" in err and "record 1" in err and "function type 1" in err


def test_mask_that_does_not_cover_the_band(tmp_path, capsys):
    f, cols = asd_columns()
    write_csv(tmp_path / "asd.csv", f, cols)
    req = tmp_path / "req.toml"
    req.write_text('[masks.Fy]\nkind = "asd"\npoints = [[2.0, 1e-3], [1000.0, 1e-3]]\n')
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources", str(write_sources(tmp_path, ASD_TOML)),
                                  "--requirement", str(req)])
    assert "requirement.masks.Fy.points" in err and "2 to 1000 Hz" in err


@pytest.mark.parametrize("text, field", [
    ('[masks.Fq]\nkind = "asd"\npoints = [[1, 1], [1000, 1]]\n', "requirement.masks.Fq"),
    ('[masks.Fx]\nkind = "psd"\npoints = [[1, 1], [1000, 1]]\n', "requirement.masks.Fx.kind"),
    ('[masks.Fx]\nkind = "asd"\npoints = [[1, -1], [1000, 1]]\n',
     "requirement.masks.Fx.points[0][1]"),
    ('[band_rms]\nFx = 0\n', "requirement.band_rms.Fx"),
])
def test_bad_requirement(tmp_path, capsys, text, field):
    f, cols = asd_columns()
    write_csv(tmp_path / "asd.csv", f, cols)
    req = tmp_path / "req.toml"
    req.write_text(text)
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources", str(write_sources(tmp_path, ASD_TOML)),
                                  "--requirement", str(req)])
    assert field in err


def test_bad_band_and_model(tmp_path, capsys):
    f, cols = asd_columns()
    write_csv(tmp_path / "asd.csv", f, cols)
    sources = str(write_sources(tmp_path, ASD_TOML))
    assert "--band" in _bad(tmp_path, capsys, ["hexapod2", "--sources", sources,
                                               "--band", "100", "10"])
    assert "model" in _bad(tmp_path, capsys, ["hexapod9", "--sources", sources])


@pytest.mark.slow
def test_existing_outputs_are_kept_when_a_run_fails(tmp_path, capsys):
    f, cols = asd_columns()
    write_csv(tmp_path / "asd.csv", f, cols)
    sources = write_sources(tmp_path, ASD_TOML)
    out = tmp_path / "out"
    assert main(["hexapod2", "--sources", str(sources), "--points", "50", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (tmp_path / "asd.csv").write_text("frequency_hz,Fx\n1,0.1\n")
    assert main(["hexapod2", "--sources", str(sources), "--out", str(out)]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_csd_csv_source(tmp_path):
    f = [1.0, 10.0, 1000.0]
    # Fx and Ty fully coherent with a 90 degree phase: S = a a^H with a = [1, 0.1 j] (Fx, Ty)
    write_csv(tmp_path / "csd.csv", f, {"Fx.Fx": [1.0] * 3, "Ty.Ty": [0.01] * 3,
                                        "Fx.Ty": [0.0] * 3, "Fx.Ty_im": [-0.1] * 3})
    src = load_sources(write_sources(tmp_path, '[[sources]]\nkind = "csd"\nfile = "csd.csv"\n'))[0]
    S = src.csd([100.0])[0]
    a = np.array([1, 0, 0, 0, 0.1j, 0])
    assert np.allclose(S, np.outer(a, a.conj()), atol=1e-15)
    r = budget("hexapod2", [src], points=200).results[0]
    herm = np.abs(r.csd - np.conj(np.swapaxes(r.csd, 1, 2))).max()
    assert herm <= 1e-12 * np.abs(r.csd).max()
    # coherent inputs: the output ASD is |H a|, not the uncorrelated sum
    H = linearize(preset("hexapod2")).transfer_matrix(r.frequency_hz).H
    assert np.allclose(r.asd, np.abs(H @ a), rtol=1e-10)


def test_uff_without_pyuff_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyuff", None)
    sources = write_sources(tmp_path, '[[sources]]\nkind = "uff"\nfile = "x.uff"\n')
    (tmp_path / "x.uff").write_text("")
    err = _bad(tmp_path, capsys, ["hexapod2", "--sources", str(sources)])
    assert "hexlin[budget]" in err and "pyuff" in err


# ----------------------------------------------------------------------------------
# budget.json compact by default, --full, to_dataframe, progress (issue 22 item 4)
# ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_compact_json_reads_back_as_the_full_document(tmp_path):
    sources = example_path("wheel_sources.toml")
    req = example_path("wheel_requirement.toml")
    args = ["hexapod2", "--sources", str(sources), "--requirement", str(req), "--points",
            "200", "--no-plot", "--out"]
    assert main(args + [str(tmp_path / "compact")]) == 0
    assert main(args + [str(tmp_path / "full"), "--full"]) == 0
    compact, full = tmp_path / "compact" / "budget.json", tmp_path / "full" / "budget.json"
    assert (tmp_path / "compact" / "budget.npz").exists()
    assert not (tmp_path / "full" / "budget.npz").exists()
    doc = json.loads(compact.read_text())
    whole = json.loads(full.read_text())
    r = doc["results"][0]
    # every key of the full document is there; the arrays are references into the npz
    assert set(doc) - {"arrays"} == set(whole) and set(r) == set(whole["results"][0])
    assert r["asd"]["Fx"] == {"npz": "results/0/asd/Fx", "shape": [200]}
    assert r["waterfalls"][0]["amplitude"]["Fx"]["shape"] == [
        len(whole["results"][0]["waterfalls"][0]["speeds_rpm"]), 24]
    assert r["band_rms"] == whole["results"][0]["band_rms"]  # scalars stay inline
    assert r["margins"]["Fx"]["mask"]["worst"] == whole["results"][0]["margins"]["Fx"][
        "mask"]["worst"]
    assert read_budget_json(compact) == whole == read_budget_json(full)
    assert compact.stat().st_size < full.stat().st_size / 10


def test_to_dataframe_has_one_row_per_result_and_output():
    pandas = pytest.importorskip("pandas")
    b = budget("hexapod2", example_path("wheel_sources.toml"),
               requirement=example_path("wheel_requirement.toml"), bc="both", points=100)
    df = b.to_dataframe()
    assert isinstance(df, pandas.DataFrame) and len(df) == 2 * 6
    for r in b.results:
        rows = df[df["label"] == r.label].set_index("output")
        for axis in OUTPUTS:
            assert rows.loc[axis, "band_rms"] == r.band_rms[axis]
        assert rows.loc["Fx", "worst_margin_db"] == r.margins["Fx"]["worst_margin_db"]
        assert np.isnan(rows.loc["Mz", "worst_margin_db"])  # the requirement leaves Mz free
    # band RMS = broadband and lines added in power
    np.testing.assert_allclose(df["band_rms"] ** 2, df["band_rms_broadband"] ** 2
                               + df["band_rms_lines"] ** 2, rtol=1e-12)


def test_progress_lines_on_a_long_budget_and_none_on_a_short_one(monkeypatch, capsys):
    from hexlin.budget import core

    args = ("hexapod2", example_path("wheel_sources.toml"))
    budget(*args, points=100, progress=True)
    assert "hexlin.budget" not in capsys.readouterr().err  # under PROGRESS_DELAY_S
    monkeypatch.setattr(core, "PROGRESS_DELAY_S", 0.0)
    b = budget(*args, points=100, progress=True, bc="both")
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("hexlin.budget: ") for line in err)
    points = sum(len(w.speeds_rpm) * len(w.harmonics) for r in b.results for w in r.waterfalls)
    assert err[-1].startswith(f"hexlin.budget: {points}/{points} line points, ")
    assert "ETA" in err[-1] and "line points/s" in err[-1]
