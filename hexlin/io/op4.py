"""Nastran OUTPUT4 (``.op4``) matrix files, read as data with numpy only.

A reduced finite-element model (mass, stiffness and damping matrices) usually leaves
Nastran as an OP4 file. :func:`read_op4` reads every matrix of one into a dense numpy
array. hexlin reads the format itself rather than through pyNastran: pyNastran 1.4.1,
the newest release, requires ``numpy<2``, and pyarrow (the ``design`` extra) requires
``numpy>=2``, so the two cannot be installed together.

What is read (the layout of the DMAP module OUTPUT4):

- **binary** files, either byte order, made of Fortran unformatted records (a 4-byte
  length before and after each): a header record ``NCOL, NROW, FORM, TYPE`` and the
  8-character name, then one record a column, ``ICOL, IROW, NW`` and ``NW`` 4-byte words
  of data, and an end record with ``ICOL = NCOL + 1``;
- **ASCII** files: the header line ``NCOL, NROW, FORM, TYPE`` (4I8), the name (A8) and
  the number format (``1P,3E23.16``), then per column a line ``ICOL, IROW, NW`` (3I8)
  and lines of numbers in that fixed width, and the end line ``NCOL + 1, 1, 1`` with one
  number;
- ``TYPE`` 1 and 2 (real, single and double precision) and 3 and 4 (complex: a real
  and an imaginary part per value);
- **dense** columns (``IROW > 0``: the values from row ``IROW`` on) and **sparse** ones
  (``IROW = 0``: strings of consecutive values, each after a string header: ``IS =
  IROW + 65536 (L + 1)`` with ``L`` words of values, or, for **BIGMAT** matrices
  (``NROW < 0`` or more than 65535 rows), the two words ``L + 1, IROW``). Columns that
  are all zero are left out of the file.

In an ASCII file a dense column's ``NW`` counts its numbers, and is checked. In a sparse
column the numbers on the lines are what count (a string ends where the next integer
line starts): its word counts ``NW`` and ``L`` are not trusted, because pyNastran 1.4.1
writes them wrong for a column of several strings (it repeats the whole column's count
in every string header). In a binary file the counts are all there is, and every one is
checked, as is every record's end marker.

Not read: files with 64-bit integer words (a 48-byte header record). Every malformed
file (truncated, not OP4, a bad header, values past the matrix's rows or columns, a
record or line that does not parse, a matrix name given twice, non-finite values) is
one :class:`hexlin.ModelError` line naming the file and what is wrong. Nothing in the
file is evaluated.
"""

from __future__ import annotations

import re
import struct

import numpy as np

from ..errors import ModelError, shown, shown_path
from .files import read_bytes

#: Largest OP4 file read (bytes).
MAX_OP4_BYTES = 2 ** 30
#: Largest matrix read (rows x columns): 4,000 x 4,000, the largest structure coupled
#: (:data:`hexlin.structure.matrix_structure.MAX_DOF`). The header declares the size, so a
#: 200-byte sparse file could otherwise ask for 20,000 x 20,000 (3.2 GB, then about an
#: hour of eigenvalues).
MAX_OP4_ENTRIES = 4_000 ** 2
#: Largest number of rows (and of columns) of a matrix read sparse (``read_op4(...,
#: sparse=True)``): its values are bounded by the file's size instead.
MAX_OP4_SPARSE_ROWS = 1_000_000
#: 4-byte words per value of each TYPE (binary files and sparse string lengths).
_WORDS = {1: 1, 2: 2, 3: 2, 4: 4}
#: Rows from which a matrix is always BIGMAT.
_BIGMAT_ROWS = 65536
_NUMBERS = re.compile(r"[0-9.+\-EeDd ]*\.[0-9.+\-EeDd ]*")
_INTEGERS = re.compile(r"[0-9+\- ]+")
_FORMAT = re.compile(r"(?:\d*P,)?\d+[EDG](\d+)\.\d+", re.IGNORECASE)


