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

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_structure.py``
"""

import time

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

if __name__ == "__main__":
    main()
