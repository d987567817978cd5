"""The compiled time domain: generated kernels, the derivation cache, compliant joints, warm start.

The compiled right-hand sides are generated from the same SymPy expressions as the numpy
ones (:mod:`hexlin.symbolic.codegen`); here they are held to the numpy path at random
states and through whole validation points, the compliant-joint model is held to the
constrained linear engine (its linearisation at rest and whole time-domain runs) and to
energy conservation, and the warm start to the paper's ramped start.
"""

import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import hexlin
from conftest import random_manipulators
from hexlin.description.geometry import preset
from hexlin.description.joints import PLANAR, SPHERICAL, JointStiffness
from hexlin.description.rotors import Rotor
from hexlin.engines import linearize
from hexlin.errors import CacheWarning, ModelError
from hexlin.studies.planar_joint import table5_joint
from hexlin.symbolic import cache, codegen
from hexlin.timedomain import (CompliantNonlinearModel, NonlinearModel, nonlinear_model,
                               simulate)

needs_numba = pytest.mark.skipif(not codegen.numba_available(), reason="numba not installed")


def db(x):
    return 20 * np.log10(np.abs(x))


def table5_model(**changes):
    """Hexapod 2 with the Table 5 planar joint at every base joint (the golden case)."""
    m = preset("hexapod2")
    joint = table5_joint()
    links = tuple(dataclasses.replace(link, joint=joint,
                                      strut=dataclasses.replace(link.strut, **changes))
                  for link in m.links)
    return dataclasses.replace(m, links=links, name="hexapod2-table5")


# --------------------------------------------------------------------------------------
# The derivation cache
# --------------------------------------------------------------------------------------

def test_cache_stores_rebuilds_corrupt_entries_and_can_be_disabled(tmp_path, monkeypatch):
    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(tmp_path))
    calls = []

    def build():
        calls.append(1)
        return {"value": 42}

    assert cache.cached_json("probe", build) == {"value": 42}
    assert cache.cached_json("probe", build) == {"value": 42} and len(calls) == 1
    path = tmp_path / cache.source_key() / "probe.json"
    assert json.loads(path.read_text())["value"] == {"value": 42}
    assert not list(path.parent.glob("*.tmp"))  # written through a temporary file
    path.write_text('{"value": 4')  # a partial write
    with pytest.warns(CacheWarning, match="unusable"):
        assert cache.cached_json("probe", build) == {"value": 42} and len(calls) == 2
    assert json.loads(path.read_text())["value"] == {"value": 42}
    monkeypatch.setenv("HEXLIN_CACHE_DIR", "off")
    assert cache.entry_dir() is None
    assert cache.cached_json("probe", build) == {"value": 42} and len(calls) == 3


def _good_pin_entry():
    """The ``pin_pin_slider`` entry as the session's cache holds it (built once)."""
    codegen.numeric_pin("pin-slider")
    return (cache.entry_dir() / "pin_pin_slider.json").read_bytes()


def _truncated_source(good: bytes) -> bytes:
    """The entry with its generated source cut after a whole line: still valid JSON
    and valid Python, but the function no longer returns anything."""
    entry = json.loads(good)
    source = entry["value"]["source"]
    entry["value"]["source"] = source[:source.rindex("return")]
    compile(entry["value"]["source"], "<cut>", "exec")
    return json.dumps(entry).encode()


