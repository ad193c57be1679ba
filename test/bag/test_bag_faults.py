# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Output bags and files under faults (issue 32): ``--force``, signals, a full disk, limits.

``--force`` replaces a bag and nothing else (never the input, a folder of other things
or the current directory); SIGTERM and SIGHUP clean up as Ctrl-C does, and what a killed
run left is swept by the next write into the directory; a full disk is one line naming
the output; file outputs onto a directory are refused before the work; the split
options take numbers as users write them, within limits.
"""

import os
import resource
import signal
import sqlite3
import subprocess
import sys
import time

from conftest import errors_path, robot_path
import pytest
from scrpe_ros.bag.processing import read_messages
from scrpe_ros.bag.storage import bag_files, synthetic_joint_states, write_joint_state_bag
from scrpe_ros.bag.writing import atomic_bag_writer, STORAGES
from scrpe_ros.cli import main as cli_main
from scrpe_ros.files import atomic_open

NAMES = ['joint1', 'joint2', 'joint3']
SCRPE = os.path.join(os.path.dirname(sys.executable), 'scrpe')
FORCE_RULE = '--force replaces only a bag: metadata.yaml and its storage files'


def write_bag(path, count=40, storage='sqlite3'):
    write_joint_state_bag(path, synthetic_joint_states(NAMES, count, seed=4),
                          storage=storage)


def bag_args(input_bag, output, *extra):
    return ['bag', str(input_bag), '--robot', robot_path('planar3'), '--errors',
            errors_path('planar3'), '--output', str(output)] + list(extra)


def tree(root) -> dict:
    """{relative path: bytes (files) or None (directories)} of everything under root."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs:
            out[os.path.relpath(os.path.join(folder, name), root)] = None
        for name in files:
            path = os.path.join(folder, name)
            with open(path, 'rb') as stream:
                out[os.path.relpath(path, root)] = stream.read()
    return out


def one_error_line(err: str, command: str = 'bag') -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'scrpe {command}: error: '), err
    return lines[0][len(f'scrpe {command}: error: '):]


# --------------------------------------------------------------------------- --force

@pytest.mark.parametrize('case', ['thesis', 'file', 'holds the input', 'is the input',
                                  "the input's storage file", 'current directory',
                                  'a bag and more', 'a bag and a folder'])
@pytest.mark.parametrize('command', ['bag', 'replay'])
def test_force_replaces_a_bag_and_nothing_else(tmp_path, capsys, monkeypatch, case, command):
    write_bag(tmp_path / 'in')
    source, output = tmp_path / 'in', tmp_path / 'D'
    if case == 'thesis':
        (output / 'important').mkdir(parents=True)
        (output / 'important' / 'thesis.tex').write_text('x\n')
        output = output / 'important'
        expected = f'{output}: not a bag (no readable metadata.yaml in it); {FORCE_RULE}'
    elif case == 'file':
        output.write_text('notes\n')
        expected = f'{output}: not a bag (not a directory); {FORCE_RULE}'
    elif case == 'holds the input':
        output.mkdir()
        write_bag(output / 'in')
        source = output / 'in'
        expected = f'{output}: is or holds the input bag {source}; not replacing it'
    elif case == 'is the input':
        output = source
        expected = f'{output}: is or holds the input bag {source}; not replacing it'
    elif case == "the input's storage file":
        output = source
        source = source / 'in.db3'
        expected = f'{output}: is or holds the input bag {source}; not replacing it'
    elif case == 'current directory':
        output.mkdir()
        (output / 'notes.txt').write_text('keep me\n')
        monkeypatch.chdir(output)
        output = '.'
        expected = '.: is the current directory or holds it; not replacing it'
    else:
        write_bag(output)
        if case == 'a bag and more':
            (output / 'calibration.yaml').write_text('keep me\n')
            extra = 'calibration.yaml'
        else:
            (output / 'plots').mkdir()
            extra = 'plots'
        expected = (f'{output}: not a bag (it holds {extra}, which its metadata.yaml does '
                    f'not list); {FORCE_RULE}')
    before = tree(tmp_path)
    argv = bag_args(source, output, '--force') if command == 'bag' else \
        ['replay', str(source), '--record', str(output), '--force']
    assert cli_main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert one_error_line(captured.err, command) == expected
    assert tree(tmp_path) == before  # nothing deleted, no temporary left


