"""The AMD on the elastomeric-bearing physical subsystem (PS), section 3.3.3, and the imitated
system of section 4.5.1.

Degrees of freedom of eq. 3.15 (Fig. 3.20): ``x`` proof-mass stroke relative to the PS (LVDT),
``x_ps`` horizontal PS displacement, ``theta`` rotation of PS and AMD, ``z`` vertical PS
displacement. Base inputs: translational acceleration ``a_g`` [m/s^2] and rotational
acceleration ``alpha_g`` [rad/s^2] of the shake table, at the PS base; with
``table_rotation_frequency`` > 0 the testbed makes both from the table's acceleration through
the rotating table extension of `ds_sim.table` (sections 3.5.3-3.5.4), otherwise alpha_g = 0.

Amplitude-dependent bearings (section 3.3.1.1: K_H about 7000 lb/in at the small motions of
the AMD-driven tests, closer to 6000 lb/in under shaking, the damping rising with amplitude):
with ``bearing_reference_displacement`` x_r > 0 the horizontal bearing force is a hysteretic
spring, the hyperbolic backbone f = K x / (1 + |x| / x_r) of initial stiffness K = K_H with
the extended Masing rules (`ds_sim.soil.MasingSprings`, the laminar box's soil springs), in
parallel with the viscous C_H. Its secant stiffness at an amplitude A is K_H / (1 + A / x_r)
and its loops dissipate more per cycle, relative to the energy stored, as A grows. The two
bearing rows of eq. 3.15c (2/3 of K_H at h_1, 1/3 at h_2) are one spring each, deformed by
x_ps + h_i theta. x_r = 0 (the default) is the linear K_H of eq. 3.15. Only the nonlinear
plant (`ds_sim.amd_nonlinear.AMDNonlinear`) integrates it (`bearing_springs`).
"""
import dataclasses

import control
import numpy as np

from .amd import AMDParams, close_hydraulic_loop
from .params import (ParameterError, TestbedSection, check_finite, check_nonnegative,
                     check_positive, check_range)

__all__ = ['PSParams', 'ps_matrices', 'bearing_springs', 'bearing_reference_for',
           'bearing_cycle', 'amd_ps_open_loop', 'amd_ps_linear', 'amd_ps_locked',
           'imitated_system', 'imitated_two_dof', 'PS_DOFS']

PS_DOFS = ('x', 'x_ps', 'theta', 'z')
TABLE_ROTATION_BAND = (1.0, 500.0)            # Hz, f_e of a rotating table extension


@dataclasses.dataclass(frozen=True)
class PSParams(TestbedSection):
    """Physical-subsystem parameters in SI (Tables 3.4-3.6; distances as in Fig. 3.20); the
    ``ps:`` section of `config/testbed.yaml`."""

    section = 'ps'

    mass: float = 1313.451                   # m_PS [kg]
    inertia: float = 205.632                 # I_PS [kg m^2]
    proof_mass_inertia: float = 117.278      # I_t [kg m^2]
    horizontal_stiffness: float = 1.225888e6  # K_H [N/m] (7000 lb/in; 6000 lb/in under shaking)
    horizontal_damping: float = 4010.40      # C_H [N s/m]
    vertical_stiffness_1: float = 6.304566e7  # K_1v [N/m]
    vertical_stiffness_2: float = 6.654820e7  # K_2v [N/m]
    vertical_damping_1: float = 14202.79     # C_1v [N s/m]
    vertical_damping_2: float = 14605.58     # C_2v [N s/m]
    bearing_spacing: float = 0.9144          # L [m]
    proof_mass_height: float = 0.4064        # h [m]
    h1: float = 0.06985                      # [m]
    h2: float = 0.142875                     # [m]
    h3: float = 0.3683                       # [m]
    eccentricity: float = 0.0                # e [m]
    bearing_reference_displacement: float = 0.0  # x_r [m]; 0: linear bearings (K_H, C_H)
    # the table extension's rotation (`ds_sim.table`): f_e [Hz], 0: none; zeta_e; r, H [m]
    table_rotation_frequency: float = 0.0
    table_rotation_damping: float = 0.02
    table_percussion_height: float = 30.0
    table_extension_height: float = 0.3

    def __post_init__(self):
        f_e = check_finite('table_rotation_frequency', self.table_rotation_frequency)
        if f_e != 0.0 and not TABLE_ROTATION_BAND[0] <= f_e <= TABLE_ROTATION_BAND[1]:
            raise ParameterError('table_rotation_frequency', f_e,
                                 f'0 (no rotation) or in {list(TABLE_ROTATION_BAND)}')
        check_range('table_rotation_damping', self.table_rotation_damping, 0.0, 1.0)
        r = check_positive('table_percussion_height', self.table_percussion_height)
        H = check_nonnegative('table_extension_height', self.table_extension_height)
        if H >= r:
            raise ParameterError('table_extension_height', H,
                                 f'in [0, table_percussion_height = {r:g}) (the PS base below '
                                 "the extension's centre of percussion)")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == 'eccentricity' or f.name.startswith('table_'):
                continue
            if f.name.endswith('damping') or f.name.startswith('vertical_damping') \
                    or f.name == 'bearing_reference_displacement':
                check_nonnegative(f.name, value)
            else:
                check_positive(f.name, value)

    @property
    def hysteretic_bearings(self):
        """True when the horizontal bearing force is the hysteretic spring (x_r > 0)."""
        return self.bearing_reference_displacement > 0.0

    @property
    def table_rotates(self):
        """True when the table extension rotates (`ds_sim.table`, f_e > 0)."""
        return self.table_rotation_frequency > 0.0


