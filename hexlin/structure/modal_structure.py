"""A structure given by its normal modes (``kind = "modal"``), with an optional residual.

In modal coordinates ``eta`` the structure is ``eta'' + 2 zeta omega eta' + omega^2 eta
= Phi^T f`` (``M = I``, ``C``, ``K`` diagonal); the mass-normalised mode shapes ``Phi``
are known at the rows that matter only: the interface (six rows at G) or the base joints
(six rows a joint), then the outputs. The residual flexibility ``R`` of the truncated
modes, when given, adds their static receptance over those rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..description.validate import real_array
from ..errors import ModelError, shown
from .matrix_structure import (_DAMPING_HINT, MAX_DOF, MatrixStructure, _definite, _number, _shape,
                       _symmetric, _vector)

#: Largest entry of a modal structure's residual flexibility (m/N, rad/(N m)): a
#: physical one is below 1e-3; from about 1e200 the coupled descriptor pencil overflows
#: (``ggev did not converge``).
MAX_RESIDUAL = 1e100


@dataclass(frozen=True, eq=False)
class ModalStructure(MatrixStructure):
    """Normal modes: ``M = I``, ``C = diag(2 zeta omega)``, ``K = diag(omega^2)`` over the
    modes, ``shapes`` at the interface (or joints) and outputs, ``residual`` the
    truncated modes' static receptance over those rows (or None). Built by
    :func:`modal` (or :func:`hexlin.structure.reduced.reduce`).

    Attributes
    ----------
    M, C, K : ndarray, shape (n_modes, n_modes)
        ``I``, ``diag(2 zeta omega)``, ``diag(omega^2)``.
    kind : str
        ``modal``.
    shapes : dict
        The mass-normalised mode shapes: ``"interface"`` (6 rows at G) or ``"joints"``
        (6 rows a base joint), and ``"outputs"``, each of shape (rows, n_modes).
    residual : ndarray or None
        The residual flexibility over the shapes' rows (ports, then outputs), SI.
    output_dofs : dict
        Output name -> its row of ``shapes["outputs"]``.
    cm, interface, name, joints, modal_damping
        As :class:`~hexlin.structure.matrix_structure.MatrixStructure` (unused by modes:
        the shapes give the ports).
    """

    kind: str = "modal"

    KIND = "modal"

    def __post_init__(self):
        if self.shapes is None:
            raise ModelError("structure.shapes: a modal structure needs its mode shapes")
        self._check_shapes(np.shape(self.M)[0])
        super().__post_init__()
        if self.residual is not None:
            rows = sum(len(v) for k, v in self.shapes.items())
            object.__setattr__(self, "residual", _residual(self.residual, rows))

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
    def per_joint(self) -> bool:
        """Whether the shapes are given at each base joint (not at G)."""
        return "joints" in self.shapes

    def joint_widths(self) -> tuple:
        """Six interface rows a base joint.

        Returns
        -------
        tuple of int
        """
        return (6,) * (len(self.shapes["joints"]) // 6)

    def interface_map(self, reference_point) -> np.ndarray:
        """The mode shapes at G.

        Parameters
        ----------
        reference_point : array_like, shape (3,)
            G (the shapes are given there already).

        Returns
        -------
        ndarray, shape (6, n_modes)
        """
        return self.shapes["interface"]

    def joint_map(self) -> np.ndarray:
        """The mode shapes at the base joints, six rows a joint.

        Returns
        -------
        ndarray, shape (6 n_joints, n_modes)
        """
        if not self.per_joint:
            raise ModelError("structure.joints: this structure has its interface at G")
        return self.shapes["joints"]

    def output_map(self) -> np.ndarray:
        """The mode shapes at the named outputs.

        Returns
        -------
        ndarray, shape (n_out, n_modes)
        """
        return self.shapes["outputs"][list(self.output_dofs.values())]

    def port_receptance(self, frequency_hz, reference_point=None) -> np.ndarray:
        """The receptance at the ports and outputs: the kept modes' sum plus the residual
        flexibility (:meth:`hexlin.structure.base.Structure.port_receptance`).

        Parameters
        ----------
        frequency_hz : array_like, shape (n_f,)
            Frequencies (Hz).
        reference_point : array_like, shape (3,), optional
            Unused (the shapes are given at G or at the joints).

        Returns
        -------
        ndarray, shape (n_f, n_rows, n_rows), complex
        """
        H = super().port_receptance(frequency_hz, reference_point)
        if self.residual is None:
            return H
        ports = len(self.shapes["joints" if self.per_joint else "interface"])
        rows = list(range(ports)) + [ports + i for i in self.output_dofs.values()]
        return H + self.residual[np.ix_(rows, rows)]

    def to_dict(self) -> dict:
        """The modes as plain data (the shapes by size only).

        Returns
        -------
        dict
        """
        out = {"kind": self.kind, "name": self.name, "dof": self.n, "free": self.free,
               "outputs": dict(self.output_dofs), "modes": self.n,
               "frequencies_hz": (np.sqrt(np.clip(np.diag(self.K), 0, None))
                                  / (2 * np.pi)).tolist(),
               "joints" if self.per_joint else "interface": "mode shapes"}
        if self.residual is not None:
            out["residual"] = f"{len(self.residual)} x {len(self.residual)}"
        return out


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


def modal(frequencies_hz, modal_damping=0.0, interface=None, joints=None, outputs=None,
          output_names=None, name="structure", residual=None) -> ModalStructure:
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
    ModalStructure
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
        zeta = np.full(nm, _number(modal_damping, "structure.modal_damping"))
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
    return ModalStructure(M=np.eye(nm), C=np.diag(2 * zeta * w), K=np.diag(w ** 2),
                          kind="modal", output_dofs={k: i for i, k in enumerate(names)},
                          name=name, shapes=shapes, residual=residual)


__all__ = ["MAX_RESIDUAL", "ModalStructure", "modal"]
