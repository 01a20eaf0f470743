"""Tests of the excitation signal library ds_testbed.signals."""
import math
from fractions import Fraction

import numpy as np
import pytest

from ds_sim.params import ParameterError
from ds_testbed import signals as sg

FS = 1024.0
PAPER_EXAMPLE = {'type': 'multisine', 'amplitude': 4.903, 'period_samples': 4096, 'f_min': 0.25,
                 'f_max': 100, 'periods': 6, 'pre_roll': 0.5, 'post_roll': 1.0}


@pytest.fixture(scope='module')
def fig334():
    """The multisine of Fig. 3.34: 4096-sample period at 1024 Hz, 512 lines to 128 Hz."""
    return sg.multisine(amplitude=0.2 * 0.0254, period_samples=4096, f_max=128.0, periods=3)


@pytest.fixture(scope='module')
def example():
    return sg.build_signal(PAPER_EXAMPLE)


# --------------------------------------------------------------------------- multisine

def _check_flat_spectrum(period, bins):
    spectrum = np.abs(np.fft.rfft(period))
    excited = spectrum[bins]
    np.testing.assert_allclose(excited, excited[0], rtol=1e-9)
    others = np.delete(spectrum, bins)
    assert others.max() < 1e-9 * excited[0]


def test_multisine_spectrum_flat_on_exactly_the_excited_bins(fig334, example):
    md = fig334.metadata
    assert md['period_samples'] == 4096
    np.testing.assert_array_equal(md['excited_bins'], np.arange(1, 513))
    np.testing.assert_allclose(md['frequencies'][[0, -1]], [0.25, 128.0])
    _check_flat_spectrum(fig334.active[:4096], md['excited_bins'])
    md = example.metadata
    np.testing.assert_array_equal(md['excited_bins'], np.arange(1, 401))   # 0.25 .. 100 Hz
    start = md['first_period_start']
    _check_flat_spectrum(example.samples[start:start + 4096], md['excited_bins'])


def test_multisine_whole_record_excites_only_multiples_of_periods(example):
    md = example.metadata
    active = example.active
    assert active.size == 6 * 4096
    _check_flat_spectrum(active, md['excited_bins'] * 6)


def test_multisine_line_amplitude_matches_spectrum(example):
    period = example.active[:4096]
    spectrum = np.abs(np.fft.rfft(period))
    np.testing.assert_allclose(2.0 * spectrum[example.metadata['excited_bins']] / 4096,
                               example.metadata['line_amplitude'], rtol=1e-12)


def test_multisine_periods_identical_bit_for_bit(example):
    periods = example.active.reshape(6, 4096)
    for k in range(5):
        assert np.array_equal(periods[k], periods[k + 1])
        assert periods[k].tobytes() == periods[k + 1].tobytes()


def test_multisine_crest_factor(fig334):
    # Schroeder phases alone: ~1.66 for 512 contiguous lines; the clipping iterations ~1.44
    schroeder = sg.multisine(1.0, 4096, f_max=128.0, crest_iterations=0)
    assert 1.6 < schroeder.metadata['crest_factor'] < 1.7
    cf = fig334.metadata['crest_factor']
    assert cf < 1.5
    assert cf < fig334.metadata['initial_crest_factor']
    assert cf == pytest.approx(sg.crest_factor(fig334.active[:4096]), rel=1e-12)
    assert fig334.metadata['initial_crest_factor'] == pytest.approx(
        schroeder.metadata['crest_factor'], rel=1e-12)


def test_multisine_peak_equals_amplitude(fig334, example):
    assert np.max(np.abs(fig334.samples)) == pytest.approx(0.2 * 0.0254, rel=1e-15)
    assert np.max(np.abs(example.samples)) == pytest.approx(4.903, rel=1e-15)


