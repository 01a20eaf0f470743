"""ds-identify: the fit recovers known testbed parameters from simulated characterisation tests
(noise-free, noisy, nonlinear, with friction), refuses tests it cannot trust, and writes a
testbed file that the controller design uses."""
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from ds_controller.design import design_controller, matching_error
from ds_controller.hydraulic import HydraulicGains
from ds_testbed.design_tool import main as design_main
from ds_controller.vs import VirtualSubsystem
from ds_sim.amd import AMDParams, amd_linear
from ds_sim.amd_ps import PSParams
from ds_testbed.analyze import compare_frf, frf_cases
from ds_testbed.testbed_file import hydraulic_gains
from ds_testbed.daq_emulator import run_rig_in_process
from ds_testbed.nodes.graph import run_graph
from ds_testbed.identify import (AMD_FITTED, IdentificationError, identify_amd, identify_ps,
                                 loop_model_of, main, write_testbed)
from ds_testbed.bag import read_bag
from ds_testbed.runner import run_scenario

CONFIG = Path(__file__).resolve().parent.parent / 'config'
LB_PER_IN = 4.4482216152605 / 0.0254

# the "true" testbed, away from the paper's values (the fit starts from those)
TRUE_AMD = {'oil_column_frequency': 24.0, 'oil_column_damping': 0.2,
            'flow_gain': 0.9 * AMDParams.paper().flow_gain, 'servovalve_cutoff': 35.0}
TRUE_PS = {'horizontal_stiffness': 5500 * LB_PER_IN, 'horizontal_damping': 25.0 * LB_PER_IN,
           'vertical_stiffness_1': 330000 * LB_PER_IN, 'vertical_stiffness_2': 350000 * LB_PER_IN,
           'vertical_damping_1': 90.0 * LB_PER_IN, 'vertical_damping_2': 92.0 * LB_PER_IN}
AMD_CHARACTERISATION_AMPLITUDE = yaml.safe_load(
    (CONFIG / 'amd_characterisation.yaml').read_text())['signal_generator'][
        'ros__parameters']['reference.amplitude']
AMD_NOISE = {'noise.lvdt': 1e-5, 'noise.delta_p': 1e4, 'noise.amd_accel': 0.05}
PS_NOISE = {'noise.ps_accel': 0.05, 'noise.amd_accel': 0.05, 'noise.table_accel': 0.05}


def _scenario(tmp_path, base, name='s', **sections):
    data = yaml.safe_load((CONFIG / base).read_text())
    for node, params in sections.items():
        data.setdefault(node, {'ros__parameters': {}})
        data[node]['ros__parameters'] = {**(data[node]['ros__parameters'] or {}), **params}
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _amd_run(tmp_path, name='amd', plant=None, reference=None):
    true = {f'amd.{k}': v for k, v in TRUE_AMD.items()}
    return run_scenario(_scenario(tmp_path, 'amd_characterisation.yaml', name,
                                  plant_sim={**true, **(plant or {})},
                                  signal_generator=reference or {}))


def _ps_run(tmp_path, plant='amd_ps_locked', extra=None):
    true = {f'ps.{k}': v for k, v in TRUE_PS.items()}
    return run_scenario(_scenario(tmp_path, 'ps_characterisation.yaml', plant,
                                  plant_sim={'plant': plant, **true, **(extra or {})}))


def _amd_errors(ident):
    return {p.name: p.value / TRUE_AMD[p.name] - 1.0 for p in ident.parameters}


def _ps_errors(ident):
    true = {**TRUE_PS,
            'vertical_stiffness': TRUE_PS['vertical_stiffness_1'] +
            TRUE_PS['vertical_stiffness_2'],
            'vertical_stiffness_difference': TRUE_PS['vertical_stiffness_2'] -
            TRUE_PS['vertical_stiffness_1'],
            'vertical_damping': TRUE_PS['vertical_damping_1'] + TRUE_PS['vertical_damping_2']}
    return {p.name: p.value / true[p.name] - 1.0 for p in ident.parameters}


# the noisy case with the scenario's 32 periods; noise-free, 4 periods are exact
CASES = {'noise-free': {'reference': {'reference.periods': 4}},
         'noisy': {'plant': AMD_NOISE},
         # eq. 3.4 without friction, at 0.02 in (docs/identification.md: why)
         'nonlinear': {'plant': {'fidelity': 'nonlinear', 'amd.friction_force': 0.0},
                       'reference': {'reference.amplitude': 0.000508, 'reference.periods': 4}}}


