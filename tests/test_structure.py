"""The isolator on a structure (issue 15): momentum, the rigid limit, reciprocity, two
derivations of the coupling (frequency domain and time domain), two descriptions of the
same structure, and bad structure files.
"""

import functools

import numpy as np
import pytest
import scipy.linalg

from conftest import assert_db_close
from hexlin.description.geometry import preset
from hexlin.engines import linearize
from hexlin.errors import ModelError
from hexlin.structure import couple, load_structure, matrices, rigid
from hexlin.kinematics import transport

F = np.array([0.3, 2.0, 17.0, 400.0])
CM = np.array([0.05, -0.02, -0.35])


@functools.lru_cache(maxsize=None)
def model(bc="pin-slider", massless=False):
    m = preset("hexapod2").with_bc(bc)
    return linearize(m.massless() if massless else m)


def space_payload(H, model):
    """Columns 0-5 (payload wrench, body frame) turned to the space frame."""
    R = model.manipulator.payload.rotation
    H = H.copy()
    H[:, :, :6] = H[:, :, :6] @ scipy.linalg.block_diag(R, R).T
    return H


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


# --- momentum of the whole free-floating system ---------------------------------------

@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_free_floating_base_conserves_momentum(bc):
    """Massless struts: total external force = s * (m_p v_p + m_s v_s), and about the
    origin total external moment = s * (I_p w_p + I_s w_s + m_s c x v_s)."""
    iso = model(bc, massless=True)
    Js = np.array([[2.0, 0.1, 0.0], [0.1, 2.5, -0.2], [0.0, -0.2, 3.0]])
    ms = 40.0
    system = couple(iso, rigid(ms, Js, CM))
    T = system.transfer_matrix(F, inputs=["payload_wrench", "structure_force"],
                               outputs=["payload_motion", "structure_motion"])
    H = space_payload(T.H, iso)  # columns: unit external wrenches, space frame
    s2 = (2j * np.pi * F)[:, None] ** 2
    payload = iso.manipulator.payload
    mp, Ip = payload.mass, payload.inertia_space
    up, thp, uc, ths = H[:, 0:3], H[:, 3:6], H[:, 6:9], H[:, 9:12]
    # external wrench of each column: payload wrench at the origin, structure's at CM
    Fext = np.zeros((12, 3))
    Mext = np.zeros((12, 3))
    Fext[0:3], Mext[3:6] = np.eye(3), np.eye(3)
    Fext[6:9], Mext[9:12] = np.eye(3), np.eye(3)
    Mext[6:9] = np.cross(CM, np.eye(3))  # c x f
    force = s2[:, :, None] * (mp * up + ms * uc)
    moment = s2[:, :, None] * (Ip @ thp + Js @ ths + ms * np.einsum("ij,fjk->fik", skew(CM), uc))
    assert np.abs(force - Fext.T).max() < 1e-9
    assert np.abs(moment - Mext.T).max() < 1e-9


# --- rigid limit -----------------------------------------------------------------------

@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_heavy_free_base_tends_to_the_rigid_base_H_as_one_over_its_mass(bc):
    iso = model(bc)
    H0 = iso.transfer_matrix(F).H
    scales = np.array([1e3, 1e4, 1e5, 1e6])
    errors = []
    for a in scales:
        base = rigid(10.0 * a, np.array([1.0, 1.2, 1.5]) * a, CM)
        H = couple(iso, base).transfer_matrix(F, outputs="base_wrench").H
        errors.append((np.abs(H - H0).max(axis=(1, 2)) / np.abs(H0).max(axis=(1, 2))).max())
    slopes = np.diff(np.log10(errors)) / np.diff(np.log10(scales))
    assert np.all(np.abs(slopes + 1) < 0.02), (slopes, errors)
    assert abs(slopes[-1] + 1) < 1e-3 and errors[-1] < 1e-4


def test_stiff_heavy_mount_gives_the_isolators_own_modes():
    iso = model("pin-slider")
    base = rigid(1e6, [1e5, 1e5, 1e5], CM, stiffness=[1e14] * 6, damping=[0.0] * 6)
    f = couple(iso, base).natural_frequencies()
    own = iso.natural_frequencies()
    # the coupled poles below the mount's modes are the rigid-base isolator's own poles
    poles = np.linalg.eigvals(iso.state_space().A)
    osc = np.sort(np.abs(poles[poles.imag > 0]))[:len(own)] / (2 * np.pi)
    assert np.allclose(f[:len(own)], osc, rtol=1e-4)


# --- reciprocity -------------------------------------------------------------------------

def panel():
    """A small symmetric 9-DOF structure: the interface node at G and an instrument."""
    rng = np.random.default_rng(15)
    A = rng.normal(size=(9, 9))
    K = 1e6 * (A @ A.T + 9 * np.eye(9))
    B = rng.normal(size=(9, 9))
    M = 2.0 * (B @ B.T / 9 + np.eye(9))
    return matrices(M, K, rayleigh=[0.5, 1e-4], interface=[0, 1, 2, 3, 4, 5],
                    outputs={"instrument_x": 6, "instrument_z": 8})


STRUCTURES = {
    "rigid free": lambda: rigid(30.0, [1.0, 1.3, 2.0], CM),
    "rigid mounted": lambda: rigid(30.0, [[1.0, 0.1, 0], [0.1, 1.3, 0], [0, 0, 2.0]], CM,
                                   stiffness=[1e5, 2e5, 3e5, 1e4, 2e4, 3e4],
                                   damping=[10.0, 20, 30, 1, 2, 3]),
    "matrices": panel,
}


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
@pytest.mark.parametrize("key", STRUCTURES)
def test_coupled_system_is_reciprocal(bc, key):
    """payload force -> structure displacement = structure force -> payload displacement,
    and every other work-conjugate pair (the whole matrix is symmetric)."""
    iso = model(bc)
    system = couple(iso, STRUCTURES[key]())
    H = system.transfer_matrix(F, inputs=["payload_wrench", "structure_force"],
                               outputs=["payload_motion", "structure_motion"]).H
    H = space_payload(H, iso)
    scale = np.abs(H).max(axis=(1, 2))[:, None, None]
    assert (np.abs(H - np.swapaxes(H, 1, 2)) / scale).max() < 1e-10


# --- two derivations, two descriptions ------------------------------------------------

@pytest.mark.parametrize("key", STRUCTURES)
def test_state_space_and_frequency_domain_coupling_agree(key):
    iso = model("pin-pin")
    system = couple(iso, STRUCTURES[key]())
    outputs = ["base_wrench", "structure_acceleration", "payload_motion",
               "payload_acceleration", "structure_motion"]
    inputs = ["payload_wrench", "structure_force"]
    T = system.transfer_matrix(F, inputs=inputs, outputs=outputs)
    sys = system.state_space(inputs=inputs, outputs=outputs)
    G = np.moveaxis(sys(2j * np.pi * F), -1, 0)
    assert sys.input_labels == list(T.inputs) and sys.output_labels == list(T.outputs)
    scale = np.abs(T.H).max(axis=2, keepdims=True)  # per row: outputs differ in units
    assert (np.abs(G - T.H) / scale).max() < 1e-9


def test_rigid_body_as_matrices_at_G_gives_the_same_coupling():
    iso = model("pin-slider")
    body = STRUCTURES["rigid mounted"]()
    Tz = transport(iso.manipulator.reference_point - CM)  # x_G = Tz x_c
    Ti = np.linalg.inv(Tz)
    as_matrices = matrices(Ti.T @ body.M @ Ti, Ti.T @ body.K @ Ti, C=Ti.T @ body.C @ Ti)
    a, b = couple(iso, body), couple(iso, as_matrices)
    for outputs in ("base_wrench", "payload_motion"):
        Ha = a.transfer_matrix(F, outputs=outputs).H
        Hb = b.transfer_matrix(F, outputs=outputs).H
        assert np.abs(Ha - Hb).max() < 1e-10 * np.abs(Ha).max()
    assert np.allclose(a.natural_frequencies(), b.natural_frequencies(), rtol=1e-9)
    assert len(a.natural_frequencies()) == iso.n + 6


def test_free_floating_has_six_rigid_body_motions_left_out_of_the_frequencies():
    iso = model("pin-slider")
    system = couple(iso, rigid(30.0, [1.0, 1.3, 2.0], CM))
    # payload + structure free in space: 6 rigid-body motions (12 zero poles)
    assert len(system.natural_frequencies()) == iso.n
    assert np.sum(np.abs(system.poles()) < 1e-4) == 12


