"""What the isolator stands on: a structure as mass, damping and stiffness matrices.

Three kinds (the structure file's ``[structure] kind``):

- ``rigid``: one rigid body, 6 DOF ``x = [u (3), theta (3)]``: the translation of its
  CM and its small rotation, space frame (m, rad). ``mass`` (kg), ``inertia`` (three
  principal moments or a full 3x3, kg m^2, space axes, about the CM) and ``cm`` (space
  frame, m). An optional ``[structure.mount]`` holds it to ground with six springs and
  six dampers at the CM (``stiffness``, ``damping``: x, y, z, rx, ry, rz, world axes;
  N/m, N m/rad, N s/m, N m s/rad); without it the body floats freely.
- ``matrices``: ``M``, ``K`` (n x n, symmetric; M positive definite, K positive
  semi-definite) and damping as a matrix ``C``, as ``modal_damping`` (a ratio for every
  mode or one for all) or as ``rayleigh = [alpha, beta]`` (``C = alpha M + beta K``);
  ``interface``: the six DOFs (0-based indices) that carry the translation x, y, z of
  the base point G and the rotation about x, y, z of the base there (world axes: one
  interface node at G, all base joints moving with it); optional ``outputs``: names of
  other DOFs (an instrument), a table ``name = index``. The arrays come from numpy, from
  an ``.npz`` file or from a Nastran OUTPUT4 file (``.op4``,
  :func:`hexlin.description.op4.read_op4`): ``M``, ``K``, ``C`` if the file has them,
  else Nastran's ``MAA``, ``KAA``, ``BAA`` or ``MHH``, ``KHH``, ``BHH``
  (:data:`MATRIX_NAMES`), or the names given in ``[structure.matrix_names]``
  (``M = "MGG"``, ...). Instead of ``interface``,
  ``joints`` lists the DOFs of each base joint (per-joint base ports,
  :mod:`hexlin.structure.ports`): a flexible base under the joints.
- ``modal``: natural frequencies, modal damping and mass-normalised mode shapes at the
  interface (or the joints) and the output DOFs (:func:`modal`), from an ``.npz``;
  optionally the residual flexibility of the truncated modes (``residual``).
- ``frf``: receptance FRFs (m/N ...) at the interface and output DOFs on a frequency
  grid, from an ``.npz`` or a UFF 58 file (:mod:`hexlin.structure.frf`).

Everything is validated as data: a bad value is one :class:`hexlin.ModelError` line
naming the field.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..conventions import MOTIONS
from ..description.op4 import read_op4
from ..description.toml import check_npz_sizes, read_toml
from ..description.validate import indices, real_array
from ..errors import ModelError, shown
from ..files import referenced_file
from ..kinematics import transport
from ..validation import number
from .convergence import MODE_MARGIN
from .frf import FRFStructure, load_frf
from .reduction import factor, lowest_modes

#: The kinds of structure this module reads.
KINDS = ("rigid", "matrices", "modal", "frf")
#: Largest structure (DOFs, or modes of a modal structure) accepted: the checks and the
#: coupled eigenvalue problem cost O(n^3), about a minute at 4,000 DOFs on one core (an
#: hour at 20,000), and 128 MB per matrix. A reduced FE model (Craig-Bampton) is far
#: smaller.
MAX_DOF = 4_000
#: Largest entry of a modal structure's residual flexibility (m/N, rad/(N m)): a
#: physical one is below 1e-3; from about 1e200 the coupled descriptor pencil overflows
#: (``ggev did not converge``).
MAX_RESIDUAL = 1e100
#: Largest array read from a structure's ``.npz`` (entries): a square matrix of
#: :data:`MAX_DOF`, checked from the array headers before anything is read or inflated
#: (a 200-byte compressed member may declare 20,000 x 20,000).
MAX_NPZ_ENTRIES = MAX_DOF ** 2
#: The names of M, K and C looked for in a matrices file (``.npz`` or ``.op4``) without
#: ``[structure.matrix_names]``, in this order: hexlin's own, then Nastran's a-set
#: (``MAA``, ``KAA``, damping ``BAA``) and modal (``MHH``, ``KHH``, ``BHH``) matrices.
MATRIX_NAMES = (("M", "K", "C"), ("MAA", "KAA", "BAA"), ("MHH", "KHH", "BHH"))
#: Largest sparse structure accepted (DOFs): it is coupled through its reduction
#: (:func:`hexlin.structure.reduce`), whose factorisation and Lanczos basis scale with it.
MAX_SPARSE_DOF = 1_000_000
#: The keys of a ``[structure.reduce]`` table (:func:`hexlin.structure.reduce`).
REDUCE_KEYS = ("modes", "band_top_hz", "residual", "craig_bampton")
_STRUCTURE_KEYS = {"rigid": ("kind", "name", "mass", "inertia", "cm", "mount"),
                   "matrices": ("kind", "name", "file", "matrix_names", "M", "K", "C",
                                "modal_damping", "rayleigh", "interface", "joints", "outputs",
                                "reduce"),
                   "modal": ("kind", "name", "file", "modal_damping", "outputs"),
                   "frf": ("kind", "name", "file", "interface", "joints", "outputs",
                           "quantity")}


@dataclass(frozen=True, eq=False)
class Structure:
    """A linear structure the isolator's base stands on.

    Equations ``M x'' + C x' + K x = f`` in the structure's DOFs ``x``.

    Attributes
    ----------
    M, C, K : ndarray, shape (n, n)
        Mass, damping and stiffness matrices (SI).
    kind : str
        ``rigid``, ``matrices`` or ``modal``.
    cm : ndarray, shape (3,), or None
        For a rigid body, its CM (space frame, m): its DOFs are the CM's translation and
        the rotation. None: the interface DOFs are at G.
    interface : tuple of int
        The six DOFs of the base motion (x, y, z, rx, ry, rz) at G, or at the CM of a
        rigid body (transported to G on coupling).
    output_dofs : dict
        Output name -> DOF index (the structure's ``structure_motion`` signals).
    name : str
    joints : tuple of tuple of int, or None
        Per-joint interface (instead of ``interface``): for each base joint, in link
        order, the DOFs of its translation x, y, z and (optionally) its rotation about
        x, y, z, world axes; three DOFs only: the joint's rotation is not carried (exact
        for spherical base joints, refused on coupling for joints that resist rotation).
    shapes : dict or None
        For a ``modal`` structure (modal coordinates ``x``): the mass-normalised mode
        shapes at the interface (``"interface"``, 6 rows at G) or at the joints
        (``"joints"``, 6 rows per base joint) and at the outputs (``"outputs"``), each
        an array of rows over the modes. None for ``rigid`` and ``matrices``.
    residual : ndarray or None
        For a ``modal`` structure, the residual flexibility ``R`` of the truncated modes
        (static receptance, SI) over its rows: the interface (or joint) rows, then the
        output rows; symmetric positive semi-definite. None: no residual.
    modal_damping : float, ndarray or None
        For a sparse ``matrices`` structure given modal damping: the damping ratio of
        every mode (one for all or one a mode), applied by its reduction
        (:func:`hexlin.structure.reduce`); ``C`` is then zero. None otherwise.

    A ``matrices`` structure larger than :data:`MAX_DOF` keeps ``M, C, K`` as
    ``scipy.sparse`` arrays (checked cheaply: shape, finite entries, symmetry, the sign
    of the diagonals; definiteness by the factorisation of its reduction) and is coupled
    through its modes or Craig-Bampton form (:func:`hexlin.structure.reduce`).
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    kind: str = "matrices"
    cm: np.ndarray | None = None
    interface: tuple = tuple(range(6))
    output_dofs: dict = field(default_factory=dict)
    name: str = "structure"
    joints: tuple | None = None
    shapes: dict | None = None
    residual: np.ndarray | None = None
    modal_damping: object = None

    @property
    def sparse(self) -> bool:
        """Whether ``M, C, K`` are ``scipy.sparse`` arrays (a large ``matrices`` structure)."""
        return _is_sparse(self.M)

    def __post_init__(self):
        if _is_sparse(self.M):
            self._check_sparse()
            return
        M, K, C = (_square(getattr(self, k), k) for k in ("M", "K", "C"))
        if self.shapes is not None:
            self._check_shapes(M.shape[0])
        n = M.shape[0]
        for key, value in (("K", K), ("C", C)):
            if value.shape != (n, n):
                raise ModelError(f"structure.{key}: must be {n} x {n} like M, got "
                                 f"{value.shape[0]} x {value.shape[1]}")
        for key, value in (("M", M), ("K", K), ("C", C)):
            _symmetric(value, key)
        if not _definite(M, strict=True):
            raise ModelError("structure.M: must be positive definite (every DOF needs mass); "
                             f"smallest eigenvalue {np.linalg.eigvalsh(M).min():g}")
        for key, value in (("K", K), ("C", C)):
            if not _definite(value, strict=False):
                raise ModelError(f"structure.{key}: must be positive semi-definite; smallest "
                                 f"eigenvalue {np.linalg.eigvalsh(value).min():g}")
        if self.joints is not None:
            self._check_joints(n)
        mapped = self.joints is not None or self.shapes is not None
        interface = () if mapped else indices(self.interface, n, "structure.interface")
        if not mapped and len(interface) != 6:
            raise ModelError("structure.interface: must list six DOFs (x, y, z, rx, ry, rz "
                             f"at G), got {len(interface)}")
        outputs = self.output_dofs
        if not isinstance(outputs, dict):
            raise ModelError(f"structure.outputs: must be a table name = DOF index, got "
                             f"{shown(outputs)}")
        checked = {}
        rows = n if self.shapes is None else len(self.shapes["outputs"])
        for key, index in outputs.items():
            if not (isinstance(key, str) and key.isidentifier()):
                raise ModelError(f"structure.outputs: {shown(key)} is not a name (letters, "
                                 "digits, _)")
            checked[key] = indices([index], rows, f"structure.outputs.{key}")[0]
        for key, value in (("M", M), ("C", C), ("K", K)):
            object.__setattr__(self, key, value)
        object.__setattr__(self, "interface", interface)
        object.__setattr__(self, "output_dofs", checked)
        if self.cm is not None:
            object.__setattr__(self, "cm", _vector3(self.cm, "structure.cm"))
        if self.residual is not None:
            if self.shapes is None:
                raise ModelError("structure.residual: only a modal structure takes a residual "
                                 "flexibility")
            rows = sum(len(v) for k, v in self.shapes.items())
            object.__setattr__(self, "residual", _residual(self.residual, rows))

    def _check_joints(self, n: int) -> None:
        """The per-joint interface's DOF lists, validated (3 or 6 DOFs each, in range)."""
        if not isinstance(self.joints, (list, tuple)) or not self.joints:
            raise ModelError("structure.joints: must be a list (one entry per base joint) "
                             f"of DOF lists, got {shown(self.joints)}")
        joints = tuple(indices(j, n, f"structure.joints[{i}]")
                       for i, j in enumerate(self.joints))
        for i, j in enumerate(joints):
            if len(j) not in (3, 6):
                raise ModelError(f"structure.joints[{i}]: must list 3 DOFs (x, y, z) or 6 "
                                 f"(x, y, z, rx, ry, rz), got {len(j)}")
        object.__setattr__(self, "joints", joints)

    def _check_sparse(self) -> None:
        """The cheap checks of sparse matrices: shape, finite entries, symmetry, diagonals
        (definiteness is proved by the factorisation that reduces the structure)."""
        import scipy.sparse

        arrays = {}
        for key in ("M", "K", "C"):
            a = getattr(self, key)
            if not _is_sparse(a):
                raise ModelError(f"structure.{key}: must be sparse like M (scipy.sparse), got "
                                 f"{type(a).__name__}")
            a = scipy.sparse.csr_array(a)
            if a.dtype.kind not in "fiu":
                raise ModelError(f"structure.{key}: must be real{_DAMPING_HINT}, got dtype "
                                 f"{a.dtype}")
            a = a.astype(float)
            if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
                raise ModelError(f"structure.{key}: must be a square matrix, got shape "
                                 f"{_shape(a)}")
            if a.shape[0] > MAX_SPARSE_DOF:
                raise ModelError(f"structure.{key}: {a.shape[0]} DOFs, more than the "
                                 f"{MAX_SPARSE_DOF} accepted (sparse matrices)")
            if not np.all(np.isfinite(a.data)):
                raise ModelError(f"structure.{key}: has non-finite entries")
            arrays[key] = a
        n = arrays["M"].shape[0]
        for key in ("K", "C"):
            if arrays[key].shape != (n, n):
                raise ModelError(f"structure.{key}: must be {n} x {n} like M, got "
                                 f"{_shape(arrays[key])}")
        for key, a in arrays.items():
            scale = max(np.abs(a.data).max(initial=0.0), 1e-300)
            skew = abs(a - a.T)
            if skew.nnz and skew.max() > 1e-10 * scale:
                i, j = skew.nonzero()
                k = int(np.argmax(skew.data)) if len(skew.data) == len(i) else 0
                i, j = int(i[k]), int(j[k])
                raise ModelError(f"structure.{key}: must be symmetric; {key}[{i},{j}] = "
                                 f"{a[i, j]:g} but {key}[{j},{i}] = {a[j, i]:g}")
            d = a.diagonal()
            bad = np.flatnonzero(d <= 0) if key == "M" else np.flatnonzero(d < 0)
            if bad.size:
                word = "positive definite (every DOF needs mass)" if key == "M" else \
                    "positive semi-definite"
                raise ModelError(f"structure.{key}: must be {word}; diagonal entry "
                                 f"{key}[{bad[0]},{bad[0]}] = {d[bad[0]]:g}")
        for key, a in arrays.items():
            object.__setattr__(self, key, a)
        if self.joints is not None:
            self._check_joints(n)
            object.__setattr__(self, "interface", ())
        else:
            interface = indices(self.interface, n, "structure.interface")
            if len(interface) != 6:
                raise ModelError("structure.interface: must list six DOFs (x, y, z, rx, ry, "
                                 f"rz at G), got {len(interface)}")
            object.__setattr__(self, "interface", interface)
        if not isinstance(self.output_dofs, dict):
            raise ModelError(f"structure.outputs: must be a table name = DOF index, got "
                             f"{shown(self.output_dofs)}")
        checked = {}
        for key, index in self.output_dofs.items():
            if not (isinstance(key, str) and key.isidentifier()):
                raise ModelError(f"structure.outputs: {shown(key)} is not a name (letters, "
                                 "digits, _)")
            checked[key] = indices([index], n, f"structure.outputs.{key}")[0]
        object.__setattr__(self, "output_dofs", checked)

    def _check_shapes(self, n: int) -> None:
        shapes = self.shapes
        if not isinstance(shapes, dict) or not ({"interface", "joints"} & set(shapes)):
            raise ModelError("structure.shapes: must give interface or joints mode shapes")
        for key, value in shapes.items():
            if not (isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1] == n
                    and np.all(np.isfinite(value))):
                raise ModelError(f"structure.{key}: mode shapes must be finite, with one "
                                 f"column per mode ({n}), got shape {_shape(value)}")

    @property
    def n(self) -> int:
        """Number of DOFs."""
        return self.M.shape[0]

    @property
    def per_joint(self) -> bool:
        """Whether each base joint has its own interface DOFs."""
        return self.joints is not None or (self.shapes is not None
                                           and "joints" in self.shapes)

    def joint_widths(self) -> tuple:
        """Interface DOFs of each base joint (3 or 6), for a per-joint interface."""
        if self.shapes is not None:
            return (6,) * (len(self.shapes["joints"]) // 6)
        return tuple(len(j) for j in self.joints)

    @property
    def free(self) -> bool:
        """Whether the structure has rigid-body motions (K singular)."""
        return self.rigid_body_modes > 0

    @property
    def rigid_body_modes(self) -> int:
        """Number of rigid-body motions: eigenvalues of K at most 1e-12 of its largest
        (of a sparse K: counted by the inertia of ``K - tau I``, ``tau`` 1e-12 of its
        largest row sum, a bound on its largest eigenvalue)."""
        if self.sparse:
            K = self.K
            tau = 1e-12 * max(float(abs(K).sum(axis=1).max()), 1e-300)
            import scipy.sparse

            _, below = factor(K - tau * scipy.sparse.eye_array(self.n), "structure.K")
            return int(below or 0)
        w = np.linalg.eigvalsh(self.K)
        return int(np.sum(w <= 1e-12 * max(w.max(), 1e-300)))

    def interface_map(self, reference_point) -> np.ndarray:
        """``Tz`` with base motion at G ``z = Tz x`` (its transpose loads the structure).

        Parameters
        ----------
        reference_point : array_like, shape (3,)
            G, the isolator's base point (space frame, m).

        Returns
        -------
        ndarray, shape (6, n)
        """
        if self.shapes is not None:
            return self.shapes["interface"]
        S = np.zeros((6, self.n))
        S[np.arange(6), list(self.interface)] = 1.0
        if self.cm is None:
            return S
        return transport(np.asarray(reference_point, float) - self.cm) @ S

    def to_dict(self) -> dict:
        """The structure as plain data (the matrices of a ``matrices`` kind by size only).

        Returns
        -------
        dict
        """
        out = {"kind": self.kind, "name": self.name, "dof": self.n, "free": self.free}
        if self.kind == "rigid":
            out.update(mass=float(self.M[0, 0]), inertia=self.M[3:, 3:].tolist(),
                       cm=self.cm.tolist(), mount={"stiffness": np.diag(self.K).tolist(),
                                                   "damping": np.diag(self.C).tolist()})
        else:
            out.update(outputs=dict(self.output_dofs))
            if self.shapes is not None:
                out["modes"] = self.n
                out["frequencies_hz"] = (np.sqrt(np.clip(np.diag(self.K), 0, None))
                                         / (2 * np.pi)).tolist()
                out["joints" if self.per_joint else "interface"] = "mode shapes"
                if self.residual is not None:
                    out["residual"] = f"{len(self.residual)} x {len(self.residual)}"
            elif self.joints is None:
                out["interface"] = list(self.interface)
            else:
                out["joints"] = [list(j) for j in self.joints]
        return out

    def joint_map(self) -> np.ndarray:
        """``Tv`` with the stacked joint motions ``v = Tv x`` (6 rows a joint; the rotation
        rows of a three-DOF joint are zero).

        Returns
        -------
        ndarray, shape (6 n_joints, n)
        """
        if not self.per_joint:
            raise ModelError("structure.joints: this structure has its interface at G")
        if self.shapes is not None:
            return self.shapes["joints"]
        T = np.zeros((6 * len(self.joints), self.n))
        for i, dofs in enumerate(self.joints):
            T[6 * i + np.arange(len(dofs)), list(dofs)] = 1.0
        return T

    def output_names(self) -> tuple:
        """Names of the ``structure_motion`` signals, in order."""
        if self.kind == "rigid":
            return tuple(f"structure_{c}" for c in MOTIONS)
        return tuple(f"structure_{k}" for k in self.output_dofs)

    def output_map(self) -> np.ndarray:
        """Rows picking the ``structure_motion`` signals from ``x``.

        Returns
        -------
        ndarray, shape (n_out, n)
        """
        if self.kind == "rigid":
            return np.eye(6)
        if self.shapes is not None:
            return self.shapes["outputs"][list(self.output_dofs.values())]
        S = np.zeros((len(self.output_dofs), self.n))
        S[np.arange(len(self.output_dofs)), list(self.output_dofs.values())] = 1.0
        return S


def _is_sparse(a) -> bool:
    """Whether ``a`` is a scipy.sparse matrix or array (without importing scipy)."""
    return type(a).__module__.startswith("scipy.sparse")


def _shape(value) -> str:
    return " x ".join(str(s) for s in np.shape(value))


#: Where the damping goes instead of an imaginary part (message of a complex matrix).
_DAMPING_HINT = " (C, modal_damping or rayleigh)"


def _square(value, key: str) -> np.ndarray:
    try:
        a = real_array(value, f"structure.{key}", _DAMPING_HINT)
    except ModelError:
        raise
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"structure.{key}: must be a square matrix of numbers") from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise ModelError(f"structure.{key}: must be a square matrix, got shape "
                         f"{_shape(a)}")
    if a.shape[0] > MAX_DOF:
        raise ModelError(f"structure.{key}: {a.shape[0]} DOFs, more than the {MAX_DOF} "
                         "accepted (dense matrices); reduce the FE model to its modes or "
                         "Craig-Bampton form first")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"structure.{key}: has non-finite entries")
    return a


