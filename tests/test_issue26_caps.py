"""Issue 26, items 21, 25, 29 and 30: hostile input refused in one line, sizes capped."""

import numpy as np
import pytest

import hexlin
from hexlin.budget import budget, load_sources
from hexlin.errors import ModelError

from test_budget_cli import write_csv, write_sources

CSD_TOML = '[[sources]]\nkind = "csd"\nfile = "csd.csv"\n'


def coherent_table(f, coherence=1.0, phase=0.3):
    """Fx and Ty at constant coherence and phase, PSDs power laws of opposite slopes."""
    fx = 1.0 * f ** -2.0
    ty = 1e-2 * f
    x = coherence * np.sqrt(fx * ty)
    return {"Fx.Fx": fx, "Ty.Ty": ty, "Fx.Ty": x * np.cos(phase), "Fx.Ty_im": x * np.sin(phase)}


def csd_source(folder, f, columns):
    folder.mkdir(exist_ok=True)
    write_csv(folder / "csd.csv", f, columns)
    return load_sources(write_sources(folder, CSD_TOML))[0]


# ---------------------------------------------------------------------------------
# item 21: cross-spectral densities
# ---------------------------------------------------------------------------------

@pytest.mark.parametrize("coherence", [1.0, 0.6])
def test_two_row_csd_is_psd_between_rows_and_matches_a_dense_table(tmp_path, coherence):
    """Two rows of a constant-coherence spectrum (power-law PSDs) and 61 rows of the same
    give the same band RMS (log-log interpolation of a power law is exact, so to
    round-off: rel 1e-9), and the interpolated CSD has no negative eigenvalue on a
    dense grid (linear interpolation of S_ab gave -0.27 times the largest)."""
    sparse = csd_source(tmp_path / "a", np.array([1.0, 1000.0]),
                        coherent_table(np.array([1.0, 1000.0]), coherence))
    f61 = np.logspace(0, 3, 61)
    dense = csd_source(tmp_path / "b", f61, coherent_table(f61, coherence))
    grid = np.logspace(0, 3, 3001)
    w = np.linalg.eigvalsh(sparse.csd(grid))
    assert np.all(w[:, 0] >= -1e-12 * w[:, -1])
    assert np.allclose(sparse.csd(grid), dense.csd(grid), rtol=1e-9, atol=0)
    a = budget("hexapod2", [sparse], points=400).results[0]
    b = budget("hexapod2", [dense], points=400).results[0]
    for axis in ("Fx", "My"):
        assert a.band_rms_hard[axis] == pytest.approx(b.band_rms_hard[axis], rel=1e-9)
        assert a.band_rms[axis] == pytest.approx(b.band_rms[axis], rel=1e-9)
        assert a.insertion_loss_band_db[axis] == pytest.approx(b.insertion_loss_band_db[axis],
                                                               abs=1e-9)


def test_non_psd_csd_row_is_refused_naming_frequency_and_inputs(tmp_path):
    f = np.array([1.0, 10.0, 100.0])
    columns = coherent_table(f)
    columns["Fx.Ty"] = columns["Fx.Ty"] * np.array([1.0, 1.5, 1.0])  # coherence > 1 at 10 Hz
    with pytest.raises(ModelError, match=r"csd\.csv: the CSD is not positive semi-definite "
                                         r"at 10 Hz .*between inputs Fx and Ty"):
        csd_source(tmp_path / "c", f, columns)


# ---------------------------------------------------------------------------------
# item 25: sizes and counts
# ---------------------------------------------------------------------------------

WHEEL = ('[[sources]]\nkind = "wheel"\naxis = [0, 0, 1]\n{speeds}\n'
         'radial_force = [{harmonics}]\n')


def test_speeds_rpm_list_is_capped(tmp_path):
    speeds = "speeds_rpm = [" + ", ".join(["100.0"] * 100_001) + "]"
    path = write_sources(tmp_path, WHEEL.format(speeds=speeds, harmonics="[1.0, 1e-9]"))
    with pytest.raises(ModelError, match=r"^sources\[0\]\.speeds_rpm: 100001 speeds, more "
                                         r"than the 100000 accepted$"):
        load_sources(path)


