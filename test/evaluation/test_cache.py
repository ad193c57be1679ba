# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The model cache: hits, and every way an entry can be bad, end in the right model."""

import json
import os
import threading

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros import model_loading
from scrpe_ros.evaluation import cache
from scrpe_ros.evaluation.compiled import CompiledModel, evaluate_exact, model_names
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.symbolic import cached_models
import scrpe_ros.symbolic.build
from scrpe_ros.symbolic.build import build_compiled_model

Q = np.radians([40.0, 20.0, -70.0])
ERRORS = np.array([[1e-3, 0.0, 1e-3, 0.0, 5e-4]] * 3)


@pytest.fixture(scope='module')
def planar():
    return load_robot(robot_path('planar3'))


@pytest.fixture(autouse=True)
def seeded_self_check(monkeypatch):
    """Make the self-check's random draws repeatable (it uses fresh entropy)."""
    monkeypatch.setattr(cache, 'self_check_rng', lambda: np.random.default_rng(11))


class Warnings(list):
    """A ``warn`` callable that keeps the lines."""

    def __call__(self, message):
        self.append(message)


def entries(directory, kind='compiled'):
    return sorted(p for p in os.listdir(directory) if p.startswith(kind + '-'))


def rewrite(path, change, checksum=True):
    """Apply change(entry) to a cache file; recompute its checksum (a careful forger)."""
    with open(path, encoding='utf-8') as stream:
        entry = json.load(stream)
    change(entry)
    if checksum:
        entry['checksum'] = cache.hashlib.sha256(
            cache._canonical(entry['payload'])).hexdigest()
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(entry, stream)


def assert_right_model(model, robot, order=2):
    """Check the numbers against a model built now and exact kinematics."""
    fresh = build_compiled_model(robot, order).evaluate(Q, ERRORS)
    ours = model.evaluate(Q, ERRORS)
    assert np.abs(ours.dT - fresh.dT).max() < 1e-15
    exact = evaluate_exact(robot, Q, ERRORS)
    assert np.abs(ours.dT - exact.dT).max() < (1e-7 if order == 2 else 1e-4)


def stored(robot, directory, order=2):
    warnings = Warnings()
    model_loading.load_compiled_model(robot, order, cache_dir=str(directory), warn=warnings)
    assert warnings == []
    (name,) = entries(directory)
    return os.path.join(directory, name)


def test_hit_does_not_rebuild(planar, tmp_path, monkeypatch):
    stored(planar, tmp_path)

    def no_build(*args, **kwargs):
        raise AssertionError('built although cached')

    monkeypatch.setattr(scrpe_ros.symbolic.build, 'build_compiled_model', no_build)
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert warnings == []
    assert_right_model(model, planar)


def test_symbolic_hit_does_not_derive(planar, tmp_path, monkeypatch):
    first = model_loading.load_symbolic_model(planar, 1, 'fast', cache_dir=str(tmp_path))
    import scrpe_ros.symbolic.model

    def no_derive(*args, **kwargs):
        raise AssertionError('derived although cached')

    monkeypatch.setattr(scrpe_ros.symbolic.model, 'derive_error_model', no_derive)
    warnings = Warnings()
    loaded = model_loading.load_symbolic_model(planar, 1, 'fast', cache_dir=str(tmp_path),
                                               warn=warnings)
    assert warnings == []
    assert loaded.dT1 == first.dT1 and loaded.T0N == first.T0N and loaded.A == first.A
    assert loaded.delta_A == first.delta_A and loaded.dT2 is None
    # The symbols keep their assumptions (the printers and subs rely on equality).
    assert {s.name: s.is_real for s in loaded.dT1.free_symbols} == \
        {s.name: s.is_real for s in first.dT1.free_symbols}


