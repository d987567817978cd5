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
start at once either find a whole entry or write the same one; an unreadable or partial
entry is treated as missing and rebuilt. ``HEXLIN_CACHE_DIR=off`` disables the cache.

Only text that hexlin generated itself is stored (Python source of the numeric
functions and JSON metadata); it is executed when loaded, like any cached bytecode.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pathlib
import tempfile

_SOURCES = ("links.py", "codegen.py", "_kernels.py", "cache.py")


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


def entry_dir() -> pathlib.Path | None:
    """The directory of the current key (created), or None if the cache is unusable.

    Returns
    -------
    pathlib.Path or None
    """
    root = cache_root()
    if root is None:
        return None
    path = root / source_key()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path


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


def load_json(name: str):
    """The JSON entry ``name`` of the current key, or None (missing, partial or corrupt).

    Parameters
    ----------
    name : str
        Entry name (a file name without suffix).
    """
    d = entry_dir()
    if d is None:
        return None
    try:
        return json.loads((d / f"{name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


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
        write_text(d / f"{name}.json", json.dumps(value))
    except OSError:
        pass


def cached_json(name: str, build):
    """``build()`` through the cache: load entry ``name`` or build, store and return it.

    Parameters
    ----------
    name : str
        Entry name (a file name without suffix).
    build : callable
        Returns a JSON-serialisable value.
    """
    value = load_json(name)
    if value is None:
        value = build()
        store_json(name, value)
    return value
