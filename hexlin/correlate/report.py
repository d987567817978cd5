"""Correlation of a model with tests: modes paired by MAC before and after updating, the
FRF error, figures, and the ``correlation.json`` contract.

``correlation.json``: ``parameters`` (``{name: {"initial", "updated", "std"}}``, ``std``
null for a parameter in ``unidentifiable``), ``modes`` (list of ``{"model_hz",
"measured_hz", "mac", ...}`` after updating, paired, per test), ``frf_error_db``
(``{"before", "after"}``: median absolute dB difference over the entries and
frequencies used), ``unidentifiable`` (names, empty when all are determined), and for
the budget's ``--uncertainty``: ``covariance`` (``{"names", "matrix"}``, SI units, over
the determined directions), ``combinations`` and ``residual_scale``; with mode
residuals (``update(..., modes=...)``), ``mode_residuals``: the pairs that gave one
(:attr:`hexlin.correlate.UpdateResult.mode_residuals`), empty otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..engines import linearize
from ..results import FrequencyResponse
from .measured import DEFAULT_MIN_COHERENCE, DEFAULT_NOISE_FLOOR, load_measured, used_points
from .modal import identify_modes, mac_matrix, model_modes, pair_modes
from .updating import UpdateResult, as_base, frf_error_db, predict, update


@dataclasses.dataclass(frozen=True)
class Correlation:
    """A model against its tests, before and after updating.

    Attributes
    ----------
    update : UpdateResult or None
        None when no parameter was updated.
    tests : tuple of FrequencyResponse
        The measured sets (cut to the band).
    before, after : tuple of FrequencyResponse
        The starting and the updated model on each test's grid and entries.
    modes_before, modes_after : tuple of list
        Per test, the model's modes paired with the identified ones (:func:`pair_modes`).
    mac_after : tuple of ndarray
        Per test, the MAC matrix of the updated model's modes against the identified ones.
    frf_error_db : dict
        ``{"before", "after"}``.
    """

    update: UpdateResult | None
    tests: tuple
    before: tuple
    after: tuple
    modes_before: tuple
    modes_after: tuple
    mac_after: tuple
    frf_error_db: dict

    def to_dict(self) -> dict:
        """The ``correlation.json`` contract (see the module).

        Returns
        -------
        dict
        """
        u = self.update
        modes = [dict(p, test=t.label) for t, pairs in zip(self.tests, self.modes_after)
                 for p in pairs]
        out = {"parameters": u.parameters() if u else {}, "modes": modes,
               "modes_before": [dict(p, test=t.label) for t, pairs in
                                zip(self.tests, self.modes_before) for p in pairs],
               "frf_error_db": dict(self.frf_error_db),
               "unidentifiable": list(u.unidentifiable) if u else [],
               "combinations": list(u.combinations) if u else [],
               "residual_scale": u.residual_scale if u else None,
               "mode_residuals": [dict(m) for m in u.mode_residuals] if u else [],
               "covariance": {"names": list(u.names) if u else [],
                              "matrix": u.covariance.tolist() if u else []},
               "tests": [{"label": t.label, "inputs": list(t.inputs),
                          "outputs": list(t.outputs), "points": len(t.frequency_hz)}
                         for t in self.tests]}
        return out

    def plot(self, k: int = 0, entries=None):
        """FRF overlays of test ``k``: test, model before and after, and test - after.

        Parameters
        ----------
        k : int
            Index of the test.
        entries : sequence of (int, int), optional
            1-based (output, input) pairs; default up to six used entries, the
            largest first.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plot import plot_transfer_matrix

        test = self.tests[k]
        if entries is None:
            use = used_points(test).any(axis=0)
            peak = np.where(use, np.abs(test.H).max(axis=0), -1.0)
            order = np.argsort(-peak.ravel())[:min(6, int(use.sum()) or 1)]
            entries = [(int(i) + 1, int(j) + 1) for i, j in
                       zip(*np.unravel_index(order, peak.shape))]
        return plot_transfer_matrix(
            [test, self.before[k], self.after[k], test - self.after[k]], entries=entries,
            labels=[f"test {test.label}", "model before", "model after",
                    "test - model after"], phase=False,
            title=f"{test.label}: test against model (median |dB error| "
                  f"{self.frf_error_db['before']:.2f} before, "
                  f"{self.frf_error_db['after']:.2f} after)")

    def plot_mac(self):
        """The MAC matrices of the updated model's modes against the identified ones.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        n = len(self.tests)
        fig, axes = plt.subplots(1, n, figsize=(4.5 * n, 4), squeeze=False)
        for ax, test, mac, pairs in zip(axes[0], self.tests, self.mac_after, self.modes_after):
            image = ax.imshow(mac, vmin=0, vmax=1, cmap="viridis", origin="lower")
            model_hz = sorted({p["model_hz"] for p in pairs})
            ax.set_xlabel("identified mode")
            ax.set_ylabel("model mode (updated)")
            ax.set_title(f"MAC, {test.label}", fontsize=9)
            ax.set_yticks(range(len(model_hz)), [f"{f:.3g} Hz" for f in model_hz], fontsize=7)
            for i in range(mac.shape[0]):
                for j in range(mac.shape[1]):
                    ax.text(j, i, f"{mac[i, j]:.2f}", ha="center", va="center", fontsize=6,
                            color="w" if mac[i, j] < 0.5 else "k")
            fig.colorbar(image, ax=ax, shrink=0.8)
        fig.tight_layout()
        return fig


def _pairs(model, tests):
    out, macs = [], []
    for t in tests:
        own, found = model_modes(model, t), identify_modes(t)
        out.append(pair_modes(own, found))
        macs.append(mac_matrix(own, found))
    return tuple(out), tuple(macs)


def _responses(base, names, x, tests):
    Y = predict(base, names, np.asarray(x, float)[None], tests)
    return tuple(FrequencyResponse(t.frequency_hz, y[0], label=base.manipulator.name,
                                   inputs=t.inputs, outputs=t.outputs)
                 for t, y in zip(tests, Y))


def correlate(model, measured, parameters=(), *, band_hz=None, **options) -> Correlation:
    """Correlate a model with measured FRFs and update its parameters.

    Parameters
    ----------
    model : str, path-like, Manipulator or LinearModel
        The starting model.
    measured : FrequencyResponse, path-like or sequence of them
        Measured sets.
    parameters : sequence of str
        Parameters to update (:func:`hexlin.correlate.update`); none: correlation only.
    band_hz : (float, float), optional
        Compare only in this band (Hz).
    **options
        Passed to :func:`hexlin.correlate.update` (``x0``, ``bounds``, ``noise_floor``,
        ``min_coherence``, ``rcond``, ``max_nfev``, ``modes``, ``frf``).

    Returns
    -------
    Correlation
    """
    base = as_base(model)
    names = [parameters] if isinstance(parameters, str) else list(parameters)
    if names:
        result = update(base, measured, names, band_hz=band_hz, **options)
        tests, x0, x1 = result.measured, result.initial, result.updated
        error = result.frf_error_db
        updated = result.manipulator
    else:
        result = None
        tests = tuple(load_measured(measured, len(base.manipulator.links), band_hz))
        x0 = x1 = np.zeros(0)
        updated = base.manipulator
    before, after = (_responses(base, names, x, tests) for x in (x0, x1))
    if result is None:
        floor = options.get("noise_floor", DEFAULT_NOISE_FLOOR)
        masks = [used_points(t, floor, options.get("min_coherence", DEFAULT_MIN_COHERENCE))
                 for t in tests]
        e0 = frf_error_db(tests, masks, [b.H[None] for b in before], floor)
        error = {"before": e0, "after": e0}
    start_model = linearize(base.manipulator) if names else None
    pairs_after, macs = _pairs(linearize(updated), tests)
    pairs_before = _pairs(start_model, tests)[0] if names else pairs_after
    return Correlation(result, tuple(tests), before, after, pairs_before, pairs_after, macs,
                       dict(error))


__all__ = ["Correlation", "correlate"]
