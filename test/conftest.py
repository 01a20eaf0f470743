"""Shared fixtures. The network rule holds for every test process, with or without ROS.

The markers (registered in setup.cfg; `scripts/test.sh --fast` leaves their tests out):
`ros` for a test that initialises an rclpy context, `process` for one that starts a process,
`slow` for one that takes over 5 s here, with the shared runs it needs. The first two are
enforced: a test that starts rclpy or a process without its marker fails, naming the marker.
"""
import collections
import contextlib
import json
import multiprocessing.process
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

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


# a pytest-xdist worker takes a domain of its own even when one is set: the workers' graphs
# run at the same time and must not see each other's topics
if not os.environ.get('ROS_DOMAIN_ID') or os.environ.get('PYTEST_XDIST_WORKER'):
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


# -- the markers, enforced ------------------------------------------------------------------
_STARTED = {}       # what the running test started: {marker: how}
_PROCESS_EVENTS = {'subprocess.Popen', 'os.fork', 'os.forkpty', 'os.posix_spawn', 'os.spawn',
                   'os.system', 'os.exec'}
_SLOW_S = 5.0


# what a library runs once for its own set-up, not the test: matplotlib lists the fonts with
# fc-list when it builds its font cache (a fresh home directory)
_LIBRARY_HELPERS = {'fc-list'}


def _audit(event, args):
    """An audit hook (PEP 578): every way Python starts a process but multiprocessing's spawn
    (below) raises one of these events."""
    if event in _PROCESS_EVENTS:
        program = args[0] if args[0] is not None or event != 'subprocess.Popen' else args[1][0]
        if os.path.basename(os.fsdecode(program)) not in _LIBRARY_HELPERS:
            _STARTED.setdefault('process', f'{event} {program!r}'[:200])


sys.addaudithook(_audit)
_process_start = multiprocessing.process.BaseProcess.start


def _counted_process_start(self):
    _STARTED.setdefault('process', f'multiprocessing {type(self).__name__}.start()')
    return _process_start(self)


multiprocessing.process.BaseProcess.start = _counted_process_start
try:
    from rclpy.context import Context as _RclpyContext
except ImportError:                         # no rclpy: no test can start it either
    _RclpyContext = None
else:
    _rclpy_init = _RclpyContext.init

    def _counted_rclpy_init(self, *args, **kwargs):
        _STARTED.setdefault('ros', 'rclpy.context.Context.init() (rclpy.init)')
        return _rclpy_init(self, *args, **kwargs)

    _RclpyContext.init = _counted_rclpy_init


def pytest_runtest_logstart(nodeid, location):
    _STARTED.clear()
    _CPU_AT_SETUP[0] = time.process_time()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """A test (its setup, call or teardown, with the shared fixtures it sets up first) that
    started rclpy or a process without the marker fails, saying which; DS_TESTBED_MARKS=FILE
    appends what each test started and took to FILE (JSON lines: wall and this process's CPU
    seconds, setup and call, the CPU time being what an idle machine would take for a test
    that computes in process), to mark new tests."""
    report = yield
    marked = {m.name for m in item.iter_markers()}
    if call.when == 'call' or (call.when == 'teardown' and not item.stash.get(_CHECKED, False)):
        item.stash[_CHECKED] = True
        missing = {k: how for k, how in _STARTED.items() if k not in marked}
        if missing and report.passed:
            report.outcome = 'failed'
            report.longrepr = 'unmarked: ' + '; '.join(
                f'it started {how} but is not marked @pytest.mark.{k}' for k, how in
                sorted(missing.items())) + ' (the markers: setup.cfg; scripts/test.sh --fast ' \
                'runs the tests with none of them)'
    if call.when == 'call':
        item.stash[_SETUP_CALL_S] = item.stash.get(_SETUP_CALL_S, 0.0) + call.duration
    elif call.when == 'setup':
        item.stash[_SETUP_CALL_S] = call.duration
    if call.when == 'teardown':
        took = item.stash.get(_SETUP_CALL_S, 0.0)
        if os.environ.get('DS_TESTBED_MARKS'):
            with open(os.environ['DS_TESTBED_MARKS'], 'a', encoding='utf-8') as log:
                log.write(json.dumps({'test': item.nodeid, 'started': sorted(_STARTED),
                                      'marked': sorted(marked & {'ros', 'process', 'slow'}),
                                      'seconds': round(took, 2), 'cpu_seconds': round(
                                          time.process_time() - _CPU_AT_SETUP[0], 2)})
                          + '\n')
    return report


_CHECKED = pytest.StashKey[bool]()
_CPU_AT_SETUP = [0.0]          # time.process_time() at the running test's start
_SETUP_CALL_S = pytest.StashKey[float]()
_UNMARKED_SLOW = []


_TOOK = {}                     # node id -> its setup and call seconds so far


def pytest_runtest_logreport(report):
    """Setup and call seconds of each test, from its reports: in the process that prints the
    summary, pytest-xdist's controller included (its workers send it their reports)."""
    if report.when in ('setup', 'call'):
        _TOOK[report.nodeid] = _TOOK.get(report.nodeid, 0.0) + report.duration
    elif report.when == 'teardown':
        took = _TOOK.pop(report.nodeid, 0.0)
        if took > _SLOW_S and 'slow' not in report.keywords:
            _UNMARKED_SLOW.append((report.nodeid, took))


def pytest_terminal_summary(terminalreporter):
    """Tests over 5 s without `slow` (not a failure: a loaded machine makes any test slow)."""
    if _UNMARKED_SLOW:
        terminalreporter.write_sep('-', f'over {_SLOW_S:g} s but not marked slow (idle, mark '
                                        'them; under load, the load)')
        for nodeid, took in _UNMARKED_SLOW:
            terminalreporter.write_line(f'{took:6.1f} s  {nodeid}')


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


