# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""A calibration cell: tracker frame, tool point, outliers, holdout, refusals, pose planning."""

import importlib.util
import json
import os

from conftest import robot_path, ROOT
import numpy as np
import pytest
from scrpe_ros.calibration.identification import FRAME_NAMES, Identifier, split_holdout
from scrpe_ros.calibration.measurements import Measurements, read_measurements, write_measurements
from scrpe_ros.calibration.pose_planning import plan_poses
from scrpe_ros.cli import main
from scrpe_ros.model.kinematics import dh_parameters, exact_pose, link_transforms
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms
from scrpe_ros.model_loading import load_compiled_model, load_error_jacobian
from test_identify import NOISE, true_errors

#: The tracker frame: 2.1 m, -0.8 m, 0.3 m away and turned 35 deg (plus a tilt).
BASE = frame_transforms(np.array([2.1, -0.8, 0.3, 0.02, -0.03, 0.61]))
#: The tool point in the CAD drawing, and as built (off by about 2 mm).
CAD_TOOL = frame_transforms(np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0]))
TOOL = frame_transforms(np.array([0.0021, -0.0013, 0.1017, 0.0, 0.0, 0.0]))
OUTLIER_ROWS = (5, 17, 40)


@pytest.fixture(scope='module')
def puma():
    robot = load_robot(robot_path('puma600'))
    return robot, load_compiled_model(robot, 2, use_cache=False), load_error_jacobian(robot, 2)


