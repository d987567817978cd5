"""Requirement masks on the transmitted base force and moment (a TOML file).

.. code-block:: toml

   name = "instrument interface"    # optional label
   [masks.Fx]                       # any of Fx, Fy, Fz, Mx, My, Mz (base, space frame, about G)
                                    # or, on a structure (--base), one of its outputs,
                                    # e.g. structure_instrument_z_acceleration (m/s^2)
   kind = "amplitude"               # "amplitude" (N or N m, against every line) or
                                    # "asd" (N/sqrt(Hz) or N m/sqrt(Hz), against the
                                    # broadband ASD)
   points = [[1.0, 0.05], [1000.0, 0.05]]   # [frequency_hz, level], log-log between points
   [band_rms]                       # optional limits on the band RMS (N, N m)
   Fz = 0.01

A mask must cover the analysis band; the margin is ``20 log10(mask / level)`` dB. On a
structure, masks and limits on its outputs are in their units (m/s^2, m/s^2/sqrt(Hz);
rad for rotations).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..description.validate import known_keys, number
from ..errors import ModelError
from ..io.toml import read_toml
from ..conventions import OUTPUTS

from .statistics import MASK_KINDS



@dataclass(frozen=True)
class Mask:
    """A level against frequency for one output.

    Attributes
    ----------
    axis : str
        One of ``Fx, Fy, Fz, Mx, My, Mz`` or, on a structure, one of its outputs
        (``structure_<name>_acceleration``).
    kind : str
        ``amplitude`` or ``asd``.
    points : ndarray, shape (n, 2)
        Increasing frequencies (Hz) and levels > 0.
    """

    axis: str
    kind: str
    points: np.ndarray

    def level(self, frequency_hz) -> np.ndarray:
        """The mask interpolated log-log at ``frequency_hz`` (inside its range).

        Parameters
        ----------
        frequency_hz : array_like
        """
        from .statistics import mask_level
        return mask_level(self.points, frequency_hz, where=f"requirement.masks.{self.axis}")


@dataclass(frozen=True)
class Requirement:
    """Masks per output and optional band-RMS limits.

    Attributes
    ----------
    name : str
    masks : dict
        ``{axis: Mask}``.
    band_rms : dict
        ``{axis: limit}`` in N or N m (a structure's outputs: m/s^2 or rad/s^2).
    """

    name: str = "requirement"
    masks: dict = field(default_factory=dict)
    band_rms: dict = field(default_factory=dict)

    def check_band(self, band_hz) -> None:
        """Raise a ModelError naming the first mask that does not cover ``band_hz``.

        Parameters
        ----------
        band_hz : (float, float)
        """
        lo, hi = band_hz
        for axis, mask in self.masks.items():
            f0, f1 = mask.points[0, 0], mask.points[-1, 0]
            if f0 > lo * (1 + 1e-12) or f1 < hi * (1 - 1e-12):
                raise ModelError(f"requirement.masks.{axis}.points: the mask covers {f0:g} to "
                                 f"{f1:g} Hz but the band is {lo:g} to {hi:g} Hz; extend it "
                                 "to cover the band (or narrow --band)")

    def check_outputs(self, outputs) -> None:
        """Raise a ModelError naming the first mask or limit on an output not in ``outputs``.

        Parameters
        ----------
        outputs : sequence of str or None
            The outputs of the budget (``Fx ... Mz``, and a structure's outputs); None:
            ``Fx ... Mz`` or any structure output name (``structure_...``).
        """
        _known_outputs(self.masks, outputs, "requirement.masks")
        _known_outputs(self.band_rms, outputs, "requirement.band_rms")

    def not_applicable(self, outputs) -> tuple:
        """The outputs with a mask or limit that are not among ``outputs``, in file order.

        Parameters
        ----------
        outputs : sequence of str

        Returns
        -------
        tuple of str
        """
        names = dict.fromkeys([*self.masks, *self.band_rms])
        return tuple(a for a in names if a not in outputs)

    def restricted(self, outputs):
        """The masks and limits on ``outputs`` only (None if none is left).

        Parameters
        ----------
        outputs : sequence of str

        Returns
        -------
        Requirement or None
        """
        masks = {a: m for a, m in self.masks.items() if a in outputs}
        limits = {a: v for a, v in self.band_rms.items() if a in outputs}
        if not masks and not limits:
            return None
        return Requirement(name=self.name, masks=masks, band_rms=limits)

    def to_dict(self) -> dict:
        """The requirement as plain data (as in the TOML file)."""
        return {"name": self.name,
                "masks": {a: {"kind": m.kind, "points": m.points.tolist()}
                          for a, m in self.masks.items()},
                "band_rms": dict(self.band_rms)}


def _known_outputs(table, outputs, where: str) -> None:
    """Names in a ``masks`` or ``band_rms`` table must be outputs (one line otherwise)."""
    if outputs is not None:
        known_keys(table, outputs, where, what="output")
        return
    base = [k for k in table if not str(k).startswith("structure_")]
    known_keys(dict.fromkeys(base), OUTPUTS, where, what="output",
               listed=", ".join(OUTPUTS) + " or, on a structure, its outputs "
               "(structure_<name>_acceleration)")


def requirement_from_dict(data, name: str = "requirement", outputs=None) -> Requirement:
    """Build a Requirement from the parsed TOML structure (see the module docstring).

    Parameters
    ----------
    data : mapping
    name : str
        Label used when ``data`` has no ``name``.
    outputs : sequence of str, optional
        The valid output names (``Fx ... Mz`` and a structure's outputs, see
        :func:`hexlin.budget.core.on_structure`); default ``Fx ... Mz`` and any name
        starting with ``structure_`` (checked against the structure when the budget
        runs, :meth:`Requirement.check_outputs`).

    Returns
    -------
    Requirement
    """
    if not isinstance(data, dict):
        raise ModelError(f"requirement: must be a table, got {data!r:.60}")
    known_keys(data, ("name", "masks", "band_rms"), "requirement")
    label = data.get("name", name)
    if not isinstance(label, str):
        raise ModelError(f"requirement.name: must be a string, got {label!r:.60}")
    masks_data = data.get("masks", {})
    if not isinstance(masks_data, dict):
        raise ModelError(f"requirement.masks: must be a table of axes, got {masks_data!r:.60}")
    _known_outputs(masks_data, outputs, "requirement.masks")
    masks = {}
    for axis, spec in masks_data.items():
        where = f"requirement.masks.{axis}"
        if not isinstance(spec, dict):
            raise ModelError(f"{where}: must be a table with kind and points, got {spec!r:.60}")
        known_keys(spec, ("kind", "points"), where)
        kind = spec.get("kind")
        if not isinstance(kind, str) or kind not in MASK_KINDS:
            raise ModelError(f"{where}.kind: must be one of {', '.join(MASK_KINDS)}, got "
                             f"{kind!r:.60}")
        pts = spec.get("points")
        if not isinstance(pts, list) or len(pts) < 2:
            raise ModelError(f"{where}.points: must be a list of at least 2 [frequency_hz, "
                             f"level] pairs, got {pts!r:.60}")
        rows = []
        for j, p in enumerate(pts):
            if not isinstance(p, list) or len(p) != 2:
                raise ModelError(f"{where}.points[{j}]: must be [frequency_hz, level], got "
                                 f"{p!r:.60}")
            rows.append((number(p[0], f"{where}.points[{j}][0]", strict=True),
                         number(p[1], f"{where}.points[{j}][1]", strict=True)))
        arr = np.array(rows)
        if not np.all(np.diff(arr[:, 0]) > 0):
            raise ModelError(f"{where}.points: frequencies must increase")
        masks[axis] = Mask(axis=axis, kind=kind, points=arr)
    limits_data = data.get("band_rms", {})
    if not isinstance(limits_data, dict):
        raise ModelError(f"requirement.band_rms: must be a table of axes, got {limits_data!r:.60}")
    _known_outputs(limits_data, outputs, "requirement.band_rms")
    limits = {a: number(v, f"requirement.band_rms.{a}", strict=True)
              for a, v in limits_data.items()}
    if not masks and not limits:
        raise ModelError("requirement: no masks and no band_rms limits; give [masks.<axis>] "
                         "or [band_rms]")
    return Requirement(name=label, masks=masks, band_rms=limits)


def load_requirement(path, outputs=None) -> Requirement:
    """Read a requirement TOML file.

    Parameters
    ----------
    path : path-like
    outputs : sequence of str, optional
        The valid output names (see :func:`requirement_from_dict`).

    Returns
    -------
    Requirement
    """
    path = Path(os.fspath(path))
    data = read_toml(path, "requirement")
    return requirement_from_dict(data, name=path.stem, outputs=outputs)
