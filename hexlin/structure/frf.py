"""Structures given by measured or computed FRFs (``kind = "frf"``), and UFF 58 files.

The FRFs are **receptances**: displacement per force (m/N), rotation per force (rad/N),
displacement per moment (m/(N m)) and rotation per moment (rad/(N m)), SI units, on a
frequency grid (Hz), as one complex matrix ``H_s[k]`` a frequency over the structure's
DOFs: the interface (six DOFs at G: x, y, z, rx, ry, rz, world axes; or six DOFs per
base joint, in link order, or three, the translations, for joints that resist no
rotation) and the output DOFs (an instrument). Mobilities (m/s/N ...) and accelerances
(m/s^2/N ...) are turned into receptances on reading: in a UFF file by the records'
ordinate data types, in an ``.npz`` or the Python API as ``quantity`` says. Units are SI:
a UFF record whose unit labels name anything else (``g/N``, ``in/lbf``, ``mm``) is
refused, as is a declared ``quantity`` the records contradict.

The coupling (:class:`hexlin.structure.CoupledSystem`) is frequency-based
substructuring: with the isolator's base-port dynamic stiffness ``Z_i = -Tz^T H_bz Tz``
(``H_bz``: base wrench per base motion) and the structure's receptance, the structure's
motion is ``x = (I + H_s Z_i)^{-1} H_s (Tz^T H_bw w + S^T f)``, one batched
``np.linalg.solve`` over the whole grid. Requested frequencies between grid points are
interpolated linearly (real and imaginary parts); on the grid points the FRFs are used
as given. A request outside the grid is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..description.validate import indices, real_array
from ..errors import ModelError, shown
from ..io.files import referenced_file
from .base import Structure
from ..io.npz import read_npz
# read_uff58 and write_uff58 stay importable from here (hexlin.structure exports them)
from ..io.uff import QUANTITIES, read_uff58, write_uff58  # noqa: F401


#: Largest array of an FRF ``.npz`` (entries): 2^24 complex receptances (268 MB), e.g.
#: 4096 frequencies x 64 x 64 DOFs; the array headers are checked before anything is
#: read, so a small compressed file cannot declare gigabytes.
MAX_FRF_ENTRIES = 2 ** 24


@dataclass(frozen=True, eq=False)
class FRFStructure(Structure):
    """A structure known by its receptance FRFs at the interface and output DOFs.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_f,)
        The grid (Hz), increasing, > 0.
    receptance : ndarray, shape (n_f, n, n), complex
        Rows and columns: the interface DOFs (6, or 3 or 6 per base joint), then the
        outputs (m/N, rad/N, m/(N m), rad/(N m)).
    n_interface : int
        Number of interface rows (6 at G, or the sum of ``widths``).
    per_joint : bool
        Whether the interface rows are per base joint.
    output_dofs : dict
        Output name -> its row among the output rows.
    name : str
    kind : str
        ``frf``.
    widths : tuple of int, or None
        Interface rows of each base joint (3: translations only, 6: and rotations), for
        a per-joint interface; None: six each.
    """

    frequency_hz: np.ndarray
    receptance: np.ndarray
    n_interface: int = 6
    per_joint: bool = False
    output_dofs: dict = field(default_factory=dict)
    name: str = "structure"
    kind: str = "frf"
    widths: tuple | None = None

    KIND = "frf"

    @property
    def rigid_body_modes(self) -> int:
        """Not known from FRFs: a ModelError (an FRF structure has no modes)."""
        raise ModelError("structure.kind: an frf structure has no modes (no poles); its "
                         "rigid-body motions are in its FRFs")

    def dof_receptance(self, frequency_hz, columns) -> np.ndarray:
        """The FRFs on ``frequency_hz`` (:meth:`at`) times ``columns``.

        Parameters
        ----------
        frequency_hz : array_like, shape (n_f,)
            Frequencies (Hz) inside the grid.
        columns : ndarray, shape (n, m)
            Where the loads act.

        Returns
        -------
        ndarray, shape (n_f, n, m), complex
        """
        return self.at(np.atleast_1d(np.asarray(frequency_hz, float))) @ np.asarray(columns)

    @property
    def n(self) -> int:
        """Number of DOFs (interface and outputs)."""
        return self.receptance.shape[1]

    def joint_widths(self) -> tuple:
        """Interface DOFs of each base joint (3 or 6)."""
        return self.widths if self.widths is not None else (6,) * (self.n_interface // 6)

    def interface_map(self, reference_point=None) -> np.ndarray:
        """Rows picking the interface DOFs (the interface is at G already).

        Parameters
        ----------
        reference_point : array_like, optional
            Unused (the FRFs are given at G).

        Returns
        -------
        ndarray, shape (n_interface, n)
        """
        return np.eye(self.n_interface, self.n)

    def joint_map(self) -> np.ndarray:
        """Rows picking the per-joint interface DOFs (6 rows a joint; the rotation rows of
        a three-DOF joint are zero).

        Returns
        -------
        ndarray, shape (6 n_joints, n)
        """
        if not self.per_joint:
            raise ModelError("structure.joints: this structure has its interface at G")
        widths = self.joint_widths()
        T = np.zeros((6 * len(widths), self.n))
        start = np.cumsum((0,) + tuple(widths))
        for i, width in enumerate(widths):
            T[6 * i + np.arange(width), start[i] + np.arange(width)] = 1.0
        return T

    def _output_columns(self):
        """The output DOFs follow the interface's in ``x``."""
        return self.n_interface + np.array(list(self.output_dofs.values()), int)

    def at(self, frequency_hz) -> np.ndarray:
        """The receptance on ``frequency_hz`` (linear between grid points, exact on them).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz) inside the grid.

        Returns
        -------
        ndarray, shape (len(frequency_hz), n, n), complex
        """
        f = np.asarray(frequency_hz, float)
        grid = self.frequency_hz
        lo, hi = grid[0] * (1 - 1e-12), grid[-1] * (1 + 1e-12)
        if f.min() < lo or f.max() > hi:
            raise ModelError(f"structure.frequency_hz: the FRFs cover {grid[0]:g}-{grid[-1]:g} "
                             f"Hz, the request asks for {f.min():g}-{f.max():g} Hz")
        f = np.clip(f, grid[0], grid[-1])
        if len(grid) == 1:
            return np.broadcast_to(self.receptance[0], (len(f), self.n, self.n)).copy()
        k = np.clip(np.searchsorted(grid, f, side="left"), 1, len(grid) - 1)
        t = ((f - grid[k - 1]) / (grid[k] - grid[k - 1]))[:, None, None]
        return (1 - t) * self.receptance[k - 1] + t * self.receptance[k]

    def to_dict(self) -> dict:
        """The structure as plain data (the FRFs by size only).

        Returns
        -------
        dict
        """
        return {"kind": "frf", "name": self.name, "dof": self.n,
                "frequency_hz": [float(self.frequency_hz[0]), float(self.frequency_hz[-1])],
                "points": len(self.frequency_hz), "outputs": dict(self.output_dofs),
                "joints" if self.per_joint else "interface": "receptance rows"}


