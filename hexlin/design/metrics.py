"""Design metrics, each a column of the results table.

Definitions (H is the 6x6 transfer matrix from payload force/torque, body frame, to
base force/moment about G, space frame; dB is ``20 log10 |.|``, exact zeros -400 dB):

``f1_hz`` ... ``f6_hz``
    Sorted undamped payload natural frequencies (Hz), the generalised eigenvalues of
    (K, M). Compliant-joint models have more coordinates: their six lowest modes.
    A model with locked motions has fewer; the missing ones are NaN.
``isotropy``
    Dynamic isotropy, highest over lowest payload natural frequency (1 is isotropic).
``plateau_H11_db`` ... ``plateau_H66_db``
    The high-frequency limit of every entry, ``lim f->inf H = Wa M^-1 B`` (the
    plateau; exact, no frequency grid), in dB; row-major over all 36 entries.
``force_plateau_db``, ``moment_plateau_db``
    The worst (largest) plateau entry of the force rows 1-3 and of the moment rows 4-6.
``strut_mass_kg``
    Total strut mass, sum of ``m_t + m_b`` over the links (kg).
``H11_at_db`` ... ``H66_at_db`` (group ``H_at_db``)
    ``|H_ii|`` of each diagonal entry at the evaluation frequency (default 1 kHz), dB.
``cross_peak_db`` (band)
    Worst off-diagonal (cross-coupling) entry: max over the band and i != j of
    ``|H_ij|``.
``resonance_peak_db`` (band)
    Largest diagonal resonance peak: max over the band and i of ``|H_ii|``.

The band defaults to 200 log-spaced frequencies from 0.1 Hz to 1 kHz. A user metric is
any function ``metric(batch) -> array of N values`` of a :class:`Batch`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping

import numpy as np

from ..errors import ModelError, shown
from ..conventions import MAX_FREQUENCY_HZ, magnitude_db
from ..engines.linalg import first_order
from ..engines.modal import ModalForm


ENTRIES = tuple(f"{i}{j}" for i in range(1, 7) for j in range(1, 7))
DIAGONAL = tuple(f"{i}{i}" for i in range(1, 7))

#: Columns every evaluation has (after the parameter columns, ``valid`` and ``reason``).
DEFAULT_METRICS = (tuple(f"f{i}_hz" for i in range(1, 7)) + ("isotropy",)
                   + tuple(f"plateau_H{e}_db" for e in ENTRIES)
                   + ("force_plateau_db", "moment_plateau_db", "strut_mass_kg"))

#: Metrics computed when asked for (by group name or by one of their columns).
OPTIONAL_GROUPS = {
    "H_at_db": tuple(f"H{e}_at_db" for e in DIAGONAL),
    "cross_peak_db": ("cross_peak_db",),
    "resonance_peak_db": ("resonance_peak_db",),
}

#: Every built-in metric column.
METRICS = DEFAULT_METRICS + tuple(c for cols in OPTIONAL_GROUPS.values() for c in cols)
#: The metric names in a form short enough for a one-line error message.
VALID_METRICS = ("f1_hz ... f6_hz, isotropy, plateau_H<ij>_db (i, j = 1 ... 6), "
                 "force_plateau_db, moment_plateau_db, strut_mass_kg, H_at_db "
                 "(H11_at_db ... H66_at_db), cross_peak_db, resonance_peak_db")

DEFAULT_BAND_HZ = tuple(np.logspace(-1, 3, 200))
#: Band frequencies a design is evaluated at in one step of the band metrics (one
#: matrix product per design and step; its H and magnitudes are the band's temporaries,
#: see :data:`hexlin.design.core.BAND_DESIGN_BYTES`).
BAND_SLAB = 50
#: The 36 entries of H (row-major) with the diagonal first: the two band maxima are then
#: taken over contiguous columns.
_DIAGONAL_FIRST = np.array([7 * i for i in range(6)]
                           + [k for k in range(36) if k % 7])
#: Most frequencies of the band metrics: each costs every design of a chunk a 6 x 6
#: transfer matrix (the default band has 200).
MAX_BAND_POINTS = 10_000


@dataclasses.dataclass(frozen=True)
class MetricOptions:
    """Which metrics to compute and their settings (picklable, sent to workers).

    Attributes
    ----------
    groups : tuple of str
        Optional groups of :data:`OPTIONAL_GROUPS` to compute.
    user : tuple of (str, callable)
        User metrics ``metric(batch) -> N values``.
    evaluation_hz : float
        Frequency of the ``H_at_db`` group (Hz).
    band_hz : tuple of float
        Frequencies of the band metrics (Hz).
    joint_moments : bool
        Physical base moment (with the base joints' couples), as ``linearize``.
    budget : hexlin.design.budget_metrics.BudgetOptions or None
        The budget the designs are judged by (margin columns), or None.
    """

    groups: tuple = ()
    user: tuple = ()
    evaluation_hz: float = 1000.0
    band_hz: tuple = DEFAULT_BAND_HZ
    joint_moments: bool = True
    budget: object = None

    @property
    def columns(self) -> tuple:
        """Metric columns in table order (the budget's last)."""
        extra = tuple(c for g in OPTIONAL_GROUPS if g in self.groups for c in OPTIONAL_GROUPS[g])
        return (DEFAULT_METRICS + extra + tuple(name for name, _ in self.user)
                + self.budget_columns)

    @property
    def budget_columns(self) -> tuple:
        """The budget's columns (margins, band RMS, verdict), () without a budget."""
        return () if self.budget is None else self.budget.all_columns


def metric_options(metrics=None, evaluation_hz: float = 1000.0, band_hz=None,
                   joint_moments: bool = True, budget=None) -> MetricOptions:
    """Validate a metrics request into :class:`MetricOptions`.

    Parameters
    ----------
    metrics : None, str, callable, mapping or sequence
        Built-in names (a column such as ``"H33_at_db"`` or a group name of
        :data:`OPTIONAL_GROUPS`), ``(name, function)`` pairs, functions (named by
        ``__name__``) or a mapping name -> function. Default metrics are always there.
    evaluation_hz : float
        Frequency of ``H_at_db`` (Hz).
    band_hz : array_like, optional
        Band of the band metrics (Hz); default 200 log-spaced points, 0.1 Hz - 1 kHz.
    joint_moments : bool
        Physical base moment.
    budget : hexlin.design.budget_metrics.BudgetOptions, optional
        Judge every design by this budget (:mod:`hexlin.design.budget_metrics`).

    Returns
    -------
    MetricOptions
    """
    if metrics is None:
        items = []
    elif isinstance(metrics, (str, Callable)) and not isinstance(metrics, Mapping):
        items = [metrics]
    elif isinstance(metrics, Mapping):
        items = list(metrics.items())
    else:
        items = list(metrics)
    groups, user = [], []
    for item in items:
        if isinstance(item, str):
            for group, cols in OPTIONAL_GROUPS.items():
                if item == group or item in cols:
                    if group not in groups:
                        groups.append(group)
                    break
            else:
                if item not in DEFAULT_METRICS:
                    raise ModelError(f"metrics: unknown metric {shown(item)}; valid: "
                                     + VALID_METRICS)
        elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str) \
                and callable(item[1]):
            user.append(item)
        elif callable(item):
            user.append((getattr(item, "__name__", "metric"), item))
        else:
            raise ModelError(f"metrics: must be metric names or functions, got {item!r}")
    for name, _ in user:
        if name in METRICS or name in ("valid", "reason"):
            raise ModelError(f"metrics.{name}: a user metric cannot reuse a built-in name")
    try:
        f_eval = float(evaluation_hz)
    except (TypeError, ValueError):
        raise ModelError(f"evaluation_hz: must be a frequency > 0 Hz, got {evaluation_hz!r}") \
            from None
    if not (np.isfinite(f_eval) and 0 < f_eval <= MAX_FREQUENCY_HZ):
        raise ModelError(f"evaluation_hz: must be a frequency > 0 Hz and at most "
                         f"{MAX_FREQUENCY_HZ:g} Hz, got {evaluation_hz!r}")
    band = DEFAULT_BAND_HZ if band_hz is None else tuple(np.atleast_1d(
        np.asarray(band_hz, dtype=float)).tolist())
    if len(band) > MAX_BAND_POINTS:
        raise ModelError(f"band_hz: {len(band)} frequencies, more than the {MAX_BAND_POINTS} "
                         "accepted")
    if (not band or not all(np.isfinite(band)) or min(band) <= 0
            or max(band) > MAX_FREQUENCY_HZ):
        raise ModelError(f"band_hz: must be frequencies > 0 Hz and at most "
                         f"{MAX_FREQUENCY_HZ:g} Hz, got {shown(band_hz)}")
    return MetricOptions(groups=tuple(groups), user=tuple(user), evaluation_hz=f_eval,
                         band_hz=band, joint_moments=bool(joint_moments), budget=budget)


class Batch:
    """The linear models of a chunk of designs: what user metrics receive.

    N is the number of designs in the chunk and n the number of coordinates (the same
    for every design of a chunk). Every parameter is kept as the attribute of the same
    name; units are SI, translations in m and rotations in rad, as in
    :class:`hexlin.engines.model.LinearModel`, whose per-design matrices these arrays
    stack along their first axis.

    Parameters
    ----------
    parameters : dict
        Parameter name (``"hexapod.gamma"``, ``"strut.k"``, ...) -> ndarray, shape (N,),
        the values of these designs.
    valid : ndarray of bool, shape (N,)
        Rows with a valid model. The arrays of the other rows are placeholders (M and K
        set to the identity) and every metric of those rows is replaced by NaN.
    coordinates : tuple of str
        Names of the n coordinates, the order of ``q``: the free payload motions (ideal
        joints) or all coordinates, joint deformations included (compliant joints).
    M, C, K : ndarray, shape (N, n, n)
        Mass, damping and stiffness matrices of each design (kg and kg m^2, N s/m and
        N m s/rad, N/m and N m/rad, by coordinate).
    B : ndarray, shape (N, n, 6)
        Input map: generalised forces from the body-frame payload force (N) and
        torque (N m).
    Wq, Wv, Wa : ndarray, shape (N, 6, n)
        Base force (N) and moment about G (N m), space frame, from ``q``, ``q'`` and
        ``q''``.
    frequencies_hz : ndarray, shape (N, 6)
        Sorted undamped payload natural frequencies (Hz): the six lowest, NaN where a
        model has fewer (locked motions) or the row is invalid.
    high_frequency_limit : ndarray, shape (N, 6, 6)
        The exact limit of H as f -> inf, ``Wa M^-1 B`` (base output per unit input,
        the units of H), the source of the plateau metrics.
    strut_mass_kg : ndarray, shape (N,)
        Total strut mass, sum of ``m_t + m_b`` over the links (kg).
    models : list of LinearModel, optional
        The per-design models of the exact path (compliant joints or a design that the
        vectorised path flagged: one design, one model through ``linearize``); None on
        the vectorised path. When given, :meth:`transfer_matrix` and
        :meth:`response_at` evaluate these models.
    """

    def __init__(self, parameters, valid, coordinates, M, C, K, B, Wq, Wv, Wa,
                 frequencies_hz, high_frequency_limit, strut_mass_kg, models=None):
        self.parameters = parameters
        self.valid = valid
        self.coordinates = coordinates
        self.M, self.C, self.K, self.B = M, C, K, B
        self.Wq, self.Wv, self.Wa = Wq, Wv, Wa
        self.frequencies_hz = frequencies_hz
        self.high_frequency_limit = high_frequency_limit
        self.strut_mass_kg = strut_mass_kg
        self.models = models

    def __len__(self):
        return len(self.valid)

    def transfer_matrix(self, frequency_hz) -> np.ndarray:
        """H of every design on a frequency grid.

        Vectorised over designs: the modal (partial-fraction) form of the first-order
        system, ``H(s) = sum_k R_k / (s - lambda_k) + D``, with a batched solve of
        ``(s^2 M + s C + K) X = B`` for designs whose eigenvector matrix is
        ill-conditioned (as :meth:`hexlin.engines.model.LinearModel.transfer_matrix`).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        ndarray, shape (N, n_f, 6, 6), complex
        """
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if self.models is not None:
            return np.array([m.transfer_matrix(f).H for m in self.models])
        form = self._modal
        ok = form.accepted
        s = 2j * np.pi * f
        out = np.full((len(self), len(f), 6, 6), np.nan, complex)  # NaN on invalid rows
        if ok.any():
            out[ok] = form.transfer(s)
        for k in np.flatnonzero(~ok & self.valid):
            for j, sj in enumerate(s):
                out[k, j] = self._solve_at(sj, slice(k, k + 1))[0]
        return out

    @functools.cached_property
    def _modal(self):
        """The designs' :class:`~hexlin.engines.modal.ModalForm` (poles (N, 2n), residues
        (N, 2n, 36), feedthrough D, ``accepted``: the well-conditioned rows); only valid
        rows whose A is finite are decomposed."""
        A, B1, C1, D = first_order(self.M, self.C, self.K, self.B, self.Wq, self.Wv, self.Wa)
        return ModalForm.of(A, B1, C1, D, estimate="1-norm", rows=self.valid)

    def band_peaks(self, frequency_hz):
        """Largest ``|H_ij|`` over a band: off the diagonal and on it, per design.

        The modal form of :meth:`transfer_matrix` with the feedthrough D as one more
        term of its product (one product per design and :data:`BAND_SLAB` frequencies),
        the magnitudes reduced over the band as they are made; a design whose modal form
        is ill-conditioned takes the batched solve, as in :meth:`transfer_matrix`.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        cross, diagonal : ndarray, shape (N,)
            Largest off-diagonal and diagonal magnitude (the units of H); NaN on invalid
            rows.
        """
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        N = len(self)
        peaks = np.full((N, 36), np.nan)
        if self.models is not None:
            for start in range(0, len(f), BAND_SLAB):
                mag = np.abs(self.transfer_matrix(f[start:start + BAND_SLAB])).max(axis=1)
                peaks = np.maximum(peaks, mag.reshape(N, 36)) if start else mag.reshape(N, 36)
            return _split_peaks(peaks[:, _DIAGONAL_FIRST])
        form = self._modal
        poles, residues, D, ok = form.poles, form.residues, form.direct, form.accepted
        rows = np.flatnonzero(ok)
        if rows.size:
            n_poles = poles.shape[1]
            coefs = np.empty((rows.size, n_poles + 1, 36), complex)
            coefs[:, :n_poles] = residues[rows][:, :, _DIAGONAL_FIRST]
            coefs[:, n_poles] = D[rows].reshape(rows.size, 36)[:, _DIAGONAL_FIRST]
            p = poles[rows][:, None, :]
            best = np.zeros((rows.size, 36))
            for start in range(0, len(f), BAND_SLAB):
                s = 2j * np.pi * f[start:start + BAND_SLAB]
                basis = np.empty((rows.size, len(s), n_poles + 1), complex)
                fractions = basis[:, :, :n_poles]
                np.subtract(s[None, :, None], p, out=fractions)
                np.divide(1.0, fractions, out=fractions)
                basis[:, :, n_poles] = 1.0
                np.maximum(best, np.abs(basis @ coefs).max(axis=1), out=best)
            peaks[rows] = best
        for k in np.flatnonzero(~ok & self.valid):
            mag = np.abs([self._solve_at(sj, slice(k, k + 1))[0] for sj in 2j * np.pi * f])
            peaks[k] = mag.max(axis=0).reshape(36)[_DIAGONAL_FIRST]
        return _split_peaks(peaks)

    def _solve_at(self, s, rows=slice(None)):
        Z = (s * s) * self.M[rows] + s * self.C[rows] + self.K[rows]
        X = np.linalg.solve(Z, self.B[rows].astype(complex))
        return (self.Wq[rows] + s * self.Wv[rows] + (s * s) * self.Wa[rows]) @ X

    def response_at(self, frequency_hz: float) -> np.ndarray:
        """H of every design at one frequency, shape (N, 6, 6) (a batched solve).

        Parameters
        ----------
        frequency_hz : float
            Frequency (Hz), > 0.

        Returns
        -------
        ndarray, complex
        """
        if self.models is not None:
            return np.array([m.transfer_matrix([frequency_hz]).H[0] for m in self.models])
        return self._solve_at(2j * np.pi * float(frequency_hz))


def _split_peaks(peaks):
    """``(cross, diagonal)`` maxima of per-entry peaks in :data:`_DIAGONAL_FIRST` order."""
    return peaks[:, 6:].max(axis=1), peaks[:, :6].max(axis=1)


def compute(batch: Batch, options: MetricOptions) -> dict:
    """All metric columns of a batch (NaN on invalid rows).

    Parameters
    ----------
    batch : Batch
    options : MetricOptions

    Returns
    -------
    dict
        Column name -> ndarray (N,).
    """
    N = len(batch)
    valid = batch.valid
    cols = {}
    f = batch.frequencies_hz
    for i in range(6):
        cols[f"f{i + 1}_hz"] = f[:, i]
    with np.errstate(invalid="ignore", divide="ignore"):
        cols["isotropy"] = np.nanmax(np.where(valid[:, None], f, 1.0), axis=1) / np.nanmin(
            np.where(valid[:, None], f, 1.0), axis=1)
    db = magnitude_db(batch.high_frequency_limit)
    for k, e in enumerate(ENTRIES):
        cols[f"plateau_H{e}_db"] = db[:, k // 6, k % 6]
    cols["force_plateau_db"] = db[:, :3].max(axis=(1, 2))
    cols["moment_plateau_db"] = db[:, 3:].max(axis=(1, 2))
    cols["strut_mass_kg"] = np.asarray(batch.strut_mass_kg, dtype=float)
    if "H_at_db" in options.groups:
        H = batch.response_at(options.evaluation_hz)
        for i, e in enumerate(DIAGONAL):
            cols[f"H{e}_at_db"] = magnitude_db(H[:, i, i])
    if "cross_peak_db" in options.groups or "resonance_peak_db" in options.groups:
        cross, diag = batch.band_peaks(options.band_hz)
        if "cross_peak_db" in options.groups:
            cols["cross_peak_db"] = magnitude_db(cross)
        if "resonance_peak_db" in options.groups:
            cols["resonance_peak_db"] = magnitude_db(diag)
    for name, fn in options.user:
        value = np.asarray(fn(batch), dtype=float)
        if value.shape != (N,):
            raise ModelError(f"metrics.{name}: must return one value per design ({N}), got "
                             f"shape {value.shape}")
        cols[name] = value
    for name in cols:
        cols[name] = np.where(valid, cols[name], np.nan)
    return cols


__all__ = ["DEFAULT_METRICS", "METRICS", "OPTIONAL_GROUPS", "Batch", "MetricOptions",
           "compute", "metric_options"]
