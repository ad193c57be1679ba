# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Every shell example of README.md and docs/ runs as written and prints what it shows.

Shell examples are the blocks tagged ``sh`` (commands) and ``console`` (``$ `` lines,
each followed by the output it shows); synopses and other text are ``text``, and an
untagged block is an error, so that no example escapes. The examples of a
document run in order in one temporary directory that sees the checkout's config/,
test/, benchmarks/ and .venv/; every output line shown must be printed (on standard
output or, for an example that shows an ``error:`` line and exits 2, standard error),
``...`` standing for any text. The README's tour and the ROS calibration walk-through
have their own tests. A line that starts ``scrpe_node`` or ``scrpe_lifecycle_node``
is run by the test as a process of its own in a ROS domain of this run (localhost
only), which waits for the node's log line that it is up (``ready: ...``, or that it
waits for the URDF): one in the background (``&``) runs until the end of its block,
one in the foreground is stopped (Ctrl-C) once up; ``ros2 lifecycle set`` lines are
sent as lifecycle_msgs ChangeState calls (the ros2 command line is not installed
here). A line that truly cannot run here (``ros2 ...``, ``make run``, a colcon
build, live topics of a cell) is left out alone, the rest of its block run; a block
with nothing left is skipped with the reason (``pytest -rs`` lists them). The files
an example takes as the reader's own (node.md's ``measured.csv``) are simulated. The
executables are the running interpreter's (its ``bin/``, which ``.venv`` stands for
in the examples). And every link of README.md and docs/ leads to a file and a
heading that exist.
"""

import os
import re
import signal
import subprocess
import sys
import threading

from conftest import free_domain, ROOT
import pytest

pytestmark = pytest.mark.slow

DOCUMENTS = ['README.md'] + [os.path.join('docs', n) for n in
                             sorted(os.listdir(os.path.join(ROOT, 'docs')))]
#: A fenced block: indent, language, body.
BLOCK = re.compile(r'^( *)```(\w*)\n(.*?)^ *```', flags=re.S | re.M)
#: The languages of shell examples, run by the tests.
SHELL = ('sh', 'console')
#: Sections whose examples have a test of their own (below).
OWN_TESTS = {('README.md', '## A five-minute tour'): 'test_the_readme_tour_runs_as_written',
             (os.path.join('docs', 'calibration.md'),
              '#### Walk-through: calibrating a ROS robot'):
             'test_the_ros_calibration_walkthrough_runs_as_written'}
#: Lines not run here, each alone: (pattern of a line, why).
NOT_RUN = [
    (r'git clone|colcon (build|test)|rosdep', 'builds a colcon workspace from a clone'),
    (r'pip wheel|^pip install|~/scrpe/bin/', 'installs into a fresh environment '
                                             '(test/test_wheel.py builds and installs one)'),
    (r'^make (run|test)\b', 'make run and make test set up .venv (a shared one here) and '
                            'run until stopped, or the whole suite'),
    (r'^ros2 (?!lifecycle set )', 'the ros2 command line is not installed here'),
    (r'^scrpe capture (?!.*--bag)', 'reads live topics of a running cell'),
    (r'^scrpe calibrate\b', 'drives a robot (test/calibration/test_driven_capture.py '
                            'simulates one)'),
    (r'calibration\.conf', "needs a UR controller's calibration.conf "
                           '(test/commands/test_import_ur.py makes one)'),
    (r'^make bench|^scrpe bench', 'a benchmark (test/commands/test_bench.py runs --quick)'),
]
#: A line that starts a node (run by the test, which waits for it to be up).
NODE = re.compile(r'^\.venv/bin/(scrpe_node|scrpe_lifecycle_node)\b')
#: The node's log lines that say it is up: correcting, or waiting for the URDF.
UP = (']: ready: ', ']: waiting for the robot description (URDF) on ')
#: ``ros2 lifecycle set NODE TRANSITION`` (and more of them after ``&&``).
LIFECYCLE = re.compile(r'ros2 lifecycle set (\S+) (\w+)')
#: The ROS domain of the nodes of this run.
DOMAIN = free_domain()
#: The executables of the running interpreter's environment (``.venv/bin``).
BIN = os.path.dirname(sys.executable)


def read(path):
    with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
        return stream.read()


def section_span(text, heading):
    """Return (start, end) of the section under ``heading`` in ``text``."""
    start = text.index(heading)
    level = heading.split()[0]
    end = min([text.index(f'\n{h} ', start + len(heading))
               for h in ('#' * k for k in range(1, len(level) + 1))
               if f'\n{h} ' in text[start + len(heading):]] or [len(text)])
    return start, end


def blocks_of(text):
    """Return (offset, language, body without its indent) of each fenced block."""
    return [(m.start(), m.group(2), re.sub(rf'^ {{{len(m.group(1))}}}', '', m.group(3),
                                           flags=re.M))
            for m in BLOCK.finditer(text)]


def section(path, heading):
    """Return the shell examples of one section of a document."""
    text = read(path)
    start, end = section_span(text, heading)
    return [body for offset, language, body in blocks_of(text)
            if start <= offset < end and language in SHELL]


def steps(block):
    """(command, shown output lines) pairs of a block: `$ ` lines or one script."""
    lines = block.splitlines()
    if not any(line.startswith('$ ') for line in lines):
        return [(block, [])]
    out = []
    for line in lines:
        if line.startswith('$ '):
            out.append((line[2:], []))
        elif line.strip() and line.strip() != '...':
            out[-1][1].append(line)
    return out


def prepare(directory):
    """Let ``directory`` see config/, test/, benchmarks/ and the interpreter's .venv/."""
    for name in ('config', 'test', 'benchmarks'):
        if not os.path.lexists(directory / name):
            os.symlink(os.path.join(ROOT, name), directory / name)
    if not os.path.lexists(directory / '.venv'):
        os.symlink(os.path.dirname(BIN), directory / '.venv')


