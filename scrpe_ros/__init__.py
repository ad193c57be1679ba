# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Symbolic pose-error models of Denavit-Hartenberg robots (SCRPE, 1990) for ROS 2.

The Python API, named and kept (the call convention is :mod:`scrpe_ros.evaluation.compiled`'s)::

    import scrpe_ros
    robot = scrpe_ros.load_robot('puma600')      # a robot file, or a shipped robot's name
    model = scrpe_ros.load_model(robot, order=2)  # the compiled model, through the cache
    T, dT = model.pose_and_delta(q, errors)       # q (N,): (4, 4) each; q (M, N): (M, 4, 4)
    result = model.evaluate(q, errors)            # nominal, dT, corrected pose, magnitudes

``q`` in SI (rad, m), ``errors`` the (N, 5) link errors or the full 5N + 12 vector, SI
(or ``robot.error_values(errors)``, the read-only value the package passes around).
Nothing heavy is imported here: ``import scrpe_ros`` loads only this module, and a
model from a warm cache needs neither SymPy nor SymEngine.
"""

from ._version import __version__

__all__ = ['__version__', 'load_model', 'load_robot']


def load_robot(path: str):
    """
    Return the validated :class:`~scrpe_ros.model.description.RobotDescription` of a robot file.

    ``path`` is a robot file (YAML) or the name of a shipped robot (``'puma600'``), read
    as the command line reads its ROBOT.yaml argument; lengths and angles are SI inside.
    Bad input raises ValueError with a one-line reason.
    """
    from .model.robot_file import load_robot as load
    from .resources import resolve
    return load(resolve(path))


def load_model(robot, order: int = 2, cache_dir=None):
    """
    Return the compiled model (:class:`~scrpe_ros.evaluation.compiled.CompiledModel`) of ``robot``.

    ``robot`` is a RobotDescription (or a path or name for :func:`load_robot`),
    ``order`` 1 or 2; the model comes from the cache in ``cache_dir`` (default
    ``$XDG_CACHE_HOME/scrpe_ros``) or is derived and stored there
    (:func:`scrpe_ros.model_loading.load_compiled_model`). Its ``pose_and_delta(q, errors)``
    gives the nominal pose T and the model's dT, ``evaluate(q, errors)`` adds the
    corrected pose and the error magnitudes.
    """
    from .model_loading import load_compiled_model
    if isinstance(robot, str):
        robot = load_robot(robot)
    return load_compiled_model(robot, order, cache_dir=cache_dir)
