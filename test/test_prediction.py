"""Know before running (issue 16): the linear prediction of a DS test's peaks against the
in-process run of the same scenario, and its warnings."""
import dataclasses

import numpy as np
import pytest
import yaml

from ds_testbed.design_tool import main as design_main
from ds_testbed import build
from ds_testbed.prediction import predict_peaks
from ds_testbed.report import IMITATED_NRMSE, ds_metrics, summary_lines, verdict_line
from ds_testbed.daq_emulator import run_rig_in_process
from ds_testbed.runner import resolve_scenario, run_scenario
from ds_testbed.scenario import config_dir


def _scenario(name, **changes):
    """A scenario of config/ with {node: {param: value}} changed."""
    scenario = yaml.safe_load((config_dir() / name).read_text())
    for node, values in changes.items():
        scenario[node]['ros__parameters'].update(values)
    return scenario


def _run_peaks(result):
    u = result.program_command
    area = build.testbed_models(*result.resolved['plant_sim'])[0].piston_area
    return {'stroke': np.max(np.abs(result.channel('lvdt'))),
            'program_command': np.max(np.abs(u)),
            'command_rate': np.max(np.abs(np.diff(u, prepend=0.0))) * result.fs,
            'valve_command': np.max(np.abs(result.channel('valve_command'))),
            'force': area * np.max(np.abs(result.channel('delta_p')))}


@pytest.mark.parametrize('name,changes', [
    ('ds_default.yaml', {}),
    ('ds_default.yaml', {'ds_controller': {'controller': 'discrete', 'vs.mass': 600.0}}),
    ('amd_only_1dof.yaml', {'ds_controller': {'vs.f_hz': 20.0}}),
])
def test_the_linear_plants_peaks_are_predicted_within_5_percent(name, changes):
    scenario = _scenario(name, **changes)
    prediction = predict_peaks(resolve_scenario(scenario))
    result = run_scenario(scenario)
    assert result.status == 'finished', result.reason
    assert prediction.exceeded() == [] and prediction.warnings() == []
    for channel, peak in _run_peaks(result).items():
        assert prediction.peaks[channel] == pytest.approx(peak, rel=0.05), channel


def test_a_heavy_vs_is_warned_of_before_the_run_saturates_the_valve():
    """A VS of 1.2 M_t under the default El Centro: predicted above 10 V, and the run's valve
    command does sit at its saturation."""
    scenario = _scenario('ds_default.yaml', ds_controller={'vs.mass': 1.2 * 688.24846252})
    prediction = predict_peaks(resolve_scenario(scenario))
    assert prediction.exceeded() == ['valve_command']
    assert prediction.peaks['valve_command'] > 10.5
    warning, = prediction.warnings()
    assert 'valve_command' in warning and 'saturate the valve' in warning and '10 V' in warning
    result = run_scenario(scenario)
    valve = np.abs(result.channel('valve_command'))
    assert np.max(valve) == pytest.approx(10.0, abs=1e-9)
    # and the run's summary says so (ds-report, ds_test.sh), with the count of samples
    saturated, = [line for line in summary_lines(result, ds_metrics(result))
                  if line.startswith('WARNING: the valve')]
    assert f'for {np.sum(valve >= 10.0 - 1e-9)} samples' in saturated


def test_a_test_within_its_limits_gets_no_warning():
    result = run_scenario(_scenario('ds_default.yaml'))
    assert not [line for line in summary_lines(result, ds_metrics(result)) if 'WARNING' in line]
    near = run_scenario(_scenario('ds_default.yaml', ds_controller={'limit.force': 16000.0}))
    assert near.status == 'finished'                    # peak A_p dP 15.1 kN
    warning, = [line for line in summary_lines(near, ds_metrics(near)) if 'WARNING' in line]
    assert 'peak force' in warning and 'of its interlock limit 16 kN' in warning


def test_a_stroke_beyond_the_limit_is_warned_of_as_a_trip():
    scenario = _scenario('ds_default.yaml', ds_controller={'limit.stroke': 0.01})
    prediction = predict_peaks(resolve_scenario(scenario))
    assert {'stroke', 'program_command'} <= set(prediction.exceeded())
    assert any('trip the interlock' in w and 'stroke' in w for w in prediction.warnings())
    assert run_scenario(scenario).status == 'tripped'


