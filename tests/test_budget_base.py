"""The microvibration budget on a flexible base (issue 15, item 3): ``budget(..., base=)``
and ``python -m hexlin.budget ... --base STRUCTURE``.

Each test checks the coupled budget against something computed another way: the rigid-base
budget in the limit of a very heavy, stiffly mounted base; ``H S H^H`` and ``|H w|`` formed
in the test from :meth:`hexlin.structure.CoupledSystem.transfer_matrix`; the resonance of a
panel mode at the instrument; the RMS as the integral of the ASD.
"""

import json

import numpy as np
import pytest

from hexlin.budget import (analyse, budget, example_path, load_sources, read_budget_json,
                           sources_from_dict)
from hexlin.budget.sources import BroadbandSource
from hexlin.cli.budget import main
from hexlin.conventions import OUTPUTS
from hexlin.description.geometry import preset
from hexlin.engines import linearize
from hexlin.structure import couple, rigid
from hexlin.structure.examples import panel_modal, write_panel

INSTRUMENT = tuple(f"structure_instrument_{c}_acceleration" for c in "xyz")


@pytest.fixture(scope="module")
def panel30():
    return panel_modal(30)


@pytest.fixture(scope="module")
def pin_pin():
    return linearize(preset("hexapod2").with_bc("pin-pin"))


def asd_source(levels, band, position=(0.0, 0.0, 0.0)):
    """A flat, uncorrelated ASD source (levels per payload input, N/sqrt(Hz))."""
    S = np.zeros((2, 6, 6), dtype=complex)
    for k, level in levels.items():
        S[:, k, k] = level ** 2
    return BroadbandSource(name="noise", kind="asd", parts=((np.array(band, float), S),),
                           position=np.array(position))


def tonal(frequencies_hz, force, name="tone"):
    """Lines of equal force amplitude (body frame, N) at the given frequencies."""
    f0 = float(frequencies_hz[0])
    return sources_from_dict({"sources": [{
        "kind": "tonal", "name": name, "fundamental_hz": f0, "position": [0.05, -0.02, 0.03],
        "harmonics": [{"order": float(f / f0), "force": list(force)}
                      for f in frequencies_hz]}]})[0]


