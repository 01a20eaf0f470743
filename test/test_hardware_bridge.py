"""hardware_bridge against the DAQ emulator (a separate process on 127.0.0.1, ephemeral port):
the rig run, the lifecycle services, refusals at configure, and one test per injected fault.

Timing is not asserted: the tests tolerate any number of late commands (``max_missed`` huge,
the bridge's rate limit relaxed, ``frame_timeout`` 2 s unless the watchdog is tested), so a
loaded machine does not fail them; fault tests drive the AMD open loop (rig_open_loop.yaml: no
feedback through the link to destabilise), inject faults large enough to be unambiguous and
check the counters against what the emulator says it did."""
import dataclasses
import re
import threading
import time

import numpy as np
import pytest

from ds_testbed.bag import check_bag, read_bag, read_stamps
from ds_testbed.daq_emulator import run_rig_in_process, start_emulator
from ds_testbed.daq_protocol import COMMAND_CALIBRATION
from ds_testbed.nodes.graph import run_rig_graph
from ds_testbed.report import ds_metrics
from ds_testbed.report_tool import ramp_claim_problems
from ds_testbed.timing import clock_drift_ppm, latency_tail
from ds_testbed.topics import APPLIED_COMMAND

from helpers import ds_test, exit_codes, scenario_file

FS = 1024
# a loaded machine stalls this process for up to ~0.1 s: the rig holds the command, misses
# pile up, and the next command jumps (a rate the interlock would rightly refuse): bench mode
LIFTED = ('hardware_bridge:max_missed:=100000000', 'hardware_bridge:limit.rate:=1000.0',
          'hardware_bridge:bench_mode:=true')
SLOW_LINK = ('hardware_bridge:frame_timeout:=2.0',)     # the link's watchdog at 2 s, not 0.5
TOLERANT = LIFTED + SLOW_LINK


def _open_loop(directory, name='open_loop.yaml', **sections):
    """config/rig_open_loop.yaml (the AMD driven open loop by a 5 mm reference sine, the
    table shaking a sine, 4 s) with `sections` merged in."""
    return scenario_file(directory, base='rig_open_loop.yaml', name=name, **sections)


@pytest.fixture(scope='module')
def sine(tmp_path_factory):
    """The link-test scenario: no feedback through the link, so late commands on a loaded
    machine hold the command and cannot destabilise anything."""
    return _open_loop(tmp_path_factory.mktemp('rig'))


@pytest.fixture(scope='module')
def sine_on_target(tmp_path_factory):
    """The link test with the reference played by the target (its filter of no states): for
    the tests of the trips, whose ramp starts from the command the rig held, which from the
    graph on a loaded machine can be zero (every command too late)."""
    return _open_loop(tmp_path_factory.mktemp('rig'), name='on_target.yaml',
                      hardware_bridge={'controller_location': 'target'})


def rig_run(scenario, tmp_path, *faults, overrides=TOLERANT, timeout=180):
    """Emulator with `faults` + the rig graph with a recorder; (exit code, bag result, bridge
    node, emulator record, emulator stdout)."""
    record = tmp_path / 'emulator.npz'
    bag = tmp_path / 'bag'
    proc, port = start_emulator(scenario, *faults, record=record)
    nodes = []
    try:
        code = run_rig_graph(scenario, port, bag=bag, overrides=overrides, timeout=timeout,
                             nodes_out=nodes)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    bridge = nodes[-1]                              # run_rig_graph starts it last
    emulator = dict(np.load(record)) if record.exists() else {}
    return code, read_bag(bag), bridge, emulator, out, bag


def assert_every_published_frame_once(result, bag):
    """The bag has every frame the bridge published, each once, on the sample grid, and each
    command at most once (late ones are skipped on the wall clock: misses, counted). Frames
    the link lost are counted by the bridge and tolerated (the exit-status table of the
    README): on a loaded machine a few go missing even without an injected fault (1-9 in a row
    were seen with three graphs running on this 2-core machine), so gaps are not asserted
    here, only in the tests of the faults that make them."""
    assert check_bag(bag, command_gaps=False, frame_gaps=False) == []   # as ds-report's rig
    assert len(result.frames) == int(result.statistics['published'])


