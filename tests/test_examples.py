"""Every example of the README and of the guide pages (docs/guide/*.md) runs.

Each page's ```python blocks and shell command lines (``python -m hexlin.X ...``,
``hexlin-X ...``, ``python -c "..."``) run in the order they are written, in one temporary
folder and one Python namespace per page, so a later block may use what an earlier one
made (a variable, a file such as ``hexlin-output/panel/panel.toml``). The command lines run
in this process through the command line's ``main`` with a coarse grid, ``--no-plot`` and
few uncertainty samples appended (a later option wins), so they check the commands as
written, not their figures or their resolution.
Usage synopses (a line with ``[``) and the set-up lines (``pip install``, ``python -m
pytest``, ``python -m sphinx``: CI runs those) are not examples. Files a page names as the
user's own data (measured FRFs, a Nastran OP4 file) are made here first, see ``_USER_FILES``.
"""

import importlib
import pathlib
import re
import shlex
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "guide"
PAGES = [ROOT / "README.md", *sorted(GUIDE.glob("*.md"))]

#: Options appended to each command line: a coarse grid, no figures.
_FAST = {"bode": ["--points", "40", "--no-plot"], "budget": ["--points", "200", "--no-plot"],
         "campbell": ["--points", "40", "--no-plot"], "correlate": ["--no-plot"],
         "design": ["--no-plot"], "plateau": []}

_BLOCK = re.compile(r"^```([a-z]*)\n(.*?)^```", re.S | re.M)
_SHELL = ("python -m hexlin.", "hexlin-", "python -c ")
_NOT_EXAMPLES = ("pip install", "python -m pytest", "python -m sphinx")


def page_blocks(path):
    """``(language, text)`` of every fenced code block of a page, in order."""
    return _BLOCK.findall(path.read_text())


def shell_commands(text):
    """The runnable command lines of a shell block, continuation lines joined."""
    lines = [line.strip() for line in text.replace("\\\n", " ").splitlines()]
    return [line for line in lines if line.startswith(_SHELL) and "[" not in line
            and not line.startswith(_NOT_EXAMPLES)]


def _measured_tests(folder):
    """A dynamometer test (.npz) and a shaker test (UFF 58) of a built Hexapod 2: the
    README's correlation example reads them as the user's measurements."""
    import numpy as np

    from hexlin.design.batch import build, design_base
    from hexlin.engines import linearize
    from hexlin.results import FrequencyResponse

    model = linearize(build(design_base("hexapod2"), {"link1.k": 5250.0}))
    f = np.geomspace(0.5, 30, 60)
    for name, outputs in (("dynamometer.npz", "base_wrench"), ("shaker.uff", "payload_motion")):
        fr = model.transfer_matrix(f, inputs="payload_wrench", outputs=outputs)
        FrequencyResponse(f, fr.H, label=name, inputs=fr.inputs,
                          outputs=fr.outputs).save(folder / name)


def _wheel_model(folder):
    """Hexapod 2 carrying the guide's reaction wheel (docs/guide/rotors.md writes the same)."""
    import hexlin
    from hexlin.description.toml import model_toml

    rotor = '[[rotors]]\nname = "RW1"\npolar_inertia = 0.05\naxis = [0.0, 0.0, 1.0]\n'
    (folder / "wheel.toml").write_text(model_toml(hexlin.preset("hexapod2")) + "\n" + rotor)


def _op4(folder):
    shutil.copy(ROOT / "tests" / "data" / "panel_dense.op4", folder / "panel.op4")


#: Pages that are prose and tables only.
_NO_EXAMPLES = {"development.md"}

_USER_FILES = {"README.md": (_measured_tests, _wheel_model), "structure.md": (_op4,)}


def run_command(command, namespace):
    """One command line, in this process."""
    words = shlex.split(command)
    if words[:2] == ["python", "-c"]:
        exec(compile(words[2], command, "exec"), namespace)
        return
    if words[0].startswith("hexlin-"):
        program, argv = words[0].removeprefix("hexlin-"), words[1:]
    else:
        assert words[:2] == ["python", "-m"], command
        program, argv = words[2].removeprefix("hexlin."), words[3:]
    main = importlib.import_module(f"hexlin.cli.{program}").main
    fast = _FAST[program] + (["--samples", "4"] if "--samples" in argv else [])
    status = main(argv + fast)
    assert status == 0, f"{command}: exit status {status}"


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_example_runs(page, tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    for make in _USER_FILES.get(page.name, ()):
        make(tmp_path)
    namespace = {"__name__": "__example__"}
    ran = 0
    for language, text in page_blocks(page):
        if language == "python":
            exec(compile(text, f"{page.name} (a python block)", "exec"), namespace)
            ran += 1
        elif language in ("bash", "sh", ""):
            for command in shell_commands(text):
                run_command(command, namespace)
                ran += 1
        plt.close("all")
    assert ran or page.name in _NO_EXAMPLES, f"{page.name}: no example ran"


def test_pages_have_examples_and_the_parser_finds_them():
    """The block parser sees every page's examples (a renamed fence would skip them)."""
    for page in PAGES:
        if page.name in _NO_EXAMPLES:
            continue
        blocks = page_blocks(page)
        runnable = [b for b in blocks if b[0] == "python" or shell_commands(b[1])]
        assert runnable, page.name
    readme = [c for lang, text in page_blocks(ROOT / "README.md") for c in shell_commands(text)]
    assert "python -m hexlin.bode hexapod2 --bc both --entries 11,33,15" in readme
    assert not any(c.startswith("pip") for c in readme)
