"""Benchmark of the three ways to run a scenario, and of the wall-clock loop.

``scripts/benchmark.sh`` (or ``python -m ds_testbed.benchmark``) measures, in one run on this
machine:

1. the default scenario's real-time factor with the in-process runner (no ROS),
2. with the one-process ROS graph and the recorder (EventsExecutor),
3. with separate processes started by ``scripts/ds_test.sh``,
4. ``config/ds_realtime.yaml`` (``clock: wall``, 60 s) in one process: latency from a
   published frame to its valve command (p50/p99/max) and missed ticks,

and writes the results, with the date and the machine, to ``docs/benchmarks.md``. The
real-time factor is test time over the wall time of the loop (first frame to the end of the
test); the wall time with start-up is given beside it. Nothing here is asserted by the tests.
"""
import datetime
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ['main']

REPO = Path(__file__).resolve().parent.parent


def _machine():
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import rclpy  # noqa: F401 - version of the wheel in use
    from importlib.metadata import version
    return (f'{cpu}, {os.cpu_count()} cores, Linux {platform.release()}, Python '
            f'{platform.python_version()}, rclpy {version("ros-jazzy-rclpy")} (Fast DDS), '
            f'numpy {version("numpy")}')


def in_process(scenario):
    from .runner import run_scenario
    run_scenario(scenario)                       # imports and caches
    start = time.perf_counter()
    result = run_scenario(scenario)
    wall = time.perf_counter() - start
    return len(result.frames) / result.fs / wall, wall


def one_process(scenario, bag):
    from .graph import run_graph
    from .recorder import read_bag
    start = time.perf_counter()
    code, _ = run_graph(scenario, bag=bag, timeout=600)
    wall = time.perf_counter() - start
    result = read_bag(bag)
    return code, result, wall


def wall_clock(scenario, bag):
    """Loop nodes in this process, the recorder in its own (as in the lab)."""
    from .graph import run_graph
    from .recorder import read_bag
    recorder = subprocess.Popen([str(Path(sys.executable).parent / 'recorder'), '--ros-args',
                                 '--params-file', str(scenario), '-p', f'output:={bag}'],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        start = time.perf_counter()
        code, _ = run_graph(scenario, timeout=600, external_recorder=True)
        wall = time.perf_counter() - start
        recorder.wait(timeout=60)
    finally:
        if recorder.poll() is None:
            recorder.terminate()
            recorder.wait(timeout=30)
    return code, read_bag(bag), wall


def separate_processes(scenario):
    from .recorder import read_bag
    start = time.perf_counter()
    out = subprocess.run(['bash', str(REPO / 'scripts' / 'ds_test.sh'), str(scenario)],
                         capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - start
    line = next(x for x in out.stdout.splitlines() if x.startswith('ds_test.sh: scenario'))
    run_dir = Path(line.split('-> ')[1].split(' (')[0])
    return out.returncode, read_bag(run_dir / 'bag'), wall


def main(argv=None):
    default = REPO / 'config' / 'ds_default.yaml'
    realtime = REPO / 'config' / 'ds_realtime.yaml'
    rows = []
    print('1/4 in-process runner ...', flush=True)
    rtf, wall = in_process(default)
    rows.append(('in-process runner (no ROS)', f'{rtf:.0f}x', f'{wall:.2f} s', '>= 100x'))
    with tempfile.TemporaryDirectory() as tmp:
        print('2/4 one-process ROS graph with the recorder ...', flush=True)
        code, result, wall = one_process(default, Path(tmp) / 'one')
        rows.append(('one-process ROS graph + recorder',
                     f"{float(result.statistics['real_time_factor']):.2f}x",
                     f'{wall:.2f} s' + ('' if code == 0 else f' (exit {code})'), '>= 5x'))
        print('3/4 separate processes (scripts/ds_test.sh) ...', flush=True)
        code, result, wall = separate_processes(default)
        rows.append(('separate processes + recorder (ds_test.sh)',
                     f"{float(result.statistics['real_time_factor']):.2f}x",
                     f'{wall:.2f} s' + ('' if code == 0 else f' (exit {code})'), '>= 1.5x'))
        print('4/4 wall clock, 60 s, loop in one process ...', flush=True)
        code, result, wall = wall_clock(realtime, Path(tmp) / 'wall')
        stats = result.statistics
    test_s = len(result.frames) / result.fs
    today = datetime.date.today().isoformat()
    machine = _machine()
    lines = [
        '# Benchmarks', '',
        f'Measured {today} on {machine}, by `scripts/benchmark.sh` '
        '(`ds_testbed/benchmark.py`). One run each; the machine was otherwise idle.', '',
        '## Real-time factor of the default scenario', '',
        '`config/ds_default.yaml`: 13 203 samples = 12.9 s of test at 1024 Hz, lockstep. '
        'Real-time factor = test time / wall time of the loop (first frame to end of test); '
        'the wall time of the whole run, with start-up, is beside it.', '',
        '| how | real-time factor | wall time with start-up | target |',
        '|---|---|---|---|']
    lines += [f'| {a} | {b} | {c} | {d} |' for a, b, c, d in rows]
    lines += [
        '', '## Wall clock (`clock: wall`), one process', '',
        f'`config/ds_realtime.yaml`: {test_s:.1f} s at 1024 Hz, plant_sim ticking on the wall '
        'clock; plant_sim, DS controller, hydraulic controller and generator in one process '
        '(EventsExecutor), the recorder in its own process.', '',
        '| status | frame -> valve command latency p50 / p99 / max | missed ticks | samples |',
        '|---|---|---|---|',
        f"| {result.status}{'' if code == 0 else f' (exit {code})'} | "
        f"{stats.get('latency_p50_us', '?')} / {stats.get('latency_p99_us', '?')} / "
        f"{stats.get('latency_max_us', '?')} us | {stats.get('missed', '?')} | "
        f"{len(result.frames)} |", '']
    text = '\n'.join(lines)
    out = REPO / 'docs' / 'benchmarks.md'
    if argv is None or '--no-write' not in argv:
        out.write_text(text + _notes())
        print(f'written: {out}')
    print(text)
    return 0


def _notes():
    path = REPO / 'docs' / 'benchmark_notes.md'
    return ('\n' + path.read_text()) if path.exists() else ''


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
