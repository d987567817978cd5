"""A wheel's waterfall with the plant at each speed of its sweep (issue 23 item 4).

A wheel source that names one of the model's rotors (``rotor = "RW1"`` in its
``[[sources]]`` table) is that rotor: at each speed of the sweep the plant is the model
with that rotor at that speed. Only the gyroscopic term changes with speed and it is
linear in it, ``C(Omega) = C_0 + Omega G``, so the whole waterfall is one batched solve of
the dynamic stiffness ``s^2 M + s C(Omega) + K`` over (speed, line) points: no
linearisation per speed. The resonance speeds added to the sweep are where each line
crosses a natural frequency of the plant at that speed (:func:`hexlin.campbell.crossings`,
in closed form or by root finding, never sampled), and the worst level of each line and
output over the sweep is located between the samples (:func:`worst_lines`), not taken at
the worst sample.

The lines act on the payload (the wheel's housing) as in :func:`hexlin.budget.spectra.waterfall`,
or with ``acts_on = "rotor"`` on the rotor body of a rotor on its bearings (its static
imbalance: a force rotating at the speed, at the rotor's CM; :func:`input_map`).
"""

from __future__ import annotations

import math

import numpy as np

from ..conventions import OUTPUTS
from ..errors import ModelError
from ..kinematics import transport
from .spectra import drop_roundoff, hard_mount_matrix

#: Singular values of a rotor's G below this fraction of the largest are its null space.
_RANK_RTOL = 1e-12

#: Matrix entries per block of the batched solve (keeps temporaries in cache and bounded).
_BLOCK_ENTRIES = 1 << 18
#: Golden-section steps of the refinement (the bracket shrinks by 0.618 each).
_REFINE_STEPS = 45


def check_rotor(model, source) -> None:
    """Raise a one-line ModelError unless the source's rotor is one of the model's.

    Parameters
    ----------
    model : LinearModel
    source : hexlin.budget.sources.WheelSource
    """
    names = [r.name for r in model.manipulator.rotors]
    if source.rotor not in names:
        have = ", ".join(names) if names else "none"
        raise ModelError(f"sources.{source.name}.rotor: no rotor named {source.rotor!r} in "
                         f"the model {model.manipulator.name!r} (its rotors: {have})")
    rotor = model.manipulator.rotors[names.index(source.rotor)]
    if _on_structure(model):
        if source.acts_on == "rotor":
            raise ModelError(f"sources.{source.name}.acts_on: 'rotor' is computed on rigid "
                             "ground only; use payload (the housing) with --base")
    if source.acts_on == "rotor" and not rotor.on_bearings:
        raise ModelError(f"sources.{source.name}.acts_on: 'rotor' needs a rotor on its "
                         f"bearings (mass, bearing); {rotor.name!r} is rigid in the payload")


def input_map(model, source) -> np.ndarray:
    """Generalised forces of a body-frame CM wrench of the source's lines, (n, 6).

    ``acts_on = "payload"``: the model's ``B``. ``"rotor"``: the line's force acts at the
    rotor's CM on the rotor body (its translation coordinates) and its moment about that
    point on the rotor's rocking; the moment about the spin axis goes to the payload
    through the speed loop. The lines are stored as wrenches at the payload CM
    (``[F, T + r x F]``), so the moment about the rotor's CM ``p`` is ``T_cm - p x F``.

    Parameters
    ----------
    model : LinearModel
    source : WheelSource

    Returns
    -------
    ndarray, shape (n, 6)
    """
    if source.acts_on != "rotor":
        return model.B
    from ..engines.rotors import rotor_coordinates

    man = model.manipulator
    rotor = [r for r in man.rotors if r.name == source.rotor][0]
    R0 = man.payload.rotation
    a = R0 @ rotor.axis
    E = R0 @ rotor.transverse_axes().T
    index = [model.coordinates.index(c) for c in rotor_coordinates(rotor.name)]
    shift = transport(-rotor.position).T  # the CM wrench -> the wrench about the rotor's CM
    B = np.zeros((model.n, 6))
    B[index[:3], :3] = R0
    B[index[3:], 3:] = E.T @ R0
    B[:, 3:] += model._selection()[3:].T @ np.outer(a, a) @ R0
    return B @ shift


