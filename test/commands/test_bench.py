# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe bench``: the registry of figures and the performance page it writes.

No speed is asserted (benchmarks measure, tests check): the page has every section of
the registry, the machine, and tables whose numbers parse and whose ratios are the
ratios of their numbers; the committed docs/performance.md is such a page.
"""

import importlib.util
import os
import platform
import re

from conftest import ROOT
import numpy as np
import pytest
from scrpe_ros.cli import main as cli_main
from scrpe_ros.commands import bench
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.resources import resolve

ROW = re.compile(r'^\| (?P<name>[^|]+) \| (?P<ours>[^|]+) \| (?P<peer>[^|]+) \| '
                 r'(?P<unit>[^|]+) \| (?P<ratio>[^|]+) \|$')


def value(text: str):
    text = text.strip()
    return None if text == '-' else float(text)


def sections(page: str) -> dict:
    """Return {heading: [rows as dicts]} of the page's ### tables."""
    out, current = {}, None
    for line in page.splitlines():
        if line.startswith('### '):
            current = out.setdefault(line[4:], [])
        elif current is not None and ROW.match(line) and not line.startswith('| figure') \
                and not line.startswith('|---'):
            row = ROW.match(line).groupdict()
            current.append({'name': row['name'], 'ours': value(row['ours']),
                            'peer': value(row['peer']), 'unit': row['unit'].strip(),
                            'ratio': value(row['ratio'])})
    return out


def check_page(page: str, measured=()) -> dict:
    """Check a generated page: every figure's section, parsed numbers; return the tables."""
    assert '{{' not in page
    tables = sections(page)
    assert list(tables) == [figure.title for figure in bench.FIGURES]
    for title, rows in tables.items():
        for row in rows:
            assert row['unit'] and row['name'], row
            if row['ours'] is not None and row['peer'] is not None:
                # Three significant digits each: the ratio within their rounding.
                assert row['ratio'] == pytest.approx(row['ours'] / row['peer'], rel=2e-2)
    for key in measured:
        title = next(f.title for f in bench.FIGURES if f.key == key)
        assert tables[title] and all(r['ours'] > 0 for r in tables[title]), key
    return tables


def test_a_quick_run_writes_the_page(tmp_path, capsys):
    page = tmp_path / 'performance.md'
    status = cli_main(['bench', '--quick', '--figures', 'evaluation', 'batch', 'native',
                       '--markdown', str(page)])
    out = capsys.readouterr().out
    assert status == 0
    text = page.read_text()
    tables = check_page(text, measured=('evaluation', 'batch'))
    evaluation = tables['One evaluation (PUMA 600, second order, with errors)']
    assert {r['name'] for r in evaluation} >= {
        'one pose_and_delta() vs a NumPy loop over the links',
        'one evaluate() vs a NumPy loop over the links'}
    assert all(r['peer'] > 0 for r in evaluation)
    machine = re.search(r'^Machine and run: (.*)\.$', text, flags=re.M).group(1)
    assert f'{os.cpu_count()} cores' in machine
    assert f'Python {platform.python_version()}' in machine
    assert re.search(r'\d{4}-\d\d-\d\d \d\d:\d\d UTC', machine)
    # What was printed is what the page holds; what was not measured says so.
    assert evaluation and '| one evaluate() vs a NumPy loop over the links |' in out
    native = next(f for f in bench.FIGURES if f.key == 'native')
    if not os.path.exists(os.path.join(bench.BENCHMARKS, native.script)):
        assert 'Not measured: benchmarks/native_eval.py is not here.' in text
    assert 'Not measured in this run.' in text  # derivation, node, ... not chosen
    # An existing page is replaced only with --force, as every output.
    assert cli_main(['bench', '--quick', '--figures', 'batch', '--markdown',
                     str(page)]) == 2
    assert 'already exists' in capsys.readouterr().err and page.read_text() == text


