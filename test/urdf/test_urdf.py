# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""scrpe import-urdf against an independent URDF forward kinematics, on awkward URDFs."""

import json
import math
import os
import xml.etree.ElementTree as ElementTree

from conftest import robot_path, ROOT
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.description import MAX_JOINTS
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import rpy_from_rotation
from scrpe_ros.urdf.urdf_import import parse_urdf, robot_from_urdf

SHIPPED_UR5E = os.path.join(ROOT, 'config', 'urdf', 'ur5e.urdf')


# --- an independent URDF forward kinematics (no code of the package) ------------------

def _vector(text, default):
    return np.array([float(v) for v in text.split()]) if text else np.array(default, float)


def _rpy(roll, pitch, yaw):
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)],
                         [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0],
                         [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0],
                         [0, 0, 1]])
    return rz(yaw) @ ry(pitch) @ rx(roll)


def reference_pose(text, base, tip, values):
    """Tip in base for joint values {name: value}: walk up from the tip."""
    root = ElementTree.fromstring(text)
    by_child = {j.find('child').get('link'): j for j in root.findall('joint')}
    T = np.eye(4)
    link = tip
    while link != base:
        joint = by_child[link]
        origin = joint.find('origin')
        xyz = _vector(origin.get('xyz') if origin is not None else None, [0, 0, 0])
        rpy = _vector(origin.get('rpy') if origin is not None else None, [0, 0, 0])
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = _rpy(*rpy), xyz
        motion = np.eye(4)
        kind = joint.get('type')
        if kind != 'fixed':
            axis = joint.find('axis')
            u = _vector(axis.get('xyz') if axis is not None else None, [1, 0, 0])
            u = u / np.linalg.norm(u)
            q = values[joint.get('name')]
            if kind == 'prismatic':
                motion[:3, 3] = u * q
            else:
                # Rotation about u by q as a quaternion product (not Rodrigues).
                w, (x, y, z) = math.cos(q / 2), u * math.sin(q / 2)
                motion[:3, :3] = [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
        T = step @ motion @ T
        link = joint.find('parent').get('link')
    return T


def urdf(*joints, name='awkward'):
    """Write a URDF with the given joints ((name, type, parent, child, xyz, rpy, axis, extra))."""
    links = []
    body = []
    for joint_name, kind, parent, child, xyz, rpy, axis, extra in joints:
        for link in (parent, child):
            if link not in links:
                links.append(link)
        axis_tag = f'<axis xyz="{axis}"/>' if axis else ''
        body.append(f'  <joint name="{joint_name}" type="{kind}"><parent link="{parent}"/>'
                    f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/>{axis_tag}'
                    f'{extra}</joint>')
    return (f'<?xml version="1.0"?>\n<robot name="{name}">\n'
            + ''.join(f'  <link name="{link}"/>\n' for link in links)
            + '\n'.join(body) + '\n</robot>\n')


LIMIT = '<limit lower="{}" upper="{}" effort="1" velocity="1"/>'

#: Negative and off-axis axes, rpy origins, continuous, a fixed joint between movable
#: ones, a prismatic joint, a fixed mount before the first joint and a tool offset.
AWKWARD = urdf(
    ('mount', 'fixed', 'world', 'base', '0.5 -0.2 0.1', '0 0 0.7', '', ''),
    ('j1', 'revolute', 'base', 'l1', '0 0 0.3', '0.1 0 0', '0 0 -1', LIMIT.format(-2, 2)),
    ('j2', 'continuous', 'l1', 'l2', '0.1 0.05 0.2', '0 1.2 0.3', '0 1 1', ''),
    ('j3', 'revolute', 'l2', 'l3', '0.4 0 0', '0 0 0', '0 0.6 0.8', LIMIT.format(-1, 1)),
    ('fx', 'fixed', 'l3', 'l4', '0.1 0.1 0', '0.3 0.2 0.1', '', ''),
    ('j4', 'prismatic', 'l4', 'l5', '0 0 0.1', '0 0 0', '-1 0 0', LIMIT.format(0, 0.3)),
    ('j5', 'revolute', 'l5', 'flange', '0.02 0 0.05', '-0.5 0.1 2.0', '0 -1 0',
     LIMIT.format(-3, 3)),
    ('tool', 'fixed', 'flange', 'tcp', '0 0 0.15', '0 -0.4 0', '', ''))

#: Parallel (y, y, -y), nearly parallel (2e-5 and 3e-5 rad off, the second nearly
#: collinear), perpendicular and intersecting axes, and a first joint that is prismatic.
PARALLEL = urdf(
    ('p0', 'prismatic', 'base', 'l0', '0.2 0 0', '0 0 0', '0 0 1', LIMIT.format(0, 0.5)),
    ('r1', 'revolute', 'l0', 'l1', '0 0 0.1', '0 0 0', '0 1 0', ''),
    ('r2', 'revolute', 'l1', 'l2', '0.4 0.1 0', '0 0 0', '0 1 0', ''),
    ('r3', 'revolute', 'l2', 'l3', '0.35 -0.05 0', '0 0 0', '0 -1 0', ''),
    ('r4', 'revolute', 'l3', 'l4', '0.3 0 0.02', '2e-5 0 0', '0 1 0', ''),
    ('r5', 'revolute', 'l4', 'l5', '0 0.2 0', '0 0 3e-5', '0 1 0', ''),
    ('r6', 'revolute', 'l5', 'l6', '0.1 0 0', '0 0 0', '1 0 0', ''),
    ('r7', 'revolute', 'l6', 'l7', '0.1 0 0', '0 0 0', '0 0 1', ''),
    ('t', 'fixed', 'l7', 'tip', '0 0 0.05', '0 0 0', '', ''), name='parallel')


def joint_names(text, base, tip):
    root = ElementTree.fromstring(text)
    by_child = {j.find('child').get('link'): j for j in root.findall('joint')}
    names, link = [], tip
    while link != base:
        joint = by_child[link]
        if joint.get('type') != 'fixed':
            names.append(joint.get('name'))
        link = joint.find('parent').get('link')
    return names[::-1]


def assert_same_kinematics(text, robot, base, tip, tolerance=1e-9):
    names = joint_names(text, base, tip)
    assert list(robot.joint_names) == names
    rng = np.random.default_rng(11)
    for q in rng.uniform(-math.pi, math.pi, size=(50, robot.dof)):
        expected = reference_pose(text, base, tip, dict(zip(names, q)))
        ours = exact_pose(robot, q)
        assert np.abs(ours - expected).max() < tolerance


def import_file(tmp_path, text, base, tip, units='m', name='robot.urdf'):
    path = tmp_path / name
    path.write_text(text)
    output = tmp_path / 'robot.yaml'
    assert main(['import-urdf', str(path), '--base', base, '--tip', tip, '--output',
                 str(output), '--units', units]) == 0
    return load_robot(str(output))


@pytest.mark.parametrize('units', ['m', 'mm'])
def test_awkward_urdf_is_imported_exactly(tmp_path, units):
    robot = import_file(tmp_path, AWKWARD, 'world', 'tcp', units)
    assert robot.length_unit == units
    assert_same_kinematics(AWKWARD, robot, 'world', 'tcp')
    assert [j.type for j in robot.joints] == ['revolute'] * 3 + ['prismatic', 'revolute']
    assert robot.joints[0].limits == pytest.approx((-2, 2))
    assert robot.joints[1].limits is None  # continuous
    assert robot.joints[3].limits == pytest.approx((0, 0.3))
    assert robot.base is not None and robot.tool is not None


def test_a_sub_chain_between_inner_links(tmp_path):
    robot = import_file(tmp_path, AWKWARD, 'l2', 'l5')
    assert robot.joint_names == ('j3', 'j4')
    assert_same_kinematics(AWKWARD, robot, 'l2', 'l5')


def test_parallel_axes_get_the_common_normal_through_the_previous_origin(tmp_path):
    robot = import_file(tmp_path, PARALLEL, 'base', 'tip')
    assert_same_kinematics(PARALLEL, robot, 'base', 'tip')
    p0, r1, r2, r3, r4 = robot.joints[:5]
    # Joint i's (d, a, alpha, beta) relate axis i to axis i+1. Parallel pairs take
    # the common normal through the previous frame's origin: d = 0.
    for joint in (r1, r2, r3, r4):
        assert joint.d == 0.0
    assert r1.alpha == 0.0 and r1.beta == 0.0 and abs(r1.a) == pytest.approx(0.4, abs=1e-12)
    assert abs(r2.alpha) == pytest.approx(math.pi, abs=1e-12) and r2.beta == 0.0
    assert abs(r2.a) == pytest.approx(0.35, abs=1e-12)
    # Nearly parallel: the angle between the axes (cos = cos(alpha) cos(beta)) is the
    # URDF's 2e-5 and 3e-5 rad, the part across the normal a nominal Hayati beta.
    for joint, angle in ((r3, 2e-5), (r4, 3e-5)):
        cosine = abs(math.cos(joint.alpha) * math.cos(joint.beta))
        assert math.acos(min(cosine, 1.0)) == pytest.approx(angle, rel=1e-4)
    assert abs(r4.beta) > 1e-5
    # No common normal kilometres away.
    assert max(abs(j.d) for j in robot.joints) < 1.0 and p0.type == 'prismatic'


def test_urdf_module_check_equals_the_independent_fk():
    model = parse_urdf(AWKWARD, 'awkward.urdf')
    robot = robot_from_urdf(model, 'world', 'tcp')
    q = [0.3, -0.2, 1.0, 0.1, -2.0]
    names = joint_names(AWKWARD, 'world', 'tcp')
    assert np.abs(model.pose('world', 'tcp', q)
                  - reference_pose(AWKWARD, 'world', 'tcp', dict(zip(names, q)))).max() < 1e-12
    assert np.abs(exact_pose(robot, q) - model.pose('world', 'tcp', q)).max() < 1e-12


def ur_urdf(robot):
    """Write a URDF of a classic-DH robot: one link per DH frame, z axes, tool0 at the flange."""
    links = ['base_link', 'shoulder_link', 'upper_arm_link', 'forearm_link',
             'wrist_1_link', 'wrist_2_link', 'wrist_3_link']
    joints = []
    X = np.eye(4)
    for i, joint in enumerate(robot.joints):
        step = X.copy()
        Z = np.eye(4)
        Z[:3, :3] = _rpy(0, 0, joint.theta)
        Z[2, 3] = joint.d
        step = step @ Z
        xyz = ' '.join(repr(float(v)) for v in step[:3, 3])
        rpy = ' '.join(repr(float(v)) for v in rpy_from_rotation(step[:3, :3]))
        joints.append((joint.name, 'revolute', links[i], links[i + 1], xyz, rpy, '0 0 1',
                       LIMIT.format(-2 * math.pi, 2 * math.pi)))
        X = np.eye(4)
        X[:3, :3] = _rpy(joint.alpha, 0, 0)
        X[0, 3] = joint.a
    joints.append(('flange-tool0', 'fixed', links[-1], 'tool0',
                   ' '.join(repr(float(v)) for v in X[:3, 3]),
                   ' '.join(repr(float(v)) for v in rpy_from_rotation(X[:3, :3])), '', ''))
    return urdf(*joints, name=robot.name)


def test_ur5e_round_trip_equals_the_shipped_dh_robot(tmp_path):
    """config/urdf/ur5e.urdf is the ur5e DH table as a URDF; imported back, equal."""
    ur5e = load_robot(robot_path('ur5e'))
    with open(SHIPPED_UR5E, encoding='utf-8') as stream:
        shipped = stream.read()
    declaration, body = ur_urdf(ur5e).split('\n', 1)
    assert shipped.startswith(declaration) and shipped.split('-->', 1)[1].strip() == body.strip()
    robot = import_file(tmp_path, shipped, 'base_link', 'tool0')
    assert robot.joint_names == ur5e.joint_names
    Q = ur5e.sample_configurations(200, seed=3)
    assert np.abs(exact_pose(robot, Q) - exact_pose(ur5e, Q)).max() < 1e-12
    assert_same_kinematics(shipped, robot, 'base_link', 'tool0', 1e-12)


def test_xacro_is_expanded(tmp_path):
    pytest.importorskip('xacro')
    text = AWKWARD.replace('<robot name="awkward">', '<robot name="awkward" '
                           'xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                           '  <xacro:property name="reach" value="0.4"/>')
    text = text.replace('<origin xyz="0.4 0 0"', '<origin xyz="${reach} 0 0"')
    assert '${reach}' in text
    robot = import_file(tmp_path, text, 'world', 'tcp', name='robot.urdf.xacro')
    assert_same_kinematics(AWKWARD, robot, 'world', 'tcp')


def test_a_xacro_failure_is_said_once(tmp_path, capsys):
    pytest.importorskip('xacro')
    path = tmp_path / 'robot.urdf.xacro'
    path.write_text('<robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro">'
                    '<xacro:include filename="missing.xacro"/><link name="a"/></robot>')
    status = main(['import-urdf', str(path), '--base', 'a', '--tip', 'a', '--output',
                   str(tmp_path / 'out.yaml')])
    assert status == 2
    assert capsys.readouterr().err == (f'scrpe import-urdf: error: {path}: xacro failed: '
                                       f'No such file or directory: {tmp_path}/missing.xacro\n')


BAD = [
    ('<robot name="x"><link name="a"/>', 'not valid XML (line 1)'),
    ('<model name="x"/>', 'not a URDF (root element <model>'),
    (AWKWARD, "no link 'nowhere'"),
    (AWKWARD.replace('type="continuous"', 'type="floating"'), "joint 'j2': floating"),
    (AWKWARD.replace('type="continuous"', 'type="planar"'), "joint 'j2': planar"),
    (AWKWARD.replace('<axis xyz="0 1 1"/>', '<axis xyz="0 1 1"/><mimic joint="j1"/>'),
     "joint 'j2': a mimic joint"),
    (AWKWARD.replace('<axis xyz="0 1 1"/>', '<axis xyz="0 0 0"/>'), "joint 'j2': axis is zero"),
    (AWKWARD.replace('xyz="0.4 0 0"', 'xyz="0.4 0"'), "joint 'j3': origin xyz must be three"),
    (AWKWARD.replace('type="prismatic"', 'type="screw"'), "joint 'j4': unknown type 'screw'"),
    (AWKWARD.replace('name="j3"', 'name="j1"'),
     "joint 'j1': the name is used by an earlier joint"),
    (AWKWARD.replace('xyz="0.4 0 0"', 'xyz="1e300 0 0"'),
     "joint 'j3': origin xyz '1e300 0 0' is beyond 1e+06 m"),
    (AWKWARD.replace(LIMIT.format(-3, 3), LIMIT.format(3, -3)),
     "joint 'j5': limit lower '3' is above upper '-3'"),
]


def long_chain(count: int) -> str:
    """Return a URDF chain world -> tcp of ``count`` revolute joints (alternating axes)."""
    links = ['world'] + [f'l{k}' for k in range(1, count)] + ['tcp']
    return urdf(*[(f'j{k + 1}', 'revolute', links[k], links[k + 1], '0 0 0.1', '0 0 0',
                   '0 0 1' if k % 2 else '0 1 0', '') for k in range(count)],
                name='long')


#: One rule with robot files: import-urdf writes nothing the other commands refuse.
BAD.append((long_chain(MAX_JOINTS + 1), f"the chain 'world' -> 'tcp' has {MAX_JOINTS + 1} "
                                        f'joints; at most {MAX_JOINTS} are supported'))


@pytest.mark.parametrize('text,message', BAD)
def test_bad_urdf_gets_one_line_and_status_2(tmp_path, capsys, text, message):
    path = tmp_path / 'bad.urdf'
    path.write_text(text)
    tip = 'nowhere' if "no link 'nowhere'" in message else 'tcp'
    status = main(['import-urdf', str(path), '--base', 'world', '--tip', tip, '--output',
                   str(tmp_path / 'out.yaml')])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f'scrpe import-urdf: error: {path}: ') and err.count('\n') == 1
    assert message in err
    assert not (tmp_path / 'out.yaml').exists()


def test_the_longest_chain_accepted_is_imported_exactly_and_evaluated(tmp_path, capsys):
    """MAX_JOINTS joints: import-urdf writes what evaluate takes, with the URDF's pose."""
    text = long_chain(MAX_JOINTS)
    robot = import_file(tmp_path, text, 'world', 'tcp')
    assert robot.dof == MAX_JOINTS
    assert_same_kinematics(text, robot, 'world', 'tcp')
    q = np.linspace(-1.5, 1.5, MAX_JOINTS)
    capsys.readouterr()
    assert main(['evaluate', str(tmp_path / 'robot.yaml'), '--json', '--no-cache',
                 '--joints'] + [repr(float(v)) for v in q]) == 0
    nominal = np.array(json.loads(capsys.readouterr().out)['nominal'])
    expected = reference_pose(text, 'world', 'tcp', dict(zip(robot.joint_names, q)))
    assert np.abs(nominal - expected).max() < 1e-9


def test_tip_not_below_base(tmp_path, capsys):
    path = tmp_path / 'awkward.urdf'
    path.write_text(AWKWARD)
    status = main(['import-urdf', str(path), '--base', 'l3', '--tip', 'l1', '--output',
                   str(tmp_path / 'out.yaml')])
    assert status == 2
    assert f"{path}: link 'l1' is not below link 'l3'" in capsys.readouterr().err


def test_default_chain_is_the_root_and_the_single_leaf():
    model = parse_urdf(AWKWARD, 'awkward.urdf')
    assert model.root() == 'world' and model.default_tip('world') == 'tcp'
    branched = AWKWARD.replace('</robot>', '<link name="camera"/><joint name="cam" '
                               'type="fixed"><parent link="l2"/><child link="camera"/>'
                               '</joint></robot>')
    with pytest.raises(ValueError) as info:
        parse_urdf(branched, 'branched.urdf').default_tip('world')
    assert str(info.value) == ("branched.urdf: 2 leaf links below 'world' (tcp, camera): "
                               'choose the tip link')


def test_leaves_of_a_comb_and_of_an_inner_link():
    """A chain with a fixed leaf on every link: each leaf found once, in file order."""
    count = 300
    joints = []
    for i in range(count):
        joints.append((f'j{i}', 'revolute', f'l{i}', f'l{i + 1}', '0 0 0.1', '0 0 0',
                       '0 0 1', ''))
        joints.append((f'k{i}', 'fixed', f'l{i}', f'f{i}', '0 0 0', '0 0 0', '', ''))
    model = parse_urdf(urdf(*joints, name='comb'), 'comb.urdf')
    leaves = model.leaves('l0')
    assert sorted(leaves) == sorted([f'f{i}' for i in range(count)] + [f'l{count}'])
    assert model.leaves(f'l{count - 2}') == [f'f{count - 2}', f'l{count}', f'f{count - 1}']
    assert model.leaves('f7') == ['f7']


def test_import_without_tip_takes_the_single_leaf(tmp_path, capsys):
    path = tmp_path / 'awkward.urdf'
    path.write_text(AWKWARD)
    output = tmp_path / 'robot.yaml'
    assert main(['import-urdf', str(path), '--base', 'l2', '--output', str(output)]) == 0
    assert capsys.readouterr().out == f'{output}: awkward, 3 joints (j3, j4, j5)\n'
    assert_same_kinematics(AWKWARD, load_robot(str(output)), 'l2', 'tcp')
    path.write_text(AWKWARD.replace('</robot>', '<link name="camera"/><joint name="cam" '
                                    'type="fixed"><parent link="l2"/><child '
                                    'link="camera"/></joint></robot>'))
    assert main(['import-urdf', str(path), '--base', 'l2', '--output', str(output),
                 '--force']) == 2
    assert capsys.readouterr().err == (f'scrpe import-urdf: error: {path}: 2 leaf links '
                                       "below 'l2' (tcp, camera): choose the tip link\n")


TIAGO = os.path.join(ROOT, 'test', 'data', 'tiago', 'tiago_arm_chain.urdf')


def test_tiago_chain_at_gimbal_lock_imports_exactly(tmp_path):
    # The tool frame is 5e-12 rad from pitch -90 deg (the URDF writes pi/2 as
    # 1.57079632679): rpy must reproduce it to rounding, not to the 1e-12 entries.
    with open(TIAGO) as stream:
        text = stream.read()
    robot = import_file(tmp_path, text, 'base_footprint', 'wrist_ft_tool_link')
    assert robot.dof == 8 and robot.joints[0].type == 'prismatic'
    assert abs(abs(robot.tool.rpy[1]) - math.pi / 2) < 1e-10
    assert_same_kinematics(text, robot, 'base_footprint', 'wrist_ft_tool_link', 1e-12)


@pytest.mark.parametrize('pitch', [math.pi / 2, -math.pi / 2, 1.57079632679,
                                   -1.5707963267, math.pi / 2 - 1e-7, 0.4])
def test_rpy_is_exact_at_and_near_gimbal_lock(pitch):
    from scrpe_ros.model.description import frame_matrix
    rng = np.random.default_rng(5)
    for roll, yaw in rng.uniform(-math.pi, math.pi, size=(100, 2)):
        R = _rpy(roll, pitch, yaw)
        back = frame_matrix([0, 0, 0], rpy_from_rotation(R))[:3, :3]
        assert np.abs(back - R).max() < 1e-14


def test_link_names_with_dashes_and_dots_import_and_load(tmp_path):
    """URDF link names are free text: the frames a robot file names round-trip."""
    text = AWKWARD.replace('"world"', '"my-world"').replace('"tcp"', '"tool.0"')
    robot = import_file(tmp_path, text, 'my-world', 'tool.0')
    assert (robot.base_frame, robot.tool_frame) == ('my-world', 'tool.0')
    assert_same_kinematics(text, robot, 'my-world', 'tool.0')


def test_a_urdf_file_that_cannot_be_read_is_named_as_a_robot_file_is(tmp_path):
    # One bounded read (scrpe_ros.files.read_bounded) for robot files and URDFs alike.
    from scrpe_ros.model.yaml_files import MAX_FILE_BYTES
    from scrpe_ros.urdf.urdf_import import read_urdf_source, UrdfError
    big = tmp_path / 'big.urdf'
    big.write_bytes(b'<robot name="r"/>' + b' ' * MAX_FILE_BYTES)
    cases = [(tmp_path / 'none.urdf', 'no such URDF'), (tmp_path, 'is a directory, not a URDF'),
             (big, 'larger than 1 MB, not a URDF')]
    for path, reason in cases:
        with pytest.raises(UrdfError) as raised:
            read_urdf_source(str(path))
        assert str(raised.value) == f'{path}: {reason}'
    big.write_bytes(b'<robot name="r"/>' + b' ' * (MAX_FILE_BYTES - 17))
    assert read_urdf_source(str(big)).text.startswith('<robot name="r"/>')
