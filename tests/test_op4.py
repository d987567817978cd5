"""Nastran OP4 files (issue 15, "File formats"): files written by pyNastran read back
exactly, binary files built byte by byte in every layout, the coupled result from an OP4
structure against the numpy input, the structure file's matrix names, and bad files.

The fixtures in tests/data are written by tests/data/make_op4.py (pyNastran 1.4.1, which
needs numpy < 2 and so is not in the test environment); it also checks that pyNastran's
reader reads what :func:`binary_op4` writes.
"""

import functools
import importlib.util
import itertools
import json
import shutil
import pathlib
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import assert_db_close
import hexlin.io.op4 as op4
from hexlin.description.geometry import preset
from hexlin.io.op4 import read_op4
from hexlin.engines import linearize
from hexlin.errors import ModelError
from hexlin.structure import couple, load_structure, matrices

DATA = pathlib.Path(__file__).resolve().parent / "data"
_spec = importlib.util.spec_from_file_location("make_op4", DATA / "make_op4.py")
make_op4 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_op4)
binary_op4 = make_op4.binary_op4

F = np.array([0.3, 20.0, 57.0, 400.0])
FIXTURES = {"panel_dense.op4": ("M", "K"), "panel_sparse.op4": ("MAA", "KAA"),
            "panel_bigmat.op4": ("MGG", "KGG"), "panel_binary_sparse.op4": ("MAA", "KAA")}


@functools.lru_cache(maxsize=None)
def reference():
    with np.load(DATA / "panel.npz") as data:
        return {k: np.array(data[k]) for k in data.files}


@functools.lru_cache(maxsize=None)
def model(bc="pin-slider"):
    return linearize(preset("hexapod2").with_bc(bc))


def toml(file, extra=""):
    p = reference()
    joints = ", ".join(str(list(j)) for j in p["joints"].tolist())
    outputs = ", ".join(f"instrument_{c} = {d}" for c, d in zip("xyz", p["instrument"]))
    return (f'[structure]\nkind = "matrices"\nfile = "{file}"\nmodal_damping = 0.01\n'
            f"joints = [{joints}]\noutputs = {{ {outputs} }}\n{extra}")


def beside(folder, file):
    """Copy a fixture next to the structure file that names it (references stay in the
    referring file's folder) and return its name."""
    if (DATA / file).exists():
        shutil.copy(DATA / file, folder / file)
    return file


def numpy_panel():
    p = reference()
    return matrices(p["M"], p["K"], modal_damping=0.01, joints=p["joints"].tolist(),
                    outputs={f"instrument_{c}": int(d) for c, d in zip("xyz", p["instrument"])})


# --- what pyNastran writes, and every binary layout ----------------------------------

def test_the_fixtures_are_the_coarse_example_panel():
    from hexlin.structure.examples import panel_matrices
    p = panel_matrices(**make_op4.GEOMETRY)
    for key in ("M", "K"):   # the assembly's round-off depends on the BLAS: not bit for bit
        assert np.abs(p[key] - reference()[key]).max() <= 1e-14 * np.abs(reference()[key]).max()
    assert sum(f.stat().st_size for f in DATA.glob("panel*")) < 300_000


@pytest.mark.parametrize("file", FIXTURES)
def test_op4_files_read_back_exactly(file):
    read = read_op4(DATA / file)
    assert list(read) == list(FIXTURES[file])
    for name, key in zip(FIXTURES[file], ("M", "K")):
        assert read[name].dtype == np.float64
        assert np.array_equal(read[name], reference()[key])  # 17 digits: exact


@pytest.mark.parametrize("endian, single, sparse, bigmat", [
    layout for layout in itertools.product("<>", (False, True), (False, True), (False, True))
    if layout[2] or not layout[3]])
def test_binary_layouts_read_back(tmp_path, endian, single, sparse, bigmat):
    M, K = reference()["M"], reference()["K"]
    path = tmp_path / "panel.op4"
    path.write_bytes(binary_op4({"MAA": M, "KAA": K}, endian, single, sparse, bigmat))
    read = read_op4(path)
    for name, A in (("MAA", M), ("KAA", K)):
        want = A.astype(np.float32).astype(float) if single else A  # to the precision written
        assert np.array_equal(read[name], want)


