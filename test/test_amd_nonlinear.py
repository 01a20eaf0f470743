"""Tests of the nonlinear AMD (ds_sim.amd_nonlinear) against the linear models of ds_sim.amd."""
import math

import control
import numpy as np
import pytest
from scipy.signal import cont2discrete

from ds_controller.hydraulic import HydraulicController, HydraulicGains
from ds_sim.amd import AMDParams, amd_linear, amd_open_loop, close_hydraulic_loop, \
    oil_column_frequency
from ds_sim.amd_nonlinear import AMDNonlinear, Mechanics, hydraulic_coefficients, \
    orifice_opening, port_flow
from ds_sim.amd_ps import PSParams
from ds_sim.params import ParameterError
from ds_sim.testbed import TestbedPlant
from helpers import uncompiled

PAPER = AMDParams.paper()
FS = 1024.0


# -- helpers ----------------------------------------------------------------------------------

def numerical_linearisation(model, z0=None, u0=(0.0, 0.0)):
    """Central differences of `derivatives` and `outputs` at (z0, u0): A, B, C, D."""
    z0 = model.equilibrium() if z0 is None else np.asarray(z0, dtype=float)
    n = model.n
    dz = np.concatenate([np.full(2 * n, 1e-6), [1e3, 1e3, 1e-5]])   # m, m/s, Pa, Pa, V
    du = np.array([1e-5, 1e-5])                                      # V, m/s^2

    def columns(f, x0, steps):
        cols = []
        for i, h in enumerate(steps):
            e = np.zeros_like(x0)
            e[i] = h
            cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
        return np.column_stack(cols)

    u0 = np.asarray(u0, dtype=float)
    A = columns(lambda z: model.derivatives(z, u0), z0, dz)
    B = columns(lambda u: model.derivatives(z0, u), u0, du)
    C = columns(lambda z: model.outputs(z, u0), z0, dz)
    D = columns(lambda u: model.outputs(z0, u), u0, du)
    return A, B, C, D


def pressure_difference_plant(model, A, B, C, D):
    """Change (P_1, P_2) to (delta_p, p_sum) and label the states for close_hydraulic_loop."""
    n = model.n
    T = np.eye(2 * n + 3)
    T[2 * n:2 * n + 2, 2 * n:2 * n + 2] = [[1.0, -1.0], [1.0, 1.0]]
    Ti = np.linalg.inv(T)
    states = list(model.state_names[:2 * n]) + ['delta_p', 'p_sum', 'spool']
    return control.ss(T @ A @ Ti, T @ B, C @ Ti, D, inputs=list(model.input_names),
                      outputs=list(model.output_names), states=states, name='amd_nl_lin')


def frequency_response(sys, f_hz, output, input_):
    """Complex response of one channel of a StateSpace at the frequencies f_hz."""
    i, j = list(sys.output_labels).index(output), list(sys.input_labels).index(input_)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    return np.array([C[i] @ np.linalg.solve(2j * np.pi * f * eye - A, B[:, j]) + D[i, j]
                     for f in f_hz])


def db_and_deg_error(h, h_ref):
    db = np.abs(20 * np.log10(np.abs(h) / np.abs(h_ref)))
    deg = np.abs(np.degrees(np.angle(h / h_ref)))
    return db.max(), deg.max()


def simulate(model, inputs):
    model.reset()
    return np.array([model.step(u) for u in inputs])


# -- 1. linearisation at mid-stroke reproduces eq. 3.14 ----------------------------------------

@pytest.mark.parametrize('knobs', [(1, 0), (1, 9)])
def test_linearisation_closed_loop_matches_eq_3_14(knobs):
    gains = HydraulicGains.from_knobs(*knobs)
    model = AMDNonlinear(PAPER, friction=False)
    plant = pressure_difference_plant(model, *numerical_linearisation(model))
    closed = close_hydraulic_loop(plant, gains)
    reference = amd_linear(PAPER, gains, servovalve=True)
    f = np.logspace(-1, 2, 300)
    for output in ('lvdt', 'delta_p', 'force', 'amd_accel'):
        db, deg = db_and_deg_error(frequency_response(closed, f, output, 'u'),
                                   frequency_response(reference, f, output, 'u'))
        assert db < 0.1 and deg < 1.0, (output, db, deg)
        # the derivation is exact, so the finite-difference model is much closer than required
        assert db < 1e-4 and deg < 1e-3, (output, db, deg)


