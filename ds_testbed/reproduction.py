"""``ds-reproduce``: the experiment families of chapter 4, regenerated in simulation.

Each family is a list of cases, each a scenario of `config/` with a few parameters changed (the
notation of the sweep files, ``node.parameter: value``). The cases run in parallel with the
in-process runner; each case's frequency response (`analyze`), valve command, program command
and time-history metrics are kept, plotted in the style of the paper's figure and judged by
the checks the analysis issue sets. ``docs/reproduction.md`` is written with the figures and a
table of metrics, each beside what the dissertation reports; each family ends with its verdict
table (issue 18): the paper's statements with their sections, the simulation's numbers, the
verdict (`AGREES`, `QUALITATIVELY`, `DISAGREES`; the bounds in the report) and, for each
verdict short of agreement, its cause as the runs measure it (a twin run, a trip's reason), or
"not established". ``reproduction/results.json`` holds the same numbers for a reader or a
test: every case's scalar metrics and peaks, the checks and the verdicts (`results_json`).

1. AMD alone, 1-DOF VS 5-40 Hz, knobs (1, 0) and (1, 9) (Figs. 4.7-4.9), the linear plant
   (checked against the sampled-data prediction of the design, and run as a `ds-sweep`
   whose table must agree with the per-run results) and the nonlinear one.
2. 5 Hz VS with 5, 2 and 1 % damping (Figs. 4.11-4.12) and the 2 Hz VS (Fig. 4.13), nonlinear
   plant, 0.5 g: servovalve saturation and the reduced resonant peak; with the 35 and 40 Hz VS
   of Fig. 4.9, under each reading of the paper's "0.5 g multisine" (`READINGS`), judged
   against the five statements of section 4.4 it must reproduce (`readings_table`).
3. The controller designed without the servovalve model, eq. 3.13 (Fig. 4.14).
4. Two-DOF VS, realistic (10, 20 Hz) and exaggerated (3, 5, 10 Hz) (Figs. 4.15-4.16).
5. DS with the PS, 5/7/10 Hz VS: multisine (Fig. 4.19) and time-compressed El Centro
   (Figs. 4.20-4.21).
6. Limit cycles: 1 and 3 Hz VS on the PS under a small excitation, 100 lb friction, knobs 0
   and 9, and friction off (Fig. 4.24).
7. Amplitude-dependent bearings (3.3.1.1; issue 18, 3.1): the PS's equivalent K_H in the
   AMD-driven and the table-driven characterisation tests (7000 and 6000 lb/in in the paper),
   and family 5's multisine and El Centro tests with the hysteretic bearings against the
   imitated system of the small-amplitude model: the paper's 0.5 Hz peak shift (Fig. 4.19)
   and PS-acceleration mismatch (Fig. 4.20), each beside the same test on linear bearings.
8. The load cell against A_p dP in the friction test of 3.5.1 (Fig. 3.33; issue 18, 3.4):
   constant-velocity ramps of 1, 2 and 4 in/s, the actuator's internal (seal) friction seen by
   the dP cell and not by the load cells.
9. The linear against the nonlinear AMD model (3.5.2-3.5.4; issue 18, 3.2): the
   characterisation tests at knobs (1, 0), (2, 5), (1, 9) (Figs. 3.35-3.40), H_Fu and H_Fw
   (Fig. 3.41), the AMD on the bearings (Figs. 3.48-3.51) and resting on them under table
   motion (Fig. 3.52), each on the nonlinear plant (the rig's stand-in), the nonlinear model
   without friction (the paper's) and the linear plant with and without the servovalve
   (eq. 3.14, 3.13); the nonlinear model's amplitude misfit at K_p 0 at 0.1 and 0.025 in.
10. The rotating shake-table extension (3.5.3-3.5.4; issue 18, 3.3; `ds_sim.table`): the PS
   characterisation with the proof mass locked (Fig. 3.42) and resting on the PS with the
   hydraulics on (Fig. 3.52), each with and without the rotation: the extra peak near 45 Hz
   and the high-frequency discrepancy.
"""
import argparse
import concurrent.futures
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import control
import numpy as np
import scipy.ndimage
import scipy.optimize
import scipy.signal
import yaml

from ds_controller.design import matching_error
from ds_sim.amd import amd_sampled
from ds_sim.amd_ps import amd_ps_linear, amd_ps_locked, bearing_cycle, imitated_two_dof
from ds_sim.params import ParameterError
from ds_sim.table import TableRotation
from ds_sim.units import G, INCH, LB, LB_PER_IN
from .analyze import compare_frf, frf_cases
from .build import build_ds_controller, build_vs, interlock_limits, interlock_rating, testbed_models
from .excitation import build_excitation
from .frf import butter_filtfilt, periodic_frf
from .metrics import PeakErrors, estimate_delay, nrmse_j2, peak_error_j3, peak_errors
from .process import process_pool
from .report import _simulate, ds_metrics
from .runner import run_scenario
from .scenario import config_dir
from .sweep import _scenario_with, _write as write_sweep, load_sweep, run_sweep
from .testbed_file import hydraulic_gains

__all__ = ['Case', 'cases', 'run_case', 'reproduce', 'main']

SATURATED = 0.999        # |valve| >= 0.999 x the 10 V limit counts as saturated
SWEEP_FILE = 'sweeps/amd_only_1dof.yaml'
TAIL_S = 4.0            # family 6: the limit cycle is measured over the last 4 s

# family 2: readings of the paper's "0.5 g multisine" (label, amplitude [g], convention,
# starting phases); the first is the scenarios' meaning. 0.3 g peak puts the 5 % VS's valve
# near the paper's 50 %; random phases need 2000 crest iterations to reach crest factor 1.46.
READINGS = (('0.5 g peak', 0.5, 'peak', 'schroeder'),
            ('0.5 g rms', 0.5, 'rms', 'schroeder'),
            ('0.5 g per line', 0.5, 'line', 'schroeder'),
            ('0.3 g peak', 0.3, 'peak', 'schroeder'),
            ('0.5 g peak, random phases', 0.5, 'peak', 'random'),
            ('0.5 g rms, random phases', 0.5, 'rms', 'random'))
DEFAULT_READING = READINGS[0][0]
RANDOM_PHASE_ITERATIONS = 2000
# (VS f [Hz], zeta, K_p knob): Figs. 4.11-4.12 (5 Hz), 4.13 (2 Hz: b and d) and 4.9 (35, 40 Hz)
FAMILY2_RUNS = ((5.0, 0.05, 0), (5.0, 0.02, 0), (5.0, 0.01, 0), (5.0, 0.05, 9), (5.0, 0.02, 9),
                (5.0, 0.01, 9), (2.0, 0.05, 0), (2.0, 0.02, 9), (35.0, 0.05, 0), (40.0, 0.05, 0))
# family 7: the bearings' x_r (config/testbed.yaml, ps.bearing_reference_displacement, where
# its fit is documented) and the paper's two stiffnesses (3.3.1.1, Table 3.6)
BEARING_REFERENCE = 0.033                     # m
K_SMALL, K_SHAKING = 7000 * LB_PER_IN, 6000 * LB_PER_IN
PS_PEAK_BAND = (2.5, 5.5)                     # Hz, where the PS mode is looked for
FAMILY5_MULTISINE = ((5.0, 0.5, 100.0), (7.0, 0.7, 30.0), (10.0, 0.5, 100.0))
# family 8: ramp velocities [in/s] of the friction test (the triangle's 1 in amplitude)
FRICTION_VELOCITIES = (1.0, 2.0, 4.0)
RAMP_CORE = 0.5          # the middle half of each ramp is its constant-velocity part
# family 9: the knob settings (K_e, K_p) of 3.5.2.2 and the program-command amplitudes [in]
# (0.1 in: the characterisation scenario's, half of Fig. 3.34's 0.2 in, at which every
# setting trips on the program-command rate; 0.025 in: the small-amplitude reference)
KNOB_SETTINGS = ((1, 0), (2, 5), (1, 9))
CHARACTERISATION_AMPLITUDES = (0.1, 0.025)
MODELS = ('rig', 'model', 'eq_3_14', 'eq_3_13')     # family 9's runs of each test
MODEL_LABELS = {'rig': 'nonlinear plant, 100 lb friction (the rig)',
                'model': 'nonlinear model, eq. 3.4 (no friction)',
                'eq_3_14': 'linear, eq. 3.14', 'eq_3_13': 'linear, eq. 3.13 (no servovalve)'}
OIL_COLUMN_SEARCH = (15.0, 60.0)      # Hz, where u -> dP's oil-column peak is looked for


@dataclasses.dataclass(frozen=True)
class Case:
    family: int
    label: str
    base: str                       # scenario file in config/
    overrides: tuple                # (('node.parameter', value), ...)
    twin: tuple = ()                # overrides of a reference run (family 6: the linear plant)

    def scenario(self, overrides=None):
        base = yaml.safe_load((config_dir() / self.base).read_text())
        return _scenario_with(base, dict(self.overrides if overrides is None else overrides))


def _kp(knob):
    return ('/**.hydraulic.kp_knob', knob)


def saturation_label(f_hz, zeta_pct, knob, reading):
    return f'{f_hz:g} Hz, {zeta_pct:g} %, K_p knob {knob}; {reading}'


def cases():
    """Every case of the families, in their order."""
    out = []
    _, grid, _ = load_sweep(config_dir() / SWEEP_FILE)
    for fidelity in ('linear', 'nonlinear'):
        for row in grid:
            f, knob = row['ds_controller.vs.f_hz'], row['/**.hydraulic.kp_knob']
            out.append(Case(1, f'{f:g} Hz, K_p knob {knob}, {fidelity}', 'amd_only_1dof.yaml',
                            tuple(row.items()) + (('plant_sim.fidelity', fidelity),)))
    nonlinear = ('plant_sim.fidelity', 'nonlinear')
    for reading, amp, convention, phases in READINGS:
        table = (('signal_generator.table.amplitude', amp * G),
                 ('signal_generator.table.amplitude_convention', convention),
                 ('signal_generator.table.phases', phases))
        if phases == 'random':
            table += (('signal_generator.table.crest_iterations', RANDOM_PHASE_ITERATIONS),)
        for f, zeta, knob in FAMILY2_RUNS:
            out.append(Case(2, saturation_label(f, 100 * zeta, knob, reading), 'amd_only_1dof.yaml',
                            (('ds_controller.vs.f_hz', f), ('ds_controller.vs.zeta', zeta),
                             _kp(knob)) + table + (nonlinear,)))
    for f in (5.0, 10.0, 15.0, 20.0):
        out.append(Case(3, f'{f:g} Hz, design without servovalve', 'amd_only_1dof.yaml',
                        (('ds_controller.vs.f_hz', f), ('ds_controller.servovalve', False),
                         ('signal_generator.table.amplitude', 0.2 * G))))
    for kind, freqs, knobs in (('two_dof_realistic', (10.0, 20.0), (0,)),
                               ('two_dof_exaggerated', (3.0, 5.0, 10.0), (0, 9))):
        for f in freqs:
            for knob in knobs:
                out.append(Case(4, f'{kind[8:]} {f:g} Hz, K_p knob {knob}', 'amd_only_1dof.yaml',
                                (('ds_controller.vs.type', kind), ('ds_controller.vs.f_hz', f),
                                 _kp(knob), ('signal_generator.table.amplitude', 0.2 * G),
                                 nonlinear)))
    # the 3 Hz case's first peak comes out taller than the target: friction's part in it
    three = next(c for c in out if c.label == 'exaggerated 3 Hz, K_p knob 0')
    out.append(dataclasses.replace(three, label=three.label + ', friction off',
                                   overrides=three.overrides +
                                   (('plant_sim.amd.friction_force', 0.0),)))
    for f, amp, f_max in FAMILY5_MULTISINE:     # twin: the linear plant (the peaks' cause)
        common = (('ds_controller.vs.f_hz', f), ('signal_generator.table.amplitude', amp * G),
                  ('signal_generator.table.f_max', f_max))
        out.append(Case(5, f'{f:g} Hz VS, multisine {amp:g} g', 'ds_multisine.yaml',
                        common + (nonlinear,), twin=common + (('plant_sim.fidelity', 'linear'),)))
    for f, amp in ((5.0, 0.9), (7.0, 1.4), (7.0, 1.2), (10.0, 1.4)):
        out.append(Case(5, f'{f:g} Hz VS, El Centro {amp:g} g', 'ds_default.yaml',
                        (('ds_controller.vs.f_hz', f), ('signal_generator.table.amplitude',
                                                        amp * G), nonlinear)))
    for f in (1.0, 3.0):
        for knob in (0, 9):
            for amp, friction in ((0.001, True), (0.001, False), (0.01, True)):
                common = (('ds_controller.vs.f_hz', f), _kp(knob),
                          ('signal_generator.table.amplitude', amp * G),
                          ('signal_generator.table.periods', 3),
                          ('signal_generator.table.post_roll', TAIL_S + 12.0))
                fric = () if friction else (('plant_sim.amd.friction_force', 0.0),)
                out.append(Case(6, f'{f:g} Hz, K_p knob {knob}, {amp:g} g, friction '
                                   f'{"100 lb" if friction else "off"}', 'ds_multisine.yaml',
                                common + (nonlinear,) + fric,
                                twin=common + (('plant_sim.fidelity', 'linear'),)))
    # family 7: each test with the hysteretic bearings, its twin on linear bearings; K_H at its
    # small-amplitude 7000 lb/in in both (the imitated system's, as the paper's model)
    small = (('plant_sim.ps.horizontal_stiffness', K_SMALL), nonlinear)
    hysteretic = (('plant_sim.ps.bearing_reference_displacement', BEARING_REFERENCE),)
    for label, base, extra in (
            ('table 0.5 g multisine, AMD resting (Figs. 3.42, 3.52)', 'ps_characterisation.yaml',
             (('plant_sim.plant', 'amd_ps'), ('signal_generator.table.periods', 4))),
            ('AMD-driven 0.1 in multisine (3.5.4)', 'amd_characterisation.yaml',
             (('plant_sim.plant', 'amd_ps'), ('signal_generator.reference.periods', 4)))):
        out.append(Case(7, 'bearings: ' + label, base, extra + small + hysteretic,
                        twin=extra + small))
    for f, amp, f_max in FAMILY5_MULTISINE:
        common = (('ds_controller.vs.f_hz', f), ('signal_generator.table.amplitude', amp * G),
                  ('signal_generator.table.f_max', f_max)) + small
        out.append(Case(7, f'{f:g} Hz VS, multisine {amp:g} g', 'ds_multisine.yaml',
                        common + hysteretic, twin=common))
    for f, amp in ((5.0, 0.9), (7.0, 1.2), (10.0, 1.4)):
        common = (('ds_controller.vs.f_hz', f), ('signal_generator.table.amplitude', amp * G)) \
            + small
        out.append(Case(7, f'{f:g} Hz VS, El Centro {amp:g} g', 'ds_default.yaml',
                        common + hysteretic, twin=common))
    for v in FRICTION_VELOCITIES:
        out.append(Case(8, f'{v:g} in/s', 'load_cell_friction.yaml',
                        (('signal_generator.reference.frequency', v / 4.0),)))   # 1 in triangle
    out += model_cases()
    return out + table_cases()


def _knobs(ke, kp):
    return (('/**.hydraulic.ke_knob', ke), _kp(kp))


def model_cases():
    """Family 9 (3.5.2-3.5.4): each test on the nonlinear plant (the rig's stand-in), its twin
    the linear plant (eq. 3.14; `run_case` adds eq. 3.13 and, for the AMD alone and the
    table-driven tests, the nonlinear model without friction). The FRFs are of the last whole
    period: two for the AMD alone, three on the PS (its 3.9 Hz, 5 % mode's transient needs
    two)."""
    out = []
    programmed = (('signal_generator.reference.periods', 2),)
    shaken = (('signal_generator.table.periods', 2),)
    on_ps = (('plant_sim.plant', 'amd_ps'),)
    tests = [(f'AMD alone, knobs ({ke}, {kp}), u {a:g} in', 'amd_characterisation.yaml',
              _knobs(ke, kp) + (('signal_generator.reference.amplitude', a * INCH),)
              + programmed)
             for a in CHARACTERISATION_AMPLITUDES for ke, kp in KNOB_SETTINGS
             if a == CHARACTERISATION_AMPLITUDES[0] or kp == 0]
    tests += [(f'AMD alone, knobs ({ke}, {kp}), table 0.5 g', 'ps_characterisation.yaml',
               _knobs(ke, kp) + (('plant_sim.plant', 'amd_on_table'),) + shaken)
              for ke, kp in KNOB_SETTINGS if ke == 1]                           # Fig. 3.41
    tests += [(f'AMD on the PS, knobs ({ke}, {kp}), u 0.1 in', 'amd_characterisation.yaml',
               _knobs(ke, kp) + on_ps + (('signal_generator.reference.periods', 3),))
              for ke, kp in KNOB_SETTINGS if ke == 1]                       # Figs. 3.48-3.51
    tests.append(('AMD resting on the PS, knobs (1, 0), table 0.5 g', 'ps_characterisation.yaml',
                  _knobs(1, 0) + on_ps + (('signal_generator.table.periods', 3),)))  # Fig. 3.52
    for label, base, common in tests:
        out.append(Case(9, label, base, common + (('plant_sim.fidelity', 'nonlinear'),),
                        twin=common + (('plant_sim.fidelity', 'linear'),)))
    return out


def sampled_loop_prediction(result, freq, design=None):
    """The w -> force response the simulated loop should show on the linear plant (at `freq`)
    with the test's DS controller (`design`, default: designed again from its config).

    Everything runs at fs as the simulator does it (`ds_sim.amd.amd_sampled`: ZOH plant, the
    hydraulic loop closed on the sampled LVDT and dP) and the DS controller gives
    u_k = H_uw^d(z) w_k: ``F(z) = G_Fu(z) H_uw^d(z) + G_Fw(z)``, z = exp(j 2 pi f / fs).
    """
    plant_p, plant_g = result.resolved['plant_sim']
    amd, _ = testbed_models(plant_p, plant_g)
    loop = amd_sampled(amd, hydraulic_gains(*result.resolved['hydraulic_controller']),
                       result.fs, servovalve=plant_p['servovalve'])
    iy = loop.output_labels.index('force')
    z = np.exp(2j * math.pi * np.asarray(freq) / result.fs)
    g = loop[iy, :](z)
    if design is None:
        design = build_ds_controller(*result.resolved['ds_controller']).design
    return np.squeeze(g[0, 0]) * np.squeeze(design.discrete(z)) + np.squeeze(g[0, 1])


def _decimated(x, fs, every=4):
    return np.asarray(x[::every]), fs / every