# --- files and bad input ---------------------------------------------------------------

RIGID_TOML = """
[structure]
kind = "rigid"
mass = 30.0
inertia = [1.0, 1.3, 2.0]
cm = [0.05, -0.02, -0.35]
"""


def test_rigid_toml_with_and_without_mount(tmp_path):
    path = tmp_path / "panel.toml"
    path.write_text(RIGID_TOML)
    free = load_structure(path)
    assert free.kind == "rigid" and free.free and free.name == "panel"
    path.write_text(RIGID_TOML + "[structure.mount]\nstiffness = [1e5, 2e5, 3e5, 1e4, 2e4, 3e4]"
                    "\ndamping = [10, 20, 30, 1, 2, 3]\n")
    mounted = load_structure(path)
    expected = STRUCTURES["rigid mounted"]()
    assert not mounted.free
    assert np.allclose(np.diag(mounted.K), np.diag(expected.K))
    assert np.allclose(np.diag(mounted.C), np.diag(expected.C))


def test_matrices_from_npz(tmp_path):
    p = panel()
    np.savez(tmp_path / "panel.npz", M=p.M, K=p.K, C=p.C)
    (tmp_path / "panel.toml").write_text(
        '[structure]\nkind = "matrices"\nfile = "panel.npz"\ninterface = [0, 1, 2, 3, 4, 5]\n'
        '[structure.outputs]\ninstrument_x = 6\ninstrument_z = 8\n')
    loaded = load_structure(tmp_path / "panel.toml")
    iso = model("pin-slider")
    Ha = couple(iso, p).transfer_matrix(F, outputs="structure_acceleration")
    Hb = couple(iso, loaded).transfer_matrix(F, outputs="structure_acceleration")
    assert Hb.outputs == ("structure_instrument_x_acceleration",
                          "structure_instrument_z_acceleration")
    assert np.array_equal(Ha.H, Hb.H)


def test_modal_damping_gives_the_requested_ratios():
    p = panel()
    damped = matrices(p.M, p.K, modal_damping=0.02)
    w2, phi = scipy.linalg.eigh(p.K, p.M)
    modal_c = phi.T @ damped.C @ phi
    assert np.allclose(np.diag(modal_c), 2 * 0.02 * np.sqrt(w2), rtol=1e-9)
    assert np.abs(modal_c - np.diag(np.diag(modal_c))).max() < 1e-9 * np.abs(modal_c).max()


def _bad_matrices():
    p = panel()
    K = p.K.copy()
    K[0, 1] += 1.0
    M = p.M.copy()
    M[3, 3] = -1.0
    return {"non-symmetric K": (dict(M=p.M, K=K), "structure.K"),
            "M not positive definite": (dict(M=M, K=p.K), "structure.M"),
            "interface out of range": (dict(M=p.M, K=p.K, interface=[0, 1, 2, 3, 4, 9]),
                                       "structure.interface"),
            "interface too short": (dict(M=p.M, K=p.K, interface=[0, 1, 2]),
                                    "structure.interface"),
            "output out of range": (dict(M=p.M, K=p.K, outputs={"a": -1}),
                                    "structure.outputs.a"),
            "K wrong size": (dict(M=p.M, K=p.K[:8, :8]), "structure.K"),
            "two dampings": (dict(M=p.M, K=p.K, C=p.C, rayleigh=[0, 0]),
                             "structure.rayleigh")}


@pytest.mark.parametrize("case", _bad_matrices())
def test_bad_matrices_are_one_line_naming_the_field(case):
    kwargs, field = _bad_matrices()[case]
    with pytest.raises(ModelError) as error:
        matrices(**kwargs)
    message = str(error.value)
    assert "\n" not in message and message.startswith(field + ":"), message


