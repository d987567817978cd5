"""Rotors in the nonlinear equations (issue 23): gyrostats and rotors on their bearings.

A rigid rotor adds its momentum to the payload's Euler equation (a gyrostat,
:func:`rotor_momentum`); a rotor on its bearings is a body of its own with twelve more
states (:class:`BearingRotor`), carried by :class:`~hexlin.timedomain.NonlinearModel`
in both back ends (the compiled one: ``bearing_rotor`` of :mod:`hexlin.symbolic._kernels`,
the same equations one state at a time).
"""

from __future__ import annotations

import numpy as np

from ..description.model import Manipulator
from ..errors import ModelError
from ..kinematics import cross


def rotor_momentum(manipulator: Manipulator, bearings: bool = False) -> np.ndarray:
    """Angular momentum ``h`` of the rigid rotors relative to the payload (body frame).

    Each rotor turns at constant speed relative to the payload (its speed loop), so ``h``
    is constant in the body frame and Euler's equation of the payload (whose inertia
    includes the rotors) becomes ``I w' = tau - w x (I w + h)``: a gyrostat, whose
    ``R (I w + h)`` and ``w . I w / 2`` a free payload conserves.

    Parameters
    ----------
    manipulator : Manipulator
    bearings : bool
        Leave out the rotors on their bearings (bodies of their own,
        :class:`NonlinearModel`); otherwise they are refused.

    Returns
    -------
    ndarray, shape (3,)

    Raises
    ------
    ModelError
        For a rotor on its bearings, unless ``bearings``.
    """
    h = np.zeros(3)
    for rotor in manipulator.rotors:
        if rotor.on_bearings and bearings:
            continue
        if rotor.on_bearings:
            raise ModelError(f"rotors.{rotor.name}.bearing: the compliant-joint time domain "
                             "carries rigid rotors only (no mass/bearing); check a rotor on "
                             "its bearings in the compliant linear model or with ideal joints")
        h = h + rotor.angular_momentum
    return h


