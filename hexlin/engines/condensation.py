"""The compliant engine's last stages: static condensation of massless coordinates and
the checks that refuse or warn about a model beyond double precision (stiffness and
damping ratios), used by :func:`hexlin.engines.constrained.linearize_compliant`."""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from ..errors import ModelError, shown
from ..results import is_rotation
from .linalg import pole_spread

#: Above this Jacobi-scaled condition number of K a ConditioningWarning is issued
#: (relative round-off of the results is then about cond * 2.2e-16 > 1e-6).
CONDITION_LIMIT = 1e10


class ConditioningWarning(RuntimeWarning):
    """The result may be numerically unreliable (stiffness ratio, approximate condensation)."""


def _own_blocks(link_F: np.ndarray) -> np.ndarray:
    """The blocks ``link_F[i, :, i]`` of the per-link actuator rows (``PlantMaps.link_f``).

    A link's base reaction depends on no other link's actuator: every actuator loads
    only its own link's pieces, and the links meet only at the payload, a coordinate
    (condensed coordinates are a link's own massless joint directions). Off the blocks
    only round-off of the condensation is left (rows in N and N m per N of actuator
    force, so compared with 1).
    """
    nl = len(link_F)
    blocks = np.einsum("iri->ir", link_F).copy()
    off = link_F.copy()
    off[np.arange(nl), :, np.arange(nl)] = 0.0
    if np.abs(off).max(initial=0.0) > 1e-12 * max(np.abs(blocks).max(initial=0.0), 1.0):
        raise RuntimeError("hexlin: a link's base reaction depends on another link's "
                           "actuator; PlantMaps.link_f cannot hold it (report this)")
    return blocks


def _transform(maps: dict, P: np.ndarray) -> dict:
    out = {}
    for key, W in maps.items():
        out[key] = W @ P
    return out


def _condense(M, C, K, B, maps, coordinates, kinds, condense: bool, deform, forces=None,
              direct=None):
    """Drop idle directions and statically condense massless ones (module notes).

    ``deform`` holds the dimensionless deformation rows (per unit coordinate, rotations
    times the length scale) of every spring or dashpot, and of the dashpots alone; the
    idle and damped tests use them so that they do not depend on stiffness magnitudes.

    ``forces`` (generalised forces over the coordinates: ``Kz, Cz, Mz, Bf``) and
    ``direct`` (the base-motion and actuator terms of the outputs) are updated in
    place: the condensed coordinates' static response to the base motion and to the
    actuators is added to the outputs.
    """
    n = len(coordinates)
    Sinv = np.diag(1.0 / kinds)  # z = Sinv z_hat, z_hat in metres
    Mh = Sinv @ M @ Sinv
    scale = max(np.abs(np.diag(Mh)).max(), 1e-300)
    w, V = np.linalg.eigh(Mh)
    massless = V[:, w < 1e-12 * scale]
    if massless.shape[1] == 0:
        return M, C, K, B, maps, list(coordinates), ()
    rows_kc, rows_c = (r @ Sinv for r in deform)
    # idle: massless directions that deform no spring and no dashpot
    if len(rows_kc):
        _, sv, Vt = np.linalg.svd(rows_kc @ massless)
        sv = np.r_[sv, np.zeros(massless.shape[1] - len(sv))]
        U = Vt.T
    else:
        sv, U = np.zeros(massless.shape[1]), np.eye(massless.shape[1])
    idle = massless @ U[:, sv < 1e-9]
    active = massless @ U[:, sv >= 1e-9]
    keep_idle = idle.shape[1]
    damped = len(rows_c) and active.shape[1] and np.abs(rows_c @ active).max() > 1e-9
    if not condense and active.shape[1]:
        warnings.warn("massless coordinates kept (condense=False): M is singular, so "
                      "modes() and state_space() are unavailable; transfer_matrix is exact",
                      ConditioningWarning, stacklevel=3)
        active = np.zeros((n, 0))
        damped = False
    Wm = np.hstack([active, idle])
    # the coordinates that the massless directions replace: [E_keep, Wm] is invertible
    _, _, piv = scipy.linalg.qr(Wm.T, pivoting=True)
    drop = sorted(piv[:Wm.shape[1]])
    keep = [j for j in range(n) if j not in drop]
    Ph = np.zeros((n, n))
    Ph[keep, np.arange(len(keep))] = 1.0
    Ph[:, len(keep):] = Wm
    # z = S^-1 z_hat, z_hat = Ph [S_keep z_keep; eta]
    P = Sinv @ Ph @ scipy.linalg.block_diag(np.diag(kinds[keep]), np.eye(Wm.shape[1]))
    Kt = P.T @ K @ P
    na = len(keep)
    na_act = active.shape[1]
    e = slice(na, na + na_act)  # active massless; idle ones (after) are dropped
    a = slice(0, na)
    if na_act:
        G = -np.linalg.solve(Kt[e, e], Kt[e, a])
        if damped:
            warnings.warn("condensing massless coordinates that carry damping "
                          f"(among {', '.join(coordinates[j] for j in drop)}): the "
                          "Guyan reduction is approximate above the spring/dashpot "
                          "corner; use condense=False for the exact transfer_matrix",
                          ConditioningWarning, stacklevel=3)
    else:
        G = np.zeros((0, na))
    T2 = np.vstack([np.eye(na), G, np.zeros((keep_idle, na))])
    Pt = P @ T2
    Mc, Cc, Kc, Bc = Pt.T @ M @ Pt, Pt.T @ C @ Pt, Pt.T @ K @ Pt, Pt.T @ B
    if na_act or keep_idle:
        Mc = (Mc + Mc.T) / 2
        Kc = (Kc + Kc.T) / 2
        Cc = (Cc + Cc.T) / 2
    new_maps = _transform(maps, Pt)
    if forces is not None and na_act:
        # massless coordinates: K_ee q_e + K_ea q_a + Kz_e z = Bf_e f (static)
        Pe = P[:, e]
        Kee = Pe.T @ K @ Pe
        Ptz = -Pe @ np.linalg.solve(Kee, Pe.T @ forces["Kz"])
        Ptf = Pe @ np.linalg.solve(Kee, Pe.T @ forces["Bf"])
        for k, key in enumerate(("link_Z0", "link_Z1", "link_Z2")):
            W = maps[("link_Wq", "link_Wv", "link_Wa")[k]]
            direct[key] = direct[key] + W @ Ptz
        direct["link_F"] = direct["link_F"] + maps["link_Wq"] @ Ptf
        direct["elong_z"] = direct["elong_z"] + maps["elong"] @ Ptz
        direct["piece_z"] = direct["piece_z"] + maps["piece"] @ Ptz
    if forces is not None:
        for key in forces:
            forces[key] = Pt.T @ forces[key]
    removed = tuple(coordinates[j] for j in drop)
    return Mc, Cc, Kc, Bc, new_maps, [coordinates[j] for j in keep], removed


