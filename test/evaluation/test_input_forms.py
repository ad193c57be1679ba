# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Every form of joint values and errors a caller passes gives the same bits.

Lists and tuples, rows and columns of 2D arrays (C and Fortran order), strided and
reversed views, float32 and integer arrays, errors as the full vector or as the link
errors (N, 5) in each of those forms, and a model bound to its errors once
(``model.bind(errors)``): each gives, bit for bit, what the contiguous float64 form
gives, on the native path and on the Python path, and one configuration gives the
Python path's bits on the native path. The values are float32 numbers (exact in
float64), so that a float32 form holds the very numbers of the reference.
"""

import os

from conftest import ROBOTS
import numpy as np
import pytest
from scrpe_ros.evaluation.compiled import CompiledModel
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.symbolic.build import build_compiled_model

try:
    from scrpe_ros.evaluation import _native
except ImportError:
    _native = None

FIELDS = ('nominal', 'dT', 'corrected', 'rotation_vector', 'position_error',
          'orientation_error')


def exact32(values) -> np.ndarray:
    """``values`` rounded to float32, as float64 (the same numbers in both)."""
    return np.asarray(values, dtype=np.float32).astype(float)


def single_forms(q: np.ndarray) -> dict:
    """Forms of one configuration q (N,), each holding q's numbers."""
    n = len(q)
    batch = np.stack([q * 0.5, q, q * 0.25])
    wide = np.zeros((3, 2 * n))
    wide[1, ::2] = q
    columns = np.ascontiguousarray(batch.T)  # (N, 3): q is its column 1
    return {'contiguous': q, 'list': q.tolist(), 'tuple': tuple(q.tolist()),
            'row of a 2D array': batch[1],
            'row of a Fortran-ordered array': np.asfortranarray(batch)[1],
            'column of a 2D array': columns[:, 1], 'strided view': wide[1, ::2],
            'reversed view': q[::-1].copy()[::-1], 'float32': q.astype(np.float32),
            'float32 view': np.stack([q, q]).astype(np.float32)[1]}


def batch_forms(q: np.ndarray) -> dict:
    """Forms of a batch q (M, N), each holding q's numbers."""
    wide = np.zeros((q.shape[0], 2 * q.shape[1]))
    wide[:, 1::2] = q
    return {'contiguous': q, 'list of lists': q.tolist(),
            'Fortran order': np.asfortranarray(q), 'transposed': np.ascontiguousarray(q.T).T,
            'strided view': wide[:, 1::2], 'float32': q.astype(np.float32),
            'rows of a larger batch': np.vstack([q, q])[:q.shape[0]]}


def error_forms(robot, full: np.ndarray, links: np.ndarray) -> dict:
    """(form, the full vector it stands for) of the errors."""
    padded = np.zeros((3, robot.layout.size))
    padded[1] = full
    vector = robot.error_vector(links)
    return {'full vector': (full, full), 'list': (full.tolist(), full),
            'tuple': (tuple(full.tolist()), full), 'float32': (full.astype(np.float32), full),
            'row of a 2D array': (padded[1], full), 'strided view': (
                np.repeat(full, 2)[::2], full),
            'links (N, 5)': (links, vector), 'links as lists': (links.tolist(), vector),
            'links in Fortran order': (np.asfortranarray(links), vector),
            'links float32': (links.astype(np.float32), vector),
            'links as a view': (np.hstack([links, links])[:, 5:], vector),
            'None': (None, robot.layout.zero_vector())}


def same_bits(ours, theirs, what) -> None:
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.dtype == theirs.dtype == np.float64, what
    assert ours.shape == theirs.shape and ours.tobytes() == theirs.tobytes(), what


def same_results(ours, theirs, what) -> None:
    """Two results of one call (a tuple of arrays, an EvaluationResult or an array)."""
    if hasattr(theirs, 'nominal'):
        for field in FIELDS:
            same_bits(getattr(ours, field), getattr(theirs, field), f'{what}: {field}')
    elif isinstance(theirs, tuple) and not hasattr(theirs, '_fields'):
        for k, (a, b) in enumerate(zip(ours, theirs)):
            same_bits(a, b, f'{what}: {k}')
    else:
        same_bits(ours, theirs, what)


@pytest.fixture(scope='module', params=[('puma600', 2), ('stanford', 2), ('planar3', 1)],
                ids=lambda p: f'{p[0]}-order{p[1]}')
def models(request):
    """Return the native model (where built) and the Python path of the same tape."""
    name, order = request.param
    model = build_compiled_model(load_robot(os.path.join(ROBOTS, name + '.yaml')), order)
    python = CompiledModel(model.robot, model.order, model.tape, model.joint_names,
                           model.error_names, backend='python')
    return [m for m in (model, python) if m.backend == 'native' or m is python]


@pytest.fixture(scope='module')
def case(models):
    robot = models[0].robot
    rng = np.random.default_rng(31)
    q = exact32(rng.uniform(-2.5, 2.5, size=(9, robot.dof)))
    full = exact32(rng.uniform(-1, 1, size=robot.layout.size) * 2e-3)
    links = exact32(rng.uniform(-1, 1, size=robot.layout.link_shape) * 2e-3)
    return q, full, links


