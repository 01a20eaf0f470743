"""The active mass driver (AMD): parameters and linear models (dissertation section 3.2.2).

The AMD is the hydraulic shaker of chapter 3 driven by the MTS 458 loop in displacement mode
(eq. 3.12). Its linear models, eq. 3.13 (no servovalve) and eq. 3.14 (first-order servovalve),
are returned as `control.StateSpace` objects with inputs

- ``u``  program command (reference displacement) [m]
- ``w``  base acceleration [m/s^2]

and outputs

- ``lvdt``           proof-mass displacement relative to the base, x_1 [m]
- ``delta_p``        differential pressure P_1 - P_2 [Pa]
- ``amd_accel``      total (inertial) proof-mass acceleration [m/s^2]
- ``force``          force the AMD exerts on its base, positive along +x: -A_p*delta_p [N]
- ``valve_command``  u_v = K_e (u - x_1) - K_d x_2 - K_p delta_p, unsaturated [V]

With this sign of ``force`` the transfer functions H_Fu and H_Fw come out with the signs printed
in section 4.2.3.
"""
import dataclasses
import math

import control
import numpy as np
import scipy.linalg

from .params import ParameterError, TestbedSection, check_positive, check_nonnegative, \
    check_range

__all__ = ['AMDParams', 'amd_linear', 'amd_open_loop', 'amd_sampled', 'close_hydraulic_loop',
           'oil_column_frequency', 'AMD_OUTPUTS']

AMD_OUTPUTS = ('lvdt', 'delta_p', 'amd_accel', 'force', 'valve_command')


@dataclasses.dataclass(frozen=True)
class AMDParams(TestbedSection):
    """AMD parameters in SI units (Tables 3.1, 3.4, 3.6). Frequencies in Hz.

    The defaults are the paper's values; `config/testbed.yaml` carries the same numbers with the
    original units in comments (``AMDParams.from_yaml()`` reads its ``amd:`` section).
    """

    section = 'amd'

    proof_mass: float = 688.24846252          # M_t [kg] = 3.93 lb s^2/in, all digits
    piston_area: float = 1.354836e-3          # A_p [m^2]
    mid_stroke: float = 0.0762                # x_m [m]
    oil_column_frequency: float = 27.0        # omega_oil / 2 pi [Hz]
    oil_column_damping: float = 0.14          # zeta_oil [-]
    flow_gain: float = 8.273709e8             # d [Pa/s/V], eq. 3.11
    servovalve_cutoff: float = 30.0           # alpha_s / 2 pi [Hz]
    valve_saturation: float = 10.0            # [V]
    supply_pressure: float = 2.0684272e7      # P_S [Pa]
    return_pressure: float = 0.0              # P_R [Pa]
    friction_force: float = 444.82            # Coulomb friction [N]
    seal_friction: float = 0.0                # its part inside the actuator [N] (load cell)

    def __post_init__(self):
        for name in ('proof_mass', 'piston_area', 'mid_stroke', 'oil_column_frequency',
                     'flow_gain', 'servovalve_cutoff', 'valve_saturation'):
            check_positive(name, getattr(self, name))
        check_range('oil_column_damping', self.oil_column_damping, 0.0, 1.0)
        check_nonnegative('friction_force', self.friction_force)
        check_range('seal_friction', self.seal_friction, 0.0, self.friction_force)
        check_nonnegative('return_pressure', self.return_pressure)
        check_positive('supply_pressure', self.supply_pressure)
        if self.supply_pressure <= self.return_pressure:
            raise ParameterError('supply_pressure', self.supply_pressure,
                                 f'> return_pressure = {self.return_pressure}')

    @property
    def omega_oil(self):
        return 2.0 * math.pi * self.oil_column_frequency

    @property
    def alpha_s(self):
        return 2.0 * math.pi * self.servovalve_cutoff

    @property
    def bulk_modulus(self):
        """kappa [Pa] implied by the identified oil-column frequency, eq. 3.9 solved for kappa."""
        return self.omega_oil ** 2 * self.proof_mass * self.mid_stroke / (2.0 * self.piston_area)


def oil_column_frequency(piston_area, bulk_modulus, proof_mass, mid_stroke):
    """Oil-column frequency [Hz], eq. 3.9: omega_oil = sqrt(2 A_p kappa / (M_t x_m))."""
    return math.sqrt(2.0 * piston_area * bulk_modulus / (proof_mass * mid_stroke)) / (2 * math.pi)


def amd_open_loop(params, servovalve=True):
    """Linear AMD driven by the valve command: eq. 3.10, with the servovalve of section 3.2.2.4.

    Inputs ``valve_command`` [V] and ``w`` [m/s^2]; outputs ``lvdt``, ``delta_p``, ``amd_accel``,
    ``force``; states ``x``, ``v``, ``delta_p`` (and ``spool``, the servovalve state in volts).
    """
    M, Ap, d = params.proof_mass, params.piston_area, params.flow_gain
    w2, zw = params.omega_oil ** 2, 2.0 * params.oil_column_damping * params.omega_oil
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, 0.0, Ap / M],
                  [0.0, -w2 * M / Ap, -zw]])
    Bv = np.array([[0.0], [0.0], [d]])
    states = ['x', 'v', 'delta_p']
    if servovalve:
        a_s = params.alpha_s
        A = np.block([[A, Bv], [np.zeros((1, 3)), -a_s * np.ones((1, 1))]])
        Bv = np.array([[0.0], [0.0], [0.0], [a_s]])
        states.append('spool')
    n = A.shape[0]
    B = np.hstack([Bv, np.zeros((n, 1))])
    B[1, 1] = -1.0                     # base acceleration enters the relative motion
    C = np.zeros((4, n))
    C[0, 0] = 1.0                      # lvdt
    C[1, 2] = 1.0                      # delta_p
    C[2, 2] = Ap / M                   # total proof-mass acceleration = v' + w = A_p dp / M_t
    C[3, 2] = -Ap                      # force on the base
    return control.ss(A, B, C, np.zeros((4, 2)), inputs=['valve_command', 'w'],
                      outputs=list(AMD_OUTPUTS[:4]), states=states, name='amd_open_loop')