@pytest.mark.parametrize("text, field", [
    (RIGID_TOML.replace('"rigid"', '"fem"'), "structure.kind"),
    (RIGID_TOML.replace("mass = 30.0", "mass = -1"), "structure.mass"),
    (RIGID_TOML.replace("mass = 30.0\n", ""), "structure.mass"),
    (RIGID_TOML.replace("[1.0, 1.3, 2.0]", "[1.0, 1.3]"), "structure.inertia"),
    (RIGID_TOML.replace("cm = [0.05, -0.02, -0.35]", 'cm = "here"'), "structure.cm"),
    (RIGID_TOML + "[structure.mount]\nstiffness = [1, 2, 3]\n", "structure.mount.stiffness"),
    (RIGID_TOML + "[structure.mount]\nstiffness = [1, 2, 3, 4, 5, 6]\nspring = 1\n",
     "structure.mount.spring"),
    (RIGID_TOML + "colour = 1\n", "structure.colour"),
    ('[structure]\nkind = "matrices"\nM = [[1.0]]\nK = [[1.0]]\n', "structure.interface"),
    ('[structure]\nkind = "matrices"\nfile = "none.npz"\ninterface = [0,1,2,3,4,5]\n',
     "structure.file"),
    ("[structure\n", "structure"),
])
def test_bad_structure_file_is_one_line_naming_the_field(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as error:
        load_structure(path)
    message = str(error.value)
    assert "\n" not in message and message.startswith(field + ":"), message


def test_unknown_signal_on_a_structure_is_one_line():
    system = couple(model("pin-slider"), STRUCTURES["rigid free"]())
    with pytest.raises(ModelError, match="^outputs: unknown signal or group 'strut_force'"):
        system.transfer_matrix(F, outputs="strut_force")


# --- command line ------------------------------------------------------------------------

MOUNT = ("[structure.mount]\nstiffness = [1e6, 1e6, 2e6, 1e5, 1e5, 1e5]\n"
         "damping = [100, 100, 100, 10, 10, 10]\n")


@pytest.mark.slow
@pytest.mark.parametrize("outputs", ["structure_acceleration", "base_wrench"])
def test_bode_cli_on_a_structure_writes_the_coupled_plant(tmp_path, outputs, capsys):
    import json

    from hexlin.cli.bode import main
    from hexlin.conventions import magnitude_db

    path = tmp_path / "panel.toml"
    path.write_text(RIGID_TOML + MOUNT)
    out = tmp_path / "out"
    assert main(["hexapod2", "--base", str(path), "--outputs", outputs, "--points", "20",
                 "--out", str(out)]) == 0
    document = json.loads((out / "bode.json").read_text())
    system = couple(model("pin-slider"), load_structure(path))
    T = system.transfer_matrix(document["frequency_hz"], outputs=outputs)
    assert document["outputs"] == list(T.outputs) and document["base"] == "structure"
    assert_db_close(np.moveaxis(np.array(document["H_db"]), -1, 0), magnitude_db(T.H), 1e-9)
    assert np.allclose(document["natural_frequencies_hz"], system.natural_frequencies())
    assert document["structure"]["kind"] == "rigid"
    assert (out / "bode.png").exists() and (out / "bode.csv").exists()
    assert "on panel" in capsys.readouterr().out


def test_bode_cli_bad_structure_is_one_line(tmp_path, capsys):
    from hexlin.cli.bode import main

    path = tmp_path / "panel.toml"
    path.write_text(RIGID_TOML.replace("mass = 30.0", "mass = 0"))
    assert main(["hexapod2", "--base", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "structure.mass" in err
    assert not (tmp_path / "out").exists()


def test_structure_guide_examples_load(tmp_path):
    import pathlib
    import re

    guide = pathlib.Path(__file__).resolve().parents[1] / "docs" / "guide" / "structure.md"
    section = guide.read_text().split("# The isolator on a structure", 1)[1]
    blocks = re.findall(r"```toml\n(.*?)```", section, re.S)
    assert len(blocks) == 4
    p = panel()
    np.savez(tmp_path / "panel.npz", M=p.M, K=p.K)
    np.savez(tmp_path / "panel_frf.npz", frequency_hz=F, receptance=_receptance(p, F)[0])
    m = _as_modal(p, 0.02)
    np.savez(tmp_path / "modes.npz", frequencies_hz=np.sqrt(np.diag(m.K)) / (2 * np.pi),
             interface=m.shapes["interface"], outputs=m.shapes["outputs"][1:])
    kinds = []
    for k, block in enumerate(blocks):
        path = tmp_path / f"example{k}.toml"
        path.write_text(block)
        kinds.append(load_structure(path).kind)
    assert kinds == ["rigid", "matrices", "modal", "frf"]
    for group in ("structure_force", "structure_motion", "structure_acceleration",
                  "base_wrench"):
        assert f"`{group}`" in section


# --- per-joint base ports ------------------------------------------------------------------

def _rigid_joint_maps(iso):
    from hexlin.structure.ports import joint_maps, wrench_about_G
    maps = joint_maps(iso)
    return np.vstack(list(maps["J"])), wrench_about_G(maps["arm"])


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_joint_ports_with_all_joints_on_one_rigid_base_give_the_base_motion_plant(bc):
    from hexlin.structure.ports import joint_ports
    iso = model(bc)
    J, W = _rigid_joint_maps(iso)
    H = scipy.linalg.block_diag(np.eye(6), W) @ joint_ports(iso, F) @ \
        scipy.linalg.block_diag(np.eye(6), J)
    ref = iso.transfer_matrix(F, inputs=["payload_wrench", "base_motion"],
                              outputs=["payload_motion", "base_wrench"]).H
    assert (np.abs(H - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))).max() < 1e-12


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_joint_ports_are_reciprocal(bc):
    """Payload wrench / payload motion and joint motion / joint load (on the base)."""
    from hexlin.structure.ports import joint_ports
    iso = model(bc)
    H = space_payload(joint_ports(iso, F), iso)
    assert (np.abs(H - np.swapaxes(H, 1, 2)).max(axis=(1, 2))
            / np.abs(H).max(axis=(1, 2))).max() < 1e-12


def test_spherical_joints_take_no_couple_and_ignore_base_rotation():
    from hexlin.structure.ports import joint_ports
    H = joint_ports(model("pin-pin"), F)
    for i in range(6):
        couple_rows = slice(6 + 6 * i + 3, 6 + 6 * i + 6)
        rotation_cols = slice(6 + 6 * i + 3, 6 + 6 * i + 6)
        assert np.abs(H[:, couple_rows]).max() < 1e-12 * np.abs(H).max()
        assert np.abs(H[:, :, rotation_cols]).max() < 1e-12 * np.abs(H).max()


def test_joint_ports_need_ideal_joints():
    from hexlin.structure.ports import joint_ports
    from test_plants import compliant_hexapod2
    with pytest.raises(ModelError, match="^structure.joints: per-joint base ports"):
        joint_ports(linearize(compliant_hexapod2()), F)


# --- a flexible base under the joints (per-joint interface) -----------------------------

def flexible_base(joint_dofs=6):
    """39 DOF: six joint nodes (6 DOF each, the first three used by 3-DOF joints) and an
    instrument node (3 DOF), random symmetric positive definite M and K."""
    rng = np.random.default_rng(3)
    n = 39
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, n))
    return matrices(0.5 * (B @ B.T / n + np.eye(n)), 1e6 * (A @ A.T / n + np.eye(n)),
                    rayleigh=[0.5, 1e-4], outputs={"instrument_x": 36, "instrument_z": 38},
                    joints=[list(range(6 * i, 6 * i + joint_dofs)) for i in range(6)])


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_per_joint_coupling_two_derivations_agree_and_are_reciprocal(bc):
    iso = model(bc)
    system = couple(iso, flexible_base())
    inputs = ["payload_wrench", "structure_force"]
    outputs = ["base_wrench", "structure_acceleration", "payload_motion",
               "payload_acceleration", "structure_motion"]
    T = system.transfer_matrix(F, inputs=inputs, outputs=outputs)
    G = np.moveaxis(system.state_space(inputs=inputs, outputs=outputs)(2j * np.pi * F), -1, 0)
    assert (np.abs(G - T.H) / np.abs(T.H).max(axis=2, keepdims=True)).max() < 1e-9
    H = space_payload(system.transfer_matrix(F, inputs=inputs,
                                             outputs=["payload_motion", "structure_motion"]).H,
                      iso)
    scale = np.abs(H).max(axis=(1, 2))[:, None, None]
    assert (np.abs(H - np.swapaxes(H, 1, 2)) / scale).max() < 1e-10


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_free_bodies_under_the_joints_conserve_momentum(bc):
    """Six free rigid bodies, one under each base joint (no stiffness, massless struts):
    the total external force is s times the total momentum of payload and bodies."""
    iso = model(bc, massless=True)
    links = iso.manipulator.links
    mj, Jj = 2.0, np.diag([0.01, 0.02, 0.015])
    M = scipy.linalg.block_diag(*[scipy.linalg.block_diag(mj * np.eye(3), Jj)] * 6)
    names = {f"j{i}_{c}": 6 * i + k for i in range(6)
             for k, c in enumerate(("x", "y", "z", "rx", "ry", "rz"))}
    base = matrices(M, np.zeros((36, 36)), outputs=names,
                    joints=[list(range(6 * i, 6 * i + 6)) for i in range(6)])
    H = couple(iso, base).transfer_matrix(F, inputs=["payload_wrench", "structure_force"],
                                          outputs=["payload_motion", "structure_motion"]).H
    H = space_payload(H, iso)
    s2 = (2j * np.pi * F)[:, None, None] ** 2
    payload = iso.manipulator.payload
    body = H[:, 6:].reshape(len(F), 6, 6, -1)  # frequency, joint, dof, input
    force = s2 * (payload.mass * H[:, 0:3] + mj * body[:, :, 0:3].sum(1))
    moment = s2 * (payload.inertia_space @ H[:, 3:6]
                         + np.einsum("ab,fjbk->fak", Jj, body[:, :, 3:6])
                         + mj * sum(np.einsum("ab,fbk->fak", skew(link.base_joint),
                                              body[:, i, 0:3])
                                    for i, link in enumerate(links)))
    Fext, Mext = np.zeros((3, 42)), np.zeros((3, 42))
    Fext[:, 0:3], Mext[:, 3:6] = np.eye(3), np.eye(3)
    for i, link in enumerate(links):
        Fext[:, 6 + 6 * i:9 + 6 * i] = np.eye(3)
        Mext[:, 6 + 6 * i:9 + 6 * i] = skew(link.base_joint)
        Mext[:, 9 + 6 * i:12 + 6 * i] = np.eye(3)
    assert np.abs(force - Fext).max() < 1e-9
    assert np.abs(moment - Mext).max() < 1e-9


def test_three_dof_joints_are_exact_for_spherical_joints_and_refused_for_planar_ones():
    a = couple(model("pin-pin"), flexible_base(6)).transfer_matrix(F, outputs="base_wrench").H
    b = couple(model("pin-pin"), flexible_base(3)).transfer_matrix(F, outputs="base_wrench").H
    assert np.abs(a - b).max() < 1e-12 * np.abs(a).max()
    with pytest.raises(ModelError, match=r"^structure.joints\[0\]: the base joint of link 1 "
                                         "resists rotation"):
        couple(model("pin-slider"), flexible_base(3))


def test_joint_count_must_match_the_model(tmp_path):
    p = flexible_base()
    np.savez(tmp_path / "base.npz", M=p.M, K=p.K)
    joints = ", ".join(f"[{6 * i}, {6 * i + 1}, {6 * i + 2}]" for i in range(4))
    (tmp_path / "base.toml").write_text(
        f'[structure]\nkind = "matrices"\nfile = "base.npz"\njoints = [{joints}]\n')
    base = load_structure(tmp_path / "base.toml")
    assert base.joints[3] == (18, 19, 20)
    with pytest.raises(ModelError, match="^structure.joints: 4 joints given, the model has 6"):
        couple(model("pin-pin"), base)


# --- modal data -----------------------------------------------------------------------------

def _as_modal(structure, zeta, joints=False):
    from hexlin.structure import modal
    w2, phi = scipy.linalg.eigh(structure.K, structure.M)  # mass-normalised
    f = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    outputs = phi[list(structure.output_dofs.values())]
    names = list(structure.output_dofs)
    if joints:
        return modal(f, zeta, joints=(structure.joint_map() @ phi).reshape(-1, 6, len(f)),
                     outputs=outputs, output_names=names)
    return modal(f, zeta, interface=phi[list(structure.interface)], outputs=outputs,
                 output_names=names)


@pytest.mark.parametrize("joints", [False, True], ids=["node at G", "per joint"])
def test_complete_modal_data_gives_the_matrices_answer(joints):
    zeta = 0.02
    p = flexible_base() if joints else panel()
    as_matrices = matrices(p.M, p.K, modal_damping=zeta, outputs=p.output_dofs,
                           **({"joints": p.joints} if joints else {"interface": p.interface}))
    iso = model("pin-slider")
    a, b = couple(iso, as_matrices), couple(iso, _as_modal(p, zeta, joints))
    for outputs in ("base_wrench", "structure_acceleration", "payload_motion"):
        Ha = a.transfer_matrix(F, inputs=["payload_wrench", "structure_force"],
                               outputs=outputs).H
        Hb = b.transfer_matrix(F, inputs=["payload_wrench", "structure_force"],
                               outputs=outputs).H
        assert (np.abs(Ha - Hb).max(axis=(1, 2)) / np.abs(Ha).max(axis=(1, 2))).max() < 1e-8
    assert np.allclose(a.natural_frequencies(), b.natural_frequencies(), rtol=1e-8)


