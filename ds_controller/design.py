"""DS controller design (dissertation sections 4.2-4.3).

The AMD with its hydraulic loop transmits F = H_Fu u + H_Fw w to its base. The DS controller
H_uw makes it transmit what the virtual subsystem would (eq. 4.1):

    H_uw = fix((H_Fw^VS - H_Fw) / H_Fu)                        (eq. 4.10)

``method='tf'`` follows section 4.2.5; ``method='ss'`` builds the controller of eq. 4.16
(CB != 0) or eq. 4.19 (CB = 0, CAB != 0, with the causal differentiator of eq. 4.18). Both are
then passed through `fix` and discretised with Tustin at 1/fs. ``method='discrete'`` (beyond the
paper, docs/design.md) designs in z against the zero-order-hold AMD, see `_design_in_z`.

Numerics: python-control's ``tf()`` of eq. 3.14 carries spurious leading coefficients of order
1e-13 that make a naive division nonsense. Here every transfer function is kept as zeros, poles
and gain, taken from the state space (eigenvalues, invariant zeros and the first non-zero Markov
parameter), and the one subtraction of eq. 4.9 is done on polynomials with cancellation detected
coefficient by coefficient.
"""
import dataclasses
import math

import control
import numpy as np
import scipy.signal

from ds_sim.params import ParameterError, check_positive

__all__ = ['ControllerDesign', 'design_controller', 'fix', 'integrator_part', 'ss_to_zpk',
           'ss_to_tf', 'zpk_to_tf', 'response', 'state_response', 'parallel_channels',
           'matching_error', 'matching_band',
           'state_space_controller']

_CANCEL_TOL = 1e-9     # relative size of a polynomial coefficient that is rounding residue
_INTEGRATOR_W = 2 * math.pi * 1e-3   # poles below this [rad/s] are integrators (fix)


def ss_to_zpk(sys):
    """Zeros, poles and gain of a SISO state-space model without spurious terms.

    Zeros are the invariant zeros; the gain is the first non-zero Markov parameter
    C A^(r-1) B (plus D), r = number of poles - number of zeros (relative degree).
    """
    sys = control.ss(sys)
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ValueError(f'ss_to_zpk needs a SISO system, got {sys.noutputs}x{sys.ninputs}')
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.array([])
    zeros = sys.zeros() if sys.nstates else np.array([])
    r = len(poles) - len(zeros)
    if r == 0:
        gain = float(np.real(sys.D[0, 0]))
    else:
        gain = float(np.real((sys.C @ np.linalg.matrix_power(sys.A, r - 1) @ sys.B)[0, 0]))
    return _sorted(zeros), _sorted(poles), gain


def state_response(A, B, C, points):
    """C (pI - A)^-1 B at every complex point p (s, or z for a discrete model) in one batched
    solve: shape (len(points), outputs, inputs). python-control's ``sys(x)`` solves point by
    point, a hundred times slower on the grids of a design or a fit."""
    points = np.asarray(points, dtype=complex)
    X = np.linalg.solve(points[:, None, None] * np.eye(A.shape[0]) - A[None],
                        np.broadcast_to(B, (len(points),) + B.shape))
    return C[None] @ X


def response(sys, points):
    """Frequency response of a SISO model at complex points, as a 1-D array: num/den of a
    transfer function, `state_response` + D of a state space."""
    points = np.asarray(points, dtype=complex)
    if isinstance(sys, control.TransferFunction):
        return np.polyval(sys.num[0][0], points) / np.polyval(sys.den[0][0], points)
    D = complex(np.asarray(sys.D)[0, 0])
    if not sys.nstates:
        return np.full(points.shape, D)
    return state_response(sys.A, sys.B, sys.C, points)[:, 0, 0] + D


def zpk_to_tf(zeros, poles, gain, dt=None):
    """`control.TransferFunction` from zeros, poles, gain (real polynomials)."""
    num = gain * np.real(np.poly(zeros)) if len(zeros) else np.array([gain])
    den = np.real(np.poly(poles)) if len(poles) else np.array([1.0])
    return control.tf(num, den) if dt is None else control.tf(num, den, dt)


def ss_to_tf(sys):
    """Clean SISO transfer function of a state-space model (see `ss_to_zpk`)."""
    return zpk_to_tf(*ss_to_zpk(sys))


def _sorted(roots):
    roots = np.asarray(roots, dtype=complex)
    # conjugate pairs exactly conjugate, real roots exactly real
    roots = np.where(np.abs(roots.imag) <= 1e-12 * np.maximum(1.0, np.abs(roots)), roots.real,
                     roots)
    return roots[np.lexsort((roots.imag, roots.real))]


def _poly_sub(a, b):
    """a - b for coefficient arrays (highest power first); residues of cancellation are zeroed."""
    n = max(len(a), len(b))
    a = np.concatenate([np.zeros(n - len(a)), a])
    b = np.concatenate([np.zeros(n - len(b)), b])
    diff = a - b
    diff[np.abs(diff) <= _CANCEL_TOL * (np.abs(a) + np.abs(b))] = 0.0
    return np.trim_zeros(diff, 'f')