DAMAGED_ENTRIES = {
    "wrong shape": lambda good: b'{"sha256": "0", "value": {"code": "x"}}',
    "plain old shape": lambda good: json.dumps({"text": "x"}).encode(),
    "truncated source": _truncated_source,
    "cut file": lambda good: good[:len(good) // 2],
    "not UTF-8": lambda good: good.replace(b"def ", b"def \xff\xfe", 1),
    "empty": lambda good: b"",
    "garbage": lambda good: bytes(range(256)) * 4,
}


@pytest.mark.parametrize("damage", list(DAMAGED_ENTRIES))
def test_a_damaged_cache_entry_is_a_miss_rebuilt_and_stored_again(damage, tmp_path,
                                                                   monkeypatch):
    """Any entry that cannot be loaded or used is deleted, rebuilt and stored again
    (one warning), and the rebuilt function gives the same numbers (issue 26 item 27)."""
    good = _good_pin_entry()
    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(tmp_path))
    path = cache.entry_dir() / "pin_pin_slider.json"
    path.write_bytes(DAMAGED_ENTRIES[damage](good))
    values = [np.linspace(0.1, 1.0, 4) + k for k in range(len(codegen.PIN_PARAMETERS))]
    with pytest.warns(CacheWarning, match="pin_pin_slider.json was unusable"):
        rebuilt = codegen.numeric_pin.__wrapped__("pin-slider")(*values)
    np.testing.assert_array_equal(rebuilt, codegen.numeric_pin("pin-slider")(*values))
    assert path.read_bytes() == good  # stored again, whole


def test_a_damaged_generated_module_file_is_rewritten(tmp_path, monkeypatch):
    """hexlin_rhs.py of the compiled back end holding non-UTF-8 or truncated code is
    replaced by the generated source (issue 26 item 27)."""
    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(tmp_path))
    source = "def twice(x):\n    return 2 * x\n"
    path = cache.entry_dir() / "hexlin_rhs.py"
    for damaged in (b"def twice(x):\n    return \xff\xfe\n", b"def twice(x):\n"):
        path.write_bytes(damaged)
        module = codegen._load_module(source, jit=False, name="hexlin_test_rewritten")
        assert module.twice(3) == 6
        assert path.read_text(encoding="utf-8") == source


@needs_numba
@pytest.mark.parametrize("damage", ["empty", "garbage"])
def test_a_damaged_numba_cache_file_is_a_miss(damage, tmp_path, monkeypatch):
    """An empty or garbage numba index (.nbi) or data (.nbc) file: the function is
    compiled again and the machine-code cache written anew (issue 26 item 27)."""
    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(tmp_path))
    source = "def twice(x):\n    return 2 * x\n"
    codegen._load_module(source, jit=True, name="hexlin_test_numba").twice(3)
    pycache = cache.entry_dir() / "__pycache__"
    files = sorted(pycache.glob("hexlin_rhs.twice-*"))
    assert {f.suffix for f in files} == {".nbi", ".nbc"}
    for damaged in files:
        for f in files:  # a clean start for each damaged file
            f.unlink(missing_ok=True)
        codegen._load_module(source, jit=True, name="hexlin_test_numba").twice(3)
        damaged.write_bytes(b"" if damage == "empty" else b"garbage\n" * 10)
        cache._WARNED.clear()
        with pytest.warns(CacheWarning, match="machine-code cache"):
            assert codegen._load_module(source, jit=True, name="hexlin_test_numba").twice(3) == 6
        # repaired: a fresh load finds the machine code (no warning, same answer)
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("error", CacheWarning)
            assert codegen._load_module(source, jit=True, name="hexlin_test_numba").twice(4) == 8


def test_a_cache_folder_others_can_write_to_is_not_used(tmp_path, monkeypatch):
    """A group- or world-writable cache folder (someone else could plant code there) is
    refused with one one-line warning; the process derives without a cache and never
    runs what the folder holds (issue 26 item 27)."""
    shared = tmp_path / "shared"
    planted = shared / cache.source_key()
    planted.mkdir(parents=True)
    value = {"planted": True}
    (planted / "probe.json").write_text(json.dumps({"sha256": cache._digest(value),
                                                    "value": value}))
    for folder, mode in ((shared, 0o777), (planted, 0o775)):
        os.chmod(shared, 0o700)
        os.chmod(planted, 0o700)
        os.chmod(folder, mode)
        monkeypatch.setenv("HEXLIN_CACHE_DIR", str(shared))
        cache._WARNED.clear()
        with pytest.warns(CacheWarning) as record:
            assert cache.entry_dir() is None
            assert cache.cached_json("probe", lambda: {"built": True}) == {"built": True}
        assert len(record) == 1
        message = str(record[0].message)
        assert "\n" not in message and f"{os.fspath(folder)} is writable by others" in message
        assert "without a cache" in message
    assert json.loads((planted / "probe.json").read_text())["value"] == value  # untouched


