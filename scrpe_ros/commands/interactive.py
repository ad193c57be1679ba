# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe interactive``: SCRPE's menu-driven session on a plain terminal.

Asks for the robot (typed link by link, or a robot file), shows the link table, then
offers the model, order, simplification and output format, prints the result or
writes it to a file, and offers to save the robot file it built. Bad answers are
asked again with the reason; the end of standard input ends the session with a
message and exit status 1.
"""

import os
import sys
from typing import Callable, List, Optional, Sequence, TextIO, Tuple

from .common import parse_number, write_output
from ..model.description import ANGLE_UNITS, LENGTH_UNITS, MAX_JOINTS, RobotDescription
from ..model.robot_file import load_robot, parse_robot
from ..model.yaml_files import write_yaml_atomic
from ..resources import resolve
from ..symbolic.options import default_show, Selection, self_contained, SHOW_CHOICES, \
    SIMPLIFY_LEVELS
from ..symbolic.render import render

#: The error models on offer; the menu is where future models go.
MODELS = ('five-parameter DH model (Hayati beta)',)
#: Output menu: (label, format, form); new entries go last (scripted sessions number them).
OUTPUTS = (('algebra text', 'text', 'expanded'), ('FORTRAN 77', 'fortran', 'expanded'),
           ('C', 'c', 'expanded'), ('Python', 'python', 'expanded'),
           ('LaTeX', 'latex', 'expanded'), ('JSON', 'json', 'expanded'),
           ('algebra text, nested (deltaA_i, 0T_i, iT_N named; dT as Eqs. 15-16 sum '
            'them)', 'text', 'nested'),
           ('LaTeX, nested', 'latex', 'nested'))
MAX_LINKS = MAX_JOINTS


class EndOfInput(Exception):
    """Standard input ended before the session was complete."""


def add_parser(sub) -> None:
    p = sub.add_parser('interactive', help='menu-driven session: type a robot, '
                       'derive its model, print or save it',
                       description="SCRPE's interactive program: asks for the links "
                                   '(or a robot file), the model, order, simplification '
                                   'and output, on a plain terminal.')
    p.set_defaults(run=run)


class Session:
    """Question and answer over two text streams (a terminal, or strings in tests)."""

    def __init__(self, stdin: TextIO, stdout: TextIO):
        self.stdin = stdin
        self.stdout = stdout

    def say(self, text: str = '') -> None:
        self.stdout.write(text + '\n')

    def ask(self, prompt: str, parse: Callable[[str], object], default: Optional[str] = None):
        """Ask until ``parse`` accepts the answer; it raises ValueError with the reason."""
        shown = f'{prompt} [{default}]: ' if default else f'{prompt}: '
        while True:
            self.stdout.write(shown)
            self.stdout.flush()
            line = self.stdin.readline()
            if not line:
                raise EndOfInput()
            answer = line.strip()
            if not answer and default is not None:
                answer = default
            try:
                return parse(answer)
            except ValueError as exc:
                self.say(f'  {exc}; please answer again')

    def menu(self, title: str, items: Sequence[str], default: int = 1) -> int:
        """Offer a numbered menu; return the 0-based index chosen."""
        self.say(title)
        for i, item in enumerate(items, start=1):
            self.say(f'  {i}. {item}')
        return self.ask('Choice', lambda a: _choice(a, len(items)), str(default)) - 1


def _choice(answer: str, count: int) -> int:
    if not answer.isdigit():
        raise ValueError(f'{answer!r} is not a number from 1 to {count}')
    value = int(answer)
    if not 1 <= value <= count:
        raise ValueError(f'{value} is not a number from 1 to {count}')
    return value


def _one_of(choices: Sequence[str], what: str):
    def parse(answer: str) -> str:
        if answer not in choices:
            raise ValueError(f'{what} must be one of {", ".join(choices)}')
        return answer
    return parse


def _joint_type(answer: str) -> str:
    letter = answer.strip().upper()
    if letter not in ('R', 'P'):
        raise ValueError('type must be R or P')
    return 'revolute' if letter == 'R' else 'prismatic'


def _links(answer: str) -> int:
    if not answer.isdigit():
        raise ValueError(f'{answer!r} is not a whole number')
    value = int(answer)
    if not 1 <= value <= MAX_LINKS:
        raise ValueError(f'the number of links must be from 1 to {MAX_LINKS}')
    return value


def _name(answer: str) -> str:
    if not answer or not all(c.isalnum() or c in '_-' for c in answer):
        raise ValueError('a name is letters, digits, _ and -')
    return answer


def _number(what: str):
    def parse(answer: str) -> float:
        if not answer:
            raise ValueError('not a number (empty answer)')
        try:
            return parse_number(answer, what)
        except ValueError:
            raise ValueError(f'{answer!r} is not a number') from None
    return parse


def _yes_no(answer: str) -> bool:
    word = answer.lower()
    if word in ('y', 'yes'):
        return True
    if word in ('n', 'no'):
        return False
    raise ValueError('answer y or n')


def _show(order: int):
    def parse(answer: str) -> Tuple[str, ...]:
        items = tuple(answer.replace(',', ' ').split())
        if not items:
            raise ValueError('name at least one of ' + ', '.join(SHOW_CHOICES))
        for item in items:
            if item not in SHOW_CHOICES:
                raise ValueError(f'{item!r} is not one of {", ".join(SHOW_CHOICES)}')
            if item == 'dT2' and order != 2:
                raise ValueError('dT2 needs the second-order model')
        return items
    return parse


def type_robot(session: Session) -> RobotDescription:
    """Ask for the links one by one (Table 1 style) and validate them as a robot file."""
    name = session.ask('Robot name', _name, 'robot')
    length_unit = session.ask(f'Length unit ({", ".join(LENGTH_UNITS)})',
                              _one_of(tuple(LENGTH_UNITS), 'the length unit'), 'm')
    angle_unit = session.ask(f'Angle unit ({", ".join(ANGLE_UNITS)})',
                             _one_of(tuple(ANGLE_UNITS), 'the angle unit'), 'deg')
    count = session.ask('Number of links', _links)
    joints = []
    for i in range(1, count + 1):
        session.say(f'Link {i}:')
        joint_type = session.ask(f'  joint {i} type (R revolute, P prismatic)', _joint_type)
        revolute = joint_type == 'revolute'
        entry = {'name': f'joint{i}', 'type': joint_type}
        # The joint variable's own parameter (theta of a revolute joint, d of a
        # prismatic one) is an offset added to it, default 0; the others are fixed.
        variable = 'theta' if revolute else 'd'
        for key, unit in (('theta', angle_unit), ('d', length_unit), ('a', length_unit),
                          ('alpha', angle_unit)):
            offset = ' offset' if key == variable else ''
            entry[key] = session.ask(f'  {key}{i}{offset} ({unit})', _number(key),
                                     '0' if offset else None)
        entry['beta'] = session.ask(f'  beta{i} ({angle_unit})', _number('beta'), '0')
        if not entry['beta']:
            del entry['beta']
        joints.append(entry)
    data = {'name': name, 'units': {'length': length_unit, 'angle': angle_unit},
            'joints': joints}
    return parse_robot('<interactive>', data)


def _load(answer: str) -> RobotDescription:
    if not answer:
        raise ValueError('give a path or a shipped robot name (planar3, puma600, ...)')
    return load_robot(resolve(answer))


def link_table(robot: RobotDescription) -> List[str]:
    """Lay out the DH link table in the robot's units."""
    doc = robot.to_yaml_dict()
    units = f'{robot.length_unit}, {robot.angle_unit}'
    lines = [f'{robot.name}: {robot.dof} links ({units})',
             f'  {"link":>4}  {"type":<9}  {"theta":>10}  {"d":>10}  {"a":>10}  '
             f'{"alpha":>10}  {"beta":>10}']
    for i, j in enumerate(doc['joints'], start=1):
        lines.append(f'  {i:>4}  {j["type"]:<9}  {j["theta"]:>10g}  {j["d"]:>10g}  '
                     f'{j["a"]:>10g}  {j["alpha"]:>10g}  {j.get("beta", 0.0):>10g}')
    lines.append("  (theta is the offset of a revolute joint's variable, d that of a "
                 'prismatic one)')
    return lines


