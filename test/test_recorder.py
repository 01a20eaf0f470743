"""The recorder: bag writing/reading without ROS, salvage after SIGKILL, foreign bags, sample
stamp checks, and the RecorderNode in a real (localhost, own domain) ROS graph."""
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from ds_sim.params import ParameterError
from ds_testbed import bag, topics
from ds_testbed.bag import (BagError, BagWriter, bag_summary, check_bag,
                                 check_sample_stamps, read_bag, read_stamps, salvage)
from ds_testbed.timing import sample_time_ns
from helpers import (CHANNELS, CONF, LOOP, TS, diagnostics, frame_values, joint_state, string,
                     write_test_bag)

# -- writing and reading, no ROS -------------------------------------------------------------
def test_round_trip(tmp_path):
    n, fs = 300, 2048.0
    path = write_test_bag(tmp_path / 'bag', n, fs, command_every=3)
    assert (path / 'metadata.yaml').exists()
    r = read_bag(path)
    assert r.channels == CHANNELS
    assert r.frames.shape == (n, len(CHANNELS))
    assert np.array_equal(r.frames, np.array([frame_values(k) for k in range(n)]))
    expected = np.array([-1e-3 * k if k % 3 == 0 else np.nan for k in range(n)])
    assert np.array_equal(r.program_command, expected, equal_nan=True)
    assert r.fs == fs
    assert (r.status, r.reason) == ('finished', 'test finished')
    assert r.resolved['plant_sim'] == ({'fs': fs, 'plant': 'amd_ps'}, {'amd': {'proof_mass': 1.5}})
    assert r.resolved['ds_controller'][1] == {'vs': {'f_hz': 2.0}}
    problems = check_bag(path)                  # a command every 3rd frame only
    assert problems and all(p.startswith(f'{topics.PROGRAM_COMMAND}: ') and 'gap' in p or
                            'missing' in p for p in problems)
    assert check_bag(path, command_gaps=False) == []     # the wall clock skips late commands
    assert list(read_stamps(path)) == [sample_time_ns(k, fs) for k in range(n)]

    summary = bag_summary(path)
    assert summary[topics.SENSORS]['count'] == n
    assert summary[topics.SENSORS]['msgtype'] == 'sensor_msgs/msg/JointState'
    assert summary[topics.PROGRAM_COMMAND]['count'] == n // 3
    assert summary[topics.CLOCK]['count'] == n
    assert summary[topics.CONFIG]['count'] == 2
    assert summary[topics.DIAGNOSTICS]['count'] == 2
    qos = summary[topics.SENSORS]['qos'][0]
    assert (qos['depth'], qos['reliability'], qos['durability']) == (1000, 'reliable', 'volatile')
    assert summary[topics.CONFIG]['qos'][0]['durability'] == 'transient_local'

    from rosbags.rosbag2 import Reader           # a plain rosbag2 bag for other tools too
    with Reader(path) as reader:
        assert reader.message_count == sum(s['count'] for s in summary.values())


