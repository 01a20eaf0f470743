"""Error metrics for DS tests: frequency responses and time histories, free of ROS.

Frequency domain (an estimated or simulated FRF ``F`` against a reference ``V``, e.g. the
measured DS loop against the virtual system, sections 3.5.2-3.5.4, 4.4, 4.5.2):
`complex_error`, `magnitude_error_db`, `phase_error_deg`, `peak_errors`.

Time domain (a measured history ``x_m`` against a target ``x_t``, section 4.5.3, in the style
of the RTHS benchmark problems): `nrmse_j2`, `peak_error_j3`, `estimate_delay`,
`frequency_evaluation_index`.

Every refusal raises `ds_sim.params.ParameterError` naming the parameter. Formulas and their
units are in each docstring and in ``docs/analysis.md``.
"""
import dataclasses
import numbers

import numpy as np

from ds_sim.params import ParameterError

__all__ = ['BandError', 'PeakErrors', 'FEIResult', 'complex_error', 'magnitude_error_db',
           'phase_error_deg', 'peak_errors', 'nrmse_j2', 'peak_error_j3', 'estimate_delay',
           'frequency_evaluation_index']


@dataclasses.dataclass(frozen=True)
class BandError:
    """Maximum and rms of an error over the lines of a band (units of the metric)."""

    max: float
    rms: float
    n_lines: int


@dataclasses.dataclass(frozen=True)
class PeakErrors:
    """Peak of |F| against the peak of |V| near a frequency.

    ``freq_error_hz = f_F - f_V`` [Hz], ``freq_error_rel = (f_F - f_V)/f_V`` [-],
    ``height_error_db = 20 log10(peak_F/peak_V)`` [dB], ``height_error_rel =
    (peak_F - peak_V)/peak_V`` [-].
    """

    f_peak_F: float
    f_peak_V: float
    peak_F: float
    peak_V: float
    freq_error_hz: float
    freq_error_rel: float
    height_error_db: float
    height_error_rel: float


@dataclasses.dataclass(frozen=True)
class FEIResult:
    """Frequency evaluation index over a band (see `frequency_evaluation_index`)."""

    fei: complex            # sum w FI / sum w  (= sum X_m conj X_t / sum |X_t|^2)
    amplitude: float        # sum w |FI| / sum w  [-]
    phase_deg: float        # angle(fei) [deg]
    f_eq: float             # sum w f / sum w  [Hz]
    delay_s: float          # -phase / (2 pi f_eq)  [s]
    n_lines: int


# --------------------------------------------------------------------------- checks

def _pair(F, V):
    F = np.asarray(F, dtype=complex)
    V = np.asarray(V, dtype=complex)
    if F.ndim != 1:
        raise ParameterError('F', f'array of shape {F.shape}', 'a 1-D FRF')
    if V.shape != F.shape:
        raise ParameterError('V', f'array of shape {V.shape}', f'the shape of F {F.shape}')
    return F, V


def _band_mask(freq, band, n):
    """Boolean mask of the lines in the closed band [lo, hi] [Hz]."""
    if freq is None:
        if band is not None:
            raise ParameterError('freq', None, "given when 'band' is given")
        return np.ones(n, dtype=bool)
    freq = np.asarray(freq, dtype=float)
    if freq.shape != (n,):
        raise ParameterError('freq', f'array of shape {freq.shape}', f'shape ({n},)')
    if band is None:
        return np.ones(n, dtype=bool)
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ParameterError('band', band, '(f_low, f_high) in Hz') from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ParameterError('band', band, '(f_low, f_high) with f_low <= f_high, finite')
    step = float(np.max(np.diff(np.sort(freq)))) if n > 1 else 0.0
    f_min, f_max = float(np.min(freq)), float(np.max(freq))
    mask = (freq >= lo) & (freq <= hi)
    if lo < f_min - step or hi > f_max + step or not mask.any():
        raise ParameterError('band', band, f'within the data, [{f_min}, {f_max}] Hz, and '
                                           'containing at least one line')
    return mask


def _series(measured, target, names=('measured', 'target')):
    m = np.asarray(measured, dtype=float)
    t = np.asarray(target, dtype=float)
    if m.ndim != 1 or m.size < 2:
        raise ParameterError(names[0], f'array of shape {m.shape}', '1-D, >= 2 samples')
    if t.shape != m.shape:
        raise ParameterError(names[1], f'{t.size} samples of shape {t.shape}',
                             f'the shape of {names[0]} {m.shape}')
    return m, t


# --------------------------------------------------------------------------- FRF

def complex_error(F, V, freq=None, band=None):
    """Normalised complex error ``e = max_band |F - V| / max_band |V|`` [-].

    Parameters
    ----------
    F, V : array_like of complex, shape (n,)
        FRF under test and reference FRF on the same lines.
    freq : array_like, shape (n,), optional
        Line frequencies [Hz]; needed with `band`.
    band : (float, float), optional
        Closed band [f_low, f_high] in Hz (default: all lines).
    """
    F, V = _pair(F, V)
    m = _band_mask(freq, band, F.size)
    return float(np.max(np.abs(F[m] - V[m])) / np.max(np.abs(V[m])))