@pytest.mark.parametrize('convention', ['peak', 'rms', 'line'])
def test_multisine_amplitude_convention(convention):
    sig = sg.multisine(2.0, 4096, f_min=1.0, f_max=100.0, amplitude_convention=convention)
    period = sig.active
    measured = {'peak': np.max(np.abs(period)), 'rms': np.sqrt(np.mean(period ** 2)),
                'line': 2.0 * np.abs(np.fft.rfft(period))[sig.metadata['excited_bins']] / 4096}
    np.testing.assert_allclose(measured[convention], 2.0, rtol=1e-12)
    for name in ('peak', 'rms'):
        assert sig.metadata[name] == pytest.approx(float(measured[name]), rel=1e-12)
    # one waveform, three scales: peak / rms is the crest factor whatever the convention
    assert sig.metadata['peak'] / sig.metadata['rms'] == pytest.approx(
        sig.metadata['crest_factor'], rel=1e-12)


def test_multisine_random_phases_reach_a_low_crest_factor_with_more_iterations():
    # random starting phases are far from the minimum (crest ~3); 2000 iterations bring the
    # 1-100 Hz multisine to about the Schroeder start's 1.48
    sig = sg.multisine(1.0, 4096, f_min=1.0, f_max=100.0, phases='random', seed=0,
                       crest_iterations=2000)
    assert sig.metadata['initial_crest_factor'] > 2.5
    assert sig.metadata['crest_factor'] < 1.5
    _check_flat_spectrum(sig.active, sig.metadata['excited_bins'])
    again = sg.build_signal(sig.description)
    assert np.array_equal(again.samples, sig.samples)
    other = sg.multisine(1.0, 4096, f_min=1.0, f_max=100.0, phases='random', seed=1,
                         crest_iterations=2000)
    assert not np.array_equal(other.samples, sig.samples)


def test_multisine_layout_and_pre_post_roll(example):
    md = example.metadata
    assert md['first_period_start'] == md['start_index'] == 512
    assert md['periods'] == 6
    assert md['post_roll_samples'] == 1024
    assert len(example) == 512 + 6 * 4096 + 1024
    assert example.fs == FS
    assert not example.samples[:512].any()
    assert not example.samples[-1024:].any()
    assert example.samples[512:512 + 4096].any()
    assert md['steady_periods'] == range(0, 6)


def test_multisine_lines_instead_of_f_max(fig334):
    by_lines = sg.build_signal({'type': 'multisine', 'amplitude': 0.2 * 0.0254,
                                'period_samples': 4096, 'lines': 512, 'periods': 3})
    np.testing.assert_array_equal(by_lines.samples, fig334.samples)
    offset = sg.multisine(1.0, 1024, f_min=10.0, lines=20)
    bins = offset.metadata['excited_bins']
    np.testing.assert_array_equal(bins, np.arange(10, 30))
    _check_flat_spectrum(offset.active, bins)


def test_multisine_fade_marks_unsteady_periods():
    sig = sg.multisine(1.0, 1024, f_max=50.0, periods=5, fade_in=1.5, fade_out=0.5)
    assert sig.metadata['steady_periods'] == range(2, 4)
    assert sig.active[0] == 0.0 and sig.active[-1] == 0.0
    plain = sg.multisine(1.0, 1024, f_max=50.0, periods=5)
    periods = sig.active.reshape(5, 1024)
    assert np.array_equal(periods[2], plain.active[:1024])
    assert np.array_equal(periods[3], plain.active[:1024])


def test_description_rebuilds_the_signal(example):
    again = sg.build_signal(example.description)
    assert np.array_equal(again.samples, example.samples)
    for sig in (sg.chirp(1.0, 70.0, 5.0, 0.01, method='logarithmic', pre_roll=0.25),
                sg.sawtooth(0.5, 0.01, cycles=3, width=0.8),
                sg.elcentro(0.9 * sg.G, compression=3.0, post_roll=1.0)):
        assert np.array_equal(sg.build_signal(sig.description).samples, sig.samples)


# --------------------------------------------------------------------------- El Centro

def test_elcentro_record_is_package_data():
    record, dt = sg.load_elcentro()
    assert record.size == 1559
    assert dt == Fraction(1, 50)
    assert np.max(np.abs(record)) / sg.G == pytest.approx(0.31882, abs=1e-12)


