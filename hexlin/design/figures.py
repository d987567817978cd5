"""The decision figures of a study judged by a budget (matplotlib, imported lazily).

- :func:`plot_trade`: the worst margin against one or two design parameters, per
  boundary condition, with the pass line;
- :func:`plot_pareto_margins`: two objectives of a study, the Pareto set marked, every
  design coloured by its margin;
- the instrument's response on the structure against its mask is
  :func:`hexlin.budget.plot.plot_response` of the chosen design's budget.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError, shown
from ..plot import plain_text

#: The colour scale of margins (dB) is symmetric about the pass line, this wide at least.
MARGIN_SPAN_DB = 3.0


def _columns(table, names) -> dict:
    cols = {}
    for name in names:
        try:
            cols[name] = np.asarray(table[name])
        except KeyError:
            have = ", ".join(list(getattr(table, "columns", table))[:12])
            raise ModelError(f"table: no column {shown(name)}; it has {have} ...") from None
    return cols


def _groups(table, by, n):
    """``[(label, rows)]``: one group per value of the column ``by`` (all rows if absent)."""
    try:
        values = np.asarray(table[by]) if by else None
    except KeyError:
        values = None
    if values is None:
        return [("", np.ones(n, bool))]
    return [(str(v), values == v) for v in sorted(set(values.tolist()))]


def _margin_norm(values, pass_db):
    import matplotlib.colors

    finite = values[np.isfinite(values)]
    span = max(MARGIN_SPAN_DB, float(np.max(np.abs(finite - pass_db))) if finite.size else 0.0)
    return matplotlib.colors.TwoSlopeNorm(vcenter=pass_db, vmin=pass_db - span,
                                          vmax=pass_db + span)


def plot_trade(table, x: str, y: str | None = None, margin: str = "margin_db",
               by: str = "bc", pass_db: float = 0.0, title: str | None = None):
    """The worst margin against one or two design parameters, per boundary condition.

    With one parameter: ``margin`` against ``x``, one series per value of ``by``, and
    the pass line at ``pass_db``. With two: one panel per value of ``by``, ``x`` against
    ``y``, every design coloured by its margin (red fails, blue passes), the passing
    designs ringed.

    Parameters
    ----------
    table : DesignTable or mapping
        A study's results (``hexlin.design.study.read_results``) or ``evaluate``'s table.
    x, y : str
        Parameter columns (``"strut.k"``, ...).
    margin : str
        The margin column (dB).
    by : str
        Column splitting the designs (default the BC); ignored if absent.
    pass_db : float
        The pass line (dB).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    cols = _columns(table, [x, margin] + ([y] if y else []))
    valid = np.isfinite(cols[margin])
    groups = _groups(table, by, len(cols[margin]))
    if y is None:
        fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
        for label, rows in groups:
            keep = rows & valid
            order = np.argsort(cols[x][keep], kind="stable")
            ax.plot(cols[x][keep][order], cols[margin][keep][order], "o", ms=4,
                    label=label or None)
        ax.axhline(pass_db, color="k", lw=1.2, ls="--", label=f"pass ({pass_db:g} dB)")
        ax.set_xlabel(plain_text(x))
        ax.set_ylabel(plain_text(f"{margin} (dB)"))
        ax.legend(fontsize=8)
        axes = [ax]
    else:
        fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 4.2),
                                 squeeze=False, constrained_layout=True, sharey=True)
        axes = list(axes[0])
        norm = _margin_norm(cols[margin][valid], pass_db)
        for ax, (label, rows) in zip(axes, groups):
            keep = rows & valid
            points = ax.scatter(cols[x][keep], cols[y][keep], c=cols[margin][keep], s=14,
                                cmap="RdBu", norm=norm)
            ok = keep & (cols[margin] >= pass_db)
            ax.scatter(cols[x][ok], cols[y][ok], s=40, facecolors="none", edgecolors="k",
                       lw=0.7, label=f"pass (>= {pass_db:g} dB)")
            ax.set_title(plain_text(label))
            ax.set_xlabel(plain_text(x))
            ax.legend(fontsize=8, loc="best")
        axes[0].set_ylabel(plain_text(y))
        fig.colorbar(points, ax=axes, label=plain_text(f"{margin} (dB)"))
    for ax in axes:
        if np.all(cols[x][valid] > 0) and np.ptp(np.log10(cols[x][valid])) > 1:
            ax.set_xscale("log")
    fig.suptitle(plain_text(title or f"worst margin against the design ({margin})"))
    return fig


def plot_pareto_margins(table, x: str, y: str, pareto=None, margin: str = "margin_db",
                        pass_db: float = 0.0, start=None, title: str | None = None):
    """Two objectives of a study, every design coloured by its margin, the Pareto set
    marked.

    Parameters
    ----------
    table : DesignTable or mapping
    x, y : str
        Metric columns on the axes.
    pareto : array_like of bool, optional
        The Pareto set's rows (drawn ringed); default none.
    margin : str
        The margin column (dB) of the colours.
    pass_db : float
        The colour scale's centre (the pass line).
    start : mapping, optional
        The start model's values (``{x: .., y: ..}``), drawn as a black diamond.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    cols = _columns(table, [x, y, margin])
    valid = np.isfinite(cols[margin]) & np.isfinite(cols[x]) & np.isfinite(cols[y])
    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    points = ax.scatter(cols[x][valid], cols[y][valid], c=cols[margin][valid], s=10,
                        cmap="RdBu", norm=_margin_norm(cols[margin][valid], pass_db),
                        label="designs")
    if pareto is not None:
        front = np.asarray(pareto, bool) & valid
        ax.scatter(cols[x][front], cols[y][front], s=46, facecolors="none", edgecolors="k",
                   lw=0.8, label="Pareto set")
    if start is not None and x in start and y in start:
        ax.scatter([start[x]], [start[y]], s=60, marker="D", color="k", label="start")
    fig.colorbar(points, ax=ax, label=plain_text(f"{margin} (dB)"))
    ax.set_xlabel(plain_text(x))
    ax.set_ylabel(plain_text(y))
    ax.legend(fontsize=8)
    ax.set_title(plain_text(title or "Pareto set, coloured by the worst margin"))
    return fig


__all__ = ["plot_pareto_margins", "plot_trade"]