def test_linearisation_modes_are_eq_3_8():
    """Rigid body (0), oil column (omega_oil, zeta_oil), sum mode, servovalve (-alpha_s)."""
    model = AMDNonlinear(PAPER, friction=False)
    A, _, _, _ = numerical_linearisation(model)
    lam = np.linalg.eigvals(A)
    hc = model.coefficients
    oil = lam[np.argmax(lam.imag)]
    assert abs(oil) == pytest.approx(PAPER.omega_oil, rel=1e-6)
    assert -oil.real / abs(oil) == pytest.approx(PAPER.oil_column_damping, rel=1e-6)
    real = np.sort(lam[np.abs(lam.imag) < 1e-9].real)
    sum_mode = -2 * hc.bulk_modulus * hc.d1q / hc.mid_volume                 # lambda_4, eq. 3.8
    assert real == pytest.approx(sorted([-PAPER.alpha_s, sum_mode, 0.0]), abs=1e-4)


def test_mid_stroke_is_an_equilibrium_and_reset_returns_zero_outputs():
    model = AMDNonlinear(PAPER)
    y0 = model.reset()
    assert np.all(model.derivatives(model.state, (0.0, 0.0)) == 0.0)
    assert np.all(y0 == 0.0)
    assert model.state[2] == model.state[3] == pytest.approx(
        0.5 * (PAPER.supply_pressure + PAPER.return_pressure))
    for _ in range(100):
        y = model.step((0.0, 0.0))
    assert np.all(y == 0.0)


# -- 2. eq. 3.9 and the derived coefficients --------------------------------------------------

def test_bulk_modulus_reproduces_the_oil_column_frequency():
    model = AMDNonlinear(PAPER)
    kappa = model.coefficients.bulk_modulus
    assert kappa == pytest.approx(PAPER.bulk_modulus, rel=1e-12)
    f_oil = oil_column_frequency(PAPER.piston_area, kappa, PAPER.proof_mass, PAPER.mid_stroke)
    assert f_oil == pytest.approx(PAPER.oil_column_frequency, rel=1e-12)


def test_coefficients_satisfy_eq_3_9_and_3_11():
    p = PAPER
    hc = hydraulic_coefficients(p)
    Ap, xm, M = p.piston_area, p.mid_stroke, p.proof_mass
    dp0 = 0.5 * (p.supply_pressure - p.return_pressure)
    # D_2Q and D_1Q from the flow function itself (central differences)
    h_u, h_p = 1e-6, 1.0
    d2q = (port_flow(dp0, orifice_opening(h_u, hc.underlap, hc.full_opening),
                     hc.valve_coefficient, hc.transition_pressure)
           - port_flow(dp0, orifice_opening(-h_u, hc.underlap, hc.full_opening),
                       hc.valve_coefficient, hc.transition_pressure)) / (2 * h_u)
    a0 = orifice_opening(0.0, hc.underlap, hc.full_opening)
    d1q = (port_flow(dp0 + h_p, a0, hc.valve_coefficient, hc.transition_pressure)
           - port_flow(dp0 - h_p, a0, hc.valve_coefficient, hc.transition_pressure)) / (2 * h_p)
    assert 4 * hc.bulk_modulus / (Ap * xm) * d2q == pytest.approx(p.flow_gain, rel=1e-6)  # 3.11
    zeta = (hc.leakage + d1q) * math.sqrt(M * hc.bulk_modulus / (2 * Ap ** 3 * xm))       # 3.9
    assert zeta == pytest.approx(p.oil_column_damping, rel=1e-6)
    assert hc.leakage > 0.0 and d1q > 0.0


