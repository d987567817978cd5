"""The isolator on a structure: the rigid base-motion plant coupled to the structure's M, C, K.

The isolator is a two-port (:meth:`hexlin.LinearModel.transfer_matrix` with inputs
``payload_wrench, base_motion`` and outputs ``payload_motion, base_wrench``):

    y_p = H_pw w + H_pz z,    F_b = H_bw w + H_bz z,

``z`` the base motion at G and ``F_b`` the force and moment about G of the struts on the
base. The structure moves the base, ``z = Tz x`` (:meth:`Structure.interface_map`), and
takes the struts' wrench as a load, ``Tz^T F_b`` (virtual work), so

    (s^2 M + s C + K - Tz^T H_bz Tz) x = Tz^T H_bw w + S^T f

with ``f`` the external forces on the structure's output DOFs (``S`` picks them). This
is solved on the whole frequency grid at once (batched numpy). The same coupling in the
time domain (:meth:`CoupledSystem.state_space`) gives the coupled poles exactly.

A modal structure's residual flexibility ``R = L L^T`` adds massless, undamped
attachment coordinates ``c`` (unit stiffness, seen at the rows as ``L c``): the frequency
solve carries it exactly; the time-domain system is then a descriptor system (singular
mass), whose poles are the finite eigenvalues of its pencil, and it has no regular state
space (refused with one line).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..conventions import MOTIONS, OUTPUTS, check_frequencies
from ..results import FrequencyResponse
from ..engines.linalg import modal_solve
from ..errors import ModelError, shown
from .description import Structure, load_structure
from .ports import joint_maps, joint_ports, wrench_about_G

#: Eigenvalues of a residual flexibility below this fraction of its largest are zero.
RESIDUAL_RANK_TOL = 1e-13
#: A pole and its mode shape's eigenvalue (two realisations) agree to this (relative;
#: a residual's stiff kHz modes differ by 1e-6 between the two descriptor pencils).
MODE_MATCH_RTOL = 1e-4
#: The coupled M, C, K must be symmetric to this (relative) to give energies.
SYMMETRY_RTOL = 1e-8
#: The groups of a coupled mode's energy split (rows of :class:`CoupledModes`).
ENERGY_GROUPS = ("payload", "links", "structure")
#: The modal form is taken on a grid when it agrees with the exact solve to this at its
#: probe frequencies (each entry against the largest of its output row there).
MODAL_ACCURACY_RTOL = 1e-8
#: Frequencies of a grid at which the modal form is checked against the solve.
MODAL_PROBES = 7
#: A pole above this multiple of a block's highest frequency enters the modal form as
#: the power series of its term (see :meth:`CoupledSystem._modal_H`).
FAST_POLE_RATIO = 4.0
#: Terms of that series: ``(1 / FAST_POLE_RATIO)^(terms + 1) / (1 - 1 / ratio)`` < 1e-12.
FAST_POLE_TERMS = 20
#: Frequencies in a block of the modal form at most (sorted grids: the low blocks leave
#: most poles to the series), or :data:`MODAL_BLOCK_WORK` over the number of poles where
#: that is more (few poles: fewer blocks, less overhead).
MODAL_BLOCK = 64
#: See :data:`MODAL_BLOCK` (frequencies times poles of one block).
MODAL_BLOCK_WORK = 100_000
#: Complex temporaries of one block of frequencies (bytes): bounds the memory of a call
#: on any grid.
BLOCK_BYTES = 2 ** 26
#: Input groups of a coupled system.
COUPLED_INPUTS = ("payload_wrench", "structure_force")
#: Output groups of a coupled system.
COUPLED_OUTPUTS = ("payload_motion", "payload_acceleration", "base_wrench",
                   "structure_motion", "structure_acceleration")


@dataclass(frozen=True)
class CoupledModes:
    """Modes of an isolator on a structure, with the split of their energy.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n,)
        Natural frequencies ``|lambda| / 2 pi`` (Hz), as
        :meth:`CoupledSystem.natural_frequencies` (rigid-body modes left out).
    damping_ratios : ndarray, shape (n,)
        ``-Re lambda / |lambda|``, as :meth:`CoupledSystem.damping_ratios`.
    kinetic, strain, dissipation : ndarray, shape (3, n)
        Share of each group (rows: :data:`ENERGY_GROUPS`, payload, links, structure) in
        each mode's kinetic energy, strain (potential) energy and energy dissipated per
        cycle (columns sum to 1; the payload, a rigid body, has no strain and no
        dissipation; a column of an undamped mode's dissipation is 0).
    group_damping_ratios : ndarray, shape (3, n)
        Each group's own damping ratio in each mode, from its energies alone:
        ``zeta_g = omega phi^H C_g phi / (2 phi^H K_g phi)`` (NaN for a group without
        strain, the payload), so that ``damping_ratios = sum_g strain_g zeta_g``
        (see :meth:`CoupledSystem.modes`).
    vectors : ndarray, shape (n_coordinates, n), complex, optional
        The damped mode shapes over :attr:`coordinates` (any complex scaling).
    coordinates : tuple of str
        The isolator's coordinates, then ``structure_q0 ...`` (the structure's DOFs, a
        residual's attachment coordinates last), as in the state space.
    label : str
        A name for tables (isolator on structure).
    groups : tuple of str
        The row names, :data:`ENERGY_GROUPS`.
    """

    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    kinetic: np.ndarray
    strain: np.ndarray
    dissipation: np.ndarray
    group_damping_ratios: np.ndarray
    vectors: np.ndarray | None = None
    coordinates: tuple = ()
    label: str = ""
    groups: tuple = ENERGY_GROUPS

    def describe(self, j: int) -> str:
        """Words for mode ``j``: where its kinetic and strain energy are.

        Parameters
        ----------
        j : int
            0-based mode index.

        Returns
        -------
        str
        """
        def split(share):
            order = [i for i in np.argsort(-share, kind="stable") if share[i] >= 0.01]
            return ", ".join(f"{self.groups[i]} {100 * share[i]:.0f} %" for i in order)
        return f"kinetic: {split(self.kinetic[:, j])}; strain: {split(self.strain[:, j])}"

    def table(self) -> str:
        """A plain-text table: frequency, damping ratio and the energy shares (%)."""
        short = {"payload": "pay", "links": "links", "structure": "struct"}
        kin = "  ".join(f"{'KE ' + short.get(g, g):>9}" for g in self.groups)
        pe = "  ".join(f"{'SE ' + short.get(g, g):>9}" for g in self.groups[1:])
        lines = [f"{'mode':>4}  {'f (Hz)':>10}  {'zeta':>8}  {kin}  {pe}"]
        for j, (f, z) in enumerate(zip(self.frequencies_hz, self.damping_ratios)):
            shares = [*self.kinetic[:, j], *self.strain[1:, j]]
            lines.append(f"{j + 1:>4}  {f:>10.4f}  {z:>8.4f}  "
                         + "  ".join(f"{100 * x:>9.1f}" for x in shares))
        lines.append("(KE, SE: % of the kinetic and strain energy in the payload, the links "
                     "- strut pieces, springs, dashpots, joints - and the structure; the "
                     "payload has no strain)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The modes as JSON-ready lists: ``frequencies_hz``, ``damping_ratios``,
        ``groups``, per group its ``kinetic``, ``strain`` and ``dissipation`` shares and
        its ``group_damping_ratios`` (null for the payload, which has no strain).

        Returns
        -------
        dict
        """
        return {"frequencies_hz": self.frequencies_hz.tolist(),
                "damping_ratios": self.damping_ratios.tolist(),
                "groups": list(self.groups),
                **{kind: {g: getattr(self, kind)[i].tolist() for i, g in enumerate(self.groups)}
                   for kind in ("kinetic", "strain", "dissipation")},
                "group_damping_ratios": {g: [None if np.isnan(x) else float(x) for x in row]
                                         for g, row in zip(self.groups,
                                                           self.group_damping_ratios)}}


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


class CoupledSystem:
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
    structure : Structure or path-like
        What its base stands on (a structure or a structure TOML file).
    """

    def __init__(self, model, structure):
        if not getattr(model, "joint_moments", True):
            raise ModelError("model: couple the physical base moment (joint_moments=True); "
                             "the axial-only one is not the moment conjugate to the base "
                             "rotation")
        self.model = model
        self.structure = st = load_structure(structure)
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

    # --- signals ---------------------------------------------------------------------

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

    # --- frequency domain ------------------------------------------------------------

    def transfer_matrix(self, frequency_hz, inputs="payload_wrench",
                        outputs="structure_acceleration",
                        method: str = "auto") -> FrequencyResponse:
        """The coupled transfer matrix on a frequency grid (vectorised, no loop over f).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), > 0.
        inputs, outputs : str or sequence of str
            Groups or single signals (see the class docstring).
        method : {"auto", "modal", "solve"}
            ``solve``: the coupled dynamic stiffness solved on the whole grid (batched;
            a modal structure as its receptance over the interface and output rows, a
            solve of their size whatever the number of modes); ``modal``: the partial
            fractions of the coupled state space, or of its descriptor pencil with a
            residual flexibility (one eigendecomposition, cached: fast on long grids);
            ``auto``: modal on a long grid (> 50 points) when it agrees with the solve
            to :data:`MODAL_ACCURACY_RTOL` at :data:`MODAL_PROBES` frequencies of the
            grid (measured, cached), else solve; :attr:`last_method` says which was
            taken. FRF structures are always solved (substructuring). The grid is
            evaluated in blocks of bounded memory (:data:`BLOCK_BYTES`).

        Returns
        -------
        FrequencyResponse
            ``H[k, i, j]``: output ``i`` per unit input ``j`` at ``frequency_hz[k]``.
        """
        f = check_frequencies(frequency_hz)
        if method not in ("auto", "modal", "solve"):
            raise ModelError(f"method: must be auto, modal or solve, got {shown(method)}")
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
                terms = self._terms_cache[key] = self._modal_terms(pick_r, pick_c, series=True)
            most = max(MODAL_BLOCK, int(MODAL_BLOCK_WORK // len(form[0])))
            for block in self._blocks(len(f), width, most):
                H[block] = self._modal_H(2j * np.pi * f[block], pick_r, pick_c, terms, dual)
        else:
            for block in self._blocks(len(f), self._solve_width()):
                H[block] = self._evaluate(2j * np.pi * f[block])[:, pick_r][:, :, pick_c]
        if not np.all(np.isfinite(H)):
            raise ModelError("H: non-finite values (a pole of the coupled system on the grid, "
                             "or values that overflow double precision)")
        return FrequencyResponse(frequency_hz=f, H=H,
                                 label=f"{self.model.manipulator.name} on {self.structure.name}",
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

    def _solve_width(self) -> int:
        """Complex numbers a frequency of :meth:`_evaluate` (its largest temporaries)."""
        st = self.structure
        nr = self.Tz.shape[0] + self._S.shape[0]
        if st.kind == "frf":
            return 4 * nr * nr
        if st.kind == "modal":
            return 2 * nr * (st.n + nr)
        N = self._M.shape[0]
        return 2 * N * (N + nr)

    def _modal_terms(self, pick_r, pick_c, series: bool = False) -> dict:
        """The picked entries' residues ``(poles, out x in)``, their sizes and the motion
        row of each picked row (see :meth:`_modal_H`); with ``series``, the sums over
        the poles from the fastest down that the series of :meth:`_modal_H` takes, so
        that a block picks its fast poles' sums instead of forming them."""
        lam, CV, W, _, twice, _ = self._modal
        r = np.array([twice.get(i, i) for i in pick_r], int)
        residues = (CV[r].T[:, :, None] * W[:, None, pick_c]).reshape(len(lam), -1)
        terms = {"rows": r, "residues": residues, "size": np.abs(residues)}
        if series:
            order = np.argsort(-np.abs(lam), kind="stable")
            inverse = 1.0 / lam[order]
            powers = np.cumprod(np.broadcast_to(inverse, (FAST_POLE_TERMS, len(lam))), axis=0)
            res, size = residues[order], terms["size"][order]
            # sums[j, m]: the fastest j poles' sum of r_k / lambda_k^m (m = 0: r_k)
            parts = np.concatenate([res[None], powers[:, :, None] * res[None]], axis=0)
            sums = np.zeros((len(lam) + 1, FAST_POLE_TERMS + 1, res.shape[1]), complex)
            np.cumsum(parts.transpose(1, 0, 2), axis=0, out=sums[1:])
            bounds = np.zeros((len(lam) + 1, 2, res.shape[1]))
            np.cumsum(np.stack([size, size * np.abs(inverse)[:, None]], axis=1), axis=0,
                      out=bounds[1:])
            terms.update(order=order, speeds=np.abs(lam[order]), sums=sums, bounds=bounds)
        return terms

    def _modal_H(self, s, pick_r, pick_c, terms=None, dual=True) -> np.ndarray:
        """The modal form's H on ``s`` (rad/s, imaginary) for the picked rows and columns.

        Two sums of the same partial fractions, ``H(s) = H(0) + sum_k r_k s / (lambda_k (s
        - lambda_k))`` (the static part exact, mode acceleration: nothing lost to
        cancellation below the poles) and ``H(s) = D + sum_k r_k / (s - lambda_k)`` (the
        feedthrough exact: nothing lost where an output rolls off steeply above the
        isolator's poles, the payload motion at 1 kHz); each entry at each frequency
        takes the one whose round-off bound ``sum_k |term_k|`` is smaller (``dual``;
        else the first alone, half the work, where the probes find it accurate). A
        descriptor form has no exact feedthrough (its infinite eigenvalues) and takes
        the first.
        Acceleration rows (``twice``) are ``s^2`` times their motion rows.

        Poles above :data:`FAST_POLE_RATIO` times the block's highest ``|s|`` enter as
        the power series of their terms in ``s / lambda_k`` (:data:`FAST_POLE_TERMS`
        terms, truncated below 1e-12 of each term): one polynomial for all of them, so
        the cost follows the poles near the block, not all of a thousand-mode
        structure's."""
        lam, _, _, H0, twice, D = self._modal
        if terms is None:
            terms = self._modal_terms(pick_r, pick_c, series=True)
        r, residues, size = terms["rows"], terms["residues"], terms["size"]
        shape = (len(s), len(r), len(pick_c))
        n_fast = int(np.searchsorted(-terms["speeds"], -FAST_POLE_RATIO * np.abs(s).max(),
                                     side="left"))
        slow = terms["order"][n_fast:]
        sums, bounds = terms["sums"][n_fast], terms["bounds"][n_fast]
        gap = s[:, None] - lam[slow]
        g = s[:, None] / gap  # s / (s - lambda): r_k / lambda_k are the residues here
        dual = dual and D is not None
        H = g @ residues[slow]
        if dual:
            bound_static = np.abs(g) @ size[slow]
        grow = np.cumprod(np.broadcast_to(s[:, None], (len(s), FAST_POLE_TERMS)), axis=1)
        if n_fast:
            H -= grow @ sums[1:]
            if dual:
                bound_static += np.abs(s)[:, None] * bounds[1][None, :]
        H = H.reshape(shape) + H0[np.ix_(r, pick_c)]
        if dual:
            g = lam[slow] / gap  # r_k / (s - lambda_k) with these residues
            other = g @ residues[slow]
            bound_feed = np.abs(g) @ size[slow]
            if n_fast:
                other -= sums[0][None, :] + grow @ sums[1:]
                bound_feed += bounds[0][None, :]
            other = other.reshape(shape) + D[np.ix_(r, pick_c)]
            better = (bound_feed < bound_static).reshape(shape)
            H = np.where(better, other, H)
        moved = np.array([i in twice for i in pick_r], bool)
        if moved.any():
            H[:, moved] *= (s ** 2)[:, None, None]
        return H

    def _modal_accurate(self, f, pick_r, pick_c):
        """Whether the modal form gives the picked entries of H on the grid ``f`` to
        :data:`MODAL_ACCURACY_RTOL`: False (its first sum alone is, to a tenth of it),
        True (both sums
        are needed, see :meth:`_modal_H`) or None (it is not); measured against the exact
        solve
        (:meth:`_evaluate`) at :data:`MODAL_PROBES` frequencies of the grid (its ends
        among them: a polynomial part the partial fractions miss, or a fast pole's
        cancellation, is largest at the top; slow poles' round-off at the bottom).

        Each entry's error is taken against the largest entry of its output row at that
        frequency (the outputs differ in units). The solve at a probe is cached by
        frequency, so repeated calls on one grid pay it once."""
        probes = np.unique(f[np.linspace(0, len(f) - 1, MODAL_PROBES).round().astype(int)])
        key = (probes.tobytes(), tuple(pick_r), tuple(pick_c))
        if key in self._verdicts:
            self.modal_error, verdict = self._verdicts[key]
            return verdict
        verdict = self._measure(probes, pick_r, pick_c)
        if len(self._verdicts) > 64:
            self._verdicts.clear()
        self._verdicts[key] = (self.modal_error, verdict)
        return verdict

    def _measure(self, probes, pick_r, pick_c):
        """The verdict of :meth:`_modal_accurate` at ``probes`` (Hz)."""
        cache = self._probe_cache
        new = [x for x in probes if x not in cache]
        if new:
            s = 2j * np.pi * np.array(new)
            exact = self._evaluate(s)
            everything = list(range(exact.shape[1]))
            columns = list(range(exact.shape[2]))
            single = self._modal_H(s, everything, columns, dual=False)
            both = self._modal_H(s, everything, columns)
            for k, x in enumerate(new):
                cache[x] = (np.abs(single[k] - exact[k]), np.abs(both[k] - exact[k]),
                            np.abs(exact[k]))
        worst = [0.0, 0.0]
        for x in probes:
            *diffs, size = (a[np.ix_(pick_r, pick_c)] for a in cache[x])
            scale = size.max(axis=1, keepdims=True)
            for i, diff in enumerate(diffs):
                with np.errstate(divide="ignore", invalid="ignore"):
                    err = np.where(scale > 0, diff / scale, np.where(diff > 0, np.inf, 0.0))
                worst[i] = max(worst[i], float(err.max(initial=0.0)))
        if worst[0] <= MODAL_ACCURACY_RTOL / 10:  # margin: between the probes it may be 2x
            self.modal_error = worst[0]
            return False
        self.modal_error = worst[1]
        return True if worst[1] <= MODAL_ACCURACY_RTOL else None

    @functools.cached_property
    def _probe_cache(self) -> dict:
        return {}

    @functools.cached_property
    def _terms_cache(self) -> dict:
        return {}

    @functools.cached_property
    def _verdicts(self) -> dict:
        return {}

    def _columns(self) -> dict:
        return {"payload_wrench": 0, "structure_force": 6}

    def _rows(self) -> dict:
        no = len(self.signals("output")["structure_motion"])
        return {"payload_motion": 0, "payload_acceleration": 6, "base_wrench": 12,
                "structure_motion": 18, "structure_acceleration": 18 + no}

    def _evaluate(self, s, iso=None) -> np.ndarray:
        """Every output per every input, shape (n_f, 18 + 2 n_out, 6 + n_out).

        ``iso``, optional: the isolator's ports at each point in place of the model's
        (payload wrench and base motion, or per joint its motion, to payload motion and
        base wrench, or per joint its loads: :func:`joint_ports`), e.g. with a rotor at
        each point's speed."""
        st, T = self.structure, self.Tz
        f = np.abs(s) / (2 * np.pi)
        if iso is not None:
            pass
        elif self.per_joint:
            iso = joint_ports(self.model, f)
        else:
            iso = self.model.transfer_matrix(f, inputs=["payload_wrench", "base_motion"],
                                             outputs=["payload_motion", "base_wrench"]).H
        Hpw, Hpz, Hbw, Hbz = iso[:, :6, :6], iso[:, :6, 6:], iso[:, 6:, :6], iso[:, 6:, 6:]
        S = self._S
        Hs = None
        if st.kind == "frf":
            Hs = st.at(f)
        elif st.kind == "modal":  # never the solve at the modal size
            Hs, T, S = self._row_receptance(s)
        no = S.shape[0]
        ss = s[:, None, None]
        rhs = np.concatenate([T.T @ Hbw, np.broadcast_to(S.T.astype(complex),
                                                         (len(s), *S.T.shape))], axis=2)
        try:
            if Hs is not None:  # substructuring: (I + H_s Z_i) x = H_s rhs
                X = np.linalg.solve(np.eye(Hs.shape[1]) - Hs @ (T.T @ Hbz @ T), Hs @ rhs)
            else:
                Z = ss ** 2 * self._M + ss * self._C + self._K - T.T @ Hbz @ T
                X = np.linalg.solve(Z, rhs)
        except np.linalg.LinAlgError:
            raise ModelError("frequency_hz: the coupled dynamic stiffness is singular at one "
                             "of the frequencies (a pole)") from None
        z = T @ X
        yp = np.concatenate([Hpw, np.zeros((len(s), 6, no))], axis=2) + Hpz @ z
        loads = np.concatenate([Hbw, np.zeros((len(s), Hbw.shape[1], no))], axis=2) + Hbz @ z
        Fb = self.Wsum @ loads
        xs = S @ X
        return np.concatenate([yp, ss ** 2 * yp, Fb, xs, ss ** 2 * xs], axis=1)

    def _row_receptance(self, s):
        """A modal structure as receptance over its rows (the interface or joint rows, then
        the output rows): ``Phi diag(h) Phi^T (+ R)``, ``h = 1 / (s^2 + 2 zeta w s +
        w^2)``, and the maps ``T``, ``S`` picking the rows. The same coupling as the modal
        coordinates (and a residual's attachment coordinates, :meth:`_attach_residual`) on
        the rows only: a batched solve of their size instead of modes plus rank R."""
        st, n = self.structure, self.structure.n
        Phi = np.vstack([self.Tz[:, :n], self._S[:, :n]])
        L = np.vstack([self.Tz[:, n:], self._S[:, n:]])
        h = 1.0 / (s[:, None] ** 2 + s[:, None] * np.diag(st.C) + np.diag(st.K))
        Hs = (Phi * h[:, None, :]) @ Phi.T + L @ L.T
        rows = np.eye(len(Phi))
        return Hs, rows[:self.Tz.shape[0]], rows[self.Tz.shape[0]:]

    @functools.cached_property
    def _modal(self):
        """``(poles, C V, Lambda^-1 V^-1 B, H(0), twice, D)`` of the coupled system, or
        None (rigid-body or defective poles); ``D`` the feedthrough (None for a descriptor
        system).

        ``twice`` maps an acceleration row to its motion row where the form gives the
        acceleration as ``s^2`` times the motion (a descriptor system, see
        :meth:`_modal_H`); empty for a regular state space. Whether the form is accurate
        enough on a grid is measured there (:meth:`_modal_accurate`), not guessed from a
        condition estimate: a modal structure's stiff, light interface rows make ``V``
        look ill-conditioned in the 1-norm (1/rcond 4e6 at 400 modes) while the partial
        fractions agree with the solve to 1e-10."""
        if self.structure.rigid_body_modes:
            return None  # double poles at zero: defective, and no static part
        if self.residual_rank:
            return self._descriptor_modal()
        A, B, C, D, _ = self._realisation
        lam, V = np.linalg.eig(A)
        if np.abs(lam).min() == 0:
            return None
        W = modal_solve(V, B.astype(complex))
        if W is None:  # equilibrated, no condition limit: the probes judge it
            W = modal_solve(V, B.astype(complex), checked=False)
        if W is None:
            return None
        try:
            static = D - C @ np.linalg.solve(A, B)
        except np.linalg.LinAlgError:
            return None
        return lam, C @ V, W / lam[:, None], static, self._accelerations(), D

    def _accelerations(self) -> dict:
        """Each acceleration row -> its motion row: the modal form gives an acceleration
        as ``s^2`` times the motion, whose static part is exact (the partial fractions of
        the acceleration itself lose its ``s^2`` rise at low frequency to round-off of
        the residues, 1e-7 at 0.1 Hz on a 400-mode panel; and a residual's massless
        springs make it improper)."""
        rows = self._rows()
        no = self._S.shape[0]
        twice = {rows["payload_acceleration"] + k: rows["payload_motion"] + k for k in range(6)}
        twice.update({rows["structure_acceleration"] + k: rows["structure_motion"] + k
                      for k in range(no)})
        return twice

    def _descriptor_modal(self):
        """The modal form of the descriptor system of a structure with a residual.

        The finite eigenvalues of the pencil ``(E, A)`` (:meth:`_finite_count` of them)
        with their right and left eigenvectors ``v_k``, ``w_k`` give
        ``(s E - A)^-1 = sum_k v_k w_k^H / (w_k^H E v_k (s - lambda_k))`` plus a
        polynomial part from the infinite eigenvalues, which is constant where the
        outputs are proper (index one): then ``H(s) = H(0) + sum_k r_k s / (lambda_k (s -
        lambda_k))`` exactly, ``H(0) = D - C A^-1 B``. Accelerations are taken as ``s^2``
        times the motions (a massless spring's acceleration is improper); the entries
        that stay improper (a joint's base wrench per structure force through the
        residual) fail the probes and are solved."""
        import scipy.linalg

        E, A = self._pencil
        B, blocks = self._joint_descriptor_io() if self.per_joint else self._descriptor_io()
        C = np.nan_to_num(np.vstack([b[0] for b in blocks]))  # blank rows never used
        D = np.nan_to_num(np.vstack([b[1] for b in blocks]))
        twice = self._accelerations()
        # balanced (a diagonal similarity of both): unbalanced, the accelerations'
        # algebraic rows leave the left eigenvectors' residues 1e-4 off at 1 kHz
        _, (scale, _) = scipy.linalg.matrix_balance(np.abs(A) + np.abs(E), permute=False,
                                                    separate=True)
        Ab, Eb = (X / scale[:, None] * scale[None, :] for X in (A, E))
        (alpha, beta), VL, VR = scipy.linalg.eig(Ab, Eb, left=True, right=True,
                                                 homogeneous_eigvals=True)
        VL, VR = VL / scale[:, None], VR * scale[:, None]  # of (A, E)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(beta != 0, alpha / np.where(beta != 0, beta, 1.0), np.inf)
        order = np.argsort(np.abs(lam), kind="stable")[:self._finite_count()]
        lam, VL, VR = lam[order], VL[:, order], VR[:, order]
        if not np.all(np.isfinite(lam)) or np.abs(lam).min() == 0:
            return None
        norm = np.einsum("ik,ij,jk->k", VL.conj(), E, VR)
        size = np.linalg.norm(E.T @ VL, axis=0) * np.linalg.norm(E @ VR, axis=0)
        if not np.all(np.abs(norm) > 1e-10 * size):
            return None  # a defective finite eigenvalue
        try:
            static = D - C @ np.linalg.solve(A, B)
        except np.linalg.LinAlgError:
            return None
        W = (VL.conj().T @ B) / norm[:, None]
        return lam, C @ VR, W / lam[:, None], static, twice, None

    # --- time domain -----------------------------------------------------------------

    @functools.cached_property
    def _realisation(self):
        """First-order form ``(A, B, C, D, state names)`` of the coupled system."""
        if self.residual_rank:
            raise ModelError("structure.residual: a modal structure with residual flexibility "
                             "has no regular state space (its attachment coordinates are "
                             "massless: a descriptor system); transfer_matrix is exact, and "
                             "poles and natural frequencies come from the descriptor pencil")
        return self._first_order()

    @functools.cached_property
    def _pencil(self):
        """``(E, A)`` of the coupled descriptor system (a structure with a residual)."""
        return self._first_order(pencil=True)

    def _first_order(self, pencil: bool = False):
        """First-order form ``x' = A x + B u``, ``y = C x + D u`` of the coupled system
        (``pencil``: the descriptor pencil ``(E, A)`` instead, for massless coordinates).

        The isolator's state space with base-acceleration inputs has states
        ``[q, q', z, z']``; here ``z = Tz x``, ``z' = Tz x'`` and the base acceleration is
        ``Tz x''``, solved together with the structure's equations (the base wrench's
        feedthrough from base acceleration adds to the structure's mass).
        """
        if self.structure.kind == "frf":
            raise ModelError("structure.kind: an frf structure has no state space (poles, "
                             "natural frequencies, time domain); give matrices or modal data")
        if self.per_joint:
            return self._joint_realisation(pencil)
        model, T = self.model, self.Tz
        iso = model.state_space(inputs=["payload_wrench", "base_acceleration"],
                                outputs=["payload_motion", "base_wrench"])
        A, B, C, D = (np.asarray(x, float) for x in (iso.A, iso.B, iso.C, iso.D))
        ni = A.shape[0] - 12
        n = self._M.shape[0]
        S = self._S
        no = S.shape[0]
        Ax, Az, Av = A[:ni, :ni], A[:ni, ni:ni + 6], A[:ni, ni + 6:]
        Bw, Ba = B[:ni, :6], B[:ni, 6:]
        Cp, Cb = C[:6], C[6:]
        Dp, Db = D[:6], D[6:]
        # base wrench = Cb [xi, T x, T x'] + Db_w w + Db_a T x''
        Meff = self._M - T.T @ Db[:, 6:] @ T
        rhs = np.hstack([T.T @ Cb[:, :ni],
                         -self._K + T.T @ Cb[:, ni:ni + 6] @ T,
                         -self._C + T.T @ Cb[:, ni + 6:] @ T,
                         T.T @ Db[:, :6], S.T])
        if pencil:
            return self._descriptor(iso, ni, n, Meff, rhs)
        G = np.linalg.solve(Meff, rhs)
        Gxi, Gx, Gv, Gw, Gf = np.split(G, np.cumsum([ni, n, n, 6]), axis=1)
        N = ni + 2 * n
        Ac = np.zeros((N, N))
        BaT = Ba @ T
        Ac[:ni] = np.hstack([Ax + BaT @ Gxi, Az @ T + BaT @ Gx, Av @ T + BaT @ Gv])
        Ac[ni:ni + n, ni + n:] = np.eye(n)
        Ac[ni + n:] = np.hstack([Gxi, Gx, Gv])
        Bc = np.zeros((N, 6 + no))
        Bc[:ni] = np.hstack([Bw + BaT @ Gw, BaT @ Gf])
        Bc[ni + n:] = np.hstack([Gw, Gf])
        acc_x = np.hstack([Gxi, Gx, Gv]), np.hstack([Gw, Gf])  # x'' = . state + . input

        def isolator_output(Crow, Drow):
            c = np.hstack([Crow[:, :ni], Crow[:, ni:ni + 6] @ T, Crow[:, ni + 6:] @ T])
            d = np.hstack([Drow[:, :6], np.zeros((Drow.shape[0], no))])
            a = Drow[:, 6:] @ T
            return c + a @ acc_x[0], d + a @ acc_x[1]
        cp, dp = isolator_output(Cp, Dp)
        cb, db = isolator_output(Cb, Db)
        # payload acceleration: the payload motion differentiated twice through the state
        # (its relative degree is two: no feedthrough, and C B = 0)
        cpa, dpa = cp @ Ac @ Ac, cp @ Ac @ Bc
        Cx = np.hstack([np.zeros((no, ni)), S, np.zeros((no, n))])
        Cx_acc = S @ acc_x[0]
        Cc = np.vstack([cp, cpa, cb, Cx, Cx_acc])
        Dc = np.vstack([dp, dpa, db, np.zeros((no, 6 + no)), S @ acc_x[1]])
        states = list(iso.state_labels[:ni]) + [f"structure_q{i}" for i in range(n)] + \
            [f"structure_q{i}_dot" for i in range(n)]
        return Ac, Bc, Cc, Dc, states

    def _descriptor(self, iso, ni, n, Meff, rhs):
        """The interface-at-G coupling with massless attachment coordinates (a residual):
        the pencil ``(E, A)`` of the descriptor system ``E X' = A X + B u`` in
        ``X = [xi, x, x', x'']`` (``x''`` an algebraic variable)."""
        A, B = (np.asarray(x, float) for x in (iso.A, iso.B))
        T = self.Tz
        N = ni + 3 * n
        E = np.eye(N)
        E[ni + 2 * n:, ni + 2 * n:] = 0.0
        Ad = np.zeros((N, N))
        Ad[:ni] = np.hstack([A[:ni, :ni], A[:ni, ni:ni + 6] @ T, A[:ni, ni + 6:] @ T,
                             B[:ni, 6:] @ T])
        Ad[ni:ni + 2 * n, ni + n:] = np.eye(2 * n)
        Ad[ni + 2 * n:] = np.hstack([rhs[:, :ni + 2 * n], -Meff])
        return E, Ad

    def _joint_realisation(self, pencil: bool = False):
        """The per-joint coupling as one second-order system in ``[q, x]``.

        ``M q'' + C q' + K q + sum_i Zv_i Tv_i x = B w`` and
        ``M_s x'' + C_s x' + K_s x = Tv^T L + S^T f`` with the joint loads
        ``L = W(q) + D(Tv x)`` (:func:`hexlin.structure.ports.joint_maps`); states
        ``[q, x, q', x']``.
        """
        model = self.model
        n, ns = model.n, self._M.shape[0]
        S = self._S
        no = S.shape[0]
        K2, C2, M2 = (a + b for a, b in zip(self._isolator_blocks(), self._structure_blocks()))
        Bu = np.zeros((n + ns, 6 + no))
        Bu[:n, :6] = model.B
        Bu[n:, 6:] = S.T
        if pencil:
            return self._joint_descriptor(K2, C2, M2)
        G = np.linalg.solve(M2, np.hstack([K2, C2, Bu]))
        MK, MC, MB = G[:, :n + ns], G[:, n + ns:2 * (n + ns)], G[:, 2 * (n + ns):]
        N = n + ns
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-MK, -MC]])
        B = np.vstack([np.zeros((N, 6 + no)), MB])

        def rows(Pq, Pv, Pa, Du=None):
            """Outputs Pq pos + Pv vel + Pa acc (+ Du u) as state-space rows."""
            c = np.hstack([Pq - Pa @ MK, Pv - Pa @ MC])
            d = Pa @ MB + (0 if Du is None else Du)
            return c, d
        blocks = [rows(*b) for b in self._joint_output_blocks(ns, no)]
        Cc = np.vstack([b[0] for b in blocks])
        Dc = np.vstack([b[1] for b in blocks])
        names = list(model.coordinates) + [f"structure_q{i}" for i in range(ns)]
        return A, B, Cc, Dc, names + [f"{c}_dot" for c in names]

    def _isolator_blocks(self):
        """The isolator's ``K, C, M`` in the coupled coordinates ``[q, x]``: its own
        matrices, its coupling to the base motion ``z = Tz x`` (per joint ``v = Tz x``)
        and the base wrench's terms in that motion, as loads on the structure.

        At G the base wrench rows are taken in their symmetric (Lagrangian) form: an
        engine may write them plus ``X`` times the isolator's own equations (the compliant
        engine's constraint forces do), the same on every motion (``X B = 0``), but not an
        energy; ``X = -(Wq + Kz^T) K^-1`` takes that part out."""
        model, T = self.model, self.Tz
        if self.per_joint:
            mp, n, nl = self._maps, model.n, model.n_links
            Wl, Dl = self._joint_loads()
            Zv = [mp[key].reshape(n, 6 * nl) for key in ("Kv", "Cv", "Mv")]
            return tuple(np.block([[own, Zv[k] @ T], [-T.T @ Wl[k], -T.T @ Dl[k] @ T]])
                         for k, own in enumerate((model.K, model.C, model.M)))
        P = model.plant
        Wq, Wv, Wa, Z0, Z1, Z2, _ = model._groups["base_wrench"]
        X = -np.linalg.solve(model.K.T, (Wq + P.Kz.T).T).T
        return tuple(np.block([[own, Bz @ T], [-T.T @ (W + X @ own), -T.T @ (Z + X @ Bz) @ T]])
                     for own, Bz, W, Z in ((model.K, P.Kz, Wq, Z0), (model.C, P.Cz, Wv, Z1),
                                           (model.M, P.Mz, Wa, Z2)))

    def _structure_blocks(self):
        """The structure's ``K, C, M`` (attachment coordinates included) in ``[q, x]``."""
        n = self.model.n
        return tuple(np.block([[np.zeros((n, n)), np.zeros((n, len(X)))],
                               [np.zeros((len(X), n)), X]])
                     for X in (self._K, self._C, self._M))

    def _joint_loads(self):
        """The joint loads ``L`` from ``q, q', q''`` (``Wl``) and from the joint motions
        ``v, v', v''`` (``Dl``, block diagonal), three matrices each."""
        mp, n, nl = self._maps, self.model.n, self.model.n_links
        Wl = [W.reshape(6 * nl, n) for W in mp["W"]]
        Dl = [np.zeros((6 * nl, 6 * nl)) for _ in range(3)]
        for k in range(3):
            for i in range(nl):
                Dl[k][6 * i:6 * i + 6, 6 * i:6 * i + 6] = mp["D"][k][i]
        return Wl, Dl

    def _joint_output_blocks(self, ns, no) -> list:
        """Per output group ``(Pq, Pv, Pa)``: the outputs from the positions, velocities
        and accelerations of ``[q, x]``."""
        mp, T, S = self._maps, self.Tz, self._S
        n = self.model.n
        Wl, Dl = self._joint_loads()
        zero = np.zeros
        Sp = np.hstack([mp["S"], zero((6, ns))])
        Sx = np.hstack([zero((no, n)), S])
        Ploads = [np.hstack([Wl[k], Dl[k] @ T]) for k in range(3)]
        return [(Sp, zero(Sp.shape), zero(Sp.shape)),
                (zero(Sp.shape), zero(Sp.shape), Sp),
                tuple(self.Wsum @ P for P in Ploads),
                (Sx, zero(Sx.shape), zero(Sx.shape)),
                (zero(Sx.shape), zero(Sx.shape), Sx)]

    def _joint_descriptor(self, K2, C2, M2):
        """The per-joint coupling with massless attachment coordinates (a residual): the
        pencil ``(E, A)`` of the descriptor system in ``[x, x', x'']`` (``x = [q, x_s]``,
        ``x''`` algebraic)."""
        N = len(K2)
        E = np.eye(3 * N)
        E[2 * N:, 2 * N:] = 0.0
        A = np.zeros((3 * N, 3 * N))
        A[:2 * N, N:] = np.eye(2 * N)
        A[2 * N:] = np.hstack([-K2, -C2, -M2])
        return E, A

    def state_space(self, inputs="payload_wrench", outputs="structure_acceleration"):
        """The coupled system as a python-control ``StateSpace``.

        States ``[q, q', x, x']`` (interface at G) or ``[q, x, q', x']`` (per-joint
        interface), ``x`` the structure's DOFs.

        Parameters
        ----------
        inputs, outputs : str or sequence of str
            Groups or single signals (see the class docstring).

        Returns
        -------
        control.StateSpace
        """
        import control

        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        states = self._realisation[4]
        return control.ss(*self.state_space_matrices(inputs, outputs),
                          inputs=[x[2] for x in ins], outputs=[x[2] for x in outs],
                          states=states,
                          name=f"{self.model.manipulator.name} on {self.structure.name}")

    def state_space_matrices(self, inputs="payload_wrench",
                             outputs="structure_acceleration") -> tuple:
        """``(A, B, C, D)`` of :meth:`state_space` as arrays, without python-control.

        Parameters
        ----------
        inputs, outputs : str or sequence of str
            As for :meth:`state_space`.

        Returns
        -------
        tuple of ndarray
        """
        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        A, B, C, D, _ = self._realisation
        rows, cols = self._rows(), self._columns()
        r = [rows[g] + k for g, k, _ in outs]
        c = [cols[g] + k for g, k, _ in ins]
        return A, B[:, c], C[r], D[np.ix_(r, c)]

    def descriptor(self, inputs="payload_wrench", outputs="structure_acceleration") -> dict:
        """The coupled system as a descriptor system ``E X' = A X + B u``, ``y = C X + D u``.

        Defined for every structure with matrices or modes, with or without residual
        flexibility; it is what exists where :meth:`state_space` is refused (a residual's
        massless attachment coordinates make ``E`` singular). The accelerations are
        states with an algebraic row each: ``X = [xi, x, x', x'']`` at G (``xi`` the
        isolator's states), ``X = [x, x', x'']`` with ``x = [q, x_s]`` per joint.
        ``C (s E - A)^-1 B + D`` is :meth:`transfer_matrix` (a test checks it).

        Parameters
        ----------
        inputs, outputs : str or sequence of str
            Groups or single signals (see the class docstring); at G
            ``payload_acceleration`` is refused (in this form it is the payload motion
            differentiated twice, not an output row).

        Returns
        -------
        dict
            ``E, A, B, C, D`` (ndarrays) and ``inputs``, ``outputs`` (signal names).
        """
        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        E, A = self._pencil
        if self.per_joint:
            B, blocks = self._joint_descriptor_io()
        else:
            B, blocks = self._descriptor_io()
        rows, cols = self._rows(), self._columns()
        C = np.vstack([b[0] for b in blocks])
        D = np.vstack([b[1] for b in blocks])
        if not self.per_joint and any(g == "payload_acceleration" for g, _, _ in outs):
            raise ModelError("outputs: payload_acceleration has no row in the descriptor form "
                             "of an interface at G; take payload_motion (times -omega^2)")
        r = [rows[g] + k for g, k, _ in outs]
        c = [cols[g] + k for g, k, _ in ins]
        return {"E": E, "A": A, "B": B[:, c], "C": C[r], "D": D[np.ix_(r, c)],
                "inputs": [x[2] for x in ins], "outputs": [x[2] for x in outs]}

    def _joint_descriptor_io(self):
        """``B`` and the output blocks ``(C, D)`` of :meth:`_joint_descriptor`."""
        n, ns = self.model.n, self._M.shape[0]
        no = self._S.shape[0]
        Bu = np.zeros((n + ns, 6 + no))
        Bu[:n, :6] = self.model.B
        Bu[n:, 6:] = self._S.T
        N = n + ns
        B = np.vstack([np.zeros((2 * N, 6 + no)), Bu])
        blocks = [(np.hstack(P), np.zeros((len(P[0]), 6 + no)))
                  for P in self._joint_output_blocks(ns, no)]
        return B, blocks

    def _descriptor_io(self):
        """``B`` and the output blocks ``(C, D)`` of :meth:`_descriptor` (interface at G)."""
        T, S = self.Tz, self._S
        iso = self.model.state_space(inputs=["payload_wrench", "base_acceleration"],
                                     outputs=["payload_motion", "base_wrench"])
        Ai, Bi, Ci, Di = (np.asarray(x, float) for x in (iso.A, iso.B, iso.C, iso.D))
        ni, n, no = Ai.shape[0] - 12, self._M.shape[0], S.shape[0]
        B = np.zeros((ni + 3 * n, 6 + no))
        B[:ni, :6] = Bi[:ni, :6]
        B[ni + 2 * n:, :6] = T.T @ Di[6:, :6]
        B[ni + 2 * n:, 6:] = S.T

        def isolator(Crow, Drow):
            c = np.hstack([Crow[:, :ni], Crow[:, ni:ni + 6] @ T, Crow[:, ni + 6:] @ T,
                           Drow[:, 6:] @ T])
            return c, np.hstack([Drow[:, :6], np.zeros((len(Drow), no))])

        zero = np.zeros((no, n))
        motion, wrench = isolator(Ci[:6], Di[:6]), isolator(Ci[6:], Di[6:])
        # payload acceleration has no row here (refused in descriptor): NaN placeholders
        blank = (np.full_like(motion[0], np.nan), np.full_like(motion[1], np.nan))
        none = np.zeros((no, 6 + no))
        return B, [motion, blank, wrench,
                   (np.hstack([np.zeros((no, ni)), S, zero, zero]), none),
                   (np.hstack([np.zeros((no, ni)), zero, zero, S]), none)]

    def save(self, path, inputs="payload_wrench", outputs="structure_acceleration"):
        """Write the coupled plant for MATLAB/Simulink (``.mat``) or numpy (``.npz``).

        ``A, B, C, D`` of :meth:`state_space` where the coupled system has one; with a
        residual (no regular state space) the :meth:`descriptor` system, with ``E`` as
        well. Also ``input_names``, ``output_names`` and ``name``. Written atomically.

        Parameters
        ----------
        path : path-like
            Ending in ``.mat`` or ``.npz``.
        inputs, outputs : str or sequence of str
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
        name = f"{self.model.manipulator.name} on {self.structure.name}"
        return write_plant(path, data, names, name)

    def poles(self) -> np.ndarray:
        """Poles of the coupled system (rad/s), sorted by magnitude.

        Returns
        -------
        ndarray, complex
        """
        if self.residual_rank:
            p = self._finite_poles()
        else:
            p = np.linalg.eigvals(self._realisation[0])
        return p[np.argsort(np.abs(p), kind="stable")]

    def _finite_poles(self) -> np.ndarray:
        """The finite generalised eigenvalues of the descriptor pencil.

        Both descriptor forms (:meth:`_descriptor`, :meth:`_joint_descriptor`) are
        ``E = diag(I, 0)`` with the accelerations ``x''`` as the algebraic variables, whose
        rows are ``[..., -C, -M]`` in ``[..., x', x'']``. How many eigenvalues are finite
        follows from the structure, not from their size: each direction ``N`` in which
        the mass vanishes (a massless attachment coordinate) takes away the two
        eigenvalues of a second-order coordinate and gives one back where it is damped,
        ``rank(E) - 2 dim N + rank(N^T C N)``; the finite ones are then that many of the
        smallest. (An infinite eigenvalue of a higher-index block comes out of QZ at
        ``eps^(-1/k)`` of the scale, anywhere from 1e8 to 1e15 rad/s here, so no
        threshold on the size separates them reliably: a one-ulp change of the model
        moved three of them below the old one.)
        """
        import scipy.linalg

        E, A = self._pencil
        count = self._finite_count()
        alpha, beta = scipy.linalg.eigvals(A, E, homogeneous_eigvals=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(beta != 0, alpha / np.where(beta != 0, beta, 1.0), np.inf)
        return lam[np.argsort(np.abs(lam), kind="stable")[:count]]

    def _finite_count(self) -> int:
        """How many eigenvalues of the descriptor pencil are finite (see
        :meth:`_finite_poles`)."""
        E, A = self._pencil
        algebraic = np.flatnonzero(~E.any(axis=1))
        n = len(algebraic)
        first = len(E) - n
        M = -A[first:, first:]
        C = -A[first:, first - n:first]
        _, sigma, Vt = np.linalg.svd(M)
        null = Vt[sigma <= 1e-12 * max(sigma.max(initial=0.0), 1e-300)].T
        damped = 0
        if null.shape[1]:
            CN = null.T @ C @ null
            damped = int(np.linalg.matrix_rank(CN, tol=1e-12 * max(np.abs(C).max(), 1e-300)))
        return first - 2 * null.shape[1] + damped

    def natural_frequencies(self) -> np.ndarray:
        """Coupled natural frequencies (Hz): ``|lambda| / 2 pi`` of each oscillatory pole
        pair (imaginary part > 0); rigid-body and overdamped poles are left out.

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

    def modes(self) -> CoupledModes:
        """The coupled modes and where their energy is: payload, links, structure.

        Each oscillatory pole of :meth:`natural_frequencies` (same order, same rigid-body
        modes left out) with its damped, complex mode shape ``phi`` over the coupled
        coordinates ``[q, x]`` (the isolator's and the structure's, attachment coordinates
        of a residual included): the eigenvector of the quadratic pencil
        ``lambda^2 M + lambda C + K`` of the assembly, matched to the pole. A group's share
        of the kinetic energy is ``phi^H M_g phi / phi^H M phi``, of the strain energy
        ``phi^H K_g phi / phi^H K phi`` and of the energy dissipated per cycle
        ``phi^H C_g phi / phi^H C phi``: the energies averaged over a cycle, which do not
        depend on the shape's complex scaling (for a real, proportionally damped mode they
        are those of the undamped shape). ``M = M_payload + M_links + M_structure`` and so
        on: the payload is a rigid body (its mass and inertia at its CM, no strain, no
        dissipation); the links are everything else of the isolator (strut pieces, strut
        springs and dashpots, compliant joints, with their coupling to the base's motion);
        the structure is its own ``M, C, K`` (a residual's massless springs included).

        Since ``M, C, K`` are symmetric, ``phi^H (lambda^2 M + lambda C + K) phi = 0`` has
        real coefficients, so the pole's damping ratio is exactly
        ``zeta = sum_g strain_g zeta_g`` with ``zeta_g = omega phi^H C_g phi /
        (2 phi^H K_g phi)`` each strained group's own damping ratio in that shape
        (``beta_g omega / 2`` for stiffness-proportional damping ``C_g = beta_g K_g``, as
        a strut's dashpot beside its spring; a structure with modal damping ``zeta_s``
        has ``zeta_g = zeta_s`` where its strain is in its modes near ``omega``, and
        ``zeta_s omega / omega_r`` for strain in its modes ``omega_r`` far above):
        :attr:`CoupledModes.group_damping_ratios`.

        Returns
        -------
        CoupledModes

        Raises
        ------
        ModelError
            For an frf structure (no poles), or if a pole finds no mode shape.

        Examples
        --------
        >>> import hexlin
        >>> from hexlin.structure import couple, rigid
        >>> base = rigid(1e6, [1e5, 1e5, 1e5], [0.0, 0.0, -0.3], stiffness=[1e12] * 6)
        >>> modes = couple(hexlin.linearize(hexlin.preset("hexapod2")), base).modes()
        >>> bool(modes.kinetic[2, :6].max() < 1e-3)   # the isolator's own modes
        True
        """
        import scipy.linalg
        from scipy.optimize import linear_sum_assignment

        if self.structure.kind == "frf":
            raise ModelError("structure.kind: an frf structure has no modes (no poles); give "
                             "matrices or modal data")
        iso, st = self._isolator_blocks(), self._structure_blocks()
        K, C, M = (a + b for a, b in zip(iso, st))
        for X, name in ((K, "K"), (C, "C"), (M, "M")):
            skew = np.abs(X - X.T).max()
            if skew > SYMMETRY_RTOL * np.abs(X).max():
                raise ModelError(f"modes: the coupled {name} is not symmetric (largest "
                                 f"|{name} - {name}^T| {skew:.1e} against {np.abs(X).max():.1e}): "
                                 "its quadratic forms are not energies")
        n, N = self.model.n, len(K)
        payload = self.model.manipulator.payload
        S = self.model._groups["payload_motion"][0]  # payload CM motion from q
        Mp = np.zeros((N, N))
        Mp[:n, :n] = S.T @ scipy.linalg.block_diag(payload.mass * np.eye(3),
                                                   payload.inertia_space) @ S
        zero = np.zeros((N, N))
        groups = {"kinetic": (Mp, iso[2] - Mp, st[2]), "strain": (zero, iso[0], st[0]),
                  "dissipation": (zero, iso[1], st[1])}
        lam, phi = self._quadratic_modes(K, C, M)
        poles = self._oscillatory()
        if len(lam) != len(poles):
            raise ModelError(f"modes: {len(poles)} oscillatory poles but {len(lam)} mode "
                             "shapes (near-defective or overdamped poles)")
        # the same poles from two realisations: pair them (repeated ones in any order)
        rows, cols = linear_sum_assignment(np.abs(poles[:, None] - lam[None, :]))
        phi = phi[:, cols[np.argsort(rows)]]
        gap = np.abs(poles - lam[cols[np.argsort(rows)]]) / np.abs(poles)
        if gap.size and gap.max() > MODE_MATCH_RTOL:
            j = int(np.argmax(gap))
            raise ModelError(f"modes: the pole at {np.abs(poles[j]) / (2 * np.pi):.6g} Hz "
                             f"finds no mode shape within {MODE_MATCH_RTOL:g} of it (relative "
                             f"gap {gap[j]:.1e}): ill-conditioned coupled matrices")

        # a semi-definite form of each group: negative only by round-off
        energy = {kind: np.clip([np.einsum("ij,ik,kj->j", phi.conj(), X, phi).real
                                 for X in parts], 0.0, None)
                  for kind, parts in groups.items()}

        def shares(x):
            total = x.sum(axis=0)
            return np.divide(x, total, out=np.zeros_like(x), where=total > 0)
        strained = energy["strain"] > 0
        own = np.full(strained.shape, np.nan)
        own[strained] = (np.abs(poles) * energy["dissipation"] / 2)[strained] / \
            energy["strain"][strained]
        return CoupledModes(frequencies_hz=np.abs(poles) / (2 * np.pi),
                            damping_ratios=-poles.real / np.abs(poles),
                            **{k: shares(v) for k, v in energy.items()},
                            group_damping_ratios=own, vectors=phi,
                            coordinates=tuple(self.model.coordinates) + tuple(
                                f"structure_q{i}" for i in range(N - n)),
                            label=f"{self.model.manipulator.name} on {self.structure.name}")

    def _quadratic_modes(self, K, C, M):
        """Oscillatory eigenpairs ``(lambda, phi)`` of ``lambda^2 M + lambda C + K``, the
        rigid-body ones left out as in :meth:`_oscillatory`; ``phi`` over ``[q, x]``."""
        import scipy.linalg

        N = len(K)
        if self.residual_rank:  # massless attachment coordinates: a singular M
            E = scipy.linalg.block_diag(np.eye(N), M)
            A = np.block([[np.zeros((N, N)), np.eye(N)], [-K, -C]])
            (alpha, beta), V = scipy.linalg.eig(A, E, homogeneous_eigvals=True)
            limit = np.linalg.norm(A, 1) / np.linalg.norm(E, 1) / np.sqrt(np.finfo(float).eps)
            finite = np.abs(alpha) < np.abs(beta) * limit
            lam, V = alpha[finite] / beta[finite], V[:, finite]
        else:
            G = np.linalg.solve(M, np.hstack([K, C]))
            A = np.block([[np.zeros((N, N)), np.eye(N)], [-G[:, :N], -G[:, N:]]])
            lam, V = np.linalg.eig(A)
        order = np.argsort(np.abs(lam), kind="stable")[2 * self.structure.rigid_body_modes:]
        order = order[lam[order].imag > 0]
        return lam[order], V[:N, order]


def truncation_error(model, structure, reference, frequency_hz, inputs="payload_wrench",
                     outputs="base_wrench") -> np.ndarray:
    """How far a (truncated) structure's coupled H is from a reference's, per frequency.

    The error at each frequency is ``max_ij |H_ij - H_ref,ij| / max_j |H_ref,ij|``: each
    output row scaled by its own largest entry (the outputs differ in units), the worst
    row. Use it to decide how many modes a modal structure needs, with or without its
    residual flexibility, against the matrices it came from (or a measured FRF set).

    Parameters
    ----------
    model : hexlin.LinearModel
        The isolator.
    structure : Structure, FRFStructure or path-like
        The structure to judge.
    reference : Structure, FRFStructure, path-like or FrequencyResponse
        The one taken as exact, with the same signals (or its coupled H on
        ``frequency_hz``, computed once for several structures).
    frequency_hz : array_like
        Frequencies (Hz), > 0.
    inputs, outputs : str or sequence of str
        Groups or single signals (see :class:`CoupledSystem`).

    Returns
    -------
    ndarray, shape (len(frequency_hz),)

    Examples
    --------
    >>> import hexlin, numpy as np
    >>> from hexlin.structure import truncation_error
    >>> from hexlin.structure.examples import panel, panel_modal
    >>> iso = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    >>> f = np.logspace(0, 2, 50)
    >>> bare = truncation_error(iso, panel_modal(20), panel(), f).max()
    >>> with_residual = truncation_error(iso, panel_modal(20, residual=True), panel(), f).max()
    >>> bool(with_residual < bare / 10)
    True
    """
    H = CoupledSystem(model, structure).transfer_matrix(frequency_hz, inputs=inputs,
                                                        outputs=outputs)
    if isinstance(reference, FrequencyResponse):
        ref = reference
        if ref.H.shape[0] != len(H.frequency_hz) or not np.allclose(
                ref.frequency_hz, H.frequency_hz, rtol=1e-12, atol=0):
            raise ModelError("reference: its frequencies are not frequency_hz")
    else:
        ref = CoupledSystem(model, reference).transfer_matrix(frequency_hz, inputs=inputs,
                                                               outputs=outputs)
    if H.inputs != ref.inputs or H.outputs != ref.outputs:
        raise ModelError("reference: its signals differ from the structure's (outputs "
                         f"{', '.join(ref.outputs)} against {', '.join(H.outputs)})")
    scale = np.abs(ref.H).max(axis=2, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        error = np.where(scale > 0, np.abs(H.H - ref.H) / scale, 0.0)
    return error.max(axis=(1, 2))


def couple(model, structure) -> CoupledSystem:
    """The isolator ``model`` standing on ``structure``.

    Parameters
    ----------
    model : hexlin.LinearModel
        From :func:`hexlin.linearize`.
    structure : Structure or path-like
        A structure or a structure TOML file.

    Returns
    -------
    CoupledSystem

    Examples
    --------
    >>> import hexlin, numpy as np
    >>> from hexlin.structure import couple, rigid
    >>> panel = rigid(mass=50.0, inertia=[2.0, 2.0, 3.0], cm=[0.0, 0.0, -0.3])
    >>> T = couple(hexlin.linearize(hexlin.preset("hexapod2")), panel).transfer_matrix(
    ...     [10.0], outputs="structure_acceleration")
    >>> T.H.shape
    (1, 6, 6)
    """
    return CoupledSystem(model, structure)


__all__ = ["COUPLED_INPUTS", "COUPLED_OUTPUTS", "ENERGY_GROUPS", "CoupledModes",
           "CoupledSystem", "Structure", "couple", "oscillatory_poles", "truncation_error"]
