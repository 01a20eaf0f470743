"""Nonlinear AMD: servovalve, actuator chambers, friction and end stops (dissertation 3.2.2.1).

The hydraulic actuator of eq. 3.4 -- chamber pressures P_1, P_2 fed by a four-port servovalve
through the orifice flow of eq. 3.5-3.6 -- with the first-order servovalve of section 3.2.2.4,
the +-10 V valve-command limit, Coulomb friction (section 3.5.1) and stiff, damped stops at the
end of the dynamic stroke. The valve coefficient K_V, the bulk modulus kappa and the leakage K_l
are not taken from catalogues: they are derived from the identified linear parameters
(``oil_column_frequency``, ``oil_column_damping``, ``flow_gain`` of `AMDParams`) so that the
linearisation at mid-stroke is eq. 3.10 exactly (`hydraulic_coefficients`; derivation in
``docs/nonlinear_amd.md``).

The hydraulics are separated from the mechanics. The mechanics is any linear system

    M q'' + C q' + K q = b F_act + g w,        x = e_stroke . q                  (cf. eq. 3.15a)

driven by the actuator force F_act = A_p (P_1 - P_2) - F_friction(x') + F_stop(x, x') acting
along the stroke x. The default `Mechanics.rigid_base` is the AMD on a rigid, moving base
(n = 1, q = x relative to the base, M = [M_t], C = K = 0, b = [1], g = [-M_t]), which is
eq. 3.3 with the base acceleration w of eq. 3.10.

`AMDNonlinear` is a sample-by-sample block: inputs ``valve_command`` [V] and ``w`` [m/s^2] held
over one sample (zero-order hold), fixed-step RK4 over `substeps` sub-steps, outputs ``lvdt``
[m], ``delta_p`` [Pa], ``amd_accel`` [m/s^2] (total proof-mass acceleration) and ``force`` [N]
(force on the base, -A_p delta_p, positive along +x), as in `ds_sim.amd`.
"""
import dataclasses
import math

import numpy as np

from .amd import AMDParams
from .kernels import AMD_CONSTANTS, amd_derivative, amd_springs, amd_substeps
from .params import ParameterError, check_finite, check_nonnegative, check_positive
from .soil import MasingSprings

__all__ = ['AMDNonlinear', 'Mechanics', 'HydraulicCoefficients', 'hydraulic_coefficients',
           'orifice_opening', 'port_flow']

# The fixed-step RK4 is stable for h*|lambda| below about 2.78 (real axis) and 2.83 (imaginary
# axis); construction is refused above this bound on the fastest mode.
_RK4_LIMIT = 2.5


# --------------------------------------------------------------------------------------------
# Valve flow: eq. 3.6a with a smooth orifice-opening function
# --------------------------------------------------------------------------------------------

def orifice_opening(u, underlap, full_opening, saturation_order=6):
    """Normalised port opening a_o(u) of eq. 3.6a, the realistic shape of Fig. 3.4b.

    ::

        sigma(u) = u / (1 + (u/U)^n)^(1/n)                 smooth spool-stroke limit at U
        a_o(u)   = (sigma + sqrt(sigma^2 + 4 c^2)) / (2 N),  N = (U + sqrt(U^2 + 4 c^2)) / 2

    with c the `underlap`, U the `full_opening` and n the `saturation_order`. The port is open
    by a_o(0) = c/N at the closed position (null leakage, as a sharp port displaced by c),
    opens along a smooth ramp of slope 1/(2N) at u = 0 that tends to 1/N once |u| >> c, and
    saturates gradually to 1 at |u| >> U. It is smooth at u = 0, positive everywhere, and the
    two ports fed by +u and -u satisfy a_o(u) - a_o(-u) = sigma(u)/N exactly, so the net flow
    at balanced pressures is linear in the spool position up to the stroke limit.

    Parameters
    ----------
    u : float or array_like
        Spool position in command volts.
    underlap : float
        c [V], >= 0.
    full_opening : float
        U [V], > 0; ``AMDParams.valve_saturation`` by default in `AMDNonlinear`.
    saturation_order : int
        n, even, >= 2; the larger, the sharper the stroke limit (sigma(U) = 2^(-1/n) U).

    Returns
    -------
    float or numpy.ndarray
    """
    u = np.asarray(u, dtype=float)
    sigma = u / (1.0 + (u / full_opening) ** saturation_order) ** (1.0 / saturation_order)
    norm = 0.5 * (full_opening + math.sqrt(full_opening ** 2 + 4.0 * underlap ** 2))
    out = (sigma + np.sqrt(sigma ** 2 + 4.0 * underlap ** 2)) / (2.0 * norm)
    return float(out) if out.ndim == 0 else out


