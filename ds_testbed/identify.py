"""``ds-identify BAG``: identify the testbed's model parameters from a characterisation test.

The dissertation's Table 3.6 came from matching models to measured frequency responses
(sections 3.5.2-3.5.4, by trial and error). This module does that fit by weighted nonlinear
least squares on the complex FRFs, for two kinds of test:

- **AMD characterisation** (section 3.5.2; `config/amd_characterisation.yaml`): the AMD on the
  table at rest, controller off, a program-command multisine u. The FRFs u -> LVDT, dP and
  proof-mass acceleration give omega_oil, zeta_oil, d and alpha_s of eq. 3.14 (K_e and K_p are
  not fitted: they are the hydraulic controller's gains recorded in the bag).
- **PS characterisation** (sections 3.5.3-3.5.4; `config/ps_characterisation.yaml`): a
  shake-table multisine a_g with the proof mass locked (``amd_ps_locked``, eq. 3.17-3.19) or
  resting on the PS with the hydraulics on and the controller off (``amd_ps``, eq. 3.16). The
  FRFs a_g -> PS and proof-mass acceleration give K_H, C_H and, through the rocking and
  vertical modes near 40 Hz (coupled by K_2v - K_1v), K_1v + K_2v, |K_2v - K_1v| and
  C_1v + C_2v. Not identifiable from horizontal accelerations: which bearing is the stiffer
  (the responses are the same with the bearings swapped) and the split C_1v : C_2v; both are
  kept from the base file (docs/identification.md, measured there).

Method. FRFs by `frf.periodic_frf` (period-synchronous H1 with coherence and the per-line
covariance of the outputs' errors). Lines with coherence below `min_coherence` are dropped;
an FRF that keeps fewer than `MIN_KEPT` (25 %) of its lines refuses the fit
(`IdentificationError`, naming the FRF and its median coherence). The residuals
``H_measured - H_model(theta)`` of each kept line are whitened with the outputs' joint noise
covariance (`_whitening`; plus ``(REL_FLOOR |H|)^2`` for noise-free data), averaged over the
neighbouring lines within `SMOOTHING` of the starting model's narrowest half-bandwidth
(`_smoothed`: a covariance from a few periods alone is too scattered to weight by), real and
imaginary parts; theta is the logarithm of the fitted parameters (positive by construction);
`scipy.optimize.least_squares` ('trf'). Confidence intervals: ``cov = s^2 (J^T J)^-1``
with the residual variance ``s^2 = chi^2 / (m - n)`` (so a model error widens them, not only
noise), 95 % two-sided Student t.
A fit whose model misses an FRF by more than `max_fit_error` (normalised complex error) is
refused too, unless the noise explains the miss (reduced chi^2 <= `NOISE_CHI2`): coherence is
1 for a periodic nonlinear distortion such as friction, so only the fit itself can tell that
the model does not describe the test.

Friction (``method``). Eq. 3.10 says A_p dP = M_t a on the table at rest; the bag measures
both, so a force it lacks (the Coulomb friction of section 3.5.1) is measured too. When it
stands above its noise, ``method='auto'`` fits only the hydraulics of eq. 3.10 (dP and the
spool), driven by the recorded valve command and the measured stroke, on u -> dP: the
mechanics, where friction acts, drops out. That fit is refused above a peak dP of
`MAX_PRESSURE` of P_S - P_R, where the valve's flow nonlinearity biases it; the refusal names
the amplitude to use (docs/identification.md, section 4).

Loop model (``loop``): the model must be the loop that produced the data.

- ``'sampled'``: plant_sim's loop. The open-loop plant (eq. 3.10 / 3.15 with the servovalve) is
  discretised with a zero-order hold at fs (plant_sim holds the valve command and a_g over each
  sample), and eq. 3.12 is closed digitally on the sampled LVDT and dP by the
  hydraulic_controller block: ``v_k = K_e (u_k - x_k) - K_p dP_k``.
- ``'analog'``: a rig with the analog MTS 458: eq. 3.14 / 3.16 closed in continuous time, the
  program command held by the DAC (zero-order hold) and applied `delay_samples` later.
- ``'auto'`` (default): 'analog' for a bag whose master is the hardware_bridge, with the
  link's delay (none for the command computed on the target, ``io_latency`` for one sent from
  the graph), 'sampled' with none otherwise.

Fitting the continuous eq. 3.14 to a simulated bag is biased by up to 0.22 dB / 1 deg
(docs/analysis.md), which is a few per cent on the parameters; the sampled model removes that
bias exactly.

The result is written as a complete testbed YAML (the format of `config/testbed.yaml`: the base
file with the fitted values replaced, each with its 95 % interval and the bag in a comment), which
``testbed_file:`` in a scenario and ``ds-design --testbed`` read directly.
"""
import argparse
import dataclasses
import datetime
import math
import re
import sys
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.stats
import yaml

from ds_controller.design import state_response
from ds_sim.amd import AMDParams, amd_open_loop, close_hydraulic_loop
from ds_sim.amd_ps import PSParams, amd_ps_locked, amd_ps_open_loop
from ds_sim.params import ParameterError, default_testbed_file, from_mapping
from .excitation import build_excitation
from .frf import periodic_frf
from .metrics import complex_error
from .bag import BagError, read_bag
from .report_tool import bag_and_out
from .testbed_file import hydraulic_gains

__all__ = ['IdentificationError', 'FittedParameter', 'Identification', 'LOOP_MODELS',
           'AMD_FITTED', 'PS_FITTED', 'loop_model_of', 'amd_frfs', 'ps_frfs',
           'identify_amd', 'identify_ps', 'identify', 'write_testbed', 'main']

LOOP_MODELS = ('auto', 'sampled', 'analog')
AMD_FITTED = ('oil_column_frequency', 'oil_column_damping', 'flow_gain', 'servovalve_cutoff')
PS_FITTED = ('horizontal_stiffness', 'horizontal_damping', 'vertical_stiffness',
             'vertical_stiffness_difference', 'vertical_damping')
# testbed-file keys set from the fitted combinations (the rest from the base file)
_PS_DERIVED = {'vertical_stiffness_1': ('vertical_stiffness', 'vertical_stiffness_difference'),
               'vertical_stiffness_2': ('vertical_stiffness', 'vertical_stiffness_difference'),
               'vertical_damping_1': ('vertical_damping',),
               'vertical_damping_2': ('vertical_damping',)}