def test_harmonics_are_capped_per_source_and_in_points(tmp_path):
    many = ", ".join(f"[{1 + i / 1000}, 1e-9]" for i in range(1001))
    path = write_sources(tmp_path, WHEEL.format(speeds="speed_rpm = [0, 6000]", harmonics=many))
    with pytest.raises(ModelError, match=r"^sources\[0\]\.radial_force: 1001 harmonics, more "
                                         r"than the 1000 accepted per source$"):
        load_sources(path)
    some = ", ".join(f"[{1 + i / 1000}, 1e-9]" for i in range(500))
    body = WHEEL.format(speeds="speed_rpm = [0, 6000]\nspeed_points = 100000", harmonics=some)
    with pytest.raises(ModelError, match=r"^sources\[0\]: 100000 speeds x 500 lines is more "
                                         r"than the 2000000 \(speed, line\) points accepted"):
        load_sources(write_sources(tmp_path, body))
    tonal = ('[[sources]]\nkind = "tonal"\nfundamental_hz = 1.0\n'
             + '[[sources.harmonics]]\nforce = [1, 0, 0]\n' * 1001)
    with pytest.raises(ModelError, match=r"^sources\[0\]: 1001 lines \(harmonics\), more than "
                                         r"the 1000 accepted per source$"):
        load_sources(write_sources(tmp_path, tonal))


def write_psd_uff(path):
    pyuff = pytest.importorskip("pyuff")
    f = np.logspace(0, 3, 50)
    record = pyuff.prepare_58(
        binary=0, func_type=9, rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1,
        data=1e-4 * np.ones_like(f), x=f, id1="PSD Fx", rsp_ent_name="wheel",
        ref_ent_name="wheel", abscissa_spacing=0, ord_data_type=4,
        abscissa_spec_data_type=18, ordinate_spec_data_type=13, orddenom_spec_data_type=13,
        z_axis_spec_data_type=0)
    pyuff.UFF(str(path)).write_sets([record], mode="add")
    return path


UFF_TOML = '[[sources]]\nkind = "uff"\nfile = "psd.uff"\n'


def test_uff_size_is_capped(tmp_path, monkeypatch):
    from hexlin.io import uff

    size = write_psd_uff(tmp_path / "psd.uff").stat().st_size
    assert len(load_sources(write_sources(tmp_path, UFF_TOML))) == 1
    monkeypatch.setattr(uff, "MAX_UFF_BYTES", 1000)
    with pytest.raises(ModelError, match=rf"^sources\[0\]\.file: '.*psd.uff' has {size} bytes, "
                                         r"more than the 1000 accepted$"):
        load_sources(write_sources(tmp_path, UFF_TOML))


