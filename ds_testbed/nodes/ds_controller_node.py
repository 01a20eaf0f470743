"""ds_controller: the DS controller as a ROS 2 node.

Once the master has said what loop it runs (its ``link`` on /testbed/config: the I/O latency d
between a frame and its command acting, and where the DS filter runs), it designs H_uw for that
d from its own AMD design model and the VS in its parameters, logs the controller as the design
tool prints it and publishes it (with its coefficients, which the hardware bridge loads onto the
rig's target for ``controller_location: target``). From the excitation's and the plant's
configurations it then logs the peaks the test will reach with the linear model, with a warning
for each limit they exceed (`ds_testbed.prediction`), and announces ready. Per sample it reads
the measured acceleration (``measured_channel``) from the sensor frame, adds the open-loop AMD
reference from the excitation stream, passes the command through the interlock and publishes
program_command(k). An interlock trip ramps the command to zero, then fails the test; the node
exits 1 after a trip even if the test ended before the ramp did.
"""
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from ds_controller.design import matching_error
from ds_controller.frame_inputs import FrameInputs
from ds_sim.params import ParameterError
from ..build import build_ds_controller, testbed_models
from ..excitation_stream import ExcitationStream
from ..prediction import predict_peaks
from .ros_common import (CONFIG, CONFIG_QOS, EXCITATION, EXCITATION_QOS, LOOP_QOS, MASTERS,
                         PROGRAM_COMMAND, LoopController, NodeFailure, main_for)
from ..timing import sample_time_ns, set_stamp

__all__ = ['DSControllerNode', 'main']

# for the excitation's and plant's configs after the design: the master cannot start before
# those nodes are up, and they publish their configs as they come up, so the wait costs nothing
# when they come (2 s was too short on a loaded machine, where a node takes 5-10 s to import)
PREDICTION_WAIT_S = 30.0
PREDICTION_MAX_S = 600.0       # of excitation predicted before ready (about 10 s of CPU here)


