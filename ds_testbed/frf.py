"""Frequency-response estimation and zero-phase filtering, free of ROS.

The dissertation judges the AMD, the PS and the DS loop by measured frequency responses
(sections 3.5.2, 3.5.4, 4.4, 4.5.2) from periodic multisine tests, and filters acceleration
records without phase distortion (section 3.5.3). This module provides:

- `periodic_frf`  period-synchronous H1 estimate for a periodic (multisine) excitation, with
  coherence and a noise-based standard error per excited line;
- `welch_frf`     H1 / H2 estimate from Welch-averaged spectra (`scipy.signal.csd`/`welch`)
  for non-periodic inputs (chirp, random, earthquake records);
- `butter_filtfilt`  zero-phase Butterworth filter (``sosfiltfilt``).

Conventions: samples along axis 0 (``y`` may be ``(N,)`` or ``(N, n_outputs)``), frequencies
in Hz, ``H = Y/U`` in output units per input unit. Every refusal raises
`ds_sim.params.ParameterError` naming the parameter. See ``docs/analysis.md``.
"""
import dataclasses
import numbers

import numpy as np
from scipy import signal as sps

from ds_sim.params import ParameterError

__all__ = ['FRFEstimate', 'periodic_frf', 'welch_frf', 'butter_filtfilt']


@dataclasses.dataclass(frozen=True, eq=False)
class FRFEstimate:
    """An estimated frequency response.

    Attributes
    ----------
    freq : numpy.ndarray
        Line frequencies [Hz], shape ``(n_lines,)``.
    H : numpy.ndarray
        Complex FRF, ``(n_lines,)`` for one output or ``(n_lines, n_outputs)``.
    coherence : numpy.ndarray
        Ordinary coherence in [0, 1], same shape as `H`.
    std_error : numpy.ndarray or None
        Standard error of `H` (absolute, of the complex value: ``sqrt(E|H_est - H|^2)``),
        same shape as `H`; NaN with a single period; None for `welch_frf`.
    n_periods : int
        Periods (`periodic_frf`) or Welch segments (`welch_frf`) averaged.
    units : str or None
        Units of `H`, e.g. ``'(m/s^2)/(m/s^2)'``, if given.
    estimator : str
        ``'periodic-H1'``, ``'H1'`` or ``'H2'``.
    covariance : numpy.ndarray or None
        ``(n_lines, n_outputs, n_outputs)`` complex covariance of the outputs' `H` at each
        line, ``E[(H_j - H_j,true) conj(H_k - H_k,true)]``: its diagonal is ``std_error^2``;
        off the diagonal, noise the outputs share (`periodic_frf` with more than one period;
        None otherwise).
    noise_dof : numpy.ndarray or None
        ``(n_lines,)`` complex degrees of freedom of `std_error` and `covariance` at each line
        (P - 1 from `periodic_frf`; more after averaging over neighbouring lines).
    """

    freq: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    std_error: np.ndarray
    n_periods: int
    units: str = None
    estimator: str = 'periodic-H1'
    covariance: np.ndarray = None
    noise_dof: np.ndarray = None

    @property
    def magnitude_db(self):
        """``20 log10 |H|`` [dB]."""
        return 20.0 * np.log10(np.abs(self.H))

    @property
    def phase_deg(self):
        """Wrapped phase of `H` in (-180, 180] [deg]."""
        return np.degrees(np.angle(self.H))


# --------------------------------------------------------------------------- checks

def _int(name, value, low):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, f'an integer >= {low}')
    if not float(value).is_integer() or value < low:
        raise ParameterError(name, value, f'an integer >= {low}')
    return int(value)


def _positive(name, value):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
            or not np.isfinite(value) or value <= 0:
        raise ParameterError(name, value, 'a finite number > 0')
    return float(value)


