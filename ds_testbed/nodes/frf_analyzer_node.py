"""frf_analyzer: the frequency response of a running test against its target, live.

An observer, like the recorder: it subscribes to the sensor frames and the configs and never
answers the loop (a graph without it runs the same test); plant_sim with ``with_analyzer``
waits for its subscription before frame 0, as for the recorder's.
From the configs (transient local: they reach it whenever it starts) it rebuilds the test as
``ds-analyze`` does from a bag: the excitation (``build_excitation`` on the signal_generator's
resolved parameters, the function the generator itself runs, so it adds no reader to the
excitation topic), the cases and their targets (`ds_testbed.analyze.frf_cases`: by default
the VS H_Fw^VS for the AMD on the table, the imitated system of eq. 4.25 for the AMD on the PS,
eq. 3.14 with the controller off; or ``target``, ``input_channel``, ``output_channel``).

Per frame it only keeps the message's bytes (raw subscription); they are decoded in batches when
an estimate needs them (`_Frames`), so the loop pays little more than the delivery of one more
reader's copy. Each time a multisine period completes (after the transient period), or a Welch
segment of the whole record's segment length, it re-estimates with
`ds_testbed.analyze.compare_cases` and publishes the progress and the current errors on
/diagnostics. With the controller off the input u is the program-command reference of the
excitation: the program command of a test that finishes (interlock not tripped) is that
reference sample for sample.

At the master's end-of-test status it waits until it has every frame the master announced
(``samples``), at most `DRAIN_PERIOD` s, then estimates on the whole record -- the same
function on the same samples as ``ds-analyze`` on the bag, so the same numbers -- logs the
summary lines, publishes them on /diagnostics (full-precision values, recorded in the bag) and
writes ``live_frf.csv``, ``live_frf.png`` and ``live_frf.md`` into ``output``.

It needs every frame from sample 0: started after the first frame, it says so and does not
estimate. Give plant_sim ``with_analyzer: true`` (ds-graph --analyze and scripts/ds_test.sh
do) so that it counts the analyser among the readers of its sensor frames before frame 0.

Errors of its own (a test with nothing to compare, a channel the plant lacks, frames lost)
are reported on /diagnostics without a ``test_state``, so they never end the test; the node
then exits 1 at the end. Bad parameters: exit 2 at start-up. Console script ``frf_analyzer``.
"""
import dataclasses
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ds_sim.params import ParameterError
from ..analyze import compare_cases, estimation_blocks, frf_cases, write_frf
from ..build import sensor_channels
from ..excitation import build_excitation
from ..bag import check_sample_stamps
from ..bag.cdr import JointStateDecoder
from ..report import ds_metrics, warning_lines
from ..result import RunResult
from .ros_common import (CONFIG, CONFIG_QOS, LOOP_QOS, MASTERS, SENSORS, TestbedNode,
                         main_for)
from ..timing import sample_index, stamp_ns

__all__ = ['FRFAnalyzerNode', 'main', 'TEST_SPECS', 'DRAIN_PERIOD']

TEST_SPECS = ('plant_sim', 'hydraulic_controller', 'ds_controller', 'signal_generator')
DRAIN_PERIOD = 2.0      # s after the master's end-of-test status to wait for the last frames


@dataclasses.dataclass
class _Test:
    fs: float               # the master's sample rate [Hz]
    n_total: int            # samples of the whole test
    signal: object          # the excitation signal of the cases (`signals.Signal`)
    reference: np.ndarray   # the program-command reference (zeros when not used) [m]
    channels: tuple         # the plant's sensor channels


class _Frames:
    """The sensor frames as received: the callback keeps the CDR bytes, nothing more; they are
    decoded when an estimate needs them. Frames laid out as the first (same length, same
    encapsulation, frame_id, names and position count) are decoded together with numpy; any
    other with the bag reader's JointState decoder, one by one."""

    def __init__(self):
        self.raw = []
        self.channels = None
        self.stamps = np.empty(0, dtype=np.int64)             # [ns]
        self.values = None                                    # (n, channels)
        self._decode = JointStateDecoder()
        self._layout = None        # (length, offset of the positions, bytes 0:4, bytes 12:offset)

    def __len__(self):
        return len(self.raw)

    def first(self):
        """(stamp [ns], channels) of the first frame; ValueError if it cannot be decoded."""
        raw = self.raw[0]
        stamp, names, values = self._decode(raw)
        # the decoder's positions are a view into `raw`: their address gives their offset
        offset = values.ctypes.data - np.frombuffer(raw, dtype=np.uint8).ctypes.data
        self._layout = (len(raw), offset, raw[:4], raw[12:offset])
        self.channels = names
        self.values = np.empty((0, len(names)))
        return stamp, names

    def decoded(self):
        """(stamps, values) of every frame received so far; ValueError when a frame cannot be
        decoded or the channels change."""
        new = self.raw[len(self.stamps):]
        if not new:
            return self.stamps, self.values
        length, offset, head, block = self._layout
        width = 8 * len(self.channels)
        buf = np.frombuffer(b''.join(new), dtype=np.uint8).reshape(len(new), -1) \
            if all(len(r) == length for r in new) else None
        if buf is not None and (buf[:, :4] == np.frombuffer(head, np.uint8)).all() and \
                (buf[:, 12:offset] == np.frombuffer(block, np.uint8)).all():
            sec = np.ascontiguousarray(buf[:, 4:8]).view('<i4')[:, 0].astype(np.int64)
            nanosec = np.ascontiguousarray(buf[:, 8:12]).view('<u4')[:, 0].astype(np.int64)
            stamps = stamp_ns(sec, nanosec)
            values = np.ascontiguousarray(buf[:, offset:offset + width]).view('<f8')
        else:
            rows = [self._decode(r) for r in new]
            for _, names, _ in rows:
                if names != self.channels:
                    raise ValueError(f'sensor channels changed from {list(self.channels)} to '
                                     f'{list(names)}')
            stamps = np.array([r[0] for r in rows], dtype=np.int64)
            values = np.vstack([r[2] for r in rows])
        self.stamps = np.concatenate([self.stamps, stamps])
        self.values = np.vstack([self.values, values])
        return self.stamps, self.values


