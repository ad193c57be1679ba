"""Shared fixtures: robots built in the tests, paths of the shipped files."""

import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROBOTS = os.path.join(ROOT, 'config', 'robots')
ERRORS = os.path.join(ROOT, 'config', 'errors')


def robot_path(name: str) -> str:
    return os.path.join(ROBOTS, name + '.yaml')


def errors_path(name: str) -> str:
    return os.path.join(ERRORS, name + '.yaml')


@pytest.fixture
def write_yaml(tmp_path):
    """Write text to a YAML file in a temporary directory and return its path."""
    def write(text: str, name: str = 'robot.yaml') -> str:
        path = tmp_path / name
        path.write_text(text)
        return str(path)
    return write
