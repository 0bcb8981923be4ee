"""Finding and reading softleg's YAML configuration without ROS.

The files in ``config/`` are standard ROS 2 parameter files (``node_name: ros__parameters:``,
with ``/**`` for parameters every node shares). The nodes get them through
``--ros-args --params-file``; the command-line tools read them here.

Where the files are, in order of precedence:

1. the directory named by the environment variable ``SOFTLEG_CONFIG_DIR``;
2. ``share/softleg/config`` of an installed package (``colcon build``; needs the ament index,
   i.e. ``AMENT_PREFIX_PATH``);
3. ``config/`` of the source tree (an editable ``pip install -e .``).
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from softleg_control.errors import ConfigError
from softleg_control.models.leg import leg_parameters

__all__ = ['CONFIG_ENV', 'NODE_NAMES', 'config_dir', 'config_file', 'did_you_mean',
           'read_parameter_file', 'load_parameters', 'leg_parameters']

CONFIG_ENV = 'SOFTLEG_CONFIG_DIR'
PACKAGE = 'softleg'
WILDCARD = '/**'
NODE_NAMES = ('softleg_controller', 'softleg_simulator', 'softleg_recorder')
"""The node sections a softleg parameter file may hold (besides ``/**``)."""


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``' (did you mean 'kp'?)'`` for the known name closest to ``name``, ``''`` if none is.

    The one spelling hint of every softleg refusal of an unknown name (parameters, node
    sections, ``--set`` keys).
    """
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f' (did you mean {close[0]!r}?)' if close else ''


def _installed_config_dir() -> Path | None:
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        return None
    try:
        path = Path(get_package_share_directory(PACKAGE)) / 'config'
    except (PackageNotFoundError, KeyError, ValueError, OSError):
        # OSError: AMENT_PREFIX_PATH unset (a venv without the ament environment)
        return None
    return path if path.is_dir() else None


def config_dir() -> Path:
    """Directory holding softleg's YAML files (see the module docstring for the search order).

    Raises
    ------
    ConfigError
        If ``SOFTLEG_CONFIG_DIR`` names a missing directory, or no directory is found.
    """
    env = os.environ.get(CONFIG_ENV)
    if env:
        path = Path(env)
        if not path.is_dir():
            raise ConfigError(f'{CONFIG_ENV}={env!r} is not a directory')
        return path
    installed = _installed_config_dir()
    if installed is not None:
        return installed
    source = Path(__file__).resolve().parents[1] / 'config'
    if source.is_dir():
        return source
    raise ConfigError(f'no softleg config directory found: set {CONFIG_ENV}')


def config_file(name: str = 'softleg.yaml') -> Path:
    """Path of the config file ``name``.

    A relative name not found from the current directory is looked up in :func:`config_dir`.

    Raises
    ------
    ConfigError
        If neither exists, naming the path as typed and the config directory searched.
    """
    path = Path(name)
    if path.is_file():
        return path
    if path.is_absolute():
        raise ConfigError(f'config file {name!r} does not exist')
    directory = config_dir()
    if not (directory / name).is_file():
        raise ConfigError(f'config file {str(name)!r} does not exist (nor in {str(directory)!r})')
    return directory / name


def _flatten(prefix: str, tree: dict, out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(f'{name}.', value, out)
        else:
            out[name] = value


PARAMETER_FILE_LIMIT = 2**20
"""Largest parameter file read [bytes]: softleg's are a few kilobytes."""


def read_parameter_file(path: str | os.PathLike) -> dict[str, Any]:
    """The sections of a ROS 2 parameter file, checked as far as softleg's nodes are concerned.

    Every section must hold ``ros__parameters`` (a leg file without the ``/**:
    ros__parameters:`` wrapper is refused); a section named like one of :data:`NODE_NAMES`
    without being it (``softleg_controler``) is refused with the name meant. Sections of other
    nodes are left to them.

    Raises
    ------
    ConfigError
        If the file cannot be read, is larger than :data:`PARAMETER_FILE_LIMIT`, not UTF-8
        text, not YAML or not a ROS 2 parameter file, naming the path.
    """
    try:
        size = Path(path).stat().st_size
        if size > PARAMETER_FILE_LIMIT:
            raise ConfigError(f'{str(path)!r} is {size} bytes, more than a parameter file holds '
                              f'({PARAMETER_FILE_LIMIT}); not read')
        document = yaml.safe_load(Path(path).read_bytes().decode('utf8'))
    except UnicodeDecodeError as err:
        raise ConfigError(f'{str(path)!r} is not a text file (byte {err.start} is '
                          f'{err.object[err.start:err.start + 1]!r}): not a parameter file') \
            from err
    except (OSError, yaml.YAMLError) as err:
        reason = ' '.join(str(err).split())   # one line: YAML errors span several
        raise ConfigError(f'could not read parameters from {str(path)!r}: {reason}') from err
    if not isinstance(document, dict):
        raise ConfigError(f'{str(path)!r} is not a ROS 2 parameter file (no node sections)')
    for key, tree in document.items():
        node = str(key).strip('/').split('/')[-1]
        if not isinstance(tree, dict) or not isinstance(tree.get('ros__parameters'), dict):
            raise ConfigError(
                f'{str(path)!r}: section {key!r} lacks "ros__parameters" (a parameter file '
                f'reads "/**: ros__parameters: leg: ..." or "softleg_controller: '
                f'ros__parameters: ...")')
        if key != WILDCARD and node not in NODE_NAMES and did_you_mean(node, NODE_NAMES):
            raise ConfigError(f'{str(path)!r}: unknown node section {key!r}'
                              f'{did_you_mean(node, NODE_NAMES)}')
    return document


def load_parameters(path: str | os.PathLike, node_name: str) -> dict[str, Any]:
    """Flat ``{'leg.mass': 3.0, ...}`` parameters of ``node_name`` in a ROS 2 parameter file.

    Parameters under ``/**`` apply to every node; the node's own section overrides them.
    Leading slashes and namespaces in section names are ignored (``/softleg_controller`` and
    ``softleg_controller`` are the same node). The file is checked by
    :func:`read_parameter_file`.

    Raises
    ------
    ConfigError
        If the file cannot be read or is not a ROS 2 parameter file.
    """
    document = read_parameter_file(path)
    params: dict[str, Any] = {}
    sections = [document.get(WILDCARD)]
    sections += [tree for key, tree in document.items()
                 if key != WILDCARD and str(key).strip('/').split('/')[-1] == node_name]
    for tree in sections:
        if tree is not None:
            _flatten('', tree['ros__parameters'], params)
    return params
