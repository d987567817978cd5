"""Issue 10: hostile input, signals and concurrent runs, and what a new user tripped over.

Each numbered item of the field trial has a test here (the number is in the test's name);
the hostile-input suite generates TOML documents by mutating valid models.
"""

import contextlib
import csv
import dataclasses
import io
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hexlin
from hexlin.cli.bode import main as bode_main
from hexlin.cli.plateau import main as plateau_main
from hexlin.conventions import magnitude_db
from hexlin.errors import ModelError, ModelWarning
from hexlin.studies.planar_joint import table5_joint

ROOT = pathlib.Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [
    os.environ.get("PYTHONPATH")])]), "MPLBACKEND": "Agg"}

MODEL = """name = "trial"
[payload]
mass = 25.0
inertia = [0.7608, 0.7608, 0.48]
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
[hexapod]
r_t = 0.245
beta = 1.5707963267948966
gamma = 0.9553166181245093
cm_below = 0.03
"""


def cli(*args):
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          env=ENV, timeout=300)


def one_error_line(stderr: str, prog: str = "hexlin.bode") -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"{prog}: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


def run_bode(tmp_path, text, *extra):
    path = tmp_path / "m.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code = bode_main([str(path), "--points", "5", "--out", str(out), *extra])
    return code, out


def assert_clean(out: pathlib.Path):
    if out.exists():
        assert not [p for p in out.iterdir() if p.name.startswith(".")], list(out.iterdir())


# ------------------------------------------------------------------ 1, 2: numbers

@pytest.mark.parametrize("field, line", [
    ("payload.mass", "mass = 1" + "0" * 400),
    ("strut.k", "k = 1" + "0" * 400),
    ("hexapod.r_t", "r_t = 1" + "0" * 400),
])
def test_1_huge_toml_integers_are_one_line(tmp_path, capsys, field, line):
    key = line.split(" = ")[0]
    text = "\n".join(line if row.split(" = ")[0] == key else row for row in MODEL.splitlines())
    code, out = run_bode(tmp_path, text)
    assert code == 2
    message = one_error_line(capsys.readouterr().err)
    assert field in message and "too large for a float" in message
    assert not out.exists()


def test_1_huge_integer_in_a_joint_table(tmp_path, capsys):
    code, _ = run_bode(tmp_path, MODEL + "[joint]\nkind = \"planar\"\nshear = 1" + "0" * 400 + "\n")
    assert code == 2
    assert "joint.shear" in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("old, new, field", [
    ("k = 5.0e3", "k = 1e308", "K"), ("c = 7.2", "c = 1e308", "C"),
    ("m_t = 0.6", "m_t = 1e308", "M"), ("r_t = 0.245", "r_t = 1e308", ""),
])
def test_2_extreme_finite_values_are_one_line(tmp_path, capsys, old, new, field):
    code, out = run_bode(tmp_path, MODEL.replace(old, new))
    assert code == 2
    message = one_error_line(capsys.readouterr().err)
    assert field in message.split("error: ")[1]
    assert not out.exists()


@pytest.mark.parametrize("links", [
    'pin = [1e308, 0.0, 0.0]\ndirection = [0.0, 0.0, -1.0]',
])
def test_2_extreme_positions_are_one_line(tmp_path, capsys, links):
    text = MODEL.split("[hexapod]")[0] + "".join(
        f"[[links]]\n{links if i == 0 else f'pin = [{np.cos(i):.3f}, {np.sin(i):.3f}, 0.0]'}"
        + ("" if i == 0 else f"\ndirection = [{-np.cos(i) / 2:.3f}, {-np.sin(i) / 2:.3f}, -0.8]")
        + "\n" for i in range(6))
    code, _ = run_bode(tmp_path, text)
    assert code == 2
    one_error_line(capsys.readouterr().err)


