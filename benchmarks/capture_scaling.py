# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe capture``'s detector: time per joint state and peak memory as the stream grows.

    .venv/bin/python benchmarks/capture_scaling.py [--states 20000] [--check]

A stream of 6-joint states at 100 Hz and tracker readings at 50 Hz goes through
:class:`scrpe_ros.calibration.capture_session.CaptureSession` as ``scrpe capture`` feeds
it (samples in stamp order, ``evaluate_ready`` every 4096 samples): 1.5 s holds and
0.5 s ramps, and long stretches where the joints creep (a break every few samples inside the still
window: each state breaks the run and starts one with all but its first states: the
case that was quadratic). Measured at N and 10 N states: microseconds per state and
the peak of the Python heap (tracemalloc) during the feed; the detector's peak over one
hold of N and 10 N states; and its time per state of creeping joints with runs ten
times longer (a 10 s --min-still). Linear time and bounded memory give ratios
near 1 (the session's peak holds the rows found too, the output: one per 8 s);
``--check`` exits 1 when a ratio passes 2, or 1.5 for the detector's memory (a
measurement, run by hand or by ``scrpe bench``, not a test).
"""

import argparse
import sys
import time
import tracemalloc

import numpy as np
from scrpe_ros.calibration.capture_session import CaptureSession, StillDetector

JOINTS = [f'joint{k}' for k in range(1, 7)]


def stream(states: int, creep: float = 1.2e-6, seed: int = 0):
    """Yield ('joints' | 'reading', stamp ns, values) in stamp order."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, 6)
    k = 0
    while k < states:
        kind = k // 200 % 4  # hold, ramp, creep, creep: 2 s each
        for step in range(200):
            if k >= states:
                return
            if kind == 1:
                q = q + 0.005
            elif kind > 1:
                # Within --still (1e-4) for ~83 states: each state breaks the run
                # and starts one with all but the first of its states.
                q = q + creep
            stamp = k * 10**7
            yield 'joints', stamp, q
            if k % 2 == 0:
                yield 'reading', stamp + 3 * 10**6, np.array([q[0], q[1], q[2]]) * 0.1
            k += 1


def feed(states: int, trace: bool = False, min_still: float = 1.0, creep: float = 1.2e-6):
    """Feed ``states`` joint states (and readings); return (s, peak heap bytes or 0)."""
    session = CaptureSession(JOINTS, min_still=min_still)
    samples = list(stream(states, creep))
    if trace:
        tracemalloc.start()
    start = time.perf_counter()
    for n, (kind, stamp, values) in enumerate(samples):
        if kind == 'joints':
            session.add_joint_state(stamp, JOINTS, values)
        else:
            session.add_measurement(stamp, values)
        if n % 4096 == 4095:
            session.evaluate_ready()
    elapsed = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1] if trace else 0
    tracemalloc.stop()
    session.finish()
    return elapsed, peak


def detector_run(states: int, creep: float, min_still: float = 1.0, trace: bool = False):
    """Run the detector alone over joints moving ``creep`` a state: (s, peak heap or 0)."""
    detector = StillDetector(1e-4, min_still)
    Q = 0.3 + creep * np.arange(states)[:, None] * np.ones(6)
    if trace:
        tracemalloc.start()
    start = time.perf_counter()
    for k, q in enumerate(Q):
        detector.add(k * 10**7, q)
    elapsed = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1] if trace else 0
    tracemalloc.stop()
    return elapsed, peak


def measure(quick: bool = False, states: int = 0) -> list:
    """Return the figures: time per state (untraced) and peak heap, 10 N beside N states."""
    n = states or (5000 if quick else 20000)
    feed(1000, trace=True)  # first-call allocations (caches) out of the way
    times = [feed(size)[0] / size * 1e6 for size in (n, 10 * n)]
    peaks = [feed(size, trace=True)[1] / 1e6 for size in (n, 10 * n)]
    holds = [detector_run(size, creep=0.0, trace=True)[1] / 1e6 for size in (n, 10 * n)]
    # Creep only, 10 times slower with a 10 s --min-still: runs of ~830 states, not ~83.
    window = [detector_run(n, min_still=m, creep=c)[0] / n * 1e6
              for m, c in ((1.0, 1.2e-6), (10.0, 1.2e-7))]
    return [
        {'name': f'capture detector: time per joint state, {10 * n} vs {n} states',
         'ours': times[1], 'peer': times[0], 'unit': 'us'},
        {'name': f'capture session: peak heap with its rows (one per 8 s), {10 * n} vs {n} '
                 'states',
         'ours': peaks[1], 'peer': peaks[0], 'unit': 'MB'},
        {'name': f'capture detector: peak heap, one hold of {10 * n} vs {n} states',
         'ours': holds[1], 'peer': holds[0], 'unit': 'MB'},
        {'name': f'capture detector: time per creeping state, --min-still 10 vs 1 ({n} '
                 'states)', 'ours': window[1], 'peer': window[0], 'unit': 'us'},
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--states', type=int, default=20000)
    parser.add_argument('--check', action='store_true')
    args = parser.parse_args(argv)
    rows = measure(states=args.states)
    failed = False
    for row, limit in zip(rows, (2.0, 2.0, 1.5, 2.0)):
        ratio = row['ours'] / row['peer']
        failed |= ratio > limit
        print(f"{row['name']}: {row['ours']:.3g} vs {row['peer']:.3g} {row['unit']} "
              f'(ratio {ratio:.2f}, limit {limit:g})')
    return 1 if args.check and failed else 0


if __name__ == '__main__':
    sys.exit(main())