def _roots_with_origin(coeffs):
    """Roots of a polynomial, trailing zero coefficients giving exact roots at s = 0."""
    coeffs = np.trim_zeros(np.asarray(coeffs, dtype=float), 'f')
    stripped = np.trim_zeros(coeffs, 'b')
    n_origin = len(coeffs) - len(stripped)
    return np.concatenate([np.zeros(n_origin), np.roots(stripped)]), stripped[0]


def _cancel(zeros, poles, tol):
    """Remove pole/zero pairs closer than tol * max(1 rad/s, |p|); returns removed pairs."""
    zeros, poles, removed = list(zeros), list(poles), []
    for z in list(zeros):
        if not poles:
            break
        dist = [abs(z - p) for p in poles]
        i = int(np.argmin(dist))
        if dist[i] <= tol * max(1.0, abs(poles[i])):
            removed.append((z, poles.pop(i)))
            zeros.remove(z)
    return _sorted(zeros), _sorted(poles), removed


def fix(zeros, poles, gain, fast_pole_hz=1000.0, highpass_hz=0.1, cancel_tol=1e-4,
        integrator_w=_INTEGRATOR_W, integrators='residue'):
    """The "fix" operator of eq. 4.10, on a continuous controller given as zeros/poles/gain.

    1. Near-cancelling pole/zero pairs are removed (minimal realisation, relative `cancel_tol`,
       as ``minreal(H, 1e-4)`` in section 4.2.5).
    2. Integrators, the i poles below `integrator_w` [rad/s], would make the proof mass drift; they
       get the high-pass HP of eq. 4.21 at `highpass_hz`: first order s/(s + w_h) for one,
       second order s^2/(s^2 + 1.4 w_h s + w_h^2) (zeta = 0.7) for each pair.
       ``integrators='residue'`` (default) high-passes only the integrator terms of the partial
       fractions, H = P(s)/s^i + H_rest(s) -> P(s) HP(s)/s^i + H_rest(s) (`integrator_part`):
       P carries the VS's mass minus M_t and its non-proportional damping, so the change to H
       is in proportion to them and vanishes as they do. ``'paper'`` multiplies the whole
       controller by HP, as the paper does (section 4.2.4): it distorts the matching by about
       1.4 f_hp / f at every frequency f however small P is.
    3. An improper controller gets fast first-order poles 1/(s/w_f + 1) at `fast_pole_hz`
       until it is proper (eq. 4.13).

    Returns
    -------
    zeros, poles, gain, fixes
        The fixed controller and a list of human-readable notes on what was done and why.
    """
    check_integrators(integrators)
    fixes = []
    zeros, poles, removed = _cancel(zeros, poles, cancel_tol)
    if removed:
        fixes.append(f'minimal realisation: cancelled {len(removed)} pole/zero pair(s) at '
                     + ', '.join(_fmt_root(p) for _, p in removed) + ' rad/s '
                     f'(tolerance {cancel_tol:g} relative)')
    origin = [p for p in poles if abs(p) < integrator_w]
    if origin:
        n = len(origin)
        hp = _highpass_poles(n, highpass_hz)
        kind = {1: 'a single integrator', 2: 'a double integrator'}.get(n, f'{n} integrators')
        order = ('second-order (zeta = 0.7)' if n == 2 else
                 'first-order' if n == 1 else 'cascaded second/first-order')
        where = f'{kind} (pole(s) at ' + ', '.join(_fmt_root(p) for p in origin) + ' rad/s)'
        if integrators == 'paper':
            # each integrator 1/s becomes 1/(s + w_h): a high-pass s/(s + w_h) times 1/s
            poles = _sorted([p for p in poles if abs(p) >= integrator_w] + hp)
            fixes.append(f'{where} would make the proof mass drift: the whole controller '
                         f'high-passed, {order} at {highpass_hz:g} Hz (fix: paper, eq. 4.21)')
        else:
            part = integrator_part(zeros, poles, gain, integrator_w)
            hp_den = np.real(np.poly(hp))
            num = np.polyadd(np.polymul(part.residues, np.real(np.poly(part.rest_poles))),
                             np.polymul(part.rest_num, hp_den))
            zeros, lead = _roots_with_origin(num)
            poles, gain = _sorted(list(part.rest_poles) + hp), float(lead)
            fixes.append(f'{where} would make the proof mass drift: its partial-fraction terms '
                         f'P(s)/s^{n}, P = ' + _poly_text(part.residues) + ' (the VS mass minus'
                         f' M_t, non-proportional damping), high-passed, {order} at '
                         f'{highpass_hz:g} Hz; the rest of H_uw unchanged (fix: residue; '
                         "'paper' high-passes the whole controller, eq. 4.21)")
    excess = len(zeros) - len(poles)
    if excess > 0:
        w_f = 2 * math.pi * fast_pole_hz
        poles = _sorted(list(poles) + [-w_f] * excess)
        gain *= w_f ** excess
        fixes.append(f'improper by {excess} (numerator order {len(zeros)} > denominator order '
                     f'{len(poles) - excess}): added {excess} fast pole(s) at {fast_pole_hz:g} Hz '
                     f'(-{w_f:.1f} rad/s) for causality')
    return _sorted(zeros), _sorted(poles), gain, fixes