def port_flow(dp, opening, valve_coefficient, transition_pressure):
    """Port flow Q = K_V a_o r(dP) [m^3/s], eq. 3.6a with the root regularised at dP = 0.

    ``r(dP) = dP / (dP^2 + p_t^2)^(1/4)`` equals sgn(dP) sqrt(|dP|) for |dP| >> p_t (relative
    error (p_t/dP)^2/4) and is linear, slope 1/sqrt(p_t), through dP = 0: the laminar regime of
    a nearly closed orifice, and a finite flow-pressure gradient for the fixed-step integrator.
    """
    dp = np.asarray(dp, dtype=float)
    out = valve_coefficient * opening * dp / (dp * dp + transition_pressure ** 2) ** 0.25
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------------------------
# Hydraulic coefficients from the identified linear parameters (eq. 3.9, 3.11)
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class HydraulicCoefficients:
    """Coefficients of the nonlinear hydraulics, SI units (see `hydraulic_coefficients`)."""

    bulk_modulus: float          # kappa [Pa]
    valve_coefficient: float     # K_V [m^3/s/sqrt(Pa)]
    leakage: float               # K_l [m^3/s/Pa]
    underlap: float              # c [V]
    full_opening: float          # U [V]
    saturation_order: int        # n [-]
    transition_pressure: float   # p_t [Pa]
    dead_volume: float           # V_d [m^3], added to each chamber
    min_volume: float            # V_min [m^3], floor of each chamber volume
    mid_volume: float            # V_0 = A_p x_m + V_d [m^3]
    port_drop: float             # dP_0 = (P_S - P_R)/2 [Pa], each port at mid-stroke
    d1q: float                   # D_1 Q(dP_0, 0) [m^3/s/Pa], valve null leakage gradient
    d2q: float                   # D_2 Q(dP_0, 0) [m^3/s/V], valve flow gain per port
    max_underlap: float          # largest c with K_l >= 0 [V]

    @property
    def opening_scale(self):
        """N = (U + sqrt(U^2 + 4 c^2))/2 [V], the normalisation of `orifice_opening`."""
        return 0.5 * (self.full_opening + math.sqrt(self.full_opening ** 2 +
                                                    4.0 * self.underlap ** 2))

    @property
    def opening_at_null(self):
        """a_o(0) = c/N [-]."""
        return self.underlap / self.opening_scale

    @property
    def opening_slope(self):
        """a_o'(0) = 1/(2N) [1/V]."""
        return 0.5 / self.opening_scale

    @property
    def null_leakage(self):
        """Flow through one port at mid-stroke, K_V a_o(0) r(dP_0) [m^3/s]."""
        return port_flow(self.port_drop, self.opening_at_null, self.valve_coefficient,
                         self.transition_pressure)


