"""``ds-analyze BAG``: frequency responses of a recorded test against their targets.

Reads a bag (simulated or from the rig, the same way), rebuilds the test from its config topic,
and estimates the frequency response that judges the test:

- AMD alone on the table with a VS (section 4.4): w (table acceleration) -> force the AMD
  applies to its base (-A_p dP), against H_Fw^VS;
- AMD on the PS with a VS (section 4.5.2): a_g -> PS acceleration, against the imitated system
  (eq. 4.25);
- controller off with a program-command reference (section 3.5.2): u -> LVDT, dP and proof-mass
  acceleration, against the plant's linear model (eq. 3.14).

Periodic (multisine) excitation uses `frf.periodic_frf` (period-synchronous H1 with an error
estimate), anything else `frf.welch_frf`. The target is the model discretised with a zero-order
hold at fs, which is what the simulator does to its inputs; for a rig's continuous table motion
the difference is the hold's half-sample delay (22.5 deg at 128 Hz, 1024 Hz sampling). Writes
``frf.csv``, ``frf.png`` and ``analysis.md``.
"""
import argparse
import math
import sys
from pathlib import Path

import control
import numpy as np

from ds_controller.vs import vs_from_config
from ds_sim.amd import amd_linear
from ds_sim.amd_ps import imitated_two_dof
from ds_sim.params import ParameterError
from .build import build_excitation, hydraulic_gains, testbed_models
from .frf import periodic_frf, welch_frf
from .metrics import complex_error, magnitude_error_db, phase_error_deg
from .recorder import BagError, read_bag
from .report_tool import bag_and_out

__all__ = ['frf_cases', 'analyze', 'main']


def frf_cases(result):
    """[(name, input signal, output signal, target model (SISO StateSpace), signal)] for a test."""
    plant_p, plant_g = result.resolved['plant_sim']
    ds_p, ds_g = result.resolved['ds_controller']
    excitation = build_excitation(*result.resolved['signal_generator'])
    cases = []
    if ds_p['controller'] != 'none':
        amd, _ = testbed_models(ds_p, ds_g)
        vs = vs_from_config(ds_g.get('vs', {}), amd.proof_mass)
        table = excitation.signals.get('table')
        if plant_p['plant'] == 'amd_on_table':
            cases.append(('w -> force (AMD + controller vs H_Fw^VS)',
                          result.channel('table_accel'), -result.channel('load_cell'),
                          vs.ss(), table))
        elif plant_p['plant'] == 'amd_ps':
            _, ps = testbed_models(plant_p, plant_g)
            cases.append(('a_g -> PS acceleration (DS vs imitated system, eq. 4.25)',
                          result.channel('table_accel'), result.channel('ps_accel'),
                          imitated_two_dof(vs, ps)[0, 0], table))
    elif 'reference' in excitation.signals and plant_p['plant'] == 'amd_on_table':
        amd, _ = testbed_models(plant_p, plant_g)
        gains = hydraulic_gains(*result.resolved['hydraulic_controller'])
        model = amd_linear(amd, gains, servovalve=plant_p['servovalve'])
        iu = model.input_labels.index('u')
        for out in ('lvdt', 'delta_p', 'amd_accel'):
            cases.append((f'u -> {out} (AMD vs eq. 3.14)', result.program_command,
                          result.channel(out), model[model.output_labels.index(out), iu],
                          excitation.signals['reference']))
    return cases


