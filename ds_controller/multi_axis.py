"""Multi-axis AMD and its DS controller (dissertation section 4.3.1, eq. 4.22).

A proof mass of n_DOF degrees of freedom (displacements and small rotations q, mass matrix M_t)
driven by n_ACT >= n_DOF actuators, each with its own MTS 458 loop; T (n_ACT x n_DOF) maps q
to the actuator strokes. As the paper, the program command u is in the proof mass's
coordinates (actuator a is commanded (T u)_a), so that CAB = -T' A_p alpha_s d K_e T is square
and nonsingular for a T of full rank: the controller is eq. 4.19 with a matrix CAB. Each of its
channels, u_i from w_j, is then fixed (integrators, causality) and discretised on its own, as
`design_controller` does for one axis.
"""
import dataclasses
import math

import control
import numpy as np
import scipy.linalg

from ds_sim.params import ParameterError, check_positive
from .design import (_fmt_root, _highpass_poles, check_integrators, parallel_channels,
                     response, state_space_controller, ss_to_zpk)

__all__ = ['amd_multi_axis', 'vs_axes', 'MultiAxisDesign', 'design_multi_axis']

# eigenvalues of eq. 4.19's realisation below this [rad/s] are its integrators: a defective
# eigenvalue at 0 of multiplicity 2 per axis scatters by 1e-3-1e-2 rad/s here, the controller's
# slowest true pole (a VS mode, a zero of H_Fu) is faster than 0.5 Hz
_CLUSTER_W = 2 * math.pi * 0.01


def amd_multi_axis(actuators, gains, T, mass_matrix, influence=None, servovalve=True):
    """The linear multi-axis AMD of eq. 4.22, each actuator in closed loop with its MTS 458.

    Parameters
    ----------
    actuators : sequence of AMDParams
        One per actuator: piston area, mid-stroke, flow gain, servovalve cutoff, oil-column
        damping, and the oil-column stiffness 2 kappa / x_m (eq. 3.9) through its
        `bulk_modulus`. Its ``proof_mass`` is used for nothing else.
    gains : sequence of HydraulicGains, one per actuator
    T : array_like (n_ACT, n_DOF)
        Kinematic transformation: actuator strokes = T q. Full column rank.
    mass_matrix : array_like (n_DOF, n_DOF)
        M_t of the proof mass [kg, kg m^2], symmetric positive definite.
    influence : array_like (n_DOF, n_w), optional
        R: how the base accelerations w [m/s^2] enter the relative motion (default identity).

    Returns
    -------
    control.StateSpace
        Inputs ``u0..`` [m, rad] and ``w0..``; outputs ``force0..`` (the force on the base,
        -T' A_p dP, eq. 4.22b), ``stroke0..`` [m] and ``valve_command0..`` [V] per actuator;
        states q, q', dP (and the spools). One actuator with T = M_t/M_t = 1 is `amd_linear`.
    """
    T = np.atleast_2d(np.asarray(T, dtype=float))
    n_act, n_dof = T.shape
    M = np.atleast_2d(np.asarray(mass_matrix, dtype=float))
    if len(actuators) != n_act or len(gains) != n_act:
        raise ParameterError('actuators', len(actuators), f'one AMDParams and one gain per row '
                             f'of T ({n_act})')
    if M.shape != (n_dof, n_dof) or np.min(np.linalg.eigvalsh((M + M.T) / 2)) <= 0:
        raise ParameterError('mass_matrix', M.tolist(), f'a {n_dof}x{n_dof} positive definite '
                             'matrix')
    if np.linalg.matrix_rank(T) < n_dof:
        raise ParameterError('T', T.tolist(), f'full column rank ({n_dof}): every DOF driven')
    R = np.eye(n_dof) if influence is None else np.atleast_2d(np.asarray(influence, float))
    if R.shape[0] != n_dof:
        raise ParameterError('influence', R.shape, f'{n_dof} rows, one per DOF')
    n_w = R.shape[1]
    Ap = np.diag([a.piston_area for a in actuators])
    k_oil = np.diag([2 * a.bulk_modulus / a.mid_stroke for a in actuators])   # eq. 3.9
    c_oil = np.diag([2 * a.oil_column_damping * a.omega_oil for a in actuators])
    d = np.diag([a.flow_gain for a in actuators])
    ke, kp, kd = (np.diag([getattr(g, k) for g in gains]) for k in ('ke', 'kp', 'kd'))
    Minv, n_x = np.linalg.inv(M), 2 * n_dof + n_act
    # valve = K_e (T u - T q) - K_p dP - K_d T q' (eq. 3.12 per actuator)
    valve_x = np.hstack([-ke @ T, -kd @ T, -kp])
    A = np.block([[np.zeros((n_dof, n_dof)), np.eye(n_dof), np.zeros((n_dof, n_act))],
                  [np.zeros((n_dof, 2 * n_dof)), Minv @ T.T @ Ap],
                  [np.zeros((n_act, n_dof)), -k_oil @ T, -c_oil]])
    Bw = np.vstack([np.zeros((n_dof, n_w)), -R, np.zeros((n_act, n_w))])
    Bu = np.zeros((n_x, n_dof))
    if servovalve:                     # dP' gets d x spool; spool' = alpha_s (valve - spool)
        a_s = np.diag([a.alpha_s for a in actuators])
        A = np.block([[A, np.vstack([np.zeros((2 * n_dof, n_act)), d])],
                      [a_s @ valve_x, -a_s]])
        Bu = np.vstack([Bu, a_s @ ke @ T])
        Bw = np.vstack([Bw, np.zeros((n_act, n_w))])
        valve_x = np.hstack([valve_x, np.zeros((n_act, n_act))])
    else:                              # dP' gets d x valve
        A[2 * n_dof:] += d @ valve_x
        Bu[2 * n_dof:] = d @ ke @ T
    n_spool = A.shape[0] - n_x
    C = np.vstack([np.hstack([np.zeros((n_dof, 2 * n_dof)), -T.T @ Ap,
                              np.zeros((n_dof, n_spool))]),
                   np.hstack([T, np.zeros((n_act, n_dof + n_act + n_spool))]),
                   valve_x])
    D = np.zeros((n_dof + 2 * n_act, n_dof + n_w))
    D[n_dof + n_act:, :n_dof] = ke @ T
    return control.ss(A, np.hstack([Bu, Bw]), C, D,
                      inputs=[f'u{i}' for i in range(n_dof)] + [f'w{j}' for j in range(n_w)],
                      outputs=[f'force{i}' for i in range(n_dof)]
                      + [f'stroke{a}' for a in range(n_act)]
                      + [f'valve_command{a}' for a in range(n_act)], name='amd_multi_axis')


