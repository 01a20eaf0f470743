"""ds_testbed.sfsi: eq. 5.1 per layer against a hand computation, depth parsing, the quiet
windows and the ring-down fit on synthetic records with known answers, the files written,
ds-analyze on laminar-box bags (one run, several, refusals), and a short laminar_box run of
the plant analysed in process and from its bag."""
import csv
import math
import time

from pathlib import Path

import numpy as np
import pytest

from ds_sim.params import ParameterError
from ds_sim.soil import G, SoilParams
from ds_testbed import analyze, sfsi, topics
from ds_testbed.bag import BagWriter
from ds_testbed.result import RunResult
from ds_testbed.runner import run_scenario
from ds_testbed.scenario import resolve
from ds_testbed.timing import sample_time_ns
from helpers import (CONF, LOOP, config, diagnostics, joint_state, short_free_vibration,
                     write_test_bag)

CONFIG = Path(__file__).resolve().parent.parent / 'config'
FS = 1024.0
SOIL = {'laminate_mass': 400.0}      # W_L = 400 kg g; W_S = 1950 kg/m^3 x 2.1025 m^3 g


def _depth_mm(soil):
    """Layer centres and spring midpoints [mm], as the plant names its channels."""
    h, n = soil.layer_thickness, soil.layers
    centres = (np.arange(n) + 0.5) * h
    springs = np.append((np.arange(n - 1) + 1.0) * h, soil.depth - 0.25 * h)
    return np.rint(1000 * centres).astype(int), np.rint(1000 * springs).astype(int)


def _laminar_run(table, cap, layer_accel, tau, ru, fs=FS, plant='laminar_box', soil=SOIL,
                 command=None):
    """A RunResult with the laminar_box sensor frame (AMD channels zero), controller off."""
    layers, springs = _depth_mm(SoilParams(**soil))
    names = ['lvdt', 'delta_p', 'amd_accel', 'valve_command', 'load_cell', 'table_accel',
             'cap_accel'] + [f'soil_accel_{d}mm' for d in layers] + \
        [f'soil_tau_{d}mm' for d in springs] + [f'soil_ru_{d}mm' for d in springs]
    n = len(table)
    frames = np.column_stack([np.zeros((n, 5)), table, cap, layer_accel, tau, ru])
    resolved = {'plant_sim': ({'fs': fs, 'plant': plant, 'testbed_file': ''}, {'soil': soil}),
                'ds_controller': resolve('ds_controller', {'fs': fs, 'controller': 'none'}),
                'signal_generator': resolve('signal_generator', {
                    'fs': fs, 'table.type': 'sine', 'table.frequency': 3.0,
                    'table.amplitude': 0.1 * G, 'table.duration': n / fs})}
    return RunResult(tuple(names), frames, np.zeros(n) if command is None else command, fs,
                     'finished', '', resolved)


def _profile_run(scale=1.0, fs=256.0, seconds=2.0):
    """Layer i: a_max = 0.1 g (1 + z_i / H) scale, a 4 Hz cosine (its peak at t = 0);
    spring j: tau_max = 2 kPa (1 + j), r_u rising linearly to 0.1 (1 + z_j / H)."""
    soil = SoilParams(**SOIL)
    layers, springs = _depth_mm(soil)
    t = np.arange(int(seconds * fs)) / fs
    wave = np.cos(2 * math.pi * 4.0 * t)[:, None]
    a_max = 0.1 * G * (1 + layers / 1000 / soil.depth) * scale
    tau_max = 2e3 * (1.0 + np.arange(len(springs))) * scale
    ru = np.outer(t / t[-1], 0.1 * (1 + springs / 1000 / soil.depth))
    run = _laminar_run(0.05 * G * wave[:, 0], 0.2 * G * wave[:, 0], wave * a_max,
                       -wave * tau_max, ru, fs)
    return run, a_max, tau_max


