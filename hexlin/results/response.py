"""A transfer matrix on a frequency grid, with the names of its signals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import INPUTS, OUTPUTS, magnitude_db
from ..errors import ModelError, shown


@dataclass(frozen=True)
class FrequencyResponse:
    """A transfer matrix on a frequency grid, with the names of its signals.

    Array layout (one convention everywhere, ``bode.json`` included):
    ``H[k, i, j]`` is output ``i`` per unit input ``j`` at ``frequency_hz[k]``, shape
    ``[n_f, n_out, n_in]``; JSON nests it as ``[n_out][n_in][n_f]``.

    Entries are addressed by their signals' names, output then input:
    ``fr["base_Fz", "payload_Fz"]`` is a smaller response (indexing always gives one),
    ``fr.response("base_Fz", "payload_Fz")`` that entry's complex values over frequency.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_f,)
    H : ndarray, shape (n_f, n_out, n_in), complex
        Default: rows base Fx, Fy, Fz, Mx, My, Mz (space frame, moments about G);
        columns payload Fx, Fy, Fz, Tx, Ty, Tz (body frame). ``H[:, i-1, j-1]`` is the
        paper's H_ij.
    links : ndarray, shape (n_f, n_links, 6, n_in), complex, or None
        Per link: base force (3 rows) and base-joint reaction couple (3 rows).
    label : str
    inputs, outputs : tuple of str
        Signal names of the columns and rows (``payload_Fx``, ``base_Fz``, ...).
    coherence : ndarray, shape (n_f, n_out, n_in), or None
        Of a measured response: the ordinary coherence of each entry (0-1).
    """

    frequency_hz: np.ndarray
    H: np.ndarray
    links: np.ndarray | None = None
    label: str = ""
    inputs: tuple = tuple(f"payload_{c}" for c in INPUTS)
    outputs: tuple = tuple(f"base_{c}" for c in OUTPUTS)
    coherence: np.ndarray | None = None

    def __sub__(self, other: FrequencyResponse) -> FrequencyResponse:
        """The difference of two responses on the same grid and signals (test - model).

        Parameters
        ----------
        other : FrequencyResponse

        Returns
        -------
        FrequencyResponse
        """
        if not isinstance(other, FrequencyResponse):
            return NotImplemented
        if (self.inputs, self.outputs) != (other.inputs, other.outputs):
            raise ModelError("responses: their signals differ; subtract responses of the "
                             "same inputs and outputs")
        if self.frequency_hz.shape != other.frequency_hz.shape or not np.allclose(
                self.frequency_hz, other.frequency_hz, rtol=1e-12, atol=0):
            raise ModelError("responses: their frequency grids differ")
        return FrequencyResponse(self.frequency_hz, self.H - other.H,
                                 label=f"{self.label} - {other.label}", inputs=self.inputs,
                                 outputs=self.outputs)

    def __getitem__(self, key):
        """A smaller response: the entries of the named outputs and inputs.

        Indexing always gives a :class:`FrequencyResponse` (as python-control's
        ``FrequencyResponseData[...]`` and scikit-rf's subnetworks do), with ``links`` and
        ``coherence`` cut the same way: ``fr["base_Fz", "payload_Fz"]`` is the response
        of one entry (``H`` of shape ``(n_f, 1, 1)``), ``fr[["base_Fx", "base_Fz"], :]``
        two rows. The complex values of one entry over frequency are
        ``fr.response(output, input)``. Entries are named by their signals
        everywhere in the Python API; the paper's ``H15`` notation is the command line's
        (``--entries``, translated by :func:`hexlin.conventions.entry_signals`) and
        ``bode.json``'s.

        Parameters
        ----------
        key : tuple (outputs, inputs)
            Each a signal name, a 0-based index, a list of names or indices, or a slice.

        Returns
        -------
        FrequencyResponse
        """
        if not (isinstance(key, tuple) and len(key) == 2):
            raise ModelError(f"index: must be (outputs, inputs), got {shown(key)}")
        rows = self._positions(key[0], self.outputs, "output")
        columns = self._positions(key[1], self.inputs, "input")

        def cut(a):
            return None if a is None else a[:, rows][:, :, columns]

        return FrequencyResponse(
            self.frequency_hz, cut(self.H), label=self.label,
            links=None if self.links is None else self.links[..., columns],
            inputs=tuple(self.inputs[j] for j in columns),
            outputs=tuple(self.outputs[i] for i in rows), coherence=cut(self.coherence))

    def response(self, output, input) -> np.ndarray:
        """The complex values of one entry over frequency: ``output`` per unit ``input``.

        Parameters
        ----------
        output, input : str or int
            Signal names (``"base_Fz"``, ``"payload_Fz"``) or 0-based indices.

        Returns
        -------
        ndarray, complex, shape (n_f,)
        """
        i = self._position(output, self.outputs, "output")
        j = self._position(input, self.inputs, "input")
        return self.H[:, i, j]

    @classmethod
    def _positions(cls, key, names, what) -> list:
        """0-based positions of a selector (name, index, list of them, or slice)."""
        if isinstance(key, slice):
            return list(range(len(names)))[key]
        if isinstance(key, (list, tuple, np.ndarray)):
            return [cls._position(k, names, what) for k in key]
        return [cls._position(key, names, what)]

    @staticmethod
    def _position(key, names, what):
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not -len(names) <= key < len(names):
                raise ModelError(f"{what}: index {key} out of range (0-{len(names) - 1})")
            return int(key) % len(names)
        if key not in names:
            shown = ", ".join(names) if len(names) <= 12 else \
                ", ".join(names[:12]) + f", ... ({len(names)} in all)"
            raise ModelError(f"{what}: {key!r} is not one of this response's {what}s "
                             f"({shown})")
        return names.index(key)

    def to_dict(self, exact: bool = False) -> dict:
        """The response as JSON-ready lists: the ``bode.json`` contract.

        Keys ``frequency_hz`` (Hz), ``inputs``, ``outputs`` (signal names), ``H_db``
        (:func:`hexlin.conventions.magnitude_db`, exact zeros -400) and ``H_phase_deg``
        (in (-180, 180]), both nested ``[n_out][n_in][n_f]`` as ``layout`` says. Every
        ``bode.json`` run is written by this method.

        Parameters
        ----------
        exact : bool
            Also ``H_real``, ``H_imag`` (the complex values, ``[n_out][n_in][n_f]``),
            ``label`` and, when there is one, ``coherence``: what :meth:`from_dict` needs
            to give back this response bit for bit (``bode.json`` has no such keys).

        Returns
        -------
        dict
        """
        def nested(a):
            return np.moveaxis(a, 0, -1).tolist()

        data = {"frequency_hz": self.frequency_hz.tolist(), "inputs": list(self.inputs),
                "outputs": list(self.outputs), "H_db": nested(self.magnitude_db()),
                "H_phase_deg": nested(self.phase_deg()),
                "layout": "H_db[output][input][frequency]"}
        if exact:
            H = np.asarray(self.H, complex)
            data.update({"H_real": nested(H.real), "H_imag": nested(H.imag),
                         "label": self.label})
            if self.coherence is not None:
                data["coherence"] = nested(np.asarray(self.coherence, float))
        return data

    @classmethod
    def from_dict(cls, data) -> FrequencyResponse:
        """A response from :meth:`to_dict` (or a ``bode.json`` document or run).

        With ``H_real`` and ``H_imag`` the values are those (exact); otherwise ``H`` is
        ``10^(H_db / 20) exp(i H_phase_deg)`` (-400 dB: an exact zero), as close as the
        dB and degree values' round-off (about 1e-15 relative).

        Parameters
        ----------
        data : mapping
            Keys ``frequency_hz``, ``inputs``, ``outputs``, ``H_db`` and ``H_phase_deg``
            (``[n_out][n_in][n_f]``), optionally ``H_real``, ``H_imag``, ``label`` and
            ``coherence``.

        Returns
        -------
        FrequencyResponse
        """
        from ..conventions import ZERO_DB, check_frequencies

        missing = [k for k in ("frequency_hz", "inputs", "outputs", "H_db", "H_phase_deg")
                   if k not in data]
        if missing:
            raise ModelError(f"response: missing key {missing[0]!r} (need frequency_hz, "
                             "inputs, outputs, H_db, H_phase_deg)")
        f = check_frequencies(data["frequency_hz"], "response: frequency_hz")
        inputs = tuple(str(x) for x in data["inputs"])
        outputs = tuple(str(x) for x in data["outputs"])
        shape = (len(outputs), len(inputs), len(f))

        def array(key, dtype=float):
            try:
                a = np.asarray(data[key], dtype=dtype)
            except (TypeError, ValueError):
                raise ModelError(f"response: {key} must be numbers [n_out][n_in][n_f]"
                                 ) from None
            if a.shape != shape:
                raise ModelError(f"response: {key} has shape {a.shape}, expected [n_out, "
                                 f"n_in, n_f] = {shape}")
            return np.moveaxis(a, -1, 0)

        if "H_real" in data and "H_imag" in data:
            H = array("H_real") + 1j * array("H_imag")
        else:
            db = array("H_db")
            H = np.where(db == ZERO_DB, 0.0, 10.0 ** (db / 20)) * np.exp(
                1j * np.radians(array("H_phase_deg")))
        coherence = array("coherence") if data.get("coherence") is not None else None
        return cls(frequency_hz=f, H=H, label=str(data.get("label", "")), inputs=inputs,
                   outputs=outputs, coherence=coherence)

    def to_dataframe(self):
        """The response as a long table: one row per frequency, output and input (pandas).

        Columns ``frequency_hz``, ``output``, ``input``, ``H`` (complex), ``magnitude_db``,
        ``phase_deg`` and, of a measured response, ``coherence``; rows ordered by output,
        input, frequency (``bode.json``'s nesting).

        Returns
        -------
        pandas.DataFrame
        """
        from .frames import optional_module
        pandas = optional_module("pandas", "FrequencyResponse.to_dataframe")
        n_f, n_out, n_in = self.H.shape

        def column(a):
            return np.moveaxis(np.asarray(a), 0, -1).reshape(-1)

        table = {"frequency_hz": np.tile(self.frequency_hz, n_out * n_in),
                 "output": np.repeat(np.array(self.outputs, dtype=object), n_in * n_f),
                 "input": np.tile(np.repeat(np.array(self.inputs, dtype=object), n_f), n_out),
                 "H": column(self.H), "magnitude_db": column(self.magnitude_db()),
                 "phase_deg": column(self.phase_deg())}
        if self.coherence is not None:
            table["coherence"] = column(self.coherence)
        return pandas.DataFrame(table)

    def to_frd(self):
        """The response as a python-control ``FrequencyResponseData`` (rad/s, names kept).

        Returns
        -------
        control.FrequencyResponseData
        """
        import control
        return control.frd(np.moveaxis(self.H, 0, -1), 2 * np.pi * self.frequency_hz,
                           inputs=list(self.inputs), outputs=list(self.outputs),
                           name=self.label or None)

    def save(self, path):
        """Write the response, atomically, as ``.npz`` or as UFF 58 records (``.uff``/``.unv``).

        ``.npz``: ``frequency_hz`` (Hz), ``H`` (complex, ``[n_out, n_in, n_f]``, the layout
        of measured FRF files and of ``bode.json``), ``inputs``, ``outputs`` (signal names),
        ``label`` and, when there is one, ``coherence`` (``[n_out, n_in, n_f]``). UFF 58
        (through pyuff, the ``budget`` extra): one FRF record (function type 4, complex,
        abscissa in Hz) per entry, output ``i`` per input ``j``, with the signal names in
        ``id1`` as ``"<output> / <input>"`` (the key :meth:`load` reads),
        ``rsp_node = i + 1``, ``ref_node = j + 1`` (direction 0: scalar), the label in
        ``id2`` and the signals' SI units in the ordinate and denominator unit labels.
        ASCII UFF keeps about 13 significant digits of H and 6 of an uneven frequency axis
        (the format's fields); ``.npz`` keeps every bit.

        Parameters
        ----------
        path : path-like
            Ending in ``.npz``, ``.uff`` or ``.unv``.

        Returns
        -------
        pathlib.Path
        """
        from pathlib import Path

        from ..files import atomic_write

        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".uff", ".unv"):
            raise ModelError(f"path: must end in .npz, .uff or .unv, got {str(path)!r}")
        H = np.moveaxis(np.asarray(self.H, complex), 0, -1)       # [n_out, n_in, n_f]
        f = np.asarray(self.frequency_hz, float)
        if suffix == ".npz":
            def write(tmp):
                extra = {} if self.coherence is None else {
                    "coherence": np.moveaxis(np.asarray(self.coherence, float), 0, -1)}
                with open(tmp, "wb") as stream:
                    np.savez(stream, frequency_hz=f, H=H, inputs=np.array(self.inputs),
                             outputs=np.array(self.outputs), label=np.array(self.label),
                             **extra)
            return atomic_write(path, write)
        try:
            import pyuff
        except ImportError:
            raise ModelError("path: writing UFF needs pyuff; install it with "
                             "pip install \"hexlin[budget]\"") from None
        from ..conventions import signal_unit

        records = [pyuff.prepare_58(
            func_type=4, rsp_node=i + 1, rsp_dir=0, ref_node=j + 1, ref_dir=0,
            rsp_ent_name="hexlin", ref_ent_name="hexlin", id1=f"{out} / {inp}",
            id2=self.label[:80], data=H[i, j], x=f, abscissa_spec_data_type=18,
            ordinate_spec_data_type=0, orddenom_spec_data_type=0,
            abscissa_axis_units_lab="Hz", ordinate_axis_units_lab=signal_unit(out) or "NONE",
            orddenom_axis_units_lab=signal_unit(inp) or "NONE", binary=0)
            for i, out in enumerate(self.outputs) for j, inp in enumerate(self.inputs)]

        def write_uff(tmp):
            pyuff.UFF(str(tmp)).write_sets(records, mode="overwrite")
        return atomic_write(path, write_uff)

    @classmethod
    def load(cls, path) -> FrequencyResponse:
        """Read a response written by :meth:`save` (or a measured one in the same layout).

        Parameters
        ----------
        path : path-like
            ``.npz`` (keys ``frequency_hz``, ``H`` ``[n_out, n_in, n_f]``, ``inputs``,
            ``outputs``, optional ``label`` and ``coherence`` ``[n_out, n_in, n_f]``, 0-1)
            or UFF 58 (``.uff``/``.unv``: FRF records whose
            ``id1`` reads ``"<output> / <input>"``, every pair once, one frequency axis).

        Returns
        -------
        FrequencyResponse
        """
        from pathlib import Path

        from ..conventions import check_frequencies

        path = Path(path)
        field = f"path: {path.name}"
        suffix = path.suffix.lower()
        if suffix == ".npz":
            if not path.is_file():
                raise ModelError(f"path: {str(path)!r} is not a file")
            try:
                with np.load(path, allow_pickle=False) as npz:
                    data = {key: npz[key] for key in npz.files}
            except Exception as error:  # zipfile, pickle and format errors alike
                raise ModelError(f"{field}: not a readable .npz file ({type(error).__name__})"
                                 ) from None
            missing = [k for k in ("frequency_hz", "H", "inputs", "outputs") if k not in data]
            if missing:
                raise ModelError(f"{field}: missing array {missing[0]!r} (need frequency_hz, "
                                 "H [n_out, n_in, n_f], inputs, outputs)")
            f = check_frequencies(data["frequency_hz"], f"{field}: frequency_hz")
            H = np.asarray(data["H"])
            inputs = tuple(str(x) for x in np.atleast_1d(data["inputs"]))
            outputs = tuple(str(x) for x in np.atleast_1d(data["outputs"]))
            if H.shape != (len(outputs), len(inputs), len(f)):
                raise ModelError(f"{field}: H has shape {H.shape}, expected [n_out, n_in, "
                                 f"n_f] = {(len(outputs), len(inputs), len(f))}")
            label = str(data["label"]) if "label" in data else path.stem
            coherence = None
            if "coherence" in data:
                coherence = np.asarray(data["coherence"], float)
                if coherence.shape != H.shape:
                    raise ModelError(f"{field}: coherence has shape {coherence.shape}, "
                                     f"expected that of H, {H.shape}")
                if not np.all((coherence >= 0) & (coherence <= 1)):
                    raise ModelError(f"{field}: coherence must lie in [0, 1]")
                coherence = np.moveaxis(coherence, -1, 0)
            return cls(frequency_hz=f, H=np.moveaxis(H.astype(complex), -1, 0), label=label,
                       inputs=inputs, outputs=outputs, coherence=coherence)
        if suffix not in (".uff", ".unv"):
            raise ModelError(f"path: must end in .npz, .uff or .unv, got {str(path)!r}")
        from ..io.uff import check_abscissa, read_uff
        entries, f, label = {}, None, ""
        for k, r in enumerate(read_uff(path, "path")):
            where = f"{field}: record {k + 1}"
            if r.get("type") != 58:
                raise ModelError(f"{where} is of type {shown(r.get('type'))}, not an FRF (58)")
            check_abscissa(r, where)
            out, sep, inp = str(r.get("id1", "")).partition(" / ")
            if not sep:
                raise ModelError(f"{where}: id1 must name the entry as '<output> / <input>'")
            x = np.asarray(r["x"], float)
            if f is None:
                f, label = check_frequencies(x, f"{where}: frequencies"), str(r.get("id2", ""))
            elif len(x) != len(f) or np.abs(x - f).max() > 1e-9 * f.max():
                raise ModelError(f"{where}: its frequencies differ from record 1's")
            if (out.strip(), inp.strip()) in entries:
                raise ModelError(f"{where}: the entry {out.strip()} / {inp.strip()} appears "
                                 "twice")
            entries[out.strip(), inp.strip()] = np.asarray(r["data"], complex)
        if not entries:
            raise ModelError(f"{field}: no FRF records")
        outputs = tuple(dict.fromkeys(o for o, _ in entries))
        inputs = tuple(dict.fromkeys(i for _, i in entries))
        missing = [(o, i) for o in outputs for i in inputs if (o, i) not in entries]
        if missing:
            raise ModelError(f"{field}: no record for the entry {missing[0][0]} / "
                             f"{missing[0][1]} (every output per every input is needed)")
        H = np.array([[entries[o, i] for i in inputs] for o in outputs])
        return cls(frequency_hz=f, H=np.moveaxis(H, -1, 0), label=label.strip() or path.stem,
                   inputs=inputs, outputs=outputs)

    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |H|`` (see :func:`hexlin.conventions.magnitude_db`: exact zeros -400 dB)."""
        return magnitude_db(self.H)

    def phase_deg(self) -> np.ndarray:
        """Phase of H in degrees, in (-180, 180]."""
        return np.degrees(np.angle(self.H))

    def plot(self, entries=None, **kwargs):
        """Bode magnitude (dB) against frequency (Hz, log axis); see :mod:`hexlin.plot`.

        Parameters
        ----------
        entries : sequence of (str, str), optional
            ``(output, input)`` signal names, e.g. ``[("base_Fz", "payload_Fz")]``;
            default the diagonal of this response (``fr[outputs, inputs].plot()``: of
            a selection).
        **kwargs
            Passed to :func:`hexlin.plot.plot_transfer_matrix`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plot import plot_transfer_matrix
        positions = entry_positions(entries, self.outputs, self.inputs)
        if positions is None:  # the diagonal of this response
            positions = [(k, k) for k in range(1, min(len(self.outputs), len(self.inputs)) + 1)]
        return plot_transfer_matrix([self], entries=positions, **kwargs)


def entry_positions(entries, outputs, inputs) -> list | None:
    """1-based ``(row, column)`` positions of ``(output, input)`` signal-name pairs.

    The grid positions :func:`hexlin.plot.plot_transfer_matrix` takes (the figure's
    layout), from the names the Python API addresses entries by.

    Parameters
    ----------
    entries : sequence of (str, str) or None
        Signal-name pairs; None gives None (the plot's default, the diagonal).
    outputs, inputs : sequence of str
        The response's signal names (rows and columns).

    Returns
    -------
    list of (int, int) or None
    """
    if entries is None:
        return None
    pairs = []
    for entry in entries:
        if not (isinstance(entry, (tuple, list)) and len(entry) == 2
                and all(isinstance(name, str) for name in entry)):
            raise ModelError(f"entries: {shown(entry)} is not an (output, input) pair of "
                             "signal names such as ('base_Fz', 'payload_Fz')")
        pairs.append((FrequencyResponse._position(entry[0], tuple(outputs), "output") + 1,
                      FrequencyResponse._position(entry[1], tuple(inputs), "input") + 1))
    return pairs
