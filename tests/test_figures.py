"""Figures a reviewer reads (issue 26, items 5-8), checked through their artists.

Legends sit outside the axes (their box overlaps no panel), overlaid curves take one
colour per model and one line style per boundary condition, markers take their line's
colour, Bode panels carry units and a phase row, waterfalls mark the band and the mask.
"""

import importlib
from collections import Counter

import numpy as np
import pytest

import hexlin

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _boxes(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # also for a figure made without pyplot
    canvas.draw()
    renderer = canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    axes = [ax.get_window_extent(renderer) for ax in fig.axes if ax.get_visible()]
    return [lg.get_window_extent(renderer) for lg in legends], axes


def assert_legends_outside(fig):
    """Every legend exists and its box overlaps no visible axes (so no curve)."""
    legends, axes = _boxes(fig)
    assert legends, "no legend"
    for lg in legends:
        for box in axes:
            assert not lg.overlaps(box), "a legend covers a panel"


def _capture(monkeypatch, module, name="plot_transfer_matrix"):
    """Record the figures a CLI draws (they are written by figure_writer): ``module`` is
    where the CLI finds ``name`` when it draws (it imports the figures then)."""
    figures = []
    original = getattr(module, name)

    def wrapped(*args, **kwargs):
        fig = original(*args, **kwargs)
        figures.append(fig)
        return fig

    monkeypatch.setattr(module, name, wrapped)
    return figures


# ------------------------------------------------------------------ units (item 6)

def test_signal_units_come_from_the_signal_names():
    from hexlin.conventions import signal_unit, transfer_unit

    assert signal_unit("payload_Fx") == "N" and signal_unit("base_My") == "N m"
    assert signal_unit("payload_Tz") == "N m" and signal_unit("payload_arx") == "rad/s^2"
    assert signal_unit("structure_instrument_x_acceleration") == "m/s^2"
    assert signal_unit("structure_instrument_x") == "m"
    assert signal_unit("strut3_elongation_rate") == "m/s"
    assert signal_unit("link2_Cz") == "N m" and signal_unit("nonsense") == ""
    assert transfer_unit("structure_instrument_x_acceleration", "payload_Fx") == "(m/s^2)/N"
    assert transfer_unit("base_Fx", "payload_Fx") == "N/N"
    assert transfer_unit("payload_x", "payload_Fx") == "m/N"
    assert transfer_unit("base_Mx", "payload_Fx") == "(N m)/N"


# ------------------------------------------------------------------ Bode (items 5, 6)

@pytest.fixture(scope="module")
def responses():
    f = np.logspace(-1, 3, 120)
    return [hexlin.linearize(hexlin.preset("hexapod2").with_bc(bc)).transfer_matrix(f)
            for bc in ("pin-slider", "pin-pin")]


def test_bode_magnitude_panels_are_laid_out_without_overlaps(responses):
    """The Bode figures of magnitudes alone (the command line's diagonal, the whole 6x6
    matrix with its panels zero by symmetry) are placed at fixed margins with nothing
    cut off or covered (:func:`assert_laid_out`, defined with the budget's figures)."""
    from hexlin.plot import plot_transfer_matrix

    assert_laid_out(plot_transfer_matrix(responses, title="hexapod2: |H| (physical "
                                         "moments about G)"))
    assert_laid_out(plot_transfer_matrix(
        responses, entries=[(i, j) for i in range(1, 7) for j in range(1, 7)],
        labels=["pin-slider", "pin-pin"], title="the whole matrix"))


def test_bode_has_units_phase_row_and_returns_its_figure(responses):
    from hexlin.plot import plot_transfer_matrix

    fig = plot_transfer_matrix(responses, entries=[(1, 1), (1, 5)])
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 4  # magnitude and phase of each entry
    labels = [ax.get_ylabel() for ax in axes]
    assert "|H| (dB re 1 N/N)" in labels and "|H| (dB re 1 N/(N m))" in labels
    assert labels.count("Phase (deg)") == 2
    assert all(ax.get_xscale() == "log" for ax in axes)
    # the larger selections stay magnitude only unless asked
    assert len([ax for ax in plot_transfer_matrix(responses).axes if ax.get_visible()]) == 6
    assert len([ax for ax in plot_transfer_matrix(responses, phase=True).axes
                if ax.get_visible()]) == 12


def test_bode_draws_into_given_axes_within_limits(responses):
    from hexlin.plot import plot_transfer_matrix

    fig, ax = plt.subplots(2, 1)
    out = plot_transfer_matrix(responses[:1], entries=[(3, 3)], ax=ax,
                               frequency_limits_hz=(1.0, 100.0))
    assert out is fig and len(fig.axes) == 2
    assert ax[0].get_xlim() == (1.0, 100.0) and ax[1].get_xlim() == (1.0, 100.0)
    assert ax[1].get_ylabel() == "Phase (deg)" and len(ax[1].get_lines()) == 1
    with pytest.raises(hexlin.ModelError, match="ax: 1 axes given, 2 needed"):
        plot_transfer_matrix(responses[:1], entries=[(3, 3)], ax=ax[0])


def test_bode_phase_is_the_phase_of_h(responses):
    from hexlin.plot import plot_transfer_matrix

    fig = plot_transfer_matrix(responses[:1], entries=[(3, 3)])
    line = fig.axes[1].get_lines()[0]
    H = responses[0].H[:, 2, 2]
    wrapped = (line.get_ydata() + 180.0) % 360.0 - 180.0
    assert np.allclose(np.exp(1j * np.radians(wrapped)), H / abs(H), atol=1e-9)


@pytest.mark.slow
def test_bode_on_a_structure_has_its_legend_outside_and_units(tmp_path, monkeypatch):
    from hexlin.cli import bode
    from hexlin.structure.examples import write_panel

    paths = write_panel(tmp_path / "panel", n_modes=8)
    figures = _capture(monkeypatch, importlib.import_module("hexlin.plot"))
    assert bode.main(["hexapod2", "--base", str(paths["modal"]), "--outputs",
                      "structure_acceleration", "--points", "60",
                      "--out", str(tmp_path / "out")]) == 0
    (fig,) = figures
    assert_legends_outside(fig)
    assert any("(m/s^2)/N" in ax.get_ylabel() for ax in fig.axes)


@pytest.mark.slow
def test_bode_cli_colour_by_model_style_by_bc_markers_in_line_colour(tmp_path, monkeypatch):
    from hexlin.cli import bode

    def fake_validate(manipulator, frequency_hz, entries, joint_moments):
        # the time-domain points, placed on the linear curve (the figure is checked)
        H = hexlin.linearize(manipulator, joint_moments=joint_moments) \
            .transfer_matrix(frequency_hz)
        return [{"entry": f"H{i}{j}", "frequency_hz": float(f),
                 "time_db": float(hexlin.conventions.magnitude_db(H.H[k, i - 1, j - 1])),
                 "linear_db": 0.0} for i, j in entries
                for k, f in enumerate(frequency_hz)], True

    monkeypatch.setattr(bode, "_validate", fake_validate)
    figures = _capture(monkeypatch, importlib.import_module("hexlin.plot"))
    assert bode.main(["--entries", "11,33", "--points", "40", "--fmin", "1", "--fmax", "100",
                      "--validate", "3", "--out", str(tmp_path)]) == 0
    (fig,) = figures
    assert_legends_outside(fig)
    mag = fig.axes[0]
    lines = [ln for ln in mag.get_lines() if ln.get_linestyle() != "None"]
    points = [ln for ln in mag.get_lines() if ln.get_linestyle() == "None"]
    assert len(lines) == 2 and len(points) == 2
    # one model: one colour; the two boundary conditions: two line styles
    assert lines[0].get_color() == lines[1].get_color()
    assert lines[0].get_linestyle() != lines[1].get_linestyle()
    for line, point in zip(lines, points):  # each BC's points in its line's colour
        assert matplotlib.colors.same_color(point.get_color(), line.get_color())
    assert points[0].get_marker() != points[1].get_marker()


def test_validation_plot_markers_take_the_line_colour(responses):
    from hexlin.timedomain.sweep import ValidationResult

    f = np.array([1.0, 10.0])
    lin = hexlin.linearize(hexlin.preset("hexapod2"))
    H = lin.transfer_matrix(f).H
    result = ValidationResult(frequency_hz=f, inputs=[0], outputs=[0], H_time=H,
                              H_linear=H, computed=np.ones((2, 6), bool), complete=True,
                              label="check", linear=lin)
    fig = result.plot(entries=[("base_Fx", "payload_Fx")])
    mag, ph = fig.axes[0], fig.axes[1]
    (line, point) = mag.get_lines()
    assert matplotlib.colors.same_color(point.get_color(), line.get_color())
    assert len(ph.get_lines()) == 2  # the time-domain phase too
    assert_legends_outside(fig)


def test_curve_styles_colour_by_model_and_style_by_bc():
    from hexlin.plot import curve_styles

    styles = curve_styles(["a", "a", "b", "b"], ["pin-slider", "pin-pin"] * 2)
    assert [s["color"] for s in styles] == ["C0", "C0", "C1", "C1"]
    assert [s["linestyle"] for s in styles] == ["-", "--", "-", "--"]


# ------------------------------------------------------------------ budget (items 5, 7)

@pytest.fixture(scope="module")
def wheel_budget(tmp_path_factory):
    from hexlin.budget import budget, example_path

    folder = tmp_path_factory.mktemp("wheels")
    sources = folder / "wheels.toml"
    sources.write_text(example_path("wheel_sources.toml").read_text()
                       .replace("speed_points = 200", "speed_points = 30"))
    return budget(["hexapod1", "hexapod2"], sources, bc="both", points=150,
                  requirement=example_path("wheel_requirement.toml"))


@pytest.mark.slow
def test_budget_lines_legend_outside_colour_by_model_style_by_bc(wheel_budget):
    fig = wheel_budget.plot("lines", title="lines")
    assert_legends_outside(fig)  # it covered the Fx mask and the hard-mounted curve
    fx = fig.axes[0]
    curves = {ln.get_label(): ln for ln in fx.get_lines()}
    a, b = curves["hexapod1, pin-slider"], curves["hexapod1, pin-pin"]
    c, d = curves["hexapod2, pin-slider"], curves["hexapod2, pin-pin"]
    assert a.get_color() == b.get_color() and c.get_color() == d.get_color()
    assert a.get_color() != c.get_color()
    assert a.get_linestyle() == c.get_linestyle() != b.get_linestyle() == d.get_linestyle()


def assert_laid_out(fig):
    """A figure laid out at fixed margins (:func:`hexlin.plot.place_panels`): every text
    (titles, axis and tick labels, legend, figure title) lies inside the figure, and
    none covers another text or a panel it does not belong to."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    assert fig.get_layout_engine() is None
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    page = fig.bbox.padded(1.0)
    boxes = []  # (owner, what, bbox)
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible():
            continue
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label]
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            texts += [t.label1 for t in axis.get_major_ticks()
                      if t.label1.get_visible() and lo <= t.get_loc() <= hi]
        boxes += [(k, t.get_text(), t.get_window_extent(renderer)) for t in texts
                  if t.get_visible() and t.get_text()]
    boxes += [(-1, "legend", lg.get_window_extent(renderer)) for lg in fig.legends]
    if fig._suptitle is not None:
        boxes.append((-2, "figure title", fig._suptitle.get_window_extent(renderer)))
    for owner, what, box in boxes:
        assert page.contains(box.x0, box.y0) and page.contains(box.x1, box.y1), \
            f"{what!r} is cut off"
    for i, (a, what_a, box_a) in enumerate(boxes):
        for b, what_b, box_b in boxes[i + 1:]:
            if a != b:
                assert not box_a.overlaps(box_b), f"{what_a!r} covers {what_b!r}"
        for k, ax in enumerate(fig.axes):
            if k != a and ax.get_visible():
                inner = ax.get_window_extent(renderer).padded(-1.0)
                assert not box_a.overlaps(inner), f"{what_a!r} covers a panel"


def test_panels_are_placed_on_any_backend(tmp_path):
    """place_panels measures the legend with the figure's own renderer: a PDF canvas
    (no Agg renderer) lays out the same margins as Agg."""
    from matplotlib.backends.backend_pdf import FigureCanvasPdf
    from matplotlib.figure import Figure

    from hexlin.plot import figure_legend, place_panels

    positions = []
    for canvas in (FigureCanvasPdf, None):
        fig = Figure(figsize=(13, 7))
        if canvas is not None:
            canvas(fig)
        axes = fig.subplots(2, 3)
        axes[0, 0].plot([1, 2], label="a curve")
        place_panels(fig, 2, 3, legend=figure_legend(fig, axes.ravel()), title="title")
        positions.append([ax.get_position().bounds for ax in fig.axes])
    np.testing.assert_allclose(positions[0], positions[1], atol=1e-3)
    fig.savefig(tmp_path / "panels.pdf")


def test_budget_figures_are_laid_out_without_overlaps(wheel_budget):
    from hexlin.budget.plot import plot_waterfall, plot_waterfalls

    r = wheel_budget.results[0]
    assert_laid_out(wheel_budget.plot("lines", title="line envelope over speed "
                                      "(black dashed: hard-mounted)"))
    assert_laid_out(plot_waterfalls(r, requirement=wheel_budget.requirement))
    assert_laid_out(plot_waterfalls(r, outputs=["Fx", "My"]))
    assert_laid_out(plot_waterfall(r.waterfalls[0], "Mz"))


@pytest.mark.slow
def test_budget_figures_on_a_structure_are_laid_out_without_overlaps(tmp_path):
    """Nine panels (the structure's outputs below the base's), broadband and wheel
    sources, a requirement: every figure of the budget's command line."""
    from hexlin.budget import budget, example_path
    from hexlin.budget.plot import plot_waterfalls
    from hexlin.structure.examples import write_panel

    write_panel(tmp_path)
    b = budget(["hexapod2"], example_path("all_sources.toml"), points=150,
               base=tmp_path / "panel_modes.toml",
               requirement=example_path("wheel_requirement.toml"))
    for kind in ("spectra", "cumulative", "lines"):
        assert_laid_out(b.plot(kind, title=f"{kind} on example panel (pale: rigid base)"))
    assert_laid_out(plot_waterfalls(b.results[0], requirement=b.requirement))


def _bands(ax):
    return [p for p in ax.patches if p.get_facecolor()[:3] != (1.0, 1.0, 1.0)]


def test_waterfall_marks_the_band_and_clips_to_it(wheel_budget):
    from hexlin.budget.plot import BAND_MARGIN, plot_waterfalls

    r = wheel_budget.results[0]
    fig = plot_waterfalls(r)
    ax = fig.axes[0]
    lo, hi = r.band_hz
    assert ax.get_ylim() == pytest.approx((lo / BAND_MARGIN, hi * BAND_MARGIN))
    edges = sorted(ln.get_ydata()[0] for ln in ax.get_lines())
    assert edges == pytest.approx([lo, hi])  # lines at the band's edges
    assert len(_bands(ax)) == 2  # the parts outside shaded


def test_waterfall_colours_against_the_mask(wheel_budget):
    from matplotlib.colors import TwoSlopeNorm

    from hexlin.budget.plot import plot_waterfall

    r = wheel_budget.results[0]
    w = r.waterfalls[0]
    mask = wheel_budget.requirement.masks["Fx"]
    fig = plot_waterfall(w, "Fx", band_hz=r.band_hz, mask=mask)
    (lines,) = [c for c in fig.axes[0].collections if c.get_array() is not None]
    assert isinstance(lines.norm, TwoSlopeNorm) and lines.norm.vcenter == 0.0
    assert "re mask" in fig.axes[1].get_ylabel()
    # the colour is the level against the mask: the loudest segment's colour is the
    # largest amplitude over the mask of the points inside the mask's range
    f = w.frequency_hz
    inside = (f >= mask.points[0, 0]) & (f <= mask.points[-1, 0])
    a = w.amplitude[..., 0]
    expected = np.max(20 * np.log10(a[inside & (a > 0)] / mask.level(f[inside & (a > 0)])))
    assert float(np.max(lines.get_array())) <= expected + 1e-9
    assert float(np.max(lines.get_array())) > expected - 3.0
    # without a mask: dB re 1 N, as before
    fig = plot_waterfall(w, "Fx")
    assert "dB re 1 N" in fig.axes[-1].get_ylabel()


def test_waterfall_lines_are_thin_curves_one_per_harmonic(wheel_budget):
    from hexlin.budget.plot import plot_waterfall

    w = wheel_budget.results[0].waterfalls[0]
    fig = plot_waterfall(w, "Mx", band_hz=(1.0, 1000.0))
    (lines,) = [c for c in fig.axes[0].collections if c.get_array() is not None]
    assert type(lines).__name__ == "LineCollection"
    assert max(lines.get_linewidths()) <= 1.0
    n_s, n_l = w.frequency_hz.shape
    # one polyline per colour, its two-point pieces apart by NaN rows
    pieces = np.concatenate([p.vertices for p in lines.get_paths()]).reshape(-1, 3, 2)
    assert np.isnan(pieces[:, 2]).all() and np.isfinite(pieces[:, :2]).all()
    assert len(pieces) <= (n_s - 1) * n_l
    # the segments are held in log10 of frequency with an affine transform: on screen
    # where the log axis puts the speeds and frequencies themselves
    ax = fig.axes[0]
    fig.canvas.draw()
    assert lines.get_transform().is_affine
    points = pieces[::97, :2].reshape(-1, 2)
    shown = lines.get_transform().transform(points)
    where = ax.transData.transform(np.column_stack([points[:, 0], 10 ** points[:, 1]]))
    np.testing.assert_allclose(shown, where, rtol=1e-9, atol=1e-6)
    speeds = np.asarray(w.speeds_rpm, float)
    assert {float(x) for x in points[:, 0]} <= set(speeds.tolist())
    f = np.asarray(w.frequency_hz, float).ravel()
    drawn = points[:, 1] > -1000.0  # a line at 0 Hz: where the log axis clips it
    nearest = np.abs(10 ** points[drawn, 1][:, None] / f[None, f > 0] - 1).min(axis=1)
    assert nearest.max() < 1e-12


def test_waterfall_polylines_are_its_segments_by_colour_quietest_first(wheel_budget):
    """The polylines of a waterfall hold every segment between consecutive speeds of a
    line exactly once, each in a polyline drawn in the colour of its own level (the mean
    of its two points), and the colours go from the quietest to the loudest."""
    from hexlin.budget.plot import plot_waterfall
    from hexlin.conventions import magnitude_db

    w = wheel_budget.results[0].waterfalls[0]
    fig = plot_waterfall(w, "Fy", band_hz=(1.0, 1000.0))
    (lines,) = [c for c in fig.axes[0].collections if c.get_array() is not None]
    levels = np.asarray(lines.get_array(), float)
    assert np.all(np.diff(levels) >= 0)
    colours = lines.to_rgba(levels)
    assert len({tuple(c) for c in np.round(colours, 12)}) == len(levels)
    # the expected segments and their colours, from the waterfall itself
    order = np.argsort(w.speeds_rpm, kind="stable")
    x = np.asarray(w.speeds_rpm, float)[order]
    y = np.asarray(w.frequency_hz, float)[order]
    c = magnitude_db(w.amplitude[..., w.outputs.index("Fy")], zero=np.nan)[order]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.nanmean(np.stack([c[:-1], c[1:]]), axis=0)
        f = np.where(y > 0, np.log10(y), -1000.0)
    expected = Counter()
    for s in range(len(x) - 1):
        for i in range(y.shape[1]):
            if np.isfinite(mean[s, i]):
                expected[(x[s], round(f[s, i], 9), x[s + 1], round(f[s + 1, i], 9),
                          tuple(lines.to_rgba(mean[s, i])))] += 1
    drawn = Counter()
    for k, path in enumerate(lines.get_paths()):
        for (x0, f0), (x1, f1) in path.vertices.reshape(-1, 3, 2)[:, :2]:
            drawn[(x0, round(f0, 9), x1, round(f1, 9), tuple(colours[k]))] += 1
    assert drawn == expected


def test_waterfalls_draw_the_outputs_asked_for(wheel_budget):
    from hexlin.budget.plot import plot_waterfalls

    r = wheel_budget.results[0]
    fig = plot_waterfalls(r, outputs=["Fx", "Mz"], requirement=wheel_budget.requirement)
    shown = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert shown == ["base Fx", "base Mz"]
    with pytest.raises(hexlin.ModelError, match="outputs: 'Qx' is not an output"):
        plot_waterfalls(r, outputs=["Qx"])


# ------------------------------------------------------------------ design (item 8)

@pytest.mark.slow
def test_design_geometry_has_one_scale_equal_aspect_and_its_legend_outside(tmp_path,
                                                                           monkeypatch):
    from types import SimpleNamespace

    from hexlin.design import outputs as design_study

    monkeypatch.setattr(design_study, "figure_writer", lambda make, dpi=100: make)
    models = [hexlin.preset("hexapod1"), hexlin.preset("hexapod2")]
    study = SimpleNamespace(objectives=[("isotropy", "max"), ("f1_hz", "max")],
                            parameters=[SimpleNamespace(name="hexapod.gamma")], name="s",
                            method="grid", base=SimpleNamespace(manipulator=models[1]),
                            bc=None, options=SimpleNamespace(budget=None))
    columns = {"isotropy": np.array([0.5, 0.7]), "f1_hz": np.array([2.0, 3.0])}
    writers = dict(design_study._figures(study, columns, np.array([True, True]),
                                         np.array([True, True]), [0, 1], [4, 7], models,
                                         {}, tmp_path))
    fig = writers[tmp_path / "geometry.png"]()
    assert_legends_outside(fig)
    panels = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(panels) == 2
    spans = {round(float(np.diff(lim)[0]), 12) for ax in panels
             for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())}
    assert len(spans) == 1  # equal data ranges on every axis of every design
    for ax in panels:
        aspect = ax.get_box_aspect()
        assert np.allclose(aspect, aspect[0])
    bode = writers[tmp_path / "bode.png"]()
    assert_legends_outside(bode)


