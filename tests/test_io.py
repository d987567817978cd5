"""File formats in ``hexlin.io`` and structures as one hierarchy (issue 21 item 5).

Every kind of structure is a :class:`hexlin.structure.Structure` with the same interface
(ports, outputs, rigid-body motions, receptance, plain data); its receptance is checked
against an independent derivation of the same quantity (a free rigid body's ``-1/(w^2
m)``, the complete set of modes against the matrices, the residual flexibility at
statics, an FRF set against the structure it was sampled from). Every format with a
writer is read, written and read again.
"""

import json

import numpy as np
import pytest

import hexlin
from hexlin.errors import ModelError
from hexlin.io.files import atomic_write, json_writer, npz_writer
from hexlin.io.npz import check_npz_sizes
from hexlin.io.toml import parse_toml, toml_value
from hexlin.structure import Structure, frf, load_structure, matrices, rigid
from hexlin.structure.examples import panel, panel_matrices, panel_modal, write_panel
from hexlin.structure.frf import FRFStructure
from hexlin.structure.matrix_structure import MatrixStructure
from hexlin.structure.modal_structure import ModalStructure
from hexlin.structure.rigid_structure import RigidStructure

F = np.array([3.0, 17.0, 55.0, 140.0])
G = np.array([0.0, 0.0, 0.05])


def _chain(n=12):
    """A grounded spring-mass chain of ``n`` DOFs (SI)."""
    M = np.diag(np.linspace(1.0, 2.0, n))
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += 2e5
        if i + 1 < n:
            K[i, i + 1] = K[i + 1, i] = -1e5
            K[i + 1, i + 1] += 1e5
    return M, K


def _sampled(structure, grid):
    """An FRF structure holding ``structure``'s receptance at its ports and outputs."""
    H = structure.port_receptance(grid, G)
    ports = H.shape[1] - len(structure.output_dofs)
    names = {k: ports + i for i, k in enumerate(structure.output_dofs)}
    if structure.per_joint:
        joints = [list(range(6 * i, 6 * i + 6)) for i in range(ports // 6)]
        return frf(grid, H, joints=joints, outputs=names)
    return frf(grid, H, interface=list(range(6)), outputs=names)


def _structures():
    M, K = _chain()
    dense = matrices(M, K, rayleigh=[0.5, 1e-5], interface=list(range(6)), outputs={"tip": 11})
    return {"rigid": rigid(80.0, [5.0, 6.0, 7.0], [0.1, -0.05, 0.2],
                           stiffness=[1e6] * 3 + [1e5] * 3, damping=[50.0] * 6),
            "matrices": dense,
            "modal": panel_modal(12, residual=True),
            "frf": _sampled(dense, np.linspace(1.0, 200.0, 60))}


@pytest.mark.parametrize("kind", ["rigid", "matrices", "modal", "frf"])
def test_every_structure_has_the_common_interface(kind):
    st = _structures()[kind]
    cls = {"rigid": RigidStructure, "matrices": MatrixStructure, "modal": ModalStructure,
           "frf": FRFStructure}[kind]
    assert isinstance(st, Structure) and type(st) is cls and st.kind == kind == cls.KIND
    assert Structure.KINDS[kind] is cls
    ports = st.joint_map() if st.per_joint else st.interface_map(G)
    assert ports.shape == (6 * len(st.joint_widths()) if st.per_joint else 6, st.n)
    assert st.output_map().shape == (len(st.output_names()), st.n)
    P = st.port_map(G)
    assert P.shape == (len(ports) + len(st.output_names()), st.n)
    H = st.port_receptance(F, G)
    assert H.shape == (len(F), len(P), len(P)) and np.all(np.isfinite(H))
    # reciprocity: every kind's receptance is symmetric (Maxwell-Betti)
    np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), rtol=0,
                               atol=1e-12 * np.abs(H).max())
    assert st.to_dict()["kind"] == kind and st.to_dict()["name"] == st.name
    if kind == "frf":
        with pytest.raises(ModelError, match=r"^structure.kind: an frf structure has no modes"):
            st.rigid_body_modes
    else:
        assert st.free is (st.rigid_body_modes > 0)


