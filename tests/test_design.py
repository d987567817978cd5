"""The batched design evaluator against one-design-at-a-time ``linearize``."""

import concurrent.futures
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexlin.design import evaluate
from hexlin.design.metrics import DEFAULT_METRICS
from hexlin.errors import ModelError
from hexlin.description.geometry import TABLE3, preset
from hexlin.description.toml import model_from_dict
from hexlin.conventions import magnitude_db
from hexlin.engines import linearize
from test_plants import many_links

STRUT = dict(L=0.3, k=5.0e3, c=7.2, eta_t=0.7, m_t=0.6, I_t=2.5e-3, eta_b=0.2, m_b=0.4,
             I_b=1.9e-3)
TABLE5_JOINT = {"axial": 140e3, "shear": 500.0, "bending": 83.0, "torsion": 1.83}


def reference_dict(row):
    """The model file of one design, written independently of hexlin.design."""
    hexapod = dict(TABLE3["hexapod2"], cm_below=0.03)
    strut = dict(STRUT)
    payload = {"mass": 25.0, "inertia": [0.7608, 0.7608, 0.48]}
    bc = "pin-slider"
    for name, value in row.items():
        table, _, key = name.partition(".")
        if name == "bc":
            bc = value
        elif table == "hexapod":
            hexapod[key] = value
        elif table == "strut":
            strut[key] = value
        elif name == "payload.mass":
            payload["mass"] = value
        elif name == "payload.Izz":
            payload["inertia"] = [0.7608, 0.7608, value]
        elif name == "payload.cm_offset":
            hexapod["cm_below"] = hexapod["cm_below"] - value
    if "L" in hexapod and "r_t" in hexapod and "r_b" in hexapod:
        del hexapod["r_t"]
    return {"bc": bc, "payload": payload, "strut": strut, "hexapod": hexapod}


def random_designs(seed, n=16):
    rng = np.random.default_rng(seed)
    p = {
        "hexapod.beta": rng.uniform(0.2, 2.8, n),
        "hexapod.gamma": rng.uniform(0.3, 2.8, n),
        "hexapod.phi_t": rng.uniform(-0.8, 0.8, n),
        "hexapod.L": rng.uniform(0.1, 0.5, n),
        "hexapod.cm_below": rng.uniform(-0.1, 0.1, n),
        "strut.k": rng.uniform(1e3, 1e4, n),
        "strut.m_t": rng.uniform(0.0, 1.0, n),
        "strut.eta_t": rng.uniform(0.3, 1.0, n),
        "strut.I_b": rng.uniform(0.0, 5e-3, n),
        "payload.mass": rng.uniform(5.0, 50.0, n),
        "payload.Izz": rng.uniform(0.1, 2.0, n),
        "payload.cm_offset": rng.uniform(-0.05, 0.05, n),
        "bc": rng.choice(["pin-slider", "pin-pin"], n).astype(object),
    }
    if seed % 2:  # lengths from the base-joint radius instead (r_t, r_b -> L)
        del p["hexapod.L"]
        p["hexapod.r_b"] = rng.uniform(0.05, 0.6, n)
    # Invalid rows: non-physical values and a geometry with coincident struts.
    a, b, c, d = rng.choice(n, 4, replace=False)
    p["strut.k"][a] = -5.0
    p["strut.eta_t"][b] = 1.5
    p["payload.mass"][c] = 0.0
    p["hexapod.beta"][d], p["hexapod.phi_t"][d] = 0.0, 0.0
    return p


