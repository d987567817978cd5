"""Bode curves in the paper's style: magnitude (dB) against frequency (Hz, log axis),
with the phase below it for small selections (after python-control's ``bode_plot``).

Several entries go in a matrix of subplots like Figs. 12 and 13. Overlaid curves take one
colour per model and one line style per boundary condition (:func:`curve_styles`); legends
sit in a row of their own below the panels (:func:`figure_legend`).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .conventions import DIAGONAL, INPUTS, MOTIONS, OUTPUTS, transfer_unit
from .errors import ModelError


def entry_label(i: int, j: int) -> str:
    """``H11: Fx in -> Fx out`` style label.

    Parameters
    ----------
    i, j : int
        1-based row (output) and column (input) indices.

    Returns
    -------
    str
    """
    return f"H{i}{j}: {INPUTS[j - 1]} in -> {OUTPUTS[i - 1]} out"


#: Curves this far (dB) below the largest plotted level are round-off of an entry that is
#: zero by symmetry: they are drawn as such, not autoscaled into data.
ROUND_OFF_DB = 200.0


def plain_text(text) -> str:
    """A label that matplotlib shows literally: no mathtext, and kept in legends.

    ``$`` is escaped (it would start mathtext), a leading ``_`` (which hides a legend
    entry) is preceded by a space, and very long labels are cut.

    Parameters
    ----------
    text : str
        Any label, e.g. a model name from a file.

    Returns
    -------
    str
    """
    text = str(text).replace("$", r"\$")
    if len(text) > 120:
        text = text[:117] + "..."
    return " " + text if text.startswith("_") else text


def _grid(entries):
    """Rows and columns of subplots and the place of each entry.

    The whole matrix (all 36 entries, or any full set of rows and columns) is drawn as
    its matrix; other selections fill a grid of up to three columns.
    """
    rows = sorted({i for i, _ in entries})
    cols = sorted({j for _, j in entries})
    if len(entries) > 3 and len(rows) * len(cols) == len(entries):
        return len(rows), len(cols), [(rows.index(i), cols.index(j)) for i, j in entries]
    count = len(entries)
    ncols = count if count <= 3 else 2 if count == 4 else 3
    return (math.ceil(count / ncols), ncols, [(k // ncols, k % ncols) for k in range(count)])


def _signal_label(response, i: int, j: int) -> str:
    """The paper's H_ij label for today's H, else ``output per input`` by signal name."""
    inputs = getattr(response, "inputs", None)
    outputs = getattr(response, "outputs", None)
    if inputs is None or (tuple(inputs) == tuple(f"payload_{c}" for c in INPUTS)
                          and tuple(outputs) == tuple(f"base_{c}" for c in OUTPUTS)):
        return entry_label(i, j)
    return f"{outputs[i - 1]} per {inputs[j - 1]}"


def _entry_unit(response, i: int, j: int) -> str:
    inputs = getattr(response, "inputs", None) or [f"payload_{c}" for c in INPUTS]
    outputs = getattr(response, "outputs", None) or [f"base_{c}" for c in OUTPUTS]
    return transfer_unit(outputs[i - 1], inputs[j - 1])


#: Line style of each boundary condition where curves of several are overlaid; the
#: colour marks the model (:func:`curve_styles`).
BC_LINESTYLES = {"pin-slider": "-", "pin-pin": "--", "mixed": "-.", "compliant": ":"}
#: Marker of each boundary condition (time-domain points, tonal lines).
BC_MARKERS = {"pin-slider": "o", "pin-pin": "s", "mixed": "^", "compliant": "D"}
#: Phase drawn by default up to this many entries (one row of panels).
PHASE_ENTRIES = 3


def curve_styles(models, bcs) -> list:
    """Line properties of overlaid curves: one colour per model, one line style per BC.

    Parameters
    ----------
    models : sequence of str
        The model (name) of each curve.
    bcs : sequence of str
        The boundary condition of each curve (:data:`BC_LINESTYLES`; others take the
        remaining styles in order of appearance).

    Returns
    -------
    list of dict
        Per curve ``{"color": "C<k>", "linestyle": ..., "marker": ...}``: ``color`` and
        ``linestyle`` for the line, ``marker`` for its points.

    Examples
    --------
    >>> [s["color"] + s["linestyle"] for s in curve_styles(["a", "a", "b"],
    ...                                                     ["pin-slider", "pin-pin"] * 2)]
    ['C0-', 'C0--', 'C1-']
    """
    models, bcs = list(models), list(bcs)
    names = list(dict.fromkeys(models))
    spare = [ls for ls in ("-", "--", "-.", ":") if ls not in BC_LINESTYLES.values()] \
        or ["-.", ":"]
    other = {}
    for bc in bcs:
        if bc not in BC_LINESTYLES and bc not in other:
            other[bc] = spare[len(other) % len(spare)]
    return [{"color": f"C{names.index(m) % 10}",
             "linestyle": BC_LINESTYLES.get(bc, other.get(bc, "-")),
             "marker": BC_MARKERS.get(bc, "o")} for m, bc in zip(models, bcs)]


def figure_legend(fig, axes, fontsize: float = 7, ncol=None):
    """One legend for the whole figure, in a row of its own below the panels.

    The entries of every axes are gathered, each label once, and placed outside the
    axes (``loc="outside lower center"`` of constrained layout), so that no legend
    covers a curve.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure with constrained layout.
    axes : sequence of matplotlib.axes.Axes
        Where to gather the entries from.
    fontsize : float
    ncol : int, optional
        Columns of the legend (default up to 4).

    Returns
    -------
    matplotlib.legend.Legend or None
        None when no axes has a labelled artist.
    """
    handles, labels = [], []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if not handles:
        return None
    ncol = ncol or min(len(labels), 4 if max(len(t) for t in labels) < 40 else 2)
    if fig.get_layout_engine() is None:  # placed by place_panels
        return fig.legend(handles, labels, loc="lower center", ncol=ncol,
                          fontsize=fontsize, frameon=False, borderaxespad=0.3)
    return fig.legend(handles, labels, loc="outside lower center", ncol=ncol,
                      fontsize=fontsize, frameon=False)


#: Margins of a figure laid out by :func:`place_panels` (inches): the figure's edges to
#: the panels' (``left``, ``right``, ``bottom``, ``top``), and the gaps between panels
#: (``wspace``, ``hspace``). They hold what a panel carries around it: a y label and
#: tick labels up to about 0.6 in wide on the left (a log axis of less than a decade
#: labels its minor ticks, ``4 x 10^-3``), a title above, tick labels and an x label
#: below.
PANEL_MARGINS = {"left": 0.9, "right": 0.2, "bottom": 0.55, "top": 0.3, "wspace": 1.0,
                 "hspace": 0.5}
#: :data:`PANEL_MARGINS` of a matrix of small Bode panels (more than 12: their titles and
#: y labels are smaller).
SMALL_PANEL_MARGINS = {"left": 0.75, "wspace": 0.8, "hspace": 0.4}
#: The height a figure title takes above the panels (inches; ``fig.suptitle``, placed
#: 0.08 in below the figure's top edge).
SUPTITLE_HEIGHT = 0.35


def place_panels(fig, rows: int, cols: int, *, legend=None, title=None, **margins) -> None:
    """Lay out a figure's grid of panels at margins fixed in inches (no layout engine).

    Constrained layout measures every tick label of every panel twice, and makes the
    figure be drawn once more before it is saved: in a budget's figures that is about
    half their time. A grid of panels whose labels have known sizes is placed here by
    arithmetic instead: its panels at :data:`PANEL_MARGINS` (or the given margins), the
    legend of :func:`figure_legend` (measured: a few texts) in a row below them, the
    figure title above them. Call it once the panels are drawn. (Panel titles set with
    ``y=1.0`` are placed, not measured: matplotlib otherwise lays out an axes's tick
    labels to see whether they reach above it.)

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Without a layout engine; its panels from ``fig.subplots`` (colour bars made
        from a panel with ``fig.colorbar`` move with it).
    rows, cols : int
        The grid.
    legend : matplotlib.legend.Legend, optional
        A figure legend at ``loc="lower center"``.
    title : str, optional
        The figure title (``fig.suptitle``, set here), shown as written (no mathtext).
    **margins : float
        Margins to change (inches; keys of :data:`PANEL_MARGINS`).
    """
    m = {**PANEL_MARGINS, **margins}
    width, height = fig.get_size_inches()
    if title:
        fig.suptitle(plain_text(title), y=1 - 0.08 / height, va="top")
    bottom, top = m["bottom"], m["top"] + (SUPTITLE_HEIGHT if title else 0.0)
    if legend is not None:
        bottom += legend.get_window_extent().height / fig.dpi  # any backend's renderer
    panel_w = (width - m["left"] - m["right"] - (cols - 1) * m["wspace"]) / cols
    panel_h = (height - bottom - top - (rows - 1) * m["hspace"]) / rows
    if panel_w <= 0 or panel_h <= 0:
        raise ModelError(f"figure: {width:g} x {height:g} in is too small for {rows} x "
                         f"{cols} panels and their margins")
    fig.subplots_adjust(left=m["left"] / width, right=1 - m["right"] / width,
                        bottom=bottom / height, top=1 - top / height,
                        wspace=m["wspace"] / panel_w, hspace=m["hspace"] / panel_h)


#: A log axis spanning at least this many decades when :func:`lean_log_minor` is called
#: has its minor ticks (and grid) drawn as line collections (a shorter one keeps
#: matplotlib's minor ticks: they carry its labels).
LEAN_DECADES = 1.5


def log_grid(ax, **style) -> None:
    """The major and minor grid of an axes, its log axes' minor ones drawn lean
    (:func:`lean_log_minor`). Call it after the scales and the data are set.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    **style
        Grid line properties (default ``alpha=0.3``), as ``ax.grid`` takes them.
    """
    style = style or {"alpha": 0.3}
    ax.grid(True, which="both", **style)
    lean_log_minor(ax, grid=style)


def lean_log_minor(ax, grid=None) -> None:
    """An axes's log axes with their minor ticks (and minor grid) as line collections.

    Each minor tick of a log axis is a matplotlib ``Tick`` (three lines and two labels),
    created and laid out again at every draw: in a figure of many log panels they are
    most of its drawing time (the 6 x 6 Bode matrix has about 1700, the budget's six
    panels about 600). Here a log axis spanning at least :data:`LEAN_DECADES` decades
    drops them; its minor tick marks, and with ``grid`` its minor grid lines, are each
    one line collection instead, placed at each draw where the axis's own minor locator
    puts them in its view then, and drawn as matplotlib draws them (the
    ``xtick.minor.*`` and ``grid.*`` settings): the figure looks the same. (Over more
    than a decade matplotlib labels no minor tick.) Call it after the scales and the
    data are set.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    grid : dict, optional
        The minor grid's line properties (as ``ax.grid`` takes them); None: no grid.
    """
    from matplotlib.ticker import NullLocator

    for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
        if axis.get_scale() != "log":
            continue
        ax.autoscale_view()
        lo, hi = sorted(axis.get_view_interval())
        if not (lo > 0 and math.log10(hi / lo) >= LEAN_DECADES):
            continue
        locator = axis.get_minor_locator()
        axis.set_minor_locator(NullLocator())
        kind = _minor_lines_type()
        ax.add_collection(kind(ax, name, locator, None), autolim=False)
        if grid is not None:
            ax.add_collection(kind(ax, name, locator, grid), autolim=False)


@functools.cache
def _minor_lines_type():
    """The line collection of :func:`lean_log_minor` (defined on first use: matplotlib is
    imported only when a figure is drawn)."""
    import matplotlib as mpl
    import matplotlib.transforms as mtransforms
    from matplotlib.collections import LineCollection

    class MinorLogLines(LineCollection):
        """One log axis's minor tick marks (``grid`` None) or minor grid lines, placed
        from its view at each draw."""

        def __init__(self, ax, name, locator, grid):
            self._ax, self._name, self._locator, self._grid = ax, name, locator, grid
            blend = mtransforms.blended_transform_factory
            transform = (blend(ax.transData, ax.transAxes) if name == "x"
                         else blend(ax.transAxes, ax.transData))
            rc = mpl.rcParams
            if grid is None:
                props = {"color": rc[f"{name}tick.color"],
                         "linewidth": rc[f"{name}tick.minor.width"], "linestyle": "-",
                         "alpha": None}
            else:
                props = {"color": rc["grid.color"], "linewidth": rc["grid.linewidth"],
                         "linestyle": rc["grid.linestyle"], "alpha": rc["grid.alpha"]}
                aliases = {"c": "color", "lw": "linewidth", "ls": "linestyle"}
                props.update({aliases.get(k, k): v for k, v in grid.items()})
            super().__init__([], transform=transform, colors=props["color"],
                             linewidths=props["linewidth"], linestyles=props["linestyle"],
                             alpha=props["alpha"], zorder=1.4 if grid is not None else 2.4,
                             clip_on=grid is not None, capstyle="butt")

        def draw(self, renderer):
            axis = self._ax.xaxis if self._name == "x" else self._ax.yaxis
            lo, hi = sorted(axis.get_view_interval())
            v = np.empty(0)
            if axis.get_scale() == "log" and lo > 0:
                v = np.asarray(self._locator.tick_values(lo, hi), float)
                v = v[(v >= lo * (1 - 1e-10)) & (v <= hi * (1 + 1e-10))]
            if self._grid is not None:
                ends = np.array([0.0, 1.0])
            else:  # marks of the minor tick size across the lower or left spine
                rc = mpl.rcParams
                across = self._ax.bbox.height if self._name == "x" else self._ax.bbox.width
                size = renderer.points_to_pixels(rc[f"{self._name}tick.minor.size"]) / across
                direction = rc[f"{self._name}tick.direction"]
                ends = {"in": np.array([0.0, size]), "inout": np.array([-size, size]) / 2}.get(
                    direction, np.array([-size, 0.0]))
            self.set_segments([np.column_stack([np.full(2, x), ends]) if self._name == "x"
                               else np.column_stack([ends, np.full(2, x)]) for x in v])
            super().draw(renderer)

    return MinorLogLines


def _axes_for(ax, count: int, phase: bool):
    """The caller's axes as ``[(magnitude, phase or None)]`` per entry, or a ModelError."""
    flat = list(np.ravel(np.asarray(ax, dtype=object)))
    need = count * (2 if phase else 1)
    if len(flat) != need:
        raise ModelError(f"ax: {len(flat)} axes given, {need} needed for {count} entries"
                         + (" with phase (shape (2, n_entries): magnitudes, then phases)"
                            if phase else " (one magnitude axes an entry)"))
    if phase:
        return list(zip(flat[:count], flat[count:]))
    return [(a, None) for a in flat]