def frf(frequency_hz, receptance, interface=None, joints=None, outputs=None,
        name="structure", quantity="receptance") -> FRFStructure:
    """A structure from FRFs: receptances (displacement per force, m/N and so on), or
    mobilities or accelerances turned into receptances.

    Parameters
    ----------
    frequency_hz : array_like, shape (n_f,)
        Increasing frequencies (Hz), > 0.
    receptance : array_like, shape (n_f, n, n)
        Complex FRFs over the structure's measured DOFs, as ``quantity`` says.
    interface : sequence of int, optional
        Six 0-based DOF indices: x, y, z, rx, ry, rz of the interface node at G (world
        axes).
    joints : sequence of sequence of int, optional
        Instead of ``interface``: per base joint, in link order, its six DOFs (x, y, z,
        rx, ry, rz) or its three translations (x, y, z: the joint's rotation is not
        carried, exact for spherical base joints, refused on coupling for joints that
        resist rotation).
    outputs : dict, optional
        Name -> DOF index of the output DOFs (an instrument).
    name : str
        A label.
    quantity : str
        What ``receptance`` holds: ``receptance`` (m/N ...), ``mobility`` (m/s/N ...,
        divided by ``i omega``) or ``accelerance`` (m/s^2/N ..., divided by
        ``-omega^2``).

    Returns
    -------
    FRFStructure
    """
    try:
        f = real_array(frequency_hz, "structure.frequency_hz").ravel()
    except ModelError:
        raise
    except (TypeError, ValueError):
        raise ModelError("structure.frequency_hz: must be a list of numbers (Hz)") from None
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0) or np.any(np.diff(f) <= 0):
        raise ModelError("structure.frequency_hz: must be finite, > 0 Hz and increasing")
    try:
        H = np.asarray(receptance, dtype=complex)
    except (TypeError, ValueError):
        raise ModelError("structure.receptance: must be an array of (complex) numbers") \
            from None
    if H.ndim != 3 or H.shape[0] != f.size or H.shape[1] != H.shape[2]:
        raise ModelError(f"structure.receptance: must be n_f x n x n ({f.size} frequencies), "
                         f"got shape {' x '.join(map(str, H.shape))}")
    if not np.all(np.isfinite(H)):
        raise ModelError("structure.receptance: has non-finite entries")
    if quantity not in QUANTITIES:
        raise ModelError(f"structure.quantity: must be one of {', '.join(QUANTITIES)}, got "
                         f"{shown(quantity)}")
    w = (2 * np.pi * f)[:, None, None]
    H = {"receptance": H, "mobility": H / (1j * w), "accelerance": -H / w ** 2}[quantity]
    n = H.shape[1]
    if (interface is None) == (joints is None):
        raise ModelError("structure.interface: give the interface DOFs at G (interface) or "
                         "six DOFs per base joint (joints), one of them")
    if interface is not None:
        rows = list(indices(interface, n, "structure.interface"))
        if len(rows) != 6:
            raise ModelError("structure.interface: must list six DOFs (x, y, z, rx, ry, rz "
                             f"at G), got {len(rows)}")
    else:
        if not isinstance(joints, (list, tuple, np.ndarray)) or len(joints) == 0:
            raise ModelError("structure.joints: must be a list (one entry per base joint) of "
                             f"six DOF indices, got {shown(joints)}")
        rows, widths = [], []
        for i, j in enumerate(joints):
            dofs = indices(j, n, f"structure.joints[{i}]")
            if len(dofs) not in (3, 6):
                raise ModelError(f"structure.joints[{i}]: must list 6 DOFs (x, y, z, rx, ry, "
                                 f"rz) or 3 (x, y, z), got {len(dofs)}")
            rows += dofs
            widths.append(len(dofs))
    if outputs is not None and not isinstance(outputs, dict):
        raise ModelError(f"structure.outputs: must be a table name = DOF index, got "
                         f"{shown(outputs)}")
    names = {}
    for key, index in (outputs or {}).items():
        if not (isinstance(key, str) and key.isidentifier()):
            raise ModelError(f"structure.outputs: {shown(key)} is not a name (letters, digits, "
                             "_)")
        names[key] = indices([index], n, f"structure.outputs.{key}")[0]
    pick = rows + list(names.values())
    if len(set(pick)) != len(pick):
        raise ModelError(f"structure.interface: a DOF is listed twice among the interface "
                         f"and output DOFs {pick}")
    return FRFStructure(frequency_hz=f, receptance=H[:, pick][:, :, pick],
                        n_interface=len(rows), per_joint=joints is not None,
                        output_dofs={k: i for i, k in enumerate(names)}, name=name,
                        widths=tuple(widths) if joints is not None else None)