def per_design(row):
    try:
        model = linearize(model_from_dict(reference_dict(row)))
    except ModelError as error:
        return None, str(error)
    return model, ""


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2 ** 32 - 1))
def test_batched_metrics_equal_linearize(seed):
    p = random_designs(seed)
    table = evaluate("hexapod2", p, metrics=["H_at_db"])
    n_invalid = 0
    for i in range(len(table)):
        row = {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in p.items()}
        model, reason = per_design(row)
        if model is None:
            n_invalid += 1
            assert not table["valid"][i]
            assert table["reason"][i] == reason
            assert np.isnan(table["isotropy"][i])
            continue
        assert table["valid"][i], table["reason"][i]
        f = model.natural_frequencies()
        got = np.array([table[f"f{j}_hz"][i] for j in range(1, 7)])
        # 1e-10 relative; eigenvalues of nearly unconstrained designs (f6/f1 > 100) carry
        # eps (f6/f1)^2 round-off in both computations, so the bound grows with it there.
        rtol = 1e-10 * max(1.0, (f[-1] / f[0]) ** 2 / 1e4)
        np.testing.assert_allclose(got, f, rtol=rtol)
        np.testing.assert_allclose(table["isotropy"][i], f[-1] / f[0], rtol=2 * rtol)
        limit = model.high_frequency_limit()
        db = magnitude_db(limit)
        scale = np.abs(limit).max()
        for a in range(6):
            for b in range(6):
                value = table[f"plateau_H{a + 1}{b + 1}_db"][i]
                if abs(limit[a, b]) > 1e-7 * scale:  # above round-off: 1e-10 relative
                    assert 10 ** (value / 20) == pytest.approx(abs(limit[a, b]), rel=1e-10)
                else:
                    assert 10 ** (value / 20) <= 1e-6 * scale
        np.testing.assert_allclose(table["force_plateau_db"][i], db[:3].max(), rtol=1e-10,
                                   atol=1e-9 if db[:3].max() > -300 else 200)
        np.testing.assert_allclose(table["moment_plateau_db"][i], db[3:].max(), rtol=1e-10)
        H = model.transfer_matrix([1000.0]).H[0]
        for a in range(6):
            got = 10 ** (table[f"H{a + 1}{a + 1}_at_db"][i] / 20)
            assert got == pytest.approx(abs(H[a, a]), rel=1e-9, abs=1e-12 * np.abs(H).max())
        strut_mass = sum(link.strut.m_s for link in model.manipulator.links)
        assert table["strut_mass_kg"][i] == pytest.approx(strut_mass, rel=1e-12)
    assert n_invalid >= 3  # mixed valid and invalid designs


def test_contract_columns_and_order():
    p = {"hexapod.gamma": np.array([1.2, 1.5]), "strut.m_t": np.array([0.1, 0.6])}
    table = evaluate("hexapod2", p)
    assert table.columns[:4] == ["hexapod.gamma", "strut.m_t", "valid", "reason"]
    assert table.columns[4:] == list(DEFAULT_METRICS)
    assert table.columns[4:10] == [f"f{i}_hz" for i in range(1, 7)]
    assert table.columns[11] == "plateau_H11_db" and table.columns[12] == "plateau_H12_db"
    assert table.columns[46] == "plateau_H66_db"
    frame = table.to_pandas()
    assert list(frame.columns) == table.columns and len(frame) == 2
    np.testing.assert_array_equal(table["hexapod.gamma"], p["hexapod.gamma"])


def test_pin_slider_force_rows_are_exact_zeros():
    table = evaluate("hexapod3", {"strut.m_b": np.linspace(0.0, 2.0, 5)})
    for a in range(1, 4):
        for b in range(1, 7):
            assert np.all(table[f"plateau_H{a}{b}_db"] == -400.0)
    assert np.all(table["force_plateau_db"] == -400.0)
    assert np.all(linearize(preset("hexapod3")).high_frequency_limit()[:3] == 0.0)
    # ... and they are not with pin-pin links
    pin_pin = evaluate("hexapod3", {"strut.m_b": np.array([0.4])}, bc="pin-pin")
    assert pin_pin["force_plateau_db"][0] > -60


def _compliant():
    """Planar base joints with a finite shear stiffness (rigid axial and bending)."""
    data = reference_dict({})
    data["joint"] = {"kind": "planar", "shear": 500.0}
    return model_from_dict(data)


@pytest.mark.parametrize("make", [lambda: preset("hexapod2").with_bc("pin-pin"),
                                  lambda: preset("hexapod1").with_bc("pin-pin"), _compliant],
                         ids=["hexapod2-pin-pin", "hexapod1-pin-pin", "compliant"])
def test_high_frequency_limit_is_h_at_high_frequency(make):
    model = linearize(make())
    limit = model.high_frequency_limit()
    scale = np.abs(limit).max()
    assert scale > 1e-3
    errors = [np.abs(model.transfer_matrix([f]).H[0] - limit).max() / scale
              for f in (1e5, 1e6, 1e7)]
    assert errors[-1] < 1e-3  # the accuracy 1e7 Hz allows (H - D ~ 1/f)
    assert errors[2] < errors[1] < errors[0]  # and it converges to it


