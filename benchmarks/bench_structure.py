"""Time the isolator on a flexible structure against the rigid-base H, in the same run.

A 984-DOF aluminium grillage (:mod:`hexlin.structure.examples`, 16 x 10 grid nodes and
the six base-joint nodes) reduced to its lowest 60 modes, under Hexapod 2 with a
per-joint interface (36 interface DOFs: six per base joint), 1000 frequencies. Prints
the coupled H (payload wrench -> instrument acceleration, and -> base wrench) against
the rigid-base 6 x 6 H of the same model (the target is a ratio <= 10; both with their
eigendecomposition cached, and both first calls with their eigendecompositions), the batched
solve of the coupled dynamic stiffness (``method="solve"``), and the same
coupling with the structure given as its receptance FRFs (frequency-based
substructuring, one batched solve over the grid).

At FE size (issue 25): the same grillage on a 70 x 48 grid, 20,184 DOF as sparse
matrices, reduced to its lowest 1,000 modes by shift-invert Lanczos in slices
(:func:`hexlin.structure.reduce`), coupled at the 36 joint DOFs: the reduction's time,
the coupled H on 1000 frequencies (modal form, accepted by its measured accuracy)
against the rigid-base H and against the row-receptance solve, and 10^5 frequencies
with their peak memory (tracemalloc and the process's maximum resident size).

The reduction's wall and CPU time (this process's and its worker processes'), and with
``--baseline TREE`` the same reduction by the hexlin of another checkout (say main's) in
a subprocess just before, its eigenvalues compared.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_structure.py`` (``--fe`` for the
FE-size part only, ``--small`` for the 60-mode part only, ``--baseline /path/to/tree``,
``--reduction-only`` to stop after the FE-size reduction)
"""

import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

from timing import best_of


def main():
    import hexlin
    from hexlin.structure import couple, frf
    from hexlin.structure.examples import panel_matrices, panel_modal

    f = np.logspace(-1, 3, 1000)
    dof = panel_matrices(divisions=(16, 10))["M"].shape[0]
    start = time.perf_counter()
    modes = panel_modal(60, 0.01, divisions=(16, 10))
    t_reduce = time.perf_counter() - start
    band = modes.to_dict()["frequencies_hz"]
    print(f"structure: {dof} DOF reduced to {modes.n} modes ({band[0]:.1f}"
          f"-{band[-1]:.0f} Hz) in {t_reduce * 1e3:.0f} ms; "
          f"36 interface DOFs (six per base joint)")
    # the structure's receptance at its joints and instrument, for the FRF coupling
    Phi = np.vstack([modes.shapes["joints"], modes.shapes["outputs"]])
    s = 2j * np.pi * f[:, None]
    w2, c = np.diag(modes.K), np.diag(modes.C)
    H = np.einsum("im,fm,jm->fij", Phi, 1 / (s ** 2 + c * s + w2), Phi)
    as_frf = frf(f, H, joints=[list(range(6 * i, 6 * i + 6)) for i in range(6)],
                 outputs={"instrument_x": 36, "instrument_y": 37, "instrument_z": 38})
    for bc in ("pin-slider", "pin-pin"):
        def first_calls():
            """First H of a fresh rigid-base model and of a fresh coupled system."""
            fresh = hexlin.linearize(hexlin.preset("hexapod2").with_bc(bc))
            start = time.perf_counter()
            fresh.transfer_matrix(f)  # with the model's eigendecomposition
            middle = time.perf_counter()
            couple(fresh, modes).transfer_matrix(f, outputs="structure_acceleration")
            return middle - start, time.perf_counter() - middle
        t_rigid_first, t_first = np.min([first_calls() for _ in range(5)], axis=0)
        model = hexlin.linearize(hexlin.preset("hexapod2").with_bc(bc))
        model.transfer_matrix(f)  # the eigendecomposition is cached per model
        t_rigid = best_of(lambda: model.transfer_matrix(f))
        system = couple(model, modes)
        system.transfer_matrix(f, outputs="structure_acceleration")
        t_acc = best_of(lambda: system.transfer_matrix(f, outputs="structure_acceleration"))
        t_wrench = best_of(lambda: system.transfer_matrix(f, outputs="base_wrench"))
        t_solve = best_of(lambda: system.transfer_matrix(f, outputs="structure_acceleration",
                                                         method="solve"), 3)
        by_frf = couple(model, as_frf)
        t_frf = best_of(lambda: by_frf.transfer_matrix(f, outputs="structure_acceleration"), 3)
        a = system.transfer_matrix(f, outputs="structure_acceleration", method="solve").H
        b = by_frf.transfer_matrix(f, outputs="structure_acceleration").H
        c = system.transfer_matrix(f, outputs="structure_acceleration").H

        def err(x):
            return (np.abs(a - x).max(axis=(1, 2)) / np.abs(a).max(axis=(1, 2))).max()
        print(f"hexapod2 {bc}, 1000 frequencies: rigid-base 6x6 H {t_rigid * 1e3:.2f} ms; "
              f"coupled H (60 modes, 36 interface DOFs), payload wrench -> instrument "
              f"acceleration {t_acc * 1e3:.2f} ms (ratio {t_acc / t_rigid:.1f}x; first calls, "
              f"with the eigendecompositions: coupled {t_first * 1e3:.1f} ms against rigid-base "
              f"{t_rigid_first * 1e3:.2f} ms, ratio {t_first / t_rigid_first:.1f}x), "
              f"-> base wrench "
              f"{t_wrench * 1e3:.2f} ms (ratio {t_wrench / t_rigid:.1f}x); method='solve' "
              f"{t_solve * 1e3:.0f} ms (modal agrees to {err(c):.1e}); from FRFs "
              f"(substructuring, one batched solve) {t_frf * 1e3:.0f} ms (agrees to "
              f"{err(b):.1e})")