# ------------------------------------------------------------------ notebooks (item 8)
# The notebooks' figures are drawn when tests/test_notebooks.py executes them; here their
# code is read: what the legends say and how the bars are drawn.

def _code(name):
    import json
    from pathlib import Path

    path = next((Path(__file__).parent.parent / "notebooks").glob(f"{name}_*.ipynb"))
    cells = json.loads(path.read_text())["cells"]
    return ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]


def test_notebook_01_bipod_legend_reads_as_from_to_not_a_difference():
    import re

    text = "\n".join(_code("01"))
    labels = re.findall(r'label=r?"([^"]*)"', text)
    assert any(r"F_{in} \to F_{axial}" in label for label in labels)
    assert not [label for label in labels if re.search(r"F(_\{in\})?\s*-\s*F", label)]


def test_notebook_03_fig6a_lists_no_curve_it_does_not_draw():
    (cell,) = [c for c in _code("03") if "Fig. 6a:" in c and "title=" in c]
    assert "Fz-Fx," not in cell and "h(model, 1, 3, f), -200), style" not in cell
    assert "zero by symmetry" in cell


def test_notebook_10_modal_force_bars_are_grouped_not_stacked_on_a_log_axis():
    (cell,) = [c for c in _code("10") if "from joint couples" in c]
    assert 'yscale="log"' in cell and "bottom=" not in cell


