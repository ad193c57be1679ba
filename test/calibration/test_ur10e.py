# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Calibration on real data: FIGAROH's UR10e hand-eye session (test/data/ur10e).

The camera's pose in the board's frame, roll-pitch-yaw as FIGAROH ships it, read with
``--orientation-form rpy`` and compared with the same file converted to quaternions here
(by SciPy, independently of scrpe's rotation code).
"""

import csv
import json
import os

from conftest import ROOT
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scrpe_ros.cli import main

DATA = os.path.join(ROOT, 'test', 'data', 'ur10e')
URDF = os.path.join(DATA, 'ur10e_chain.urdf')
SESSION = os.path.join(DATA, 'calibration.csv')
RPY = ('phix1', 'phiy1', 'phiz1')


@pytest.fixture(scope='module')
def ur10e(tmp_path_factory):
    directory = tmp_path_factory.mktemp('ur10e')
    robot = str(directory / 'ur10e.yaml')
    assert main(['import-urdf', URDF, '--base', 'base_link', '--tip',
                 'camera_color_optical_frame', '--output', robot]) == 0
    return robot, directory


def identify(ur10e, capsys, measurements, *options, status=0):
    robot, directory = ur10e
    stem = directory / f'run{len(list(directory.iterdir()))}'
    code = main(['identify', robot, str(measurements), '--point-columns', 'x1', 'y1',
                 'z1', '--estimate-base', '--estimate-tool', '--output',
                 f'{stem}.errors.yaml', '--output-robot', f'{stem}.robot.yaml',
                 '--report', f'{stem}.json', '--force', '--cache-dir', str(directory),
                 *options])
    out = capsys.readouterr().out
    doc = json.loads(open(f'{stem}.json').read())
    if status is None:
        # 1 exactly when a validation file is predicted no better than before the fit.
        status = int(any(not entry['after']['rms'] < entry['before']['rms']
                         for entry in doc.get('validation', ())))
    assert code == status, out
    return doc, out


def converted(path, out_path, names=('qx', 'qy', 'qz', 'qw'), form='as_quat'):
    """Write the session with quaternions (or rotation vectors) for roll-pitch-yaw (SciPy)."""
    with open(path, newline='') as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    columns = [header.index(name) for name in RPY]
    keep = [c for c in range(len(header)) if c not in columns]
    with open(out_path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow([header[c] for c in keep] + list(names))
        for row in rows[1:]:
            roll, pitch, yaw = (float(row[c]) for c in columns)
            # R = Rz(yaw) Ry(pitch) Rx(roll): intrinsic z-y'-x''.
            rotation = getattr(Rotation.from_euler('ZYX', [yaw, pitch, roll]), form)()
            writer.writerow([row[c] for c in keep] + [repr(float(v)) for v in rotation])


def values(doc):
    return np.array([p['value'] for p in doc['parameters']])


def test_roll_pitch_yaw_reads_as_its_quaternion_form(ur10e, capsys, tmp_path):
    quaternions = tmp_path / 'quaternions.csv'
    converted(SESSION, quaternions)
    rpy, out = identify(ur10e, capsys, SESSION, '--orientation-form', 'rpy',
                        '--orientation-columns', *RPY)
    assert 'ignored columns' not in out
    assert rpy['orientation_measured'] and rpy['measurements'] == 23
    quat, _ = identify(ur10e, capsys, quaternions)
    assert quat['orientation_measured']
    assert values(rpy) == pytest.approx(values(quat), abs=1e-9)
    for when in ('before', 'after'):
        for what in ('position', 'orientation'):
            assert rpy['residual_rms'][when][what] == pytest.approx(
                quat['residual_rms'][when][what], abs=1e-9)
    for frame in ('base', 'tool'):
        assert rpy[frame]['xyz'] == pytest.approx(quat[frame]['xyz'], abs=1e-9)
    # The fit explains the session to a few millimetres (FIGAROH's floor is ~4 mm).
    assert rpy['residual_rms']['after']['position'] < 0.004
    rotvec = tmp_path / 'rotvec.csv'
    converted(SESSION, rotvec, ('rx', 'ry', 'rz'), 'as_rotvec')
    vectors, _ = identify(ur10e, capsys, rotvec, '--orientation-form', 'rotvec',
                          '--orientation-columns', 'rx', 'ry', 'rz')
    assert values(vectors) == pytest.approx(values(quat), abs=1e-9)


def test_orientation_form_needs_its_number_of_columns(ur10e, capsys):
    robot, directory = ur10e
    base = ['identify', robot, SESSION, '--point-columns', 'x1', 'y1', 'z1', '--output',
            str(directory / 'never.yaml')]
    assert main(base + ['--orientation-form', 'rpy', '--orientation-columns', *RPY,
                        'x1']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'takes 3 names with the rpy form, got 4' in err
    assert main(base + ['--orientation-form', 'rpy']) == 2
    assert 'needs --orientation-columns' in capsys.readouterr().err
    assert not (directory / 'never.yaml').exists()


def five_fold_rms(ur10e, capsys, tmp_path, *options):
    """
    Return the held-out position RMS (mm) before and after, pooled over FIGAROH's folds.

    And the folds predicted no better than by the registration alone.
    """
    with open(SESSION, newline='') as stream:
        header, *rows = list(csv.reader(stream))
    folds = np.array_split(np.random.default_rng(0).permutation(len(rows)), 5)
    squares, worse = np.zeros(2), []
    for k, held in enumerate(folds):
        paths = [tmp_path / f'train{k}.csv', tmp_path / f'held{k}.csv']
        for path, keep in zip(paths, (np.setdiff1d(np.arange(len(rows)), held), held)):
            with open(path, 'w', newline='') as stream:
                csv.writer(stream).writerows([header] + [rows[i] for i in keep])
        doc, _ = identify(ur10e, capsys, paths[0], '--orientation-form', 'rpy',
                          '--orientation-columns', *RPY, '--validate', str(paths[1]),
                          *options, status=None)
        (entry,) = doc['validation']
        assert entry['rows'] == len(held)
        # A fold predicted no better than by the registration alone: status 1, said.
        if not entry['after']['rms'] < entry['before']['rms']:
            worse.append(k)
        squares += len(held) * np.array([entry['before']['rms'], entry['after']['rms']]) ** 2
    return (*(1e3 * np.sqrt(squares / len(rows))), worse)


def test_five_fold_study_beside_figaroh(ur10e, capsys, tmp_path):
    # FIGAROH's weighting (0.5 m/rad): "before", the registration alone, is their 4.125 mm.
    before, _, _ = five_fold_rms(ur10e, capsys, tmp_path, '--orientation-weight', '0.5')
    assert before == pytest.approx(4.125, abs=5e-4)
    # scrpe's defaults on the same folds (docs/calibration.md quotes it): 3.959 mm,
    # beside FIGAROH's best regularised selection, 3.953 mm.
    _, after, worse = five_fold_rms(ur10e, capsys, tmp_path)
    assert after == pytest.approx(3.959, abs=5e-4)
    assert worse == [1, 4]
