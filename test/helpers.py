"""Helpers shared by the tests: processes that never outlive their test, scenario files, and
bags written without ROS.

Every process a test starts goes through `start` or `run`: it gets a session of its own (so a
script's nodes, each in its own process group under `set -m`, are still found by the session
id), a deadline, and on failure, timeout or the test's end the whole session is killed.
The suite's session fixture (`conftest.py`) checks that nothing it started is left.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from ds_sim.soil import G
from ds_testbed import bag, topics
from ds_testbed.bag import BagWriter
from ds_testbed.timing import sample_time_ns

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config'
# set in every process the suite starts (inherited): how the session fixture finds leftovers
SUITE_MARK = 'DS_TESTBED_TEST_SUITE'


def session_processes(sid):
    """PIDs of the live processes of session `sid` (zombies excluded)."""
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(')') + 2:].split()     # after "pid (comm) "
        if fields[0] != 'Z' and int(fields[3]) == sid:
            pids.append(int(entry.name))
    return pids


def kill_session(sid, grace=2.0):
    """SIGTERM to every process of session `sid`, then SIGKILL to what is left after `grace` s."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in session_processes(sid):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + grace
        while session_processes(sid) and time.monotonic() < end:
            time.sleep(0.05)
        if not session_processes(sid):
            return


class Started(subprocess.Popen):
    """A Popen in a session of its own; leaving the `with` block kills the whole session."""

    def __init__(self, cmd, **kwargs):
        kwargs.setdefault('env', os.environ.copy())
        super().__init__(cmd, start_new_session=True, **kwargs)

    def __exit__(self, *exc):
        kill_session(self.pid)
        return super().__exit__(*exc)


def start(cmd, **kwargs):
    """Start `cmd` (a list) in its own session; use as a context manager."""
    return Started([str(c) for c in cmd], **kwargs)


def run(cmd, timeout, **kwargs):
    """`subprocess.run(cmd, capture_output=True, text=True)` with a deadline of `timeout` s;
    the process's whole session is killed when it returns, fails or times out."""
    with start(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
               **kwargs) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            kill_session(proc.pid)
            out, err = proc.communicate()
            raise AssertionError(f'{cmd} still running after {timeout} s (killed)\n'
                                 f'{out}\n{err}') from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def uncompiled(code, inputs, tmp_path, timeout=600):
    """The outputs of `code` (Python reading an input array from the .npy file sys.argv[1]
    and saving its outputs to sys.argv[2]) run in a process of its own with the compiled
    kernels uncompiled (NUMBA_DISABLE_JIT=1, `ds_sim.kernels`)."""
    np.save(tmp_path / 'inputs.npy', inputs)
    out = run([sys.executable, '-c', code, tmp_path / 'inputs.npy', tmp_path / 'outputs.npy'],
              timeout, env={**os.environ, 'NUMBA_DISABLE_JIT': '1'})
    assert out.returncode == 0, out.stderr
    return np.load(tmp_path / 'outputs.npy')


def ds_test(*args, timeout=600, env=None):
    """`scripts/ds_test.sh ARGS` under `run`; returns (completed process, run directory)."""
    out = run(['bash', REPO / 'scripts' / 'ds_test.sh', *args], timeout,
              env={**os.environ, **(env or {})})
    return out, run_dir_of(out.stdout)


def run_dir_of(stdout):
    """The run directory that ds_test.sh announced on its stdout, or None."""
    return next((Path(line.split('-> ')[1].split(' (')[0]) for line in stdout.splitlines()
                 if line.startswith('ds_test.sh: scenario')), None)


def exit_codes(run_dir):
    """exit_codes.txt as {node: (status, note)}."""
    codes = {}
    for line in (Path(run_dir) / 'exit_codes.txt').read_text().splitlines():
        node, code, *note = line.split(maxsplit=2)
        codes[node] = (code, note[0] if note else '')
    return codes


# the five mistakes of a first hour (issue 17): a typo, a negative mass, an fs mismatch, an
# unstable VS, a missing file; each as (node, parameter, value, the last line of stderr)
MISTAKES = {
    'typo': ('ds_controller', 'vs.f_hzz', 5.0,
             "error: parameter 'vs.f_hzz' = 5.0 is refused: allowed a key of a 'one_dof' VS: "
             "['f_hz', 'zeta', 'mass']"),
    'negative mass': ('ds_controller', 'vs.mass', -1.0,
                      "error: parameter 'mass' = -1.0 is refused: allowed > 0"),
    'fs mismatch': ('plant_sim', 'fs', 2048.0, "error: parameter 'fs' = {'plant_sim': 2048.0"),
    'unstable VS': ('ds_controller', 'vs.zeta', -0.1,
                    "error: parameter 'zeta' = -0.1 is refused: allowed >= 0"),
    'missing file': ('plant_sim', 'testbed_file', '/nonexistent/testbed.yaml',
                     "error: parameter 'testbed_file' = '/nonexistent/testbed.yaml' is refused: "
                     "allowed a readable testbed YAML file (No such file or directory)"),
}


def mistaken_scenario(tmp_path, mistake):
    """The default scenario with one of `MISTAKES`."""
    node, name, value, _ = MISTAKES[mistake]
    data = yaml.safe_load((REPO / 'config' / 'ds_default.yaml').read_text())
    data[node]['ros__parameters'][name] = value
    scenario = tmp_path / 'bad.yaml'
    scenario.write_text(yaml.safe_dump(data))
    return scenario