def test_2_extreme_reference_point_is_one_line(tmp_path, capsys):
    code, _ = run_bode(tmp_path, MODEL.replace('name = "trial"', 'name = "trial"\n'
                                               'reference_point = [1e308, 1e308, 1e308]'))
    assert code == 2
    assert "overflow" in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("option", [["--k", "1e308"], ["--L", "1e200"]])
def test_2_plateau_extremes_are_one_line(capsys, option):
    assert plateau_main(option) == 2
    one_error_line(capsys.readouterr().err, "hexlin.plateau")


# ------------------------------------------------------------------ 3: huge directions

def test_3_huge_direction_components_are_normalised():
    strut = hexlin.preset("hexapod2").links[0].strut
    unit = np.array([0.3, -0.4, -0.866])
    for scale in (1e154, 1e300, 1e-300):
        link = hexlin.Link(pin=[0.1, 0, 0], direction=(unit * scale).tolist(), strut=strut)
        np.testing.assert_allclose(link.direction, unit / np.linalg.norm(unit), rtol=1e-15)


# ------------------------------------------------------------------ 4: joint damping

def _with_joint(joint):
    base = hexlin.preset("hexapod2")
    return dataclasses.replace(base, links=tuple(dataclasses.replace(link, joint=joint)
                                                 for link in base.links))


def test_4_extreme_joint_damping_is_refused_and_large_damping_tends_to_rigid():
    with pytest.raises(ModelError, match="damping"):
        hexlin.linearize(_with_joint(table5_joint(shear_damping=1e20)))
    rigid = hexlin.linearize(_with_joint(table5_joint().replace(shear=None)))
    damped = hexlin.linearize(_with_joint(table5_joint(shear_damping=1e10)))
    f = [0.1, 10.0]
    np.testing.assert_allclose(magnitude_db(damped.transfer_matrix(f).H[:, 2, 2]),
                               magnitude_db(rigid.transfer_matrix(f).H[:, 2, 2]), atol=1e-4)


# ------------------------------------------------------------------ 5: names

@pytest.mark.slow
@pytest.mark.parametrize("name", ["$\\\\foo$", "_hidden", "a $b$ and \\\\c"])
def test_5_names_reach_plots_safely(tmp_path, capsys, name):
    code, out = run_bode(tmp_path, MODEL.replace('name = "trial"', f'name = "{name}"'))
    assert code == 0, capsys.readouterr().err
    assert (out / "bode.png").stat().st_size > 1000


def test_5_long_and_multiline_names_are_refused(tmp_path, capsys):
    code, _ = run_bode(tmp_path, MODEL.replace('name = "trial"', 'name = "' + "x" * 10 ** 6 + '"'))
    assert code == 2 and "name: at most 200 characters" in one_error_line(capsys.readouterr().err)
    code, _ = run_bode(tmp_path, MODEL.replace('name = "trial"', 'name = "a\\n\\\\input{x}"'))
    assert code == 2 and "name:" in one_error_line(capsys.readouterr().err)


def test_5_report_formats_escape_the_name():
    from hexlin.cli.plateau_report import _latex_comment, _markdown_text
    assert "\n" not in _latex_comment("a\nb")
    assert _markdown_text("a_b*c") == "a\\_b\\*c"


