"""Metrics of ds_testbed.metrics on cases whose values are worked out by hand here."""
import cmath
import math

import numpy as np
import pytest

from ds_sim.params import ParameterError
from ds_testbed.metrics import (complex_error, estimate_delay, frequency_evaluation_index,
                                magnitude_error_db, nrmse_j2, peak_error_j3, peak_errors,
                                phase_error_deg)

FS = 1024.0


def test_complex_error_by_hand():
    F = np.array([1.0, 2.0j, 3.0])
    V = np.array([1.0, 2.0, 4.0])
    # |F - V| = [0, |2j - 2| = 2 sqrt 2, 1]; max |V| = 4
    assert complex_error(F, V) == pytest.approx(2 * math.sqrt(2) / 4)
    # band [1, 2] Hz keeps the first two lines: 2 sqrt 2 / 2
    assert complex_error(F, V, freq=[1.0, 2.0, 3.0], band=(1.0, 2.0)) == \
        pytest.approx(math.sqrt(2))


def test_magnitude_error_by_hand():
    F = np.array([2.0, 1.0j, -10.0])
    V = np.array([1.0, 1.0, 1.0])
    d = [20 * math.log10(2), 0.0, 20.0]
    e = magnitude_error_db(F, V)
    assert e.max == pytest.approx(20.0)
    assert e.rms == pytest.approx(math.sqrt(sum(x * x for x in d) / 3))
    assert e.n_lines == 3


def test_phase_error_wraps():
    deg = math.pi / 180
    F = np.array([cmath.exp(1j * 170 * deg), cmath.exp(1j * 10 * deg)])
    V = np.array([cmath.exp(-1j * 170 * deg), 2.0])
    e = phase_error_deg(F, V)
    # 170 - (-170) = 340 deg wraps to -20 deg; the second line is 10 deg
    assert e.max == pytest.approx(20.0)
    assert e.rms == pytest.approx(math.sqrt((20 ** 2 + 10 ** 2) / 2))
    e1 = phase_error_deg(F, V, freq=[1.0, 2.0], band=(0.5, 1.5))
    assert e1.max == pytest.approx(20.0) and e1.n_lines == 1


def test_peak_errors_by_hand():
    freq = np.array([4.0, 4.5, 5.0, 5.5, 6.0, 8.0])
    V = np.array([1.0, 2.0, 4.0, 2.0, 1.0, 9.0])     # symmetric peak at 5 Hz, height 4
    F = np.array([1.0, 2.0, 5.0, 4.0, 1.0, 9.0])     # the 8 Hz line is outside the window
    p = peak_errors(F, V, freq, f_near=5.0, half_width=1.0, interpolate=False)
    assert (p.f_peak_F, p.f_peak_V, p.peak_F, p.peak_V) == (5.0, 5.0, 5.0, 4.0)
    assert p.freq_error_hz == 0.0
    assert p.height_error_db == pytest.approx(20 * math.log10(5 / 4))
    assert p.height_error_rel == pytest.approx(0.25)
    # parabola through the dB values 20log10(2), 20log10(5), 20log10(4)
    ym, y0, yp = (20 * math.log10(v) for v in (2.0, 5.0, 4.0))
    delta = (ym - yp) / (2 * (ym - 2 * y0 + yp))
    peak_db = y0 - (ym - yp) * delta / 4
    p = peak_errors(F, V, freq, f_near=5.0, half_width=1.0)
    assert p.f_peak_V == pytest.approx(5.0) and p.peak_V == pytest.approx(4.0)
    assert p.f_peak_F == pytest.approx(5.0 + 0.5 * delta)
    assert p.freq_error_hz == pytest.approx(0.5 * delta)
    assert p.freq_error_rel == pytest.approx(0.5 * delta / 5.0)
    assert p.height_error_db == pytest.approx(peak_db - 20 * math.log10(4))


def test_j2_j3_by_hand():
    t = np.array([0.0, 1.0, 0.0, -1.0])
    m = np.array([0.0, 1.0, 0.0, 0.0])
    # diff = [0, 0, 0, 1]: mean 1/4, var = (3/16 + 9/16)/4 = 3/16; var(t) = 1/2
    assert nrmse_j2(m, t) == pytest.approx(100 * math.sqrt((3 / 16) / (1 / 2)))
    assert peak_error_j3(m, t) == pytest.approx(100.0)
    # a constant offset is no J2 error but is a J3 error
    t = np.array([1.0, -1.0, 1.0, -1.0])
    assert nrmse_j2(t + 0.5, t) == pytest.approx(0.0, abs=1e-12)
    assert peak_error_j3(t + 0.5, t) == pytest.approx(50.0)
    assert nrmse_j2(2 * t, t) == pytest.approx(100.0)