def load_frf(table, folder, name) -> FRFStructure:
    """The ``kind = "frf"`` table of a structure file.

    Parameters
    ----------
    table : dict
        The ``[structure]`` table: ``file`` (``.npz`` with ``frequency_hz`` and
        ``receptance``, or a UFF 58 ``.uff`` / ``.unv``), ``interface`` or ``joints``,
        optional ``outputs`` and ``quantity`` (what the npz's ``receptance`` holds:
        ``receptance``, ``mobility`` or ``accelerance``; for a UFF file the records'
        ordinate types say, and a declared quantity they contradict is refused).
    folder : path-like or None
        Where a relative ``file`` is looked up.
    name : str
        A label.

    Returns
    -------
    FRFStructure
    """
    value = table.get("file")
    if not isinstance(value, str):
        raise ModelError("structure.file: missing or not a path (an .npz with frequency_hz "
                         "and receptance, or a UFF 58 .uff/.unv file)")
    path = referenced_file(value, folder, "structure.file", (".npz", ".uff", ".unv"),
                           "FRFs: an .npz with frequency_hz and receptance, or UFF 58")
    suffix = path.suffix.lower()
    quantity = table.get("quantity", "receptance")
    if quantity not in QUANTITIES:
        raise ModelError(f"structure.quantity: must be one of {', '.join(QUANTITIES)}, got "
                         f"{shown(quantity)}")
    if suffix in (".uff", ".unv"):
        f, H, _ = read_uff58(path, table.get("quantity"))
        quantity = "receptance"
    elif suffix == ".npz":
        data = read_npz(path, "structure.file", MAX_FRF_ENTRIES, ("frequency_hz", "receptance"))
        if "frequency_hz" not in data or "receptance" not in data:
            raise ModelError("structure.file: the npz needs frequency_hz and receptance")
        f, H = data["frequency_hz"], data["receptance"]
    else:
        raise ModelError(f"structure.file: must end in .npz, .uff or .unv, got {shown(value)}")
    return frf(f, H, interface=table.get("interface"), joints=table.get("joints"),
               outputs=table.get("outputs"), name=name, quantity=quantity)


__all__ = ["FRFStructure", "frf", "load_frf"]
