"""The node graph in one process (EventsExecutor): same numbers as the in-process runner,
deterministic, refusals, interlock."""
import contextlib
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from ds_testbed.nodes.graph import main as graph_main, run_graph
from ds_testbed.bag import bag_summary, check_bag, read_bag
from ds_testbed.report import ds_metrics
from ds_testbed.nodes.ros_common import NodeFailure
from ds_testbed.runner import run_scenario
from helpers import CONFIG, MISTAKES, mistaken_scenario, scenario_file



def read_bag_or_status(bag):
    """The master's end-of-test message (a bag without frames has no RunResult)."""
    from ds_testbed.bag import typestore
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        return ' '.join(s.message for _, _, raw in reader.messages(conns)
                        for s in typestore().deserialize_cdr(raw, 'diagnostic_msgs/msg/'
                                                             'DiagnosticArray').status)


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_graph_equals_in_process_runner(short_default, short_default_runs):
    ref = run_scenario(short_default)
    got = read_bag(short_default_runs.bag)
    assert got.status == 'finished'
    assert got.channels == ref.channels
    assert got.frames.shape == ref.frames.shape
    scale = np.max(np.abs(ref.frames), axis=0)
    assert np.all(np.max(np.abs(got.frames - ref.frames), axis=0) <= 1e-12 * scale)
    np.testing.assert_allclose(got.program_command, ref.program_command, rtol=0,
                               atol=1e-12 * np.max(np.abs(ref.program_command)))


@pytest.mark.slow
@pytest.mark.ros
def test_a_link_of_two_samples_in_the_graph_equals_the_runner_and_is_designed_for(tmp_path):
    """plant_sim.io_latency = 2: the hydraulic controller drives frame k with the command of
    frame k - 2 (0 V before), in the graph as in the runner, sample for sample; the DS
    controller designs for the link's latency it is given (the discrete design compensates
    it: its force NRMSE stays within 1.5x of the synchronous loop's, where tf, designed for
    no delay, loses several times that)."""
    path = scenario_file(tmp_path, plant_sim={'io_latency': 2},
                     ds_controller={'controller': 'discrete', 'design_loop': 'sampled'},
                     signal_generator={'table.post_roll': 0.5, 'table.pre_roll': 0.25})
    bag = tmp_path / 'bag'
    code, nodes = run_graph(path, bag=bag, timeout=300)
    assert code == 0
    ref = run_scenario(path)
    got = read_bag(bag)
    scale = np.max(np.abs(ref.frames), axis=0)
    assert np.all(np.max(np.abs(got.frames - ref.frames), axis=0) <= 1e-12 * scale)
    ds = next(n for n in nodes if type(n).__name__ == 'DSControllerNode')
    assert ds.link['latency_samples'] == 2 and 'I/O delay 2 sample(s)' in ds.block.design.case
    assert got.node_statistics['hydraulic_controller']['io_latency'] == '2'
    data = yaml.safe_load(path.read_text())
    nrmse = {}
    for d, controller in ((0, 'discrete'), (2, 'discrete'), (2, 'tf')):
        data['plant_sim']['ros__parameters']['io_latency'] = d
        data['ds_controller']['ros__parameters']['controller'] = controller
        nrmse[d, controller] = ds_metrics(run_scenario(data))['force_nrmse']
    assert nrmse[2, 'discrete'] < 1.5 * nrmse[0, 'discrete'] < nrmse[2, 'tf'] / 3


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_ds_report_on_a_bare_bag_writes_inside_it(short_default_runs, tmp_path):
    """Two bags in one folder: each one's summary goes into its own directory."""
    import shutil
    from ds_testbed.report_tool import main as report
    for name in ('a', 'b'):
        shutil.copytree(short_default_runs.bag, tmp_path / name)
        assert report([str(tmp_path / name)]) == 0
        for output in ('summary.md', 'plot.png', 'resolved.yaml'):
            assert (tmp_path / name / output).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a', 'b']
    assert read_bag(tmp_path / 'a').status == 'finished'        # still a readable bag


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_ds_graph_prints_the_summary_and_writes_it_into_its_bag(short_default_runs):
    """ds-graph --bag ends with ds-report's summary, on stdout and in the bag directory, and
    its last line is the verdict."""
    out, bag = short_default_runs.cli, short_default_runs.cli_bag
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert 'status: finished (test finished)' in lines
    assert any(line.startswith('AMD force vs VS force from the measured w: NRMSE')
               for line in lines)
    assert lines[-2] == f"summary: {bag / 'summary.md'}"
    assert lines[-1].startswith('verdict: the AMD imitated the VS: force NRMSE ')
    assert 'AMD force vs VS force' in (bag / 'summary.md').read_text()
    assert read_bag(bag).status == 'finished'


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_lockstep_is_deterministic(short_default_runs):
    """Two runs of one scenario, in this process with the frf_analyzer and by ds-graph without
    it, record the same frames and commands."""
    a, b = (read_bag(bag) for bag in (short_default_runs.bag, short_default_runs.cli_bag))
    assert np.array_equal(a.frames, b.frames)
    assert np.array_equal(a.program_command, b.program_command)


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_bag_has_every_topic_one_frame_per_sample_and_the_config(short_default_runs):
    bag = short_default_runs.bag
    summary = bag_summary(bag)
    for topic in ('/testbed/sensors', '/testbed/program_command', '/testbed/valve_command',
                  '/testbed/excitation', '/testbed/config', '/diagnostics', '/clock'):
        assert summary.get(topic, {}).get('count', 0) > 0, topic
    assert check_bag(bag) == []
    result = read_bag(bag)
    assert set(result.resolved) >= {'plant_sim', 'hydraulic_controller', 'ds_controller',
                                    'signal_generator'}
    assert result.resolved['ds_controller'][1]['vs']['f_hz'] == 5.0