def vs_axes(*subsystems):
    """One VS per axis, uncoupled: VS i from w_i to force_i (block-diagonal state space)."""
    systems = [vs.ss() for vs in subsystems]
    A = np.zeros((0, 0))
    for s in systems:
        A = np.block([[A, np.zeros((A.shape[0], s.nstates))],
                      [np.zeros((s.nstates, A.shape[1])), s.A]])
    n = len(systems)
    offsets = np.cumsum([0] + [s.nstates for s in systems])
    B, C = np.zeros((offsets[-1], n)), np.zeros((n, offsets[-1]))
    for i, s in enumerate(systems):
        B[offsets[i]:offsets[i + 1], i] = s.B[:, 0]
        C[i, offsets[i]:offsets[i + 1]] = s.C[0]
    return control.ss(A, B, C, np.zeros((n, n)), inputs=[f'w{i}' for i in range(n)],
                      outputs=[f'force{i}' for i in range(n)], name='vs_axes')


@dataclasses.dataclass
class MultiAxisDesign:
    """Result of `design_multi_axis`: channel (i, j) is u_i from w_j.

    Attributes
    ----------
    raw : control.StateSpace
        Eq. 4.19 before fix (continuous, MIMO).
    channels : dict
        {(i, j): control.StateSpace} each fixed continuous channel; a channel that is
        identically zero is absent.
    discrete : control.StateSpace
        All channels, each Tustin at 1/fs, in one MIMO model (inputs ``w0..``, outputs
        ``u0..``).
    fixes : dict
        {(i, j): [notes]} of what fix did per channel.
    """

    raw: control.StateSpace
    channels: dict
    discrete: control.StateSpace
    fixes: dict
    fs: float
    case: str

    def describe(self):
        lines = [f'multi-axis DS controller ({self.case}), {self.raw.noutputs} x '
                 f'{self.raw.ninputs} channels, fix per channel']
        for (i, j), channel in sorted(self.channels.items()):
            z, p, k = ss_to_zpk(channel)
            lines.append(f'  u{i} from w{j}: zeros ' + (', '.join(map(_fmt_root, z)) or 'none')
                         + '; poles ' + ', '.join(map(_fmt_root, p)) + f'; gain {k:.4g}')
            lines += [f'    {note}' for note in self.fixes[(i, j)]]
        return '\n'.join(lines)