def test_no_temporary_folders_are_left_when_the_cache_is_unwritable(tmp_path, monkeypatch):
    """Without a usable cache the compiled module is built in memory: nothing named
    hexlin-XXXXXXXX is left in the temporary folder (issue 26 item 27)."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("HEXLIN_CACHE_DIR", str(blocker / "cache"))  # cannot be created
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temporary))
    assert cache.entry_dir() is None
    source = "def twice(x):\n    return 2 * x\n"
    for jit in (False, True) if codegen.numba_available() else (False,):
        module = codegen._load_module(source, jit=jit, name=f"hexlin_test_unwritable_{jit}")
        assert module.twice(3) == 6
    assert not list(temporary.iterdir())


def test_cache_key_follows_the_symbolic_sources():
    key = cache.source_key()
    assert len(key) == 16 and int(key, 16) >= 0
    assert set(cache._SOURCES) >= {"links.py", "codegen.py", "_kernels.py"}


def _hexlin_env(cache_dir, **extra):
    """The environment of a child process: this checkout's hexlin, the given cache."""
    root = str(pathlib.Path(__file__).resolve().parents[1])
    env = dict(os.environ, HEXLIN_CACHE_DIR=str(cache_dir), **extra)
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    return env, root


@pytest.mark.slow
def test_a_second_process_does_not_derive_again(tmp_path):
    """With the cache warm, a fresh process builds the numpy time domain and the linear
    model without importing SymPy at all (so without a derivation: the generated code
    runs in a namespace of its own). The first process starts from a copy of the
    session's entries: it derives what no earlier test of the session has stored
    (links.derive is called exactly when it writes entries), so the cold derivation is
    not paid twice; a copy, because under pytest-xdist the other worker writes entries
    into the session's cache while this test counts them. What it derived goes back to
    the session's cache."""
    session = cache.entry_dir()
    entry_dir = tmp_path / "cache" / session.name
    entry_dir.mkdir(parents=True, mode=0o700)
    os.chmod(entry_dir.parent, 0o700)
    for entry in session.glob("*.json"):  # whole entries only (written by os.replace)
        (entry_dir / entry.name).write_bytes(entry.read_bytes())
    env, root = _hexlin_env(entry_dir.parent, HEXLIN_NUMBA="0")
    build = ("from hexlin.description.geometry import preset\n"
             "from hexlin.timedomain import NonlinearModel\n"
             "from hexlin.engines import linearize\n"
             "m = preset('bipod').with_bc('pin-pin')\n"
             "NonlinearModel(m).energy(numpy.zeros(12)); linearize(m).transfer_matrix([1.0])\n")
    first_script = ("import numpy\n"
                    "from hexlin.symbolic import links\n"
                    "calls = []\n"
                    "derive, derive_nl = links.derive, links.derive_nonlinear\n"
                    "links.derive = lambda bc: calls.append(bc) or derive(bc)\n"
                    "links.derive_nonlinear = lambda bc: calls.append(bc) or derive_nl(bc)\n"
                    + build + "print(len(calls))\n")
    before = set(entry_dir.glob("*.json"))
    first = subprocess.run([sys.executable, "-c", first_script], env=env, capture_output=True,
                           text=True, check=True, cwd=root)
    assert (int(first.stdout) > 0) == bool(set(entry_dir.glob("*.json")) - before)
    # SymPy cannot be imported at all: building succeeds only from the cache
    second_script = "import sys\nsys.modules['sympy'] = None\nimport numpy\n" + build
    second = subprocess.run([sys.executable, "-c", second_script], env=env,
                            capture_output=True, text=True, cwd=root)
    assert second.returncode == 0, second.stderr
    for entry in set(entry_dir.glob("*.json")) - before:
        if not (session / entry.name).exists():
            cache.write_text(session / entry.name, entry.read_text(encoding="utf-8"))