def derive_once(session: Session, robot: RobotDescription) -> None:
    """One pass through the model menus: derive, print or write."""
    session.menu('Error model:', MODELS)
    order = session.ask('Order (1 or 2)', lambda a: int(_one_of(('1', '2'), 'the order')(a)),
                        '2')
    simplify = session.ask(f'Simplification ({", ".join(SIMPLIFY_LEVELS)})',
                           _one_of(SIMPLIFY_LEVELS, 'the simplification'), 'fast')
    _, fmt, form = OUTPUTS[session.menu('Output:', [label for label, _, _ in OUTPUTS])]
    selection = Selection(show=(), form=form)
    if fmt == 'fortran':
        selection.subroutine = session.ask('Wrap in SUBROUTINEs (y/n)', _yes_no, 'n')
    if fmt in ('text', 'latex'):
        selection.short_trig = session.ask('Short forms s1, c23 (y/n)', _yes_no, 'y')
    si = self_contained(fmt, selection)
    choices = ('T0N', 'dT1', 'dT2', 'dT') if fmt in ('c', 'python', 'fortran') \
        else SHOW_CHOICES
    selection.show = session.ask(f'Show ({" ".join(choices)})', _show_for(order, choices),
                                 ' '.join(default_show(fmt)))
    # Code is printed from the compiled model's own program, in SI: no lengths to ask.
    numeric = not si and session.ask("Substitute the robot's lengths (y/n)", _yes_no, 'n')
    try:
        text = render(robot, order, fmt, selection, simplify, numeric=numeric)
    except ValueError as exc:
        # Too large to expand: the session goes on (another output, e.g. the nested one).
        session.say(f'  {exc}')
        return
    path = ask_path(session, 'Write to file (path; Enter prints here)',
                    lambda p: write_output(text, p))
    if path:
        session.say(f'wrote {path}')
    else:
        session.stdout.write(text)


