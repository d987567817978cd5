"""Designs: the starting model with parameters changed, as batched descriptions.

A *design* is the starting model with some parameters changed (see
:data:`PARAMETERS`). This module turns parameter columns into what the engines take: one
:class:`~hexlin.description.model.Manipulator` per design (:func:`build`, the exact
path), or for ideal joints the batched description of all designs at once (Sec. 4.4
geometry of :mod:`hexlin.description.geometry`, strut, payload and boundary-condition
columns), assembled by :func:`hexlin.engines.ideal.assemble` (:func:`assemble`) and
evaluated by :mod:`hexlin.engines.batched`. Designs with compliant joints take the
slower path of one :func:`hexlin.engines.linearize` per design.

Designs that the vectorised checks flag (a non-physical value, a geometry that cannot
be built, a payload motion no strut resists, a non-finite result) are rebuilt one by
one through the ordinary model classes and ``linearize``, so that their ``reason`` is
hexlin's exact message.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping

import numpy as np

from ..errors import ModelError
from ..description.geometry import (PRESETS, RESOLVED, TABLE3, hexapod_geometry, hexapod_links,
                                    preset, resolve_lengths_batch)
from ..description.validate import STRUT_LIMITS, within_strut_limits
from ..description.toml import load_model, model_from_dict, read_toml
from ..results import FrequencyResponse
from ..engines.model import LinearModel
from ..engines import ideal
from ..engines.batched import (batch_first_order, batch_response, batch_transfer,  # noqa: F401
                               linear_model_arrays, modes_hf)
from ..engines.ideal import constrained_by_modes, unconstrained  # noqa: F401
from ..conventions import BOUNDARY_CONDITIONS, MOTIONS, check_frequencies, group_signals
from ..description.model import (STRUT_FIELDS, Manipulator, Payload,
                          Strut, joint_from_dict)

HEXAPOD_KEYS = ("L", "r_t", "r_b", "beta", "gamma", "phi_t", "cm_below")
JOINT_KEYS = ("axial", "shear", "bending", "torsion")

#: Every design parameter: Sec. 4.4 geometry, Table 2 strut fields (all links), the
#: payload (mass, principal moments of the body-frame inertia, upward shift of the CM
#: relative to the pins and base), the boundary condition and compliant base-joint
#: stiffnesses (the slower path).
PARAMETERS = (tuple(f"hexapod.{k}" for k in HEXAPOD_KEYS)
              + tuple(f"strut.{k}" for k in STRUT_FIELDS)
              + ("payload.mass", "payload.Ixx", "payload.Iyy", "payload.Izz",
                 "payload.cm_offset", "bc")
              + tuple(f"joint.{k}" for k in JOINT_KEYS))

#: Strut fields that one link can take on its own: ``link<i>.<field>``, ``i`` 1-based
#: (``link3.k``); a per-link value overrides that link's ``strut.<field>``.
LINK_FIELDS = tuple(f for f in STRUT_FIELDS if f != "L")

def link_parameter(name: str):
    """``(link index, 0-based, strut field)`` of a per-link name like ``link3.k``, else None.

    Parameters
    ----------
    name : str

    Returns
    -------
    tuple of (int, str) or None
    """
    head, dot, field = str(name).partition(".")
    if not (dot and head.startswith("link") and head[4:].isdigit() and field in LINK_FIELDS):
        return None
    return int(head[4:]) - 1, field


@dataclasses.dataclass(frozen=True)
class DesignBase:
    """The starting model of a study, with what is needed to vary it.

    Attributes
    ----------
    manipulator : Manipulator
        The starting model.
    hexapod : dict or None
        Its Sec. 4.4 ``[hexapod]`` table (preset or TOML), or None for explicit links.
    explicit_reference : bool
        True if the reference point G was given (then it moves with the hardware);
        otherwise it is the centroid of each design's base joints.
    joint : dict or None
        Its ``[joint]`` table, the defaults of ``joint.*`` parameters.
    """

    manipulator: Manipulator
    hexapod: dict | None = None
    explicit_reference: bool = False
    joint: dict | None = None

    @property
    def strut_mass(self) -> float:
        """Total strut mass of the starting model (kg)."""
        return float(sum(link.strut.m_s for link in self.manipulator.links))


def design_base(model) -> DesignBase:
    """The :class:`DesignBase` of a preset name, a TOML path, a model dict or a Manipulator.

    Parameters
    ----------
    model : str, path-like, mapping or Manipulator
        The starting model.

    Returns
    -------
    DesignBase
    """
    if isinstance(model, DesignBase):
        return model
    if isinstance(model, Manipulator):
        m = model
        centroid = np.mean([link.base_joint for link in m.links], axis=0)
        joints = {repr(link.joint.to_dict()) if link.joint else None for link in m.links}
        joint = m.links[0].joint.to_dict() if len(joints) == 1 and m.links[0].joint else None
        return DesignBase(m, None, not np.allclose(m.reference_point, centroid,
                                                   rtol=0, atol=1e-15), joint)
    if isinstance(model, Mapping):
        m = model_from_dict(model)
        data = model
    else:
        text = str(model)
        if text in TABLE3:
            hexapod = dict(TABLE3[text], cm_below=0.03)
            return DesignBase(preset(text), hexapod, False, None)
        m = load_model(model)
        if text in PRESETS:  # the bipod: explicit links
            return DesignBase(m, None, False, None)
        data = read_toml(text, "model")  # an input error is one line naming it, not OSError
    hexapod = dict(data["hexapod"]) if "hexapod" in data else None
    joint = dict(data["joint"]) if "joint" in data else None
    return DesignBase(m, hexapod, "reference_point" in data, joint)


def check_parameter_names(base: DesignBase, names, where: str = "parameters") -> None:
    """Raise a ModelError for a parameter the starting model cannot vary.

    Parameters
    ----------
    base : DesignBase
    names : iterable of str
    where : str
        Prefix of the message (the field the names came from).
    """
    n_links = len(base.manipulator.links)
    for name in names:
        link = link_parameter(name)
        if link is not None and not 0 <= link[0] < n_links:
            raise ModelError(f"{where}.{name}: the model has links 1-{n_links}")
        if name not in PARAMETERS and link is None:
            raise ModelError(f"{where}.{name}: unknown parameter; valid: "
                             + ", ".join(PARAMETERS) + f", link<i>.<field> (i = 1-{n_links}, "
                             "field " + ", ".join(LINK_FIELDS) + ")")
        if name.startswith("hexapod.") and base.hexapod is None:
            raise ModelError(f"{where}.{name}: the starting model {base.manipulator.name!r} "
                             "has explicit [[links]], not a [hexapod] table (Sec. 4.4); "
                             "hexapod.* parameters need one")


def _lengths(base_hexapod: dict, row: dict) -> dict:
    """Two of L, r_t, r_b: the design's first (strut.L counts as L), then the start's."""
    given = {}
    for key in ("L", "r_t", "r_b"):
        if f"hexapod.{key}" in row:
            given[key] = row[f"hexapod.{key}"]
    if "L" not in given and "strut.L" in row:
        given["L"] = row["strut.L"]
    for key in ("L", "r_t", "r_b"):
        if len(given) >= 2:
            break
        if key not in given and key in base_hexapod:
            given[key] = base_hexapod[key]
    return given


def build(base: DesignBase, row: Mapping) -> Manipulator:
    """The Manipulator of one design: the starting model with ``row``'s values.

    Parameters
    ----------
    base : DesignBase
        The starting model.
    row : mapping
        Parameter name -> value for this design (names from :data:`PARAMETERS`).

    Returns
    -------
    Manipulator

    Raises
    ------
    ModelError
        For a non-physical value or a geometry that cannot be built.
    """
    m = base.manipulator
    row = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in row.items()}
    p = m.payload
    inertia = p.inertia.copy()
    for i, axis in enumerate(("Ixx", "Iyy", "Izz")):
        if f"payload.{axis}" in row:
            inertia[i, i] = row[f"payload.{axis}"]
    payload = Payload(mass=row.get("payload.mass", p.mass), inertia=inertia,
                      orientation=p.orientation)
    struts = {k[6:]: v for k, v in row.items() if k.startswith("strut.")}
    geometry_keys = [k for k in row if k.startswith("hexapod.")] + (
        ["strut.L"] if "strut.L" in row else [])
    if base.hexapod is not None and geometry_keys:
        geometry = {k: v for k, v in base.hexapod.items() if k not in ("L", "r_t", "r_b")}
        geometry.update({k[8:]: v for k, v in row.items() if k.startswith("hexapod.")})
        for key in ("L", "r_t", "r_b"):
            geometry.pop(key, None)
        geometry.update(_lengths(base.hexapod, row))
        strut = Strut.from_dict({k: v for k, v in struts.items() if k != "L"},
                                m.links[0].strut)
        made = hexapod_links(strut, bc=m.links[0].bc, **geometry)
        links = [dataclasses.replace(new, bc=old.bc, joint=old.joint, top_joint=old.top_joint)
                 for new, old in zip(made, m.links)]
    else:
        links = [dataclasses.replace(link, strut=Strut.from_dict(struts, link.strut))
                 for link in m.links]
    g = m.reference_point if base.explicit_reference else None
    if "payload.cm_offset" in row:
        dz = row["payload.cm_offset"]
        if isinstance(dz, bool) or not isinstance(dz, (int, float)) or not math.isfinite(dz):
            raise ModelError(f"payload.cm_offset: must be a finite number, got {dz!r}")
        shift = np.array([0.0, 0.0, float(dz)])
        links = [dataclasses.replace(link, pin=link.pin - shift) for link in links]
        g = None if g is None else g - shift
    if "bc" in row:
        links = [dataclasses.replace(link, bc=row["bc"]) for link in links]
    for key, value in row.items():
        if link_parameter(key) is not None:
            i, field = link_parameter(key)
            links[i] = dataclasses.replace(
                links[i], strut=Strut.from_dict({field: value}, links[i].strut))
    joint_values = {k[6:]: v for k, v in row.items() if k.startswith("joint.")}
    if joint_values:
        table = dict(base.joint or {})
        table.update(joint_values)
        new = []
        for link in links:
            entry = dict(table)
            if "kind" not in entry and not base.joint:
                entry["kind"] = "planar" if link.bc == "pin-slider" else "spherical"
            new.append(dataclasses.replace(link, joint=joint_from_dict(entry, where="joint")))
        links = new
    return Manipulator(payload=payload, links=tuple(links), reference_point=g,
                       locked=m.locked, name=m.name)


class _Flags:
    """Rows found invalid by the vectorised checks."""

    def __init__(self, n):
        self.bad = np.zeros(n, bool)

    def need(self, condition):
        self.bad |= ~np.asarray(condition, bool)


def _column(params, name, default, n):
    if name in params:
        return np.asarray(params[name], dtype=float)
    return np.full(n, float(default))


def assemble(base: DesignBase, params: Mapping, joint_moments: bool = True,
             per_link: bool = False):
    """Vectorised linear models of ideal-joint designs (the fast path).

    Parameters
    ----------
    base : DesignBase
        The starting model (ideal joints only).
    params : mapping
        Parameter name -> array of length N.
    joint_moments : bool
        Include the base joints' reaction couples in the base moment (physical total).
    per_link : bool
        Also return each link's output maps (:func:`hexlin.engines.ideal.assemble`).

    Returns
    -------
    dict
        ``M, C, K`` (N, n, n), ``B`` (N, n, 6), ``Wq, Wv, Wa`` (N, 6, n), ``length``
        (N,), ``strut_mass`` (N,), ``bad`` (N,) bool (rows for the exact path),
        ``coordinates``.
    """
    m = base.manipulator
    N = len(next(iter(params.values()))) if params else 0
    nl = len(m.links)
    flags = _Flags(N)
    with np.errstate(invalid="ignore"):
        for name, value in params.items():
            if name != "bc":
                flags.need(np.isfinite(value))
    strut = {}
    for f in STRUT_FIELDS:
        base_values = np.array([getattr(link.strut, f) for link in m.links])
        if f"strut.{f}" in params:
            v = np.asarray(params[f"strut.{f}"], dtype=float)
            flags.need(within_strut_limits(v, f))
            strut[f] = np.broadcast_to(v[:, None], (N, nl))
        else:
            strut[f] = np.broadcast_to(base_values, (N, nl))
    for name, value in params.items():
        if link_parameter(name) is not None:
            i, f = link_parameter(name)
            v = np.asarray(value, dtype=float)
            flags.need(within_strut_limits(v, f))
            strut[f] = np.array(strut[f], dtype=float)
            strut[f][:, i] = v
    mass = _column(params, "payload.mass", m.payload.mass, N)
    with np.errstate(invalid="ignore"):
        flags.need(mass > 0)
    inertia = np.broadcast_to(m.payload.inertia, (N, 3, 3)).copy()
    for i, axis in enumerate(("Ixx", "Iyy", "Izz")):
        if f"payload.{axis}" in params:
            inertia[:, i, i] = params[f"payload.{axis}"]
    if any(f"payload.{axis}" in params for axis in ("Ixx", "Iyy", "Izz")):
        ok = np.all(np.isfinite(inertia), axis=(1, 2))
        inertia[~ok] = np.eye(3)
        flags.need(ok & (np.linalg.eigvalsh(inertia)[:, 0] > 0))
    if "bc" in params:
        bc_design = np.asarray(params["bc"], dtype=object)
        flags.need(np.isin(bc_design, BOUNDARY_CONDITIONS))
        bcs = np.broadcast_to(bc_design[:, None], (N, nl))
    else:
        bcs = np.broadcast_to(np.array([link.bc for link in m.links], dtype=object), (N, nl))

    geometry = [k for k in params if k.startswith("hexapod.")] + (
        ["strut.L"] if "strut.L" in params else [])
    if base.hexapod is not None and geometry:
        hexa = base.hexapod
        angle = {k: _column(params, f"hexapod.{k}", hexa.get(k, 0.0), N)
                 for k in ("beta", "gamma", "phi_t", "cm_below")}
        given = _lengths(hexa, {k: params[k] for k in params})
        lengths = {k: np.broadcast_to(np.asarray(given[k], dtype=float), (N,)).astype(float)
                   for k in ("L", "r_t", "r_b") if k in given}
        if "L" not in lengths and ("r_t" not in lengths or "r_b" not in lengths):
            lengths["L"] = strut["L"][:, 0].astype(float)
        with np.errstate(invalid="ignore"):
            for v in lengths.values():
                flags.need(v > 0)
        L, r_t, _, status, a, n = resolve_lengths_batch(
            angle["beta"], angle["gamma"], angle["phi_t"], **lengths)
        flags.need(status == RESOLVED)
        L = np.where(flags.bad, 1.0, L)
        r_t = np.where(flags.bad, 1.0, r_t)
        pins, n = hexapod_geometry(angle["beta"], angle["gamma"], angle["phi_t"],
                                   angle["cm_below"], r_t, (a, n))
        strut["L"] = np.broadcast_to(L[:, None], (N, nl))
    else:
        pins = np.broadcast_to(np.array([link.pin for link in m.links]), (N, nl, 3)).copy()
        n = np.broadcast_to(np.array([link.direction for link in m.links]), (N, nl, 3))
    if "payload.cm_offset" in params:
        dz = np.nan_to_num(np.asarray(params["payload.cm_offset"], dtype=float))
        pins[:, :, 2] -= dz[:, None]
    joints = pins + strut["L"][:, :, None] * n
    if base.explicit_reference:
        g = np.broadcast_to(m.reference_point, (N, 3)).copy()
        if "payload.cm_offset" in params:
            g[:, 2] -= np.nan_to_num(np.asarray(params["payload.cm_offset"], dtype=float))
    else:
        g = joints.mean(axis=1)
    # Safe placeholder values on flagged rows keep the linear algebra finite.
    bad = flags.bad
    strut = {f: np.where(bad[:, None], 1.0 if STRUT_LIMITS[f][1] else 0.0, v).astype(float)
             for f, v in strut.items()}
    mass = np.where(bad, 1.0, mass)
    inertia[bad] = np.eye(3)
    free = [MOTIONS.index(c) for c in m.free_motions]
    arrays = ideal.assemble(n, pins, g, strut, bcs, mass, inertia, m.payload.rotation, free,
                            joint_moments=joint_moments, per_link=per_link)
    length = np.maximum(np.linalg.norm(joints, axis=2).mean(axis=1), 1e-3)
    return dict(arrays, length=length, bad=bad, strut_mass=(strut["m_t"] + strut["m_b"]).sum(1),
                coordinates=m.free_motions)


@dataclasses.dataclass(frozen=True)
class DesignModel(LinearModel):
    """One design of a batch: the :class:`~hexlin.engines.model.LinearModel` of that
    design, whose default plant is solved together with its batch.

    Made by :func:`design_models` from one :func:`assemble` of the batch (row
    ``index``); every method is the LinearModel's (shapes of one design: ``M`` (n, n),
    H (n_f, n_out, n_in), ...), and so is every signal pair of :meth:`transfer_matrix`
    except the default plant (payload wrench to base wrench), whose H is computed for a
    block of designs at once (:func:`~hexlin.engines.batched.batch_transfer`) the
    first time one of them is asked for a grid: analysing the designs in order solves
    each block once per grid.

    Attributes
    ----------
    manipulator, coordinates, M, C, K, B, Wq, Wv, Wa : object
        This design's, as for :class:`~hexlin.engines.model.LinearModel`.
    link_Wq, link_Wv, link_Wa, joint_moments, plant_source, gyroscopic, static_damping : object
        As for :class:`~hexlin.engines.model.LinearModel` (no rotors: the batched engine
        has none).
    batch : object
        The batch's arrays and its response cache.
    index : int
        This design's row in the batch.
    """

    batch: object = dataclasses.field(default=None, repr=False, compare=False)
    index: int = 0

    def transfer_matrix(self, frequency_hz, links: bool = False, method: str = "auto",
                        inputs=None, outputs=None) -> FrequencyResponse:
        """H(f), as :meth:`LinearModel.transfer_matrix`; the default plant in blocks.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.
        links, method, inputs, outputs
            As for :meth:`LinearModel.transfer_matrix`.

        Returns
        -------
        FrequencyResponse
        """
        if links or method != "auto" or inputs is not None or outputs is not None:
            return super().transfer_matrix(frequency_hz, links=links, method=method,
                                           inputs=inputs, outputs=outputs)
        f = check_frequencies(frequency_hz)
        H = self.batch.response(f, self.index)
        if not np.all(np.isfinite(H)):
            raise ModelError("H: non-finite values: the model's values overflow double "
                             "precision at these frequencies; check it for extreme values")
        return FrequencyResponse(frequency_hz=f, H=H, label=self.manipulator.name,
                                 inputs=group_signals("payload_wrench", 0, "input"),
                                 outputs=group_signals("base_wrench", 0))


class _Batch:
    """The arrays of a batch and the frequency responses of its current block."""

    #: Designs whose responses are solved together (bounds the memory of a 2000-point
    #: grid to some 20 MB per array).
    BLOCK = 16

    def __init__(self, arrays):
        self.arrays = arrays
        self.cache = {}

    def response(self, f, index):
        block = index // self.BLOCK
        key = (f.tobytes(), block)
        if key not in self.cache:
            self.cache = {k: v for k, v in self.cache.items() if k[1] == block}
            rows = slice(block * self.BLOCK, (block + 1) * self.BLOCK)
            part = {k: self.arrays[k][rows] for k in ("M", "C", "K", "B", "Wq", "Wv", "Wa")}
            self.cache[key] = batch_transfer(part, f)
        return self.cache[key][index - block * self.BLOCK]


def batchable(base: DesignBase, names) -> bool:
    """Whether :func:`assemble` serves designs varying ``names`` of ``base``: ideal
    joints and no ``joint.*`` parameter (compliant joints take ``linearize``).

    Parameters
    ----------
    base : DesignBase
    names : iterable of str

    Returns
    -------
    bool
    """
    return not (base.manipulator.has_compliant_joints
                or any(str(n).startswith("joint.") for n in names))


def assemble_valid(base: DesignBase, names, X) -> dict:
    """:func:`assemble` of the designs ``X`` (rows, columns ``names``), every one valid.

    Parameters
    ----------
    base : DesignBase
    names : sequence of str
    X : ndarray, shape (N, p)

    Returns
    -------
    dict

    Raises
    ------
    ModelError
        hexlin's exact message for the first design the vectorised checks flag.
    """
    from ..engines import linearize

    arrays = assemble(base, {n: X[:, k] for k, n in enumerate(names)})
    if arrays["bad"].any():
        row = dict(zip(names, X[int(np.flatnonzero(arrays["bad"])[0])]))
        linearize(build(base, row))  # the exact message of the bad design
        raise ModelError(f"parameters: no valid model at {row}")
    return arrays


def design_models(base: DesignBase, params: Mapping) -> list:
    """Models of N designs through the batched engine, for the budget's default plant.

    The designs are assembled together (:func:`assemble`); each comes back as a
    :class:`DesignModel`, whose frequency responses are solved for blocks of designs at
    once. A design the vectorised checks flag, or one with a payload motion no strut
    resists, comes back as ``hexlin.linearize`` of it (which raises hexlin's exact
    message for a model that cannot be built).

    Parameters
    ----------
    base : DesignBase
        The starting model, with ideal joints.
    params : mapping
        Parameter name -> array of length N (no ``joint.*``: compliant joints take the
        exact path of ``linearize``).

    Returns
    -------
    list of DesignModel or LinearModel
    """
    from ..engines import linearize

    if not batchable(base, params):
        raise ModelError("design_models: the batched engine has ideal joints only; "
                         "linearize the designs one by one")
    arrays = assemble(base, params, per_link=True)
    N = len(arrays["bad"])
    bad = arrays["bad"] | unconstrained(arrays["K"], arrays["coordinates"], arrays["length"])
    batch = _Batch(arrays)
    free = [MOTIONS.index(c) for c in arrays["coordinates"]]
    out = []
    for i in range(N):
        manipulator = build(base, {k: np.asarray(v)[i] for k, v in params.items()})
        if bad[i]:
            out.append(linearize(manipulator))
            continue
        out.append(DesignModel(
            manipulator=manipulator, coordinates=arrays["coordinates"],
            **{k: arrays[k][i] for k in ("M", "C", "K", "B", "Wq", "Wv", "Wa", "link_Wq",
                                         "link_Wv", "link_Wa")},
            plant_source=functools.partial(ideal.plant_maps, manipulator, free),
            batch=batch, index=i))
    return out


__all__ = ["LINK_FIELDS", "PARAMETERS", "DesignBase", "DesignModel", "assemble",
           "assemble_valid", "batch_first_order", "batch_response", "batch_transfer",
           "batchable", "build", "check_parameter_names", "constrained_by_modes",
           "design_base", "design_models", "linear_model_arrays", "link_parameter", "modes_hf",
           "unconstrained"]