@pytest.mark.ros
@pytest.mark.parametrize('node,params,name', [
    ('plant_sim', {'plant': 'tower'}, 'plant'),
    ('plant_sim', {'ps.mass': -10.0}, 'mass'),
    ('ds_controller', {'vs.f_hz': -5.0}, 'f_hz'),
    ('ds_controller', {'fast_pole_hz': 10.0}, 'fast_pole_hz'),
    ('signal_generator', {'table.type': 'none'}, 'table.type'),
    ('hydraulic_controller', {'hydraulic.ke_knob': 12.0}, 'ke_knob'),
])
def test_bad_parameters_are_refused_at_configure_time(tmp_path, node, params, name):
    path = scenario_file(tmp_path, **{node: params})
    with pytest.raises(NodeFailure, match=name):
        run_graph(path, timeout=60)


@pytest.mark.ros
def test_sample_rates_that_disagree_are_refused_before_the_first_frame(tmp_path):
    path = scenario_file(tmp_path, plant_sim={'fs': 2048.0})
    bag = tmp_path / 'bag'
    code, nodes = run_graph(path, bag=bag, timeout=60)
    assert code != 0
    result = read_bag_or_status(bag)
    assert "'fs' disagrees" in result


@pytest.mark.parametrize('mistake', MISTAKES)
def test_ds_graph_checks_the_whole_scenario_before_any_node_starts(tmp_path, capsys, mistake,
                                                                   monkeypatch):
    """ds-graph refuses as ds-run --check does: exit 2, the reason as the last line, and no
    rclpy context is made (every node needs one)."""
    monkeypatch.setattr('ds_testbed.nodes.graph.rclpy.init',
                        lambda *a, **k: pytest.fail('rclpy was initialised'))
    path = mistaken_scenario(tmp_path, mistake)
    assert graph_main([str(path)]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1].startswith('ds-graph: ' + MISTAKES[mistake][3]), err
    assert 'Traceback' not in err
    assert graph_main([str(path), '-p', 'no_separator']) == 2