def _band_limited(delay_samples, n=8192, seed=3):
    """Sum of 40 sines, 0.5-60 Hz, random phases, evaluated exactly at t - delay."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.5, 60.0, 40)
    ph = rng.uniform(0, 2 * np.pi, 40)
    t = (np.arange(n) - delay_samples)[:, None] / FS
    return np.sum(np.sin(2 * np.pi * f * t + ph), axis=1)


def test_delay_fractional():
    x, d = _band_limited(0.0), _band_limited(7.3)
    assert estimate_delay(x, d, max_lag=50) == pytest.approx(7.3, abs=0.1)
    assert estimate_delay(d, x, max_lag=50) == pytest.approx(-7.3, abs=0.1)
    assert estimate_delay(x, d, fs=FS, max_lag_s=0.05) == pytest.approx(7.3 / FS,
                                                                        abs=0.1 / FS)


def test_delay_window_limits_search():
    x, d = _band_limited(0.0), _band_limited(40.0)
    assert estimate_delay(x, d, max_lag=60) == pytest.approx(40.0, abs=0.1)
    assert abs(estimate_delay(x, d, max_lag=20)) <= 20.0


def test_fei_by_hand():
    n = 1024                                  # 1 s at 1024 Hz: 1 Hz lines, 4 and 8 Hz on bins
    t = np.arange(n) / FS
    tau = 3.0 / FS
    target = np.sin(2 * np.pi * 4 * t) + 2 * np.sin(2 * np.pi * 8 * t)
    measured = 0.9 * np.sin(2 * np.pi * 4 * (t - tau)) + 2.2 * np.sin(2 * np.pi * 8 * (t - tau))
    r = frequency_evaluation_index(measured, target, FS, band=(1.0, 20.0))
    # FI(4) = 0.9 e^{-j 2pi 4 tau}, FI(8) = 1.1 e^{-j 2pi 8 tau}; weights |X_t|^2 = 1 : 4
    fi4 = 0.9 * cmath.exp(-2j * math.pi * 4 * tau)
    fi8 = 1.1 * cmath.exp(-2j * math.pi * 8 * tau)
    fei = (1 * fi4 + 4 * fi8) / 5
    assert r.amplitude == pytest.approx((0.9 + 4 * 1.1) / 5, rel=1e-9)
    assert r.f_eq == pytest.approx((4 + 4 * 8) / 5, rel=1e-9)
    assert abs(r.fei - fei) < 1e-9
    assert r.phase_deg == pytest.approx(math.degrees(cmath.phase(fei)), abs=1e-7)
    assert r.delay_s == pytest.approx(-cmath.phase(fei) / (2 * math.pi * 7.2), rel=1e-7)
    # a pure delay on one line gives back that delay
    r = frequency_evaluation_index(measured, target, FS, band=(7.5, 8.5))
    assert r.delay_s == pytest.approx(tau, rel=1e-9) and r.amplitude == pytest.approx(1.1)


def _refused(name, function, *args, **kwargs):
    with pytest.raises(ParameterError) as exc:
        function(*args, **kwargs)
    assert exc.value.name == name


def test_refusals():
    F = np.ones(3, dtype=complex)
    freq = [1.0, 2.0, 3.0]
    _refused('V', complex_error, F, np.ones(4))
    _refused('band', complex_error, F, F, freq=freq, band=(10.0, 20.0))
    _refused('band', magnitude_error_db, F, F, freq=freq, band=(0.0, 30.0))
    _refused('band', phase_error_deg, F, F, freq=freq, band=(3.0, 1.0))
    _refused('freq', phase_error_deg, F, F, band=(1.0, 2.0))
    _refused('band', peak_errors, F, F, freq, f_near=50.0, half_width=1.0)
    _refused('half_width', peak_errors, F, F, freq, f_near=2.0, half_width=0.0)
    _refused('target', nrmse_j2, np.ones(5), np.ones(4))
    _refused('target', peak_error_j3, np.ones(5), np.ones(4))
    _refused('target', nrmse_j2, np.ones(4), np.ones(4))
    _refused('delayed', estimate_delay, np.ones(5), np.ones(4))
    _refused('fs', estimate_delay, np.arange(10.0), np.arange(10.0), max_lag_s=0.1)
    _refused('max_lag', estimate_delay, np.arange(10.0), np.arange(10.0), max_lag=20)
    _refused('band', frequency_evaluation_index, np.ones(64), np.ones(64), FS,
             band=(600.0, 700.0))
    _refused('target', frequency_evaluation_index, np.ones(64), np.ones(63), FS,
             band=(1.0, 10.0))