def test_the_input_form_and_many_bag_figures_measure():
    """Quick runs of both scripts give every row, each figure positive (no speed asserted)."""
    forms, note = bench.script_figures(next(f for f in bench.FIGURES if f.key == 'forms'),
                                       True)
    assert note == '' and all(r['ours'] > 0 and r['peer'] > 0 for r in forms)
    names = {r['name'] for r in forms}
    for form in ('q as a list', 'q a row of a 2D array', 'q float32', 'q a strided view',
                 'errors as (N, 5)', 'bound model, q a row of a 2D array'):
        assert f'one pose_and_delta(), {form} vs a NumPy loop over the links' in names
    fleet, note = bench.script_figures(next(f for f in bench.FIGURES if f.key == 'fleet'),
                                       True)
    assert note == '' and all(r['ours'] > 0 and r['peer'] > 0 for r in fleet)
    labels = ['--jobs 1', '--jobs 2'] + (
        ['2-worker Dask LocalCluster'] if importlib.util.find_spec('distributed') else [])
    assert [r['name'].split(', ')[1].split(':')[0] for r in fleet
            if 'per worker' not in r['name']] == labels


def test_a_script_that_fails_is_skipped_with_its_last_line(tmp_path, monkeypatch):
    (tmp_path / 'broken_peer.py').write_text(
        'def measure(quick=False):\n    raise RuntimeError("no peer on this machine")\n')
    (tmp_path / 'good_peer.py').write_text(
        'def measure(quick=False):\n'
        '    return [{"name": "x", "ours": 2.0, "peer": 8.0, "unit": "s",'
        ' "note": "quick" if quick else ""}]\n')
    monkeypatch.setattr(bench, 'BENCHMARKS', str(tmp_path))
    rows, note = bench.script_figures(bench.Figure('b', 'B', script='broken_peer.py'), True)
    assert rows is None
    assert note == 'benchmarks/broken_peer.py failed: RuntimeError: no peer on this machine'
    rows, note = bench.script_figures(bench.Figure('g', 'G', script='good_peer.py'), True)
    assert (rows, note) == ([{'name': 'x', 'ours': 2.0, 'peer': 8.0, 'unit': 's',
                              'note': 'quick'}], '')
    table = bench.figure_table(bench.Figure('g', 'G'), rows, note)
    assert '| x (quick) | 2 | 8 | s | 0.25 |' in table.splitlines()


def test_the_committed_page_is_a_generated_one():
    with open(os.path.join(ROOT, 'docs', 'performance.md'), encoding='utf-8') as stream:
        page = stream.read()
    with open(bench.TEMPLATE, encoding='utf-8') as stream:
        template = stream.read()
    check_page(page)
    # The prose is the template's: every paragraph of it is on the page.
    for paragraph in template.split('\n\n'):
        if '{{' not in paragraph:
            assert paragraph.strip() in page


@pytest.mark.parametrize('name', ['puma600', 'stanford'])
def test_the_kinematics_peers_compute_the_exact_perturbed_pose(name):
    """The NumPy loop and the Pinocchio model of fk_peers equal exact_pose, errors in."""
    spec = importlib.util.spec_from_file_location(
        'fk_peers', os.path.join(bench.BENCHMARKS, 'fk_peers.py'))
    peers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(peers)
    robot = load_robot(resolve(name))
    rng = np.random.default_rng(4)
    errors = rng.uniform(-1e-2, 1e-2, robot.layout.size)
    loop = peers.numpy_loop(robot, errors)
    pinocchio = peers.pinocchio_model(robot, errors)
    for q in robot.sample_configurations(5, seed=2):
        exact = exact_pose(robot, q, errors)
        assert np.allclose(loop(q), exact, atol=1e-12)
        if pinocchio is not None:
            import pinocchio as pin
            model, data, tool = pinocchio
            pin.forwardKinematics(model, data, q)
            assert np.allclose(data.oMi[robot.dof].homogeneous @ tool, exact, atol=1e-12)