def environment(directory, cache=None):
    return dict(os.environ, PATH=BIN + os.pathsep + os.environ['PATH'],
                XDG_CACHE_HOME=str(cache or directory / 'cache'), ROS_DOMAIN_ID=str(DOMAIN),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', RCUTILS_COLORIZED_OUTPUT='0',
                PYTHONUNBUFFERED='1')


def printed_as_shown(line, printed):
    """Whether the shown ``line`` is one of the ``printed`` lines (``...``: any text)."""
    if '...' not in line:
        return line in printed
    pattern = re.compile('.*'.join(re.escape(part) for part in line.split('...')))
    return any(pattern.fullmatch(candidate) for candidate in printed)


def run_step(command, shown, directory, env):
    """Run one example; check its status and that it printed every line shown."""
    # A script stops at its first failing line (whose status is then the script's).
    result = subprocess.run('set -e\n' + command, shell=True, cwd=directory, env=env,
                            capture_output=True, text=True, timeout=300)
    fails = any(': error: ' in line for line in shown)
    assert result.returncode == (2 if fails else 0), f'{command}\n{result.stderr}'
    printed = (result.stdout + result.stderr).splitlines() if fails \
        else result.stdout.splitlines()
    for line in shown:
        assert printed_as_shown(line, printed), \
            f'{command[:60]}: {line!r} not in\n{result.stdout}{result.stderr}'


def not_run(command):
    """Return why a line (or every line of a command) is not run here, or ''."""
    lines = [line for line in command.splitlines() if line.strip()]
    reasons = [next((why for pattern, why in NOT_RUN if re.search(pattern, line)), '')
               for line in lines]
    return '; '.join(dict.fromkeys(reasons)) if lines and all(reasons) else ''


def parts(block):
    """
    Return the parts of a block, in order, each (kind, line) or ('run', ...).

    Kinds: ('node', line), ('lifecycle', line), ('skip', line) or ('run', command,
    shown output lines). The lines of a script block between node, lifecycle and
    skipped lines run as one script; each ``$ `` command of a console block is a part
    of its own.
    """
    if any(line.startswith('$ ') for line in block.splitlines()):
        return [('skip', command) if not_run(command) else ('run', command, shown)
                for command, shown in steps(block)]
    out, script = [], []

    def flush():
        if any(line.strip() for line in script):
            out.append(('run', '\n'.join(script) + '\n', []))
        script.clear()
    for line in block.splitlines():
        kind = 'node' if NODE.match(line) else 'lifecycle' if LIFECYCLE.match(line) \
            else 'skip' if not_run(line) else ''
        if kind:
            flush()
            out.append((kind, line))
        else:
            script.append(line)
    flush()
    return out


