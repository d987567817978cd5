"""The names, orders and units every layer shares.

Frames and signs (see ``docs/conventions.rst``): the space frame has its origin at the
payload CM at rest and z pointing away from the base; payload inputs are in the payload
body frame; base outputs are in the space frame with moments about the reference point G.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

from .errors import ModelError, shown

if TYPE_CHECKING:
    import numpy as np

# NumPy is imported in the functions that use it: the names below are read by the command
# lines' argument parsers, which answer --help without loading it.

#: Names of the six payload motions (small displacements in the space frame).
MOTIONS = ("x", "y", "z", "rx", "ry", "rz")
#: Row labels of H: base force and base moment about G, space frame.
OUTPUTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
#: Column labels of H: payload force and torque, body frame.
INPUTS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
#: The ideal boundary conditions of a link: top joint - base joint.
#: ``pin-slider``: universal joint at the payload, planar joint at the base (the strut
#: keeps its direction and slides in the plane normal to it, Sec. 3-4 of the paper).
#: ``pin-pin``: universal joint at the payload, spherical joint at the base (the strut
#: turns about its base joint: the all-rotational hexapod).
BOUNDARY_CONDITIONS = ("pin-slider", "pin-pin")
#: The diagonal of H (1-based row, column pairs), the default selection.
DIAGONAL = tuple((i, i) for i in range(1, 7))
#: The value of ``20 log10 |x|`` reported for an exact zero (JSON has no -inf).
ZERO_DB = -400.0


def magnitude_db(H, *, zero: float = ZERO_DB, bounded: bool = False) -> np.ndarray:
    """``20 log10 |H|``: hexlin's one dB function (transfer values, amplitudes, ratios).

    What a value without a finite logarithm gives is the caller's choice, stated here:
    an exact zero gives ``zero``, NaN stays NaN and infinity gives infinity, unless
    ``bounded``. Round-off values can lie below -400 dB; only an exact zero is reported
    as ``zero``.

    Parameters
    ----------
    H : array_like
        Complex (or real) values; their modulus is taken.
    zero : float
        The level of an exact zero: :data:`ZERO_DB` (default; JSON has no -inf) or
        ``np.nan`` (a figure leaves the point out).
    bounded : bool
        Keep every level inside ``[ZERO_DB, -ZERO_DB]`` (the budget's ratios and margins
        in ``budget.json``): infinity gives ``-ZERO_DB`` (+400 dB), NaN gives ``ZERO_DB``
        and levels beyond the bounds are clipped to them.

    Returns
    -------
    ndarray

    Examples
    --------
    >>> from hexlin.conventions import magnitude_db
    >>> magnitude_db([10.0, 0.0]).tolist()
    [20.0, -400.0]
    >>> magnitude_db([0.0, float("inf")], bounded=True).tolist()
    [-400.0, 400.0]
    """
    import numpy as np

    mag = np.abs(np.asarray(H))
    out = np.zeros(mag.shape)
    np.log10(mag, out=out, where=mag > 0)
    db = np.where(mag > 0, 20 * out, np.where(np.isnan(mag), np.nan, zero))
    if bounded:
        db = np.clip(np.where(np.isnan(db), ZERO_DB, db), ZERO_DB, -ZERO_DB)
    return db


def parse_entry(entry) -> tuple:
    """One H entry in any of hexlin's notations -> 1-based ``(row, column)``.

    Parameters
    ----------
    entry : str or tuple
        ``"H15"``, ``"15"`` or ``(1, 5)``: row = base output (Fx Fy Fz Mx My Mz),
        column = payload input (Fx Fy Fz Tx Ty Tz), both 1-6.

    Returns
    -------
    tuple of int
    """
    import numpy as np

    text = entry.strip().upper() if isinstance(entry, str) else None
    if text is not None and text.startswith("H"):
        text = text[1:]
    if text is not None and len(text) == 2 and all("1" <= c <= "6" for c in text):
        return int(text[0]), int(text[1])
    if (isinstance(entry, tuple) and len(entry) == 2
            and all(isinstance(x, (int, np.integer)) and not isinstance(x, bool)
                    and 1 <= x <= 6 for x in entry)):
        return int(entry[0]), int(entry[1])
    shown = repr(entry) if len(repr(entry)) <= 40 else repr(entry)[:37] + "..."
    raise ModelError(f"entries: {shown} is not an H entry like H15, 15 or (1, 5) "
                     "(row and column 1-6)")


def entry_name(i: int, j: int) -> str:
    """``"H15"`` for the 1-based row ``i`` and column ``j``.

    Parameters
    ----------
    i, j : int
        1-based row (output) and column (input).

    Returns
    -------
    str
    """
    return f"H{i}{j}"


def entry_signals(entry) -> tuple:
    """The signal names ``(output, input)`` of an H entry in the paper's notation.

    The one translation of the command line's ``--entries`` (and of ``bode.json``'s
    ``entry``) into the Python API, which names entries by their signals
    (``FrequencyResponse[output, input]``, ``FrequencyResponse.response``).

    Parameters
    ----------
    entry : str or tuple
        ``"H15"``, ``"15"`` or ``(1, 5)`` (see :func:`parse_entry`).

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> entry_signals("H15")
    ('base_Fx', 'payload_Ty')
    """
    i, j = parse_entry(entry)
    return OUTPUT_GROUPS["base_wrench"][0][i - 1], INPUT_GROUPS["payload_wrench"][0][j - 1]


#: Highest frequency accepted anywhere (Hz): s = 2 j pi f and s^2 stay finite in
#: double precision far beyond it.
MAX_FREQUENCY_HZ = 1e150
#: Largest frequency grid (points): 72 complex values a point for the 6x6 H.
MAX_POINTS = 1_000_000


def check_frequencies(frequency_hz, field: str = "frequency_hz") -> np.ndarray:
    """Frequencies (Hz) as a 1-D float array, or a ModelError naming ``field``.

    Parameters
    ----------
    frequency_hz : array_like
        Real frequencies, ``0 < f <= MAX_FREQUENCY_HZ``.
    field : str
        Name in the message.

    Returns
    -------
    ndarray
    """
    import numpy as np

    if np.iscomplexobj(frequency_hz):
        raise ModelError(f"{field}: must be real frequencies in Hz, got complex values")
    try:
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"{field}: must be frequencies in Hz (numbers)") from None
    # the extremes decide (a NaN is both, an infinity beyond the limit): two reductions
    if f.ndim != 1 or f.size == 0 or not (f.min() > 0 and f.max() <= MAX_FREQUENCY_HZ):
        raise ModelError(f"{field}: must be finite frequencies > 0 and <= "
                         f"{MAX_FREQUENCY_HZ:g} Hz")
    return f


def frequency_grid(fmin: float, fmax: float, points: int,
                   fields=("--fmin", "--fmax", "--points")) -> np.ndarray:
    """Log-spaced grid from ``fmin`` to ``fmax`` (Hz), both included.

    Parameters
    ----------
    fmin, fmax : float
        Lowest and highest frequency (Hz), ``0 < fmin < fmax <= MAX_FREQUENCY_HZ``.
    points : int
        Number of points, 2 to :data:`MAX_POINTS`.
    fields : tuple of str
        Names of the three values in messages.

    Returns
    -------
    ndarray
    """
    import numpy as np

    lo, hi, count = fields
    if not (isinstance(fmin, (int, float)) and math.isfinite(fmin) and fmin > 0):
        raise ModelError(f"{lo}: must be a finite frequency > 0 Hz, got {shown(fmin)}")
    if not (isinstance(fmax, (int, float)) and math.isfinite(fmax) and fmax > fmin):
        raise ModelError(f"{hi}: must be a finite frequency > {shown(fmin)} Hz, got {shown(fmax)}")
    if fmax > MAX_FREQUENCY_HZ:
        raise ModelError(f"{hi}: must be at most {MAX_FREQUENCY_HZ:g} Hz, got {shown(fmax)}")
    if (isinstance(points, bool) or not isinstance(points, (int, np.integer))
            or not 2 <= points <= MAX_POINTS):
        raise ModelError(f"{count}: must be an integer from 2 to {MAX_POINTS}, got {shown(points)}")
    grid = np.logspace(math.log10(fmin), math.log10(fmax), int(points))
    grid[0], grid[-1] = fmin, fmax
    return grid


#: Offsets of the points :func:`resonance_grid` puts about each mode, in units of its
#: half-power half-width ``zeta f_n``: a quarter-width step across the peak (a peak
#: between two of them is at most 0.07 dB above the better one, ``10 log10(1 +
#: 0.125^2)``), wider ones down its flanks.
RESONANCE_OFFSETS = (-3.0, -2.0, -1.5, -1.0, -0.75, -0.5, -0.25, 0.0,
                     0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)


def resonance_grid(fmin: float, fmax: float, points: int, frequencies_hz=(),
                   damping_ratios=(), fields=("--fmin", "--fmax", "--points")) -> np.ndarray:
    """The log grid of :func:`frequency_grid` with points added about every mode in it.

    A log grid of 400 points over 10-1000 Hz steps 1.2 % (2.7 Hz near 400 Hz), wider
    than the half-power width ``2 zeta f_n`` of a mode damped 0.2 % (1.6 Hz): its peak
    falls between two points and is understated by up to 12 dB. For each mode with
    ``fmin <= f_n <= fmax`` this adds ``f_n (1 + k zeta)`` for ``k`` in
    :data:`RESONANCE_OFFSETS` (those inside the band), so a single mode's peak is
    sampled within 0.1 dB; :func:`refine_peaks` then locates it exactly.

    Parameters
    ----------
    fmin, fmax : float
        Lowest and highest frequency (Hz), both included.
    points : int
        Points of the log grid (2 to :data:`MAX_POINTS`); the result has more.
    frequencies_hz : array_like
        Natural frequencies (Hz); those outside ``[fmin, fmax]``, zero or not finite are
        left out.
    damping_ratios : array_like
        Damping ratio of each, same length; a mode damped 0 (or less than 1e-9) gets
        points at ``f_n (1 + k 1e-9)`` (its peak is infinite: nothing resolves it),
        one damped 1 or more none but ``f_n``.
    fields : tuple of str
        Names of ``fmin``, ``fmax``, ``points`` in messages.

    Returns
    -------
    ndarray
        Sorted, unique frequencies (Hz): every point of ``frequency_grid(fmin, fmax,
        points)`` and the points about the modes.

    Examples
    --------
    >>> import numpy as np
    >>> f = resonance_grid(10.0, 1000.0, 400, [400.0], [0.002])
    >>> len(f) - 400, bool(np.any(f == 400.0))
    (15, True)
    """
    import numpy as np

    grid = frequency_grid(fmin, fmax, points, fields)
    try:
        fn = np.atleast_1d(np.asarray(frequencies_hz, dtype=float)).ravel()
        zeta = np.atleast_1d(np.asarray(damping_ratios, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise ModelError("frequencies_hz, damping_ratios: must be numbers "
                         "(natural frequencies in Hz and damping ratios)") from None
    if fn.shape != zeta.shape:
        raise ModelError(f"damping_ratios: must have one value a natural frequency "
                         f"({fn.size}), got {zeta.size}")
    keep = np.isfinite(fn) & np.isfinite(zeta) & (fn >= fmin) & (fn <= fmax)
    fn, zeta = fn[keep], np.clip(zeta[keep], 1e-9, None)
    offsets = np.asarray(RESONANCE_OFFSETS)
    extra = fn[:, None] * (1 + np.where(zeta[:, None] < 1, zeta[:, None], 0.0) * offsets)
    extra = extra[(extra >= fmin) & (extra <= fmax)]
    return np.unique(np.concatenate([grid, extra]))


def refine_peaks(magnitude, frequency_hz, values, rtol: float = 1e-8):
    """The maximum of each column of ``values``, located between the grid points.

    Golden-section search on ``log f`` over the two grid intervals either side of each
    column's largest grid value (one bounded 1-D search a column, all columns advanced
    together: one call of ``magnitude`` an iteration). On a grid that samples each peak
    (:func:`resonance_grid`) the interval holds the peak and the search finds it to
    ``rtol`` in frequency.

    Parameters
    ----------
    magnitude : callable
        ``magnitude(f)`` for a 1-D array of ``n`` frequencies (Hz) returns the ``(n,
        n_columns)`` non-negative values of all columns there (e.g. ``|H|`` of every
        entry); only column ``j`` at ``f[j]`` is used.
    frequency_hz : array_like, shape (n_f,)
        The grid (Hz, increasing).
    values : array_like, shape (n_f, n_columns)
        ``magnitude`` on the grid.
    rtol : float
        Relative width in frequency at which the search stops.

    Returns
    -------
    frequency_hz : ndarray, shape (n_columns,)
        Where each column peaks (Hz).
    peak : ndarray, shape (n_columns,)
        Its value there: never below the largest grid value (a column that is zero,
        or not finite, on the whole grid keeps its grid maximum).

    Examples
    --------
    >>> import numpy as np
    >>> f = frequency_grid(10.0, 1000.0, 50)
    >>> mag = lambda x: np.abs(1 / (1 - (x / 400.0) ** 2 + 0.002j * x / 400.0))[:, None]
    >>> where, peak = refine_peaks(mag, f, mag(f))
    >>> bool(abs(where[0] / 400 - 1) < 1e-5), bool(abs(peak[0] * 0.002 - 1) < 1e-5)
    (True, True)
    """
    import numpy as np

    f = np.asarray(frequency_hz, dtype=float)
    v = np.asarray(values, dtype=float).reshape(len(f), -1)
    n = v.shape[1]
    finite = np.where(np.isfinite(v), v, -np.inf)
    k = np.argmax(finite, axis=0)
    best_f, best = f[k].copy(), finite[k, np.arange(n)].copy()
    active = np.flatnonzero(np.isfinite(best) & (best > 0) & (len(f) > 1))
    if active.size == 0:
        return best_f, np.where(np.isfinite(best), best, v[k, np.arange(n)])
    x = np.log(f)
    a = x[np.maximum(k[active] - 1, 0)]
    b = x[np.minimum(k[active] + 1, len(f) - 1)]
    g = (math.sqrt(5) - 1) / 2

    def at(points):
        out = np.asarray(magnitude(np.exp(points)), dtype=float).reshape(len(points), -1)
        return np.nan_to_num(out[np.arange(len(points)), active], nan=-np.inf)

    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = at(c), at(d)
    for _ in range(200):
        if np.all(b - a <= rtol):
            break
        left = fc >= fd  # the maximum is in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = np.where(left, b - g * (b - a), d)
        d_new = np.where(left, c, a + g * (b - a))
        probe = np.where(left, c_new, d_new)
        fp = at(probe)
        fd, fc = np.where(left, fc, fp), np.where(left, fp, fd)
        c, d = c_new, d_new
    x_best = np.where(fc >= fd, c, d)
    v_best = np.maximum(fc, fd)
    better = v_best > best[active]
    best_f[active] = np.where(better, np.exp(x_best), best_f[active])
    best[active] = np.where(better, v_best, best[active])
    return best_f, np.where(np.isfinite(best), best, v[k, np.arange(n)])


# --- signals: the named inputs and outputs of a linear model (issue 11) --------------

#: Input groups: name -> (components, per link?, frame, unit, sign convention).
#: ``base_motion`` is a displacement in the frequency domain; a state space takes the
#: base's acceleration instead (``base_acceleration``) and carries the base's
#: displacement and velocity as states, so that every plant is proper.
INPUT_GROUPS = {
    "payload_wrench": (tuple(f"payload_{c}" for c in INPUTS), False, "payload body frame",
                       "N, N m", "force and torque applied to the payload"),
    "base_motion": (tuple(f"base_{c}" for c in MOTIONS), False, "space frame, about G",
                    "m, rad", "translation of the base point at G and small rotation "
                    "of the base about G"),
    "base_acceleration": (tuple(f"base_a{c}" for c in MOTIONS), False,
                          "space frame, about G", "m/s^2, rad/s^2",
                          "second derivative of base_motion"),
    "strut_force": (("force",), True, "strut axis", "N",
                    "actuator between the two strut pieces, in parallel with spring and "
                    "damper; > 0 pushes the pin away from the base"),
}
#: Output groups, in the same format.
OUTPUT_GROUPS = {
    "base_wrench": (tuple(f"base_{c}" for c in OUTPUTS), False, "space frame, about G",
                    "N, N m", "force and moment (about G) of the struts on the base"),
    "payload_motion": (tuple(f"payload_{c}" for c in MOTIONS), False, "space frame",
                       "m, rad", "translation of the payload CM and small rotation"),
    "payload_acceleration": (tuple(f"payload_a{c}" for c in MOTIONS), False, "space frame",
                             "m/s^2, rad/s^2", "second derivative of payload_motion"),
    "strut_elongation": (("elongation",), True, "strut axis", "m",
                         "increase of the distance between the strut's two joints"),
    "strut_elongation_rate": (("elongation_rate",), True, "strut axis", "m/s",
                              "rate of strut_elongation"),
    "strut_force_sensor": (("force_sensor",), True, "strut axis", "N",
                           "axial force a load cell between the bottom piece and the base "
                           "joint reads; > 0 in compression (same sense as strut_force)"),
    "piece_velocity": (("piece_velocity",), True, "strut axis", "m/s",
                       "inertial velocity of the top piece along the strut, > 0 away "
                       "from the base (a geophone)"),
    "link_base_force": (("Fx", "Fy", "Fz"), True, "space frame", "N",
                        "force of the link on the base at its base joint"),
    "link_joint_couple": (("Cx", "Cy", "Cz"), True, "space frame", "N m",
                          "reaction couple of the base joint on the base"),
}
#: Default plant: today's H.
DEFAULT_INPUTS = ("payload_wrench",)
DEFAULT_OUTPUTS = ("base_wrench",)


def group_signals(group: str, n_links: int, kind: str = "output") -> tuple:
    """The signal names of one group.

    Parameters
    ----------
    group : str
        A key of :data:`INPUT_GROUPS` or :data:`OUTPUT_GROUPS`.
    n_links : int
        Number of links (per-link groups have one set of names per link).
    kind : {"input", "output"}

    Returns
    -------
    tuple of str
        e.g. ``strut2_elongation`` (per strut, 1-based), ``link3_Fx``.
    """
    components, per_link, *_ = (INPUT_GROUPS if kind == "input" else OUTPUT_GROUPS)[group]
    if not per_link:
        return components
    prefix = "link" if group.startswith("link_") else "strut"
    return tuple(f"{prefix}{i + 1}_{c}" for i in range(n_links) for c in components)


def resolve_signals(spec, n_links: int, kind: str) -> list:
    """Signal groups and single names -> ``[(group, index in group, name), ...]``.

    Parameters
    ----------
    spec : str or sequence of str
        Group names and/or signal names; a string may list several, separated by commas.
    n_links : int
        Number of links of the model.
    kind : {"input", "output"}

    Returns
    -------
    list of tuple

    Raises
    ------
    ModelError
        One line naming the unknown entry and listing the valid groups and names.
    """
    if isinstance(spec, str):
        spec = [spec]
    try:
        return list(_resolve_cached(tuple(spec), n_links, kind))
    except TypeError:  # unhashable entries: reported below
        return _resolve(spec, n_links, kind)


@functools.lru_cache(maxsize=256)
def _resolve_cached(spec: tuple, n_links: int, kind: str) -> tuple:
    return tuple(_resolve(spec, n_links, kind))


def _resolve(spec, n_links: int, kind: str) -> list:
    groups = INPUT_GROUPS if kind == "input" else OUTPUT_GROUPS
    items = []
    for entry in spec:
        if not isinstance(entry, str):
            raise ModelError(f"{kind}s: {entry!r} is not a signal or group name")
        items += [part.strip() for part in entry.split(",") if part.strip()]
    if not items:
        raise ModelError(f"{kind}s: no signal given; valid groups: {', '.join(groups)}")
    index = {name: (g, k) for g in groups
             for k, name in enumerate(group_signals(g, n_links, kind))}
    out = []
    for item in items:
        if item in groups:
            out += [(item, k, name) for k, name in enumerate(group_signals(item, n_links, kind))]
        elif item in index:
            out.append((*index[item], item))
        else:
            examples = ", ".join(group_signals(g, n_links, kind)[0] for g in groups)
            shown = item if len(item) <= 40 else item[:37] + "..."
            raise ModelError(f"{kind}s: unknown signal or group {shown!r}; valid groups: "
                             f"{', '.join(groups)}; or one signal of a group, e.g. {examples} "
                             f"(struts/links 1-{n_links})")
    names = [name for _, _, name in out]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ModelError(f"{kind}s: {twice!r} is selected twice")
    return out


# --- units of single signals (axis labels of figures, issue 26) ----------------------

_ROTATIONS = ("rx", "ry", "rz")
_MOMENTS = ("Tx", "Ty", "Tz", "Mx", "My", "Mz")


def signal_unit(name: str) -> str:
    """SI unit of one signal of :data:`INPUT_GROUPS`, :data:`OUTPUT_GROUPS` or a
    structure's signals (``structure_<dof>``, ``structure_<dof>_acceleration``,
    ``structure_<dof>_force``; a DOF name ending in ``rx``/``ry``/``rz`` is a rotation).

    Parameters
    ----------
    name : str
        A signal name such as ``payload_Fx``, ``base_Mz``, ``strut2_elongation`` or
        ``structure_instrument_x_acceleration``.

    Returns
    -------
    str
        ``"N"``, ``"N m"``, ``"m"``, ``"rad"``, ``"m/s"``, ``"m/s^2"``, ``"rad/s^2"``;
        ``""`` for a name hexlin does not know.

    Examples
    --------
    >>> signal_unit("base_Mx"), signal_unit("structure_instrument_x_acceleration")
    ('N m', 'm/s^2')
    """
    name = str(name)
    head, _, tail = name.partition("_")
    if head.startswith(("strut", "link")) and head[-1:].isdigit():
        return {"force": "N", "force_sensor": "N", "elongation": "m",
                "elongation_rate": "m/s", "piece_velocity": "m/s",
                "Fx": "N", "Fy": "N", "Fz": "N",
                "Cx": "N m", "Cy": "N m", "Cz": "N m"}.get(tail, "")
    if head not in ("payload", "base", "structure") or not tail:
        return ""
    if tail in INPUTS or tail in OUTPUTS:
        return "N m" if tail in _MOMENTS else "N"
    if tail in MOTIONS:
        return "rad" if tail in _ROTATIONS else "m"
    if tail.startswith("a") and tail[1:] in MOTIONS:
        return "rad/s^2" if tail[1:] in _ROTATIONS else "m/s^2"
    if head != "structure":
        return ""
    for suffix, (linear, angular) in (("_acceleration", ("m/s^2", "rad/s^2")),
                                      ("_force", ("N", "N m")), ("", ("m", "rad"))):
        if tail.endswith(suffix):
            dof = tail[:len(tail) - len(suffix)] if suffix else tail
            return angular if dof.endswith(_ROTATIONS) else linear
    return ""


def transfer_unit(out: str, inp: str) -> str:
    """Unit of an output per unit input, e.g. ``"(m/s^2)/N"``, ``"N/N"``, ``"(N m)/N"``.

    Parameters
    ----------
    out, inp : str
        Output and input signal names (:func:`signal_unit`).

    Returns
    -------
    str
        ``""`` when either unit is unknown.
    """
    top, bottom = signal_unit(out), signal_unit(inp)
    if not (top and bottom):
        return ""
    wrap = lambda u: f"({u})" if (" " in u or "/" in u) else u  # noqa: E731
    return f"{wrap(top)}/{wrap(bottom)}"
