"""The modes of a coupled system and where their energy is (payload, links, structure).

:func:`coupled_modes` pairs each oscillatory pole of a
:class:`~hexlin.engines.coupled.CoupledSystem` with its damped mode shape (the quadratic
pencil of the assembly) and splits the shape's energies by group; :class:`CoupledModes`
holds the result, :class:`PoleModes` the poles alone (frequency and damping ratio, for
the tables and the nearest-mode look-ups of the budget).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelError

#: A pole and its mode shape's eigenvalue (two realisations) agree to this (relative;
#: a residual's stiff kHz modes differ by 1e-6 between the two descriptor pencils).
MODE_MATCH_RTOL = 1e-4
#: The coupled M, C, K must be symmetric to this (relative) to give energies.
SYMMETRY_RTOL = 1e-8
#: The groups of a coupled mode's energy split (rows of :class:`CoupledModes`).
ENERGY_GROUPS = ("payload", "links", "structure")


@dataclass(frozen=True)
class CoupledModes:
    """Modes of an isolator on a structure, with the split of their energy.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n,)
        Natural frequencies ``|lambda| / 2 pi`` (Hz), as
        :meth:`~hexlin.engines.coupled.CoupledSystem.natural_frequencies` (rigid-body
        modes left out).
    damping_ratios : ndarray, shape (n,)
        ``-Re lambda / |lambda|``, as
        :meth:`~hexlin.engines.coupled.CoupledSystem.damping_ratios`.
    kinetic, strain, dissipation : ndarray, shape (3, n)
        Share of each group (rows: :data:`ENERGY_GROUPS`, payload, links, structure) in
        each mode's kinetic energy, strain (potential) energy and energy dissipated per
        cycle (columns sum to 1; the payload, a rigid body, has no strain and no
        dissipation; a column of an undamped mode's dissipation is 0).
    group_damping_ratios : ndarray, shape (3, n)
        Each group's own damping ratio in each mode, from its energies alone:
        ``zeta_g = omega phi^H C_g phi / (2 phi^H K_g phi)`` (NaN for a group without
        strain, the payload), so that ``damping_ratios = sum_g strain_g zeta_g``
        (see :meth:`~hexlin.engines.coupled.CoupledSystem.modes`).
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



@dataclass(frozen=True)
class PoleModes:
    """The oscillatory poles of a coupled system as a light mode table: frequency and
    damping ratio, sorted by frequency, without shapes or energies (one eigenvalue solve;
    :meth:`hexlin.engines.coupled.CoupledSystem.pole_modes`).

    Attributes
    ----------
    frequencies_hz : ndarray
        ``|lambda| / 2 pi`` (Hz), sorted.
    damping : ndarray
        ``-Re lambda / |lambda|``, in that order.
    """

    frequencies_hz: np.ndarray
    damping: np.ndarray

    @classmethod
    def of(cls, poles) -> PoleModes:
        """The table of the oscillatory poles ``poles`` (imaginary part > 0, any order).

        Parameters
        ----------
        poles : array_like, complex

        Returns
        -------
        PoleModes
        """
        poles = np.asarray(poles, complex)
        frequencies, damping = np.abs(poles) / (2 * np.pi), -poles.real / np.abs(poles)
        order = np.argsort(frequencies, kind="stable")
        return cls(np.asarray(frequencies, float)[order], np.asarray(damping, float)[order])

    def describe(self, j: int) -> str:
        """Words for mode ``j`` (0-based): a coupled mode and its damping ratio.

        Parameters
        ----------
        j : int

        Returns
        -------
        str
        """
        return f"coupled mode (isolator on the structure), damping ratio {self.damping[j]:.3g}"


def coupled_modes(system) -> CoupledModes:
    """The coupled modes and where their energy is: payload, links, structure.

    Each oscillatory pole of :meth:`CoupledSystem.natural_frequencies` (same order, same rigid-body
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

    Parameters
    ----------
    system : CoupledSystem
        The isolator on a structure with matrices or modes.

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

    if system.structure.kind == "frf":
        raise ModelError("structure.kind: an frf structure has no modes (no poles); give "
                         "matrices or modal data")
    iso, st = system._isolator_blocks(), system._structure_blocks()
    K, C, M = (a + b for a, b in zip(iso, st))
    for X, name in ((K, "K"), (C, "C"), (M, "M")):
        skew = np.abs(X - X.T).max()
        if skew > SYMMETRY_RTOL * np.abs(X).max():
            raise ModelError(f"modes: the coupled {name} is not symmetric (largest "
                             f"|{name} - {name}^T| {skew:.1e} against {np.abs(X).max():.1e}): "
                             "its quadratic forms are not energies")
    n, N = system.model.n, len(K)
    payload = system.model.manipulator.payload
    S = system.model._groups["payload_motion"][0]  # payload CM motion from q
    Mp = np.zeros((N, N))
    Mp[:n, :n] = S.T @ scipy.linalg.block_diag(payload.mass * np.eye(3),
                                               payload.inertia_space) @ S
    zero = np.zeros((N, N))
    groups = {"kinetic": (Mp, iso[2] - Mp, st[2]), "strain": (zero, iso[0], st[0]),
              "dissipation": (zero, iso[1], st[1])}
    lam, phi = system._quadratic_modes(K, C, M)
    poles = system._oscillatory()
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
                        coordinates=tuple(system.model.coordinates) + tuple(
                            f"structure_q{i}" for i in range(N - n)),
                        label=f"{system.model.manipulator.name} on {system.structure.name}")


__all__ = ["ENERGY_GROUPS", "CoupledModes", "PoleModes", "coupled_modes"]
