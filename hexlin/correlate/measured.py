"""Measured FRFs in: files read as :class:`~hexlin.results.response.FrequencyResponse`, checked
against the model's signals and the band, and the entries an update may use.

A measured set is the computed result type, so it plots, indexes by signal names and
subtracts (test - model) like one. ``.npz`` keys: ``frequency_hz`` (Hz), ``H`` (complex,
``[n_out, n_in, n_f]``), ``inputs``, ``outputs`` (hexlin's signal names, any of the
plants' groups), optional ``coherence`` (``[n_out, n_in, n_f]``, 0-1) and ``label``. UFF
58 (through pyuff, as :meth:`FrequencyResponse.load` reads it): one FRF record (function
type 4) per entry, its ``id1`` naming the entry as ``"<output> / <input>"``
(``"base_Fz / payload_Fz"``), every output per every input once, one frequency axis.
"""

from __future__ import annotations

import numpy as np

from ..conventions import check_frequencies, resolve_signals, transfer_unit
from ..results import FrequencyResponse
from ..errors import ModelError, shown

#: Points of an entry below this fraction of its own peak are left out (anti-resonances
#: at the noise floor), and so are whole entries whose peak is below this fraction of
#: the largest peak of the entries in the same units (zeros of a symmetric design).
DEFAULT_NOISE_FLOOR = 1e-3
#: Points whose coherence is below this are left out.
DEFAULT_MIN_COHERENCE = 0.8


def check_measured(measured: FrequencyResponse, n_links: int, band_hz=None,
                   where: str = "measured") -> FrequencyResponse:
    """Refuse a measured set the model cannot be compared with (one line naming it).

    Parameters
    ----------
    measured : FrequencyResponse
    n_links : int
        Links of the model (per-link signal names are checked against it).
    band_hz : (float, float), optional
        The band of the comparison (Hz): the set must have points in it.
    where : str
        Prefix of the messages (the file).

    Returns
    -------
    FrequencyResponse
        The set cut to the band.
    """
    if not isinstance(measured, FrequencyResponse):
        raise ModelError(f"{where}: must be a FrequencyResponse or a file, got "
                         f"{type(measured).__name__}")
    for kind, names in (("input", measured.inputs), ("output", measured.outputs)):
        for name in names:
            try:
                resolve_signals([name], n_links, kind)
            except ModelError:
                raise ModelError(f"{where}: {shown(name)} is not an {kind} signal of the "
                                 f"model (hexlin's signal names, e.g. payload_Fz, base_Fz, "
                                 f"base_z, payload_z)") from None
    f = check_frequencies(measured.frequency_hz, f"{where}: frequency_hz")
    H = np.asarray(measured.H)
    if H.shape != (len(f), len(measured.outputs), len(measured.inputs)):
        raise ModelError(f"{where}: H has shape {H.shape}, expected (n_f, n_out, n_in) = "
                         f"{(len(f), len(measured.outputs), len(measured.inputs))}")
    if not np.all(np.isfinite(H)):
        k, i, j = np.argwhere(~np.isfinite(H))[0]
        raise ModelError(f"{where}: H {measured.outputs[i]} / {measured.inputs[j]} is "
                         f"{H[k, i, j]} at {measured.frequency_hz[k]:g} Hz (must be finite)")
    coherence = measured.coherence
    if coherence is not None and not np.all(np.isfinite(coherence)):
        raise ModelError(f"{where}: coherence has non-finite values (must lie in [0, 1])")
    if band_hz is None:
        return measured
    lo, hi = band_hz
    keep = (f >= lo * (1 - 1e-12)) & (f <= hi * (1 + 1e-12))
    if not keep.any():
        raise ModelError(f"{where}: no frequency in the band {lo:g}-{hi:g} Hz (the file has "
                         f"{f.min():g}-{f.max():g} Hz)")
    return FrequencyResponse(f[keep], H[keep], label=measured.label, inputs=measured.inputs,
                             outputs=measured.outputs,
                             coherence=None if coherence is None else coherence[keep])


def load_measured(paths, n_links: int, band_hz=None) -> list:
    """Read and check several measured sets (``.npz`` or UFF 58 files).

    Parameters
    ----------
    paths : path-like, FrequencyResponse, or a sequence of them
    n_links : int
        Links of the model.
    band_hz : (float, float), optional
        Keep the points in this band (Hz).

    Returns
    -------
    list of FrequencyResponse
    """
    if isinstance(paths, (str, FrequencyResponse)) or hasattr(paths, "__fspath__"):
        paths = [paths]
    out = []
    for k, item in enumerate(paths):
        if isinstance(item, FrequencyResponse):
            out.append(check_measured(item, n_links, band_hz, f"measured[{k}]"))
        else:
            fr = FrequencyResponse.load(item)
            out.append(check_measured(fr, n_links, band_hz, f"measured: {item}"))
    if not out:
        raise ModelError("measured: no measured set given")
    return out


def entry_floor(measured: FrequencyResponse, noise_floor: float = DEFAULT_NOISE_FLOOR
                ) -> np.ndarray:
    """The noise floor of each entry: ``noise_floor`` times the largest peak among the
    measured entries of the same units (:func:`hexlin.conventions.transfer_unit`).

    Parameters
    ----------
    measured : FrequencyResponse
    noise_floor : float
        Relative floor, in (0, 1).

    Returns
    -------
    ndarray, shape (n_out, n_in)
        Absolute levels, in each entry's units.
    """
    peak = np.abs(measured.H).max(axis=0)
    units = np.array([[transfer_unit(o, i) for i in measured.inputs]
                      for o in measured.outputs])
    largest = np.zeros_like(peak)
    for unit in set(units.ravel()):
        same = units == unit
        largest[same] = peak[same].max()
    return noise_floor * largest


def used_points(measured: FrequencyResponse, noise_floor: float = DEFAULT_NOISE_FLOOR,
                min_coherence: float = DEFAULT_MIN_COHERENCE) -> np.ndarray:
    """Which points of a measured set an update uses (shape of ``H``, bool).

    A point is used if its coherence (when the set has one) is at least
    ``min_coherence``, its magnitude at least ``noise_floor`` times the peak of its entry,
    and that peak at least ``noise_floor`` times the largest peak among the entries of
    the same units (:func:`hexlin.conventions.transfer_unit`).

    Parameters
    ----------
    measured : FrequencyResponse
    noise_floor : float
        Relative floor, in (0, 1).
    min_coherence : float
        In [0, 1].

    Returns
    -------
    ndarray of bool, shape (n_f, n_out, n_in)
    """
    if not 0 < noise_floor < 1:
        raise ModelError(f"noise_floor: must lie in (0, 1), got {shown(noise_floor)}")
    if not 0 <= min_coherence <= 1:
        raise ModelError(f"min_coherence: must lie in [0, 1], got {shown(min_coherence)}")
    mag = np.abs(measured.H)
    peak = mag.max(axis=0)
    floor = entry_floor(measured, noise_floor)
    use = (mag >= noise_floor * peak) & (peak >= floor)[None] & (mag > 0)
    if measured.coherence is not None:
        use &= measured.coherence >= min_coherence
    return use


__all__ = ["DEFAULT_MIN_COHERENCE", "DEFAULT_NOISE_FLOOR", "check_measured", "entry_floor",
           "load_measured", "used_points"]
