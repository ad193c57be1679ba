# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Peak memory of the commands whose input length is the user's: flat, not growing.

``scrpe evaluate --csv`` (a table of puma600 configurations, second order, to a file)
and ``scrpe sensitivity --workspace --samples`` (puma600, first order) are run as
whole processes at two sizes, ten times apart; peak RSS (os.wait4 of the child) at the
larger size in the scrpe column, at the smaller one in the peer column: "scrpe / peer"
is how memory grows with the input (bounded: within 1.2). ``scrpe plan-poses
--candidates`` is not chunked but refuses more than ``MAX_CANDIDATES``; its peak at
the limit is the third figure. Exit status 1 when a ratio is over 1.2.

    .venv/bin/python benchmarks/memory_bounds.py [--quick]
"""

import argparse
import os
import shutil
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from children import print_table, run_child  # noqa: E402, I100 (beside this file)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from scrpe_ros.calibration.pose_planning import MAX_CANDIDATES  # noqa: E402, I100
from scrpe_ros.model.robot_file import load_robot  # noqa: E402
from scrpe_ros.resources import resolve  # noqa: E402

#: Rows of the evaluate --csv tables and samples of the workspace map: (small, large).
TABLE_SIZES = (100_000, 1_000_000)
QUICK_TABLE_SIZES = (20_000, 200_000)
SAMPLES = (100_000, 1_000_000)
QUICK_SAMPLES = (10_000, 100_000)
#: Peak at the larger input over the peak at the smaller one: at most this is bounded.
BOUNDED = 1.2


def scrpe(*argv) -> list:
    """Return the command line of ``scrpe ARGV`` in this Python."""
    return [sys.executable, '-m', 'scrpe_ros.cli'] + list(argv)


def write_table(path: str, rows: int) -> None:
    """Write ``rows`` random puma600 configurations (file units) as a CSV."""
    robot = load_robot(resolve('puma600'))
    rng = np.random.default_rng(5)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(','.join(robot.joint_names) + '\n')
        for start in range(0, rows, 100_000):
            count = min(100_000, rows - start)
            q = robot.joints_from_si(rng.uniform(-1.5, 1.5, (count, robot.dof)))
            np.savetxt(stream, q, delimiter=',', fmt='%.15g')


def measure(quick: bool = False) -> list:
    """Peak RSS (MB) of evaluate --csv and sensitivity --workspace at two sizes each."""
    tables = QUICK_TABLE_SIZES if quick else TABLE_SIZES
    samples = QUICK_SAMPLES if quick else SAMPLES
    work = tempfile.mkdtemp(prefix='scrpe_memory_bounds_')
    cache = ['--cache-dir', os.path.join(work, 'cache')]
    figures = []
    try:
        peaks = []
        for rows in tables:
            table = os.path.join(work, f'q{rows}.csv')
            write_table(table, rows)
            argv = scrpe('evaluate', 'puma600', '--errors', 'puma600', '--csv', table,
                         '--output', os.path.join(work, 'p.csv'), '--force', *cache)
            run_child(argv)
            peaks.append(run_child(argv).peak_mb)
            os.remove(table)
        figures.append({'name': f'scrpe evaluate --csv peak RSS {tables[1]} vs {tables[0]} '
                                'rows', 'ours': peaks[1], 'peer': peaks[0], 'unit': 'MB',
                        'note': 'peer column: scrpe at the shorter table'})
        peaks = [run_child(scrpe('sensitivity', 'puma600', '--errors', 'puma600',
                                 '--workspace', '--samples', str(n), '--csv',
                                 os.path.join(work, 's.csv'), '--force', *cache)).peak_mb
                 for n in samples]
        figures.append({'name': f'scrpe sensitivity --workspace peak RSS {samples[1]} vs '
                                f'{samples[0]} samples', 'ours': peaks[1], 'peer': peaks[0],
                        'unit': 'MB', 'note': 'peer column: scrpe at the fewer samples'})
        if not quick:
            peak = run_child(scrpe('plan-poses', 'puma600', '--count', '30', '--candidates',
                                   str(MAX_CANDIDATES), '--output',
                                   os.path.join(work, 'poses.csv'), '--force',
                                   *cache)).peak_mb
            figures.append({'name': f'scrpe plan-poses peak RSS at --candidates '
                                    f'{MAX_CANDIDATES} (the limit)', 'ours': peak,
                            'peer': None, 'unit': 'MB'})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return figures


def main(argv=None) -> int:
    """Print the figures; exit 1 when a peak grew more than BOUNDED with its input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--quick', action='store_true',
                        help=f'sizes {QUICK_TABLE_SIZES} rows, {QUICK_SAMPLES} samples')
    args = parser.parse_args(argv)
    figures = measure(args.quick)
    print('peak RSS at the larger input (scrpe) and the smaller one (peer column)')
    print_table([f for f in figures if f['peer']])
    for f in figures:
        if not f['peer']:
            print(f'{f["name"]}: {f["ours"]:.4g} {f["unit"]}')
    grown = [f['name'] for f in figures if f['peer'] and f['ours'] > BOUNDED * f['peer']]
    for name in grown:
        print(f'NOT BOUNDED: {name}', file=sys.stderr)
    return 1 if grown else 0


if __name__ == '__main__':
    sys.exit(main())