def test_5_plateau_png_with_a_dollar_name(tmp_path, capsys):
    path = tmp_path / "b.toml"
    text = ('name = "$x$"\nbc = "pin-pin"\nlocked = ["y", "rx", "ry", "rz"]\n[payload]\n'
            'mass = 25.0\ninertia = [1.0, 1.0, 1.0]\n[strut]\nL = 0.3\nk = 5.0e3\nc = 7.2\n'
            'eta_t = 0.7\nm_t = 0.6\nI_t = 2.5e-3\neta_b = 0.2\nm_b = 0.4\nI_b = 1.9e-3\n'
            '[[links]]\npin = [0.0, 0.0, 0.0]\ndirection = [-0.7071067811865476, 0.0, '
            '-0.7071067811865476]\n[[links]]\npin = [0.0, 0.0, 0.0]\ndirection = '
            '[0.7071067811865476, 0.0, -0.7071067811865476]\n')
    path.write_text(text)
    assert plateau_main([str(path), "--png", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").exists()


# ------------------------------------------------------------------ 6: file limits

def test_6_deep_nesting_is_one_line(tmp_path, capsys):
    text = MODEL.replace("inertia = [0.7608, 0.7608, 0.48]", "inertia = " + "[" * 3000 + "]" * 3000)
    code, _ = run_bode(tmp_path, text)
    assert code == 2
    one_error_line(capsys.readouterr().err)


def test_6_devices_and_fifos_are_refused_without_reading(tmp_path, capsys):
    assert bode_main(["/dev/zero", "--out", str(tmp_path / "o")]) == 2
    assert "regular file" in one_error_line(capsys.readouterr().err)
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    start = time.perf_counter()
    assert bode_main([str(fifo), "--out", str(tmp_path / "o")]) == 2
    assert time.perf_counter() - start < 10
    assert "regular file" in one_error_line(capsys.readouterr().err)


@pytest.mark.slow
def test_6_huge_invalid_array_is_not_echoed(tmp_path, capsys):
    text = MODEL.replace("inertia = [0.7608, 0.7608, 0.48]",
                         "inertia = [" + ", ".join(["1.0"] * 200000) + "]")
    code, _ = run_bode(tmp_path, text)
    assert code == 2
    assert len(one_error_line(capsys.readouterr().err)) < 300


# ------------------------------------------------------------------ 7: API edges

def test_7_api_edges():
    m = hexlin.preset("hexapod1")
    with pytest.raises(ModelError, match="samples_per_period"):
        hexlin.validate(m, [10.0], "Fx", executor="serial", progress=False, samples_per_period=0)
    with pytest.raises(ModelError, match="links"):
        hexlin.Manipulator(payload=m.payload, links=None)
    with pytest.raises(ModelError, match="locked"):
        hexlin.Manipulator(payload=m.payload, links=m.links, locked="xy")
    model = hexlin.linearize(m)
    with pytest.raises(ModelError, match="complex"):
        model.transfer_matrix(np.array([1.0 + 1.0j]))
    assert np.isnan(magnitude_db(np.nan)) and magnitude_db(0.0) == -400.0
    compliant = hexlin.linearize(_with_joint(table5_joint()))
    f = np.logspace(0, 2, 7)
    modal = compliant.transfer_matrix(f).H
    solve = compliant.transfer_matrix(f, method="solve").H
    assert np.abs(solve - modal).max() <= 1e-9 * np.abs(modal).max()


def test_7_fmax_beyond_double_precision_is_refused(tmp_path, capsys):
    assert bode_main(["hexapod1", "--fmax", "1e308", "--points", "3", "--out",
                      str(tmp_path)]) == 2
    assert "--fmax" in one_error_line(capsys.readouterr().err)


# ------------------------------------------------------------------ 8: run planning

def test_8_low_frequency_validation_is_refused(tmp_path, capsys):
    assert bode_main(["hexapod1", "--fmin", "1e-6", "--points", "3", "--validate", "2",
                      "--out", str(tmp_path / "o")]) == 2
    assert "max_duration" in one_error_line(capsys.readouterr().err)


# ------------------------------------------------------------------ 9: concurrency

@pytest.mark.slow
def test_9_two_runs_on_one_folder_leave_one_consistent_set(tmp_path):
    out = tmp_path / "shared"
    for _ in range(3):
        procs = [subprocess.Popen([sys.executable, "-m", "hexlin.bode", name, "--points", "40",
                                   "--out", str(out)], env=ENV, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True)
                 for name in ("hexapod1", "hexapod3")]
        for p in procs:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err
        doc = json.loads((out / "bode.json").read_text())
        with open(out / "bode.csv") as stream:
            rows = list(csv.reader(stream))
        h11 = [float(r[1]) for r in rows[1:]]
        np.testing.assert_allclose(h11, doc["H_db"][0][0], atol=1e-9)
        assert_clean(out)


# ------------------------------------------------------------------ 10, 11: signals

def _start_validation(tmp_path):
    # 20 frequencies x 6 inputs from 0.5 Hz: about 10 s of work, so the signal lands mid-run
    return subprocess.Popen([sys.executable, "-m", "hexlin.bode", "hexapod3", "--points", "5",
                             "--fmin", "0.5", "--fmax", "5", "--validate", "20", "--out",
                             str(tmp_path / "o")], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _children(pid):
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True,
                         text=True).stdout
    return [int(x) for x in out.split()]


def _wait_for_workers(proc, timeout=60.0):
    start = time.perf_counter()
    while time.perf_counter() - start < timeout:
        kids = _children(proc.pid)
        if len(kids) >= 2:
            return kids
        time.sleep(0.2)
    return _children(proc.pid)


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 130)])
@pytest.mark.slow
def test_10_11_signals_during_validation(tmp_path, sig, status):
    proc = _start_validation(tmp_path)
    kids = _wait_for_workers(proc)
    time.sleep(1.0)
    proc.send_signal(sig)
    if sig == signal.SIGINT:  # Ctrl-C reaches the whole process group
        for kid in kids:
            try:
                os.kill(kid, sig)
            except ProcessLookupError:
                pass
        time.sleep(0.3)
        proc.send_signal(sig)  # a second Ctrl-C during the clean-up
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert "Traceback" not in err and "InvalidStateError" not in err
    time.sleep(0.5)
    alive = [k for k in kids if os.path.exists(f"/proc/{k}") and
             open(f"/proc/{k}/stat").read().split()[2] != "Z"]
    assert not alive, f"workers left behind: {alive}"
    assert (tmp_path / "o" / "bode.json").exists()  # the finished points were written
    assert_clean(tmp_path / "o")


