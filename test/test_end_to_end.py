"""End to end: the scenario as separate processes, started by the shell script or by hand."""
import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ds_testbed.nodes.plant_sim_node import RECORDER_WINDOW
from ds_testbed.excitation import build_excitation
from ds_testbed.bag import bag_summary, check_bag, read_bag
from ds_testbed.runner import resolve_scenario
from ds_testbed.timing import sample_index, stamp_to_ns
from helpers import MISTAKES, ds_test, exit_codes, mistaken_scenario, run, run_dir_of, start

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
NODES = ('recorder', 'hydraulic_controller', 'ds_controller', 'signal_generator', 'plant_sim')


# a 2 s sine under the default test, for the tests of how processes start, fail and end
SHORT_SINE = {'table.type': 'sine', 'table.frequency': 3.0, 'table.amplitude': 1.0,
              'table.duration': 2.0, 'table.fade_in': 0.25, 'table.fade_out': 0.25,
              'table.pre_roll': 0.25, 'table.post_roll': 0.5}


def _short_default(tmp_path, signal=None):
    data = yaml.safe_load((REPO / 'config' / 'ds_default.yaml').read_text())
    data['signal_generator']['ros__parameters'] = signal or {
        **data['signal_generator']['ros__parameters'], 'table.pre_roll': 0.25,
        'table.post_roll': 0.5}
    path = tmp_path / 'short_default.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.slow
def test_shell_script_runs_the_scenario_as_processes_and_records_a_bag(tmp_path):
    out, run_dir = ds_test(_short_default(tmp_path))
    assert out.returncode == 0, out.stdout + out.stderr
    assert all(code == '0' and not note for code, note in exit_codes(run_dir).values())
    bag = run_dir / 'bag'
    summary = bag_summary(bag)
    for topic in ('/testbed/sensors', '/testbed/program_command', '/testbed/valve_command',
                  '/testbed/excitation', '/testbed/config', '/diagnostics', '/clock'):
        assert summary.get(topic, {}).get('count', 0) > 0, topic
    assert check_bag(bag) == []
    result = read_bag(bag)
    assert result.status == 'finished'
    assert set(result.resolved) >= {'plant_sim', 'hydraulic_controller', 'ds_controller',
                                    'signal_generator', 'recorder'}
    for name in ('summary.md', 'plot.png', 'resolved.yaml', 'scenario.yaml'):
        assert (run_dir / name).is_file(), name
    # the main job's last line is the verdict on the test
    assert out.stdout.strip().splitlines()[-1].startswith('verdict: the AMD imitated the VS')
    log = (run_dir / 'ds_controller.log').read_text()       # predicted before the test
    assert "predicted peaks (plant_sim 'amd_ps'" in log and 'valve_command' in log


