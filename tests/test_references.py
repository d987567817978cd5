"""``file = "..."`` references of sources and structure files (issue 26 item 23).

A supplier's sources or structure file must not make hexlin read, let alone print, a
file outside its own folder: references are resolved relative to the referring file,
refused when they resolve (after following symbolic links) outside its folder unless
``HEXLIN_ALLOW_OUTSIDE_REFERENCES=1``, must end in the suffix of their kind, and no
error message quotes the content of any file.
"""

import os

import numpy as np
import pytest

from hexlin.budget import load_sources
from hexlin.cli.budget import main as budget_main
from hexlin.errors import ModelError
from hexlin.io.files import ALLOW_OUTSIDE_REFERENCES
from hexlin.structure import load_structure

SECRET = "root:x:0:0:SECRET-FIRST-LINE:/root:/bin/bash"
CSV = "frequency_hz,Fx\n1.0,0.01\n10.0,0.02\n100.0,0.03\n"


def _sources(kind, file):
    return f'[[sources]]\nkind = "{kind}"\nname = "bb"\nfile = "{file}"\n'


def _structure(kind, file):
    extra = {"matrices": "interface = [0, 1, 2, 3, 4, 5]\n", "modal": "",
             "frf": "interface = [0, 1, 2, 3, 4, 5]\n"}[kind]
    return f'[structure]\nkind = "{kind}"\nfile = "{file}"\n{extra}'


#: (referring file, its text for a reference, the loader, a suffix the kind accepts)
KINDS = {
    "asd": ("sources.toml", lambda f: _sources("asd", f), load_sources, ".csv"),
    "csd": ("sources.toml", lambda f: _sources("csd", f), load_sources, ".csv"),
    "uff": ("sources.toml", lambda f: _sources("uff", f), load_sources, ".uff"),
    "matrices": ("panel.toml", lambda f: _structure("matrices", f), load_structure, ".op4"),
    "modal": ("panel.toml", lambda f: _structure("modal", f), load_structure, ".npz"),
    "frf": ("panel.toml", lambda f: _structure("frf", f), load_structure, ".npz"),
}


def _folders(tmp_path, suffix):
    """A supplier's folder and, beside it, a private file with the accepted suffix."""
    supplier, private = tmp_path / "supplier", tmp_path / "private"
    supplier.mkdir()
    private.mkdir()
    secret = private / f"passwd{suffix}"
    secret.write_text(SECRET + "\n" + SECRET + "\n")
    return supplier, secret


@pytest.mark.parametrize("how", ["absolute", "dot-dot", "symlink"])
@pytest.mark.parametrize("kind", list(KINDS))
def test_a_reference_outside_the_referring_folder_is_refused(kind, how, tmp_path,
                                                              monkeypatch):
    monkeypatch.delenv(ALLOW_OUTSIDE_REFERENCES, raising=False)
    name, text, load, suffix = KINDS[kind]
    supplier, secret = _folders(tmp_path, suffix)
    if how == "absolute":
        reference = os.fspath(secret)
    elif how == "dot-dot":
        reference = f"../private/{secret.name}"
    else:
        reference = f"data{suffix}"
        (supplier / reference).symlink_to(secret)
    (supplier / name).write_text(text(reference))
    with pytest.raises(ModelError) as error:
        load(supplier / name)
    message = str(error.value)
    assert "resolves outside" in message and ALLOW_OUTSIDE_REFERENCES in message
    assert message.split(":")[0] in ("sources[0].file", "structure.file")
    assert "SECRET" not in message and "\n" not in message


def test_the_opt_in_lets_a_reference_leave_the_folder(tmp_path, monkeypatch):
    supplier, _ = _folders(tmp_path, ".csv")
    (tmp_path / "private" / "asd.csv").write_text(CSV)
    (supplier / "asd.csv").write_text(CSV)
    (supplier / "inside.toml").write_text(_sources("asd", "asd.csv"))
    (supplier / "outside.toml").write_text(_sources("asd", "../private/asd.csv"))
    monkeypatch.setenv(ALLOW_OUTSIDE_REFERENCES, "1")
    outside = load_sources(supplier / "outside.toml")[0]
    monkeypatch.delenv(ALLOW_OUTSIDE_REFERENCES)
    inside = load_sources(supplier / "inside.toml")[0]
    for (f, S), (g, T) in zip(outside.parts, inside.parts):
        np.testing.assert_array_equal(f, g)
        np.testing.assert_array_equal(S, T)


