"""``python -m hexlin.plateau``: formats, the lambda = 0 design, the PNG and bad input."""

import json
import math
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import sympy as sp

from hexlin.errors import ModelError
from hexlin.description.geometry import preset
from hexlin.cli.plateau import main
from hexlin.studies.plateau import bipod_parameters
from hexlin.symbolic import bipod

STRUT_TOML = """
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
"""


def bipod_toml(directions, pins=None, bc="pin-pin", extra=""):
    pins = pins or [[0, 0, 0]] * len(directions)
    links = "".join(f"\n[[links]]\npin = {p}\ndirection = {d}\n{extra}"
                    for p, d in zip(pins, directions))
    return (f'bc = "{bc}"\nlocked = ["y", "rx", "ry", "rz"]\n'
            "[payload]\nmass = 25.0\ninertia = [0.7608, 0.7608, 0.48]\n" + STRUT_TOML + links)


H = math.sqrt(0.5)
GOOD = [[-H, 0, -H], [H, 0, -H]]


GOOD_CASES = [
    ("text", []),
    ("json", ["--format", "json"]),
    ("markdown", ["--format", "markdown"]),
    ("latex", ["--format", "latex"]),
    ("json_zero", ["--format", "json", "--solve-zero", "I_t"]),
    ("json_toml", ["{good}", "--format", "json"]),
    ("json_massless", ["--format", "json", "--m_t", "0", "--m_b", "0", "--I_t", "0",
                       "--I_b", "0"]),
    ("png", ["--png", "{root}/fig3.png", "--format", "json"]),
    ("help", ["--help"]),
]

#: Cases run as real subprocesses (every output format, the figure, --help, and one bad
#: value and one bad option: the exit status and the one stderr line of a real process);
#: the others go through ``main()`` in-process (the same code path) to keep the suite fast.
SUBPROCESS = {"text", "json", "markdown", "latex", "json_zero", "png", "help", "neg_k",
              "option"}

BAD_CASES = [
    ("neg_k", ["--k", "-5"], r"k: must be a finite number > 0, got -5\.0"),
    ("word_k", ["--k", "abc"], r"--k: must be a number, got 'abc'"),
    ("nan_m_t", ["--m_t", "nan"], r"m_t: must be a finite number >= 0"),
    ("eta", ["--eta_t", "1.5"], r"eta_t: must be a number between 0 and 1"),
    ("zero_k", ["--solve-zero", "k"], r"k: lambda does not depend on k"),
    ("zero_m_t", ["--solve-zero", "m_t"], r"m_t: no physical lambda = 0 design"),
    ("zero_bad", ["--solve-zero", "__import__('os')"], r"--solve-zero: unknown parameter"),
    ("option", ["--foo", "1"], r"unrecognized arguments: --foo"),
    ("format", ["--format", "html"], r"invalid choice: 'html'"),
    ("preset", ["hexapod1", "--k", "4e3"], r"--k: only for a bipod model, and 'hexapod1' is "
     r"not one \(links: a bipod has exactly two links, got 6\)"),
    ("missing", ["{root}/nope.toml"], r"model: file .* does not exist"),
    ("three", ["{three}", "--solve-zero", "I_t"],
     r"--solve-zero: only for a bipod model.*links: a bipod has exactly two links, got 3"),
    ("oblique", ["{oblique}", "--alpha", "0.1"], r"perpendicular struts, got 60 deg"),
    ("slider", ["{slider}", "--png", "{root}/never2.png"],
     r"links\[0\]\.bc: .*pin-pin links, got 'pin-slider'"),
    ("offset", ["{offset}", "--m_p", "3"], r"links\[1\]\.pin: a bipod's pins must coincide"),
    ("mixed", ["{mixed}", "--k", "1e3"], r"links\[1\]\.m_t: a bipod needs the same strut"),
    ("bad_png_param", ["--k", "-1", "--png", "{root}/never.png"], r"k: must be"),
    ("bad_png_path", ["--png", "{root}/a_file/x.png"], r"cannot write"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("plateau")
    texts = {
        "good": bipod_toml(GOOD),
        "three": bipod_toml(GOOD + [[0, 0, -1]]),
        "oblique": bipod_toml([[-0.5, 0, -math.sqrt(0.75)], [0.5, 0, -math.sqrt(0.75)]]),
        "slider": bipod_toml(GOOD, bc="pin-slider"),
        "offset": bipod_toml(GOOD, pins=[[0, 0, 0], [0.01, 0, 0]]),
        # only the second link overrides m_t
        "mixed": bipod_toml(GOOD[:1]) + f"\n[[links]]\npin = [0, 0, 0]\ndirection = "
                 f"{GOOD[1]}\nm_t = 0.5\n",
    }
    out = {"root": root}
    for name, text in texts.items():
        path = root / f"{name}.toml"
        path.write_text(text)
        out[name] = str(path)
    (root / "a_file").write_text("not a directory\n")
    return out


@pytest.fixture(scope="module")
def runs(files):
    """Run every case as ``python -m hexlin.plateau`` in parallel (keeps the suite fast)."""
    # run the working tree's hexlin, not an installed copy, from a scratch directory
    repo = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [repo, *filter(None, [os.environ.get("PYTHONPATH")])]), "MPLBACKEND": "Agg"}
    procs = {}
    for name, args, *_ in GOOD_CASES + BAD_CASES:
        if name not in SUBPROCESS:
            continue
        argv = [a.format(**files) for a in args]
        procs[name] = subprocess.Popen([sys.executable, "-m", "hexlin.plateau", *argv],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                       text=True, cwd=files["root"], env=env)
    results = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        results[name] = (proc.returncode, out, err)
    return results


