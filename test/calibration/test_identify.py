# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Identification against simulated measurements of the exact perturbed kinematics."""

import json

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.calibration.identification import Identifier
from scrpe_ros.calibration.measurements import Measurements, read_measurements, write_measurements
from scrpe_ros.cli import main
from scrpe_ros.evaluation.jacobians import parameter_index, pose_jacobian
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model, load_error_jacobian

NOISE = 20e-6


@pytest.fixture(scope='module')
def puma():
    robot = load_robot(robot_path('puma600'))
    return robot, load_compiled_model(robot, 1, use_cache=False), load_error_jacobian(robot, 1)


def true_errors(seed: int, beta: bool = True) -> np.ndarray:
    """About 1 mm on lengths and 1 mrad on angles, signs random."""
    rng = np.random.default_rng(seed)
    errors = rng.uniform(0.5e-3, 1.5e-3, (6, 5)) * rng.choice([-1, 1], (6, 5))
    if not beta:
        errors[:, 4] = 0
    return errors


def simulate(robot, errors, count, seed, orientation=False, noise=NOISE):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    pose = exact_pose(robot, q, errors)
    position = pose[:, :3, 3] + rng.normal(0, noise, (count, 3))
    return Measurements(q=q, position=position,
                        rotation=pose[:, :3, :3] if orientation else None)


def run_cli(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_error_jacobian_matches_finite_differences_of_the_model():
    """Second order: the Jacobian depends on the errors; check it at non-zero errors."""
    robot = load_robot(robot_path('planar3'))
    model = load_compiled_model(robot, 2, use_cache=False)
    jacobian = load_error_jacobian(robot, 2)
    errors = np.random.default_rng(0).normal(0, 0.01, (3, 5))
    q = np.radians([40.0, 20.0, -70.0])
    T, dT = model.pose_and_delta(q, errors)
    J = pose_jacobian(T + dT, jacobian.derivatives(q, errors))
    h = 1e-6
    for k in range(15):
        up, down = errors.copy(), errors.copy()
        up.flat[k] += h
        down.flat[k] -= h
        Tu, du = model.pose_and_delta(q, up)
        Td, dd = model.pose_and_delta(q, down)
        numeric = (du[:3, 3] - dd[:3, 3]) / (2 * h)
        assert np.allclose(J[:3, k], numeric, atol=1e-8)


def test_puma600_identification_meets_the_accuracy_target(tmp_path, capsys, figures):
    """60 configurations, 20 um noise: validation within 3x noise, error down >= 10x."""
    robot = load_robot(robot_path('puma600'))
    truth = true_errors(1)
    csv_path = str(tmp_path / 'measured.csv')
    write_measurements(csv_path, robot, simulate(robot, truth, 60, seed=2))
    out, report, plot = (str(tmp_path / n) for n in ('e.yaml', 'r.json', 'p.png'))
    status, stdout, _ = run_cli(['identify', robot_path('puma600'), csv_path,
                                 '--output', out, '--report', report, '--plot', plot,
                                 '--cache-dir', str(tmp_path)], capsys)
    assert status == 0
    identified = load_errors(out, robot)
    model = load_compiled_model(robot, 1, use_cache=False)
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (200, 6))
    actual = exact_pose(robot, q, truth)[:, :3, 3]
    T, dT = model.pose_and_delta(q, identified)
    calibrated = np.sqrt(np.mean(np.sum(((T + dT)[:, :3, 3] - actual) ** 2, axis=-1)))
    uncalibrated = np.sqrt(np.mean(np.sum((T[:, :3, 3] - actual) ** 2, axis=-1)))
    assert calibrated < 3 * NOISE
    assert uncalibrated > 10 * calibrated
    doc = json.loads(open(report).read())
    after = doc['residual_rms']['after']['position']
    # Residual of a least-squares fit: noise * sqrt(3 (M - p) / M) per measurement.
    expected = NOISE * np.sqrt(3 * (180 - doc['identifiability']['rank']) / 180)
    assert after == pytest.approx(expected, rel=0.2)
    assert doc['residual_rms']['before']['position'] > 20 * after
    assert open(plot, 'rb').read(8) == b'\x89PNG\r\n\x1a\n'
    # The plot shows the report's residuals: per data row, before and after, the
    # outlier threshold as a line.
    (axes,) = figures[-1].axes
    before, after, threshold = axes.lines
    assert list(before.get_xdata()) == list(range(1, 61))
    for line, key in ((before, 'before'), (after, 'after')):
        rms = np.sqrt(np.mean(np.asarray(line.get_ydata()) ** 2))
        assert rms == pytest.approx(doc['residual_rms'][key]['position'], rel=1e-12)
    assert threshold.get_ydata()[0] == pytest.approx(doc['outlier_threshold'], rel=1e-12)
    assert 'hayati5' in stdout