class DSControllerNode(LoopController):

    def __init__(self, name='ds_controller', **kwargs):
        super().__init__(name, spec_name='ds_controller', **kwargs)
        self.link = self.master = None
        self.peer_configs = {}                # spec -> (params, groups) of every node's config
        self._ready = False
        self._wait_timer = None
        # for a loop without latency (plant_sim, the target's filter): bad parameters are
        # refused now, and a link of latency 0 needs no second design
        self.block = self.build(build_ds_controller)
        self.area = self.build(testbed_models)[0].piston_area
        self.pub = self.create_publisher(JointState, PROGRAM_COMMAND, LOOP_QOS)
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self.frames = self.create_frame_subscription(self._on_frame)
        if self.params['use_reference']:
            self.create_loop_subscription(JointTrajectory, EXCITATION, self._on_excitation,
                                          EXCITATION_QOS)
        self._msg = self.loop_message(JointState(name=['amd']))
        self.reference = ExcitationStream('amd')     # the AMD reference [m], as it arrives
        self.inputs = None            # FrameInputs of the first frame's channels
        self._held = None              # frame waiting for its reference sample
        self._last_w = None            # w of the last frame answered
        self.start_watchdog('sensor frame')

    def _on_config(self, msg):
        body = self.read_config(msg)
        try:
            spec, link = body['spec'], body['link'] if body['node'] in MASTERS else None
            self.peer_configs[spec] = (body['params'], body['groups'])
        except (KeyError, TypeError):
            return
        if self.done:
            return
        if link is not None and self.link is None:
            self.link, self.master = link, spec
            try:
                self._design(link['latency_samples'], link['controller_location'])
            except NodeFailure as exc:
                self.fail(str(exc))
                return
        self._predict_then_ready()

    def _predict_then_ready(self, waited=False):
        """Once designed: log the peaks the test will reach (`predict_peaks`, from the
        excitation's and the plant's configs), warn of each limit they exceed, then announce
        ready. Without the configs after PREDICTION_WAIT_S (or no DS filter), ready without."""
        if self.done and self._wait_timer is not None:
            self._wait_timer.cancel()
        if self.link is None or self._ready or self.done:
            return
        needed = {'signal_generator'} | ({'plant_sim', 'hydraulic_controller'}
                                         if self.master == 'plant_sim' else set())
        missing = sorted(needed - set(self.peer_configs))
        if self.block.design is not None and missing and not waited:
            if self._wait_timer is None:
                self._wait_timer = self.create_timer(
                    PREDICTION_WAIT_S, lambda: self._predict_then_ready(waited=True))
            return
        if self.block.design is not None:
            self._log_prediction(missing, {spec: self.peer_configs[spec] for spec in needed
                                           if spec in self.peer_configs})
        if self._wait_timer is not None:
            self._wait_timer.cancel()
        self._ready = True
        # hardware_bridge/hydraulic_controller; with the reference, its first chunk in hand: on
        # the wall clock frames that come before it are answered late, the first with a step
        # from 0 that trips the rate check (seen under load with the filter on the target)
        self.announce_ready(self.pub, 1, self.frames, ready=(
            lambda: len(self.reference) > 0) if self.params['use_reference'] else None)

    def _design(self, delay, location):
        """Design for the master's loop, log and publish the controller."""
        if delay:
            self.block = self.build(lambda p, g: build_ds_controller(p, g, delay_samples=delay))
        design, log = self.block.design, self.get_logger()
        text = design.describe() if design is not None else 'controller: none (reference only)'
        for line in text.splitlines():
            log.info(line)
        log.info(f'designed for an I/O latency of {delay} sample(s), the DS filter on the '
                 f'{location}')
        if self.params['bench_mode']:
            log.warning(f'bench mode: interlock limits {self.block.interlock.limits}')
        if design is not None and design.method != 'discrete' and delay > 1:
            e = matching_error(design, sampled=True, delay_samples=delay)
            log.warning(f"controller '{design.method}' on a loop of {delay} samples of I/O "
                        f'latency: matching error e = {100 * e:.2f} % (the discrete design '
                        'compensates the latency: controller: discrete)')
        extra = {'controller_text': text, 'designed_for': self.link}
        if location == 'target':
            f = self.block.filter
            extra['filter'] = None if f is None else {
                'A': f.A.ravel().tolist(), 'B': f.B.tolist(), 'C': f.C.tolist(), 'D': f.D,
                'identifier': f"{design.method}: {design.vs.name}"}
        self.publish_config(extra)

    def _log_prediction(self, missing, peers):
        log = self.get_logger()
        if missing:
            log.info(f'no peak prediction: no configuration from {", ".join(missing)} within '
                     f'{PREDICTION_WAIT_S:g} s')
            return
        try:
            prediction = predict_peaks({'ds_controller': (self.params, self.groups), **peers},
                                       self.block.design, self.link['latency_samples'],
                                       max_seconds=PREDICTION_MAX_S)
        except Exception as exc:       # advisory: whatever goes wrong, the test is not its
            log.warning(f'no peak prediction: {type(exc).__name__}: {exc}')
            return
        if prediction is None:
            log.info('no peak prediction: no linear model of this plant')
            return
        for line in prediction.lines():
            log.info(line)
        for warning in prediction.warnings():
            log.warning(warning)

    def _on_excitation(self, msg):
        if self.done:
            return
        problem = self.add_excitation(self.reference, msg)
        if problem:
            self.fail(problem)
            return
        if self._held is not None:
            held, self._held = self._held, None
            self._on_frame(held)

    def _on_frame(self, frame):
        if self.done or self.link is None:
            return
        due = self.expected
        k = self.frame_sample(frame.k)
        if k is None:
            return
        # frames never taken (wall clock): the filter and the rate check span them. Not before
        # the first frame: a controller that joins late trips on its first command (a step
        # from the rig's 0), the safe side; the start handshake (`announce_ready`) prevents it
        if k > due and self._last_w is not None:
            self.block.skip(self._last_w, k - due)
        if self.inputs is None:
            try:
                self.inputs = FrameInputs(frame.names, self.params['measured_channel'],
                                          self.area)
            except ParameterError as exc:
                self.fail(str(exc))
                return
        self.feed_watchdog()
        ref = 0.0
        if self.params['use_reference']:
            if k >= len(self.reference):
                if self.reference.complete:
                    self.fail(f'excitation stream ended before sample {k}')
                else:
                    self._held = frame                # wait for the stream to catch up
                return
            ref = self.reference.samples[k]
        inputs = self.inputs.ds(frame.values, ref)
        self._last_w = inputs[0]
        u = self.block.step(*inputs)
        set_stamp(self._msg.header.stamp, sample_time_ns(k, self.fs))
        self._msg.position = [u]
        self.pub.publish(self._msg)
        self.expected = k + 1
        lock = self.block.interlock
        if lock.tripped:
            self.exit_code = 1              # a trip fails the test, however long the ramp
            self.report_trip(lock)
            if u == 0.0:
                self.fail(f'interlock tripped: {lock.reason}; command ramped to zero')

    def statistics(self):
        lock = self.block.interlock
        return {'interlock': 'tripped' if lock.tripped else 'ok', 'reason': lock.reason,
                'skipped_samples': self.skipped}


def main(args=None):
    return main_for(DSControllerNode, args)
