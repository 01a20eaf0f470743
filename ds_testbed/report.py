"""Summary metrics and plots of a DS test, from the sample data of a run or a bag.

For a DS test with a PS (plant ``amd_ps``):

- the force the AMD applies to the PS, -A_p dP, against the force the VS would apply for the
  *measured* PS acceleration w (section 4.5.3, Fig. 4.21): NRMSE = J2 / 100 =
  std(F_AMD - F_VS)/std(F_VS) (`metrics.nrmse_j2`, as a fraction);
- the PS acceleration against the imitated system (eq. 4.25) driven by the measured table
  acceleration a_g (Fig. 4.20): peaks and NRMSE.

For the AMD alone on the table the first metric applies with w = table acceleration.
`time_history_metrics` adds, for each pair, J2, J3, the delay and the frequency evaluation
index, raw and after the 25 Hz zero-phase low-pass (ds-analyze).
"""
import dataclasses
import math

import control
import numpy as np
import scipy.signal

from ds_sim.amd_ps import imitated_two_dof
from ds_sim.params import ParameterError
from ds_sim.units import G
from .build import build_vs, interlock_limits, testbed_models
from .frf import butter_filtfilt
from .metrics import estimate_delay, frequency_evaluation_index, nrmse_j2, peak_error_j3

__all__ = ['ds_metrics', 'summary_lines', 'warning_lines', 'verdict_line', 'IMITATED_NRMSE',
           'plot_time_histories', 'TimeHistoryMetrics', 'time_history_metrics']


def _nrmse(measured, target):
    """J2 as a fraction: std(measured - target) / std(target); NaN for a target that never
    moved (a test stopped before its excitation began)."""
    if np.std(target) == 0.0:
        return math.nan
    return nrmse_j2(measured, target) / 100.0


def _simulate(sys, u, fs):
    """Zero-order-hold simulation of a continuous SISO/SIMO model at fs (exact at samples)."""
    d = control.c2d(sys, 1.0 / fs, 'zoh')
    _, y, _ = scipy.signal.dlsim((d.A, d.B, d.C, d.D, d.dt), u)
    return y


def ds_metrics(result):
    """Metrics of a DS test (see the module docstring); {} when the test has no VS."""
    ds_p, ds_g = result.resolved['ds_controller']
    plant_p, plant_g = result.resolved['plant_sim']
    out = {'samples': len(result.frames), 'duration_s': len(result.frames) / result.fs}
    amd, ps = testbed_models(plant_p, plant_g)
    if 'valve_command' in result.channels:
        valve = np.abs(result.channel('valve_command'))
        hydraulic_p, _ = result.resolved.get('hydraulic_controller', ({}, {}))
        saturation = hydraulic_p.get('valve_saturation', amd.valve_saturation)
        out.update(valve_peak_v=float(np.max(valve)), valve_saturation_v=saturation,
                   valve_saturated=int(np.sum(valve >= saturation * (1 - 1e-9))))
    limits = interlock_limits(ds_g, testbed_models(ds_p, ds_g)[0], ds_p.get('bench_mode'))
    out['bench_mode'] = sorted(node for node, (p, _) in result.resolved.items()
                               if p.get('bench_mode'))
    for name, column, scale, limit in (('stroke', 'lvdt', 1.0, limits.stroke),
                                       ('force', 'delta_p', amd.piston_area, limits.force)):
        if column in result.channels:
            out[f'{name}_peak'] = scale * float(np.max(np.abs(result.channel(column))))
            out[f'{name}_limit'] = limit
    if ds_p['controller'] == 'none' or 'load_cell' not in result.channels:
        return out
    vs = build_vs(ds_p, ds_g)
    w = result.channel(ds_p['measured_channel'])
    force_vs = _simulate(vs.ss(), w, result.fs)[:, 0]
    force_amd = -result.channel('load_cell')
    out.update(force_amd=force_amd, force_vs=force_vs,
               force_nrmse=_nrmse(force_amd, force_vs),
               force_peak_amd_n=float(np.max(np.abs(force_amd))),
               force_peak_vs_n=float(np.max(np.abs(force_vs))))
    if plant_p['plant'] == 'amd_ps':
        imitated = _simulate(imitated_two_dof(vs, ps), result.channel('table_accel'),
                             result.fs)[:, 0]
        measured = result.channel('ps_accel')
        out.update(ps_accel=measured, ps_accel_imitated=imitated,
                   ps_accel_nrmse=_nrmse(measured, imitated),
                   ps_accel_peak=float(np.max(np.abs(measured))),
                   ps_accel_peak_imitated=float(np.max(np.abs(imitated))))
    return out


