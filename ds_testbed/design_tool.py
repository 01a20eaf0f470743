"""``ds-design``: design a DS controller and show it as the paper does (section 4.2).

Prints H_uw (polynomials, zeros/poles/gain, the fixes applied and why), the matching error in
the continuous loop and in the sampled-data loop, and writes a PNG with the Bode plot of H_uw
(non-causal, causal, discrete: Fig. 4.4) and of the AMD + controller against the VS (Fig. 4.5).

Examples::

    ds-design                                   # 1-DOF VS 5 Hz, 5 %, m = M_t; testbed gains
    ds-design --vs-f 20 --ke-knob 1 --kp-knob 9 --method ss
    ds-design --vs two_dof_exaggerated --vs-f 5 --out /tmp/design
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from ds_sim.amd import AMDParams, amd_linear
from ds_sim.params import ParameterError, default_testbed_file
from ds_controller.design import design_controller, matching_band, matching_error
from ds_controller.hydraulic import HydraulicGains
from ds_controller.vs import vs_from_config

__all__ = ['main', 'bode_figure']


def _parser():
    p = argparse.ArgumentParser(prog='ds-design', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                allow_abbrev=False)
    p.add_argument('--testbed', type=Path, default=None,
                   help='testbed YAML (default config/testbed.yaml)')
    p.add_argument('--vs', default='one_dof',
                   choices=['one_dof', 'two_dof_realistic', 'two_dof_exaggerated'],
                   help='VS preset (default one_dof)')
    p.add_argument('--vs-file', type=Path, help="YAML with a 'vs:' mapping (any VS type, "
                   'e.g. mck, two_dof, shear_building); overrides --vs')
    p.add_argument('--vs-f', type=float, default=5.0, help='VS frequency f [Hz] (default 5)')
    p.add_argument('--vs-zeta', type=float, default=0.05, help='VS damping ratio (default 0.05)')
    p.add_argument('--vs-mass', type=float, default=None,
                   help='VS (total) mass [kg] (default: the proof mass M_t)')
    g = p.add_argument_group('hydraulic gains (default: the testbed file)')
    g.add_argument('--ke-knob', type=float, help='K_e knob setting')
    g.add_argument('--kp-knob', type=float, help='K_p knob setting')
    g.add_argument('--calibration', choices=['table', 'eq3.21'], default=None)
    g.add_argument('--ke', type=float, help='K_e [V/m] (engineering units)')
    g.add_argument('--kp', type=float, help='K_p [V/Pa] (engineering units)')
    p.add_argument('--method', choices=['tf', 'ss', 'discrete'], default='tf',
                   help="'tf' (4.2.5), 'ss' (4.16/4.19) or 'discrete' (designed in z)")
    p.add_argument('--delay-samples', type=int, default=0,
                   help='I/O delay of the loop [samples]: designed for by the discrete method, '
                        'included in every sampled-loop error (default 0, lockstep)')
    p.add_argument('--no-servovalve', action='store_true',
                   help='design from eq. 3.13 instead of eq. 3.14')
    p.add_argument('--fs', type=float, default=1024.0, help='sample rate [Hz] (default 1024)')
    p.add_argument('--fast-pole-hz', type=float, default=1000.0)
    p.add_argument('--highpass-hz', type=float, default=0.1)
    p.add_argument('--fix', choices=['residue', 'paper'], default='residue',
                   help="integrators: high-pass only their partial-fraction terms ('residue', "
                        "default) or the whole controller as the paper ('paper', eq. 4.21)")
    p.add_argument('--scenario', type=Path,
                   help='a scenario file (config/*.yaml): design its DS controller as its '
                        "ds_controller node does and predict the test's peak stroke, program "
                        'command, valve command and force with the linear model over its '
                        'excitation, warning of any limit exceeded (the design options above '
                        'are then the scenario\'s, and refused)')
    p.add_argument('--plant', choices=['sim', 'rig'], default='sim',
                   help="with --scenario: predict plant_sim's loop ('sim', default) or the "
                        "rig's, as scripts/ds_test.sh --plant (the DS controller's own testbed "
                        "model, the analog MTS loop, the bridge's io_latency when the DS filter "
                        'runs in the graph)')
    p.add_argument('--out', type=Path, default=Path('runs/design'),
                   help='output directory for the PNG (default runs/design; an earlier PNG of '
                        'the same method is replaced, and the output says so)')
    return p


def _gains(args, testbed):
    if args.ke is not None:
        return HydraulicGains(args.ke, args.kp if args.kp is not None else 0.0)
    with open(testbed, encoding='utf-8') as stream:
        hydraulic = dict((yaml.safe_load(stream) or {}).get('hydraulic', {}))
    for key, value in (('ke_knob', args.ke_knob), ('kp_knob', args.kp_knob),
                       ('calibration', args.calibration)):
        if value is not None:
            hydraulic[key] = value
    return HydraulicGains.from_config(hydraulic)


def _vs(args, amd):
    if args.vs_file:
        with open(args.vs_file, encoding='utf-8') as stream:
            mapping = (yaml.safe_load(stream) or {}).get('vs')
        if not isinstance(mapping, dict):
            raise ParameterError('vs-file', str(args.vs_file), "a YAML file with a 'vs:' mapping")
    elif args.vs == 'one_dof':
        mapping = {'type': 'one_dof', 'f_hz': args.vs_f, 'zeta': args.vs_zeta}
        if args.vs_mass is not None:
            mapping['mass'] = args.vs_mass
    else:
        mapping = {'type': args.vs, 'f_hz': args.vs_f, 'zeta': args.vs_zeta}
        if args.vs_mass is not None:
            mapping['total_mass'] = args.vs_mass
    return vs_from_config(mapping, amd.proof_mass)


def bode_figure(design, path):
    """Write Fig. 4.4/4.5-style Bode plots of a `ControllerDesign` to `path` (PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    f = np.geomspace(0.1, design.fs / 2 * 0.999, 1500)
    s = 2j * math.pi * f
    z = np.exp(s / design.fs)
    amd = design.amd
    iy = amd.output_labels.index('force')
    p_u = amd[iy, amd.input_labels.index('u')]
    p_w = amd[iy, amd.input_labels.index('w')]
    import control
    p_u_zoh = control.c2d(p_u, 1.0 / design.fs, 'zoh')
    V = np.squeeze(design.vs.ss()(s))
    continuous = design.continuous is not None
    curves_c = [('before fix (eq. 4.9)', np.squeeze(design.raw(s)))]
    curves_f = [('target VS  $H_{Fw}^{VS}$', V)]
    if continuous:
        curves_c.append(('fixed, continuous', np.squeeze(design.continuous(s))))
        curves_f.append(('AMD + controller, continuous',
                         np.squeeze(p_w(s) + p_u(s) * design.continuous(s))))
    how = f'Tustin, {design.fs:g} Hz' if continuous else f'designed in z, {design.fs:g} Hz'
    curves_c.append((f'discrete ({how})', np.squeeze(design.discrete(z))))
    curves_f += [('AMD + controller, sampled-data (ZOH)',
                  np.squeeze(p_w(s) + p_u_zoh(z) * design.discrete(z))),
                 ('AMD alone  $H_{Fw}$', np.squeeze(p_w(s)))]
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for col, (curves, title, unit) in enumerate(
            ((curves_c, '$H_{uw}$ (Fig. 4.4)', 'm/(m/s²)'),
             (curves_f, 'w → force (Fig. 4.5)', 'N/(m/s²)'))):
        for label, h in curves:
            style = '--' if label.startswith('target') else '-'
            axes[0, col].loglog(f, np.abs(h), style, label=label)
            axes[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(h))), style, label=label)
        axes[0, col].set_title(title)
        axes[0, col].set_ylabel(f'magnitude [{unit}]')
        axes[1, col].set_ylabel('phase [deg]')
        axes[1, col].set_xlabel('frequency [Hz]')
        axes[0, col].legend(fontsize=8)
        for ax in axes[:, col]:
            ax.grid(True, which='both', alpha=0.3)
    lo, hi = matching_band(design.vs)
    for ax in axes[:, 1]:
        ax.axvspan(lo, hi, color='0.9', zorder=0)
    fig.suptitle(f'{design.vs.name}: method {design.method}')
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scenario_main(args, argv):
    """--scenario: the scenario's design and its predicted peaks."""
    from .build import build_ds_controller
    from .prediction import predict_peaks
    from .runner import resolve_scenario
    given = [a.split('=')[0] for a in argv if a.startswith('--') and a.split('=')[0]
             not in ('--scenario', '--out', '--plant')]
    try:
        if given:
            raise ParameterError(given[0], 'with --scenario', 'nothing: the scenario sets the '
                                 'design (edit its ds_controller section)')
        resolved = resolve_scenario(args.scenario)
        latency = 0
        if args.plant == 'rig':
            bridge = resolved['hardware_bridge'][0]
            latency = bridge['io_latency'] if bridge['controller_location'] == 'graph' else 0
            resolved = {k: resolved[k] for k in ('ds_controller', 'signal_generator')}
        ds_p, ds_g = resolved['ds_controller']
        design = build_ds_controller(ds_p, ds_g, delay_samples=latency).design
        prediction = predict_peaks(resolved, design, latency)
    except (ParameterError, OSError, yaml.YAMLError) as exc:
        print(f'ds-design: error: {exc}', file=sys.stderr)
        return 2
    print(f'scenario: {args.scenario}')
    if design is None:
        print('controller: none: no DS controller to design, the reference alone')
    else:
        print(design.describe())
        print(f'matching error e = {100 * matching_error(design, sampled=True):.2f} % '
              '(sampled-data loop, ZOH)')
    if prediction is None:
        print('no peak prediction: no linear model of this plant or of its measured '
              f"acceleration ({ds_p['measured_channel']})")
    else:
        print('\n'.join(prediction.lines()))
        for warning in prediction.warnings():
            print(f'ds-design: warning: {warning}', file=sys.stderr)
    if design is not None:
        _write_bode(design, args.out)
    return 0