@pytest.mark.parametrize('latency', [0, 2])
def test_on_the_rig_it_predicts_the_in_process_rig_run(latency):
    """Without plant_sim: the DS controller's own testbed (the PS of config/testbed.yaml, so
    the scenario's softer bearings are left out here) with the analog MTS loop and the link's
    latency, against `run_rig_in_process` (the rig model, the MTS loop sub-stepped 8x, every
    command acting `latency` samples after its frame). The valve command is the one peak
    that is not within 5 %: it steps with each held command, and the rig samples it before
    the step, the prediction just after (the larger, which the analog valve does reach)."""
    scenario = _scenario('ds_default.yaml')
    del scenario['plant_sim']['ros__parameters']['ps.horizontal_stiffness']
    resolved = resolve_scenario(scenario)
    rig = {k: resolved[k] for k in ('ds_controller', 'signal_generator')}
    prediction = predict_peaks(rig, latency_samples=latency)
    assert 'rig' in prediction.note and f'latency {latency}' in prediction.note
    run = _run_peaks(run_rig_in_process(scenario, latency=latency))
    for channel in ('stroke', 'program_command', 'command_rate', 'force'):
        assert prediction.peaks[channel] == pytest.approx(run[channel], rel=0.05), channel
    assert run['valve_command'] <= prediction.peaks['valve_command'] <= 1.1 * run[
        'valve_command']


def test_the_reference_alone_is_predicted_for_a_test_without_a_ds_filter():
    scenario = _scenario('rig_open_loop.yaml')
    prediction = predict_peaks(resolve_scenario(scenario))
    result = run_scenario(scenario)
    for channel, peak in _run_peaks(result).items():
        assert prediction.peaks[channel] == pytest.approx(peak, rel=0.05), channel


def test_no_prediction_without_a_model_of_the_measured_acceleration():
    resolved = resolve_scenario(_scenario('sfsi_ds_1dof.yaml'))      # w: the pile cap's
    assert predict_peaks({k: resolved[k] for k in ('ds_controller', 'signal_generator')}) \
        is None


def test_no_prediction_for_a_plant_without_a_linear_model():
    assert predict_peaks(resolve_scenario(_scenario('sfsi_ds_1dof.yaml'))) is None


def test_ds_design_predicts_a_scenario_and_warns(tmp_path, capsys):
    path = tmp_path / 'heavy.yaml'
    path.write_text(yaml.safe_dump(_scenario('ds_default.yaml',
                                             ds_controller={'vs.mass': 825.9})))
    args = ['--scenario', str(path), '--out', str(tmp_path)]
    assert design_main(args) == 0
    out = capsys.readouterr()
    assert 'predicted peaks' in out.out and 'EXCEEDS THE LIMIT' in out.out
    assert 'ds-design: warning: predicted peak valve_command' in out.err
    assert (tmp_path / 'design_tf.png').is_file() and 'replaced' not in out.out
    assert design_main(args) == 0
    assert '(replaced the earlier file)' in capsys.readouterr().out
    assert design_main(args + ['--vs-f', '3']) == 2
    assert "'--vs-f'" in capsys.readouterr().err
    with pytest.raises(SystemExit):                # no abbreviation slips past the check
        design_main(['--scen', str(path)])


def test_the_summary_ends_with_a_verdict_that_judges_only_a_whole_record():
    """The default test imitates its VS (force NRMSE of 1-3 %: within 5 %); the VS of 1.2 M_t
    saturates the valve and does not (its NRMSE is beyond 5 %, the line names the warning);
    a failed test and a record with bag problems are not judged at all."""
    good = run_scenario(_scenario('ds_default.yaml'))
    line = verdict_line(good, ds_metrics(good))
    assert line.startswith('verdict: the AMD imitated the VS: force NRMSE ')
    assert line.endswith('(within 5 %); PS vs imitated system NRMSE '
                         f"{100 * ds_metrics(good)['ps_accel_nrmse']:.1f} %; no warnings")
    heavy = run_scenario(_scenario('ds_default.yaml',
                                   ds_controller={'vs.mass': 1.2 * 688.24846252}))
    metrics = ds_metrics(heavy)
    assert metrics['force_nrmse'] > IMITATED_NRMSE
    assert 'did NOT imitate' in (line := verdict_line(heavy, metrics))
    assert 'beyond 5 %' in line and '1 warning(s) above' in line
    failed = dataclasses.replace(good, status='failed', reason='interlock tripped: stroke')
    assert verdict_line(failed, ds_metrics(failed)) == \
        'verdict: the test failed: interlock tripped: stroke'
    assert verdict_line(failed, ds_metrics(failed), ['interlock of ds_controller tripped']) == \
        'verdict: the test failed: interlock tripped: stroke'      # the cause, not the bag
    as_in_a_bag = dataclasses.replace(failed, reason='test failed: interlock tripped: stroke')
    assert verdict_line(as_in_a_bag, ds_metrics(failed)) == \
        'verdict: the test failed: interlock tripped: stroke'
    assert verdict_line(good, ds_metrics(good), ['samples 5..9 missing (5)']).startswith(
        'verdict: not judged: the bag is not the whole test')