@pytest.mark.parametrize('damage, reason', [
    (lambda raw: raw[:len(raw) // 2], 'not valid JSON'),
    (lambda raw: b'\x00\xff garbage', 'not valid JSON'),
    (lambda raw: raw.replace(b'"payload"', b'"payloat"'), 'not a scrpe_ros cache entry'),
    (lambda raw: raw.replace(b'"theta1"', b'"theta2"', 1), 'checksum mismatch'),
], ids=['truncated', 'corrupt', 'wrong layout', 'edited without checksum'])
def test_damaged_entry_is_replaced(planar, tmp_path, damage, reason):
    path = stored(planar, tmp_path)
    with open(path, 'rb') as stream:
        raw = stream.read()
    with open(path, 'wb') as stream:
        stream.write(damage(raw))
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and reason in warnings[0] and path in warnings[0]
    assert_right_model(model, planar)
    # The fresh model replaced the entry: the next load is a clean hit.
    again = Warnings()
    model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=again)
    assert again == []


def test_entry_of_another_version_is_rejected(planar, tmp_path):
    path = stored(planar, tmp_path)

    def older(entry):
        entry['format'] = cache.FORMAT_VERSION + 1

    rewrite(path, older)
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'format' in warnings[0]
    assert_right_model(model, planar)

    def other_key(entry):
        entry['key'] = '0' * 64

    rewrite(path, other_key)
    warnings = Warnings()
    model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'another robot' in warnings[0]


def test_key_covers_what_changes_the_model(planar, monkeypatch):
    key = cache.entry_key(planar, 'compiled', 2)[0]
    assert cache.entry_key(planar, 'compiled', 1)[0] != key
    assert cache.entry_key(planar, 'symbolic', 2, 'fast')[0] != \
        cache.entry_key(planar, 'symbolic', 2, 'full')[0]
    longer = type(planar)(name=planar.name, joints=(
        type(planar.joints[0])(**{**planar.joints[0].__dict__, 'a': 0.6}),)
        + planar.joints[1:])
    assert cache.entry_key(longer, 'compiled', 2)[0] != key
    # The robot's name and units do not change the model, so they share the entry.
    renamed = type(planar)(name='other', joints=planar.joints, length_unit='m')
    assert cache.entry_key(renamed, 'compiled', 2)[0] == key
    monkeypatch.setattr(cache, 'package_version', lambda: '999.0')
    assert cache.entry_key(planar, 'compiled', 2)[0] != key


def _tamper_number(tree, smallest=0.0):
    """
    Change the first non-trivial constant of a tape tree in place; True if done.

    Constants below ``smallest`` in size (rounding left by the derivation) are passed.
    """
    if tree[0] == 'n' and abs(tree[1]) not in (0.0, 0.5, 1.0) and abs(tree[1]) > smallest:
        tree[1] *= 1.01
        return True
    return tree[0] not in ('s', 'n') and any(
        _tamper_number(arg, smallest) for arg in tree[1:] if isinstance(arg, list))


@pytest.mark.parametrize('order', [1, 2])
def test_tampered_coefficient_is_caught_by_the_self_check(planar, tmp_path, order):
    path = stored(planar, tmp_path, order)
    touched = []

    def tamper(entry):
        for target, tree in entry['payload']['tape']['temps']:
            if _tamper_number(tree):
                touched.append(target)
                return

    rewrite(path, tamper)
    assert touched
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, order, cache_dir=str(tmp_path),
                                              warn=warnings)
    assert len(warnings) == 1 and 'self-check failed' in warnings[0]
    assert_right_model(model, planar, order)