@pytest.fixture(scope='module')
def identified(tmp_path_factory):
    """{case: (RunResult, Identification)} of the AMD characterisation in each CASES case."""
    tmp = tmp_path_factory.mktemp('amd')
    out = {}
    for name, case in CASES.items():
        result = _amd_run(tmp, name, **case)
        out[name] = result, identify_amd(result)
    return out


@pytest.fixture
def noisy_amd(identified):
    return identified['noisy']


def test_noise_free_linear_plant_is_recovered_exactly_with_the_sampled_loop(identified):
    """The sampled model is the simulated loop: the fit recovers the truth to rounding, far
    inside 0.5 %, and its fit error is nil."""
    _, ident = identified['noise-free']
    assert ident.loop == 'sampled' and ident.delay_samples == 0
    assert max(abs(e) for e in _amd_errors(ident).values()) < 1e-5
    assert max(ident.frf_errors.values()) < 1e-5
    for p in ident.parameters:                     # started from the paper's values
        assert p.initial == getattr(AMDParams.paper(), p.name)
    # an exact fit is said to be one, not shown as a measurement
    assert any('no noise' in line and 'demonstrate nothing' in line
               for line in ident.summary_lines())
    assert not any('no noise' in line for line in identified['noisy'][1].summary_lines())


def test_the_continuous_model_fitted_to_a_simulated_bag_is_biased(identified):
    """Why the loop model is an option: eq. 3.14 closed in continuous time is not the loop the
    simulator runs (eq. 3.12 closed at fs), and fitting it moves d and alpha_s by > 1 %."""
    ident = identify_amd(identified['noise-free'][0], loop='analog', delay_samples=0)
    errors = _amd_errors(ident)
    assert abs(errors['flow_gain']) > 0.01 and abs(errors['servovalve_cutoff']) > 0.01


@pytest.mark.slow
def test_rig_loop_is_fitted_with_the_analog_model_and_one_sample_of_delay(tmp_path):
    """The DAQ emulator's rig (run in process): the MTS 458 loop closed at 8 x fs, a command
    applied at the next tick. The analog model with one sample of delay recovers it within
    0.5 % (the rest is the emulator's 8 x fs loop, measured 0.07 % at 32 x); the sampled
    model misses it by 23 % and is refused. A rig bag selects the analog model by itself."""
    true = {f'amd.{k}': v for k, v in TRUE_AMD.items()}
    result = run_rig_in_process(_scenario(tmp_path, 'amd_characterisation.yaml', 'rig',
                                          plant_sim=true))
    ident = identify_amd(result, loop='analog', delay_samples=1)
    assert max(abs(e) for e in _amd_errors(ident).values()) < 0.005
    with pytest.raises(IdentificationError, match='does not describe this test'):
        identify_amd(result, loop='sampled')
    assert loop_model_of(result) == ('sampled', 0)
    bridge = result.resolved['hardware_bridge'][0]
    bridge['rig_description'] = 'config/rig.yaml'
    assert loop_model_of(result) == ('analog', 0)            # the target's filter: no latency
    bridge.update(controller_location='graph', io_latency=1)
    assert loop_model_of(result) == ('analog', 1)


def test_sensor_noise_within_3_percent_and_inside_the_confidence_interval(noisy_amd):
    _, ident = noisy_amd
    errors = _amd_errors(ident)
    assert max(abs(e) for e in errors.values()) < 0.03
    for p in ident.parameters:                     # the 95 % interval is honest (2x margin)
        assert abs(p.value - TRUE_AMD[p.name]) < 2 * (p.ci_high - p.ci_low) / 2
        assert p.ci_low < p.value < p.ci_high
    assert 0.5 < ident.chi2_per_dof < 2.0          # residuals at the estimated noise level


def test_line_weights_are_honest_whatever_the_record_length(noisy_amd, tmp_path):
    """chi^2/dof is 1 within 20 % at 4 and at 32 periods: each line whitened with the outputs'
    joint noise covariance, averaged over neighbouring lines, its inverse-Wishart bias removed.
    (Each line's own variance, from the 3 periods kept of 4, scatters like chi^2 with 4
    degrees of freedom; weighting by its inverse overweights by 2x on average and gave
    chi^2/dof 2.1 at 4 periods, 1.2 at 8.)"""
    shorter = identify_amd(_amd_run(tmp_path, plant=AMD_NOISE,
                                    reference={'reference.periods': 4}))
    for ident in (shorter, noisy_amd[1]):
        assert 0.8 < ident.chi2_per_dof < 1.2