@pytest.mark.slow
def test_11_ctrl_c_in_a_plain_run_is_one_line(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "hexlin.bode", "hexapod2", "--points",
                             "1000000", "--out", str(tmp_path / "o")], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the interrupt")
    assert proc.returncode == 130, err
    assert err.strip() == "hexlin.bode: interrupted"
    assert_clean(tmp_path / "o")


# ------------------------------------------------------------------ 12, 13: streams

@pytest.mark.slow
def test_12_closed_stdout_is_not_an_error(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "hexlin.bode", "hexapod2", "--points", "20",
                             "--out", str(tmp_path / "o")], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert proc.returncode == 0 and "error" not in err, err
    assert (tmp_path / "o" / "bode.json").exists()


@pytest.mark.slow
def test_13_progress_is_plain_lines_when_not_a_terminal(tmp_path):
    result = cli("hexlin.bode", "hexapod1", "--points", "5", "--fmin", "30", "--fmax", "100",
                 "--entries", "11", "--validate", "2", "--out", str(tmp_path / "o"))
    assert result.returncode == 0, result.stderr
    assert "\r" not in result.stderr and "validate:" in result.stderr


# ------------------------------------------------------------------ 14, 15: outputs

@pytest.mark.slow
def test_14_all_entries_draw_the_matrix():
    import matplotlib
    matplotlib.use("Agg")
    from hexlin.plot import plot_transfer_matrix
    H = hexlin.linearize(hexlin.preset("hexapod2")).transfer_matrix(np.logspace(-1, 3, 20))
    fig = plot_transfer_matrix([H], entries=[(i, j) for i in range(1, 7) for j in range(1, 7)])
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 36
    assert axes[0].get_subplotspec().get_geometry()[:2] == (6, 6)
    zero = [ax for ax in axes if any(t.get_text() == "zero (symmetry)" for t in ax.texts)]
    # nonzero: the diagonal and the pairs H15 H24 H42 H51 (the paper's symmetry)
    assert len(zero) == 36 - 10
    assert not any(t.get_text() == "zero (symmetry)" for t in axes[0].texts)


