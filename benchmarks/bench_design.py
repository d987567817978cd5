"""Throughput of hexlin.design against a Python loop over ``linearize`` in the same run.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_design.py [--designs 400000]
        [--workers 2] [--stream 10000000]
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_design.py --blocks [--links 600]
        [--block-designs 8192]

Prints designs per minute for: ideal 6-link hexapods with modes + isotropy +
high-frequency limits (serial and on a process pool), the same with a 200-frequency
band metric, the compliant-joint path, the Python loop over ``linearize`` on a sample,
and with ``--stream N`` the peak RSS (process tree) of an N-design Sobol study streamed
to disk by ``python -m hexlin.design``.

``--blocks`` (issue 25): the peak memory of a chunk of ``--block-designs`` designs of a
``--links``-link model (a fresh process: tracemalloc peak and ``ru_maxrss``), and the
200-frequency band metrics of a block against their bare kernel (the modal form and
``|w @ R + D|`` per 25 frequencies, written plainly here), best of interleaved rounds.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hexlin.design import evaluate  # noqa: E402
from hexlin.design.batch import build, design_base  # noqa: E402
from hexlin.engines import linearize  # noqa: E402


def designs(n, seed=0):
    """Random designs over the Sec. 4.4 space (both BCs) with varied struts and payload."""
    rng = np.random.default_rng(seed)
    return {"hexapod.gamma": rng.uniform(0.9, 2.0, n), "hexapod.beta": rng.uniform(0.8, 2.4, n),
            "hexapod.phi_t": rng.uniform(0.0, 0.6, n), "strut.k": rng.uniform(2e3, 8e3, n),
            "strut.m_t": rng.uniform(0.1, 1.0, n), "payload.mass": rng.uniform(10, 40, n),
            "bc": rng.choice(["pin-slider", "pin-pin"], n).astype(object)}


def rate(n, seconds):
    return n / seconds * 60.0


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def warm():
    """Pool initializer: derive and lambdify once in each worker, outside the timing."""
    evaluate("hexapod2", designs(10))


def python_loop(n):
    base = design_base("hexapod2")
    p = designs(n, seed=1)

    def run():
        for i in range(n):
            model = linearize(build(base, {k: v[i] for k, v in p.items()}))
            f = model.natural_frequencies()
            _ = f[-1] / f[0], model.high_frequency_limit()
    return timed(run)[1]


def stream_study(n, workers):
    """Peak RSS (sum over the process tree) of an n-design study run by the CLI."""
    import psutil
    with tempfile.TemporaryDirectory() as tmp:
        study = Path(tmp) / "stream.toml"
        study.write_text(f"""
