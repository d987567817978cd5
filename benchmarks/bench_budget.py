"""Benchmark: a wheel waterfall (500 speeds x 20 harmonics x 6 outputs) on Hexapod 2.

Three ways, measured in the same run:

- ``hexlin.budget.spectra.waterfall`` (what the budget uses): the line wrenches are
  projected on the modes of the public ``state_space()`` once, then every
  (speed, harmonic) point costs one division per pole and one 6 x n product, in blocks
  of array operations (no loop per speed);
- one ``transfer_matrix`` call on the flattened speed x harmonic grid, then ``einsum``;
- the baseline: one ``transfer_matrix`` call per speed.

It also times the wrapper ``spectra.waterfall`` (what the budget calls once per wheel)
against its kernel, ``spectra.response_to_lines`` given the model's modal form (issue 25:
target <= 1.3), in interleaved rounds. Run with
``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_budget.py``.
"""

from __future__ import annotations

import time

import numpy as np

from hexlin.budget import spectra
from hexlin.budget.sources import sources_from_dict
from hexlin.description.geometry import preset
from hexlin.engines import linearize

N_SPEEDS, N_HARMONICS = 500, 20


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    model = linearize(preset("hexapod2"))
    rng = np.random.default_rng(0)
    harmonics = np.sort(rng.uniform(0.5, 15.0, N_HARMONICS))
    wheel = sources_from_dict({"sources": [{
        "kind": "wheel", "axis": [0, 0, 1], "position": [0.1, 0.0, 0.05],
        "speed_rpm": [10.0, 6000.0], "speed_points": N_SPEEDS,
        "radial_force": [[float(h), 1e-8] for h in harmonics[::2]],
        "radial_torque": [[float(h), 1e-9] for h in harmonics[1::2]]}]})[0]
    freq = wheel.line_frequencies_hz()
    wrenches = wheel.line_wrenches()

    def vectorised():
        return spectra.waterfall(model, wheel)[1]

    def loop():
        out = np.empty((N_SPEEDS, N_HARMONICS, 6))
        for k in range(N_SPEEDS):
            H = model.transfer_matrix(freq[k]).H
            out[k] = np.abs(np.einsum("iab,ib->ia", H, wrenches[k]))
        return out

    def one_call():
        H = spectra.transfer_on(model, freq)
        return np.abs(spectra.line_response(H, wrenches))

    model.transfer_matrix([1.0])  # warm the modal cache for all
    t_vec, a_vec = best_of(vectorised)
    t_one, a_one = best_of(one_call)
    t_loop, a_loop = best_of(loop, repeat=3)
    err = max(np.max(np.abs(a_vec - a_loop)), np.max(np.abs(a_one - a_loop))) / np.max(a_loop)
    print(f"waterfall {N_SPEEDS} speeds x {N_HARMONICS} harmonics x 6 outputs (Hexapod 2)")
    print(f"  spectra.waterfall (modal lines):        {t_vec * 1e3:8.2f} ms")
    print(f"  one transfer_matrix call + einsum:      {t_one * 1e3:8.2f} ms")
    print(f"  loop of transfer_matrix per speed:      {t_loop * 1e3:8.2f} ms")
    print(f"  speed-up of spectra.waterfall over the loop: {t_loop / t_vec:.1f}x; "
          f"one call + einsum: {t_loop / t_one:.1f}x (max relative difference {err:.1e})")
    modal = spectra.modal_form(model)
    omega2 = (wheel.speeds_rpm * (2.0 * np.pi / 60.0)) ** 2
    unit = np.array([line.wrench for line in wheel.lines])

    def kernel():
        return spectra.response_to_lines(model, freq, unit, omega2, modal=modal)

    wrapper = kernel_time = np.inf
    for _ in range(10):  # interleaved rounds: the machine's load hits both alike
        wrapper = min(wrapper, best_of(vectorised, 5)[0])
        kernel_time = min(kernel_time, best_of(kernel, 5)[0])
    print(f"  wrapper spectra.waterfall {wrapper * 1e3:.2f} ms, its kernel "
          f"response_to_lines (modal form given) {kernel_time * 1e3:.2f} ms: ratio "
          f"{wrapper / kernel_time:.2f} (target <= 1.3)")


if __name__ == "__main__":
    main()
