"""Disturbance sources acting on the payload, read from a TOML sources file.

Every source is reduced to wrenches at the payload CM in the payload body frame,
``w = [F, T + r x F]`` for a source at ``r`` (body frame, relative to the CM):

- discrete lines (:class:`Line`): a complex amplitude vector per line, the physical
  signal being ``Re(w e^{j 2 pi f t})``; a reaction wheel gives lines whose frequency
  and amplitude scale with its speed (``f = h Omega / (2 pi)``, ``|w| = C Omega^2``),
  a tonal source gives lines at fixed frequencies;
- broadband spectra (:class:`BroadbandSource`): a 6x6 cross-spectral density of the
  wrench at the CM on any frequency grid (N^2/Hz, N^2 m/Hz, N^2 m^2/Hz).

The file format is documented in the README ("Microvibration budget"). Values are read
as data only; nothing is evaluated.
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..description.validate import known_keys, number, parse_number, vector
from ..description.toml import read_text, read_toml, read_uff
from ..description.uff import check_psd_units
from ..errors import ModelError, shown
from ..files import referenced_file
from ..kinematics import transport


#: Payload wrench components (body frame), the columns of H and of the CSV files.
WRENCH = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
#: Source kinds of the ``[[sources]]`` tables.
KINDS = ("wheel", "tonal", "asd", "csd", "uff")
#: Wheel disturbance components, in the order of their wrench slots.
WHEEL_COMPONENTS = ("radial_force", "axial_force", "radial_torque", "axial_torque")
#: Units accepted for the speed in the wheel coefficients: C in N/(unit)^2 or N m/(unit)^2,
#: with the factor that turns a speed in rad/s into that unit.
SPEED_UNITS = {"rad/s": 1.0, "rev/s": 1.0 / (2.0 * math.pi), "rpm": 60.0 / (2.0 * math.pi)}
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm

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


def equivalent_wrench(force, torque, position) -> np.ndarray:
    """The wrench at the payload CM of a force and torque applied at ``position``.

    Parameters
    ----------
    force, torque : array_like, shape (..., 3)
        Force (N) and torque (N m), body frame; complex amplitudes allowed.
    position : array_like, shape (3,)
        Point of application (m, body frame, relative to the CM).

    Returns
    -------
    ndarray, shape (..., 6)
        ``[F, T + r x F]``.
    """
    force = np.asarray(force)
    torque = np.asarray(torque)
    r = np.asarray(position, dtype=float)
    return np.concatenate([force, torque + np.cross(r, force)], axis=-1)


def wheel_frame(axis):
    """Unit spin axis ``a`` and radial unit vectors ``u, v`` with ``u x v = a``.

    Parameters
    ----------
    axis : array_like, shape (3,)
        Spin axis (body frame), any length > 0.

    Returns
    -------
    a, u, v : ndarray, shape (3,)
    """
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    u = np.cross(helper, a)
    u /= np.linalg.norm(u)
    return a, u, np.cross(a, u)


@dataclass(frozen=True)
class Line:
    """One discrete line of a source: a complex wrench amplitude at the CM.

    Attributes
    ----------
    ratio : float
        Frequency per unit speed: a wheel line sits at ``ratio * Omega / (2 pi)`` Hz
        (``ratio`` is the harmonic number h); for a tonal line the frequency itself (Hz).
    wrench : ndarray, shape (6,), complex
        Amplitude at the CM, body frame; for a wheel per unit ``Omega^2`` (rad/s)^2.
    harmonic : float
        The harmonic number (wheel) or order (tonal).
    component : str
        ``radial_force``, ``axial_force``, ``radial_torque``, ``axial_torque`` or ``tonal``.
    coefficient : float
        Wheel lines: C in SI, N/(rad/s)^2 or N m/(rad/s)^2 (0 for tonal lines).
    """

    ratio: float
    wrench: np.ndarray
    harmonic: float
    component: str
    coefficient: float = 0.0


@dataclass(frozen=True)
class WheelSource:
    """A reaction or momentum wheel, harmonic empirical model.

    At speed ``Omega`` (rad/s) the harmonic ``h`` of a component has frequency
    ``h Omega / (2 pi)`` Hz and amplitude ``C Omega^2`` (Masterson, Miller and Grogan,
    J. Sound Vib. 249(3), 2002). Radial components rotate with the wheel:
    ``F(t) = C Omega^2 (u cos(h Omega t) + v sin(h Omega t))``, the complex amplitude
    ``C Omega^2 (u - j v)`` (signal ``Re(w e^{j w t})``), ``u x v`` along the spin axis;
    axial components act along the axis.

    Attributes
    ----------
    name : str
    position, axis : ndarray, shape (3,)
        Mounting point (m) and spin axis, body frame.
    speeds_rpm : ndarray
        Wheel speeds of the sweep (rpm, >= 0).
    lines : tuple of Line
        Per unit ``Omega^2`` in (rad/s)^2, already moved to the CM.
    kind : str
        The source kind, always ``"wheel"`` (the ``kind`` key of its ``[[sources]]``
        table).
    rotor : str or None
        The model's rotor (``[[rotors]]`` name) this wheel is: the plant is then taken
        with that rotor at each speed of the sweep (:mod:`hexlin.budget.at_speed`).
    acts_on : str
        Where the lines act: ``"payload"`` (the housing, default) or ``"rotor"`` (the
        rotor body of a rotor on its bearings, e.g. its static imbalance).
    """

    name: str
    position: np.ndarray
    axis: np.ndarray
    speeds_rpm: np.ndarray
    lines: tuple
    kind: str = "wheel"
    rotor: str | None = None
    acts_on: str = "payload"

    @property
    def speeds_rad_s(self) -> np.ndarray:
        """The sweep speeds in rad/s."""
        return self.speeds_rpm * RPM

    def line_frequencies_hz(self, speeds_rpm=None) -> np.ndarray:
        """Frequencies of every line at every speed, shape ``(n_speeds, n_lines)`` (Hz).

        Parameters
        ----------
        speeds_rpm : array_like, optional
            Default: the sweep speeds.
        """
        w = self.speeds_rad_s if speeds_rpm is None else np.asarray(speeds_rpm) * RPM
        return np.outer(w, [line.ratio for line in self.lines]) / (2.0 * math.pi)

    def line_wrenches(self, speeds_rpm=None) -> np.ndarray:
        """Complex CM wrenches of every line at every speed, shape ``(n_s, n_lines, 6)``.

        Parameters
        ----------
        speeds_rpm : array_like, optional
            Default: the sweep speeds.
        """
        w = self.speeds_rad_s if speeds_rpm is None else np.asarray(speeds_rpm) * RPM
        unit = np.array([line.wrench for line in self.lines])
        return (w ** 2)[:, None, None] * unit[None]


@dataclass(frozen=True)
class TonalSource:
    """A tonal source (e.g. a cryocooler compressor): lines at fixed frequencies.

    Attributes
    ----------
    name : str
    fundamental_hz : float
    position : ndarray, shape (3,)
    lines : tuple of Line
        ``ratio`` is the line frequency (Hz); amplitudes at the CM.
    kind : str
        The source kind, always ``"tonal"`` (the ``kind`` key of its ``[[sources]]``
        table).
    """

    name: str
    fundamental_hz: float
    position: np.ndarray
    lines: tuple
    kind: str = "tonal"

    def line_frequencies_hz(self) -> np.ndarray:
        """Frequencies of the lines (Hz), shape ``(n_lines,)``."""
        return np.array([line.ratio for line in self.lines])

    def line_wrenches(self) -> np.ndarray:
        """Complex CM wrenches of the lines, shape ``(n_lines, 6)``."""
        return np.array([line.wrench for line in self.lines])


@dataclass(frozen=True)
class BroadbandSource:
    """A broadband source: a 6x6 CSD of the wrench at the CM, interpolated on demand.

    Attributes
    ----------
    name : str
    kind : str
        ``asd``, ``csd`` or ``uff``.
    parts : tuple of (ndarray, ndarray)
        ``(frequency_hz, S)`` pairs: breakpoints (Hz, increasing) and the CSD there,
        shape ``(n, 6, 6)`` (N^2/Hz, N^2 m/Hz, N^2 m^2/Hz), at the point of application
        in the body frame. Each part is zero outside its breakpoints; parts add (a UFF
        file gives one part per record).
    position : ndarray, shape (3,)
        Point of application; :meth:`csd` moves it to the CM.
    file : str
    """

    name: str
    kind: str
    parts: tuple
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    file: str = ""

    def csd(self, frequency_hz) -> np.ndarray:
        """The CSD of the CM wrench on a grid, shape ``(n_f, 6, 6)``.

        Diagonal entries (PSDs) are interpolated log-log between rows (that is, the ASD
        is; linearly next to a zero row). An off-diagonal entry is interpolated as its
        coherence ``gamma_ab = |S_ab| / sqrt(S_aa S_bb)`` and its (unwrapped) phase
        ``phi_ab``, each linearly in log f, and rebuilt as
        ``gamma_ab e^{j phi_ab} sqrt(S_aa S_bb)`` from the interpolated diagonal: a
        positive semi-definite pair of rows stays so in between (interpolating
        ``S_ab`` itself linearly does not when the PSDs vary, since the geometric mean
        of the diagonal falls below the arithmetic one). Each part is zero outside its
        frequency range.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz) > 0.
        """
        f = np.asarray(frequency_hz, dtype=float)
        out = np.zeros((len(f), 6, 6), dtype=complex)
        for fp, S in self.parts:
            asd = np.zeros((len(f), 6))  # the interpolated sqrt(S_aa) of this part
            row_asd = np.sqrt(np.clip(np.einsum("fii->fi", S).real, 0.0, None))
            for a in range(6):
                if np.any(row_asd[:, a]):
                    asd[:, a] = loglog_interp(f, fp, row_asd[:, a])
                    out[:, a, a] += asd[:, a] ** 2
            for a in range(6):
                for b in range(a + 1, 6):
                    column = S[:, a, b]
                    if not np.any(column):
                        continue
                    scale = row_asd[:, a] * row_asd[:, b]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        gamma = np.where(scale > 0, np.abs(column) / np.where(
                            scale > 0, scale, 1.0), 0.0)
                    phase = np.unwrap(np.angle(column))
                    value = (_loglin(f, fp, gamma) * np.exp(1j * _loglin(f, fp, phase))
                             * (asd[:, a] * asd[:, b]))
                    out[:, a, b] += value
                    out[:, b, a] += np.conj(value)
        if self.kind == "csd":  # 3 or more coherent inputs whose phases wrap apart
            check_psd(f, out, f"source {shown(self.name)}: between the rows of "
                                     f"{Path(self.file).name}")
        T = transport(self.position).T  # the wrench at the position -> at the CM
        return T @ out @ T.T


def loglog_interp(x, xp, fp) -> np.ndarray:
    """Log-log interpolation of a non-negative function; zero outside ``[xp[0], xp[-1]]``.

    Between two rows one of which is zero it interpolates linearly in log x.

    Parameters
    ----------
    x : array_like
        Where to evaluate (> 0).
    xp : array_like
        Increasing breakpoints (> 0).
    fp : array_like
        Values >= 0 at the breakpoints.

    Returns
    -------
    ndarray
    """
    x = np.asarray(x, dtype=float)
    xp = np.asarray(xp, dtype=float)
    fp = np.asarray(fp, dtype=float)
    inside = (x >= xp[0]) & (x <= xp[-1])
    j = np.clip(np.searchsorted(xp, x, side="right") - 1, 0, len(xp) - 2)
    lx = np.log(x[inside]), np.log(xp)
    jj = j[inside]
    step = lx[1][jj + 1] - lx[1][jj]  # 0 for rows 1 ulp apart: equal in log
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(step > 0, (lx[0] - lx[1][jj]) / np.where(step > 0, step, 1.0), 0.0)
    a, b = fp[jj], fp[jj + 1]
    positive = (a > 0) & (b > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        logv = np.exp(np.log(np.where(positive, a, 1.0))
                      + t * (np.log(np.where(positive, b, 1.0))
                             - np.log(np.where(positive, a, 1.0))))
    out = np.zeros(x.shape)
    out[inside] = np.where(positive, logv, a + t * (b - a))
    return out


def _loglin(x, xp, fp):
    x = np.asarray(x, dtype=float)
    inside = (x >= xp[0]) & (x <= xp[-1])
    out = np.zeros(x.shape)
    out[inside] = np.interp(np.log(x[inside]), np.log(xp), fp)
    return out


# ----------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------

def load_sources(path) -> list:
    """Read a sources TOML file (see the README) into source objects.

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
    text = read_text(path, f"{where}.file", limit=MAX_SPECTRUM_BYTES)
    text = text.removeprefix("\ufeff")  # Excel's "CSV UTF-8" starts with a byte-order mark
    rows = [row for row in csv.reader(io.StringIO(text, newline=""))
            if row and any(c.strip() for c in row)]
    if not rows:
        raise ModelError(f"{where}.file: {shown(str(path))} is empty (need a header row)")
    header = [c.strip() for c in rows[0]]
    if "frequency_hz" not in header:
        raise ModelError(f"{where}.file: {path.name}: missing column 'frequency_hz' (the "
                         "first row is the header of a spectrum CSV)")
    if len(set(header)) != len(header):
        raise ModelError(f"{where}.file: {path.name}: repeated column names in the header")
    body = rows[1:]
    if len(body) > MAX_SPECTRUM_ROWS:
        raise ModelError(f"{where}.file: {path.name}: {len(body)} data rows, more than the "
                         f"{MAX_SPECTRUM_ROWS} accepted")
    if len(body) < 2:
        raise ModelError(f"{where}.file: {path.name}: need at least 2 data rows, got {len(body)}")
    table = np.empty((len(body), len(header)))
    for r, row in enumerate(body):
        if len(row) != len(header):
            raise ModelError(f"{where}.file: {path.name} row {r + 2}: {len(row)} values for "
                             f"{len(header)} columns")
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


