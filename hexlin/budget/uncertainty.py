"""The budget with the uncertainty of updated parameters (issue 24 item 4).

The updated parameters of a correlation (``correlation.json`` of ``python -m
hexlin.correlate``: ``parameters.<name>.updated`` and ``covariance``) are sampled from
their normal distribution, ``x = mean + V sqrt(L) z`` with ``covariance = V L V^T``
(directions the tests did not determine have no variance there and stay at their
updated values); each sample replaces those parameters of the budget's model (the
design parameters' mapping of :func:`hexlin.design.batch.build`), and the budget of
every sample is computed with the same sources, band and requirement. Each band RMS
and worst margin is reported as its 5th, 50th and 95th percentiles beside the nominal
value (the budget of the model itself).

The samples' models come from the batched engine (:func:`sample_models`: one
:func:`hexlin.design.batch.assemble` of all samples, frequency responses solved for
blocks of samples at once) wherever the budget's plant is the default one, payload
wrench to base wrench on rigid ground, with ideal joints; one ``linearize`` per sample
is kept for a budget on a structure (the coupling needs each full model) and for
compliant joints or ``joint.*`` parameters (the compliant engine).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from ..errors import ModelError, shown, shown_path
from ..plot import log_grid

PERCENTILES = (5, 50, 95)


def read_correlation(correlation) -> tuple:
    """Names, updated values and covariance of a correlation.

    Parameters
    ----------
    correlation : path-like, dict or hexlin.correlate.Correlation
        ``correlation.json``, its content, or the result of
        :func:`hexlin.correlate.correlate`.

    Returns
    -------
    names : list of str
    mean : ndarray, shape (p,)
    covariance : ndarray, shape (p, p)
    """
    if hasattr(correlation, "to_dict"):
        data = correlation.to_dict()
    elif isinstance(correlation, dict):
        data = correlation
    else:
        path = Path(correlation)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise ModelError(f"--uncertainty: cannot read {shown_path(path)} as JSON "
                             f"({type(error).__name__})") from None
    where = "correlation"
    try:
        params, cov = data["parameters"], data["covariance"]
        names = list(cov["names"])
        matrix = np.array(cov["matrix"], float).reshape(len(names), len(names))
        mean = np.array([float(params[n]["updated"]) for n in names])
    except (KeyError, TypeError, ValueError):
        raise ModelError(f"{where}: needs parameters.<name>.updated and covariance.names, "
                         "covariance.matrix (the correlation.json of hexlin.correlate)"
                         ) from None
    if not names:
        raise ModelError(f"{where}: no updated parameters to sample")
    if not (np.all(np.isfinite(matrix)) and np.all(np.isfinite(mean))):
        raise ModelError(f"{where}: covariance and updated values must be finite")
    if np.abs(matrix - matrix.T).max() > 1e-9 * max(np.abs(matrix).max(), 1e-300) \
            or np.linalg.eigvalsh((matrix + matrix.T) / 2).min() < \
            -1e-9 * max(np.abs(matrix).max(), 1e-300):
        raise ModelError(f"{where}: covariance must be symmetric positive semi-definite")
    return names, mean, (matrix + matrix.T) / 2


def sample_parameters(mean, covariance, samples: int, seed: int = 0) -> np.ndarray:
    """Normal samples of the parameters; a sample with a value of the wrong sign for a
    positive mean is drawn again.

    Parameters
    ----------
    mean : ndarray, shape (p,)
    covariance : ndarray, shape (p, p)
    samples : int
    seed : int

    Returns
    -------
    ndarray, shape (samples, p)
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ModelError(f"samples: must be an integer >= 2, got {shown(samples)}")
    values, vectors = np.linalg.eigh(covariance)
    root = vectors * np.sqrt(np.clip(values, 0, None))
    rng = np.random.default_rng(seed)
    out = np.empty((samples, len(mean)))
    filled = 0
    for _ in range(100):
        X = mean + rng.standard_normal((samples, len(mean))) @ root.T
        ok = np.all((X > 0) | (mean <= 0), axis=1)
        take = X[ok][:samples - filled]
        out[filled:filled + len(take)] = take
        filled += len(take)
        if filled == samples:
            return out
    raise ModelError("correlation: the covariance is too wide for positive parameters")


