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
estimate, the first period skipped), anything else `frf.welch_frf` (segments of min(8192, N/4)
samples). The frf_analyzer node estimates live with the same functions (`frf_cases`,
`compare_cases`, `write_frf`), so its final numbers are these. The target is the model
discretised with a zero-order hold at fs, which is what the simulator does to its inputs; for a
rig's continuous table motion the difference is the hold's half-sample delay (22.5 deg at 128
Hz, 1024 Hz sampling). Writes ``frf.csv``, ``frf.png`` and ``analysis.md``; for a DS test
also the time-history metrics (`report.time_history_metrics`) into ``time_history.csv`` and
``analysis.md``.

A laminar-box test (plant ``laminar_box``, chapter 5) gets the SFSI analysis of `sfsi` instead
of the frequency responses (CSR profile by eq. 5.1, free-vibration frequencies, accelerations
and r_u; ``sfsi.md``), and the time-history metrics too when it has a VS. ``ds-analyze RUN1
RUN2 ... --out DIR [--labels A B ...]`` compares several laminar-box runs on one set of plots.
"""
import argparse
import dataclasses
import math
import sys
import typing
from pathlib import Path

import control
import numpy as np
import scipy.signal

from ds_sim.amd import amd_linear
from ds_sim.amd_ps import imitated_two_dof
from ds_sim.channels import channel_unit
from ds_sim.params import ParameterError
from .build import build_vs, testbed_models
from .excitation import build_excitation
from .frf import periodic_frf, welch_frf
from .metrics import BandError, complex_error, magnitude_error_db, phase_error_deg
from .bag import BagError, read_bag
from .report import ds_metrics, time_history_metrics, warning_lines
from .report_tool import bag_and_out
from .scenario import node_parameters
from .sfsi import MIN_QUIET_S, QUIET_ACCEL, is_sfsi, sfsi_run, write_sfsi
from .testbed_file import hydraulic_gains

__all__ = ['TARGETS', 'INPUTS', 'OUTPUTS', 'FRFCase', 'FRFComparison', 'frf_cases',
           'compare_frf', 'compare_cases', 'frf_unit',
           'estimation_blocks', 'write_frf', 'fei_band', 'analyze', 'main']

_NODE = node_parameters('frf_analyzer')
TARGETS = _NODE['target'].choices                # the frf_analyzer node's choices
INPUTS = _NODE['input_channel'].choices[1:]
OUTPUTS = _NODE['output_channel'].choices[1:]
SKIP_PERIODS = 1            # multisine: transient periods discarded
MAX_NPERSEG = 8192          # Welch: segment length min(8192, N/4) for a record of N samples
ENERGY_FLOOR = 1e-3         # Welch: lines judged where the input's power is within 30 dB of
MIN_COHERENCE = 0.9         # its peak, the coherence at least this, off sharp target modes
_AMD_OUTPUTS = ('lvdt', 'delta_p', 'amd_accel')


class FRFCase(typing.NamedTuple):
    """One FRF of a test to estimate and compare with its target (`frf_cases`)."""

    name: str
    u: np.ndarray           # input history
    y: np.ndarray           # output history
    target: object          # SISO StateSpace
    signal: object          # the excitation's Signal (its metadata picks the estimator)
    unit: str               # of |H|: output unit per input unit (`frf_unit`)


def frf_unit(input_channel, output_channel):
    """The unit of an FRF from `input_channel` to `output_channel`: '-' for like units, else
    output/input, a compound unit in parentheses (``N/(m/s^2)``, ``(m/s^2)/m``, ``1/(m/s^2)``
    for a dimensionless output such as a pore-pressure ratio)."""
    out, inp = (u if '/' not in u else f'({u})'
                for u in map(channel_unit, (output_channel, input_channel)))
    if out == inp:
        return '-'
    return out if inp == '-' else f"{'1' if out == '-' else out}/{inp}"


def _auto_target(plant_p, ds_p, excitation):
    if ds_p['controller'] != 'none':
        return {'amd_on_table': 'vs', 'amd_ps': 'imitated'}.get(plant_p['plant'])
    if 'reference' in excitation.signals and plant_p['plant'] == 'amd_on_table':
        return 'eq_3_14'
    return None


def _series(result, name, which):
    if name == 'program_command':
        return result.program_command
    if name == 'amd_force':                         # the force the AMD applies to its base
        name, sign = 'load_cell', -1.0
    else:
        sign = 1.0
    if name not in result.channels:
        raise ParameterError(which, name, f'a channel of this test: {list(result.channels)}')
    return sign * result.channel(name)


def frf_cases(result, target='auto', input_channel='', output_channel=''):
    """The `FRFCase` list of a test.

    `target` 'auto' chooses from the scenario: AMD alone on the table with a VS -> 'vs'
    (w = table acceleration -> force -A_p dP, against H_Fw^VS); AMD on the PS with a VS ->
    'imitated' (a_g -> PS acceleration, against eq. 4.25); controller off with a
    program-command reference on the table -> 'eq_3_14' (u -> LVDT, dP, acceleration, against
    the linear model). [] when nothing fits. `input_channel` / `output_channel` ('' = the
    target's own: for 'vs' the DS controller's measured channel and 'amd_force') replace the
    channels compared with the target, e.g. ``ps_accel -> amd_force`` against H_Fw^VS on the PS.
    """
    for name, value, allowed in (('target', target, TARGETS),
                                 ('input_channel', input_channel, ('',) + INPUTS),
                                 ('output_channel', output_channel, ('',) + OUTPUTS)):
        if value not in allowed:
            raise ParameterError(name, value, f'one of {list(allowed)}')
    plant_p, plant_g = result.resolved['plant_sim']
    ds_p, ds_g = result.resolved['ds_controller']
    excitation = build_excitation(*result.resolved['signal_generator'])
    kind = _auto_target(plant_p, ds_p, excitation) if target == 'auto' else target
    if kind is None:
        return []
    if kind in ('vs', 'imitated'):
        if ds_p['controller'] == 'none':
            raise ParameterError('target', kind, 'a test with a VS (ds_controller.controller '
                                 "'tf' or 'ss')")
        vs = build_vs(ds_p, ds_g)
        signal = excitation.signals.get('table')
        if kind == 'vs':
            w = 'table_accel' if plant_p['plant'] == 'amd_on_table' else ds_p['measured_channel']
            pairs = [(w, 'amd_force', vs.ss(), 'AMD + controller vs H_Fw^VS', 'w -> force')]
        else:
            if plant_p['plant'] != 'amd_ps':
                raise ParameterError('target', kind, "a test with the PS (plant_sim.plant "
                                     "'amd_ps')")
            _, ps = testbed_models(plant_p, plant_g)
            pairs = [('table_accel', 'ps_accel', imitated_two_dof(vs, ps)[0, 0],
                      'DS vs imitated system, eq. 4.25', 'a_g -> PS acceleration')]
    else:
        if plant_p['plant'] != 'amd_on_table' or 'reference' not in excitation.signals:
            raise ParameterError('target', kind, "the AMD on the table (plant_sim.plant "
                                 "'amd_on_table') driven by a program-command reference")
        amd, _ = testbed_models(plant_p, plant_g)
        gains = hydraulic_gains(*result.resolved['hydraulic_controller'])
        model = amd_linear(amd, gains, servovalve=plant_p['servovalve'])
        iu = model.input_labels.index('u')
        if output_channel and output_channel not in _AMD_OUTPUTS:
            raise ParameterError('output_channel', output_channel,
                                 f"one of {list(_AMD_OUTPUTS)} for target 'eq_3_14'")
        signal = excitation.signals['reference']
        pairs = [('program_command', out, model[model.output_labels.index(out), iu],
                  'AMD vs eq. 3.14', f'u -> {out}') for out in _AMD_OUTPUTS
                 if out == (output_channel or out)]
    chosen = target == 'auto' and not input_channel and not output_channel
    cases = []
    for inp, out, model, label, short in pairs:
        inp, out = input_channel or inp, output_channel or out
        name = f'{short} ({label})' if chosen else f'{inp} -> {out} ({label})'
        cases.append(FRFCase(name, _series(result, inp, 'input_channel'),
                             _series(result, out, 'output_channel'), model, signal,
                             frf_unit(inp, out)))
    return cases


def _periodic(signal):
    meta = signal.metadata if signal is not None else {}
    return meta if meta.get('type') == 'multisine' or 'excited_bins' in meta else None


def _nperseg(n):
    return min(MAX_NPERSEG, n // 4)


def _estimate(u, y, fs, signal, n_total=None):
    meta = _periodic(signal)
    if meta is not None:
        return periodic_frf(u, y, meta['period_samples'], meta['excited_bins'],
                            skip_periods=SKIP_PERIODS, fs=fs, start=meta['first_period_start'])
    return welch_frf(u, y, fs, nperseg=_nperseg(n_total or len(u)))


def estimation_blocks(signal, n, n_total):
    """(averaging blocks complete in the first `n` of `n_total` samples, samples needed for
    the next): whole periods after the skipped one for a multisine, Welch segments (of the
    length `n_total` samples give, half overlap) otherwise."""
    meta = _periodic(signal)
    if meta is not None:
        period, start = meta['period_samples'], meta['first_period_start']
        blocks = max(0, (n - start) // period - SKIP_PERIODS)
        return blocks, start + (SKIP_PERIODS + blocks + 1) * period
    nperseg = _nperseg(n_total)
    hop = nperseg - nperseg // 2
    blocks = 0 if n < nperseg or nperseg < 2 else 1 + (n - nperseg) // hop
    return blocks, nperseg + blocks * hop


def compare_frf(result, case, n_total=None):
    """Estimate one `FRFCase` and compare it with its target over the excited band.

    Returns (complex error, magnitude error, phase error, band, estimate, H, V). `n_total`:
    the length of the whole test when the case's `u`, `y` are its first samples (a live
    estimate uses the Welch segments of the whole record); None = `u` is the whole record."""
    u, y, target, signal = case.u, case.y, case.target, case.signal
    est = _estimate(u, y, result.fs, signal, n_total)
    H = np.squeeze(est.H)
    # the simulator holds its inputs over each sample: compare with the ZOH model, exact at
    # the samples (a continuous target would differ by the hold's half-sample delay)
    V = np.squeeze(control.c2d(target, 1.0 / result.fs, 'zoh')(
        np.exp(2j * math.pi * est.freq / result.fs)))
    judged = est.freq >= 0.5 * (signal.description.get('f_min') or 1.0) + est.freq[0]
    if _periodic(signal) is None:
        # a record (El Centro...): only where it has energy and the estimate is coherent
        nperseg = _nperseg(n_total or len(u))
        _, guu = scipy.signal.welch(u, result.fs, nperseg=nperseg, detrend=False)
        judged &= np.squeeze(est.coherence) >= MIN_COHERENCE
        judged &= guu >= ENERGY_FLOOR * np.max(guu[judged], initial=0.0)
        # nor within the Hann window's main lobe (+-2 lines) of a target mode sharper than
        # it (half-power bandwidth below 4 lines): there the estimate is leakage, not the FRF
        df = est.freq[1] - est.freq[0]
        for pole in np.linalg.eigvals(target.A):
            if pole.imag > 0 and -2 * pole.real / (2 * math.pi) < 4 * df:
                judged &= np.abs(est.freq - abs(pole) / (2 * math.pi)) > 2 * df
    if not judged.any():
        none = BandError(math.nan, math.nan, 0)
        return math.nan, none, none, None, est, H, V
    band = (est.freq[judged][0], est.freq[judged][-1])
    H_j, V_j = H[judged], V[judged]
    return (complex_error(H_j, V_j), magnitude_error_db(H_j, V_j), phase_error_deg(H_j, V_j),
            band, est, H, V)


@dataclasses.dataclass(frozen=True, eq=False)
class FRFComparison:
    """One estimated FRF against its target (`compare_cases`)."""

    name: str
    error: float            # normalised complex error [-]
    magnitude: object       # metrics.BandError [dB]
    phase: object           # metrics.BandError [deg]
    band: tuple             # [Hz]
    estimate: object        # frf.FRFEstimate
    H: np.ndarray
    V: np.ndarray
    unit: str               # of |H| and |V| (`frf_unit`)

    def line(self):
        """The summary line ds-analyze prints and the frf_analyzer node logs."""
        where = '' if self.estimate.estimator.startswith('periodic') else (
            f' (the input within {-10 * math.log10(ENERGY_FLOOR):.0f} dB of its peak, '
            f'coherence >= {MIN_COHERENCE:g}, not on a mode sharper than the '
            f'{self.estimate.freq[1] - self.estimate.freq[0]:.2g} Hz resolution)')
        if self.band is None:
            return (f'{self.name}: not judged: no line of the {len(self.estimate.freq)} '
                    f'estimated ({self.estimate.estimator}) has the excitation and coherence '
                    f'to judge it{where}')
        return (f'{self.name}: {self.magnitude.n_lines} of {len(self.estimate.freq)} lines '
                f'judged, {self.band[0]:.2f}-{self.band[1]:.1f} Hz{where}, '
                f'{self.estimate.estimator}; e = {100 * self.error:.2f} %, |H| error max '
                f'{self.magnitude.max:.2f} dB (rms {self.magnitude.rms:.2f}), phase error max '
                f'{self.phase.max:.1f} deg')

    def values(self):
        """The metrics at full precision (repr of the floats), for /diagnostics."""
        return {'case': self.name, 'complex_error': repr(self.error),
                'magnitude_error_max_db': repr(self.magnitude.max),
                'magnitude_error_rms_db': repr(self.magnitude.rms),
                'phase_error_max_deg': repr(self.phase.max),
                'phase_error_rms_deg': repr(self.phase.rms), 'lines': len(self.estimate.freq),
                'averaged': self.estimate.n_periods, 'estimator': self.estimate.estimator}


def compare_cases(result, cases, n_total=None):
    """`FRFComparison` of each case of `frf_cases` (see `compare_frf` for `n_total`)."""
    out = []
    for case in cases:
        e, mag, ph, band, est, H, V = compare_frf(result, case, n_total)
        out.append(FRFComparison(case.name, e, mag, ph, band, est, H, V, case.unit))
    return out


def write_frf(comparisons, out_dir, stem='frf'):
    """``<stem>.csv`` (per line: measured and target magnitude and phase, coherence) and
    ``<stem>.png`` (Figs. 4.7-4.9 style) in `out_dir`; returns their paths."""
    out_dir = Path(out_dir)
    csv = out_dir / f'{stem}.csv'
    with open(csv, 'w', encoding='utf-8') as stream:
        stream.write('case,frequency_hz,measured_mag,measured_phase_deg,target_mag,'
                     'target_phase_deg,coherence,mag_unit\n')
        for c in comparisons:
            for f, h, v, coh in zip(c.estimate.freq, c.H, c.V,
                                    np.squeeze(c.estimate.coherence)):
                row = (f, abs(h), math.degrees(np.angle(h)), abs(v), math.degrees(np.angle(v)),
                       coh)
                stream.write(f'"{c.name}",' + ','.join(f'{x:.8g}' for x in row) +
                             f',{c.unit}\n')
    png = out_dir / f'{stem}.png'
    _plot([(c.name, c.estimate.freq, c.H, c.V, c.unit) for c in comparisons], png)
    return csv, png


def fei_band(result, cutoff_hz=25.0):
    """The default FEI band [Hz]: the multisine's (f_min, f_max) for a multisine table
    excitation, else (0.5, `cutoff_hz`), the band of the paper's low-pass."""
    table = build_excitation(*result.resolved['signal_generator']).signals.get('table')
    desc = table.description if table is not None else {}
    if _periodic(table) is not None and desc.get('f_min') and desc.get('f_max'):
        return (float(desc['f_min']), float(desc['f_max']))
    return (0.5, float(cutoff_hz))