@pytest.mark.ros
def test_interlock_trip_ramps_latches_reports_and_fails(tmp_path):
    """A stroke limit below what the test needs: the command ramps to zero (no step), stays
    there, the trip is reported, and the test ends non-zero with a readable bag."""
    path = scenario_file(tmp_path, ds_controller={'limit.stroke': 0.01, 'limit.ramp_time': 0.25})
    bag = tmp_path / 'bag'
    code, _ = run_graph(path, bag=bag, timeout=300)
    assert code != 0
    result = read_bag(bag)
    assert result.status == 'failed' and 'stroke' in result.reason
    trip = int(re.search(r'at sample (\d+)', result.reason).group(1))
    u = result.program_command
    assert np.all(np.abs(u[~np.isnan(u)]) <= 0.01)
    ramp = u[trip - 1:]
    ramp = ramp[~np.isnan(ramp)]
    assert ramp[-1] == 0.0 and len(ramp) >= 0.25 * 1024 * abs(ramp[0]) / 0.01 - 1
    step = abs(ramp[0]) / (0.25 * 1024)
    assert np.all(np.abs(np.diff(ramp)) <= step * (1 + 1e-9))          # a ramp, not a step
    assert np.all(np.diff(np.abs(ramp)) <= 0.0)                          # towards zero


def test_a_limit_beyond_the_rating_is_refused_unless_bench_mode(tmp_path):
    """No scenario switches the interlock off: each limit.* beyond the testbed's rating (the
    stroke x_m, A_p P_S, 2 m/s, a 5 s ramp) is refused by name with the rating, in process and
    by ds-graph before a node starts (exit 2); bench_mode lifts it, and says so."""
    from ds_sim.params import ParameterError
    from ds_testbed.report import ds_metrics, warning_lines
    rated = {'limit.stroke': 0.0762 + 1e-6, 'limit.force': 28023.9, 'limit.rate': 2.01,
             'limit.ramp_time': 1.0e9}
    for name, value in rated.items():
        path = scenario_file(tmp_path, ds_controller={name: value})
        with pytest.raises(ParameterError, match=f"'{re.escape(name)}' = .* allowed in "
                                                 r"\(0, [0-9.]+\]"):
            run_scenario(path)
        assert graph_main([str(path)]) == 2
    path = scenario_file(tmp_path, ds_controller={'limit.force': 1e9, 'bench_mode': True},
                     signal_generator={'table.post_roll': 0.5, 'table.pre_roll': 0.25})
    result = run_scenario(path)
    assert result.status == 'finished'
    assert warning_lines(ds_metrics(result))[0].startswith('WARNING: bench mode (ds_controller)')


@pytest.mark.slow
@pytest.mark.ros
def test_a_trip_whose_ramp_outlasts_the_test_still_fails_it(tmp_path):
    """The force limit at 5 kN (the test needs about 15 kN) and, in bench mode, a ramp of
    100 s, longer than the test: the record ends during the ramp. The run is not a pass: the
    graph exits non-zero, the bag names the trip, ds-report exits 1 with it, and the in-process
    runner says 'tripped' (before: exit 0 and 'status: finished', the command held)."""
    from ds_testbed.report_tool import main as report
    path = scenario_file(tmp_path, ds_controller={'limit.force': 5000.0, 'limit.ramp_time': 100.0,
                                              'bench_mode': True},
                     signal_generator={'table.post_roll': 0.5, 'table.pre_roll': 0.25})
    assert run_scenario(path).status == 'tripped'
    bag = tmp_path / 'bag'
    code, _ = run_graph(path, bag=bag, timeout=300)
    assert code == 1
    result = read_bag(bag)
    assert [node for node, _ in result.trips] == ['ds_controller']
    assert 'AMD force' in result.trips[0][1]
    assert report([str(bag), '--out', str(tmp_path / 'report')]) == 1
    summary = (tmp_path / 'report' / 'summary.md').read_text()
    assert 'interlock of ds_controller tripped: AMD force' in summary


