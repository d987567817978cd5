"""Result objects of a microvibration budget, with ``.plot()``, JSON and CSV output."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..conventions import OUTPUTS, magnitude_db
from ..errors import ModelError, shown
from ..results.spectrum import QUANTITIES, Spectrum
from .tables import _db, lines_csv, margins_csv, spectra_csv, summary_csv

#: The note under a summary table on a structure.
IL_NOTE = ("IL vs rigid hard: 20 log10(hard-mounted on rigid ground / isolated on the "
           "structure); hard RMS: on rigid ground")
#: The note under a summary table that shows an infinite dB value.
INF_NOTE = ("inf, -inf: a dB ratio with an exact zero, e.g. margin inf = nothing "
            "transmitted; budget.json holds +-400")

#: The spectra of the six base outputs only (the hard-mounted ones and their ratio).
_BASE_ONLY = ("asd_hard", "insertion_loss_db", "envelope_hard")

#: The keys whose arrays (one value per grid point, or per speed and line) the compact
#: ``budget.json`` keeps in ``budget.npz`` beside it (:func:`split_arrays`).
ARRAY_KEYS = ("frequency_hz", "asd", "asd_hard", "cumulative_rms", "insertion_loss_db",
              "envelope", "envelope_hard", "amplitude", "amplitude_hard", "level", "mask",
              "margin_db")
#: The binary file of the compact ``budget.json``.
ARRAYS_FILE = "budget.npz"


def _is_array(value) -> bool:
    """A non-empty list of numbers or of lists (not a dict, a string or a scalar)."""
    return isinstance(value, list) and bool(value) and not isinstance(value[0], (str, dict))


def split_arrays(document: dict, file: str = ARRAYS_FILE):
    """The compact form of a ``budget.json`` document and the arrays it leaves out.

    Every key stays; the value of an :data:`ARRAY_KEYS` key that is an array (or a
    per-output object of arrays) becomes ``{"npz": NAME, "shape": [...]}``, ``NAME``
    the array's path in the document (``results/0/asd/Fx``) and its key in ``file``.
    The document gets ``"arrays": file``. :func:`read_budget_json` puts them back.

    Parameters
    ----------
    document : dict
        :meth:`Budget.to_dict`.
    file : str
        The name of the ``.npz`` file (beside the JSON file).

    Returns
    -------
    (dict, dict)
        The compact document and ``{NAME: ndarray}``.
    """
    arrays = {}

    def ref(path, value):
        a = np.asarray(value, dtype=float)
        arrays[path] = a
        return {"npz": path, "shape": list(a.shape)}

    def walk(node, path):
        if isinstance(node, list):
            return [walk(v, f"{path}/{i}") for i, v in enumerate(node)]
        if not isinstance(node, dict):
            return node
        out = {}
        for key, value in node.items():
            where = f"{path}/{key}" if path else key
            if key in ARRAY_KEYS and _is_array(value):
                out[key] = ref(where, value)
            elif (key in ARRAY_KEYS and isinstance(value, dict) and value
                  and all(_is_array(v) for v in value.values())):
                out[key] = {name: ref(f"{where}/{name}", v) for name, v in value.items()}
            else:
                out[key] = walk(value, where)
        return out

    compact = walk(document, "")
    compact["arrays"] = file
    return compact, arrays


def read_budget_json(path) -> dict:
    """A ``budget.json`` document with its arrays, compact (``budget.npz`` beside it)
    or full.

    Parameters
    ----------
    path : path-like
        The ``budget.json`` file.

    Returns
    -------
    dict
        The document as :meth:`Budget.to_dict` gives it (arrays as lists).
    """
    import json
    from pathlib import Path

    path = Path(path)
    document = json.loads(path.read_text())
    file = document.pop("arrays", None)
    if file is None:
        return document
    with np.load(path.parent / Path(file).name, allow_pickle=False) as data:
        def walk(node):
            if isinstance(node, list):
                return [walk(v) for v in node]
            if not isinstance(node, dict):
                return node
            if set(node) == {"npz", "shape"}:
                return data[node["npz"]].tolist()
            return {k: walk(v) for k, v in node.items()}
        return walk(document)


def _axes(array, names=OUTPUTS) -> dict:
    """``{Fx: list, ...}`` from an array whose last axis is the outputs ``names``."""
    a = np.asarray(array)
    return {name: np.moveaxis(a, -1, 0)[k].tolist() for k, name in enumerate(names)}


@dataclass(frozen=True)
class WaterfallResult:
    """Transmitted lines of one wheel over its speeds.

    Attributes
    ----------
    source : str
    speeds_rpm : ndarray, shape (n_s,)
    harmonics : ndarray, shape (n_l,)
    components : tuple of str
        Wheel component of each line.
    frequency_hz : ndarray, shape (n_s, n_l)
    amplitude : ndarray, shape (n_s, n_l, n_out)
        Amplitude of each output: base force (N) and moment about G (N m), then on a
        structure its accelerations (m/s^2, rad/s^2).
    hard : ndarray, shape (n_s, n_l, 6)
        Base force and moment with the source hard-mounted (the wrench passed straight
        to G).
    peaks : dict
        Per output: the largest in-band amplitude with its speed, frequency, harmonic,
        component and nearest mode.
    outputs : tuple of str
        Names of the outputs (``Fx ... Mz``, then a structure's outputs).
    line_worst : list of dict or None
        A wheel that is one of the model's rotors: the worst level of each line and
        output over the sweep, located between the samples
        (:func:`hexlin.budget.at_speed.worst_lines`); None otherwise.
    """

    source: str
    speeds_rpm: np.ndarray
    harmonics: np.ndarray
    components: tuple
    frequency_hz: np.ndarray
    amplitude: np.ndarray
    hard: np.ndarray
    peaks: dict
    outputs: tuple = OUTPUTS
    line_worst: list | None = None

    def to_dict(self) -> dict:
        """Plain data for ``budget.json``."""
        data = {"source": self.source, "speeds_rpm": self.speeds_rpm.tolist(),
                "harmonics": self.harmonics.tolist(), "components": list(self.components),
                "frequency_hz": self.frequency_hz.tolist(),
                "amplitude": _axes(self.amplitude, self.outputs),
                "amplitude_hard": _axes(self.hard), "peaks": self.peaks}
        if self.line_worst is not None:
            data["line_worst"] = self.line_worst
        return data

    def plot(self, axis: str = "Fx", ax=None, title: str | None = None):
        """Campbell (waterfall) plot: speed against frequency, colour = level in dB.

        Parameters
        ----------
        axis : str
            Output: base ``Fx`` ... ``Mz`` or a structure's output.
        ax : matplotlib Axes, optional
        title : str, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plot import plot_waterfall
        return plot_waterfall(self, axis=axis, ax=ax, title=title)


@dataclass(frozen=True)
class TonalResult:
    """Transmitted lines of one tonal source.

    Attributes
    ----------
    source : str
    harmonics : ndarray, shape (n_l,)
    frequency_hz : ndarray, shape (n_l,)
    amplitude : ndarray, shape (n_l, n_out)
    hard : ndarray, shape (n_l, 6)
    outputs : tuple of str
        Names of the outputs of ``amplitude``.
    """

    source: str
    harmonics: np.ndarray
    frequency_hz: np.ndarray
    amplitude: np.ndarray
    hard: np.ndarray
    outputs: tuple = OUTPUTS

    def to_dict(self) -> dict:
        """Plain data for ``budget.json``."""
        return {"source": self.source, "harmonics": self.harmonics.tolist(),
                "frequency_hz": self.frequency_hz.tolist(),
                "amplitude": _axes(self.amplitude, self.outputs),
                "amplitude_hard": _axes(self.hard)}


@dataclass(frozen=True)
class BudgetResult:
    """The budget of one model and boundary condition.

    Attributes
    ----------
    label, bc : str
    band_hz : tuple of float
    frequency_hz : ndarray, shape (n_f,)
        The analysis grid (log-spaced over the band).
    natural_frequencies_hz : ndarray
        Of the model (on a structure: the coupled ones, none for an frf structure).
    asd : ndarray, shape (n_f, n_out)
        Broadband ASD of every output (base: N/sqrt(Hz), N m/sqrt(Hz); a structure's
        accelerations: m/s^2/sqrt(Hz), rad/s^2/sqrt(Hz)).
    asd_hard : ndarray, shape (n_f, 6)
        Broadband base ASD with the source hard-mounted.
    csd : ndarray, shape (n_f, n_out, n_out)
        Broadband output CSD ``H S H^H`` (not written to JSON).
    cumulative_rms : ndarray, shape (n_f, n_out)
        Broadband RMS from the band start up to each frequency.
    insertion_loss_db : ndarray, shape (n_f, 6)
        Broadband ``20 log10(ASD_hard / ASD)`` of the base outputs.
    envelope : ndarray, shape (n_f, n_out)
        Largest line amplitude at each grid frequency: every wheel harmonic over its
        speed sweep (interpolated between sweep speeds), and tonal lines in the grid
        bin that holds them.
    envelope_hard : ndarray, shape (n_f, 6)
        The same of the base outputs with the source hard-mounted.
    band_rms, band_rms_broadband, band_rms_lines : dict
        Per output: total, broadband part, line part (N, N m; m/s^2, rad/s^2).
    band_rms_hard : dict
        Per base output: the hard-mounted total.
    insertion_loss_band_db : dict
        ``20 log10(band_rms_hard / band_rms)`` per base output.
    waterfalls : list of WaterfallResult
    tonals : list of TonalResult
    margins : dict
        Per output with a requirement: kind, worst point and margin arrays.
    verdict : str or None
        ``"pass"``, ``"fail"`` or None without a requirement.
    model : dict
        The resolved model as plain data (``Manipulator.to_dict()`` of the analysed
        model: name, payload, reference point, locked motions and every link with its
        boundary condition), the ``model`` key of the result in ``budget.json``.
    outputs : tuple of str
        The outputs, in the order of the last axis of the arrays: ``Fx ... Mz`` (the
        base force and moment about G, on a structure the coupled ``base_Fx ...
        base_Mz``), then a structure's ``structure_acceleration`` signals.
    rigid_base : BudgetResult or None
        On a structure: the same model and sources on rigid ground (the comparison;
        its requirement is the base outputs' part). None on rigid ground.
    base : dict or None
        The structure as plain data (``Structure.to_dict()``), None on rigid ground.
    """

    label: str
    bc: str
    band_hz: tuple
    frequency_hz: np.ndarray
    natural_frequencies_hz: np.ndarray
    asd: np.ndarray
    asd_hard: np.ndarray
    csd: np.ndarray
    cumulative_rms: np.ndarray
    insertion_loss_db: np.ndarray
    envelope: np.ndarray
    envelope_hard: np.ndarray
    band_rms: dict
    band_rms_hard: dict
    band_rms_broadband: dict
    band_rms_lines: dict
    insertion_loss_band_db: dict
    waterfalls: list = field(default_factory=list)
    tonals: list = field(default_factory=list)
    margins: dict = field(default_factory=dict)
    verdict: str | None = None
    model: dict = field(default_factory=dict)
    outputs: tuple = OUTPUTS
    rigid_base: BudgetResult | None = None
    base: dict | None = None

    def to_dict(self) -> dict:
        """Plain data for ``budget.json`` (see the README for the keys)."""
        out = self._fields()
        if self.rigid_base is not None:
            rigid = self.rigid_base._fields()
            del rigid["model"]
            out.update(base=self.base, rigid_base=rigid, change_db=self.change_db)
        return out

    @property
    def change_db(self) -> dict | None:
        """On a structure: ``20 log10(band RMS / rigid-base band RMS)`` per base output
        (dB, > 0: the structure raises the level; +-400 where one of them is zero);
        None on rigid ground."""
        if self.rigid_base is None:
            return None
        out = {}
        for a in OUTPUTS:
            level, rigid = self.band_rms[a], self.rigid_base.band_rms[a]
            ratio = level / rigid if rigid > 0 else (np.inf if level > 0 else 1.0)
            out[a] = float(magnitude_db(ratio, bounded=True))
        return out

    def _fields(self) -> dict:
        return {
            "label": self.label, "bc": self.bc, "band_hz": list(self.band_hz),
            "band_rms": self.band_rms, "band_rms_hard": self.band_rms_hard,
            "band_rms_broadband": self.band_rms_broadband, "band_rms_lines": self.band_rms_lines,
            "insertion_loss_band_db": self.insertion_loss_band_db,
            "natural_frequencies_hz": self.natural_frequencies_hz.tolist(),
            "frequency_hz": self.frequency_hz.tolist(),
            "outputs": list(self.outputs),
            **{quantity: self.spectrum(quantity).axes() for quantity in QUANTITIES},
            "waterfalls": [w.to_dict() for w in self.waterfalls],
            "tonals": [t.to_dict() for t in self.tonals],
            "margins": self.margins, "verdict": self.verdict, "model": self.model,
        }

    def spectrum(self, quantity: str = "asd") -> Spectrum:
        """One of this result's spectra as a :class:`hexlin.results.Spectrum`.

        Parameters
        ----------
        quantity : str
            ``asd``, ``cumulative_rms``, ``envelope`` (every output), ``asd_hard``,
            ``insertion_loss_db`` or ``envelope_hard`` (the six base outputs).

        Returns
        -------
        Spectrum
        """
        if quantity not in QUANTITIES:
            raise ModelError(f"quantity: must be one of {', '.join(QUANTITIES)}, got "
                             f"{shown(quantity)}")
        values = getattr(self, quantity)
        names = OUTPUTS if quantity in _BASE_ONLY else self.outputs
        return Spectrum(self.frequency_hz, values, tuple(names), quantity, self.label)

    def plot(self, kind: str = "spectra", axis: str = "Fx", **kwargs):
        """Figures of this result.

        Parameters
        ----------
        kind : {"spectra", "cumulative", "lines", "waterfall"}
            Broadband ASD (with the hard-mounted one), cumulative RMS, line envelope over
            speed (with amplitude masks), or the first wheel's Campbell plot.
        axis : str
            Output for ``waterfall``.
        **kwargs
            Passed to the plotting function in :mod:`hexlin.budget.plot`.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        hexlin.errors.ModelError
            For a kind the sources leave empty (``spectra`` and ``cumulative`` without a
            broadband source, ``lines`` without wheel or tonal lines, ``waterfall``
            without a wheel), naming the kinds available.
        """
        from . import plot
        plot.check_kind(kind, ("spectra", "cumulative", "lines", "waterfall"),
                        plot.available_kinds(bool(np.any(self.csd)),
                                             bool(self.waterfalls or self.tonals),
                                             bool(self.waterfalls)))
        if kind == "waterfall":
            return self.waterfalls[0].plot(axis=axis, **kwargs)
        return plot.plot_results([self], kind=kind, **kwargs)


@dataclass(frozen=True)
class Budget:
    """Budgets of one or more models / boundary conditions for one set of sources.

    Attributes
    ----------
    results : list of BudgetResult
    sources : list
        The source objects.
    band_hz : tuple of float
    requirement : Requirement or None
    base : dict or None
        The structure the isolators stand on (``Structure.to_dict()``), None on rigid
        ground.
    not_applicable : tuple of str
        Outputs of the requirement that this budget does not have (on rigid ground, the
        masks and limits on a structure's outputs): reported, not judged.
    """

    results: list
    sources: list
    band_hz: tuple
    requirement: object = None
    base: dict | None = None
    not_applicable: tuple = ()

    @property
    def verdict(self) -> dict | None:
        """``{label: "pass"|"fail"}`` per result, or None without a requirement."""
        if self.requirement is None or all(r.verdict is None for r in self.results):
            return None
        return {r.label: r.verdict for r in self.results}

    def to_dict(self) -> dict:
        """The ``budget.json`` document."""
        from .sources import describe_source
        return {
            "band_hz": list(self.band_hz),
            "frequency_hz": self.results[0].frequency_hz.tolist() if self.results else [],
            "outputs": list(self.results[0].outputs if self.results else OUTPUTS),
            "units": {"frequency": "Hz", "force": "N", "moment": "N m",
                      "asd": "N/sqrt(Hz), N m/sqrt(Hz)", "speed": "rpm",
                      "margin": "dB, 20 log10(mask/level)",
                      **({} if self.base is None else
                         {"acceleration": "m/s^2 (rad/s^2 for a rotation), ASD per sqrt(Hz)",
                          "change": "dB, 20 log10(on the structure / on rigid ground)",
                          "insertion_loss": "dB, 20 log10(hard-mounted on rigid ground / "
                                            "isolated on the structure)"})},
            "base": self.base,
            "sources": [describe_source(s) for s in self.sources],
            "requirement": None if self.requirement is None else self.requirement.to_dict(),
            "requirement_not_applicable": list(self.not_applicable),
            "verdict": self.verdict,
            "results": [r.to_dict() for r in self.results],
        }

    def plot(self, kind: str = "spectra", **kwargs):
        """Overlay the results (one subplot per output).

        Parameters
        ----------
        kind : {"spectra", "cumulative", "lines"}
        **kwargs
            Passed to :func:`hexlin.budget.plot.plot_results`.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        hexlin.errors.ModelError
            For a kind the sources leave empty (``spectra`` and ``cumulative`` without a
            broadband source, ``lines`` without wheel or tonal lines), naming the kinds
            available.
        """
        from .plot import available_kinds, check_kind, plot_results
        from .sources import BroadbandSource
        broadband = [isinstance(s, BroadbandSource) for s in self.sources]
        check_kind(kind, ("spectra", "cumulative", "lines"),
                   available_kinds(any(broadband), not all(broadband)))
        return plot_results(self.results, kind=kind, requirement=self.requirement, **kwargs)

    def summary(self) -> str:
        """A plain-text table: band RMS, insertion loss, worst margin per output; on a
        structure also the rigid-base band RMS and the change against it (dB). A dB
        ratio with an exact zero (+-400 in ``budget.json``) is shown as inf / -inf, with a
        note line saying so."""
        lines = []
        infinite = False
        for r in self.results:
            rigid = r.rigid_base
            lines.append(f"{r.label}: band {r.band_hz[0]:g}-{r.band_hz[1]:g} Hz"
                         + (f", verdict {r.verdict}" if r.verdict else "")
                         + (f" (rigid base: {rigid.verdict})" if rigid is not None
                            and rigid.verdict else ""))
            width = max(4, *(len(a) for a in r.outputs))
            compare = (f" {'rigid base':>11} {'change dB':>9}" if rigid is not None else "")
            il = "IL vs rigid hard" if rigid is not None else "IL (dB)"
            lines.append(f"  {'axis':<{width}} {'band RMS':>11}{compare} {'hard RMS':>11} "
                         f"{il:>8} {'margin (dB)':>11}")
            ilw = len(il) if rigid is not None else 8
            for axis in r.outputs:
                m = r.margins.get(axis, {}).get("worst_margin_db")
                shown_db = [] if m is None else [_db(m)]
                mtext = f"{_db(m):11.2f}" if m is not None else f"{'-':>11}"
                base = axis in OUTPUTS
                text = f"  {axis:<{width}} {r.band_rms[axis]:11.4g}"
                if rigid is not None and base:
                    shown_db.append(_db(r.change_db[axis]))
                    text += f" {rigid.band_rms[axis]:11.4g} {shown_db[-1]:9.2f}"
                elif rigid is not None:
                    text += f" {'-':>11} {'-':>9}"
                if base:
                    shown_db.append(_db(r.insertion_loss_band_db[axis]))
                    text += f" {r.band_rms_hard[axis]:11.4g} {shown_db[-1]:{ilw}.2f} {mtext}"
                else:
                    text += f" {'-':>11} {'-':>{ilw}} {mtext}"
                infinite = infinite or any(np.isinf(shown_db))
                lines.append(text)
        if any(r.rigid_base is not None for r in self.results):
            lines.append(f"  ({IL_NOTE})")
        if infinite:
            lines.append(f"  ({INF_NOTE})")
        if self.not_applicable:
            lines.append(f"  (requirement on {', '.join(self.not_applicable)}: not applicable "
                         "here, these outputs exist only on a structure (--base))")
        return "\n".join(lines)

    def to_dataframe(self):
        """The budget as a table: one row per result, output and base (pandas).

        Columns ``label``, ``bc``, ``base`` (``"structure"`` or ``"rigid"``: on a
        structure each result has its rigid-base comparison as rows too), ``output``,
        ``band_rms``, ``band_rms_broadband``, ``band_rms_lines``, ``band_rms_hard`` and
        ``insertion_loss_band_db`` (base outputs only, NaN otherwise),
        ``worst_margin_db`` (NaN where the requirement does not judge the output) and
        ``pass`` (None there).

        Returns
        -------
        pandas.DataFrame
        """
        from ..results.frames import optional_module
        pandas = optional_module("pandas", "Budget.to_dataframe")
        rows = []
        for r in self.results:
            for result, base in ((r, "structure" if r.rigid_base is not None else "rigid"),
                                 (r.rigid_base, "rigid")):
                if result is None:
                    continue
                for axis in result.outputs:
                    entry = result.margins.get(axis, {})
                    margin = entry.get("worst_margin_db")
                    rows.append({
                        "label": r.label, "bc": r.bc, "base": base, "output": axis,
                        "band_rms": result.band_rms[axis],
                        "band_rms_broadband": result.band_rms_broadband[axis],
                        "band_rms_lines": result.band_rms_lines[axis],
                        "band_rms_hard": result.band_rms_hard.get(axis, np.nan),
                        "insertion_loss_band_db": result.insertion_loss_band_db.get(
                            axis, np.nan),
                        "worst_margin_db": np.nan if margin is None else margin,
                        "pass": entry.get("pass")})
        return pandas.DataFrame(rows)

    def csv_tables(self) -> dict:
        """CSV texts: ``budget_spectra.csv``, ``budget_lines.csv``, ``budget_summary.csv``
        and (with a requirement) ``budget_margins.csv``; dB cells with an exact zero in
        the ratio read ``inf`` / ``-inf``, and the summary has a pass/fail per axis
        (``axis_verdict``) beside the result's ``verdict``."""
        tables = {"budget_spectra.csv": spectra_csv(self.results),
                  "budget_lines.csv": lines_csv(self.results),
                  "budget_summary.csv": summary_csv(self.results)}
        if self.requirement is not None:
            tables["budget_margins.csv"] = margins_csv(self.results)
        return tables
