"""Benchmark of the time-domain validator (prints figures; asserts nothing).

Run with ``python benchmarks/bench_timedomain.py [--quick]``:

1. wall time per validation point at 1, 10, 100 and 1000 Hz for each solve_ivp
   method at rtol = 1e-9 (Hexapod 3, pin-slider, Fy input), with the error of the
   diagonal entry against the linear model and against a tight DOP853 reference
   (rtol = 1e-12); the ratio of each method to RK45;
2. the same for the pin-pin BC with the default method;
3. the whole diagonal of H of Hexapod 1 at 20 frequencies (1 Hz - 1 kHz) on the
   default process pool, with its worst deviation from the linear model;
4. Fig. 10: Hexapod 3, y input to y output at 0.8 Hz with the paper's t_r = 59.1 s
   and 180 s run, against the linear model and the printed 2.87 dB;
5. (issue 14) the compiled right-hand side against the numpy one: per validation point
   (Hexapod 1 and 3, both BCs, 1, 10, 100 Hz, rtol 1e-9, ramped start, runs of the two
   back ends interleaved) the speed-up and how far apart the two H are against each
   one's own error (a DOP853 reference at rtol 1e-12), the whole Hexapod 1 diagonal on
   the process pool with both back ends, the cold start of a fresh process with the
   derivation cache warm, the compliant-joint model (Hexapod 2 with the Table 5 base
   joint: the diagonal at 1, 10, 31.6 and 100 Hz against the linear model) and the warm
   start against the ramp.

``--compiled`` runs only section 5. Timings on a shared machine are noisy: compare the
ratios printed, measured in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import time

import numpy as np

from hexlin.description.geometry import preset
from hexlin.engines import linearize
from hexlin.timedomain import DEFAULT_METHOD, NonlinearModel, simulate, validate


def db(x):
    return 20 * np.log10(np.abs(x))


def methods_table(model, frequencies, methods, j=1):
    linear = linearize(model)
    print(f"\n{model.name} ({model.bcs[0]}), input {j + 1}: wall time per point "
          "(integration only), error of H_jj")
    print(f"{'f (Hz)':>8} {'method':>7} {'T (s)':>8} {'nfev':>7} {'wall (s)':>9} "
          f"{'/RK45':>6} {'vs linear (dB)':>15} {'vs ref (dB)':>12}")
    for f in frequencies:
        H_lin = linear.transfer_matrix([f]).H[0, j, j]
        reference = simulate(model, f, j + 1, method="DOP853", rtol=1e-12).H[j]
        rows = {}
        for method in methods:
            run = simulate(model, f, j + 1, method=method)
            rows[method] = run
        base = rows["RK45"].wall_time if "RK45" in rows else None
        for method, run in rows.items():
            ratio = f"{run.wall_time / base:6.2f}" if base else "     -"
            print(f"{f:8.1f} {method:>7} {run.plan.duration:8.3f} {run.nfev:7d} "
                  f"{run.wall_time:9.3f} {ratio} {db(run.H[j]) - db(H_lin):15.2e} "
                  f"{db(run.H[j]) - db(reference):12.2e}")


def diagonal_sweep(name, n_frequencies=20, backend="auto", progress=True):
    model = preset(name)
    f = np.geomspace(1.0, 1000.0, n_frequencies)
    start = time.perf_counter()
    result = validate(model, f, [1, 2, 3, 4, 5, 6], progress=progress, backend=backend)
    wall = time.perf_counter() - start
    print(f"\n[{backend} back end]", end="")
    diff = np.abs(result.difference_db()[:, range(6), range(6)])
    print(f"\n{name}: diagonal of H at {n_frequencies} frequencies (1 Hz - 1 kHz) by time "
          f"domain on {os.cpu_count()} cores: {wall:.1f} s wall "
          f"({len(f) * 6} runs); worst |time - linear| on the diagonal {diff.max():.2e} dB")
    cpu = sum(v["wall_time"] for v in result.info.values())
    print(f"  integration time summed over runs {cpu:.1f} s; slowest run "
          f"{max(v['wall_time'] for v in result.info.values()):.1f} s")
    return wall


def per_point(names=("hexapod1", "hexapod3"), frequencies=(1.0, 10.0, 100.0), j=1,
              repeats=3):
    """Compiled against numpy per validation point, interleaved, best of ``repeats``.

    Beside the speed-up, how far apart the two back ends' H are at rtol 1e-9 against
    each one's own integration error (a DOP853 run at rtol 1e-12 as the reference), and
    how far the compiled H moves when rtol is changed by one part in 10^12 (LSODA's
    discrete step and order decisions amplify round-off of the right-hand side), and
    how far apart the two are when both run at rtol 1e-11.
    """
    print("\nPer validation point (ramped start, rtol 1e-9, input Fy): integration wall "
          "time, numpy / compiled (best of %d, interleaved); |dB| differences of H_jj"
          % repeats)
    print(f"{'model':>9} {'BC':>10} {'f (Hz)':>7} {'nfev':>6} {'numpy (s)':>10} "
          f"{'compiled (s)':>12} {'ratio':>6} {'total ratio':>11} {'num-comp':>9} "
          f"{'num-ref':>8} {'comp-ref':>8} {'rtol+1e-12':>10} | column: {'num-comp':>8} "
          f"{'num-ref':>8} {'comp-ref':>8} {'rtol 1e-11':>9}")
    ratios, gaps, errors, column_gaps, column_errors, tight_gaps = [], [], [], [], [], []
    for name in names:
        for bc in ("pin-slider", "pin-pin"):
            model = preset(name).with_bc(bc)
            for backend in ("numpy", "compiled"):   # build (and compile) outside timing
                simulate(model, 1000.0, j + 1, backend=backend)
            for f in frequencies:
                best = {"numpy": (np.inf, np.inf, None), "compiled": (np.inf, np.inf, None)}
                for _ in range(repeats):
                    for backend in ("numpy", "compiled"):
                        start = time.perf_counter()
                        run = simulate(model, f, j + 1, backend=backend)
                        total = time.perf_counter() - start
                        w, t, _ = best[backend]
                        best[backend] = (min(w, run.wall_time), min(t, total), run)
                (wn, tn, rn), (wc, tc, rc) = best["numpy"], best["compiled"]
                reference = simulate(model, f, j + 1, method="DOP853", rtol=1e-12,
                                     backend="compiled").H
                ref = db(reference[j])
                # every entry of the column not zero by symmetry (as tests/test_compiled.py)
                big = np.abs(reference) > 1e-6 * np.abs(reference).max()
                col = [np.abs(db(x[big]) - db(y[big])).max()
                       for x, y in ((rn.H, rc.H), (rn.H, reference), (rc.H, reference))]
                column_gaps.append(col[0])
                column_errors += col[1:]
                nudged = db(simulate(model, f, j + 1, rtol=1e-9 * (1 + 1e-12),
                                     backend="compiled").H[j])
                # the two back ends at tighter (equal) tolerances: the gap shrinks with
                # the integration error, so it is that error, not a difference of paths
                tight = [simulate(model, f, j + 1, rtol=1e-11, backend=b).H
                         for b in ("numpy", "compiled")]
                tight_gaps.append(np.abs(db(tight[0][big]) - db(tight[1][big])).max())
                hn, hc = db(rn.H[j]), db(rc.H[j])
                ratios.append(wn / wc)
                gaps.append(abs(hn - hc))
                errors += [abs(hn - ref), abs(hc - ref)]
                print(f"{name:>9} {bc:>10} {f:7.1f} {rc.nfev:6d} {wn:10.3f} {wc:12.4f} "
                      f"{wn / wc:6.1f} {tn / tc:11.1f} {abs(hn - hc):9.1e} "
                      f"{abs(hn - ref):8.1e} {abs(hc - ref):8.1e} {abs(nudged - hc):10.1e} "
                      "|         "
                      + " ".join(f"{c:8.1e}" for c in col) + f" {tight_gaps[-1]:9.1e}")
    print(f"  integration speed-up: min {min(ratios):.1f}x, median "
          f"{np.median(ratios):.1f}x, max {max(ratios):.1f}x")
    print(f"  numpy against compiled: at most {max(gaps):.1e} dB; each path's own error "
          f"against DOP853 at rtol 1e-12: {min(errors):.1e} to {max(errors):.1e} dB "
          f"(H_jj); over the column's entries not zero by symmetry: at most "
          f"{max(column_gaps):.1e} dB apart, own errors up to {max(column_errors):.1e} dB; "
          f"both at rtol 1e-11: at most {max(tight_gaps):.1e} dB apart")


def rhs_calls():
    """Microseconds per right-hand-side call, both back ends, interleaved."""
    print("\nPer right-hand-side call (us), one state, interleaved:")
    rng = np.random.default_rng(0)
    for name in ("hexapod1", "hexapod3"):
        for bc in ("pin-slider", "pin-pin"):
            models = {b: NonlinearModel(preset(name).with_bc(bc), backend=b)
                      for b in ("numpy", "compiled")}
            y, w = rng.normal(size=12) * 1e-3, np.zeros(6)
            ramped = models["compiled"].ramped_rhs(np.eye(6)[1], 2 * np.pi * 10.0, 0.3)
            calls = {"numpy": lambda m: m.rhs(0.0, y, lambda t: w),
                     "compiled": lambda m: m.rhs(0.0, y, lambda t: w),
                     "ramped": lambda m: ramped(0.1, y)}
            times = {b: [] for b in calls}
            for _ in range(5):
                for b, call in calls.items():
                    m = models["numpy" if b == "numpy" else "compiled"]
                    n = 200 if b == "numpy" else 5000
                    start = time.perf_counter()
                    for _ in range(n):
                        call(m)
                    times[b].append((time.perf_counter() - start) / n * 1e6)
            tn, tc, tr = (min(times[b]) for b in ("numpy", "compiled", "ramped"))
            print(f"  {name} {bc:>10}: numpy {tn:7.1f}, compiled {tc:5.2f} (with the "
                  f"forcing inside, as simulate calls it: {tr:5.2f}), ratio {tn / tc:5.1f} "
                  f"({tn / tr:5.1f})")


COLD = """
import time
t0 = time.perf_counter()
import numpy as np
import hexlin
from hexlin.description.geometry import preset
from hexlin.timedomain import NonlinearModel
t1 = time.perf_counter()
model = NonlinearModel(preset("hexapod1").with_bc("pin-pin"), backend="{backend}")
model.rhs(0.0, np.zeros(12), lambda t: np.zeros(6))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def cold_start(cache_dir):
    """A fresh process to its first right-hand-side evaluation, cache cold then warm."""
    print("\nCold start of a fresh process (Hexapod 1 pin-pin, to the first rhs call):")
    env = dict(os.environ, HEXLIN_CACHE_DIR=str(cache_dir))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    for backend in ("compiled", "numpy"):
        for label in ("cache cold", "cache warm", "cache warm"):
            if label == "cache cold":
                env["HEXLIN_CACHE_DIR"] = str(cache_dir / backend)
            out = subprocess.run([sys.executable, "-c", COLD.replace("{backend}", backend)],
                                 env=env, capture_output=True, text=True, check=True).stdout
            imports, first = map(float, out.split())
            print(f"  {backend:>8}, {label}: imports {imports:5.2f} s, then to the first "
                  f"rhs call {first:6.2f} s")


