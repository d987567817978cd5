"""What every engine hands over: the linear model and the analyses on it.

Coordinates ``q`` are the engine's (the free payload motions, plus joint deformations
for the constrained engine). The equations are

    M q'' + C q' + K q = B w,    w = [F_in^b (3), T_in^b (3)]  (body frame)

and the base wrench (space frame, moments about G) is

    y = Wq q + Wv q' + Wa q''.

With the base moving (``z``: translation at G and small rotation about G) and axial
actuators ``f`` in the struts (:class:`PlantMaps`) the equations gain
``Mz z'' + Cz z' + Kz z`` on the left and ``Bf f`` on the right, and every signal of
:mod:`hexlin.conventions` (``INPUT_GROUPS``, ``OUTPUT_GROUPS``) is
``Wq q + Wv q' + Wa q'' + Z0 z + Z1 z' + Z2 z'' + Wf f``: :meth:`LinearModel.transfer_matrix`
and :meth:`LinearModel.state_space` build any plant from these maps.

Both engines (:mod:`hexlin.engines.ideal`, :mod:`hexlin.engines.constrained`) return a
:class:`LinearModel`; everything here (first-order form, H(f), modes, state space,
high-frequency limit) works on any of them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..conventions import (DEFAULT_INPUTS, DEFAULT_OUTPUTS, INPUTS, MOTIONS, OUTPUTS,
                           check_frequencies, group_signals, magnitude_db, parse_entry,
                           resolve_signals)
from ..description.model import Manipulator
from ..errors import ModelError, shown

#: Largest condition number of the eigenvector matrix for the modal evaluation of H.
MODAL_CONDITION_LIMIT = 1e6
#: Largest ratio of the fastest to the slowest pole for the modal evaluation of H
#: (beyond it the partial fractions lose the slow poles' residues to round-off).
MODAL_SPREAD_LIMIT = 1e8
#: Above this many coordinates the fallback solves on the QZ form (O(n^2) a frequency)
#: instead of the dense second-order system (O(n^3), more robust to extreme damping).
DENSE_SOLVE_LIMIT = 80


def check_finite(value, name: str, what: str) -> None:
    """Raise a one-line ModelError if an assembled array overflowed.

    Parameters
    ----------
    value : array_like
        The array.
    name : str
        Its symbol (``K``).
    what : str
        What it is (``stiffness matrix``).
    """
    if not np.all(np.isfinite(value)):
        raise ModelError(f"{name}: the {what} overflows double precision (it has "
                         "non-finite entries); check the model for extreme values "
                         "(stiffness, damping, masses, lengths, positions)")


def pole_spread(poles) -> float:
    """``max |lambda| / min |lambda|`` over the nonzero poles (1 if there are none).

    Parameters
    ----------
    poles : array_like
        Eigenvalues of the first-order system.

    Returns
    -------
    float
    """
    size = np.abs(np.asarray(poles))
    size = size[size > 0]
    return float(size.max() / size.min()) if size.size else 1.0

#: The arrays every linear model must hold finite, and what they are.
_MATRICES = {"M": "mass matrix", "C": "damping matrix", "K": "stiffness matrix",
             "B": "input map", "Wq": "output map of q", "Wv": "output map of q'",
             "Wa": "output map of q''", "link_Wq": "per-link output map of q",
             "link_Wv": "per-link output map of q'", "link_Wa": "per-link output map of q''"}

_MOTION_WORDS = {"x": "translation along x", "y": "translation along y",
                 "z": "translation along z", "rx": "rotation about x",
                 "ry": "rotation about y", "rz": "rotation about z"}


def balance(A, B, C):
    """``A, B, C`` of the same state space after a diagonal similarity that balances ``A``.

    ``scipy.linalg.matrix_balance`` (no permutation) scales the states by powers of two,
    so H is unchanged to round-off. A flexible structure's stiff, light interface nodes
    put poles decades above the isolator's; unscaled, the eigenvector matrix of such a
    coupled system is ill-conditioned (3e7 on the 234-DOF example panel, 1e4 balanced)
    and the partial fractions would be refused.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)

    Returns
    -------
    tuple of ndarray
        ``(A_b, B_b, C_b)`` with ``A_b = T^-1 A T``, ``B_b = T^-1 B``, ``C_b = C T``.
    """
    A, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A, B / scale[:, None], C * scale[None, :]


def modal_solve(V, B, checked: bool = True):
    """``V^-1 B`` for a partial-fraction form, or None when ``V`` is ill-conditioned.

    One LU factorisation gives the solve and LAPACK's estimate of the condition number
    of ``V`` in the 1-norm (``gecon``, O(n^2) after the factorisation, where a singular-value
    decomposition would cost as much as the eigenproblem itself), compared against
    :data:`MODAL_CONDITION_LIMIT`.

    Parameters
    ----------
    V : ndarray, shape (n, n)
        Eigenvector matrix (complex).
    B : ndarray, shape (n, m)
        Right-hand sides.
    checked : bool
        Refuse an ill-conditioned ``V`` (default). False: no limit; the rows of ``V``
        and ``B`` (the states) are first scaled to a largest entry of one, the
        equilibration that balancing gives, and the caller measures the result's
        accuracy (None only for a singular ``V``).

    Returns
    -------
    ndarray, shape (n, m), or None
    """
    limit = MODAL_CONDITION_LIMIT if checked else None
    if limit is None:
        scale = np.abs(V).max(axis=1)
        if not np.all(scale > 0):
            return None
        V, B = V / scale[:, None], B / scale[:, None]
    try:
        lu, piv = scipy.linalg.lu_factor(V, check_finite=False)
    except (ValueError, np.linalg.LinAlgError):
        return None
    gecon, = scipy.linalg.get_lapack_funcs(("gecon",), (lu,))
    rcond, info = gecon(lu, np.linalg.norm(V, 1), norm="1")
    if info != 0 or (limit is not None and not rcond * limit >= 1) or rcond == 0:
        return None
    return scipy.linalg.lu_solve((lu, piv), B, check_finite=False)


#: Below this bound on ``|H|`` (see :meth:`LinearModel._modal_bound`) a modal evaluation
#: cannot have overflowed, and H is not scanned for non-finite values.
_FINITE_BOUND = 1e300


def _all_finite(Y) -> bool:
    """``np.all(np.isfinite(Y))``; a contiguous complex array is read as its floats
    (a third of the time of the complex test)."""
    if np.iscomplexobj(Y) and Y.flags.c_contiguous:
        Y = Y.view(Y.real.dtype)
    return bool(np.isfinite(Y).all())


def _merged_groups(groups, n_poles: int, p: int) -> list:
    """Column groups of :meth:`LinearModel._prepared` that share a power of s, merged.

    Each group is ``(columns, shift, powers, coefficients)`` with coefficient rows
    ``[residues (n_poles rows), one row per power]`` and columns ``(p, len(columns))``
    flattened. Groups of one shift become one, over their columns in ascending order
    with the union of their powers (zero rows where a group has none): one basis and
    one matrix product for them, written without strides. The zero terms add nothing.
    """
    by_shift: dict = {}
    for group in groups:
        by_shift.setdefault(group[1], []).append(group)
    merged = []
    for shift, parts in by_shift.items():
        if len(parts) == 1:
            merged.append(parts[0])
            continue
        cols = np.sort(np.concatenate([part[0] for part in parts]))
        powers = sorted({power for part in parts for power in part[2]})
        dtype = np.result_type(*[part[3] for part in parts])
        coefs = np.zeros((n_poles + len(powers), p, len(cols)), dtype)
        for part_cols, _, part_powers, part_coefs in parts:
            where = np.searchsorted(cols, part_cols)
            block = part_coefs.reshape(len(part_coefs), p, len(part_cols))
            rows = list(range(n_poles)) + [n_poles + powers.index(x) for x in part_powers]
            for row, values in zip(rows, block):
                coefs[row][:, where] = values
        merged.append((cols, shift, powers, coefs.reshape(len(coefs), -1)))
    return merged


def first_order(M, C, K, B, Wq, Wv, Wa):
    """The first-order form ``x' = A x + B1 w``, ``y = C1 x + D1 w`` with ``x = [q, q']``.

    Parameters
    ----------
    M, C, K : ndarray, shape (n, n)
        Mass, damping and stiffness matrices (M invertible).
    B : ndarray, shape (n, m)
        Input map.
    Wq, Wv, Wa : ndarray, shape (p, n)
        Output maps of ``q``, ``q'`` and ``q''``.

    Returns
    -------
    A, B1, C1, D1 : ndarray
        ``D1 = Wa M^-1 B`` is the feedthrough, the exact limit of H as f -> infinity.
    """
    n = M.shape[0]
    m = B.shape[1]
    Minv = np.linalg.solve(M, np.hstack([K, C, B]))
    Minv_K, Minv_C, Minv_B = Minv[:, :n], Minv[:, n:2 * n], Minv[:, 2 * n:2 * n + m]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv_K, -Minv_C]])
    B1 = np.vstack([np.zeros((n, m)), Minv_B])
    C1 = np.hstack([Wq - Wa @ Minv_K, Wv - Wa @ Minv_C])
    return A, B1, C1, Wa @ Minv_B


def dynamic_solve(M, C, K, B, s):
    """``X = (s^2 M + s C + K)^-1 B`` for each Laplace variable in ``s`` (batched).

    Parameters
    ----------
    M, C, K : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    s : array_like, shape (n_f,)
        Complex Laplace variables (``2 j pi f``).

    Returns
    -------
    ndarray, shape (n_f, n, m), complex
    """
    s = np.atleast_1d(np.asarray(s))[:, None, None]
    Z = s ** 2 * M + s * C + K
    return np.linalg.solve(Z, np.broadcast_to(B.astype(complex), (len(Z), *B.shape)))


#: Natural frequencies this close (relative, in omega^2) form one repeated mode.
REPEATED_MODE_RTOL = 1e-6


def canonical_basis(w2: np.ndarray, vectors: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Rotate every set of repeated modes to a basis that does not depend on round-off.

    Within a repeated eigenvalue any basis is valid, and the solver returns an arbitrary
    one. Here each set of ``k`` modes is expressed so that it has unit entries on its
    ``k`` most independent coordinates (pivoted QR of the length-scaled vectors) and
    zeros on the others' pivots: for a symmetric hexapod, x with ry and y with rx, as in
    the paper's Table 4.

    Parameters
    ----------
    w2 : ndarray, shape (n,)
        Sorted eigenvalues (omega^2).
    vectors : ndarray, shape (n, n)
        Eigenvectors (columns).
    scale : ndarray, shape (n,)
        Coordinate scales (1 for translations, a length for rotations).

    Returns
    -------
    ndarray, shape (n, n)
    """
    vectors = np.array(vectors, dtype=float)
    top = max(float(np.max(np.abs(w2), initial=0.0)), 1e-300)
    j = 0
    while j < len(w2):
        k = j + 1
        while k < len(w2) and abs(w2[k] - w2[j]) <= REPEATED_MODE_RTOL * max(abs(w2[j]),
                                                                          1e-12 * top):
            k += 1
        if k - j > 1:
            block = vectors[:, j:k]
            scaled = scale[:, None] * block
            _, _, pivots = scipy.linalg.qr(scaled.T, pivoting=True)
            pivots = np.sort(pivots[:k - j])
            block = block @ np.linalg.inv(scaled[pivots])
            # order: the mode with the first translation (x before y before z) first
            moves = np.abs(scale[:, None] * block) * (scale[:, None] == 1.0)
            key = [int(np.argmax(col)) if col.max() > 0 else len(scale) for col in moves.T]
            vectors[:, j:k] = block[:, np.argsort(key, kind="stable")]
        j = k
    return vectors


