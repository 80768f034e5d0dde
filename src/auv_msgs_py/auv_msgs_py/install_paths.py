"""Where the installed configuration lives (the lookup ``ros2 run`` users rely on)."""

from __future__ import annotations

import os
import pathlib

__all__ = ['default_config_path', 'repo_root']


def repo_root() -> pathlib.Path | None:
    """The source checkout this module runs from, if any (``src/<pkg>/<pkg>/install_paths.py``)."""
    here = pathlib.Path(__file__).resolve()
    for parent in here.parents:
        if (parent / 'src' / 'auv_msgs_py' / 'package.xml').exists():
            return parent
    return None


def default_config_path(package: str, filename: str) -> str:
    """``share/<package>/config/<filename>`` from the ament index, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = os.path.join(get_package_share_directory(package), 'config', filename)
        if os.path.exists(path):
            return path
    except (ImportError, LookupError, ValueError, OSError):
        pass
    root = repo_root()
    if root is not None and (root / 'config' / filename).exists():
        return str(root / 'config' / filename)
    raise FileNotFoundError(f'config file {filename!r} of package {package!r} not found; '
                            'build the workspace or pass the path as a parameter')
