# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""scrpe export-urdf against Pinocchio's URDF parser and forward kinematics."""

import os
import re
import xml.etree.ElementTree as ElementTree

from conftest import ROOT
import numpy as np
import pinocchio
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.errors_file import errors_file_data, load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms
from scrpe_ros.urdf.urdf_import import parse_urdf, robot_from_urdf
from test_urdf import AWKWARD, PARALLEL
import yaml

UR5E = os.path.join(ROOT, 'config', 'urdf', 'ur5e.urdf')
TIAGO = os.path.join(ROOT, 'test', 'data', 'tiago', 'tiago_arm_chain.urdf')

#: What a full URDF has beside the chain: meshes, collisions, inertias, a branch off
#: the chain, ros2_control, gazebo and transmission tags, comments (one not ASCII).
EXTRAS = """  <!-- beside the chain: kept as they are (déjà vu) -->
  <link name="head_1_link">
    <visual><origin xyz="0.01 0 0.02" rpy="0 0 1.5"/>
      <geometry><mesh filename="package://tiago_description/meshes/head/head_1.stl"/></geometry>
    </visual>
  </link>
  <joint name="head_1_joint" type="revolute">
    <origin rpy="0 0 0" xyz="0.182 0 0"/>
    <parent link="torso_lift_link"/>
    <child link="head_1_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="5.197" lower="-1.309" upper="1.309" velocity="3.0"/>
  </joint>
  <ros2_control name="tiago_arm" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="arm_1_joint"><command_interface name="position"/>
      <state_interface name="position"/></joint>
  </ros2_control>
  <transmission name="arm_1_trans"><type>transmission_interface/SimpleTransmission</type>
    <joint name="arm_1_joint"><hardwareInterface>PositionJointInterface</hardwareInterface>
    </joint>
  </transmission>
  <gazebo reference="arm_3_link"><material>Gazebo/DarkGrey</material></gazebo>
"""
ARM_3_LINK = """<link name="arm_3_link">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0071 0.0017 -0.0770"/>
      <mass value="2.0"/>
      <inertia ixx="0.0086" ixy="0.0" ixz="0.0" iyy="0.0087" iyz="0.0" izz="0.0017"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="package://tiago_description/meshes/arm/arm_3.stl"/></geometry>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 -0.1"/>
      <geometry><cylinder length="0.2" radius="0.05"/></geometry>
    </collision>
  </link>"""


def full_tiago():
    with open(TIAGO, encoding='utf-8') as stream:
        text = stream.read()
    return text.replace('<link name="arm_3_link" />', ARM_3_LINK).replace(
        '</robot>', EXTRAS + '</robot>')


# Chains: (name, URDF text, base, tip).
CHAINS = {
    'ur5e': (UR5E, 'base_link', 'tool0'),
    'tiago': (TIAGO, 'base_footprint', 'wrist_ft_tool_link'),
    'awkward': (None, 'world', 'tcp'),
    'parallel': (None, 'base', 'tip'),
}


def chain_text(name):
    if name == 'tiago':
        return full_tiago()
    if name == 'awkward':
        return AWKWARD
    if name == 'parallel':
        # urdfdom wants limits on revolute joints; unlimited ones are continuous.
        return PARALLEL.replace('"revolute"', '"continuous"')
    with open(CHAINS[name][0], encoding='utf-8') as stream:
        return stream.read()


