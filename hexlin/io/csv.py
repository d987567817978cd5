"""CSV tables read as text cells, with their size and shape checked first.

A spectrum file (a source's ASD or CSD, :mod:`hexlin.budget.sources`) is a CSV table:
a header row of column names, then rows of cells. :func:`read_csv_table` reads a
regular file of bounded size (:func:`hexlin.io.files.read_text`), drops blank rows and
an Excel byte-order mark, and checks the header (present, no repeated name) and the rows
(enough of them, not too many, each as wide as the header); the caller turns the cells
into numbers and checks what its columns mean. No message quotes a cell, so a referenced
file's content is never printed.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import ModelError, shown_path
from .files import read_text


def read_csv_table(path, field: str, limit: int, max_rows: int, required: str,
                   what: str) -> tuple:
    """The header and the data rows of a CSV file, checked for shape.

    Parameters
    ----------
    path : path-like
        The file.
    field : str
        What the file is, for the message (``sources[0].file``).
    limit : int
        Largest size accepted (bytes).
    max_rows : int
        Most data rows accepted.
    required : str
        A column the header must have (``frequency_hz``).
    what : str
        What the table is, for the message (``a spectrum CSV``).

    Returns
    -------
    header : list of str
        The column names, stripped.
    body : list of list of str
        The data rows (at least two, each as wide as the header), cells as read.
    """
    path = Path(path)
    text = read_text(path, field, limit=limit)
    text = text.removeprefix("\ufeff")  # Excel's "CSV UTF-8" starts with a byte-order mark
    rows = [row for row in csv.reader(io.StringIO(text, newline=""))
            if row and any(c.strip() for c in row)]
    if not rows:
        raise ModelError(f"{field}: {shown_path(path)} is empty (need a header row)")
    header = [c.strip() for c in rows[0]]
    if required not in header:
        raise ModelError(f"{field}: {path.name}: missing column {required!r} (the "
                         f"first row is the header of {what})")
    if len(set(header)) != len(header):
        raise ModelError(f"{field}: {path.name}: repeated column names in the header")
    body = rows[1:]
    if len(body) > max_rows:
        raise ModelError(f"{field}: {path.name}: {len(body)} data rows, more than the "
                         f"{max_rows} accepted")
    if len(body) < 2:
        raise ModelError(f"{field}: {path.name}: need at least 2 data rows, got {len(body)}")
    for r, row in enumerate(body):
        if len(row) != len(header):
            raise ModelError(f"{field}: {path.name} row {r + 2}: {len(row)} values for "
                             f"{len(header)} columns")
    return header, body


__all__ = ["read_csv_table"]
