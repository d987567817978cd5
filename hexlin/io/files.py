"""Files: ``file = "..."`` references checked before they are read, and output files
written all-or-nothing (temporary names beside the targets, then renames).

Every ``file =`` reference of a sources or structure file is resolved by
:func:`referenced_file`, so a supplier's file cannot make hexlin read (and print) any
file the user can read. Every front end writes through :func:`atomic_write_all`, so an
error or an interrupt never leaves a half-written result.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import tempfile
from pathlib import Path

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows: renames are not locked
    fcntl = None
from ..errors import SHOWN_PATH_LIMIT, ModelError, shown, shown_path

#: Environment variable that, set to 1, lets ``file =`` references leave the folder of
#: the file that holds them (absolute paths, ``..``, symbolic links pointing elsewhere).
ALLOW_OUTSIDE_REFERENCES = "HEXLIN_ALLOW_OUTSIDE_REFERENCES"


def referenced_file(value, folder, field: str, suffixes, what: str) -> Path:
    """The file that a ``file = "..."`` reference names, checked before anything is read.

    The reference is resolved relative to ``folder`` (the referring file's) and must, after
    following symbolic links, stay inside it, unless the environment variable
    ``HEXLIN_ALLOW_OUTSIDE_REFERENCES=1`` is set; both the name given and the file it
    resolves to must end in one of ``suffixes``; it must be an existing regular file.
    Messages name the field, the reference and what was expected, never the content of
    any file.

    Parameters
    ----------
    value : object
        The reference as read from the description (a path string).
    folder : path-like or None
        The folder of the referring file (None: the current folder).
    field : str
        The field, for messages (``sources[0].file``, ``structure.file``).
    suffixes : sequence of str
        The accepted suffixes, lower case with the dot (``(".npz", ".op4")``).
    what : str
        What the file holds, for messages (``"a spectrum CSV"``).

    Returns
    -------
    pathlib.Path
        ``folder / value`` (not resolved, so messages show the name given).

    """
    kinds = " or ".join(suffixes)
    if not isinstance(value, str) or not value.strip() or "\0" in value:
        raise ModelError(f"{field}: must be the path of a {kinds} file ({what}), relative "
                         f"to the referring file's folder, got {shown(value)}")
    if Path(value).suffix.lower() not in suffixes:
        raise ModelError(f"{field}: must end in {kinds}, got {shown(value)}")
    base = Path(os.fspath(folder)) if folder is not None else Path(".")
    path = base / value
    resolved = Path(os.path.realpath(path))
    inside = resolved.is_relative_to(os.path.realpath(base))
    allowed = os.environ.get(ALLOW_OUTSIDE_REFERENCES, "").strip().lower() in (
        "1", "true", "yes", "on")
    if not inside and not allowed:
        raise ModelError(f"{field}: {shown(value)} resolves outside "
                         f"{shown_path(base)}, the folder of the referring file (after "
                         "following symbolic links); keep referenced files in that folder, or "
                         f"set {ALLOW_OUTSIDE_REFERENCES}=1 to allow references outside it")
    if resolved.suffix.lower() not in suffixes:
        raise ModelError(f"{field}: {shown(value)} is a link to a file that does not end in "
                         f"{kinds} ({what})")
    if not resolved.exists():
        raise ModelError(f"{field}: {shown_path(path)} does not exist ({what})")
    if not resolved.is_file():
        raise ModelError(f"{field}: {shown_path(path)} is not a regular file ({what})")
    return path


#: Suffix of hexlin's temporary files: ``.<target name>.<pid>.<random>.partial``.
PARTIAL_SUFFIX = ".partial"


#: Largest model, sources or study file read (bytes): a description is a few kB.
MAX_FILE_BYTES = 16 * 2 ** 20


def read_bytes(path, field: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file, at most ``limit`` of them, or a ModelError.

    A FIFO, a device (``/dev/zero``) or a folder is refused before anything is read.

    Parameters
    ----------
    path : path-like
        The file.
    field : str
        What the file is, for the message (``model``, ``sources``, ...).
    limit : int
        Largest size accepted (bytes).

    Returns
    -------
    bytes
    """
    text = os.fspath(path)
    where = shown_path(text)
    try:
        info = os.stat(text)
    except FileNotFoundError:
        raise ModelError(f"{field}: file {where} does not exist") from None
    except OSError as error:
        raise ModelError(f"{field}: cannot read {where}: {error.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ModelError(f"{field}: {where} is not a regular file")
    if info.st_size > limit:
        raise ModelError(f"{field}: {where} has {info.st_size} bytes, more than the "
                         f"{limit} accepted")
    try:
        with open(text, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as error:
        raise ModelError(f"{field}: cannot read {where}: {error.strerror}") from None
    if len(data) > limit:
        raise ModelError(f"{field}: {where} is larger than {limit} bytes")
    return data


def read_text(path, field: str, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file, at most ``limit`` bytes (:func:`read_bytes`).

    Parameters
    ----------
    path : path-like
        The file.
    field : str
        What the file is, for the message (``model``, ``sources``, ...).
    limit : int
        Largest size accepted (bytes).

    Returns
    -------
    str
    """
    try:
        return read_bytes(path, field, limit).decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError(f"{field}: {shown_path(path)} is not UTF-8 "
                         "text") from None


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


def _stage(path: Path, write):
    """Write ``path``'s content to a new, uniquely named file beside it; return that name
    and what ``write`` returned (a future when another process writes it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_partials(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=PARTIAL_SUFFIX,
                               dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)
        done = write(tmp)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return Path(tmp), done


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
    where = shown_path(text)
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
        Target path and ``write(temporary_path)``. A ``write`` that hands its file to
        another process returns a ``concurrent.futures.Future``: the file is done when
        the future is (its error is raised here), and the next writers run meanwhile.

    Returns
    -------
    list of pathlib.Path
    """
    from concurrent.futures import Future, wait

    targets = [Path(path) for path, _ in writers]
    for path in targets:
        if path.is_dir():
            raise IsADirectoryError(f"{shown_path(path)} is a folder")
    staged, pending = [], []
    try:
        for path, (_, write) in zip(targets, writers):
            tmp, done = _stage(path, write)
            staged.append((tmp, path))
            if isinstance(done, Future):
                pending.append(done)
        for done in pending:
            done.result()
        with _folders_locked(path.parent for path in targets):
            for tmp, path in staged:
                os.replace(tmp, path)
    finally:
        for done in pending:
            done.cancel()
        wait(pending)  # no other process writes a temporary file once it is removed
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


def npz_writer(arrays: dict, compressed: bool = True):
    """A ``write(path)`` callable for :func:`atomic_write_all` that saves numpy arrays.

    Parameters
    ----------
    arrays : dict
        Name -> ndarray (numeric: the file is read back without pickle).
    compressed : bool
        ``numpy.savez_compressed`` (default) or ``numpy.savez``.

    Returns
    -------
    callable
    """
    def write(tmp):
        import numpy as np

        with open(tmp, "wb") as stream:  # a file object: numpy adds no ".npz" to the name
            (np.savez_compressed if compressed else np.savez)(stream, **arrays)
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


def figure_writer(make, dpi: int = 110, pool=None):
    """A ``write(path)`` callable that draws a figure and saves it as PNG (Agg backend).

    Parameters
    ----------
    make : callable
        ``make()`` -> matplotlib Figure; called only when the file is written.
    dpi : int
        Resolution.
    pool : concurrent.futures.Executor, optional
        A process that draws it (:func:`hexlin.cli.common.figure_process`): ``make`` is
        then picklable (a module-level function, or a ``functools.partial`` of one), and
        ``write`` returns the drawing's future (:func:`atomic_write_all`).

    Returns
    -------
    callable
    """
    def write(tmp):
        if pool is not None:
            return pool.submit(save_figure, make, tmp, dpi)
        save_figure(make, tmp, dpi)
    return write


def save_figure(make, path, dpi: int) -> None:
    """Draw ``make()`` and save it as PNG at ``path`` (Agg backend), then close it.

    Parameters
    ----------
    make : callable
        ``make()`` -> matplotlib Figure.
    path : path-like
    dpi : int
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = make()
    try:
        fig.savefig(path, dpi=dpi, format="png")
    finally:
        plt.close(fig)


def write_plant(path, data: dict, names: dict, name: str) -> Path:
    """Write a plant's matrices and signal names, atomically, as ``.mat`` or ``.npz``.

    Parameters
    ----------
    path : path-like
        Ending in ``.mat`` (scipy.io.savemat, MATLAB 5 format: names as cell arrays of
        strings) or ``.npz`` (numpy.savez, names as string arrays).
    data : dict
        Arrays by key (``A``, ``B``, ...).
    names : dict
        Lists of strings by key (``input_names``, ...).
    name : str
        The plant's name (key ``name``).

    Returns
    -------
    pathlib.Path
    """
    import numpy as np

    path = Path(path)
    if path.suffix not in (".mat", ".npz"):
        raise ModelError(f"path: must end in .mat or .npz, got {str(path)!r}")

    def write(tmp):
        with open(tmp, "wb") as stream:
            if path.suffix == ".mat":
                import scipy.io
                cells = {k: np.array(v, dtype=object) for k, v in names.items()}
                scipy.io.savemat(stream, {**data, **cells, "name": name})
            else:
                np.savez(stream, **data, **{k: np.array(v) for k, v in names.items()},
                         name=np.array(name))
    return atomic_write(path, write)
