"""Design studies judged by the budget (issue 22 item 1): every design's margin equals
``budget()`` on that design alone, on rigid ground and on a structure, for every search
method, serially, on a pool, on Dask and through ``--resume``."""

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from hexlin.budget import budget, example_path  # noqa: E402
from hexlin.cli.design import main  # noqa: E402
from hexlin.design import evaluate  # noqa: E402
from hexlin.description.geometry import preset  # noqa: E402
from hexlin.design.batch import build, design_base  # noqa: E402
from hexlin.design.budget_metrics import budget_options  # noqa: E402
from hexlin.design.study import load_study, read_results, run_study  # noqa: E402
from hexlin.engines import linearize  # noqa: E402
from hexlin.errors import ModelError  # noqa: E402
from hexlin.structure.examples import write_panel  # noqa: E402

REQUIREMENT = """
name = "instrument and base"
[masks.structure_instrument_z_acceleration]
kind = "amplitude"
points = [[1.0, 2e-3], [1000.0, 2e-3]]
[masks.Fx]
kind = "amplitude"
points = [[1.0, 5e-3], [1000.0, 5e-3]]
[band_rms]
Fy = 4e-3
"""

BAND = (10.0, 200.0)
POINTS = 300

STUDY = """
model = "hexapod2"
constraints = ["margin_db >= -40"]
[parameters]
"strut.k" = {{ range = [2e3, 2e4], log = true }}
"strut.m_t" = [0.01, 0.05]
"bc" = {{ values = ["pin-slider", "pin-pin"] }}
[budget]
sources = "example:wheel_sources.toml"
requirement = "requirement.toml"
{base}band_hz = [10.0, 200.0]
points = 300
[search]
method = "{method}"
budget = {size}
seed = 3
chunk_size = 4
points = 2
population = 4
[[objectives]]
metric = "margin_db"
goal = "maximize"
{second}
"""

SECOND = '[[objectives]]\nmetric = "strut_mass_kg"\n'
METHODS = {"grid": 8, "sobol": 8, "lhs": 8, "differential_evolution": 12, "nsga2": 8}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("design_budget")
    (path / "requirement.toml").write_text(REQUIREMENT)
    write_panel(path, n_modes=12, residual=False, band_top_hz=BAND[1])
    return path


def write_study(folder, method, on_panel, name):
    text = STUDY.format(method=method, size=METHODS[method],
                        base='base = "panel_modes.toml"\n' if on_panel else "",
                        second=SECOND if method == "nsga2" else "")
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def alone(row, folder, on_panel):
    """``budget()`` on one design alone: (worst margin, band RMS per output)."""
    lm = linearize(build(design_base("hexapod2"), row))
    b = budget(lm, example_path("wheel_sources.toml"), requirement=folder / "requirement.toml",
               band_hz=BAND, points=POINTS,
               base=folder / "panel_modes.toml" if on_panel else None)
    r = b.results[0]
    worst = min(e["worst_margin_db"] for e in r.margins.values()
                if e["worst_margin_db"] is not None)
    return worst, r.band_rms, r.verdict


def check_rows(table, folder, on_panel, rows=None):
    rows = range(len(table)) if rows is None else rows
    checked = 0
    for i in rows:
        if not table["valid"][i]:
            continue
        row = {k: (table[k][i].item() if hasattr(table[k][i], "item") else table[k][i])
               for k in ("strut.k", "strut.m_t", "bc")}
        worst, rms, verdict = alone(row, folder, on_panel)
        assert abs(table["margin_db"][i] - worst) <= 1e-6
        for name, value in rms.items():
            assert abs(table[f"band_rms_{name}"][i] - value) <= 1e-9 * abs(value) + 1e-300
        assert table["verdict"][i] == verdict
        checked += 1
    assert checked


