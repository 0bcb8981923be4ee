"""numba's ``njit`` where numba is installed, the plain Python function where it is not.

numba is optional (``pip install softleg[fast]``): the modules that compile a function import
``njit`` from here, so that without numba they import all the same and their functions run as
the Python they are written in. The controller then takes its Python step
(:class:`~softleg_control.control.controller.Controller` runs a model's compiled step only when
:data:`NUMBA`); the simulator's native engine and the headless loops run, far slower, in Python.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:
    import numba
except ImportError:   # the controller-only install
    numba = None

__all__ = ['NUMBA', 'njit']

NUMBA = numba is not None
"""Whether numba is installed (the compiled paths are)."""


def njit(function: Callable | None = None, **options: Any):
    """``numba.njit(function, **options)``, or ``function`` itself without numba.

    Used bare (``@njit``) or with options (``@njit(cache=True)``), as numba's.
    """
    if numba is not None:
        return numba.njit(**options) if function is None else numba.njit(function, **options)
    return (lambda compiled: compiled) if function is None else function