class PinocchioChain:
    """Poses of the links of a URDF by Pinocchio (urdfdom's parser, its own FK)."""

    def __init__(self, text):
        self.model = pinocchio.buildModelFromXML(text)
        self.data = self.model.createData()

    def poses(self, values, links):
        """Return each link's 4x4 in the root, at joint values by name (others at 0)."""
        q = pinocchio.neutral(self.model)
        for index in range(1, self.model.njoints):
            joint = self.model.joints[index]
            value = values.get(self.model.names[index], 0.0)
            if joint.nq == 2:  # continuous: (cos, sin)
                q[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                q[joint.idx_q] = value
        pinocchio.framesForwardKinematics(self.model, self.data, q)
        return {link: self.data.oMf[self.model.getFrameId(link, pinocchio.BODY)].homogeneous
                for link in links}

    def pose(self, values, base, tip):
        poses = self.poses(values, [base, tip])
        return np.linalg.inv(poses[base]) @ poses[tip]


def run_cli(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def write_errors(path, robot, errors):
    """Write an errors file; return the errors as the package reads them back (SI)."""
    path.write_text(yaml.safe_dump(errors_file_data(robot, errors), sort_keys=False))
    return load_errors(str(path), robot)


def random_errors(robot, seed, size=1e-3):
    """Link, base and tool errors of mm / mrad size."""
    return np.random.default_rng(seed).normal(0.0, size, robot.error_count)


def export(tmp_path, capsys, name, errors_of, output='calibrated.urdf', extra=()):
    """Run export-urdf on chain ``name``; return (robot, SI errors, text in, text out)."""
    _, base, tip = CHAINS[name]
    text = chain_text(name)
    source = tmp_path / f'{name}.urdf'
    source.write_text(text, encoding='utf-8')
    robot = robot_from_urdf(parse_urdf(text, str(source)), base, tip)
    errors = write_errors(tmp_path / 'errors.yaml', robot, errors_of(robot))
    status, out, err = run_cli(['export-urdf', str(source), '--base', base, '--tip', tip,
                                '--errors', str(tmp_path / 'errors.yaml'), '--output',
                                str(tmp_path / output), *extra], capsys)
    assert (status, err) == (0, ''), err
    assert out.startswith(f'{tmp_path / output}: ')
    return robot, errors, text, (tmp_path / output).read_text(encoding='utf-8')


@pytest.mark.parametrize('name', ['ur5e', 'tiago', 'awkward', 'parallel'])
def test_calibrated_urdf_equals_the_exact_corrected_kinematics(tmp_path, capsys, name):
    """Tip pose by Pinocchio on the written URDF == exact_pose with the errors, 1e-9."""
    robot, errors, text, calibrated = export(tmp_path, capsys, name,
                                             lambda r: random_errors(r, 7))
    _, base, tip = CHAINS[name]
    original, written = PinocchioChain(text), PinocchioChain(calibrated)
    effect = 0.0
    for q in robot.sample_configurations(25, seed=3):
        values = dict(zip(robot.joint_names, q))
        expected = exact_pose(robot, q, errors)
        assert np.abs(written.pose(values, base, tip) - expected).max() < 1e-9
        effect = max(effect, np.abs(original.pose(values, base, tip) - expected).max())
    # The errors matter: the original URDF is off by millimetres.
    assert effect > 1e-3


@pytest.mark.parametrize('name', ['ur5e', 'tiago'])
def test_zero_errors_leave_every_link_where_it_was(tmp_path, capsys, name):
    robot, _, text, calibrated = export(tmp_path, capsys, name,
                                        lambda r: np.zeros(r.error_count))
    assert calibrated == text
    links = [link.get('name') for link in ElementTree.fromstring(text).findall('link')]
    original, written = PinocchioChain(text), PinocchioChain(calibrated)
    for q in robot.sample_configurations(5, seed=4):
        values = dict(zip(robot.joint_names, q))
        before, after = original.poses(values, links), written.poses(values, links)
        for link in links:
            assert np.abs(before[link] - after[link]).max() < 1e-12


def origin_tags(text):
    return re.findall(r'<origin\b[^>]*>', text)


def joints_by_name(text):
    return {j.get('name'): j for j in ElementTree.fromstring(text).findall('joint')}


def test_only_the_chain_origins_change_and_links_keep_their_place(tmp_path, capsys):
    robot, errors, text, calibrated = export(tmp_path, capsys, 'tiago',
                                             lambda r: random_errors(r, 8))
    # The base error goes into the first joint, link i's errors into movable joint
    # i + 1, the last link's and the tool's into the last fixed joint before the tip.
    changed = {name for name, joint in joints_by_name(calibrated).items()
               if ElementTree.tostring(joint) != ElementTree.tostring(joints_by_name(text)[name])}
    assert changed == {'base_footprint_joint', 'wrist_tool_joint'} | {
        f'arm_{i}_joint' for i in range(1, 8)}
    # Everything but those origins, byte for byte: comments, links, inertias, meshes,
    # the branch, ros2_control, transmission and gazebo tags.
    assert re.split(r'<origin\b[^>]*>', text) == re.split(r'<origin\b[^>]*>', calibrated)
    kept = [old == new for old, new in zip(origin_tags(text), origin_tags(calibrated))]
    assert kept.count(False) == len(changed)

    def rest(document):
        parser = ElementTree.XMLParser(target=ElementTree.TreeBuilder(insert_comments=True))
        root = ElementTree.fromstring(document, parser=parser)
        for joint in root.findall('joint'):
            if joint.get('name') in changed:
                joint.remove(joint.find('origin'))
        return ElementTree.canonicalize(ElementTree.tostring(root), with_comments=True)
    assert rest(text) == rest(calibrated)
    assert 'déjà vu' in calibrated
    # Each link rides on the calibrated chain: a link of the first group (base_link)
    # moves by the base error alone, the branch (head) with its parent torso link.
    original, written = PinocchioChain(text), PinocchioChain(calibrated)
    links, base_error, _ = robot.split_errors(errors)
    for q in robot.sample_configurations(5, seed=5):
        values = dict(zip(robot.joint_names, q), head_1_joint=0.3)
        before = original.poses(values, ['base_link', 'torso_lift_link', 'head_1_link'])
        after = written.poses(values, ['base_link', 'torso_lift_link', 'head_1_link'])
        base = robot.base_matrix()
        moved = base @ frame_transforms(base_error) @ np.linalg.inv(base) @ before['base_link']
        assert np.abs(after['base_link'] - moved).max() < 1e-12
        relative = [np.linalg.inv(p['torso_lift_link']) @ p['head_1_link']
                    for p in (before, after)]
        assert np.abs(relative[0] - relative[1]).max() < 1e-12


def export_bytes(tmp_path, capsys, data, seed=24):
    """Export the full TIAGo chain from a file of ``data``; return (errors, bytes written)."""
    _, base, tip = CHAINS['tiago']
    source = tmp_path / 'in.urdf'
    source.write_bytes(data)
    robot = robot_from_urdf(parse_urdf(full_tiago(), str(source)), base, tip)
    errors = write_errors(tmp_path / 'errors.yaml', robot, random_errors(robot, seed))
    status, out, err = run_cli(['export-urdf', str(source), '--base', base, '--tip', tip,
                                '--errors', str(tmp_path / 'errors.yaml'), '--output',
                                str(tmp_path / 'out.urdf')], capsys)
    assert (status, err) == (0, ''), err
    return robot, errors, (tmp_path / 'out.urdf').read_bytes()


def assert_only_origins_changed(data, written, newline, codec='utf-8', changed=9):
    """Check that the lines split at ``newline`` are the same but the changed origins."""
    before, after = (d.decode(codec).split(newline) for d in (data, written))
    assert len(before) == len(after)
    differ = [(old, new) for old, new in zip(before, after) if old != new]
    assert len(differ) == changed
    assert all(old.strip().startswith('<origin ') and new.strip().startswith('<origin ')
               for old, new in differ)


@pytest.mark.parametrize('newline', [b'\r\n', b'\r'])
def test_the_line_ending_style_is_kept(tmp_path, capsys, newline):
    """CRLF and CR files come back with their line endings: only the origin lines change."""
    data = full_tiago().encode('utf-8').replace(b'\n', newline)
    robot, errors, written = export_bytes(tmp_path, capsys, data)
    assert written.count(newline) == data.count(newline)
    if newline == b'\r\n':
        assert written.count(b'\n') == written.count(b'\r\n')
    else:
        assert b'\n' not in written
    assert_only_origins_changed(data, written, newline.decode())
    chain = PinocchioChain(written.decode('utf-8'))
    for q in robot.sample_configurations(10, seed=25):
        pose = chain.pose(dict(zip(robot.joint_names, q)), *CHAINS['tiago'][1:])
        assert np.abs(pose - exact_pose(robot, q, errors)).max() < 1e-9


@pytest.mark.parametrize('declaration,codec', [
    ('<?xml version="1.0" encoding="ISO-8859-1"?>', 'latin-1'),
    ("<?xml version='1.0' encoding='windows-1252' standalone='yes'?>", 'cp1252'),
    ('<?xml version="1.0" encoding="UTF-16"?>', 'utf-16'),
    ('<?xml version="1.0" encoding="utf-8"?>', 'utf-8-sig'),
])
def test_a_urdf_in_its_declared_encoding_is_read_and_written_back_in_it(
        tmp_path, capsys, declaration, codec):
    """A Latin-1 URDF (déjà vu as bytes 0xe9 0xe0) imports and exports, in Latin-1."""
    text = full_tiago().replace('<?xml version="1.0"?>', declaration)
    assert declaration in text and 'déjà vu' in text
    data = text.encode(codec)
    (tmp_path / 'in.urdf').write_bytes(data)
    status, out, err = run_cli(['import-urdf', str(tmp_path / 'in.urdf'), '--base',
                                'base_footprint', '--tip', 'wrist_ft_tool_link', '--output',
                                str(tmp_path / 'r.yaml')], capsys)
    assert (status, err) == (0, ''), err
    assert load_robot(str(tmp_path / 'r.yaml')).dof == 8  # the torso and the arm
    robot, errors, written = export_bytes(tmp_path, capsys, data)
    assert written.startswith(data[:len(declaration)])  # the mark and the declaration
    assert written.decode(codec).count('déjà vu') == 1
    assert_only_origins_changed(data, written, '\n', codec)
    chain = PinocchioChain(written.decode(codec).replace(declaration, ''))
    for q in robot.sample_configurations(10, seed=26):
        pose = chain.pose(dict(zip(robot.joint_names, q)), *CHAINS['tiago'][1:])
        assert np.abs(pose - exact_pose(robot, q, errors)).max() < 1e-9


@pytest.mark.parametrize('data,message', [
    (b'<?xml version="1.0"?>\n<robot name="r">\xe9</robot>\n',
     'not UTF-8 text (line 2: byte 0xe9); a URDF in another encoding says so in its XML '
     'declaration'),
    (b'<?xml version="1.0" encoding="klingon"?>\n<robot name="r"/>\n',
     "unknown encoding 'klingon' in the XML declaration"),
])
def test_undecodable_urdfs_get_one_line(tmp_path, capsys, data, message):
    (tmp_path / 'in.urdf').write_bytes(data)
    status, out, err = run_cli(['import-urdf', str(tmp_path / 'in.urdf'), '--base', 'r',
                                '--output', str(tmp_path / 'r.yaml')], capsys)
    assert (status, out) == (2, '')
    assert err == f'scrpe import-urdf: error: {tmp_path / "in.urdf"}: {message}\n'


def numbers(element, name):
    return [float(v) for v in element.get(name).split()]


def rpy_matrix(xyz, rpy):
    """Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll), written out here."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    T = np.eye(4)
    T[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]]
    T[:3, 3] = xyz
    return T


def test_yaml_format_holds_the_same_origins(tmp_path, capsys):
    def errors_of(robot):
        return random_errors(robot, 9)
    _, _, _, calibrated = export(tmp_path, capsys, 'tiago', errors_of)
    _, _, _, written = export(tmp_path, capsys, 'tiago', errors_of, output='kinematics.yaml',
                              extra=['--format', 'yaml'])
    assert written.startswith('# joint origins of base_footprint -> wrist_ft_tool_link of ')
    data = yaml.safe_load(written)
    assert list(data) == ['kinematics']
    entries = data['kinematics']
    chain = ['base_footprint_joint', 'torso_fixed_joint', 'torso_lift_joint'] + [
        f'arm_{i}_joint' for i in range(1, 8)] + [
        'arm_tool_joint', 'wrist_ft_joint', 'wrist_tool_joint']
    assert list(entries) == chain
    joints = joints_by_name(calibrated)
    for name, entry in entries.items():
        assert list(entry) == ['x', 'y', 'z', 'roll', 'pitch', 'yaw']
        origin = joints[name].find('origin')
        xyz, rpy = numbers(origin, 'xyz'), numbers(origin, 'rpy')
        from_yaml = rpy_matrix([entry['x'], entry['y'], entry['z']],
                               [entry['roll'], entry['pitch'], entry['yaw']])
        assert np.abs(from_yaml - rpy_matrix(xyz, rpy)).max() < 1e-15


def test_a_joint_without_origin_gets_one(tmp_path, capsys):
    text = ('<?xml version="1.0"?>\n<robot name="bare">\n  <link name="a"/>\n'
            '  <link name="b"/>\n  <link name="c"/>\n'
            '  <joint name="j1" type="continuous">\n    <parent link="a"/>\n'
            '    <child link="b"/>\n    <axis xyz="0 0 1"/>\n  </joint>\n'
            '  <joint name="j2" type="prismatic">\n    <parent link="b"/>\n'
            '    <child link="c"/>\n    <origin xyz="0.3 0 0"/>\n'
            '    <axis xyz="0 1 0"/>\n    <limit lower="0" upper="0.4" effort="1" velocity="1"/>\n'
            '  </joint>\n'
            "  <joint name='t' type='fixed'><parent link='c'/><child link='tip'/>"
            "<origin rpy='0 0.5 0'></origin></joint>\n  <link name='tip'/>\n</robot>\n")
    path = tmp_path / 'bare.urdf'
    path.write_text(text)
    robot = robot_from_urdf(parse_urdf(text, 'bare'), 'a', 'tip')
    errors = write_errors(tmp_path / 'e.yaml', robot, random_errors(robot, 10))
    assert main(['export-urdf', str(path), '--base', 'a', '--tip', 'tip', '--errors',
                 str(tmp_path / 'e.yaml'), '--output', str(tmp_path / 'out.urdf')]) == 0
    calibrated = (tmp_path / 'out.urdf').read_text()
    assert '    <child link="b"/>' in calibrated.split('<joint name="j1"')[1].split('</joint>')[0]
    lines = calibrated.splitlines()
    assert lines[6].startswith('    <origin xyz="') and lines[7] == '    <parent link="a"/>'
    assert "<origin rpy='" in calibrated and '></origin>' in calibrated
    chain = PinocchioChain(calibrated)
    for q in robot.sample_configurations(20, seed=6):
        pose = chain.pose(dict(zip(robot.joint_names, q)), 'a', 'tip')
        assert np.abs(pose - exact_pose(robot, q, errors)).max() < 1e-9


def test_errors_beyond_the_bound_warn_and_are_still_exact(tmp_path, capsys):
    _, base, tip = CHAINS['ur5e']
    text = chain_text('ur5e')
    robot = robot_from_urdf(parse_urdf(text, UR5E), base, tip)
    big = random_errors(robot, 11)
    big[0] = 0.3  # theta1, rad
    errors = write_errors(tmp_path / 'big.yaml', robot, big)
    status, out, err = run_cli(['export-urdf', UR5E, '--base', base, '--tip', tip, '--errors',
                                str(tmp_path / 'big.yaml'), '--output',
                                str(tmp_path / 'out.urdf')], capsys)
    assert status == 0
    assert err.startswith('scrpe export-urdf: warning: ') and err.count('\n') == 1
    assert 'theta1' in err and 'small-error bound' in err
    chain = PinocchioChain((tmp_path / 'out.urdf').read_text())
    for q in robot.sample_configurations(20, seed=12):
        pose = chain.pose(dict(zip(robot.joint_names, q)), base, tip)
        assert np.abs(pose - exact_pose(robot, q, errors)).max() < 1e-9


@pytest.mark.parametrize('index,name,unit', [
    (0, 'theta1', 'rad'), (6, 'd2', 'm'), (-1, 'tool_rz', 'rad')])
def test_errors_out_of_range_are_refused_naming_the_parameter(tmp_path, capsys, index, name,
                                                              unit):
    """1e300 is not the URDF's fault: one line naming the parameter, no file."""
    _, base, tip = CHAINS['ur5e']
    robot = robot_from_urdf(parse_urdf(chain_text('ur5e'), UR5E), base, tip)
    errors = random_errors(robot, 21)
    errors[index] = -1e300
    write_errors(tmp_path / 'huge.yaml', robot, errors)
    status, out, err = run_cli(['export-urdf', UR5E, '--base', base, '--tip', tip, '--errors',
                                str(tmp_path / 'huge.yaml'), '--output',
                                str(tmp_path / 'out.urdf')], capsys)
    assert (status, out) == (2, '')
    assert err == (f'scrpe export-urdf: error: {tmp_path / "huge.yaml"}: {name} = -1e+300 '
                   f'{unit} is out of range: a calibrated URDF takes errors up to 1000 {unit} '
                   '(float64 cannot hold the joint origins exactly beyond)\n')
    assert not (tmp_path / 'out.urdf').exists()


def test_errors_at_the_range_limit_are_still_exact(tmp_path, capsys):
    """The limit is not too tight: 1000 rad and 1000 m errors export exactly (a warning)."""
    _, base, tip = CHAINS['ur5e']
    robot = robot_from_urdf(parse_urdf(chain_text('ur5e'), UR5E), base, tip)
    big = random_errors(robot, 22)
    big[0], big[6] = 1e3, -1e3  # theta1 (rad), d2 (m)
    errors = write_errors(tmp_path / 'big.yaml', robot, big)
    status, out, err = run_cli(['export-urdf', UR5E, '--base', base, '--tip', tip, '--errors',
                                str(tmp_path / 'big.yaml'), '--output',
                                str(tmp_path / 'out.urdf')], capsys)
    assert status == 0 and err.startswith('scrpe export-urdf: warning: ')
    chain = PinocchioChain((tmp_path / 'out.urdf').read_text())
    for q in robot.sample_configurations(20, seed=23):
        pose = chain.pose(dict(zip(robot.joint_names, q)), base, tip)
        assert np.abs(pose - exact_pose(robot, q, errors)).max() < 1e-9


def test_a_tip_on_a_movable_joint_takes_no_tool_error(tmp_path, capsys):
    """Tip = child of the last movable joint: fine without last-link and tool errors."""
    text = chain_text('ur5e')
    robot = robot_from_urdf(parse_urdf(text, UR5E), 'base_link', 'wrist_3_link')
    errors = random_errors(robot, 13)
    errors[5 * 5:5 * 6] = 0.0
    errors[-6:] = 0.0
    loaded = write_errors(tmp_path / 'e.yaml', robot, errors)
    arguments = ['export-urdf', UR5E, '--base', 'base_link', '--tip', 'wrist_3_link',
                 '--errors', str(tmp_path / 'e.yaml'), '--output', str(tmp_path / 'a.urdf')]
    assert run_cli(arguments, capsys)[0] == 0
    chain = PinocchioChain((tmp_path / 'a.urdf').read_text())
    for q in robot.sample_configurations(20, seed=14):
        pose = chain.pose(dict(zip(robot.joint_names, q)), 'base_link', 'wrist_3_link')
        assert np.abs(pose - exact_pose(robot, q, loaded)).max() < 1e-9
    errors[-1] = 1e-3  # a tool rz
    write_errors(tmp_path / 'e.yaml', robot, errors)
    status, out, err = run_cli(arguments[:-1] + [str(tmp_path / 'b.urdf')], capsys)
    assert status == 2 and err.count('\n') == 1 and not (tmp_path / 'b.urdf').exists()
    assert err == (f"scrpe export-urdf: error: {UR5E}: the tip link 'wrist_3_link' is the "
                   "child of the movable joint 'wrist_3_joint', so the errors of its link "
                   'and the tool error (not zero) have no fixed joint to go into: choose a '
                   'tip link below a fixed joint after it\n')


BAD = [
    (AWKWARD, 'world', 'nowhere', "no link 'nowhere'"),
    (AWKWARD, 'l3', 'l1', "link 'l1' is not below link 'l3'"),
    (AWKWARD.replace('type="fixed"><parent link="world"', 'type="floating"><parent link="world"'),
     'world', 'tcp', "joint 'mount': floating joints cannot be part of the chain"),
    (AWKWARD.replace('type="fixed"><parent link="world"', 'type="planar"><parent link="world"'),
     'world', 'tcp', "joint 'mount': planar joints cannot be part of the chain"),
    (AWKWARD.replace('<axis xyz="0 1 1"/>', '<axis xyz="0 1 1"/><mimic joint="j1"/>'),
     'world', 'tcp', "joint 'j2': a mimic joint cannot be part of the chain"),
]


@pytest.mark.parametrize('text,base,tip,message', BAD)
def test_bad_chains_get_one_line_status_2_and_no_file(tmp_path, capsys, text, base, tip,
                                                      message):
    path = tmp_path / 'bad.urdf'
    path.write_text(text)
    errors = tmp_path / 'e.yaml'
    errors.write_text('errors: []\n')
    status, out, err = run_cli(['export-urdf', str(path), '--base', base, '--tip', tip,
                                '--errors', str(errors), '--output',
                                str(tmp_path / 'out.urdf')], capsys)
    assert status == 2 and out == ''
    assert err.startswith(f'scrpe export-urdf: error: {path}: ') and err.count('\n') == 1
    assert message in err
    assert not (tmp_path / 'out.urdf').exists()


@pytest.mark.parametrize('output,message', [
    ('missing/out.urdf', 'no such directory'),
    ('exists.urdf', 'already exists; not overwriting (--force replaces it)'),
])
def test_unwritable_outputs_are_refused_before_any_work(tmp_path, capsys, output, message):
    (tmp_path / 'exists.urdf').write_text('keep me\n')
    status, out, err = run_cli(['export-urdf', UR5E, '--base', 'base_link', '--tip', 'tool0',
                                '--errors', 'no-such-errors.yaml', '--output',
                                str(tmp_path / output)], capsys)
    assert status == 2 and err.count('\n') == 1 and message in err
    assert (tmp_path / 'exists.urdf').read_text() == 'keep me\n'
    assert sorted(os.listdir(tmp_path)) == ['exists.urdf']


def test_errors_in_mm_with_units_mm(tmp_path, capsys):
    """--units mm reads an errors file written for the chain imported in mm."""
    text = chain_text('ur5e')
    metres = robot_from_urdf(parse_urdf(text, UR5E), 'base_link', 'tool0')
    millimetres = robot_from_urdf(parse_urdf(text, UR5E), 'base_link', 'tool0', 'mm')
    errors = write_errors(tmp_path / 'mm.yaml', millimetres, random_errors(millimetres, 15))
    assert 'length: mm' in (tmp_path / 'mm.yaml').read_text()
    arguments = ['export-urdf', UR5E, '--base', 'base_link', '--tip', 'tool0', '--errors',
                 str(tmp_path / 'mm.yaml'), '--output', str(tmp_path / 'out.urdf')]
    status, _, err = run_cli(arguments, capsys)
    assert status == 2 and "differ from the robot file's (m, rad)" in err
    assert run_cli(arguments + ['--units', 'mm'], capsys)[0] == 0
    chain = PinocchioChain((tmp_path / 'out.urdf').read_text())
    for q in metres.sample_configurations(20, seed=16):
        pose = chain.pose(dict(zip(metres.joint_names, q)), 'base_link', 'tool0')
        assert np.abs(pose - exact_pose(metres, q, errors)).max() < 1e-9


def test_identified_errors_of_an_imported_robot_export_to_its_urdf(tmp_path, capsys):
    """Identify on the imported TIAGo: its errors that export-urdf takes for the URDF."""
    tiago = os.path.join(ROOT, 'test', 'data', 'tiago')
    urdf = os.path.join(tiago, 'tiago_arm_chain.urdf')
    robot_file, errors_file = str(tmp_path / 'tiago.yaml'), str(tmp_path / 'e.yaml')
    chain = ['--base', 'base_footprint', '--tip', 'wrist_ft_tool_link']
    assert main(['import-urdf', urdf, *chain, '--output', robot_file]) == 0
    assert main(['identify', robot_file,
                 os.path.join(tiago, 'qualisys_2021-11-30_static_postures.csv'),
                 '--point-columns', 'x1', 'y1', 'z1', '--estimate-base', '--estimate-tool',
                 '--output', errors_file, '--output-robot', str(tmp_path / 'r.yaml'),
                 '--cache-dir', str(tmp_path)]) == 0
    out = tmp_path / 'calibrated.urdf'
    assert main(['export-urdf', urdf, *chain, '--errors', errors_file, '--output',
                 str(out)]) == 0
    robot = load_robot(robot_file)
    errors = load_errors(errors_file, robot)
    assert np.abs(errors).max() > 1e-3          # the identified errors are not nothing
    written = PinocchioChain(out.read_text())
    for q in robot.sample_configurations(10, seed=4):
        expected = exact_pose(robot, q, errors)
        assert np.abs(written.pose(dict(zip(robot.joint_names, q)), 'base_footprint',
                                   'wrist_ft_tool_link') - expected).max() < 1e-9
    capsys.readouterr()
    # The same errors for another chain of the URDF (the torso left out) are refused.
    status = main(['export-urdf', urdf, '--base', 'torso_lift_link', '--tip',
                   'wrist_ft_tool_link', '--errors', errors_file, '--output',
                   str(tmp_path / 'x.urdf')])
    assert status == 2 and not (tmp_path / 'x.urdf').exists()
    assert "has 8 rows, the robot 'tiago' has 7 joints" in capsys.readouterr().err
