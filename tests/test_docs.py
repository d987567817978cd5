"""The documentation site builds without a warning and covers the whole public API.

The build (``sphinx-build -W -b html docs <tmp>``, nitpicky: every cross-reference must
resolve) needs the ``docs`` extra (Sphinx, numpydoc, myst-nb, pulled in by the ``test``
extra); it is skipped only when Sphinx is not installed, so a half-installed extra fails.
It fetches nothing. The site executes the thirteen notebooks (cached); here one of them is
executed (``HEXLIN_DOCS_EXECUTE``), which shows that an executed page carries its figures,
and the others are rendered as stored: executing all thirteen takes minutes (13 min on the
loaded two-core machine) and ``test_notebooks.py`` executes them anyway.
"""

import importlib.util
import os
import pathlib
import pkgutil
import re
import subprocess
import sys

import pytest

import hexlin

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BUILD_TIMEOUT_S = 900
#: The notebook the test build executes: quick, and it draws figures.
EXECUTED = "01_bipod_plateau"


def _api_text() -> str:
    return "\n".join(p.read_text() for p in sorted((DOCS / "api").glob("*.rst")))


@pytest.mark.slow
def test_docs_build_without_warnings(tmp_path):
    if importlib.util.find_spec("sphinx") is None:
        pytest.skip("sphinx is not installed (pip install '.[docs]')")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
        MPLBACKEND="Agg", HEXLIN_DOCS_EXECUTE=EXECUTED)
    result = subprocess.run(
        # -j auto: the pages are read and written on every core (the build is the only
        # thing running while this test waits for it); measured 653 s -> 460 s on the
        # loaded two-core machine, the same -W result
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-j", "auto",
         "-b", "html",
         "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-6000:]
    html = tmp_path / "html"
    guide = sorted(f"guide/{p.stem}" for p in (DOCS / "guide").glob("*.md"))
    for page in ("index", "conventions", "file_formats", "paper_notes", "api/index",
                 "examples/01_bipod_plateau", "examples/06_planar_joint", *guide):
        assert (html / f"{page}.html").is_file(), page
    index = (html / "index.html").read_text()
    assert all(f'href="{page}.html"' in index for page in guide), "a guide page not linked"
    engines = (html / "api" / "engines.html").read_text()
    assert 'id="hexlin.engines.linearize"' in engines
    assert 'id="hexlin.engines.model.LinearModel.transfer_matrix"' in engines
    notebook = (html / "examples" / "05_three_hexapods.html").read_text()
    assert "Table 4" in notebook and "cell_input" in notebook
    assert "cell_output" not in notebook     # not executed in this build: as stored
    executed = (html / "examples" / f"{EXECUTED}.html").read_text()
    figures = re.findall(r'<img[^>]+src="(\.\./_images/[0-9a-f]+\.png)"', executed)
    assert figures and "cell_output" in executed, "the executed notebook shows no figure"
    for src in figures:
        assert (html / "examples" / src).resolve().stat().st_size > 1000, src


def test_every_public_module_has_an_api_page():
    text = _api_text()
    documented = set(re.findall(r"^\.\. automodule:: (\S+)", text, flags=re.M))
    missing = []
    for info in pkgutil.walk_packages(hexlin.__path__, "hexlin."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        if info.name in ("hexlin.bode", "hexlin.plateau"):  # python -m runners of hexlin.cli
            continue
        if info.name not in documented:
            missing.append(info.name)
    assert not missing, "modules without an automodule directive in docs/api: " + ", ".join(
        missing)


def test_api_index_lists_hexlin_all():
    text = (DOCS / "api" / "index.rst").read_text()
    listed = {line.strip().lstrip("~").rsplit(".", 1)[-1]
              for line in text.splitlines() if line.strip().startswith("~hexlin.")}
    assert set(hexlin.__all__) <= listed, sorted(set(hexlin.__all__) - listed)


#: A repository path named in text: ``docs/paper_notes.rst``, ``tests/test_bipod.py``.
_CITED = re.compile(r"(?<![\w./-])((?:docs|tests|notebooks|hexlin|benchmarks|paper)/"
                    r"[\w./-]*\.(?:rst|md|py|ipynb|toml|txt|png|json|npz|csv))")


def _cited_paths():
    sources = [ROOT / "README.md", *sorted((ROOT / "hexlin").rglob("*.py")),
               *sorted((ROOT / "notebooks").glob("*.ipynb")), *sorted(DOCS.glob("*.rst")),
               *sorted((DOCS / "guide").glob("*.md")),
               *sorted(DOCS.glob("*.py")), *sorted((ROOT / "tests").glob("*.py")),
               *sorted((ROOT / "benchmarks").glob("*.py"))]
    for source in sources:
        for match in _CITED.finditer(source.read_text()):
            yield source.relative_to(ROOT), match.group(1).rstrip(".")


def test_cited_files_exist():
    """No module, notebook or page cites a file that is not in the repository."""
    cited = list(_cited_paths())
    assert any(path == "docs/paper_notes.rst" for _, path in cited)
    missing = sorted({f"{source}: {path}" for source, path in cited
                      if not (ROOT / path).exists() and "<" not in path})
    assert not missing, "cited but not in the repository:\n" + "\n".join(missing)