def test_orifice_opening_shape():
    c, U = 0.1, 10.0
    u = np.linspace(-12.0, 12.0, 2401)
    a = orifice_opening(u, c, U)
    assert np.all(a > 0.0) and np.all(a < 1.0)                     # leaks when closed, <= 1
    assert np.all(np.diff(a) > 0.0)                                # opens monotonically
    assert orifice_opening(0.0, c, U) == pytest.approx(c / U, rel=1e-3)   # null leakage
    assert 0.8 < orifice_opening(U, c, U) < 0.95                   # gradual saturation at 10 V
    sigma_net = orifice_opening(u, c, U) - orifice_opening(-u, c, U)
    small = np.abs(u) < 3.0                                        # net opening linear in u
    assert sigma_net[small] == pytest.approx(u[small] / U, rel=2e-3)


def test_dead_volume_keeps_the_oil_column():
    vd = 0.2 * PAPER.piston_area * PAPER.mid_stroke
    model = AMDNonlinear(PAPER, friction=False, dead_volume=vd)
    assert model.coefficients.bulk_modulus == pytest.approx(1.2 * PAPER.bulk_modulus, rel=1e-12)
    plant = pressure_difference_plant(model, *numerical_linearisation(model))
    f = np.logspace(-1, 2, 100)
    ref = amd_open_loop(PAPER, servovalve=True)
    db, deg = db_and_deg_error(frequency_response(plant, f, 'delta_p', 'valve_command'),
                               frequency_response(ref, f, 'delta_p', 'valve_command'))
    assert db < 1e-4 and deg < 1e-3


# -- 3. small-amplitude time response equals the linear open loop ----------------------------

def test_small_signal_time_response_matches_linear_open_loop():
    """Valve sine 0.02 V at 5 Hz and base sine 0.02 m/s^2 at 3 Hz, 2 s, friction off.

    The linear model is discretised exactly for the same zero-order-hold inputs, and the RK4
    error at h |lambda| < 0.03 is below 1e-6 of the signal, so the difference is the
    nonlinearity. Its terms
    are of relative size |x|/x_m (~1e-3), |delta_p|/(P_S - P_R) (~1.4e-3) and the change of
    the valve's pressure-flow gain with spool opening, (s/2c)^2/2 (5e-3) times its 8 % share of
    the oil-column damping (~4e-4): every output must be within 1e-3 of its peak.
    """
    model = AMDNonlinear(PAPER, fs=FS, friction=False)
    lin = amd_open_loop(PAPER, servovalve=True)
    Ad, Bd, Cd, Dd, _ = cont2discrete((lin.A, lin.B, lin.C, lin.D), 1.0 / FS, 'zoh')
    t = np.arange(int(2 * FS)) / FS
    inputs = np.column_stack([0.02 * np.sin(2 * np.pi * 5 * t), 0.02 * np.sin(2 * np.pi * 3 * t)])
    y_nl = simulate(model, inputs)
    x, y_lin = np.zeros(Ad.shape[0]), []
    for u in inputs:                       # y_nl[k] is the output at t[k] + 1/fs
        x = Ad @ x + Bd @ u
        y_lin.append(Cd @ x + Dd @ u)
    y_lin = np.array(y_lin)
    assert list(lin.output_labels) == list(model.output_names)
    peak = np.abs(y_lin).max(axis=0)
    assert np.all(peak > 0)
    err = np.abs(y_nl - y_lin).max(axis=0) / peak
    assert np.all(err < 1e-3), err
    assert np.abs(y_lin[:, 0]).max() / PAPER.mid_stroke < 2e-3       # it was small-amplitude


# -- 4. valve saturation, end of stroke, friction ---------------------------------------------

def test_valve_command_saturates_at_10_volts():
    n = int(0.3 * FS)
    t = np.arange(n) / FS
    for sign in (1.0, -1.0):
        model = AMDNonlinear(PAPER)
        y10 = simulate(model, [(sign * 10.0, 0.0)] * n)
        y20 = simulate(model, [(sign * 20.0, 0.0)] * n)
        assert model.saturated == n
        assert np.array_equal(y10, y20)
    big = 20.0 * np.sin(2 * np.pi * 2 * t)
    model = AMDNonlinear(PAPER)
    assert np.array_equal(simulate(model, [(u, 0.0) for u in big]),
                          simulate(model, [(u, 0.0) for u in np.clip(big, -10.0, 10.0)]))


