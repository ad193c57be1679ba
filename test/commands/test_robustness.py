# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Bad input and faults: nothing lost, nothing silently wrong.

Each test here failed before the fix it names: damaged and empty bags, errors beyond
the small-error bound, non-finite results, joints named twice, outputs that exist or
cannot be written, file modes, and what killed runs leave behind.
"""

import contextlib
import io
import json
import os
import re
import stat
import subprocess
import sys
import threading
import time

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.bag.processing import read_messages
from scrpe_ros.bag.storage import JointStateSample, synthetic_joint_states, write_joint_state_bag
from scrpe_ros.cli import main as cli_main
from scrpe_ros.correction.pose_corrector import BadJointState, PoseCorrector
from scrpe_ros.files import atomic_open
from scrpe_ros.model.error_layout import MAX_ERROR_ANGLE, small_error_violations
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model

PLANAR_NAMES = ['joint1', 'joint2', 'joint3']


def run_cli(argv, capsys):
    status = cli_main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def dead_pid() -> int:
    """Return the PID of a process that has ended (and been reaped)."""
    process = subprocess.Popen(['true'])
    process.wait()
    return process.pid


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


@pytest.fixture(scope='module')
def planar():
    robot = load_robot(robot_path('planar3'))
    return robot, load_compiled_model(robot, 2)


def write_bag(path, count=200, storage='mcap', **kwargs):
    samples = synthetic_joint_states(PLANAR_NAMES, count, **kwargs)
    write_joint_state_bag(path, samples, storage=storage)
    return samples


def bag_args(input_bag, output, *extra):
    return ['bag', str(input_bag), '--robot', robot_path('planar3'), '--errors',
            errors_path('planar3'), '--output', str(output)] + list(extra)


# --------------------------------------------------------------------------- bags

def damage(path, offset_fraction=0.5, size=2000):
    """Zero ``size`` bytes in the middle of the bag's storage file."""
    storage = [os.path.join(path, n) for n in os.listdir(path) if not n.endswith('.yaml')][0]
    data = bytearray(open(storage, 'rb').read())
    start = int(len(data) * offset_fraction)
    data[start:start + size] = bytes(size)
    with open(storage, 'wb') as stream:
        stream.write(data)


def test_a_damaged_bag_is_refused_naming_what_was_lost(tmp_path, capsys):
    samples = write_bag(tmp_path / 'in', count=2000, seed=1)
    damage(tmp_path / 'in')
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out'), capsys)
    assert status == 2 and out == ''
    assert len(err.splitlines()) == 1
    assert 'damaged bag: ' in err and ' of 2000 messages lost between bag times ' in err
    assert not (tmp_path / 'out').exists()
    lost = int(err.split('damaged bag: ')[1].split()[0])
    assert 0 < lost < 2000
    # The range named is where the missing messages were: check against the samples.
    words = err.split(' between bag times ')[1].split()
    first, last = (int(words[k].replace('.', '')) for k in (0, 2))
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out',
                                        '--allow-damaged'), capsys)
    assert status == 1
    assert out.startswith(f'damaged bag: {lost} of 2000 messages lost')
    assert 'warning' in err and 'exit status 1' in err
    written = {bag_time for bag_time, _ in
               read_messages(tmp_path / 'out')['/scrpe_node/corrected_pose']}
    missing = [s.bag_time_ns for s in samples if s.bag_time_ns not in written]
    assert len(written) == int(out.split('processed ')[1].split(';')[0])
    assert len(missing) == lost
    assert first <= min(missing) and max(missing) <= last


def test_an_intact_bag_is_not_called_damaged(tmp_path, capsys):
    write_bag(tmp_path / 'in', count=300, storage='sqlite3', bad_every=7)
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out'), capsys)
    assert status == 0 and err == '' and 'damaged' not in out
    # 42 bad messages, 14 of them lacking a joint: merged by name, used (28 skipped).
    assert out.startswith('processed 272; skipped 28 ')


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_an_empty_bag_says_no_joint_states(tmp_path, capsys, storage):
    write_bag(tmp_path / 'in', count=0, storage=storage)
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out'), capsys)
    assert (status, out) == (2, '')
    assert err == f'scrpe bag: error: {tmp_path / "in"}: no joint states on /joint_states ' \
                  '(0 messages)\n'
    assert 'nan' not in err and not (tmp_path / 'out').exists()


