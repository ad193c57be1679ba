"""
Every shell example of README.md and docs/ runs as written and prints what it shows.

Shell examples are the blocks tagged ``sh`` (commands) and ``console`` (``$ `` lines,
each followed by the output it shows); synopses and other text are ``text``, and an
untagged block is an error, so that no example escapes. The examples of a
document run in order in one temporary directory that sees the checkout's config/,
test/, benchmarks/ and .venv/; every output line shown must be printed (on standard
output or, for an example that shows an ``error:`` line and exits 2, standard error),
``...`` standing for any text. The README's tour and the ROS calibration walk-through
have their own tests; examples that need a running node or a file nobody has are
skipped with the reason (``pytest -rs`` lists them), the node's being
test/ros/test_node*.py's. And every link of README.md and docs/ leads to a file and
a heading that exist.
"""

import os
import re
import subprocess

from conftest import ROOT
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
#: Examples not run here: (pattern of a command, why).
NOT_RUN = [
    (r'git clone|colcon build|rosdep', 'builds a colcon workspace from a clone'),
    (r'scrpe_node|scrpe_lifecycle_node|^make run|^ros2 |scrpe (update-errors|show-errors|'
     r'replay)\b', 'needs a running node (test/ros/ runs one)'),
    (r'^scrpe capture (?!.*--bag)', 'reads live topics of a running cell'),
    (r'^scrpe calibrate\b', 'drives a robot (test/calibration/test_driven_capture.py '
                            'simulates one)'),
    (r'calibration\.conf', "needs a UR controller's calibration.conf "
                           '(test/commands/test_import_ur.py makes one)'),
    (r'^make bench|^scrpe bench', 'a benchmark (test/commands/test_bench.py runs --quick)'),
]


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
    """Let ``directory`` see the checkout's config/, test/, benchmarks/ and .venv/."""
    for name in ('config', 'test', 'benchmarks', '.venv'):
        if not os.path.lexists(directory / name):
            os.symlink(os.path.join(ROOT, name), directory / name)


def environment(directory, cache=None):
    return dict(os.environ, PATH=os.path.join(ROOT, '.venv', 'bin') + os.pathsep
                + os.environ['PATH'], XDG_CACHE_HOME=str(cache or directory / 'cache'))


def printed_as_shown(line, printed):
    """Whether the shown ``line`` is one of the ``printed`` lines (``...``: any text)."""
    if '...' not in line:
        return line in printed
    pattern = re.compile('.*'.join(re.escape(part) for part in line.split('...')))
    return any(pattern.fullmatch(candidate) for candidate in printed)


def run_step(command, shown, directory, env):
    """Run one example; check its status and that it printed every line shown."""
    result = subprocess.run(command, shell=True, cwd=directory, env=env,
                            capture_output=True, text=True, timeout=300)
    fails = any(': error: ' in line for line in shown)
    assert result.returncode == (2 if fails else 0), f'{command}\n{result.stderr}'
    printed = (result.stdout + result.stderr).splitlines() if fails \
        else result.stdout.splitlines()
    for line in shown:
        assert printed_as_shown(line, printed), \
            f'{command[:60]}: {line!r} not in\n{result.stdout}{result.stderr}'


def not_run(command):
    """Return why an example is not run here, or ''."""
    for pattern, reason in NOT_RUN:
        if any(re.search(pattern, line) for line in command.splitlines()):
            return reason
    return ''


def run_blocks(blocks, directory):
    prepare(directory)
    env = environment(directory)
    ran = 0
    for block in blocks:
        for command, shown in steps(block):
            if not_run(command):
                continue
            run_step(command, shown, directory, env)
            ran += 1
    return ran


def test_the_readme_tour_runs_as_written(tmp_path):
    ran = run_blocks(section('README.md', '## A five-minute tour'), tmp_path)
    assert ran == 5
    assert (tmp_path / 'tiago_calibrated.urdf').exists()


def test_the_ros_calibration_walkthrough_runs_as_written(tmp_path):
    blocks = section(os.path.join('docs', 'calibration.md'),
                     '#### Walk-through: calibrating a ROS robot')
    assert run_blocks(blocks, tmp_path) == 7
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
        env = environment(directories[path], cache)
        for document, at, block, reason in EXAMPLES:
            if document != path or at > line or reason or (path, at) in done:
                continue
            done.add((path, at))
            for command, shown in steps(block):
                run_step(command, shown, directories[path], env)
    return run


@pytest.mark.parametrize('path,line', [
    pytest.param(path, line, id=f'{path}:{line}',
                 marks=[pytest.mark.skip(reason=f'{path}:{line}: {reason}')] if reason else [])
    for path, line, _, reason in EXAMPLES])
def test_every_shell_example_runs_as_shown(path, line, document_runner):
    document_runner(path, line)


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
    done = subprocess.run([os.path.join(ROOT, '.venv', 'bin', 'python'), '-c', code],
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