def test_tampered_second_order_term_is_caught(planar, tmp_path):
    """A change that only moves dT(2) (a product of two errors) is seen too."""
    path = stored(planar, tmp_path, 2)

    errors = set(model_names(planar)[1])
    degrees = {}

    def degree(tree):
        """Degree of a tree in the errors (temporaries count as what they stand for)."""
        kind = tree[0]
        if kind == 's':
            return 1 if tree[1] in errors else degrees.get(tree[1], 0)
        if kind == 'n':
            return 0
        if kind == '+':
            return max(degree(arg) for arg in tree[1:])
        if kind == '*':
            return sum(degree(arg) for arg in tree[1:])
        if kind == '^':
            return degree(tree[1]) * tree[2]
        return 0 if degree(tree[1]) == 0 else 99

    def rounding_noise(tree):
        # CSE leaves products such as 4.8e-18 * Dtheta1^2: tampering them moves nothing.
        return any(arg[0] == 'n' and abs(arg[1]) < 1e-12 for arg in tree[1:])

    def find(tree):
        """Scale the first product of two factors linear in the errors."""
        if (tree[0] == '*' and sorted(degree(arg) for arg in tree[1:])[-2:] == [1, 1]
                and degree(tree) == 2 and not rounding_noise(tree)):
            tree.insert(1, ['n', 1.01])
            return True
        return tree[0] not in ('s', 'n') and any(
            find(arg) for arg in tree[1:] if isinstance(arg, list))

    def tamper(entry):
        tape = entry['payload']['tape']
        for name, tree in tape['temps']:
            if find(tree):
                return
            degrees[name] = degree(tree)
        if not any(find(tree) for tree in tape['outputs']):
            raise AssertionError('no product of two errors on the tape')

    rewrite(path, tamper)
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'dT(2)' in warnings[0]
    assert_right_model(model, planar)


JACOBIANS = {'errors': model_loading.load_error_jacobian,
             'joints': model_loading.load_joint_jacobian}


def assert_right_jacobian(jacobian, robot, order, wrt):
    """Check the derivatives against those of a Jacobian built now."""
    build = getattr(scrpe_ros.symbolic.build, f'build_{wrt[:-1]}_jacobian')
    fresh = build(robot, order).derivatives(Q, ERRORS)
    assert np.abs(jacobian.derivatives(Q, ERRORS) - fresh).max() < 1e-14


@pytest.mark.parametrize('wrt', sorted(JACOBIANS))
@pytest.mark.parametrize('order', [1, 2])
def test_jacobian_hit_does_not_derive(planar, tmp_path, monkeypatch, wrt, order):
    first = JACOBIANS[wrt](planar, order, cache_dir=str(tmp_path))
    assert len(entries(tmp_path, f'{wrt}-jacobian')) == 1
    assert len(entries(tmp_path)) == 1  # the compiled model it is checked against

    def refuse(*args):
        raise AssertionError('derived although cached')

    monkeypatch.setattr(scrpe_ros.symbolic.build, f'build_{wrt[:-1]}_jacobian', refuse)
    monkeypatch.setattr(scrpe_ros.symbolic.build, 'build_compiled_model', refuse)
    warnings = Warnings()
    loaded = JACOBIANS[wrt](planar, order, cache_dir=str(tmp_path), warn=warnings)
    assert warnings == []
    assert (loaded.wrt, loaded.order, loaded.columns) == (wrt, order, first.columns)
    assert np.abs(loaded.derivatives(Q, ERRORS) - first.derivatives(Q, ERRORS)).max() == 0


