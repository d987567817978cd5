"""The batched engine: linear models of many designs at once, vectorised with numpy.

A *design* is the starting model with some parameters changed (see
:data:`PARAMETERS`). For ideal joints the whole chain is vectorised over designs AND
links: the geometry of Sec. 4.4, the pin-level link matrices (lambdified once per
process from :func:`hexlin.symbolic.links.derive`), their transformation to payload
coordinates (``J^T M_s J`` with ``J = [E, -[d x]]``), the sums over links, batched
generalised eigenproblems (Cholesky of M, then ``eigh``) and the high-frequency limits
``Wa M^-1 B``. Designs with compliant joints take the slower path of one
:func:`hexlin.engines.linearize` per design.

Designs that the vectorised checks flag (a non-physical value, a geometry that cannot
be built, a payload motion no strut resists, a non-finite result) are rebuilt one by
one through the ordinary model classes and ``linearize``, so that their ``reason`` is
hexlin's exact message.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from ..errors import ModelError
from ..description.geometry import PRESETS, TABLE3, hexapod_links, preset
from ..description.toml import load_model, model_from_dict, read_toml
from ..engines.linalg import MODAL_CONDITION_LIMIT, MODAL_SPREAD_LIMIT, first_order
from ..results import FrequencyResponse
from ..engines.model import LinearModel, undamped_modes
from ..symbolic import codegen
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

_PIN_PARAMETERS = codegen.PIN_PARAMETERS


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


def _layout(beta, gamma, phi_t):
    """Vectorised Sec. 4.4 layout: pin azimuth vectors a and directions n, (N, 6, 3)."""
    N = beta.shape[0]
    a = np.zeros((N, 6, 3))
    n = np.zeros((N, 6, 3))
    cb, sb = np.cos(beta / 2), np.sin(beta / 2)
    cg, sg = np.cos(gamma), np.sin(gamma)
    for b in range(3):
        psi = 2 * math.pi * b / 3
        cp, sp_ = math.cos(psi), math.sin(psi)
        for j, sign in enumerate((1.0, -1.0)):
            i = 2 * b + j
            # Rz(psi) Rx(gamma - pi) Rz(pi/2 + s beta/2) e_x
            x, y, z = -sign * sb, -cb * cg, -cb * sg
            n[:, i, 0], n[:, i, 1], n[:, i, 2] = cp * x - sp_ * y, sp_ * x + cp * y, z
            angle = psi + sign * phi_t / 2
            a[:, i, 0], a[:, i, 1] = -np.sin(angle), np.cos(angle)
    return a, n


def _resolve(a0, nxy, L, r_t, r_b, bad):
    """Vectorised :func:`hexlin.geometry.resolve_lengths`; flags failures in ``bad``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        if r_b is not None and r_t is not None and L is None:
            A2 = np.einsum("ij,ij->i", nxy, nxy)
            A1 = 2 * r_t * np.einsum("ij,ij->i", a0, nxy)
            A0 = r_t ** 2 - r_b ** 2
            disc = A1 * A1 - 4 * A2 * A0
            L = (-A1 + np.sqrt(np.where(disc >= 0, disc, 0.0))) / (2 * np.where(A2 > 0, A2, 1))
            bad |= ~((A2 > 0) & (disc >= 0) & (L > 0))
        elif r_b is not None and L is not None and r_t is None:
            A1 = 2 * L * np.einsum("ij,ij->i", a0, nxy)
            A0 = L ** 2 * np.einsum("ij,ij->i", nxy, nxy) - r_b ** 2
            disc = A1 * A1 - 4 * A0
            r_t = (-A1 + np.sqrt(np.where(disc >= 0, disc, 0.0))) / 2
            bad |= ~((disc >= 0) & (r_t > 0))
        elif r_b is not None:  # all three: must be consistent (else the exact message)
            radius = np.linalg.norm(r_t[:, None] * a0 + L[:, None] * nxy, axis=1)
            bad |= ~(np.abs(radius - r_b) <= 1e-9 * np.maximum(np.abs(radius), np.abs(r_b)))
    return L, r_t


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


