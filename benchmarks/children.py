# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
What the benchmarks share: one child process measured, and a table of figures.

``run_child`` runs a command as a child and returns its wall time, peak RSS and CPU
time (``os.wait4``), reading its output before waiting so that a chatty child cannot
fill the pipe and stall; ``print_table`` prints figures {name, ours, peer, unit} as
``scrpe bench`` takes them.
"""

import os
import subprocess
import time
from typing import NamedTuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Child(NamedTuple):
    """One finished child: wall s, peak RSS MB, CPU s (user + system), its output."""

    wall: float
    peak_mb: float
    cpu: float
    output: str


def run_child(command, keep: str = 'stdout', status: int = 0) -> Child:
    """
    Run ``command`` (in the checkout) and measure it; RuntimeError unless it exits ``status``.

    ``keep`` names the stream returned as :attr:`Child.output` (the other is discarded);
    a failure names the command and the end of its standard error when that is kept.
    """
    start = time.perf_counter()
    pipes = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL, keep: subprocess.PIPE}
    child = subprocess.Popen(command, cwd=ROOT, **pipes)
    stream = child.stdout if keep == 'stdout' else child.stderr
    output = stream.read().decode()
    stream.close()
    _, raw, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(raw)
    if code != status:
        detail = f': {output[-400:]}' if keep == 'stderr' else ''
        raise RuntimeError(f'{" ".join(map(str, command[:3]))} exited {code}{detail}')
    return Child(wall, usage.ru_maxrss / 1024.0, usage.ru_utime + usage.ru_stime, output)


def print_table(figures, peer_name: str = 'peer') -> None:
    """Print figures as a table: name, ours, peer, ratio, unit."""
    width = max(len(f['name']) for f in figures)
    print(f'{"":{width}s} {"scrpe":>10s} {peer_name:>10s} {"ratio":>7s}')
    for f in figures:
        ratio = f['ours'] / f['peer'] if f['ours'] and f['peer'] else float('nan')
        print(f'{f["name"]:{width}s} {f["ours"]:10.4g} {f["peer"]:10.4g} {ratio:7.2f}'
              f'  {f["unit"]}')
