# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Reading and writing the package's YAML files: robot files and errors files.

One size limit, one loader, one-line messages (:class:`~scrpe_ros.model.description.RobotFileError`
naming the file and the field), and the atomic writer.
"""

import math
import re
from typing import Sequence, Tuple

import numpy as np
import yaml

from .description import ANGLE_UNITS, LENGTH_UNITS, RobotFileError
from ..files import atomic_open, read_bounded


def file_error(path: str, where: str, message: str) -> RobotFileError:
    prefix = f'{path}: ' if not where else f'{path}: {where}: '
    return RobotFileError(prefix + message)


#: Largest robot or error file read, bytes: a robot file is a few KB; this keeps a
#: mistaken path (a bag, a log) from taking minutes and gigabytes to be refused.
MAX_FILE_BYTES = 1 << 20


class DuplicateKeyError(yaml.YAMLError):
    """A mapping with a key twice (YAML says keys are unique; PyYAML keeps the last)."""

    def __init__(self, key, mark):
        super().__init__(f'the key {key!r} appears twice (line {mark.line + 1})')
        self.problem, self.problem_mark = str(self), None


class _UniqueKeyLoader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
    """
    Load safely, refusing a key given twice in one mapping.

    The safe loader is libyaml's when PyYAML was built with it (much faster than the
    pure-Python one).
    ``<<`` merge keys are left to the loader: a key given beside a merge overrides it.
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: the loader says so
                    break
                if duplicate:
                    raise DuplicateKeyError(key, key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)


YAML_LOADER = _UniqueKeyLoader
#: A number as people write it, which YAML 1.1 reads as a string (1e-3, 5E+2, .5e1).
_NUMBER = re.compile(r'^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')


def read_yaml(path: str, what: str):
    raw = read_bounded(path, MAX_FILE_BYTES, f'{what} file', RobotFileError)
    try:
        text = raw.decode('utf-8-sig')
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b'\n') + 1
        raise RobotFileError(f'{path}: not UTF-8 text (line {line}: byte '
                             f'0x{raw[exc.start]:02x})') from None
    try:
        return yaml.load(text, Loader=YAML_LOADER)  # noqa: S506 - a safe loader
    except DuplicateKeyError as exc:
        raise RobotFileError(f'{path}: not valid YAML: {exc}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' (line {mark.line + 1})' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or 'invalid syntax'
        raise RobotFileError(f'{path}: not valid YAML{line}: {problem}') from None


def read_number(path: str, where: str, key: str, value) -> float:
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise file_error(path, where, f'{key} must be a number, got {value!r}')
    if not math.isfinite(value):
        raise file_error(path, where, f'{key} must be finite, got {value!r}')
    return float(value)


def read_units(path: str, units) -> Tuple[str, str]:
    if units is None:
        return 'm', 'rad'
    if not isinstance(units, dict):
        raise file_error(path, 'units', 'must be a mapping like {length: m, angle: rad}')
    unknown = set(units) - {'length', 'angle'}
    if unknown:
        raise file_error(path, 'units', f'unknown key {sorted(map(str, unknown))[0]!r} '
                         '(expected length, angle)')
    length = units.get('length', 'm')
    angle = units.get('angle', 'rad')
    if not isinstance(length, str) or length not in LENGTH_UNITS:
        raise file_error(path, 'units', f'unknown length unit {length!r} '
                         f'(expected one of {", ".join(LENGTH_UNITS)})')
    if not isinstance(angle, str) or angle not in ANGLE_UNITS:
        raise file_error(path, 'units', f'unknown angle unit {angle!r} '
                         f'(expected one of {", ".join(ANGLE_UNITS)})')
    return length, angle


def read_named_numbers(path: str, where: str, data, keys: Sequence[str]) -> np.ndarray:
    """Read a mapping {key: number} with keys from ``keys`` (absent keys are 0)."""
    out = np.zeros(len(keys))
    if data is None:
        return out
    if not isinstance(data, dict):
        raise file_error(path, where, 'must be a mapping with keys from ' + ', '.join(keys))
    for name, value in data.items():
        if name not in keys:
            raise file_error(path, where, f'unknown key {name!r} (expected {", ".join(keys)})')
        out[keys.index(name)] = read_number(path, where, name, value)
    return out


def yaml_text(data: dict, header: str = '') -> str:
    """Return ``data`` as YAML, after ``header`` as comment lines."""
    comments = ''.join(f'# {line}\n' for line in header.splitlines())
    return comments + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def write_yaml_atomic(path: str, data: dict, header: str = '') -> None:
    """Write ``data`` as YAML to ``path`` through a temporary file and a rename."""
    with atomic_open(path, encoding='utf-8') as stream:
        stream.write(yaml_text(data, header))
