"""Where the shipped robot and error files are: share/scrpe_ros or the checkout."""

import os

_CHECKOUT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         'config')


def config_dir() -> str:
    """Return the installed share/scrpe_ros/config, else config/ of this checkout."""
    try:
        from ament_index_python.packages import (get_package_share_directory,
                                                 PackageNotFoundError)
    except ImportError:
        return _CHECKOUT
    try:
        installed = os.path.join(get_package_share_directory('scrpe_ros'), 'config')
    except (PackageNotFoundError, ValueError, LookupError, OSError):
        return _CHECKOUT
    return installed if os.path.isdir(installed) else _CHECKOUT


def resolve(name_or_path: str, kind: str = 'robots') -> str:
    """Return a path as given, or the shipped file of that name (``puma600``)."""
    if os.path.exists(name_or_path) or os.sep in name_or_path \
            or name_or_path.endswith(('.yaml', '.yml')):
        return name_or_path
    candidate = os.path.join(config_dir(), kind, name_or_path + '.yaml')
    return candidate if os.path.exists(candidate) else name_or_path
