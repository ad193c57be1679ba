# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Many bags at once: ``scrpe bag ROBOT BAG [BAG ...] --output-dir DIR``.

In worker processes (``--jobs 2``) and on a 2-worker Dask LocalCluster
(``--scheduler``), every output is byte for byte what a single run writes, and
``DIR/summary.csv`` says for each bag what the single run's output holds (counts and
the statistics, recomputed here from its error_magnitude messages). A bag that fails
among good ones is one error line; the others finish and the status is 1.
"""

import contextlib
import csv
import io
import json
import os
import re
import socket

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.bag.processing import read_messages
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.cli import main as cli_main

NAMES = ['joint1', 'joint2', 'joint3']


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Three recordings (sqlite3, mcap, sqlite3 with bad states) and their single runs."""
    root = tmp_path_factory.mktemp('fleet')
    inputs = []
    for k, (storage, count, bad) in enumerate([('sqlite3', 700, 0), ('mcap', 500, 7),
                                               ('sqlite3', 300, 5)]):
        path = root / 'recordings' / f'robot{k}_day'
        path.parent.mkdir(exist_ok=True)
        write_joint_state_bag(path, synthetic_joint_states(
            NAMES, count, bad_every=bad, seed=k), storage=storage)
        inputs.append(str(path))
    singles, lines = {}, {}
    for path in inputs:
        output = root / 'single' / os.path.basename(path)
        output.parent.mkdir(exist_ok=True)
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            assert cli_main(command(path, '--output', str(output))) == 0
        singles[os.path.basename(path)] = str(output)
        lines[path] = printed.getvalue().strip()
    return root, inputs, singles, lines


def command(*paths_and_options):
    return ['bag', robot_path('planar3'), *paths_and_options, '--errors',
            errors_path('planar3')]


def files_of(directory) -> dict:
    """{relative path: bytes} of every file under a bag directory."""
    out = {}
    for folder, _, names in os.walk(directory):
        for name in names:
            path = os.path.join(folder, name)
            with open(path, 'rb') as stream:
                out[os.path.relpath(path, directory)] = stream.read()
    return out


def summary_rows(directory) -> list:
    with open(os.path.join(directory, 'summary.csv'), newline='') as stream:
        return list(csv.DictReader(stream))


def check_like_single_runs(out_dir, inputs, singles, rows) -> None:
    """Each output equals its single run's; its row says what that output holds."""
    assert [row['bag'] for row in rows] == inputs
    for path, row in zip(inputs, rows):
        name = os.path.basename(path)
        output = os.path.join(out_dir, name)
        assert row['output'] == output and row['status'] == 'ok' and row['error'] == ''
        assert files_of(output) == files_of(singles[name])
        magnitudes = np.array([m.data for _, m in read_messages(
            output, ['/scrpe_node/error_magnitude'])['/scrpe_node/error_magnitude']]) * 1e3
        assert int(row['processed']) == len(magnitudes) > 0
        assert int(row['messages']) == int(row['processed']) + int(row['skipped'])
        reasons = sum(int(v) for k, v in row.items()
                      if k.startswith('skipped_') and v != '')
        assert reasons == int(row['skipped']) and row['skipped_other'] == '0'
        for column, values in (('position_mm', magnitudes[:, 0]),
                               ('orientation_mrad', magnitudes[:, 1])):
            expected = (values.max(), values.mean(), np.percentile(values, 95))
            got = [float(row[f'{column}_{what}']) for what in ('max', 'mean', 'p95')]
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)


def test_two_jobs_write_what_single_runs_write(bags, capsys):
    root, inputs, singles, lines = bags
    out_dir = str(root / 'jobs2')
    status = cli_main(command(*inputs, '--output-dir', out_dir, '--jobs', '2'))
    out = capsys.readouterr().out.splitlines()
    assert status == 0
    # One line per bag as its single run prints it (in the order they finish).
    assert sorted(out[:-1]) == sorted(lines[p].replace(
        singles[os.path.basename(p)], os.path.join(out_dir, os.path.basename(p)))
        for p in inputs)
    assert out[-1] == f'3 of 3 bags written -> {out_dir}/summary.csv'
    rows = summary_rows(out_dir)
    check_like_single_runs(out_dir, inputs, singles, rows)
    # The skips by reason are those the single run's line names.
    for path, row in zip(inputs, rows):
        named = re.search(r'skipped \d+(?: \(([^)]*)\))?;', lines[path]).group(1) or ''
        counts = {reason.split(' ', 1)[1]: int(reason.split(' ', 1)[0])
                  for reason in named.split(', ') if reason}
        assert {k[len('skipped_'):].replace('_', ' '): int(v) for k, v in row.items()
                if k.startswith('skipped_') and int(v)} == counts
    assert int(rows[1]['skipped']) > 0 and int(rows[0]['skipped']) == 0


