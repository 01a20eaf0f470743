"""Benchmark of the three ways to run a scenario, and of the wall-clock loop.

``scripts/benchmark.sh`` (or ``python -m ds_testbed.benchmark``) measures, in one run on this
machine:

1. the default scenario's real-time factor with the in-process runner (no ROS; the fastest of
   three runs),
2. with the one-process ROS graph and the recorder (EventsExecutor),
3. with separate processes started by ``scripts/ds_test.sh``,
4. ``config/ds_realtime.yaml`` (``clock: wall``, 60 s) in one process: latency from a
   published frame to its valve command (p50/p99/max) and missed ticks,
5. the same scenario on the rig side: hardware_bridge against the DAQ emulator (its own
   process), with the DS controller in the bridge's process and in a process of its own: latency
   from a frame's arrival to its command leaving the bridge, and the ticks where the rig had no
   fresh command (``--rig-only`` runs this one alone and rewrites only its section),
6. the laminar box of chapter 5: ``config/sfsi_rigid.yaml`` in process and through the
   one-process graph, ``scripts/sfsi.sh``, 60 s on the wall clock beside the AMD on the PS of
   4., and its cost per sample as the soil's layers and the piles grow (``--box-only`` runs
   this one alone and rewrites only its section),

and writes the results, with the date and the machine, to ``docs/benchmarks.md``. The
real-time factor is test time over the wall time of the loop (first frame to the end of the
test); the wall time with start-up is given beside it. Nothing here is asserted by the tests.
"""
import datetime
import json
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
    from importlib.metadata import version
    return (f'{cpu}, {os.cpu_count()} cores, Linux {platform.release()}, Python '
            f'{platform.python_version()}, rclpy {version("ros-jazzy-rclpy")} (Fast DDS), '
            f'numpy {version("numpy")}')


def in_process(scenario, repeats=3):
    """Real-time factor and wall time of the fastest of `repeats` runs (after one that warms
    the imports and caches): a single run of a fraction of a second is at the mercy of the
    scheduler."""
    from .runner import run_scenario
    run_scenario(scenario)
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = run_scenario(scenario)
        walls.append(time.perf_counter() - start)
    return len(result.frames) / result.fs / min(walls), min(walls)


def one_process(scenario, bag):
    from .nodes.graph import run_graph
    from .bag import read_bag
    start = time.perf_counter()
    code, _ = run_graph(scenario, bag=bag, timeout=600)
    wall = time.perf_counter() - start
    result = read_bag(bag)
    return code, result, wall


