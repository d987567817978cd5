"""A computed response saved and read back (issue 26 item 15): ``FrequencyResponse.save``
and ``.load`` in ``.npz`` (every bit) and UFF 58 (the format's digits), on rigid ground
and for a coupled result on a structure."""

import numpy as np
import pytest

import hexlin
from hexlin.errors import ModelError
from hexlin.structure import couple
from hexlin.structure.examples import panel_modal

F = np.logspace(1, 3, 25)


@pytest.fixture(scope="module")
def coupled():
    model = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    return couple(model, panel_modal(20)).transfer_matrix(F, outputs=["base_wrench",
                                                                      "structure_acceleration"])


def test_npz_round_trip_is_exact_and_in_the_measured_layout(coupled, tmp_path):
    path = coupled.save(tmp_path / "coupled.npz")
    with np.load(path) as data:
        assert data["H"].shape == (len(coupled.outputs), len(coupled.inputs), len(F))
        assert data["H"][2, 0, 3] == coupled.H[3, 2, 0]
    again = hexlin.FrequencyResponse.load(path)
    assert again.inputs == coupled.inputs and again.outputs == coupled.outputs
    assert again.label == coupled.label and "on example panel" in again.label
    np.testing.assert_array_equal(again.H, coupled.H)
    np.testing.assert_array_equal(again.frequency_hz, coupled.frequency_hz)


def test_uff58_round_trip_keeps_the_formats_digits_and_the_units(coupled, tmp_path):
    pytest.importorskip("pyuff")
    import pyuff

    path = coupled.save(tmp_path / "coupled.uff")
    records = pyuff.UFF(str(path)).read_sets()
    n_out, n_in = len(coupled.outputs), len(coupled.inputs)
    assert len(records) == n_out * n_in and {r["type"] for r in records} == {58}
    first = records[n_in * (n_out - 1)]                       # the last output, first input
    assert first["id1"].strip() == f"{coupled.outputs[-1]} / {coupled.inputs[0]}"
    assert first["ordinate_axis_units_lab"].strip() == "m/s^2"
    assert first["orddenom_axis_units_lab"].strip() == "N"
    again = hexlin.FrequencyResponse.load(path)
    assert again.inputs == coupled.inputs and again.outputs == coupled.outputs
    scale = np.abs(coupled.H).max(axis=2, keepdims=True)      # per output row
    assert np.all(np.abs(again.H - coupled.H) <= 1e-11 * scale + 1e-11 * np.abs(coupled.H))
    np.testing.assert_allclose(again.frequency_hz, F, rtol=5e-6)   # E13.5: 6 digits