def test_a_failing_bag_is_reported_and_the_others_finish(bags, capsys):
    root, inputs, singles, _ = bags
    missing = str(root / 'recordings' / 'robot9_day')
    empty = root / 'recordings' / 'robot8_day'
    write_joint_state_bag(empty, [])
    out_dir = str(root / 'with_failures')
    given = [inputs[0], missing, inputs[1], str(empty), inputs[2]]
    status = cli_main(command(*given, '--output-dir', out_dir, '--jobs', '2'))
    captured = capsys.readouterr()
    assert status == 1
    errors = captured.err.splitlines()
    assert len(errors) == 2
    assert any(e.startswith(f'scrpe bag: error: {missing}: ') for e in errors)
    assert any(e.startswith(f'scrpe bag: error: {empty}: ') and 'no joint states' in e
               for e in errors)
    assert captured.out.splitlines()[-1] == \
        f'3 of 5 bags written, 2 failed -> {out_dir}/summary.csv'
    rows = summary_rows(out_dir)
    assert [row['status'] for row in rows] == ['ok', 'failed', 'ok', 'failed', 'ok']
    assert rows[1]['processed'] == '' and rows[1]['error'].startswith(missing)
    check_like_single_runs(out_dir, inputs, singles, [rows[0], rows[2], rows[4]])
    # Nothing half-written for the failed bags: only the good outputs and the table.
    assert sorted(os.listdir(out_dir)) == sorted(
        [os.path.basename(p) for p in inputs] + ['summary.csv'])


def test_a_two_worker_dask_cluster_writes_what_single_runs_write(bags, capsys):
    distributed = pytest.importorskip('distributed')
    root, inputs, singles, _ = bags
    out_dir = str(root / 'dask')
    missing = str(root / 'recordings' / 'robot7_day')
    scheduler_file = str(root / 'cluster.json')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=':0') as cluster:
        status = cli_main(command(*inputs, missing, '--output-dir', out_dir,
                                  '--scheduler', cluster.scheduler_address))
        captured = capsys.readouterr()
        # The same cluster through a scheduler file, as ``dask scheduler
        # --scheduler-file`` writes it on start (docs/bags.md starts one so).
        with open(scheduler_file, 'w') as stream:
            json.dump(cluster.scheduler.identity(n_workers=0), stream)
        by_file = str(root / 'dask_file')
        assert cli_main(command(*inputs, '--output-dir', by_file,
                                '--scheduler', scheduler_file)) == 0
    assert status == 1
    assert captured.err.splitlines()[-1].startswith(f'scrpe bag: error: {missing}: ')
    rows = summary_rows(out_dir)
    assert rows[-1]['status'] == 'failed'
    check_like_single_runs(out_dir, inputs, singles, rows[:-1])
    check_like_single_runs(by_file, inputs, singles, summary_rows(by_file))


def test_a_scheduler_out_of_reach_is_one_line_and_nothing_written(bags, capsys, tmp_path,
                                                                  monkeypatch):
    pytest.importorskip('distributed')
    from scrpe_ros.bag import fleet
    _, inputs, _, _ = bags
    monkeypatch.setattr(fleet, 'SCHEDULER_TIMEOUT', 1)
    with socket.socket() as unused:  # a port where nothing listens
        unused.bind(('127.0.0.1', 0))
        address = f'tcp://127.0.0.1:{unused.getsockname()[1]}'
    status = cli_main(command(*inputs, '--output-dir', str(tmp_path / 'o'),
                              '--scheduler', address))
    err = capsys.readouterr().err
    assert status == 2 and len(err.splitlines()) == 1
    assert err.startswith(f'scrpe bag: error: cannot reach the Dask scheduler at {address}')
    assert os.listdir(tmp_path) == []


def test_the_robot_as_an_option_and_one_job(bags, capsys):
    root, inputs, singles, _ = bags
    out_dir = str(root / 'option')
    status = cli_main(['bag', *inputs, '--robot', robot_path('planar3'), '--errors',
                       errors_path('planar3'), '--output-dir', out_dir, '--jobs', '1'])
    assert status == 0, capsys.readouterr().err
    check_like_single_runs(out_dir, inputs, singles, summary_rows(out_dir))


@pytest.mark.parametrize('extra, message', [
    (['--output', 'OUT'], 'several bags take --output-dir DIR'),
    (['--output-dir', 'DIR', '--csv', 'x.csv'], '--csv and --plot name one bag'),
    (['--output-dir', 'DIR', '--jobs', '-1'], '--jobs must be 0'),
    (['--output-dir', 'DIR', '--jobs', '2', '--scheduler', 'tcp://x:1'], '--jobs and '),
])
def test_refused_before_any_work(bags, capsys, tmp_path, extra, message):
    _, inputs, _, _ = bags
    extra = [str(tmp_path / e) if e in ('OUT', 'DIR', 'x.csv') else e for e in extra]
    status = cli_main(command(*inputs[:2], *extra))
    err = capsys.readouterr().err
    assert status == 2 and message in err and len(err.splitlines()) == 1
    assert os.listdir(tmp_path) == []


def test_two_bags_of_one_name_and_an_existing_output_are_refused(bags, capsys, tmp_path):
    root, inputs, _, _ = bags
    twin = tmp_path / 'elsewhere' / os.path.basename(inputs[0])
    twin.parent.mkdir()
    write_joint_state_bag(twin, synthetic_joint_states(NAMES, 20))
    status = cli_main(command(inputs[0], str(twin), '--output-dir', str(tmp_path / 'o')))
    err = capsys.readouterr().err
    assert status == 2 and 'two input bags are named robot0_day' in err
    assert not (tmp_path / 'o').exists()
    (tmp_path / 'o').mkdir()
    (tmp_path / 'o' / 'summary.csv').write_text('old')
    status = cli_main(command(inputs[0], '--output-dir', str(tmp_path / 'o')))
    err = capsys.readouterr().err
    assert status == 2 and 'already exists' in err
    assert (tmp_path / 'o' / 'summary.csv').read_text() == 'old'
    assert os.listdir(tmp_path / 'o') == ['summary.csv']
