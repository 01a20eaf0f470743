"""Excitation signals for the DS testbed, free of ROS.

Every signal is a 1-D float64 numpy array sampled at ``fs`` (default 1024 Hz, the rate of the
dissertation's real-time loop, section 3.4.3), in SI units: displacements in m, accelerations in
m/s^2 (``G`` = 9.80665 m/s^2 per g), frequencies in Hz, durations and phases in s and degrees.

Each generator returns a `Signal`: the samples, ``fs``, the complete description that rebuilds
it (``build_signal(sig.description)`` gives the same samples) and metadata (start index after
the pre-roll, crest factor and excited FFT bins of a multisine, ...).

Signal types (dissertation sections in brackets):

- ``multisine``  equal-amplitude sines on the FFT grid of one period, low crest factor
  (3.5.2.1, Fig. 3.34; the inputs of 3.5.2.2, 3.5.4, 4.4 and 4.5.2)
- ``elcentro``   the 1940 El Centro NS record, time-compressed and scaled (4.5.3)
- ``sine``, ``harmonic``  single sines; ``harmonic`` carries a phase offset for the
  base/AMD pairs of chapter 5 (5.3, 5.4)
- ``square``, ``sawtooth``, ``triangle``  function-generator waveforms (3.4.3); the sawtooth's
  constant-velocity ramps are the friction test of 3.5.1
- ``chirp``      linear or logarithmic sweep, e.g. the 1-70 Hz sweep of 3.3.2.2

`build_signal` makes any of them from a plain dict (a YAML scenario or ROS parameters) and
refuses unknown keys, unknown types and bad values with `ds_sim.params.ParameterError` naming
the key. `SignalStreamer` hands the samples out in chunks.
"""
import dataclasses
import functools
import inspect
import io
import math
import numbers
import re
from collections.abc import Mapping
from fractions import Fraction
from importlib import resources

import numpy as np
from scipy import signal as sps

from ds_sim.params import ParameterError, check_finite, check_nonnegative, check_positive
from ds_sim.units import G

__all__ = ['G', 'DEFAULT_FS', 'Signal', 'MultisinePeriod', 'build_signal',
           'signal_types', 'multisine', 'multisine_period', 'schroeder_phases',
           'crest_factor', 'elcentro', 'load_elcentro', 'sine', 'harmonic', 'square',
           'sawtooth', 'triangle', 'chirp', 'sequence', 'pad_quiet', 'apply_fade']

"""Standard gravity [m/s^2]; the El Centro record is stored in g."""

DEFAULT_FS = 1024.0
"""Sample rate of the dissertation's timed loop [Hz] (section 3.4.3)."""

_ELCENTRO_FILE = 'elcentro_1940_ns.txt'
_CLIP_FACTOR = 0.95          # clip level of the crest-factor iteration, times the best peak
PHASES = ('schroeder', 'random')
AMPLITUDE_CONVENTIONS = ('peak', 'rms', 'line')
_AA_ATTENUATION_DB = 80.0    # stop-band attenuation of the El Centro resampling filter
_AA_PASS_FRACTION = 0.9      # pass band edge as a fraction of the lower Nyquist frequency
_MAX_RATIO_DENOMINATOR = 1000


# --------------------------------------------------------------------------- value checks