@pytest.mark.parametrize('wrt', sorted(JACOBIANS))
@pytest.mark.parametrize('order', [1, 2])
def test_tampered_jacobian_is_caught_by_its_check(planar, tmp_path, wrt, order):
    JACOBIANS[wrt](planar, order, cache_dir=str(tmp_path))
    (name,) = entries(tmp_path, f'{wrt}-jacobian')
    touched = []

    def tamper(entry):
        tape = entry['payload']['tape']
        for tree in [t for _, t in tape['temps']] + tape['outputs']:
            if _tamper_number(tree, smallest=1e-6):
                touched.append(tree)
                return

    rewrite(os.path.join(tmp_path, name), tamper)
    assert touched
    warnings = Warnings()
    jacobian = JACOBIANS[wrt](planar, order, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'self-check failed' in warnings[0], warnings
    assert_right_jacobian(jacobian, planar, order, wrt)


def test_tampered_error_dependence_of_the_jacobian_is_caught(planar, tmp_path):
    """The second-order error Jacobian depends on the errors: a change there is seen."""
    model_loading.load_error_jacobian(planar, 2, cache_dir=str(tmp_path))
    (name,) = entries(tmp_path, 'errors-jacobian')
    errors = {f'D{k}{i}' for i in (1, 2, 3) for k in ('theta', 'd', 'a', 'alpha', 'beta')}

    def find(tree):
        if tree[0] == '*' and any(arg[0] == 's' and arg[1] in errors for arg in tree[1:]):
            tree.insert(1, ['n', 1.01])
            return True
        return tree[0] not in ('s', 'n') and any(
            find(arg) for arg in tree[1:] if isinstance(arg, list))

    def tamper(entry):
        tape = entry['payload']['tape']
        if not any(find(tree) for tree in [t for _, t in tape['temps']] + tape['outputs']):
            raise AssertionError('no error-dependent product on the tape')

    rewrite(os.path.join(tmp_path, name), tamper)
    warnings = Warnings()
    jacobian = model_loading.load_error_jacobian(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'self-check failed' in warnings[0], warnings
    assert_right_jacobian(jacobian, planar, 2, 'errors')


def test_jacobian_entry_of_another_kind_is_rejected(planar, tmp_path):
    """A joint Jacobian's payload under the error Jacobian's name is not used."""
    model_loading.load_joint_jacobian(planar, 1, cache_dir=str(tmp_path))
    model_loading.load_error_jacobian(planar, 1, cache_dir=str(tmp_path))
    (joints,) = entries(tmp_path, 'joints-jacobian')
    (errors,) = entries(tmp_path, 'errors-jacobian')
    with open(os.path.join(tmp_path, joints), encoding='utf-8') as stream:
        payload = json.load(stream)['payload']
    rewrite(os.path.join(tmp_path, errors), lambda entry: entry.update(payload=payload))
    warnings = Warnings()
    jacobian = model_loading.load_error_jacobian(planar, 1, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'does not describe this Jacobian' in warnings[0]
    assert_right_jacobian(jacobian, planar, 1, 'errors')


def test_tampered_symbolic_entry_is_caught(planar, tmp_path):
    first = model_loading.load_symbolic_model(planar, 2, 'fast', cache_dir=str(tmp_path))
    (name,) = entries(tmp_path, 'symbolic')

    def swap(tree):
        if tree == ['s', 'Da2']:
            tree[1] = 'Da3'
            return True
        return tree[0] not in ('s', 'i', 'q', 'f', 'pi') and any(swap(a) for a in tree[1:])

    def tamper(entry):
        assert any(swap(tree) for tree in entry['payload']['dT1'])

    rewrite(os.path.join(tmp_path, name), tamper)
    warnings = Warnings()
    model = model_loading.load_symbolic_model(planar, 2, 'fast', cache_dir=str(tmp_path),
                                              warn=warnings)
    assert len(warnings) == 1 and 'self-check failed: dT(1)' in warnings[0]
    assert model.dT1 == first.dT1


@pytest.mark.parametrize('node', [
    ['s', '__import__'],
    ['s', "__import__('os').system('touch PWNED')"],
    ['eval', ['n', 1.0]],
    ['n', 'os.system("touch PWNED")'],
    ['^', ['s', 'theta1'], 10 ** 6],
], ids=['name', 'code as name', 'unknown kind', 'string number', 'huge power'])
def test_code_injection_in_a_tape_is_rejected(planar, tmp_path, node, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = stored(planar, tmp_path)

    def inject(entry):
        entry['payload']['tape']['temps'][0][1] = ['+', node, ['n', 0.0]]

    rewrite(path, inject)
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'rejected' in warnings[0]
    assert not os.path.exists(tmp_path / 'PWNED')
    assert_right_model(model, planar)


@pytest.mark.parametrize('node', [
    ['s', '__import__'], ['Function', ['s', 'theta1']], ['f', 'nan'], ['q', 1, 0],
    ['i', True],
], ids=['name', 'unknown kind', 'string float', 'zero denominator', 'bool'])
def test_code_injection_in_a_symbolic_tree_is_rejected(planar, node):
    symbols = {'theta1': object()}
    with pytest.raises(cache.CacheError):
        cached_models.sympy_from_tree(['+', node, ['i', 1]], symbols)


def test_unwritable_directory_costs_one_warning(planar, tmp_path):
    blocker = tmp_path / 'a-file'
    blocker.write_text('not a directory')
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(blocker / 'sub'),
                                              warn=warnings)
    assert len(warnings) == 1 and 'cannot write the model cache' in warnings[0]
    assert_right_model(model, planar)
    # More entries in the same directory (the node's start: the order-1 model and its
    # joint Jacobian, in another thread) cost no more warnings.
    jacobian = model_loading.load_joint_jacobian(planar, 1, cache_dir=str(blocker / 'sub'),
                                                 warn=warnings)
    assert len(warnings) == 1
    assert (jacobian.wrt, jacobian.order, jacobian.columns) == ('joints', 1, planar.dof)


def test_concurrent_writers_leave_a_good_entry(planar, tmp_path):
    barrier = threading.Barrier(6)
    results, warnings = [], Warnings()

    def worker():
        barrier.wait()
        results.append(model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path),
                                                         warn=warnings))

    threads = [threading.Thread(target=worker) for _ in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert warnings == [] and len(results) == 6
    assert len(entries(tmp_path)) == 1
    assert [p for p in os.listdir(tmp_path) if p.startswith('.tmp-')] == []
    assert os.listdir(tmp_path) == entries(tmp_path)
    # A crash mid-write leaves only a temporary file, which loads ignore.
    (tmp_path / '.tmp-crashed.json').write_text('{"format": 1, "ke')
    again = Warnings()
    assert_right_model(model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path),
                                                         warn=again), planar)
    assert again == []