def relative(a, b):
    """Largest difference per output, relative to that output's largest value."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.maximum(np.abs(b).reshape(-1, b.shape[-1]).max(axis=0), 1e-300)
    return float((np.abs(a - b).reshape(-1, b.shape[-1]).max(axis=0) / scale).max())


def test_heavy_stiffly_mounted_rigid_base_reproduces_the_rigid_base_budget():
    """A 1e9 kg base on a 1e18 N/m mount (its modes near 5 kHz): the coupled base wrench
    is the rigid-base one to round-off, for broadband, tonal and wheel sources."""
    heavy = rigid(mass=1e9, inertia=[1e9, 1e9, 1e9], cm=[0.0, 0.0, -0.5],
                  stiffness=[1e18] * 6, damping=[6e11] * 6, name="heavy base")
    sources = example_path("all_sources.toml")
    on = budget("hexapod2", sources, points=300, base=heavy).results[0]
    # today's budget on the same grid: the log grid and points about the coupled modes
    ground = analyse(linearize(preset("hexapod2")), load_sources(sources), on.frequency_hz,
                     on.band_hz)
    assert on.outputs == OUTPUTS + tuple(f"structure_a{c}" for c in
                                         ("x", "y", "z", "rx", "ry", "rz"))
    assert on.rigid_base.band_rms == ground.band_rms  # the comparison is today's budget
    assert relative(on.asd[:, :6], ground.asd) < 1e-6
    assert relative(on.envelope[:, :6], ground.envelope) < 1e-6
    for axis in OUTPUTS:
        assert on.band_rms[axis] == pytest.approx(ground.band_rms[axis], rel=1e-6)
        assert on.change_db[axis] == pytest.approx(0.0, abs=1e-5)
    (w_on,), (w_ground,) = on.waterfalls, ground.waterfalls
    assert np.allclose(w_on.speeds_rpm, w_ground.speeds_rpm, rtol=1e-9)
    assert relative(w_on.amplitude[..., :6], w_ground.amplitude) < 1e-6
    assert relative(on.tonals[0].amplitude[:, :6], ground.tonals[0].amplitude) < 1e-6
    # the base's CM, loaded by the base force: a_z = s^2 F_z / (m s^2 + c s + k), tiny
    # against the force (not round-off: each output group keeps its own scale)
    t = on.tonals[0]
    s = 2j * np.pi * t.frequency_hz
    az = np.abs(s ** 2 / (1e9 * s ** 2 + 6e11 * s + 1e18)) * t.amplitude[:, 2]
    k = on.outputs.index("structure_az")
    assert np.all(t.amplitude[:, k] > 0)
    assert t.amplitude[:, k] == pytest.approx(az, rel=1e-6)


@pytest.mark.slow
def test_coupled_base_wrench_and_instrument_are_H_of_the_coupling(pin_pin, panel30):
    """Broadband: the budget's ASD is diag(H S H^H) with H from couple(...).transfer_matrix
    formed here; lines: |H(f) w| with H solved on the coupled dynamic stiffness (the
    budget evaluates lines from the coupled state space's modes)."""
    band = (2.0, 800.0)
    src = asd_source({0: 0.01, 2: 0.02, 4: 0.002}, band, position=(0.1, 0.0, 0.05))
    line_f = [3.1, 41.0, 97.0, 310.0, 1200.0]  # the last one outside the band
    tone = tonal(line_f, [0.02, -0.01, 0.05])
    b = budget(pin_pin, [src, tone], band_hz=band, points=400, bc="model", base=panel30)
    r = b.results[0]
    system = couple(pin_pin, panel30)
    outputs = ["base_wrench", "structure_acceleration"]
    H = system.transfer_matrix(r.frequency_hz, outputs=outputs).H
    S = src.csd(r.frequency_hz)
    psd = np.real(np.einsum("fab,fbc,fac->fa", H, S, H.conj()))
    assert r.outputs == OUTPUTS + INSTRUMENT
    assert relative(r.asd, np.sqrt(psd)) < 1e-10
    Hl = system.transfer_matrix(line_f, outputs=outputs, method="solve").H
    expected = np.abs(np.einsum("fab,fb->fa", Hl, tone.line_wrenches()))
    assert relative(r.tonals[0].amplitude, expected) < 1e-7
    # a wheel: its lines through the coupled state space's modes, against the solve
    wheel = sources_from_dict({"sources": [{
        "kind": "wheel", "name": "w", "position": [0.1, 0.0, 0.05], "axis": [0.3, -0.2, 1.0],
        "speeds_rpm": list(np.linspace(0.0, 6000.0, 13)), "radial_force": [[1.0, 2e-7]],
        "axial_force": [[2.0, 1e-8]], "radial_torque": [[4.3, 5e-9]]}]})[0]
    w = budget(pin_pin, [wheel], band_hz=band, points=50, bc="model",
               base=panel30).results[0].waterfalls[0]
    unit = np.array([line.wrench for line in wheel.lines])
    positive = w.frequency_hz > 0
    Hw = np.zeros(w.frequency_hz.shape + (9, 6), dtype=complex)
    Hw[positive] = system.transfer_matrix(w.frequency_hz[positive], outputs=outputs,
                                          method="solve").H
    omega2 = (w.speeds_rpm * np.pi / 30) ** 2
    expected = np.abs(np.einsum("slab,lb->sla", Hw, unit)) * omega2[:, None, None]
    assert relative(w.amplitude, expected) < 1e-6
    # the rigid-base comparison is the model on rigid ground, on the structure's grid (the
    # log grid and points about the coupled modes, issue 22)
    assert np.all(np.isin(budget(pin_pin, [src], band_hz=band, points=400).results[0]
                          .frequency_hz, r.frequency_hz))
    ground = analyse(pin_pin, [src, tone], r.frequency_hz, band, bc="")
    assert r.rigid_base.band_rms == ground.band_rms
    assert np.array_equal(r.rigid_base.asd, ground.asd)
    assert r.natural_frequencies_hz == pytest.approx(np.sort(system.natural_frequencies()))


def test_residual_flexibility_budget_evaluates_lines_through_the_coupled_H(pin_pin):
    """A truncated modal panel with residual flexibility is a descriptor system (no
    regular state space): the wheel's lines come from the coupled H itself, and the
    coupled natural frequencies from the descriptor pencil."""
    base = panel_modal(12, residual=True)
    wheel = sources_from_dict({"sources": [{
        "kind": "wheel", "name": "w", "position": [0.1, 0.0, 0.05], "axis": [0.0, 0.0, 1.0],
        "speeds_rpm": list(np.linspace(0.0, 6000.0, 7)), "radial_force": [[1.0, 2e-7]]}]})[0]
    r = budget(pin_pin, [wheel], band_hz=(2.0, 800.0), points=40, bc="model",
               base=base).results[0]
    system = couple(pin_pin, base)
    assert r.natural_frequencies_hz == pytest.approx(np.sort(system.natural_frequencies()))
    w = r.waterfalls[0]
    positive = w.frequency_hz > 0
    Hw = np.zeros(w.frequency_hz.shape + (9, 6), dtype=complex)
    Hw[positive] = system.transfer_matrix(w.frequency_hz[positive], method="solve",
                                          outputs=["base_wrench", "structure_acceleration"]).H
    unit = np.array([line.wrench for line in wheel.lines])
    omega2 = (w.speeds_rpm * np.pi / 30) ** 2
    expected = np.abs(np.einsum("slab,lb->sla", Hw, unit)) * omega2[:, None, None]
    assert relative(w.amplitude, expected) < 1e-10


def test_wheel_lines_on_the_234_dof_panel_from_the_balanced_modes(pin_pin):
    """The example panel as matrices (stiff joint brackets: poles four decades above the
    isolator's): the balanced coupled state space passes the modal form's conditioning
    check, and its wheel lines agree with the coupled dynamic stiffness solved per line."""
    from hexlin.budget import on_structure, spectra
    from hexlin.structure.examples import panel

    plant = on_structure(pin_pin, panel())
    assert spectra.modal_form(plant) is not None
    wheel = sources_from_dict({"sources": [{
        "kind": "wheel", "name": "w", "position": [0.1, 0.0, 0.05], "axis": [0.0, 0.0, 1.0],
        "speeds_rpm": [600.0, 2500.0, 4100.0, 6000.0], "radial_force": [[1.0, 2e-7]],
        "radial_torque": [[5.2, 5e-9]]}]})[0]
    f, amp, _ = spectra.waterfall(plant, wheel)
    H = plant.transfer_matrix(f.ravel(), method="solve").H
    unit = np.array([line.wrench for line in wheel.lines])
    omega2 = (wheel.speeds_rpm * np.pi / 30) ** 2
    expected = np.abs(np.einsum("slab,lb->sla", H.reshape(*f.shape, 9, 6), unit))
    assert relative(amp, expected * omega2[:, None, None]) < 1e-6


def test_instrument_resonance_and_rms_is_the_integral_of_the_asd(pin_pin, panel30):
    """A tonal at the coupled panel mode that drives the instrument (first bending, pin-pin)
    is amplified against the same force 40 % off it either side (more than the f^2 of an
    acceleration explains), the peak is named by that mode; the instrument's band RMS is
    sqrt of the trapezoidal integral of its ASD."""
    system = couple(pin_pin, panel30)
    fn = system.natural_frequencies()
    f_mode = fn[np.argmin(np.abs(np.log(fn / 38.0)))]
    assert 30.0 < f_mode < 45.0
    tone = tonal([f_mode / 1.4, f_mode, f_mode * 1.4], [0.0, 0.0, 0.05])
    band = (1.0, 1000.0)
    src = asd_source({2: 0.01}, band)
    r = budget(pin_pin, [tone, src], band_hz=band, points=2000, bc="model",
               base=panel30).results[0]
    z = r.outputs.index("structure_instrument_z_acceleration")
    below, at, above = r.tonals[0].amplitude[:, z]
    assert at > 5 * max(below, above)
    assert at > 2 * 1.4 ** 2 * below
    f = r.frequency_hz
    for k, name in enumerate(r.outputs):
        integral = np.sqrt(np.trapezoid(r.asd[:, k] ** 2, f))
        assert r.band_rms_broadband[name] == pytest.approx(integral, rel=1e-9)
        assert r.cumulative_rms[-1, k] == pytest.approx(integral, rel=1e-9)
    lines = np.sqrt(np.sum(r.tonals[0].amplitude[:, z] ** 2 / 2))
    assert r.band_rms[INSTRUMENT[2]] == pytest.approx(
        np.hypot(r.band_rms_broadband[INSTRUMENT[2]], lines), rel=1e-12)


def test_wheel_on_the_panel_names_the_coupled_mode_and_meets_an_instrument_mask(panel30):
    req = {"masks": {INSTRUMENT[2]: {"kind": "amplitude",
                                     "points": [[1.0, 1e-6], [1000.0, 1e-6]]}},
           "band_rms": {INSTRUMENT[2]: 10.0, "Fx": 10.0}}
    b = budget("hexapod2", example_path("wheel_sources.toml"), requirement=req,
               points=300, base=panel30)
    r = b.results[0]
    peak = r.waterfalls[0].peaks[INSTRUMENT[2]]
    assert peak["nearest_mode"]["motion"].startswith("coupled mode")
    worst = r.margins[INSTRUMENT[2]]["mask"]["worst"]
    assert worst["level"] == pytest.approx(peak["amplitude"], rel=1e-12)
    assert worst["margin_db"] == pytest.approx(20 * np.log10(1e-6 / peak["amplitude"]))
    assert r.verdict == "fail" and r.margins[INSTRUMENT[2]]["band_rms"]["margin_db"] > 0
    # the rigid-base comparison carries the base outputs' part of the requirement
    assert set(r.rigid_base.margins) == {"Fx"} and r.rigid_base.verdict == "pass"
    doc = json.loads(json.dumps(b.to_dict(), allow_nan=False))
    assert doc["outputs"] == list(OUTPUTS + INSTRUMENT)
    res = doc["results"][0]
    assert res["base"]["kind"] == "modal" and set(res["rigid_base"]["band_rms"]) == set(OUTPUTS)
    assert set(res["band_rms"]) == set(OUTPUTS + INSTRUMENT)
    assert len(res["waterfalls"][0]["amplitude"][INSTRUMENT[0]]) == len(r.waterfalls[0].speeds_rpm)


def test_requirement_on_an_output_the_structure_does_not_have(panel30):
    from hexlin.errors import ModelError

    req = {"masks": {"structure_camera_acceleration": {"kind": "asd",
                                                       "points": [[1.0, 1.0], [1e3, 1.0]]}}}
    with pytest.raises(ModelError, match="requirement.masks.structure_camera_acceleration: "
                       "unknown output; valid: Fx, .*structure_instrument_z_acceleration"):
        budget("hexapod2", [asd_source({0: 0.01}, (1, 1000))], requirement=req, points=50,
               base=panel30)
    # on rigid ground a structure output is not an error: it is reported as not applicable
    alone = budget("hexapod2", [asd_source({0: 0.01}, (1, 1000))], points=50,
                   requirement={"band_rms": {INSTRUMENT[2]: 1.0}})
    assert alone.not_applicable == (INSTRUMENT[2],) and alone.verdict is None
    with pytest.raises(ModelError, match="requirement.masks.Fq: unknown output; valid: Fx"):
        budget("hexapod2", [asd_source({0: 0.01}, (1, 1000))], points=50,
               requirement={"masks": {"Fq": {"kind": "asd", "points": [[1, 1], [1e3, 1]]}}})


@pytest.mark.slow
def test_one_requirement_file_serves_rigid_ground_and_the_structure(panel30, tmp_path,
                                                                     capsys):
    """Issue 26 item 13: masks on a structure's outputs do not stop a rigid-ground run;
    they are reported as not applicable there and judged on the structure, while the base
    outputs' masks judge both runs alike."""
    req = {"masks": {"Fx": {"kind": "asd", "points": [[1.0, 1e-4], [1e3, 1e-4]]},
                     INSTRUMENT[2]: {"kind": "asd", "points": [[1.0, 1e-2], [1e3, 1e-2]]}},
           "band_rms": {INSTRUMENT[0]: 1.0}}
    sources = [asd_source({0: 0.01, 2: 0.01}, (1, 1000))]
    on_ground = budget("hexapod2", sources, requirement=req, points=80)
    on_panel = budget("hexapod2", sources, requirement=req, points=80, base=panel30)
    ground, panel = on_ground.results[0], on_panel.results[0]
    assert on_ground.not_applicable == (INSTRUMENT[2], INSTRUMENT[0])
    assert on_panel.not_applicable == ()
    assert set(ground.margins) == {"Fx"} and set(panel.margins) == {"Fx", *INSTRUMENT[::2]}
    # the rigid-base comparison is the rigid-ground budget on the structure's grid
    same_grid = analyse(linearize(preset("hexapod2")), sources, panel.frequency_hz,
                        panel.band_hz, requirement=on_ground.requirement.restricted(OUTPUTS))
    assert same_grid.margins["Fx"]["worst_margin_db"] == pytest.approx(
        panel.rigid_base.margins["Fx"]["worst_margin_db"], rel=1e-9)
    assert on_ground.verdict == {ground.label: ground.verdict} and ground.verdict is not None
    assert "not applicable" in on_ground.summary() and "not applicable" not in \
        on_panel.summary()
    assert on_ground.to_dict()["requirement_not_applicable"] == [INSTRUMENT[2], INSTRUMENT[0]]
    # the command line: exit 0, the same note
    path = tmp_path / "req.toml"
    path.write_text('[masks.Fx]\nkind = "asd"\npoints = [[1.0, 1e-4], [1000.0, 1e-4]]\n'
                    f'[masks.{INSTRUMENT[2]}]\nkind = "asd"\n'
                    'points = [[1.0, 1e-2], [1000.0, 1e-2]]\n')
    assert main(["hexapod2", "--sources", str(example_path("wheel_sources.toml")),
                 "--requirement", str(path), "--points", "40", "--out",
                 str(tmp_path / "out")]) == 0
    assert "not applicable" in capsys.readouterr().out
    doc = json.loads((tmp_path / "out" / "budget.json").read_text())
    assert doc["requirement_not_applicable"] == [INSTRUMENT[2]]


# ----------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------

SOURCES = ('[[sources]]\nkind = "tonal"\nname = "cooler"\nfundamental_hz = 50.0\n'
           '[[sources.harmonics]]\norder = 1\nforce = [0.0, 0.0, 0.05]\n'
           '[[sources]]\nkind = "asd"\nname = "bb"\nfile = "asd.csv"\n')


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("budget_base")
    panel = write_panel(folder, n_modes=20)
    (folder / "asd.csv").write_text("frequency_hz,Fx,Fz\n1.0,0.01,0.02\n1000.0,0.001,0.02\n")
    (folder / "sources.toml").write_text(SOURCES)
    (folder / "req.toml").write_text(
        f'[masks.{INSTRUMENT[2]}]\nkind = "asd"\npoints = [[1.0, 1e-2], [1000.0, 1e-2]]\n'
        '[band_rms]\nFz = 1.0\n')
    return {"folder": folder, **panel}


@pytest.mark.slow
def test_cli_on_the_panel_writes_the_coupled_budget(files, tmp_path, capsys):
    out = tmp_path / "out"
    folder = files["folder"]
    status = main(["hexapod2", "--sources", str(folder / "sources.toml"), "--base",
                   str(files["matrices"]), "--requirement", str(folder / "req.toml"),
                   "--points", "60", "--out", str(out)])
    assert status == 0
    printed = capsys.readouterr().out
    assert "on example panel" in printed and "rigid base" in printed
    names = {p.name for p in out.iterdir()}
    assert {"budget.json", "budget_spectra.csv", "budget_lines.csv", "budget_summary.csv",
            "budget_margins.csv", "budget_spectra.png", "budget_cumulative.png",
            "budget_lines.png"} <= names
    doc = read_budget_json(out / "budget.json")  # compact: the arrays in budget.npz
    r = doc["results"][0]
    assert doc["base"]["kind"] == "matrices" and r["base"]["joints"]
    assert set(r["margins"]) == {INSTRUMENT[2], "Fz"}
    assert set(r["rigid_base"]["margins"]) == {"Fz"}
    # on a structure the grid is the 60-point log grid plus points about each coupled mode
    f = np.array(doc["frequency_hz"])
    log_grid = np.geomspace(1.0, 1000.0, 60)
    assert len(r["asd"][INSTRUMENT[2]]) == len(f) > 60
    assert np.all(np.min(np.abs(f[:, None] / log_grid[None, :] - 1), axis=0) < 1e-12)
    assert r["band_rms"]["Fz"] > 0 and r["rigid_base"]["band_rms"]["Fz"] > 0
    header = (out / "budget_spectra.csv").read_text().splitlines()[0].split(",")
    assert f"{INSTRUMENT[2]}_asd" in header and "Fz_asd_rigid_base" in header


@pytest.mark.parametrize("structure, field", [
    ('[structure]\nkind = "rigid"\nmass = -1.0\ninertia = [1, 1, 1]\ncm = [0, 0, 0]\n',
     "structure.mass"),
    ('[structure]\nkind = "shell"\n', "structure.kind"),
])
def test_cli_bad_structure_is_one_line_exit_2_nothing_written(files, tmp_path, capsys,
                                                              structure, field):
    path = tmp_path / "bad.toml"
    path.write_text(structure)
    out = tmp_path / "out"
    status = main(["hexapod2", "--sources", str(files["folder"] / "sources.toml"), "--base",
                   str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"hexlin.budget: error: {field}")
    assert not out.exists()


def test_cli_requirement_naming_an_output_that_is_not_there(files, tmp_path, capsys):
    req = tmp_path / "req.toml"
    req.write_text('[band_rms]\nstructure_camera_acceleration = 1.0\n')
    out = tmp_path / "out"
    status = main(["hexapod2", "--sources", str(files["folder"] / "sources.toml"), "--base",
                   str(files["modal"]), "--requirement", str(req), "--out", str(out)])
    warning, err = capsys.readouterr().err.strip().splitlines()  # 20 modes for 1 kHz
    assert status == 2 and warning.startswith("hexlin.budget: warning: structure: ")
    assert err.startswith("hexlin.budget: error: requirement.band_rms.structure_camera_"
                          "acceleration: unknown output; valid: Fx, Fy, Fz, Mx, My, Mz, "
                          + ", ".join(INSTRUMENT))
    assert not out.exists()


def test_frf_structure_gives_the_modal_budget_and_must_cover_the_band(pin_pin):
    """The panel's modes as receptance FRFs on the budget's grid: the same broadband and
    tonal budget as the modal data (1e-8); a line outside the FRFs' range (outside the
    band) is not evaluated (0); a band the FRFs do not cover is one line."""
    from hexlin.budget import frequency_grid
    from hexlin.errors import ModelError
    from hexlin.structure import frf

    modal = panel_modal(12)
    band = (2.0, 500.0)
    f = frequency_grid(band, 300)
    s = (2j * np.pi * f)[:, None]
    shapes = np.vstack([modal.shapes["joints"], modal.shapes["outputs"]])
    modal_receptance = 1.0 / (s ** 2 * np.diag(modal.M) + s * np.diag(modal.C)
                              + np.diag(modal.K))
    H = np.einsum("im,fm,jm->fij", shapes, modal_receptance, shapes)
    nj = modal.shapes["joints"].shape[0]
    measured = frf(f, H, joints=[list(range(6 * i, 6 * i + 6)) for i in range(nj // 6)],
                   outputs={k: nj + i for i, k in enumerate(modal.output_dofs)}, name="FRFs")
    sources = [asd_source({0: 0.01, 2: 0.02}, band), tonal([f[40], f[200], 900.0],
                                                         [0.0, 0.01, 0.05])]
    a = budget(pin_pin, sources, band_hz=band, points=300, bc="model", base=modal).results[0]
    b = budget(pin_pin, sources, band_hz=band, points=300, bc="model",
               base=measured).results[0]
    assert b.outputs == a.outputs and len(b.natural_frequencies_hz) == 0
    # the modal budget's grid has points about the coupled modes too; the FRFs' has not
    assert np.array_equal(b.frequency_hz, f)
    assert relative(b.asd, a.asd[np.isin(a.frequency_hz, f)]) < 1e-8
    assert relative(b.tonals[0].amplitude[:2], a.tonals[0].amplitude[:2]) < 1e-8
    assert np.all(b.tonals[0].amplitude[2] == 0) and np.all(a.tonals[0].amplitude[2] > 0)
    with pytest.raises(ModelError, match="structure.frequency_hz: the FRFs cover 2-500 Hz"):
        budget(pin_pin, sources, band_hz=(1.0, 500.0), points=50, bc="model", base=measured)


def test_paired_line_evaluation_on_a_structure_equals_transfer_matrix(panel30, pin_pin):
    """The lines through the coupled modal form, its oscillatory poles taken two at a time
    (real arithmetic, no complex division), against ``H(f) w`` from the coupled transfer
    matrix; with ``where``, the points asked for and 0 elsewhere; the coupled modes from
    that modal form are those of :class:`hexlin.structure.CoupledSystem`."""
    from hexlin.budget import on_structure, spectra
    from hexlin.budget.core import plant_modes

    plant = on_structure(pin_pin, panel30)
    rng = np.random.default_rng(4)
    f = np.sort(rng.uniform(1.0, 900.0, (40, 3)), axis=0)
    f[5, 1] = plant_modes(plant).frequencies_hz[3]  # on a lightly damped coupled mode
    unit = rng.normal(size=(3, 6)) + 1j * rng.normal(size=(3, 6))
    scale = rng.uniform(0.5, 2.0, 40)
    H = plant.transfer_matrix(f.ravel()).H.reshape(40, 3, len(plant.outputs), 6)
    expected = scale[:, None, None] * np.einsum("slij,lj->sli", H, unit)
    first, _, single = spectra._conjugate_pairs(spectra.modal_form(plant)[0])
    assert len(first) > 0 and single.size == 0
    got = spectra.response_to_lines(plant, f, unit, scale)
    peak = np.abs(expected).max(axis=-1, keepdims=True)
    assert np.all(np.abs(got - expected) <= 1e-9 * peak)
    where = f > 300.0
    part = spectra.response_to_lines(plant, f, unit, scale, where=where)
    assert np.all(part[~where] == 0)
    assert np.all(np.abs(part - got)[where] <= 1e-12 * np.broadcast_to(peak, got.shape)[where])
    np.testing.assert_allclose(plant_modes(plant).frequencies_hz,
                               np.sort(plant.natural_frequencies()), rtol=1e-9)
