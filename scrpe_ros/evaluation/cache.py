# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The model cache: derived models kept as JSON data, never as code.

An entry is one JSON file named by a SHA-256 key over everything that changes the
model: the robot's structure as the model uses it (``RobotDescription.structure()``),
the kind of entry (compiled tape, symbolic matrices, or the tape of a Jacobian with
respect to the errors or the joints), the order, the
simplification, the cache format version and the package version. Loading an entry
executes nothing from it: no pickle, no eval, no import. The file holds

``{"format", "key", "meta", "checksum", "payload"}``

and a load checks, in turn, the JSON, the format and key, the SHA-256 checksum of
the payload, every node of every expression tree against the one grammar of
:mod:`scrpe_ros.evaluation.trees` (symbols of this robot or tape, numbers, +, *, ^, sin, cos, and
pi in symbolic entries; nothing else), and finally the numbers: the loaded model
against the exact perturbed kinematics (:func:`scrpe_ros.model.kinematics.exact_pose`) at the
home pose (all joints 0) and three random configurations with small errors, its first-
and second-order parts separately, and a Jacobian against central differences of the
compiled model of the same order (:func:`check_jacobian`), so that a tampered
coefficient is caught even when the checksum was recomputed. Any failure is one
warning line and a fresh derivation, which then replaces the entry; the result is
always the right model.

Writes go through :func:`scrpe_ros.files.atomic_open` (a temporary file in the cache
directory, ``.ENTRY.json.PID.RANDOM.tmp``, renamed into place), so concurrent writers
and crashes never leave a half-written entry; the temporaries of killed processes are
removed (with a warning) by the next write. Entries get the umask's mode. A directory
that cannot be created or written costs one warning: the model is used from memory.
"""

import hashlib
import json
import os
import re
import threading
from typing import Callable, List, Optional, Tuple

import numpy as np

from .compiled import CompiledModel, model_names
from .jacobians import CompiledJacobian
from .tape import TapeError, validate_tape
from .._version import __version__
from ..files import atomic_open, remove_stale_temporaries, warn_stderr
from ..model.description import RobotDescription
from ..model.kinematics import exact_pose

#: Bump when the layout of an entry or the way models are built changes.
FORMAT_VERSION = 3  # 3: base and tool, and their 12 errors, in every model
#: Error scale of the numeric self-check (rad and m): the exact pose's odd and even
#: parts in s then match dT(1) and dT(2) to O(s^2) relative, far above rounding.
SELF_CHECK_SCALE = 1e-4
#: Tolerances relative to (s * N * size) and its square: a good model stays below
#: 2e-8 and 2e-9 on every shipped robot, a coefficient changed by 1e-4 does not.
SELF_CHECK_FIRST = 1e-6
SELF_CHECK_SECOND = 1e-7
#: Error scale and tolerance (relative to the robot's size) of the Jacobians' check: a
#: good Jacobian stays below 1e-11 on the shipped robots, a coefficient changed by 1e-4
#: does not.
JACOBIAN_CHECK_SCALE = 1e-2
_TOLERANCE_JACOBIAN = 1e-8

Warn = Callable[[str], None]


#: Temporary entries, with the PID of the writer: :func:`scrpe_ros.files.atomic_open`'s
#: ``.ENTRY.json.PID.RANDOM.tmp``, and ``.tmp-PID-RANDOM.json`` of earlier versions.
_TEMPORARY = re.compile(r'^\.(?=(?:tmp-|[\w-]+\.json\.)(?P<pid>\d+))'
                        r'(?:tmp-\d+-[^.]+\.json|[\w-]+\.json\.\d+\.[^.]+\.tmp)$')


class CacheError(ValueError):
    """A cache entry that cannot be used (the message says why, in one line)."""


def default_cache_dir() -> str:
    """$XDG_CACHE_HOME/scrpe_ros, else ~/.cache/scrpe_ros."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'),
                                                            '.cache')
    return os.path.join(base, 'scrpe_ros')


def package_version() -> str:
    """Return the scrpe_ros version (part of every key): :data:`scrpe_ros.__version__`."""
    return __version__


def _canonical(data) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(',', ':'),
                      allow_nan=False).encode('utf-8')


