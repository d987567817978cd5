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
:class:`LinearModel`, a :class:`hexlin.engines.system.LinearSystem`; everything here
(first-order form, poles, H(f), modes, state space, high-frequency limit) works on any of
them. The signal and plant assembly is :class:`hexlin.engines.plants.PlantAssembly`, the
evaluation of H (modal form, QZ pencil, dense solve)
:class:`hexlin.engines.evaluation.Evaluation`, both base classes of :class:`LinearModel`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..conventions import (
    INPUT_GROUPS,
    MOTIONS,
    OUTPUT_GROUPS,
    check_frequencies,
    group_signals,
)
from ..description.model import Manipulator
from ..errors import ModelError, shown
from ..results import FrequencyResponse, Modes, is_rotation
from .linalg import (
    _FINITE_BOUND,
    _all_finite,
    canonical_basis,
    check_finite,
    first_order,
    normalise_modes,
)
from .evaluation import Evaluation
from .plants import PlantAssembly, PlantMaps
from .system import LinearSystem

_MATRICES = {"M": "mass matrix", "C": "damping matrix", "K": "stiffness matrix",
             "B": "input map", "Wq": "output map of q", "Wv": "output map of q'",
             "Wa": "output map of q''", "link_Wq": "per-link output map of q",
             "link_Wv": "per-link output map of q'", "link_Wa": "per-link output map of q''"}


@dataclass(frozen=True)
class LinearModel(PlantAssembly, Evaluation, LinearSystem):
    """Linearised equations of a manipulator about rest (a :class:`LinearSystem`).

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

    def first_order(self) -> tuple:
        """``(A, B1, C1, D1)`` of the default plant in the model's own coordinates.

        ``x = [q, q']``, payload wrench (body frame) in, base wrench (space frame, about
        G) out (:func:`hexlin.engines.linalg.first_order` of ``M, C, K, B, Wq, Wv, Wa``);
        ``D1`` is :meth:`high_frequency_limit` to round-off. :meth:`state_space` gives
        any other plant.

        Returns
        -------
        tuple of ndarray
        """
        return self._first_order(self.Wq, self.Wv, self.Wa)

    def poles(self) -> np.ndarray:
        """Eigenvalues (rad/s) of the first-order form, sorted by magnitude.

        The roots of ``det(s^2 M + s C + K) = 0`` (with the rotors' gyroscopic terms in
        ``C`` when they turn), from the working coordinates (equilibrated for the
        constrained engine: the same eigenvalues, better conditioned). A conjugate pair
        comes negative imaginary part first.

        Returns
        -------
        ndarray, shape (2 n,), complex
        """
        w = self._working
        try:  # a singular M (the test of modes()) would give poles from round-off
            np.linalg.cholesky(w.M)
            p = np.linalg.eigvals(w.first_order()[0])
        except np.linalg.LinAlgError:
            raise ModelError("poles: the mass matrix is singular (massless coordinates "
                             "kept with condense=False); use transfer_matrix, or "
                             "condense=True") from None
        return p[np.lexsort((p.imag, np.abs(p)))]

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
        return w.first_order()[3]

    # --- signals -------------------------------------------------------------------

    @property
    def n_links(self) -> int:
        """Number of links."""
        return len(self.manipulator.links)

    def signals(self, kind: str) -> dict:
        """Group -> signal names of the inputs or the outputs this model offers.

        The groups of :data:`hexlin.conventions.INPUT_GROUPS` or
        :data:`~hexlin.conventions.OUTPUT_GROUPS` (per-link groups named per link);
        a model without plant maps offers the payload wrench in and the base wrench,
        per-link base forces and joint couples and strut force sensors out.

        Parameters
        ----------
        kind : {"input", "output"}

        Returns
        -------
        dict
            e.g. ``{"payload_wrench": ("payload_Fx", ...), "strut_force": ...}``.
        """
        if kind not in ("input", "output"):
            raise ModelError(f"kind: must be 'input' or 'output', got {shown(kind)}")
        groups = INPUT_GROUPS if kind == "input" else OUTPUT_GROUPS
        if self.plant_source is None:
            groups = [g for g in groups if g in ("payload_wrench", "base_wrench",
                                                 "link_base_force", "link_joint_couple",
                                                 "strut_force_sensor")]
        return {group: group_signals(group, self.n_links, kind) for group in groups}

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
        >>> bool(abs(T.response("payload_z", "base_z")[0] - 1) < 1e-3)
        True
        """
        f = check_frequencies(frequency_hz)
        if method not in ("auto", "modal", "solve"):
            raise ModelError(f"method: must be auto, modal or solve, got {shown(method)}")
        inputs, outputs, p, input_names, output_names = self._selected(inputs, outputs, links)
        if method == "modal" and self._modal is None:
            raise ModelError("method: the modal form is ill-conditioned for this model; "
                             "use method='solve'")
        Y = self._evaluate(2j * np.pi * f, inputs, outputs, method)
        if not (self._modal_bound(inputs, outputs, method, f) < _FINITE_BOUND
                or _all_finite(Y)):
            raise ModelError("H: non-finite values: the model's values overflow double "
                             "precision at these frequencies; check it for extreme values")
        per_link = (Y[:, p:].reshape(len(f), self.n_links, 6, len(inputs)) if links
                    else None)
        return FrequencyResponse(frequency_hz=f, H=Y[:, :p], links=per_link,
                                 label=self.manipulator.name,
                                 inputs=input_names, outputs=output_names)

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

        At rest (no rotor turning): ``sqrt(w2) / 2 pi`` for the eigenvalues ``w2`` of
        ``K v = w2 M v`` (:meth:`modes`), the damping left out, so that they do not
        depend on it (the pole moduli :meth:`poles` and :meth:`damping_ratios` give the
        damped ones). With a rotor turning, the undamped gyroscopic ones: the moduli of
        the imaginary parts of the eigenvalues of ``M q'' + Omega G q' + K q = 0``
        (:func:`hexlin.engines.spinning.spinning_modes`, the damping left out again);
        :meth:`modes` stays the non-spinning eigenproblem (K, M).

        Returns
        -------
        ndarray, shape (n,)
        """
        if self.spinning:
            from .spinning import spinning_modes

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