def assemble(base: DesignBase, params: Mapping, joint_moments: bool = True):
    """Vectorised linear models of ideal-joint designs (the fast path).

    Parameters
    ----------
    base : DesignBase
        The starting model (ideal joints only).
    params : mapping
        Parameter name -> array of length N.
    joint_moments : bool
        Include the base joints' reaction couples in the base moment (physical total).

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
            with np.errstate(invalid="ignore"):
                if f in ("L", "k"):
                    flags.need(v > 0)
                elif f.startswith("eta"):
                    flags.need((v >= 0) & (v <= 1))
                else:
                    flags.need(v >= 0)
            strut[f] = np.broadcast_to(v[:, None], (N, nl))
        else:
            strut[f] = np.broadcast_to(base_values, (N, nl))
    for name, value in params.items():
        if link_parameter(name) is not None:
            i, f = link_parameter(name)
            v = np.asarray(value, dtype=float)
            with np.errstate(invalid="ignore"):
                flags.need(v > 0 if f == "k" else (v >= 0) & (v <= 1) if f.startswith("eta")
                           else v >= 0)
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
        a, n = _layout(angle["beta"], angle["gamma"], angle["phi_t"])
        given = _lengths(hexa, {k: params[k] for k in params})
        lengths = {k: (None if k not in given else np.broadcast_to(
            np.asarray(given[k], dtype=float), (N,)).astype(float)) for k in ("L", "r_t", "r_b")}
        if lengths["L"] is None and (lengths["r_t"] is None or lengths["r_b"] is None):
            lengths["L"] = strut["L"][:, 0].astype(float)
        with np.errstate(invalid="ignore"):
            for k, v in lengths.items():
                if v is not None:
                    flags.need(v > 0)
        L, r_t = _resolve(a[:, 0, :2], n[:, 0, :2], lengths["L"], lengths["r_t"],
                          lengths["r_b"], flags.bad)
        L = np.where(flags.bad, 1.0, L)
        r_t = np.where(flags.bad, 1.0, r_t)
        pins = r_t[:, None, None] * a
        pins[:, :, 2] += angle["cm_below"][:, None]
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
    strut = {f: np.where(bad[:, None], 1.0 if f in ("L", "k") else 0.0, v).astype(float)
             for f, v in strut.items()}
    mass = np.where(bad, 1.0, mass)
    inertia[bad] = np.eye(3)

    R = N * nl
    pin_level = np.zeros((81, R))
    # Link-major rows (R = link * N + design): summing over links adds contiguous rows.
    flat_bc = np.ascontiguousarray(bcs.T).reshape(R)
    columns = [n[..., 0], n[..., 1], n[..., 2]] + [strut[f] for f in STRUT_FIELDS]
    columns = [np.ascontiguousarray(np.asarray(c, dtype=float).T).reshape(R) for c in columns]
    for bc in BOUNDARY_CONDITIONS:
        rows = flat_bc == bc
        if rows.all():
            pin_level[:] = codegen.numeric_pin(bc)(*columns)
        elif rows.any():
            pin_level[:, rows] = codegen.numeric_pin(bc)(*[c[rows] for c in columns])
    pin_level = pin_level.reshape(9, 3, 3, nl, N)

    # 3x3 matrices as nested lists of (nl, N) arrays (None = exact zero): every product
    # is a few whole-array operations, links summed along the contiguous last axis.
    def mm(A, B):
        out = []
        for i in range(3):
            row = []
            for k in range(3):
                terms = [A[i][j] * B[j][k] for j in range(3)
                         if A[i][j] is not None and B[j][k] is not None]
                row.append(sum(terms[1:], terms[0]) if terms else None)
            out.append(row)
        return out

    def skew(v):
        x, y, z = (np.ascontiguousarray(v[..., i].T) for i in range(3))
        return [[None, -z, y], [z, None, -x], [-y, x, None]]

    def block(out, rows, cols, A, sign=1.0):
        for i in range(3):
            for k in range(3):
                out[:, rows + i, cols + k] = 0.0 if A[i][k] is None else \
                    sign * A[i][k].sum(axis=0)

    def matrix(b):
        return [[pin_level[b, i, j] for j in range(3)] for i in range(3)]

    S = skew(pins)  # J = [E, -S], J^T = [E; S]
    arm = skew(joints - g[:, None, :])
    M, C, K = (np.empty((N, 6, 6)) for _ in range(3))
    for target, b in zip((M, C, K), range(3)):
        X = matrix(b)
        SX = mm(S, X)
        block(target, 0, 0, X)
        block(target, 0, 3, mm(X, S), -1.0)
        block(target, 3, 0, SX)
        block(target, 3, 3, mm(SX, S), -1.0)
    W = []
    for i in range(3):
        F, Cp = matrix(3 + i), matrix(6 + i)
        moment = mm(arm, F)
        if joint_moments:
            moment = [[a + c for a, c in zip(ra, rc)] for ra, rc in zip(moment, Cp)]
        out = np.empty((N, 6, 6))
        block(out, 0, 0, F)
        block(out, 0, 3, mm(F, S), -1.0)
        block(out, 3, 0, moment)
        block(out, 3, 3, mm(moment, S), -1.0)
        W.append(out)
    R0 = m.payload.rotation
    M[:, :3, :3] += mass[:, None, None] * np.eye(3)
    M[:, 3:, 3:] += R0 @ inertia @ R0.T
    B = np.zeros((6, 6))
    B[:3, :3], B[3:, 3:] = R0, R0
    free = [MOTIONS.index(c) for c in m.free_motions]
    ix = np.ix_(free, free)
    M, C, K = M[:, ix[0], ix[1]], C[:, ix[0], ix[1]], K[:, ix[0], ix[1]]
    W = [w[:, :, free] for w in W]
    length = np.maximum(np.linalg.norm(joints, axis=2).mean(axis=1), 1e-3)
    return dict(M=M, C=C, K=K, B=np.broadcast_to(B[free], (N, len(free), 6)), Wq=W[0],
                Wv=W[1], Wa=W[2], length=length, bad=bad,
                strut_mass=(strut["m_t"] + strut["m_b"]).sum(1),
                coordinates=m.free_motions)


def unconstrained(K, coordinates, length):
    """Vectorised ``hexlin.engines.ideal._check_constrained``: True where a motion is free.

    Parameters
    ----------
    K : ndarray, shape (N, n, n)
    coordinates : tuple of str
    length : ndarray, shape (N,)
        Rotation scale (mean base-joint distance from the CM, >= 1 mm).

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    rot = np.array([c not in ("x", "y", "z") for c in coordinates])
    scale = np.where(rot[None, :], length[:, None], 1.0)
    k_hat = K / (scale[:, :, None] * scale[:, None, :])
    values = np.linalg.eigvalsh(k_hat)
    return np.sum(values <= 1e-9 * np.maximum(values.max(axis=1), 0.0)[:, None], axis=1) > 0