@pytest.mark.slow
def test_15_csv_columns_read_with_pandas(tmp_path):
    pandas = pytest.importorskip("pandas")
    assert bode_main(["--points", "4", "--out", str(tmp_path)]) == 0
    table = pandas.read_csv(tmp_path / "bode.csv")
    assert "pin_slider_H11_db" in table.columns and "pin_pin_H66_phase_deg" in table.columns
    assert not [c for c in table.columns if " " in c]


# ------------------------------------------------------------------ 16, 17: modes, angles

def test_16_repeated_modes_have_a_canonical_basis():
    for name in ("hexapod1", "hexapod2", "hexapod3"):
        modes = hexlin.linearize(hexlin.preset(name)).modes()
        lateral = [j for j in range(6) if modes.energy[2, j] < 0.5 and modes.energy[5, j] < 0.5]
        assert len(lateral) == 4
        for a, b in zip(lateral[::2], lateral[1::2]):
            assert abs(modes.frequencies_hz[a] - modes.frequencies_hz[b]) < 1e-6
            # the first of a pair moves x with ry and not y; the second y with rx, not x
            assert abs(modes.shapes[1, a]) < 1e-9 and abs(modes.shapes[3, a]) < 1e-9
            assert abs(modes.shapes[0, b]) < 1e-9 and abs(modes.shapes[4, b]) < 1e-9
        np.testing.assert_allclose(modes.energy.sum(axis=0), 1.0, rtol=1e-12)
        assert all("%" in modes.describe(j) or "along" in modes.describe(j)
                   or "about" in modes.describe(j) for j in range(6))


@pytest.mark.slow
def test_17_angles_in_degrees_warn_naming_the_field(tmp_path):
    path = tmp_path / "deg.toml"
    path.write_text(MODEL.replace("beta = 1.5707963267948966", "beta = 90").replace(
        "gamma = 0.9553166181245093", "gamma = 54.7"))
    result = cli("hexlin.bode", str(path), "--points", "3", "--out", str(tmp_path / "o"))
    warnings_lines = [line for line in result.stderr.splitlines() if "warning" in line]
    assert any(line.startswith("hexlin.bode: warning: hexapod.beta:") for line in warnings_lines)
    assert "Traceback" not in result.stderr


