# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The code backends (C, Python, FORTRAN ``--subroutine``): the compiled model's program.

They print the straight-line program the compiled model evaluates
(:attr:`scrpe_ros.evaluation.compiled.CompiledModel.tape`, or one derived with it by
:func:`scrpe_ros.symbolic.build.build_programs` for dT1, dT2 and ``--subs``), so the
generated code computes the node's numbers and is as quick to make as the compiled
model. Like ``sympy.utilities.codegen``, the program is first turned into plain
:class:`Routine` data and then printed in each language. Nothing here imports SymPy;
with a compiled model at hand (a warm cache) nothing here needs SymEngine either.

Call convention (see :mod:`scrpe_ros.symbolic.printers`): q the N joint values in SI
without the DH offsets, e the 5N errors in SI row-major (N, 5), outputs the top three
rows of the 4x4 matrix row-major, lengths in metres. A robot file with a base or a
tool makes e the full vector of 5N + 12 (then the base's and the tool's x, y, z, rx,
ry, rz; FORTRAN: a second array F(12)); without, the program's base and tool errors
are fixed at zero, as the printed model has none.
"""

from dataclasses import dataclass
import re
from typing import Dict, List, Tuple

from .options import CODE_SHOW
from ..evaluation.tape import Dialect, print_tree, prune_tape, rename_tree, tree_names, zero_inputs

#: The paper's names of the columns of 0T_N: normal, orientation, approach, position.
POSE_COLUMNS = ('n', 'o', 'a', 'p')
#: The paper's names of the entries of dT = [dn do da dp] (rows x, y, z).
ENTRY_NAMES = tuple(f'{col}_{row}' for col in ('dn', 'do', 'da', 'dp') for row in 'xyz')
#: FORTRAN fixed form: statements in columns 7-72, at most 19 continuation lines.
FORTRAN_WIDTH = 72
FORTRAN_CONTINUATIONS = 19


@dataclass
class Routine:
    """
    One generated function: plain data, printed by a language backend.

    ``outputs`` are (row, column, label, tree) for the top three rows, row-major;
    labels are the paper's names (dn_x, ..., or n_x ... p_z for 0T_N). ``joints`` are
    (name, index into q, offset in SI) and ``errors`` (name, index into e) for the
    inputs the program uses; ``temps`` (name, tree) its temporaries x0, x1, ... in
    order. Trees are those of :mod:`scrpe_ros.evaluation.tape`.
    """

    name: str
    robot_name: str
    dof: int
    order: int
    takes_errors: bool
    joints: List[Tuple[str, int, float]]
    errors: List[Tuple[str, int]]
    temps: List[Tuple[str, list]]
    outputs: List[Tuple[int, int, str, list]]


def labels(item: str) -> List[str]:
    """Name the 12 outputs of T0N (n_x ... p_z) or dT, dT1, dT2 (dn_x ... dp_z) row-major."""
    if item == 'T0N':
        return [f'{POSE_COLUMNS[c]}_{"xyz"[r]}' for r in range(3) for c in range(4)]
    suffix = item[2:]
    return [ENTRY_NAMES[c * 3 + r] + suffix for r in range(3) for c in range(4)]


def _split_subs(robot, subs: Dict[str, float]):
    """Split SI substitutions into the robot with new lengths and fixed variables."""
    import dataclasses
    joints = list(robot.joints)
    variables = {}
    for name, value in subs.items():
        match = re.match(r'^(a|d)(\d+)$', name)
        index = int(match.group(2)) - 1 if match else -1
        if match and (match.group(1) == 'a' or joints[index].revolute):
            joints[index] = dataclasses.replace(joints[index], **{match.group(1): value})
        else:
            variables[name] = value
    changed = tuple(joints) != robot.joints
    return (dataclasses.replace(robot, joints=tuple(joints)) if changed else robot,
            variables, changed)


def routines(model, show, subs=None) -> List[Routine]:
    """
    One :class:`Routine` per matrix in ``show`` (T0N, dT1, dT2, dT).

    ``model`` has ``robot`` and ``order``; a :class:`~scrpe_ros.evaluation.compiled.CompiledModel`
    prints its own program. ``subs`` ({name: SI number}) substitutes lengths (a2, d4),
    joint variables or errors first.
    """
    for item in show:
        if item not in CODE_SHOW:
            raise ValueError(f'code output prints {", ".join(CODE_SHOW)}; '
                             f'it cannot print {item!r}')
    robot, variables, changed = _split_subs(model.robot, dict(subs or {}))
    if variables or not set(show) <= {'T0N', 'dT'}:
        from .build import build_programs
        tapes = build_programs(robot, model.order, show, variables)
    else:
        compiled = model if hasattr(model, 'tape') and not changed else None
        if compiled is None:
            from .build import build_compiled_model
            compiled = build_compiled_model(robot, model.order)
        tapes = {item: prune_tape(compiled.tape, range(0, 12) if item == 'T0N'
                                  else range(12, 24)) for item in show}
    if not robot.has_frames:
        frame_errors = ['D' + name for name in robot.layout.names[robot.layout.frames]]
        tapes = {item: prune_tape(zero_inputs(tape, frame_errors), range(12))
                 for item, tape in tapes.items()}
    out = []
    for item in show:
        tape = tapes[item]
        mapping = {target: f'x{k}' for k, (target, _) in enumerate(tape['temps'])}
        temps = [(mapping[t], rename_tree(tree, mapping)) for t, tree in tape['temps']]
        results = [rename_tree(tree, mapping) for tree in tape['outputs']]
        used: set = set()
        for tree in [tree for _, tree in temps] + results:
            tree_names(tree, used)
        inputs = tape['inputs']
        joints = [(name, i, float(j.theta if j.revolute else j.d))
                  for i, (name, j) in enumerate(zip(inputs, robot.joints)) if name in used]
        errors = [(name, k) for k, name in enumerate(inputs[robot.dof:]) if name in used]
        names = labels(item)
        out.append(Routine(name=item, robot_name=robot.name, dof=robot.dof,
                           order=model.order, takes_errors=item != 'T0N', joints=joints,
                           errors=errors, temps=temps,
                           outputs=[(k // 4, k % 4, names[k], tree)
                                    for k, tree in enumerate(results)]))
    return out


def error_count(robot) -> int:
    """Length of the generated code's e: 5N + 12 with a base or tool, else 5N."""
    return robot.layout.size if robot.has_frames else robot.layout.link_size