@pytest.mark.slow
def test_processes_starting_at_once_on_a_cold_cache(tmp_path):
    """Two processes derive into one empty cache at the same time (compiling, where numba
    is installed): both succeed with the same right-hand side as this process's numpy
    path, no temporary file is left, and a later process finds every entry (no
    derivation)."""
    env, root = _hexlin_env(tmp_path)
    script = ("import json, sys, numpy\n"
              "from hexlin.description.geometry import preset\n"
              "from hexlin.timedomain import NonlinearModel\n"
              "m = NonlinearModel(preset('hexapod1').with_bc('pin-pin'), backend=sys.argv[1])\n"
              "y = numpy.linspace(-1, 1, 12) * 1e-3\n"
              "print(json.dumps(m.rhs(0.0, y, lambda t: numpy.ones(6)).tolist()))\n")
    backend = "compiled" if codegen.numba_available() else "numpy"
    runs = [subprocess.Popen([sys.executable, "-c", script, backend], env=env, cwd=root,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    outputs = [run.communicate() for run in runs]
    assert all(run.returncode == 0 for run in runs), [err for _, err in outputs]
    values = [np.array(json.loads(out)) for out, _ in outputs]
    assert np.array_equal(values[0], values[1])
    reference = NonlinearModel(preset("hexapod1").with_bc("pin-pin"), backend="numpy").rhs(
        0.0, np.linspace(-1, 1, 12) * 1e-3, lambda t: np.ones(6))
    assert np.abs(values[0] - reference).max() <= 1e-13 * np.abs(reference).max()
    assert not list(tmp_path.rglob("*.tmp"))
    check = ("from hexlin.symbolic import links\n"
             "links.derive = links.derive_nonlinear = None\n" + script)
    again = subprocess.run([sys.executable, "-c", check, backend], env=env, cwd=root,
                           capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert np.array_equal(np.array(json.loads(again.stdout)), values[0])


@pytest.mark.slow
def test_generated_numpy_code_sees_the_names_lambdify_gives_it():
    """Every global name in the cached numpy sources is, in hexlin's own namespace, the
    object SymPy's lambdify namespace holds (so a warm start need not import SymPy)."""
    import sympy as sp

    sources = [codegen._lambdify_source([sp.Symbol("x")], [sp.sqrt(sp.Symbol("x")) + sp.pi
                                                          + sp.sin(sp.Symbol("x"))], True)]
    for bc in ("pin-slider", "pin-pin"):
        for build in (codegen.numeric, codegen.numeric_plant, codegen.numeric_nonlinear,
                      codegen.pin_dynamics_code, codegen.numeric_pin):
            build(bc)
        for kind in ("linear", "plant", "nonlinear", "pin_dynamics", "pin"):
            name = f"{kind}_{bc.replace('-', '_')}"
            def strings(value):
                if isinstance(value, dict):
                    return [x for v in value.values() for x in strings(v)]
                if isinstance(value, list):
                    return [x for v in value for x in strings(v)]
                return [value] if isinstance(value, str) and "def " in value else []
            sources += strings(cache.cached_json(name, lambda: pytest.fail("not cached")))

    def names(code):
        found = set(code.co_names)
        for const in code.co_consts:
            if hasattr(const, "co_names"):
                found |= names(const)
        return found

    theirs = sp.lambdify([], 0, modules="numpy").__globals__
    ours = codegen._numpy_namespace()
    used = set().union(*(names(compile(src, "<src>", "exec")) for src in sources))
    used -= {"_lambdifygenerated"}
    assert used >= {"sqrt", "sin", "pi"}
    for name in sorted(used):
        assert name in ours and ours[name] is theirs[name], name


# --------------------------------------------------------------------------------------
# Compiled against numpy right-hand sides
# --------------------------------------------------------------------------------------

@needs_numba
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators(), st.integers(0, 2 ** 32 - 1), st.sampled_from([0.0, 0.05, 0.3]))
@pytest.mark.slow
def test_compiled_rhs_equals_numpy_rhs(manipulator, seed, size):
    compiled = NonlinearModel(manipulator, backend="compiled")
    reference = NonlinearModel(manipulator, backend="numpy")
    rng = np.random.default_rng(seed)
    for _ in range(3):
        y = rng.normal(size=12) * size
        w = rng.normal(size=6)
        a = compiled.rhs(0.0, y, lambda t: w)
        b = reference.rhs(0.0, y, lambda t: w)
        # the rates of the coordinates and the accelerations (Cholesky here, LU there:
        # the mass matrix scaled to a unit diagonal has a condition number near 1);
        # measured: at most 1.7e-15 of the largest entry
        assert np.abs(a[:6] - b[:6]).max() <= 1e-13 * np.abs(b[:6]).max(initial=1e-300)
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()


@needs_numba
@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
@pytest.mark.slow
def test_compiled_rhs_with_locked_motions(bc):
    manipulator = preset("bipod").with_bc(bc)  # the bipod is a planar, locked model
    assert manipulator.locked
    compiled = NonlinearModel(manipulator, backend="compiled")
    reference = NonlinearModel(manipulator, backend="numpy")
    rng = np.random.default_rng(1)
    for _ in range(5):
        y, w = rng.normal(size=12) * 0.05, rng.normal(size=6)
        a, b = compiled.rhs(0.0, y, lambda t: w), reference.rhs(0.0, y, lambda t: w)
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()


@st.composite
def compliant_joints(draw):
    """A random base joint (six springs, some damped, or some components rigid) and top
    joint."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    def value(low, high):
        return float(10 ** rng.uniform(np.log10(low), np.log10(high)))
    base = draw(st.sampled_from([
        JointStiffness(axial=value(1e4, 1e6), shear=[value(1e2, 1e4), value(1e2, 1e4)],
                       bending=[value(10, 500), value(10, 500)], torsion=value(0.5, 10),
                       shear_damping=float(rng.uniform(0, 5))),
        # rigid components: loop-closure constraints
        JointStiffness(axial=None, shear=value(1e2, 1e4), bending=None, torsion=0.0),
        JointStiffness(axial=None, shear=[value(1e2, 1e4), None],
                       bending=[value(10, 500), None], torsion=value(0.5, 10),
                       bending_damping=[float(rng.uniform(0, 1)), 0.0])]))
    top = draw(st.sampled_from([
        None,  # the ideal universal joint
        JointStiffness(axial=None, shear=None, bending=[value(1, 100), 0.0], torsion=None),
        JointStiffness(axial=value(1e5, 1e6), shear=value(1e4, 1e5), bending=0.0,
                       torsion=None, axial_damping=1.0)]))
    return base, top


def _with_joints(manipulator, base, top):
    links = tuple(dataclasses.replace(link, joint=base, top_joint=top)
                  for link in manipulator.links)
    return dataclasses.replace(manipulator, links=links)


@needs_numba
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_manipulators(), compliant_joints(), st.integers(0, 2 ** 32 - 1))
@pytest.mark.slow
def test_compiled_compliant_rhs_equals_plain_python(manipulator, joints, seed):
    manipulator = _with_joints(manipulator, *joints)
    try:
        linearize(manipulator)
    except ModelError:  # rigid components over-constraining a strut: neither engine
        assume(False)
    compiled = CompliantNonlinearModel(manipulator, backend="compiled")
    reference = CompliantNonlinearModel(manipulator, backend="numpy")
    rng = np.random.default_rng(seed)
    for _ in range(3):
        y = rng.normal(size=compiled.n_states) * 0.03
        w = rng.normal(size=6)
        a, b = compiled.rhs(0.0, y, lambda t: w), reference.rhs(0.0, y, lambda t: w)
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()
        ya, wa = y[:, None], w[:, None]
        oa, ob = compiled.outputs(ya, wa), reference.outputs(ya, wa)
        assert np.abs(oa - ob).max() <= 1e-13 * np.abs(ob).max()


@needs_numba
@pytest.mark.parametrize("model, f, j", [("hexapod1", 10.0, 2), ("hexapod3", 100.0, 1)])
@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
@pytest.mark.slow
def test_H_of_the_compiled_path_equals_the_numpy_path(model, f, j, bc):
    """At rtol 1e-11 the two paths give H to 1e-8 dB (measured: at most 1.5e-10 dB at the
    benchmark's 12 points, 6.2e-9 dB at rtol 1e-10). At the default rtol 1e-9 the right-
    hand sides still differ by round-off (1e-15), which LSODA's discrete step and order
    decisions amplify to the size of each path's own integration error (up to 3e-8 dB
    against a DOP853 run at rtol 1e-12): measured 5.2e-8 dB at Hexapod 1 pin-pin, 10 Hz,
    Fz, so there the two are held to 3e-7 dB (the machine code numba generates, and so
    the round-off, may differ between CPUs)."""
    manipulator = preset(model).with_bc(bc)
    for rtol, limit in ((1e-11, 1e-8), (1e-9, 3e-7)):
        runs = [simulate(manipulator, f, j + 1, backend=b, rtol=rtol)
                for b in ("compiled", "numpy")]
        a, b = runs[0].H, runs[1].H
        assert abs(db(a[j]) - db(b[j])) < limit
        # every entry that is not zero by symmetry (those are round-off, ~1e-16 of H_jj)
        big = np.abs(b) > 1e-6 * np.abs(b).max()
        assert np.abs(db(a[big]) - db(b[big])).max() < limit


# --------------------------------------------------------------------------------------
# Compliant joints in the time domain
# --------------------------------------------------------------------------------------

def _linearised(model):
    """State, input, output and feed-through matrices of the nonlinear model at rest
    (central differences; the outputs depend on the wrench only through the reactions
    of rigid base components)."""
    n, h = model.n_states, 1e-7
    zero = np.zeros(6)
    A, C = np.zeros((n, n)), np.zeros((6, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        A[:, k] = (model.rhs(0, e, lambda t: zero) - model.rhs(0, -e, lambda t: zero)) / (2 * h)
        C[:, k] = (model.outputs(e[:, None], zero[:, None])[:, 0]
                   - model.outputs(-e[:, None], zero[:, None])[:, 0]) / (2 * h)
    B = np.array([model.rhs(0, np.zeros(n), lambda t: w) for w in np.eye(6)]).T
    D = np.array([model.outputs(np.zeros((n, 1)), w[:, None])[:, 0] for w in np.eye(6)]).T
    return A, B, C, D


@pytest.mark.parametrize("which", ["table5", "random-top", "locked", "planar-shear", "mixed",
                                   "spherical", "spinning"])
@pytest.mark.slow
def test_linearisation_of_the_compliant_rhs_is_the_constrained_engine(which):
    """The Jacobian at rest gives the constrained engine's dynamics: the same undamped
    natural frequencies (from the c = 0 model) and the same H (coordinate-free checks,
    since the two models use different joint coordinates). Base joints with rigid
    components (loop closure: a planar joint with compliant shear, a mixed joint, the
    ideal spherical joint) included, and a tilted rigid wheel at 3000 rpm (the gyrostat
    term against the engine's gyroscopic matrix)."""
    if which == "table5":
        manipulator = table5_model()
    elif which == "spinning":
        manipulator = dataclasses.replace(table5_model(), rotors=(Rotor(
            name="RW1", polar_inertia=0.05, axis=[0.0, 0.6, 0.8], speed_rpm=3000.0),))
    elif which == "planar-shear":
        manipulator = _with_joints(preset("hexapod2"), JointStiffness(
            axial=None, shear=500.0, bending=None, torsion=0.0), None)
    elif which == "mixed":
        manipulator = _with_joints(preset("hexapod3"), JointStiffness(
            axial=None, shear=[500.0, None], bending=[80.0, None], torsion=2.0,
            shear_damping=[1.0, 0.0]), None)
    elif which == "spherical":
        manipulator = _with_joints(preset("hexapod1"), SPHERICAL, None)
    elif which == "random-top":
        top = JointStiffness(axial=3e5, shear=[2e4, 5e4], bending=[20.0, 0.0], torsion=None,
                             shear_damping=2.0)
        manipulator = _with_joints(preset("hexapod3"), table5_joint(bending_damping=0.3), top)
    else:
        manipulator = dataclasses.replace(_with_joints(preset("hexapod1"), table5_joint(),
                                                       None), locked=("x", "rz"))
    model, linear = nonlinear_model(manipulator), linearize(manipulator)
    A, B, C, D = _linearised(model)
    for f in (0.7, 3.0, 10.0, 31.6, 100.0, 300.0):
        s = 2j * np.pi * f
        H = C @ np.linalg.solve(s * np.eye(len(A)) - A, B) + D
        H_lin = linear.transfer_matrix([f]).H[0]
        assert np.abs(H - H_lin).max() <= 1e-6 * np.abs(H_lin).max(), f
    undamped = dataclasses.replace(manipulator, links=tuple(
        dataclasses.replace(link, strut=dataclasses.replace(link.strut, c=0.0))
        for link in manipulator.links))
    if which == "table5":
        A0 = _linearised(nonlinear_model(undamped))[0]
        lam = np.linalg.eigvals(A0)
        f_nl = np.sort(np.abs(lam.imag[lam.imag > 1e-6]) / (2 * np.pi))
        f_lin = np.sort(linearize(undamped).natural_frequencies())
        assert np.allclose(f_nl, f_lin, rtol=1e-5)


@pytest.mark.slow
def test_compliant_time_domain_agrees_with_the_linear_model():
    """Hexapod 2 with the Table 5 base joint: the diagonal at 100 Hz (all six inputs) and
    at 31.6 Hz (Fx, Tz). The benchmark runs 1, 10, 31.6 and 100 Hz on the whole diagonal."""
    manipulator = table5_model()
    linear = linearize(manipulator)
    points = [(100.0, j) for j in range(6)] + [(31.6, 0), (31.6, 5)]
    for f, j in points:
        run = simulate(manipulator, f, j + 1)
        H = linear.transfer_matrix([f]).H[0, :, j]
        assert abs(db(run.H[j]) - db(H[j])) < 0.1, (f, j)
        assert abs(db(run.H[j]) - db(H[j])) < 1e-3, (f, j)  # in fact much better


@needs_numba
@pytest.mark.slow
def test_undamped_compliant_model_conserves_energy():
    """Five periods of the slowest mode (2.7 Hz), about 180 of the fastest joint mode
    (96 Hz): some 3000 DOP853 steps at rtol 1e-10, so the integrator's own error
    accumulates to at most ~3e-7 of the energy (measured: 4e-9 after five periods,
    8.6e-9 after ten, 7.7e-8 after a hundred: it grows with the run, as an integration
    error does, while a wrong energy or right-hand side would show at once)."""
    from scipy.integrate import solve_ivp
    manipulator = table5_model(c=0.0)
    model = CompliantNonlinearModel(manipulator)
    f_low = linearize(manipulator).natural_frequencies().min()
    q = np.array([2e-3, 1e-3, 3e-3, 1e-2, -1e-2, 1e-2])
    y0 = model.state_from_linear(q, np.zeros(6))
    t_end = 5 / f_low
    sol = solve_ivp(model.rhs, (0, t_end), y0, method="DOP853", rtol=1e-10, atol=1e-13,
                    args=(lambda t: np.zeros(6),), t_eval=np.linspace(0, t_end, 1001))
    assert sol.success
    energy = model.energy(sol.y)
    drift = np.abs(energy - energy[0]).max() / energy[0]
    assert drift < 1e-6, drift
    assert np.ptp(sol.y[0]) > 1e-3


@pytest.mark.slow
def test_ideal_joints_as_rigid_components_give_the_ideal_time_domain():
    """The ideal planar and spherical base joints written as joint components (loop-
    closure constraints in the compliant model) against the ideal-joint model."""
    for bc, joint in (("pin-slider", PLANAR), ("pin-pin", SPHERICAL)):
        ideal = preset("hexapod3").with_bc(bc)
        as_joints = _with_joints(ideal, joint, None)
        assert isinstance(nonlinear_model(as_joints), CompliantNonlinearModel)
        a = simulate(ideal, 100.0, "Fy").H
        b = simulate(as_joints, 100.0, "Fy").H
        big = np.abs(a) > 1e-6 * np.abs(a).max()
        assert np.abs(db(a[big]) - db(b[big])).max() < 1e-5, bc


@pytest.mark.slow
def test_compliant_models_the_time_domain_cannot_take_say_why():
    free_spin = JointStiffness(axial=None, shear=None, bending=0.0, torsion=0.0)
    with pytest.raises(ModelError, match="no mass"):
        nonlinear_model(_with_joints(preset("hexapod2"), table5_joint(), free_spin))
    massless = dataclasses.replace(table5_model(), links=tuple(
        dataclasses.replace(link, strut=dataclasses.replace(link.strut, m_b=0.0))
        for link in table5_model().links))
    with pytest.raises(ModelError, match="mass"):
        nonlinear_model(massless)
    with pytest.raises(ModelError, match="compliant"):
        NonlinearModel(table5_model())


@pytest.mark.slow
def test_validate_takes_compliant_models():
    result = hexlin.validate(table5_model(), [200.0], ["Fz"], outputs=["Fz", "Mx"],
                             executor="serial", progress=False)
    assert np.abs(result.difference_db()[0, 2, 2]) < 0.01


# --------------------------------------------------------------------------------------
# Warm start
# --------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name, f, j", [("hexapod1", 10.0, 2), ("hexapod3", 1.0, 4),
                                        ("table5", 100.0, 0)])
def test_warm_start_agrees_with_ramped_start(name, f, j):
    manipulator = table5_model() if name == "table5" else preset(name)
    ramp = simulate(manipulator, f, j + 1)
    warm = simulate(manipulator, f, j + 1, start="steady")
    assert warm.plan.ramp_time == 0 and warm.plan.duration < ramp.plan.duration
    assert abs(db(warm.H[j]) - db(ramp.H[j])) < 0.01
    big = np.abs(ramp.H) > 1e-3 * np.abs(ramp.H).max()
    assert np.abs(db(warm.H[big]) - db(ramp.H[big])).max() < 0.01


def test_bad_run_options_are_model_errors():
    with pytest.raises(ModelError, match="start"):
        simulate(preset("hexapod1"), 10.0, "Fx", start="hot")
    with pytest.raises(ModelError, match="backend"):
        simulate(preset("hexapod1"), 10.0, "Fx", backend="fortran")
    with pytest.raises(ModelError, match="settle_periods"):
        simulate(preset("hexapod1"), 10.0, "Fx", start="steady", settle_periods=0)