def run_case(case):
    """Run a case; returns a dict of what the report needs (never raises for a failed run)."""
    out = {'case': case, 'status': 'failed', 'reason': ''}
    try:
        result = run_scenario(case.scenario())
        if case.family == 7 and case.label.startswith('bearings: '):
            twin = run_scenario(case.scenario(case.twin))
            out.update(status=result.status, reason=result.reason, **_bearing_test(result, twin))
            return out
        if case.family == 8:
            out.update(status=result.status, reason=result.reason, **_friction_test(result))
            return out
        if case.family == 9:
            out.update(status=result.status, reason=result.reason, **_model_runs(case, result))
            return out
        if case.family == 10:
            twin = run_scenario(case.scenario(case.twin))
            out.update(status=result.status, reason=result.reason, **_table_test(result, twin))
            return out
        out.update(status=result.status, reason=result.reason, fs=result.fs)
        valve = result.channel('valve_command')
        out['valve'] = _decimated(valve, result.fs)
        out['valve_peak_v'] = float(np.max(np.abs(valve)))
        limit = result.resolved['hydraulic_controller'][0]['valve_saturation']
        out['saturated_pct'] = 100.0 * float(np.mean(np.abs(valve) >= SATURATED * limit))
        if case.family == 2:     # the table, built once for both (its crest iterations cost)
            excitation = build_excitation(*result.resolved['signal_generator'])
            out.update(_saturation_spells(result, valve, limit, excitation))
        if result.status != 'finished':
            return out
        if case.family == 2:
            out.update(_valve_split(result, valve, excitation))
        frfs = frf_cases(result)
        if frfs:
            e, mag, ph, band, est, H, V = compare_frf(result, frfs[0])
            vs_f = float(build_vs(*result.resolved['ds_controller']).natural_frequencies()[0])
            out.update(freq=est.freq, H=H, V=V, e=e, mag_db=mag.max, phase_deg=ph.max,
                       band=band)
            if case.family in (5, 7):     # on the PS: the imitated system's two modes
                out['modes'] = mode_peaks(H, V, est.freq)
            elif 0.7 * vs_f >= est.freq[0]:        # the peak's neighbourhood was excited
                out['peak'] = peak_errors(H, V, est.freq, vs_f, 0.3 * vs_f)
            if case.family == 4:          # both modes of the 2-DOF VS, each within 25 %
                out['vs_modes'] = [peak_errors(H, V, est.freq, float(f), 0.25 * float(f))
                                   for f in build_vs(*result.resolved['ds_controller'])
                                   .natural_frequencies() if 1.25 * f <= est.freq[-1]]
            third = (est.freq >= 2.8 * vs_f) & (est.freq <= 3.2 * vs_f)
            if case.family == 2 and third.any():
                out['third_harmonic_db'] = float(np.max(20 * np.log10(np.abs(H[third]) /
                                                                      np.abs(V[third]))))
            if case.family == 1 and result.resolved['plant_sim'][0]['fidelity'] == 'linear':
                m = (est.freq >= band[0]) & (est.freq <= band[1])
                design = build_ds_controller(*result.resolved['ds_controller']).design
                P = sampled_loop_prediction(result, est.freq, design)
                out['e_predicted'] = float(np.max(np.abs(P[m] - V[m])) / np.max(np.abs(V[m])))
                out['e_design'] = matching_error(design, sampled=True)
        if case.family in (5, 7):
            out.update(_time_histories(result))
        if case.family == 6:
            out.update(_limit_cycle(result, run_scenario(case.scenario(case.twin))))
        if case.family == 5 and case.twin:
            out.update(_twin_modes(run_scenario(case.scenario(case.twin))))
        if case.family == 7:
            out.update(_linear_bearings_twin(result, run_scenario(case.scenario(case.twin)), out))
    except (ParameterError, ValueError, KeyError) as exc:
        out['reason'] = f'{type(exc).__name__}: {exc}'
    return out


def _saturation_spells(result, valve, limit, excitation):
    """How the valve saturates over the test: the share of the VS's cycles (windows of
    1/f_VS from the first table sample on) holding a saturated sample, the longest run of such
    cycles [s], the peak force the VS would transmit under this table motion [N] (the target
    the AMD must deliver), the interlock's force limit (the actuator's 24.5 kN rating) and the
    force of the supply, A_p (P_S - P_R) [N]; `excitation`: the test's."""
    vs = build_vs(*result.resolved['ds_controller'])
    period = int(round(result.fs / float(vs.natural_frequencies()[0])))
    start = excitation.signals['table'].metadata['start_index']
    sat = np.abs(valve[start:]) >= SATURATED * limit
    cycles = sat[:sat.size // period * period].reshape(-1, period).any(axis=1)
    longest = run = 0
    for hit in cycles:
        run = run + 1 if hit else 0
        longest = max(longest, run)
    vs_d = control.c2d(vs.ss(), 1.0 / result.fs, 'zoh')      # the simulator holds its inputs
    force = control.forced_response(vs_d, U=excitation.table).outputs
    params, groups = result.resolved['ds_controller']
    amd, _ = testbed_models(*result.resolved['plant_sim'])
    return {'saturated_cycles_pct': 100.0 * float(np.mean(cycles)) if cycles.size else 0.0,
            'longest_saturation_s': longest * period / result.fs,
            'vs_force_peak': float(np.max(np.abs(force))),
            'force_rating': interlock_limits(groups, testbed_models(params, groups)[0],
                                             params['bench_mode']).force,
            'force_supply': interlock_rating(amd).force}


def _valve_split(result, valve, excitation):
    """Peaks [V] of the valve command's part within 0.8-1.2 f_VS (the VS resonance) and of
    the rest, over the whole periods after the first (which holds the fade-in); `excitation`:
    the test's."""
    table = excitation.signals['table'].metadata
    n, periods = table['period_samples'], table['periods'] - 1
    start = table['start_index'] + n
    x = valve[start:start + periods * n]
    f_vs = float(build_vs(*result.resolved['ds_controller']).natural_frequencies()[0])
    freq = np.fft.rfftfreq(x.size, 1.0 / result.fs)
    spectrum = np.fft.rfft(x)
    band = np.fft.irfft(np.where(np.abs(freq / f_vs - 1.0) <= 0.2, spectrum, 0.0), x.size)
    return {'valve_band_peak_v': float(np.max(np.abs(band))),
            'valve_rest_peak_v': float(np.max(np.abs(x - band)))}


def _time_histories(result):
    """Figs. 4.20-4.21: PS acceleration against the imitated system, AMD force against the VS
    force for the measured acceleration, raw and 6-pole 25 Hz zero-phase low-passed."""
    m = ds_metrics(result)
    filtered = butter_filtfilt(m['force_amd'], 25.0, result.fs)
    pairs = {'ps_accel': (m['ps_accel'], m['ps_accel_imitated']),
             'force': (m['force_amd'], m['force_vs']),
             'force_25hz': (filtered, m['force_vs'])}
    out = {}
    for name, (x, t) in pairs.items():
        out[f'{name}_j2'] = nrmse_j2(x, t)
        out[f'{name}_j3'] = peak_error_j3(x, t)
        out[f'{name}_series'] = (_decimated(x, result.fs)[0], _decimated(t, result.fs)[0])
    out['force_delay_ms'] = 1e3 * estimate_delay(m['force_vs'], m['force_amd'], result.fs,
                                                 max_lag_s=0.05)
    out['series_fs'] = result.fs / 4
    return out


def _period_frf(result, signal, u, outputs, skip=1):
    """The period-synchronous FRF (`periodic_frf`) of a test whose generator's `signal`
    ('table' or 'reference') is a multisine, from the samples `u` to the channels `outputs`,
    the first `skip` periods left out (None: all but the last)."""
    meta = build_excitation(*result.resolved['signal_generator']).signals[signal].metadata
    return periodic_frf(u, np.column_stack([result.channel(c) for c in outputs]),
                        meta['period_samples'], meta['excited_bins'],
                        meta['periods'] - 1 if skip is None else skip, result.fs,
                        meta['first_period_start'])


def _ps_peak(result, inp, model_input):
    """The PS mode of a characterisation test: its peak frequency [Hz] and height in the
    a_g (or u) -> PS acceleration response (period-synchronous, parabola through the three dB
    values at the top), and the K_H [N/m] of the linear model (eq. 3.16, linear bearings,
    the test's gains) whose peak is there."""
    u = result.program_command if inp == 'program_command' else result.channel(inp)
    est = _period_frf(result, 'table' if inp == 'table_accel' else 'reference', u,
                      ['ps_accel'])
    f_peak, height = parabolic_peak(est.freq, np.squeeze(est.H), PS_PEAK_BAND)
    amd, ps = testbed_models(*result.resolved['plant_sim'])
    gains = hydraulic_gains(*result.resolved['hydraulic_controller'])
    fine = np.linspace(*PS_PEAK_BAND, 3001)

    def model_peak(k):
        sys = amd_ps_linear(amd, ps.replace(horizontal_stiffness=k,
                                            bearing_reference_displacement=0.0), gains)
        g = sys[sys.output_labels.index('ps_accel'), sys.input_labels.index(model_input)]
        return fine[np.argmax(np.abs(np.squeeze(g(2j * math.pi * fine))))] - f_peak

    # within 3000-9000 lb/in the model's peak stays inside PS_PEAK_BAND for both inputs
    k = scipy.optimize.brentq(model_peak, 3000 * LB_PER_IN, 9000 * LB_PER_IN,
                              xtol=0.5 * LB_PER_IN)
    return f_peak, height, float(k)


def parabolic_peak(freq, H, band):
    """The largest peak of |H| within `band` [Hz] on evenly spaced lines `freq`: its frequency
    [Hz] and height, from the parabola through the dB values of the top line and its two
    neighbours (a line's fraction of resolution). (nan, nan) when the maximum is at the
    band's edge, which is no peak."""
    freq, mag = np.asarray(freq), np.abs(np.asarray(H))
    inside = np.flatnonzero((freq >= band[0]) & (freq <= band[1]))
    i = inside[np.argmax(mag[inside])]
    if i in (inside[0], inside[-1]) or i in (0, freq.size - 1):
        return math.nan, math.nan
    ym, y0, yp = 20.0 * np.log10(mag[i - 1:i + 2])
    delta = 0.5 * (ym - yp) / (ym - 2.0 * y0 + yp)
    return (float(freq[i] + delta * (freq[1] - freq[0])),
            float(10.0 ** ((y0 - 0.25 * (ym - yp) * delta) / 20.0)))


def _bearing_test(result, twin):
    """Family 7's characterisation tests: the equivalent K_H of the test with the hysteretic
    bearings, scaled by the small-amplitude K_H over that of its twin on linear bearings (the
    estimate's own bias, 1-3 %, cancels), and the PS peak height against the twin's (lower:
    more damping)."""
    model_input = 'u' if 'reference' in build_excitation(
        *result.resolved['signal_generator']).signals else 'a_g'
    inp = 'program_command' if model_input == 'u' else 'table_accel'
    if result.status != 'finished' or twin.status != 'finished':
        return {'reason': result.reason or twin.reason}
    f, height, k = _ps_peak(result, inp, model_input)
    f_lin, height_lin, k_lin = _ps_peak(twin, inp, model_input)
    return {'ps_peak_hz': f, 'ps_peak_hz_linear': f_lin, 'k_raw': k, 'k_raw_linear': k_lin,
            'k_equivalent': K_SMALL * k / k_lin, 'peak_ratio': height / height_lin,
            'ps': testbed_models(*result.resolved['plant_sim'])[1]}


def mode_peaks(H, V, freq, band=(1.0, 20.0), modes=2):
    """`PeakErrors` at each of the first `modes` resonances of the target |V| in `band` [Hz]
    (its local maxima, lowest first), each measured within 25 % of the target's frequency:
    the imitated system of a 1-DOF VS on the PS has two (for the 5 Hz VS, 3.4 and 7 Hz), which
    a window around f_VS alone can miss."""
    mag, freq = np.abs(V), np.asarray(freq)
    inside = np.flatnonzero((freq >= band[0]) & (freq <= band[1]))
    tops = [i for i in inside[1:-1] if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]]
    return [peak_errors(H, V, freq, float(freq[i]), 0.25 * float(freq[i])) for i in tops[:modes]]


def _twin_modes(twin):
    """A twin run's `twin_status` and `twin_reason`, and its `twin_modes` (`mode_peaks`) and
    `twin_H` where it finished."""
    out = {'twin_status': twin.status, 'twin_reason': twin.reason}
    frfs = frf_cases(twin) if twin.status == 'finished' else []
    if frfs:
        _, _, _, _, est, H, V = compare_frf(twin, frfs[0])
        out.update(twin_modes=mode_peaks(H, V, est.freq), twin_H=H)
    return out


def _linear_bearings_twin(result, twin, out):
    """Family 7's DS tests: the same test on linear bearings (its VS peak error and time
    histories), and the measured VS peak against the imitated system with K_H = 6000 lb/in
    (the paper's value under shaking) instead of the small-amplitude 7000."""
    extra = _twin_modes(twin)
    if twin.status == 'finished':
        extra.update({f'twin_{k}': v for k, v in _time_histories(twin).items()
                      if not k.endswith('_series') and k != 'series_fs'})
    if result.status != 'finished':
        return extra
    plant_p, plant_g = result.resolved['plant_sim']
    _, ps = testbed_models(plant_p, plant_g)
    vs = build_vs(*result.resolved['ds_controller'])
    softer = imitated_two_dof(vs, ps.replace(horizontal_stiffness=K_SHAKING,
                                             bearing_reference_displacement=0.0))
    # the PS acceleration against the imitated system with 6000 lb/in: what of the mismatch
    # the bearings' stiffness under shaking explains
    extra['ps_accel_j2_6000'] = nrmse_j2(result.channel('ps_accel'), _simulate(
        softer, result.channel('table_accel'), result.fs)[:, 0])
    if 'modes' in out:
        V6 = np.squeeze(control.c2d(softer[0, 0], 1.0 / result.fs, 'zoh')(
            np.exp(2j * math.pi * out['freq'] / result.fs)))
        extra['modes_6000'] = mode_peaks(out['H'], V6, out['freq'])
        extra['V_6000'] = V6
    return extra


def _friction_test(result):
    """Family 8 (Fig. 3.33): on the middle half of each ramp of the triangle program command
    (constant velocity), the friction each reading sees, half the difference of its means on
    the rising and the falling ramps [N]; and each reading's peak over the test (the corners'
    acceleration effects add to the friction there). Series decimated for the figure."""
    if result.status != 'finished':
        return {}
    excitation = build_excitation(*result.resolved['signal_generator'])
    meta = excitation.signals['reference'].metadata
    amd, _ = testbed_models(*result.resolved['plant_sim'])
    u = result.program_command
    dp = amd.piston_area * result.channel('delta_p')
    lc = result.channel('load_cell')
    rate = np.gradient(u) * result.fs
    half = int(round(0.5 * result.fs / meta['frequency']))        # samples per ramp
    core = int(RAMP_CORE * half / 2)
    sign = np.sign(np.round(rate / (0.5 * np.max(np.abs(rate)))))
    window = np.ones(2 * core + 1, dtype=bool)       # `core` samples of one sign either side
    rise, fall = (scipy.ndimage.binary_erosion(sign == s, window) for s in (1.0, -1.0))
    out = {'velocity': float(np.mean(rate[rise]))}
    for name, x in (('dp', dp), ('lc', lc)):
        out[f'friction_{name}'] = 0.5 * float(np.mean(x[rise]) - np.mean(x[fall]))
        out[f'peak_{name}'] = float(np.max(np.abs(x)))
    x = result.channel('lvdt')
    out['loop_series'] = tuple(_decimated(v, result.fs, 2)[0] for v in (x, dp, lc))
    return out


def _characterisation_frf(result):
    """Family 9: the period-synchronous FRFs of a characterisation test from its input (the
    program command u, or the table's a_g when u = 0) to each of lvdt, delta_p, amd_accel
    (and ps_accel on the PS), from its last whole period (the simulation is deterministic:
    the others are the transient): (input, freq, {output: H})."""
    excitation = build_excitation(*result.resolved['signal_generator'])
    name = 'reference' if 'reference' in excitation.signals else 'table'
    u = result.program_command if name == 'reference' else result.channel('table_accel')
    outputs = [c for c in ('lvdt', 'delta_p', 'amd_accel', 'ps_accel') if c in result.channels]
    est = _period_frf(result, name, u, outputs, skip=None)
    return ('u' if name == 'reference' else 'a_g'), est.freq, dict(zip(outputs, est.H.T))


FAMILY9_BANDS = {'err': (1.0, math.inf), 'low': (1.0, 10.0), 'high': (20.0, math.inf)}   # Hz


def _model_runs(case, rig):
    """Family 9: the test on the nonlinear plant (`rig`, the rig's stand-in, its 100 lb
    friction included), its twins on the linear plant with (eq. 3.14) and without (eq. 3.13)
    the servovalve and, for the AMD alone and the table-driven tests, on the nonlinear model
    without friction (eq. 3.4 with the servovalve, as the paper's: 3.2.2.1).

    Per run m: its status (``m_status``), the oil-column peak of its delta_p response
    (``m_oil_hz``, ``m_oil``; nan in every run where eq. 3.14 has none) and on the PS its
    mode in the ps_accel one (``m_ps_hz``); per model m and output o: the rms of
    20 log10 |H_m / H_rig| over `FAMILY9_BANDS` (``m_o_err_db``, ``m_o_low_db``,
    ``m_o_high_db``) and the J2 [%] of its lvdt, delta_p and valve command against the rig's
    (``m_o_j2``); the FRFs (``frf``)."""
    overrides = {'rig': case.overrides, 'eq_3_14': case.twin,
                 'eq_3_13': case.twin + (('plant_sim.servovalve', False),)}
    plant = rig.resolved['plant_sim'][0]['plant']
    if plant == 'amd_on_table' or 'table' in build_excitation(
            *rig.resolved['signal_generator']).signals:
        overrides['model'] = case.overrides + (('plant_sim.amd.friction_force', 0.0),)
    results = {m: rig if m == 'rig' else run_scenario(case.scenario(o))
               for m, o in overrides.items()}
    out = {f'{m}_status': r.status for m, r in results.items()}
    out['piston_area'] = testbed_models(*rig.resolved['plant_sim'])[0].piston_area
    done = {m: r for m, r in results.items() if r.status == 'finished'}
    if 'rig' not in done:
        return out
    frf = {m: _characterisation_frf(r) for m, r in done.items()}
    out['input'] = frf['rig'][0]
    out['frf'] = {m: (freq, H) for m, (_, freq, H) in frf.items()}
    freq, rig_H = out['frf']['rig']
    # the oil column is a pole pair of eq. 3.14: where its ΔP response has no peak in the
    # band (the resting test), a run's ΔP peak there is not one and none is reported
    column = 'eq_3_14' not in done or not math.isnan(
        parabolic_peak(freq, out['frf']['eq_3_14'][1]['delta_p'], OIL_COLUMN_SEARCH)[0])
    for m, (_, H) in out['frf'].items():
        out[f'{m}_oil_hz'], out[f'{m}_oil'] = (
            parabolic_peak(freq, H['delta_p'], OIL_COLUMN_SEARCH) if column else
            (math.nan, math.nan))
        if 'ps_accel' in H:
            out[f'{m}_ps_hz'] = parabolic_peak(freq, H['ps_accel'], PS_PEAK_BAND)[0]
        if m == 'rig':
            continue
        for o in H:
            for key, (lo, hi) in FAMILY9_BANDS.items():
                out[f'{m}_{o}_{key}_db'] = rms_db_error(freq, H[o], rig_H[o], lo, hi)
        for o in ('lvdt', 'delta_p', 'valve_command'):
            out[f'{m}_{o}_j2'] = nrmse_j2(done[m].channel(o), rig.channel(o))
    return out


def _limit_cycle(result, linear):
    """Fig. 4.24: the part of the program command the linear plant does not explain,
    d = u - u_linear, over the last `TAIL_S` seconds, long after the excitation stopped: a
    self-sustained oscillation persists there, a forced difference has died out. Returns its
    rms [m] and dominant frequency [Hz], and u, u_linear (decimated) for the figure."""
    u, u_lin = result.program_command, linear.program_command
    d = u[-int(TAIL_S * result.fs):] - u_lin[-int(TAIL_S * result.fs):]
    f, p = scipy.signal.welch(d, result.fs, nperseg=d.size)
    return {'u_oscillation_rms': float(np.sqrt(np.mean(d ** 2))),
            'u_oscillation_hz': float(f[np.argmax(p)]),
            'u_series': (_decimated(u, result.fs)[0], _decimated(u_lin, result.fs)[0]),
            'series_fs': result.fs / 4}


# --------------------------------------------------------------------------- checks
def _by(results, family):
    return [r for r in results if r['case'].family == family]


def _find(results, family, *words):
    found = [r for r in _by(results, family) if all(w in r['case'].label for w in words)]
    if len(found) != 1:
        raise KeyError(f'family {family}: {len(found)} cases match {words}')
    return found[0]


def _grid_key(row):
    return (float(row['ds_controller.vs.f_hz']), int(row['/**.hydraulic.kp_knob']))


