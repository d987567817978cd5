"""The derivation cache on disk: generated code keyed on the symbolic source and versions.

Deriving the link equations, ``cse`` and ``lambdify`` cost seconds per boundary
condition (pin-pin most), and every process-pool worker would pay them again. The
generated source text is therefore stored once per key in the user's cache directory:

- ``HEXLIN_CACHE_DIR`` if set (tests point it at a temporary directory), else
- ``platformdirs.user_cache_dir("hexlin")`` if platformdirs is installed, else
- ``$XDG_CACHE_HOME/hexlin`` or ``~/.cache/hexlin``.

The key is a hash of the files of :mod:`hexlin.symbolic` (the derivation, the code
generator and the numeric kernels) and of the hexlin, SymPy, NumPy and numba versions,
so a changed equation or library never reuses stale code. Writes go to a temporary
file in the same directory followed by :func:`os.replace` (atomic), so processes that
start at once either find a whole entry or write the same one. ``HEXLIN_CACHE_DIR=off``
disables the cache.

A damaged entry never breaks a run: each entry carries a SHA-256 of its value, and an
entry that cannot be read, fails its checksum or cannot be used (:func:`cached_json`'s
``use`` raises) is deleted, rebuilt and stored again, with one :class:`CacheWarning`.

Only text that hexlin generated itself is stored (Python source of the numeric
functions and JSON metadata); it is executed when loaded, like any cached bytecode.
So the cache is used only while its folders are private (POSIX): owned by the user
and not writable by group or others. hexlin creates them so (mode 0700); a folder that
anyone else could write to (where someone could plant code for hexlin to run) is not
used: one warning, then the process derives without a cache.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import pathlib
import stat
import tempfile
import warnings

from ..errors import CacheWarning

_SOURCES = ("links.py", "codegen.py", "_kernels.py", "_kernels_compliant.py", "cache.py")

#: Messages already warned about in this process (each is given once).
_WARNED: set = set()

#: Announces, at INFO level and once per process, that a derivation (seconds to a
#: minute) is about to start because the cache has no entry. The library prints nothing;
#: the command lines show it on a terminal (:func:`hexlin.cli.common.main`).
DERIVATION_LOG = logging.getLogger("hexlin.derivation")
_ANNOUNCED: list = []


def warn_once(message: str) -> None:
    """Issue ``message`` as a :class:`~hexlin.errors.CacheWarning`, once per process.

    Parameters
    ----------
    message : str
        One line.
    """
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, CacheWarning, stacklevel=3)


def cache_root() -> pathlib.Path | None:
    """The cache directory (not created), or None when disabled (``HEXLIN_CACHE_DIR=off``).

    Returns
    -------
    pathlib.Path or None
    """
    env = os.environ.get("HEXLIN_CACHE_DIR")
    if env:
        if env.strip().lower() in ("off", "0", "none", "false"):
            return None
        return pathlib.Path(env).expanduser()
    try:
        import platformdirs
        return pathlib.Path(platformdirs.user_cache_dir("hexlin"))
    except ImportError:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        return pathlib.Path(base) / "hexlin"


def _version(module: str) -> str:
    try:
        from importlib.metadata import version
        return version(module)
    except Exception:
        return "absent"


@functools.cache
def source_key() -> str:
    """Hash of the symbolic layer's files and the library versions (hex, 16 digits).

    Returns
    -------
    str
    """
    here = pathlib.Path(__file__).parent
    h = hashlib.sha256()
    for name in _SOURCES:
        h.update(name.encode())
        h.update((here / name).read_bytes())
    import numpy
    # SymPy's version from its metadata: a warm start never imports SymPy
    for part in (_version("hexlin"), _version("sympy"), numpy.__version__, _version("numba")):
        h.update(str(part).encode())
    return h.hexdigest()[:16]


def private_dir(path: pathlib.Path, parents: bool = False) -> bool:
    """Create ``path`` (mode 0700) if missing; True if it is a folder only this user can write.

    A folder that is group- or world-writable or owned by another user is refused with
    one :class:`~hexlin.errors.CacheWarning` (code planted there would be executed).
    Outside POSIX only existence is checked.

    Parameters
    ----------
    path : pathlib.Path
        The folder.
    parents : bool
        Create missing parent folders too (with the default mode).

    Returns
    -------
    bool
    """
    try:
        if parents:
            path.parent.mkdir(parents=True, exist_ok=True)
        path.mkdir(mode=0o700, exist_ok=True)
        info = os.stat(path)
    except OSError:
        return False
    if not stat.S_ISDIR(info.st_mode):
        return False
    if os.name != "posix":
        return True
    if info.st_uid != os.geteuid():
        problem = f"is owned by another user (uid {info.st_uid})"
    elif info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        problem = f"is writable by others (mode {stat.S_IMODE(info.st_mode):04o})"
    else:
        return True
    warn_once(f"the derivation cache folder {os.fspath(path)} {problem}, so it is "
              "not used and equations are derived without a cache; make it private "
              "(chmod go-w) or set HEXLIN_CACHE_DIR")
    return False


def entry_dir() -> pathlib.Path | None:
    """The directory of the current key (created), or None if the cache is unusable.

    Unusable: disabled, not creatable, or not private (:func:`private_dir`).

    Returns
    -------
    pathlib.Path or None
    """
    root = cache_root()
    if root is None or not private_dir(root, parents=True):
        return None
    path = root / source_key()
    return path if private_dir(path) else None


def write_text(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file, then os.replace).

    Parameters
    ----------
    path : pathlib.Path
        The file (its directory must exist).
    text : str
        The contents (UTF-8).
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _digest(value) -> str:
    """SHA-256 of the canonical JSON of ``value`` (floats round-trip exactly)."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def discard(path: pathlib.Path, reason: str) -> None:
    """Delete the damaged cache file ``path`` (if it can be) and warn once, one line.

    Parameters
    ----------
    path : pathlib.Path
        The entry.
    reason : str
        What was wrong with it.
    """
    try:
        path.unlink()
    except OSError:
        pass
    reason = " ".join(reason.split())  # one line
    warn_once(f"derivation cache entry {os.fspath(path)} was unusable ({reason}); "
              "it is rebuilt")


