"""Figures of a microvibration budget (matplotlib, imported lazily)."""

from __future__ import annotations

import numpy as np

from ..conventions import OUTPUTS
from ..errors import ModelError, shown
from ..plot import plain_text

_UNITS = {"Fx": "N", "Fy": "N", "Fz": "N", "Mx": "N m", "My": "N m", "Mz": "N m"}


def _unit(axis: str) -> str:
    """Unit of an output: base force / moment, or a structure's acceleration."""
    if axis in _UNITS:
        return _UNITS[axis]
    return "rad/s^2" if axis.startswith(("structure_arx", "structure_ary", "structure_arz")) \
        else "m/s^2"


def _title(axis: str) -> str:
    return f"base {axis}" if axis in _UNITS else plain_text(axis)


#: What each figure kind draws, and the source it needs.
_NEEDS = {"spectra": "a broadband source", "cumulative": "a broadband source",
          "lines": "a wheel or tonal source", "waterfall": "a wheel source"}


def check_kind(kind: str, valid, available) -> None:
    """Refuse a figure kind that is unknown or that the sources leave empty.

    Parameters
    ----------
    kind : str
        The requested kind.
    valid : sequence of str
        The kinds the caller draws.
    available : sequence of str
        Those the budget's sources give something to draw (broadband: ``spectra``,
        ``cumulative``; wheel or tonal lines: ``lines``; wheels: ``waterfall``).

    Raises
    ------
    ModelError
        Naming the kind, what it needs and the kinds available.
    """
    if kind not in valid:
        raise ModelError(f"kind: must be one of {', '.join(valid)}, got {shown(kind)}")
    if kind not in available:
        have = [k for k in valid if k in available]
        raise ModelError(f"kind: {kind!r} needs {_NEEDS[kind]} and the budget has none; "
                         f"available: {', '.join(have) if have else 'none'}")


def available_kinds(has_broadband: bool, has_lines: bool, has_wheels: bool = False) -> tuple:
    """The figure kinds that have something to draw.

    Parameters
    ----------
    has_broadband, has_lines, has_wheels : bool
        Whether there are broadband sources, line sources (wheels or tonal) and wheels.

    Returns
    -------
    tuple of str
    """
    return ((("spectra", "cumulative") if has_broadband else ())
            + (("lines",) if has_lines else ()) + (("waterfall",) if has_wheels else ()))


