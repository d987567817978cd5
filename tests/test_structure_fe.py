"""Structures at finite-element size (issue 25, item 1): the coupled modal form accepted by
its measured accuracy on many modes, a residual flexibility through it, the row-receptance
fallback, bounded memory over frequency, and sparse matrices reduced by shift-invert
Lanczos (or to their Craig-Bampton form).

Each fast path is held against its exact slow one: the row receptance of a modal
structure (a solve of the interface and output rows, exact), the dense eigenproblem of
the same matrices, the full matrices of a Craig-Bampton form that keeps every mode.
"""

import functools

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse

from hexlin.description.geometry import preset
from hexlin.engines import linearize
from hexlin.engines.linalg import modal_solve
from hexlin.errors import ModelError
from hexlin.structure import couple, load_structure, matrices, modal, reduce
from hexlin.engines import coupled as coupling
from hexlin.structure.convergence import modes_for_band
from hexlin.structure.examples import panel, panel_matrices, panel_modal

F = np.logspace(-1, 3, 200)
OUTPUTS = ("structure_acceleration", "payload_motion", "base_wrench")


@functools.lru_cache(maxsize=None)
def isolator(bc="pin-pin"):
    return linearize(preset("hexapod2").with_bc(bc))


def row_error(H, reference):
    """Largest error of each entry against the largest entry of its output row, per f."""
    return float((np.abs(H - reference).max(axis=2)
                  / np.abs(reference).max(axis=2)).max())


