"""The chapter-4 reproduction: its checks can fail, its cases are the paper's, and the whole
command runs end to end with every check holding (the analysis issue's acceptance)."""
from types import SimpleNamespace

import numpy as np
import pytest

from ds_testbed import reproduction
from ds_testbed.reproduction import Case, cases, checks
from ds_testbed.runner import run_scenario


def test_the_cases_are_the_papers_experiments():
    by_family = {}
    for case in cases():
        by_family.setdefault(case.family, []).append(case)
    # 1: 8 VS x 2 knob settings x (linear, nonlinear); 2: 3 dampings x 2 knobs + the 2 Hz VS x 2
    assert len(by_family[1]) == 32 and len(by_family[2]) == 8
    f1 = {(dict(c.overrides)['ds_controller.vs.f_hz'], dict(c.overrides)['/**.hydraulic.kp_knob'])
          for c in by_family[1]}
    assert f1 == {(f, k) for f in (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0) for k in (0, 9)}
    assert {dict(c.overrides)['ds_controller.vs.f_hz'] for c in by_family[3]} == {5, 10, 15, 20}
    assert all(dict(c.overrides)['ds_controller.servovalve'] is False for c in by_family[3])
    assert sorted(dict(c.overrides)['ds_controller.vs.f_hz'] for c in by_family[5]) == \
        [5, 5, 7, 7, 7, 10, 10]
    # family 6: every nonlinear run has a linear twin with the same excitation and gains
    for case in by_family[6]:
        run, twin = dict(case.overrides), dict(case.twin)
        assert run['plant_sim.fidelity'] == 'nonlinear' and twin['plant_sim.fidelity'] == 'linear'
        assert {k: v for k, v in run.items() if k in twin and k != 'plant_sim.fidelity'} == \
            {k: v for k, v in twin.items() if k != 'plant_sim.fidelity'}


def _result(family, label, **values):
    return {'case': Case(family, label, 'amd_only_1dof.yaml', ()), 'status': 'finished',
            'reason': '', **values}


def _family2(saturated, ratios):
    out = []
    for knob in (0, 9):
        for zeta, sat, ratio in zip((5, 2, 1), saturated, ratios):
            out.append(_result(2, f'5 Hz, {zeta} %, K_p knob {knob}', saturated_pct=sat,
                               valve_peak_v=10.0 if sat else 8.0,
                               peak=SimpleNamespace(peak_F=ratio, peak_V=1.0)))
    return out


def _verdicts(results):
    return [ok for _family, _what, ok, _detail in checks(results, [])]


def test_family2_checks_pass_and_fail_on_the_right_evidence():
    assert all(_verdicts(_family2((0.0, 0.3, 2.0), (1.0, 0.95, 0.9))))
    # saturation already at 5 % damping, or a peak that does not drop: the checks fail
    assert not all(_verdicts(_family2((0.1, 0.3, 2.0), (1.0, 0.95, 0.9))))
    assert not all(_verdicts(_family2((0.0, 0.3, 2.0), (1.0, 0.95, 0.97))))


def _family6(knob0, knob9, off):
    out = []
    for f in (1, 3):
        for knob, rms in ((0, knob0), (9, knob9)):
            out.append(_result(6, f'{f} Hz, K_p knob {knob}, 0.001 g, friction 100 lb',
                               u_oscillation_rms=rms))
            out.append(_result(6, f'{f} Hz, K_p knob {knob}, 0.001 g, friction off',
                               u_oscillation_rms=off))
    return out


def test_family6_checks_pass_and_fail_on_the_right_evidence():
    assert all(_verdicts(_family6(2e-4, 1e-6, 1e-8)))
    assert not all(_verdicts(_family6(2e-4, 3e-4, 1e-8)))     # knob 9 oscillates more
    assert not all(_verdicts(_family6(2e-4, 1e-6, 5e-5)))     # oscillation without friction


def test_family1_prediction_and_sweep_table_checks():
    rows, results = [], []
    for f, knob, e in ((5.0, 0, 0.02), (40.0, 9, 0.15)):
        results.append(_result(1, f'{f:g} Hz, K_p knob {knob}, linear', e=e, e_predicted=e + 1e-4,
                               e_design=2 * e))
        results[-1]['case'] = Case(1, results[-1]['case'].label, 'amd_only_1dof.yaml',
                                   (('ds_controller.vs.f_hz', f), ('/**.hydraulic.kp_knob', knob)))
        rows.append({'ds_controller.vs.f_hz': f, '/**.hydraulic.kp_knob': float(knob),
                     'frf_complex_error_pct': float(f'{100 * e:.6g}')})   # as in results.csv
    assert all(ok for *_, ok, _ in checks(results, rows))
    rows[1]['frf_complex_error_pct'] = 16.0                   # the table disagrees with the run
    assert not all(ok for *_, ok, _ in checks(results, rows))
    assert not all(ok for *_, ok, _ in checks(results, rows[:1]))   # a row is missing
    rows[1]['frf_complex_error_pct'] = 15.0
    results[0]['e_predicted'] = 0.03                          # the run disagrees with the design
    assert sum(not ok for *_, ok, _ in checks(results, rows)) == 1


def test_sampled_loop_prediction_matches_a_short_linear_run():
    """The prediction the family-1 check relies on, against the simulator itself."""
    case = Case(1, '20 Hz', 'amd_only_1dof.yaml',
                (('ds_controller.vs.f_hz', 20.0),))
    out = reproduction.run_case(case)
    assert out['status'] == 'finished'
    predicted = reproduction.sampled_loop_prediction(run_scenario(case.scenario()),
                                                     out['freq'])
    m = (out['freq'] >= out['band'][0]) & (out['freq'] <= out['band'][1])
    assert np.max(np.abs(out['H'][m] - predicted[m])) / np.max(np.abs(out['V'][m])) < 2e-3


@pytest.mark.parametrize('argv', [['--families', '7'], ['--families', 'x'], ['--workers', '0']])
def test_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        reproduction.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert ('families' in err) or ('workers' in err)


def test_the_reproduction_runs_end_to_end_and_its_checks_hold(tmp_path):
    code = reproduction.main(['--out', str(tmp_path)])
    report = (tmp_path / 'reproduction.md').read_text()
    assert code == 0, report
    assert 'FAIL' not in report
    for name in ('fig4_7-4_9_kp0.png', 'fig4_11_kp0.png', 'fig4_13.png', 'fig4_14.png',
                 'fig4_15-4_16.png', 'fig4_19.png', 'fig4_20-4_21.png', 'fig4_24.png'):
        assert (tmp_path / 'reproduction' / name).stat().st_size > 10_000, name
    # 16 prediction checks, the sweep table, 4 saturation/peak and 4 limit-cycle checks
    assert report.count('| pass |') >= 25
