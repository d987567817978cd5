"""The coupled system as a :class:`hexlin.engines.system.LinearSystem` (issue 21, item 1):
its default plant, its limits, its realisations against each other, and the isolator on
a structure so stiff and heavy that it is rigid ground to within its compliance."""

import numpy as np
import pytest

from hexlin.description.geometry import preset
from hexlin.engines import linearize
from hexlin.engines.coupled import CoupledSystem
from hexlin.engines.system import LinearSystem
from hexlin.errors import ModelError
from hexlin.results import FrequencyResponse
from hexlin.structure import couple, rigid
from hexlin.structure.examples import panel_modal

F = np.logspace(0.0, 3.0, 40)
CM = [0.0, 0.0, -0.3]


@pytest.fixture(scope="module")
def iso():
    return linearize(preset("hexapod2"))


def mount(stiffness, mass=1e3):
    """A rigid body of ``mass`` on six springs ``stiffness`` (N/m, N m/rad), lightly damped."""
    return rigid(mass, np.array([1.0, 1.2, 1.5]) * mass / 10, CM, stiffness=[stiffness] * 6,
                 damping=[1e-6 * stiffness] * 6)


def test_a_coupled_system_is_a_linear_system_with_its_default_plant(iso):
    system = couple(iso, rigid(50.0, [2.0, 2.0, 3.0], CM),
                    outputs=["base_wrench", "structure_acceleration"])
    assert isinstance(system, LinearSystem)
    T = system.transfer_matrix(F)
    assert isinstance(T, FrequencyResponse)
    assert T.inputs == system.inputs and T.outputs == system.outputs
    assert system.output_groups == (6, 6)
    explicit = system.transfer_matrix(F, inputs="payload_wrench",
                                      outputs=["base_wrench", "structure_acceleration"])
    np.testing.assert_array_equal(T.H, explicit.H)
    # on a structure without rigid-body motions the interface's damping ratios (from the
    # poles) are the system's own (a free one's double poles at zero are left out there)
    mounted = couple(iso, mount(1e7, mass=200.0))
    np.testing.assert_allclose(LinearSystem.damping_ratios(mounted), mounted.damping_ratios(),
                               rtol=1e-12)
    modes = system.pole_modes()
    np.testing.assert_allclose(modes.frequencies_hz, np.sort(system.natural_frequencies()),
                               rtol=1e-12)


def test_natural_frequencies_are_the_pole_moduli(iso):
    system = couple(iso, mount(1e9))
    p = system.poles()
    osc = p[2 * system.structure.rigid_body_modes:]
    osc = osc[osc.imag > 0]
    np.testing.assert_array_equal(system.natural_frequencies(),
                                  np.abs(osc[np.argsort(np.abs(osc), kind="stable")])
                                  / (2 * np.pi))


def test_the_high_frequency_limit_is_H_far_above_the_poles(iso):
    """Far above the poles H tends to its exact limit at least as ``1 / f`` (the first term
    of the expansion at infinity): ten times the frequency, a tenth of the remainder."""
    system = couple(iso, mount(1e7, mass=200.0),
                    outputs=["base_wrench", "structure_acceleration"])
    limit = system.high_frequency_limit()
    assert np.abs(system.poles()).max() / (2 * np.pi) < 1e5
    H1, H2 = system.transfer_matrix([1e7, 1e8], method="solve").H
    floor = 1e-12 * np.abs(limit).max()
    assert np.all(np.abs(H2 - limit) <= 0.11 * np.abs(H1 - limit) + floor)
    assert np.abs(limit[6:]).min(initial=np.inf) >= 0 and np.abs(limit[6:]).max() > 0