def test_force_still_replaces_a_bag(tmp_path, capsys):
    write_bag(tmp_path / 'in', count=12)
    write_bag(tmp_path / 'out', count=3, storage='mcap')
    assert cli_main(bag_args(tmp_path / 'in', tmp_path / 'out', '--force')) == 0
    capsys.readouterr()
    assert len(read_messages(tmp_path / 'out')['/scrpe_node/corrected_pose']) == 12
    assert sorted(os.listdir(tmp_path)) == ['in', 'out']


def test_the_writer_itself_never_replaces_what_is_not_a_bag(tmp_path):
    """A library caller (replace=True) meets the same rule as the command line."""
    (tmp_path / 'D').mkdir()
    (tmp_path / 'D' / 'thesis.tex').write_text('x\n')
    with pytest.raises(ValueError, match='not a bag'):
        with atomic_bag_writer(tmp_path / 'D', replace=True):
            pass
    write_bag(tmp_path / 'in')
    with pytest.raises(ValueError, match='is or holds the input bag'):
        with atomic_bag_writer(tmp_path / 'in', replace=True,
                               protect=[tmp_path / 'in']):
            pass
    assert tree(tmp_path / 'D') == {'thesis.tex': b'x\n'}
    assert sorted(os.listdir(tmp_path)) == ['D', 'in']


# --------------------------------------------------------------------------- file outputs

@pytest.mark.parametrize('argv', [
    ['derive', 'planar3', '--order', '1', '--output'],
    ['bag', 'IN', '--robot', robot_path('planar3'), '--output', 'OUT', '--csv'],
])
def test_a_file_output_onto_a_directory_is_refused_first(tmp_path, capsys, argv):
    write_bag(tmp_path / 'in')
    (tmp_path / 'D').mkdir()
    argv = [str(tmp_path / 'in') if a == 'IN' else str(tmp_path / 'out') if a == 'OUT'
            else a for a in argv] + [str(tmp_path / 'D'), '--force']
    assert cli_main(argv) == 2
    captured = capsys.readouterr()
    assert one_error_line(captured.err, argv[0]) == \
        f'{tmp_path / "D"}: is a directory; not overwriting it'
    assert captured.out == ''
    assert sorted(os.listdir(tmp_path)) == ['D', 'in'] and not os.listdir(tmp_path / 'D')


def test_atomic_open_onto_a_directory_names_it(tmp_path):
    (tmp_path / 'D').mkdir()
    with pytest.raises(IsADirectoryError) as raised:
        with atomic_open(str(tmp_path / 'D')) as stream:
            stream.write('x')
    assert str(raised.value) == '[Errno 21] is a directory; not overwriting it: ' \
                                f"'{tmp_path / 'D'}'"
    assert os.listdir(tmp_path) == ['D']


# --------------------------------------------------------------------------- a full disk

def small_file_limit(limit=200_000):
    """preexec_fn: files may not grow past ``limit`` bytes (EFBIG, as a full disk)."""
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.parametrize('storage', STORAGES)
@pytest.mark.parametrize('what', ['bag', 'csv'])
def test_a_full_disk_is_one_line_naming_the_output(tmp_path, storage, what):
    write_bag(tmp_path / 'in', count=3000, storage=storage)
    extra = ['--csv', str(tmp_path / 'out.csv'), '--max-bag-size', '100000'] \
        if what == 'csv' else []
    done = subprocess.run([SCRPE] + bag_args(tmp_path / 'in', tmp_path / 'out', '--no-cache',
                                             *extra),
                          capture_output=True, text=True, timeout=300,
                          preexec_fn=small_file_limit())
    assert done.returncode == 2 and done.stdout == ''
    named = tmp_path / ('out.csv' if what == 'csv' else 'out')
    assert one_error_line(done.stderr).startswith(f'{named}: cannot write it: '), done.stderr
    assert sorted(os.listdir(tmp_path)) == ['in']