@st.composite
def sparse_matrices(draw):
    rows, cols = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((rows, cols)) * 10.0 ** rng.integers(-30, 30, (rows, cols))
    if draw(st.booleans()):
        A = A + 1j * rng.standard_normal((rows, cols))
    return A * (rng.random((rows, cols)) < draw(st.floats(0.0, 1.0)))


@settings(max_examples=60, deadline=None)
@given(st.lists(sparse_matrices(), min_size=1, max_size=3), st.sampled_from("<>"),
       st.booleans(), st.booleans(), st.booleans())
def test_random_matrices_through_every_binary_layout(As, endian, single, sparse, bigmat):
    import tempfile
    named = {f"A{i}": A for i, A in enumerate(As)}
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / "random.op4"
        path.write_bytes(binary_op4(named, endian, single, sparse, bigmat and sparse))
        read = read_op4(path)
    assert list(read) == list(named)
    for name, A in named.items():
        want = A.astype(np.complex64 if np.iscomplexobj(A) else np.float32) if single else A
        assert read[name].shape == A.shape and np.array_equal(read[name], want)
        assert np.iscomplexobj(read[name]) == np.iscomplexobj(A)


def test_ascii_complex_dense_and_single_precision_sparse(tmp_path):
    """Formats pyNastran's fixtures do not cover: complex values (a real and an
    imaginary number each) in a dense column, and a TYPE 1 sparse column whose strings
    count one word a value."""
    path = tmp_path / "a.op4"
    path.write_text("       2       3       2       4Z       1P,3E23.16\n"
                    "       2       2       4\n"
                    " 1.0000000000000000E+00-2.0000000000000000E+00 3.0000000000000000E+00\n"
                    " 4.0000000000000000D+00\n"
                    "       3       1       1\n"
                    " 1.0000000000000000E+00\n"
                    "       1       4       1       1S       1P,5E16.9\n"
                    "       1       0       5\n"
                    "      131073\n"
                    " 5.000000000E-01\n"
                    "      131075\n"
                    " 2.500000000E+00\n"
                    "       2       1       1\n"
                    " 1.000000000E+00\n")
    read = read_op4(path)
    assert np.array_equal(read["Z"], [[0, 0], [0, 1 - 2j], [0, 3 + 4j]])
    assert np.array_equal(read["S"], [[0.5], [0], [2.5], [0]])


# --- an OP4 structure gives the numpy input's coupled result ----------------------------

@pytest.mark.parametrize("file, names", [
    ("panel_sparse.op4", ""),  # MAA, KAA by default
    ("panel_dense.op4", ""),
    ("panel_bigmat.op4", '[structure.matrix_names]\nM = "MGG"\nK = "KGG"\n'),
    ("panel_binary_sparse.op4", ""),
])
def test_op4_structure_gives_the_numpy_coupled_result(tmp_path, file, names):
    path = tmp_path / "panel.toml"
    path.write_text(toml(beside(tmp_path, file), names))
    spec = dict(inputs=["payload_wrench", "structure_force"],
                outputs=["structure_acceleration", "base_wrench"])
    a = couple(model(), numpy_panel()).transfer_matrix(F, **spec)
    b = couple(model(), load_structure(path)).transfer_matrix(F, **spec)
    arrays = read_op4(DATA / file)
    c = couple(model(), matrices(*arrays.values(), modal_damping=0.01,
                                 joints=reference()["joints"].tolist(),
                                 outputs=numpy_panel().output_dofs)).transfer_matrix(F, **spec)
    assert a.outputs == b.outputs and "base_Fx" in a.outputs
    assert "structure_instrument_z_acceleration" in a.outputs
    for other in (b, c):
        assert (np.abs(other.H - a.H).max(axis=(1, 2)) / np.abs(a.H).max(axis=(1, 2))).max() \
            < 1e-12


@pytest.mark.slow
def test_bode_cli_on_an_op4_structure(tmp_path, capsys):
    from hexlin.cli.bode import main
    from hexlin.conventions import magnitude_db

    path = tmp_path / "panel.toml"
    path.write_text(toml(beside(tmp_path, "panel_bigmat.op4"),
                         '[structure.matrix_names]\nM = "MGG"\nK = "KGG"\n'))
    out = tmp_path / "out"
    assert main(["hexapod2", "--base", str(path), "--outputs", "structure_acceleration",
                 "--points", "20", "--out", str(out)]) == 0
    document = json.loads((out / "bode.json").read_text())
    system = couple(model(), numpy_panel())
    T = system.transfer_matrix(document["frequency_hz"], outputs="structure_acceleration")
    assert document["outputs"] == list(T.outputs)
    assert_db_close(np.moveaxis(np.array(document["H_db"]), -1, 0), magnitude_db(T.H), 1e-9)
    assert np.allclose(document["natural_frequencies_hz"], system.natural_frequencies(),
                       rtol=1e-12)


