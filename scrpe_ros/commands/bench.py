"""
``scrpe bench``: derivation, cache and evaluation speed beside the paper's Table 2.

For the five robots of Table 2 (planar3, minimover5, stanford, elbow, puma600), first
and second order: the paper's VAX 11/750 MACSYMA time, the straightforward SymPy
derivation (``benchmarks/naive_sympy.py``: expand prod A_i(m + eps Dm) in eps) and
``scrpe``'s own derivation (the default 'fast' level), each timed in a fresh process
so that no SymPy cache is shared; then the compiled model: building its tape, loading
it from the cache (read, checks, compile), one evaluation (nominal, dT, corrected
pose, magnitudes) and a vectorised batch. Measurements, not tests.
"""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

from ..resources import resolve
from ..robot import load_robot

#: Table 2 of the paper (VAX 11/750, MACSYMA), seconds: robot -> (first, second).
PAPER_TABLE_2 = {
    'planar3': (41.33, 55.27),
    'minimover5': (50.42, 175.45),
    'stanford': (83.23, 277.65),
    'elbow': (84.22, 284.65),
    'puma600': (85.27, 290.00),
}
_NAIVE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'benchmarks', 'naive_sympy.py')
_DERIVE = ('import sys, time\n'
           'from scrpe_ros.resources import resolve\n'
           'from scrpe_ros.robot import load_robot\n'
           'from scrpe_ros.symbolic.expanded import expanded_text, TermModel\n'
           'from scrpe_ros.symbolic.options import Selection\n'
           'robot = load_robot(resolve(sys.argv[1]))\n'
           'start = time.perf_counter()\n'
           "expanded_text(TermModel(robot, int(sys.argv[2])), Selection(show=('dT',)))\n"
           'print(f"{time.perf_counter() - start:.4f}")\n')
#: Joints of the robots of the size sweep.
SWEEP_SIZES = tuple(range(6, 13))


def add_parser(sub) -> None:
    p = sub.add_parser('bench', help='time derivation, cache and evaluation (Table 2)',
                       description=__doc__.splitlines()[0])
    p.add_argument('--robots', nargs='+', default=list(PAPER_TABLE_2),
                   metavar='ROBOT', help='robots to time (default: the five of Table 2)')
    p.add_argument('--quick', action='store_true',
                   help='naive SymPy only for puma600, smaller batches')
    p.add_argument('--naive-timeout', type=float, default=120.0, metavar='S',
                   help='give up on one naive SymPy run after S seconds (default 120)')
    p.add_argument('--no-naive', action='store_true', help='skip the naive SymPy runs')
    p.add_argument('--no-sweep', action='store_true',
                   help='skip the size sweep (6..12 joints: code, nested and expanded text)')
    p.add_argument('--sweep-timeout', type=float, default=120.0, metavar='S',
                   help='give up on one expanded derivation of the sweep after S seconds '
                        '(default 120)')
    p.add_argument('--batch', type=int, default=None, metavar='M',
                   help='configurations in the batch evaluation (default 1000000, '
                        '100000 with --quick)')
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
    """Time tape build, cache load, single and batch evaluation of one model."""
    from ..symbolic.build import build_compiled_model
    from ..pipeline import load_compiled_model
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
    best = float('inf')
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(2000):
            model.evaluate(q, errors)
        best = min(best, (time.perf_counter() - start) / 2000)
    Q = rng.uniform(-1.5, 1.5, size=(batch, robot.dof))
    model.evaluate(Q[:1000], errors)
    fastest = float('inf')
    for _ in range(3):
        start = time.perf_counter()
        model.evaluate(Q, errors)
        fastest = min(fastest, time.perf_counter() - start)
    rate = batch / fastest
    return {'build': build, 'load': load, 'single': best, 'batch': rate}


def whole_process(argv, repeat: int = 3, env=None, timeout=None):
    """Return the best wall time of ``scrpe ARGV`` as a whole process (s)."""
    return whole_process_output(argv, repeat, env, timeout)[0]


def whole_process_output(argv, repeat: int = 3, env=None, timeout=None):
    """Return (best wall time in s, bytes printed) of ``scrpe ARGV``; (None, 0) on failure."""
    best, size = None, 0
    for _ in range(repeat):
        start = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, '-m', 'scrpe_ros.cli'] + list(argv),
                                  capture_output=True, check=False, env=env,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            return None, 0
        elapsed = time.perf_counter() - start
        if done.returncode != 0:
            return None, 0
        best, size = (elapsed if best is None else min(best, elapsed)), len(done.stdout)
    return best, size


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


