"""Safe loading of the YAML files of the stack, with errors that name the problem.

Pure Python (PyYAML only): the libraries use it as well as the nodes.
"""

from __future__ import annotations

from collections.abc import Mapping
import pathlib
from typing import Any

import yaml

__all__ = ['ConfigError', 'load_yaml', 'section']


class ConfigError(ValueError):
    """A configuration value is missing, malformed or non-physical."""


def load_yaml(path: str | pathlib.Path) -> dict[str, Any]:
    """Safe-load a YAML mapping.

    Raises
    ------
    ConfigError
        The file is missing or unreadable, is not valid YAML (line and column given), or its
        top level is not a mapping.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read ({exc.strerror or exc})') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc)
        raise ConfigError(f'{path}: malformed YAML{where}: {problem}') from None
    if not isinstance(data, Mapping):
        raise ConfigError(f'{path}: expected a mapping at the top level, '
                          f'got {type(data).__name__}')
    return dict(data)


def section(data: Mapping[str, Any], key: str, source: str) -> dict[str, Any]:
    """A required sub-mapping ``data[key]`` (error names the file and the key)."""
    if key not in data:
        raise ConfigError(f'{source}: missing section {key!r}')
    value = data[key]
    if not isinstance(value, Mapping):
        raise ConfigError(f'{source}: section {key!r} must be a mapping, '
                          f'got {type(value).__name__}')
    return dict(value)
