"""A progress bar on a terminal (the command line's; the core reports counts only)."""

import sys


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