def magnitude_error_db(F, V, freq=None, band=None):
    """Magnitude error ``d(f) = 20 log10|F| - 20 log10|V|`` [dB] over a band.

    Returns `BandError` with ``max = max |d|`` and ``rms = sqrt(mean d^2)``.
    """
    F, V = _pair(F, V)
    m = _band_mask(freq, band, F.size)
    d = 20.0 * np.log10(np.abs(F[m]) / np.abs(V[m]))
    return BandError(float(np.max(np.abs(d))), float(np.sqrt(np.mean(d * d))), int(m.sum()))


def phase_error_deg(F, V, freq=None, band=None):
    """Phase error ``p(f) = angle(F / V)`` in (-180, 180] [deg] over a band.

    Taking the angle of the ratio wraps the difference properly (170 deg against -170 deg is
    an error of -20 deg, not 340 deg). Returns `BandError` with ``max = max |p|``,
    ``rms = sqrt(mean p^2)``.
    """
    F, V = _pair(F, V)
    m = _band_mask(freq, band, F.size)
    p = np.degrees(np.angle(F[m] / V[m]))
    return BandError(float(np.max(np.abs(p))), float(np.sqrt(np.mean(p * p))), int(m.sum()))


def _peak(freq, mag, mask, interpolate):
    idx = np.flatnonzero(mask)
    i = idx[np.argmax(mag[idx])]
    f, a = float(freq[i]), float(mag[i])
    if interpolate and idx[0] < i < idx[-1]:
        # parabola through the three dB values around the maximum (uniform line spacing)
        ym, y0, yp = 20.0 * np.log10(mag[i - 1:i + 2])
        den = ym - 2.0 * y0 + yp
        if den < 0.0:
            delta = 0.5 * (ym - yp) / den
            f = float(freq[i] + delta * (freq[i + 1] - freq[i - 1]) / 2.0)
            a = float(10.0 ** ((y0 - 0.25 * (ym - yp) * delta) / 20.0))
    return f, a


