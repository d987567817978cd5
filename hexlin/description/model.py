"""What the user describes: payload, struts, links and the manipulator.

Everything here is plain validated data in SI units (m, kg, N, s, rad). The space
frame has its origin at the payload centre of mass (CM) at rest and z pointing away
from the base. Nothing in this module knows about equations of motion.

Examples
--------
>>> from hexlin.description.model import Payload, Strut, Link, Manipulator
>>> strut = Strut(L=0.3, k=5e3, c=7.2, eta_t=0.7, m_t=0.6, I_t=2.5e-3,
...               eta_b=0.2, m_b=0.4, I_b=1.9e-3)
>>> strut.m_s
1.0
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..conventions import BOUNDARY_CONDITIONS, MOTIONS
from ..errors import ModelError, ModelWarning, shown
from ..kinematics import rotation_321
from .joints import JointStiffness, joint_from_dict
from .rotors import check_rotors
from .validate import STRUT_FIELDS, known_keys, strut_value
from .validate import number as _number
from .validate import vector as _vector

#: Longest model name (it goes into plots, reports and file headers).
MAX_NAME_LENGTH = 200


#: How far from 1 the norm of a direction may be for it to count as normalised already (a
#: few units of round-off of the norm of a normalised 3-vector).
_UNIT_NORM_TOLERANCE = 8 * np.finfo(float).eps


def _prefixed(prefix: str, error: ModelError) -> ModelError:
    return ModelError(f"{prefix}{error}")


class _ValueEquality:
    """Equality and hashing by value (the plain-data form), for classes holding arrays."""

    def __eq__(self, other):
        return type(other) is type(self) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(self.to_dict()))


@dataclass(frozen=True)
class Strut:
    """One strut: two rigid pieces joined by an axial spring ``k`` and dashpot ``c``.

    Parameters
    ----------
    L : float
        Nominal length, pin to base joint (m).
    k, c : float
        Axial stiffness (N/m) and viscous damping (N s/m).
    eta_t, eta_b : float
        CM positions of the top and bottom pieces, as fractions of ``L`` measured
        from the BASE joint (in [0, 1]).
    m_t, m_b : float
        Masses of the top piece (moves with the pin) and bottom piece (kg).
    I_t, I_b : float
        Transverse moments of inertia of each piece about its own CM (kg m^2). The
        spin inertia about the strut axis is neglected.
    """

    L: float
    k: float
    c: float = 0.0
    eta_t: float = 0.5
    m_t: float = 0.0
    I_t: float = 0.0
    eta_b: float = 0.5
    m_b: float = 0.0
    I_b: float = 0.0

    def __post_init__(self):
        for name in STRUT_FIELDS:
            object.__setattr__(self, name, strut_value(getattr(self, name), name))

    @property
    def m_s(self) -> float:
        """Total strut mass ``m_t + m_b`` (kg)."""
        return self.m_t + self.m_b

    @property
    def eta_s(self) -> float:
        """CM position of the whole strut as a fraction of L from the base (Sec. 4.3)."""
        return (self.eta_t * self.m_t + self.eta_b * self.m_b) / self.m_s if self.m_s else 0.0

    @property
    def is_massless(self) -> bool:
        """True when both pieces have zero mass and inertia."""
        return self.m_t == self.m_b == self.I_t == self.I_b == 0.0

    def massless(self) -> Strut:
        """The same strut with m_t = m_b = I_t = I_b = 0."""
        return dataclasses.replace(self, m_t=0.0, I_t=0.0, m_b=0.0, I_b=0.0)

    def to_dict(self) -> dict:
        """The strut as a plain dict of its Table 2 fields."""
        return {name: getattr(self, name) for name in STRUT_FIELDS}

    @classmethod
    def from_dict(cls, data: Mapping, defaults: Strut | None = None) -> Strut:
        """Build a strut from a mapping, taking missing fields from ``defaults``.

        Parameters
        ----------
        data : mapping
            Some of the Table 2 fields (:data:`STRUT_FIELDS`); other keys are an error.
        defaults : Strut, optional
            Values of the fields not in ``data``. Without it ``L`` and ``k`` must be
            given and the other fields take the constructor defaults.

        Returns
        -------
        Strut
        """
        if not isinstance(data, Mapping):
            raise ModelError(f"strut: must be a table of strut properties, got {shown(data)}")
        known_keys(data, STRUT_FIELDS, "strut", what="strut property")
        merged = defaults.to_dict() if defaults is not None else {}
        merged.update(data)
        missing = [name for name in ("L", "k") if name not in merged]
        if missing:
            raise ModelError(f"strut.{missing[0]}: missing (required strut property)")
        return cls(**merged)


@dataclass(frozen=True, eq=False)
class Payload(_ValueEquality):
    """The isolated equipment: a rigid body.

    Parameters
    ----------
    mass : float
        Mass m_p (kg), > 0.
    inertia : array_like
        Inertia tensor about the CM in the body frame (kg m^2): three principal
        moments or a full symmetric 3x3 matrix; must be positive definite.
    orientation : array_like, optional
        3-2-1 Tait-Bryan angles (psi, theta, phi) of the body frame at rest (rad).
    """

    mass: float
    inertia: Any
    orientation: Any = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "mass", _number(self.mass, "payload.mass", strict=True))
        inertia = self.inertia
        if isinstance(inertia, (list, tuple, np.ndarray)) and len(inertia) == 3 and all(
                np.ndim(row) == 0 for row in inertia):
            matrix = np.diag(_vector(inertia, "payload.inertia"))
        elif isinstance(inertia, (list, tuple, np.ndarray)) and len(inertia) == 3:
            matrix = np.array([_vector(row, f"payload.inertia[{i}]")
                               for i, row in enumerate(inertia)])
        else:
            raise ModelError("payload.inertia: must be 3 principal moments or a 3x3 list, "
                             f"got {shown(inertia)}")
        if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=1e-15 * np.abs(matrix).max()):
            raise ModelError(f"payload.inertia: must be symmetric, got {matrix.tolist()}")
        eigenvalues = np.linalg.eigvalsh(matrix)
        if not eigenvalues.min() > 0:
            raise ModelError("payload.inertia: must be positive definite, got principal "
                             f"moments {eigenvalues.tolist()}")
        object.__setattr__(self, "inertia", matrix)
        object.__setattr__(self, "orientation",
                           tuple(_vector(self.orientation, "payload.orientation")))

    @property
    def rotation(self) -> np.ndarray:
        """R-hat at rest: body-frame components to space-frame components."""
        return rotation_321(self.orientation)

    @property
    def inertia_space(self) -> np.ndarray:
        """Inertia tensor about the CM in space-frame components, R I R^T."""
        r = self.rotation
        return r @ self.inertia @ r.T

    def to_dict(self) -> dict:
        """The payload as plain data."""
        return {"mass": self.mass, "inertia": self.inertia.tolist(),
                "orientation": list(self.orientation)}


@dataclass(frozen=True, eq=False)
class Link(_ValueEquality):
    """One link of the manipulator.

    Parameters
    ----------
    pin : array_like
        Top (pin) joint at rest, space frame, relative to the payload CM (m).
    direction : array_like
        Direction from the pin towards the base joint; normalised here.
    strut : Strut
        The strut properties of this link.
    bc : str
        ``"pin-slider"`` or ``"pin-pin"``.
    joint : hexlin.description.joints.JointStiffness, optional
        A compliant base joint (stiffness in the joint frame) instead of the ideal one
        of ``bc`` (planar for pin-slider, spherical for pin-pin).
    top_joint : hexlin.description.joints.JointStiffness, optional
        A compliant top joint instead of the ideal universal joint.
    """

    pin: Any
    direction: Any
    strut: Strut
    bc: str = "pin-slider"
    joint: Any = None
    top_joint: Any = None

    def __post_init__(self):
        object.__setattr__(self, "pin", _vector(self.pin, "pin"))
        direction = _vector(self.direction, "direction")
        norm = float(np.linalg.norm(direction))
        if not (math.isfinite(norm) and norm > 1e-12) and np.abs(direction).max() > 0:
            # huge (or tiny) components: scale first so that the norm cannot overflow
            direction = direction / np.abs(direction).max()
            norm = float(np.linalg.norm(direction))
        if not norm > 1e-12:
            raise ModelError(f"direction: must be a nonzero vector, got {direction.tolist()}")
        # normalise once: a direction that is already a unit vector to round-off is kept
        # bit for bit, so that copies (with_bc, massless, dataclasses.replace) are equal
        if abs(norm - 1.0) > _UNIT_NORM_TOLERANCE:
            direction = direction / norm
        object.__setattr__(self, "direction", direction)
        if not isinstance(self.strut, Strut):
            raise ModelError(f"strut: must be a Strut, got {shown(self.strut)}")
        if self.bc not in BOUNDARY_CONDITIONS:
            raise ModelError(f"bc: must be one of {', '.join(BOUNDARY_CONDITIONS)}, "
                             f"got {shown(self.bc)}")
        for name in ("joint", "top_joint"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, JointStiffness):
                raise ModelError(f"{name}: must be a JointStiffness or None, got {shown(value)}")

    @property
    def points_away_from_base(self) -> bool:
        """Whether the strut runs upwards (+z) from its pin: the base joint lies above the
        pin, on the payload's side, which is what angles in degrees usually produce."""
        return bool(self.direction[2] > 1e-9)

    @property
    def base_joint(self) -> np.ndarray:
        """Base joint position at rest, ``pin + L * direction`` (space frame, m)."""
        return self.pin + self.strut.L * self.direction

    def to_dict(self) -> dict:
        """The link as plain data (strut fully resolved)."""
        data = {"pin": self.pin.tolist(), "direction": self.direction.tolist(), "bc": self.bc,
                "strut": self.strut.to_dict()}
        for name in ("joint", "top_joint"):
            if getattr(self, name) is not None:
                data[name] = getattr(self, name).to_dict()
        return data