@dataclasses.dataclass(frozen=True)
class UncertainBudget:
    """A budget and its percentiles over sampled parameters.

    Attributes
    ----------
    nominal : Budget
        The budget of the model itself.
    samples : list of list of BudgetResult
        Per sample, its results in the order of ``nominal.results``.
    names : list of str
    values : ndarray, shape (N, p)
        The sampled parameters.
    seed : int
    """

    nominal: object
    samples: list
    names: list
    values: np.ndarray
    seed: int

    def _stat(self, k, pick):
        """Per output: nominal and percentiles of ``pick(result)[axis]``."""
        r0 = self.nominal.results[k]
        out = {}
        for axis in r0.outputs:
            v0 = pick(r0, axis)
            if v0 is None:
                continue
            vs = np.array([pick(b[k], axis) for b in self.samples], float)
            entry = {"nominal": v0}
            entry.update({f"p{q}": float(x) for q, x in zip(
                PERCENTILES, np.percentile(vs, PERCENTILES))})
            out[axis] = entry
        return out

    def to_dict(self) -> dict:
        """``budget_uncertainty.json``: per result, band RMS and worst margin percentiles.

        Returns
        -------
        dict
        """
        def rms(r, axis):
            return float(r.band_rms[axis])

        def margin(r, axis):
            m = r.margins.get(axis, {}).get("worst_margin_db")
            return None if m is None or not math.isfinite(m) else float(m)

        return {"samples": len(self.samples), "seed": self.seed,
                "parameters": list(self.names), "percentiles": list(PERCENTILES),
                "results": [{"label": r.label, "bc": r.bc,
                             "band_rms": self._stat(k, rms),
                             "worst_margin_db": self._stat(k, margin)}
                            for k, r in enumerate(self.nominal.results)]}

    def summary(self) -> str:
        """A plain-text table of the band RMS: nominal and 5 / 50 / 95 percentiles."""
        lines = [f"uncertainty over {len(self.samples)} samples of "
                 f"{', '.join(self.names)}"]
        for entry in self.to_dict()["results"]:
            lines.append(f"{entry['label']}: band RMS nominal, p5, p50, p95")
            for axis, s in entry["band_rms"].items():
                lines.append(f"  {axis:<4} {s['nominal']:11.4g} {s['p5']:11.4g} "
                             f"{s['p50']:11.4g} {s['p95']:11.4g}")
        return "\n".join(lines)

    def plot(self, k: int = 0):
        """The nominal spectra of result ``k`` with the 5-95 % band of the samples.

        Broadband ASD where the sources have one, else the line envelope.

        Parameters
        ----------
        k : int

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        r0 = self.nominal.results[k]
        broadband = np.any(r0.asd > 0)
        field = "asd" if broadband else "envelope"
        curves = np.array([getattr(b[k], field) for b in self.samples])
        lo, mid, hi = np.percentile(curves, PERCENTILES, axis=0)
        fig, axes = plt.subplots(2, 3, figsize=(11, 6), sharex=True)
        for i, ax in enumerate(axes.ravel()[:len(r0.outputs[:6])]):
            f = r0.frequency_hz
            ax.fill_between(f, np.maximum(lo[:, i], 1e-30), np.maximum(hi[:, i], 1e-30),
                            color="C0", alpha=0.3, lw=0, label="5-95 % of samples")
            ax.loglog(f, np.maximum(mid[:, i], 1e-30), "C0", lw=0.8, label="median")
            ax.loglog(f, np.maximum(getattr(r0, field)[:, i], 1e-30), "k--", lw=0.8,
                      label="nominal")
            ax.set_title(r0.outputs[i], fontsize=9)
            log_grid(ax)
        for ax in axes[1]:
            ax.set_xlabel("Frequency (Hz)")
        axes[0, 0].set_ylabel("ASD (N or N m / sqrt(Hz))" if broadband else
                              "line amplitude (N or N m)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"{r0.label}: budget with the updated parameters' "
                     f"uncertainty, {len(self.samples)} samples", fontsize=10)
        fig.tight_layout()
        return fig


def budget_uncertainty(model, sources, correlation, samples: int = 100, seed: int = 0,
                       nominal=None, batched: bool = True, **options) -> UncertainBudget:
    """The budget of ``model`` with percentiles over the updated parameters' uncertainty.

    Parameters
    ----------
    model : str, path-like or Manipulator
        One model (a preset, a TOML file such as ``updated.toml``, or a Manipulator).
    sources : path-like or list of sources
        As :func:`hexlin.budget.budget`.
    correlation : path-like, dict or Correlation
        The updated parameters and their covariance (:func:`read_correlation`).
    samples : int
        Number of samples.
    seed : int
        Of the random generator.
    nominal : Budget, optional
        The budget of the model, if already computed with the same options.
    batched : bool
        Evaluate the samples' models through the batched engine
        (:func:`sample_models`) where it serves: ideal joints, no ``joint.*``
        parameter, rigid ground. On a structure (``base``), with compliant joints or
        ``joint.*`` parameters every sample is one ``linearize`` (the coupling and the
        compliant engine need the full model); False forces that path (the same
        numbers to round-off).
    **options
        Passed to :func:`hexlin.budget.budget` (``requirement``, ``band_hz``, ``bc``,
        ``points``, ...).

    Returns
    -------
    UncertainBudget
    """
    from ..design.batch import batchable, build, check_parameter_names, design_base
    from .core import budget

    names, mean, cov = read_correlation(correlation)
    base = design_base(model)
    check_parameter_names(base, names, "correlation.parameters")
    X = sample_parameters(mean, cov, samples, seed)
    if nominal is None:
        nominal = budget(base.manipulator, sources, **options)
    if batched and options.get("base") is None and batchable(base, names):
        models = sample_models(base, names, X, options.get("bc", "model"))
        options = dict(options, bc="model")
    else:
        models = [build(base, dict(zip(names, x))) for x in X]
    results = budget(models, sources, **options).results
    n = len(nominal.results)
    sampled = [results[i * n:(i + 1) * n] for i in range(len(X))]
    return UncertainBudget(nominal, sampled, names, X, seed)


def sample_models(base, names, X, bc: str = "model") -> list:
    """The budget's models of the samples through the batched engine, in the order
    ``budget(models, bc=bc)`` of the samples' Manipulators would analyse them (per
    sample, its boundary-condition variants).

    Parameters
    ----------
    base : DesignBase
        The model the samples vary (ideal joints).
    names : sequence of str
        Parameter names, the columns of ``X``.
    X : ndarray, shape (N, p)
        The samples.
    bc : str
        The budget's ``bc`` choice (``model``, ``both``, ``pin-slider``, ``pin-pin``).

    Returns
    -------
    list of hexlin.design.batch.DesignModel
    """
    from ..design.batch import design_models

    params = {n: X[:, k] for k, n in enumerate(names)}
    per_variant = [design_models(dataclasses.replace(base, manipulator=variant), params)
                   for variant in base.manipulator.bc_variants(bc, "bc")]
    return [models[i] for i in range(len(X)) for models in per_variant]


def uncertainty_writers(args, nominal, out) -> list:
    """``(path, writer)`` of ``budget_uncertainty.json`` and its figures for the CLI.

    Parameters
    ----------
    args : argparse.Namespace
        The budget CLI's arguments (``models``, ``sources``, ``uncertainty``,
        ``samples``, ``requirement``, ``band``, ``bc``, ``points``, ``base``, ``no_plot``).
    nominal : Budget
        The budget already computed.
    out : pathlib.Path

    Returns
    -------
    list
    """
    from ..io.files import figure_writer, json_writer

    if len(args.models) != 1:
        raise ModelError(f"--uncertainty: give one MODEL (the updated one), got "
                         f"{len(args.models)}")
    u = budget_uncertainty(args.models[0], args.sources, args.uncertainty, args.samples,
                           nominal=nominal, requirement=args.requirement,
                           band_hz=tuple(args.band), bc=args.bc, points=args.points,
                           base=args.base)
    print(u.summary())
    writers = [(out / "budget_uncertainty.json", json_writer(u.to_dict()))]
    if not args.no_plot:
        writers += [(out / f"budget_uncertainty_{k + 1}.png",
                     figure_writer(lambda k=k: u.plot(k))) for k in range(len(nominal.results))]
    return writers


__all__ = ["PERCENTILES", "UncertainBudget", "budget_uncertainty", "read_correlation",
           "sample_models", "sample_parameters", "uncertainty_writers"]