def test_xdg_cache_home_is_respected(planar, tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'xdg'))
    assert cache.default_cache_dir() == str(tmp_path / 'xdg' / 'scrpe_ros')
    model_loading.load_compiled_model(planar, 1)
    assert len(entries(tmp_path / 'xdg' / 'scrpe_ros')) == 1
    monkeypatch.delenv('XDG_CACHE_HOME')
    monkeypatch.setenv('HOME', str(tmp_path / 'home'))
    assert cache.default_cache_dir() == str(tmp_path / 'home' / '.cache' / 'scrpe_ros')


def test_no_cache_touches_nothing(planar, tmp_path):
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path / 'c'),
                                              use_cache=False)
    assert not os.path.exists(tmp_path / 'c')
    assert_right_model(model, planar)


def test_cli_uses_the_cache(tmp_path, capsys):
    from scrpe_ros.cli import main
    args = ['evaluate', robot_path('planar3'), '--joints', '40', '20', '-70', '--json',
            '--cache-dir', str(tmp_path)]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert len(entries(tmp_path)) == 1
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out) == first
    derive = ['derive', robot_path('planar3'), '--order', '1', '--cache-dir', str(tmp_path)]
    assert main(derive) == 0
    text = capsys.readouterr().out
    assert len(entries(tmp_path, 'symbolic')) == 1
    assert main(derive) == 0
    assert capsys.readouterr().out == text


@pytest.mark.parametrize('name', ['import', '_np', 'q', '__builtins__', 'x y', 'a' * 50])
def test_bad_temporary_names_are_rejected(planar, tmp_path, name):
    path = stored(planar, tmp_path)

    def rename(entry):
        entry['payload']['tape']['temps'][0][0] = name

    rewrite(path, rename)
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'bad temporary' in warnings[0]
    assert_right_model(model, planar)


@pytest.mark.parametrize('tree,form', [
    (['n', 2.0], 'EXACT'), (['i', 2], 'TAPE'), (['^', ['s', 'x'], ['i', 2]], 'TAPE'),
    (['^', ['s', 'x'], 2], 'EXACT'), (['sin', ['s', 'x'], ['s', 'x']], 'TAPE'),
    (['s', 'y'], 'EXACT'), ([['s', 'x']], 'TAPE'), (['q', 1, 0], 'EXACT'),
], ids=['float in exact', 'int in tape', 'tree power in tape', 'int power in exact',
        'sin of two', 'unknown name', 'list as kind', 'zero denominator'])
