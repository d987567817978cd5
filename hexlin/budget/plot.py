"""Figures of a microvibration budget (matplotlib, imported lazily)."""

from __future__ import annotations

import numpy as np

from ..conventions import OUTPUTS, magnitude_db
from ..errors import ModelError, shown
from ..plot import (curve_styles, figure_legend, lean_log_minor, log_grid, place_panels,
                    plain_text)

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
                             squeeze=False)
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
        Broadband ASD with the hard-mounted ASD (black, dashed); cumulative broadband
        RMS; or the line envelope over speed with the hard-mounted one (black, dashed).
        Each model has one colour and each boundary condition one line style
        (:func:`hexlin.plot.curve_styles`); tonal lines are markers in their curve's
        colour. A result on a structure draws its rigid-base result pale in its own
        colour and style (the hard-mounted one then dotted), and the structure's outputs
        in panels of their own. The legend is a row below the panels.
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
    styles = curve_styles([(r.model or {}).get("name", r.label) for r in results],
                          [r.bc for r in results])
    for ax, axis in zip(axes, outputs):
        drawn_hard = False
        positive = False
        base = axis in _UNITS
        for r, style in zip(results, styles):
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
            (line,) = ax.plot(f, np.where(y > 0, y, np.nan), label=plain_text(r.label),
                              color=style["color"], linestyle=style["linestyle"])
            if kind == "lines":  # tonal lines as markers (they fill one bin each)
                for t in r.tonals:
                    a = t.amplitude[:, k]
                    keep = a > 0
                    positive = positive or bool(np.any(keep))
                    ax.plot(t.frequency_hz[keep], a[keep], linestyle="none",
                            marker=style["marker"], ms=4, color=line.get_color())
            rigid = r.rigid_base
            if rigid is not None and base:
                ry = {"spectra": rigid.asd, "cumulative": rigid.cumulative_rms,
                      "lines": rigid.envelope}[kind][:, k]
                positive = positive or bool(np.any(ry > 0))
                ax.plot(f, np.where(ry > 0, ry, np.nan), linestyle=style["linestyle"],
                        lw=0.9, alpha=0.45, color=line.get_color(),
                        label=f"{plain_text(rigid.label)}, rigid base")
            if hard is not None and not drawn_hard:
                ax.plot(f, np.where(hard > 0, hard, np.nan), hard_style, lw=0.8,
                        label="hard-mounted")
                drawn_hard = True
        want = {"spectra": "asd", "lines": "amplitude"}.get(kind)
        if requirement is not None and want and axis in requirement.masks:
            mask = requirement.masks[axis]
            if mask.kind == want:
                ax.plot(mask.points[:, 0], mask.points[:, 1], "k-", lw=2, label="mask")
                positive = True  # levels > 0: a log axis, as in the other panels
        ax.set_xscale("log")
        if positive:
            ax.set_yscale("log")
        else:
            ax.text(0.5, 0.5, "nothing transmitted", transform=ax.transAxes, ha="center")
        ax.set_title(_title(axis), fontsize=9 if base else 8, y=1.0)
        ax.set_ylabel(unit)
        log_grid(ax)
    for ax in axes[-3:]:
        ax.set_xlabel("frequency (Hz)")
    place_panels(fig, -(-len(outputs) // 3), 3, legend=figure_legend(fig, axes), title=title)
    return fig


def plot_response(results, axis: str, requirement, title: str | None = None, ax=None):
    """One output's response against its mask, for each result (the decision figure).

    The level the mask judges: the line envelope over speed for an amplitude mask, the
    broadband ASD for an ASD mask, each result in its colour, the worst margin's point
    marked and labelled with its margin; the mask in black.

    Parameters
    ----------
    results : BudgetResult or sequence of them
        For example the chosen designs' budgets on the structure.
    axis : str
        The output (``structure_instrument_z_acceleration``, ``Fx`` ...).
    requirement : Requirement
        With a mask on ``axis``.
    title : str, optional
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if not isinstance(results, (list, tuple)):
        results = [results]
    mask = None if requirement is None else requirement.masks.get(axis)
    if mask is None:
        raise ModelError(f"axis: the requirement has no mask on {shown(axis)}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    else:
        fig = ax.figure
    styles = curve_styles([(r.model or {}).get("name", r.label) for r in results],
                          [r.bc for r in results])
    for r, style in zip(results, styles):
        if axis not in r.outputs:
            raise ModelError(f"axis: {shown(axis)} is not an output of {shown(r.label)}")
        k = r.outputs.index(axis)
        y = r.envelope[:, k] if mask.kind == "amplitude" else r.asd[:, k]
        entry = r.margins.get(axis, {}).get("mask", {})
        worst = entry.get("worst") or {}
        margin = worst.get("margin_db")
        label = plain_text(r.label) + ("" if margin is None else f" (margin {margin:.1f} dB)")
        (line,) = ax.plot(r.frequency_hz, np.where(y > 0, y, np.nan), color=style["color"],
                          linestyle=style["linestyle"], label=label)
        if worst.get("frequency_hz") is not None:
            ax.plot([worst["frequency_hz"]], [worst["level"]], "o", ms=6, mfc="none",
                    color=line.get_color())
    ax.plot(mask.points[:, 0], mask.points[:, 1], "k-", lw=2, label="mask")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(*results[0].band_hz)
    unit = _unit(axis) + (" amplitude" if mask.kind == "amplitude" else "/sqrt(Hz)")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(unit)
    log_grid(ax)
    ax.legend(fontsize=8)
    ax.set_title(title or f"{_title(axis)} against its mask"
                 + (" (line envelope over speed)" if mask.kind == "amplitude" else ""))
    return fig


#: Frequency axis of a waterfall: the band widened by this factor each side (log axis).
BAND_MARGIN = 1.25
#: Margins of a waterfall's panels (inches; :func:`hexlin.plot.place_panels`): right of
#: each panel its colour bar, with tick labels and a label.
WATERFALL_MARGINS = {"right": 0.9, "top": 0.35, "wspace": 1.45, "hspace": 0.95}


def plot_waterfall(result, axis: str = "Fx", ax=None, title: str | None = None,
                   floor_db: float = 80.0, *, band_hz=None, mask=None):
    """Campbell plot of a wheel: speed (rpm) against line frequency (Hz), colour = dB.

    Each line (harmonic) is a thin curve over speed, coloured by its level; the loudest
    are drawn on top. With a band the frequency axis is clipped to it (widened by
    :data:`BAND_MARGIN`), the parts outside are shaded and its edges drawn. With an
    amplitude mask the colour is the level against the mask (dB, a diverging scale
    centred on the mask: red exceeds it), with the mask marked on the colour bar. The
    frequency axis is logarithmic; the segments are held in log10 of frequency (keep
    that axis's scale log when changing the figure).

    Parameters
    ----------
    result : WaterfallResult
    axis : str
        Output: base ``Fx`` ... ``Mz`` or a structure's output.
    ax : matplotlib Axes, optional
    title : str, optional
    floor_db : float
        Dynamic range shown below the peak (dB; with a mask, below the mask).
    band_hz : (float, float), optional
        The budget's band (Hz).
    mask : Mask, optional
        An ``amplitude`` mask of this output (:class:`hexlin.budget.requirement.Mask`);
        other kinds are ignored.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize, TwoSlopeNorm
    if axis not in result.outputs:
        raise ValueError(f"axis: must be one of {', '.join(result.outputs)}, got {shown(axis)}")
    k = result.outputs.index(axis)
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 5))
    else:
        fig = ax.figure
    amp = result.amplitude[..., k]
    freq = np.asarray(result.frequency_hz, float)
    speeds = np.asarray(result.speeds_rpm, float)
    level = magnitude_db(amp, zero=np.nan)
    if mask is not None and getattr(mask, "kind", None) != "amplitude":
        mask = None
    if mask is not None:  # level re the mask where the mask is defined
        lo_m, hi_m = mask.points[0, 0], mask.points[-1, 0]
        inside = (freq >= lo_m) & (freq <= hi_m)
        ref = np.full(freq.shape, np.nan)
        ref[inside] = mask.level(freq[inside])
        level = level - magnitude_db(ref, zero=np.nan)
    finite = np.isfinite(level)
    top = float(np.nanmax(level)) if finite.any() else 0.0
    if not finite.any():
        ax.text(0.5, 0.5, "nothing transmitted", transform=ax.transAxes, ha="center")
    if mask is not None:
        high = max(top, 1.0)
        norm = TwoSlopeNorm(vcenter=0.0, vmin=min(-floor_db, -high), vmax=high)
        cmap = "RdBu_r"
    else:
        norm, cmap = Normalize(vmin=top - floor_db, vmax=top), "viridis"
    # segments between consecutive speeds of each line, coloured by their mean level
    order = np.argsort(speeds, kind="stable")
    x, y, c = speeds[order], freq[order], level[order]
    segments = np.stack([np.stack([np.broadcast_to(x[:-1, None], y[:-1].shape), y[:-1]], -1),
                         np.stack([np.broadcast_to(x[1:, None], y[1:].shape), y[1:]], -1)],
                        axis=-2).reshape(-1, 2, 2)
    a, b = c[:-1], c[1:]
    colour = np.where(np.isnan(a), b, np.where(np.isnan(b), a, (a + b) / 2)).ravel()
    keep = np.isfinite(colour)
    # the segments in log10 of frequency with the log axis's affine part as transform:
    # thousands of paths, each through the log transform in Python otherwise; positions
    # as the axis's own log transform puts them (<= 0: -1000)
    ax.set_yscale("log")
    drawn, level = segments[keep], colour[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        drawn[..., 1] = np.where(drawn[..., 1] > 0, np.log10(drawn[..., 1]), -1000.0)
    paths, levels = _paths_by_colour(drawn, level, norm, cmap)
    lines = LineCollection(paths, array=levels, cmap=cmap, norm=norm, linewidths=1.0,
                           capstyle="round", transform=ax.transLimits + ax.transAxes)
    ax.add_collection(lines, autolim=False)
    bar = fig.colorbar(lines, ax=ax, extend="min")
    if mask is not None:
        bar.set_label((f"base {axis} " if axis in _UNITS else "") + "level re mask (dB; > 0 "
                      "exceeds)")
        bar.ax.axhline(0.0, color="k", lw=1.5)
    else:
        bar.set_label((f"base {axis} " if axis in _UNITS else "")
                      + f"(dB re 1 {_unit(axis)})")
    if len(x):
        ax.set_xlim(x.min(), x.max() if x.max() > x.min() else x.min() + 1.0)
    positive = freq[freq > 0]
    if band_hz is not None:
        lo, hi = (float(v) for v in band_hz)
        ax.set_ylim(lo / BAND_MARGIN, hi * BAND_MARGIN)
        for edge in (lo, hi):
            ax.axhline(edge, color="k", lw=0.8, ls="--")
        for span in ((lo / BAND_MARGIN, lo), (hi, hi * BAND_MARGIN)):
            ax.axhspan(*span, color="0.85", alpha=0.8, zorder=0.5, lw=0)
    elif positive.size:
        ax.set_ylim(positive.min(), positive.max())
    ax.set_xlabel("wheel speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(title or f"{result.source}: {_title(axis)}", y=1.0)
    lean_log_minor(ax)
    if own:
        place_panels(fig, 1, 1, **WATERFALL_MARGINS)
    return fig


def _paths_by_colour(segments, level, norm, cmap):
    """Segments gathered into one polyline per colour they are drawn in, quietest first.

    A waterfall's tens of thousands of two-point segments take at most the colour map's
    256 colours (and its under colour). Each colour's segments become one polyline broken
    by NaN rows (one path, drawn as its pieces), so that the figure draws a few hundred
    paths instead of one per segment and looks the same: each polyline takes the level of
    its loudest segment, which the colour map shows in their common colour, and the
    loudest are drawn on top.

    Parameters
    ----------
    segments : ndarray, shape (n, 2, 2)
        Each segment's two points.
    level : ndarray, shape (n,)
        Each segment's colour value (finite).
    norm : matplotlib.colors.Normalize
    cmap : str
        The colour map's name.

    Returns
    -------
    polylines : list of ndarray, shape (3 m, 2)
        ``m`` segments each followed by a NaN row.
    levels : ndarray
        The value each polyline is coloured by.
    """
    import matplotlib

    if not len(level):
        return [], np.empty(0)
    rgba = matplotlib.colormaps[cmap](norm(level), bytes=True)
    colours, which = np.unique(np.ascontiguousarray(rgba).view(np.uint32).ravel(),
                               return_inverse=True)
    top = np.full(len(colours), -np.inf)
    np.maximum.at(top, which, level)
    rank = np.empty(len(colours), int)
    rank[np.argsort(top, kind="stable")] = np.arange(len(colours))
    order = np.argsort(rank[which], kind="stable")
    pieces = np.concatenate([segments[order], np.full((len(order), 1, 2), np.nan)], axis=1)
    ends = np.cumsum(np.bincount(rank[which], minlength=len(colours)))[:-1]
    return ([p.reshape(-1, 2) for p in np.split(pieces, ends)],
            np.sort(top))


def plot_waterfalls(result, title: str | None = None, *, outputs=None, requirement=None,
                    band_hz=None):
    """Campbell plots of the first wheel of a result, one subplot per output.

    Parameters
    ----------
    result : BudgetResult
    title : str, optional
    outputs : sequence of str, optional
        The outputs to draw (default all of the wheel's: base ``Fx`` ... ``Mz``, then a
        structure's outputs).
    requirement : Requirement, optional
        Its amplitude masks colour their outputs' panels against the mask
        (:func:`plot_waterfall`).
    band_hz : (float, float), optional
        The band marked on each panel (default the result's ``band_hz``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    w = result.waterfalls[0]
    outputs = list(w.outputs if outputs is None else
                   ([outputs] if isinstance(outputs, str) else outputs))
    for axis in outputs:
        if axis not in w.outputs:
            raise ModelError(f"outputs: {shown(axis)} is not an output of this result "
                             f"(valid: {', '.join(w.outputs)})")
    if not outputs:
        raise ModelError("outputs: no output given")
    band = getattr(result, "band_hz", None) if band_hz is None else band_hz
    masks = getattr(requirement, "masks", None) or {}
    cols = min(len(outputs), 3)
    rows = -(-len(outputs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(outputs):]:
        ax.set_visible(False)
    for ax, axis in zip(axes.ravel(), outputs):
        plot_waterfall(w, axis=axis, ax=ax, title=_title(axis), band_hz=band,
                       mask=masks.get(axis))
    place_panels(fig, rows, cols, title=title or f"{result.label}: {w.source}",
                 **WATERFALL_MARGINS)
    return fig