def ask_path(session: Session, prompt: str, write: Callable[[str], None]) -> str:
    """
    Ask for a path and write it ('' skips); an existing file is replaced only on a yes.

    A path that cannot be written is asked again with the reason.
    """
    while True:
        path = session.ask(prompt, str, '')
        if not path:
            return ''
        if os.path.isdir(path):
            session.say(f'  {path!r} is a directory; please answer again')
            continue
        if os.path.lexists(path) and not session.ask(
                f'  {path} exists; replace it (y/n)', _yes_no, 'n'):
            continue
        try:
            write(path)
        except OSError as exc:
            session.say(f'  cannot write {path!r}: {exc.strerror or exc}; please answer '
                        'again')
            continue
        return path


def _show_for(order: int, choices: Sequence[str]):
    check = _show(order)

    def parse(answer: str):
        items = check(answer)
        for item in items:
            if item not in choices:
                raise ValueError(f'this output prints {", ".join(choices)}, not {item}')
        return items
    return parse


def session_main(stdin: TextIO, stdout: TextIO, stderr: TextIO) -> int:
    """Run the whole session; return the exit status (0, or 1 when input ends early)."""
    session = Session(stdin, stdout)
    session.say('SCRPE: symbolic robot pose-error models (interactive)')
    try:
        source = session.menu('Robot:', ('type the links and their DH parameters',
                                         'load a robot file'))
        typed = source == 0
        robot = type_robot(session) if typed else \
            session.ask('Robot file (path or shipped name)', _load)
        for line in link_table(robot):
            session.say(line)
        while True:
            derive_once(session, robot)
            if not session.ask('Another output for this robot (y/n)', _yes_no, 'n'):
                break
        if typed:
            path = ask_path(session, 'Save the robot file (path; Enter skips)',
                            lambda p: write_yaml_atomic(p, robot.to_yaml_dict(),
                                                        header='Written by scrpe '
                                                               'interactive.'))
            if path:
                session.say(f'saved {path}')
    except EndOfInput:
        stdout.write('\n')
        stderr.write('scrpe interactive: input ended before the session was complete\n')
        return 1
    return 0


def run(args) -> int:
    return session_main(sys.stdin, sys.stdout, sys.stderr)


__all__ = ['MODELS', 'OUTPUTS', 'Session', 'link_table', 'session_main', 'type_robot']
