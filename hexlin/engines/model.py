"""What every engine hands over: the linear model and the analyses on it.

Coordinates ``q`` are the engine's (the free payload motions, plus joint deformations
for the constrained engine). The equations are

    M q'' + C q' + K q = B w,    w = [F_in^b (3), T_in^b (3)]  (body frame)

and the base wrench (space frame, moments about G) is

    y = Wq q + Wv q' + Wa q''.

With the base moving (``z``: translation at G and small rotation about G) and axial
actuators ``f`` in the struts (:class:`PlantMaps`) the equations gain
``Mz z'' + Cz z' + Kz z`` on the left and ``Bf f`` on the right, and every signal of
:mod:`hexlin.conventions` (``INPUT_GROUPS``, ``OUTPUT_GROUPS``) is
``Wq q + Wv q' + Wa q'' + Z0 z + Z1 z' + Z2 z'' + Wf f``: :meth:`LinearModel.transfer_matrix`
and :meth:`LinearModel.state_space` build any plant from these maps.

Both engines (:mod:`hexlin.engines.ideal`, :mod:`hexlin.engines.constrained`) return a
:class:`LinearModel`; everything here (first-order form, H(f), modes, state space,
high-frequency limit) works on any of them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..conventions import (
    DEFAULT_INPUTS,
    DEFAULT_OUTPUTS,
    MOTIONS,
    check_frequencies,
    group_signals,
    resolve_signals,
)
from ..description.model import Manipulator
from ..errors import ModelError, shown
from ..results import FrequencyResponse, Modes, is_rotation
from .linalg import (
    _FINITE_BOUND,
    DENSE_SOLVE_LIMIT,
    MODAL_SPREAD_LIMIT,
    _all_finite,
    _merged_groups,
    canonical_basis,
    check_finite,
    first_order,
    normalise_modes,
)
from .modal import ModalForm
from .plants import PlantMaps
from .system import LinearSystem

_MATRICES = {"M": "mass matrix", "C": "damping matrix", "K": "stiffness matrix",
             "B": "input map", "Wq": "output map of q", "Wv": "output map of q'",
             "Wa": "output map of q''", "link_Wq": "per-link output map of q",
             "link_Wv": "per-link output map of q'", "link_Wa": "per-link output map of q''"}


@dataclass(frozen=True)
class LinearModel(LinearSystem):
    """Linearised equations of a manipulator about rest (a :class:`LinearSystem`).

    Attributes
    ----------
    manipulator : Manipulator
        The description it was built from.
    coordinates : tuple of str
        Names of the free payload motions (the order of ``q``).
    M, C, K : ndarray, shape (n, n)
        Mass, damping and stiffness matrices.
    B : ndarray, shape (n, 6)
        Input map of the body-frame payload force and torque.
    Wq, Wv, Wa : ndarray, shape (6, n)
        Base force and moment about G from ``q``, ``q'`` and ``q''``.
    link_Wq, link_Wv, link_Wa : ndarray, shape (n_links, 9, n)
        Per link: base force (3), reaction couple of the base joint (3) and moment of
        the base force about G (3), all on the base in the space frame.
    joint_moments : bool
        Whether the base joints' reaction couples are included in the total moment
        (the physical total); False gives the paper's printed mu_r,G (moments of the
        axial forces only).
    plant_source : PlantMaps, callable or None
        Base-motion, actuator and sensor maps (every engine fills them in), or a
        function of no arguments that builds them: they are read through :attr:`plant`,
        built at its first use (the default plant and the per-link outputs under
        payload inputs do not need them).
    gyroscopic : tuple of ndarray, shape (n, n)
        Per rotor of ``manipulator.rotors``, its skew-symmetric gyroscopic matrix per
        unit speed (N m s per rad/s): ``C`` holds ``static_damping + sum Omega_i G_i``
        (:mod:`hexlin.engines.rotors`). Empty without rotors.
    static_damping : ndarray, shape (n, n), or None
        ``C`` without the rotors' gyroscopic terms (None without rotors).
    """

    manipulator: Manipulator
    coordinates: tuple
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    Wq: np.ndarray
    Wv: np.ndarray
    Wa: np.ndarray
    link_Wq: np.ndarray
    link_Wv: np.ndarray
    link_Wa: np.ndarray
    joint_moments: bool = True
    plant_source: object = None
    gyroscopic: tuple = ()
    static_damping: np.ndarray | None = None

    def __post_init__(self):
        for name, what in _MATRICES.items():
            check_finite(getattr(self, name), name, what)

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return len(self.coordinates)

    @property
    def rotor_speed_rpm(self) -> dict:
        """Speed of each rotor (rpm) the model is linearised at, by name."""
        return {r.name: r.speed_rpm for r in self.manipulator.rotors}

    @property
    def spinning(self) -> bool:
        """Whether a rotor turns (its gyroscopic term is in ``C``)."""
        return any(r.speed_rpm != 0 for r in self.manipulator.rotors)

    def at_speed(self, speed_rpm) -> LinearModel:
        """The same model with its rotors at other speeds, nothing derived again.

        Only the gyroscopic part of ``C`` changes (``C = static_damping + sum Omega_i
        G_i``); M, K and every signal map are shared.

        Parameters
        ----------
        speed_rpm : float or mapping
            One speed for every rotor (rpm), or ``{rotor name: rpm}`` (the others keep
            theirs).

        Returns
        -------
        LinearModel

        Examples
        --------
        >>> import hexlin
        >>> from hexlin.description.rotors import Rotor
        >>> wheel = Rotor(name="RW1", polar_inertia=0.05)
        >>> man = hexlin.preset("hexapod2")
        >>> import dataclasses
        >>> model = hexlin.linearize(dataclasses.replace(man, rotors=(wheel,)))
        >>> model.at_speed(3000).rotor_speed_rpm
        {'RW1': 3000.0}
        """
        from .rotors import at_speed

        return at_speed(self, speed_rpm)

    @functools.cached_property
    def plant(self) -> PlantMaps | None:
        """Base-motion, actuator and sensor maps (:class:`PlantMaps`), built at first use.

        The signal groups of :mod:`hexlin.conventions` beyond the default plant are built
        from them. None: this model carries none.
        """
        source = self.plant_source
        return source() if callable(source) else source

    @functools.cached_property
    def _working(self) -> LinearModel:
        """The model the numerics run on: itself here; the constrained engine returns
        the same model in equilibrated coordinates (an exact change of units)."""
        return self

    def _first_order(self, Wq, Wv, Wa):
        return first_order(self.M, self.C, self.K, self.B, Wq, Wv, Wa)

    def first_order(self) -> tuple:
        """``(A, B1, C1, D1)`` of the default plant in the model's own coordinates.

        ``x = [q, q']``, payload wrench (body frame) in, base wrench (space frame, about
        G) out (:func:`hexlin.engines.linalg.first_order` of ``M, C, K, B, Wq, Wv, Wa``);
        ``D1`` is :meth:`high_frequency_limit` to round-off. :meth:`state_space` gives
        any other plant.

        Returns
        -------
        tuple of ndarray
        """
        return self._first_order(self.Wq, self.Wv, self.Wa)

    def poles(self) -> np.ndarray:
        """Eigenvalues (rad/s) of the first-order form, sorted by magnitude.

        The roots of ``det(s^2 M + s C + K) = 0`` (with the rotors' gyroscopic terms in
        ``C`` when they turn), from the working coordinates (equilibrated for the
        constrained engine: the same eigenvalues, better conditioned). A conjugate pair
        comes negative imaginary part first.

        Returns
        -------
        ndarray, shape (2 n,), complex
        """
        w = self._working
        p = np.linalg.eigvals(w.first_order()[0])
        return p[np.lexsort((p.imag, np.abs(p)))]

    def high_frequency_limit(self) -> np.ndarray:
        """The exact limit of H as f -> infinity (6x6), without a frequency grid.

        It is the feedthrough ``Wa M^-1 B`` of the first-order form: the base wrench
        that the payload's and the strut pieces' inertia pass straight through. For
        pin-slider links with ideal joints its force rows are exactly zero; for pin-pin
        links it is the plateau of Sec. 2-3.

        Returns
        -------
        ndarray, shape (6, 6)
            Rows base Fx..Mz (space frame, about G), columns payload Fx..Tz (body frame).
        """
        w = self._working
        return w.first_order()[3]

    # --- signals -------------------------------------------------------------------

    @property
    def n_links(self) -> int:
        """Number of links."""
        return len(self.manipulator.links)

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

    def state_space(self, links: bool = False, inputs=None, outputs=None):
        """The model as a python-control ``StateSpace`` with named signals.

        State ``x = [q, q']``. Inputs and outputs are signal groups or single signals
        (see :data:`hexlin.conventions.INPUT_GROUPS`, :data:`~hexlin.conventions.OUTPUT_GROUPS`
        and the README); default: payload force and torque (body frame) to base force
        and moment about G (space frame). ``base_motion`` enters a state space as the
        base's acceleration (inputs ``base_ax ... base_arz``, the ``base_acceleration``
        group) with the base's displacement and velocity appended to the state
        (``base_x ... base_rz``, ``base_x_dot ...``), so that every plant is proper.

        Parameters
        ----------
        links : bool
            Shortcut for ``outputs`` = per link base force and joint couple
            (``link1_Fx ... link1_Cz, link2_Fx ...``).
        inputs, outputs : str or sequence of str, optional
            Group or signal names (a string may list several, comma-separated).

        Returns
        -------
        control.StateSpace
            Named after the model; labels as in the README (``link3_Fx``,
            ``strut2_elongation``, ...).

        Examples
        --------
        >>> import hexlin
        >>> model = hexlin.linearize(hexlin.preset("hexapod2"))
        >>> sys = model.state_space(inputs="strut_force", outputs="strut_force_sensor")
        >>> sys.ninputs, sys.noutputs
        (6, 6)
        """
        import control

        A, B, C, D, states, inputs, outputs = self._state_space(links, inputs, outputs)
        return control.ss(A, B, C, D, inputs=[x[2] for x in inputs],
                          outputs=[x[2] for x in outputs], states=states,
                          name=self.manipulator.name)

    def state_space_matrices(self, links: bool = False, inputs=None, outputs=None) -> tuple:
        """``(A, B, C, D)`` of :meth:`state_space` as arrays, without python-control.

        The same realisation (states, signals and order); importing python-control costs
        a command line most of a second, and a caller that needs only the matrices (the
        budget's modal line evaluation) does without it.

        Parameters
        ----------
        links : bool
            As for :meth:`state_space`.
        inputs, outputs : str or sequence of str, optional
            As for :meth:`state_space`.

        Returns
        -------
        tuple of ndarray
        """
        return self._state_space(links, inputs, outputs)[:4]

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

    def _output_maps(self, links: bool):
        if not links:
            return self.Wq, self.Wv, self.Wa

        def pick(W):
            return W[:, :6, :].reshape(-1, self.n)
        return pick(self.link_Wq), pick(self.link_Wv), pick(self.link_Wa)

    @functools.cached_property
    def _modal(self):
        """Eigen-decomposition of the first-order system, or None if ill-conditioned.

        ``(poles, phi, psi)``: ``(s^2 M + s C + K)^-1 = phi (s - poles)^-1 psi``.
        """
        w = self._working
        n = w.n
        try:
            A = first_order(w.M, w.C, w.K, w.B, w.Wq, w.Wv, w.Wa)[0]
            B = np.vstack([np.zeros((n, n)), np.linalg.inv(w.M)])
            form = ModalForm.of(A, B, estimate="2-norm", spread_limit=MODAL_SPREAD_LIMIT)
        except np.linalg.LinAlgError:
            return None
        if not form.accepted:
            return None
        return form.poles, form.vectors[:n], form.inputs

    @functools.cached_property
    def _laurent(self):
        """``G2, G3, G4`` of ``(s^2 M + s C + K)^-1 = G2 / s^2 + G3 / s^3 + G4 / s^4 + ...``."""
        w = self._working
        Minv = np.linalg.inv(w.M)
        A1, A0 = Minv @ w.C, Minv @ w.K
        return Minv, -A1 @ Minv, (A1 @ A1 - A0) @ Minv

    def transfer_matrix(self, frequency_hz, links: bool = False,
                        method: str = "auto", inputs=None, outputs=None) -> FrequencyResponse:
        """H(f) of any plant: outputs per unit input, on any frequency grid.

        Default: the base wrench per unit payload force/torque (the paper's H). Vectorised
        over frequency, no Python loop: by default through the exact partial-fraction
        form of ``Y(s) = W(s) (s^2 M + s C + K)^-1 F(s) + D(s)`` (one eigendecomposition
        per model, cached; residues at the poles plus the polynomial part from the
        expansion at infinity, so improper plants such as base displacement to base
        force are exact too); when the eigenvector matrix is ill-conditioned (a
        near-defective system) it falls back to a batched solve.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.
        links : bool
            If True, also return the per-link base force and joint couple under the
            selected inputs (``FrequencyResponse.links``, shape ``(n_f, n_links, 6, m)``).
        method : {"auto", "modal", "solve"}
            Force one of the two evaluations (they agree to round-off).
        inputs, outputs : str or sequence of str, optional
            Signal groups or single signals (README, "Signals and plants"); default
            ``payload_wrench`` to ``base_wrench``. ``base_motion`` is a displacement.

        Returns
        -------
        FrequencyResponse
            ``H[k, i, j]``: output ``i`` per unit input ``j`` at frequency ``k``.

        Examples
        --------
        >>> import hexlin, numpy as np
        >>> model = hexlin.linearize(hexlin.preset("hexapod2"))
        >>> T = model.transfer_matrix([0.01], inputs="base_motion", outputs="payload_motion")
        >>> bool(abs(T["payload_z", "base_z"][0] - 1) < 1e-3)
        True
        """
        f = check_frequencies(frequency_hz)
        if method not in ("auto", "modal", "solve"):
            raise ModelError(f"method: must be auto, modal or solve, got {shown(method)}")
        inputs, outputs = self._resolve(inputs, outputs)
        if links:
            outputs = outputs + [(g, 3 * i + c, "") for i in range(self.n_links)
                                 for g in ("link_base_force", "link_joint_couple")
                                 for c in range(3)]
        if method == "modal" and self._modal is None:
            raise ModelError("method: the modal form is ill-conditioned for this model; "
                             "use method='solve'")
        Y = self._evaluate(2j * np.pi * f, inputs, outputs, method)
        if not (self._modal_bound(inputs, outputs, method, f) < _FINITE_BOUND
                or _all_finite(Y)):
            raise ModelError("H: non-finite values: the model's values overflow double "
                             "precision at these frequencies; check it for extreme values")
        p = len(outputs) - (6 * self.n_links if links else 0)
        per_link = (Y[:, p:].reshape(len(f), self.n_links, 6, len(inputs)) if links
                    else None)
        return FrequencyResponse(frequency_hz=f, H=Y[:, :p], links=per_link,
                                 label=self.manipulator.name,
                                 inputs=tuple(x[2] for x in inputs),
                                 outputs=tuple(x[2] for x in outputs[:p]))

    def transmissibility(self, frequency_hz) -> FrequencyResponse:
        """Base motion to payload motion: ``transfer_matrix(inputs="base_motion",
        outputs="payload_motion")``, the 6x6 displacement transmissibility.

        Translations in m per m, rotations in rad per rad (cross terms m per rad and rad
        per m), base motion about G and payload motion of the CM, space frame.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        FrequencyResponse
        """
        return self.transfer_matrix(frequency_hz, inputs="base_motion",
                                    outputs="payload_motion")

    def compliance(self, frequency_hz) -> FrequencyResponse:
        """Payload wrench to payload motion: ``transfer_matrix(inputs="payload_wrench",
        outputs="payload_motion")``, the payload's dynamic compliance on its isolator.

        m per N, rad per N m (cross terms m per N m and rad per N); the wrench in the
        payload body frame, the motion in the space frame.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        FrequencyResponse
        """
        return self.transfer_matrix(frequency_hz, inputs="payload_wrench",
                                    outputs="payload_motion")

    def _evaluate(self, s, inputs, outputs, method="auto"):
        """``Y(s)``, shape (n_f, n_out, n_in), in the model's working coordinates.

        Base-motion columns have two exact forms: relative to the rigid motion with the
        base (accurate below the modes, where the payload follows the base) and absolute
        (accurate above them, where it stays still); each frequency takes the better one,
        switching at the geometric mean of the slowest and fastest poles.
        """
        w = self._working
        modal = self._modal if method != "solve" else None
        base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
        if not base:
            return w._evaluate_form(s, inputs, outputs, True, modal)
        if not w._rigid[1]:
            return w._evaluate_form(s, inputs, outputs, False, modal)
        if modal is None:
            return w._evaluate_form(s, inputs, outputs, True, modal)
        low = np.abs(s) < self._crossover
        k = int(low.sum())
        if k == len(s) or k == 0:
            return w._evaluate_form(s, inputs, outputs, k > 0, modal)
        Y = np.empty((len(s), len(outputs), len(inputs)), complex)
        if low[:k].all():  # ascending grid: each form written into its rows, no copies
            w._evaluate_form(s[:k], inputs, outputs, True, modal, out=Y[:k])
            w._evaluate_form(s[k:], inputs, outputs, False, modal, out=Y[k:])
            return Y
        for index, relative in ((low, True), (~low, False)):
            Y[index] = w._evaluate_form(s[index], inputs, outputs, relative, modal)
        return Y

    def _modal_bound(self, inputs, outputs, method, f) -> float:
        """An upper bound on ``|Y|`` over the grid ``f`` (Hz) where ``Y`` comes from the
        modal form (inf elsewhere): on ``s = 2 j pi f``, ``|1 / (s - lambda)| <=
        1 / |Re lambda|`` and ``|s^p|`` is largest at an end of the grid, so each entry
        is at most the sum over basis terms of these times the largest coefficient."""
        w = self._working
        if method == "solve" or w._modal is None:
            return math.inf
        cache = w.__dict__.setdefault("_bound_cache", {})
        key = (tuple(inputs), tuple(outputs))
        terms = cache.get(key)
        if terms is None:  # per group: the sum over poles of max |coefficient| / |Re
            poles = w._modal[0]  # lambda| and (power, max |coefficient|) per power of s
            damping = np.abs(poles.real)
            base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
            terms = []
            for relative in ((True, False) if base else (True,)):
                for _, shift, powers, coefs in w._prepared(inputs, outputs, relative,
                                                           w._modal)[0]:
                    size = np.abs(coefs).max(axis=1) if coefs.size else np.zeros(len(coefs))
                    fractions = (float(np.sum(size[:len(poles)] / damping))
                                 if np.all(damping > 0) and not shift else math.inf)
                    terms.append((fractions, list(zip(powers, size[len(poles):].tolist()))))
            cache[key] = terms
        s_low, s_high = 2 * math.pi * float(f.min()), 2 * math.pi * float(f.max())
        bound = 0.0
        for fractions, powers in terms:
            for power, size in powers:
                fractions += size * max(s_low ** power, s_high ** power)
            bound = max(bound, fractions)
        return bound

    @functools.cached_property
    def _crossover(self) -> float:
        """|s| where base-motion columns switch from the relative to the absolute form."""
        size = np.abs(self._modal[0])
        size = size[size > 0]
        return math.sqrt(size.min() * size.max())

    def _prepared(self, inputs, outputs, relative, modal):
        """Coefficients of ``Y(s)`` in a basis of functions of s, cached per plant.

        Returns ``(groups, solve_parts)``: per group of input columns sharing a power of
        s, ``(columns, q, powers, coefficients)`` with
        ``Y[:, :, columns] = [s^q / (s - poles), s^(p + q) for p in powers] @ coefficients``.
        """
        cache = self.__dict__.setdefault("_prepared_cache", {})
        key = (tuple(inputs), tuple(outputs), relative, modal is not None)
        if key in cache:
            return cache[key]
        rows = self._output_rows(outputs, inputs)
        Wq, Wv, Wa = rows[:3]
        F0, F1, F2, kinds, index = self._input_columns(inputs, relative)
        D = self._direct(rows, kinds, index, relative)
        base = np.array([k in ("base_motion", "base_acceleration") for k in kinds], bool)
        p, m = len(outputs), len(inputs)
        terms = {}  # power of s -> (p, m) coefficient
        for k in range(3):  # direct terms
            powers = np.where(base, k - 2, k) if relative else np.full(m, k)
            for power in set(powers.tolist()):
                block = np.where(powers == power, D[k], 0.0)
                terms[power] = terms.get(power, 0.0) + block
        residues = None
        if modal is not None:
            poles, phi, psi = modal
            Wphi = Wq @ phi + (Wv @ phi) * poles + (Wa @ phi) * poles ** 2
            psiF = psi @ F0 + poles[:, None] * (psi @ F1) + poles[:, None] ** 2 * (psi @ F2)
            residues = Wphi.T[:, :, None] * psiF[:, None, :]
            G2, G3, G4 = self._laurent
            P = [Wa @ (G2 @ F0 + G3 @ F1 + G4 @ F2) + Wv @ (G2 @ F1 + G3 @ F2) + Wq @ G2 @ F2,
                 Wa @ (G2 @ F1 + G3 @ F2) + Wv @ G2 @ F2, Wa @ G2 @ F2]
            for power, block in enumerate(P):
                terms[power] = terms.get(power, 0.0) + block
        q = np.zeros(m, int)
        for j, kind in enumerate(kinds):
            if kind == "base_motion" and relative:
                q[j] = 2
            elif kind == "base_acceleration" and not relative:
                q[j] = -2
        groups = []
        for qq in sorted(set(q.tolist())):
            cols = np.flatnonzero(q == qq)
            local = {}
            res = None if residues is None else residues[:, :, cols]
            shift = qq
            if qq == 2 and res is not None:
                # s^2 / (s - l) = s + l + l^2 / (s - l): no extra pass over the grid
                local[1] = res.sum(0)
                local[0] = (poles[:, None, None] * res).sum(0)
                res = poles[:, None, None] ** 2 * res
                shift = 0
            for power, block in terms.items():
                block = np.broadcast_to(np.asarray(block), (p, m))[:, cols]
                local[power + qq] = local.get(power + qq, 0.0) + block
            live = [power for power, block in sorted(local.items()) if np.any(block != 0)]
            coefs = [np.asarray(local[power]).reshape(1, -1) for power in live]
            if res is not None:
                coefs.insert(0, res.reshape(len(res), -1))
            groups.append((cols, shift, [power - shift for power in live],
                           np.vstack(coefs) if coefs else np.zeros((0, p * len(cols)))))
        groups = _merged_groups(groups, 0 if residues is None else len(poles), p)
        result = (groups, (rows, F0, F1, F2, D, q, terms))
        cache[key] = result
        return result

    @functools.cached_property
    def _pencil(self):
        """Generalised Schur (QZ) form of the first-order pencil, done once.

        With ``x = [q, q']``, ``(s E - A) x = [0; R]`` for ``E = diag(I, M)`` and
        ``A = [[0, I], [-K, -C]]`` (no ``M^-1``: the pencil keeps the conditioning of
        M, C and K); ``E = Q BB Z^H``, ``A = Q AA Z^H`` with BB, AA upper triangular.
        """
        n = self.n
        E = scipy.linalg.block_diag(np.eye(n), self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-self.K, -self.C]])
        AA, BB, Q, Z = scipy.linalg.qz(A, E, output="complex")
        return AA, BB, Q.conj().T[:, n:], Z[:n]

    def _pencil_solve(self, s, R):
        """``(s^2 M + s C + K)^-1 R(s)`` for every ``s``: one triangular solve per
        frequency on the cached QZ form, O(n^2) each (the fallback when the modal form
        is ill-conditioned)."""
        AA, BB, Qb, Zq = self._pencil
        rhs = Qb @ R
        Y = np.empty(rhs.shape, complex)
        for k, sk in enumerate(s):
            shifted = sk * BB - AA
            if not np.all(np.diag(shifted)):
                raise ModelError("frequency_hz: the dynamic stiffness s^2 M + s C + K is "
                                 f"singular at {abs(sk) / (2 * math.pi):g} Hz (a pole)")
            Y[k] = scipy.linalg.solve_triangular(shifted, rhs[k], check_finite=False)
        return Zq @ Y

    def _evaluate_form(self, s, inputs, outputs, relative, modal, out=None, damping=None):
        """``Y(s)`` in one form; the modal form writes into ``out`` (C-contiguous,
        shape (n_f, n_out, n_in)) when given; ``damping`` (n_s, n, n), with ``modal``
        None: the damping matrix of each point (a rotor at each point's speed) in place
        of ``C``."""
        groups, (rows, F0, F1, F2, D, q, terms) = self._prepared(inputs, outputs, relative,
                                                                   modal)
        p, m = len(outputs), len(inputs)
        ss = s[:, None, None]
        if modal is None:
            Wq, Wv, Wa = rows[:3]
            R = F0 + ss * F1 + ss ** 2 * F2
            if self.n > DENSE_SOLVE_LIMIT and damping is None:
                X = self._pencil_solve(s, R)
            else:
                C = self.C if damping is None else damping
                try:
                    X = np.linalg.solve(ss ** 2 * self.M + ss * C + self.K, R)
                except np.linalg.LinAlgError:
                    raise ModelError("frequency_hz: the dynamic stiffness s^2 M + s C + K is "
                                     "singular at one of the frequencies") from None
            Y = (Wq + ss * Wv + ss ** 2 * Wa) @ X
            for power, block in terms.items():
                Y = Y + ss ** power * block
            return Y * ss ** q
        poles = modal[0]
        Y = np.empty((len(s), p, m), complex) if out is None else out
        for cols, qq, powers, coefs in groups:
            basis = np.empty((len(s), len(poles) + len(powers)), complex)
            fractions = basis[:, :len(poles)]
            np.subtract(s[:, None], poles[None, :], out=fractions)
            np.divide(1.0, fractions, out=fractions)
            if qq:
                basis[:, :len(poles)] *= s[:, None] ** qq
            for k, power in enumerate(powers):
                basis[:, len(poles) + k] = s ** (power + qq)
            if len(cols) == m and Y.flags.c_contiguous:  # one product, written in place
                np.matmul(basis, coefs, out=Y.reshape(len(s), p * m))
            else:
                Y[:, :, cols] = (basis @ coefs).reshape(len(s), p, len(cols))
        return Y

    def save(self, path, inputs=None, outputs=None):
        """Write the plant for MATLAB/Simulink (``.mat``) or numpy (``.npz``), atomically.

        Keys: ``A, B, C, D`` (the :meth:`state_space` of ``inputs`` to ``outputs``),
        ``M_mass, C_damping, K_stiffness`` (M, C, K; ``C`` is the state space's output
        matrix), ``B_payload`` (payload wrench input map), ``input_names``,
        ``output_names``, ``state_names``, ``coordinates`` and ``name``.

        Parameters
        ----------
        path : path-like
            Ending in ``.mat`` (scipy.io.savemat, MATLAB 5 format: names as cell arrays
            of strings) or ``.npz`` (numpy.savez, names as string arrays).
        inputs, outputs : str or sequence of str, optional
            As for :meth:`state_space`.

        Returns
        -------
        pathlib.Path
        """
        from ..files import write_plant

        sys = self.state_space(inputs=inputs, outputs=outputs)
        data = {"A": sys.A, "B": sys.B, "C": sys.C, "D": sys.D, "M_mass": self.M,
                "C_damping": self.C, "K_stiffness": self.K, "B_payload": self.B}
        names = {"input_names": sys.input_labels, "output_names": sys.output_labels,
                 "state_names": sys.state_labels, "coordinates": list(self.coordinates)}
        return write_plant(path, data, names, self.manipulator.name)

    def modes(self) -> Modes:
        """Undamped natural frequencies and mode shapes (generalised eigenproblem K, M).

        Returns
        -------
        Modes
        """
        return undamped_modes(self.M, self.K, self.coordinates,
                              self.manipulator.length_scale, self.manipulator.name)

    def natural_frequencies(self) -> np.ndarray:
        """Sorted undamped natural frequencies (Hz).

        At rest (no rotor turning): ``sqrt(w2) / 2 pi`` for the eigenvalues ``w2`` of
        ``K v = w2 M v`` (:meth:`modes`), the damping left out, so that they do not
        depend on it (the pole moduli :meth:`poles` and :meth:`damping_ratios` give the
        damped ones). With a rotor turning, the undamped gyroscopic ones: the moduli of
        the imaginary parts of the eigenvalues of ``M q'' + Omega G q' + K q = 0``
        (:func:`hexlin.engines.rotors.spinning_modes`, the damping left out again);
        :meth:`modes` stays the non-spinning eigenproblem (K, M).

        Returns
        -------
        ndarray, shape (n,)
        """
        if self.spinning:
            from .rotors import spinning_modes

            return spinning_modes(self)[0]
        return self.modes().frequencies_hz


def undamped_modes(M, K, coordinates, length_scale: float, label: str = "") -> Modes:
    """Undamped natural frequencies and mode shapes of ``K v = w^2 M v``.

    Parameters
    ----------
    M, K : ndarray, shape (n, n)
        Mass and stiffness matrices over ``coordinates``.
    coordinates : sequence of str
        The coordinates (the order of ``q``): payload motions and others (a rotor's on
        its bearings), of which only the payload motions enter the shapes.
    length_scale : float
        Rotation scale (m) that makes rotations and translations comparable when a
        repeated mode's basis is chosen (:func:`canonical_basis`).
    label : str
        The modes' label (the model's name).

    Returns
    -------
    Modes
    """
    try:
        w2, shapes = scipy.linalg.eigh(K, M)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ModelError(f"modes: the generalised eigenproblem (K, M) failed ({error})"
                         ) from None
    w2 = np.clip(w2, 0.0, None)
    scale = np.array([length_scale if is_rotation(c) else 1.0 for c in coordinates])
    shapes = canonical_basis(w2, shapes, scale)
    own = [j for j, c in enumerate(coordinates) if c in MOTIONS]
    rows = [MOTIONS.index(coordinates[j]) for j in own]
    full = np.zeros((len(MOTIONS), len(coordinates)))
    full[rows] = shapes[own]
    full = normalise_modes(full)
    energy = np.zeros((len(MOTIONS), len(coordinates)))
    energy[rows] = np.diag(M)[own, None] * shapes[own] ** 2
    return Modes(frequencies_hz=np.sqrt(w2) / (2 * np.pi), shapes=full,
                 label=label,
                 energy=energy / energy.sum(axis=0, keepdims=True))


