"""Modes from FRFs, the model's modes on the same entries, and their pairing by MAC.

Identification (a poly-reference least-squares fit in the frequency domain): a right
matrix-fraction model ``H(s) = N(s) D(s)^-1``, ``D`` a monic matrix polynomial over the
inputs of order ``p``, ``N`` of order ``p + 2`` (so that improper plants such as base
motion to base force fit too), is linear in its coefficients once multiplied out,
``N(s) - H(s) (D(s) - I s^p) = H(s) s^p``; the poles are the eigenvalues of the block
companion matrix of ``D``. A model of the default plant with n coordinates and n inputs
is exactly of order 2 (``D = B^-1 Z(s) M^-1 B``), so noiseless FRFs give its poles to
round-off. Orders 1 ... ``max_order`` are fitted and a pole is kept when it is stable
(found at the previous order within 0.1 % in frequency and 5 % in damping ratio).

Residues (least-squares frequency domain, poles fixed): ``H(s) = sum_k R_k / (s - l_k) +
conj(R_k) / (s - conj(l_k)) + E0 + E1 s + E2 s^2``. Coincident poles (a symmetric
hexapod's repeated modes) form one mode of multiplicity 2 whose residue matrix has rank
2; the MAC of two modes is computed on their residue matrices (flattened over outputs
and inputs), which does not depend on the basis chosen within a repeated mode.

sdypy-EMA (LSCF with poly-reference LSFD) was not used: its model takes one reference
at a time as ``[n_locations, n_f]`` and picks poles from an interactive or
frequency-seeded stabilisation chart, while hexlin's tests are ``[n_out, n_in, n_f]``
with repeated modes that need all inputs at once; the fit here is some sixty lines of
numpy and exact on the model's own FRFs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..results import FrequencyResponse
from ..engines.model import LinearModel
from ..engines.linalg import first_order
from ..errors import ModelError, shown

#: Poles closer than this (relative) form one mode of higher multiplicity.
CLUSTER_TOL = 1e-5
#: Stability of a pole between consecutive orders: frequency and damping tolerances.
STABLE_FREQUENCY, STABLE_DAMPING = 1e-3, 0.05


@dataclasses.dataclass(frozen=True)
class ModalSet:
    """Modes seen in a set of FRFs.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (m,)
        ``|pole| / 2 pi`` of each mode (Hz).
    damping : ndarray, shape (m,)
        Damping ratios ``-Re(pole) / |pole|``.
    multiplicity : ndarray of int, shape (m,)
        Number of coincident poles.
    residues : ndarray, shape (m, n_out, n_in), complex
        Residue matrix of each mode on the set's entries (units of H times rad/s).
    label : str
    """

    frequencies_hz: np.ndarray
    damping: np.ndarray
    multiplicity: np.ndarray
    residues: np.ndarray
    label: str = ""


def _cluster(poles):
    """Sorted poles -> (centres, multiplicities)."""
    poles = np.sort_complex(poles[np.argsort(np.abs(poles))])
    poles = poles[np.argsort(np.abs(poles))]
    centres, counts = [], []
    for p in poles:
        if centres and abs(p - centres[-1]) <= CLUSTER_TOL * abs(p):
            centres[-1] = (centres[-1] * counts[-1] + p) / (counts[-1] + 1)
            counts[-1] += 1
        else:
            centres.append(p)
            counts.append(1)
    return np.array(centres, complex), np.array(counts, int)


def _in_band(poles, f):
    hz = np.abs(poles) / (2 * np.pi)
    return poles[(poles.imag > 0) & (poles.real < 0) & (hz >= f.min()) & (hz <= f.max())
                 & (-poles.real / np.abs(poles) < 0.5)]


def _mfd_poles(f, H, order, ws):
    """Poles (rad/s) of the order-``order`` right matrix-fraction fit."""
    n_f, no, ni = H.shape
    x = 2j * np.pi * f / ws
    q = order + 2
    A = np.zeros((n_f, no, no * (q + 1) + ni * order), complex)
    eye = np.eye(no)
    for r in range(q + 1):
        A[:, :, r * no:(r + 1) * no] = x[:, None, None] ** r * eye
    for r in range(order):
        c = no * (q + 1) + r * ni
        A[:, :, c:c + ni] = -(x[:, None, None] ** r) * H
    rhs = x[:, None, None] ** order * H
    A, rhs = A.reshape(n_f * no, -1), rhs.reshape(n_f * no, ni)
    theta = np.linalg.lstsq(np.vstack([A.real, A.imag]), np.vstack([rhs.real, rhs.imag]),
                            rcond=1e-12)[0]
    D = theta[no * (q + 1):].reshape(order, ni, ni)
    companion = np.zeros((ni * order, ni * order))
    companion[:-ni, ni:] = np.eye(ni * (order - 1))
    for r in range(order):
        companion[-ni:, r * ni:(r + 1) * ni] = -D[r].T
    return np.linalg.eigvals(companion) * ws


def residues(fr: FrequencyResponse, poles) -> np.ndarray:
    """Residue matrices of ``fr`` at given poles (least squares, poles fixed).

    Parameters
    ----------
    fr : FrequencyResponse
    poles : array_like, complex
        One pole (rad/s, upper half plane) per mode.

    Returns
    -------
    ndarray, shape (m, n_out, n_in), complex
    """
    f = np.asarray(fr.frequency_hz)
    ws = 2 * np.pi * f.max()
    x = 2j * np.pi * f / ws
    lam = np.asarray(poles, complex) / ws
    cols = []
    for p in lam:
        a, b = 1 / (x - p), 1 / (x - np.conj(p))
        cols += [a + b, 1j * (a - b)]
    cols += [x ** r for r in range(3)]
    G = np.array(cols).T
    n_f, no, ni = fr.H.shape
    Y = fr.H.reshape(n_f, no * ni)
    theta = np.linalg.lstsq(np.vstack([G.real, G.imag]), np.vstack([Y.real, Y.imag]),
                            rcond=1e-12)[0]
    R = theta[0:2 * len(lam):2] + 1j * theta[1:2 * len(lam):2]
    return (R * ws).reshape(len(lam), no, ni)


def identify_modes(measured: FrequencyResponse, max_order: int | None = None) -> ModalSet:
    """Modes identified from FRFs (poly-reference matrix-fraction fit with stabilisation).

    Parameters
    ----------
    measured : FrequencyResponse
        FRFs ``[n_f, n_out, n_in]``; the modes sought lie inside its frequency range.
    max_order : int, optional
        Highest order of the denominator (over the inputs); default enough for 12 modes
        and two more orders to judge stability.

    Returns
    -------
    ModalSet
    """
    f = np.asarray(measured.frequency_hz, float)
    H = np.asarray(measured.H, complex)
    n_f, no, ni = H.shape
    if max_order is None:
        max_order = 2 * int(np.ceil(6 / ni)) + 2
    if isinstance(max_order, bool) or not isinstance(max_order, (int, np.integer)) \
            or max_order < 2:
        raise ModelError(f"max_order: must be an integer >= 2, got {shown(max_order)}")
    ws = 2 * np.pi * f.max()
    weight = 1 / np.maximum(np.abs(H).max(axis=(0, 2)), 1e-300)
    Hw = H * weight[None, :, None]
    previous, stable = None, np.array([], complex)
    for order in range(1, int(max_order) + 1):
        if n_f * no * 2 <= no * (order + 3) + ni * order:
            break
        poles = _in_band(_mfd_poles(f, Hw, order, ws), f)
        if previous is not None and len(previous):
            hz, z = np.abs(poles), -poles.real / np.abs(poles)
            hz0, z0 = np.abs(previous), -previous.real / np.abs(previous)
            ok = [np.any((np.abs(hz0 - a) <= STABLE_FREQUENCY * a)
                         & (np.abs(z0 - b) <= STABLE_DAMPING * max(b, 1e-3))) for a, b in
                  zip(hz, z)]
            if any(ok):
                stable = poles[np.array(ok, bool)]
        previous = poles
    centres, counts = _cluster(stable)
    R = residues(measured, centres) if len(centres) else np.zeros((0, no, ni), complex)
    return ModalSet(np.abs(centres) / (2 * np.pi), -centres.real / np.abs(centres)
                    if len(centres) else np.zeros(0), counts, R, measured.label)


def model_modes(model: LinearModel, measured: FrequencyResponse) -> ModalSet:
    """The model's modes in the band of a measured set, on its entries.

    Poles from the model's first-order form (exact); residues from the model's FRFs on
    the set's grid and entries (:func:`residues`), so that they compare with the
    identified ones.

    Parameters
    ----------
    model : LinearModel
    measured : FrequencyResponse

    Returns
    -------
    ModalSet
    """
    A = first_order(model.M, model.C, model.K, model.B, model.Wq, model.Wv, model.Wa)[0]
    centres, counts = _cluster(_in_band(np.linalg.eigvals(A), measured.frequency_hz))
    fr = model.transfer_matrix(measured.frequency_hz, inputs=list(measured.inputs),
                               outputs=list(measured.outputs))
    return ModalSet(np.abs(centres) / (2 * np.pi), -centres.real / np.abs(centres),
                    counts, residues(fr, centres), model.manipulator.name)


def mac_matrix(a: ModalSet, b: ModalSet) -> np.ndarray:
    """Modal assurance criterion of every pair, on the residue matrices.

    ``MAC_ij = |<r_i, r_j>|^2 / (|r_i|^2 |r_j|^2)``; for a repeated mode, the rank-2
    residue matrix is the mode (independent of the basis chosen within it).

    Parameters
    ----------
    a, b : ModalSet

    Returns
    -------
    ndarray, shape (len(a), len(b))
    """
    A = a.residues.reshape(len(a.frequencies_hz), -1)
    B = b.residues.reshape(len(b.frequencies_hz), -1)
    num = np.abs(np.conj(A) @ B.T) ** 2
    den = np.outer(np.sum(np.abs(A) ** 2, 1), np.sum(np.abs(B) ** 2, 1))
    return num / np.where(den > 0, den, 1.0)


def pair_modes(model: ModalSet, measured: ModalSet) -> list:
    """Model modes paired with measured ones by MAC (an optimal one-to-one assignment).

    Parameters
    ----------
    model, measured : ModalSet

    Returns
    -------
    list of dict
        ``{"model_hz", "measured_hz", "mac", "frequency_error", "multiplicity"}`` per
        pair, by model frequency; ``frequency_error`` is ``measured / model - 1``.
    """
    from scipy.optimize import linear_sum_assignment

    mac = mac_matrix(model, measured)
    if mac.size == 0:
        return []
    rows, cols = linear_sum_assignment(-mac)
    pairs = []
    for i, j in sorted(zip(rows, cols)):
        fm, ft = float(model.frequencies_hz[i]), float(measured.frequencies_hz[j])
        pairs.append({"model_hz": fm, "measured_hz": ft, "mac": float(mac[i, j]),
                      "frequency_error": ft / fm - 1, "multiplicity":
                      int(model.multiplicity[i])})
    return pairs


__all__ = ["ModalSet", "identify_modes", "mac_matrix", "model_modes", "pair_modes",
           "residues"]