@pytest.mark.parametrize("file, extra, message", [
    ("panel_bigmat.op4", "", r"^structure.M: missing \(panel_bigmat.op4 has MGG, KGG: name "
                             r"them in \[structure.matrix_names\]\)$"),
    ("panel_bigmat.op4", '[structure.matrix_names]\nM = "MGG"\nK = "KXX"\n',
     r"^structure.matrix_names.K: 'KXX' is not in the file \(panel_bigmat.op4 has MGG, "
     r"KGG\)$"),
    ("panel_bigmat.op4", '[structure.matrix_names]\nM = "MGG"\nD = "KGG"\n',
     r"^structure.matrix_names.D: unknown \(valid: M, K, C\)$"),
    ("panel_bigmat.op4", 'matrix_names = "MGG"\n', r"^structure.matrix_names: must be a table"),
    ("panel.txt", "", r"^structure.file: must end in .npz or .op4, got '.*panel.txt'$"),
])
def test_bad_matrix_names_are_one_line(tmp_path, file, extra, message):
    path = tmp_path / "panel.toml"
    path.write_text(toml(beside(tmp_path, file), extra))
    with pytest.raises(ModelError, match=message):
        load_structure(path)


def test_matrix_names_need_a_file(tmp_path):
    path = tmp_path / "panel.toml"
    path.write_text('[structure]\nkind = "matrices"\nM = [[1.0]]\nK = [[1.0]]\n'
                    'interface = [0, 0, 0, 0, 0, 0]\n[structure.matrix_names]\nM = "M"\n')
    with pytest.raises(ModelError, match="^structure.matrix_names: names the matrices of a "
                                         "file"):
        load_structure(path)


def test_npz_matrices_can_be_named_too(tmp_path):
    p = reference()
    np.savez(tmp_path / "nastran.npz", MGG=p["M"], KGG=p["K"])
    path = tmp_path / "panel.toml"
    path.write_text(toml("nastran.npz", '[structure.matrix_names]\nM = "MGG"\nK = "KGG"\n'))
    assert np.array_equal(load_structure(path).K, p["K"])


# --- bad files: one line naming the file and what is wrong -------------------------------

def _ascii(*columns, header="       2       3       2       2A       1P,3E23.16"):
    return "\n".join((header,) + columns) + "\n"


END = "       3       1       1\n 1.0000000000000000E+00"
ONE = " 1.0000000000000000E+00"


def _binary_cases():
    good = binary_op4({"A": np.array([[1.0, 2.0], [3.0, 4.0]])}, "<", sparse=True)
    record = struct.pack("<i", 24)
    return {
        "binary truncated": (good[:-9], "the record at byte .* runs past the end of the file"),
        "binary cut after a record": (good[:72], "ends before the matrix's end record"),
        "binary bad marker": (good[:28] + b"\x07" + good[29:], "ends with the marker"),
        "binary 64-bit": (struct.pack("<i", 48) + bytes(48) + struct.pack("<i", 48),
                   "64-bit integer OP4 files"),
        "binary bad type": (record + struct.pack("<4i", 2, 2, 1, 7) + b"A       " + record,
                           "TYPE must be 1, 2"),
        "binary no rows": (record + struct.pack("<4i", 2, 0, 1, 2) + b"A       " + record,
                    "at least one row"),
        "binary huge": (record + struct.pack("<4i", 30000, 30000, 1, 2) + b"A       " + record,
                 "30000 x 30000 is larger than"),
        "binary twice": (good + good, "matrix 'A' appears twice"),
        "binary rows past": (binary_op4({"A": np.ones((4, 2))}, "<").replace(
            struct.pack("<4i", 2, 4, 2, 2), struct.pack("<4i", 2, 3, 2, 2)),
            r"rows 1-4, past the matrix's 3 rows"),
        "binary columns past": (binary_op4({"A": np.ones((2, 4)) * [1, 0, 0, 1]}, "<").replace(
            struct.pack("<4i", 4, 2, 2, 2), struct.pack("<4i", 2, 2, 2, 2)),
            "column 4 is outside the matrix's 2 columns"),  # zero columns 2, 3 left out
        "binary not finite": (binary_op4({"A": np.array([[np.nan]])}, ">"), "non-finite values"),
    }


