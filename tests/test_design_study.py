"""Design studies: optimisers against closed forms and brute force, executors, resume, errors."""

import io
import math
import os
import shutil

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from hexlin.design import evaluate  # noqa: E402
from hexlin.design import core  # noqa: E402
from hexlin.cli.design import main  # noqa: E402
from hexlin.progress import Progress  # noqa: E402
from hexlin.design.study import (hypervolume_2d, load_study, model_toml,  # noqa: E402
                                 objective_matrix, pareto_mask, read_results)
from hexlin.description.toml import load_model, model_from_dict  # noqa: E402
from hexlin.engines import linearize  # noqa: E402

SMALL = """
model = "hexapod2"
constraints = ["f1_hz >= 1.0"]
[parameters]
"hexapod.gamma" = [0.9, 1.9]
"strut.eta_t" = {{ values = [0.5, 0.7, 0.9] }}
"bc" = {{ values = ["pin-slider", "pin-pin"] }}
[search]
method = "{method}"
budget = {budget}
seed = 2
chunk_size = {chunk}
[[objectives]]
metric = "isotropy"
[[objectives]]
metric = "moment_plateau_db"
"""


def write(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def table(out):
    return read_results(out / "results.parquet")


def assert_same_tables(a, b):
    assert a.columns == b.columns
    for name in a.columns:
        if a[name].dtype == object:
            assert list(a[name]) == list(b[name]), name
        else:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)


# -- closed form: dynamic isotropy of a massless-strut cubic hexapod -----------------------
#
# Pins and base joints on the vertices of a cube of edge s = L whose main diagonal is
# the z axis: r_t = s sqrt(2/3), beta = pi/2, gamma = atan(sqrt(2)), and the cube centre
# s / (2 sqrt(3)) below the pin plane. With the payload CM at the cube centre and
# massless struts, each strut adds k p p^T with p = [n, d x n] (n along a cube axis, d
# the strut line's offset): two struts per cube axis give K_t = 2 k E; each line is
# s / sqrt(2) from the centre, |d x n|^2 = s^2/2, of which s^2/3 about z (the diagonal
# makes acos(1/sqrt 3) with every axis), so K_rz = 6 k s^2/3 = 2 k s^2 and
# K_rx = K_ry = (6 k s^2/2 - 2 k s^2)/2 = k s^2/2. The six frequencies are equal
# (dynamic isotropy) iff 2k/m = k s^2/(2 I_xx) = 2 k s^2/I_zz, i.e.
#     m* = 4 I_xx / s^2,  I_zz* = 4 I_xx.

def cube_model(L=0.3, Ixx=0.5):
    return f"""
name = "cube"
bc = "pin-pin"
[payload]
mass = 25.0
inertia = [{Ixx!r}, {Ixx!r}, 1.0]
[strut]
L = {L!r}
k = 5000.0
c = 0.0
[hexapod]
L = {L!r}
r_t = {L * math.sqrt(2 / 3)!r}
beta = {math.pi / 2!r}
gamma = {math.atan(math.sqrt(2))!r}
phi_t = 0.0
cm_below = {L / (2 * math.sqrt(3))!r}
"""


def test_cube_stiffness_is_the_closed_form(tmp_path):
    L = 0.3
    model = load_model(write(tmp_path, cube_model(L), "cube.toml"))
    K = linearize(model).K
    np.testing.assert_allclose(K, 5000.0 * np.diag([2, 2, 2, L ** 2 / 2, L ** 2 / 2,
                                                    2 * L ** 2]), atol=1e-9)


@pytest.mark.slow
def test_differential_evolution_finds_the_isotropic_cube(tmp_path):
    L, Ixx = 0.3, 0.5
    write(tmp_path, cube_model(L, Ixx), "cube.toml")
    study = write(tmp_path, """
model = "cube.toml"
[parameters]
"payload.mass" = [5.0, 60.0]
"payload.Izz" = [0.5, 4.0]
[search]
method = "differential_evolution"
budget = 6000
population = 30
seed = 4
[[objectives]]
metric = "isotropy"
goal = "minimize"
[output]
best = 1
""")
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 0
    best = load_model(out / "best_1.toml")
    assert best.payload.mass == pytest.approx(4 * Ixx / L ** 2, rel=1e-3)
    assert best.payload.inertia[2, 2] == pytest.approx(4 * Ixx, rel=1e-3)
    f = linearize(best).natural_frequencies()
    assert f[-1] / f[0] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.slow