def hydraulic_coefficients(params, underlap=0.1, full_opening=None, saturation_order=6,
                           transition_pressure=3.0e5, dead_volume=0.0, min_volume=None):
    """kappa, K_V and K_l that make the mid-stroke linearisation equal eq. 3.10.

    Linearising eq. 3.4 at x = 0, P_1 = P_2 = (P_S + P_R)/2, u = 0 with chamber volumes
    V_0 = A_p x_m + V_d gives, for the pressure difference,

        dP' = -(2 kappa A_p / V_0) x' - (2 kappa / V_0)(K_l + D_1Q) dP + (4 kappa / V_0) D_2Q u

    and matching eq. 3.10 term by term (eq. 3.9, 3.11 with A_p x_m -> V_0):

        kappa     = omega_oil^2 M_t V_0 / (2 A_p^2)                       (eq. 3.9)
        D_2Q      = d V_0 / (4 kappa),  K_V = D_2Q / (a_o'(0) r(dP_0))       (eq. 3.11)
        K_l + D_1Q = zeta_oil omega_oil V_0 / kappa,  D_1Q = K_V a_o(0) r'(dP_0)      (eq. 3.9)

    with dP_0 = (P_S - P_R)/2 the drop across each port. With V_d = 0, kappa is
    ``params.bulk_modulus``.

    Parameters
    ----------
    params : AMDParams
    underlap : float
        c [V], the null opening of the orifice-opening function (`orifice_opening`).
    full_opening : float, optional
        U [V]; default ``params.valve_saturation``.
    saturation_order : int
        n of `orifice_opening`.
    transition_pressure : float
        p_t [Pa] of `port_flow`.
    dead_volume : float
        V_d [m^3] added to each chamber (hoses, manifold, end caps); kappa is raised by
        (1 + V_d/(A_p x_m)) so that omega_oil is kept.
    min_volume : float, optional
        V_min [m^3], the floor of each chamber volume; default 0.2 A_p x_m.

    Returns
    -------
    HydraulicCoefficients

    Raises
    ------
    ParameterError
        If the valve null leakage D_1Q alone damps the oil column more than
        ``oil_column_damping`` (K_l would be negative): the message names ``underlap`` and
        the largest admissible value.
    """
    if not isinstance(params, AMDParams):
        raise ParameterError('params', type(params).__name__, 'an AMDParams instance')
    underlap = check_nonnegative('underlap', underlap)
    full_opening = check_positive('full_opening', params.valve_saturation if full_opening is None
                                  else full_opening)
    if isinstance(saturation_order, bool) or not isinstance(saturation_order, (int, np.integer)) \
            or saturation_order < 2 or saturation_order % 2:
        raise ParameterError('saturation_order', saturation_order, 'an even integer >= 2')
    p_t = check_positive('transition_pressure', transition_pressure)
    dead_volume = check_nonnegative('dead_volume', dead_volume)
    Ap, xm, M = params.piston_area, params.mid_stroke, params.proof_mass
    swept = Ap * xm
    V0 = swept + dead_volume
    if min_volume is None:
        min_volume = 0.2 * swept
    min_volume = check_positive('min_volume', min_volume)
    if min_volume >= V0:
        raise ParameterError('min_volume', min_volume,
                             f'< the mid-stroke chamber volume A_p x_m + V_d = {V0:.6g} m^3')

    w, zeta, d = params.omega_oil, params.oil_column_damping, params.flow_gain
    kappa = w ** 2 * M * V0 / (2.0 * Ap ** 2)
    dp0 = 0.5 * (params.supply_pressure - params.return_pressure)
    root = dp0 / (dp0 ** 2 + p_t ** 2) ** 0.25                                # r(dP_0)
    droot = (0.5 * dp0 ** 2 + p_t ** 2) * (dp0 ** 2 + p_t ** 2) ** -1.25       # r'(dP_0)
    norm = 0.5 * (full_opening + math.sqrt(full_opening ** 2 + 4.0 * underlap ** 2))
    a0, da0 = underlap / norm, 0.5 / norm                                     # a_o(0), a_o'(0)

    d2q = d * V0 / (4.0 * kappa)
    kv = d2q / (da0 * root)
    d1q = kv * a0 * droot                      # = 2 c D_2Q r'(dP_0) / r(dP_0), linear in c
    total = zeta * w * V0 / kappa              # K_l + D_1Q
    max_underlap = total * root / (2.0 * d2q * droot)
    if d1q > total:
        raise ParameterError(
            'underlap', underlap,
            f'<= {max_underlap:.4g} V: above it the valve null leakage D_1Q = {d1q:.4g} '
            f'm^3/s/Pa alone damps the oil column more than oil_column_damping = {zeta} '
            f'(K_l + D_1Q = {total:.4g} m^3/s/Pa), so K_l would be negative')
    return HydraulicCoefficients(
        bulk_modulus=kappa, valve_coefficient=kv, leakage=total - d1q, underlap=underlap,
        full_opening=full_opening, saturation_order=int(saturation_order),
        transition_pressure=p_t, dead_volume=dead_volume, min_volume=min_volume, mid_volume=V0,
        port_drop=dp0, d1q=d1q, d2q=d2q, max_underlap=max_underlap)


