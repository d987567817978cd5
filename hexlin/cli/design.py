"""``python -m hexlin.design STUDY.toml --out DIR [--workers N | --scheduler ADDRESS] [--resume]``.

Runs a design study (see the guide page docs/guide/design.md) and writes
``results.parquet``, ``pareto.csv``, ``best_<k>.toml`` model files and figures into DIR.
Progress (designs/s, ETA) goes to stderr. Ctrl-C keeps every finished chunk in
``DIR/chunks/``; ``--resume`` continues (a run without it refuses an interrupted run's
chunks). One run at a time writes DIR.
Bad input prints one line ``hexlin.design: error: <field>: <what>`` and exits with 2.
"""

from __future__ import annotations

import sys
from concurrent.futures import BrokenExecutor
from pathlib import Path

from ..errors import ModelError
from . import common


def parser() -> common.Parser:
    """The command-line parser.

    Returns
    -------
    hexlin.cli.common.Parser
    """
    p = common.Parser(prog="python -m hexlin.design", description=__doc__.split("\n\n")[1])
    p.add_argument("study", type=common.input_file, help="study file (TOML)")
    common.add_out(p, "hexlin-design", "output folder (default hexlin-design)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=common.number_type(integer=True), default=None,
                       help="evaluate chunks on a local process pool of N workers")
    group.add_argument("--scheduler", default=None,
                       help="address of a dask.distributed scheduler (tcp://host:port)")
    p.add_argument("--resume", action="store_true",
                   help="reuse the finished chunks of an interrupted run in --out")
    common.add_no_plot(p, "write the tables and model files only, no PNG figures")
    return p


def _design(args) -> int:
    """Run the study and print where the outputs are; return the exit status."""
    from ..design.core import check_workers, connect_scheduler, ignore_sigint
    from ..design.results import require
    from ..design.study import check_storage, load_study, run_study

    if args.workers is not None:
        check_workers(args.workers)
    study = load_study(args.study)  # validated before anything is written
    check_storage(study, args.out)
    require("pyarrow")
    if study.method == "nsga2":
        require("pymoo")
    common.check_folder(args.out)
    if args.resume and not (args.out / "chunks" / "study.json").exists():
        raise ModelError(f"--resume: {str(args.out)!r} holds no chunks of a study; "
                         "run without --resume")
    executor = client = None
    try:
        if args.workers is not None and args.workers > 1:
            import concurrent.futures

            executor = concurrent.futures.ProcessPoolExecutor(args.workers,
                                                              initializer=ignore_sigint)
        elif args.scheduler is not None:
            client = connect_scheduler(args.scheduler)
            executor = client
        try:
            result = run_study(study, args.out, executor=executor, resume=args.resume,
                               figures=not args.no_plot)
        except BrokenExecutor as error:
            raise ModelError(f"--workers: a worker process died ({error}); the finished "
                             "chunks are kept, rerun with --resume") from None
        except KeyboardInterrupt:
            print(f"hexlin.design: interrupted; the finished chunks are kept in "
                  f"{args.out / 'chunks'}; rerun with --resume to continue", file=sys.stderr)
            return 130
    finally:
        if client is not None:
            client.close()
        elif executor is not None:
            executor.shutdown(cancel_futures=True)
    print(f"{result['designs']} designs ({result['reused_chunks']} chunks reused), "
          f"{len(result['pareto'])} in the Pareto set; wrote " + ", ".join(
              Path(f).name for f in result["files"]) + f" in {args.out}")
    return 0


run, main = common.entry_points("hexlin.design", parser, _design)
