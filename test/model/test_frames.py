# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Base and tool frames, modified DH, joint limits and the base/tool errors."""

import math

from conftest import build_model_from_expressions
import numpy as np
import pytest
from scrpe_ros import model_loading
from scrpe_ros.evaluation import cache
from scrpe_ros.evaluation.jacobians import parameter_index, parameter_names
from scrpe_ros.model.description import RobotFileError
from scrpe_ros.model.errors_file import errors_to_yaml_dict, load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot, parse_robot
from scrpe_ros.symbolic.build import build_compiled_model, build_error_jacobian
from scrpe_ros.symbolic.model import derive_error_model
import yaml

#: Modified DH in mm/deg with a base, a tool, a prismatic joint and limits (the
#: residual-scaling robot of the issue).
CELL = """
name: cell
units: {length: mm, angle: deg}
convention: mdh
base: {xyz: [2100, -800, 300], rpy: [3, -4, 35]}
tool: {xyz: [12, -7, 140], rpy: [10, 20, 30]}
joints:
  - {name: a1, type: revolute, theta: 0, d: 360, a: 0, alpha: 0, limits: [-170, 170]}
  - {name: a2, type: revolute, theta: -90, d: 0, a: 25, alpha: -90}
  - {name: a3, type: prismatic, theta: 0, d: 200, a: 455, alpha: 90, limits: [0, 300]}
  - {name: a4, type: revolute, theta: 0, d: 420, a: 35, alpha: -90}
"""


def cell():
    return parse_robot('cell.yaml', yaml.safe_load(CELL))


# --- independent kinematics (no code of the package) --------------------------------