class Node:
    """A node an example starts, its merged output read by a thread."""

    def __init__(self, line, directory, env):
        command = line.split('#')[0].strip()
        self.background = command.endswith('&')
        self.line, self.lifecycle = line, 'scrpe_lifecycle_node' in command
        self.process = subprocess.Popen('exec ' + command.rstrip('&').strip(), shell=True,
                                        cwd=directory, env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True)
        self.lines = []
        self.changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            with self.changed:
                self.lines.append(line.rstrip('\n'))
                self.changed.notify_all()
        with self.changed:
            self.lines.append(None)  # the end of its output
            self.changed.notify_all()

    def wait_for(self, texts, timeout=240.0):
        """Wait for a line holding one of ``texts``; False when the output ends first."""
        def seen():
            return any(t in line for line in self.lines if line for t in texts) \
                or None in self.lines
        with self.changed:
            self.changed.wait_for(seen, timeout)
            return any(t in line for line in self.lines if line for t in texts)

    def output(self):
        return '\n'.join(line for line in self.lines if line is not None)

    def stop(self, check=True):
        """Ctrl-C, as a user stops it: the node ends with exit status 0."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            status = self.process.wait(60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            status = self.process.wait()
        self._reader.join(10)
        assert status == 0 or not check, f'{self.line}: status {status}\n{self.output()}'


def lifecycle_set(line, node):
    """Send the transitions of ``ros2 lifecycle set`` lines as ChangeState calls."""
    import rclpy
    from lifecycle_msgs.srv import ChangeState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        client_node = rclpy.create_node('readme_lifecycle_manager', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(client_node)
        for name, transition in LIFECYCLE.findall(line):
            client = client_node.create_client(ChangeState, f'{name}/change_state')
            assert client.wait_for_service(timeout_sec=120), f'{line}\n{node.output()}'
            request = ChangeState.Request()
            request.transition.label = transition
            future = client.call_async(request)
            executor.spin_until_future_complete(future, timeout_sec=240)
            assert future.done() and future.result().success, f'{line}\n{node.output()}'
    finally:
        rclpy.shutdown(context=context)
    if 'activate' in dict(LIFECYCLE.findall(line)).values():
        assert node.wait_for([']: active: correcting joint states']), node.output()


def run_parts(block, directory, env):
    """Run the parts of a block; return how many ran."""
    nodes, ran = [], 0
    try:
        for kind, *rest in parts(block):
            if kind == 'run':
                run_step(rest[0], rest[1], directory, env)
            elif kind == 'node':
                node = Node(rest[0], directory, env)
                nodes.append(node)
                if not node.lifecycle:
                    assert node.wait_for(UP), f'{rest[0]}\n{node.output()}'
                if not node.background:
                    nodes.pop().stop()
            elif kind == 'lifecycle':
                lifecycle_set(rest[0], nodes[-1])
            ran += kind != 'skip'
        while nodes:
            nodes.pop().stop()
    finally:
        while nodes:
            nodes.pop().stop(check=False)
    return ran


def run_blocks(blocks, directory):
    prepare(directory)
    env = environment(directory)
    return sum(run_parts(block, directory, env) for block in blocks)


def test_the_readme_tour_runs_as_written(tmp_path):
    ran = run_blocks(section('README.md', '## A five-minute tour'), tmp_path)
    assert ran == 6  # five commands and the node
    assert (tmp_path / 'tiago_calibrated.urdf').exists()


def test_the_ros_calibration_walkthrough_runs_as_written(tmp_path):
    blocks = section(os.path.join('docs', 'calibration.md'),
                     '#### Walk-through: calibrating a ROS robot')
    assert run_blocks(blocks, tmp_path) == 9  # seven commands, the node and update-errors
    assert (tmp_path / 'ur5e_calibrated.urdf').exists()


def document_examples():
    """Return (document, line, block, why not run or '') of every shell example."""
    out = []
    for path in DOCUMENTS:
        text = read(path)
        own = {span: test for (document, heading), test in OWN_TESTS.items()
               if document == path for span in [section_span(text, heading)]}
        for offset, language, body in blocks_of(text):
            if language not in SHELL:
                continue
            line = text.count('\n', 0, offset) + 1
            reason = next((f'run by {test}' for (start, end), test in own.items()
                           if start <= offset < end), '') or not_run(body)
            out.append((path, line, body, reason))
    return out


EXAMPLES = document_examples()


def puma600_measurements(path):
    """node.md's ``measured.csv``, "your measurements": exact poses with 0.8 mm/mrad errors."""
    import numpy as np
    from scrpe_ros.calibration.measurements import Measurements, write_measurements
    from scrpe_ros.model.kinematics import exact_pose
    from scrpe_ros.model.robot_file import load_robot
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml'))
    truth = 8e-4 * np.random.default_rng(4).choice([-1.0, 1.0], (6, 5))
    q = np.random.default_rng(6).uniform(-np.pi, np.pi, (40, 6))
    pose = exact_pose(robot, q, truth)
    write_measurements(str(path), robot, Measurements(q=q, position=pose[:, :3, 3],
                                                      rotation=pose[:, :3, :3]))


#: Files an example takes as the reader's own, made before a document runs.
GIVEN = {os.path.join('docs', 'node.md'): {'measured.csv': puma600_measurements}}


