"""Estimators of ds_testbed.frf against known discrete LTI systems (exact ZOH models)."""
import numpy as np
import pytest
from scipy import signal as sps

from ds_sim.params import ParameterError
from ds_testbed.frf import butter_filtfilt, periodic_frf, welch_frf
from ds_testbed.signals import multisine

FS = 1024.0
N = 4096


def _second_order(fn, zeta):
    w = 2 * np.pi * fn
    return np.array([w * w]), np.array([1.0, 2 * zeta * w, w * w])


def _system(kind):
    """ZOH-discretised model (b, a) at FS: 5 Hz 2nd order, or 5 Hz x 20 Hz 4th order."""
    b, a = _second_order(5.0, 0.05)
    if kind == '4th':
        b2, a2 = _second_order(20.0, 0.03)
        b, a = np.polymul(b, b2), np.polymul(a, a2)
    bd, ad, _ = sps.cont2discrete((b, a), 1 / FS, 'zoh')
    return bd.ravel(), ad


def _truth(sysd, freq):
    return sps.freqz(*sysd, worN=freq, fs=FS)[1]


def _errors(h, ht):
    ratio = h / ht
    return (np.max(np.abs(20 * np.log10(np.abs(ratio)))),
            np.max(np.abs(np.degrees(np.angle(ratio)))))


def _ms(periods):
    return multisine(1.0, period_samples=N, f_min=0.25, f_max=100.0, periods=periods,
                     pre_roll=0.5, fs=FS)


@pytest.mark.parametrize('kind', ['2nd', '4th'])
def test_periodic_noise_free(kind):
    sysd = _system(kind)
    sig = _ms(6)
    y = sps.lfilter(*sysd, sig.samples)
    # 2 skipped periods (8 s) >> the 0.64 s decay time of the 5 Hz mode
    est = periodic_frf(sig.samples, y, N, sig.metadata['excited_bins'], skip_periods=2, fs=FS,
                       start=sig.metadata['first_period_start'], units='m/m')
    assert est.n_periods == 4 and est.units == 'm/m'
    np.testing.assert_allclose(est.freq, sig.metadata['frequencies'])
    db, deg = _errors(est.H, _truth(sysd, est.freq))
    assert db < 0.05 and deg < 0.5
    assert np.min(est.coherence) > 0.9999
    # what is left of the decaying transient is the only non-periodic part: tiny
    assert np.all(est.std_error < 1e-3 * np.abs(est.H))


def test_periodic_several_outputs():
    s2, s4 = _system('2nd'), _system('4th')
    sig = _ms(5)
    y = np.column_stack([sps.lfilter(*s2, sig.samples), sps.lfilter(*s4, sig.samples)])
    est = periodic_frf(sig.samples, y, N, sig.metadata['excited_bins'], skip_periods=2, fs=FS,
                       start=sig.metadata['first_period_start'])
    assert est.H.shape == (sig.metadata['excited_bins'].size, 2)
    for j, sysd in enumerate((s2, s4)):
        db, deg = _errors(est.H[:, j], _truth(sysd, est.freq))
        assert db < 0.05 and deg < 0.5


@pytest.mark.parametrize('kind', ['2nd', '4th'])
def test_periodic_noisy_within_own_error(kind):
    sysd = _system(kind)
    sig = _ms(12)
    y = sps.lfilter(*sysd, sig.samples)
    rng = np.random.default_rng(7)
    y = y + 0.05 * np.std(y) * rng.standard_normal(y.size)
    est = periodic_frf(sig.samples, y, N, sig.metadata['excited_bins'], skip_periods=2, fs=FS,
                       start=sig.metadata['first_period_start'])
    err = np.abs(est.H - _truth(sysd, est.freq))
    assert np.mean(err <= 3 * est.std_error) >= 0.95
    # the error estimate is not inflated either: for complex Gaussian errors
    # |dH|/sigma is Rayleigh with median sqrt(ln 2) = 0.83
    assert 0.6 < np.median(err / est.std_error) < 1.1