def run_case(runs, files, capsys, name):
    """(exit status, stdout, stderr) of a case, from its subprocess or from main()."""
    if name in runs:
        return runs[name]
    args = dict((case[0], case[1]) for case in GOOD_CASES + BAD_CASES)[name]
    capsys.readouterr()
    try:
        code = main([a.format(**files) for a in args])
    except SystemExit as stop:        # argparse
        code = stop.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def ok(runs, name):
    code, out, err = runs[name]
    assert code == 0, err
    assert err == ""
    return out


@pytest.mark.slow
def test_json_loads_with_required_keys(runs):
    data = json.loads(ok(runs, "json"))
    for key in ("m_dyn", "I_s", "lambda", "plateau_db"):
        assert key in data
    assert round(data["lambda"], 6) == 5.436e-3
    assert round(data["plateau_db"], 1) == -45.3
    assert data["m_dyn"] == pytest.approx(26.1)
    assert data["I_s"] == pytest.approx(0.0323)
    assert data["shear_dominance_hz"] == pytest.approx(
        bipod.shear_dominance_frequency(bipod_parameters(preset("bipod"))), rel=1e-12)
    assert data["parameters"]["m_p"] == 25.0
    # the expression strings are SymPy's own printing of the closed forms
    assert data["tf"]["axial"]["expr"] == sp.sstr(bipod.derive().tf_axial)
    assert data["tf"]["shear"]["latex"] == sp.latex(bipod.derive().tf_shear)


@pytest.mark.slow
def test_toml_bipod_equals_preset(runs, files, capsys):
    code, out, err = run_case(runs, files, capsys, "json_toml")
    assert code == 0 and err == ""
    assert json.loads(out)["lambda"] == json.loads(ok(runs, "json"))["lambda"]


@pytest.mark.slow
def test_json_lambda_zero_design(runs):
    design = json.loads(ok(runs, "json_zero"))["lambda_zero"]
    assert design["parameter"] == "I_t"
    assert design["value"] == pytest.approx(0.0152, rel=1e-12)
    assert abs(design["lambda"]) < 1e-12


@pytest.mark.slow
def test_massless_override_has_no_plateau(runs, files, capsys):
    code, out, err = run_case(runs, files, capsys, "json_massless")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["lambda"] == 0.0
    assert data["plateau_db"] == -400.0  # the one exact-zero value (conventions.ZERO_DB)
    assert data["shear_dominance_hz"] is None


@pytest.mark.slow
def test_text_report(runs):
    out = ok(runs, "text")
    assert re.search(r"lambda\s+= 5\.4359e-03", out)
    assert re.search(r"plateau = -45\.29\s+dB", out)
    assert "TF_axial" in out and "TF_shear" in out
    assert "shear dominance above 31.1188 Hz" in out


@pytest.mark.slow
def test_markdown_tables_are_well_formed(runs):
    out = ok(runs, "markdown")
    tables, current = [], []
    for line in out.splitlines():
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    assert len(tables) == 2
    for table in tables:
        widths = {line.count("|") for line in table}
        assert len(widths) == 1                       # same number of cells on every row
        assert set(table[1].replace("|", "")) == {"-"}
    assert "| `lambda` |" not in out and "| $\\lambda$ | 5.4359e-03 | - |" in out
    assert f"$$\\mathrm{{TF}}_\\mathrm{{axial}}(s) = {sp.latex(bipod.derive().tf_axial)} =" in out