def test_identifiability_rank_equals_rank_of_exact_kinematics(puma):
    """The rank is that of a finite-difference Jacobian of the exact kinematics."""
    robot, model, jacobian = puma
    data = simulate(robot, np.zeros((6, 5)), 40, seed=4, noise=0.0)
    result = Identifier(model, jacobian, data).fit()
    h = 1e-6
    columns = []
    for k in range(30):
        up, down = np.zeros(30), np.zeros(30)
        up[k], down[k] = h, -h
        diff = (exact_pose(robot, data.q, up.reshape(6, 5))[:, :3, 3]
                - exact_pose(robot, data.q, down.reshape(6, 5))[:, :3, 3]) / (2 * h)
        columns.append(diff.ravel())
    J = np.array(columns).T
    norms = np.linalg.norm(J, axis=0)
    keep = norms > 1e-9
    singular = np.linalg.svd(J[:, keep] / norms[keep], compute_uv=False)
    assert result.identifiability.rank == int(np.sum(singular > 1e-6 * singular[0]))
    dropped = {item['parameter'] for item in result.identifiability.unidentifiable}
    # Position only: the last link's rotations do not move the end point (a6 = d6 = 0).
    assert {'theta6', 'alpha6', 'beta6'} <= dropped
    # Joints 2 and 3 are parallel: their Dd cannot both be identified.
    assert {'d2', 'd3'} & dropped
    free = result.identifiability.free
    assert parameter_index('a2', robot) in free


def test_orientation_data_identifies_the_last_link_rotation(puma):
    robot, model, jacobian = puma
    truth = true_errors(5)
    data = simulate(robot, truth, 40, seed=6, orientation=True)
    result = Identifier(model, jacobian, data).fit()
    k = parameter_index('theta6', robot)
    assert k in result.identifiability.free
    # Orientations are exact here; only theta6 + theta4-type combinations are shared,
    # so compare the orientation the model predicts on new configurations.
    check = simulate(robot, truth, 50, seed=7, orientation=True, noise=0.0)
    norms = Identifier(model, jacobian, check).model.residual_norms(result.errors)
    assert np.sqrt(np.mean(norms[:, 1] ** 2)) < 1e-5
    assert np.isfinite(result.std.flat[k]) and result.std.flat[k] < 1e-4


def test_hayati5_fits_better_than_dh4_when_parallel_axes_tilt(puma):
    robot, model, jacobian = puma
    truth = true_errors(8)
    identifier = Identifier(model, jacobian, simulate(robot, truth, 60, seed=9))
    hayati = identifier.fit('hayati5')
    dh = identifier.fit('dh4')
    rms_h = hayati.rms(hayati.residual_after)['position']
    rms_d = dh.rms(dh.residual_after)['position']
    assert rms_h < 2 * NOISE
    assert rms_d > 3 * rms_h
    assert np.all(dh.errors[:, 4] == 0)
    # Without beta errors (a classic-DH truth) the two fit equally well.
    identifier = Identifier(model, jacobian,
                            simulate(robot, true_errors(8, beta=False), 60, seed=9))
    rms = [r.rms(r.residual_after)['position']
           for r in (identifier.fit('hayati5'), identifier.fit('dh4'))]
    assert rms[1] == pytest.approx(rms[0], rel=0.1)