model = "hexapod2"
[parameters]
"hexapod.gamma" = [0.9, 2.0]
"hexapod.beta" = [0.8, 2.4]
"strut.m_t" = [0.1, 1.0]
"bc" = {{ values = ["pin-slider", "pin-pin"] }}
[search]
method = "sobol"
budget = {n}
chunk_size = 50000
seed = 1
[[objectives]]
metric = "isotropy"
[[objectives]]
metric = "moment_plateau_db"
[output]
best = 2
""")
        env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1",
                   MPLBACKEND="Agg")
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "hexlin.design", str(study), "--out",
                                 str(Path(tmp) / "out"), "--workers", str(workers)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        root = psutil.Process(proc.pid)
        peak = peak_main = 0
        while proc.poll() is None:
            try:
                main_rss = root.memory_info().rss
                total = main_rss + sum(
                    c.memory_info().rss for c in root.children(recursive=True))
                peak, peak_main = max(peak, total), max(peak_main, main_rss)
            except psutil.Error:
                pass
            time.sleep(0.5)
        seconds = time.perf_counter() - t0
        out, err = proc.stdout.read().decode(), proc.stderr.read().decode()
        if proc.returncode:
            raise SystemExit(f"the streamed study failed:\n{err[-3000:]}")
        size = (Path(tmp) / "out" / "results.parquet").stat().st_size
        return peak, peak_main, seconds, proc.returncode, size, out


_BLOCK_MEMORY = """
import dataclasses, resource, sys, time, tracemalloc
import numpy as np
import hexlin
from hexlin.design import evaluate
count, n = int(sys.argv[1]), int(sys.argv[2])
base = hexlin.preset("hexapod2")
links = tuple(dataclasses.replace(base.links[i % 6], pin=tuple(
    np.asarray(base.links[i % 6].pin) * (1 + 1e-3 * (i // 6) / count))) for i in range(count))
many = dataclasses.replace(base, links=links)
rng = np.random.default_rng(0)
p = {"strut.k": rng.uniform(2e3, 8e3, n), "payload.mass": rng.uniform(10, 40, n)}
evaluate(many, {k: v[:2] for k, v in p.items()})
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
start = time.perf_counter()
table = evaluate(many, p, chunk_size=n)
seconds = time.perf_counter() - start
peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
assert table["valid"].all()
print(seconds, peak, before * 1024, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def block_memory(links, n):
    """Peak memory of one chunk of ``n`` designs of a ``links``-link model, fresh process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", _BLOCK_MEMORY, str(links), str(n)], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    seconds, traced, rss_before, rss = (float(x) for x in out)
    print(f"{links}-link model, a chunk of {n} designs: {seconds:.2f} s, peak traced "
          f"allocation {traced / 2**20:.0f} MiB ({traced / (links * n):.0f} B per "
          f"link-design), peak RSS {rss / 2**20:.0f} MiB (before the chunk "
          f"{rss_before / 2**20:.0f} MiB; target < 1 GiB)")


def band_batch(n):
    """A :class:`Batch` of ``n`` random valid hexapods (the arrays a block hands on)."""
    from hexlin.design.batch import assemble, modes_hf
    from hexlin.design.metrics import Batch
    p = designs(n, seed=2)
    a = assemble(design_base("hexapod2"), p)
    freq, limit = modes_hf(a["M"], a["K"], a["B"], a["Wa"])
    f6 = np.full((n, 6), np.nan)
    f6[:, :freq.shape[1]] = freq[:, :6]
    assert not a["bad"].any()
    return lambda: Batch(p, np.ones(n, bool), a["coordinates"], a["M"], a["C"], a["K"],
                         a["B"], a["Wq"], a["Wv"], a["Wa"], f6, limit, a["strut_mass"])


def band_kernel(batch, band_hz):
    """The band maxima written plainly: modal form, then ``|w @ R + D|`` per 25 points."""
    M, C, K, B = batch.M, batch.C, batch.K, batch.B
    N, n = M.shape[:2]
    X = np.linalg.solve(M, np.concatenate([K, C, B], axis=2))
    MK, MC, MB = X[:, :, :n], X[:, :, n:2 * n], X[:, :, 2 * n:]
    A = np.zeros((N, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n], A[:, n:, n:] = -MK, -MC
    poles, V = np.linalg.eig(A)
    Vinv = np.linalg.inv(V)
    C1 = np.concatenate([batch.Wq - batch.Wa @ MK, batch.Wv - batch.Wa @ MC], axis=2)
    R = ((C1 @ V).transpose(0, 2, 1)[:, :, :, None]
         * (Vinv[:, :, n:] @ MB)[:, :, None, :]).reshape(N, 2 * n, 36)
    D = (batch.Wa @ MB).reshape(N, 1, 36)
    off = np.flatnonzero(~np.eye(6, dtype=bool).ravel())
    diagonal = np.arange(0, 36, 7)
    cross, diag = np.zeros(N), np.zeros(N)
    s = 2j * np.pi * np.asarray(band_hz)
    for start in range(0, len(s), 25):
        mag = np.abs(1.0 / (s[None, start:start + 25, None] - poles[:, None, :]) @ R + D)
        cross = np.maximum(cross, mag[:, :, off].max(axis=(1, 2)))
        diag = np.maximum(diag, mag[:, :, diagonal].max(axis=(1, 2)))
    return cross, diag


def band_against_kernel(n, rounds=5):
    """The band metrics' share of a block (compute with them minus without) / kernel."""
    from hexlin.design.metrics import compute, metric_options
    make = band_batch(n)
    plain = metric_options()
    band = metric_options(["cross_peak_db", "resonance_peak_db"])
    cols = compute(make(), band)
    cross, diag = band_kernel(make(), band.band_hz)
    err = max(np.max(np.abs(10 ** (cols["cross_peak_db"] / 20) / cross - 1)),
              np.max(np.abs(10 ** (cols["resonance_peak_db"] / 20) / diag - 1)))
    best = {"band": np.inf, "plain": np.inf, "kernel": np.inf}
    for _ in range(rounds):  # interleaved: the machine's load hits all three alike
        for key, fn in (("band", lambda: compute(make(), band)),
                        ("plain", lambda: compute(make(), plain)),
                        ("kernel", lambda: band_kernel(make(), band.band_hz))):
            best[key] = min(best[key], timed(fn)[1])
    share = best["band"] - best["plain"]
    print(f"band metrics (200 frequencies) of a block of {n} hexapods: {share * 1e3:.0f} ms "
          f"(compute with them {best['band'] * 1e3:.0f} ms, without {best['plain'] * 1e3:.0f}"
          f" ms), bare kernel {best['kernel'] * 1e3:.0f} ms: ratio {share / best['kernel']:.2f}"
          f" (target <= 1.2); max relative difference {err:.1e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", type=int, default=400000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--loop", type=int, default=300, help="designs in the linearize loop")
    parser.add_argument("--stream", type=int, default=0,
                        help="also stream a study of this many designs (e.g. 10000000)")
    parser.add_argument("--stream-only", action="store_true",
                        help="only the streamed study")
    parser.add_argument("--blocks", action="store_true",
                        help="only the block memory and the band metrics against their kernel")
    parser.add_argument("--links", type=int, default=600, help="links of the --blocks model")
    parser.add_argument("--block-designs", type=int, default=8192,
                        help="designs of the --blocks chunk")
    parser.add_argument("--band-designs", type=int, default=2000,
                        help="designs of the band-metric block")
    args = parser.parse_args()
    if args.blocks:
        block_memory(args.links, args.block_designs)
        band_against_kernel(args.band_designs)
        evaluate("hexapod2", designs(100))
        p, pb = designs(40000), designs(args.band_designs)
        band = ["cross_peak_db", "resonance_peak_db"]
        t_plain = min(timed(lambda: evaluate("hexapod2", p))[1] for _ in range(3))
        t_band = min(timed(lambda: evaluate("hexapod2", pb, metrics=band))[1] for _ in range(3))
        print(f"serial throughput: default metrics {rate(40000, t_plain):,.0f} designs/min, "
              f"with the band metrics {rate(args.band_designs, t_band):,.0f} designs/min")
        return
    if args.stream_only:
        report_stream(args)
        return
    n = args.designs
    evaluate("hexapod2", designs(100))  # derivation and lambdify, once per process
    p = designs(n)
    _, t_serial = timed(lambda: evaluate("hexapod2", p, chunk_size=20000))
    with concurrent.futures.ProcessPoolExecutor(args.workers, initializer=warm) as pool:
        list(pool.map(abs, range(4 * args.workers)))  # every worker started and warm
        _, t_pool = timed(lambda: evaluate("hexapod2", p, chunk_size=20000, executor=pool))
        nb = max(n // 20, 1000)
        pb = {k: v[:nb] for k, v in p.items()}
        _, t_band_serial = timed(lambda: evaluate("hexapod2", pb, metrics=[
            "cross_peak_db", "resonance_peak_db"], chunk_size=5000))
        _, t_band = timed(lambda: evaluate("hexapod2", pb, metrics=[
            "cross_peak_db", "resonance_peak_db"], chunk_size=5000, executor=pool))
    t_loop = python_loop(args.loop)
    nc = 40
    comp = {"joint.shear": np.linspace(100.0, 2000.0, nc)}
    evaluate("hexapod2", {"joint.shear": [500.0]})
    _, t_comp = timed(lambda: evaluate("hexapod2", comp))
    loop_rate = rate(args.loop, t_loop)
    print(f"ideal 6-link, modes + isotropy + high-frequency limits, {n} designs:")
    print(f"  serial (1 core):       {rate(n, t_serial):>12,.0f} designs/min")
    print(f"  {args.workers} process workers:    {rate(n, t_pool):>12,.0f} designs/min "
          "(target >= 1,000,000)")
    print(f"  Python loop over linearize ({args.loop} designs): {loop_rate:>10,.0f} designs/min")
    print(f"  speed-up over the loop: serial {rate(n, t_serial) / loop_rate:.0f}x, "
          f"{args.workers} workers {rate(n, t_pool) / loop_rate:.0f}x (target >= 100x)")
    print(f"with a 200-frequency band metric (cross_peak_db, resonance_peak_db), {nb} designs:")
    print(f"  serial:                {rate(nb, t_band_serial):>12,.0f} designs/min")
    print(f"  {args.workers} process workers:    {rate(nb, t_band):>12,.0f} designs/min "
          "(target >= 100,000)")
    print(f"compliant joints (exact path, joint.shear), {nc} designs: "
          f"{rate(nc, t_comp):,.0f} designs/min")
    if args.stream:
        report_stream(args)


def report_stream(args):
    if args.stream:
        peak, peak_main, seconds, code, size, out = stream_study(args.stream, args.workers)
        print(f"streamed study of {args.stream} designs through the CLI ({args.workers} "
              f"workers): exit {code}, {seconds:.0f} s ({rate(args.stream, seconds):,.0f} "
              f"designs/min end to end), peak RSS of the process tree {peak / 2**30:.2f} GiB "
              f"(target < 2; main process {peak_main / 2**30:.2f} GiB), results.parquet "
              f"{size / 2**20:.0f} MiB")
        print("  " + out.strip())


if __name__ == "__main__":
    main()
