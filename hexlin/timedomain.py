"""Time-domain validation: the nonlinear Newton-Euler model, ramped sines, steady state.

The linear transfer matrix of :mod:`hexlin.linear` is checked here the way the paper
does it (Sec. 5.1): the full nonlinear equations of motion are integrated under a
smoothly ramped sinusoidal payload force or torque, and the steady-state amplitude and
phase of every base output are extracted after the transient.

Equations of motion (Sec. 4.1-4.2, for any boundary condition)
---------------------------------------------------------------
State ``y = [d_hat (3), alpha (3), d_hat' (3), omega^b (3)]``: CM translation in the
space frame, 3-2-1 Tait-Bryan angles ``alpha = (psi, theta, phi)``, their rates and the
body-frame angular velocity. The attitude is ``R_hat = R0 @ rotation_321(*alpha)`` with
``R0`` the payload's rest orientation, so ``alpha`` is the attitude relative to rest
(exactly the paper's convention when ``R0 = E``, and far from gimbal lock whatever
``R0`` is); ``omega^b = B(alpha) alpha'`` with the paper's ``B``.

Pin ``i`` sits at ``P_i = d_hat + R_hat u_i^b`` with ``u_i^b = R0^T d_i``; its
displacement from rest ``u_i``, velocity ``v_i`` and acceleration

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

Outputs (same definitions as :mod:`hexlin.linear`)
---------------------------------------------------
The total base force and the base moment about the reference point G (space frame):
per link the nonlinear base force and joint reaction couple from the symbolic model,
and the moment about G of the base force at the CURRENT base-joint position (fixed at
``P0 + L n`` for pin-pin; moved by ``(E - n n^T) u`` for pin-slider, as the paper's
slider position ``s_i``). The linear model uses the rest position; the two differ at
second order in the amplitude only, i.e. at DC and ``2 f`` (orthogonal to the
fundamental over whole periods), so they give the same H. With ``joint_moments=False``
the joint couples are left out (the paper's printed ``mu_r,G``).

Excitation, run length and steady state
---------------------------------------
One payload force or torque component (body frame) follows the ramped sine of Sec. 5.1,
``y(t) = sin^2(pi t / (2 t_r)) sin(w t)`` for ``t <= t_r``, then ``sin(w t)``.

The ramp time ``t_r`` and run length ``T`` are chosen automatically from the linear
model (both overridable, see :func:`plan_run`): the linear response to the ramp is
known in closed form in modal coordinates, so the free (transient) response left at
``t_r`` is computed exactly for every mode; it decays at the modal rate
``Re(lambda_k) = -zeta_k omega_k``. The fit window starts at the first whole period at
which the transient that can still reach the fitted phasor (each mode weighted by how
much of it the fit lets through, :func:`fit_rejection`) is below ``accuracy`` (default
1e-4, about 0.001 dB) of every output's steady amplitude (floored at 1e-3 of the
column's largest, so that entries zero by symmetry do not ask for an endless run), and
the payload motion's transient below ``motion_accuracy`` (1e-2) of its steady motion.
Among ramps of 1 to 10^4 periods the one giving the shortest run wins: a long ramp
excites the modes little, a short one leaves more transient to decay.

The steady state is a least-squares fit over the last whole ``fit_periods`` (default 4)
periods, sampled uniformly (``samples_per_period``, default 32) (:func:`steady_state`):
``b cos(w t) + c sin(w t)`` plus a polynomial of degree ``detrend`` (default 2, which
absorbs what is left of modes well below the load frequency over the short window)
plus harmonics 2-4 (so that the harmonics made by the nonlinearity cannot leak into the
fundamental through the polynomial). Then ``H = (c + i b) / amplitude``, the phasor of
:mod:`hexlin.linear` (output ``Im(H e^{i w t})`` for input ``sin(w t)``). With
``detrend=0`` the fit is ``a + b cos + c sin``, which on whole periods with uniform
samples is exactly the DFT bin of the fundamental (a test checks it); the detrended fit
is what lets high-frequency points run for a few dozen periods instead of thousands.

Integration uses :func:`scipy.integrate.solve_ivp` with ``rtol = 1e-9`` and
``max_step = 1 / (10 f)`` as in the paper, and absolute tolerances scaled to the
expected amplitude of each state (from the linear model), since at 1 kHz the payload
moves by nanometres. The default method is :data:`DEFAULT_METHOD` (see
``benchmarks/bench_timedomain.py`` for the comparison).

Examples
--------
>>> from hexlin.geometry import preset
>>> from hexlin.timedomain import validate
>>> result = validate(preset("hexapod1"), [5.0, 50.0], ["Fz"], executor="serial",
...                   progress=False)                          # doctest: +SKIP
>>> result.records()                                           # doctest: +SKIP
"""

from __future__ import annotations

import concurrent.futures
import functools
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import sympy as sp
from scipy.integrate import solve_ivp

from .errors import ModelError
from .linear import INPUTS, OUTPUTS, LinearModel, link_parameters, linearize, magnitude_db
from .model import MOTIONS, Manipulator, rotation_321
from .symbolic import links as symbolic_links

#: The solve_ivp method used by default: the fastest at rtol = 1e-9 in
#: ``benchmarks/bench_timedomain.py`` (the paper used MATLAB's ode113, a variable-order
#: Adams method; LSODA's Adams mode is its closest relative in SciPy).
DEFAULT_METHOD = "LSODA"

#: Relative tolerance of the integrator (Sec. 5.1).
DEFAULT_RTOL = 1e-9

_TRANSLATIONS = ("x", "y", "z")
_ROTATIONS = ("rx", "ry", "rz")


# ----------------------------------------------------------------------------------
# Small numeric helpers
# ----------------------------------------------------------------------------------

def _skew(w: np.ndarray) -> np.ndarray:
    """``[w x]`` for vectors ``w`` of shape (3, ...): result (3, 3, ...)."""
    z = np.zeros_like(w[0])
    return np.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along axis 0 with broadcasting of the trailing axes."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def rotation_321_batch(alpha: np.ndarray) -> np.ndarray:
    """``rotation_321`` for angles of shape (3, ...): result (3, 3, ...)."""
    cA, cB, cC = np.cos(alpha)
    sA, sB, sC = np.sin(alpha)
    return np.array([
        [cA * cB, cA * sB * sC - sA * cC, cA * sB * cC + sA * sC],
        [sA * cB, sA * sB * sC + cA * cC, sA * sB * cC - cA * sC],
        [-sB, cB * sC, cB * cC]])


def euler_basis(alpha: np.ndarray) -> np.ndarray:
    """The paper's ``B(alpha)`` with ``omega^b = B alpha'`` (3-2-1 Tait-Bryan)."""
    _, theta, phi = alpha
    cB, sB, cC, sC = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    z, o = np.zeros_like(theta), np.ones_like(theta)
    return np.array([[-sB, z, o], [cB * sC, cC, z], [cB * cC, -sC, z]])