def test_fully_compliant_base_joints_have_no_plateau():
    data = reference_dict({})
    data["joint"] = dict(TABLE5_JOINT)  # every component elastic: H falls as 1/f^2
    model = linearize(model_from_dict(data))
    assert np.all(model.high_frequency_limit() == 0.0)
    low = np.abs(model.transfer_matrix([1.0]).H[0]).max()
    assert np.abs(model.transfer_matrix([1e7]).H[0]).max() < 1e-12 * low


def test_compliant_designs_take_the_exact_path():
    data = reference_dict({})
    data["joint"] = dict(TABLE5_JOINT)
    shear = np.array([200.0, 2000.0])
    table = evaluate(data, {"joint.shear": shear})
    for i, value in enumerate(shear):
        d = reference_dict({})
        d["joint"] = dict(TABLE5_JOINT, shear=value)
        model = linearize(model_from_dict(d))
        np.testing.assert_allclose([table[f"f{j}_hz"][i] for j in range(1, 7)],
                                   model.natural_frequencies()[:6], rtol=1e-10)
        np.testing.assert_allclose(table["moment_plateau_db"][i],
                                   magnitude_db(model.high_frequency_limit()[3:]).max(),
                                   rtol=1e-10)
    bad = evaluate(data, {"joint.shear": np.array([-1.0])})
    assert not bad["valid"][0] and bad["reason"][0].startswith("joint.shear")


def test_hexapod2_has_the_best_dynamic_isotropy():
    values = {name: evaluate(name, {"payload.mass": np.array([25.0])})["isotropy"][0]
              for name in ("hexapod1", "hexapod2", "hexapod3")}
    for name, value in values.items():
        f = linearize(preset(name)).natural_frequencies()
        assert value == pytest.approx(f[-1] / f[0], rel=1e-10)
    assert min(values, key=values.get) == "hexapod2"
    assert values == pytest.approx({"hexapod1": 2.5078, "hexapod2": 2.2012,
                                    "hexapod3": 2.8404}, abs=5e-4)


def test_cm_offset_is_the_pin_height():
    a = evaluate("hexapod2", {"payload.cm_offset": np.array([0.02])})
    b = evaluate("hexapod2", {"hexapod.cm_below": np.array([0.01])})
    for name in DEFAULT_METRICS:
        if a[name][0] < -250:  # round-off zeros (symmetry) are noise in dB
            assert b[name][0] < -250
        else:
            np.testing.assert_allclose(a[name], b[name], rtol=1e-12, atol=1e-9)


def test_band_metrics_and_user_metric():
    def f_ratio(batch):
        return batch.frequencies_hz[:, 1] / batch.frequencies_hz[:, 0]

    table = evaluate("hexapod2", {"hexapod.gamma": np.array([1.2, math.pi / 2])},
                     metrics=["cross_peak_db", "resonance_peak_db", ("f_ratio", f_ratio)],
                     band_hz=np.logspace(-1, 3, 50))
    model = linearize(preset("hexapod2"))
    H = np.abs(model.transfer_matrix(np.logspace(-1, 3, 50)).H)
    off = ~np.eye(6, dtype=bool)
    assert table["cross_peak_db"][1] == pytest.approx(20 * np.log10(H[:, off].max()), rel=1e-9)
    diag = np.einsum("fii->fi", H).max()
    assert table["resonance_peak_db"][1] == pytest.approx(20 * np.log10(diag), rel=1e-9)
    assert table["f_ratio"][1] == pytest.approx(table["f2_hz"][1] / table["f1_hz"][1])


def test_executor_gives_identical_tables():
    p = random_designs(7, n=40)
    serial = evaluate("hexapod2", p, chunk_size=7)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        parallel = evaluate("hexapod2", p, chunk_size=7, executor=pool)
    assert serial.columns == parallel.columns
    for name in serial.columns:
        np.testing.assert_array_equal(serial[name], parallel[name])


@pytest.mark.parametrize("parameters, message", [
    ({"strut.q": [1.0]}, "parameters.strut.q: unknown parameter"),
    ({"strut.k": [1.0, 2.0], "strut.c": [1.0]}, "parameters: arrays must have equal lengths"),
    ({"strut.k": ["a"]}, "parameters.strut.k: must be numbers"),
])
def test_bad_parameters(parameters, message):
    with pytest.raises(ModelError, match=message.replace(".", r"\.")):
        evaluate("hexapod2", parameters)


def test_hexapod_parameters_need_a_hexapod_model():
    with pytest.raises(ModelError, match="hexapod.gamma: the starting model"):
        evaluate(preset("hexapod2"), {"hexapod.gamma": [1.0]})
    # other parameters work on any Manipulator
    t = evaluate(preset("hexapod2"), {"strut.k": [5e3]})
    assert t["isotropy"][0] == pytest.approx(2.2012, abs=5e-4)


