"""Know before running: the peaks a DS test will reach, predicted with the linear model.

The DS controller's integrating part and a VS far from the AMD cost stroke, valve and force;
a saturated valve or a tripped interlock should not be the first a lab hears of it. Given a
scenario's excitation, `predict_peaks` runs the linear sampled loop (the plant's linear model
held over each sample, the MTS 458 loop closed at fs, the DS controller's own discrete filter
on the measured acceleration) and reports the peak stroke, program command and its rate, valve
command and actuator force against their limits. For plant_sim it is the loop plant_sim runs
with ``fidelity: linear``, without the valve's saturation; for the rig (no plant_sim), the
DS controller's own testbed model with the analog MTS loop, on the PS when the measured
acceleration is the PS's.
"""
import dataclasses

import control
import numpy as np

from ds_sim.amd import amd_open_loop, close_hydraulic_loop
from ds_sim.amd_ps import amd_ps_open_loop
from .build import build_ds_controller, interlock_limits, testbed_models
from .excitation import build_excitation
from .testbed_file import hydraulic_gains

__all__ = ['PeakPrediction', 'predict_peaks']

# the plants with a linear model, and the name of the table's input in it
_LINEAR_PLANTS = {'amd_on_table': 'w', 'amd_ps': 'a_g'}


@dataclasses.dataclass
class PeakPrediction:
    """Peaks of the linear loop over the excitation and their limits, SI units.

    `peaks` and `limits` map 'stroke' [m] (LVDT), 'program_command' [m], 'command_rate'
    [m/s], 'valve_command' [V] and 'force' [N] (A_p dP); `note` says what was predicted."""

    peaks: dict
    limits: dict
    note: str

    UNITS = {'stroke': ('mm', 1e3), 'program_command': ('mm', 1e3),
             'command_rate': ('m/s', 1.0), 'valve_command': ('V', 1.0), 'force': ('kN', 1e-3)}

    def exceeded(self):
        return [name for name, peak in self.peaks.items() if peak > self.limits[name]]

    def lines(self):
        out = [f'predicted peaks ({self.note}):']
        for name, peak in self.peaks.items():
            unit, scale = self.UNITS[name]
            limit = self.limits[name]
            out.append(f'  {name:16s} {peak * scale:9.4g} {unit:4s} of {limit * scale:.4g} '
                       f'{unit} ({100 * peak / limit:.0f} %)'
                       + ('  EXCEEDS THE LIMIT' if peak > limit else ''))
        return out

    def warnings(self):
        out = []
        for name in self.exceeded():
            unit, scale = self.UNITS[name]
            effect = 'saturate the valve' if name == 'valve_command' else 'trip the interlock'
            out.append(f'predicted peak {name} {self.peaks[name] * scale:.4g} {unit} exceeds '
                       f'its limit {self.limits[name] * scale:.4g} {unit}: the test will '
                       f'{effect}')
        return out


