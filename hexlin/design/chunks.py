"""A study's chunks on disk: the chunk store (``OUT/chunks/``, atomic, resumable), the
JSON records hexlin writes beside its outputs, and the outputs' size against the free
disk space.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import numpy as np

from ..errors import ModelError, shown, shown_path
from ..description.toml import read_text

from .results import DesignTable, require
from .study_file import Study

#: The chunks' record in ``OUT/chunks/`` (what they were made from, which files a run wrote).
RECORD = "study.json"
RECORD_FORMAT = 2
#: The record of the outputs a run wrote in ``OUT`` (only those are ever removed).
MANIFEST = ".hexlin-design.json"
#: Held (flock) by a run from start to end.
LOCK = ".hexlin-design.lock"
#: Largest record read (bytes).
MAX_RECORD_BYTES = 16 * 2 ** 20
OUTPUT_NAME = re.compile(r"^(?:results\.parquet|pareto\.csv|best_[1-9][0-9]*\.toml|"
                         r"(?:pareto|parallel|bode|geometry|trade|pareto_margins)\.png)$")
CHUNK_NAME = re.compile(r"^chunk-([0-9]{6,})\.parquet$")
#: What each part of :meth:`Study.fingerprint` is, for a refused ``--resume``.
CHANGED = {"designs": "the study's parameters, search or objectives changed",
           "model": "the study's base model changed",
           "metrics": "the metric options changed"}


def storage_estimate(study: Study) -> int:
    """Bytes a study's outputs take on disk, estimated before it runs.

    Every design row holds its parameters and metrics as 8-byte numbers, ``valid`` and
    ``reason`` (about 17 bytes when empty), once in ``chunks/`` and once in
    ``results.parquet`` (Parquet's compression only lowers this).

    Parameters
    ----------
    study : Study

    Returns
    -------
    int
    """
    row = 8 * (len(study.parameters) + len(study.options.columns)) + 17
    return 2 * row * study.budget


def check_storage(study: Study, out) -> None:
    """Refuse a study whose outputs (:func:`storage_estimate`) exceed the free disk space
    of the output folder (or of its nearest existing parent).

    Parameters
    ----------
    study : Study
    out : path-like
        The ``--out`` folder.

    Raises
    ------
    ModelError
        ``search.budget: 1000000000 designs need about 880 GB in ...; 71 GB free ...``.
    """
    import shutil

    folder = Path(out).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    need = storage_estimate(study)
    if need > free:
        raise ModelError(f"search.budget: {study.budget} designs need about "
                         f"{need / 1e9:.3g} GB for chunks/ and results.parquet in "
                         f"{str(out)!r}, but only {free / 1e9:.3g} GB are free there; lower "
                         "search.budget or choose another --out")


def read_record(path, field: str):
    """A JSON record hexlin wrote (``chunks/study.json``, ``.hexlin-design.json``).

    Read through :func:`hexlin.io.files.read_text` (a regular file, at most
    :data:`MAX_RECORD_BYTES`, UTF-8): a FIFO, ``/dev/zero`` or a folder is refused
    before anything is read.

    Parameters
    ----------
    path : path-like
        The record.
    field : str
        The option it belongs to, for the message (``--out``, ``--resume``).

    Returns
    -------
    dict or None
        The JSON object, or None if there is no file.

    Raises
    ------
    ModelError
        One line naming the file, e.g. ``--resume: 'out/chunks/study.json' is not a
        hexlin record (not JSON: ...); move it away or choose another --out``.
    """
    if not os.path.lexists(path):
        return None
    text = read_text(path, field, MAX_RECORD_BYTES)

    def refuse(why):
        return ModelError(f"{field}: {shown_path(path)} is not a hexlin record ({why}); "
                          "move it away or choose another --out")

    try:
        data = json.loads(text)
    except ValueError as error:
        raise refuse(f"not JSON: {str(error)[:80]}") from None
    except RecursionError:
        raise refuse("not JSON: nested too deeply") from None
    if not isinstance(data, dict):
        raise refuse(f"a JSON {type(data).__name__}, not an object")
    return data


def _chunk_record(data, path, field):
    """The chunk keys a valid ``study.json`` lists (a set), its fingerprint and whether
    its run finished; an earlier hexlin's record (``sha256`` only) gives no keys."""
    if data is None:
        return set(), None, True
    if data.get("format") != RECORD_FORMAT:
        if isinstance(data.get("sha256"), str):  # hexlin before the chunk records
            return set(), None, True
        raise ModelError(f"{field}: {shown_path(path)} is not a hexlin record (format "
                         f"{shown(data.get('format'))}, expected {RECORD_FORMAT}); move it "
                         "away or choose another --out")
    fingerprint, spans, complete = (data.get("fingerprint"), data.get("chunks"),
                                    data.get("complete"))
    good = (isinstance(fingerprint, dict) and isinstance(complete, bool)
            and isinstance(spans, list) and all(isinstance(v, str) for v in fingerprint.values())
            and all(isinstance(span, list) and len(span) == 2
                    and all(type(k) is int for k in span) and 0 <= span[0] < span[1]
                    for span in spans))
    if not good:
        raise ModelError(f"{field}: {shown_path(path)} is not a hexlin record (bad "
                         "fingerprint, chunks or complete); move it away or choose another "
                         "--out")
    keys = set()
    for a, b in spans:
        keys.update(range(a, b))
    return keys, fingerprint, complete


def _spans(keys) -> list:
    """Sorted keys as ``[start, stop)`` spans (the record stays small)."""
    spans = []
    for k in sorted(keys):
        if spans and spans[-1][1] == k:
            spans[-1][1] = k + 1
        else:
            spans.append([k, k + 1])
    return spans


def _params_digest(params: dict) -> str:
    """SHA-256 of a chunk's parameter columns (names and values)."""
    h = hashlib.sha256()
    for name in sorted(params):
        values = np.asarray(params[name])
        h.update(f"{name}\0{len(values)}\0".encode())
        if values.dtype == object or values.dtype.kind in "US":
            h.update("\0".join(map(str, values)).encode())
        else:
            h.update(np.ascontiguousarray(values, dtype=float).tobytes())
    return h.hexdigest()


class ChunkStore:
    """Finished chunks as Parquet files in ``OUT/chunks/`` (atomic, resumable).

    ``chunks/study.json`` records what the chunks are made from
    (:meth:`Study.fingerprint`), the chunk files this store wrote and whether the run
    finished; only recorded files are reused, replaced or removed.

    Parameters
    ----------
    folder : path-like
        The ``chunks`` folder.
    study : Study
    resume : bool
        Reuse the recorded chunks of an earlier run of the same study. Without it, the
        chunks of a finished run are removed and a new run starts; an interrupted run's
        are kept and the run is refused (continue it with ``--resume``).

    Raises
    ------
    ModelError
        A record that is not hexlin's, chunks of another study (``--resume``, naming what
        changed), an interrupted run's chunks (no ``--resume``), or a chunk file the
        record does not list.
    """

    def __init__(self, folder, study: Study, resume: bool):
        self.folder = Path(folder)
        self.study = study
        self.pq = require("pyarrow.parquet")
        self.pa = require("pyarrow")
        self.meta = self.folder / RECORD
        self.fingerprint = study.fingerprint()
        field = "--resume" if resume else "--out"
        recorded, fingerprint, complete = _chunk_record(read_record(self.meta, field),
                                                        self.meta, field)
        shown_folder = shown_path(self.folder)
        if resume:
            if not os.path.lexists(self.meta):
                raise ModelError(f"--resume: {shown_folder} holds no chunks of a study; "
                                 "run without --resume")
            if fingerprint is None:
                raise ModelError(f"--resume: the chunks in {shown_folder} were made by an "
                                 "earlier hexlin that did not record their model; move them "
                                 "away and run without --resume, or change --out")
            self._check_fingerprint(fingerprint, shown_folder)
        on_disk = self._files()
        for key, path in sorted(on_disk.items()):
            if key not in recorded:
                raise ModelError(f"--out: {shown_path(path)} is not a chunk file that "
                                 f"{shown_path(self.meta)} records hexlin writing; move it "
                                 "away or choose another --out")
        if not resume:
            left = sorted(set(on_disk) & recorded)
            if left and not complete:
                raise ModelError(f"--out: {shown_folder} holds {len(left)} chunks of an "
                                 "interrupted run; continue it with --resume, or move the "
                                 "folder away (or choose another --out) to start over")
            for key in left:  # a finished run's: results.parquet holds them
                on_disk[key].unlink()
            recorded = set()
        self.recorded = recorded
        self.expected = {}
        self.reused = 0
        self.folder.mkdir(parents=True, exist_ok=True)
        self._write_record(complete=False)

    def _check_fingerprint(self, old, shown_folder):
        new = self.fingerprint
        reasons = [CHANGED[k] for k in CHANGED if old.get(k) != new[k]]
        if old.get("hexlin") != new["hexlin"]:
            reasons.append(f"they were made by hexlin {shown(old.get('hexlin'))}, this is "
                           f"hexlin {new['hexlin']}")
        if reasons:
            what = "model" if reasons == [CHANGED["model"]] else "study"
            raise ModelError(f"--resume: the chunks in {shown_folder} were made from a "
                             f"different {what} ({'; '.join(reasons)}); run without --resume "
                             "or change --out")

    def _files(self) -> dict:
        """Chunk files in the folder, by key."""
        if not self.folder.is_dir():
            return {}
        out = {}
        for path in self.folder.iterdir():
            match = CHUNK_NAME.match(path.name)
            if match:
                out[int(match.group(1))] = path
        return out

    def record(self, complete: bool, keys=None) -> dict:
        """The content of ``chunks/study.json``.

        Parameters
        ----------
        complete : bool
            The run finished (its outputs are written).
        keys : iterable of int, optional
            The chunk files listed (default: every one this store wrote or reused).

        Returns
        -------
        dict
        """
        return {"format": RECORD_FORMAT, "study": str(self.study.path),
                "fingerprint": self.fingerprint,
                "chunks": _spans(self.recorded if keys is None else keys),
                "complete": complete}

    def _write_record(self, complete: bool) -> None:
        text = json.dumps(self.record(complete), indent=1) + "\n"
        self._atomic(self.meta, lambda tmp: Path(tmp).write_text(text))

    def path(self, key: int) -> Path:
        """File of chunk ``key``.

        Parameters
        ----------
        key : int
            0-based chunk index: chunks are numbered in the order the study evaluates
            them (a sampling study's blocks of ``chunk_size`` designs, an optimiser's
            successive batches).

        Returns
        -------
        Path
            ``folder / "chunk-NNNNNN.parquet"``, the index zero-padded to 6 digits.
        """
        return self.folder / f"chunk-{key:06d}.parquet"

    @staticmethod
    def _atomic(path, write):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            write(tmp)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()

    def load(self, key: int, params: dict):
        """The stored columns of chunk ``key`` if it holds exactly ``params``, else None.

        Only a chunk file the record lists is read.

        Parameters
        ----------
        key : int
        params : dict

        Returns
        -------
        dict or None
        """
        path = self.path(key)
        if key not in self.recorded or not path.exists():
            return None
        try:
            table = DesignTable.from_arrow(self.pq.read_table(path))
        except Exception:
            return None
        for name, values in params.items():
            if name not in table or len(table[name]) != len(values):
                return None
            stored = table[name]
            if values.dtype == object or stored.dtype == object:
                if list(stored) != list(values):
                    return None
            elif not np.array_equal(stored, values):
                return None
        self.reused += 1
        self.expected[key] = _params_digest(params)
        return {k: table[k] for k in table.columns if k not in params}

    def save(self, key: int, params: dict, columns: dict) -> None:
        """Write chunk ``key`` atomically (temporary name, then rename).

        The record lists the file before it is written, so that no chunk file of this
        run is ever unrecorded.

        Parameters
        ----------
        key : int
        params, columns : dict
        """
        table = DesignTable({**params, **columns}).to_arrow()
        if key not in self.recorded:
            self.recorded.add(key)
            self._write_record(complete=False)
        self._atomic(self.path(key), lambda tmp: self.pq.write_table(table, tmp))
        self.expected[key] = _params_digest(params)

    def verify(self, key: int, table=None) -> None:
        """Check that chunk ``key`` still holds the designs this run evaluated.

        Parameters
        ----------
        key : int
        table : pyarrow.Table, optional
            The chunk, if already read (else its parameter columns are read).

        Raises
        ------
        ModelError
            ``--out: 'OUT/chunks/chunk-000003.parquet' no longer holds ...``.
        """
        path = self.path(key)
        names = self.study_parameter_names()
        try:
            if table is None:
                table = self.pq.read_table(path, columns=names)
            params = DesignTable.from_arrow(table.select(names)).to_dict()
            same = _params_digest(params) == self.expected.get(key)
        except Exception:  # missing, unreadable, other columns
            same = False
        if not same:
            raise ModelError(f"--out: {shown_path(path)} no longer holds the designs this "
                             "run evaluated (did another run write into the folder?); "
                             "nothing was written, run again")

    def study_parameter_names(self) -> list:
        """Names of the parameter columns of every chunk (with ``bc`` if it is fixed)."""
        names = [p.name for p in self.study.parameters]
        return names + (["bc"] if self.study.bc is not None else [])

    def keys(self) -> list:
        """Indices of the stored chunks, sorted."""
        return sorted(self._files())


__all__ = ["CHUNK_NAME", "LOCK", "MANIFEST", "MAX_RECORD_BYTES", "OUTPUT_NAME", "RECORD",
           "RECORD_FORMAT", "ChunkStore", "check_storage", "read_record", "storage_estimate"]
