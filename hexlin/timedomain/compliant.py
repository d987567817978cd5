"""Nonlinear equations of manipulators with compliant joints (the time domain's second model).

The same description as :mod:`hexlin.engines.constrained` (bodies, joint frames,
joint components), integrated with finite motions:

Bodies and coordinates
----------------------
The payload (translation ``d`` and 3-2-1 angles ``alpha`` relative to rest, as in
:class:`hexlin.timedomain.NonlinearModel`) and, per link, the strut's top and bottom
pieces (mass ``m``, inertia ``I (E - e e^T)`` about the CM, no spin inertia). Each link
is a chain hanging from the payload:

1. the **top joint** at the pin, in the joint frame ``(n, a, b)`` fixed in the payload:
   one coordinate per non-rigid component, translations along ``n, a, b`` first, then
   elementary rotations about the (moving) ``a``, ``b`` and ``n`` axes (bending_a,
   bending_b, torsion); a compliant component is a spring (and dashpot) on its
   coordinate, a free one has none, a rigid one has no coordinate (exact constraint);
2. the top piece, then the strut's prismatic joint: its **compression** ``s`` (the
   axial spring ``k`` and dashpot ``c``), the other five components rigid;
3. the bottom piece, tied to the ground by the **base joint**: springs (and
   dashpots) on the bottom piece's displacement at the base joint ``t = Q^T (X - X_0)``
   and on its rotation ``r = vee(asym(Q^T R))`` (``R`` the piece's rotation relative
   to rest, components about ``n, a, b`` = torsion, bending_a, bending_b), both in the
   ground-fixed joint frame ``Q``; a rigid component is the loop-closure constraint
   ``t_i = 0`` or ``r_k = 0``, imposed on the accelerations (a Lagrange multiplier
   per component, solved with the link's rows) with Baumgarte stabilisation. The base
   reaction is the spring and dashpot force and couple on the ground plus the
   multipliers; to first order ``t`` and ``r`` are the constrained engine's
   deformations, so the linearisation at rest is its ``M, C, K`` (a test compares the
   two).

Newton-Euler in Kane's form over the chain (velocities and Jacobians built joint by
joint), with the links' rows eliminated by a Schur complement per link (the mass
matrix is an arrowhead: payload coupled to each link, links not to each other); the
energy (kinetic plus springs) is conserved exactly without dampers.

Limits: massless coordinates (a strut spin restrained by springs only, or massless
strut pieces) are not covered; a :class:`ModelError` says so. Ideal-joint models use
:class:`hexlin.timedomain.NonlinearModel` (the ideal joints written as rigid
components here give the same H, a test checks it). Rigid rotors (issue 23) add their
angular momentum to the payload's Euler equation (a gyrostat, as in
:class:`~hexlin.timedomain.NonlinearModel`); a rotor on its bearings is refused.

The right-hand side is one loop kernel (:mod:`hexlin.symbolic._kernels`), compiled by
numba when available and otherwise run as plain Python (the ``numpy`` back end, slow).
"""

from __future__ import annotations

import math

import numpy as np

from ..description.joints import COMPONENTS as _COMPONENT_NAMES
from ..description.joints import IDEAL_LINKS
from ..description.model import Manipulator
from ..description.rotors import carried_inertia
from ..errors import ModelError
from ..kinematics import euler_basis, joint_frame, skew
from ..symbolic import codegen
from .backends import choose_backend
from .nonlinear import _ROTATIONS, _TRANSLATIONS
from .rotor_bodies import rotor_momentum

#: Code of the strut compression among the link coordinates (0-5: top joint components).
COMPRESSION = 6


