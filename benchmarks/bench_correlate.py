"""Model updating (hexlin.correlate.update) against serial ``linearize`` loops, same run.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_correlate.py [--points 400]

Updates 20 parameters of Hexapod 2 (k and c of every link, the payload's mass and
principal inertias, the strut pieces' masses and inertias) from two 6x6 tests of a
built article with 1 % noise: a dynamometer test (payload wrench to base wrench) and a
compliance test (payload wrench to payload motion), ``--points`` frequencies each.
Prints the time of one central-difference Jacobian by the batched engine and by a
Python loop of ``linearize`` + ``transfer_matrix`` over the same 41 designs, their
ratio, the time of the whole update and the recovered parameters in standard
deviations from the truth.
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

from hexlin.correlate import predict, update  # noqa: E402
from hexlin.design.batch import build, design_base  # noqa: E402
from hexlin.engines import linearize  # noqa: E402
from hexlin.engines.base import FrequencyResponse  # noqa: E402

NAMES = ([f"link{i}.k" for i in range(1, 7)] + [f"link{i}.c" for i in range(1, 7)]
         + ["payload.mass", "payload.Ixx", "payload.Iyy", "payload.Izz", "strut.m_t",
            "strut.m_b", "strut.I_t", "strut.I_b"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=400)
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


if __name__ == "__main__":
    main()
