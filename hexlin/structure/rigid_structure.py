"""A rigid body as the structure (``kind = "rigid"``), optionally on a six-spring mount.

One body, 6 DOF ``x = [u (3), theta (3)]``: the translation of its CM and its small
rotation, space frame (m, rad); its outputs are those six motions
(``structure_x`` ... ``structure_rz``). The interface is the body's motion at G,
transported from the CM (:func:`hexlin.structure.base.transport`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..conventions import MOTIONS
from ..errors import ModelError, shown
from .matrix_structure import MatrixStructure, _definite, _number, _symmetric, _vector, _vector3


@dataclass(frozen=True, eq=False)
class RigidStructure(MatrixStructure):
    """One rigid body: ``M`` its mass and inertia at the CM ``cm``, ``K`` and ``C`` its
    mount to ground (zero: free floating). Built by :func:`rigid`.

    Attributes
    ----------
    M, C, K : ndarray, shape (6, 6)
        Mass and inertia at the CM; the mount's damping and stiffness (SI).
    kind : str
        ``rigid``.
    cm : ndarray, shape (3,)
        The CM (space frame, m): the DOFs are its translation and the rotation.
    interface, output_dofs, name, joints, shapes, residual, modal_damping
        As :class:`~hexlin.structure.matrix_structure.MatrixStructure` (the interface is
        the six DOFs; no joints, shapes, residual or deferred damping).
    """

    kind: str = "rigid"

    KIND = "rigid"

    def output_names(self) -> tuple:
        """The six motions of the body's CM, ``structure_x`` ... ``structure_rz``.

        Returns
        -------
        tuple of str
        """
        return tuple(f"structure_{c}" for c in MOTIONS)

    def output_map(self) -> np.ndarray:
        """The identity: the outputs are the body's DOFs.

        Returns
        -------
        ndarray, shape (6, 6)
        """
        return np.eye(6)

    def to_dict(self) -> dict:
        """The body as plain data: mass, inertia, CM and mount.

        Returns
        -------
        dict
        """
        return {"kind": self.kind, "name": self.name, "dof": self.n, "free": self.free,
                "mass": float(self.M[0, 0]), "inertia": self.M[3:, 3:].tolist(),
                "cm": self.cm.tolist(), "mount": {"stiffness": np.diag(self.K).tolist(),
                                                  "damping": np.diag(self.C).tolist()}}


def rigid(mass, inertia, cm, stiffness=None, damping=None, name="structure") -> RigidStructure:
    """A rigid structure: one body, optionally on a six-spring mount to ground.

    Parameters
    ----------
    mass : float
        Mass (kg), > 0.
    inertia : array_like
        Three principal moments or a 3x3 matrix about the CM, space axes (kg m^2).
    cm : array_like, shape (3,)
        The CM in the space frame (m).
    stiffness, damping : array_like, shape (6,), optional
        The mount at the CM, world axes: x, y, z (N/m, N s/m) and rx, ry, rz
        (N m/rad, N m s/rad); None: no mount (free floating).
    name : str
        A label.

    Returns
    -------
    RigidStructure
    """
    m = _number(mass, "structure.mass", strict=True)
    if isinstance(inertia, (list, tuple, np.ndarray)) and len(inertia) == 3 and all(
            np.ndim(v) == 0 for v in inertia):
        J = np.diag(_vector(inertia, "structure.inertia", 3, strict=True))
    elif isinstance(inertia, (list, tuple, np.ndarray)) and len(inertia) == 3:
        J = np.array([_vector(row, f"structure.inertia[{i}]", 3, minimum=-math.inf)
                      for i, row in enumerate(inertia)])
    else:
        raise ModelError("structure.inertia: must be 3 principal moments or a 3x3 list "
                         f"(kg m^2), got {shown(inertia)}")
    _symmetric(J, "inertia")
    if not _definite(J, strict=True):
        raise ModelError("structure.inertia: must be positive definite, got principal moments "
                         f"{np.linalg.eigvalsh(J).tolist()}")
    c = _vector3(cm, "structure.cm")
    K = np.diag(_vector(stiffness, "structure.mount.stiffness", 6)) if stiffness is not None \
        else np.zeros((6, 6))
    C = np.diag(_vector(damping, "structure.mount.damping", 6)) if damping is not None \
        else np.zeros((6, 6))
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[3:, 3:] = J
    return RigidStructure(M=M, C=C, K=K, kind="rigid", cm=c, interface=tuple(range(6)),
                          name=name)


__all__ = ["RigidStructure", "rigid"]