def test_end_of_stroke_holds_the_proof_mass_within_x_m():
    """+-10 V square wave, 1 s each way: the mass slams into both stops at ~0.5 m/s."""
    model = AMDNonlinear(PAPER)
    t = np.arange(int(4 * FS)) / FS
    u = np.where(t % 2.0 < 1.0, 10.0, -10.0)
    model.reset()
    ys, zs = [], []
    for uk in u:
        ys.append(model.step((uk, 0.0)))
        zs.append(model.state)
    y, z = np.array(ys), np.array(zs)
    xm = PAPER.mid_stroke
    assert y[:, 0].max() > xm and y[:, 0].min() < -xm               # both stops were hit
    assert np.abs(z[:, 1]).max() > 0.3                              # at speed
    assert np.abs(y[:, 0]).max() < xm + 0.5e-3                      # documented penetration
    resting = (t % 2.0 > 0.5) & (t % 2.0 < 1.0)                     # held on the + stop
    assert y[resting, 0] == pytest.approx(xm, abs=0.05e-3)
    assert np.all(np.isfinite(z))
    # pressures stay near the supply range: only a small dip below P_R (no cavitation model)
    assert z[:, 2:4].max() < 1.05 * PAPER.supply_pressure
    assert z[:, 2:4].min() > -0.05 * PAPER.supply_pressure


def _triangle_test(friction):
    """Closed loop (eq. 3.12, knobs 1/0) on a +-20 mm triangle of period 2 s: 40 mm/s ramps."""
    model = AMDNonlinear(PAPER, friction=friction)
    ctl = HydraulicController(HydraulicGains.from_knobs(1, 0), PAPER.valve_saturation)
    period, amp = 2.0, 0.02
    t = np.arange(int(3 * period * FS)) / FS
    phase = (t % period) / period
    ref = np.where(phase < 0.5, amp * (4 * phase - 1), amp * (3 - 4 * phase))
    y = model.reset()
    out = []
    for r in ref:
        y = model.step((ctl.step(r, y[0], y[1]), 0.0))
        out.append(y)
    out = np.array(out)
    force = PAPER.piston_area * out[:, 1]            # actuator force A_p delta_p
    means = []
    for k in range(1, 6):                            # the constant-velocity middle of each ramp
        sel = (t > (k + 0.4) * period / 2) & (t < (k + 0.9) * period / 2)
        velocity = np.gradient(out[sel, 0], 1 / FS)
        assert np.abs(velocity - velocity.mean()).max() < 0.01 * abs(velocity.mean())
        means.append((np.sign(velocity.mean()), force[sel].mean(), force[sel].std()))
    return means


def test_friction_shows_as_the_actuator_force_at_constant_velocity():
    """Section 3.5.1: on the straight edges of a sawtooth A_p delta_p = +-friction."""
    for sign, mean, std in _triangle_test(friction=True):
        assert mean == pytest.approx(sign * PAPER.friction_force, rel=0.01)
        assert std < 0.01 * PAPER.friction_force
    for sign, mean, std in _triangle_test(friction=False):
        assert abs(mean) < 0.01 * PAPER.friction_force


# -- mechanics interface ----------------------------------------------------------------------

def test_general_mechanics_path_equals_the_rigid_base():
    """A second, decoupled coordinate must not change the AMD (array path vs float path)."""
    m = PAPER.proof_mass
    mech = Mechanics(M=np.diag([m, 50.0]), C=np.diag([0.0, 30.0]), K=np.diag([0.0, 4e4]),
                     b=[1.0, 0.0], g=[-m, 0.0], e_stroke=0)
    t = np.arange(int(0.5 * FS)) / FS
    inputs = np.column_stack([3.0 * np.sin(2 * np.pi * 4 * t), 2.0 * np.sin(2 * np.pi * 7 * t)])
    y1 = simulate(AMDNonlinear(PAPER), inputs)
    y2 = simulate(AMDNonlinear(PAPER, mechanics=mech), inputs)
    scale = np.abs(y1).max(axis=0)
    assert np.all(scale > 0)
    assert np.all(np.abs(y2 - y1).max(axis=0) < 1e-9 * scale)