# --------------------------------------------------------------------------------------------
# Mechanics
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True, eq=False)
class Mechanics:
    """Linear mechanics driven by the actuator: M q'' + C q' + K q = b F_act + g w.

    Parameters
    ----------
    M, C, K : array_like, (n, n)
        Mass, damping, stiffness in generalised coordinates q (SI). M must be invertible.
    b : array_like, (n,)
        Maps the actuator force F_act [N] to generalised forces.
    g : array_like, (n,)
        Maps the base acceleration w [m/s^2] to generalised forces (-M times the rigid-body
        influence vector, e.g. ``-M e_2`` in eq. 3.15a).
    e_stroke : int or array_like, (n,)
        Actuator stroke x = e_stroke . q (an index selects one coordinate).
    accel_row : array_like, (n,), optional
        Total proof-mass acceleration = accel_row . q'' + accel_w w. Default e_stroke, right
        when the AMD base moves with the ground (the rigid base).
    accel_w : float
        See `accel_row`; default 1.
    output_names : tuple of str
        Extra outputs y = output_matrix [q; q'; q''] + output_w w, appended to the AMD outputs.
    output_matrix : array_like, (k, 3n), optional
    output_w : array_like, (k,), optional
    coordinate_names : tuple of str, optional
        Names of q (default ``q1``, ``q2``, ...; ``x`` for the rigid base).
    hysteretic : tuple (R, k, x_r), optional
        Hysteretic springs (`ds_sim.soil.MasingSprings`, hyperbolic backbone) acting besides
        K: deformations d = R q (R of shape (m, n)), initial stiffnesses k (m,) and reference
        displacements x_r (m,); they add the generalised force -R^T f(d) (the amplitude-
        dependent PS bearings, `ds_sim.amd_ps.bearing_springs`).

    Attributes
    ----------
    n : int
        Number of coordinates.
    stroke_mass : float
        m_x = 1/(e_stroke . M^-1 b) [kg], the mass the actuator accelerates along its stroke
        (M_t for the rigid base); it scales the end-stop damping.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    b: np.ndarray
    g: np.ndarray
    e_stroke: object = 0
    accel_row: np.ndarray = None
    accel_w: float = 1.0
    output_names: tuple = ()
    output_matrix: np.ndarray = None
    output_w: np.ndarray = None
    coordinate_names: tuple = None
    hysteretic: tuple = None

    def __post_init__(self):
        M = _matrix('M', self.M)
        n = M.shape[0]
        C, K = _matrix('C', self.C, n), _matrix('K', self.K, n)
        if abs(np.linalg.det(M)) == 0.0 or np.linalg.cond(M) > 1e12:
            raise ParameterError('M', M.tolist(), 'an invertible mass matrix')
        b, g = _vector('b', self.b, n), _vector('g', self.g, n)
        e = self.e_stroke
        if isinstance(e, (int, np.integer)) and not isinstance(e, bool):
            if not 0 <= e < n:
                raise ParameterError('e_stroke', e, f'an index in [0, {n - 1}] or an {n}-vector')
            e = np.eye(n)[e]
        e = _vector('e_stroke', e, n)
        if not np.any(e):
            raise ParameterError('e_stroke', e.tolist(), 'a nonzero vector')
        accel_row = e.copy() if self.accel_row is None else _vector('accel_row',
                                                                    self.accel_row, n)
        accel_w = check_finite('accel_w', self.accel_w)
        names = tuple(self.output_names)
        k = len(names)
        if not k and (self.output_matrix is not None or self.output_w is not None):
            raise ParameterError('output_names', names, 'one name per row of output_matrix')
        if k:
            Cy = np.asarray(self.output_matrix, dtype=float) if self.output_matrix is not None \
                else None
            if Cy is None or Cy.shape != (k, 3 * n) or not np.all(np.isfinite(Cy)):
                raise ParameterError('output_matrix', None if Cy is None else Cy.shape,
                                     f'a finite ({k}, {3 * n}) matrix acting on [q; dq; ddq]')
            Dy = np.zeros(k) if self.output_w is None else _vector('output_w', self.output_w, k)
        else:
            Cy, Dy = np.zeros((0, 3 * n)), np.zeros(0)
        coords = self.coordinate_names
        coords = tuple(f'q{i + 1}' for i in range(n)) if coords is None else tuple(coords)
        if len(coords) != n:
            raise ParameterError('coordinate_names', coords, f'{n} names')
        if self.hysteretic is not None:
            try:
                R, k, x_r = self.hysteretic
                R = np.atleast_2d(np.asarray(R, dtype=float))
                k, x_r = (np.asarray(v, dtype=float).reshape(-1) for v in (k, x_r))
            except (TypeError, ValueError):
                raise ParameterError('hysteretic', self.hysteretic,
                                     '(R, k, x_r): rows (m, n), stiffnesses (m,), reference '
                                     'displacements (m,)') from None
            m = R.shape[0]
            if R.shape != (m, n) or k.shape != (m,) or x_r.shape != (m,) \
                    or not np.all(np.isfinite(R)) or not np.all(k > 0) or not np.all(x_r > 0):
                raise ParameterError('hysteretic', (R.shape, k.shape, x_r.shape),
                                     f'R finite of shape (m, {n}), k and x_r of shape (m,) > 0')
            object.__setattr__(self, 'hysteretic', (R, k, x_r))
        for name, value in (('M', M), ('C', C), ('K', K), ('b', b), ('g', g), ('e_stroke', e),
                            ('accel_row', accel_row), ('accel_w', accel_w),
                            ('output_names', names), ('output_matrix', Cy), ('output_w', Dy),
                            ('coordinate_names', coords)):
            object.__setattr__(self, name, value)
        minv = np.linalg.inv(M)
        inertance = float(e @ minv @ b)          # stroke acceleration per unit actuator force
        if inertance <= 0.0:
            raise ParameterError('b', b.tolist(), 'such that e_stroke . M^-1 b > 0 (the actuator '
                                 'force must accelerate the stroke along +x)')
        object.__setattr__(self, 'stroke_mass', 1.0 / inertance)

    @property
    def n(self):
        """Number of generalised coordinates."""
        return self.M.shape[0]

    @classmethod
    def rigid_base(cls, proof_mass):
        """The AMD on a rigid base: q = x, M = [M_t], C = K = 0, b = [1], g = [-M_t] (eq. 3.10)."""
        m = check_positive('proof_mass', proof_mass)
        return cls(M=[[m]], C=[[0.0]], K=[[0.0]], b=[1.0], g=[-m], e_stroke=0,
                   coordinate_names=('x',))


def _matrix(name, value, n=None):
    a = np.atleast_2d(np.asarray(value, dtype=float))
    if a.ndim != 2 or a.shape[0] != a.shape[1] or (n is not None and a.shape[0] != n) \
            or not np.all(np.isfinite(a)):
        size = 'n' if n is None else n
        raise ParameterError(name, np.shape(value), f'a finite ({size}, {size}) matrix')
    return a


def _vector(name, value, n):
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ParameterError(name, np.shape(value), f'a finite {n}-vector')
    return a


# --------------------------------------------------------------------------------------------
# The nonlinear AMD block
# --------------------------------------------------------------------------------------------

class AMDNonlinear:
    """Nonlinear AMD, sample by sample: eq. 3.4 with servovalve, friction and end stops.

    State ``[q (n), q' (n), P_1, P_2, spool]`` (for the rigid base ``x, v, p1, p2, spool``)::

        V_1 = max(V_d + A_p (x_m + x), V_min),   V_2 = max(V_d + A_p (x_m - x), V_min)
        P_1' = kappa/V_1 (Q(P_S - P_1, s) - Q(P_1 - P_R, -s) - K_l (P_1 - P_2) - A_p x')   (3.4)
        P_2' = kappa/V_2 (Q(P_S - P_2, -s) - Q(P_2 - P_R, s) + K_l (P_1 - P_2) + A_p x')
        s'   = alpha_s (sat(u_v) - s)                                           (section 3.2.2.4)
        M q'' + C q' + K q = b F_act + g w
        F_act = A_p (P_1 - P_2) - F_c tanh(x'/v_eps) + F_stop(x, x')

    with Q of eq. 3.6a (`port_flow`, `orifice_opening`), x = e_stroke . q, and the coefficients
    of `hydraulic_coefficients`. The stops engage at |x| > x_stop (default x_m, the end of the
    dynamic stroke): F_stop = -sgn(x) max(0, k_s p + c_s p'), p = |x| - x_stop, a spring-damper
    that pushes but never pulls, c_s = 2 zeta_s sqrt(k_s m_x) with m_x the mass seen by the
    stroke (M_t for the rigid base).

    Parameters
    ----------
    params : AMDParams
    fs : float
        Sample rate [Hz].
    substeps : int
        RK4 sub-steps per sample (>= 1). Refused if the step is too long for the fastest mode.
    mechanics : Mechanics, optional
        Default ``Mechanics.rigid_base(params.proof_mass)``.
    friction : bool
        Include the Coulomb friction ``params.friction_force``.
    underlap, full_opening, saturation_order, transition_pressure, dead_volume, min_volume
        Valve and chamber shape, see `hydraulic_coefficients`.
    friction_velocity : float
        v_eps [m/s] of the tanh regularisation; |F| is 76 % of F_c at v_eps, 99.9 % at 4 v_eps.
    stop_position : float, optional
        x_stop [m], default ``params.mid_stroke``.
    stop_stiffness : float
        k_s [N/m].
    stop_damping : float
        zeta_s [-].

    Attributes
    ----------
    coefficients : HydraulicCoefficients
    time : float
        Time of the current sample [s].
    saturated : int
        Samples whose valve command was clipped at +-``params.valve_saturation``.
    """

    input_names = ('valve_command', 'w')
    output_names = ('lvdt', 'delta_p', 'amd_accel', 'force')

    def __init__(self, params, fs=1024.0, substeps=8, mechanics=None, friction=True, *,
                 underlap=0.1, full_opening=None, saturation_order=6, transition_pressure=3.0e5,
                 dead_volume=0.0, min_volume=None, friction_velocity=1.0e-3, stop_position=None,
                 stop_stiffness=2.0e9, stop_damping=0.5):
        if not isinstance(params, AMDParams):
            raise ParameterError('params', type(params).__name__, 'an AMDParams instance')
        check_nonnegative('friction_force', params.friction_force)
        self.params = params
        self.fs = check_positive('fs', fs)
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) \
                or substeps < 1:
            raise ParameterError('substeps', substeps, 'an integer >= 1')
        self.substeps = int(substeps)
        if mechanics is None:
            mechanics = Mechanics.rigid_base(params.proof_mass)
        if not isinstance(mechanics, Mechanics):
            raise ParameterError('mechanics', type(mechanics).__name__, 'a Mechanics instance')
        self.mechanics = mechanics
        if not isinstance(friction, (bool, np.bool_)):
            raise ParameterError('friction', friction, 'True or False')
        self.friction = bool(friction)
        self.friction_velocity = check_positive('friction_velocity', friction_velocity)
        self.stop_position = check_positive(
            'stop_position', params.mid_stroke if stop_position is None else stop_position)
        self.stop_stiffness = check_positive('stop_stiffness', stop_stiffness)
        self.stop_damping = check_nonnegative('stop_damping', stop_damping)
        self.coefficients = hc = hydraulic_coefficients(
            params, underlap, full_opening, saturation_order, transition_pressure, dead_volume,
            min_volume)
        x_empty = params.mid_stroke + hc.dead_volume / params.piston_area
        if self.stop_position > x_empty:
            raise ParameterError('stop_position', self.stop_position,
                                 f'<= x_m + V_d/A_p = {x_empty:.6g} m, where a chamber of eq. 3.2 '
                                 'would be empty')
        n = mechanics.n
        self.n = n
        self.state_names = (mechanics.coordinate_names +
                            tuple(name + '_dot' if name != 'x' else 'v'
                                  for name in mechanics.coordinate_names) +
                            ('p1', 'p2', 'spool'))
        self.output_names = AMDNonlinear.output_names + mechanics.output_names
        self._h = 1.0 / (self.fs * self.substeps)
        self._stop_c = 2.0 * self.stop_damping * math.sqrt(self.stop_stiffness *
                                                           mechanics.stroke_mass)
        minv = np.linalg.inv(mechanics.M)
        self._minv_b, self._minv_g = minv @ mechanics.b, minv @ mechanics.g
        self._minv_c, self._minv_k = minv @ mechanics.C, minv @ mechanics.K
        # over each sub-step the hysteretic springs' force is linearised about its start:
        # f_0 + k_t (d - d_0), k_t the chord stiffness of the sub-step before (none: m = 0)
        R, k, x_r = mechanics.hysteretic or (np.zeros((0, n)), np.zeros(0), np.zeros(0))
        self._spring_r, self._spring_k, self._spring_ref = (np.ascontiguousarray(v, dtype=float)
                                                            for v in (R, k, x_r))
        self._minv_rt = minv @ R.T
        self._spring_force, self._spring_d = np.zeros(len(k)), np.zeros(len(k))
        self._spring_kt = np.array(k, dtype=float)
        self._check_step()
        self._hydraulics, self._first_order, self._output_map = self._kernel_constants()
        self.reset()

    # -- public API ---------------------------------------------------------------------------

    def equilibrium(self):
        """Mid-stroke equilibrium: q = 0, q' = 0, P_1 = P_2 = (P_S + P_R)/2, spool = 0."""
        z = np.zeros(2 * self.n + 3)
        z[2 * self.n] = z[2 * self.n + 1] = 0.5 * (self.params.supply_pressure +
                                                   self.params.return_pressure)
        return z

    def reset(self, state=None):
        """Return to the mid-stroke equilibrium (or `state`); time 0; outputs at t = 0.

        Returns
        -------
        numpy.ndarray
            Outputs with zero inputs, ordered as `output_names`.
        """
        z = self.equilibrium() if state is None else self._check_state(state)
        self._springs = MasingSprings(len(self._spring_force))
        self._spring_kt[:] = self._spring_k
        masing = self._springs
        springs = (self._minv_rt, self._spring_r, self._spring_force, self._spring_kt,
                   self._spring_d, self._spring_k, self._spring_ref, masing.state,
                   masing.reversals, masing.memory)
        # `ds_sim.kernels.amd_substeps`' arguments after (z, uc, w, h, steps); the springs'
        # arrays are this block's, which the kernels change in place
        self._kernel = (self._hydraulics, self._first_order, springs, MasingSprings.MEMORY,
                        self._output_map)
        amd_springs(z, springs, MasingSprings.MEMORY, True)
        self._z = np.array(z, dtype=float)
        self.time = 0.0
        self.saturated = 0
        return self.outputs(z, (0.0, 0.0))

    @property
    def state(self):
        """Copy of the current state vector."""
        return self._z.copy()

    def step(self, inputs):
        """Advance one sample: inputs held (ZOH), RK4 over `substeps`; outputs at the new sample.

        Parameters
        ----------
        inputs : sequence of 2 floats
            (valve_command [V], w [m/s^2]). The valve command is clipped at
            +-``params.valve_saturation``.

        Returns
        -------
        numpy.ndarray
            Outputs at t + 1/fs, ordered as `output_names`.
        """
        uc, w = self._check_inputs(inputs)
        self.time += 1.0 / self.fs
        z, y = self._z.copy(), np.empty(len(self.output_names))
        if not amd_substeps(z, uc, w, self._h, self.substeps, *self._kernel, y):
            self._diverged()
        self._z = z
        return y

    def derivatives(self, state, inputs):
        """Right-hand side of the state equation (eq. 3.4 with mechanics, valve, friction, stops).

        Parameters
        ----------
        state : array_like, (2n + 3,)
        inputs : sequence of 2 floats
            (valve_command [V], w [m/s^2]); the valve command is clipped as in `step`.

        Returns
        -------
        numpy.ndarray, (2n + 3,)
        """
        z = self._check_state(state)
        uc, w = self._check_inputs(inputs, count=False)
        out = np.empty(z.size)
        amd_derivative(z, uc, w, *self._kernel[:3], out)
        return out

    def outputs(self, state, inputs):
        """Outputs (`output_names`) for a state and inputs (inputs enter amd_accel only)."""
        z = self._check_state(state)
        uc, w = self._check_inputs(inputs, count=False)
        y = np.empty(len(self.output_names))
        amd_substeps(z.copy(), uc, w, self._h, 0, *self._kernel, y)
        return y

    def seal_friction(self, state=None):
        """The part of the friction inside the actuator (``params.seal_friction``, between the
        piston and the load cells, section 3.5.1) at the current state (or `state`): the
        load cells read A_p dP less this [N]. 0 with friction off."""
        p = self.params
        if not (self.friction and p.seal_friction):
            return 0.0
        z = self.state if state is None else self._check_state(state)
        rate = float(self.mechanics.e_stroke @ z[self.n:2 * self.n])
        return p.seal_friction * math.tanh(rate / self.friction_velocity)

    @property
    def bearing_dissipated(self):
        """Energy the hysteretic springs have dissipated so far [J] (the area of their closed
        loops, `ds_sim.soil.MasingSprings.dissipated`); 0 without them."""
        return float(np.sum(self._springs.dissipated))

    # -- internals ----------------------------------------------------------------------------

    def _check_inputs(self, inputs, count=True):
        try:
            uc, w = inputs
            uc, w = float(uc), float(w)
        except (TypeError, ValueError):
            raise ParameterError('inputs', inputs, 'a pair of numbers (valve_command [V], '
                                 'w [m/s^2])') from None
        if not math.isfinite(uc):
            raise ParameterError('valve_command', uc, 'a finite number [V]')
        if not math.isfinite(w):
            raise ParameterError('w', w, 'a finite number [m/s^2]')
        limit = self.params.valve_saturation
        if uc > limit or uc < -limit:
            uc = limit if uc > 0.0 else -limit
            if count:
                self.saturated += 1
        return uc, w

    def _check_state(self, state):
        z = np.asarray(state, dtype=float).reshape(-1)
        if z.shape != (2 * self.n + 3,) or not np.all(np.isfinite(z)):
            raise ParameterError('state', np.shape(state),
                                 f'a finite vector of {2 * self.n + 3} values {self.state_names}')
        return z

    def _diverged(self):
        raise FloatingPointError(
            f'AMDNonlinear state is no longer finite at t = {self.time:.6g} s; the integration '
            f'step 1/(fs*substeps) = {self._h:.3g} s is too long for the model as driven')

    def _check_step(self):
        """Refuse a sub-step too long for the fastest mode of the model (RK4 stability)."""
        p, hc, mech = self.params, self.coefficients, self.mechanics
        Ap = p.piston_area
        # chamber pressure relaxation through fully open ports, smallest volume
        a_sum = math.sqrt(hc.full_opening ** 2 + 4 * hc.underlap ** 2) / hc.opening_scale
        lam_p = hc.bulk_modulus / hc.min_volume * (
            hc.valve_coefficient * a_sum / math.sqrt(hc.transition_pressure) + 2 * hc.leakage)
        # stroke on the stop, oil springs and friction slope
        m = mech.stroke_mass
        k = self.stop_stiffness + 2 * hc.bulk_modulus * Ap ** 2 / hc.min_volume
        c = self._stop_c + (p.friction_force / self.friction_velocity if self.friction else 0.0)
        lam_x = math.sqrt(k / m) + c / m
        # the mechanics itself
        n = self.n
        minv_k = self._minv_k
        if mech.hysteretic is not None:              # the springs at their initial stiffness
            R, k, _ = mech.hysteretic
            minv_k = minv_k + self._minv_rt @ (k[:, None] * R)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-minv_k, -self._minv_c]])
        lam_m = float(np.max(np.abs(np.linalg.eigvals(A))))
        lam = max(lam_p, lam_x, lam_m, p.alpha_s)
        if lam * self._h > _RK4_LIMIT:
            need = math.ceil(lam / (_RK4_LIMIT * self.fs))
            raise ParameterError(
                'substeps', self.substeps,
                f'>= {need} at fs = {self.fs} Hz: the fastest mode of the model, |lambda| = '
                f'{lam:.4g} rad/s, needs |lambda| h <= {_RK4_LIMIT} for the fixed-step RK4')

    def _kernel_constants(self):
        """The kernels' constant arguments (`ds_sim.kernels`): hyd, mech and outputs."""
        p, hc, mech, n = self.params, self.coefficients, self.mechanics, self.n
        hyd = dict(
            piston_area=p.piston_area, bulk_modulus=hc.bulk_modulus, leakage=hc.leakage,
            mid_volume=hc.mid_volume, min_volume=hc.min_volume,
            supply_pressure=p.supply_pressure, return_pressure=p.return_pressure,
            transition_pressure_squared=hc.transition_pressure ** 2,
            inverse_full_opening=1.0 / hc.full_opening,
            half_saturation_order=hc.saturation_order // 2,
            minus_inverse_order=-1.0 / hc.saturation_order,
            four_underlap_squared=4.0 * hc.underlap ** 2,
            half_valve_coefficient_per_scale=hc.valve_coefficient * 0.5 / hc.opening_scale,
            alpha_s=p.alpha_s, friction_force=p.friction_force if self.friction else 0.0,
            inverse_friction_velocity=1.0 / self.friction_velocity,
            stop_position=self.stop_position, stop_stiffness=self.stop_stiffness,
            stop_damping_coefficient=self._stop_c)
        hyd = np.array([hyd[name] for name in AMD_CONSTANTS], dtype=float)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-self._minv_k, -self._minv_c]])
        b = np.concatenate([np.zeros(n), self._minv_b])
        g = np.concatenate([np.zeros(n), self._minv_g])
        # y = Y [q; q'; q''; dP] + y_w w: lvdt = e.q, delta_p, amd_accel = accel_row.q'' +
        # accel_w w, force = -A_p dP, then the mechanics' own outputs
        rows = len(self.output_names)
        Y, y_w = np.zeros((rows, 3 * n + 1)), np.zeros(rows)
        Y[0, :n], Y[1, 3 * n], Y[3, 3 * n] = mech.e_stroke, 1.0, -p.piston_area
        Y[2, 2 * n:3 * n], y_w[2] = mech.accel_row, mech.accel_w
        Y[4:, :3 * n], y_w[4:] = mech.output_matrix, mech.output_w
        return hyd, (A, b, g, np.array(mech.e_stroke, dtype=float)), (Y, y_w)