def test_unknown_metric():
    with pytest.raises(ModelError, match="metrics: unknown metric 'nope'"):
        evaluate("hexapod2", {"strut.k": [5e3]}, metrics=["nope"])


def test_geometry_drawing_flags_struts_pointing_away_from_the_base():
    from hexlin.description.geometry import TABLE2_STRUT, hexapod_links
    from hexlin.plot import plot_geometry, wrong_way_struts
    from hexlin.description.model import Manipulator

    good = preset("hexapod1")
    assert wrong_way_struts(good) == []
    fig = plot_geometry(good)
    assert "warning" not in fig.axes[0].get_title()
    # gamma typed in degrees (54.7 instead of 0.955 rad): the struts point up
    links = hexapod_links(TABLE2_STRUT, beta=90.0, gamma=54.7, r_t=0.245, cm_below=0.03)
    wrong = Manipulator(payload=good.payload, links=links, name="degrees")
    assert wrong_way_struts(wrong) == list(range(6))
    ax = plot_geometry(wrong).axes[0]
    assert "6 strut(s) point away from the base" in ax.get_title()
    assert len(ax.lines) >= 6 + 2 + 3  # struts, pin and base polygons, frame axes


def test_locked_motions_bipod():
    table = evaluate("bipod", {"strut.m_b": np.array([0.4, 0.1])})
    for i, m_b in enumerate((0.4, 0.1)):
        model = linearize(preset("bipod").massless().__class__(
            payload=preset("bipod").payload, links=[
                link.__class__(pin=link.pin, direction=link.direction, bc=link.bc,
                               strut=link.strut.__class__(**dict(link.strut.to_dict(),
                                                                 m_b=m_b)))
                for link in preset("bipod").links], locked=preset("bipod").locked))
        f = model.natural_frequencies()
        np.testing.assert_allclose([table["f1_hz"][i], table["f2_hz"][i]], f, rtol=1e-10)
        assert np.isnan(table["f3_hz"][i]) and table["isotropy"][i] == pytest.approx(
            f[-1] / f[0])
        assert table["plateau_H11_db"][i] == pytest.approx(
            magnitude_db(model.high_frequency_limit())[0, 0], rel=1e-10)


def test_block_size_follows_memory():
    """Blocks are sized in link-designs: 8192 hexapods with the default metrics, a
    hundredth of that at 600 links, fewer with a band metric, and the temporaries of a
    block (traced by tracemalloc) stay within the budget whatever the link count."""
    import tracemalloc

    from hexlin.design import core
    from hexlin.design.batch import design_base
    from hexlin.design.metrics import metric_options
    plain, band = metric_options(), metric_options(["cross_peak_db"])
    assert core.block_designs(6, plain) == 8192
    sizes = [core.block_designs(n, plain) for n in (6, 60, 600, 6000)]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] >= 1
    for n, size in zip((6, 60, 600, 6000), sizes):
        assert size * (n * core.LINK_DESIGN_BYTES + core.DESIGN_BYTES) <= core.BLOCK_BYTES
        assert (size + 1) * (n * core.LINK_DESIGN_BYTES + core.DESIGN_BYTES) > core.BLOCK_BYTES
    assert core.block_designs(6, band) < core.block_designs(6, plain)
    budget = 4 * 2 ** 20
    rng = np.random.default_rng(0)
    for count in (6, 60):
        base = design_base(many_links(count))
        n = 4 * core.block_designs(count, plain, budget)
        p = {"strut.k": rng.uniform(2e3, 8e3, n), "payload.mass": rng.uniform(10, 40, n)}
        core.evaluate_chunk(base, {k: v[:2] for k, v in p.items()}, plain)  # lambdified
        tracemalloc.start()
        try:
            out = core.evaluate_chunk(base, p, plain, block_bytes=budget)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert out["valid"].all()
        results = n * (len(plain.columns) + 2) * 8  # the chunk's columns themselves
        assert peak <= budget + 2 * results, (count, peak / budget)