def _stop(proc):
    """End a process this benchmark started: SIGTERM, then SIGKILL after 10 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _start_recorder(scenario, bag, run_id):
    """The recorder in its own process (as in the lab), of the run `run_id` (``run_id:=ID``);
    at normal priority even when this process runs at real-time priority, as
    scripts/ds_test.sh runs it (only the loop's processes at SCHED_FIFO)."""
    normal = ['chrt', '-o', '0'] if os.sched_getscheduler(0) in (os.SCHED_FIFO,
                                                                 os.SCHED_RR) else []
    return subprocess.Popen(normal + [str(Path(sys.executable).parent / 'recorder'),
                                      '--ros-args', '--params-file', str(scenario), '-p',
                                      f'output:={bag}', '-p', run_id],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def wall_clock(scenario, bag, overrides=()):
    """Loop nodes in this process, the recorder in its own (as in the lab); `overrides`:
    ``name:=value`` for every node."""
    from .nodes.graph import run_graph
    from .bag import read_bag
    from .nodes.ros_common import new_run_id
    run_id = f'run_id:={new_run_id()}'
    recorder = _start_recorder(scenario, bag, run_id)
    try:
        start = time.perf_counter()
        code, _ = run_graph(scenario, overrides=(run_id, *overrides), timeout=600,
                            external_recorder=True)
        wall = time.perf_counter() - start
        recorder.wait(timeout=60)
    finally:
        _stop(recorder)
    return code, read_bag(bag), wall


def separate_processes(scenario, *options):
    from .bag import read_bag
    start = time.perf_counter()
    out = subprocess.run(['bash', str(REPO / 'scripts' / 'ds_test.sh'), *options,
                          str(scenario)], capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - start
    line = next(x for x in out.stdout.splitlines() if x.startswith('ds_test.sh: scenario'))
    run_dir = Path(line.split('-> ')[1].split(' (')[0])
    return out.returncode, read_bag(run_dir / 'bag'), wall


RIG_HEADING = '## Hardware bridge + DAQ emulator (rig side, 1024 Hz)'
# measured, not tripped: the bridge's limits on misses in a row and on the command rate are
# lifted for the benchmark (after a stall of this process the next command jumps, and the
# bridge would rightly trip: docs/daq_protocol.md section 5): bench mode
RIG_MEASURE = {'max_missed': 100000000, 'limit.rate': 1000.0, 'bench_mode': True}


def rig_one_process(scenario, bag):
    """Bridge, DS controller and generator in this process, the recorder and the emulator in
    their own."""
    from .daq_emulator import start_emulator
    from .nodes.graph import run_rig_graph
    from .bag import read_bag
    from .nodes.ros_common import new_run_id
    emulator, port = start_emulator(scenario)
    run_id = f'run_id:={new_run_id()}'
    recorder = _start_recorder(scenario, bag, run_id)
    try:
        code = run_rig_graph(scenario, port, timeout=600, overrides=(
            run_id, 'with_recorder:=true', *(f'hardware_bridge:{k}:={v}'
                                     for k, v in RIG_MEASURE.items())))
        recorder.wait(timeout=60)
        emulator.wait(timeout=60)
    finally:
        for proc in (recorder, emulator):
            _stop(proc)
    return code, read_bag(bag)


def rig_rows(scenario, tmp):
    """The rig latency benchmark: rows of the table in `rig_section`."""
    import yaml
    rows = []
    print('rig 1/2 bridge + DS controller in one process ...', flush=True)
    rows.append(('bridge, DS controller, generator in one process',
                 *rig_one_process(scenario, Path(tmp) / 'rig_one')))
    print('rig 2/2 separate processes (scripts/ds_test.sh --plant rig) ...', flush=True)
    data = yaml.safe_load(Path(scenario).read_text())
    data['hardware_bridge'] = {'ros__parameters': dict(RIG_MEASURE)}
    separate = Path(tmp) / Path(scenario).name
    separate.write_text(yaml.safe_dump(data))
    code, result, _ = separate_processes(separate, '--plant', 'rig')
    rows.append(('every node in its own process (ds_test.sh --plant rig)', code, result))
    return rows


def rig_section(scenario, rows, when=''):
    lines = [
        RIG_HEADING, '',
        when + f'`{Path(scenario).relative_to(REPO)}` through `hardware_bridge` and the DAQ '
        'emulator (its own process, UDP on 127.0.0.1, analog loop at 8 x fs); the recorder in its '
        'own process. Latency: a sensor frame received by the bridge -> its program command sent '
        'to the rig. Missed: ticks where the rig applied no fresh command (it holds the last; '
        'the bridge trips after `max_missed` in a row; that limit and the command-rate limit '
        'are lifted here to measure, in bench mode). '
        'Analysis: `docs/daq_protocol.md`.', '',
        '| how | status | latency p50 / p99 / max | missed ticks | late commands | samples |',
        '|---|---|---|---|---|---|']
    for how, code, result in rows:
        st = result.statistics
        lines.append(
            f"| {how} | {_status_cell(result, code)} | {_tail_cell(st)} | "
            f"{st.get('missed', '?')} | {st.get('late_commands', '?')} | {len(result.frames)} |")
    missed = [int(r.statistics.get('missed', 0)) / max(1, len(r.frames)) for _, _, r in rows]
    p50 = [r.statistics.get('latency_p50_us', '?') for _, _, r in rows]
    return lines + [
        '', f'Ticks without a fresh command: {", ".join(f"{100 * m:.1f} %" for m in missed)}'
        ' (target: none). The rig\'s budget is one period (977 us) from sending frame k to '
        'having command k; the path inside the bridge (frame received -> published -> the DS '
        f'controller\'s answer taken -> command sent) has a median of {" / ".join(p50)} us, '
        'and the scheduling tail of Python processes on shared vCPUs takes the rest of the '
        'margin. Fixes, by effect: a target that applies command k at tick k+2 (two samples of '
        'I/O latency; the DS loop tolerates about 4, `docs/daq_protocol.md` section 5), which '
        'doubles the budget; the bridge and the DS controller in C++ (rclcpp), or the '
        'controller\'s filter in the bridge\'s process without a DDS hop; real-time priority '
        'and isolated cores on the lab PC.', '']


def _status_cell(result, code):
    """A table's status cell: the run's status, and its exit code when not 0."""
    return f"{result.status}{'' if code == 0 else f' (exit {code})'}"


def _tail_cell(stats):
    """A table's latency cell from a master's final statistics: p50 / p99 / max [us]."""
    return ' / '.join(stats.get(f'latency_{q}_us', '?') for q in ('p50', 'p99', 'max')) + ' us'


def _with_section(text, heading, section):
    """`text` (docs/benchmarks.md) with its section under `heading` (the line it starts)
    replaced by `section`, or inserted before the notes."""
    lines = text.split('\n')
    i = next((n for n, x in enumerate(lines) if x.startswith(heading)), None)
    if i is not None:
        j = next((n for n in range(i + 1, len(lines)) if lines[n].startswith('## ')),
                 len(lines))
        return '\n'.join(lines[:i] + section + lines[j:])
    j = next((n for n, x in enumerate(lines) if x.startswith('## Where the time goes')),
             len(lines))
    return '\n'.join(lines[:j] + section + lines[j:])


BOX_HEADING = '## The laminar box (chapter 5)'
BOX = REPO / 'config' / 'sfsi_rigid.yaml'
# measured, not tripped: plant_sim's limit on misses in a row and the DS controller's on the
# command's rate and force lifted, in bench mode (on this shared machine a stall of 100 ms, or
# the jump of the command after it, ended both plants' runs before their misses were counted)
BOX_MEASURE = ('plant_sim:max_missed:=100000', 'ds_controller:bench_mode:=true',
               'ds_controller:limit.rate:=1000.0', 'ds_controller:limit.force:=1000000.0')
LAYERS = (16, 31, 62)
PILES = (1, 6, 12)


def _box_on_the_wall_clock(tmp):
    """config/sfsi_ds_2dof.yaml (the closed-loop DS on the laminar box) on the wall clock for
    61 s, as long as config/ds_realtime.yaml."""
    import yaml
    data = yaml.safe_load((REPO / 'config' / 'sfsi_ds_2dof.yaml').read_text())
    data['/**']['ros__parameters']['clock'] = 'wall'
    data['signal_generator']['ros__parameters']['table.duration'] = 58.5
    path = Path(tmp) / 'sfsi_ds_2dof_wall.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


WALL_PAIRS = 3         # pairs of wall-clock runs per priority: the misses vary 2-3x run to run


def wall_pair(tmp, pairs=WALL_PAIRS):
    """The AMD on the PS and the laminar box, 60 s each on the wall clock (`wall_clock`,
    misses counted, not tripped: BOX_MEASURE), `pairs` times, the order alternating (AMD first,
    then box first, ...): [(pair, plant, scenario, stats, samples, exit)]."""
    plants = [('AMD on the PS', REPO / 'config' / 'ds_realtime.yaml'),
              ('laminar box', _box_on_the_wall_clock(tmp))]
    rows = []
    for pair in range(1, pairs + 1):
        for plant, scenario in plants if pair % 2 else plants[::-1]:
            code, result, _ = wall_clock(scenario, Path(tmp) / f"{plant.replace(' ', '_')}{pair}",
                                         BOX_MEASURE)
            rows.append((pair, plant, str(scenario), result.statistics, len(result.frames),
                         _status_cell(result, code)))
    return rows


RT_PRIORITY = 20       # as scripts/ds_test.sh runs the loop's processes on the wall clock


def wall_pair_at_real_time(tmp):
    """`wall_pair` in a process at real-time priority (SCHED_FIFO RT_PRIORITY, one BLAS
    thread, the recorder at normal priority: as ds_test.sh), or [] where this user may not
    set it."""
    if subprocess.run(['chrt', '-f', str(RT_PRIORITY), 'true'],
                      capture_output=True).returncode != 0:
        return []
    env = dict(os.environ, OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1',
               MKL_NUM_THREADS='1')
    out = subprocess.run(['chrt', '-f', str(RT_PRIORITY), sys.executable, '-m',
                          'ds_testbed.benchmark', '--wall-pair', str(Path(tmp) / 'rt')],
                         capture_output=True, text=True, timeout=300 * WALL_PAIRS, env=env)
    if out.returncode != 0:
        raise RuntimeError(f'the wall-clock pairs at real-time priority failed: {out.stderr}')
    return json.loads(out.stdout.splitlines()[-1])


def _pairs_summary(priority, rows):
    """'<priority>: box <= AMD in i of n pairs, misses box / AMD: a / b' of `wall_pair`'s rows."""
    missed = {}
    for pair, plant, _, st, _, _ in rows:
        missed.setdefault(plant, {})[pair] = int(st.get('missed', 0))
    box, amd = missed['laminar box'], missed['AMD on the PS']
    held = sum(box[p] <= amd[p] for p in box)
    return (f'{priority}: box <= AMD in {held} of {len(box)} pairs, misses box / AMD '
            f'{sum(box.values())} / {sum(amd.values())}')


def box_cost(layers=LAYERS, piles=PILES, seconds=2.0):
    """Rows (layers, piles, pile nodes, DOFs, p-y springs, sub-steps, us per sample): the
    laminar box alone (`LaminarBox.step`, the fastest of three runs of `seconds` of a 3 Hz,
    0.1 g base harmonic, the AMD held) as the model grows: the soil in more or fewer layers
    of the same depth, more or fewer piles, at the fewest sub-steps (>= 12) that are stable."""
    import numpy as np
    from ds_sim.amd import AMDParams
    from ds_sim.laminar_box import LaminarBox, PileParams
    from ds_sim.params import ParameterError
    from ds_sim.soil import G, SoilParams
    a_g = 0.1 * G * np.sin(2 * np.pi * 3.0 * np.arange(int(seconds * 1024)) / 1024.0)
    rows = []
    for n, count in [(n, 6) for n in layers] + [(31, c) for c in piles if c != 6]:
        soil, pile = SoilParams(layer_thickness=SoilParams().depth / n), PileParams(count=count)
        for substeps in range(12, 200):
            try:
                box = LaminarBox(soil, pile, AMDParams(), 1024.0, substeps)
                break
            except ParameterError as error:
                if error.name != 'substeps':
                    raise
        walls = []
        for _ in range(3):
            box.reset()
            start = time.perf_counter()
            for a in a_g:
                box.step((0.0, a))
            walls.append(time.perf_counter() - start)
        rows.append((n, count, len(box.pile_depth), len(box.mass), len(box._py_nodes),
                     substeps, min(walls) / len(a_g) * 1e6))
    return rows


def _python_speed():
    """How fast this machine runs Python now: the seconds of a loop of 10^7 additions, and the
    load average over the last minute."""
    start, total = time.perf_counter(), 0
    for i in range(10 ** 7):
        total += i
    return time.perf_counter() - start, os.getloadavg()[0]


def box_section(tmp, when=''):
    """The laminar box: in process, through the one-process graph, scripts/sfsi.sh, on the
    wall clock beside the AMD on the PS (`config/ds_realtime.yaml`), and its cost as the
    model grows."""
    speed = [_python_speed()]
    print('laminar box 1/5 in process ...', flush=True)
    rtf, wall = in_process(BOX)
    test_s = rtf * wall
    print('laminar box 2/5 one-process ROS graph with the recorder ...', flush=True)
    code, result, graph_wall = one_process(BOX, Path(tmp) / 'box_graph')
    graph = f"{float(result.statistics['real_time_factor']):.2f}x"
    print('laminar box 3/5 scripts/sfsi.sh ...', flush=True)
    start = time.perf_counter()
    sfsi = subprocess.run(['bash', str(REPO / 'scripts' / 'sfsi.sh'), '--out',
                           str(Path(tmp) / 'sfsi')], capture_output=True, text=True,
                          timeout=1800)
    sfsi_wall = time.perf_counter() - start
    print('laminar box 4/5 the wall clock: the AMD on the PS, then the laminar box ...',
          flush=True)
    clocked = wall_pair(tmp)
    print('laminar box 4b/5 the same at real-time priority ...', flush=True)
    at_rt = wall_pair_at_real_time(tmp)
    print('laminar box 5/5 cost as the model grows ...', flush=True)
    cost = box_cost()
    speed.append(_python_speed())
    lines = [
        BOX_HEADING, '',
        when + 'A pure-Python loop of 10^7 additions took {:.2f} s before and {:.2f} s after, '
        'the load average {:.1f} and {:.1f}. '.format(*(x for pair in zip(*speed) for x in pair)) +
        f'`config/{BOX.name}`: {test_s:.1f} s of test, soil (31 layers), six piles with the '
        'pile-soil gap (C_d 0.3) and the cap at 12 sub-steps per sample, the AMD, the MTS loop '
        'and the DS controller (off); the sub-steps in compiled kernels (numba, '
        '`ds_sim/kernels.py`).', '',
        '| how | real-time factor | wall time | per sample | target |', '|---|---|---|---|---|',
        f'| in-process runner (no ROS), fastest of 3 | {rtf:.2f}x | {wall:.2f} s | '
        f'{wall / (test_s * 1024) * 1e6:.0f} us | >= 4x |',
        f"| one-process ROS graph + recorder, lockstep | {graph} | {graph_wall:.2f} s with "
        f"start-up{'' if code == 0 else f' (exit {code})'} | – | >= 1x |",
        f"| `scripts/sfsi.sh`: six tests (ds-graph) and ds-analyze | – | {sfsi_wall:.0f} s"
        f"{'' if sfsi.returncode == 0 else f' (exit {sfsi.returncode})'} | – | <= 180 s |", '',
        f'On the wall clock at 1024 Hz, {WALL_PAIRS} pairs per priority in this run, the order '
        'alternating: plant_sim, DS controller, hydraulic controller and generator in one '
        'process, the recorder in its own at normal priority (as scripts/ds_test.sh), '
        '`max_missed` and the DS interlock\'s rate and force limits lifted to count every miss '
        '(bench mode); the laminar box under '
        '`config/sfsi_ds_2dof.yaml` (the DS of a 2-DOF superstructure on the cap, the gap in '
        'the piles) with '
        '`clock: wall` and 58.5 s of shaking.', '',
        '| pair | plant | priority | status | frame -> valve command latency p50 / p99 / max | '
        'missed ticks | samples |', '|---|---|---|---|---|---|---|']
    for priority, rows in (('normal', clocked), (f'SCHED_FIFO {RT_PRIORITY}', at_rt)):
        for pair, plant, scenario, st, samples, status in rows:
            lines.append(
                f"| {pair} | {plant} (`{Path(scenario).name}`) | {priority} | {status} | "
                f"{_tail_cell(st)} | {st.get('missed', '?')} | {samples} |")
    lines += ['', 'Per priority, the pairs in which the box missed no more ticks than the AMD on '
              'the PS, and the misses of all its runs: ' + '; '.join(
                  _pairs_summary(priority, rows) for priority, rows in
                  (('normal', clocked), (f'SCHED_FIFO {RT_PRIORITY}', at_rt)) if rows) + '.']
    lines += [
        '', 'The box alone (`LaminarBox.step`, fastest of 3 runs of 2 s of 3 Hz, 0.1 g) as the '
        'model grows: the same 4.72 m of soil in more or fewer layers, more or fewer piles (the '
        'group is one beam of their stiffness: the same DOFs), at the fewest sub-steps (>= 12) '
        'the explicit integration allows.', '',
        '| soil layers | piles | pile nodes | DOFs | p-y springs | sub-steps | per sample | '
        'per sub-step | real-time factor |', '|---|---|---|---|---|---|---|---|---|']
    lines += [f'| {n} | {c} | {nodes} | {dofs} | {py} | {sub} | {us:.0f} us | '
              f'{us / sub:.1f} us | {1e6 / 1024 / us:.1f}x |'
              for n, c, nodes, dofs, py, sub, us in cost]
    return lines + ['']


def main(argv=None):
    argv = argv or []
    if argv[:1] == ['--wall-pair']:           # wall_pair_at_real_time's process
        Path(argv[1]).mkdir(parents=True, exist_ok=True)
        print(json.dumps(wall_pair(argv[1])))
        return 0
    default = REPO / 'config' / 'ds_default.yaml'
    realtime = REPO / 'config' / 'ds_realtime.yaml'
    out = REPO / 'docs' / 'benchmarks.md'
    for flag, heading, section in (('--rig-only', RIG_HEADING, lambda tmp, when: rig_section(
            realtime, rig_rows(realtime, tmp), when)), ('--box-only', BOX_HEADING, box_section)):
        if flag in argv:
            with tempfile.TemporaryDirectory() as tmp:
                lines = section(tmp, f'Measured {datetime.date.today()}, same machine. ')
            text = _with_section(out.read_text(), heading, lines)
            if '--no-write' not in argv:
                out.write_text(text)
                print(f'written: {out}')
            print('\n'.join(lines))
            return 0
    rows = []
    print('1/6 in-process runner ...', flush=True)
    rtf, wall = in_process(default)
    rows.append(('in-process runner (no ROS)', f'{rtf:.0f}x', f'{wall:.2f} s', '>= 100x'))
    with tempfile.TemporaryDirectory() as tmp:
        print('2/6 one-process ROS graph with the recorder ...', flush=True)
        code, result, wall = one_process(default, Path(tmp) / 'one')
        rows.append(('one-process ROS graph + recorder',
                     f"{float(result.statistics['real_time_factor']):.2f}x",
                     f'{wall:.2f} s' + ('' if code == 0 else f' (exit {code})'), '>= 5x'))
        print('3/6 separate processes (scripts/ds_test.sh) ...', flush=True)
        code, result, wall = separate_processes(default)
        rows.append(('separate processes + recorder (ds_test.sh)',
                     f"{float(result.statistics['real_time_factor']):.2f}x",
                     f'{wall:.2f} s' + ('' if code == 0 else f' (exit {code})'), '>= 1.5x'))
        print('4/6 wall clock, 60 s, loop in one process ...', flush=True)
        code, result, wall = wall_clock(realtime, Path(tmp) / 'wall')
        stats = result.statistics
        print('5/6 the rig side ...', flush=True)
        rig = rig_section(realtime, rig_rows(realtime, tmp))
        print('6/6 the laminar box ...', flush=True)
        box = box_section(tmp)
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
        f"| {_status_cell(result, code)} | {_tail_cell(stats)} | {stats.get('missed', '?')} | "
        f"{len(result.frames)} |", ''] + rig + [''] + box
    text = '\n'.join(lines)
    if '--no-write' not in argv:
        out.write_text(text + _notes())
        print(f'written: {out}')
    print(text)
    return 0


def _notes():
    path = REPO / 'docs' / 'benchmark_notes.md'
    return ('\n' + path.read_text()) if path.exists() else ''


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
