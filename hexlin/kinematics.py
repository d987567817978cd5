"""Small-rotation and 3-2-1 Tait-Bryan kinematics, skew matrices and joint frames.

Every function takes vectors along axis 0 with any trailing batch axes, so one
implementation serves a single vector and a batch of them.
"""

from __future__ import annotations

import numpy as np


def skew(w) -> np.ndarray:
    """``[w x]``, the cross-product matrix, for ``w`` of shape (3, ...): result (3, 3, ...).

    Parameters
    ----------
    w : array_like, shape (3, ...)

    Returns
    -------
    ndarray
    """
    w = np.asarray(w, dtype=float)
    z = np.zeros_like(w[0])
    return np.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def cross(a, b) -> np.ndarray:
    """Cross product along axis 0, broadcasting the trailing axes (faster than np.cross).

    Parameters
    ----------
    a, b : array_like, shape (3, ...)

    Returns
    -------
    ndarray
    """
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def transport(r) -> np.ndarray:
    """The rigid-body transport of small motions and, transposed, of wrenches (6 x 6).

    For two points of one rigid body, ``b = c + r``: ``[u_b, theta] = T [u_c, theta]``
    (``u_b = u_c + theta x r``) with ``T = [[I, -[r x]], [0, I]]``, and the transpose
    moves a wrench the other way, ``[f, m_c] = T^T [f, m_b]`` (``m_c = m_b + r x f``:
    ``T^T = [[I, 0], [[r x], I]]``). hexlin's only such map: structures move their
    motions to G with it, sources their wrenches to the payload CM, the isolator its
    joint loads to G.

    Parameters
    ----------
    r : array_like, shape (3, ...)
        From the point c to the point b (m).

    Returns
    -------
    ndarray, shape (6, 6, ...)

    Examples
    --------
    >>> import numpy as np
    >>> from hexlin.kinematics import transport
    >>> T = transport([1.0, 0.0, 0.0])
    >>> (T @ [0, 0, 0, 0, 0, 1.0]).tolist()   # a turn about z moves b = c + x along y
    [0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    """
    r = np.asarray(r, dtype=float)
    T = np.zeros((6, 6) + r.shape[1:])
    T[range(6), range(6)] = 1.0
    T[:3, 3:] = -skew(r)
    return T


def rotation_321(alpha) -> np.ndarray:
    """Rotation matrix of 3-2-1 Tait-Bryan angles ``(psi, theta, phi)`` (paper's R-hat).

    ``R = Rz(psi) @ Ry(theta) @ Rx(phi)``; maps body-frame components to the space frame.

    Parameters
    ----------
    alpha : array_like, shape (3, ...)
        Yaw (about z), pitch (about y) and roll (about x), rad.

    Returns
    -------
    ndarray, shape (3, 3, ...)
    """
    cA, cB, cC = np.cos(np.asarray(alpha, dtype=float))
    sA, sB, sC = np.sin(np.asarray(alpha, dtype=float))
    return np.array([
        [cA * cB, cA * sB * sC - sA * cC, cA * sB * cC + sA * sC],
        [sA * cB, sA * sB * sC + cA * cC, sA * sB * cC - cA * sC],
        [-sB, cB * sC, cB * cC]])


def rotation_321_change(alpha) -> np.ndarray:
    """``rotation_321(alpha) - E`` without cancellation for small angles.

    The diagonal uses ``cos x - 1 = -2 sin^2(x / 2)``, so every entry has the relative
    accuracy of its own (small) value: a pin displacement ``(R - E) u^b`` of a few
    micrometres on a strut a metre long is then exact to round-off of itself, where
    ``R u^b - P_0`` loses ``|P_0| / |u|`` of it.

    Parameters
    ----------
    alpha : array_like, shape (3, ...)
        Yaw (about z), pitch (about y) and roll (about x), rad.

    Returns
    -------
    ndarray, shape (3, 3, ...)
    """
    alpha = np.asarray(alpha, dtype=float)
    cA, cB, cC = np.cos(alpha)
    sA, sB, sC = np.sin(alpha)
    vA, vB, vC = -2.0 * np.sin(0.5 * alpha) ** 2      # cos - 1
    return np.array([
        [vA * cB + vB, cA * sB * sC - sA * cC, cA * sB * cC + sA * sC],
        [sA * cB, sA * sB * sC + vA * cC + vC, sA * sB * cC - cA * sC],
        [-sB, cB * sC, vB * cC + vC]])


def euler_basis(alpha) -> np.ndarray:
    """The paper's ``B(alpha)`` with ``omega^b = B alpha'`` (3-2-1 Tait-Bryan).

    Parameters
    ----------
    alpha : array_like, shape (3, ...)

    Returns
    -------
    ndarray, shape (3, 3, ...)
    """
    _, theta, phi = alpha
    cB, sB, cC, sC = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    z, o = np.zeros_like(theta), np.ones_like(theta)
    return np.array([[-sB, z, o], [cB * sC, cC, z], [cB * cC, -sC, z]])


def angle_rates(alpha, omega) -> np.ndarray:
    """``alpha' = B(alpha)^-1 omega^b`` in closed form (singular at theta = +-pi/2).

    Parameters
    ----------
    alpha, omega : array_like, shape (3, ...)
        Angles and body-frame angular velocity.

    Returns
    -------
    ndarray, shape (3, ...)
    """
    _, theta, phi = alpha
    cC, sC = np.cos(phi), np.sin(phi)
    psi_dot = (sC * omega[1] + cC * omega[2]) / np.cos(theta)
    return np.array([psi_dot, cC * omega[1] - sC * omega[2],
                     omega[0] + np.sin(theta) * psi_dot])


def joint_frame(direction) -> np.ndarray:
    """The joint frame ``[n, a, b]`` (columns) of a strut with direction ``n``.

    ``a = unit(n x z)`` (``unit(n x x)`` for a strut along z), ``b = n x a``.

    Parameters
    ----------
    direction : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    n = np.asarray(direction, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.cross(n, [0.0, 0.0, 1.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(n, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    return np.column_stack([n, a, np.cross(n, a)])