@pytest.mark.slow
@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("on_panel", [False, True], ids=["rigid", "panel"])
def test_study_margin_equals_budget_of_each_design(folder, tmp_path, method, on_panel):
    study = load_study(write_study(folder, method, on_panel, f"{method}-{on_panel}"))
    run_study(study, tmp_path / "out", figures=False)
    table = read_results(tmp_path / "out" / "results.parquet")
    assert "margin_db" in table.columns and "verdict" in table.columns
    if on_panel:
        assert "margin_structure_instrument_z_acceleration_db" in table.columns
        assert "band_rms_structure_instrument_z_acceleration" in table.columns
    else:  # on rigid ground a structure mask does not apply
        assert "margin_structure_instrument_z_acceleration_db" not in table.columns
    check_rows(table, folder, on_panel, rows=range(min(len(table), 4)))


def test_evaluate_margins_equal_budget_on_the_panel(folder):
    opts = budget_options(example_path("wheel_sources.toml"), folder / "requirement.toml",
                          base=folder / "panel_modes.toml", band_hz=BAND, points=POINTS)
    params = {"strut.k": np.array([3e3, 1.5e4]), "strut.m_t": np.array([0.02, 0.04]),
              "bc": np.array(["pin-pin", "pin-slider"], dtype=object)}
    table = evaluate("hexapod2", params, budget=opts)
    check_rows(table, folder, True)
    # the worst margin is the smallest of the per-output ones
    per_output = [table[f"margin_{o}_db"] for o in opts.judged]
    np.testing.assert_array_equal(table["margin_db"], np.min(per_output, axis=0))
    assert set(table["verdict"]) <= {"pass", "fail"}
    assert all((v == "pass") == (m >= 0) for v, m in zip(table["verdict"], table["margin_db"]))


def test_a_mask_ten_times_higher_adds_20_db_to_its_margin(folder, tmp_path):
    """Identity: margin = 20 log10(mask / level), so scaling every mask and limit by 10
    adds exactly 20 dB to every margin and leaves the band RMS as it is."""
    params = {"strut.k": np.array([3e3, 1.5e4]), "bc": np.array(["pin-pin", "pin-slider"],
                                                                dtype=object)}
    looser = tmp_path / "looser.toml"
    looser.write_text(REQUIREMENT.replace("2e-3", "2e-2").replace("5e-3", "5e-2")
                      .replace("4e-3", "4e-2"))
    tables = [evaluate("hexapod2", params, budget=budget_options(
        example_path("wheel_sources.toml"), req, base=folder / "panel_modes.toml",
        band_hz=BAND, points=POINTS)) for req in (folder / "requirement.toml", looser)]
    for name in tables[0].columns:
        if name.startswith("margin_"):
            np.testing.assert_allclose(tables[1][name] - tables[0][name], 20.0, atol=1e-9)
        elif name.startswith("band_rms_"):
            np.testing.assert_array_equal(tables[1][name], tables[0][name])


