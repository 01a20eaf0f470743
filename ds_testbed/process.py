"""What a process started by a supervising script does for itself (ROS-free)."""
import concurrent.futures
import ctypes
import multiprocessing
import os
import signal
import sys

__all__ = ['exit_when_orphaned', 'process_pool']

PR_SET_PDEATHSIG = 1          # linux/prctl.h


def exit_when_orphaned():
    """Under a supervising script (``DS_TESTBED_SUPERVISED=1``, scripts/ds_test.sh): SIGTERM
    to this process when its parent dies, so a node never outlives a killed script."""
    if os.environ.get('DS_TESTBED_SUPERVISED') != '1' or not sys.platform.startswith('linux'):
        return
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() == 1:                         # the parent died before the prctl
        os.kill(os.getpid(), signal.SIGTERM)


def process_pool(workers):
    """A pool of `workers` processes started fresh ('spawn'), not forked: a fork of a process
    with DDS or other threads (a test suite that ran a graph in process) can inherit a lock
    held by one of them and hang forever (seen: a sweep worker asleep for 18 min)."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context('spawn'))