def test_second_order_relinearisation_beats_first_order():
    """Large errors, exact data: order 2 leaves eps^3, order 1 eps^2."""
    robot = load_robot(robot_path('planar3'))
    truth = np.random.default_rng(10).normal(0, 0.01, (3, 5))
    data = simulate(robot, truth, 30, seed=11, orientation=True, noise=0.0)
    rms = {}
    for order in (1, 2):
        identifier = Identifier(load_compiled_model(robot, order, use_cache=False),
                                load_error_jacobian(robot, order), data)
        result = identifier.fit()
        rms[order] = result.rms(result.residual_after)['position']
        if order == 2:
            assert result.iterations > 1
    assert rms[2] < rms[1] / 10


def test_fix_pins_a_parameter(tmp_path, capsys):
    robot = load_robot(robot_path('planar3'))
    csv_path = str(tmp_path / 'm.csv')
    truth = np.full((3, 5), 1e-3)
    write_measurements(csv_path, robot, simulate(robot, truth, 20, seed=12, noise=0.0))
    out, report = str(tmp_path / 'e.yaml'), str(tmp_path / 'r.json')
    status, _, _ = run_cli(['identify', robot_path('planar3'), csv_path, '--output', out,
                            '--report', report, '--fix', 'a2', '--cache-dir',
                            str(tmp_path)], capsys)
    assert status == 0
    doc = json.loads(open(report).read())
    assert doc['identifiability']['fixed'] == ['a2']
    values = {p['name']: p['value'] for p in doc['parameters']}
    assert values['a2'] == 0
    # a1 and a2 act along different directions; pinning a2 leaves a residual.
    assert doc['residual_rms']['after']['position'] > 1e-6


