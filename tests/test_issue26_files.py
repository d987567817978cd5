"""Issue 26 (second field trial), the file readers' items: complex matrices (19), UFF
PSD units (20), non-finite budget results (24) and small silent issues (30).

The number of the item is in each test's name.
"""

import json
import math

import numpy as np
import pytest

from hexlin.budget import budget
from hexlin.budget.sources import load_sources
from hexlin.budget.sources import loglog_interp
from hexlin.budget.spectra import band_rms, cumulative_rms
from hexlin.cli.bode import main as bode_main
from hexlin.cli.budget import main as budget_main
from hexlin.errors import ModelError
from hexlin.structure import load_structure, matrices, modal

AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")


def one_error_line(capsys, prog):
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{prog}: error: ") and "Traceback" not in err, err
    return lines[0]


def panel_matrices():
    rng = np.random.default_rng(26)
    A = rng.normal(size=(8, 8))
    K = 1e6 * (A @ A.T + 8 * np.eye(8))
    B = rng.normal(size=(8, 8))
    M = 2.0 * (B @ B.T / 8 + np.eye(8))
    return M, K


def ascii_op4(path, arrays):
    """A dense ASCII OP4 file (TYPE 2 real, TYPE 4 complex double)."""
    lines = []
    for name, A in arrays.items():
        A = np.asarray(A)
        complex_ = np.iscomplexobj(A)
        nrow, ncol = A.shape
        lines.append(f"{ncol:8d}{nrow:8d}{1:8d}{4 if complex_ else 2:8d}{name:<8s}1P,3E23.16")
        for j in range(ncol):
            column = A[:, j]
            numbers = (np.column_stack([column.real, column.imag]).ravel() if complex_
                       else column)
            lines.append(f"{j + 1:8d}{1:8d}{len(numbers):8d}")
            for k in range(0, len(numbers), 3):
                lines.append("".join(f"{x:23.16E}" for x in numbers[k:k + 3]))
        lines.append(f"{ncol + 1:8d}{1:8d}{1:8d}")
        lines.append(f"{1.0:23.16E}")
    path.write_text("\n".join(lines) + "\n")


STRUCTURE = ('[structure]\nkind = "matrices"\nfile = "{file}"\nmodal_damping = 0.01\n'
             'interface = [0, 1, 2, 3, 4, 5]\noutputs = {{ instrument = 7 }}\n')


# --- 19: complex matrices are refused, not made real ---------------------------------

def test_19_complex_op4_stiffness_is_one_line_naming_the_matrix(tmp_path, capsys):
    """Nastran writes hysteretic damping as a complex KAA, K0 (1 + i g) (TYPE 4)."""
    M, K = panel_matrices()
    ascii_op4(tmp_path / "panel.op4", {"MAA": M, "KAA": K * (1 + 0.02j)})
    (tmp_path / "panel.toml").write_text(STRUCTURE.format(file="panel.op4"))
    with pytest.raises(ModelError, match=r"^structure.file: panel.op4: matrix 'KAA' \(K\): has "
                                         r"complex entries .*; complex \(structural\) damping"
                                         r".* is not supported: give the real part and the "
                                         r"damping separately \(C, modal_damping or rayleigh"):
        load_structure(tmp_path / "panel.toml")
    out = tmp_path / "out"
    assert bode_main(["hexapod2", "--base", str(tmp_path / "panel.toml"), "--points", "5",
                      "--out", str(out)]) == 2
    assert "matrix 'KAA' (K)" in one_error_line(capsys, "hexlin.bode")
    assert not out.exists()


def test_19_complex_op4_with_zero_imaginary_parts_reads_as_real(tmp_path):
    M, K = panel_matrices()
    ascii_op4(tmp_path / "panel.op4", {"MAA": M, "KAA": K + 0j})
    (tmp_path / "panel.toml").write_text(STRUCTURE.format(file="panel.op4"))
    loaded = load_structure(tmp_path / "panel.toml")
    assert loaded.K.dtype == float and np.allclose(loaded.K, K, rtol=1e-15, atol=0)


@pytest.mark.parametrize("key", ["M", "K", "C"])
def test_19_complex_npz_and_api_matrices_are_refused(tmp_path, key):
    M, K = panel_matrices()
    arrays = {"M": M, "K": K, "C": 1e-4 * K}
    arrays[key] = arrays[key] * (1 + 0.01j)
    np.savez(tmp_path / "panel.npz", **arrays)
    (tmp_path / "panel.toml").write_text(STRUCTURE.format(file="panel.npz").replace(
        "modal_damping = 0.01\n", ""))
    with pytest.raises(ModelError, match=rf"^structure.file: panel.npz: matrix '{key}' "
                                         rf"\({key}\): has complex entries"):
        load_structure(tmp_path / "panel.toml")
    with pytest.raises(ModelError, match=rf"^structure.{key}: has complex entries.*\(C, "
                                         r"modal_damping or rayleigh\)$"):
        matrices(arrays["M"], arrays["K"], C=arrays["C"], interface=range(6))


