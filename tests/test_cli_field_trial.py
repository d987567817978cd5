"""Issue 26 (second field trial): the command lines' shared habits and what the README's
commands tripped over. Each item has a test here (the item's number is in the name)."""

import pathlib
import shutil

import pytest

import hexlin
from hexlin.cli.bode import main as bode_main
from hexlin.errors import ModelError

ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


def _structure_without_outputs(folder):
    """A matrices structure file (the test panel's M and K) with no [structure.outputs]."""
    shutil.copy(DATA / "panel.npz", folder / "panel.npz")
    path = folder / "panel.toml"
    path.write_text('[structure]\nkind = "matrices"\nname = "bare panel"\nfile = "panel.npz"\n'
                    "modal_damping = 0.02\ninterface = [0, 1, 2, 3, 4, 5]\n")
    return path


@pytest.mark.parametrize("outputs", ["structure_acceleration", "structure_motion"])
def test_28_structure_signals_without_outputs_table_api(tmp_path, outputs):
    from hexlin.structure import couple, load_structure

    system = couple(hexlin.linearize(hexlin.preset("hexapod2")),
                    load_structure(_structure_without_outputs(tmp_path)))
    with pytest.raises(ModelError, match=r"\[structure\.outputs\]") as info:
        system.transfer_matrix([1.0, 10.0], outputs=outputs)
    assert outputs in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ModelError, match=r"\[structure\.outputs\]"):
        system.state_space(outputs=outputs)
    with pytest.raises(ModelError, match=r"\[structure\.outputs\]"):
        system.transfer_matrix([1.0], inputs="structure_force", outputs="base_wrench")
    assert system.transfer_matrix([1.0], outputs="base_wrench").H.shape == (1, 6, 6)