def tracker_data(robot, truth, count, seed, outliers=OUTLIER_ROWS):
    """Tool point in the tracker frame, 20 um noise, 3 mm readings gone wrong."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    position = (BASE @ exact_pose(robot, q, truth) @ TOOL)[:, :3, 3]
    position += rng.normal(0, NOISE, position.shape)
    direction = rng.normal(size=(len(outliers), 3))
    position[list(outliers)] += 3e-3 * direction / np.linalg.norm(direction, axis=1)[:, None]
    return Measurements(q=q, position=position)


def validation_rms(robot, model, result, truth, seed=3, count=300):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, robot.dof))
    actual = (BASE @ exact_pose(robot, q, truth) @ TOOL)[:, :3, 3]
    T, dT = model.pose_and_delta(q, result.errors)
    predicted = (result.base @ (T + dT) @ result.tool)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((predicted - actual) ** 2, axis=1))))


def run_cli(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_tracker_cell_base_tool_and_links_to_the_noise(puma):
    """Base metres away, tool off by mm, 1 mm / 1 mrad links, 20 um noise, 3 mm outliers."""
    robot, model, jacobian = puma
    truth = true_errors(1)
    data = tracker_data(robot, truth, 80, seed=2)
    fitted, held = split_holdout(data.count, 0.2)
    result = Identifier(model, jacobian, data, tool=CAD_TOOL).fit(
        estimate_base=True, estimate_tool=True, holdout=held)
    assert validation_rms(robot, model, result, truth) < 3 * NOISE
    # The outliers, and only they, are listed, with residuals of about 3 mm.
    assert [row for row, *_ in result.outliers] == list(OUTLIER_ROWS)
    assert all(2.5e-3 < position < 3.5e-3 for _, position, _, _ in result.outliers)
    held_out = {row for row, *_, flag in result.outliers if flag}
    assert held_out == set(OUTLIER_ROWS) & set(held.tolist())
    # The inliers of both sets are fitted to the noise.
    inliers = [i for i, row in enumerate(result.rows) if row not in OUTLIER_ROWS]
    assert result.rms(result.residual_after[inliers])['position'] < 2 * NOISE
    # The tool point as built, seen from link 5 (the last link's lengths trade off
    # against the tool, so only the two together are identifiable): to a few um
    # (4.3 um measured). The tool offset alone and the base are off by what the
    # link errors that trade off against them leave (1.2 mm and 1.4 mm measured).
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (50, robot.dof))
    seen_from_link5 = [
        (link_transforms(*np.moveaxis(dh_parameters(robot, q)[:, 5] + errors[5], -1, 0))
         @ tool)[:, :3, 3] for errors, tool in ((result.errors, result.tool), (truth, TOOL))]
    assert np.linalg.norm(seen_from_link5[0] - seen_from_link5[1], axis=1).max() < 1e-5
    predicted_tool = result.tool[:3, 3]
    assert np.linalg.norm(predicted_tool - TOOL[:3, 3]) < 2e-3
    assert np.linalg.norm(result.base[:3, 3] - BASE[:3, 3]) < 5e-3
    # The first joint's d and theta trade off against the base, the last link's
    # lengths against the tool point: reported, kept at zero.
    trades = {item['parameter']: item['combination']
              for item in result.identifiability.trade_offs(FRAME_NAMES)}
    assert trades['d1'] == ['base_z'] and trades['theta1'] == ['base_rz']
    assert 'tool_z' in trades['d6']


def test_huber_loss_beats_least_squares_with_outliers(puma):
    robot, model, jacobian = puma
    truth = true_errors(4)
    data = tracker_data(robot, truth, 60, seed=5)
    identifier = Identifier(model, jacobian, data, tool=CAD_TOOL)
    options = {'estimate_base': True, 'estimate_tool': True}
    robust = validation_rms(robot, model, identifier.fit(loss='huber', **options), truth)
    plain = validation_rms(robot, model, identifier.fit(loss='linear', **options), truth)
    assert robust < 3 * NOISE
    assert plain > 2 * robust


def test_identify_cli_holdout_outliers_and_order_2(puma, tmp_path, capsys):
    """Flange positions in the robot's frame, one bad reading (data row 10)."""
    robot, _, _ = puma
    rng = np.random.default_rng(7)
    q = rng.uniform(-np.pi, np.pi, (60, 6))
    position = exact_pose(robot, q, true_errors(6))[:, :3, 3] + rng.normal(0, NOISE, (60, 3))
    position[9] += [3e-3, 0.0, 0.0]
    csv_path = str(tmp_path / 'm.csv')
    write_measurements(csv_path, robot, Measurements(q=q, position=position))
    out, report = str(tmp_path / 'e.yaml'), str(tmp_path / 'r.json')
    status, stdout, err = run_cli(['identify', robot_path('puma600'), csv_path, '--output',
                                   out, '--report', report, '--holdout', '0.25',
                                   '--cache-dir', str(tmp_path)], capsys)
    assert status == 0, err
    doc = json.loads(open(report).read())
    assert doc['order'] == 2 and doc['loss'] == 'huber'
    assert doc['fitted'] == 45 and len(doc['holdout']['rows']) == 15
    holdout = doc['holdout']
    assert [o['row'] for o in doc['outliers']] == [10]       # data rows count from 1
    assert doc['outliers'][0]['held_out'] == (10 in holdout['rows'])
    assert doc['outliers'][0]['position'] == pytest.approx(3e-3, rel=0.2)
    assert holdout['without_outliers']['rms']['position'] < 3 * NOISE
    assert holdout['rms']['before']['position'] > 30 * holdout['without_outliers']['rms'][
        'position']
    assert doc['residual_rms']['after']['position'] < 3 * NOISE + (
        0 if 10 in holdout['rows'] else 3e-3 / np.sqrt(45))
    assert 'held-out rows (15)' in stdout and 'outliers (data row' in stdout


def test_sixty_identical_rows_are_refused(tmp_path, capsys):
    path = tmp_path / 'm.csv'
    path.write_text('q1,q2,q3,q4,q5,q6,x,y,z\n' + '10,20,30,40,50,60,0.4,0.1,0.3\n' * 60)
    status, _, err = run_cli(['identify', robot_path('puma600'), str(path), '--output',
                              str(tmp_path / 'e.yaml'), '--cache-dir', str(tmp_path)],
                             capsys)
    assert status == 2 and err.count('\n') == 1
    assert '60 measurements at 1 distinct configuration give 3' in err
    assert not (tmp_path / 'e.yaml').exists()


def test_configurations_that_do_not_span_the_parameters_are_refused(puma, tmp_path):
    """Joint 1 never moves: a rank below the structure's, refused naming parameters."""
    robot, model, jacobian = puma
    data = tracker_data(robot, true_errors(2), 40, seed=3, outliers=())
    data.q[:, 0] = 0.3
    data.q[:, 1] = 0.5
    with pytest.raises(ValueError, match='the measured configurations determine'):
        Identifier(model, jacobian, data).fit()


