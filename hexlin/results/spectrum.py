"""Real spectra of named signals over frequency: ASDs, cumulative RMS, line envelopes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelError, shown

#: The quantities a spectrum holds, with the words of its axis label.
QUANTITIES = {"asd": "ASD (per sqrt(Hz))", "asd_hard": "hard-mounted ASD (per sqrt(Hz))",
              "cumulative_rms": "cumulative RMS", "insertion_loss_db": "insertion loss (dB)",
              "envelope": "line envelope (amplitude)",
              "envelope_hard": "hard-mounted line envelope (amplitude)"}


@dataclass(frozen=True)
class Spectrum:
    """One real quantity of named signals on a frequency grid (the sibling of
    :class:`FrequencyResponse` for the budget's spectra).

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_f,)
    values : ndarray, shape (n_f, n)
        ``values[k, i]``: signal ``names[i]`` at ``frequency_hz[k]``.
    names : tuple of str
        The signals (a budget's outputs: ``Fx ... Mz``, then a structure's).
    quantity : str
        One of :data:`QUANTITIES` (``asd``, ``cumulative_rms``, ...).
    label : str
        A name for legends (the budget result's label).
    """

    frequency_hz: np.ndarray
    values: np.ndarray
    names: tuple
    quantity: str = "asd"
    label: str = ""

    def __getitem__(self, key):
        """Signals by name: one signal over frequency, or a smaller spectrum.

        As :class:`FrequencyResponse`: a name (or a 0-based index) gives that signal's
        values over frequency, an array; a list of names or indices, or a slice, a
        :class:`Spectrum` of those signals.

        Parameters
        ----------
        key : str, int, list or slice

        Returns
        -------
        ndarray, shape (n_f,), or Spectrum
        """
        from .response import FrequencyResponse
        columns = FrequencyResponse._positions(key, self.names, "signal")
        if isinstance(key, (str, int, np.integer)):
            return self.values[:, columns[0]]
        return Spectrum(self.frequency_hz, self.values[:, columns],
                        tuple(self.names[i] for i in columns), self.quantity, self.label)

    def axes(self) -> dict:
        """``{name: list over frequency}``: the layout of ``budget.json``'s spectra."""
        return {name: self.values[:, k].tolist() for k, name in enumerate(self.names)}

    def to_dict(self) -> dict:
        """The spectrum as JSON-ready lists; :meth:`from_dict` gives it back bit for bit.

        Returns
        -------
        dict
            ``frequency_hz``, ``quantity``, ``label`` and ``values`` (:meth:`axes`).
        """
        return {"frequency_hz": self.frequency_hz.tolist(), "quantity": self.quantity,
                "label": self.label, "values": self.axes()}

    @classmethod
    def from_dict(cls, data) -> Spectrum:
        """A spectrum from :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            Keys ``frequency_hz``, ``quantity``, ``values`` (``{name: list}``), optional
            ``label``.

        Returns
        -------
        Spectrum
        """
        from ..conventions import check_frequencies

        missing = [k for k in ("frequency_hz", "quantity", "values") if k not in data]
        if missing:
            raise ModelError(f"spectrum: missing key {missing[0]!r} (need frequency_hz, "
                             "quantity, values)")
        if data["quantity"] not in QUANTITIES:
            raise ModelError(f"spectrum.quantity: must be one of {', '.join(QUANTITIES)}, "
                             f"got {shown(data['quantity'])}")
        f = check_frequencies(data["frequency_hz"], "spectrum: frequency_hz")
        if not isinstance(data["values"], dict) or not data["values"]:
            raise ModelError("spectrum.values: must be a table {name: [value per frequency]}")
        names = tuple(str(n) for n in data["values"])
        try:
            values = np.array([np.asarray(v, dtype=float) for v in data["values"].values()]).T
        except (TypeError, ValueError):
            raise ModelError("spectrum.values: must be numbers, one per frequency") from None
        if values.shape != (len(f), len(names)):
            raise ModelError(f"spectrum.values: each signal needs {len(f)} values (one per "
                             "frequency)")
        return cls(f, values, names, data["quantity"], str(data.get("label", "")))

    def to_dataframe(self):
        """The spectrum as a table: ``frequency_hz`` and one column per signal (pandas).

        Returns
        -------
        pandas.DataFrame
        """
        from .frames import optional_module
        pandas = optional_module("pandas", "Spectrum.to_dataframe")
        return pandas.DataFrame({"frequency_hz": self.frequency_hz, **{
            name: self.values[:, k] for k, name in enumerate(self.names)}})

    def plot(self, ax=None):
        """Every signal against frequency (Hz, log axes; dB on a linear axis).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into (default: a new figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
        else:
            fig = ax.figure
        db = self.quantity.endswith("_db")
        for k, name in enumerate(self.names):
            y = self.values[:, k]
            if not db:  # zeros have no place on a log axis
                y = np.where(y > 0, y, np.nan)
            ax.plot(self.frequency_hz, y, label=name)
        ax.set_xscale("log")
        if not db:
            ax.set_yscale("log")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel(QUANTITIES.get(self.quantity, self.quantity))
        if self.label:
            ax.set_title(self.label)
        ax.legend(fontsize=7)
        return fig
