"""Compliant joints: links whose base (and top) joints are springs, not ideal kinds.

The paper's conclusions rest on ideal joints. A real planar joint (Sec. 6, Table 5) has
finite shear, bending, torsion and axial stiffness; this module puts such joints into
the linear model and returns the same :class:`hexlin.engines.model.LinearModel`, so transfer
matrices, modes, state space and the CLI work unchanged.

Model (maximal coordinates, small motions about rest, space frame)
------------------------------------------------------------------
* Bodies: the payload (6 motions of its CM) and, per link, the strut's top and bottom
  pieces (6 motions of each piece's CM). Piece mass ``m``, transverse inertia ``I``
  about its CM, no spin inertia about the strut axis (Table 2 gives none).
* Joints are six-component connections between two bodies (or a body and the ground)
  at a point, written in a joint frame ``(n, a, b)``: ``n`` the strut direction (pin
  towards base), ``a = unit(n x z)`` (``unit(n x x)`` for a strut along z),
  ``b = n x a``. Components, in this order: ``axial`` (translation along n),
  ``shear_a``, ``shear_b`` (translations along a, b), ``bending_a``, ``bending_b``
  (rotations about a, b) and ``torsion`` (rotation about n), each relative motion of
  the strut-side body with respect to the payload / ground. A component is rigid
  (a linear constraint), free, or a spring with optional viscous damping.
* Per link: the top joint (payload - top piece, at the pin; default an ideal universal
  joint: translations and torsion rigid, bending free), the strut's internal prismatic
  joint (5 rigid components plus the axial spring ``k`` and dashpot ``c``) and the base
  joint (bottom piece - ground, at the base joint).
* Rigid components are eliminated exactly. The remaining coordinates are the free
  payload motions and, per link, the deformations of its stiffest compliant joint
  components (``link3.base_shear_a`` in m, ``link3.base_bending_b`` in rad, ...), with
  the strut's position for a payload motion chosen so that those deformations stay
  zero. Choosing the stiffest springs as coordinates keeps their large stiffness on
  the diagonal, so very stiff joints do not lose precision by cancellation.
* Joint reactions on the base are recovered exactly: the constraint forces from the
  strut pieces' own equations of motion (a left inverse of the constraint matrix,
  which exists unless rigid components form a rigid path from the payload to the
  base), plus the spring and damper forces.

Massless coordinates
--------------------
Zero spin inertia (and massless struts) make some coordinates massless, e.g. the spin
of a strut whose top joint is soft in torsion. The frequency-domain solve does not mind
a singular M, but modes and the state space do, so by default (``condense=True``) the
massless coordinates are removed by static condensation. That is exact when they carry
no damping. If they do (a dashpot in series with a spring and no mass between them:
first-order dynamics), the Guyan reduction used is only approximate and a
:class:`ConditioningWarning` says so; ``condense=False`` then keeps the exact model
with a singular M (``transfer_matrix`` works; ``modes`` and ``state_space`` do not).
Directions with no mass, damping or stiffness at all (the spin of a strut between two
joints that are both free in torsion) carry nothing and are dropped.

Limits
------
With the components set to exactly rigid / free, :data:`PLANAR` at the base (axial and
bending rigid, shear and torsion free) and :data:`UNIVERSAL` at the top reproduce the
ideal ``pin-slider`` link of :func:`hexlin.engines.linearize`, and :data:`SPHERICAL`
(translations rigid, rotations free) the ideal ``pin-pin`` link, to round-off: the two
engines are independent derivations (Lagrange in the pin displacement there, Newton-
Euler with constraints here).

TOML
----
A ``[joint]`` table sets the base joint of every link, a per-link ``joint = {...}``
overrides it, and ``[top_joint]`` / ``top_joint = {...}`` do the same at the pin (see
:func:`joint_from_dict`)::

    [joint]                 # the Table 5 prototype at every base joint
    axial = 140e3           # N/m; a number >= 0, "rigid" (or inf) or "free" (= 0)
    shear = 500.0           # N/m; one value, or [shear_a, shear_b]
    bending = 83.0          # N m/rad; one value or [bending_a, bending_b]
    torsion = 1.83          # N m/rad
    shear_damping = 0.0     # optional: axial_damping (N s/m), shear_damping (N s/m),
                            # bending_damping, torsion_damping (N m s/rad)

    [[links]]
    pin = [...]
    direction = [...]
    joint = { kind = "planar", shear = 2000.0 }   # missing values from the ideal kind

``kind`` (``planar``, ``spherical``, ``universal``) gives the ideal values of any
component not listed; without it all four stiffnesses are required.

Examples
--------
>>> from hexlin.description.geometry import preset
>>> from hexlin.engines.constrained import linearize_compliant
>>> from hexlin.description.joints import JointStiffness
>>> joint = JointStiffness(axial=140e3, shear=500.0, bending=83.0, torsion=1.83)
>>> model = linearize_compliant(preset("hexapod2"), base_joint=joint)
>>> model.coordinates[:7]
('x', 'y', 'z', 'rx', 'ry', 'rz', 'link1.base_axial')
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..conventions import MOTIONS
from ..description.joints import COMPONENTS, IDEAL_LINKS, JointStiffness
from ..description.model import Manipulator
from ..errors import ModelError, shown
from ..kinematics import joint_frame, skew
from .model import LinearModel
from ..results import Modes, is_rotation
from .plants import PlantMaps
from .linalg import dynamic_solve, normalise_modes, pole_spread

_ROTATIONAL = np.array([False, False, False, True, True, True])
#: Above this Jacobi-scaled condition number of K a ConditioningWarning is issued
#: (relative round-off of the results is then about cond * 2.2e-16 > 1e-6).
CONDITION_LIMIT = 1e10


class ConditioningWarning(RuntimeWarning):
    """The result may be numerically unreliable (stiffness ratio, approximate condensation)."""


def _per_link(value, links, what: str, default) -> list:
    """One JointStiffness per link from None, one joint, a sequence or {index: joint}."""
    n = len(links)
    if value is None:
        return [default(link) for link in links]
    if isinstance(value, JointStiffness):
        return [value] * n
    if isinstance(value, Mapping):
        out = [default(link) for link in links]
        for key, joint in value.items():
            if isinstance(key, bool) or not isinstance(key, (int, np.integer)) \
                    or not 0 <= key < n:
                raise ModelError(f"{what}: link index must be an integer 0..{n - 1}, "
                                 f"got {shown(key)}")
            if not isinstance(joint, JointStiffness):
                raise ModelError(f"{what}[{key}]: must be a JointStiffness, got {shown(joint)}")
            out[int(key)] = joint
        return out
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ModelError(f"{what}: must give one joint per link ({n}), got {len(value)}")
        out = []
        for i, (joint, link) in enumerate(zip(value, links)):
            if joint is None:
                joint = default(link)
            if not isinstance(joint, JointStiffness):
                raise ModelError(f"{what}[{i}]: must be a JointStiffness or None, got "
                                 f"{shown(joint)}")
            out.append(joint)
        return out
    raise ModelError(f"{what}: must be a JointStiffness, a list of them or "
                     f"{{link index: JointStiffness}}, got {shown(value)}")


@dataclass(frozen=True)
class CompliantModes(Modes):
    """Modes of a compliant model: payload shapes plus the full mode vectors.

    Attributes
    ----------
    frequencies_hz, shapes, label
        As in :class:`hexlin.results.modes.Modes`.
    energy : ndarray, shape (6, n), optional
        As in :class:`hexlin.results.modes.Modes` (share of each payload motion in each
        mode's kinetic energy); :meth:`CompliantModel.modes` leaves it None, and
        :meth:`describe` names the dominant entries of :attr:`vectors` instead.
    coordinates : tuple of str
        Names of all coordinates.
    vectors : ndarray, shape (n, n)
        Full mode vectors; rotations and joint rotations are scaled by the mean strut
        length before the largest entry is set to +1, so translations and rotations
        compare. ``shapes`` holds their payload rows (6, n), zero for locked motions.
    """

    coordinates: tuple = ()
    vectors: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def describe(self, j: int) -> str:
        """Words for mode ``j``: its dominant coordinates.

        Parameters
        ----------
        j : int
            0-based mode index (column of :attr:`vectors`).

        Returns
        -------
        str
        """
        v = self.vectors[:, j]
        order = np.argsort(-np.abs(v))
        parts = [f"{v[i]:+.2f} {self.coordinates[i]}" for i in order[:3]
                 if abs(v[i]) > 0.05]
        return " ".join(parts)


@dataclass(frozen=True)
class CompliantModel(LinearModel):
    """A :class:`hexlin.engines.model.LinearModel` whose coordinates include joint deformations.

    Attributes
    ----------
    manipulator, coordinates, M, C, K, B, Wq, Wv, Wa, link_Wq, link_Wv, link_Wa, joint_moments
        As in :class:`hexlin.engines.model.LinearModel`; the coordinates are the free
        payload motions followed by the joint deformations (``link1.base_bending_a``).
    plant_source : PlantMaps
        Base-motion, actuator and sensor maps, as in the LinearModel (built with the
        model by this engine; read them as ``plant``).
    gyroscopic, static_damping
        As in :class:`hexlin.engines.model.LinearModel` (the rotors' terms).
    base_joints, top_joints : tuple of JointStiffness
        The joints used, per link.
    bodies : tuple of str
        ``payload``, ``link1.top``, ``link1.bottom``, ...
    body_positions : ndarray, shape (n_bodies, 3)
        CM of each body at rest (space frame).
    body_mass : ndarray, shape (6 n_bodies, 6 n_bodies)
        Mass matrix of the bodies (translation of each CM, small rotation).
    body_map : ndarray, shape (6 n_bodies, n)
        Motions of every body from the coordinates (``x = body_map @ q``).
    condensed : tuple of str
        Massless coordinates removed by static condensation.
    condition_number : float
        Jacobi-scaled condition number of K (see :data:`CONDITION_LIMIT`).
    length_scale : float
        Mean strut length, used to compare rotations with translations (m).
    """

    base_joints: tuple = ()
    top_joints: tuple = ()
    bodies: tuple = ()
    body_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    body_mass: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    body_map: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    condensed: tuple = ()
    condition_number: float = 1.0
    length_scale: float = 1.0

    @property
    def _d(self) -> np.ndarray:
        """Symmetric diagonal equilibration ``diag(K)^-1/2`` of the coordinates."""
        d = np.sqrt(np.clip(np.diag(self.K), 0.0, None))
        return 1.0 / np.where(d > 0, d, 1.0)

    @functools.cached_property
    def _working(self) -> LinearModel:
        """The same model in equilibrated coordinates ``q = d * q_tilde`` (exact).

        H, the state space and the high-frequency limit are computed from it, so stiff
        joints next to soft payload modes do not cost precision; it is built once per
        model, with its eigendecomposition.
        """
        d = self._d
        return LinearModel(
            manipulator=self.manipulator, coordinates=self.coordinates,
            M=d[:, None] * self.M * d, C=d[:, None] * self.C * d, K=d[:, None] * self.K * d,
            B=d[:, None] * self.B, Wq=self.Wq * d, Wv=self.Wv * d, Wa=self.Wa * d,
            link_Wq=self.link_Wq * d, link_Wv=self.link_Wv * d, link_Wa=self.link_Wa * d,
            joint_moments=self.joint_moments,
            plant_source=None if self.plant is None else self.plant.scaled(
                d, self._selection()))

    def _scale(self) -> np.ndarray:
        return np.array([self.length_scale if _is_rotation(c) else 1.0
                         for c in self.coordinates])

    def modes(self) -> CompliantModes:
        """Undamped modes of all coordinates (generalised eigenproblem K, M).

        Returns
        -------
        CompliantModes
            ``shapes`` over the payload motions, ``vectors`` over all coordinates.
        """
        # eigh(M, K) (K is positive definite, checked on construction) gives the soft
        # modes to full relative precision even when stiff joints put other modes many
        # decades higher; eigh(K, M) would lose eps * (f_max / f_min)^2 on them. The
        # stiff modes are taken from eigh(K, M), which is accurate for them.
        e = self._working
        try:
            w2_stiff, v_stiff = scipy.linalg.eigh(e.K, e.M)
        except np.linalg.LinAlgError:
            raise ModelError("modes: the mass matrix is singular (massless coordinates "
                             "kept with condense=False); use transfer_matrix, or "
                             "condense=True") from None
        mu, v_soft = scipy.linalg.eigh(e.M, e.K)
        mu, v_soft = mu[::-1], v_soft[:, ::-1]  # ascending frequency
        soft = mu > 1e-8 * mu.max()
        w2 = np.where(soft, 1.0 / np.where(soft, mu, 1.0), w2_stiff)
        vectors = self._d[:, None] * np.where(soft[None, :], v_soft, v_stiff)
        w2 = np.clip(w2, 0.0, None)
        vectors = normalise_modes(vectors * self._scale()[:, None])
        shapes = np.zeros((len(MOTIONS), self.n))
        for i, c in enumerate(self.coordinates):
            if c in MOTIONS:
                shapes[MOTIONS.index(c)] = vectors[i]
        return CompliantModes(frequencies_hz=np.sqrt(w2) / (2 * np.pi), shapes=shapes,
                              label=self.manipulator.name, coordinates=self.coordinates,
                              vectors=vectors)

    def momenta(self, frequency_hz):
        """Linear momentum and angular momentum about G per unit input, over frequency.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz).

        Returns
        -------
        p, h : ndarray, shape (n_f, 3, 6), complex
            Momentum of all bodies (space frame) and its moment about the reference
            point G, per unit payload force/torque input (body frame).
        """
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        s = 2j * np.pi * f
        e = self._working
        X = dynamic_solve(e.M, e.C, e.K, e.B, s)
        V = s[:, None, None] * (self.body_map @ (self._d[:, None] * X))  # body velocities
        MV = self.body_mass @ V
        g = self.manipulator.reference_point
        p = np.zeros((len(f), 3, 6), complex)
        h = np.zeros((len(f), 3, 6), complex)
        for b, r in enumerate(self.body_positions):
            lin, ang = MV[:, 6 * b:6 * b + 3], MV[:, 6 * b + 3:6 * b + 6]
            p += lin
            h += np.einsum("ij,fjk->fik", skew(r - g), lin) + ang
        return p, h


_is_rotation = is_rotation


def _select_rows(Y: np.ndarray, order, tol: float = 1e-8):
    """Greedy choice of independent rows of Y in the given priority order.

    Rows are dimensionless deformations per unit (orthonormal) strut motion, O(1) when
    the deformation really depends on the motion; rows below ``tol`` are round-off.
    """
    chosen, basis = [], np.zeros((0, Y.shape[1]))
    for i in order:
        row = Y[i]
        norm = np.linalg.norm(row)
        if norm < tol or len(chosen) == Y.shape[1]:
            continue
        resid = row - basis.T @ (basis @ row) if len(basis) else row
        if np.linalg.norm(resid) > tol * norm:
            chosen.append(i)
            basis = np.vstack([basis, resid / np.linalg.norm(resid)])
    return chosen, basis


def linearize_compliant(manipulator: Manipulator, base_joint=None, top_joint=None, *,
                        joint_moments: bool = True, condense: bool = True) -> CompliantModel:
    """Linear model of a manipulator whose joints are given as stiffness values.

    Parameters
    ----------
    manipulator : Manipulator
        Geometry, struts and payload. A link's ``bc`` only sets its default base joint
        (``pin-slider``: :data:`PLANAR`, ``pin-pin``: :data:`SPHERICAL`).
    base_joint : JointStiffness, sequence or mapping, optional
        The base joint of every link, one per link (``None`` entries: default), or
        ``{link index: joint}`` overrides.
    top_joint : JointStiffness, sequence or mapping, optional
        The same for the top joint (default :data:`UNIVERSAL`).
    joint_moments : bool
        Include the base joints' couples in the total base moment (physical total).
    condense : bool
        Remove massless coordinates by static condensation (see the module notes).

    Returns
    -------
    CompliantModel
        A :class:`hexlin.engines.model.LinearModel`; coordinates are the free payload motions
        followed by joint deformations such as ``link1.base_shear_a`` (m) or
        ``link1.base_bending_b`` (rad) and ``link1.spring_compression`` (m).

    Raises
    ------
    ModelError
        If rigid components over-constrain a link or form a rigid path from payload to
        base (the reactions are then not determined), or a motion is unrestrained.

    Warns
    -----
    ConditioningWarning
        If the stiffness ratios make K so ill-conditioned that results lose more than
        about six digits, or if a damped massless coordinate is condensed approximately.
    """
    if not isinstance(manipulator, Manipulator):
        raise ModelError(f"manipulator: must be a Manipulator, got {shown(manipulator)}")
    links = manipulator.links
    nl = len(links)
    bases = _per_link(base_joint, links, "base_joint",
                      lambda link: link.joint or IDEAL_LINKS[link.bc]["base"])
    tops = _per_link(top_joint, links, "top_joint",
                     lambda link: link.top_joint or IDEAL_LINKS[link.bc]["top"])
    lref = float(np.mean([link.strut.L for link in links]))
    nb = 1 + 2 * nl
    N = 6 * nb
    payload = manipulator.payload
    g = manipulator.reference_point

    # Bodies: payload, then (top, bottom) of each link; CM positions, masses.
    names, positions = ["payload"], [np.zeros(3)]
    M = np.zeros((N, N))
    M[:3, :3] = payload.mass * np.eye(3)
    M[3:6, 3:6] = payload.inertia_space
    for i, link in enumerate(links):
        s, n, b0 = link.strut, link.direction, link.base_joint
        transverse = np.eye(3) - np.outer(n, n)
        for j, (label, m, inertia, eta) in enumerate((("top", s.m_t, s.I_t, s.eta_t),
                                                      ("bottom", s.m_b, s.I_b, s.eta_b))):
            body = 1 + 2 * i + j
            names.append(f"link{i + 1}.{label}")
            positions.append(b0 - eta * s.L * n)
            M[6 * body:6 * body + 3, 6 * body:6 * body + 3] = m * np.eye(3)
            M[6 * body + 3:6 * body + 6, 6 * body + 3:6 * body + 6] = inertia * transverse
    positions = np.array(positions)

    def point(body, X):
        J = np.zeros((3, N))
        if body is not None:
            J[:, 6 * body:6 * body + 3] = np.eye(3)
            J[:, 6 * body + 3:6 * body + 6] = -skew(X - positions[body])
        return J

    def rotation(body):
        J = np.zeros((3, N))
        if body is not None:
            J[:, 6 * body + 3:6 * body + 6] = np.eye(3)
        return J

    def joint_rows(A, B, X, Q):
        """Deformation components of joint (A -> B at X) in frame Q, rows over x."""
        t = Q.T @ (point(B, X) - point(A, X))
        r = Q.T @ (rotation(B) - rotation(A))
        return np.vstack([t, r[[1, 2, 0]]])

    def ground_rows(X, Q):
        """Deformation of a base joint at X from the base motion z (rows over z)."""
        t = Q.T @ np.hstack([np.eye(3), -skew(X - g)])
        r = Q.T @ np.hstack([np.zeros((3, 3)), np.eye(3)])
        return -np.vstack([t, r[[1, 2, 0]]])

    # Column and row scaling: rotations (and rotational rows) times the length scale.
    col = np.tile(np.r_[np.ones(3), np.full(3, 1.0 / lref)], nb)  # x = col * x_hat
    row_scale = np.where(_ROTATIONAL, lref, 1.0)

    springs = []  # (deformation row over x, stiffness, damping, name)
    per_link = []
    for i, link in enumerate(links):
        s, Q = link.strut, joint_frame(link.direction)
        top, bottom = 1 + 2 * i, 2 + 2 * i
        prismatic = JointStiffness(axial=s.k, shear=None, bending=None, torsion=None,
                                   axial_damping=s.c)
        no_ground = np.zeros((6, 6))
        joints = (("top", tops[i], joint_rows(0, top, link.pin, Q), no_ground),
                  ("spring", prismatic, joint_rows(bottom, top, link.base_joint, Q), no_ground),
                  ("base", bases[i], joint_rows(None, bottom, link.base_joint, Q),
                   ground_rows(link.base_joint, Q)))
        constraints, candidates, base_rows = [], [], None
        for label, joint, D, Dz in joints:
            for c, comp in enumerate(COMPONENTS):
                kv, cv = joint.stiffness[c], joint.damping[c]
                scaled = D[c] * row_scale[c]
                if math.isinf(kv):
                    constraints.append((label, c, scaled, Dz[c] * row_scale[c]))
                else:
                    springs.append((D[c], kv, cv, f"link{i + 1}.{label}_{comp}", Dz[c]))
                    cname = "compression" if label == "spring" else comp
                    # priority: stiffness, with rotations compared as k / L^2
                    weight = kv / row_scale[c] ** 2 + 1e-300 * cv
                    candidates.append((weight, f"link{i + 1}.{label}_{cname}", scaled,
                                       c, Dz[c] * row_scale[c]))
            if label == "base":
                base_rows, base_z = D, Dz
        per_link.append(dict(Q=Q, constraints=constraints, candidates=candidates,
                             base_rows=base_rows, base_z=base_z, base=bases[i], top=tops[i]))

    # Elimination of the constraints, link by link.
    free = [MOTIONS.index(m) for m in manipulator.free_motions]
    pay_cols = np.arange(6)
    coordinates = list(manipulator.free_motions)
    blocks = []  # (link index, T_link rows over strut columns, columns for payload / extra)
    n_extra_total = 0
    exact_rows = {}  # name of a chosen deformation -> index of its coordinate
    for i, info in enumerate(per_link):
        scols = np.arange(6 + 12 * i, 18 + 12 * i)
        A = np.array([r for _, _, r, _ in info["constraints"]]) * col
        A_z = np.array([r for _, _, _, r in info["constraints"]])
        A_s, A_p = A[:, scols], A[:, pay_cols]
        rank = np.linalg.matrix_rank(A_s, tol=1e-10 * max(np.abs(A_s).max(), 1.0))
        if rank < len(A):
            rigid = sorted({f"{lab} {COMPONENTS[c]}" for lab, c, _, _ in info["constraints"]
                            if lab != "spring"})
            raise ModelError(
                f"links[{i}]: the rigid joint components ({', '.join(rigid)}) "
                "over-constrain the strut or form a rigid path from the payload to the "
                "base, so its reactions are not determined; give one of them a finite "
                "stiffness (for example torsion at the top or the base)")
        null = scipy.linalg.null_space(A_s, rcond=1e-10)
        r = null.shape[1]
        cand = info["candidates"]
        Y = np.array([c[2] * col for c in cand]).reshape(len(cand), N) if cand else \
            np.zeros((0, N))
        Ys = Y[:, scols] @ null if r else np.zeros((len(cand), 0))
        order = sorted(range(len(cand)), key=lambda j: -cand[j][0])
        chosen, _ = _select_rows(Ys, order) if r else ([], None)
        n_mech = r - len(chosen)
        rows = [A_s]
        if chosen:
            rows.append(Y[chosen][:, scols])
        mech = None
        if n_mech:
            sel = Ys[chosen] if chosen else np.zeros((0, r))
            mech_local = scipy.linalg.null_space(sel) if chosen else np.eye(r)
            mech = null @ mech_local
            rows.append(mech.T)
        square = np.vstack(rows)
        inv = np.linalg.inv(square)
        # x_s_hat = inv @ [ -A_p x_p_hat ; z_hat - Y_p x_p_hat ; eta ]
        rhs_p = np.vstack([-A_p, -(Y[chosen][:, pay_cols] if chosen else np.zeros((0, 6))),
                           np.zeros((n_mech, 6))])
        T_p = inv @ rhs_p
        Y_z = np.array([c[4] for c in cand]).reshape(len(cand), 6)
        T_z = inv @ np.vstack([-A_z, -Y_z[chosen], np.zeros((n_mech, 6))])
        T_e = inv[:, len(A):]
        for pos, j in enumerate(chosen):
            exact_rows[cand[j][1]] = len(free) + n_extra_total + pos
        names_extra = [cand[j][1] for j in chosen] + [f"link{i + 1}.mech{m + 1}"
                                                       for m in range(n_mech)]
        scale_extra = [row_scale[cand[j][3]] for j in chosen] + [1.0] * n_mech
        blocks.append((scols, T_p, T_e, np.array(scale_extra), n_extra_total, T_z))
        coordinates += names_extra
        n_extra_total += len(names_extra)

    n = len(free) + n_extra_total
    T = np.zeros((N, n))
    Tz = np.zeros((N, 6))  # body motions from the base motion (coordinates held)
    pay_scale = col[:6]
    for k, m in enumerate(free):
        T[m, k] = 1.0
    for scols, T_p, T_e, sc, offset, T_z in blocks:
        Tz[scols] = col[scols][:, None] * T_z
        # physical: x_s = col_s * x_s_hat; x_p_hat = x_p / col_p; z_hat = sc * z
        Ts = col[scols][:, None] * (T_p / pay_scale)[:, free]
        T[scols, :len(free)] = Ts
        if T_e.shape[1]:
            T[scols, len(free) + offset:len(free) + offset + T_e.shape[1]] = (
                col[scols][:, None] * T_e * sc)

    # Constraint reactions from the strut pieces' equations, and the base outputs.
    Bfull = np.zeros((N, 6))
    R0 = payload.rotation
    Bfull[:3, :3] = R0
    Bfull[3:6, 3:6] = R0
    # Springs in reduced coordinates. A chosen coordinate IS its spring's deformation:
    # its row of D T is set to the exact unit vector, so that a huge stiffness never
    # multiplies round-off (which would leak k * eps into the payload block).
    n_all = T.shape[1]
    KT, CT = np.zeros((N, n_all)), np.zeros((N, n_all))
    Kr, Cr = np.zeros((n_all, n_all)), np.zeros((n_all, n_all))
    deformation, deformation_z = {}, {}
    KTz, CTz = np.zeros((N, 6)), np.zeros((N, 6))
    Kz, Cz = np.zeros((n_all, 6)), np.zeros((n_all, 6))
    rows_k, rows_c = [], []  # dimensionless deformation rows of springs / dashpots
    for D, kv, cv, sname, Dz in springs:
        sname = sname.replace("spring_axial", "spring_compression")
        DT = D @ T
        DTz = D @ Tz + Dz
        if sname in exact_rows:
            DT = np.zeros(n_all)
            DT[exact_rows[sname]] = 1.0
            DTz = np.zeros(6)  # the coordinate is the deformation, whatever the base does
        deformation[sname] = DT
        deformation_z[sname] = DTz
        KTz += kv * np.outer(D, DTz)
        CTz += cv * np.outer(D, DTz)
        Kz += kv * np.outer(DT, DTz)
        Cz += cv * np.outer(DT, DTz)
        dim = DT * (lref if ("bending" in sname or "torsion" in sname) else 1.0)
        if kv > 0 or cv > 0:
            rows_k.append(dim)
        if cv > 0:
            rows_c.append(dim)
        KT += kv * np.outer(D, DT)
        CT += cv * np.outer(D, DT)
        Kr += kv * np.outer(DT, DT)
        Cr += cv * np.outer(DT, DT)
    MT, MTz = M @ T, M @ Tz
    # Actuators: a pair of axial forces on the two pieces (on the axis, so no moment
    # about their CMs); f > 0 pushes the top piece away from the base (along -n).
    F_act = np.zeros((N, nl))
    for i, link in enumerate(links):
        top, bottom = 1 + 2 * i, 2 + 2 * i
        F_act[6 * top:6 * top + 3, i] = -link.direction
        F_act[6 * bottom:6 * bottom + 3, i] = link.direction
    link_W = [np.zeros((nl, 9, n)) for _ in range(3)]
    link_Z = [np.zeros((nl, 9, 6)) for _ in range(3)]
    link_F = np.zeros((nl, 9, nl))
    for i, info in enumerate(per_link):
        scols = np.arange(6 + 12 * i, 18 + 12 * i)
        cons = info["constraints"]
        A_hat_s = np.array([r for _, _, r, _ in cons])[:, scols] * col[scols]
        left = np.linalg.pinv(A_hat_s.T)
        row_sc = np.array([row_scale[c] for _, c, _, _ in cons])
        # multipliers from q, q', q'', z, z', z'' and the actuators: A^T lambda equals
        # the pieces' inertia and spring forces minus the actuator forces
        lam = [row_sc[:, None] * (left @ (col[scols][:, None] * X[scols]))
               for X in (KT, CT, MT, KTz, CTz, MTz, -F_act)]
        # base reaction on the ground in the joint frame (q, v, a, z, zv, za, f maps)
        react = [np.zeros((6, X.shape[1])) for X in (KT, CT, MT, KTz, CTz, MTz, F_act)]
        base = info["base"]
        cidx = {(lab, c): j for j, (lab, c, _, _) in enumerate(cons)}
        for c in range(6):
            if ("base", c) in cidx:
                j = cidx[("base", c)]
                for w in range(7):
                    react[w][c] = -lam[w][j]
            else:
                name = f"link{i + 1}.base_{COMPONENTS[c]}"
                Dt = deformation.get(name)
                Dtz = deformation_z.get(name)
                if Dt is None:
                    Dt = info["base_rows"][c] @ T
                    Dtz = info["base_rows"][c] @ Tz + info["base_z"][c]
                react[0][c] = base.stiffness[c] * Dt
                react[1][c] = base.damping[c] * Dt
                react[3][c] = base.stiffness[c] * Dtz
                react[4][c] = base.damping[c] * Dtz
        Q = info["Q"]
        arm = skew(links[i].base_joint - g)
        for w, target in enumerate([link_W[0][i], link_W[1][i], link_W[2][i], link_Z[0][i],
                                    link_Z[1][i], link_Z[2][i], link_F[i]]):
            force = Q @ react[w][0:3]
            couple = Q @ react[w][[5, 3, 4]]
            target[:] = np.vstack([force, couple, arm @ force])
    totals = []
    for W in link_W:
        moment = W[:, 6:9].sum(0) + (W[:, 3:6].sum(0) if joint_moments else 0.0)
        totals.append(np.vstack([W[:, 0:3].sum(0), moment]))

    Mr, Br = T.T @ MT, T.T @ Bfull
    elong = -np.array([deformation[f"link{i + 1}.spring_compression"] for i in range(nl)])
    elong_z = -np.array([deformation_z[f"link{i + 1}.spring_compression"] for i in range(nl)])
    directions = np.array([link.direction for link in links])
    top_rows = [6 * (1 + 2 * i) + np.arange(3) for i in range(nl)]
    piece = -np.array([directions[i] @ T[top_rows[i]] for i in range(nl)])
    piece_z = -np.array([directions[i] @ Tz[top_rows[i]] for i in range(nl)])
    maps = dict(Wq=totals[0], Wv=totals[1], Wa=totals[2], link_Wq=link_W[0],
                link_Wv=link_W[1], link_Wa=link_W[2], body_map=T, elong=elong, piece=piece)
    forces = dict(Kz=Kz, Cz=Cz, Mz=T.T @ MTz, Bf=T.T @ F_act)
    direct = dict(link_Z0=link_Z[0], link_Z1=link_Z[1], link_Z2=link_Z[2], link_F=link_F,
                  elong_z=elong_z, piece_z=piece_z)
    kinds = np.array([lref if _is_rotation(c) else 1.0 for c in coordinates])
    deform = (np.array(rows_k).reshape(-1, n_all), np.array(rows_c).reshape(-1, n_all))
    Mr, Cr, Kr, Br, maps, coordinates, condensed = _condense(
        Mr, Cr, Kr, Br, maps, coordinates, kinds, condense, deform, forces, direct)
    plant = PlantMaps(Mz=forces["Mz"], Cz=forces["Cz"], Kz=forces["Kz"], Bf=forces["Bf"],
                      link_z=(direct["link_Z0"], direct["link_Z1"], direct["link_Z2"]),
                      link_f=_own_blocks(direct["link_F"]), elong_q=maps["elong"],
                      elong_z=direct["elong_z"], piece_q=maps["piece"],
                      piece_z=direct["piece_z"], directions=directions)
    cond = _check_stiffness(Kr, coordinates, lref)
    model = CompliantModel(
        manipulator=manipulator, coordinates=tuple(coordinates), M=Mr, C=Cr, K=Kr, B=Br,
        Wq=maps["Wq"], Wv=maps["Wv"], Wa=maps["Wa"], link_Wq=maps["link_Wq"],
        link_Wv=maps["link_Wv"], link_Wa=maps["link_Wa"], joint_moments=joint_moments,
        plant_source=plant, base_joints=tuple(bases), top_joints=tuple(tops), bodies=tuple(names),
        body_positions=positions, body_mass=M, body_map=maps["body_map"],
        condensed=condensed, condition_number=cond, length_scale=lref)
    _check_damping(model)
    return model


def _own_blocks(link_F: np.ndarray) -> np.ndarray:
    """The blocks ``link_F[i, :, i]`` of the per-link actuator rows (``PlantMaps.link_f``).

    A link's base reaction depends on no other link's actuator: every actuator loads
    only its own link's pieces, and the links meet only at the payload, a coordinate
    (condensed coordinates are a link's own massless joint directions). Off the blocks
    only round-off of the condensation is left (rows in N and N m per N of actuator
    force, so compared with 1).
    """
    nl = len(link_F)
    blocks = np.einsum("iri->ir", link_F).copy()
    off = link_F.copy()
    off[np.arange(nl), :, np.arange(nl)] = 0.0
    if np.abs(off).max(initial=0.0) > 1e-12 * max(np.abs(blocks).max(initial=0.0), 1.0):
        raise RuntimeError("hexlin: a link's base reaction depends on another link's "
                           "actuator; PlantMaps.link_f cannot hold it (report this)")
    return blocks


def _transform(maps: dict, P: np.ndarray) -> dict:
    out = {}
    for key, W in maps.items():
        out[key] = W @ P
    return out


def _condense(M, C, K, B, maps, coordinates, kinds, condense: bool, deform, forces=None,
              direct=None):
    """Drop idle directions and statically condense massless ones (module notes).

    ``deform`` holds the dimensionless deformation rows (per unit coordinate, rotations
    times the length scale) of every spring or dashpot, and of the dashpots alone; the
    idle and damped tests use them so that they do not depend on stiffness magnitudes.

    ``forces`` (generalised forces over the coordinates: ``Kz, Cz, Mz, Bf``) and
    ``direct`` (the base-motion and actuator terms of the outputs) are updated in
    place: the condensed coordinates' static response to the base motion and to the
    actuators is added to the outputs.
    """
    n = len(coordinates)
    Sinv = np.diag(1.0 / kinds)  # z = Sinv z_hat, z_hat in metres
    Mh = Sinv @ M @ Sinv
    scale = max(np.abs(np.diag(Mh)).max(), 1e-300)
    w, V = np.linalg.eigh(Mh)
    massless = V[:, w < 1e-12 * scale]
    if massless.shape[1] == 0:
        return M, C, K, B, maps, list(coordinates), ()
    rows_kc, rows_c = (r @ Sinv for r in deform)
    # idle: massless directions that deform no spring and no dashpot
    if len(rows_kc):
        _, sv, Vt = np.linalg.svd(rows_kc @ massless)
        sv = np.r_[sv, np.zeros(massless.shape[1] - len(sv))]
        U = Vt.T
    else:
        sv, U = np.zeros(massless.shape[1]), np.eye(massless.shape[1])
    idle = massless @ U[:, sv < 1e-9]
    active = massless @ U[:, sv >= 1e-9]
    keep_idle = idle.shape[1]
    damped = len(rows_c) and active.shape[1] and np.abs(rows_c @ active).max() > 1e-9
    if not condense and active.shape[1]:
        warnings.warn("massless coordinates kept (condense=False): M is singular, so "
                      "modes() and state_space() are unavailable; transfer_matrix is exact",
                      ConditioningWarning, stacklevel=3)
        active = np.zeros((n, 0))
        damped = False
    Wm = np.hstack([active, idle])
    # the coordinates that the massless directions replace: [E_keep, Wm] is invertible
    _, _, piv = scipy.linalg.qr(Wm.T, pivoting=True)
    drop = sorted(piv[:Wm.shape[1]])
    keep = [j for j in range(n) if j not in drop]
    Ph = np.zeros((n, n))
    Ph[keep, np.arange(len(keep))] = 1.0
    Ph[:, len(keep):] = Wm
    # z = S^-1 z_hat, z_hat = Ph [S_keep z_keep; eta]
    P = Sinv @ Ph @ scipy.linalg.block_diag(np.diag(kinds[keep]), np.eye(Wm.shape[1]))
    Kt = P.T @ K @ P
    na = len(keep)
    na_act = active.shape[1]
    e = slice(na, na + na_act)  # active massless; idle ones (after) are dropped
    a = slice(0, na)
    if na_act:
        G = -np.linalg.solve(Kt[e, e], Kt[e, a])
        if damped:
            warnings.warn("condensing massless coordinates that carry damping "
                          f"(among {', '.join(coordinates[j] for j in drop)}): the "
                          "Guyan reduction is approximate above the spring/dashpot "
                          "corner; use condense=False for the exact transfer_matrix",
                          ConditioningWarning, stacklevel=3)
    else:
        G = np.zeros((0, na))
    T2 = np.vstack([np.eye(na), G, np.zeros((keep_idle, na))])
    Pt = P @ T2
    Mc, Cc, Kc, Bc = Pt.T @ M @ Pt, Pt.T @ C @ Pt, Pt.T @ K @ Pt, Pt.T @ B
    if na_act or keep_idle:
        Mc = (Mc + Mc.T) / 2
        Kc = (Kc + Kc.T) / 2
        Cc = (Cc + Cc.T) / 2
    new_maps = _transform(maps, Pt)
    if forces is not None and na_act:
        # massless coordinates: K_ee q_e + K_ea q_a + Kz_e z = Bf_e f (static)
        Pe = P[:, e]
        Kee = Pe.T @ K @ Pe
        Ptz = -Pe @ np.linalg.solve(Kee, Pe.T @ forces["Kz"])
        Ptf = Pe @ np.linalg.solve(Kee, Pe.T @ forces["Bf"])
        for k, key in enumerate(("link_Z0", "link_Z1", "link_Z2")):
            W = maps[("link_Wq", "link_Wv", "link_Wa")[k]]
            direct[key] = direct[key] + W @ Ptz
        direct["link_F"] = direct["link_F"] + maps["link_Wq"] @ Ptf
        direct["elong_z"] = direct["elong_z"] + maps["elong"] @ Ptz
        direct["piece_z"] = direct["piece_z"] + maps["piece"] @ Ptz
    if forces is not None:
        for key in forces:
            forces[key] = Pt.T @ forces[key]
    removed = tuple(coordinates[j] for j in drop)
    return Mc, Cc, Kc, Bc, new_maps, [coordinates[j] for j in keep], removed


#: Above this ratio of the fastest to the slowest pole the model is refused: a dashpot
#: that strong is a rigid constraint, and double precision cannot hold both time scales.
DAMPING_SPREAD_LIMIT = 1e20


def _check_damping(model: CompliantModel) -> None:
    """Refuse joint damping so large against the stiffnesses that H loses all precision
    (the damping counterpart of :func:`_check_stiffness`)."""
    w = model._working
    if not np.any(w.C) or w.n == 0:
        return
    try:
        poles = np.linalg.eigvals(w.first_order()[0])
    except np.linalg.LinAlgError:
        return  # modes() and H report their own failures
    spread = pole_spread(poles)
    if spread > DAMPING_SPREAD_LIMIT:
        ratio = np.diag(w.C) / np.where(np.diag(w.K) > 0, np.diag(w.K), np.inf)
        name = model.coordinates[int(np.argmax(ratio))]
        raise ModelError(f"joints: the damping of {name!r} is so large against the "
                         f"stiffnesses that the model's poles span {spread:.1e} (beyond double "
                         "precision); a dashpot that strong acts as a rigid constraint: make "
                         "that joint component rigid (None) instead of damping it (the [joint] "
                         "*_damping values)")


def _check_stiffness(K, coordinates, lref) -> float:
    """Raise for an unrestrained coordinate; warn on ill-conditioning; return cond."""
    if K.shape[0] == 0:
        return 1.0
    scale = np.array([lref if _is_rotation(c) else 1.0 for c in coordinates])
    Kh = K / np.outer(scale, scale)
    d = np.diag(Kh).copy()
    if not d.max() > 0:
        raise ModelError("joints: nothing is restrained (all stiffness zero)")
    zero = np.where(d <= 1e-24 * d.max())[0]  # a sum of spring terms: no cancellation
    if len(zero):
        raise ModelError(f"joints: the motion {shown(coordinates[zero[0]])} is restrained by no "
                         "stiffness (a mechanism), or by less than 1e-24 of the stiffest "
                         "joint (beyond double precision); make a joint component rigid "
                         "(None) instead of giving it an extreme value")
    J = Kh / np.sqrt(np.outer(d, d))
    w, V = np.linalg.eigh((J + J.T) / 2)
    if w[0] <= 1e-14 * w[-1]:
        j = int(np.abs(V[:, 0]).argmax())
        raise ModelError(f"joints: a motion dominated by {shown(coordinates[j])} is restrained "
                         "by no stiffness (a mechanism), or only by stiffness below double "
                         "precision next to extreme joint values; make a joint component "
                         "rigid (None) rather than extreme, or lock the payload motion")
    cond = float(w[-1] / w[0])
    if cond > CONDITION_LIMIT:
        j = int(np.abs(V[:, 0]).argmax())
        warnings.warn(
            f"joint stiffness ratios make K ill-conditioned (Jacobi-scaled condition "
            f"number {cond:.1e}, softest motion dominated by {shown(coordinates[j])}): results "
            f"may carry relative errors of about {cond * 2.2e-16:.0e}. Use exact rigid "
            "(None) or free (0) components instead of extreme values",
            ConditioningWarning, stacklevel=3)
    return cond


__all__ = ["CONDITION_LIMIT", "CompliantModel", "CompliantModes", "ConditioningWarning",
           "linearize_compliant"]