def test_eq_5_1_per_layer_equals_the_hand_computation():
    """CSR = 0.65 (a_max/g) (sigma_v0/sigma'_v0) (W_L + W_S)/W_S; with the water table at the
    surface sigma_v0/sigma'_v0 = 1950/950 at every depth, W_S = 1950 x (5.0292 x 2.7432 x
    0.1524) = 4099.93 kg g, W_L = 400 kg g: CSR = 0.146438 per 0.1 g."""
    run, a_max, tau_max = _profile_run()
    p = sfsi.run_csr(sfsi.sfsi_run(run, 'synthetic'))
    assert p.layer_depth.size == 31 and p.spring_depth.size == 31
    np.testing.assert_allclose(p.a_max, a_max, rtol=1e-12)
    np.testing.assert_allclose(p.csr, 0.146438 * a_max / (0.1 * G), rtol=1e-5)
    sigma_eff = 950.0 * G * p.spring_depth
    np.testing.assert_allclose(p.csr_model, 0.65 * tau_max / sigma_eff, rtol=1e-12)
    np.testing.assert_allclose(p.ru_max, 0.1 * (1 + p.spring_depth / 4.7244), rtol=1e-12)
    assert p.spring_depth[-1] == pytest.approx(4.686, abs=1e-9)      # H - h/4, to the mm


@pytest.mark.parametrize('lead_deg', [40.0, 170.0, -60.0])
def test_open_loop_metrics_read_the_strokes_phase_to_the_cap_not_to_the_base(lead_deg):
    """3 Hz: the cap lags the base by 100 deg, the stroke leads the cap by `lead_deg` once the
    base shakes (its first second, a pre-roll, has the stroke at another phase and is left
    out); the layers' peaks grow with depth (`_profile_run`'s profile), so the upper layer's
    CSR is the CSR of the deepest layer above 0.3 m."""
    soil = SoilParams(**SOIL)
    layers, _ = _depth_mm(soil)
    t = np.arange(int(4.0 * FS)) / FS
    phase = 2 * math.pi * 3.0 * t
    cap_lag = math.radians(-100.0)
    a_max = 0.1 * G * (1 + layers / 1000 / soil.depth)
    run = _laminar_run(0.1 * G * np.sin(phase), 0.2 * G * np.sin(phase + cap_lag),
                       np.sin(phase)[:, None] * a_max, np.ones((len(t), len(layers))),
                       np.zeros((len(t), len(layers))))
    run.frames[:, run.channels.index('lvdt')] = 0.02 * np.sin(
        phase + cap_lag + math.radians(lead_deg) + np.where(t < 1.0, 2.0, 0.0))
    run.frames[t < 1.0, run.channels.index('table_accel')] = 0.0
    m = sfsi.open_loop_metrics(sfsi.sfsi_run(run, 'synthetic'))
    assert m['stroke_phase_deg'] == pytest.approx(lead_deg, abs=0.01)
    assert m['cap_accel_peak'] == pytest.approx(0.2 * G, rel=1e-4)
    three_ft = int(np.argmin(np.abs(layers / 1000 - sfsi.DEPTH_3FT)))
    assert m['soil_accel_3ft_peak'] == pytest.approx(a_max[three_ft], rel=1e-4)
    p = sfsi.run_csr(sfsi.sfsi_run(run, 'synthetic'))
    upper = int(np.flatnonzero(p.layer_depth <= sfsi.UPPER_LAYER)[-1])
    assert m['csr_upper'] == pytest.approx(p.csr[upper]) and m['csr_upper'] < m['csr_max']
    assert m['csr_max'] == pytest.approx(p.csr[-1])


def test_depths_are_parsed_from_the_names_in_any_order_and_count():
    channels = ('cap_accel', 'soil_accel_1372mm', 'soil_tau_305mm', 'soil_accel_76mm',
                'soil_accel_x', 'soil_accelmm', 'soil_ru_305mm', 'soil_accel_686mm')
    depths, names = sfsi.depth_channels(channels, 'accel')
    assert names == ['soil_accel_76mm', 'soil_accel_686mm', 'soil_accel_1372mm']
    np.testing.assert_array_equal(depths, [0.076, 0.686, 1.372])
    assert sfsi.depth_channels(channels, 'ru')[1] == ['soil_ru_305mm']
    assert sfsi.nearest_channel(channels, 'accel', sfsi.DEPTH_3FT) == 'soil_accel_686mm'
    with pytest.raises(ParameterError, match="'quantity'"):
        sfsi.depth_channels(channels, 'strain')
    with pytest.raises(ParameterError, match="'channels'"):
        sfsi.nearest_channel(channels, 'disp', 1.0)