def size_sweep_lines(folder: str, sizes=SWEEP_SIZES, timeout: float = 120.0):
    """
    Yield the size sweep: whole-process derive times and output sizes, 6..12 joints.

    Second order, cold (``--no-cache``), best of 3 (of 1 for the expanded text): C,
    Python and FORTRAN ``--subroutine`` (the compiled model's program), the nested
    text form and the expanded one (the paper's), with the estimate of its size that
    ``scrpe derive`` refuses it by (``refused`` over the limit).
    """
    formats = [('c', ['--format', 'c']), ('python', ['--format', 'python']),
               ('fortran', ['--format', 'fortran', '--subroutine']),
               ('nested', ['--form', 'nested'])]
    from ..robot import parse_robot
    from ..symbolic.expanded import expanded_size, TermModel
    from ..symbolic.options import DEFAULT_SHOW
    from ..symbolic.render import EXPANDED_TERMS_LIMIT
    header = (f'{"joints":>6} ' + ' '.join(f'{name + " s":>9} {"KB":>6}' for name, _ in formats)
              + f' {"text s":>8} {"text MB":>8} {"est MB":>7}')
    yield header
    yield '-' * len(header)
    for n in sizes:
        path = os.path.join(folder, f'arm{n}.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(sweep_robot(n))
        base = ['derive', path, '--order', '2', '--no-cache']
        cells = []
        for _, extra in formats:
            seconds, size = whole_process_output(base + extra)
            cells.append(f'{_seconds(seconds):>9} {size / 1e3:>6.0f}')
        # The estimate the expanded text is refused by, beside the size it has.
        terms, characters, _ = expanded_size(TermModel(parse_robot(path, yaml.safe_load(
            sweep_robot(n))), 2), DEFAULT_SHOW, EXPANDED_TERMS_LIMIT)
        if terms > EXPANDED_TERMS_LIMIT:
            text = f'{"refused":>8} {"-":>8}'
        else:
            seconds, size = whole_process_output(base, 1, timeout=timeout)
            text = f'{_seconds(seconds):>8} {size / 1e6:>8.2f}' if seconds else \
                f'{">" + str(int(timeout)):>8} {"-":>8}'
        yield f'{n:>6} ' + ' '.join(cells) + f' {text} {characters / 1e6:>7.2f}'


def whole_process_lines(cache_dir: str):
    """Yield the whole-process timings of the targets (PUMA 600, second order)."""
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
        yield f'#   {label}: {_seconds(whole_process(argv))} s'


def _seconds(value) -> str:
    return '-' if value is None else f'{value:.2f}'


def machine() -> str:
    """Describe the machine: CPUs, CPU model, Python and NumPy versions."""
    model = 'unknown CPU'
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            for line in stream:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return (f'{os.cpu_count()} CPUs, {model}, Python {sys.version.split()[0]}, '
            f'numpy {np.__version__}')


def run(args) -> int:
    batch = args.batch or (100_000 if args.quick else 1_000_000)
    if batch < 1:
        raise ValueError('--batch must be positive')
    robots = [(name, load_robot(resolve(name))) for name in args.robots]
    print(f'# scrpe bench: {machine()}')
    print("# derivation times in s (fresh process each); VAX = the paper's Table 2 "
          '(MACSYMA, VAX 11/750)')
    header = (f'{"robot":<11} {"DOF":>3} {"ord":>3} {"VAX":>7} {"naive":>7} '
              f'{"scrpe":>6} {"x naive":>8} {"tape":>6} {"load ms":>7} {"eval us":>7} '
              f'{"batch /s":>10}')
    print(header)
    print('-' * len(header))
    with tempfile.TemporaryDirectory(prefix='scrpe-bench-') as cache_dir:
        for name, robot in robots:
            for order in (1, 2):
                paper = PAPER_TABLE_2.get(name, (None, None))[order - 1]
                ours = derive_time(name, order)
                naive = None
                if not args.no_naive and (not args.quick or name == 'puma600'):
                    naive = naive_time(name, order, args.naive_timeout)
                    if naive is None:
                        naive_text = f'>{args.naive_timeout:.0f}'
                    else:
                        naive_text = _seconds(naive)
                else:
                    naive_text = '-'
                ratio = f'{naive / ours:.0f}x' if naive and ours else '-'
                numbers = evaluation_times(robot, order, batch, cache_dir)
                print(f'{name:<11} {robot.dof:>3} {order:>3} {_seconds(paper):>7} '
                      f'{naive_text:>7} {_seconds(ours):>6} {ratio:>8} '
                      f'{numbers["build"]:>6.3f} {numbers["load"] * 1e3:>7.1f} '
                      f'{numbers["single"] * 1e6:>7.1f} {numbers["batch"]:>10.3g}',
                      flush=True)
        print('# tape: build the compiled model; load: from the cache (read, checks, '
              'compile); eval: one evaluate() (best of 5 x 2000); batch: evaluate() '
              f'of {batch} configurations (best of 3)')
        print('# whole process, best of 3:')
        for line in whole_process_lines(cache_dir):
            print(line, flush=True)
        if not args.no_sweep:
            print('# size sweep: scrpe derive armN.yaml --order 2 --no-cache, whole process '
                  '(s, best of 3; expanded text: 1 run), output size; armN: '
                  'scrpe_ros.commands.bench.sweep_robot')
            for line in size_sweep_lines(cache_dir, timeout=args.sweep_timeout):
                print(line, flush=True)
    return 0
