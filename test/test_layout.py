"""The seams of the house: what each sub-package may import, checked in fresh processes."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CORE = ['scrpe_ros.robot', 'scrpe_ros.kinematics', 'scrpe_ros.compiled', 'scrpe_ros.tape',
        'scrpe_ros.cache', 'scrpe_ros.pipeline', 'scrpe_ros.correction',
        'scrpe_ros.identification', 'scrpe_ros.compensation', 'scrpe_ros.sensitivity',
        'scrpe_ros.jacobians', 'scrpe_ros.topics', 'scrpe_ros.health', 'scrpe_ros.bag',
        'scrpe_ros.cli', 'scrpe_ros.commands.update_errors',
        'scrpe_ros.commands.show_errors']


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


def test_scrpe_bag_runs_without_any_ros_package(tmp_path):
    """``scrpe bag`` end to end with rclpy and every message package unimportable."""
    from scrpe_ros import bag
    from scrpe_ros.robot import load_robot
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'planar3.yaml'))
    bag.write_joint_state_bag(tmp_path / 'in', bag.synthetic_joint_states(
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
    messages = bag.read_messages(tmp_path / 'out')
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
