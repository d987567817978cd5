"""The isolator on a structure: the rigid base-motion plant coupled to the structure's M, C, K.

The isolator is a two-port (:meth:`hexlin.LinearModel.transfer_matrix` with inputs
``payload_wrench, base_motion`` and outputs ``payload_motion, base_wrench``):

    y_p = H_pw w + H_pz z,    F_b = H_bw w + H_bz z,

``z`` the base motion at G and ``F_b`` the force and moment about G of the struts on the
base. The structure moves the base, ``z = Tz x``
(:meth:`hexlin.structure.base.Structure.interface_map`), and takes the struts' wrench as
a load, ``Tz^T F_b`` (virtual work), so

    (s^2 M + s C + K - Tz^T H_bz Tz) x = Tz^T H_bw w + S^T f

with ``f`` the external forces on the structure's output DOFs (``S`` picks them). This
is solved on the whole frequency grid at once (batched numpy). The same coupling in the
time domain (:meth:`CoupledSystem.state_space`) gives the coupled poles exactly.

A modal structure's residual flexibility ``R = L L^T`` adds massless, undamped
attachment coordinates ``c`` (unit stiffness, seen at the rows as ``L c``): the frequency
solve carries it exactly; the time-domain system is then a descriptor system (singular
mass), whose poles are the finite eigenvalues of its pencil, and it has no regular state
space (refused with one line).

The structure is received as data (this layer does not import :mod:`hexlin.structure`):
any object with ``kind`` (``rigid``, ``matrices``, ``modal`` or ``frf``), ``name``,
``n``, ``M``, ``C``, ``K`` (dense; ``sparse`` False), ``residual`` (or None),
``per_joint``, ``interface_map(reference_point)``, ``joint_widths()``, ``joint_map()``,
``output_dofs``, ``output_names()``, ``output_map()``, ``rigid_body_modes`` and, for FRFs,
``at(frequency_hz)`` and ``frequency_hz``, as :class:`hexlin.structure.Structure` and
:class:`hexlin.structure.FRFStructure` have; :func:`hexlin.structure.couple` reads a
structure file into one. The modal form and the exact solve are in
:mod:`hexlin.engines.coupled_modal`, the state space and the descriptor pencil in
:mod:`hexlin.engines.coupled_pencil`, the modes and their energies in
:mod:`hexlin.engines.coupled_modes`.
"""

from __future__ import annotations

import functools
import itertools
import os

import numpy as np

from ..conventions import MOTIONS, OUTPUTS, check_frequencies
from ..errors import ModelError, shown
from ..results import FrequencyResponse
from .coupled_modal import (FAST_POLE_RATIO, FAST_POLE_TERMS, MODAL_ACCURACY_RTOL,  # noqa: F401
                            MODAL_BLOCK_WORK, MODAL_PROBES, _ModalForm)
from .coupled_modes import ENERGY_GROUPS, CoupledModes, PoleModes, coupled_modes
from .coupled_pencil import _Realisation
from .linalg import balance
from .model import LinearModel
from .ports import joint_maps, wrench_about_G
from .system import LinearSystem

#: Eigenvalues of a residual flexibility below this fraction of its largest are zero.
RESIDUAL_RANK_TOL = 1e-13
#: Complex temporaries of one block of frequencies (bytes): bounds the memory of a call
#: on any grid.
BLOCK_BYTES = 2 ** 26
#: Input groups of a coupled system.
COUPLED_INPUTS = ("payload_wrench", "structure_force")
#: Output groups of a coupled system.
COUPLED_OUTPUTS = ("payload_motion", "payload_acceleration", "base_wrench",
                   "structure_motion", "structure_acceleration")


def oscillatory_poles(poles, rigid_body_modes: int) -> np.ndarray:
    """The oscillatory poles of a coupled system: the ``2 x rigid_body_modes`` smallest
    (its rigid-body motions, double poles at zero, counted rather than recognised by
    size) left out, those with imaginary part > 0, by magnitude.

    Parameters
    ----------
    poles : ndarray
        Every pole (any order).
    rigid_body_modes : int
        Rigid-body motions of the structure (its ``rigid_body_modes``).

    Returns
    -------
    ndarray
    """
    p = np.asarray(poles)
    p = p[np.argsort(np.abs(p), kind="stable")]
    osc = p[2 * rigid_body_modes:]
    osc = osc[osc.imag > 0]
    return osc[np.argsort(np.abs(osc), kind="stable")]