def chain(n=600, seed=0):
    """A well-conditioned sparse structure: a chain of masses and springs with random
    neighbours (banded), six interface DOFs in the middle and two outputs."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(1e5, 3e5, n)
    K = scipy.sparse.diags_array([np.r_[k[:-1] + k[1:], k[-1]], -k[1:], -k[1:]],
                                 offsets=[0, 1, -1]).tocsr()
    extra = scipy.sparse.random_array((n, n), density=2.0 / n, random_state=seed)
    K = K + 1e4 * (extra + extra.T) + scipy.sparse.diags_array(
        2e4 * np.asarray(abs(extra + extra.T).sum(axis=1)).ravel())
    M = scipy.sparse.diags_array(rng.uniform(0.05, 0.1, n)).tocsr()
    return M.tocsr(), K.tocsr()


# --- the coupled modal form ------------------------------------------------------------

@pytest.mark.parametrize("n_modes", [200, pytest.param(400, marks=pytest.mark.slow)])
def test_a_many_mode_structure_takes_the_modal_form_and_agrees_with_the_row_receptance(
        n_modes):
    structure = panel_modal(n_modes, 0.01, divisions=(16, 10))
    system = couple(isolator(), structure)
    A, B, _, _, _ = system._realisation
    lam, V = np.linalg.eig(A)
    # the cliff: the 1-norm condition estimate refuses this eigenvector matrix
    assert modal_solve(V, B.astype(complex)) is None
    for outputs in ("structure_acceleration", "base_wrench"):
        H = system.transfer_matrix(F, outputs=outputs).H
        assert system.last_method == "modal"
        assert system.modal_error <= coupling.MODAL_ACCURACY_RTOL
        exact = system.transfer_matrix(F, outputs=outputs, method="solve").H
        assert system.last_method == "solve"
        assert row_error(H, exact) < 1e-8


def test_the_modal_form_agrees_with_the_row_receptance_on_every_output():
    system = couple(isolator(), panel_modal(60))
    spec = dict(inputs=["payload_wrench", "structure_force"])
    for outputs in OUTPUTS + ("structure_motion", "payload_acceleration"):
        modal_H = system.transfer_matrix(F, outputs=outputs, method="modal", **spec).H
        exact = system.transfer_matrix(F, outputs=outputs, method="solve", **spec).H
        assert row_error(modal_H, exact) < 1e-7, outputs
    H = system.transfer_matrix(F, **spec).H
    assert system.last_method == "modal"
    assert row_error(H, system.transfer_matrix(F, method="solve", **spec).H) < 1e-8


def test_the_row_receptance_is_the_modal_coordinates_solve():
    """The fallback (a solve of the rows) against the coupled dynamic stiffness in modal
    coordinates (the same modes as matrices M = I, C, K diagonal): one coupling."""
    structure = panel_modal(30)
    joints = structure.shapes["joints"]
    nm = structure.n
    # the same modal structure as matrices: modal coordinates plus one slave DOF a row
    # would change the model; instead compare with the time-domain realisation's H
    system = couple(isolator(), structure)
    A, B, C, D = system.state_space_matrices(outputs="structure_motion")
    s = 2j * np.pi * F[:4]
    direct = np.stack([C @ np.linalg.solve(x * np.eye(len(A)) - A, B) + D for x in s])
    H = system.transfer_matrix(F[:4], outputs="structure_motion", method="solve").H
    assert row_error(H, direct) < 1e-9
    assert joints.shape[1] == nm


def test_a_residual_flexibility_is_evaluated_in_the_modal_form():
    system = couple(isolator(), panel_modal(43, residual=True))
    assert system.residual_rank > 0
    for spec in ({}, {"inputs": "structure_force", "outputs": "structure_motion"}):
        H = system.transfer_matrix(F, **spec).H  # default: payload wrench -> acceleration
        assert system.last_method == "modal"
        assert row_error(H, system.transfer_matrix(F, method="solve", **spec).H) < 1e-8
    # the finite poles of the form are the descriptor pencil's
    lam, poles = system._modal[0], system.poles()
    assert len(lam) == len(poles)
    distance = np.abs(lam[:, None] - poles[None, :])
    nearest = distance.argmin(axis=1)
    assert len(set(nearest)) == len(lam)  # one to one
    # two QZ runs (balanced, and not) of the stiff pencil agree on its stiff poles only to
    # QZ's accuracy there: 8e-8 of |lambda| with one BLAS thread, 1.3e-5 with two, on
    # this machine (the H above, which those poles serve, is held to the solve at 1e-8)
    assert (distance.min(axis=1) / np.abs(lam)).max() < 1e-4


def test_base_wrench_per_structure_force_through_a_residual_is_proper(monkeypatch):
    """Base wrench per structure force through a residual's springs and the struts' mass
    at the base: the mass makes the springs' coordinates light, not massless, so the
    entries are proper (their s^2 feedthrough through the massless directions that are
    condensed out is 0 to 1e-22) and the condensed state space's modal form passes the
    probes (the descriptor pencil's partial fractions missed them by more than 1e-6);
    where the probes fail (here an acceptance no form meets), auto solves."""
    system = couple(isolator(), panel_modal(43, residual=True))
    spec = {"inputs": "structure_force", "outputs": "base_wrench"}
    H = system.transfer_matrix(F, **spec).H
    assert system.last_method == "modal"
    exact = system.transfer_matrix(F, method="solve", **spec).H
    assert row_error(H, exact) < 1e-8
    fresh = couple(isolator(), panel_modal(43, residual=True))
    monkeypatch.setattr("hexlin.engines.coupled_modal.MODAL_ACCURACY_RTOL", 1e-17)
    H = fresh.transfer_matrix(F, **spec).H
    assert fresh.last_method == "solve"
    assert fresh.modal_error > 1e-17
    assert np.array_equal(H, exact)


def test_frequency_blocks_give_the_same_H(monkeypatch):
    system = couple(isolator(), panel_modal(40, residual=True))
    whole = {m: system.transfer_matrix(F, method=m).H for m in ("modal", "solve")}
    monkeypatch.setattr(coupling, "BLOCK_BYTES", 16 * 1000)
    assert len(system._blocks(len(F), 1000)) == len(F)
    for method, H in whole.items():
        blocked = system.transfer_matrix(F, method=method).H
        # one frequency a block: the poles far above it enter as their series instead
        assert row_error(blocked, H) < (1e-10 if method == "modal" else 1e-13)


def test_modal_blocks_are_long_where_few_poles_are_near():
    """The modal form's blocks cover the grid in order, each within its work bound (its
    frequencies times the poles it sums exactly) unless it is a single frequency; on a
    sorted grid the low blocks, below most poles, are the long ones; and the blocks of a
    shuffled grid give the same H, frequency by frequency."""
    from hexlin.engines.coupled_modal import FAST_POLE_RATIO, FAST_POLE_TERMS, MODAL_BLOCK_WORK

    system = couple(isolator(), panel_modal(200))
    f = np.logspace(-1, 3, 2000)
    H = system.transfer_matrix(f).H
    assert system.last_method == "modal"
    (terms,) = system._terms_cache.values()
    blocks = system._modal_blocks(f, terms, 10 ** 6)
    assert blocks[0].start == 0 and blocks[-1].stop == len(f)
    assert all(a.stop == b.start for a, b in zip(blocks, blocks[1:]))
    for block in blocks:
        n = block.stop - block.start
        near = np.sum(terms["speeds"] <= FAST_POLE_RATIO * 2 * np.pi * f[block].max())
        assert n == 1 or n * (near + FAST_POLE_TERMS) <= MODAL_BLOCK_WORK
    sizes = [b.stop - b.start for b in blocks]
    assert sizes[0] > 2 * sizes[-1]
    assert max(b.stop - b.start for b in system._modal_blocks(f, terms, 7)) <= 7  # memory
    shuffle = np.random.default_rng(3).permutation(len(f))
    assert row_error(system.transfer_matrix(f[shuffle]).H, H[shuffle]) < 1e-10


def test_a_long_grid_is_evaluated_in_bounded_memory(monkeypatch):
    import tracemalloc

    system = couple(isolator(), panel_modal(60))
    f = np.logspace(-1, 3, 50_000)
    system.transfer_matrix(f[:100])  # the eigendecomposition and the probes, cached
    monkeypatch.setattr(coupling, "BLOCK_BYTES", 2 ** 21)
    tracemalloc.start()
    H = system.transfer_matrix(f).H
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert system.last_method == "modal"
    kernel = 16 * len(f) * len(system._modal[0])  # one unblocked (frequency x pole) array
    assert peak < 3 * H.nbytes + 8 * coupling.BLOCK_BYTES < kernel


# --- sparse matrices and their reduction -----------------------------------------------

def test_the_sparse_panel_is_the_dense_panel():
    dense, sparse = panel_matrices(), panel_matrices(sparse=True)
    for key in ("M", "K"):
        assert scipy.sparse.issparse(sparse[key])
        scale = np.abs(dense[key]).max()
        assert np.abs(sparse[key].toarray() - dense[key]).max() <= 1e-15 * scale
    assert sparse["joints"] == dense["joints"] and sparse["instrument"] == dense["instrument"]


def test_small_sparse_matrices_are_the_dense_structure():
    p = panel_matrices(sparse=True)
    a = matrices(p["M"], p["K"], modal_damping=0.01, joints=p["joints"])
    b = matrices(p["M"].toarray(), p["K"].toarray(), modal_damping=0.01, joints=p["joints"])
    assert not a.sparse
    for key in ("M", "C", "K"):
        assert np.array_equal(getattr(a, key), getattr(b, key))


def sparse_chain(monkeypatch, n=600, **options):
    from hexlin.structure import matrix_structure as description

    monkeypatch.setattr(description, "MAX_DOF", 400)  # keep 600 DOFs sparse
    M, K = chain(n)
    return matrices(M, K, interface=[300, 301, 302, 303, 304, 305],
                    outputs={"a": 10, "b": 590}, **options), M, K


def test_the_lanczos_reduction_agrees_with_the_dense_eigenproblem(monkeypatch):
    structure, M, K = sparse_chain(monkeypatch, rayleigh=[0.5, 2e-5])
    assert structure.sparse
    with pytest.raises(ModelError, match="^structure: 600 DOFs as sparse matrices"):
        couple(isolator(), structure)
    reduced = reduce(structure, n_modes=40)
    w2, phi = scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=[0, 39])
    omega = np.sqrt(w2)
    assert np.allclose(np.diag(reduced.K), w2, rtol=1e-10, atol=0)
    zeta = (0.5 / omega + 2e-5 * omega) / 2  # Rayleigh damping, exact in the modes
    assert np.allclose(np.diag(reduced.C), 2 * zeta * omega, rtol=1e-9, atol=0)
    dense = modal(omega / (2 * np.pi), zeta, interface=phi[300:306], outputs=phi[[10, 590]],
                  output_names=["a", "b"])
    a = couple(isolator(), reduced).transfer_matrix(F, inputs=["payload_wrench",
                                                               "structure_force"]).H
    b = couple(isolator(), dense).transfer_matrix(F, inputs=["payload_wrench",
                                                             "structure_force"]).H
    assert row_error(a, b) < 1e-8


@pytest.mark.parametrize("slice_modes", [None, 40])
def test_spectrum_slices_find_every_mode_up_to_the_last(monkeypatch, slice_modes):
    """More modes than one Lanczos slice (3 slices, or 6 of 40 modes): the slices meet
    without a gap or a double (the dense eigenvalues, one by one)."""
    from hexlin.structure import reduction

    if slice_modes is not None:
        monkeypatch.setattr(reduction, "SLICE_MODES", slice_modes)
    structure, M, K = sparse_chain(monkeypatch, modal_damping=0.01)
    reduced = reduce(structure, n_modes=230)
    w2 = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True, subset_by_index=[0, 229])
    assert np.allclose(np.diag(reduced.K), w2, rtol=1e-10, atol=0)


def test_the_slice_boundaries_count_the_dense_eigenvalues(monkeypatch):
    """Each boundary's inertia count is the number of dense eigenvalues below it, every
    slice between two holds 1 to 1.5 slices' modes, the last has the modes wanted below."""
    from hexlin.structure import reduction

    monkeypatch.setattr(reduction, "SLICE_MODES", 30)
    M, K = chain()
    w2 = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)
    first = (w2[29] + w2[30]) / 2
    bounds, counts = reduction._boundaries(K.tocsc(), M.tocsc(), -1.0, w2[:30], first, 200,
                                           reduction._Pool(1))
    assert bounds[0] == first and bounds == sorted(bounds)
    assert counts == [int(np.sum(w2 < b)) for b in bounds]
    assert all(1 <= b - a <= 45 for a, b in zip(counts, counts[1:]))
    assert counts[-2] < 200 <= counts[-1]