def test_modal_toml(tmp_path):
    p = panel()
    m = _as_modal(p, 0.01)
    np.savez(tmp_path / "modes.npz", frequencies_hz=np.sqrt(np.diag(m.K)) / (2 * np.pi),
             interface=m.shapes["interface"], outputs=m.shapes["outputs"])
    (tmp_path / "modes.toml").write_text(
        '[structure]\nkind = "modal"\nfile = "modes.npz"\nmodal_damping = 0.01\n'
        'outputs = ["instrument_x", "instrument_z"]\n')
    loaded = load_structure(tmp_path / "modes.toml")
    iso = model("pin-pin")
    Ha = couple(iso, m).transfer_matrix(F, outputs="structure_acceleration")
    Hb = couple(iso, loaded).transfer_matrix(F, outputs="structure_acceleration")
    assert Hb.outputs == ("structure_instrument_x_acceleration",
                          "structure_instrument_z_acceleration")
    assert np.allclose(Ha.H, Hb.H, rtol=1e-12, atol=0)


@pytest.mark.parametrize("kwargs, field", [
    (dict(frequencies_hz=[-1.0, 2.0], interface=np.zeros((6, 2))), "structure.frequencies_hz"),
    (dict(frequencies_hz=[1.0, 2.0], interface=np.zeros((5, 2))), "structure.interface"),
    (dict(frequencies_hz=[1.0, 2.0], interface=np.zeros((6, 3))), "structure.interface"),
    (dict(frequencies_hz=[1.0, 2.0]), "structure.interface"),
    (dict(frequencies_hz=[1.0, 2.0], interface=np.zeros((6, 2)), modal_damping=[0.1]),
     "structure.modal_damping"),
    (dict(frequencies_hz=[1.0, 2.0], interface=np.zeros((6, 2)), outputs=np.zeros((2, 2)),
          output_names=["a"]), "structure.output_names"),
])
def test_bad_modal_data_is_one_line(kwargs, field):
    from hexlin.structure import modal
    with pytest.raises(ModelError) as error:
        modal(**kwargs)
    assert "\n" not in str(error.value) and str(error.value).startswith(field + ":")


# --- FRF structures (frequency-based substructuring) ----------------------------------------

def _receptance(structure, f):
    """Receptance of a matrix structure at its interface (or joints) and output DOFs."""
    rows = (list(structure.interface) if not structure.per_joint
            else [d for j in structure.joints for d in j]) + list(structure.output_dofs.values())
    s = (2j * np.pi * np.asarray(f))[:, None, None]
    H = np.linalg.inv(s ** 2 * structure.M + s * structure.C + structure.K)
    return H[:, rows][:, :, rows], len(rows) - len(structure.output_dofs)


def _as_frf(structure, f, quantity="receptance"):
    from hexlin.structure import frf
    H, ni = _receptance(structure, f)
    s = (2j * np.pi * np.asarray(f))[:, None, None]
    H = {"receptance": H, "mobility": s * H, "accelerance": s ** 2 * H}[quantity]
    outputs = {k: ni + i for i, k in enumerate(structure.output_dofs)}
    if structure.per_joint:
        start = np.cumsum([0] + [len(j) for j in structure.joints])
        return frf(f, H, joints=[list(range(a, b)) for a, b in zip(start[:-1], start[1:])],
                   outputs=outputs, quantity=quantity)
    return frf(f, H, interface=list(range(6)), outputs=outputs, quantity=quantity)


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
@pytest.mark.parametrize("joints", [False, True], ids=["node at G", "per joint"])
def test_matrices_modal_data_and_frfs_give_the_same_coupling(bc, joints):
    zeta = 0.02
    p = flexible_base() if joints else panel()
    as_matrices = matrices(p.M, p.K, modal_damping=zeta, outputs=p.output_dofs,
                           **({"joints": p.joints} if joints else {"interface": p.interface}))
    iso = model(bc)
    systems = [couple(iso, s) for s in (as_matrices, _as_modal(p, zeta, joints),
                                        _as_frf(as_matrices, F))]
    inputs = ["payload_wrench", "structure_force"]
    for outputs in ("base_wrench", "structure_acceleration", "payload_motion",
                    "structure_motion"):
        Ha, Hb, Hc = (s.transfer_matrix(F, inputs=inputs, outputs=outputs).H for s in systems)
        scale = np.abs(Ha).max(axis=(1, 2))
        for H in (Hb, Hc):
            assert (np.abs(Ha - H).max(axis=(1, 2)) / scale).max() < 1e-8


def test_frf_structure_from_npz_and_uff58_written_by_pyuff(tmp_path):
    pyuff = pytest.importorskip("pyuff")
    p = panel()
    H, _ = _receptance(p, F)
    dofs = [(10, d) for d in range(1, 7)] + [(20, 1), (20, 3)]
    np.savez(tmp_path / "panel.npz", frequency_hz=F, receptance=H)
    sets = [pyuff.prepare_58(func_type=4, rsp_node=a[0], rsp_dir=a[1], ref_node=b[0],
                             ref_dir=b[1], data=H[:, i, j], x=F, binary=1,
                             ordinate_spec_data_type=8, orddenom_spec_data_type=13)
            for i, a in enumerate(dofs) for j, b in enumerate(dofs) if j >= i]  # reciprocity
    pyuff.UFF(str(tmp_path / "panel.uff")).write_sets(sets, mode="add")
    tables = 'interface = [0, 1, 2, 3, 4, 5]\noutputs = { instrument_x = 6, instrument_z = 7 }\n'
    for name in ("panel.npz", "panel.uff"):
        (tmp_path / "s.toml").write_text(f'[structure]\nkind = "frf"\nfile = "{name}"\n' +
                                         tables)
        loaded = load_structure(tmp_path / "s.toml")
        a = couple(model("pin-pin"), p).transfer_matrix(F, inputs=["payload_wrench",
                                                                   "structure_force"]).H
        b = couple(model("pin-pin"), loaded).transfer_matrix(F, inputs=["payload_wrench",
                                                                        "structure_force"]).H
        assert (np.abs(a - b).max(axis=(1, 2)) / np.abs(a).max(axis=(1, 2))).max() < 1e-8


def test_frfs_are_interpolated_inside_their_grid_and_refused_outside():
    p = panel()
    grid = np.geomspace(0.1, 1000.0, 4000)
    system = couple(model("pin-pin"), _as_frf(p, grid))
    exact = couple(model("pin-pin"), p).transfer_matrix([3.3], outputs="base_wrench").H
    near = system.transfer_matrix([3.3], outputs="base_wrench").H
    assert np.abs(near - exact).max() < 1e-3 * np.abs(exact).max()
    with pytest.raises(ModelError, match=r"^structure.frequency_hz: the FRFs cover "
                                         r"0.1-1000 Hz, the request asks for 0.05-10 Hz$"):
        system.transfer_matrix([0.05, 10.0])
    with pytest.raises(ModelError, match="^structure.kind: an frf structure has no state"):
        system.natural_frequencies()


def test_frfs_at_three_dof_joints_couple_spherical_base_joints_only():
    """Measured FRFs rarely have rotations: translations at each joint suffice for
    spherical base joints (pin-pin), the same answer as the matrices; a planar base joint
    (pin-slider) resists tilt and is refused."""
    base = flexible_base(joint_dofs=3)
    inputs = ["payload_wrench", "structure_force"]
    for outputs in ("base_wrench", "structure_acceleration", "payload_motion"):
        a = couple(model("pin-pin"), base).transfer_matrix(F, inputs=inputs,
                                                           outputs=outputs).H
        b = couple(model("pin-pin"), _as_frf(base, F)).transfer_matrix(F, inputs=inputs,
                                                                        outputs=outputs).H
        assert (np.abs(a - b).max(axis=(1, 2)) / np.abs(a).max(axis=(1, 2))).max() < 1e-8
    with pytest.raises(ModelError, match=r"^structure.joints\[0\]: the base joint of link 1 "
                                         "resists rotation"):
        couple(model("pin-slider"), _as_frf(base, F))


