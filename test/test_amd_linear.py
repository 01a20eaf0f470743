"""Linear AMD models against the paper's printed transfer functions (sections 3.5.2.3, 4.2.3)."""
import numpy as np
import pytest
import scipy.linalg

from conftest import LB_PER_IN, assert_sig
from ds_controller.design import ss_to_zpk, zpk_to_tf
from ds_controller.hydraulic import PAPER_SECTION_423_GAINS, HydraulicGains
from ds_sim.amd import AMDParams, amd_linear, amd_open_loop, amd_sampled, oil_column_frequency
from ds_sim.params import ParameterError

# Section 4.2.3, paper units (lb, in, s): numerators of H_Fu [lb/in] and H_Fw [lb s^2/in].
PAPER = {
    False: {'den': [1, 121, 2.878e4, 9.811e5],
            'Fu': [-3.856e6, 0, 0], 'Fw': [-1.131e5, -3.856e6]},
    True: {'den': [1, 236, 5.159e4, 5.425e6, 1.849e8],
           'Fu': [-7.268e8, 0, 0], 'Fw': [-1.131e5, -2.132e7, -7.268e8]},
}


def _tf(sys, out, inp):
    return zpk_to_tf(*ss_to_zpk(sys[sys.output_labels.index(out), sys.input_labels.index(inp)]))


@pytest.mark.parametrize('servovalve', [False, True], ids=['eq3.13', 'eq3.14'])
def test_force_transfer_functions_match_paper(amd, servovalve):
    sys = amd_linear(amd, PAPER_SECTION_423_GAINS, servovalve)
    ref = PAPER[servovalve]
    for inp, key in (('u', 'Fu'), ('w', 'Fw')):
        tf = _tf(sys, 'force', inp)
        den = tf.den[0][0]
        assert_sig(den / den[0], ref['den'])
        num = np.trim_zeros(tf.num[0][0] / den[0], 'f')
        expected = np.array(ref[key]) * LB_PER_IN          # to N/m and kg
        nonzero = expected != 0
        assert len(num) == len(expected)
        assert_sig(num[nonzero], expected[nonzero])
        assert np.all(np.abs(num[~nonzero]) <= 1e-9 * np.max(np.abs(num)))


def test_outputs_are_consistent(amd):
    """amd_accel = A_p dP / M_t and force = -A_p dP at every frequency; DC gain of u -> lvdt 1."""
    sys = amd_linear(amd, PAPER_SECTION_423_GAINS, True)
    s = 2j * np.pi * np.array([0.5, 5.0, 27.0, 80.0])
    dp = _tf(sys, 'delta_p', 'u')(s)
    np.testing.assert_allclose(_tf(sys, 'amd_accel', 'u')(s), amd.piston_area / amd.proof_mass
                               * dp, rtol=1e-9)
    np.testing.assert_allclose(_tf(sys, 'force', 'u')(s), -amd.piston_area * dp, rtol=1e-9)
    assert abs(_tf(sys, 'lvdt', 'u')(1e-6j) - 1.0) < 1e-6


def test_oil_column_frequency_eq_3_9(amd):
    """Eq. 3.9 with the paper's kappa = 1e5 psi gives the design estimate of about 30 Hz
    (section 3.2.3); with the kappa identified from 27 Hz it gives back 27 Hz."""
    kappa_paper = 1e5 * 6894.757293168361
    f = oil_column_frequency(amd.piston_area, kappa_paper, amd.proof_mass, amd.mid_stroke)
    assert 29.0 < f < 31.5
    assert oil_column_frequency(amd.piston_area, amd.bulk_modulus, amd.proof_mass,
                                amd.mid_stroke) == pytest.approx(27.0, rel=1e-12)


def test_params_from_yaml_equal_paper_defaults():
    assert AMDParams.from_yaml() == AMDParams.paper()


@pytest.mark.parametrize('field,value', [('proof_mass', -1.0), ('piston_area', 0.0),
                                         ('oil_column_damping', -0.1),
                                         ('oil_column_frequency', float('nan')),
                                         ('friction_force', -5.0),
                                         ('flow_gain', float('inf'))])
def test_bad_amd_parameters_are_refused_by_name(field, value):
    with pytest.raises(ParameterError, match=field):
        AMDParams.paper().replace(**{field: value})


def test_yaml_with_unknown_or_non_numeric_key_is_refused(tmp_path):
    bad = tmp_path / 'tb.yaml'
    bad.write_text('amd:\n  proof_mas: 600.0\n')
    with pytest.raises(ParameterError, match='amd.proof_mas'):
        AMDParams.from_yaml(bad)
    bad.write_text('amd:\n  proof_mass: heavy\n')
    with pytest.raises(ParameterError, match='amd.proof_mass'):
        AMDParams.from_yaml(bad)


def _sampled_data_force(amd, gains, fs, f_hz, substeps=128):
    """Steady-state force at the samples (complex amplitude) of the AMD with eq. 3.12 closed
    at fs on the sampled LVDT and dP (valve command held) and a base acceleration
    w = sin(2 pi f t) acting continuously: eq. 3.10 stepped exactly `substeps` times a sample,
    w at each sub-step's midpoint."""
    plant = amd_open_loop(amd)
    n, h = plant.nstates, 1.0 / (fs * substeps)
    step = scipy.linalg.expm(np.block([[plant.A * h, plant.B * h],
                                       [np.zeros((2, n + 2))]]))[:n]
    row = np.zeros(n)
    row[plant.state_labels.index('x')] = -gains.ke
    row[plant.state_labels.index('delta_p')] = -gains.kp
    c_force = plant.C[plant.output_labels.index('force')]
    omega, x, force = 2 * np.pi * f_hz, np.zeros(n), []
    samples = int(3 * fs)
    for k in range(samples):
        valve = row @ x                                  # u = 0
        force.append(c_force @ x)
        for j in range(substeps):
            x = step @ np.concatenate([x, [valve, np.sin(omega * (k + (j + 0.5) / substeps) / fs)]])
    t = np.arange(samples // 2, samples) / fs
    a, b = np.linalg.lstsq(np.column_stack([np.sin(omega * t), np.cos(omega * t)]),
                           force[samples // 2:], rcond=None)[0]
    return a + 1j * b


@pytest.mark.parametrize('f_hz', [5.0, 11.5, 40.0])
def test_sampled_loop_with_a_continuous_w_is_the_triangle_hold(amd, f_hz):
    """amd_sampled(w_hold='foh') against the sampled-data loop it models, w moving
    continuously (the laminar box's cap): the force within sinc^2(wT/2) (0.5 % at 40 Hz),
    where the held-w model (plant_sim's table) is a half sample off (1.5 % at 5 Hz)."""
    gains, fs = HydraulicGains.from_knobs(1, 0), 1024.0
    truth = _sampled_data_force(amd, gains, fs, f_hz)
    z = np.exp(2j * np.pi * f_hz / fs)
    error = {}
    for hold in ('foh', 'zoh'):
        loop = amd_sampled(amd, gains, fs, w_hold=hold)
        h = complex(np.squeeze(loop[loop.output_labels.index('force'),
                                    loop.input_labels.index('w')](z)))
        error[hold] = abs(h / truth - 1)
    sinc2 = np.sinc(f_hz / fs) ** 2                     # np.sinc(x) = sin(pi x) / (pi x)
    assert error['foh'] <= 1.2 * (1 - sinc2) + 1e-4
    assert error['zoh'] > 10 * error['foh']