def test_nonlinear_plant_within_3_percent(identified):
    """Eq. 3.4 (flow and bulk-modulus nonlinearity, no friction) at 0.02 in: its best linear
    approximation is eq. 3.14 within 3 % (at 0.1 in, zeta_oil comes out 15 % high). No force
    beyond eq. 3.10 is detected, so the loop model is fitted."""
    assert identified['nonlinear'][1].method == 'loop'

    errors = _amd_errors(identified['nonlinear'][1])
    assert max(abs(e) for e in errors.values()) < 0.03


def _matching_errors(identified, case, f_vs, method, knobs=None):
    """(e designed from the truth, e designed from the identified testbed), both on the true
    plant, in the sampled loop; at the bag's gains or the `knobs` (the AMD's parameters do not
    depend on them)."""
    result, ident = identified[case]
    gains = hydraulic_gains(*result.resolved['hydraulic_controller']) if knobs is None else \
        HydraulicGains.from_knobs(*knobs)
    true_plant = amd_linear(AMDParams.paper().replace(**TRUE_AMD), gains)
    vs = VirtualSubsystem.one_dof(f_vs, 0.05, AMDParams.paper().proof_mass)
    errors = []
    for amd in (true_plant, amd_linear(ident.amd, gains)):
        design = design_controller(amd, vs, method=method)
        errors.append(matching_error(design, sampled=True, plant=true_plant))
    return errors


@pytest.mark.parametrize('f_vs', [5.0, 20.0])
@pytest.mark.parametrize('case,method', [('noise-free', 'discrete'), ('noise-free', 'tf'),
                                         ('noisy', 'tf'), ('nonlinear', 'tf')])
def test_controller_from_the_identified_testbed_matches_as_well_as_from_the_truth(
        identified, case, method, f_vs):
    """e within 1.2x of the design from the true parameters, on the true plant."""
    e_true, e_ident = _matching_errors(identified, case, f_vs, method)
    assert e_ident <= 1.2 * e_true


@pytest.mark.parametrize('knobs', [(1, 0), (1, 9)])
@pytest.mark.parametrize('f_vs', [5.0, 10.0, 20.0, 40.0])
def test_discrete_design_from_the_noisy_fit_within_1_2x(identified, knobs, f_vs):
    """The 'discrete' design from the noisy fit of the scenario's 32 periods against the
    design from the truth, both on the true plant in the sampled loop: within 1.2x at every
    one-DOF VS of 5-40 Hz and both knob settings. At 5-10 Hz the design from the truth
    matches to e ~ 0.015 %, so the fit's parameters must be right to ~1e-5: 4 periods gave
    up to 1.5x there (docs/identification.md)."""
    e_true, e_fit = _matching_errors(identified, 'noisy', f_vs, 'discrete', knobs)
    assert e_fit <= 1.2 * e_true


def test_discrete_design_from_the_nonlinear_fit_is_not_within_1_2x(identified):
    """Not met, measured: the nonlinear plant's best linear approximation has zeta_oil 1.2 %
    high, a model error its interval (+-0.05 %) does not cover, and the 'discrete' design's
    e = 0.014 % at 5 Hz cannot absorb it (8x). Bounded in absolute terms: at most 0.5
    percentage points above the true design's e, against 12.6 % for the design from the
    paper's values."""
    e_true, e_ident = _matching_errors(identified, 'nonlinear', 5.0, 'discrete')
    assert e_ident <= e_true + 0.005


def _error_on_the_nonlinear_plant(tmp_path, amd, f_vs):
    """e of the w -> force FRF against the held VS (as ds-analyze computes it) of the AMD
    alone on the table (eq. 3.4 without friction, the true parameters; 0.2 g multisine), its
    'discrete' controller designed for the simulated loop from `amd`."""
    design = {f'amd.{name}': float(getattr(amd, name)) for name in AMD_FITTED}
    result = run_scenario(_scenario(
        tmp_path, 'amd_only_1dof.yaml', f'vs{f_vs}',
        plant_sim={'fidelity': 'nonlinear', 'amd.friction_force': 0.0,
                   **{f'amd.{k}': v for k, v in TRUE_AMD.items()}},
        ds_controller={'controller': 'discrete', 'design_loop': 'sampled', 'vs.f_hz': f_vs,
                       **design},
        signal_generator={'table.amplitude': 0.2 * 9.80665}))
    assert result.status == 'finished', result.reason
    case, = frf_cases(result)
    return compare_frf(result, case)[0]