def analyze(bag, out_dir, delay_window_s=0.05, band=None, cutoff_hz=25.0, label=None,
            **sfsi_options):
    """Estimate the test's frequency responses and, for a DS test, its time-history metrics
    (`report.time_history_metrics`: FEI over `band`, default `fei_band`; delay within
    +-`delay_window_s` s; raw and low-passed at `cutoff_hz`); write ``frf.csv``, ``frf.png``,
    ``time_history.csv`` and ``analysis.md``; returns the summary lines. A laminar-box test
    gets the SFSI analysis (`sfsi.write_sfsi` with `sfsi_options`, the run named `label`)
    instead of the frequency responses."""
    result = read_bag(bag)
    out_dir = Path(out_dir)
    written = []
    if is_sfsi(result):
        lines = write_sfsi([sfsi_run(result, label or out_dir.name)], out_dir, **sfsi_options)
        md = '# SFSI\n\nCSR profile, free vibration and time histories: [sfsi.md](sfsi.md)\n'
    else:
        comparisons = compare_cases(result, frf_cases(result))
        if not comparisons:
            raise ParameterError('bag', str(bag), 'a test with a VS, or with the controller '
                                 'off and a program-command reference (nothing to compare '
                                 'otherwise)')
        lines = [c.line() for c in comparisons]
        csv, png = write_frf(comparisons, out_dir)
        md = '# Frequency responses\n\n' + '\n'.join(f'- {line}' for line in lines) + \
            f'\n\n![frf]({png.name})\n'
        written = [f'csv: {csv}', f'plot: {png}']
    metrics = ds_metrics(result)
    histories = time_history_metrics(result, metrics, band or fei_band(result, cutoff_hz),
                                     delay_window_s, cutoff_hz)
    th_lines = [h.line() for h in histories]
    warnings = warning_lines(metrics)            # a saturated valve, peaks near their limits
    if warnings:
        md += '\n# Warnings\n\n' + '\n'.join(f'- {line}' for line in warnings) + '\n'
    if histories:
        th_csv = out_dir / 'time_history.csv'
        with open(th_csv, 'w', encoding='utf-8') as stream:
            stream.write('pair,filter,units,j2_percent,j3_percent,delay_s,fei_amplitude,'
                         'fei_phase_deg,fei_f_eq_hz,fei_delay_s,fei_band_low_hz,'
                         'fei_band_high_hz\n')
            b = band or fei_band(result, cutoff_hz)
            for h in histories:
                stream.write(f'"{h.name}",{h.filtered},{h.units},' + ','.join(
                    f'{x:.8g}' for x in (h.j2, h.j3, h.delay_s, h.fei.amplitude,
                                         h.fei.phase_deg, h.fei.f_eq, h.fei.delay_s, *b))
                             + '\n')
        md += ('\n# Time histories\n\nJ2, J3, cross-correlation delay (window '
               f'+-{delay_window_s:g} s) and frequency evaluation index (band {b[0]:g}-'
               f'{b[1]:g} Hz); formulas in docs/analysis.md.\n\n' +
               '\n'.join(f'- {line}' for line in th_lines) + '\n')
        written.append(f'time histories: {th_csv}')
    (out_dir / 'analysis.md').write_text(md)
    return lines + warnings + th_lines + written + [f'summary: {out_dir / "analysis.md"}']


