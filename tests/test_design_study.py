"""Design studies: optimisers against closed forms and brute force, executors, resume, errors."""

import io
import math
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
    for method, budget in (("lhs", 400), ("nsga2", 240)):
        study = write(tmp_path, SMALL.format(method=method, budget=budget, chunk=50)
                      + "[output]\nbest = 2\n" + ("" if method != "nsga2" else ""),
                      f"{method}.toml")
        if method == "nsga2":
            study.write_text(study.read_text().replace("seed = 2", "seed = 2\npopulation = 40"))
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