def header(routine: Routine) -> str:
    """Return 'robot: N joints, order K' for the generated code's first comment."""
    return f'{routine.robot_name}: {routine.dof} joints, order {routine.order}'


def plus_offset(variable: str, offset: float, number=repr) -> str:
    """'q[0] + 0.5', 'q[0] - 0.5' or 'q[0]': the joint value plus its DH offset."""
    if offset == 0:
        return variable
    return f'{variable} {"-" if offset < 0 else "+"} {number(abs(offset))}'


def identifier(name: str) -> str:
    """Turn a robot name into a C/FORTRAN/Python identifier part."""
    out = re.sub(r'\W', '_', name, flags=re.ASCII)
    return out if re.match(r'^[A-Za-z_]', out) else 'r' + out


# --- C -------------------------------------------------------------------------

class CDialect(Dialect):
    """C99: sin, cos from <math.h>; small integer powers as products (exact)."""

    def __init__(self):
        super().__init__('')

    def power(self, base: str, power: int) -> str:
        if 2 <= power <= 4:
            return '(' + '*'.join([base] * power) + ')'
        if power in (1, -1):
            return super().power(base, power)
        return f'pow({base}, {power})'


def c_code(model, show, subs=None) -> str:
    """
    Print self-contained C99 functions, one per matrix shown.

    ``void scrpe_<robot>_dT(const double q[N], const double e[5N], double dT[12])``,
    and ``_T0N(q, T)``, ``_dT1``, ``_dT2`` when shown. No allocation, no globals;
    needs only ``<math.h>`` (sin, cos).
    """
    dialect = CDialect()
    found = routines(model, show, subs)
    n = model.robot.dof
    count = error_count(model.robot)
    base, tool = model.robot.layout.base, model.robot.layout.tool
    frames = ([f' * e[{base.start}..{base.stop - 1}], e[{tool.start}..{tool.stop - 1}]: x, y, '
               'z, rx, ry, rz of the base and of the tool.'] if model.robot.has_frames else [])
    lines = ['/*', f' * {header(found[0])}; generated by scrpe derive --format c.', ' *',
             f' * q[{n}]: joint values in SI (rad, m) without the DH offsets (added here).',
             f' * e[{count}]: error parameters in SI, row-major ({n}, 5): e[5*i + k] is',
             ' *   Dtheta, Dd, Da, Dalpha, Dbeta (k = 0..4) of joint i+1.'] + frames + [
             ' * out[12]: top three rows of the 4x4 matrix, row-major, out[4*r + c]:',
             ' *   dn_x = dT[0], do_x = dT[1], da_x = dT[2], dp_x = dT[3], dn_y = dT[4] ...',
             ' * Lengths are in metres. No allocation; needs <math.h> (link with -lm).',
             ' */', '#include <math.h>']
    for r in found:
        fname = f'scrpe_{identifier(r.robot_name)}_{r.name}'
        out_name = 'T' if r.name == 'T0N' else r.name
        args = [f'const double q[{n}]']
        if r.takes_errors:
            args.append(f'const double e[{count}]')
        args.append(f'double {out_name}[12]')
        what = 'nominal pose 0T_N' if r.name == 'T0N' else f'{r.name} of the pose-error model'
        lines += ['', f'/* {what}: {out_name}[4*r + c] = entry (r+1, c+1), top three rows. */',
                  f'void {fname}({", ".join(args)})', '{']
        if not r.joints:
            lines.append('    (void)q;')
        if r.takes_errors and not r.errors:
            lines.append('    (void)e;')
        for name, i, offset in r.joints:
            lines.append(f'    const double {name} = {plus_offset(f"q[{i}]", offset)};')
        for name, k in r.errors:
            lines.append(f'    const double {name} = e[{k}];')
        for name, tree in r.temps:
            lines.append(f'    const double {name} = {print_tree(tree, dialect)};')
        for row, col, label, tree in r.outputs:
            lines.append(f'    {out_name}[{4 * row + col}] = {print_tree(tree, dialect)};'
                         f'  /* {label} */')
        lines.append('}')
    return '\n'.join(lines) + '\n'