INTEGRATOR_FIXES = ('residue', 'paper')


def check_integrators(integrators):
    """Refuse, by the parameter's name, a fix other than `INTEGRATOR_FIXES`."""
    if integrators not in INTEGRATOR_FIXES:
        raise ParameterError('fix', integrators, ' or '.join(map(repr, INTEGRATOR_FIXES)))


@dataclasses.dataclass
class IntegratorPart:
    """H(s) = P(s)/s^n + rest_num(s)/prod(s - rest_poles): the n integrators' partial fractions.

    Polynomials highest power first; P = `residues` has degree n - 1 (its s^j coefficient is
    the residue of 1/s^(n-j))."""

    n: int
    residues: np.ndarray
    rest_num: np.ndarray
    rest_poles: np.ndarray


def integrator_part(zeros, poles, gain, integrator_w):
    """Split a zpk transfer function at its poles below `integrator_w` [rad/s], taken as s = 0.

    With H = N/(s^n D), P is the Taylor polynomial of N/D at 0 to order n - 1, and the rest
    (N - P D)/(s^n D) is exact: N - P D has n zero low-order coefficients, dropped."""
    origin = [p for p in poles if abs(p) < integrator_w]
    rest_poles = _sorted([p for p in poles if abs(p) >= integrator_w])
    n = len(origin)
    num = gain * np.real(np.poly(zeros)) if len(zeros) else np.array([float(gain)])
    den = np.real(np.poly(rest_poles)) if len(rest_poles) else np.array([1.0])
    num_up, den_up = num[::-1], den[::-1]                  # lowest power first
    taylor = np.zeros(n)
    for j in range(n):
        known = sum(taylor[i] * den_up[j - i] for i in range(j) if j - i < len(den_up))
        taylor[j] = ((num_up[j] if j < len(num_up) else 0.0) - known) / den_up[0]
    residues = taylor[::-1]
    rest = np.polysub(num, np.polymul(residues, den))
    if not n:
        rest_num = num
    elif len(rest) > n:
        rest_num = np.trim_zeros(rest[:-n], 'f')
    else:
        rest_num = np.zeros(1)
    return IntegratorPart(n, residues, rest_num, rest_poles)