def test_another_layer_count_is_read_from_the_names():
    """15 layers of 1 ft: the CSR profile has 15 points, the 3-ft channel is the layer at
    2.5 ft (762 mm; 1067 mm is further)."""
    soil = {**SOIL, 'depth': 4.572, 'layer_thickness': 0.3048}
    n = 64
    wave = np.ones((n, 15))
    run = _laminar_run(np.zeros(n), np.zeros(n), 0.1 * G * wave, 1e3 * wave, 0 * wave,
                       soil=soil)
    p = sfsi.run_csr(sfsi.sfsi_run(run, 'coarse'))
    assert p.layer_depth.size == 15
    np.testing.assert_allclose(p.csr, 0.65 * 0.1 * 1950 / 950 *
                               (1 + 400 / (1950 * 5.0292 * 2.7432 * 0.3048)), rtol=1e-6)
    assert sfsi.nearest_channel(run.channels, 'accel', sfsi.DEPTH_3FT) == 'soil_accel_762mm'


def test_a_run_of_another_plant_is_refused_by_name():
    run, _, _ = _profile_run()
    run.resolved['plant_sim'] = ({'plant': 'amd_ps'}, {})
    with pytest.raises(ParameterError, match="'plant_sim.plant' = 'amd_ps'.*run 'other'"):
        sfsi.sfsi_run(run, 'other')


def _damped(t, f_n, zeta, amplitude, phase=0.7):
    w_n = 2 * math.pi * f_n
    return amplitude * np.exp(-zeta * w_n * t) * np.cos(w_n * math.sqrt(1 - zeta ** 2) * t
                                                         + phase)


@pytest.mark.parametrize('f_n,zeta', [(4.5, 0.04), (6.0, 0.10), (2.0, 0.01)])
def test_ring_down_fit_recovers_frequency_and_damping_with_noise(f_n, zeta):
    """3 s of a damped cosine plus an offset and white noise of 2 % of its amplitude: f_n
    within 0.5 %, zeta within 5 %, R^2 > 0.97 (20 noise seeds)."""
    rng = np.random.default_rng(7)
    t = np.arange(int(3 * FS)) / FS
    for _ in range(20):
        x = _damped(t, f_n, zeta, 0.3) + 0.01 + 0.006 * rng.standard_normal(t.size)
        fit = sfsi.fit_damped_sine(x, FS)
        assert fit.natural_frequency_hz == pytest.approx(f_n, rel=5e-3)
        assert fit.damping_ratio == pytest.approx(zeta, rel=0.05)
        assert fit.amplitude == pytest.approx(0.3, rel=0.05)
        assert fit.r_squared > 0.97


def test_two_mode_fit_separates_close_modes():
    """The laminar box's cap rings in two close modes: 2 s of 6.4 Hz / 4 % and 7.1 Hz / 9 %
    of similar amplitudes, 2 % noise: each f_n within 1 %, zeta within 10 %, and the ring's
    first mode is the lower one (10 noise seeds)."""
    rng = np.random.default_rng(11)
    t = np.arange(int(2 * FS)) / FS
    for _ in range(10):
        x = _damped(t, 6.4, 0.04, 0.2) + _damped(t, 7.1, 0.09, 0.3, phase=2.0) + \
            0.006 * rng.standard_normal(t.size)
        low, high = sfsi.fit_damped_sines(x, FS, modes=2)
        for fit, (f_n, zeta) in ((low, (6.4, 0.04)), (high, (7.1, 0.09))):
            assert fit.natural_frequency_hz == pytest.approx(f_n, rel=0.01)
            assert fit.damping_ratio == pytest.approx(zeta, rel=0.1)
        ring = sfsi.RingDown(0.0, 2.0, 0.0, 2.0, 6.6, (low, high))
        assert ring.fit is low and low.r_squared > 0.99
    with pytest.raises(ParameterError, match="'modes'"):
        sfsi.fit_damped_sines(x, FS, modes=3)


