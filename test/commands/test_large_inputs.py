# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Large inputs: chunked, or refused above a stated limit; results too large refused.

``scrpe evaluate --csv`` streams its table in chunks (the same bytes as one batch);
``scrpe sensitivity --workspace`` goes in chunks and, as ``scrpe plan-poses``, refuses
more samples (candidates) than its stated limit in one line (exit 2), tested here on
small limits. The memory itself is measured by ``benchmarks/memory_bounds.py`` (not a
test). A sweep whose result overflows is refused, one beyond the model's validity warned.
"""

from conftest import errors_path
import numpy as np
import pytest
from scrpe_ros.calibration import pose_planning, sensitivity
from scrpe_ros.cli import main
from scrpe_ros.commands import evaluate as evaluate_command
from scrpe_ros.evaluation.compiled import CompiledModel
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model, load_error_jacobian
from scrpe_ros.resources import resolve


def run_cli(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def configuration_table(path, robot, count, seed=3):
    """Write ``count`` random configurations of ``robot`` (file units), with a note column."""
    rng = np.random.default_rng(seed)
    q = robot.joints_from_si(rng.uniform(-1.5, 1.5, size=(count, robot.dof)))
    lines = [','.join(list(robot.joint_names) + ['note'])]
    lines += [','.join(repr(float(v)) for v in row) + ',x' for row in q]
    # A blank line in the middle: skipped, not counted, in chunks as in one batch.
    lines.insert(count // 2, '')
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


@pytest.mark.parametrize('order', ['2', 'exact'])
def test_evaluate_csv_in_small_chunks_writes_the_bytes_of_one_batch(tmp_path, capsys,
                                                                    monkeypatch, order):
    robot = load_robot(resolve('puma600'))
    table = configuration_table(tmp_path / 'q.csv', robot, 20)
    argv = ['evaluate', 'puma600', '--csv', table, '--order', order, '--errors',
            errors_path('puma600'), '--cache-dir', str(tmp_path / 'cache')]
    monkeypatch.setattr(evaluate_command, 'TABLE_CHUNK', 10 ** 6)
    status, whole, _ = run_cli(argv, capsys)
    assert status == 0 and len(whole.splitlines()) == 21
    assert run_cli(argv + ['--output', str(tmp_path / 'whole.csv')], capsys)[0] == 0
    sizes = []
    real_evaluate = CompiledModel.evaluate

    def evaluate(self, q, errors=None):
        sizes.append(np.shape(q)[0])
        return real_evaluate(self, q, errors)

    monkeypatch.setattr(CompiledModel, 'evaluate', evaluate)
    monkeypatch.setattr(evaluate_command, 'TABLE_CHUNK', 3)
    status, chunked, err = run_cli(argv, capsys)
    assert (status, err) == (0, '')
    assert chunked == whole
    status, out, _ = run_cli(argv + ['--output', str(tmp_path / 'chunked.csv')], capsys)
    assert status == 0 and out.startswith(f'{tmp_path}/chunked.csv: 20 configurations, ')
    assert 'ignored columns note' in out
    assert (tmp_path / 'chunked.csv').read_bytes() == (tmp_path / 'whole.csv').read_bytes()
    if order != 'exact':
        assert sizes == [3] * 6 + [2] + [3] * 6 + [2]


def test_evaluate_csv_names_a_bad_row_of_a_later_chunk_and_writes_nothing(
        tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(evaluate_command, 'TABLE_CHUNK', 3)
    robot = load_robot(resolve('planar3'))
    path = tmp_path / 'q.csv'
    configuration_table(path, robot, 10)
    lines = path.read_text().splitlines()
    bad = [i for i, line in enumerate(lines) if line][8]   # the 8th data row
    lines[bad] = lines[bad].replace(lines[bad].split(',')[1], 'nan', 1)
    path.write_text('\n'.join(lines) + '\n')
    argv = ['evaluate', 'planar3', '--csv', str(path), '--order', 'exact']
    status, out, err = run_cli(argv, capsys)
    assert (status, out) == (2, '')
    assert err == (f"scrpe evaluate: error: {path}: data row 8, column joint2: 'nan' is "
                   'not finite\n')
    status, out, err = run_cli(argv + ['--output', str(tmp_path / 'p.csv')], capsys)
    assert (status, out) == (2, '') and sorted(p.name for p in tmp_path.iterdir()) == ['q.csv']
    path.write_text('\n'.join(lines[:6] + [lines[6] + ',1'] + lines[7:]) + '\n')   # row 5
    status, out, err = run_cli(argv, capsys)
    assert (status, out) == (2, '')
    assert err == f'scrpe evaluate: error: {path}: data row 5: 5 columns, the header has 4\n'


def test_the_workspace_map_in_chunks_is_the_map_of_one_batch(monkeypatch):
    robot = load_robot(resolve('puma600'))
    model = load_compiled_model(robot, 1)
    jacobian = load_error_jacobian(robot, 1)
    errors = load_errors(errors_path('puma600'), robot)
    Q = robot.sample_configurations(50, 4)
    whole = sensitivity.workspace_contributions(model, jacobian, errors, Q)
    sizes = []
    real = jacobian.derivatives

    def derivatives(q, e):
        sizes.append(len(q))
        return real(q, e)

    monkeypatch.setattr(jacobian, 'derivatives', derivatives)
    monkeypatch.setattr(sensitivity, 'WORKSPACE_CHUNK', 7)
    chunked = sensitivity.workspace_contributions(model, jacobian, errors, Q)
    assert sizes == [7] * 7 + [1]
    assert [c.parameter for c in chunked] == [c.parameter for c in whole]
    assert np.allclose([[c.position, c.orientation] for c in chunked],
                       [[c.position, c.orientation] for c in whole], rtol=1e-12, atol=0)
    assert whole[0].position > 1e-4


def test_more_samples_than_the_limit_are_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sensitivity, 'MAX_SAMPLES', 40)
    argv = ['sensitivity', 'planar3', '--errors', 'planar3', '--workspace', '--csv',
            str(tmp_path / 'ranked.csv')]
    status, out, err = run_cli(argv + ['--samples', '41'], capsys)
    assert (status, out) == (2, '')
    assert err == ('scrpe sensitivity: error: --samples 41: at most 40 configurations (the '
                   'RMS over more changes little)\n')
    assert list(tmp_path.iterdir()) == []
    status, out, err = run_cli(argv + ['--samples', '40'], capsys)
    assert status == 0 and 'over 40 configurations' in out


def test_more_candidates_than_the_limit_are_refused_in_one_line(tmp_path, capsys,
                                                                monkeypatch):
    monkeypatch.setattr(pose_planning, 'MAX_CANDIDATES', 60)
    argv = ['plan-poses', 'planar3', '--count', '8', '--output', str(tmp_path / 'p.csv')]
    status, out, err = run_cli(argv + ['--candidates', '61'], capsys)
    assert (status, out) == (2, '')
    assert err == ('scrpe plan-poses: error: --candidates 61: at most 60 (the planning '
                   'holds a Gram matrix per candidate in memory)\n')
    assert list(tmp_path.iterdir()) == []
    status, out, err = run_cli(argv + ['--candidates', '60'], capsys)
    assert status == 0 and out.startswith('planar3: 8 of 60 candidate configurations')


SWEEP = ['sensitivity', 'planar3', '--errors', 'planar3', '--joints', '40', '20', '-70']


@pytest.mark.parametrize('sweep, where', [('a2:0:1e300', 'Da2 = 2e+298 inch'),
                                          ('theta2:-1e300:0', 'Dtheta2 = -1e+300 deg')])
def test_a_sweep_whose_result_overflows_is_refused_in_one_line(tmp_path, capsys, sweep,
                                                               where):
    status, out, err = run_cli(SWEEP + ['--sweep', sweep, '--csv', str(tmp_path / 's.csv')],
                               capsys)
    assert (status, out) == (2, '')
    assert err == (f'scrpe sensitivity: error: --sweep {sweep}: the result is not finite at '
                   f'{where} (an error too large for floating point?)\n')
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_beyond_the_small_error_bound_is_one_warning(capsys):
    status, out, err = run_cli(SWEEP + ['--sweep', 'a2:0:10', '--sweep', 'theta2:-20:1'],
                               capsys)
    assert status == 0 and len(out.splitlines()) == 103
    assert err.splitlines()[:2] == [
        'scrpe sensitivity: warning: --sweep a2:0:10: a2 = 10 inch is beyond the '
        'small-error bound 1.9685 inch; the model is not valid there',
        'scrpe sensitivity: warning: --sweep theta2:-20:1: theta2 = -20 deg is beyond the '
        'small-error bound 5.72958 deg; the model is not valid there']
    assert 'inf' not in out + err
    status, out, err = run_cli(SWEEP + ['--sweep', 'a2:0:1'], capsys)
    assert status == 0 and 'warning' not in err
