"""ds_testbed.analyze: the cases a test is judged by, and the channels and targets chosen."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from ds_sim.params import ParameterError
from ds_testbed.analyze import frf_cases
from ds_testbed.runner import run_scenario

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def _run(tmp_path, base, **sections):
    data = yaml.safe_load((CONFIG / base).read_text())
    for node, params in sections.items():
        data[node]['ros__parameters'] = {**(data[node]['ros__parameters'] or {}), **params}
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(data))
    return run_scenario(path)


@pytest.fixture(scope='module')
def ds_multisine(tmp_path_factory):
    return _run(tmp_path_factory.mktemp('ms'), 'ds_multisine.yaml',
                signal_generator={'table.periods': 2})


def test_default_target_of_a_ds_test_is_the_imitated_system(ds_multisine):
    (case,) = frf_cases(ds_multisine)
    assert case.name == 'a_g -> PS acceleration (DS vs imitated system, eq. 4.25)'
    assert case.unit == '-'


def test_vs_target_on_the_ps_compares_the_measured_w_with_the_amd_force(ds_multisine):
    """target 'vs' with the PS: w is the DS controller's measured channel (ps_accel), the output
    the AMD force, -load_cell."""
    (case,) = frf_cases(ds_multisine, target='vs')
    assert case.name == 'ps_accel -> amd_force (AMD + controller vs H_Fw^VS)'
    assert case.unit == 'N/(m/s^2)'
    assert (case.u == ds_multisine.channel('ps_accel')).all()
    assert (case.y == -ds_multisine.channel('load_cell')).all()


@pytest.mark.parametrize('kw,name', [({'target': 'eq_3_14'}, 'target'),
                                     ({'input_channel': 'tilt'}, 'input_channel'),
                                     ({'target': 'vs', 'output_channel': 'load_cel'},
                                      'output_channel')])
def test_targets_and_channels_that_do_not_fit_are_refused_by_name(ds_multisine, kw, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        frf_cases(ds_multisine, **kw)


def test_a_channel_the_plant_lacks_is_refused_by_name(tmp_path):
    result = _run(tmp_path, 'amd_only_1dof.yaml', signal_generator={'table.periods': 2})
    with pytest.raises(ParameterError, match="'input_channel' = 'ps_accel'"):
        frf_cases(result, input_channel='ps_accel')


def test_time_history_metrics_find_a_known_delay_and_the_filter_removes_high_frequency_error(
        ds_multisine):
    """Measured = the VS force delayed by 7 samples, plus a 200 Hz sine of 10 % of its std:
    the cross-correlation delay is 7 samples, the FEI amplitude 1 and its equivalent delay
    7 samples too (a pure delay has phase -2 pi f tau at every line); the raw J2 carries the
    sine (100 * 0.1 * std / sqrt(2)-ish on top of the delay error), the 25 Hz low-passed J2
    only the delay error."""
    import numpy as np
    from ds_testbed.report import ds_metrics, time_history_metrics
    fs = ds_multisine.fs
    m = ds_metrics(ds_multisine)
    target = m['force_vs']
    delayed = np.concatenate([np.zeros(7), target[:-7]])
    sine = 0.1 * np.std(target) * np.sin(2 * np.pi * 200.0 * np.arange(target.size) / fs)
    metrics = {'force_amd': delayed + sine, 'force_vs': target}
    raw, low = time_history_metrics(ds_multisine, metrics, (1.0, 100.0), delay_window_s=0.02)
    assert raw.filtered == 'raw' and low.filtered == 'low-pass 25 Hz'
    for h in (raw, low):
        assert abs(h.delay_s * fs - 7.0) < 0.05
        assert abs(h.fei.delay_s * fs - 7.0) < 0.1
        assert abs(h.fei.amplitude - 1.0) < 0.01
    delay_only = time_history_metrics(ds_multisine, {'force_amd': delayed, 'force_vs': target},
                                      (1.0, 100.0))[1]
    assert low.j2 == pytest.approx(delay_only.j2, rel=0.01)
    expected_raw = np.hypot(delay_only.j2, 100 * 0.1 / np.sqrt(2))
    assert raw.j2 == pytest.approx(expected_raw, rel=0.05)


def test_report_nrmse_is_j2_as_a_fraction(ds_multisine):
    from ds_testbed.metrics import nrmse_j2
    from ds_testbed.report import ds_metrics
    m = ds_metrics(ds_multisine)
    assert m['ps_accel_nrmse'] == nrmse_j2(m['ps_accel'], m['ps_accel_imitated']) / 100
    with pytest.raises(ParameterError, match='delay_window_s'):
        from ds_testbed.report import time_history_metrics
        time_history_metrics(ds_multisine, m, (1.0, 100.0), delay_window_s=0.0)


def test_a_record_is_judged_only_where_it_excites_and_the_estimate_holds():
    """El Centro (compressed 3x) has no energy above about 70 Hz, and the imitated system's
    3.3 Hz mode is sharper than the Welch resolution: the FRF is judged on the lines with the
    input within 30 dB of its peak, coherence >= 0.9, off that mode, and says so (before:
    0.5-512 Hz, e = 54.5 %, |H| error 33.5 dB, phase 179 deg); the same test on a multisine,
    judged on its excited lines, is as good."""
    from ds_testbed.analyze import MIN_COHERENCE, compare_cases
    result = run_scenario(CONFIG / 'ds_default.yaml')
    comparison, = compare_cases(result, frf_cases(result))
    est = comparison.estimate
    judged = (est.freq >= comparison.band[0]) & (est.freq <= comparison.band[1])
    assert comparison.band[1] < 80.0 and 0 < comparison.magnitude.n_lines < judged.sum()
    assert 'lines judged' in comparison.line() and 'coherence >= 0.9' in comparison.line()
    assert comparison.error < 0.15 and comparison.magnitude.max < 3.0
    assert comparison.phase.max < 30.0
    coherence = np.squeeze(est.coherence)
    judged_lines = [f for f in est.freq[judged] if coherence[np.searchsorted(est.freq, f)]
                    >= MIN_COHERENCE]
    assert len(judged_lines) >= comparison.magnitude.n_lines       # none below the threshold


def test_the_analyser_can_name_every_channel_of_every_plant_with_its_unit():
    """One channel list (ds_sim.channels): every fixed channel of every plant is an input and
    an output the FRF can be asked for, and each has a unit, the soil channels included."""
    from ds_sim.channels import PLANT_CHANNELS, channel_unit
    from ds_testbed.analyze import INPUTS, OUTPUTS, frf_unit
    every = {c for channels in PLANT_CHANNELS.values() for c in channels}
    assert every <= set(INPUTS) and every <= set(OUTPUTS)
    assert frf_unit('table_accel', 'cap_accel') == '-'
    assert frf_unit('cap_accel', 'pile_head_moment') == 'N m/(m/s^2)'
    assert frf_unit('table_accel', 'soil_ru_1500mm') == '1/(m/s^2)'
    assert frf_unit('soil_ru_1500mm', 'cap_disp') == 'm'
    assert channel_unit('soil_tau_250mm') == 'Pa' and channel_unit('no_such') is None