@pytest.mark.parametrize('compression', [1.0, 2.5, 3.0, math.pi])
def test_elcentro_peak_duration_band_and_taper(compression):
    peak = 0.9 * sg.G
    sig = sg.elcentro(peak, compression=compression, taper=0.25, pre_roll=0.5, post_roll=0.5)
    md = sig.metadata
    x = sig.active
    assert np.max(np.abs(x)) == pytest.approx(peak, rel=1e-14)
    assert md['effective_compression'] == pytest.approx(compression, rel=1e-6)
    assert abs(x.size / FS - 31.18 / compression) <= 1.0 / FS
    # tapered ends are exactly zero, and so is the quiet around them
    assert x[0] == 0.0 and x[-1] == 0.0
    assert not sig.samples[:md['start_index']].any()
    assert not sig.samples[md['start_index'] + x.size:].any()
    # nothing above the compressed record's band (25 Hz * compression): no images
    assert md['original_band'] == pytest.approx(25.0 * compression, rel=1e-6)
    power = np.abs(np.fft.rfft(x)) ** 2
    freq = np.fft.rfftfreq(x.size, 1.0 / FS)
    assert power[freq > md['anti_alias_stopband']].sum() < 1e-7 * power.sum()
    assert power[freq > 1.05 * md['anti_alias_stopband']].sum() < 1e-9 * power.sum()


@pytest.mark.parametrize('compression', [1.0, 3.0])
def test_elcentro_follows_the_compressed_record(compression):
    record, dt = sg.load_elcentro()
    sig = sg.elcentro(1.4 * sg.G, compression=compression, taper=0.25)
    resampled = sig.active / sig.metadata['scale']          # back to the record's scale
    t = np.arange(resampled.size) / FS
    inner = slice(int(0.3 * FS), resampled.size - int(0.3 * FS))   # away from the tapers
    linear = np.interp(t * compression, np.arange(record.size) * float(dt), record)
    assert np.corrcoef(resampled[inner], linear[inner])[0, 1] > 0.99
    # where an output sample falls on a record sample, it reproduces it; the residual is
    # the record's 22.5-25 Hz content, which the anti-alias pass band edge (0.9 x 25 Hz)
    # attenuates
    up, down = sig.metadata['resample_up'], sig.metadata['resample_down']
    i = np.arange(0, record.size, down)
    j = i * up // down
    keep = (j >= inner.start) & (j < inner.stop)
    assert keep.sum() >= 15
    np.testing.assert_allclose(resampled[j[keep]], record[i[keep]],
                               atol=0.025 * np.max(np.abs(record)))
    # the peak of the record (2.02 s) arrives at 2.02 s / compression
    assert t[np.argmax(np.abs(sig.active))] == pytest.approx(2.02 / compression,
                                                            abs=0.02 / compression)


def test_elcentro_downsampling_when_compressed_above_fs():
    sig = sg.elcentro(1.0, compression=30.0, taper=0.1)
    md = sig.metadata
    assert md['anti_alias_stopband'] == pytest.approx(FS / 2.0)
    assert (md['resample_up'], md['resample_down']) == (256, 375)
    assert np.max(np.abs(sig.active)) == pytest.approx(1.0, rel=1e-14)
    assert abs(sig.active.size / FS - 31.18 / 30.0) <= 1.0 / FS


# --------------------------------------------------------------------------- cyclic signals

def _zero_crossings(x, fs):
    """Times of the sign changes of x, linearly interpolated between samples."""
    i = np.nonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))[0]
    return (i + x[i] / (x[i] - x[i + 1])) / fs