def test_a_bag_without_one_usable_state_says_so(tmp_path, capsys):
    samples = [JointStateSample(10**18 + k, ['joint1', 'joint2'], [0.0, 0.1])
               for k in range(5)]
    write_joint_state_bag(tmp_path / 'in', samples)
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out'), capsys)
    assert (status, out) == (2, '')
    assert err.endswith('no joint states on /joint_states usable for planar3 '
                        '(5 skipped: 5 waiting for every joint)\n')
    assert not (tmp_path / 'out').exists()


# --------------------------------------------------------------------------- joint states

def test_a_joint_named_twice_is_rejected(planar):
    robot, model = planar
    corrector = PoseCorrector(robot, model)
    with pytest.raises(BadJointState, match=r'^joint named twice: joint2$'):
        corrector.joint_vector(['joint1', 'joint2', 'joint3', 'joint2'], [0.1, 0.2, 0.3, 0.4])
    # A correct state with the same names in another order is still used.
    assert corrector.joint_vector(['joint2', 'joint3', 'joint1'],
                                  [0.2, 0.3, 0.1]).tolist() == [0.1, 0.2, 0.3]


def test_the_bag_counts_joints_named_twice(tmp_path, capsys):
    samples = [JointStateSample(10**18 + k * 10**7,
                                PLANAR_NAMES + (['joint1'] if k % 2 else []),
                                [0.1, 0.2, 0.3, 0.4][:4 if k % 2 else 3])
               for k in range(10)]
    write_joint_state_bag(tmp_path / 'in', samples)
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out'), capsys)
    assert status == 0, err
    assert out.startswith('processed 5; skipped 5 (5 joint named twice); ')
    stamps = [bag_time for bag_time, _ in
              read_messages(tmp_path / 'out')['/scrpe_node/corrected_pose']]
    assert stamps == [10**18 + k * 10**7 for k in range(0, 10, 2)]


# --------------------------------------------------------------------------- small errors

@pytest.fixture
def large_errors(tmp_path):
    """planar3 errors (inch, deg): theta2 = 50 deg, far beyond the 0.1 rad bound."""
    path = tmp_path / 'large.yaml'
    path.write_text('errors:\n  - {theta: 0.1}\n  - {theta: 50}\n  - {a: 0.01}\n')
    return str(path)


def test_the_bound_check_is_one_function():
    errors = np.zeros((3, 5))
    errors[1, 0] = -0.2
    errors[2, 2] = 0.06
    found = small_error_violations(errors)
    assert [(v.joint, v.key, v.value, v.bound, v.bound_name) for v in found] == [
        (1, 'theta', -0.2, MAX_ERROR_ANGLE, 'max_error_angle'),
        (2, 'a', 0.06, 0.05, 'max_error_length')]
    assert small_error_violations(errors, max_error_length=0.1, max_error_angle=0.3) == []


@pytest.mark.parametrize('command', [
    ['evaluate', 'planar3', '--joints', '40', '20', '-70'],
    ['compensate', 'planar3', '--joints', '40', '20', '-70'],
    ['sensitivity', 'planar3', '--joints', '40', '20', '-70', '--sweep', 'a2:0:1'],
])
def test_the_command_line_warns_beyond_the_small_error_bound(command, large_errors,
                                                             capsys):
    # (sensitivity prints its summary on standard error when the CSV goes to stdout)
    status, out, err = run_cli(command + ['--errors', large_errors], capsys)
    assert status == 0 and out
    assert [line for line in err.splitlines() if not line.startswith('Da2 ')] == [
        f'scrpe {command[0]}: warning: {large_errors}: theta2 = 50 deg is beyond the '
        'small-error bound 5.72958 deg; the model is not valid there']
    status, out, err = run_cli(command + ['--errors', errors_path('planar3')], capsys)
    assert status == 0 and 'warning' not in err