def read_op4(path, field: str = "op4", sparse: bool = False) -> dict:
    """The matrices of a Nastran OUTPUT4 file, ASCII or binary (format in the module).

    Parameters
    ----------
    path : path-like
        The ``.op4`` file (a regular file of at most :data:`MAX_OP4_BYTES`).
    field : str
        What the file is, for the messages (``structure.file``, say).
    sparse : bool
        Return ``scipy.sparse`` CSC arrays holding only the values the file gives (its
        sparse records, or its dense columns' values): matrices of up to
        :data:`MAX_OP4_SPARSE_ROWS` rows and columns, whatever their dense size.

    Returns
    -------
    dict
        Matrix name (as in the file, blanks stripped) -> dense ``ndarray`` of shape
        ``(rows, columns)`` (or a ``scipy.sparse.csc_array``), float64 (complex128 for
        complex types; single precision is widened exactly), in the order of the file.

    Examples
    --------
    A reduced model's a-set matrices on a structure with one interface node at G::

        from hexlin.io.op4 import read_op4
        from hexlin.structure import matrices

        arrays = read_op4("panel.op4")
        structure = matrices(arrays["MAA"], arrays["KAA"], modal_damping=0.01,
                             interface=[0, 1, 2, 3, 4, 5])
    """
    data = read_bytes(path, field, MAX_OP4_BYTES)
    where = f"{field}: {shown_path(path)}"
    if not data or data.isspace():
        raise ModelError(f"{where} is empty, not an OP4 file")
    if len(data) >= 4 and any(int.from_bytes(data[:4], order, signed=True) in (24, 48)
                              for order in ("little", "big")):
        return _binary(data, where, sparse)
    return _ascii(data, where, sparse)


class _Matrix:
    """One matrix being filled column by column, with the checks every format shares."""

    def __init__(self, where, name, ncols, nrows, mtype, matrices, sparse=False):
        if not name or not name.isprintable():
            raise ModelError(f"{where}: a matrix name must be printable text")
        self.at = f"{where}: matrix {name!r}"
        if name in matrices:
            raise ModelError(f"{self.at} appears twice in the file")
        if mtype not in _WORDS:
            raise ModelError(f"{self.at}: TYPE must be 1, 2 (real) or 3, 4 (complex), got "
                             f"{mtype}")
        if ncols < 1 or nrows == 0:
            raise ModelError(f"{self.at}: must have at least one row and one column, got "
                             f"NROW = {nrows}, NCOL = {ncols}")
        self.bigmat = nrows < 0 or nrows >= _BIGMAT_ROWS
        self.nrows, self.ncols, self.mtype = abs(nrows), ncols, mtype
        self.sparse = sparse
        if sparse and max(self.nrows, ncols) > MAX_OP4_SPARSE_ROWS:
            raise ModelError(f"{self.at}: {self.nrows} x {ncols} has more than the "
                             f"{MAX_OP4_SPARSE_ROWS} rows or columns accepted (sparse)")
        if not sparse and self.nrows * ncols > MAX_OP4_ENTRIES:
            raise ModelError(f"{self.at}: {self.nrows} x {ncols} is larger than the "
                             f"{MAX_OP4_ENTRIES} entries accepted")
        self.complex = mtype in (3, 4)
        if sparse:
            self.parts = []  # (rows, column, values) of each string
        else:
            self.A = np.zeros((self.nrows, ncols), complex if self.complex else float)
        self.seen = set()

    def column(self, icol, irow, where) -> bool:
        """Check a column header; False for the end record."""
        if icol == self.ncols + 1:
            return False
        if not 1 <= icol <= self.ncols:
            raise ModelError(f"{self.at}: {where}: column {icol} is outside the matrix's "
                             f"{self.ncols} columns")
        if icol in self.seen:
            raise ModelError(f"{self.at}: {where}: column {icol} is given twice")
        if irow < 0:
            raise ModelError(f"{self.at}: {where}: column {icol} has IROW = {irow} (must be "
                             "> 0, dense, or 0, sparse)")
        self.seen.add(icol)
        return True

    def put(self, icol, irow, numbers, where, after=0) -> int:
        """Values from row ``irow`` down column ``icol``; returns the last row filled."""
        if not np.all(np.isfinite(numbers)):
            raise ModelError(f"{self.at}: {where}: column {icol} has non-finite values")
        if self.complex:
            if len(numbers) % 2:
                raise ModelError(f"{self.at}: {where}: a complex matrix needs a real and an "
                                 f"imaginary part per value, got {len(numbers)} numbers")
            values = numbers[0::2] + 1j * numbers[1::2]
        else:
            values = numbers
        last = irow + len(values) - 1
        if irow < 1:
            raise ModelError(f"{self.at}: {where}: column {icol} has a string at row {irow} "
                             "(rows count from 1)")
        if irow <= after:
            raise ModelError(f"{self.at}: {where}: column {icol} gives row {irow} after row "
                             f"{after} (strings must go down the column)")
        if not len(values):
            raise ModelError(f"{self.at}: {where}: column {icol} has a string without values")
        if last > self.nrows:
            raise ModelError(f"{self.at}: {where}: column {icol} has rows {irow}-{last}, past "
                             f"the matrix's {self.nrows} rows")
        if self.sparse:
            self.parts.append((np.arange(irow - 1, last), icol - 1, np.asarray(values)))
        else:
            self.A[irow - 1:last, icol - 1] = values
        return last

    def result(self):
        """The matrix: dense, or a CSC array of the values given."""
        if not self.sparse:
            return self.A
        import scipy.sparse

        dtype = complex if self.complex else float
        if self.parts:
            rows = np.concatenate([p[0] for p in self.parts])
            cols = np.concatenate([np.full(len(p[0]), p[1]) for p in self.parts])
            values = np.concatenate([p[2] for p in self.parts]).astype(dtype)
        else:
            rows = cols = np.zeros(0, int)
            values = np.zeros(0, dtype)
        return scipy.sparse.csc_array((values, (rows, cols)), shape=(self.nrows, self.ncols))



