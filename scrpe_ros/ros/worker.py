# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""A worker thread for the node's slow requests, so that joint states never wait for them."""

import collections
import threading
from typing import Callable


class BoundedWorker:
    """
    Runs submitted jobs one at a time, in order, on one daemon thread.

    At most ``depth`` jobs wait (like a subscription's KEEP_LAST history): submitting
    to a full queue drops the oldest waiting job and returns False. ``on_error`` gets
    any exception a job raises; the worker goes on with the next one.
    """

    def __init__(self, name: str, depth: int, on_error: Callable[[BaseException], None]):
        self._jobs = collections.deque()
        self._depth = depth
        self._on_error = on_error
        self._condition = threading.Condition()
        self._stopping = False
        self._idle = True
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> bool:
        """Queue ``job``; False when an older waiting job had to be dropped for it."""
        with self._condition:
            kept = len(self._jobs) < self._depth
            if not kept:
                self._jobs.popleft()
            self._jobs.append(job)
            self._condition.notify()
        return kept

    def stopping(self) -> bool:
        """Whether :meth:`stop` was called (a running job may end early on it)."""
        return self._stopping

    def idle(self) -> bool:
        """Whether no job is running or waiting."""
        with self._condition:
            return self._idle and not self._jobs

    def stop(self, timeout: float = 5.0) -> None:
        """Drop the waiting jobs, let the running one finish (up to ``timeout`` s)."""
        with self._condition:
            self._stopping = True
            self._jobs.clear()
            self._condition.notify()
        self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._condition:
                self._idle = True
                while not self._jobs and not self._stopping:
                    self._condition.wait()
                if self._stopping:
                    return
                job = self._jobs.popleft()
                self._idle = False
            try:
                job()
            except Exception as exc:  # noqa: B902 (reported, the worker goes on)
                self._on_error(exc)
