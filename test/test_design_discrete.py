"""method='discrete': the DS controller designed in z against the zero-order-hold AMD (issue 7).

Judged in the sampled-data loop at 1024 Hz (`matching_error(..., sampled=True)`: plant ZOH on
the program command, controller discrete), the loop the paper's continuous route loses accuracy
in (docs/design.md: tf 2-25 % for the 1-DOF VS of 5-40 Hz).
"""
import numpy as np
import pytest
import yaml

from ds_controller.design import design_controller, matching_error
from ds_controller.hydraulic import HydraulicGains
from ds_controller.vs import VirtualSubsystem
from ds_sim.amd import amd_linear, amd_sampled
from ds_sim.params import ParameterError
from ds_testbed.analyze import compare_frf, frf_cases
from ds_testbed.report import ds_metrics
from ds_testbed.runner import run_scenario
from ds_testbed.scenario import config_dir

ONE_DOF_HZ = [5, 10, 15, 20, 25, 30, 35, 40]
TWO_DOF = [('two_dof_realistic', 10), ('two_dof_realistic', 20), ('two_dof_exaggerated', 3),
           ('two_dof_exaggerated', 5), ('two_dof_exaggerated', 10)]
PERTURBED = ('oil_column_frequency', 'oil_column_damping', 'flow_gain', 'servovalve_cutoff')


def _gains():
    return HydraulicGains.from_knobs(1, 0)


@pytest.mark.parametrize('knob_gains', [(1, 0), (1, 9)], indirect=True)
@pytest.mark.parametrize('f_hz', ONE_DOF_HZ)
def test_one_dof_within_2_percent_in_the_sampled_loop(amd, knob_gains, f_hz):
    model = amd_linear(amd, knob_gains)
    vs = VirtualSubsystem.one_dof(f_hz, 0.05, amd.proof_mass)
    d = design_controller(model, vs, method='discrete')
    assert matching_error(d, sampled=True) <= 0.02
    assert np.all(np.abs(d.zpk[1]) < 1.0)                       # a stable controller
    # the hold's sampling zero (near z = -1) is not inverted: no pole rings at Nyquist
    assert np.all(np.real(d.zpk[1]) > -0.5)


@pytest.mark.parametrize('knob_gains', [(1, 0), (1, 9)], indirect=True)
@pytest.mark.parametrize('preset,f_hz', TWO_DOF)
def test_two_dof_within_3_percent_in_the_sampled_loop(amd, knob_gains, preset, f_hz):
    vs = getattr(VirtualSubsystem, preset)(f_hz, 0.05, amd.proof_mass)
    d = design_controller(amd_linear(amd, knob_gains), vs, method='discrete')
    assert matching_error(d, sampled=True) <= 0.03


@pytest.mark.parametrize('f_hz', [5, 20, 40])
def test_one_sample_of_io_delay_is_designed_for(amd, f_hz):
    """A rig that applies the command at its next tick: designed with delay_samples=1, the loop
    with that delay stays within 2 %; the continuous route's controller does not (it cannot
    know the delay)."""
    model = amd_linear(amd, _gains())
    vs = VirtualSubsystem.one_dof(f_hz, 0.05, amd.proof_mass)
    d = design_controller(model, vs, method='discrete', delay_samples=1)
    assert matching_error(d, sampled=True, delay_samples=1) <= 0.02
    tf = design_controller(model, vs, method='tf')
    assert matching_error(tf, sampled=True, delay_samples=1) > 0.05


@pytest.mark.parametrize('knob_gains', [(1, 0), (1, 9)], indirect=True)
@pytest.mark.parametrize('f_hz', [5, 20, 40])
def test_as_robust_as_the_continuous_route_to_a_20_percent_model_error(amd, knob_gains, f_hz):
    """The plant's omega_oil, zeta_oil, d and alpha_s each off by -20 % and +20 %: the worst
    error of the z design stays within 1.25x the worst of the paper's tf route (both reach
    tens of percent: a model-inverting feedforward is only as good as its model)."""
    vs = VirtualSubsystem.one_dof(f_hz, 0.05, amd.proof_mass)
    model = amd_linear(amd, knob_gains)
    designs = {m: design_controller(model, vs, method=m) for m in ('discrete', 'tf')}
    worst = {m: 0.0 for m in designs}
    for name in PERTURBED:
        for factor in (0.8, 1.2):
            plant = amd_linear(amd.replace(**{name: getattr(amd, name) * factor}), knob_gains)
            for m, d in designs.items():
                worst[m] = max(worst[m], matching_error(d, sampled=True, plant=plant))
    assert worst['discrete'] <= 1.25 * worst['tf']