def test_positions_in_mm_for_a_metre_robot_are_refused_with_the_unit(puma, tmp_path, capsys):
    robot, _, _ = puma
    rng = np.random.default_rng(8)
    q = rng.uniform(-np.pi, np.pi, (40, 6))
    millimetres = exact_pose(robot, q, true_errors(8))[:, :3, 3] * 1e3
    csv_path = str(tmp_path / 'mm.csv')
    write_measurements(csv_path, robot, Measurements(q=q, position=millimetres))
    status, _, err = run_cli(['identify', robot_path('puma600'), csv_path, '--output',
                              str(tmp_path / 'e.yaml'), '--cache-dir', str(tmp_path)],
                             capsys)
    assert status == 2 and err.count('\n') == 1
    assert 'is beyond the small-error bound' in err and '(max_error_length)' in err
    assert 'beyond the robot' in err and 'in mm rather than m' in err
    assert not (tmp_path / 'e.yaml').exists()


@pytest.mark.parametrize('option', ['--output', '--report', '--plot'])
def test_existing_outputs_are_refused_before_any_work(option, tmp_path, capsys):
    existing = tmp_path / 'existing'
    existing.write_text('keep me')
    outputs = {'--output': str(tmp_path / 'e.yaml'), '--report': str(tmp_path / 'r.json'),
               '--plot': str(tmp_path / 'p.png')}
    outputs[option] = str(existing)
    argv = ['identify', robot_path('puma600'), str(tmp_path / 'missing.csv')]
    for key, value in outputs.items():
        argv += [key, value]
    status, _, err = run_cli(argv, capsys)
    assert status == 2 and 'already exists; not overwriting' in err
    assert existing.read_text() == 'keep me'


def test_force_replaces_an_existing_output(puma, tmp_path, capsys):
    robot, _, _ = puma
    q = robot.sample_configurations(40, seed=9)
    csv_path = str(tmp_path / 'm.csv')
    write_measurements(csv_path, robot, Measurements(
        q=q, position=exact_pose(robot, q, true_errors(9))[:, :3, 3]))
    out = tmp_path / 'e.yaml'
    out.write_text('old')
    argv = ['identify', robot_path('puma600'), csv_path, '--output', str(out),
            '--cache-dir', str(tmp_path)]
    assert run_cli(argv, capsys)[0] == 2
    assert run_cli(argv + ['--force'], capsys)[0] == 0
    assert 'errors:' in out.read_text()


def test_planned_poses_are_better_conditioned_and_identify_better(puma, tmp_path, capsys):
    """Same count: planned sets beat random ones in index, condition and validation RMS."""
    robot, model, jacobian = puma
    plan = plan_poses(model, jacobian, 12, position_only=True)
    assert plan.index > plan.random['index_best']
    assert plan.condition_number < plan.random['condition_number_best']
    check = robot.sample_configurations(500, seed=99)

    def validation(q, truth, seed):
        rng = np.random.default_rng(seed)
        position = exact_pose(robot, q, truth)[:, :3, 3] + rng.normal(0, NOISE, (len(q), 3))
        # The huber fit this comparison was set up with (least squares, the default
        # now, narrows the gap to 9 %: with 12 rows it favours neither set).
        result = Identifier(model, jacobian, Measurements(q=q, position=position)).fit(
            loss='huber')
        T, dT = model.pose_and_delta(check, result.errors)
        miss = (T + dT)[:, :3, 3] - exact_pose(robot, check, truth)[:, :3, 3]
        return np.sqrt(np.mean(np.sum(miss ** 2, axis=1)))

    planned = [validation(plan.q, true_errors(10 + s), s) for s in range(5)]
    random = [validation(robot.sample_configurations(12, seed=200 + s), true_errors(10 + s), s)
              for s in range(5)]
    assert np.mean(planned) < 0.9 * np.mean(random)
    # The command line writes what identify reads (x, y, z to fill in).
    out, report = str(tmp_path / 'poses.csv'), str(tmp_path / 'plan.json')
    status, stdout, _ = run_cli(['plan-poses', robot_path('puma600'), '--count', '12',
                                 '--position-only', '--output', out, '--report', report,
                                 '--cache-dir', str(tmp_path)], capsys)
    assert status == 0 and 'noise amplification index' in stdout
    lines = open(out).read().splitlines()
    assert lines[0] == ','.join(robot.joint_names) + ',x,y,z' and len(lines) == 13
    assert lines[1].endswith(',,,')
    planned_q = np.radians([[float(v) for v in line.split(',')[:6]] for line in lines[1:]])
    assert np.allclose(planned_q, plan.q)
    doc = json.loads(open(report).read())
    assert doc['chosen']['index'] == pytest.approx(plan.index)
    filled = tmp_path / 'filled.csv'
    filled.write_text('\n'.join([lines[0]] + [line[:-3] + ',1,2,3' for line in lines[1:]]))
    assert read_measurements(str(filled), robot).count == 12


