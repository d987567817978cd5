"""The radially symmetric hexapod of Sec. 4.4 and the paper's models as presets.

Conventions (checked against Table 4, see ``docs/paper_notes.rst``): bipod ``b = 0, 1, 2``
has azimuth ``psi_b = 2 pi b / 3``; its two links ``s = +1, -1`` have unit direction
(pin towards base) ``Rz(psi_b) Rx(gamma - pi) Rz(pi/2 + s beta/2) e_x`` and pins at
``Rz(psi_b + s phi_t/2) [0, r_t, 0] + [0, 0, cm_below]``. The paper prints
``psi_i = (i - 1) pi/3`` per link, which does not give a cubic Hexapod 1; its linear
dynamics happen to be the same (3-fold symmetry), its drawings are not.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import ModelError, ModelWarning, shown
from . import PRESETS
from .validate import number as _number
from .model import Link, Manipulator, Payload, Strut

#: Table 2 struts (Sec. 2.3), used by every preset.
TABLE2_STRUT = Strut(L=0.3, k=5.0e3, c=7.2, eta_t=0.7, m_t=0.6, I_t=2.5e-3,
                     eta_b=0.2, m_b=0.4, I_b=1.9e-3)

#: The payload of Sec. 5.2 (mass of Table 2, principal inertia of Sec. 5.2).
SEC52_PAYLOAD = Payload(mass=25.0, inertia=[0.7608, 0.7608, 0.48])

#: Table 3 geometries (with L = 0.3 m from Table 2 and the CM 30 mm below the pins).
TABLE3 = {
    "hexapod1": dict(r_t=0.245, beta=math.pi / 2, gamma=math.atan(math.sqrt(2.0)), phi_t=0.0),
    "hexapod2": dict(r_t=0.245, beta=math.pi / 2, gamma=math.pi / 2, phi_t=0.0),
    "hexapod3": dict(r_t=0.245, beta=2 * math.pi / 5, gamma=3 * math.pi / 5, phi_t=math.pi / 6),
}



def layout(beta, gamma, phi_t):
    """Unit pin azimuth vectors ``a`` and strut directions ``n`` of the six links, batched.

    Link ``i = 2 b + j`` (bipod ``b``, sign ``s = +1, -1`` for ``j = 0, 1``) has
    ``n = Rz(psi_b) Rx(gamma - pi) Rz(pi/2 + s beta/2) e_x`` and
    ``a = Rz(psi_b + s phi_t/2) e_y``, written out in closed form.

    Parameters
    ----------
    beta, gamma, phi_t : array_like, shape (N,)
        Hexapod angles of Sec. 4.4 (rad), one per design.

    Returns
    -------
    a, n : ndarray, shape (N, 6, 3)
    """
    beta, gamma, phi_t = (np.asarray(x, dtype=float) for x in (beta, gamma, phi_t))
    N = beta.shape[0]
    a = np.zeros((N, 6, 3))
    n = np.zeros((N, 6, 3))
    cb, sb = np.cos(beta / 2), np.sin(beta / 2)
    cg, sg = np.cos(gamma), np.sin(gamma)
    for b in range(3):
        psi = 2 * math.pi * b / 3
        cp, sp_ = math.cos(psi), math.sin(psi)
        for j, sign in enumerate((1.0, -1.0)):
            i = 2 * b + j
            # Rz(psi) Rx(gamma - pi) Rz(pi/2 + s beta/2) e_x
            x, y, z = -sign * sb, -cb * cg, -cb * sg
            n[:, i, 0], n[:, i, 1], n[:, i, 2] = cp * x - sp_ * y, sp_ * x + cp * y, z
            angle = psi + sign * phi_t / 2
            a[:, i, 0], a[:, i, 1] = -np.sin(angle), np.cos(angle)
    return a, n


#: :func:`resolve_lengths_batch` status codes: resolved; no real root; a root but not a
#: positive one; three lengths given that disagree.
RESOLVED, NO_ROOT, NOT_POSITIVE, INCONSISTENT = 0, 1, 2, 3


def resolve_lengths_batch(beta, gamma, phi_t, L=None, r_t=None, r_b=None):
    """:func:`resolve_lengths` of N designs at once (any two of ``L, r_t, r_b``).

    Parameters
    ----------
    beta, gamma, phi_t : array_like, shape (N,)
        Hexapod angles (rad).
    L, r_t, r_b : ndarray, shape (N,), optional
        The given lengths (m); ``(L, r_t)``, ``(r_t, r_b)``, ``(L, r_b)`` or all three.

    Returns
    -------
    L, r_t, r_b : ndarray, shape (N,)
        The completed lengths (``r_b`` computed from ``L`` and ``r_t``); unspecified
        where ``status`` is not :data:`RESOLVED`.
    status : ndarray of int, shape (N,)
        :data:`RESOLVED`, :data:`NO_ROOT`, :data:`NOT_POSITIVE` or :data:`INCONSISTENT`.
    a, n : ndarray, shape (N, 6, 3)
        The :func:`layout`.
    """
    a, n = layout(beta, gamma, phi_t)
    a0, nxy = a[:, 0, :2], n[:, 0, :2]
    status = np.zeros(a.shape[0], int)
    given = sum(x is not None for x in (L, r_t, r_b))
    with np.errstate(invalid="ignore", divide="ignore"):
        if r_b is not None and r_t is not None and L is None:  # |r_t a + L n_xy| = r_b
            A2 = np.einsum("ij,ij->i", nxy, nxy)
            A1 = 2 * r_t * np.einsum("ij,ij->i", a0, nxy)
            A0 = r_t ** 2 - r_b ** 2
            disc = A1 * A1 - 4 * A2 * A0
            L = (-A1 + np.sqrt(np.where(disc >= 0, disc, 0.0))) / (2 * np.where(A2 > 0, A2, 1))
            status[~(L > 0)] = NOT_POSITIVE
            status[~((A2 > 0) & (disc >= 0))] = NO_ROOT
        elif r_b is not None and L is not None and r_t is None:
            A1 = 2 * L * np.einsum("ij,ij->i", a0, nxy)
            A0 = L ** 2 * np.einsum("ij,ij->i", nxy, nxy) - r_b ** 2
            disc = A1 * A1 - 4 * A0
            r_t = (-A1 + np.sqrt(np.where(disc >= 0, disc, 0.0))) / 2
            status[~(r_t > 0)] = NOT_POSITIVE
            status[~(disc >= 0)] = NO_ROOT
        radius = np.linalg.norm(r_t[:, None] * a0 + L[:, None] * nxy, axis=1)
        if given == 3:
            agree = np.abs(radius - r_b) <= 1e-9 * np.maximum(np.abs(radius), np.abs(r_b))
            status[~agree] = INCONSISTENT
    return L, r_t, radius, status, a, n


def resolve_lengths(beta: float, gamma: float, phi_t: float, *, L=None, r_t=None, r_b=None):
    """Complete ``(L, r_t, r_b)`` from any two of them (Fig. 9: any two suffice).

    The batch of one of :func:`resolve_lengths_batch`, with a message for a failure.

    Parameters
    ----------
    beta, gamma, phi_t : float
        Hexapod angles of Sec. 4.4 (rad).
    L, r_t, r_b : float, optional
        Strut length, pin radius and base-joint radius (m); give two.

    Returns
    -------
    tuple of float
        ``(L, r_t, r_b)``; ``r_b`` is the base-joint radius about the z axis.
    """
    given = {k: v for k, v in (("L", L), ("r_t", r_t), ("r_b", r_b)) if v is not None}
    for key, value in given.items():
        given[key] = _number(value, f"hexapod.{key}", strict=True)
    if len(given) < 2:
        raise ModelError("hexapod: give two of L, r_t, r_b (got "
                         + (", ".join(given) or "none") + ")")
    one = {k: np.array([v]) for k, v in given.items()}
    L, r_t, radius, status, _, _ = resolve_lengths_batch([beta], [gamma], [phi_t], **one)
    L, r_t, radius, status = float(L[0]), float(r_t[0]), float(radius[0]), int(status[0])
    what = "a top radius r_t" if "L" in given else "a strut length L"
    if status == NO_ROOT:
        raise ModelError(f"hexapod: no geometry with these values gives {what}")
    if status == NOT_POSITIVE:
        raise ModelError(f"hexapod: no geometry with these values gives a positive {what}")
    if status == INCONSISTENT:
        raise ModelError(f"hexapod.r_b: {shown(given['r_b'])} is inconsistent with L = "
                         f"{shown(L)} and "
                         f"r_t = {shown(r_t)}, which give r_b = {shown(radius)}; give only two "
                         f"of them")
    return L, r_t, radius


def hexapod_links(strut: Strut, *, beta: float, gamma: float, phi_t: float = 0.0,
                  cm_below: float = 0.0, L=None, r_t=None, r_b=None,
                  bc: str = "pin-slider") -> tuple:
    """The six links of a radially symmetric hexapod (Sec. 4.4).

    Parameters
    ----------
    strut : Strut
        Strut properties; its ``L`` is used when only one of ``r_t``, ``r_b`` is given,
        and replaced by the resolved length otherwise.
    beta : float
        Planar angle between the two links of a bipod (rad).
    gamma : float
        Angle between a bipod's plane and the top platform (rad).
    phi_t : float
        Angular separation of a bipod's two pins in the top plane (rad).
    cm_below : float
        Height of the pin plane above the payload CM (m).
    L, r_t, r_b : float, optional
        Strut length, pin radius, base-joint radius: any two of them.
    bc : str
        Boundary condition of every link.

    Returns
    -------
    tuple of Link
    """
    beta = _number(beta, "hexapod.beta", minimum=None)
    gamma = _number(gamma, "hexapod.gamma", minimum=None)
    phi_t = _number(phi_t, "hexapod.phi_t", minimum=None)
    cm_below = _number(cm_below, "hexapod.cm_below", minimum=None)
    for name, value in (("beta", beta), ("gamma", gamma), ("phi_t", phi_t)):
        if abs(value) > 2 * math.pi:
            warnings.warn(f"hexapod.{name}: {value:g} rad is more than 2 pi; angles are in "
                          f"radians ({value:g} deg would be {math.radians(value):.6g} rad)",
                          ModelWarning, stacklevel=2)
    if L is None and (r_t is None or r_b is None):
        L = strut.L
    L, r_t, _ = resolve_lengths(beta, gamma, phi_t, L=L, r_t=r_t, r_b=r_b)
    strut = Strut.from_dict({"L": L}, strut)
    pins, n = hexapod_geometry([beta], [gamma], [phi_t], [cm_below], np.array([r_t]))
    return tuple(Link(pin=pins[0, i], direction=n[0, i], strut=strut, bc=bc) for i in range(6))


def hexapod_geometry(beta, gamma, phi_t, cm_below, r_t, layout_an=None):
    """Pins and strut directions of N radially symmetric hexapods (Sec. 4.4), batched.

    Parameters
    ----------
    beta, gamma, phi_t, cm_below : array_like, shape (N,)
        Angles (rad) and height of the pin plane above the payload CM (m).
    r_t : ndarray, shape (N,)
        Pin radius (m), e.g. of :func:`resolve_lengths_batch`.
    layout_an : tuple of ndarray, optional
        ``(a, n)`` of :func:`layout` if already computed for these angles.

    Returns
    -------
    pins, directions : ndarray, shape (N, 6, 3)
    """
    a, n = layout(beta, gamma, phi_t) if layout_an is None else layout_an
    pins = np.asarray(r_t, dtype=float)[:, None, None] * a
    pins[:, :, 2] += np.asarray(cm_below, dtype=float)[:, None]
    return pins, n


#: How closely links regenerated from recovered Sec. 4.4 parameters must match (m, and unit
#: directions): round-off of the angles' recovery, far below any physical difference.
_SAME_GEOMETRY = 1e-12


def hexapod_parameters(links) -> dict | None:
    """The Sec. 4.4 parameters that generate these links, or None if they are not a hexapod.

    The links must be six, in :func:`hexapod_links`' order, with one strut; the parameters
    ``r_t, beta, gamma, phi_t, cm_below`` are recovered from the first link (the strut
    length is the strut's ``L``) and accepted only if :func:`hexapod_links` then gives every
    pin and direction back within 1e-12. The paper's hexapods give their Table 3 values
    exactly.

    Parameters
    ----------
    links : sequence of Link

    Returns
    -------
    dict or None
        ``{"r_t", "beta", "gamma", "phi_t", "cm_below"}`` (m, rad).
    """
    links = tuple(links)
    if len(links) != 6 or any(link.strut != links[0].strut for link in links):
        return None
    strut = links[0].strut
    pin, n = links[0].pin, links[0].direction
    cm_below = float(pin[2])
    r_t = float(np.hypot(pin[0], pin[1]))
    if not r_t > 0:
        return None
    # pin azimuth a_0 = Rz(phi_t / 2) y; direction n_0 = Rx(gamma - pi) Rz(pi/2 + beta/2) x
    # = (-sin(beta/2), -cos(beta/2) cos(gamma), -cos(beta/2) sin(gamma))
    phi_t = 2.0 * math.atan2(-pin[0], pin[1])
    half = math.atan2(-n[0], math.hypot(n[1], n[2]))
    gamma = math.atan2(-n[2], -n[1])
    recovered = {"r_t": r_t, "beta": 2.0 * half, "gamma": gamma, "phi_t": phi_t,
                 "cm_below": cm_below}
    exact = [dict(TABLE3[name], cm_below=cm_below) for name in TABLE3]
    for candidate in (*exact, recovered):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                again = hexapod_links(strut, L=strut.L, bc=links[0].bc, **candidate)
        except ModelError:
            continue
        if all(np.abs(a.pin - b.pin).max() <= _SAME_GEOMETRY * max(r_t, 1.0)
               and np.abs(a.direction - b.direction).max() <= _SAME_GEOMETRY
               for a, b in zip(again, links)):
            return {key: float(candidate[key]) for key in recovered}
    return None


def bipod_links(strut: Strut, angle: float = math.pi / 2, bc: str = "pin-pin") -> tuple:
    """The planar bipod of Sec. 2.3 in the x-z plane, both pins at the payload CM.

    Link 1 points down-left, link 2 down-right, ``angle`` apart (symmetric about -z).

    Parameters
    ----------
    strut : Strut
        Both links' strut.
    angle : float
        Planar angle between the struts (rad); pi/2 in the paper.
    bc : str
        Boundary condition of both links.

    Returns
    -------
    tuple of Link
    """
    half = _number(angle, "bipod.angle", strict=True) / 2
    return (Link(pin=[0, 0, 0], direction=[-math.sin(half), 0, -math.cos(half)], strut=strut,
                 bc=bc),
            Link(pin=[0, 0, 0], direction=[math.sin(half), 0, -math.cos(half)], strut=strut,
                 bc=bc))


#: The motions a planar bipod in the x-z plane cannot resist.
PLANAR_BIPOD_LOCKS = ("y", "rx", "ry", "rz")


def preset(name: str) -> Manipulator:
    """One of the paper's models by name.

    Parameters
    ----------
    name : str
        ``hexapod1`` (cubic), ``hexapod2`` (conic), ``hexapod3`` (general): Table 3 with
        the Table 2 struts, the Sec. 5.2 payload and pin-slider links; ``bipod``: the
        Table 2 pin-pin bipod of Sec. 2.3 (point-mass payload: rotations and out-of-plane
        translation locked).

    Returns
    -------
    Manipulator
    """
    if name in TABLE3:
        links = hexapod_links(TABLE2_STRUT, cm_below=0.03, bc="pin-slider", **TABLE3[name])
        return Manipulator(payload=SEC52_PAYLOAD, links=links, name=name)
    if name == "bipod":
        return Manipulator(payload=SEC52_PAYLOAD, links=bipod_links(TABLE2_STRUT),
                           locked=PLANAR_BIPOD_LOCKS, name=name)
    raise ModelError(f"model: unknown preset {shown(name)}; valid presets: {', '.join(PRESETS)} "
                     "or a path to a .toml file")
