"""``ds-sweep sweep.yaml [--graph]``: a parametric study over a base scenario.

A sweep file names a base scenario and the parameters to vary, as ``node.parameter`` (a node
section of the scenario, or ``/**`` for every node)::

    scenario: config/amd_only_1dof.yaml
    grid:                                   # every combination
      ds_controller.vs.f_hz: [5.0, 10.0, 20.0, 40.0]
      /**.hydraulic.kp_knob: [0, 9]
    cases:                                  # and/or an explicit list
      - {plant_sim.fidelity: nonlinear, ds_controller.vs.f_hz: 10.0}

Each case runs in a worker process (all cores by default), with the in-process runner, or
with ``--graph`` through the ROS graph (ds-graph in a subprocess per case, each on a ROS domain
of its own, 101-232, with discovery on this machine only; the row is computed from its bag,
the same way). Its row holds the varied values,
the status, and the metrics that fit the test: the frequency-response errors of `ds-analyze`
(complex error, magnitude and phase errors) and the time-history ones of `ds-report` (force and
PS-acceleration NRMSE, peak valve command) and, for a laminar-box test, the numbers
section 5.4 compares (`sfsi.open_loop_metrics`: peak cap and 3 ft accelerations in g, the CSR
of the upper 0.3 m and over the profile, the AMD stroke's phase to the cap's acceleration). A
case that fails is reported in its row, not fatal.
Writes ``results.csv`` and ``summary.png`` (first metric against the first grid parameter, one
line per value of the second).
"""
import argparse
import concurrent.futures
import itertools
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from ds_sim.params import ParameterError
from ds_sim.units import G
from .process import process_pool
from .scenario import parameter_unit

__all__ = ['load_sweep', 'run_case', 'run_sweep', 'main']

# a row's metric -> (its results.csv column, named with its unit; the factor from the row's
# value to it; the axis label of summary.png). Rows hold the fractions of ds-analyze/ds-report;
# the CSV and the plot use the units of every printout; summary.png shows the first a row has
# (a laminar-box sweep's cap acceleration, else the FRF error)
METRICS = {
    'cap_accel_peak': ('cap_accel_peak_g', 1.0 / G, 'peak pile-cap acceleration [g]'),
    'soil_accel_3ft_peak': ('soil_accel_3ft_peak_g', 1.0 / G,
                            'peak soil acceleration near 3 ft [g]'),
    'csr_upper': ('csr_upper', 1.0, 'CSR (eq. 5.1), upper 0.3 m [-]'),
    'csr_max': ('csr_max', 1.0, 'CSR (eq. 5.1), max over the profile [-]'),
    'stroke_phase_deg': ('stroke_phase_deg', 1.0, 'AMD stroke phase to the cap acceleration '
                         '[deg]'),
    'frf_complex_error': ('frf_complex_error_pct', 100.0, 'FRF complex error e [%]'),
    'frf_magnitude_error_db': ('frf_magnitude_error_max_db', 1.0,
                               'FRF magnitude error, max [dB]'),
    'frf_phase_error_deg': ('frf_phase_error_max_deg', 1.0, 'FRF phase error, max [deg]'),
    'force_nrmse': ('force_nrmse_pct', 100.0, 'AMD force vs VS force, NRMSE [%]'),
    'ps_accel_nrmse': ('ps_accel_nrmse_pct', 100.0,
                       'PS acceleration vs imitated system, NRMSE [%]'),
    'valve_peak_v': ('valve_peak_v', 1.0, 'peak valve command [V]'),
}


def load_sweep(path):
    """(base scenario dict, list of cases as {'node.param': value}, grid keys) of a sweep file."""
    path = Path(path)
    try:
        spec = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError('sweep', str(path), f'a readable YAML file ({exc})') from None
    unknown = sorted(set(spec) - {'scenario', 'grid', 'cases'})
    if unknown:
        raise ParameterError(f'sweep.{unknown[0]}', spec[unknown[0]],
                             "only 'scenario', 'grid' and 'cases'")
    if 'scenario' not in spec:
        raise ParameterError('sweep.scenario', None, 'the base scenario file')
    base_path = (path.parent / spec['scenario']) if not Path(spec['scenario']).is_absolute() \
        else Path(spec['scenario'])
    if not base_path.exists():
        base_path = Path(spec['scenario'])
    try:
        base = yaml.safe_load(base_path.read_text())
    except OSError as exc:
        raise ParameterError('sweep.scenario', spec['scenario'], f'a scenario file ({exc})')
    grid = spec.get('grid') or {}
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ParameterError(f'sweep.grid.{key}', values, 'a non-empty list of values')
    keys = list(grid)
    cases = [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())] if keys \
        else []
    for case in spec.get('cases') or []:
        if not isinstance(case, dict):
            raise ParameterError('sweep.cases', case, "mappings of 'node.parameter: value'")
        cases.append(dict(case))
    if not cases:
        raise ParameterError('sweep.grid', None, "at least one case ('grid' or 'cases')")
    for case in cases:
        for key in case:
            _split(key)
    return base, cases, keys