def test_the_slices_in_processes_are_the_slices_in_this_process(monkeypatch):
    from hexlin.structure import reduction

    monkeypatch.setattr(reduction, "SLICE_MODES", 40)
    M, K = chain()
    a = reduction.lowest_modes(M, K, n_modes=120, workers=1)
    b = reduction.lowest_modes(M, K, n_modes=120, workers=2)
    assert np.allclose(a[0], b[0], rtol=1e-10, atol=0)  # ARPACK starts at random
    assert np.allclose(np.abs(a[1].T @ M @ b[1]), np.eye(120), atol=1e-8)


def test_a_slice_that_misses_a_mode_is_refused(monkeypatch):
    """A Lanczos run that loses the mode nearest its shift (rerun with more modes, lost
    again): its slice found one mode fewer than the inertia counts, and says so."""
    from hexlin.structure import reduction

    nearest = reduction._nearest

    def losing(K, M, sigma, lu, k):
        mu, phi = nearest(K, M, sigma, lu, k)
        keep = np.arange(len(mu)) != np.argmin(np.abs(mu - sigma))
        return (mu[keep], phi[:, keep]) if sigma > 0 else (mu, phi)

    monkeypatch.setattr(reduction, "_nearest", losing)
    monkeypatch.setattr(reduction, "SLICE_MODES", 20)
    M, K = chain()
    with pytest.raises(ModelError, match=r"^reduce: the spectrum slice [0-9.]+-[0-9.]+ Hz "
                                         r"found (\d+) modes, the inertia counts (?!\1)\d+;"):
        reduction.lowest_modes(M, K, n_modes=50, workers=1)


