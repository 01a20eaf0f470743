"""AMD on the PS (eq. 3.15-3.19) and the imitated system (eq. 4.23-4.25)."""
import numpy as np
import pytest

from ds_controller.hydraulic import HydraulicGains
from ds_controller.vs import VirtualSubsystem
from ds_sim.amd_ps import (PSParams, amd_ps_linear, amd_ps_locked, imitated_system,
                           imitated_two_dof)
from ds_sim.params import ParameterError


def test_locked_fundamental_frequency(amd, ps):
    """Section 3.3.4: sqrt(K_H / (M_t + m_PS)) / 2 pi = 3.94 Hz."""
    f = np.sort(np.abs(amd_ps_locked(ps, amd).poles())) / (2 * np.pi)
    assert f[0] == pytest.approx(3.94, abs=0.01)
    # the rocking/vertical modes of section 3.3.2 sit at 40-55 Hz
    assert 35 < f[2] < 60 and 35 < f[4] < 60


def test_locked_is_rigid_translation_at_low_frequency(amd, ps):
    H = amd_ps_locked(ps, amd)
    g = np.squeeze(H(2j * np.pi * 0.05))
    np.testing.assert_allclose(g.real[:, 0], [1.0, 1.0], rtol=1e-3)


def test_amd_ps_reduces_to_amd_on_rigid_base_when_ps_is_stiff(amd):
    """With a very stiff, massive PS the proof mass sees a rigid base: u -> lvdt equals eq. 3.14."""
    from ds_sim.amd import amd_linear
    stiff = PSParams(mass=1e9, horizontal_stiffness=1e15, vertical_stiffness_1=1e15,
                     vertical_stiffness_2=1e15, inertia=1e9)
    g = HydraulicGains.from_knobs(1, 0)
    s = 2j * np.pi * np.array([1.0, 10.0, 27.0, 60.0])
    a = amd_ps_linear(amd, stiff, g)
    b = amd_linear(amd, g)
    for out in ('lvdt', 'delta_p', 'amd_accel'):
        ha = np.squeeze(a[a.output_labels.index(out), 0](s))
        hb = np.squeeze(b[b.output_labels.index(out), 0](s))
        np.testing.assert_allclose(ha, hb, rtol=1e-4)


def test_amd_ps_static_command_leaves_ps_at_rest(amd, ps):
    """A constant program command moves the proof mass but leaves the PS at rest: the PS
    acceleration from u vanishes at DC; the closed loop is stable."""
    sys = amd_ps_linear(amd, ps, HydraulicGains.from_knobs(1, 9))
    h = np.squeeze(sys(2j * np.pi * 1e-4))
    iu = sys.input_labels.index('u')
    assert abs(h[sys.output_labels.index('ps_accel'), iu]) < 1e-3
    assert sys.poles().real.max() < 0


def test_imitated_two_dof_matches_eq_4_25_by_hand(amd, ps):
    vs = VirtualSubsystem.one_dof(5.0, 0.05, amd.proof_mass)
    m, c, k = vs.M[0, 0], vs.C[0, 0], vs.K[0, 0]
    M = np.array([[m, m], [m, m + ps.mass]])
    C = np.diag([c, ps.horizontal_damping])
    K = np.diag([k, ps.horizontal_stiffness])
    r = -np.array([m, m + ps.mass])
    H = imitated_two_dof(vs, ps)
    for f in (0.7, 3.4, 5.0, 7.1, 30.0):
        s = 2j * np.pi * f
        q = np.linalg.solve(M * s ** 2 + C * s + K, r)
        assert np.squeeze(H[0, 0](s)) == pytest.approx(q[1] * s ** 2 + 1.0, rel=1e-9)


def test_imitated_with_rotation_close_to_two_dof_below_rocking(amd, ps):
    vs = VirtualSubsystem.one_dof(7.0, 0.05, amd.proof_mass)
    full = imitated_system(vs.M[0, 0], vs.C[0, 0], vs.K[0, 0], ps)
    two = imitated_two_dof(vs, ps)
    s = 2j * np.pi * np.linspace(0.5, 20, 60)
    a, b = np.squeeze(full(s)), np.squeeze(two[0, 0](s))
    # rocking lowers the modes by ~0.1 %, which shows at the sharp peaks as a few percent
    assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < 0.05
    f_full = np.sort(np.abs(full.poles()))[::2][:2] / (2 * np.pi)
    f_two = np.sort(np.abs(two.poles()))[::2] / (2 * np.pi)
    np.testing.assert_allclose(f_full, f_two, rtol=5e-3)


def test_bad_ps_parameters_refused(ps):
    with pytest.raises(ParameterError, match='mass'):
        ps.replace(mass=-3.0)
    with pytest.raises(ParameterError, match='horizontal_damping'):
        ps.replace(horizontal_damping=-1.0)
    assert PSParams.from_yaml() == PSParams.paper()