# --- Python --------------------------------------------------------------------

def python_code(model, show, subs=None) -> str:
    """
    Print a dependency-free Python module (math only): ``dT(q, e)`` -> 12-tuple.

    Also ``T0N(q)``, ``dT1(q, e)``, ``dT2(q, e)`` when shown (same layouts as C).
    """
    dialect = Dialect('math.')
    found = routines(model, show, subs)
    lines = ['"""' + header(found[0]) + ' (generated by scrpe derive --format python).',
             '',
             'q: the N joint values in SI without the offsets (added here); e: the 5N',
             'errors in SI, row-major (N, 5) theta, d, a, alpha, beta (with a base or',
             'a tool, 12 more: x, y, z, rx, ry, rz of the base, then of the tool).',
             'Each function returns the top three rows of its 4x4 matrix, row-major',
             '(12 floats). Lengths are in metres.', '"""', '', 'import math', '',
             f'DOF = {model.robot.dof}']
    for r in found:
        args = 'q, e' if r.takes_errors else 'q'
        what = 'The nominal pose 0T_N' if r.name == 'T0N' else f'{r.name}'
        lines += ['', '', f'def {r.name}({args}):',
                  f'    """{what}: 12 floats, entry (r+1, c+1) at index 4*r + c."""']
        for name, i, offset in r.joints:
            lines.append(f'    {name} = {plus_offset(f"q[{i}]", offset)}')
        for name, k in r.errors:
            lines.append(f'    {name} = e[{k}]')
        for name, tree in r.temps:
            lines.append(f'    {name} = {print_tree(tree, dialect)}')
        lines.append('    return (')
        for _, _, label, tree in r.outputs:
            lines.append(f'        {print_tree(tree, dialect)},  # {label}')
        lines.append('    )')
    return '\n'.join(lines) + '\n'