@pytest.mark.slow
@pytest.mark.ros
def test_wall_clock_run_reports_latency_and_misses(tmp_path):
    """clock: wall: the plant ticks on its own; every tick is a frame, late commands are held
    and counted, and the latency statistics reach the bag (values are not asserted). Misses
    and the force and rate limits lifted: on a loaded machine held commands can push the DS
    loop past 24.5 kN (24.6 kN once in a clean-clone CI) and 2 m/s (2.08 m/s in the suite over
    5 workers), which is not what this test is about (bench mode). At 256 Hz:
    on a slow machine (2026-12-17: 1.05x real time for this graph in lockstep at 1024 Hz) the
    one-process graph missed 2272 of 2465 ticks at 1024 Hz and tripped the stroke limit; this
    test checks the wall-clock plumbing, the rate the machine sustains is the benchmark's."""
    path = scenario_file(tmp_path, base='ds_realtime.yaml', plant_sim={'max_missed': 100000},
                     ds_controller={'limit.force': 1.0e9, 'limit.rate': 1.0e3,
                                    'bench_mode': True},
                     signal_generator={'table.periods': 1, 'table.period_samples': 1024},
                     **{'/**': {'fs': 256.0}})
    bag = tmp_path / 'bag'
    code, _ = run_graph(path, bag=bag, timeout=120)
    assert code == 0
    result = read_bag(bag)
    assert result.status == 'finished'
    assert check_bag(bag) == [] or all('program_command' in p or 'valve_command' in p
                                       for p in check_bag(bag))
    stats = result.statistics
    assert int(stats['answered']) + int(stats['missed']) >= len(result.frames) - 2
    assert int(stats['latency_p50_us']) <= int(stats['latency_p99_us']) <= \
        int(stats['latency_max_us'])