def rot(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    R = {'x': [[1, 0, 0], [0, c, -s], [0, s, c]], 'y': [[c, 0, s], [0, 1, 0], [-s, 0, c]],
         'z': [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    T = np.eye(4)
    T[:3, :3] = R
    return T


def trans(x, y, z):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def xyz_rpy(x, y, z, roll, pitch, yaw):
    return trans(x, y, z) @ rot('z', yaw) @ rot('y', pitch) @ rot('x', roll)


def craig_pose(text, q, base_error=None, tool_error=None):
    """T of a robot file in modified DH, from the file's numbers (m, rad)."""
    data = yaml.safe_load(text)
    mm, deg = 1e-3, math.pi / 180
    T = xyz_rpy(*[v * mm for v in data['base']['xyz']],
                *[v * deg for v in data['base']['rpy']])
    if base_error is not None:
        T = T @ xyz_rpy(*base_error)
    for value, joint in zip(q, data['joints']):
        theta, d = joint['theta'] * deg, joint['d'] * mm
        if joint['type'] == 'revolute':
            theta += value
        else:
            d += value
        T = T @ rot('x', joint['alpha'] * deg) @ trans(joint['a'] * mm, 0, 0) \
            @ rot('z', theta) @ trans(0, 0, d)
    T = T @ xyz_rpy(*[v * mm for v in data['tool']['xyz']],
                    *[v * deg for v in data['tool']['rpy']])
    if tool_error is not None:
        T = T @ xyz_rpy(*tool_error)
    return T


# --- the robot file -------------------------------------------------------------------

def test_mdh_base_tool_equal_the_craig_chain():
    robot = cell()
    rng = np.random.default_rng(3)
    for q in rng.uniform(-1.5, 1.5, size=(20, robot.dof)):
        q[2] = abs(q[2]) / 10
        assert np.abs(exact_pose(robot, q) - craig_pose(CELL, q)).max() < 1e-12
    assert robot.joint_names == ('a1', 'a2', 'a3', 'a4')
    assert robot.joints[0].limits == pytest.approx(np.radians([-170, 170]))
    assert robot.joints[2].limits == pytest.approx([0.0, 0.3])


def test_frame_errors_are_displacements_in_the_frames_own_axes():
    """e_base, e_tool: T = base D(e_base) ... tool D(e_tool), D = Trans Rz Ry Rx."""
    robot = cell()
    q = np.array([0.3, -0.4, 0.1, 0.9])
    e = np.zeros(robot.error_count)
    base, tool = [0.01, -0.02, 0.005, 0.03, -0.01, 0.02], [0.002, 0.001, -0.004, 0.1, 0.2, -0.3]
    e[20:26], e[26:] = base, tool
    assert np.abs(exact_pose(robot, q, e) - craig_pose(CELL, q, base, tool)).max() < 1e-12
    # (N, 5) link errors and the full vector with zero frame errors are the same.
    links = np.random.default_rng(0).uniform(-1e-3, 1e-3, (robot.dof, 5))
    full = np.concatenate([links.ravel(), np.zeros(12)])
    assert np.abs(exact_pose(robot, q, links) - exact_pose(robot, q, full)).max() == 0


def test_to_yaml_dict_round_trips_base_tool_and_limits():
    robot = cell()
    again = parse_robot('again.yaml', yaml.safe_load(yaml.safe_dump(robot.to_yaml_dict())))
    assert again.to_yaml_dict() == robot.to_yaml_dict()
    q = np.array([0.3, -0.4, 0.1, 0.9])
    assert np.abs(exact_pose(again, q) - exact_pose(robot, q)).max() < 1e-12
    for mine, theirs in zip(robot.joints, again.joints):
        assert (mine.limits is None) == (theirs.limits is None)
        if mine.limits is not None:
            assert theirs.limits == pytest.approx(mine.limits, abs=1e-12)


def test_base_tool_and_limits_change_the_cache_key():
    data = yaml.safe_load(CELL)
    key = cache.entry_key(cell(), 'compiled', 2)[0]
    for change in ({'base': {'xyz': [2100, -800, 301], 'rpy': [3, -4, 35]}},
                   {'tool': None}, {'convention': 'dh'}):
        other = dict(data, **change)
        assert cache.entry_key(parse_robot('x', other), 'compiled', 2)[0] != key
    limits = yaml.safe_load(CELL)
    limits['joints'][0]['limits'] = [-160, 170]
    assert cache.entry_key(parse_robot('x', limits), 'compiled', 2)[0] != key


def test_sampling_honours_limits_and_defaults():
    robot = cell()
    Q = robot.sample_configurations(2000, seed=1)
    assert Q.shape == (2000, 4)
    low, high = np.radians(-170), np.radians(170)
    assert Q[:, 0].min() >= low and Q[:, 0].max() <= high
    assert Q[:, 0].min() < low + 0.05 and Q[:, 0].max() > high - 0.05
    assert Q[:, 2].min() >= 0 and Q[:, 2].max() <= 0.3 and Q[:, 2].max() > 0.29
    # No limits: revolute over [-pi, pi).
    assert Q[:, 1].min() < -3.1 and Q[:, 1].max() > 3.1
    assert np.array_equal(Q, robot.sample_configurations(2000, seed=1))
    tool = math.hypot(12, 7, 140) * 1e-3
    assert robot.reach == pytest.approx(0.36 + 0.025 + 0.2 + 0.455 + 0.42 + 0.035 + tool)


def test_errors_file_with_base_and_tool_errors(write_yaml):
    robot = cell()
    path = write_yaml('errors:\n  - {theta: 0.01}\n  - null\n  - {d: 0.2}\n  - null\n'
                      'base_error: {x: 1.5, rz: 0.02}\ntool_error: {z: -0.4, ry: 0.01}\n',
                      'e.yaml')
    errors = load_errors(path, robot)
    assert errors.shape == (robot.error_count,)
    names = parameter_names(robot)
    assert names[20:] == ['base_x', 'base_y', 'base_z', 'base_rx', 'base_ry', 'base_rz',
                          'tool_x', 'tool_y', 'tool_z', 'tool_rx', 'tool_ry', 'tool_rz']
    assert errors[parameter_index('theta1', robot)] == pytest.approx(math.radians(0.01))
    assert errors[parameter_index('d3', robot)] == pytest.approx(0.0002)
    assert errors[parameter_index('base_x', robot)] == pytest.approx(0.0015)
    assert errors[parameter_index('Dbase_rz', robot)] == pytest.approx(math.radians(0.02))
    assert errors[parameter_index('tool_z', robot)] == pytest.approx(-0.0004)
    assert errors[parameter_index('tool_ry', robot)] == pytest.approx(math.radians(0.01))
    assert np.count_nonzero(errors) == 6
    again = write_yaml(yaml.safe_dump(errors_to_yaml_dict(robot, errors)), 'again.yaml')
    assert np.allclose(load_errors(again, robot), errors, rtol=1e-12, atol=0)
    # Only frame errors: no errors: list needed.
    only = load_errors(write_yaml('tool_error: {x: 1}\n', 'only.yaml'), robot)
    assert only[parameter_index('tool_x', robot)] == pytest.approx(0.001)
    assert np.count_nonzero(only) == 1


BAD = [
    ('base: {xyz: [0, 0], rpy: [0, 0, 0]}\n', 'base: xyz must be a list of three numbers'),
    ('tool: {xyz: [0, 0, 0], rpy: [0, 0, 0], scale: 2}\n', "tool: unknown key 'scale'"),
    ('base: [0, 0, 0]\n', 'base: must be a mapping'),
    ('convention: craig\n', "convention: unknown convention 'craig'"),
    ('base_error: {x: 1, q: 2}\n', "base_error: unknown key 'q'"),
]


@pytest.mark.parametrize('extra,message', BAD)
def test_bad_frames_get_one_line(write_yaml, extra, message):
    text = 'joints:\n  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\n' + extra
    path = write_yaml(text)
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    assert str(info.value).startswith(path + ': ')
    assert message in str(info.value) and '\n' not in str(info.value)


@pytest.mark.parametrize('limits,message', [
    ('[1, -1]', 'limits: lower 1 is not below upper -1'),
    ('[0]', 'limits must be [lower, upper]'),
    ('[0, .inf]', 'limits must be finite')])
def test_bad_limits_name_the_joint(write_yaml, limits, message):
    path = write_yaml('joints:\n  - {name: j, type: revolute, theta: 0, d: 0, a: 1, alpha: 0,'
                      f' limits: {limits}}}\n')
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    assert str(info.value).startswith(f'{path}: joint 1 (j): ')
    assert message in str(info.value)


def test_mdh_refuses_beta(write_yaml):
    path = write_yaml('convention: mdh\njoints:\n'
                      '  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0, beta: 1}\n')
    with pytest.raises(RobotFileError, match='joint 1 .*beta: not used with convention mdh'):
        load_robot(path)


# --- the model with base and tool errors -------------------------------------------------

def _residuals(robot, model, q, errors):
    out = []
    for eps in (1e-2, 1e-3, 1e-4):
        nominal, delta = model.pose_and_delta(q, eps * errors)
        assert np.abs(nominal - exact_pose(robot, q)).max() < 1e-12
        out.append(np.abs(nominal + delta - exact_pose(robot, q, eps * errors)).max())
    return out


@pytest.mark.parametrize('order,ratio', [(1, 100), (2, 1000)])
def test_residual_scaling_with_base_tool_mdh_and_prismatic(order, ratio):
    """Compiled and printed models: 100x (order 1), 1000x (order 2) per decade of eps."""
    robot = cell()
    rng = np.random.default_rng(5)
    q = robot.sample_configurations(5, seed=2)
    scale = np.concatenate([np.tile([1, .1, .1, 1, 1], robot.dof), [.1] * 3, [1] * 3,
                            [.1] * 3, [1] * 3])
    errors = rng.uniform(-1, 1, robot.error_count) * scale
    frames_only = errors.copy()
    frames_only[:5 * robot.dof] = 0
    compiled = build_compiled_model(robot, order)
    printed = build_model_from_expressions(derive_error_model(robot, order))
    for model in (compiled, printed):
        for e in (errors, frames_only):
            residuals = _residuals(robot, model, q, e)
            for big, small in zip(residuals, residuals[1:]):
                assert big / small == pytest.approx(ratio, rel=0.2), (order, residuals)


def test_printed_model_names_the_frame_symbols():
    model = derive_error_model(cell(), 1)
    names = {s.name for s in model.flat_errors}
    assert {'Dbase_x', 'Dbase_rz', 'Dtool_x', 'Dtool_rz'} <= names
    assert {'base_x', 'base_y', 'base_z', 'tool_x', 'tool_y', 'tool_z'} == {
        s.name for s in model.length_values if s.name.startswith(('base', 'tool'))}
    used = set().union(*(e.free_symbols for e in model.dT1))
    assert {s.name for s in used} >= {'Dbase_x', 'Dtool_rz', 'Dtheta1', 'Dd3'}
    # A robot file without base or tool prints the paper's model alone.
    plain = derive_error_model(load_robot_text('joints:\n  - {type: revolute, theta: 0, '
                                               'd: 0, a: 1, alpha: 0}\n'), 1)
    assert len(plain.flat_errors) == 5


def load_robot_text(text):
    return parse_robot('plain.yaml', yaml.safe_load(text))


def test_error_jacobian_has_the_twelve_frame_columns():
    """d(T + dT)/de of the compiled model, checked by central differences of the model."""
    robot = cell()
    jacobian = build_error_jacobian(robot, 2)
    model = build_compiled_model(robot, 2)
    q = robot.sample_configurations(3, seed=4)
    errors = np.random.default_rng(1).uniform(-1e-3, 1e-3, robot.error_count)
    D = jacobian.derivatives(q, errors)
    assert D.shape == (3, 3, 4, robot.error_count)
    h = 1e-6
    for k in range(robot.error_count):
        step = np.zeros(robot.error_count)
        step[k] = h
        plus = sum(model.pose_and_delta(q, errors + step))
        minus = sum(model.pose_and_delta(q, errors - step))
        numeric = ((plus - minus) / (2 * h))[:, :3, :]
        assert np.abs(D[..., k] - numeric).max() < 1e-7, parameter_names(robot)[k]
    # Base x moves the tool point along the base's x axis, whatever the joints do.
    base_x = D[..., :3, 3, parameter_index('base_x', robot)]
    assert np.allclose(base_x, robot.base_matrix()[:3, 0], atol=1e-6)


def test_pipeline_error_jacobian_and_cache_self_check(tmp_path):
    robot = cell()
    assert model_loading.load_error_jacobian(robot, 1).columns == robot.error_count
    model = model_loading.load_compiled_model(robot, 2, cache_dir=str(tmp_path))
    again = model_loading.load_compiled_model(robot, 2, cache_dir=str(tmp_path), warn=pytest.fail)
    e = np.linspace(-1e-3, 1e-3, robot.error_count)
    q = np.array([0.1, 0.2, 0.05, -0.3])
    assert np.abs(again.pose_and_delta(q, e)[1] - model.pose_and_delta(q, e)[1]).max() == 0
    # The self-check sees a base-error coefficient 0.1 % off.
    k = parameter_index('base_y', robot)

    def parts(q, errors):
        T, plus = model.pose_and_delta(q, errors)
        _, minus = model.pose_and_delta(q, -errors)
        plus[:3, 3] += 1e-3 * errors[k] * robot.base_matrix()[:3, 1]
        minus[:3, 3] -= 1e-3 * errors[k] * robot.base_matrix()[:3, 1]
        return T, (plus - minus) / 2, (plus + minus) / 2

    cache.check_against_exact(robot, 2, cache.compiled_parts(model), np.random.default_rng(0))
    with pytest.raises(cache.CacheError, match='dT\\(1\\)'):
        cache.check_against_exact(robot, 2, parts, np.random.default_rng(0))


def test_compensation_stays_within_joint_limits():
    from scrpe_ros.calibration.compensation import compensate
    text = """
name: planar
units: {length: m, angle: deg}
joints:
  - {type: revolute, theta: 0, d: 0, a: 0.5, alpha: 0, limits: [-90, 40]}
  - {type: revolute, theta: 0, d: 0, a: 0.5, alpha: 0}
  - {type: revolute, theta: 0, d: 0, a: 0.5, alpha: 0}
"""
    limited = parse_robot('limited.yaml', yaml.safe_load(text))
    free = parse_robot('free.yaml', yaml.safe_load(text.replace(', limits: [-90, 40]', '')))
    q_c = np.radians([40.0, 20.0, -70.0])
    errors = np.zeros((3, 5))
    errors[0, 0] = -1e-3  # joint 1 reads 1 mrad low: compensation must turn it further
    results = [compensate(build_compiled_model(r, 2), model_loading.load_joint_jacobian(r, 1),
                          q_c, errors) for r in (free, limited)]
    assert results[0].q[0] > np.radians(40) + 5e-4
    assert results[1].q[0] <= np.radians(40)
    # The other joints make up for most of it (position first; clipping joint 1
    # alone would leave 1.3 mm): a planar arm cannot also fix the orientation.
    assert results[1].residual_position < 1e-5


def test_generated_python_takes_the_frame_errors(tmp_path):
    """The generated Python of a robot with frames takes e with 5N + 12 entries."""
    from scrpe_ros.symbolic.printers import PRINTERS, Selection
    small = yaml.safe_load(CELL)
    small['joints'] = small['joints'][:2]
    robot = parse_robot('small.yaml', small)
    model = derive_error_model(robot, 1)
    source = PRINTERS['python'](model, Selection(show=('T0N', 'dT')))
    namespace = {}
    exec(compile(source, 'generated', 'exec'), namespace)  # noqa: S102 (our own output)
    q = np.array([0.3, -0.4])
    e = np.random.default_rng(2).uniform(-1e-3, 1e-3, robot.error_count)
    T, dT = build_compiled_model(robot, 1).pose_and_delta(q, e)
    assert np.abs(np.array(namespace['T0N'](q)) - T[:3].ravel()).max() < 1e-12
    assert np.abs(np.array(namespace['dT'](q, e)) - dT[:3].ravel()).max() < 1e-12
    c = PRINTERS['c'](model, Selection(show=('dT',)))
    assert f'const double e[{robot.error_count}]' in c


def test_evaluate_takes_base_and_tool_errors_from_the_errors_file(tmp_path, capsys):
    """The evaluate command: T = base D(e_base) ... tool D(e_tool), in file units."""
    import json
    from scrpe_ros.cli import main
    robot_file = tmp_path / 'cell.yaml'
    robot_file.write_text(CELL)
    errors_file = tmp_path / 'errors.yaml'
    errors_file.write_text('errors: [{theta: 0.02}, {}, {d: 0.3}, {}]\n'
                           'base_error: {x: 0.4, rz: 0.03}\ntool_error: {y: -0.2, rx: 0.05}\n')
    assert main(['evaluate', str(robot_file), '--joints', '10', '-20', '50', '30',
                 '--errors', str(errors_file), '--json', '--no-cache']) == 0
    doc = json.loads(capsys.readouterr().out)
    robot = cell()
    q = robot.joints_to_si([10, -20, 50, 30])
    e = load_errors(str(errors_file), robot)
    exact = exact_pose(robot, q, e)
    corrected = np.array(doc['corrected'])
    assert np.abs(corrected[:3, 3] * 1e-3 - exact[:3, 3]).max() < 1e-9
    assert np.abs(corrected[:3, :3] - exact[:3, :3]).max() < 1e-8
    # The frame errors are most of it: 0.4 mm at the base alone.
    links_only = exact_pose(robot, q, e[:20].reshape(4, 5))
    assert np.linalg.norm(exact[:3, 3] - links_only[:3, 3]) > 3e-4
