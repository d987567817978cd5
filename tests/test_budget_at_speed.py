"""The budget with the plant at wheel speed (issue 23 item 4).

Checked against independent evaluations: the batched solve against the model at each
speed (its modal form), the resonance speeds against the Campbell crossings, the refined
worst level against a scalar maximisation at one speed at a time and against a dense
sweep, and bad input as one line naming the field.
"""

import dataclasses
import math
import tomllib

import numpy as np
import pytest
import scipy.optimize

from hexlin.budget import budget, example_path
from hexlin.budget.at_speed import (resonance_speeds, response_at_speed, waterfall_at_speed,
                                    worst_lines)
from hexlin.budget.sources import sources_from_dict
from hexlin.campbell import campbell
from hexlin.cli.budget import main
from hexlin.description.geometry import preset
from hexlin.description.rotors import Rotor
from hexlin.description.toml import model_toml
from hexlin.engines import linearize


def wheel_model():
    return dataclasses.replace(preset("hexapod2"), rotors=(
        Rotor(name="RW1", polar_inertia=0.05, axis=[0.0, 0.0, 1.0]),))


def wheel_source(rotor="RW1", points=61, top=3000.0):
    data = tomllib.loads(example_path("wheel_sources.toml").read_text())
    entry = data["sources"][0]
    entry["radial_force"] = entry["radial_force"][:3]
    entry["radial_torque"] = entry.get("radial_torque", [])[:2] or [[1.0, 1e-8]]
    entry.update(speed_rpm=[0.0, top], speed_points=points)
    if rotor is not None:
        entry["rotor"] = rotor
    return sources_from_dict(data)[0]


@pytest.mark.parametrize("bearing", [False, True])
def test_batched_plant_at_speed_is_the_model_at_each_speed(bearing):
    """The low-rank (Woodbury) update of one modal form against the model at each speed
    (its own eigendecomposition), for a rigid rotor and a rotor on its bearings."""
    man = wheel_model()
    if bearing:
        man = dataclasses.replace(man, rotors=(dataclasses.replace(
            man.rotors[0], mass=3.0, transverse_inertia=0.03, position=[0.0, 0.0, 0.05],
            bearing={"radial": 5e6, "axial": 8e6, "rocking": 4e4}),))
    model = linearize(man)
    source = wheel_source()
    speeds = np.array([200.0, 1500.0, 2900.0])
    f = source.line_frequencies_hz(speeds)
    unit = np.array([line.wrench for line in source.lines])
    y = response_at_speed(model, "RW1", speeds, f, unit)
    for s, row_f, row_y in zip(speeds, f, y):
        H = model.at_speed(s).transfer_matrix(row_f, method="modal").H
        expected = np.einsum("lij,lj->li", H, unit)
        assert np.abs(row_y - expected).max() <= 1e-9 * np.abs(expected).max()


def test_resonance_speeds_are_the_campbell_crossings():
    model = linearize(wheel_model())
    source = wheel_source()
    speeds = resonance_speeds(model, source)
    harmonics = sorted({line.ratio for line in source.lines})
    diagram = campbell(model, np.unique(source.speeds_rpm), harmonics)
    for c in diagram.crossings:
        assert np.abs(speeds - c["speed_rpm"]).min() <= 1e-9 * c["speed_rpm"]
    # the gyroscopic plant moves them: not the crossings of the plant at rest
    at_rest = 60 * linearize(preset("hexapod2")).natural_frequencies()[None] / np.array(
        harmonics)[:, None]
    moved = [c["speed_rpm"] for c in diagram.crossings]
    assert min(np.abs(np.array(moved) - x).min() for x in at_rest.ravel()
               if x < 3000.0) < 1.0  # the non-whirling modes stay
    assert max(np.abs(at_rest.ravel() - x).min() for x in moved) > 1.0


