"""Issue 26 (second field trial): the budget's figures, tables and coupled modes."""

import csv
import io

import numpy as np
import pytest

import hexlin
from hexlin.budget import budget, example_path
from hexlin.conventions import magnitude_db
from hexlin.errors import ModelError


@pytest.fixture(scope="module")
def wheel_only():
    """The shipped wheel file alone (lines, no broadband), 10-1000 Hz, both BCs."""
    return budget("hexapod2", example_path("wheel_sources.toml"),
                  requirement=example_path("wheel_requirement.toml"), bc="both",
                  band_hz=(10.0, 1000.0), points=200)


# ----------------------------------------------------------------------------------
# 1. A figure kind the sources leave empty is refused in one line
# ----------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["spectra", "cumulative"])
def test_1_broadband_figures_without_a_broadband_source_are_refused(wheel_only, kind):
    with pytest.raises(ModelError, match=rf"^kind: '{kind}' needs a broadband source .*"
                                         r"available: lines$"):
        wheel_only.plot(kind)
    with pytest.raises(ModelError, match=r"available: lines, waterfall$"):
        wheel_only.results[0].plot(kind)



@pytest.fixture(scope="module")
def on_panel():
    """The wheel on the example panel's 30 modes, pin-pin: Fz is exactly zero on rigid
    ground (the wheel has no axial terms) and not on the panel."""
    from hexlin.structure.examples import panel_modal

    return budget("hexapod2", example_path("wheel_sources.toml"),
                  requirement=example_path("wheel_requirement.toml"), bc="pin-pin",
                  band_hz=(10.0, 1000.0), points=200, base=panel_modal(30))


def rows(b):
    return list(csv.DictReader(io.StringIO(b.csv_tables()["budget_summary.csv"])))


# ----------------------------------------------------------------------------------
# 3. The +-400 dB stand-ins for a ratio with an exact zero are shown as inf / -inf
# ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_3_exact_zero_ratios_are_inf_in_the_summary_and_csv(wheel_only, on_panel):
    r = on_panel.results[0]
    assert r.rigid_base.band_rms["Fz"] == 0.0 < r.band_rms["Fz"]
    assert r.band_rms_hard["Fz"] == 0.0
    # budget.json keeps the finite stand-ins (JSON has no inf)
    assert r.change_db["Fz"] == 400.0 and r.insertion_loss_band_db["Fz"] == -400.0
    for b in (wheel_only, on_panel):
        text = b.summary()
        assert "400.00" not in text
        assert "inf, -inf: a dB ratio with an exact zero" in text
        cells = {cell for text in b.csv_tables().values()
                 for row in csv.reader(io.StringIO(text)) for cell in row}
        assert not cells & {"400.0", "-400.0"}
    fz = [row for row in rows(on_panel) if row["axis"] == "Fz"][0]
    assert fz["change_db"] == "inf" and fz["insertion_loss_vs_rigid_hard_mount_db"] == "-inf"
    assert float(fz["change_db"]) == np.inf  # what a CSV reader makes of it
    fz_line = [line for line in on_panel.summary().splitlines()
               if line.split()[:1] == ["Fz"]][0]
    assert fz_line.split()[3:6] == ["inf", "0", "-inf"]
    # rigid ground: nothing transmitted on Fz, so the margin is inf (not 400.00)
    for row in rows(wheel_only):
        if row["axis"] == "Fz":
            assert row["worst_margin_db"] == "inf"


def test_3_finite_values_are_unchanged(wheel_only):
    r = wheel_only.results[0]
    fx = [row for row in rows(wheel_only) if row["axis"] == "Fx"][0]
    assert float(fx["insertion_loss_band_db"]) == r.insertion_loss_band_db["Fx"]
    assert float(fx["worst_margin_db"]) == r.margins["Fx"]["worst_margin_db"]


# ----------------------------------------------------------------------------------
# 4. budget_summary.csv: a pass/fail per axis beside the result's verdict
# ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_4_summary_csv_has_a_verdict_per_axis_beside_the_results(wheel_only, on_panel):
    table = rows(wheel_only)
    pin_pin = {row["axis"]: row for row in table if row["bc"] == "pin-pin"}
    assert pin_pin["Fx"]["axis_verdict"] == "fail" and pin_pin["Fx"]["verdict"] == "fail"
    assert pin_pin["Fz"]["axis_verdict"] == "pass" and pin_pin["Fz"]["verdict"] == "fail"
    assert pin_pin["Mx"]["axis_verdict"] == ""  # no requirement on Mx
    for row in table:
        if row["worst_margin_db"]:
            assert row["axis_verdict"] == ("pass" if float(row["worst_margin_db"]) >= 0
                                           else "fail")
    by_axis = {row["axis"]: row for row in rows(on_panel)}
    r = on_panel.results[0]
    for axis in ("Fx", "Fz"):
        assert by_axis[axis]["axis_verdict"] == ("pass" if r.margins[axis]["pass"] else "fail")
        assert by_axis[axis]["axis_verdict_rigid_base"] == (
            "pass" if r.rigid_base.margins[axis]["pass"] else "fail")
    assert by_axis["Fz"]["axis_verdict_rigid_base"] == "pass"
    assert by_axis["Fz"]["verdict_rigid_base"] == "fail"