def _write_bode(design, out):
    """The Bode PNG into `out`, saying so when it replaces an earlier one."""
    png = out / f'design_{design.method}.png'
    replaced = png.exists()
    bode_figure(design, png)
    print(f'Bode plots: {png}' + (' (replaced the earlier file)' if replaced else ''))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    if args.scenario:
        return _scenario_main(args, argv)
    try:
        testbed = args.testbed or default_testbed_file()
        amd_params = AMDParams.from_yaml(testbed)
        gains = _gains(args, testbed)
        vs = _vs(args, amd_params)
        amd = amd_linear(amd_params, gains, servovalve=not args.no_servovalve)
        designs = {m: design_controller(amd, vs, fs=args.fs, fast_pole_hz=args.fast_pole_hz,
                                        highpass_hz=args.highpass_hz, method=m,
                                        integrators=args.fix,
                                        delay_samples=args.delay_samples)
                   for m in dict.fromkeys([args.method, 'tf', 'ss', 'discrete'])}
    except (ParameterError, OSError, yaml.YAMLError) as exc:
        print(f'ds-design: error: {exc}', file=sys.stderr)
        return 2
    print(f'testbed: {testbed}')
    print(f'AMD model: eq. {"3.13" if args.no_servovalve else "3.14"}, K_e = {gains.ke:.5g} V/m,'
          f' K_p = {gains.kp:.5g} V/Pa, K_d = {gains.kd:.5g} V s/m')
    design = designs[args.method]
    print(design.describe())
    lo, hi = matching_band(vs)
    print(f'matching error e = max|F - V| / max|V| over [{lo:.3g}, {hi:.3g}] Hz '
          f'(sampled-data loop at {design.fs:g} Hz, ZOH, I/O delay {args.delay_samples}):')
    for m, d in designs.items():
        e_d = matching_error(d, sampled=True, delay_samples=args.delay_samples)
        e_c = '' if d.continuous is None else \
            f'   (continuous loop {100 * matching_error(d):.2f} %)'
        print(f'  {m:9s} {100 * e_d:6.2f} %{e_c}' + ('   <- this design' if m == args.method
                                                    else ''))
    _write_bode(design, args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