def test_identify_cli_writes_a_robot_file_that_predicts_the_tracker(puma, tmp_path, capsys):
    """--estimate-base --estimate-tool: evaluate ROBOT_OUT --errors ERRORS gives the points."""
    import yaml
    robot, _, _ = puma
    with open(robot_path('puma600')) as stream:
        cad = yaml.safe_load(stream)
    cad['tool'] = {'xyz': [0.0, 0.0, 0.1], 'rpy': [0.0, 0.0, 0.0]}
    robot_file = tmp_path / 'cell.yaml'
    robot_file.write_text(yaml.safe_dump(cad))
    truth = true_errors(11)
    data = tracker_data(robot, truth, 60, seed=12)
    csv_path = str(tmp_path / 'tracker.csv')
    write_measurements(csv_path, robot, data)
    out, robot_out, report = (str(tmp_path / n) for n in ('e.yaml', 'cell_out.yaml', 'r.json'))
    status, stdout, err = run_cli(['identify', str(robot_file), csv_path, '--estimate-base',
                                   '--estimate-tool', '--output', out, '--output-robot',
                                   robot_out, '--report', report, '--holdout', '0.2',
                                   '--cache-dir', str(tmp_path)], capsys)
    assert status == 0, err
    doc = json.loads(open(report).read())
    assert sorted(o['row'] for o in doc['outliers']) == [r + 1 for r in OUTLIER_ROWS]
    assert {t['parameter'] for t in doc['identifiability']['trade_offs']} >= {'d1', 'theta1'}
    assert 'base: xyz [' in stdout and 'tool: xyz [' in stdout
    written = load_robot(robot_out)
    assert written.errors is None
    assert np.allclose(written.base.xyz, BASE[:3, 3], atol=5e-3)
    q = np.random.default_rng(13).uniform(-np.pi, np.pi, (4, 6))
    actual = (BASE @ exact_pose(robot, q, truth) @ TOOL)[:, :3, 3]
    for k in range(4):
        argv = ['evaluate', robot_out, '--errors', out, '--json', '--cache-dir',
                str(tmp_path), '--joints'] + [f'{v:.12f}' for v in np.degrees(q[k])]
        assert main(argv) == 0
        predicted = np.array(json.loads(capsys.readouterr().out)['corrected'])[:3, 3]
        assert np.linalg.norm(predicted - actual[k]) < 6 * NOISE
    # Without --output-robot the errors would be relative to nothing written: refused.
    status, _, err = run_cli(['identify', str(robot_file), csv_path, '--estimate-base',
                              '--output', str(tmp_path / 'other.yaml'), '--cache-dir',
                              str(tmp_path)], capsys)
    assert status == 2 and 'need --output-robot' in err