def _split(key):
    node, dot, param = key.partition('.')
    if not dot or not param:
        raise ParameterError(f'sweep.{key}', None, "'node.parameter' (node: a section of the "
                             "scenario or /**)")
    return node, param


def _scenario_with(base, case):
    data = yaml.safe_load(yaml.safe_dump(base))
    for key, value in case.items():
        node, param = _split(key)
        section = data.setdefault(node, {'ros__parameters': {}})
        if section.get('ros__parameters') is None:
            section['ros__parameters'] = {}
        section['ros__parameters'][param] = value
    return data


def _row(case, result):
    """The row of a case from its sample data (in process or from the bag of a graph run)."""
    from .analyze import compare_frf, frf_cases
    from .report import ds_metrics
    from .sfsi import is_sfsi, open_loop_metrics, sfsi_run
    row = dict(case)
    row['status'] = result.status if result.status == 'finished' else \
        f'{result.status}: {result.reason}'
    metrics = ds_metrics(result)
    for name in ('force_nrmse', 'ps_accel_nrmse', 'valve_peak_v'):
        if name in metrics:
            row[name] = metrics[name]
    frfs = frf_cases(result)
    if frfs and result.status == 'finished':
        e, mag, ph, _band, _est, _H, _V = compare_frf(result, frfs[0])
        row.update(frf_complex_error=e, frf_magnitude_error_db=mag.max,
                   frf_phase_error_deg=ph.max)
    if is_sfsi(result):
        row.update(open_loop_metrics(sfsi_run(result, 'sweep case')))
    return row


