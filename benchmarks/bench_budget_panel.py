"""A single budget on the example panel with the shipped wheel: time and ``budget.json`` size.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_budget_panel.py

For the 60-mode panel and for ``write_panel``'s default modal file (43 modes with the
residual flexibility), the shipped wheel sources and a mask at the instrument, 10-1000 Hz,
through the command line's code (``hexlin.cli.budget.run`` with ``--no-plot``):

- the run's time, and the time of the lines alone (``spectra.waterfall``: the line
  wrenches projected on the modes of the coupled state space, batched over speeds and
  lines) against the baseline of the same lines through one coupled
  ``transfer_matrix`` call on every line frequency and ``einsum`` (its own modal form
  where that passes the probes against the solve, else the batched solve; with a
  residual the waterfall takes the same path), with the path taken and the modal
  form's measured error (before the condensed form of a residual: 1.9e-8, solved);
- the size of the compact ``budget.json`` (default) and of ``budget.npz`` beside it,
  against ``--full`` (every array inline).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import best_of  # noqa: E402

from hexlin.budget import core, example_path, spectra  # noqa: E402
from hexlin.budget.sources import load_sources  # noqa: E402
from hexlin.cli.budget import run  # noqa: E402
from hexlin.description.geometry import preset  # noqa: E402
from hexlin.engines import linearize  # noqa: E402
from hexlin.engines.coupled import MODAL_ACCURACY_RTOL  # noqa: E402
from hexlin.structure.examples import write_panel  # noqa: E402

REQUIREMENT = ('[masks.structure_instrument_z_acceleration]\nkind = "amplitude"\n'
               'points = [[1.0, 2e-3], [1000.0, 2e-3]]\n')


def case(folder, label, structure):
    sources = example_path("wheel_sources.toml")
    args = ["hexapod2", "--sources", str(sources), "--requirement",
            str(folder / "req.toml"), "--base", str(structure), "--band", "10", "1000",
            "--no-plot", "--out"]
    start, cpu = time.perf_counter(), time.process_time()
    run(args + [str(folder / f"{label}-compact")])
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    run(args + [str(folder / f"{label}-full"), "--full"])
    size = (folder / f"{label}-compact" / "budget.json").stat().st_size
    npz = (folder / f"{label}-compact" / "budget.npz").stat().st_size
    full = (folder / f"{label}-full" / "budget.json").stat().st_size
    plant = core.on_structure(linearize(preset("hexapod2")), structure)
    wheel = load_sources(sources)[0]
    speeds = core.crossing_speeds(wheel, core.plant_modes(plant).frequencies_hz)
    t_lines = best_of(lambda: spectra.waterfall(plant, wheel, speeds), repeat=3)
    f = wheel.line_frequencies_hz(speeds)
    unit = np.array([line.wrench for line in wheel.lines])
    omega2 = (speeds * (2 * np.pi / 60)) ** 2
    t0 = time.perf_counter()
    H = spectra.transfer_on(plant, f)
    exact = np.abs(spectra.line_response(H, omega2[:, None, None] * unit[None]))
    t_exact = time.perf_counter() - t0
    amp = spectra.waterfall(plant, wheel, speeds)[1]
    err = np.max(np.abs(amp - exact)) / np.max(exact)
    print(f"{label}: budget (CLI, --no-plot) {elapsed:.2f} s ({cpu:.2f} s CPU: the machine is "
          f"shared); budget.json {size / 1e6:.3f} MB "
          f"(+ budget.npz {npz / 1e6:.2f} MB) against --full {full / 1e6:.1f} MB "
          f"({full / size:.0f}x smaller)")
    print(f"  lines ({len(speeds)} speeds x {len(wheel.lines)} lines): spectra.waterfall "
          f"{t_lines:.3f} s, coupled transfer_matrix on every line frequency {t_exact:.2f} s "
          f"({t_exact / t_lines:.1f}x; max relative difference {err:.1e}); the coupled "
          f"H took the {plant.last_method} path (modal form against the solve at the "
          f"probes: {plant.modal_error:.1e}, accepted below {MODAL_ACCURACY_RTOL:.0e})")


def against_the_pencil(folder, structure):
    """``budget()`` on the residual file with its condensed modal form against the same
    run with the descriptor pencil's form (the path before it: its partial fractions fail
    the probes, the lines are solved), CPU time and the largest difference of the margins
    and band RMS values."""
    from hexlin.budget import budget
    from hexlin.engines.coupled_pencil import _Realisation

    def run():
        start = time.process_time()
        b = budget("hexapod2", example_path("wheel_sources.toml"),
                   requirement=folder / "req.toml", band_hz=(10, 1000), base=structure)
        r = b.results[0]
        return (time.process_time() - start,
                {k: v["worst_margin_db"] for k, v in r.margins.items()}, r.band_rms)
    condensed = run()
    kept = _Realisation._condensed_joint_state_space
    _Realisation._condensed_joint_state_space = lambda self: None
    try:
        pencil = run()
    finally:
        _Realisation._condensed_joint_state_space = kept
    margin = max(abs(condensed[1][k] - pencil[1][k]) for k in condensed[1])
    rms = max(abs(condensed[2][k] / pencil[2][k] - 1) for k in condensed[2])
    print(f"  budget() CPU: condensed modal form {condensed[0]:.2f} s, descriptor pencil's form "
          f"(solved) {pencil[0]:.2f} s ({pencil[0] / condensed[0]:.1f}x); margins differ by "
          f"{margin:.1e} dB, band RMS by {rms:.1e} relative")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "req.toml").write_text(REQUIREMENT)
        sixty = write_panel(folder / "sixty", n_modes=60, residual=False)["modal"]
        default = write_panel(folder / "default")["modal"]
        case(folder, "60-mode panel", sixty)
        case(folder, "default panel file (43 modes + residual)", default)
        against_the_pencil(folder, default)


if __name__ == "__main__":
    main()