def test_the_bag_warns_beyond_the_small_error_bound(tmp_path, large_errors, capsys):
    write_bag(tmp_path / 'in', count=20)
    status, out, err = run_cli(['bag', str(tmp_path / 'in'), '--robot', 'planar3',
                                '--errors', large_errors, '--output',
                                str(tmp_path / 'out')], capsys)
    assert status == 0 and out.startswith('processed 20;')
    assert err.count('\n') == 1 and 'theta2 = 50 deg is beyond the small-error' in err


def test_a_non_finite_result_is_one_line_and_never_json_infinity(tmp_path, capsys):
    errors = tmp_path / 'e.yaml'
    errors.write_text('errors:\n' + '  - {theta: 0.01}\n' * 6)
    status, out, err = run_cli(['evaluate', 'stanford', '--joints', '0', '0', '1e300',
                                '0', '0', '0', '--errors', str(errors), '--json'], capsys)
    assert (status, out) == (2, '')
    assert err == 'scrpe evaluate: error: the result is not finite (a joint value or ' \
                  'error too large for floating point?)\n'
    status, out, err = run_cli(['evaluate', 'stanford', '--joints', '0', '0', '0.5',
                                '0', '0', '0', '--errors', str(errors), '--json'], capsys)
    assert status == 0 and 'Infinity' not in out and 'NaN' not in out
    robot = load_robot(robot_path('stanford'))
    nominal = exact_pose(robot, robot.joints_to_si([0, 0, 0.5, 0, 0, 0]), np.zeros((6, 5)))
    assert np.allclose(json.loads(out)['nominal'], nominal, atol=1e-12)


# --------------------------------------------------------------------------- output files

def test_every_output_refuses_an_existing_file_unless_forced(tmp_path, capsys):
    existing = tmp_path / 'model.txt'
    existing.write_text('keep me\n')
    status, out, err = run_cli(['derive', 'planar3', '--order', '1', '--output',
                                str(existing)], capsys)
    assert status == 2 and existing.read_text() == 'keep me\n'
    assert err == f'scrpe derive: error: {existing}: already exists; not overwriting ' \
                  '(--force replaces it)\n'
    status, out, err = run_cli(['derive', 'planar3', '--order', '1', '--show', 'dT',
                                '--output', str(existing), '--force'], capsys)
    assert status == 0 and existing.read_text().startswith('# planar3: 3 joints, order 1')


def test_a_forced_output_follows_a_link_and_writes_a_fifo_or_device_through(tmp_path,
                                                                            capsys):
    """A link's target is replaced (the link kept); a FIFO or /dev/null stays what it is."""
    derive = ['derive', 'planar3', '--order', '1', '--show', 'dT', '--force', '--output']
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    (elsewhere / 'model.txt').write_text('old\n')
    os.symlink(elsewhere / 'model.txt', tmp_path / 'link.txt')
    status, _, err = run_cli(derive + [str(tmp_path / 'link.txt')], capsys)
    assert (status, err) == (0, '')
    assert os.readlink(tmp_path / 'link.txt') == str(elsewhere / 'model.txt')
    text = (elsewhere / 'model.txt').read_text()
    assert text.startswith('# planar3: 3 joints, order 1')
    assert sorted(os.listdir(elsewhere)) == ['model.txt']
    os.symlink(os.devnull, tmp_path / 'null')
    status, _, err = run_cli(derive + [str(tmp_path / 'null')], capsys)
    assert (status, err) == (0, '')
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode) and os.path.islink(tmp_path / 'null')
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()),
                              daemon=True)
    reader.start()
    status, _, err = run_cli(derive + [str(fifo)], capsys)
    reader.join(timeout=60)
    assert (status, err) == (0, '')
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and received == [text]
    assert sorted(os.listdir(tmp_path)) == ['elsewhere', 'fifo', 'link.txt', 'null']


