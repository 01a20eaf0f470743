"""The in-process runner: a scenario's blocks in one Python loop, no ROS.

It is the reference the ROS graph must reproduce (same blocks, same order of operations per
sample), and the fast path for sweeps. Per sample k (DESIGN.md section 3, lockstep):

    frame(k)          = plant sensors at t_k (with a_g(k))
    u(k)              = DS controller (w(k) from frame(k), reference(k)), through the interlock
    u_v(k)            = hydraulic controller (u(k - d), frame(k)); d = plant_sim.io_latency,
                        0 by default (u = 0 before the first command)
    plant             integrates t_k -> t_k+1 with u_v(k) and a_g(k) held
"""
import numpy as np

from ds_controller.frame_inputs import FrameInputs
from ds_sim.params import ParameterError
from .build import build_ds_controller, build_plant
from .excitation import build_excitation
from .result import RunResult
from .scenario import NODE_PARAMS, load_scenario, resolve
from .testbed_file import build_hydraulic

__all__ = ['build_scenario', 'resolve_scenario', 'run_scenario']


def resolve_scenario(source):
    """Resolve every node's parameters of a scenario (a file, or its content as a mapping) and
    check they agree on fs."""
    raw = load_scenario(source)
    resolved = {node: resolve(node, raw[node]) for node in NODE_PARAMS}
    rates = {node: p['fs'] for node, (p, _) in resolved.items() if 'fs' in p}
    if len(set(rates.values())) > 1:
        raise ParameterError('fs', rates, 'the same sample rate in every node (set it in /**)')
    return resolved


def build_scenario(source, resolved=None):
    """Every block of a scenario, built as the nodes build them: the whole check of a scenario
    before anything runs (ParameterError names the first mistake). Returns (resolved, plant,
    hydraulic controller, DS controller, excitation, frame inputs)."""
    resolved = resolved or resolve_scenario(source)
    plant_p, plant_g = resolved['plant_sim']
    ds_p, ds_g = resolved['ds_controller']
    plant = build_plant(plant_p, plant_g)
    hydraulic = build_hydraulic(*resolved['hydraulic_controller'])
    ds = build_ds_controller(ds_p, ds_g, delay_samples=plant_p['io_latency'])
    excitation = build_excitation(*resolved['signal_generator'])
    inputs = FrameInputs(plant.channels, ds_p['measured_channel'], plant.piston_area)
    return resolved, plant, hydraulic, ds, excitation, inputs


def run_scenario(source, resolved=None, probe=None):
    """Run a scenario (a file, or its content as a mapping) in process; returns a
    `RunResult`. `probe(k, plant)`, if given, is called at each sample k with the plant in its
    state at t_k (the frame of k just read), to look at model state no channel records."""
    resolved, plant, hydraulic, ds, excitation, inputs = build_scenario(source, resolved)
    plant_p, _ = resolved['plant_sim']
    ds_p, _ = resolved['ds_controller']
    use_reference = ds_p['use_reference']
    d = plant_p['io_latency']                        # u(k) drives the hydraulic loop at k + d
    table, reference = excitation.table, excitation.reference
    n = len(excitation)
    frames = np.empty((n, len(plant.channels)))
    commands = np.zeros(n)
    frame = plant.reset(table[0])
    status, reason = 'finished', ''
    step_ds, step_hydraulic, step_plant = ds.step, hydraulic.step, plant.step
    ds_inputs, hydraulic_inputs = inputs.ds, inputs.hydraulic
    for k in range(n):
        frames[k] = frame
        if probe is not None:
            probe(k, plant)
        u = step_ds(*ds_inputs(frame, reference[k] if use_reference else 0.0))
        commands[k] = u
        if ds.interlock.tripped and u == 0.0:
            status, reason = 'tripped', ds.interlock.reason
            frames, commands = frames[:k + 1], commands[:k + 1]
            break
        uv = step_hydraulic(commands[k - d] if k >= d else 0.0, *hydraulic_inputs(frame))
        if k + 1 < n:
            frame = step_plant(uv, table[k], table[k + 1])
    trips = (('ds_controller', ds.interlock.reason),) if ds.interlock.tripped else ()
    if trips and status == 'finished':          # the record ended before the ramp did
        status, reason = 'tripped', ds.interlock.reason
    return RunResult(plant.channels, frames, commands, plant_p['fs'], status, reason, resolved,
                     trips=trips)


def main(argv=None):
    """``ds-run scenario.yaml``: run a scenario with the in-process runner (no ROS)."""
    import argparse
    import sys
    import time
    from pathlib import Path

    from .report import ds_metrics, plot_time_histories, summary_lines
    p = argparse.ArgumentParser(prog='ds-run', description='Run a scenario in process, '
                                'without ROS: the reference for the graph, and fast.')
    p.add_argument('scenario', type=Path)
    p.add_argument('--plot', type=Path, help='write a PNG of the time histories here')
    p.add_argument('--check', action='store_true', help='only check the scenario (every '
                   "node's parameters, the design, the signals) and print its plant, clock, "
                   "duration [s] and the rig's controller_location; exit 2 with the reason if "
                   'it is refused')
    args = p.parse_args(argv)
    if args.check:
        try:
            resolved, *_, excitation, _ = build_scenario(args.scenario)
        except (ParameterError, OSError) as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        plant_p = resolved['plant_sim'][0]
        print(plant_p['plant'], plant_p['clock'], f'{len(excitation) / excitation.fs:.6g}',
              resolved['hardware_bridge'][0]['controller_location'])
        return 0
    try:
        start = time.perf_counter()
        result = run_scenario(args.scenario)
        wall = time.perf_counter() - start
    except ParameterError as exc:
        print(f'ds-run: error: {exc}', file=sys.stderr)
        return 2
    metrics = ds_metrics(result)
    print(f'{args.scenario}: in-process, {wall:.3f} s wall, real-time factor '
          f'{metrics["duration_s"] / wall:.1f}')
    for line in summary_lines(result, metrics):
        print('  ' + line)
    if args.plot:
        plot_time_histories(result, metrics, args.plot, title=str(args.scenario))
        print(f'  plot: {args.plot}')
    return 0 if result.status == 'finished' else 1