BAD = {
    "empty": (b"", "is empty, not an OP4 file"),
    "not text": (b"\xff\xfe\x00garbage", "is not an OP4 file"),
    "not op4": (b"hello world\n", "line 1: not an OP4 matrix header"),
    "no format": (_ascii(END, header="       2       3       2       2A").encode(),
                  "no number format"),
    "truncated": (_ascii("       1       1       2", ONE + ONE).encode(),
                  "ends before the matrix's end line"),
    "rows past": (_ascii("       1       2       3", ONE * 3, END).encode(),
                  r"column 1 has rows 2-4, past the matrix's 3 rows"),
    "columns past": (_ascii("       5       1       1", ONE, END).encode(),
                     "column 5 is outside the matrix's 2 columns"),
    "dense count": (_ascii("       1       1       3", ONE * 2, END).encode(),
                    "column 1 says NW = 3 numbers but has 2"),
    "column 0": (_ascii("       0       1       1", ONE, END).encode(),
                 "column 0 is outside the matrix's 2 columns"),
    "given twice": (_ascii("       1       1       1", ONE, "       1       2       1", ONE,
                           END).encode(), "column 1 is given twice"),
    "not a number": (_ascii("       1       1       2", " 1.0000000000000000E+00 2.0000.00"
                            "00000000E+00", END).encode(), r"line 3: .* is not a number"),
    "strings up": (_ascii("       1       0       9", "      131075", ONE, "      131073", ONE,
                          END).encode(), "gives row 1 after row 3"),
    "bigmat string": (_ascii("       1       0       9", "      131075", ONE, END,
                             header="       2      -3       2       2A       1P,3E23.16"
                             ).encode(), r"expected a string header L \+ 1, IROW \(BIGMAT\)"),
    "complex odd": (_ascii("       1       1       3", ONE * 3, END,
                           header="       2       3       2       4A       1P,3E23.16"
                           ).encode(), "a real and an imaginary part per value"),
    **_binary_cases(),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_op4_files_are_one_line(tmp_path, case):
    data, message = BAD[case]
    path = tmp_path / "bad.op4"
    path.write_bytes(data)
    with pytest.raises(ModelError, match=message) as error:
        read_op4(path)
    text = str(error.value)
    assert text.startswith("op4: ") and "bad.op4" in text and "\n" not in text


def test_not_a_regular_file_and_too_large(tmp_path, monkeypatch):
    with pytest.raises(ModelError, match="^op4: .* is not a regular file$"):
        read_op4(tmp_path)
    monkeypatch.setattr(op4, "MAX_OP4_BYTES", 1000)
    with pytest.raises(ModelError, match=r"^op4: .* has 163410 bytes, more than the 1000 "
                                         r"accepted$"):
        read_op4(DATA / "panel_dense.op4")


def test_a_bad_op4_structure_file_names_the_field(tmp_path):
    (tmp_path / "bad.op4").write_bytes(BAD["rows past"][0])
    path = tmp_path / "panel.toml"
    path.write_text('[structure]\nkind = "matrices"\nfile = "bad.op4"\n'
                    'interface = [0, 1, 2, 3, 4, 5]\n')
    with pytest.raises(ModelError, match=r"^structure.file: '.*bad.op4': matrix 'A': line 2: "):
        load_structure(path)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(FIXTURES)), st.floats(0.0, 1.0), st.integers(0, 255),
       st.booleans())
def test_damaged_files_never_give_a_traceback(file, where, byte, cut):
    """A file cut anywhere or with any byte changed reads or is one ModelError line."""
    import tempfile
    data = bytearray((DATA / file).read_bytes())
    k = int(where * (len(data) - 1))
    data = data[:k] if cut else data[:k] + bytes([byte]) + data[k + 1:]
    old = op4.MAX_OP4_ENTRIES
    op4.MAX_OP4_ENTRIES = 10_000  # a damaged header must not allocate much here
    try:
        with tempfile.TemporaryDirectory() as folder:
            path = pathlib.Path(folder) / file
            path.write_bytes(bytes(data))
            try:
                read_op4(path)
            except ModelError as error:
                assert "\n" not in str(error)
    finally:
        op4.MAX_OP4_ENTRIES = old
