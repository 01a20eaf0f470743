"""frf_analyzer: the frequency response of a running test against its target, live.

An observer, like the recorder: it subscribes to the sensor frames and the configs, never
answers the loop, and the master does not wait for it (a graph without it runs the same test).
From the configs (transient local: they reach it whenever it starts) it rebuilds the test as
``ds-analyze`` does from a bag: the excitation (``build_excitation`` on the signal_generator's
resolved parameters, the function the generator itself runs, so it adds no reader to the
excitation topic), the cases and their targets (`ds_testbed.analyze.frf_cases`: by default
the VS H_Fw^VS for the AMD on the table, the imitated system of eq. 4.25 for the AMD on the PS,
eq. 3.14 with the controller off; or ``target``, ``input_channel``, ``output_channel``).

Per frame it only appends the values (raw subscription, the bag reader's JointState decoder).
Each time a multisine period completes (after the transient period), or a Welch segment of
the whole record's segment length, it re-estimates with `ds_testbed.analyze.compare_cases`
and publishes the progress and the current errors on /diagnostics. With the controller off
the input u is the program-command reference of the excitation: the program command of a test
that finishes (interlock not tripped) is that reference sample for sample.

At the master's end-of-test status it waits until it has every frame the master announced
(``samples``), at most `DRAIN_PERIOD` s, then estimates on the whole record -- the same
function on the same samples as ``ds-analyze`` on the bag, so the same numbers -- logs the
summary lines, publishes them on /diagnostics (full-precision values, recorded in the bag) and
writes ``live_frf.csv``, ``live_frf.png`` and ``live_frf.md`` into ``output``.

It needs every frame from sample 0: started after the first frame, it says so and does not
estimate. The master does not count it among the readers it waits for (plant_sim checks its
own sensor publisher's match count against the controllers and the recorder), so in separate
processes start it with the others, before the master sends frame 0.

Errors of its own (a test with nothing to compare, a channel the plant lacks, frames lost)
are reported on /diagnostics without a ``test_state``, so they never end the test; the node
then exits 1 at the end. Bad parameters: exit 2 at start-up. Console script ``frf_analyzer``.
"""
import dataclasses
import time
from array import array
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ds_sim.params import ParameterError
from .analyze import compare_cases, estimation_blocks, frf_cases, write_frf
from .build import build_excitation
from .recorder import _JointStates, check_sample_stamps
from .ros_common import (CONFIG, CONFIG_QOS, LOOP_QOS, MASTERS, SENSORS, TestbedNode,
                         main_for)
from .runner import RunResult
from .timing import sample_index

__all__ = ['FRFAnalyzerNode', 'main', 'TEST_SPECS', 'DRAIN_PERIOD']

TEST_SPECS = ('plant_sim', 'hydraulic_controller', 'ds_controller', 'signal_generator')
DRAIN_PERIOD = 2.0      # s after the master's end-of-test status to wait for the last frames


@dataclasses.dataclass
class _Test:
    fs: float               # the master's sample rate [Hz]
    n_total: int            # samples of the whole test
    signal: object          # the excitation signal of the cases (`signals.Signal`)
    reference: np.ndarray   # the program-command reference (zeros when not used) [m]


