"""Benchmark: the command lines end to end, as a user runs them (one process each).

Every command is run ``--repeat`` times as a subprocess (``python -m hexlin.X ...``,
output to a scratch folder) and the median wall time is printed, with two ratios
measured in the same run:

- against the floor ``python -c "import numpy"`` (the least any of them can cost);
- a full run against the same run with ``--no-plot`` (what drawing the PNGs costs).

The derivation cache is warmed first (one untimed run of each command), so the times
are those of every run after the first. Run with
``OPENBLAS_NUM_THREADS=1 MPLBACKEND=Agg python benchmarks/bench_cli.py [--repeat 5]``;
``--markdown`` prints the table as in the README.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

STUDY = """model = "hexapod2"
[parameters]
"hexapod.gamma" = [0.9, 1.9]
[search]
method = "sobol"
budget = 64
seed = 0
chunk_size = 64
[[objectives]]
metric = "isotropy"
"""


def commands(scratch: Path) -> list:
    """``(label, argv, no-plot argv or None)`` of every timed command."""
    py = [sys.executable]
    wheel = ["hexapod2", "--sources", "example:wheel_sources.toml"]
    study = scratch / "study.toml"
    study.write_text(STUDY)
    rows = [("floor: python -c 'import numpy'", py + ["-c", "import numpy"], None)]
    rows += [(f"hexlin.{name} --help", py + ["-m", f"hexlin.{name}", "--help"], None)
             for name in ("bode", "plateau", "budget", "design")]
    rows += [
        ("hexlin.bode hexapod2", py + ["-m", "hexlin.bode", "hexapod2", "--out",
                                       str(scratch / "bode")], "--no-plot"),
        ("hexlin.bode (both BCs)", py + ["-m", "hexlin.bode", "--out", str(scratch / "bode2")],
         "--no-plot"),
        ("hexlin.plateau", py + ["-m", "hexlin.plateau"], None),
        ("hexlin.budget hexapod2 wheel", py + ["-m", "hexlin.budget", *wheel, "--out",
                                               str(scratch / "budget")], "--no-plot"),
    ]
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        print("(hexlin.design skipped: pyarrow is not installed)")
    else:
        rows.append(("hexlin.design 64 designs", py + ["-m", "hexlin.design", str(study),
                                                       "--out", str(scratch / "design")],
                     "--no-plot"))
    return rows


def median_time(argv, repeat: int, cwd: Path) -> float:
    """Median wall time (s) of ``repeat`` runs of ``argv``; a failing run stops the script."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        done = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            sys.exit(f"{' '.join(argv)} failed ({done.returncode}): {done.stderr.strip()}")
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per command (default 5)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        rows = commands(scratch)
        for _, argv, no_plot in rows:  # warm the derivation cache
            median_time(argv, 1, scratch)
        results = []
        floor = None
        for label, argv, no_plot in rows:
            full = median_time(argv, args.repeat, scratch)
            floor = full if floor is None else floor
            lean = median_time(argv + [no_plot], args.repeat, scratch) if no_plot else None
            results.append((label, full, lean))
    print(f"median of {args.repeat} runs, {os.cpu_count()} cores, load average "
          + " ".join(f"{x:.1f}" for x in os.getloadavg()))
    if args.markdown:
        print("| command | end to end (s) | x floor | with --no-plot (s) | figures' share |")
        print("| --- | ---: | ---: | ---: | ---: |")
    for label, full, lean in results:
        share = f"{1 - lean / full:.0%}" if lean else "-"
        lean_text = f"{lean:.2f}" if lean else "-"
        if args.markdown:
            print(f"| `{label}` | {full:.2f} | {full / floor:.1f} | {lean_text} | {share} |")
        else:
            print(f"{label:34s} {full:7.2f} s  {full / floor:5.1f} x floor  "
                  f"--no-plot {lean_text:>5s} s  figures {share}")


if __name__ == "__main__":
    main()
