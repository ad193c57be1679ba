# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The native path gives the Python path's numbers.

The native path is scrpe_ros.evaluation._native, lowered by scrpe_ros.evaluation.native.

Every shipped robot, orders 1 and 2, with and without errors: one configuration and
batches, recorder records and both Jacobians, native against the Python path of the
same tape to 1e-12 (the Python path is the reference; both are checked against exact
kinematics elsewhere, test_speed_paths). The C checker refuses bad programs with a
ValueError, whatever the integers. Without a C compiler (``CC=/bin/false make test``)
every test of the native path skips; where one runs, a missing or stale extension is a
failure (test_the_extension_is_built_and_current_where_a_compiler_exists). The fallback
test runs either way.
"""

import glob
import logging
import os
import random
import shutil
import subprocess
import sys
import sysconfig

from conftest import ROBOTS
import numpy as np
import pytest
from scrpe_ros.commands.bench import sweep_robot
import scrpe_ros.evaluation
from scrpe_ros.evaluation import native as native_path
from scrpe_ros.evaluation.compiled import CompiledModel, PoseRecord
from scrpe_ros.evaluation.jacobians import CompiledJacobian
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot, parse_robot
from scrpe_ros.symbolic.build import (build_compiled_model, build_error_jacobian,
                                      build_joint_jacobian)
import yaml

try:
    from scrpe_ros.evaluation import _native
    NATIVE_IMPORT_ERROR = ''
except ImportError as exc:
    _native = None
    NATIVE_IMPORT_ERROR = str(exc)

needs_native = pytest.mark.skipif(
    _native is None or os.environ.get(native_path.ENVIRONMENT, '').strip() == '0',
    reason='scrpe_ros.evaluation._native is not built (no C compiler), or SCRPE_NATIVE=0')
NAMES = sorted(os.path.basename(p)[:-5] for p in glob.glob(os.path.join(ROBOTS, '*.yaml')))
TOLERANCE = 1e-12


def c_compiler():
    """
    Return the C compiler setup.py builds with ($CC, else Python's), or None if none runs.

    ``CC=/bin/false make test`` is the documented run without one (docs/development.md).
    """
    command = (os.environ.get('CC') or sysconfig.get_config_var('CC') or 'cc').split()
    path = shutil.which(command[0]) if command else None
    if path is None:
        return None
    try:
        done = subprocess.run([path, '--version'], capture_output=True, timeout=60,
                              check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return path if done.returncode == 0 else None


def test_the_extension_is_built_and_current_where_a_compiler_exists():
    """Where the extension can be built, its absence is a failure, not 60 silent skips."""
    compiler = c_compiler()
    if compiler is None:
        pytest.skip('no C compiler runs ($CC, or the one Python was built with): the '
                    'Python path alone')
    assert _native is not None, (
        f'scrpe_ros.evaluation._native cannot be imported ({NATIVE_IMPORT_ERROR}) though '
        f'{compiler} is here: rebuild it (make install, or python setup.py build_ext --inplace)')
    source = os.path.join(os.path.dirname(scrpe_ros.__file__), 'evaluation', '_native.c')
    assert os.path.getmtime(_native.__file__) >= os.path.getmtime(source), (
        f'{_native.__file__} is older than {source}: rebuild it (make install, or '
        'python setup.py build_ext --inplace)')


def python_twin(model):
    """Return the same tape on the Python path."""
    if isinstance(model, CompiledJacobian):
        return CompiledJacobian(model.robot, model.order, model.wrt, model.tape,
                                model.joint_names, model.error_names, backend='python')
    return CompiledModel(model.robot, model.order, model.tape, model.joint_names,
                         model.error_names, backend='python')


def sample(robot, count=40, seed=5):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.5, 2.5, size=(count, robot.dof))
    full = rng.uniform(-1, 1, size=robot.layout.size) * 2e-3
    links = rng.uniform(-1, 1, size=robot.layout.link_shape) * 2e-3
    return q, [None, full, links]


def assert_close(ours, theirs):
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.shape == theirs.shape
    assert np.abs(ours - theirs).max() <= TOLERANCE


@pytest.fixture(scope='module', params=[(n, o) for n in NAMES for o in (1, 2)],
                ids=lambda p: f'{p[0]}-order{p[1]}')
def models(request):
    name, order = request.param
    native = build_compiled_model(load_robot(os.path.join(ROBOTS, name + '.yaml')), order)
    return native, python_twin(native)


@needs_native
def test_models_evaluate_alike(models):
    native, python = models
    assert (native.backend, python.backend) == ('native', 'python')
    q, error_sets = sample(native.robot)
    for errors in error_sets:
        T, dT = native.pose_and_delta(q, errors)
        for ours, theirs in zip((T, dT), python.pose_and_delta(q, errors)):
            assert_close(ours, theirs)
        # Not the same answer twice: the nominal pose is the exact one.
        assert np.abs(T - exact_pose(native.robot, q)).max() < 1e-12
        for k in (0, 7):
            for ours, theirs in zip(native.pose_and_delta(q[k], errors),
                                    python.pose_and_delta(q[k], errors)):
                assert_close(ours, theirs)
        for rows in (q, q[3], q[:1]):
            ours, theirs = native.evaluate(rows, errors), python.evaluate(rows, errors)
            for field in ('nominal', 'dT', 'corrected', 'rotation_vector',
                          'position_error', 'orientation_error'):
                assert_close(getattr(ours, field), getattr(theirs, field))
            for field in ('position_error', 'orientation_error'):  # np.float64 for one
                assert type(getattr(ours, field)) is type(getattr(theirs, field))


@needs_native
def test_native_dT_is_the_exact_perturbed_kinematics_to_its_order(models):
    """Not only the Python twin: T + dT against exact_pose, residual ~eps^2 / ~eps^3."""
    native, _ = models
    robot = native.robot
    rng = np.random.default_rng(9)
    q = rng.uniform(-2.5, 2.5, size=(12, robot.dof))
    direction = rng.uniform(-1, 1, size=robot.layout.size)   # links, base and tool
    residuals = []
    for eps in (1e-2, 1e-3, 1e-4):
        T, dT = native.pose_and_delta(q, eps * direction)
        assert np.abs(T - exact_pose(robot, q)).max() < 1e-12
        exact = exact_pose(robot, q, eps * direction)
        residuals.append(np.abs(T + dT - exact).max())
        one = native.evaluate(q[5], eps * direction)
        assert np.abs(one.nominal + one.dT - exact[5]).max() <= residuals[-1] + 1e-15
    ratio = 10.0 ** (native.order + 1)
    for big, small in zip(residuals, residuals[1:]):
        assert big / small == pytest.approx(ratio, rel=0.2), (native.order, residuals)


@needs_native
def test_recorders_record_alike(models):
    native, python = models
    q, error_sets = sample(native.robot, count=6)
    for errors in error_sets:
        ours, theirs = native.recorder(errors), python.recorder(errors)
        for row in q:
            a, b = ours(row.tolist()), theirs(row.tolist())
            assert type(a) is PoseRecord and len(a) == len(PoseRecord._fields)
            assert_close(a, b)
            assert_close(ours(row), b)  # an array of joint values as well
    # A recorder keeps its errors while the model evaluates others.
    fixed = native.recorder(error_sets[1])
    native.pose_and_delta(q[0], error_sets[2])
    assert_close(fixed(q[0].tolist()), python.recorder(error_sets[1])(q[0].tolist()))


#: Every robot's error Jacobian at order 2 (it depends on the errors) and joint Jacobian
#: at order 1, and the PUMA's the other way round (building all 28 takes 20 s).
JACOBIANS = ([(name, 2, build_error_jacobian) for name in NAMES]
             + [(name, 1, build_joint_jacobian) for name in NAMES]
             + [('puma600', 1, build_error_jacobian), ('puma600', 2, build_joint_jacobian)])


@needs_native
@pytest.mark.parametrize('name, order, build', JACOBIANS,
                         ids=[f'{n}-order{o}-{b.__name__[6:]}' for n, o, b in JACOBIANS])
def test_jacobians_agree(name, order, build):
    native = build(load_robot(os.path.join(ROBOTS, name + '.yaml')), order)
    python = python_twin(native)
    assert native.backend == 'native'
    q, error_sets = sample(native.robot, count=25)
    for errors in error_sets:
        ours = native.derivatives(q, errors)
        assert_close(ours, python.derivatives(q, errors))
        assert_close(native.derivatives(q[4], errors), python.derivatives(q[4], errors))
        assert np.abs(ours).max() > 1e-3


@needs_native
def test_a_long_chain_sizes_its_registers_from_the_program():
    """The 12-joint arm of the size sweep: no fixed register file, the same numbers."""
    robot = parse_robot('arm12', yaml.safe_load(sweep_robot(12)))
    native = build_compiled_model(robot, 2)
    python = python_twin(native)
    q, error_sets = sample(robot, count=70)      # more rows than one block
    for ours, theirs in zip(native.pose_and_delta(q, error_sets[1]),
                            python.pose_and_delta(q, error_sets[1])):
        assert_close(ours, theirs)
    assert np.abs(native.pose_and_delta(q)[0] - exact_pose(robot, q)).max() < 1e-12


@needs_native
def test_shape_errors_are_the_python_paths():
    native = build_compiled_model(load_robot(os.path.join(ROBOTS, 'planar3.yaml')), 1)
    python = python_twin(native)
    for q, errors in ((np.zeros(4), None), (np.zeros((2, 2)), None),
                      (np.zeros((1, 2, 3)), None), (np.zeros(3), np.zeros(7))):
        messages = []
        for model in (native, python):
            with pytest.raises(ValueError) as caught:
                model.pose_and_delta(q, errors)
            messages.append(str(caught.value))
        assert messages[0] == messages[1] and 'shape' in messages[0]


@needs_native
def test_any_array_like_input_is_taken_as_the_python_path_takes_it():
    native = build_compiled_model(load_robot(os.path.join(ROBOTS, 'stanford.yaml')), 2)
    python = python_twin(native)
    q, error_sets = sample(native.robot, count=12)
    wide = np.repeat(q, 2, axis=1)[:, ::2]        # a strided view
    inputs = [(q.tolist(), error_sets[1].tolist()), (np.asfortranarray(q), error_sets[2]),
              (wide, error_sets[1][::-1].copy()[::-1]), (np.round(q).astype(int), None),
              (q[5].tolist(), error_sets[2].tolist())]
    for rows, errors in inputs:
        for ours, theirs in zip(native.pose_and_delta(rows, errors),
                                python.pose_and_delta(rows, errors)):
            assert_close(ours, theirs)


@needs_native
def test_threads_with_different_errors_get_their_own_numbers():
    """The error stage is set right before the program runs: no thread sees another's."""
    import threading
    native = build_compiled_model(load_robot(os.path.join(ROBOTS, 'puma600.yaml')), 2)
    q, error_sets = sample(native.robot, count=16)
    expected = [python_twin(native).pose_and_delta(q, e)[1] for e in error_sets]
    wrong = []

    def work(k):
        for step in range(300):
            pick = step % 16 if step % 2 else slice(None)
            dT = native.pose_and_delta(q[pick], error_sets[k])[1]
            if np.abs(dT - expected[k][pick]).max() > TOLERANCE:
                wrong.append((k, step))
    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not wrong


def program(code, constants=(1.0,), uniforms=0, inputs=1, slots=4, outputs=(3,)):
    return _native.Program(code=list(code), constants=list(constants), uniforms=uniforms,
                           inputs=inputs, slots=slots, outputs=list(outputs))


OP = native_path.OPCODES


@needs_native
def test_the_opcodes_are_those_of_the_extension():
    assert native_path.OPCODES == _native.OPCODES


@needs_native
def test_a_good_program_runs():
    # slot 0: 1.0, slot 1: x, slot 2 = x + 1, slot 3 = (x + 1) * x
    p = program([OP['add'], 2, 1, 0, -1, OP['mul'], 3, 2, 1, -1])
    assert _native.run(p, [], [3.0]) == (12.0,)


@needs_native
@pytest.mark.parametrize('code, why', [
    ([99, 2, 1, 0, -1], 'unknown opcode'),
    ([-1, 2, 1, 0, -1], 'unknown opcode'),
    ([OP['add'], 2, 1, 4, -1], 'bad operand'),
    ([OP['add'], 2, -1, 0, -1], 'bad operand'),
    ([OP['add'], 4, 1, 0, -1], 'writes slot'),
    ([OP['add'], 0, 1, 0, -1], 'writes slot'),        # a constant
    ([OP['sin'], 2, 1, 0, -1], 'bad operand'),        # unary with a second operand
    ([OP['add'], 2, 1, -1, -1], 'bad operand'),       # binary with one
    ([OP['sincos'], 2, 1, -1, 0], 'bad operand'),     # second result into a constant
    ([OP['add'], 2, 1, 0], '5 integers'),
])
def test_bad_programs_are_refused(code, why):
    with pytest.raises(ValueError, match=why):
        program(code)


@needs_native
def test_bad_layouts_are_refused():
    with pytest.raises(ValueError, match='output'):
        program([OP['add'], 2, 1, 0, -1], outputs=[4])
    with pytest.raises(ValueError, match='slot counts'):
        program([], inputs=9)
    with pytest.raises(ValueError, match='no integer'):
        program([OP['add'], 2, 1, 0, 'x'])
    with pytest.raises(ValueError, match='no float'):
        program([], constants=['1'])
    early = program([], constants=[], inputs=1, slots=1, outputs=[0, 0])
    late = program([], uniforms=1, inputs=1, slots=3, outputs=[2])
    with pytest.raises(ValueError, match='uniforms'):
        _native.Model(early, program([]), False, None, None)
    with pytest.raises(ValueError, match='24 outputs'):
        _native.Model(program([], constants=[], slots=1, outputs=[0]), late, True,
                      None, None)


#: Operand roles per opcode (unused, read, written), as the C checker has them.
ROLES = {'copy': 'r--', 'neg': 'r--', 'add': 'rr-', 'mul': 'rr-', 'div': 'rr-',
         'pow': 'rr-', 'sin': 'r--', 'cos': 'r--', 'sincos': 'r-w', 'muladd': 'rrr',
         'mul3': 'rrr'}


def random_program(rng):
    """Return a valid random program, half the time with one integer broken."""
    slots = rng.randint(3, 6)
    code = []
    for _ in range(rng.randint(1, 6)):
        name = rng.choice(sorted(ROLES))
        code += [OP[name], rng.randint(1, slots - 1)]
        code += [rng.randint(0, slots - 1) if role == 'r' else rng.randint(1, slots - 1)
                 if role == 'w' else -1 for role in ROLES[name]]
    if rng.random() < 0.5:
        code[rng.randrange(len(code))] = rng.randint(-3, slots + 3)
    return code, slots


@needs_native
def test_no_program_reads_or_writes_outside_its_registers():
    """Random programs, valid or one integer off: each runs or is refused (no crash)."""
    rng = random.Random(7)
    ran = refused = 0
    for _ in range(3000):
        code, slots = random_program(rng)
        try:
            p = program(code, slots=slots, outputs=[rng.randint(0, slots - 1)])
        except ValueError:
            refused += 1
            continue
        result = _native.run(p, [], [0.5])
        assert len(result) == 1
        ran += 1
    assert ran > 1000 and refused > 300


def test_the_python_path_runs_and_says_so_once(monkeypatch, caplog):
    """SCRPE_NATIVE=0 or an extension that cannot be imported: the Python path, one warning."""
    robot = load_robot(os.path.join(ROBOTS, 'puma600.yaml'))
    q, error_sets = sample(robot, count=8)
    reference = build_compiled_model(robot, 2)

    def unimportable(patch):
        patch.delenv('SCRPE_NATIVE', raising=False)
        patch.setitem(sys.modules, 'scrpe_ros.evaluation._native', None)
        patch.delattr(scrpe_ros.evaluation, '_native', raising=False)

    for cause, arrange in (('SCRPE_NATIVE=0', lambda p: p.setenv('SCRPE_NATIVE', '0')),
                           ('no native evaluation', unimportable)):
        with monkeypatch.context() as patch:
            patch.setattr(native_path, '_said', False)
            arrange(patch)
            caplog.clear()
            with caplog.at_level(logging.WARNING, logger='scrpe_ros.evaluation.native'):
                models = [python_twin(reference)] + [CompiledModel(
                    robot, 2, reference.tape, reference.joint_names,
                    reference.error_names) for _ in range(2)]
                jacobian = build_error_jacobian(robot, 1)
                assert {m.backend for m in models[1:] + [jacobian]} == {'python'}
                for model in models[1:]:
                    for errors in error_sets:
                        for ours, theirs in zip(model.pose_and_delta(q, errors),
                                                reference.pose_and_delta(q, errors)):
                            assert_close(ours, theirs)
            said = [r.getMessage() for r in caplog.records
                    if r.name == 'scrpe_ros.evaluation.native']
            assert len(said) == 1 and cause in said[0] and 'Python path' in said[0]


def test_the_note_stays_off_standard_error(tmp_path):
    """Without logging configured the command line prints only what it did (contract)."""
    env = dict(os.environ, SCRPE_NATIVE='0')
    done = subprocess.run([sys.executable, '-m', 'scrpe_ros.cli', 'evaluate', 'planar3',
                           '--joints', '40', '20', '-70', '--no-cache'],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0 and done.stderr == '', done.stderr
    assert 'nominal:' in done.stdout


def test_backend_python_is_the_python_path_and_native_needs_the_extension(monkeypatch):
    robot = load_robot(os.path.join(ROBOTS, 'planar3.yaml'))
    reference = build_compiled_model(robot, 1)
    twin = python_twin(reference)
    assert twin.backend == 'python'
    with pytest.raises(ValueError, match='backend must be one of'):
        CompiledModel(robot, 1, reference.tape, reference.joint_names,
                      reference.error_names, backend='fortran')
    monkeypatch.setenv('SCRPE_NATIVE', '0')
    monkeypatch.setattr(native_path, '_said', True)
    with pytest.raises(ValueError, match='native path is not available'):
        CompiledModel(robot, 1, reference.tape, reference.joint_names,
                      reference.error_names, backend='native')


HOSTILE = {
    'inf': ([np.inf, 0.0, 0.0], 'joint values must be finite, got inf'),
    '-inf': ([0.0, -np.inf, 0.0], 'joint values must be finite, got -inf'),
    'nan': (np.array([0.0, 0.0, np.nan]), 'joint values must be finite, got nan'),
    'object': (np.array([0.1, 0.2, 0.3], dtype=object),
               'joint values must be real numbers, not Python objects'),
    'str': (['0.1', '0.2', '0.3'], 'joint values must be real numbers, not text'),
    'complex': (np.array([0.1 + 1j, 0.2, 0.3]),
                'joint values must be real numbers, not complex numbers'),
    'None': ([None, 0.0, 0.0], 'joint values must be real numbers, not Python objects'),
}


@needs_native
@pytest.mark.parametrize('case', sorted(HOSTILE))
def test_hostile_joint_values_get_one_refusal_on_both_paths(case):
    native = build_compiled_model(load_robot(os.path.join(ROBOTS, 'planar3.yaml')), 2)
    python = python_twin(native)
    q, message = HOSTILE[case]
    calls = {'evaluate': lambda m: m.evaluate(q), 'pose_and_delta': lambda m: m.pose_and_delta(q),
             'batch': lambda m: m.evaluate(np.array([q] * 3) if case != 'str' else [q] * 3),
             'records': lambda m: m.records([q, q]), 'recorder': lambda m: m.recorder()(q)}
    for name, call in calls.items():
        for model in (native, python):
            with pytest.raises(ValueError) as caught:
                call(model)
            assert str(caught.value) == message, (name, model.backend)


@needs_native
@pytest.mark.parametrize('q', [[0.1, 0.2, 0.3, 0.4], [0.1, 0.2], [[0.1, 0.2, 0.3]],
                               np.zeros(4)], ids=['N+1', 'N-1', 'nested', 'array N+1'])
def test_a_recorder_takes_n_joint_values_on_both_paths(q):
    native = build_compiled_model(load_robot(os.path.join(ROBOTS, 'planar3.yaml')), 2)
    for model in (native, python_twin(native)):
        with pytest.raises(ValueError, match=r'^record\(q\) takes 3 joint values$'):
            model.recorder()(q)
    # Ints, bools and NumPy scalars are real numbers: the same record as floats.
    record = native.recorder()([0.0, 0.5, 1.0])
    for model in (native, python_twin(native)):
        for same in ([0, np.float32(0.5), True], (0.0, 0.5, 1.0), np.array([0, 0.5, 1])):
            assert_close(model.recorder()(same), record)
