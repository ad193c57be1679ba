# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe bench``: every speed figure beside its peer, measured in one run.

A registry of figures (:data:`FIGURES`), each a function that returns a list of dicts
``{name, ours, peer, unit}`` (``peer`` None where there is none; ``note`` optional):
the derivation beside the paper's Table 2 (VAX 11/750, MACSYMA) and the naive SymPy
derivation (``benchmarks/naive_sympy.py``), each in a fresh process so that no SymPy
cache is shared; the compiled model (tape build, cache load, evaluation); one
evaluation (from every input form) and batches beside NumPy and Pinocchio
(``benchmarks/fk_peers.py``); many bags with 1 and 2 jobs and on a Dask cluster
beside a shell loop of single runs (``benchmarks/bag_fleet.py``);
``scrpe bag``, ``scrpe identify`` and the node beside their peers
(``benchmarks/bag_peer.py``, ``identify_peer.py``, ``node_peer.py``); whole
processes; the size sweep. A figure whose script is missing is skipped with a note.
Scripts run in a child process each (``measure(quick=...)``), so that what they
import (rclpy, Pinocchio) stays out of this one. ``--markdown PAGE`` fills the page
template (``benchmarks/performance.md.in``) with the tables and the machine and
writes it whole (``make bench`` writes docs/performance.md). Measurements, not tests.
"""

import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from typing import Callable, NamedTuple, Optional

import numpy as np
import yaml

from .common import add_force_argument, check_outputs
from ..files import atomic_open
from ..model.robot_file import load_robot
from ..resources import resolve

#: Table 2 of the paper (VAX 11/750, MACSYMA), seconds: robot -> (first, second).
PAPER_TABLE_2 = {
    'planar3': (41.33, 55.27),
    'minimover5': (50.42, 175.45),
    'stanford': (83.23, 277.65),
    'elbow': (84.22, 284.65),
    'puma600': (85.27, 290.00),
}
#: The checkout's benchmarks/ (the figures' scripts, the page template).
BENCHMARKS = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'benchmarks')
_NAIVE = os.path.join(BENCHMARKS, 'naive_sympy.py')
#: The template of docs/performance.md: its prose with {{machine}} and {{figure:KEY}}.
TEMPLATE = os.path.join(BENCHMARKS, 'performance.md.in')
#: Fresh-process derivations per figure (their median); one with --quick.
REPEATS = 3
_DERIVE = ('import sys, time\n'
           'from scrpe_ros.resources import resolve\n'
           'from scrpe_ros.model.description import load_robot\n'
           'from scrpe_ros.symbolic.expanded import expanded_text, TermModel\n'
           'from scrpe_ros.symbolic.options import Selection\n'
           'robot = load_robot(resolve(sys.argv[1]))\n'
           'start = time.perf_counter()\n'
           "expanded_text(TermModel(robot, int(sys.argv[2])), Selection(show=('dT',)))\n"
           'print(f"{time.perf_counter() - start:.4f}")\n')
#: Joints of the robots of the size sweep.
SWEEP_SIZES = tuple(range(6, 13))


def add_parser(sub) -> None:
    p = sub.add_parser('bench', help='every speed figure beside its peer, in one run',
                       description=__doc__.strip().splitlines()[0])
    p.add_argument('--figures', nargs='+', choices=[f.key for f in FIGURES],
                   default=None, metavar='FIGURE',
                   help='figures to measure (default all: '
                        f'{" ".join(f.key for f in FIGURES)})')
    p.add_argument('--robots', nargs='+', default=list(PAPER_TABLE_2),
                   metavar='ROBOT', help='robots of the derivation and model figures '
                                         '(default: the five of Table 2)')
    p.add_argument('--quick', action='store_true',
                   help='a short run: one fresh process per derivation, naive SymPy only '
                        'for puma600, smaller batches, short peer runs')
    p.add_argument('--naive-timeout', type=float, default=120.0, metavar='S',
                   help='give up on one naive SymPy run after S seconds (default 120)')
    p.add_argument('--no-naive', action='store_true', help='skip the naive SymPy runs')
    p.add_argument('--no-sweep', action='store_true',
                   help='skip the size sweep (6..12 joints: code, nested and expanded text)')
    p.add_argument('--sweep-timeout', type=float, default=120.0, metavar='S',
                   help='give up on one expanded derivation of the sweep after S seconds '
                        '(default 120)')
    p.add_argument('--batch', type=int, default=None, metavar='M',
                   help="configurations in the model figure's batch evaluation (default "
                        '1000000, 100000 with --quick)')
    p.add_argument('--markdown', metavar='PAGE.md',
                   help='also write the performance page: the template '
                        'benchmarks/performance.md.in filled with the tables and the '
                        'machine (make bench: docs/performance.md)')
    add_force_argument(p)
    p.set_defaults(run=run)


def _timed_process(argv, timeout: float):
    """Return the float a timing subprocess prints, None on timeout or failure."""
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                              check=False)
    except subprocess.TimeoutExpired:
        return None
    if done.returncode != 0:
        return None
    try:
        return float(done.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return None


def derive_time(name: str, order: int, timeout: float = 600):
    """Time the derivation of dT of ``name`` (expanded, as printed) in a fresh process."""
    return _timed_process([sys.executable, '-c', _DERIVE, name, str(order)], timeout)


def naive_time(name: str, order: int, timeout: float):
    """Time benchmarks/naive_sympy.py; None if it is missing or ran out of time."""
    if not os.path.exists(_NAIVE):
        return None
    return _timed_process([sys.executable, _NAIVE, name, '--order', str(order)], timeout)


def evaluation_times(robot, order: int, batch: int, cache_dir: str) -> dict:
    """
    Time tape build, cache load, single and batch evaluation of one model.

    One evaluation: the median of 5 loops of 2000; the batch: the median of 3.
    """
    from ..model_loading import load_compiled_model
    from ..symbolic.build import build_compiled_model
    rng = np.random.default_rng(1)
    start = time.perf_counter()
    build_compiled_model(robot, order)
    build = time.perf_counter() - start
    load_compiled_model(robot, order, cache_dir=cache_dir)
    start = time.perf_counter()
    model = load_compiled_model(robot, order, cache_dir=cache_dir)
    load = time.perf_counter() - start
    errors = rng.uniform(-1, 1, size=robot.layout.link_shape) * 1e-3
    q = rng.uniform(-1.5, 1.5, size=robot.dof)
    model.evaluate(q, errors)
    loops = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(2000):
            model.evaluate(q, errors)
        loops.append((time.perf_counter() - start) / 2000)
    Q = rng.uniform(-1.5, 1.5, size=(batch, robot.dof))
    model.evaluate(Q[:1000], errors)
    batches = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        model.evaluate(Q, errors)
        batches.append(time.perf_counter() - start)
    rate = batch / float(np.median(batches))
    return {'build': build, 'load': load, 'single': float(np.median(loops)), 'batch': rate}


def whole_process(argv, repeat: int = REPEATS, env=None, timeout=None):
    """Return the median wall time of ``scrpe ARGV`` as a whole process (s)."""
    return whole_process_output(argv, repeat, env, timeout)[0]


def whole_process_output(argv, repeat: int = REPEATS, env=None, timeout=None):
    """Return (median wall time in s, bytes printed) of ``scrpe ARGV``; (None, 0) on failure."""
    times, size = [], 0
    for _ in range(repeat):
        start = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, '-m', 'scrpe_ros.cli'] + list(argv),
                                  capture_output=True, check=False, env=env,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            return None, 0
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            return None, 0
        size = len(done.stdout)
    return float(np.median(times)), size


def sweep_robot(n: int) -> str:
    """
    Return the robot file of the size sweep's N-joint arm.

    The pattern of a 7-joint arm such as the KUKA iiwa (alternating -90/+90 deg
    twists, link offsets d on every other joint, a = 0) continued to N joints.
    """
    lines = [f'name: arm{n}', 'units: {length: m, angle: deg}', 'joints:']
    for i in range(n):
        alpha = 0 if i == n - 1 else (-90 if i % 2 == 0 else 90)
        d = 0.34 if i == 0 else 0.126 if i == n - 1 else 0.4 if i % 2 == 0 else 0
        lines.append(f'  - {{type: revolute, theta: 0, d: {d}, a: 0, alpha: {alpha}}}')
    return '\n'.join(lines) + '\n'


def size_sweep(folder: str, sizes=SWEEP_SIZES, timeout: float = 120.0):
    """
    Yield the size sweep's figures: whole-process derive time and output size.

    Second order, cold (``--no-cache``), 6..12 joints, median of 3 (one run for the
    expanded text): C, Python and FORTRAN ``--subroutine`` (the compiled model's
    program), the nested text form and the expanded one (the paper's), with the
    estimate of its size that ``scrpe derive`` refuses it by (``refused`` over the limit).
    """
    formats = [('C', ['--format', 'c']), ('Python', ['--format', 'python']),
               ('FORTRAN --subroutine', ['--format', 'fortran', '--subroutine']),
               ('nested text', ['--form', 'nested'])]
    from ..model.robot_file import parse_robot
    from ..symbolic.expanded import expanded_size, TermModel
    from ..symbolic.options import DEFAULT_SHOW
    from ..symbolic.render import EXPANDED_TERMS_LIMIT
    for n in sizes:
        path = os.path.join(folder, f'arm{n}.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(sweep_robot(n))
        base = ['derive', path, '--order', '2', '--no-cache']
        for name, extra in formats:
            seconds, size = whole_process_output(base + extra, REPEATS)
            yield {'name': f'arm{n}, {name}', 'ours': seconds, 'peer': None, 'unit': 's',
                   'note': f'{size / 1e3:.0f} KB'}
        # The estimate the expanded text is refused by, beside the size it has.
        terms, characters, _ = expanded_size(TermModel(parse_robot(path, yaml.safe_load(
            sweep_robot(n))), 2), DEFAULT_SHOW, EXPANDED_TERMS_LIMIT)
        estimate = f'estimated {characters / 1e6:.2f} MB'
        if terms > EXPANDED_TERMS_LIMIT:
            yield {'name': f'arm{n}, expanded text', 'ours': None, 'peer': None, 'unit': 's',
                   'note': f'refused: {estimate}, over the limit'}
            continue
        seconds, size = whole_process_output(base, 1, timeout=timeout)
        note = f'{size / 1e6:.2f} MB, {estimate}' if seconds else f'over {timeout:g} s'
        yield {'name': f'arm{n}, expanded text', 'ours': seconds, 'peer': None, 'unit': 's',
               'note': note}


def whole_process_times(cache_dir: str):
    """Yield (label, median s) of whole processes (PUMA 600, second order)."""
    joints = ['--joints', '10', '20', '30', '40', '50', '60', '--errors', 'puma600']
    evaluate = ['evaluate', 'puma600'] + joints
    cases = [
        ('scrpe derive puma600 --order 2 --no-cache (cold, text to a pipe)',
         ['derive', 'puma600', '--order', '2', '--no-cache']),
        ('scrpe evaluate puma600 ... --no-cache (cold)', evaluate + ['--no-cache']),
        ('scrpe evaluate puma600 ... (warm: cache hit)',
         evaluate + ['--cache-dir', cache_dir]),
        ('scrpe derive puma600 --order 2 (warm: cache hit)',
         ['derive', 'puma600', '--order', '2', '--cache-dir', cache_dir]),
    ]
    whole_process(cases[2][1], 1)
    whole_process(cases[3][1], 1)
    for label, argv in cases:
        yield label, whole_process(argv)


def cpu_model() -> str:
    """Return the CPU's model name (/proc/cpuinfo), or 'unknown CPU'."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            for line in stream:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return 'unknown CPU'


class Figure(NamedTuple):
    """One entry of the registry: a table of figures beside their peers."""

    key: str
    title: str
    #: f(args) -> [{name, ours, peer, unit[, note]}], or a script of benchmarks/ ...
    measure: Optional[Callable] = None
    #: ... and its function, called as measure(quick=...) in a child process.
    script: str = ''
    function: str = 'measure'


def derivation_figures(args) -> list:
    """Time the derivation of dT beside Table 2 and naive SymPy, per robot and order (s)."""
    repeat = 1 if args.quick else REPEATS
    rows = []
    for name in args.robots:
        for order in (1, 2):
            times = [derive_time(name, order) for _ in range(repeat)]
            ours = None if None in times else float(np.median(times))
            paper = PAPER_TABLE_2.get(name, (None, None))[order - 1]
            rows.append({'name': f'{name} order {order}: derive dT vs the paper (MACSYMA, '
                                 'VAX 11/750)', 'ours': ours, 'peer': paper, 'unit': 's'})
            if args.no_naive or (args.quick and name != 'puma600'):
                continue
            naive = naive_time(name, order, args.naive_timeout)
            rows.append({'name': f'{name} order {order}: derive dT vs naive SymPy',
                         'ours': ours, 'peer': naive, 'unit': 's',
                         'note': '' if naive else f'naive > {args.naive_timeout:g} s'})
    return rows


def model_figures(args) -> list:
    """Time tape build, cache load, one evaluation, batch rate per robot and order."""
    batch = args.batch or (100_000 if args.quick else 1_000_000)
    rows = []
    with tempfile.TemporaryDirectory(prefix='scrpe-bench-') as cache_dir:
        for name in args.robots:
            robot = load_robot(resolve(name))
            for order in (1, 2):
                numbers = evaluation_times(robot, order, batch, cache_dir)
                label = f'{name} order {order}'
                rows += [{'name': f'{label}: build the tape', 'ours': numbers['build'],
                          'peer': None, 'unit': 's'},
                         {'name': f'{label}: load from the cache', 'ours':
                          numbers['load'] * 1e3, 'peer': None, 'unit': 'ms'},
                         {'name': f'{label}: one evaluate()', 'ours':
                          numbers['single'] * 1e6, 'peer': None, 'unit': 'us'},
                         {'name': f'{label}: evaluate() of {batch} configurations', 'ours':
                          numbers['batch'] / 1e6, 'peer': None, 'unit': 'M/s'}]
    return rows


def whole_process_figures(args) -> list:
    """Time whole processes of the targets (PUMA 600, second order), median of 3."""
    with tempfile.TemporaryDirectory(prefix='scrpe-bench-') as cache_dir:
        return [{'name': label, 'ours': seconds, 'peer': None, 'unit': 's'}
                for label, seconds in whole_process_times(cache_dir)]


def sweep_figures(args) -> list:
    """Run the size sweep: whole-process derive time and output size per size and format."""
    if args.no_sweep:
        return []
    with tempfile.TemporaryDirectory(prefix='scrpe-bench-') as folder:
        return list(size_sweep(folder, timeout=args.sweep_timeout))


#: The registry: every figure of the page, in its order.
FIGURES = (
    Figure('derivation', "Derivation beside the paper's Table 2 and naive SymPy",
           derivation_figures),
    Figure('model', 'The compiled model: tape, cache, evaluation', model_figures),
    Figure('evaluation', 'One evaluation (PUMA 600, second order, with errors)',
           script='fk_peers.py', function='measure_single'),
    Figure('forms', 'One evaluation from every input form (PUMA 600, second order)',
           script='fk_peers.py', function='measure_forms'),
    Figure('batch', 'Batches (PUMA 600, second order, with errors)',
           script='fk_peers.py', function='measure_batch'),
    Figure('native', 'The native path', script='native_eval.py'),
    Figure('bag', '`scrpe bag` beside rosbags and NumPy', script='bag_peer.py'),
    Figure('fleet', 'Many bags: `scrpe bag ... --output-dir` with 1 and 2 jobs and on Dask',
           script='bag_fleet.py'),
    Figure('memory', 'Peak memory against the input length', script='memory_bounds.py'),
    Figure('capture', '`scrpe capture`: the still detector as the stream grows',
           script='capture_scaling.py'),
    Figure('identify', '`scrpe identify` beside scipy least_squares',
           script='identify_peer.py'),
    Figure('node', 'The node beside a bare rclpy relay', script='node_peer.py'),
    Figure('whole-process', 'Whole processes (PUMA 600, second order)',
           whole_process_figures),
    Figure('large', 'Chains of 20 to 40 joints', script='large_chains.py',
           function='figures'),
    Figure('sweep', 'Size sweep: `scrpe derive armN.yaml --order 2 --no-cache`',
           sweep_figures),
)

#: A child's line that carries the figures of a script (JSON).
_FIGURES_LINE = 'SCRPE-BENCH-FIGURES '
_SCRIPT = ('import importlib, json, sys\n'
           'sys.path.insert(0, sys.argv[1])\n'
           'rows = getattr(importlib.import_module(sys.argv[2]), sys.argv[3])('
           'quick=sys.argv[4] == "1")\n'
           f'print("\\n{_FIGURES_LINE}" + json.dumps(rows))\n')


def script_figures(figure: Figure, quick: bool, timeout: float = 3600):
    """Run a figure's script in a child; return (rows, '') or (None, why skipped)."""
    path = os.path.join(BENCHMARKS, figure.script)
    if not os.path.exists(path):
        return None, f'benchmarks/{figure.script} is not here'
    module = os.path.splitext(figure.script)[0]
    try:
        done = subprocess.run([sys.executable, '-c', _SCRIPT, BENCHMARKS, module,
                               figure.function, '1' if quick else '0'], capture_output=True,
                              text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return None, f'benchmarks/{figure.script} ran out of time ({timeout:g} s)'
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith(_FIGURES_LINE)]
    if done.returncode != 0 or not lines:
        last = (done.stderr.strip().splitlines() or ['no figures'])[-1]
        return None, f'benchmarks/{figure.script} failed: {last}'
    return json.loads(lines[-1][len(_FIGURES_LINE):]), ''


def measure_figure(figure: Figure, args):
    """Return (rows, note) of one figure: rows None when it was skipped."""
    if figure.measure is not None:
        return figure.measure(args), ''
    return script_figures(figure, args.quick)


def number(value) -> str:
    """Format a figure: three significant digits, '-' for none."""
    if value is None or (isinstance(value, float) and value != value):
        return '-'
    return f'{value:.3g}'


def figure_table(figure: Figure, rows, note: str) -> str:
    """Return the markdown of one figure: heading, table or why it was skipped."""
    out = [f'### {figure.title}', '']
    if rows is None:
        return '\n'.join(out + [f'Not measured: {note}.', ''])
    if not rows:
        return '\n'.join(out + ['Not measured in this run.', ''])
    out += ['| figure | scrpe | peer | unit | scrpe / peer |', '|---|---:|---:|---|---:|']
    for row in rows:
        ours, peer = row.get('ours'), row.get('peer')
        ratio = number(ours / peer) if ours and peer else '-'
        name = row['name'] + (f' ({row["note"]})' if row.get('note') else '')
        out.append(f'| {name} | {number(ours)} | {number(peer)} | {row["unit"]} | {ratio} |')
    return '\n'.join(out + [''])


def machine_text() -> str:
    """Describe the machine and the run: CPU model, cores, Python, NumPy, load, date."""
    load = ', '.join(f'{v:.1f}' for v in os.getloadavg())
    date = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    return (f'{cpu_model()}, {os.cpu_count()} cores; Python {platform.python_version()}, '
            f'NumPy {np.__version__}; load average {load} at the start; {date}')


def fill_template(template: str, machine: str, tables: dict) -> str:
    """Put ``machine`` and each figure's table into the page template."""
    text = template.replace('{{machine}}', machine)
    for figure in FIGURES:
        text = text.replace('{{figure:%s}}' % figure.key, tables.get(
            figure.key, f'### {figure.title}\n\nNot measured in this run.\n').rstrip('\n'))
    return text


def run(args) -> int:
    if args.batch is not None and args.batch < 1:
        raise ValueError('--batch must be positive')
    if args.markdown:
        check_outputs(args, args.markdown)
        if not os.path.exists(TEMPLATE):
            raise ValueError(f'--markdown: no page template {TEMPLATE}')
    for name in args.robots:
        load_robot(resolve(name))
    machine = machine_text()
    print(f'# scrpe bench: {machine}\n', flush=True)
    tables = {}
    chosen = args.figures or [f.key for f in FIGURES]
    for figure in FIGURES:
        if figure.key in chosen:
            rows, note = measure_figure(figure, args)
            tables[figure.key] = figure_table(figure, rows, note)
            print(tables[figure.key], flush=True)
    if args.markdown:
        with open(TEMPLATE, encoding='utf-8') as stream:
            template = stream.read()
        with atomic_open(args.markdown, encoding='utf-8') as stream:
            stream.write(fill_template(template, machine, tables))
        print(f'{args.markdown}: written')
    return 0