# --- FORTRAN 77 fixed form -----------------------------------------------------

def fixed_form(statement: str, label: str = '') -> List[str]:
    """
    One statement as fixed-form lines: columns 7-72, '@' in column 6 to continue.

    Lines are broken at blanks where possible (blanks do not matter in fixed form).
    """
    body_width = FORTRAN_WIDTH - 6
    lines = []
    rest = statement.strip()
    first = True
    while rest:
        if len(rest) <= body_width:
            piece, rest = rest, ''
        else:
            cut = rest.rfind(' ', 1, body_width + 1)
            cut = body_width if cut <= 0 else cut
            piece, rest = rest[:cut].rstrip(), rest[cut:].lstrip()
        lines.append((label.ljust(5) + ' ' if first else '     @') + piece)
        first = False
    return lines


def fortran_name(label: str) -> str:
    """dn_x -> DNX, dn_x(2) -> DNX2, p_z -> PZ."""
    return re.sub(r'[^A-Za-z0-9]', '', label).upper()


def fortran_comment(text: str) -> List[str]:
    """Wrap ``text`` into fixed-form comment lines."""
    words, lines, line = text.split(), [], 'C    '
    for word in words:
        if len(line) + 1 + len(word) > FORTRAN_WIDTH:
            lines.append(line)
            line = 'C    '
        line += ' ' + word
    return lines + [line]


def fortran_number(value: float) -> str:
    """Print a double precision constant: 0.5D0, 1.0D-5 (the shortest round trip)."""
    text = repr(float(value))
    mantissa, _, exponent = text.partition('e')
    if '.' not in mantissa:
        mantissa += '.0'
    return f'{mantissa}D{int(exponent) if exponent else 0}'


class FortranDialect(Dialect):
    """FORTRAN 77: D exponents, negative constants in parentheses, ** powers."""

    def __init__(self):
        super().__init__('')

    def number(self, value: float) -> str:
        text = fortran_number(value)
        return f'({text})' if value < 0 else text

    def power(self, base: str, power: int) -> str:
        if power in (1, 2, -1):
            return super().power(base, power)
        return f'{base}**{power}' if power > 0 else f'{base}**({power})'


def fortran_statement(target: str, tree, dialect: Dialect) -> List[str]:
    """
    Print TARGET = TREE in fixed form.

    A sum too long for the 19 continuation lines FORTRAN 77 allows is split into
    partial sums (TARGET = first part, TARGET = TARGET + (next part)).
    """
    text = f'{target} = {print_tree(tree, dialect)}'.upper()
    lines = fixed_form(text)
    if len(lines) <= FORTRAN_CONTINUATIONS + 1:
        return lines
    if tree[0] != '+' or len(tree) < 3:
        raise ValueError(f'FORTRAN: the expression of {target} is too long for fixed form')
    half = len(tree) // 2 + 1
    first, second = ['+'] + tree[1:half], ['+'] + tree[half:]
    first = first if len(first) > 2 else first[1]
    second = second if len(second) > 2 else second[1]
    return fortran_statement(target, first, dialect) + fortran_statement(
        target, ['+', ['s', target], second], dialect)