def _signals(u, y):
    """u as (N,), y as (N, n_out) plus a flag whether y was 1-D."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 1:
        raise ParameterError('u', f'array of shape {u.shape}', '1-D samples')
    if y.ndim not in (1, 2):
        raise ParameterError('y', f'array of shape {y.shape}', '(N,) or (N, n_outputs) samples')
    if y.shape[0] != u.shape[0]:
        raise ParameterError('y', f'{y.shape[0]} samples',
                             f'as many samples (axis 0) as u ({u.shape[0]})')
    for name, x in (('u', u), ('y', y)):
        if not np.all(np.isfinite(x)):
            raise ParameterError(name, 'non-finite samples', 'finite samples')
    one = y.ndim == 1
    return u, (y[:, None] if one else y), one


# --------------------------------------------------------------------------- periodic

def periodic_frf(u, y, period, excited_bins, skip_periods=1, fs=1024.0, start=0,
                 units=None):
    """Period-synchronous H1 estimate for a periodic (multisine) excitation.

    The record from sample `start` is cut into whole periods of `period` samples; the first
    `skip_periods` (transient) are discarded and the ``P`` remaining whole periods kept (a
    trailing partial period is ignored). Per period p the DFT at the excited bins k gives
    ``U_p(k)``, ``Y_p(k)``. With averages over p,

    - ``S_uu = mean |U_p|^2``, ``S_yu = mean Y_p conj(U_p)``, ``S_yy = mean |Y_p|^2``
    - ``H = S_yu / S_uu``                       (H1; the least-squares fit of Y_p = H U_p)
    - ``coherence = |S_yu|^2 / (S_uu S_yy)``
    - residuals ``E_p = Y_p - H U_p``; noise variance per period
      ``s_E^2 = sum_p |E_p|^2 / (P - 1)`` (one complex parameter fitted);
      ``std_error = sqrt(s_E^2 / (P S_uu))`` = ``sqrt(s_E^2 / sum_p |U_p|^2)``, the standard
      error of the least-squares H, i.e. an estimate of ``sqrt(E|H_est - H_true|^2)``.
      It is NaN when P = 1.
    - ``covariance = sum_p E_p E_p^H / ((P - 1) P S_uu)`` per line, over the outputs: the
      same for all outputs jointly (noise they share, e.g. a sensor's noise fed back through
      a loop, correlates their errors). None when P = 1 or for a single output.

    The standard error covers noise that is not periodic with the excitation (measurement
    noise, random disturbances); it does not cover transient leakage (skip enough periods) or
    nonlinear distortion (which is periodic).

    Parameters
    ----------
    u : array_like, shape (N,)
        Input samples (e.g. the measured table acceleration, or the multisine itself).
    y : array_like, shape (N,) or (N, n_outputs)
        Output samples, same N.
    period : int
        Samples per period (>= 2), ``metadata['period_samples']`` of a `multisine`.
    excited_bins : array_like of int
        Excited DFT bins of one period, in [1, period/2) (``metadata['excited_bins']``).
    skip_periods : int
        Whole periods discarded after `start` as transient (>= 0).
    fs : float
        Sample rate [Hz]; the line frequencies are ``bins * fs / period``.
    start : int
        Index of the first sample of the first period (``metadata['first_period_start']``).
    units : str, optional
        Units of H, stored in the result.

    Returns
    -------
    FRFEstimate
    """
    u, y2, one = _signals(u, y)
    period = _int('period', period, 2)
    skip_periods = _int('skip_periods', skip_periods, 0)
    start = _int('start', start, 0)
    fs = _positive('fs', fs)
    bins = np.asarray(excited_bins)
    if bins.ndim != 1 or bins.size == 0 or not np.issubdtype(bins.dtype, np.number) \
            or not np.all(np.mod(bins, 1) == 0):
        raise ParameterError('excited_bins', excited_bins, 'a non-empty 1-D array of integers')
    bins = bins.astype(int)
    if bins.min() < 1 or 2 * bins.max() >= period:
        raise ParameterError('excited_bins', f'range [{bins.min()}, {bins.max()}]',
                             f'bins in [1, {period}/2) (no DC, below Nyquist)')
    if len(np.unique(bins)) != bins.size:
        raise ParameterError('excited_bins', excited_bins, 'distinct bins')
    n_whole = (u.size - start) // period if u.size > start else 0
    n_periods = n_whole - skip_periods
    if n_periods < 1:
        raise ParameterError('skip_periods', skip_periods,
                             f'fewer than the {n_whole} whole period(s) of {period} samples '
                             f'after start = {start} in the {u.size} samples, so that at least '
                             'one whole period is left')
    first = start + skip_periods * period
    stop = first + n_periods * period
    ub = np.fft.rfft(u[first:stop].reshape(n_periods, period), axis=1)[:, bins]   # (P, L)
    yb = np.fft.rfft(y2[first:stop].T.reshape(y2.shape[1], n_periods, period),
                     axis=2)[:, :, bins]                                            # (O, P, L)
    suu = np.mean(np.abs(ub) ** 2, axis=0)
    if np.any(suu == 0.0):
        raise ParameterError('excited_bins', 'bins with zero input',
                             'bins at which u has energy')
    syu = np.mean(yb * np.conj(ub)[None], axis=1)
    syy = np.mean(np.abs(yb) ** 2, axis=1)
    h = syu / suu
    with np.errstate(invalid='ignore', divide='ignore'):
        coherence = np.where(syy > 0, np.abs(syu) ** 2 / (suu * syy), 1.0)
    covariance = None
    if n_periods > 1:
        resid = yb - h[:, None, :] * ub[None]
        covariance = np.einsum('jpl,kpl->ljk', resid, np.conj(resid)) / (
            (n_periods - 1) * n_periods * suu[:, None, None])
        std = np.sqrt(np.einsum('ljj->jl', covariance).real)
    else:
        std = np.full(h.shape, np.nan)
    coherence = np.clip(coherence, 0.0, 1.0)
    h, coherence, std = h.T, coherence.T, std.T
    if one:
        h, coherence, std, covariance = h[:, 0], coherence[:, 0], std[:, 0], None
    return FRFEstimate(freq=bins * fs / period, H=h, coherence=coherence, std_error=std,
                       n_periods=n_periods, units=units, estimator='periodic-H1',
                       covariance=covariance, noise_dof=np.full(bins.size, n_periods - 1))


# --------------------------------------------------------------------------- Welch

def welch_frf(u, y, fs, nperseg=4096, estimator='H1', noverlap=None, window='hann',
              units=None):
    """H1 or H2 estimate from Welch-averaged auto and cross spectra.

    With ``G_uu = welch(u)``, ``G_yy = welch(y)`` and ``G_uy = csd(u, y)`` (scipy's csd is
    ``E[conj(U) Y]``), all with the same window, segment length and overlap:

    - ``H1 = G_uy / G_uu``         (unbiased for output noise)
    - ``H2 = G_yy / conj(G_uy)``   (unbiased for input noise)
    - ``coherence = |G_uy|^2 / (G_uu G_yy)``, and ``H1 = coherence * H2``.

    Lines from DC to fs/2 with spacing ``fs / nperseg``; lines where ``G_uu`` is zero are NaN.

    Parameters
    ----------
    u : array_like, shape (N,)
    y : array_like, shape (N,) or (N, n_outputs)
    fs : float
        Sample rate [Hz].
    nperseg : int
        Segment length (2 <= nperseg <= N).
    estimator : {'H1', 'H2'}
    noverlap : int, optional
        Overlap in samples (default nperseg // 2).
    window : str or tuple
        Window for `scipy.signal.get_window` (default Hann).
    units : str, optional

    Returns
    -------
    FRFEstimate
        ``std_error`` is None; ``n_periods`` is the number of segments averaged.
    """
    u, y2, one = _signals(u, y)
    fs = _positive('fs', fs)
    nperseg = _int('nperseg', nperseg, 2)
    if nperseg > u.size:
        raise ParameterError('nperseg', nperseg, f'<= the {u.size} samples of u')
    if estimator not in ('H1', 'H2'):
        raise ParameterError('estimator', estimator, "one of ['H1', 'H2']")
    noverlap = nperseg // 2 if noverlap is None else _int('noverlap', noverlap, 0)
    if noverlap >= nperseg:
        raise ParameterError('noverlap', noverlap, f'< nperseg = {nperseg}')
    kw = dict(fs=fs, window=window, nperseg=nperseg, noverlap=noverlap, detrend=False,
              axis=0)
    freq, guu = sps.welch(u, **kw)
    _, gyy = sps.welch(y2, **kw)
    _, guy = sps.csd(u[:, None], y2, **kw)
    guu = guu[:, None]
    with np.errstate(invalid='ignore', divide='ignore'):
        h = guy / guu if estimator == 'H1' else gyy / np.conj(guy)
        coherence = np.clip(np.abs(guy) ** 2 / (guu * gyy), 0.0, 1.0)
    h = np.where(guu > 0, h, np.nan)
    n_seg = 1 + (u.size - nperseg) // (nperseg - noverlap)
    if one:
        h, coherence = h[:, 0], coherence[:, 0]
    return FRFEstimate(freq=freq, H=h, coherence=coherence, std_error=None, n_periods=n_seg,
                       units=units, estimator=estimator)


# --------------------------------------------------------------------------- filtering

def butter_filtfilt(x, cutoff_hz, fs, order=6, btype='low'):
    """Zero-phase Butterworth filter: forward-backward second-order sections.

    Designed with ``scipy.signal.butter(order, cutoff_hz, btype, fs=fs, output='sos')`` and
    applied with ``sosfiltfilt`` along axis 0 (odd padding). The result has zero phase and
    magnitude ``|H_butter(f)|^2``: -6.02 dB (amplitude 1/2) at the cutoff, and twice the
    roll-off (12 dB/octave per order).

    Section 3.5.3 of the dissertation writes ``[b,a] = butter(6,25/1024)`` then
    ``filtfilt(b,a,signal)`` "25 Hz low pass at 1024 Hz sampling frequency". MATLAB
    normalises Wn to the Nyquist frequency fs/2, so at fs = 1024 Hz that code gives a
    cutoff of 25/1024 * 512 = 12.5 Hz, not 25 Hz (25 Hz would be ``butter(6, 25/512)``).
    Here the cutoff is given in Hz with `fs`, so ``butter_filtfilt(x, 25.0, 1024.0)`` is the
    stated 25 Hz filter and ``butter_filtfilt(x, 12.5, 1024.0)`` reproduces the code.

    Parameters
    ----------
    x : array_like
        Samples along axis 0 (1-D or 2-D); longer than the filter's padding
        (3 * (2 * n_sections + 1) samples).
    cutoff_hz : float or pair of float
        Cutoff [Hz] in (0, fs/2); a pair (low, high) for 'bandpass' / 'bandstop'.
    fs : float
        Sample rate [Hz].
    order : int
        Butterworth order (>= 1) of the single pass.
    btype : {'low', 'high', 'bandpass', 'bandstop'}

    Returns
    -------
    numpy.ndarray
        The filtered samples, same shape as `x`.
    """
    fs = _positive('fs', fs)
    order = _int('order', order, 1)
    if btype not in ('low', 'high', 'bandpass', 'bandstop'):
        raise ParameterError('btype', btype, "one of ['low', 'high', 'bandpass', 'bandstop']")
    pair = btype in ('bandpass', 'bandstop')
    wn = np.atleast_1d(np.asarray(cutoff_hz, dtype=float))
    if wn.size != (2 if pair else 1) or not np.all(np.isfinite(wn)) \
            or np.any(wn <= 0) or np.any(wn >= fs / 2) or (pair and wn[0] >= wn[1]):
        what = 'a pair low < high' if pair else 'one frequency'
        raise ParameterError('cutoff_hz', cutoff_hz, f'{what} in (0, {fs / 2}) Hz (below fs/2)')
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2):
        raise ParameterError('x', f'array of shape {x.shape}', '1-D or 2-D samples')
    sos = sps.butter(order, wn if pair else wn[0], btype=btype, fs=fs, output='sos')
    padlen = 3 * (2 * sos.shape[0] + 1)
    if x.shape[0] <= padlen:
        raise ParameterError('x', f'{x.shape[0]} samples', f'more than {padlen} samples')
    return sps.sosfiltfilt(sos, x, axis=0)