def test_an_output_naming_standard_output_writes_through_it(tmp_path):
    """
    Write `--output /dev/stdout --force > FILE` where standard output goes.

    The same for a link to /dev/stdout: FILE keeps its inode and what the shell wrote
    before and after, at its position; a pipe gets the text; /dev/stdin is refused.
    """
    scrpe = os.path.join(os.path.dirname(sys.executable), 'scrpe')
    derive = [scrpe, 'derive', 'planar3', '--order', '1', '--show', 'dT',
              '--cache-dir', str(tmp_path / 'cache')]
    printed = subprocess.run(derive, capture_output=True, text=True, timeout=120,
                             check=True).stdout
    assert printed.startswith('# planar3: 3 joints, order 1')
    os.symlink('/dev/stdout', tmp_path / 'link')
    for output in ('/dev/stdout', str(tmp_path / 'link'), '/proc/self/fd/1'):
        out = tmp_path / 'out.txt'
        out.write_text('')
        inode = os.stat(out).st_ino
        script = f'echo before; {" ".join(derive)} --output {output} --force; echo after'
        with open(out, 'a', encoding='utf-8') as stream:
            done = subprocess.run(['sh', '-c', script], stdout=stream,
                                  stderr=subprocess.PIPE, text=True, timeout=120)
        assert (done.returncode, done.stderr) == (0, '')
        assert out.read_text() == f'before\n{printed}after\n', output
        assert os.stat(out).st_ino == inode
        piped = subprocess.run(derive + ['--output', output, '--force'],
                               capture_output=True, text=True, timeout=120)
        assert (piped.returncode, piped.stdout, piped.stderr) == (0, printed, '')
    assert os.readlink(tmp_path / 'link') == '/dev/stdout'
    assert sorted(os.listdir(tmp_path)) == ['cache', 'link', 'out.txt']
    with open(out, encoding='utf-8') as stream:
        refused = subprocess.run(derive + ['--output', '/dev/stdin', '--force'],
                                 stdin=stream, capture_output=True, text=True, timeout=120)
    assert (refused.returncode, refused.stdout) == (2, '')
    assert refused.stderr == 'scrpe derive: error: /dev/stdin: descriptor 0 is not open ' \
                             'for writing\n'


def test_bag_checks_every_output_before_any_work(tmp_path, capsys):
    write_bag(tmp_path / 'in', count=20)
    csv = tmp_path / 'out.csv'
    csv.write_text('keep me\n')
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out', '--csv',
                                        str(csv)), capsys)
    assert status == 2 and csv.read_text() == 'keep me\n'
    assert 'already exists' in err and not (tmp_path / 'out').exists()
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out', '--plot',
                                        str(tmp_path / 'nowhere' / 'plot.png')), capsys)
    assert status == 2 and 'no such directory' in err
    assert not (tmp_path / 'out').exists()
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out', '--csv',
                                        str(tmp_path / 'out')), capsys)
    assert status == 2 and 'given for two outputs' in err
    # --force replaces the CSV and, with a second run, the bag itself.
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out', '--csv',
                                        str(csv), '--force'), capsys)
    assert status == 0 and len(csv.read_text().splitlines()) == 21
    write_bag(tmp_path / 'in2', count=7, seed=5)
    status, out, err = run_cli(bag_args(tmp_path / 'in2', tmp_path / 'out', '--force'),
                               capsys)
    assert status == 0
    assert len(read_messages(tmp_path / 'out')['/scrpe_node/corrected_pose']) == 7
    assert sorted(os.listdir(tmp_path)) == ['in', 'in2', 'out', 'out.csv']


def test_outputs_respect_the_umask_and_keep_an_existing_mode(tmp_path, umask_022):
    new = tmp_path / 'new.txt'
    with atomic_open(str(new)) as stream:
        stream.write('x')
    assert stat.S_IMODE(os.stat(new).st_mode) == 0o644
    os.umask(0o027)
    with atomic_open(str(tmp_path / 'other.txt')) as stream:
        stream.write('x')
    assert stat.S_IMODE(os.stat(tmp_path / 'other.txt').st_mode) == 0o640
    os.chmod(new, 0o600)
    with atomic_open(str(new)) as stream:
        stream.write('y')
    assert stat.S_IMODE(os.stat(new).st_mode) == 0o600 and new.read_text() == 'y'