def test_mobilities_and_accelerances_give_the_receptance_coupling(tmp_path):
    p = panel()
    reference = couple(model("pin-pin"), _as_frf(p, F)).transfer_matrix(
        F, inputs=["payload_wrench", "structure_force"]).H
    for quantity in ("mobility", "accelerance"):
        given = _as_frf(p, F, quantity)
        H = couple(model("pin-pin"), given).transfer_matrix(
            F, inputs=["payload_wrench", "structure_force"]).H
        assert np.abs(H - reference).max() <= 1e-12 * np.abs(reference).max()
    s = (2j * np.pi * F)[:, None, None]
    np.savez(tmp_path / "a.npz", frequency_hz=F, receptance=s ** 2 * _receptance(p, F)[0])
    text = ('[structure]\nkind = "frf"\nfile = "a.npz"\nquantity = "accelerance"\n'
            'interface = [0, 1, 2, 3, 4, 5]\noutputs = { instrument_x = 6, instrument_z = 7 }\n')
    (tmp_path / "a.toml").write_text(text)
    H = couple(model("pin-pin"), load_structure(tmp_path / "a.toml")).transfer_matrix(
        F, inputs=["payload_wrench", "structure_force"]).H
    assert np.abs(H - reference).max() <= 1e-12 * np.abs(reference).max()
    (tmp_path / "a.toml").write_text(text.replace("accelerance", "inertance"))
    with pytest.raises(ModelError, match="^structure.quantity: must be one of receptance, "
                                         "mobility, accelerance, got 'inertance'$"):
        load_structure(tmp_path / "a.toml")


@pytest.mark.parametrize("labels, message", [
    ({"ordinate_axis_units_lab": "g/N"}, r"^structure.file: record 10:1/10:1 is in units "
                                         r"'g/N' \(ordinate_axis_units_lab\); hexlin reads SI"),
    ({"orddenom_axis_units_lab": "lbf"}, r"^structure.file: record 10:1/10:1 is in units 'lbf'"),
    ({"abscissa_axis_units_lab": "rad/s"}, r"^structure.file: record 10:1/10:1 has abscissa"),
    ({"declare": "mobility"}, r"^structure.quantity: 'mobility' declared, but record "
                              r"10:1/10:1 of s.uff holds accelerance"),
])
def test_uff_frfs_in_other_units_or_another_quantity_are_one_line(tmp_path, labels, message):
    pyuff = pytest.importorskip("pyuff")
    declare = labels.pop("declare", None)
    p = panel()
    H, _ = _receptance(p, F)
    dofs = [(10, d) for d in range(1, 7)] + [(20, 1), (20, 3)]
    s = 2j * np.pi * F
    sets = [pyuff.prepare_58(func_type=4, rsp_node=a[0], rsp_dir=a[1], ref_node=b[0],
                             ref_dir=b[1], data=s ** 2 * H[:, i, j], x=F, binary=1,
                             ordinate_spec_data_type=12, orddenom_spec_data_type=13,
                             abscissa_spec_data_type=18, **(labels if i == j == 0 else {}))
            for i, a in enumerate(dofs) for j, b in enumerate(dofs) if j >= i]
    pyuff.UFF(str(tmp_path / "s.uff")).write_sets(sets, mode="add")
    text = ('[structure]\nkind = "frf"\nfile = "s.uff"\ninterface = [0, 1, 2, 3, 4, 5]\n' +
            (f'quantity = "{declare}"\n' if declare else ""))
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ModelError, match=message) as error:
        load_structure(tmp_path / "s.toml")
    assert "\n" not in str(error.value)
    # SI labels and the right quantity read, and give the receptance coupling
    (tmp_path / "s.toml").write_text(text.replace(f'quantity = "{declare}"',
                                                  'quantity = "accelerance"'))
    for r in sets[:1]:
        r.update({"ordinate_axis_units_lab": "m/s^2/N", "orddenom_axis_units_lab": "N",
                  "abscissa_axis_units_lab": "Hz"})
    (tmp_path / "s.uff").unlink()
    pyuff.UFF(str(tmp_path / "s.uff")).write_sets(sets, mode="add")
    loaded = load_structure(tmp_path / "s.toml")
    assert np.allclose(loaded.receptance[:, :6, :6], H[:, :6, :6], rtol=1e-6, atol=0)


@pytest.mark.parametrize("kwargs, field", [
    ({"frequency_hz": [2.0, 1.0]}, "structure.frequency_hz"),
    ({"receptance": np.zeros((4, 8, 7))}, "structure.receptance"),
    ({"interface": [0, 1, 2, 3, 4]}, "structure.interface"),
    ({"interface": [0, 1, 2, 3, 4, 9]}, "structure.interface"),
    ({"outputs": {"x": 5}}, "structure.interface"),
])
def test_bad_frf_data_is_one_line(kwargs, field):
    from hexlin.structure import frf
    args = {"frequency_hz": [1.0, 2.0, 3.0, 4.0], "receptance": np.zeros((4, 8, 8)),
            "interface": list(range(6)), "outputs": {"x": 6}}
    args.update(kwargs)
    with pytest.raises(ModelError, match=f"^{field}: ") as error:
        frf(**args)
    assert "\n" not in str(error.value)


# --- the example panel ------------------------------------------------------------------

def test_example_panel_matrices_and_modes_agree_and_its_files_load(tmp_path):
    from hexlin.structure.examples import panel, panel_matrices, panel_modal, write_panel
    p = panel_matrices()
    w = np.linalg.eigvalsh(p["K"])
    assert w.min() > 0  # pinned corners: no rigid-body motion
    assert len(p["joints"]) == 6 and all(len(j) == 6 for j in p["joints"])
    iso = model("pin-pin")
    inputs = ["payload_wrench", "structure_force"]
    a = couple(iso, panel()).transfer_matrix(F, inputs=inputs).H
    b = couple(iso, panel_modal()).transfer_matrix(F, inputs=inputs).H
    assert (np.abs(a - b).max(axis=(1, 2)) / np.abs(a).max(axis=(1, 2))).max() < 1e-8
    errors = []
    for n in (10, 40):  # truncated modes: the error falls as modes are added
        c = couple(iso, panel_modal(n)).transfer_matrix(F[:3], inputs=inputs).H
        errors.append((np.abs(a[:3] - c).max(axis=(1, 2)) / np.abs(a[:3]).max(axis=(1, 2))).max())
    assert errors[1] < errors[0] < 0.2
    files = write_panel(tmp_path, n_modes=40)
    d = couple(iso, load_structure(files["matrices"])).transfer_matrix(F, inputs=inputs).H
    e = couple(iso, load_structure(files["modal"])).transfer_matrix(F[:3], inputs=inputs).H
    c = couple(iso, panel_modal(40, residual=True)).transfer_matrix(F[:3], inputs=inputs).H
    assert np.abs(d - a).max() < 1e-12 * np.abs(a).max()
    assert np.allclose(e, c, rtol=1e-10, atol=1e-14 * np.abs(c).max())
    bare = write_panel(tmp_path / "bare", n_modes=40, residual=False)
    assert load_structure(bare["modal"]).residual is None


@pytest.mark.parametrize("key", ["matrices", "per joint", "rigid free"])
def test_modal_and_solved_coupled_H_agree_on_a_long_grid(key):
    structure = {"matrices": panel, "per joint": flexible_base,
                 "rigid free": STRUCTURES["rigid free"]}[key]()
    system = couple(model("pin-pin"), structure)
    f = np.logspace(-1, 3, 200)
    spec = dict(inputs=["payload_wrench", "structure_force"],
                outputs=["base_wrench", "structure_acceleration", "payload_motion"])
    a = system.transfer_matrix(f, method="solve", **spec).H
    b = system.transfer_matrix(f, **spec).H  # auto: modal when well conditioned
    # pointwise, per output row: the partial fractions of outputs that roll off as 1/s^2
    # (payload motion at 1 kHz) cancel to ~1e-8 of their value
    assert (np.abs(a - b) / np.abs(a).max(axis=2, keepdims=True)).max() < 1e-6
    if key == "rigid free":  # rigid-body poles: no modal form, auto solves
        assert system._modal is None
        with pytest.raises(ModelError, match="^method: no modal form"):
            system.transfer_matrix(f, method="modal", **spec)
    else:
        assert system._modal is not None