def test_periodic_covariance_of_shared_noise():
    """Two outputs that share one noise (one of them also has its own): the covariance's
    diagonal is std_error^2, and its correlation is the shared share, 1/sqrt(1 + 1) = 0.71 for
    equal parts, within its scatter over 400 lines of 9 degrees of freedom."""
    sysd = _system('2nd')
    sig = _ms(12)
    y = sps.lfilter(*sysd, sig.samples)
    rng = np.random.default_rng(3)
    shared, own = (0.05 * np.std(y) * rng.standard_normal(y.size) for _ in range(2))
    est = periodic_frf(sig.samples, np.column_stack([y + shared, 2 * y + shared + own]), N,
                       sig.metadata['excited_bins'], skip_periods=2, fs=FS,
                       start=sig.metadata['first_period_start'])
    assert est.covariance.shape == (est.freq.size, 2, 2)
    np.testing.assert_allclose(np.einsum('ljj->lj', est.covariance).real, est.std_error ** 2)
    assert np.all(est.noise_dof == est.n_periods - 1)
    correlation = np.abs(np.mean(est.covariance[:, 0, 1] / np.prod(est.std_error, axis=1)))
    assert correlation == pytest.approx(1 / np.sqrt(2), abs=0.05)


def test_periodic_single_period_has_nan_error():
    sig = _ms(2)
    y = sps.lfilter(*_system('2nd'), sig.samples)
    est = periodic_frf(sig.samples, y, N, sig.metadata['excited_bins'], skip_periods=1,
                       start=sig.metadata['first_period_start'])
    assert est.n_periods == 1 and np.all(np.isnan(est.std_error))


@pytest.mark.parametrize('kind', ['2nd', '4th'])
@pytest.mark.parametrize('estimator', ['H1', 'H2'])
def test_welch_random_input(kind, estimator):
    """Noise-free random input, Hann segments of 16 s (0.0625 Hz lines).

    Away from the resonances (outside f_n +- 1.5 Hz) the only error is leakage/finite-record
    scatter, measured at < 0.05 dB / 0.2 deg; we allow 0.1 dB / 0.5 deg. At the 5 Hz peak the
    Hann resolution bias (~(df/B)^2 with B = 2 zeta f_n = 0.5 Hz) gives ~0.25 dB / 1.5 deg;
    we allow 0.5 dB / 3 deg over the whole 1-100 Hz band."""
    sysd = _system(kind)
    u = np.random.default_rng(1).standard_normal(2 ** 19)
    y = sps.lfilter(*sysd, u)
    est = welch_frf(u, y, FS, nperseg=16384, estimator=estimator)
    assert est.estimator == estimator and est.n_periods == 63
    band = (est.freq >= 1.0) & (est.freq <= 100.0)
    away = band & (np.abs(est.freq - 5.0) > 1.5) & (np.abs(est.freq - 20.0) > 1.5)
    ht = _truth(sysd, est.freq)
    db, deg = _errors(est.H[away], ht[away])
    assert db < 0.1 and deg < 0.5
    db, deg = _errors(est.H[band], ht[band])
    assert db < 0.5 and deg < 3.0
    assert np.min(est.coherence[away]) > 0.99


def test_welch_h1_h2_coherence_relation():
    u = np.random.default_rng(2).standard_normal(2 ** 16)
    y = sps.lfilter(*_system('2nd'), u) + 0.01 * np.random.default_rng(3).standard_normal(2 ** 16)
    h1 = welch_frf(u, y, FS, nperseg=2048, estimator='H1')
    h2 = welch_frf(u, y, FS, nperseg=2048, estimator='H2')
    k = slice(1, -1)
    np.testing.assert_allclose(h1.H[k], h1.coherence[k] * h2.H[k], rtol=1e-9)


