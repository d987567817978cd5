"""Benchmark: spinning rotors (issue 23) on Hexapod 2, measured in the same run.

- a Campbell diagram of 500 speeds (one rigid rotor, harmonics 1 and 2: frequencies as
  counted roots of the rank-two closed form, whirl labels from its mode vectors, crossings
  in closed form) against one H of 1000
  frequencies of the same linear model (a fresh copy, so that H pays its own modal
  decomposition as a Campbell diagram does; the cached H is printed too), in wall time
  and in CPU time (on a loaded machine the longer call is preempted more often, which
  the wall-time ratio counts against it);
- a wheel waterfall of 500 speeds x 20 harmonics with the plant at each speed (one batched
  solve of the dynamic stiffness) against the same waterfall without rotors
  (``spectra.waterfall``, modal form once), and the whole at-speed line analysis of the
  budget (resonance speeds from the Campbell crossings and the worst level of every line
  refined between samples) against the same;
- how low the worst sampled speed is, against the refined worst level, at 61 speeds.

Run with ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_campbell.py``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from timing import best_of

from hexlin.budget import spectra
from hexlin.budget.at_speed import resonance_speeds, waterfall_at_speed, worst_lines
from hexlin.budget.core import crossing_speeds
from hexlin.budget.sources import sources_from_dict
from hexlin.campbell import campbell
from hexlin.description.geometry import preset
from hexlin.description.rotors import Rotor
from hexlin.engines import linearize

N_SPEEDS, N_HARMONICS, N_FREQUENCIES = 500, 20, 1000


def cpu_best_of(function):
    """The least CPU time (s) of :func:`best_of`'s calls: what the call costs, without the
    time the scheduler gives other processes in the middle of it."""
    spent = []

    def timed():
        start = time.process_time()
        function()
        spent.append(time.process_time() - start)
    best_of(timed, repeat=15)
    return min(spent)


def wheel(points, rotor):
    rng = np.random.default_rng(0)
    harmonics = np.sort(rng.uniform(0.5, 15.0, N_HARMONICS))
    entry = {"kind": "wheel", "axis": [0, 0, 1], "position": [0.1, 0.0, 0.05],
             "speed_rpm": [10.0, 6000.0], "speed_points": points,
             "radial_force": [[float(h), 1e-8] for h in harmonics[::2]],
             "radial_torque": [[float(h), 1e-9] for h in harmonics[1::2]]}
    if rotor:
        entry["rotor"] = "RW1"
    return sources_from_dict({"sources": [entry]})[0]


def main():
    plain = linearize(preset("hexapod2"))
    model = linearize(dataclasses.replace(preset("hexapod2"), rotors=(
        Rotor(name="RW1", polar_inertia=0.05, axis=[0.0, 0.0, 1.0]),)))
    speeds = np.linspace(0.0, 6000.0, N_SPEEDS)
    f = np.logspace(-1, 3, N_FREQUENCIES)

    # 15 calls each (as the CPU times): the least disturbed of a ~10 ms call on a loaded
    # machine needs more tries than that of a ~3 ms one
    t_campbell = best_of(lambda: campbell(model, speeds, harmonics=[1, 2]), repeat=15)
    t_h_fresh = best_of(lambda: dataclasses.replace(model).transfer_matrix(f), repeat=15)
    model.transfer_matrix(f)
    t_h = best_of(lambda: model.transfer_matrix(f))
    print(f"Campbell diagram, {N_SPEEDS} speeds:      {1e3 * t_campbell:8.2f} ms")
    print(f"one H, {N_FREQUENCIES} frequencies (fresh): {1e3 * t_h_fresh:8.2f} ms"
          f"   ratio {t_campbell / t_h_fresh:5.2f} (target <= 3)")
    print(f"one H, {N_FREQUENCIES} frequencies (cached):{1e3 * t_h:8.2f} ms"
          f"   ratio {t_campbell / t_h:5.2f}")
    c_campbell = cpu_best_of(lambda: campbell(model, speeds, harmonics=[1, 2]))
    c_h_fresh = cpu_best_of(lambda: dataclasses.replace(model).transfer_matrix(f))
    print(f"CPU time: Campbell {1e3 * c_campbell:.2f} ms, one H (fresh) {1e3 * c_h_fresh:.2f}"
          f" ms   ratio {c_campbell / c_h_fresh:5.2f}")

    source, rest = wheel(N_SPEEDS, True), wheel(N_SPEEDS, False)
    t_rest = best_of(lambda: spectra.waterfall(plain, rest))
    t_speed = best_of(lambda: waterfall_at_speed(model, source, source.speeds_rpm))
    print(f"waterfall {N_SPEEDS} x {N_HARMONICS}, no rotor:     {1e3 * t_rest:8.2f} ms")
    print(f"waterfall {N_SPEEDS} x {N_HARMONICS}, plant at speed:{1e3 * t_speed:8.2f} ms"
          f"   ratio {t_speed / t_rest:5.2f} (target <= 3)")

    def lines_rest():
        s = crossing_speeds(rest, plain.modes().frequencies_hz)
        return spectra.waterfall(plain, rest, s)

    def lines_speed():
        s = resonance_speeds(model, source)
        amp = waterfall_at_speed(model, source, s)[1]
        return worst_lines(model, source, s, amp)
    t_all_rest = best_of(lines_rest)
    t_all_speed = best_of(lines_speed)
    print(f"with resonance speeds, no rotor:            {1e3 * t_all_rest:8.2f} ms")
    print(f"with Campbell crossings + refined worst:    {1e3 * t_all_speed:8.2f} ms"
          f"   ratio {t_all_speed / t_all_rest:5.2f}")

    coarse = wheel(61, True)
    for label, s in (("no resonance speeds", coarse.speeds_rpm),
                     ("with the Campbell crossings", resonance_speeds(model, coarse))):
        amp = waterfall_at_speed(model, coarse, s)[1]
        worst = worst_lines(model, coarse, s, amp)
        low = max(1 - w["sampled_amplitude"] / w["amplitude"] for w in worst)
        print(f"61 speeds, {label}: the worst sample is up to {100 * low:.2f} % below the "
              "refined worst level of a line")


if __name__ == "__main__":
    main()