@pytest.mark.slow
@pytest.mark.ros
def test_analyze_characterisation_bag_matches_eq_3_14(tmp_path):
    """ds-analyze on a recorded characterisation test: u -> LVDT, dP, acceleration agree with
    the linear model (ZOH) within what the 1024 Hz sampling of the hydraulic loop costs."""
    from ds_testbed.analyze import analyze
    path = scenario_file(tmp_path, base='amd_characterisation.yaml',
                     signal_generator={'reference.periods': 3})
    bag = tmp_path / 'bag'
    code, _ = run_graph(path, bag=bag, timeout=120)
    assert code == 0
    lines = analyze(bag, tmp_path)
    assert len([x for x in lines if x.startswith('u -> ')]) == 3
    import csv
    with open(tmp_path / 'frf.csv', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    for row in rows:
        ratio = float(row['measured_mag']) / float(row['target_mag'])
        assert abs(20 * np.log10(ratio)) < 0.5
        dphi = (float(row['measured_phase_deg']) - float(row['target_phase_deg']) + 180) % 360
        assert abs(dphi - 180) < 2.0
    # |H| in the outputs' unit per metre of program command
    assert {row['case'].split(' (')[0]: row['mag_unit'] for row in rows} == {
        'u -> lvdt': '-', 'u -> delta_p': 'Pa/m', 'u -> amd_accel': '(m/s^2)/m'}
    assert (tmp_path / 'frf.png').is_file() and (tmp_path / 'analysis.md').is_file()


def test_analyze_refuses_a_foreign_directory_with_a_message(tmp_path, capsys):
    from ds_testbed.analyze import main
    (tmp_path / 'notes.txt').write_text('not a bag')
    assert main([str(tmp_path)]) == 2
    assert 'ds-analyze: error:' in capsys.readouterr().err


@contextlib.contextmanager
def _intruder(msg_type, topic, qos, message, after=0.5):
    """A node of no run on the domain, spinning in a thread: once the test's sample time on
    /clock has passed `after` s it publishes `message` on `topic` every 50 ms (a second
    graph, a careless script or a forger). It follows /clock, not the frames: in the test
    process beside a graph at 2x real time, a subscription to every frame fell behind and the
    intruder published only after the test had ended."""
    import threading
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from ds_testbed.nodes.ros_common import CLOCK
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('intruder', context=context)
    latest = [0.0]
    node.create_subscription(Clock, CLOCK, lambda msg: latest.__setitem__(
        0, msg.clock.sec + 1e-9 * msg.clock.nanosec), qos_profile_sensor_data)
    pub = node.create_publisher(msg_type, topic, qos)
    node.create_timer(0.05, lambda: latest[0] > after and pub.publish(message))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        yield node
    finally:
        executor.shutdown(timeout_sec=5)
        node.destroy_node()
        rclpy.shutdown(context=context)
        spinner.join(timeout=10)


@pytest.mark.ros
def test_a_foreign_end_of_test_status_fails_the_test_as_cross_talk(short_default, tmp_path):
    """A process on the domain publishes the master's 'finished' status without the run's id,
    once the test streams (before: the test ended at that moment as 'finished', exit 0, and
    the report said "one frame per sample, no gaps"). Now the test fails naming cross-talk,
    and the bag keeps the forged status as it came but takes its end from this run's master."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rosbags.rosbag2 import Reader
    from ds_testbed.bag import typestore
    from ds_testbed.nodes.ros_common import DIAGNOSTICS, DIAGNOSTICS_QOS
    forged = DiagnosticArray(status=[DiagnosticStatus(
        name='plant_sim', message='test finished',
        values=[KeyValue(key='test_state', value='finished')])])
    bag = tmp_path / 'bag'
    with _intruder(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS, forged):
        code, _ = run_graph(short_default, bag=bag, timeout=300)
    assert code == 1
    result = read_bag(bag)
    assert result.status == 'failed' and 'cross-talk' in result.reason, result.reason
    assert "'finished' status of another run" in result.reason
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == DIAGNOSTICS]
        names = [(s.name, {kv.key: kv.value for kv in s.values}) for _, _, raw in
                 reader.messages(conns) for s in typestore().deserialize_cdr(
                     raw, 'diagnostic_msgs/msg/DiagnosticArray').status]
    assert ('plant_sim', {'test_state': 'finished'}) in names          # recorded as it came


@pytest.mark.ros
@pytest.mark.parametrize('clock', ['lockstep', 'wall'])
def test_a_command_of_another_run_fails_the_test_as_cross_talk(short_default, tmp_path, clock):
    """A process publishes program commands of 20 mm without the run's id (before: on the
    wall clock such a command drove the AMD, the genuine ones dropped as stale). The
    hydraulic controller drops it and fails the test naming cross-talk on the command topic;
    the bag has the forged commands as they came, and its program command is the run's. (The
    wall clock at 256 Hz with misses and the interlock's limits lifted, for this slow machine:
    held commands on a loaded machine tripped the stroke limit at sample 356 of a clean-clone
    CI run, before the intruder's start at 0.5 s; here it starts at 0.2 s.)"""
    from sensor_msgs.msg import JointState
    from ds_testbed.nodes.ros_common import LOOP_QOS, PROGRAM_COMMAND
    scenario = short_default if clock == 'lockstep' else scenario_file(
        tmp_path, base='ds_realtime.yaml', plant_sim={'max_missed': 100000},
        ds_controller={'limit.force': 1.0e9, 'limit.stroke': 1.0e3, 'limit.rate': 1.0e3,
                       'bench_mode': True},
        signal_generator={'table.periods': 4, 'table.period_samples': 1024},
        **{'/**': {'fs': 256.0}})
    forged = JointState(name=['amd'], position=[0.02])
    bag = tmp_path / 'bag'
    with _intruder(JointState, PROGRAM_COMMAND, LOOP_QOS, forged,
                   after=0.5 if clock == 'lockstep' else 0.2):
        code, _ = run_graph(scenario, bag=bag, timeout=300)
    assert code == 1
    result = read_bag(bag)
    assert result.status == 'failed' and "cross-talk: a message of another run on " \
        f"{PROGRAM_COMMAND} (run id '', this run's: 'ds-" in result.reason, result.reason
    assert bag_summary(bag)[PROGRAM_COMMAND]['count'] > np.sum(~np.isnan(result.program_command))
    assert not np.any(result.program_command == 0.02)


