"""Grids that see the peaks (issue 22, item 2): resonance_grid and refine_peaks."""

import numpy as np
import pytest

from hexlin.conventions import frequency_grid, refine_peaks, resonance_grid
from hexlin.errors import ModelError


def _two_modes(f):
    """|H| of two modes damped 0.1 % and 0.3 %, neither on the log grid."""
    f = np.asarray(f, float)[:, None]
    h = 1 / (1 - (f / 401.3) ** 2 + 2j * 0.001 * f / 401.3)
    h2 = 0.3 / (1 - (f / 733.7) ** 2 + 2j * 0.003 * f / 733.7)
    return np.abs(np.hstack([h, h2, h + h2]))


@pytest.mark.slow
def test_a_mode_damped_0p1_percent_between_grid_points_is_resolved():
    fn, zeta = np.array([401.3, 733.7]), np.array([0.001, 0.003])
    dense = np.geomspace(300, 900, 2_000_001)
    truth = _two_modes(dense).max(axis=0)
    log = frequency_grid(10.0, 1000.0, 400)
    under = 20 * np.log10(truth / _two_modes(log).max(axis=0))
    assert under.max() > 3  # the log grid steps over the 0.1 % mode
    grid = resonance_grid(10.0, 1000.0, 400, fn, zeta)
    values = _two_modes(grid)
    assert np.all(20 * np.log10(truth / values.max(axis=0)) < 0.1)
    where, peak = refine_peaks(_two_modes, grid, values)
    assert np.all(np.abs(20 * np.log10(peak / truth)) < 1e-3)
    assert np.all(peak >= values.max(axis=0))
    # a single mode peaks at f_n sqrt(1 - 2 zeta^2) with 1 / (2 zeta sqrt(1 - zeta^2))
    exact = 401.3 * np.sqrt(1 - 2 * 0.001 ** 2)
    assert where[0] == pytest.approx(exact, rel=1e-6)
    assert peak[0] == pytest.approx(1 / (2 * 0.001 * np.sqrt(1 - 0.001 ** 2)), rel=1e-6)
    # refined from the plain log grid it is found too when the peak is in the bracket
    w2, p2 = refine_peaks(_two_modes, log, _two_modes(log))
    assert p2[0] == pytest.approx(peak[0], rel=1e-6)


def test_the_log_grid_is_kept_whole_and_modes_outside_the_band_add_nothing():
    log = frequency_grid(10.0, 1000.0, 400)
    grid = resonance_grid(10.0, 1000.0, 400, [5.0, 401.3, 2000.0, np.nan], [0.01] * 4)
    assert np.all(np.isin(log, grid)) and np.all(np.diff(grid) > 0)
    assert grid[0] == 10.0 and grid[-1] == 1000.0
    assert len(grid) == 400 + 15
    assert np.array_equal(resonance_grid(10.0, 1000.0, 400), log)
    # a mode at the band's edge adds only the points inside the band
    edge = resonance_grid(10.0, 1000.0, 400, [1000.0], [0.01])
    assert edge.max() == 1000.0 and len(edge) == 400 + 7


def test_bad_mode_lists_are_one_line():
    with pytest.raises(ModelError, match="damping_ratios: must have one value"):
        resonance_grid(10.0, 1000.0, 400, [100.0, 200.0], [0.01])
    with pytest.raises(ModelError, match="--fmax"):
        resonance_grid(10.0, 5.0, 400, [100.0], [0.01])


def test_columns_without_a_peak_keep_their_grid_values():
    f = frequency_grid(1.0, 10.0, 20)
    values = np.column_stack([np.zeros(20), f, np.full(20, np.nan)])
    where, peak = refine_peaks(lambda x: np.column_stack([0 * x, x, np.nan * x]), f, values)
    assert peak[0] == 0 and peak[1] == pytest.approx(10.0) and where[1] == pytest.approx(10.0)
    assert np.isnan(peak[2])