def checks(results, sweep_rows):
    """[(family, what, passed, detail)]: the acceptance of the analysis issue, for the families
    in `results`; `sweep_rows`: family 1's table as `ds-sweep` wrote it."""
    out = []

    def check(family, what, passed, detail):
        out.append((family, what, bool(passed), detail))

    for r in _by(results, 1):
        if not r['case'].label.endswith(', linear'):
            continue
        ok = r['status'] == 'finished' and 'e' in r
        check(1, f"{r['case'].label}: e equals the sampled-loop prediction (+-0.1 points) and "
              "is within the design-stage sampled-loop error of the core issue",
              ok and abs(r['e'] - r['e_predicted']) <= 0.001 and r['e'] <= r['e_design'],
              f"e = {100 * r['e']:.2f} %, predicted {100 * r['e_predicted']:.2f} %, design "
              f"stage {100 * r['e_design']:.2f} %" if ok else r['status'] + ' ' + r['reason'])
    if sweep_rows:
        linear = {_grid_key(dict(r['case'].overrides)): r.get('e', math.nan)
                  for r in _by(results, 1) if r['case'].label.endswith(', linear')}
        mismatched = [key for key, e in ((_grid_key(row), row.get('frf_complex_error_pct'))
                                         for row in sweep_rows)      # results.csv's unit: %
                      if e is None or not math.isclose(e / 100, linear.get(key, math.nan),
                                                       rel_tol=1e-5)]
        check(1, f'ds-sweep of the {len(sweep_rows)} runs: its table matches the per-run '
              'results (6 significant digits)', len(sweep_rows) == len(linear) and not mismatched,
              f'{len(sweep_rows)} rows, mismatched (f_hz, kp_knob): {mismatched or "none"}')
    labelled = {r['case'].label: r for r in _by(results, 2)}
    for knob in (0, 9) if labelled else ():
        runs = [labelled[saturation_label(5, z, knob, DEFAULT_READING)] for z in (5, 2, 1)]
        sat = [r['saturated_pct'] for r in runs]
        check(2, f'K_p knob {knob}: the valve saturates at 2 % and 1 % VS damping, not at 5 %',
              sat[0] == 0.0 and sat[1] > 0.0 and sat[2] > 0.0,
              'saturated ' + ', '.join(f'{s:.2f} %' for s in sat) + ' of the samples; peaks '
              + ', '.join(f"{r['valve_peak_v']:.2f} V" for r in runs))
        ratio = [r['peak'].peak_F / r['peak'].peak_V if 'peak' in r else math.nan for r in runs]
        check(2, f'K_p knob {knob}: the resonant peak (measured/target) drops as damping drops',
              ratio[0] > ratio[1] > ratio[2],
              'measured/target peak ' + ', '.join(f'{x:.3f}' for x in ratio))
    for f in (1, 3) if _by(results, 6) else ():
        osc = {(knob, fr): _find(results, 6, f'{f} Hz', f'knob {knob}', '0.001 g', fr).get(
            'u_oscillation_rms', math.nan) for knob in (0, 9) for fr in ('100 lb', 'off')}
        check(6, f'{f} Hz VS, 0.001 g, friction on: the u oscillation is smaller with K_p knob 9 '
              'than with knob 0', osc[(9, '100 lb')] < osc[(0, '100 lb')],
              f"rms {1e3 * osc[(0, '100 lb')]:.4f} mm (knob 0), "
              f"{1e3 * osc[(9, '100 lb')]:.4f} mm (knob 9)")
        worst_off = max(osc[(0, 'off')], osc[(9, 'off')])
        check(6, f'{f} Hz VS, 0.001 g: no oscillation with friction off (< 5 % of friction on, '
              'knob 0)', worst_off < 0.05 * osc[(0, '100 lb')],
              f'rms {1e3 * worst_off:.5f} mm at most with friction off')
    out += [(9, what, ok, detail) for what, ok, detail in model_checks(_by(results, 9))]
    for r in results:       # a trip is a result (reported in the tables), an error is not
        if r['case'].family in (3, 4, 5, 7, 8, 9) and r['status'] not in ('finished', 'tripped'):
            check(r['case'].family, f"{r['case'].label} runs", False,
                  f"{r['status']}: {r['reason']}")
    return out


# --------------------------------------------------------------------------- readings
# The five statements of section 4.4 a reading of the paper's "0.5 g" must reproduce together,
# and the bounds of agreement (docs/reproduction_notes.md, family 2)
STATEMENTS = (
    '5 % VS: "the valve command is only at 50% of saturation" (4.4.1.1, Figs. 4.11b, 4.12b)',
    '2 % VS: "the valve command just saturates" (4.4.1.1, Figs. 4.11d, 4.12d)',
    '1 % VS: "saturates over significant periods of time", the peak "significantly less", '
    '"a significant third harmonic" (4.4.1.1, Fig. 4.12e-f, K_p knob 9)',
    '2 Hz VS: "The valve command saturates over significant durations" (4.4.1.1, Fig. 4.13b, d)',
    '35, 40 Hz VS at 0.5 g match the target (4.4.1, Fig. 4.9): within the 5.5 kip actuator '
    '(Table 3.1)')
HALF_VALVE = (40.0, 60.0)    # valve peak [% of saturation] that is "50 %"
JUST_SATURATES = 10.0        # at most this % of the VS cycles saturated
LONG_SATURATION = 20.0       # at least this % of the VS cycles saturated
MUCH_LOWER_PEAK = 0.8        # measured/target resonant peak at most this (-1.9 dB)
AGREES, QUALITATIVELY, DISAGREES = 'agrees', 'agrees qualitatively', 'disagrees'


def _spell(r):
    if r['status'] != 'finished':
        return f"{r['status']} ({r['reason']})"
    return (f"{r['saturated_cycles_pct']:.1f} % of the cycles saturated, longest "
            f"{r['longest_saturation_s']:.1f} s")


def statement_verdicts(runs):
    """[(measured, verdict)] for each of `STATEMENTS`, from one reading's family-2 results
    `runs` = {(VS f [Hz], zeta [%], K_p knob): result}."""
    def done(*keys):
        return all(runs[k]['status'] == 'finished' for k in keys)

    def cycles(key):
        return runs[key]['saturated_cycles_pct']

    def ratio(key):
        p = runs[key].get('peak')
        return p.peak_F / p.peak_V if p is not None else math.nan

    out = []
    five = [(5, 5, 0), (5, 5, 9)]
    use = [100.0 * runs[k]['valve_peak_v'] / 10.0 for k in five]
    unsaturated = done(*five) and all(runs[k]['saturated_pct'] == 0.0 for k in five)
    out.append(('valve peak ' + ', '.join(f'{u:.0f} %' for u in use) + ' (knob 0, 9)'
                + ('' if done(*five) else '; ' + _spell(runs[five[0]])),
                AGREES if unsaturated and all(HALF_VALVE[0] <= u <= HALF_VALVE[1] for u in use)
                else QUALITATIVELY if unsaturated else DISAGREES))
    two = [(5, 2, 0), (5, 2, 9)]
    saturating = done(*two) and all(cycles(k) > 0.0 for k in two)
    growth = ', '.join(f"x{runs[b]['valve_peak_v'] / runs[a]['valve_peak_v']:.2f}"
                       for a, b in zip(five, two))
    out.append((f'valve peak {growth} the 5 %\'s; ' +
                '; '.join(f'knob {k[2]}: ' + _spell(runs[k]) for k in two),
                AGREES if saturating and unsaturated and
                all(cycles(k) <= JUST_SATURATES for k in two)
                else QUALITATIVELY if saturating else DISAGREES))
    one, two9, five9 = (5, 1, 9), (5, 2, 9), (5, 5, 9)
    if done(one, two9, five9):
        h3 = [runs[k].get('third_harmonic_db', math.nan) for k in (five9, one)]
        worse = cycles(one) > cycles(two9) and ratio(one) < ratio(two9) and h3[1] > h3[0]
        out.append((_spell(runs[one]) + f'; peak {ratio(one):.2f} of the target; 3rd harmonic '
                    f'{h3[1]:+.0f} dB over the target (5 %: {h3[0]:+.0f} dB)',
                    AGREES if worse and cycles(one) >= LONG_SATURATION
                    and ratio(one) <= MUCH_LOWER_PEAK else QUALITATIVELY if worse else DISAGREES))
    else:
        out.append((_spell(runs[one]), DISAGREES))
    slow = [(2, 5, 0), (2, 2, 9)]
    out.append(('; '.join(f'{k[1]} %, knob {k[2]}: ' + _spell(runs[k]) for k in slow),
                AGREES if done(*slow) and all(cycles(k) >= LONG_SATURATION for k in slow)
                else QUALITATIVELY if done(*slow) and any(cycles(k) > 0.0 for k in slow)
                else DISAGREES))
    fast = [runs[(f, 5, 0)] for f in (35, 40)]
    force = [r['vs_force_peak'] for r in fast]
    finished = all(r['status'] == 'finished' for r in fast)
    out.append(('target force ' + ', '.join(f'{x / 1e3:.1f} kN' for x in force)
                + f" (rating {fast[0]['force_rating'] / 1e3:.1f} kN, A_p P_S "
                f"{fast[0]['force_supply'] / 1e3:.1f} kN); runs: " + ', '.join(
                    r['status'] if r['status'] == 'finished' else
                    f"{r['status']} ({r['reason'].split(' at sample')[0]})" for r in fast),
                AGREES if finished and all(x <= r['force_rating'] for x, r in zip(force, fast))
                else QUALITATIVELY if all(x <= r['force_supply'] for x, r in zip(force, fast))
                else DISAGREES))
    return out


def _trips(runs, keys):
    return [f"{k[0]:g} Hz {k[1]:g} % knob {k[2]}: {runs[k]['status']} on "
            f"{runs[k]['reason'].split(' at sample')[0]}"
            for k in keys if runs[k]['status'] != 'finished']


def reading_causes(runs):
    """For each of `STATEMENTS`, what one reading's family-2 results `runs` measure of why
    it may fail: the trips, the valve's growth from 5 to 2 % (the table motion only scales
    it), the target force against the rating."""
    five, two = [(5, 5, 0), (5, 5, 9)], [(5, 2, 0), (5, 2, 9)]
    growth = ', '.join(f"x{runs[b]['valve_peak_v'] / runs[a]['valve_peak_v']:.2f}"
                       for a, b in zip(five, two))
    pair = (f'the valve peak grows {growth} from 5 to 2 % (knob 0, 9), where 50 % at 5 % and '
            f'saturation at 2 % need x{100.0 / HALF_VALVE[1]:.2f} or more; the reading only '
            'scales the table motion')
    if any(runs[k]['saturated_pct'] > 0.0 for k in five):
        pair = ('the 5 % valve saturates already: the table motion of the reading is too large '
                'for statements 1 and 2')
    fast = [(35, 5, 0), (40, 5, 0)]
    force = ', '.join(f"{runs[k]['vs_force_peak'] / 1e3:.1f}" for k in fast)
    texts = [[pair], [pair], [], [], [f'the target force ({force} kN) is proportional to '
                                      'the table motion of the reading']]
    for i, keys in enumerate((five, two, [(5, 1, 9), (5, 2, 9)], [(2, 5, 0), (2, 2, 9)], fast)):
        texts[i] = _trips(runs, keys) + texts[i]
        if not texts[i]:
            texts[i] = ['the table motion of the reading: saturation grows with it (the '
                        'readings\' rows)']
    return ['; '.join(t) for t in texts]


def readings_table(results):
    """Markdown rows [statement (in its first row), reading, measured, verdict, cause] of every
    reading in `results` (the cause where the verdict is not `AGREES`)."""
    by_reading = {}
    for r in _by(results, 2):
        o = dict(r['case'].overrides)
        key = (o['ds_controller.vs.f_hz'], round(100 * o['ds_controller.vs.zeta']),
               o['/**.hydraulic.kp_knob'])
        by_reading.setdefault(r['case'].label.split('; ')[1], {})[key] = r
    rows = []
    verdicts = {reading: statement_verdicts(runs) for reading, runs in by_reading.items()}
    causes = {reading: reading_causes(runs) for reading, runs in by_reading.items()}
    for i, statement in enumerate(STATEMENTS):
        for j, (reading, found) in enumerate(verdicts.items()):
            rows.append([statement if j == 0 else '', reading, *found[i],
                         '' if found[i][1] == AGREES else causes[reading][i]])
    return rows


# --------------------------------------------------------------------------- families 7, 8
BEARING_STATEMENTS = (
    'AMD-driven tests: K_H "about 7000lb/in" (3.3.1.1)',
    'shake-table tests: K_H "closer to 6000lb/in" (3.3.1.1; the fit)',
    'damping "increases with increasing amplitude of motion" (3.3.1.1)',
    'Fig. 4.19: the VS peak "a little off (in the order of 0.5Hz)" (4.5.2)',
    'Figs. 4.20-4.21: the PS acceleration mismatches (bearings), the AMD force matches the '
    'VS force (4.5.3)')
STIFFNESS_TOLERANCE = 0.05       # agrees within 5 % of the paper's K_H, qualitatively 10 %
SHIFT_RANGE = (0.25, 0.75)       # Hz: "in the order of 0.5Hz"
NO_SHIFT = 0.15                  # Hz: the linear-bearing twin's shift counts as none below
CYCLE_AMPLITUDES = (0.001, 0.005, 0.02)   # m: the bearing model's loops in the table


def _largest_shift(modes):
    return max((p.freq_error_hz for p in modes), key=abs) if modes else math.nan


def bearing_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 7."""
    runs = _by(results, 7)
    out = []
    tests = {key: next((r for r in runs if key in r['case'].label), None)
             for key in ('AMD-driven', 'table 0.5 g')}
    for key, paper in (('AMD-driven', K_SMALL), ('table 0.5 g', K_SHAKING)):
        r = tests[key]
        if r is None or 'k_equivalent' not in r:
            out.append(('not run' if r is None else f"{r['status']} {r['reason']}", DISAGREES,
                        ''))
            continue
        k, rel = r['k_equivalent'], abs(r['k_equivalent'] / paper - 1.0)
        verdict = (AGREES if rel <= STIFFNESS_TOLERANCE else
                   QUALITATIVELY if rel <= 2 * STIFFNESS_TOLERANCE else DISAGREES)
        out.append((f"{k / LB_PER_IN:.0f} lb/in (PS peak {r['ps_peak_hz']:.2f} Hz, linear "
                    f"bearings {r['ps_peak_hz_linear']:.2f} Hz)", verdict,
                    '' if verdict == AGREES else 'not established'))
    done = [tests[k] for k in ('AMD-driven', 'table 0.5 g')]
    if all(r is not None and 'peak_ratio' in r for r in done):
        ps = done[1]['ps']
        xi = [bearing_cycle(ps, a)[2] for a in CYCLE_AMPLITUDES]
        ratios = [r['peak_ratio'] for r in done]
        rising = all(b > a for a, b in zip(xi, xi[1:])) and ratios[1] < ratios[0]
        out.append(('hysteretic damping ratio ' + ', '.join(
            f'{100 * x:.1f} %' for x in xi) + ' at ' + ', '.join(
            f'{1e3 * a:g}' for a in CYCLE_AMPLITUDES) + ' mm; PS peak / linear bearings\' '
            f'{ratios[0]:.2f} (AMD-driven), {ratios[1]:.2f} (table)',
            AGREES if rising else DISAGREES, '' if rising else 'not established'))
    else:
        out.append(('not run', DISAGREES, ''))
    multi = [r for r in runs if 'multisine' in r['case'].label and 'bearings:' not in
             r['case'].label]
    if multi and all('modes' in r for r in multi):
        shifts = [_largest_shift(r['modes']) for r in multi]
        twins = [_largest_shift(r.get('twin_modes', ())) for r in multi]
        softer = [_largest_shift(r.get('modes_6000', ())[:1]) for r in multi]
        out.append(('; '.join(f"{r['case'].label.split(',')[0]}: {s:+.2f} Hz (linear bearings "
                              + (f"{t:+.2f} Hz)" if not math.isnan(t) else
                                 f"{_twin_outcome(r)})") for r, s, t in zip(multi, shifts, twins)),
                    AGREES if all(SHIFT_RANGE[0] <= abs(x) <= SHIFT_RANGE[1] for x in shifts)
                    and all(abs(t) < NO_SHIFT for t in twins if not math.isnan(t)) else
                    QUALITATIVELY if any(abs(x) >= NO_SHIFT for x in shifts) else DISAGREES,
                    _softening_cause(multi, softer)))
    else:
        out.append(('; '.join(f"{r['case'].label}: {r['status']}" for r in multi), DISAGREES,
                    ''))
    quake = [r for r in runs if 'El Centro' in r['case'].label]
    if quake and all('ps_accel_j2' in r and 'twin_ps_accel_j2' in r for r in quake):
        worse = all(r['ps_accel_j2'] >= 1.5 * r['twin_ps_accel_j2'] for r in quake)
        force = all(r['force_j2'] <= r['twin_force_j2'] + 10.0 for r in quake)
        out.append(('; '.join(f"{r['case'].label.split(',')[0]}: PS J2 {r['ps_accel_j2']:.0f} % "
                              f"({r['twin_ps_accel_j2']:.0f} % linear bearings), force J2 "
                              f"{r['force_j2']:.0f} % ({r['twin_force_j2']:.0f} %)"
                              for r in quake),
                    AGREES if worse and force else QUALITATIVELY if worse else DISAGREES,
                    _bearing_damping_cause(multi, quake)))
    else:
        out.append(('; '.join(f"{r['case'].label}: {r['status']} {r['reason']}"
                              for r in quake), DISAGREES, ''))
    return [(statement, *row) for statement, row in zip(BEARING_STATEMENTS, out)]


def _twin_outcome(r):
    return f"{r.get('twin_status', 'not run')}: {r.get('twin_reason', '').split(' at sample')[0]}"


def _softening_cause(multi, softer):
    """Which first-mode shifts the imitated system with 6000 lb/in (the bearings' stiffness
    under shaking) removes, and the height of the first peak of those it does not."""
    gone = [r['case'].label.split(',')[0] for r, x in zip(multi, softer) if abs(x) < NO_SHIFT]
    kept = [(r, x) for r, x in zip(multi, softer) if not abs(x) < NO_SHIFT]
    text = ('against the imitated system with 6000 lb/in the first mode is off by '
            + ', '.join(f'{x:+.2f}' for x in softer) + ' Hz')
    if gone:
        text += f": {', '.join(gone)}: the bearings' softening under shaking"
    if kept:
        text += '; ' + ', '.join(f"{r['case'].label.split(',')[0]}: not the softening, cause not "
                                 f"established (its first peak {r['modes'][0].height_error_db:+.1f}"
                                 ' dB against the target\'s)' for r, _ in kept)
    return text


def _bearing_damping_cause(multi, quake):
    """What family 7 measures of the El Centro mismatch's size: the PS acceleration's J2
    against the imitated system with 6000 lb/in (the stiffness under shaking), and the first
    (PS) mode's peak against the imitated system in the multisine tests, with the hysteretic
    bearings and with linear ones."""
    stiff = [r.get('ps_accel_j2_6000', math.nan) for r in quake]
    text = ('PS J2 against the imitated system with 6000 lb/in ' + ', '.join(
        f'{x:.0f}' for x in stiff) + ' % (with 7000: ' + ', '.join(
        f"{r['ps_accel_j2']:.0f}" for r in quake) + ' %)')
    heights = [f"{r['modes'][0].height_error_db:+.1f}" for r in multi if r.get('modes')]
    twins = [f"{r['twin_modes'][0].height_error_db:+.1f}" for r in multi if r.get('twin_modes')]
    if heights:
        text += ('; the multisine tests\' first (PS) peak ' + ', '.join(heights) + ' dB against '
                 'the imitated system (linear bearings ' + ', '.join(twins) + ' dB)')
    return text


FRICTION_STATEMENTS = (
    'the friction from the ΔP cell is larger than from the load cells (3.5.1, Fig. 3.33)',
    '"The magnitude of the friction is about 100lb" (3.5.1)',
    '"for larger velocities, acceleration effects begin to appear at the corners" (3.5.1)')


def friction_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 8."""
    runs = [r for r in _by(results, 8) if 'friction_dp' in r]
    if len(runs) != len(FRICTION_VELOCITIES):
        return [(s, 'not run', DISAGREES, '') for s in FRICTION_STATEMENTS]
    dp = [r['friction_dp'] / LB for r in runs]
    lc = [r['friction_lc'] / LB for r in runs]
    corner = [(r['peak_dp'] - r['friction_dp']) / LB for r in runs]
    v = ', '.join(f"{r['velocity'] / INCH:.0f}" for r in runs) + ' in/s'
    return [(FRICTION_STATEMENTS[0], 'ΔP ' + ', '.join(f'{x:.0f}' for x in dp) + ' lb, load cells '
             + ', '.join(f'{x:.0f}' for x in lc) + f' lb at {v}',
             AGREES if all(a > b for a, b in zip(dp, lc)) else DISAGREES,
             'the seal friction (amd.seal_friction), the part the load cells do not see, is an '
             'assumed half of the 100 lb: the paper gives no split'),
            (FRICTION_STATEMENTS[1], 'ΔP ' + ', '.join(f'{x:.0f}' for x in dp)
             + " lb (the model's input: amd.friction_force = 100 lb)",
             AGREES if all(abs(x / 100.0 - 1.0) <= 0.1 for x in dp) else DISAGREES,
             'the input, measured back: no evidence of its own'),
            (FRICTION_STATEMENTS[2], 'ΔP peak above the friction ' + ', '.join(
                f'{x:.0f}' for x in corner) + f' lb at {v}',
             AGREES if all(b > a for a, b in zip(corner, corner[1:])) else DISAGREES,
             '' if all(b > a for a, b in zip(corner, corner[1:])) else 'not established')]


