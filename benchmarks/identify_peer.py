# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe identify`` against scipy least_squares on the exact kinematics, same parameters.

The case is the README's tracker cell (benchmarks/calibration_cell.py): puma600 with a
CAD tool point, the tracker frame unknown (``--estimate-base --estimate-tool``), link
errors of about 1 mm / 1 mrad, 20 um noise, position data only; ROWS fitted rows and
1000 new configurations to validate on. Both sides run as whole processes (imports
included), model and Jacobian from a warm cache for scrpe:

- scrpe: ``scrpe identify cell.yaml measured.csv --estimate-base --estimate-tool
  --validate check.csv ...`` (both error models fitted, report written);
- peer: this file's ``peer`` step: Kabsch registration of the nominal points, then
  one ``scipy.optimize.least_squares`` (trust-region reflective, finite-difference
  Jacobian, x_scale='jac') on :func:`scrpe_ros.model.kinematics.exact_pose` over the
  parameters scrpe's report identified (link errors, base, tool point).

Wall time and peak RSS (os.wait4 of each child) per run, median of ``--repeat``;
validation RMS (position, um) of both on check.csv. The data are clean, so both fit
plain least squares. The bounded-memory check (:func:`row_limit_figures`): the peak
RSS extrapolated to identify's row limit beside the documented 1 GB, and a file one
row above the limit refused in one line (exit 2) without being read whole.

    .venv/bin/python benchmarks/identify_peer.py [--rows 60 1000 10000] [--repeat 3]