def summary_lines(result, metrics):
    """Human-readable summary lines of a test and its metrics."""
    lines = [f"status: {result.status}" + (f" ({result.reason})" if result.reason else ''),
             f"samples: {metrics['samples']} at {result.fs:g} Hz = {metrics['duration_s']:.3f} s"
             ' of test time']
    if 'valve_peak_v' in metrics:
        lines.append(f"peak valve command: {metrics['valve_peak_v']:.2f} V (saturation "
                     f"{metrics['valve_saturation_v']:g} V)")
    lines += warning_lines(metrics)
    if 'ps_accel_peak' in metrics:
        lines.append(f"peak PS acceleration: {metrics['ps_accel_peak']:.3f} m/s^2 "
                     f"({metrics['ps_accel_peak'] / G:.3f} g); imitated system (eq. 4.25): "
                     f"{metrics['ps_accel_peak_imitated']:.3f} m/s^2 "
                     f"({metrics['ps_accel_peak_imitated'] / G:.3f} g); NRMSE "
                     f"{100 * metrics['ps_accel_nrmse']:.1f} %")
    if 'force_nrmse' in metrics:
        lines.append(f"AMD force vs VS force from the measured w: NRMSE "
                     f"{100 * metrics['force_nrmse']:.2f} % (peaks "
                     f"{metrics['force_peak_amd_n']:.0f} N / {metrics['force_peak_vs_n']:.0f} N)")
    return lines


NEAR_LIMIT = 0.9       # a peak above this share of its interlock limit is warned of
# the AMD imitated the VS when its force is within this NRMSE (J2 / 100) of the VS force from
# the measured w: the project's acceptance of a DS test (the default test reaches 1-3 %)
IMITATED_NRMSE = 0.05


def warning_lines(metrics):
    """What makes a test's figures untrustworthy or its margins thin: bench mode (limits
    beyond the rating), a saturated valve (the AMD did not get the command asked for), stroke
    or force peaks near the interlock's limits."""
    lines = [f"WARNING: bench mode ({node}): its interlock's limits may be beyond the "
             "testbed's rating; a measurement, not a rated test" for node in
             metrics.get('bench_mode', ())]
    saturated = metrics.get('valve_saturated', 0)
    if saturated:
        lines.append(f"WARNING: the valve command sat at its saturation "
                     f"({metrics['valve_saturation_v']:g} V) for {saturated} samples "
                     f"({100 * saturated / metrics['samples']:.2f} % of the test): the AMD did "
                     'not get the command the controllers asked for, and the errors include it')
    for name, unit, scale in (('stroke', 'mm', 1e3), ('force', 'kN', 1e-3)):
        peak, limit = metrics.get(f'{name}_peak'), metrics.get(f'{name}_limit')
        if peak is not None and peak > NEAR_LIMIT * limit:
            lines.append(f'WARNING: peak {name} {peak * scale:.4g} {unit} is '
                         f'{100 * peak / limit:.0f} % of its interlock limit '
                         f'{limit * scale:.4g} {unit}')
    return lines