def test_truncated_uff_says_truncated_naming_the_file(tmp_path):
    path = write_psd_uff(tmp_path / "psd.uff")
    path.write_bytes(path.read_bytes()[:len(path.read_bytes()) // 2])
    with pytest.raises(ModelError, match=r"^sources\[0\]\.file: psd.uff is truncated or "
                                         r"unreadable: \d+ bytes but no complete UFF record$"):
        load_sources(write_sources(tmp_path, UFF_TOML))


STRUCTURE_TOML = ('[structure]\nkind = "matrices"\nfile = "{name}"\n'
                  'interface = [0, 1, 2, 3, 4, 5]\n')


def test_op4_header_declaring_a_huge_matrix_is_refused(tmp_path):
    """A 100-byte sparse OP4 declaring 4001 x 4001 (the cap is the largest structure)."""
    from hexlin.io.op4 import read_op4

    header = "    4001    4001       6       2M       1P,3E23.16\n"
    body = "       1       0       3\n       1       1\n 1.0000000000000000E+00\n"
    end = "    4002       1       1\n 1.0000000000000000E+00\n"
    path = tmp_path / "big.op4"
    path.write_text(header + body + end)
    with pytest.raises(ModelError, match=r"matrix 'M': 4001 x 4001 is larger than the 16000000 "
                                         r"entries accepted"):
        read_op4(path)


@pytest.mark.slow
def test_npz_header_declaring_a_huge_matrix_is_refused_before_reading(tmp_path):
    """A compressed npz of zeros inflates to 200 MB: refused from its header."""
    from hexlin.structure import load_structure

    np.savez_compressed(tmp_path / "big.npz", M=np.zeros((5000, 5000)), K=np.eye(2))
    assert (tmp_path / "big.npz").stat().st_size < 1_000_000
    (tmp_path / "s.toml").write_text(STRUCTURE_TOML.format(name="big.npz"))
    with pytest.raises(ModelError, match=r"^structure.file: '.*big.npz': array 'M' is 5000 x "
                                         r"5000, 25000000 entries, more than the 16000000 "
                                         r"accepted$"):
        load_structure(tmp_path / "s.toml")


# ---------------------------------------------------------------------------------
# item 25: design studies
# ---------------------------------------------------------------------------------

STUDY = """
model = "hexapod2"
[parameters]
"hexapod.gamma" = [0.9, 1.9]
[search]
method = "sobol"
budget = 64
chunk_size = 64
[[objectives]]
metric = "isotropy"
"""


def study_file(tmp_path, text):
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("edit, message", [
    (("budget = 64", "budget = 1000000000"),
     r"^search\.budget: 1000000000 is more than the 10000000 accepted$"),
    (("chunk_size = 64", "chunk_size = 1000000"),
     r"^search\.chunk_size: 1000000 is more than the 200000 accepted$"),
    (('method = "sobol"', 'method = "grid"\npoints = 100000'),
     r"^search\.points: 100000 is more than the 10000 accepted$"),
    (('method = "sobol"', 'method = "nsga2"\npopulation = 1000000'),
     r"^search\.population: 1000000 is more than the 100000 accepted$"),
    (("[[objectives]]", "[output]\nbest = 100000\n[[objectives]]"),
     r"^output\.best: 100000 is more than the 100 accepted$"),
    (("[[objectives]]", "[metrics]\nband_hz = [1.0, 10.0, 100000000]\n[[objectives]]"),
     r"^metrics\.band_hz: 100000000 points, more than the 10000 accepted$"),
    (('"hexapod.gamma" = [0.9, 1.9]',
      '"hexapod.gamma" = [0.9, 1.9]\n"hexapod.beta" = [0.1, 0.5]\n"strut.k" = [1e3, 1e5]'),
     None),
])
def test_study_sizes_are_capped(tmp_path, edit, message):
    from hexlin.design.study import load_study

    text = STUDY.replace(*edit)
    if message is None:  # a grid of 3 ranges at 1000 points: 1e9 designs
        text = text.replace('method = "sobol"', 'method = "grid"\npoints = 1000')
        text = text.replace("budget = 64\n", "")
        message = (r"^search\.points: the grid has 1000000000 designs, more than the 10000000 "
                   r"accepted")
    with pytest.raises(ModelError, match=message):
        load_study(study_file(tmp_path, text))


def test_study_storage_is_checked_against_the_free_disk_space(tmp_path, monkeypatch):
    import shutil

    from hexlin.design import study as study_module

    study = study_module.load_study(study_file(tmp_path, STUDY.replace(
        "budget = 64", "budget = 10000000")))
    need = study_module.storage_estimate(study)
    assert 2 * 300 * 10_000_000 < need < 2 * 600 * 10_000_000  # about 400 bytes a row, twice
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage",
                        lambda path: usage._replace(free=71 * 10 ** 9 // 100))
    with pytest.raises(ModelError, match=r"^search\.budget: 10000000 designs need about \S+ GB "
                                         r"for chunks/ and results\.parquet in '.*out', but "
                                         r"only 0\.71 GB are free there"):
        study_module.check_storage(study, tmp_path / "new" / "out")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage._replace(free=10 * need))
    study_module.check_storage(study, tmp_path / "out")


def test_chunk_bounds_is_lazy():
    from hexlin.design.core import chunk_bounds

    import inspect

    assert inspect.isgenerator(chunk_bounds(10, 3))
    assert next(chunk_bounds(10 ** 15, 1)) == (0, 1)  # a list would not fit in memory
    assert list(chunk_bounds(5, 2)) == [(0, 2), (2, 4), (4, 5)]


def test_workers_are_capped_at_a_multiple_of_the_cpus(monkeypatch):
    import concurrent.futures
    import os

    from hexlin.design import core

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert core.check_workers(8) == 8
    with pytest.raises(ModelError, match=r"^--workers: 42 is more than the 8 accepted "
                                         r"\(4 per CPU, 2 CPUs\)$"):
        core.check_workers(42)
    executor = concurrent.futures.ProcessPoolExecutor(42)
    try:
        with pytest.raises(ModelError, match=r"^--workers: 42 is more than the 8 accepted"):
            core.evaluate("hexapod2", {"payload.mass": [1.0, 2.0]}, executor=executor,
                          chunk_size=1)
        assert not executor._processes  # refused before any process started
    finally:
        executor.shutdown()


# ---------------------------------------------------------------------------------
# items 29 and 30: designs that overflow
# ---------------------------------------------------------------------------------

def test_an_overflowing_design_with_a_band_metric_leaves_the_rest_of_the_chunk():
    from hexlin.design import evaluate

    alone = evaluate("hexapod2", {"strut.c": [1.0]}, metrics=["cross_peak_db"])
    t = evaluate("hexapod2", {"strut.c": [1.0, 1e308]}, metrics=["cross_peak_db"])
    assert t["valid"].tolist() == [True, False]
    assert t["reason"][1].startswith("C: the damping matrix overflows")
    for name in alone.columns:
        if name not in ("reason",):
            np.testing.assert_array_equal(t[name][:1], alone[name], err_msg=name)


def test_a_design_whose_metrics_are_not_finite_is_not_valid():
    """Valid means every built-in metric is finite (and every frequency > 0).

    A payload of 1e20 or 1e300 kg puts the payload modes' eigenvalues below the round-off
    of the strut modes' (eps * lambda_max): whether they come out as a tiny positive number
    or as zero depends on the machine's LAPACK kernels, so there only the invariant is
    held. A heavy payload whose modes are resolved (1e6 kg) is valid and as linearize.
    """
    from hexlin.design import evaluate
    from hexlin.design.batch import build, design_base
    from hexlin.design.core import non_finite_metrics
    from hexlin.design.metrics import metric_options

    t = evaluate("hexapod2", {"payload.mass": [1.0, 1e6, 1e20, 1e300]},
                 metrics=["cross_peak_db"])
    assert t["valid"][0] and t["valid"][1]
    heavy = build(design_base(hexlin.preset("hexapod2")), {"payload.mass": 1e6})
    assert t["f1_hz"][1] == pytest.approx(hexlin.linearize(heavy).natural_frequencies()[0],
                                          rel=1e-6)
    for i in (2, 3):
        assert t["valid"][i] or t["reason"][i].startswith(("metrics: ", "modes: "))
    for name in t.columns:
        if t[name].dtype != object and name != "valid":
            assert np.all(np.isfinite(t[name][t["valid"]])), name
            if name[0] == "f" and name.endswith("_hz") and name[1:-3].isdigit():
                assert np.all(t[name][t["valid"]] > 0), name
    options = metric_options(["cross_peak_db"])
    columns = {name: np.ones(3) for name in options.columns}
    columns["f1_hz"] = np.array([1.0, 0.0, np.nan])
    columns["cross_peak_db"] = np.array([np.inf, 1.0, 1.0])
    reason = non_finite_metrics(columns, options, 6)
    assert reason[0].startswith("metrics: cross_peak_db = inf (not finite)")
    assert reason[1].startswith("metrics: f1_hz = 0.0 (not finite and > 0)")
    assert reason[2].startswith("metrics: f1_hz = nan (not finite and > 0)")


def test_evaluation_hz_is_capped():
    from hexlin.design import evaluate

    with pytest.raises(ModelError, match=r"^evaluation_hz: must be a frequency > 0 Hz and at "
                                         r"most 1e\+150 Hz, got 1e\+300$"):
        evaluate("hexapod2", {"payload.mass": [1.0]}, metrics=["H_at_db"], evaluation_hz=1e300)
    t = evaluate("hexapod2", {"payload.mass": [1.0]}, metrics=["H_at_db"], evaluation_hz=1e150)
    assert np.all(np.isfinite(t["H11_at_db"][t["valid"]]))


@pytest.mark.parametrize("address", ["ucx://127.0.0.1:8786", "tls://127.0.0.1:8786",
                                     "127.0.0.1:8786"])
def test_unsupported_scheduler_schemes_are_one_line(address):
    from hexlin.design.core import connect_scheduler

    with pytest.raises(ModelError, match=r"^--scheduler: unsupported address .*; valid: "
                                         r"tcp://host:port, inproc://host:port$"):
        connect_scheduler(address)


@pytest.mark.slow
def test_a_silent_scheduler_times_out():
    """A peer that accepts the connection and never answers: refused after the timeout
    (distributed.Client waited forever for the handshake)."""
    pytest.importorskip("distributed")
    import socket
    import threading
    import time

    from hexlin.design.core import connect_scheduler

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    held = []
    threading.Thread(target=lambda: held.append(server.accept()), daemon=True).start()
    start = time.monotonic()
    try:
        with pytest.raises(ModelError, match=r"^--scheduler: 'tcp://127\.0\.0\.1:\d+' did not "
                                             r"answer within 1 s"):
            connect_scheduler(f"tcp://127.0.0.1:{server.getsockname()[1]}", timeout=1.0)
    finally:
        server.close()
        for conn, _ in held:
            conn.close()
    assert time.monotonic() - start < 30


# ---------------------------------------------------------------------------------
# item 29: structures
# ---------------------------------------------------------------------------------

def test_rayleigh_damping_with_m_and_k_of_different_sizes_is_one_line():
    from hexlin.structure import matrices

    with pytest.raises(ModelError, match=r"^structure\.K: must be 7 x 7 like M, got 8 x 8$"):
        matrices(np.eye(7), np.eye(8), rayleigh=[0.1, 1e-4], interface=range(6))


def test_an_overflowing_residual_is_refused_naming_it():
    from hexlin.structure import modal
    from hexlin.structure.examples import panel_modal

    m = panel_modal(12, residual=True)
    with pytest.raises(ModelError, match=r"^structure\.residual: an entry of 1e\+300 is more "
                                         r"than the 1e\+100 accepted"):
        modal(np.sqrt(np.diag(m.K)) / (2 * np.pi), 0.01,
              joints=m.shapes["joints"].reshape(6, 6, -1), outputs=m.shapes["outputs"],
              residual=1e300 * np.eye(len(m.residual)))


# ---------------------------------------------------------------------------------
# item 30: command lines and files
# ---------------------------------------------------------------------------------

@pytest.mark.parametrize("prog, argv, option", [
    ("bode", ["hexapod2", "--fmin", "1_0"], "--fmin"),
    ("bode", ["hexapod2", "--fmax", "inf"], "--fmax"),
    ("bode", ["hexapod2", "--points", "1_0"], "--points"),
    ("bode", ["hexapod2", "--points", "3.5"], "--points"),
    ("budget", ["hexapod2", "--sources", "example:wheel_sources.toml", "--band", "1", "1_000"],
     "--band"),
    ("budget", ["hexapod2", "--sources", "example:wheel_sources.toml", "--points", "١٠"],
     "--points"),
])
def test_numeric_options_are_ascii_decimal(tmp_path, capsys, prog, argv, option):
    import importlib

    main = importlib.import_module(f"hexlin.cli.{prog}").main
    out = tmp_path / "out"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"hexlin.{prog}: error: argument {option}: must be "), err
    assert not out.exists()


@pytest.mark.parametrize("option", ["-o", "--png"])
def test_plateau_empty_output_names_are_refused_at_parse_time(capsys, option):
    from hexlin.cli.plateau import main

    assert main(["bipod", option, ""]) == 2
    err = capsys.readouterr().err
    assert err == f"hexlin.plateau: error: argument {option.replace('-o', '-o/--output')}: must " \
                  "name a file, got ''\n", err


def test_stale_partial_files_of_a_dead_process_are_cleaned(tmp_path):
    import subprocess
    import sys

    from hexlin.io.files import atomic_write, text_writer

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = tmp_path / f".report.txt.{dead}.abc123.partial"
    alive = tmp_path / f".report.txt.{os_getpid()}.def456.partial"  # a running writer's
    other = tmp_path / f".notes.txt.{dead}.abc123.partial"  # another target's
    foreign = tmp_path / ".report.txt.partial"  # not hexlin's pattern
    for p in (stale, alive, other, foreign):
        p.write_text("half")
    atomic_write(tmp_path / "report.txt", text_writer("done"))
    assert (tmp_path / "report.txt").read_text() == "done"
    assert not stale.exists()
    assert alive.exists() and other.exists() and foreign.exists()


def os_getpid():
    import os
    return os.getpid()