def peak_errors(F, V, freq, f_near, half_width, interpolate=True):
    """Natural-frequency and peak-height errors of |F| against |V| near `f_near`.

    The peak of each of |F| and |V| is the largest line in ``[f_near - half_width,
    f_near + half_width]`` [Hz]; with `interpolate` (and the peak not on the band edge) it is
    refined by the parabola through the three values ``20 log10|.|`` around it (vertex offset
    ``delta = (y_- - y_+) / (2 (y_- - 2 y_0 + y_+))`` lines, peak
    ``y_0 - (y_- - y_+) delta / 4`` dB). Returns `PeakErrors`.
    """
    F, V = _pair(F, V)
    if freq is None:
        raise ParameterError('freq', None, 'the line frequencies [Hz]')
    for name, value in (('f_near', f_near), ('half_width', half_width)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                or not np.isfinite(value):
            raise ParameterError(name, value, 'a finite number')
    if half_width <= 0:
        raise ParameterError('half_width', half_width, '> 0 Hz')
    m = _band_mask(freq, (f_near - half_width, f_near + half_width), F.size)
    freq = np.asarray(freq, dtype=float)
    fF, aF = _peak(freq, np.abs(F), m, interpolate)
    fV, aV = _peak(freq, np.abs(V), m, interpolate)
    return PeakErrors(f_peak_F=fF, f_peak_V=fV, peak_F=aF, peak_V=aV, freq_error_hz=fF - fV,
                      freq_error_rel=(fF - fV) / fV, height_error_db=20.0 * np.log10(aF / aV),
                      height_error_rel=(aF - aV) / aV)


# --------------------------------------------------------------------------- time domain

def nrmse_j2(measured, target):
    """Normalised rms error, RTHS-benchmark J2 [%]:
    ``J2 = 100 * std(x_m - x_t) / std(x_t)`` (population std, ddof = 0, means removed).

    A constant offset does not count. `ds_testbed.report` reports it as a fraction (NRMSE).
    """
    m, t = _series(measured, target)
    s = float(np.std(t))
    if s == 0.0:
        raise ParameterError('target', 'a constant series', 'a target with std > 0')
    return 100.0 * float(np.std(m - t)) / s


def peak_error_j3(measured, target):
    """Normalised peak error, RTHS-benchmark J3 [%]:
    ``J3 = 100 * max|x_m - x_t| / max|x_t|``."""
    m, t = _series(measured, target)
    p = float(np.max(np.abs(t)))
    if p == 0.0:
        raise ParameterError('target', 'all zeros', 'a target with max|x_t| > 0')
    return 100.0 * float(np.max(np.abs(m - t))) / p


def estimate_delay(reference, delayed, fs=None, max_lag=None, max_lag_s=None,
                   remove_mean=True):
    """Delay of `delayed` behind `reference` by cross-correlation.

    ``r(k) = sum_n d(n) x(n - k)`` (linear, not circular; means removed unless
    `remove_mean` is False) is maximised over integer lags ``|k| <= max_lag``; the maximum is
    refined with the parabola through ``r(k-1), r(k), r(k+1)``:
    ``k* = k + (r(k-1) - r(k+1)) / (2 (r(k-1) - 2 r(k) + r(k+1)))``. Positive means `delayed`
    lags `reference`.

    Parameters
    ----------
    reference, delayed : array_like, shape (N,)
    fs : float, optional
        Sample rate [Hz]; needed for `max_lag_s` and for the result in seconds.
    max_lag : int, optional
        Largest lag searched [samples] (default N - 1).
    max_lag_s : float, optional
        Largest lag searched [s] (instead of `max_lag`), rounded down to whole samples.

    Returns
    -------
    float
        The delay in samples if `fs` is None, else in seconds.
    """
    x, d = _series(reference, delayed, ('reference', 'delayed'))
    n = x.size
    if fs is not None and (isinstance(fs, bool) or not isinstance(fs, numbers.Real)
                           or not np.isfinite(fs) or fs <= 0):
        raise ParameterError('fs', fs, 'a finite number > 0 Hz')
    if max_lag is not None and max_lag_s is not None:
        raise ParameterError('max_lag_s', max_lag_s, "absent when 'max_lag' is given")
    if max_lag_s is not None:
        if fs is None:
            raise ParameterError('fs', None, "given when 'max_lag_s' is given")
        if not isinstance(max_lag_s, numbers.Real) or not np.isfinite(max_lag_s) \
                or max_lag_s <= 0:
            raise ParameterError('max_lag_s', max_lag_s, '> 0 s')
        max_lag = int(np.floor(max_lag_s * fs + 1e-9))
        name, value = 'max_lag_s', max_lag_s
    else:
        name, value = 'max_lag', max_lag
    if max_lag is None:
        max_lag = n - 1
    if isinstance(max_lag, bool) or not isinstance(max_lag, numbers.Real) \
            or not float(max_lag).is_integer() or not 1 <= max_lag <= n - 2:
        raise ParameterError(name, value, f'a lag of 1 to {n - 2} samples')
    max_lag = int(max_lag)
    if remove_mean:
        x, d = x - x.mean(), d - d.mean()
    size = 1 << int(np.ceil(np.log2(2 * n)))
    r = np.fft.irfft(np.fft.rfft(d, size) * np.conj(np.fft.rfft(x, size)), size)
    lags = np.arange(-max_lag, max_lag + 1)
    rr = r[lags % size]
    i = int(np.argmax(rr))
    k = float(lags[i])
    if 0 < i < rr.size - 1:
        den = rr[i - 1] - 2.0 * rr[i] + rr[i + 1]
        if den < 0.0:
            k += 0.5 * (rr[i - 1] - rr[i + 1]) / den
    return k if fs is None else k / float(fs)


def frequency_evaluation_index(measured, target, fs, band):
    """Frequency evaluation index of a measured history against its target.

    With ``X_m = rfft(x_m)``, ``X_t = rfft(x_t)`` (whole records, no window) on the lines
    ``f_i = i fs / N`` inside the closed `band` [Hz], ``FI_i = X_m(f_i) / X_t(f_i)`` and
    weights ``w_i = |X_t(f_i)|^2`` (the target's power spectrum):

    - ``fei = sum w FI / sum w = sum X_m conj(X_t) / sum |X_t|^2`` (complex) [-]
    - ``amplitude = sum w |FI| / sum w`` [-] (1 = no amplitude error)
    - ``phase_deg = angle(fei)`` [deg] (negative = measured lags)
    - ``f_eq = sum w f / sum w`` [Hz], the equivalent frequency
    - ``delay_s = -phase / (2 pi f_eq)`` [s], the equivalent time delay

    Lines with ``X_t = 0`` carry zero weight and are left out. Returns `FEIResult`.
    """
    m, t = _series(measured, target)
    if isinstance(fs, bool) or not isinstance(fs, numbers.Real) or not np.isfinite(fs) \
            or fs <= 0:
        raise ParameterError('fs', fs, 'a finite number > 0 Hz')
    freq = np.fft.rfftfreq(m.size, 1.0 / fs)
    if band is None:
        raise ParameterError('band', None, '(f_low, f_high) in Hz')
    mask = _band_mask(freq, band, freq.size)
    xm, xt = np.fft.rfft(m)[mask], np.fft.rfft(t)[mask]
    f = freq[mask]
    w = np.abs(xt) ** 2
    keep = w > 0
    if not keep.any() or w.sum() <= 1e-300:
        raise ParameterError('band', band, 'a band in which the target has energy')
    xm, xt, w, f = xm[keep], xt[keep], w[keep], f[keep]
    fi = xm / xt
    fei = complex(np.sum(w * fi) / np.sum(w))
    phase = float(np.angle(fei))
    f_eq = float(np.sum(w * f) / np.sum(w))
    delay = -phase / (2.0 * np.pi * f_eq) if f_eq > 0 else float('nan')
    return FEIResult(fei=fei, amplitude=float(np.sum(w * np.abs(fi)) / np.sum(w)),
                     phase_deg=float(np.degrees(phase)), f_eq=f_eq, delay_s=delay,
                     n_lines=int(keep.sum()))