def _run_graph(path, bag, domain_id, timeout):
    """`path` through the ROS graph (ds-graph) in a subprocess on its own ROS domain, discovery
    on this machine only; returns the bag's `RunResult`, or raises ValueError saying why
    there is none."""
    from .bag import BagError, read_bag
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    try:
        proc = subprocess.run([sys.executable, '-m', 'ds_testbed.nodes.graph', str(path), '--bag',
                               str(bag), '--no-summary'], env=env, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise ValueError(f'ds-graph did not end within {timeout:g} s') from None
    try:
        return read_bag(bag)
    except BagError:
        # refused at start-up: no frames; the row says why, as the in-process case does
        last = proc.stderr.strip().splitlines() or [f'ds-graph exit code {proc.returncode}']
        raise ValueError(last[-1].removeprefix('ds-graph: error: ')) from None


def run_case(base, case, graph=False, domain_id=None, graph_timeout=600.0):
    """Run one case, in process or (`graph`) through the ROS graph in a subprocess on ROS
    domain `domain_id`; returns its row (never raises for a failed case)."""
    from .runner import run_scenario
    try:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / 'case.yaml'
            path.write_text(yaml.safe_dump(_scenario_with(base, case)))
            if graph:
                domain = _domain_ids(1)[0] if domain_id is None else domain_id
                result = _run_graph(path, Path(tmp) / 'bag', domain, graph_timeout)
            else:
                result = run_scenario(path)
        return _row(case, result)
    except (ParameterError, ValueError, KeyError) as exc:
        return {**case, 'status': f'failed: {exc}'}


GRAPH_DOMAINS = range(215, 233)     # ROS domains of graph cases (see `_domain_ids`)


def _domain_ids(n):
    """ROS domains for `n` graph cases, in turn from `GRAPH_DOMAINS`, starting from this
    process's pid: 215-232 are the domains above the 1-100 the tests and scripts draw from
    their pid whose DDS ports stay clear of Linux's ephemeral ports (32768-60999), as ROS's
    domain-ID guide says. Cases 18 apart share a domain, so at most 18 run at once."""
    k = len(GRAPH_DOMAINS)
    return [GRAPH_DOMAINS[(os.getpid() + i) % k] for i in range(n)]


def run_sweep(base, cases, workers=None, progress=True, graph=False):
    """All cases, in parallel over `workers` processes; rows in case order. `graph`: each case
    through the ROS graph (`run_case`), on a ROS domain of its own."""
    workers = (os.cpu_count() or 1) if workers is None else workers
    most = len(GRAPH_DOMAINS) if graph else None
    if not 1 <= workers <= (most or workers):
        raise ParameterError('workers', workers, 'an integer >= 1' + (
            f' and <= {most} through the graph (one ROS domain each)' if most else ''))
    rows = [None] * len(cases)
    domains = _domain_ids(len(cases))
    with process_pool(workers) as pool:
        futures = {pool.submit(run_case, base, case, graph, domains[i]): i
                   for i, case in enumerate(cases)}
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            i = futures[future]
            try:
                rows[i] = future.result()
            except Exception as exc:  # noqa: BLE001 - a crashed case is a row, not the end
                rows[i] = {**cases[i], 'status': f'failed: {type(exc).__name__}: {exc}'}
            if progress:
                bar = '#' * (30 * done // len(cases))
                print(f'\r[{bar:<30}] {done}/{len(cases)}', end='', file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return rows


def _write(rows, keys, out):
    metrics = [m for m in METRICS if any(m in r for r in rows)]
    columns = list(dict.fromkeys([k for row in rows for k in row if k not in METRICS
                                  and k != 'status'] + ['status'])) + metrics
    with open(out / 'results.csv', 'w', encoding='utf-8') as stream:
        stream.write(','.join(METRICS[c][0] if c in METRICS else c for c in columns) + '\n')
        for row in rows:
            stream.write(','.join(_cell(_in_units(row, c)) for c in columns) + '\n')
    if not metrics or not keys:
        return None
    metric = metrics[0]
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x_key = keys[0]
    groups = sorted({repr(r.get(keys[1])) for r in rows}) if len(keys) > 1 else ['all']
    for g in groups:
        pts = sorted((r[x_key], _in_units(r, metric)) for r in rows if metric in r and
                     (len(keys) < 2 or repr(r.get(keys[1])) == g))
        if pts:
            ax.plot(*zip(*pts), 'o-', label=f'{keys[1]} = {g}' if len(keys) > 1 else None)
    unit = parameter_unit(x_key)
    ax.set_xlabel(f'{x_key} [{unit}]' if unit else x_key)
    ax.set_ylabel(METRICS[metric][2])
    ax.grid(alpha=0.3)
    if len(keys) > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'summary.png', dpi=100)
    plt.close(fig)
    return out / 'summary.png'


def _in_units(row, column):
    """The row's value of `column` in the unit of its results.csv header."""
    value = row.get(column, '')
    return value * METRICS[column][1] if column in METRICS and value != '' else value


def _cell(value):
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    text = str(value)
    return f'"{text}"' if (',' in text or '"' in text) else text


def main(argv=None):
    p = argparse.ArgumentParser(prog='ds-sweep', description=__doc__.split('\n\n')[0])
    p.add_argument('sweep', type=Path)
    p.add_argument('--out', type=Path, default=Path('runs/sweep'))
    p.add_argument('--workers', type=int, default=None, help='processes (default: all cores)')
    p.add_argument('--graph', action='store_true', help='run each case through the ROS graph '
                   '(ds-graph in a subprocess, a ROS domain of its own, discovery on this '
                   'machine only) instead of the in-process runner')
    args = p.parse_args(argv)
    try:
        base, cases, keys = load_sweep(args.sweep)
    except ParameterError as exc:
        print(f'ds-sweep: error: {exc}', file=sys.stderr)
        return 2
    try:
        rows = run_sweep(base, cases, args.workers, graph=args.graph)
    except ParameterError as exc:
        print(f'ds-sweep: error: {exc}', file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    plot = _write(rows, keys, args.out)
    failed = [r for r in rows if not str(r.get('status', '')).startswith('finished')]
    print(f'{len(rows)} cases, {len(failed)} not finished; results: {args.out / "results.csv"}'
          + (f', plot: {plot}' if plot else ''))
    for r in failed:
        print(f"  {', '.join(f'{k}={r[k]}' for k in r if k in cases[0] or k in keys)}: "
              f"{r['status']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
