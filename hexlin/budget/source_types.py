"""Disturbance sources as types: lines, wheels, tonal and broadband sources, and their
wrenches at the payload CM.

Every source is reduced to wrenches at the payload CM in the payload body frame,
``w = [F, T + r x F]`` for a source at ``r`` (body frame, relative to the CM)
(:func:`equivalent_wrench`): discrete lines (:class:`Line`) of a reaction wheel
(:class:`WheelSource`, lines scaling with its speed) or of a tonal source
(:class:`TonalSource`, fixed frequencies), and broadband spectra
(:class:`BroadbandSource`, a 6x6 cross-spectral density of the wrench). The sources file
is read into them by :mod:`hexlin.budget.sources`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ModelError, shown
from ..kinematics import skew


#: Payload wrench components (body frame), the columns of H and of the CSV files.
WRENCH = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
#: Wheel disturbance components, in the order of their wrench slots.
WHEEL_COMPONENTS = ("radial_force", "axial_force", "radial_torque", "axial_torque")
#: Units accepted for the speed in the wheel coefficients: C in N/(unit)^2 or N m/(unit)^2,
#: with the factor that turns a speed in rad/s into that unit.
SPEED_UNITS = {"rad/s": 1.0, "rev/s": 1.0 / (2.0 * math.pi), "rpm": 60.0 / (2.0 * math.pi)}
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


def transport(position) -> np.ndarray:
    """The 6x6 map from a wrench ``[F, T]`` at ``position`` to the wrench at the CM.

    Parameters
    ----------
    position : array_like, shape (3,)
        Point of application (m, body frame, relative to the payload CM).

    Returns
    -------
    ndarray, shape (6, 6)
        ``[[I, 0], [skew(r), I]]``: the force is unchanged, the torque gains ``r x F``.
    """
    T = np.eye(6)
    T[3:, :3] = skew(position)
    return T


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
        T = transport(self.position)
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


__all__ = ["BroadbandSource", "Line", "TonalSource", "WheelSource", "check_psd",
           "describe_source", "equivalent_wrench", "loglog_interp", "transport", "wheel_frame"]