# --------------------------------------------------------------------------- family 9
MODEL_STATEMENTS = (
    'Figs. 3.35, 3.37, 3.39: "the addition of the servovalve dynamics in the model '
    'significantly improves the ability of the model to represent the response" (3.5.2.2)',
    '"only the oil column frequency is apparent in the range of frequencies up to 100Hz" '
    '(3.5.2.2)',
    '"good agreement between the linear analytical model and the experimental results for all '
    'three different gain value sets" (3.5.2.2, Figs. 3.36, 3.38, 3.40)',
    'the nonlinear model, K_p 0: "the oil column frequency is correctly estimated, however the '
    'amplitude is not predicted well", "more obvious" than at higher K_p (3.5.2.2, Fig. 3.36)',
    '"as the ΔP gain increases ... the nonlinear and linear model become similar" (3.5.2.2, '
    'Figs. 3.38, 3.40)',
    'eq. 3.14 "provides a more accurate prediction for a larger range of frequencies" of H_Fu '
    'and H_Fw (3.5.2.3, Fig. 3.41)',
    'AMD on the bearings: with the servovalve "the prediction is much better, especially for '
    'the case with higher ΔP gain, K_p = 9" (3.5.4, Figs. 3.48-3.51)',
    'Fig. 3.52, u = 0: "the analytical model is predicting the frequency of the system well, '
    'however there is discrepancy at high frequencies", from the table\'s rotation (3.5.4)')
RESONANCE_PROMINENCE = 10.0     # dB: a resonance; friction's distortion lines reach 7.1 dB
SMALL_AMPLITUDE_DB = 0.5        # dB: the nonlinear model against eq. 3.14 at 0.025 in


def _model_test(runs, words):
    return next((r for r in runs if r['case'].label.startswith(words) and 'frf' in r), None)


def _setting(ke, kp, amplitude=CHARACTERISATION_AMPLITUDES[0]):
    return f'AMD alone, knobs ({ke}, {kp}), u {amplitude:g} in'


def _height_db(r, m, ref='rig'):
    """The oil-column peak of run `m` against that of `ref` [dB]."""
    return 20.0 * math.log10(r[f'{m}_oil'] / r[f'{ref}_oil'])


def _worst_err(r, m, key='err'):
    """The largest over the outputs of run `m`'s rms |H| error against the rig [dB]."""
    return max(r[f'{m}_{o}_{key}_db'] for o in r['frf']['rig'][1])


def _knob_text(r):
    o = dict(r['case'].overrides)
    return f"({o['/**.hydraulic.ke_knob']}, {o['/**.hydraulic.kp_knob']})"


def resonances(freq, H, band=(1.0, 100.0), prominence=RESONANCE_PROMINENCE):
    """The frequencies [Hz] of the peaks of 20 log10 |H| within `band` standing out by
    `prominence` [dB] or more (`scipy.signal.find_peaks`): the resonances an FRF shows, not
    the single lines nonlinear distortion raises."""
    m = (np.asarray(freq) >= band[0]) & (np.asarray(freq) <= band[1])
    peaks, _ = scipy.signal.find_peaks(20.0 * np.log10(np.abs(H[m])), prominence=prominence)
    return [float(f) for f in np.asarray(freq)[m][peaks]]


def model_checks(runs):
    """[(what, passed, detail)] of family 9: where the physics fixes the answer."""
    small = _model_test(runs, _setting(1, 0, CHARACTERISATION_AMPLITUDES[1]))
    large = _model_test(runs, _setting(1, 0))
    if small is None or large is None or 'model' not in small['frf']:
        return [] if not runs else [('the AMD-alone tests at knobs (1, 0) run', False, 'not run')]
    freq, model = small['frf']['model']
    linear = small['frf']['eq_3_14'][1]
    err = {o: rms_db_error(freq, model[o], linear[o], 1.0, math.inf) for o in model}
    same = max(rms_db_error(freq, large['frf']['eq_3_14'][1][o], linear[o], 1.0, math.inf)
               for o in linear)
    a = [f'{x:g} in' for x in CHARACTERISATION_AMPLITUDES]
    return [(f'knobs (1, 0), {a[1]}: the nonlinear model without friction is within '
             f'{SMALL_AMPLITUDE_DB:g} dB rms of eq. 3.14 in every output (its mid-stroke '
             'linearisation is eq. 3.10)', max(err.values()) <= SMALL_AMPLITUDE_DB,
             ', '.join(f'{o} {e:.2f} dB' for o, e in err.items())),
            (f'knobs (1, 0): the linear plant\'s FRFs at {a[0]} and {a[1]} agree within 0.01 dB; '
             'the nonlinear model\'s oil-column peak is lower at the larger amplitude',
             same <= 0.01 and large['model_oil'] < small['model_oil'],
             f'linear {same:.4f} dB apart; nonlinear model peak against eq. 3.14 '
             f"{_height_db(small, 'model', 'eq_3_14'):+.2f} dB ({a[1]}), "
             f"{_height_db(large, 'model', 'eq_3_14'):+.2f} dB ({a[0]})")]


def model_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 9 (sections 3.5.2-3.5.4)."""
    runs = _by(results, 9)
    settings = [_model_test(runs, _setting(ke, kp)) for ke, kp in KNOB_SETTINGS]
    small = _model_test(runs, _setting(1, 0, CHARACTERISATION_AMPLITUDES[1]))
    table = [_model_test(runs, f'AMD alone, knobs ({ke}, {kp}), table')
             for ke, kp in KNOB_SETTINGS if ke == 1]
    on_ps = [_model_test(runs, f'AMD on the PS, knobs ({ke}, {kp})')
             for ke, kp in KNOB_SETTINGS if ke == 1]
    resting = _model_test(runs, 'AMD resting on the PS')
    if any(r is None for r in settings + table + on_ps + [small, resting]):
        return [(s, 'not run', DISAGREES, '') for s in MODEL_STATEMENTS]
    names = [f'({ke}, {kp})' for ke, kp in KNOB_SETTINGS]
    out = []
    worse = [(_worst_err(r, 'eq_3_13'), _worst_err(r, 'eq_3_14')) for r in settings]
    every = all(r[f'eq_3_14_{o}_err_db'] < r[f'eq_3_13_{o}_err_db'] for r in settings
                for o in r['frf']['rig'][1])
    out.append(('largest rms |H| err over 1-128 Hz, eq. 3.13 -> 3.14: ' + ', '.join(
        f'{n} {a:.1f} -> {b:.1f} dB' for n, (a, b) in zip(names, worse)),
        AGREES if every and all(a >= DEVIATION_DB > b for a, b in worse) else
        QUALITATIVELY if every else DISAGREES,
        "the plant's servovalve is eq. 3.14's first-order lag (30 Hz): the better fit is built "
        'in'))
    found = [(n, {o: resonances(*_pair(r, 'rig', o)) for o in ('delta_p', 'amd_accel')})
             for n, r in zip(names, settings)]
    single = all(len(f) == 1 and abs(f[0] / r['eq_3_14_oil_hz'] - 1.0) <= PEAK_REL
                 for (_, peaks), r in zip(found, settings) for f in peaks.values())
    out.append((f'resonances (>= {RESONANCE_PROMINENCE:g} dB prominence) of u -> dP, u -> '
                'acceleration in 1-100 Hz: ' + '; '.join(
                    f"{n} " + ', '.join(f'{x:.1f}' for x in peaks['delta_p']) + ' / '
                    + ', '.join(f'{x:.1f}' for x in peaks['amd_accel']) + ' Hz'
                    for n, peaks in found),
                AGREES if single else DISAGREES,
                'the simulated proof mass is rigid (no platform mode): one resonance by '
                'construction'))
    heights = [_height_db(r, 'eq_3_14') for r in settings]
    shifts = [r['eq_3_14_oil_hz'] / r['rig_oil_hz'] - 1.0 for r in settings]
    verdict = _verdict(max(map(abs, heights)), max(map(abs, shifts)),
                       max(b for _, b in worse))
    out.append(('eq. 3.14 against the rig, oil-column peak height / frequency: ' + ', '.join(
        f'{n} {h:+.2f} dB / {100 * x:+.1f} %' for n, h, x in zip(names, heights, shifts))
        + '; largest rms |H| err ' + ', '.join(f'{b:.1f}' for _, b in worse) + ' dB',
        verdict, '' if verdict == AGREES else
        'two effects, each measured by a twin: the nonlinear model without friction against '
        'eq. 3.14 ' + ', '.join(f"{_height_db(r, 'model', 'eq_3_14'):+.2f}" for r in settings)
        + ' dB (its nonlinearities together; the orifice flow as the main one is argued, not '
        'measured; at 0.025 in, knobs (1, 0): '
        f"{_height_db(small, 'model', 'eq_3_14'):+.2f} dB); the rig against it "
        + ', '.join(f"{-_height_db(r, 'model'):+.2f}" for r in settings) + ' dB (the 100 lb '
        'friction)'))
    model_h = [_height_db(r, 'model') for r in settings + [small]]
    model_f = [r['model_oil_hz'] / r['rig_oil_hz'] - 1.0 for r in settings + [small]]
    frequency = abs(model_f[0]) <= PEAK_REL
    most = abs(model_h[0]) > max(abs(h) for h in model_h[1:3])
    amp = ', '.join(f'{x:g} in' for x in CHARACTERISATION_AMPLITUDES)
    out.append(('the nonlinear model (no friction) against the rig, peak height / frequency: '
                + ', '.join(f'{n} {h:+.2f} dB / {100 * x:+.1f} %' for n, h, x in
                            zip(names, model_h, model_f))
                + f'; (1, 0) at {CHARACTERISATION_AMPLITUDES[1]:g} in {model_h[3]:+.2f} dB / '
                f'{100 * model_f[3]:+.1f} %. Against eq. 3.14 at (1, 0), {amp}: '
                f"{_height_db(settings[0], 'model', 'eq_3_14'):+.2f}, "
                f"{_height_db(small, 'model', 'eq_3_14'):+.2f} dB (eq. 3.14 cannot change "
                'with amplitude)',
                AGREES if frequency and most and abs(model_h[0]) > PEAK_DB else
                QUALITATIVELY if frequency and most else DISAGREES,
                '' if abs(model_h[0]) > PEAK_DB else
                f'the model is the rig without its friction: at {CHARACTERISATION_AMPLITUDES[0]:g}'
                f' in the friction lowers the peak by {model_h[0]:.2f} dB only, at '
                f'{CHARACTERISATION_AMPLITUDES[1]:g} in by {model_h[3]:.2f} dB; the paper\'s '
                'rig agreed with eq. 3.14 (0.2 in), ours is off it by '
                f'{-heights[0]:+.2f} dB at 0.1 in (statement 3)'))
    gap = [_height_db(r, 'model', 'eq_3_14') for r in settings]
    low = [r['eq_3_14_lvdt_low_db'] for r in settings]
    shrinking = all(abs(b) < abs(a) for a, b in zip(gap, gap[1:]))
    out.append(('the nonlinear model against eq. 3.14, oil-column peak: ' + ', '.join(
        f'{n} {g:+.2f} dB' for n, g in zip(names, gap)) + '; the rig\'s (with friction) '
        'u -> LVDT against eq. 3.14 over 1-10 Hz ' + ', '.join(f'{x:.2f}' for x in low)
        + ' dB rms', AGREES if shrinking else DISAGREES,
        'the friction\'s low-frequency error grows with K_p: the nonlinear model without it is '
        'off eq. 3.14 over 1-10 Hz by ' + ', '.join(
            f"{rms_db_error(*_pair(r, 'model', 'lvdt'), _pair(r, 'eq_3_14', 'lvdt')[1], 1, 10):.2f}"
            for r in settings) + ' dB' if low[-1] > low[0] else ''))
    fu = [(r, 'H_Fu') for r in settings if r['case'].label.startswith('AMD alone, knobs (1, ')]
    fw = [(r, 'H_Fw') for r in table]
    pairs = [(f'{name} {_knob_text(r)}', r['eq_3_13_delta_p_err_db'],
              r['eq_3_14_delta_p_err_db']) for r, name in fu + fw]
    out.append(('rms |H| err, eq. 3.13 -> 3.14: ' + ', '.join(
        f'{n} {a:.1f} -> {b:.1f} dB' for n, a, b in pairs),
        AGREES if all(b < a for _, a, b in pairs) else DISAGREES, ''))
    ps = [(_worst_err(r, 'eq_3_13'), _worst_err(r, 'eq_3_14')) for r in on_ps]
    better = all(r[f'eq_3_14_{o}_err_db'] < r[f'eq_3_13_{o}_err_db'] for r in on_ps
                 for o in r['frf']['rig'][1])
    gain = [a - b for a, b in ps]
    out.append(('largest rms |H| err over 1-128 Hz, eq. 3.13 -> 3.14: ' + ', '.join(
        f'{_knob_text(r)} {a:.1f} -> {b:.1f} dB' for r, (a, b) in
        zip(on_ps, ps)), AGREES if better and gain[-1] > gain[0] else
        QUALITATIVELY if better else DISAGREES,
        '' if gain[-1] > gain[0] else f'the improvement is {gain[0]:.1f} dB at K_p 0, '
        f'{gain[-1]:.1f} dB at K_p 9 (eq. 3.14\'s residual {ps[0][1]:.1f}, {ps[-1][1]:.1f} dB): '
        'cause not established'))
    r = resting
    shift = r['eq_3_14_ps_hz'] / r['rig_ps_hz'] - 1.0
    high = {o: r[f'eq_3_14_{o}_high_db'] for o in r['frf']['rig'][1]}
    quiet = {o: r[f'model_{o}_high_db'] for o in high} if 'model_ps_accel_high_db' in r else {}
    linear = {o: rms_db_error(*_pair(r, 'eq_3_14', o), _pair(r, 'model', o)[1], 20.0, math.inf)
              for o in quiet}
    seen = abs(shift) <= PEAK_REL and max(high.values()) >= DEVIATION_DB
    out.append((f"PS peak {r['rig_ps_hz']:.2f} Hz, eq. 3.14 {r['eq_3_14_ps_hz']:.2f} Hz "
                f'({100 * shift:+.1f} %); rms |H| err over 20-100 Hz ' + ', '.join(
                    f'{o} {x:.1f}' for o, x in high.items()) + ' dB',
                QUALITATIVELY if seen else DISAGREES,
                'the paper\'s cause, the table\'s rotation, is off in this family (alpha_g = 0; '
                'family 10 adds it); the '
                'discrepancy here is the friction\'s: the nonlinear model without it is off the '
                'rig by ' + ', '.join(f'{o} {x:.1f}' for o, x in quiet.items())
                + ' dB, eq. 3.14 off the model by ' + ', '.join(
                    f'{o} {x:.1f}' for o, x in linear.items()) + ' dB'
                if quiet else 'not established'))
    return [(statement, *row) for statement, row in zip(MODEL_STATEMENTS, out)]


def _pair(r, m, o):
    """(freq, H) of run `m`'s FRF to output `o` of a family-9 result."""
    freq, H = r['frf'][m]
    return freq, H[o]


def _verdict(height_db, freq_rel, band_db):
    """`bounded_verdict` of a peak height, a peak frequency and a band error."""
    return bounded_verdict((height_db, PEAK_DB), (freq_rel, PEAK_REL), (band_db, DEVIATION_DB))


# --------------------------------------------------------------------------- family 10
# The rotating table extension (ds_sim.table; issue 18, 3.3): each test of
# config/ps_characterisation_table.yaml (f_e fitted to the paper's 45 Hz, the rest assumed)
# and its twin without rotation (the paper's model), 3 periods of 4 s, the FRFs of the last:
# with one discarded, the resting test's a_g -> LVDT over 20-100 Hz was 2.9 dB rms off the
# settled estimate (a 4th period's), with two 0.05 dB (as family 9 found on the PS)
TABLE_SCENARIO = 'ps_characterisation_table.yaml'
TABLE_TESTS = (('AMD locked (Fig. 3.42)', 'amd_ps_locked', ('ps_accel', 'amd_accel')),
               ('AMD resting, hydraulics on, K_p knob 0 (Fig. 3.52)', 'amd_ps',
                ('ps_accel', 'amd_accel', 'lvdt', 'delta_p')))
EXTRA_PEAK_BAND = (35.0, 55.0)    # Hz: where the extra peak is looked for (the paper's ~45 Hz)
EXTRA_PEAK_HZ = 45.0              # "an additional peak at approximately 45 Hz" (3.5.3)
EXTRA_PEAK_DB = 10.0              # dB over the test without rotation: a peak of its own
# Hz: a band below Fig. 3.52's discrepancy, and its "high frequencies"
LOW_BAND, HIGH_BAND = (0.25, 10.0), (20.0, 100.0)
SLIGHT_DIFFERENCE = 0.2           # "slightly different" accelerations: rms(a_g - a_t) <= 20 %
LOW_PASS_HZ = 25.0                # the paper's 6-pole zero-phase low-pass (3.5.3, Fig. 3.44)
VERY_GOOD_J2 = 5.0                # %: "very good agreement" of the two low-passed accelerations
# "high frequency components are present" (Fig. 3.43): in each acceleration the rms of what the
# low-pass removes (the signal high-passed at LOW_PASS_HZ) at least a tenth of the signal's
# rms (-20 dB), a ripple a plot of the time history shows; the multisine's own lines above
# 25 Hz give the test without rotation 1.3-2.6 % (the bound was set with these known)
HIGH_FREQUENCY_SHARE = 0.1
LEVELS = ('amd_accel', 'ps_accel')    # the two accelerations of Figs. 3.43-3.44
CHANNEL_LABELS = {'ps_accel': 'PS accel', 'amd_accel': 'proof-mass accel', 'lvdt': 'LVDT',
                  'delta_p': 'ΔP'}


def table_cases():
    """Family 10's cases: each test with the table extension rotating, its twin without."""
    out = []
    for label, plant, _ in TABLE_TESTS:
        common = (('plant_sim.plant', plant), ('signal_generator.table.periods', 3))
        out.append(Case(10, label, TABLE_SCENARIO, common,
                        twin=common + (('plant_sim.ps.table_rotation_frequency', 0.0),)))
    return out


def _table_frf(result, outputs):
    """a_g (the frame's table_accel, at the PS base) -> `outputs`, period-synchronous, of
    the last whole period."""
    est = _period_frf(result, 'table', result.channel('table_accel'), outputs, skip=None)
    return est.freq, np.asarray(est.H).reshape(est.freq.size, len(outputs))


def _db(x):
    return 20.0 * math.log10(x) if x > 0.0 else math.nan


