"""Spinning rotors (reaction wheels) carried by the payload.

A rotor spins at a constant speed relative to the payload (the wheel's speed loop holds
it) about an axis fixed in the payload body frame. Without ``mass``/``bearing`` it is
rigid in the payload: the payload's mass and inertia include it and it only adds its
angular momentum ``h = J_p Omega axis``. With them it is a separate body on a bearing
stiffness in every direction except the spin (radial, axial, rocking), centred at
``position``; the payload is then the housing, and its mass and inertia exclude the
rotor's.

Examples
--------
>>> from hexlin.description.rotors import Rotor
>>> rotor = Rotor(name="RW1", polar_inertia=0.05, axis=[0, 0, 2], speed_rpm=3000.0)
>>> rotor.axis.tolist(), round(rotor.speed_rad_s, 3)
([0.0, 0.0, 1.0], 314.159)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ModelError, shown
from .validate import known_keys
from .validate import number as _number
from .validate import vector as _vector

#: Keys of a ``[[rotors]]`` table.
ROTOR_KEYS = ("name", "polar_inertia", "axis", "speed_rpm", "transverse_inertia",
              "position", "mass", "bearing", "bearing_damping", "free_spin")
#: Directions of a rotor's bearing (stiffness N/m, N/m, N m/rad; damping N s/m, N m s/rad).
BEARING_KEYS = ("radial", "axial", "rocking")

#: Longest rotor name (it becomes part of coordinate and signal names).
MAX_ROTOR_NAME = 40


def _bearing(value, where: str, required: bool) -> tuple | None:
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise ModelError(f"{where}: must be a table with {', '.join(BEARING_KEYS)}, got "
                         f"{shown(value)}")
    known_keys(value, BEARING_KEYS, where, what="bearing direction")
    if required:
        for key in BEARING_KEYS:
            if key not in value:
                raise ModelError(f"{where}.{key}: missing (a bearing needs radial, axial "
                                 "and rocking stiffness)")
    return tuple(_number(value.get(key, 0.0), f"{where}.{key}", strict=required)
                 for key in BEARING_KEYS)


@dataclass(frozen=True, eq=False)
class Rotor:
    """A rotor spinning about an axis fixed in the payload.

    Parameters
    ----------
    name : str
        Label (``RW1``): letters, digits and ``_``.
    polar_inertia : float
        ``J_p``, moment of inertia about the spin axis (kg m^2), > 0.
    axis : array_like
        Spin axis in the payload body frame; normalised here. A positive speed is a
        right-handed spin about it.
    speed_rpm : float
        Speed relative to the payload at which the model is linearised (rpm).
    transverse_inertia : float, optional
        Moment of inertia about a transverse axis through the rotor's CM (kg m^2);
        required with ``mass``. The principal moments ``(J_p, I_t, I_t)`` must satisfy
        the triangle inequality ``J_p <= 2 I_t``.
    position : array_like, optional
        Rotor CM (and bearing centre) in the body frame, relative to the payload CM (m).
    mass : float, optional
        Rotor mass (kg): with ``bearing`` the rotor is its own body.
    bearing : mapping or tuple, optional
        ``{radial, axial, rocking}`` stiffness (N/m, N/m, N m/rad), each > 0.
    bearing_damping : mapping or tuple, optional
        ``{radial, axial, rocking}`` viscous damping (N s/m, N s/m, N m s/rad), >= 0.
    free_spin : bool
        Leave the rotation about the axis free (no speed loop): a frictionless wheel
        whose absolute spin rate about its axis stays ``speed_rpm`` (nothing can torque
        an axisymmetric rotor about its axis), so the payload no longer drags the
        rotor's polar inertia about the axis (:func:`carried_inertia`). Default false:
        the speed loop holds the speed relative to the payload, and the rotor turns
        with the payload about the axis.
    """

    name: str
    polar_inertia: float
    axis: Any = (0.0, 0.0, 1.0)
    speed_rpm: float = 0.0
    transverse_inertia: float | None = None
    position: Any = (0.0, 0.0, 0.0)
    mass: float | None = None
    bearing: Any = None
    bearing_damping: Any = None
    free_spin: bool = False

    def __post_init__(self):
        name = self.name
        if not (isinstance(name, str) and 0 < len(name) <= MAX_ROTOR_NAME
                and all(c.isalnum() or c == "_" for c in name) and name.isascii()):
            raise ModelError(f"rotors.name: must be 1-{MAX_ROTOR_NAME} letters, digits or _, "
                             f"got {shown(name)}")
        where = f"rotors.{name}"
        set_ = object.__setattr__
        set_(self, "polar_inertia", _number(self.polar_inertia, f"{where}.polar_inertia",
                                            strict=True))
        axis = _vector(self.axis, f"{where}.axis")
        norm = float(np.linalg.norm(axis))
        if not (math.isfinite(norm) and norm > 1e-12):
            raise ModelError(f"{where}.axis: must be a nonzero vector, got {axis.tolist()}")
        set_(self, "axis", axis / norm)
        set_(self, "speed_rpm", _number(self.speed_rpm, f"{where}.speed_rpm", minimum=None))
        set_(self, "position", _vector(self.position, f"{where}.position"))
        if self.transverse_inertia is not None:
            it = _number(self.transverse_inertia, f"{where}.transverse_inertia", strict=True)
            set_(self, "transverse_inertia", it)
            if self.polar_inertia > 2 * it * (1 + 1e-12):
                raise ModelError(
                    f"{where}.polar_inertia: {self.polar_inertia:g} kg m^2 exceeds twice the "
                    f"transverse_inertia ({it:g}): the principal moments of a rigid body "
                    "satisfy the triangle inequality J_p <= 2 I_t")
        if not isinstance(self.free_spin, bool):
            raise ModelError(f"{where}.free_spin: must be true or false, got "
                             f"{shown(self.free_spin)}")
        if isinstance(self.bearing, tuple) and len(self.bearing) == 3:
            self_bearing = dict(zip(BEARING_KEYS, self.bearing))
        else:
            self_bearing = self.bearing
        damping = self.bearing_damping
        if isinstance(damping, tuple) and len(damping) == 3:
            damping = dict(zip(BEARING_KEYS, damping))
        bearing = _bearing(self_bearing, f"{where}.bearing", True)
        set_(self, "bearing", bearing)
        if (self.mass is None) != (bearing is None):
            missing = "bearing" if bearing is None else "mass"
            raise ModelError(f"{where}.{missing}: missing (a rotor on its bearings needs both "
                             "mass and bearing; without them it is rigid in the payload)")
        if self.mass is not None:
            set_(self, "mass", _number(self.mass, f"{where}.mass", strict=True))
            if self.transverse_inertia is None:
                raise ModelError(f"{where}.transverse_inertia: missing (required with mass)")
        if damping is not None and bearing is None:
            raise ModelError(f"{where}.bearing_damping: needs a bearing (and mass)")
        set_(self, "bearing_damping", _bearing(damping, f"{where}.bearing_damping", False)
             if damping is not None else (None if bearing is None else (0.0, 0.0, 0.0)))

    @property
    def on_bearings(self) -> bool:
        """Whether the rotor is its own body on a bearing (else rigid in the payload)."""
        return self.bearing is not None

    @property
    def speed_rad_s(self) -> float:
        """Spin speed relative to the payload (rad/s)."""
        return self.speed_rpm * math.pi / 30.0

    @property
    def angular_momentum(self) -> np.ndarray:
        """``h = J_p Omega axis`` in the payload body frame (N m s)."""
        return self.polar_inertia * self.speed_rad_s * self.axis

    def transverse_axes(self) -> np.ndarray:
        """Two body-frame unit vectors ``e1, e2`` with ``e1 x e2 = axis`` (rows).

        ``e1`` is the body axis least aligned with the spin axis, made orthogonal to it,
        so the pair depends only on the axis.
        """
        a = self.axis
        seed = np.eye(3)[int(np.argmin(np.abs(a)))]
        e1 = seed - a * (a @ seed)
        e1 /= np.linalg.norm(e1)
        return np.array([e1, np.cross(a, e1)])

    def at_speed(self, rpm: float) -> Rotor:
        """The same rotor at another speed.

        Parameters
        ----------
        rpm : float
            Speed relative to the payload (rpm).

        Returns
        -------
        Rotor
        """
        return dataclasses.replace(self, speed_rpm=rpm)

    def to_dict(self) -> dict:
        """The rotor as plain data (a ``[[rotors]]`` table)."""
        data = {"name": self.name, "polar_inertia": self.polar_inertia,
                "axis": self.axis.tolist(), "speed_rpm": self.speed_rpm}
        if self.transverse_inertia is not None:
            data["transverse_inertia"] = self.transverse_inertia
        if np.any(self.position != 0):
            data["position"] = self.position.tolist()
        if self.on_bearings:
            data["mass"] = self.mass
            data["bearing"] = dict(zip(BEARING_KEYS, self.bearing))
            data["bearing_damping"] = dict(zip(BEARING_KEYS, self.bearing_damping))
        if self.free_spin:
            data["free_spin"] = True
        return data

    def __eq__(self, other):
        return type(other) is type(self) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(self.to_dict()))


def rotors_from_dicts(entries) -> tuple:
    """Build rotors from ``[[rotors]]`` tables, each field validated with its index.

    Parameters
    ----------
    entries : list of mapping
        The tables (keys :data:`ROTOR_KEYS`).

    Returns
    -------
    tuple of Rotor
    """
    if not isinstance(entries, list):
        raise ModelError(f"rotors: must be an array of tables ([[rotors]]), got {shown(entries)}")
    rotors = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise ModelError(f"rotors[{i}]: must be a table, got {shown(entry)}")
        known_keys(entry, ROTOR_KEYS, f"rotors[{i}]", what="rotor field")
        for key in ("name", "polar_inertia"):
            if key not in entry:
                raise ModelError(f"rotors[{i}].{key}: missing (required rotor field)")
        rotors.append(Rotor(**entry))
    return tuple(rotors)


def check_rotors(rotors, payload) -> tuple:
    """Validate the rotors of a model against each other and the payload.

    Names are unique; a rigid rotor's polar inertia fits in the payload's inertia about
    the spin axis (the payload includes it: ``J_p <= axis^T I axis``).

    Parameters
    ----------
    rotors : iterable of Rotor
    payload : hexlin.description.model.Payload

    Returns
    -------
    tuple of Rotor
    """
    if isinstance(rotors, (str, bytes, Mapping)):
        raise ModelError(f"rotors: must be a sequence of Rotor, got {shown(rotors)}")
    rotors = tuple(rotors)
    names = set()
    for i, rotor in enumerate(rotors):
        if not isinstance(rotor, Rotor):
            raise ModelError(f"rotors[{i}]: must be a Rotor, got {shown(rotor)}")
        if rotor.name in names:
            raise ModelError(f"rotors.name: {rotor.name!r} is used twice; names must be "
                             "unique")
        names.add(rotor.name)
        if not rotor.on_bearings:
            about = float(rotor.axis @ payload.inertia @ rotor.axis)
            if rotor.polar_inertia > about * (1 + 1e-12):
                raise ModelError(
                    f"rotors.{rotor.name}.polar_inertia: {rotor.polar_inertia:g} kg m^2 "
                    f"exceeds the payload's inertia about the spin axis ({about:g}), which "
                    "includes a rigid rotor; give mass and bearing for a separate rotor")
    carried_inertia(rotors, payload.inertia)
    return rotors


def carried_inertia(rotors, inertia) -> np.ndarray:
    """The payload's inertia without the polar inertia of its free-spinning rigid rotors.

    A rigid rotor is part of the payload's ``inertia``. With its speed loop it turns with
    the payload about its axis, so all of it is carried. With ``free_spin`` nothing
    torques it about its axis: its spin momentum ``J_p Omega`` is constant, it is carried
    in the transverse rotations only, and ``J_p a a^T`` leaves the payload's inertia (the
    gyroscopic term, ``-[h x]`` with ``h = J_p Omega a``, is the same in both cases).

    Parameters
    ----------
    rotors : sequence of Rotor
    inertia : array_like, shape (3, 3)
        The payload's inertia about its CM (body frame), rigid rotors included.

    Returns
    -------
    ndarray, shape (3, 3)
        Body frame.

    Raises
    ------
    ModelError
        If what is left is not positive definite (the rotors' polar inertia is not
        smaller than the payload's inertia about their axes).
    """
    carried = np.array(inertia, dtype=float)
    free = [r for r in rotors if r.free_spin and not r.on_bearings]
    for rotor in free:
        carried = carried - rotor.polar_inertia * np.outer(rotor.axis, rotor.axis)
    if free and not np.linalg.eigvalsh(carried).min() > 1e-12 * np.abs(inertia).max():
        names = ", ".join(r.name for r in free)
        raise ModelError(
            f"rotors.{free[0].name}.free_spin: the payload's inertia without the polar "
            f"inertia of its free-spinning rigid rotors ({names}) is not positive definite; "
            "the payload's inertia must exceed it about every spin axis")
    return carried


__all__ = ["BEARING_KEYS", "ROTOR_KEYS", "Rotor", "carried_inertia", "check_rotors",
           "rotors_from_dicts"]