def compliant(frequencies=(1.0, 10.0, 31.6, 100.0)):
    """Hexapod 2 with the Table 5 base joint: time domain against linear on the diagonal."""
    from hexlin.studies.planar_joint import table5_joint
    m = preset("hexapod2")
    joint = table5_joint()
    model = dataclasses.replace(m, links=tuple(dataclasses.replace(link, joint=joint)
                                               for link in m.links), name="hexapod2-table5")
    start = time.perf_counter()
    result = validate(model, list(frequencies), [1, 2, 3, 4, 5, 6], progress=False)
    wall = time.perf_counter() - start
    diff = result.difference_db()[:, range(6), range(6)]
    print(f"\nCompliant joints (Hexapod 2, Table 5 base joint), diagonal by time domain "
          f"({wall:.1f} s wall on the pool):")
    for k, f in enumerate(frequencies):
        print(f"  {f:6.1f} Hz: |time - linear| per diagonal entry (dB): "
              + " ".join(f"{abs(d):.1e}" for d in diff[k]))
    print(f"  worst {np.abs(diff).max():.2e} dB (asked: below 0.1 dB)")
    warm = validate(model, list(frequencies), [1, 2, 3, 4, 5, 6], progress=False,
                    start="steady")
    dd = np.abs(20 * np.log10(np.abs(warm.H_time[:, range(6), range(6)]
                                     / result.H_time[:, range(6), range(6)])))
    print(f"  warm start against ramp on the same diagonal: worst {dd.max():.2e} dB "
          "(asked: below 0.01 dB)")


