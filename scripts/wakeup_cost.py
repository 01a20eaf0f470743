#!/usr/bin/env python3
"""What a wall-clock loop's sample costs on this machine, apart from our code (docs/ros_notes.md
section 2, "The wall-clock loop's CPU"): CPU time of one thread [us] for

- an rclpy publish of a sensor frame (JointState, 7 channels, LOOP_QOS) in a hot loop, and
  after each 1 ms sleep (a loop thread's life: it sleeps until its frame or tick comes);
- the 1 ms sleep alone (the wake-up);
- a master's running status: the latency tail of 60 s of answers (a sort of 61 440, what
  every 1 s status computed before 2026-12-21), against that of the last second's 1024 (what
  `LatencyLog.recent` computes now).

Runs one rclpy node of its own (no subscriber). Usage: .venv/bin/python scripts/wakeup_cost.py
"""
import os
import time
from array import array

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'    # the network rule, before rclpy
os.environ.setdefault('ROS_DOMAIN_ID', '97')

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ds_testbed.nodes.ros_common import LOOP_QOS  # noqa: E402
from ds_testbed.timing import LatencyLog, latency_tail  # noqa: E402


def cpu_us(step, n):
    """CPU time of this thread per call of `step` [us], over `n` calls."""
    start = time.thread_time()
    for _ in range(n):
        step()
    return (time.thread_time() - start) / n * 1e6


def main():
    rclpy.init()
    try:
        node = rclpy.create_node('wakeup_cost')
        pub = node.create_publisher(JointState, '/wakeup_cost', LOOP_QOS)
        msg = JointState(name=[f'channel_{i}' for i in range(7)], position=[0.1] * 7)
        rows = [('publish, hot loop', cpu_us(lambda: pub.publish(msg), 20000)),
                ('sleep 1 ms (the wake-up)', cpu_us(lambda: time.sleep(1e-3), 2000)),
                ('publish after a 1 ms sleep, both',
                 cpu_us(lambda: (time.sleep(1e-3), pub.publish(msg)), 2000))]
        log, answers = LatencyLog(), np.random.default_rng(0).uniform(4e-4, 2e-3, 61440)
        for seconds in answers.tolist():
            log.append(seconds)
        recent = array('d', answers[-1024:])
        rows += [('latency tail of 61 440 answers (a status, before)',
                  cpu_us(log.whole, 50)),
                 ('latency tail of the last 1024 (a running status now)',
                  cpu_us(lambda: latency_tail(recent), 200))]
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    for what, us in rows:
        print(f'{what:48s} {us:9.1f} us')


if __name__ == '__main__':
    main()