def bearing_springs(ps):
    """The horizontal bearings as hysteretic springs: ``(R, k, x_r)`` or None (linear).

    R (2, 4) gives the deformations d = R q of the two bearing rows on q = (x, x_ps, theta,
    z), d_i = x_ps + h_i theta; k = (2/3, 1/3) K_H their initial stiffnesses (eq. 3.15c's
    shares) and x_r their reference displacement. The generalised bearing force is R^T f(d),
    which at small d is the K_H part of eq. 3.15c exactly.
    """
    if not ps.hysteretic_bearings:
        return None
    R = np.array([[0.0, 1.0, ps.h1, 0.0], [0.0, 1.0, ps.h2, 0.0]])
    k = ps.horizontal_stiffness * np.array([2.0 / 3.0, 1.0 / 3.0])
    return R, k, np.full(2, ps.bearing_reference_displacement)


def bearing_reference_for(stiffness, softened, amplitude):
    """x_r [m] of the hyperbolic backbone of initial `stiffness` whose secant stiffness at
    `amplitude` [m] is `softened`: K / (1 + A / x_r) = K_A gives x_r = A / (K / K_A - 1) (the
    tips of a Masing loop between +-A lie on the backbone)."""
    stiffness = check_positive('stiffness', stiffness)
    softened = check_positive('softened', softened)
    amplitude = check_positive('amplitude', amplitude)
    if softened >= stiffness:
        raise ParameterError('softened', softened, f'< stiffness = {stiffness:g}')
    return amplitude / (stiffness / softened - 1.0)


def bearing_cycle(ps, amplitude, cycles=3, points=720):
    """The bearing assembly's steady loop under x_ps = A sin(phase), theta = 0, by the same
    springs the plant integrates: ``(secant stiffness [N/m], energy dissipated per cycle
    [J], equivalent viscous damping ratio W_d / (4 pi W_s))``, the hysteretic part alone (the
    viscous C_H adds its own at a frequency). Linear bearings give (K_H, 0, 0)."""
    amplitude = check_positive('amplitude', amplitude)
    springs = bearing_springs(ps)
    if springs is None:
        return ps.horizontal_stiffness, 0.0, 0.0
    from .soil import MasingSprings
    R, k, x_r = springs
    bank = MasingSprings(len(k))
    phase = np.linspace(0.0, 2.0 * np.pi * cycles, cycles * points + 1)
    force = np.empty(phase.size)
    for i, p in enumerate(phase):
        force[i] = np.sum(bank.advance(R[:, 1] * amplitude * np.sin(p), k, x_r))
    last = phase >= 2.0 * np.pi * (cycles - 1)
    x, f = amplitude * np.sin(phase[last]), force[last]
    dissipated = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x)))     # the loop's area
    top = int(np.argmax(x))
    secant = float(f[top] / x[top])
    stored = 0.5 * secant * amplitude ** 2
    return secant, dissipated, dissipated / (4.0 * np.pi * stored)



def _stiffness_form(ps, kh, k1v, k2v):
    """The matrix shape shared by the stiffness and damping of eq. 3.15c (x_ps, theta, z)."""
    a = 2.0 / 3.0 * ps.h1 + 1.0 / 3.0 * ps.h2
    b = 2.0 / 3.0 * ps.h1 ** 2 + 1.0 / 3.0 * ps.h2 ** 2
    L = ps.bearing_spacing
    return np.array([[kh, kh * a, 0.0],
                     [kh * a, kh * b + (k1v + k2v) * L ** 2 / 4.0, (k2v - k1v) * L / 2.0],
                     [0.0, (k2v - k1v) * L / 2.0, k1v + k2v]])