AMD_OUTPUTS = ('lvdt', 'delta_p', 'amd_accel')
# amd_frfs' outputs: the fitted channels, the recorded valve command and A_p dP - M_t a
AMD_CHANNELS = AMD_OUTPUTS + ('valve_command', 'unmodelled_force')
AMD_METHODS = ('auto', 'loop', 'hydraulics')
PS_OUTPUTS = ('ps_accel', 'amd_accel')
MIN_COHERENCE = 0.9         # lines below are dropped from the fit
MIN_KEPT = 0.25             # an FRF keeping fewer of its lines than this fraction is refused
REL_FLOOR = 1e-4            # relative floor of the line standard error (numerical noise)
JOINT_DOF = 4               # outputs whitened jointly where their covariance has >= this x k dof
SETTLED = 1e-3              # transient periods skipped: until the slowest mode decays to this
SMOOTHING = 0.25            # line variances averaged over +- this x the slowest half-bandwidth
MAX_FIT_ERROR = 0.05        # a fit whose model misses an FRF by more is refused
NOISE_CHI2 = 2.0            # a larger miss is refused only if chi^2/dof exceeds this
NOISE_FREE_CHI2 = 1e-6      # below: the data had no noise, the fit is exact and says nothing
MAX_PRESSURE = 0.07         # 'hydraulics' fit: peak |dP| / (P_S - P_R) above is refused
_SYMBOLS = {'oil_column_frequency': 'omega_oil/2pi [Hz]', 'oil_column_damping': 'zeta_oil [-]',
            'flow_gain': 'd [Pa/s/V]', 'servovalve_cutoff': 'alpha_s/2pi [Hz]',
            'horizontal_stiffness': 'K_H [N/m]', 'horizontal_damping': 'C_H [N s/m]',
            'vertical_stiffness': 'K_1v + K_2v [N/m]',
            'vertical_stiffness_difference': '|K_2v - K_1v| [N/m]',
            'vertical_damping': 'C_1v + C_2v [N s/m]'}


class IdentificationError(ValueError):
    """A test that cannot give a trustworthy fit: what is wrong, in words a user can act on."""


@dataclasses.dataclass(frozen=True)
class FittedParameter:
    """A fitted value with its standard error and 95 % confidence interval (same unit)."""

    name: str
    value: float
    initial: float
    std_error: float
    ci_low: float
    ci_high: float

    @property
    def ci_percent(self):
        """Half-width of the 95 % interval relative to the value [%]."""
        return 50.0 * (self.ci_high - self.ci_low) / self.value


@dataclasses.dataclass(frozen=True, eq=False)
class Identification:
    """The outcome of a fit (`identify_amd`, `identify_ps`)."""

    kind: str                   # 'amd' or 'ps'
    parameters: tuple           # FittedParameter, in AMD_FITTED / PS_FITTED order
    amd: AMDParams              # the AMD with the fitted values (kind 'amd') or as used
    ps: PSParams                # the PS with the fitted values (kind 'ps') or as used
    gains: object               # HydraulicGains assumed from the bag
    loop: str                   # 'sampled' or 'analog'
    delay_samples: int
    frf_errors: dict            # FRF name -> normalised complex error of the fit [-]
    coherence: dict             # FRF name -> median coherence over the kept lines
    lines: dict                 # FRF name -> (kept lines, lines)
    chi2_per_dof: float         # reduced chi^2 (1 for a perfect model and honest errors)
    band: tuple                 # fitted band [Hz]
    notes: tuple = ()
    method: str = 'loop'        # 'loop' (the FRFs of eq. 3.14 / 3.16) or 'hydraulics'

    def summary_lines(self):
        out = [f'{self.kind.upper()} fit ({self.method}), loop model {self.loop!r} (I/O delay '
               f'{self.delay_samples} sample(s)), K_e = {self.gains.ke:.6g} V/m, K_p = '
               f'{self.gains.kp:.6g} V/Pa (from the bag), band {self.band[0]:.3g}-'
               f'{self.band[1]:.4g} Hz, reduced chi^2 {self.chi2_per_dof:.3g}',
               f'  {"parameter":<24} {"fitted":>13} {"95 % CI":>27} {"+-%":>7} '
               f'{"start":>12}']
        for p in self.parameters:
            out.append(f'  {_SYMBOLS[p.name]:<24} {p.value:13.6g} [{p.ci_low:12.6g}, '
                       f'{p.ci_high:12.6g}] {p.ci_percent:7.3f} {p.initial:12.6g}')
        for name, e in self.frf_errors.items():
            kept, total = self.lines[name]
            out.append(f'  {name}: fit error {100 * e:.3f} % (max|H - model| / max|H|), '
                       f'median coherence {self.coherence[name]:.4f}, {kept}/{total} lines')
        out.extend(f'  note: {n}' for n in self.notes)
        if self.chi2_per_dof < NOISE_FREE_CHI2:
            out.append(f'  warning: reduced chi^2 {self.chi2_per_dof:.3g}: the data has no '
                       'noise (a simulation without noise.*), so this exact fit and its near-'
                       'zero intervals demonstrate nothing about a measurement; add noise.* to '
                       'the scenario (the instruments of the rig) for intervals worth reading')
        return out


# --------------------------------------------------------------------------- models