def test_measurement_columns_in_file_units_and_any_joint_order(tmp_path):
    robot = load_robot(robot_path('planar3'))
    path = tmp_path / 'm.csv'
    path.write_text('joint3,joint1,joint2,x,y,z,qx,qy,qz,qw\n'
                    '30,10,20,1,2,3,0,0,0.6,0.8\n')
    data = read_measurements(str(path), robot)
    assert np.allclose(data.q, np.radians([[10, 20, 30]]))
    assert np.allclose(data.position, [[0.0254, 0.0508, 0.0762]])
    # 0.6, 0.8 is a rotation about z by 2 atan2(0.6, 0.8).
    angle = 2 * np.arctan2(0.6, 0.8)
    assert np.allclose(data.rotation[0], [[np.cos(angle), -np.sin(angle), 0],
                                          [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])


BAD_CSV = {
    'columns': ('joint1,joint2,joint3,x,y\n1,2,3,4,5\n',
                'no measured point column z (header: joint1 joint2 joint3 x y)'),
    'names': ('a,b,c,x,y,z\n1,2,3,4,5,6\n',
              'no column for joints joint1 joint2 joint3 (header: a b c x y z)'),
    'number': ('q1,q2,q3,x,y,z\n1,2,three,4,5,6\n',
               "data row 1, column q3: 'three' is not a number"),
    'nan': ('q1,q2,q3,x,y,z\n1,2,nan,4,5,6\n', 'not finite'),
    'row': ('q1,q2,q3,x,y,z\n1,2,3,4,5\n', 'data row 1: 5 columns, the header has 6'),
    'semicolons': ('q1;q2;q3;x;y;z\n1;2;3;4;5;6\n', 'separated by semicolons'),
    'twice': ('q1,q2,q3,x,y,z,x\n1,2,3,4,5,6,7\n', "column 'x' appears twice"),
    'point': ('q1,q2,q3,x,y,z,qx,qy,qz\n1,2,3,4,5,6,0,0,0\n', None),
    'few': ('q1,q2,q3,x,y,z\n1,2,3,4,5,6\n', 'fewer than the'),
    'quaternion': ('q1,q2,q3,x,y,z,qx,qy,qz,qw\n1,2,3,4,5,6,0,0,0,2\n', 'norm 2'),
}


@pytest.mark.parametrize('case', sorted(BAD_CSV))
def test_bad_measurements_exit_2_with_one_line(case, tmp_path, capsys):
    text, message = BAD_CSV[case]
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    status, out, err = run_cli(['identify', robot_path('planar3'), str(path), '--output',
                                str(tmp_path / 'e.yaml'), '--cache-dir', str(tmp_path)],
                               capsys)
    if message is None:
        # Three of the four quaternion columns: not an orientation, ignored and named.
        assert status == 2 and 'ignored columns qx qy qz' in out
        return
    assert status == 2
    assert err.count('\n') == 1 and err.startswith('scrpe identify: error:')
    assert message in err
    assert not (tmp_path / 'e.yaml').exists()


def test_unknown_fix_name_exits_2(tmp_path, capsys):
    path = tmp_path / 'm.csv'
    path.write_text('q1,q2,q3,x,y,z\n' + '1,2,3,4,5,6\n' * 10)
    status, _, err = run_cli(['identify', robot_path('planar3'), str(path), '--output',
                              str(tmp_path / 'e.yaml'), '--fix', 'gamma2', '--cache-dir',
                              str(tmp_path)], capsys)
    assert status == 2 and err.count('\n') == 1
    assert "unknown error parameter 'gamma2'" in err


@pytest.mark.parametrize('orientation', [False, True])
def test_row_blocks_give_the_same_residuals_jacobian_and_fit(puma, monkeypatch, orientation):
    """Residuals and Jacobians in blocks of rows (bounded memory) equal one batch."""
    import scrpe_ros.calibration.measurement_model as measurement_model
    from scrpe_ros.model.rotations import frame_transforms
    robot, model, jacobian = puma
    data = simulate(robot, true_errors(21), 50, seed=22, orientation=orientation)
    base = frame_transforms(np.array([0.3, -0.2, 0.1, 0.02, 0.01, 0.4]))
    errors = true_errors(23)
    whole = Identifier(model, jacobian, data, base=base)
    r, J = whole.model.residual(errors), whole.model.jacobian_matrix(errors)
    fit = whole.fit(estimate_base=True)
    monkeypatch.setattr(measurement_model, 'CHUNK_ROWS', 7)
    blocks = Identifier(model, jacobian, data, base=base)
    assert np.array_equal(blocks.model.residual(errors), r)
    assert np.array_equal(blocks.model.jacobian_matrix(errors), J)
    assert np.abs(blocks.fit(estimate_base=True).errors - fit.errors).max() < 1e-12


def test_auto_loss_stays_least_squares_on_a_large_clean_set(puma):
    """3000 rows of Gaussian noise: the 99.9 % per-row test lists a few, auto stays linear."""
    robot, model, jacobian = puma
    data = simulate(robot, true_errors(31), 3000, seed=32)
    result = Identifier(model, jacobian, data).fit()
    assert result.loss == 'linear' and result.loss_rule == 'auto'
    assert 0 < len(result.outliers) < 15          # about 0.1 % of 3000, by chance
    data.position[100] += [0.0, 2e-3, 0.0]         # one gross error (100 sigma)
    result = Identifier(model, jacobian, data).fit()
    assert result.loss == 'huber' and 100 in [row for row, *_ in result.outliers]


@pytest.fixture(scope='module')
def planar_csv(tmp_path_factory):
    """20 exact measurements of planar3 with 1e-3 errors (robot file units)."""
    robot = load_robot(robot_path('planar3'))
    path = str(tmp_path_factory.mktemp('planar') / 'm.csv')
    write_measurements(path, robot, simulate(robot, np.full((3, 5), 1e-3), 20, seed=12,
                                             noise=0.0))
    return path


def identify_cli(tmp_path, capsys, csv_path, *options, robot='planar3'):
    return run_cli(['identify', robot_path(robot), csv_path, '--output',
                    str(tmp_path / 'e.yaml'), '--cache-dir', str(tmp_path), *options],
                   capsys)


def test_a_failing_plot_leaves_no_output(tmp_path, capsys, planar_csv):
    """All outputs or none: a plot that cannot be written leaves no errors or report file."""
    report = tmp_path / 'r.json'
    status, _, err = identify_cli(tmp_path, capsys, planar_csv, '--report', str(report),
                                  '--plot', '/dev/full')
    assert status == 2 and err.count('\n') == 1, err
    assert not (tmp_path / 'e.yaml').exists() and not report.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith('.tmp')]
    # A report path that is a directory: refused before the work, nothing written.
    status, _, err = identify_cli(tmp_path, capsys, planar_csv, '--report', str(tmp_path),
                                  '--force')
    assert status == 2 and 'a directory' in err
    assert not (tmp_path / 'e.yaml').exists()


