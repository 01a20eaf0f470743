"""Issue 18, 3.1 and 3.4: the amplitude-dependent PS bearings and the load cell as the force
through it. Off by default, where the plant is exactly the linear-bearing, A_p dP one."""
import math

import numpy as np
import pytest
import yaml

from ds_sim.amd import AMDParams
from ds_sim.amd_ps import PSParams, bearing_cycle, bearing_reference_for, ps_matrices
from ds_sim.params import ParameterError
from ds_sim.testbed import TestbedPlant, _ps_mechanics
from ds_sim.units import INCH, LB, LB_PER_IN
from ds_testbed.runner import run_scenario
from ds_testbed.scenario import config_dir
from ds_testbed.sweep import _scenario_with

K7, K6 = 7000 * LB_PER_IN, 6000 * LB_PER_IN


def _fitted(x_r=0.033):
    return PSParams(horizontal_stiffness=K7, bearing_reference_displacement=x_r)


def test_secant_stiffness_falls_with_amplitude_on_the_hyperbola():
    """Masing loops between +-A have their tips on the backbone: secant K_H / (1 + A / x_r),
    falling with A; at A = x_r / 6 it is the paper's 6000 lb/in from 7000."""
    ps = _fitted()
    amplitudes = np.array([0.5, 2.0, 5.5, 10.0, 20.0]) * 1e-3
    secant = np.array([bearing_cycle(ps, a)[0] for a in amplitudes])
    assert np.all(np.diff(secant) < 0.0)
    np.testing.assert_allclose(secant, K7 / (1.0 + amplitudes / 0.033), rtol=1e-6)
    assert bearing_cycle(ps, 0.033 / 6.0)[0] == pytest.approx(K6, rel=1e-6)
    assert bearing_reference_for(K7, K6, 0.0055) == pytest.approx(0.033, rel=1e-12)


def test_energy_dissipated_per_cycle_rises_as_the_hyperbolic_masing_loop():
    """The loop's area and its equivalent damping ratio rise with amplitude, as the closed
    form of a hyperbolic Masing loop, xi = (4/pi)(1 + 1/s)(1 - ln(1 + s)/s) - 2/pi, s = A/x_r
    (Ishihara 1996, eq. 2.43), which the integration is not built from."""
    ps = _fitted()
    amplitudes = np.array([1.0, 3.0, 10.0, 30.0]) * 1e-3
    cycles = [bearing_cycle(ps, a) for a in amplitudes]
    energy = np.array([c[1] for c in cycles])
    xi = np.array([c[2] for c in cycles])
    assert np.all(np.diff(energy) > 0.0) and np.all(np.diff(xi) > 0.0)
    s = amplitudes / 0.033
    closed = 4 / math.pi * (1 + 1 / s) * (1 - np.log1p(s) / s) - 2 / math.pi
    np.testing.assert_allclose(xi, closed, rtol=0.02)


def test_default_bearings_are_linear_exactly(amd):
    ps = PSParams()
    assert ps.bearing_reference_displacement == 0.0 and not ps.hysteretic_bearings
    assert bearing_cycle(ps, 0.01) == (ps.horizontal_stiffness, 0.0, 0.0)
    mech = _ps_mechanics(amd, ps)
    assert mech.hysteretic is None
    assert np.array_equal(mech.K, ps_matrices(ps, amd.proof_mass, ps.proof_mass_inertia)[2])


def _run(plant, steps, table=0.5):
    t = np.arange(steps) / plant.fs
    a_g = table * np.sin(2 * np.pi * 4.0 * t) * np.minimum(t / 0.5, 1.0)
    frames = [plant.reset(0.0)]
    for k in range(steps - 1):
        frames.append(plant.step(0.0, a_g[k], a_g[k + 1]))
    return np.array(frames)