def response_at_speed(model, rotor: str, speeds_rpm, frequency_hz, unit_wrenches,
                      scale=None, inputs=None) -> np.ndarray:
    """Base wrench of unit CM wrenches, each speed's lines with the rotor at that speed.

    Parameters
    ----------
    model : LinearModel or CoupledSystem
        With rotors (:func:`hexlin.linearize`); on a structure
        (:func:`hexlin.budget.core.on_structure`) the coupled plant
        with the isolator's ports at each speed (:func:`isolator_ports`).
    rotor : str
        The rotor that runs at ``speeds_rpm`` (the others keep the model's speeds).
    speeds_rpm : ndarray, shape (n_s,)
    frequency_hz : ndarray, shape (n_s, n_l)
        Line frequencies (Hz); <= 0 gives 0.
    unit_wrenches : ndarray, shape (n_l, 6), complex
        Body-frame CM wrench of each line per unit ``scale``.
    scale : ndarray, shape (n_s,), optional
        Factor per speed (``Omega^2`` for a wheel); default 1.
    inputs : ndarray, shape (n, 6), optional
        Generalised forces per unit wrench (:func:`input_map`); default the payload's
        ``B``.

    Returns
    -------
    ndarray, shape (n_s, n_l, n_out), complex
        Base force and moment about G (on a structure: then the structure's
        accelerations, :func:`output_names`).
    """
    from ..engines.rotors import gyroscopic_matrix

    speeds = np.asarray(speeds_rpm, dtype=float)
    f = np.asarray(frequency_hz, dtype=float)
    n_s, n_l = f.shape
    scale = np.ones(n_s) if scale is None else np.asarray(scale, dtype=float)
    unit = np.asarray(unit_wrenches, dtype=complex)
    if _on_structure(model):
        s = 2j * math.pi * f.ravel()
        omega = np.broadcast_to((speeds * math.pi / 30.0)[:, None], f.shape).ravel()
        wrench = np.broadcast_to(unit[None], (*f.shape, 6)).reshape(-1, 6)
        out = _coupled_response(model, rotor, s, omega, wrench).reshape(n_s, n_l, -1)
        out *= scale[:, None, None]
        out[f <= 0] = 0.0
        return out
    inputs = model.B if inputs is None else inputs
    form = _speed_form(model, rotor, inputs)
    if form is not None:
        s = 2j * math.pi * f
        omega = np.broadcast_to((speeds * math.pi / 30.0)[:, None], f.shape)
        out = form.lines(s, omega, unit) * scale[:, None, None]
    else:  # an ill-conditioned modal form: the dynamic stiffness itself
        C = model.static_damping[None] + gyroscopic_matrix(model, speeds, rotor)
        forces = unit @ inputs.T                                            # (n_l, n)
        out = _base_wrench(model, C, 2j * math.pi * f, forces[None]) * scale[:, None, None]
    out[f <= 0] = 0.0
    return out