@pytest.mark.parametrize('options, message', [
    (['--fix', 'a2', '--free', 'joint2.a'], 'a2 is given to both --fix and --free'),
    (['--model', 'offsets', '--fix', 'theta1', 'theta2', 'theta3'],
     'every error parameter is fixed'),
    (['--plot', 'p.xyz'], "--plot p.xyz: unknown plot format 'xyz'"),
])
def test_contradictory_or_empty_options_exit_2(options, message, tmp_path, capsys,
                                               planar_csv, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, _, err = identify_cli(tmp_path, capsys, planar_csv, *options)
    assert status == 2 and err.count('\n') == 1 and message in err, err
    assert not (tmp_path / 'e.yaml').exists() and not (tmp_path / 'p.xyz').exists()


@pytest.mark.parametrize('argv, option', [
    (['identify', 'planar3', 'm.csv', '--output', 'e.yaml', '--holdout-seed', '-1'],
     '--holdout-seed'),
    (['plan-poses', 'planar3', '--count', '5', '--output', 'p.csv', '--seed', '-1'],
     '--seed'),
    (['sensitivity', 'planar3', '--workspace', '--per-unit', '--seed', '-2'], '--seed'),
])
def test_a_negative_seed_is_refused_naming_the_option(argv, option, tmp_path, capsys,
                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert f"argument {option}: expected a non-negative integer, got '-" in err


@pytest.mark.parametrize('argv', [
    ['sensitivity', 'planar3', '--workspace', '--per-unit', '--samples', '20'],
    ['bag', 'planar3', 'test/data/planar3_joint_states', '--output', 'out'],
])
def test_an_unknown_plot_format_is_refused_before_the_work(argv, tmp_path, capsys,
                                                           monkeypatch):
    import os
    argv = [os.path.abspath(a) if a.startswith('test/') else a for a in argv]
    monkeypatch.chdir(tmp_path)
    status, _, err = run_cli(argv + ['--plot', 'p.xyz', '--cache-dir', str(tmp_path)],
                             capsys)
    assert status == 2 and "unknown plot format 'xyz'" in err and 'png' in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_joint_columns_in_rad_for_a_deg_robot_file_are_refused_with_a_hint(tmp_path, capsys):
    """A fit that explains nothing exits 2, writes nothing and names the joint unit."""
    robot = load_robot(robot_path('puma600'))
    data = simulate(robot, true_errors(1), 60, seed=2)
    # The joint columns hold radians, the robot file says degrees.
    wrong = Measurements(q=np.radians(data.q), position=data.position)
    csv_path = str(tmp_path / 'rad.csv')
    write_measurements(csv_path, robot, wrong)
    assert np.allclose(read_measurements(csv_path, robot).q, np.radians(data.q))
    for options in ([], ['--estimate-base', '--output-robot', str(tmp_path / 'r.yaml')]):
        status, out, err = identify_cli(tmp_path, capsys, csv_path, *options,
                                        robot='puma600')
        assert status == 2 and err.count('\n') == 1, err
        assert 'are the joint columns in rad rather than deg?' in err
        assert not (tmp_path / 'e.yaml').exists() and not (tmp_path / 'r.yaml').exists()
    # The same rows in degrees fit.
    write_measurements(csv_path, robot, data)
    status, _, _ = identify_cli(tmp_path, capsys, csv_path, robot='puma600')
    assert status == 0 and (tmp_path / 'e.yaml').exists()


def test_data_of_another_robot_are_refused(puma):
    """Positions unrelated to the joints: nothing is determined, the fit is refused."""
    robot, model, jacobian = puma
    data = simulate(robot, true_errors(1), 60, seed=2)
    data.position = np.random.default_rng(3).uniform(-0.5, 0.5, data.position.shape)
    with pytest.raises(ValueError, match='the fit explains nothing'):
        Identifier(model, jacobian, data).fit()


def test_more_rows_than_the_limit_are_refused_in_one_line(tmp_path, capsys, planar_csv,
                                                          monkeypatch, puma):
    """The memory limit (MAX_RESIDUAL_ROWS, lowered here): one line, exit 2, no output."""
    import scrpe_ros.calibration.identification as identification
    monkeypatch.setattr(identification, 'MAX_RESIDUAL_ROWS', 30)  # 10 position rows
    status, _, err = identify_cli(tmp_path, capsys, planar_csv)
    assert status == 2 and err.count('\n') == 1, err
    # The reading stops at the limit: the file is not read whole.
    assert f'{planar_csv}: more than 10 data rows; identification takes at most 10 ' \
           'position-only measurements' in err
    assert not (tmp_path / 'e.yaml').exists()
    # Pose rows count twice: 8 rows with orientations are above a limit of 5.
    robot = load_robot(robot_path('planar3'))
    poses = str(tmp_path / 'poses.csv')
    write_measurements(poses, robot, simulate(robot, np.zeros((3, 5)), 8, seed=1,
                                              orientation=True))
    status, _, err = identify_cli(tmp_path, capsys, poses)
    assert status == 2 and err.count('\n') == 1
    assert f'{poses}: 8 rows; identification takes at most 5 pose measurements' in err
    # The core refuses too.
    robot, model, jacobian = puma
    with pytest.raises(ValueError, match='at most 10 position-only measurements'):
        Identifier(model, jacobian, simulate(robot, true_errors(1), 11, seed=2)).fit()
    # At the limit, the fit goes on.
    monkeypatch.setattr(identification, 'MAX_RESIDUAL_ROWS', 48)
    status, _, err = identify_cli(tmp_path, capsys, poses)
    assert status == 0, err


def test_quaternions_in_w_x_y_z_order_are_refused_naming_the_order(tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    csv_path = tmp_path / 'poses.csv'
    write_measurements(str(csv_path), robot, simulate(robot, true_errors(1), 60, seed=2,
                                                      orientation=True))
    lines = csv_path.read_text().splitlines()
    # The same header (qx qy qz qw), the values w first.
    swapped = [lines[0]] + [','.join(v[:9] + [v[12]] + v[9:12])
                            for v in (line.split(',') for line in lines[1:])]
    csv_path.write_text('\n'.join(swapped) + '\n')
    status, _, err = identify_cli(tmp_path, capsys, str(csv_path), robot='puma600')
    assert status == 2 and err.count('\n') == 1, err
    assert 'expected in x y z w order' in err and 'are the quaternions w-first?' in err
    assert 'robot file' not in err
    assert not (tmp_path / 'e.yaml').exists()
