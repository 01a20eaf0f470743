"""The MTS 458 analog hydraulic controller: gains, knob calibrations, and the control law.

The loop runs in displacement mode (eq. 3.12)::

    u_v = K_e (u - x_1) - K_d x_2 - K_p dP

with the valve command saturated at +-10 V. Gains are in SI engineering units: K_e [V/m],
K_p [V/Pa], K_d [V s/m]. The front-panel knobs map to gains either through the measured
Table 3.7 (``calibration='table'``, linear between integer settings) or through the circuit
formula eq. 3.21 (``calibration='eq3.21'``).
"""
import dataclasses

import numpy as np

from ds_sim.params import ParameterError, check_finite, check_nonnegative, check_positive
from ds_sim.units import INCH, PSI

__all__ = ['HydraulicGains', 'HydraulicController', 'ke_from_knob', 'kp_from_knob',
           'KE_TABLE', 'KP_TABLE', 'PAPER_SECTION_423_GAINS']

_LVDT_CAL = 0.4 * INCH          # m/V   (Table 3.2)
_DP_CAL = 498.8 * PSI           # Pa/V  (Table 3.2)

# Table 3.7, converted: knob -> K_e [V/m] (knobs 1..8) and K_p [V/Pa] (knobs 1..9).
KE_TABLE = {k: v / INCH for k, v in zip(range(1, 9), (12.24, 13.73, 14.99, 17.07, 20.45,
                                                        24.68, 31.67, 42.06))}
KP_TABLE = {k: v / PSI for k, v in zip(range(1, 10), (0.00049, 0.00055, 0.00064, 0.00074,
                                                        0.00088, 0.00104, 0.00130, 0.00179,
                                                        0.00283))}


def _eq321_ke(knob):
    alpha = knob / 10.0
    parallel = (1 - alpha) * 20e3 * 200e3 / ((1 - alpha) * 20e3 + 200e3)
    return 100e3 / (parallel + 2e3) / _LVDT_CAL


def _eq321_kp(knob):
    alpha = knob / 10.0
    return 100e3 / ((1 - alpha) * 500e3 + 2.3e3) / _DP_CAL


def _from_table(table, name, knob, extra_low=None):
    low, high = min(table), max(table)
    if extra_low is not None:
        low = extra_low[0]
    if not low <= knob <= high:
        raise ParameterError(name, knob, f'in [{low}, {high}] for the Table 3.7 calibration')
    points = dict(table)
    if extra_low is not None:
        points[extra_low[0]] = extra_low[1]
    xs = sorted(points)
    return float(np.interp(knob, xs, [points[x] for x in xs]))


def ke_from_knob(knob, calibration='table'):
    """K_e [V/m] for a knob setting: Table 3.7 (1..8) or eq. 3.21 (1..10)."""
    knob = check_finite('ke_knob', knob)
    if calibration == 'table':
        return _from_table(KE_TABLE, 'ke_knob', knob)
    if calibration == 'eq3.21':
        if not 1.0 <= knob <= 10.0:
            raise ParameterError('ke_knob', knob, 'in [1, 10] for the eq. 3.21 calibration')
        return _eq321_ke(knob)
    raise ParameterError('calibration', calibration, "'table' or 'eq3.21'")


def kp_from_knob(knob, calibration='table'):
    """K_p [V/Pa] for a knob setting: Table 3.7 (0..9) or eq. 3.21 (0..10).

    Table 3.7 has no row for knob 0 (the setting the paper calls ``K_p = 0``). The potentiometer
    at its end stop does not give zero gain: eq. 3.21 with alpha = 0 gives 3.99e-4 V/psi, and
    that value is used for knob 0 of the table calibration.
    """
    knob = check_finite('kp_knob', knob)
    if calibration == 'table':
        return _from_table(KP_TABLE, 'kp_knob', knob, extra_low=(0, _eq321_kp(0.0)))
    if calibration == 'eq3.21':
        if not 0.0 <= knob <= 10.0:
            raise ParameterError('kp_knob', knob, 'in [0, 10] for the eq. 3.21 calibration')
        return _eq321_kp(knob)
    raise ParameterError('calibration', calibration, "'table' or 'eq3.21'")


@dataclasses.dataclass(frozen=True)
class HydraulicGains:
    """Gains of eq. 3.12 in SI: ke [V/m], kp [V/Pa], kd [V s/m]."""

    ke: float
    kp: float
    kd: float = 0.0

    def __post_init__(self):
        check_positive('ke', self.ke)
        check_nonnegative('kp', self.kp)
        check_nonnegative('kd', self.kd)

    @classmethod
    def from_knobs(cls, ke, kp, calibration='table', kd=0.0):
        """Gains from the front-panel knob settings (``ke``, ``kp`` are knob positions)."""
        return cls(ke_from_knob(ke, calibration), kp_from_knob(kp, calibration), kd)

    @classmethod
    def from_config(cls, mapping):
        """From a ``hydraulic:`` mapping: either ``ke`` and ``kp`` in SI, or ``ke_knob`` and
        ``kp_knob`` (with ``calibration``); not a mixture, which would leave one gain unsaid."""
        mapping = dict(mapping)
        kd = mapping.pop('kd', 0.0)
        calibration = mapping.pop('calibration', 'table')
        si = [k for k in ('ke', 'kp') if k in mapping]
        knobs = [k for k in ('ke_knob', 'kp_knob') if k in mapping]
        if si:
            if len(si) < 2 or knobs:
                name = ({'ke', 'kp'} - set(si)).pop() if len(si) < 2 else knobs[0]
                raise ParameterError(f'hydraulic.{name}', mapping.get(name),
                                     'both ke [V/m] and kp [V/Pa] in engineering units, '
                                     'without knob settings, or both knobs instead')
            return cls(mapping['ke'], mapping['kp'], kd)
        return cls.from_knobs(mapping.get('ke_knob', 1), mapping.get('kp_knob', 0),
                              calibration, kd)


# The gains implied by the controller examples of section 4.2.3 (d K_e = 1.8357e6 psi/(s in),
# d K_p = 73.5 1/s with d = 12e4 psi/s/V): DESIGN.md section 8.
PAPER_SECTION_423_GAINS = HydraulicGains(ke=602.27, kp=8.8836e-8)


class HydraulicController:
    """Block of eq. 3.12 with the valve command saturated at +-`valve_saturation` [V].

    Inputs ``u`` [m], ``lvdt`` [m], ``delta_p`` [Pa]; output ``valve_command`` [V].
    `saturated` counts the samples that hit the limit. The gains' kd is not applied: the
    testbed has no velocity sensor (the testbed file refuses kd != 0; the multi-axis model,
    `ds_controller.multi_axis`, has the velocity and uses it).
    """

    input_names = ('u', 'lvdt', 'delta_p')
    output_names = ('valve_command',)

    def __init__(self, gains, valve_saturation=10.0):
        self.gains = gains
        self.valve_saturation = check_positive('valve_saturation', valve_saturation)
        self.saturated = 0

    def reset(self):
        self.saturated = 0

    def step(self, u, lvdt, delta_p):
        g = self.gains
        uv = g.ke * (u - lvdt) - g.kp * delta_p
        limit = self.valve_saturation
        if uv > limit or uv < -limit:
            self.saturated += 1
            uv = limit if uv > 0 else -limit
        return uv
