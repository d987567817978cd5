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
  :func:`hexlin.io.op4.read_op4`): ``M``, ``K``, ``C`` if the file has them,
  else Nastran's ``MAA``, ``KAA``, ``BAA`` or ``MHH``, ``KHH``, ``BHH``
  (:data:`MATRIX_NAMES`), or the names given in ``[structure.matrix_names]``
  (``M = "MGG"``, ...). Instead of ``interface``,
  ``joints`` lists the DOFs of each base joint (per-joint base ports,
  :mod:`hexlin.structure.ports`): a flexible base under the joints.
- ``modal``: natural frequencies, modal damping and mass-normalised mode shapes at the
  interface (or the joints) and the output DOFs
  (:func:`~hexlin.structure.modal_structure.modal`), from an ``.npz``;
  optionally the residual flexibility of the truncated modes (``residual``).
- ``frf``: receptance FRFs (m/N ...) at the interface and output DOFs on a frequency
  grid, from an ``.npz`` or a UFF 58 file (:mod:`hexlin.structure.frf`).

Everything is validated as data: a bad value is one :class:`hexlin.ModelError` line
naming the field.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..description.validate import real_array
from ..errors import ModelError, shown, shown_path
from ..io.files import referenced_file
from ..io.npz import read_npz
from ..io.op4 import read_op4
from ..io.toml import read_toml
# the structures, their constructors and limits stay importable from here
from .base import Structure  # noqa: F401
from .frf import FRFStructure, load_frf
from .matrix_structure import (_DAMPING_HINT, MAX_DOF, MAX_SPARSE_DOF, MatrixStructure,  # noqa: F401
                       _is_sparse, matrices)
from .modal_structure import MAX_RESIDUAL, ModalStructure, modal  # noqa: F401
from .reduced import reduce
from .rigid_structure import RigidStructure, rigid  # noqa: F401

#: The kinds of structure this module reads.
KINDS = Structure.KIND_NAMES
#: Largest array read from a structure's ``.npz`` (entries): a square matrix of
#: :data:`~hexlin.structure.matrix_structure.MAX_DOF`, checked from the array headers
#: before anything is read or inflated (a 200-byte compressed member may declare 20,000 x
#: 20,000).
MAX_NPZ_ENTRIES = MAX_DOF ** 2
#: The names of M, K and C looked for in a matrices file (``.npz`` or ``.op4``) without
#: ``[structure.matrix_names]``, in this order: hexlin's own, then Nastran's a-set
#: (``MAA``, ``KAA``, damping ``BAA``) and modal (``MHH``, ``KHH``, ``BHH``) matrices.
MATRIX_NAMES = (("M", "K", "C"), ("MAA", "KAA", "BAA"), ("MHH", "KHH", "BHH"))
#: The keys of a ``[structure.reduce]`` table (:func:`hexlin.structure.reduced.reduce`).
REDUCE_KEYS = ("modes", "band_top_hz", "residual", "craig_bampton")
_STRUCTURE_KEYS = {"rigid": ("kind", "name", "mass", "inertia", "cm", "mount"),
                   "matrices": ("kind", "name", "file", "matrix_names", "M", "K", "C",
                                "modal_damping", "rayleigh", "interface", "joints", "outputs",
                                "reduce"),
                   "modal": ("kind", "name", "file", "modal_damping", "outputs"),
                   "frf": ("kind", "name", "file", "interface", "joints", "outputs",
                           "quantity")}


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
    return read_npz(path, "structure.file", MAX_NPZ_ENTRIES, keys)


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


def load_structure(source) -> Structure:
    """A structure file (TOML; format in ``docs/guide/structure.md``, "Structure files").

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
        raise ModelError(f"structure: {shown_path(source)} is not a .toml structure file")
    return structure_from_dict(read_toml(path, "structure"), name=path.stem,
                               folder=path.parent)

