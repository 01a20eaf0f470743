"""The multi-axis AMD of eq. 4.22 and its DS controller (eq. 4.19 with a matrix CAB), fixed per
channel (issue 16)."""
import math

import control
import numpy as np
import pytest

from ds_controller.design import design_controller, response
from ds_controller.hydraulic import HydraulicGains
from ds_controller.multi_axis import amd_multi_axis, design_multi_axis, vs_axes
from ds_controller.vs import VirtualSubsystem
from ds_sim.amd import amd_linear
from ds_sim.params import ParameterError

S = 2j * math.pi * np.geomspace(0.2, 200, 60)
Z = np.exp(S / 1024.0)


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_one_axis_is_the_siso_amd(amd, knob_gains):
    one = amd_multi_axis([amd], [knob_gains], [[1.0]], [[amd.proof_mass]])
    ref = amd_linear(amd, knob_gains)
    iy = ref.output_labels.index('force')
    for j, name in enumerate(('u', 'w')):
        siso = ref[iy, ref.input_labels.index(name)]
        assert _rel(response(one[0, j], S), response(siso, S)) < 1e-12
    stroke = ref[ref.output_labels.index('lvdt'), 0]
    assert _rel(response(one[one.output_labels.index('stroke0'), 0], S),
                response(stroke, S)) < 1e-12


def _two_axes(amd):
    """Axis 0: the paper's AMD, knobs (1, 0), M_t; axis 1: another actuator (22 Hz, flow gain
    -20 %), knobs (2, 5), on 0.8 M_t. Returns the actuators, gains and the same axis 1 as a
    SISO AMD (its oil column 2 kappa / x_m and damping coefficient unchanged on 0.8 M_t)."""
    second = amd.replace(oil_column_frequency=22.0, flow_gain=0.8 * amd.flow_gain)
    gains = [HydraulicGains.from_knobs(1, 0), HydraulicGains.from_knobs(2, 5)]
    on_its_mass = second.replace(proof_mass=0.8 * amd.proof_mass,
                                 oil_column_frequency=22.0 / math.sqrt(0.8),
                                 oil_column_damping=second.oil_column_damping * math.sqrt(0.8))
    return [amd, second], gains, on_its_mass


@pytest.mark.parametrize('integrators', ['residue', 'paper'])
def test_two_decoupled_axes_give_the_two_siso_designs(amd, integrators):
    actuators, gains, axis1 = _two_axes(amd)
    mass = np.diag([amd.proof_mass, 0.8 * amd.proof_mass])
    vs = [VirtualSubsystem.one_dof(5, 0.05, amd.proof_mass),
          VirtualSubsystem.one_dof(12, 0.03, 0.7 * amd.proof_mass)]      # m != M_t on axis 1
    d = design_multi_axis(amd_multi_axis(actuators, gains, np.eye(2), mass), vs_axes(*vs),
                          integrators=integrators)
    assert set(d.channels) == {(0, 0), (1, 1)}                 # the coupling channels are zero
    for i, model in enumerate((amd_linear(amd, gains[0]), amd_linear(axis1, gains[1]))):
        siso = design_controller(model, vs[i], method='ss', integrators=integrators)
        assert _rel(response(d.raw[i, i], S), response(siso.raw, S)) < 1e-7
        assert _rel(response(d.channels[(i, i)], S), response(siso.continuous, S)) < 1e-7
        assert _rel(response(d.discrete[i, i], Z), response(siso.discrete, Z)) < 1e-7
        assert f'fix: {integrators}' in d.describe()
    for i, j in ((0, 1), (1, 0)):
        assert np.max(np.abs(response(d.discrete[i, j], Z))) == 0.0


@pytest.mark.parametrize('mass_ratio', [1.0, 0.8])
def test_one_axis_without_servovalve_gives_the_siso_design(amd, knob_gains, mass_ratio):
    """Eq. 3.13 (no servovalve): CB != 0, the controller of eq. 4.16, whose AMD block has a
    triple eigenvalue at 0; with m = M_t no integrator remains."""
    vs = VirtualSubsystem.one_dof(5, 0.05, mass_ratio * amd.proof_mass)
    one = amd_multi_axis([amd], [knob_gains], [[1.0]], [[amd.proof_mass]], servovalve=False)
    d = design_multi_axis(one, vs_axes(vs))
    assert '4.16' in d.case
    siso = design_controller(amd_linear(amd, knob_gains, servovalve=False), vs, method='ss')
    assert _rel(response(d.discrete[0, 0], Z), response(siso.discrete, Z)) < 1e-5