def plot_transfer_matrix(responses, entries=None, labels=None, markers=None, title=None, *,
                         phase=None, ax=None, frequency_limits_hz=None, styles=None,
                         legend=True):
    """Bode plot of chosen H entries for one or more frequency responses.

    After python-control's ``bode_plot``: a magnitude panel (dB re 1 in the entry's
    unit, e.g. ``(m/s^2)/N``) and, optionally, a phase panel (degrees, unwrapped)
    below it, against frequency in Hz on a log axis; the figure is returned. Entries
    that are zero by symmetry (every curve more than :data:`ROUND_OFF_DB` below the
    largest plotted level) are drawn as an empty panel marked "zero (symmetry)" rather
    than autoscaled round-off. On a new figure the legend is a row of its own below
    the panels, never over a curve.

    Parameters
    ----------
    responses : sequence of FrequencyResponse
        Curves to overlay (e.g. two boundary conditions).
    entries : sequence of (int, int), optional
        1-based (row, column) pairs; default the diagonal. All 36 give the 6x6 matrix.
    labels : sequence of str, optional
        Legend labels, default each response's ``label``.
    markers : sequence of dict, optional
        Extra points: each ``{"entry": (i, j), "frequency_hz": [...], "db": [...],
        "label": str}`` drawn as markers on the matching subplot; optional keys
        ``"phase_deg"`` (points on the phase panel), ``"response"`` (index of the
        response whose colour the markers take; default the only response's, else
        black) and ``"marker"`` (a matplotlib marker, default ``"o"``).
    title : str, optional
        Figure title.
    phase : bool, optional
        Draw the phase panels. Default: on for up to :data:`PHASE_ENTRIES` entries
        (one row of panels), off for larger selections such as the diagonal or the
        whole matrix.
    ax : matplotlib.axes.Axes or array_like of Axes, optional
        Axes to draw in instead of a new figure: one magnitude axes an entry, in the
        order of ``entries``; with ``phase``, shape ``(2, n_entries)`` (magnitudes in
        the first row, phases in the second). The legend then goes on the first
        magnitude axes (``loc="best"``).
    frequency_limits_hz : (float, float), optional
        Frequency axis limits (Hz); default the range of the responses.
    styles : sequence of dict, optional
        Line properties per response (e.g. from :func:`curve_styles`: colour by model,
        line style by boundary condition); default the colour cycle.
    legend : bool
        Draw the legend.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import hexlin                                            # doctest: +SKIP
    >>> H = hexlin.linearize(hexlin.preset("hexapod2")).transfer_matrix(f)  # doctest: +SKIP
    >>> fig = plot_transfer_matrix([H], entries=[(3, 3)], frequency_limits_hz=(1, 100))
    ... # doctest: +SKIP
    """
    entries = list(entries or DIAGONAL)
    labels = list(labels or [r.label for r in responses])
    styles = list(styles) if styles is not None else [{} for _ in responses]
    if len(styles) != len(responses):
        raise ModelError(f"styles: {len(styles)} given for {len(responses)} responses")
    phase = len(entries) <= PHASE_ENTRIES if phase is None else bool(phase)
    lo, hi = _frequency_limits(responses, frequency_limits_hz)
    nrows, ncols, places = _grid(entries)
    small = nrows * ncols > 12
    if ax is None:
        fig, panels = _new_panels(nrows, ncols, places, phase, small)
    else:
        panels = _axes_for(ax, len(entries), phase)
        fig = panels[0][0].figure
    levels = {e: [r.magnitude_db()[:, e[0] - 1, e[1] - 1] for r in responses] for e in entries}
    top = max(float(np.nanmax(c)) for curves in levels.values() for c in curves)
    for (i, j), (row, col), (mag, ph) in zip(entries, places, panels):
        zero = all(float(np.nanmax(c)) < top - ROUND_OFF_DB for c in levels[(i, j)])
        for a in (mag, ph):
            if a is not None:
                _log_panel(a, zero)
        if not zero:
            _draw_curves(mag, ph, responses, levels[(i, j)], labels, styles, (i, j))
            _draw_markers(mag, ph, markers, responses, styles, (i, j))
            if ph is not None:
                _phase_ticks(ph)
        _label_panel(mag, ph, responses[0], (i, j), zero, small, (lo, hi))
        for a in (mag, ph):
            if a is not None:
                log_grid(a)
        bottom = ph if ph is not None else mag
        if ax is not None or row == nrows - 1 or (row + 1, col) not in places:
            bottom.set_xlabel("Frequency (Hz)")
            bottom.tick_params(labelbottom=True)
    below = figure_legend(fig, [m for m, _ in panels]) if legend and ax is None else None
    if legend and ax is not None:
        for m, _ in panels:
            if m.get_legend_handles_labels()[0]:
                m.legend(fontsize=7, loc="best")
                break
    if ax is None and not phase:
        place_panels(fig, nrows, ncols, legend=below, title=title,
                     **(SMALL_PANEL_MARGINS if small else {}))
    elif title:
        fig.suptitle(plain_text(title))
    return fig