def warm_start(name="hexapod1", frequencies=(1.0, 10.0, 100.0)):
    model = preset(name)
    print(f"\nWarm start against the ramped start ({name}, diagonal):")
    for f in frequencies:
        worst, t_ramp, t_warm = 0.0, 0.0, 0.0
        for j in range(6):
            ramp = simulate(model, f, j + 1)
            warm = simulate(model, f, j + 1, start="steady")
            worst = max(worst, abs(db(warm.H[j]) - db(ramp.H[j])))
            t_ramp += ramp.wall_time
            t_warm += warm.wall_time
        print(f"  {f:6.1f} Hz: worst |warm - ramp| {worst:.1e} dB; integration "
              f"{t_ramp:.2f} s ramped, {t_warm:.2f} s warm")


def compiled_section():
    import tempfile
    import pathlib
    rhs_calls()
    per_point()
    with tempfile.TemporaryDirectory() as tmp:
        cold_start(pathlib.Path(tmp))
    warm_start()
    fast = diagonal_sweep("hexapod1", backend="compiled", progress=False)
    slow = diagonal_sweep("hexapod1", backend="numpy", progress=False)
    print(f"  whole diagonal: numpy {slow:.1f} s, compiled {fast:.1f} s, ratio "
          f"{slow / fast:.1f}")
    compliant()


