import math
import os

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

from hexlin.description.geometry import TABLE2_STRUT
from hexlin.description.model import Link, Manipulator, Payload, Strut

PRESET_HEXAPODS = ("hexapod1", "hexapod2", "hexapod3")

# The command lines draw their figures in the test's own process, where tests look at
# them; the second process of hexlin.cli.common.figure_process is tested on its own
# (tests/test_budget_cli.py), which unsets this.
os.environ.setdefault("HEXLIN_FIGURE_PROCESS", "0")

# CI runs the same examples every time (set CI=true); locally hypothesis explores freely.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


def pytest_configure(config):
    """Under pytest-xdist (``-n 2`` in pyproject's addopts) each worker is one process per
    core, so each gets one BLAS thread: OpenBLAS's threads spin while they wait, and two
    workers with a thread per core each would take turns on the two cores. Set in the
    controller before the workers start (they inherit it before importing numpy); a value
    the caller set is kept."""
    if getattr(config.option, "numprocesses", None) and "PYTEST_XDIST_WORKER" not in os.environ:
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(name, "1")


@pytest.fixture(scope="session", autouse=True)
def _private_derivation_cache(tmp_path_factory):
    """Every test run derives into its own cache directory (never the user's).

    Under pytest-xdist the workers of one run share it (the folder above each worker's
    own ``popen-gwN``, which is the run's): what one worker derives or compiles (SymPy
    derivations, numba's machine code: up to a minute each) the other loads. The cache
    writes every entry atomically (temporary file, then ``os.replace``: workers that
    derive the same model at once write the same entry), so sharing it is safe.
    """
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.getbasetemp().parent / "hexlin-cache"
    else:
        folder = tmp_path_factory.mktemp("hexlin-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HEXLIN_CACHE_DIR", str(folder))
        yield


@pytest.fixture(autouse=True)
def _agg_backend():
    import matplotlib
    matplotlib.use("Agg")
    yield
    import matplotlib.pyplot as plt
    plt.close("all")


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@st.composite
def random_manipulators(draw, bc=None, n_links=None):
    """Random well-conditioned manipulators: 6-8 links, random struts and payload."""
    rng_seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(rng_seed)
    count = n_links or draw(st.integers(6, 8))
    payload = Payload(mass=float(rng.uniform(5, 50)),
                      inertia=list(rng.uniform(0.2, 2.0, 3)),
                      orientation=list(rng.uniform(-math.pi, math.pi, 3) * [1, 0.45, 1]))
    links = []
    for i in range(count):
        azimuth = 2 * math.pi * (i + rng.uniform(-0.3, 0.3)) / count
        pin = [0.25 * math.cos(azimuth), 0.25 * math.sin(azimuth), rng.uniform(-0.05, 0.08)]
        direction = _unit([rng.normal(), rng.normal(), -abs(rng.normal()) - 0.8])
        strut = Strut(L=float(rng.uniform(0.15, 0.5)), k=float(rng.uniform(1e3, 1e4)),
                      c=float(rng.uniform(0, 20)), eta_t=float(rng.uniform(0.4, 1.0)),
                      m_t=float(rng.uniform(0.05, 1.0)), I_t=float(rng.uniform(1e-4, 5e-3)),
                      eta_b=float(rng.uniform(0, 0.5)), m_b=float(rng.uniform(0.05, 1.0)),
                      I_b=float(rng.uniform(1e-4, 5e-3)))
        link_bc = bc or ("pin-slider", "pin-pin")[int(rng.integers(2))]
        links.append(Link(pin=pin, direction=direction, strut=strut, bc=link_bc))
    g = draw(st.sampled_from([None, [0.01, -0.02, -0.3]]))
    return Manipulator(payload=payload, links=links, reference_point=g, name="random")


def table2_links(directions, pins, bc="pin-slider"):
    return [Link(pin=p, direction=d, strut=TABLE2_STRUT, bc=bc) for p, d in zip(pins, directions)]


#: Round-off floor of a transfer matrix, relative to its largest entry at the same frequency:
#: an entry that is zero by symmetry comes out of the linear algebra at about 1e-16 of the
#: largest (-320 dB), at a level that depends on the BLAS and the release; anything a model
#: transmits physically is far above 1e-12 (-240 dB).
ROUND_OFF_FLOOR = 1e-12


def assert_transfer_close(actual, expected, rtol, floor=ROUND_OFF_FLOOR):
    """Two transfer matrices ``[n_f, n_out, n_in]`` agree entry by entry.

    Each entry must agree to ``rtol`` of itself plus ``floor`` times the largest entry of
    the expected matrix at the same frequency; entries zero by symmetry are so held to the
    floor (round-off is compared against a floor, never digit by digit).

    Parameters
    ----------
    actual, expected : array_like
        Complex (or magnitude) arrays of the same shape, frequency first.
    rtol : float
        Relative tolerance of each entry (the accuracy of the quantity compared).
    floor : float
        Absolute tolerance as a fraction of each frequency's largest entry.
    """
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    axes = tuple(range(1, expected.ndim)) if expected.ndim > 1 else None
    scale = np.abs(expected).max(axis=axes, keepdims=True) if axes else np.abs(expected).max()
    error = np.abs(actual - expected)
    bound = rtol * np.abs(expected) + floor * scale
    worst = np.unravel_index(np.argmax(error - bound), error.shape)
    assert np.all(error <= bound), (
        f"entry {worst}: {actual[worst]} against {expected[worst]} "
        f"(error {error[worst]:.3g}, bound {bound[worst]:.3g})")


def assert_db_close(actual_db, expected_db, db_tol, floor=ROUND_OFF_FLOOR):
    """Two magnitude arrays in dB ``[n_f, n_out, n_in]`` agree where they are not round-off.

    Entries of the expected matrix above ``floor`` times its largest entry at the same
    frequency agree within ``db_tol`` dB; entries below it (zero by symmetry: round-off,
    or hexlin's exact-zero -400 dB) must be below the floor in both.

    Parameters
    ----------
    actual_db, expected_db : array_like
        Magnitudes in dB, frequency first.
    db_tol : float
        Tolerance in dB of the entries that carry signal.
    floor : float
        The round-off floor as a fraction of each frequency's largest entry.
    """
    actual_db, expected_db = np.asarray(actual_db, float), np.asarray(expected_db, float)
    assert actual_db.shape == expected_db.shape, (actual_db.shape, expected_db.shape)
    axes = tuple(range(1, expected_db.ndim))
    floor_db = expected_db.max(axis=axes, keepdims=True) + 20 * np.log10(floor)
    signal = expected_db > floor_db
    np.testing.assert_allclose(actual_db[signal], expected_db[signal], rtol=0, atol=db_tol)
    noise = np.broadcast_to(floor_db, expected_db.shape)[~signal]
    assert np.all(actual_db[~signal] <= noise), "an entry zero by symmetry carries signal"