def _frequency_limits(responses, frequency_limits_hz):
    """The frequency axis (Hz): the given limits, checked, or the responses' range."""
    if frequency_limits_hz is not None:
        lo, hi = (float(x) for x in frequency_limits_hz)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise ModelError("frequency_limits_hz: must be (fmin, fmax) with 0 < fmin < fmax "
                             f"(Hz), got {frequency_limits_hz!r}")
        return lo, hi
    return (min(float(np.min(r.frequency_hz)) for r in responses),
            max(float(np.max(r.frequency_hz)) for r in responses))


def _new_panels(nrows: int, ncols: int, places, phase: bool, small: bool):
    """A new figure and its ``(magnitude, phase or None)`` axes, one pair a place of
    :func:`_grid`; the unused cells hidden."""
    import matplotlib.pyplot as plt

    size = (2.6, 1.9) if small else (4.2, 2.9)
    heights = [2.0, 1.1] * nrows if phase else [1.0] * nrows
    # magnitude panels alone are placed at fixed margins (place_panels); a magnitude and
    # its phase below it are closer than two entries, which constrained layout keeps
    fig, grid = plt.subplots(len(heights), ncols, squeeze=False, sharex=True,
                             figsize=(size[0] * ncols,
                                      size[1] * nrows * (1.55 if phase else 1.0) + 0.5),
                             gridspec_kw={"height_ratios": heights},
                             layout="constrained" if phase else None)
    step = 2 if phase else 1
    panels = [(grid[step * row][col], grid[step * row + 1][col] if phase else None)
              for row, col in places]
    used = {(step * row + k, col) for row, col in places for k in range(step)}
    for r in range(len(heights)):
        for c in range(ncols):
            if (r, c) not in used:
                grid[r][c].set_visible(False)
    return fig, panels