def cpu_seconds() -> tuple:
    """CPU time of this process and of its finished (waited-for) child processes."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time(), children.ru_utime + children.ru_stime


def timed_reduction(structure, n_modes):
    """``(modes, wall s, CPU s)`` of :func:`hexlin.structure.reduce`, the CPU time this
    process's and its workers' (a pair)."""
    from hexlin.structure import reduce

    start, cpu = time.perf_counter(), cpu_seconds()
    modes = reduce(structure, n_modes=n_modes)
    return modes, time.perf_counter() - start, np.subtract(cpu_seconds(), cpu).tolist()


def panel_structure(divisions):
    """The FE-size panel as a sparse matrices structure, and its assembly's time."""
    from hexlin.structure import matrices
    from hexlin.structure.examples import panel_matrices

    start = time.perf_counter()
    p = panel_matrices(divisions=divisions, sparse=True)
    structure = matrices(p["M"], p["K"], modal_damping=0.01, joints=p["joints"],
                         outputs={f"instrument_{c}": d for c, d in zip("xyz", p["instrument"])})
    return structure, p["K"].nnz, time.perf_counter() - start


def baseline_reduction(tree, divisions, n_modes):
    """The same reduction by the hexlin in ``tree`` (a subprocess): its wall and CPU time
    and its modes' frequencies."""
    with tempfile.TemporaryDirectory() as folder:
        out = pathlib.Path(folder) / "baseline.npy"
        here = str(pathlib.Path(__file__).resolve().parent)
        code = (f"import sys, json, numpy as np; sys.path.insert(0, {here!r}); "
                "from bench_structure import panel_structure, timed_reduction; "
                "import hexlin; print(hexlin.__file__); "
                f"s, _, _ = panel_structure({tuple(divisions)!r}); "
                f"m, wall, cpu = timed_reduction(s, {n_modes}); "
                f"np.save({str(out)!r}, np.diag(m.K)); print(json.dumps([wall, cpu]))")
        env = dict(os.environ, PYTHONPATH=str(tree))
        result = subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=tree,
                                capture_output=True, text=True)  # cwd: its hexlin first
        lines = result.stdout.strip().splitlines()
        if not lines[0].startswith(str(pathlib.Path(tree).resolve())):
            raise RuntimeError(f"the baseline imported {lines[0]}, not the hexlin in {tree}")
        wall, cpu = json.loads(lines[-1])
        return wall, cpu, np.load(out)