#: Relative tolerance of the positive semi-definiteness check of a CSD: an eigenvalue
#: below ``-PSD_RTOL`` times the largest one at that frequency is refused (a table written
#: from ``a a^H`` in 16 digits has eigenvalues of about -1e-16 times the largest).
PSD_RTOL = 1e-12


def check_psd(frequency_hz, S, where: str) -> None:
    """Refuse a CSD that is not positive semi-definite at some frequency.

    Parameters
    ----------
    frequency_hz : ndarray, shape (n,)
    S : ndarray, shape (n, 6, 6)
        Hermitian CSDs.
    where : str
        Field for the message (``sources[0].file: csd.csv``).

    Raises
    ------
    ModelError
        Naming the first bad frequency and the pair of inputs: the 2 x 2 minor
        ``S_aa S_bb - |S_ab|^2`` most negative there, or else the two largest
        components of the eigenvector of the negative eigenvalue.
    """
    w, V = np.linalg.eigh(S)
    bad = w[:, 0] < -PSD_RTOL * np.maximum(w[:, -1], 0.0)
    if not np.any(bad):
        return
    i = int(np.argmax(bad))
    d = S[i].diagonal().real
    minor = np.outer(d, d) - np.abs(S[i]) ** 2
    np.fill_diagonal(minor, np.inf)
    a, b = np.unravel_index(int(np.argmin(minor)), minor.shape)
    if not minor[a, b] < -PSD_RTOL * max(d.max(), 0.0) ** 2:
        a, b = np.sort(np.argsort(np.abs(V[i, :, 0]))[-2:])
    a, b = sorted((int(a), int(b)))
    raise ModelError(f"{where}: the CSD is not positive semi-definite at "
                     f"{frequency_hz[i]:g} Hz (smallest eigenvalue {w[i, 0]:.3g}, largest "
                     f"{w[i, -1]:.3g}), between inputs {WRENCH[a]} and {WRENCH[b]}: a CSD "
                     "needs |S_ab|^2 <= S_aa S_bb (coherence <= 1) and all eigenvalues >= 0")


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


def describe_source(source) -> dict:
    """A source as plain data for ``budget.json``.

    Parameters
    ----------
    source : WheelSource, TonalSource or BroadbandSource

    Returns
    -------
    dict
    """
    out = {"name": source.name, "kind": source.kind,
           "position": np.asarray(source.position).tolist()}
    if isinstance(source, WheelSource):
        out.update({"axis": source.axis.tolist(), "speeds_rpm": source.speeds_rpm.tolist(),
                    "lines": [{"harmonic": x.harmonic, "component": x.component,
                               "coefficient_si": x.coefficient}
                              for x in source.lines],
                    "coefficient_unit": "N/(rad/s)^2 or N m/(rad/s)^2, per radial component"})
    elif isinstance(source, TonalSource):
        out.update({"fundamental_hz": source.fundamental_hz,
                    "lines": [{"order": x.harmonic, "frequency_hz": x.ratio,
                               "wrench_re": x.wrench.real.tolist(),
                               "wrench_im": x.wrench.imag.tolist()} for x in source.lines]})
    else:
        out.update({"file": source.file,
                    "frequency_range_hz": [float(min(p[0][0] for p in source.parts)),
                                           float(max(p[0][-1] for p in source.parts))]})
    return out
