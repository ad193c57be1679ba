# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The seams of the house: what each sub-package may import, checked in fresh processes."""

import ast
import json
import os
import subprocess
import sys

from conftest import free_domain
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CORE = ['scrpe_ros.model.description', 'scrpe_ros.model.robot_file',
        'scrpe_ros.model.errors_file', 'scrpe_ros.model.kinematics',
        'scrpe_ros.evaluation.compiled',
        'scrpe_ros.evaluation.tape', 'scrpe_ros.evaluation.cache', 'scrpe_ros.model_loading',
        'scrpe_ros.correction.pose_corrector', 'scrpe_ros.calibration.identification',
        'scrpe_ros.calibration.compensation', 'scrpe_ros.calibration.sensitivity',
        'scrpe_ros.evaluation.jacobians', 'scrpe_ros.correction.topics',
        'scrpe_ros.correction.health', 'scrpe_ros.bag', 'scrpe_ros.cli',
        'scrpe_ros.commands.update_errors', 'scrpe_ros.commands.show_errors',
        'scrpe_ros.urdf.urdf_export', 'scrpe_ros.commands.export_urdf']


def blocking(blocked):
    """Source lines that make ``blocked`` packages unimportable, as on a bare machine."""
    return ['import sys',
            'class Block:',
            '    def find_spec(self, name, path=None, target=None):',
            f'        if name.split(".")[0] in {sorted(blocked)!r}:',
            '            raise ImportError("blocked: " + name)',
            'sys.meta_path.insert(0, Block())']