def entry_key(robot: RobotDescription, kind: str, order: int,
              simplify: Optional[str] = None) -> Tuple[str, dict]:
    """(SHA-256 hex key, the plain description it was made from)."""
    meta = {'kind': kind, 'order': order, 'simplify': simplify,
            'format': FORMAT_VERSION, 'package': package_version(),
            'structure': robot.structure()}
    return hashlib.sha256(_canonical(meta)).hexdigest(), meta


def entry_path(cache_dir: str, kind: str, key: str) -> str:
    return os.path.join(cache_dir, f'{kind}-{key[:40]}.json')


def read_entry(path: str, key: str) -> Optional[dict]:
    """
    Return the verified payload of the entry at ``path``, None if there is none.

    Raises CacheError for an entry that is unreadable, not JSON, of another format
    or key, or whose payload does not match its checksum.
    """
    try:
        with open(path, 'rb') as stream:
            raw = stream.read()
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise CacheError(f'cannot read ({exc.strerror or exc})') from None
    try:
        entry = json.loads(raw.decode('utf-8'))
    except (UnicodeDecodeError, ValueError):
        raise CacheError('not valid JSON (corrupt or truncated)') from None
    if not isinstance(entry, dict) or set(entry) != {'format', 'key', 'meta', 'checksum',
                                                     'payload'}:
        raise CacheError('not a scrpe_ros cache entry')
    if entry['format'] != FORMAT_VERSION:
        raise CacheError(f'format {entry["format"]!r}, this version reads '
                         f'{FORMAT_VERSION}')
    if entry['key'] != key:
        raise CacheError('made for another robot, order or package version')
    try:
        checksum = hashlib.sha256(_canonical(entry['payload'])).hexdigest()
    except (TypeError, ValueError):
        raise CacheError('payload is not plain JSON data') from None
    if checksum != entry['checksum']:
        raise CacheError('checksum mismatch (corrupt or modified)')
    return entry['payload']