@dataclass(frozen=True, eq=False)
class Manipulator(_ValueEquality):
    """A payload on any number of links: the model every analysis takes.

    Parameters
    ----------
    payload : Payload
    links : sequence of Link
    reference_point : array_like, optional
        Point G about which base moments are reported (space frame, m). Default:
        the centroid of the base joints.
    locked : sequence of str, optional
        Payload motions held fixed by an external guide, from
        ``x, y, z, rx, ry, rz`` (small motions in the space frame). The planar bipod
        locks ``y, rx, ry, rz``. Reactions of a lock do not reach the base outputs.
    name : str, optional
        A label used in reports and plots.
    rotors : sequence of hexlin.description.rotors.Rotor, optional
        Spinning rotors (reaction wheels) in the payload, each at its ``speed_rpm``.
    """

    payload: Payload
    links: tuple
    reference_point: Any = None
    locked: tuple = ()
    name: str = "model"
    rotors: tuple = ()

    def __post_init__(self):
        if not isinstance(self.payload, Payload):
            raise ModelError(f"payload: must be a Payload, got {shown(self.payload)}")
        if isinstance(self.links, (str, bytes, Mapping)) or not isinstance(self.links, Iterable):
            raise ModelError(f"links: must be a sequence of Link, got {shown(self.links)}")
        links = tuple(self.links)
        if not links:
            raise ModelError("links: at least one link is required, got none")
        for i, link in enumerate(links):
            if not isinstance(link, Link):
                raise ModelError(f"links[{i}]: must be a Link, got {shown(link)}")
        object.__setattr__(self, "links", links)
        if self.reference_point is None:
            g = np.mean([link.base_joint for link in links], axis=0)
        else:
            g = _vector(self.reference_point, "reference_point")
        object.__setattr__(self, "reference_point", g)
        if isinstance(self.locked, (str, bytes)) or not isinstance(self.locked, Iterable):
            raise ModelError(f"locked: must be a list of motion names ({', '.join(MOTIONS)}), "
                             f"got {shown(self.locked)}")
        locked = tuple(self.locked)
        for name in locked:
            if name not in MOTIONS:
                raise ModelError(f"locked: unknown motion {shown(name)}; valid: "
                                 f"{', '.join(MOTIONS)}")
        if len(set(locked)) != len(locked):
            raise ModelError(f"locked: motions listed twice in {list(locked)}")
        object.__setattr__(self, "locked", tuple(m for m in MOTIONS if m in locked))
        if not isinstance(self.name, str):
            raise ModelError(f"name: must be a string, got {shown(self.name)}")
        if len(self.name) > MAX_NAME_LENGTH:
            raise ModelError(f"name: at most {MAX_NAME_LENGTH} characters, got "
                             f"{len(self.name)}")
        if any(ord(c) < 32 or ord(c) == 127 for c in self.name):
            raise ModelError(f"name: must be one line of printable text, got {shown(self.name)}")
        object.__setattr__(self, "rotors", check_rotors(self.rotors, self.payload))
        for i, link in enumerate(links):
            if link.points_away_from_base:
                warnings.warn(f"links[{i}].direction: points away from the base side (+z): "
                              f"the base joint lies above the pin; directions run from the "
                              f"pin towards the base (got {link.direction.round(4).tolist()})",
                              ModelWarning, stacklevel=3)

    def plot(self, ax=None):
        """A 3D drawing at rest: payload CM, pins, base joints, struts, space frame.

        Struts whose base joint lies above their pin are drawn red (typically angles
        given in degrees); see :func:`hexlin.plot.plot_geometry`.

        Parameters
        ----------
        ax : mpl_toolkits.mplot3d.Axes3D, optional
            Axes to draw in (default: a new figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plot import plot_geometry

        return plot_geometry(self, ax=ax)

    @property
    def free_motions(self) -> tuple:
        """The payload motions that are not locked, in ``MOTIONS`` order."""
        return tuple(m for m in MOTIONS if m not in self.locked)

    @property
    def length_scale(self) -> float:
        """The model's length scale (m): the mean strut length.

        It makes rotations and translations comparable where hexlin weighs one against
        the other (unconstrained-motion checks, joint-deformation coordinates, mode
        shapes of the constrained engine).
        """
        return float(np.mean([link.strut.L for link in self.links]))

    @property
    def pin_radius(self) -> float:
        """Mean distance of the pins from the payload CM (m), at least 1 mm.

        The lever arm that turns a small payload rotation into pin motion (the time
        domain's state tolerances).
        """
        return max(float(np.mean([np.linalg.norm(link.pin) for link in self.links])), 1e-3)

    @property
    def moment_arm(self) -> float:
        """Mean distance of the base joints from G (m), at least 1 mm.

        The lever arm that turns base forces into moments about G (output scales).
        """
        return max(float(np.mean(np.linalg.norm(
            [link.base_joint - self.reference_point for link in self.links], axis=1))), 1e-3)

    @property
    def has_compliant_joints(self) -> bool:
        """True if any link has a compliant base or top joint."""
        return any(link.joint is not None or link.top_joint is not None for link in self.links)

    @property
    def bcs(self) -> tuple:
        """The distinct boundary conditions used by the links."""
        return tuple(sorted({link.bc for link in self.links}))

    @property
    def bc(self) -> str | None:
        """The boundary condition shared by every link, or None when the links mix them."""
        return self.bcs[0] if len(self.bcs) == 1 else None

    def with_bc(self, bc: str) -> Manipulator:
        """The same manipulator with every link given boundary condition ``bc``.

        Parameters
        ----------
        bc : str
            ``"pin-slider"`` or ``"pin-pin"`` (:data:`hexlin.conventions.BOUNDARY_CONDITIONS`).

        Returns
        -------
        Manipulator
        """
        if bc not in BOUNDARY_CONDITIONS:
            raise ModelError(f"bc: must be one of {', '.join(BOUNDARY_CONDITIONS)}, got "
                             f"{shown(bc)}")
        return dataclasses.replace(
            self, links=tuple(dataclasses.replace(link, bc=bc) for link in self.links))

    def bc_variants(self, choice: str, field: str = "bc") -> list:
        """The models a boundary-condition choice stands for (front ends' ``--bc``).

        Parameters
        ----------
        choice : str
            ``"model"`` (this model as it is), ``"both"`` (its own BC first, then the
            other) or one of ``pin-slider``, ``pin-pin`` (every link).
        field : str
            Name of the option in messages (``--bc``, ``bc``).

        Returns
        -------
        list of Manipulator
        """
        valid = (*BOUNDARY_CONDITIONS, "both", "model")
        if choice not in valid:
            raise ModelError(f"{field}: must be one of {', '.join(valid)}, got {shown(choice)}")
        if choice == "model":
            return [self]
        if self.has_compliant_joints:
            raise ModelError(f"{field}: {shown(choice)} cannot be combined with compliant joints "
                             "(the [joint] tables set the base joints); use the model's own")
        if choice == "both":
            own = self.bcs[0] if len(self.bcs) == 1 else BOUNDARY_CONDITIONS[0]
            return [self.with_bc(b) for b in (own, *[b for b in BOUNDARY_CONDITIONS if b != own])]
        return [self.with_bc(choice)]

    def massless(self) -> Manipulator:
        """The same manipulator with massless struts (m_t = m_b = I_t = I_b = 0)."""
        return dataclasses.replace(self, links=tuple(
            dataclasses.replace(link, strut=link.strut.massless()) for link in self.links))

    def at_speed(self, speed_rpm) -> Manipulator:
        """The same manipulator with its rotors at other speeds.

        Parameters
        ----------
        speed_rpm : float or mapping
            One speed for every rotor (rpm), or ``{rotor name: rpm}`` (the others keep
            theirs).

        Returns
        -------
        Manipulator
        """
        if not self.rotors:
            raise ModelError("speed_rpm: this model has no rotors ([[rotors]] tables)")
        if isinstance(speed_rpm, Mapping):
            names = [r.name for r in self.rotors]
            for key in speed_rpm:
                if key not in names:
                    raise ModelError(f"speed_rpm: no rotor named {shown(key)}; rotors: "
                                     f"{', '.join(names)}")
            speeds = {k: _number(v, f"speed_rpm.{k}", minimum=None)
                      for k, v in speed_rpm.items()}
        else:
            speed = _number(speed_rpm, "speed_rpm", minimum=None)
            speeds = {r.name: speed for r in self.rotors}
        return dataclasses.replace(self, rotors=tuple(
            r.at_speed(speeds[r.name]) if r.name in speeds else r for r in self.rotors))

    def to_dict(self) -> dict:
        """The fully resolved model as plain data (the ``model`` key of bode.json)."""
        data = {"name": self.name, "payload": self.payload.to_dict(),
                "reference_point": self.reference_point.tolist(), "locked": list(self.locked),
                "links": [link.to_dict() for link in self.links]}
        if self.rotors:
            data["rotors"] = [rotor.to_dict() for rotor in self.rotors]
        return data


def links_from_dicts(entries: Iterable, strut: Strut | None, bc: str, joint=None,
                     top_joint=None) -> tuple:
    """Build links from ``[[links]]`` tables, each field validated with its index.

    Parameters
    ----------
    entries : iterable of mapping
        Each has ``pin``, ``direction``, optional ``bc``, ``joint``, ``top_joint`` (joint
        tables, see :func:`hexlin.description.joints.joint_from_dict`), a ``strut`` table and any
        strut field override.
    strut : Strut or None
        Default strut properties.
    bc : str
        Default boundary condition.
    joint, top_joint : JointStiffness, optional
        Default compliant base and top joints.
    """
    links = []
    for i, entry in enumerate(entries):
        prefix = f"links[{i}]."
        if not isinstance(entry, Mapping):
            raise ModelError(f"links[{i}]: must be a table with pin and direction, got "
                             f"{shown(entry)}")
        known_keys(entry, {"pin", "direction", "bc", "joint", "top_joint", "strut",
                           *STRUT_FIELDS}, f"links[{i}]", what="link field",
                   listed="pin, direction, bc, joint, top_joint, strut (a table) and the "
                          "strut properties " + ", ".join(STRUT_FIELDS))
        joints = {name: (joint_from_dict(entry[name], where=f"links[{i}].{name}")
                         if name in entry else default)
                  for name, default in (("joint", joint), ("top_joint", top_joint))}
        for key in ("pin", "direction"):
            if key not in entry:
                raise ModelError(f"{prefix}{key}: missing (required link field)")
        overrides = {k: v for k, v in entry.items() if k in STRUT_FIELDS}
        try:
            if "strut" in entry:  # a nested table, as written by Manipulator.to_dict
                link_strut = Strut.from_dict(entry["strut"], strut)
                link_strut = Strut.from_dict(overrides, link_strut)
            else:
                link_strut = Strut.from_dict(overrides, strut)
            links.append(Link(pin=entry["pin"], direction=entry["direction"], strut=link_strut,
                              bc=entry.get("bc", bc), **joints))
        except ModelError as error:
            raise _prefixed(prefix, error) from None
    return tuple(links)


__all__ = [
    "STRUT_FIELDS",
    "Link",
    "Manipulator",
    "Payload",
    "Strut",
    "links_from_dicts",
]