class CompliantNonlinearModel:
    """Nonlinear equations of a manipulator with compliant joints (module docstring).

    Parameters
    ----------
    manipulator : Manipulator
    joint_moments : bool
        Include the base joints' couples in the base moment (default).
    backend : str
        ``"compiled"`` (numba), ``"numpy"`` (the same kernel as plain Python) or
        ``"auto"``.
    baumgarte : float
        Rate (rad/s) of the critically damped Baumgarte stabilisation of the
        loop-closure constraints (rigid base components); the constraint violations
        obey ``c'' + 2 b c' + b^2 c = 0`` and stay at the integrator's tolerance.

    Attributes
    ----------
    n_states : int
        ``12 + 2 n_c``: ``[d, alpha, q (n_c), d', omega^b, q' (n_c)]``.
    coordinates : tuple of str
        Names of the ``n_c`` link coordinates (``link1.top_bending_a``,
        ``link1.compression``, ...).
    """

    def __init__(self, manipulator: Manipulator, joint_moments: bool = True,
                 backend: str = "auto", baumgarte: float = 2 * math.pi * 10.0):
        if not isinstance(manipulator, Manipulator):
            raise ModelError(f"model: must be a Manipulator, got {manipulator!r}")
        self.manipulator = manipulator
        self.joint_moments = bool(joint_moments)
        payload = manipulator.payload
        links = manipulator.links
        nl = len(links)
        self.n_links = nl
        self.mass = float(payload.mass)
        self.inertia = np.ascontiguousarray(carried_inertia(manipulator.rotors,
                                                            payload.inertia))
        # rigid rotors: a gyrostat (a rotor on its bearings is refused here)
        self.rotor_momentum = rotor_momentum(manipulator)
        self.R0 = np.ascontiguousarray(payload.rotation, dtype=float)
        self.length = manipulator.pin_radius
        free_t = [i for i, m in enumerate(_TRANSLATIONS) if m not in manipulator.locked]
        free_r = [i for i, m in enumerate(_ROTATIONS) if m not in manipulator.locked]
        self.free = np.array([1.0 if i in free_t else 0.0 for i in range(3)]
                             + [1.0 if j in free_r else 0.0 for j in range(3)])
        u_body, Qb, Q, X0, strut = [], [], [], [], []
        top_k, top_c, base_k, base_c, top_rigid, base_rigid = [], [], [], [], [], []
        codes, offsets, names = [], [0], []
        for i, link in enumerate(links):
            top = link.top_joint or IDEAL_LINKS[link.bc]["top"]
            base = link.joint or IDEAL_LINKS[link.bc]["base"]
            s = link.strut
            if not (s.m_t > 0 and s.m_b > 0):
                raise ModelError(f"links[{i}].strut: the compliant time domain needs strut "
                                 "pieces with mass (m_t, m_b > 0)")
            frame = joint_frame(link.direction)
            u_body.append(self.R0.T @ np.asarray(link.pin, dtype=float))
            Q.append(frame)
            Qb.append(self.R0.T @ frame)
            X0.append(np.asarray(link.base_joint, dtype=float))
            strut.append([s.L, s.k, s.c, s.eta_t, s.m_t, s.I_t, s.eta_b, s.m_b, s.I_b])
            tk = np.array(top.stiffness, dtype=float)
            top_rigid.append(np.isinf(tk).astype(np.int64))
            top_k.append(np.where(np.isinf(tk), 0.0, tk))
            top_c.append(np.array(top.damping, dtype=float))
            bk = np.array(base.stiffness, dtype=float)
            base_rigid.append(np.isinf(bk).astype(np.int64))
            base_k.append(np.where(np.isinf(bk), 0.0, bk))
            base_c.append(np.array(base.damping, dtype=float))
            for c in range(6):
                if not math.isinf(tk[c]):
                    codes.append(c)
                    names.append(f"link{i + 1}.top_{_COMPONENT_NAMES[c]}")
            codes.append(COMPRESSION)
            names.append(f"link{i + 1}.compression")
            offsets.append(len(codes))
        self.coordinates = tuple(names)
        self.n_coordinates = len(codes)
        self.n_states = 12 + 2 * len(codes)
        self.reference_point = np.asarray(manipulator.reference_point, dtype=float)
        self._data = (self.mass, self.inertia, self.R0, self.free, np.array(u_body),
                      np.array(Qb), np.array(Q), np.array(X0), np.array(strut),
                      np.array(top_k), np.array(top_c), np.array(top_rigid),
                      np.array(base_k), np.array(base_c), np.array(codes, dtype=np.int64),
                      np.array(offsets, dtype=np.int64), self.reference_point,
                      self.joint_moments, np.array(base_rigid), float(baumgarte),
                      self.rotor_momentum)
        self.constrained = bool(np.array(base_rigid).any())
        self.backend = choose_backend(backend)
        self._kernel = codegen.compiled(self.backend == "compiled").module.compliant_eval
        y0 = np.zeros(self.n_states)
        if not self._call(y0, np.zeros(6), 0)[0]:
            raise ModelError("joints: a coordinate of the compliant model has no mass (for "
                             "example a strut spin restrained by springs only), or rigid "
                             "components over-constrain a strut; the time domain needs "
                             "every coordinate to carry inertia")

    def _call(self, y, wrench, mode):
        out, outputs, energy = np.empty(self.n_states), np.empty(6), np.empty(1)
        ok = self._kernel(np.ascontiguousarray(y, dtype=float),
                          np.ascontiguousarray(wrench, dtype=float), out, outputs, energy,
                          mode, *self._data)
        return ok, out, outputs, energy[0]

    def rhs(self, t: float, y: np.ndarray, forcing) -> np.ndarray:
        """Right-hand side for ``solve_ivp``: ``forcing(t)`` gives the (6,) body wrench.

        Parameters
        ----------
        t : float
            Time (s).
        y : ndarray, shape (n_states,)
            State.
        forcing : callable
            ``forcing(t)`` -> body-frame wrench, shape (6,).

        Returns
        -------
        ndarray, shape (n_states,)
        """
        ok, out, _, _ = self._call(y, forcing(t), 0)
        if not ok:
            raise ModelError("model: the mass matrix is not positive definite")
        return out

    def derivative(self, y, wrench):
        """``y'`` for states (n_states, ns) and body wrenches (6, ns).

        Parameters
        ----------
        y : ndarray, shape (n_states, ns)
        wrench : ndarray, shape (6, ns)

        Returns
        -------
        ndarray, shape (n_states, ns)
        """
        y, wrench = np.asarray(y, dtype=float), np.asarray(wrench, dtype=float)
        return np.array([self._call(y[:, s], wrench[:, s], 0)[1]
                         for s in range(y.shape[1])]).T

    def outputs(self, y, wrench=None, links: bool = False):
        """Base force and moment about G (6, ns) for states (n_states, ns).

        Parameters
        ----------
        y : ndarray, shape (n_states, ns)
            States.
        wrench : ndarray, shape (6, ns), optional
            Payload wrenches; needed only with rigid base components (their reactions
            depend on the accelerations); otherwise the reactions are spring and
            dashpot forces of the state.
        links : bool
            Per-link wrenches are not available for this model.

        Returns
        -------
        ndarray, shape (6, ns)
        """
        if links:
            raise ModelError("links: per-link base wrenches are not available for the "
                             "compliant time-domain model")
        y = np.asarray(y, dtype=float)
        if self.constrained:  # the reactions of rigid components need the accelerations
            if wrench is None:
                raise ModelError("wrench: needed for the outputs of rigid base components")
            wrench = np.asarray(wrench, dtype=float)
            return np.array([self._call(y[:, s], wrench[:, s], 1)[2]
                             for s in range(y.shape[1])]).T
        zero = np.zeros(6)
        return np.array([self._call(y[:, s], zero, 2)[2] for s in range(y.shape[1])]).T

    def energy(self, y) -> np.ndarray:
        """Kinetic plus spring energy (J) for states (n_states,) or (n_states, ns).

        Parameters
        ----------
        y : ndarray, shape (n_states,) or (n_states, ns)
            States.

        Returns
        -------
        float or ndarray
        """
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            return self._call(y, np.zeros(6), 2)[3]
        return np.array([self._call(y[:, s], np.zeros(6), 2)[3] for s in range(y.shape[1])])

    def state_scales(self, trans: float, rot: float, w: float) -> np.ndarray:
        """Expected amplitude of each state (for the integrator's absolute tolerances).

        A link coordinate moves as much as the payload does along its kind (translation
        or rotation).

        Parameters
        ----------
        trans, rot, w : float
            As :meth:`NonlinearModel.state_scales`.

        Returns
        -------
        ndarray, shape (n_states,)
        """
        per = np.array([rot if c in (3, 4, 5) else trans for c in self._data[14]])
        return np.concatenate([np.repeat([trans, rot], 3), per, np.repeat([w * trans, w * rot], 3),
                               w * per])

    def state_from_compliant(self, linear, q, qdot) -> np.ndarray:
        """The state whose first-order motions are the constrained engine's ``q, q'``.

        Parameters
        ----------
        linear : hexlin.engines.constrained.CompliantModel
            The linear model of the same manipulator (its ``body_map``).
        q, qdot : ndarray, shape (linear.n,)
            Its coordinates and rates.

        Returns
        -------
        ndarray, shape (n_states,)
        """
        D = self._deformation_rows(linear)
        T = linear.body_map
        x, xdot = T @ q, T @ qdot
        y = self.state_from_linear(x[:6], xdot[:6])
        nc = self.n_coordinates
        y[6:6 + nc] = D @ x
        y[12 + nc:12 + 2 * nc] = D @ xdot
        return y

    def _deformation_rows(self, linear) -> np.ndarray:
        """Rows over the body motions giving the link coordinates to first order."""
        nb = len(linear.bodies)
        pos = linear.body_positions
        codes, offsets = self._data[14], self._data[15]
        D = np.zeros((self.n_coordinates, 6 * nb))

        def point(body, X):
            J = np.zeros((3, 6 * nb))
            J[:, 6 * body:6 * body + 3] = np.eye(3)
            J[:, 6 * body + 3:6 * body + 6] = -skew(X - pos[body])
            return J

        def rotation(body):
            J = np.zeros((3, 6 * nb))
            J[:, 6 * body + 3:6 * body + 6] = np.eye(3)
            return J

        for i, link in enumerate(self.manipulator.links):
            Q = self._data[6][i]
            top, bottom = 1 + 2 * i, 2 + 2 * i
            pin, base = np.asarray(link.pin, float), np.asarray(link.base_joint, float)
            t = Q.T @ (point(top, pin) - point(0, pin))
            r = Q.T @ (rotation(top) - rotation(0))
            rows = np.vstack([t, r[[1, 2, 0]]])
            for j in range(offsets[i], offsets[i + 1]):
                if codes[j] == COMPRESSION:
                    D[j] = (Q.T @ (point(top, base) - point(bottom, base)))[0]
                else:
                    D[j] = rows[codes[j]]
        return D

    def state_from_linear(self, q6, qdot6) -> np.ndarray:
        """A state with payload motions ``q6, qdot6`` (space frame) and link coordinates 0.

        Parameters
        ----------
        q6, qdot6 : ndarray, shape (6,)

        Returns
        -------
        ndarray, shape (n_states,)
        """
        B0 = euler_basis(np.zeros(3))
        y = np.zeros(self.n_states)
        nc = self.n_coordinates
        y[0:3] = q6[:3]
        y[3:6] = np.linalg.solve(self.R0 @ B0, q6[3:])
        y[6 + nc:9 + nc] = qdot6[:3]
        y[9 + nc:12 + nc] = self.R0.T @ np.asarray(qdot6[3:], dtype=float)
        return y