def test_19_complex_modal_and_frf_arrays_are_refused(tmp_path):
    shapes = np.eye(6, 2)
    with pytest.raises(ModelError, match=r"^structure.interface: has complex entries"):
        modal([1.0, 2.0], 0.01, interface=shapes * (1 + 0.1j))
    with pytest.raises(ModelError, match=r"^structure.frequencies_hz: has complex entries"):
        modal(np.array([1.0, 2.0]) * (1 + 0.1j), 0.01, interface=shapes)
    with pytest.raises(ModelError, match=r"^structure.modal_damping: must be a \(real\) "
                                         r"number"):
        modal([1.0, 2.0], np.complex128(0.01 + 0.02j), interface=shapes)
    np.savez(tmp_path / "s.npz", frequency_hz=np.array([1.0, 2.0]) * (1 + 1e-3j),
             receptance=np.ones((2, 6, 6), complex))
    (tmp_path / "s.toml").write_text('[structure]\nkind = "frf"\nfile = "s.npz"\n'
                                     'interface = [0, 1, 2, 3, 4, 5]\n')
    with pytest.raises(ModelError, match=r"^structure.frequency_hz: has complex entries"):
        load_structure(tmp_path / "s.toml")


# --- 30: small silent issues -----------------------------------------------------------

def test_30_duplicate_modal_output_names_are_refused(tmp_path):
    np.savez(tmp_path / "modes.npz", frequencies_hz=[10.0, 20.0], interface=np.eye(6, 2),
             outputs=np.ones((3, 2)))
    (tmp_path / "modes.toml").write_text(
        '[structure]\nkind = "modal"\nfile = "modes.npz"\nmodal_damping = 0.01\n'
        'outputs = ["a", "b", "a"]\n')
    with pytest.raises(ModelError, match=r"^structure.outputs: 'a' names more than one output "
                                         r"row \(rows 0, 2\)"):
        load_structure(tmp_path / "modes.toml")


def write_asd(folder, text, encoding="utf-8"):
    (folder / "asd.csv").write_text(text, encoding=encoding)
    (folder / "sources.toml").write_text('[[sources]]\nkind = "asd"\nfile = "asd.csv"\n')
    return folder / "sources.toml"


def test_30_a_csv_with_a_byte_order_mark_reads_like_one_without(tmp_path):
    """Excel's "CSV UTF-8" starts the file with U+FEFF."""
    text = "frequency_hz,Fx\n1,1e-3\n1000,2e-3\n"
    (tmp_path / "bom").mkdir()
    (tmp_path / "plain").mkdir()
    bom = load_sources(write_asd(tmp_path / "bom", text, "utf-8-sig"))[0]
    plain = load_sources(write_asd(tmp_path / "plain", text))[0]
    assert (tmp_path / "bom" / "asd.csv").read_bytes().startswith(b"\xef\xbb\xbf")
    assert np.array_equal(bom.parts[0][1], plain.parts[0][1])


@pytest.mark.parametrize("cell", ["1_0", "1e-3_0", "\u0661", "nan", "0x10"])
def test_30_csv_numbers_python_would_accept_are_refused(tmp_path, cell):
    sources = write_asd(tmp_path, f"frequency_hz,Fx\n1,1e-3\n1000,{cell}\n")
    with pytest.raises(ModelError, match=r"^sources\[0\].file: asd.csv row 3, column 2: "
                                         r"must be a finite number \(decimal notation"):
        load_sources(sources)


def test_30_plateau_option_with_an_underscore_is_refused(capsys):
    from hexlin.cli.plateau import main as plateau_main

    assert plateau_main(["--k", "5_000"]) == 2
    assert "--k: must be a number, got '5_000'" in one_error_line(capsys, "hexlin.plateau")


@pytest.mark.parametrize("prog, argv", [
    ("hexlin.bode", ["hexapod2", "--points", "5"]),
    ("hexlin.budget", ["hexapod2", "--sources", "x.toml"]),
    ("hexlin.design", ["study.toml"]),
])
def test_30_empty_out_is_refused(tmp_path, monkeypatch, capsys, prog, argv):
    import importlib

    monkeypatch.chdir(tmp_path)
    main = importlib.import_module(f"hexlin.cli.{prog.split('.')[1]}").main
    assert main([*argv, "--out", ""]) == 2
    assert "--out: must name a folder, got ''" in one_error_line(capsys, prog)
    assert list(tmp_path.iterdir()) == []