def test_worst_level_is_located_between_the_samples():
    """On 61 speeds the refined worst level of each line equals the one of a scalar
    maximisation at one speed at a time (about the refined speed); the worst sample is
    lower (against a dense sweep: test_line_mask_margin_is_the_refined_worst_level)."""
    model = linearize(wheel_model())
    source = wheel_source()
    coarse = np.unique(source.speeds_rpm)
    _, amp, _ = waterfall_at_speed(model, source, coarse)
    worst = worst_lines(model, source, coarse, amp)
    assert worst and all(w["amplitude"] >= w["sampled_amplitude"] for w in worst)
    unit = np.array([line.wrench for line in source.lines])
    ratios = [line.ratio for line in source.lines]
    checked = 0
    for w in worst:
        j = [k for k, line in enumerate(source.lines)
             if line.harmonic == w["harmonic"] and line.component == w["component"]][0]
        k = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"].index(w["output"])

        def minus(x, j=j, k=k):
            y = response_at_speed(model, "RW1", [x], np.array([[ratios[j] * x / 60.0]]),
                                  unit[j:j + 1], [(x * math.pi / 30) ** 2])
            return -abs(y[0, 0, k])
        # a window about the refined speed (a line may have several resonances within
        # one step of the sweep: the search must stay on the refined one)
        step = (coarse[1] - coarse[0]) / 50
        best = scipy.optimize.minimize_scalar(
            minus, bounds=(max(w["speed_rpm"] - step, coarse[0]),
                           min(w["speed_rpm"] + step, coarse[-1])),
            method="bounded", options={"xatol": 1e-10})
        assert -best.fun <= w["amplitude"] * (1 + 1e-8)
        if coarse[0] + 1.0 < best.x < coarse[-1] - 1.0:  # an interior peak
            assert abs(-best.fun / w["amplitude"] - 1) < 1e-8
        checked += 1
    assert checked >= 6
    low = [w for w in worst if w["amplitude"] > 1.0001 * w["sampled_amplitude"]]
    assert low  # the sampling misses some peaks by more than 0.01 %


def test_budget_with_the_rotor_reports_the_refined_lines_and_differs_from_rest():
    model = wheel_model()
    with_rotor = budget(model, [wheel_source()]).results[0]
    without = budget(model, [wheel_source(rotor=None)]).results[0]
    waterfall = with_rotor.waterfalls[0]
    assert waterfall.line_worst and without.waterfalls[0].line_worst is None
    assert "line_worst" in waterfall.to_dict()
    assert with_rotor.band_rms["Fx"] != without.band_rms["Fx"]