def test_bode_cli_on_an_frf_structure(tmp_path, capsys):
    import json

    from hexlin.cli.bode import main

    p = panel()
    grid = np.logspace(0, 2, 200)
    np.savez(tmp_path / "panel_frf.npz", frequency_hz=grid, receptance=_receptance(p, grid)[0])
    path = tmp_path / "panel.toml"
    path.write_text('[structure]\nkind = "frf"\nfile = "panel_frf.npz"\n'
                    'interface = [0, 1, 2, 3, 4, 5]\noutputs = { instrument_z = 7 }\n')
    out = tmp_path / "out"
    assert main(["hexapod2", "--base", str(path), "--fmin", "1", "--fmax", "100", "--points",
                 "200", "--outputs", "structure_acceleration", "--out", str(out)]) == 0
    document = json.loads((out / "bode.json").read_text())
    assert document["structure"]["kind"] == "frf" and document["natural_frequencies_hz"] == []
    assert main(["hexapod2", "--base", str(path), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "structure.frequency_hz: the FRFs cover 1-100 Hz" in err
    assert not (tmp_path / "bad").exists()


# --- residual flexibility of truncated modes --------------------------------------------------

BAND = np.logspace(0, np.log10(150.0), 50)  # below the 10-mode set's highest mode (~300 Hz)


@functools.lru_cache(maxsize=None)
def _panel_reference(bc):
    from hexlin.structure.examples import panel
    return couple(model(bc), panel())


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_truncated_modes_plus_residual_error_is_reported_and_falls_as_modes_are_added(bc):
    """The worst relative error of the coupled H (base wrench, instrument acceleration, payload
    motion per payload wrench and instrument force) over 1-150 Hz against the panel's
    matrices: with the exact residual it falls monotonically as modes are added and is at
    least 10x below the truncated modes' alone; in the static limit the residual is exact."""
    from hexlin.structure import truncation_error
    from hexlin.structure.examples import panel, panel_modal
    iso = model(bc)
    spec = dict(inputs=["payload_wrench", "structure_force"],
                outputs=["base_wrench", "structure_acceleration", "payload_motion"])
    static = dict(inputs=spec["inputs"], outputs=["base_wrench", "structure_motion",
                                                  "payload_motion"])
    errors = {}
    exact = couple(iso, panel())
    reference = exact.transfer_matrix(BAND, **spec), exact.transfer_matrix([1e-7], **static)
    for n in (10, 20, 40):
        for residual in (False, True):
            structure = panel_modal(n, residual=residual)
            band = truncation_error(iso, structure, reference[0], BAND, **spec).max()
            limit = truncation_error(iso, structure, reference[1], [1e-7], **static).max()
            errors[n, residual] = band, limit
            print(f"{bc}: {n} modes{' + residual' if residual else ''}: worst relative error "
                  f"1-150 Hz {band:.2e}, static {limit:.2e}")
    with_r = [errors[n, True][0] for n in (10, 20, 40)]
    without = [errors[n, False][0] for n in (10, 20, 40)]
    assert with_r[0] > with_r[1] > with_r[2], with_r
    assert all(a <= b / 10 for a, b in zip(with_r, without)), (with_r, without)
    assert max(errors[n, True][1] for n in (10, 20, 40)) < 1e-10
    assert min(errors[n, False][1] for n in (10, 20, 40)) > 1e-2  # truncation alone: not


@pytest.mark.parametrize("bc", ["pin-slider", "pin-pin"])
def test_residual_coupling_is_reciprocal_and_its_accelerations_are_s2_times_motions(bc):
    from hexlin.structure.examples import panel_modal
    iso = model(bc)
    system = couple(iso, panel_modal(10, residual=True))
    inputs = ["payload_wrench", "structure_force"]
    H = space_payload(system.transfer_matrix(F, inputs=inputs,
                                             outputs=["payload_motion", "structure_motion"]).H,
                      iso)
    scale = np.abs(H).max(axis=(1, 2))[:, None, None]
    assert (np.abs(H - np.swapaxes(H, 1, 2)) / scale).max() < 1e-10
    # the residual's static term seen at the instrument is s^2 R f in its acceleration
    for motion, acceleration in (("structure_motion", "structure_acceleration"),
                                 ("payload_motion", "payload_acceleration")):
        x = system.transfer_matrix(F, inputs=inputs, outputs=motion).H
        a = system.transfer_matrix(F, inputs=inputs, outputs=acceleration).H
        s2 = (2j * np.pi * F)[:, None, None] ** 2
        assert np.abs(a - s2 * x).max() < 1e-12 * np.abs(a).max()


def test_residual_structure_couples_as_the_frfs_of_its_receptance():
    """Modes plus residual against the FRF structure of the same receptance over the rows,
    ``Phi diag(h) Phi^T + R``, formed here from the shapes (joints and outputs)."""
    from hexlin.structure import frf
    from hexlin.structure.examples import panel_modal
    modes = panel_modal(10, residual=True)
    Phi = np.vstack([modes.shapes["joints"], modes.shapes["outputs"]])
    w2, c = np.diag(modes.K), np.diag(modes.C)
    s = 2j * np.pi * F[:, None]
    H = np.einsum("im,fm,jm->fij", Phi, 1 / (s ** 2 + c * s + w2), Phi) + modes.residual
    no = len(modes.shapes["outputs"])
    ni = len(Phi) - no
    as_frf = frf(F, H, joints=[list(range(6 * i, 6 * i + 6)) for i in range(ni // 6)],
                 outputs={k: ni + i for k, i in modes.output_dofs.items()})
    inputs = ["payload_wrench", "structure_force"]
    for bc in ("pin-slider", "pin-pin"):
        for outputs in ("base_wrench", "structure_acceleration", "payload_motion"):
            a = couple(model(bc), modes).transfer_matrix(F, inputs=inputs, outputs=outputs).H
            b = couple(model(bc), as_frf).transfer_matrix(F, inputs=inputs, outputs=outputs).H
            assert (np.abs(a - b).max(axis=(1, 2)) / np.abs(b).max(axis=(1, 2))).max() < 1e-10


def test_residual_poles_are_the_descriptor_pencils_and_converge_to_the_matrices():
    """With a residual the coupled system is a descriptor system (massless attachment
    coordinates): its finite poles make the coupled dynamic matrix singular, the coupled
    natural frequencies below 150 Hz are 100x closer to the matrices' than without it, and
    the regular state space is refused with one line."""
    from hexlin.structure.examples import panel_modal
    iso = model("pin-slider")
    reference = _panel_reference("pin-slider").natural_frequencies()
    reference = reference[reference < 150.0]
    gaps = {}
    for residual in (False, True):
        system = couple(iso, panel_modal(20, residual=residual))
        fn = system.natural_frequencies()
        gaps[residual] = np.abs(fn[:len(reference)] / reference - 1).max()
    assert gaps[True] < gaps[False] / 100 and gaps[True] < 5e-3, gaps
    E, A = system._pencil
    for lam in system.poles()[::9]:
        sv = np.linalg.svd(lam * E - A, compute_uv=False)
        assert sv[-1] < 1e-12 * sv[0]
    assert np.all(system.damping_ratios() > 0)
    with pytest.raises(ModelError, match="^structure.residual: a modal structure with residual "
                                         "flexibility has no regular state space"):
        system.state_space()
    # the descriptor pencil's partial fractions (issue 25): the same H as the solve
    modal_H = system.transfer_matrix(F, method="modal").H
    solved = system.transfer_matrix(F, method="solve").H
    # (forced: auto takes it where the probes measure 1e-8; here 2e-8 at 400 Hz)
    assert (np.abs(modal_H - solved).max(axis=2) / np.abs(solved).max(axis=2)).max() < 1e-7


def test_complete_modes_with_zero_residual_and_a_residual_at_G():
    """A zero residual changes nothing (complete modes: the matrices' answer to 1e-8); at G
    (interface node) the residual of the truncated modes makes the static compliance exact."""
    from hexlin.structure import modal
    p = panel()
    w2, phi = scipy.linalg.eigh(p.K, p.M)
    rows = list(p.interface) + list(p.output_dofs.values())
    iso = model("pin-pin")
    full = couple(iso, matrices(p.M, p.K, modal_damping=0.02, interface=p.interface,
                                outputs=p.output_dofs))

    def as_modal(k, R):
        return modal(np.sqrt(w2[:k]) / (2 * np.pi), 0.02, interface=phi[p.interface, :k],
                     outputs=phi[list(p.output_dofs.values()), :k],
                     output_names=list(p.output_dofs), residual=R)
    spec = dict(inputs=["payload_wrench", "structure_force"],
                outputs=["base_wrench", "structure_motion", "payload_motion"])
    a = full.transfer_matrix(F, **spec).H
    b = couple(iso, as_modal(9, np.zeros((8, 8)))).transfer_matrix(F, **spec).H
    assert (np.abs(a - b).max(axis=(1, 2)) / np.abs(a).max(axis=(1, 2))).max() < 1e-8
    R = np.linalg.inv(p.K)[np.ix_(rows, rows)] - (phi[rows, :3] / w2[:3]) @ phi[rows, :3].T
    a0 = full.transfer_matrix([1e-7], **spec).H
    c0 = couple(iso, as_modal(3, R)).transfer_matrix([1e-7], **spec).H
    d0 = couple(iso, as_modal(3, None)).transfer_matrix([1e-7], **spec).H
    row = np.abs(a0).max(axis=2, keepdims=True)  # outputs differ in units
    assert (np.abs(c0 - a0) / row).max() < 1e-10
    assert (np.abs(d0 - a0) / row).max() > 1e-2


def test_residual_in_the_modal_npz(tmp_path):
    from hexlin.structure.examples import panel_modal
    m = panel_modal(12, residual=True)
    np.savez(tmp_path / "modes.npz", frequencies_hz=np.sqrt(np.diag(m.K)) / (2 * np.pi),
             joints=m.shapes["joints"].reshape(6, 6, -1), outputs=m.shapes["outputs"],
             residual=m.residual)
    (tmp_path / "modes.toml").write_text(
        '[structure]\nkind = "modal"\nfile = "modes.npz"\nmodal_damping = 0.01\n'
        'outputs = ["instrument_x", "instrument_y", "instrument_z"]\n')
    loaded = load_structure(tmp_path / "modes.toml")
    assert loaded.to_dict()["residual"] == "39 x 39"
    Ha = couple(model("pin-pin"), m).transfer_matrix(F, outputs="base_wrench").H
    Hb = couple(model("pin-pin"), loaded).transfer_matrix(F, outputs="base_wrench").H
    assert np.array_equal(Ha, Hb)
    bad = m.residual.copy()
    bad[0, 0] = -abs(bad).max()
    np.savez(tmp_path / "modes.npz", frequencies_hz=np.sqrt(np.diag(m.K)) / (2 * np.pi),
             joints=m.shapes["joints"].reshape(6, 6, -1), outputs=m.shapes["outputs"],
             residual=bad)
    with pytest.raises(ModelError, match="^structure.residual: must be positive semi-definite"):
        load_structure(tmp_path / "modes.toml")


@pytest.mark.parametrize("residual, message", [
    (np.array([[1.0, 2.0], [0.0, 1.0]]) * 1e-6, "must be symmetric; residual[0,1]"),
    (np.diag([1e-6, -1e-6]), "must be positive semi-definite (a static compliance); smallest "
                             "eigenvalue -1e-06"),
    (np.eye(3), "must be 8 x 8 (the interface or joint rows, then the output rows), got 3 x 3"),
    (np.full((8, 8), np.nan), "has non-finite entries"),
    ("R", "must be a matrix of numbers"),
])
def test_bad_residual_is_one_line(residual, message):
    from hexlin.structure import modal
    if residual is not None and np.shape(residual) == (2, 2):
        full = np.eye(8) * 1e-6
        full[:2, :2] = residual
        residual = full
    with pytest.raises(ModelError) as error:
        modal([1.0, 2.0], interface=np.ones((6, 2)), outputs=np.ones((2, 2)), residual=residual)
    text = str(error.value)
    assert "\n" not in text and text.startswith("structure.residual: " + message), text


# --- energy split of the coupled modes (issue 26 item 9) ---------------------------------

def _payload_share_on_rigid_ground(iso):
    """Kinetic share of the payload (mass and inertia at its CM) in each undamped mode of
    the isolator on rigid ground, sorted by frequency: from its own K, M."""
    w2, phi = scipy.linalg.eigh(iso.K, iso.M)
    p = iso.manipulator.payload
    S = np.zeros((6, iso.n))
    for j, c in enumerate(iso.coordinates):
        S[("x", "y", "z", "rx", "ry", "rz").index(c), j] = 1.0
    Mp = S.T @ scipy.linalg.block_diag(p.mass * np.eye(3), p.inertia_space) @ S
    return np.einsum("ij,ik,kj->j", phi, Mp, phi) / np.einsum("ij,ik,kj->j", phi, iso.M, phi)


@pytest.mark.parametrize("key", ["rigid mounted", "matrices", "per joint", "residual",
                                 "compliant joints"])
def test_mode_energy_shares_are_fractions_summing_to_one(key):
    from hexlin.description.joints import JointStiffness
    from hexlin.engines.constrained import linearize_compliant
    from hexlin.structure.examples import panel_modal
    structure = {"rigid mounted": STRUCTURES["rigid mounted"], "matrices": panel,
                 "per joint": flexible_base, "residual": lambda: panel_modal(10, residual=True),
                 "compliant joints": STRUCTURES["rigid mounted"]}[key]()
    iso = model("pin-slider")
    if key == "compliant joints":  # its base wrench rows are not symmetric as written
        iso = linearize_compliant(preset("hexapod2"), base_joint=JointStiffness(
            axial=140e3, shear=500.0, bending=83.0, torsion=1.83, shear_damping=0.3))
    system = couple(iso, structure)
    modes = system.modes()
    assert np.array_equal(modes.frequencies_hz, system.natural_frequencies())
    assert np.array_equal(modes.damping_ratios, system.damping_ratios())
    for kind in ("kinetic", "strain", "dissipation"):
        x = getattr(modes, kind)
        assert x.shape == (3, len(modes.frequencies_hz)) and modes.groups[0] == "payload"
        assert np.all((x >= 0) & (x <= 1)) and np.allclose(x.sum(axis=0), 1, atol=1e-12)
    # the payload is a rigid body: no strain, no dissipation; it moves in every mode
    assert np.all(modes.strain[0] == 0) and np.all(modes.dissipation[0] == 0)
    assert np.all(np.isnan(modes.group_damping_ratios[0]))
    # an energy identity, not a fit: phi^H (lam^2 M + lam C + K) phi = 0 with symmetric
    # M, C, K has real coefficients, so the pole's damping ratio is the strain-weighted
    # sum of each group's own damping ratio omega phi^H C_g phi / (2 phi^H K_g phi)
    # (the descriptor pencil of a residual and the shapes' pencil agree on the stiff kHz
    # poles only to QZ's accuracy there: 5.9e-7 in zeta with one BLAS thread, 1.7e-6
    # with two, on this machine: an absolute 1e-5 in zeta holds it with margin)
    estimate = np.nansum(modes.strain * modes.group_damping_ratios, axis=0)
    assert np.allclose(estimate, modes.damping_ratios, rtol=1e-6,
                       atol=1e-5 if key == "residual" else 0)


def test_mode_energy_of_the_isolators_own_modes_on_a_heavy_stiff_base():
    """A 1e6 kg base on a 1e14 N/m mount: the isolator's own modes keep their energy off
    the structure (< 1e-3) and the payload's kinetic share of the rigid-ground modes
    (Hexapod 2 pin-slider: 63-84 %, the strut pieces the rest)."""
    iso = model("pin-slider")
    base = rigid(1e6, [1e5, 1e5, 1e5], CM, stiffness=[1e14] * 6, damping=[0.0] * 6)
    modes = couple(iso, base).modes()
    own = slice(0, iso.n)
    assert modes.kinetic[2, own].max() < 1e-3 and modes.strain[2, own].max() < 1e-3
    rigid_ground = _payload_share_on_rigid_ground(iso)
    assert np.all(rigid_ground > 0.6)  # the payload dominates the low modes
    assert np.allclose(modes.kinetic[0, own], rigid_ground, atol=1e-3)
    assert np.allclose(modes.strain[1, own], 1.0, atol=1e-3)  # the struts' springs
    # the mount's own modes (> 1 kHz): the structure's energy, not the isolator's
    assert np.all(modes.frequencies_hz[iso.n:] > 1e3)
    assert modes.kinetic[2, iso.n:].min() > 1 - 1e-3


@pytest.mark.slow
def test_mode_energy_with_stiffness_proportional_damping_gives_the_damping_ratios():
    """Struts with c / k = beta_l (Hexapod 2: 7.2 / 5000) on the example panel with
    C = beta_s K: each group's damping ratio is beta_g omega / 2, so every coupled pole
    has zeta = omega / 2 (strain_links beta_l + strain_structure beta_s), from the
    strain shares alone."""
    from hexlin.structure.examples import panel_matrices
    iso = model("pin-slider")
    strut = iso.manipulator.links[0].strut
    assert {(x.strut.k, x.strut.c) for x in iso.manipulator.links} == {(strut.k, strut.c)}
    p, beta_s = panel_matrices(), 2e-5
    modes = couple(iso, matrices(p["M"], p["K"], rayleigh=[0.0, beta_s],
                                 joints=p["joints"])).modes()
    w = 2 * np.pi * modes.frequencies_hz
    zeta = w / 2 * (modes.strain[1] * strut.c / strut.k + modes.strain[2] * beta_s)
    assert np.allclose(zeta, modes.damping_ratios, rtol=1e-6, atol=0)
    # the two groups differ by 72 times, so the shares matter: links only would be off
    assert np.abs(w / 2 * strut.c / strut.k / modes.damping_ratios - 1).max() > 1


@pytest.mark.slow
def test_mode_energy_explains_the_low_damping_on_the_example_panel():
    """Hexapod 2 (pin-slider) on the example panel (1 % modal damping): the coupled modes
    damped below 0.3 % (132-213 Hz) are the strut pieces swinging on the panel's local
    flexibility: kinetic energy mostly in the links (> 75 %), strain in the structure
    (> 99.5 %). The panel strains there quasi-statically in its modes far above the
    coupled frequency, and modal damping zeta_r = 1 % at omega_r damps that strain by
    only zeta omega / omega_r: the structure's own damping ratio in those modes is
    0.10-0.24 %. Modes below 1 kHz whose energy is the structure's (kinetic > 90 %) strain
    it in its modes near their frequency and keep 0.87-0.98 %."""
    from hexlin.structure.examples import panel, panel_matrices
    system = couple(model("pin-slider"), panel())
    modes = system.modes()
    f, zeta = modes.frequencies_hz, modes.damping_ratios
    low = zeta < 3e-3
    assert low.sum() >= 7 and np.all((f[low] > 130) & (f[low] < 215))
    assert modes.kinetic[1, low].min() > 0.75
    assert modes.strain[2, low].min() > 0.995
    zeta_s = modes.group_damping_ratios[2]
    assert np.all(zeta_s[low] < 2.5e-3)
    # independently, from the panel's own modes: the structure part of each shape as
    # modal coordinates eta_r; for modal damping, zeta_s = zeta omega / omega_eff with
    # omega_eff = sum w_r^2 |eta_r|^2 / sum w_r |eta_r|^2 the strain-weighted mode
    p = panel_matrices()
    w2, Phi = scipy.linalg.eigh(p["K"], p["M"])
    wr = np.sqrt(w2)
    eta = Phi.T @ p["M"] @ modes.vectors[system.model.n:]
    a = np.abs(eta) ** 2
    w_eff = (wr[:, None] ** 2 * a).sum(0) / (wr[:, None] * a).sum(0)
    w = 2 * np.pi * f
    assert np.allclose(zeta_s, 0.01 * w / w_eff, rtol=1e-6)
    assert np.all(w_eff[low] > 2.5 * w[low])  # strain in modes well above
    structural = (modes.kinetic[2] > 0.9) & (f < 1e3)  # the band; above, the joint
    assert structural.sum() >= 10                        # nodes' own stiff modes
    assert np.all((zeta[structural] > 0.0085) & (zeta[structural] < 0.01))
    # and the link strain in the low modes is too small to add the struts' damping
    assert np.all(modes.strain[1, low] * modes.group_damping_ratios[1, low] < 1e-3)


@pytest.mark.parametrize("joints", [False, True], ids=["rigid at G", "flexible per joint"])
def test_mode_energy_of_a_free_structure_leaves_its_rigid_body_modes_out(joints):
    iso = model("pin-slider")
    if joints:  # flexible_base's stiffness made free-free: K projected off rigid motions
        from hexlin.structure.ports import joint_maps
        J = joint_maps(iso)["J"]
        R = np.zeros((39, 6))
        R[:36] = J.reshape(36, 6)
        R[36:] = transport(np.array([0.1, 0.2, 0.0]) - iso.manipulator.reference_point)[:3]
        P = np.eye(39) - R @ np.linalg.solve(R.T @ R, R.T)
        b = flexible_base()
        structure = matrices(b.M, P @ b.K @ P, rayleigh=[0.0, 1e-4], joints=b.joints)
    else:
        structure = rigid(30.0, [1.0, 1.3, 2.0], CM)
    system = couple(iso, structure)
    assert system.structure.rigid_body_modes == 6
    modes = system.modes()
    f = system.natural_frequencies()
    assert np.array_equal(modes.frequencies_hz, f) and f.min() > 1.0
    assert len(f) == iso.n + structure.n - 6 and modes.vectors.shape == (iso.n + structure.n,
                                                                          len(f))
    assert np.all(np.isfinite(modes.kinetic)) and np.allclose(modes.kinetic.sum(0), 1)
    # the payload moves against the structure in every mode: both take kinetic energy
    if not joints:
        assert modes.kinetic[0].min() > 0.01 and modes.kinetic[2].min() > 0.01
    estimate = np.nansum(modes.strain * modes.group_damping_ratios, axis=0)
    assert np.allclose(estimate, modes.damping_ratios, rtol=1e-6, atol=0)


def test_mode_energy_needs_poles():
    from hexlin.structure import frf
    p = panel()
    grid = np.linspace(1.0, 50.0, 5)
    H = np.linalg.inv(p.K - (2 * np.pi * grid[:, None, None]) ** 2 * p.M + 0j)
    with pytest.raises(ModelError, match="no modes"):
        couple(model("pin-slider"), frf(grid, H, interface=list(range(6)))).modes()


@pytest.mark.slow
def test_bode_cli_on_a_structure_prints_and_writes_the_mode_energy(tmp_path, capsys):
    import json

    from hexlin.cli.bode import main

    path = tmp_path / "panel.toml"
    path.write_text(RIGID_TOML + MOUNT)
    out = tmp_path / "out"
    assert main(["hexapod2", "--base", str(path), "--points", "5", "--bc", "both",
                 "--out", str(out)]) == 0
    document = json.loads((out / "bode.json").read_text())
    modes = couple(model("pin-slider"), load_structure(path)).modes()
    energy = document["mode_energy"]
    assert energy["groups"] == ["payload", "links", "structure"]
    assert np.allclose(energy["frequencies_hz"], document["natural_frequencies_hz"])
    for kind in ("kinetic", "strain", "dissipation"):
        for i, g in enumerate(energy["groups"]):
            assert np.allclose(energy[kind][g], getattr(modes, kind)[i], atol=1e-12)
    assert energy["group_damping_ratios"]["payload"] == [None] * len(modes.frequencies_hz)
    pin_pin = document["alternatives"]["pin-pin"]["mode_energy"]
    assert np.allclose(np.sum([pin_pin["kinetic"][g] for g in energy["groups"]], axis=0), 1)
    text = capsys.readouterr().out
    assert "KE links" in text and "SE struct" in text
    row = next(line for line in text.splitlines() if line.split()[:1] == ["1"])
    assert float(row.split()[3]) == pytest.approx(100 * modes.kinetic[0, 0], abs=0.05)


def test_descriptor_poles_do_not_depend_on_the_last_bits_of_the_model():
    """The finite poles of the descriptor pencil (a residual) are counted from its
    structure: a one-ulp change of every strut direction gives the same poles, where a
    threshold on their size let QZ's estimates of infinite eigenvalues in or out. The
    values agree to the accuracy of QZ on the balanced pencil (6e-10 here; unbalanced,
    its kHz attachment poles set the scale and a close pair moved by 5e-8)."""
    import dataclasses

    from hexlin.structure.examples import panel_modal

    structure = panel_modal(20, residual=True)
    base = preset("hexapod2")
    nudged = dataclasses.replace(base, links=tuple(
        dataclasses.replace(link, direction=np.nextafter(link.direction, 0.0))
        for link in base.links))
    a, b = (couple(linearize(m), structure) for m in (base, nudged))
    assert len(a.poles()) == len(b.poles())
    np.testing.assert_allclose(a.natural_frequencies(), b.natural_frequencies(), rtol=1e-8)
    np.testing.assert_allclose(a.damping_ratios(), b.damping_ratios(), rtol=1e-6)
    assert np.all(a.damping_ratios() > 0) and np.all(b.damping_ratios() > 0)