def test_a_full_sqlite_database_is_one_line(tmp_path, capsys, monkeypatch):
    """sqlite3's own 'database or disk is full' (SQLITE_FULL), not a traceback."""
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
    write_bag(tmp_path / 'in', count=3000)
    made = Sqlite3Writer.__init__

    def small_database(self, *args, **kwargs):
        made(self, *args, **kwargs)
        self.cursor.execute('PRAGMA max_page_count = 40')

    monkeypatch.setattr(Sqlite3Writer, '__init__', small_database)
    assert cli_main(bag_args(tmp_path / 'in', tmp_path / 'out')) == 2
    captured = capsys.readouterr()
    assert one_error_line(captured.err) == \
        f'{tmp_path / "out"}: cannot write it: database or disk is full'
    assert sorted(os.listdir(tmp_path)) == ['in']
    assert issubclass(sqlite3.OperationalError, sqlite3.Error)


def test_atomic_open_on_a_full_disk_names_the_file(tmp_path):
    code = ('import sys\nfrom scrpe_ros.files import atomic_open\n'
            'try:\n'
            '    with atomic_open(sys.argv[1], "wb") as stream:\n'
            '        stream.write(bytes(1_000_000))\n'
            'except OSError as exc:\n'
            '    print(exc)\n')
    target = tmp_path / 'model.c'
    done = subprocess.run([sys.executable, '-c', code, str(target)], capture_output=True,
                          text=True, timeout=120, preexec_fn=small_file_limit())
    assert (done.stdout, done.stderr) == (f'{target}: cannot write it: File too large\n', '')
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- signals