# -- pytest-xdist: the tests that share a run, in one worker ------------------------------
# scripts/test.sh runs the suite over pytest-xdist workers with `--dist loadgroup`. Its own
# loadgroup (the xdist_group mark) is a no-op under pytest 9 (it renames the node ids through
# an attribute pytest 9 no longer reads), so the scheduler is this file's: the tests that
# share a module or session fixture of this folder (connected through the fixtures they use)
# are one unit of work, run by one worker, so that each shared run is made once; every other
# test is a unit of its own. The workers, which collect, write the groups to a file the
# controller's scheduler reads. Fixtures too cheap to be worth a worker's queue are not
# shared runs: their tests spread, each worker making its own.
_TESTS = Path(__file__).resolve().parent
_NOT_SHARED_RUNS = {'no_process_left',                        # autouse: every test has it
                    'sine', 'sine_on_target', 'fig334', 'example'}     # a file, a signal
if not os.environ.get('PYTEST_XDIST_WORKER'):                         # the controller
    os.environ['DS_TESTBED_XDIST_GROUPS'] = os.path.join(
        tempfile.gettempdir(), f'ds_testbed_groups_{os.getpid()}.json')


def pytest_unconfigure(config):
    """The controller removes the groups' file the workers wrote."""
    if not os.environ.get('PYTEST_XDIST_WORKER'):
        with contextlib.suppress(FileNotFoundError):
            os.remove(os.environ['DS_TESTBED_XDIST_GROUPS'])


def _shared_run_groups(items):
    """{node id: group} of the tests that share a run (see above)."""
    import inspect
    parent = {}

    def root(key):
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    shared_of = {}
    for item in items:
        info = getattr(item, '_fixtureinfo', None)
        shared = []
        for name in (info.names_closure if info else ()):
            for fixture in info.name2fixturedefs.get(name, ())[-1:]:
                if fixture.scope in ('module', 'session') and name not in _NOT_SHARED_RUNS \
                        and Path(inspect.getfile(fixture.func)).resolve().parent == _TESTS:
                    shared.append(f'{fixture.baseid}::{name}')
        shared_of[item.nodeid] = shared
        for other in shared[1:]:
            parent[root(other)] = root(shared[0])
    return {nodeid: root(shared[0]) for nodeid, shared in shared_of.items() if shared}


def pytest_collection_modifyitems(config, items):
    """In a worker: the groups to the controller's file, and the tests in the order they
    are to be handed out (the scheduler keeps it): the shared runs first, the largest group
    first, then the tests marked slow, then the rest, so that the last minutes of the suite
    are not one long test on one worker while the others idle."""
    path = os.environ.get('DS_TESTBED_XDIST_GROUPS')
    if not (os.environ.get('PYTEST_XDIST_WORKER') and path):
        return
    groups = _shared_run_groups(items)
    size = collections.Counter(groups.values())
    items.sort(key=lambda item: (0, -size[groups[item.nodeid]], groups[item.nodeid])
               if item.nodeid in groups else (1 if item.get_closest_marker('slow') else 2,))
    scratch = f"{path}.{os.environ['PYTEST_XDIST_WORKER']}"
    with open(scratch, 'w', encoding='utf-8') as stream:
        json.dump(groups, stream)
    os.replace(scratch, path)


def pytest_xdist_make_scheduler(config, log):
    if config.getvalue('dist') != 'loadgroup':
        return None
    from xdist.scheduler import LoadScopeScheduling

    class SharedRunScheduling(LoadScopeScheduling):
        """LoadScopeScheduling whose scopes are the shared-run groups, and every other test
        one of its own."""
        groups = None

        def _split_scope(self, nodeid):
            if self.groups is None:
                try:
                    with open(os.environ['DS_TESTBED_XDIST_GROUPS'], encoding='utf-8') as f:
                        self.groups = json.load(f)
                except (KeyError, OSError, ValueError):
                    self.groups = {}
            return self.groups.get(nodeid, nodeid)

    config.option.loadscopereorder = False          # the workers' order (above)
    return SharedRunScheduling(config, log)


# -- runs shared by the tests that only read them (copy a bag before writing into it) --------
@pytest.fixture(scope='session')
def short_default(tmp_path_factory):
    """The default scenario on a shortened record (El Centro compressed 3x, 0.25 s of pre-roll
    and 0.5 s of post-roll)."""
    from helpers import scenario_file
    return scenario_file(tmp_path_factory.mktemp('short_default'),
                         signal_generator={'table.post_roll': 0.5, 'table.pre_roll': 0.25})


@pytest.fixture(scope='session')
def short_default_runs(short_default, tmp_path_factory):
    """`short_default` through the node graph twice: `bag` in this process with the
    frf_analyzer writing into `live` (`nodes`: the graph's nodes, torn down), and `cli_bag` by
    ds-graph --bag in a process of its own (`cli`: its completed process)."""
    import sys
    from types import SimpleNamespace
    from ds_testbed.nodes.graph import run_graph
    from helpers import run
    tmp = tmp_path_factory.mktemp('short_default_runs')
    code, nodes = run_graph(short_default, bag=tmp / 'bag', analyzer=tmp / 'live', timeout=300)
    assert code == 0
    cli = run([Path(sys.executable).parent / 'ds-graph', short_default, '--bag', tmp / 'cli'],
              300)
    return SimpleNamespace(bag=tmp / 'bag', live=tmp / 'live', nodes=nodes, cli=cli,
                           cli_bag=tmp / 'cli')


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
