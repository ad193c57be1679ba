# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""A progress bar on a terminal (the command line's; the core reports counts only)."""

import sys
import threading
import time


class ProgressBar:
    """A minimal progress bar on a terminal stream (does nothing on a pipe or file)."""

    def __init__(self, total: int = 1, stream=None, width: int = 30):
        self.stream = sys.stderr if stream is None else stream
        self.total = max(int(total), 1)
        self.width = width
        self.enabled = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.shown = -1

    def update(self, done: int, total: int = 0) -> None:
        if not self.enabled:
            return
        if total:
            self.total = max(int(total), 1)
        percent = min(100, int(100 * done / self.total))
        if percent == self.shown:
            return
        self.shown = percent
        filled = self.width * percent // 100
        self.stream.write(f'\r[{"#" * filled}{"." * (self.width - filled)}] '
                          f'{percent:3d}% {done}/{self.total}')
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.shown >= 0:
            self.stream.write('\n')
            self.stream.flush()


class Elapsed:
    """
    ``WHAT... 12 s`` on a terminal, from ``delay`` s after the start until the end.

    For work whose length is not known in advance (a derivation): nothing is shown
    when it ends within ``delay`` or when the stream is not a terminal.
    """

    def __init__(self, what: str, delay: float = 2.0, stream=None, period: float = 1.0):
        self.what = what
        self.delay = delay
        self.period = period
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._done = threading.Event()
        self._thread = None
        self._shown = False
        self._start = 0.0

    def __enter__(self):
        self._start = time.monotonic()
        if self.enabled:
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        if self._done.wait(self.delay):
            return
        while True:
            self.stream.write(f'\r{self.what}... {time.monotonic() - self._start:.0f} s')
            self.stream.flush()
            self._shown = True
            if self._done.wait(self.period):
                return

    def __exit__(self, *exc) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join()
        if self._shown:
            self.stream.write(f'\r{self.what}: {time.monotonic() - self._start:.1f} s\n')
            self.stream.flush()
