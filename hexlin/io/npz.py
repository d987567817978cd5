"""NumPy ``.npz`` archives read with their sizes checked first.

A structure's or an FRF set's arrays come in ``.npz`` files, read by :func:`read_npz`;
:func:`check_npz_sizes` reads
only the ``.npy`` headers, so a small compressed member that declares gigabytes is refused
before anything is inflated.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ModelError, shown, shown_path


def check_npz_sizes(path, field: str, limit: int) -> None:
    """Refuse an ``.npz`` whose array headers declare more than ``limit`` entries.

    Only the ``.npy`` headers are read (the shape is declared there), so a small
    compressed member that would inflate to gigabytes is refused before that.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    field : str
        What the file is, for the message (``structure.file``).
    limit : int
        Largest number of entries of one array.

    Raises
    ------
    ModelError
        Naming the file, the array, its shape and the limit (or saying that the file is
        not an ``.npz``).
    """
    import zipfile

    text = shown_path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                with archive.open(info) as stream:
                    version = np.lib.format.read_magic(stream)
                    read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                            else np.lib.format.read_array_header_2_0)
                    shape = read(stream, max_header_size=10_000)[0]
                entries = math.prod(shape)
                if entries > limit:
                    raise ModelError(f"{field}: {text}: array {shown(info.filename[:-4])} "
                                     f"is {' x '.join(map(str, shape))}, {entries} entries, "
                                     f"more than the {limit} accepted")
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        if isinstance(error, ModelError):
            raise
        raise ModelError(f"{field}: cannot read {text} as .npz ({str(error)[:100]})") from None



def read_npz(path, field: str, limit: int, keys=None) -> dict:
    """The arrays of an ``.npz`` file, its sizes checked first (:func:`check_npz_sizes`),
    read without pickle.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    field : str
        What the file is, for the message (``structure.file``).
    limit : int
        Largest number of entries of one array.
    keys : collection of str, optional
        The arrays to read (the others are skipped); None: all.

    Returns
    -------
    dict
        Name -> ndarray.
    """
    check_npz_sizes(path, field, limit)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.array(data[k]) for k in data.files if keys is None or k in keys}
    except (OSError, ValueError) as error:
        raise ModelError(f"{field}: cannot read {shown_path(path)} as .npz "
                         f"(a numpy zip archive; {type(error).__name__})") from None


__all__ = ["check_npz_sizes", "read_npz"]
