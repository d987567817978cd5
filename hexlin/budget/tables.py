"""The CSV tables of a budget (``budget_spectra.csv``, ``budget_lines.csv``,
``budget_summary.csv``, ``budget_margins.csv``): :meth:`Budget.csv_tables`."""

from __future__ import annotations

import csv
import functools
import io as _stringio

import numpy as np

from ..conventions import OUTPUTS, ZERO_DB

#: On a structure: the insertion loss's name in the tables, for what it is (the reference
#: is the source hard-mounted on rigid ground, not on the structure).
IL_ON_STRUCTURE = "insertion_loss_vs_rigid_hard_mount_db"


def _db(value) -> float:
    """A dB value as shown in the summary and CSV tables: the +-400 dB that stand for a
    ratio with an exact zero (:func:`hexlin.conventions.magnitude_db` with ``bounded``) as
    +-inf."""
    v = float(value)
    return np.inf if v >= -ZERO_DB else (-np.inf if v <= ZERO_DB else v)


def _db_cell(value) -> str:
    """CSV text of a dB value (``inf`` / ``-inf`` for a ratio with an exact zero)."""
    return repr(_db(value))


def _axis_verdict(result, axis) -> str:
    """``pass`` / ``fail`` of one axis against the requirement; "" when it has no limit
    on that axis (or only a mask of a kind the sources do not produce)."""
    ok = result.margins.get(axis, {}).get("pass")
    return "" if ok is None else ("pass" if ok else "fail")


def _table(file_name: str):
    """The one CSV writer of the tables: a generator of ``file_name``'s rows (from a list
    of results) becomes the function that returns its text."""
    def decorate(rows):
        @functools.wraps(rows)
        def text(results) -> str:
            buffer = _stringio.StringIO()
            csv.writer(buffer, lineterminator="\n").writerows(rows(results))
            return buffer.getvalue()
        text.__doc__ = (f"The text of ``{file_name}``.\n\n"
                        "Parameters\n----------\nresults : list of BudgetResult\n\n"
                        "Returns\n-------\nstr\n")
        return text
    return decorate


@_table("budget_spectra.csv")
def spectra_csv(results):
    prefix = len(results) > 1
    header, columns = ["frequency_hz"], []
    for r in results:
        quantities = [("asd", r.asd, r.outputs), ("asd_hard", r.asd_hard, OUTPUTS),
                      ("cumulative_rms", r.cumulative_rms, r.outputs),
                      ("insertion_loss_db" if r.rigid_base is None else IL_ON_STRUCTURE,
                       r.insertion_loss_db, OUTPUTS),
                      ("envelope", r.envelope, r.outputs),
                      ("envelope_hard", r.envelope_hard, OUTPUTS)]
        if r.rigid_base is not None:
            rigid = r.rigid_base
            quantities += [("asd_rigid_base", rigid.asd, OUTPUTS),
                           ("cumulative_rms_rigid_base", rigid.cumulative_rms, OUTPUTS),
                           ("envelope_rigid_base", rigid.envelope, OUTPUTS)]
        for quantity, array, names in quantities:
            for k, axis in enumerate(names):
                name = f"{axis}_{quantity}"
                header.append(f"{r.label} {name}" if prefix else name)
                columns.append([_db_cell(x) for x in array[:, k].tolist()]
                               if quantity.startswith("insertion_loss")
                               else _texts(array[:, k]))
    yield header
    for i, f in enumerate(_texts(results[0].frequency_hz)):
        yield [f] + [c[i] for c in columns]


def _texts(array) -> list:
    """``repr`` of each float of ``array``, as nested lists of its shape: the tables'
    text of a number, taken in bulk (Python floats, not one numpy scalar at a time)."""
    a = np.asarray(array, float)
    if a.ndim < 2:
        return list(map(repr, a.ravel().tolist()))
    texts = [list(map(repr, row)) for row in a.reshape(-1, a.shape[-1]).tolist()]
    for n in reversed(a.shape[1:-1]):
        texts = [texts[i:i + n] for i in range(0, len(texts), n)]
    return texts


@_table("budget_lines.csv")
def lines_csv(results):
    outputs = results[0].outputs if results else OUTPUTS
    yield (["result", "source", "speed_rpm", "harmonic", "component", "frequency_hz"]
           + list(outputs) + [f"{a}_hard" for a in OUTPUTS])
    for r in results:
        for w in r.waterfalls:
            harmonics, frequency = _texts(w.harmonics), _texts(w.frequency_hz)
            amplitude, hard = _texts(w.amplitude), _texts(w.hard)
            for k, speed in enumerate(_texts(w.speeds_rpm)):
                for i, h in enumerate(harmonics):
                    yield ([r.label, w.source, speed, h, w.components[i], frequency[k][i]]
                           + amplitude[k][i] + hard[k][i])
        for t in r.tonals:
            frequency, amplitude, hard = (_texts(t.frequency_hz), _texts(t.amplitude),
                                          _texts(t.hard))
            for i, h in enumerate(_texts(t.harmonics)):
                yield ([r.label, t.source, "", h, "tonal", frequency[i]] + amplitude[i]
                       + hard[i])


@_table("budget_summary.csv")
def summary_csv(results):
    coupled = any(r.rigid_base is not None for r in results)
    yield (["result", "bc", "axis", "band_rms", "band_rms_hard", "band_rms_broadband",
            "band_rms_lines", IL_ON_STRUCTURE if coupled else "insertion_loss_band_db",
            "worst_margin_db", "axis_verdict", "verdict"]
           + (["band_rms_rigid_base", "change_db", "axis_verdict_rigid_base",
               "verdict_rigid_base"] if coupled else []))
    for r in results:
        for axis in r.outputs:
            m = r.margins.get(axis, {}).get("worst_margin_db")
            base = axis in OUTPUTS
            row = [r.label, r.bc, axis, repr(r.band_rms[axis]),
                   repr(r.band_rms_hard[axis]) if base else "",
                   repr(r.band_rms_broadband[axis]), repr(r.band_rms_lines[axis]),
                   _db_cell(r.insertion_loss_band_db[axis]) if base else "",
                   "" if m is None else _db_cell(m), _axis_verdict(r, axis), r.verdict or ""]
            if coupled:
                rigid = r.rigid_base
                row += ([repr(rigid.band_rms[axis]), _db_cell(r.change_db[axis]),
                         _axis_verdict(rigid, axis), rigid.verdict or ""]
                        if rigid is not None and base else ["", "", "", ""])
            yield row


@_table("budget_margins.csv")
def margins_csv(results):
    yield ["result", "axis", "kind", "frequency_hz", "level", "mask", "margin_db"]
    for r in results:
        for axis, entry in r.margins.items():
            m = entry.get("mask")
            if m is None:
                continue
            for f, level, mask, margin in zip(m["frequency_hz"], m["level"], m["mask"],
                                              m["margin_db"]):
                yield [r.label, axis, m["kind"], repr(f), repr(level), repr(mask),
                       _db_cell(margin)]
