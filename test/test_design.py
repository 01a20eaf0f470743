"""DS controller design against the paper (section 4.2) and the matching criterion."""
import math

import control
import numpy as np
import pytest

from conftest import LB_PER_IN, LBS_PER_IN, assert_sig
from ds_controller.design import design_controller, matching_error, state_space_controller
from ds_controller.hydraulic import PAPER_SECTION_423_GAINS, HydraulicGains
from ds_controller.vs import VirtualSubsystem
from ds_sim.amd import amd_linear
from ds_sim.params import ParameterError


@pytest.fixture
def vs_423(amd):
    """The 5 Hz / 5 % VS of section 4.2.3: m = M_t, k = 3879 lb/in, c = 12.35 lb s/in."""
    return VirtualSubsystem.from_mck(amd.proof_mass, 12.35 * LBS_PER_IN, 3879 * LB_PER_IN)


def _normalised(tf):
    num, den = np.trim_zeros(tf.num[0][0], 'f'), np.trim_zeros(tf.den[0][0], 'f')
    return num / den[0], den / den[0]


def test_vs_transfer_function_section_423(vs_423):
    num, den = _normalised(vs_423.H_Fw())
    assert_sig(num / LB_PER_IN, [-12.35, -3879])
    assert_sig(den, [1, 3.142, 987])


def test_eq_4_11_no_servovalve(amd, vs_423):
    d = design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS, servovalve=False), vs_423)
    num, den = _normalised(d.continuous)
    assert_sig(num, [3.202e-6, -0.02794, -0.8783])
    assert_sig(den, [1, 3.142, 987])                 # same denominator as H_Fw^VS
    assert not any('fast pole' in f for f in d.fixes)  # proper: no fast pole needed


def test_eq_4_12_and_4_13_with_servovalve(amd, vs_423):
    d = design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS, servovalve=True), vs_423)
    num, den = _normalised(d.raw)
    k = len(num) - len(np.trim_zeros(num, 'b'))   # common s^2 factor of H_uw before cancelling
    assert k == 2 and len(den) - len(np.trim_zeros(den, 'b')) == 2
    assert_sig(np.trim_zeros(num, 'b'), [1.699e-8, -1.463e-4, -0.02769, -0.8783])   # eq. 4.12
    assert_sig(np.trim_zeros(den, 'b'), [1, 3.142, 987])
    num, den = _normalised(d.continuous)                                           # eq. 4.13
    assert_sig(num, [1.067e-4, -0.9191, -174, -5518])
    assert_sig(den, np.polymul([1, 3.142, 987], [1, 6283]))
    z, p, k = d.zpk
    assert_sig(np.sort(z.real), [-145.6, -40.37, 8797])
    assert_sig(k, 1.067e-4)
    assert any('fast pole' in f and '1000 Hz' in f for f in d.fixes)


def test_eq_4_20_4_21_state_space_approach(amd, vs_423):
    amd_sys = amd_linear(amd, PAPER_SECTION_423_GAINS, servovalve=True)
    d = design_controller(amd_sys, vs_423, method='ss')
    assert '4.19' in d.case
    z, p, k = d.raw_zpk
    assert np.sum(np.abs(p) < 1e-9) == 2                       # the double integrator of 4.20
    assert_sig(k, -4.3603e-5)
    real_zeros = np.sort(z[np.abs(z.imag) < 1e-9].real)
    assert_sig(real_zeros, [-2.155e4, -145.5, -40.38])
    low = z[np.abs(z.imag) > 1e-9]
    assert_sig(abs(low[0]) ** 2, 0.5615)                       # s^2 + ... + 0.5615
    z, p, k = d.zpk                                             # eq. 4.21
    hp = np.real(np.poly([x for x in p if abs(x) < 1.0]))
    assert_sig(hp, [1, 0.8796, 0.3948])
    # the literal realisation of eq. 4.19 has the same frequency response as the design
    ctrl, _ = state_space_controller(amd_sys[3, 0], amd_sys[3, 1], vs_423.ss())
    s = 2j * np.pi * np.geomspace(0.5, 200, 40)
    np.testing.assert_allclose(np.squeeze(ctrl(s)), np.squeeze(d.raw(s)), rtol=1e-8)