def test_a_source_naming_an_unknown_rotor_is_one_line(tmp_path, capsys):
    model = tmp_path / "wheel.toml"
    model.write_text(model_toml(wheel_model()))
    sources = tmp_path / "sources.toml"
    sources.write_text('[[sources]]\nkind = "wheel"\nname = "W"\naxis = [0, 0, 1]\n'
                       'speeds_rpm = [100.0, 200.0]\nradial_force = [[1.0, 1e-7]]\n'
                       'rotor = "RW9"\n')
    out = tmp_path / "out"
    assert main([str(model), "--sources", str(sources), "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert "sources.W.rotor: no rotor named 'RW9'" in err and "\n" not in err
    assert not out.exists()
    sources.write_text(sources.read_text().replace('rotor = "RW9"', "rotor = 3"))
    assert main([str(model), "--sources", str(sources), "--out", str(out)]) == 2
    assert "sources[0].rotor: must be the name" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("rotor", ["RW1"])
def test_cli_budget_at_speed_writes_line_worst(tmp_path, rotor):
    import json

    model = tmp_path / "wheel.toml"
    model.write_text(model_toml(wheel_model()))
    sources = tmp_path / "sources.toml"
    sources.write_text('[[sources]]\nkind = "wheel"\nname = "W"\naxis = [0, 0, 1]\n'
                       'speed_rpm = [0.0, 3000.0]\nspeed_points = 40\n'
                       f'radial_force = [[1.0, 1e-7]]\nrotor = "{rotor}"\n')
    out = tmp_path / "out"
    assert main([str(model), "--sources", str(sources), "--out", str(out), "--no-plot"]) == 0
    data = json.loads((out / "budget.json").read_text())
    text = json.dumps(data)
    assert "line_worst" in text


def bearing_model(scale=1.0):
    bearing = {"radial": 5e6 * scale, "axial": 8e6 * scale, "rocking": 4e4 * scale}
    return dataclasses.replace(preset("hexapod2"), rotors=(Rotor(
        name="RW1", polar_inertia=0.05, mass=3.0, transverse_inertia=0.03,
        position=[0.1, 0.0, 0.05], bearing=bearing),))


def test_lines_on_the_rotor_body_tend_to_lines_on_the_housing_with_stiff_bearings():
    """A static imbalance acting on the rotor on its bearings: with bearings 1e4 times
    stiffer the rotor follows the housing and the base sees what a force on the housing at
    the rotor's CM gives (to ~1e-4); with the real bearings above their modes it does not."""
    from hexlin.budget.at_speed import input_map

    on_rotor = dataclasses.replace(wheel_source(), acts_on="rotor",
                                   position=np.array([0.1, 0.0, 0.05]))
    on_housing = wheel_source()
    speeds = np.array([300.0, 2000.0])
    for scale, close in ((1e4, True), (1.0, False)):
        model = linearize(bearing_model(scale))
        a = waterfall_at_speed(model, on_rotor, speeds)[1]
        b = waterfall_at_speed(model, on_housing, speeds)[1]
        error = np.abs(a - b).max() / np.abs(b).max()
        assert (error < 1e-3) if close else (error > 1e-3), (scale, error)
    # a force at the rotor's CM (as a CM wrench, [F, p x F]) loads the rotor's translations
    # only: nothing on the housing
    from hexlin.kinematics import transport

    g = input_map(model, on_rotor) @ transport([0.1, 0.0, 0.05]).T @ np.r_[1.0, 2.0, 3.0, 0, 0, 0]
    assert np.abs(g[:6]).max() <= 1e-15 and np.abs(g[6:9] - [1.0, 2.0, 3.0]).max() <= 1e-15


def test_acts_on_rotor_needs_a_rotor_on_bearings(tmp_path):
    from hexlin.errors import ModelError

    source = dataclasses.replace(wheel_source(), acts_on="rotor")
    with pytest.raises(ModelError, match=r"^sources.RW1.acts_on: 'rotor' needs a rotor on"):
        budget(wheel_model(), [source])
    with pytest.raises(ModelError, match=r"^sources\[0\].acts_on: must be payload or rotor"):
        sources_from_dict({"sources": [{"kind": "wheel", "axis": [0, 0, 1],
                                        "speeds_rpm": [1.0], "radial_force": [[1.0, 1e-7]],
                                        "rotor": "RW1", "acts_on": "hub"}]})


@pytest.mark.parametrize("axis", ["Fx", "My"])
def test_line_mask_margin_is_the_refined_worst_level(axis):
    """A line mask's margin for a wheel at speed is taken at each line's refined worst
    level: on 61 speeds without the resonance speeds it equals the margin of a dense
    sweep (0.1 rpm and every crossing) within 0.01 dB, where the worst sample is several
    dB short; a sloped mask (its margin is not the level's maximum) included."""
    from hexlin.budget import spectra

    band = (0.5, 200.0)
    mask = [[0.5, 1e-4], [200.0, 1e-2]]
    source = wheel_source()
    result = budget(wheel_model(), [source], band_hz=band, resonance_speeds=False,
                    requirement={"masks": {axis: {"kind": "amplitude", "points": mask}}}
                    ).results[0]
    margin = result.margins[axis]["mask"]["worst"]["margin_db"]

    model = linearize(wheel_model())
    dense = np.unique(np.concatenate([np.linspace(0.0, 3000.0, 30001),
                                      resonance_speeds(model, source)]))
    f, amp, _ = waterfall_at_speed(model, source, dense)
    k = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"].index(axis)
    a = amp[..., k]
    inside = (f >= band[0]) & (f <= band[1]) & (a > 0)
    limit = np.exp(np.interp(np.log(f[inside]), np.log([0.5, 200.0]), np.log([1e-4, 1e-2])))
    expected = spectra.margin_db(limit, a[inside]).min()
    assert abs(margin - expected) < 0.01
    sampled = [w for w in result.waterfalls[0].line_worst if w["output"] == axis]
    # the samples alone: the same margin computed from the sampled levels is well above
    coarse = result.waterfalls[0]
    a = coarse.amplitude[..., k]
    inside = (coarse.frequency_hz >= band[0]) & (coarse.frequency_hz <= band[1]) & (a > 0)
    f_in = coarse.frequency_hz[inside]
    limit = np.exp(np.interp(np.log(f_in), np.log([0.5, 200.0]), np.log([1e-4, 1e-2])))
    assert sampled and spectra.margin_db(limit, a[inside]).min() > expected + 0.1


def test_budgets_without_rotors_keep_their_line_margins():
    """Without a rotor the line mask's margin is the sampled one, as before."""
    from hexlin.budget import spectra

    band = (0.5, 200.0)
    source = wheel_source(rotor=None)
    result = budget(wheel_model(), [source], band_hz=band,
                    requirement={"masks": {"Fx": {"kind": "amplitude",
                                                  "points": [[0.5, 1e-3], [200.0, 1e-3]]}}}
                    ).results[0]
    w = result.waterfalls[0]
    a = w.amplitude[..., 0]
    inside = (w.frequency_hz >= band[0]) & (w.frequency_hz <= band[1]) & (a > 0)
    assert w.line_worst is None
    # the mask's log-log interpolation of a constant rounds: 1e-12 relative
    assert result.margins["Fx"]["mask"]["worst"]["margin_db"] == pytest.approx(float(
        spectra.margin_db(1e-3, a[inside]).min()), rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["rigid", "modal"])
def test_budget_at_speed_on_a_structure_is_the_coupled_plant_at_each_speed(kind):
    """A wheel naming its rotor on a structure (--base): the waterfall's coupled base
    wrench and structure accelerations at each speed are those of the model at that speed
    coupled to the structure (couple(model.at_speed(rpm), structure)), for a rigid body
    and a modal panel with its residual flexibility."""
    from hexlin.structure import couple, rigid
    from hexlin.structure.examples import panel_modal

    structure = (rigid(mass=30.0, inertia=[1.5, 1.2, 2.0], cm=[0.0, 0.0, -0.2])
                 if kind == "rigid" else panel_modal(n_modes=12, residual=True))
    man = wheel_model()
    source = wheel_source(points=7)
    result = budget(man, [source], base=structure, resonance_speeds=False).results[0]
    waterfall = result.waterfalls[0]
    assert waterfall.line_worst
    model = linearize(man)
    unit = np.array([line.wrench for line in source.lines])
    checked = 0
    for i, rpm in enumerate(waterfall.speeds_rpm):
        f = waterfall.frequency_hz[i]
        if not np.all(f > 0):
            continue
        system = couple(model.at_speed(rpm), structure)
        H = system.transfer_matrix(f, outputs=["base_wrench", "structure_acceleration"],
                                   method="solve").H
        expected = np.abs(np.einsum("lij,lj->li", H, unit)) * (rpm * math.pi / 30) ** 2
        got = waterfall.amplitude[i]
        for group in (slice(0, 6), slice(6, None)):  # base wrench, structure outputs
            # per output against its own size, above the group's round-off (dropped)
            size = np.abs(expected[:, group]).max(axis=0)
            floor = 1e-12 * size.max()
            error = np.abs(got[:, group] - expected[:, group]).max(axis=0)
            assert np.all(error <= 1e-9 * size + floor), (rpm, error / size)
        checked += 1
    assert checked >= 5
    # the speed matters: at rest the coupled plant differs by more than round-off
    rest = couple(model, structure).transfer_matrix(
        waterfall.frequency_hz[-1], outputs="base_wrench", method="solve").H
    moving = couple(model.at_speed(waterfall.speeds_rpm[-1]), structure).transfer_matrix(
        waterfall.frequency_hz[-1], outputs="base_wrench", method="solve").H
    assert np.abs(rest - moving).max() > 1e-3 * np.abs(moving).max()


@pytest.mark.slow
def test_budget_at_speed_on_a_structure_refuses_lines_on_the_rotor():
    from hexlin.errors import ModelError
    from hexlin.structure import rigid

    source = dataclasses.replace(wheel_source(points=5), acts_on="rotor")
    with pytest.raises(ModelError, match=r"^sources.RW1.acts_on: 'rotor' is computed on "
                                         "rigid ground only"):
        budget(bearing_model(), [source],
               base=rigid(mass=30.0, inertia=[1.5, 1.2, 2.0], cm=[0.0, 0.0, -0.2]))