def loaded_after(imports, blocked=()):
    """Import ``imports`` in a new interpreter; return the top-level modules loaded."""
    code = blocking(blocked) + [f'import {name}' for name in imports]
    code += ['print(" ".join(sorted({m.split(".")[0] for m in sys.modules})))']
    out = subprocess.run([sys.executable, '-c', '\n'.join(code)], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    return set(out.split())


def test_the_core_imports_neither_rclpy_nor_sympy():
    modules = loaded_after(CORE)
    assert 'scrpe_ros' in modules
    for heavy in ('rclpy', 'sympy', 'symengine', 'geometry_msgs', 'sensor_msgs',
                  'std_msgs', 'rcl_interfaces', 'matplotlib'):
        assert heavy not in modules, heavy


def test_only_symbolic_imports_sympy_and_only_ros_imports_rclpy():
    symbolic = loaded_after(['scrpe_ros.symbolic.model', 'scrpe_ros.symbolic.printers'])
    assert {'sympy', 'symengine'} <= symbolic and 'rclpy' not in symbolic
    ros = loaded_after(['scrpe_ros.ros.node'])
    assert 'rclpy' in ros and 'sensor_msgs' in ros


def test_the_ros_edge_needs_neither_bag_nor_rosbags():
    """Every module of scrpe_ros/ros imports with rosbags blocked, and none of bag/."""
    folder = os.path.join(ROOT, 'scrpe_ros', 'ros')
    names = sorted(f[:-3] for f in os.listdir(folder) if f.endswith('.py'))
    code = blocking(['rosbags']) + [f'import scrpe_ros.ros.{name}' for name in names] + [
        'print(" ".join(sorted(m for m in sys.modules if m.startswith("scrpe_ros."))))']
    out = subprocess.run([sys.executable, '-c', '\n'.join(code)], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout.split()
    assert 'scrpe_ros.ros.node' in out and 'scrpe_ros.correction.cdr' in out
    assert [m for m in out if m.startswith('scrpe_ros.bag')] == []


def test_scrpe_bag_runs_without_any_ros_package(tmp_path):
    """``scrpe bag`` end to end with rclpy and every message package unimportable."""
    from scrpe_ros.bag.processing import read_messages
    from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
    from scrpe_ros.model.robot_file import load_robot
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'planar3.yaml'))
    write_joint_state_bag(tmp_path / 'in', synthetic_joint_states(
        robot.joint_names, 50))
    blocked = ['rclpy', 'geometry_msgs', 'sensor_msgs', 'std_msgs', 'builtin_interfaces',
               'rcl_interfaces', 'rosidl_runtime_py']
    code = blocking(blocked) + [
            'from scrpe_ros.cli import main',
            f'sys.exit(main(["bag", {str(tmp_path / "in")!r}, "--robot", "planar3", '
            f'"--output", {str(tmp_path / "out")!r}, "--no-cache"]))']
    done = subprocess.run([sys.executable, '-c', '\n'.join(code)], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('processed 50;')
    messages = read_messages(tmp_path / 'out')
    assert sorted(len(v) for v in messages.values()) == [50, 50, 50, 50]


def test_the_node_client_commands_need_rclpy_only_when_they_run():
    """Without ROS, ``scrpe --help`` lists them and running one is one line, status 2."""
    blocked = ['rclpy', 'rcl_interfaces', 'diagnostic_msgs']
    code = blocking(blocked) + [
        'from scrpe_ros.cli import build_parser, main',
        'assert "update-errors" in build_parser().format_help()',
        'sys.exit(main(["show-errors", "--timeout", "1"]))']
    done = subprocess.run([sys.executable, '-c', '\n'.join(code)], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith('scrpe show-errors: error: this command needs rclpy')
    assert len(done.stderr.splitlines()) == 1


def run_fresh(lines, env=None):
    """Run ``lines`` in a new interpreter; return its output and the modules it loaded."""
    code = ['import sys'] + lines + [
        'print("modules", " ".join(sorted({m.split(".")[0] for m in sys.modules})))']
    done = subprocess.run([sys.executable, '-c', '\n'.join(code)], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    *output, modules = done.stdout.splitlines()
    return output, set(modules.split()[1:])


def test_warm_node_compensate_and_identify_import_neither_sympy_nor_scipy(tmp_path):
    """
    With the models and Jacobians cached, the same numbers come without SymPy or scipy.

    (scipy.optimize's import alone costs more than a small identification.)
    """
    from scrpe_ros.calibration.measurements import Measurements, write_measurements
    from scrpe_ros.model.kinematics import exact_pose
    from scrpe_ros.model.robot_file import load_robot
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'planar3.yaml'))
    rng = np.random.default_rng(5)
    q = rng.uniform(-2.0, 2.0, (12, 3))
    errors = rng.uniform(-1e-3, 1e-3, (3, 5))
    errors[:, 1:] = 0.0
    errors[:, 2] = rng.uniform(-1e-3, 1e-3, 3)
    measured = str(tmp_path / 'measured.csv')
    write_measurements(measured, robot, Measurements(q=q, position=exact_pose(
        robot, q, errors)[:, :3, 3]))
    cache_dir = str(tmp_path / 'cache')
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    cli = ['from scrpe_ros.cli import main']
    compensate = cli + [f'main(["compensate", "planar3", "--errors", "planar3", "--joints", '
                        f'"30", "-40", "50", "--json", "--cache-dir", {cache_dir!r}])']
    identify = cli + [f'main(["identify", "planar3", {measured!r}, "--output", '
                      f'{str(tmp_path / "identified.yaml")!r}, "--force", "--cache-dir", '
                      f'{cache_dir!r}])']
    node = ['import rclpy', 'from rclpy.parameter import Parameter',
            'from scrpe_ros.calibration.compensation import compensate',
            'from scrpe_ros.ros.node import ScrpeNode', 'rclpy.init()',
            'node = ScrpeNode(parameter_overrides=[Parameter("robot", value="planar3"), '
            f'Parameter("errors_file", value="planar3"), Parameter("cache_dir", '
            f'value={cache_dir!r})])',
            'corrector = node._corrector',
            'print(compensate(corrector.compiled, node._jacobian.result(), [0.5, -0.7, 0.9], '
            'corrector.errors).q.tolist())',
            'node.destroy_node()', 'rclpy.shutdown()']
    for lines in (compensate, identify, node):
        cold, _ = run_fresh(lines, env)
        warm, modules = run_fresh(lines, env)
        assert warm == cold and cold
        assert 'scrpe_ros' in modules
        assert 'sympy' not in modules and 'symengine' not in modules, lines[-1]
        assert 'scipy' not in modules, lines[-1]


def test_the_node_starts_and_corrects_without_rosbags(tmp_path):
    """Without rosbags the node publishes the table's outputs, in order, and corrects."""
    from scrpe_ros.correction.outputs import OUTPUTS
    from scrpe_ros.correction.topics import FLOAT64_MULTI_ARRAY
    from scrpe_ros.model.errors_file import load_errors
    from scrpe_ros.model.kinematics import exact_pose
    from scrpe_ros.model.robot_file import load_robot
    from scrpe_ros.model_loading import load_compiled_model
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'planar3.yaml'))
    errors = load_errors(os.path.join(ROOT, 'config', 'errors', 'planar3.yaml'), robot)
    cache_dir = str(tmp_path / 'cache')
    load_compiled_model(robot, 2, cache_dir=cache_dir)  # the node need not derive
    q = [0.4, -0.7, 1.1]
    code = blocking(['rosbags']) + [
        'import json', 'import rclpy', 'from rclpy.parameter import Parameter',
        'from rclpy.serialization import deserialize_message, serialize_message',
        'from sensor_msgs.msg import JointState',
        'from scrpe_ros.ros.messages import message_class',
        'from scrpe_ros.ros.node import ScrpeNode',
        'from scrpe_ros.correction.outputs import OUTPUTS',
        'rclpy.init()',
        'node = ScrpeNode(parameter_overrides=[Parameter("robot", value="planar3"), '
        'Parameter("errors_file", value="planar3"), Parameter("marker_rate", value=0.0), '
        f'Parameter("cache_dir", value={cache_dir!r})])',
        'published = [(p.topic_name, p.msg_type.__module__.split(".")[0] + "/msg/" + '
        'p.msg_type.__name__) for p in node.publishers]',
        'sent = {k: [] for k in range(len(OUTPUTS))}',
        # Every output written (as if each had a subscriber), into lists.
        'node._path.plan = tuple((sent[k].append, encode, start, stop) for k, (_, encode, '
        'start, stop) in enumerate(node._path._steps))',
        f'node._path.on_joint_state(serialize_message(JointState(name=["joint1", "joint2", '
        f'"joint3", "gripper"], position={q + [0.02]!r})))',
        'messages = {o.name: deserialize_message(sent[k][0], message_class(o.msgtype)) '
        'for k, o in enumerate(OUTPUTS)}',
        'pose, nominal = messages["corrected_pose"].pose, messages["nominal_pose"].pose',
        'print(json.dumps({"published": published, "corrected": [pose.position.x, '
        'pose.position.y, pose.position.z], "nominal": [nominal.position.x, '
        'nominal.position.y], "magnitude": list(messages["error_magnitude"].data), '
        '"frames": [m.header.frame_id for m in messages.values() if hasattr(m, "header")], '
        '"rosbags": any(m.split(".")[0] == "rosbags" for m in sys.modules)}))',
        'node.destroy_node()', 'rclpy.shutdown()']
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    done = subprocess.run([sys.executable, '-c', '\n'.join(code)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.splitlines()[-1])
    assert out['rosbags'] is False
    outputs = [[topic, msgtype] for topic, msgtype in OUTPUTS.topics()]
    assert [p for p in out['published'] if p in outputs] == outputs
    exact = exact_pose(robot, np.array(q), errors)
    nominal = exact_pose(robot, np.array(q))
    assert np.abs(np.array(out['corrected']) - exact[:3, 3]).max() < 1e-7
    assert np.abs(np.array(out['nominal']) - nominal[:2, 3]).max() < 1e-12
    assert abs(out['magnitude'][0] - np.linalg.norm(exact[:3, 3] - nominal[:3, 3])) < 1e-7
    stamped = [o for o in OUTPUTS if o.msgtype != FLOAT64_MULTI_ARRAY]
    assert out['frames'] == ['base_link'] * len(stamped)


#: What git holds at the repository root: the package's own files, nothing a command wrote.
ROOT_FILES = {'.gitignore', 'CHANGELOG.rst', 'CONTRIBUTING.md', 'LICENSE', 'Makefile',
              'README.md', 'package.xml', 'pytest.ini',
              'pyproject.toml', 'requirements.txt', 'requirements-test.txt', 'setup.cfg',
              'setup.py'}


def git(*argv):
    return subprocess.run(['git', '-C', ROOT, *argv], capture_output=True, text=True,
                          check=False)


def test_no_output_sits_at_the_root_and_outputs_are_ignored():
    listed = git('ls-files')
    if listed.returncode != 0:
        pytest.skip('not a git checkout')
    assert {path for path in listed.stdout.splitlines() if '/' not in path} == ROOT_FILES
    # What the README tour, the docs' examples, scrpe bench and the plots write when
    # run in the checkout stays out of git ...
    outputs = ['planar3_corrected/metadata.yaml', 'planar3_live/x.mcap', 'tiago.yaml',
               'measured.csv', 'fit.json', 'fig10.png', 'ranked.svg', 'puma600_model.c',
               'puma600_model.f', 'puma600_nested.tex', 'planar3_model.py',
               'tiago_calibrated.urdf', 'bench.txt', 'n']
    ignored = git('check-ignore', '--no-index', *outputs).stdout.split()
    assert ignored == outputs
    # ... and sources anywhere, or new ones at the root, do not.
    sources = ['scrpe_ros/new.py', 'config/robots/new.yaml', 'docs/new.md',
               'test/data/new.csv', 'benchmarks/new.py', 'LICENSE', 'new.py']
    assert git('check-ignore', '--no-index', *sources).stdout.split() == []


def test_the_python_api_is_light(tmp_path):
    """``import scrpe_ros`` loads nothing else; a model from a warm cache needs no SymPy."""
    assert loaded_after(['scrpe_ros']) & {'numpy', 'yaml', 'sympy', 'symengine', 'rclpy'} \
        == set()
    lines = ['import scrpe_ros',
             'robot = scrpe_ros.load_robot("puma600")',
             f'model = scrpe_ros.load_model(robot, 2, cache_dir={str(tmp_path)!r})',
             'T, dT = model.pose_and_delta([0.1] * 6, [[1e-3] * 5] * 6)',
             'print(repr(float(dT[0, 3])))']
    cold, _ = run_fresh(lines)
    warm, modules = run_fresh(lines)
    assert warm == cold and cold
    for heavy in ('sympy', 'symengine', 'rclpy', 'matplotlib', 'scipy'):
        assert heavy not in modules, heavy


# ------------------------------------------------------------------ the shape of the house

PACKAGE = os.path.join(ROOT, 'scrpe_ros')
#: The size limits: a part longer than these is cut along its joints.
MAX_FUNCTION_LINES, MAX_CLASS_LINES, MAX_MODULE_LINES = 80, 400, 600


def package_modules():
    """Return {dotted name: (path, parsed tree)} of every module under scrpe_ros/."""
    modules = {}
    for directory, _, files in os.walk(PACKAGE):
        for name in sorted(files):
            if name.endswith('.py'):
                path = os.path.join(directory, name)
                dotted = os.path.relpath(path, ROOT)[:-3].replace(os.sep, '.')
                dotted = dotted[:-len('.__init__')] if dotted.endswith('.__init__') else dotted
                with open(path, encoding='utf-8') as stream:
                    modules[dotted] = (path, ast.parse(stream.read()))
    return modules


def imported_modules(dotted, path, tree, known):
    """Return the package modules ``dotted`` imports anywhere, function-local ones too."""
    package = dotted.split('.') if path.endswith('__init__.py') else dotted.split('.')[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            target = '.'.join(base + ([node.module] if node.module else []))
            for alias in node.names:
                full = f'{target}.{alias.name}'
                found.add(full if full in known else target)
    return {name for name in found if name in known and name != dotted}


def test_no_import_circle_function_local_imports_included():
    modules = package_modules()
    graph = {name: imported_modules(name, path, tree, modules)
             for name, (path, tree) in modules.items()}
    done, circles = set(), []

    def visit(name, stack):
        if name in stack:
            circles.append(stack[stack.index(name):] + [name])
            return
        if name in done:
            return
        for target in sorted(graph[name]):
            visit(target, stack + [name])
        done.add(name)

    for name in sorted(graph):
        visit(name, [])
    assert circles == []


def test_at_most_six_modules_at_the_top():
    top = sorted(f for f in os.listdir(PACKAGE) if f.endswith(('.py', '.c')))
    assert len(top) <= 6, top
    assert 'cli.py' in top and '__init__.py' in top


def test_no_two_modules_share_a_basename_outside_commands():
    seen = {}
    for name, (path, _) in package_modules().items():
        if '.commands' not in name and not path.endswith('__init__.py'):
            seen.setdefault(name.rsplit('.', 1)[1], []).append(name)
    assert {base: names for base, names in seen.items() if len(names) > 1} == {}


def test_functions_classes_and_modules_keep_their_size_limits():
    too_long = []
    for name, (path, tree) in package_modules().items():
        with open(path, encoding='utf-8') as stream:
            lines = stream.read().count('\n')
        if lines > MAX_MODULE_LINES:
            too_long.append((name, lines))
        for node in ast.walk(tree):
            size = getattr(node, 'end_lineno', 0) - getattr(node, 'lineno', 0) + 1
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                    and size > MAX_FUNCTION_LINES:
                too_long.append((f'{name}.{node.name}()', size))
            elif isinstance(node, ast.ClassDef) and size > MAX_CLASS_LINES:
                too_long.append((f'{name}.{node.name}', size))
    assert too_long == []


def test_nothing_outside_a_module_uses_its_underscore_names():
    """``from x import _y`` or ``x._y`` across modules: a private name made public."""
    namedtuple_api = {'_fields', '_replace', '_asdict', '_make'}
    modules = package_modules()
    found = []
    for name, (path, tree) in modules.items():
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                found += [(name, a.name) for a in node.names
                          if a.name.startswith('_') and not a.name.startswith('__')
                          and a.name != '_native']
                aliases.update({a.asname or a.name: a.name for a in node.names})
            elif isinstance(node, ast.Import):
                aliases.update({a.asname or a.name: a.name for a in node.names})
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id in aliases and node.attr.startswith('_') \
                    and not node.attr.startswith('__') and node.attr not in namedtuple_api:
                found.append((name, f'{node.value.id}.{node.attr}'))
    assert found == []


def test_no_facade_re_exports_many_names():
    for name, (path, tree) in package_modules().items():
        if not path.endswith('__init__.py'):
            continue
        names = [a.name for node in tree.body if isinstance(node, ast.ImportFrom)
                 for a in node.names]
        assert len(names) <= 10, (name, names)
