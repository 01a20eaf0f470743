"""``ds-report RUN_DIR|BAG``: summary and plot of a recorded DS test.

Reads the bag (simulated or from the rig, the same way), rebuilds the test from its config
topic, and writes ``summary.md``, ``plot.png`` and ``resolved.yaml`` into the run directory, or
into a bare bag's own directory.
"""
import argparse
import sys
from pathlib import Path

import yaml

from ds_sim.params import ParameterError
from .bag import BagError, check_bag, read_bag
from .report import ds_metrics, plot_time_histories, summary_lines, verdict_line

__all__ = ['main', 'report_run', 'bag_and_out', 'recording_losses', 'ramp_claim_problems']


def ramp_claim_problems(result):
    """An end that says the command ramped to zero, checked against the command the rig's
    last frame reports applied (the bridge's ``applied_at_end_v``)."""
    applied = float(result.statistics.get('applied_at_end_v', 0.0))
    if 'ramped' in result.reason and applied != 0.0:
        return [f"the end says the command ramped to zero, but the rig's last frame reports "
                f'{applied:g} V applied']
    return []


def report_run(bag, out_dir, wall_time=None, interrupted=False):
    """Write the summary files of the test in `bag` into `out_dir`; returns the summary lines
    (the last one the verdict; not judged for a run that was `interrupted`)."""
    result = read_bag(bag)
    metrics = ds_metrics(result)
    plant_p, _ = result.resolved.get('plant_sim', ({}, {}))
    ds_p, ds_g = result.resolved.get('ds_controller', ({}, {}))
    vs = ds_g.get('vs', {})
    head = [f"test: plant {plant_p.get('plant', '?')} ({plant_p.get('fidelity', '?')}, "
            f"clock {plant_p.get('clock', '?')}), controller {ds_p.get('controller', '?')}"
            + (f", VS {vs}" if vs else '')]
    if wall_time:
        head.append(f"wall time {wall_time:.2f} s for {metrics['duration_s']:.2f} s of test: "
                    f"real-time factor {metrics['duration_s'] / wall_time:.2f} (start-up "
                    'included)')
    stats = result.statistics
    rig = 'hardware_bridge' in result.resolved
    master, answer = ('hardware_bridge', 'program') if rig else ('plant_sim', 'valve')
    if 'real_time_factor' in stats:
        head.append(f"loop real-time factor ({master}, first frame to end): "
                    f"{stats['real_time_factor']}")
    on_target = stats.get('controller_location') == 'target'
    if on_target:
        unchecked = int(stats.get('shadow_unchecked', 0))
        head.append(f"the DS filter on the rig's target: missed ticks {stats.get('missed', '?')}"
                    f"; the applied command against the DS controller's shadow at "
                    f"{stats.get('shadow_checked', '?')} samples, largest difference "
                    f"{stats.get('shadow_max_diff_v', '?')} V"
                    + (f', {unchecked} not compared (the shadow missed frames)'
                       if unchecked else ''))
    if 'latency_p50_us' in stats:
        what = 'shadow' if on_target else f'{answer} command'
        missed = '' if on_target else f"; missed ticks {stats.get('missed', '?')}"
        hydraulic = result.node_statistics.get('hydraulic_controller', {})
        if int(hydraulic.get('io_latency') or 0) > 0:     # plant_sim's link of d samples
            missed += (f"; I/O latency {hydraulic['io_latency']} samples, program commands "
                       f"held by the hydraulic controller {hydraulic.get('held_commands', '?')}")
        head.append(f"wall clock: frame -> {what} latency p50 "
                    f"{stats['latency_p50_us']} us, p99 {stats['latency_p99_us']} us, p99.9 "
                    f"{stats.get('latency_p999_us', '?')} us, max "
                    f"{stats['latency_max_us']} us{missed}")
    wall = rig or result.resolved['plant_sim'][0].get('clock') == 'wall'
    lost, link_losses = recording_losses(result)
    problems = check_bag(bag, result.fs, command_gaps=not wall, frame_gaps=not rig or lost > 0)
    if lost > 0:
        problems.insert(0, f"{lost} of {stats['published']} frames that {master} published "
                        'are not in the bag (the recorder lost them)')
    problems[:0] = [f'interlock of {node} tripped: {reason}' for node, reason in result.trips]
    problems[:0] = ramp_claim_problems(result)
    lines = head + summary_lines(result, metrics)
    if link_losses:
        held = "the target's filter did not need them" if on_target else \
            'the rig held its command'
        lines.append(f'rig link: {link_losses} frames never published (lost, late or bad on '
                     f'the link; {held}): counted, not a failure; the errors above are over '
                     'the record with those gaps')
    lines.append(('bag: every published frame, no duplicates' if rig else
                  'bag: one frame per sample, no gaps or duplicates') +
                 ('; commands: late ones skipped (wall clock), the rest once each'
                  if wall else '') if not problems else 'bag problems: ' + '; '.join(problems))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plot = out_dir / 'plot.png'
    plot_time_histories(result, metrics, plot, title=str(out_dir.name))
    resolved = {spec: {'params': p, 'groups': g} for spec, (p, g) in result.resolved.items()}
    (out_dir / 'resolved.yaml').write_text(yaml.safe_dump(resolved, sort_keys=False))
    verdict = verdict_line(result, metrics, problems, interrupted)
    (out_dir / 'summary.md').write_text('# DS test summary\n\n' +
                                        '\n'.join(f'- {line}' for line in lines + [verdict])
                                        + '\n')
    lines += [f'bag: {bag}', f'plot: {plot}', f'summary: {out_dir / "summary.md"}', verdict]
    return lines, result, problems


def recording_losses(result):
    """(frames the master published that are missing from the bag, frames the rig link lost
    before the bridge could publish them), from the master's end-of-test statistics.

    The run's exit status follows from them (the table in the README and docs/daq_protocol.md):
    a frame missing from the bag fails the run, on any clock; a frame lost on the rig link is
    counted and tolerated (the bridge's ``max_missed`` and watchdog bound how many)."""
    stats = result.statistics
    lost = int(stats['published']) - len(result.frames) if 'published' in stats else 0
    link = int(stats['samples']) - int(stats['published']) \
        if 'hardware_bridge' in result.resolved and 'published' in stats else 0
    return lost, link


def bag_and_out(path, out=None):
    """A run directory (with bag/) or a bag directory -> (bag, output directory): the run
    directory, or a bare bag's own directory (two bags in one folder do not overwrite each
    other's summaries)."""
    path = Path(path)
    bag = path / 'bag' if (path / 'bag').is_dir() else path
    return bag, Path(out) if out else path


def main(argv=None):
    p = argparse.ArgumentParser(prog='ds-report', description=__doc__.split('\n\n')[0])
    p.add_argument('path', type=Path, help='a run directory (with bag/) or a bag directory')
    p.add_argument('--wall-time', type=float, help='wall time of the run [s], for the '
                   'real-time factor')
    p.add_argument('--out', type=Path, help='output directory (default: the run directory, or '
                   "a bare bag's own directory)")
    p.add_argument('--interrupted', action='store_true', help='the run was interrupted (Ctrl-C): '
                   'the summary says so and judges nothing')
    args = p.parse_args(argv)
    bag, out = bag_and_out(args.path, args.out)
    try:
        lines, result, problems = report_run(bag, out, args.wall_time, args.interrupted)
    except (BagError, ParameterError, OSError) as exc:
        print(f'ds-report: error: {exc}', file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0 if result.status == 'finished' and not problems and not args.interrupted else 1


if __name__ == '__main__':
    sys.exit(main())