def modes_hf(M, K, B, Wa):
    """Batched natural frequencies (Hz) and high-frequency limits.

    The generalised eigenproblem ``K v = w^2 M v`` through ``M = L L^T``: the
    eigenvalues of ``L^-1 K L^-T`` (``eigh``); the limit of H is ``Wa M^-1 B``.

    Parameters
    ----------
    M, K : ndarray, shape (N, n, n)
        Positive definite mass and symmetric stiffness matrices.
    B : ndarray, shape (N, n, 6)
    Wa : ndarray, shape (N, 6, n)

    Returns
    -------
    frequencies_hz : ndarray, shape (N, n)
    limit : ndarray, shape (N, 6, 6)
    """
    return _modes_hf(M, K, B, Wa)[1:3]


def _modes_hf(M, K, B, Wa):
    """:func:`modes_hf` with the eigenvalues ``w2`` (rad^2/s^2) and the Cholesky factor."""
    chol = np.linalg.cholesky(M)
    inv = np.linalg.inv(chol)
    A = inv @ K @ np.swapaxes(inv, 1, 2)
    w2 = np.linalg.eigvalsh((A + np.swapaxes(A, 1, 2)) / 2)
    freq = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    limit = Wa @ np.linalg.solve(M, B)
    return w2, freq, limit, chol


