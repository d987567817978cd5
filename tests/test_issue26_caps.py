"""Issue 26, items 21, 25, 29 and 30: hostile input refused in one line, sizes capped."""

import numpy as np
import pytest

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