# ----------------------------------------------------------------------------------
# 22. A very stiff structure keeps the isolator's modes
# ----------------------------------------------------------------------------------

def _rigid_structure(stiffness=None):
    from hexlin.structure import rigid

    return rigid(mass=50.0, inertia=[2.0, 2.0, 3.0], cm=[0.0, 0.0, -0.3],
                 stiffness=stiffness)


def test_22_a_penalty_mount_gives_the_rigid_ground_natural_frequencies():
    """1e15 N/m (and N m/rad) springs to ground: the structure is rigid ground to within
    m_payload / k, so the coupled modes below the mount's own (~1e6 Hz) are the
    isolator's rigid-ground ones (relative 1e-6: the penalty shifts them by ~1e-12, the
    eigenvalues of A, whose norm is ~1e15, are accurate to ~1e-8 relative here)."""
    from hexlin.budget import on_structure
    from hexlin.budget.core import plant_modes
    from hexlin.structure import couple

    iso = hexlin.linearize(hexlin.preset("hexapod2"))
    rigid_ground = iso.natural_frequencies()
    assert rigid_ground.min() > 2.0 and len(rigid_ground) == 6
    stiff = _rigid_structure([1e15] * 6)
    fn = couple(iso, stiff).natural_frequencies()
    low = fn[fn < 1e3]
    assert len(low) == 6 and fn[fn >= 1e3].min() > 1e5
    np.testing.assert_allclose(low, rigid_ground, rtol=1e-6)
    # what the budget reads as the modes (nearest mode of a peak)
    np.testing.assert_allclose(plant_modes(on_structure(iso, stiff)).frequencies_hz[:6],
                               rigid_ground, rtol=1e-6)


def test_22_a_free_structure_drops_exactly_its_rigid_body_modes():
    from hexlin.structure import couple

    iso = hexlin.linearize(hexlin.preset("hexapod2"))
    for stiffness, n_free in ((None, 6), ([1e6, 1e6, 1e6, 0.0, 0.0, 0.0], 3)):
        system = couple(iso, _rigid_structure(stiffness))
        assert system.structure.rigid_body_modes == n_free
        poles = system.poles()
        assert np.abs(poles[:2 * n_free]).max() < 1e-5  # zero to round-off (rad/s)
        fn = system.natural_frequencies()
        # 12 DOF (payload and body) less the rigid-body motions, all lightly damped
        assert len(fn) == 12 - n_free and fn.min() > 1.0


# ----------------------------------------------------------------------------------
# 2. On a structure the insertion loss is named for its reference
# ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_2_insertion_loss_on_a_structure_is_named_against_the_rigid_hard_mount(wheel_only,
                                                                             on_panel):

    r = on_panel.results[0]
    # the reference is the source hard-mounted on rigid ground, whatever the structure
    assert r.band_rms_hard == r.rigid_base.band_rms_hard
    name = "insertion_loss_vs_rigid_hard_mount_db"
    table = on_panel.csv_tables()
    header = next(csv.reader(io.StringIO(table["budget_summary.csv"])))
    assert name in header and "insertion_loss_band_db" not in header
    fx = [row for row in rows(on_panel) if row["axis"] == "Fx"][0]
    assert float(fx[name]) == pytest.approx(
        float(magnitude_db(r.band_rms_hard["Fx"] / r.band_rms["Fx"], bounded=True)), abs=1e-9)
    spectra_header = next(csv.reader(io.StringIO(table["budget_spectra.csv"])))
    assert f"Fx_{name}" in spectra_header and "Fx_insertion_loss_db" not in spectra_header
    text = on_panel.summary()
    assert "IL vs rigid hard" in text and "hard-mounted on rigid ground" in text
    assert "hard-mounted on rigid ground" in on_panel.to_dict()["units"]["insertion_loss"]
    # on rigid ground the name stays
    assert "insertion_loss_band_db" in rows(wheel_only)[0]
    assert "IL (dB)" in wheel_only.summary()
