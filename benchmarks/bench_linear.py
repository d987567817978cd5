"""Time hexlin's linear engine against python-control on the same StateSpace.

Prints, for the 6x6 H at 1000 frequencies: hexlin's vectorised transfer_matrix against
``control.frequency_response``, the maximum relative difference, and the time to
assemble a numeric model from a description (warm) and the cold symbolic derivation.

Also (issue 10, items 20 and 21): repeated transfer_matrix calls on one model (cached
eigendecomposition and plant coefficients) against the same call on a fresh copy of the
model each time (what every call cost before the caches), for ideal and compliant joints;
and for a 48-link compliant model the fallback of an ill-conditioned modal form, the
O(n^2)-a-frequency solve on the QZ form, against the batched dense solve, with its
agreement to the modal form.

Issue 25 item 3: ``linearize`` of Hexapod 2 against the code at the end of the first
wave (commit fe2d2ce) and before the batched assembly (380f966^1), each exported by
``git archive`` into a temporary directory and imported in its own process, all timed in
turns in one run; and the time and peak memory of ``linearize`` of 6000 links (in a fresh
process).

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_linear.py`` (``--issue25`` for
those two alone)
"""

import contextlib
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np

from timing import best_of


#: The end of the first wave, the baseline of ``linearize``'s speed (issue 25 item 3).
FIRST_WAVE = "fe2d2ce"
#: The last commit before the batched ideal assembly (issue 21's merge 380f966), where one
#: ``linearize`` took 1.7 ms of CPU (issue 25 item 3's figure).
BEFORE_BATCH = "380f966^1"
ROOT = pathlib.Path(__file__).resolve().parents[1]

#: A timing server run with one version of hexlin on PYTHONPATH: each line read from stdin
#: is a call count; it answers the best of 5 rounds of that many calls (s per call).
_SERVER = """
import sys, time
import hexlin
description = hexlin.preset("hexapod2")
hexlin.linearize(description)
print("ready", flush=True)
for line in sys.stdin:
    calls, best = int(line), float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls):
            hexlin.linearize(description)
        best = min(best, (time.perf_counter() - start) / calls)
    print(best, flush=True)
"""

_MANY_LINKS = """
import dataclasses, resource, sys, time, tracemalloc
import numpy as np
import hexlin
base = hexlin.preset("hexapod2")
count = int(sys.argv[1])
links = tuple(dataclasses.replace(base.links[i % 6], pin=tuple(
    np.asarray(base.links[i % 6].pin) * (1 + 1e-3 * (i // 6) / count))) for i in range(count))
many = dataclasses.replace(base, links=links)
hexlin.linearize(base)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
best = float("inf")
for _ in range(3):
    start = time.perf_counter()
    hexlin.linearize(many)
    best = min(best, time.perf_counter() - start)
grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
tracemalloc.start()
hexlin.linearize(many)
peak = tracemalloc.get_traced_memory()[1]
print(best, peak, grown * 1024)
"""


@contextlib.contextmanager
def package_at(commit):
    """The ``hexlin`` package as it was at ``commit``, exported into a temporary directory
    (``git archive``: no checkout, no worktree; removed afterwards)."""
    path = pathlib.Path(tempfile.mkdtemp(prefix="hexlin-at-"))
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "hexlin"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(path)], input=archive, check=True)
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


def _server(tree):
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    process = subprocess.Popen([sys.executable, "-c", _SERVER], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, env=env, cwd=tree)
    assert process.stdout.readline().strip() == "ready"
    return process


def _ask(process, calls):
    process.stdin.write(f"{calls}\n")
    process.stdin.flush()
    return float(process.stdout.readline())


def against_first_wave(rounds=7, calls=100):
    """``linearize(preset("hexapod2"))`` now, at :data:`FIRST_WAVE` and at
    :data:`BEFORE_BATCH`, timed in turns."""
    with package_at(FIRST_WAVE) as first, package_at(BEFORE_BATCH) as before:
        servers = {"now": _server(ROOT), FIRST_WAVE: _server(first),
                   BEFORE_BATCH: _server(before)}
        try:
            best = {key: float("inf") for key in servers}
            for _ in range(rounds):
                for key, process in servers.items():
                    best[key] = min(best[key], _ask(process, calls))
        finally:
            for process in servers.values():
                process.stdin.close()
                process.wait()
    now = best["now"]
    print(f"linearize(hexapod2) (best of {rounds} interleaved rounds of {calls} calls): now "
          f"{now * 1e3:.3f} ms; at {FIRST_WAVE} {best[FIRST_WAVE] * 1e3:.3f} ms "
          f"({best[FIRST_WAVE] / now:.2f}x the first wave's speed); before the batched "
          f"assembly ({BEFORE_BATCH}) {best[BEFORE_BATCH] * 1e3:.3f} ms "
          f"({best[BEFORE_BATCH] / now:.2f}x)")