def test_cache_entries_respect_the_umask(tmp_path, umask_022, planar):
    robot, _ = planar
    load_compiled_model(robot, 1, cache_dir=str(tmp_path))
    entries = os.listdir(tmp_path)
    assert len(entries) == 1 and entries[0].startswith('compiled-')
    assert stat.S_IMODE(os.stat(tmp_path / entries[0]).st_mode) == 0o644


def test_bag_outputs_respect_the_umask(tmp_path, umask_022, capsys):
    write_bag(tmp_path / 'in', count=10)
    status, _, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out', '--csv',
                                      str(tmp_path / 'out.csv'), '--plot',
                                      str(tmp_path / 'out.png')), capsys)
    assert status == 0, err
    for name in ('out.csv', 'out.png'):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o644, name


# --------------------------------------------------------------------------- temporaries

def age(*paths, seconds=120):
    """Make files (and the files in directories) look ``seconds`` old."""
    then = time.time() - seconds
    for path in paths:
        for root, _, names in os.walk(path) if os.path.isdir(path) else [('', [], [path])]:
            for name in names:
                os.utime(os.path.join(root, name), (then, then))
        os.utime(path, (then, then))


def test_stale_temporaries_of_dead_processes_are_removed_and_reported(
        tmp_path, capsys, planar):
    robot, _ = planar
    dead, alive = dead_pid(), os.getppid()
    cache = tmp_path / 'cache'
    cache.mkdir()
    (cache / f'.tmp-{dead}-k2j3h4.json').write_bytes(b'x' * 540_000)
    (cache / f'.tmp-{dead}-fresh1.json').write_text('maybe another machine')
    (cache / f'.tmp-{alive}-a1b2c3.json').write_text('being written')
    age(cache / f'.tmp-{dead}-k2j3h4.json', cache / f'.tmp-{alive}-a1b2c3.json')
    load_compiled_model(robot, 1, cache_dir=str(cache))
    err = capsys.readouterr().err
    assert err == (f'scrpe_ros: warning: removed {cache}/.tmp-{dead}-k2j3h4.json '
                   '(527 KB), left by a process that no longer runs\n')
    # Alive, or changed within the last minute (a writer on another machine): kept.
    assert sorted(n for n in os.listdir(cache) if n.startswith('.')) == sorted([
        f'.tmp-{dead}-fresh1.json', f'.tmp-{alive}-a1b2c3.json'])

    write_bag(tmp_path / 'in', count=10)
    stale = tmp_path / f'.out.{dead}.tmp'
    (stale / 'out').mkdir(parents=True)
    (stale / 'out' / 'out.mcap').write_bytes(b'x' * 4096)
    (tmp_path / f'.out.csv.{dead}.tmp').write_text('half a csv')
    (tmp_path / f'.out.{alive}.tmp').mkdir()
    age(stale, tmp_path / f'.out.csv.{dead}.tmp', tmp_path / f'.out.{alive}.tmp')
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out', '--csv',
                                        str(tmp_path / 'out.csv')), capsys)
    assert status == 0
    assert err.splitlines() == [
        f'scrpe_ros: warning: removed {stale} (4 KB), left by a process that no '
        'longer runs',
        f'scrpe_ros: warning: removed {tmp_path}/.out.csv.{dead}.tmp (10 bytes), left by '
        'a process that no longer runs']
    assert sorted(n for n in os.listdir(tmp_path) if n.startswith('.')) == [
        f'.out.{alive}.tmp']

    target = tmp_path / 'model.c'
    (tmp_path / f'.model.c.{dead}.x8y9z0ab.tmp').write_text('half')
    age(tmp_path / f'.model.c.{dead}.x8y9z0ab.tmp')
    with atomic_open(str(target)) as stream:
        stream.write('whole')
    assert not (tmp_path / f'.model.c.{dead}.x8y9z0ab.tmp').exists()
    assert 'removed' in capsys.readouterr().err