def close_hydraulic_loop(plant, gains, state_offset=None):
    """Close the MTS 458 loop (eq. 3.12) around a plant driven by ``valve_command``.

    The plant must have the states ``x`` (actuator stroke), ``v`` (its rate) and ``delta_p``.
    The valve command is replaced as an input by the program command ``u`` [m] and added as the
    last output. For the AMD this turns eq. 3.10 into eq. 3.13, and its servovalve form into
    eq. 3.14; for the AMD on the PS, eq. 3.16. A discrete plant (e.g. its zero-order-hold
    equivalent) gives the loop closed on the sampled states, as the hydraulic_controller block
    does at fs. `state_offset` ({input name: vector}) for a plant whose state is the physical
    one minus vector x input (a first-order hold's): the loop feeds back the physical state.
    """
    states = list(plant.state_labels)
    row = np.zeros(plant.nstates)
    row[states.index('x')] = -gains.ke
    row[states.index('v')] = -gains.kd
    row[states.index('delta_p')] = -gains.kp
    inputs = list(plant.input_labels)
    iv = inputs.index('valve_command')
    bv = plant.B[:, iv]
    A = plant.A + np.outer(bv, row)
    B = np.array(plant.B, dtype=float)
    B[:, iv] = gains.ke * bv
    C = np.vstack([plant.C, row])
    D = np.vstack([plant.D, np.zeros((1, plant.ninputs))])
    D[-1, iv] = gains.ke
    for name, offset in (state_offset or {}).items():
        j = inputs.index(name)
        B[:, j] += bv * (row @ offset)
        D[-1, j] += row @ offset
    inputs[iv] = 'u'
    return control.ss(A, B, C, D, plant.dt, inputs=inputs,
                      outputs=list(plant.output_labels) + ['valve_command'], states=states,
                      name=plant.name + '_closed')


def amd_linear(params, gains, servovalve=True):
    """Linear AMD in closed loop with the hydraulic controller: eq. 3.14, or eq. 3.13.

    Parameters
    ----------
    params : AMDParams
    gains : object with ``ke`` [V/m], ``kp`` [V/Pa], ``kd`` [V s/m]
        e.g. `ds_controller.hydraulic.HydraulicGains`.
    servovalve : bool
        True: eq. 3.14 (first-order servovalve, cutoff alpha_s); False: eq. 3.13.

    Returns
    -------
    control.StateSpace
        Inputs ``u``, ``w``; outputs `AMD_OUTPUTS`; states ``x``, ``v``, ``delta_p``
        (and ``spool``).
    """
    return close_hydraulic_loop(amd_open_loop(params, servovalve), gains)


def amd_sampled(params, gains, fs, servovalve=True, w_hold='zoh'):
    """The AMD as plant_sim and hydraulic_controller run it: the valve-driven model (eq. 3.10)
    with the valve command held over each sample (ZOH) and eq. 3.12 closed at fs on the sampled
    LVDT and dP. Discrete, dt = 1/fs; inputs ``u``, ``w``, outputs as `amd_linear`. (The rig
    closes the loop in analog: `amd_linear`.)

    `w_hold` 'zoh': w held over each sample too, as plant_sim holds the table's acceleration;
    'foh': w moving linearly between its samples (the triangle hold), for a w that moves
    continuously, like the laminar box's cap acceleration: a sine through it is off by the
    factor sinc^2(w T / 2) (0.04 % at 11.5 Hz, no phase) instead of the held one's half-sample
    delay (2 deg)."""
    if w_hold not in ('zoh', 'foh'):
        raise ParameterError('w_hold', w_hold, "'zoh' or 'foh'")
    T = 1.0 / fs
    plant = amd_open_loop(params, servovalve)
    held = control.c2d(plant, T, 'zoh')
    if w_hold == 'zoh':
        return close_hydraulic_loop(held, gains)
    # the triangle hold on w (scipy's 'foh'): x_{k+1} = Ad x_k + (G1 - G2) w_k + G2 w_{k+1},
    # realised on the state xi = x - G2 w
    iw, n = plant.input_labels.index('w'), plant.nstates
    block = np.zeros((n + 2, n + 2))
    block[:n, :n], block[:n, n], block[n, n + 1] = plant.A * T, plant.B[:, iw] * T, 1.0
    g1, g2 = scipy.linalg.expm(block)[:n, n:].T
    B, D = np.array(held.B), np.array(held.D)
    B[:, iw] = g1 - g2 + held.A @ g2
    D[:, iw] = plant.D[:, iw] + plant.C @ g2
    triangle = control.ss(held.A, B, held.C, D, T, inputs=plant.input_labels,
                          outputs=plant.output_labels, states=plant.state_labels,
                          name=plant.name)
    return close_hydraulic_loop(triangle, gains, state_offset={'w': g2})