def test_results_do_not_depend_on_the_block_size():
    """Blocks of 1, 7 and 8192 designs give the same table, invalid rows and reasons
    included (every design is computed on its own in each batched operation)."""
    from hexlin.design import core
    from hexlin.design.batch import design_base
    from hexlin.design.metrics import metric_options
    p = random_designs(3, 40)
    options = metric_options(["H_at_db", "cross_peak_db", "resonance_peak_db"])
    base = design_base("hexapod2")
    per_design = 6 * core.LINK_DESIGN_BYTES + core.DESIGN_BYTES + core.BAND_DESIGN_BYTES
    tables = [core.evaluate_chunk(base, p, options, block_bytes=size * per_design)
              for size in (1, 7, 8192)]
    assert not tables[0]["valid"].all() and tables[0]["valid"].any()
    table = evaluate("hexapod2", p, metrics=options.groups, block_bytes=3 * per_design)
    assert np.array_equal(table["cross_peak_db"], tables[0]["cross_peak_db"], equal_nan=True)
    with pytest.raises(ModelError, match="block_bytes: must be an integer >= 1"):
        evaluate("hexapod2", p, block_bytes=0)
    for other in tables[1:]:
        assert other.keys() == tables[0].keys()
        for name, column in tables[0].items():
            assert np.array_equal(column, other[name],
                                  equal_nan=column.dtype != object), name


def test_one_eigen_solve_per_block(monkeypatch):
    """Each block solves one symmetric eigenproblem (its modes), not a second one for
    the check that every payload motion is resisted; band metrics add the one
    eigen-decomposition of their modal form."""
    from hexlin.design import core
    from hexlin.design.batch import design_base
    from hexlin.design.metrics import metric_options
    rng = np.random.default_rng(1)
    n = 300
    p = {"hexapod.gamma": rng.uniform(0.9, 2.0, n), "hexapod.beta": rng.uniform(0.8, 2.4, n),
         "strut.k": rng.uniform(2e3, 8e3, n), "payload.mass": rng.uniform(10, 40, n),
         "bc": rng.choice(["pin-slider", "pin-pin"], n).astype(object)}
    base = design_base("hexapod2")
    core.evaluate_chunk(base, {k: v[:2] for k, v in p.items()}, metric_options())
    calls = {"eigvalsh": 0, "eigh": 0, "eig": 0}
    for name in calls:
        original = getattr(np.linalg, name)

        def counted(*args, _name=name, _original=original, **kwargs):
            calls[_name] += 1
            return _original(*args, **kwargs)
        monkeypatch.setattr(np.linalg, name, counted)
    for metrics, eig in ((None, 0), (["cross_peak_db", "resonance_peak_db"], 1)):
        options = metric_options(metrics)
        block = -(-n // 3)
        per = (6 * core.LINK_DESIGN_BYTES + core.DESIGN_BYTES
               + (core.BAND_DESIGN_BYTES if metrics else 0))
        for name in calls:
            calls[name] = 0
        out = core.evaluate_chunk(base, p, options, block_bytes=block * per)
        assert out["valid"].all()
        assert calls == {"eigvalsh": 3, "eigh": 0, "eig": 3 * eig}, (metrics, calls)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2 ** 32 - 1))
def test_modes_prove_constrained_only_where_the_stiffness_check_agrees(seed):
    """Where :func:`constrained_by_modes` says constrained, the scaled-stiffness
    eigenvalue check of the exact path (:func:`unconstrained`) finds no free motion, on
    random designs with masses, inertias and stiffnesses over many decades."""
    from hexlin.design.batch import assemble, design_base
    from hexlin.engines.batched import _modes_hf
    from hexlin.engines.ideal import constrained_by_modes, unconstrained
    rng = np.random.default_rng(seed)
    n = 400
    p = {"hexapod.gamma": rng.uniform(0.01, 3.1, n), "hexapod.beta": rng.uniform(0.0, 3.1, n),
         "hexapod.phi_t": rng.uniform(-1, 1, n), "payload.mass": 10 ** rng.uniform(-3, 6, n),
         "payload.Izz": 10 ** rng.uniform(-6, 3, n), "strut.k": 10 ** rng.uniform(-3, 9, n)}
    a = assemble(design_base("hexapod2"), p)
    ok = ~a["bad"] & np.all(np.isfinite(a["K"]), axis=(1, 2))
    M, K = a["M"][ok], a["K"][ok]
    w2, _, _, chol = _modes_hf(M, K, a["B"][ok], a["Wa"][ok])
    proven = constrained_by_modes(w2, chol, a["coordinates"], a["length"][ok])
    free = unconstrained(K, a["coordinates"], a["length"][ok])
    assert not np.any(proven & free)
    assert proven.sum() > n // 4  # the bound is not vacuous
