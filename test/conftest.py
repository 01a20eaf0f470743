"""Shared fixtures. The network rule holds for every test process, with or without ROS."""
import os
import signal
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def _hold_free_domain():
    """The first free ROS domain of 1-100, held for this process's life by a lock file (the
    scheme of scripts/_setup.sh: concurrent suites and scripts never share a domain)."""
    import fcntl
    import random
    import tempfile
    for domain in random.sample(range(1, 101), 100):
        lock = open(os.path.join(tempfile.gettempdir(), f'ds_testbed_domain_{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return str(domain), lock
    raise RuntimeError('no free ROS domain in 1-100 (every ds_testbed_domain_*.lock is held): '
                       'set ROS_DOMAIN_ID')


if not os.environ.get('ROS_DOMAIN_ID'):
    os.environ['ROS_DOMAIN_ID'], _DOMAIN_LOCK = _hold_free_domain()    # held until we exit
os.environ.setdefault('MPLBACKEND', 'Agg')
# every process the suite starts inherits this mark: the session fixture below finds leftovers
os.environ['DS_TESTBED_TEST_SUITE'] = f'{os.getpid()}-{os.urandom(4).hex()}'

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ds_sim.amd import AMDParams  # noqa: E402
from ds_sim.amd_ps import PSParams  # noqa: E402
from ds_controller.hydraulic import HydraulicGains  # noqa: E402

from ds_sim.units import LB_PER_IN  # noqa: E402
LBS_PER_IN = LB_PER_IN         # N*s/m per lb*s/in


def _suite_processes():
    """(pid, command line) of the live processes carrying this suite's mark, but this one and
    its multiprocessing resource tracker (started by a spawned process pool, it exits when
    this process does)."""
    mark = f"DS_TESTBED_TEST_SUITE={os.environ['DS_TESTBED_TEST_SUITE']}".encode()
    found = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        if int(pid) == os.getpid():
            continue
        try:
            with open(f'/proc/{pid}/environ', 'rb') as f:
                environ = f.read().split(b'\0')
            with open(f'/proc/{pid}/stat') as f:
                state, ppid = f.read().rsplit(')', 1)[1].split()[:2]
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                cmdline = f.read().replace(b'\0', b' ').decode(errors='replace').strip()
        except OSError:
            continue
        tracker = int(ppid) == os.getpid() and 'multiprocessing.resource_tracker' in cmdline
        if mark in environ and state != 'Z' and not tracker:
            found.append((int(pid), cmdline))
    return found


@pytest.fixture(scope='session', autouse=True)
def no_process_left():
    """Fails the suite if a process that it started (a node, a script, an emulator) is still
    alive at its end; kills them."""
    yield
    deadline = time.monotonic() + 10.0           # a teardown watchdog's bound, and some
    while _suite_processes() and time.monotonic() < deadline:
        time.sleep(0.2)
    left = _suite_processes()
    for pid, _ in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, 'processes started by the suite still alive at its end (killed): ' + \
        '; '.join(f'{pid}: {cmd}' for pid, cmd in left)


@pytest.fixture
def amd():
    return AMDParams.paper()


@pytest.fixture
def ps():
    return PSParams.paper()


@pytest.fixture(params=[(1, 0), (1, 9)], ids=['knobs1-0', 'knobs1-9'])
def knob_gains(request):
    return HydraulicGains.from_knobs(*request.param)


def assert_sig(actual, expected, digits=3):
    """Equal to `digits` significant digits: within one unit of the last digit of `expected`."""
    actual, expected = np.atleast_1d(actual).astype(float), np.atleast_1d(expected).astype(float)
    assert actual.shape == expected.shape, (actual, expected)
    for a, e in zip(actual, expected):
        unit = 10.0 ** (np.floor(np.log10(abs(e))) - (digits - 1))
        assert abs(a - e) <= unit, f'{a:.6g} != {e:.6g} to {digits} significant digits'