@pytest.mark.slow
@pytest.mark.parametrize('f_vs', [5.0, 20.0, 40.0])
def test_discrete_design_from_the_nonlinear_fit_within_1_2x_on_the_nonlinear_plant(
        identified, tmp_path, f_vs):
    """Judged where it runs, on the nonlinear plant at 0.2 g (e 3-8 %, the flow law's), the
    design from the nonlinear fit is within 1.2x of the design from the true parameters (the
    plant's linearisation at rest), where the design from the paper's values is not
    (docs/identification.md: 0.05-0.5 g, 5-40 Hz)."""
    true = AMDParams.paper().replace(**TRUE_AMD)
    e_true, e_fit, e_paper = (_error_on_the_nonlinear_plant(tmp_path, amd, f_vs) for amd in (
        true, identified['nonlinear'][1].amd, AMDParams.paper()))
    assert e_fit <= 1.2 * e_true
    assert e_paper > 1.2 * e_true


def test_written_file_is_the_testbed_format_with_the_fitted_values(noisy_amd, tmp_path):
    _, ident = noisy_amd
    path = write_testbed(ident, tmp_path / 'identified.yaml', 'noisy bag')
    text = path.read_text()
    base = yaml.safe_load((CONFIG / 'testbed.yaml').read_text())
    written = yaml.safe_load(text)
    assert set(written) == set(base) and set(written['amd']) == set(base['amd'])
    assert written['ps'] == base['ps'] and written['hydraulic'] == base['hydraulic']
    amd = AMDParams.from_yaml(path)
    for p in ident.parameters:
        assert getattr(amd, p.name) == pytest.approx(p.value, rel=1e-6)
        line = next(x for x in text.splitlines() if x.strip().startswith(p.name + ':'))
        assert 'fitted +-' in line and '(95 %)' in line
    assert 'noisy bag' in text.splitlines()[0]


def test_low_coherence_is_refused_with_the_coherence_named(tmp_path):
    """A program command of 1e-7 m against the sensor noise: no fit, a refusal."""
    result = _amd_run(tmp_path, plant=AMD_NOISE, reference={'reference.amplitude': 1e-7})
    with pytest.raises(IdentificationError, match=r'too little coherence in u -> lvdt: '
                                                  r'median 0\.\d+'):
        identify_amd(result)


@pytest.mark.slow
def test_friction_bag_is_refused_with_the_amplitude_to_use_and_then_recovered(tmp_path):
    """The nonlinear plant with its 445 N friction and sensor noise. At 0.1 in eq. 3.14 misses
    the FRFs by 10 % (25-33 % noise-free; 'loop': refused); the unmodelled force
    A_p dP - M_t a is detected, so 'auto' fits the hydraulics with the measured stroke, but
    the peak dP (42 % of P_S) is refused with the amplitude to use. At that amplitude (12
    periods) the four parameters come out within 3 %, and within 1 % without the noise."""
    friction = {'fidelity': 'nonlinear', **AMD_NOISE}
    result = _amd_run(tmp_path, 'coarse', plant=friction)
    with pytest.raises(IdentificationError, match=r'does not describe this test: the best fit '
                                                  r'misses u -> \w+ by \d+\.?\d* %'):
        identify_amd(result, method='loop')
    with pytest.raises(IdentificationError, match=r'peak \|dP\| of this test is \d\d\.?\d* % '
                                                  r'of P_S - P_R') as refusal:
        identify_amd(result)
    amplitude = float(re.search(r'reference\.amplitude <= (\S+) m', str(refusal.value))[1])
    assert amplitude < 0.2 * AMD_CHARACTERISATION_AMPLITUDE
    cases = (('noisy', friction, 0.03), ('noise-free', {'fidelity': 'nonlinear'}, 0.01))
    for name, plant, tol in cases:
        ident = identify_amd(_amd_run(tmp_path, name, plant=plant, reference={
            'reference.amplitude': amplitude, 'reference.periods': 12}))
        assert ident.method == 'hydraulics'
        assert max(abs(e) for e in _amd_errors(ident).values()) < tol, _amd_errors(ident)


def test_wrong_tests_are_refused(tmp_path):
    path = _scenario(tmp_path, 'amd_characterisation.yaml', 'sine')
    data = yaml.safe_load(path.read_text())
    data['signal_generator']['ros__parameters'] = {
        'reference.type': 'sine', 'reference.frequency': 5.0, 'reference.amplitude': 0.001,
        'reference.duration': 2.0}
    path.write_text(yaml.safe_dump(data))
    sine = run_scenario(path)
    with pytest.raises(IdentificationError, match='periodic multisine program command'):
        identify_amd(sine)
    with pytest.raises(IdentificationError, match="'amd_ps_locked' or 'amd_ps'"):
        identify_ps(sine)
    with pytest.raises(IdentificationError, match="the AMD on the table"):
        identify_amd(_ps_run(tmp_path))
    # the table extension rotating (ds_sim.table): eq. 3.19 without alpha_g does not fit it
    rotating = _ps_run(tmp_path, extra={'ps.table_rotation_frequency': 45.0})
    with pytest.raises(IdentificationError, match='ps.table_rotation_frequency = 45 Hz'):
        identify_ps(rotating)