def _numeric_string(value):
    """A string such as '1e2' (a number to YAML 1.2, a string to PyYAML) as a number."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _real(name, value):
    """A finite real number; refuses bools, non-numeric strings and None by name."""
    value = _numeric_string(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, 'a finite real number')
    return check_finite(name, value)


def _integer(name, value, low, high=None):
    """An integer in [low, high]; integral floats (4096.0, '4096') are accepted."""
    allowed = f'an integer >= {low}' if high is None else f'an integer in [{low}, {high}]'
    value = _numeric_string(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, allowed)
    if isinstance(value, numbers.Integral):
        result = int(value)
    else:
        as_float = float(value)
        if not (math.isfinite(as_float) and as_float.is_integer()):
            raise ParameterError(name, value, allowed)
        result = int(as_float)
    if result < low or (high is not None and result > high):
        raise ParameterError(name, value, allowed)
    return result


def _choice(name, value, options):
    if not isinstance(value, str) or value not in options:
        raise ParameterError(name, value, f'one of {list(options)}')
    return value


def _amplitude(value):
    return check_nonnegative('amplitude', _real('amplitude', value))


def _fs(value):
    return check_positive('fs', _real('fs', value))


def _seconds(name, value):
    return check_nonnegative(name, _real(name, value))


def _to_samples(seconds, fs):
    """Nearest whole number of samples (durations are quantised to the sample grid)."""
    return int(round(seconds * fs))


def _frequency_below_nyquist(name, value, fs, allow_zero=False):
    value = _real(name, value)
    nyquist = fs / 2.0
    low_ok = value >= 0.0 if allow_zero else value > 0.0
    if not (low_ok and value < nyquist):
        bracket = '[0' if allow_zero else '(0'
        raise ParameterError(name, value, f'in {bracket}, {nyquist}) Hz (below the Nyquist '
                                          f'frequency fs/2 for fs = {fs} Hz)')
    return value


def _active_length(duration, cycles, frequency, fs, minimum=1):
    """Number of samples from exactly one of `duration` [s] or `cycles` [-]."""
    if duration is None and cycles is None:
        raise ParameterError('duration', None, "a duration in s (or give 'cycles')")
    if duration is not None and cycles is not None:
        raise ParameterError('cycles', cycles, "absent when 'duration' is given")
    if duration is not None:
        name, seconds = 'duration', check_positive('duration', _real('duration', duration))
    else:
        name = 'cycles'
        seconds = check_positive('cycles', _real('cycles', cycles)) / frequency
    n = _to_samples(seconds, fs)
    if n < minimum:
        raise ParameterError(name, duration if cycles is None else cycles,
                             f'at least {minimum} sample(s) at fs = {fs} Hz '
                             f'(>= {minimum / fs} s)')
    return n


# --------------------------------------------------------------------------- result types

@dataclasses.dataclass(frozen=True, eq=False)
class Signal:
    """A sampled excitation signal.

    Attributes
    ----------
    samples : numpy.ndarray
        The samples, float64, SI units, including the quiet pre-roll and post-roll.
    fs : float
        Sample rate [Hz].
    description : dict
        The complete description, defaults filled in; ``build_signal(description)`` rebuilds
        the same samples.
    metadata : dict
        Derived facts. Always: ``type``, ``start_index`` (first sample after the pre-roll),
        ``active_samples``, ``pre_roll_samples``, ``post_roll_samples``, ``fade_in_samples``,
        ``fade_out_samples``. Type-specific entries are listed with each generator.
    """

    samples: np.ndarray
    fs: float
    description: dict
    metadata: dict

    def __len__(self):
        return int(self.samples.size)

    @property
    def duration(self):
        """Total duration [s], pre-roll and post-roll included."""
        return self.samples.size / self.fs

    @property
    def time(self):
        """Sample times [s], starting at 0 at the first pre-roll sample."""
        return np.arange(self.samples.size) / self.fs

    @property
    def start_index(self):
        """Index of the first sample after the pre-roll."""
        return self.metadata['start_index']

    @property
    def active(self):
        """The samples between the pre-roll and the post-roll (a view)."""
        start = self.metadata['start_index']
        return self.samples[start:start + self.metadata['active_samples']]


@dataclasses.dataclass(frozen=True, eq=False)
class MultisinePeriod:
    """One period of a multisine with unit peak, as made by `multisine_period`.

    Attributes
    ----------
    samples : numpy.ndarray
        One period, ``max(abs(samples)) == 1``.
    bins : numpy.ndarray
        Excited FFT bins (int) of the period, i.e. line frequencies ``bins * fs / N``.
    phases : numpy.ndarray
        Cosine phases [rad] of the lines.
    crest_factor : float
        Peak over RMS of the samples.
    initial_crest_factor : float
        Crest factor with the starting phases (Schroeder or random), for comparison.
    line_amplitude : float
        Amplitude of each sine component for unit peak.
    """

    samples: np.ndarray
    bins: np.ndarray
    phases: np.ndarray
    crest_factor: float
    initial_crest_factor: float
    line_amplitude: float


# --------------------------------------------------------------------------- common helpers

def crest_factor(x):
    """Crest factor ``max|x| / rms(x)`` of the samples `x`.

    Parameters
    ----------
    x : array_like
        Samples; for a periodic signal pass exactly one period (or whole periods).

    Returns
    -------
    float
        The crest factor; ``sqrt(2)`` for a sine, 1 for a square wave. NaN for all zeros.
    """
    x = np.asarray(x, dtype=float)
    rms = math.sqrt(float(np.mean(x * x))) if x.size else 0.0
    return float(np.max(np.abs(x))) / rms if rms > 0.0 else math.nan


def pad_quiet(x, fs=DEFAULT_FS, pre_roll=0.0, post_roll=0.0):
    """Surround samples with quiet (zero) samples.

    Parameters
    ----------
    x : array_like
        The samples.
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll : float
        Quiet time before and after [s], rounded to whole samples.

    Returns
    -------
    samples : numpy.ndarray
        ``[zeros(pre), x, zeros(post)]``.
    pre_samples : int
        Number of quiet samples in front, i.e. the index of ``x[0]``.
    """
    fs = _fs(fs)
    n_pre = _to_samples(_seconds('pre_roll', pre_roll), fs)
    n_post = _to_samples(_seconds('post_roll', post_roll), fs)
    x = np.asarray(x, dtype=float)
    return np.concatenate([np.zeros(n_pre), x, np.zeros(n_post)]), n_pre


def _cosine_ramp(n):
    """Raised-cosine ramp 0 -> 1 over n samples; the first value is exactly 0."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(n) / n))


def apply_fade(x, fs=DEFAULT_FS, fade_in=0.0, fade_out=0.0, names=('fade_in', 'fade_out')):
    """Raised-cosine fade-in and fade-out.

    The fade-in multiplies the first ``round(fade_in*fs)`` samples by
    ``0.5*(1 - cos(pi*n/n_in))``, n = 0..n_in-1 (so the first sample becomes exactly 0); the
    fade-out is its mirror image at the end (the last sample becomes exactly 0).

    Parameters
    ----------
    x : array_like
        The samples (not modified).
    fs : float
        Sample rate [Hz].
    fade_in, fade_out : float
        Fade durations [s]; together at most the duration of `x`.
    names : tuple of str
        Parameter names used in refusals.

    Returns
    -------
    numpy.ndarray
        The faded copy.
    """
    fs = _fs(fs)
    n_in = _to_samples(_seconds(names[0], fade_in), fs)
    n_out = _to_samples(_seconds(names[1], fade_out), fs)
    y = np.array(x, dtype=float)
    if n_in + n_out > y.size:
        raise ParameterError(names[1], fade_out, f'{names[0]} + {names[1]} <= the signal '
                                                 f'duration {y.size / fs} s')
    if n_in:
        y[:n_in] *= _cosine_ramp(n_in)
    if n_out:
        y[y.size - n_out:] *= _cosine_ramp(n_out)[::-1]
    return y


def _finish(kind, active, fs, description, metadata, pre_roll, post_roll,
            fade_in=0.0, fade_out=0.0):
    """Fade, pad and wrap the active samples into a `Signal`."""
    faded = apply_fade(active, fs, fade_in, fade_out)
    samples, n_pre = pad_quiet(faded, fs, pre_roll, post_roll)
    common = {
        'type': kind,
        'start_index': n_pre,
        'active_samples': int(active.size),
        'pre_roll_samples': n_pre,
        'post_roll_samples': int(samples.size - n_pre - active.size),
        'fade_in_samples': _to_samples(fade_in, fs),
        'fade_out_samples': _to_samples(fade_out, fs),
    }
    common.update(metadata)
    return Signal(samples=samples, fs=fs, description={'type': kind, **description},
                  metadata=common)


def _check_rolls(pre_roll, post_roll, fade_in=0.0, fade_out=0.0):
    return (_seconds('pre_roll', pre_roll), _seconds('post_roll', post_roll),
            _seconds('fade_in', fade_in), _seconds('fade_out', fade_out))


# --------------------------------------------------------------------------- multisine