def test_amd_on_a_flexible_base_linearises_to_the_eq_3_16_form():
    """AMD on a 1-DOF physical subsystem (q = x_1 relative stroke, x_2 base), cf. eq. 3.15-3.16."""
    mt, mps, kps, cps = PAPER.proof_mass, 1313.451, 1.225888e6, 4010.40
    M = np.array([[mt, mt], [mt, mt + mps]])
    K, C = np.diag([0.0, kps]), np.diag([0.0, cps])
    mech = Mechanics(M=M, C=C, K=K, b=[1.0, 0.0], g=-M @ [0.0, 1.0], e_stroke=0,
                     accel_row=[1.0, 1.0], output_names=('ps_accel',),
                     output_matrix=[[0, 0, 0, 0, 0, 1]], output_w=[1.0])
    model = AMDNonlinear(PAPER, friction=False, mechanics=mech)
    assert model.output_names[-1] == 'ps_accel'
    plant = pressure_difference_plant(model, *numerical_linearisation(model))
    # eq. 3.16c reduced to these two coordinates, open loop in the valve command
    Ap, d = PAPER.piston_area, PAPER.flow_gain
    w2, zw, a_s = PAPER.omega_oil ** 2, 2 * PAPER.oil_column_damping * PAPER.omega_oil, \
        PAPER.alpha_s
    Mi = np.linalg.inv(M)
    A = np.zeros((6, 6))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2], A[2:4, 2:4], A[2:4, 4] = -Mi @ K, -Mi @ C, Ap * Mi[:, 0]
    A[4, 2], A[4, 4], A[4, 5], A[5, 5] = -w2 * mt / Ap, -zw, d, -a_s
    B = np.zeros((6, 2))
    B[5, 0], B[2:4, 1] = a_s, -np.array([0.0, 1.0])
    acc = np.column_stack([A[2:4], B[2:4]])                   # rows of q'' over [state, input]
    Cy = np.array([np.r_[np.eye(6)[0], 0, 0],
                   np.r_[np.eye(6)[4], 0, 0],
                   acc[0] + acc[1] + np.r_[np.zeros(7), 1.0],
                   np.r_[-Ap * np.eye(6)[4], 0, 0],
                   acc[1] + np.r_[np.zeros(7), 1.0]])
    ref = control.ss(A, B, Cy[:, :6], Cy[:, 6:], inputs=list(model.input_names),
                     outputs=list(model.output_names))
    f = np.logspace(-1, 2, 200)
    for inp in model.input_names:
        for out in model.output_names:
            db, deg = db_and_deg_error(frequency_response(plant, f, out, inp),
                                       frequency_response(ref, f, out, inp))
            assert db < 1e-3 and deg < 1e-2, (inp, out, db, deg)


# -- 5. refusals -------------------------------------------------------------------------------

def test_refuses_negative_friction():
    with pytest.raises(ParameterError, match='friction_force'):
        PAPER.replace(friction_force=-1.0)
    with pytest.raises(ParameterError, match='friction_velocity'):
        AMDNonlinear(PAPER, friction_velocity=0.0)
    with pytest.raises(ParameterError, match="'friction'"):
        AMDNonlinear(PAPER, friction='yes')


@pytest.mark.parametrize('substeps', [0, -1, 1.5, True, '8'])
def test_refuses_bad_substeps(substeps):
    with pytest.raises(ParameterError, match='substeps') as info:
        AMDNonlinear(PAPER, substeps=substeps)
    assert 'integer >= 1' in str(info.value)


def test_refuses_a_step_too_long_for_rk4():
    with pytest.raises(ParameterError, match='substeps') as info:
        AMDNonlinear(PAPER, fs=1024.0, substeps=1)
    assert 'RK4' in str(info.value)