def test_ring_down_fit_refuses_a_record_shorter_than_two_periods():
    t = np.arange(300) / FS
    with pytest.raises(ParameterError, match="'x'"):
        sfsi.fit_damped_sine(_damped(t, 2.0, 0.02, 1.0), FS)


# shaking (3 Hz, 0.1 g) and quiet spans [s]; kicks (time, f_n, zeta) in the quiet ones
SPANS = ((0.0, 4.0, True), (4.0, 7.0, False), (7.0, 10.0, True), (10.0, 10.6, False),
         (10.6, 12.0, True), (12.0, 15.0, False))
KICKS = ((4.5, 5.0, 0.03), (12.5, 4.2, 0.05))


def _series_run(kicks=KICKS, seed=3, command=True):
    """Base and cap of a free-vibration protocol: the cap follows the shaking (0.15 g), and
    after each kick (a 25 Hz half-sine of 20 ms, 0.4 m/s^2; the AMD command a 1-mm pulse
    then, if `command`) rings down from 0.2 m/s^2; noise 0.002 m/s^2 on both."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(SPANS[-1][1] * FS)) / FS
    shaking = np.zeros_like(t, dtype=bool)
    for start, stop, shakes in SPANS:
        shaking |= shakes & (t >= start) & (t < stop)
    wave = np.sin(2 * math.pi * 3.0 * t) * shaking
    table = 0.1 * G * wave + 0.002 * rng.standard_normal(t.size)
    cap = 0.15 * G * wave + 0.002 * rng.standard_normal(t.size)
    amd = np.zeros_like(t)
    for t_k, f_n, zeta in kicks:
        after = t >= t_k
        cap[after] += _damped(t[after] - t_k, f_n, zeta, 0.2, phase=-math.pi / 2)
        pulse = after & (t < t_k + 0.02)
        cap[pulse] += 0.4 * np.sin(2 * math.pi * 25.0 * (t[pulse] - t_k))
        amd[pulse] = 1e-3 if command else 0.0
    n = t.size
    soil = SoilParams(**SOIL)
    return _laminar_run(table, cap, np.outer(wave, np.ones(soil.layers)),
                        np.outer(wave, np.ones(soil.layers)), np.zeros((n, soil.layers)),
                        command=amd)


def test_quiet_windows_are_found_where_the_base_is_still_for_a_second():
    """The quiet spans 4-7 s and 12-15 s, not the 0.6-s one; the edges within 5 ms (the sine
    is below 0.005 g for 2.7 ms either side of a zero)."""
    run = _series_run()
    windows = sfsi.quiet_windows(run.channel('table_accel'), FS)
    assert len(windows) == 2
    for (i0, i1), (start, stop) in zip(windows, [(4.0, 7.0), (12.0, 15.0)]):
        assert abs(i0 / FS - start) < 0.005 and abs(i1 / FS - stop) < 0.005
    assert sfsi.quiet_windows(run.channel('table_accel'), FS, min_duration=0.5)[1][0] / FS == \
        pytest.approx(10.0, abs=0.005)
    with pytest.raises(ParameterError, match="'min_quiet_s'"):
        sfsi.quiet_windows(run.channel('table_accel'), FS, min_duration=0.0)


@pytest.mark.parametrize('command', [True, False], ids=['kick-from-command', 'kick-from-cap'])
def test_free_vibrations_track_the_frequency_of_each_window(command):
    """Each kick's ring-down, past the kick pulse, fitted: f_n within 0.5 %, zeta within 5 %;
    with the AMD command the fit starts half a period after the pulse ends (within 2
    samples); a window without a kick gives nothing."""
    rings = sfsi.run_free_vibrations(sfsi.sfsi_run(_series_run(command=command), 's'))
    assert len(rings) == 2
    for ring, (t_k, f_n, zeta) in zip(rings, KICKS):
        assert ring.window_start_s < t_k + 0.02 < ring.fit_start_s < ring.fit_end_s <= \
            ring.window_end_s
        if command:
            assert abs(ring.fit_start_s - (t_k + 0.02 + 0.5 / f_n)) < 2 / FS
        assert ring.fit.natural_frequency_hz == pytest.approx(f_n, rel=5e-3)
        assert ring.fit.damping_ratio == pytest.approx(zeta, rel=0.05)
        assert ring.spectral_peak_hz == pytest.approx(f_n, rel=0.02)
        assert ring.fit.r_squared > 0.95
    one = _series_run(KICKS[:1], command=command)
    assert len(sfsi.run_free_vibrations(sfsi.sfsi_run(one, 's'))) == 1


def _rows(path):
    with open(path, encoding='utf-8', newline='') as stream:
        return list(csv.reader(stream))


def test_write_sfsi_writes_every_number_plotted(tmp_path):
    runs = [sfsi.sfsi_run(_series_run(), 'rigid'), sfsi.sfsi_run(_series_run(KICKS[1:]), 'ss1')]
    lines = sfsi.write_sfsi(runs, tmp_path)
    for name in ('sfsi_csr', 'sfsi_time_histories', 'sfsi_free_vibration'):
        assert (tmp_path / f'{name}.png').stat().st_size > 0
    csr = _rows(tmp_path / 'sfsi_csr.csv')
    assert csr[0] == ['run', 'channel', 'depth_m', 'a_max_m_s2', 'csr_eq_5_1', 'tau_max_pa',
                      'sigma_v0_eff_pa', 'csr_model', 'ru_max']
    assert len(csr) == 1 + 2 * (31 + 31)
    assert csr[1][:3] == ['rigid', 'soil_accel_76mm', '0.076'] and csr[1][5:] == [''] * 4
    fv = _rows(tmp_path / 'sfsi_free_vibration.csv')
    assert fv[0][:3] == ['run', 'window', 'window_start_s'] and 'damping_ratio' in fv[0]
    first = fv[0].index('first_mode')
    assert [row[0] for row in fv[1:] if row[first] == 'True'] == ['rigid', 'rigid', 'ss1']
    assert len(fv) == 1 + 2 * 3                      # two modes per ring-down
    th = _rows(tmp_path / 'sfsi_time_histories.csv')
    # 3 ft = 914.4 mm is a laminate interface: the centres 838.2 and 990.6 mm are 838 and 991
    # in the names, 838 the nearer; the r_u springs sit at 914, 1829 and 3048 mm
    assert th[0] == [f'{label}/{name}' for label in ('rigid', 'ss1') for name in
                     ('time_s', 'cap_accel', 'soil_accel_838mm', 'soil_ru_914mm',
                      'soil_ru_1829mm', 'soil_ru_3048mm')]
    assert len(th) == 1 + int(15 * FS)
    assert float(th[2][1]) == pytest.approx(runs[0].result.channel('cap_accel')[1], rel=1e-7)
    md = (tmp_path / 'sfsi.md').read_text()
    assert '| rigid |' in md and '| ss1 |' in md and '](sfsi_csr.png)' in md
    assert lines[0].startswith('run: rigid; peak base accel [g]: ')


def test_frequencies_required_but_no_quiet_window_is_refused_by_name(tmp_path):
    run, _, _ = _profile_run()          # shaking all through
    with pytest.raises(ParameterError, match="'frequencies'.*quiet_accel"):
        sfsi.write_sfsi([sfsi.sfsi_run(run, 'shaken')], tmp_path, frequencies=True)
    sfsi.write_sfsi([sfsi.sfsi_run(run, 'shaken')], tmp_path)       # None: shown if found
    assert not (tmp_path / 'sfsi_free_vibration.csv').exists()
    assert '| shaken |' in (tmp_path / 'sfsi.md').read_text()


def _write_bag(path, run):
    """A recorder-like bag of a RunResult: configs, one sensor frame and one program command
    per sample, the master's status."""
    t = time.time_ns()
    with BagWriter(path) as w:
        for topic, qos in ((topics.SENSORS, LOOP), (topics.PROGRAM_COMMAND, LOOP),
                           (topics.CONFIG, CONF), (topics.DIAGNOSTICS, LOOP)):
            w.add_topic(topic, topics.TOPIC_TYPES[topic], qos)
        for i, (spec, (params, groups)) in enumerate(run.resolved.items()):
            w.write(topics.CONFIG, t + i, config(spec, spec, params, groups))
        for k, (frame, u) in enumerate(zip(run.frames, run.program_command)):
            ns = sample_time_ns(k, run.fs)
            w.write(topics.SENSORS, t + 10 + 2 * k, joint_state(ns, run.channels, frame))
            w.write(topics.PROGRAM_COMMAND, t + 11 + 2 * k, joint_state(ns, ['amd'], [u]))
        w.write(topics.DIAGNOSTICS, t + 20 + 2 * len(run.frames),
                diagnostics('plant_sim', 'test finished', {'test_state': 'finished'}))
    return path


