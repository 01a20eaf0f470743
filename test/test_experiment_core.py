"""The ROS-free experiment layer: interlock, scenario parameters, in-process runner."""
from pathlib import Path

import numpy as np
import pytest

from ds_controller.safety import Interlock, SafetyLimits
from ds_sim.params import ParameterError
from ds_testbed.report import ds_metrics
from ds_testbed.runner import resolve_scenario, run_scenario
from ds_testbed.scenario import load_scenario, resolve
from ds_testbed.timing import sample_index, sample_time_ns

CONFIG = Path(__file__).resolve().parent.parent / 'config'
FS = 1024.0


def test_interlock_trip_ramps_to_zero_and_latches():
    lock = Interlock(SafetyLimits(stroke=0.05, rate=10.0, ramp_time=0.1), FS)
    ramp_in = [0.04 * min(1.0, k / 200) for k in range(300)]
    out = [lock.step(u) for u in ramp_in]
    assert not lock.tripped and out[-1] == pytest.approx(0.04)
    after = [lock.step(0.06) for _ in range(200)]        # beyond the stroke limit
    assert lock.tripped and 'stroke' in lock.reason and 'sample 300' in lock.reason
    steps = np.abs(np.diff([out[-1]] + after))
    assert np.max(steps) <= 0.04 / (0.1 * FS) * 1.0001    # a ramp, never a step
    assert after[-1] == 0.0 and after[int(0.1 * FS) + 1] == 0.0
    assert lock.step(0.0) == 0.0 and lock.step(0.01) == 0.0   # latched
    lock.reset()
    assert lock.step(0.005) == 0.005 and not lock.tripped


def test_a_trip_from_outside_ramps_from_the_last_command_and_keeps_its_first_reason():
    lock = Interlock(SafetyLimits(rate=100.0, ramp_time=0.1), FS)
    for _ in range(10):
        lock.step(0.02)
    assert not lock.tripped
    lock.trip('no sensor frame for 0.1 s (frame_timeout)')
    lock.trip('a later reason')
    assert lock.tripped and lock.reason == 'no sensor frame for 0.1 s (frame_timeout)'
    after = [lock.step(0.02) for _ in range(int(0.1 * FS) + 2)]
    assert max(np.abs(np.diff([0.02] + after))) <= 0.02 / (0.1 * FS) * 1.0001
    assert after[0] < 0.02 and after[-1] == 0.0 and lock.step(0.01) == 0.0


@pytest.mark.parametrize('kwargs,word', [({'u': float('nan')}, 'not a number'),
                                         ({'u': 0.0, 'force': 3e4}, 'force'),
                                         ({'u': 0.0, 'lvdt': 0.08}, 'lvdt')])
def test_interlock_reasons(kwargs, word):
    lock = Interlock(SafetyLimits(), FS)
    lock.step(**kwargs)
    assert lock.tripped and word in lock.reason


def test_interlock_rate_limit():
    lock = Interlock(SafetyLimits(rate=1.0), FS)
    lock.step(0.5 / FS)                       # 0.5 m/s: fine
    assert not lock.tripped
    lock.step(2.0 / FS)                       # 1.5 m/s
    assert lock.tripped and 'rate' in lock.reason


def test_interlock_rate_is_over_the_samples_between_commands():
    """A caller that skips samples (the bridge drops late commands) sets k: a change of 1.5
    m/s worth of one sample, spread over 2 samples, is 0.75 m/s."""
    lock = Interlock(SafetyLimits(rate=1.0), FS)
    lock.step(0.0)                            # sample 0
    lock.k = 2                                # sample 1 was dropped
    lock.step(1.5 / FS)
    assert not lock.tripped
    lock.k = 3
    lock.step(3.0 / FS)                       # 1.5 m/s over one sample
    assert lock.tripped and 'rate 1.5' in lock.reason


def test_skipped_samples_advance_the_controller_as_if_w_were_held():
    """The DS controller on the wall clock skips frames it never took: its filter and the
    interlock's sample count advance over them with w held, so the next command is the one a
    controller fed w held over the gap would give."""
    from ds_testbed.build import build_ds_controller
    params, groups = resolve_scenario(CONFIG / 'ds_default.yaml')['ds_controller']
    skipping, stepping = build_ds_controller(params, groups), build_ds_controller(params, groups)
    w = 0.3 * np.sin(np.arange(40) / 5.0)
    for k in range(20):
        skipping.step(w[k]), stepping.step(w[k])
    skipping.skip(w[19], 5)
    for _ in range(5):
        stepping.step(w[19])
    assert skipping.interlock.k == stepping.interlock.k == 25
    for k in range(25, 40):
        assert skipping.step(w[k]) == pytest.approx(stepping.step(w[k]), abs=1e-15)


def test_sample_clock_is_exact_from_k():
    for k in (0, 1, 3, 1023, 1024, 10 ** 7 + 5):
        assert sample_index(sample_time_ns(k, FS), FS) == k
    assert sample_time_ns(1024, FS) == 1_000_000_000


def test_scenario_refuses_unknown_parameter_by_name(tmp_path):
    bad = tmp_path / 's.yaml'
    bad.write_text('plant_sim:\n  ros__parameters:\n    fidelty: linear\n')
    with pytest.raises(ParameterError, match='plant_sim.fidelty'):
        resolve('plant_sim', load_scenario(bad)['plant_sim'])