def test_28_structure_acceleration_without_outputs_table_cli(tmp_path, capsys):
    base = _structure_without_outputs(tmp_path)
    out = tmp_path / "out"
    status = bode_main(["hexapod2", "--base", str(base), "--outputs",
                        "structure_acceleration", "--points", "20", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "[structure.outputs]" in err, err
    assert err.startswith("hexlin.bode: error: outputs: structure_acceleration")
    assert not out.exists()


# --------------------------------------------------------------- 10: one parser habit

PROGRAMS = {"bode": "hexlin.cli.bode", "plateau": "hexlin.cli.plateau",
            "budget": "hexlin.cli.budget", "design": "hexlin.cli.design"}


def _main(name):
    import importlib

    return importlib.import_module(PROGRAMS[name]).main


@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_10_version_is_printed_before_required_arguments(name, capsys):
    assert _main(name)(["--version"]) == 0
    captured = capsys.readouterr()
    assert captured.out == f"hexlin {hexlin.__version__}\n"
    assert captured.err == ""


def test_10_version_from_the_entry_points():
    import subprocess
    import sys

    for name in ("budget", "design", "plateau"):
        result = subprocess.run([sys.executable, "-m", f"hexlin.{name}", "--version"],
                                capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert (result.returncode, result.stdout, result.stderr) == (
            0, f"hexlin {hexlin.__version__}\n", ""), name


@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_10_help_has_no_rst_markup(name, capsys):
    assert _main(name)(["--help"]) == 0
    text = capsys.readouterr().out
    assert "--version" in text and "--list-examples" in text
    assert "``" not in text
    assert not any(f":{role}:`" in text for role in ("func", "class", "meth", "mod", "data"))


def test_10_plain_help_keeps_the_words():
    from hexlin.cli.common import plain_help

    assert (plain_help("writes ``bode.csv``; see :func:`~hexlin.cli.bode.run` and "
                       ":class:`hexlin.ModelError`")
            == "writes bode.csv; see hexlin.cli.bode.run and hexlin.ModelError")


def test_10_bode_guide_usage_lists_every_option():
    """The usage synopsis of the bode guide page (the README's reference moved there)."""
    from hexlin.cli.bode import build_parser

    page = (ROOT / "docs" / "guide" / "bode.md").read_text()
    usage = page.split("# `python -m hexlin.bode`", 1)[1].split("```", 2)[1]
    assert usage.lstrip().startswith("python -m hexlin.bode [MODEL]"), usage[:80]
    for action in build_parser()._actions:
        long = [o for o in action.option_strings if o.startswith("--")]
        if long and long[0] not in ("--help", "--version", "--list-examples"):
            assert long[0] in usage, long[0]


# ---------------------------------------------------------- 11: shipped example files

def test_11_list_examples(capsys):
    from hexlin.budget import example_names

    names = example_names()
    assert "wheel_sources.toml" in names and "all_sources.toml" in names
    for name in sorted(PROGRAMS):
        assert _main(name)(["--list-examples"]) == 0
        assert capsys.readouterr().out.split() == [f"example:{n}" for n in names]


@pytest.mark.slow
def test_11_example_files_on_the_command_line(tmp_path, capsys):
    from hexlin.cli.budget import main as budget_main

    out = tmp_path / "budget"
    assert budget_main(["hexapod2", "--sources", "example:wheel_sources.toml", "--requirement",
                        "example:wheel_requirement.toml", "--points", "50", "--no-plot",
                        "--out", str(out)]) == 0, capsys.readouterr().err  # figures: elsewhere
    assert (out / "budget.json").exists()


@pytest.mark.parametrize("name,args,option", [
    ("budget", ["hexapod2", "--sources", "example:wheel.toml"], "--sources"),
    ("budget", ["hexapod2", "--sources", "example:all_sources.toml", "--requirement",
                "example:nope"], "--requirement"),
    ("budget", ["hexapod2", "--sources", "example:all_sources.toml", "--base",
                "example:nope"], "--base"),
    ("bode", ["hexapod2", "--base", "example:panel"], "--base"),
    ("bode", ["example:hexapod2.toml"], "model"),
    ("plateau", ["example:bipod.toml"], "model"),
    ("design", ["example:study.toml"], "study"),
])
def test_11_unknown_example_is_one_line(tmp_path, capsys, name, args, option):
    from hexlin.budget import example_names

    assert _main(name)([*args, "--out" if name != "plateau" else "-o",
                        str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"argument {option}: unknown example" in err, err
    assert all(f"example:{n}" in err for n in example_names())
    assert not (tmp_path / "out").exists()


def test_11_api_example_path_names_the_valid_files():
    from hexlin.budget import example_path

    with pytest.raises(ModelError, match="wheel_sources.toml"):
        example_path("wheel.toml")


# ------------------------------------------- README and guide commands (11, 12)

def _readme_commands():
    """The runnable command lines of the README and the guide pages (docs/guide/*.md;
    code blocks; usage synopses with [...] left out), continuation lines joined."""
    import re

    lines = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs" / "guide").glob("*.md"))]:
        for block in re.findall(r"```[a-z]*\n(.*?)```", page.read_text(), re.S):
            lines += block.replace("\\\n", " ").splitlines()
    return [line.strip() for line in lines
            if line.strip().startswith("python ") and "[" not in line]


def _ignored(path: str) -> bool:
    """Whether a relative folder is ignored by a directory pattern of .gitignore."""
    import fnmatch

    patterns = [p.strip().rstrip("/") for p in (ROOT / ".gitignore").read_text().splitlines()
                if p.strip().endswith("/") and not p.startswith("#")]
    parts = pathlib.PurePosixPath(path).parts
    return any(fnmatch.fnmatch(part, p) for part in parts for p in patterns)


def test_11_readme_commands_name_example_files_not_checkout_paths():
    commands = _readme_commands()
    assert any("example:all_sources.toml" in c for c in commands)
    assert [c for c in commands if "hexlin/budget/data" in c] == []


def test_12_readme_commands_write_only_ignored_folders():
    import re
    import shlex

    from hexlin.cli.bode import build_parser as bode
    from hexlin.cli.budget import build_parser as budget

    defaults = {"bode": bode().get_default("out"), "budget": budget().get_default("out")}
    written = []
    for command in _readme_commands():
        written += re.findall(r"write_panel\('([^']+)'\)", command)
        words = shlex.split(command)
        if words[:2] != ["python", "-m"]:
            continue
        program = words[2].removeprefix("hexlin.")
        if "--out" in words:
            folder = words[words.index("--out") + 1]
            if not folder.isupper():  # not a placeholder such as DIR
                written.append(folder)
        elif program in defaults:
            written.append(str(defaults[program]))
    assert "hexlin-output/budget" in written
    assert [folder for folder in written if not _ignored(folder)] == []