def assert_printed(actual, printed):
    """Equal to the digits the paper prints: within one unit of each printed last digit (the
    paper rounds, and at times truncates)."""
    printed = printed.split()
    actual = np.atleast_1d(actual).astype(float)
    assert len(actual) == len(printed), (actual, printed)
    for a, text in zip(actual, printed):
        mantissa, _, exponent = text.lower().partition('e')
        decimals = len(mantissa.partition('.')[2])
        unit = 10.0 ** (int(exponent or 0) - decimals)
        assert abs(a - float(text)) <= unit * (1 + 1e-9), f'{a:.6g} is not {text} as printed'


def test_paper_vs_of_section_423_in_paper_units_gives_eq_4_11_and_4_13(amd):
    """m = 3.93 lb s^2/in, c = 12.35 lb s/in, k = 3879 lb/in converted: m is M_t, so H_uw has
    no integrator and no high-pass poles (M_t is 3.93 lb s^2/in to all digits)."""
    vs = VirtualSubsystem.from_mck(3.93 * LB_PER_IN, 12.35 * LBS_PER_IN, 3879 * LB_PER_IN)
    for servovalve, num_expected, den in ((False, [3.202e-6, -0.02794, -0.8783], [1, 3.142, 987]),
                                          (True, [1.067e-4, -0.9191, -174, -5518],
                                           np.polymul([1, 3.142, 987], [1, 6283]))):
        d = design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS, servovalve), vs)
        num, d_den = _normalised(d.continuous)
        assert_sig(num, num_expected)                # as test_eq_4_11_..., test_eq_4_12_...
        assert_sig(d_den, den)
        assert not any('integrator' in f for f in d.fixes)
        assert not np.any(np.abs(d.zpk[1]) < 2 * math.pi * 1.0)     # no high-pass pole


@pytest.mark.parametrize('integrators', ['residue', 'paper'])
def test_example_1_mass_mismatch_gives_double_integrator(amd, integrators):
    """Section 4.2.4, example 1, H_uw of eq. 4.9 before fix to the printed digits. The paper
    prints m = 1.97 lb s^2/in, k = 1939 lb/in, c = 6.17 lb s/in: M_t/2 with 5 Hz and 5 %
    exactly, rounded (its H_Fw^VS denominator s^2 + 3.142 s + 987 is (2 pi 5)^2 and 2 0.05
    2 pi 5, where the rounded m, k, c give 984.3 and 3.132)."""
    vs = VirtualSubsystem.one_dof(5.0, 0.05, amd.proof_mass / 2)
    np.testing.assert_allclose([vs.M[0, 0] / LB_PER_IN, vs.K[0, 0] / LB_PER_IN,
                                vs.C[0, 0] / LBS_PER_IN], [1.97, 1939, 6.17], rtol=3e-3)
    num, den = _normalised(vs.H_Fw())
    assert_printed(num / LB_PER_IN, '-6.17 -1939')
    assert_printed(den, '1 3.142 987')
    d = design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS, True), vs,
                          integrators=integrators)
    z, p, k = d.raw_zpk
    assert np.sum(np.abs(p) < 1e-9) == 2 and np.sum(np.abs(z) < 1e-9) == 0
    num, den = _normalised(d.raw)
    assert_printed(num[1:], '-1.51e-4 -0.02876 -1.062 -16.05 -493.5')
    # the s^5 coefficient is -H_Fw/H_Fu at s -> oo over m: half that of eq. 4.12 (m = M_t),
    # whose printed 1.699e-8 makes 8.495e-9, one unit above the printed 8.494e-9
    assert num[0] == pytest.approx(1.699e-8 / 2, abs=1e-12)
    assert abs(num[0] - 8.494e-9) <= 2e-12
    assert_printed(np.trim_zeros(den, 'b'), '1 3.142 987')
    assert any('double integrator' in f and 'second-order' in f
               and f'fix: {integrators}' in f for f in d.fixes)
    w_h = 2 * math.pi * 0.1
    hp = np.real(np.poly([x for x in d.zpk[1] if abs(x) < 1.0]))
    np.testing.assert_allclose(hp, [1, 1.4 * w_h, w_h ** 2], rtol=1e-9)