def _applied_commands(bag):
    """The /testbed/applied_command values of a bag [m], in bag order."""
    from rosbags.rosbag2 import Reader
    from ds_testbed.bag import typestore
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == APPLIED_COMMAND]
        return np.array([typestore().deserialize_cdr(raw, c.msgtype).position[0]
                         for c, _, raw in reader.messages(conns)])


def _stats(result):
    return {k: int(v) for k, v in result.statistics.items() if v.lstrip('-').isdigit()}


def assert_ramp_to_zero(emulator, ramp_time=0.5):
    """The commands the rig applied after the STOP of a trip: from the command it held to
    zero in equal steps over the ramp time (the target's own ramp, on its tick: never a step,
    whatever the graph's timing)."""
    start = int(emulator['ramp_from'])
    assert start > 0
    ramp = np.abs(emulator['applied_volts'][start - 1:])
    assert ramp[0] > 1e-3 and ramp[-1] == 0.0           # something was moving, and stopped
    steps = -np.diff(ramp)
    assert np.all(steps >= 0.0) and np.max(steps) <= ramp[0] / (ramp_time * FS) * (1 + 1e-9)
    assert len(steps) >= ramp_time * FS


def _target(path, **sections):
    """`path`'s scenario with the DS filter on the rig's target."""
    return scenario_file(path.parent, base=path, name='target_' + path.name,
                     hardware_bridge={'controller_location': 'target'}, **sections)


# -- the rig run (acceptance 1) ----------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_rig_run_with_the_filter_on_the_target_is_the_in_process_rig(tmp_path):
    """The default DS scenario (shortened, 0.5 g) through bridge + emulator with the DS filter
    on the target: it finishes with no tick missing its command (by construction); the bag has
    every frame and is read like a sim bag; the target applied, bit for bit, the command of
    the DS controller's shadow through the ramp-in; and the recorded frames are those of the
    in-process rig reference (`run_rig_in_process`, latency 0, no ROS, no wall clock): the
    graph's timing changes nothing."""
    path = _target(scenario_file(tmp_path, signal_generator={'table.post_roll': 0.5,
                                                         'table.pre_roll': 0.25,
                                                         'table.amplitude': 4.903}))
    code, rig, bridge, emulator, out, bag = rig_run(path, tmp_path, overrides=SLOW_LINK)
    assert code == 0 and rig.status == 'finished', rig.reason
    assert_every_published_frame_once(rig, bag)
    assert {'plant_sim', 'hydraulic_controller', 'hardware_bridge'} <= set(rig.resolved)
    metrics = ds_metrics(rig)                       # read like a sim bag
    assert metrics['samples'] == len(rig.frames) and 'force_nrmse' in metrics
    applied_index, applied = emulator['applied_index'], emulator['applied_volts']
    n = len(applied)
    np.testing.assert_array_equal(applied_index, np.arange(n))     # every tick its own
    assert ' 0 held' in out
    # frames lost on the link (a starved bridge on a loaded machine) are not in the bag, and
    # the DS controller's shadow of the frames after a gap is not compared: the rest is exact
    samples = np.rint(read_stamps(bag) * (FS / 1e9)).astype(int)
    shadow = rig.program_command
    answered = np.isfinite(shadow)
    gain = np.minimum(1.0, samples / (0.25 * FS))                  # the ramp-in
    s = _stats(rig)
    assert s['shadow_checked'] > 0 and float(rig.statistics['shadow_max_diff_v']) == 0.0
    if s['shadow_unchecked'] == 0 and s['skipped'] == 0:
        assert s['shadow_checked'] == n
        np.testing.assert_array_equal(applied[samples][answered],
                                      (gain * shadow / COMMAND_CALIBRATION)[answered])
    ideal = run_rig_in_process(path, latency=0, ramp_in=0.25 * FS)
    assert ideal.status == 'finished' and len(ideal.frames) == n
    scale = np.max(np.abs(ideal.frames), axis=0)
    assert np.all(np.max(np.abs(rig.frames - ideal.frames[samples]), axis=0) <= 1e-12 * scale)


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_rig_run_from_the_graph_is_the_rig_model_under_the_commands_it_applied(sine, tmp_path):
    """The DS filter in the graph (io_latency 2; the link-test scenario: late commands only
    hold the command): what the rig applied at tick k is the command answering frame k - 2
    where it came in time (the rest are counted as held, not asserted: timing), and the
    recorded frames are the rig model driven by what it applied."""
    from ds_testbed.daq_emulator import RigModel
    from ds_testbed.runner import resolve_scenario
    code, rig, bridge, emulator, _, bag = rig_run(sine, tmp_path)
    assert code == 0 and rig.status == 'finished'
    assert_every_published_frame_once(rig, bag)
    assert int(rig.statistics['io_latency']) == 2
    applied_index, applied = emulator['applied_index'], emulator['applied_volts']
    samples = np.rint(read_stamps(bag) * (FS / 1e9)).astype(int)   # the frames published
    assert len(samples) == len(rig.frames) and samples[-1] < len(applied)
    ok = applied_index[2:] == np.arange(len(applied) - 2)      # the answer to frame k - 2
    k = np.arange(len(applied) - 2)[ok]
    gain = np.minimum(1.0, k / (0.25 * FS))                     # the ramp-in
    command = dict(zip(samples, rig.program_command))
    sent = np.array([command.get(j, np.nan) for j in k])        # NaN: frame lost on the link
    answered = np.isfinite(sent)
    np.testing.assert_allclose(applied[2:][ok][answered], gain[answered] * sent[answered] /
                               COMMAND_CALIBRATION, rtol=1e-12, atol=1e-15)
    model = RigModel(resolve_scenario(sine), substeps=8)
    frames = [model.reset().copy()]
    for volts in applied[:-1]:                  # applied from tick k to k+1
        frames.append(model.step(volts * COMMAND_CALIBRATION).copy())
    frames = np.array(frames)[samples]
    scale = np.max(np.abs(frames), axis=0)
    assert np.all(np.max(np.abs(rig.frames - frames), axis=0) <= 1e-12 * scale)


