"""The chapter-4 reproduction: its checks can fail, its cases are the paper's, and the whole
command runs end to end with every check holding (the analysis issue's acceptance); the tests
that read its outputs share one run (`reproduced`)."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from ds_sim.amd_ps import imitated_two_dof
from ds_sim.units import G
from ds_testbed import reproduction
from ds_testbed.reproduction import (AGREES, DEFAULT_READING, DISAGREES, QUALITATIVELY, READINGS,
                                     Case, cases, checks, statement_verdicts)
from ds_testbed import build
from ds_testbed.runner import resolve_scenario, run_scenario


def test_the_cases_are_the_papers_experiments():
    by_family = {}
    for case in cases():
        by_family.setdefault(case.family, []).append(case)
    # 1: 8 VS x 2 knob settings x (linear, nonlinear); 2: per reading of "0.5 g", 3 dampings x
    # 2 knobs, the 2 Hz VS of Fig. 4.13b and d, the 35 and 40 Hz VS
    assert len(by_family[1]) == 32 and len(by_family[2]) == 10 * len(READINGS)
    f1 = {(dict(c.overrides)['ds_controller.vs.f_hz'], dict(c.overrides)['/**.hydraulic.kp_knob'])
          for c in by_family[1]}
    assert f1 == {(f, k) for f in (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0) for k in (0, 9)}
    assert {dict(c.overrides)['ds_controller.vs.f_hz'] for c in by_family[3]} == {5, 10, 15, 20}
    assert all(dict(c.overrides)['ds_controller.servovalve'] is False for c in by_family[3])
    assert sorted(dict(c.overrides)['ds_controller.vs.f_hz'] for c in by_family[5]) == \
        [5, 5, 7, 7, 7, 10, 10]
    # family 9: the three knob settings of 3.5.2.2 on the AMD alone, K_p 0 and 9 on the PS
    knobs = {(c.label.split(',')[0], dict(c.overrides)['/**.hydraulic.ke_knob'],
              dict(c.overrides)['/**.hydraulic.kp_knob']) for c in by_family[9]}
    assert {(k, p) for where, k, p in knobs if where == 'AMD alone'} == {(1, 0), (2, 5), (1, 9)}
    assert {(k, p) for where, k, p in knobs if where == 'AMD on the PS'} == {(1, 0), (1, 9)}
    # families 6 and 9: every nonlinear run has a linear twin with the same excitation and gains
    for case in by_family[6] + by_family[9]:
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
            out.append(_result(2, reproduction.saturation_label(5, zeta, knob, DEFAULT_READING),
                               saturated_pct=sat,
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


def _paper_like(changes=None):
    """Family-2 results of one reading as the paper describes its rig (section 4.4.1.1)."""
    def run(valve, cycles, ratio=1.0, h3=10.0, force=0.0):
        return {'status': 'finished', 'reason': '', 'valve_peak_v': valve,
                'saturated_pct': cycles / 10, 'saturated_cycles_pct': cycles,
                'longest_saturation_s': cycles / 10, 'peak': SimpleNamespace(peak_F=ratio,
                                                                            peak_V=1.0),
                'third_harmonic_db': h3, 'vs_force_peak': force, 'force_rating': 24465.0,
                'force_supply': 28021.0}
    runs = {(5, 5, 0): run(5.0, 0.0), (5, 5, 9): run(5.0, 0.0),
            (5, 2, 0): run(10.0, 3.0, 0.9), (5, 2, 9): run(10.0, 3.0, 0.9),
            (5, 1, 0): run(10.0, 40.0, 0.7, 30.0), (5, 1, 9): run(10.0, 40.0, 0.7, 30.0),
            (2, 5, 0): run(10.0, 30.0), (2, 2, 9): run(10.0, 50.0),
            (35, 5, 0): run(3.0, 0.0, force=20e3), (40, 5, 0): run(3.0, 0.0, force=21e3)}
    for key, values in (changes or {}).items():
        runs[key] = {**runs[key], **values}
    return [verdict for _measured, verdict in statement_verdicts(runs)]


def test_statement_verdicts_follow_the_evidence():
    assert _paper_like() == [AGREES] * 5
    # the 5 % valve at 84 %: only qualitatively 50 %; saturating at 5 %: the first two fail
    assert _paper_like({(5, 5, 0): {'valve_peak_v': 8.4}})[0] == QUALITATIVELY
    saturated = _paper_like({(5, 5, 9): {'valve_peak_v': 10.0, 'saturated_pct': 1.0}})
    assert saturated[:2] == [DISAGREES, QUALITATIVELY]
    # 1 %: short saturation is qualitative; a peak no lower than at 2 % disagrees
    assert _paper_like({(5, 1, 9): {'saturated_cycles_pct': 9.0}})[2] == QUALITATIVELY
    assert _paper_like({(5, 1, 9): {'peak': SimpleNamespace(peak_F=0.95, peak_V=1.0)}})[2] \
        == DISAGREES
    # the 2 Hz VS saturating in one panel only; a trip there
    assert _paper_like({(2, 5, 0): {'saturated_cycles_pct': 0.0}})[3] == QUALITATIVELY
    assert _paper_like({(2, 2, 9): {'status': 'tripped', 'reason': 'stroke'}})[3] == DISAGREES
    # the 40 Hz target beyond the rating, beyond A_p P_S; a trip within the rating
    assert _paper_like({(40, 5, 0): {'vs_force_peak': 26e3}})[4] == QUALITATIVELY
    assert _paper_like({(40, 5, 0): {'vs_force_peak': 29e3}})[4] == DISAGREES
    assert _paper_like({(40, 5, 0): {'status': 'tripped', 'reason': 'rate'}})[4] == \
        QUALITATIVELY


def _run2(f, zeta, knob, amplitude_g, convention='peak'):
    case = next(c for c in cases() if c.label == reproduction.saturation_label(
        f, zeta, knob, DEFAULT_READING))
    overrides = dict(case.overrides)
    overrides['signal_generator.table.amplitude'] = amplitude_g * G
    overrides['signal_generator.table.amplitude_convention'] = convention
    out = reproduction.run_case(Case(2, case.label, case.base, tuple(overrides.items())))
    assert out['status'] == 'finished', out['reason']
    return out


@pytest.mark.slow
def test_saturation_pattern_of_the_paper_amplitude_as_a_peak():
    """0.5 g as the peak (the scenarios' meaning), K_p knob 9 (Fig. 4.12): no saturation at
    5 %, a little at 2 %, more and longer at 1 % with a lower peak and a larger third harmonic;
    the 2 Hz VS at 2 % saturating for whole seconds."""
    five, two, one = (_run2(5, z, 9, 0.5) for z in (5, 2, 1))
    assert 0.6 * 10.0 < five['valve_peak_v'] < 0.95 * 10.0 and five['saturated_pct'] == 0.0
    assert 0.0 < two['saturated_cycles_pct'] <= 10.0
    assert one['saturated_cycles_pct'] > 1.5 * two['saturated_cycles_pct']
    assert one['longest_saturation_s'] > two['longest_saturation_s']
    ratio = [r['peak'].peak_F / r['peak'].peak_V for r in (five, two, one)]
    assert ratio[2] < ratio[1] <= ratio[0] and ratio[2] < 0.95
    assert one['third_harmonic_db'] > five['third_harmonic_db'] + 10.0
    slow = _run2(2, 2, 9, 0.5)
    assert slow['saturated_cycles_pct'] >= 20.0 and slow['longest_saturation_s'] >= 1.0


@pytest.mark.slow
def test_no_amplitude_convention_gives_the_papers_valve_growth_from_5_to_2_percent():
    """A convention only scales the table motion: below saturation the 2 % VS's valve peak is
    the same multiple of the 5 % VS's at any scale, and well below the paper's (50 % of
    saturation at 5 %, saturating at 2 %: at least 1/0.6 with the report's bounds)."""
    growth = []
    for amplitude in (0.2, 0.3):
        five, two = (_run2(5, z, 0, amplitude) for z in (5, 2))
        assert two['saturated_pct'] == 0.0
        growth.append(two['valve_peak_v'] / five['valve_peak_v'])
    assert growth[1] == pytest.approx(growth[0], rel=0.05)
    assert growth[0] < 1.0 / reproduction.HALF_VALVE[1] * 100.0


def test_the_rms_reading_scales_the_target_force_by_the_crest_factor():
    peak, rms = (_run2(35, 5, 0, 0.2, c) for c in ('peak', 'rms'))
    scenario = Case(2, '', 'amd_only_1dof.yaml', ()).scenario()
    crest = reproduction.build_excitation(*resolve_scenario(scenario)['signal_generator']) \
        .signals['table'].metadata['crest_factor']
    assert rms['vs_force_peak'] / peak['vs_force_peak'] == pytest.approx(crest, rel=1e-9)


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


def _family6_verdicts(changes=None):
    """Family 6's verdicts from results with the rms of u - u_linear [m] the paper's findings
    give (a cycle with knob 0, smaller with knob 9, none without friction), with `changes`."""
    rms = {(k, a, fr): {0: 2e-4, 9: 1e-6}[k] if fr == '100 lb' else 1e-8
           for k in (0, 9) for a, fr in (('0.001', '100 lb'), ('0.001', 'off'),
                                         ('0.01', '100 lb'))}
    rms.update(changes or {})
    results = [_result(6, f'{f} Hz, K_p knob {k}, {a} g, friction {fr}', u_oscillation_rms=x)
               for f in (1, 3) for (k, a, fr), x in rms.items()]
    return reproduction.family6_verdicts(results)


def test_family6_verdicts_follow_the_evidence_and_name_the_cause():
    assert [v for _s, _m, v, _c in _family6_verdicts()] == [AGREES] * 3
    # knob 9 ends in a larger cycle after the larger excitation: qualitative, with its cause
    later = _family6_verdicts({(9, '0.01', '100 lb'): 6e-4})[1]
    assert later[2] == QUALITATIVELY and 'attractor' in later[3]
    # an oscillation as large without friction: friction is not the source
    assert _family6_verdicts({(0, '0.001', 'off'): 1e-4})[0][2] == DISAGREES


def test_band_deviation_is_the_rms_of_the_magnitude_error_in_the_band():
    freq = np.arange(1.0, 50.0, 0.25)
    V = np.ones(freq.size, dtype=complex)
    H = V.copy()
    H[(freq >= 20) & (freq <= 40)] = 10 ** (6 / 20)       # +6 dB over the whole band
    H[np.argmin(np.abs(freq - 30))] = 10 ** (40 / 20)     # one harmonic line
    r = {'H': H, 'V': V, 'freq': freq, 'band': (1.0, 49.75)}
    n = np.count_nonzero((freq >= 20) & (freq <= 40))
    expected = np.sqrt(((n - 1) * 6.0 ** 2 + 40.0 ** 2) / n)
    assert reproduction.band_deviation_db(r, 20, 40) == pytest.approx(expected, rel=1e-9)
    assert reproduction.band_deviation_db(r, 1, 10) == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(reproduction.band_deviation_db(r, 60, 70))


def _second_order(freq, f_n, zeta):
    s = 2j * np.pi * freq
    w = 2 * np.pi * f_n
    return w ** 2 / (s ** 2 + 2 * zeta * w * s + w ** 2)


def test_parabolic_peak_and_resonances_find_the_modes_not_the_distortion_lines():
    freq = np.arange(0.25, 128.0, 0.25)
    H = _second_order(freq, 27.1, 0.14) + 0.05 * _second_order(freq, 60.0, 0.02)
    f_peak, height = reproduction.parabolic_peak(freq, H, (15.0, 45.0))
    fine = np.linspace(15.0, 45.0, 300001)
    exact = np.abs(_second_order(fine, 27.1, 0.14) + 0.05 * _second_order(fine, 60.0, 0.02))
    assert f_peak == pytest.approx(fine[np.argmax(exact)], abs=0.02)
    assert height == pytest.approx(exact.max(), rel=1e-3)
    assert all(np.isnan(reproduction.parabolic_peak(freq, H, (30.0, 45.0))))   # an edge
    distorted = H * np.where((freq > 70) & (np.arange(freq.size) % 2 == 0), 10 ** (7 / 20), 1)
    found = reproduction.resonances(freq, distorted)
    assert found == pytest.approx([26.5, 60.0], abs=0.5)


def _family9_pair(small_off_db=0.0, large_peak=0.9):
    """Family 9's two AMD-alone tests at knobs (1, 0) as `model_checks` reads them: the
    nonlinear model `small_off_db` off eq. 3.14 at 0.025 in, its peak at 0.1 in `large_peak`
    times that at 0.025 in; eq. 3.14 the same at both amplitudes."""
    freq = np.arange(0.25, 128.0, 0.25)
    linear = {o: _second_order(freq, 27.0, 0.14) for o in ('lvdt', 'delta_p', 'amd_accel')}
    out = []
    for amplitude, off in ((0.1, 0.0), (0.025, small_off_db)):
        model = {o: H * 10 ** (off / 20) for o, H in linear.items()}
        out.append(_result(9, reproduction._setting(1, 0, amplitude), frf={
            'rig': (freq, model), 'model': (freq, model), 'eq_3_14': (freq, linear)},
            model_oil=large_peak if amplitude == 0.1 else 1.0, eq_3_14_oil=1.0))
    return out


def test_family9_checks_pass_and_fail_on_the_right_evidence():
    assert [ok for *_, ok, _ in reproduction.model_checks(_family9_pair())] == [True, True]
    # the model off the linear one at small amplitude; its peak not falling with amplitude
    assert [ok for *_, ok, _ in reproduction.model_checks(_family9_pair(1.0))] == [False, True]
    assert [ok for *_, ok, _ in reproduction.model_checks(_family9_pair(0.0, 1.1))] == \
        [True, False]


def _family9_tests(changes=None):
    """Family 9's nine tests as `model_verdicts` reads them, with the numbers the paper
    describes (eq. 3.14 within 1 dB of the rig, eq. 3.13 well off, the nonlinear model's
    peak 2 dB off at K_p 0 and less as K_p grows, a discrepancy over 20-100 Hz under table
    motion); `changes` = {label: {key: value}}."""
    freq = np.arange(0.25, 128.0, 0.25)
    out = []
    for case in reproduction.model_cases():
        knobs = reproduction._knob_text({'case': case})
        outputs = ('lvdt', 'delta_p', 'amd_accel') + (('ps_accel',) if 'PS' in case.label
                                                      else ())
        H = {o: _second_order(freq, 27.0, 0.14) for o in outputs}
        r = {'frf': {m: (freq, H) for m in reproduction.MODELS}, 'rig_oil': 1.0,
             'rig_oil_hz': 27.0, 'rig_ps_hz': 3.9, 'eq_3_14_ps_hz': 3.9}
        for m, err in (('model', 1.0), ('eq_3_14', 1.0), ('eq_3_13', 8.0)):
            gap = {'(1, 0)': 2.0, '(2, 5)': 1.5, '(1, 9)': 1.2}[knobs] if m == 'model' else 0.5
            r.update({f'{m}_oil': 10 ** (gap / 20), f'{m}_oil_hz': 27.0})
            r.update({f'{m}_{o}_{band}_db': err for o in outputs for band in ('err', 'low')})
            r.update({f'{m}_{o}_high_db': 6.0 for o in outputs})
        r['eq_3_13_delta_p_err_db'] += 1.0 if '(1, 9)' in knobs else 0.0
        r['eq_3_13_lvdt_err_db'] += 3.0 if '(1, 9)' in knobs and 'on the PS' in case.label \
            else 0.0
        r.update((changes or {}).get(case.label, {}))
        out.append(_result(9, case.label, **r))
        out[-1]['case'] = case
    return out


def _family9_verdicts(changes=None):
    return [v for _s, _m, v, _c in reproduction.model_verdicts(_family9_tests(changes))]


def test_family9_verdicts_follow_the_evidence():
    assert _family9_verdicts() == [AGREES] * 7 + [QUALITATIVELY]     # rotation: not simulated
    alone = reproduction._setting(1, 0)
    # eq. 3.13 better in one output; a second resonance; the rig 2 dB off eq. 3.14
    assert _family9_verdicts({alone: {'eq_3_13_lvdt_err_db': 0.5}})[0] == DISAGREES
    freq = np.arange(0.25, 128.0, 0.25)
    two = {o: _second_order(freq, 27.0, 0.14) + _second_order(freq, 70.0, 0.01)
           for o in ('lvdt', 'delta_p', 'amd_accel')}
    assert _family9_verdicts({alone: {'frf': {m: (freq, two) for m in reproduction.MODELS}}}
                             )[1] == DISAGREES
    assert _family9_verdicts({alone: {'eq_3_14_oil': 10 ** (2 / 20)}})[2] == QUALITATIVELY
    # the nonlinear model's misfit within 1 dB, or no smaller at higher K_p
    within = {reproduction._setting(*k): {'model_oil': 10 ** (db / 20)}
              for k, db in (((1, 0), 0.9), ((2, 5), 0.7), ((1, 9), 0.5))}
    assert _family9_verdicts(within)[3] == QUALITATIVELY
    assert _family9_verdicts({alone: {'model_oil': 10 ** (1.4 / 20)}})[3] == DISAGREES
    assert _family9_verdicts({reproduction._setting(1, 9): {'model_oil': 10 ** (1.6 / 20)}}
                             )[4] == DISAGREES
    # on the bearings, eq. 3.14 improving less at K_p 9 than at 0
    assert _family9_verdicts({'AMD on the PS, knobs (1, 9), u 0.1 in': {
        f'eq_3_13_{o}_err_db': 6.0 for o in ('lvdt', 'delta_p', 'amd_accel', 'ps_accel')}}
        )[6] == QUALITATIVELY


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


@pytest.mark.parametrize('argv', [['--families', '11'], ['--families', 'x'], ['--workers', '0']])
def test_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        reproduction.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert ('families' in err) or ('workers' in err)


@pytest.fixture(scope='module')
def reproduced(tmp_path_factory):
    """One run of the whole reproduction (`ds-reproduce --out DIR`), shared by the tests that
    read its report and `reproduction/results.json`."""
    out = tmp_path_factory.mktemp('reproduction')
    code = reproduction.main(['--out', str(out)])
    return SimpleNamespace(code=code, out=out, report=(out / 'reproduction.md').read_text(),
                           results=json.loads((out / 'reproduction' / 'results.json')
                                              .read_text()))


def _case(reproduced, family, label):
    found = [c for c in reproduced.results['cases'] if c['family'] == family
             and c['label'] == label]
    assert len(found) == 1, (family, label)
    return found[0]


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_the_reproduction_runs_end_to_end_and_its_checks_hold(reproduced):
    assert reproduced.code == 0, reproduced.report
    assert 'FAIL' not in reproduced.report
    for name in ('fig4_7-4_9_kp0.png', 'fig4_11_kp0.png', 'fig4_13.png', 'fig4_14.png',
                 'fig4_15-4_16.png', 'fig4_19.png', 'fig4_20-4_21.png', 'fig4_24.png',
                 'bearings_fig4_19.png', 'fig3_33.png', 'fig3_35-3_40.png', 'fig3_41.png',
                 'fig3_48-3_52.png', 'fig3_36_amplitude.png'):
        assert (reproduced.out / 'reproduction' / name).stat().st_size > 10_000, name
    # 16 prediction checks, the sweep table, 4 saturation/peak and 4 limit-cycle checks
    assert reproduced.report.count('| pass |') >= 25
    # results.json holds every case the command ran, with its outcome
    assert [(c['family'], c['label']) for c in reproduced.results['cases']] == \
        [(c.family, c.label) for c in cases()]
    assert all(c['status'] in ('finished', 'tripped') for c in reproduced.results['cases'])


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_every_family_ends_with_its_verdict_table_and_each_difference_has_a_cause(reproduced):
    """Issue 18: each family's last table gives the paper's statement with its section, the
    simulation's number, the verdict and, for every verdict short of agreement, a cause."""
    sections = reproduced.report.split('\n## ')[2:]          # after the title and the checks
    assert [int(s.split('.')[0]) for s in sections] == sorted(reproduction.TITLES)
    for section in sections:
        tables = [block for block in section.split('\n\n') if block.startswith('| ')]
        assert tables[-1].startswith('| statement (section) | simulation | verdict | cause'), \
            section[:60]
        assert section.rstrip().endswith('|'), section[:60]   # nothing after the table
    for family, rows in reproduced.results['verdicts'].items():
        assert rows, family
        for row in rows:
            assert row['verdict'] in (AGREES, QUALITATIVELY, DISAGREES), row
            assert row['verdict'] == AGREES or row['cause'], (family, row)
            assert row['statement'] == '' or '(' in row['statement'], row     # its section


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_family5_peaks_are_the_modes_of_the_imitated_system(reproduced):
    """The multisine tests' peaks are measured at each resonance of the imitated system
    (eq. 4.25), not at the edge of a window around f_VS: a 1-DOF VS on the PS has two, which
    the target's own model places."""
    for case in (c for c in cases() if c.family == 5 and 'multisine' in c.label):
        resolved = resolve_scenario(case.scenario())
        _, ps = build.testbed_models(*resolved['plant_sim'])  # (a test_ name: not imported)
        target = imitated_two_dof(build.build_vs(*resolved['ds_controller']), ps)[0, 0]
        fine = np.linspace(1.0, 20.0, 19001)
        mag = np.abs(np.squeeze(target(2j * np.pi * fine)))
        tops = fine[1:-1][(mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])]
        modes = _case(reproduced, 5, case.label)['modes']
        assert len(modes) == 2 == len(tops), case.label
        for mode, top in zip(modes, tops):
            assert mode['f_peak_V'] == pytest.approx(top, abs=0.05), case.label


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_hysteretic_bearings_shift_the_ps_peak_down_and_linear_bearings_do_not(reproduced):
    """Family 7, 5 Hz VS under the 0.5 g multisine (Fig. 4.19): against the imitated system
    of the small-amplitude model (7000 lb/in) the hysteretic bearings move the PS-dominated
    resonance down (softer under shaking) by a measurable part of a Hz, the same test on
    linear bearings of 7000 lb/in does not move it; the equivalent K_H of the table test is
    the fitted 6000 lb/in, with a lower PS peak than on linear bearings (more damping)."""
    run = _case(reproduced, 7, '5 Hz VS, multisine 0.5 g')
    assert run['status'] == 'finished', run['reason']
    assert run['modes'][0]['freq_error_hz'] < -0.1
    assert abs(run['twin_modes'][0]['freq_error_hz']) < reproduction.NO_SHIFT
    table = _case(reproduced, 7, 'bearings: table 0.5 g multisine, AMD resting '
                                 '(Figs. 3.42, 3.52)')
    assert table['k_equivalent'] == pytest.approx(reproduction.K_SHAKING, rel=0.05)
    assert table['peak_ratio'] < 1.0


def _table_results(peak_hz=45.0, excess_db=30.0, mode_hz=3.95, high_db=8.0, above=0.2,
                   filtered_j2=0.5):
    """Family-10 results as the paper describes its tests (3.5.3-3.5.4); `above`: the PS
    acceleration's rms above 25 Hz over its rms (the proof mass's twice that)."""
    locked = {'outputs': ('ps_accel', 'amd_accel'), 'ps_mode_hz': mode_hz,
              'ps_mode_hz_twin': 3.95, 'levels_j2': 40.0, 'levels_j2_25hz': filtered_j2,
              'ps_accel_above_25hz': above, 'amd_accel_above_25hz': 2 * above,
              'ps_accel_above_25hz_twin': 0.015, 'amd_accel_above_25hz_twin': 0.02,
              'levels_j2_twin': 2.0, 'levels_j2_25hz_twin': 0.5, 'base_difference': 0.04,
              'alpha_g_rms': 0.5, 'ps_accel_j2_twin': 15.0, 'twin_model_db': 0.1,
              'rotation_hz': 45.0}
    resting = {'outputs': ('ps_accel', 'amd_accel', 'lvdt', 'delta_p'), 'ps_mode_hz': 3.9,
               'ps_mode_hz_twin': 3.9}
    for c in locked['outputs']:
        locked.update({f'{c}_peak_hz': peak_hz, f'{c}_peak': 0.7, f'{c}_excess_db': excess_db,
                       f'{c}_peak_hz_twin': 42.0, f'{c}_peak_twin': 0.03})
    for c in resting['outputs']:
        resting.update({f'{c}_peak_hz': peak_hz, f'{c}_high_db': high_db, f'{c}_low_db': 0.01})
    return [_result(10, label, H=np.ones(1), **values) for (label, _, _), values in
            zip(reproduction.TABLE_TESTS, (locked, resting))]


def test_table_verdicts_follow_the_evidence():
    def verdicts(**changes):
        return [v for _s, _m, v, _c in reproduction.table_verdicts(_table_results(**changes))]
    assert verdicts() == [AGREES] * 5
    # the peak at the PS rocking mode (41.8 Hz, 7 % off): qualitatively; no peak of its own
    assert verdicts(peak_hz=41.8)[1] == QUALITATIVELY
    assert verdicts(excess_db=3.0)[1] == DISAGREES
    # the PS mode moved by 10 %; no high-frequency discrepancy on the resting AMD
    assert verdicts(mode_hz=4.35)[0] == QUALITATIVELY
    assert verdicts(high_db=1.0)[4] == QUALITATIVELY
    # Figs. 3.43-3.44: the PS acceleration's content above 25 Hz under the 10 % bound, but
    # above the test without rotation: qualitatively; not above it, or the low-passed
    # accelerations apart: disagrees
    assert verdicts(above=0.099)[2] == QUALITATIVELY
    assert verdicts(above=0.01)[2] == DISAGREES
    assert verdicts(filtered_j2=5.1)[2] == DISAGREES
    row = reproduction.table_verdicts(_table_results(above=0.05))[2]
    assert 'PS accel 5.0 % (1.5 % without rotation)' in row[1] and 'PS accel' in row[3]


def _db(a, b):
    return 20 * np.log10(a / b)


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_nonlinear_model_meets_the_linear_one_at_small_amplitude_and_loses_peak_with_it(
        reproduced):
    """Family 9 (3.5.2.2, Fig. 3.36). The nonlinear model without friction linearises at
    mid-stroke to eq. 3.10, so at 0.025 in its oil-column peak is eq. 3.14's within 0.5 dB
    and 2 %; at 0.1 in the orifice flow's gain falls with |dP| and the peak is lower than the
    linear model's (the paper's text gives the misfit no sign: this is ours), at the same
    frequency within 5 % ("correctly estimated"), and the misfit shrinks as K_p grows; the
    rig (the same with 100 lb friction) has a lower peak still."""
    small = _case(reproduced, 9, 'AMD alone, knobs (1, 0), u 0.025 in')
    assert abs(_db(small['model_oil'], small['eq_3_14_oil'])) < 0.5
    assert small['model_oil_hz'] == pytest.approx(small['eq_3_14_oil_hz'], rel=0.02)
    gaps = []
    for knobs in ('(1, 0)', '(2, 5)', '(1, 9)'):
        run = _case(reproduced, 9, f'AMD alone, knobs {knobs}, u 0.1 in')
        assert run['model_oil_hz'] == pytest.approx(run['eq_3_14_oil_hz'], rel=0.05), knobs
        assert run['rig_oil'] < run['model_oil'] < run['eq_3_14_oil'], knobs
        gaps.append(_db(run['eq_3_14_oil'], run['model_oil']))
        # the servovalve's model fits every output better (Figs. 3.35, 3.37, 3.39)
        for output in ('lvdt', 'delta_p', 'amd_accel'):
            assert run[f'eq_3_14_{output}_err_db'] < run[f'eq_3_13_{output}_err_db'] - 3.0
    assert gaps[0] > 1.0 and gaps[0] > gaps[1] > gaps[2] > 0.0


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_the_resting_test_reports_no_oil_column_where_the_linear_model_has_none(reproduced):
    """Family 9, Fig. 3.52 (u = 0, the AMD resting on the PS): eq. 3.14's a_g -> ΔP has no
    peak in 15-60 Hz, so no run's ΔP peak is reported as an oil column (the table shows "–"),
    while the PS mode is; the table-driven AMD alone keeps its oil column."""
    label = 'AMD resting on the PS, knobs (1, 0), table 0.5 g'
    resting = _case(reproduced, 9, label)
    assert not [k for k in resting if k.endswith(('_oil_hz', '_oil'))]
    assert 3.5 < resting['rig_ps_hz'] < 4.5
    assert f'| {label} | {reproduction.MODEL_LABELS["rig"]} | – |' in reproduced.report
    alone = _case(reproduced, 9, 'AMD alone, knobs (1, 0), table 0.5 g')
    assert 20.0 < alone['rig_oil_hz'] < 35.0 and 20.0 < alone['eq_3_14_oil_hz'] < 35.0


@pytest.mark.slow
@pytest.mark.process          # the shared run: ds-reproduce, over a process pool
def test_the_table_rotation_gives_the_extra_peak_and_leaves_the_ps_mode(reproduced):
    """Family 10 (3.5.3, Fig. 3.42): with the table extension rotating, the locked test's PS
    and proof-mass accelerations over a_g peak between 35 and 55 Hz, at least 10 dB over the
    same test without rotation and 20 dB over its own largest response there, which is
    eq. 3.19's (no extra peak); the PS mode does not move. Figs. 3.43-3.44: the rotation puts
    at least 10 % of each acceleration's rms above 25 Hz (under 5 % without it), and the two
    low-passed at 25 Hz agree within J2 5 %. On the resting AMD (Fig. 3.52) every output
    changes above 20 Hz and not below 10 Hz."""
    locked = _case(reproduced, 10, 'AMD locked (Fig. 3.42)')
    assert locked['status'] == 'finished', locked['reason']
    for c in ('ps_accel', 'amd_accel'):
        assert 35.0 < locked[f'{c}_peak_hz'] < 55.0
        assert locked[f'{c}_excess_db'] > 10.0
        assert 20 * np.log10(locked[f'{c}_peak'] / locked[f'{c}_peak_twin']) > 20.0
    assert locked['twin_model_db'] < 0.5
    assert locked['ps_mode_hz'] == pytest.approx(locked['ps_mode_hz_twin'], rel=1e-3)
    for c in reproduction.LEVELS:
        assert locked[f'{c}_above_25hz'] >= reproduction.HIGH_FREQUENCY_SHARE
        assert locked[f'{c}_above_25hz_twin'] < 0.05
    assert locked['levels_j2_25hz'] < reproduction.VERY_GOOD_J2
    assert reproduced.results['verdicts']['10'][2]['verdict'] == AGREES
    resting = _case(reproduced, 10, 'AMD resting, hydraulics on, K_p knob 0 (Fig. 3.52)')
    assert resting['status'] == 'finished', resting['reason']
    for c in ('ps_accel', 'amd_accel', 'lvdt', 'delta_p'):
        assert 35.0 < resting[f'{c}_peak_hz'] < 55.0
        assert resting[f'{c}_high_db'] > 3.0 and resting[f'{c}_low_db'] < 0.1
    figure = reproduced.out / 'reproduction' / 'table_rotation_fig3_42_3_52.png'
    assert figure.stat().st_size > 10_000