def many_links(count=6000):
    """Time and peak memory of ``linearize`` of ``count`` links, in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _MANY_LINKS, str(count)], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    seconds, traced, grown = (float(x) for x in out)
    print(f"linearize of {count} links: {seconds:.3f} s; peak traced allocation "
          f"{traced / 1e6:.0f} MB, growth of the process's peak RSS {grown / 1e6:.0f} MB")


def main():
    import control

    from hexlin.description.geometry import preset
    from hexlin.engines import linearize

    cold = subprocess.run(
        [sys.executable, "-c",
         "import time; t = time.perf_counter(); from hexlin.description.geometry import preset; "
         "from hexlin.engines import linearize; linearize(preset('hexapod2')); "
         "linearize(preset('hexapod2').with_bc('pin-pin')); "
         "print(time.perf_counter() - t)"], capture_output=True, text=True, check=True)
    print(f"cold start (import, derive and lambdify both BCs, first model): "
          f"{float(cold.stdout):.2f} s")

    for name, bc in (("hexapod2", "pin-slider"), ("hexapod3", "pin-pin")):
        description = preset(name).with_bc(bc)
        model = linearize(description)
        f = np.logspace(-1, 3, 1000)
        sys_ss = model.state_space()
        t_hexlin = best_of(lambda: model.transfer_matrix(f))
        t_control = best_of(lambda: control.frequency_response(sys_ss, 2 * np.pi * f), 3)
        H = model.transfer_matrix(f).H
        Hc = np.moveaxis(control.frequency_response(sys_ss, 2 * np.pi * f).complex, -1, 0)
        rel = np.abs(H - Hc).max() / np.abs(H).max()
        t_assemble = best_of(lambda: linearize(description), 20)
        print(f"{name} {bc}: 6x6 H at 1000 frequencies: hexlin {t_hexlin * 1e3:.2f} ms, "
              f"control.frequency_response {t_control * 1e3:.1f} ms, "
              f"ratio {t_control / t_hexlin:.0f}x, max relative difference {rel:.1e}")
        print(f"{name} {bc}: assemble numeric model from description: "
              f"{t_assemble * 1e3:.2f} ms")

    caches_and_fallback()
    against_first_wave()
    many_links()


def _fresh(model):
    """A copy of ``model`` with none of its caches (each call starts from scratch)."""
    import dataclasses

    return dataclasses.replace(model)


def caches_and_fallback():
    import dataclasses
    import warnings

    from hexlin.description.geometry import preset
    from hexlin.engines import linearize
    from hexlin.studies.planar_joint import table5_joint

    warnings.simplefilter("ignore")
    f = np.logspace(-1, 3, 1000)
    base = preset("hexapod2")
    compliant = dataclasses.replace(base, links=tuple(
        dataclasses.replace(link, joint=table5_joint()) for link in base.links))
    for label, description in (("ideal hexapod2", base), ("Table 5 hexapod2", compliant)):
        model = linearize(description)
        model.transfer_matrix(f)
        cached = best_of(lambda: model.transfer_matrix(f))
        fresh = best_of(lambda: _fresh(model).transfer_matrix(f))
        print(f"{label}: repeated H at 1000 frequencies {cached * 1e3:.2f} ms, on a fresh "
              f"model each call {fresh * 1e3:.2f} ms: caches {fresh / cached:.1f}x")

    links = tuple(dataclasses.replace(base.links[i % 6], joint=table5_joint(shear_damping=2.0))
                  for i in range(48))
    model = linearize(dataclasses.replace(base, links=links))
    w = model._working
    s = 2j * np.pi * f
    R = np.broadcast_to(w.B.astype(complex), (len(f), *w.B.shape))
    W = w.Wq + s[:, None, None] * w.Wv + s[:, None, None] ** 2 * w.Wa
    H_modal = model.transfer_matrix(f).H
    w._pencil  # the QZ form is computed once per model
    t_pencil = best_of(lambda: w._pencil_solve(s, R), 3)
    t_dense = best_of(lambda: np.linalg.solve(s[:, None, None] ** 2 * w.M
                                              + s[:, None, None] * w.C + w.K, R), 1)
    H_pencil = W @ w._pencil_solve(s, R)
    rel = np.abs(H_pencil - H_modal).max() / np.abs(H_modal).max()
    print(f"48 compliant links (n = {model.n}): fallback H at 1000 frequencies: QZ "
          f"triangular solves {t_pencil:.2f} s, batched dense solve {t_dense:.2f} s: "
          f"{t_dense / t_pencil:.1f}x; QZ against the modal form {rel:.1e}")


if __name__ == "__main__":
    if "--issue25" in sys.argv[1:]:
        against_first_wave()
        many_links()
    else:
        main()