def test_a_band_needs_the_modes_counted_by_the_inertia(monkeypatch):
    structure, M, K = sparse_chain(monkeypatch, modal_damping=0.02)
    w2 = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)
    f = np.sqrt(w2) / (2 * np.pi)
    top = float(f[25] / 1.5 * 0.999)
    reduced = reduce(structure, band_top_hz=top)
    assert reduced.n == modes_for_band(f, top)
    assert np.allclose(np.diag(reduced.C) / (2 * np.sqrt(np.diag(reduced.K))), 0.02)


def test_the_panel_reduced_by_lanczos_agrees_with_its_dense_modes():
    """The grillage is stiff and light at its rotations: the dense eigh's own residual is
    1e-6 at the lowest mode, the shift-invert one's 1e-9; they agree to the former."""
    p = panel_matrices(sparse=True)
    structure = matrices(p["M"], p["K"], modal_damping=0.01, joints=p["joints"],
                         outputs={f"instrument_{c}": d for c, d in zip("xyz", p["instrument"])})
    reduced = reduce(structure, n_modes=30)
    dense = panel_modal(30)
    assert np.allclose(np.diag(reduced.K), np.diag(dense.K), rtol=1e-5, atol=0)
    assert np.allclose(np.diag(reduced.C), np.diag(dense.C), rtol=1e-5, atol=0)