def _zoh(A, B, T):
    """Zero-order-hold discretisation (A_d, B_d) by the matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


def _loop_response(open_loop, gains, inputs, outputs, fs, freq, loop, delay_samples):
    """FRF (lines, outputs, inputs) of a valve-driven plant with eq. 3.12 closed around it.

    `open_loop`: `amd_open_loop` / `amd_ps_open_loop` (input ``valve_command``, states ``x``,
    ``delta_p``). `inputs` may name ``u`` (the program command) and the plant's base inputs.
    'sampled': ZOH of the plant at 1/fs, v_k = K_e (u_k - x_k) - K_p dP_k at the samples.
    'analog': eq. 3.12 closed in continuous time (`close_hydraulic_loop`), then a ZOH at 1/fs;
    the program command is applied `delay_samples` later.
    """
    T = 1.0 / fs
    z = np.exp(2j * math.pi * np.asarray(freq) * T)
    labels = list(open_loop.input_labels)
    states = list(open_loop.state_labels)
    C = np.asarray(open_loop.C)[[list(open_loop.output_labels).index(o) for o in outputs]]
    if loop == 'sampled':
        Ad, Bd = _zoh(np.asarray(open_loop.A), np.asarray(open_loop.B), T)
        bv = Bd[:, [labels.index('valve_command')]]
        row = np.zeros((1, len(states)))
        row[0, states.index('x')] = -gains.ke
        row[0, states.index('delta_p')] = -gains.kp
        columns = {name: Bd[:, [i]] for i, name in enumerate(labels)}
        columns['u'] = gains.ke * bv
        A, B = Ad + bv @ row, np.hstack([columns[name] for name in inputs])
        return state_response(A, B, C, z)
    closed = close_hydraulic_loop(open_loop, gains)
    cl_labels = list(closed.input_labels)
    Ad, Bd = _zoh(np.asarray(closed.A), np.asarray(closed.B)[:, [cl_labels.index(i)
                                                                   for i in inputs]], T)
    H = state_response(Ad, Bd, C, z)
    if 'u' in inputs:
        H[:, :, inputs.index('u')] *= z[:, None] ** -delay_samples
    return H


def _ps_with(ps, values):
    """PSParams with the `PS_FITTED` values. Which bearing is the stiffer (the sign of
    K_2v - K_1v) and the split C_1v : C_2v are kept as in `ps`."""
    sign = 1.0 if ps.vertical_stiffness_2 >= ps.vertical_stiffness_1 else -1.0
    c_total = ps.vertical_damping_1 + ps.vertical_damping_2
    c_share = ps.vertical_damping_1 / c_total if c_total > 0 else 0.5
    kv, dk, cv = (values[n] for n in PS_FITTED[2:])
    return ps.replace(horizontal_stiffness=values['horizontal_stiffness'],
                      horizontal_damping=values['horizontal_damping'],
                      vertical_stiffness_1=(kv - sign * dk) / 2,
                      vertical_stiffness_2=(kv + sign * dk) / 2,
                      vertical_damping_1=c_share * cv, vertical_damping_2=(1 - c_share) * cv)


def _ps_values(ps):
    """The `PS_FITTED` combinations of `ps` (a bearing difference of at least 0.1 % of the
    sum, so that its logarithm exists)."""
    kv = ps.vertical_stiffness_1 + ps.vertical_stiffness_2
    return {'horizontal_stiffness': ps.horizontal_stiffness,
            'horizontal_damping': ps.horizontal_damping, 'vertical_stiffness': kv,
            'vertical_stiffness_difference': max(abs(ps.vertical_stiffness_2 -
                                                     ps.vertical_stiffness_1), 1e-3 * kv),
            'vertical_damping': ps.vertical_damping_1 + ps.vertical_damping_2}


def _ps_response(plant, amd, ps, gains, fs, freq, loop):
    """a_g -> (ps_accel, amd_accel) of eq. 3.19 (locked) or eq. 3.16 (u = 0), ZOH on a_g."""
    if plant == 'amd_ps_locked':
        locked = amd_ps_locked(ps, amd)
        Ad, Bd = _zoh(np.asarray(locked.A), np.asarray(locked.B)[:, [0]], 1.0 / fs)
        C = np.asarray(locked.C)[[list(locked.output_labels).index(o) for o in PS_OUTPUTS]]
        return state_response(Ad, Bd, C, np.exp(2j * math.pi * np.asarray(freq) / fs))
    return _loop_response(amd_ps_open_loop(amd, ps), gains, ['a_g'], PS_OUTPUTS, fs, freq,
                          loop, 0)


# --------------------------------------------------------------------------- the bag

def loop_model_of(result, loop='auto', delay_samples=None):
    """(loop model, I/O delay in samples) for a test: see the module docstring."""
    if loop not in LOOP_MODELS:
        raise ParameterError('loop', loop, f'one of {list(LOOP_MODELS)}')
    # a rig bag carries the hardware_bridge's config, which names the rig's description and
    # where the commands came from: the target's filter (its latency, 0 in the emulator) or
    # the graph over a link of io_latency samples (1 in a bag from before that parameter)
    bridge = result.resolved.get('hardware_bridge', ({}, {}))[0]
    rig = bool(bridge.get('rig_description'))
    if loop == 'auto':
        loop = 'analog' if rig else 'sampled'
    if delay_samples is None:
        delay_samples = 0 if not rig or bridge.get('controller_location') == 'target' else \
            bridge.get('io_latency', 1)
    if isinstance(delay_samples, bool) or not isinstance(delay_samples, (int, np.integer)) \
            or not 0 <= delay_samples <= 8:
        raise ParameterError('delay_samples', delay_samples, 'an integer in [0, 8]')
    if loop == 'sampled' and delay_samples:
        raise ParameterError('delay_samples', delay_samples, "0 with loop 'sampled' (plant_sim "
                             'applies each valve command over the sample it answers)')
    return loop, int(delay_samples)


def _config(result, spec):
    if spec not in result.resolved:
        raise IdentificationError(f'the bag has no {spec} config: it does not describe its '
                                  f'test (configs found: {sorted(result.resolved)})')
    return result.resolved[spec]


def _multisine(result, name):
    signal = build_excitation(*_config(result, 'signal_generator')).signals.get(name)
    if signal is None or 'excited_bins' not in signal.metadata:
        kind = None if signal is None else signal.description.get('type')
        what = 'program command (reference.*)' if name == 'reference' else 'shake table (table.*)'
        raise IdentificationError(f'the test needs a periodic multisine {what} excitation; '
                                  f'this one has {name}.type = {kind!r}')
    return signal


def _channels(result, names):
    missing = [c for c in names if c not in result.channels]
    if missing:
        raise IdentificationError(f'the bag lacks the channel(s) {missing} (has '
                                  f'{list(result.channels)})')
    return np.column_stack([result.channel(c) for c in names])


def _estimate(u, y, signal, fs, skip_periods, settling_time):
    meta = signal.metadata
    if skip_periods is None:              # the fade-in and the transient after it
        fade = signal.description.get('fade_in') or 0.0
        skip_periods = max(1, math.ceil((fade + settling_time) * fs / meta['period_samples']))
    if meta['periods'] - skip_periods < 2:
        raise IdentificationError(
            f"the multisine has {meta['periods']} period(s); with {skip_periods} skipped as "
            'transient at least 2 must remain for the coherence and the line errors '
            f'(periods >= {skip_periods + 2})')
    try:
        return periodic_frf(u, y, meta['period_samples'], meta['excited_bins'],
                            skip_periods=skip_periods, fs=fs,
                            start=meta['first_period_start'])
    except ParameterError as exc:
        raise IdentificationError(f'the record is too short for the multisine: {exc}') \
            from None


def amd_frfs(result, skip_periods=None, settling_time=0.0, amd=None):
    """FRFs u -> `AMD_CHANNELS` of an AMD characterisation test (`FRFEstimate`): lvdt,
    delta_p, amd_accel, valve_command and the unmodelled force A_p dP - M_t a of `amd`
    (AMDParams; default the test's testbed), zero in eq. 3.10 (the table at rest).

    `skip_periods` None: the periods covering the fade-in and `settling_time` [s] after it.
    Refuses (`IdentificationError`) a test that is not one: AMD not on the table, a DS
    controller running, no program-command multisine, channels missing, a tripped test."""
    plant_p, _ = _config(result, 'plant_sim')
    ds_p, _ = _config(result, 'ds_controller')
    if plant_p.get('plant') != 'amd_on_table':
        raise IdentificationError(f"AMD identification needs the AMD on the table (plant "
                                  f"'amd_on_table'); this test ran {plant_p.get('plant')!r}")
    if ds_p.get('controller') != 'none' or not ds_p.get('use_reference'):
        raise IdentificationError('AMD identification needs the controller off with the '
                                  "program-command reference (ds_controller.controller 'none', "
                                  f"use_reference true); this test has controller "
                                  f"{ds_p.get('controller')!r}, use_reference "
                                  f"{ds_p.get('use_reference')}")
    signal = _multisine(result, 'reference')
    u = result.program_command
    if not np.all(np.isfinite(u)):
        raise IdentificationError(f'{int(np.sum(~np.isfinite(u)))} sensor frames have no '
                                  'program command in the bag')
    if amd is None:
        amd = _known_testbed(result, None, ())[0]
    data = _channels(result, AMD_CHANNELS[:-1])
    force = amd.piston_area * data[:, 1] - amd.proof_mass * data[:, 2]
    return _estimate(u, np.column_stack([data, force]), signal, result.fs, skip_periods,
                     settling_time)


def ps_frfs(result, skip_periods=None, settling_time=0.0):
    """FRFs a_g (measured table_accel) -> (ps_accel, amd_accel) of a PS characterisation
    (`skip_periods`, `settling_time` as `amd_frfs`)."""
    plant_p, _ = _config(result, 'plant_sim')
    ds_p, _ = _config(result, 'ds_controller')
    if plant_p.get('plant') not in ('amd_ps_locked', 'amd_ps'):
        raise IdentificationError("PS identification needs the PS: plant 'amd_ps_locked' or "
                                  f"'amd_ps'; this test ran {plant_p.get('plant')!r}")
    if ds_p.get('controller') != 'none':
        raise IdentificationError('PS identification needs the DS controller off '
                                  f"(controller 'none'); this test has "
                                  f"{ds_p.get('controller')!r}")
    rotation = _known_testbed(result, None, ())[1].table_rotation_frequency
    if rotation > 0.0:
        raise IdentificationError('PS identification fits eq. 3.19 without table rotation; this '
                                  f'test ran ps.table_rotation_frequency = {rotation:g} Hz '
                                  '(ds_sim.table)')
    signal = _multisine(result, 'table')
    data = _channels(result, ('table_accel',) + PS_OUTPUTS)
    return _estimate(data[:, 0], data[:, 1:], signal, result.fs, skip_periods,
                     settling_time)


def _line_estimates(frfs, A, *args, **kwargs):
    """``frfs(*args, settling_time=..., **kwargs)`` (`amd_frfs`, `ps_frfs`) for a test whose
    starting model is the continuous `A`: the transient skipped is the time its slowest mode
    takes to decay to `SETTLED`, and the line variances are smoothed (`_smoothed`) over
    +-`SMOOTHING` of that mode's half-power half-bandwidth, the finest scale on which the
    noise spectra through the loop can change."""
    decay = float(np.min(-np.linalg.eigvals(np.asarray(A)).real))          # [1/s]
    est = frfs(*args, settling_time=math.log(1.0 / SETTLED) / decay, **kwargs)
    return _smoothed(est, SMOOTHING * decay / (2 * math.pi))


def _smoothed(est, half_width):
    """`est` with each line's covariance replaced by its mean over the lines within
    +-`half_width` [Hz] (std_error by the root of its diagonal), and `noise_dof` by the
    degrees of freedom of that mean.
    A variance from P periods scatters like chi^2 with 2(P - 1) degrees of freedom (4 for the
    3 periods kept of 4), and weighting by its inverse is inefficient and heavy-tailed (a line
    whose noise came out small by chance dominates the fit); the mean over n lines has n times
    the degrees of freedom. The noise is independent of the mean FRF, so the weights stay
    independent of the data."""
    f = est.freq
    lo = np.searchsorted(f, f - half_width, 'left')
    hi = np.searchsorted(f, f + half_width, 'right')

    def mean(x):
        total = np.concatenate([np.zeros((1,) + x.shape[1:], x.dtype), np.cumsum(x, axis=0)])
        return (total[hi] - total[lo]) / (hi - lo).reshape((-1,) + (1,) * (x.ndim - 1))

    covariance = mean(est.covariance)
    return dataclasses.replace(est, std_error=np.sqrt(np.einsum('ljj->lj', covariance).real),
                               covariance=covariance, noise_dof=(hi - lo) * (est.n_periods - 1))


def _known_testbed(result, base, fitted):
    """(AMDParams, PSParams) known for the fit: the base file with the bag's plant overrides,
    except those of the fitted parameters (which the fit replaces)."""
    plant_p, plant_g = _config(result, 'plant_sim')
    path = Path(base or plant_p.get('testbed_file') or default_testbed_file())
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream) or {}
    fitted = set(fitted)
    fitted |= {key for key, sources in _PS_DERIVED.items() if fitted & set(sources)}
    params, initial = {}, {}
    for cls, section in ((AMDParams, 'amd'), (PSParams, 'ps')):
        file_values = dict(data.get(section) or {})
        overrides = {k: v for k, v in plant_g.get(section, {}).items() if k not in fitted}
        params[section] = from_mapping(cls, {**file_values, **overrides}, section)
        initial[section] = from_mapping(cls, file_values, section)
    return params['amd'], params['ps'], initial, path


# --------------------------------------------------------------------------- the fit

def _inverse_unbiased(nu, k):
    """The factor (nu - k) / nu that makes the inverse of a k x k covariance estimated with nu
    complex degrees of freedom unbiased (inverse Wishart: nu / (nu - k) too large on average);
    1 where nu <= k (no unbiased inverse)."""
    return np.where(nu > k, (nu - k) / nu, 1.0)


def _whitening(est, keep):
    """[(lines, outputs, W)] per pattern of kept outputs: W (lines, k, k) whitens the complex
    residuals of those lines, ``sqrt(2) L^-1 r`` with ``C = L L^H`` the lines' covariance over
    the k outputs kept (diagonal `REL_FLOOR |H|`^2 added for noise-free data), so that the real
    and the imaginary parts are each of unit variance for honest errors and chi^2/dof is 1.

    C is the joint covariance where it has at least `JOINT_DOF` k degrees of freedom (the
    outputs' noise is correlated: the LVDT's noise is fed back through the loop into all three
    AMD outputs), only its diagonal elsewhere (a k x k covariance from few periods is too
    scattered to invert); W is scaled by sqrt(`_inverse_unbiased`)."""
    H, cov, dof = est.H, est.covariance, est.noise_dof
    out = []
    for pattern in np.unique(keep, axis=0):
        lines, = np.nonzero(np.all(keep == pattern, axis=1))
        outputs, = np.nonzero(pattern)
        k = outputs.size
        if k == 0:
            continue
        c = cov[np.ix_(lines, outputs, outputs)]
        nu = dof[lines].astype(float)
        joint = nu >= JOINT_DOF * k
        c = np.where(joint[:, None, None], c, c * np.eye(k)) + np.einsum(
            'lj,jk->ljk', (REL_FLOOR * np.abs(H[np.ix_(lines, outputs)])) ** 2, np.eye(k))
        scale = np.sqrt(2.0 * _inverse_unbiased(nu, np.where(joint, k, 1)))
        w = np.linalg.inv(np.linalg.cholesky(c)) * scale[:, None, None]
        out.append((lines, outputs, w))
    return out


def _kept_lines(est, names, band, min_coherence):
    """Boolean (lines, outputs) mask of the lines fitted; refuses an FRF with too few."""
    in_band = (est.freq >= band[0]) & (est.freq <= band[1])
    keep = (est.coherence >= min_coherence) & in_band[:, None]
    for j, name in enumerate(names):
        n_band = int(in_band.sum())
        if keep[:, j].sum() < MIN_KEPT * n_band:
            med = float(np.median(est.coherence[in_band, j]))
            raise IdentificationError(
                f'too little coherence in {name}: median {med:.3f} over {n_band} lines of '
                f'{band[0]:.3g}-{band[1]:.4g} Hz, {int(keep[:, j].sum())} lines >= '
                f'min_coherence = {min_coherence} (needed: {MIN_KEPT:.0%} of the lines). '
                'Raise the excitation amplitude, add periods, or check the sensor and the '
                'excitation channel; no parameters were fitted.')
    return keep


def _frf_residuals(est, keep, model):
    """Whitened residuals of ``H - model`` on the kept lines (`_whitening`, `_least_squares`)."""
    groups = _whitening(est, keep)

    def residuals(values):
        r = est.H - model(values, est.freq)
        return np.concatenate([np.einsum('ljk,lk->lj', w, r[np.ix_(lines, outputs)]).ravel()
                               for lines, outputs, w in groups])

    return residuals


def _least_squares(residuals, names, start, lower, upper):
    """Complex least squares in log-parameters; returns (FittedParameter tuple, chi2/dof,
    fitted values). `residuals(values)` gives the complex residual vector, each divided by
    its standard deviation."""
    def real_residuals(theta):
        r = residuals(dict(zip(names, np.exp(theta))))
        return np.concatenate([r.real, r.imag])

    theta0 = np.log([start[n] for n in names])
    sol = scipy.optimize.least_squares(real_residuals, theta0, method='trf', x_scale='jac',
                                       bounds=(np.log(lower), np.log(upper)),
                                       xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)
    if not sol.success:
        raise IdentificationError(f'the fit did not converge: {sol.message}')
    m, n = sol.fun.size, len(names)
    if m <= n:
        raise IdentificationError(f'{m // 2} lines kept for {n} parameters: too few to fit')
    chi2 = float(sol.fun @ sol.fun) / (m - n)
    J = sol.jac
    try:
        cov = chi2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        raise IdentificationError('the parameters are not identifiable from these FRFs '
                                  '(singular Jacobian)') from None
    t = float(scipy.stats.t.ppf(0.975, m - n))
    values = np.exp(sol.x)
    sd_log = np.sqrt(np.diag(cov))
    with np.errstate(over='ignore'):      # a flat direction: an unbounded interval, noted
        low, high = values * np.exp(-t * sd_log), values * np.exp(t * sd_log)
    params = tuple(FittedParameter(name, float(v), float(start[name]), float(v * s),
                                   float(lo), float(hi))
                   for name, v, s, lo, hi in zip(names, values, sd_log, low, high))
    return params, chi2, dict(zip(names, values))


def _band(est, f_min, f_max):
    lo = est.freq[0] if f_min is None else f_min
    hi = est.freq[-1] if f_max is None else f_max
    if not lo < hi:
        raise ParameterError('f_max', f_max, f'> f_min = {lo} Hz')
    return float(lo), float(hi)


def _quality(est, keep, fitted, names, prefix):
    errors, coherence, lines = {}, {}, {}
    for j, out in enumerate(names):
        m = keep[:, j]
        name = f'{prefix} -> {out}'
        errors[name] = complex_error(est.H[m, j], fitted[m, j])
        coherence[name] = float(np.median(est.coherence[m, j]))
        lines[name] = (int(m.sum()), int(est.freq.size))
    return errors, coherence, lines


def identify_amd(result, base=None, loop='auto', delay_samples=None,
                 min_coherence=MIN_COHERENCE, f_min=None, f_max=None, skip_periods=None,
                 max_fit_error=MAX_FIT_ERROR, method='auto', max_pressure=MAX_PRESSURE):
    """Fit omega_oil, zeta_oil, d, alpha_s (eq. 3.14) to an AMD characterisation test.

    Parameters
    ----------
    result : RunResult
        From `read_bag` or `run_scenario`.
    base : path, optional
        Testbed file giving the starting values and the parameters not fitted (default: the
        test's own testbed file). The test's ``amd.*`` overrides of the fitted parameters are
        ignored: they are what is being identified.
    loop : {'auto', 'sampled', 'analog'}
    delay_samples : int, optional
        I/O delay of the analog loop (default: 1 for a rig bag, 0 otherwise).
    min_coherence : float
        Lines below are dropped; an FRF keeping fewer than `MIN_KEPT` of its lines is
        refused.
    f_min, f_max : float, optional
        Fitted band [Hz] (default: every excited line).
    skip_periods : int, optional
        Transient periods discarded (default: those covering the fade-in and the time the
        slowest mode of the starting model takes to decay to 1e-3, at least 1).
    max_fit_error : float
        The fit is refused when the fitted model misses an FRF by more (normalised complex
        error): the model does not describe the test (friction, a nonlinearity, the wrong loop
        model), so its parameters would be wrong however small their intervals.
    method : {'auto', 'loop', 'hydraulics'}
        'loop': eq. 3.14 on u -> LVDT, dP, acceleration. 'hydraulics': only the pressure
        dynamics of eq. 3.10 (dP and spool), driven by the measured stroke and the valve
        command, fitted on u -> dP: a force on the proof mass that eq. 3.10 lacks (friction)
        drops out. 'auto': 'hydraulics' when the bag shows such a force (A_p dP - M_t a above
        its noise on most lines), 'loop' otherwise.
    max_pressure : float
        The 'hydraulics' fit is refused when the peak |dP| exceeds this fraction of
        P_S - P_R: the valve's flow nonlinearity would bias it (docs/identification.md); the
        refusal names the program-command amplitude to use.

    Returns
    -------
    Identification
    """
    loop, delay_samples = loop_model_of(result, loop, delay_samples)
    min_coherence = _coherence_limit(min_coherence)
    if method not in AMD_METHODS:
        raise ParameterError('method', method, f'one of {list(AMD_METHODS)}')
    plant_p, _ = _config(result, 'plant_sim')
    if not plant_p.get('servovalve', True):
        raise IdentificationError('the plant ran without the servovalve (plant_sim.servovalve '
                                  'false): eq. 3.14 with alpha_s is not the model of this test')
    gains = hydraulic_gains(*_config(result, 'hydraulic_controller'))
    amd, ps, initial, path = _known_testbed(result, base, AMD_FITTED)
    start = {n: getattr(initial['amd'], n) for n in AMD_FITTED}
    est = _line_estimates(amd_frfs, close_hydraulic_loop(amd_open_loop(amd.replace(**start)),
                                                         gains).A, result, skip_periods, amd=amd)
    band = _band(est, f_min, f_max)
    force, detected = _unmodelled_force(est, band, min_coherence, amd)
    if method == 'auto':
        method = 'hydraulics' if detected else 'loop'
    lower = [0.05 * start[n] for n in AMD_FITTED]
    upper = [20.0 * start[n] for n in AMD_FITTED]
    upper[1] = 1.0                                      # zeta_oil <= 1 (AMDParams)
    if method == 'loop':
        fit = _fit_loop(est, band, min_coherence, amd, gains, result.fs, loop, delay_samples)
    else:
        _check_pressure(result, amd, max_pressure)
        fit = _fit_hydraulics(est, band, min_coherence, amd, gains, result.fs, loop,
                              delay_samples)
    residuals, model, quality_est, keep, outputs = fit
    params, chi2, values = _least_squares(residuals, AMD_FITTED, start, lower, upper)
    errors, coherence, lines = _quality(quality_est, keep, model(values), outputs, 'u')
    _check_fit(errors, chi2, params, max_fit_error)
    notes = (f'started from and completed with {path}',
             f'force on the proof mass not in eq. 3.10 (A_p dP - M_t a: friction): '
             f'{100 * force:.3g} % of A_p dP' + (
                 ', so the hydraulics were fitted with the measured stroke' if detected and
                 method == 'hydraulics' else ', not above its noise' if not detected else
                 ", but method 'loop' was asked for"))
    return Identification('amd', params, amd.replace(**values), ps, gains, loop,
                          delay_samples, errors, coherence, lines, chi2, band,
                          notes=notes + _poorly_determined(params), method=method)


def _columns(est, names):
    """The FRFs of `est` (outputs `AMD_CHANNELS`) to the channels `names`."""
    j = [AMD_CHANNELS.index(n) for n in names]
    return dataclasses.replace(est, H=est.H[:, j], coherence=est.coherence[:, j],
                               std_error=est.std_error[:, j],
                               covariance=est.covariance[np.ix_(range(len(est.freq)), j, j)])


def _fit_loop(est, band, min_coherence, amd, gains, fs, loop, delay_samples):
    """Eq. 3.14 (the loop model) on u -> LVDT, dP, acceleration: the `_least_squares`
    residuals, the model and what `_quality` needs."""
    est = _columns(est, AMD_OUTPUTS)
    keep = _kept_lines(est, [f'u -> {o}' for o in AMD_OUTPUTS], band, min_coherence)

    def model(values, freq=est.freq):
        return _loop_response(amd_open_loop(amd.replace(**values)), gains, ['u'], AMD_OUTPUTS,
                              fs, freq, loop, delay_samples)[:, :, 0]

    return _frf_residuals(est, keep, model), model, est, keep, AMD_OUTPUTS


def _fit_hydraulics(est, band, min_coherence, amd, gains, fs, loop, delay_samples):
    """The hydraulics of eq. 3.10 on u -> dP, driven by the measured stroke and the valve
    command (sampled loop) or the program command (analog loop): `_fit_loop`'s tuple.

    The residual ``H_dP - G_drive(theta) H_drive - G_x(theta) H_x`` is ``a^H e`` in the
    errors e of the measured (dP, drive, stroke) FRFs, ``a = (1, -G_drive, -G_x)`` (the
    drive exact in the analog loop: the program command), so its variance is ``a^H C a``
    with C their covariance (the recorded valve command is computed from the noisy LVDT and
    dP: its errors are theirs): the weight is evaluated at theta, which keeps the fit
    consistent with a noisy stroke (errors in variables)."""
    pressure = _columns(est, ('delta_p',))
    keep = _kept_lines(pressure, ['u -> delta_p'], band, min_coherence)
    keep &= _columns(est, ('lvdt',)).coherence >= min_coherence
    measured = _columns(est, ('delta_p', 'valve_command', 'lvdt'))
    H, drive, x = measured.H.T
    sampled = loop == 'sampled'
    if not sampled:
        drive = 1.0
    cov, nu = measured.covariance, measured.noise_dof
    floor = (REL_FLOOR * np.abs(H)) ** 2
    k = keep[:, 0]

    def responses(values):
        return _hydraulics_response(amd_open_loop(amd.replace(**values)), gains, fs,
                                    est.freq, loop, delay_samples)

    def residuals(values):
        g_drive, g_x = responses(values)
        a = np.column_stack([np.ones_like(g_x), -g_drive if sampled else np.zeros_like(g_x), -g_x])
        var = np.einsum('lj,ljk,lk->l', np.conj(a), cov, a).real
        sigma = np.sqrt((var + floor) / (2 * _inverse_unbiased(nu, 1)))      # per part
        return ((H - g_drive * drive - g_x * x) / sigma)[k]

    def model(values):
        g_drive, g_x = responses(values)
        return (g_drive * drive + g_x * x)[:, None]

    return residuals, model, pressure, keep, ('delta_p',)


def _hydraulics_response(open_loop, gains, fs, freq, loop, delay_samples):
    """(G_drive, G_x) per line: dP of the hydraulics of `open_loop` (states ``delta_p``,
    ``spool``) per unit of its drive and per unit of the stroke x, the mechanics left out.

    'sampled': the drive is the recorded valve command, held over a sample (ZOH); frame k
    records the command applied over the sample before it. 'analog': the drive is the
    program command, held and applied `delay_samples` later, with eq. 3.12 closed in
    continuous time (the valve sees -K_e x). The stroke enters in continuous time: it is
    smooth (the force integrated twice), so its samples carry its spectrum without aliasing.
    """
    plant = open_loop if loop == 'sampled' else close_hydraulic_loop(open_loop, gains)
    drive = 'valve_command' if loop == 'sampled' else 'u'
    states = list(plant.state_labels)
    h = [states.index('delta_p'), states.index('spool')]
    m = [states.index('x'), states.index('v')]
    A = np.asarray(plant.A)
    b = np.asarray(plant.B)[h][:, [list(plant.input_labels).index(drive)]]
    C = np.eye(1, len(h))
    z = np.exp(2j * math.pi * np.asarray(freq) / fs)
    Ad, Bd = _zoh(A[np.ix_(h, h)], b, 1.0 / fs)
    g_drive = state_response(Ad, Bd, C, z)[:, 0, 0] * z ** (1 if loop == 'sampled' else
                                                        -delay_samples)
    s = 2j * math.pi * np.asarray(freq)
    g = state_response(A[np.ix_(h, h)], A[np.ix_(h, m)], C, s)[:, 0]   # per x and per x'
    return g_drive, g[:, 0] + s * g[:, 1]


def _unmodelled_force(est, band, min_coherence, amd):
    """(size, detected) of the force on the proof mass that eq. 3.10 lacks, A_p dP - M_t a.

    size: its FRF's norm relative to A_p dP's over the band's lines where dP is coherent;
    detected: it stands above 3 standard errors on more than half of those lines."""
    in_band = (est.freq >= band[0]) & (est.freq <= band[1])
    pressure = _columns(est, ('delta_p',))
    k = in_band & (pressure.coherence[:, 0] >= min_coherence)
    if not k.any():
        return 0.0, False
    force = _columns(est, ('unmodelled_force',))
    g, s_g = force.H[k, 0], force.std_error[k, 0]
    p = amd.piston_area * pressure.H[k, 0]
    sigma = np.sqrt(s_g ** 2 + (REL_FLOOR * np.abs(p)) ** 2)
    return (float(np.linalg.norm(g) / np.linalg.norm(p)),
            bool(np.median(np.abs(g) / sigma) > 3.0))


def _check_pressure(result, amd, max_pressure):
    """Refuse a 'hydraulics' fit of a test whose peak |dP| exceeds `max_pressure` of
    P_S - P_R, naming the program-command amplitude that keeps it below."""
    if isinstance(max_pressure, bool) or not isinstance(max_pressure, (int, float)) \
            or not 0.0 < max_pressure <= 1.0:
        raise ParameterError('max_pressure', max_pressure, 'a number in (0, 1]')
    ratio = float(np.max(np.abs(result.channel('delta_p')))) / (amd.supply_pressure -
                                                                 amd.return_pressure)
    if ratio > max_pressure:
        amplitude = _multisine(result, 'reference').description['amplitude']
        raise IdentificationError(
            f'the peak |dP| of this test is {100 * ratio:.3g} % of P_S - P_R (max_pressure = '
            f'{100 * max_pressure:.3g} %): at that level the flow nonlinearity of the valve '
            'biases zeta_oil by more than 1 % (docs/identification.md). Repeat the test with '
            f'reference.amplitude <= {0.9 * amplitude * max_pressure / ratio:.3g} m (this '
            f'test: {amplitude:.3g} m; 0.9 x the proportional value, dP is not quite linear '
            'in it); nothing was fitted')


def identify_ps(result, base=None, loop='auto', min_coherence=MIN_COHERENCE, f_min=None,
                f_max=None, skip_periods=None, max_fit_error=MAX_FIT_ERROR):
    """Fit K_H, C_H, K_1v + K_2v, |K_2v - K_1v|, C_1v + C_2v (eq. 3.15c, 3.16 / 3.19).

    The sign of K_2v - K_1v and the split C_1v : C_2v are kept from the base file: neither is
    identifiable from the horizontal accelerations (docs/identification.md). For ``amd_ps``
    the AMD parameters are taken as known (the base file, e.g. the output of `identify_amd`,
    with the test's overrides). Parameters as `identify_amd` (the shake table drives the
    plant directly: no I/O delay).
    """
    loop, _ = loop_model_of(result, loop, 0)
    min_coherence = _coherence_limit(min_coherence)
    plant = _config(result, 'plant_sim')[0].get('plant')
    gains = hydraulic_gains(*_config(result, 'hydraulic_controller'))
    amd, ps, initial, path = _known_testbed(result, base, PS_FITTED)
    start = _ps_values(initial['ps'])
    ps0 = _ps_with(ps, start)
    est = _line_estimates(ps_frfs, amd_ps_locked(ps0, amd).A if plant == 'amd_ps_locked' else
                          close_hydraulic_loop(amd_ps_open_loop(amd, ps0), gains).A, result,
                          skip_periods)
    band = _band(est, f_min, f_max)
    keep = _kept_lines(est, [f'a_g -> {o}' for o in PS_OUTPUTS], band, min_coherence)

    def model(values, freq):
        return _ps_response(plant, amd, _ps_with(ps, values), gains, result.fs, freq,
                            loop)[:, :, 0]

    lower = [0.05 * start[n] for n in PS_FITTED]
    upper = [20.0 * start[n] for n in PS_FITTED]
    params, chi2, values = _least_squares(_frf_residuals(est, keep, model), PS_FITTED, start,
                                          lower, upper)
    errors, coherence, lines = _quality(est, keep, model(values, est.freq), PS_OUTPUTS, 'a_g')
    _check_fit(errors, chi2, params, max_fit_error)
    notes = (f'started from and completed with {path}',
             'which bearing is the stiffer and C_1v : C_2v kept from that file (not '
             'identifiable here)') + _poorly_determined(params)
    return Identification('ps', params, amd, _ps_with(ps, values), gains, loop, 0, errors,
                          coherence, lines, chi2, band, notes=notes)


def _check_fit(errors, chi2, params, max_fit_error):
    """Refuse a fit whose model misses an FRF by more than `max_fit_error`, unless the
    noise explains the miss (reduced chi^2 <= `NOISE_CHI2`: then the intervals carry it)."""
    if isinstance(max_fit_error, bool) or not isinstance(max_fit_error, (int, float)) \
            or not max_fit_error > 0:
        raise ParameterError('max_fit_error', max_fit_error, 'a number > 0')
    worst = max(errors, key=errors.get)
    if errors[worst] > max_fit_error and chi2 > NOISE_CHI2:
        values = ', '.join(f'{_SYMBOLS[p.name]} {p.value:.4g}' for p in params)
        raise IdentificationError(
            f'the model does not describe this test: the best fit misses {worst} by '
            f'{100 * errors[worst]:.3g} % (max_fit_error = {100 * max_fit_error:.3g} %), '
            f'reduced chi^2 {chi2:.3g} (more than the noise: {NOISE_CHI2}). Friction or another '
            'nonlinearity (try a different amplitude or a higher K_p), or the wrong loop '
            f'model; nothing was written (best fit: {values})')


def _poorly_determined(params, limit=10.0):
    """Notes on the parameters whose 95 % interval is wider than +-`limit` %."""
    return tuple(f'{_SYMBOLS[p.name]} is poorly determined by this test (+-{p.ci_percent:.3g} '
                 '%): excite its mode more, or keep the base value' for p in params
                 if p.ci_percent > limit)


def _coherence_limit(value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not 0.0 < value < 1.0:
        raise ParameterError('min_coherence', value, 'a number in (0, 1)')
    return float(value)


def identify(result, **kwargs):
    """`identify_amd` or `identify_ps`, whichever the test is (its plant_sim.plant); the
    AMD-only arguments are dropped for a PS test."""
    plant = _config(result, 'plant_sim')[0].get('plant')
    if plant == 'amd_on_table':
        return identify_amd(result, **kwargs)
    for name in ('delay_samples', 'method', 'max_pressure'):
        kwargs.pop(name, None)
    return identify_ps(result, **kwargs)


# --------------------------------------------------------------------------- output

_KEY = re.compile(r'^(?P<indent>\s+)(?P<key>\w+):(?P<value>[^#\n]*)(?P<comment>#.*)?$')


def _format(value):
    text = f'{value:.7g}'
    if 'e' in text:                            # PyYAML reads 1e6 as a string: write 1e+06
        mantissa, exponent = text.split('e')
        text = f"{mantissa if '.' in mantissa else mantissa + '.0'}e{exponent}"
    return text


def write_testbed(ident, path, bag, base=None):
    """Write `ident` as a complete testbed YAML at `path` (the format of config/testbed.yaml).

    The base file's text is kept, each fitted (or test-overridden) value replaced on its own
    line with a comment giving its 95 % interval, the bag and the date; a header says the
    same. Returns the path. The file loads with `AMDParams.from_yaml` / `PSParams.from_yaml`.
    """
    base = Path(base or default_testbed_file())
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    intervals = {p.name: p for p in ident.parameters}
    new = {'amd': dataclasses.asdict(ident.amd), 'ps': dataclasses.asdict(ident.ps)}
    with open(base, encoding='utf-8') as stream:
        text = stream.read()
    old = yaml.safe_load(text) or {}
    section, out = None, []
    for line in text.splitlines():
        top = re.match(r'^(\w+):', line)
        if top:
            section = top.group(1)
        m = _KEY.match(line)
        if m and section in new and m.group('key') in new[section]:
            key = m.group('key')
            value = new[section][key]
            if not math.isclose(value, float(old[section][key]), rel_tol=1e-9):
                sources = [intervals[n] for n in _PS_DERIVED.get(key, (key,))
                           if n in intervals]
                if key in intervals:
                    note = f'fitted +-{intervals[key].ci_percent:.2g} % (95 %)'
                elif sources:
                    note = 'from the fitted ' + ', '.join(
                        f'{_SYMBOLS[p.name].split(" [")[0]} +-{p.ci_percent:.2g} %'
                        for p in sources) + f' (95 %), split as in {base.name}'
                else:
                    note = 'from the test config'
                line = f"{m.group('indent')}{key}: {_format(value)}    # {note}; was " \
                       f"{old[section][key]} in {base.name}"
        out.append(line)
    header = [f'# Testbed identified by ds-identify ({ident.kind.upper()} fit) from {bag}, '
              f'{stamp}.',
              f"# Loop model '{ident.loop}', I/O delay {ident.delay_samples}; K_e = "
              f'{ident.gains.ke:.6g} V/m, K_p = {ident.gains.kp:.6g} V/Pa assumed from the '
              'test.',
              '# Fit errors: ' + ', '.join(f'{k} {100 * v:.2f} %'
                                            for k, v in ident.frf_errors.items()) + '.',
              f'# Base file: {base}']
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('\n'.join(header + out) + '\n', encoding='utf-8')
    AMDParams.from_yaml(path), PSParams.from_yaml(path)         # it must load as it is
    return path


def main(argv=None):
    """``ds-identify BAG_OR_RUN_DIR [-o testbed.yaml]``: exit 0 fitted, 2 refused/bad input."""
    p = argparse.ArgumentParser(prog='ds-identify', description=__doc__.split('\n\n')[0])
    p.add_argument('path', type=Path, help='a run directory (with bag/) or a bag directory')
    p.add_argument('-o', '--output', type=Path,
                   help='testbed YAML to write (default <run dir>/identified_testbed.yaml)')
    p.add_argument('--testbed', type=Path, help="base testbed file: starting values, the "
                   "parameters not fitted, the file's layout (default: the test's own)")
    p.add_argument('--loop', default='auto', choices=LOOP_MODELS,
                   help="'sampled' (plant_sim: ZOH plant, eq. 3.12 closed at fs), 'analog' "
                   "(rig: continuous eq. 3.14), 'auto' (from the bag's master; default)")
    p.add_argument('--delay-samples', type=int, default=None,
                   help="I/O delay of the analog loop (default 1 for a rig bag, else 0)")
    p.add_argument('--min-coherence', type=float, default=MIN_COHERENCE,
                   help=f'lines below are dropped (default {MIN_COHERENCE})')
    p.add_argument('--max-fit-error', type=float, default=MAX_FIT_ERROR,
                   help='refuse a fit missing an FRF by more (normalised complex error; '
                   f'default {MAX_FIT_ERROR})')
    p.add_argument('--method', default='auto', choices=AMD_METHODS,
                   help="AMD fit: 'loop' (eq. 3.14 on LVDT, dP, acceleration), 'hydraulics' "
                   "(dP with the measured stroke: friction drops out), 'auto' (hydraulics "
                   "when the bag shows a force eq. 3.10 lacks; default)")
    p.add_argument('--max-pressure', type=float, default=MAX_PRESSURE,
                   help='hydraulics fit: refuse a peak |dP| above this fraction of P_S - P_R '
                   f'(default {MAX_PRESSURE})')
    p.add_argument('--f-min', type=float, help='lowest frequency fitted [Hz]')
    p.add_argument('--f-max', type=float, help='highest frequency fitted [Hz]')
    args = p.parse_args(argv)
    bag, out = bag_and_out(args.path)
    try:
        result = read_bag(bag)
        kwargs = dict(base=args.testbed, loop=args.loop, min_coherence=args.min_coherence,
                      f_min=args.f_min, f_max=args.f_max, max_fit_error=args.max_fit_error,
                      method=args.method, max_pressure=args.max_pressure)
        if args.delay_samples is not None:
            kwargs['delay_samples'] = args.delay_samples
        ident = identify(result, **kwargs)
        base = args.testbed or result.resolved['plant_sim'][0].get('testbed_file') or None
        written = write_testbed(ident, args.output or out / 'identified_testbed.yaml', bag,
                                base)
    except IdentificationError as exc:
        print(f'ds-identify: refused: {exc}', file=sys.stderr)
        return 2
    except (BagError, ParameterError, OSError) as exc:
        print(f'ds-identify: error: {exc}', file=sys.stderr)
        return 2
    for line in ident.summary_lines():
        print(line)
    print(f'testbed written: {written}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
