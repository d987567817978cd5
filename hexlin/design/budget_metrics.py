"""Budget metrics of design studies: the margins of each design against a requirement.

A study file's ``[budget]`` table (``sources``, ``requirement``, optional ``base``,
``band_hz``, ``points``) adds, for every design, the columns

``margin_db``
    The worst margin (dB, >= 0 passes) over every mask and band-RMS limit of the
    requirement that applies (on rigid ground a structure output's mask does not).
``margin_<output>_db``
    The worst margin of each output the requirement judges (its mask and its band-RMS
    limit, whichever is worse).
``band_rms_<output>``
    The band RMS of each output: broadband and the worst speed's lines, over
    ``band_hz`` (N, N m; on a structure also its accelerations, m/s^2).
``verdict``
    ``"pass"`` or ``"fail"`` (a string column).

Each design's numbers are those of :func:`hexlin.budget.budget` run on that design alone
(on the same structure, with the same grid rules): the spectra, the waterfalls and the
margins are computed by the budget's own code (:func:`hexlin.budget.core.analyse`), so
the two agree to round-off. What is shared across the designs of a chunk is everything
that does not depend on the isolator: the sources, the requirement and the structure
(read and checked once), its modal data coupled to each design as it is.

The designs are not batched through one interface-size solve per frequency: the
frequencies a design's margins need are its own (its wheel sweep and the crossings of its
own coupled modes, and the grid points about them, which ``budget()`` on that design
alone takes), and on them the coupled modal form of each design (one eigendecomposition,
then the lines projected on its poles) is far cheaper than any solve per frequency.
Measured on the 60-mode example panel (per-joint interface, 36 rows plus 3 outputs):
each design's coupled H at its 15,600 in-band line frequencies costs 5.7-6.9 s CPU by
the solve batched over frequency at the interface and output rows, 0.2 s by its modal
form (25-34x in two runs; ``benchmarks/bench_design_budget.py``). Designs on one grid
could share only the structure's receptance at the rows, about a tenth of the solve's
time.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
from pathlib import Path

import numpy as np

from ..conventions import OUTPUTS
from ..errors import ModelError, shown, shown_path

#: Keys of a study's ``[budget]`` table.
BUDGET_KEYS = ("sources", "requirement", "base", "band_hz", "points")
#: The string column of the verdict.
VERDICT = "verdict"


@dataclasses.dataclass(frozen=True)
class BudgetOptions:
    """The budget a study judges its designs by (picklable, sent to workers).

    Attributes
    ----------
    sources : tuple
        Source objects (:mod:`hexlin.budget.sources`).
    requirement : Requirement
        Masks and band-RMS limits; on rigid ground restricted to the base outputs.
    base : Structure or FRFStructure or None
        The structure the designs stand on (None: rigid ground).
    band_hz : (float, float)
        Band of the RMS values and of the analysis grid (Hz).
    points : int
        Log-spaced grid points over the band (on a structure, points about every coupled
        mode are added as :func:`hexlin.budget.budget` does).
    outputs : tuple of str
        The outputs (``Fx ... Mz``, then a structure's accelerations).
    judged : tuple of str
        The outputs the requirement judges (a ``margin_<output>_db`` column each).
    digest : str
        SHA-256 of what the numbers depend on (the files' bytes, band, points): part of
        the study's fingerprint for ``--resume``.
    resonance_speeds : bool
        Add the resonance crossings to each wheel's sweep (as the budget does).
    """

    sources: tuple
    requirement: object
    base: object
    band_hz: tuple
    points: int
    outputs: tuple
    judged: tuple
    digest: str
    resonance_speeds: bool = True

    @property
    def columns(self) -> tuple:
        """The numeric metric columns, in table order (the verdict is separate)."""
        return (("margin_db",) + tuple(f"margin_{o}_db" for o in self.judged)
                + tuple(f"band_rms_{o}" for o in self.outputs))

    @property
    def all_columns(self) -> tuple:
        """:attr:`columns` and the verdict."""
        return self.columns + (VERDICT,)


def _digest(parts) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part if isinstance(part, bytes) else repr(part).encode())
        h.update(b"\0")
    return h.hexdigest()


def _arrays_bytes(value) -> bytes:
    """The bytes of every array (and the repr of every other field) of a structure."""
    out = []
    for name in sorted(getattr(value, "__dataclass_fields__", {})) or sorted(vars(value)):
        item = getattr(value, name)
        if isinstance(item, dict):
            item = {k: (np.asarray(v).tobytes() if isinstance(v, np.ndarray) else v)
                    for k, v in item.items()}
        out.append(np.ascontiguousarray(item).tobytes() if isinstance(item, np.ndarray)
                   else repr(item).encode())
    return b"\0".join(out)


def budget_options(sources, requirement, base=None, band_hz=None, points=None,
                   model=None, resonance_speeds: bool = True) -> BudgetOptions:
    """Validate what a study's budget metrics need into :class:`BudgetOptions`.

    Parameters
    ----------
    sources : path-like or list of sources
        A sources TOML file or source objects.
    requirement : path-like, dict or Requirement
        The requirement (masks, band-RMS limits).
    base : Structure, FRFStructure or path-like, optional
        The structure the designs stand on; None: rigid ground.
    band_hz : (float, float), optional
        Default that of :func:`hexlin.budget.budget` (1 to 1000 Hz).
    points : int, optional
        Log-spaced grid points (default the budget's).
    model : Manipulator or LinearModel, optional
        A model of the study (its start), to name a structure's outputs; default Hexapod 2.
    resonance_speeds : bool
        As :func:`hexlin.budget.budget`.

    Returns
    -------
    BudgetOptions
    """
    from ..budget import core, spectra
    from ..budget.defaults import DEFAULT_BAND_HZ, DEFAULT_POINTS

    band = spectra.check_band(DEFAULT_BAND_HZ if band_hz is None else band_hz, "band_hz")
    points = DEFAULT_POINTS if points is None else points
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise ModelError(f"points: must be an integer >= 2, got {shown(points)}")
    parts = [band, int(points), bool(resonance_speeds)]
    for value in (sources, requirement, base):
        if isinstance(value, (str, os.PathLike)):
            parts.append(Path(value).read_bytes() if Path(value).is_file() else str(value))
        else:
            parts.append(repr(getattr(value, "to_dict", lambda v=value: v)()))
    srcs = tuple(core._sources(sources))
    structure, outputs = None, tuple(OUTPUTS)
    if base is not None:
        from ..engines import LinearModel, linearize
        from ..structure import load_structure

        structure = load_structure(base)
        parts.append(_arrays_bytes(structure))  # what a structure file's npz holds too
        if model is None:
            from ..description.geometry import preset

            model = preset("hexapod2")
        lm = model if isinstance(model, LinearModel) else linearize(model)
        plant = core.on_structure(lm, structure)
        core.check_band(plant, band)
        outputs = core.at_speed.output_names(plant)
    req = core._requirement(requirement, None if structure is None else outputs)
    if req is None:
        raise ModelError("requirement: a study's budget metrics need a requirement file")
    req.check_band(band)
    if structure is None:
        req = req.restricted(OUTPUTS)
    judged = tuple(o for o in outputs if o in req.masks or o in req.band_rms)
    if not judged:
        raise ModelError("requirement: judges none of the outputs "
                         f"({', '.join(outputs)}); on rigid ground a structure output's "
                         "mask does not apply: give [budget] base")
    return BudgetOptions(sources=srcs, requirement=req, base=structure, band_hz=band,
                         points=int(points), outputs=tuple(outputs), judged=judged,
                         digest=_digest(parts), resonance_speeds=bool(resonance_speeds))


def budget_table(table, folder, model=None) -> BudgetOptions:
    """The ``[budget]`` table of a study file as :class:`BudgetOptions`.

    Parameters
    ----------
    table : dict
        ``sources`` and ``requirement`` (file paths, relative to the study file),
        optional ``base`` (a structure file), ``band_hz = [fmin, fmax]`` and ``points``.
    folder : path-like
        The study file's folder.
    model : Manipulator, optional
        The study's starting model.

    Returns
    -------
    BudgetOptions
    """
    if not isinstance(table, dict):
        raise ModelError(f"budget: must be a table, got {shown(table)}")
    unknown = sorted(set(table) - set(BUDGET_KEYS))
    if unknown:
        raise ModelError(f"budget.{unknown[0]}: unknown key; valid: {', '.join(BUDGET_KEYS)}")
    files = {}
    for key in ("sources", "requirement", "base"):
        value = table.get(key)
        if value is None:
            if key != "base":
                raise ModelError(f"budget.{key}: missing (a {key} file)")
            continue
        if not isinstance(value, str) or not value:
            raise ModelError(f"budget.{key}: must be a file path, got {shown(value)}")
        if key == "sources" and value.startswith("example:"):
            from ..budget import example_path

            files[key] = example_path(value.split(":", 1)[1])
            continue
        path = Path(value) if os.path.isabs(value) else Path(folder) / value
        if not path.is_file():
            raise ModelError(f"budget.{key}: no such file {shown_path(path)}")
        files[key] = path
    band = table.get("band_hz")
    if band is not None and not (isinstance(band, list) and len(band) == 2):
        raise ModelError(f"budget.band_hz: must be [fmin, fmax] in Hz, got {shown(band)}")
    try:
        return budget_options(files["sources"], files["requirement"], files.get("base"),
                              band, table.get("points"), model=model)
    except ModelError as error:
        raise ModelError(f"budget.{error}") from None


def design_budget(model, options: BudgetOptions):
    """The budget of one design, as :func:`hexlin.budget.budget` computes it on that
    design alone (without the rigid-base comparison on a structure, and with only what
    its margins read: :func:`hexlin.budget.core.analyse`'s ``details=False``).

    Parameters
    ----------
    model : LinearModel
    options : BudgetOptions

    Returns
    -------
    hexlin.budget.BudgetResult
    """
    from ..budget import core

    band = options.band_hz
    if options.base is None:
        grid = core.frequency_grid(band, options.points)
        return core.analyse(model, list(options.sources), grid, band, options.requirement,
                            resonance_speeds=options.resonance_speeds, details=False)
    plant = core.on_structure(model, options.base)
    grid = core.structure_grid([plant], band, options.points)
    return core.analyse(model, list(options.sources), grid, band, options.requirement,
                        resonance_speeds=options.resonance_speeds, base=plant,
                        rigid_base=False, details=False)


def margin_columns(result, options: BudgetOptions) -> dict:
    """The study's columns of one budget result (floats, and the verdict string).

    ``margin_db`` is the smallest ``worst_margin_db`` of the result's margins (each
    output's worst over its mask and band-RMS limit): the budget's own numbers.

    Parameters
    ----------
    result : BudgetResult
    options : BudgetOptions

    Returns
    -------
    dict
    """
    cols = {}
    worst = []
    for o in options.judged:
        entry = result.margins.get(o, {})
        value = entry.get("worst_margin_db")
        value = math.nan if value is None else float(value)
        cols[f"margin_{o}_db"] = value
        if not math.isnan(value):
            worst.append(value)
    cols["margin_db"] = min(worst) if worst else math.nan
    for o in options.outputs:
        cols[f"band_rms_{o}"] = float(result.band_rms[o])
    cols[VERDICT] = result.verdict or ""
    return cols


def compute(models, options: BudgetOptions, valid=None) -> dict:
    """The budget columns of a chunk of designs.

    Parameters
    ----------
    models : sequence of LinearModel or None
        One model per design (None: an invalid design, NaN and "" in its row).
    options : BudgetOptions
    valid : ndarray of bool, optional
        Rows to evaluate (default those with a model).

    Returns
    -------
    dict
        Column name -> ndarray (N,) (``verdict``: an object array of strings); a design
        whose budget cannot be computed has NaN and its ``reason`` in the key
        ``"_reason"``.
    """
    N = len(models)
    out = {c: np.full(N, np.nan) for c in options.columns}
    out[VERDICT] = np.full(N, "", dtype=object)
    out["_reason"] = np.full(N, "", dtype=object)
    for i, model in enumerate(models):
        if model is None or (valid is not None and not valid[i]):
            continue
        try:
            cols = margin_columns(design_budget(model, options), options)
        except ModelError as error:
            out["_reason"][i] = f"budget: {error}"
            continue
        for name, value in cols.items():
            out[name][i] = value
    return out


__all__ = ["BUDGET_KEYS", "BudgetOptions", "budget_options", "budget_table", "compute",
           "design_budget", "margin_columns"]