@pytest.fixture(scope='module')
def run_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp('sfsi_runs')
    dirs = []
    for name, scale in (('rigid', 1.0), ('ss1', 1.5)):
        (root / name).mkdir()
        _write_bag(root / name / 'bag', _profile_run(scale, seconds=1.0)[0])
        dirs.append(root / name)
    return dirs


def test_ds_analyze_on_one_laminar_box_run_writes_the_sfsi_analysis(run_dirs, capsys):
    assert analyze.main([str(run_dirs[0])]) == 0
    out = capsys.readouterr().out
    assert out.startswith('run: rigid; ')
    assert (run_dirs[0] / 'sfsi_csr.csv').exists() and (run_dirs[0] / 'analysis.md').exists()
    assert not (run_dirs[0] / 'frf.csv').exists()


def test_ds_analyze_compares_several_runs_with_labels(run_dirs, tmp_path, capsys):
    """The second run is the first scaled by 1.5: its eq. 5.1 CSR is 1.5 times the first's."""
    assert analyze.main([*map(str, run_dirs), '--out', str(tmp_path / 'cmp'),
                         '--labels', 'rigid superstructure', 'superstructure 1']) == 0
    rows = _rows(tmp_path / 'cmp' / 'sfsi_csr.csv')[1:]
    first = [float(r[4]) for r in rows if r[0] == 'rigid superstructure' and r[4]]
    second = [float(r[4]) for r in rows if r[0] == 'superstructure 1' and r[4]]
    np.testing.assert_allclose(second, 1.5 * np.array(first), rtol=1e-6)
    assert 'superstructure 1' in capsys.readouterr().out