def _symmetric(a, key: str) -> None:
    scale = max(np.abs(a).max(), 1e-300)
    asym = np.abs(a - a.T).max()
    if asym > 1e-10 * scale:
        i, j = np.unravel_index(np.argmax(np.abs(a - a.T)), a.shape)
        raise ModelError(f"structure.{key}: must be symmetric; {key}[{i},{j}] = {a[i, j]:g} "
                         f"but {key}[{j},{i}] = {a[j, i]:g}")


def _residual(value, rows: int) -> np.ndarray:
    """The residual flexibility of a modal structure, validated (rows x rows, symmetric,
    positive semi-definite)."""
    try:
        R = real_array(value, "structure.residual", _DAMPING_HINT)
    except ModelError:
        raise
    except (TypeError, ValueError):
        raise ModelError("structure.residual: must be a matrix of numbers (m/N, rad/(N m) "
                         "...)") from None
    if R.shape != (rows, rows):
        raise ModelError(f"structure.residual: must be {rows} x {rows} (the interface or "
                         f"joint rows, then the output rows), got {_shape(R)}")
    if not np.all(np.isfinite(R)):
        raise ModelError("structure.residual: has non-finite entries")
    if np.abs(R).max() > MAX_RESIDUAL:
        raise ModelError(f"structure.residual: an entry of {np.abs(R).max():g} is more than the "
                         f"{MAX_RESIDUAL:g} accepted (m/N, rad/(N m)); a DOF that compliant is "
                         "free: leave it out")
    _symmetric(R, "residual")
    if not _definite(R, strict=False):
        raise ModelError("structure.residual: must be positive semi-definite (a static "
                         "compliance); smallest eigenvalue "
                         f"{np.linalg.eigvalsh(R).min():g}")
    return (R + R.T) / 2


