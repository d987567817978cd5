"""Disturbance sources acting on the payload, read from a TOML sources file.

The sources' types are :mod:`hexlin.budget.source_types` (re-exported here); this module
reads a sources file (:func:`load_sources`, :func:`sources_from_dict`) into them, through
the readers of :mod:`hexlin.io` (TOML, spectrum CSV, UFF 58 PSD records).

Every source is reduced to wrenches at the payload CM in the payload body frame,
``w = [F, T + r x F]`` for a source at ``r`` (body frame, relative to the CM):

- discrete lines (:class:`~hexlin.budget.source_types.Line`): a complex amplitude vector
  per line, the physical signal being ``Re(w e^{j 2 pi f t})``; a reaction wheel gives
  lines whose frequency and amplitude scale with its speed (``f = h Omega / (2 pi)``,
  ``|w| = C Omega^2``), a tonal source gives lines at fixed frequencies;
- broadband spectra (:class:`~hexlin.budget.source_types.BroadbandSource`): a 6x6
  cross-spectral density of the wrench at the CM on any frequency grid (N^2/Hz, N^2 m/Hz,
  N^2 m^2/Hz).

The file format is documented in ``docs/guide/budget.md`` ("Sources file"). Values are read
as data only; nothing is evaluated.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

from ..description.validate import known_keys, number, parse_number, vector
from ..errors import ModelError, shown
from ..io.csv import read_csv_table
from ..io.files import referenced_file
from ..io.toml import read_toml
from ..io.uff import check_psd_units, read_uff

# the source types stay importable from here
from .source_types import (RPM, SPEED_UNITS, WHEEL_COMPONENTS, WRENCH,  # noqa: F401
                           BroadbandSource, Line, TonalSource, WheelSource, describe_source,
                           PSD_RTOL, check_psd, equivalent_wrench, loglog_interp, wheel_frame)


#: Source kinds of the ``[[sources]]`` tables.
KINDS = ("wheel", "tonal", "asd", "csd", "uff")
_COMMON_KEYS = ("kind", "name")

#: Most sources in one file (each is analysed on every model and BC).
MAX_SOURCES = 1000
#: Most speeds of a wheel sweep (``speed_points`` or the length of ``speeds_rpm``).
MAX_SPEEDS = 100_000
#: Most lines of one source (``[h, C]`` entries of a wheel over its components, or
#: ``[[sources.harmonics]]`` of a tonal source).
MAX_LINES = 1000
#: Most (speed, line) points of all wheels together, resonance crossings included: each
#: costs about 300 bytes in memory and in ``budget.json``/``budget_lines.csv`` (so at most
#: about 1 GB); unchecked, a 3.5 MB sources file asked for 1.89 TiB.
MAX_LINE_POINTS = 2_000_000


def load_sources(path) -> list:
    """Read a sources TOML file (``docs/guide/budget.md``, "Sources file") into sources.

    Parameters
    ----------
    path : path-like
        The TOML file; ``file`` entries are relative to its folder.

    Returns
    -------
    list of WheelSource, TonalSource, BroadbandSource
    """
    path = Path(os.fspath(path))
    data = read_toml(path, "sources")
    return sources_from_dict(data, base=path.parent)


def sources_from_dict(data, base=".") -> list:
    """Build the sources from the parsed TOML structure.

    Parameters
    ----------
    data : mapping
        With a ``sources`` array of tables.
    base : path-like
        Folder that relative ``file`` entries are resolved against.

    Returns
    -------
    list
    """
    if not isinstance(data, dict):
        raise ModelError(f"sources: must be a table, got {shown(data)}")
    known_keys(data, ("sources",), "", what="key")
    entries = data.get("sources")
    if not isinstance(entries, list) or not entries:
        raise ModelError("sources: must be a non-empty array of tables ([[sources]]), got "
                         f"{shown(entries)}")
    if len(entries) > MAX_SOURCES:
        raise ModelError(f"sources: {len(entries)} sources, more than the {MAX_SOURCES} "
                         "accepted")
    out, names, points = [], set(), 0
    for i, entry in enumerate(entries):
        where = f"sources[{i}]"
        if not isinstance(entry, dict):
            raise ModelError(f"{where}: must be a table, got {shown(entry)}")
        kind = entry.get("kind")
        if not isinstance(kind, str) or kind not in KINDS:
            raise ModelError(f"{where}.kind: unknown source kind {shown(kind)}; valid: "
                             + ", ".join(KINDS))
        name = entry.get("name", f"{kind}{i + 1}")
        if not isinstance(name, str) or not name:
            raise ModelError(f"{where}.name: must be a non-empty string, got {shown(name)}")
        if name in names:
            raise ModelError(f"{where}.name: {shown(name)} is used by another source; names "
                             "must be unique")
        names.add(name)
        reader = {"wheel": _wheel, "tonal": _tonal, "asd": _asd, "csd": _csd, "uff": _uff}
        source = reader[kind](entry, where, name, Path(base))
        if not isinstance(source, BroadbandSource):
            speeds = len(source.speeds_rpm) if isinstance(source, WheelSource) else 1
            check_line_points(where, speeds, len(source.lines), points)
            points += speeds * len(source.lines)
        out.append(source)
    return out


def _position(entry, where):
    return vector(entry.get("position", [0.0, 0.0, 0.0]), f"{where}.position")


def check_line_points(where: str, speeds: int, lines: int, used: int = 0) -> None:
    """Refuse more than :data:`MAX_LINES` lines or :data:`MAX_LINE_POINTS` points.

    Parameters
    ----------
    where : str
        The source, for the message (``sources[0]``).
    speeds, lines : int
        Speeds of the sweep (1 for a tonal source) and lines of the source.
    used : int
        Points of the sources before it.

    Raises
    ------
    ModelError
    """
    if lines > MAX_LINES:
        raise ModelError(f"{where}: {lines} lines (harmonics), more than the {MAX_LINES} "
                         "accepted per source")
    if used + speeds * lines > MAX_LINE_POINTS:
        raise ModelError(f"{where}: {speeds} speeds x {lines} lines"
                         + (f" (plus {used} points of the sources before it)" if used else "")
                         + f" is more than the {MAX_LINE_POINTS} (speed, line) points "
                         "accepted; use fewer speed_points or harmonics")


def _coefficients(value, where):
    if not isinstance(value, list):
        raise ModelError(f"{where}: must be a list of [harmonic, coefficient] pairs, got "
                         f"{shown(value)}")
    if len(value) > MAX_LINES:
        raise ModelError(f"{where}: {len(value)} harmonics, more than the {MAX_LINES} "
                         "accepted per source")
    pairs = []
    for j, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise ModelError(f"{where}[{j}]: must be a pair [harmonic, coefficient], got "
                             f"{shown(pair)}")
        h = number(pair[0], f"{where}[{j}][0]", minimum=0.0, strict=True)
        c = number(pair[1], f"{where}[{j}][1]", minimum=0.0)
        pairs.append((h, c))
    return pairs


def _wheel(entry, where, name, base):
    known_keys(entry, _COMMON_KEYS + ("position", "axis", "speed_rpm", "speed_points",
                                      "speeds_rpm", "coefficient_speed_unit", "rotor",
                                      "acts_on")
               + WHEEL_COMPONENTS, where)
    rotor = entry.get("rotor")
    if rotor is not None and not (isinstance(rotor, str) and rotor):
        raise ModelError(f"{where}.rotor: must be the name of one of the model's [[rotors]], "
                         f"got {shown(rotor)}")
    acts_on = entry.get("acts_on", "payload")
    if acts_on not in ("payload", "rotor"):
        raise ModelError(f"{where}.acts_on: must be payload or rotor, got {shown(acts_on)}")
    if acts_on == "rotor" and rotor is None:
        raise ModelError(f"{where}.acts_on: rotor needs the source's rotor key (the name of "
                         "a rotor on its bearings)")
    position = _position(entry, where)
    if "axis" not in entry:
        raise ModelError(f"{where}.axis: missing (the spin axis, body frame, e.g. [0, 0, 1])")
    axis = vector(entry["axis"], f"{where}.axis")
    if not np.linalg.norm(axis) > 0:
        raise ModelError(f"{where}.axis: must be a non-zero vector, got {axis.tolist()}")
    if "speeds_rpm" in entry:
        if "speed_rpm" in entry or "speed_points" in entry:
            raise ModelError(f"{where}.speeds_rpm: give either speeds_rpm (a list) or "
                             "speed_rpm = [min, max] with speed_points, not both")
        value = entry["speeds_rpm"]
        if not isinstance(value, list) or not value:
            raise ModelError(f"{where}.speeds_rpm: must be a non-empty list of speeds (rpm), "
                             f"got {shown(value)}")
        if len(value) > MAX_SPEEDS:
            raise ModelError(f"{where}.speeds_rpm: {len(value)} speeds, more than the "
                             f"{MAX_SPEEDS} accepted")
        speeds = np.array([number(s, f"{where}.speeds_rpm[{j}]", minimum=0.0)
                           for j, s in enumerate(value)])
    else:
        if "speed_rpm" not in entry:
            raise ModelError(f"{where}.speed_rpm: missing (the speed range [min, max] in rpm, "
                             "or a list speeds_rpm)")
        value = entry["speed_rpm"]
        if not isinstance(value, list) or len(value) != 2:
            raise ModelError(f"{where}.speed_rpm: must be [min, max] in rpm, got {shown(value)}")
        lo = number(value[0], f"{where}.speed_rpm[0]", minimum=0.0)
        hi = number(value[1], f"{where}.speed_rpm[1]", minimum=lo)
        points = entry.get("speed_points", 200)
        if (isinstance(points, bool) or not isinstance(points, int)
                or not 1 <= points <= MAX_SPEEDS):
            raise ModelError(f"{where}.speed_points: must be an integer from 1 to {MAX_SPEEDS}, "
                             f"got {shown(points)}")
        speeds = np.linspace(lo, hi, points)
    unit = entry.get("coefficient_speed_unit", "rad/s")
    if not isinstance(unit, str) or unit not in SPEED_UNITS:
        raise ModelError(f"{where}.coefficient_speed_unit: must be one of "
                         f"{', '.join(SPEED_UNITS)}, got {shown(unit)}")
    scale = SPEED_UNITS[unit] ** 2  # C per (unit)^2 -> per (rad/s)^2
    a, u, v = wheel_frame(axis)
    directions = {"radial_force": (u - 1j * v, 0), "axial_force": (a + 0j, 0),
                  "radial_torque": (u - 1j * v, 1), "axial_torque": (a + 0j, 1)}
    lines = []
    for component in WHEEL_COMPONENTS:
        if component not in entry:
            continue
        direction, slot = directions[component]
        for h, c in _coefficients(entry[component], f"{where}.{component}"):
            vec = c * scale * direction
            zero = np.zeros(3, dtype=complex)
            force, torque = (vec, zero) if slot == 0 else (zero, vec)
            lines.append(Line(ratio=h, wrench=equivalent_wrench(force, torque, position),
                              harmonic=h, component=component, coefficient=c * scale))
    if not lines:
        raise ModelError(f"{where}: no harmonics; give at least one of "
                         + ", ".join(WHEEL_COMPONENTS))
    check_line_points(where, len(speeds), len(lines))
    return WheelSource(name=name, position=position, axis=a, speeds_rpm=speeds,
                       lines=tuple(lines), rotor=rotor, acts_on=acts_on)


def _tonal(entry, where, name, base):
    known_keys(entry, _COMMON_KEYS + ("position", "fundamental_hz", "harmonics"), where)
    position = _position(entry, where)
    if "fundamental_hz" not in entry:
        raise ModelError(f"{where}.fundamental_hz: missing (the fundamental frequency, Hz)")
    f0 = number(entry["fundamental_hz"], f"{where}.fundamental_hz", strict=True)
    harmonics = entry.get("harmonics")
    if not isinstance(harmonics, list) or not harmonics:
        raise ModelError(f"{where}.harmonics: must be a non-empty array of tables "
                         f"([[sources.harmonics]]), got {shown(harmonics)}")
    check_line_points(where, 1, len(harmonics))
    lines = []
    for j, item in enumerate(harmonics):
        w = f"{where}.harmonics[{j}]"
        if not isinstance(item, dict):
            raise ModelError(f"{w}: must be a table, got {shown(item)}")
        known_keys(item, ("order", "force", "torque", "force_phase_deg", "torque_phase_deg"), w)
        order = number(item.get("order", j + 1), f"{w}.order", strict=True)
        parts = []
        for key in ("force", "torque"):
            amp = vector(item.get(key, [0.0, 0.0, 0.0]), f"{w}.{key}")
            phase = vector(item.get(f"{key}_phase_deg", [0.0, 0.0, 0.0]), f"{w}.{key}_phase_deg")
            parts.append(amp * np.exp(1j * np.radians(phase)))
        lines.append(Line(ratio=order * f0, wrench=equivalent_wrench(*parts, position),
                          harmonic=order, component="tonal"))
    return TonalSource(name=name, fundamental_hz=f0, position=position, lines=tuple(lines))


def _file(entry, where, base, suffixes=(".csv",), what="a spectrum CSV"):
    if "file" not in entry:
        raise ModelError(f"{where}.file: missing (path relative to the sources file)")
    return referenced_file(entry["file"], base, f"{where}.file", suffixes, what)


#: Largest spectrum CSV read (bytes).
MAX_SPECTRUM_BYTES = 256 * 2 ** 20
#: Most rows of a spectrum (CSV or UFF record): a source holds a 6 x 6 complex CSD per
#: row (576 bytes, so 150 MB at this cap); an FFT-based PSD has a few thousand lines.
MAX_SPECTRUM_ROWS = 2 ** 18


def _read_csv(path, where):
    header, body = read_csv_table(path, f"{where}.file", MAX_SPECTRUM_BYTES, MAX_SPECTRUM_ROWS,
                                  "frequency_hz", "a spectrum CSV")
    table = np.empty((len(body), len(header)))
    for r, row in enumerate(body):
        for c, cell in enumerate(row):
            try:   # neither the cell nor the header is quoted: no message shows a
                # referenced file's content
                table[r, c] = parse_number(cell, "")
            except ModelError:
                raise ModelError(f"{where}.file: {path.name} row {r + 2}, column {c + 1}: "
                                 "must be a finite number (decimal notation, like "
                                 "1.5e-3)") from None
    f = table[:, header.index("frequency_hz")]
    if not (np.all(f > 0) and np.all(np.diff(f) > 0)):
        raise ModelError(f"{where}.file: {path.name}: column 'frequency_hz' must be "
                         "increasing frequencies > 0 Hz")
    return header, table, f


#: Largest ASD value read: its square, the PSD, is a finite double.
MAX_ASD = math.sqrt(sys.float_info.max)


def _asd(entry, where, name, base):
    known_keys(entry, _COMMON_KEYS + ("file", "position"), where)
    path = _file(entry, where, base)
    header, table, f = _read_csv(path, where)
    for column in header:
        if column != "frequency_hz" and column not in WRENCH:
            raise ModelError(f"{where}.file: {path.name}: unknown column "
                             f"{header.index(column) + 1} in the header; valid: frequency_hz, "
                             + ", ".join(WRENCH))
    axes = [c for c in header if c in WRENCH]
    if not axes:
        raise ModelError(f"{where}.file: {path.name}: missing column: need frequency_hz and "
                         "at least one of " + ", ".join(WRENCH))
    S = np.zeros((len(f), 6, 6), dtype=complex)
    for column in axes:
        values = table[:, header.index(column)]
        if np.any(values < 0):
            raise ModelError(f"{where}.file: {path.name}: column {shown(column)}: an ASD must be "
                             ">= 0 (N/sqrt(Hz) or N m/sqrt(Hz))")
        if np.any(values > MAX_ASD):
            raise ModelError(f"{where}.file: {path.name}: column {shown(column)}: an ASD of "
                             f"{values.max():g} has a PSD (its square) beyond double precision; "
                             f"at most {MAX_ASD:.3g} (N/sqrt(Hz) or N m/sqrt(Hz))")
        k = WRENCH.index(column)
        S[:, k, k] = values ** 2
    return BroadbandSource(name=name, kind="asd", parts=((f, S),),
                           position=_position(entry, where), file=str(path))


def _csd(entry, where, name, base):
    known_keys(entry, _COMMON_KEYS + ("file", "position"), where)
    path = _file(entry, where, base)
    header, table, f = _read_csv(path, where)
    S = np.zeros((len(f), 6, 6), dtype=complex)
    valid = ["frequency_hz"] + [f"{WRENCH[a]}.{WRENCH[b]}{part}" for a in range(6)
                                for b in range(a, 6) for part in ("", "_im")]
    for column in header:
        if column == "frequency_hz":
            continue
        if column not in valid:
            raise ModelError(f"{where}.file: {path.name}: unknown column "
                             f"{header.index(column) + 1} in the header; valid: frequency_hz "
                             "and A.B or A.B_im with A before or equal to B in "
                             + ", ".join(WRENCH) + " (e.g. Fx.Fx, Fx.Ty, Fx.Ty_im)")
        pair, imag = (column[:-3], True) if column.endswith("_im") else (column, False)
        a, b = (WRENCH.index(p) for p in pair.split("."))
        values = table[:, header.index(column)]
        if a == b and imag:
            raise ModelError(f"{where}.file: {path.name}: column {shown(column)}: a diagonal "
                             "(auto) spectrum is real; drop it")
        if a == b and np.any(values < 0):
            raise ModelError(f"{where}.file: {path.name}: column {shown(column)}: a PSD must be "
                             f">= 0")
        S[:, a, b] += 1j * values if imag else values
        if a != b:
            S[:, b, a] = np.conj(S[:, a, b])
    if not any(f"{w}.{w}" in header for w in WRENCH):
        raise ModelError(f"{where}.file: {path.name}: missing column: need frequency_hz and "
                         "at least one diagonal PSD column such as Fx.Fx")
    check_psd(f, S, f"{where}.file: {path.name}")
    return BroadbandSource(name=name, kind="csd", parts=((f, S),),
                           position=_position(entry, where), file=str(path))


#: UFF 58 response directions (rsp_dir, sign ignored) -> wrench component.
UFF_DIRECTIONS = {1: "Fx", 2: "Fy", 3: "Fz", 4: "Tx", 5: "Ty", 6: "Tz"}
#: UFF 58 function type accepted: 9 = power spectral density.
UFF_PSD = 9


def _uff(entry, where, name, base):
    known_keys(entry, _COMMON_KEYS + ("file", "position"), where)
    path = _file(entry, where, base, (".uff", ".unv"), "UFF 58 PSD records")
    records = read_uff(path, f"{where}.file")
    if not records:
        raise ModelError(f"{where}.file: {path.name} holds no UFF records")
    spectra = {}
    for r, record in enumerate(records):
        rtype = record.get("type")
        if rtype != 58:
            raise ModelError(f"{where}.file: {path.name} record {r}: UFF dataset type "
                             f"{rtype}, need type 58 (function at a node)")
        ftype = record.get("func_type")
        if ftype != UFF_PSD:
            raise ModelError(f"{where}.file: {path.name} record {r}: function type {ftype}, "
                             f"need {UFF_PSD} (power spectral density, N^2/Hz)")
        direction = UFF_DIRECTIONS.get(abs(int(record.get("rsp_dir", 0))))
        if direction is None:
            raise ModelError(f"{where}.file: {path.name} record {r}: response direction "
                             f"{record.get('rsp_dir')}, need 1-6 (X, Y, Z, RX, RY, RZ)")
        if direction in spectra:
            raise ModelError(f"{where}.file: {path.name} record {r}: a second {direction} "
                             "spectrum (one per direction; axes are uncorrelated)")
        check_psd_units(record, f"{where}.file: {path.name} record {r}",
                        moment=direction.startswith("T"))
        x = np.asarray(record["x"], dtype=float)
        y = np.asarray(record["data"])
        if len(x) > MAX_SPECTRUM_ROWS:
            raise ModelError(f"{where}.file: {path.name} record {r}: {len(x)} frequencies, "
                             f"more than the {MAX_SPECTRUM_ROWS} accepted")
        if np.iscomplexobj(y):
            if np.any(np.abs(y.imag) > 1e-12 * np.abs(y).max(initial=0.0)):
                raise ModelError(f"{where}.file: {path.name} record {r}: an auto spectrum "
                                 "must be real")
            y = y.real
        if not (np.all(np.isfinite(x)) and np.all(x > 0) and np.all(np.diff(x) > 0)):
            raise ModelError(f"{where}.file: {path.name} record {r}: the abscissa must be "
                             "increasing frequencies > 0 Hz")
        if not (np.all(np.isfinite(y)) and np.all(y >= 0)) or len(y) != len(x) or len(x) < 2:
            raise ModelError(f"{where}.file: {path.name} record {r}: the PSD must be >= 0 "
                             "with one value per frequency (at least 2)")
        spectra[direction] = (x, y)
    parts = []
    for direction, (x, y) in spectra.items():
        S = np.zeros((len(x), 6, 6), dtype=complex)
        k = WRENCH.index(direction)
        S[:, k, k] = y
        parts.append((x, S))
    return BroadbandSource(name=name, kind="uff", parts=tuple(parts),
                           position=_position(entry, where), file=str(path))


