# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures: robots built in the tests, paths of the shipped files, DDS domains."""

import contextlib
import fcntl
import os
import random
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROBOTS = os.path.join(ROOT, 'config', 'robots')
ERRORS = os.path.join(ROOT, 'config', 'errors')


def robot_path(name: str) -> str:
    return os.path.join(ROBOTS, name + '.yaml')


def errors_path(name: str) -> str:
    return os.path.join(ERRORS, name + '.yaml')


def build_model_from_expressions(model):
    """
    Compile a symbolic ErrorModel's 0T_N and dT directly (lengths -> SI numbers).

    A second route to a CompiledModel, for the tests to compare with the pipeline's
    :func:`scrpe_ros.symbolic.build.build_compiled_model`.
    """
    from scrpe_ros.evaluation.compiled import CompiledModel, model_names
    from scrpe_ros.symbolic.tapes import build_tape
    outputs = [model.T0N[r, c] for r in range(3) for c in range(4)]
    outputs += [model.dT[r, c] for r in range(3) for c in range(4)]
    joint_names = [s.name for s in model.joint_symbols]
    # The full error vector: a model printed without frame errors (a robot file without
    # base or tool) does not depend on them.
    error_names = model_names(model.robot)[1]
    tape = build_tape(outputs, joint_names + error_names, model.numeric_subs())
    return CompiledModel(model.robot, model.order, tape, joint_names, error_names)


@pytest.fixture
def write_yaml(tmp_path):
    """Write text to a YAML file in a temporary directory and return its path."""
    def write(text: str, name: str = 'robot.yaml') -> str:
        path = tmp_path / name
        path.write_text(text)
        return str(path)
    return write


@pytest.fixture
def figures(monkeypatch):
    """Collect the matplotlib figures the code closes (after saving them), for their data."""
    from matplotlib import pyplot as plt
    kept = []
    close = plt.close

    def keep(figure=None):
        kept.append(figure)
        return close(figure)
    monkeypatch.setattr(plt, 'close', keep)
    return kept


#: Domain IDs that are safe for Fast DDS on Linux (ports stay below 32768); 0 is left to
#: whatever else runs on the machine (``make run``).
DOMAIN_IDS = range(1, 102)
_held = []
domain_lock_paths = {}  # domain -> its lock file


def free_domain() -> int:
    """
    Return a ROS_DOMAIN_ID no other test run on this machine holds, for this process.

    Each ID is claimed with an exclusive lock on a file in the temporary directory, so
    two test runs at once never share a domain. A test's own claims (its body and its
    function-scoped fixtures) are given back when it ends (:func:`domains_given_back_after`),
    after its fixtures have stopped what ran there; a wider fixture's, when the process
    ends. So runs side by side do not use up the IDs. An ID this process has used is
    taken again only when no fresh one is left (a node a test left behind cannot meet
    a later test's).
    """
    directory = os.path.join(tempfile.gettempdir(), 'scrpe_ros-domains')
    os.makedirs(directory, exist_ok=True)
    shuffle = random.SystemRandom().shuffle
    fresh = [d for d in DOMAIN_IDS if d not in domain_lock_paths]
    used = [d for d in DOMAIN_IDS if d in domain_lock_paths]
    shuffle(fresh)
    shuffle(used)
    candidates = fresh + used
    for candidate in candidates:
        stream = open(os.path.join(directory, f'{candidate}.lock'), 'w')
        try:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            stream.close()
            continue
        _held.append(stream)
        domain_lock_paths[candidate] = stream.name
        return candidate
    raise RuntimeError('no free ROS_DOMAIN_ID left for the DDS tests')


@contextlib.contextmanager
def domains_given_back_after():
    """Within the block, domains claimed are given back when it ends."""
    claimed = len(_held)
    try:
        yield
    finally:
        while len(_held) > claimed:
            _held.pop().close()


@pytest.fixture(autouse=True)
def domains_given_back():
    """Give back the domains a test claimed once it and its fixtures are done."""
    # Autouse and function-scoped: set up after the wider fixtures, torn down after
    # the test's other fixtures (which stop the nodes and processes on its domains).
    with domains_given_back_after():
        yield