@pytest.mark.ros
def test_a_foreign_recorder_config_first_leaves_the_bag_this_runs(short_default, tmp_path):
    """Another graph's recorder config (transient local) on the domain before this run starts:
    the test fails as cross-talk before its first frame, and the bag's first config is still
    this recorder's own, which names the bag's run for `read_bag` (before: the first recorder
    config to arrive named it, and one of two graphs on a domain read back as the other's:
    'no end-of-test status of the master')."""
    from rosbags.rosbag2 import Reader
    from std_msgs.msg import String
    from ds_testbed.bag import typestore
    from ds_testbed.nodes.ros_common import CONFIG, CONFIG_QOS
    foreign = String(data=yaml.safe_dump({
        'node': 'recorder', 'spec': 'recorder', 'bag': '/elsewhere/bag',
        'params': {'run_id': 'ds-0123456789abcdef', 'output': '/elsewhere/bag'}}))
    bag = tmp_path / 'bag'
    with _intruder(String, CONFIG, CONFIG_QOS, foreign, after=-1.0):
        code, _ = run_graph(short_default, bag=bag, timeout=300)
    assert code == 1
    assert 'cross-talk' in read_bag_or_status(bag)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == CONFIG]
        bodies = [yaml.safe_load(typestore().deserialize_cdr(raw, 'std_msgs/msg/String').data)
                  for _, _, raw in reader.messages(conns)]
    assert bodies[0]['spec'] == 'recorder' and bodies[0]['params']['output'] == str(bag)
    assert any(body['params']['run_id'] == 'ds-0123456789abcdef' for body in bodies)
    assert sum(body['spec'] == 'recorder' and body['params']['output'] == str(bag)
               for body in bodies) == 1                       # its own, once


@pytest.mark.ros
def test_a_second_master_in_the_run_fails_the_test_as_cross_talk(short_default, tmp_path):
    """A status named after the other master ('hardware_bridge') with this run's own id: one
    sample clock per test, so the test fails naming two masters."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from ds_testbed.nodes.ros_common import DIAGNOSTICS, DIAGNOSTICS_QOS, new_run_id
    run_id = new_run_id()
    second = DiagnosticArray(status=[DiagnosticStatus(
        name='hardware_bridge', message='running',
        values=[KeyValue(key='test_state', value='running'), KeyValue(key='run_id',
                                                                        value=run_id)])])
    bag = tmp_path / 'bag'
    with _intruder(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS, second):
        code, _ = run_graph(short_default, bag=bag, overrides=(f'run_id:={run_id}',),
                            timeout=300)
    assert code == 1
    result = read_bag(bag)
    assert result.status == 'failed' and "cross-talk: two masters in this run, 'plant_sim' " \
        "and 'hardware_bridge'" in result.reason, result.reason


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_two_graphs_on_one_domain_fail_each_other_as_cross_talk(tmp_path):
    """Two runs of a 30 s sine forced onto one ROS domain (a second user who set
    ROS_DOMAIN_ID by hand): each sees the other's messages and fails naming cross-talk
    (before: each broke the other with "sensor frame ... out of order" or "excitation stream
    has a gap"); each bag reads back, with its own run's frames only."""
    import subprocess
    import sys
    from helpers import start
    from ds_testbed.bag import BagError
    from ds_testbed.topics import SENSORS
    data = yaml.safe_load((CONFIG / 'ds_default.yaml').read_text())
    data['signal_generator']['ros__parameters'] = {
        'table.type': 'sine', 'table.frequency': 3.0, 'table.amplitude': 1.0,
        'table.duration': 30.0, 'table.fade_in': 1.0}
    path = tmp_path / 'sine.yaml'
    path.write_text(yaml.safe_dump(data))
    bags = [tmp_path / 'bag_a', tmp_path / 'bag_b']
    graph = Path(sys.executable).parent / 'ds-graph'
    with start([graph, path, '--bag', bags[1]], stdout=subprocess.PIPE,
               stderr=subprocess.PIPE, text=True) as other:
        code, _ = run_graph(path, bag=bags[0], timeout=300)
        _, err = other.communicate(timeout=300)
    assert code == 1 and other.returncode == 1, err
    for bag in bags:          # the later run can stop before its first frame: no RunResult
        try:
            result = read_bag(bag)
        except BagError:
            assert 'cross-talk' in read_bag_or_status(bag)
            continue
        assert result.status == 'failed' and 'cross-talk' in result.reason, result.reason
        assert result.resolved['recorder'][0]['output'] == str(bag)      # its own run
        assert len(result.frames) <= bag_summary(bag)[SENSORS]['count']