def _table_test(result, twin):
    """Family 10: the a_g -> outputs responses with and without the rotation; per output the
    largest peak in `EXTRA_PEAK_BAND` of each and the excess 20 log10 |H / H_twin| there, its
    rms over `LOW_BAND` and `HIGH_BAND`; the PS mode of each; the rotation itself (alpha_g by
    the plant's own block from the platform's a_t, and a_g - a_t at the PS base); the
    proof-mass against the PS acceleration (J2), raw and 6-pole 25 Hz zero-phase low-passed,
    and each one's rms above 25 Hz (high-passed alike) over its rms (Figs. 3.43-3.44); for
    the locked test, the twin against eq. 3.19 (ZOH) in the band."""
    if result.status != 'finished' or twin.status != 'finished':
        return {'reason': result.reason or twin.reason}
    plant_p, plant_g = result.resolved['plant_sim']
    outputs = next(o for _, plant, o in TABLE_TESTS if plant == plant_p['plant'])
    freq, H = _table_frf(result, outputs)
    _, H0 = _table_frf(twin, outputs)
    excess = 20.0 * np.log10(np.abs(H / H0))
    out = {'outputs': outputs, 'freq': freq, 'H': H, 'H_twin': H0}
    for j, name in enumerate(outputs):
        f, height = parabolic_peak(freq, np.abs(H[:, j]), EXTRA_PEAK_BAND)
        out[f'{name}_peak_hz'], out[f'{name}_peak'] = f, height
        out[f'{name}_peak_hz_twin'], out[f'{name}_peak_twin'] = parabolic_peak(
            freq, np.abs(H0[:, j]), EXTRA_PEAK_BAND)
        out[f'{name}_excess_db'] = float(np.interp(f, freq, excess[:, j]))
        out[f'{name}_low_db'] = rms_db_error(freq, H[:, j], H0[:, j], *LOW_BAND)
        out[f'{name}_high_db'] = rms_db_error(freq, H[:, j], H0[:, j], *HIGH_BAND)
    ps_col = outputs.index('ps_accel')
    out['ps_mode_hz'], out['ps_mode_hz_twin'] = (
        parabolic_peak(freq, h[:, ps_col], PS_PEAK_BAND)[0] for h in (H, H0))
    amd, ps = testbed_models(plant_p, plant_g)
    out['rotation_hz'] = ps.table_rotation_frequency
    a_t = build_excitation(*result.resolved['signal_generator']).table[:len(result.frames)]
    block = TableRotation(ps, result.fs)
    block.reset(a_t[0])
    alpha_g = [block.step(a, b)[1] for a, b in zip(a_t[:-1], a_t[1:])]
    out['alpha_g_rms'] = float(np.sqrt(np.mean(np.square(alpha_g))))
    out['base_difference'] = float(np.std(result.channel('table_accel') - a_t) / np.std(a_t))
    out['ps_accel_j2_twin'] = nrmse_j2(result.channel('ps_accel'), twin.channel('ps_accel'))
    for run, tag in ((result, ''), (twin, '_twin')):
        a, p = (run.channel(c) for c in LEVELS)
        out['levels_j2' + tag] = nrmse_j2(a, p)
        out['levels_j2_25hz' + tag] = nrmse_j2(butter_filtfilt(a, LOW_PASS_HZ, run.fs),
                                               butter_filtfilt(p, LOW_PASS_HZ, run.fs))
        for c, x in zip(LEVELS, (a, p)):
            high = butter_filtfilt(x, LOW_PASS_HZ, run.fs, btype='high')
            out[f'{c}_above_25hz{tag}'] = float(np.sqrt(np.mean(high ** 2) / np.mean(x ** 2)))
    if plant_p['plant'] == 'amd_ps_locked':
        z = np.exp(2j * math.pi * freq / result.fs)
        model = np.squeeze(control.c2d(amd_ps_locked(ps, amd), 1.0 / result.fs, 'zoh')[:, 0](z))
        m = (freq >= EXTRA_PEAK_BAND[0]) & (freq <= EXTRA_PEAK_BAND[1])
        out['twin_model_db'] = float(np.max(np.abs(20.0 * np.log10(np.abs(H0[m] / model.T[m])))))
    return out


def _twin_peak(r, c):
    """The largest peak of output `c` in `EXTRA_PEAK_BAND` without rotation, as text."""
    if math.isnan(r[f'{c}_peak_hz_twin']):
        return 'none (the band\'s edge)'
    return f"{_db(r[f'{c}_peak_twin']):.1f} dB at {r[f'{c}_peak_hz_twin']:.1f} Hz"


def _table_run(results, plant):
    label = next(label for label, p, _ in TABLE_TESTS if p == plant)
    found = [r for r in _by(results, 10) if r['case'].label == label and 'H' in r]
    return found[0] if found else None


TABLE_STATEMENTS = (
    '"the fundamental frequency of the physical subsystem is well predicted" (3.5.3, Fig. 3.42)',
    '"there is an additional peak at approximately 45 Hz" in the proof-mass and PS '
    'accelerations (3.5.3, Fig. 3.42)',
    'the accelerations carry "high frequency components"; low-passed at 25 Hz, the proof-mass '
    'and PS accelerations are in "very good agreement" (3.5.3, Figs. 3.43-3.44)',
    'the extension\'s and the table\'s accelerations are "slightly different"; their '
    'difference over the height is a "rotational acceleration of significant amplitude" '
    '(3.5.3, Fig. 3.46)',
    'AMD resting, hydraulics on: "predicting the frequency of the system well, however there '
    'is discrepancy at high frequencies", from "rotation of the shake table extension" (3.5.4, '
    'Fig. 3.52)')


def _mode_verdict(r):
    return bounded_verdict((abs(r['ps_mode_hz'] / r['ps_mode_hz_twin'] - 1.0), PEAK_REL))


def table_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 10."""
    locked, resting = _table_run(results, 'amd_ps_locked'), _table_run(results, 'amd_ps')
    rows = []
    if locked is None:
        rows += [(s, 'not run', DISAGREES, '') for s in TABLE_STATEMENTS[:4]]
    else:
        r = locked
        rows.append((TABLE_STATEMENTS[0], f"PS peak {r['ps_mode_hz']:.3f} Hz with the rotation, "
                     f"{r['ps_mode_hz_twin']:.3f} Hz without (the model)", _mode_verdict(r), ''))
        peaks = [(CHANNEL_LABELS[c], r[f'{c}_peak_hz'], r[f'{c}_peak'], r[f'{c}_excess_db'])
                 for c in r['outputs']]
        near = all(abs(f / EXTRA_PEAK_HZ - 1.0) <= PEAK_REL for _, f, _, _ in peaks)
        own = all(x >= EXTRA_PEAK_DB for _, _, _, x in peaks)
        rows.append((TABLE_STATEMENTS[1], '; '.join(
            f'{name}: {f:.2f} Hz, |H| {h:.2f} ({x:+.1f} dB over the test without rotation)'
            for name, f, h, x in peaks) + f" (f_e = {r['rotation_hz']:g} Hz fitted to it); "
            f'without rotation the largest in {EXTRA_PEAK_BAND[0]:g}-{EXTRA_PEAK_BAND[1]:g} Hz is '
            + ', '.join(_twin_peak(r, c) for c in r['outputs'])
            + f" (eq. 3.19's rocking; the run is eq. 3.19 within {r['twin_model_db']:.2f} dB "
            'there)', AGREES if near and own else QUALITATIVELY if own else DISAGREES,
            'by construction: f_e is fitted to the paper\'s 45 Hz' if near and own else
            '' if not own else f"not established (f_e = {r['rotation_hz']:g} Hz; "
            'without rotation the largest response there: ' + _twin_peak(r, 'ps_accel') + ')'))
        shares = {CHANNEL_LABELS[c]: (r[f'{c}_above_25hz'], r[f'{c}_above_25hz_twin'])
                  for c in LEVELS}
        low = r['levels_j2_25hz']
        few = [n for n, (x, _) in shares.items() if x < HIGH_FREQUENCY_SHARE]
        rising = all(x > x0 for x, x0 in shares.values())
        shortfall = ([f'above {LOW_PASS_HZ:g} Hz below {100 * HIGH_FREQUENCY_SHARE:g} %: '
                      + ', '.join(few)] if few else []) + (
            [f'low-passed J2 over {VERY_GOOD_J2:g} %'] if low > VERY_GOOD_J2 else [])
        rows.append((TABLE_STATEMENTS[2], f'rms above {LOW_PASS_HZ:g} Hz over the rms: '
                     + ', '.join(f'{n} {100 * x:.1f} % ({100 * x0:.1f} % without rotation)'
                                 for n, (x, x0) in shares.items())
                     + f'; proof-mass against PS acceleration low-passed at {LOW_PASS_HZ:g} Hz: '
                     f'J2 {low:.2f} % ({r["levels_j2_25hz_twin"]:.2f} % without rotation; raw '
                     f'{r["levels_j2"]:.1f} %, {r["levels_j2_twin"]:.1f} %)',
                     AGREES if not shortfall else QUALITATIVELY if low <= VERY_GOOD_J2 and rising
                     else DISAGREES, '; '.join(shortfall) and
                     f"not established ({'; '.join(shortfall)})"))
        slight = r['base_difference'] <= SLIGHT_DIFFERENCE
        rows.append((TABLE_STATEMENTS[3], f"a_g at the PS base and the platform's a_t differ by "
                     f"{100 * r['base_difference']:.1f} % rms; alpha_g {r['alpha_g_rms']:.2f} "
                     f"rad/s^2 rms, which moves the PS acceleration by J2 "
                     f"{r['ps_accel_j2_twin']:.1f} % and gives the extra peak (r and H assumed)",
                     AGREES if slight and own else QUALITATIVELY if own else DISAGREES,
                     'by construction: r chosen so that a_g is "slightly different" from a_t, '
                     'H assumed' if slight and own else 'the assumed r and H '
                     '(config/testbed.yaml)'))
    if resting is None:
        rows.append((TABLE_STATEMENTS[4], 'not run', DISAGREES, ''))
    else:
        r = resting
        high = {c: r[f'{c}_high_db'] for c in r['outputs']}
        low = max(r[f'{c}_low_db'] for c in r['outputs'])
        flat = [CHANNEL_LABELS[c] for c, x in high.items() if x < DEVIATION_DB]
        split = not flat and low < 1.0
        verdict = _mode_verdict(r)
        shortfall = ([f'below {DEVIATION_DB:g} dB over {HIGH_BAND[0]:g}-{HIGH_BAND[1]:g} Hz: '
                      + ', '.join(flat)] if flat else []) + (
            [f'{low:.2f} dB over {LOW_BAND[0]:g}-{LOW_BAND[1]:g} Hz'] if low >= 1.0 else [])
        rows.append((TABLE_STATEMENTS[4], f"PS peak {r['ps_mode_hz']:.3f} Hz with the rotation, "
                     f"{r['ps_mode_hz_twin']:.3f} Hz without; rms |H| change over "
                     f'{HIGH_BAND[0]:g}-{HIGH_BAND[1]:g} Hz: ' + ', '.join(
                         f'{CHANNEL_LABELS[c]} {x:.1f} dB' for c, x in high.items())
                     + f'; over {LOW_BAND[0]:g}-{LOW_BAND[1]:g} Hz at most {low:.2f} dB',
                     verdict if split else QUALITATIVELY if verdict != DISAGREES else DISAGREES,
                     '; '.join(shortfall) and f"not established ({'; '.join(shortfall)})"))
    return rows


def table_frf_grid(results, path):
    """Each output over a_g with and without the table extension's rotation, in dB (the
    paper's view of Figs. 3.42 and 3.52)."""
    plt = _pyplot()
    runs = [r for r in _by(results, 10) if 'H' in r]
    ncols = max((len(r['outputs']) for r in runs), default=1)
    fig, axes = plt.subplots(max(len(runs), 1), ncols, figsize=(3.4 * ncols, 2.8 * len(runs)),
                             squeeze=False)
    for row, r in zip(axes, runs):
        for j, (ax, name) in enumerate(zip(row, r['outputs'])):
            ax.semilogx(r['freq'], 20 * np.log10(np.abs(r['H'][:, j])), color='tab:red',
                        lw=0.8, label='table rotating')
            ax.semilogx(r['freq'], 20 * np.log10(np.abs(r['H_twin'][:, j])), '--',
                        color='tab:blue', lw=0.8, label='no rotation (the model)')
            ax.axvspan(*EXTRA_PEAK_BAND, color='0.93')
            figure = r['case'].label[r['case'].label.rindex('(') + 1:-1]
            ax.set_title(f'{figure}: {CHANNEL_LABELS[name]} / a_g', fontsize=8)
            ax.set_xlabel('frequency [Hz]', fontsize=7)
            ax.grid(True, which='both', alpha=0.3)
            ax.tick_params(labelsize=7)
        for ax in row[len(r['outputs']):]:
            ax.set_visible(False)
        row[0].set_ylabel('|H| [dB, SI units]', fontsize=7)
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def table_section(runs, fig_dir):
    """Family 10's table and figure (names of the figures written into `fig_dir`)."""
    table_frf_grid(runs, fig_dir / 'table_rotation_fig3_42_3_52.png')
    rows = []
    for r in runs:
        if 'H' not in r:
            rows.append([r['case'].label, f"{r['status']} {r['reason']}".strip()] + [''] * 5)
            continue
        for i, c in enumerate(r['outputs']):
            rows.append([r['case'].label if i == 0 else '', CHANNEL_LABELS[c],
                         f"{r[f'{c}_peak_hz']:.2f}", f"{_db(r[f'{c}_peak']):.1f}",
                         f"{r[f'{c}_excess_db']:+.1f}", _twin_peak(r, c),
                         f"{r[f'{c}_high_db']:.1f} / {r[f'{c}_low_db']:.2f}"])
    text = ['Each test of `config/ps_characterisation_table.yaml` (the table extension rocking '
            'at f_e = 45 Hz, fitted; ζ_e, r and H assumed: `ps.table_*` of '
            '`config/testbed.yaml`, `ds_sim.table`) and its twin without rotation (the '
            "paper's model), 3 periods of the 0.5 g multisine, the FRFs of the last (the first "
            'two hold the transient); a_g is the acceleration at the PS base.', '',
            _table(['test', 'output / a_g', f'peak in {EXTRA_PEAK_BAND[0]:g}-'
                    f'{EXTRA_PEAK_BAND[1]:g} Hz [Hz]', 'height [dB]',
                    'over no rotation [dB]', 'no rotation: its peak in the band',
                    f'rms change {HIGH_BAND[0]:g}-{HIGH_BAND[1]:g} / '
                    f'{LOW_BAND[0]:g}-{LOW_BAND[1]:g} Hz [dB]'], rows)]
    return text, ['table_rotation_fig3_42_3_52.png']


# --------------------------------------------------------------------------- families 1, 3-6
# Bounds of the verdicts of the paper's qualitative statements (their text in the report):
# a peak "represented well" is within PEAK_DB and PEAK_REL of the target's, qualitatively
# within 3 times that; a deviation of the magnitude is "significant" from DEVIATION_DB; a PS
# acceleration "mismatch" is a J2 of at least MISMATCH_J2, a force that "matches" one of at
# most FORCE_MATCH_J2.
PEAK_DB, PEAK_REL = 1.0, 0.05
DEVIATION_DB = 3.0                  # dB (x1.41)
OIL_COLUMN_BAND = (20.0, 40.0)      # Hz: "at frequencies over 20Hz", around the 27 Hz column
MISMATCH_J2, FORCE_MATCH_J2 = 10.0, 20.0     # %


def rms_db_error(freq, H, V, lo, hi):
    """The rms over the lines of [lo, hi] [Hz] of the magnitude error 20 log10 |H/V| [dB]
    (nan when there are none)."""
    m = (np.asarray(freq) >= lo) & (np.asarray(freq) <= hi)
    if not m.any():
        return math.nan
    return float(np.sqrt(np.mean((20.0 * np.log10(np.abs(H[m]) / np.abs(V[m]))) ** 2)))


def band_deviation_db(r, lo, hi):
    """`rms_db_error` of a result's H against its target V over [lo, hi] [Hz] within its
    excited band: a band's deviation, which the largest line's error (the tables' "|H| err
    max", one harmonic) does not measure."""
    if 'H' not in r or r.get('band') is None:
        return math.nan
    return rms_db_error(r['freq'], r['H'], r['V'], max(lo, r['band'][0]),
                        min(hi, r['band'][1]))


def bounded_verdict(*errors):
    """AGREES when every (error, bound) pair has its error within the bound, QUALITATIVELY
    when within 3 times each, else DISAGREES (a NaN error: DISAGREES)."""
    if all(error <= bound for error, bound in errors):
        return AGREES
    if all(error <= 3 * bound for error, bound in errors):
        return QUALITATIVELY
    return DISAGREES


def _peak_verdict(peaks):
    """The verdict of "represented well" for `PeakErrors` `peaks`, and the worst errors."""
    db = max((abs(p.height_error_db) for p in peaks), default=math.nan)
    rel = max((abs(p.freq_error_rel) for p in peaks), default=math.nan)
    return bounded_verdict((db, PEAK_DB), (rel, PEAK_REL)), \
        f'worst peak height err {db:.2f} dB, frequency err {100 * rel:.1f} %'


def _vs_f(r):
    return float(dict(r['case'].overrides)['ds_controller.vs.f_hz'])


def _knob(r):
    return int(dict(r['case'].overrides).get('/**.hydraulic.kp_knob', 0))


