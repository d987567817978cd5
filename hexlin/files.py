"""Output files written all-or-nothing: temporary names beside the targets, then renames.

Every front end writes through :func:`atomic_write_all`, so an error or an interrupt
never leaves a half-written result.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows: renames are not locked
    fcntl = None
from .errors import ModelError, shown


#: Suffix of hexlin's temporary files: ``.<target name>.<pid>.<random>.partial``.
PARTIAL_SUFFIX = ".partial"


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (POSIX; elsewhere always True: nothing is removed)."""
    if os.name != "posix":  # pragma: no cover
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: it exists
        return True
    return True


def clean_stale_partials(path) -> list:
    """Remove the temporary files of ``path`` left by a hexlin process that died.

    Only names of hexlin's own pattern, ``.<name>.<pid>.<random>.partial`` beside
    ``path``, whose process no longer exists (a SIGKILL leaves them; an error or an
    interrupt removes its own).

    Parameters
    ----------
    path : path-like
        A target file.

    Returns
    -------
    list of pathlib.Path
        The files removed.
    """
    path = Path(path)
    removed = []
    prefix = f".{path.name}."
    try:
        names = os.listdir(path.parent)
    except OSError:
        return removed
    for name in names:
        if not (name.startswith(prefix) and name.endswith(PARTIAL_SUFFIX)):
            continue
        pid, dot, rest = name[len(prefix):-len(PARTIAL_SUFFIX)].partition(".")
        if not (dot and rest and pid.isdigit()) or _alive(int(pid)):
            continue
        try:
            os.unlink(path.parent / name)
            removed.append(path.parent / name)
        except OSError:
            pass
    return removed


def _stage(path: Path, write) -> Path:
    """Write ``path``'s content to a new, uniquely named file beside it; return that name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_partials(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=PARTIAL_SUFFIX,
                               dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)
        write(tmp)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return Path(tmp)


@contextlib.contextmanager
def _folders_locked(folders):
    """Hold an exclusive lock on each folder (flock on the folder itself, POSIX), so that
    two hexlin runs writing the same folder rename their file sets one after the other."""
    handles = []
    try:
        for folder in sorted({os.path.abspath(f) for f in folders}):
            if fcntl is None:
                break
            handle = os.open(folder, os.O_RDONLY)
            handles.append(handle)
            fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        for handle in handles:
            os.close(handle)  # closing releases the lock


def atomic_write(path: str | os.PathLike, write) -> Path:
    """Write a file through ``write(temporary_path)``, then rename it into place.

    Nothing half-written is left behind if ``write`` fails.

    Parameters
    ----------
    path : path-like
        Final file name; its folder is created if needed.
    write : callable
        Called with the temporary path; must create the file there.

    Returns
    -------
    pathlib.Path
    """
    return atomic_write_all([(path, write)])[0]


def atomic_write_all(writers) -> list:
    """Write several files so that either all are replaced or none is.

    Each file is first written to a temporary name of its own beside its target (unique
    per call, so concurrent runs never share one); only when all succeeded are they
    renamed into place, under a lock on their folders, so that the folder holds one
    run's complete set whatever else writes there. On any error or interrupt the
    temporary files are removed.

    Parameters
    ----------
    writers : sequence of (path-like, callable)
        Target path and ``write(temporary_path)``.

    Returns
    -------
    list of pathlib.Path
    """
    targets = [Path(path) for path, _ in writers]
    for path in targets:
        if path.is_dir():
            raise IsADirectoryError(f"{shown(os.fspath(path))} is a folder")
    staged = []
    try:
        for path, (_, write) in zip(targets, writers):
            staged.append((_stage(path, write), path))
        with _folders_locked(path.parent for path in targets):
            for tmp, path in staged:
                os.replace(tmp, path)
    finally:
        for tmp, _ in staged:
            if tmp.exists():
                tmp.unlink()
    return targets


def output_folder(text: str) -> Path:
    """The ``--out`` folder of a command line, as argparse's ``type``.

    An empty name (``--out ""``) would be the current folder, silently; it is refused.
    Write ``--out .`` for the current folder.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    pathlib.Path
    """
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError(f"must name a folder, got {shown(text)} (write . for "
                                         "the current folder)")
    return Path(text)


def output_file(text: str) -> Path:
    """An output file option of a command line (``-o``, ``--png``), as argparse's ``type``.

    An empty name would fail only when the results are written ("cannot write"), after
    the work; it is refused while the arguments are parsed, as is a name ending in a
    path separator (a folder).

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    pathlib.Path
    """
    import argparse

    if not text.strip() or text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"must name a file, got {shown(text)}")
    return Path(text)


def json_writer(data):
    """A ``write(path)`` callable for :func:`atomic_write_all` that dumps JSON.

    Parameters
    ----------
    data : object
        JSON-serialisable data. A NaN or an infinity is a ModelError naming its key
        path (``results[0].band_rms.Fx``), and the file is not written.

    Returns
    -------
    callable
    """
    def write(tmp):
        with open(tmp, "w") as stream:
            try:
                json.dump(data, stream, indent=1, allow_nan=False)
            except ValueError:  # json's message names no field; a traceback in a CLI
                where = _non_finite(data)
                if where is None:
                    raise
                raise ModelError(f"JSON output: {where or 'the value'} is not a finite number "
                                 "(inf or nan); nothing was written") from None
            stream.write("\n")
    return write


def _non_finite(data, where=""):
    """The key path (``results[0].band_rms.Fx``) of the first inf or nan in ``data``, or
    None."""
    if isinstance(data, float):
        return None if math.isfinite(data) else where
    if isinstance(data, dict):
        items = ((f"{where}.{k}" if where else str(k), v) for k, v in data.items())
    elif isinstance(data, (list, tuple)):
        items = ((f"{where}[{i}]", v) for i, v in enumerate(data))
    else:
        return None
    for key, value in items:
        found = _non_finite(value, key)
        if found is not None:
            return found
    return None


def text_writer(text: str):
    """A ``write(path)`` callable for :func:`atomic_write_all` that writes text.

    Parameters
    ----------
    text : str
        The file's content.

    Returns
    -------
    callable
    """
    def write(tmp):
        with open(tmp, "w") as stream:
            stream.write(text)
    return write


def figure_writer(make, dpi: int = 110):
    """A ``write(path)`` callable that draws a figure and saves it as PNG (Agg backend).

    Parameters
    ----------
    make : callable
        ``make()`` -> matplotlib Figure; called only when the file is written.
    dpi : int
        Resolution.

    Returns
    -------
    callable
    """
    def write(tmp):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig = make()
        try:
            fig.savefig(tmp, dpi=dpi, format="png")
        finally:
            plt.close(fig)
    return write