class FRFAnalyzerNode(TestbedNode):
    """The frf_analyzer node (parameters: `ds_testbed.scenario.NODE_PARAMS['frf_analyzer']`)."""

    def __init__(self, name='frf_analyzer', **kwargs):
        super().__init__(name, spec_name='frf_analyzer', **kwargs)
        self.output = Path(self.params['output'])
        self.resolved = {}                 # spec -> (params, groups), from /testbed/config
        self.frames = _Frames()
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
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self.create_loop_subscription(JointState, SENSORS, self._on_frame, LOOP_QOS, raw=True)
        self.create_timer(0.1, self._check_end)
        self.publish_config()

    # -- the test ----------------------------------------------------------------------------
    def on_cross_talk(self, reason):
        self.get_logger().warning(reason)   # an observer: the loop nodes end the test

    def _on_config(self, msg):
        body = self.read_config(msg)
        if body is None:
            return
        self.resolved[str(body['spec'])] = (body['params'] or {}, body.get('groups') or {})
        self._setup()

    def _partial(self):
        """The frames so far as a `RunResult` (ValueError: see `_Frames.decoded`)."""
        _, values = self.frames.decoded()
        return RunResult(self.frames.channels, values, self.test.reference[:len(values)],
                         self.test.fs, 'running', '', self.resolved)

    def _setup(self):
        """Once every loop node's config is in (before the test starts, so none of this costs
        the loop anything): the test's length, its cases, and the frames the first live
        estimate needs."""
        if self.test is not None or self.error or \
                not all(spec in self.resolved for spec in TEST_SPECS):
            return
        try:
            plant_p = self.resolved['plant_sim'][0]
            ds_p = self.resolved['ds_controller'][0]
            excitation = build_excitation(*self.resolved['signal_generator'])
            reference = excitation.reference if ds_p.get('use_reference') else \
                np.zeros(len(excitation))
            channels = sensor_channels(*self.resolved['plant_sim'])
            self.test = _Test(float(plant_p['fs']), len(excitation), None, reference, channels)
            cases = self._cases(RunResult(channels, np.empty((0, len(channels))), reference[:0],
                                          self.test.fs, 'running', '', self.resolved))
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
        self._check_first()

    def _check_first(self):
        """The first frame is sample 0 and has the plant's channels (else no estimate)."""
        if self.test is None or self._first_stamp is None or self.error:
            return
        first = sample_index(self._first_stamp, self.test.fs)
        if first != 0:
            self._refuse(f'joined the test at sample {first}: the analysis needs every frame '
                         'from sample 0 (start the analyser before the test starts)')
        elif self.frames.channels != self.test.channels:
            self._refuse(f'sensor channels {list(self.frames.channels)}, not those of plant '
                         f'{self.resolved["plant_sim"][0]["plant"]!r}: '
                         f'{list(self.test.channels)}')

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
        self.frames.raw.append(raw)
        if len(self.frames) == 1:
            try:
                self._first_stamp, _ = self.frames.first()
            except ValueError as exc:
                self._refuse(f'a sensor frame it cannot decode: {exc}')
                return
            self._check_first()
        if self._next_at is not None and len(self.frames) >= self._next_at and not self.error:
            self._estimate_live()

    def _estimate_live(self):
        n, n_total = len(self.frames), self.test.n_total
        blocks, self._next_at = estimation_blocks(self.test.signal, n, n_total)
        start = time.perf_counter()
        try:
            result = self._partial()
            self.comparisons = compare_cases(result, self._cases(result), n_total)
        except ValueError as exc:                 # ParameterError included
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
        # (a status of another run is dropped: `on_cross_talk` only warns)
        for status in msg.status:
            values = self.of_this_run(status)
            if values is not None and status.name in MASTERS and \
                    values.get('test_state') in ('finished', 'failed') and self.master is None:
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
        if len(self.frames) < expected and \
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
            self._refuse('no test to analyse: ' + ('no sensor frame' if not self.frames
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
        start = time.perf_counter()
        try:
            stamps, _ = self.frames.decoded()
        except ValueError as exc:
            self._refuse(f'final estimate failed: {exc}')
            return
        n = len(stamps)
        problems = check_sample_stamps(stamps, self.test.fs)
        expected = int(self.master[2].get('samples', n)) if self.master else n
        if n < expected:
            problems.append(f'{expected - n} of the {expected} frames the master sent never '
                            'arrived')
        if problems:
            self._refuse('incomplete record, no final estimate: ' + '; '.join(problems))
            return
        try:
            result = self._partial()
            self.comparisons = compare_cases(result, self._cases(result))
        except ValueError as exc:                 # ParameterError included
            self._refuse(f'final estimate failed: {exc}')
            return
        self.analysis_time += time.perf_counter() - start
        # with the warnings of the summary: a saturated valve, peaks near their limits
        self.lines = [c.line() for c in self.comparisons] + warning_lines(ds_metrics(result))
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
        return {'frames': len(self.frames), 'analysis_time_s': f'{self.analysis_time:.3f}'}


def main(args=None):
    return main_for(FRFAnalyzerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
