"""The one-process runner: every node of a scenario in one process and one EventsExecutor.

``ds-graph scenario.yaml [--bag DIR] [--analyze DIR]`` checks the whole scenario as ``ds-run
--check`` does (exit 2 with the reason, before any node starts), then runs the same nodes as the
shell script, with the same parameters file, but in one process (the fastest ROS path, and the one
the graph tests use). ``--analyze DIR`` adds the frf_analyzer node, an observer writing its files
into DIR (plant_sim waits for it to subscribe, ``with_analyzer``, as for the recorder); without
it the graph is the loop (and the recorder) alone.
"""
import argparse
import signal
import sys
from pathlib import Path

import rclpy
import yaml

from ds_sim.params import ParameterError
from .ros_common import NodeFailure, run_nodes, teardown, with_run_id
from ..runner import build_scenario
from ..scenario import read_parameters_file

__all__ = ['node_classes', 'run_graph', 'run_rig_graph', 'check_scenario', 'main']


def node_classes(with_recorder, with_analyzer=False, rig=False):
    """The node classes of a graph, in the order they are built: the observers (frf_analyzer,
    recorder) first, the master last; `rig`: the hardware bridge instead of plant_sim and
    the hydraulic controller."""
    from .ds_controller_node import DSControllerNode
    from .signal_generator_node import SignalGeneratorNode
    if rig:
        from .hardware_bridge_node import HardwareBridgeNode
        classes = [DSControllerNode, SignalGeneratorNode, HardwareBridgeNode]
    else:
        from .hydraulic_controller_node import HydraulicControllerNode
        from .plant_sim_node import PlantSimNode
        classes = [HydraulicControllerNode, DSControllerNode, SignalGeneratorNode, PlantSimNode]
    if with_recorder:
        from .recorder_node import RecorderNode
        classes.insert(0, RecorderNode)
    if with_analyzer:
        from .frf_analyzer_node import FRFAnalyzerNode
        classes.insert(0, FRFAnalyzerNode)
    return classes


def _arguments(scenario, recorded, bag, overrides, extra=()):
    """The ROS arguments of every node: the scenario as parameters file, then `extra`, the
    recorder's output, and `overrides` (with a run id, `with_run_id`), in that order."""
    args = ['--ros-args', '--params-file', str(scenario),
            '-p', f'with_recorder:={"true" if recorded else "false"}', *extra]
    if bag:
        args += ['-p', f'recorder:output:={bag}']
    for item in with_run_id(overrides):
        args += ['-p', item]
    return args


def _run(classes, args, timeout, exit_as=None, nodes=None):
    """Build `classes` in a context of their own and spin them to the end of the test;
    returns (the worst exit code, the nodes). Torn down here unless `exit_as` (then
    `run_nodes` ends the process itself, its teardown bounded by a watchdog)."""
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    nodes = [] if nodes is None else nodes
    try:
        for cls in classes:
            nodes.append(cls(context=context))
    except BaseException:
        teardown(nodes, context)
        raise
    try:
        code = run_nodes(nodes, timeout=timeout, context=context, exit_as=exit_as)
    finally:
        if not exit_as:
            teardown(nodes, context)
    return code, nodes


def run_graph(scenario, bag=None, overrides=(), timeout=None, external_recorder=False,
              analyzer=None, exit_as=None):
    """Run `scenario` through the ROS graph in this process; returns (exit code, nodes).

    `bag`: record into this directory (must not exist). `overrides`: extra ``name:=value``
    parameter assignments for every node (e.g. ``'clock:=wall'``). `external_recorder`: wait
    for a recorder running in another process. `analyzer`: run the frf_analyzer node too,
    writing into this directory (its other parameters from the scenario's ``frf_analyzer``
    section or `overrides`). `exit_as`: this process's name, for a teardown bounded by a
    watchdog (ds-graph; `ds_testbed.nodes.ros_common.run_nodes`).
    """
    extra = ['-p', f'frf_analyzer:output:={analyzer}', '-p', 'plant_sim:with_analyzer:=true'] \
        if analyzer else []
    args = _arguments(scenario, bool(bag) or external_recorder, bag, overrides, extra)
    return _run(node_classes(bool(bag), bool(analyzer)), args, timeout, exit_as)


def run_rig_graph(scenario, port, bag=None, overrides=(), timeout=None, nodes_out=None):
    """The rig graph (hardware_bridge, ds_controller, signal_generator, and the recorder with
    `bag`) in this process, against a target at 127.0.0.1:`port` (`daq_emulator.
    start_emulator`), every node on ``clock: wall``; returns the worst exit code. `nodes_out`
    (a list) receives the nodes."""
    extra = ['-p', 'clock:=wall', '-p', f'hardware_bridge:rig_port:={port}',
             '-p', f'hardware_bridge:rig_description:={scenario}']
    args = _arguments(scenario, bool(bag), bag, overrides, extra)
    return _run(node_classes(bool(bag), rig=True), args, timeout, nodes=nodes_out)[0]


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def check_scenario(path, overrides=()):
    """The whole check of ``ds-run --check`` (every node's parameters, fs agreement, the
    design, the signals) on the scenario with the ``NAME:=VALUE`` / ``NODE:NAME:=VALUE``
    overrides applied, before any node starts; raises ParameterError."""
    data = read_parameters_file(path)
    for item in overrides:
        name, sep, value = item.partition(':=')
        node, _, param = name.rpartition(':')
        if not sep or not param:
            raise ParameterError('-p', item, 'NAME:=VALUE or NODE:NAME:=VALUE')
        section = data.setdefault(node or '/**', {'ros__parameters': {}})
        section['ros__parameters'] = dict(section.get('ros__parameters') or {},
                                          **{param: yaml.safe_load(value)})
    build_scenario(data)


def main(argv=None):
    p = argparse.ArgumentParser(prog='ds-graph', description=__doc__.split('\n\n')[0])
    p.add_argument('scenario', type=Path)
    p.add_argument('--bag', type=Path, help='record a bag into this (new) directory')
    p.add_argument('--analyze', type=Path, metavar='DIR', help='run the frf_analyzer node too, '
                   'writing live_frf.csv/.png/.md into DIR')
    p.add_argument('-p', dest='overrides', action='append', default=[],
                   metavar='NAME:=VALUE', help='parameter for every node')
    p.add_argument('--no-summary', dest='summary', action='store_false',
                   help="with --bag: skip ds-report's summary (printed, and written into the "
                   'bag directory, by default)')
    args = p.parse_args(argv)
    try:
        check_scenario(args.scenario, args.overrides)
    except ParameterError as exc:
        print(f'ds-graph: error: {exc}', file=sys.stderr)
        return 2
    # a private rclpy context installs no SIGTERM handler: make SIGTERM end the run like
    # Ctrl-C, so the nodes stop and the bag is closed
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        code, _ = run_graph(args.scenario, args.bag, args.overrides, analyzer=args.analyze,
                            exit_as='ds-graph')
    except NodeFailure as exc:
        print(f'ds-graph: error: {exc}', file=sys.stderr)
        return 2
    if args.bag and args.summary:
        _print_summary(args.bag)
    return code


def _print_summary(bag):
    """ds-report's summary of the recorded test (its files in the bag directory)."""
    from ..bag import BagError
    from ..report_tool import report_run
    try:
        lines, _, _ = report_run(bag, bag)
    except BagError as exc:
        print(f'ds-graph: no summary: {exc}', file=sys.stderr)
        return
    for line in lines:
        print(line)


if __name__ == '__main__':
    sys.exit(main())