def test_a_reference_in_a_subfolder_is_read_relative_to_the_referring_file(tmp_path,
                                                                          monkeypatch):
    supplier = tmp_path / "supplier"
    (supplier / "spectra").mkdir(parents=True)
    (supplier / "spectra" / "asd.csv").write_text(CSV)
    (supplier / "sources.toml").write_text(_sources("asd", "spectra/asd.csv"))
    monkeypatch.chdir(tmp_path)  # not the referring file's folder
    source = load_sources("supplier/sources.toml")[0]
    assert np.allclose(source.parts[0][1][:, 0, 0], [1e-4, 4e-4, 9e-4])


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_reference_needs_the_suffix_of_its_kind(kind, tmp_path):
    name, text, load, suffix = KINDS[kind]
    (tmp_path / "notes.txt").write_text(SECRET + "\n")
    (tmp_path / name).write_text(text("notes.txt"))
    with pytest.raises(ModelError, match=r"\.file: must end in .*, got 'notes.txt'$") as error:
        load(tmp_path / name)
    assert "SECRET" not in str(error.value)
    # nor may a name with the right suffix be a link to another kind of file
    (tmp_path / f"data{suffix}").symlink_to(tmp_path / "notes.txt")
    (tmp_path / name).write_text(text(f"data{suffix}"))
    with pytest.raises(ModelError, match="is a link to a file that does not end in"):
        load(tmp_path / name)


#: (kind, referenced file, its content, a piece of it no message may quote)
CONTENT_ERRORS = {
    "no frequency column": ("asd", "asd.csv", SECRET + "\n1,2\n3,4\n", "SECRET"),
    "unknown column": ("asd", "asd.csv", "frequency_hz,SECRET-COLUMN\n1,2\n3,4\n", "SECRET"),
    "unknown csd column": ("csd", "csd.csv", "frequency_hz,SECRET-COLUMN\n1,2\n3,4\n",
                           "SECRET"),
    "bad cell": ("asd", "asd.csv", "frequency_hz,Fx\n1,SECRET-CELL\n3,4\n", "SECRET"),
    "not UFF": ("uff", "psd.uff", SECRET + "\n" * 3, "SECRET"),
    "OP4 text header": ("matrices", "panel.op4", SECRET + "\n", "SECRET"),
    "OP4 number": ("matrices", "panel.op4", "       1       1       2       2A       1P,3E23.16"
                   "\n       1       1       1\n 1.0000000000000000E+00 2.0000.0000000000E+00\n",
                   "2.0000.0"),
    "not an npz": ("modal", "modes.npz", SECRET + "\n", "SECRET"),
}


@pytest.mark.parametrize("case", list(CONTENT_ERRORS))
def test_no_error_message_quotes_a_referenced_file(case, tmp_path):
    kind, file, content, marker = CONTENT_ERRORS[case]
    if kind == "uff":
        pytest.importorskip("pyuff")
    name, text, load, _ = KINDS[kind]
    (tmp_path / file).write_text(content)
    (tmp_path / name).write_text(text(file))
    with pytest.raises(ModelError) as error:
        load(tmp_path / name)
    message = str(error.value)
    assert marker not in message and "root:x" not in message, message
    assert file in message  # the file is named instead


def test_the_budget_cli_refuses_an_outside_reference_in_one_line(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.delenv(ALLOW_OUTSIDE_REFERENCES, raising=False)
    supplier, secret = _folders(tmp_path, ".csv")
    (supplier / "sources.toml").write_text(_sources("asd", os.fspath(secret)))
    out = tmp_path / "out"
    status = budget_main(["hexapod2", "--sources", str(supplier / "sources.toml"),
                          "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert err.startswith("hexlin.budget: error: sources[0].file: ") and "SECRET" not in err
    assert not out.exists()