@pytest.mark.parametrize('body,name', [
    ('plant_sim:\n  ros__parameters:\n    plant: tower\n', 'plant'),
    ('plant_sim:\n  ros__parameters:\n    fs: 10.0\n', 'fs'),
    ('plant_sim:\n  ros__parameters:\n    ps.mass: -5.0\n', 'mass'),
    ('ds_controller:\n  ros__parameters:\n    vs.f_hz: -5.0\n', 'f_hz'),
    ('plant_sim:\n  ros__parameters:\n    fs: 2048.0\n', 'fs'),
    ('signal_generator:\n  ros__parameters:\n    table.type: none\n', 'table.type'),
])
def test_bad_scenarios_are_refused_before_running(tmp_path, body, name):
    base = (CONFIG / 'ds_default.yaml').read_text()
    path = tmp_path / 's.yaml'
    # later sections of the same node override the default's (YAML: last key wins is not
    # guaranteed), so write the override into a merged file
    import yaml
    data = yaml.safe_load(base)
    for node, sec in yaml.safe_load(body).items():
        data.setdefault(node, {'ros__parameters': {}})['ros__parameters'].update(
            sec['ros__parameters'])
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match=name):
        run_scenario(path)


def test_default_scenario_in_process_meets_the_paper_claims():
    """Section 4.5.3 in simulation: the AMD force tracks the VS force from the measured w
    (NRMSE <= 5 %), the PS acceleration tracks the imitated system, and 0.9 g keeps the valve
    command just under saturation."""
    result = run_scenario(CONFIG / 'ds_default.yaml')
    assert result.status == 'finished'
    m = ds_metrics(result)
    assert m['force_nrmse'] <= 0.05
    assert m['ps_accel_nrmse'] <= 0.10
    assert m['ps_accel_peak'] == pytest.approx(m['ps_accel_peak_imitated'], rel=0.05)
    assert 8.0 < m['valve_peak_v'] < 10.0
    assert abs(result.channel('table_accel')).max() == pytest.approx(8.826)   # 0.9 g


def test_in_process_runner_is_deterministic():
    a = run_scenario(CONFIG / 'ds_default.yaml')
    b = run_scenario(CONFIG / 'ds_default.yaml')
    assert np.array_equal(a.frames, b.frames)
    assert np.array_equal(a.program_command, b.program_command)


def test_characterisation_scenario_drives_the_reference_with_the_controller_off():
    """controller: none: the program command is the open-loop reference, sample for sample."""
    from ds_testbed.excitation import build_excitation
    result = run_scenario(CONFIG / 'amd_characterisation.yaml')
    assert result.status == 'finished'
    excitation = build_excitation(*result.resolved['signal_generator'])
    np.testing.assert_array_equal(result.program_command, excitation.reference)
    lvdt = result.channel('lvdt')
    assert 0.5 * 0.00254 < np.max(np.abs(lvdt)) < 2 * 0.00254     # the AMD follows it


@pytest.mark.parametrize('name', ['ds_multisine', 'amd_only_1dof', 'ds_realtime'])
def test_every_scenario_runs_in_process_within_the_limits(name):
    result = run_scenario(CONFIG / f'{name}.yaml')
    assert result.status == 'finished'
    m = ds_metrics(result)
    assert m['force_nrmse'] <= 0.05 and m['valve_peak_v'] < 10.0


@pytest.mark.parametrize('hydraulic,name', [({'kp': 1e-8}, 'hydraulic.ke'),
                                            ({'ke': 500.0}, 'hydraulic.kp'),
                                            ({'ke': 500.0, 'kp': 1e-8, 'ke_knob': 2}, 'ke_knob'),
                                            ({'kd': 5.0}, 'hydraulic.kd')])
def test_gains_are_given_whole_or_refused(hydraulic, name):
    """No gain is left to a default: SI gains come in pairs, and K_d (no velocity sensor on
    the testbed) is refused for the runner and the nodes alike."""
    from ds_testbed.testbed_file import hydraulic_gains
    with pytest.raises(ParameterError, match=name):
        hydraulic_gains({}, {'hydraulic': hydraulic})


def test_gains_in_si_replace_the_files_knobs():
    from ds_testbed.testbed_file import hydraulic_gains
    g = hydraulic_gains({}, {'hydraulic': {'ke': 500.0, 'kp': 1e-8}})
    assert (g.ke, g.kp) == (500.0, 1e-8)
    g = hydraulic_gains({}, {'hydraulic': {'kp_knob': 9}})
    assert g.kp == pytest.approx(0.00283 / 6894.757293168361)


def test_a_scenario_given_as_a_mapping_resolves_as_its_file():
    import yaml
    from ds_testbed.scenario import config_dir
    path = config_dir() / 'ds_default.yaml'
    data = yaml.safe_load(path.read_text())
    assert resolve_scenario(data) == resolve_scenario(path)
    with pytest.raises(ParameterError, match="'scenario:plant_sim'"):
        load_scenario({'plant_sim': {'plant': 'amd_ps'}})