def _speed_form(model, rotor: str, inputs):
    """The plant with ``rotor`` at any speed as a low-rank update of one modal form.

    With the other rotors at their speeds, ``Z(s, Omega) = Z0(s) + s Omega U V^T``, where
    ``U V^T`` is the rotor's gyroscopic matrix (rank 2: a skew matrix on two transverse
    rotations). The partial fractions of ``Z0`` (one eigendecomposition) give, at every
    point, the base wrench ``y0`` and ``a = V^T q`` of the line and the responses
    ``Y_U = W Z0^-1 U``, ``T = V^T Z0^-1 U`` to ``U``; Woodbury's identity then gives

        y = y0 - Y_U (I + s Omega T)^-1 s Omega a,

    exactly, one small (rank x rank) solve per point.

    Returns
    -------
    callable or None
        ``form(s, omega, wrench)`` for points ``s`` (n,), rotor speeds ``omega`` (rad/s,
        n) and body-frame CM wrenches (n, 6) -> base wrench (n, 6); None when the modal
        form is ill-conditioned.
    """
    from ..engines.linalg import first_order
    from ..engines.modal import ModalForm
    from ..engines.rotors import gyroscopic_matrix

    cache = model.__dict__.setdefault("_speed_forms", {})
    key = (rotor, inputs.tobytes())
    if key in cache:
        return cache[key]
    names = [r.name for r in model.manipulator.rotors]
    k = names.index(rotor)
    G = model.gyroscopic[k]
    C0 = model.static_damping + gyroscopic_matrix(model, [0.0], rotor)[0]
    left, sigma, right = np.linalg.svd(G)
    r = int(np.sum(sigma > _RANK_RTOL * max(sigma.max(), 1e-300)))
    U, Vt = left[:, :r] * sigma[:r], right[:r]
    n, p = model.n, len(OUTPUTS)
    zeros = np.zeros((r, n))
    A, B1, C1, D1 = first_order(model.M, C0, model.K, np.hstack([inputs, U]),
                                np.vstack([model.Wq, Vt]), np.vstack([model.Wv, zeros]),
                                np.vstack([model.Wa, zeros]))
    modal = ModalForm.of(A, B1.astype(complex), C1, D1, estimate="1-norm estimate")
    if not modal.accepted:
        cache[key] = None
        return None
    poles, VinvB, CV = modal.poles, modal.inputs, modal.outputs
    PU = VinvB[:, 6:]                                                       # (2n, r)
    # residues of W Z0^-1 U and V^T Z0^-1 U, one column per (row, column): each point is
    # then one product with 1 / (s - poles)
    m = len(poles)
    RU = (CV.T[:, :, None] * PU[:, None, :]).reshape(m, (p + r) * r)
    DU = D1[:, 6:].reshape(1, -1)

    def woodbury(ya, both, so):
        """``y0 - Y_U (I + s Omega T)^-1 s Omega a`` for points on the leading axes."""
        both = both.reshape(*both.shape[:-1], p + r, r)
        YU, T = both[..., :p, :], both[..., p:, :]
        rhs = so[..., None] * ya[..., p:]                                   # (..., r)
        if r == 2:  # the rank of one rotor's G: Cramer's rule
            a11, a12 = 1 + so * T[..., 0, 0], so * T[..., 0, 1]
            a21, a22 = so * T[..., 1, 0], 1 + so * T[..., 1, 1]
            det = a11 * a22 - a12 * a21
            z1 = (a22 * rhs[..., 0] - a12 * rhs[..., 1]) / det
            z2 = (a11 * rhs[..., 1] - a21 * rhs[..., 0]) / det
            return ya[..., :p] - YU[..., 0] * z1[..., None] - YU[..., 1] * z2[..., None]
        z = np.linalg.solve(np.eye(r) + so[..., None, None] * T, rhs[..., None])[..., 0]
        return ya[..., :p] - (YU @ z[..., None])[..., 0]

    def form(s, omega, wrench):
        out = np.empty((len(s), p), dtype=complex)
        block = max(1, _BLOCK_ENTRIES // max(m * (p + r) * (r + 1), 1))
        for start in range(0, len(s), block):
            rows = slice(start, start + block)
            d = 1.0 / (s[rows, None] - poles[None])                          # (b, 2n)
            w = wrench[rows]
            ya = (d * (w @ VinvB[:, :6].T)) @ CV.T + w @ D1[:, :6].T         # (b, p + r)
            out[rows] = woodbury(ya, d @ RU + DU, s[rows] * omega[rows])
        return out

    def lines(s, omega, unit):
        """``form`` on a (speed, line) grid: ``s``, ``omega`` (n_s, n_l), one wrench per
        line (n_l, 6); each line's residues are formed once (one batched product per
        block of speeds) -> (n_s, n_l, p)."""
        n_s, n_l = s.shape
        residues = np.concatenate(
            [(unit @ VinvB[:, :6].T)[:, :, None] * CV.T[None],
             np.broadcast_to(RU[None], (n_l, m, RU.shape[1]))], axis=2)      # (n_l, m, k)
        direct = np.concatenate([unit @ D1[:, :6].T,
                                 np.broadcast_to(DU, (n_l, DU.shape[1]))], axis=1)
        out = np.empty((n_l, n_s, p), dtype=complex)
        block = max(1, _BLOCK_ENTRIES // max(n_l * m * (p + r) * (r + 1), 1))
        for start in range(0, n_s, block):
            rows = slice(start, start + block)
            d = 1.0 / (s[rows].T[:, :, None] - poles)                        # (n_l, b, m)
            X = d @ residues + direct[:, None, :]
            out[:, rows] = woodbury(X[..., :p + r], X[..., p + r:],
                                    (s[rows] * omega[rows]).T)
        return out.transpose(1, 0, 2)
    form.lines = lines
    cache[key] = form
    return form


#: The isolator's ports the coupling to a structure reads (interface at G).
_PORT_INPUTS, _PORT_OUTPUTS = ("payload_wrench", "base_motion"), ("payload_motion",
                                                                   "base_wrench")


def isolator_ports(model, rotor: str, s, omega, per_joint: bool = False) -> np.ndarray:
    """The isolator's ports with ``rotor`` at each point's speed, one batched solve.

    Payload wrench and base motion to payload motion and base wrench, as
    ``model.at_speed({rotor: rpm}).transfer_matrix(f, method="solve", inputs=...,
    outputs=...)`` at each point: the dynamic stiffness of the model's working
    coordinates with the point's gyroscopic term (base-motion columns in absolute
    coordinates where the rotor spins: its gyroscopic torque loads under rigid motion).

    Parameters
    ----------
    model : LinearModel
        With rotors.
    rotor : str
    s : ndarray, shape (n_p,)
        Laplace variables ``2 pi i f``.
    omega : ndarray, shape (n_p,)
        The rotor's speed (rad/s) at each point.
    per_joint : bool
        The ports per base joint instead (:func:`hexlin.engines.ports.joint_ports`,
        with each point's damping matrix).

    Returns
    -------
    ndarray, shape (n_p, 12, 12), complex
        Per joint: (n_p, 6 + 6 n_links, 6 + 6 n_links).
    """
    names = [r.name for r in model.manipulator.rotors]
    k = names.index(rotor)
    if per_joint:
        from ..engines.ports import joint_ports

        change = np.asarray(omega, float) - model.manipulator.rotors[k].speed_rad_s
        C = model.C[None] + change[:, None, None] * model.gyroscopic[k][None]
        return joint_ports(model, np.abs(s) / (2 * math.pi), damping=C)
    w = model._working
    d = np.ones(model.n) if w is model else model._d
    G = d[:, None] * model.gyroscopic[k] * d[None, :]
    inputs, outputs = model._resolve(list(_PORT_INPUTS), list(_PORT_OUTPUTS))
    omega = np.asarray(omega, float)
    change = omega - model.manipulator.rotors[k].speed_rad_s
    out = np.empty((len(s), len(outputs), len(inputs)), dtype=complex)
    block = max(1, _BLOCK_ENTRIES // (4 * model.n * model.n))
    for start in range(0, len(s), block):
        rows = slice(start, start + block)
        C = w.C[None] + change[rows, None, None] * G[None]
        # the base-motion columns relative to the rigid motion need dampers that see none
        # of it; a spinning rotor's gyroscopic torque does (as at_speed's model: absolute)
        relative = bool(w._rigid[1]) and not np.any(omega[rows])
        out[rows] = w._evaluate_form(s[rows], inputs, outputs, relative, None, damping=C)
    return out


def _coupled_response(system, rotor: str, s, omega, wrench) -> np.ndarray:
    """The default plant's outputs of a coupled system (:func:`hexlin.budget.core.on_structure`:
    base wrench and structure accelerations) for CM wrenches (n_p, 6) at points ``s`` with
    the rotor at ``omega`` (rad/s): the coupling on the isolator's ports at speed
    (:meth:`~hexlin.engines.coupled.CoupledSystem.response_with_ports` of
    :func:`isolator_ports`). On an frf structure, points outside its grid give 0 (as the
    plant's ``transfer_matrix``), and so do points at 0 Hz."""
    out = np.zeros((len(s), len(system.outputs)), dtype=complex)
    live = np.abs(s) > 0  # a line at 0 Hz (at rest) transmits nothing
    if system.structure.kind == "frf":
        grid = system.structure.frequency_hz
        f = np.abs(s) / (2 * math.pi)
        live &= (f >= grid[0] * (1 - 1e-12)) & (f <= grid[-1] * (1 + 1e-12))
    index = np.flatnonzero(live)
    block = max(1, _BLOCK_ENTRIES // (4 * 144))
    for start in range(0, len(index), block):
        at = index[start:start + block]
        iso = isolator_ports(system.model, rotor, s[at], omega[at], system.per_joint)
        H = system.response_with_ports(s[at], iso)
        out[at] = np.einsum("pij,pj->pi", H, wrench[at])
    return out


def output_names(model) -> tuple:
    """The budget's names of a plant's outputs: ``Fx ... Mz`` (the base wrench), then on a
    structure its acceleration signals (``structure_<name>_acceleration``).

    Parameters
    ----------
    model : LinearModel or CoupledSystem

    Returns
    -------
    tuple of str
    """
    if not _on_structure(model):
        return tuple(OUTPUTS)
    return tuple(OUTPUTS) + tuple(model.outputs[len(OUTPUTS):])


def _on_structure(model) -> bool:
    from ..engines.model import LinearModel

    return not isinstance(model, LinearModel)


def _base_wrench(model, C, s, forces) -> np.ndarray:
    """``(Wq + s Wv + s^2 Wa) (s^2 M + s C + K)^-1 F`` for damping matrices ``C`` (n_s, n,
    n), Laplace variables ``s`` (n_s, n_l) and forces ``F`` (n_s or 1, n_l, n)."""
    n_s, n_l = s.shape
    n = model.n
    out = np.empty((n_s, n_l, len(OUTPUTS)), dtype=complex)
    block = max(1, _BLOCK_ENTRIES // max(n_l * n * n, 1))
    for start in range(0, n_s, block):
        rows = slice(start, start + block)
        ss = s[rows][..., None, None]                                       # (b, n_l, 1, 1)
        Z = ss ** 2 * model.M + ss * C[rows, None] + model.K
        F = forces[rows] if len(forces) > 1 else forces
        X = np.linalg.solve(Z, np.broadcast_to(F[..., None], (*Z.shape[:2], n, 1)))
        out[rows] = ((model.Wq + ss * model.Wv + ss ** 2 * model.Wa) @ X)[..., 0]
    return out


def _unit(source):
    return np.array([line.wrench for line in source.lines])


def waterfall_at_speed(model, source, speeds_rpm):
    """:func:`hexlin.budget.spectra.waterfall` with the plant at each speed.

    Parameters
    ----------
    model : LinearModel or CoupledSystem
    source : WheelSource
        With ``rotor`` set.
    speeds_rpm : array_like

    Returns
    -------
    frequency_hz : ndarray, shape (n_speeds, n_lines)
    amplitude : ndarray, shape (n_speeds, n_lines, n_out)
    hard : ndarray, shape (n_speeds, n_lines, 6)
        The same source hard-mounted.
    """
    speeds = np.asarray(speeds_rpm, dtype=float)
    f = source.line_frequencies_hz(speeds)
    omega2 = (speeds * (2.0 * math.pi / 60.0)) ** 2
    unit = _unit(source)
    inputs = None if _on_structure(model) else input_map(model, source)
    amp = drop_roundoff(np.abs(response_at_speed(model, source.rotor, speeds, f, unit,
                                                 omega2, inputs)),
                        groups=getattr(model, "output_groups", None))
    hard_unit = np.abs(unit @ hard_mount_matrix(model.manipulator).T)
    hard = drop_roundoff(omega2[:, None, None] * hard_unit[None])
    return f, amp, hard


def resonance_speeds(model, source) -> np.ndarray:
    """The sweep plus the speeds where a line crosses a natural frequency at that speed.

    Parameters
    ----------
    model : LinearModel
    source : WheelSource
        With ``rotor`` set.

    Returns
    -------
    ndarray
        Sorted unique speeds (rpm) within the sweep's range.
    """
    from ..campbell import crossings
    from ..engines.spinning import spinning_modes

    sweep = np.unique(np.asarray(source.speeds_rpm, dtype=float))
    if len(sweep) < 2:
        return sweep
    frequencies = spinning_modes(model, sweep, rotor=source.rotor)
    harmonics = sorted({float(line.ratio) for line in source.lines})
    found = crossings(model, sweep, frequencies, harmonics, rotor=source.rotor)
    return np.unique(np.concatenate([sweep, [c["speed_rpm"] for c in found]]))


def worst_lines(model, source, speeds_rpm, amplitude, weight=None, outputs=None) -> list:
    """The worst level of each line and output over the sweep, between the samples.

    Around every local maximum of each line's sampled (weighted) amplitude the speed is
    refined by golden-section search between the neighbouring samples (every (line,
    output, maximum) at once, one batched solve per step); the largest refined value of
    each line and output is kept, never below the sampled one.

    Parameters
    ----------
    model : LinearModel or CoupledSystem
    source : WheelSource
        With ``rotor`` set.
    speeds_rpm : ndarray, shape (n_s,)
        The sweep evaluated (ascending).
    amplitude : ndarray, shape (n_s, n_l, n_out)
        Its amplitudes (:func:`waterfall_at_speed`).
    weight : callable, optional
        ``weight(frequency_hz) -> factor`` (array in, array out): the search maximises
        ``weight(f) * amplitude`` (``1 / mask``: the worst margin to a line mask; 0
        outside the band); default 1.
    outputs : sequence of int, optional
        The outputs (columns of ``amplitude``) to refine; default all.

    Returns
    -------
    list of dict
        ``{"harmonic", "component", "output", "speed_rpm", "frequency_hz", "amplitude",
        "sampled_amplitude"}`` for every line and output that transmits anything
        (with ``weight``: with a positive weighted amplitude); ``amplitude`` is the level
        at the refined speed, ``sampled_amplitude`` the one at the worst sample.
    """
    speeds = np.asarray(speeds_rpm, dtype=float)
    unit = _unit(source)
    ratios = np.array([line.ratio for line in source.lines])
    columns = range(amplitude.shape[2]) if outputs is None else outputs
    f_lines = ratios[None, :] * speeds[:, None] / 60.0                      # (n_s, n_l)
    factor = (np.ones_like(f_lines) if weight is None
              else np.asarray(weight(f_lines.ravel()), dtype=float).reshape(f_lines.shape))
    pairs, starts = [], []  # (line, output) and, per bracket, (pair, sample)
    for j in range(amplitude.shape[1]):
        for k in columns:
            r = factor[:, j] * amplitude[:, j, k]
            if not r.max() > 0:
                continue
            up = np.r_[True, r[1:] > r[:-1]]
            down = np.r_[r[:-1] >= r[1:], True]
            peaks = np.nonzero(up & down & (r > 0))[0]
            starts += [(len(pairs), i) for i in peaks]
            pairs.append((j, k))
    if not pairs:
        return []
    owner = np.array([b[0] for b in starts])
    sample = np.array([b[1] for b in starts])
    lines = np.array([pairs[p][0] for p in owner])
    out = np.array([pairs[p][1] for p in owner])
    lo = speeds[np.maximum(sample - 1, 0)]
    hi = speeds[np.minimum(sample + 1, len(speeds) - 1)]
    index = np.arange(len(starts))

    structure = _on_structure(model)
    if not structure:
        inputs = input_map(model, source)
        forces = (unit[lines] @ inputs.T)[:, None, :]                      # (P, 1, n)
        form = _speed_form(model, source.rotor, inputs)

    def level(x):
        """Amplitude of every bracket's line and output with the rotor at speeds ``x``."""
        omega = x * (2.0 * math.pi / 60.0)
        s = 2j * math.pi * ratios[lines] * x / 60.0
        if structure:
            y = _coupled_response(model, source.rotor, s, omega, unit[lines])
        elif form is not None:
            y = form(s, omega, unit[lines])
        else:
            from ..engines.rotors import gyroscopic_matrix

            C = model.static_damping[None] + gyroscopic_matrix(model, x, source.rotor)
            y = _base_wrench(model, C, s[:, None], forces)[:, 0]
        return np.abs(y[index, out]) * omega ** 2

    def weighted(x):
        value = level(x)
        return value if weight is None else value * np.asarray(
            weight(ratios[lines] * x / 60.0), dtype=float)
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo.copy(), hi.copy()
    c, d = b - golden * (b - a), a + golden * (b - a)
    fc, fd = weighted(c), weighted(d)
    for _ in range(_REFINE_STEPS):
        left = fc > fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c2, d2 = b - golden * (b - a), a + golden * (b - a)
        new = np.where(left, c2, d2)
        fnew = weighted(new)
        c, d = np.where(left, c2, d), np.where(left, c, d2)
        fc, fd = np.where(left, fnew, fd), np.where(left, fc, fnew)
    x = (a + b) / 2
    fx = weighted(x)
    at_x = level(x)
    found = []
    names = output_names(model)
    for p, (j, k) in enumerate(pairs):
        mine = np.nonzero(owner == p)[0]
        r = factor[:, j] * amplitude[:, j, k]
        best = int(np.argmax(r))
        q = mine[int(np.argmax(fx[mine]))]
        refined = fx[q] > r[best]
        speed = float(x[q]) if refined else float(speeds[best])
        found.append({"harmonic": float(source.lines[j].harmonic),
                      "component": source.lines[j].component, "output": names[k],
                      "speed_rpm": speed, "frequency_hz": float(ratios[j] * speed / 60.0),
                      "amplitude": float(at_x[q] if refined else amplitude[best, j, k]),
                      "sampled_amplitude": float(amplitude[best, j, k])})
    return found


__all__ = ["check_rotor", "input_map", "output_names", "resonance_speeds", "response_at_speed",
           "waterfall_at_speed", "worst_lines"]