def _angle_rates(alpha: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``alpha' = B(alpha)^-1 omega^b`` in closed form (singular at theta = +-pi/2)."""
    _, theta, phi = alpha
    cC, sC = np.cos(phi), np.sin(phi)
    psi_dot = (sC * omega[1] + cC * omega[2]) / np.cos(theta)
    return np.array([psi_dot, cC * omega[1] - sC * omega[2],
                     omega[0] + np.sin(theta) * psi_dot])


def ramped_sine(t, frequency_hz: float, ramp_time: float):
    """The excitation of Sec. 5.1: ``sin^2(pi t/(2 t_r)) sin(w t)`` up to ``t_r``, then ``sin``.

    Parameters
    ----------
    t : float or array_like
        Time (s), >= 0.
    frequency_hz : float
        Load frequency f (Hz); ``w = 2 pi f``.
    ramp_time : float
        Ramp-up time t_r (s), > 0.

    Returns
    -------
    float or ndarray
    """
    t = np.asarray(t, dtype=float)
    envelope = np.where(t < ramp_time, np.sin(np.pi * np.minimum(t, ramp_time)
                                              / (2 * ramp_time)) ** 2, 1.0)
    out = envelope * np.sin(2 * np.pi * frequency_hz * t)
    return out if out.ndim else float(out)


def _parse_channels(values, names, what: str) -> list:
    """Channel names (``"Fx"``) or 1-based indices -> sorted 0-based indices."""
    if values is None:
        return list(range(6))
    if isinstance(values, (str, int, np.integer)):
        values = [values]
    out = []
    for value in values:
        if isinstance(value, str) and value in names:
            out.append(names.index(value))
        elif (isinstance(value, (int, np.integer)) and not isinstance(value, bool)
              and 1 <= value <= 6):
            out.append(int(value) - 1)
        else:
            raise ModelError(f"{what}: unknown channel {value!r}; valid: "
                             f"{', '.join(names)} or 1-6")
    return sorted(set(out))


def _positive(value, name: str, *, integer: bool = False, allow_none: bool = True):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ModelError(f"{name}: must be a number > 0, got {value!r}")
    if not (math.isfinite(float(value)) and value > 0):
        raise ModelError(f"{name}: must be a finite number > 0, got {value!r}")
    if integer:
        if int(value) != value:
            raise ModelError(f"{name}: must be a whole number > 0, got {value!r}")
        return int(value)
    return float(value)


# ----------------------------------------------------------------------------------
# Fast evaluation of the symbolic strut model
# ----------------------------------------------------------------------------------

@functools.cache
def _pin_dynamics_code(bc: str):
    """``M_s`` and ``h`` of :func:`hexlin.symbolic.links.derive_nonlinear`, lambdified.

    The same symbolic expressions as ``numeric_nonlinear(bc).pin_dynamics`` (one source of the
    strut physics), split after common-subexpression elimination into the part that
    depends on the link parameters only (evaluated once per model) and the part that
    depends on the pin motion (evaluated at every right-hand-side call), without the
    generic broadcasting wrapper: the right-hand side is called ~10^4-10^5 times per run.

    Returns
    -------
    tuple
        ``(pre, main, constant_entries, varying_index)``: ``pre(*params)`` -> list of
        parameter-only subexpressions; ``main(*params, *pre_values, u1, u2, u3, v1, v2,
        v3)`` -> the varying entries of the flattened ``[M_s (9), h (3)]``;
        ``constant_entries`` (12,) holds the entries that never vary.
    """
    nl = symbolic_links.derive_nonlinear(bc)
    p = symbolic_links.derive(bc).symbols
    params = [getattr(p, name) for name in symbolic_links.PARAMETERS]
    motion = set(p.u) | set(p.v)
    exprs = list(nl.M_s) + list(nl.h)
    replacements, reduced = sp.cse(exprs, optimizations="basic")
    pre_rep, main_rep, moving = [], [], set(motion)
    for symbol, expr in replacements:
        if expr.free_symbols & moving:
            main_rep.append((symbol, expr))
            moving.add(symbol)
        else:
            pre_rep.append((symbol, expr))
    pre_symbols = [symbol for symbol, _ in pre_rep]
    constant = np.zeros(len(reduced))
    varying, varying_exprs = [], []
    for k, expr in enumerate(reduced):
        if expr.free_symbols:
            varying.append(k)
            varying_exprs.append(expr)
        else:
            constant[k] = float(expr)
    pre = sp.lambdify(params, pre_symbols, modules="numpy", cse=lambda e: (pre_rep, e))
    main = sp.lambdify([*params, *pre_symbols, *p.u, *p.v], varying_exprs, modules="numpy",
                       cse=lambda e: (main_rep, e))
    return pre, main, constant, np.array(varying, dtype=int)


class _LinkGroup:
    """The links of one boundary condition: parameters and fast strut functions."""

    def __init__(self, bc: str, idx: np.ndarray, params: list):
        self.bc, self.idx = bc, idx
        self.params = [np.asarray(x, dtype=float) for x in params]
        self.params_column = [x[:, None] for x in self.params]
        self.numeric = symbolic_links.numeric_nonlinear(bc)
        pre, self._main, constant, self._varying = _pin_dynamics_code(bc)
        n = len(idx)
        self._pre = [np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
                     for x in pre(*self.params)]
        self._template = np.repeat(constant[:, None], n, axis=1)

    def pin_dynamics(self, u: np.ndarray, v: np.ndarray):
        """``M_s`` (n, 3, 3) and ``h`` (n, 3) for pin motions u, v of shape (3, n)."""
        out = self._template.copy()
        values = self._main(*self.params, *self._pre, u[0], u[1], u[2], v[0], v[1], v[2])
        for k, value in zip(self._varying, values):
            out[k] = value
        return out[:9].T.reshape(-1, 3, 3), out[9:].T


# ----------------------------------------------------------------------------------
# The nonlinear model
# ----------------------------------------------------------------------------------

class NonlinearModel:
    """Nonlinear Newton-Euler equations of a manipulator (see the module docstring).

    Parameters
    ----------
    manipulator : Manipulator
    joint_moments : bool
        Include the base joints' reaction couples in the base moment (default, as
        :func:`hexlin.linear.linearize`).

    Attributes
    ----------
    manipulator : Manipulator
    n_links : int
    """

    def __init__(self, manipulator: Manipulator, joint_moments: bool = True):
        if not isinstance(manipulator, Manipulator):
            raise ModelError(f"model: must be a Manipulator, got {manipulator!r}")
        if manipulator.has_compliant_joints:
            raise ModelError("joint: the time-domain model covers the ideal pin-slider and "
                             "pin-pin links only; remove the compliant [joint] tables to "
                             "validate in the time domain")
        self.manipulator = manipulator
        self.joint_moments = bool(joint_moments)
        payload = manipulator.payload
        self.mass = payload.mass
        self.inertia = np.array(payload.inertia, dtype=float)
        self.R0 = payload.rotation
        self._R0_identity = bool(np.array_equal(self.R0, np.eye(3)))
        links = manipulator.links
        self.n_links = len(links)
        self.pins = np.array([link.pin for link in links]).T              # (3, nl)
        self.directions = np.array([link.direction for link in links]).T  # (3, nl)
        self.u_body = self.R0.T @ self.pins                               # (3, nl)
        self.skew_u = _skew(self.u_body)                                  # (3, 3, nl)
        self.base_rest = np.array([link.base_joint for link in links]).T  # (3, nl)
        self.reference_point = np.array(manipulator.reference_point, dtype=float)
        slider = np.array([link.bc == "pin-slider" for link in links], dtype=float)
        # (E - n n^T) for sliding base joints, 0 for fixed ones (pin-pin)
        n = self.directions
        self.base_follow = slider * (np.eye(3)[:, :, None] - n[:, None, :] * n[None, :, :])
        self.groups = [_LinkGroup(bc, idx, params)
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
        lengths = np.linalg.norm(self.pins, axis=0)
        self.length = max(float(lengths.mean()), 1e-3)

    # -- kinematics --------------------------------------------------------------
    def _attitude(self, alpha):
        Rrel = rotation_321_batch(alpha)
        if self._R0_identity:
            return Rrel
        return np.einsum("ij,jks->iks", self.R0, Rrel)

    def _kinematics(self, y):
        """Pin displacement, velocity and centripetal acceleration, y of shape (12, ns)."""
        d, alpha, dv, w = y[0:3], y[3:6], y[6:9], y[9:12]
        R = self._attitude(alpha)                                          # (3, 3, ns)
        Rub = np.einsum("ijs,jl->ils", R, self.u_body)                     # (3, nl, ns)
        u = d[:, None, :] + Rub - self.pins[:, :, None]
        w_x_u = _cross(w[:, None, :], self.u_body[:, :, None])              # (3, nl, ns)
        v = dv[:, None, :] + np.einsum("ijs,jls->ils", R, w_x_u)
        kappa = np.einsum("ijs,jls->ils", R, _cross(w[:, None, :], w_x_u))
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
        Iw = self.inertia @ w
        force = np.einsum("ijs,js->is", R, wrench[:3]) - F.sum(1)
        torque = wrench[3:] - _cross(w, Iw) + np.einsum("jils,jls->is", Q, F)
        g = np.moveaxis(np.concatenate([force, torque]), -1, 0)[:, :, None]  # (ns, 6, 1)
        if not self.locked:
            z = np.linalg.solve(mass, g)[:, :, 0].T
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
        return np.concatenate([y[6:9], _angle_rates(y[3:6], y[9:12]), z])

    def rhs(self, t: float, y: np.ndarray, forcing) -> np.ndarray:
        """Right-hand side for ``solve_ivp``: ``forcing(t)`` gives the (6,) wrench.

        The same equations as :meth:`derivative`, written for one state with the links
        on the leading axis (a few matrix products instead of batched einsums).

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
        wrench = forcing(t)
        psi, theta, phi = y[3], y[4], y[5]
        R = rotation_321(psi, theta, phi)
        if not self._R0_identity:
            R = self.R0 @ R
        w = y[9:12]
        W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        ub = self.u_body
        w_x_u = W @ ub                                                    # (3, nl)
        u = (y[0:3, None] + R @ ub) - self.pins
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
        g[3:] = (wrench[3:] - np.cross(w, self.inertia @ w)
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
        a = z[:3, None, :] - np.einsum("ijls,js->ils", Q, z[3:]) + kappa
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
        moment_G = _cross(arm, force)
        total_moment = moment_G.sum(1) + (couple.sum(1) if self.joint_moments else 0.0)
        out = np.concatenate([force.sum(1), total_moment])
        if links:
            return out, np.concatenate([force, couple, moment_G])
        return out

    def energy(self, y) -> np.ndarray:
        """Kinetic (payload and strut pieces) plus spring energy (J) for states (12, ns)."""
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

    def state_from_linear(self, q6, qdot6) -> np.ndarray:
        """A state ``y`` whose first-order coordinates are ``q6, qdot6`` (all 6 motions).

        Parameters
        ----------
        q6, qdot6 : ndarray, shape (6,)
            Small motions ``x, y, z, rx, ry, rz`` (space frame) and their rates.

        Returns
        -------
        ndarray, shape (12,)
        """
        return np.linalg.solve(self.linear_map(), np.concatenate([q6, qdot6]))


# ----------------------------------------------------------------------------------
# Per-process cache of models (workers rebuild the lambdified functions once)
# ----------------------------------------------------------------------------------

_CACHE: dict = {}


def _cached(manipulator: Manipulator, joint_moments: bool):
    key = (repr(manipulator.to_dict()), bool(joint_moments))
    entry = _CACHE.get(key)
    if entry is None:
        if len(_CACHE) > 8:
            _CACHE.clear()
        entry = (NonlinearModel(manipulator, joint_moments),
                 linearize(manipulator, joint_moments=joint_moments))
        _CACHE[key] = entry
    return entry


# ----------------------------------------------------------------------------------
# Run planning from the linear model
# ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunPlan:
    """Ramp, run length and fitting window of one validation point.

    Attributes
    ----------
    frequency_hz, ramp_time, duration : float
        Load frequency (Hz), ramp time t_r (s) and run length T (s).
    fit_periods : int
        Whole periods at the end of the run used for the steady-state fit.
    transient_bound : float
        Bound on the transient left in the fitting window, relative to each output's
        reference amplitude (the worst output), from the linear model.
    automatic : bool
        Whether t_r and T were chosen automatically.
    """

    frequency_hz: float
    ramp_time: float
    duration: float
    fit_periods: int
    transient_bound: float
    automatic: bool


def _state_space(linear: LinearModel):
    """``x' = A x + Bu w``, ``y = Cy x + Dy w`` with ``x = [q, q']``."""
    n = linear.n
    sol = np.linalg.solve(linear.M, np.hstack([linear.K, linear.C, linear.B]))
    MK, MC, MB = sol[:, :n], sol[:, n:2 * n], sol[:, 2 * n:]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-MK, -MC]])
    Bu = np.vstack([np.zeros((n, 6)), MB])
    Cy = np.hstack([linear.Wq - linear.Wa @ MK, linear.Wv - linear.Wa @ MC])
    Dy = linear.Wa @ MB
    return A, Bu, Cy, Dy


def _reference_states(linear: LinearModel, frequency_hz: float, j: int) -> np.ndarray:
    """Steady amplitude scale of each linear state ``[q, q']`` (translations and rotations
    grouped, rotations times the mean pin radius compared with translations)."""
    s = 2j * np.pi * frequency_hz
    X = np.abs(np.linalg.solve(s * s * linear.M + s * linear.C + linear.K,
                               linear.B[:, j].astype(complex)))
    ell = max(float(np.mean([np.linalg.norm(link.pin) for link in linear.manipulator.links])),
              1e-3)
    rot = np.array([c in _ROTATIONS for c in linear.coordinates])
    trans = max(X[~rot].max(initial=0.0), X[rot].max(initial=0.0) * ell)
    scale = np.where(rot, trans / ell, trans)
    scale = np.where(scale > 0, scale, 1.0)
    return np.concatenate([scale, abs(s) * scale])


def _reference_amplitudes(linear: LinearModel, frequency_hz: float, j: int) -> np.ndarray:
    """|H_ij| per output, floored at 1e-3 of the column's largest (moments over a length)."""
    H = np.abs(linear.transfer_matrix([frequency_hz]).H[0, :, j])
    length = max(float(np.mean(np.linalg.norm(
        [link.base_joint - linear.manipulator.reference_point
         for link in linear.manipulator.links], axis=1))), 1e-3)
    scale = np.array([1.0] * 3 + [length] * 3)
    floor = 1e-3 * (H / scale).max() * scale
    return np.maximum(H, np.where(floor > 0, floor, 1.0))


def _fit_basis(t: np.ndarray, frequency_hz: float, detrend: int,
               harmonics: int = 1) -> np.ndarray:
    """Columns ``cos, sin`` of the fundamental, ``1, s, s^2 ...`` (``s`` = time from the
    window centre over its length), then ``cos, sin`` of harmonics ``2 ... harmonics``."""
    w = 2 * np.pi * frequency_hz
    span = max(float(t[-1] - t[0]), 1e-300) if len(t) > 1 else 1.0
    s = (t - 0.5 * (t[0] + t[-1])) / span
    columns = [np.cos(w * t), np.sin(w * t)] + [s ** k for k in range(detrend + 1)]
    for k in range(2, harmonics + 1):
        columns += [np.cos(k * w * t), np.sin(k * w * t)]
    return np.stack(columns, axis=1)


def _modes(linear: LinearModel, input_index: int, states: bool = False):
    A, Bu, Cy, _ = _state_space(linear)
    lam, V = np.linalg.eig(A)
    beta = np.linalg.solve(V, Bu[:, input_index])
    return lam, beta, (V if states else Cy @ V)


def transient_bound(linear: LinearModel, frequency_hz: float, input_index: int,
                    ramp_time, delay, rejection=None, states: bool = False) -> np.ndarray:
    """Bound on the linear transient in each output at ``delay`` after the ramp.

    The ramp ``sin^2(pi t/(2 t_r)) sin(w t)`` is a sum of three sines, so each mode's
    response to it is known in closed form; the free response ``xi_k`` left at ``t_r``
    (the state minus the steady-state sine) then decays as ``exp(lambda_k tau)``.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
    input_index : int
        0-based payload input channel.
    ramp_time, delay : float or ndarray
        Ramp times t_r (s) and delays tau after t_r (s), broadcast together.
    rejection : ndarray, shape (2n,), optional
        Factor by which the steady-state fit suppresses each mode (default 1: the
        bound on the transient itself).
    states : bool
        Bound the transient in the linear state ``[q, q']`` instead of the outputs.

    Returns
    -------
    ndarray, shape (6, ...) or (2n, ...)
        ``sum_k |Cy v_k xi_k| exp(Re(lambda_k) tau) rejection_k`` per output (or with
        ``v_k`` per state), per unit input.
    """
    lam, beta, CV = _modes(linear, input_index, states)
    w = 2 * np.pi * frequency_hz
    tr = np.asarray(ramp_time, dtype=float)[..., None]
    tau = np.asarray(delay, dtype=float)[..., None]

    def sine_response(nu, t):
        # eta' = lam eta + sin(nu t), eta(0) = 0
        ep = (np.exp(1j * nu * t) - np.exp(lam * t)) / (1j * nu - lam)
        em = (np.exp(-1j * nu * t) - np.exp(lam * t)) / (-1j * nu - lam)
        return (ep - em) / 2j

    def sine_steady(nu, t):
        return (np.exp(1j * nu * t) / (1j * nu - lam)
                - np.exp(-1j * nu * t) / (-1j * nu - lam)) / 2j

    shift = np.pi / tr
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = (0.5 * sine_response(w, tr) - 0.25 * sine_response(w + shift, tr)
               - 0.25 * sine_response(w - shift, tr))
        xi = beta * (eta - sine_steady(w, tr))             # (..., 2n)
    xi = np.where(np.isfinite(xi), xi, np.inf)
    decay = np.exp(lam.real * tau)
    if rejection is not None:
        decay = decay * rejection
    terms = np.abs(CV * xi[..., None, :]) * decay[..., None, :]
    return np.moveaxis(terms.sum(-1), -1, 0)


def fit_rejection(linear: LinearModel, frequency_hz: float, fit_periods: int,
                  samples_per_period: int, detrend: int, harmonics: int = 1) -> np.ndarray:
    """How much of each free mode ``exp(lambda_k t)`` leaks into the fitted phasor.

    For a unit mode starting at the window, ``|p_cos| + |p_sin|`` of its least-squares
    coefficients in the basis of :func:`steady_state`; slow modes are suppressed by
    the whole-period window and (much more) by the polynomial detrending.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
        Excitation frequency (Hz).
    fit_periods, samples_per_period : int
        Fit window length (periods) and sampling.
    detrend : int
        Degree of the polynomial trend fitted with the sine.
    harmonics : int
        Highest harmonic fitted.

    Returns
    -------
    ndarray, shape (2n,)
    """
    lam, _, _ = _modes(linear, 0)
    n = fit_periods * samples_per_period
    t = np.arange(n) / (samples_per_period * frequency_hz)
    pinv = np.linalg.pinv(_fit_basis(t, frequency_hz, detrend, harmonics))
    coef = pinv[:2] @ np.exp(np.outer(t, lam))
    return np.abs(coef).sum(0)


def plan_run(linear: LinearModel, frequency_hz: float, input_index: int, *,
             accuracy: float = 1e-4, ramp_time=None, duration=None, fit_periods=None,
             samples_per_period: int = 32, detrend: int = 2, motion_accuracy: float = 1e-2,
             max_duration: float = 600.0) -> RunPlan:
    """Choose the ramp time t_r and run length T of one validation point.

    Automatic choice (when ``ramp_time``/``duration`` are None): for ramps of
    ``1 ... 10^4`` periods (log grid, capped by ``max_duration``) the fit window is
    started at the first whole period after which the linear transient bound
    (:func:`transient_bound`, times the fit's rejection :func:`fit_rejection`) is
    below ``accuracy`` times every output's reference amplitude, and the ramp with the
    shortest total ``T = window start + fit window`` is taken. The payload motion's
    transient is held below ``motion_accuracy`` of its steady amplitude as well: in
    the nonlinear model its product with the steady motion lands next to the load
    frequency (at ``f +- f_mode``), where no fit can separate it, so it bounds the
    leakage of the second-order terms into the fundamental (this is what keeps
    entries that vanish by symmetry 100 dB down at 1 kHz). If none reaches the
    accuracy within ``max_duration``, the one with the smallest bound at
    ``max_duration`` is used (``RunPlan.transient_bound`` says how far off it is: an
    undamped model can rely on its ramp only).

    The reference amplitude of output ``i`` is ``|H_ij|`` from the linear model,
    floored at ``1e-3`` of the column's largest entry (moments divided by the mean
    distance of the base joints from G), so that entries zero by symmetry do not ask
    for an endless run.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
    input_index : int
        0-based payload input channel.
    accuracy : float
        Target relative size of the transient left in the fitted phasor.
    ramp_time, duration : float, optional
        Override t_r and/or T (s); with only ``ramp_time`` the run length is still
        automatic, with only ``duration`` the ramp is.
    fit_periods : int, optional
        Whole periods fitted at the end (default 4, or fewer if a given ``duration``
        leaves less after the ramp).
    samples_per_period, detrend : int
        Fit sampling and polynomial degree (see :func:`steady_state`).
    motion_accuracy : float
        Target relative size of the transient left in the payload motion.
    max_duration : float
        Longest automatic run (s).

    Returns
    -------
    RunPlan
    """
    f = _positive(frequency_hz, "frequency_hz", allow_none=False)
    accuracy = _positive(accuracy, "accuracy", allow_none=False)
    motion_accuracy = _positive(motion_accuracy, "motion_accuracy", allow_none=False)
    ramp_time = _positive(ramp_time, "ramp_time")
    duration = _positive(duration, "duration")
    fit_periods = _positive(fit_periods, "fit_periods", integer=True)
    max_duration = _positive(max_duration, "max_duration", allow_none=False)
    if isinstance(detrend, bool) or not isinstance(detrend, (int, np.integer)) or not (
            0 <= detrend <= 4):
        raise ModelError(f"detrend: must be a whole number from 0 to 4, got {detrend!r}")
    period = 1.0 / f
    ref = _reference_amplitudes(linear, f, input_index)
    periods = fit_periods or 4
    if duration is not None and ramp_time is not None:
        if fit_periods is None:
            periods = max(1, min(4, int(math.floor((duration - ramp_time) * f + 1e-9))))
        if duration < ramp_time + periods * period * (1 - 1e-9):
            raise ModelError(f"duration: {duration!r} s leaves less than {periods} period(s) "
                             f"after the ramp (ramp_time = {ramp_time!r} s, f = {f!r} Hz)")
    window = periods * period
    rejection = fit_rejection(linear, f, periods, samples_per_period, detrend,
                              _HARMONICS if detrend else 1)

    ref_states = _reference_states(linear, f, input_index)

    def bound(tr, delay):
        axes = tuple(range(1, np.ndim(tr) + 1))
        outputs = (transient_bound(linear, f, input_index, tr, delay, rejection)
                   / np.expand_dims(ref, axes)).max(0)
        motion = (transient_bound(linear, f, input_index, tr, delay, states=True)
                  / np.expand_dims(ref_states, axes)).max(0)
        return np.maximum(outputs, motion * (accuracy / motion_accuracy))

    if ramp_time is not None and duration is not None:
        b = bound(np.array([ramp_time]), np.array([duration - window - ramp_time]))[0]
        return RunPlan(f, ramp_time, duration, periods, float(b), False)
    if ramp_time is not None:
        candidates = np.array([ramp_time])
    else:
        candidates = np.geomspace(1.0, 1e4, 41) * period
        candidates = candidates[candidates <= max(max_duration / 2, period)]
    if duration is not None:
        # given T: the ramp with the smallest bound at the start of the window
        delay = duration - window - candidates
        valid = delay >= 0
        if not valid.any():
            raise ModelError(f"duration: {duration!r} s is shorter than one ramp period plus "
                             f"the fit window ({periods} periods at {f!r} Hz)")
        b = np.where(valid, bound(candidates, np.maximum(delay, 0.0)), np.inf)
        k = int(np.argmin(b))
        return RunPlan(f, float(candidates[k]), duration, periods, float(b[k]), True)
    # window starts at whole periods n0 after the ramp's end (log-spaced delays)
    first = np.ceil(candidates * f - 1e-9)
    extra = np.unique(np.concatenate([[0], np.ceil(np.geomspace(1, max_duration * f, 300))]))
    starts = first[:, None] + extra[None, :]                      # in periods
    delays = starts * period - candidates[:, None]
    b = bound(candidates[:, None], delays)                        # (n_cand, n_delay)
    starts_s = starts * period
    ok = (b <= accuracy) & (starts_s + window <= max_duration)
    if ok.any():
        total = np.where(ok, starts_s + window, np.inf)
        k, m = np.unravel_index(int(np.argmin(total)), total.shape)
        return RunPlan(f, float(candidates[k]), float(starts_s[k, m] + window), periods,
                       float(b[k, m]), ramp_time is None)
    feasible = np.where(starts_s + window <= max_duration, b, np.inf)
    k, m = np.unravel_index(int(np.argmin(feasible)), feasible.shape)
    return RunPlan(f, float(candidates[k]), float(starts_s[k, m] + window), periods,
                   float(b[k, m]), ramp_time is None)


# ----------------------------------------------------------------------------------
# Steady-state extraction
# ----------------------------------------------------------------------------------

#: Harmonics fitted beside the fundamental when detrending (so that the harmonics a
#: nonlinearity makes cannot leak into the fundamental through the polynomial).
_HARMONICS = 4


def steady_state(t, signals, frequency_hz: float, detrend: int = 0, harmonics=None):
    """Least-squares fit of ``b cos(w t) + c sin(w t) + polynomial`` to each signal.

    Parameters
    ----------
    t : array_like, shape (ns,)
        Sample times (s). Use whole periods with uniform samples: then, with
        ``detrend=0``, the fit of ``a + b cos + c sin`` is exactly the DFT bin of the
        fundamental and harmonics below ``samples_per_period - 1`` do not leak in.
    signals : array_like, shape (..., ns)
    frequency_hz : float
    detrend : int
        Degree of the polynomial fitted beside the sine (0: a constant). A degree-2
        polynomial absorbs what is left of slow transients (modes well below the load
        frequency) over the window.
    harmonics : int, optional
        Highest harmonic fitted as well (cos and sin of ``2 w ... harmonics w``).
        Default: 4 when ``detrend > 0`` (a polynomial is not orthogonal to the
        harmonics, which would otherwise leak into the fundamental), else 1 (on whole
        uniformly sampled periods they are orthogonal anyway).

    Returns
    -------
    phasor : ndarray, complex, shape (...)
        ``c + i b``: the signal is ``poly + Im(phasor e^{i w t})``, so for a unit
        input ``sin(w t)`` the phasor is the transfer function value.
    offset : ndarray, shape (...)
        The polynomial at the window centre (the mean for ``detrend=0``).
    residual : ndarray, shape (...)
        RMS of what the fit leaves (harmonics, transient, noise).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(signals, dtype=float)
    if harmonics is None:
        harmonics = _HARMONICS if detrend else 1
    basis = _fit_basis(t, frequency_hz, int(detrend), int(harmonics))
    flat = y.reshape(-1, len(t)).T
    coef, *_ = np.linalg.lstsq(basis, flat, rcond=None)
    res = flat - basis @ coef
    shape = y.shape[:-1]
    phasor = (coef[1] + 1j * coef[0]).reshape(shape)
    return phasor, coef[2].reshape(shape), np.sqrt(np.mean(res ** 2, 0)).reshape(shape)


# ----------------------------------------------------------------------------------
# One run
# ----------------------------------------------------------------------------------

@dataclass
class Run:
    """One time-domain run: a ramped sine on one input channel.

    Attributes
    ----------
    plan : RunPlan
    input_index : int
        0-based payload input channel (``INPUTS``).
    amplitude : float
        Input amplitude (N or N m).
    H : ndarray, complex, shape (6,)
        Column ``input_index`` of H from the steady state (per unit input).
    offset, residual : ndarray, shape (6,)
        Mean and fit residual RMS of each output (absolute units).
    t, y, outputs : ndarray
        Samples of the fit window: times (ns,), states (12, ns), outputs (6, ns).
    nfev : int
        Right-hand-side evaluations.
    wall_time : float
        Seconds spent integrating.
    method : str
    """

    plan: RunPlan
    input_index: int
    amplitude: float
    H: np.ndarray
    offset: np.ndarray
    residual: np.ndarray
    t: np.ndarray
    y: np.ndarray
    outputs: np.ndarray
    nfev: int
    wall_time: float
    method: str


def _state_scales(model: NonlinearModel, linear: LinearModel, f: float, j: int,
                  amplitude: float) -> np.ndarray:
    """Expected amplitude of each state component (for the absolute tolerance)."""
    # (X per unit input times the amplitude actually used)
    s = 2j * np.pi * f
    Z = s * s * linear.M + s * linear.C + linear.K
    X = np.zeros(6, dtype=complex)
    X[[MOTIONS.index(c) for c in linear.coordinates]] = np.linalg.solve(
        Z, linear.B[:, j].astype(complex)) * amplitude
    ell = model.length
    trans = np.abs(X[:3]).max()
    rot = np.abs(X[3:]).max()
    trans, rot = max(trans, rot * ell), max(rot, trans / ell)
    if trans == 0:
        trans, rot = 1e-12, 1e-12 / ell
    w = 2 * np.pi * f
    return np.repeat([trans, rot, w * trans, w * rot], 3)


#: Pin motion (m) that the automatic input amplitude aims at: small enough that the
#: geometric nonlinearity changes H by far less than 1e-4 dB, large against round-off.
SMALL_MOTION = 1e-5


def automatic_amplitude(linear: LinearModel, frequency_hz: float, input_index: int) -> float:
    """Input amplitude (N or N m) giving a linear steady pin motion of SMALL_MOTION, at most 1.

    1 N (the paper's unit input) is deep in the linear range except near resonances,
    where 1 N m of torque on the Sec. 5.2 payload turns it by tens of mrad: there the
    time-domain H differs from the linear one by a genuine nonlinear 0.1 dB.

    Parameters
    ----------
    linear : LinearModel
    frequency_hz : float
        Excitation frequency (Hz).
    input_index : int
        0-based payload input (Fx, Fy, Fz, Tx, Ty, Tz).

    Returns
    -------
    float
    """
    s = 2j * np.pi * frequency_hz
    X = np.zeros(6, dtype=complex)
    X[[MOTIONS.index(c) for c in linear.coordinates]] = np.linalg.solve(
        s * s * linear.M + s * linear.C + linear.K, linear.B[:, input_index].astype(complex))
    pins = np.array([link.pin for link in linear.manipulator.links])
    motion = np.abs(X[:3] + np.cross(X[3:], pins)).max()
    return float(min(1.0, SMALL_MOTION / motion)) if motion > 0 else 1.0


def simulate(model: Manipulator, frequency_hz: float, input, *, amplitude=None,
             method: str = DEFAULT_METHOD, rtol: float = DEFAULT_RTOL, accuracy: float = 1e-4,
             ramp_time=None, duration=None, fit_periods=None, samples_per_period: int = 32,
             detrend: int = 2, joint_moments: bool = True, max_step=None) -> Run:
    """Integrate the nonlinear model under a ramped sine and extract the steady state.

    Parameters
    ----------
    model : Manipulator
    frequency_hz : float
        Load frequency (Hz).
    input : str or int
        Payload channel (body frame): ``Fx, Fy, Fz, Tx, Ty, Tz`` or 1-6.
    amplitude : float, optional
        Input amplitude (N or N m); H is per unit input. Default: the
        :func:`automatic_amplitude` (a 10 um pin motion, at most 1), which validates
        the linear model in its own range; give ``amplitude=1.0`` for the paper's unit
        input, or more to see the nonlinearity.
    method : str
        ``solve_ivp`` method.
    rtol : float
        Relative tolerance (1e-9 as in the paper); absolute tolerances are ``rtol``
        times the expected amplitude of each state.
    accuracy, ramp_time, duration, fit_periods
        See :func:`plan_run`.
    samples_per_period : int
        Uniform samples per period in the fit window (>= 4).
    detrend : int
        Polynomial degree fitted beside the sine (:func:`steady_state`).
    joint_moments : bool
        See :class:`NonlinearModel`.
    max_step : float, optional
        Default ``1 / (10 f)`` (Sec. 5.1).

    Returns
    -------
    Run
    """
    f = _positive(frequency_hz, "frequency_hz", allow_none=False)
    amplitude = _positive(amplitude, "amplitude")
    rtol = _positive(rtol, "rtol", allow_none=False)
    samples_per_period = _positive(samples_per_period, "samples_per_period", integer=True,
                                   allow_none=False)
    if samples_per_period < 4:
        raise ModelError(f"samples_per_period: must be >= 4, got {samples_per_period}")
    if not isinstance(method, str):
        raise ModelError(f"method: must be a solve_ivp method name, got {method!r}")
    (j,) = _parse_channels(input, INPUTS, "input")
    nonlinear, linear = _cached(model, joint_moments)
    if amplitude is None:
        amplitude = automatic_amplitude(linear, f, j)
    plan = plan_run(linear, f, j, accuracy=accuracy, ramp_time=ramp_time, duration=duration,
                    fit_periods=fit_periods, samples_per_period=samples_per_period,
                    detrend=detrend)
    w, tr = 2 * np.pi * f, plan.ramp_time
    unit = np.zeros(6)
    unit[j] = amplitude

    def forcing(t):
        if t < tr:
            return unit * (math.sin(math.pi * t / (2 * tr)) ** 2 * math.sin(w * t))
        return unit * math.sin(w * t)

    T = plan.duration
    n_samples = plan.fit_periods * samples_per_period
    t_eval = T - plan.fit_periods / f + np.arange(n_samples) / (samples_per_period * f)
    atol = rtol * _state_scales(nonlinear, linear, f, j, amplitude)
    start = time.perf_counter()
    sol = solve_ivp(nonlinear.rhs, (0.0, T), np.zeros(12), method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol, max_step=max_step or 1.0 / (10 * f),
                    args=(forcing,))
    wall = time.perf_counter() - start
    if not sol.success:
        raise ModelError(f"integration failed at {f!r} Hz, input {INPUTS[j]}: {sol.message}")
    wrench = unit[:, None] * ramped_sine(sol.t, f, tr)[None, :]
    out = nonlinear.outputs(sol.y, wrench)
    phasor, offset, residual = steady_state(sol.t, out, f, detrend)
    return Run(plan=plan, input_index=j, amplitude=amplitude, H=phasor / amplitude,
               offset=offset, residual=residual, t=sol.t, y=sol.y, outputs=out,
               nfev=int(sol.nfev), wall_time=wall, method=method)


def _run_task(task: dict) -> dict:
    """Worker entry point (module level, picklable): one (frequency, input) run."""
    run = simulate(task["model"], task["frequency_hz"], task["input"] + 1, **task["options"])
    return {"key": task["key"], "H": run.H, "ramp_time": run.plan.ramp_time,
            "duration": run.plan.duration, "transient_bound": run.plan.transient_bound,
            "nfev": run.nfev, "wall_time": run.wall_time, "residual": run.residual}


# ----------------------------------------------------------------------------------
# Sweeps
# ----------------------------------------------------------------------------------

def _db(x: np.ndarray) -> np.ndarray:
    return magnitude_db(x)


@dataclass
class ValidationResult:
    """Time-domain H entries beside the linear ones.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_f,)
    inputs, outputs : list of int
        0-based columns run and rows reported.
    H_time : ndarray, complex, shape (n_f, 6, 6)
        Time-domain H; NaN where not computed (other columns, or an interrupted sweep).
    H_linear : ndarray, complex, shape (n_f, 6, 6)
    computed : ndarray of bool, shape (n_f, 6)
        Which (frequency, input) runs finished.
    complete : bool
        False if the sweep was interrupted (Ctrl-C): only the finished points are in.
    info : dict
        Per run ``(i_f, input)``: ramp time, duration, transient bound, nfev, wall time.
    label : str
    linear : LinearModel
    """

    frequency_hz: np.ndarray
    inputs: list
    outputs: list
    H_time: np.ndarray
    H_linear: np.ndarray
    computed: np.ndarray
    complete: bool
    info: dict = field(default_factory=dict)
    label: str = ""
    linear: LinearModel | None = None

    def entries(self) -> list:
        """The paper's H_ij names of the reported entries (``"H11"``...)."""
        return [f"H{i + 1}{j + 1}" for j in self.inputs for i in self.outputs]

    def difference_db(self) -> np.ndarray:
        """Time-domain minus linear magnitude (dB), shape (n_f, 6, 6); NaN if not run."""
        return _db(self.H_time) - _db(self.H_linear)

    def records(self, entries=None) -> list:
        """``[{entry, frequency_hz, time_db, linear_db}]`` of the finished points.

        Parameters
        ----------
        entries : sequence of str, optional
            ``"H11"``-style names (default: every reported entry).
        """
        names = self.entries() if entries is None else list(entries)
        out = []
        for name in names:
            i, j = _parse_entry(name)
            for k, f in enumerate(self.frequency_hz):
                if not self.computed[k, j]:
                    continue
                out.append({"entry": f"H{i + 1}{j + 1}", "frequency_hz": float(f),
                            "time_db": float(_db(self.H_time[k, i, j])),
                            "linear_db": float(_db(self.H_linear[k, i, j]))})
        return out

    def plot(self, entries=None, n_points: int = 400):
        """Linear |H| curves (dB against Hz, log axis) with time-domain markers.

        Parameters
        ----------
        entries : sequence of str, optional
            ``"H11"``-style names (default: every reported entry).
        n_points : int
            Points of each linear curve.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plot import plot_transfer_matrix

        names = self.entries() if entries is None else list(entries)
        pairs = [_parse_entry(name) for name in names]
        f = self.frequency_hz
        curves = self.linear.transfer_matrix(np.geomspace(f.min() / 2, f.max() * 2, n_points))
        markers = [{"entry": (i + 1, j + 1), "frequency_hz": f[self.computed[:, j]],
                    "db": _db(self.H_time[self.computed[:, j], i, j]), "label": "time domain"}
                   for i, j in pairs]
        return plot_transfer_matrix(
            [curves], entries=[(i + 1, j + 1) for i, j in pairs], labels=["linear"],
            markers=markers, title=self.label + ("" if self.complete else " (incomplete)"))


def _parse_entry(name) -> tuple:
    """``"H15"`` -> (0, 4); (i, j) 1-based tuples are accepted too."""
    if isinstance(name, tuple) and len(name) == 2:
        i, j = name
    elif isinstance(name, str) and len(name) == 3 and name[0] == "H" and name[1:].isdigit():
        i, j = int(name[1]), int(name[2])
    else:
        raise ModelError(f"entries: unknown entry {name!r}; valid: H11 ... H66")
    if not (1 <= i <= 6 and 1 <= j <= 6):
        raise ModelError(f"entries: unknown entry {name!r}; valid: H11 ... H66")
    return int(i) - 1, int(j) - 1


class _Progress:
    """A plain-text progress bar with ETA on stderr (weighted by expected cost)."""

    def __init__(self, total_cost: float, n: int, enabled: bool, stream=None):
        self.total, self.n, self.enabled = total_cost, n, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.done_cost, self.done = 0.0, 0

    def update(self, cost: float):
        self.done += 1
        self.done_cost += cost
        self.show()

    def show(self, final: str = ""):
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        frac = self.done_cost / self.total if self.total else 1.0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        width = 30
        bar = "#" * int(round(width * frac)) + "-" * (width - int(round(width * frac)))
        eta_text = _clock(eta) if math.isfinite(eta) else "?"
        self.stream.write(f"\rvalidate [{bar}] {self.done}/{self.n} points  "
                          f"elapsed {_clock(elapsed)}  ETA {eta_text} {final}")
        if final or self.done == self.n:
            self.stream.write("\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 60}:{s % 60:02d}"


def validate(model: Manipulator, frequencies_hz, inputs, outputs=None, executor=None, *,
             amplitude=None, method: str = DEFAULT_METHOD, rtol: float = DEFAULT_RTOL,
             accuracy: float = 1e-4, ramp_time=None, duration=None, fit_periods=None,
             samples_per_period: int = 32, detrend: int = 2, joint_moments: bool = True,
             progress: bool = True, max_workers=None) -> ValidationResult:
    """Time-domain validation of the transfer matrix at discrete frequencies.

    Every (frequency, input) pair is an independent run of :func:`simulate`; all six
    outputs come from each run.

    Parameters
    ----------
    model : Manipulator
    frequencies_hz : array_like
        Frequencies (Hz), > 0.
    inputs : str, int or sequence
        Payload channels (body frame): ``Fx, Fy, Fz, Tx, Ty, Tz`` or 1-6.
    outputs : sequence, optional
        Base channels to report (``Fx ... Mz`` or 1-6); default all six.
    executor : concurrent.futures.Executor, dask Client, "serial" or None
        Where the runs execute. None: a local ``ProcessPoolExecutor`` on all cores
        (``max_workers``), shut down afterwards. Any object with ``submit(fn, arg)``
        returning futures with ``done()``/``result()`` works (a dask
        ``Client.get_executor()`` or the ``Client`` itself); ``"serial"`` runs in this
        process. Results do not depend on the executor.
    amplitude, method, rtol, accuracy, ramp_time, duration, fit_periods,
    samples_per_period, detrend, joint_moments
        See :func:`simulate` and :func:`plan_run`.
    progress : bool
        Show a progress bar with ETA on stderr.
    max_workers : int, optional
        Size of the default pool (default: all cores).

    Returns
    -------
    ValidationResult
        On Ctrl-C (KeyboardInterrupt) the finished points are kept and the result is
        marked ``complete=False``.
    """
    if not isinstance(model, Manipulator):
        raise ModelError(f"model: must be a Manipulator, got {model!r}")
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or not np.all(f > 0):
        raise ModelError(f"frequencies_hz: must be finite frequencies > 0 Hz, got "
                         f"{np.asarray(frequencies_hz).tolist()!r}")
    cols = _parse_channels(inputs, INPUTS, "inputs")
    rows = _parse_channels(outputs, OUTPUTS, "outputs")
    options = dict(amplitude=amplitude, method=method, rtol=rtol, accuracy=accuracy,
                   ramp_time=ramp_time, duration=duration, fit_periods=fit_periods,
                   samples_per_period=samples_per_period, detrend=detrend,
                   joint_moments=joint_moments)
    linear = linearize(model, joint_moments=joint_moments)
    # check the options once here, so that a bad value fails before any work is sent
    plans = {}
    for k, fk in enumerate(f):
        for j in cols:
            plans[k, j] = plan_run(linear, fk, j, accuracy=accuracy, ramp_time=ramp_time,
                                   duration=duration, fit_periods=fit_periods,
                                   samples_per_period=samples_per_period, detrend=detrend)
    _positive(amplitude, "amplitude")
    tasks = [{"key": (k, j), "model": model, "frequency_hz": float(f[k]), "input": j,
              "options": options} for k in range(len(f)) for j in cols]
    # expected cost ~ number of steps: T * max(10 f, rate of the fastest mode)
    f_top = float(linear.natural_frequencies().max())
    cost = {t["key"]: plans[t["key"]].duration * max(10 * t["frequency_hz"], 20 * f_top)
            for t in tasks}
    H_time = np.full((len(f), 6, 6), np.nan + 0j)
    computed = np.zeros((len(f), 6), dtype=bool)
    info: dict = {}
    bar = _Progress(sum(cost.values()), len(tasks), bool(progress))
    bar.show()

    def collect(result):
        k, j = result["key"]
        H_time[k, :, j] = result["H"]
        computed[k, j] = True
        info[(k, j)] = {name: result[name] for name in
                        ("ramp_time", "duration", "transient_bound", "nfev", "wall_time")}
        bar.update(cost[(k, j)])

    complete = True
    own_pool = None
    if executor is None:
        own_pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=max_workers or os.cpu_count() or 1)
        executor = own_pool
    elif hasattr(executor, "get_executor") and hasattr(executor, "scheduler_info"):
        executor = executor.get_executor()  # a dask.distributed Client
    futures = []
    try:
        if executor == "serial":
            for task in tasks:
                collect(_run_task(task))
        else:
            # submit the expensive runs first so the pool ends evenly
            order = sorted(tasks, key=lambda t: -cost[t["key"]])
            futures = [executor.submit(_run_task, task) for task in order]
            pending = list(futures)
            while pending:
                if all(isinstance(x, concurrent.futures.Future) for x in pending):
                    done, _ = concurrent.futures.wait(
                        pending, timeout=0.5, return_when=concurrent.futures.FIRST_COMPLETED)
                else:
                    time.sleep(0.05)
                    done = [x for x in pending if x.done()]
                for x in done:
                    collect(x.result())
                pending = [x for x in pending if x not in done]
    except KeyboardInterrupt:
        complete = False
        for x in futures:
            if x.done() and not x.cancelled():
                try:
                    result = x.result()
                except Exception:  # a worker hit by the same Ctrl-C
                    continue
                if not computed[result["key"]]:
                    collect(result)
            else:
                x.cancel()
        bar.show("(interrupted)")
    finally:
        if own_pool is not None:
            if complete:
                own_pool.shutdown(wait=True)
            else:
                processes = list((getattr(own_pool, "_processes", None) or {}).values())
                own_pool.shutdown(wait=False, cancel_futures=True)
                for process in processes:
                    process.terminate()
    H_linear = linear.transfer_matrix(f).H
    return ValidationResult(frequency_hz=f, inputs=cols, outputs=rows, H_time=H_time,
                            H_linear=H_linear, computed=computed, complete=complete,
                            info=info, label=model.name, linear=linear)


def validation_records(model_or_result, frequencies_hz=None, entries=None, **kwargs) -> list:
    """The ``validation`` list of ``bode.json``: ``[{entry, frequency_hz, time_db, linear_db}]``.

    Parameters
    ----------
    model_or_result : Manipulator or ValidationResult
        A finished (possibly interrupted) result, or a model to validate now.
    frequencies_hz : array_like, optional
        Frequencies (Hz) when a model is given (e.g. ``np.geomspace(1, 1000, N)``).
    entries : sequence of str, optional
        ``"H11"``-style names; with a model, the runs cover their input columns
        (default: the diagonal).
    **kwargs
        Passed to :func:`validate` (executor, progress, ...).

    Returns
    -------
    list of dict
        Only finished points; ``validate(...).complete`` says whether all are there.
    """
    if isinstance(model_or_result, ValidationResult):
        return model_or_result.records(entries)
    if frequencies_hz is None:
        raise ModelError("frequencies_hz: required when a model is given")
    names = entries if entries is not None else [f"H{i}{i}" for i in range(1, 7)]
    pairs = [_parse_entry(e) for e in names]
    result = validate(model_or_result, frequencies_hz, sorted({j + 1 for _, j in pairs}),
                      outputs=sorted({i + 1 for i, _ in pairs}), **kwargs)
    return result.records([f"H{i + 1}{j + 1}" for i, j in pairs])


__all__ = [
    "DEFAULT_METHOD",
    "DEFAULT_RTOL",
    "NonlinearModel",
    "Run",
    "RunPlan",
    "ValidationResult",
    "SMALL_MOTION",
    "automatic_amplitude",
    "euler_basis",
    "fit_rejection",
    "plan_run",
    "ramped_sine",
    "rotation_321_batch",
    "simulate",
    "steady_state",
    "transient_bound",
    "validate",
    "validation_records",
]