def test_nsga2_reaches_the_grid_front(tmp_path):
    common = """
model = "hexapod2"
bc = "pin-pin"
[parameters]
"hexapod.gamma" = [0.9, 1.9]
"strut.eta_t" = [0.3, 1.0]
[[objectives]]
metric = "isotropy"
[[objectives]]
metric = "force_plateau_db"
[output]
best = 0
"""
    grid = write(tmp_path, common + '[search]\nmethod = "grid"\npoints = 81\n', "grid.toml")
    nsga = write(tmp_path, common + '[search]\nmethod = "nsga2"\nbudget = 2000\n'
                 'population = 40\nseed = 1\n', "nsga.toml")
    fronts = []
    for study in (grid, nsga):
        out = tmp_path / study.stem
        assert main([str(study), "--out", str(out)]) == 0
        t = table(out).to_dict()
        F = objective_matrix(t, [("isotropy", "minimize"), ("force_plateau_db", "minimize")])
        F = F[t["valid"]]
        fronts.append(F[pareto_mask(F)])
    G, N = fronts
    reference = G.max(axis=0) + 0.1 * np.ptp(G, axis=0)
    ratio = hypervolume_2d(N, reference) / hypervolume_2d(G, reference)
    assert ratio >= 0.99, ratio


@pytest.mark.slow
def test_serial_pool_and_dask_give_identical_tables(tmp_path):
    distributed = pytest.importorskip("distributed")
    study = write(tmp_path, SMALL.format(method="sobol", budget=300, chunk=64))
    assert main([str(study), "--out", str(tmp_path / "serial")]) == 0
    assert main([str(study), "--out", str(tmp_path / "pool"), "--workers", "2"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        assert main([str(study), "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address]) == 0
    serial = table(tmp_path / "serial")
    assert len(serial) == 300
    assert_same_tables(serial, table(tmp_path / "pool"))
    assert_same_tables(serial, table(tmp_path / "dask"))
    # ... and the same as evaluate() on the same designs
    params = {k: serial[k] for k in ("hexapod.gamma", "strut.eta_t", "bc")}
    direct = evaluate("hexapod2", params, metrics=["isotropy"])
    for name in direct.columns:
        if direct[name].dtype != object:
            np.testing.assert_array_equal(direct[name], serial[name])


@pytest.mark.slow
def test_interrupted_study_resumes_to_the_same_table(tmp_path, monkeypatch, capsys):
    # eight chunks of each: three before the interrupt, two deleted later
    for method, budget in (("lhs", 200), ("nsga2", 160)):
        study = write(tmp_path, SMALL.format(method=method, budget=budget, chunk=budget // 8)
                      + "[output]\nbest = 2\n", f"{method}.toml")
        if method == "nsga2":
            study.write_text(study.read_text().replace("seed = 2", "seed = 2\npopulation = 20"))
        whole = tmp_path / f"whole-{method}"
        assert main([str(study), "--out", str(whole)]) == 0
        out = tmp_path / f"cut-{method}"
        calls = {"n": 0}
        original = core.evaluate_chunk

        def interrupted(*args):
            calls["n"] += 1
            if calls["n"] > 3:
                raise KeyboardInterrupt
            return original(*args)

        monkeypatch.setattr(core, "evaluate_chunk", interrupted)
        assert main([str(study), "--out", str(out)]) == 130
        monkeypatch.setattr(core, "evaluate_chunk", original)
        assert "--resume" in capsys.readouterr().err
        assert len(list((out / "chunks").glob("chunk-*.parquet"))) == 3
        assert not (out / "results.parquet").exists()  # nothing half-written
        assert main([str(study), "--out", str(out), "--resume"]) == 0
        assert "3 chunks reused" in capsys.readouterr().out
        assert_same_tables(table(whole), table(out))
        assert (out / "pareto.csv").read_text() == (whole / "pareto.csv").read_text()
        # deleting the last chunks and resuming again recomputes only those
        chunks = sorted((out / "chunks").glob("chunk-*.parquet"))
        for path in chunks[-2:]:
            path.unlink()
        assert main([str(study), "--out", str(out), "--resume"]) == 0
        assert f"{len(chunks) - 2} chunks reused" in capsys.readouterr().out
        assert_same_tables(table(whole), table(out))
        shutil.rmtree(out)


@pytest.mark.slow
def test_best_designs_are_model_files_that_load_back(tmp_path):
    study = write(tmp_path, SMALL.format(method="sobol", budget=128, chunk=128))
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 0
    results = table(out)
    for k in (1, 2, 3):
        path = out / f"best_{k}.toml"
        row = int(path.read_text().split("row ")[1].split(";")[0])
        model = load_model(path)
        t = evaluate(model, {"payload.mass": [25.0]})
        for name in ("f1_hz", "f6_hz", "isotropy", "moment_plateau_db"):
            assert t[name][0] == pytest.approx(results[name][row], rel=1e-9)
    for name in ("pareto.csv", "pareto.png", "bode.png", "geometry.png"):
        assert (out / name).stat().st_size > 0
    header = (out / "pareto.csv").read_text().splitlines()[0]
    assert header.startswith("row,hexapod.gamma,strut.eta_t,bc,valid,reason,f1_hz")


def test_model_toml_round_trips_compliant_joints():
    data = {"payload": {"mass": 20.0, "inertia": [0.5, 0.6, 0.7], "orientation": [0.1, 0, 0]},
            "strut": {"L": 0.3, "k": 5e3, "m_t": 0.2}, "bc": "pin-slider",
            "joint": {"kind": "planar", "shear": 500.0, "bending": [80.0, 90.0]},
            "hexapod": {"r_t": 0.2, "beta": 1.5, "gamma": 1.2, "cm_below": 0.02}}
    model = model_from_dict(data)
    import tomllib
    again = model_from_dict(tomllib.loads(model_toml(model)))
    assert again.to_dict()["links"][0]["joint"] == model.to_dict()["links"][0]["joint"]
    np.testing.assert_allclose(linearize(again).natural_frequencies(),
                               linearize(model).natural_frequencies(), rtol=1e-12)


@pytest.mark.parametrize("edit, field", [
    (lambda s: s.replace('"hexapod.gamma"', '"hexapod.gama"'), "parameters.hexapod.gama"),
    (lambda s: s.replace("[0.9, 1.9]", "[1.9, 1.9]"), "parameters.hexapod.gamma"),
    (lambda s: s.replace('metric = "isotropy"', 'metric = "isotropic"'),
     "objectives[0].metric"),
    (lambda s: s.replace('"f1_hz >= 1.0"', '"f1_hz => 1.0"'), "constraints[0]"),
    (lambda s: s.replace('"f1_hz >= 1.0"', '"__import__(1) > 1"'), "constraints[0]"),
    (lambda s: s.replace('"f1_hz >= 1.0"', '"f9_hz > 1"'), "constraints[0]"),
    (lambda s: s.replace('method = "sobol"', 'method = "random"'), "search.method"),
    (lambda s: s.replace("budget = 64", "budget = 0"), "search.budget"),
    (lambda s: s.replace('model = "hexapod2"', 'model = "missing.toml"'), "model"),
    (lambda s: s + "\n[extra]\n", "extra"),
])
def test_bad_study_files_give_one_line(tmp_path, capsys, edit, field):
    study = write(tmp_path, edit(SMALL.format(method="sobol", budget=64, chunk=64)))
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"hexlin.design: error: {field}"), err
    assert not out.exists()  # nothing written


def test_resume_without_chunks_is_an_error(tmp_path, capsys):
    study = write(tmp_path, SMALL.format(method="sobol", budget=64, chunk=64))
    assert main([str(study), "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert capsys.readouterr().err.startswith("hexlin.design: error: --resume")


def test_progress_plain_lines_when_not_a_tty():
    stream = io.StringIO()
    p = Progress("hexlin.design", 100, "designs", stream=stream)
    p.update(50)
    p.update(50)
    p.close()
    lines = stream.getvalue().splitlines()
    assert lines and all("designs/s" in line and "ETA" in line for line in lines)
    assert "\r" not in stream.getvalue()
    assert lines[-1].startswith("hexlin.design: 100/100 designs")


def test_grid_study_counts_and_budget(tmp_path):
    text = SMALL.format(method="grid", budget=10, chunk=7)
    study = load_study(write(tmp_path, text.replace("budget = 10", "points = 5")))
    assert study.budget == 5 * 3 * 2
    with pytest.raises(Exception, match="search.budget: the grid has 30 designs"):
        load_study(write(tmp_path, text.replace("budget = 10", "budget = 10\npoints = 5")))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_pareto_mask_equals_brute_force(k):
    rng = np.random.default_rng(k)
    for _ in range(50):
        F = rng.integers(0, 5, (40, k)).astype(float)  # many ties and duplicates
        le = np.all(F[:, None] <= F[None], axis=2)
        lt = np.any(F[:, None] < F[None], axis=2)
        np.testing.assert_array_equal(pareto_mask(F), ~np.any(le & lt, axis=0))


@pytest.mark.slow
def test_sigint_keeps_finished_chunks_and_resume_completes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    study = write(tmp_path, SMALL.format(method="sobol", budget=40000, chunk=1000))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "hexlin.design", str(study), "--out",
                             str(out), "--workers", "2"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if len(list((out / "chunks").glob("chunk-*.parquet"))) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:  # pragma: no cover - finished before the signal
        pytest.skip("the study finished before it could be interrupted")
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("hexlin.design: interrupted"), err
    assert "Traceback" not in err
    kept = len(list((out / "chunks").glob("chunk-*.parquet")))
    assert 2 <= kept < 40 and not (out / "results.parquet").exists()
    assert main([str(study), "--out", str(out), "--resume"]) == 0
    whole = tmp_path / "whole"
    assert main([str(study), "--out", str(whole)]) == 0
    assert_same_tables(table(whole), table(out))


# -- issue 26: hostile input and faults in --out ---------------------------------------

QUICK = """
model = "{model}"
[parameters]
"hexapod.gamma" = [0.9, 1.9]
"strut.eta_t" = {{ values = [0.5, 0.7, 0.9] }}
[search]
method = "sobol"
budget = 64
seed = {seed}
chunk_size = 16
[[objectives]]
metric = "isotropy"
[output]
best = {best}
"""


def quick(tmp_path, name="study.toml", model="hexapod2", seed=0, best=0, extra=""):
    return write(tmp_path, QUICK.format(model=model, seed=seed, best=best) + extra, name)


def one_error_line(capsys, start):
    """The one error line on stderr (progress lines aside)."""
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if "designs/s" not in x]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"hexlin.design: error: {start}"), err
    assert "Traceback" not in err
    return lines[0]


def stop_after(monkeypatch, calls, action=None):
    """Make core.evaluate_chunk run ``action`` (or raise KeyboardInterrupt) on call ``calls``."""
    original = core.evaluate_chunk
    count = {"n": 0}

    def patched(*args):
        count["n"] += 1
        if count["n"] == calls:
            if action is None:
                raise KeyboardInterrupt
            action()
        return original(*args)

    monkeypatch.setattr(core, "evaluate_chunk", patched)
    return count


def test_resume_refuses_chunks_of_an_edited_model_file(tmp_path, capsys):
    write(tmp_path, cube_model(), "cube.toml")
    study = quick(tmp_path, model="cube.toml").read_text().replace('"hexapod.gamma"',
                                                                    '"payload.mass"')
    study = write(tmp_path, study.replace("[0.9, 1.9]", "[5.0, 60.0]"))
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 0
    capsys.readouterr()
    (tmp_path / "cube.toml").write_text(cube_model().replace("k = 5000.0", "k = 6000.0"))
    assert main([str(study), "--out", str(out), "--resume"]) == 2
    err = one_error_line(capsys, "--resume")
    assert "the study's base model changed" in err
    assert "run without --resume or change --out" in err
    (tmp_path / "cube.toml").write_text(cube_model() + "\n# only a comment\n")
    assert main([str(study), "--out", str(out), "--resume"]) == 0  # the same model
    assert "4 chunks reused" in capsys.readouterr().out


def test_resume_refuses_another_hexlin_or_other_metric_options(tmp_path, capsys,
                                                                monkeypatch):
    import hexlin
    study = quick(tmp_path, extra='[metrics]\nextra = ["H_at_db"]\n')
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 0
    capsys.readouterr()
    study.write_text(study.read_text().replace("[metrics]", "[metrics]\nevaluation_hz = 500.0"))
    assert main([str(study), "--out", str(out), "--resume"]) == 2
    assert "metric options changed" in one_error_line(capsys, "--resume")
    study.write_text(study.read_text().replace("evaluation_hz = 500.0", ""))
    monkeypatch.setattr(hexlin, "__version__", "0.0.1")
    assert main([str(study), "--out", str(out), "--resume"]) == 2
    assert "this is hexlin 0.0.1" in one_error_line(capsys, "--resume")
    monkeypatch.undo()
    assert main([str(study), "--out", str(out), "--resume"]) == 0


@pytest.mark.slow
def test_fixing_name_or_best_keeps_resume(tmp_path, capsys):
    study = quick(tmp_path, best=1)
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 0
    capsys.readouterr()
    study.write_text('name = "renamed"\n' + study.read_text().replace("best = 1", "best = 2"))
    assert main([str(study), "--out", str(out), "--resume"]) == 0
    assert "4 chunks reused" in capsys.readouterr().out
    assert "renamed-best2" in (out / "best_2.toml").read_text()


def test_a_second_study_into_the_same_out_is_refused_at_once(tmp_path, capsys, monkeypatch):
    first = quick(tmp_path, "first.toml", seed=1)
    second = quick(tmp_path, "second.toml", seed=2)
    out = tmp_path / "out"
    status = {}

    def second_run():
        status["second"] = main([str(second), "--out", str(out)])

    stop_after(monkeypatch, 2, second_run)
    assert main([str(first), "--out", str(out)]) == 0
    assert status["second"] == 2
    err = capsys.readouterr().err
    line = [x for x in err.splitlines() if "error" in x]
    assert len(line) == 1 and line[0].startswith("hexlin.design: error: --out: "), err
    assert "another hexlin.design run" in line[0]
    monkeypatch.undo()
    alone = tmp_path / "alone"
    assert main([str(first), "--out", str(alone)]) == 0
    assert_same_tables(table(alone), table(out))


def test_assembly_refuses_a_chunk_that_another_run_replaced(tmp_path, capsys, monkeypatch):
    other = tmp_path / "other"
    assert main([str(quick(tmp_path, "other.toml", seed=5)), "--out", str(other)]) == 0
    out = tmp_path / "out"

    def overwrite():
        shutil.copy(other / "chunks" / "chunk-000000.parquet",
                    out / "chunks" / "chunk-000000.parquet")

    stop_after(monkeypatch, 3, overwrite)
    capsys.readouterr()
    assert main([str(quick(tmp_path)), "--out", str(out)]) == 2
    err = one_error_line(capsys, "--out")
    assert "chunk-000000.parquet" in err
    assert not (out / "results.parquet").exists()


@pytest.mark.slow
def test_files_hexlin_did_not_write_are_kept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "best_9.toml").write_text("# mine\n")
    (out / "notes.txt").write_text("mine\n")
    assert main([str(quick(tmp_path, best=1)), "--out", str(out)]) == 0
    assert (out / "best_9.toml").read_text() == "# mine\n"
    assert (out / "notes.txt").exists() and (out / "best_1.toml").exists()


@pytest.mark.slow
def test_outputs_of_an_earlier_run_go_only_after_the_new_set_is_in_place(tmp_path,
                                                                          monkeypatch):
    from hexlin.design import study as study_module
    out = tmp_path / "out"
    assert main([str(quick(tmp_path, best=3)), "--out", str(out)]) == 0
    (out / "best_7.toml").write_text("# mine\n")
    fewer = quick(tmp_path, "fewer.toml", best=1)

    def failing(writers):
        raise OSError(28, "No space left on device", str(out / "results.parquet"))

    monkeypatch.setattr(study_module, "atomic_write_all", failing)
    assert main([str(fewer), "--out", str(out)]) == 2
    assert all((out / f"best_{k}.toml").exists() for k in (1, 2, 3))  # nothing gone yet
    monkeypatch.undo()
    assert main([str(fewer), "--out", str(out), "--resume"]) == 0  # the chunks are kept
    assert (out / "best_1.toml").exists()
    assert not (out / "best_2.toml").exists() and not (out / "best_3.toml").exists()
    assert (out / "best_7.toml").read_text() == "# mine\n"


def test_a_run_without_resume_keeps_an_interrupted_runs_chunks(tmp_path, capsys,
                                                                monkeypatch):
    study = quick(tmp_path)
    out = tmp_path / "out"
    stop_after(monkeypatch, 3)
    assert main([str(study), "--out", str(out)]) == 130
    monkeypatch.undo()
    chunks = sorted((out / "chunks").glob("chunk-*.parquet"))
    assert len(chunks) == 2
    capsys.readouterr()
    assert main([str(study), "--out", str(out)]) == 2
    assert "--resume" in one_error_line(capsys, "--out")
    assert sorted((out / "chunks").glob("chunk-*.parquet")) == chunks
    assert main([str(study), "--out", str(out), "--resume"]) == 0
    assert "2 chunks reused" in capsys.readouterr().out
    # a finished run's chunks are its own: the next run may replace them
    assert main([str(study), "--out", str(out)]) == 0


def test_chunk_files_hexlin_did_not_record_are_not_overwritten(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "chunks").mkdir(parents=True)
    (out / "chunks" / "chunk-000001.parquet").write_bytes(b"mine")
    assert main([str(quick(tmp_path)), "--out", str(out)]) == 2
    assert "chunk-000001.parquet" in one_error_line(capsys, "--out")
    assert (out / "chunks" / "chunk-000001.parquet").read_bytes() == b"mine"


@pytest.mark.parametrize("name", ["x" * 200, "two\nlines"])
def test_a_bad_name_is_refused_before_anything_is_evaluated(tmp_path, capsys, monkeypatch,
                                                             name):
    import json
    study = quick(tmp_path, best=1)
    study.write_text(f"name = {json.dumps(name)}\n" + study.read_text())
    count = stop_after(monkeypatch, 10 ** 9)
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 2
    one_error_line(capsys, "name")
    assert count["n"] == 0 and not out.exists()


@pytest.mark.slow
def test_a_name_with_dollar_signs_is_plain_text_in_the_figures(tmp_path):
    study = quick(tmp_path, best=1)
    study.write_text('name = "a$$b"\n' + study.read_text())
    assert main([str(study), "--out", str(tmp_path / "out")]) == 0


def _fifo(path):
    os.mkfifo(path)


BAD_RECORDS = {
    "garbage": lambda p: p.write_text("{not json"),
    "list": lambda p: p.write_text("[1, 2]"),
    "utf8": lambda p: p.write_bytes(b'{"sha256": "\xff\xfe"}'),
    "fifo": _fifo,
    "dev-zero": lambda p: p.symlink_to("/dev/zero"),
    "folder": lambda p: p.mkdir(),
}


@pytest.mark.parametrize("kind", sorted(BAD_RECORDS))
@pytest.mark.parametrize("resume", [True, False])
def test_a_bad_study_record_is_one_line_naming_it(tmp_path, capsys, kind, resume):
    import threading
    study = quick(tmp_path)
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out)]) == 0
    record = out / "chunks" / "study.json"
    record.unlink()
    BAD_RECORDS[kind](record)
    capsys.readouterr()
    status = {}
    runner = threading.Thread(target=lambda: status.setdefault(
        "rc", main([str(study), "--out", str(out)] + ["--resume"] * resume)), daemon=True)
    runner.start()
    runner.join(20)
    if runner.is_alive():  # reading the FIFO: let it go, then fail
        os.close(os.open(record, os.O_WRONLY | os.O_NONBLOCK))
        runner.join(60)
        pytest.fail("reading chunks/study.json hung")
    assert status["rc"] == 2
    err = one_error_line(capsys, "--resume" if resume else "--out")
    assert "study.json" in err
    assert (out / "results.parquet").exists()