def test_ps_noise_free_and_noisy(tmp_path):
    """K_H and C_H from the locked PS (eq. 3.19): 0.5 % noise-free, 5 % with noise on the
    table and both accelerometers; and with the AMD resting on the PS, hydraulics on (3.16).
    K_1v + K_2v within 1 %, C_1v + C_2v within 5 % noise-free."""
    for plant, extra, tol in (('amd_ps_locked', None, 0.005), ('amd_ps_locked', PS_NOISE, 0.05),
                              ('amd_ps', None, 0.005)):
        ident = identify_ps(_ps_run(tmp_path, plant, extra))
        errors = _ps_errors(ident)
        assert max(abs(errors[n]) for n in ('horizontal_stiffness', 'horizontal_damping')) \
            < tol, (plant, extra, errors)
        if extra is None:
            assert abs(errors['vertical_stiffness']) < 0.01, errors
            assert abs(errors['vertical_damping']) < 0.05, errors
    written = PSParams.from_yaml(write_testbed(ident, tmp_path / 'ps.yaml', 'ps bag'))
    assert dataclasses.asdict(written) == pytest.approx(dataclasses.asdict(ident.ps), rel=1e-6)


@pytest.mark.slow
def test_ps_with_the_friction_amd_resting_on_it(tmp_path):
    """The nonlinear AMD with its 445 N friction on the PS, controller off: noise-free every
    line is coherent and eq. 3.16 misses them by about 100 % (the proof mass sticks to the PS
    part of each cycle), so the fit is refused. With the sensor noise only the lines around
    the 3.9 Hz mode stay coherent: K_H, C_H within 5 %, the vertical bearings noted as poorly
    determined, one of them without bound (an interval that used to overflow)."""
    with pytest.raises(IdentificationError, match='does not describe this test'):
        identify_ps(_ps_run(tmp_path, 'amd_ps', {'fidelity': 'nonlinear'}))
    ident = identify_ps(_ps_run(tmp_path, 'amd_ps', {'fidelity': 'nonlinear', **PS_NOISE}))
    errors = _ps_errors(ident)
    assert max(abs(errors[n]) for n in ('horizontal_stiffness', 'horizontal_damping')) < 0.05
    assert any('|K_2v - K_1v|' in note and 'poorly determined' in note for note in ident.notes)
    assert any(p.ci_high == np.inf for p in ident.parameters)


@pytest.mark.slow
@pytest.mark.ros
def test_command_on_a_recorded_bag_writes_a_file_ds_design_reads(tmp_path, capfd):
    """The command path: the characterisation through the ROS graph into a bag, ds-identify
    on it (exit 0), the file within 0.5 %, ds-design --testbed on it; a bad path exits 2."""
    true = {f'amd.{k}': v for k, v in TRUE_AMD.items()}
    path = _scenario(tmp_path, 'amd_characterisation.yaml', plant_sim=true,
                     signal_generator={'reference.periods': 3, 'reference.post_roll': 0.25})
    bag = tmp_path / 'bag'
    code, _ = run_graph(path, bag=bag, timeout=300)
    assert code == 0
    out = tmp_path / 'identified.yaml'
    assert main([str(bag), '-o', str(out)]) == 0
    printed = capfd.readouterr().out
    assert "loop model 'sampled'" in printed and 'testbed written' in printed
    amd = AMDParams.from_yaml(out)
    for name in AMD_FITTED:
        assert getattr(amd, name) == pytest.approx(TRUE_AMD[name], rel=0.005)
    assert read_bag(bag).resolved['plant_sim'][0]['plant'] == 'amd_on_table'
    assert design_main(['--testbed', str(out), '--method', 'discrete',
                        '--out', str(tmp_path / 'design')]) == 0
    assert main([str(tmp_path / 'no_such_bag')]) == 2
    assert main([str(bag), '--min-coherence', '1.5']) == 2
    assert "'min_coherence' = 1.5 is refused: allowed a number in (0, 1)" in capfd.readouterr().err
