"""Write the OP4 fixtures of tests/test_op4.py: a coarse example panel's M and K.

Run it with a Python that has pyNastran (1.4.1 needs numpy < 2, so not hexlin's test
environment), with hexlin from this checkout on the path::

    PYTHONPATH=/path/to/hexlin /tmp/v126/bin/python tests/data/make_op4.py

It writes into tests/data/:

- ``panel.npz``: ``M``, ``K`` (the reference), ``joints`` and ``instrument`` (DOF indices);
- ``panel_dense.op4`` (pyNastran, ASCII dense, names ``M``, ``K``);
- ``panel_sparse.op4`` (pyNastran, ASCII sparse, ``MAA``, ``KAA``);
- ``panel_bigmat.op4`` (pyNastran, ASCII BIGMAT sparse, ``MGG``, ``KGG``);
- ``panel_binary_sparse.op4`` (little endian, double, sparse, ``MAA``, ``KAA``), written
  byte by byte by :func:`binary_op4` below, because pyNastran 1.4.1 cannot write binary
  OP4: its dense binary writer fails with ``struct.error: pack expected 16 items for
  packing (got 17)`` and its sparse one raises ``NotImplementedError``.

pyNastran's reader reads every file back, and also what :func:`binary_op4` writes in
each of its layouts (dense and sparse, BIGMAT, both byte orders, single and double
precision; checked here): an independent check of the byte layout the tests construct
binary files with (binary dense files are built in the tests only, to keep the fixtures
small).

:func:`binary_op4` needs numpy only: the tests use it for random matrices too.
"""

import itertools
import os
import struct
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: The coarse panel of the fixtures (78 DOF): hexlin.structure.examples.panel_matrices(**GEOMETRY).
GEOMETRY = {"divisions": (3, 3), "instrument": (0.5, 0.0)}


def _strings(rows):
    """Runs of consecutive row indices: (first, count) pairs."""
    breaks = np.flatnonzero(np.diff(rows) != 1) + 1
    return [(int(run[0]), len(run)) for run in np.split(rows, breaks)]


def binary_op4(matrices, endian="<", single=False, sparse=False, bigmat=False) -> bytes:
    """The bytes of a binary OP4 file (32-bit words, Fortran records) of ``matrices``.

    Parameters
    ----------
    matrices : dict
        Name (at most 8 characters) -> 2-D array, real or complex.
    endian : str
        ``"<"`` (little) or ``">"`` (big).
    single : bool
        Single precision (TYPE 1 or 3) instead of double (2 or 4).
    sparse : bool
        Sparse columns (IROW = 0, strings of consecutive values) instead of dense ones.
    bigmat : bool
        BIGMAT sparse strings (NROW < 0 in the header, string headers L + 1, IROW).

    Returns
    -------
    bytes
    """
    def record(payload):
        return struct.pack(endian + "i", len(payload)) + payload + struct.pack(
            endian + "i", len(payload))

    out = []
    for name, A in matrices.items():
        A = np.asarray(A)
        complex_ = np.iscomplexobj(A)
        mtype = (3 if complex_ else 1) if single else (4 if complex_ else 2)
        words = {1: 1, 2: 2, 3: 2, 4: 4}[mtype]
        dtype = np.dtype(endian + ("f4" if single else "f8"))
        nrows, ncols = A.shape

        def numbers(values):
            if complex_:
                values = np.column_stack([values.real, values.imag]).ravel()
            return np.asarray(values, dtype).tobytes()
        out.append(record(struct.pack(endian + "4i", ncols, -nrows if bigmat else nrows,
                                      6 if nrows == ncols else 2, mtype)
                          + f"{name:<8}".encode("ascii")))
        for c in range(ncols):
            rows = np.flatnonzero(A[:, c])
            if not len(rows):
                continue  # a column of zeros is left out
            if not sparse:
                s, e = rows[0], rows[-1]
                out.append(record(struct.pack(endian + "3i", c + 1, s + 1, (e - s + 1) * words)
                                  + numbers(A[s:e + 1, c])))
                continue
            body = b""
            for first, count in _strings(rows):
                length = count * words
                if bigmat:
                    body += struct.pack(endian + "2i", length + 1, first + 1)
                else:
                    body += struct.pack(endian + "i", first + 1 + 65536 * (length + 1))
                body += numbers(A[first:first + count, c])
            out.append(record(struct.pack(endian + "3i", c + 1, 0, len(body) // 4) + body))
        one = np.ones(1, dtype).tobytes()
        out.append(record(struct.pack(endian + "3i", ncols + 1, 1, len(one) // 4) + one))
    return b"".join(out)


def _check(read, names, arrays, what):
    for name, A in zip(names, arrays):
        data = read[name].data
        data = data.toarray() if hasattr(data, "toarray") else np.asarray(data)
        assert np.array_equal(data, A), (what, name)


def main():
    import scipy.sparse
    from pyNastran.op4.op4 import OP4, _write_sparse_matrix_ascii, read_op4

    from hexlin.structure.examples import panel_matrices

    p = panel_matrices(**GEOMETRY)
    M, K = p["M"], p["K"]
    np.savez_compressed(HERE / "panel.npz", M=M, K=K, joints=np.array(p["joints"]),
                        instrument=np.array(p["instrument"]))
    OP4().write_op4(HERE / "panel_dense.op4", {"M": (6, M), "K": (6, K)},
                    name_order=["M", "K"], is_binary=False)
    OP4().write_op4(HERE / "panel_sparse.op4", {"MAA": (6, scipy.sparse.coo_matrix(M)),
                                                "KAA": (6, scipy.sparse.coo_matrix(K))},
                    name_order=["MAA", "KAA"], is_binary=False)
    with open(HERE / "panel_bigmat.op4", "w") as stream:  # write_op4 has no BIGMAT switch
        for name, A in (("MGG", M), ("KGG", K)):
            _write_sparse_matrix_ascii(stream, name, scipy.sparse.coo_matrix(A), form=6,
                                       is_big_mat=True)
    (HERE / "panel_binary_sparse.op4").write_bytes(
        binary_op4({"MAA": M, "KAA": K}, "<", sparse=True))
    files = {"panel_dense.op4": ("M", "K"), "panel_sparse.op4": ("MAA", "KAA"),
             "panel_bigmat.op4": ("MGG", "KGG"), "panel_binary_sparse.op4": ("MAA", "KAA")}
    for file, names in files.items():
        _check(read_op4(os.fspath(HERE / file)), names, (M, K), file)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "layout.op4"
        for endian, single, sparse, bigmat in itertools.product("<>", (False, True),
                                                                (False, True), (False, True)):
            if bigmat and not sparse:
                continue
            path.write_bytes(binary_op4({"M": M, "K": K}, endian, single, sparse, bigmat))
            want = [A.astype(np.float32) if single else A for A in (M, K)]
            _check(read_op4(os.fspath(path)), ("M", "K"), want,
                   f"binary_op4 endian={endian} single={single} sparse={sparse} "
                   f"bigmat={bigmat}")
    sizes = {f.name: f.stat().st_size for f in sorted(HERE.glob("panel*"))}
    print(f"{M.shape[0]} DOF; pyNastran reads every file and layout back; sizes (bytes): {sizes}, "
          f"total {sum(sizes.values())}")


if __name__ == "__main__":
    sys.exit(main())