@pytest.mark.slow
def test_pool_dask_and_resume_give_the_same_margins(folder, tmp_path, monkeypatch, capsys):
    distributed = pytest.importorskip("distributed")
    study = write_study(folder, "sobol", True, "executors")
    assert main([str(study), "--out", str(tmp_path / "serial"), "--no-plot"]) == 0
    assert main([str(study), "--out", str(tmp_path / "pool"), "--workers", "2",
                 "--no-plot"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        assert main([str(study), "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address, "--no-plot"]) == 0
    serial = read_results(tmp_path / "serial" / "results.parquet")
    for other in ("pool", "dask"):
        t = read_results(tmp_path / other / "results.parquet")
        np.testing.assert_array_equal(t["margin_db"], serial["margin_db"])
        assert list(t["verdict"]) == list(serial["verdict"])
    # --resume reuses the chunks; an edited requirement refuses them
    assert main([str(study), "--out", str(tmp_path / "serial"), "--resume", "--no-plot"]) == 0
    assert "chunks reused" in capsys.readouterr().out
    (folder / "requirement.toml").write_text(REQUIREMENT.replace("2e-3", "3e-3"))
    try:
        assert main([str(study), "--out", str(tmp_path / "serial"), "--resume",
                     "--no-plot"]) != 0
        assert "metric options" in capsys.readouterr().err
    finally:
        (folder / "requirement.toml").write_text(REQUIREMENT)


def test_budget_metrics_in_objectives_need_a_budget_table(folder, tmp_path):
    text = write_study(folder, "sobol", False, "nobudget").read_text()
    start, end = text.index("[budget]"), text.index("[search]")
    path = tmp_path / "s.toml"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(ModelError, match="margin_db"):
        load_study(path)
    path.write_text(text.replace('requirement = "requirement.toml"',
                                 'requirement = "missing.toml"'))
    with pytest.raises(ModelError, match="budget.requirement"):
        load_study(path)
    bad = text.replace("points = 300", "points = 300\nspeed = 3")
    path.write_text(bad)
    with pytest.raises(ModelError, match="budget.speed: unknown key"):
        load_study(path)


@pytest.mark.slow
def test_start_marker_uses_the_study_evaluation_frequency(tmp_path, monkeypatch):
    """The Pareto figure's start marker is the start model's metric at the study's own
    evaluation_hz (it was drawn at 1 kHz whatever the study said): read back from the
    figure's data."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    text = ('model = "hexapod2"\n[parameters]\n"strut.k" = [2e3, 2e4]\n'
            '[metrics]\nevaluation_hz = 20.0\n[search]\nmethod = "sobol"\nbudget = 8\n'
            '[[objectives]]\nmetric = "H33_at_db"\n')
    path = tmp_path / "s.toml"
    path.write_text(text)
    st = load_study(path)
    saved = {}
    original = Figure.savefig

    def keep(fig, target, *args, **kwargs):
        saved.setdefault("figures", []).append(fig)
        return original(fig, target, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    run_study(st, tmp_path / "out")
    markers = [c.get_offsets() for fig in saved["figures"] for ax in fig.axes
               for c in ax.collections if c.get_label() == "start"]
    assert len(markers) == 1
    x, y = markers[0][0]
    H = linearize(st.base.manipulator).transfer_matrix([20.0, 1000.0]).H[:, 2, 2]
    expected, at_1k = 20 * np.log10(np.abs(H))
    assert x == pytest.approx(st.base.manipulator.links[0].strut.k, rel=1e-12)
    assert y == pytest.approx(expected, abs=1e-9)
    assert abs(expected - at_1k) > 10  # what the bug drew is far from it


@pytest.mark.slow
def test_study_writes_the_decision_figures(folder, tmp_path, monkeypatch):
    """trade.png: the margins per BC with the pass line at 0 dB; pareto_margins.png:
    the designs coloured by their margin (read back from the figures' data)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    saved = []
    original = Figure.savefig

    def keep(fig, target, *args, **kwargs):
        saved.append(fig)
        return original(fig, target, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    study = load_study(write_study(folder, "nsga2", True, "figures"))
    run_study(study, tmp_path / "out")
    assert (tmp_path / "out" / "trade.png").exists()
    assert (tmp_path / "out" / "pareto_margins.png").exists()
    table = read_results(tmp_path / "out" / "results.parquet")
    trade = [f for f in saved if f._suptitle is not None
             and "worst margin against" in f._suptitle.get_text()][0]
    panels = [ax for ax in trade.axes if ax.get_title() in ("pin-pin", "pin-slider")]
    assert sorted(ax.get_title() for ax in panels) == ["pin-pin", "pin-slider"]
    for ax in panels:
        colours = ax.collections[0].get_array()
        rows = table["bc"] == ax.get_title()
        assert sorted(colours) == pytest.approx(sorted(table["margin_db"][rows]))
        ringed = ax.collections[1].get_offsets()
        assert len(ringed) == np.sum(rows & (table["margin_db"] >= 0))


def test_trade_plot_one_parameter_has_the_pass_line_per_bc():
    import matplotlib
    matplotlib.use("Agg")
    from hexlin.design.figures import plot_trade

    table = {"strut.k": np.array([1e3, 2e3, 3e3, 1e3]), "margin_db": np.array([2, -1, 0.5, 3]),
             "bc": np.array(["pin-pin", "pin-pin", "pin-slider", "pin-slider"], dtype=object)}
    fig = plot_trade(table, "strut.k", pass_db=1.0)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert list(lines["pass (1 dB)"].get_ydata()) == [1.0, 1.0]
    np.testing.assert_array_equal(lines["pin-pin"].get_xdata(), [1e3, 2e3])
    np.testing.assert_array_equal(lines["pin-slider"].get_ydata(), [3, 0.5])
    with pytest.raises(ModelError, match="no column"):
        plot_trade(table, "strut.c")


def test_response_figure_marks_the_worst_margin(folder):
    import matplotlib
    matplotlib.use("Agg")
    from hexlin.budget.plot import plot_response
    from hexlin.budget import load_requirement

    out = "structure_instrument_z_acceleration"
    b = budget("hexapod2", example_path("wheel_sources.toml"),
               requirement=folder / "requirement.toml", band_hz=BAND, points=POINTS,
               base=folder / "panel_modes.toml")
    r = b.results[0]
    fig = plot_response(r, out, b.requirement)
    lines = fig.axes[0].get_lines()
    worst = r.margins[out]["mask"]["worst"]
    assert lines[1].get_xdata()[0] == worst["frequency_hz"]
    assert lines[1].get_ydata()[0] == worst["level"]
    assert f"margin {worst['margin_db']:.1f} dB" in lines[0].get_label()
    k = r.outputs.index(out)
    np.testing.assert_array_equal(np.nan_to_num(lines[0].get_ydata()), r.envelope[:, k])
    assert lines[2].get_label() == "mask"
    with pytest.raises(ModelError, match="no mask"):
        plot_response(r, "Mz", load_requirement(folder / "requirement.toml",
                                                outputs=r.outputs))


@pytest.mark.slow
def test_budget_lines_on_the_default_panel_file_take_its_modal_form(tmp_path):
    """write_panel's default modal file (43 modes with the residual flexibility): the
    coupled plant of the budget passes the probes against the solve (its modal form, a
    regular state space with the residual's massless directions condensed out) on the
    wheel's line frequencies over 10-1000 Hz, agrees with the solve between the probes
    to 1e-8 of each output row, and its poles are the descriptor pencil's, one to one."""
    from hexlin.budget import core
    from hexlin.budget.sources import load_sources
    from hexlin.structure import load_structure

    structure = load_structure(write_panel(tmp_path)["modal"])
    assert structure.residual is not None
    plant = core.on_structure(linearize(preset("hexapod2")), structure)
    wheel = load_sources(example_path("wheel_sources.toml"))[0]
    speeds = core.crossing_speeds(wheel, core.plant_modes(plant).frequencies_hz)
    f = np.unique(wheel.line_frequencies_hz(speeds))
    f = f[(f >= 10.0) & (f <= 1000.0)]
    H = plant.transfer_matrix(f).H
    assert plant.last_method == "modal" and plant.modal_error < 1e-9
    between = np.unique(np.linspace(0, len(f) - 1, 150).round().astype(int))
    exact = plant.transfer_matrix(f[between], method="solve").H
    assert (np.abs(H[between] - exact) / np.abs(exact).max(axis=2, keepdims=True)).max() < 1e-8
    lam, poles = plant._modal[0], plant.poles()
    distance = np.abs(lam[:, None] - poles[None, :])
    assert len(lam) == len(poles) and len(set(distance.argmin(axis=1))) == len(lam)
    assert (distance.min(axis=1) / np.abs(lam)).max() < 1e-6
