"""Joints as a model description: stiffness (and damping) in the joint frame.

A link's base joint (and top joint) may be given as stiffness values instead of the
ideal kind implied by its boundary condition; :mod:`hexlin.engines.constrained` builds the linear
model from them. ``None``, ``inf`` or ``"rigid"`` make a component an exact constraint,
``0`` or ``"free"`` a free direction. The TOML form is described in
:func:`joint_from_dict` and the guide page ``docs/guide/models.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError, shown
from .validate import known_keys
from .validate import number as _number

#: Joint-frame components, in the order of :attr:`JointStiffness.stiffness`.
COMPONENTS = ("axial", "shear_a", "shear_b", "bending_a", "bending_b", "torsion")
def _stiffness(value, name: str) -> float:
    """A stiffness: None, inf or "rigid" -> inf; "free" -> 0; else a number >= 0."""
    if value is None or (isinstance(value, str) and value == "rigid"):
        return math.inf
    if isinstance(value, str) and value == "free":
        return 0.0
    if isinstance(value, str):
        raise ModelError(f"{name}: must be a number >= 0, \"rigid\" or \"free\", got "
                         f"{shown(value)}")
    if isinstance(value, (float, np.floating)) and math.isinf(value) and value > 0:
        return math.inf
    return _number(value, name)


def _pair(value, name: str, convert) -> tuple:
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 2:
            raise ModelError(f"{name}: must be one value or a pair [{name}_a, {name}_b], "
                             f"got {len(value)} entries")
        return (convert(value[0], f"{name}[0]"), convert(value[1], f"{name}[1]"))
    v = convert(value, name)
    return (v, v)


def _damping(value, name: str) -> float:
    return _number(value, name)


@dataclass(frozen=True, init=False)
class JointStiffness:
    """A joint as stiffness (and damping) values in its frame ``(n, a, b)``.

    Parameters
    ----------
    axial : float or None
        Stiffness along the strut (N/m).
    shear : float, pair or None
        Stiffness across the strut, along ``a`` and ``b`` (N/m).
    bending : float, pair or None
        Rotational stiffness about ``a`` and ``b`` (N m/rad).
    torsion : float or None
        Rotational stiffness about the strut axis (N m/rad).
    axial_damping, shear_damping, bending_damping, torsion_damping : float or pair
        Viscous damping of the compliant components (N s/m, N m s/rad); default 0.
        Not allowed on a rigid component.
    name : str, optional
        A label.

    Notes
    -----
    ``None``, ``math.inf`` or ``"rigid"`` make a component an exact constraint; ``0`` or
    ``"free"`` makes it free. The joint frame is ``n`` = strut direction (pin towards
    base), ``a = unit(n x z)`` (``unit(n x x)`` if the strut is along z), ``b = n x a``.

    Examples
    --------
    >>> JointStiffness(axial=None, shear=0.0, bending=None, torsion=0.0).kind
    'planar'
    """

    stiffness: tuple
    damping: tuple
    name: str

    def __init__(self, axial, shear, bending, torsion, *, axial_damping=0.0,
                 shear_damping=0.0, bending_damping=0.0, torsion_damping=0.0, name=""):
        k = (_stiffness(axial, "axial"), *_pair(shear, "shear", _stiffness),
             *_pair(bending, "bending", _stiffness), _stiffness(torsion, "torsion"))
        c = (_damping(axial_damping, "axial_damping"),
             *_pair(shear_damping, "shear_damping", _damping),
             *_pair(bending_damping, "bending_damping", _damping),
             _damping(torsion_damping, "torsion_damping"))
        for comp, kv, cv in zip(COMPONENTS, k, c):
            if math.isinf(kv) and cv != 0.0:
                group = comp.split("_")[0]
                raise ModelError(f"{group}_damping: {comp} is rigid, so it cannot have "
                                 f"damping (got {shown(cv)}); give a finite {group} stiffness "
                                 "or zero damping")
        if not isinstance(name, str):
            raise ModelError(f"name: must be a string, got {shown(name)}")
        object.__setattr__(self, "stiffness", k)
        object.__setattr__(self, "damping", c)
        object.__setattr__(self, "name", name)

    @property
    def rigid(self) -> tuple:
        """Which components are exact constraints."""
        return tuple(math.isinf(v) for v in self.stiffness)

    @property
    def kind(self) -> str:
        """``planar``, ``spherical``, ``universal``, ``fixed`` or ``compliant``."""
        for name, joint in (("planar", PLANAR), ("spherical", SPHERICAL),
                            ("universal", UNIVERSAL), ("fixed", FIXED)):
            if self.stiffness == joint.stiffness and not any(self.damping):
                return name
        return "compliant"

    def replace(self, **changes) -> JointStiffness:
        """A copy with some of the constructor arguments changed.

        Parameters
        ----------
        **changes
            Constructor arguments of :class:`JointStiffness` (``axial``, ``shear``,
            ``bending``, ``torsion``, the ``*_damping`` values, ``name``) to replace;
            the others keep their values.

        Returns
        -------
        JointStiffness
        """
        k, c = self.stiffness, self.damping
        args = dict(axial=k[0], shear=k[1:3], bending=k[3:5], torsion=k[5],
                    axial_damping=c[0], shear_damping=c[1:3], bending_damping=c[3:5],
                    torsion_damping=c[5], name=self.name)
        args.update(changes)
        return JointStiffness(**args)

    def to_dict(self) -> dict:
        """Plain data in the TOML format of :func:`joint_from_dict` (rigid as "rigid")."""
        def out(v):
            return "rigid" if math.isinf(v) else v
        def group(values):
            return out(values[0]) if values[0] == values[1] else [out(v) for v in values]
        k, c = self.stiffness, self.damping
        data = {"axial": out(k[0]), "shear": group(k[1:3]), "bending": group(k[3:5]),
                "torsion": out(k[5])}
        for key, values in (("axial_damping", c[0:1] * 2), ("shear_damping", c[1:3]),
                            ("bending_damping", c[3:5]), ("torsion_damping", c[5:6] * 2)):
            if any(values):
                data[key] = group(values)
        return data


#: Ideal planar joint: axial and bending rigid, shear and torsion free (Sec. 3).
PLANAR = JointStiffness(axial=None, shear=0.0, bending=None, torsion=0.0, name="planar")
#: Ideal spherical joint: translations rigid, rotations free.
SPHERICAL = JointStiffness(axial=None, shear=None, bending=0.0, torsion=0.0, name="spherical")
#: Ideal universal joint: translations and torsion rigid, bending free.
UNIVERSAL = JointStiffness(axial=None, shear=None, bending=0.0, torsion=None, name="universal")
#: A clamp: everything rigid.
FIXED = JointStiffness(axial=None, shear=None, bending=None, torsion=None, name="fixed")
_KINDS = {"planar": PLANAR, "spherical": SPHERICAL, "universal": UNIVERSAL}
_JOINT_FIELDS = ("kind", "axial", "shear", "bending", "torsion", "axial_damping",
                 "shear_damping", "bending_damping", "torsion_damping", "name")
#: The one table of the ideal boundary conditions: per BC, the top and base joints as
#: :class:`JointStiffness` and the leg's joint letters for the mobility count
#: (payload end first: U universal, P the strut's prismatic spring axis, S spherical).
IDEAL_LINKS = {
    "pin-slider": {"top": UNIVERSAL, "base": PLANAR, "leg": ("U", "P", "planar")},
    "pin-pin": {"top": UNIVERSAL, "base": SPHERICAL, "leg": ("U", "P", "S")},
}


def joint_from_dict(data, where: str = "joint") -> JointStiffness:
    """Validate a TOML ``[joint]`` table (or inline ``joint = {...}``) into a joint.

    Parameters
    ----------
    data : mapping
        Keys: ``kind`` (optional: ``planar``, ``spherical``, ``universal``: ideal values
        for missing stiffnesses), ``axial``, ``shear``, ``bending``, ``torsion`` (a
        number >= 0, ``inf`` or ``"rigid"``, ``"free"``; shear and bending may be a pair
        ``[a, b]``), optional ``axial_damping``, ``shear_damping``, ``bending_damping``,
        ``torsion_damping`` and ``name``.
    where : str
        Prefix of error messages, e.g. ``"links[2].joint"``.

    Returns
    -------
    JointStiffness

    Raises
    ------
    ModelError
        Naming the field, e.g. ``joint.shear: must be a finite number >= 0, got -1.0``.

    Examples
    --------
    >>> joint_from_dict({"kind": "planar", "shear": 500.0}).stiffness[:3]
    (inf, 500.0, 500.0)
    """
    if not isinstance(data, Mapping):
        raise ModelError(f"{where}: must be a table of joint stiffness values, got {shown(data)}")
    known_keys(data, _JOINT_FIELDS, where, what="joint field")
    args = {}
    if "kind" in data:
        kind = data["kind"]
        if not isinstance(kind, str) or kind not in _KINDS:
            raise ModelError(f"{where}.kind: must be one of {', '.join(_KINDS)}, got {shown(kind)}")
        base = _KINDS[kind]
        args = dict(axial=base.stiffness[0], shear=base.stiffness[1:3],
                    bending=base.stiffness[3:5], torsion=base.stiffness[5])
    for key in ("axial", "shear", "bending", "torsion"):
        if key in data:
            args[key] = data[key]
        elif key not in args:
            raise ModelError(f"{where}.{key}: missing; give a stiffness, \"rigid\" or "
                             "\"free\", or set kind = \"planar\" / \"spherical\" / "
                             "\"universal\" for the ideal values")
    for key in ("axial_damping", "shear_damping", "bending_damping", "torsion_damping",
                "name"):
        if key in data:
            args[key] = data[key]
    try:
        return JointStiffness(**args)
    except ModelError as error:
        raise ModelError(f"{where}.{error}") from None
