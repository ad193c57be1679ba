# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The node's command worker: in order, bounded like a KEEP_LAST history, survives errors."""

import threading
import time

from scrpe_ros.ros.worker import BoundedWorker


def wait_idle(worker, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not worker.idle():
        assert time.monotonic() < deadline, 'the worker did not finish'
        time.sleep(0.001)


def test_jobs_run_in_order_and_a_full_queue_drops_the_oldest():
    errors = []
    worker = BoundedWorker('test', 3, errors.append)
    started, gate = threading.Event(), threading.Event()
    done = []
    try:
        # The first job holds the worker while the queue fills.
        assert worker.submit(lambda: (started.set(), gate.wait()))
        assert started.wait(10)
        kept = [worker.submit(lambda k=k: done.append(k)) for k in range(5)]
        gate.set()
        wait_idle(worker)
    finally:
        worker.stop()
    # Three wait at most: 0 and 1 were dropped for 3 and 4.
    assert kept == [True, True, True, False, False]
    assert done == [2, 3, 4]
    assert errors == []


def test_a_failing_job_is_reported_and_the_next_one_runs():
    errors = []
    worker = BoundedWorker('test', 10, errors.append)
    done = []
    try:
        worker.submit(lambda: 1 / 0)
        worker.submit(lambda: done.append('next'))
        wait_idle(worker)
    finally:
        worker.stop()
    assert [type(e) for e in errors] == [ZeroDivisionError]
    assert done == ['next']


def test_stop_drops_waiting_jobs_and_lets_the_running_one_finish():
    worker = BoundedWorker('test', 10, print)
    started = threading.Event()
    done = []

    def running():
        started.set()
        # Runs until stop() has been called (and has dropped the waiting job), however
        # slowly the machine gets there; stop() then waits for it to finish.
        while not worker.stopping():
            time.sleep(0.001)
        done.append('running')

    worker.submit(running)
    worker.submit(lambda: done.append('waiting'))
    assert started.wait(10)
    worker.stop(timeout=30)
    assert done == ['running']