def family1_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 1 (section 4.4.1), on the
    nonlinear plant."""
    runs = [r for r in _by(results, 1) if r['case'].label.endswith(', nonlinear')]
    if not runs or not all('peak' in r for r in runs):
        return [(s, 'not run', DISAGREES, '') for s in FAMILY1_STATEMENTS]
    out = []
    linear = {(_vs_f(r), _knob(r)): r for r in _by(results, 1)
              if r['case'].label.endswith(', linear') and 'peak' in r}
    verdict, worst = _peak_verdict([r['peak'] for r in runs])
    bad = max(runs, key=lambda r: abs(r['peak'].height_error_db))
    twin = linear.get((_vs_f(bad), _knob(bad)))
    out.append((FAMILY1_STATEMENTS[0], f'{len(runs)} runs at 0.2 g: {worst}', verdict,
                '' if verdict == AGREES else 'not established' if twin is None else
                f"the nonlinear model's: the worst, {bad['case'].label.rsplit(',', 1)[0]}, is "
                f"{bad['peak'].height_error_db:+.2f} dB, on the linear plant "
                f"{twin['peak'].height_error_db:+.2f} dB"))
    dev = {(_vs_f(r), _knob(r)): band_deviation_db(r, *OIL_COLUMN_BAND) for r in runs}
    low = (5.0, 10.0, 15.0)
    lower = [dev[(f, 9)] < dev[(f, 0)] for f in low]
    significant = [dev[(f, 0)] >= DEVIATION_DB for f in low]
    out.append((FAMILY1_STATEMENTS[1], 'rms |H| err over 20-40 Hz: ' + ', '.join(
        f'{f:g} Hz {dev[(f, 0)]:.1f} dB (knob 9: {dev[(f, 9)]:.1f})' for f in low),
        AGREES if all(lower) and all(significant) else
        QUALITATIVELY if any(lower) and any(significant) else DISAGREES, ''))
    mid = [(f, k) for f in (20.0, 25.0, 30.0) for k in (0, 9)]
    key = max(mid, key=dev.get)
    verdict = (AGREES if dev[key] < DEVIATION_DB else
               QUALITATIVELY if dev[key] < min(dev[(f, 0)] for f in low) else DISAGREES)
    out.append((FAMILY1_STATEMENTS[2], 'rms |H| err over 20-40 Hz: ' + ', '.join(
        f'{f:g} Hz knob {k} {dev[(f, k)]:.1f} dB' for f, k in mid),
        verdict, '' if verdict == AGREES else 'not established' if key not in linear else
        f"the nonlinear model's: {key[0]:g} Hz knob {key[1]} on the linear plant "
        f"{band_deviation_db(linear[key], *OIL_COLUMN_BAND):.1f} dB"))
    sides = {(_vs_f(r), _knob(r)): (band_deviation_db(r, 0.5 * _vs_f(r), 0.95 * _vs_f(r)),
                                    band_deviation_db(r, 1.05 * _vs_f(r), 1.5 * _vs_f(r)))
             for r in runs if _vs_f(r) >= 35.0}
    left = [a > b for a, b in sides.values()]
    right = [(key, a, b) for key, (a, b) in sides.items() if a <= b]
    out.append((FAMILY1_STATEMENTS[3], 'rms |H| err at 0.5-0.95 f_VS against 1.05-1.5 f_VS: '
                + ', '.join(f'{f:g} Hz knob {k} {a:.1f} / {b:.1f} dB'
                            for (f, k), (a, b) in sides.items()),
                AGREES if all(left) else QUALITATIVELY if any(left) else DISAGREES,
                '; '.join(f'{f:g} Hz knob {k}: no significant deviation on either side '
                          f'({max(a, b):.1f} dB < {DEVIATION_DB:g} dB)' if max(a, b) <
                          DEVIATION_DB else f'{f:g} Hz knob {k}: not established'
                          for (f, k), a, b in right)))
    return out


FAMILY1_STATEMENTS = (
    'every VS and knob: "the amplitude and phase response near the natural frequency are '
    'represented well" (4.4.1, Figs. 4.7-4.9)',
    '5-15 Hz, K_p 0: the response "deviates ... at frequencies over 20Hz"; with K_p 9 "the '
    'discrepancy at least in the amplitude response decreases" (4.4.1, Fig. 4.7)',
    '20-30 Hz: "there is not a significant deviation" (4.4.1, Fig. 4.8)',
    '35-40 Hz: "the deviation begins to appear to the left of the natural frequency" (4.4.1, '
    'Fig. 4.9)')
FAMILY3_STATEMENT = ('designed without the servovalve (eq. 3.13): "The main dynamic '
                     'characteristics of the VSs are still represented closely" (4.4.1.2, '
                     'Fig. 4.14)')
FAMILY4_STATEMENTS = (
    'realistic 2-DOF: "The first mode is well-represented" (4.4.2, Fig. 4.15)',
    'realistic 2-DOF: "the second peak is about 100 times less than the first" (4.4.2)',
    'exaggerated 2-DOF: "Both modes are represented well" (4.4.2, Fig. 4.16)',
    'exaggerated 3 and 5 Hz: "the peaks in the measured frequency response are shorter '
    'because of greater flow demand" (4.4.2, Figs. 4.16a-b)',
    'exaggerated 5 and 10 Hz: the harmonics near the oil column (knob 0) are "mitigated by '
    'using a higher ΔP gain" (4.4.2, Figs. 4.16c-f)')
FAMILY5_STATEMENTS = (
    'multisine: "the match is still good" (4.5.2, Fig. 4.19)',
    'multisine: the VS peak "a little off (in the order of 0.5Hz)" (4.5.2, Fig. 4.19)',
    'El Centro: PS acceleration "mismatch is observed, especially in the transient response" '
    '(4.5.3, Fig. 4.20)',
    'El Centro: the AMD force against the VS force "the match is satisfactory"; the '
    'high-frequency content goes with a 25 Hz low-pass (4.5.3, Figs. 4.21-4.22)',
    'El Centro "of 1.4g amplitude for the experiments with 7 and 10Hz" (4.5.3)')
FAMILY6_STATEMENTS = (
    'low K_p, small excitation: "self sustained oscillations (limit cycles) are observed" '
    '(4.5.4, Figs. 4.23-4.24)',
    '"significantly decreased when the ΔP gain is of high value" (4.5.4)',
    'the source is the friction: the model with 100 lb friction shows "a similar effect" '
    '(4.5.4, Fig. 4.24)')


def family3_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 3."""
    runs = [r for r in _by(results, 3) if 'peak' in r]
    if not runs:
        return [(FAMILY3_STATEMENT, 'not run', DISAGREES, '')]
    verdict, worst = _peak_verdict([r['peak'] for r in runs])
    cause = 'not established'
    worst_run = max(runs, key=lambda r: abs(r['peak'].height_error_db))
    twin = [r for r in _by(results, 1) if r['case'].label == f'{_vs_f(worst_run):g} Hz, K_p '
            'knob 0, linear' and 'peak' in r]
    if twin:
        cause = (f"the model without the servovalve: the {_vs_f(worst_run):g} Hz VS designed "
                 f"with it (family 1, linear plant) is {twin[0]['peak'].height_error_db:+.2f} dB "
                 f"against {worst_run['peak'].height_error_db:+.2f} dB")
    return [(FAMILY3_STATEMENT, f'{len(runs)} VS: {worst}; e ' + ', '.join(
        _pct(r['e']) for r in runs) + ' (an uncancelled resonance near the oil column)',
        verdict, '' if verdict == AGREES else cause)]


def family4_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 4 (section 4.4.2)."""
    runs = [r for r in _by(results, 4) if 'vs_modes' in r]
    real = [r for r in runs if r['case'].label.startswith('realistic')]
    exag = [r for r in runs if r['case'].label.startswith('exaggerated')
            and 'friction off' not in r['case'].label]
    if not real or not exag:
        return [(s, 'not run', DISAGREES, '') for s in FAMILY4_STATEMENTS]
    out = []
    verdict, worst = _peak_verdict([r['vs_modes'][0] for r in real])
    out.append((FAMILY4_STATEMENTS[0], worst, verdict, '' if verdict == AGREES else
                'not established'))
    two = [r for r in real if len(r['vs_modes']) > 1]
    ratio = [r['vs_modes'][1].peak_V / r['vs_modes'][0].peak_V for r in two]
    heights = [r['vs_modes'][1].height_error_db for r in two]
    out.append((FAMILY4_STATEMENTS[1], 'target: ' + ', '.join(
        f"{r['case'].label.split(',')[0]} 1/{1 / x:.0f}" for r, x in zip(two, ratio))
        + '; measured: ' + ', '.join(
            f"1/{r['vs_modes'][0].peak_F / r['vs_modes'][1].peak_F:.0f}" for r in two),
        AGREES if two and all(1 / 200 <= x <= 1 / 50 for x in ratio) else
        QUALITATIVELY if two and all(x <= 1 / 10 for x in ratio) else DISAGREES,
        'the target\'s own ratio (the realistic VS as configured); the measured second peak '
        'is the harmonics\' (height err ' + ', '.join(f'{h:+.1f}' for h in heights) + ' dB)'
        if two else 'the second mode is beyond the excited band'))
    off = next((r for r in _by(results, 4) if 'friction off' in r['case'].label
                and 'vs_modes' in r), None)
    friction = '' if off is None else (
        f"{_vs_f(off):g} Hz, knob {_knob(off)} with friction off: first peak "
        f"{off['vs_modes'][0].height_error_db:+.1f} dB: the 100 lb friction makes it taller at "
        '0.2 g')
    verdict, worst = _peak_verdict([p for r in exag for p in r['vs_modes']])
    bad = max(exag, key=lambda r: max(abs(p.height_error_db) for p in r['vs_modes']))
    out.append((FAMILY4_STATEMENTS[2], worst + f" ({bad['case'].label})", verdict,
                '' if verdict == AGREES else friction if off is not None
                and _vs_f(bad) == _vs_f(off) else 'not established'))
    slow = [r for r in exag if _vs_f(r) in (3.0, 5.0)]
    height = {(_vs_f(r), _knob(r)): r['vs_modes'][0].height_error_db for r in slow}
    shorter = [h < 0.0 for h in height.values()]
    cause = friction if not all(shorter) else ''
    out.append((FAMILY4_STATEMENTS[3], 'first peak height err ' + ', '.join(
        f'{f:g} Hz knob {k} {h:+.1f} dB' for (f, k), h in height.items()),
        AGREES if all(shorter) else QUALITATIVELY if any(shorter) else DISAGREES, cause))
    dev = {(_vs_f(r), _knob(r)): band_deviation_db(r, *OIL_COLUMN_BAND) for r in exag}
    pairs = [f for f in (5.0, 10.0) if (f, 0) in dev and (f, 9) in dev]   # Figs. 4.16c-f
    lower = [dev[(f, 9)] < dev[(f, 0)] for f in pairs]
    out.append((FAMILY4_STATEMENTS[4], 'rms |H| err over 20-40 Hz, knob 0 -> 9: ' + ', '.join(
        f'{f:g} Hz {dev[(f, 0)]:.1f} -> {dev[(f, 9)]:.1f} dB' for f in pairs),
        AGREES if pairs and all(lower) else QUALITATIVELY if any(lower) else DISAGREES,
        '' if all(lower) else 'not established'))
    return out


def family5_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 5 (sections 4.5.2-4.5.3), with the
    shift family 7's hysteretic bearings give, where it ran, as the cause of the missing
    one."""
    runs = _by(results, 5)
    multi = [r for r in runs if 'multisine' in r['case'].label and 'modes' in r]
    quake = [r for r in runs if 'El Centro' in r['case'].label and 'force_j2' in r]
    if not multi or not quake:
        return [(s, 'not run', DISAGREES, '') for s in FAMILY5_STATEMENTS]
    out = []
    verdict, worst = _peak_verdict([p for r in multi for p in r['modes']])
    linear = [r for r in multi if len(r.get('twin_modes', ())) == len(r['modes'])]
    out.append((FAMILY5_STATEMENTS[0], 'e ' + ', '.join(_pct(r['e']) for r in multi)
                + f'; both modes: {worst}', verdict, '' if verdict == AGREES else
                'the second (VS) mode\'s height err ' + ', '.join(
                    f"{r['modes'][1].height_error_db:+.1f}" for r in linear) + ' dB; on the '
                'linear plant (the same tests) ' + ', '.join(
                    f"{r['twin_modes'][1].height_error_db:+.1f}" for r in linear) + ' dB: the '
                'linear loop\'s part, the rest the nonlinear AMD\'s' if linear else
                'not established'))
    shifts = [_largest_shift(r['modes']) for r in multi]
    bearings = [r for r in _by(results, 7) if 'multisine' in r['case'].label and 'modes' in r
                and 'bearings:' not in r['case'].label]
    out.append((FAMILY5_STATEMENTS[1], 'largest peak shift of the two modes ' + ', '.join(
        f"{r['case'].label.split(',')[0]} {s:+.2f} Hz" for r, s in zip(multi, shifts)),
        AGREES if all(SHIFT_RANGE[0] <= abs(s) <= SHIFT_RANGE[1] for s in shifts) else
        QUALITATIVELY if any(abs(s) >= NO_SHIFT for s in shifts) else DISAGREES,
        'the PS is its own model here (linear bearings, the imitated system\'s K_H)' + (
            '; on the linear plant the largest shift is ' + ', '.join(
                f"{_largest_shift(r['twin_modes']):+.2f}" for r in linear) + ' Hz'
            if linear else '') + (
            '; with the hysteretic bearings (family 7) the first mode moves ' + ', '.join(
                f"{r['modes'][0].freq_error_hz:+.2f}" for r in bearings) + ' Hz'
            if bearings else '')))
    j2 = [r['ps_accel_j2'] for r in quake]
    mismatch = [x >= MISMATCH_J2 for x in j2]
    out.append((FAMILY5_STATEMENTS[2], 'PS accel J2 ' + ', '.join(f'{x:.0f} %' for x in j2),
                AGREES if all(mismatch) else QUALITATIVELY if any(mismatch) else DISAGREES,
                'the paper\'s cause is the bearings; here the PS is its own model, so the '
                'mismatch is the AMD\'s imitation error (force J2 ' + ', '.join(
                    f"{r['force_j2']:.0f}" for r in quake) + ' %)'))
    match = [r['force_j2'] <= FORCE_MATCH_J2 for r in quake]
    filtered = [r['force_25hz_j3'] < r['force_j3'] for r in quake]
    out.append((FAMILY5_STATEMENTS[3], 'force J2 ' + ', '.join(
        f"{r['force_j2']:.0f}" for r in quake) + ' %; J3 raw -> 25 Hz ' + ', '.join(
        f"{r['force_j3']:.0f} -> {r['force_25hz_j3']:.0f}" for r in quake) + ' %',
        AGREES if all(match) and all(filtered) else
        QUALITATIVELY if any(match) and any(filtered) else DISAGREES, ''))
    paper = [r for r in runs if 'El Centro 1.4 g' in r['case'].label]
    tripped = [r for r in paper if r['status'] != 'finished']
    out.append((FAMILY5_STATEMENTS[4], ', '.join(
        f"{r['case'].label.split(',')[0]}: {r['status']}" for r in paper),
        AGREES if not tripped else DISAGREES, '; '.join(
            f"{r['case'].label.split(',')[0]}: {r['reason']}" for r in tripped)))
    return out


def family6_verdicts(results):
    """[(statement, simulation, verdict, cause)] of family 6 (section 4.5.4)."""
    try:
        osc = {(f, k, a, fr): _find(results, 6, f'{f} Hz', f'knob {k}', f'{a} g', fr)[
            'u_oscillation_rms'] for f in (1, 3) for k in (0, 9) for a, fr in (
                ('0.001', '100 lb'), ('0.001', 'off'), ('0.01', '100 lb'))}
    except KeyError:
        return [(s, 'not run', DISAGREES, '') for s in FAMILY6_STATEMENTS]
    mm = 1e3
    cycle = [osc[(f, 0, '0.001', '100 lb')] >= 20 * osc[(f, 0, '0.001', 'off')] for f in (1, 3)]
    out = [(FAMILY6_STATEMENTS[0], 'knob 0, 0.001 g: u - u_linear rms ' + ', '.join(
        f"{f} Hz {mm * osc[(f, 0, '0.001', '100 lb')]:.3f} mm" for f in (1, 3))
        + ' in the last 4 s', AGREES if all(cycle) else DISAGREES, '')]
    small = [osc[(f, 9, '0.001', '100 lb')] < osc[(f, 0, '0.001', '100 lb')] for f in (1, 3)]
    large = [osc[(f, 9, '0.01', '100 lb')] < osc[(f, 0, '0.01', '100 lb')] for f in (1, 3)]
    bigger = [f for f, ok in zip((1, 3), large) if not ok]
    out.append((FAMILY6_STATEMENTS[1], 'knob 0 -> 9: ' + '; '.join(
        f"{f} Hz {mm * osc[(f, 0, a, '100 lb')]:.3f} -> {mm * osc[(f, 9, a, '100 lb')]:.3f} mm "
        f"at {a} g" for a in ('0.001', '0.01') for f in (1, 3)),
        AGREES if all(small) and all(large) else QUALITATIVELY if all(small) else DISAGREES,
        '; '.join(f"{f} Hz, knob 9: at rest after 0.001 g "
                  f"({mm * osc[(f, 9, '0.001', '100 lb')]:.4f} mm), in a cycle after 0.01 g: "
                  'the loop with friction has more than one attractor, and which it ends in '
                  'depends on its state when the excitation stops' for f in bigger)))
    off = max(osc[(f, k, '0.001', 'off')] for f in (1, 3) for k in (0, 9))
    out.append((FAMILY6_STATEMENTS[2], f'friction off: {mm * off:.5f} mm rms at most',
                AGREES if all(cycle) else DISAGREES, ''))
    return out


def verdict_table(rows):
    """Markdown of [(statement, simulation, verdict, cause)] rows (issue 18: every family
    ends with one)."""
    return _table(['statement (section)', 'simulation', 'verdict', 'cause of the difference'],
                  rows)


# --------------------------------------------------------------------------- figures
def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _frf_axes(ax_mag, ax_ph, r, db=False, label='measured', color='tab:red', target=True):
    if 'H' not in r:
        ax_mag.set_title(f"{r['case'].label}\n{r['status']}", fontsize=8)
        return
    f = r['freq']
    mag = (lambda x: 20 * np.log10(np.abs(x))) if db else np.abs
    plot = ax_mag.semilogx if db else ax_mag.loglog
    plot(f, mag(r['H']), color=color, lw=0.8, label=label)
    ax_ph.semilogx(f, np.degrees(np.angle(r['H'])), color=color, lw=0.8)
    if target:
        plot(f, mag(r['V']), '--', color='tab:blue', lw=0.9, label='target')
        ax_ph.semilogx(f, np.degrees(np.angle(r['V'])), '--', color='tab:blue', lw=0.9)
    ax_mag.set_title(r['case'].label, fontsize=8)
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which='both', alpha=0.3)
        ax.tick_params(labelsize=7)
    ax_ph.set_ylim(-200, 200)