def test_structure_of_a_kind_builds_that_subclass():
    M, K = _chain(6)
    st = Structure(M=M, C=np.zeros_like(M), K=K, kind="rigid", cm=np.zeros(3))
    assert type(st) is RigidStructure and st.output_names()[0] == "structure_x"
    assert type(Structure(M, np.zeros_like(M), K)) is MatrixStructure
    shapes = {"interface": np.eye(6), "outputs": np.zeros((0, 6))}
    assert type(Structure(M=np.eye(6), C=np.zeros((6, 6)), K=np.eye(6), kind="modal",
                          shapes=shapes)) is ModalStructure
    with pytest.raises(ModelError, match=r"^structure.kind: must be one of rigid, matrices, "
                                         r"modal, frf, got 'shell'$"):
        Structure(M=M, C=M, K=K, kind="shell")
    with pytest.raises(ModelError, match=r"^structure.residual: only a modal structure"):
        Structure(M=M, C=np.zeros_like(M), K=K, residual=np.eye(6))
    with pytest.raises(ModelError, match=r"^structure.kind: a RigidStructure is of kind "
                                         r"'rigid', got 'matrices'$"):
        RigidStructure(M=M, C=np.zeros_like(M), K=K, kind="matrices")


def test_free_rigid_body_receptance_is_one_over_minus_w2_m():
    """At its CM a free body's translation receptance is ``-1/(w^2 m)``, whatever G."""
    body = rigid(80.0, [5.0, 6.0, 7.0], [0.1, -0.05, 0.2])
    assert body.rigid_body_modes == 6
    H = body.port_receptance(F, body.cm)
    w = 2 * np.pi * F
    expected = -1.0 / (w ** 2 * 80.0)
    for k in range(3):
        np.testing.assert_allclose(H[:, k, k], expected, rtol=1e-13)
        np.testing.assert_allclose(H[:, 3 + k, 3 + k], -1.0 / (w ** 2 * (5.0, 6.0, 7.0)[k]),
                                   rtol=1e-13)
    # elsewhere it is the same body moved: the transport's identity T H T^T
    from hexlin.kinematics import transport

    T = transport(G - body.cm)
    np.testing.assert_allclose(body.port_receptance(F, G)[:, :6, :6], T @ H[:, :6, :6] @ T.T,
                               rtol=0, atol=1e-13 * np.abs(H).max())


def test_all_modes_give_the_receptance_of_the_matrices():
    """Two derivations of one receptance: the solve of the matrices and the sum over all
    of their modes (undamped, so that the modal form is exact)."""
    p = panel_matrices()
    full = matrices(p["M"], p["K"], joints=p["joints"],
                    outputs={f"instrument_{c}": d for c, d in zip("xyz", p["instrument"])})
    modes = panel_modal(modal_damping=0.0)
    assert modes.n == full.n
    f = np.array([7.0, 33.0, 91.0])
    a, b = full.port_receptance(f), modes.port_receptance(f)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-8 * np.abs(a).max())


def test_the_residual_restores_the_static_flexibility_of_truncated_modes():
    p = panel_matrices()
    outputs = {f"instrument_{c}": d for c, d in zip("xyz", p["instrument"])}
    full = matrices(p["M"], p["K"], joints=p["joints"], outputs=outputs)
    f = np.array([1e-3])
    static = full.port_receptance(f)
    with_r, without = panel_modal(10, 0.0, residual=True), panel_modal(10, 0.0)
    scale = np.abs(static).max()
    assert np.abs(with_r.port_receptance(f) - static).max() < 1e-8 * scale
    assert np.abs(without.port_receptance(f) - static).max() > 1e-3 * scale


def test_an_frf_structure_returns_the_receptance_it_was_sampled_from():
    dense = _structures()["matrices"]
    grid = np.linspace(1.0, 200.0, 60)
    sampled = _sampled(dense, grid)
    np.testing.assert_array_equal(sampled.port_receptance(grid[[3, 20, 59]]),
                                  dense.port_receptance(grid[[3, 20, 59]], G))


def test_sparse_matrices_receptance_is_the_dense_one(monkeypatch):
    import scipy.sparse

    from hexlin.structure import matrix_structure

    M, K = _chain(30)
    dense = matrices(M, K, rayleigh=[0.5, 1e-5], interface=list(range(6)), outputs={"tip": 29})
    monkeypatch.setattr(matrix_structure, "MAX_DOF", 20)
    sparse = matrices(scipy.sparse.csr_array(M), scipy.sparse.csr_array(K), rayleigh=[0.5, 1e-5],
                      interface=list(range(6)), outputs={"tip": 29})
    assert sparse.sparse and not dense.sparse
    a, b = dense.port_receptance(F), sparse.port_receptance(F)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.abs(a).max())


# --- read, write, read again ------------------------------------------------------------

@pytest.mark.parametrize("value", [1.0, -0.1, 1e-300, 2.5e300, 3, True, "a \"name\"", [1.5, 2],
                                   {"k": [0.1, 0.2], "s": "x"}, float("inf"), -float("inf")])
