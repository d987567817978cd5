"""The nonlinear Newton-Euler equations of a manipulator (Sec. 4.1-4.2), any BC.

The model the time domain integrates to check the linear transfer matrix (Sec. 5.1, see
:mod:`hexlin.timedomain`). Rotors (issue 23): a rigid rotor adds its momentum to the
payload's Euler equation (a gyrostat); a rotor on its bearings is a body of its own with
twelve more states (:mod:`.rotor_bodies`), in both back ends. The back ends and the
compiled kernels' data are in :mod:`.backends`.

Equations of motion (Sec. 4.1-4.2, for any boundary condition)
---------------------------------------------------------------
State ``y = [d_hat (3), alpha (3), d_hat' (3), omega^b (3)]``: CM translation in the
space frame, 3-2-1 Tait-Bryan angles ``alpha = (psi, theta, phi)``, their rates and the
body-frame angular velocity. The attitude is ``R_hat = R0 @ rotation_321(*alpha)`` with
``R0`` the payload's rest orientation, so ``alpha`` is the attitude relative to rest
(exactly the paper's convention when ``R0 = E``, and far from gimbal lock whatever
``R0`` is); ``omega^b = B(alpha) alpha'`` with the paper's ``B``.

Pin ``i`` sits at ``P_i = d_hat + R_hat u_i^b`` with ``u_i^b = R0^T d_i``; its
displacement from rest ``u_i = d_hat + R0 (R_rel - E) u_i^b`` (``R_rel - E`` from
:func:`~hexlin.kinematics.rotation_321_change`, so that a micrometre of motion keeps its
digits instead of being the difference of two positions a metre long), velocity ``v_i``
and acceleration

    a_i = d_hat'' - R_hat [u_i^b x] omega^b' + R_hat [omega^b x]^2 u_i^b

feed the symbolic strut model of :mod:`hexlin.symbolic.links` (one generic link per
boundary condition, lambdified once per process): the pin pushes the strut with
``Lambda_i = M_s,i(u_i) a_i + h_i(u_i, v_i)``, so the payload receives ``-Lambda_i``.
With ``z = [d_hat'', omega^b']`` and the pin Jacobian ``J_i = [E, -R_hat [u_i^b x]]``
(``a_i = J_i z + kappa_i``), Newton-Euler for the payload reads

    (diag(m_p E, I^b) + sum J_i^T M_s,i J_i) z
        = [R_hat f_in^b ; tau_in^b - omega^b x I^b omega^b] - sum J_i^T (M_s,i kappa_i + h_i),

which is the paper's ``M(t, y) y' = g(t, y)`` with ``M_s`` in place of ``m_s S-bar``
(for the pin-slider BC the two are the same). It is assembled for all links at once and
solved with numpy; ``alpha' = B(alpha)^-1 omega^b`` in closed form.

Locked motions (``Manipulator.locked``, small motions in the space frame) are ideal
guides: a locked translation ``x_j`` has ``d_hat''_j = 0``, a locked rotation about the
space axis ``j`` has ``(R_hat omega^b')_j = 0``. Starting from rest these keep the
locked coordinates at zero for all time. The accelerations are restricted to the free
directions (``z = N zeta``, with the reduced system ``N^T M N zeta = N^T g``): the guide's
reaction does no work and does not reach the base outputs (as in the linear model).

Outputs (same definitions as :mod:`hexlin.engines`)
---------------------------------------------------
The total base force and the base moment about the reference point G (space frame):
per link the nonlinear base force and joint reaction couple from the symbolic model,
and the moment about G of the base force at the CURRENT base-joint position (fixed at
``P0 + L n`` for pin-pin; moved by ``(E - n n^T) u`` for pin-slider, as the paper's
slider position ``s_i``). The linear model uses the rest position; the two differ at
second order in the amplitude only, i.e. at DC and ``2 f`` (orthogonal to the
fundamental over whole periods), so they give the same H. With ``joint_moments=False``
the joint couples are left out (the paper's printed ``mu_r,G``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..description.model import Manipulator
from ..description.rotors import carried_inertia
from ..engines.ideal import link_parameters
from ..errors import ModelError, shown
from ..kinematics import angle_rates, cross, euler_basis, rotation_321_change, skew
from .backends import LinkGroup, choose_backend, ideal_kernel
from .rotor_bodies import BearingRotor, rotor_momentum


_E = np.eye(3)
_TRANSLATIONS = ("x", "y", "z")
_ROTATIONS = ("rx", "ry", "rz")


class NonlinearModel:
    """Nonlinear Newton-Euler equations of a manipulator (see the module docstring).

    Parameters
    ----------
    manipulator : Manipulator
    joint_moments : bool
        Include the base joints' reaction couples in the base moment (default, as
        :func:`hexlin.engines.linearize`).
    backend : str
        ``"compiled"``: :meth:`rhs` is the numba kernel generated from the same SymPy
        expressions (:func:`hexlin.symbolic.codegen.compiled`); ``"numpy"``: the
        lambdified numpy code (:meth:`rhs_numpy`); ``"auto"`` (default): compiled when
        numba is installed and ``HEXLIN_NUMBA`` is not 0. Both give the same numbers to
        round-off.

    Attributes
    ----------
    manipulator : Manipulator
    n_links : int
    backend : str
        The back end in use.
    """

    def __init__(self, manipulator: Manipulator, joint_moments: bool = True,
                 backend: str = "auto"):
        if not isinstance(manipulator, Manipulator):
            raise ModelError(f"model: must be a Manipulator, got {shown(manipulator)}")
        if manipulator.has_compliant_joints:
            raise ModelError("joint: NonlinearModel covers the ideal pin-slider and pin-pin "
                             "links only; compliant joints are CompliantNonlinearModel's "
                             "(nonlinear_model picks the right one)")
        self.manipulator = manipulator
        self.joint_moments = bool(joint_moments)
        payload = manipulator.payload
        self.mass = payload.mass
        self.inertia = carried_inertia(manipulator.rotors, payload.inertia)
        self.rotor_momentum = rotor_momentum(manipulator, bearings=True)
        self.bearing_rotors = [BearingRotor(r, payload.rotation)
                               for r in manipulator.rotors if r.on_bearings]
        self.R0 = payload.rotation
        self._R0_identity = bool(np.array_equal(self.R0, np.eye(3)))
        links = manipulator.links
        self.n_links = len(links)
        self.pins = np.array([link.pin for link in links]).T              # (3, nl)
        self.directions = np.array([link.direction for link in links]).T  # (3, nl)
        self.u_body = self.R0.T @ self.pins                               # (3, nl)
        self.skew_u = skew(self.u_body)                                  # (3, 3, nl)
        self.base_rest = np.array([link.base_joint for link in links]).T  # (3, nl)
        self.reference_point = np.array(manipulator.reference_point, dtype=float)
        slider = np.array([link.bc == "pin-slider" for link in links], dtype=float)
        # (E - n n^T) for sliding base joints, 0 for fixed ones (pin-pin)
        n = self.directions
        self.base_follow = slider * (np.eye(3)[:, :, None] - n[:, None, :] * n[None, :, :])
        self.groups = [LinkGroup(bc, idx, params)
                       for bc, (idx, params) in link_parameters(manipulator).items()]
        self.skew_u_links = np.moveaxis(self.skew_u, -1, 0)               # (nl, 3, 3)
        self._mass = np.zeros((6, 6))
        self._mass[:3, :3] = self.mass * np.eye(3)
        self._mass[3:, 3:] = self.inertia
        self.free_translations = [i for i, m in enumerate(_TRANSLATIONS)
                                  if m not in manipulator.locked]
        self.free_rotations = [i for i, m in enumerate(_ROTATIONS)
                               if m not in manipulator.locked]
        self.locked = len(self.free_translations) + len(self.free_rotations) < 6
        self.length = manipulator.pin_radius
        if self.bearing_rotors and self.locked:
            raise ModelError("locked: a rotor on its bearings is carried in the time domain "
                             "with every payload motion free; unlock the motions")
        self.n_states = 12 + 12 * len(self.bearing_rotors)
        self.backend = choose_backend(backend)
        if self.backend == "compiled":
            self._setup_compiled()
        else:
            self.rhs = self.rhs_numpy

    def _setup_compiled(self, jit: bool = True):
        kernel = ideal_kernel(self, jit)
        rhs, data = kernel.rhs, kernel.data

        n_states = self.n_states

        def rhs_compiled(t, y, forcing):
            out = np.empty(n_states)
            if not rhs(y, np.asarray(forcing(t), dtype=float), out, *data):
                raise ModelError("model: the mass matrix is not positive definite")
            return out

        self.rhs = self.rhs_compiled = rhs_compiled
        self._ramped_kernel, self._packed = kernel.ramped, kernel.packed

    def ramped_rhs(self, amplitudes, omega: float, ramp_time: float):
        """The compiled right-hand side ``f(t, y)`` under the ramped sine, or None.

        The forcing is evaluated inside the kernel (no Python call per evaluation):
        ``amplitudes * sin^2(pi t / (2 t_r)) sin(omega t)`` for ``t < t_r``, then
        ``amplitudes * sin(omega t)``; ``ramp_time = 0`` for no ramp. None for the
        numpy back end (use :meth:`rhs` with a forcing function).

        Parameters
        ----------
        amplitudes : array_like, shape (6,)
            Body-frame wrench amplitudes.
        omega : float
            Angular frequency (rad/s).
        ramp_time : float
            Ramp time t_r (s), 0 for none.

        Returns
        -------
        callable or None
        """
        if self.backend != "compiled":
            return None
        kernel = self._ramped_kernel
        data = np.concatenate([np.asarray(amplitudes, dtype=float), [omega, ramp_time],
                               self._packed])

        def rhs(t, y):
            return kernel(t, y, data)
        return rhs

    # -- kinematics --------------------------------------------------------------
    def _attitude(self, Rrel):
        """``R_hat = R0 R_rel`` for ``R_rel`` (3, 3, ns)."""
        if self._R0_identity:
            return Rrel
        return np.einsum("ij,jks->iks", self.R0, Rrel)

    def _turned(self, change):
        """``R_hat u^b - P_0 = R0 (R_rel - E) u^b`` of every pin, (3, nl, ns), from
        ``change = R_rel - E`` (3, 3, ns) (:func:`~hexlin.kinematics.rotation_321_change`:
        no cancellation, exactly zero at rest)."""
        turned = np.einsum("ijs,jl->ils", change, self.u_body)
        if self._R0_identity:
            return turned
        return np.einsum("ij,jls->ils", self.R0, turned)

    def _kinematics(self, y):
        """Pin displacement, velocity and centripetal acceleration, y of shape (12, ns)."""
        d, alpha, dv, w = y[0:3], y[3:6], y[6:9], y[9:12]
        change = rotation_321_change(alpha)                                # R_rel - E
        R = self._attitude(change + _E[:, :, None])                        # (3, 3, ns)
        u = d[:, None, :] + self._turned(change)                           # (3, nl, ns)
        w_x_u = cross(w[:, None, :], self.u_body[:, :, None])              # (3, nl, ns)
        v = dv[:, None, :] + np.einsum("ijs,jls->ils", R, w_x_u)
        kappa = np.einsum("ijs,jls->ils", R, cross(w[:, None, :], w_x_u))
        Q = np.einsum("ijs,jkl->ikls", R, self.skew_u)                      # R [u_b x]
        return R, u, v, kappa, Q

    def _strut_terms(self, u, v):
        """``M_s`` (3, 3, nl, ns) and ``h`` (3, nl, ns) of every link."""
        nl, ns = u.shape[1], u.shape[2]
        Ms, h = np.empty((3, 3, nl, ns)), np.empty((3, nl, ns))
        for group in self.groups:
            idx = group.idx
            m, hh = group.numeric.pin_dynamics(*group.params_column, *u[:, idx], *v[:, idx])
            Ms[:, :, idx], h[:, idx] = m, hh[:, 0]
        return Ms, h

    def _solve(self, y, wrench):
        """Payload accelerations ``z = [d'', omega^b']`` (6, ns) and the pieces used."""
        R, u, v, kappa, Q = self._kinematics(y)
        w = y[9:12]
        Ms, h = self._strut_terms(u, v)
        F = np.einsum("ijls,jls->ils", Ms, kappa) + h                     # (3, nl, ns)
        MsQ = np.einsum("ijls,jkls->ikls", Ms, Q)
        ns = y.shape[1]
        mass = np.empty((ns, 6, 6))
        mass[:, :3, :3] = np.moveaxis(Ms.sum(2), -1, 0) + self.mass * np.eye(3)
        mass[:, :3, 3:] = -np.moveaxis(MsQ.sum(2), -1, 0)
        mass[:, 3:, :3] = np.swapaxes(mass[:, :3, 3:], 1, 2)
        mass[:, 3:, 3:] = (np.moveaxis(np.einsum("jils,jkls->iks", Q, MsQ), -1, 0)
                           + self.inertia)
        Iw = self.inertia @ w + self.rotor_momentum[:, None]  # + h: a gyrostat
        force = np.einsum("ijs,js->is", R, wrench[:3]) - F.sum(1)
        torque = wrench[3:] - cross(w, Iw) + np.einsum("jils,jls->is", Q, F)
        rotors = []
        for i, rotor in enumerate(self.bearing_rotors):
            on_payload, axial, accelerations = rotor.terms(y, 12 + 12 * i, R)
            force += on_payload[:3]
            torque += on_payload[3:]
            if not rotor.free_spin:  # the spin axis, body frame: the speed loop's inertia
                mass[:, 3:, 3:] += rotor.polar * np.einsum("is,js->sij", axial, axial)
            rotors.append(accelerations)
        g = np.moveaxis(np.concatenate([force, torque]), -1, 0)[:, :, None]  # (ns, 6, 1)
        if not self.locked:
            z = np.linalg.solve(mass, g)[:, :, 0].T
            if rotors:
                z = np.concatenate([z] + rotors)
        else:
            N = self._free_basis(R)                                       # (ns, 6, nf)
            Nt = np.swapaxes(N, 1, 2)
            zeta = np.linalg.solve(Nt @ mass @ N, Nt @ g)
            z = (N @ zeta)[:, :, 0].T
        return z, (R, u, v, kappa, Q)

    def _free_basis(self, R):
        """Columns spanning the accelerations allowed by the locks, (ns, 6, n_free)."""
        ns = R.shape[-1]
        nt, nr = len(self.free_translations), len(self.free_rotations)
        N = np.zeros((ns, 6, nt + nr))
        for col, i in enumerate(self.free_translations):
            N[:, i, col] = 1.0
        for col, j in enumerate(self.free_rotations):
            # omega^b' = R^T e_j zeta: a rotation about the free space axis j
            N[:, 3:, nt + col] = R[j].T
        return N

    def derivative(self, y, wrench):
        """``y'`` for states ``y`` (12, ns) and body-frame wrenches (6, ns).

        Parameters
        ----------
        y : ndarray, shape (12, ns)
            States ``[d_hat, alpha, d_hat', omega^b]``.
        wrench : ndarray, shape (6, ns)
            Payload force and torque (body frame).

        Returns
        -------
        ndarray, shape (12, ns)
        """
        z, _ = self._solve(y, wrench)
        parts = [y[6:9], angle_rates(y[3:6], y[9:12]), z[:6]]
        for i in range(len(self.bearing_rotors)):  # [r', r'', a', a''] of each rotor
            j, k = 12 + 12 * i, 6 + 6 * i
            parts += [y[j + 3:j + 6], z[k:k + 3], y[j + 9:j + 12], z[k + 3:k + 6]]
        return np.concatenate(parts)

    def rhs(self, t: float, y: np.ndarray, forcing) -> np.ndarray:
        """Right-hand side for ``solve_ivp``: ``forcing(t)`` gives the (6,) wrench.

        :meth:`rhs_compiled` or :meth:`rhs_numpy`, as :attr:`backend` says (the
        instance attribute ``rhs`` is bound to one of them on construction).

        Parameters
        ----------
        t : float
            Time (s).
        y : ndarray, shape (12,)
            State.
        forcing : callable
            ``forcing(t)`` -> body-frame wrench, shape (6,).

        Returns
        -------
        ndarray, shape (12,)
        """
        return self.rhs_numpy(t, y, forcing)

    def rhs_numpy(self, t: float, y: np.ndarray, forcing) -> np.ndarray:
        """The numpy right-hand side (lambdified strut terms, numpy assembly).

        The same equations as :meth:`derivative`, written for one state with the links
        on the leading axis (a few matrix products instead of batched einsums).

        Parameters
        ----------
        t, y, forcing
            As :meth:`rhs`.

        Returns
        -------
        ndarray, shape (12,)
        """
        wrench = forcing(t)
        if self.bearing_rotors:  # the rotors' bodies: the batched equations, one column
            return self.derivative(np.asarray(y, float)[:, None],
                                   np.asarray(wrench, float)[:, None])[:, 0]
        theta, phi = y[4], y[5]
        change = rotation_321_change(y[3:6])                              # R_rel - E
        R = change + _E
        ub = self.u_body
        turned = change @ ub
        if not self._R0_identity:
            R, turned = self.R0 @ R, self.R0 @ turned
        u = y[0:3, None] + turned                                         # (3, nl)
        w = y[9:12]
        W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        w_x_u = W @ ub                                                    # (3, nl)
        v = y[6:9, None] + R @ w_x_u
        kappa = (R @ (W @ w_x_u)).T                                       # (nl, 3)
        Q = R @ self.skew_u_links                                         # (nl, 3, 3)
        if len(self.groups) == 1:
            Ms, h = self.groups[0].pin_dynamics(u, v)
        else:
            Ms, h = np.empty((self.n_links, 3, 3)), np.empty((self.n_links, 3))
            for group in self.groups:
                Ms[group.idx], h[group.idx] = group.pin_dynamics(u[:, group.idx],
                                                                 v[:, group.idx])
        F = (Ms @ kappa[:, :, None])[:, :, 0] + h                         # (nl, 3)
        MsQ = Ms @ Q
        mass = self._mass.copy()
        mass[:3, :3] += Ms.sum(0)
        mass[:3, 3:] = -MsQ.sum(0)
        mass[3:, :3] = mass[:3, 3:].T
        mass[3:, 3:] += (np.swapaxes(Q, 1, 2) @ MsQ).sum(0)
        g = np.empty(6)
        g[:3] = R @ wrench[:3] - F.sum(0)
        g[3:] = (wrench[3:] - cross(w, self.inertia @ w + self.rotor_momentum)
                 + np.einsum("lji,lj->i", Q, F))
        if self.locked:
            N = self._free_basis(R[:, :, None])[0]
            z = N @ np.linalg.solve(N.T @ mass @ N, N.T @ g)
        else:
            z = np.linalg.solve(mass, g)
        cC, sC = math.cos(phi), math.sin(phi)
        psi_dot = (sC * w[1] + cC * w[2]) / math.cos(theta)
        out = np.empty(12)
        out[0:3] = y[6:9]
        out[3] = psi_dot
        out[4] = cC * w[1] - sC * w[2]
        out[5] = w[0] + math.sin(theta) * psi_dot
        out[6:] = z
        return out

    def outputs(self, y, wrench, links: bool = False):
        """Base force and moment about G (6, ns) for states (12, ns) and wrenches (6, ns).

        With ``links=True`` also return the per-link base force, joint couple and moment
        of the force about G, shape (9, nl, ns).

        Parameters
        ----------
        y : ndarray, shape (12, ns)
            States.
        wrench : ndarray, shape (6, ns)
            Payload force and torque (body frame).
        links : bool
            Also return the per-link wrenches.

        Returns
        -------
        ndarray, shape (6, ns), or (ndarray, ndarray)
        """
        z, (R, u, v, kappa, Q) = self._solve(y, wrench)
        a = z[:3, None, :] - np.einsum("ijls,js->ils", Q, z[3:6]) + kappa
        nl, ns = u.shape[1], u.shape[2]
        force, couple = np.empty((3, nl, ns)), np.empty((3, nl, ns))
        for group in self.groups:
            idx = group.idx
            f, c = group.numeric.base_wrench(*group.params_column, *u[:, idx], *v[:, idx],
                                             *a[:, idx])
            force[:, idx], couple[:, idx] = f[:, 0], c[:, 0]
        base = (self.base_rest[:, :, None]
                + np.einsum("ijl,jls->ils", self.base_follow, u))
        arm = base - self.reference_point[:, None, None]
        moment_G = cross(arm, force)
        total_moment = moment_G.sum(1) + (couple.sum(1) if self.joint_moments else 0.0)
        out = np.concatenate([force.sum(1), total_moment])
        if links:
            return out, np.concatenate([force, couple, moment_G])
        return out

    def energy(self, y) -> np.ndarray:
        """Kinetic (payload and strut pieces) plus spring energy (J) for states (12, ns).

        Parameters
        ----------
        y : array_like, shape (12,) or (12, ns)
            States: payload CM displacement from rest, 3-2-1 angles relative to the
            rest orientation, CM velocity and body-frame angular velocity; one column
            per time.

        Returns
        -------
        ndarray or float
            The energy, shape ``(ns,)`` (a float for a single state of shape (12,)).
        """
        if self.bearing_rotors:
            raise ModelError("rotors: the energy of a model with a rotor on its bearings is "
                             "not computed (its speed loop does work)")
        y = np.asarray(y, dtype=float)
        single = y.ndim == 1
        y = y[:, None] if single else y
        _, u, v, _, _ = self._kinematics(y)
        dv, w = y[6:9], y[9:12]
        total = 0.5 * self.mass * np.sum(dv * dv, 0) + 0.5 * np.sum(w * (self.inertia @ w), 0)
        for group in self.groups:
            idx = group.idx
            T, V = group.numeric.energy(*group.params_column, *u[:, idx], *v[:, idx])
            total = total + T[0, 0].sum(0) + V[0, 0].sum(0)
        return total[0] if single else total

    # -- maps to and from the linear coordinates ------------------------------------
    def linear_map(self) -> np.ndarray:
        """``T`` (12x12) with ``[q, q'] = T y`` to first order about rest (all 6 motions).

        Small body rotation ``B(0) alpha``, space rotation ``R0 B(0) alpha``; ``q'``
        rotation part ``R0 omega^b``.
        """
        B0 = euler_basis(np.zeros(3))
        return scipy.linalg.block_diag(np.eye(3), self.R0 @ B0, np.eye(3), self.R0)

    def state_scales(self, trans: float, rot: float, w: float) -> np.ndarray:
        """Expected amplitude of each state (for the integrator's absolute tolerances).

        Parameters
        ----------
        trans, rot : float
            Payload translation (m) and rotation (rad) amplitudes.
        w : float
            Angular frequency (rad/s).

        Returns
        -------
        ndarray, shape (n_states,)
        """
        own = np.repeat([trans, rot, w * trans, w * rot], 3)
        # a rotor on its bearings: CM displacement, rate, axis change, rate
        return np.concatenate([own] + [np.repeat([trans, rot, w * trans, w * rot], 3)
                                       for _ in self.bearing_rotors])

    def state_from_linear(self, q6, qdot6, q_rotors=None, qdot_rotors=None) -> np.ndarray:
        """A state ``y`` whose first-order coordinates are the linear model's.

        Parameters
        ----------
        q6, qdot6 : ndarray, shape (6,)
            Small motions ``x, y, z, rx, ry, rz`` (space frame) and their rates.
        q_rotors, qdot_rotors : ndarray, shape (5 n,), optional
            The linear coordinates of the ``n`` rotors on their bearings and their rates,
            in the linear model's order (:func:`hexlin.engines.rotors.rotor_coordinates`
            of each; :meth:`BearingRotor.state_from_linear`); none for none.

        Returns
        -------
        ndarray, shape (n_states,)
        """
        q_rotors = np.zeros(0) if q_rotors is None else np.asarray(q_rotors, dtype=float)
        qdot_rotors = (np.zeros(0) if qdot_rotors is None
                       else np.asarray(qdot_rotors, dtype=float))
        n = 5 * len(self.bearing_rotors)
        if q_rotors.shape != (n,) or qdot_rotors.shape != (n,):
            raise ModelError(f"start: the model has {len(self.bearing_rotors)} rotors on "
                             f"their bearings, so q_rotors and qdot_rotors need {n} entries "
                             f"each, got {q_rotors.size} and {qdot_rotors.size}")
        payload = np.linalg.solve(self.linear_map(), np.concatenate([q6, qdot6]))
        return np.concatenate([payload] + [
            rotor.state_from_linear(q_rotors[5 * i:5 * i + 5], qdot_rotors[5 * i:5 * i + 5])
            for i, rotor in enumerate(self.bearing_rotors)])
