"""Helpers shared by the tests: processes that never outlive their test.

Every process a test starts goes through `start` or `run`: it gets a session of its own (so a
script's nodes, each in its own process group under `set -m`, are still found by the session
id), a deadline, and on failure, timeout or the test's end the whole session is killed.
The suite's session fixture (`conftest.py`) checks that nothing it started is left.
"""
import os
import signal
import subprocess
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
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