def schroeder_phases(n_lines):
    """Schroeder phases ``-pi*k*(k-1)/K``, k = 1..K, for K equal-amplitude lines [rad].

    Parameters
    ----------
    n_lines : int
        Number of lines K (>= 1).

    Returns
    -------
    numpy.ndarray
        The K phases.
    """
    n_lines = _integer('lines', n_lines, 1)
    k = np.arange(1, n_lines + 1, dtype=float)
    return -np.pi * k * (k - 1.0) / n_lines


def _excited_bins(period_samples, fs, f_min, f_max, lines):
    df = fs / period_samples
    top = (period_samples - 1) // 2          # highest bin below the Nyquist frequency
    f_min = _real('f_min', f_min)
    if not 0.0 <= f_min < fs / 2.0:
        raise ParameterError('f_min', f_min, f'in [0, {fs / 2.0}) Hz')
    k_lo = max(1, math.ceil(f_min / df - 1e-9))      # DC is never excited
    if f_max is not None and lines is not None:
        raise ParameterError('lines', lines, "absent when 'f_max' is given")
    if f_max is None and lines is None:
        raise ParameterError('f_max', None, "an upper band edge in Hz (or give 'lines')")
    if f_max is not None:
        f_max = _frequency_below_nyquist('f_max', f_max, fs)
        if f_max < f_min:
            raise ParameterError('f_max', f_max, f'>= f_min = {f_min} Hz')
        k_hi = min(top, math.floor(f_max / df + 1e-9))
        if k_hi < k_lo:
            raise ParameterError('f_max', f_max, f'a band [f_min, f_max] holding at least one '
                                                 f'FFT line (resolution fs/N = {df} Hz)')
    else:
        available = top - k_lo + 1
        if available < 1:
            raise ParameterError('f_min', f_min, f'below the highest FFT line {top * df} Hz')
        lines = _integer('lines', lines, 1, available)
        k_hi = k_lo + lines - 1
    return np.arange(k_lo, k_hi + 1)


def _synthesise(bins, phases, n):
    spectrum = np.zeros(n // 2 + 1, dtype=complex)
    spectrum[bins] = np.exp(1j * phases)
    return np.fft.irfft(spectrum, n)


def _start_phases(kind, n_lines, seed):
    if kind == 'schroeder':
        return schroeder_phases(n_lines)
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, n_lines)


def multisine_period(period_samples=4096, fs=DEFAULT_FS, f_min=0.0, f_max=None, lines=None,
                     crest_iterations=200, phases='schroeder', seed=0):
    """One period of a low-crest-factor multisine with unit peak.

    The lines are the FFT bins k of an N-sample period with ``f_min <= k*fs/N <= f_max``
    (DC and the Nyquist bin are never excited), or `lines` consecutive bins from the first
    bin at or above `f_min`. All lines have the same amplitude. The phases start as Schroeder
    phases (`phases` 'schroeder': each line's energy comes at its own time of the period, as
    in a sweep) or uniformly random ones ('random', from `seed`: no such order) and are then
    improved by a time/frequency-domain swapping iteration in the spirit
    of Van der Ouderaa, Schoukens and Renneboog (1988): clip the time signal at 0.95 times the
    best peak found so far, take the phases of the clipped signal's spectrum on the excited
    bins, resynthesise with flat amplitudes, keep the best. The result is always a flat
    spectrum on exactly the excited bins.

    Parameters
    ----------
    period_samples : int
        Period N in samples (>= 2).
    fs : float
        Sample rate [Hz]; the line spacing is ``fs/N``.
    f_min, f_max : float
        Band edges [Hz], ``0 <= f_min <= f_max < fs/2``.
    lines : int, optional
        Number of lines instead of `f_max`.
    crest_iterations : int
        Iterations of the crest-factor minimisation (0: the starting phases). From random
        phases it needs about 2000 (1-100 Hz, 397 lines: crest factor 1.46-1.49 for seeds 0-2;
        1.9-2.2 after 200).
    phases : str
        Starting phases, one of `PHASES`.
    seed : int
        Seed of the random starting phases (>= 0).

    Returns
    -------
    MultisinePeriod
    """
    fs = _fs(fs)
    n = _integer('period_samples', period_samples, 2)
    iterations = _integer('crest_iterations', crest_iterations, 0)
    kind = _choice('phases', phases, PHASES)
    seed = _integer('seed', seed, 0)
    bins = _excited_bins(n, fs, f_min, f_max, lines)
    return _optimised_period(n, int(bins[0]), int(bins[-1]), iterations, kind, seed)


@functools.lru_cache(maxsize=32)
def _optimised_period(n, k_lo, k_hi, iterations, kind, seed):
    """`multisine_period` on the bins k_lo..k_hi, cached (its arrays read-only): the
    reproduction and the sweeps build the same period for many cases, and its 200
    crest-factor iterations take about 0.5 s."""
    bins = np.arange(k_lo, k_hi + 1)
    phases = _start_phases(kind, bins.size, seed)
    x = _synthesise(bins, phases, n)
    initial_cf = best_cf = crest_factor(x)
    best_phases = phases
    for _ in range(iterations):
        level = _CLIP_FACTOR * best_cf * math.sqrt(float(np.mean(x * x)))
        phases = np.angle(np.fft.rfft(np.clip(x, -level, level))[bins])
        x = _synthesise(bins, phases, n)
        cf = crest_factor(x)
        if cf < best_cf:
            best_cf, best_phases = cf, phases
    x = _synthesise(bins, best_phases, n)
    peak = float(np.max(np.abs(x)))
    x = x / peak
    for array in (x, bins, best_phases):
        array.flags.writeable = False
    return MultisinePeriod(samples=x, bins=bins, phases=best_phases,
                           crest_factor=crest_factor(x), initial_crest_factor=initial_cf,
                           line_amplitude=2.0 / n / peak)


