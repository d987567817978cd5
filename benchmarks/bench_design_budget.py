"""A design study judged by the budget on the example panel, against ``budget()`` per design.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_design_budget.py [--designs 10000]
        [--workers 2] [--check 40]

Designs of Hexapod 2 (strut k and c, strut masses, BC, gamma and beta) on the 60-mode
example panel with the shipped wheel sources and a mask at the instrument, 10-1000 Hz:
the whole evaluation (``hexlin.design.evaluate`` with ``budget=``, on a process pool),
then, on a sample of ``--check`` designs, ``hexlin.budget.budget`` run on each design
alone (the baseline: what a user's loop over designs would do): its time per design and
the largest difference of ``margin_db``; and, on ``--solve`` designs, the coupled H at
each design's line frequencies by the interface-size solve batched over frequency against
its modal form (why the study does not batch designs through the solve).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hexlin.budget import budget, example_path  # noqa: E402
from hexlin.design import evaluate  # noqa: E402
from hexlin.design.batch import build, design_base  # noqa: E402
from hexlin.design.budget_metrics import budget_options  # noqa: E402
from hexlin.engines import linearize  # noqa: E402
from hexlin.structure.examples import panel_modal  # noqa: E402

BAND = (10.0, 1000.0)
REQUIREMENT = {"name": "instrument", "masks": {"structure_instrument_z_acceleration": {
    "kind": "amplitude", "points": [[1.0, 2e-3], [1000.0, 2e-3]]}}}


def designs(n, seed=0):
    """Random designs: strut k, c, masses, BC and two geometry parameters."""
    rng = np.random.default_rng(seed)
    return {"strut.k": np.exp(rng.uniform(np.log(2e3), np.log(2e4), n)),
            "strut.c": rng.uniform(1.0, 20.0, n),
            "strut.m_t": rng.uniform(0.01, 0.1, n), "strut.m_b": rng.uniform(0.01, 0.1, n),
            "hexapod.gamma": rng.uniform(1.3, 1.8, n), "hexapod.beta": rng.uniform(1.3, 1.8, n),
            "bc": rng.choice(["pin-slider", "pin-pin"], n).astype(object)}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--designs", type=int, default=10000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--check", type=int, default=40)
    parser.add_argument("--chunk", type=int, default=100)
    parser.add_argument("--solve", type=int, default=3,
                        help="designs timed through the interface-size solve")
    args = parser.parse_args()
    structure = panel_modal(60)
    sources = example_path("wheel_sources.toml")
    options = budget_options(sources, REQUIREMENT, base=structure, band_hz=BAND)
    params = designs(args.designs)
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
        table = evaluate("hexapod2", params, budget=options, executor=pool,
                         chunk_size=args.chunk)
    study = time.perf_counter() - start
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = usage.ru_utime + usage.ru_stime  # the workers' CPU time (the machine is shared)
    valid = int(np.sum(table["valid"]))
    print(f"{args.designs} designs on the 60-mode panel, {args.workers} workers: "
          f"{study:.1f} s wall ({args.designs / study:.1f} designs/s), workers' CPU "
          f"{cpu:.1f} s ({cpu / args.designs * 1e3:.0f} ms per design: "
          f"{cpu / args.workers / 60 * 10000 / args.designs:.1f} min for 10,000 designs on "
          f"{args.workers} idle cores), {valid} valid, "
          f"{int(np.sum(table['verdict'] == 'pass'))} pass")
    base = design_base("hexapod2")
    rows = np.flatnonzero(table["valid"])[:args.check]
    worst, spent, cpu0 = 0.0, 0.0, time.process_time()
    for i in rows:
        row = {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in params.items()}
        t0 = time.perf_counter()
        lm = linearize(build(base, row))
        b = budget(lm, sources, requirement=REQUIREMENT, band_hz=BAND, base=structure)
        spent += time.perf_counter() - t0
        margin = min(e["worst_margin_db"] for e in b.results[0].margins.values())
        worst = max(worst, abs(margin - table["margin_db"][i]))
    per = spent / max(len(rows), 1)
    per_cpu = (time.process_time() - cpu0) / max(len(rows), 1)
    print(f"budget() per design alone: {per_cpu * 1e3:.0f} ms CPU; the study's "
          f"{cpu / args.designs * 1e3:.0f} ms CPU per design is "
          f"{per_cpu / (cpu / args.designs):.1f}x less")
    print(f"budget() per design alone (the baseline): {per:.3f} s; {args.designs} designs "
          f"that way: {per * args.designs:.0f} s serial; the study: "
          f"{per * args.designs / study:.1f}x faster with {args.workers} workers")
    print(f"largest |margin_db - budget() margin| over {len(rows)} designs: {worst:.2e} dB")
    interface_solve(base, params, rows[:args.solve], structure, sources)


def interface_solve(base, params, rows, structure, sources):
    """What a batch over designs by one interface-size solve per frequency would cost
    at least: each design's coupled H at its own in-band line frequencies (its sweep and
    its resonance crossings, which the margins must see to equal ``budget()``) by the
    batched solve over frequency at the interface and output rows (``method="solve"``),
    against the modal form the per-design path takes (``method="auto"``), CPU per
    design. The structure's receptance at the rows is a small part of the solve (the
    share that designs on one grid could have in common)."""
    from hexlin.budget import core
    from hexlin.budget.sources import load_sources

    wheel = load_sources(sources)[0]
    solve = modal = 0.0
    n_f = 0
    for i in rows:
        row = {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in params.items()}
        plant = core.on_structure(linearize(build(base, row)), structure)
        f = np.unique(wheel.line_frequencies_hz(core.crossing_speeds(
            wheel, core.plant_modes(plant).frequencies_hz)))
        f = f[(f >= BAND[0]) & (f <= BAND[1])]
        n_f += len(f)
        t0 = time.process_time()
        plant.transfer_matrix(f)
        t1 = time.process_time()
        plant.transfer_matrix(f, method="solve")
        t2 = time.process_time()
        modal += t1 - t0
        solve += t2 - t1
    n = max(len(rows), 1)
    print(f"coupled H at each design's {n_f / n:.0f} in-band line frequencies, CPU per design "
          f"over {len(rows)} designs: interface-size solve batched over frequency "
          f"{solve / n * 1e3:.0f} ms, modal form {modal / n * 1e3:.1f} ms "
          f"({solve / max(modal, 1e-12):.0f}x)")


if __name__ == "__main__":
    main()