@pytest.mark.slow
def test_latex_matches_sympy_printer(runs):
    out = ok(runs, "latex")
    r = bipod.derive()
    body = out[out.index("\\begin{align*}"):]
    assert body.rstrip().endswith("\\end{align*}")
    assert body.count("{") == body.count("}")
    for expr in (r.tf_axial, r.tf_shear, r.tf_total, r.lam, r.m_dyn, r.I_s):
        assert sp.latex(expr) in body
    value = re.search(r"\\lambda &= .* = ([0-9.e+-]+) \\\\", body).group(1)
    assert float(value) == pytest.approx(5.43595e-3, rel=1e-6)
    try:   # a true round trip when SymPy's LaTeX parser is usable here
        from sympy.parsing.latex import parse_latex
        parsed = parse_latex(sp.latex(r.tf_shear))
    except Exception:
        return
    p = bipod.symbols()
    names = {str(x): x for x in (p.lam, p.m_dyn, p.c, p.k, p.s)}
    parsed = parsed.subs({x: names.get(str(x), x) for x in parsed.free_symbols})
    assert sp.simplify(parsed - r.tf_shear) == 0


@pytest.mark.slow
def test_png_written(runs, files):
    ok(runs, "png")
    data = (files["root"] / "fig3.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in files["root"].iterdir() if p.name.startswith(".fig3")]


@pytest.mark.slow
def test_help_explains_every_option(runs):
    out = ok(runs, "help")
    for option in ("--format", "--solve-zero", "--png", "--alpha", "--output", "MODEL",
                   *(f"--{name} VALUE" for name in bipod.PARAMETERS)):
        assert option.lower() in out.lower()
    assert "shear" in out and "exit status 2" in out


@pytest.mark.parametrize("name, pattern", [(case[0], case[2]) for case in BAD_CASES])
@pytest.mark.slow
def test_bad_input_gives_one_line_and_exit_2(runs, files, capsys, name, pattern):
    code, out, err = run_case(runs, files, capsys, name)
    assert code == 2
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert re.search(pattern, lines[0]), lines[0]
    # nothing half-written
    assert not (files["root"] / "never.png").exists()
    assert not [p for p in files["root"].iterdir() if p.name.startswith(".x.png")]


def test_main_in_process_output_file(tmp_path, capsys):
    target = tmp_path / "report.json"
    assert main(["--format", "json", "--output", str(target), "--alpha", "0.3"]) == 0
    assert capsys.readouterr().out == ""
    assert json.loads(target.read_text())["alpha"] == 0.3
    assert main(["--alpha", "inf"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_bipod_parameters_rejects_non_bipods():
    with pytest.raises(ModelError, match="exactly two links"):
        bipod_parameters(preset("hexapod2"))
    assert bipod_parameters(preset("bipod"))["m_p"] == 25.0


def test_module_docstring_states_the_syntax():
    import hexlin.cli.plateau as plateau
    assert "--k 4e3" in textwrap.dedent(plateau.__doc__)


@pytest.mark.slow
def test_compliant_joints_are_rejected(tmp_path):
    import subprocess
    import sys

    model = tmp_path / "b.toml"
    model.write_text(
        "[payload]\nmass = 25.0\ninertia = [1, 1, 1]\n"
        "[strut]\nL = 0.3\nk = 5.0e3\nc = 7.2\neta_t = 0.7\nm_t = 0.6\nI_t = 2.5e-3\n"
        "eta_b = 0.2\nm_b = 0.4\nI_b = 1.9e-3\n"
        "[joint]\nkind = \"spherical\"\nbending = 1.0\n"
        "[[links]]\npin = [0, 0, 0]\ndirection = [-1, 0, -1]\nbc = \"pin-pin\"\n"
        "[[links]]\npin = [0, 0, 0]\ndirection = [1, 0, -1]\nbc = \"pin-pin\"\n")
    result = subprocess.run([sys.executable, "-m", "hexlin.plateau", str(model)],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "joint" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_png_is_not_written_when_the_report_cannot_be(tmp_path):
    from hexlin.cli.plateau import main

    png = tmp_path / "fig3.png"
    (tmp_path / "blocked").mkdir()  # the report path is a folder: it cannot be written
    assert main(["--png", str(png), "--output", str(tmp_path / "blocked")]) == 2
    assert not png.exists()