def test_every_form_of_one_configuration_gives_the_contiguous_bits(models, case):
    q, full, links = case
    for model in models:
        for name, form in single_forms(q[4]).items():
            for call in ('pose_and_delta', 'evaluate'):
                same_results(getattr(model, call)(form, full),
                             getattr(model, call)(q[4], full), f'{model.backend} {call} {name}')
            same_bits(model.recorder(full)(form), model.recorder(full)(q[4]),
                      f'{model.backend} recorder {name}')
    # And the native path gives the Python path's bits for one configuration.
    for call in ('pose_and_delta', 'evaluate'):
        same_results(getattr(models[0], call)(q[4], full), getattr(models[-1], call)(q[4], full),
                     f'{call}: native against Python')


def test_every_form_of_a_batch_gives_the_contiguous_bits(models, case):
    q, full, _ = case
    for model in models:
        for name, form in batch_forms(q).items():
            for call in ('pose_and_delta', 'evaluate', 'records'):
                same_results(getattr(model, call)(form, full), getattr(model, call)(q, full),
                             f'{model.backend} {call} {name}')
    # Each row of a native batch has the bits of that row alone as a batch (whatever
    # its place in a block, full blocks or the rest), and the Python path's call on
    # that row to rounding: a batch takes sin and cos from the block path's own
    # vectorised kernel (within an ulp of libm's), one configuration from libm.
    native, python = models[0], models[-1]
    width = getattr(native._native, 'width', 64)    # rows per block: a full one, a rest
    many = np.vstack([q] * (width // len(q) + 2))
    T, dT = native.pose_and_delta(batch_forms(many)['list of lists'], full)
    for k in range(len(many)):
        alone = native.pose_and_delta(many[k:k + 1], full)
        same_results((T[k], dT[k]), (alone[0][0], alone[1][0]), f'row {k} alone')
        for ours, theirs in zip((T[k], dT[k]), python.pose_and_delta(many[k], full)):
            assert np.abs(ours - theirs).max() <= 1e-14, f'row {k} against Python'


def test_every_form_of_the_errors_gives_the_full_vectors_bits(models, case):
    q, full, links = case
    robot = models[0].robot
    for model in models:
        for name, (form, vector) in error_forms(robot, full, links).items():
            for rows in (q[2], q):
                for call in ('pose_and_delta', 'evaluate'):
                    same_results(getattr(model, call)(rows, form),
                                 getattr(model, call)(rows, vector),
                                 f'{model.backend} {call} errors {name}')
            same_bits(model.recorder(form)(q[2]), model.recorder(vector)(q[2]),
                      f'{model.backend} recorder errors {name}')


def test_a_bound_model_gives_the_models_bits(models, case):
    q, full, links = case
    robot = models[0].robot
    for model in models:
        for name, (form, vector) in error_forms(robot, full, links).items():
            bound = model.bind(form)
            same_bits(bound.errors, vector, f'{model.backend} bound errors {name}')
            for qname, rows in list(single_forms(q[6]).items()) + [('batch', q)]:
                for call in ('pose_and_delta', 'evaluate'):
                    same_results(getattr(bound, call)(rows), getattr(model, call)(
                        q[6] if qname != 'batch' else q, vector),
                        f'{model.backend} bound {call} {name} {qname}')
            same_bits(bound.records(q), model.records(q, vector), f'bound records {name}')
            same_bits(bound.recorder()(q[6]), model.recorder(vector)(q[6]),
                      f'bound recorder {name}')
        # Bound once: the caller's array may change afterwards, the model does not.
        mine = full.copy()
        bound = model.bind(mine)
        mine[:] = 0.0
        same_results(bound.pose_and_delta(q[1]), model.pose_and_delta(q[1], full),
                     f'{model.backend}: bound errors are a copy')
        with pytest.raises(ValueError):
            bound.errors[0] = 1.0
    # Between bound calls, calls at other errors: each keeps its own numbers.
    for model in models:
        bound = model.bind(full)
        first = bound.pose_and_delta(q[3])
        model.pose_and_delta(q[3], links)
        same_results(bound.pose_and_delta(q[3]), first, f'{model.backend}: interleaved')


def test_bad_forms_get_the_python_paths_refusals(models, case):
    q, full, _ = case
    robot = models[0].robot
    bad_joints = [q[0].tolist()[:-1], [float('nan')] + q[0].tolist()[1:],
                  q[0].astype(np.complex128), np.full(robot.dof, np.inf, dtype=np.float32),
                  ['a'] * robot.dof, q[:, :-1]]
    bad_errors = [full[:-1], full.tolist()[:-1], np.zeros((robot.dof, 4)),
                  [[0.0] * 4] * robot.dof]
    for model in models:
        messages = []
        for joints in bad_joints:
            with pytest.raises(ValueError) as refused:
                model.pose_and_delta(joints, full)
            messages.append(str(refused.value))
            with pytest.raises(ValueError):
                model.bind(full).pose_and_delta(joints)
        for errors in bad_errors:
            for call in (lambda: model.pose_and_delta(q[0], errors),
                         lambda: model.bind(errors)):
                with pytest.raises(ValueError) as refused:
                    call()
                messages.append(str(refused.value))
        model.messages = messages
    assert models[0].messages == models[-1].messages