class BearingRotor:
    """A rotor on its bearings in the nonlinear equations: its CM ``r`` and spin axis
    ``a`` (space frame), at constant speed ``Omega`` relative to the housing.

    States (12, after the payload's): CM displacement from rest, its rate, the change of
    the axis from rest ``a - a0`` and its rate. The bearing deforms by
    ``delta = R^T (r - x_p - R p)`` (housing frame) and tilts by ``beta = a_b x R^T a``;
    its springs and dashpots act on the deformation and its rate seen in the housing
    (radial, axial; rocking). A symmetric rotor's transverse Euler equation
    ``I_t a x a'' + J_p s a' = T_perp`` (``s = a . omega_p + Omega``: the speed loop) gives
    ``a''``; its axial one gives the motor torque ``tau = J_p s' - T . a``, whose reaction
    ``-tau a`` loads the housing (its ``J_p b b^T omega_p'`` part joins the payload's mass).
    With ``free_spin`` there is no motor: the bearing passes no torque about the axis, the
    absolute spin rate stays ``s = Omega`` and the housing carries ``-T_perp`` alone.

    Parameters
    ----------
    rotor : hexlin.description.rotors.Rotor
        A rotor on its bearings.
    R0 : ndarray, shape (3, 3)
        The payload's rest orientation.
    """

    def __init__(self, rotor, R0):
        self.mass, self.transverse, self.polar = (rotor.mass, rotor.transverse_inertia,
                                                  rotor.polar_inertia)
        self.speed = rotor.speed_rad_s
        self.free_spin = rotor.free_spin
        self.p = np.asarray(rotor.position, float)                       # body frame
        self.axis = np.asarray(rotor.axis, float)                        # body frame
        self.rest_cm = R0 @ self.p                                       # from the CM
        self.a0 = R0 @ self.axis
        self.across = R0 @ rotor.transverse_axes().T   # space-frame e1, e2 (rocking axes)
        a = self.axis
        kr, ka, self.kt = rotor.bearing
        cr, ca, self.ct = rotor.bearing_damping
        across = np.eye(3) - np.outer(a, a)
        self.K = kr * across + ka * np.outer(a, a)
        self.C = cr * across + ca * np.outer(a, a)

    def state_from_linear(self, q, qdot) -> np.ndarray:
        """The rotor's twelve states whose first-order motions are the linear model's.

        The linear coordinates (:data:`hexlin.engines.rotors.ROTOR_COORDINATES`) are the
        CM's translation (space frame) and the small rotations about the transverse axes
        ``e1, e2``; a rotation ``theta = E q_rocking`` turns the axis by ``theta x a0``.

        Parameters
        ----------
        q, qdot : ndarray, shape (5,)
            The rotor's linear coordinates and their rates.

        Returns
        -------
        ndarray, shape (12,)
            CM displacement, its rate, the change of the axis and its rate.
        """
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        return np.concatenate([q[:3], qdot[:3], np.cross(self.across @ q[3:5], self.a0),
                               np.cross(self.across @ qdot[3:5], self.a0)])

    def terms(self, y, j, R):
        """The wrench on the payload, the spin axis and the rotor's accelerations.

        Parameters
        ----------
        y : ndarray, shape (n_states, ns)
            States of the model (the payload's twelve first).
        j : int
            Index of this rotor's first state in ``y``.
        R : ndarray, shape (3, 3, ns)
            The payload's attitude.

        Returns
        -------
        tuple of ndarray
            The wrench on the payload (space force, body torque; (6, ns)), the spin axis
            in the body frame (3, ns) and the rotor's ``[r'', a'']`` (6, ns).
        """
        d, dv, w = y[0:3], y[6:9], y[9:12]
        rv, a, av = y[j + 3:j + 6], self.a0[:, None] + y[j + 6:j + 9], y[j + 9:j + 12]
        ws = np.einsum("ijs,js->is", R, w)                                 # space
        ps = np.einsum("ijs,j->is", R, self.p)
        delta = y[j:j + 3] + self.rest_cm[:, None] - d - ps
        delta_v = rv - dv - cross(ws, ps)
        dh = np.einsum("jis,js->is", R, delta)                              # housing frame
        dh_v = np.einsum("jis,js->is", R, delta_v) - cross(w, dh)
        force = -np.einsum("ijs,js->is", R, self.K @ dh + self.C @ dh_v)   # on the rotor
        ah = np.einsum("jis,js->is", R, a)
        ah_v = np.einsum("jis,js->is", R, av) - cross(w, ah)
        beta, beta_v = cross(self.axis[:, None], ah), cross(self.axis[:, None], ah_v)
        torque = -np.einsum("ijs,js->is", R, self.kt * beta + self.ct * beta_v)
        along = np.sum(torque * a, 0)
        s = self.speed if self.free_spin else np.sum(a * ws, 0) + self.speed
        X = (torque - along * a - self.polar * s * av) / self.transverse   # a x a''
        a_dd = cross(X, a) - np.sum(av * av, 0) * a
        if self.free_spin:  # no speed loop: the bearing passes no torque about the axis
            reaction = -cross(ps, force) - (torque - along * a)
            body = np.einsum("jis,js->is", R, reaction)
            return np.concatenate([-force, body]), ah, np.concatenate([force / self.mass, a_dd])
        # the housing: -force at R p, -torque, and the speed loop's -tau a with
        # tau = J_p (a' . omega_p + b . omega_p') - T . a (the omega_p' part: mass)
        reaction = -cross(ps, force) - torque
        tau_known = self.polar * np.sum(av * ws, 0) - along
        body = np.einsum("jis,js->is", R, reaction) - tau_known * ah
        return np.concatenate([-force, body]), ah, np.concatenate([force / self.mass, a_dd])