def test_pose_data_identify_the_tool_frame(puma):
    """Tracker probe with orientation: base, tool frame (turned 10-30 mrad) and links."""
    from scrpe_ros.model.rotations import orthonormalize, rotation_log
    robot, model, jacobian = puma
    tool = frame_transforms([0.0021, -0.0013, 0.1017, 0.01, -0.02, 0.03])
    truth = true_errors(3)
    rng = np.random.default_rng(4)
    q = rng.uniform(-np.pi, np.pi, (60, 6))
    W = BASE @ exact_pose(robot, q, truth) @ tool
    turn = frame_transforms(np.hstack([np.zeros((60, 3)), rng.normal(0, 20e-6, (60, 3))]))
    data = Measurements(q=q, position=W[:, :3, 3] + rng.normal(0, NOISE, (60, 3)),
                        rotation=W[:, :3, :3] @ turn[:, :3, :3])
    identifier = Identifier(model, jacobian, data, tool=CAD_TOOL)
    result = identifier.fit(estimate_base=True, estimate_tool=True)
    check = rng.uniform(-np.pi, np.pi, (300, 6))
    actual = BASE @ exact_pose(robot, check, truth) @ tool
    T, dT = model.pose_and_delta(check, result.errors)
    predicted = result.base @ (T + dT) @ result.tool
    position = np.linalg.norm(predicted[:, :3, 3] - actual[:, :3, 3], axis=1)
    rotation = np.linalg.norm(rotation_log(orthonormalize(predicted[:, :3, :3])
                                           @ np.swapaxes(actual[:, :3, :3], 1, 2)), axis=1)
    assert np.sqrt(np.mean(position ** 2)) < 3 * NOISE
    assert np.sqrt(np.mean(rotation ** 2)) < 3 * 20e-6
    # The tool frame's 37 mrad turn is found (the drawing's tool is not turned at all),
    # up to the last link's angle errors (about 1 mrad each) that trade off against it.
    turned = rotation_log(result.tool[:3, :3])
    assert np.linalg.norm(turned - rotation_log(tool[:3, :3])) < 3e-3
    trades = {item['parameter'] for item in result.identifiability.trade_offs(FRAME_NAMES)}
    assert {'theta6', 'alpha6', 'beta6'} <= trades
    assert result.outliers == []


def test_a_weak_parameter_is_kept_at_zero_and_a_wrong_robot_file_refused(puma):
    """Beyond the bound: dropped when the data leave it open, refused when they pin it."""
    robot, model, jacobian = puma
    truth = true_errors(3)
    data = tracker_data(robot, truth, 40, seed=4, outliers=())
    # The robot file's zero of joint 3 is 9 deg off: the data determine it.
    wrong = truth.copy()
    wrong[2, 0] += np.radians(9)
    bad = tracker_data(robot, wrong, 40, seed=4, outliers=())
    # (Joints 2 and 3 are parallel: the zero error shows as joint 3's theta or beta.)
    with pytest.raises(ValueError, match=r'the data determine (theta|beta)3 \(joint3\.\w+\) '
                       r'= -?9\.\d* deg \(standard deviation .*beyond the small-error bound '
                       r'5\.73 deg: the robot file is off there'):
        Identifier(model, jacobian, bad, tool=CAD_TOOL).fit(estimate_base=True,
                                                            estimate_tool=True)
    # The same cell with good data fits with nothing dropped ...
    result = Identifier(model, jacobian, data, tool=CAD_TOOL).fit(estimate_base=True,
                                                                  estimate_tool=True)
    assert result.unsupported == []
    assert validation_rms(robot, model, result, truth) < 3 * NOISE


def test_the_cell_benchmark_takes_shipped_names(tmp_path, capsys):
    """`benchmarks/calibration_cell.py measure puma600 ...` as the README runs it."""
    spec = importlib.util.spec_from_file_location(
        'calibration_cell', os.path.join(ROOT, 'benchmarks', 'calibration_cell.py'))
    cell = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cell)
    robot = load_robot(robot_path('puma600'))
    poses = tmp_path / 'poses.csv'
    q = np.random.default_rng(8).uniform(-np.pi, np.pi, (20, robot.dof))
    write_measurements(str(poses), robot, Measurements(q=q, position=np.zeros((20, 3))))
    assert cell.main(['measure', 'puma600', str(poses), '--output',
                      str(tmp_path / 'measured.csv')]) == 0
    measured = read_measurements(str(tmp_path / 'measured.csv'), robot)
    assert np.allclose(measured.q, q, atol=1e-12)
    # The tool point of the cell as built, to its 20 um noise (and the bad readings).
    built = cell.as_built(load_robot(robot_path('puma600')), q)
    miss = np.linalg.norm(measured.position - built, axis=1)
    good = [row for row in range(20) if row not in cell.OUTLIER_ROWS]
    assert miss[good].max() < 6 * NOISE and miss[list(cell.OUTLIER_ROWS[:1])].min() > 2e-3
    capsys.readouterr()
    assert cell.main(['check', 'puma600', 'no_such_errors']) == 2
    assert capsys.readouterr().err == ('calibration_cell.py check: error: no_such_errors: '
                                       'no such error-parameter file\n')