def _highpass_poles(n, highpass_hz):
    """Poles [rad/s] of the high-pass that replaces n integrators (eq. 4.21): a pair at
    zeta = 0.7 for each two, a real one for an odd one."""
    w_h = 2 * math.pi * highpass_hz
    return list(np.roots([1.0, 1.4 * w_h, w_h ** 2])) * (n // 2) + [-w_h] * (n % 2)


def _fmt_root(r):
    r = complex(r)
    if abs(r.imag) < 1e-12:
        return f'{r.real:.4g}'
    return f'{r.real:.4g}{r.imag:+.4g}j'


def state_space_controller(amd_u, amd_w, vs_ss, alpha=2 * math.pi * 1000.0):
    """Continuous DS controller of the state-space approach (section 4.3), SISO or multi-axis.

    Parameters
    ----------
    amd_u, amd_w : control.StateSpace
        The AMD (eq. 4.14, or eq. 4.22 for several axes) from ``u`` and from ``w`` to
        ``force`` (same A and C).
    vs_ss : control.StateSpace
        The VS (eq. 4.15) from ``w`` to ``force``.
    alpha : float
        Bandwidth [rad/s] of the causal differentiator of eq. 4.18 (used when CB = 0), one per
        input w.

    Returns
    -------
    control.StateSpace, str
        Controller from ``w`` to ``u`` and which case applied ('eq. 4.16' or 'eq. 4.19').

    Notes
    -----
    Its realisation holds the AMD's zero dynamics and r = 2 eigenvalues at the origin, a
    multiple eigenvalue whose numerical zeros and poles scatter by ~1e-3 rad/s. For the design
    of a SISO controller `design_controller` therefore uses the equivalent transfer function:
    the internal AMD model, driven by this u, has y'' = y_VS'' + (C_bar E_bar - C E)(w_a' - w'),
    w_a' = alpha s/(s + alpha) w, so from rest

        H_uw = (H_Fw^VS - H_Fw - (C_bar E_bar - C E)/(s + alpha)) / H_Fu.

    In case (i) the same argument gives eq. 4.9 exactly, as the paper remarks.
    """
    A, B, C, E = amd_u.A, amd_u.B, amd_u.C, amd_w.B
    Ab, Eb, Cb = vs_ss.A, vs_ss.B, vs_ss.C
    n, nb, nw = A.shape[0], Ab.shape[0], E.shape[1]
    if _nonsingular(C @ B, C, B):
        G = np.linalg.inv(C @ B)                                      # eq. 4.16
        At = np.block([[A - B @ G @ C @ A, B @ G @ Cb @ Ab], [np.zeros((nb, n)), Ab]])
        Ft = G @ (Cb @ Eb - C @ E)
        Et = np.vstack([E + B @ Ft, Eb])
        Ct = np.hstack([-G @ C @ A, G @ Cb @ Ab])
        return control.ss(At, Et, Ct, Ft), 'eq. 4.16 (CB != 0)'
    if not _nonsingular(C @ A @ B, C, A @ B):
        raise ParameterError('amd', 'CB = CAB = 0', 'an AMD model with CB != 0 or CAB != 0 '
                             '(relative degree 1 or 2 from u to force)')
    G = np.linalg.inv(C @ A @ B)                                      # eq. 4.19
    D1 = Cb @ Eb - C @ E
    Ft = G @ ((Cb @ Ab @ Eb - C @ A @ E) + alpha * D1)
    At = np.block([[A - B @ G @ C @ A @ A, B @ G @ Cb @ Ab @ Ab, B @ G @ D1],
                   [np.zeros((nb, n)), Ab, np.zeros((nb, nw))],
                   [np.zeros((nw, n + nb)), -alpha * np.eye(nw)]])
    Et = np.vstack([E + B @ Ft, Eb, -alpha ** 2 * np.eye(nw)])
    Ct = np.hstack([-G @ C @ A @ A, G @ Cb @ Ab @ Ab, G @ D1])
    return control.ss(At, Et, Ct, Ft), 'eq. 4.19 (CB = 0, CAB != 0)'


def _nonsingular(product, left, right):
    """CB (or CAB) invertible, judged against the size of its factors."""
    scale = np.linalg.norm(left) * np.linalg.norm(right)
    return np.min(np.linalg.svd(np.atleast_2d(product), compute_uv=False)) > 1e-9 * scale


@dataclasses.dataclass
class ControllerDesign:
    """Result of `design_controller`.

    Attributes
    ----------
    continuous : control.TransferFunction or None
        The fixed continuous controller H_uw (w [m/s^2] -> u [m]), e.g. eq. 4.13; None for
        ``method='discrete'``, which has none.
    raw : control.TransferFunction
        H_uw before fix, e.g. eq. 4.11, 4.12.
    discrete : control.StateSpace
        The real-time controller at dt = 1/fs (Tustin of `continuous`, or designed in z),
        realised as a cascade of second-order sections (Tustin) or a parallel of partial
        fractions (designed in z).
    zpk : tuple
        Zeros, poles, gain of `continuous` in rad/s; of `discrete` in z for 'discrete'.
    fixes : list of str
        What fix did and why.
    """

    continuous: control.TransferFunction
    raw: control.TransferFunction
    discrete: control.StateSpace
    fixes: list
    method: str
    fs: float
    zpk: tuple
    raw_zpk: tuple
    amd: control.StateSpace
    vs: object
    case: str = ''

    def filter(self):
        """A fresh real-time filter block running `discrete`."""
        from .filter import DiscreteFilter
        return DiscreteFilter(self.discrete)

    def describe(self):
        """The controller as the paper prints it: polynomials, then zeros/poles/gain."""
        lines = [f'DS controller H_uw for {self.vs.name} (method {self.method!r}'
                 + (f', {self.case}' if self.case else '') + ')']
        lines.append('  before fix:  ' + _tf_text(self.raw))
        unit = 'z' if self.continuous is None else 'rad/s'
        if self.continuous is not None:
            lines.append('  fixed:       ' + _tf_text(self.continuous))
        z, p, k = self.zpk
        lines.append(f'  zeros [{unit}]: ' + (', '.join(_fmt_root(x) for x in z) or 'none'))
        lines.append(f'  poles [{unit}]: ' + ', '.join(_fmt_root(x) for x in p))
        lines.append(f'  gain: {k:.4g}   (H_uw in s^2 = m per m/s^2, the same in any units)')
        lines.append('  fixes: ' + ('; '.join(self.fixes) if self.fixes else 'none needed'))
        how = 'designed in z' if self.continuous is None else 'Tustin'
        lines.append(f'  discrete: {how} at 1/{self.fs:g} s, {self.discrete.nstates} states')
        return '\n'.join(lines)


def _poly_text(c):
    """A polynomial in s (coefficients highest power first) as the paper prints it."""
    c = np.asarray(c, dtype=float)
    n = len(c) - 1
    terms = []
    for i, a in enumerate(c):
        if a == 0.0:
            continue
        power = n - i
        s = '' if power == 0 else ('s' if power == 1 else f's^{power}')
        terms.append(f'{a:+.4g}' + (f' {s}' if s else ''))
    return ' '.join(terms) or '0'


def _tf_text(tf):
    return f'({_poly_text(tf.num[0][0])}) / ({_poly_text(tf.den[0][0])})'


def _mode_hz(poles):
    return max((abs(p) / (2 * math.pi) for p in poles if abs(complex(p).imag) > 0), default=0.0)


def _state_space_case(amd_u, amd_w, vs_ss):
    """Which case of section 4.3 applies; for eq. 4.19 also the mismatch C_bar E_bar - C E."""
    C, B, A = amd_u.C, amd_u.B, amd_u.A
    if _nonsingular(C @ B, C, B):
        return 'eq. 4.16 (CB != 0): identical to the transfer-function approach', None
    if not _nonsingular(C @ A @ B, C, A @ B):
        raise ParameterError('amd', 'CB = CAB = 0', 'an AMD model with CB != 0 or CAB != 0 '
                             '(relative degree 1 or 2 from u to force)')
    mismatch = float((vs_ss.C @ vs_ss.B)[0, 0] - (C @ amd_w.B)[0, 0])
    return 'eq. 4.19 (CB = 0, CAB != 0)', mismatch


def design_controller(amd, vs, fs=1024.0, fast_pole_hz=1000.0, highpass_hz=0.1, method='tf',
                      differentiator_hz=1000.0, cancel_tol=1e-4, delay_samples=0,
                      extra_order=4, loop=None, w_hold='zoh', integrators='residue'):
    """Design the DS controller H_uw for an AMD model and a virtual subsystem.

    Parameters
    ----------
    amd : control.StateSpace
        The AMD design model with inputs ``u``, ``w`` and output ``force`` (`amd_linear`).
    vs : VirtualSubsystem
    fs : float
        Sample rate of the real-time filter [Hz]; at least 8x the AMD's highest mode
        (the oil-column frequency).
    fast_pole_hz : float
        Fast pole for causality [Hz]; at least 5x the highest VS natural frequency.
    highpass_hz : float
        High-pass frequency replacing integrators [Hz].
    method : {'tf', 'ss', 'discrete'}
        Transfer-function approach (4.2.5), state-space approach (4.16/4.19), or model
        matching in z against the zero-order-hold AMD (`_design_in_z`).
    differentiator_hz : float
        alpha/2pi of the causal differentiator of eq. 4.18 (``method='ss'``).
    delay_samples : int
        ``method='discrete'``: samples between the controller's input and its command reaching
        the plant (0 in lockstep; 1 for a rig applying the command at the next tick).
    extra_order : int
        ``method='discrete'``: poles at z = 0 added to the controller (free FIR taps).
    loop : control.StateSpace, optional
        ``method='discrete'``: the sampled loop the controller runs in, discrete at 1/fs with
        inputs ``u``, ``w`` and output ``force`` (e.g. `ds_sim.amd.amd_sampled`, the
        simulator's); the target is then H_Fw^VS held like w. Default: the rig's, `amd` with
        its analog hydraulic loop, a hold on u and w acting continuously.
    w_hold : {'zoh', 'foh'}
        With `loop`: how w moves between its samples in it (`ds_sim.amd.amd_sampled`), held
        or linearly (a continuous w, as the laminar box's cap acceleration); the target
        H_Fw^VS is discretised the same way.
    integrators : {'residue', 'paper'}
        How `fix` high-passes the integrators of a VS whose mass differs from M_t or whose
        damping is not proportional: only their partial-fraction terms (default), or the whole
        controller as the paper does (eq. 4.21). ``method='discrete'`` fits the same target.

    Returns
    -------
    ControllerDesign
    """
    fs = check_positive('fs', fs)
    fast_pole_hz = check_positive('fast_pole_hz', fast_pole_hz)
    highpass_hz = check_positive('highpass_hz', highpass_hz)
    check_positive('differentiator_hz', differentiator_hz)
    if method not in ('tf', 'ss', 'discrete'):
        raise ParameterError('method', method, "'tf', 'ss' or 'discrete'")
    if w_hold not in ('zoh', 'foh'):
        raise ParameterError('w_hold', w_hold, "'zoh' or 'foh'")
    check_integrators(integrators)
    for name, value, high in (('delay_samples', delay_samples, 8),
                              ('extra_order', extra_order, 16)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or not 0 <= value <= high:
            raise ParameterError(name, value, f'an integer in [0, {high}]')
    for label in ('u', 'w'):
        if label not in amd.input_labels:
            raise ParameterError('amd', amd.input_labels, f"a model with input '{label}'")
    if 'force' not in amd.output_labels:
        raise ParameterError('amd', amd.output_labels, "a model with output 'force'")
    f_vs = float(np.max(vs.natural_frequencies()))
    if fast_pole_hz < 5 * f_vs:
        raise ParameterError('fast_pole_hz', fast_pole_hz,
                             f'>= 5x the highest VS frequency ({f_vs:.4g} Hz), i.e. '
                             f'>= {5 * f_vs:.4g} Hz')
    iy = amd.output_labels.index('force')
    amd_u = amd[iy, amd.input_labels.index('u')]
    amd_w = amd[iy, amd.input_labels.index('w')]
    f_amd = _mode_hz(np.linalg.eigvals(amd.A))
    if fs < 8 * f_amd:
        raise ParameterError('fs', fs, f'>= 8x the AMD oil-column frequency ({f_amd:.4g} Hz), '
                             f'i.e. >= {8 * f_amd:.4g} Hz')
    if np.max(np.linalg.eigvals(amd.A).real) >= 0:
        raise ParameterError('amd', 'unstable', 'a stable AMD model (check the gains)')
    vs_ss = vs.ss()
    zu, pu, ku = ss_to_zpk(amd_u)
    zw, pw, kw = ss_to_zpk(amd_w)
    zv, pv, kv = ss_to_zpk(vs_ss)
    if np.max(np.real(zu)) > 0:
        raise ParameterError('amd', _sorted(zu).tolist(),
                             'a minimum-phase H_Fu (no zeros in the right half plane)')
    d_amd, d_vs = np.real(np.poly(pu)), np.real(np.poly(pv))
    n_fw, n_vs = kw * np.real(np.poly(zw)), kv * np.real(np.poly(zv))
    num = _poly_sub(np.polymul(n_vs, d_amd), np.polymul(n_fw, d_vs))       # eq. 4.9
    poles = np.concatenate([pv, zu])
    case = ''
    if method == 'ss':
        case, mismatch = _state_space_case(amd_u, amd_w, vs_ss)
        if mismatch is not None:
            # eq. 4.19 in transfer-function form (derivation in `state_space_controller`):
            # H_uw = (H_VS - H_Fw - (C_bar E_bar - C E) / (s + alpha)) / H_Fu
            alpha = 2 * math.pi * differentiator_hz
            num = _poly_sub(np.polymul(num, [1.0, alpha]),
                            mismatch * np.polymul(d_vs, d_amd))
            poles = np.concatenate([poles, [-alpha]])
    z_raw, lead = _roots_with_origin(num)
    raw = (_sorted(z_raw), _sorted(poles), lead / ku)
    if method == 'discrete':
        T = 1.0 / fs
        if loop is None:
            g_u = control.c2d(amd_u, T, 'zoh')

            def residual(s, z):
                return response(vs_ss, s) - response(amd_w, s)
        else:
            if not loop.isdtime() or not math.isclose(loop.dt, T) or 'force' not in \
                    loop.output_labels or not {'u', 'w'} <= set(loop.input_labels):
                raise ParameterError('loop', loop, f"a discrete model at dt = 1/{fs:g} s with "
                                     "inputs 'u', 'w' and output 'force'")
            i_f = loop.output_labels.index('force')
            g_u = loop[i_f, loop.input_labels.index('u')]
            g_w = loop[i_f, loop.input_labels.index('w')]
            vs_held = control.c2d(vs_ss, T, w_hold)

            def residual(s, z):
                return response(vs_held, z) - response(g_w, z)
        discrete, zpk, fixes = _design_in_z(g_u, residual, amd_u, raw, vs_ss, fs,
                                           highpass_hz, delay_samples, extra_order, cancel_tol,
                                           matching_band(vs), integrators)
        if loop is not None:
            fixes.append('designed for the given sampled loop (w and the target H_Fw^VS '
                         + ('held' if w_hold == 'zoh' else 'moving linearly between samples')
                         + ')')
        return ControllerDesign(continuous=None, raw=zpk_to_tf(*raw), discrete=discrete,
                                fixes=fixes, method=method, fs=fs, zpk=zpk, raw_zpk=raw,
                                amd=amd, vs=vs,
                                case=f'designed in z, I/O delay {delay_samples} sample(s)')
    z, p, k, fixes = fix(*raw, fast_pole_hz=fast_pole_hz, highpass_hz=highpass_hz,
                         cancel_tol=cancel_tol, integrators=integrators)
    if len(p) and np.max(np.real(p)) >= 0:
        raise ParameterError('vs', vs.name, 'a VS whose designed controller is stable after fix '
                             f'(poles {[_fmt_root(x) for x in p if x.real >= 0]} rad/s remain)')
    if len(z) > len(p):
        raise ParameterError('vs', vs.name, 'a VS whose controller is causal after fix')
    discrete = _sos_ss(*scipy.signal.bilinear_zpk(z, p, k, fs), fs)
    return ControllerDesign(continuous=zpk_to_tf(z, p, k), raw=zpk_to_tf(*raw),
                            discrete=discrete, fixes=fixes, method=method, fs=fs,
                            zpk=(z, p, k), raw_zpk=raw, amd=amd, vs=vs, case=case)


def _design_in_z(g_u, residual, amd_u, raw, vs_ss, fs, highpass_hz, delay, extra_order,
                 cancel_tol, band, integrators, iterations=8):
    """H_uw(z) matching the VS in the sampled-data loop (``method='discrete'``).

    The loop at 1/fs = T: from the program command the AMD is `g_u` = P_u^zoh(z) (the AMD
    with its hydraulic loop, held over each sample), delayed by n = `delay` samples. The force
    is F = R + P_u^zoh(z) z^-n H(z) w with z = exp(jwT), where `residual(s, z)` is what the
    controller must add, R = H_Fw^VS - P_w (eq. 4.1, 4.9: the VS force minus the AMD's passive
    part, w acting continuously on the rig, held in the simulator), so the ideal controller is

        D(w) = (R - L) z^n / P_u^zoh(z)

    where L is the force `fix` gives up for the i integrators of the continuous design
    (eq. 4.21): with ``integrators='residue'`` L = H_Fu (P/s^i - P/HPden), their partial
    fractions P/s^i (`integrator_part`) against their high-passed form; with 'paper' L = (1 -
    HP^i) R, the whole controller high-passed. D is not rational in z; H = B(z)/A(z),
    written as partial fractions, approximates it with a fixed, stable denominator: the VS
    poles mapped exactly, exp(p T); the high-pass poles; the zeros of P_u^zoh strictly inside
    the unit circle with a positive real part (the images of continuous zeros below fs/4; the
    double zero at z = 1 of the force's s^2 is cancelled by R or becomes the high-pass poles);
    `extra_order` poles at z = 0. The sampling zeros of the hold (on the negative real axis,
    near z = -1 here, where an exact inverse would ring at Nyquist) are not inverted: the fit
    approximates their inverse where it matters, like a zero-phase-error tracking controller.
    The coefficients minimise the force error sum |P_u^zoh z^-n (H - D)|^2 on a grid to
    0.49 fs (linear least squares), reweighted (Lawson) towards the minimax error over the
    matching `band`.
    Returns the controller (a parallel of sections, `_partial_fraction_ss`), its (zeros, poles,
    gain) in z and notes.
    """
    T = 1.0 / fs
    zd = _sorted(g_u.zeros())
    kept = [x for x in zd if abs(x) < 1.0 - 1e-6 and x.real > 0.0]
    part = integrator_part(*_cancel(*raw[:2], cancel_tol)[:2], raw[2], _INTEGRATOR_W)
    hp = _highpass_poles(part.n, highpass_hz)
    poles = _sorted(list(np.exp(np.concatenate([np.linalg.eigvals(vs_ss.A), hp]) * T)) + kept
                    + [0.0] * extra_order)
    f_lo = min(0.05, 0.1 * band[0])
    f = np.geomspace(f_lo, 0.49 * fs, 4000)
    s = 2j * math.pi * f
    z = np.exp(s * T)
    G = response(g_u, z) * z ** -delay
    target = residual(s, z)                       # G D: the force the controller must add
    if hp and integrators == 'paper':
        target = target * np.prod([s / (s - p) for p in hp], axis=0)
    elif hp:
        terms = np.polyval(part.residues, s)
        target = target - response(amd_u, s) * terms * (
            s ** -part.n - 1.0 / np.polyval(np.real(np.poly(hp)), s))
    groups = _pole_groups(poles)
    basis = G[:, None] * _partial_fraction_basis(groups, z)
    in_band = (f >= band[0]) & (f <= band[1])
    weight = np.where(in_band, 1.0, 0.1)
    for _ in range(iterations):
        w = np.sqrt(weight)[:, None]
        M = np.vstack([(w * basis).real, (w * basis).imag])
        rhs = np.concatenate([(w[:, 0] * target).real, (w[:, 0] * target).imag])
        b = np.linalg.lstsq(M, rhs, rcond=None)[0]
        err = np.abs(basis @ b - target)
        weight = weight * err / err.max() + 1e-9
    notes = [f'designed in z at 1/{fs:g} s against the zero-order-hold AMD with an I/O delay of '
             f'{delay} sample(s): {len(kept)} zeros of P_u^zoh inverted, '
             f'{len(zd) - len(kept)} (sampling zeros, z = 1) not; the {len(b)} partial-fraction '
             'coefficients over the fixed poles fitted to the force error (least squares, '
             'minimax over the matching band)']
    if hp:
        how = ('the whole controller high-passed (fix: paper, eq. 4.21)'
               if integrators == 'paper' else
               'only their partial-fraction terms P(s)/s^i high-passed, P = '
               + _poly_text(part.residues) + ' (fix: residue)')
        notes.append(f'{part.n} integrator(s) of the continuous design, high-pass at '
                     f'{highpass_hz:g} Hz: {how}')
    sys = _partial_fraction_ss(groups, b, T)
    zeros, _, gain = ss_to_zpk(sys)
    return sys, (zeros, poles, gain), notes


def _pole_groups(poles, tol=1e-9):
    """[(pole, multiplicity)] of the distinct poles, one of each conjugate pair (Im > 0)."""
    groups = []
    for p in poles:
        if p.imag < 0:
            continue
        for i, (q, m) in enumerate(groups):
            if abs(p - q) <= tol * max(1.0, abs(q)):
                groups[i] = (q, m + 1)
                break
        else:
            groups.append((complex(p), 1))
    return groups


def _partial_fraction_basis(groups, z):
    """Columns of H(z) = D + sum of real partial fractions over the fixed poles at points z: 1,
    then 1/(z - p)^k for a real pole, (phi + conj phi) and j (phi - conj phi), phi =
    1/(z - p)^k, for a pair (k = 1 .. multiplicity). Far better conditioned for a fit than the
    monomials of B(z)/A(z), whose roots a high order would lose."""
    columns = [np.ones_like(z)]
    for p, m in groups:
        for k in range(1, m + 1):
            if p.imag == 0:
                columns.append((z - p.real) ** -k)
            else:
                phi, phi_c = (z - p) ** -k, (z - np.conj(p)) ** -k
                columns += [phi + phi_c, 1j * (phi - phi_c)]
    return np.column_stack(columns)


def _partial_fraction_ss(groups, coefficients, dt):
    """The state space of `_partial_fraction_basis` with these coefficients: a parallel of
    one low-order section per distinct pole or pair."""
    D, rest = coefficients[0], list(coefficients[1:])
    sections = [(0, 0, control.ss([], [], [], [[D]], dt))]       # the constant term first
    for p, m in groups:
        num = np.zeros(1)
        for k in range(1, m + 1):
            if p.imag == 0:
                term = rest.pop(0) * np.poly([p.real] * (m - k))
            else:
                r = rest.pop(0) + 1j * rest.pop(0)
                term = 2 * np.real(r * np.poly([p] * (m - k) + [np.conj(p)] * m))
            num = np.polyadd(num, term)
        den = np.real(np.poly([p.real] * m if p.imag == 0 else [p, np.conj(p)] * m))
        sections.append((0, 0, control.ss(control.tf(np.atleast_1d(num), den, dt))))
    return parallel_channels(sections, 1, 1, dt, inputs=['w'], outputs=['u'],
                             name='ds_controller')


def parallel_channels(sections, n_out, n_in, dt, **labels):
    """One model of SISO sections (i, j, system) in parallel: y_i = sum_j H_ij u_j (block
    diagonal states). `labels`: inputs, outputs, name for `control.ss`."""
    n = sum(sys.nstates for _, _, sys in sections)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, n_in)), np.zeros((n_out, n)), np.zeros(
        (n_out, n_in))
    k = 0
    for i, j, sys in sections:
        m = sys.nstates
        A[k:k + m, k:k + m], B[k:k + m, j], C[i, k:k + m] = sys.A, sys.B[:, 0], sys.C[0]
        D[i, j] += sys.D[0, 0]
        k += m
    return control.ss(A, B, C, D, dt, **labels)