SLOW_BAG = """
import pathlib, sys, time
from scrpe_ros.bag import processing
from scrpe_ros.cli import main
write_chunk = processing._write_chunk

def write_and_wait(*args):
    write_chunk(*args)
    pathlib.Path(sys.argv[1]).write_text('a chunk is written')
    time.sleep(600)  # a long bag: the test's signal ends it

processing._write_chunk = write_and_wait
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_during_scrpe_bag_leaves_nothing(tmp_path, sig):
    write_bag(tmp_path / 'in', count=50)
    flag = tmp_path / 'flag'
    process = subprocess.Popen([sys.executable, '-c', SLOW_BAG, str(flag)]
                               + bag_args(tmp_path / 'in', tmp_path / 'out', '--csv',
                                          str(tmp_path / 'out.csv')),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not flag.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert flag.exists(), process.communicate()
        hidden = [n for n in os.listdir(tmp_path) if n.startswith('.')]
        assert len(hidden) == 2  # the bag's and the CSV's temporaries, being written
        process.send_signal(sig)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert (process.returncode, out, err) == (128 + sig, '', '')
    assert sorted(os.listdir(tmp_path)) == ['flag', 'in']


def dead_pid() -> int:
    process = subprocess.Popen(['true'])
    process.wait()
    return process.pid


def age(path, seconds=120):
    then = time.time() - seconds
    for root, dirs, files in os.walk(path):
        for name in dirs + files:
            os.utime(os.path.join(root, name), (then, then))
    os.utime(path, (then, then))


def test_the_next_write_into_the_directory_sweeps_what_a_killed_run_left(tmp_path, capsys):
    """docs/commands.md: "removed by the next write into that directory", any output."""
    write_bag(tmp_path / 'in', count=10)
    dead = dead_pid()
    stale = tmp_path / f'.killed.{dead}.tmp'
    (stale / 'killed').mkdir(parents=True)
    (stale / 'killed' / 'killed.db3').write_bytes(bytes(8192))
    age(stale)
    # Named like one of ours but not laid out as one: not ours to delete.
    foreign = tmp_path / f'.notes.{dead}.tmp'
    foreign.mkdir()
    (foreign / 'thesis.tex').write_text('x\n')
    age(foreign)
    assert cli_main(bag_args(tmp_path / 'in', tmp_path / 'out')) == 0
    err = capsys.readouterr().err
    assert err == (f'scrpe_ros: warning: removed {stale} (8 KB), left by a process that '
                   'no longer runs\n')
    assert sorted(os.listdir(tmp_path)) == [f'.notes.{dead}.tmp', 'in', 'out']
    # A file output does the same.
    stale = tmp_path / f'.report.json.{dead}.ab12cd34.tmp'
    stale.write_text('half a report')
    age(stale)
    with atomic_open(str(tmp_path / 'model.c')) as stream:
        stream.write('whole')
    assert capsys.readouterr().err == (f'scrpe_ros: warning: removed {stale} (13 bytes), '
                                       'left by a process that no longer runs\n')
    assert not stale.exists()


# --------------------------------------------------------------------------- limits

@pytest.mark.parametrize('extra, message', [
    (['--max-bag-duration', '1e-9'], '--max-bag-duration must be 0 (no splitting) or '
                                     'from 1 to 3.15e+09 s (a century), got 1e-09'),
    (['--max-bag-duration', '1e300'], '--max-bag-duration must be 0 (no splitting) or '
                                      'from 1 to 3.15e+09 s (a century), got 1e+300'),
    (['--max-bag-size', '1e300'], f'--max-bag-size must be at most {2**63 - 1} bytes, got '
                                  f'{int(1e300)}'),
])
def test_split_limits_are_one_line(tmp_path, capsys, extra, message):
    write_bag(tmp_path / 'in')
    assert cli_main(bag_args(tmp_path / 'in', tmp_path / 'out', *extra)) == 2
    captured = capsys.readouterr()
    assert captured.out == '' and one_error_line(captured.err) == message
    assert sorted(os.listdir(tmp_path)) == ['in']


@pytest.mark.parametrize('text, parts', [('1e9', 1), ('1.72032e5', 2), ('172032', 2)])
def test_max_bag_size_takes_whole_bytes_in_any_notation(tmp_path, capsys, text, parts):
    write_bag(tmp_path / 'in', count=1500, storage='mcap')
    assert cli_main(bag_args(tmp_path / 'in', tmp_path / 'out', '--max-bag-size', text)) == 0
    capsys.readouterr()
    assert len(bag_files(tmp_path / 'out')) >= parts
    if parts == 1:
        assert len(bag_files(tmp_path / 'out')) == 1


def test_max_bag_size_refuses_a_fraction_of_a_byte(tmp_path, capsys):
    write_bag(tmp_path / 'in')
    with pytest.raises(SystemExit) as raised:
        cli_main(bag_args(tmp_path / 'in', tmp_path / 'out', '--max-bag-size', '86016.5'))
    assert raised.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == \
        "scrpe bag: error: argument --max-bag-size: '86016.5' is not a whole number of bytes"


@pytest.mark.parametrize('rate, message', [
    ('1e-300', '--rate 1e-300: the replay of 0.39 s of bag time would take 3.9e+299 s '
               '(at most 1e+07 s)'),
    ('inf', '--rate must be positive, got inf'),
])
def test_replay_rate_limits_are_one_line(tmp_path, capsys, rate, message):
    write_bag(tmp_path / 'in')
    assert cli_main(['replay', str(tmp_path / 'in'), '--record', str(tmp_path / 'rec'),
                     '--rate', rate]) == 2
    captured = capsys.readouterr()
    assert captured.out == '' and one_error_line(captured.err, 'replay') == message
    assert sorted(os.listdir(tmp_path)) == ['in']