def test_bad_files_are_one_line(tmp_path):
    model = hexlin.linearize(hexlin.preset("hexapod2"))
    T = model.transfer_matrix(F)
    with pytest.raises(ModelError, match="must end in .npz, .uff or .unv"):
        T.save(tmp_path / "t.csv")
    np.savez(tmp_path / "short.npz", frequency_hz=F, H=np.zeros((6, 6, 3)),
             inputs=np.array(T.inputs), outputs=np.array(T.outputs))
    with pytest.raises(ModelError, match=r"H has shape \(6, 6, 3\), expected"):
        hexlin.FrequencyResponse.load(tmp_path / "short.npz")
    np.savez(tmp_path / "nokey.npz", frequency_hz=F)
    with pytest.raises(ModelError, match="missing array 'H'"):
        hexlin.FrequencyResponse.load(tmp_path / "nokey.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ModelError, match="not a readable .npz file"):
        hexlin.FrequencyResponse.load(tmp_path / "junk.npz")
    pytest.importorskip("pyuff")
    from hexlin.structure.frf import write_uff58
    write_uff58(tmp_path / "receptance.uff", F, np.ones((len(F), 1, 1)), [(1, 3)])
    with pytest.raises(ModelError, match="id1 must name the entry as '<output> / <input>'"):
        hexlin.FrequencyResponse.load(tmp_path / "receptance.uff")
    part = hexlin.FrequencyResponse(frequency_hz=F, H=T.H[:, :2, :2],
                                    inputs=T.inputs[:2], outputs=T.outputs[:2])
    path = part.save(tmp_path / "part.uff")
    import pyuff
    records = pyuff.UFF(str(path)).read_sets()[:3]
    (tmp_path / "missing.uff").unlink(missing_ok=True)
    pyuff.UFF(str(tmp_path / "missing.uff")).write_sets(records, mode="add")
    with pytest.raises(ModelError, match="no record for the entry base_Fy / payload_Fy"):
        hexlin.FrequencyResponse.load(tmp_path / "missing.uff")


def _descriptor_H(d, f):
    return np.array([d["C"] @ np.linalg.solve(2j * np.pi * fk * d["E"] - d["A"], d["B"])
                     + d["D"] for fk in f])


def _at_G(residual):
    """A 9-DOF structure reduced to 3 modes at an interface node (interface at G), with or
    without the residual flexibility of the truncated modes."""
    import scipy.linalg

    from hexlin.structure import matrices, modal

    rng = np.random.default_rng(15)        # a small symmetric 9-DOF structure, node at G
    A, B = rng.normal(size=(9, 9)), rng.normal(size=(9, 9))
    p = matrices(2.0 * (B @ B.T / 9 + np.eye(9)), 1e6 * (A @ A.T + 9 * np.eye(9)),
                 interface=[0, 1, 2, 3, 4, 5], outputs={"instrument_x": 6, "instrument_z": 8})
    w2, phi = scipy.linalg.eigh(p.K, p.M)
    rows = list(p.interface) + list(p.output_dofs.values())
    R = np.linalg.inv(p.K)[np.ix_(rows, rows)] - (phi[rows, :3] / w2[:3]) @ phi[rows, :3].T
    return modal(np.sqrt(w2[:3]) / (2 * np.pi), 0.02, interface=phi[p.interface, :3],
                 outputs=phi[list(p.output_dofs.values()), :3],
                 output_names=list(p.output_dofs), residual=R if residual else None)


@pytest.mark.parametrize("where", ["joints", "G"])
@pytest.mark.parametrize("residual", [True, False])
def test_descriptor_system_is_the_coupled_transfer_matrix(where, residual):
    """C (s E - A)^-1 B + D of the exported descriptor system equals transfer_matrix (the
    row-receptance path with a residual, the modal form without) for every output group."""
    iso = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    structure = panel_modal(20, residual=residual) if where == "joints" else _at_G(residual)
    system = couple(iso, structure)
    assert system.per_joint == (where == "joints") and bool(system.residual_rank) == residual
    f = [3.0, 30.0, 300.0]
    groups = ["base_wrench", "structure_motion", "structure_acceleration", "payload_motion"]
    if where == "joints":
        groups.append("payload_acceleration")
    spec = dict(inputs=["payload_wrench", "structure_force"], outputs=groups)
    d = system.descriptor(**spec)
    H = system.transfer_matrix(f, **spec).H
    row = np.abs(H).max(axis=(0, 2), keepdims=True)       # the outputs differ in units
    assert (np.abs(_descriptor_H(d, f) - H) / row).max() < 1e-9
    assert np.linalg.matrix_rank(d["E"]) < len(d["E"])    # the accelerations are algebraic
    if where == "G":
        with pytest.raises(ModelError, match="payload_acceleration has no row"):
            system.descriptor(outputs="payload_acceleration")


def test_save_writes_the_state_space_or_the_descriptor(tmp_path):
    import scipy.io

    iso = hexlin.linearize(hexlin.preset("hexapod2"))
    plain = couple(iso, panel_modal(20)).save(tmp_path / "plain.npz", outputs="base_wrench")
    with np.load(plain) as data:
        assert "E" not in data and data["A"].shape[0] == len(data["state_names"])
        assert list(data["output_names"])[0] == "base_Fx"
    path = couple(iso, panel_modal(20, residual=True)).save(
        tmp_path / "descriptor.mat", inputs=["payload_wrench", "structure_force"],
        outputs="structure_acceleration")
    data = scipy.io.loadmat(path)
    assert {"E", "A", "B", "C", "D", "input_names", "output_names"} <= set(data)
    d = {k: data[k] for k in ("E", "A", "B", "C", "D")}
    system = couple(iso, panel_modal(20, residual=True))
    H = system.transfer_matrix([30.0], inputs=["payload_wrench", "structure_force"],
                               outputs="structure_acceleration").H
    assert np.abs(_descriptor_H(d, [30.0]) - H).max() < 1e-9 * np.abs(H).max()
    with pytest.raises(ModelError, match="must end in .mat or .npz"):
        system.save(tmp_path / "x.txt")


# --- the result family: dict, names, tables, the one dB function (issue 21 item 4) -------

def _rigid():
    return hexlin.linearize(hexlin.preset("hexapod2")).transfer_matrix(
        F, inputs=["payload_wrench", "strut_force"], outputs=["base_wrench", "payload_motion"])


def test_to_dict_from_dict_round_trips_exactly(coupled):
    import json

    for fr in (_rigid(), coupled):
        back = hexlin.FrequencyResponse.from_dict(json.loads(json.dumps(fr.to_dict(exact=True))))
        np.testing.assert_array_equal(back.H, fr.H)
        np.testing.assert_array_equal(back.frequency_hz, fr.frequency_hz)
        assert (back.inputs, back.outputs, back.label) == (fr.inputs, fr.outputs, fr.label)
        # From dB and degrees alone (bode.json): H to the round-off of those two numbers,
        # exact zeros (-400 dB) back to exact zeros, and the same dict again.
        plain = fr.to_dict()
        assert not {"H_real", "H_imag", "label"} & set(plain)
        again = hexlin.FrequencyResponse.from_dict(plain)
        assert np.all(np.abs(again.H - fr.H) <= 1e-13 * np.abs(fr.H))
        assert np.array_equal(again.H == 0, fr.H == 0)
        redo = again.to_dict()
        np.testing.assert_allclose(redo["H_db"], plain["H_db"], rtol=0, atol=1e-11)


def test_from_dict_refuses_a_wrong_shape_in_one_line():
    data = _rigid().to_dict()
    data["H_db"] = data["H_db"][:-1]
    with pytest.raises(ModelError, match=r"^response: H_db has shape") as info:
        hexlin.FrequencyResponse.from_dict(data)
    assert "\n" not in str(info.value)
    with pytest.raises(ModelError, match=r"^response: missing key 'H_phase_deg'"):
        hexlin.FrequencyResponse.from_dict({k: v for k, v in data.items()
                                            if k != "H_phase_deg"})


def test_indexing_by_names_equals_slicing_H_by_their_positions():
    fr = _rigid()
    rows, columns = ["payload_z", "base_Fx", "base_Mz"], ["strut3_force", "payload_Fz"]
    sub = fr[rows, columns]
    i = [fr.outputs.index(r) for r in rows]
    j = [fr.inputs.index(c) for c in columns]
    np.testing.assert_array_equal(sub.H, fr.H[:, i][:, :, j])
    assert sub.outputs == tuple(rows) and sub.inputs == tuple(columns)
    np.testing.assert_array_equal(fr.response("base_Fz", "payload_Fz"), fr.H[:, 2, 2])
    for one in (fr["base_Fz", "payload_Fz"], fr[["base_Fz"], ["payload_Fz"]]):  # a response
        assert one.H.shape == (len(F), 1, 1) and one.outputs == ("base_Fz",)
        np.testing.assert_array_equal(one.H[:, 0, 0], fr.H[:, 2, 2])
    np.testing.assert_array_equal(fr["base_Fz", 2:4].H, fr.H[:, 2:3, 2:4])
    np.testing.assert_array_equal(fr[:, [0, -1]].H, fr.H[:, :, [0, len(fr.inputs) - 1]])
    np.testing.assert_array_equal(fr[["base_Fz"], :].to_dict()["H_db"],
                                  [fr.to_dict()["H_db"][2]])
    with pytest.raises(ModelError, match=r"^input: 'payload_Fq' is not one of"):
        fr["base_Fz", "payload_Fq"]
    with pytest.raises(ModelError, match=r"^output: index 99 out of range"):
        fr[99, 0]
    with pytest.raises(ModelError, match=r"^index: must be \(outputs, inputs\)"):
        fr["base_Fz"]


def test_the_papers_H_ij_of_the_command_line_are_the_entries_of_those_signals():
    from hexlin.conventions import entry_signals
    from hexlin.results.response import entry_positions

    fr = hexlin.linearize(hexlin.preset("hexapod3")).transfer_matrix(F[:3])
    for i in range(1, 7):
        for j in range(1, 7):
            output, input = entry_signals(f"H{i}{j}")
            np.testing.assert_array_equal(fr.response(output, input), fr.H[:, i - 1, j - 1])
            assert entry_positions([(output, input)], fr.outputs, fr.inputs) == [(i, j)]
    with pytest.raises(ModelError, match=r"^entries: \(1, 1\) is not an \(output, input\)"):
        fr.plot(entries=[(1, 1)])  # positions are the command line's, not the API's


def test_links_follow_the_selected_inputs():
    model = hexlin.linearize(hexlin.preset("hexapod2"))
    fr = model.transfer_matrix(F[:3], links=True)
    sub = fr[:, ["payload_Tz", "payload_Fx"]]
    np.testing.assert_array_equal(sub.links, fr.links[..., [5, 0]])


def test_the_bode_json_of_the_cli_is_to_dict_of_the_same_evaluation(tmp_path):
    import json

    from hexlin.cli.bode import main
    from hexlin.conventions import frequency_grid

    assert main(["hexapod2", "--bc", "pin-pin", "--inputs", "payload_wrench,strut_force",
                 "--points", "7", "--no-plot", "--out", str(tmp_path / "rigid")]) == 0
    document = json.loads((tmp_path / "rigid" / "bode.json").read_text())
    model = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    expected = model.transfer_matrix(frequency_grid(0.1, 1000.0, 7),
                                     inputs="payload_wrench,strut_force").to_dict()
    assert {k: document[k] for k in expected} == expected


def test_the_bode_json_on_a_structure_is_to_dict_of_the_coupled_evaluation(tmp_path):
    import json

    from hexlin.cli.bode import main
    from hexlin.structure import load_structure
    from hexlin.structure.examples import write_panel

    paths = write_panel(tmp_path / "panel", n_modes=6)
    assert main(["hexapod2", "--bc", "pin-slider", "--base", str(paths["modal"]),
                 "--points", "9", "--no-plot", "--out", str(tmp_path / "out")]) == 0
    document = json.loads((tmp_path / "out" / "bode.json").read_text())
    system = couple(hexlin.linearize(hexlin.preset("hexapod2")),
                    load_structure(paths["modal"]))
    expected = system.transfer_matrix(document["frequency_hz"], inputs="payload_wrench",
                                      outputs="base_wrench").to_dict()
    assert {k: document[k] for k in expected} == expected


def test_the_dataframe_holds_the_same_numbers():
    pytest.importorskip("pandas")
    fr = _rigid()
    table = fr.to_dataframe()
    assert len(table) == fr.H.size
    row = table[(table.output == "payload_z") & (table.input == "strut2_force")]
    np.testing.assert_array_equal(row.frequency_hz, F)
    np.testing.assert_array_equal(
        row.H, fr.H[:, fr.outputs.index("payload_z"), fr.inputs.index("strut2_force")])
    np.testing.assert_array_equal(table.magnitude_db, np.moveaxis(fr.magnitude_db(), 0, -1).ravel())


def test_modes_round_trip_and_table():
    from hexlin.results import Modes

    modes = hexlin.linearize(hexlin.preset("hexapod1")).modes()
    back = Modes.from_dict(modes.to_dict())
    for name in ("frequencies_hz", "shapes", "energy"):
        np.testing.assert_array_equal(getattr(back, name), getattr(modes, name))
    assert back.label == modes.label and back.table() == modes.table()
    with pytest.raises(ModelError, match=r"^modes.shapes: has shape"):
        Modes.from_dict({**modes.to_dict(), "shapes": [[0.0]]})
    pytest.importorskip("pandas")
    table = modes.to_dataframe()
    np.testing.assert_array_equal(table.frequency_hz, modes.frequencies_hz)
    np.testing.assert_array_equal(table.rz, modes.shapes[5])
    np.testing.assert_allclose(table[[f"energy_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]]
                               .sum(axis=1), 1.0, rtol=1e-12)
    assert list(table.motion) == [modes.describe(j) for j in range(len(table))]


def test_the_one_db_function_states_what_a_zero_and_infinity_give():
    from hexlin.conventions import ZERO_DB, magnitude_db

    x = np.array([0.0, 1e-30, 1e-3, 10.0, np.inf, np.nan])
    plain = magnitude_db(x)
    np.testing.assert_array_equal(plain[[1, 2, 3]], 20 * np.log10(x[[1, 2, 3]]))
    assert plain[0] == ZERO_DB and plain[4] == np.inf and np.isnan(plain[5])
    assert plain[1] < ZERO_DB                       # round-off is not an exact zero
    nan_zero = magnitude_db(x, zero=np.nan)         # a figure leaves the zero out
    assert np.isnan(nan_zero[0]) and np.array_equal(nan_zero[1:4], plain[1:4])
    bounded = magnitude_db(x, bounded=True)         # budget.json: no inf, no nan
    np.testing.assert_array_equal(bounded, [ZERO_DB, ZERO_DB, -60.0, 20.0, -ZERO_DB, ZERO_DB])
    assert magnitude_db(-10 * np.exp(0.3j)) == pytest.approx(20.0, abs=1e-13)  # the modulus