def write_entry(path: str, key: str, meta: dict, payload: dict) -> None:
    """Write an entry atomically (:func:`scrpe_ros.files.atomic_open`)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    data = _canonical({'format': FORMAT_VERSION, 'key': key, 'meta': meta,
                       'checksum': hashlib.sha256(_canonical(payload)).hexdigest(),
                       'payload': payload})
    with atomic_open(path, 'wb') as stream:
        stream.write(data)


#: Cache directories a write failed in, in this process: each costs one warning (the
#: node loads three entries at start, the last two in a thread of their own).
_unwritable = set()
_unwritable_lock = threading.Lock()


def _first_failure(directory: str) -> bool:
    """Whether this is the first failed write in ``directory`` in this process."""
    with _unwritable_lock:
        first = directory not in _unwritable
        _unwritable.add(directory)
    return first


def cached(robot: RobotDescription, kind: str, order: int, simplify: Optional[str],
           build: Callable[[], object], to_payload: Callable[[object], dict],
           from_payload: Callable[[dict], object], cache_dir: Optional[str] = None,
           warn: Optional[Warn] = None):
    """
    Load the entry (kind, robot, order, simplify) or build it and store it.

    ``from_payload`` validates and self-checks (raising ValueError); whatever goes
    wrong with the cache is one ``warn`` line, and the built model is returned.
    """
    warn = warn_stderr if warn is None else warn
    directory = cache_dir or default_cache_dir()
    key, meta = entry_key(robot, kind, order, simplify)
    path = entry_path(directory, kind, key)
    try:
        payload = read_entry(path, key)
        if payload is not None:
            return from_payload(payload)
    except Exception as exc:  # noqa: B902 - whatever is wrong with an entry, rebuild
        reason = (str(exc).splitlines() or [type(exc).__name__])[0][:120]
        warn(f'model cache entry {path} rejected ({reason}); deriving the model afresh')
    model = build()
    remove_stale_temporaries(directory, _TEMPORARY, warn=warn)
    try:
        payload = to_payload(model)
    except (TapeError, ValueError) as exc:
        warn(f'model not cached ({exc})')
        return model
    try:
        write_entry(path, key, meta, payload)
    except OSError as exc:
        if _first_failure(os.path.abspath(directory)):
            warn(f'cannot write the model cache in {directory} '
                 f'({exc.strerror or exc}); using the model from memory')
    return model


# --- the numeric self-check -------------------------------------------------------

def self_check_sample(robot: RobotDescription, rng, frames: bool = True,
                      home: bool = False) -> Tuple[np.ndarray, np.ndarray, float]:
    """
    Draw a configuration and an error direction; return them and the size.

    The direction is a full error vector (5N + 12,); its base and tool part is zero
    unless ``frames``. ``home``: the configuration is the home pose, all joints 0.
    """
    q = np.zeros(robot.dof) if home else np.array(
        [rng.uniform(-1.5, 1.5) if j.revolute else rng.uniform(0.0, 1.0)
         for j in robot.joints])
    direction = rng.uniform(-1.0, 1.0, size=robot.layout.size)
    if not frames:
        direction[robot.layout.frames] = 0.0
    offsets = [robot.base_matrix()[:3, 3], robot.tool_matrix()[:3, 3]]
    size = (1.0 + sum(abs(j.a) + abs(j.d) for j in robot.joints)
            + float(sum(np.abs(x).sum() for x in offsets)) + float(np.abs(q).sum()))
    return q, direction, size


def self_check_rng():
    """Return the random generator of the self-check (fresh entropy every load)."""
    return np.random.default_rng()


def self_check_compare(what: str, ours: np.ndarray, reference: np.ndarray,
                       tolerance: float) -> None:
    """Raise CacheError naming ``what`` when ``ours`` is further than ``tolerance`` off."""
    deviation = float(np.abs(np.asarray(ours) - reference).max())
    if not deviation <= tolerance:
        raise CacheError(f'self-check failed: {what} off by {deviation:.3g} '
                         f'(tolerance {tolerance:.3g})')


def check_against_exact(robot: RobotDescription, order: int,
                        parts: Callable[[np.ndarray, np.ndarray], tuple],
                        rng=None, samples: int = 3, frames: bool = True) -> None:
    """
    Check a model's 0T_N, first- and second-order dT against exact kinematics.

    ``parts(q, errors)`` returns (0T_N, dT(1), dT(2)) as 4x4 arrays (dT(2) zero for a
    first-order model), ``errors`` a full error vector (5N + 12,). At the home pose
    (all joints 0: a forged term peaked there hides from random draws) and ``samples``
    random configurations, with random error directions and errors s * direction, the
    exact pose's odd part in s is s dT(1) + O(s^3) and its even part s^2 dT(2) + O(s^4).
    The base and tool errors are part of the directions when ``frames`` (a model
    without frame errors is checked with them zero).
    """
    rng = rng or self_check_rng()
    s = SELF_CHECK_SCALE
    for k in range(samples + 1):
        q, direction, size = self_check_sample(robot, rng, frames, home=k == 0)
        scale = robot.dof * size
        nominal, first, second = parts(q, s * direction)
        reference = exact_pose(robot, q)
        plus = exact_pose(robot, q, s * direction)
        minus = exact_pose(robot, q, -s * direction)
        self_check_compare('0T_N', nominal, reference, 1e-9 * size)
        self_check_compare('dT(1)', first, (plus - minus) / 2, SELF_CHECK_FIRST * s * scale)
        even = (plus + minus) / 2 - reference if order == 2 else np.zeros((4, 4))
        self_check_compare('dT(2)', second, even, SELF_CHECK_SECOND * (s * scale) ** 2)


def compiled_parts(compiled: CompiledModel):
    """parts(q, errors) of a compiled model: its odd and even parts in the errors."""
    def parts(q, errors):
        T, plus = compiled.pose_and_delta(q, errors)
        _, minus = compiled.pose_and_delta(q, -errors)
        return T, (plus - minus) / 2, (plus + minus) / 2
    return parts


def check_jacobian(jacobian: CompiledJacobian, compiled: CompiledModel, rng=None,
                   samples: int = 2) -> None:
    """
    Check a Jacobian against central differences of the compiled model it belongs to.

    The compiled model (itself checked against the exact kinematics when loaded) is
    P(q, errors) = 0T_N + dT. Its dependence on the errors is a polynomial of degree
    ``order``, so central differences in the errors are exact but for rounding; in the
    joints they are O(h^2). At random configurations and error vectors (errors of
    size :data:`JACOBIAN_CHECK_SCALE`, so that the second-order terms count), and at
    the home pose (all joints 0), every column must match.
    """
    rng = rng or self_check_rng()
    robot = compiled.robot
    for k in range(samples + 1):
        q, direction, size = self_check_sample(robot, rng, home=k == 0)
        errors = JACOBIAN_CHECK_SCALE * direction
        ours = jacobian.derivatives(q, errors)
        if jacobian.wrt == 'errors':
            h = 1e-3
            flat = errors.ravel()
            columns = []
            for k in range(flat.size):
                step = np.zeros(flat.size)
                step[k] = h
                plus = compiled.pose_and_delta(q, (flat + step).reshape(errors.shape))
                minus = compiled.pose_and_delta(q, (flat - step).reshape(errors.shape))
                columns.append((plus[1] - minus[1]) / (2 * h))
        else:
            h = 1e-5
            shifted = q + h * np.vstack([np.eye(robot.dof), -np.eye(robot.dof)])
            T, dT = compiled.pose_and_delta(shifted, errors)
            P = T + dT
            columns = list((P[:robot.dof] - P[robot.dof:]) / (2 * h))
        reference = np.stack([c[:3, :] for c in columns], axis=-1)
        self_check_compare(f'd(0T_N + dT)/d({jacobian.wrt})', ours, reference,
                           _TOLERANCE_JACOBIAN * size)


# --- compiled entries ---------------------------------------------------------------

def compiled_payload(compiled: CompiledModel) -> dict:
    return {'tape': compiled.tape, 'order': compiled.order,
            'joint_names': list(compiled.joint_names),
            'error_names': list(compiled.error_names)}


def compiled_from_payload(robot: RobotDescription, order: int, payload: dict,
                          rng=None) -> CompiledModel:
    """Validate, compile and self-check a compiled entry's payload."""
    if not isinstance(payload, dict) or set(payload) != {'tape', 'order', 'joint_names',
                                                         'error_names'}:
        raise CacheError('bad compiled entry')
    joint_names, error_names = model_names(robot)
    if (payload['order'] != order or payload['joint_names'] != joint_names
            or payload['error_names'] != error_names):
        raise CacheError('entry does not describe this model')
    tape = validate_tape(payload['tape'])
    if tape['inputs'] != joint_names + error_names or len(tape['outputs']) != 24:
        raise CacheError('tape inputs or outputs do not fit this robot')
    model = CompiledModel(robot, order, tape, joint_names, error_names, source='cache')
    check_against_exact(robot, order, compiled_parts(model), rng)
    return model