def normalise_modes(vectors: np.ndarray) -> np.ndarray:
    """Scale each column so that its largest entry is +1 (the mode sign convention).

    Parameters
    ----------
    vectors : ndarray, shape (k, n)

    Returns
    -------
    ndarray
    """
    vectors = vectors / np.abs(vectors).max(axis=0)
    for j in range(vectors.shape[1]):
        if vectors[np.abs(vectors[:, j]).argmax(), j] < 0:
            vectors[:, j] *= -1
    return vectors


@dataclass(frozen=True)
class PlantMaps:
    """What the signals beyond today's H need (base motion, strut actuators and sensors).

    With base motion ``z = [t, th]`` (translation of the base point at G and small
    rotation about G, space frame) and one axial actuator force ``f_i`` per link, the
    equations become

        M q'' + C q' + K q + Mz z'' + Cz z' + Kz z = B w + Bf f,

    and every output is ``Wq q + Wv q' + Wa q'' + Z0 z + Z1 z' + Z2 z'' + Wf f``.

    Attributes
    ----------
    Mz, Cz, Kz : ndarray, shape (n, 6)
        Coupling of the coordinates to the base motion.
    Bf : ndarray, shape (n, n_links)
        Generalised forces of the actuators (the strut elongation rows, transposed).
    link_z : tuple of three ndarray, shape (n_links, 9, 6)
        Per-link base rows (force, joint couple, moment of the force about G, as
        ``LinearModel.link_Wq``) from ``z``, ``z'`` and ``z''``.
    link_f : ndarray, shape (n_links, 9)
        The same rows of link ``i`` from its own actuator force ``f_i``. No link's rows
        depend on another link's actuator, so the full map, ``(n_links, 9, n_links)``,
        is block diagonal and only its blocks are stored: ``full[i, :, j] = link_f[i]``
        if ``i == j``, else 0.
    elong_q, elong_z : ndarray, shape (n_links, n) and (n_links, 6)
        Strut elongation from ``q`` and ``z``.
    piece_q, piece_z : ndarray, shape (n_links, n) and (n_links, 6)
        Displacement of each top piece along the strut, away from the base (its rate is
        ``piece_velocity``).
    directions : ndarray, shape (n_links, 3)
        Strut directions ``n`` (pin towards base), for the load-cell projection.
    payload : ndarray, shape (6, n), or None
        Payload motions from ``q`` when the coordinates are scaled (None: the payload
        coordinates are the payload motions).
    joint_z : tuple of three ndarray, shape (n, n_links, 6), or None
        Per-joint base ports (issue 15): ``Mv, Cv, Kv`` with the equations'
        base-motion terms ``sum_i Mv[:, i] v_i'' + Cv[:, i] v_i' + Kv[:, i] v_i`` for
        ``v_i`` the motion of base joint ``i`` (translation of its base-fixed point and
        small rotation of the base there, space frame); the rigid base is
        ``v_i = [[I, -[(b_i - G) x]], [0, I]] z``. None: not derived by this engine.
    joint_direct : tuple of three ndarray, shape (n_links, 6, 6), or None
        Base force (3 rows) and joint couple (3 rows) of link ``i`` from its own joint's
        ``v_i``, ``v_i'`` and ``v_i''`` (added to ``link_Wq q + ...``).
    """

    Mz: np.ndarray
    Cz: np.ndarray
    Kz: np.ndarray
    Bf: np.ndarray
    link_z: tuple
    link_f: np.ndarray
    elong_q: np.ndarray
    elong_z: np.ndarray
    piece_q: np.ndarray
    piece_z: np.ndarray
    directions: np.ndarray
    payload: np.ndarray | None = None
    joint_z: tuple | None = None
    joint_direct: tuple | None = None

    def scaled(self, d: np.ndarray, selection: np.ndarray) -> PlantMaps:
        """The same maps for coordinates ``q = d * q_tilde`` (an exact change of units).

        Parameters
        ----------
        d : ndarray, shape (n,)
            Scale of each coordinate.
        selection : ndarray, shape (6, n)
            Payload motions from the unscaled coordinates.

        Returns
        -------
        PlantMaps
        """
        return PlantMaps(Mz=d[:, None] * self.Mz, Cz=d[:, None] * self.Cz,
                         Kz=d[:, None] * self.Kz, Bf=d[:, None] * self.Bf,
                         link_z=self.link_z, link_f=self.link_f, elong_q=self.elong_q * d,
                         elong_z=self.elong_z, piece_q=self.piece_q * d,
                         piece_z=self.piece_z, directions=self.directions,
                         payload=selection * d,
                         joint_z=None if self.joint_z is None else tuple(
                             d[:, None, None] * X for X in self.joint_z),
                         joint_direct=self.joint_direct)