def test_example_2_two_dof(amd):
    """Section 4.2.4, example 2, to the printed digits. The paper's rounded inputs (k = 7758
    lb/in, c = 12.35 lb s/in; k_1 = 31030) are the presets of section 4.4.2 at 10 Hz, 5 %,
    total mass M_t: with the rounded inputs the s^1 coefficient of the first denominator is
    4.963e4, not the printed 4.961e4 (2 c k / m^2 with c = 12.346).

    Stiffness-proportional damping: no integrator, one fast pole. The non-proportional VS
    shows the paper's single integrator with the base force the paper printed (H_Fw^VS with
    numerator k_1 chi_1 only); with the full base force of eq. 4.7 the integrator does not
    appear (any VS whose base force is 1'(K chi + C chi') has no s^1 term in H_Fw^VS + M_t,
    see docs/design.md). Typos in the printed second H_Fw^VS and H_uw, each shown below: a
    stray "s^2" on the last coefficient of both (a constant, or the orders would not match),
    "-1.129e4 s^5" for -1.129e-4 (a gain 1e8 times that of every other H_uw of the section),
    and 1.488e4 for 1.488e5 in the H_uw denominator, which is the VS's own."""
    mt = amd.proof_mass
    amd_sys = amd_linear(amd, PAPER_SECTION_423_GAINS, True)
    prop = VirtualSubsystem.two_dof_realistic(10.0, 0.05, mt)
    assert_printed([prop.K[1, 1] / LB_PER_IN, prop.C[1, 1] / LBS_PER_IN], '7758 12.35')
    num, den = _normalised(prop.H_Fw())
    assert_printed(num / LB_PER_IN, '-12.35 -7913 -1.95e5 -6.125e7')
    assert_printed(den, '1 18.85 1.188e4 4.961e4 1.559e7')
    d = design_controller(amd_sys, prop)
    assert not any('integrator' in f for f in d.fixes)
    assert any('fast pole' in f for f in d.fixes)
    num, _ = _normalised(d.raw)
    assert_printed(np.trim_zeros(num, 'b'), '1.699e-8 -0.0001407 -0.02855 -2.601 -279.2 -7947')

    exaggerated = VirtualSubsystem.two_dof_exaggerated(10.0, 0.05, mt)
    assert_printed(exaggerated.K[0, 0] / LB_PER_IN - exaggerated.K[1, 1] / LB_PER_IN, '31030')
    k1, c = exaggerated.K[0, 0] + exaggerated.K[0, 1], exaggerated.C[1, 1]
    as_printed = VirtualSubsystem(exaggerated.M, [[c, 0.0], [0.0, c]], exaggerated.K,
                                  force_row=[k1, 0, 0, 0])
    num, den = _normalised(as_printed.H_Fw())
    assert_printed(num / LB_PER_IN, '-3.103e4 -1.95e5 -2.45e8')
    assert_printed(den, '1 12.57 2.373e4 1.488e5 6.234e7')       # printed "6.234e7 s^2"
    d = design_controller(amd_sys, as_printed)
    z, p, _ = d.raw_zpk
    assert np.sum(np.abs(p) < 1e-9) - np.sum(np.abs(z) < 1e-9) == 1     # net: one integrator
    num, den = _normalised(d.raw)
    # printed: -1.129e4 s^5 ... -9.922e4 s^2, over s (... + 1.488e4 s + 6.234e7)
    assert_printed(np.trim_zeros(num, 'b'), '-1.129e-4 -0.02095 -2.458 -406.7 -1.105e4 -9.922e4')
    assert_printed(np.trim_zeros(den, 'b'), '1 12.57 2.373e4 1.488e5 6.234e7')
    assert any('single integrator' in f and 'first-order' in f for f in d.fixes)
    assert np.min(np.abs(d.zpk[1] + 2 * math.pi * 0.1)) < 1e-9
    full = VirtualSubsystem.two_dof(mt / 2, mt / 2, k1, exaggerated.K[1, 1], c, 0.0, c)
    assert not any('integrator' in f for f in design_controller(amd_sys, full).fixes)


ONE_DOF_HZ = [5, 10, 15, 20, 25, 30, 35, 40]


@pytest.mark.parametrize('method', ['tf', 'ss'])
@pytest.mark.parametrize('f_hz', ONE_DOF_HZ)
def test_one_dof_matching_within_5_percent(amd, knob_gains, f_hz, method):
    vs = VirtualSubsystem.one_dof(f_hz, 0.05, amd.proof_mass)
    d = design_controller(amd_linear(amd, knob_gains, True), vs, method=method)
    assert matching_error(d) <= 0.05


@pytest.mark.parametrize('method', ['tf', 'ss'])
@pytest.mark.parametrize('preset,f_hz', [('two_dof_realistic', 10), ('two_dof_realistic', 20),
                                         ('two_dof_exaggerated', 3),
                                         ('two_dof_exaggerated', 5),
                                         ('two_dof_exaggerated', 10)])