# --- Jacobian entries ---------------------------------------------------------------

def jacobian_payload(jacobian: CompiledJacobian) -> dict:
    return {'tape': jacobian.tape, 'order': jacobian.order, 'wrt': jacobian.wrt,
            'joint_names': list(jacobian.joint_names),
            'error_names': list(jacobian.error_names)}


def jacobian_from_payload(compiled: CompiledModel, wrt: str, payload: dict,
                          rng=None) -> CompiledJacobian:
    """Validate, compile and check (against ``compiled``) a Jacobian entry's payload."""
    if not isinstance(payload, dict) or set(payload) != {'tape', 'order', 'wrt',
                                                         'joint_names', 'error_names'}:
        raise CacheError('bad Jacobian entry')
    joint_names, error_names = list(compiled.joint_names), list(compiled.error_names)
    if (payload['order'] != compiled.order or payload['wrt'] != wrt
            or payload['joint_names'] != joint_names
            or payload['error_names'] != error_names):
        raise CacheError('entry does not describe this Jacobian')
    tape = validate_tape(payload['tape'])
    columns = len(error_names) if wrt == 'errors' else len(joint_names)
    if tape['inputs'] != joint_names + error_names or len(tape['outputs']) != 12 * columns:
        raise CacheError('tape inputs or outputs do not fit this robot')
    jacobian = CompiledJacobian(compiled.robot, compiled.order, wrt, tape, joint_names,
                                error_names)
    check_jacobian(jacobian, compiled, rng)
    return jacobian


__all__: List[str] = ['CacheError', 'cached', 'default_cache_dir', 'entry_key',
                      'entry_path', 'read_entry', 'write_entry', 'compiled_payload',
                      'compiled_from_payload', 'check_against_exact', 'check_jacobian',
                      'jacobian_payload', 'jacobian_from_payload',
                      'FORMAT_VERSION', 'warn_stderr']