@pytest.mark.parametrize('factor', [0.8, 1.0, 1.2])
def test_ds_with_the_ps_runs_stable_with_the_oil_column_off_by_20_percent(factor):
    """Closed loop through the PS (w = PS acceleration): the default DS test with the z design
    runs to the end with the plant's oil-column frequency off by +-20 % (the interlock would
    stop a diverging loop), and follows the VS with the right one."""
    result = _run('ds_default.yaml', plant={'amd.oil_column_frequency': 27.0 * factor},
                  controller='discrete')
    assert result.status == 'finished', result.reason          # a diverging loop trips
    if factor == 1.0:
        assert ds_metrics(result)['force_nrmse'] < 0.02


def _run(base, table=None, plant=None, **ds_params):
    """A scenario of config/ with signal_generator (`table`), plant_sim (`plant`) and
    ds_controller parameters changed, run in process."""
    scenario = yaml.safe_load((config_dir() / base).read_text())
    scenario['ds_controller']['ros__parameters'].update(ds_params)
    scenario['signal_generator']['ros__parameters'].update(table or {})
    scenario['plant_sim']['ros__parameters'].update(plant or {})
    return run_scenario(scenario)


@pytest.mark.parametrize('f_hz', [5.0, 40.0])
def test_designed_for_the_simulated_loop_it_matches_in_the_simulator(f_hz):
    """design_loop 'sampled' (the hydraulic loop closed at fs, w held, as plant_sim and
    hydraulic_controller run it): at 0.2 g the AMD-alone FRF over 1-100 Hz matches the held VS
    to 0.5 %, where the paper's route measures 0.9 % (5 Hz) to 14.6 % (40 Hz,
    docs/reproduction.md)."""
    result = _run('amd_only_1dof.yaml', {'table.amplitude': 0.2 * 9.80665},
                  controller='discrete', design_loop='sampled', **{'vs.f_hz': f_hz})
    assert result.status == 'finished', result.reason
    case, = frf_cases(result)
    assert compare_frf(result, case)[0] <= 0.005


def test_designed_for_the_simulated_loop_the_default_ds_test_improves():
    force = {loop: ds_metrics(_run('ds_default.yaml', controller=c,
                                   design_loop=loop))['force_nrmse']
             for c, loop in (('tf', 'analog'), ('discrete', 'sampled'))}
    assert force['sampled'] < 0.75 * force['analog']


def test_a_loop_at_another_rate_is_refused(amd):
    vs = VirtualSubsystem.one_dof(10, 0.05, amd.proof_mass)
    with pytest.raises(ParameterError, match='loop'):
        design_controller(amd_linear(amd, _gains()), vs, method='discrete',
                          loop=amd_sampled(amd, _gains(), 512.0))


@pytest.mark.parametrize('name,value', [('delay_samples', -1), ('delay_samples', 1.5),
                                        ('delay_samples', 9), ('extra_order', 17),
                                        ('w_hold', 'cubic')])
def test_bad_discrete_arguments_are_refused_by_name(amd, name, value):
    vs = VirtualSubsystem.one_dof(10, 0.05, amd.proof_mass)
    with pytest.raises(ParameterError, match=name):
        design_controller(amd_linear(amd, _gains()), vs, method='discrete', **{name: value})


def test_a_discrete_design_has_no_continuous_loop_to_judge(amd):
    vs = VirtualSubsystem.one_dof(10, 0.05, amd.proof_mass)
    d = design_controller(amd_linear(amd, _gains()), vs, method='discrete')
    with pytest.raises(ParameterError, match='sampled'):
        matching_error(d)
    assert 'designed in z' in d.describe()
