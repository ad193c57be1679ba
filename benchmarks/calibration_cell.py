# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A simulated laser-tracker cell for the README's calibration walk-through.

It stands in for the tracker: it knows the cell as built (where the tracker stands,
the tool point as machined, the robot's link errors) and measures the configurations
it is given. Three steps:

    .venv/bin/python benchmarks/calibration_cell.py cad --output cell.yaml
    .venv/bin/python benchmarks/calibration_cell.py measure cell.yaml poses.csv \
        --output measured.csv
    .venv/bin/python benchmarks/calibration_cell.py check cell_calibrated.yaml cell_errors.yaml

``cad`` writes the robot file as drawn (puma600 with a 100 mm tool, no base: the
tracker frame is unknown); ``measure`` fills x, y, z of a plan-poses CSV with tracker
readings of the tool point (20 um noise, three readings 3 mm off: a beam break, a
bumped nest); ``check`` compares what ``scrpe evaluate ROBOT --errors ERRORS`` predicts
with the cell as built at 1000 new configurations and prints RMS and maximum.

The cell as built: tracker at (2.1, -0.8, 0.3) m, turned 35 deg about z (and tilted
by 1-2 deg), the tool point 3.0 mm off the drawing, the links with errors of about
1 mm / 1 mrad (the same as the tests' ``true_errors(1)``).
"""

import argparse
import os
import sys

import numpy as np
from scrpe_ros.calibration.measurements import Measurements, write_measurements
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms
from scrpe_ros.model_loading import load_compiled_model
from scrpe_ros.resources import resolve
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

NOISE = 20e-6
TRACKER = frame_transforms([2.1, -0.8, 0.3, 0.02, -0.03, 0.61])
TOOL_AS_BUILT = [0.0021, -0.0013, 0.1017]
OUTLIER_ROWS = (5, 17, 30)


def link_errors() -> np.ndarray:
    """About 1 mm on lengths and 1 mrad on angles, signs random (seed 1)."""
    rng = np.random.default_rng(1)
    return rng.uniform(0.5e-3, 1.5e-3, (6, 5)) * rng.choice([-1, 1], (6, 5))


def as_built(robot, q) -> np.ndarray:
    """Tool point positions (M, 3) in the tracker frame, exact, no noise."""
    flange = exact_pose(robot, q, link_errors())
    tool = np.append(TOOL_AS_BUILT, 1.0)
    return (TRACKER @ flange @ tool)[:, :3]


def cad(args) -> None:
    with open(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml')) as stream:
        drawing = yaml.safe_load(stream)
    drawing['name'] = 'puma600_cell'
    drawing['tool'] = {'xyz': [0.0, 0.0, 0.1], 'rpy': [0.0, 0.0, 0.0]}
    with open(args.output, 'w') as stream:
        yaml.safe_dump(drawing, stream, sort_keys=False)


def measure(args) -> None:
    robot = load_robot(resolve(args.robot))
    with open(args.poses, newline='') as stream:
        lines = stream.read().splitlines()
    header, rows = lines[0].split(','), [line.split(',') for line in lines[1:] if line]
    n = robot.dof
    q = robot.joints_to_si(np.array([[float(v) for v in row[:n]] for row in rows]))
    flange = load_robot(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml'))
    rng = np.random.default_rng(args.seed)
    position = as_built(flange, q) + rng.normal(0, NOISE, (len(q), 3))
    direction = rng.normal(size=(len(OUTLIER_ROWS), 3))
    bad = [r for r in OUTLIER_ROWS if r < len(q)]
    position[bad] += 3e-3 * (direction / np.linalg.norm(direction, axis=1)[:, None])[:len(bad)]
    if header[n:] != ['x', 'y', 'z']:
        raise SystemExit('measure: expects a --position-only plan (x, y, z columns)')
    write_measurements(args.output, robot, Measurements(q=q, position=position))
    print(f'measured {len(q)} configurations into {args.output} (data rows '
          f'{", ".join(str(r + 1) for r in bad)} are bad readings)')


def check(args) -> None:
    robot = load_robot(resolve(args.robot))
    errors = load_errors(resolve(args.errors, 'errors'), robot)
    model = load_compiled_model(robot, 2)
    q = robot.sample_configurations(1000, seed=1234)
    T, dT = model.pose_and_delta(q, errors)
    flange = load_robot(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml'))
    miss = np.linalg.norm((T + dT)[:, :3, 3] - as_built(flange, q), axis=1)
    print(f'{args.robot} + {args.errors} against the cell as built, 1000 new '
          f'configurations: RMS {np.sqrt(np.mean(miss ** 2)) * 1e6:.1f} um, max '
          f'{miss.max() * 1e6:.1f} um')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='step', required=True)
    p = sub.add_parser('cad')
    p.add_argument('--output', required=True)
    p.set_defaults(run=cad)
    p = sub.add_parser('measure')
    p.add_argument('robot')
    p.add_argument('poses')
    p.add_argument('--output', required=True)
    p.add_argument('--seed', type=int, default=2)
    p.set_defaults(run=measure)
    p = sub.add_parser('check')
    p.add_argument('robot')
    p.add_argument('errors')
    p.set_defaults(run=check)
    args = parser.parse_args(argv)
    try:
        args.run(args)
    except (ValueError, OSError) as exc:
        print(f'calibration_cell.py {args.step}: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
