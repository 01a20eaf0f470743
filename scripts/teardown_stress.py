"""Teardown stress: N rclpy processes with the graph's QoS, torn down together, R rounds.

    python scripts/teardown_stress.py --mode destroy|ordered|exit [--procs 6] [--rounds 50]

Each process creates one node with a publisher and a subscription on each loop topic (the
project's LOOP_QOS), spins until every process has seen the others (about 1 s), then all end
at the same instant:

- ``destroy``: executor.shutdown, node.destroy_node, rclpy.try_shutdown (as rclpy's examples);
- ``ordered``: executor.remove_node, executor.shutdown, then destroy and shutdown;
- ``exit``: executor.shutdown, then ``os._exit`` without destroying the node or the context
  (what `ds_testbed.nodes.ros_common.exit_process` does).

A process that has not exited 10 s after the instant is counted as hung, its main thread's
stack printed with gdb when gdb is there, then killed. Prints hung / teardowns per mode.
Results: docs/ros_notes.md, section "Teardown".
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import time

CHILD = r'''
import os, sys, time
import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from ds_testbed.nodes.ros_common import LOOP_QOS
from ds_testbed.topics import PROGRAM_COMMAND, SENSORS, VALVE_COMMAND
mode, index, procs, at = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
rclpy.init()
node = rclpy.create_node(f'stress_{index}')
pubs = [node.create_publisher(JointState, t, LOOP_QOS) for t in (SENSORS, PROGRAM_COMMAND,
                                                                 VALVE_COMMAND)]
for t in (SENSORS, PROGRAM_COMMAND, VALVE_COMMAND):
    node.create_subscription(JointState, t, lambda m: None, LOOP_QOS)
executor = EventsExecutor()
executor.add_node(node)
while time.time() < at:
    executor.spin_once(timeout_sec=0.02)
    pubs[index % 3].publish(JointState())
print('matched', pubs[0].get_subscription_count(), flush=True)
if mode == 'ordered':
    executor.remove_node(node)
executor.shutdown(timeout_sec=0.1)
if mode == 'exit':
    os._exit(0)
node.destroy_node()
rclpy.try_shutdown()
'''


def _stack(pid):
    if not shutil.which('gdb'):
        return ''
    out = subprocess.run(['gdb', '-p', str(pid), '-batch', '-ex', 'thread apply all bt 12'],
                         capture_output=True, text=True, timeout=60)
    return out.stdout


def round_(mode, procs, settle):
    at = time.time() + settle
    children = [subprocess.Popen([sys.executable, '-c', CHILD, mode, str(i), str(procs), str(at)],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 start_new_session=True) for i in range(procs)]
    hung = []
    try:
        for child in children:
            left = max(0.1, at + 10.0 - time.time())
            try:
                child.wait(timeout=left)
            except subprocess.TimeoutExpired:
                hung.append(child)
        for child in hung:
            print(f'hung: pid {child.pid}\n{_stack(child.pid)}', flush=True)
    finally:
        for child in children:
            if child.poll() is None:
                os.killpg(child.pid, signal.SIGKILL)
                child.wait()
    return len(hung)


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--mode', choices=('destroy', 'ordered', 'exit'), required=True)
    p.add_argument('--procs', type=int, default=6)
    p.add_argument('--rounds', type=int, default=50)
    p.add_argument('--settle', type=float, default=2.0, help='s from start to teardown')
    args = p.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))
    hung = 0
    t0 = time.monotonic()
    for r in range(args.rounds):
        hung += round_(args.mode, args.procs, args.settle)
        print(f'round {r + 1}/{args.rounds}: hung {hung}', flush=True)
    print(f'{args.mode}: {hung} hung of {args.rounds * args.procs} teardowns '
          f'({args.rounds} rounds of {args.procs}, {time.monotonic() - t0:.0f} s)')


if __name__ == '__main__':
    main()