def test_small_motion_of_hysteretic_bearings_is_the_linear_plant(amd):
    """Far below x_r the springs are K_H split as eq. 3.15c (2/3 at h_1, 1/3 at h_2): the
    plant follows the linear-bearing one; the hysteresis shows only as the motion grows."""
    ps = PSParams(horizontal_stiffness=K7)
    linear = _run(TestbedPlant('amd_ps', 'nonlinear', amd, ps, 1024.0), 1024)
    wide = _run(TestbedPlant('amd_ps', 'nonlinear', amd, ps.replace(
        bearing_reference_displacement=100.0), 1024.0), 1024)
    narrow = _run(TestbedPlant('amd_ps', 'nonlinear', amd, ps.replace(
        bearing_reference_displacement=0.002), 1024.0), 1024)
    i = TestbedPlant('amd_ps', 'nonlinear', amd, ps, 1024.0).channels.index('ps_accel')
    scale = np.max(np.abs(linear[:, i]))
    assert np.max(np.abs(wide[:, i] - linear[:, i])) < 1e-3 * scale
    assert np.max(np.abs(narrow[:, i] - linear[:, i])) > 0.05 * scale


def test_bad_bearing_settings_refused(amd):
    with pytest.raises(ParameterError, match='bearing_reference_displacement.*>= 0'):
        PSParams(bearing_reference_displacement=-0.01)
    for plant, fidelity in (('amd_ps', 'linear'), ('amd_ps_locked', 'nonlinear')):
        with pytest.raises(ParameterError, match="ps.bearing_reference_displacement.*'amd_ps'"):
            TestbedPlant(plant, fidelity, amd, _fitted(), 1024.0)


def _triangle_run(seal_lb):
    """The friction test of 3.5.1 (config/load_cell_friction.yaml: a 1 in triangle at 2 in/s,
    the AMD alone): (program-command rate, A_p dP, load cell) per sample."""
    result = run_scenario(_scenario_with(
        yaml.safe_load((config_dir() / 'load_cell_friction.yaml').read_text()),
        {'plant_sim.amd.seal_friction': seal_lb * LB}))
    assert result.status == 'finished', result.reason
    amd = AMDParams()
    return (np.gradient(result.program_command) * result.fs,
            amd.piston_area * result.channel('delta_p'), result.channel('load_cell'))


def test_no_seal_friction_reads_exactly_the_piston_force():
    assert AMDParams().seal_friction == 0.0
    _, dp, lc = _triangle_run(0.0)
    assert np.array_equal(lc, dp)


def test_seal_friction_opens_a_loop_between_load_cell_and_dp():
    """With 50 of the 100 lb inside the actuator the load cells read A_p dP less 50 lb
    against the motion: on the ramps the two readings stand 2 x 50 lb apart between the
    rising and the falling ramp (Fig. 3.33's loops), and dP still sees the whole 100 lb."""
    amd = AMDParams()
    rate, dp, lc = _triangle_run(50.0)
    ramp = np.abs(rate) > 0.99 * 2 * INCH
    up, down = ramp & (rate > 0), ramp & (rate < 0)
    assert up.sum() > 2000 and down.sum() > 2000
    # the steady part of each ramp: 0.25 s after its start (the AMD's lag behind u)
    lag = int(0.25 * 1024)
    up[lag:], down[lag:] = up[lag:] & up[:-lag], down[lag:] & down[:-lag]
    np.testing.assert_allclose((dp - lc)[up], 50 * LB, rtol=0.01)
    np.testing.assert_allclose((dp - lc)[down], -50 * LB, rtol=0.01)
    friction_dp = 0.5 * (np.median(dp[up]) - np.median(dp[down]))
    friction_lc = 0.5 * (np.median(lc[up]) - np.median(lc[down]))
    assert friction_dp == pytest.approx(amd.friction_force, rel=0.05)
    assert friction_lc == pytest.approx(amd.friction_force - 50 * LB, rel=0.1)


def test_bad_seal_friction_refused():
    with pytest.raises(ParameterError, match=r"seal_friction.*in \[0.0, 444.82\]"):
        AMDParams(seal_friction=500.0)
    with pytest.raises(ParameterError, match='seal_friction'):
        AMDParams(seal_friction=-1.0)
    with pytest.raises(ParameterError, match="amd.seal_friction.*'nonlinear'"):
        TestbedPlant('amd_on_table', 'linear', AMDParams(seal_friction=100.0), PSParams(),
                     1024.0)