class CoupledSystem(_Realisation, _ModalForm, LinearSystem):
    """A linear isolator model standing on a structure.

    Signals: inputs ``payload_wrench`` (payload body frame, as for the isolator) and
    ``structure_force`` (external forces on the structure's output DOFs, work-conjugate
    to ``structure_motion``: for a rigid structure force and moment about its CM, space
    frame, ``structure_Fx ... structure_Mz``); outputs ``payload_motion``,
    ``payload_acceleration``, ``base_wrench`` (force and moment about G of the struts on
    the structure, joint couples included), ``structure_motion`` and
    ``structure_acceleration`` (for a rigid structure its CM translation and rotation,
    space frame, and their second derivatives).

    Parameters
    ----------
    model : hexlin.LinearModel
        The isolator (from :func:`hexlin.linearize`, physical base moments).
    structure : hexlin.structure.Structure or hexlin.structure.FRFStructure
        What its base stands on, loaded (:func:`hexlin.structure.couple` reads files).
    inputs, outputs : str or sequence of str, optional
        The default plant (what :meth:`transfer_matrix`, :meth:`state_space` and the
        others give without a selection): default ``payload_wrench`` to
        ``structure_acceleration``; the budget takes ``base_wrench`` and
        ``structure_acceleration``.
    beyond_frf : {"error", "zero"}
        On an frf structure, frequencies outside its grid are refused (``error``) or give
        H = 0 (``zero``: a budget's wheel lines outside its band, which the FRFs cover).

    Attributes
    ----------
    outputs, inputs : tuple of str
        The signal names of the default plant.
    output_groups : tuple of int
        The sizes of its output groups, in order.
    """

    def __init__(self, model, structure, inputs=None, outputs=None,
                 beyond_frf: str = "error"):
        if not isinstance(model, LinearModel):
            raise ModelError(f"model: must be a LinearModel (hexlin.linearize), got "
                             f"{type(model).__name__}")
        if not model.joint_moments:
            raise ModelError("model: couple the physical base moment (joint_moments=True); "
                             "the axial-only one is not the moment conjugate to the base "
                             "rotation")
        if isinstance(structure, (str, os.PathLike)):
            raise ModelError("structure: a loaded structure (hexlin.structure.load_structure); "
                             "hexlin.structure.couple reads structure files")
        if beyond_frf not in ("error", "zero"):
            raise ModelError(f"beyond_frf: must be error or zero, got {shown(beyond_frf)}")
        self.model = model
        self.structure = st = structure
        self.beyond_frf = beyond_frf
        if getattr(st, "sparse", False):
            raise ModelError(f"structure: {st.n} DOFs as sparse matrices are coupled through "
                             "their modes: reduce them first (hexlin.structure.reduce, or a "
                             "[structure.reduce] table in the structure file)")
        #: ``modal`` or ``solve``: how the last :meth:`transfer_matrix` was evaluated.
        self.last_method = None
        #: The modal form's largest error against the solve at the last grid's probes
        #: (None until measured).
        self.modal_error = None
        self.per_joint = st.per_joint
        if not self.per_joint:
            self.Tz = st.interface_map(model.manipulator.reference_point)
            self.Wsum = np.eye(6)
        else:
            self._joint_interface()
        self._attach_residual()
        self._default = {"input": "payload_wrench" if inputs is None else inputs,
                         "output": "structure_acceleration" if outputs is None else outputs}

    @property
    def manipulator(self):
        """The isolator's description (``model.manipulator``)."""
        return self.model.manipulator

    @property
    def outputs(self) -> tuple:
        """The signal names of the default plant's outputs (the rows of its H)."""
        return tuple(x[2] for x in self._select(None, "output"))

    @property
    def inputs(self) -> tuple:
        """The signal names of the default plant's inputs (the columns of its H)."""
        return tuple(x[2] for x in self._select(None, "input"))

    @property
    def output_groups(self) -> tuple:
        """The sizes of the default plant's output groups, in order (outputs of one unit:
        compared together where round-off is dropped)."""
        return tuple(sum(1 for _ in group) for _, group in
                     itertools.groupby(self._select(None, "output"), key=lambda x: x[0]))

    def _joint_interface(self) -> None:
        """The per-joint interface map ``Tz`` and the wrench about G from the joint loads."""
        model, st = self.model, self.structure
        maps = joint_maps(model)
        nl = model.n_links
        widths = st.joint_widths()
        if len(widths) != nl:
            raise ModelError(f"structure.joints: {len(widths)} joints given, the model has "
                             f"{nl} base joints (one DOF list each, in link order)")
        for i, width in enumerate(widths):
            rotation = np.abs(np.stack([X[:, i, 3:] for X in (maps["Mv"], maps["Cv"],
                                                               maps["Kv"])])).max()
            if width == 3 and rotation > 0:
                raise ModelError(f"structure.joints[{i}]: the base joint of link {i + 1} "
                                 "resists rotation (planar or compliant); give six DOFs "
                                 "(x, y, z, rx, ry, rz)")
        self.Tz = st.joint_map()
        self.Wsum = wrench_about_G(maps["arm"])
        self._maps = maps

    def _attach_residual(self) -> None:
        """The structure's matrices as coupled: ``M, C, K``, ``Tz`` and the output rows ``S``.

        A residual flexibility ``R`` (modal structures) becomes ``r = rank R`` massless,
        undamped attachment coordinates ``c`` with unit stiffness, seen at the rows as
        ``L c`` with ``L L^T = R``: the rows move by ``Phi eta + L c`` and the receptance
        over them is ``Phi diag(h) Phi^T + R`` exactly (no inverse of ``R`` is formed).
        """
        st = self.structure
        self._M, self._C, self._K = (getattr(st, k, None) for k in ("M", "C", "K"))
        self._S = st.output_map()
        R = getattr(st, "residual", None)
        self.residual_rank = 0
        if R is None:
            return
        sigma, U = np.linalg.eigh(R)
        keep = sigma > RESIDUAL_RANK_TOL * max(sigma.max(), 0.0)
        L = U[:, keep] * np.sqrt(sigma[keep])
        r, ni = L.shape[1], self.Tz.shape[0]
        rows = ni + np.array(list(st.output_dofs.values()), int)
        self.Tz = np.hstack([self.Tz, L[:ni]])
        self._S = np.hstack([self._S, L[rows]])
        zero = np.zeros((r, r))
        self._M, self._C = (np.block([[X, np.zeros((st.n, r))], [np.zeros((r, st.n)), zero]])
                            for X in (st.M, st.C))
        self._K = np.block([[st.K, np.zeros((st.n, r))], [np.zeros((r, st.n)), np.eye(r)]])
        self.residual_rank = r

    def signals(self, kind: str) -> dict:
        """Group -> signal names of the inputs or outputs.

        Parameters
        ----------
        kind : {"input", "output"}

        Returns
        -------
        dict
        """
        st = self.structure
        if kind == "input":
            force = (tuple(f"structure_{c}" for c in OUTPUTS) if st.kind == "rigid"
                     else tuple(f"structure_{k}_force" for k in st.output_dofs))
            return {"payload_wrench": tuple(f"payload_{c}" for c in
                                            ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")),
                    "structure_force": force}
        motion = st.output_names()
        accel = (tuple(f"structure_a{c}" for c in MOTIONS) if st.kind == "rigid"
                 else tuple(f"structure_{k}_acceleration" for k in st.output_dofs))
        return {"payload_motion": tuple(f"payload_{c}" for c in MOTIONS),
                "payload_acceleration": tuple(f"payload_a{c}" for c in MOTIONS),
                "base_wrench": tuple(f"base_{c}" for c in OUTPUTS),
                "structure_motion": motion, "structure_acceleration": accel}

    def _select(self, spec, kind: str) -> list:
        """``[(group, index, name), ...]`` for groups and single signal names."""
        groups = self.signals(kind)
        if spec is None:
            spec = self._default[kind]
        if isinstance(spec, str):
            spec = [spec]
        items = []
        for entry in spec:
            if not isinstance(entry, str):
                raise ModelError(f"{kind}s: {shown(entry)} is not a signal or group name")
            items += [p.strip() for p in entry.split(",") if p.strip()]
        if not items:
            raise ModelError(f"{kind}s: no signal given; valid groups: {', '.join(groups)}")
        index = {name: (g, k) for g, names in groups.items() for k, name in enumerate(names)}
        out = []
        for item in items:
            if item in groups:
                if not groups[item]:
                    st = self.structure
                    raise ModelError(
                        f"{kind}s: {item} has no signals on the structure {shown(st.name, 40)}: "
                        "it has no [structure.outputs] table (its output DOFs); add one "
                        + ("(a list of names, one per row of the npz's outputs)"
                           if st.kind == "modal" else "(name = DOF index)")
                        + f" or choose among {', '.join(g for g in groups if groups[g])}")
                out += [(item, k, name) for k, name in enumerate(groups[item])]
            elif item in index:
                out.append((*index[item], item))
            else:
                raise ModelError(f"{kind}s: unknown signal or group {shown(item, 40)} on a "
                                 f"structure; valid groups: {', '.join(groups)}")
        names = [x[2] for x in out]
        if len(set(names)) != len(names):
            raise ModelError(f"{kind}s: a signal is selected twice")
        return out

    def transfer_matrix(self, frequency_hz, inputs=None, outputs=None,
                        method: str = "auto") -> FrequencyResponse:
        """The coupled transfer matrix on a frequency grid (vectorised, no loop over f).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.
        inputs, outputs : str or sequence of str, optional
            Groups or single signals (see the class docstring); None: the default plant's.
        method : {"auto", "modal", "solve"}
            ``solve``: the coupled dynamic stiffness solved on the whole grid (batched;
            a modal structure as its receptance over the interface and output rows, a
            solve of their size whatever the number of modes); ``modal``: the partial
            fractions of the coupled state space, or with a residual flexibility of the
            state space with its massless coordinates condensed out (per joint) or of its
            descriptor pencil (one eigendecomposition, cached: fast on long grids);
            ``auto``: modal on a long grid (> 50 points) when it agrees with the solve
            to :data:`MODAL_ACCURACY_RTOL` at :data:`MODAL_PROBES` frequencies of the
            grid (measured, cached), else solve; :attr:`last_method` says which was
            taken. FRF structures are always solved (substructuring). The grid is
            evaluated in blocks of bounded memory (:data:`BLOCK_BYTES`). With
            ``beyond_frf="zero"``, H is 0 at the frequencies outside an frf structure's
            grid.

        Returns
        -------
        FrequencyResponse
            ``H[k, i, j]``: output ``i`` per unit input ``j`` at ``frequency_hz[k]``.
        """
        f = check_frequencies(frequency_hz)
        if method not in ("auto", "modal", "solve"):
            raise ModelError(f"method: must be auto, modal or solve, got {shown(method)}")
        if self.structure.kind == "frf" and self.beyond_frf == "zero":
            grid = self.structure.frequency_hz
            inside = (f >= grid[0] * (1 - 1e-12)) & (f <= grid[-1] * (1 + 1e-12))
            if not inside.all():
                H = self.transfer_matrix(f[inside], inputs, outputs, method) if inside.any() \
                    else None
                out = np.zeros((len(f), len(self._select(outputs, "output")),
                                len(self._select(inputs, "input"))), complex)
                if H is not None:
                    out[inside] = H.H
                return FrequencyResponse(
                    frequency_hz=f, H=out, label=self.label,
                    inputs=tuple(x[2] for x in self._select(inputs, "input")),
                    outputs=tuple(x[2] for x in self._select(outputs, "output")))
        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        rows, cols = self._rows(), self._columns()
        pick_r = [rows[g] + k for g, k, _ in outs]
        pick_c = [cols[g] + k for g, k, _ in ins]
        frf = self.structure.kind == "frf"
        form, dual = None, True
        if not frf and (method == "modal" or (method == "auto" and len(f) > 50)):
            form = self._modal
            if form is not None and method == "auto":
                dual = self._modal_accurate(f, pick_r, pick_c)
                if dual is None:
                    form = None
        if method == "modal" and form is None:
            raise ModelError("method: no modal form for this coupled system (an frf "
                             "structure, rigid-body or defective poles, or a descriptor "
                             "system whose partial fractions are improper); use "
                             "method='solve'")
        self.last_method = "modal" if form is not None else "solve"
        H = np.empty((len(f), len(pick_r), len(pick_c)), complex)
        if form is not None:
            width = len(form[0]) + 2 * len(pick_r) * len(pick_c)
            key = (tuple(pick_r), tuple(pick_c))
            terms = self._terms_cache.get(key)
            if terms is None:  # a few selections kept: repeated calls pay them once
                if len(self._terms_cache) >= 8:
                    self._terms_cache.pop(next(iter(self._terms_cache)))
                terms = self._terms_cache[key] = self._modal_terms(pick_r, pick_c)
            most = max(1, int(BLOCK_BYTES // (16 * width)))  # the memory bound
            for block in self._modal_blocks(f, terms, most):
                H[block] = self._modal_H(2j * np.pi * f[block], pick_r, pick_c, terms, dual)
        else:
            for block in self._blocks(len(f), self._solve_width()):
                H[block] = self._evaluate(2j * np.pi * f[block])[:, pick_r][:, :, pick_c]
        if not np.all(np.isfinite(H)):
            raise ModelError("H: non-finite values (a pole of the coupled system on the grid, "
                             "or values that overflow double precision)")
        return FrequencyResponse(frequency_hz=f, H=H, label=self.label,
                                 inputs=tuple(x[2] for x in ins),
                                 outputs=tuple(x[2] for x in outs))

    @staticmethod
    def _blocks(n_f: int, width: int, most: int | None = None) -> list:
        """Slices of a frequency grid with at most :data:`BLOCK_BYTES` of complex
        temporaries each, ``width`` complex numbers a frequency (and at most ``most``
        frequencies): memory bounded on any grid (10^5 frequencies of a 1000-mode
        structure)."""
        size = max(1, int(BLOCK_BYTES // (16 * max(width, 1))))
        if most is not None:
            size = min(size, most)
        return [slice(i, min(i + size, n_f)) for i in range(0, n_f, size)]

    def _columns(self) -> dict:
        return {"payload_wrench": 0, "structure_force": 6}

    def _rows(self) -> dict:
        no = len(self.signals("output")["structure_motion"])
        return {"payload_motion": 0, "payload_acceleration": 6, "base_wrench": 12,
                "structure_motion": 18, "structure_acceleration": 18 + no}

    @property
    def label(self) -> str:
        """``<model> on <structure>``: the name of the coupled system's results."""
        return f"{self.model.manipulator.name} on {self.structure.name}"

    def state_space(self, inputs=None, outputs=None):
        """The coupled system as a python-control ``StateSpace``.

        States ``[q, q', x, x']`` (interface at G) or ``[q, x, q', x']`` (per-joint
        interface), ``x`` the structure's DOFs.

        Parameters
        ----------
        inputs, outputs : str or sequence of str, optional
            Groups or single signals (see the class docstring); None: the default plant's.

        Returns
        -------
        control.StateSpace
        """
        import control

        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        states = self._realisation[4]
        return control.ss(*self._plant_matrices(ins, outs),
                          inputs=[x[2] for x in ins], outputs=[x[2] for x in outs],
                          states=states,
                          name=f"{self.model.manipulator.name} on {self.structure.name}")

    def state_space_matrices(self, inputs=None, outputs=None):
        """``(A, B, C, D)`` of a plant for a modal evaluation, without python-control, or
        None where the coupled system has no regular state space (an frf structure, a
        residual flexibility's descriptor system: evaluate :meth:`transfer_matrix`).

        The realisation of :meth:`state_space` with its states scaled by
        :func:`hexlin.engines.linalg.balance` (a diagonal similarity: the same H and the
        same poles); unscaled, the modal line evaluation of the budget
        (:func:`hexlin.budget.spectra.modal_form`) of the 234-DOF example panel would
        fall back to one solve per line frequency.

        Parameters
        ----------
        inputs, outputs : str or sequence of str, optional
            As for :meth:`state_space`.

        Returns
        -------
        tuple of ndarray or None
        """
        if self.structure.kind == "frf" or self.residual_rank:
            return None
        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        A, B, C, D = (np.asarray(x, dtype=float) for x in self._plant_matrices(ins, outs))
        return (*balance(A, B, C), D)

    def _plant_matrices(self, ins, outs) -> tuple:
        """``(A, B, C, D)`` of :meth:`state_space` for selected signals."""
        A, B, C, D, _ = self._realisation
        rows, cols = self._rows(), self._columns()
        r = [rows[g] + k for g, k, _ in outs]
        c = [cols[g] + k for g, k, _ in ins]
        return A, B[:, c], C[r], D[np.ix_(r, c)]

    def save(self, path, inputs=None, outputs=None):
        """Write the coupled plant for MATLAB/Simulink (``.mat``) or numpy (``.npz``).

        ``A, B, C, D`` of :meth:`state_space` where the coupled system has one; with a
        residual (no regular state space) the :meth:`descriptor` system, with ``E`` as
        well. Also ``input_names``, ``output_names`` and ``name``. Written atomically.

        Parameters
        ----------
        path : path-like
            Ending in ``.mat`` or ``.npz``.
        inputs, outputs : str or sequence of str, optional
            As for :meth:`state_space`.

        Returns
        -------
        pathlib.Path
        """
        from ..files import write_plant

        if self.residual_rank:
            d = self.descriptor(inputs=inputs, outputs=outputs)
            data = {k: d[k] for k in ("E", "A", "B", "C", "D")}
            names = {"input_names": d["inputs"], "output_names": d["outputs"]}
        else:
            sys = self.state_space(inputs=inputs, outputs=outputs)
            data = {"A": sys.A, "B": sys.B, "C": sys.C, "D": sys.D}
            names = {"input_names": sys.input_labels, "output_names": sys.output_labels,
                     "state_names": sys.state_labels}
        return write_plant(path, data, names, self.label)

    def poles(self) -> np.ndarray:
        """Poles of the coupled system (rad/s), sorted by magnitude.

        Returns
        -------
        ndarray, complex
        """
        return self._poles.copy()

    @functools.cached_property
    def _poles(self) -> np.ndarray:
        if self.residual_rank:
            p = self._finite_poles()
        else:
            p = np.linalg.eigvals(self._realisation[0])
        return p[np.argsort(np.abs(p), kind="stable")]

    def natural_frequencies(self) -> np.ndarray:
        """Coupled natural frequencies (Hz): the pole moduli ``|lambda| / 2 pi`` of the
        oscillatory poles, sorted.

        ``lambda`` are the eigenvalues of the coupled realisation (:meth:`poles`: the
        state matrix, or the finite eigenvalues of the descriptor pencil with a residual
        flexibility); of them the ``2 x rigid_body_modes`` smallest (the structure's
        rigid-body motions, double poles at zero) are left out and those with imaginary
        part > 0 kept (one a pole pair; real, overdamped poles are left out). These are
        not undamped frequencies: the coupled system has no single ``M``, ``K`` pair here
        (the isolator's damping and its base-wrench rows enter the structure's equations),
        and ``|lambda|`` of a damped pole is ``omega_n`` of its second-order factor
        ``s^2 + 2 zeta omega_n s + omega_n^2``. On rigid ground
        :meth:`hexlin.engines.model.LinearModel.natural_frequencies` is the undamped
        ``sqrt(eig(K, M))``: the two differ by ``O(zeta^2)`` where ``C`` is not
        proportional (4.8e-4 relative in one case of the tests).

        Returns
        -------
        ndarray
        """
        return np.abs(self._oscillatory()) / (2 * np.pi)

    def _oscillatory(self) -> np.ndarray:
        """Poles with imaginary part > 0, sorted; the rigid-body poles left out.

        The isolator on rigid ground has none (its K is regular), and its payload follows
        any rigid motion of the structure without strain, so the coupled system has as
        many rigid-body motions as the structure (:attr:`Structure.rigid_body_modes`),
        each a double pole at zero: the ``2 n`` smallest poles, zero to round-off. They are
        counted, not recognised by size: against the largest pole, a stiff mount (1e15 N/m
        penalty springs, poles near 3e6 Hz) made the isolator's own 2.5 Hz modes look like
        round-off."""
        return oscillatory_poles(self.poles(), self.structure.rigid_body_modes)

    def damping_ratios(self) -> np.ndarray:
        """Damping ratio ``-Re lambda / |lambda|`` of each oscillatory pole, in the order of
        :meth:`natural_frequencies`.

        Returns
        -------
        ndarray
        """
        osc = self._oscillatory()
        return -osc.real / np.abs(osc)

    def pole_modes(self, poles=None) -> PoleModes:
        """The oscillatory poles as a light mode table (frequency, damping ratio), without
        shapes or energies: what the budget's grids, crossing speeds and nearest-mode
        look-ups read. Empty for an frf structure (no poles).

        Parameters
        ----------
        poles : array_like, optional
            The eigenvalues of another realisation of this system (the budget passes its
            modal form's, computed anyway); default :meth:`poles`.

        Returns
        -------
        PoleModes
        """
        if self.structure.kind == "frf":
            return PoleModes.of([])
        osc = (self._oscillatory() if poles is None
               else oscillatory_poles(poles, self.structure.rigid_body_modes))
        return PoleModes.of(osc)

    def modes(self) -> CoupledModes:
        """The coupled modes and where their energy is: payload, links, structure
        (:func:`hexlin.engines.coupled_modes.coupled_modes`).

        Returns
        -------
        CoupledModes

        Raises
        ------
        ModelError
            For an frf structure (no poles), or if a pole finds no mode shape.
        """
        return coupled_modes(self)


__all__ = ["COUPLED_INPUTS", "COUPLED_OUTPUTS", "ENERGY_GROUPS", "CoupledModes",
           "CoupledSystem", "PoleModes", "oscillatory_poles"]
