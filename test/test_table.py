"""The rotating shake-table extension (`ds_sim.table`) and the PS it drives through alpha_g
(eq. 3.15a), without ROS."""
import numpy as np
import pytest

from ds_sim.amd_ps import PSParams, amd_ps_locked
from ds_sim.params import ParameterError
from ds_sim.table import table_rotation
from ds_sim import testbed

ROTATING = dict(table_rotation_frequency=45.0, table_rotation_damping=0.02,
                table_percussion_height=30.0, table_extension_height=0.3)


def _response(sys, f):
    return np.squeeze(sys(2j * np.pi * f))


def test_off_by_default():
    assert not PSParams.paper().table_rotates
    assert PSParams.from_yaml() == PSParams.paper()


def test_the_rocking_mode_and_its_gains_are_the_closed_forms(ps):
    """theta'' + 2 zeta w theta' + w^2 theta = a_t / r, alpha_g = theta'', a_g = a_t - H alpha_g:
    poles at w with damping zeta; alpha_g / a_t is 0 at DC, j / (2 zeta r) at w, 1 / r far
    above; seen from the PS base, alpha_g / a_g = s^2 / ((r - H) s^2 + 2 zeta w r s + w^2 r)."""
    p = ps.replace(**ROTATING)
    sys = table_rotation(p)
    w, zeta, r, H = 2 * np.pi * 45.0, 0.02, 30.0, 0.3
    poles = sys.poles()
    np.testing.assert_allclose(np.abs(poles), w, rtol=1e-12)
    np.testing.assert_allclose(-poles.real / np.abs(poles), zeta, rtol=1e-9)
    assert abs(_response(sys, 1e-4)[1]) < 1e-9
    assert _response(sys, 45.0)[1] == pytest.approx(1j / (2 * zeta * r), rel=1e-9)
    assert _response(sys, 1e7)[1] == pytest.approx(1 / r, rel=1e-6)
    for f in (1.0, 30.0, 45.0, 60.0, 200.0):
        a_g, alpha_g = _response(sys, f)
        assert a_g == pytest.approx(1.0 - H * alpha_g, rel=1e-12)
        s = 2j * np.pi * f
        assert alpha_g / a_g == pytest.approx(s ** 2 / ((r - H) * s ** 2 + 2 * zeta * w * r * s
                                                        + w ** 2 * r), rel=1e-9)


def _frames(plant, ps, a_t, amd, fs=1024.0):
    block = testbed.TestbedPlant(plant, 'linear', amd, ps, fs)
    out = [block.reset(a_t[0])]
    for k in range(len(a_t) - 1):
        out.append(block.step(0.0, a_t[k], a_t[k + 1]))
    return np.array(out), block.channels


@pytest.mark.parametrize('plant', ['amd_ps_locked', 'amd_ps'])
def test_an_extension_that_hardly_rotates_gives_the_old_model(amd, ps, plant):
    """r = 1e12 m: alpha_g ~ 1e-12 a_t, a_g = a_t; every frame is the one without the block."""
    a_t = np.random.default_rng(3).standard_normal(2048)
    old, _ = _frames(plant, ps, a_t, amd)
    new, _ = _frames(plant, ps.replace(**{**ROTATING, 'table_percussion_height': 1e12}), a_t,
                     amd)
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-9 * np.max(np.abs(old)))


def test_the_sampled_plant_follows_the_continuous_model(amd, ps):
    """A 45 Hz table sine through the block and the locked PS at 4096 Hz: ps_accel / a_g (the
    frame's table_accel) in steady state is the continuous H_a + H_alpha (alpha_g / a_g) of
    eq. 3.19 with the rotation, within the zero-order holds' 1 % on the sharp peak there (4 %
    at 1024 Hz: it falls as 1 / fs)."""
    p = ps.replace(**ROTATING)
    fs, f = 4096.0, 45.0
    t = np.arange(int(8 * fs)) / fs
    frames, channels = _frames('amd_ps_locked', p, np.sin(2 * np.pi * f * t), amd, fs)
    tail = slice(int(4 * fs), None)           # the rocking mode's transient: 0.18 s per e-fold
    basis = np.exp(-2j * np.pi * f * t[tail])
    a_g, ps_accel = (frames[tail, channels.index(c)] @ basis for c in ('table_accel',
                                                                       'ps_accel'))
    H = _response(amd_ps_locked(p, amd), f)
    a, alpha = _response(table_rotation(p), f)
    expected = H[0, 0] + H[0, 1] * alpha / a
    assert abs(ps_accel / a_g) == pytest.approx(abs(expected), rel=0.02)
    assert abs(ps_accel / a_g) > 10 * abs(H[0, 0])            # the rotation's extra response


def test_bad_table_parameters_refused(amd, ps):
    for name, value in (('table_rotation_frequency', 0.5), ('table_rotation_frequency', -45.0),
                        ('table_rotation_frequency', 600.0), ('table_rotation_damping', 1.5),
                        ('table_percussion_height', 0.0), ('table_extension_height', -0.1),
                        ('table_extension_height', 30.0)):
        with pytest.raises(ParameterError, match=name):
            ps.replace(**{**ROTATING, name: value})
    rotating = ps.replace(**ROTATING)
    for plant, fidelity in (('amd_ps', 'nonlinear'), ('amd_on_table', 'linear')):
        with pytest.raises(ParameterError, match='ps.table_rotation_frequency'):
            testbed.TestbedPlant(plant, fidelity, amd, rotating, 1024.0)