def _sos_ss(zd, pd, kd, fs):
    """A discrete zpk at 1/fs, realised as a cascade of second-order sections."""
    sos = scipy.signal.zpk2sos(zd, pd, kd)
    sections = []
    for b0, b1, b2, _, a1, a2 in sos:
        if a2 == 0.0 and b2 == 0.0:          # first-order section
            num, den = [b0, b1], [1.0, a1]
        else:
            num, den = [b0, b1, b2], [1.0, a1, a2]
        sections.append(control.ss(control.tf(num, den, 1.0 / fs)))
    sys = sections[0]
    for sec in sections[1:]:
        sys = control.series(sys, sec)
    return control.ss(sys.A, sys.B, sys.C, sys.D, 1.0 / fs, inputs=['w'], outputs=['u'],
                      name='ds_controller')


def matching_band(vs, f_max=100.0):
    """The band [0.5 f_1, min(2 f_N, f_max)] in Hz over which matching is judged."""
    f = vs.natural_frequencies()
    return 0.5 * f[0], min(2.0 * f[-1], f_max)


def matching_error(design, band=None, sampled=False, plant=None, points=2000, delay_samples=0,
                   loop=None, w_hold='zoh'):
    """Normalised complex error e = max|F - V| / max|V| over `band` (Hz).

    F is the AMD plus controller from w to force, V is H_Fw^VS.

    Parameters
    ----------
    design : ControllerDesign
    band : (float, float), optional
        Default `matching_band` of the design's VS.
    sampled : bool
        False: continuous loop with the fixed continuous controller. True: the sampled-data
        loop at the design's fs, zero-order hold on the program command: F = H_Fw(jw) +
        H_Fu^zoh(e^{jwT}) H_uw^d(e^{jwT}), exact at the sampling instants.
    plant : control.StateSpace, optional
        The AMD the controller runs on (default: the design model), to open the model gap.
    delay_samples : int
        Sampled loop only: samples between the controller and the hold (F = H_Fw + H_Fu^zoh
        z^-n H_uw^d).
    loop : control.StateSpace, optional
        Sampled: a discrete loop at the design's fs with inputs ``u``, ``w`` and output
        ``force`` (`ds_sim.amd.amd_sampled`, plant_sim's) instead of `plant` held: F = P_w(z) +
        P_u(z) z^-n H_uw^d(z) against V discretised with `w_hold`, as w enters that loop.
    """
    if not sampled and (design.continuous is None or loop is not None):
        raise ParameterError('sampled', sampled, "True: a 'discrete' design or a sampled loop "
                             'has no continuous controller to judge')
    plant = design.amd if plant is None else plant
    lo, hi = matching_band(design.vs) if band is None else band
    f = np.geomspace(lo, hi, points)
    w = 2 * math.pi * f
    T = 1.0 / design.fs
    zz = np.exp(1j * w * T)
    if loop is not None:
        i_f = loop.output_labels.index('force')
        V = response(control.c2d(design.vs.ss(), T, w_hold), zz)
        Fw = response(loop[i_f, loop.input_labels.index('w')], zz)
        Fu = response(loop[i_f, loop.input_labels.index('u')], zz) \
            * response(design.discrete, zz) * zz ** -delay_samples
    else:
        iy = plant.output_labels.index('force')
        p_u = plant[iy, plant.input_labels.index('u')]
        V = response(design.vs.ss(), 1j * w)
        Fw = response(plant[iy, plant.input_labels.index('w')], 1j * w)
        if sampled:
            Fu = response(control.c2d(p_u, T, 'zoh'), zz) * response(design.discrete, zz) \
                * zz ** -delay_samples
        else:
            Fu = response(p_u, 1j * w) * response(design.continuous, 1j * w)
    F = Fw + Fu
    return float(np.max(np.abs(F - V)) / np.max(np.abs(V)))
