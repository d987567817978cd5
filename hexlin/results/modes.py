"""Modes as a result: frequencies, shapes, energy shares and their words."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import MOTIONS

_MOTION_WORDS = {"x": "translation along x", "y": "translation along y",
                 "z": "translation along z", "rx": "rotation about x",
                 "ry": "rotation about y", "rz": "rotation about z"}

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

    def to_dict(self) -> dict:
        """The modes as JSON-ready lists.

        Keys ``frequencies_hz``, ``coordinates`` (``x ... rz``), ``shapes`` and
        ``energy`` (``[6][n]``, ``energy`` null when there is none), ``label``;
        :meth:`from_dict` gives back these modes bit for bit.

        Returns
        -------
        dict
        """
        return {"frequencies_hz": np.asarray(self.frequencies_hz, float).tolist(),
                "coordinates": list(MOTIONS),
                "shapes": np.asarray(self.shapes, float).tolist(),
                "energy": None if self.energy is None else
                np.asarray(self.energy, float).tolist(),
                "label": self.label}

    @classmethod
    def from_dict(cls, data) -> Modes:
        """Modes from :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            Keys ``frequencies_hz`` and ``shapes`` (``[6][n]``), optionally ``energy``
            (``[6][n]`` or null) and ``label``.

        Returns
        -------
        Modes
        """
        from ..errors import ModelError

        missing = [k for k in ("frequencies_hz", "shapes") if k not in data]
        if missing:
            raise ModelError(f"modes: missing key {missing[0]!r} (need frequencies_hz, "
                             "shapes)")
        coordinates = tuple(data.get("coordinates", MOTIONS))
        if coordinates != MOTIONS:
            raise ModelError(f"modes.coordinates: must be {', '.join(MOTIONS)}, got "
                             f"{', '.join(map(str, coordinates))}")

        def array(key):
            try:
                a = np.asarray(data[key], dtype=float)
            except (TypeError, ValueError):
                raise ModelError(f"modes.{key}: must be numbers") from None
            if not np.all(np.isfinite(a)):
                raise ModelError(f"modes.{key}: must be finite numbers")
            return a

        f = array("frequencies_hz")
        shapes = array("shapes")
        energy = None if data.get("energy") is None else array("energy")
        for key, a in (("shapes", shapes), ("energy", energy)):
            if a is not None and a.shape != (len(MOTIONS), len(f)):
                raise ModelError(f"modes.{key}: has shape {a.shape}, expected "
                                 f"[6, n_modes] = {(len(MOTIONS), len(f))}")
        return cls(frequencies_hz=f, shapes=shapes, label=str(data.get("label", "")),
                   energy=energy)

    def to_dataframe(self):
        """The modes as a table: one row per mode (pandas).

        Columns ``mode`` (1-based), ``frequency_hz``, ``motion`` (:meth:`describe`), the
        shape ``x ... rz`` and, with energy shares, ``energy_x ... energy_rz``.

        Returns
        -------
        pandas.DataFrame
        """
        from .frames import optional_module
        pandas = optional_module("pandas", "Modes.to_dataframe")
        n = len(self.frequencies_hz)
        table = {"mode": np.arange(1, n + 1), "frequency_hz": np.asarray(self.frequencies_hz),
                 "motion": [self.describe(j) for j in range(n)]}
        table.update({c: self.shapes[i] for i, c in enumerate(MOTIONS)})
        if self.energy is not None:
            table.update({f"energy_{c}": self.energy[i] for i, c in enumerate(MOTIONS)})
        return pandas.DataFrame(table)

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



