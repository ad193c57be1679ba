# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Where the shipped robot and error files are: share/scrpe_ros or the checkout."""

import os
import sysconfig

_CHECKOUT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         'config')


def config_dir() -> str:
    """
    Return the directory of the shipped robot, errors and URDF files.

    share/scrpe_ros/config of a ROS install (the ament index), else config/ of this
    checkout, else share/scrpe_ros/config of a pip install (a wheel puts setup.py's data
    files under the environment's data path, found without ROS).
    """
    installed = _ament_share()
    if installed is not None and os.path.isdir(installed):
        return installed
    if os.path.isdir(_CHECKOUT):
        return _CHECKOUT
    for scheme_data in _data_paths():
        candidate = os.path.join(scheme_data, 'share', 'scrpe_ros', 'config')
        if os.path.isdir(candidate):
            return candidate
    return _CHECKOUT


def _ament_share():
    """Return share/scrpe_ros/config as the ament index finds it, or None (no ROS)."""
    try:
        from ament_index_python.packages import (get_package_share_directory,
                                                 PackageNotFoundError)
    except ImportError:
        return None
    try:
        return os.path.join(get_package_share_directory('scrpe_ros'), 'config')
    except (PackageNotFoundError, ValueError, LookupError, OSError):
        return None


def _data_paths():
    """Return the data paths a pip install may have used: the environment's, the user's."""
    paths = [sysconfig.get_path('data')]
    try:
        paths.append(sysconfig.get_path('data', f'{os.name}_user'))
    except KeyError:
        pass
    return paths


def resolve(name_or_path: str, kind: str = 'robots') -> str:
    """Return a path as given, or the shipped file of that name (``puma600``)."""
    if os.path.exists(name_or_path) or os.sep in name_or_path \
            or name_or_path.endswith(('.yaml', '.yml')):
        return name_or_path
    candidate = os.path.join(config_dir(), kind, name_or_path + '.yaml')
    return candidate if os.path.exists(candidate) else name_or_path