def fig10():
    model = preset("hexapod3")
    run = simulate(model, 0.8, "Fy", ramp_time=59.1, duration=180.0)
    auto = simulate(model, 0.8, "Fy")
    H_lin = linearize(model).transfer_matrix([0.8, 0.87]).H[:, 1, 1]
    print("\nFig. 10 (Hexapod 3, Fy -> Fy, 0.8 Hz):")
    print(f"  time domain, t_r = 59.1 s, T = 180 s : {db(run.H[1]):.4f} dB "
          f"(|F| = {abs(run.H[1]):.4f} N per N), {run.wall_time:.1f} s")
    print(f"  time domain, automatic plan (t_r = {auto.plan.ramp_time:.1f} s, "
          f"T = {auto.plan.duration:.1f} s): {db(auto.H[1]):.4f} dB")
    print(f"  linear model                         : {db(H_lin[0]):.4f} dB")
    print(f"  linear model at 0.87 Hz              : {db(H_lin[1]):.4f} dB")
    print("  paper (printed)                      : 2.87 dB (1.39 N)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer methods")
    parser.add_argument("--compiled", action="store_true",
                        help="only the compiled-against-numpy section (issue 14)")
    args = parser.parse_args()
    if args.compiled:
        compiled_section()
        return
    methods = ["LSODA", "DOP853", "RK45"] if args.quick else ["LSODA", "DOP853", "RK45",
                                                               "Radau"]
    print(f"default method: {DEFAULT_METHOD}")
    methods_table(preset("hexapod3"), [1.0, 10.0, 100.0, 1000.0], methods)
    methods_table(preset("hexapod3").with_bc("pin-pin"), [1.0, 10.0, 100.0, 1000.0],
                  [DEFAULT_METHOD, "RK45"])
    diagonal_sweep("hexapod1")
    fig10()
    compiled_section()


if __name__ == "__main__":
    main()