def _grid(n: int = 6, figsize=None):
    import matplotlib.pyplot as plt
    rows = -(-n // 3)
    fig, axes = plt.subplots(rows, 3, figsize=figsize or (13, 3.5 * rows), sharex=True,
                             constrained_layout=True, squeeze=False)
    axes = axes.ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def plot_results(results, kind: str = "spectra", requirement=None, title: str | None = None):
    """One subplot per output, every result overlaid.

    Parameters
    ----------
    results : sequence of BudgetResult
    kind : {"spectra", "cumulative", "lines"}
        Broadband ASD (solid) with the hard-mounted ASD (black, dashed); cumulative
        broadband RMS; or the line envelope over speed (solid) with the hard-mounted one
        (black, dashed). A result on a structure draws its rigid-base result dashed in
        its own colour (the hard-mounted one then dotted), and the structure's outputs
        in panels of their own.
    requirement : Requirement, optional
        Masks of the matching kind are drawn in black.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if kind not in ("spectra", "cumulative", "lines"):
        raise ModelError(f"kind: must be spectra, cumulative or lines, got {shown(kind)}")
    outputs = list(OUTPUTS)
    for r in results:
        outputs += [a for a in r.outputs if a not in outputs]
    fig, axes = _grid(len(outputs))
    hard_style = "k:" if any(r.rigid_base is not None for r in results) else "k--"
    for ax, axis in zip(axes, outputs):
        drawn_hard = False
        positive = False
        base = axis in _UNITS
        for r in results:
            if axis not in r.outputs:
                continue
            k = r.outputs.index(axis)
            f = r.frequency_hz
            if kind == "spectra":
                y, hard = r.asd[:, k], r.asd_hard[:, k] if base else None
                unit = f"{_unit(axis)}/sqrt(Hz)"
            elif kind == "cumulative":
                y, hard = r.cumulative_rms[:, k], None
                unit = f"{_unit(axis)} RMS"
            else:
                y, hard = r.envelope[:, k], r.envelope_hard[:, k] if base else None
                unit = f"{_unit(axis)} amplitude"
            positive = positive or bool(np.any(y > 0)) or (hard is not None
                                                             and bool(np.any(hard > 0)))
            (line,) = ax.plot(f, np.where(y > 0, y, np.nan), label=plain_text(r.label))
            if kind == "lines":  # tonal lines as markers (they fill one bin each)
                for t in r.tonals:
                    a = t.amplitude[:, k]
                    keep = a > 0
                    positive = positive or bool(np.any(keep))
                    ax.plot(t.frequency_hz[keep], a[keep], "o", ms=4, color=line.get_color())
            rigid = r.rigid_base
            if rigid is not None and base:
                ry = {"spectra": rigid.asd, "cumulative": rigid.cumulative_rms,
                      "lines": rigid.envelope}[kind][:, k]
                positive = positive or bool(np.any(ry > 0))
                ax.plot(f, np.where(ry > 0, ry, np.nan), "--", lw=0.9,
                        color=line.get_color(), label=f"{plain_text(rigid.label)}, rigid base")
            if hard is not None and not drawn_hard:
                ax.plot(f, np.where(hard > 0, hard, np.nan), hard_style, lw=0.8,
                        label="hard-mounted")
                drawn_hard = True
        want = {"spectra": "asd", "lines": "amplitude"}.get(kind)
        if requirement is not None and want and axis in requirement.masks:
            mask = requirement.masks[axis]
            if mask.kind == want:
                ax.plot(mask.points[:, 0], mask.points[:, 1], "k-", lw=2, label="mask")
        ax.set_xscale("log")
        if positive:
            ax.set_yscale("log")
        else:
            ax.text(0.5, 0.5, "nothing transmitted", transform=ax.transAxes, ha="center")
        ax.set_title(_title(axis), fontsize=9 if base else 8)
        ax.set_ylabel(unit)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("frequency (Hz)")
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def plot_waterfall(result, axis: str = "Fx", ax=None, title: str | None = None,
                   floor_db: float = 80.0):
    """Campbell plot of a wheel: speed (rpm) against line frequency (Hz), colour = dB.

    Parameters
    ----------
    result : WaterfallResult
    axis : str
        Output: base ``Fx`` ... ``Mz`` or a structure's output.
    ax : matplotlib Axes, optional
    title : str, optional
    floor_db : float
        Dynamic range shown below the peak (dB).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    if axis not in result.outputs:
        raise ValueError(f"axis: must be one of {', '.join(result.outputs)}, got {shown(axis)}")
    k = result.outputs.index(axis)
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    else:
        fig = ax.figure
    amp = result.amplitude[..., k]
    speeds = np.broadcast_to(result.speeds_rpm[:, None], amp.shape)
    with np.errstate(divide="ignore"):
        level = 20 * np.log10(np.where(amp > 0, amp, np.nan))
    top = np.nanmax(level) if np.any(np.isfinite(level)) else 0.0
    if not np.any(np.isfinite(level)):
        ax.text(0.5, 0.5, "nothing transmitted", transform=ax.transAxes, ha="center")
    order = np.argsort(np.nan_to_num(level, nan=-np.inf), axis=None)
    points = ax.scatter(speeds.ravel()[order], result.frequency_hz.ravel()[order],
                        c=level.ravel()[order], s=6, cmap="viridis", vmin=top - floor_db,
                        vmax=top)
    fig.colorbar(points, ax=ax, label=(f"base {axis} " if axis in _UNITS else "")
                 + f"(dB re 1 {_unit(axis)})")
    ax.set_xlabel("wheel speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_yscale("log")
    ax.set_title(title or f"{result.source}: {_title(axis)}")
    return fig


def plot_waterfalls(result, title: str | None = None):
    """Campbell plots of the first wheel of a result, one subplot per output.

    Parameters
    ----------
    result : BudgetResult
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    w = result.waterfalls[0]
    rows = -(-len(w.outputs) // 3)
    fig, axes = plt.subplots(rows, 3, figsize=(15, 4 * rows), constrained_layout=True,
                             squeeze=False)
    for ax in axes.ravel()[len(w.outputs):]:
        ax.set_visible(False)
    for ax, axis in zip(axes.ravel(), w.outputs):
        plot_waterfall(w, axis=axis, ax=ax, title=_title(axis))
    fig.suptitle(plain_text(title or f"{result.label}: {w.source}"))
    return fig