def test_import_ur_checks_its_outputs_first(tmp_path, capsys):
    existing = tmp_path / 'errors.yaml'
    existing.write_text('keep me\n')
    status, out, err = run_cli(['import-ur', str(tmp_path / 'missing.conf'), '--model',
                                'ur10e', '--output', str(tmp_path / 'robot.yaml'),
                                '--fit-errors', str(existing)], capsys)
    assert status == 2 and err == (f'scrpe import-ur: error: {existing}: already exists; '
                                   'not overwriting (--force replaces it)\n')
    assert sorted(os.listdir(tmp_path)) == ['errors.yaml']


# --------------------------------------------------------------------------- summaries

def test_sensitivity_prints_the_summary_the_readme_quotes(tmp_path, capsys):
    csv = tmp_path / 'fig10.csv'
    status, out, err = run_cli(['sensitivity', 'planar3', '--errors', 'planar3',
                                '--joints', '40', '20', '-70', '--order', '1', '--sweep',
                                'a2:0:1', '--sweep', 'theta2:0:1', '--relative', '--csv',
                                str(csv)], capsys)
    assert status == 0 and err == ''
    lines = out.splitlines()
    assert len(lines) == 2
    rows = [line.split(',') for line in csv.read_text().splitlines()[1:]]
    last = {row[0]: row for row in rows}
    for line, name in zip(lines, ('a2', 'theta2')):
        unit = 'inch' if name == 'a2' else 'deg'
        assert line.startswith(f'D{name} 0 .. 1 {unit} (relative 0 .. 0.05): position '
                               'error ')
        end = float(line.split(' position error ')[1].split(' .. ')[1].split()[0])
        assert end == pytest.approx(float(last[name][3]), rel=1e-3)
    # The paper's Figure 10, as the README says: 1.19 inch against 0.73 inch at 0.05.
    assert float(last['a2'][3]) == pytest.approx(1.19, abs=0.005)
    assert float(last['theta2'][3]) == pytest.approx(0.73, abs=0.005)


def test_derive_says_which_options_its_format_ignores(capsys):
    status, out, err = run_cli(['derive', 'planar3', '--order', '1', '--format', 'c',
                                '--short-trig', '--subroutine'], capsys)
    assert status == 0 and out.startswith('/*')
    assert err.splitlines() == [
        'scrpe derive: warning: --short-trig applies to --format text and latex; '
        'ignored for --format c',
        'scrpe derive: warning: --subroutine applies to --format fortran; ignored for '
        '--format c']
    status, out, err = run_cli(['derive', 'planar3', '--order', '1', '--show', 'dT',
                                '--short-trig'], capsys)
    assert status == 0 and err == '' and 's123' in out


def test_scrpe_version(capsys):
    from scrpe_ros.evaluation.cache import package_version
    with pytest.raises(SystemExit) as info:
        cli_main(['--version'])
    assert info.value.code == 0
    assert capsys.readouterr().out == f'scrpe {package_version()}\n'


# --------------------------------------------------------------------------- files read

ROBOT_TEXT = ('joints:\n'
              '  - {type: revolute, theta: THETA, d: 0, a: 1.5, alpha: 0}\n'
              '  - {type: prismatic, theta: 0, d: 2e-1, a: 0, alpha: 0}\n')


def test_numbers_as_users_write_them(tmp_path):
    path = tmp_path / 'r.yaml'
    path.write_text(ROBOT_TEXT.replace('THETA', '1e-3'))
    robot = load_robot(str(path))
    assert robot.joints[0].theta == 1e-3 and robot.joints[1].d == 0.2
    path.write_text(ROBOT_TEXT.replace('THETA', 'one'))
    with pytest.raises(ValueError, match=r'joint 1 \(joint1\): theta must be a number, '
                                         r"got 'one'$"):
        load_robot(str(path))
    errors = tmp_path / 'e.yaml'
    errors.write_text('errors:\n  - {theta: 1E-4}\n  - {d: -5e-4}\n')
    from scrpe_ros.model.errors_file import load_errors
    assert load_errors(str(errors), robot).tolist() == [[1e-4, 0, 0, 0, 0],
                                                        [0, -5e-4, 0, 0, 0]]