def frf_grid(groups, path, ncols=4, db=False, ylabel='|F/w| [kg]'):
    """Magnitude above phase per case; `groups` = [[result, overlay results...], ...], the
    overlays (e.g. the nonlinear plant) drawn thinner, the target dashed (Figs. 4.7-4.16)."""
    plt = _pyplot()
    nrows = math.ceil(len(groups) / ncols)
    fig, axes = plt.subplots(2 * nrows, ncols, figsize=(3.4 * ncols, 4.4 * nrows),
                             squeeze=False)
    for i, group in enumerate(groups):
        row, col = 2 * (i // ncols), i % ncols
        for j, r in enumerate(group):
            _frf_axes(axes[row, col], axes[row + 1, col], r, db, target=(j == 0),
                      label=r['case'].label.split(', ')[-1] if len(group) > 1 else 'measured',
                      color=('tab:red', 'tab:orange', 'tab:green')[j])
        axes[row, col].legend(fontsize=6)
        axes[row, col].set_ylabel(ylabel + (' [dB]' if db else ''), fontsize=7)
        axes[row + 1, col].set_ylabel('phase [deg]', fontsize=7)
        axes[row + 1, col].set_xlabel('frequency [Hz]', fontsize=7)
    for i in range(len(groups), nrows * ncols):
        axes[2 * (i // ncols), i % ncols].axis('off')
        axes[2 * (i // ncols) + 1, i % ncols].axis('off')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def valve_rows(results, path):
    """Per case: magnitude, phase and the valve-command time series (Figs. 4.11-4.13)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(results), 3, figsize=(13, 2.6 * len(results)), squeeze=False)
    for i, r in enumerate(results):
        _frf_axes(axes[i, 0], axes[i, 1], r)
        v, fs = r['valve']
        axes[i, 2].plot(np.arange(v.size) / fs, v, lw=0.4, color='tab:red')
        axes[i, 2].axhline(10, color='k', lw=0.6, ls=':')
        axes[i, 2].axhline(-10, color='k', lw=0.6, ls=':')
        axes[i, 2].set_title(f"valve command, peak {r['valve_peak_v']:.2f} V, "
                             f"saturated {r['saturated_pct']:.2f} %", fontsize=8)
        axes[i, 2].set_ylabel('[V]', fontsize=7)
        axes[i, 0].legend(fontsize=6)
    axes[-1, 2].set_xlabel('time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def time_rows(results, path):
    """PS acceleration against the imitated system, AMD force (raw and 25 Hz low-passed)
    against the VS force from the measured acceleration (Figs. 4.20-4.21); finished runs."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(results), 2, figsize=(13, 2.8 * len(results)), squeeze=False)
    for i, r in enumerate(results):
        fs = r['series_fs']
        x, t = r['ps_accel_series']
        time = np.arange(x.size) / fs
        axes[i, 0].plot(time, x / G, color='tab:red', lw=0.5, label='DS (PS)')
        axes[i, 0].plot(time, t / G, '--', color='tab:blue', lw=0.6, label='imitated system')
        axes[i, 0].set_title(f"{r['case'].label}: PS acceleration, J2 {r['ps_accel_j2']:.1f} %",
                             fontsize=8)
        axes[i, 0].set_ylabel('[g]', fontsize=7)
        raw, vs = r['force_series']
        low, _ = r['force_25hz_series']
        axes[i, 1].plot(time, raw / 1e3, color='tab:red', lw=0.4, label='AMD force')
        axes[i, 1].plot(time, low / 1e3, color='k', lw=0.6, label='AMD force, 25 Hz low-pass')
        axes[i, 1].plot(time, vs / 1e3, '--', color='tab:blue', lw=0.6, label='VS force')
        axes[i, 1].set_title(f"force: J2 {r['force_j2']:.1f} % raw, {r['force_25hz_j2']:.1f} % "
                             '25 Hz low-passed', fontsize=8)
        axes[i, 1].set_ylabel('[kN]', fontsize=7)
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6, loc='upper right')
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _panel_row(results, path, key, draw, xlabel, ylabel):
    """One panel per result in a row: `draw(ax, result)` for those holding `key`."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, max(len(results), 1), figsize=(4.2 * max(len(results), 1), 3.2),
                             squeeze=False)
    for ax, r in zip(axes[0], results):
        ax.set_title(r['case'].label, fontsize=8)
        if key not in r:
            continue
        draw(ax, r)
        ax.set_xlabel(xlabel, fontsize=7)
        ax.set_ylabel(ylabel, fontsize=7)
        ax.grid(True, which='both', alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def bearing_frf_grid(results, path):
    """|a_PS / a_g| with the hysteretic bearings and on linear bearings, against the imitated
    system at 7000 and at 6000 lb/in (family 7, Fig. 4.19)."""
    def draw(ax, r):
        f = r['freq']
        m = f <= 20.0
        ax.semilogy(f[m], np.abs(r['H'][m]), color='tab:red', lw=0.9, label='hysteretic bearings')
        if 'twin_H' in r:
            ax.semilogy(f[m], np.abs(r['twin_H'][m]), color='tab:orange', lw=0.7,
                        label='linear bearings')
        ax.semilogy(f[m], np.abs(r['V'][m]), '--', color='tab:blue', lw=0.9,
                    label='imitated, 7000 lb/in')
        if 'V_6000' in r:
            ax.semilogy(f[m], np.abs(r['V_6000'][m]), ':', color='k', lw=0.9,
                        label='imitated, 6000 lb/in')

    _panel_row(results, path, 'H', draw, 'frequency [Hz]', '|a_PS / a_g| [-]')


def friction_loops(results, path):
    """Force against the stroke, A_p dP and the load cells, per ramp velocity (Fig. 3.33)."""
    def draw(ax, r):
        x, dp, lc = r['loop_series']
        ax.plot(x / INCH, dp / LB, color='tab:blue', lw=0.6, label='A_p ΔP')
        ax.plot(x / INCH, lc / LB, color='tab:red', lw=0.6, label='load cells')
        ax.set_ylim(-400, 400)

    _panel_row(results, path, 'loop_series', draw, 'stroke [in]', 'force [lb]')


MODEL_STYLES = {'rig': ('-', 'tab:red', 0.9), 'model': ('-', 'tab:green', 0.6),
                'eq_3_14': ('--', 'tab:blue', 0.9), 'eq_3_13': (':', 'k', 0.9)}


def transfer_grid(columns, rows, path):
    """Magnitude above phase per row, one column per test (Figs. 3.35-3.52): `columns` =
    [(title, family-9 result)], `rows` = [(output, ylabel, factor)] (factor: e.g. -A_p for
    the force from delta_p); the runs of `MODELS` each test has, styled by `MODEL_STYLES`."""
    plt = _pyplot()
    fig, axes = plt.subplots(2 * len(rows), len(columns), squeeze=False,
                             figsize=(3.6 * len(columns), 2.0 * len(rows) + 0.6))
    for j, (title, r) in enumerate(columns):
        axes[0, j].set_title(title, fontsize=8)
        for i, (o, ylabel, factor) in enumerate(rows):
            ax_mag, ax_ph = axes[2 * i, j], axes[2 * i + 1, j]
            for m in MODELS:
                if m not in r.get('frf', {}):
                    continue
                freq, H = r['frf'][m]
                ls, color, lw = MODEL_STYLES[m]
                h = factor(r) * H[o]
                ax_mag.loglog(freq, np.abs(h), ls, color=color, lw=lw, label=MODEL_LABELS[m])
                ax_ph.semilogx(freq, np.degrees(np.angle(h)), ls, color=color, lw=lw)
            ax_mag.set_ylabel(ylabel, fontsize=7)
            ax_ph.set_ylabel('phase [deg]', fontsize=7)
            ax_ph.set_ylim(-200, 200)
            for ax in (ax_mag, ax_ph):
                ax.grid(True, which='both', alpha=0.3)
                ax.tick_params(labelsize=7)
        axes[-1, j].set_xlabel('frequency [Hz]', fontsize=7)
        axes[0, j].legend(fontsize=5)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def amplitude_panel(results, path):
    """|u -> dP| near the oil column at knobs (1, 0), the rig and the nonlinear model at each
    amplitude against eq. 3.14 (the nonlinear model's amplitude misfit, Fig. 3.36)."""
    def draw(ax, _):
        for r, lw in zip(results, (1.0, 0.6)):
            amplitude = r['case'].label.rsplit(' u ', 1)[1]
            for m in ('rig', 'model'):
                freq, H = r['frf'][m]
                band = (freq >= 5.0) & (freq <= 100.0)
                ax.loglog(freq[band], np.abs(H['delta_p'][band]), MODEL_STYLES[m][0],
                          color=MODEL_STYLES[m][1], lw=lw, label=f'{MODEL_LABELS[m]}, {amplitude}')
        freq, H = results[0]['frf']['eq_3_14']
        band = (freq >= 5.0) & (freq <= 100.0)
        ax.loglog(freq[band], np.abs(H['delta_p'][band]), '--', color='tab:blue', lw=0.9,
                  label=MODEL_LABELS['eq_3_14'])

    _panel_row(results[:1], path, 'frf', draw, 'frequency [Hz]', '|ΔP / u| [Pa/m]')


def limit_cycle_grid(results, path):
    """Program command with the nonlinear plant against the linear plant's (Fig. 4.24)."""
    plt = _pyplot()
    ncols = 3
    nrows = math.ceil(len(results) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(14, 2.3 * nrows), squeeze=False)
    for ax, r in zip(axes.flat, results):
        ax.set_title(r['case'].label, fontsize=8)
        if 'u_series' not in r:
            continue
        u, u_lin = r['u_series']
        time = np.arange(u.size) / r['series_fs']
        ax.plot(time, 1e3 * u, color='tab:red', lw=0.5, label='nonlinear plant')
        ax.plot(time, 1e3 * u_lin, '--', color='tab:blue', lw=0.5, label='linear plant')
        ax.axvspan(time[-1] - TAIL_S, time[-1], color='0.9')
        ax.set_title(f"{r['case'].label}: tail rms {1e3 * r['u_oscillation_rms']:.3f} mm",
                     fontsize=8)
        ax.set_ylabel('u [mm]', fontsize=7)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6)
    for ax in axes[-1]:
        ax.set_xlabel('time [s] (shaded: the tail measured)', fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --------------------------------------------------------------------------- report
PAPER = {
    1: 'Figs. 4.7-4.9, 0.5 g multisine: the AMD + controller matches H_Fw^VS near the natural '
       'frequency for every VS and both knob settings. For 5-15 Hz with K_p knob 0 the response '
       'deviates above 20 Hz (harmonics near the 27 Hz oil column), less with knob 9; 20-30 Hz: '
       'no significant deviation; 35-40 Hz: a deviation left of the natural frequency. No error '
       'figures are given.',
    2: 'Figs. 4.11-4.13, 0.5 g: at 5 % the valve command stays near 50 % of saturation and the '
       'response matches; at 2 % it just saturates and the resonant peak is not reached; at '
       '1 % it saturates over long periods, the peak is much lower and narrower, with a third '
       'harmonic. The 2 Hz VS saturates for long durations; its peak is smaller.',
    3: 'Fig. 4.14: designed from eq. 3.13 (no servovalve), the 5-20 Hz VS are still '
       'represented closely.',
    4: 'Fig. 4.15: realistic 2-DOF, the first mode is well represented; the second peak is '
       'about 100 times smaller and dominated by harmonics. Fig. 4.16: exaggerated 2-DOF, both '
       'modes represented; the 3 and 5 Hz peaks are shorter (flow demand); harmonics near the '
       'oil column with knob 0, mitigated with knob 9.',
    5: 'Fig. 4.19: PS acceleration / a_g matches the imitated system, the VS peak off by about '
       '0.5 Hz (the bearings). Figs. 4.20-4.21 (El Centro, 0.9 g for 5 Hz, 1.4 g for 7 and '
       '10 Hz): the PS acceleration mismatches, mostly in the transients (bearings); the AMD '
       'force matches the VS force from the measured acceleration, with high-frequency content '
       'at the oil column that a 25 Hz low-pass removes.',
    6: 'Figs. 4.23-4.24: for small excitation, 1 and 3 Hz VS, the program command u shows '
       'self-sustained oscillations, much smaller with the K_p knob at its maximum; the model '
       'with 100 lb friction shows the same effect with a lower amplitude than the rig.',
    7: '3.3.1.1: "when the input excitation is only from the AMD ... the total horizontal '
       'stiffness is about 7000lb/in"; "When the excitation is from the shake table ... closer '
       'to 6000lb/in"; "The damping coefficient of the bearings ... increases with increasing '
       'amplitude". 4.5.2: the VS peak of Fig. 4.19 "a little off (in the order of 0.5Hz)", '
       '"most probably caused by fluctuation in the bearings\' parameters". 4.5.3: the PS '
       'acceleration under El Centro mismatches, "a result of the uncertain properties of the '
       'elastomeric bearings", while the AMD force matches the VS force (Fig. 4.21).',
    8: '3.5.1, Fig. 3.33: at constant velocity the actuator force is the friction; "The '
       'friction measured from the ΔP cell is larger than that measured using the load cells, '
       'suggesting that there is friction internally in the actuator. The magnitude of the '
       'friction is about 100lb"; "for larger velocities, acceleration effects begin to appear '
       'at the corners of the hysteresis loops".',
    9: '3.5.2.2, u a 0.2 in multisine to 128 Hz, knobs (K_e, K_p) = (1, 0), (2, 5), (1, 9): '
       'u -> ΔP, LVDT and acceleration against eq. 3.13 and 3.14 (Figs. 3.35, 3.37, 3.39): '
       '"the addition of the servovalve dynamics in the model significantly improves" the '
       'fit, "only the oil column frequency is apparent" up to 100 Hz. Figs. 3.36, 3.38, 3.40: '
       'the linear model agrees with the experiment for all three; the nonlinear model (eq. '
       '3.4 with the servovalve) does not, "more obvious" at K_p 0: "the oil column frequency '
       'is correctly estimated, however the amplitude is not predicted well"; as K_p grows the '
       'nonlinear and linear model "become similar". 3.5.2.3, Fig. 3.41: H_Fu and H_Fw at '
       '(1, 0), (1, 9) against eq. 3.14. 3.5.4, Figs. 3.48-3.51: the AMD on the bearings, '
       '(1, 0) and (1, 9), "much better" with the servovalve, "especially" at K_p 9; Fig. '
       '3.52: u = 0, a 0.5 g table multisine to 100 Hz, (1, 0): the frequency predicted well, '
       'a discrepancy at high frequencies (the table\'s rotation).',
    10: '3.5.3, Fig. 3.42 (proof mass locked, table multisine 0.5 g): "While the fundamental '
        'frequency of the physical subsystem is well predicted, there is an additional peak at '
        'approximately 45 Hz"; the accelerations carry high-frequency components, which a '
        '25 Hz low-pass removes (Figs. 3.43-3.44); the extension\'s accelerometer reads '
        '"slightly different", and (extension acceleration - table acceleration)/height shows '
        'a "rotational acceleration of significant amplitude" (Fig. 3.46); eq. 3.15a driven by '
        'it reproduces the measurement (Fig. 3.47). 3.5.4, Fig. 3.52 (AMD resting, hydraulics '
        'on, K_p knob 0): the frequency predicted well, a discrepancy at high frequencies, '
        'attributed to the same rotation. The paper gives no model of the rotation and none of '
        'its parameters.',
}

TITLES = {1: 'AMD alone, 1-DOF VS 5-40 Hz (Figs. 4.7-4.9)',
          2: 'Servovalve saturation: 5 Hz VS at 5, 2, 1 % and the 2 Hz VS (Figs. 4.11-4.13)',
          3: 'Controller designed without the servovalve model (Fig. 4.14)',
          4: 'Two-DOF VS, realistic and exaggerated (Figs. 4.15-4.16)',
          5: 'DS with the PS: multisine and El Centro (Figs. 4.19-4.21)',
          6: 'Limit cycles from friction (Figs. 4.23-4.24)',
          7: 'Amplitude-dependent bearings: the peak shift and the El Centro mismatch '
             '(3.3.1.1, Figs. 4.19-4.20)',
          8: 'The load cell against A_p dP: the friction test (Fig. 3.33)',
          9: 'The linear against the nonlinear AMD model, knobs (1, 0), (2, 5), (1, 9) '
             '(Figs. 3.35-3.41, 3.48-3.52)',
          10: 'The rotating table extension: the extra peak near 45 Hz (3.5.3-3.5.4, Figs. 3.42, '
              '3.52)'}


def _number(x, spec, none=''):
    return none if math.isnan(x) else format(x, spec)


def _pct(x):
    return '' if x is None or (isinstance(x, float) and math.isnan(x)) else f'{100 * x:.1f} %'


def _table(headers, rows):
    def cell(c):
        return str(c).replace('|', '\\|')        # |H| in a cell is not a column
    lines = ['| ' + ' | '.join(cell(h) for h in headers) + ' |', '|' + '---|' * len(headers)]
    lines += ['| ' + ' | '.join(cell(c) for c in row) + ' |' for row in rows]
    return '\n'.join(lines)


def _frf_row(r):
    if 'e' not in r:
        return [r['case'].label, f"{r['status']} {r['reason']}".strip(), '', '', '', '']
    p = r['peak']
    return [r['case'].label, _pct(r['e']), f"{r['mag_db']:.2f}", f"{r['phase_deg']:.1f}",
            f'{p.freq_error_hz:+.2f}', f'{p.height_error_db:+.2f}']


FRF_HEADERS = ['case', 'e', '|H| err max [dB]', 'phase err max [deg]', 'peak f err [Hz]',
               'peak height err [dB]']


def _section(family, results, out_dir, sweep_rows):
    """Markdown of one family; writes its figures into out_dir/reproduction/."""
    fig_dir = out_dir / 'reproduction'
    runs = _by(results, family)
    text = [f'## {family}. {TITLES[family]}', '', f'**Paper.** {PAPER[family]}', '']
    figures = []
    if family == 1:
        rows = []
        for knob in (0, 9):
            lin = [r for r in runs if f'knob {knob}, linear' in r['case'].label]
            non = [r for r in runs if f'knob {knob}, nonlinear' in r['case'].label]
            name = f'fig4_7-4_9_kp{knob}.png'
            frf_grid([[a, b] for a, b in zip(lin, non)], fig_dir / name)
            figures.append(name)
            for a, b in zip(lin, non):
                rows.append([a['case'].label.rsplit(',', 1)[0], _pct(a.get('e')),
                             _pct(a.get('e_predicted')), _pct(a.get('e_design')), _pct(b.get('e')),
                             f"{b['peak'].height_error_db:+.2f}" if 'peak' in b else b['status'],
                             f"{b['valve_peak_v']:.2f}" if 'valve_peak_v' in b else ''])
        text.append(_table(['VS, knobs', 'e linear plant', 'e predicted (simulated loop)',
                            'e design stage (docs/design.md)', 'e nonlinear plant',
                            'nonlinear peak height err [dB]', 'nonlinear valve peak [V]'], rows))
        text += ['', f'The same 16 linear runs through `ds-sweep {SWEEP_FILE}` '
                 f'({len(sweep_rows)} rows, `reproduction/sweep_results.csv`).']
    elif family == 2:
        runs = [r for r in runs if r['case'].label.endswith('; ' + DEFAULT_READING)]
        for knob, fig in ((0, '4_11'), (9, '4_12')):
            name = f'fig{fig}_kp{knob}.png'
            valve_rows([r for r in runs if r['case'].label.startswith('5 Hz')
                        and f'knob {knob}' in r['case'].label], fig_dir / name)
            figures.append(name)
        valve_rows([r for r in runs if r['case'].label.startswith('2 Hz')],
                   fig_dir / 'fig4_13.png')
        figures.append('fig4_13.png')
        text.append(_table(['case', 'valve peak [V]', '0.8-1.2 f_VS part: peak [V]',
                            'the rest: peak [V]',
                            'saturated samples', 'saturated cycles', 'measured/target peak',
                            'peak height err [dB]', 'e'],
                           [[r['case'].label, f"{r.get('valve_peak_v', math.nan):.2f}",
                             f"{r.get('valve_band_peak_v', math.nan):.2f}",
                             f"{r.get('valve_rest_peak_v', math.nan):.2f}",
                             f"{r.get('saturated_pct', math.nan):.2f} %",
                             f"{r.get('saturated_cycles_pct', math.nan):.1f} %",
                             f"{r['peak'].peak_F / r['peak'].peak_V:.3f}" if 'peak' in r
                             else r['status'], f"{r['peak'].height_error_db:+.2f}"
                             if 'peak' in r else '', _pct(r.get('e'))] for r in runs]))
        text += ['', f'Readings of the paper\'s "0.5 g multisine" (the table above: '
                 f'{DEFAULT_READING}, the scenarios\' meaning). "Cycles" are windows of one VS '
                 f'period from the first table sample on; "50 %" is {HALF_VALVE[0]:g}-'
                 f'{HALF_VALVE[1]:g} % of saturation; "just saturates": in at most '
                 f'{JUST_SATURATES:g} % of the cycles, with none at 5 %; "significant periods": '
                 f'at least {LONG_SATURATION:g} % of the cycles (both 2 Hz panels); '
                 f'"significantly less": at most {MUCH_LOWER_PEAK:g} of the target; 35-40 Hz: '
                 "the target force within the interlock's rating and both runs finishing. "
                 'Agrees qualitatively: 5 % unsaturated; 2 % saturating; 1 % saturating more '
                 'than 2 % with a lower peak and a larger third harmonic than 5 %; a 2 Hz panel '
                 'saturating, both finishing; the target force within A_p P_S. The verdicts '
                 'are the last table.']
    elif family in (3, 4):
        name = 'fig4_14.png' if family == 3 else 'fig4_15-4_16.png'
        frf_grid([[r] for r in runs], fig_dir / name, ncols=4, db=(family == 4))
        figures.append(name)
        text.append(_table(FRF_HEADERS, [_frf_row(r) for r in runs]))
    elif family == 5:
        multi = [r for r in runs if 'multisine' in r['case'].label]
        quake = [r for r in runs if 'El Centro' in r['case'].label]
        frf_grid([[r] for r in multi], fig_dir / 'fig4_19.png', ncols=3,
                 ylabel='|a_PS / a_g| [-]')
        time_rows([r for r in quake if 'force_series' in r], fig_dir / 'fig4_20-4_21.png')
        figures += ['fig4_19.png', 'fig4_20-4_21.png']
        text += [_table(['case', 'e', '|H| err max [dB]', 'phase err max [deg]', 'mode',
                         'target [Hz]', 'measured [Hz]', 'shift [Hz]', 'height err [dB]',
                         'linear plant: shift [Hz]', 'height err [dB]'],
                        [([r['case'].label, _pct(r['e']), f"{r['mag_db']:.2f}",
                           f"{r['phase_deg']:.1f}"] if i == 0 else [''] * 4)
                         + [i + 1, f'{p.f_peak_V:.2f}', f'{p.f_peak_F:.2f}',
                            f'{p.freq_error_hz:+.2f}', f'{p.height_error_db:+.2f}']
                         + ([f"{r['twin_modes'][i].freq_error_hz:+.2f}",
                             f"{r['twin_modes'][i].height_error_db:+.2f}"]
                            if i < len(r.get('twin_modes', ())) else [_twin_outcome(r), ''])
                         for r in multi for i, p in enumerate(r.get('modes', ()))]
                        + [[r['case'].label, f"{r['status']} {r['reason']}"] + [''] * 9
                           for r in multi if 'modes' not in r]), '',
                 'Each mode of the imitated system (eq. 4.25: a 1-DOF VS on the PS has two), '
                 'its peak found among the target\'s local maxima and measured within 25 % of '
                 'its frequency (`mode_peaks`).', '',
                 _table(['case', 'PS accel J2', 'PS accel J3', 'force J2 raw', 'force J3 raw',
                         'force J2 25 Hz', 'force J3 25 Hz', 'force delay [ms]'],
                        [[r['case'].label] + ([f"{r[k]:.1f} %" for k in (
                            'ps_accel_j2', 'ps_accel_j3', 'force_j2', 'force_j3',
                            'force_25hz_j2', 'force_25hz_j3')] + [f"{r['force_delay_ms']:.2f}"]
                            if 'force_j2' in r else [r['status']] + [''] * 6) for r in quake])]
    elif family == 7:
        multi = [r for r in runs if 'multisine' in r['case'].label and 'bearings:' not in
                 r['case'].label]
        quake = [r for r in runs if 'El Centro' in r['case'].label]
        bearing_frf_grid(multi, fig_dir / 'bearings_fig4_19.png')
        time_rows([r for r in quake if 'force_series' in r], fig_dir / 'bearings_fig4_20.png')
        figures += ['bearings_fig4_19.png', 'bearings_fig4_20.png']
        tests = [r for r in runs if r['case'].label.startswith('bearings: ')]
        text += ['Each test with the hysteretic bearings (x_r = '
                 f'{1e3 * BEARING_REFERENCE:g} mm, K_H = 7000 lb/in at small amplitude) and its '
                 'twin on linear bearings (7000 lb/in); the imitated system is the '
                 'small-amplitude model (7000 lb/in), as the paper\'s.', '',
                 _table(['test', 'PS peak [Hz]', 'linear bearings [Hz]', 'equivalent K_H '
                         '[lb/in]', 'PS peak height / linear bearings\''],
                        [[r['case'].label[10:], f"{r.get('ps_peak_hz', math.nan):.3f}",
                          f"{r.get('ps_peak_hz_linear', math.nan):.3f}",
                          f"{r.get('k_equivalent', math.nan) / LB_PER_IN:.0f}",
                          f"{r.get('peak_ratio', math.nan):.2f}"] for r in tests]), '',
                 _table(['DS test', 'mode', 'target [Hz]', 'hysteretic [Hz]', 'shift [Hz]',
                         'linear bearings: shift [Hz]', 'shift against 6000 lb/in [Hz]',
                         'height err [dB]'],
                        [[r['case'].label, i + 1, f'{p.f_peak_V:.2f}', f'{p.f_peak_F:.2f}',
                          f'{p.freq_error_hz:+.2f}', f"{r['twin_modes'][i].freq_error_hz:+.2f}"
                          if i < len(r.get('twin_modes', ())) else _twin_outcome(r),
                          f"{r['modes_6000'][i].freq_error_hz:+.2f}"
                          if i < len(r.get('modes_6000', ())) else '', f'{p.height_error_db:+.1f}']
                         for r in multi for i, p in enumerate(r.get('modes', ()))]), '',
                 _table(['DS test', 'PS accel J2', 'J3', 'J2 against 6000 lb/in',
                         'linear bearings J2', 'J3', 'force J2', 'linear bearings force J2'],
                        [[r['case'].label] + ([f"{r.get(k, math.nan):.1f} %" for k in (
                            'ps_accel_j2', 'ps_accel_j3', 'ps_accel_j2_6000', 'twin_ps_accel_j2',
                            'twin_ps_accel_j3', 'force_j2', 'twin_force_j2')]
                            if 'twin_force_j2' in r and 'force_j2' in r else
                            [f"{r['status']} {r['reason']} (twin: {_twin_outcome(r)})"]
                            + [''] * 6) for r in quake])]
    elif family == 8:
        friction_loops(runs, fig_dir / 'fig3_33.png')
        figures.append('fig3_33.png')
        text += [_table(['ramp velocity', 'friction from A_p ΔP [lb]', 'from the load cells '
                         '[lb]', 'peak A_p ΔP [lb]', 'peak load cells [lb]'],
                        [[r['case'].label] + [f"{r.get(k, math.nan) / LB:.1f}" for k in (
                            'friction_dp', 'friction_lc', 'peak_dp', 'peak_lc')] for r in runs])]
    elif family == 9:
        figures += _model_figures(runs, fig_dir)
        text += ['The rig is the nonlinear plant with its 100 lb friction (section 3.5.1), the '
                 '"experimental data" of the figures; the nonlinear model is the same without '
                 'friction (eq. 3.4 with the servovalve: the paper\'s model has none, 3.2.2.1); '
                 'eq. 3.14 and eq. 3.13 are the linear plant with and without the servovalve. '
                 'Errors: the rms over the lines of 20 log10 |H_model / H_rig|; peaks: the '
                 'oil-column peak of u -> ΔP (a_g -> ΔP when u = 0) and the PS mode of the '
                 f'ps_accel response; "–": no oil-column peak in {OIL_COLUMN_SEARCH[0]:g}-'
                 f'{OIL_COLUMN_SEARCH[1]:g} Hz (the resting test: eq. 3.14\'s ΔP response '
                 'has none there, so the rig\'s largest ΔP line in the band is not an oil '
                 'column and is not shown). The paper\'s 0.2 in '
                 'trips every setting on the program-command rate (2 m/s; a one-off run, not a '
                 'case of the family): the tests run at the scenario\'s 0.1 in, and at 0.025 '
                 'in for the amplitude dependence.', '',
                 _table(['test', 'run', 'oil column [Hz]', 'peak against the rig [dB]',
                         'PS mode [Hz]', 'rms |H| err, whole band: lvdt, ΔP, accel (, PS) [dB]',
                         '1-10 Hz', 'from 20 Hz', 'J2 ΔP'],
                        [[r['case'].label if i == 0 else '', MODEL_LABELS[m],
                          _number(r[f'{m}_oil_hz'], '.2f', '–'),
                          '' if m == 'rig' else _number(_height_db(r, m), '+.2f', '–'),
                          _number(r.get(f'{m}_ps_hz', math.nan), '.2f')]
                         + (['', '', '', ''] if m == 'rig' else [
                             ', '.join(f"{r[f'{m}_{o}_{k}_db']:.1f}" for o in r['frf']['rig'][1])
                             for k in FAMILY9_BANDS] + [f"{r[f'{m}_delta_p_j2']:.1f} %"])
                         for r in runs if 'frf' in r for i, m in enumerate(
                             m for m in MODELS if f'{m}_oil_hz' in r)]
                        + [[r['case'].label, ', '.join(f"{m}: {r.get(f'{m}_status', '')}"
                                                       for m in MODELS)] + [''] * 7
                           for r in runs if 'frf' not in r])]
    elif family == 10:
        more, names = table_section(runs, fig_dir)
        text += more
        figures += names
    elif family == 6:
        limit_cycle_grid(runs, fig_dir / 'fig4_24.png')
        figures.append('fig4_24.png')
        text.append(_table(['case', 'u - u_linear rms [mm]', 'dominant frequency [Hz]',
                            'valve peak [V]'],
                           [[r['case'].label, f"{1e3 * r.get('u_oscillation_rms', math.nan):.4f}",
                             f"{r.get('u_oscillation_hz', math.nan):.2f}",
                             f"{r.get('valve_peak_v', math.nan):.2f}"] for r in runs]))
    text += [''] + [f'![{name}](reproduction/{name})' for name in figures] + ['']
    text += [f'**Verdicts, family {family}.** ' + VERDICT_BOUNDS.get(family, ''), '',
             verdict_table(family_verdicts(family, results)), '']
    return text


def _model_figures(runs, fig_dir):
    """Family 9's figures, written into `fig_dir`; returns their names."""
    def unit(r):
        return 1.0

    def force(r):
        return -r['piston_area']

    alone = [(r['case'].label[10:], r) for r in runs
             if r['case'].label.startswith('AMD alone') and r['case'].label.endswith(' 0.1 in')]
    fig41 = [(f'H_Fu {_knob_text(r)}', r) for _, r in alone if _knob_text(r) != '(2, 5)'] + \
        [(f'H_Fw {_knob_text(r)}', r) for r in runs if 'table' in r['case'].label
         and r['case'].label.startswith('AMD alone')]
    ps = [(r['case'].label, r) for r in runs if 'PS' in r['case'].label]
    amd = [('delta_p', '|ΔP / input|', unit), ('lvdt', '|LVDT / input|', unit),
           ('amd_accel', '|accel / input|', unit)]
    out = []
    for name, columns, rows in (
            ('fig3_35-3_40.png', alone, amd),
            ('fig3_41.png', fig41, [('delta_p', '|F / input| [N/m, kg]', force)]),
            ('fig3_48-3_52.png', ps, amd + [('ps_accel', '|PS accel / input|', unit)])):
        columns = [c for c in columns if 'frf' in c[1]]
        if columns:
            transfer_grid(columns, rows, fig_dir / name)
            out.append(name)
    pair = [_model_test(runs, _setting(1, 0, a)) for a in CHARACTERISATION_AMPLITUDES]
    if all(r is not None and 'model' in r['frf'] for r in pair):
        amplitude_panel(pair, fig_dir / 'fig3_36_amplitude.png')
        out.append('fig3_36_amplitude.png')
    return out


def family_verdicts(family, results):
    """[(statement, simulation, verdict, cause)] of `family` (family 2: one row per statement
    and reading, the reading prefixed to the simulation); a verdict short of agreement whose
    cause the runs do not measure says so ("not established")."""
    if family == 2:
        rows = [(statement, f'{reading}: {measured}', verdict, cause)
                for statement, reading, measured, verdict, cause in readings_table(results)]
    else:
        rows = {1: family1_verdicts, 3: family3_verdicts, 4: family4_verdicts,
                5: family5_verdicts, 6: family6_verdicts, 7: bearing_verdicts,
                8: friction_verdicts, 9: model_verdicts, 10: table_verdicts}[family](results)
    return [(s, m, v, c or ('' if v == AGREES else 'not established')) for s, m, v, c in rows]


VERDICT_BOUNDS = {
    1: f'On the nonlinear plant. A peak is represented well within {PEAK_DB:g} dB and '
       f'{100 * PEAK_REL:g} % of its frequency (qualitatively within 3 times that); a band\'s '
       'deviation is the rms of the magnitude error over its lines (`band_deviation_db`), '
       f'significant from {DEVIATION_DB:g} dB.',
    3: f'A peak within {PEAK_DB:g} dB and {100 * PEAK_REL:g} % (qualitatively 3 times that).',
    4: f'Peaks within {PEAK_DB:g} dB and {100 * PEAK_REL:g} % (qualitatively 3 times that); '
       '"about 100 times": 50-200 (qualitatively at least 10); the harmonics: the rms of the '
       'magnitude error over 20-40 Hz.',
    5: f'Peaks within {PEAK_DB:g} dB and {100 * PEAK_REL:g} % (qualitatively 3 times that); '
       f'a shift "in the order of 0.5Hz": {SHIFT_RANGE[0]:g}-{SHIFT_RANGE[1]:g} Hz '
       f'(qualitatively from {NO_SHIFT:g} Hz); a mismatch: J2 of at least {MISMATCH_J2:g} %; '
       f'a match: force J2 of at most {FORCE_MATCH_J2:g} %.',
    2: 'The bounds of each verdict: the text above.',
    6: 'A limit cycle: u - u_linear over the last 4 s at least 20 times its rms with friction '
       'off.',
    7: f'K_H within {100 * STIFFNESS_TOLERANCE:g} % (qualitatively twice that); a shift '
       f'{SHIFT_RANGE[0]:g}-{SHIFT_RANGE[1]:g} Hz with the linear-bearing twin\'s below '
       f'{NO_SHIFT:g} Hz.',
    8: 'Friction: half the difference of the mean readings on the rising and the falling ramps '
       '(their middle half); "about 100lb": within 10 %; the corners: the peak above the '
       'friction growing with the velocity.',
    9: f'"Good agreement": the oil-column peak within {PEAK_DB:g} dB and {100 * PEAK_REL:g} % '
       f'and the rms |H| error below {DEVIATION_DB:g} dB (qualitatively 3 times each); '
       f'"significantly improves": eq. 3.13 off by {DEVIATION_DB:g} dB or more, eq. 3.14 by '
       f'less; "not predicted well": more than {PEAK_DB:g} dB (qualitatively: the largest at '
       'K_p 0); a resonance: a peak of at least '
       f'{RESONANCE_PROMINENCE:g} dB prominence, "only the oil column": one per response, '
       f'within {100 * PEAK_REL:g} % of eq. 3.14\'s oil column; a discrepancy: an rms error of '
       f'{DEVIATION_DB:g} dB or more; "become similar": the model\'s gap to eq. 3.14 smaller '
       'at each setting in turn; "more accurate" (Fig. 3.41): a smaller rms error with eq. '
       '3.14 in each; "much better, especially" at K_p 9: every output better (qualitatively) '
       'and the gain larger at K_p 9 than at 0; Fig. 3.52: at most qualitatively, as the '
       'table\'s rotation, the paper\'s cause, is off in this family.',
    10: f'The PS mode within {100 * PEAK_REL:g} % of the test without rotation (qualitatively '
        f'3 times that); the extra peak: the largest in {EXTRA_PEAK_BAND[0]:g}-'
        f'{EXTRA_PEAK_BAND[1]:g} Hz, at least {EXTRA_PEAK_DB:g} dB over the test without '
        f'rotation, within {100 * PEAK_REL:g} % of {EXTRA_PEAK_HZ:g} Hz; "high frequency '
        f'components": in each acceleration the rms above {LOW_PASS_HZ:g} Hz (high-passed, '
        f'6-pole zero-phase) at least {100 * HIGH_FREQUENCY_SHARE:g} % of its rms, '
        f'qualitatively: less, but more than without rotation; "very good agreement": J2 at '
        f'most {VERY_GOOD_J2:g} % low-passed at {LOW_PASS_HZ:g} Hz; "slightly different": '
        f'rms(a_g - a_t) at most {100 * SLIGHT_DIFFERENCE:g} % of rms(a_t); a rotation "of '
        f'significant amplitude": one that gives the extra peak its {EXTRA_PEAK_DB:g} dB; a '
        f'"discrepancy at high frequencies": the rms |H| change over {HIGH_BAND[0]:g}-'
        f'{HIGH_BAND[1]:g} Hz at least {DEVIATION_DB:g} dB for every output, under 1 dB over '
        f'{LOW_BAND[0]:g}-{LOW_BAND[1]:g} Hz.'}


def _json_value(value):
    """A result's value as JSON (None for what is not a scalar or a peak: series, arrays,
    models); nan as None."""
    if isinstance(value, PeakErrors):
        return {k: _json_value(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, PeakErrors)
                                                          for v in value):
        return [_json_value(v) for v in value]
    if isinstance(value, tuple) and value and all(
            isinstance(v, (int, float, np.integer, np.floating)) for v in value):
        return [_json_value(v) for v in value]          # a band (lo, hi) [Hz]
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        x = float(value)
        return None if math.isnan(x) else int(value) if isinstance(
            value, (int, np.integer)) else x
    return None


def results_json(results, found, families):
    """Everything the report's numbers come from, for a reader or a test: each case (its
    family, label, scenario, overrides, status and reason) with its scalar metrics (SI units
    but the names ending in _pct, _db, _ms, _hz, _v) and peaks (`PeakErrors` fields: `peak` at
    f_VS, `modes` of the imitated system, `vs_modes` of a 2-DOF VS, `twin_modes` of family 7's
    linear-bearing twin, `modes_6000` against the imitated system with 6000 lb/in), the
    checks, and each family's verdicts."""
    cases_out = []
    for r in results:
        c = r['case']
        metrics = {k: _json_value(v) for k, v in r.items() if k != 'case'}
        cases_out.append({'family': c.family, 'label': c.label, 'scenario': c.base,
                          'overrides': dict(c.overrides), 'twin': dict(c.twin),
                          **{k: v for k, v in metrics.items() if v is not None or k in (
                              'status', 'reason')}})
    return {'cases': cases_out,
            'checks': [{'family': f, 'check': what, 'passed': ok, 'measured': detail}
                       for f, what, ok, detail in found],
            'verdicts': {str(f): [dict(zip(('statement', 'simulation', 'verdict', 'cause'),
                                           row)) for row in family_verdicts(f, results)]
                         for f in families}}


def write_report(results, sweep_rows, found, out_dir, families):
    out_dir = Path(out_dir)
    (out_dir / 'reproduction').mkdir(parents=True, exist_ok=True)
    text = ['# Chapter 4 regenerated in simulation', '',
            'Written by `scripts/reproduce.sh` (`ds-reproduce`); do not edit by hand. '
            'The discussion of where simulation and paper differ is in '
            '[reproduction_notes.md](reproduction_notes.md). Every case\'s metrics, the checks '
            'and the verdicts are also in `reproduction/results.json` '
            '(`reproduction.results_json`).', '',
            'Metrics (docs/analysis.md): e = max|F - V| / max|V| over the excited band, '
            'against the target discretised with a zero-order hold (the simulator holds its '
            'inputs); peak errors at the first VS mode; J2 = 100 std(x_m - x_t)/std(x_t), '
            'J3 = 100 max|x_m - x_t| / max|x_t|.', '', '## Checks', '',
            _table(['family', 'check', 'result', 'measured'],
                   [[f, what, 'pass' if ok else '**FAIL**', detail]
                    for f, what, ok, detail in found]), '']
    for family in families:
        text += _section(family, results, out_dir, sweep_rows)
    path = out_dir / 'reproduction.md'
    path.write_text('\n'.join(text))
    (out_dir / 'reproduction' / 'results.json').write_text(
        json.dumps(results_json(results, found, families), indent=1, ensure_ascii=False) + '\n')
    return path


def _read_csv(path):
    import csv
    with open(path, encoding='utf-8') as stream:
        return [{k: (float(v) if k != 'status' and v not in ('', None) else v)
                 for k, v in row.items()} for row in csv.DictReader(stream)]


def reproduce(out_dir, families=tuple(TITLES), workers=None, progress=True):
    """Run the families, write the report; returns (report path, checks)."""
    out_dir = Path(out_dir)
    todo = [c for c in cases() if c.family in families]
    results = [None] * len(todo)
    sweep_rows = []
    if 1 in families:
        sweep_dir = out_dir / 'reproduction' / 'sweep'
        sweep_dir.mkdir(parents=True, exist_ok=True)
        base, grid, keys = load_sweep(config_dir() / SWEEP_FILE)
        write_sweep(run_sweep(base, grid, workers=workers, progress=progress), keys, sweep_dir)
        sweep_rows = _read_csv(sweep_dir / 'results.csv')
    with process_pool(workers or os.cpu_count()) as pool:
        futures = {pool.submit(run_case, c): i for i, c in enumerate(todo)}
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            results[futures[future]] = future.result()
            if progress:
                print(f'\rds-reproduce: {done}/{len(todo)} cases', end='', file=sys.stderr,
                      flush=True)
    if progress:
        print(file=sys.stderr)
    found = checks(results, sweep_rows)
    return write_report(results, sweep_rows, found, out_dir, families), found


def _families(text):
    try:
        chosen = sorted({int(x) for x in text.split(',')})
    except ValueError:
        chosen = []
    if not chosen or not set(chosen) <= set(TITLES):
        raise argparse.ArgumentTypeError(f"'{text}': comma-separated family numbers of "
                                         f"1-{max(TITLES)}")
    return tuple(chosen)


def main(argv=None):
    p = argparse.ArgumentParser(prog='ds-reproduce', description=__doc__.split('\n\n')[0])
    p.add_argument('--out', type=Path, default=Path('docs'),
                   help='directory for reproduction.md and reproduction/ (default: docs)')
    p.add_argument('--families', type=_families, default=tuple(TITLES),
                   help=f'comma-separated families to run (default: all, 1-{max(TITLES)})')
    p.add_argument('--workers', type=int, default=None,
                   help='worker processes (default: one per core)')
    args = p.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        p.error(f'--workers {args.workers}: must be >= 1')
    try:
        path, found = reproduce(args.out, args.families, args.workers)
    except (ParameterError, OSError) as exc:
        print(f'ds-reproduce: error: {exc}', file=sys.stderr)
        return 2
    failed = [c for c in found if not c[2]]
    for family, what, ok, detail in found:
        print(f"{'pass' if ok else 'FAIL'}  [{family}] {what}: {detail}")
    print(f'report: {path}')
    if failed:
        print(f'ds-reproduce: {len(failed)} of {len(found)} checks failed', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