@dataclass(frozen=True)
class LinearModel:
    """Linearised equations of a manipulator about rest.

    Attributes
    ----------
    manipulator : Manipulator
        The description it was built from.
    coordinates : tuple of str
        Names of the free payload motions (the order of ``q``).
    M, C, K : ndarray, shape (n, n)
        Mass, damping and stiffness matrices.
    B : ndarray, shape (n, 6)
        Input map of the body-frame payload force and torque.
    Wq, Wv, Wa : ndarray, shape (6, n)
        Base force and moment about G from ``q``, ``q'`` and ``q''``.
    link_Wq, link_Wv, link_Wa : ndarray, shape (n_links, 9, n)
        Per link: base force (3), reaction couple of the base joint (3) and moment of
        the base force about G (3), all on the base in the space frame.
    joint_moments : bool
        Whether the base joints' reaction couples are included in the total moment
        (the physical total); False gives the paper's printed mu_r,G (moments of the
        axial forces only).
    plant_source : PlantMaps, callable or None
        Base-motion, actuator and sensor maps (every engine fills them in), or a
        function of no arguments that builds them: they are read through :attr:`plant`,
        built at its first use (the default plant and the per-link outputs under
        payload inputs do not need them).
    gyroscopic : tuple of ndarray, shape (n, n)
        Per rotor of ``manipulator.rotors``, its skew-symmetric gyroscopic matrix per
        unit speed (N m s per rad/s): ``C`` holds ``static_damping + sum Omega_i G_i``
        (:mod:`hexlin.engines.rotors`). Empty without rotors.
    static_damping : ndarray, shape (n, n), or None
        ``C`` without the rotors' gyroscopic terms (None without rotors).
    """

    manipulator: Manipulator
    coordinates: tuple
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    Wq: np.ndarray
    Wv: np.ndarray
    Wa: np.ndarray
    link_Wq: np.ndarray
    link_Wv: np.ndarray
    link_Wa: np.ndarray
    joint_moments: bool = True
    plant_source: object = None
    gyroscopic: tuple = ()
    static_damping: np.ndarray | None = None

    def __post_init__(self):
        for name, what in _MATRICES.items():
            check_finite(getattr(self, name), name, what)

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return len(self.coordinates)

    @property
    def rotor_speed_rpm(self) -> dict:
        """Speed of each rotor (rpm) the model is linearised at, by name."""
        return {r.name: r.speed_rpm for r in self.manipulator.rotors}

    @property
    def spinning(self) -> bool:
        """Whether a rotor turns (its gyroscopic term is in ``C``)."""
        return any(r.speed_rpm != 0 for r in self.manipulator.rotors)

    def at_speed(self, speed_rpm) -> LinearModel:
        """The same model with its rotors at other speeds, nothing derived again.

        Only the gyroscopic part of ``C`` changes (``C = static_damping + sum Omega_i
        G_i``); M, K and every signal map are shared.

        Parameters
        ----------
        speed_rpm : float or mapping
            One speed for every rotor (rpm), or ``{rotor name: rpm}`` (the others keep
            theirs).

        Returns
        -------
        LinearModel

        Examples
        --------
        >>> import hexlin
        >>> from hexlin.description.rotors import Rotor
        >>> wheel = Rotor(name="RW1", polar_inertia=0.05)
        >>> man = hexlin.preset("hexapod2")
        >>> import dataclasses
        >>> model = hexlin.linearize(dataclasses.replace(man, rotors=(wheel,)))
        >>> model.at_speed(3000).rotor_speed_rpm
        {'RW1': 3000.0}
        """
        from .rotors import at_speed

        return at_speed(self, speed_rpm)

    @functools.cached_property
    def plant(self) -> PlantMaps | None:
        """Base-motion, actuator and sensor maps (:class:`PlantMaps`), built at first use.

        The signal groups of :mod:`hexlin.conventions` beyond the default plant are built
        from them. None: this model carries none.
        """
        source = self.plant_source
        return source() if callable(source) else source

    @functools.cached_property
    def _working(self) -> LinearModel:
        """The model the numerics run on: itself here; the constrained engine returns
        the same model in equilibrated coordinates (an exact change of units)."""
        return self

    def _first_order(self, Wq, Wv, Wa):
        return first_order(self.M, self.C, self.K, self.B, Wq, Wv, Wa)

    def high_frequency_limit(self) -> np.ndarray:
        """The exact limit of H as f -> infinity (6x6), without a frequency grid.

        It is the feedthrough ``Wa M^-1 B`` of the first-order form: the base wrench
        that the payload's and the strut pieces' inertia pass straight through. For
        pin-slider links with ideal joints its force rows are exactly zero; for pin-pin
        links it is the plateau of Sec. 2-3.

        Returns
        -------
        ndarray, shape (6, 6)
            Rows base Fx..Mz (space frame, about G), columns payload Fx..Tz (body frame).
        """
        w = self._working
        return w._first_order(w.Wq, w.Wv, w.Wa)[3]

    # --- signals -------------------------------------------------------------------

    @property
    def n_links(self) -> int:
        """Number of links."""
        return len(self.manipulator.links)

    def _plant(self) -> PlantMaps:
        if self.plant is None:
            raise ModelError("plant: this model carries no base-motion and strut maps "
                             "(build it with hexlin.linearize)")
        return self.plant

    def _selection(self) -> np.ndarray:
        """Payload motions (6, space frame) from the coordinates; locked rows are 0."""
        S = np.zeros((len(MOTIONS), self.n))
        for j, c in enumerate(self.coordinates):
            if c in MOTIONS:
                S[MOTIONS.index(c), j] = 1.0
        return S

    @functools.cached_property
    def _groups(self) -> dict:
        """Output group -> (Wq, Wv, Wa, Z0, Z1, Z2, Wf), rows in the group's order, every
        actuator a column of Wf; each group is built when it is first looked up."""
        model = self

        class Groups(dict):
            def __missing__(self, group):
                size = len(group_signals(group, model.n_links))
                value = self[group] = model._group_maps(group, np.arange(size), True,
                                                        np.arange(model.n_links))
                return value
        return Groups()

    @functools.cached_property
    def _directions(self) -> np.ndarray:
        """Strut directions ``n`` (pin towards base), shape (n_links, 3)."""
        return np.array([link.direction for link in self.manipulator.links])

    def _group_maps(self, group, rows, base, struts):
        """Rows ``rows`` of output group ``group``: ``(Wq, Wv, Wa, Z0, Z1, Z2, Wf)``.

        ``Z0, Z1, Z2`` are None unless ``base``. ``Wf`` has one column per entry of
        ``struts``, the actuator of that link (-1: a column of zeros); None if none is
        an actuator. The plant maps are used only where a row needs them (the default
        base wrench and the per-link rows from ``q`` need none), and the per-link
        actuator blocks go straight into their columns, so no ``n_links`` x ``n_links``
        array is made unless that many columns are asked for.
        """
        n, p = self.n, len(rows)
        struts = np.asarray(struts, dtype=int)

        def zeros(cols):
            return np.zeros((p, cols))
        need_f = bool(np.any(struts >= 0))
        P = self._plant() if (base or need_f or group not in (
            "base_wrench", "link_base_force", "link_joint_couple", "strut_force_sensor")
        ) else None
        z = None
        f = zeros(len(struts)) if need_f else None

        def own(link, values):
            """Block-diagonal actuator rows: ``values[r]`` where the column's link is
            ``link[r]``."""
            return np.where(link[:, None] == struts[None, :], values[:, None], 0.0)
        if group == "base_wrench":
            q = (self.Wq[rows], self.Wv[rows], self.Wa[rows])
            if base:
                z = tuple(self._total(W)[rows] for W in P.link_z)
            if need_f:
                blocks = np.where((struts >= 0)[:, None], P.link_f[np.maximum(struts, 0)],
                                  0.0)
                f = self._total(blocks.T[None])[rows]
        elif group in ("payload_motion", "payload_acceleration"):
            S = (self._selection() if P.payload is None else P.payload)[rows]
            q = (S, zeros(n), zeros(n)) if group == "payload_motion" else (
                zeros(n), zeros(n), S)
            z = (zeros(6), zeros(6), zeros(6))
        elif group in ("strut_elongation", "strut_elongation_rate", "piece_velocity"):
            Wq, Wz = ((P.elong_q, P.elong_z) if group != "piece_velocity"
                      else (P.piece_q, P.piece_z))
            k = 0 if group == "strut_elongation" else 1
            q = tuple(Wq[rows] if j == k else zeros(n) for j in range(3))
            z = tuple(Wz[rows] if j == k else zeros(6) for j in range(3))
        elif group == "strut_force_sensor":
            d = self._directions[rows]

            def sensor(W):
                return np.einsum("ij,ijk->ik", d, W[rows, 0:3])
            q = tuple(sensor(W) for W in (self.link_Wq, self.link_Wv, self.link_Wa))
            if base:
                z = tuple(sensor(W) for W in P.link_z)
            if need_f:
                f = own(rows, np.einsum("ij,ij->i", d, P.link_f[rows, 0:3]))
        else:  # link_base_force, link_joint_couple: row 3 l + c is link l, component c
            link, component = np.divmod(rows, 3)
            if group == "link_joint_couple":
                component = component + 3
            q = tuple(W[link, component] for W in (self.link_Wq, self.link_Wv, self.link_Wa))
            if base:
                z = tuple(W[link, component] for W in P.link_z)
            if need_f:
                f = own(link, P.link_f[link, component])
        return (*q, *(z if base else (None,) * 3), f)

    def _total(self, W):
        """Base force and moment about G (6 rows) summed over the links of per-link rows."""
        moment = W[:, 6:9].sum(0) + (W[:, 3:6].sum(0) if self.joint_moments else 0.0)
        return np.vstack([W[:, 0:3].sum(0), moment])

    def _output_rows(self, outputs, inputs):
        """The seven output maps ``(Wq, Wv, Wa, Z0, Z1, Z2, Wf)`` of the selected signals,
        stacked; ``Z0, Z1, Z2`` only under base-motion inputs (else None), ``Wf`` with one
        column per input (zero but for actuators; None without them)."""
        base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
        struts = np.array([i if g == "strut_force" else -1 for g, i, _ in inputs], int)
        by_group: dict = {}
        for position, (group, i, _) in enumerate(outputs):
            by_group.setdefault(group, ([], []))
            by_group[group][0].append(position)
            by_group[group][1].append(i)
        out = [None] * 7
        for group, (positions, rows) in by_group.items():
            maps = self._group_maps(group, np.array(rows, dtype=int), base, struts)
            for k, block in enumerate(maps):
                if block is not None:
                    if out[k] is None:
                        out[k] = np.empty((len(outputs), block.shape[1]))
                    out[k][positions] = block
        return tuple(out)

    @functools.cached_property
    def _rigid(self):
        """``R = -K^-1 Kz``: the coordinates when everything moves rigidly with the base,
        and whether the dampers see no rigid motion (``C R + Cz = 0``)."""
        P = self._plant()
        R = -np.linalg.solve(self.K, P.Kz)
        residual = np.abs(self.C @ R + P.Cz).max()
        return R, residual <= 1e-9 * max(np.abs(P.Cz).max(), np.abs(self.C).max(), 1e-300)

    def _input_columns(self, inputs, relative=True):
        """Generalised-force columns ``F0 + s F1 + s^2 F2`` of the selected inputs.

        Returns ``(F0, F1, F2, kinds, index)``: ``kinds`` per column is ``payload``,
        ``strut`` (``index`` = link), ``base_motion`` or ``base_acceleration`` (``index``
        = 0-5). Base columns are per unit base ACCELERATION, in coordinates relative to
        the rigid motion with the base (``q = R z + q_r``, the inertia ``-(Mz + M R)`` is
        the only force on ``q_r``); :meth:`_direct` adds ``W R z`` and the direct terms.
        """
        n = self.n
        P = None
        F = np.zeros((3, n, len(inputs)))
        kinds, index = [], []
        for col, (group, i, _) in enumerate(inputs):
            if group == "payload_wrench":
                F[0, :, col] = self.B[:, i]
                kinds.append("payload")
            elif group == "strut_force":
                P = P or self._plant()
                F[0, :, col] = P.Bf[:, i]
                kinds.append("strut")
            else:
                P = P or self._plant()
                if relative:
                    R = self._rigid[0]
                    F[0, :, col] = -(P.Mz[:, i] + self.M @ R[:, i])
                else:  # dampers load under rigid motion: absolute coordinates
                    F[0, :, col], F[1, :, col], F[2, :, col] = (-P.Kz[:, i], -P.Cz[:, i],
                                                                -P.Mz[:, i])
                kinds.append(group)
            index.append(i)
        return F[0], F[1], F[2], kinds, index

    def _direct(self, rows, kinds, index, relative=True):
        """Direct terms ``D0 + s D1 + s^2 D2`` per output row and input (base columns:
        ``D_-2 / s^2 + D_-1 / s + D0`` per unit base acceleration, see _input_columns)."""
        p, m = rows[0].shape[0], len(kinds)
        D = np.zeros((3, p, m))
        base = any(k in ("base_motion", "base_acceleration") for k in kinds)
        R = self._rigid[0] if relative and base else None
        for col, (kind, i) in enumerate(zip(kinds, index)):
            if kind == "strut":
                D[0, :, col] = rows[6][:, col]
            elif kind in ("base_motion", "base_acceleration") and relative:
                # (Z0 + Wq R) / s^2 + (Z1 + Wv R) / s + (Z2 + Wa R), stored low to high
                for k in range(3):
                    D[k, :, col] = rows[3 + k][:, i] + rows[k] @ R[:, i]
            elif kind in ("base_motion", "base_acceleration"):
                for k in range(3):
                    D[k, :, col] = rows[3 + k][:, i]
        return D

    def _resolve(self, inputs, outputs):
        inputs = resolve_signals(DEFAULT_INPUTS if inputs is None else inputs,
                                 self.n_links, "input")
        outputs = resolve_signals(DEFAULT_OUTPUTS if outputs is None else outputs,
                                  self.n_links, "output")
        return inputs, outputs

    def state_space(self, links: bool = False, inputs=None, outputs=None):
        """The model as a python-control ``StateSpace`` with named signals.

        State ``x = [q, q']``. Inputs and outputs are signal groups or single signals
        (see :data:`hexlin.conventions.INPUT_GROUPS`, :data:`~hexlin.conventions.OUTPUT_GROUPS`
        and the README); default: payload force and torque (body frame) to base force
        and moment about G (space frame). ``base_motion`` enters a state space as the
        base's acceleration (inputs ``base_ax ... base_arz``, the ``base_acceleration``
        group) with the base's displacement and velocity appended to the state
        (``base_x ... base_rz``, ``base_x_dot ...``), so that every plant is proper.

        Parameters
        ----------
        links : bool
            Shortcut for ``outputs`` = per link base force and joint couple
            (``link1_Fx ... link1_Cz, link2_Fx ...``).
        inputs, outputs : str or sequence of str, optional
            Group or signal names (a string may list several, comma-separated).

        Returns
        -------
        control.StateSpace
            Named after the model; labels as in the README (``link3_Fx``,
            ``strut2_elongation``, ...).

        Examples
        --------
        >>> import hexlin
        >>> model = hexlin.linearize(hexlin.preset("hexapod2"))
        >>> sys = model.state_space(inputs="strut_force", outputs="strut_force_sensor")
        >>> sys.ninputs, sys.noutputs
        (6, 6)
        """
        import control

        A, B, C, D, states, inputs, outputs = self._state_space(links, inputs, outputs)
        return control.ss(A, B, C, D, inputs=[x[2] for x in inputs],
                          outputs=[x[2] for x in outputs], states=states,
                          name=self.manipulator.name)

    def state_space_matrices(self, links: bool = False, inputs=None, outputs=None) -> tuple:
        """``(A, B, C, D)`` of :meth:`state_space` as arrays, without python-control.

        The same realisation (states, signals and order); importing python-control costs
        a command line most of a second, and a caller that needs only the matrices (the
        budget's modal line evaluation) does without it.

        Parameters
        ----------
        links : bool
            As for :meth:`state_space`.
        inputs, outputs : str or sequence of str, optional
            As for :meth:`state_space`.

        Returns
        -------
        tuple of ndarray
        """
        return self._state_space(links, inputs, outputs)[:4]

    def _state_space(self, links, inputs, outputs):
        """``A, B, C, D, states, inputs, outputs`` (resolved signals) of a plant."""
        if links and outputs is None:
            outputs = [f"link{i + 1}_{c}" for i in range(self.n_links)
                       for c in ("Fx", "Fy", "Fz", "Cx", "Cy", "Cz")]
        inputs = [("base_acceleration", i, name.replace("base_", "base_a", 1))
                  if g == "base_motion" else (g, i, name)
                  for g, i, name in self._resolve(inputs, outputs)[0]]
        outputs = self._resolve(None, outputs)[1]
        A, B, C, D, states = self._realisation(inputs, outputs)
        return A, B, C, D, states, inputs, outputs

    def _realisation(self, inputs, outputs):
        """First-order matrices of a plant (see :meth:`state_space`)."""
        n = self.n
        rows = self._output_rows(outputs, inputs)
        Wq, Wv, Wa, Z0, Z1, Z2, _ = rows
        kinds = [{"payload_wrench": "payload", "strut_force": "strut"}.get(g, g)
                 for g, _, _ in inputs]
        index = [i for _, i, _ in inputs]
        F0 = np.zeros((n, len(inputs)))
        for j, (kind, i) in enumerate(zip(kinds, index)):
            if kind == "payload":
                F0[:, j] = self.B[:, i]
            elif kind == "strut":
                F0[:, j] = self._plant().Bf[:, i]
        base = any(k == "base_acceleration" for k in kinds)
        P = self._plant() if (base or any(k == "strut" for k in kinds)) else None
        nz = 12 if base else 0
        rhs = [self.K, self.C, F0] + ([P.Kz, P.Cz, P.Mz] if base else [])
        sol = np.linalg.solve(self.M, np.hstack(rhs))
        parts = np.split(sol, np.cumsum([r.shape[1] for r in rhs])[:-1], axis=1)
        MK, MC, MF = parts[:3]
        A = np.zeros((2 * n + nz, 2 * n + nz))
        A[:n, n:2 * n] = np.eye(n)
        A[n:2 * n, :n], A[n:2 * n, n:2 * n] = -MK, -MC
        B = np.zeros((2 * n + nz, len(inputs)))
        C = np.hstack([Wq - Wa @ MK, Wv - Wa @ MC, np.zeros((len(outputs), nz))])
        D = np.zeros((len(outputs), len(inputs)))
        for j, (kind, i) in enumerate(zip(kinds, index)):
            if kind == "strut":
                D[:, j] = rows[6][:, j]
        acc = [j for j, k in enumerate(kinds) if k == "base_acceleration"]
        other = [j for j in range(len(kinds)) if j not in acc]
        B[n:2 * n, other] = MF[:, other]
        D[:, other] += Wa @ MF[:, other]
        if base:
            MKz, MCz, MMz = parts[3:]
            A[n:2 * n, 2 * n:2 * n + 6], A[n:2 * n, 2 * n + 6:] = -MKz, -MCz
            A[2 * n:2 * n + 6, 2 * n + 6:] = np.eye(6)
            C[:, 2 * n:2 * n + 6] = Z0 - Wa @ MKz
            C[:, 2 * n + 6:] = Z1 - Wa @ MCz
            for j in acc:
                B[n:2 * n, j] = -MMz[:, index[j]]
                B[2 * n + 6 + index[j], j] = 1.0
                D[:, j] = Z2[:, index[j]] - Wa @ MMz[:, index[j]]
        states = list(self.coordinates) + [f"{c}_dot" for c in self.coordinates]
        if base:
            states += [f"base_{c}" for c in MOTIONS] + [f"base_{c}_dot" for c in MOTIONS]
        return A, B, C, D, states

    def _output_maps(self, links: bool):
        if not links:
            return self.Wq, self.Wv, self.Wa

        def pick(W):
            return W[:, :6, :].reshape(-1, self.n)
        return pick(self.link_Wq), pick(self.link_Wv), pick(self.link_Wa)

    @functools.cached_property
    def _modal(self):
        """Eigen-decomposition of the first-order system, or None if ill-conditioned.

        ``(poles, phi, psi)``: ``(s^2 M + s C + K)^-1 = phi (s - poles)^-1 psi``.
        """
        w = self._working
        n = w.n
        try:
            A, _, _, _ = first_order(w.M, w.C, w.K, w.B, w.Wq, w.Wv, w.Wa)
            poles, V = np.linalg.eig(A)
            if not np.linalg.cond(V) <= MODAL_CONDITION_LIMIT:
                return None
            if pole_spread(poles) > MODAL_SPREAD_LIMIT:
                return None
            psi = np.linalg.solve(V, np.vstack([np.zeros((n, n)), np.linalg.inv(w.M)]))
        except np.linalg.LinAlgError:
            return None
        return poles, V[:n], psi

    @functools.cached_property
    def _laurent(self):
        """``G2, G3, G4`` of ``(s^2 M + s C + K)^-1 = G2 / s^2 + G3 / s^3 + G4 / s^4 + ...``."""
        w = self._working
        Minv = np.linalg.inv(w.M)
        A1, A0 = Minv @ w.C, Minv @ w.K
        return Minv, -A1 @ Minv, (A1 @ A1 - A0) @ Minv

    def transfer_matrix(self, frequency_hz, links: bool = False,
                        method: str = "auto", inputs=None, outputs=None) -> FrequencyResponse:
        """H(f) of any plant: outputs per unit input, on any frequency grid.

        Default: the base wrench per unit payload force/torque (the paper's H). Vectorised
        over frequency, no Python loop: by default through the exact partial-fraction
        form of ``Y(s) = W(s) (s^2 M + s C + K)^-1 F(s) + D(s)`` (one eigendecomposition
        per model, cached; residues at the poles plus the polynomial part from the
        expansion at infinity, so improper plants such as base displacement to base
        force are exact too); when the eigenvector matrix is ill-conditioned (a
        near-defective system) it falls back to a batched solve.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.
        links : bool
            If True, also return the per-link base force and joint couple under the
            selected inputs (``FrequencyResponse.links``, shape ``(n_f, n_links, 6, m)``).
        method : {"auto", "modal", "solve"}
            Force one of the two evaluations (they agree to round-off).
        inputs, outputs : str or sequence of str, optional
            Signal groups or single signals (README, "Signals and plants"); default
            ``payload_wrench`` to ``base_wrench``. ``base_motion`` is a displacement.

        Returns
        -------
        FrequencyResponse
            ``H[k, i, j]``: output ``i`` per unit input ``j`` at frequency ``k``.

        Examples
        --------
        >>> import hexlin, numpy as np
        >>> model = hexlin.linearize(hexlin.preset("hexapod2"))
        >>> T = model.transfer_matrix([0.01], inputs="base_motion", outputs="payload_motion")
        >>> bool(abs(T["payload_z", "base_z"][0] - 1) < 1e-3)
        True
        """
        f = check_frequencies(frequency_hz)
        if method not in ("auto", "modal", "solve"):
            raise ModelError(f"method: must be auto, modal or solve, got {shown(method)}")
        inputs, outputs = self._resolve(inputs, outputs)
        if links:
            outputs = outputs + [(g, 3 * i + c, "") for i in range(self.n_links)
                                 for g in ("link_base_force", "link_joint_couple")
                                 for c in range(3)]
        if method == "modal" and self._modal is None:
            raise ModelError("method: the modal form is ill-conditioned for this model; "
                             "use method='solve'")
        Y = self._evaluate(2j * np.pi * f, inputs, outputs, method)
        if not (self._modal_bound(inputs, outputs, method, f) < _FINITE_BOUND
                or _all_finite(Y)):
            raise ModelError("H: non-finite values: the model's values overflow double "
                             "precision at these frequencies; check it for extreme values")
        p = len(outputs) - (6 * self.n_links if links else 0)
        per_link = (Y[:, p:].reshape(len(f), self.n_links, 6, len(inputs)) if links
                    else None)
        return FrequencyResponse(frequency_hz=f, H=Y[:, :p], links=per_link,
                                 label=self.manipulator.name,
                                 inputs=tuple(x[2] for x in inputs),
                                 outputs=tuple(x[2] for x in outputs[:p]))

    def transmissibility(self, frequency_hz) -> FrequencyResponse:
        """Base motion to payload motion: ``transfer_matrix(inputs="base_motion",
        outputs="payload_motion")``, the 6x6 displacement transmissibility.

        Translations in m per m, rotations in rad per rad (cross terms m per rad and rad
        per m), base motion about G and payload motion of the CM, space frame.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        FrequencyResponse
        """
        return self.transfer_matrix(frequency_hz, inputs="base_motion",
                                    outputs="payload_motion")

    def compliance(self, frequency_hz) -> FrequencyResponse:
        """Payload wrench to payload motion: ``transfer_matrix(inputs="payload_wrench",
        outputs="payload_motion")``, the payload's dynamic compliance on its isolator.

        m per N, rad per N m (cross terms m per N m and rad per N); the wrench in the
        payload body frame, the motion in the space frame.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.

        Returns
        -------
        FrequencyResponse
        """
        return self.transfer_matrix(frequency_hz, inputs="payload_wrench",
                                    outputs="payload_motion")

    def _evaluate(self, s, inputs, outputs, method="auto"):
        """``Y(s)``, shape (n_f, n_out, n_in), in the model's working coordinates.

        Base-motion columns have two exact forms: relative to the rigid motion with the
        base (accurate below the modes, where the payload follows the base) and absolute
        (accurate above them, where it stays still); each frequency takes the better one,
        switching at the geometric mean of the slowest and fastest poles.
        """
        w = self._working
        modal = self._modal if method != "solve" else None
        base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
        if not base:
            return w._evaluate_form(s, inputs, outputs, True, modal)
        if not w._rigid[1]:
            return w._evaluate_form(s, inputs, outputs, False, modal)
        if modal is None:
            return w._evaluate_form(s, inputs, outputs, True, modal)
        low = np.abs(s) < self._crossover
        k = int(low.sum())
        if k == len(s) or k == 0:
            return w._evaluate_form(s, inputs, outputs, k > 0, modal)
        Y = np.empty((len(s), len(outputs), len(inputs)), complex)
        if low[:k].all():  # ascending grid: each form written into its rows, no copies
            w._evaluate_form(s[:k], inputs, outputs, True, modal, out=Y[:k])
            w._evaluate_form(s[k:], inputs, outputs, False, modal, out=Y[k:])
            return Y
        for index, relative in ((low, True), (~low, False)):
            Y[index] = w._evaluate_form(s[index], inputs, outputs, relative, modal)
        return Y

    def _modal_bound(self, inputs, outputs, method, f) -> float:
        """An upper bound on ``|Y|`` over the grid ``f`` (Hz) where ``Y`` comes from the
        modal form (inf elsewhere): on ``s = 2 j pi f``, ``|1 / (s - lambda)| <=
        1 / |Re lambda|`` and ``|s^p|`` is largest at an end of the grid, so each entry
        is at most the sum over basis terms of these times the largest coefficient."""
        w = self._working
        if method == "solve" or w._modal is None:
            return math.inf
        cache = w.__dict__.setdefault("_bound_cache", {})
        key = (tuple(inputs), tuple(outputs))
        terms = cache.get(key)
        if terms is None:  # per group: the sum over poles of max |coefficient| / |Re
            poles = w._modal[0]  # lambda| and (power, max |coefficient|) per power of s
            damping = np.abs(poles.real)
            base = any(g in ("base_motion", "base_acceleration") for g, _, _ in inputs)
            terms = []
            for relative in ((True, False) if base else (True,)):
                for _, shift, powers, coefs in w._prepared(inputs, outputs, relative,
                                                           w._modal)[0]:
                    size = np.abs(coefs).max(axis=1) if coefs.size else np.zeros(len(coefs))
                    fractions = (float(np.sum(size[:len(poles)] / damping))
                                 if np.all(damping > 0) and not shift else math.inf)
                    terms.append((fractions, list(zip(powers, size[len(poles):].tolist()))))
            cache[key] = terms
        s_low, s_high = 2 * math.pi * float(f.min()), 2 * math.pi * float(f.max())
        bound = 0.0
        for fractions, powers in terms:
            for power, size in powers:
                fractions += size * max(s_low ** power, s_high ** power)
            bound = max(bound, fractions)
        return bound

    @functools.cached_property
    def _crossover(self) -> float:
        """|s| where base-motion columns switch from the relative to the absolute form."""
        size = np.abs(self._modal[0])
        size = size[size > 0]
        return math.sqrt(size.min() * size.max())

    def _prepared(self, inputs, outputs, relative, modal):
        """Coefficients of ``Y(s)`` in a basis of functions of s, cached per plant.

        Returns ``(groups, solve_parts)``: per group of input columns sharing a power of
        s, ``(columns, q, powers, coefficients)`` with
        ``Y[:, :, columns] = [s^q / (s - poles), s^(p + q) for p in powers] @ coefficients``.
        """
        cache = self.__dict__.setdefault("_prepared_cache", {})
        key = (tuple(inputs), tuple(outputs), relative, modal is not None)
        if key in cache:
            return cache[key]
        rows = self._output_rows(outputs, inputs)
        Wq, Wv, Wa = rows[:3]
        F0, F1, F2, kinds, index = self._input_columns(inputs, relative)
        D = self._direct(rows, kinds, index, relative)
        base = np.array([k in ("base_motion", "base_acceleration") for k in kinds], bool)
        p, m = len(outputs), len(inputs)
        terms = {}  # power of s -> (p, m) coefficient
        for k in range(3):  # direct terms
            powers = np.where(base, k - 2, k) if relative else np.full(m, k)
            for power in set(powers.tolist()):
                block = np.where(powers == power, D[k], 0.0)
                terms[power] = terms.get(power, 0.0) + block
        residues = None
        if modal is not None:
            poles, phi, psi = modal
            Wphi = Wq @ phi + (Wv @ phi) * poles + (Wa @ phi) * poles ** 2
            psiF = psi @ F0 + poles[:, None] * (psi @ F1) + poles[:, None] ** 2 * (psi @ F2)
            residues = Wphi.T[:, :, None] * psiF[:, None, :]
            G2, G3, G4 = self._laurent
            P = [Wa @ (G2 @ F0 + G3 @ F1 + G4 @ F2) + Wv @ (G2 @ F1 + G3 @ F2) + Wq @ G2 @ F2,
                 Wa @ (G2 @ F1 + G3 @ F2) + Wv @ G2 @ F2, Wa @ G2 @ F2]
            for power, block in enumerate(P):
                terms[power] = terms.get(power, 0.0) + block
        q = np.zeros(m, int)
        for j, kind in enumerate(kinds):
            if kind == "base_motion" and relative:
                q[j] = 2
            elif kind == "base_acceleration" and not relative:
                q[j] = -2
        groups = []
        for qq in sorted(set(q.tolist())):
            cols = np.flatnonzero(q == qq)
            local = {}
            res = None if residues is None else residues[:, :, cols]
            shift = qq
            if qq == 2 and res is not None:
                # s^2 / (s - l) = s + l + l^2 / (s - l): no extra pass over the grid
                local[1] = res.sum(0)
                local[0] = (poles[:, None, None] * res).sum(0)
                res = poles[:, None, None] ** 2 * res
                shift = 0
            for power, block in terms.items():
                block = np.broadcast_to(np.asarray(block), (p, m))[:, cols]
                local[power + qq] = local.get(power + qq, 0.0) + block
            live = [power for power, block in sorted(local.items()) if np.any(block != 0)]
            coefs = [np.asarray(local[power]).reshape(1, -1) for power in live]
            if res is not None:
                coefs.insert(0, res.reshape(len(res), -1))
            groups.append((cols, shift, [power - shift for power in live],
                           np.vstack(coefs) if coefs else np.zeros((0, p * len(cols)))))
        groups = _merged_groups(groups, 0 if residues is None else len(poles), p)
        result = (groups, (rows, F0, F1, F2, D, q, terms))
        cache[key] = result
        return result

    @functools.cached_property
    def _pencil(self):
        """Generalised Schur (QZ) form of the first-order pencil, done once.

        With ``x = [q, q']``, ``(s E - A) x = [0; R]`` for ``E = diag(I, M)`` and
        ``A = [[0, I], [-K, -C]]`` (no ``M^-1``: the pencil keeps the conditioning of
        M, C and K); ``E = Q BB Z^H``, ``A = Q AA Z^H`` with BB, AA upper triangular.
        """
        n = self.n
        E = scipy.linalg.block_diag(np.eye(n), self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-self.K, -self.C]])
        AA, BB, Q, Z = scipy.linalg.qz(A, E, output="complex")
        return AA, BB, Q.conj().T[:, n:], Z[:n]

    def _pencil_solve(self, s, R):
        """``(s^2 M + s C + K)^-1 R(s)`` for every ``s``: one triangular solve per
        frequency on the cached QZ form, O(n^2) each (the fallback when the modal form
        is ill-conditioned)."""
        AA, BB, Qb, Zq = self._pencil
        rhs = Qb @ R
        Y = np.empty(rhs.shape, complex)
        for k, sk in enumerate(s):
            shifted = sk * BB - AA
            if not np.all(np.diag(shifted)):
                raise ModelError("frequency_hz: the dynamic stiffness s^2 M + s C + K is "
                                 f"singular at {abs(sk) / (2 * math.pi):g} Hz (a pole)")
            Y[k] = scipy.linalg.solve_triangular(shifted, rhs[k], check_finite=False)
        return Zq @ Y

    def _evaluate_form(self, s, inputs, outputs, relative, modal, out=None, damping=None):
        """``Y(s)`` in one form; the modal form writes into ``out`` (C-contiguous,
        shape (n_f, n_out, n_in)) when given; ``damping`` (n_s, n, n), with ``modal``
        None: the damping matrix of each point (a rotor at each point's speed) in place
        of ``C``."""
        groups, (rows, F0, F1, F2, D, q, terms) = self._prepared(inputs, outputs, relative,
                                                                   modal)
        p, m = len(outputs), len(inputs)
        ss = s[:, None, None]
        if modal is None:
            Wq, Wv, Wa = rows[:3]
            R = F0 + ss * F1 + ss ** 2 * F2
            if self.n > DENSE_SOLVE_LIMIT and damping is None:
                X = self._pencil_solve(s, R)
            else:
                C = self.C if damping is None else damping
                try:
                    X = np.linalg.solve(ss ** 2 * self.M + ss * C + self.K, R)
                except np.linalg.LinAlgError:
                    raise ModelError("frequency_hz: the dynamic stiffness s^2 M + s C + K is "
                                     "singular at one of the frequencies") from None
            Y = (Wq + ss * Wv + ss ** 2 * Wa) @ X
            for power, block in terms.items():
                Y = Y + ss ** power * block
            return Y * ss ** q
        poles = modal[0]
        Y = np.empty((len(s), p, m), complex) if out is None else out
        for cols, qq, powers, coefs in groups:
            basis = np.empty((len(s), len(poles) + len(powers)), complex)
            fractions = basis[:, :len(poles)]
            np.subtract(s[:, None], poles[None, :], out=fractions)
            np.divide(1.0, fractions, out=fractions)
            if qq:
                basis[:, :len(poles)] *= s[:, None] ** qq
            for k, power in enumerate(powers):
                basis[:, len(poles) + k] = s ** (power + qq)
            if len(cols) == m and Y.flags.c_contiguous:  # one product, written in place
                np.matmul(basis, coefs, out=Y.reshape(len(s), p * m))
            else:
                Y[:, :, cols] = (basis @ coefs).reshape(len(s), p, len(cols))
        return Y

    def save(self, path, inputs=None, outputs=None):
        """Write the plant for MATLAB/Simulink (``.mat``) or numpy (``.npz``), atomically.

        Keys: ``A, B, C, D`` (the :meth:`state_space` of ``inputs`` to ``outputs``),
        ``M_mass, C_damping, K_stiffness`` (M, C, K; ``C`` is the state space's output
        matrix), ``B_payload`` (payload wrench input map), ``input_names``,
        ``output_names``, ``state_names``, ``coordinates`` and ``name``.

        Parameters
        ----------
        path : path-like
            Ending in ``.mat`` (scipy.io.savemat, MATLAB 5 format: names as cell arrays
            of strings) or ``.npz`` (numpy.savez, names as string arrays).
        inputs, outputs : str or sequence of str, optional
            As for :meth:`state_space`.

        Returns
        -------
        pathlib.Path
        """
        from ..files import write_plant

        sys = self.state_space(inputs=inputs, outputs=outputs)
        data = {"A": sys.A, "B": sys.B, "C": sys.C, "D": sys.D, "M_mass": self.M,
                "C_damping": self.C, "K_stiffness": self.K, "B_payload": self.B}
        names = {"input_names": sys.input_labels, "output_names": sys.output_labels,
                 "state_names": sys.state_labels, "coordinates": list(self.coordinates)}
        return write_plant(path, data, names, self.manipulator.name)

    def modes(self) -> Modes:
        """Undamped natural frequencies and mode shapes (generalised eigenproblem K, M).

        Returns
        -------
        Modes
        """
        return undamped_modes(self.M, self.K, self.coordinates,
                              self.manipulator.length_scale, self.manipulator.name)

    def natural_frequencies(self) -> np.ndarray:
        """Sorted undamped natural frequencies (Hz).

        With a rotor turning, the undamped gyroscopic ones: the moduli of the imaginary
        parts of the eigenvalues of ``M q'' + Omega G q' + K q = 0``
        (:func:`hexlin.engines.rotors.spinning_modes`); :meth:`modes` stays the
        non-spinning eigenproblem (K, M).
        """
        if self.spinning:
            from .rotors import spinning_modes

            return spinning_modes(self)[0]
        return self.modes().frequencies_hz


