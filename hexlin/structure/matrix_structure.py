"""Structures given by mass, damping and stiffness matrices (``kind = "matrices"``).

:class:`MatrixStructure` holds ``M x'' + C x' + K x = f`` in the structure's DOFs ``x``
(a reduced finite-element model, say), dense or, above :data:`MAX_DOF` DOFs,
``scipy.sparse`` (coupled through its reduction, :func:`hexlin.structure.reduced.reduce`), with
an interface of six DOFs at G or one port a base joint and named output DOFs;
:func:`matrices` builds one from arrays and a damping model (a matrix ``C``, modal
damping or Rayleigh), everything validated as data. A rigid body
(:class:`~hexlin.structure.rigid_structure.RigidStructure`) and normal modes
(:class:`~hexlin.structure.modal_structure.ModalStructure`) are matrix structures too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..description.validate import indices, real_array
from ..errors import ModelError, shown
from ..validation import number
from ..kinematics import transport
from .base import Structure
from .reduction import factor

#: Largest structure (DOFs, or modes of a modal structure) accepted: the checks and the
#: coupled eigenvalue problem cost O(n^3), about a minute at 4,000 DOFs on one core (an
#: hour at 20,000), and 128 MB per matrix. A reduced FE model (Craig-Bampton) is far
#: smaller.
MAX_DOF = 4_000
#: Largest sparse structure accepted (DOFs): it is coupled through its reduction
#: (:func:`hexlin.structure.reduced.reduce`), whose factorisation and Lanczos basis scale with it.
MAX_SPARSE_DOF = 1_000_000


@dataclass(frozen=True, eq=False)
class MatrixStructure(Structure):
    """A structure given by its matrices: ``M x'' + C x' + K x = f`` in its DOFs ``x``.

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
        (:func:`hexlin.structure.reduced.reduce`); ``C`` is then zero. None otherwise.

    A ``matrices`` structure larger than :data:`MAX_DOF` keeps ``M, C, K`` as
    ``scipy.sparse`` arrays (checked cheaply: shape, finite entries, symmetry, the sign
    of the diagonals; definiteness by the factorisation of its reduction) and is coupled
    through its modes or Craig-Bampton form (:func:`hexlin.structure.reduced.reduce`).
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

    KIND = "matrices"

    @property
    def sparse(self) -> bool:
        """Whether ``M, C, K`` are ``scipy.sparse`` arrays (a large ``matrices`` structure)."""
        return _is_sparse(self.M)

    def __post_init__(self):
        if self.kind != self.KIND:
            raise ModelError(f"structure.kind: a {type(self).__name__} is of kind "
                             f"{self.KIND!r}, got {shown(self.kind)}")
        if self.residual is not None and self.KIND != "modal":
            raise ModelError("structure.residual: only a modal structure takes a residual "
                             "flexibility")
        if self.shapes is not None and self.KIND != "modal":
            raise ModelError("structure.shapes: only a modal structure has mode shapes")
        if _is_sparse(self.M):
            self._check_sparse()
            return
        M, K, C = (_square(getattr(self, k), k) for k in ("M", "K", "C"))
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

    @property
    def n(self) -> int:
        """Number of DOFs."""
        return self.M.shape[0]

    @property
    def per_joint(self) -> bool:
        """Whether each base joint has its own interface DOFs."""
        return self.joints is not None

    def joint_widths(self) -> tuple:
        """Interface DOFs of each base joint (3 or 6), for a per-joint interface.

        Returns
        -------
        tuple of int
        """
        return tuple(len(j) for j in self.joints)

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
        S = np.zeros((6, self.n))
        S[np.arange(6), list(self.interface)] = 1.0
        if self.cm is None:
            return S
        return transport(np.asarray(reference_point, float) - self.cm) @ S

    def to_dict(self) -> dict:
        """The structure as plain data (the matrices by size only).

        Returns
        -------
        dict
        """
        out = {"kind": self.kind, "name": self.name, "dof": self.n, "free": self.free,
               "outputs": dict(self.output_dofs)}
        if self.joints is None:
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
        T = np.zeros((6 * len(self.joints), self.n))
        for i, dofs in enumerate(self.joints):
            T[6 * i + np.arange(len(dofs)), list(dofs)] = 1.0
        return T

    def dof_receptance(self, frequency_hz, columns) -> np.ndarray:
        """``(K - omega^2 M + i omega C)^-1 columns`` at each frequency (a sparse
        structure: one sparse LU factorisation a frequency).

        Parameters
        ----------
        frequency_hz : array_like, shape (n_f,)
            Frequencies (Hz).
        columns : ndarray, shape (n, m)
            Where the loads act.

        Returns
        -------
        ndarray, shape (n_f, n, m), complex
        """
        w = 2 * np.pi * np.atleast_1d(np.asarray(frequency_hz, float))
        B = np.asarray(columns)
        if self.sparse:
            import scipy.sparse.linalg

            return np.array([scipy.sparse.linalg.splu(scipy.sparse.csc_array(
                self.K - x * x * self.M + 1j * x * self.C)).solve(B.astype(complex))
                for x in w])
        x = w[:, None, None]
        return np.linalg.solve(self.K - x ** 2 * self.M + 1j * x * self.C, B)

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


def matrices(M, K, C=None, modal_damping=None, rayleigh=None, interface=tuple(range(6)),
             outputs=None, name="structure", joints=None) -> MatrixStructure:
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
        Per-joint interface instead of ``interface`` (see :class:`MatrixStructure`): each
        base joint moves with its own DOFs (requires ideal joints).

    Returns
    -------
    Structure

    Notes
    -----
    ``M``, ``K`` and ``C`` may be ``scipy.sparse`` matrices: up to :data:`MAX_DOF` DOFs
    they are made dense (exactly the structure of the same dense arrays); larger ones stay
    sparse, to be reduced to their modes or Craig-Bampton form before coupling
    (:func:`hexlin.structure.reduced.reduce`; ``modal_damping`` is then applied to the kept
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
    return MatrixStructure(M=Ma, C=Ca, K=Ka, kind="matrices", interface=interface,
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
    return MatrixStructure(M=Ms, C=Cs, K=Ks, kind="matrices", interface=interface,
                     output_dofs=dict(outputs or {}), name=name, joints=joints,
                     modal_damping=zeta)


__all__ = ["MAX_DOF", "MAX_SPARSE_DOF", "MatrixStructure", "matrices"]