def test_frames_sorted_by_stamp_and_failed_status(tmp_path):
    fs = 1024.0
    order = [0, 1, 3, 2, 4]                        # frame 3 received before frame 2
    with BagWriter(tmp_path / 'bag') as w:
        w.add_topic(topics.SENSORS, 'sensor_msgs/JointState', LOOP)
        w.add_topic(topics.DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', None)
        for i, k in enumerate(order):
            w.write(topics.SENSORS, 1000 + i, joint_state(sample_time_ns(k, fs), ['x'], [k]))
        w.write(topics.DIAGNOSTICS, 2000, diagnostics('hardware_bridge', 'test failed: estop',
                                                        {'test_state': 'failed'}))
    r = read_bag(tmp_path / 'bag')
    assert list(r.channel('x')) == [0, 1, 2, 3, 4]
    assert np.isnan(r.program_command).all()
    assert r.fs == fs                                # no config: from the stamps
    assert (r.status, r.reason) == ('failed', 'test failed: estop')
    assert r.resolved == {}
    problems = check_sample_stamps(read_stamps(tmp_path / 'bag'), fs)
    assert len(problems) == 1 and 'out of order' in problems[0]


def test_no_master_status_is_unknown(tmp_path):
    path = write_test_bag(tmp_path / 'bag', 10, 1024.0, master=None)
    assert read_bag(path).status == 'unknown'


def test_fast_joint_state_decoder_agrees_with_rosbags():
    rng = np.random.default_rng(1)
    decode = bag.cdr.JointStateDecoder()
    names = []
    for i in range(300):
        if i % 3 == 0:                             # else the same names as the previous one
            names = [''.join(rng.choice(list('abcdefgh_'), rng.integers(1, 12)))
                     for _ in range(rng.integers(0, 9))]
        frame_id = 'f' * int(rng.integers(0, 7))
        raw = joint_state(int(rng.integers(0, 2 ** 60)), names, rng.normal(size=len(names)),
                          rng.normal(size=int(rng.integers(0, 3))), frame_id=frame_id)
        ref = TS.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
        stamp, got_names, values = decode(raw)
        assert stamp == ref.header.stamp.sec * 10 ** 9 + ref.header.stamp.nanosec
        assert got_names == tuple(ref.name)
        assert np.array_equal(values, ref.position)


def test_fast_joint_state_encoder_is_read_back_by_rclpy_rosbags_and_the_decoder():
    """The encoder's bytes (plant_sim's and the bridge's sensor frames) are the message: rclpy
    (the nodes), rosbags (the bag) and the fast decoder read back the stamp, frame_id, names
    and every value bit for bit; velocity and effort empty."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    rng = np.random.default_rng(2)
    for n_names in (0, 1, 2, 3, 7, 133):
        names = [''.join(rng.choice(list('abcdefgh_'), rng.integers(1, 12)))
                 for _ in range(n_names)]
        for frame_id in ('', 'f', 'ff', 'fff', '0123456789abcdef'):
            encode = bag.cdr.JointStateEncoder(names, frame_id)
            for _ in range(3):                       # the same encoder, frame after frame
                ns, values = int(rng.integers(0, 2 ** 60)), rng.normal(size=n_names)
                raw = encode(ns, values)
                msg = deserialize_message(raw, JointState)
                ref = TS.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
                for m in (msg, ref):
                    assert m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec == ns
                    assert m.header.frame_id == frame_id and list(m.name) == names
                    assert np.array_equal(np.asarray(m.position), values)
                    assert len(m.velocity) == len(m.effort) == 0
                if names:
                    assert bag.cdr.JointStateDecoder()(raw)[0] == ns
    with pytest.raises(ValueError, match='2 values for 3 names'):
        bag.cdr.JointStateEncoder(['a', 'b', 'c'])(0, [1.0, 2.0])


def test_writer_refuses_existing_output(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(ParameterError) as info:
        BagWriter(tmp_path / 'bag')
    assert info.value.name == 'output' and 'output' in str(info.value)
    assert not list((tmp_path / 'bag').iterdir())             # nothing written into it


def test_writer_close_is_idempotent_and_final(tmp_path):
    w = BagWriter(tmp_path / 'bag')
    w.add_topic(topics.CONFIG, 'std_msgs/msg/String', CONF)
    w.write(topics.CONFIG, 1, string('a'))
    w.flush()
    assert w.flushed == 1
    w.close()
    w.close()
    with pytest.raises(BagError):
        w.write(topics.CONFIG, 2, string('b'))
    with pytest.raises(ValueError):
        BagWriter(tmp_path / 'other').write('/nope', 1, b'')
    assert bag_summary(tmp_path / 'bag')[topics.CONFIG]['count'] == 1


def test_qos_mapping_is_checked():
    q = bag.qos_from(dict(LOOP, deadline={'sec': 1, 'nsec': 5}, liveliness='automatic'))
    assert (q.depth, q.reliability.name, q.deadline.sec, q.liveliness.name) == \
        (1000, 'RELIABLE', 1, 'AUTOMATIC')
    with pytest.raises(ValueError, match='reliability'):
        bag.qos_from(dict(LOOP, reliability='sometimes'))
    with pytest.raises(ValueError, match='lacks'):
        bag.qos_from({'depth': 1})


# -- salvage ---------------------------------------------------------------------------------
KILLED_WRITER = textwrap.dedent('''
    import sys, time
    import numpy as np
    from ds_testbed import bag, topics
    from ds_testbed.timing import sample_time_ns
    sys.path.insert(0, sys.argv[2])
    from helpers import joint_state, CHANNELS, frame_values, string, LOOP, CONF
    w = bag.BagWriter(sys.argv[1])
    w.add_topic(topics.CONFIG, 'std_msgs/msg/String', CONF)
    w.add_topic(topics.SENSORS, 'sensor_msgs/msg/JointState', LOOP)
    w.write(topics.CONFIG, time.time_ns(), string('fs: 1024'))
    k = 0
    for n in (700, 2500, 40):
        for _ in range(n):
            w.write(topics.SENSORS, time.time_ns(),
                    joint_state(sample_time_ns(k, 1024.0), CHANNELS, frame_values(k)))
            k += 1
        w.flush()
        print('flushed', w.flushed, flush=True)
    for _ in range(9000):          # > 1 MiB: a chunk closes by itself, the rest stays in memory
        w.write(topics.SENSORS, time.time_ns(),
                joint_state(sample_time_ns(k, 1024.0), CHANNELS, frame_values(k)))
        k += 1
    print('written', k, flush=True)
    time.sleep(120)
''')


def _assert_prefix_of_frames(path, n):
    r = read_bag(path)
    assert len(r.frames) == n
    assert np.array_equal(r.frames, np.array([frame_values(k) for k in range(n)]))
    assert check_sample_stamps(read_stamps(path), 1024.0) == []


@pytest.mark.process
def test_salvage_after_sigkill(tmp_path):
    path = tmp_path / 'killed'
    child = subprocess.Popen([sys.executable, '-c', KILLED_WRITER, str(path),
                              os.path.dirname(__file__)],
                             stdout=subprocess.PIPE, text=True)
    flushed = written = None
    try:
        for line in child.stdout:
            word, count = line.split()
            if word == 'flushed':
                flushed = int(count)                       # with the config message
            else:
                written = int(count)
                break
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    assert flushed == 3241 and written == 12240
    assert not (path / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='salvage'):
        read_bag(path)

    result = salvage(path)
    assert not result.already_complete
    assert flushed <= result.messages <= written + 1
    assert result.topics[topics.CONFIG] == 1
    assert result.original.exists() and result.original.parent == path
    _assert_prefix_of_frames(path, result.topics[topics.SENSORS])
    assert bag_summary(path)[topics.SENSORS]['count'] == result.topics[topics.SENSORS]
    again = salvage(path)                                  # a complete bag is left alone
    assert again.already_complete and again.messages == result.messages


def test_salvage_of_a_file_cut_anywhere(tmp_path):
    """Whatever point the file is cut at, salvage keeps a prefix of the frames, never more
    than were written, and more the later the cut."""
    w = BagWriter(tmp_path / 'full')
    w.add_topic(topics.SENSORS, 'sensor_msgs/msg/JointState', LOOP)
    for k in range(1200):
        w.write(topics.SENSORS, 10 + k, joint_state(sample_time_ns(k, 1024.0), CHANNELS,
                                                      frame_values(k)))
        if k % 400 == 399:
            w.flush()
    data = (tmp_path / 'full' / 'full.mcap').read_bytes()     # as a SIGKILL leaves it
    w.close()
    cuts = sorted({3, 30, 200, 300, 1000, *range(2000, len(data), len(data) // 23), len(data)})
    previous = 0
    for i, cut in enumerate(cuts):
        bag = tmp_path / f'cut{i}'
        bag.mkdir()
        (bag / f'cut{i}.mcap').write_bytes(data[:cut])
        try:
            result = salvage(bag, keep_original=False)
        except BagError:
            assert previous == 0                               # only before any channel
            continue
        n = result.topics[topics.SENSORS]
        assert previous <= n <= 1200
        assert not result.original and sorted(os.listdir(bag)) == [f'cut{i}.mcap',
                                                                   'metadata.yaml']
        if n:
            _assert_prefix_of_frames(bag, n)
        previous = n
    assert previous == 1200


# -- foreign and corrupt bags ----------------------------------------------------------------
def test_foreign_bags_give_bag_error(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        read_bag(tmp_path / 'nothing')
    foreign = tmp_path / 'foreign'
    foreign.mkdir()
    (foreign / 'notes.txt').write_text('hello')
    with pytest.raises(BagError, match='not a rosbag2 bag') as info:
        read_bag(foreign)
    assert str(foreign) in str(info.value)
    with pytest.raises(BagError):
        salvage(foreign)

    (foreign / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    with pytest.raises(BagError, match='unreadable'):
        read_bag(foreign)

    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'\x89MCAP0\r\n' + os.urandom(500))
    with pytest.raises(BagError, match='unreadable'):
        read_bag(garbage)
    with pytest.raises(BagError, match='unreadable'):
        bag_summary(garbage)

    other = tmp_path / 'other'                              # a rosbag2 bag, not ours
    with BagWriter(other) as w:
        w.add_topic('/chatter', 'std_msgs/msg/String', None)
        w.write('/chatter', 1, string('hi'))
    with pytest.raises(BagError, match='/testbed/sensors'):
        read_bag(other)
    assert bag_summary(other)['/chatter']['count'] == 1

    cut = tmp_path / 'cut'                                  # an MCAP cut off in the data
    shutil.copytree(other, cut)
    mcap = cut / 'other.mcap'
    mcap.write_bytes(mcap.read_bytes()[:-60])
    with pytest.raises(BagError, match='unreadable'):
        read_bag(cut)


# -- sample stamps ---------------------------------------------------------------------------
def test_check_sample_stamps():
    fs = 1000.0
    good = [sample_time_ns(k, fs) for k in range(100)]
    assert check_sample_stamps(good, fs) == []
    gap = good[:40] + good[43:]
    assert check_sample_stamps(gap, fs) == ['samples 40..42 missing (3)']
    dup = good[:10] + [good[9]] + good[10:]
    assert check_sample_stamps(dup, fs) == ['sample 9 recorded 2 times']
    both = check_sample_stamps(good[:5] + good[4:20] + good[21:], fs)
    assert both == ['sample 4 recorded 2 times', 'samples 20..20 missing (1)']
    late = check_sample_stamps(good[7:], fs)
    assert late == ['first sample is 7, not 0 (7 missing at the start)']
    assert check_sample_stamps(good[7:], fs, start=None) == []
    off = check_sample_stamps(good[:3] + [good[3] + 5000] + good[4:], fs)
    assert off == [f'stamp {good[3] + 5000} ns is 5000 ns off sample 3']
    assert check_sample_stamps([], fs) == ['no samples']
    many = check_sample_stamps(good[::2], fs, limit=3)
    assert len(many) == 4 and many[-1] == '... and 46 more gaps'


def test_check_bag_finds_missing_frames(tmp_path):
    path = write_test_bag(tmp_path / 'bag', 50, 1024.0, skip={20, 21})
    assert check_bag(path) == [f'{topics.SENSORS}: samples 20..21 missing (2)',
                               f'{topics.PROGRAM_COMMAND}: samples 20..21 missing (2)']


# -- the ROS node ----------------------------------------------------------------------------
@pytest.fixture
def ros():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert os.environ['ROS_DOMAIN_ID']
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


@pytest.mark.ros
def test_recorded_topics_have_the_declared_types_and_qos(ros):
    from ds_testbed.nodes import recorder_node
    assert set(recorder_node.RECORDED) == set(topics.TOPIC_TYPES)
    for topic, (cls, qos) in recorder_node.RECORDED.items():
        assert f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}' == topics.TOPIC_TYPES[topic]
        assert bag.qos_from(recorder_node.qos_dict(qos)).depth == qos.depth


def _fake_plant(n, fs, finish=True):
    """A 'plant_sim' master: config, n sensor frames and commands once the recorder listens,
    then (if `finish`) the end-of-test status."""
    from sensor_msgs.msg import JointState
    from ds_testbed.nodes.ros_common import LOOP_QOS, PROGRAM_COMMAND, SENSORS, TestbedNode
    from ds_testbed.timing import set_stamp

    class FakePlant(TestbedNode):
        def __init__(self):
            super().__init__('plant_sim')
            self.pub = self.create_publisher(JointState, SENSORS, LOOP_QOS)
            self.cmd = self.create_publisher(JointState, PROGRAM_COMMAND, LOOP_QOS)
            self.k = 0
            self.publish_config()
            self.create_timer(0.01, self.tick)

        def tick(self):
            if self.done or self.pub.get_subscription_count() < 1 \
                    or self.cmd.get_subscription_count() < 1:
                return
            for _ in range(min(100, n - self.k)):
                msg = JointState(name=list(CHANNELS), position=list(frame_values(self.k)))
                set_stamp(msg.header.stamp, sample_time_ns(self.k, fs))
                self.pub.publish(msg)
                cmd = JointState(name=['amd'], position=[-1e-3 * self.k])
                cmd.header.stamp = msg.header.stamp
                self.cmd.publish(cmd)
                self.k += 1
            if self.k == n and finish:
                self.finish()

    return FakePlant()


def _recorder(path, **params):
    from rclpy.parameter import Parameter
    from ds_testbed.nodes.recorder_node import RecorderNode
    overrides = [Parameter('output', value=str(path))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return RecorderNode(parameter_overrides=overrides)


@pytest.mark.ros
def test_recorder_node_records_a_test(ros, tmp_path):
    from ds_testbed.nodes.ros_common import run_nodes
    n = 500
    path = tmp_path / 'bag'
    rec = _recorder(path)
    plant = _fake_plant(n, 1024.0)
    try:
        assert run_nodes([plant, rec], timeout=60) == 0
    finally:
        plant.destroy_node()
        rec.destroy_node()
    assert (path / 'metadata.yaml').exists()
    r = read_bag(path)
    assert r.frames.shape == (n, len(CHANNELS)) and r.channels == CHANNELS
    assert np.array_equal(r.frames, np.array([frame_values(k) for k in range(n)]))
    assert np.array_equal(r.program_command, -1e-3 * np.arange(n))
    assert (r.status, r.fs) == ('finished', 1024.0)
    assert r.resolved['plant_sim'][0]['fs'] == 1024.0
    assert r.resolved['recorder'][0]['output'] == str(path)
    assert check_bag(path) == []
    summary = bag_summary(path)
    assert summary[topics.SENSORS]['count'] == n == rec.counts[topics.SENSORS]
    assert summary[topics.CONFIG]['count'] == 2
    assert summary[topics.SENSORS]['qos'][0]['depth'] == 1000


@pytest.mark.ros
def test_recorder_node_stops_when_the_master_goes_silent(ros, tmp_path):
    path = tmp_path / 'bag'
    rec = _recorder(path, timeout=0.3)
    plant = _fake_plant(200, 1024.0, finish=False)       # a master that dies mid-test
    try:
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
        ex.add_node(plant)
        ex.add_node(rec)
        deadline = time.monotonic() + 60
        while not rec.done and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown(timeout_sec=0.1)
    finally:
        plant.destroy_node()
        rec.destroy_node()
    assert rec.done and rec.exit_code == 1 and 'no message' in rec.failure
    r = read_bag(path)
    assert len(r.frames) == 200 and r.status == 'unknown'


@pytest.mark.ros
def test_refuses_an_existing_bag(ros, tmp_path):
    from ds_testbed.nodes.ros_common import NodeFailure
    (tmp_path / 'bag').mkdir()
    with pytest.raises(NodeFailure, match="'output'"):
        _recorder(tmp_path / 'bag')


def _wait_for_line(stream, text, timeout):
    """True once a line containing `text` is read from `stream` (False at EOF or timeout).
    A thread keeps reading (so the child never blocks on a full pipe)."""
    import threading
    seen = threading.Event()

    def read():
        for line in stream:
            if text in line:
                seen.set()
    threading.Thread(target=read, daemon=True).start()
    return seen.wait(timeout)


@pytest.mark.process
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_recorder_process_closes_the_bag_on_signals(tmp_path, sig):
    path = tmp_path / 'bag'
    child = subprocess.Popen([sys.executable, '-m', 'ds_testbed.nodes.recorder_node', '--ros-args',
                              '-p', f'output:={path}'], stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for_line(child.stderr, 'recording ', 60)   # its own config written
        child.send_signal(sig)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130
    summary = bag_summary(path)                        # closed: metadata.yaml and summary
    assert summary[topics.CONFIG]['count'] == 1 and set(summary) == set(topics.TOPIC_TYPES)


_LAGGING_READER = '''
import sys, time
import rclpy
from sensor_msgs.msg import JointState
from ds_testbed.nodes.recorder_node import READER_QOS
from ds_testbed.nodes.ros_common import LOOP_QOS
n_frames, qos = int(sys.argv[1]), READER_QOS if sys.argv[2] == 'recorder' else LOOP_QOS
rclpy.init()
node = rclpy.create_node('lagging_reader')
taken = []
def take(msg):
    taken.append(msg)
    time.sleep(0.002)          # a reader of ~500 frames/s: it falls behind a 1024 Hz stream
node.create_subscription(JointState, '/lag_test', take, qos, raw=True)
last = time.monotonic() + 60
while len(taken) < n_frames and time.monotonic() - last < 5:
    before = len(taken)
    rclpy.spin_once(node, timeout_sec=0.05)
    if len(taken) > before:
        last = time.monotonic()
print(len(taken))
'''
_STREAM = '''
import sys, time
import rclpy
from sensor_msgs.msg import JointState
from ds_testbed.nodes.ros_common import LOOP_QOS
rclpy.init()
node = rclpy.create_node('stream')
pub = node.create_publisher(JointState, '/lag_test', LOOP_QOS)
while pub.get_subscription_count() < 1:
    time.sleep(0.05)
time.sleep(0.5)
msg = JointState(name=['a'], position=[0.0])
start = time.perf_counter()
for k in range(int(sys.argv[1])):
    time.sleep(max(0.0, start + k / 1024 - time.perf_counter()))
    pub.publish(msg)
time.sleep(120)                # stays, as a master waits for the recorder (killed by the test)
'''


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.parametrize('reader', ['recorder', 'loop'])
def test_a_lagging_reader_of_the_recorders_qos_loses_no_frame(reader):
    """A 1024 Hz stream of 6 s (the publishers' LOOP_QOS) to a reader in another process that
    takes about 500 frames a second: with the recorder's reader history (16 s) it gets every
    frame once it has caught up; with the publishers' depth (1000, 1 s) it loses those it fell
    more than 1 s behind on (docs/ros_notes.md, section 3)."""
    from helpers import start
    n_frames = 6144
    with start([sys.executable, '-c', _LAGGING_READER, n_frames, reader],
               stdout=subprocess.PIPE, text=True) as lagging, \
            start([sys.executable, '-c', _STREAM, n_frames], stdout=subprocess.DEVNULL):
        out, _ = lagging.communicate(timeout=120)
    taken = int(out.strip().splitlines()[-1])
    if reader == 'recorder':
        assert taken == n_frames
    else:
        assert taken < n_frames - 500