# --- 20: one unit check for every UFF reader -----------------------------------------

def write_psd_uff(folder, abscissa="Hz", ordinate="N^2/Hz", denominator="NONE", direction=3):
    pyuff = pytest.importorskip("pyuff")
    f = np.logspace(0, 3, 20)
    record = pyuff.prepare_58(
        binary=0, func_type=9, rsp_node=1, rsp_dir=direction, ref_node=1, ref_dir=direction,
        data=1e-4 * np.ones_like(f), x=f, id1="PSD", abscissa_spec_data_type=18,
        ordinate_spec_data_type=13, orddenom_spec_data_type=13,
        abscissa_axis_units_lab=abscissa, ordinate_axis_units_lab=ordinate,
        orddenom_axis_units_lab=denominator)
    pyuff.UFF(str(folder / "psd.uff")).write_sets([record], mode="add")
    (folder / "sources.toml").write_text('[[sources]]\nkind = "uff"\nfile = "psd.uff"\n')
    return folder / "sources.toml"


@pytest.mark.parametrize("labels, message", [
    (dict(abscissa="rad/s"), r"abscissa data type 18, units 'rad/s' \(want frequency, 18, in "
                             r"Hz\)"),
    (dict(ordinate="g^2/Hz"), r"ordinate units 'g\^2/Hz'; a PSD must be in N\^2/Hz \(a force\)"),
    (dict(ordinate="lbf^2/Hz"), r"ordinate units 'lbf\^2/Hz'"),
    (dict(ordinate="N/sqrt(Hz)"), r"ordinate units 'N/sqrt\(Hz\)'"),
    (dict(ordinate="N", denominator="Hz^0.5"), r"ordinate units 'N / Hz\^0.5'"),
    (dict(ordinate="N^2/Hz", direction=6), r"ordinate units .*a PSD must be in N\^2 m\^2/Hz "
                                          r"\(a moment\)"),
])
def test_20_budget_uff_psd_in_other_units_is_one_line(tmp_path, capsys, labels, message):
    sources = write_psd_uff(tmp_path, **labels)
    with pytest.raises(ModelError, match=r"^sources\[0\].file: psd.uff record 0 has " + message):
        load_sources(sources)
    out = tmp_path / "out"
    assert budget_main(["hexapod2", "--sources", str(sources), "--points", "20",
                        "--out", str(out)]) == 2
    assert "psd.uff record 0 has" in one_error_line(capsys, "hexlin.budget")
    assert not out.exists()


@pytest.mark.parametrize("labels", [dict(), dict(ordinate="NONE"),
                                    dict(ordinate="N^2", denominator="Hz"),
                                    dict(ordinate="N\u00b2/Hz"),
                                    dict(ordinate="(N m)^2/Hz", direction=6)])
def test_20_budget_uff_psd_in_si_reads(tmp_path, labels):
    source = load_sources(write_psd_uff(tmp_path, **labels))[0]
    k = labels.get("direction", 3) - 1
    assert np.allclose(source.parts[0][1][:, k, k].real, 1e-4)


# --- 24: non-finite values never reach the JSON writer -------------------------------

TONAL = ('[[sources]]\nkind = "tonal"\nname = "cooler"\nfundamental_hz = 50.0\n'
         '[[sources.harmonics]]\nforce = [{force}, 0.0, 0.0]\n')
WHEEL = ('[[sources]]\nkind = "wheel"\nname = "RW1"\naxis = [0.0, 0.0, 1.0]\n'
         'speeds_rpm = [{speed}]\nradial_force = [[1.0, {c}]]\n')


def run_budget(tmp_path, text, csv=None):
    if csv is not None:
        (tmp_path / "asd.csv").write_text(csv)
    (tmp_path / "sources.toml").write_text(text)
    out = tmp_path / "out"
    code = budget_main(["hexapod2", "--sources", str(tmp_path / "sources.toml"), "--points",
                        "100", "--out", str(out)])
    return code, out