def test_17_struts_pointing_up_warn():
    m = hexlin.preset("hexapod2")
    flipped = [dataclasses.replace(link, direction=-link.direction) for link in m.links]
    with pytest.warns(ModelWarning, match=r"links\[0\]\.direction: points away from the base"):
        hexlin.Manipulator(payload=m.payload, links=flipped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hexlin.preset("hexapod2")  # the presets raise no warning


# ------------------------------------------------------------------ 18, 19

@pytest.mark.slow
def test_18_exact_zero_entries_are_at_the_noise_floor():
    result = hexlin.validate(hexlin.preset("hexapod1"), [20.0], ["Fx"], executor="serial",
                             progress=False)
    diff = result.difference_db()
    assert np.isnan(diff[0, 2, 0]) or result.H_linear[0, 2, 0] != 0
    assert np.isfinite(diff[0, 0, 0]) and abs(diff[0, 0, 0]) < 0.01
    records = {r["entry"]: r for r in result.records()}
    assert records["H11"]["noise_floor"] is False
    assert all(r["noise_floor"] == (result.H_linear[0, int(e[1]) - 1, 0] == 0)
               for e, r in records.items())


@pytest.mark.slow
def test_19_first_line_names_the_bcs_and_console_scripts(tmp_path, capsys):
    assert bode_main(["hexapod2", "--points", "3", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith("Analysed hexapod2: pin-slider")
    text = (ROOT / "pyproject.toml").read_text()
    assert 'hexlin-plateau = "hexlin.cli.plateau:main"' in text
    assert plateau_main(["--k", "-1"]) == 2
    assert capsys.readouterr().err.startswith("hexlin.plateau: error: ")


def test_19_plateau_latex_carries_the_text_quantities(capsys):
    assert plateau_main(["--format", "latex", "--solve-zero", "I_t"]) == 0
    out = capsys.readouterr().out
    for needle in ("f_n", "\\bar k", "f_\\mathrm{shear}", "\\lim_{f \\to \\infty}",
                   "\\lambda = 0"):
        assert needle in out, needle


def test_19_plateau_png_shows_the_solved_design(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from hexlin.studies.plateau import bipod_parameters, plot_fig3
    values = bipod_parameters(hexlin.preset("bipod"))
    fig = plot_fig3(values, design=dict(values, I_t=0.0152))
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert any("design" in label for label in labels)


# ------------------------------------------------------------------ hostile input

POOL = [0, -1, 1e308, -1e308, 1e-320, "1" + "0" * 400, '"$\\\\x$"', '"a\\nb"',
        '"__import__(\'os\')"', "true", "[]", "[1, 2]", "{a = 1}", '"rigid"', "nan", "inf",
        "[" * 50 + "]" * 50, "[" + ", ".join(["1e308"] * 5000) + "]"]
FIELDS = ["mass", "inertia", "L", "k", "c", "eta_t", "m_t", "I_t", "eta_b", "m_b", "I_b",
          "r_t", "beta", "gamma", "cm_below", "name"]


def _mutate(text: str, field: str, value) -> str:
    lines = []
    for line in text.splitlines():
        key = line.split(" = ")[0]
        lines.append(f"{key} = {value}" if key == field else line)
    return "\n".join(lines) + "\n"


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(FIELDS), st.sampled_from(POOL)), min_size=1,
                max_size=3))
@pytest.mark.slow
def test_hostile_toml_documents(tmp_path_factory, mutations):
    tmp = tmp_path_factory.mktemp("hostile")
    text = MODEL
    for field, value in mutations:
        text = _mutate(text, field, value)
    path = tmp / "m.toml"
    path.write_text(text)
    out = tmp / "out"
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer), contextlib.redirect_stdout(io.StringIO()):
        code = bode_main([str(path), "--points", "4", "--out", str(out)])
    lines = [line for line in buffer.getvalue().splitlines()
             if line.strip() and ": warning: " not in line]
    if code == 0:
        doc = json.loads((out / "bode.json").read_text())
        assert np.all(np.isfinite(np.array(doc["H_db"])))
        assert not lines, buffer.getvalue()
    else:
        assert code == 2
        assert len(lines) == 1 and lines[0].startswith("hexlin.bode: error: "), buffer.getvalue()
        assert len(lines[0]) < 400
        assert not out.exists()
    assert_clean(out)


# ------------------------------------------------------------------ 20, 21: speed paths

def test_20_models_cache_their_decomposition():
    compliant = hexlin.linearize(_with_joint(table5_joint()))
    f = np.logspace(0, 2, 5)
    first = compliant.transfer_matrix(f).H
    working, modal = compliant._working, compliant._modal
    np.testing.assert_array_equal(compliant.transfer_matrix(f).H, first)
    assert compliant._working is working and compliant._modal is modal


def test_21_qz_fallback_agrees_with_the_modal_form():
    base = hexlin.preset("hexapod2")
    links = tuple(dataclasses.replace(base.links[i % 6], joint=table5_joint(shear_damping=2.0))
                  for i in range(24))
    model = hexlin.linearize(dataclasses.replace(base, links=links))
    assert model._modal is not None
    f = np.logspace(-1, 3, 30)
    w = model._working
    s = 2j * np.pi * f
    X = w._pencil_solve(s, np.broadcast_to(w.B.astype(complex), (len(f), *w.B.shape)))
    H = (w.Wq + s[:, None, None] * w.Wv + s[:, None, None] ** 2 * w.Wa) @ X
    modal = model.transfer_matrix(f).H
    assert np.abs(H - modal).max() <= 1e-10 * np.abs(modal).max()