def test_state_space_matrices_are_a_balanced_realisation_of_the_same_H(iso):
    system = couple(iso, mount(1e7, mass=200.0),
                    outputs=["base_wrench", "structure_acceleration"])
    A, B, C, D = system.state_space_matrices()
    ss = system.state_space()
    assert not np.allclose(A, ss.A)  # scaled states
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)),
                               np.sort_complex(np.linalg.eigvals(ss.A)), rtol=1e-9)
    s = 2j * np.pi * F[::8]
    H = np.stack([C @ np.linalg.solve(x * np.eye(len(A)) - A, B) + D for x in s])
    expected = system.transfer_matrix(F[::8], method="solve").H
    scale = np.abs(expected).max(axis=2, keepdims=True)
    assert np.all(np.abs(H - expected) <= 1e-9 * scale)
    # no regular state space with a residual flexibility: None, and H is still exact
    assert couple(iso, panel_modal(10, residual=True)).state_space_matrices() is None


@pytest.mark.parametrize("stiffness", [1e12, 1e14])
def test_on_a_stiff_heavy_structure_H_is_the_rigid_ground_one_within_its_compliance(
        iso, stiffness):
    """The base wrench per payload wrench on a 1e3 kg body on springs ``k``: the rigid-ground
    H to first order in the structure's compliance, ``|H - H0| <~ |H_bz| / |Z_s| |H0|``
    with ``H_bz`` the isolator's base dynamic stiffness and ``Z_s = k - omega^2 m`` the
    structure's (its smallest singular value); and more than round-off apart."""
    structure = mount(stiffness)
    H0 = iso.transfer_matrix(F).H
    H = couple(iso, structure).transfer_matrix(F, outputs="base_wrench", method="solve").H
    Hbz = iso.transfer_matrix(F, inputs="base_motion", outputs="base_wrench").H
    s = (2j * np.pi * F)[:, None, None]
    T = structure.interface_map(iso.manipulator.reference_point)
    Zs = T.T @ (s ** 2 * structure.M + s * structure.C + structure.K) @ T
    ratio = np.linalg.norm(Hbz, 2, axis=(1, 2)) / np.linalg.svd(Zs, compute_uv=False)[:, -1]
    error = np.abs(H - H0).max(axis=(1, 2)) / np.abs(H0).max(axis=(1, 2))
    assert ratio.max() < 1e-3
    assert np.all(error <= 3 * ratio / (1 - ratio)), (error / ratio).max()
    assert error.max() > 1e-2 * ratio.max()  # the compliance is felt, not round-off


def test_frf_structure_beyond_its_grid_is_refused_or_zero(iso):
    from hexlin.structure import frf

    fs = np.logspace(0.5, 2.5, 60)
    structure = rigid(50.0, [2.0, 2.0, 3.0], CM, stiffness=[1e6] * 6, damping=[10.0] * 6)
    s = (2j * np.pi * fs)[:, None, None]
    H = np.linalg.inv(s ** 2 * structure.M + s * structure.C + structure.K)
    measured = frf(fs, H, interface=list(range(6)))
    f = np.array([1.0, 10.0, 100.0, 1000.0])
    with pytest.raises(ModelError):
        couple(iso, measured).transfer_matrix(f, outputs="base_wrench")
    zero = couple(iso, measured, outputs="base_wrench", beyond_frf="zero").transfer_matrix(f)
    inside = couple(iso, measured).transfer_matrix(f[1:3], outputs="base_wrench")
    assert np.all(zero.H[[0, 3]] == 0)
    np.testing.assert_array_equal(zero.H[1:3], inside.H)


def test_the_coupled_system_takes_a_linear_model_and_a_loaded_structure(iso, tmp_path):
    structure = rigid(50.0, [2.0, 2.0, 3.0], CM)
    with pytest.raises(ModelError, match="^model: must be a LinearModel"):
        CoupledSystem(iso.manipulator, structure)
    with pytest.raises(ModelError, match="^model: couple the physical base moment"):
        CoupledSystem(linearize(preset("hexapod2"), joint_moments=False), structure)
    with pytest.raises(ModelError, match="^structure: a loaded structure"):
        CoupledSystem(iso, tmp_path / "base.toml")
    with pytest.raises(ModelError, match="^beyond_frf: must be error or zero"):
        CoupledSystem(iso, structure, beyond_frf="clip")