@pytest.mark.parametrize("text, csv, message", [
    ('[[sources]]\nkind = "asd"\nfile = "asd.csv"\n', "frequency_hz,Fx\n1,1e160\n1000,1e160\n",
     r"sources\[0\].file: asd.csv: column 'Fx': an ASD of 1e\+160 has a PSD \(its square\) "
     r"beyond double precision"),
    (WHEEL.format(speed="1e308", c="1e-7"), None, r"sources: 'RW1': the line frequencies and "
                                                  r"transmitted amplitudes are beyond double"),
    (WHEEL.format(speed="6000.0", c="1e305"), None, r"sources: 'RW1': .* beyond double "
                                                    r"precision"),
])
def test_24_out_of_range_sources_are_one_line_naming_the_source(tmp_path, capsys, text, csv,
                                                                message):
    code, out = run_budget(tmp_path, text, csv)
    assert code == 2
    assert __import__("re").search(message, one_error_line(capsys, "hexlin.budget"))
    assert not out.exists()


@pytest.mark.parametrize("text, csv", [
    (TONAL.format(force="1e300"), None),
    (WHEEL.format(speed="1000.0", c="1e300"), None),
    # the band edge (1000 Hz) on two rows that are equal in log
    ('[[sources]]\nkind = "asd"\nfile = "asd.csv"\n',
     "frequency_hz,Fx\n1,1e-3\n1000,1e-3\n1000.0000000000001,1e-3\n"),
])
@pytest.mark.slow
def test_24_huge_but_finite_sources_give_finite_json(tmp_path, text, csv):
    code, out = run_budget(tmp_path, text, csv)
    assert code == 0
    document = json.loads((out / "budget.json").read_text())  # strict: no NaN, no Infinity
    result = document["results"][0]
    assert all(math.isfinite(v) and v > 0 for v in
               (result["band_rms"]["Fx"], result["band_rms_hard"]["Fx"]))


def test_24_tonal_line_of_1e300_scales_like_a_line_of_1(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "s.toml").write_text(TONAL.format(force="1e300"))
    (tmp_path / "b" / "s.toml").write_text(TONAL.format(force="1.0"))
    a = budget("hexapod2", tmp_path / "a" / "s.toml", points=100).results[0]
    b = budget("hexapod2", tmp_path / "b" / "s.toml", points=100).results[0]
    for key in ("band_rms", "band_rms_hard", "band_rms_lines"):
        for axis, value in getattr(b, key).items():
            assert getattr(a, key)[axis] == pytest.approx(1e300 * value, rel=1e-12, abs=0)


def test_24_asd_of_1e153_scales_like_an_asd_of_1e_3(tmp_path):
    """The band RMS was 2.1x low (round-off dropped against an inf at the resonance) and the
    hard-mounted one inf."""
    results = []
    for asd in ("1e153", "1e-3"):
        (tmp_path / asd).mkdir()
        (tmp_path / asd / "asd.csv").write_text(f"frequency_hz,Fx\n1,{asd}\n1000,{asd}\n")
        (tmp_path / asd / "s.toml").write_text('[[sources]]\nkind = "asd"\nfile = "asd.csv"\n')
        results.append(budget("hexapod2", tmp_path / asd / "s.toml", points=200).results[0])
    big, small = results
    for key in ("band_rms", "band_rms_hard"):
        for axis, value in getattr(small, key).items():
            assert getattr(big, key)[axis] == pytest.approx(1e156 * value, rel=1e-12, abs=0)
    assert np.allclose(big.asd, 1e156 * small.asd, rtol=1e-12, atol=0)
    assert np.allclose(big.cumulative_rms, 1e156 * small.cumulative_rms, rtol=1e-12, atol=0)


def test_24_band_integration_is_exact_scaling_and_guards_equal_logs():
    f = np.logspace(0, 3, 50)
    psd = np.vstack([1e-6 / (1 + (f / 30) ** 2), 1e306 * np.ones_like(f)])
    rms = band_rms(f, psd, (2.0, 900.0))
    assert rms[0] == band_rms(f, psd[:1] * 2.0 ** -60, (2.0, 900.0))[0] * 2.0 ** 30  # exact
    assert rms[1] == pytest.approx(math.sqrt(1e306) * math.sqrt(898.0), rel=1e-12)
    assert np.all(np.isfinite(cumulative_rms(f, psd)))
    xp = np.array([1.0, 1000.0, np.nextafter(1000.0, 2000.0)])
    assert np.log(xp[1]) == np.log(xp[2])
    assert np.array_equal(loglog_interp([1000.0, 10.0], xp, [2.0, 2.0, 2.0]), [2.0, 2.0])


def test_24_json_writer_names_the_non_finite_field(tmp_path):
    from hexlin.io.files import atomic_write_all, json_writer

    with pytest.raises(ModelError, match=r"^JSON output: results\[0\].band_rms.Fx is not a "
                                         r"finite number"):
        atomic_write_all([(tmp_path / "x.json",
                           json_writer({"results": [{"band_rms": {"Fx": math.inf}}]}))])
    assert list(tmp_path.iterdir()) == []
