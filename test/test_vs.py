"""Virtual subsystems (section 4.2.1, 4.4.2)."""
import numpy as np
import pytest

from ds_controller.vs import VirtualSubsystem, vs_from_config
from ds_sim.params import ParameterError


def test_one_dof_dc_gain_and_peak(amd):
    vs = VirtualSubsystem.one_dof(5.0, 0.05, amd.proof_mass)
    assert vs.natural_frequencies() == pytest.approx([5.0])
    H = vs.ss()
    assert np.squeeze(H(1e-8j)).real == pytest.approx(-amd.proof_mass, rel=1e-9)
    # peak of |H| near the natural frequency ~ m * sqrt(1 + 4 zeta^2) / (2 zeta)
    f = np.linspace(4.5, 5.5, 2001)
    peak = np.max(np.abs(np.squeeze(H(2j * np.pi * f))))
    assert peak == pytest.approx(amd.proof_mass * np.sqrt(1 + 4 * 0.05 ** 2) / 0.1, rel=2e-3)


def test_two_dof_realistic_modes():
    """Section 4.4.2.1: frequencies 0.618 f and 1.618 f."""
    vs = VirtualSubsystem.two_dof_realistic(10.0, 0.05, 688.25)
    np.testing.assert_allclose(vs.natural_frequencies(), [6.180, 16.180], rtol=1e-3)


def test_two_dof_exaggerated_modes():
    """Section 4.4.2.2: frequencies 0.874 f and 2.288 f."""
    vs = VirtualSubsystem.two_dof_exaggerated(5.0, 0.05, 688.25)
    np.testing.assert_allclose(vs.natural_frequencies(), [4.37, 11.44], rtol=2e-3)


def test_base_force_equals_total_inertia_force():
    """F = -sum m_i (chi_i'' + w) for any shear building (Newton on the whole VS)."""
    M = np.diag([300.0, 200.0, 100.0])
    K = np.array([[3e6, -1e6, 0], [-1e6, 2e6, -1e6], [0, -1e6, 1e6]])
    C = 1e-3 * K + 0.5 * M
    vs = VirtualSubsystem.shear_building(M, C, K)
    s = 2j * np.pi * np.array([0.3, 3.0, 30.0])
    F = np.squeeze(vs.ss()(s))
    chi = np.array([np.linalg.solve(M * x ** 2 + C * x + K, -M @ np.ones(3)) for x in s])
    inertia = -np.array([M @ (c * x ** 2 + 1.0) for c, x in zip(chi, s)]).sum(axis=1)
    np.testing.assert_allclose(F, inertia, rtol=1e-9)


@pytest.mark.parametrize('call,name', [
    (lambda: VirtualSubsystem.one_dof(-5, 0.05, 100), 'f_hz'),
    (lambda: VirtualSubsystem.one_dof(5, -0.05, 100), 'zeta'),
    (lambda: VirtualSubsystem.one_dof(5, 0.05, 0.0), 'mass'),
    (lambda: VirtualSubsystem.from_mck(100, 10, float('nan')), "'k'"),
    (lambda: VirtualSubsystem.from_mck(-1, 10, 1e5), "'m'"),
    (lambda: VirtualSubsystem.two_dof(1, 1, 1e4, 1e4, -1, 0), 'c1'),
    (lambda: VirtualSubsystem.shear_building([[1.0]], [[0.0]], [[-1e4]]), "'K'"),
    (lambda: VirtualSubsystem.shear_building([[1.0, 0], [0, 1.0]], [[1.0, 0.5], [0, 1.0]],
                                             [[2e4, -1e4], [-1e4, 1e4]]), "'C'"),
])
def test_bad_vs_is_refused_by_name(call, name):
    with pytest.raises(ParameterError, match=name):
        call()


def test_undamped_vs_is_refused_as_not_stable():
    with pytest.raises(ParameterError, match='stable'):
        VirtualSubsystem.one_dof(5.0, 0.0, 100.0)


def test_vs_from_config(amd):
    vs = vs_from_config({'type': 'one_dof', 'f_hz': 7.0, 'zeta': 0.05}, amd.proof_mass)
    assert vs.M[0, 0] == amd.proof_mass and vs.natural_frequencies() == pytest.approx([7.0])
    with pytest.raises(ParameterError, match='vs.type'):
        vs_from_config({'type': 'tower'}, 1.0)
    with pytest.raises(ParameterError, match='vs.f'):
        vs_from_config({'type': 'one_dof', 'f': 5.0, 'zeta': 0.05}, 1.0)
    with pytest.raises(ParameterError, match='vs.zeta'):
        vs_from_config({'type': 'one_dof', 'f_hz': 5.0}, 1.0)


def test_shear_building_from_flat_matrices_as_ros_parameters_give_them():
    flat = {'type': 'shear_building', 'M': [300.0, 0.0, 0.0, 200.0],
            'C': [800.0, -300.0, -300.0, 300.0], 'K': [3e6, -1e6, -1e6, 1e6]}
    vs = vs_from_config(flat, 1.0)
    nested = VirtualSubsystem.shear_building([[300.0, 0.0], [0.0, 200.0]],
                                             [[800.0, -300.0], [-300.0, 300.0]],
                                             [[3e6, -1e6], [-1e6, 1e6]])
    np.testing.assert_array_equal(vs.K, nested.K)
    with pytest.raises(ParameterError, match='vs.M'):
        vs_from_config({**flat, 'M': [1.0, 2.0, 3.0]}, 1.0)