def design_multi_axis(amd, vs, fs=1024.0, highpass_hz=0.1, differentiator_hz=1000.0,
                      integrators='residue'):
    """The DS controller of a multi-axis AMD (eq. 4.22 -> eq. 4.19), fixed per channel.

    Eq. 4.19 is proper (its differentiator makes it causal), so fix has only the integrators
    to treat. Its realisation holds them as a defective eigenvalue at 0, one double per axis
    (the s^2 of each force), whose computed eigenvalues scatter by the square root of the
    rounding: they are not taken one by one but as their invariant subspace, which is well
    conditioned (`_split_integrators`). Each channel is then H = (r_1 s + r_2)/s^2 + rest
    exactly, and fix ``'residue'`` high-passes the first term only (second order, zeta 0.7,
    as eq. 4.21); ``'paper'`` high-passes the whole channel.

    Parameters
    ----------
    amd : control.StateSpace
        `amd_multi_axis` with one actuator per DOF (n_ACT = n_DOF; the model itself allows
        more): inputs ``u*`` and ``w*``, outputs ``force*``.
    vs : control.StateSpace
        The VS from the same w to the same forces (e.g. `vs_axes`).
    Others as `design_controller`.
    """
    fs = check_positive('fs', fs)
    check_positive('highpass_hz', highpass_hz)
    alpha = 2 * math.pi * check_positive('differentiator_hz', differentiator_hz)
    check_integrators(integrators)
    iu = [k for k, name in enumerate(amd.input_labels) if name.startswith('u')]
    iw = [k for k, name in enumerate(amd.input_labels) if name.startswith('w')]
    iy = [k for k, name in enumerate(amd.output_labels) if name.startswith('force')]
    n_act = sum(name.startswith('stroke') for name in amd.output_labels)
    if n_act != len(iu):
        raise ParameterError('amd', f'{n_act} actuators on {len(iu)} DOF', 'one actuator per '
                             'DOF (redundant actuators put zeros of H_Fu off the origin, which '
                             'this design does not treat)')
    if len(iu) != len(iy) or vs.ninputs != len(iw) or vs.noutputs != len(iy):
        raise ParameterError('vs', f'{vs.noutputs}x{vs.ninputs}', "a VS from the AMD's "
                             f'{len(iw)} w to its {len(iy)} forces')
    if np.max(np.linalg.eigvals(amd.A).real) >= 0:
        raise ParameterError('amd', 'unstable', 'a stable AMD model (check the gains)')
    amd_u = control.ss(amd.A, amd.B[:, iu], amd.C[iy], amd.D[np.ix_(iy, iu)])
    amd_w = control.ss(amd.A, amd.B[:, iw], amd.C[iy], amd.D[np.ix_(iy, iw)])
    raw, case = state_space_controller(amd_u, amd_w, vs, alpha)
    probe = 2j * math.pi * np.geomspace(0.1, 0.4 * fs, 25)
    scale = max(np.max(np.abs(response(raw[i, j], probe)))
                for i in range(raw.noutputs) for j in range(raw.ninputs))
    split = _split_integrators(raw.A, amd_u.nstates)
    hp_den = np.real(np.poly(_highpass_poles(2, highpass_hz)))
    channels, fixes = {}, {}
    for i in range(raw.noutputs):
        for j in range(raw.ninputs):
            siso = raw[i, j]
            if np.max(np.abs(response(siso, probe))) <= 1e-12 * scale:
                continue                                   # identically zero: no coupling
            channels[(i, j)], fixes[(i, j)] = _fix_channel(siso, split, hp_den, highpass_hz,
                                                           integrators)
            if np.max(np.linalg.eigvals(channels[(i, j)].A).real) >= 0:
                raise ParameterError('vs', f'channel u{i} from w{j}', 'a VS whose controller '
                                     'is stable after fix in every channel')
    sections = [(i, j, control.c2d(c, 1.0 / fs, 'tustin')) for (i, j), c in channels.items()]
    return MultiAxisDesign(raw=raw, channels=channels,
                           discrete=parallel_channels(
                               sections, raw.noutputs, raw.ninputs, 1.0 / fs,
                               inputs=[f'w{j}' for j in range(raw.ninputs)],
                               outputs=[f'u{i}' for i in range(raw.noutputs)],
                               name='ds_controller_multi_axis'),
                           fixes=fixes, fs=fs, case=case)