def fe_size(divisions=(70, 48), n_modes=1000, baseline=None, reduction_only=False):
    """The FE-size benchmark (see the module docstring)."""
    import hexlin
    from hexlin.structure import couple

    structure, nnz, t_assemble = panel_structure(divisions)
    if baseline is not None:
        wall_0, cpu_0, w2_0 = baseline_reduction(baseline, divisions, n_modes)
    modes, t_reduce, cpu = timed_reduction(structure, n_modes)
    band = np.sqrt(np.diag(modes.K)) / (2 * np.pi)
    print(f"FE size: {structure.n} DOF sparse ({nnz} stiffness entries, assembled in "
          f"{t_assemble:.1f} s), reduced to {modes.n} modes ({band[0]:.1f}-{band[-1]:.0f} Hz) "
          f"in {t_reduce:.1f} s wall, {sum(cpu):.1f} s CPU ({cpu[0]:.1f} s this process, "
          f"{cpu[1]:.1f} s its workers: on {os.cpu_count()} free cores about "
          f"{cpu[0] + cpu[1] / os.cpu_count():.1f} s) (target < 60 s); 36 interface DOFs",
          flush=True)
    if baseline is not None:
        agree = np.abs(np.diag(modes.K) / w2_0 - 1).max()
        print(f"  baseline {baseline} just before: {wall_0:.1f} s wall, {sum(cpu_0):.1f} s CPU "
              f"({cpu_0[0]:.1f} s this process, {cpu_0[1]:.1f} s workers); ratios "
              f"{t_reduce / wall_0:.2f} (wall), {sum(cpu) / sum(cpu_0):.2f} (CPU); the "
              f"eigenvalues agree to {agree:.1e} (relative)", flush=True)
    if reduction_only:
        return
    f = np.logspace(-1, 3, 1000)
    model = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    model.transfer_matrix(f)
    t_rigid = best_of(lambda: model.transfer_matrix(f))
    system = couple(model, modes)
    start = time.perf_counter()
    system.transfer_matrix(f, outputs="structure_acceleration")
    t_first = time.perf_counter() - start
    print(f"  first coupled call (eigendecomposition of {len(system._modal[0])} poles and the "
          f"probes): {t_first:.1f} s, method {system.last_method}, measured error "
          f"{system.modal_error:.1e}", flush=True)
    for outputs in ("structure_acceleration", "base_wrench"):
        t = best_of(lambda: system.transfer_matrix(f, outputs=outputs), 5)
        H = system.transfer_matrix(f, outputs=outputs).H
        method, error = system.last_method, system.modal_error
        t_solve = best_of(lambda: system.transfer_matrix(f, outputs=outputs,
                                                         method="solve"), 1)
        exact = system.transfer_matrix(f, outputs=outputs, method="solve").H
        agree = (np.abs(H - exact).max(axis=2) / np.abs(exact).max(axis=2)).max()
        print(f"  1000 frequencies, payload wrench -> {outputs}: {t * 1e3:.1f} ms ({method}, "
              f"probe error {error:.1e}) against the rigid-base 6x6 H {t_rigid * 1e3:.2f} ms: "
              f"ratio {t / t_rigid:.1f}x (target <= 20x); row-receptance solve "
              f"{t_solve * 1e3:.0f} ms ({t_solve / t:.0f}x the modal form; they agree to "
              f"{agree:.1e})", flush=True)
    long = np.logspace(-1, 3, 100_000)
    tracemalloc.start()
    start = time.perf_counter()
    H = system.transfer_matrix(long, outputs="structure_acceleration").H
    t_long = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20
    print(f"  10^5 frequencies: {t_long:.1f} s ({system.last_method}), H {H.nbytes / 2 ** 20:.0f} "
          f"MiB, peak traced memory of the call {peak / 2 ** 30:.2f} GiB, the process's maximum "
          f"resident size {rss:.2f} GiB (target < 4 GB)", flush=True)


if __name__ == "__main__":
    if "--fe" not in sys.argv:
        main()
    if "--small" not in sys.argv:
        tree = sys.argv[sys.argv.index("--baseline") + 1] if "--baseline" in sys.argv else None
        fe_size(baseline=tree, reduction_only="--reduction-only" in sys.argv)