def ps_matrices(ps, mass, inertia, height=None, horizontal_stiffness=True):
    """Mass, damping and stiffness of eq. 3.15b-c (or 4.23b-c) for a top mass on the PS.

    The top mass (the AMD proof mass, or the VS mass of the imitated system) moves by ``x``
    relative to the PS at elevation `height` (default the proof-mass height h); it adds no
    stiffness in this form: the caller adds its own spring/damper to the (0, 0) entries.
    `horizontal_stiffness` False leaves K_H out of the stiffness, for a caller that adds the
    hysteretic bearings of `bearing_springs` instead.
    """
    h = ps.proof_mass_height if height is None else height
    e, mt, m = ps.eccentricity, mass, ps.mass
    M = np.array([[mt, mt, -h * mt, 0.0],
                  [mt, mt + m, -h * mt, 0.0],
                  [-h * mt, -h * mt, inertia + ps.inertia + mt * (h ** 2 + e ** 2), -e * mt],
                  [0.0, 0.0, -e * mt, mt + m]])
    K = np.zeros((4, 4))
    C = np.zeros((4, 4))
    K[1:, 1:] = _stiffness_form(ps, ps.horizontal_stiffness if horizontal_stiffness else 0.0,
                                ps.vertical_stiffness_1, ps.vertical_stiffness_2)
    C[1:, 1:] = _stiffness_form(ps, ps.horizontal_damping, ps.vertical_damping_1,
                                ps.vertical_damping_2)
    return M, C, K


def _ground_inputs(M, h3):
    """Generalised accelerations -(e_2, e_3 - h_3 e_2) of the base inputs (eq. 3.15a)."""
    e2, e3 = np.eye(4)[1], np.eye(4)[2]
    return np.column_stack([-e2, -(e3 - h3 * e2)])


def amd_ps_open_loop(amd, ps, servovalve=True):
    """AMD on the PS driven by the valve command: eq. 3.16 before the hydraulic loop.

    Inputs ``valve_command`` [V], ``a_g`` [m/s^2], ``alpha_g`` [rad/s^2]. Outputs (section
    3.3.3): ``lvdt`` (y_1), ``delta_p`` (y_2), ``amd_accel`` (y_3, total proof-mass
    acceleration), ``ps_accel`` (y_4, total PS acceleration), ``force`` (-A_p dP, the force the
    AMD exerts on the PS). None has a direct feedthrough.
    """
    M, C, K = ps_matrices(ps, amd.proof_mass, ps.proof_mass_inertia)
    Ap, Mt = amd.piston_area, amd.proof_mass
    Minv = np.linalg.inv(M)
    acc = np.hstack([-Minv @ K, -Minv @ C, (Ap * Minv[:, 0]).reshape(4, 1)])   # q'' w/o base
    w2, zw = amd.omega_oil ** 2, 2.0 * amd.oil_column_damping * amd.omega_oil
    dp_row = np.concatenate([np.zeros(4), -w2 * Mt / Ap * np.eye(4)[0], [-zw]])
    A = np.vstack([np.hstack([np.zeros((4, 4)), np.eye(4), np.zeros((4, 1))]), acc, dp_row])
    Bv = np.zeros(9)
    Bv[8] = amd.flow_gain
    E = np.vstack([np.zeros((4, 2)), _ground_inputs(M, ps.h3), np.zeros((1, 2))])
    states = ['x', 'x_ps', 'theta', 'z', 'v', 'v_ps', 'theta_dot', 'z_dot', 'delta_p']
    if servovalve:
        a_s = amd.alpha_s
        A = np.block([[A, Bv.reshape(9, 1)], [np.zeros((1, 9)), -a_s * np.ones((1, 1))]])
        Bv = np.zeros(10)
        Bv[9] = a_s
        E = np.vstack([E, np.zeros((1, 2))])
        states.append('spool')
    n = A.shape[0]
    pad = np.zeros(n - 9)
    h = ps.proof_mass_height
    rows = [np.eye(n)[0], np.eye(n)[8],
            np.concatenate([acc[0] + acc[1] - h * acc[2], pad]),
            np.concatenate([acc[1], pad]),
            -Ap * np.eye(n)[8]]
    B = np.column_stack([Bv, E])
    return control.ss(A, B, np.vstack(rows), np.zeros((5, 3)),
                      inputs=['valve_command', 'a_g', 'alpha_g'],
                      outputs=['lvdt', 'delta_p', 'amd_accel', 'ps_accel', 'force'],
                      states=states, name='amd_ps')