def _split_integrators(A, n_amd):
    """scale, N, T22, Y: eq. 4.19's realisation balanced, D^-1 A D = [[N, T12], [0, T22]]
    (its AMD block first, D diagonal), decoupled by [[I, Y], [0, I]], N Y - Y T22 = -T12.

    N is the AMD block A - B (CAB)^-1 C A^2: its eigenvalues are the zeros of H_Fu and r = 2
    at the origin per axis, all at the origin for the AMD of eq. 3.14 / 4.22 (H_Fu = M_t s^2
    times a transfer without zeros): N is nilpotent, and its block is the integrators'
    invariant subspace exactly, where computed eigenvalues of the defective cluster scatter."""
    balanced, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    N, T12, T22 = balanced[:n_amd, :n_amd], balanced[:n_amd, n_amd:], balanced[n_amd:, n_amd:]
    if np.max(np.abs(np.linalg.eigvals(N))) > _CLUSTER_W:
        raise ParameterError('amd', 'zeros of H_Fu off the origin', 'an AMD whose force from '
                             'u is M_t s^2 times a transfer without zeros (eq. 3.14, 4.22)')
    return scale, N, T22, scipy.linalg.solve_sylvester(N, -T22, -T12)


def _fix_channel(siso, split, hp_den, highpass_hz, integrators):
    """One channel H = c (sI - A)^-1 b + d, its integrators high-passed (see
    `design_multi_axis`); returns the continuous fixed channel and notes."""
    scale, N, T22, Y = split
    m = len(N)
    b, c, d = siso.B[:, 0] / scale, siso.C[0] * scale, float(siso.D[0, 0])
    b1, b2 = b[:m] - Y @ b[m:], b[m:]
    c1, c2 = c[:m], c[m:] + c[:m] @ Y
    rest = control.ss(T22, b2.reshape(-1, 1), c2.reshape(1, -1), [[d]])
    # (sI - N)^-1 = sum N^k / s^(k+1): the residues of 1/s, 1/s^2, ... are c1 N^k b1
    r1, r2, *higher = [float(c1 @ np.linalg.matrix_power(N, k) @ b1) for k in range(m)]
    # beyond 1/s^2 a term must be rounding (of c1 N^k b1, whose N is a difference of large
    # terms) or negligible at the high-pass frequency w0 against the rest of the channel
    w0, rounding = 2 * math.pi * highpass_hz, np.linalg.norm(c1) * np.linalg.norm(b1)
    size = max(abs(response(rest, [1j * w0])[0]), abs(r1) / w0, abs(r2) / w0 ** 2)
    if any(abs(r) > 1e-6 * rounding * np.linalg.norm(N) ** (k - 1) and
           abs(r) / w0 ** k > 1e-6 * size for k, r in enumerate(higher, 3)):
        raise ParameterError('amd', f'{m} eigenvalues at the origin',
                             'a controller with at most a double integrator per channel '
                             '(eq. 4.19 on an AMD whose force has the s^2 of each axis)')
    what = f'second-order high-pass (zeta = 0.7) at {highpass_hz:g} Hz'
    _, a1, a0 = hp_den
    part = _over_highpass([r2, r1], hp_den)              # (r_1 s + r_2)/s^2, high-passed
    if integrators == 'paper':
        rest = control.series(rest, _over_highpass([-a0, -a1], hp_den, 1.0))    # s^2/HPden
        how = 'the whole channel high-passed, ' + what + ' (fix: paper, eq. 4.21)'
    else:
        how = f'only they high-passed, {what}; the rest unchanged (fix: residue)'
    return control.ss(control.parallel(rest, part)), [
        f'integrators (r_1 s + r_2)/s^2, r = {r1:.4g}, {r2:.4g}: {how}']


def _over_highpass(c, hp_den, d=0.0):
    """(c_1 s + c_0)/(s^2 + a_1 s + a_0) + d, c = [c_0, c_1], in controllable canonical form."""
    _, a1, a0 = hp_den
    return control.ss([[0.0, 1.0], [-a0, -a1]], [[0.0], [1.0]], [c], [[d]])