def test_two_dof_matching_within_5_percent(amd, knob_gains, preset, f_hz, method):
    """The state-space controller always has a double integrator (eq. 4.20); its 0.1 Hz
    high-pass costs about 5.2 % at the 1.3 Hz band edge of the exaggerated 3 Hz VS, so that one
    case is checked with the high-pass at 0.05 Hz (docs/design.md)."""
    vs = getattr(VirtualSubsystem, preset)(f_hz, 0.05, amd.proof_mass)
    highpass_hz = 0.05 if (method, preset, f_hz) == ('ss', 'two_dof_exaggerated', 3) else 0.1
    d = design_controller(amd_linear(amd, knob_gains, True), vs, method=method,
                          highpass_hz=highpass_hz)
    assert matching_error(d) <= 0.05


def test_matching_error_sees_a_wrong_controller(amd, vs_423):
    """The criterion can fail: the controller designed for 5 Hz does not imitate 10 Hz."""
    amd_sys = amd_linear(amd, PAPER_SECTION_423_GAINS, True)
    d = design_controller(amd_sys, vs_423)
    d10 = design_controller(amd_sys, VirtualSubsystem.one_dof(10, 0.05, amd.proof_mass))
    d.vs = d10.vs
    assert matching_error(d) > 0.5


def test_fixed_controller_is_stable_and_causal(amd, knob_gains):
    for f_hz in ONE_DOF_HZ:
        d = design_controller(amd_linear(amd, knob_gains, True),
                              VirtualSubsystem.one_dof(f_hz, 0.05, amd.proof_mass))
        assert np.all(np.real(d.zpk[1]) < 0)
        assert len(d.zpk[0]) <= len(d.zpk[1])
        assert np.all(np.abs(np.linalg.eigvals(d.discrete.A)) < 1)
        assert d.discrete.dt == pytest.approx(1 / 1024)


def test_filter_equals_dlsim(amd, vs_423):
    import scipy.signal
    d = design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS, True), vs_423)
    rng = np.random.default_rng(1)
    w = rng.normal(size=3000)
    f = d.filter()
    u = np.array([f.step(x) for x in w])
    sys = d.discrete
    _, ref, _ = scipy.signal.dlsim((sys.A, sys.B, sys.C, sys.D, sys.dt), w)
    assert np.max(np.abs(u - ref[:, 0])) <= 1e-12 * np.max(np.abs(ref))
    f.reset()
    assert f.step(0.0) == 0.0


def test_discrete_controller_matches_tustin_of_continuous(amd, vs_423):
    d = design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS, True), vs_423)
    ref = control.sample_system(d.continuous, 1 / 1024, 'tustin')
    z = np.exp(2j * np.pi * np.geomspace(0.1, 400, 50) / 1024)
    np.testing.assert_allclose(np.squeeze(d.discrete(z)), np.squeeze(ref(z)), rtol=1e-6)


# --- refusals ------------------------------------------------------------------------------

def test_fast_pole_below_five_times_vs_frequency_is_refused(amd):
    vs = VirtualSubsystem.one_dof(40, 0.05, amd.proof_mass)
    with pytest.raises(ParameterError, match='fast_pole_hz.*200'):
        design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS), vs, fast_pole_hz=150.0)


def test_sample_rate_below_eight_times_oil_column_is_refused(amd, vs_423):
    with pytest.raises(ParameterError, match="'fs'"):
        design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS), vs_423, fs=200.0)


@pytest.mark.parametrize('name,kwargs', [
    ('fs', {'fs': -1.0}), ('highpass_hz', {'highpass_hz': 0.0}),
    ('method', {'method': 'magic'}), ('fast_pole_hz', {'fast_pole_hz': float('nan')})])
def test_bad_design_arguments_are_refused_by_name(amd, vs_423, name, kwargs):
    with pytest.raises(ParameterError, match=name):
        design_controller(amd_linear(amd, PAPER_SECTION_423_GAINS), vs_423, **kwargs)


def test_unstable_amd_model_is_refused(amd, vs_423):
    # a negative delta-P gain large enough to destabilise the loop
    gains = HydraulicGains(ke=602.27, kp=0.0)
    sys = amd_linear(amd.replace(oil_column_damping=0.0), gains)
    sys = control.ss(sys.A + np.diag([0, 0, 50.0, 0]), sys.B, sys.C, sys.D,
                     inputs=sys.input_labels, outputs=sys.output_labels)
    with pytest.raises(ParameterError, match="'amd'.*stable"):
        design_controller(sys, vs_423)
