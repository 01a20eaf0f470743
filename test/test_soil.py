"""Laminar-box soil column (issue 6, part): small-strain frequencies against closed forms,
the nonlinear model at tiny input, softening and damping with amplitude, pore pressure with
cycles, the energy balance, and eq. 5.1."""
import math

import numpy as np
import pytest
import scipy.optimize
import scipy.signal
import scipy.special

from ds_sim.params import ParameterError
from ds_sim.soil import (G, MasingSprings, SoilColumn, SoilParams, cycles_to_liquefaction,
                         cyclic_stress_ratio, ru_alpha_for)

FS = 1024.0


def _run(column, a_g):
    frames = [column.step(a) for a in a_g]
    return {k: np.array([f[k] for f in frames]) for k in frames[0]}


def test_uniform_column_fundamental_frequency_is_vs_over_4h():
    p = SoilParams(uniform_vs=150.0)
    f1 = SoilColumn(p, nonlinear=False).natural_frequencies()[0]
    assert f1 == pytest.approx(150.0 / (4 * p.depth), rel=0.02)


def test_sqrt_sigma_profile_matches_the_bessel_solution():
    """G = G_H (z/H)^(1/2) (G_max ~ sqrt(sigma'_v), uniform density): the shear beam's first
    mode is f1 = (2 - m)/2 x1 V_H / (2 pi H), x1 the first zero of J_-1/3 (m = 1/2;
    Gazetas 1982). The 31-layer model within 0.5 %, 310 layers within 0.2 %."""
    p = SoilParams()
    sigma_m = (1 + 2 * p.k0) / 3 * (p.saturated_density - p.water_density) * G * p.depth
    v_h = math.sqrt(1000 * p.k2max * math.sqrt(47.880259 * sigma_m) / p.saturated_density)
    x1 = scipy.optimize.brentq(lambda x: scipy.special.jv(-1.0 / 3.0, x), 0.5, 4.0)
    exact = 0.75 * x1 * v_h / (2 * math.pi * p.depth)
    assert SoilColumn(p, nonlinear=False).natural_frequencies()[0] == \
        pytest.approx(exact, rel=0.005)
    fine = SoilParams(layer_thickness=p.layer_thickness / 10)
    assert SoilColumn(fine, nonlinear=False, substeps=100).natural_frequencies()[0] == \
        pytest.approx(exact, rel=0.002)


def test_tiny_input_nonlinear_equals_linear():
    t = np.arange(2048) / FS
    a_g = 1e-5 * G * np.sin(2 * math.pi * 3.0 * t)
    lin = _run(SoilColumn(SoilParams(), FS, nonlinear=False), a_g)['acceleration']
    non = _run(SoilColumn(SoilParams(), FS), a_g)['acceleration']
    assert np.max(np.abs(non - lin)) <= 1e-3 * np.max(np.abs(lin))


def _resonance(amplitude_g, seed=0):
    """Peak frequency [Hz] and height of |a_top / a_g| under band-limited white noise, with the
    pore pressure off (the backbone's softening alone)."""
    rng = np.random.default_rng(seed)
    b, a = scipy.signal.butter(4, [1.0, 30.0], btype='band', fs=FS)
    a_g = scipy.signal.lfilter(b, a, rng.standard_normal(int(24 * FS)))
    a_g *= amplitude_g * G / np.std(a_g)
    top = _run(SoilColumn(SoilParams(ru_alpha=0.0), FS), a_g)['acceleration'][:, 0]
    f, pxy = scipy.signal.csd(a_g, top, FS, nperseg=4096)
    _, pxx = scipy.signal.welch(a_g, FS, nperseg=4096)
    h = np.abs(pxy / pxx)
    band = (f > 2.0) & (f < 15.0)
    i = np.argmax(np.where(band, h, 0.0))
    return f[i], h[i]


def test_frequency_drops_and_damping_rises_with_shaking_amplitude():
    f_small, h_small = _resonance(0.002)
    f_large, h_large = _resonance(0.05)
    assert f_large < 0.9 * f_small           # softening of the hyperbolic backbone
    assert h_large < 0.7 * h_small           # more hysteretic damping, lower peak


