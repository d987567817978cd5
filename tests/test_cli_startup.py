"""Issue 25, item 2: command lines that answer at once.

``--help``, ``--version``, ``--list-examples`` and argument errors of every
``python -m hexlin.X`` are answered before SciPy, SymPy or Matplotlib is imported, and
but for ``hexlin.campbell`` before NumPy (``-X importtime`` of the real entry point);
``hexlin.budget`` and ``hexlin.design``
are lazy packages whose public names still resolve; ``--no-plot`` writes no figure; and
a cold derivation cache is announced in one line, on a terminal only.
"""

import io
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hexlin.symbolic import cache

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = ("bode", "plateau", "budget", "design", "correlate", "campbell")
HEAVY = ("scipy", "sympy", "matplotlib")
ANSWERS = (["--help"], ["--version"], ["--list-examples"], ["--no-such-option"])


def imported_modules(argv, cwd):
    """(exit status, top-level names of the modules imported) by ``python -X importtime``."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    result = subprocess.run([sys.executable, "-X", "importtime", *argv], capture_output=True,
                            text=True, timeout=120, cwd=cwd, env=env)
    names = {line.rsplit("|", 1)[-1].strip().split(".")[0]
             for line in result.stderr.splitlines() if line.startswith("import time:")}
    return result.returncode, names


#: The programs whose quick answers load no NumPy either (``hexlin.campbell`` is a
#: callable module: its package, imported before its ``__main__``, is the analysis).
LIGHT = PROGRAMS[:-1]


@pytest.mark.slow
@pytest.mark.parametrize("argv", ANSWERS, ids=lambda a: a[0])
@pytest.mark.parametrize("name", PROGRAMS)
def test_quick_answers_import_no_scipy_sympy_matplotlib(name, argv, tmp_path):
    code, names = imported_modules(["-m", f"hexlin.{name}", *argv], tmp_path)
    assert code == (2 if argv == ["--no-such-option"] else 0)
    assert "hexlin" in names  # the parse really ran through hexlin's parser
    heavy = set(HEAVY) | ({"numpy"} if name in LIGHT else set())
    assert not names & heavy, f"hexlin.{name} {argv[0]} imported {names & heavy}"


def test_a_number_option_error_imports_no_numpy(tmp_path):
    """A bad value of a numeric option is refused by its argparse type before NumPy."""
    code, names = imported_modules(["-m", "hexlin.bode", "--fmin", "1_0"], tmp_path)
    assert code == 2 and "hexlin" in names and "numpy" not in names


def test_the_check_sees_a_heavy_import(tmp_path):
    """The check above must catch what it exists for."""
    _, names = imported_modules(["-c", "import scipy.linalg"], tmp_path)
    assert "scipy" in names


@pytest.mark.parametrize("package", ["budget", "design", "correlate"])
def test_analysis_packages_are_lazy_and_their_names_resolve(package, tmp_path):
    code = (f"import sys, hexlin.{package} as p; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules)); "
            "missing = [n for n in p.__all__ if getattr(p, n, None) is None]; "
            "print(','.join(missing))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=tmp_path, env=env).stdout.split("\n")
    assert out[0] == "", f"import hexlin.{package} loaded {out[0]}"
    assert out[1] == "", f"hexlin.{package} does not resolve {out[1]}"


def test_lazy_packages_keep_their_submodules_and_names():
    import hexlin.budget
    import hexlin.design
    from hexlin.budget import DEFAULT_BAND_HZ, budget, example_path
    from hexlin.budget.core import BC_CHOICES, DEFAULT_POINTS
    from hexlin.design import evaluate

    assert hexlin.budget.spectra.__name__ == "hexlin.budget.spectra"
    assert hexlin.design.metrics.__name__ == "hexlin.design.metrics"
    assert budget.__module__ == "hexlin.budget.core" and evaluate.__module__ == "hexlin.design.core"
    assert (DEFAULT_BAND_HZ, DEFAULT_POINTS, "both" in BC_CHOICES) == ((1.0, 1000.0), 2000, True)
    assert example_path("wheel_sources.toml").is_file()
    with pytest.raises(AttributeError, match="no_such_name"):
        hexlin.budget.no_such_name


def test_bipod_names_are_the_closed_forms_names():
    from hexlin.symbolic import bipod, bipod_names

    assert bipod.PARAMETERS == bipod_names.PARAMETERS
    assert bipod.DESIGN_PARAMETERS == bipod_names.DESIGN_PARAMETERS
    assert {k: bipod.unit(k) for k in bipod.PARAMETERS} == bipod_names.UNITS


def test_bode_no_plot_writes_no_figure(tmp_path, capsys):
    from hexlin.cli.bode import main

    out = tmp_path / "out"
    assert main(["hexapod2", "--points", "20", "--no-plot", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["bode.csv", "bode.json"]
    assert "bode.png" not in capsys.readouterr().out
    assert main(["hexapod2", "--no-plot", "--geometry", "--out", str(out)]) == 2
    assert capsys.readouterr().err.startswith("hexlin.bode: error: --geometry: ")


def test_budget_no_plot_writes_no_figure(tmp_path, capsys):
    from hexlin.cli.budget import main

    out = tmp_path / "out"
    assert main(["hexapod2", "--sources", "example:wheel_sources.toml", "--points", "50",
                 "--no-plot", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert "budget.json" in names and not [n for n in names if n.endswith(".png")], names
    assert ".png" not in capsys.readouterr().out


@pytest.mark.slow
def test_budget_no_plot_loads_neither_matplotlib_nor_python_control(tmp_path):
    """The budget's line evaluation needs the state-space matrices, not a
    ``control.StateSpace`` (python-control imports Matplotlib and scipy.signal)."""
    code, names = imported_modules(["-m", "hexlin.budget", "hexapod2", "--sources",
                                    "example:wheel_sources.toml", "--points", "50",
                                    "--no-plot", "--out", str(tmp_path / "out")], tmp_path)
    assert code == 0 and "hexlin" in names
    assert not names & {"control", "matplotlib"}, names & {"control", "matplotlib"}


def test_state_space_matrices_are_those_of_state_space():
    import numpy as np

    import hexlin

    model = hexlin.linearize(hexlin.preset("hexapod2"))
    for plant in ({}, {"inputs": "base_motion", "outputs": "payload_motion"}, {"links": True}):
        ss = model.state_space(**plant)
        for a, b in zip((ss.A, ss.B, ss.C, ss.D), model.state_space_matrices(**plant)):
            assert np.array_equal(np.asarray(a), b)


def test_design_no_plot_writes_no_figure(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    from hexlin.cli.design import main

    study = tmp_path / "study.toml"
    study.write_text('model = "hexapod2"\n[parameters]\n"hexapod.gamma" = [0.9, 1.9]\n'
                     '[search]\nmethod = "sobol"\nbudget = 16\nseed = 0\nchunk_size = 16\n'
                     '[[objectives]]\nmetric = "isotropy"\n')
    out = tmp_path / "out"
    assert main([str(study), "--no-plot", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert "results.parquet" in names and not [n for n in names if n.endswith(".png")], names


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("stream, shown", [(_Terminal(), True), (io.StringIO(), False)],
                         ids=["terminal", "pipe"])
def test_a_cold_cache_is_announced_once_on_a_terminal_only(stream, shown, tmp_path,
                                                           monkeypatch):
    from hexlin.progress import derivation_notice

    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(cache, "_ANNOUNCED", [])
    with derivation_notice("hexlin.bode", stream):
        assert cache.cached_json("notice_test", lambda: 1) == 1   # a miss: derived
        assert cache.cached_json("notice_test", lambda: 2) == 1   # a hit
        assert cache.cached_json("notice_test_2", lambda: 3) == 3  # once per process
    text = stream.getvalue()
    if shown:
        assert text == ("hexlin.bode: deriving the equations of motion once (up to a minute); "
                        "later runs start at once\n")
    else:
        assert text == ""
    log = logging.getLogger("hexlin.derivation")
    assert not log.handlers and log.level == logging.NOTSET  # the block leaves nothing behind


def test_a_warm_cache_is_not_announced(tmp_path, monkeypatch):
    from hexlin.progress import derivation_notice

    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(tmp_path / "cache"))
    cache.cached_json("warm_test", lambda: 1)
    monkeypatch.setattr(cache, "_ANNOUNCED", [])
    stream = _Terminal()
    with derivation_notice("hexlin.bode", stream):
        assert cache.cached_json("warm_test", lambda: 2) == 1
    assert stream.getvalue() == ""