def _definite(a, strict: bool) -> bool:
    w = np.linalg.eigvalsh(a)
    tol = 1e-12 * max(np.abs(w).max(), 1e-300)
    return bool(w.min() > tol) if strict else bool(w.min() >= -tol)


def _vector(value, key: str, size: int, **limits) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != size:
        raise ModelError(f"{key}: must be a list of {size} numbers, got {shown(value)}")
    return np.array([number(v, f"{key}[{i}]", **limits) for i, v in enumerate(value)])


def _vector3(value, key: str) -> np.ndarray:
    return _vector(value, key, 3, minimum=-math.inf)


def rigid(mass, inertia, cm, stiffness=None, damping=None, name="structure") -> Structure:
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
    Structure
    """
    m = number(mass, "structure.mass", strict=True)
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
    return Structure(M=M, C=C, K=K, kind="rigid", cm=c, interface=tuple(range(6)),
                     name=name)


def matrices(M, K, C=None, modal_damping=None, rayleigh=None, interface=tuple(range(6)),
             outputs=None, name="structure", joints=None) -> Structure:
    """A structure from its mass and stiffness matrices (a reduced FE model, say).

    Parameters
    ----------
    M, K : array_like, shape (n, n)
        Mass (positive definite) and stiffness (positive semi-definite), symmetric, SI.
    C : array_like, shape (n, n), optional
        Damping matrix. At most one of ``C``, ``modal_damping`` and ``rayleigh``;
        none: undamped.
    modal_damping : float or array_like, optional
        Damping ratio of every undamped mode (one value for all, or one per mode):
        ``C = M Phi diag(2 zeta omega) Phi^T M`` with mass-normalised ``Phi``.
    rayleigh : array_like, shape (2,), optional
        ``[alpha, beta]`` of ``C = alpha M + beta K`` (1/s, s).
    interface : sequence of int
        Six 0-based DOF indices: x, y, z, rx, ry, rz of the interface node at G, world
        axes (every base joint moves with it).
    outputs : dict, optional
        Name -> DOF index of the output DOFs (an instrument).
    name : str
        A label.
    joints : sequence of sequence of int, optional
        Per-joint interface instead of ``interface`` (see :class:`Structure`): each
        base joint moves with its own DOFs (requires ideal joints).

    Returns
    -------
    Structure

    Notes
    -----
    ``M``, ``K`` and ``C`` may be ``scipy.sparse`` matrices: up to :data:`MAX_DOF` DOFs
    they are made dense (exactly the structure of the same dense arrays); larger ones stay
    sparse, to be reduced to their modes or Craig-Bampton form before coupling
    (:func:`hexlin.structure.reduce`; ``modal_damping`` is then applied to the kept
    modes).
    """
    if any(_is_sparse(x) for x in (M, K, C)):
        big = max(np.shape(x)[0] for x in (M, K) if np.ndim(x) == 2) > MAX_DOF \
            if all(np.ndim(x) == 2 for x in (M, K)) else False
        if not big:
            M, K, C = (x.toarray() if _is_sparse(x) else x for x in (M, K, C))
        else:
            return _sparse_matrices(M, K, C, modal_damping, rayleigh, interface, outputs,
                                    name, joints)
    Ma, Ka = _square(M, "M"), _square(K, "K")
    given = [k for k, v in (("C", C), ("modal_damping", modal_damping),
                            ("rayleigh", rayleigh)) if v is not None]
    if len(given) > 1:
        raise ModelError(f"structure.{given[1]}: give one damping only (C, modal_damping or "
                         f"rayleigh), got {' and '.join(given)}")
    if Ka.shape != Ma.shape:  # before C = alpha M + beta K would fail to broadcast
        raise ModelError(f"structure.K: must be {Ma.shape[0]} x {Ma.shape[0]} like M, got "
                         f"{_shape(Ka)}")
    if C is not None:
        Ca = C
    elif rayleigh is not None:
        alpha, beta = _vector(rayleigh, "structure.rayleigh", 2)
        Ca = alpha * Ma + beta * Ka
    elif modal_damping is not None:
        if Ka.shape != Ma.shape:
            raise ModelError(f"structure.K: must be {Ma.shape[0]} x {Ma.shape[0]} like M, got "
                             f"{_shape(Ka)}")
        n = Ma.shape[0]
        if np.ndim(modal_damping) == 0:
            zeta = np.full(n, number(modal_damping, "structure.modal_damping"))
        else:
            zeta = _vector(modal_damping, "structure.modal_damping", n)
        _symmetric(Ma, "M")
        _symmetric(Ka, "K")
        if not _definite(Ma, strict=True):
            raise ModelError("structure.M: must be positive definite (every DOF needs mass); "
                             f"smallest eigenvalue {np.linalg.eigvalsh(Ma).min():g}")
        import scipy.linalg
        w2, phi = scipy.linalg.eigh(Ka, Ma)
        Mphi = Ma @ phi
        Ca = Mphi @ np.diag(2 * zeta * np.sqrt(np.clip(w2, 0, None))) @ Mphi.T
        Ca = (Ca + Ca.T) / 2
    else:
        Ca = np.zeros_like(Ma)
    return Structure(M=Ma, C=Ca, K=Ka, kind="matrices", interface=interface,
                     output_dofs=dict(outputs or {}), name=name, joints=joints)


def _sparse_matrices(M, K, C, modal_damping, rayleigh, interface, outputs, name, joints):
    """The sparse branch of :func:`matrices` (more than :data:`MAX_DOF` DOFs)."""
    import scipy.sparse

    given = [k for k, v in (("C", C), ("modal_damping", modal_damping),
                            ("rayleigh", rayleigh)) if v is not None]
    if len(given) > 1:
        raise ModelError(f"structure.{given[1]}: give one damping only (C, modal_damping or "
                         f"rayleigh), got {' and '.join(given)}")
    for key, value in (("M", M), ("K", K), ("C", C)):
        if value is not None and not _is_sparse(value):
            raise ModelError(f"structure.{key}: must be sparse like the others (scipy.sparse) "
                             f"for more than {MAX_DOF} DOFs, got {type(value).__name__}")
    Ms, Ks = scipy.sparse.csr_array(M), scipy.sparse.csr_array(K)
    zeta = None
    if Ms.shape != Ks.shape:
        raise ModelError(f"structure.K: must be {Ms.shape[0]} x {Ms.shape[0]} like M, got "
                         f"{_shape(Ks)}")
    if C is not None:
        Cs = scipy.sparse.csr_array(C)
    elif rayleigh is not None:
        alpha, beta = _vector(rayleigh, "structure.rayleigh", 2)
        Cs = alpha * Ms + beta * Ks
    else:
        Cs = scipy.sparse.csr_array(Ms.shape)
        if modal_damping is not None:
            zeta = (number(modal_damping, "structure.modal_damping")
                    if np.ndim(modal_damping) == 0 else
                    _vector(modal_damping, "structure.modal_damping", len(modal_damping)))
    return Structure(M=Ms, C=Cs, K=Ks, kind="matrices", interface=interface,
                     output_dofs=dict(outputs or {}), name=name, joints=joints,
                     modal_damping=zeta)


def modal(frequencies_hz, modal_damping=0.0, interface=None, joints=None, outputs=None,
          output_names=None, name="structure", residual=None) -> Structure:
    """A structure from its normal modes (mass-normalised shapes at the DOFs that matter).

    In modal coordinates ``eta`` the structure is ``eta'' + 2 zeta omega eta' + omega^2
    eta = Phi^T f``; the complete set of modes of a matrix model gives the same coupled
    result as the matrices (a test). A truncated set drops the higher modes' static
    flexibility unless it is given as ``residual``: the receptance over the structure's
    rows is then ``Phi diag(1 / (omega_r^2 - omega^2 + 2 i zeta_r omega_r omega)) Phi^T
    + R``.

    Parameters
    ----------
    frequencies_hz : array_like, shape (n_modes,)
        Natural frequencies (Hz), >= 0 (0: a rigid-body mode).
    modal_damping : float or array_like
        Damping ratio of every mode (one value or one a mode).
    interface : array_like, shape (6, n_modes), optional
        Mass-normalised shapes at the interface node at G (x, y, z, rx, ry, rz, world
        axes).
    joints : array_like, shape (n_joints, 6, n_modes), optional
        Instead of ``interface``: the shapes at each base joint (per-joint ports).
    outputs : array_like, shape (n_out, n_modes), optional
        Shapes at the output DOFs.
    output_names : sequence of str, optional
        Names of the output rows (default ``out0, out1, ...``).
    name : str
        A label.
    residual : array_like, shape (n_rows, n_rows), optional
        Residual flexibility ``R`` of the truncated modes: their static receptance (m/N,
        rad/N, m/(N m), rad/(N m)) over the rows of the shapes, the interface (6) or the
        joints (6 a joint, in order), then the outputs. Symmetric positive
        semi-definite; for a model ``M, K`` (no rigid-body modes) ``R = S K^-1 S^T - Phi
        Lambda^-1 Phi^T`` with ``S`` picking the rows. None: no residual.

    Returns
    -------
    Structure
    """
    try:
        w = 2 * np.pi * np.atleast_1d(real_array(frequencies_hz, "structure.frequencies_hz",
                                                 " (modal_damping)"))
    except ModelError:
        raise
    except (TypeError, ValueError):
        raise ModelError("structure.frequencies_hz: must be a list of numbers (Hz)") from None
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ModelError("structure.frequencies_hz: must be finite frequencies >= 0 Hz, one a "
                         "mode")
    nm = w.size
    if nm > MAX_DOF:
        raise ModelError(f"structure.frequencies_hz: {nm} modes, more than the {MAX_DOF} "
                         "accepted")
    if np.ndim(modal_damping) == 0:
        zeta = np.full(nm, number(modal_damping, "structure.modal_damping"))
    else:
        zeta = _vector(modal_damping, "structure.modal_damping", nm)
    if (interface is None) == (joints is None):
        raise ModelError("structure.interface: give the mode shapes at the interface node "
                         "(interface) or at the base joints (joints), one of them")

    def rows(value, key, ndim):
        try:
            a = real_array(value, f"structure.{key}", " (real normal modes, modal_damping)")
        except ModelError:
            raise
        except (TypeError, ValueError):
            raise ModelError(f"structure.{key}: must be an array of numbers") from None
        if a.ndim != ndim or a.shape[-1] != nm or (key == "interface" and a.shape[0] != 6) \
                or (key == "joints" and a.shape[1] != 6):
            want = {"interface": "6 x n_modes", "joints": "n_joints x 6 x n_modes",
                    "outputs": "n_out x n_modes"}[key]
            raise ModelError(f"structure.{key}: must be {want} ({nm} modes), got "
                             f"{_shape(a)}")
        return a.reshape(-1, nm)
    shapes = {}
    if interface is not None:
        shapes["interface"] = rows(interface, "interface", 2)
    else:
        shapes["joints"] = rows(joints, "joints", 3)
    shapes["outputs"] = rows(outputs if outputs is not None else np.zeros((0, nm)),
                             "outputs", 2)
    no = len(shapes["outputs"])
    names = list(output_names) if output_names is not None else [f"out{i}" for i in range(no)]
    if len(names) != no:
        raise ModelError(f"structure.output_names: {len(names)} names for {no} output rows")
    twice = sorted({x for x in names if names.count(x) > 1}, key=names.index)
    if twice:
        rows = ", ".join(str(i) for i, x in enumerate(names) if x == twice[0])
        raise ModelError(f"structure.outputs: {shown(twice[0])} names more than one output "
                         f"row (rows {rows}); give each row its own name")
    return Structure(M=np.eye(nm), C=np.diag(2 * zeta * w), K=np.diag(w ** 2),
                     kind="modal", output_dofs={k: i for i, k in enumerate(names)}, name=name,
                     shapes=shapes, residual=residual)


def structure_from_dict(data, name: str = "structure", folder=None) -> Structure:
    """A structure from the parsed ``[structure]`` table of a structure file.

    Parameters
    ----------
    data : dict
        The whole file (a ``structure`` table inside).
    name : str
        A label (the file's stem).
    folder : path-like, optional
        Where a relative ``file`` (``.npz``, ``.op4`` or UFF) is looked up.

    Returns
    -------
    Structure
    """
    table = data.get("structure") if isinstance(data, dict) else None
    if not isinstance(table, dict):
        raise ModelError("structure: the file needs a [structure] table")
    extra = [k for k in data if k != "structure"]
    if extra:
        raise ModelError(f"{extra[0]}: unknown table or key (a structure file has "
                         "[structure] only)")
    kind = table.get("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise ModelError(f"structure.kind: must be one of {', '.join(KINDS)}, got "
                         f"{shown(kind)}")
    unknown = [k for k in table if k not in _STRUCTURE_KEYS[kind]]
    if unknown:
        raise ModelError(f"structure.{unknown[0]}: unknown key for kind {kind!r} (valid: "
                         f"{', '.join(_STRUCTURE_KEYS[kind])})")
    name = table.get("name", name)
    if not isinstance(name, str):
        raise ModelError(f"structure.name: must be a string, got {shown(name)}")
    if kind == "rigid":
        for key in ("mass", "inertia", "cm"):
            if key not in table:
                raise ModelError(f"structure.{key}: missing (required for kind 'rigid')")
        mount = table.get("mount")
        if mount is not None:
            if not isinstance(mount, dict):
                raise ModelError("structure.mount: must be a table with stiffness and damping")
            bad = [k for k in mount if k not in ("stiffness", "damping")]
            if bad:
                raise ModelError(f"structure.mount.{bad[0]}: unknown key (valid: stiffness, "
                                 "damping)")
            if "stiffness" not in mount:
                raise ModelError("structure.mount.stiffness: missing (six values, N/m and "
                                 "N m/rad)")
        mount = mount or {}
        return rigid(table["mass"], table["inertia"], table["cm"],
                     stiffness=mount.get("stiffness"), damping=mount.get("damping"), name=name)
    if kind == "frf":
        return load_frf(table, folder, name)
    if kind == "modal":
        if "file" not in table:
            raise ModelError("structure.file: missing (an .npz with frequencies_hz and the "
                             "mode shapes interface or joints, outputs and residual)")
        arrays = _npz(table["file"], folder, ("frequencies_hz", "interface", "joints",
                                              "outputs", "residual"))
        if "frequencies_hz" not in arrays:
            raise ModelError("structure.file: the npz has no frequencies_hz")
        names = table.get("outputs")
        if names is not None and not (isinstance(names, list)
                                      and all(isinstance(x, str) for x in names)):
            raise ModelError("structure.outputs: must be a list of names, one per row of the "
                             f"npz's outputs, got {shown(names)}")
        return modal(arrays["frequencies_hz"], table.get("modal_damping", 0.0),
                     interface=arrays.get("interface"), joints=arrays.get("joints"),
                     outputs=arrays.get("outputs"), output_names=names, name=name,
                     residual=arrays.get("residual"))
    arrays, found = {}, None
    if "file" in table:
        arrays, found = _matrix_file(table["file"], table.get("matrix_names"), folder,
                                     sparse="reduce" in table)
    elif "matrix_names" in table:
        raise ModelError("structure.matrix_names: names the matrices of a file; give file "
                         "(an .npz or .op4)")
    for key in ("M", "K", "C"):
        if key in table:
            arrays[key] = (_sparse_file(table[key], folder, key) if isinstance(table[key], str)
                           else table[key])
    for key in ("M", "K"):
        if key not in arrays:
            where = ("a matrix in the structure file or in the .npz or .op4 'file'"
                     if found is None else f"{found}: name them in [structure.matrix_names]")
            raise ModelError(f"structure.{key}: missing ({where})")
    outputs = table.get("outputs")
    if outputs is not None and not isinstance(outputs, dict):
        raise ModelError(f"structure.outputs: must be a table name = DOF index, got "
                         f"{shown(outputs)}")
    if "interface" in table and "joints" in table:
        raise ModelError("structure.joints: give either interface (one node at G) or joints "
                         "(per base joint), not both")
    if "interface" not in table and "joints" not in table:
        raise ModelError("structure.interface: missing (six DOF indices: x, y, z, rx, ry, rz "
                         "at G; or joints, per base joint)")
    structure = matrices(arrays["M"], arrays["K"], C=arrays.get("C"),
                         modal_damping=table.get("modal_damping"),
                         rayleigh=table.get("rayleigh"),
                         interface=table.get("interface", tuple(range(6))), outputs=outputs,
                         name=name, joints=table.get("joints"))
    if "reduce" not in table:
        return structure
    options = table["reduce"]
    if not isinstance(options, dict):
        raise ModelError("structure.reduce: must be a table like { band_top_hz = 1000.0 } or "
                         f"{{ modes = 200, craig_bampton = true }}, got {shown(options)}")
    bad = [k for k in options if k not in REDUCE_KEYS]
    if bad:
        raise ModelError(f"structure.reduce.{bad[0]}: unknown key (valid: "
                         f"{', '.join(REDUCE_KEYS)})")
    for key in ("residual", "craig_bampton"):
        if not isinstance(options.get(key, False), bool):
            raise ModelError(f"structure.reduce.{key}: must be true or false, got "
                             f"{shown(options[key])}")
    return reduce(structure, n_modes=options.get("modes"),
                  band_top_hz=options.get("band_top_hz"),
                  residual=options.get("residual", False),
                  craig_bampton=options.get("craig_bampton", False))


def _file(value, folder, suffixes) -> Path:
    return referenced_file(value, folder, "structure.file", suffixes,
                           "the structure's matrices or modes")


def _npz(value, folder, keys=None) -> dict:
    path = value if isinstance(value, Path) else _file(value, folder, (".npz",))
    check_npz_sizes(path, "structure.file", MAX_NPZ_ENTRIES)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.array(data[k]) for k in data.files if keys is None or k in keys}
    except (OSError, ValueError) as error:
        raise ModelError(f"structure.file: cannot read {shown(os.fspath(path))} as .npz "
                         f"(a numpy zip archive; {type(error).__name__})") from None


#: The members of one sparse matrix in an ``.npz`` (``scipy.sparse.save_npz``'s, or with a
#: prefix ``M_``, ``K_``, ``C_`` for several in one file).
SPARSE_MEMBERS = ("data", "indices", "indptr", "shape")


def _sparse_members(arrays: dict, prefix: str, where: str):
    """The CSR or CSC matrix held by ``prefix + data``, ``indices``, ``indptr``, ``shape``
    (and ``format``: ``csr`` default, ``csc``), validated."""
    import scipy.sparse

    missing = [k for k in SPARSE_MEMBERS if prefix + k not in arrays]
    if missing:
        raise ModelError(f"{where}: a sparse matrix {prefix.rstrip('_') or 'in the file'} "
                         f"needs {', '.join(prefix + k for k in SPARSE_MEMBERS)}; "
                         f"{prefix + missing[0]} is missing")
    form = arrays.get(prefix + "format", np.array("csr"))
    form = form.item() if isinstance(form, np.ndarray) else form
    form = form.decode() if isinstance(form, bytes) else str(form)
    if form not in ("csr", "csc"):
        raise ModelError(f"{where}: {prefix}format must be csr or csc, got {shown(form)}")
    shape = np.asarray(arrays[prefix + "shape"])
    if shape.shape != (2,) or shape.dtype.kind not in "iu" or np.any(shape < 1):
        raise ModelError(f"{where}: {prefix}shape must be two positive integers, got "
                         f"{shown(shape.tolist())}")
    data = np.asarray(arrays[prefix + "data"])
    if data.dtype.kind not in "fiu":
        raise ModelError(f"{where}: {prefix}data must be real numbers{_DAMPING_HINT}, got "
                         f"dtype {data.dtype}")
    kind = scipy.sparse.csr_array if form == "csr" else scipy.sparse.csc_array
    try:
        a = kind((data.astype(float), np.asarray(arrays[prefix + "indices"]),
                  np.asarray(arrays[prefix + "indptr"])), shape=tuple(int(x) for x in shape))
        a.check_format(full_check=True)
    except (ValueError, TypeError) as error:
        raise ModelError(f"{where}: {prefix.rstrip('_') or 'the matrix'} is not a valid "
                         f"{form} matrix ({error})") from None
    return a


def _sparse_file(value, folder, role: str):
    """A matrix given as its own ``.npz`` (``scipy.sparse.save_npz``)."""
    path = _file(value, folder, (".npz",))
    arrays = _npz(path, folder)
    return _sparse_members(arrays, "", f"structure.{role}: {path.name}")


def _matrix_file(value, names, folder, sparse: bool = False) -> tuple:
    """M, K (and C) of an .npz or .op4 file, picked by ``names`` or :data:`MATRIX_NAMES`;
    and what the file holds, for a message (``sparse``: an OP4 file read as sparse
    arrays, for a structure to be reduced)."""
    path = _file(value, folder, (".npz", ".op4"))
    if path.suffix.lower() == ".op4":
        arrays = read_op4(path, "structure.file", sparse=sparse)
    else:
        arrays = _npz(path, folder)
        for key in [k[:-len("_indptr")] for k in arrays if k.endswith("_indptr")]:
            members = [key + "_" + m for m in (*SPARSE_MEMBERS, "format")]
            arrays[key] = _sparse_members(arrays, key + "_", f"structure.file: {path.name}")
            for m in members:
                arrays.pop(m, None)
    found = f"{path.name} has {', '.join(arrays) or 'no arrays'}"
    if names is None:
        complete = [r for r in MATRIX_NAMES if r[0] in arrays and r[1] in arrays]
        partial = [r for r in MATRIX_NAMES if r[0] in arrays or r[1] in arrays]
        roles = (complete or partial or [()])[0]
        picked = {k: v for k, v in zip("MKC", roles) if v in arrays}
    else:
        if not isinstance(names, dict):
            raise ModelError("structure.matrix_names: must be a table like { M = \"MAA\", K "
                             f"= \"KAA\" }}, got {shown(names)}")
        for role, name in names.items():
            if role not in ("M", "K", "C"):
                raise ModelError(f"structure.matrix_names.{role}: unknown (valid: M, K, C)")
            if not isinstance(name, str) or name not in arrays:
                raise ModelError(f"structure.matrix_names.{role}: {shown(name)} is not in the "
                                 f"file ({found})")
        picked = dict(names)
    out = {}
    for role, name in picked.items():
        if _is_sparse(arrays[name]):
            out[role] = arrays[name]
            continue
        try:
            out[role] = real_array(arrays[name], f"structure.file: {path.name}: matrix "
                                   f"{name!r} ({role})", _DAMPING_HINT)
        except (TypeError, ValueError) as error:
            if isinstance(error, ModelError):
                raise
            out[role] = arrays[name]  # not numbers: _square says so, naming the role
    return out, found


def _rows(structure) -> tuple:
    """The DOFs of the coupling rows: the interface (or joints), then the outputs."""
    if structure.joints is not None:
        joints = [list(j) for j in structure.joints]
    else:
        joints = None
    return joints, list(structure.output_dofs.values())


def _damping_ratios(structure, phi, w2, modal_damping):
    """Each kept mode's damping ratio: given, the structure's deferred modal damping, or
    its ``C`` projected on the modes (which must be diagonal there: modal or Rayleigh)."""
    if modal_damping is not None:
        zeta = np.broadcast_to(np.asarray(modal_damping, float), w2.shape)
        if not np.all(np.isfinite(zeta)) or np.any(zeta < 0):
            raise ModelError(f"reduce.modal_damping: must be ratios >= 0, got "
                             f"{shown(modal_damping)}")
        return zeta
    if getattr(structure, "modal_damping", None) is not None:
        zeta = np.asarray(structure.modal_damping, float)
        return np.broadcast_to(zeta, w2.shape) if zeta.ndim == 0 else zeta[:len(w2)]
    Cm = phi.T @ (structure.C @ phi)
    diagonal = np.diag(Cm).copy()
    off = np.abs(Cm - np.diag(diagonal)).max(initial=0.0)
    if off > 1e-8 * max(np.abs(diagonal).max(initial=0.0), 1e-300):
        raise ModelError("structure.C: not diagonal in the kept modes (non-proportional "
                         "damping); give modal_damping or rayleigh, or reduce with "
                         "craig_bampton=True")
    omega = np.sqrt(np.clip(w2, 0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(omega > 0, diagonal / (2 * omega), 0.0)


def reduce(structure, n_modes=None, band_top_hz=None, residual: bool = False,
           craig_bampton: bool = False, modal_damping=None,
           margin: float = MODE_MARGIN) -> Structure:
    """A ``matrices`` structure reduced to its lowest modes, or to its Craig-Bampton form.

    Modes (default): a ``modal`` structure with the kept modes' mass-normalised shapes at
    the interface (or joints) and the outputs, their damping ratios (``modal_damping``,
    the structure's own modal damping, or its ``C`` projected on them, exact for Rayleigh
    damping) and, with ``residual``, the truncated modes' static flexibility over those
    rows, ``R = S K^-1 S^T - Phi Lambda^-1 Phi^T`` (K regular: no rigid-body modes).

    Craig-Bampton: the interface (or joint) and output DOFs kept as physical DOFs, the
    others as static constraint modes ``-K_ii^-1 K_ib`` plus the lowest fixed-interface
    modes; a dense ``matrices`` structure of (kept DOFs + modes), damping projected
    (``C`` or Rayleigh) or modal on the reduced model.

    Parameters
    ----------
    structure : Structure
        A ``matrices`` structure, dense or sparse (:func:`hexlin.structure.matrices`).
    n_modes : int, optional
        Modes kept (fixed-interface modes for Craig-Bampton).
    band_top_hz : float, optional
        Instead of ``n_modes``: the modes a band up to this frequency needs (Hz), the
        lowest up to the first at or above ``margin`` times it.
    residual : bool
        Add the residual flexibility (modes only).
    craig_bampton : bool
        The Craig-Bampton form instead of modes.
    modal_damping : float or array_like, optional
        Damping ratio of every kept mode (one for all or one a mode).
    margin : float
        See ``band_top_hz``.

    Returns
    -------
    Structure

    Examples
    --------
    >>> from hexlin.structure import reduce
    >>> from hexlin.structure.examples import panel
    >>> reduce(panel(), n_modes=20).n
    20
    """
    if not isinstance(structure, Structure) or structure.kind != "matrices":
        raise ModelError("reduce: needs a matrices structure (M, K), got "
                         f"{getattr(structure, 'kind', type(structure).__name__)}")
    if craig_bampton and residual:
        raise ModelError("reduce.residual: a Craig-Bampton form keeps its interface DOFs "
                         "(nothing truncated at them); give residual only for modes")
    joints, outputs = _rows(structure)
    names = list(structure.output_dofs)
    if craig_bampton:
        return _craig_bampton(structure, joints, outputs, names, n_modes, band_top_hz,
                              modal_damping, margin)
    w2, phi = lowest_modes(structure.M, structure.K, n_modes, band_top_hz, margin)
    zeta = _damping_ratios(structure, phi, w2, modal_damping)
    rows = ([d for j in joints for d in j] if joints is not None
            else list(structure.interface)) + outputs
    R = None
    if residual:
        if np.any(w2 <= 1e-12 * max(w2.max(), 1e-300)):
            raise ModelError("reduce.residual: the structure has rigid-body modes (K "
                             "singular): its static flexibility needs inertia relief, not "
                             "provided")
        lu, _ = factor(structure.K)
        pick = np.zeros((structure.n, len(rows)))
        pick[rows, np.arange(len(rows))] = 1.0
        static = pick.T @ lu.solve(pick)
        R = static - phi[rows] / w2 @ phi[rows].T
        sigma, U = np.linalg.eigh((R + R.T) / 2)
        R = (U * np.clip(sigma, 0, None)) @ U.T
    freq = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    out = phi[outputs]
    if joints is not None:
        shapes = np.zeros((len(joints), 6, len(w2)))
        for i, j in enumerate(joints):
            shapes[i, :len(j)] = phi[j]
        if R is not None and any(len(j) == 3 for j in joints):
            raise ModelError("reduce.residual: three-DOF joints with a residual flexibility "
                             "(its rows are six a joint); give six DOFs a joint")
        return modal(freq, zeta, joints=shapes, outputs=out, output_names=names,
                     name=structure.name, residual=R)
    return modal(freq, zeta, interface=phi[list(structure.interface)], outputs=out,
                 output_names=names, name=structure.name, residual=R)


def _craig_bampton(structure, joints, outputs, names, n_modes, band_top_hz, modal_damping,
                   margin) -> Structure:
    """The Craig-Bampton form (see :func:`reduce`)."""
    import scipy.sparse

    M, K = scipy.sparse.csc_array(structure.M), scipy.sparse.csc_array(structure.K)
    n = structure.n
    kept = ([d for j in joints for d in j] if joints is not None
            else list(structure.interface)) + outputs
    boundary = list(dict.fromkeys(kept))
    inner = np.setdiff1d(np.arange(n), boundary)
    Kii, Kib = K[inner][:, inner], K[inner][:, boundary]
    Mii = M[inner][:, inner]
    lu, _ = factor(Kii, "structure.K (interior DOFs)")
    psi = -lu.solve(Kib.toarray())
    w2, phi = lowest_modes(Mii, Kii, n_modes, band_top_hz, margin)
    nb = len(boundary)
    T = np.zeros((n, nb + len(w2)))
    T[boundary, np.arange(nb)] = 1.0
    T[np.ix_(inner, np.arange(nb))] = psi
    T[np.ix_(inner, nb + np.arange(len(w2)))] = phi
    Mr, Kr = T.T @ (M @ T), T.T @ (K @ T)
    Mr, Kr = (Mr + Mr.T) / 2, (Kr + Kr.T) / 2
    where = {d: k for k, d in enumerate(boundary)}
    options = {}
    if modal_damping is not None:
        options["modal_damping"] = modal_damping
    elif getattr(structure, "modal_damping", None) is not None:
        options["modal_damping"] = structure.modal_damping
    else:
        C = scipy.sparse.csc_array(structure.C) if not isinstance(structure.C, np.ndarray) \
            else structure.C
        options["C"] = T.T @ (C @ T)
        options["C"] = (options["C"] + options["C"].T) / 2
    common = {"outputs": {k: where[d] for k, d in zip(names, outputs)},
              "name": f"{structure.name} (Craig-Bampton)"}
    if joints is not None:
        common["joints"] = [[where[d] for d in j] for j in joints]
    else:
        common["interface"] = [where[d] for d in structure.interface]
    return matrices(Mr, Kr, **options, **common)


def load_structure(source) -> Structure:
    """A structure file (TOML, format in the README, "The isolator on a structure").

    Parameters
    ----------
    source : path-like, Structure or FRFStructure
        The ``.toml`` file (a structure is returned as it is).

    Returns
    -------
    Structure or FRFStructure
    """
    if isinstance(source, (Structure, FRFStructure)):
        return source
    path = Path(os.fspath(source))
    if path.suffix.lower() != ".toml":
        raise ModelError(f"structure: {shown(os.fspath(source))} is not a .toml structure file")
    return structure_from_dict(read_toml(path, "structure"), name=path.stem,
                               folder=path.parent)