def amd_ps_linear(amd, ps, gains, servovalve=True):
    """Eq. 3.16: the AMD on the PS with the hydraulic loop closed; input ``u`` replaces the
    valve command, which becomes the last output."""
    return close_hydraulic_loop(amd_ps_open_loop(amd, ps, servovalve), gains)


def amd_ps_locked(ps, amd=None):
    """The PS with the proof mass locked to it (eq. 3.17-3.19).

    Inputs ``a_g``, ``alpha_g``; outputs ``ps_accel`` and ``amd_accel`` (total accelerations at
    the PS-mass and proof-mass levels, eq. 3.19c).
    """
    amd = AMDParams.paper() if amd is None else amd
    M, C, K = ps_matrices(ps, amd.proof_mass, ps.proof_mass_inertia)
    T = np.vstack([np.zeros((1, 3)), np.eye(3)])            # eq. 3.17
    Ml, Cl, Kl = T.T @ M @ T, T.T @ C @ T, T.T @ K @ T      # eq. 3.18b
    Minv = np.linalg.inv(Ml)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ Kl, -Minv @ Cl]])
    e1, e2 = np.eye(3)[0], np.eye(3)[1]
    E = np.vstack([np.zeros((3, 2)), np.column_stack([-e1, -(e2 - ps.h3 * e1)])])
    h = ps.proof_mass_height
    Cy = np.vstack([A[3], A[3] - h * A[4]])                 # eq. 3.19c
    return control.ss(A, E, Cy, np.zeros((2, 2)), inputs=['a_g', 'alpha_g'],
                      outputs=['ps_accel', 'amd_accel'],
                      states=['x_ps', 'theta', 'z', 'v_ps', 'theta_dot', 'z_dot'],
                      name='amd_ps_locked')


def imitated_system(vs_mass, vs_damping, vs_stiffness, ps, vs_inertia=0.0, vs_height=None):
    """The imitated system of eq. 4.23-4.24: a one-DOF VS on the PS, with rotation.

    Input ``a_g``; output ``ps_accel`` (total PS acceleration, eq. 4.24c).
    """
    M, C, K = ps_matrices(ps, vs_mass, vs_inertia, vs_height)
    K[0, 0], C[0, 0] = vs_stiffness, vs_damping
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-Minv @ K, -Minv @ C]])
    E = np.concatenate([np.zeros(4), -np.eye(4)[1]]).reshape(8, 1)
    # total PS acceleration from the FBD of the PS mass (eq. 4.24c)
    Cy = np.concatenate([K[0] - K[1], C[0] - C[1]]) / ps.mass
    return control.ss(A, E, Cy.reshape(1, -1), [[0.0]], inputs=['a_g'], outputs=['ps_accel'],
                      name='imitated')


def imitated_two_dof(vs, ps):
    """The translational imitated system (eq. 4.25, generalised to an n-DOF VS).

    Coordinates: the VS displacements chi relative to the PS, and x_ps relative to the ground.
    M_vs (chi'' + 1 x_ps'') + C_vs chi' + K_vs chi = -M_vs 1 a_g and
    m_PS x_ps'' + C_H x_ps' + K_H x_ps - F_vs = -m_PS a_g, F_vs the VS base force.
    Input ``a_g``; outputs ``ps_accel`` (total) and ``vs_force`` (force of the VS on the PS).
    """
    n = vs.dof
    one = np.ones(n)
    M = np.block([[vs.M, (vs.M @ one).reshape(n, 1)],
                  [np.zeros((1, n)), ps.mass * np.ones((1, 1))]])
    kf, cf = vs.force_row[:n], vs.force_row[n:]
    K = np.block([[vs.K, np.zeros((n, 1))],
                  [-kf.reshape(1, n), np.full((1, 1), ps.horizontal_stiffness)]])
    C = np.block([[vs.C, np.zeros((n, 1))],
                  [-cf.reshape(1, n), np.full((1, 1), ps.horizontal_damping)]])
    Minv = np.linalg.inv(M)
    m = n + 1
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-Minv @ K, -Minv @ C]])
    E = np.concatenate([np.zeros(m), -Minv @ np.concatenate([vs.M @ one, [ps.mass]])])
    acc_ps = A[m + n]                                  # x_ps'' + a_g: the a_g term cancels
    force = np.concatenate([kf, [0.0], cf, [0.0]])
    return control.ss(A, E.reshape(-1, 1), np.vstack([acc_ps, force]), [[0.0], [0.0]],
                      inputs=['a_g'], outputs=['ps_accel', 'vs_force'], name='imitated_2dof')
