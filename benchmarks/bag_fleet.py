# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Many bags: ``scrpe bag ROBOT BAG ... --output-dir`` beside a shell loop of single runs.

``BAGS`` puma600 bags of ``MESSAGES`` joint states each (sqlite3, made as
``bag_peer.py`` makes them) are corrected by one whole process of ``scrpe bag ...
--output-dir`` with ``--jobs 1`` and ``--jobs 2``, and with ``--scheduler`` on a Dask
``LocalCluster`` of two worker processes (one thread each) started beforehand, as a
cluster runs before its jobs come; the peer of each is what a fleet does without it:
one ``scrpe bag --output`` process per bag, one after the other. The figures are
throughputs (messages of all bags per second of wall time, median of ``repeat``
rounds, each round running the loop and every run once) and, for the cluster, per
worker. Every output is checked equal to the single run's
(``test/bag/test_bag_many.py`` does it byte for byte) by its summary line.

    .venv/bin/python benchmarks/bag_fleet.py [--quick] [--repeat 3]
"""

import argparse
import os
import shutil
import statistics
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bag_peer import make_bag  # noqa: E402, I100 (beside this file)
from children import print_table, run_child  # noqa: E402

BIN = os.path.dirname(sys.executable)
BAGS = 4
MESSAGES = 100_000
QUICK_MESSAGES = 10_000


def command(*arguments, work: str):
    """Return a scrpe bag command line for puma600 (model cache in work/cache)."""
    return [os.path.join(BIN, 'scrpe'), 'bag', 'puma600', *arguments, '--errors',
            'puma600', '--force', '--cache-dir', os.path.join(work, 'cache')]


def timed(argv) -> tuple:
    """Return (wall s, the lines printed) of one whole process."""
    child = run_child(argv)
    return child.wall, child.output.splitlines()


def shell_loop(sources, work: str) -> tuple:
    """One process per bag, one after another: (wall s, their summary lines)."""
    wall, lines = 0.0, []
    for source in sources:
        seconds, printed = timed(command(source, '--output', os.path.join(
            work, 'single', os.path.basename(source)), work=work))
        wall += seconds
        lines += printed
    return wall, lines


def _lines_alike(ours, theirs) -> None:
    """Check that a many-bag run and the single runs print the same summary lines."""
    def figures(lines):
        return sorted(line.split(' -> ')[0] for line in lines if ' -> ' in line
                      and 'bags written' not in line)
    if figures(ours) != figures(theirs):
        raise RuntimeError('the many-bag run and the single runs disagree')


def measure(quick: bool = False, repeat: int = 3, bags: int = BAGS) -> list:
    """Throughput of --jobs 1, --jobs 2 and a 2-worker Dask cluster beside a shell loop."""
    messages = QUICK_MESSAGES if quick else MESSAGES
    repeat = 1 if quick else repeat
    work = tempfile.mkdtemp(prefix='scrpe_bag_fleet_')
    cluster = None
    try:
        os.mkdir(os.path.join(work, 'single'))
        sources = [os.path.join(work, f'robot{k}_day') for k in range(bags)]
        for source in sources:
            make_bag(source, messages, 'sqlite3')
        timed(command(sources[0], '--output', os.path.join(work, 'warm'), work=work))
        total = bags * messages
        runs = {f'--jobs {n}': command(*sources, '--output-dir', os.path.join(work, f'jobs{n}'),
                                       '--jobs', str(n), work=work) for n in (1, 2)}
        try:
            from distributed import LocalCluster
        except ImportError:
            LocalCluster = None
        if LocalCluster is not None:
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            runs['2-worker Dask LocalCluster'] = command(
                *sources, '--output-dir', os.path.join(work, 'dask'), '--scheduler',
                cluster.scheduler_address, work=work)
        # Rounds of every run, the loop first in each: a shared machine's load, which
        # comes and goes, falls on all of them alike.
        walls = {label: [] for label in ['loop'] + list(runs)}
        for _ in range(repeat):
            wall, single_lines = shell_loop(sources, work)
            walls['loop'].append(wall)
            for label, argv in runs.items():
                wall, lines = timed(argv)
                _lines_alike(lines, single_lines)
                walls[label].append(wall)
        peer = total / statistics.median(walls['loop'])
        figures = []
        for label in runs:
            ours = total / statistics.median(walls[label])
            figures.append({'name': f'{bags} bags x {messages} msgs, {label}: throughput '
                                    'vs a shell loop of single runs',
                            'ours': ours, 'peer': peer, 'unit': 'msg/s'})
            if label.startswith('2-worker'):
                figures.append({'name': f'{bags} bags x {messages} msgs, {label}: per worker '
                                        'vs one single run',
                                'ours': ours / 2, 'peer': peer, 'unit': 'msg/s'})
        return figures
    finally:
        if cluster is not None:
            cluster.close()
        shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help=f'{QUICK_MESSAGES} messages a bag')
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args(argv)
    figures = measure(args.quick, args.repeat)
    print('scrpe bag --output-dir beside single runs in a loop: medians of '
          f'{1 if args.quick else args.repeat}')
    print_table(figures)
    return 0


if __name__ == '__main__':
    sys.exit(main())