def test_a_residual_reduction_is_the_panel_examples_residual():
    reduced = reduce(panel(), n_modes=20, residual=True)
    dense = panel_modal(20, residual=True)
    scale = np.abs(dense.residual).max()
    assert np.abs(reduced.residual - dense.residual).max() < 1e-4 * scale


def test_a_craig_bampton_form_with_every_mode_is_the_matrices():
    full = matrices(*(panel_matrices()[k] for k in ("M", "K")), rayleigh=[1.0, 2e-6],
                    joints=panel_matrices()["joints"],
                    outputs={"instrument_x": panel_matrices()["instrument"][0]})
    inner = full.n - 36 - 1
    cb = reduce(full, n_modes=inner, craig_bampton=True)
    assert cb.n == full.n
    a = couple(isolator(), cb).transfer_matrix(F[::10], method="solve").H
    b = couple(isolator(), full).transfer_matrix(F[::10], method="solve").H
    assert row_error(a, b) < 1e-8
    errors = []
    for n_modes in (20, 60, 120):
        few = reduce(full, n_modes=n_modes, craig_bampton=True)
        assert few.n == 37 + n_modes
        c = couple(isolator(), few).transfer_matrix(F[::10], method="solve").H
        errors.append(row_error(c, b))
    assert errors[2] < errors[1] < errors[0]  # truncated interior modes: converging