# -- scenario files --------------------------------------------------------------------------
def scenario_file(tmp_path, base='ds_default.yaml', name='s.yaml', **sections):
    """`base` (a file of config/, or a path) with {node: {param: value}} merged into its
    sections, written to tmp_path / name."""
    data = yaml.safe_load((CONFIG / base).read_text())
    for node, params in sections.items():
        data.setdefault(node, {'ros__parameters': {}})
        body = data[node]['ros__parameters'] or {}
        body.update(params)
        data[node]['ros__parameters'] = body
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def short_free_vibration(duration, pre_roll, post_roll, kicks, kick_amplitude):
    """config/sfsi_free_vibration.yaml shortened: one shaking of 3 Hz at 0.2 g (`duration`
    [s], fades of 0.25 s, `pre_roll` and `post_roll` of quiet) and one 8 Hz cycle of the AMD
    of `kick_amplitude` [m] per (pre_roll, post_roll) of `kicks`, one after the other."""
    data = yaml.safe_load((CONFIG / 'sfsi_free_vibration.yaml').read_text())
    table = {'type': 'harmonic', 'frequency': 3.0, 'amplitude': 0.2 * G, 'duration': duration,
             'fade_in': 0.25, 'fade_out': 0.25, 'pre_roll': pre_roll, 'post_roll': post_roll}
    excitation = {'table.type': 'sequence', 'reference.type': 'sequence',
                  **{f'table.segment1.{k}': v for k, v in table.items()}}
    for i, (pre, post) in enumerate(kicks, 1):
        kick = {'type': 'sine', 'frequency': 8.0, 'amplitude': kick_amplitude, 'cycles': 1,
                'pre_roll': pre, 'post_roll': post}
        excitation.update({f'reference.segment{i}.{k}': v for k, v in kick.items()})
    data['signal_generator']['ros__parameters'] = excitation
    return data


# -- bags without ROS: messages serialised by rosbags, as the recorder writes them ------------
TS = bag.typestore()
T = TS.types
CHANNELS = ('lvdt', 'delta_p', 'amd_accel', 'ps_accel', 'table_accel', 'valve_command',
            'load_cell')
LOOP = {'history': 'keep_last', 'depth': 1000, 'reliability': 'reliable',
        'durability': 'volatile'}
CONF = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
        'durability': 'transient_local'}


def _time(ns):
    return T['builtin_interfaces/msg/Time'](*divmod(int(ns), 1_000_000_000))


def _header(ns, frame_id=''):
    return T['std_msgs/msg/Header'](_time(ns), frame_id)


def joint_state(ns, names, position, velocity=(), effort=(), frame_id=''):
    msg = T['sensor_msgs/msg/JointState'](_header(ns, frame_id), list(names),
                                          np.asarray(position, float),
                                          np.asarray(velocity, float), np.asarray(effort, float))
    return TS.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def string(text):
    return TS.serialize_cdr(T['std_msgs/msg/String'](text), 'std_msgs/msg/String')


def diagnostics(name, message, values):
    kv = [T['diagnostic_msgs/msg/KeyValue'](str(k), str(v)) for k, v in values.items()]
    status = T['diagnostic_msgs/msg/DiagnosticStatus'](0, name, message, 'ds_testbed', kv)
    arr = T['diagnostic_msgs/msg/DiagnosticArray'](_header(0), [status])
    return TS.serialize_cdr(arr, 'diagnostic_msgs/msg/DiagnosticArray')


def config(node, spec, params, groups=None):
    return string(yaml.safe_dump({'node': node, 'spec': spec, 'params': params,
                                  'groups': groups or {}}, sort_keys=False))


def frame_values(k):
    return np.arange(len(CHANNELS)) * 0.5 + 0.001 * k


def write_test_bag(path, n, fs, command_every=1, skip=(), master='plant_sim',
                   state='finished'):
    """A bag like the recorder's: n sensor frames (minus `skip`), commands, configs, statuses."""
    t = time.time_ns()
    with BagWriter(path) as w:
        for topic, qos in ((topics.SENSORS, LOOP), (topics.PROGRAM_COMMAND, LOOP),
                           (topics.CONFIG, CONF), (topics.DIAGNOSTICS, LOOP),
                           (topics.CLOCK, LOOP)):
            w.add_topic(topic, topics.TOPIC_TYPES[topic], qos)
        w.write(topics.CONFIG, t, config('plant_sim', 'plant_sim', {'fs': fs, 'plant': 'amd_ps'},
                                           {'amd': {'proof_mass': 1.5}}))
        w.write(topics.CONFIG, t + 1, config('ds_controller', 'ds_controller',
                                               {'fs': fs, 'controller': 'tf'},
                                               {'vs': {'f_hz': 2.0}}))
        for k in range(n):
            if k in skip:
                continue
            ns = sample_time_ns(k, fs)
            w.write(topics.SENSORS, t + 10 + 3 * k, joint_state(ns, CHANNELS, frame_values(k)))
            w.write(topics.CLOCK, t + 11 + 3 * k,
                    TS.serialize_cdr(T['rosgraph_msgs/msg/Clock'](_time(ns)),
                                     'rosgraph_msgs/msg/Clock'))
            if k % command_every == 0:
                w.write(topics.PROGRAM_COMMAND, t + 12 + 3 * k,
                        joint_state(ns, ['amd'], [-1e-3 * k]))
            if k == n // 2:
                w.write(topics.DIAGNOSTICS, t + 12 + 3 * k,
                        diagnostics('ds_controller', 'loop ok', {'samples': k}))
        if master:
            w.write(topics.DIAGNOSTICS, t + 10 + 3 * n,
                    diagnostics(master, f'test {state}', {'test_state': state}))
    return path