@pytest.mark.parametrize('extra,message', [
    (['--labels', 'a'], '--labels: 1 labels for 2 runs'),
    (['--labels', 'a', 'a'], '--labels: the runs need distinct labels'),
    ([], '--out: an output directory is required')])
def test_ds_analyze_refuses_labels_that_do_not_fit_the_runs(extra, message, tmp_path, capsys):
    out = [] if not extra else ['--out', str(tmp_path)]
    with pytest.raises(SystemExit) as exc:
        analyze.main(['r1', 'r2', *out, *extra])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_ds_analyze_refuses_a_run_of_another_plant_in_a_comparison(run_dirs, tmp_path, capsys):
    other = write_test_bag(tmp_path / 'ps_run', 64, FS)
    assert analyze.main([str(run_dirs[0]), str(other), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert "'plant_sim.plant' = 'amd_ps'" in err and "run 'ps_run'" in err


def test_ds_analyze_frequencies_asked_without_quiet_windows_exits_non_zero(run_dirs, capsys):
    assert analyze.main([str(run_dirs[1]), '--frequencies', '--out',
                         str(run_dirs[1] / 'fv')]) == 2
    assert "parameter 'frequencies'" in capsys.readouterr().err


# -- end to end: the laminar_box plant in process, then through a bag and ds-analyze ---------

KICK_ENDS = (0.425, 3.925)      # [s]: one 8 Hz cycle of the AMD from 0.3 s and from 3.8 s


@pytest.fixture(scope='module')
def laminar_box_run():
    """5.5 s: 1.5 s quiet with a kick at 0.3 s, 2 s of 3 Hz at 0.2 g, 2 s quiet with a kick
    at 3.8 s."""
    return run_scenario(short_free_vibration(2.0, 1.5, 2.0, ((0.3, 3.375), (0.0, 1.575)), 1e-3))


def test_a_laminar_box_run_analysed_in_process_and_from_its_bag(laminar_box_run, tmp_path):
    """Eq. 5.1 per layer equals the hand formula on the raw channels, one point per layer of
    the soil the plant ran with; the quiet windows are the schedule's (shaking 1.5-3.5 s);
    each ring-down starts half a period after its kick; the bag gives the same numbers."""
    result = laminar_box_run
    assert result.status == 'finished'
    run = sfsi.sfsi_run(result, 'e2e')
    soil = run.soil
    profile = sfsi.run_csr(run)
    centres = (np.arange(soil.layers) + 0.5) * soil.layer_thickness
    a_max = np.array([np.max(np.abs(result.channel(f'soil_accel_{round(1000 * z)}mm')))
                      for z in centres])
    w_s = soil.saturated_density * soil.area * soil.layer_thickness
    rho = soil.saturated_density
    np.testing.assert_allclose(profile.csr, 0.65 * a_max / G * rho / (rho - soil.water_density)
                               * (soil.laminate_mass + w_s) / w_s, rtol=1e-12)
    (a0, a1), (b0, b1) = sfsi.quiet_windows(result.channel('table_accel'), result.fs)
    assert a0 == 0 and 1.5 <= a1 / result.fs < 1.6
    assert 3.3 < b0 / result.fs <= 3.5 and b1 == len(result.frames)
    rings = sfsi.run_free_vibrations(run)
    assert len(rings) == 2
    for ring, kick_end in zip(rings, KICK_ENDS):
        assert kick_end < ring.fit_start_s < kick_end + 1.0 / ring.spectral_peak_hz
        assert 1.0 < ring.fit.frequency_hz < 20.0 and 0.0 < ring.fit.damping_ratio < 0.5
    # the scenario's pile-soil gap: the frequency falls after the shaking (measured 6.2 %)
    assert rings[1].fit.frequency_hz < 0.96 * rings[0].fit.frequency_hz

    _write_bag(tmp_path / 'e2e' / 'bag', result)
    assert analyze.main([str(tmp_path / 'e2e'), '--frequencies']) == 0
    fv = _rows(tmp_path / 'e2e' / 'sfsi_free_vibration.csv')
    column, first = fv[0].index('frequency_hz'), fv[0].index('first_mode')
    assert [float(row[column]) for row in fv[1:] if row[first] == 'True'] == \
        pytest.approx([r.fit.frequency_hz for r in rings], rel=1e-7)
    csr = [float(r[4]) for r in _rows(tmp_path / 'e2e' / 'sfsi_csr.csv')[1:] if r[4]]
    np.testing.assert_allclose(csr, profile.csr, rtol=1e-7)


@pytest.mark.parametrize('gap_drag', [0.3, 1.0], ids=['gap', 'no-gap'])
def test_the_gap_is_read_at_the_first_sample_of_each_kick(gap_drag):
    """`gaps_at_kicks` on the shortened free-vibration series (kicks at 0.3 and 3.8 s, 2 s of
    0.2 g between): the kicks found at their first non-zero command sample; before the
    shaking no gap, after it one at the top p-y node that narrows with depth; none with
    C_d = 1."""
    data = short_free_vibration(2.0, 1.5, 2.0, ((0.3, 3.375), (0.0, 1.575)), 1e-3)
    data['plant_sim']['ros__parameters']['pile.gap_drag'] = gap_drag
    times, depths, gaps = sfsi.gaps_at_kicks(data)
    np.testing.assert_allclose(times, (0.3, 3.8), atol=1.5 / FS)
    assert gaps.shape == (2, depths.size) and depths[0] == pytest.approx(0.1524)
    assert np.all(gaps[0] == 0.0)
    if gap_drag < 1.0:
        assert gaps[1, 0] > 1e-4 and gaps[1, 0] > 2.0 * gaps[1, 1] and np.all(gaps[1] >= 0.0)
    else:
        assert np.all(gaps[1] == 0.0)


def test_the_summary_floors_the_least_r_squared():
    """A lower bound printed to 3 decimals is rounded down: 0.99754 is '>= 0.997'."""
    assert f'{sfsi._floor3(0.99754):.3f}' == '0.997'
    assert f'{sfsi._floor3(0.998):.3f}' == '0.998'