@pytest.mark.parametrize('method', ['linear', 'logarithmic'])
def test_chirp_instantaneous_frequency_at_start_and_end(method):
    # the 1-70 Hz sweep of section 3.3, 0.4 in amplitude
    f0, f1, duration = 1.0, 70.0, 60.0
    sig = sg.chirp(f0, f1, duration, 0.4 * 0.0254, method=method)
    x = sig.active
    assert x[0] == 0.0 and x[1] > 0.0
    crossings = np.concatenate([[0.0], _zero_crossings(x, FS)])
    mid = 0.5 * (crossings[1:] + crossings[:-1])
    f_est = 0.5 / np.diff(crossings)                 # half a cycle between crossings
    sweep = sig.metadata['sweep_time']
    assert sweep == pytest.approx(duration, abs=1.0 / FS)
    for sel, t_end, expected in ((slice(0, 12), 0.0, f0), (slice(-60, None), sweep, f1)):
        # local quadratic fit of f(t) (linear sweep) or log f(t) (logarithmic sweep),
        # extrapolated to the first / last sample
        if method == 'linear':
            estimate = np.polyval(np.polyfit(mid[sel], f_est[sel], 2), t_end)
        else:
            estimate = math.exp(np.polyval(np.polyfit(mid[sel], np.log(f_est[sel]), 2), t_end))
        assert estimate == pytest.approx(expected, rel=5e-3)
    # the sweep law in between
    t = mid[len(mid) // 2]
    law = f0 + (f1 - f0) * t / sweep if method == 'linear' else f0 * (f1 / f0) ** (t / sweep)
    assert f_est[len(mid) // 2] == pytest.approx(law, rel=5e-3)


def test_sawtooth_has_constant_slope_segments():
    amplitude, frequency, width = 0.01, 0.5, 0.8
    sig = sg.sawtooth(frequency, amplitude, cycles=4, width=width)
    x = sig.active
    md = sig.metadata
    assert md['rise_velocity'] == pytest.approx(2 * amplitude * frequency / width)
    assert md['fall_velocity'] == pytest.approx(-2 * amplitude * frequency / (1 - width))
    slope = np.diff(x) * FS
    on_rise = np.isclose(slope, md['rise_velocity'], rtol=1e-9, atol=0)
    on_fall = np.isclose(slope, md['fall_velocity'], rtol=1e-9, atol=0)
    corners = np.count_nonzero(~(on_rise | on_fall))
    assert corners <= 2 * 4                                 # at most 2 corner steps per cycle
    assert np.count_nonzero(on_rise) == pytest.approx(width * x.size, abs=4 * 2)
    assert np.count_nonzero(on_fall) == pytest.approx((1 - width) * x.size, abs=4 * 2)
    assert x[0] == pytest.approx(0.0, abs=1e-15) and slope[0] > 0
    assert np.max(np.abs(x)) <= amplitude * (1 + 1e-12)


def test_triangle_is_symmetric_sawtooth():
    tri = sg.triangle(2.0, 0.05, duration=2.0)
    saw = sg.sawtooth(2.0, 0.05, duration=2.0, width=0.5)
    assert np.array_equal(tri.samples, saw.samples)
    assert tri.metadata['rise_velocity'] == pytest.approx(4 * 0.05 * 2.0)
    assert np.max(tri.active) == pytest.approx(0.05, rel=1e-12)    # 1024/8 samples per rise


def test_square_levels_and_duty():
    sig = sg.square(4.0, 2.0, cycles=8, duty=0.25)
    x = sig.active
    assert set(np.unique(x)) == {-2.0, 2.0}
    assert x.size == 2048
    assert np.count_nonzero(x > 0) == 512


def test_sine_and_harmonic_phase_offset():
    base = sg.harmonic(3.0, 0.1 * sg.G, cycles=30, pre_roll=0.5)
    amd = sg.harmonic(3.0, 0.8 * 0.0254, cycles=30, phase_offset_deg=-60.0, pre_roll=0.5)
    assert base.start_index == amd.start_index == 512
    assert base.active.size == amd.active.size == 10240

    def phase(x):
        t = np.arange(x.size) / FS
        return np.degrees(np.arctan2(x @ np.cos(2 * np.pi * 3 * t), x @ np.sin(2 * np.pi * 3 * t)))

    assert phase(amd.active) - phase(base.active) == pytest.approx(-60.0, abs=1e-9)
    assert np.max(np.abs(amd.active)) == pytest.approx(0.8 * 0.0254, rel=1e-4)
    plain = sg.sine(3.0, 0.1 * sg.G, duration=10.0, phase_deg=0.0, pre_roll=0.5)
    np.testing.assert_array_equal(plain.samples, base.samples)


def test_pre_and_post_roll_are_quiet():
    bare = sg.sine(5.0, 1.0, duration=1.0)
    padded = sg.sine(5.0, 1.0, duration=1.0, pre_roll=0.25, post_roll=0.75)
    assert padded.metadata['pre_roll_samples'] == 256
    assert padded.metadata['post_roll_samples'] == 768
    assert len(padded) == 256 + 1024 + 768
    assert not padded.samples[:256].any() and not padded.samples[-768:].any()
    assert np.array_equal(padded.active, bare.samples)
    x, n_pre = sg.pad_quiet(np.ones(3), FS, pre_roll=2 / FS, post_roll=1 / FS)
    assert n_pre == 2
    np.testing.assert_array_equal(x, [0, 0, 1, 1, 1, 0])


def test_fade_in_out_raised_cosine():
    sig = sg.sine(10.0, 1.0, duration=2.0, fade_in=0.5, fade_out=0.25)
    x = sig.active
    assert x[0] == 0.0 and x[-1] == 0.0
    assert sig.metadata['fade_in_samples'] == 512
    plain = sg.sine(10.0, 1.0, duration=2.0).active
    np.testing.assert_array_equal(x[512:-256], plain[512:-256])
    envelope = x[1:512] / plain[1:512]
    ok = np.abs(plain[1:512]) > 1e-3
    assert np.all(np.diff(envelope[ok]) > 0)


# --------------------------------------------------------------------------- refusals

def _with(**changes):
    description = dict(PAPER_EXAMPLE)
    description.update(changes)
    return {k: v for k, v in description.items() if v is not None}


REFUSALS = [
    (_with(amplitude=-1.0), 'amplitude'),
    (_with(amplitude='big'), 'amplitude'),
    (_with(amplitude=True), 'amplitude'),
    (_with(f_max=600.0), 'f_max'),
    (_with(f_max=512.0), 'f_max'),                  # Nyquist itself
    (_with(f_min=0.3, f_max=0.4), 'f_max'),         # no line between 0.25 and 0.5 Hz
    (_with(f_min=120.0), 'f_max'),                  # f_max below f_min
    (_with(f_min=-1.0), 'f_min'),
    (_with(period_samples=1), 'period_samples'),
    (_with(period_samples=4096.5), 'period_samples'),
    (_with(periods=0), 'periods'),
    (_with(periods=2.5), 'periods'),
    (_with(lines=100), 'lines'),                    # together with f_max
    (_with(f_max=None), 'f_max'),
    (_with(f_max=None, lines=5000), 'lines'),
    (_with(crest_iterations=-1), 'crest_iterations'),
    (_with(amplitude_convention='rms_peak'), 'amplitude_convention'),
    (_with(phases='newman'), 'phases'),
    (_with(phases='random', seed=-1), 'seed'),
    (_with(fs=-1024.0), 'fs'),
    (_with(pre_roll=-0.5), 'pre_roll'),
    (_with(post_roll=float('nan')), 'post_roll'),
    (_with(fade_in=20.0, fade_out=20.0), 'fade_out'),
    (_with(amplitdue=1.0), 'amplitdue'),
    (_with(type='noise'), 'type'),
    ({'amplitude': 1.0}, 'type'),
    ({'type': 'multisine', 'f_max': 10.0}, 'amplitude'),
    ({'type': 'elcentro', 'amplitude': 1.0, 'compression': 0.5}, 'compression'),
    ({'type': 'elcentro', 'amplitude': 1.0, 'taper': 10.0}, 'taper'),
    ({'type': 'elcentro', 'amplitude': 1.0, 'fade_in': 1.0}, 'fade_in'),
    ({'type': 'sine', 'frequency': 600.0, 'amplitude': 1.0, 'duration': 1.0}, 'frequency'),
    ({'type': 'sine', 'frequency': 1.0, 'amplitude': 1.0}, 'duration'),
    ({'type': 'sine', 'frequency': 1.0, 'amplitude': 1.0, 'duration': 1, 'cycles': 2},
     'cycles'),
    ({'type': 'sine', 'frequency': 1.0, 'amplitude': 1.0, 'duration': 1e-4}, 'duration'),
    ({'type': 'harmonic', 'frequency': 3.0, 'amplitude': 1.0, 'cycles': 3,
      'phase_offset_deg': 'lead'}, 'phase_offset_deg'),
    ({'type': 'square', 'frequency': 1.0, 'amplitude': 1.0, 'duration': 1, 'duty': 1.0},
     'duty'),
    ({'type': 'sawtooth', 'frequency': 1.0, 'amplitude': 1.0, 'duration': 1, 'width': 0.0},
     'width'),
    ({'type': 'triangle', 'frequency': 1.0, 'amplitude': 1.0, 'duration': 1, 'width': 0.5},
     'width'),
    ({'type': 'chirp', 'f_start': 1.0, 'f_end': 70.0, 'duration': 10.0, 'amplitude': 1.0,
      'method': 'cubic'}, 'method'),
    ({'type': 'chirp', 'f_start': 0.0, 'f_end': 70.0, 'duration': 10.0, 'amplitude': 1.0,
      'method': 'logarithmic'}, 'f_start'),
    ({'type': 'chirp', 'f_start': 1.0, 'f_end': 700.0, 'duration': 10.0, 'amplitude': 1.0},
     'f_end'),
]


@pytest.mark.parametrize('description, key', REFUSALS)
def test_refusals_name_the_key(description, key):
    with pytest.raises(ParameterError) as info:
        sg.build_signal(description)
    assert info.value.name == key
    assert f"'{key}'" in str(info.value)
    assert info.value.allowed


def test_numeric_strings_from_yaml_are_numbers():
    # PyYAML (YAML 1.1) reads 1e2 as the string '1e2'; it is taken as the number, as in
    # ds_sim.params.from_mapping
    text = _with(f_max='1e2', period_samples='4096', amplitude='4.903')
    sig = sg.build_signal(text)
    assert np.array_equal(sig.samples, sg.build_signal(PAPER_EXAMPLE).samples)
    assert sig.description['f_max'] == 100.0


def test_refusal_value_and_range_in_message():
    with pytest.raises(ParameterError) as info:
        sg.build_signal(_with(f_max=600.0))
    assert info.value.value == 600.0
    assert '600.0' in str(info.value) and '512.0' in str(info.value)


def test_refusal_prefix_and_fs_conflict():
    with pytest.raises(ParameterError) as info:
        sg.build_signal(_with(f_max=600.0), prefix='scenario.base')
    assert info.value.name == 'scenario.base.f_max'
    with pytest.raises(ParameterError) as info:
        sg.build_signal(_with(fs=2048.0), fs=1024.0)
    assert info.value.name == 'fs'
    with pytest.raises(ParameterError) as info:
        sg.build_signal(['multisine'])
    assert info.value.name == 'description'


def test_signal_types_lists_keys():
    types = sg.signal_types()
    assert set(types) == {'multisine', 'elcentro', 'sine', 'harmonic', 'square', 'sawtooth',
                          'triangle', 'chirp'}
    assert types['multisine']['required'] == ['amplitude']
    assert 'period_samples' in types['multisine']['keys']
    assert types['chirp']['required'] == ['f_start', 'f_end', 'duration', 'amplitude']


def test_sequence_plays_segments_in_order_and_rebuilds():
    quiet_then_shake = {'type': 'harmonic', 'frequency': 3.0, 'amplitude': 0.5,
                        'duration': 2.0, 'pre_roll': 1.0}
    kick = {'type': 'sine', 'frequency': 8.0, 'amplitude': 0.005, 'cycles': 1,
            'pre_roll': 0.5, 'post_roll': 2.375}
    flat = {'type': 'sequence'}
    for i, seg in enumerate((quiet_then_shake, kick), start=1):
        flat.update({f'segment{i}.{k}': v for k, v in seg.items()})
    sig = sg.build_signal(flat, fs=1024.0)
    parts = [sg.build_signal(seg, fs=1024.0) for seg in (quiet_then_shake, kick)]
    assert np.array_equal(sig.samples, np.concatenate([p.samples for p in parts]))
    assert list(sig.metadata['segment_starts']) == [0, 3 * 1024]
    assert np.array_equal(sg.build_signal(sig.description).samples, sig.samples)


@pytest.mark.parametrize('keys, named', [
    ({}, 'table.segment1.type'),
    ({'segment2.type': 'sine'}, 'table.segment1.type'),
    ({'segments': 3}, 'table.segments'),
    ({'segment1.type': 'sequence'}, 'table.segment1.type'),
    ({'segment1.type': 'sine', 'segment1.frequency': 3.0}, 'table.segment1.amplitude'),
])
def test_sequence_refusals_name_the_key(keys, named):
    with pytest.raises(ParameterError) as info:
        sg.build_signal({'type': 'sequence', **keys}, prefix='table')
    assert info.value.name == named