def _estimate(u, y, fs, signal):
    meta = signal.metadata if signal is not None else {}
    if meta.get('type') == 'multisine' or 'excited_bins' in meta:
        return periodic_frf(u, y, meta['period_samples'], meta['excited_bins'], skip_periods=1,
                            fs=fs, start=meta['first_period_start'])
    return welch_frf(u, y, fs, nperseg=min(8192, len(u) // 4))


def _compare(result, u, y, target, signal):
    """Estimate one FRF and compare it with its target over the excited band.

    Returns (complex error, magnitude error, phase error, band, estimate, H, V)."""
    est = _estimate(u, y, result.fs, signal)
    H = np.squeeze(est.H)
    # the simulator holds its inputs over each sample: compare with the ZOH model, exact at
    # the samples (a continuous target would differ by the hold's half-sample delay)
    V = np.squeeze(control.c2d(target, 1.0 / result.fs, 'zoh')(
        np.exp(2j * math.pi * est.freq / result.fs)))
    lo = 0.5 * (signal.description.get('f_min') or 1.0) + est.freq[0]
    band = (max(est.freq[0], lo), est.freq[-1])
    return (complex_error(H, V, est.freq, band), magnitude_error_db(H, V, est.freq, band),
            phase_error_deg(H, V, est.freq, band), band, est, H, V)


def analyze(bag, out_dir):
    """Estimate the test's frequency responses, write CSV/PNG/Markdown; returns summary lines."""
    result = read_bag(bag)
    cases = frf_cases(result)
    if not cases:
        raise ParameterError('bag', str(bag), 'a test with a VS, or with the controller off and '
                             'a program-command reference (nothing to compare otherwise)')
    out_dir = Path(out_dir)
    lines, rows, panels = [], [], []
    for name, u, y, target, signal in cases:
        e, mag, ph, band, est, H, V = _compare(result, u, y, target, signal)
        lines.append(f'{name}: {len(est.freq)} lines, {band[0]:.2f}-{band[1]:.1f} Hz, '
                     f'{est.estimator}; e = {100 * e:.2f} %, |H| error max {mag.max:.2f} dB '
                     f'(rms {mag.rms:.2f}), phase error max {ph.max:.1f} deg')
        for f, h, v, c in zip(est.freq, H, V, np.squeeze(est.coherence)):
            rows.append((name, f, abs(h), math.degrees(np.angle(h)), abs(v),
                         math.degrees(np.angle(v)), c))
        panels.append((name, est.freq, H, V))
    csv = out_dir / 'frf.csv'
    with open(csv, 'w', encoding='utf-8') as stream:
        stream.write('case,frequency_hz,measured_mag,measured_phase_deg,target_mag,'
                     'target_phase_deg,coherence\n')
        for row in rows:
            stream.write(f'"{row[0]}",' + ','.join(f'{x:.8g}' for x in row[1:]) + '\n')
    png = out_dir / 'frf.png'
    _plot(panels, png)
    (out_dir / 'analysis.md').write_text('# Frequency responses\n\n' +
                                         '\n'.join(f'- {line}' for line in lines) +
                                         f'\n\n![frf]({png.name})\n')
    return lines + [f'csv: {csv}', f'plot: {png}', f'summary: {out_dir / "analysis.md"}']


def _plot(panels, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, len(panels), figsize=(5.5 * len(panels), 6), squeeze=False,
                             sharex='col')
    for col, (name, f, H, V) in enumerate(panels):
        axes[0, col].loglog(f, np.abs(H), lw=0.9, label='measured')
        axes[0, col].loglog(f, np.abs(V), '--', lw=0.9, label='target')
        axes[1, col].semilogx(f, np.degrees(np.angle(H)), lw=0.9)
        axes[1, col].semilogx(f, np.degrees(np.angle(V)), '--', lw=0.9)
        axes[0, col].set_title(name, fontsize=9)
        axes[0, col].legend(fontsize=8)
        axes[1, col].set_xlabel('frequency [Hz]')
        for ax in axes[:, col]:
            ax.grid(True, which='both', alpha=0.3)
    axes[0, 0].set_ylabel('magnitude')
    axes[1, 0].set_ylabel('phase [deg]')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(prog='ds-analyze', description=__doc__.split('\n\n')[0])
    p.add_argument('path', type=Path, help='a run directory (with bag/) or a bag directory')
    p.add_argument('--out', type=Path, help='output directory (default: the run directory)')
    args = p.parse_args(argv)
    bag, out = bag_and_out(args.path, args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        lines = analyze(bag, out)
    except (BagError, ParameterError, OSError, KeyError) as exc:
        print(f'ds-analyze: error: {exc}', file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