@pytest.mark.parametrize('fs', [0.0, -1024.0, float('nan')])
def test_refuses_bad_sample_rate(fs):
    with pytest.raises(ParameterError, match="'fs'"):
        AMDNonlinear(PAPER, fs=fs)


@pytest.mark.parametrize('inputs, name', [((float('nan'), 0.0), 'valve_command'),
                                          ((0.0, float('nan')), "'w'"),
                                          ((float('inf'), 0.0), 'valve_command')])
def test_refuses_non_finite_inputs(inputs, name):
    model = AMDNonlinear(PAPER)
    model.reset()
    model.step((1.0, 0.0))
    before = model.state
    with pytest.raises(ParameterError, match=name):
        model.step(inputs)
    with pytest.raises(ParameterError, match=name):
        model.derivatives(before, inputs)
    assert np.array_equal(model.state, before)
    with pytest.raises(ParameterError, match='inputs'):
        model.step((1.0,))


def test_refuses_a_parameter_set_with_negative_leakage():
    hc = hydraulic_coefficients(PAPER)
    assert 1.0 < hc.max_underlap < 1.3
    with pytest.raises(ParameterError, match='underlap') as info:
        AMDNonlinear(PAPER, underlap=1.05 * hc.max_underlap)
    assert 'K_l would be negative' in str(info.value)
    AMDNonlinear(PAPER, underlap=0.95 * hc.max_underlap)
    with pytest.raises(ParameterError, match='underlap'):         # too little damping
        AMDNonlinear(PAPER.replace(oil_column_damping=0.005))


def test_refuses_inconsistent_mechanics():
    with pytest.raises(ParameterError, match="'b'"):
        Mechanics(M=np.eye(2), C=np.zeros((2, 2)), K=np.zeros((2, 2)), b=[1.0], g=[0.0, 0.0])
    with pytest.raises(ParameterError, match="'M'"):
        Mechanics(M=np.zeros((2, 2)), C=np.zeros((2, 2)), K=np.zeros((2, 2)), b=[1.0, 0.0],
                  g=[0.0, 0.0])
    with pytest.raises(ParameterError, match='e_stroke'):
        Mechanics(M=np.eye(2), C=np.zeros((2, 2)), K=np.zeros((2, 2)), b=[1.0, 0.0],
                  g=[0.0, 0.0], e_stroke=2)
    with pytest.raises(ParameterError, match='mechanics'):
        AMDNonlinear(PAPER, mechanics=np.eye(1))


UNCOMPILED = """
import sys
import numpy as np
from ds_sim.amd import AMDParams
from ds_sim.amd_ps import PSParams
from ds_sim.testbed import TestbedPlant
plant = TestbedPlant('amd_ps', 'nonlinear', AMDParams(), PSParams(
    bearing_reference_displacement=0.002), 1024.0)
plant.reset(0.0)
inputs = np.load(sys.argv[1])
np.save(sys.argv[2], np.array([plant.step(*row) for row in inputs]))
"""


@pytest.mark.process
def test_the_amd_kernels_uncompiled_compute_the_same_numbers(tmp_path):
    """The nonlinear AMD's compiled RK4 (`ds_sim.kernels`) is its Python source: run
    uncompiled in a process of its own, 96 samples of the AMD on the PS with hysteretic
    bearings, its valve driven past saturation at 8 Hz and the table at 0.5 g and 6 Hz
    (friction reversing, bearing loops closing), give the compiled kernel's frames."""
    t = np.arange(97) / 1024.0
    a_g = 0.5 * 9.80665 * np.sin(2 * math.pi * 6.0 * t)
    inputs = np.column_stack([12.0 * np.sin(2 * math.pi * 8.0 * t[:-1]), a_g[:-1], a_g[1:]])
    plant = TestbedPlant('amd_ps', 'nonlinear', AMDParams(), PSParams(
        bearing_reference_displacement=0.002), 1024.0)
    plant.reset(0.0)
    compiled = np.array([plant.step(*row) for row in inputs])
    assert plant.model.saturated > 0 and np.ptp(compiled) > 0.0
    np.testing.assert_array_equal(uncompiled(UNCOMPILED, inputs, tmp_path), compiled)