def test_toml_value_reads_back_as_itself(value):
    text = f"x = {toml_value(value)}\n"
    again = parse_toml(text, "value.toml", "value")["x"]
    assert again == value and type(again) is type(value)
    assert toml_value(again) == toml_value(value)


def test_model_toml_round_trips(tmp_path):
    from hexlin.description.toml import model_toml

    text = model_toml(hexlin.preset("hexapod2"))
    path = tmp_path / "m.toml"
    atomic_write(path, lambda tmp: open(tmp, "w").write(text))
    again = model_toml(hexlin.load_model(path))
    assert again == text


def test_json_and_npz_writers_round_trip(tmp_path):
    data = {"a": [0.1, 1e-300, 7], "b": {"c": "d"}}
    atomic_write(tmp_path / "x.json", json_writer(data))
    assert json.loads((tmp_path / "x.json").read_text()) == data
    arrays = {"H": np.exp(1j * np.linspace(0, 3, 12)).reshape(3, 4), "f": np.arange(3.0)}
    for compressed in (True, False):
        path = atomic_write(tmp_path / f"x{compressed}.npz", npz_writer(arrays, compressed))
        check_npz_sizes(path, "x", 12)
        with pytest.raises(ModelError, match=r"array 'H' is 3 x 4, 12 entries, more than the "
                                             r"11 accepted$"):
            check_npz_sizes(path, "x", 11)
        with np.load(path) as again:
            for key, value in arrays.items():
                np.testing.assert_array_equal(again[key], value)


def test_structure_files_round_trip(tmp_path):
    """The example panel written as files reads back as the panel (every bit)."""
    paths = write_panel(tmp_path, n_modes=8)
    read = load_structure(paths["matrices"])
    reference = panel()
    for key in ("M", "K", "C"):
        np.testing.assert_array_equal(getattr(read, key), getattr(reference, key))
    assert read.joints == reference.joints and read.output_dofs == reference.output_dofs
    modes = load_structure(paths["modal"])
    direct = panel_modal(8, residual=True)
    np.testing.assert_allclose(modes.K, direct.K, rtol=1e-15)
    np.testing.assert_array_equal(modes.residual, direct.residual)
    assert not list(tmp_path.glob("*.partial"))


def test_uff58_reads_back_what_it_wrote(tmp_path):
    pytest.importorskip("pyuff")
    from hexlin.io.uff import read_uff58, write_uff58

    dense = _structures()["matrices"]
    grid = np.linspace(2.0, 150.0, 9)
    H = dense.port_receptance(grid, G)
    dofs = [(1 + i // 6, 1 + i % 6) for i in range(H.shape[1])]
    write_uff58(tmp_path / "a.uff", grid, H, dofs)
    f1, H1, d1 = read_uff58(tmp_path / "a.uff")
    assert d1 == dofs
    np.testing.assert_allclose(f1, grid, rtol=1e-12)
    # the ASCII records hold 12 significant digits
    np.testing.assert_allclose(H1, H, rtol=1e-11)
    write_uff58(tmp_path / "a.uff", f1, H1, d1)  # replaced in place, all-or-nothing
    f2, H2, d2 = read_uff58(tmp_path / "a.uff")
    assert d2 == d1 and not list(tmp_path.glob("*.partial"))
    np.testing.assert_array_equal(f2, f1)
    np.testing.assert_array_equal(H2, H1)
    again = frf(f2, H2, interface=list(range(6)), outputs={"tip": 6})
    assert isinstance(again, Structure) and again.n == 7


def test_atomic_write_all_waits_for_files_written_elsewhere(tmp_path):
    """A writer that returns a future (another process writes its file) is done when the
    future is: the other writers run meanwhile, and its error leaves no file behind."""
    from concurrent.futures import ThreadPoolExecutor

    from hexlin.io.files import atomic_write_all, text_writer

    def slow(tmp, text):
        with open(tmp, "w") as stream:
            stream.write(text)

    def fail(tmp):
        raise ModelError("figure: failed elsewhere")

    with ThreadPoolExecutor(1) as pool:
        late = [(tmp_path / "a.txt", lambda tmp: pool.submit(slow, tmp, "a")),
                (tmp_path / "b.txt", text_writer("b"))]
        atomic_write_all(late)
        assert [p.read_text() for p in (tmp_path / "a.txt", tmp_path / "b.txt")] == ["a", "b"]
        with pytest.raises(ModelError, match="failed elsewhere"):
            atomic_write_all([(tmp_path / "c.txt", lambda tmp: pool.submit(fail, tmp)),
                              (tmp_path / "d.txt", text_writer("d"))])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
