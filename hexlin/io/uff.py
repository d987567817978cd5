"""Universal File Format (UFF) files: records read through pyuff, UFF 58 FRFs read and
written, and the unit checks every UFF 58 reader shares (FRFs of a structure, PSDs of a
source).

:func:`read_uff` reads a file's records (pyuff, the ``budget`` extra, imported only there);
:func:`read_uff58` turns type-58 FRF records into receptances on their DOFs and
:func:`write_uff58` writes them back (all-or-nothing,
:func:`hexlin.io.files.atomic_write`).

A record's unit labels are free text; hexlin converts nothing. A record whose labels name
anything but SI units (``g``, ``in``, ``lbf``, ``mm``), whose abscissa is not frequency
in Hz (``rad/s``, time) or, for a PSD, whose ordinate is not a power spectral density
(``N/sqrt(Hz)``, an amplitude spectrum) is refused in one line naming the record and the
unit. Unlabelled records (``NONE``, what pyuff writes by default) are taken as SI.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import ModelError, shown, shown_path
from .files import atomic_write

#: UFF 58 ordinate data types: displacement, velocity, acceleration (numerator).
UFF_DISPLACEMENT, UFF_VELOCITY, UFF_ACCELERATION = 8, 11, 12
#: UFF 58 denominator data types accepted as a force or moment.
UFF_FORCE = (9, 13)
#: UFF 58 function type of a frequency response function.
UFF_FRF = 4
#: What FRFs may be given as: response per force as displacement, velocity, acceleration.
QUANTITIES = ("receptance", "mobility", "accelerance")
#: The UFF ordinate data type of each quantity.
_UFF_QUANTITY = {UFF_DISPLACEMENT: "receptance", UFF_VELOCITY: "mobility",
                 UFF_ACCELERATION: "accelerance"}

#: UFF 58 abscissa data type of a frequency axis (0: unknown, also accepted).
UFF_FREQUENCY = 18
#: The symbols an SI unit label may use (lower case): metre, second, newton, radian,
#: newton metre, hertz, and the ``NONE`` that unlabelled records carry.
SI_SYMBOLS = {"m", "s", "n", "rad", "nm", "hz", "none"}
#: PSD ordinate labels accepted (numerator and denominator labels joined by ``/``,
#: lower case, blanks, ``*`` and ``.`` removed, ``²`` as ``^2``): of a force, of a moment.
PSD_FORCE_UNITS = ("n^2/hz", "n2/hz")
PSD_MOMENT_UNITS = ("n^2m^2/hz", "m^2n^2/hz", "(nm)^2/hz", "n2m2/hz", "(nm)2/hz")
_UNLABELLED = ("", "none")


def si_label(label, symbols=SI_SYMBOLS) -> bool:
    """Whether a UFF unit label uses SI symbols only (``m/s^2/N``, ``N*m``, ``NONE``).

    Parameters
    ----------
    label : str or None
        The label as read.
    symbols : set of str
        The lower-case symbols allowed.

    Returns
    -------
    bool
    """
    text = str(label if label is not None else "").strip().lower()
    return all(t in symbols for t in re.split(r"[\s/*^().\-\u00b7\u00b2\u00b3]+|\d+", text)
               if t)


def check_abscissa(record: dict, where: str) -> None:
    """Refuse a record whose abscissa is not frequency in Hz (data type 18 or 0).

    Parameters
    ----------
    record : dict
        A pyuff type-58 record.
    where : str
        The file and record, for the message (``structure.file: record 1:3/1:3``).
    """
    kind, label = record.get("abscissa_spec_data_type", 0), record.get("abscissa_axis_units_lab")
    if kind not in (0, UFF_FREQUENCY) or not si_label(label, {"hz", "none"}):
        raise ModelError(f"{where} has abscissa data type {shown(kind)}, units {shown(label)} "
                         f"(want frequency, {UFF_FREQUENCY}, in Hz)")


def _normal(label) -> str:
    text = str(label if label is not None else "").strip().lower()
    text = text.replace("\u00b2", "^2").replace("**", "^")
    return re.sub(r"[\s*.\u00b7]+", "", text)


def check_psd_units(record: dict, where: str, moment: bool) -> None:
    """Refuse a PSD record whose units are not SI and of a power spectral density.

    The abscissa must be frequency in Hz (:func:`check_abscissa`), the ordinate (its
    numerator label, over its denominator label when that is not ``NONE``) ``N^2/Hz``
    for a force, ``N^2 m^2/Hz`` for a moment, or unlabelled.

    Parameters
    ----------
    record : dict
        A pyuff type-58 record of function type 9.
    where : str
        The file and record, for the message (``sources[0].file: psd.uff record 2``).
    moment : bool
        Whether the record is a moment's (response direction 4-6).
    """
    check_abscissa(record, where)
    num, den = record.get("ordinate_axis_units_lab"), record.get("orddenom_axis_units_lab")
    top, bottom = _normal(num), _normal(den)
    if top in _UNLABELLED and bottom in _UNLABELLED:
        return
    unit = top if bottom in _UNLABELLED else f"{top}/{bottom}"
    if unit not in (PSD_MOMENT_UNITS if moment else PSD_FORCE_UNITS):
        label = num if bottom in _UNLABELLED else f"{num} / {den}"
        want = "N^2 m^2/Hz (a moment)" if moment else "N^2/Hz (a force)"
        raise ModelError(f"{where} has ordinate units {shown(label)}; a PSD must be in {want} "
                         "or unlabelled (NONE): convert the file")


__all__ = ["PSD_FORCE_UNITS", "PSD_MOMENT_UNITS", "SI_SYMBOLS", "UFF_FREQUENCY",
           "check_abscissa", "check_psd_units", "si_label"]


#: Largest UFF file read (bytes): pyuff reads a file whole, in memory, several times its
#: size; a measured PSD or FRF set is a few MB.
MAX_UFF_BYTES = 256 * 2 ** 20


def read_uff(path, field: str) -> list:
    """The records of a Universal File Format file (the test labs' exchange format).

    Read through pyuff (the ``budget`` extra), imported only here.

    Parameters
    ----------
    path : path-like
        The ``.uff``/``.unv`` file.
    field : str
        What the file is, for the message (``sources[0].file``, ``structure.file``).

    Returns
    -------
    list of dict
        pyuff's records (``type``, ``func_type``, ``x``, ``data``, ...).
    """
    try:
        import pyuff
    except ImportError:
        raise ModelError(f"{field}: reading UFF needs pyuff; install it with "
                         "pip install \"hexlin[budget]\"") from None
    path = Path(os.fspath(path))
    if not path.is_file():
        raise ModelError(f"{field}: {shown_path(path)} does not exist")
    size = path.stat().st_size
    if size > MAX_UFF_BYTES:
        raise ModelError(f"{field}: {shown_path(path)} has {size} bytes, more than the "
                         f"{MAX_UFF_BYTES} accepted")
    try:
        records = pyuff.UFF(os.fspath(path)).read_sets()
    except Exception as error:  # pyuff raises bare Exceptions on malformed files
        # pyuff's message may quote the file: name the error's type only
        raise ModelError(f"{field}: {path.name} is not a readable UFF file (UFF 58 records "
                         f"expected; pyuff raised {type(error).__name__})") from None
    records = [records] if isinstance(records, dict) else list(records)
    if not records and size:  # pyuff skips a set it cannot finish: a cut file reads empty
        raise ModelError(f"{field}: {path.name} is truncated or unreadable: {size} bytes "
                         "but no complete UFF record")
    return records


def read_uff58(path, quantity=None):
    """Receptances from a UFF file of type-58 FRF records (through ``pyuff``).

    The DOFs are the (node, direction) pairs of the records' responses and references
    (direction 1-6: x, y, z, rx, ry, rz; a negative direction flips the sign), sorted
    by node and direction. Accelerance (ordinate type 12) and mobility (11) are turned
    into receptance; a missing ``(i, j)`` record is taken from ``(j, i)`` (reciprocity).
    The abscissa must be frequency in Hz and the unit labels SI (or ``NONE``): a record
    labelled ``g/N``, ``in/lbf`` or ``rad/s`` (abscissa) is refused, not converted.

    Parameters
    ----------
    path : path-like
        The ``.uff`` / ``.unv`` file.
    quantity : str, optional
        The quantity the records must hold (``receptance``, ``mobility`` or
        ``accelerance``); a record of another ordinate type is refused. None: any.

    Returns
    -------
    frequency_hz : ndarray, shape (n_f,)
    receptance : ndarray, shape (n_f, n, n), complex
    dofs : list of tuple
        ``(node, direction)`` of each row.
    """
    path = Path(os.fspath(path))
    records = read_uff(path, "structure.file")
    records = [r for r in records if r.get("type") == 58 and r.get("func_type") == UFF_FRF]
    if not records:
        raise ModelError(f"structure.file: {path.name} holds no type-58 FRF records")
    f = np.asarray(records[0]["x"], float)
    entries = {}
    for r in records:
        x = np.asarray(r["x"], float)
        if x.shape != f.shape or np.abs(x - f).max() > 1e-9 * f.max():
            raise ModelError(f"structure.file: the FRF records of {path.name} are on different "
                             "frequency grids")
        label = f"record {r.get('rsp_node')}:{r.get('rsp_dir')}/{r.get('ref_node')}:" \
                f"{r.get('ref_dir')}"
        num, den = r.get("ordinate_spec_data_type"), r.get("orddenom_spec_data_type")
        if den not in UFF_FORCE:
            raise ModelError(f"structure.file: {label} is not per unit force "
                             f"(denominator data type {shown(den)}, want 13)")
        check_abscissa(r, f"structure.file: {label}")
        for key in ("ordinate_axis_units_lab", "orddenom_axis_units_lab"):
            if not si_label(r.get(key)):
                raise ModelError(f"structure.file: {label} is in units "
                                 f"{shown(r.get(key))} ({key}); hexlin reads SI only (m, s, "
                                 "N, rad): convert the file")
        if quantity is not None and num in _UFF_QUANTITY and _UFF_QUANTITY[num] != quantity:
            raise ModelError(f"structure.quantity: {shown(quantity)} declared, but {label} "
                             f"of {path.name} holds {_UFF_QUANTITY[num]} (ordinate data type "
                             f"{num})")
        data = np.asarray(r["data"], complex)
        w = 2 * np.pi * f
        with np.errstate(divide="ignore", invalid="ignore"):
            if num == UFF_ACCELERATION:
                data = -data / w ** 2
            elif num == UFF_VELOCITY:
                data = data / (1j * w)
            elif num != UFF_DISPLACEMENT:
                raise ModelError(f"structure.file: {label} has ordinate data type "
                                 f"{shown(num)} (want 8 displacement, 11 velocity or 12 "
                                 "acceleration)")
        rsp, ref = (int(r["rsp_node"]), int(r["rsp_dir"])), (int(r["ref_node"]),
                                                              int(r["ref_dir"]))
        for node, d in (rsp, ref):
            if not 1 <= abs(d) <= 6:
                raise ModelError(f"structure.file: node {node} direction {d} is not 1-6 "
                                 "(x, y, z, rx, ry, rz)")
        sign = np.sign(rsp[1]) * np.sign(ref[1])
        entries[(rsp[0], abs(rsp[1])), (ref[0], abs(ref[1]))] = sign * data
    dofs = sorted({d for pair in entries for d in pair})
    index = {d: i for i, d in enumerate(dofs)}
    H = np.zeros((len(f), len(dofs), len(dofs)), complex)
    for a in dofs:
        for b in dofs:
            value = entries.get((a, b))
            if value is None:
                value = entries.get((b, a))
            if value is None:
                raise ModelError(f"structure.file: no FRF between node {a[0]} direction {a[1]} "
                                 f"and node {b[0]} direction {b[1]} in {path.name}")
            H[:, index[a], index[b]] = value
    return f, H, dofs


def write_uff58(path, frequency_hz, receptance, dofs) -> None:
    """Write receptances as UFF 58 records (one a DOF pair), through ``pyuff``.

    The file is replaced all-or-nothing (:func:`hexlin.io.files.atomic_write`).

    Parameters
    ----------
    path : path-like
        The file (overwritten).
    frequency_hz : array_like, shape (n_f,)
        The grid (Hz).
    receptance : array_like, shape (n_f, n, n)
        Receptances (m/N ...).
    dofs : sequence of tuple
        ``(node, direction)`` of each row (direction 1-6).
    """
    try:
        import pyuff
    except ImportError:
        raise ModelError("structure.file: writing UFF needs pyuff; install it with "
                         "pip install \"hexlin[budget]\"") from None
    H = np.asarray(receptance, complex)
    sets = []
    for i, (node_i, dir_i) in enumerate(dofs):
        for j, (node_j, dir_j) in enumerate(dofs):
            sets.append(pyuff.prepare_58(
                func_type=UFF_FRF, rsp_node=int(node_i), rsp_dir=int(dir_i),
                ref_node=int(node_j), ref_dir=int(dir_j), ref_ent_name="hexlin",
                rsp_ent_name="hexlin", data=H[:, i, j], x=np.asarray(frequency_hz, float),
                id1="receptance", ordinate_spec_data_type=UFF_DISPLACEMENT,
                orddenom_spec_data_type=13, abscissa_spec_data_type=18, binary=0))

    def write(tmp):
        os.unlink(tmp)  # pyuff appends to an existing file
        pyuff.UFF(os.fspath(tmp)).write_sets(sets, mode="add")

    atomic_write(path, write)


__all__ = ["MAX_UFF_BYTES", "QUANTITIES", "check_abscissa", "check_psd_units", "read_uff",
           "read_uff58", "si_label", "write_uff58"]
