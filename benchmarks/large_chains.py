# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Chains of 20 to 40 joints: whole-process times and peak memory, medians of runs.

For test/data/hyper20.yaml and coil30.yaml and their 40-joint siblings (written to a
temporary folder): ``scrpe evaluate`` with a cold cache (an empty folder) and a warm
one, ``scrpe derive`` of C and of the nested text (``--no-cache``), the error and joint
Jacobians built in a fresh process, and the refusal of the expanded text of a 12-joint
hyper arm (second order). Each cell is the median of ``--runs`` runs (default 3),
wall seconds and the peak RSS of the process (MB).

    .venv/bin/python benchmarks/large_chains.py [--runs 3]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from children import run_child  # noqa: E402, I100 (beside this file)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, 'test', 'data')
SCRPE = [sys.executable, '-m', 'scrpe_ros.cli']
JACOBIAN = ('import sys\n'
            'import scrpe_ros\n'
            'from scrpe_ros.model_loading import load_error_jacobian, load_joint_jacobian\n'
            'robot = scrpe_ros.load_robot(sys.argv[1])\n'
            'load = load_error_jacobian if sys.argv[2] == "errors" else load_joint_jacobian\n'
            'load(robot, 2, use_cache=False)\n')


def chain_file(folder: str, kind: str, count: int) -> str:
    """Write the ``kind`` (hyper, coil) chain of ``count`` joints; return its path."""
    lines = [f'name: {kind}{count}', 'units: {length: m, angle: deg}', 'joints:']
    for i in range(count):
        alpha = (90 if i % 2 == 0 else -90) if kind == 'hyper' else 900 / count
        lines.append(f'  - {{name: joint{i + 1}, type: revolute, theta: 0, d: 0, '
                     f'a: {1 / count!r}, alpha: {alpha!r}}}')
    path = os.path.join(folder, f'{kind}{count}.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
    return path


def measure(argv, runs: int, before=None, status: int = 0):
    """Return (median wall s, median peak RSS MB) of ``argv``; ``before()`` runs first."""
    walls, peaks = [], []
    for _ in range(runs):
        if before is not None:
            before()
        try:
            child = run_child(argv, keep='stderr', status=status)
        except RuntimeError as exc:
            raise SystemExit(str(exc)) from None
        walls.append(child.wall)
        peaks.append(child.peak_mb)
    return statistics.median(walls), statistics.median(peaks)


def figures(quick: bool = False) -> list:
    """
    Return the figures for ``scrpe bench``: a list of {name, ours, peer, unit, note}.

    ``scrpe evaluate`` cold and warm and the two Jacobians of each chain (wall s, peak
    RSS in the note; issue #20's target for 30 joints: 2 s a whole process); ``quick``:
    one run each, the 20- and 30-joint chains only.
    """
    runs = 1 if quick else 3
    rows = []
    with tempfile.TemporaryDirectory(prefix='scrpe-large-') as folder:
        robots = [os.path.join(DATA, 'hyper20.yaml'), os.path.join(DATA, 'coil30.yaml')]
        if not quick:
            robots += [chain_file(folder, 'hyper', 40), chain_file(folder, 'coil', 40)]
        cache = os.path.join(folder, 'cache')

        def empty_cache():
            subprocess.run(['rm', '-rf', cache], check=True)

        for path in robots:
            name = os.path.splitext(os.path.basename(path))[0]
            count = int(''.join(c for c in name if c.isdigit()))
            joints = ['--joints'] + [str(5 * ((i % 7) - 3)) for i in range(count)]
            evaluate = SCRPE + ['evaluate', path, '--cache-dir', cache] + joints
            cases = [('scrpe evaluate, cold cache', evaluate, empty_cache),
                     ('scrpe evaluate, warm cache', evaluate, None)]
            cases += [(f'{wrt} Jacobian, fresh process',
                       [sys.executable, '-c', JACOBIAN, path, wrt], None)
                      for wrt in ('errors', 'joints')]
            for label, argv, before in cases:
                seconds, peak = measure(argv, runs, before)
                rows.append({'name': f'{name}: {label}', 'ours': seconds, 'peer': None,
                             'unit': 's', 'note': f'peak {peak:.0f} MB'})
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='scrpe-large-') as folder:
        robots = [os.path.join(DATA, 'hyper20.yaml'), os.path.join(DATA, 'coil30.yaml'),
                  chain_file(folder, 'hyper', 40), chain_file(folder, 'coil', 40)]
        hyper12 = chain_file(folder, 'hyper', 12)
        cache = os.path.join(folder, 'cache')

        def empty_cache():
            subprocess.run(['rm', '-rf', cache], check=True)

        print(f'# benchmarks/large_chains.py: median of {args.runs} runs, wall s (peak RSS '
              f'MB); {os.cpu_count()} CPUs; other load on the machine is not controlled')
        header = (f'{"robot":<8} {"evaluate cold":>14} {"evaluate warm":>14} '
                  f'{"derive C":>12} {"nested":>12} {"error J":>12} {"joint J":>12}')
        print(header)
        print('-' * len(header))
        for path in robots:
            name = os.path.splitext(os.path.basename(path))[0]
            count = int(''.join(c for c in name if c.isdigit()))
            joints = ['--joints'] + [str(5 * ((i % 7) - 3)) for i in range(count)]
            evaluate = SCRPE + ['evaluate', path, '--cache-dir', cache] + joints
            cells = [measure(evaluate, args.runs, empty_cache)]
            cells.append(measure(evaluate, args.runs))
            derive = SCRPE + ['derive', path, '--order', '2', '--no-cache']
            cells.append(measure(derive + ['--format', 'c'], args.runs))
            cells.append(measure(derive + ['--form', 'nested'], args.runs))
            for wrt in ('errors', 'joints'):
                cells.append(measure([sys.executable, '-c', JACOBIAN, path, wrt], args.runs))
            print(f'{name:<8} ' + ' '.join(f'{f"{s:.2f} ({m:.0f})":>{14 if k < 2 else 12}}'
                                           for k, (s, m) in enumerate(cells)), flush=True)
        seconds, _ = measure(SCRPE + ['derive', hyper12, '--order', '2', '--no-cache'],
                             args.runs, status=2)
        print(f'# scrpe derive hyper12.yaml --order 2 (expanded text, refused): {seconds:.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