#: Above this ratio of the fastest to the slowest pole the model is refused: a dashpot
#: that strong is a rigid constraint, and double precision cannot hold both time scales.
DAMPING_SPREAD_LIMIT = 1e20


def _check_damping(model) -> None:
    """Refuse joint damping so large against the stiffnesses that H loses all precision
    (the damping counterpart of :func:`_check_stiffness`)."""
    w = model._working
    if not np.any(w.C) or w.n == 0:
        return
    try:
        poles = np.linalg.eigvals(w.first_order()[0])
    except np.linalg.LinAlgError:
        return  # modes() and H report their own failures
    spread = pole_spread(poles)
    if spread > DAMPING_SPREAD_LIMIT:
        ratio = np.diag(w.C) / np.where(np.diag(w.K) > 0, np.diag(w.K), np.inf)
        name = model.coordinates[int(np.argmax(ratio))]
        raise ModelError(f"joints: the damping of {name!r} is so large against the "
                         f"stiffnesses that the model's poles span {spread:.1e} (beyond double "
                         "precision); a dashpot that strong acts as a rigid constraint: make "
                         "that joint component rigid (None) instead of damping it (the [joint] "
                         "*_damping values)")


def _check_stiffness(K, coordinates, lref) -> float:
    """Raise for an unrestrained coordinate; warn on ill-conditioning; return cond."""
    if K.shape[0] == 0:
        return 1.0
    scale = np.array([lref if is_rotation(c) else 1.0 for c in coordinates])
    Kh = K / np.outer(scale, scale)
    d = np.diag(Kh).copy()
    if not d.max() > 0:
        raise ModelError("joints: nothing is restrained (all stiffness zero)")
    zero = np.where(d <= 1e-24 * d.max())[0]  # a sum of spring terms: no cancellation
    if len(zero):
        raise ModelError(f"joints: the motion {shown(coordinates[zero[0]])} is restrained by no "
                         "stiffness (a mechanism), or by less than 1e-24 of the stiffest "
                         "joint (beyond double precision); make a joint component rigid "
                         "(None) instead of giving it an extreme value")
    J = Kh / np.sqrt(np.outer(d, d))
    w, V = np.linalg.eigh((J + J.T) / 2)
    if w[0] <= 1e-14 * w[-1]:
        j = int(np.abs(V[:, 0]).argmax())
        raise ModelError(f"joints: a motion dominated by {shown(coordinates[j])} is restrained "
                         "by no stiffness (a mechanism), or only by stiffness below double "
                         "precision next to extreme joint values; make a joint component "
                         "rigid (None) rather than extreme, or lock the payload motion")
    cond = float(w[-1] / w[0])
    if cond > CONDITION_LIMIT:
        j = int(np.abs(V[:, 0]).argmax())
        warnings.warn(
            f"joint stiffness ratios make K ill-conditioned (Jacobi-scaled condition "
            f"number {cond:.1e}, softest motion dominated by {shown(coordinates[j])}): results "
            f"may carry relative errors of about {cond * 2.2e-16:.0e}. Use exact rigid "
            "(None) or free (0) components instead of extreme values",
            ConditioningWarning, stacklevel=3)
    return cond