def test_actuators_at_45_degrees_on_an_isotropic_mass_give_the_siso_designs(amd, knob_gains):
    """Two identical actuators along (1, 1) and (1, -1), mass M_t in both directions: the AMD
    is isotropic, H_Fu = h I in x, y, so the controller is diagonal and each axis's channel
    is its SISO design, though no actuator is along an axis."""
    T = np.array([[1.0, 1.0], [1.0, -1.0]]) / math.sqrt(2)
    model = amd_multi_axis([amd, amd], [knob_gains] * 2, T, amd.proof_mass * np.eye(2))
    vs = [VirtualSubsystem.one_dof(4, 0.05, 1.2 * amd.proof_mass),
          VirtualSubsystem.one_dof(9, 0.02, amd.proof_mass)]
    d = design_multi_axis(model, vs_axes(*vs))
    for i in range(2):
        siso = design_controller(amd_linear(amd, knob_gains), vs[i], method='ss')
        assert _rel(response(d.discrete[i, i], Z), response(siso.discrete, Z)) < 1e-6
        scale = np.max(np.abs(response(siso.discrete, Z)))
        assert np.max(np.abs(response(d.discrete[i, 1 - i], Z))) < 1e-6 * scale


def test_coupled_raw_controller_is_eq_4_19_in_matrix_form(amd):
    """Two different actuators at 30 and 100 degrees on a mass with a coupling term: before
    fix, H_uw = H_Fu^-1 (H_Fw^VS - H_Fw - (C_bar E_bar - C E)/(s + alpha)) at every
    frequency, the matrix form of the SISO identity (`state_space_controller`)."""
    actuators, gains, _ = _two_axes(amd)
    angles = np.radians([30.0, 100.0])
    T = np.column_stack([np.cos(angles), np.sin(angles)])
    mass = amd.proof_mass * np.array([[1.0, 0.1], [0.1, 0.9]])
    model = amd_multi_axis(actuators, gains, T, mass)
    vs = vs_axes(VirtualSubsystem.one_dof(5, 0.05, amd.proof_mass),
                 VirtualSubsystem.one_dof(8, 0.05, amd.proof_mass))
    d = design_multi_axis(model, vs)
    assert len(d.channels) == 4
    alpha = 2 * math.pi * 1000.0
    H_Fu, H_Fw, H_vs = (np.array([[response(sys[i, j], S) for j in range(2)] for i in range(2)])
                        for sys in (model[:2, :2], model[:2, 2:], vs))
    mismatch = vs.C @ vs.B - model.C[:2] @ model.B[:, 2:]
    H_uw = np.array([[response(d.raw[i, j], S) for j in range(2)] for i in range(2)])
    for k, s in enumerate(S):
        expected = np.linalg.solve(H_Fu[:, :, k], H_vs[:, :, k] - H_Fw[:, :, k]
                                   - mismatch / (s + alpha))
        np.testing.assert_allclose(H_uw[:, :, k], expected, rtol=1e-6,
                                   atol=1e-9 * np.max(np.abs(expected)))
    for channel in d.channels.values():
        assert np.max(np.linalg.eigvals(channel.A).real) < 0          # stable after fix


def test_bad_multi_axis_inputs_are_refused_by_name(amd, knob_gains):
    with pytest.raises(ParameterError, match='T'):
        amd_multi_axis([amd, amd], [knob_gains] * 2, [[1.0, 1.0], [1.0, 1.0]],
                       amd.proof_mass * np.eye(2))
    with pytest.raises(ParameterError, match='actuators'):
        amd_multi_axis([amd], [knob_gains], np.eye(2), amd.proof_mass * np.eye(2))
    with pytest.raises(ParameterError, match='mass_matrix'):
        amd_multi_axis([amd, amd], [knob_gains] * 2, np.eye(2), -np.eye(2))
    redundant = amd_multi_axis([amd, amd], [knob_gains] * 2, [[1.0], [1.0]],
                               [[amd.proof_mass]])
    with pytest.raises(ParameterError, match='2 actuators on 1 DOF.*one actuator per DOF'):
        design_multi_axis(redundant, vs_axes(VirtualSubsystem.one_dof(5, 0.05, 688.0)))
    model = amd_multi_axis([amd, amd], [knob_gains] * 2, np.eye(2), amd.proof_mass * np.eye(2))
    one = control.ss(VirtualSubsystem.one_dof(5, 0.05, amd.proof_mass).ss())
    with pytest.raises(ParameterError, match='vs'):
        design_multi_axis(model, one)
    with pytest.raises(ParameterError, match='fix'):
        design_multi_axis(model, vs_axes(*[VirtualSubsystem.one_dof(5, 0.05, 688.0)] * 2),
                          integrators='whole')