def undamped_modes(M, K, coordinates, length_scale: float, label: str = "") -> Modes:
    """Undamped natural frequencies and mode shapes of ``K v = w^2 M v``.

    Parameters
    ----------
    M, K : ndarray, shape (n, n)
        Mass and stiffness matrices over ``coordinates``.
    coordinates : sequence of str
        The coordinates (the order of ``q``): payload motions and others (a rotor's on
        its bearings), of which only the payload motions enter the shapes.
    length_scale : float
        Rotation scale (m) that makes rotations and translations comparable when a
        repeated mode's basis is chosen (:func:`canonical_basis`).
    label : str
        The modes' label (the model's name).

    Returns
    -------
    Modes
    """
    try:
        w2, shapes = scipy.linalg.eigh(K, M)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ModelError(f"modes: the generalised eigenproblem (K, M) failed ({error})"
                         ) from None
    w2 = np.clip(w2, 0.0, None)
    scale = np.array([length_scale if is_rotation(c) else 1.0 for c in coordinates])
    shapes = canonical_basis(w2, shapes, scale)
    own = [j for j, c in enumerate(coordinates) if c in MOTIONS]
    rows = [MOTIONS.index(coordinates[j]) for j in own]
    full = np.zeros((len(MOTIONS), len(coordinates)))
    full[rows] = shapes[own]
    full = normalise_modes(full)
    energy = np.zeros((len(MOTIONS), len(coordinates)))
    energy[rows] = np.diag(M)[own, None] * shapes[own] ** 2
    return Modes(frequencies_hz=np.sqrt(w2) / (2 * np.pi), shapes=full,
                 label=label,
                 energy=energy / energy.sum(axis=0, keepdims=True))


