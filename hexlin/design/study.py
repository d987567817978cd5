"""Design studies: TOML study files, sampling, optimisers, the Pareto set, outputs.

A study file (documented in the README) names a starting model, parameter ranges or
value lists, objectives, constraints and a search (``grid``, ``sobol``, ``lhs``,
``differential_evolution``, ``nsga2``). :func:`run_study` evaluates it chunk by chunk
(every finished chunk is written atomically to ``OUT/chunks/``, so an interrupted study
resumes), then writes ``results.parquet``, ``pareto.csv``, the best designs as model
TOML files and figures, all or nothing.

A run holds a lock on ``OUT`` from start to end (``OUT/.hexlin-design.lock``), records
what its chunks were made from and which chunk files it wrote in ``OUT/chunks/study.json``
and the outputs it wrote in ``OUT/.hexlin-design.json``: only files recorded there are
ever replaced or removed.

The parts, one module each: the study file (:mod:`hexlin.design.study_file`:
:func:`load_study`, :class:`Study`), the chunk store and records
(:mod:`hexlin.design.chunks`), the search methods (:mod:`hexlin.design.search`), the
Pareto set and the best designs (:mod:`hexlin.design.pareto`) and the outputs
(:mod:`hexlin.design.outputs`); their public names are importable from here too.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from ..errors import ModelError, ModelWarning, shown_path
from ..description.toml import model_toml
from ..files import atomic_write_all, json_writer, run_lock
from ..progress import Progress

from .chunks import (LOCK, MANIFEST, OUTPUT_NAME, ChunkStore, check_storage, read_record,
                     storage_estimate)
from .outputs import output_writers, read_results
from .pareto import choose_best, feasible, hypervolume_2d, objective_matrix, pareto_mask
from .results import require
from .search import Evaluator, run_search, sample_chunks
from .study_file import (MAX_BEST, MAX_CHUNK_SIZE, MAX_DESIGNS, MAX_GRID_POINTS,
                         MAX_POPULATION, SEARCHES, Parameter, Study, grid_size, load_study)


def run_study(study: Study, out, executor=None, resume: bool = False, stream=None,
              figures: bool = True) -> dict:
    """Run a study and write its outputs into ``out``.

    The run holds ``OUT/.hexlin-design.lock`` from start to end (a second run into the
    same folder is refused at once). The final files are written all or nothing; only
    then are the files an earlier run recorded writing (``OUT/.hexlin-design.json``)
    and this run does not write removed. Nothing else in ``out`` is touched.

    Parameters
    ----------
    study : Study
    out : path-like
        Output folder: ``chunks/`` (kept after the run, see :class:`ChunkStore`), then
        ``results.parquet``, ``pareto.csv``, ``best_<k>.toml``, ``pareto.png``,
        ``parallel.png`` (more than two objectives), ``bode.png``, ``geometry.png``.
    executor : concurrent.futures.Executor or distributed.Client, optional
    resume : bool
        Reuse the finished chunks of an earlier, interrupted run.
    stream : file, optional
        Progress output (default stderr).
    figures : bool
        Draw the PNG figures (False: the tables and model files only; the figures an
        earlier run wrote are then removed with its other outputs).

    Returns
    -------
    dict
        ``designs`` (count), ``pareto`` (row indices), ``best`` (row indices), ``files``,
        ``reused_chunks``.

    Raises
    ------
    ModelError
        Another run holds the folder, a record in it is not hexlin's, its chunks are of
        another study (``--resume``) or of an interrupted run (without ``--resume``).
    """
    pq = require("pyarrow.parquet")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ModelError(f"--out: {shown_path(out)} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    with run_lock(out / LOCK, "hexlin.design"):
        return _run_locked(pq, study, out, executor, resume, stream, figures)


def _recorded_outputs(out: Path) -> list:
    """Names of the outputs an earlier run recorded writing in ``out`` (only hexlin's)."""
    path = out / MANIFEST
    data = read_record(path, "--out")
    if data is None:
        return []
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ModelError(f"--out: {shown_path(path)} is not a hexlin record (files must be a "
                         "list of names); move it away or choose another --out")
    return [f for f in files if OUTPUT_NAME.match(f)]


def _run_locked(pq, study, out, executor, resume, stream, figures=True) -> dict:
    earlier = _recorded_outputs(out)  # refused now if unreadable, not after the run
    store = ChunkStore(out / "chunks", study, resume)
    progress = Progress("hexlin.design", study.budget, "designs", stream=stream)
    evaluator = Evaluator(study, store, executor, progress)
    try:
        run_search(study, evaluator)
    finally:
        progress.close()
    keys = list(range(evaluator.key))
    for k in keys:  # each chunk still holds what this run evaluated
        store.verify(k)
    writers, summary = output_writers(pq, study, store, keys, out, figures)
    files = [Path(p) for p, _ in writers]
    names = [p.name for p in files]
    records = [(out / MANIFEST, json_writer({"format": 1, "files": names})),
               (store.meta, json_writer(store.record(complete=True, keys=keys)))]
    atomic_write_all(writers + records)
    # only now, with the new set in place: what earlier runs recorded and this one did not
    stale = [out / name for name in earlier if name not in names]
    stale += [store.path(k) for k in sorted(store.recorded - set(keys))]
    for path in stale:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as error:
            warnings.warn(f"--out: could not remove {shown_path(path)} of an earlier run: "
                          f"{error.strerror}", ModelWarning, stacklevel=2)
    return {**summary, "files": [str(p) for p in files], "reused_chunks": store.reused}


__all__ = ["MAX_BEST", "MAX_CHUNK_SIZE", "MAX_DESIGNS", "MAX_GRID_POINTS", "MAX_POPULATION",
           "SEARCHES", "ChunkStore", "Parameter", "Study", "check_storage", "choose_best",
           "feasible", "grid_size", "hypervolume_2d", "load_study", "model_toml",
           "objective_matrix", "pareto_mask", "read_results", "run_study", "sample_chunks",
           "storage_estimate"]
