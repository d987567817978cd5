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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..conventions import MOTIONS
from ..description.joints import IDEAL_LINKS, JointStiffness
from ..description.model import Manipulator
from ..errors import ModelError, shown
from ..kinematics import skew
from .model import LinearModel
from ..results import Modes, is_rotation
from .plants import PlantMaps
from .assembly import _base_reactions, _bodies, _eliminate, _joints, _spring_matrices
from .condensation import (
    CONDITION_LIMIT,
    ConditioningWarning,
    _check_damping,
    _check_stiffness,
    _condense,
    _own_blocks,
)
from .linalg import dynamic_solve, normalise_modes

_ROTATIONAL = np.array([False, False, False, True, True, True])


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
    names, positions, M = _bodies(manipulator)
    # Column and row scaling: rotations (and rotational rows) times the length scale.
    col = np.tile(np.r_[np.ones(3), np.full(3, 1.0 / lref)], nb)  # x = col * x_hat
    row_scale = np.where(_ROTATIONAL, lref, 1.0)
    springs, per_link = _joints(manipulator, bases, tops, positions, row_scale)
    coordinates, T, Tz, exact_rows = _eliminate(manipulator, per_link, col, row_scale)
    sp = _spring_matrices(springs, T, Tz, exact_rows, lref)
    n_all = T.shape[1]
    # Constraint reactions from the strut pieces' equations, and the base outputs.
    N = M.shape[0]
    Bfull = np.zeros((N, 6))
    R0 = manipulator.payload.rotation
    Bfull[:3, :3] = R0
    Bfull[3:6, 3:6] = R0
    MT, MTz = M @ T, M @ Tz
    # Actuators: a pair of axial forces on the two pieces (on the axis, so no moment
    # about their CMs); f > 0 pushes the top piece away from the base (along -n).
    F_act = np.zeros((N, nl))
    for i, link in enumerate(links):
        top, bottom = 1 + 2 * i, 2 + 2 * i
        F_act[6 * top:6 * top + 3, i] = -link.direction
        F_act[6 * bottom:6 * bottom + 3, i] = link.direction
    link_W, link_Z, link_F = _base_reactions(
        manipulator, per_link, col, row_scale, T, Tz, sp,
        (sp["KT"], sp["CT"], MT, sp["KTz"], sp["CTz"], MTz, F_act))
    totals = []
    for W in link_W:
        moment = W[:, 6:9].sum(0) + (W[:, 3:6].sum(0) if joint_moments else 0.0)
        totals.append(np.vstack([W[:, 0:3].sum(0), moment]))

    deformation, deformation_z = sp["deformation"], sp["deformation_z"]
    Mr, Br = T.T @ MT, T.T @ Bfull
    elong = -np.array([deformation[f"link{i + 1}.spring_compression"] for i in range(nl)])
    elong_z = -np.array([deformation_z[f"link{i + 1}.spring_compression"] for i in range(nl)])
    directions = np.array([link.direction for link in links])
    top_rows = [6 * (1 + 2 * i) + np.arange(3) for i in range(nl)]
    piece = -np.array([directions[i] @ T[top_rows[i]] for i in range(nl)])
    piece_z = -np.array([directions[i] @ Tz[top_rows[i]] for i in range(nl)])
    maps = dict(Wq=totals[0], Wv=totals[1], Wa=totals[2], link_Wq=link_W[0],
                link_Wv=link_W[1], link_Wa=link_W[2], body_map=T, elong=elong, piece=piece)
    forces = dict(Kz=sp["Kz"], Cz=sp["Cz"], Mz=T.T @ MTz, Bf=T.T @ F_act)
    direct = dict(link_Z0=link_Z[0], link_Z1=link_Z[1], link_Z2=link_Z[2], link_F=link_F,
                  elong_z=elong_z, piece_z=piece_z)
    kinds = np.array([lref if _is_rotation(c) else 1.0 for c in coordinates])
    deform = (np.array(sp["rows_k"]).reshape(-1, n_all),
              np.array(sp["rows_c"]).reshape(-1, n_all))
    Mr, Cr, Kr, Br, maps, coordinates, condensed = _condense(
        Mr, sp["Cr"], sp["Kr"], Br, maps, coordinates, kinds, condense, deform, forces,
        direct)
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


__all__ = ["CONDITION_LIMIT", "CompliantModel", "CompliantModes", "ConditioningWarning",
           "linearize_compliant"]