def test_a_non_utf8_robot_file_is_named(tmp_path, capsys):
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(ROBOT_TEXT.replace('THETA', '0').encode()
                     + '# joint names: épaule\n'.encode('latin-1'))
    status, out, err = run_cli(['evaluate', str(path), '--joints', '0', '0'], capsys)
    assert status == 2
    assert err == f'scrpe evaluate: error: {path}: not UTF-8 text (line 4: byte 0xe9)\n'


def test_file_limits_and_the_c_loader(tmp_path, monkeypatch):
    from scrpe_ros.model import description, yaml_files
    # libyaml's safe loader, with the refusal of a key given twice on top of it.
    assert yaml_files.YAML_LOADER.__mro__[1] is getattr(__import__('yaml'), 'CSafeLoader')
    big = tmp_path / 'big.yaml'
    big.write_text(ROBOT_TEXT.replace('THETA', '0') + '#' * (yaml_files.MAX_FILE_BYTES))
    with pytest.raises(ValueError, match=r'big.yaml: larger than 1 MB, not a robot file$'):
        load_robot(str(big))
    many = tmp_path / 'many.yaml'
    joint = '  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\n'
    many.write_text('joints:\n' + joint * (description.MAX_JOINTS + 1))
    with pytest.raises(ValueError, match=rf'joints: {description.MAX_JOINTS + 1} joints; at '
                                         rf'most {description.MAX_JOINTS} are supported'):
        load_robot(str(many))
    many.write_text('joints:\n' + joint * description.MAX_JOINTS)
    assert load_robot(str(many)).dof == description.MAX_JOINTS


def test_a_csv_with_a_bom_reads_and_shows_no_invisible_character(tmp_path, capsys):
    from scrpe_ros.calibration.measurements import read_measurements
    robot = load_robot(robot_path('planar3'))
    path = tmp_path / 'm.csv'
    path.write_text('\ufeffq1,q2,q3,x,y,z\n10,20,30,1,2,3\n', encoding='utf-8')
    data = read_measurements(str(path), robot)
    assert np.allclose(data.q, np.radians([[10, 20, 30]]))
    path.write_text('\ufeffa1,q2,q3,x,y,z\n10,20,30,1,2,3\n', encoding='utf-8')
    with pytest.raises(ValueError) as info:
        read_measurements(str(path), robot)
    assert '\ufeff' not in str(info.value) and 'a1' in str(info.value)


# --------------------------------------------------------------------------- progress

class Terminal(io.StringIO):
    """A terminal stand-in that counts what is written to it (from any thread)."""

    def __init__(self):
        super().__init__()
        self.writes = 0
        self._condition = threading.Condition()

    def isatty(self):
        return True

    def write(self, text):
        with self._condition:
            written = super().write(text)
            self.writes += 1
            self._condition.notify_all()
        return written

    def wait_for_writes(self, count: int, timeout: float = 30.0) -> bool:
        with self._condition:
            return self._condition.wait_for(lambda: self.writes >= count, timeout)


def test_long_derivations_show_progress_on_a_terminal_only(planar):
    from scrpe_ros import model_loading
    from scrpe_ros.commands.progress import Elapsed
    stream = Terminal()
    with Elapsed('deriving', delay=0.01, stream=stream, period=0.01):
        # Two lines of progress: shown after the delay, then again every period.
        assert stream.wait_for_writes(2)
    assert re.match(r'\rderiving\.\.\. \d+ s\rderiving\.\.\. \d+ s', stream.getvalue())
    assert re.search(r'\rderiving: \d+\.\d s\n$', stream.getvalue())
    quiet = Terminal()
    with Elapsed('deriving', delay=60, stream=quiet):
        pass
    pipe = io.StringIO()
    with Elapsed('deriving', delay=0.0, stream=pipe, period=0.01) as elapsed:
        assert not elapsed.enabled  # not a terminal: no progress thread at all
    assert quiet.getvalue() == '' and pipe.getvalue() == ''
    # Every derivation runs inside the command line's progress.
    seen = []

    @contextlib.contextmanager
    def record(what):
        seen.append(what)
        yield

    robot, _ = planar
    model_loading.set_derivation_progress(record)
    try:
        model_loading.load_compiled_model(robot, 1, use_cache=False)
        model_loading.load_joint_jacobian(robot, 1, use_cache=False)
    finally:
        model_loading.set_derivation_progress(model_loading._no_progress)
    assert seen == ['deriving the order-1 compiled model of planar3 (3 joints)',
                    'deriving the order-1 joint Jacobian of planar3 (3 joints)']