def predict_peaks(resolved, design=None, latency_samples=0, max_seconds=None):
    """`PeakPrediction` of a scenario's DS test, or None without a linear model of its plant
    or of its measured acceleration.

    Parameters
    ----------
    resolved : dict
        {node: (params, groups)} as `ds_testbed.runner.resolve_scenario` gives; needs
        'ds_controller' and 'signal_generator'; 'plant_sim' and 'hydraulic_controller' when
        the test runs in the simulator (without 'plant_sim': the rig).
    design : ControllerDesign, optional
        The DS controller's design (default: designed from its parameters for the latency;
        ``controller: none`` predicts the reference alone).
    latency_samples : int
        Samples from a frame to its command acting (a rig link's; 0 for plant_sim).
    max_seconds : float, optional
        Predict over the first `max_seconds` of the excitation only (the cost grows with its
        length: about 1 s per minute of test here).
    """
    ds_p, ds_g = resolved['ds_controller']
    excitation = build_excitation(*resolved['signal_generator'])
    # the hydraulic controller's gains and saturation (plant_sim's loop), else the DS
    # controller's model of the rig's MTS 458
    hyd_p, hyd_g = resolved.get('hydraulic_controller', (ds_p, ds_g))
    gains = hydraulic_gains(hyd_p, hyd_g)
    if 'plant_sim' in resolved:
        plant_p, plant_g = resolved['plant_sim']
        plant, servovalve = plant_p['plant'], plant_p['servovalve']
        amd, ps = testbed_models(plant_p, plant_g)
        where = f'plant_sim {plant!r}, linear, loop closed at fs'
    else:
        plant = 'amd_ps' if ds_p['measured_channel'] == 'ps_accel' else 'amd_on_table'
        servovalve, (amd, ps) = ds_p['servovalve'], testbed_models(ds_p, ds_g)
        where = f'the rig as the DS controller models it ({plant}, analog MTS loop)'
    valve_limit = hyd_p.get('valve_saturation', amd.valve_saturation)
    if plant not in _LINEAR_PLANTS:
        return None
    table_input = _LINEAR_PLANTS[plant]
    open_loop = amd_open_loop(amd, servovalve) if plant == 'amd_on_table' else \
        amd_ps_open_loop(amd, ps, servovalve)
    T = 1.0 / excitation.fs
    if 'plant_sim' in resolved:
        loop = close_hydraulic_loop(control.c2d(open_loop, T, 'zoh'), gains)
    else:
        loop = control.c2d(close_hydraulic_loop(open_loop, gains), T, 'zoh')
    loop = control.ss(loop, inputs=[('table' if n == table_input else n)
                                    for n in loop.input_labels], outputs=loop.output_labels)
    measured = ds_p['measured_channel']
    w_name = 'table' if measured == 'table_accel' else measured
    if w_name != 'table' and w_name not in loop.output_labels:
        return None                       # e.g. the cap's acceleration: no model of it here
    if design is None:                    # designed only for a loop that can be predicted
        design = build_ds_controller(ds_p, ds_g, delay_samples=latency_samples).design
    # the DS filter (none: the reference alone), then the command d samples late, as sent
    filt = control.ss(control.tf([0.0], [1.0], T)) if design is None else design.discrete
    ctrl = control.ss(filt, inputs=[w_name], outputs=['u_ds'])
    blocks = [loop, ctrl, control.summing_junction(['u_ds', 'reference'], 'u_sent', dt=T)]
    d = latency_samples
    blocks.append(control.ss(np.eye(d, k=-1), np.eye(d, 1), np.eye(1, d, d - 1), [[0.0]], T,
                             inputs=['u_sent'], outputs=['u']) if d else
                  control.ss([], [], [], [[1.0]], T, inputs=['u_sent'], outputs=['u']))
    extra = [n for n in loop.input_labels if n not in ('u', 'table')]      # the table's tilt
    closed = control.interconnect(blocks, inplist=['table', 'reference'] + extra,
                                  outlist=['lvdt', 'valve_command', 'force', 'u'], dt=T,
                                  check_unused=False)
    n = len(excitation) if max_seconds is None else min(len(excitation),
                                                           int(max_seconds * excitation.fs))
    table = excitation.table[:n]
    reference = excitation.reference[:n] if ds_p['use_reference'] else 0 * table
    inputs = np.vstack([table, reference] + [0 * table] * len(extra))
    y = control.forced_response(closed, U=inputs).outputs
    limits = interlock_limits(ds_g, testbed_models(ds_p, ds_g)[0], ds_p.get('bench_mode'))
    u = y[3]
    peaks = {'stroke': np.max(np.abs(y[0])), 'program_command': np.max(np.abs(u)),
             'command_rate': np.max(np.abs(np.diff(u, prepend=0.0))) * excitation.fs,
             'valve_command': np.max(np.abs(y[1])), 'force': np.max(np.abs(y[2]))}
    return PeakPrediction(
        peaks={k: float(v) for k, v in peaks.items()},
        limits={'stroke': limits.stroke, 'program_command': limits.stroke,
                'command_rate': limits.rate, 'valve_command': valve_limit,
                'force': limits.force},
        note=f'{where}, I/O latency {latency_samples} sample(s), '
             + (f'{n / excitation.fs:.1f} s of excitation' if n == len(excitation) else
                f'the first {n / excitation.fs:.1f} s of {len(excitation) / excitation.fs:.1f}'
                ' s of excitation'))