def _log_panel(a, zero: bool) -> None:
    """A log frequency axis (its grid drawn once its limits are set, :func:`log_grid`); an
    entry zero by symmetry is marked so."""
    a.set_xscale("log")
    if zero:
        a.text(0.5, 0.5, "zero (symmetry)", transform=a.transAxes, ha="center",
               va="center", color="0.5", fontsize=8)
        a.set_yticks([])


def _draw_curves(mag, ph, responses, curves, labels, styles, entry) -> None:
    """One entry's magnitude (and unwrapped phase) of every response."""
    i, j = entry
    for response, curve, label, style in zip(responses, curves, labels, styles):
        line_style = {k: v for k, v in style.items() if k != "marker"}
        (line,) = mag.semilogx(response.frequency_hz, curve, label=plain_text(label),
                               **line_style)
        if ph is not None:
            H = response.H[:, i - 1, j - 1]
            ph.semilogx(response.frequency_hz, np.degrees(np.unwrap(np.angle(H))),
                        color=line.get_color(), linestyle=line.get_linestyle())


def _draw_markers(mag, ph, markers, responses, styles, entry) -> None:
    """The extra points of ``markers`` that belong to ``entry``, in their curve's colour."""
    for marker in markers or []:
        if tuple(marker["entry"]) != entry:
            continue
        k = marker.get("response", 0 if len(responses) == 1 else None)
        color = (styles[k].get("color") or mag.get_lines()[k].get_color()
                 if k is not None else "k")
        look = dict(linestyle="none", marker=marker.get("marker", "o"), mfc="none",
                    color=color, clip_on=False)  # points at the limits stay whole
        mag.semilogx(marker["frequency_hz"], marker["db"],
                     label=plain_text(marker.get("label", "time domain")), **look)
        if ph is not None and marker.get("phase_deg") is not None:
            # the curves are unwrapped: each point goes to the turn of its curve
            fm = np.asarray(marker["frequency_hz"], float)
            near = ph.get_lines()[k if k is not None else 0]
            ref = np.interp(np.log(fm), np.log(near.get_xdata()), near.get_ydata())
            p = np.asarray(marker["phase_deg"], float)
            ph.semilogx(fm, p + 360.0 * np.round((ref - p) / 360.0), **look)


