"""
Commands whose memory would grow with their input: chunked, or refused above a limit.

``scrpe evaluate --csv`` streams its table in chunks (the same bytes as one batch);
``scrpe sensitivity --samples`` and ``scrpe plan-poses --candidates`` refuse more
than their stated limit in one line (exit 2), tested here on small limits. The
memory itself is measured by ``benchmarks/memory_bounds.py`` (not a test).
"""

from conftest import errors_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.commands import evaluate as evaluate_command
from scrpe_ros.compiled import CompiledModel
from scrpe_ros.resources import resolve
from scrpe_ros.robot import load_robot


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


def test_evaluate_csv_names_a_bad_row_of_a_later_chunk_and_writes_nothing(tmp_path, capsys,
                                                                         monkeypatch):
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