def _first_frame(timeout, sample=0):
    """True once a sensor frame of `sample` or later is seen on the graph within `timeout` s
    (a probe of its own context: the test is then streaming)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('kill_test_probe', context=context)
        seen = []
        node.create_subscription(JointState, '/testbed/sensors', lambda msg: seen.append(
            msg) if sample_index(stamp_to_ns(msg.header.stamp), 1024.0) >= sample else None,
            10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while not seen and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
        return bool(seen)
    finally:
        rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def _script_mid_test(tmp_path, duration, wait=1.0):
    """scripts/ds_test.sh on a 3 Hz sine of `duration` s (its own session, killed on the way
    out), yielded `wait` s after its first frame: the test is running."""
    scenario = _short_default(tmp_path, {'table.type': 'sine', 'table.frequency': 3.0,
                                         'table.amplitude': 1.0, 'table.duration': duration,
                                         'table.fade_in': 1.0})
    with start(['bash', REPO / 'scripts' / 'ds_test.sh', scenario], stdout=subprocess.PIPE,
               stderr=subprocess.PIPE, text=True) as proc:
        assert _first_frame(240.0), 'the graph did not start streaming'
        time.sleep(wait)
        yield proc


@pytest.mark.slow
@pytest.mark.ros
def test_ctrl_c_on_the_script_leaves_exit_codes_and_a_summary_marked_interrupted(tmp_path):
    """SIGINT to ds_test.sh alone mid-test (a terminal's Ctrl-C reaches the script; the nodes
    are in process groups of their own): exit 130, every node in exit_codes.txt, and a
    summary of the closed bag whose verdict judges nothing, printed last."""
    with _script_mid_test(tmp_path, 30.0) as proc:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, out + err
    run_dir = run_dir_of(out)
    assert set(exit_codes(run_dir)) == {*NODES, 'frf_analyzer'}
    assert out.strip().splitlines()[-1].startswith(
        'verdict: not judged: the run was interrupted (Ctrl-C or SIGTERM) after ')
    summary = (run_dir / 'summary.md').read_text()
    assert 'the run was interrupted' in summary and 'status: ' in summary
    frames = read_bag(run_dir / 'bag').frames                    # what was recorded, readable
    assert len(frames) > 0 and f'after {len(frames) / 1024:.2f} s of test' in summary


@pytest.mark.slow
@pytest.mark.ros
def test_ctrl_c_on_sfsi_sh_closes_the_running_tests_bag_and_leaves_nothing_running(tmp_path):
    """SIGINT to scripts/sfsi.sh while its first test streams: exit 130 at once (not at the
    end of the six tests), the run it was in named, that run's bag closed and readable, and
    no process of the script left."""
    from helpers import session_processes
    with start(['bash', REPO / 'scripts' / 'sfsi.sh', '--out', tmp_path / 'out'],
               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        assert _first_frame(240.0), 'the first SFSI test did not start streaming'
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        left = session_processes(proc.pid)
    assert proc.returncode == 130, out + err
    assert left == []
    last = re.search(r'sfsi\.sh: interrupted \(the last run: (.*)\)$', err.strip())
    assert last, err
    assert len(read_bag(Path(last.group(1)) / 'bag').frames) > 0
    assert not (tmp_path / 'out').exists()                     # no analysis of a partial set


@pytest.mark.slow
@pytest.mark.ros
def test_a_node_killed_mid_test_stops_the_others_and_the_bag_stays_readable(tmp_path):
    scenario = _short_default(tmp_path, {'table.type': 'sine', 'table.frequency': 3.0,
                                         'table.amplitude': 1.0, 'table.duration': 30.0,
                                         'table.fade_in': 1.0})
    bag = tmp_path / 'bag'
    args = ['--ros-args', '--params-file', str(scenario), '-p', 'with_recorder:=true',
            '-p', 'timeout:=2.0']
    procs = {}
    for node in NODES:
        extra = ['-p', f'recorder:output:={bag}'] if node == 'recorder' else []
        procs[node] = start([BIN / node] + args + extra, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert _first_frame(120.0), 'the graph did not start streaming'
        time.sleep(1.0)                       # the test is running
        assert procs['plant_sim'].poll() is None, 'the test ended before the kill'
        procs['ds_controller'].send_signal(signal.SIGKILL)
        codes = {n: p.wait(timeout=60) for n, p in procs.items() if n != 'ds_controller'}
    finally:
        for p in procs.values():
            p.__exit__(None, None, None)
    assert codes['plant_sim'] != 0
    result = read_bag(bag)
    assert result.status == 'failed' and 'a node died' in result.reason   # a watchdog saw it
    assert 0 < len(result.frames) < 30 * 1024
    assert check_bag(bag) == [] or all('program_command' in p or 'valve_command' in p
                                       for p in check_bag(bag))


@pytest.mark.parametrize('mistake', MISTAKES)
def test_shell_script_refuses_a_bad_scenario_before_any_node_starts(tmp_path, mistake):
    """The whole scenario is checked first (`ds-run --check`): exit 2, no run directory and no
    node, the parameter, its value and the allowed range as the last line of stderr."""
    scenario = mistaken_scenario(tmp_path, mistake)
    runs = set((REPO / 'runs').glob('*_bad')) if (REPO / 'runs').is_dir() else set()
    out, run_dir = ds_test(scenario, timeout=120)
    assert out.returncode == 2 and run_dir is None, out.stdout + out.stderr
    assert out.stderr.strip().splitlines()[-1].startswith(MISTAKES[mistake][3]), out.stderr
    assert 'Traceback' not in out.stderr
    assert set((REPO / 'runs').glob('*_bad')) == runs


@pytest.mark.slow
def test_shell_script_names_the_node_that_failed_last_and_once(tmp_path):
    """A node that refuses at start-up for a reason no scenario check can see (the bridge, with
    no rig at the address it is given) stops the run with its exit status 2: the nodes stopped
    for it are listed once, with no statuses, tracebacks or report of the empty bag, and its
    reason is the last line of stderr."""
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:   # a port nobody serves
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    out, run_dir = ds_test('--plant', 'rig', '--rig', f'127.0.0.1:{port}',
                           _short_default(tmp_path), timeout=300)
    assert out.returncode == 2, out.stdout + out.stderr
    err = out.stderr.strip().splitlines()
    assert 'the rig at 127.0.0.1' in err[-1] and 'is refused' in err[-1]
    assert err[-2].startswith('ds_test.sh: hardware_bridge exited with status 2 before the end')
    assert not any(word in out.stderr for word in ('status 130', 'Traceback', 'ds-report',
                                                    'Interrupt'))
    assert exit_codes(run_dir)['hardware_bridge'] == ('2', '')


@pytest.mark.slow
@pytest.mark.parametrize('node,how', [('plant_sim', 'sleep'), ('ds_controller', 'gil'),
                                      ('recorder', 'stop')])
def test_a_node_hung_in_its_teardown_is_bounded_named_and_the_bag_intact(tmp_path, node, how):
    """DS_TESTBED_HANG_IN_TEARDOWN makes `node` block once its test is over: `sleep` is ended by
    the node's own watchdog with its exit code (the run passes, with a warning), `gil` (a C call
    holding the GIL, as the Fast DDS hang) by faulthandler's backstop with status 1, `stop`
    (SIGSTOP) only by the script's escalation after its post-test deadline. Each run ends, the
    node is named in exit_codes.txt, and the bag has every frame."""
    post = 25                    # s: the frf_analyzer plots within it on a loaded machine
    scenario = _short_default(tmp_path, SHORT_SINE)
    out, run_dir = ds_test(scenario, timeout=400,
                           env={'DS_TESTBED_HANG_IN_TEARDOWN': f'{node}:{how}',
                                'DS_TEST_POST_DEADLINE': str(post)})
    codes = exit_codes(run_dir)
    code, note = codes.pop(node)
    assert all(c == '0' and not n for c, n in codes.values()), codes
    if how == 'sleep':
        assert out.returncode == 0 and code == '0', out.stderr
        assert 'ended by its own watchdog' in note
        assert f"{node}'s teardown hung after the test" in out.stderr
    elif how == 'gil':
        assert out.returncode == 1 and code == '1', out.stderr
        assert 'ended by its own watchdog' in note
    else:
        assert out.returncode == 1 and code == '137', (code, out.stderr)   # 128 + SIGKILL
        assert note.startswith('stopped by SIGKILL: hung, still running') and \
            f'{node} hung (still running {post} s after the end of the test)' in out.stderr
    result = read_bag(run_dir / 'bag')
    assert result.status == 'finished' and check_bag(run_dir / 'bag') == []
    assert len(result.frames) == len(build_excitation(*resolve_scenario(scenario)[
        'signal_generator']))


def _process_of(sid, name):
    """The PID of the process of session `sid` whose command line runs `name`."""
    from helpers import session_processes
    for pid in session_processes(sid):
        try:
            cmd = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if any(Path(c.decode(errors='replace')).name == name for c in cmd[:2]):
            return pid
    return None


@pytest.mark.slow
@pytest.mark.ros
def test_a_stalled_recorder_slows_the_lockstep_loop_and_loses_nothing(tmp_path):
    """The recorder stopped (SIGSTOP) for 3 s in the middle of a lockstep test through
    ds_test.sh: plant_sim waits for its progress (RECORDER_WINDOW), the run passes and the bag
    has every sample of every loop topic once (before: 551 frames lost on each topic)."""
    with _script_mid_test(tmp_path, 20.0, wait=2.0) as proc:
        recorder = _process_of(proc.pid, 'recorder')
        assert recorder is not None and proc.poll() is None
        os.kill(recorder, signal.SIGSTOP)
        time.sleep(3.0)
        os.kill(recorder, signal.SIGCONT)
        out, err = proc.communicate(timeout=400)
    assert proc.returncode == 0, out + err
    run_dir = run_dir_of(out)
    result = read_bag(run_dir / 'bag')
    assert result.status == 'finished' and check_bag(run_dir / 'bag') == []
    n = len(build_excitation(*resolve_scenario(run_dir / 'scenario.yaml')['signal_generator']))
    assert len(result.frames) == n
    assert int(result.statistics['published']) == n


@pytest.mark.slow
@pytest.mark.ros
def test_nodes_do_not_outlive_a_killed_script(tmp_path):
    """ds_test.sh killed with SIGKILL in the middle of a test (its traps cannot run): every node
    it started gets SIGTERM from the kernel (PR_SET_PDEATHSIG), stops, and the recorder
    closes the bag; nothing of the run is left 30 s later."""
    from helpers import REPO as repo, session_processes
    scenario = _short_default(tmp_path, {'table.type': 'sine', 'table.frequency': 3.0,
                                         'table.amplitude': 1.0, 'table.duration': 60.0,
                                         'table.fade_in': 1.0})
    with start(['bash', repo / 'scripts' / 'ds_test.sh', scenario], stdout=subprocess.PIPE,
               text=True) as proc:
        # in lockstep plant_sim publishes frame k once the recorder has k - RECORDER_WINDOW:
        # past that, the bag has frames (killed at the first frame, a lagging recorder had
        # none yet on a loaded machine)
        assert _first_frame(240.0, RECORDER_WINDOW + 64), 'the graph did not start streaming'
        run_dir = run_dir_of(proc.stdout.readline())
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 30.0
        while session_processes(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = session_processes(proc.pid)
    assert not left, f'left running after the script was killed: {left}'
    result = read_bag(run_dir / 'bag')            # closed: a readable bag, not a salvage
    assert 0 < len(result.frames) < 60 * 1024


@pytest.mark.slow
def test_two_runs_started_together_get_their_own_domain_and_run_directory(tmp_path):
    """Two ds_test.sh started in the same instant, with no ROS_DOMAIN_ID given: each holds a
    free domain of its own (a lock file, not the PID modulo 100) and a run directory of its
    own. Both are refused by the bridge (no rig at the address), which makes them short."""
    import socket
    from helpers import REPO as repo
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    scenario = _short_default(tmp_path)
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    cmd = ['bash', repo / 'scripts' / 'ds_test.sh', '--plant', 'rig', '--rig',
           f'127.0.0.1:{port}', scenario]
    with start(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as a, \
            start(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as b:
        outs = [p.communicate(timeout=300)[0] for p in (a, b)]
    heads = [next(line for line in out.splitlines() if line.startswith('ds_test.sh: scenario'))
             for out in outs]
    run_dirs = {run_dir_of(h) for h in heads}
    domains = {h.split('ROS_DOMAIN_ID=')[1].split(',')[0] for h in heads}
    run_ids = {h.split('run id ')[1].rstrip(')') for h in heads}
    assert len(run_dirs) == 2 and len(domains) == 2 and len(run_ids) == 2, heads
    assert os.environ['ROS_DOMAIN_ID'] not in domains     # the suite's own is held too


@pytest.mark.slow
def test_soak_counts_refused_runs_as_failed_with_their_reason(tmp_path):
    """A run that fails before it has a run directory still counts: the soak goes on to its
    summary (counts, the reason of each failure) and exits 1."""
    before = set((REPO / 'runs').glob('soak_*')) if (REPO / 'runs').is_dir() else set()
    out = run(['bash', REPO / 'scripts' / 'soak.sh', '2', '--set', 'ds_controller:vs.f_hz=-5'],
              240)
    for report in set((REPO / 'runs').glob('soak_*')) - before:
        report.unlink()
    assert out.returncode == 1, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    assert 'finished 0 / failed 2 / hung 0' in lines, out.stdout
    refused = [line for line in lines if line.strip().startswith('failed (exit 2): no run '
                                                                 'directory: ')]
    assert len(refused) == 2 and all("'f_hz' = -5.0 is refused" in line for line in refused)


@pytest.mark.slow
def test_a_failed_test_ends_the_script_with_its_reason_last_and_once(tmp_path):
    """An interlock trip fails the test: the master and the tripped node exit 1 with it, and
    the script says so once, the master's reason as the last line of stderr; the verdict
    (stdout's last line) is that reason, not a complaint about the bag."""
    data = yaml.safe_load(_short_default(tmp_path).read_text())
    data['ds_controller']['ros__parameters'].update({'limit.stroke': 0.01,
                                                     'limit.ramp_time': 0.25})
    scenario = tmp_path / 'trip.yaml'
    scenario.write_text(yaml.safe_dump(data))
    out, run_dir = ds_test(scenario, timeout=300)
    assert out.returncode == 1, out.stdout + out.stderr
    err = out.stderr.strip().splitlines()
    assert err[-2].startswith('ds_test.sh: the test failed (ds_controller, plant_sim exited '
                              'with status 1; logs in ')
    assert err[-1].startswith('    ds_controller: interlock tripped: program command ')
    assert sum('interlock tripped' in line for line in err) == 1, out.stderr
    assert 'exited with status 1 (log' not in out.stderr
    reason = err[-1].strip()
    assert out.stdout.strip().splitlines()[-1] == f'verdict: the test failed: {reason}'
    assert exit_codes(run_dir)['ds_controller'][0] == '1'


@pytest.mark.slow
def test_soak_on_the_wall_clock_runs_plant_sim_on_the_wall_clock(tmp_path):
    """--clock wall reaches plant_sim even though the default scenario sets plant_sim's clock
    in its own section (a node's own line beats /**: the soak ran lockstep so before). Whether
    the synchronous loop keeps its period depends on the machine's load (it trips beside a
    test suite), so only where it ran is asserted: the run's line carries plant_sim's
    wall-clock misses, which only a wall-clock plant has, and the run did not hang."""
    out = run(['bash', REPO / 'scripts' / 'soak.sh', '1', '--clock', 'wall', '--scenario',
               _short_default(tmp_path, SHORT_SINE)], 300)
    for report in (REPO / 'runs').glob('soak_*_short_default_sim_wall.txt'):
        report.unlink()
    assert re.search(r'run 1/1: (finished|failed) \(exit \d+, \d+ s so far\), \d+ ticks '
                     r'missed', out.stdout), out.stdout + out.stderr
    assert 'hung 0' in out.stdout
