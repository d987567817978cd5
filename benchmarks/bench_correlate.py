"""Model updating (hexlin.correlate.update) against serial ``linearize`` loops, same run;
the budget's uncertainty samples through the batched engine against one ``linearize``
per sample.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_correlate.py [--points 400] [--samples 200]

Updates 20 parameters of Hexapod 2 (k and c of every link, the payload's mass and
principal inertias, the strut pieces' masses and inertias) from two 6x6 tests of a
built article with 1 % noise: a dynamometer test (payload wrench to base wrench) and a
compliance test (payload wrench to payload motion), ``--points`` frequencies each.
Prints the time of one central-difference Jacobian by the batched engine and by a
Python loop of ``linearize`` + ``transfer_matrix`` over the same 41 designs, their
ratio, the time of the whole update and the recovered parameters in standard
deviations from the truth; the same update with the paired modes' frequencies
(``modes=True``). Then ``budget_uncertainty`` of ``--samples`` samples of k, c and the
payload mass of Hexapod 2 (the example wheel sources and all example sources, 2000
points over 1-1000 Hz): the samples' models through the batched engine against one
``linearize`` per sample, the models and their H on the budget's grid alone, and the
whole budgets with the largest difference of their band RMS percentiles.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import best_of  # noqa: E402

from hexlin.budget import example_path  # noqa: E402
from hexlin.budget.core import budget, frequency_grid  # noqa: E402
from hexlin.budget.uncertainty import budget_uncertainty, sample_models  # noqa: E402
from hexlin.correlate import predict, update  # noqa: E402
from hexlin.design.batch import build, design_base  # noqa: E402
from hexlin.engines import linearize  # noqa: E402
from hexlin.results import FrequencyResponse  # noqa: E402

NAMES = ([f"link{i}.k" for i in range(1, 7)] + [f"link{i}.c" for i in range(1, 7)]
         + ["payload.mass", "payload.Ixx", "payload.Iyy", "payload.Izz", "strut.m_t",
            "strut.m_b", "strut.I_t", "strut.I_b"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=400)
    parser.add_argument("--samples", type=int, default=200)
    args = parser.parse_args()
    base = design_base("hexapod2")
    rng = np.random.default_rng(0)
    start = np.array([5000.0] * 6 + [7.2] * 6 + [25.0, 0.7608, 0.7608, 0.48, 0.6, 0.4,
                                                  0.0025, 0.0019])
    truth = start * (1 + 0.05 * rng.uniform(-1, 1, len(start)))
    built = linearize(build(base, dict(zip(NAMES, truth))))
    f = np.geomspace(0.5, 50, args.points)
    tests = []
    for label, outputs in (("dynamometer", "base_wrench"), ("compliance", "payload_motion")):
        fr = built.transfer_matrix(f, inputs="payload_wrench", outputs=outputs)
        noise = 0.01 * (rng.standard_normal(fr.H.shape) + 1j * rng.standard_normal(fr.H.shape))
        tests.append(FrequencyResponse(f, fr.H * (1 + noise), label=label, inputs=fr.inputs,
                                       outputs=fr.outputs))
    p = len(NAMES)
    designs = np.vstack([start] + [start * (1 + 1e-4 * e) for e in np.eye(p)]
                        + [start * (1 - 1e-4 * e) for e in np.eye(p)])

    def batched():
        predict(base, NAMES, designs, tests)

    def serial():
        for x in designs:
            model = linearize(build(base, dict(zip(NAMES, x))))
            for t in tests:
                model.transfer_matrix(f, inputs=list(t.inputs), outputs=list(t.outputs))

    batched()
    t_batch, t_serial = best_of(batched, 3), best_of(serial, 1)
    print(f"one Jacobian ({len(designs)} designs, 2 tests x 36 entries x {args.points} "
          f"frequencies): batched {t_batch:.3f} s, serial linearize loop {t_serial:.3f} s, "
          f"ratio {t_serial / t_batch:.1f}x")
    begin = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = update(base, tests, NAMES)
    elapsed = time.perf_counter() - begin
    z = (result.updated - truth) / result.std
    print(f"update of {p} parameters: {elapsed:.2f} s ({result.nfev} evaluations), "
          f"residual scale {result.residual_scale:.4f} (noise 0.0100), FRF error "
          f"{result.frf_error_db['before']:.2f} -> {result.frf_error_db['after']:.3f} dB")
    print(f"max |updated - truth| / std: {np.nanmax(np.abs(z)):.2f}; unidentifiable: "
          f"{list(result.unidentifiable) or 'none'}; warnings: {len(caught)}")
    begin = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with_modes = update(base, tests, NAMES, modes=True)
    elapsed = time.perf_counter() - begin
    z = (with_modes.updated - truth) / with_modes.std
    print(f"the same with modes=True: {elapsed:.2f} s ({with_modes.nfev} evaluations, "
          f"{len(with_modes.mode_residuals)} paired modes), max |updated - truth| / std "
          f"{np.nanmax(np.abs(z)):.2f}")
    uncertainty(base, args.samples)


def uncertainty(base, samples):
    """budget_uncertainty: batched samples against one linearize per sample."""
    names = ["strut.k", "strut.c", "payload.mass"]
    cov = np.diag([250.0, 0.5, 0.4]) ** 2
    correlation = {"parameters": {n: {"initial": x, "updated": x, "std": 0.0} for n, x in
                                  zip(names, (5000.0, 7.2, 25.0))},
                   "covariance": {"names": names, "matrix": cov.tolist()}}
    X = np.array([5000.0, 7.2, 25.0]) * (1 + 0.02 * np.random.default_rng(1).standard_normal(
        (samples, 3)))
    grid = frequency_grid((1.0, 1000.0))

    def plants_batched():
        for model in sample_models(base, names, X):
            model.transfer_matrix(grid)

    def plants_serial():
        for x in X:
            linearize(build(base, dict(zip(names, x)))).transfer_matrix(grid)

    t_batch, t_serial = best_of(plants_batched, 3), best_of(plants_serial, 3)
    print(f"{samples} samples' models and H on the budget's grid (2000 points): batched "
          f"{t_batch:.2f} s, linearize per sample {t_serial:.2f} s, ratio "
          f"{t_serial / t_batch:.1f}x")
    for source in ("wheel_sources.toml", "all_sources.toml"):
        path = example_path(source)
        nominal = budget(base.manipulator, path)
        runs = {}
        for batched in (True, False):
            begin = time.perf_counter()
            runs[batched] = budget_uncertainty(base, path, correlation, samples, seed=0,
                                               nominal=nominal, batched=batched).to_dict()
            runs[batched]["time"] = time.perf_counter() - begin
        worst = 0.0
        for a, b in zip(runs[True]["results"], runs[False]["results"]):
            largest = max(s["nominal"] for s in b["band_rms"].values())
            for axis, s in b["band_rms"].items():
                for key, value in s.items():  # round-off axes against the largest
                    worst = max(worst, abs(a["band_rms"][axis][key] - value)
                                / max(abs(value), 1e-12 * largest))
        print(f"budget_uncertainty, {source}, {samples} samples: batched "
              f"{runs[True]['time']:.1f} s, per sample {runs[False]['time']:.1f} s, ratio "
              f"{runs[False]['time'] / runs[True]['time']:.2f}x; band RMS percentiles "
              f"differ by {worst:.1e} (relative)")


if __name__ == "__main__":
    main()