def load_json(name: str):
    """The JSON entry ``name`` of the current key, or None (missing or damaged).

    A damaged entry (unreadable, not UTF-8 JSON, of the wrong shape or failing its
    checksum) is deleted (:func:`discard`).

    Parameters
    ----------
    name : str
        Entry name (a file name without suffix).
    """
    d = entry_dir()
    if d is None:
        return None
    path = d / f"{name}.json"
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as error:
        discard(path, f"unreadable: {error.strerror}")
        return None
    try:
        entry = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError):  # UnicodeDecodeError is a ValueError
        discard(path, "not UTF-8 JSON")
        return None
    if not (isinstance(entry, dict) and set(entry) == {"sha256", "value"}
            and entry["sha256"] == _digest(entry["value"])):
        discard(path, "not a hexlin entry or its checksum does not match")
        return None
    return entry["value"]


def store_json(name: str, value) -> None:
    """Store ``value`` as the JSON entry ``name`` (silently skipped if not writable).

    Parameters
    ----------
    name : str
        Entry name (a file name without suffix).
    value : object
        JSON-serialisable.
    """
    d = entry_dir()
    if d is None:
        return
    try:
        write_text(d / f"{name}.json", json.dumps({"sha256": _digest(value), "value": value}))
    except OSError:
        pass


def cached_json(name: str, build, use=None):
    """``use(build())`` through the cache: load entry ``name`` or build and store it.

    Any failure to load or use a stored entry is a miss: the entry is deleted, rebuilt
    and stored again (one :class:`~hexlin.errors.CacheWarning`).

    Parameters
    ----------
    name : str
        Entry name (a file name without suffix).
    build : callable
        Returns a JSON-serialisable value.
    use : callable, optional
        Turns the value into what the caller needs (e.g. compiles its source); an
        exception it raises on a stored value marks the entry as damaged. Default:
        the value itself.

    Returns
    -------
    object
        ``use(value)``.
    """
    use = use or (lambda value: value)
    value = load_json(name)
    if value is not None:
        try:
            return use(value)
        except Exception as error:
            d = entry_dir()
            if d is not None:
                discard(d / f"{name}.json", f"{type(error).__name__}: {error}"[:100])
    _announce_derivation()
    value = build()
    store_json(name, value)
    return use(value)


def _announce_derivation() -> None:
    if _ANNOUNCED:
        return
    _ANNOUNCED.append(True)
    if entry_dir() is None:
        DERIVATION_LOG.info("deriving the equations of motion (up to a minute; the "
                            "derivation cache is off or unusable, so every run does this)")
    else:
        DERIVATION_LOG.info("deriving the equations of motion once (up to a minute); "
                            "later runs start at once")
