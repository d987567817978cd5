"""Per-joint base ports: the isolator as a multi-port between the payload and each base joint.

Each base joint ``i`` has its own motion ``v_i = [u_i, theta_i]`` (translation of its
base-fixed point and small rotation of the base there, space frame) and load
``L_i = [f_i, c_i]`` (force and reaction couple of link ``i`` on the base, space
frame). With all joints on one rigid base, ``v_i = J_i z`` with
``J_i = [[I, -[(b_i - G) x]], [0, I]]``, and the base wrench about G is
``sum_i [f_i, c_i + (b_i - G) x f_i]``: the rigid base-motion plant is the special case.

Rotations a joint does not resist (a spherical joint) have zero columns.
"""

from __future__ import annotations

import numpy as np

from ..conventions import MOTIONS, check_frequencies
from ..errors import ModelError
from ..kinematics import transport


def joint_maps(model):
    """The per-joint maps of a linear model, or a ModelError if its engine has none.

    Parameters
    ----------
    model : hexlin.LinearModel

    Returns
    -------
    dict
        ``Mv, Cv, Kv`` (n, n_links, 6); ``D`` (three (n_links, 6, 6): loads from
        ``v, v', v''``); ``W`` (three (n_links, 6, n): loads from ``q, q', q''``);
        ``S`` (6, n): payload motion from ``q``; ``J`` (n_links, 6, 6): the rigid-base
        joint motions from ``z``; ``arm`` (n_links, 3): ``b_i - G``.
    """
    P = model.plant
    if P is None or P.joint_z is None:
        raise ModelError("structure.joints: per-joint base ports are derived for ideal "
                         "joints only (not for compliant joints yet); put the interface at "
                         "G (structure.interface) instead")
    m = model.manipulator
    S = np.zeros((6, model.n))
    for j, c in enumerate(model.coordinates):
        if c in MOTIONS:  # not a rotor's own coordinates (RW1.x ...)
            S[MOTIONS.index(c), j] = 1.0
    arm = np.array([link.base_joint - m.reference_point for link in m.links])
    J = np.moveaxis(transport(arm.T), -1, 0)  # each link's base joint from G
    Mv, Cv, Kv = P.joint_z
    return {"Mv": Mv, "Cv": Cv, "Kv": Kv, "D": P.joint_direct,
            "W": tuple(W[:, :6, :] for W in (model.link_Wq, model.link_Wv, model.link_Wa)),
            "S": S, "J": J, "arm": arm}


def wrench_about_G(arm) -> np.ndarray:
    """``W`` with the base wrench about G ``= W L`` from the stacked joint loads ``L``.

    Parameters
    ----------
    arm : ndarray, shape (n_links, 3)
        ``b_i - G``.

    Returns
    -------
    ndarray, shape (6, 6 n_links)
    """
    return np.hstack([transport(a).T for a in arm])


def joint_ports(model, frequency_hz, damping=None) -> np.ndarray:
    """The isolator's multi-port on a frequency grid (batched, no loop over frequency).

    Parameters
    ----------
    model : hexlin.LinearModel
        With ideal joints.
    frequency_hz : array_like
        Frequencies (Hz), > 0.
    damping : ndarray, shape (n_f, n, n), optional
        The damping matrix at each frequency in place of ``model.C`` (a rotor at each
        point's speed, :func:`hexlin.budget.at_speed.isolator_ports`).

    Returns
    -------
    ndarray, shape (n_f, 6 + 6 n_links, 6 + 6 n_links), complex
        Rows: payload motion (space frame), then per joint its force and couple on the
        base; columns: payload wrench (body frame), then per joint its motion
        ``v_i``.
    """
    f = check_frequencies(frequency_hz)
    maps = joint_maps(model)
    s = (2j * np.pi * f)[:, None, None]
    nl = maps["J"].shape[0]
    n = model.n
    Zq = s ** 2 * model.M + s * (model.C if damping is None else damping) + model.K
    Mv, Cv, Kv = (X.reshape(n, 6 * nl) for X in (maps["Mv"], maps["Cv"], maps["Kv"]))
    rhs = np.concatenate([np.broadcast_to(model.B.astype(complex), (len(f), n, 6)),
                          -(s ** 2 * Mv + s * Cv + Kv)], axis=2)
    X = np.linalg.solve(Zq, rhs)  # q per input
    Wq, Wv, Wa = (W.reshape(6 * nl, n) for W in maps["W"])
    loads = (Wq + s * Wv + s ** 2 * Wa) @ X
    D0, D1, D2 = maps["D"]
    direct = np.zeros((len(f), 6 * nl, 6 * nl), complex)
    for i in range(nl):  # over links, not frequencies
        block = slice(6 * i, 6 * i + 6)
        direct[:, block, block] = D0[i] + s * D1[i] + s ** 2 * D2[i]
    loads[:, :, 6:] += direct
    return np.concatenate([maps["S"] @ X, loads], axis=1)
