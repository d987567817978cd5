"""Convergence guards of a modal structure: are enough modes kept for the band?

A modal structure (:func:`hexlin.structure.modal`, a ``kind = "modal"`` file) keeps its
lowest modes only. Those above the band still shape the coupled H inside it (their
static flexibility, and the coupled modes they shift): the example panel's 30 modes
(to 995 Hz) with their residual are off by a factor of 2 and more over 10-1000 Hz against the
matrices they came from. Modes up to :data:`MODE_MARGIN` times the band's top is the
rule of thumb checked here; :func:`hexlin.structure.truncation_error` measures the
error itself when the matrices (or measured FRFs) are at hand.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ModelWarning

#: Keep modes up to this multiple of the band's top frequency.
MODE_MARGIN = 1.5


def retained_modes_hz(structure) -> np.ndarray | None:
    """The natural frequencies (Hz, sorted) a modal structure keeps; None for the other
    kinds (matrices, rigid bodies and FRFs are not truncated by hexlin).

    Parameters
    ----------
    structure : Structure or FRFStructure

    Returns
    -------
    ndarray or None
    """
    if getattr(structure, "kind", None) != "modal":
        return None
    return np.sort(np.sqrt(np.clip(np.diag(structure.K), 0, None)) / (2 * np.pi))


def modes_for_band(frequencies_hz, band_top_hz: float, margin: float = MODE_MARGIN) -> int:
    """How many of the lowest modes to keep so that the highest kept one reaches
    ``margin`` times the band's top (all of them if none does).

    Parameters
    ----------
    frequencies_hz : array_like
        All natural frequencies of the structure (Hz).
    band_top_hz : float
        Highest frequency of the analysis (Hz).
    margin : float
        Multiple of ``band_top_hz`` the kept modes must reach.

    Returns
    -------
    int

    Examples
    --------
    >>> modes_for_band([40.0, 300.0, 995.0, 1464.0, 1503.0, 2000.0], 1000.0)
    5
    """
    f = np.sort(np.asarray(frequencies_hz, dtype=float))
    return int(min(np.searchsorted(f, margin * band_top_hz, side="left") + 1, len(f)))


def modal_truncation(structure, band_hz) -> dict | None:
    """What a modal structure keeps against the band, as ``bode.json`` reports it.

    Parameters
    ----------
    structure : Structure or FRFStructure
    band_hz : (float, float)
        The analysed band (Hz).

    Returns
    -------
    dict or None
        ``modes`` (how many are kept), ``highest_mode_hz``, ``band_hz``,
        ``needed_hz`` (``MODE_MARGIN`` times the band's top), ``residual`` (whether the
        truncated modes' static flexibility is carried) and ``converged`` (the highest
        kept mode reaches ``needed_hz``); None for a structure that is not modal.
    """
    f = retained_modes_hz(structure)
    if f is None:
        return None
    top = float(band_hz[1])
    highest = float(f[-1]) if f.size else 0.0
    return {"modes": int(f.size), "highest_mode_hz": highest,
            "band_hz": [float(band_hz[0]), top], "needed_hz": MODE_MARGIN * top,
            "residual": getattr(structure, "residual", None) is not None,
            "converged": bool(highest >= MODE_MARGIN * top)}


def check_modes(structure, band_hz) -> dict | None:
    """:func:`modal_truncation`, with a one-line :class:`hexlin.errors.ModelWarning` when
    the modes stop below ``MODE_MARGIN`` times the band's top.

    The message names the structure, its highest kept mode and the band, so Python's
    default warning filter shows it once per structure and band (the command lines call
    this once a run).

    Parameters
    ----------
    structure : Structure or FRFStructure
    band_hz : (float, float)

    Returns
    -------
    dict or None
    """
    info = modal_truncation(structure, band_hz)
    if info is not None and not info["converged"]:
        lo, hi = info["band_hz"]
        warnings.warn(
            f"structure: {structure.name!r} keeps {info['modes']} modes, the highest at "
            f"{info['highest_mode_hz']:.4g} Hz, below {MODE_MARGIN:g} x the top of the band "
            f"{lo:.4g}-{hi:.4g} Hz: the coupled response in the band may be far off; keep "
            f"modes up to {info['needed_hz']:.4g} Hz (hexlin.structure.truncation_error "
            "measures the error against the matrices)", ModelWarning, stacklevel=2)
    return info


__all__ = ["MODE_MARGIN", "check_modes", "modal_truncation", "modes_for_band",
           "retained_modes_hz"]