@pytest.mark.parametrize("x_range, y_range", [((1.0, 1e3), (1e-8, 1e-1)),
                                              ((0.1, 30.0), (1e-14, 1e-1)),
                                              ((2.0, 900.0), (3e-3, 0.5))])
def test_lean_minor_ticks_are_matplotlibs_and_look_the_same(x_range, y_range):
    """The minor ticks and grid drawn as collections stand where matplotlib's own minor
    locator puts them (none over ten decades), and the figure renders as with matplotlib's
    minor ticks, pixel for pixel up to antialiasing."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from hexlin.plot import lean_log_minor

    def figure(lean):
        fig, ax = plt.subplots(figsize=(4, 3), dpi=100)
        ax.loglog(x_range, y_range)
        ax.set_xlim(*x_range)
        ax.set_ylim(*y_range)
        ax.grid(True, which="both", alpha=0.3)
        if lean:
            lean_log_minor(ax, grid={"alpha": 0.3})
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return fig, ax, np.asarray(canvas.buffer_rgba(), float)

    fig, ax, before = figure(False)
    expected = {name: [v for v in axis.get_minorticklocs() if lo <= v <= hi]
                for name, axis, (lo, hi) in (("x", ax.xaxis, x_range),
                                             ("y", ax.yaxis, y_range))}
    fig, ax, after = figure(True)
    assert len(ax.xaxis.get_minorticklocs()) == len(ax.yaxis.get_minorticklocs()) == 0
    drawn = {"x": [], "y": []}
    for c in ax.collections:
        if type(c).__name__ == "MinorLogLines":
            k = 0 if c._name == "x" else 1
            drawn[c._name].append(sorted(s[0, k] for s in c.get_segments()))
    for name in "xy":
        assert len(drawn[name]) == 2  # the marks and the grid lines
        for positions in drawn[name]:
            np.testing.assert_allclose(positions, expected[name], rtol=1e-12)
    if not expected["y"]:
        assert np.log10(y_range[1] / y_range[0]) > 10
    assert np.abs(after - before).max() <= 8  # of 255 (without the grid lines: 42)