# --- binary ---------------------------------------------------------------------------

def _binary(data: bytes, where: str, sparse: bool = False) -> dict:
    order = "<" if int.from_bytes(data[:4], "little", signed=True) in (24, 48) else ">"
    n = len(data)

    def record(pos):
        if pos + 4 > n:
            raise ModelError(f"{where}: the file ends inside a record marker at byte {pos} "
                             "(truncated?)")
        (length,) = struct.unpack_from(order + "i", data, pos)
        if length < 0 or pos + 8 + length > n:
            raise ModelError(f"{where}: the record at byte {pos} ({length} bytes) runs past "
                             f"the end of the file ({n} bytes; truncated?)")
        (trailer,) = struct.unpack_from(order + "i", data, pos + 4 + length)
        if trailer != length:
            raise ModelError(f"{where}: the record at byte {pos} ends with the marker "
                             f"{trailer}, not its length {length}: not an OP4 record")
        return data[pos + 4:pos + 4 + length], pos + 8 + length

    matrices = {}
    pos = 0
    while pos < n:
        start = pos
        head, pos = record(pos)
        if len(head) == 48:
            raise ModelError(f"{where}: 64-bit integer OP4 files (a 48-byte header) are not "
                             "read; write the OP4 with 32-bit words")
        if len(head) != 24:
            raise ModelError(f"{where}: the record at byte {start} has {len(head)} bytes, not "
                             "the 24 of a matrix header (NCOL, NROW, FORM, TYPE, NAME)")
        ncols, nrows, _form, mtype = struct.unpack_from(order + "4i", head)
        try:
            name = head[16:24].decode("ascii").strip(" \x00")
        except UnicodeDecodeError:
            raise ModelError(f"{where}: the matrix header at byte {start} has a name that is "
                             "not ASCII (8 bytes at offset 16 of the header)") from None
        matrix = _Matrix(where, name, ncols, nrows, mtype, matrices, sparse)
        words = _WORDS[mtype]
        dtype = np.dtype(order + ("f4" if mtype in (1, 3) else "f8"))
        while True:
            start = pos
            if pos >= n:
                raise ModelError(f"{matrix.at}: the file ends before the matrix's end record "
                                 f"(column {ncols + 1}; truncated?)")
            body, pos = record(pos)
            at = f"record at byte {start}"
            if len(body) < 12:
                raise ModelError(f"{matrix.at}: {at} has {len(body)} bytes, fewer than the 12 "
                                 "of a column header (ICOL, IROW, NW)")
            icol, irow, nw = struct.unpack_from(order + "3i", body)
            if not matrix.column(icol, irow, at):
                break
            payload = body[12:]
            if nw < 0 or len(payload) != 4 * nw:
                raise ModelError(f"{matrix.at}: {at}: column {icol} says NW = {nw} words but "
                                 f"holds {len(payload)} bytes")
            if irow > 0:
                if nw % words:
                    raise ModelError(f"{matrix.at}: {at}: column {icol} has {nw} words, not a "
                                     f"whole number of values of {words} words")
                matrix.put(icol, irow, np.frombuffer(payload, dtype).astype(float), at)
                continue
            k, last = 0, 0
            while k < len(payload):
                if matrix.bigmat:
                    if k + 8 > len(payload):
                        raise ModelError(f"{matrix.at}: {at}: column {icol} ends inside a "
                                         "string header (L + 1, IROW)")
                    length, row = struct.unpack_from(order + "2i", payload, k)
                    k += 8
                    length -= 1
                else:
                    (code,) = struct.unpack_from(order + "i", payload, k)
                    k += 4
                    length = code // 65536 - 1
                    row = code - 65536 * (length + 1)
                if length <= 0 or length % words or k + 4 * length > len(payload):
                    raise ModelError(f"{matrix.at}: {at}: column {icol} has a string header "
                                     f"that does not parse ({length} words at row {row}, "
                                     f"{(len(payload) - k) // 4} words left)")
                numbers = np.frombuffer(payload[k:k + 4 * length], dtype).astype(float)
                k += 4 * length
                last = matrix.put(icol, row, numbers, at, after=last)
        matrices[name] = matrix.result()
    return matrices