def _plot(panels, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, len(panels), figsize=(5.5 * len(panels), 6), squeeze=False,
                             sharex='col')
    for col, (name, f, H, V, unit) in enumerate(panels):
        axes[0, col].loglog(f, np.abs(H), lw=0.9, label='measured')
        axes[0, col].loglog(f, np.abs(V), '--', lw=0.9, label='target')
        axes[1, col].semilogx(f, np.degrees(np.angle(H)), lw=0.9)
        axes[1, col].semilogx(f, np.degrees(np.angle(V)), '--', lw=0.9)
        axes[0, col].set_title(name, fontsize=9)
        axes[0, col].legend(fontsize=8)
        axes[0, col].set_ylabel(f'|H| [{unit}]')
        axes[1, col].set_ylabel('phase [deg]')
        axes[1, col].set_xlabel('frequency [Hz]')
        for ax in axes[:, col]:
            ax.grid(True, which='both', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _run_label(path):
    """A run's name: its directory (the run directory of a bag directory named bag/)."""
    path = Path(path).resolve()
    return path.parent.name if path.name == 'bag' else path.name


def _compare_sfsi(paths, out, labels, options):
    """The SFSI comparison of several laminar-box runs (`sfsi.write_sfsi`) into `out`."""
    runs = [sfsi_run(read_bag(bag_and_out(path)[0]), label)
            for path, label in zip(paths, labels)]
    return write_sfsi(runs, out, **options)


def main(argv=None):
    p = argparse.ArgumentParser(prog='ds-analyze', description=__doc__.split('\n\n')[0])
    p.add_argument('path', type=Path, nargs='+', help='a run directory (with bag/) or a bag '
                   'directory; several: laminar_box runs compared on one plot (SFSI)')
    p.add_argument('--out', type=Path, help='output directory (default: the run directory; '
                   'required for several runs)')
    p.add_argument('--delay-window', type=float, default=0.05, metavar='S',
                   help='largest delay searched by cross-correlation [s] (default 0.05)')
    p.add_argument('--fei-band', type=float, nargs=2, metavar=('LOW', 'HIGH'),
                   help='band of the frequency evaluation index [Hz] (default: the '
                   "multisine's f_min-f_max, else 0.5 Hz to the low-pass cutoff)")
    p.add_argument('--cutoff', type=float, default=25.0, metavar='HZ',
                   help='cutoff of the 6-pole zero-phase low-pass [Hz] (default 25)')
    p.add_argument('--labels', nargs='+', metavar='LABEL', help='SFSI: one label per run '
                   '(default: the run directory names)')
    p.add_argument('--frequencies', action=argparse.BooleanOptionalAction, default=None,
                   help='SFSI: require free-vibration windows (--no-frequencies: do not look '
                   'for them; default: shown when found)')
    p.add_argument('--quiet-accel', type=float, default=QUIET_ACCEL, metavar='M_S2',
                   help='SFSI: the base is quiet below this |table_accel| [m/s^2] '
                   f'(default {QUIET_ACCEL:.4g}, 0.005 g) ...')
    p.add_argument('--min-quiet', type=float, default=MIN_QUIET_S, metavar='S',
                   help=f'... for at least this long [s] (default {MIN_QUIET_S:g})')
    args = p.parse_args(argv)
    labels = args.labels or [_run_label(path) for path in args.path]
    if len(labels) != len(args.path):
        p.error(f'--labels: {len(labels)} labels for {len(args.path)} runs')
    if len(set(labels)) != len(labels):
        p.error(f'--labels: the runs need distinct labels, got {labels}')
    if len(args.path) > 1 and args.out is None:
        p.error('--out: an output directory is required for several runs')
    options = {'frequencies': args.frequencies, 'quiet_accel': args.quiet_accel,
               'min_quiet_s': args.min_quiet}
    try:
        if len(args.path) > 1:
            lines = _compare_sfsi(args.path, args.out, labels, options)
        else:
            bag, out = bag_and_out(args.path[0], args.out)
            out.mkdir(parents=True, exist_ok=True)
            lines = analyze(bag, out, args.delay_window, args.fei_band, args.cutoff,
                            labels[0], **options)
    except (BagError, ParameterError, OSError, KeyError) as exc:
        print(f'ds-analyze: error: {exc}', file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