def test_one_grammar_two_forms(tree, form):
    """Tapes and symbolic entries share the node kinds; each form keeps its numbers."""
    from scrpe_ros.evaluation import trees
    trees.check_tree(['+', ['s', 'x'], ['*', ['n', 2.0], ['^', ['s', 'x'], 3]]], {'x'},
                     trees.TAPE)
    trees.check_tree(['+', ['s', 'x'], ['^', ['s', 'x'], ['q', 1, 2]], ['pi']], {'x'},
                     trees.EXACT)
    with pytest.raises(trees.TreeError):
        trees.check_tree(['cos', tree], {'x'}, getattr(trees, form))
    assert trees.tree_names(['+', ['s', 'x'], ['^', ['s', 'y'], 3]], set()) == {'x', 'y'}


def peaked_at_home(symbol):
    """Return a tape tree, 0.01 * cos(symbol)^(64^4): 10 mm at 0, nothing beyond 0.005 rad."""
    tree = ['cos', ['s', symbol]]
    for _ in range(4):
        tree = ['^', tree, 64]
    return ['*', ['n', 0.01], tree]


@pytest.mark.parametrize('output', [3, 15], ids=['0T_N', 'dT'])
def test_a_forged_term_peaked_at_the_home_pose_is_caught(planar, tmp_path, output):
    """An attacker with write access to the cache (not code) moves x at home by 10 mm."""
    path = stored(planar, tmp_path, 2)

    def forge(entry):
        outputs = entry['payload']['tape']['outputs']
        outputs[output] = ['+', outputs[output], peaked_at_home('theta1')]

    rewrite(path, forge)
    # The forgery is real: the checksum holds, the tape validates, and the model it
    # compiles is 10 mm off at home and right elsewhere.
    with open(path, encoding='utf-8') as stream:
        payload = cache.read_entry(path, json.load(stream)['key'])
    joint_names, error_names = model_names(planar)
    bad = CompiledModel(planar, 2, payload['tape'], joint_names, error_names)
    home = np.zeros(3)
    assert np.abs(bad.evaluate(home).corrected[0, 3]
                  - evaluate_exact(planar, home).corrected[0, 3]) == pytest.approx(0.01)
    assert np.abs(bad.evaluate(Q, ERRORS).corrected
                  - evaluate_exact(planar, Q, ERRORS).corrected).max() < 1e-6
    warnings = Warnings()
    model = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert len(warnings) == 1 and 'rejected (self-check failed' in warnings[0]
    assert 'deriving the model afresh' in warnings[0]
    assert model.source == 'derived'
    assert np.abs(model.evaluate(home).nominal - evaluate_exact(planar, home).nominal).max() \
        < 1e-12
    # ... and the fresh derivation replaced the entry: the next load is a clean hit.
    warnings = Warnings()
    again = model_loading.load_compiled_model(planar, 2, cache_dir=str(tmp_path), warn=warnings)
    assert warnings == [] and again.source == 'cache'


def test_a_forged_jacobian_peaked_at_the_home_pose_is_caught(planar, tmp_path):
    model_loading.load_error_jacobian(planar, 2, cache_dir=str(tmp_path))
    (name,) = entries(tmp_path, 'errors-jacobian')

    def forge(entry):
        outputs = entry['payload']['tape']['outputs']
        outputs[3] = ['+', outputs[3], peaked_at_home('theta1')]

    rewrite(os.path.join(tmp_path, name), forge)
    warnings = Warnings()
    jacobian = model_loading.load_error_jacobian(planar, 2, cache_dir=str(tmp_path),
                                                 warn=warnings)
    assert len(warnings) == 1 and 'self-check failed' in warnings[0]
    assert_right_jacobian(jacobian, planar, 2, 'errors')
    fresh = scrpe_ros.symbolic.build.build_error_jacobian(planar, 2)
    home = np.zeros(3)
    assert np.abs(jacobian.derivatives(home, ERRORS) - fresh.derivatives(home, ERRORS)).max() \
        < 1e-14