# -- lifecycle ---------------------------------------------------------------------------------
def _call(client, request, timeout=30.0):
    """A service call from the test thread while an executor spins in another."""
    assert client.wait_for_service(timeout_sec=timeout), client.srv_name
    future = client.call_async(request)
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        time.sleep(0.01)
    assert future.done(), client.srv_name
    return future.result()


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_lifecycle_services_configure_activate_deactivate_cleanup_shutdown(tmp_path):
    """autostart off: an external manager drives the bridge through the standard services.
    Deactivate ramps the command to zero (the rig's applied command shows it) and stops the
    rig; cleanup and shutdown close the link."""
    import rclpy
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from rclpy.experimental import EventsExecutor

    from ds_testbed.nodes.ds_controller_node import DSControllerNode
    from ds_testbed.nodes.hardware_bridge_node import HardwareBridgeNode
    from ds_testbed.nodes.signal_generator_node import SignalGeneratorNode
    long = _open_loop(tmp_path, hardware_bridge={'controller_location': 'target'},
                      signal_generator={'table.duration': 30.0,
                                                  'reference.duration': 30.0})
    record = tmp_path / 'emulator.npz'
    proc, port = start_emulator(long, record=record)
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(long), '-p', 'clock:=wall',
                     '-p', f'hardware_bridge:rig_port:={port}',
                     '-p', f'hardware_bridge:rig_description:={long}',
                     '-p', 'hardware_bridge:autostart:=false', *sum((['-p', o] for o in
                                                                     TOLERANT), [])],
               context=context)
    nodes = [DSControllerNode(context=context), SignalGeneratorNode(context=context),
             HardwareBridgeNode(context=context)]
    manager = rclpy.create_node('lifecycle_manager', context=context)
    executor = EventsExecutor(context=context)
    for n in nodes + [manager]:
        executor.add_node(n)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    get_state = manager.create_client(GetState, '/hardware_bridge/get_state')
    change_state = manager.create_client(ChangeState, '/hardware_bridge/change_state')
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    bridge = nodes[2]

    def state():
        return _call(get_state, GetState.Request()).current_state.label

    def change(transition):
        return _call(change_state,
                     ChangeState.Request(transition=Transition(id=transition))).success
    try:
        assert state() == 'unconfigured'
        assert change(Transition.TRANSITION_CONFIGURE)
        assert state() == 'inactive'
        assert bridge.link.description.channels == bridge.channels
        assert change(Transition.TRANSITION_ACTIVATE)
        assert state() == 'active'
        end = time.monotonic() + 60
        while bridge.link.k < 2 * FS and time.monotonic() < end:     # two seconds of streaming
            time.sleep(0.05)
        assert bridge.link.k >= 2 * FS
        assert change(Transition.TRANSITION_DEACTIVATE)
        assert state() == 'inactive'
        end = time.monotonic() + 10
        while not bridge.done and time.monotonic() < end:     # the end is announced
            time.sleep(0.02)
        assert 'deactivated' in bridge.end_reason and bridge.exit_code == 1
        assert change(Transition.TRANSITION_CLEANUP)
        assert state() == 'unconfigured' and bridge.link.transport is None
        assert change(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        assert state() == 'finalized'
    finally:
        stop.set()
        spinner.join(timeout=5)
        for n in nodes + [manager]:
            n.destroy_node()
        executor.shutdown(timeout_sec=0.1)
        rclpy.try_shutdown(context=context)
        out, err = proc.communicate(timeout=60)
    assert 'stopped by the bridge' in out, out + err
    emulator = np.load(record)
    assert len(emulator['applied_volts']) < 30 * FS
    assert bridge.link.ramp_start == bridge.link.trip_sample + 1
    assert_ramp_to_zero(emulator)


# -- refusals at configure (acceptance 3) ------------------------------------------------------
def refused(scenario, rig_scenario, *emulator_args):
    """The bridge (on `scenario`) against an emulator playing `rig_scenario`: (exit code, the
    bridge's end-of-test reason)."""
    proc, port = start_emulator(rig_scenario, *emulator_args, '--start-timeout', '10')
    nodes = []
    try:
        code = run_rig_graph(scenario, port, timeout=60, nodes_out=nodes)
    finally:
        proc.kill()
        proc.wait()
    return code, nodes[-1].end_reason


@pytest.mark.process
@pytest.mark.ros
@pytest.mark.parametrize('emulator_args,match', [
    (('--protocol-version', '3'), 'protocol version 3'),
    (('--calibration', 'lvdt=0.0254'), 'calibration.lvdt: rig 0.0254'),
    (('--offset', 'delta_p=0.05'), 'offset.delta_p'),
    (('--calibration', 'program_command=0.02'), 'calibration.program_command'),
], ids=['version', 'calibration', 'offset', 'command-calibration'])
def test_a_protocol_mismatch_is_refused_at_configure(sine, emulator_args, match):
    code, reason = refused(sine, sine, *emulator_args)
    assert code == 2 and 'is refused' in reason and match in reason, reason


@pytest.mark.process
@pytest.mark.ros
def test_a_rig_with_other_channels_is_refused_at_configure(sine, tmp_path):
    other = _open_loop(tmp_path, name='table_only.yaml', plant_sim={'plant': 'amd_on_table'})
    code, reason = refused(sine, other)
    assert code == 2 and 'rig sends 6' in reason and 'expects 7' in reason, reason


@pytest.mark.ros
def test_no_rig_at_the_address_is_refused_after_link_timeout(sine):
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:   # a port nobody answers on
        s.bind(('127.0.0.1', 0))
        nodes = []
        code = run_rig_graph(sine, s.getsockname()[1], timeout=60, nodes_out=nodes,
                             overrides=('hardware_bridge:link_timeout:=1.0',))
    assert code == 2 and 'link_timeout' in nodes[-1].end_reason


@pytest.mark.process
@pytest.mark.ros
def test_a_latency_or_a_filter_the_target_cannot_do_is_refused_by_name(sine, tmp_path):
    late = _open_loop(tmp_path, name='late.yaml', hardware_bridge={'io_latency': 5})
    code, reason = refused(late, sine, '--max-latency', '4')
    assert code == 2 and 'io_latency = 5 samples: this target supports 1 to 4' in reason, reason
    code, reason = refused(_target(sine), sine, '--filter-states', '0')
    assert code == 2 and "'target': this target runs no DS filter" in reason, reason


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_the_ds_controller_designs_for_the_latency_of_the_link(tmp_path):
    """`controller: discrete` designs for the link's d (io_latency 3 here), not for a
    parameter of its own; on the target, for the target filter's latency (0)."""
    from ds_controller.design import matching_error
    for location, d in (('graph', 3), ('target', 0)):
        path = scenario_file(tmp_path, name=f'{location}.yaml',
                         ds_controller={'controller': 'discrete'},
                         hardware_bridge={'controller_location': location, 'io_latency': 3},
                         signal_generator={'table.post_roll': 0.25, 'table.pre_roll': 0.25})
        proc, port = start_emulator(path)
        nodes = []
        try:
            run_rig_graph(path, port, timeout=120, nodes_out=nodes,
                          overrides=TOLERANT + ('hardware_bridge:limit.force:=1.0e9',))
        finally:
            proc.kill()
            proc.wait()
        design = nodes[0].block.design
        assert nodes[0].link == {'controller_location': location, 'latency_samples': d}
        assert design.case == f'designed in z, I/O delay {d} sample(s)'
        assert matching_error(design, sampled=True, delay_samples=d) < 0.02


@pytest.mark.process
@pytest.mark.ros
def test_a_target_whose_filter_differs_from_the_shadow_trips_the_interlock(tmp_path):
    """A target told to scale its filter's output by 1.01: the bridge's comparison with the DS
    controller's shadow trips, STOP, the target ramps to zero; the test fails (exit 1), the bag
    is intact and says why."""
    path = _target(scenario_file(tmp_path, signal_generator={'table.post_roll': 0.25,
                                                         'table.pre_roll': 0.25}))
    code, result, bridge, emulator, out, bag = rig_run(path, tmp_path, '--filter-scale',
                                                       '1.01', overrides=SLOW_LINK)
    assert code == 1 and result.status == 'failed'
    assert "controller's shadow is" in result.reason and 'shadow_tolerance' in result.reason
    assert check_bag(bag, command_gaps=False, frame_gaps=False) == []
    assert len(result.frames) == int(result.statistics['published'])
    assert 'stopped by the bridge at sample' in out
    volts = emulator['applied_volts']
    assert int(emulator['ramp_from']) > bridge.link.trip_sample and volts[-1] == 0.0
    applied = _applied_commands(bag)                     # the bag's record of what the rig did
    ticks = np.rint(read_stamps(bag, APPLIED_COMMAND) * (FS / 1e9)).astype(int)
    assert len(applied) == len(result.frames) and applied[-1] == 0.0
    assert np.array_equal(applied, volts[ticks] * COMMAND_CALIBRATION)
    assert 'ramped the command to zero' in result.reason       # ... and the rig says so:
    assert result.statistics['applied_at_end_v'] == '0' and ramp_claim_problems(result) == []
    held = dataclasses.replace(result, statistics={**result.statistics,
                                                   'applied_at_end_v': '0.25'})
    assert ramp_claim_problems(held) == ["the end says the command ramped to zero, but the "
                                         "rig's last frame reports 0.25 V applied"]


@pytest.mark.process
@pytest.mark.ros
def test_a_rig_playing_another_record_is_refused_before_start(sine, tmp_path):
    other = _open_loop(tmp_path, name='other.yaml', signal_generator={'table.frequency': 4.0})
    code, reason = refused(sine, other)
    assert code == 2 and 'differs' in reason, reason


@pytest.mark.ros
@pytest.mark.parametrize('override,name', [
    ('hardware_bridge:rig_port:=0', 'rig_port'),
    ('hardware_bridge:calibration.lvdt:=-1.0', 'calibration.lvdt'),
    ('hardware_bridge:calibration.strain:=1.0', 'calibration.strain'),
    ('hardware_bridge:max_missed:=0', 'max_missed'),
    ('hardware_bridge:limit.force:=1.0e9', "'limit.force' = 1000000000.0 is refused: allowed "
                                           "in (0, 28023.8] N, the testbed's rating"),
    ('hardware_bridge:bench_mode:=true,hardware_bridge:rig_host:=192.0.2.1',
     "'bench_mode' = True is refused for the rig at 192.0.2.1"),
    ('hardware_bridge:rig_host:=192.0.2.1', "'link_key_file' = '' is refused for the rig at "
                                            '192.0.2.1: a rig not on this machine needs'),
    ('hardware_bridge:link_key_file:=/nonexistent.key', "'link_key_file' = '/nonexistent.key'"),
])
def test_bad_bridge_parameters_are_refused_by_name(sine, override, name):
    from ds_testbed.nodes.ros_common import NodeFailure
    with pytest.raises(NodeFailure, match=re.escape(name)):
        run_rig_graph(sine, 9, timeout=30, overrides=override.split(','))


def _key_file(path, mode=0o600):
    import secrets
    path.write_text(secrets.token_hex(32) + '\n')
    path.chmod(mode)
    return path


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_an_authenticated_link_runs_and_a_key_mismatch_is_refused_at_configure(sine, tmp_path):
    """Both sides with the lab's key: the test runs as without, every datagram tagged and
    none refused. A target with a key and a bridge without, or with another key, or the other
    way round: nothing passes, and configure is refused saying why it may be."""
    key, other = _key_file(tmp_path / 'rig.key'), _key_file(tmp_path / 'other.key')
    code, result, bridge, emulator, out, bag = rig_run(
        sine, tmp_path, '--key-file', key,
        overrides=TOLERANT + (f'hardware_bridge:link_key_file:={key}',))
    assert code == 0 and result.status == 'finished'
    assert_every_published_frame_once(result, bag)
    assert int(emulator['unauthenticated']) == 0 == int(result.statistics['unauthenticated'])
    assert 'unauthenticated datagrams 0' in out
    for target, ours in (((), key), (('--key-file', other), key), (('--key-file', key), None)):
        proc, port = start_emulator(sine, *target, '--start-timeout', '10')
        nodes = []
        try:
            code = run_rig_graph(sine, port, timeout=60, nodes_out=nodes, overrides=(
                (f'hardware_bridge:link_key_file:={ours}',) if ours else ()))
        finally:
            proc.kill()
            proc.wait()
        assert code == 2 and 'authenticated link on both sides or on neither' in \
            nodes[-1].end_reason, nodes[-1].end_reason


@pytest.mark.ros
def test_a_key_file_others_can_read_is_refused_by_name(sine, tmp_path):
    from ds_testbed.nodes.ros_common import NodeFailure
    key = _key_file(tmp_path / 'rig.key', mode=0o644)
    with pytest.raises(NodeFailure, match=r"'link_key_file' = .* mode 644: others can read "
                                          r'it \(chmod 600'):
        run_rig_graph(sine, 9, timeout=30, overrides=(f'hardware_bridge:link_key_file:={key}',))


# -- faults (acceptance 2) ---------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_dropped_frames_are_counted_and_held_over(sine, tmp_path):
    code, result, _, emulator, out, bag = rig_run(sine, tmp_path, '--drop', '0.05')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    dropped = int(emulator['dropped'])
    assert dropped > 0.02 * len(emulator['applied_volts'])
    assert dropped - 1 <= s['skipped'] <= dropped     # the last frame has no newer one
    gaps = [p for p in check_bag(bag) if '/testbed/sensors' in p and 'missing' in p]
    assert gaps                                  # the bag shows the holes, and reads back
    # no frame, no command: the rig held (the emulator's own count), at tick k + d for every
    # frame k lost but the last d; the bridge counts each hold reported in a frame it got
    # (before: missed >= dropped, which failed idle, 207 < 210, with no late commands to
    # make up for the holds whose frames were lost too)
    held = int(re.search(r'(\d+) held \(no command in time\)', out).group(1))
    d = int(result.resolved['hardware_bridge'][0]['io_latency'])
    assert held >= dropped - d
    ks = np.rint(read_stamps(bag) * (FS / 1e9)).astype(int)          # the frames published
    ks = ks[ks >= d]
    seen = int(np.sum(emulator['applied_index'][ks] != ks - d))   # holds in frames received
    assert seen <= s['missed'] <= held


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_delayed_frames_arriving_after_newer_ones_are_not_published(sine, tmp_path):
    code, result, _, emulator, _, bag = rig_run(sine, tmp_path, '--delay', '0.03',
                                                '--delay-time', '0.02')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    delayed = int(emulator['delayed'])
    assert delayed > 0.01 * len(emulator['applied_volts'])
    assert 0.5 * delayed <= s['out_of_order'] <= delayed
    assert s['skipped'] >= s['out_of_order']
    stamps = [p for p in check_bag(bag) if 'out of order' in p or 'duplicated' in p]
    assert stamps == []                          # what was published is in order


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_duplicated_frames_are_dropped_and_counted(sine, tmp_path):
    code, result, _, emulator, _, bag = rig_run(sine, tmp_path, '--duplicate', '0.05')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    assert s['duplicates'] == int(emulator['duplicated']) > 0
    assert_every_published_frame_once(result, bag)                     # none twice


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_reordered_frames_are_counted_and_the_older_dropped(sine, tmp_path):
    code, result, _, emulator, _, bag = rig_run(sine, tmp_path, '--reorder', '0.05')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    reordered = int(emulator['reordered'])
    assert reordered > 0 and reordered - 1 <= s['out_of_order'] <= reordered
    assert s['skipped'] == s['out_of_order']
    assert not [p for p in check_bag(bag) if 'out of order' in p]


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_corrupt_checksums_are_counted_and_dropped(sine, tmp_path):
    code, result, _, emulator, _, _ = rig_run(sine, tmp_path, '--corrupt', '0.05')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    assert s['checksum_errors'] == int(emulator['corrupted']) > 0
    assert s['checksum_errors'] - 1 <= s['skipped'] <= s['checksum_errors']


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_malformed_datagrams_never_crash_the_bridge(sine, tmp_path):
    code, result, _, emulator, _, bag = rig_run(sine, tmp_path, '--malformed', '0.1')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    assert s['malformed'] == int(emulator['malformed']) > 0.05 * len(emulator['applied_volts'])
    assert_every_published_frame_once(result, bag)


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_a_rig_that_stops_sending_trips_the_watchdog_and_ramps_down(tmp_path):
    """The rig silent from 2 s: the bridge's watchdog trips at 2.5 s and sends STOP, and the
    target ramps down on its own tick. 3 s of quiet after the 4 s record, so that the ramp is
    played whole even when the STOP reaches a target starved on a loaded machine late (1.6 s
    late seen over 6 workers): the target ends the test once it is done."""
    quiet = {'table.post_roll': 3.0, 'reference.post_roll': 3.0}
    scenario = _open_loop(tmp_path, name='on_target.yaml', signal_generator=quiet,
                          hardware_bridge={'controller_location': 'target'})
    code, result, bridge, emulator, _, bag = rig_run(
        scenario, tmp_path, '--stop-at', '2.0', '--stop-for', '6.0',
        overrides=LIFTED + ('hardware_bridge:frame_timeout:=0.5',))
    assert code == 1 and result.status == 'failed'
    assert 'no sensor frame for 0.5 s' in result.reason and 'STOP sent' in result.reason
    assert len(result.frames) <= 2 * FS + 1       # nothing after the silence began
    assert bridge.link.trip_sample == 2 * FS - 1 and bridge.link.ramp_start == 2 * FS
    assert_ramp_to_zero(emulator)           # the rig kept ticking: the ramp reached it
    assert not [p for p in check_bag(bag) if 'out of order' in p or 'duplicated' in p]


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_a_nan_frame_is_not_published_and_trips_the_interlock(sine_on_target, tmp_path):
    code, result, bridge, emulator, out, bag = rig_run(sine_on_target, tmp_path, '--nan-at',
                                                       '2.0',
                                                  '--nan-channel', 'ps_accel')
    s = _stats(result)
    assert code == 1 and result.status == 'failed'
    assert "sensor frame 2048: ['ps_accel'] not a number" in result.reason
    assert s['nan_frames'] == 1
    assert np.all(np.isfinite(result.frames))
    samples = np.rint(read_stamps(bag) * (FS / 1e9)).astype(int)
    assert 2048 not in samples and samples.max() > 2048   # the NaN frame not, the ramp's are
    assert bridge.link.trip_sample == bridge.link.ramp_start == 2048
    assert_ramp_to_zero(emulator)
    assert 'target interlock tripped: program command is nan' in out   # it saw the NaN too


def test_clock_drift_estimate_is_robust_to_receiver_stalls():
    """Arrivals of a clock 2 % slow, each a little late, with stalls of the receiver of up to
    0.3 s that delay a third of the samples (the frames of a stall arrive in a burst at its
    end): the estimate is the drift to 10 ppm (the jitter's 20 us over the 3.4 s between the
    quarters is 6 ppm)."""
    fs, drift = 1024.0, 20000e-6
    k = np.arange(4608)
    rng = np.random.default_rng(3)
    arrival = 7.0 + k * (1 + drift) / fs + rng.uniform(0, 20e-6, k.size)
    for start in rng.choice(k.size - 400, 5, replace=False):
        stall = slice(start, start + int(rng.integers(100, 300)))
        arrival[stall] = arrival[stall].max() + 0.3 * rng.random()
    assert abs(clock_drift_ppm(k, arrival, fs) - drift * 1e6) < 10


def test_latency_tail_is_in_microseconds_and_ordered():
    """10 000 answers of 500 us with ten of 5 ms (0.1 %) and one of 20 ms: p50 and p99 are
    the 500 us, p99.9 falls among the slow ones, max is the slowest; no answers: nothing."""
    seconds = np.full(10_000, 500e-6)
    seconds[:10], seconds[10] = 5e-3, 20e-3
    tail = latency_tail(np.random.default_rng(1).permutation(seconds))
    assert (tail['latency_p50_us'], tail['latency_p99_us']) == ('500', '500')
    assert 500 < float(tail['latency_p999_us']) <= 5000
    assert (tail['latency_max_us'], tail['answered']) == ('20000', 10_000)
    assert latency_tail([]) == {}


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_clock_drift_is_measured_and_leaves_the_data_on_the_sample_grid(sine, tmp_path):
    """A rig clock 2 % slow: stamps are the rig's sample times (on the grid), the test takes
    2 % longer, and the bridge estimates the drift from the arrival times: that of the
    frames the emulated rig sent, which is never less than the 2 % asked for (on a loaded
    machine the emulator can fall behind its clock for a while, and then its frames do come
    slower; its perf_counter is the same clock as the bridge's, so what the bridge measures
    from arrivals is compared with the emulator's send times, to the 5 ms of delay on the
    localhost link and of the bridge's receive thread over the 3.4 s between the quarters)."""
    code, result, _, emulator, _, bag = rig_run(sine, tmp_path, '--drift-ppm', '20000')
    s = _stats(result)
    assert code == 0 and result.status == 'finished'
    assert_every_published_frame_once(result, bag)
    sent = clock_drift_ppm(np.arange(len(emulator['sent_at'])), emulator['sent_at'], FS)
    assert sent >= 20000 - 300
    assert abs(s['rig_clock_ppm'] - sent) <= 1500


# -- the swap in the shell script --------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.process
def test_shell_script_runs_the_rig_with_the_filter_on_the_target(tmp_path):
    """``scripts/ds_test.sh --plant rig`` with ``controller_location: target``: bridge, DS
    controller (the shadow), generator, recorder and the emulator as separate processes; only
    the emulated target and the bridge at real-time priority; no tick without its command. (The
    graph location through the script is timing: measured in docs/daq_protocol.md section 5, not
    tested: on this 2-core machine its loop at real-time priority starved the recorder.)"""
    path = _open_loop(tmp_path, hardware_bridge={'controller_location': 'target'})
    out, run_dir = ds_test('--plant', 'rig', path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'plant rig: hardware_bridge -> 127.0.0.1:' in out.stdout
    assert 'daq_emulator: record played: 4608 ticks' in out.stdout and ' 0 held' in out.stdout
    assert 'unauthenticated datagrams 0' in out.stdout          # the script's link has a key
    assert (run_dir / 'link.key').stat().st_mode & 0o077 == 0
    result = read_bag(run_dir / 'bag')
    assert result.status == 'finished' and len(result.frames) == int(
        result.statistics['published']) == 4608 - int(result.statistics['skipped'])
    assert check_bag(run_dir / 'bag', command_gaps=False, frame_gaps=False) == []
    assert exit_codes(run_dir) == {node: ('0', '') for node in (
        'recorder', 'ds_controller', 'signal_generator', 'hardware_bridge', 'daq_emulator')}


@pytest.mark.process
@pytest.mark.parametrize('args,match', [
    (['--plant', 'hil'], "--plant 'hil' is refused: allowed 'sim' or 'rig'"),
    (['--rig', '127.0.0.1:5000'], '--rig needs --plant rig'),
    (['--plant', 'rig', '--rig', 'rig.local'], "--rig 'rig.local' is refused"),
    (['--plant', 'rig', '--rig', '127.0.0.1:70000'], "--rig '127.0.0.1:70000' is refused"),
])
def test_shell_script_refuses_bad_plant_options(args, match):
    out, _ = ds_test(*args, timeout=60)
    assert out.returncode == 2 and match in out.stderr, out.stderr
