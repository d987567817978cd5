"""Output files written all-or-nothing: temporary names beside the targets, then renames.

Every front end writes through :func:`atomic_write_all`, so an error or an interrupt
never leaves a half-written result.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from pathlib import Path

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows: renames are not locked
    fcntl = None
from .errors import SHOWN_PATH_LIMIT, ModelError, shown


def _stage(path: Path, write) -> Path:
    """Write ``path``'s content to a new, uniquely named file beside it; return that name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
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


@contextlib.contextmanager
def run_lock(path: str | os.PathLike, what: str):
    """Hold an exclusive lock for a whole run, or refuse at once if another run holds it.

    ``path`` is a lock file (created if needed, never removed: removing it would let a
    third run lock a new file while the second still holds the old one). The lock is
    ``flock`` on it (POSIX; none on Windows), so it goes when the process ends, however.
    It is not the lock of :func:`atomic_write_all` (on the folder itself), which a run
    holding this one may take.

    Parameters
    ----------
    path : path-like
        The lock file, e.g. ``OUT/.hexlin-design.lock``; its folder must exist.
    what : str
        The program, for the message (``hexlin.design``).

    Yields
    ------
    None

    Raises
    ------
    ModelError
        ``--out: another hexlin.design run is writing 'DIR' ...`` while another run holds
        the lock, or the lock file cannot be opened.
    """
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    text = os.fspath(path)
    folder = os.path.dirname(text) or "."
    where = shown(text, SHOWN_PATH_LIMIT)
    flags = os.O_RDWR | os.O_CREAT | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0)
    try:
        handle = os.open(text, flags | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError as error:
        raise ModelError(f"--out: cannot open the lock file {where}: "
                         f"{error.strerror}") from None
    try:
        if not stat.S_ISREG(os.fstat(handle).st_mode):
            raise ModelError(f"--out: the lock file {where} is not a regular file; "
                             "move it away or choose another --out")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ModelError(f"--out: another {what} run is writing "
                             f"{shown(folder, SHOWN_PATH_LIMIT)} (it holds "
                             f"{shown(os.path.basename(text))}); wait for it to end or "
                             "choose another --out") from None
        yield
    finally:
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


def json_writer(data):
    """A ``write(path)`` callable for :func:`atomic_write_all` that dumps JSON.

    Parameters
    ----------
    data : object
        JSON-serialisable data (no NaN or Infinity).

    Returns
    -------
    callable
    """
    def write(tmp):
        with open(tmp, "w") as stream:
            json.dump(data, stream, indent=1, allow_nan=False)
            stream.write("\n")
    return write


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