def test_butter_filtfilt_zero_phase_and_cutoff():
    t = np.arange(16384) / FS
    mid = slice(4096, 12288)
    # a delayed 3 Hz sine stays where it is (zero phase), passband gain 1
    x = np.sin(2 * np.pi * 3.0 * (t - 0.0123))
    yf = butter_filtfilt(x, 25.0, FS)
    assert np.max(np.abs(yf[mid] - x[mid])) < 1e-6
    # at the cutoff: |H|^2 of the 6th-order Butterworth = 1/2 (-6.02 dB = -3 dB twice), no shift
    x = np.sin(2 * np.pi * 25.0 * t + 0.4)
    yf = butter_filtfilt(x, 25.0, FS)
    np.testing.assert_allclose(yf[mid], 0.5 * x[mid], atol=1e-6)
    # the paper's MATLAB call butter(6, 25/1024) at 1024 Hz is a 12.5 Hz cutoff
    b, a = sps.butter(6, 25 / 1024)   # Wn normalised to Nyquist, as in MATLAB
    sos = sps.butter(6, 12.5, fs=FS, output='sos')
    np.testing.assert_allclose(sps.freqz(b, a, worN=[5.0, 12.5, 30.0], fs=FS)[1],
                               sps.sosfreqz(sos, worN=[5.0, 12.5, 30.0], fs=FS)[1], atol=1e-9)
    # 2-D input filtered per column
    two = butter_filtfilt(np.column_stack([x, 2 * x]), 25.0, FS)
    np.testing.assert_allclose(two[:, 1], 2 * two[:, 0])


def test_butter_highpass_at_cutoff():
    t = np.arange(16384) / FS
    x = np.sin(2 * np.pi * 10.0 * t)
    yf = butter_filtfilt(x, 10.0, FS, order=4, btype='high')
    np.testing.assert_allclose(yf[4096:12288], 0.5 * x[4096:12288], atol=1e-6)


def _name(excinfo):
    return excinfo.value.name


@pytest.mark.parametrize('kwargs, name', [
    (dict(period=1), 'period'),
    (dict(skip_periods=3), 'skip_periods'),
    (dict(excited_bins=[0, 3]), 'excited_bins'),
    (dict(excited_bins=[3, 32]), 'excited_bins'),
    (dict(skip_periods=-1), 'skip_periods'),
    (dict(fs=0.0), 'fs'),
])
def test_periodic_refusals(kwargs, name):
    u = np.random.default_rng(0).standard_normal(192)
    args = dict(u=u, y=u, period=64, excited_bins=[1, 2, 3], skip_periods=1)
    args.update(kwargs)
    with pytest.raises(ParameterError) as exc:
        periodic_frf(**args)
    assert _name(exc) == name


def test_refusals_lengths_and_options():
    u = np.zeros(1000)
    with pytest.raises(ParameterError) as exc:
        periodic_frf(u, np.zeros(999), 100, [1, 2])
    assert _name(exc) == 'y'
    with pytest.raises(ParameterError) as exc:
        welch_frf(u, np.zeros((999, 2)), FS)
    assert _name(exc) == 'y'
    with pytest.raises(ParameterError) as exc:
        welch_frf(u, u, FS, nperseg=2000)
    assert _name(exc) == 'nperseg'
    with pytest.raises(ParameterError) as exc:
        welch_frf(u, u, FS, nperseg=100, estimator='H3')
    assert _name(exc) == 'estimator'
    with pytest.raises(ParameterError) as exc:
        butter_filtfilt(u, 600.0, FS)
    assert _name(exc) == 'cutoff_hz'
    with pytest.raises(ParameterError) as exc:
        butter_filtfilt(u, 25.0, FS, btype='notch')
    assert _name(exc) == 'btype'
    with pytest.raises(ParameterError) as exc:
        butter_filtfilt(np.zeros(20), 25.0, FS)
    assert _name(exc) == 'x'
