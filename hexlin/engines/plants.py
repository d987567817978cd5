"""The maps behind every plant beyond the paper's H: base motion, strut actuators and
sensors (:class:`PlantMaps`), and their assembly into the output rows, input columns,
direct terms and state space of any plant of a linear model (:class:`PlantAssembly`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..conventions import (
    DEFAULT_INPUTS,
    DEFAULT_OUTPUTS,
    MOTIONS,
    group_signals,
    resolve_signals,
)
from ..errors import ModelError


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




class PlantAssembly:
    """Signal and plant assembly of :class:`hexlin.engines.model.LinearModel` (a base
    class of it; it reads the model's ``M, C, K, B``, output maps and :attr:`plant`).

    Every output of :mod:`hexlin.conventions` is ``Wq q + Wv q' + Wa q'' + Z0 z + Z1 z'
    + Z2 z'' + Wf f`` and every input a generalised-force column; these methods build
    the rows, columns and direct terms of a selection of signals, and the first-order
    realisation of the plant between them.
    """

    def _plant(self) -> PlantMaps:
        if self.plant is None:
            raise ModelError("plant: this model carries no base-motion and strut maps "
                             "(build it with hexlin.linearize)")
        return self.plant

    def _selection(self) -> np.ndarray:
        """Payload motions (6, space frame) from the coordinates; locked rows are 0."""
        S = np.zeros((len(MOTIONS), self.n))
        for j, c in enumerate(self.coordinates):
            if c in MOTIONS:
                S[MOTIONS.index(c), j] = 1.0
        return S

    @functools.cached_property
    def _groups(self) -> dict:
        """Output group -> (Wq, Wv, Wa, Z0, Z1, Z2, Wf), rows in the group's order, every
        actuator a column of Wf; each group is built when it is first looked up."""
        model = self

        class Groups(dict):
            def __missing__(self, group):
                size = len(group_signals(group, model.n_links))
                value = self[group] = model._group_maps(group, np.arange(size), True,
                                                        np.arange(model.n_links))
                return value
        return Groups()

    @functools.cached_property
    def _directions(self) -> np.ndarray:
        """Strut directions ``n`` (pin towards base), shape (n_links, 3)."""
        return np.array([link.direction for link in self.manipulator.links])

    def _group_maps(self, group, rows, base, struts):
        """Rows ``rows`` of output group ``group``: ``(Wq, Wv, Wa, Z0, Z1, Z2, Wf)``.

        ``Z0, Z1, Z2`` are None unless ``base``. ``Wf`` has one column per entry of
        ``struts``, the actuator of that link (-1: a column of zeros); None if none is
        an actuator. The plant maps are used only where a row needs them (the default
        base wrench and the per-link rows from ``q`` need none), and the per-link
        actuator blocks go straight into their columns, so no ``n_links`` x ``n_links``
        array is made unless that many columns are asked for.
        """
        n, p = self.n, len(rows)
        struts = np.asarray(struts, dtype=int)

        def zeros(cols):
            return np.zeros((p, cols))
        need_f = bool(np.any(struts >= 0))
        P = self._plant() if (base or need_f or group not in (
            "base_wrench", "link_base_force", "link_joint_couple", "strut_force_sensor")
        ) else None
        z = None
        f = zeros(len(struts)) if need_f else None

        def own(link, values):
            """Block-diagonal actuator rows: ``values[r]`` where the column's link is
            ``link[r]``."""
            return np.where(link[:, None] == struts[None, :], values[:, None], 0.0)
        if group == "base_wrench":
            q = (self.Wq[rows], self.Wv[rows], self.Wa[rows])
            if base:
                z = tuple(self._total(W)[rows] for W in P.link_z)
            if need_f:
                blocks = np.where((struts >= 0)[:, None], P.link_f[np.maximum(struts, 0)],
                                  0.0)
                f = self._total(blocks.T[None])[rows]
        elif group in ("payload_motion", "payload_acceleration"):
            S = (self._selection() if P.payload is None else P.payload)[rows]
            q = (S, zeros(n), zeros(n)) if group == "payload_motion" else (
                zeros(n), zeros(n), S)
            z = (zeros(6), zeros(6), zeros(6))
        elif group in ("strut_elongation", "strut_elongation_rate", "piece_velocity"):
            Wq, Wz = ((P.elong_q, P.elong_z) if group != "piece_velocity"
                      else (P.piece_q, P.piece_z))
            k = 0 if group == "strut_elongation" else 1
            q = tuple(Wq[rows] if j == k else zeros(n) for j in range(3))
            z = tuple(Wz[rows] if j == k else zeros(6) for j in range(3))
        elif group == "strut_force_sensor":
            d = self._directions[rows]

            def sensor(W):
                return np.einsum("ij,ijk->ik", d, W[rows, 0:3])
            q = tuple(sensor(W) for W in (self.link_Wq, self.link_Wv, self.link_Wa))
            if base:
                z = tuple(sensor(W) for W in P.link_z)
            if need_f:
                f = own(rows, np.einsum("ij,ij->i", d, P.link_f[rows, 0:3]))
        else:  # link_base_force, link_joint_couple: row 3 l + c is link l, component c
            link, component = np.divmod(rows, 3)
            if group == "link_joint_couple":
                component = component + 3
            q = tuple(W[link, component] for W in (self.link_Wq, self.link_Wv, self.link_Wa))
            if base:
                z = tuple(W[link, component] for W in P.link_z)
            if need_f:
                f = own(link, P.link_f[link, component])
        return (*q, *(z if base else (None,) * 3), f)

    def _total(self, W):
        """Base force and moment about G (6 rows) summed over the links of per-link rows."""
        moment = W[:, 6:9].sum(0) + (W[:, 3:6].sum(0) if self.joint_moments else 0.0)
        return np.vstack([W[:, 0:3].sum(0), moment])

    def _output_rows(self, outputs, inputs):
        """The seven output maps ``(Wq, Wv, Wa, Z0, Z1, Z2, Wf)`` of the selected signals,
        stacked; ``Z0, Z1, Z2`` only under base-motion inputs (else None), ``Wf`` with one
        column per input (zero but for actuators; None without them)."""
        base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
        struts = np.array([i if g == "strut_force" else -1 for g, i, _ in inputs], int)
        by_group: dict = {}
        for position, (group, i, _) in enumerate(outputs):
            by_group.setdefault(group, ([], []))
            by_group[group][0].append(position)
            by_group[group][1].append(i)
        out = [None] * 7
        for group, (positions, rows) in by_group.items():
            maps = self._group_maps(group, np.array(rows, dtype=int), base, struts)
            for k, block in enumerate(maps):
                if block is not None:
                    if out[k] is None:
                        out[k] = np.empty((len(outputs), block.shape[1]))
                    out[k][positions] = block
        return tuple(out)

    @functools.cached_property
    def _rigid(self):
        """``R = -K^-1 Kz``: the coordinates when everything moves rigidly with the base,
        and whether the dampers see no rigid motion (``C R + Cz = 0``)."""
        P = self._plant()
        R = -np.linalg.solve(self.K, P.Kz)
        residual = np.abs(self.C @ R + P.Cz).max()
        return R, residual <= 1e-9 * max(np.abs(P.Cz).max(), np.abs(self.C).max(), 1e-300)

    def _input_columns(self, inputs, relative=True):
        """Generalised-force columns ``F0 + s F1 + s^2 F2`` of the selected inputs.

        Returns ``(F0, F1, F2, kinds, index)``: ``kinds`` per column is ``payload``,
        ``strut`` (``index`` = link), ``base_motion`` or ``base_acceleration`` (``index``
        = 0-5). Base columns are per unit base ACCELERATION, in coordinates relative to
        the rigid motion with the base (``q = R z + q_r``, the inertia ``-(Mz + M R)`` is
        the only force on ``q_r``); :meth:`_direct` adds ``W R z`` and the direct terms.
        """
        n = self.n
        P = None
        F = np.zeros((3, n, len(inputs)))
        kinds, index = [], []
        for col, (group, i, _) in enumerate(inputs):
            if group == "payload_wrench":
                F[0, :, col] = self.B[:, i]
                kinds.append("payload")
            elif group == "strut_force":
                P = P or self._plant()
                F[0, :, col] = P.Bf[:, i]
                kinds.append("strut")
            else:
                P = P or self._plant()
                if relative:
                    R = self._rigid[0]
                    F[0, :, col] = -(P.Mz[:, i] + self.M @ R[:, i])
                else:  # dampers load under rigid motion: absolute coordinates
                    F[0, :, col], F[1, :, col], F[2, :, col] = (-P.Kz[:, i], -P.Cz[:, i],
                                                                -P.Mz[:, i])
                kinds.append(group)
            index.append(i)
        return F[0], F[1], F[2], kinds, index

    def _direct(self, rows, kinds, index, relative=True):
        """Direct terms ``D0 + s D1 + s^2 D2`` per output row and input (base columns:
        ``D_-2 / s^2 + D_-1 / s + D0`` per unit base acceleration, see _input_columns)."""
        p, m = rows[0].shape[0], len(kinds)
        D = np.zeros((3, p, m))
        base = any(k in ("base_motion", "base_acceleration") for k in kinds)
        R = self._rigid[0] if relative and base else None
        for col, (kind, i) in enumerate(zip(kinds, index)):
            if kind == "strut":
                D[0, :, col] = rows[6][:, col]
            elif kind in ("base_motion", "base_acceleration") and relative:
                # (Z0 + Wq R) / s^2 + (Z1 + Wv R) / s + (Z2 + Wa R), stored low to high
                for k in range(3):
                    D[k, :, col] = rows[3 + k][:, i] + rows[k] @ R[:, i]
            elif kind in ("base_motion", "base_acceleration"):
                for k in range(3):
                    D[k, :, col] = rows[3 + k][:, i]
        return D

    def _resolve(self, inputs, outputs):
        inputs = resolve_signals(DEFAULT_INPUTS if inputs is None else inputs,
                                 self.n_links, "input")
        outputs = resolve_signals(DEFAULT_OUTPUTS if outputs is None else outputs,
                                  self.n_links, "output")
        return inputs, outputs

    def _selected(self, inputs, outputs, links=False):
        """``(inputs, outputs, p, input_names, output_names)`` of a plant: its resolved
        signals as tuples (under ``links``, the per-link base force and joint couple rows
        appended to the outputs), ``p`` the number of its own output rows and the names
        of its columns and of those rows; cached per selection, so a plant evaluated
        again is not resolved again."""
        inputs, outputs = _spec_key(inputs), _spec_key(outputs)
        key = (inputs, outputs, bool(links))
        try:
            hash(key)
        except TypeError:  # unhashable entries: resolved (and reported) uncached
            key = None
        cache = self.__dict__.setdefault("_selection_cache", {})
        selected = cache.get(key) if key is not None else None
        if selected is None:
            inputs, outputs = self._resolve(inputs, outputs)
            p = len(outputs)
            if links:
                outputs = outputs + [(g, 3 * i + c, "") for i in range(self.n_links)
                                     for g in ("link_base_force", "link_joint_couple")
                                     for c in range(3)]
            selected = (tuple(inputs), tuple(outputs), p, tuple(x[2] for x in inputs),
                        tuple(x[2] for x in outputs[:p]))
            if key is not None:
                cache[key] = selected
        return selected

    def _state_space(self, links, inputs, outputs):
        """``A, B, C, D, states, inputs, outputs`` (resolved signals) of a plant."""
        if links and outputs is None:
            outputs = [f"link{i + 1}_{c}" for i in range(self.n_links)
                       for c in ("Fx", "Fy", "Fz", "Cx", "Cy", "Cz")]
        inputs = [("base_acceleration", i, name.replace("base_", "base_a", 1))
                  if g == "base_motion" else (g, i, name)
                  for g, i, name in self._resolve(inputs, outputs)[0]]
        outputs = self._resolve(None, outputs)[1]
        A, B, C, D, states = self._realisation(inputs, outputs)
        return A, B, C, D, states, inputs, outputs

    def _realisation(self, inputs, outputs):
        """First-order matrices of a plant (see :meth:`state_space`)."""
        n = self.n
        rows = self._output_rows(outputs, inputs)
        Wq, Wv, Wa, Z0, Z1, Z2, _ = rows
        kinds = [{"payload_wrench": "payload", "strut_force": "strut"}.get(g, g)
                 for g, _, _ in inputs]
        index = [i for _, i, _ in inputs]
        F0 = np.zeros((n, len(inputs)))
        for j, (kind, i) in enumerate(zip(kinds, index)):
            if kind == "payload":
                F0[:, j] = self.B[:, i]
            elif kind == "strut":
                F0[:, j] = self._plant().Bf[:, i]
        base = any(k == "base_acceleration" for k in kinds)
        P = self._plant() if (base or any(k == "strut" for k in kinds)) else None
        nz = 12 if base else 0
        rhs = [self.K, self.C, F0] + ([P.Kz, P.Cz, P.Mz] if base else [])
        sol = np.linalg.solve(self.M, np.hstack(rhs))
        parts = np.split(sol, np.cumsum([r.shape[1] for r in rhs])[:-1], axis=1)
        MK, MC, MF = parts[:3]
        A = np.zeros((2 * n + nz, 2 * n + nz))
        A[:n, n:2 * n] = np.eye(n)
        A[n:2 * n, :n], A[n:2 * n, n:2 * n] = -MK, -MC
        B = np.zeros((2 * n + nz, len(inputs)))
        C = np.hstack([Wq - Wa @ MK, Wv - Wa @ MC, np.zeros((len(outputs), nz))])
        D = np.zeros((len(outputs), len(inputs)))
        for j, (kind, i) in enumerate(zip(kinds, index)):
            if kind == "strut":
                D[:, j] = rows[6][:, j]
        acc = [j for j, k in enumerate(kinds) if k == "base_acceleration"]
        other = [j for j in range(len(kinds)) if j not in acc]
        B[n:2 * n, other] = MF[:, other]
        D[:, other] += Wa @ MF[:, other]
        if base:
            MKz, MCz, MMz = parts[3:]
            A[n:2 * n, 2 * n:2 * n + 6], A[n:2 * n, 2 * n + 6:] = -MKz, -MCz
            A[2 * n:2 * n + 6, 2 * n + 6:] = np.eye(6)
            C[:, 2 * n:2 * n + 6] = Z0 - Wa @ MKz
            C[:, 2 * n + 6:] = Z1 - Wa @ MCz
            for j in acc:
                B[n:2 * n, j] = -MMz[:, index[j]]
                B[2 * n + 6 + index[j], j] = 1.0
                D[:, j] = Z2[:, index[j]] - Wa @ MMz[:, index[j]]
        states = list(self.coordinates) + [f"{c}_dot" for c in self.coordinates]
        if base:
            states += [f"base_{c}" for c in MOTIONS] + [f"base_{c}_dot" for c in MOTIONS]
        return A, B, C, D, states


def _spec_key(spec):
    """A signal selection as a dictionary key: None, a string or a tuple of its entries
    (anything else as it is, for :func:`hexlin.conventions.resolve_signals` to report)."""
    if spec is None or isinstance(spec, str):
        return spec
    try:
        return tuple(spec)
    except TypeError:
        return spec