def test_sparse_npz_files_and_a_reduce_table(tmp_path, monkeypatch):
    structure, M, K = sparse_chain(monkeypatch, modal_damping=0.01)
    scipy.sparse.save_npz(tmp_path / "m.npz", M)
    scipy.sparse.save_npz(tmp_path / "k.npz", K.tocsc())
    one = {f"{key}_{m}": getattr(X, m) for key, X in (("M", M), ("K", K))
           for m in ("data", "indices", "indptr")}
    one.update(M_shape=np.array(M.shape), K_shape=np.array(K.shape))
    np.savez(tmp_path / "both.npz", **one)
    common = ('kind = "matrices"\nmodal_damping = 0.01\ninterface = [300, 301, 302, 303, '
              '304, 305]\noutputs = { a = 10, b = 590 }\nreduce = { modes = 12 }\n')
    (tmp_path / "two.toml").write_text(f'[structure]\nM = "m.npz"\nK = "k.npz"\n{common}')
    (tmp_path / "one.toml").write_text(f'[structure]\nfile = "both.npz"\n{common}')
    want = reduce(structure, n_modes=12)
    for name in ("one", "two"):
        got = load_structure(tmp_path / f"{name}.toml")
        assert got.kind == "modal" and got.n == 12
        assert np.allclose(np.diag(got.K), np.diag(want.K), rtol=1e-12)
        assert np.allclose(np.abs(got.shapes["interface"]), np.abs(want.shapes["interface"]),
                           rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("change, message", [
    (lambda M, K: (M, K[:, :-1]), "^structure.K: must be 600 x 600 like M"),
    (lambda M, K: (M, K + scipy.sparse.csr_array(([1.0], ([0], [5])), shape=K.shape)),
     r"^structure.K: must be symmetric; K\[0,5\]"),
    (lambda M, K: (M - scipy.sparse.diags_array(np.r_[1.0, np.zeros(599)]), K),
     r"^structure.M: must be positive definite \(every DOF needs mass\); diagonal entry "
     r"M\[0,0\]"),
    (lambda M, K: (M, K.astype(complex)), "^structure.K: must be real"),
])
def test_bad_sparse_matrices_are_refused_naming_the_field(monkeypatch, change, message):
    from hexlin.structure import matrix_structure as description

    monkeypatch.setattr(description, "MAX_DOF", 400)
    M, K = chain()
    M, K = change(M, K)
    with pytest.raises(ModelError, match=message):
        matrices(M, K, interface=list(range(6)))


def test_an_indefinite_sparse_stiffness_is_found_by_the_factorisation(monkeypatch):
    from hexlin.structure import matrix_structure as description

    monkeypatch.setattr(description, "MAX_DOF", 400)
    M, K = chain()
    K = K - 0.5 * scipy.sparse.diags_array(K.diagonal() * (np.arange(600) == 7))
    K = K - scipy.sparse.csr_array(([3e6, 3e6], ([7, 8], [8, 7])), shape=K.shape)
    structure = matrices(M, K, interface=list(range(6)))
    with pytest.raises(ModelError, match="^structure.K: must be positive semi-definite; 1 "):
        reduce(structure, n_modes=10)


# --- OP4 sparse records ----------------------------------------------------------------

def test_op4_sparse_records_read_as_sparse_arrays_are_the_dense_ones(tmp_path):
    import hexlin.io.op4 as op4
    import importlib.util
    import pathlib

    here = pathlib.Path(__file__).parent / "data"
    spec = importlib.util.spec_from_file_location("make_op4", here / "make_op4.py")
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    p = panel_matrices()
    for options in ({"sparse": True}, {"sparse": True, "bigmat": True}, {}):
        path = tmp_path / "panel.op4"
        path.write_bytes(make.binary_op4({"MAA": p["M"], "KAA": p["K"]}, **options))
        dense, sparse = op4.read_op4(path), op4.read_op4(path, sparse=True)
        for name in ("MAA", "KAA"):
            assert scipy.sparse.issparse(sparse[name])
            assert np.array_equal(sparse[name].toarray(), dense[name])
    for name in ("panel_sparse.op4", "panel_bigmat.op4"):
        dense, sparse = op4.read_op4(here / name), op4.read_op4(here / name, sparse=True)
        for key in dense:
            assert np.array_equal(sparse[key].toarray(), dense[key])
    # a structure file with a reduce table reads its OP4 sparse, and reduces it
    path = tmp_path / "panel.op4"
    path.write_bytes(make.binary_op4({"MAA": p["M"], "KAA": p["K"]}, sparse=True))
    joints = ", ".join("[" + ", ".join(map(str, j)) + "]" for j in p["joints"])
    (tmp_path / "panel.toml").write_text(
        f'[structure]\nkind = "matrices"\nfile = "panel.op4"\nmodal_damping = 0.01\n'
        f"joints = [{joints}]\nreduce = {{ modes = 20, residual = true }}\n")
    got = load_structure(tmp_path / "panel.toml")
    want = reduce(panel(), n_modes=20, residual=True)
    assert got.kind == "modal" and got.residual is not None
    assert np.allclose(np.diag(got.K), np.diag(want.K), rtol=1e-12)


def test_a_reduce_table_is_checked(tmp_path):
    np.savez(tmp_path / "m.npz", M=np.eye(6), K=np.eye(6))
    base = '[structure]\nkind = "matrices"\nfile = "m.npz"\ninterface = [0, 1, 2, 3, 4, 5]\n'
    for extra, message in (("reduce = 3\n", "^structure.reduce: must be a table"),
                           ("reduce = { nodes = 3 }\n", r"^structure.reduce.nodes: unknown key"),
                           ("reduce = { modes = 2, residual = 1 }\n",
                            "^structure.reduce.residual: must be true or false"),
                           ("reduce = { }\n", "^reduce: give n_modes or band_top_hz"),
                           ("reduce = { band_top_hz = -1.0 }\n",
                            r"^reduce.band_top_hz: must be a finite number > 0")):
        (tmp_path / "s.toml").write_text(base + extra)
        with pytest.raises(ModelError, match=message):
            load_structure(tmp_path / "s.toml")