def is_rotation(name: str) -> bool:
    """Whether a coordinate is an angle (payload rotation, joint bending or torsion, rotor
    rocking), which is scaled by a length where compared with translations.

    Parameters
    ----------
    name : str
        Coordinate name (``rx``, ``link1.base_bending_a``, ``RW1.rocking_1``).

    Returns
    -------
    bool
    """
    return name in ("rx", "ry", "rz") or any(word in name for word in
                                             ("bending", "torsion", "rocking"))


def _describe(vector: np.ndarray, coordinates) -> str:
    """Words for a motion given as a vector over ``coordinates``."""
    vector = vector / np.abs(vector).max()
    parts = [(abs(x), f"{x:+.2f} {coordinates[i]}") for i, x in enumerate(vector)
             if abs(x) > 0.05]
    if len(parts) == 1:
        return _MOTION_WORDS[coordinates[int(np.abs(vector).argmax())]]
    return "combined motion " + " ".join(p for _, p in sorted(parts, reverse=True))



@dataclass(frozen=True)
class FrequencyResponse:
    """A transfer matrix on a frequency grid, with the names of its signals.

    Array layout (one convention everywhere, ``bode.json`` included):
    ``H[k, i, j]`` is output ``i`` per unit input ``j`` at ``frequency_hz[k]``, shape
    ``[n_f, n_out, n_in]``; JSON nests it as ``[n_out][n_in][n_f]``.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_f,)
    H : ndarray, shape (n_f, n_out, n_in), complex
        Default: rows base Fx, Fy, Fz, Mx, My, Mz (space frame, moments about G);
        columns payload Fx, Fy, Fz, Tx, Ty, Tz (body frame). ``H[:, i-1, j-1]`` is the
        paper's H_ij.
    links : ndarray, shape (n_f, n_links, 6, n_in), complex, or None
        Per link: base force (3 rows) and base-joint reaction couple (3 rows).
    label : str
    inputs, outputs : tuple of str
        Signal names of the columns and rows (``payload_Fx``, ``base_Fz``, ...).
    coherence : ndarray, shape (n_f, n_out, n_in), or None
        Of a measured response: the ordinary coherence of each entry (0-1).
    """

    frequency_hz: np.ndarray
    H: np.ndarray
    links: np.ndarray | None = None
    label: str = ""
    inputs: tuple = tuple(f"payload_{c}" for c in INPUTS)
    outputs: tuple = tuple(f"base_{c}" for c in OUTPUTS)
    coherence: np.ndarray | None = None

    def __sub__(self, other: FrequencyResponse) -> FrequencyResponse:
        """The difference of two responses on the same grid and signals (test - model).

        Parameters
        ----------
        other : FrequencyResponse

        Returns
        -------
        FrequencyResponse
        """
        if not isinstance(other, FrequencyResponse):
            return NotImplemented
        if (self.inputs, self.outputs) != (other.inputs, other.outputs):
            raise ModelError("responses: their signals differ; subtract responses of the "
                             "same inputs and outputs")
        if self.frequency_hz.shape != other.frequency_hz.shape or not np.allclose(
                self.frequency_hz, other.frequency_hz, rtol=1e-12, atol=0):
            raise ModelError("responses: their frequency grids differ")
        return FrequencyResponse(self.frequency_hz, self.H - other.H,
                                 label=f"{self.label} - {other.label}", inputs=self.inputs,
                                 outputs=self.outputs)

    def __getitem__(self, key) -> np.ndarray:
        """``fr["base_Fz", "payload_Fz"]``: one entry over frequency, by signal names.

        Parameters
        ----------
        key : tuple of (str or int)
            Output and input, as names or 0-based indices.

        Returns
        -------
        ndarray, shape (n_f,)
        """
        if not (isinstance(key, tuple) and len(key) == 2):
            raise ModelError(f"index: must be (output, input), got {key!r}")
        out, inp = (self._position(k, names, what) for k, names, what in
                    ((key[0], self.outputs, "output"), (key[1], self.inputs, "input")))
        return self.H[:, out, inp]

    @staticmethod
    def _position(key, names, what):
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not -len(names) <= key < len(names):
                raise ModelError(f"{what}: index {key} out of range (0-{len(names) - 1})")
            return int(key)
        if key not in names:
            shown = ", ".join(names) if len(names) <= 12 else \
                ", ".join(names[:12]) + f", ... ({len(names)} in all)"
            raise ModelError(f"{what}: {key!r} is not one of this response's {what}s "
                             f"({shown})")
        return names.index(key)

    def to_frd(self):
        """The response as a python-control ``FrequencyResponseData`` (rad/s, names kept).

        Returns
        -------
        control.FrequencyResponseData
        """
        import control
        return control.frd(np.moveaxis(self.H, 0, -1), 2 * np.pi * self.frequency_hz,
                           inputs=list(self.inputs), outputs=list(self.outputs),
                           name=self.label or None)

    def save(self, path):
        """Write the response, atomically, as ``.npz`` or as UFF 58 records (``.uff``/``.unv``).

        ``.npz``: ``frequency_hz`` (Hz), ``H`` (complex, ``[n_out, n_in, n_f]``, the layout
        of measured FRF files and of ``bode.json``), ``inputs``, ``outputs`` (signal names),
        ``label`` and, when there is one, ``coherence`` (``[n_out, n_in, n_f]``). UFF 58
        (through pyuff, the ``budget`` extra): one FRF record (function type 4, complex,
        abscissa in Hz) per entry, output ``i`` per input ``j``, with the signal names in
        ``id1`` as ``"<output> / <input>"`` (the key :meth:`load` reads),
        ``rsp_node = i + 1``, ``ref_node = j + 1`` (direction 0: scalar), the label in
        ``id2`` and the signals' SI units in the ordinate and denominator unit labels.
        ASCII UFF keeps about 13 significant digits of H and 6 of an uneven frequency axis
        (the format's fields); ``.npz`` keeps every bit.

        Parameters
        ----------
        path : path-like
            Ending in ``.npz``, ``.uff`` or ``.unv``.

        Returns
        -------
        pathlib.Path
        """
        from pathlib import Path

        from ..files import atomic_write

        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".uff", ".unv"):
            raise ModelError(f"path: must end in .npz, .uff or .unv, got {str(path)!r}")
        H = np.moveaxis(np.asarray(self.H, complex), 0, -1)       # [n_out, n_in, n_f]
        f = np.asarray(self.frequency_hz, float)
        if suffix == ".npz":
            def write(tmp):
                extra = {} if self.coherence is None else {
                    "coherence": np.moveaxis(np.asarray(self.coherence, float), 0, -1)}
                with open(tmp, "wb") as stream:
                    np.savez(stream, frequency_hz=f, H=H, inputs=np.array(self.inputs),
                             outputs=np.array(self.outputs), label=np.array(self.label),
                             **extra)
            return atomic_write(path, write)
        try:
            import pyuff
        except ImportError:
            raise ModelError("path: writing UFF needs pyuff; install it with "
                             "pip install \"hexlin[budget]\"") from None
        from ..conventions import signal_unit

        records = [pyuff.prepare_58(
            func_type=4, rsp_node=i + 1, rsp_dir=0, ref_node=j + 1, ref_dir=0,
            rsp_ent_name="hexlin", ref_ent_name="hexlin", id1=f"{out} / {inp}",
            id2=self.label[:80], data=H[i, j], x=f, abscissa_spec_data_type=18,
            ordinate_spec_data_type=0, orddenom_spec_data_type=0,
            abscissa_axis_units_lab="Hz", ordinate_axis_units_lab=signal_unit(out) or "NONE",
            orddenom_axis_units_lab=signal_unit(inp) or "NONE", binary=0)
            for i, out in enumerate(self.outputs) for j, inp in enumerate(self.inputs)]

        def write_uff(tmp):
            pyuff.UFF(str(tmp)).write_sets(records, mode="overwrite")
        return atomic_write(path, write_uff)

    @classmethod
    def load(cls, path) -> FrequencyResponse:
        """Read a response written by :meth:`save` (or a measured one in the same layout).

        Parameters
        ----------
        path : path-like
            ``.npz`` (keys ``frequency_hz``, ``H`` ``[n_out, n_in, n_f]``, ``inputs``,
            ``outputs``, optional ``label`` and ``coherence`` ``[n_out, n_in, n_f]``, 0-1)
            or UFF 58 (``.uff``/``.unv``: FRF records whose
            ``id1`` reads ``"<output> / <input>"``, every pair once, one frequency axis).

        Returns
        -------
        FrequencyResponse
        """
        from pathlib import Path

        from ..conventions import check_frequencies

        path = Path(path)
        field = f"path: {path.name}"
        suffix = path.suffix.lower()
        if suffix == ".npz":
            if not path.is_file():
                raise ModelError(f"path: {str(path)!r} is not a file")
            try:
                with np.load(path, allow_pickle=False) as npz:
                    data = {key: npz[key] for key in npz.files}
            except Exception as error:  # zipfile, pickle and format errors alike
                raise ModelError(f"{field}: not a readable .npz file ({type(error).__name__})"
                                 ) from None
            missing = [k for k in ("frequency_hz", "H", "inputs", "outputs") if k not in data]
            if missing:
                raise ModelError(f"{field}: missing array {missing[0]!r} (need frequency_hz, "
                                 "H [n_out, n_in, n_f], inputs, outputs)")
            f = check_frequencies(data["frequency_hz"], f"{field}: frequency_hz")
            H = np.asarray(data["H"])
            inputs = tuple(str(x) for x in np.atleast_1d(data["inputs"]))
            outputs = tuple(str(x) for x in np.atleast_1d(data["outputs"]))
            if H.shape != (len(outputs), len(inputs), len(f)):
                raise ModelError(f"{field}: H has shape {H.shape}, expected [n_out, n_in, "
                                 f"n_f] = {(len(outputs), len(inputs), len(f))}")
            label = str(data["label"]) if "label" in data else path.stem
            coherence = None
            if "coherence" in data:
                coherence = np.asarray(data["coherence"], float)
                if coherence.shape != H.shape:
                    raise ModelError(f"{field}: coherence has shape {coherence.shape}, "
                                     f"expected that of H, {H.shape}")
                if not np.all((coherence >= 0) & (coherence <= 1)):
                    raise ModelError(f"{field}: coherence must lie in [0, 1]")
                coherence = np.moveaxis(coherence, -1, 0)
            return cls(frequency_hz=f, H=np.moveaxis(H.astype(complex), -1, 0), label=label,
                       inputs=inputs, outputs=outputs, coherence=coherence)
        if suffix not in (".uff", ".unv"):
            raise ModelError(f"path: must end in .npz, .uff or .unv, got {str(path)!r}")
        from ..description.toml import read_uff
        from ..description.uff import check_abscissa
        entries, f, label = {}, None, ""
        for k, r in enumerate(read_uff(path, "path")):
            where = f"{field}: record {k + 1}"
            if r.get("type") != 58:
                raise ModelError(f"{where} is of type {shown(r.get('type'))}, not an FRF (58)")
            check_abscissa(r, where)
            out, sep, inp = str(r.get("id1", "")).partition(" / ")
            if not sep:
                raise ModelError(f"{where}: id1 must name the entry as '<output> / <input>'")
            x = np.asarray(r["x"], float)
            if f is None:
                f, label = check_frequencies(x, f"{where}: frequencies"), str(r.get("id2", ""))
            elif len(x) != len(f) or np.abs(x - f).max() > 1e-9 * f.max():
                raise ModelError(f"{where}: its frequencies differ from record 1's")
            if (out.strip(), inp.strip()) in entries:
                raise ModelError(f"{where}: the entry {out.strip()} / {inp.strip()} appears "
                                 "twice")
            entries[out.strip(), inp.strip()] = np.asarray(r["data"], complex)
        if not entries:
            raise ModelError(f"{field}: no FRF records")
        outputs = tuple(dict.fromkeys(o for o, _ in entries))
        inputs = tuple(dict.fromkeys(i for _, i in entries))
        missing = [(o, i) for o in outputs for i in inputs if (o, i) not in entries]
        if missing:
            raise ModelError(f"{field}: no record for the entry {missing[0][0]} / "
                             f"{missing[0][1]} (every output per every input is needed)")
        H = np.array([[entries[o, i] for i in inputs] for o in outputs])
        return cls(frequency_hz=f, H=np.moveaxis(H, -1, 0), label=label.strip() or path.stem,
                   inputs=inputs, outputs=outputs)

    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |H|`` (see :func:`hexlin.conventions.magnitude_db`: exact zeros -400 dB)."""
        return magnitude_db(self.H)

    def phase_deg(self) -> np.ndarray:
        """Phase of H in degrees, in (-180, 180]."""
        return np.degrees(np.angle(self.H))

    def entry(self, i, j=None) -> np.ndarray:
        """The paper's H_ij as a complex array over frequency.

        Parameters
        ----------
        i : int, str or tuple
            1-based row (output) index, or a whole entry (``"H15"``, ``(1, 5)``).
        j : int, optional
            1-based column (input) index when ``i`` is a row.

        Returns
        -------
        ndarray
        """
        i, j = parse_entry((i, j) if j is not None else i)
        return self.H[:, i - 1, j - 1]

    def plot(self, entries=None, **kwargs):
        """Bode magnitude (dB) against frequency (Hz, log axis); see :mod:`hexlin.plot`.

        Parameters
        ----------
        entries : sequence of (int, int), optional
            1-based (row, column) pairs; default the diagonal.
        **kwargs
            Passed to :func:`hexlin.plot.plot_transfer_matrix`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plot import plot_transfer_matrix
        return plot_transfer_matrix([self], entries=entries, **kwargs)