def _phase_ticks(ph) -> None:
    """Phase ticks every 90 or 180 degrees when the curves span up to three turns."""
    from matplotlib.ticker import MultipleLocator

    span = np.ptp(np.concatenate([line.get_ydata() for line in ph.get_lines()]))
    if span <= 1080:
        ph.yaxis.set_major_locator(MultipleLocator(90 if span <= 540 else 180))


def _label_panel(mag, ph, response, entry, zero: bool, small: bool, limits) -> None:
    """Title, axis labels (the entry's unit) and frequency limits of one entry's panels."""
    i, j = entry
    unit = _entry_unit(response, i, j)
    mag.set_title(_signal_label(response, i, j), fontsize=8 if small else 9, y=1.0)
    mag.set_xlim(*limits)
    if not zero:
        mag.set_ylabel(f"|H| (dB re 1 {unit})" if unit else "Magnitude (dB)",
                       fontsize=7 if small else None)
        if ph is not None:
            ph.set_ylabel("Phase (deg)", fontsize=7 if small else None)
    if ph is not None:
        ph.set_xlim(*limits)


def plot_modes(modes, ax=None):
    """Bar chart of mode shapes over x, y, z, rx, ry, rz, one group per mode.

    Parameters
    ----------
    modes : Modes
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 3))
    else:
        fig = ax.figure
    n = modes.shapes.shape[1]
    width = 0.8 / len(MOTIONS)
    for k, motion in enumerate(MOTIONS):
        ax.bar(np.arange(n) + (k - 2.5) * width, modes.shapes[k], width, label=motion)
    ax.set_xticks(np.arange(n), [f"{f:.3g} Hz" for f in modes.frequencies_hz])
    ax.set_ylabel("Mode shape (normalised)")
    ax.legend(ncol=6, fontsize=8)
    fig.tight_layout()
    return fig


def wrong_way_struts(manipulator) -> list:
    """Indices of the links whose base joint is above their pin (z of the space frame).

    Parameters
    ----------
    manipulator : Manipulator

    Returns
    -------
    list of int
    """
    return [i for i, link in enumerate(manipulator.links) if link.points_away_from_base]


def plot_geometry(manipulator, ax=None, *, legend=True, extent_m=None):
    """Draw the model in 3D at rest (space frame, m).

    Black dot: payload CM (the origin); blue: pins and the pin polygon; grey: base
    joints and the base polygon; struts as lines (red when pointing away from the
    base); the space-frame axes x, y, z at the CM; a cross at the reference point G.

    Parameters
    ----------
    manipulator : Manipulator
        The model to draw.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Axes to draw in (``projection="3d"``); default a new figure.
    legend : bool
        Draw the legend: on a new figure a row below the drawing, in given axes at
        their upper left.
    extent_m : float, optional
        Side of the drawn cube (m), the same on x, y and z (equal aspect); default 1.2
        times the model's largest extent. Give several drawings one value to compare
        them at one scale (:func:`plot_geometries`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    own = ax is None
    if own:
        fig = plt.figure(figsize=(5.5, 5.6), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    pins = np.array([link.pin for link in manipulator.links])
    joints = np.array([link.base_joint for link in manipulator.links])
    wrong = set(wrong_way_struts(manipulator))
    for i, (p, b) in enumerate(zip(pins, joints)):
        ax.plot(*zip(p, b), color="tab:red" if i in wrong else "tab:orange", lw=2.5,
                label=("strut" if i == 0 else None))
    loop = np.vstack([pins, pins[:1]])
    ax.plot(*loop.T, color="tab:blue", lw=0.8)
    ax.scatter(*pins.T, color="tab:blue", s=22, label="pins")
    loop = np.vstack([joints, joints[:1]])
    ax.plot(*loop.T, color="0.5", lw=0.8)
    ax.scatter(*joints.T, color="0.3", marker="s", s=22, label="base joints")
    ax.scatter([0], [0], [0], color="k", s=40, label="payload CM")
    g = manipulator.reference_point
    ax.scatter(*g, color="tab:green", marker="x", s=40, label="G")
    points = np.vstack([pins, joints, np.zeros((1, 3)), g[None]])
    size = float(np.ptp(points, axis=0).max()) or 1.0
    for k, (axis, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        tip = np.zeros(3)
        tip[k] = 0.25 * size
        ax.plot(*zip(np.zeros(3), tip), color=color, lw=1.0)
        ax.text(*(1.1 * tip), axis, color=color)
    centre = (points.max(axis=0) + points.min(axis=0)) / 2
    half = 0.6 * size if extent_m is None else 0.5 * float(extent_m)
    for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        setter(centre[k] - half, centre[k] + half)
    ax.set_box_aspect((1, 1, 1))  # equal data ranges in a cube: true proportions
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    title = plain_text(manipulator.name)
    if wrong:
        title += (f"\nwarning: {len(wrong)} strut(s) point away from the base\n"
                  "(base joint above its pin: angles in degrees?)")
        ax.title.set_color("tab:red")
    ax.set_title(title, fontsize=9)
    if legend and own:
        figure_legend(fig, [ax], ncol=3)
    elif legend:
        ax.legend(loc="upper left", fontsize=7)
    return fig


def geometry_extent(manipulator) -> float:
    """Side of the cube :func:`plot_geometry` draws a model in (m).

    Parameters
    ----------
    manipulator : Manipulator

    Returns
    -------
    float
        1.2 times the largest extent of pins, base joints, payload CM and G.
    """
    pins = np.array([link.pin for link in manipulator.links])
    joints = np.array([link.base_joint for link in manipulator.links])
    points = np.vstack([pins, joints, np.zeros((1, 3)), manipulator.reference_point[None]])
    return 1.2 * (float(np.ptp(points, axis=0).max()) or 1.0)


def plot_geometries(manipulators, titles=None, size: float = 4.5):
    """Several models side by side in 3D, at one scale, with one legend below.

    Every panel is a cube of the same side (the largest :func:`geometry_extent`), so
    the drawings have equal aspect and compare at a glance.

    Parameters
    ----------
    manipulators : sequence of Manipulator
    titles : sequence of str, optional
        Panel titles instead of the models' names.
    size : float
        Width of a panel (inches).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import dataclasses

    import matplotlib.pyplot as plt

    manipulators = list(manipulators)
    titles = list(titles) if titles is not None else [m.name for m in manipulators]
    extent = max(geometry_extent(m) for m in manipulators)
    fig = plt.figure(figsize=((size + 0.4) * len(manipulators), size + 0.8), layout="constrained")
    axes = []
    for j, (m, title) in enumerate(zip(manipulators, titles)):
        ax = fig.add_subplot(1, len(manipulators), j + 1, projection="3d")
        plot_geometry(dataclasses.replace(m, name=title), ax=ax, legend=False,
                      extent_m=extent)
        axes.append(ax)
    fig.get_layout_engine().set(wspace=0.12, w_pad=0.25)  # room for the z labels
    figure_legend(fig, axes, ncol=5)
    return fig