#: Smallest lower bound on ``lambda_min / lambda_max`` of the scaled stiffness that
#: :func:`constrained_by_modes` accepts: twice the 1e-9 of :func:`unconstrained`, a
#: margin far above the round-off of either eigen-solve.
_CONSTRAINED_BOUND = 2e-9


def constrained_by_modes(w2, chol, coordinates, length):
    """True where the modes alone prove :func:`unconstrained` False (no second eigen-solve).

    With ``S`` the rotation scale of :func:`unconstrained`, ``K^ = S^-1 K S^-1`` and
    ``M^ = S^-1 M S^-1`` have the generalised eigenvalues ``w2`` of (K, M), so by the
    Rayleigh quotient ``lambda_min(K^) / lambda_max(K^) >= (w2_min / w2_max) / cond(M^)``,
    and ``cond(M^) <= trace(M^)^n / det(M^)`` (from the Cholesky factor ``L`` of M:
    ``trace(M^) = |S^-1 L|_F^2``, ``det(M^) = prod(L_ii / s_i)^2``). Where this lower
    bound is above :data:`_CONSTRAINED_BOUND` every motion is resisted; elsewhere (a
    near-mechanism, an extreme mass ratio) :func:`unconstrained` decides.

    Parameters
    ----------
    w2 : ndarray, shape (N, n)
        Ascending generalised eigenvalues of (K, M).
    chol : ndarray, shape (N, n, n)
        Lower Cholesky factors of M.
    coordinates : tuple of str
    length : ndarray, shape (N,)
        Rotation scale, as for :func:`unconstrained`.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    rot = np.array([c not in ("x", "y", "z") for c in coordinates])
    scale = np.where(rot[None, :], length[:, None], 1.0)
    L = chol / scale[:, :, None]
    n = len(coordinates)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        log_cond = (n * np.log(np.einsum("nij,nij->n", L, L))
                    - 2 * np.log(np.abs(np.einsum("nii->ni", L))).sum(axis=1))
        log_ratio = np.log(w2[:, 0]) - np.log(w2[:, -1])
        return (w2[:, 0] > 0) & (log_ratio - log_cond > math.log(_CONSTRAINED_BOUND))


def batch_response(arrays, frequency_hz, columns=None):
    """Payload motion and base wrench per unit payload wrench of every design of a batch.

    ``Q = (s^2 M + s C + K)^-1 B`` and ``W(s) Q`` with ``W(s) = Wq + s Wv + s^2 Wa``,
    one batched solve over designs and frequencies.

    Parameters
    ----------
    arrays : dict
        Of :func:`assemble` (``M, C, K, B, Wq, Wv, Wa``, leading axis N).
    frequency_hz : array_like, shape (n_f,)
    columns : sequence of int, optional
        Payload wrench components (inputs) to keep, 0-5; default all six.

    Returns
    -------
    Q : ndarray, shape (N, n_f, n, m), complex
        Payload coordinates per unit input.
    base_wrench : ndarray, shape (N, n_f, 6, m), complex
        Base force and moment about G per unit input.
    """
    s = 2j * np.pi * np.asarray(frequency_hz, float)[None, :, None, None]
    B = arrays["B"] if columns is None else arrays["B"][..., list(columns)]
    M, C, K = (arrays[k][:, None] for k in ("M", "C", "K"))
    Q = np.linalg.solve(s * s * M + s * C + K, B[:, None].astype(complex))
    W = arrays["Wq"][:, None] + s * arrays["Wv"][:, None] + s * s * arrays["Wa"][:, None]
    return Q, W @ Q


def batch_first_order(arrays) -> tuple:
    """:func:`hexlin.engines.linalg.first_order` of every design of a batch at once.

    Parameters
    ----------
    arrays : dict
        Of :func:`assemble` (``M, C, K, B, Wq, Wv, Wa``, leading axis N).

    Returns
    -------
    A, B1, C1, D1 : ndarray
        Shapes (N, 2n, 2n), (N, 2n, 6), (N, 6, 2n), (N, 6, 6).
    """
    M, C, K, B, Wq, Wv, Wa = (np.asarray(arrays[k], float)
                              for k in ("M", "C", "K", "B", "Wq", "Wv", "Wa"))
    N, n = M.shape[:2]
    sol = np.linalg.solve(M, np.concatenate([K, C, B], axis=2))
    MK, MC, MB = sol[..., :n], sol[..., n:2 * n], sol[..., 2 * n:]
    A = np.zeros((N, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n], A[:, n:, n:] = -MK, -MC
    B1 = np.concatenate([np.zeros_like(MB), MB], axis=1)
    C1 = np.concatenate([Wq - Wa @ MK, Wv - Wa @ MC], axis=2)
    return A, B1, C1, Wa @ MB


def batch_transfer(arrays, frequency_hz) -> np.ndarray:
    """Base wrench per unit payload wrench of every design of a batch, by partial fractions.

    The first-order form of each design (as :func:`hexlin.engines.linalg.first_order`),
    its eigenvalues and eigenvectors in one batched call, and ``H(s) = C V (s -
    lambda)^-1 V^-1 B + D`` as one batched product over designs and frequencies, like
    ``LinearModel.transfer_matrix``'s modal evaluation; a design whose eigenvector
    matrix is ill-conditioned or whose poles spread too far (the limits of
    :mod:`hexlin.engines.linalg`) is solved directly (:func:`batch_response`).

    Parameters
    ----------
    arrays : dict
        Of :func:`assemble` (``M, C, K, B, Wq, Wv, Wa``, leading axis N).
    frequency_hz : array_like, shape (n_f,)

    Returns
    -------
    ndarray, shape (N, n_f, 6, 6), complex
    """
    A, B1, C1, D = batch_first_order(arrays)
    N, n = A.shape[0], A.shape[1] // 2
    poles, V = np.linalg.eig(A)
    size = np.abs(poles)
    spread = size.max(axis=1) / np.where(size > 0, size, np.inf).min(axis=1)
    with np.errstate(invalid="ignore"):
        good = (np.linalg.cond(V) <= MODAL_CONDITION_LIMIT) & ~(spread > MODAL_SPREAD_LIMIT)
    s = 2j * np.pi * np.asarray(frequency_hz, float)
    H = np.empty((N, len(s), D.shape[1], D.shape[2]), complex)
    if good.any():
        VinvB = np.linalg.solve(V[good], B1[good].astype(complex))
        CV = C1[good] @ V[good]                                     # (g, 6, 2n)
        g = CV.shape[0]
        # residues of each pole as rows, the feedthrough D as one more row against a
        # column of ones: one (n_f x (2n + 1)) @ ((2n + 1) x 36) BLAS product per design
        # (numpy's stacked complex matmul is not BLAS, 2.5x slower)
        rows = np.empty((g, 2 * n + 1, D.shape[1] * D.shape[2]), complex)
        rows[:, :-1] = np.einsum("gik,gkj->gkij", CV, VinvB).reshape(g, 2 * n, -1)
        rows[:, -1] = D[good].reshape(g, -1)
        R = np.ones((g, len(s), 2 * n + 1), complex)
        np.divide(1.0, s[None, :, None] - poles[good][:, None, :], out=R[:, :, :-1])
        out = H if good.all() else np.empty((g,) + H.shape[1:], complex)
        flat = out.reshape(g, len(s), -1)
        for k in range(g):
            np.matmul(R[k], rows[k], out=flat[k])
        if out is not H:
            H[good] = out
    if not good.all():
        H[~good] = batch_response({k: np.asarray(arrays[k])[~good] for k in
                                   ("M", "C", "K", "B", "Wq", "Wv", "Wa")}, frequency_hz)[1]
    return H


class DesignModel:
    """One design of a batch with the interface the budget reads of a
    :class:`~hexlin.engines.model.LinearModel` on its default plant (payload wrench to
    base wrench): ``manipulator``, ``transfer_matrix``, ``state_space_matrices``,
    ``modes``.

    Made by :func:`design_models`; the frequency responses are computed for a block of
    designs at once (:func:`batch_transfer`) the first time one of them is asked for a
    grid, so analysing the designs in order solves each block once per grid.

    Parameters
    ----------
    batch : object
        The batch's arrays (of :func:`assemble`) and its response cache.
    index : int
        This design's row in the batch.
    manipulator : Manipulator
        This design (:func:`build`).
    """

    def __init__(self, batch, index: int, manipulator: Manipulator):
        self._batch = batch
        self._index = index
        self.manipulator = manipulator
        self.coordinates = tuple(batch.arrays["coordinates"])

    def _array(self, key):
        return self._batch.arrays[key][self._index]

    def transfer_matrix(self, frequency_hz) -> FrequencyResponse:
        """H(f) from the payload wrench to the base wrench (the default plant).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        FrequencyResponse
        """
        f = check_frequencies(frequency_hz)
        H = self._batch.response(f, self._index)
        if not np.all(np.isfinite(H)):
            raise ModelError("H: non-finite values: the model's values overflow double "
                             "precision at these frequencies; check it for extreme values")
        return FrequencyResponse(frequency_hz=f, H=H, label=self.manipulator.name,
                                 inputs=group_signals("payload_wrench", 0, "input"),
                                 outputs=group_signals("base_wrench", 0))

    def state_space_matrices(self) -> tuple:
        """``(A, B, C, D)`` of the default plant (:func:`hexlin.engines.linalg.first_order`).

        Returns
        -------
        tuple of ndarray
        """
        return first_order(*(self._array(k) for k in ("M", "C", "K", "B", "Wq", "Wv", "Wa")))

    def modes(self):
        """Undamped natural frequencies and mode shapes.

        Returns
        -------
        Modes
        """
        return undamped_modes(self._array("M"), self._array("K"), self.coordinates,
                              self.manipulator.length_scale, self.manipulator.name)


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
    arrays = assemble(base, params)
    N = len(arrays["bad"])
    bad = arrays["bad"] | unconstrained(arrays["K"], arrays["coordinates"], arrays["length"])
    batch = _Batch(arrays)
    out = []
    for i in range(N):
        manipulator = build(base, {k: np.asarray(v)[i] for k, v in params.items()})
        out.append(linearize(manipulator) if bad[i] else DesignModel(batch, i, manipulator))
    return out


def linear_model_arrays(model: LinearModel):
    """The arrays of one LinearModel in the layout of :func:`assemble` (N = 1).

    Parameters
    ----------
    model : LinearModel

    Returns
    -------
    dict
    """
    return dict(M=model.M[None], C=model.C[None], K=model.K[None], B=model.B[None],
                Wq=model.Wq[None], Wv=model.Wv[None], Wa=model.Wa[None])


__all__ = ["LINK_FIELDS", "PARAMETERS", "DesignBase", "DesignModel", "assemble",
           "assemble_valid", "batch_first_order", "batch_response", "batch_transfer",
           "batchable", "build", "check_parameter_names", "constrained_by_modes",
           "design_base", "design_models", "linear_model_arrays", "link_parameter", "modes_hf",
           "unconstrained"]
