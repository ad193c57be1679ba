# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's parameter table, written once: every setting's name, type, default, text and range.

No rclpy here. :mod:`scrpe_ros.ros.settings` declares the node's parameters from
:data:`SETTINGS`; the same rows make ``scrpe_node --help`` (:func:`help_text`), the
example params file ``config/scrpe_node.yaml`` (:func:`params_file`) and the parameter
table of ``docs/node.md`` (:func:`markdown_table`). ``test/ros/test_parameter_table.py``
fails when a file drifts from the table; ``python -m scrpe_ros.ros.parameter_table
--write`` rewrites both files from it.

A description is written once, in Markdown: the docs show it as it is, the parameter
descriptors and ``--help`` without the backticks.
"""

import argparse
from dataclasses import dataclass
import math
import os
import sys
import textwrap
from typing import Optional, Tuple

from ..correction.pose_corrector import DEFAULT_MAX_JOINT_AGE
from ..model.error_layout import MAX_ERROR_ANGLE, MAX_ERROR_LENGTH
from ..model.gravity import BOUND_SAMPLES

NODE_NAME = 'scrpe_node'


@dataclass(frozen=True)
class Setting:
    """
    One row of the node's parameter table.

    ``kind`` is ``string``, ``int``, ``double`` or ``bool`` (a declared parameter), or
    the type text of a row the node declares elsewhere (``double[N]``: the error
    parameters, declared with the robot; ``''``: rclpy's QoS overrides). ``bounds`` are
    the descriptor's range (low, high), inclusive. ``example`` is the value the example
    params file gives (None: the default; rows with ``in_params_file`` False are left
    out of it). ``default_text`` replaces the default in the docs and ``--help``.

    ``live`` rows are settable at run time (``ros2 param set``): validated as at
    start-up (:func:`scrpe_ros.ros.parameters.check_live_settings`) and applied at once.
    The others are read-only, and ``fixed`` says why (their descriptor's
    ``additional_constraints``, the docs, the refusal of a set).
    """

    name: str
    kind: str
    default: object
    description: str
    bounds: Optional[Tuple[float, float]] = None
    live: bool = False
    fixed: str = ''
    in_params_file: bool = True
    example: object = None
    default_text: str = ''

    @property
    def read_only(self) -> bool:
        """Tell whether the parameter is read-only (not :attr:`live`)."""
        return not self.live

    def constraint(self) -> str:
        """Return what a read-only row's descriptor says of it (``fixed at start-up: ...``)."""
        return f'fixed at start-up: {self.fixed}' if self.read_only else ''

    def run_time_markdown(self) -> str:
        """Return what the docs say of a change at run time."""
        return 'settable' if self.live else f'read-only: {self.fixed}'

    @property
    def declared(self) -> bool:
        """Tell whether the node declares it from this row (:mod:`scrpe_ros.ros.settings`)."""
        return self.kind in ('string', 'int', 'double', 'bool')

    def plain_description(self) -> str:
        """Return the description without Markdown (for descriptors and ``--help``)."""
        return self.description.replace('`', '')

    def default_markdown(self) -> str:
        """Return the default as the docs show it."""
        if self.default_text:
            return self.default_text
        return f'`{yaml_value(self.default)}`' if self.kind == 'string' \
            else yaml_value(self.default)


def yaml_value(value) -> str:
    """Return a value as YAML writes it (``''``, ``false``, ``2``, ``0.5``)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value) if value == '' else value
    return repr(value)


#: Every parameter of scrpe_node, in the order of the docs and the params file.
SETTINGS = (
    Setting('robot', 'string', '', 'robot YAML path, or a shipped name (`puma600`) found in '
            '`share/scrpe_ros/config/robots` (installed) or `config/robots` (checkout)',
            example='puma600', fixed='the model is derived for it'),
    Setting('robot_description', 'string', '', 'URDF text instead of `robot` (not both); '
            'with neither, the URDF comes on `/robot_description`', in_params_file=False,
            fixed='the model is derived for it (a new URDF comes on `robot_description`)'),
    Setting('base_link', 'string', '', "base link of the URDF's chain; empty: the URDF's "
            'root link', in_params_file=False,
            fixed='the chain and its model are made from it'),
    Setting('tip_link', 'string', '', "tip link of the URDF's chain; empty: the single leaf "
            'below `base_link` (else an error naming the leaves)', in_params_file=False,
            fixed='the chain and its model are made from it'),
    Setting('errors_file', 'string', '', 'error-parameter YAML (robot file units); seeds '
            "`errors.*`; empty: the robot file's `errors:`, else zero; a file made for "
            'another robot (its `fingerprint:`) stops start-up; its load term '
            '(`gravity_load:`) seeds `errors.gravity_load`', example='puma600',
            fixed='read once (and written by `persist_errors`); the errors and the load '
            'term change through `errors.*`'),
    Setting('order', 'int', 2, 'model order, 1 (Eq. 15) or 2 (Eq. 15 + 16)', bounds=(1, 2),
            fixed='the model is derived for it'),
    Setting('cache_dir', 'string', '', 'model cache directory; empty: the default',
            fixed='the model is loaded from it'),
    Setting('base_frame', 'string', '', "`frame_id` of every output; empty: the robot's "
            "base frame (the robot file's `frames.base`, the URDF's base link), else "
            '`base_link`', fixed='the outputs are encoded with it'),
    Setting('max_joint_age', 'double', DEFAULT_MAX_JOINT_AGE, 'joint states merge by name '
            '(several publishers, e.g. an arm and a gripper); a merged state with a joint '
            'value older than this (s, header stamps) is stale: no pose, counted in '
            '`/diagnostics`', bounds=(1e-6, 3600.0), live=True),
    Setting('joint_prefix', 'string', '', "prepended to the robot file's joint names when "
            'matching joint states',
            fixed='the joint states are matched by it from the first one on'),
    Setting('qos_depth', 'int', 10, 'depth of the best-effort (sensor data) `joint_states` '
            'subscription', bounds=(1, 1000),
            fixed='the subscription is created with it'),
    Setting('max_error_length', 'double', MAX_ERROR_LENGTH, 'small-error bound on '
            "`errors.d`, `errors.a` and the frames' x, y, z (m)", bounds=(0.0, 1.0),
            fixed='the errors were checked against it'),
    Setting('max_error_angle', 'double', MAX_ERROR_ANGLE, 'small-error bound on '
            "`errors.theta`, `errors.alpha`, `errors.beta` and the frames' rx, ry, rz "
            '(rad)', bounds=(0.0, math.pi),
            fixed='the errors were checked against it'),
    Setting('persist_errors', 'bool', False, 'write accepted updates back to `errors_file` '
            '(atomically, robot file units, with `robot:` and `fingerprint:`, beside the '
            'joint-state stream: the newest update is written last); an `errors_file` whose '
            'directory cannot be written stops start-up, and an update while it cannot be '
            'is refused (`...: errors could not be persisted (persist_errors)`)',
            fixed="the errors file's directory is checked for it"),
    Setting('status_period', 'double', 1.0, 'seconds (steady time) between status lines and '
            '`/diagnostics` messages; under `use_sim_time` with nothing on `/clock` they go '
            'on, with a warning every 5 s: `waiting for /clock`', bounds=(0.01, 3600.0),
            live=True),
    Setting('warn_position_error', 'double', 0.005, '`/diagnostics` warns when a position '
            'error is over this (m)', bounds=(0.0, 1.0), live=True),
    Setting('warn_orientation_error', 'double', 0.01, '`/diagnostics` warns when an '
            'orientation error is over this (rad)', bounds=(0.0, math.pi), live=True),
    Setting('stale_timeout', 'double', 1.0, '`/diagnostics` warns when no usable joint '
            'state came for this long (s)', bounds=(0.0, 3600.0), live=True),
    Setting('marker_rate', 'double', 10.0, 'most `~/markers` messages per second (Hz); 0: '
            'no markers', bounds=(0.0, 1000.0), live=True),
    Setting('marker_scale', 'double', 100.0, 'length of the `~/markers` error arrow per '
            'metre of position error (1 mm shows as 10 cm)', bounds=(0.0, 1e6), live=True),
    Setting('diagnostic_updater.use_fqn', 'bool', False, 'name the `/diagnostics` status '
            "with the node's fully qualified name (`/arm/scrpe_node: pose correction`), as "
            'diagnostic_updater does, so that nodes in two namespaces report apart',
            in_params_file=False, fixed='aggregators know the status by its name'),
    Setting('qos_overrides./joint_states.subscription.{depth,history,reliability,durability}',
            '', None, "the input's QoS, as robot_state_publisher takes it (rclpy's "
            'QoSOverridingOptions; the topic is the resolved one, `/ns/joint_states` in a '
            'namespace); a depth from 1 to 1000000; an override of another topic or policy is '
            'ignored with a warning naming it', in_params_file=False,
            fixed='the subscription is created with it',
            default_text='`qos_depth`, keep last, best effort, volatile'),
    Setting('qos_overrides./scrpe_node/<output>.publisher.{depth,history,reliability,'
            'durability}', '', None, "each pose output's QoS (`<output>`: `corrected_pose`, "
            '`nominal_pose`, `pose_error`, `error_magnitude`)', in_params_file=False,
            fixed='the publishers are created with it',
            default_text='10, keep last, reliable, volatile'),
    Setting('errors.theta, errors.d, errors.a, errors.alpha, errors.beta', 'double[N]', None,
            'the current error parameters (SI), settable at run time', live=True,
            in_params_file=False, default_text='from `errors_file`'),
    Setting('errors.base, errors.tool', 'double[6]', None, "the base's and the tool's errors "
            'x, y, z (m), rx, ry, rz (rad), as in the errors files; bounded by '
            '`max_error_length` / `max_error_angle`', live=True, in_params_file=False,
            default_text='from `errors_file` (`base_error:`, `tool_error:`), else zero'),
    Setting('errors.gravity_load', 'double[N]', None, 'the load term: k per joint, base to '
            "tip (rad/N m; m/N for a prismatic joint), 0: none; joint i's `errors.theta` "
            '(`errors.d`) value gains k_i times its gravity torque at each state (the '
            "robot's `inertial:`, `payload:`, `gravity:`), in the corrected poses and the "
            'compensation; k other than 0 needs the masses, and k_i times the largest '
            f'absolute torque over {BOUND_SAMPLES} configurations in the joint ranges must be '
            'within `max_error_angle` (`max_error_length`); set with the other `errors.*` in '
            'one update (`scrpe update-errors`)', live=True, in_params_file=False,
            default_text='from `errors_file` (`gravity_load:`), else zero'),
)
#: The rows the node declares from the table, by name.
DECLARED = {setting.name: setting for setting in SETTINGS if setting.declared}
#: The declared rows settable at run time (``ros2 param set``), by name.
LIVE = {name: setting for name, setting in DECLARED.items() if setting.live}
#: The double parameters, which integer values (``-p rate:=50``) may set.
DOUBLE_SETTINGS = tuple(name for name, setting in DECLARED.items()
                        if setting.kind == 'double')

HELP_INTRO = f"""
usage: {NODE_NAME} --ros-args [-p robot:=ROBOT] [-p NAME:=VALUE ...] [--params-file FILE]

Joint states in (joint_states), corrected end-effector poses out (~/corrected_pose,
~/nominal_pose, ~/pose_error, ~/error_magnitude); ~/joint_command in,
~/compensated_joint_command out; service ~/update_error_parameters; health on
/diagnostics, RViz markers on ~/markers, its robot (a robot file) on ~/robot. The
pose outputs and the markers are written only while they have subscribers.

parameters (ROS units, m and rad):
"""
#: Columns of ``--help``: the name, then the text from this column on.
HELP_INDENT = 24
HELP_WIDTH = 88


def help_text() -> str:
    """``scrpe_node --help``: the usage and one entry per row of the table."""
    lines = [HELP_INTRO.strip('\n')]
    indent = ' ' * HELP_INDENT
    for setting in SETTINGS:
        default = setting.default_text.replace('`', '') or yaml_value(setting.default)
        live = ', settable at run time' if setting.live else ''
        text = f'{setting.plain_description()} (default {default}{live})'
        head = f'  {setting.name}'
        if len(head) + 2 > HELP_INDENT:
            lines.append(head)
            first = indent
        else:
            first = head.ljust(HELP_INDENT)
        lines.extend(textwrap.wrap(text, HELP_WIDTH, initial_indent=first,
                                   subsequent_indent=indent, break_on_hyphens=False))
    return '\n'.join(lines) + '\n'


def markdown_table() -> str:
    """Return the parameter table of ``docs/node.md``."""
    lines = ['| parameter | type | default | meaning | at run time |',
             '|---|---|---|---|---|']
    for setting in SETTINGS:
        names = ', '.join(f'`{name}`' for name in setting.name.split(', '))
        lines.append(f'| {names} | {setting.kind} | {setting.default_markdown()} | '
                     f'{setting.description} | {setting.run_time_markdown()} |')
    return '\n'.join(lines) + '\n'


PARAMS_FILE_HEADER = """\
# Example parameters for scrpe_node (ROS units: metres, radians), made from the node's
# parameter table (scrpe_ros/ros/parameter_table.py: python -m scrpe_ros.ros.parameter_table
# --write); docs/node.md lists every parameter. Keyed /** (every node), so that a
# renamed or namespaced node reads it too.
#   scrpe_node --ros-args --params-file config/scrpe_node.yaml
#   ros2 launch scrpe_ros scrpe.launch.py
"""
PARAMS_FILE_FOOTER = """\
    # The current error parameters (SI, one value per joint) are the parameters
    # errors.theta, errors.d, errors.a, errors.alpha, errors.beta (and errors.base,
    # errors.tool: x, y, z, rx, ry, rz; errors.gravity_load: the load term, k per
    # joint); set here they override errors_file, e.g.
    # errors.theta: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
"""


def params_file() -> str:
    """``config/scrpe_node.yaml``: each row's description as a comment, then its value."""
    lines = [PARAMS_FILE_HEADER.rstrip('\n'), '/**:', '  ros__parameters:']
    for setting in SETTINGS:
        if not setting.in_params_file:
            continue
        live = '; settable at run time (ros2 param set)' if setting.live else ''
        lines.extend(textwrap.wrap(setting.plain_description() + live, HELP_WIDTH,
                                   initial_indent='    # ', subsequent_indent='    # ',
                                   break_on_hyphens=False))
        value = setting.default if setting.example is None else setting.example
        lines.append(f'    {setting.name}: {yaml_value(value)}')
    return '\n'.join(lines) + '\n' + PARAMS_FILE_FOOTER


#: The lines of docs/node.md between which :func:`markdown_table` stands.
TABLE_START = '<!-- parameter table: made by python -m scrpe_ros.ros.parameter_table -->'
TABLE_END = '<!-- end of the parameter table -->'


def docs_with_table(text: str) -> str:
    """Return ``text`` (docs/node.md) with its parameter table replaced by the table's."""
    start = text.index(TABLE_START) + len(TABLE_START)
    end = text.index(TABLE_END)
    return text[:start] + '\n' + markdown_table() + text[end:]


def main(argv=None) -> int:
    """Print the table's outputs, or (``--write``) rewrite the files made from it."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument('--write', metavar='ROOT', nargs='?', const='.',
                        help='rewrite ROOT/config/scrpe_node.yaml and the table in '
                             'ROOT/docs/node.md')
    args = parser.parse_args(argv)
    if args.write is None:
        print(markdown_table() + '\n' + params_file() + '\n' + help_text(), end='')
        return 0
    docs = os.path.join(args.write, 'docs', 'node.md')
    with open(docs, encoding='utf-8') as stream:
        text = docs_with_table(stream.read())
    for path, content in ((docs, text),
                          (os.path.join(args.write, 'config', 'scrpe_node.yaml'),
                           params_file())):
        temporary = path + '.tmp'
        with open(temporary, 'w', encoding='utf-8') as stream:
            stream.write(content)
        os.replace(temporary, path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