def plot_time_histories(result, metrics, path, title=''):
    """PNG of the force and PS-acceleration time histories (Figs. 4.20-4.21 style)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = result.time
    panels = []
    if 'force_nrmse' in metrics:
        panels.append(('force on the PS [N]', metrics['force_amd'], 'AMD, -A_p dP',
                       metrics['force_vs'], 'VS, from measured w',
                       f"NRMSE {100 * metrics['force_nrmse']:.2f} %"))
    if 'ps_accel_nrmse' in metrics:
        panels.append(('PS acceleration [m/s²]', metrics['ps_accel'], 'measured',
                       metrics['ps_accel_imitated'], 'imitated system (eq. 4.25)',
                       f"NRMSE {100 * metrics['ps_accel_nrmse']:.1f} %"))
    for name, label in (('table_accel', 'table acceleration [m/s²]'),
                        ('valve_command', 'valve command [V]')):
        if name in result.channels:
            panels.append((label, result.channel(name), name, None, None, ''))
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.6 * len(panels)), sharex=True,
                             squeeze=False)
    for ax, (ylabel, a, la, b, lb, note) in zip(axes[:, 0], panels):
        ax.plot(t, a, lw=0.8, label=la)
        if b is not None:
            ax.plot(t, b, '--', lw=0.8, label=lb)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8, title=note or None, title_fontsize=8)
    axes[-1, 0].set_xlabel('time [s]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# (name, measured key, target key, units) of the time-history pairs `ds_metrics` provides
_PAIRS = (('AMD force vs VS force from the measured w', 'force_amd', 'force_vs', 'N'),
          ('PS acceleration vs imitated system (eq. 4.25)', 'ps_accel', 'ps_accel_imitated',
           'm/s^2'))


@dataclasses.dataclass(frozen=True)
class TimeHistoryMetrics:
    """A measured history against its target (`time_history_metrics`)."""

    name: str
    filtered: str           # 'raw' or e.g. 'low-pass 25 Hz'
    units: str
    j2: float               # 100 std(x_m - x_t) / std(x_t) [%]
    j3: float               # 100 max|x_m - x_t| / max|x_t| [%]
    delay_s: float          # cross-correlation delay of x_m behind x_t [s]
    fei: object             # metrics.FEIResult over the band

    def line(self):
        return (f'{self.name} ({self.filtered}): J2 {self.j2:.2f} %, J3 {self.j3:.2f} %, delay '
                f'{1e3 * self.delay_s:.2f} ms; FEI amplitude {self.fei.amplitude:.4f}, phase '
                f'{self.fei.phase_deg:.2f} deg, f_eq {self.fei.f_eq:.2f} Hz, equivalent delay '
                f'{1e3 * self.fei.delay_s:.2f} ms')


def time_history_metrics(result, metrics, band, delay_window_s=0.05, cutoff_hz=25.0,
                         order=6):
    """J2, J3, delay and FEI of each pair of `ds_metrics` (AMD force against the VS force from
    the measured w; PS acceleration against the imitated system), raw and with both histories
    low-passed by the zero-phase Butterworth `frf.butter_filtfilt(x, cutoff_hz, fs, order)`
    (the paper's 6-pole 25 Hz filtfilt, section 3.5.3). The delay is searched over
    +-`delay_window_s` [s]; the FEI is taken over `band` (f_low, f_high) [Hz].
    Returns a list of `TimeHistoryMetrics`, [] for a test without a VS."""
    if isinstance(delay_window_s, bool) or not isinstance(delay_window_s, (int, float)) or \
            not np.isfinite(delay_window_s) or delay_window_s <= 0:
        raise ParameterError('delay_window_s', delay_window_s, '> 0 s')
    out = []
    for name, m_key, t_key, units in _PAIRS:
        if m_key not in metrics:
            continue
        m, t = metrics[m_key], metrics[t_key]
        for filtered, (xm, xt) in (('raw', (m, t)),
                                   (f'low-pass {cutoff_hz:g} Hz',
                                    (butter_filtfilt(m, cutoff_hz, result.fs, order),
                                     butter_filtfilt(t, cutoff_hz, result.fs, order)))):
            out.append(TimeHistoryMetrics(
                name, filtered, units, nrmse_j2(xm, xt), peak_error_j3(xm, xt),
                estimate_delay(xt, xm, fs=result.fs, max_lag_s=delay_window_s),
                frequency_evaluation_index(xm, xt, result.fs, band)))
    return out


def verdict_line(result, metrics, problems=(), interrupted=False):
    """The one-line verdict on a DS test, the last line of its summary: not judged when the
    run was `interrupted` (Ctrl-C), the test failed (its reason), or the record is not the
    whole test (`problems`: bag problems); otherwise did the AMD imitate the VS (force NRMSE
    against `IMITATED_NRMSE`), the PS against the imitated system, and how many warnings."""
    if interrupted:
        return (f'verdict: not judged: the run was interrupted (Ctrl-C or SIGTERM) after '
                f"{metrics['duration_s']:.2f} s of test; the record ends there")
    if result.status != 'finished':      # its trip is among the bag problems: the cause first
        reason = result.reason.removeprefix(f'test {result.status}: ')   # the status message
        return f'verdict: the test {result.status}' + (f': {reason}' if reason else '')
    if problems:
        return ('verdict: not judged: the bag is not the whole test (bag problems above); '
                'the errors above are over what it holds')
    nrmse = metrics.get('force_nrmse')
    if nrmse is None or not math.isfinite(nrmse):
        return 'verdict: finished; no DS force to judge (no VS, or no load cell)'
    ok = nrmse <= IMITATED_NRMSE
    line = (f"verdict: the AMD {'imitated' if ok else 'did NOT imitate'} the VS: force NRMSE "
            f"{100 * nrmse:.2f} % ({'within' if ok else 'beyond'} "
            f'{100 * IMITATED_NRMSE:g} %)')
    if 'ps_accel_nrmse' in metrics:
        line += f"; PS vs imitated system NRMSE {100 * metrics['ps_accel_nrmse']:.1f} %"
    warnings = len(warning_lines(metrics))
    return line + (f'; {warnings} warning(s) above' if warnings else '; no warnings')
