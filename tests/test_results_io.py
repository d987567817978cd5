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