"""

import argparse
import json
import os
import statistics
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from children import print_table, run_child  # noqa: E402, I100 (beside this file)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.dirname(os.path.abspath(__file__))
BIN = os.path.dirname(sys.executable)
ROWS = (60, 1000, 10000)
QUICK_ROWS = (60, 1000)
VALIDATION_ROWS = 1000


def measured(command):
    """Return (wall s, peak RSS MB, stdout, CPU s) of ``command`` run as a child."""
    child = run_child(command)
    return child.wall, child.peak_mb, child.output, child.cpu


def make_case(work: str, rows: int) -> dict:
    """Write cell.yaml, measured.csv (``rows``) and check.csv into ``work``."""
    sys.path.insert(0, HERE)
    import calibration_cell
    from scrpe_ros.calibration.measurements import Measurements, write_measurements
    from scrpe_ros.model.robot_file import load_robot
    cell = os.path.join(work, 'cell.yaml')
    calibration_cell.cad(argparse.Namespace(output=cell))
    robot = load_robot(cell)
    flange = load_robot(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml'))
    paths = {'robot': cell}
    rng = np.random.default_rng(2)
    for name, count, seed in (('measured', rows, 11), ('check', VALIDATION_ROWS, 1234)):
        q = robot.sample_configurations(count, seed=seed)
        position = calibration_cell.as_built(flange, q) + rng.normal(
            0, calibration_cell.NOISE, (count, 3))
        paths[name] = os.path.join(work, f'{name}.csv')
        write_measurements(paths[name], robot, Measurements(q=q, position=position))
    return paths


def scrpe_command(paths: dict, work: str) -> list:
    """Return the scrpe identify command line of the case (report in work/report.json)."""
    return [os.path.join(BIN, 'scrpe'), 'identify', paths['robot'], paths['measured'],
            '--estimate-base', '--estimate-tool', '--validate', paths['check'],
            '--output', os.path.join(work, 'errors.yaml'),
            '--output-robot', os.path.join(work, 'calibrated.yaml'),
            '--report', os.path.join(work, 'report.json'), '--force',
            '--cache-dir', os.path.join(work, 'cache')]


def free_parameters(report: dict) -> list:
    """Return the names of the parameters scrpe identified (links, then base and tool)."""
    ident = report['identifiability']
    links = [p['name'] for p in report['parameters'] if p['identified']]
    kept = set(ident['fixed']) | {item['parameter'] for item in ident['unidentifiable']}
    frames = [f'{frame}_{key}' for frame in ('base', 'tool')
              for key in ('x', 'y', 'z', 'rx', 'ry', 'rz')]
    return links + [name for name in frames if name not in kept]


def peer(args) -> int:
    """Fit with scipy least_squares on exact_pose; print JSON: validation RMS (m)."""
    from scipy.optimize import least_squares
    from scrpe_ros.model.kinematics import exact_pose
    from scrpe_ros.model.robot_file import load_robot
    robot = load_robot(args.robot)
    names = list(robot.layout.names)
    free = [names.index(name) for name in args.free]

    def read(path):
        table = np.loadtxt(path, delimiter=',', skiprows=1)
        return robot.joints_to_si(table[:, :robot.dof]), table[:, robot.dof:robot.dof + 3]

    q, measured_points = read(args.measured)
    q_check, check_points = read(args.check)
    zero = np.zeros(robot.layout.size)
    nominal = exact_pose(robot, q, zero)[:, :3, 3]
    # Kabsch: the rigid motion that takes the nominal points onto the measured ones.
    a, b = nominal.mean(axis=0), measured_points.mean(axis=0)
    U, _, Vt = np.linalg.svd((nominal - a).T @ (measured_points - b))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    rotation = Vt.T @ flip @ U.T
    registration = np.eye(4)
    registration[:3, :3], registration[:3, 3] = rotation, b - rotation @ a

    def points(values, joints):
        full = zero.copy()
        full[free] = values
        return (registration @ exact_pose(robot, joints, full))[:, :3, 3]

    def residual(values):
        return (points(values, q) - measured_points).ravel()

    fit = least_squares(residual, np.zeros(len(free)), method='trf', x_scale='jac',
                        ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=200)
    miss = np.linalg.norm(points(fit.x, q_check) - check_points, axis=1)
    print(json.dumps({'validation_rms': float(np.sqrt(np.mean(miss ** 2))),
                      'nfev': int(fit.nfev)}))
    return 0


def measure(quick: bool = False, rows=None, repeat: int = 3) -> list:
    """
    Time both sides per row count; return a list of dicts {name, ours, peer, unit}.

    Figures: whole-process wall time (s), peak RSS (MB), CPU time (user + system, s:
    the steadier figure on a shared machine), validation RMS (um); medians of
    ``repeat`` runs (one warm-up scrpe run first fills the model cache).
    """
    rows = rows or (QUICK_ROWS if quick else ROWS)
    figures = []
    peaks = {}
    with tempfile.TemporaryDirectory(prefix='scrpe_identify_bench_') as work:
        for count in rows:
            paths = make_case(work, count)
            command = scrpe_command(paths, work)
            measured(command)
            with open(os.path.join(work, 'report.json'), encoding='utf-8') as stream:
                report = json.load(stream)
            ours_rms = report['validation'][0]['after']['rms']
            peer_command = [sys.executable, os.path.abspath(__file__), 'peer',
                            paths['robot'], paths['measured'], paths['check'],
                            '--free'] + free_parameters(report)
            ours = []
            for _ in range(repeat):
                wall, rss, _, cpu = measured(command)
                ours.append((wall, rss, cpu))
            theirs = []
            for _ in range(repeat):
                wall, rss, out, cpu = measured(peer_command)
                theirs.append((wall, rss, cpu))
            peer_rms = json.loads(out.strip().splitlines()[-1])['validation_rms']
            for k, (label, unit) in enumerate((('time', 's'), ('peak RSS', 'MB'),
                                               ('CPU time', 's'))):
                figures.append({'name': f'scrpe identify, {count} rows: {label}',
                                'ours': statistics.median(run[k] for run in ours),
                                'peer': statistics.median(run[k] for run in theirs),
                                'unit': unit})
            figures.append({'name': f'scrpe identify, {count} rows: validation RMS',
                            'ours': ours_rms * 1e6, 'peer': peer_rms * 1e6, 'unit': 'um'})
            peaks[count] = statistics.median(run[1] for run in ours)
        figures += row_limit_figures(work, peaks)
    return figures


#: The memory (MB) the row limit is documented to keep a fit near (docs/calibration.md).
LIMIT_MB = 1024.0


def row_limit_figures(work: str, peaks: dict) -> list:
    """
    Check memory is bounded: the peak RSS at the row limit, and a file above it refused.

    ``peaks``: {rows: peak RSS MB} of the timed runs; the growth per row between the
    two largest counts, extrapolated to :func:`~scrpe_ros.calibration.identification.row_limit`,
    is set beside :data:`LIMIT_MB`. A file of one row more than the limit must exit 2
    (one line), its reading stopped at the limit (its peak RSS is reported).
    """
    from scrpe_ros.calibration.identification import row_limit
    from scrpe_ros.model.robot_file import load_robot
    limit = row_limit(3)
    figures = []
    if len(peaks) >= 2:
        (small, low), (large, high) = sorted(peaks.items())[-2:]
        at_limit = high + (high - low) / (large - small) * (limit - large)
        figures.append({'name': f'scrpe identify, {limit} rows (the limit): peak RSS '
                                'extrapolated, against the documented bound',
                        'ours': at_limit, 'peer': LIMIT_MB, 'unit': 'MB'})
    robot_path = os.path.join(ROOT, 'config', 'robots', 'puma600.yaml')
    robot = load_robot(robot_path)
    big = os.path.join(work, 'above_limit.csv')
    values = np.random.default_rng(0).uniform(-1, 1, (limit + 1, robot.dof + 3))
    np.savetxt(big, values, delimiter=',', fmt='%.6f', comments='',
               header=','.join(list(robot.joint_names) + ['x', 'y', 'z']))
    child = run_child([os.path.join(BIN, 'scrpe'), 'identify', robot_path, big,
                       '--output', os.path.join(work, 'refused.yaml'),
                       '--cache-dir', os.path.join(work, 'cache')], keep='stderr', status=2)
    if 'identification takes at most' not in child.output \
            or child.output.count('\n') != 1:
        raise RuntimeError(f'{limit + 1} rows: not the one-line refusal: {child.output!r}')
    figures.append({'name': f'scrpe identify, {limit + 1} rows (refused): peak RSS, '
                            'against the documented bound',
                    'ours': child.peak_mb, 'peer': LIMIT_MB, 'unit': 'MB'})
    return figures


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='step')
    p = sub.add_parser('peer', help='the scipy peer on one data set (JSON on stdout)')
    p.add_argument('robot')
    p.add_argument('measured')
    p.add_argument('check')
    p.add_argument('--free', nargs='+', required=True)
    parser.add_argument('--rows', type=int, nargs='+', default=None)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--quick', action='store_true', help=f'rows {QUICK_ROWS}')
    args = parser.parse_args(argv)
    if args.step == 'peer':
        return peer(args)
    figures = measure(args.quick, args.rows, args.repeat)
    print(f'scrpe identify vs scipy least_squares on exact_pose: medians of {args.repeat} '
          'whole-process runs')
    print_table(figures, 'scipy')
    return 0


if __name__ == '__main__':
    sys.exit(main())
