"""Summary metrics and plots of a DS test, from the sample data of a run or a bag.

For a DS test with a PS (plant ``amd_ps``):

- the force the AMD applies to the PS, -A_p dP, against the force the VS would apply for the
  *measured* PS acceleration w (section 4.5.3, Fig. 4.21): NRMSE = rms(F_AMD - F_VS)/rms(F_VS);
- the PS acceleration against the imitated system (eq. 4.25) driven by the measured table
  acceleration a_g (Fig. 4.20): peaks and NRMSE.

For the AMD alone on the table the first metric applies with w = table acceleration.
"""
import control
import numpy as np
import scipy.signal

from ds_controller.vs import vs_from_config
from ds_sim.amd_ps import imitated_two_dof
from .build import testbed_models

__all__ = ['nrmse', 'ds_metrics', 'summary_lines', 'plot_time_histories']


def nrmse(measured, target):
    """rms(measured - target) / rms(target)."""
    measured, target = np.asarray(measured), np.asarray(target)
    return float(np.sqrt(np.mean((measured - target) ** 2) / np.mean(target ** 2)))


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
    if 'valve_command' in result.channels:
        out['valve_peak_v'] = float(np.max(np.abs(result.channel('valve_command'))))
    if ds_p['controller'] == 'none' or 'load_cell' not in result.channels:
        return out
    amd, _ = testbed_models(ds_p, ds_g)
    vs = vs_from_config(ds_g.get('vs', {}), amd.proof_mass)
    w = result.channel(ds_p['measured_channel'])
    force_vs = _simulate(vs.ss(), w, result.fs)[:, 0]
    force_amd = -result.channel('load_cell')
    out.update(force_amd=force_amd, force_vs=force_vs,
               force_nrmse=nrmse(force_amd, force_vs),
               force_peak_amd_n=float(np.max(np.abs(force_amd))),
               force_peak_vs_n=float(np.max(np.abs(force_vs))))
    if plant_p['plant'] == 'amd_ps':
        _, ps = testbed_models(plant_p, plant_g)
        imitated = _simulate(imitated_two_dof(vs, ps), result.channel('table_accel'),
                             result.fs)[:, 0]
        measured = result.channel('ps_accel')
        out.update(ps_accel=measured, ps_accel_imitated=imitated,
                   ps_accel_nrmse=nrmse(measured, imitated),
                   ps_accel_peak=float(np.max(np.abs(measured))),
                   ps_accel_peak_imitated=float(np.max(np.abs(imitated))))
    return out


def summary_lines(result, metrics):
    """Human-readable summary lines of a test and its metrics."""
    g = 9.80665
    lines = [f"status: {result.status}" + (f" ({result.reason})" if result.reason else ''),
             f"samples: {metrics['samples']} at {result.fs:g} Hz = {metrics['duration_s']:.3f} s"
             ' of test time']
    if 'valve_peak_v' in metrics:
        lines.append(f"peak valve command: {metrics['valve_peak_v']:.2f} V (saturation 10 V)")
    if 'ps_accel_peak' in metrics:
        lines.append(f"peak PS acceleration: {metrics['ps_accel_peak']:.3f} m/s^2 "
                     f"({metrics['ps_accel_peak'] / g:.3f} g); imitated system (eq. 4.25): "
                     f"{metrics['ps_accel_peak_imitated']:.3f} m/s^2 "
                     f"({metrics['ps_accel_peak_imitated'] / g:.3f} g); NRMSE "
                     f"{100 * metrics['ps_accel_nrmse']:.1f} %")
    if 'force_nrmse' in metrics:
        lines.append(f"AMD force vs VS force from the measured w: NRMSE "
                     f"{100 * metrics['force_nrmse']:.2f} % (peaks "
                     f"{metrics['force_peak_amd_n']:.0f} N / {metrics['force_peak_vs_n']:.0f} N)")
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
