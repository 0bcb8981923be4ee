"""The optional libraries, imported where a feature uses them (setup.py's extras).

A controller-only install has numpy, scipy, PyYAML and rclpy; each other library belongs to an
extra of ``pip install softleg[...]`` and is imported by :func:`require` at its point of use, so
that a module imports only what it needs and a missing library is one line naming the extra.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from softleg_control.errors import MissingExtraError

__all__ = ['EXTRAS', 'require']

EXTRAS = {
    'numba': 'fast',
    'mujoco': 'sim',
    'rosbags': 'analysis',
    'mcap': 'analysis',
    'matplotlib': 'analysis',
    'PIL': 'analysis',
    'dask': 'sweep',
    'distributed': 'sweep',
    'foxglove': 'live',
}
"""Top-level module -> the extra that installs it."""


def require(module: str, feature: str) -> ModuleType:
    """``importlib.import_module(module)``, or one error naming the extra that installs it.

    Parameters
    ----------
    module : str
        Dotted module name; its top level must be in :data:`EXTRAS`.
    feature : str
        What needs it, for the message (``'the mujoco engine'``).

    Raises
    ------
    MissingExtraError
        If the module cannot be imported: ``the mujoco engine needs mujoco: pip install
        softleg[sim]``.
    """
    top = module.split('.')[0]
    try:
        return importlib.import_module(module)
    except ImportError as err:
        if err.name is not None and err.name.split('.')[0] != top:
            raise   # the library is there but broken: its own error says more
        raise MissingExtraError(f'{feature} needs {top}: pip install softleg[{EXTRAS[top]}]'
                                ) from None
