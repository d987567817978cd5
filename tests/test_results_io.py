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