def test_pore_pressure_rises_with_cycles():
    """0.1 g at 3 Hz: r_u at mid-depth after 1, 2, 4 and 8 cycles, strictly rising."""
    t = np.arange(int(12 * FS)) / FS
    a_g = 0.1 * G * np.sin(2 * math.pi * 3.0 * t)
    ru = _run(SoilColumn(SoilParams(), FS), a_g)['ru']
    mid = ru[:, ru.shape[1] // 2]
    after = [mid[int(k * FS / 3.0)] for k in (1, 2, 4, 8)]          # after n cycles
    assert all(a < b for a, b in zip(after, after[1:]))
    assert 0.0 < after[0] and after[-1] < SoilParams().ru_max


def test_element_test_liquefies_at_the_calibrated_stress_ratio():
    """Stress-controlled cyclic shear at mid-depth: the default alpha is the calibration to
    section 5.4's onset of liquefaction at CSR 0.2 in 15 cycles; a larger stress liquefies
    sooner, 0.15 not within 100 cycles."""
    p = SoilParams()
    assert cycles_to_liquefaction(p, 0.2) == pytest.approx(15.0, abs=1.0)
    assert cycles_to_liquefaction(p, 0.22) < cycles_to_liquefaction(p, 0.2)
    assert cycles_to_liquefaction(p, 0.15, max_cycles=100) == math.inf
    alpha = ru_alpha_for(p, 0.18, 10.0)
    assert cycles_to_liquefaction(p, 0.18, ru_alpha=alpha) == pytest.approx(10.0, abs=0.5)


def test_energy_balance():
    """Work of the inertial load = kinetic + spring work (stored + hysteretic) + viscous (with
    the laminates' friction: more of it)."""
    t = np.arange(int(3 * FS)) / FS
    dissipated = []
    for friction in (0.0, 200.0):
        column = SoilColumn(SoilParams(laminate_friction=friction), FS)
        _run(column, 0.15 * G * np.sin(2 * math.pi * 3.0 * t))
        e_in, kinetic, spring, viscous = column.energy()
        assert kinetic + spring + viscous == pytest.approx(e_in, rel=1e-3)
        assert spring > 0 and viscous > 0
        dissipated.append(viscous / e_in)
    assert dissipated[1] > dissipated[0]


def test_cyclic_stress_ratio_eq_5_1_by_hand():
    """Layer at 2 m, a_max = 0.2 g; rho_sat 1950, water 1000 kg/m^3; soil of one 6-in layer
    over 16.5 x 9 ft = 13.7961 m^2: W_S = g 1950 * 13.7961 * 0.1524 = g 4099.93 kg; laminate
    300 kg. sigma_vo / sigma'_vo = 1950 / 950 = 2.052632; (W_L + W_S) / W_S = 1.073172;
    CSR = 0.65 * 0.2 * 2.052632 * 1.073172 = 0.286367."""
    p = SoilParams(laminate_mass=300.0)
    assert cyclic_stress_ratio([0.2 * G], [2.0], p)[0] == pytest.approx(0.286367, rel=1e-5)


@pytest.mark.parametrize('changes,name', [({'layer_thickness': 0.2}, 'layer_thickness'),
                                          ({'saturated_density': 900.0}, 'saturated_density'),
                                          ({'ru_max': 1.0}, 'ru_max'), ({'k0': 0.0}, 'k0')])
def test_bad_soil_parameters_are_refused_by_name(changes, name):
    with pytest.raises(ParameterError, match=name):
        SoilParams(**changes)


def test_too_few_substeps_for_the_highest_mode_is_refused():
    with pytest.raises(ParameterError, match='substeps'):
        SoilColumn(SoilParams(), FS, substeps=1)


def test_testbed_file_carries_the_soil_defaults():
    assert SoilParams.from_yaml() == SoilParams.paper()


@pytest.mark.parametrize('backbone', ['hyperbolic', 'tanh'])
def test_masing_springs_never_jump(backbone):
    """On random deformation paths, with the memory of reversals nearly full or not, the force
    is continuous: no step changes it by more than the initial stiffness times the step."""
    rng = np.random.default_rng(3)
    for memory in (2, MasingSprings.MEMORY):
        springs = MasingSprings(40, backbone)
        springs.MEMORY = memory
        for x in np.cumsum(0.05 * rng.standard_normal((5000, 40)), axis=0):
            f_before, x_before = springs.f, springs.x
            f = springs.advance(x, 1.0, 1.0)
            assert np.all(np.abs(f - f_before) <= np.abs(x - x_before) * (1 + 1e-9))


def test_masing_inner_loop_rejoins_the_outer_curve():
    """0 -> 2 -> -1 -> 0.5 -> -2: past -1 the curve is again the unloading branch from 2
    (Pyke's rule), and at -2 it is on the backbone."""
    springs = MasingSprings(1)
    branch = lambda x: springs.backbone(2.0, 1.0, 1.0) + 2 * springs.backbone((x - 2) / 2,
                                                                              1.0, 1.0)
    for x in np.concatenate([np.linspace(0, 2, 201), np.linspace(2, -1, 301)[1:],
                             np.linspace(-1, 0.5, 151)[1:], np.linspace(0.5, -2, 251)[1:]]):
        f = springs.advance(np.array([x]), 1.0, 1.0)[0]
        if x < -1.01 and springs.direction[0] < 0:
            assert f == pytest.approx(branch(x), rel=1e-9)
    assert f == pytest.approx(springs.backbone(-2.0, 1.0, 1.0), rel=1e-9)


@pytest.mark.parametrize('amplitude', [0.1, 1.0, 10.0])
def test_masing_loop_damping_matches_the_hyperbolic_closed_form(amplitude):
    """Steady cycles of amplitude s x_r: D = (4/pi)(1 + 1/s)(1 - ln(1 + s)/s) - 2/pi
    (Hardin and Drnevich 1972), D = dissipated / (4 pi W), W = f_a x_a / 2."""
    springs, s = MasingSprings(1), amplitude
    path = s * np.sin(np.linspace(0.0, 6 * math.pi, 30001))
    for x in path[:10001]:                      # the first cycle, from the backbone
        springs.advance(np.array([x]), 1.0, 1.0)
    before = springs.dissipated[0]
    for x in path[10001:20001]:
        springs.advance(np.array([x]), 1.0, 1.0)
    f_a = springs.backbone(s, 1.0, 1.0)
    damping = (springs.dissipated[0] - before) / (4 * math.pi * 0.5 * f_a * s)
    closed = 4 / math.pi * (1 + 1 / s) * (1 - math.log(1 + s) / s) - 2 / math.pi
    assert damping == pytest.approx(closed, rel=0.01)