# --- ASCII ----------------------------------------------------------------------------

def _ascii(data: bytes, where: str, sparse: bool = False) -> dict:
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise ModelError(f"{where} is not an OP4 file (neither OP4 binary records nor "
                         "ASCII text)") from None
    lines = [(number, line.rstrip()) for number, line in enumerate(text.splitlines(), 1)
             if line.strip()]
    matrices = {}
    i = 0

    def numbers(i, width, at):
        """The numbers on the value lines from ``i`` on, and the index after them."""
        out = []
        while i < len(lines) and _NUMBERS.fullmatch(lines[i][1]):
            number, line = lines[i]
            for k in range(0, len(line), width):
                cell = line[k:k + width]
                try:
                    out.append(float(cell.replace("D", "E").replace("d", "e")))
                except ValueError:
                    raise ModelError(f"{at}: line {number}: the field at characters "
                                     f"{k + 1}-{k + len(cell)} is not a number (fields of "
                                     f"{width} characters)") from None
            i += 1
        return np.array(out, float), i

    def integers(i, at, what):
        if i >= len(lines):
            raise ModelError(f"{at}: the file ends before the matrix's end line "
                             "(truncated?)")
        number, line = lines[i]
        if not _INTEGERS.fullmatch(line):
            raise ModelError(f"{at}: line {number}: expected {what} (integers)")
        try:
            return [int(t) for t in line.split()]
        except ValueError:
            raise ModelError(f"{at}: line {number}: expected {what} (integers)") from None

    while i < len(lines):
        number, line = lines[i]
        try:
            ncols, nrows, _form, mtype = (int(line[k:k + 8]) for k in (0, 8, 16, 24))
        except ValueError:
            raise ModelError(f"{where}: line {number}: not an OP4 matrix header (NCOL, NROW, "
                             "FORM, TYPE as 4I8, the name, a format like 1P,3E23.16)") from None
        name = line[32:40].strip()
        matrix = _Matrix(where, name, ncols, nrows, mtype, matrices, sparse)
        found = _FORMAT.search(line[40:])
        if not found:
            raise ModelError(f"{matrix.at}: line {number}: no number format (like "
                             "1P,3E23.16) after the name")
        width = int(found.group(1))
        if width < 1:
            raise ModelError(f"{matrix.at}: line {number}: the number format "
                             f"{shown(found.group(0))} has no width")
        i += 1
        while True:
            header = integers(i, matrix.at, "a column header ICOL, IROW, NW")
            at = f"line {lines[i][0]}"
            if len(header) != 3:
                raise ModelError(f"{matrix.at}: {at}: expected a column header ICOL, IROW, NW, "
                                 f"got {len(header)} integers")
            icol, irow, nw = header
            i += 1
            if not matrix.column(icol, irow, at):
                _, i = numbers(i, width, matrix.at)
                break
            if irow > 0:
                values, i = numbers(i, width, matrix.at)
                if len(values) != nw:
                    raise ModelError(f"{matrix.at}: {at}: column {icol} says NW = {nw} numbers "
                                     f"but has {len(values)}")
                matrix.put(icol, irow, values, at)
                continue
            last = 0
            while i < len(lines) and _INTEGERS.fullmatch(lines[i][1]):
                code = integers(i, matrix.at, "a string header")
                at = f"line {lines[i][0]}"
                if len(code) == 3:
                    break  # the next column
                if len(code) != (2 if matrix.bigmat else 1):
                    want = "L + 1, IROW (BIGMAT)" if matrix.bigmat else "IS = IROW + 65536 (L + 1)"
                    raise ModelError(f"{matrix.at}: {at}: expected a string header {want}, "
                                     f"got {len(code)} integers")
                row = code[1] if matrix.bigmat else code[0] % 65536
                values, i = numbers(i + 1, width, matrix.at)
                last = matrix.put(icol, row, values, at, after=last)
        matrices[name] = matrix.result()
    return matrices


__all__ = ["MAX_OP4_BYTES", "MAX_OP4_ENTRIES", "read_op4"]