@pytest.fixture(scope='module')
def document_runner(tmp_path_factory):
    """
    Run a document's examples in order, in one directory per document, one cache.

    The examples of a document build on each other: asked for one, the runner first
    runs the earlier ones not run yet (so that ``-k`` can pick any example).
    """
    cache = tmp_path_factory.mktemp('cache')
    directories, done = {}, set()

    def run(path, line):
        if path not in directories:
            directories[path] = tmp_path_factory.mktemp(
                os.path.basename(path).replace('.', '_'))
            prepare(directories[path])
            for name, make in GIVEN.get(path, {}).items():
                make(directories[path] / name)
        env = environment(directories[path], cache)
        for document, at, block, reason in EXAMPLES:
            if document != path or at > line or reason or (path, at) in done:
                continue
            done.add((path, at))
            run_parts(block, directories[path], env)
    return run


@pytest.mark.parametrize('path,line', [
    pytest.param(path, line, id=f'{path}:{line}',
                 marks=[pytest.mark.skip(reason=f'{path}:{line}: {reason}')] if reason else [])
    for path, line, _, reason in EXAMPLES])
def test_every_shell_example_runs_as_shown(path, line, document_runner):
    document_runner(path, line)


def test_every_node_example_runs_and_only_lines_that_cannot_are_left_out():
    """A block with a node line runs (the node started here); skipped lines say why."""
    started = [(path, line) for path, line, block, reason in EXAMPLES
               if any(NODE.match(text) for text in block.splitlines())]
    assert len(started) == 8
    for path, line, block, reason in EXAMPLES:
        if (path, line) in started:
            assert not reason or reason.startswith('run by'), f'{path}:{line}: {reason}'
        for kind, *rest in parts(block):
            if kind == 'skip':
                assert not_run(rest[0]) and not NODE.match(rest[0])
    assert not_run('ros2 param set /scrpe_node errors.theta "[0.0]"')
    assert not not_run('scrpe update-errors puma600_identified.yaml')
    assert [kind for kind, *_ in parts('.venv/bin/scrpe_lifecycle_node &\nros2 lifecycle set '
                                       '/scrpe_node configure\nmake run\nscrpe show-errors\n')
            ] == ['node', 'lifecycle', 'skip', 'run']


def test_every_block_says_what_it_is():
    """An untagged block could be an example nobody runs: each is sh, console or text."""
    for path in DOCUMENTS:
        text = read(path)
        for offset, language, body in blocks_of(text):
            line = text.count('\n', 0, offset) + 1
            assert language, f'{path}:{line}: a ``` block without a language'
            if language == 'console':
                assert body.startswith('$ '), f'{path}:{line}: a console block starts ' \
                                              'with a $ line'


def test_the_readme_python_api_runs_as_written(tmp_path):
    """The example prints what the README shows, and that is the exact perturbed pose."""
    import numpy as np
    from scrpe_ros.model.kinematics import exact_pose
    from scrpe_ros.model.robot_file import load_robot
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as stream:
        text = stream.read()
    text = text[text.index('## Python API'):]
    code, shown = re.search(r'```python\n(.*?)```\n\nprints\n\n```text\n(.*?)```', text,
                            re.S).groups()
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / 'cache'))
    done = subprocess.run([sys.executable, '-c', code],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout == shown
    # An independent reference: the exact pose with those errors, to the printed digits.
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml'))
    q, errors = np.radians([10, 20, 30, 40, 50, 60]), np.full((6, 5), 1e-3)
    change = exact_pose(robot, q, errors) - exact_pose(robot, q)
    printed = [float(x) for x in shown.splitlines()[0].split('[')[1].rstrip(']').split()]
    assert np.abs(np.array(printed) - change[:3, 3] * 1e3).max() < 2e-4
    assert float(shown.splitlines()[1].split()[0]) == pytest.approx(
        np.linalg.norm(change[:3, 3]) * 1e3, abs=2e-4)


def anchor(heading: str) -> str:
    """Return GitHub's anchor of a heading: lower case, punctuation out, spaces to dashes."""
    return re.sub(r'[^\w\- ]', '', heading.strip('# ').strip().lower()).replace(' ', '-')


def test_every_link_of_the_documents_resolves():
    headings = {}
    for path in DOCUMENTS:
        with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
            headings[path] = {anchor(line) for line in stream.read().splitlines()
                              if line.startswith('#')}
    checked = 0
    for path in DOCUMENTS:
        with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
            text = stream.read()
        for target in re.findall(r'\]\(([^)\s]+)\)', text):
            if '://' in target:
                continue
            file, _, fragment = target.partition('#')
            resolved = os.path.normpath(os.path.join(os.path.dirname(path), file)) \
                if file else path
            assert os.path.exists(os.path.join(ROOT, resolved)), f'{path}: {target}'
            if fragment:
                assert fragment in headings.get(resolved, set()), f'{path}: {target}'
            checked += 1
    assert checked > 30
