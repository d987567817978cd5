"""The unit checks every UFF 58 reader shares (FRFs of a structure, PSDs of a source).

A record's unit labels are free text; hexlin converts nothing. A record whose labels name
anything but SI units (``g``, ``in``, ``lbf``, ``mm``), whose abscissa is not frequency
in Hz (``rad/s``, time) or, for a PSD, whose ordinate is not a power spectral density
(``N/sqrt(Hz)``, an amplitude spectrum) is refused in one line naming the record and the
unit. Unlabelled records (``NONE``, what pyuff writes by default) are taken as SI.
"""

from __future__ import annotations

import re

from ..errors import ModelError, shown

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