# --------------------------------------------------------------------------- interactive

def session(answers):
    from scrpe_ros.commands.interactive import session_main
    out, err = io.StringIO(), io.StringIO()
    status = session_main(io.StringIO(''.join(a + '\n' for a in answers)), out, err)
    return status, out.getvalue(), err.getvalue()


def test_interactive_prompts_name_a_prismatic_joints_parameters(tmp_path):
    answers = ['1', 'arm', 'm', 'deg', '2',
               'R', '', '0.3', '0.5', '0', '',
               'P', '90', '', '0', '-90', '',
               '1', '', '', '1', '', '', '', str(tmp_path / 'out.txt'), 'n', '']
    status, out, err = session(answers)
    assert status == 0, err
    assert '  theta1 offset (deg) [0]: ' in out and '  d2 offset (m) [0]: ' in out
    assert '  theta2 (deg): ' in out and '  d1 (m): ' in out
    assert '  a2 (m): ' in out and '  alpha2 (deg): ' in out
    assert 'a2 offset' not in out and 'alpha2 offset' not in out
    # Order defaults to 2, as on the command line: the printed model has second-order terms.
    assert 'Order (1 or 2) [2]' in out
    assert 'order 2' in (tmp_path / 'out.txt').read_text().splitlines()[0]


def test_interactive_save_asks_before_replacing(tmp_path):
    existing = tmp_path / 'robot.yaml'
    existing.write_text('keep me\n')
    base = ['1', 'arm', 'm', 'rad', '1', 'R', '', '0', '1', '0', '',
            '1', '', '', '', '', '', '', '', 'n']
    status, out, err = session(base + [str(existing), 'n', ''])
    assert status == 0, err
    assert f'{existing} exists; replace it (y/n) [n]' in out
    assert existing.read_text() == 'keep me\n'
    status, out, err = session(base + [str(existing), 'y'])
    assert status == 0 and f'saved {existing}' in out
    assert load_robot(str(existing)).joints[0].a == 1.0


def test_a_sqlite_bag_missing_rows_is_damaged(tmp_path, capsys):
    import sqlite3
    samples = write_bag(tmp_path / 'in', count=100, storage='sqlite3', seed=4)
    database = sqlite3.connect(str(tmp_path / 'in' / 'in.db3'))
    with database:
        database.execute('DELETE FROM messages WHERE timestamp BETWEEN ? AND ?',
                         (samples[40].bag_time_ns, samples[49].bag_time_ns))
    database.close()
    status, out, err = run_cli(bag_args(tmp_path / 'in', tmp_path / 'out'), capsys)
    assert status == 2
    before, after = (f'{t // 10**9}.{t % 10**9:09d}' for t in
                     (samples[39].bag_time_ns, samples[50].bag_time_ns))
    assert f'damaged bag: 10 of 100 messages lost between bag times {before} and ' \
           f'{after} s' in err


@pytest.mark.parametrize('command', [
    ['import-urdf', 'missing.urdf', '--base', 'base_link', '--tip', 'tool0'],
    ['export-urdf', 'missing.urdf', '--base', 'base_link', '--tip', 'tool0', '--errors',
     'missing.yaml'],
    ['show-errors', '--node', '/nowhere_node', '--timeout', '30'],
])
def test_the_other_writers_follow_the_same_rule(command, tmp_path, capsys):
    existing = tmp_path / 'out.yaml'
    existing.write_text('keep me\n')
    status, out, err = run_cli(command + ['--output', str(existing)], capsys)
    assert status == 2 and existing.read_text() == 'keep me\n'
    assert err == (f'scrpe {command[0]}: error: {existing}: already exists; not '
                   'overwriting (--force replaces it)\n')