def fortran_subroutines(model, show, subs=None) -> str:
    """
    FORTRAN 77 fixed form, one SUBROUTINE per matrix: ``SCRPE_<ROBOT>_<ITEM>(Q, E, ...)``.

    DOUBLE PRECISION throughout, IMPLICIT NONE, Q(N) and E(5, N) (E(K, I) is error K
    of joint I), one argument per output with the paper's names (DNX, ..., DPZ; NX,
    ..., PZ for 0T_N), lengths in metres.
    """
    dialect = FortranDialect()
    found = routines(model, show, subs)
    n = model.robot.dof
    layout = model.robot.layout
    has_frames = model.robot.has_frames
    lines = fortran_comment(f'{header(found[0])}; generated by scrpe derive --format '
                            'fortran --subroutine. Q(N): joint values in SI (rad, m) '
                            'without the DH offsets (added here). E(5, N): E(K, I) is '
                            'error K (DTHETA, DD, DA, DALPHA, DBETA) of joint I, SI. '
                            + ('F(12): X, Y, Z, RX, RY, RZ of the base, then of the tool. '
                               if has_frames else '') + 'Lengths in metres.')
    for r in found:
        outputs = sorted(r.outputs, key=lambda o: (o[1], o[0]))
        names = [fortran_name(label) for _, _, label, _ in outputs]
        frames = r.takes_errors and has_frames
        args = ['Q'] + (['E'] if r.takes_errors else []) + (['F'] if frames else []) + names
        lines += ['C'] + fixed_form(f'SUBROUTINE SCRPE_{identifier(r.robot_name)}_'
                                    f'{r.name}({", ".join(args)})'.upper())
        lines += fixed_form('IMPLICIT NONE')
        arrays = [f'Q({n})'] + ([f'E(5, {n})'] if r.takes_errors else []) + \
            (['F(12)'] if frames else [])
        local = [name.upper() for name, _, _ in r.joints] + \
            [name.upper() for name, _ in r.errors] + [name.upper() for name, _ in r.temps]
        declared = arrays + names + local
        for start in range(0, len(declared), 60):
            lines += fixed_form('DOUBLE PRECISION ' + ', '.join(declared[start:start + 60]))
        for name, i, offset in r.joints:
            value = plus_offset(f'Q({i + 1})', offset, fortran_number)
            lines += fixed_form(f'{name} = {value}'.upper())
        for name, k in r.errors:
            entry = layout.entries[k]
            source = (f'F({k - layout.frames.start + 1})' if entry.frame
                      else f'E({entry.position + 1}, {entry.joint + 1})')
            lines += fixed_form(f'{name} = {source}'.upper())
        for name, tree in r.temps:
            lines += fortran_statement(name, tree, dialect)
        for name, (_, _, _, tree) in zip(names, outputs):
            lines += fortran_statement(name, tree, dialect)
        lines += fixed_form('RETURN') + fixed_form('END')
    return '\n'.join(lines) + '\n'


def program_json(model, show, subs=None) -> dict:
    """
    Return the program of each matrix in ``show`` as JSON-ready data (SI, tape trees).

    ``{item: {"joints": [[name, index into q, offset], ...], "errors": [[name, index
    into e], ...], "temps": [[name, tree], ...], "outputs": {label: tree}}}``: set each
    joint variable to q[index] + offset and each error to e[index], then evaluate the
    temporaries in order and the outputs (the call convention of the C code).
    """
    out = {}
    for r in routines(model, show, subs):
        out[r.name] = {'joints': [[name, i, offset] for name, i, offset in r.joints],
                       'errors': [[name, k] for name, k in r.errors],
                       'temps': [[name, tree] for name, tree in r.temps],
                       'outputs': {label: tree for _, _, label, tree in r.outputs}}
    return out


def program_code(fmt: str, model, show, subs=None) -> str:
    """Print ``model``'s program as ``fmt`` (c, python or fortran: its subroutines)."""
    return {'c': c_code, 'python': python_code, 'fortran': fortran_subroutines}[fmt](
        model, show, subs)