@dataclass(frozen=True)
class Modes:
    """Undamped payload modes.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n,)
        Sorted natural frequencies (Hz).
    shapes : ndarray, shape (6, n)
        Mode shapes over ``x, y, z, rx, ry, rz`` (space frame), each scaled so its
        largest component is +1 (locked motions are 0). Repeated modes are given in the
        basis of :func:`canonical_basis`.
    label : str
        A name for legends and tables (the model's name).
    energy : ndarray, shape (6, n), optional
        Share of each motion in each mode's kinetic energy (columns sum to 1).
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    label: str = ""
    energy: np.ndarray | None = None

    def describe(self, j: int) -> str:
        """Words for mode ``j``: its motions by their share of the kinetic energy.

        The share of motion ``i`` is ``M_ii v_i^2 / sum_k M_kk v_k^2`` (diagonal masses and
        inertias, so translations and rotations compare in joules, not in m against rad).

        Parameters
        ----------
        j : int
            0-based mode index (column of :attr:`shapes`).

        Returns
        -------
        str
        """
        if self.energy is None:
            return _describe(self.shapes[:, j], MOTIONS)
        share = self.energy[:, j]
        order = [i for i in np.argsort(-share) if share[i] >= 0.01]
        if share[order[0]] >= 0.99:
            return _MOTION_WORDS[MOTIONS[order[0]]]
        return " + ".join(f"{MOTIONS[i]} {100 * share[i]:.0f} %" for i in order)

    def table(self) -> str:
        """A plain-text table of the natural frequencies and their dominant motions."""
        lines = [f"{'mode':>4}  {'f (Hz)':>10}  motion"]
        for j, f in enumerate(self.frequencies_hz):
            lines.append(f"{j + 1:>4}  {f:>10.4f}  {self.describe(j)}")
        return "\n".join(lines)

    def plot(self, ax=None):
        """Bar chart of the mode shapes; see :mod:`hexlin.plot`.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into (default: a new figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plot import plot_modes
        return plot_modes(self, ax=ax)