def multisine(amplitude, period_samples=4096, f_min=0.0, f_max=None, lines=None, periods=1,
              crest_iterations=200, fs=DEFAULT_FS, pre_roll=0.0, post_roll=0.0, fade_in=0.0,
              fade_out=0.0, amplitude_convention='peak', phases='schroeder', seed=0):
    """Periodic multisine: one period from `multisine_period`, scaled and tiled.

    Periods are bit-for-bit identical (one period is built and repeated).

    Parameters
    ----------
    amplitude : float
        Size of the signal in the sense of `amplitude_convention` [signal unit: m, m/s^2, V].
    amplitude_convention : str
        'peak' (``max|x|`` over the samples), 'rms' (of a period) or 'line' (the amplitude of
        each sine): the readings of the dissertation's "0.5 g multisine" (section 4.4;
        docs/reproduction_notes.md, family 2, compares them).
    period_samples : int
        Period N [samples]; the line spacing is ``fs/N`` [Hz].
    f_min, f_max : float
        Band [Hz]; see `multisine_period`.
    lines : int, optional
        Number of lines instead of `f_max`.
    periods : int
        Number of periods (>= 1).
    crest_iterations : int
        Iterations of the crest-factor minimisation (0: the starting phases).
    phases, seed
        Starting phases; see `multisine_period`.
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll : float
        Quiet time before and after [s].
    fade_in, fade_out : float
        Raised-cosine fades [s] over the first / last periods; faded periods are not in
        steady state (see ``steady_periods``).

    Returns
    -------
    Signal
        Metadata: ``crest_factor``, ``initial_crest_factor``, ``excited_bins`` (bins of one
        period), ``frequencies`` [Hz], ``peak``, ``rms``, ``line_amplitude``, ``resolution`` [Hz],
        ``period_samples``, ``periods``, ``first_period_start`` (sample index of the first
        period, = ``start_index``), ``steady_periods`` (range of period indices untouched by
        the fades).
    """
    amplitude = _amplitude(amplitude)
    convention = _choice('amplitude_convention', amplitude_convention, AMPLITUDE_CONVENTIONS)
    fs = _fs(fs)
    periods = _integer('periods', periods, 1)
    crest_iterations = _integer('crest_iterations', crest_iterations, 0)
    pre_roll, post_roll, fade_in, fade_out = _check_rolls(pre_roll, post_roll, fade_in,
                                                          fade_out)
    period = multisine_period(period_samples, fs, f_min, f_max, lines, crest_iterations, phases,
                              seed)
    n = period.samples.size
    # the period has unit peak: its rms is 1 / crest factor, each line `line_amplitude`
    unit = {'peak': 1.0, 'rms': 1.0 / period.crest_factor, 'line': period.line_amplitude}
    peak = amplitude / unit[convention]
    one = peak * period.samples
    active = np.tile(one, periods)
    n_in, n_out = _to_samples(fade_in, fs), _to_samples(fade_out, fs)
    description = {
        'amplitude': amplitude, 'period_samples': n, 'f_min': float(f_min),
        'f_max': None if f_max is None else float(f_max),
        'lines': None if lines is None else int(period.bins.size), 'periods': periods,
        'crest_iterations': crest_iterations, 'fs': fs, 'pre_roll': pre_roll,
        'post_roll': post_roll, 'fade_in': fade_in, 'fade_out': fade_out,
        'amplitude_convention': convention, 'phases': phases, 'seed': int(seed),
    }
    first_steady = -(-n_in // n)
    stop_steady = periods - (-(-n_out // n))
    metadata = {
        'crest_factor': period.crest_factor,
        'initial_crest_factor': period.initial_crest_factor,
        'excited_bins': period.bins.copy(),
        'frequencies': period.bins * (fs / n),
        'peak': peak,
        'rms': peak / period.crest_factor,
        'line_amplitude': peak * period.line_amplitude,
        'resolution': fs / n,
        'period_samples': n,
        'periods': periods,
        'steady_periods': range(first_steady, max(first_steady, stop_steady)),
    }
    result = _finish('multisine', active, fs, description, metadata, pre_roll, post_roll,
                     fade_in, fade_out)
    result.metadata['first_period_start'] = result.metadata['start_index']
    return result


# --------------------------------------------------------------------------- El Centro

def load_elcentro():
    """The 1940 El Centro NS record as stored with the package.

    Returns
    -------
    acceleration : numpy.ndarray
        Ground acceleration [m/s^2] (the file is in g; multiplied by `G`).
    dt : fractions.Fraction
        Time step [s] from the file header (1/50 s).
    """
    package = resources.files(__package__ or 'ds_testbed')
    text = package.joinpath('data').joinpath(_ELCENTRO_FILE).read_text(encoding='utf-8')
    header = '\n'.join(line for line in text.splitlines() if line.startswith('#'))
    step = re.search(r'time step:\s*([0-9.]+)\s*s', header, re.IGNORECASE)
    count = re.search(r'Samples:\s*([0-9]+)', header)
    if step is None or count is None:
        raise RuntimeError(f'{_ELCENTRO_FILE}: header lacks the time step or sample count')
    values = np.loadtxt(io.StringIO(text), comments='#', dtype=float)
    if values.size != int(count.group(1)):
        raise RuntimeError(f'{_ELCENTRO_FILE}: {values.size} samples, header says '
                           f'{count.group(1)}')
    return values * G, Fraction(step.group(1))


def _resampling_ratio(fs, dt, compression):
    """Rational up/down with up/down ~= fs * dt / compression (denominator <= 1000)."""
    exact = Fraction(fs) * dt / Fraction(compression)
    ratio = exact.limit_denominator(_MAX_RATIO_DENOMINATOR)
    if ratio == 0:
        raise ParameterError('compression', compression,
                             f'<= {float(Fraction(fs) * dt) * _MAX_RATIO_DENOMINATOR} at '
                             f'fs = {fs} Hz')
    return ratio.numerator, ratio.denominator


def _anti_alias_filter(up, down):
    """Kaiser-window FIR low-pass at the up-sampled rate for resample_poly.

    Stop band from the lower of the two Nyquist frequencies (normalised 1/max(up, down)),
    pass band up to 0.9 of it, 80 dB attenuation. Odd length, linear phase.
    """
    stop = 1.0 / max(up, down)
    passband = _AA_PASS_FRACTION * stop
    numtaps, beta = sps.kaiserord(_AA_ATTENUATION_DB, stop - passband)
    numtaps += 1 - numtaps % 2
    return sps.firwin(numtaps, 0.5 * (passband + stop), window=('kaiser', beta))


def elcentro(amplitude, compression=3.0, taper=0.25, fs=DEFAULT_FS, pre_roll=0.0,
             post_roll=0.0):
    """The 1940 El Centro NS ground acceleration, time-compressed, resampled, tapered, scaled.

    The time axis of the record (0.02 s step, 1559 samples, 31.18 s) is divided by
    `compression`, which makes it a record sampled at ``50*compression`` Hz. It is resampled
    to `fs` with `scipy.signal.resample_poly` at the rational ratio up/down closest to
    ``fs / (50*compression)`` with denominator <= 1000 (exact for compression factors with few
    decimals, e.g. 3 -> 512/75 at 1024 Hz; otherwise the relative error is below ~1e-6 and
    the compression actually applied is reported). The polyphase filter is a linear-phase
    Kaiser FIR with 80 dB stop band from the lower of the two Nyquist frequencies
    (``25*compression`` Hz when up-sampling, ``fs/2`` when down-sampling) and pass band to 0.9
    of it, so nothing is imaged above ``25*compression`` Hz and nothing aliases. A
    raised-cosine taper of `taper` seconds at each end makes the first and last samples zero;
    finally the signal is scaled so that its peak is exactly `amplitude`.

    Parameters
    ----------
    amplitude : float
        Peak ground acceleration [m/s^2] (0.9 g = 8.826 m/s^2, 1.4 g = 13.73 m/s^2 in 4.5.3).
    compression : float
        Time-compression factor (>= 1); the record lasts 31.18 s / compression.
    taper : float
        Raised-cosine taper at each end [s, compressed time].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll : float
        Quiet time before and after [s].

    Returns
    -------
    Signal
        Metadata: ``compression``, ``effective_compression``, ``resample_up``,
        ``resample_down``, ``source_dt`` [s], ``source_samples``, ``source_peak`` [m/s^2],
        ``scale`` (applied to the resampled, tapered record), ``original_band`` [Hz, = 25 *
        compression, the compressed record's Nyquist frequency], ``anti_alias_passband`` and
        ``anti_alias_stopband`` [Hz], ``filter_taps``, ``taper_samples``,
        ``compressed_duration`` [s].
    """
    amplitude = _amplitude(amplitude)
    compression = _real('compression', compression)
    if compression < 1.0:
        raise ParameterError('compression', compression, '>= 1 (1 = real time)')
    taper = _seconds('taper', taper)
    fs = _fs(fs)
    pre_roll, post_roll, _, _ = _check_rolls(pre_roll, post_roll)

    record, dt = load_elcentro()
    up, down = _resampling_ratio(fs, dt, compression)
    effective = float(Fraction(fs) * dt * down / up)
    source_rate = fs * down / up                  # compressed record's rate [Hz]
    if up == down == 1:
        resampled, taps = record.copy(), 0
    else:
        h = _anti_alias_filter(up, down)
        resampled, taps = sps.resample_poly(record, up, down, window=h), h.size
    n_taper = _to_samples(taper, fs)
    if 2 * n_taper > resampled.size:
        raise ParameterError('taper', taper, f'<= half the compressed record, '
                                             f'{resampled.size / fs / 2} s')
    tapered = apply_fade(resampled, fs, taper, taper, names=('taper', 'taper'))
    peak = float(np.max(np.abs(tapered)))
    active = amplitude * (tapered / peak)
    lower_nyquist = min(source_rate, fs) / 2.0
    description = {'amplitude': amplitude, 'compression': compression, 'taper': taper,
                   'fs': fs, 'pre_roll': pre_roll, 'post_roll': post_roll}
    metadata = {
        'compression': compression,
        'effective_compression': effective,
        'resample_up': up,
        'resample_down': down,
        'source_dt': float(dt),
        'source_samples': int(record.size),
        'source_peak': float(np.max(np.abs(record))),
        'scale': amplitude / peak,
        'original_band': source_rate / 2.0,
        'anti_alias_passband': _AA_PASS_FRACTION * lower_nyquist,
        'anti_alias_stopband': lower_nyquist,
        'filter_taps': int(taps),
        'taper_samples': n_taper,
        'compressed_duration': record.size * float(dt) / effective,
    }
    return _finish('elcentro', active, fs, description, metadata, pre_roll, post_roll)


# --------------------------------------------------------------------------- cyclic signals

def _cycle_position(n, frequency, fs, phase_deg):
    """Position within the cycle, in [0, 1), of samples 0..n-1."""
    return np.mod(np.arange(n) * (frequency / fs) + phase_deg / 360.0, 1.0)


def _cyclic_common(frequency, amplitude, duration, cycles, fs, phase_name, phase):
    fs = _fs(fs)
    amplitude = _amplitude(amplitude)
    frequency = _frequency_below_nyquist('frequency', frequency, fs)
    phase = _real(phase_name, phase)
    n = _active_length(duration, cycles, frequency, fs)
    return fs, amplitude, frequency, phase, n


def _cyclic_description(frequency, amplitude, duration, cycles, fs, pre_roll, post_roll,
                        fade_in, fade_out, **extra):
    return {'frequency': frequency, 'amplitude': amplitude,
            'duration': None if duration is None else float(duration),
            'cycles': None if cycles is None else float(cycles), **extra, 'fs': fs,
            'pre_roll': pre_roll, 'post_roll': post_roll, 'fade_in': fade_in,
            'fade_out': fade_out}


def _sine_signal(kind, phase_name, frequency, amplitude, duration, cycles, phase, fs,
                 pre_roll, post_roll, fade_in, fade_out):
    fs, amplitude, frequency, phase, n = _cyclic_common(frequency, amplitude, duration, cycles,
                                                        fs, phase_name, phase)
    rolls = _check_rolls(pre_roll, post_roll, fade_in, fade_out)
    t = np.arange(n) / fs
    active = amplitude * np.sin(2.0 * np.pi * frequency * t + np.deg2rad(phase))
    description = _cyclic_description(frequency, amplitude, duration, cycles, fs, *rolls,
                                      **{phase_name: phase})
    metadata = {'frequency': frequency, 'period': 1.0 / frequency, phase_name: phase}
    return _finish(kind, active, fs, description, metadata, *rolls)


def sine(frequency, amplitude, duration=None, cycles=None, phase_deg=0.0, fs=DEFAULT_FS,
         pre_roll=0.0, post_roll=0.0, fade_in=0.0, fade_out=0.0):
    """Sine ``amplitude * sin(2*pi*frequency*t + phase)``, t = 0 at the first active sample.

    Parameters
    ----------
    frequency : float
        Frequency [Hz], below fs/2.
    amplitude : float
        Amplitude [signal unit].
    duration : float, optional
        Duration [s]; or give `cycles`.
    cycles : float, optional
        Number of cycles instead of `duration`.
    phase_deg : float
        Phase at t = 0 [deg].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll, fade_in, fade_out : float
        Quiet time and raised-cosine fades [s].

    Returns
    -------
    Signal
        Metadata: ``frequency``, ``period`` [s], ``phase_deg``.
    """
    return _sine_signal('sine', 'phase_deg', frequency, amplitude, duration, cycles,
                        phase_deg, fs, pre_roll, post_roll, fade_in, fade_out)


def harmonic(frequency, amplitude, duration=None, cycles=None, phase_offset_deg=0.0,
             fs=DEFAULT_FS, pre_roll=0.0, post_roll=0.0, fade_in=0.0, fade_out=0.0):
    """Harmonic input with a phase offset, for the steady-state protocol of chapter 5.

    ``amplitude * sin(2*pi*frequency*t + phase_offset)`` with t = 0 at the first sample after
    the pre-roll. Two harmonics built with the same `frequency`, `fs` and `pre_roll` are
    sample-aligned, so e.g. the base excitation (3 Hz, 0.1 g = 0.981 m/s^2, offset 0) and the
    AMD command (3 Hz, 0.8 in = 0.02032 m, offset phi) differ by exactly phi.

    Parameters
    ----------
    frequency : float
        Frequency [Hz], below fs/2.
    amplitude : float
        Amplitude [signal unit].
    duration : float, optional
        Duration [s]; or give `cycles`.
    cycles : float, optional
        Number of cycles instead of `duration`.
    phase_offset_deg : float
        Phase offset relative to ``sin(2*pi*frequency*t)`` [deg].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll, fade_in, fade_out : float
        Quiet time and raised-cosine fades [s].

    Returns
    -------
    Signal
        Metadata: ``frequency``, ``period`` [s], ``phase_offset_deg``.
    """
    return _sine_signal('harmonic', 'phase_offset_deg', frequency, amplitude, duration, cycles,
                        phase_offset_deg, fs, pre_roll, post_roll, fade_in, fade_out)


def square(frequency, amplitude, duration=None, cycles=None, duty=0.5, phase_deg=0.0,
           fs=DEFAULT_FS, pre_roll=0.0, post_roll=0.0, fade_in=0.0, fade_out=0.0):
    """Square wave: +amplitude for the first `duty` fraction of each cycle, then -amplitude.

    Sampled without band limitation, as a function generator does; the edges fall on the
    sample grid (jitter of up to one sample when fs/frequency is not an integer).

    Parameters
    ----------
    frequency : float
        Frequency [Hz], below fs/2.
    amplitude : float
        Amplitude [signal unit].
    duration : float, optional
        Duration [s]; or give `cycles`.
    cycles : float, optional
        Number of cycles instead of `duration`.
    duty : float
        Fraction of the cycle at +amplitude, in (0, 1).
    phase_deg : float
        Position in the cycle at t = 0 [deg, 360 = one cycle].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll, fade_in, fade_out : float
        Quiet time and raised-cosine fades [s].

    Returns
    -------
    Signal
        Metadata: ``frequency``, ``period`` [s], ``duty``.
    """
    fs, amplitude, frequency, phase, n = _cyclic_common(frequency, amplitude, duration, cycles,
                                                        fs, 'phase_deg', phase_deg)
    duty = _real('duty', duty)
    if not 0.0 < duty < 1.0:
        raise ParameterError('duty', duty, 'in (0, 1)')
    rolls = _check_rolls(pre_roll, post_roll, fade_in, fade_out)
    u = _cycle_position(n, frequency, fs, phase)
    active = np.where(u < duty, amplitude, -amplitude)
    description = _cyclic_description(frequency, amplitude, duration, cycles, fs, *rolls,
                                      duty=duty, phase_deg=phase)
    metadata = {'frequency': frequency, 'period': 1.0 / frequency, 'duty': duty}
    return _finish('square', active, fs, description, metadata, *rolls)


def _ramp_wave(kind, frequency, amplitude, duration, cycles, width, phase_deg, fs, pre_roll,
               post_roll, fade_in, fade_out):
    fs, amplitude, frequency, phase, n = _cyclic_common(frequency, amplitude, duration, cycles,
                                                        fs, 'phase_deg', phase_deg)
    width = _real('width', width)
    if not 0.0 < width <= 1.0:
        raise ParameterError('width', width, 'in (0, 1] (fraction of the cycle rising)')
    rolls = _check_rolls(pre_roll, post_roll, fade_in, fade_out)
    # shift by width/2 so that the wave starts at 0 on the rising ramp (phase 0)
    u = _cycle_position(n, frequency, fs, phase + 180.0 * width)
    rising = u < width
    active = np.empty(n)
    active[rising] = -1.0 + 2.0 * u[rising] / width
    if width < 1.0:
        active[~rising] = 1.0 - 2.0 * (u[~rising] - width) / (1.0 - width)
    active *= amplitude
    rise = 2.0 * amplitude * frequency / width
    fall = -2.0 * amplitude * frequency / (1.0 - width) if width < 1.0 else -math.inf
    description = _cyclic_description(frequency, amplitude, duration, cycles, fs, *rolls,
                                      phase_deg=phase)
    if kind == 'sawtooth':
        description['width'] = width
    metadata = {'frequency': frequency, 'period': 1.0 / frequency, 'width': width,
                'rise_velocity': rise, 'fall_velocity': fall}
    return _finish(kind, active, fs, description, metadata, *rolls)


def sawtooth(frequency, amplitude, duration=None, cycles=None, width=1.0, phase_deg=0.0,
             fs=DEFAULT_FS, pre_roll=0.0, post_roll=0.0, fade_in=0.0, fade_out=0.0):
    """Sawtooth: straight ramps from -amplitude to +amplitude and back.

    The rising ramp takes the fraction `width` of each cycle and the falling ramp the rest, so
    both edges have constant slope: ``rise_velocity = 2*amplitude*frequency/width`` and
    ``fall_velocity = -2*amplitude*frequency/(1 - width)`` [signal unit/s]. For the friction
    test of section 3.5.1 (displacement command, constant shaker velocity, zero acceleration
    on the straight edges) pick amplitude and frequency for the velocity wanted; with
    ``width = 1`` the return is a jump of 2*amplitude within one sample, which a displacement
    command to a hydraulic actuator should not carry; use width < 1 (0.5 is the triangle).
    Phase 0 starts at 0 on the rising ramp.

    Parameters
    ----------
    frequency : float
        Frequency [Hz], below fs/2.
    amplitude : float
        Amplitude [signal unit].
    duration : float, optional
        Duration [s]; or give `cycles`.
    cycles : float, optional
        Number of cycles instead of `duration`.
    width : float
        Fraction of the cycle spent rising, in (0, 1].
    phase_deg : float
        Position in the cycle at t = 0 [deg, 360 = one cycle].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll, fade_in, fade_out : float
        Quiet time and raised-cosine fades [s].

    Returns
    -------
    Signal
        Metadata: ``frequency``, ``period`` [s], ``width``, ``rise_velocity``,
        ``fall_velocity`` [signal unit/s; -inf for width 1].
    """
    return _ramp_wave('sawtooth', frequency, amplitude, duration, cycles, width, phase_deg, fs,
                      pre_roll, post_roll, fade_in, fade_out)


def triangle(frequency, amplitude, duration=None, cycles=None, phase_deg=0.0, fs=DEFAULT_FS,
             pre_roll=0.0, post_roll=0.0, fade_in=0.0, fade_out=0.0):
    """Symmetric triangle wave (the sawtooth with width 0.5); starts at 0 rising, like a sine.

    Parameters
    ----------
    frequency : float
        Frequency [Hz], below fs/2.
    amplitude : float
        Amplitude [signal unit].
    duration : float, optional
        Duration [s]; or give `cycles`.
    cycles : float, optional
        Number of cycles instead of `duration`.
    phase_deg : float
        Position in the cycle at t = 0 [deg].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll, fade_in, fade_out : float
        Quiet time and raised-cosine fades [s].

    Returns
    -------
    Signal
        Metadata as for `sawtooth`; the velocities are ``+-4*amplitude*frequency``.
    """
    return _ramp_wave('triangle', frequency, amplitude, duration, cycles, 0.5, phase_deg, fs,
                      pre_roll, post_roll, fade_in, fade_out)


def chirp(f_start, f_end, duration, amplitude, method='linear', phase_deg=0.0, fs=DEFAULT_FS,
          pre_roll=0.0, post_roll=0.0, fade_in=0.0, fade_out=0.0):
    """Swept sine from `f_start` to `f_end` (up or down).

    ``amplitude * sin(phi(t) + phase)`` with instantaneous frequency ``phi'(t)/(2*pi)`` equal
    to `f_start` at the first active sample and `f_end` at the last one (T = (n-1)/fs):
    linear ``f(t) = f_start + (f_end - f_start) * t/T``, logarithmic
    ``f(t) = f_start * (f_end/f_start)**(t/T)``.

    Parameters
    ----------
    f_start, f_end : float
        Start and end frequency [Hz], below fs/2; > 0 (logarithmic) or >= 0 (linear).
    duration : float
        Sweep duration [s].
    amplitude : float
        Amplitude [signal unit].
    method : {'linear', 'logarithmic'}
        Sweep law.
    phase_deg : float
        Phase at t = 0 [deg].
    fs : float
        Sample rate [Hz].
    pre_roll, post_roll, fade_in, fade_out : float
        Quiet time and raised-cosine fades [s].

    Returns
    -------
    Signal
        Metadata: ``f_start``, ``f_end``, ``method``, ``sweep_time`` [s, = T].
    """
    fs = _fs(fs)
    method = _choice('method', method, ('linear', 'logarithmic'))
    log = method == 'logarithmic'
    f0 = _frequency_below_nyquist('f_start', f_start, fs, allow_zero=not log)
    f1 = _frequency_below_nyquist('f_end', f_end, fs, allow_zero=not log)
    amplitude = _amplitude(amplitude)
    phase = _real('phase_deg', phase_deg)
    duration = check_positive('duration', _real('duration', duration))
    n = _to_samples(duration, fs)
    if n < 2:
        raise ParameterError('duration', duration, f'at least 2 samples (>= {2 / fs} s)')
    rolls = _check_rolls(pre_roll, post_roll, fade_in, fade_out)
    sweep = (n - 1) / fs
    t = np.arange(n) / fs
    if log and f1 != f0:
        k = math.log(f1 / f0)
        cycles = f0 * sweep / k * np.expm1(k * t / sweep)
    else:
        cycles = f0 * t + 0.5 * (f1 - f0) / sweep * t * t
    active = amplitude * np.sin(2.0 * np.pi * cycles + np.deg2rad(phase))
    description = {'f_start': f0, 'f_end': f1, 'duration': float(duration),
                   'amplitude': amplitude, 'method': method, 'phase_deg': phase, 'fs': fs,
                   'pre_roll': rolls[0], 'post_roll': rolls[1], 'fade_in': rolls[2],
                   'fade_out': rolls[3]}
    metadata = {'f_start': f0, 'f_end': f1, 'method': method, 'sweep_time': sweep}
    return _finish('chirp', active, fs, description, metadata, *rolls)


# --------------------------------------------------------------------------- dict entry point

def sequence(segments, fs=DEFAULT_FS):
    """Signals played one after another: e.g. shakings of rising amplitude with quiet windows
    between them for free-vibration tests (chapter 5), in one test so that the soil keeps its
    state. Each segment lasts its pre-roll + active + post-roll; two sequences with segments of
    equal lengths stay aligned.

    Parameters
    ----------
    segments : sequence of Mapping
        Descriptions as for `build_signal` (not themselves sequences). In a scenario they are
        flat keys, ``segment1.type``, ``segment1.amplitude``, ``segment2.type``, ... (1, 2, ...
        in order, none missing).
    fs : float
        Sample rate [Hz] of every segment.

    Returns
    -------
    Signal
        Metadata: ``segment_starts`` (first sample of each segment), ``segment_types``.
    """
    fs = _fs(fs)
    if not segments:
        raise ParameterError('segment1.type', None, "given (a sequence needs segments)")
    parts, description = [], {}
    for i, segment in enumerate(segments, start=1):
        name = f'segment{i}'
        if isinstance(segment, Mapping) and segment.get('type') == 'sequence':
            raise ParameterError(f'{name}.type', 'sequence', 'a signal type other than sequence')
        part = build_signal(segment, fs, prefix=name)
        parts.append(part)
        description.update({f'{name}.{k}': v for k, v in part.description.items()})
    lengths = [len(part) for part in parts]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(int)
    first, last = parts[0].metadata, parts[-1].metadata
    samples = np.concatenate([part.samples for part in parts])
    metadata = {'type': 'sequence', 'start_index': first['start_index'],
                'active_samples': int(samples.size - first['pre_roll_samples'] -
                                      last['post_roll_samples']),
                'pre_roll_samples': first['pre_roll_samples'],
                'post_roll_samples': last['post_roll_samples'],
                'fade_in_samples': 0, 'fade_out_samples': 0,
                'segment_starts': starts, 'segment_types': [p.description['type'] for p in parts]}
    return Signal(samples=samples, fs=fs, description={'type': 'sequence', **description,
                                                       'fs': fs}, metadata=metadata)


def _segments(arguments):
    """The flat ``segment<N>.<key>`` keys of a sequence as a list of descriptions."""
    found = {}
    for key, value in arguments.items():
        head, _, rest = key.partition('.')
        index = head[len('segment'):]
        if not head.startswith('segment') or not index.isdigit() or int(index) < 1 or not rest:
            raise ParameterError(key, value, "a key 'segment<N>.<key>' of type 'sequence' "
                                 '(N = 1, 2, ...) or fs')
        found.setdefault(int(index), {})[rest] = value
    for n in range(1, len(found) + 1):
        if n not in found:
            raise ParameterError(f'segment{n}.type', None,
                                 f'given: segments are numbered 1 to {max(found)} without gaps')
    return [found[n] for n in sorted(found)]


_GENERATORS = {    'multisine': multisine,
    'elcentro': elcentro,
    'sine': sine,
    'harmonic': harmonic,
    'square': square,
    'sawtooth': sawtooth,
    'triangle': triangle,
    'chirp': chirp,
}


def _keys(function):
    """(all keys, required keys) of a generator."""
    parameters = inspect.signature(function).parameters.values()
    keys = [p.name for p in parameters]
    required = [p.name for p in parameters if p.default is inspect.Parameter.empty]
    return keys, required


def signal_types():
    """The signal types and their keys.

    Returns
    -------
    dict
        ``{type: {'keys': [...], 'required': [...]}}``; ``'type'`` itself is not listed.
    """
    result = {}
    for kind, function in _GENERATORS.items():
        keys, required = _keys(function)
        result[kind] = {'keys': keys, 'required': required}
    return result


def build_signal(description, fs=None, prefix=''):
    """Build a signal from a plain dict, as it comes from a YAML scenario or ROS parameters.

    Parameters
    ----------
    description : Mapping
        ``{'type': <one of signal_types()>, <key>: <value>, ...}``; the keys are the keyword
        arguments of the generator of that type (e.g. `multisine`), values in SI units.
        Keys whose value is None count as absent.
    fs : float, optional
        Sample rate [Hz] used when the description has no ``fs``; if both are given they must
        agree. Default `DEFAULT_FS`.
    prefix : str
        Prepended as ``'<prefix>.<key>'`` to the parameter name in refusals (e.g. the ROS
        parameter namespace).

    Returns
    -------
    Signal

    Raises
    ------
    ds_sim.params.ParameterError
        For an unknown type, an unknown or missing key, or a refused value, naming the key.

    Examples
    --------
    >>> sig = build_signal({'type': 'multisine', 'amplitude': 4.903, 'period_samples': 4096,
    ...                     'f_min': 0.25, 'f_max': 100, 'periods': 6, 'pre_roll': 0.5,
    ...                     'post_roll': 1.0})
    >>> sig.metadata['excited_bins'].size, sig.metadata['first_period_start']
    (400, 512)
    """
    try:
        return _build(description, fs)
    except ParameterError as exc:
        if not prefix:
            raise
        raise ParameterError(f'{prefix}.{exc.name}', exc.value, exc.allowed) from None


def _build(description, fs):
    if not isinstance(description, Mapping):
        raise ParameterError('description', description, "a mapping with a 'type' key")
    for key in description:
        if not isinstance(key, str):
            raise ParameterError(str(key), description[key], 'string keys')
    if 'type' not in description:
        raise ParameterError('type', None, f'one of {sorted(_GENERATORS)}')
    kind = _choice('type', description['type'], sorted(_GENERATORS) + ['sequence'])
    arguments = {k: v for k, v in description.items() if k != 'type' and v is not None}
    if fs is not None:
        fs = _fs(fs)
        if 'fs' in arguments and _fs(arguments['fs']) != fs:
            raise ParameterError('fs', arguments['fs'], f'absent or equal to fs = {fs} Hz')
        arguments['fs'] = fs
    if kind == 'sequence':
        fs = arguments.pop('fs', DEFAULT_FS)
        return sequence(_segments(arguments), fs)
    function = _GENERATORS[kind]
    keys, required = _keys(function)
    for key in sorted(arguments):
        if key not in keys:
            raise ParameterError(key, arguments[key], f"a key of type '{kind}': one of {keys}")
    for key in required:
        if key not in arguments:
            raise ParameterError(key, None, f"given (required for type '{kind}')")
    return function(**arguments)
