"""The maps behind every plant beyond the paper's H: base motion, strut actuators and
sensors (:class:`PlantMaps`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlantMaps:
    """What the signals beyond today's H need (base motion, strut actuators and sensors).

    With base motion ``z = [t, th]`` (translation of the base point at G and small
    rotation about G, space frame) and one axial actuator force ``f_i`` per link, the
    equations become

        M q'' + C q' + K q + Mz z'' + Cz z' + Kz z = B w + Bf f,

    and every output is ``Wq q + Wv q' + Wa q'' + Z0 z + Z1 z' + Z2 z'' + Wf f``.

    Attributes
    ----------
    Mz, Cz, Kz : ndarray, shape (n, 6)
        Coupling of the coordinates to the base motion.
    Bf : ndarray, shape (n, n_links)
        Generalised forces of the actuators (the strut elongation rows, transposed).
    link_z : tuple of three ndarray, shape (n_links, 9, 6)
        Per-link base rows (force, joint couple, moment of the force about G, as
        ``LinearModel.link_Wq``) from ``z``, ``z'`` and ``z''``.
    link_f : ndarray, shape (n_links, 9)
        The same rows of link ``i`` from its own actuator force ``f_i``. No link's rows
        depend on another link's actuator, so the full map, ``(n_links, 9, n_links)``,
        is block diagonal and only its blocks are stored: ``full[i, :, j] = link_f[i]``
        if ``i == j``, else 0.
    elong_q, elong_z : ndarray, shape (n_links, n) and (n_links, 6)
        Strut elongation from ``q`` and ``z``.
    piece_q, piece_z : ndarray, shape (n_links, n) and (n_links, 6)
        Displacement of each top piece along the strut, away from the base (its rate is
        ``piece_velocity``).
    directions : ndarray, shape (n_links, 3)
        Strut directions ``n`` (pin towards base), for the load-cell projection.
    payload : ndarray, shape (6, n), or None
        Payload motions from ``q`` when the coordinates are scaled (None: the payload
        coordinates are the payload motions).
    joint_z : tuple of three ndarray, shape (n, n_links, 6), or None
        Per-joint base ports (issue 15): ``Mv, Cv, Kv`` with the equations'
        base-motion terms ``sum_i Mv[:, i] v_i'' + Cv[:, i] v_i' + Kv[:, i] v_i`` for
        ``v_i`` the motion of base joint ``i`` (translation of its base-fixed point and
        small rotation of the base there, space frame); the rigid base is
        ``v_i = [[I, -[(b_i - G) x]], [0, I]] z``. None: not derived by this engine.
    joint_direct : tuple of three ndarray, shape (n_links, 6, 6), or None
        Base force (3 rows) and joint couple (3 rows) of link ``i`` from its own joint's
        ``v_i``, ``v_i'`` and ``v_i''`` (added to ``link_Wq q + ...``).
    """

    Mz: np.ndarray
    Cz: np.ndarray
    Kz: np.ndarray
    Bf: np.ndarray
    link_z: tuple
    link_f: np.ndarray
    elong_q: np.ndarray
    elong_z: np.ndarray
    piece_q: np.ndarray
    piece_z: np.ndarray
    directions: np.ndarray
    payload: np.ndarray | None = None
    joint_z: tuple | None = None
    joint_direct: tuple | None = None

    def scaled(self, d: np.ndarray, selection: np.ndarray) -> PlantMaps:
        """The same maps for coordinates ``q = d * q_tilde`` (an exact change of units).

        Parameters
        ----------
        d : ndarray, shape (n,)
            Scale of each coordinate.
        selection : ndarray, shape (6, n)
            Payload motions from the unscaled coordinates.

        Returns
        -------
        PlantMaps
        """
        return PlantMaps(Mz=d[:, None] * self.Mz, Cz=d[:, None] * self.Cz,
                         Kz=d[:, None] * self.Kz, Bf=d[:, None] * self.Bf,
                         link_z=self.link_z, link_f=self.link_f, elong_q=self.elong_q * d,
                         elong_z=self.elong_z, piece_q=self.piece_q * d,
                         piece_z=self.piece_z, directions=self.directions,
                         payload=selection * d,
                         joint_z=None if self.joint_z is None else tuple(
                             d[:, None, None] * X for X in self.joint_z),
                         joint_direct=self.joint_direct)