class FRFAnalyzerNode(TestbedNode):
    """The frf_analyzer node (parameters: `ds_testbed.scenario.NODE_PARAMS['frf_analyzer']`)."""

    def __init__(self, name='frf_analyzer', **kwargs):
        super().__init__(name, spec_name='frf_analyzer', **kwargs)
        self.output = Path(self.params['output'])
        self.resolved = {}                 # spec -> (params, groups), from /testbed/config
        self.channels = None
        self.values = array('d')           # the frames, row after row
        self.stamps = array('q')
        self.test = None                   # `_Test` once the configs and a frame are in
        self.blocks = 0                    # averaging blocks in the last estimate
        self._next_at = None               # frames needed for the next live estimate
        self.comparisons = []              # the last estimate (`analyze.FRFComparison`)
        self.lines = []                    # the final summary lines
        self.files = ()
        self.error = ''
        self.analysis_time = 0.0           # s spent estimating (wall)
        self.master = None                 # (state, message, values) of the end of the test
        self._ended_at = None
        self._last_frame = None            # monotonic time of the last frame
        self._first_stamp = None           # of the first frame received [ns]
        self._finalised = False
        self._decode = _JointStates()
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self.create_subscription(JointState, SENSORS, self._on_frame, LOOP_QOS, raw=True)
        self.create_timer(0.1, self._check_end)
        self.publish_config()

    # -- the test ----------------------------------------------------------------------------
    def _on_config(self, msg):
        try:
            body = yaml.safe_load(msg.data)
            self.resolved[str(body['spec'])] = (body['params'] or {}, body['groups'] or {})
        except (yaml.YAMLError, KeyError, TypeError, AttributeError):
            self.get_logger().warning('ignored a /testbed/config message that is not ours')
            return
        self._setup()

    def _partial(self):
        n = len(self.stamps)
        frames = np.frombuffer(self.values, dtype=float).reshape(n, len(self.channels)) \
            if n else np.empty((0, len(self.channels)))
        return RunResult(self.channels, frames, self.test.reference[:n], self.test.fs,
                         'running', '', self.resolved)

    def _setup(self):
        """Once every loop node's config and the first frame are in: the test's length, its
        excitation signal and the samples of the first live estimate."""
        if self.test is not None or self.error or self.channels is None or \
                not all(spec in self.resolved for spec in TEST_SPECS):
            return
        try:
            plant_p = self.resolved['plant_sim'][0]
            ds_p = self.resolved['ds_controller'][0]
            excitation = build_excitation(*self.resolved['signal_generator'])
            reference = excitation.reference if ds_p.get('use_reference') else \
                np.zeros(len(excitation))
            fs = float(plant_p['fs'])
            first = sample_index(self._first_stamp, fs)
            if first != 0:
                raise ParameterError('frf_analyzer', f'first frame at sample {first}',
                                     'every frame from sample 0: start the analyser before '
                                     'the test starts')
            self.test = _Test(fs, len(excitation), None, reference)
            cases = self._cases(self._partial())
            if not cases:
                raise ParameterError('target', self.params['target'],
                                     'a test with a VS, or with the controller off and a '
                                     'program-command reference (nothing to compare '
                                     'otherwise)')
        except (ParameterError, KeyError) as exc:
            self.test = None
            self._refuse(f'cannot analyse this test: {exc}')
            return
        self.test.signal = cases[0][4]
        self._next_at = estimation_blocks(self.test.signal, 0, self.test.n_total)[1]
        self.report(DiagnosticStatus.OK, f'analysing {len(cases)} response(s): ' +
                    '; '.join(c[0] for c in cases), {'test_samples': self.test.n_total})

    def _cases(self, result):
        return frf_cases(result, self.params['target'], self.params['input_channel'],
                         self.params['output_channel'])

    def _refuse(self, reason):
        """An error of the analyser: reported, never the end of the test (no test_state)."""
        self.error = reason
        self.exit_code = 1
        self.get_logger().error(reason)
        if self.context.ok():
            self.report(DiagnosticStatus.ERROR, reason)

    # -- frames ------------------------------------------------------------------------------
    def _on_frame(self, raw):
        if self._finalised:
            return
        self._last_frame = time.monotonic()
        try:
            stamp, names, values = self._decode(raw)
        except ValueError as exc:
            if not self.error:
                self._refuse(f'a sensor frame it cannot decode: {exc}')
            return
        if self.channels is None:
            self.channels, self._first_stamp = names, stamp
            self._setup()
        elif names != self.channels:
            if not self.error:
                self._refuse(f'sensor channels changed from {list(self.channels)} to '
                             f'{list(names)}')
            return
        self.values.extend(values)
        self.stamps.append(stamp)
        if self._next_at is not None and len(self.stamps) >= self._next_at and not self.error:
            self._estimate_live()

    def _estimate_live(self):
        n, n_total = len(self.stamps), self.test.n_total
        blocks, self._next_at = estimation_blocks(self.test.signal, n, n_total)
        start = time.perf_counter()
        try:
            result = self._partial()
            self.comparisons = compare_cases(result, self._cases(result), n_total)
        except ParameterError as exc:
            self._refuse(f'estimate at {n} frames failed: {exc}')
            return
        finally:
            self.analysis_time += time.perf_counter() - start
        self.blocks = blocks
        worst = max(self.comparisons, key=lambda c: c.error)
        self.report(DiagnosticStatus.OK,
                    f'{n} of {n_total} frames, {blocks} {self._unit()} averaged: e = '
                    f'{100 * worst.error:.2f} % ({worst.name})',
                    {'frames': n, 'test_samples': n_total, 'blocks': blocks,
                     **self._values(self.comparisons)})

    def _unit(self):
        return 'periods' if self.comparisons and \
            self.comparisons[0].estimate.estimator == 'periodic-H1' else 'segments'

    @staticmethod
    def _values(comparisons):
        return {f'{i}.{key}': value for i, c in enumerate(comparisons)
                for key, value in c.values().items()}

    # -- the end of the test -----------------------------------------------------------------
    def _on_diagnostics(self, msg):
        # the base class stops at once on the master's end of test; an analyser first waits
        # for the frames still in flight (the master announces how many it sent)
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name in MASTERS and values.get('test_state') in ('finished', 'failed') \
                    and self.master is None:
                self.master = (values['test_state'], status.message, values)
                self._ended_at = time.monotonic()
                self._check_end()

    def _check_end(self):
        if self.done:
            return
        if self.master is None:
            # no end-of-test status: the master died; like the recorder, wait twice the loop
            # nodes' watchdog so that their reports come first
            silent = 0.0 if self._last_frame is None else time.monotonic() - self._last_frame
            if silent > 2.0 * self.params['timeout'] + 1.0:
                self._refuse(f'no frame for {silent:.1f} s and no end-of-test status: the '
                             'master or the graph died')
                self.stop()
            return
        try:
            expected = int(self.master[2].get('samples', 0))
        except ValueError:
            expected = 0
        if len(self.stamps) < expected and \
                time.monotonic() - self._ended_at < DRAIN_PERIOD:
            return
        self.stop()

    def on_stop(self):
        """The final estimate on the whole record, its report, its files."""
        if self._finalised:
            return
        self._finalised = True
        publish = self.context.ok()
        if self.test is None and not self.error:
            self._refuse('no test to analyse: ' + ('no sensor frame' if self.channels is None
                         else 'configs missing from ' + ', '.join(
                             s for s in TEST_SPECS if s not in self.resolved)))
        elif self.test is not None and not self.error:
            self._final_estimate()
        state = self.master[0] if self.master else 'interrupted'
        if publish:
            level = DiagnosticStatus.ERROR if self.error else DiagnosticStatus.OK
            self.report(level, self.error or f'final ({state} test): ' +
                        ' | '.join(self.lines),
                        {'test_state': 'stopped', **self.statistics(),
                         **self._values(self.comparisons if self.lines else [])})

    def _final_estimate(self):
        n = len(self.stamps)
        problems = check_sample_stamps(np.asarray(self.stamps, dtype=np.int64), self.test.fs)
        expected = int(self.master[2].get('samples', n)) if self.master else n
        if n < expected:
            problems.append(f'{expected - n} of the {expected} frames the master sent never '
                            'arrived')
        if problems:
            self._refuse('incomplete record, no final estimate: ' + '; '.join(problems))
            return
        start = time.perf_counter()
        try:
            result = self._partial()
            self.comparisons = compare_cases(result, self._cases(result))
        except ParameterError as exc:
            self._refuse(f'final estimate failed: {exc}')
            return
        self.analysis_time += time.perf_counter() - start
        self.lines = [c.line() for c in self.comparisons]
        for line in self.lines:
            self.get_logger().info(line)
        try:
            self.output.mkdir(parents=True, exist_ok=True)
            csv, png = write_frf(self.comparisons, self.output, 'live_frf')
            md = self.output / 'live_frf.md'
            md.write_text('# Frequency responses (frf_analyzer, live)\n\n' +
                          '\n'.join(f'- {line}' for line in self.lines) +
                          f'\n\n![frf]({png.name})\n')
        except OSError as exc:
            self._refuse(f'writing into output {self.output}: {exc}')
            return
        self.files = (csv, png, md)
        self.get_logger().info(f'written: {csv}, {png}, {md}')

    def statistics(self):
        return {'frames': len(self.stamps), 'analysis_time_s': f'{self.analysis_time:.3f}'}


def main(args=None):
    return main_for(FRFAnalyzerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
