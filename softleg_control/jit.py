"""numba's ``njit``, compiled at the first use, or the plain Python function where numba is absent.

numba is optional (``pip install softleg[fast]``): the modules that compile a function decorate it
with :func:`njit` from here, so that without numba they import all the same and their functions
run as the Python they are written in. The controller then takes its Python step
(:class:`~softleg_control.control.controller.Controller` runs a model's compiled step only when
:data:`NUMBA`); the simulator's native engine and the headless loops run, far slower, in Python.

With numba, :func:`njit` returns a :class:`Jitted`: numba is imported (and its cache folder
chosen, :func:`~softleg_control.compiled_cache.use_source_keyed_cache`) when a function is first
called or compiled into another, not when its module is imported. Importing numba and loading
its cache take seconds, most of a node's start-up: the controller and the simulator answer with
Python meanwhile (inside :func:`python_calls`) and load their compiled code in a thread
(:mod:`softleg_control.ros.compiled_start`).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import threading
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ['NUMBA', 'Jitted', 'LazyIntrinsic', 'njit', 'intrinsic', 'python_calls']


def _installed() -> bool:
    try:
        return importlib.util.find_spec('numba') is not None
    except (ImportError, ValueError):   # a finder refusing it: absent
        return False


NUMBA = _installed()
"""Whether numba is installed (the compiled paths are); found without importing it."""

_build = threading.Lock()   # one thread builds dispatchers (and imports numba) at a time


class _Calls(threading.local):
    python = False
    """Whether this thread is inside :func:`python_calls` (a class default: no exception)."""


_calls = _Calls()
_inside = 0                 # python_calls() blocks open in all threads: 0 skips the lookup
_count = threading.Lock()   # guards _inside


class Jitted:
    """A function numba compiles the first time it is called or compiled into another kernel.

    Called from Python it runs its :attr:`dispatcher` (numba's ``njit`` of :attr:`py_func`,
    built then), or :attr:`py_func` itself inside :func:`python_calls`. A kernel that calls it
    sees the dispatcher (numba types it by ``_numba_type_``); so does one called through
    :attr:`dispatcher`. Pickled by reference.
    """

    def __init__(self, function: Callable, options: dict[str, Any]) -> None:
        functools.update_wrapper(self, function)
        self.py_func = function
        """The Python function, as numba's dispatchers name it."""
        self._options = options
        self._dispatcher = None

    @property
    def dispatcher(self):
        """The numba dispatcher of :attr:`py_func` (numba imported at the first of any)."""
        if self._dispatcher is None:
            with _build:
                if self._dispatcher is None:
                    numba = _numba()
                    namespace = self.py_func.__globals__   # what numba resolves names in
                    for name, value in list(namespace.items()):
                        if isinstance(value, LazyIntrinsic):
                            namespace[name] = value.build()
                    self._dispatcher = numba.njit(self.py_func, **self._options)
        return self._dispatcher

    @property
    def built(self) -> bool:
        """Whether :attr:`dispatcher` is built (numba imported, the code compiled or loaded)."""
        return self._dispatcher is not None

    @property
    def _numba_type_(self):
        return self.dispatcher._numba_type_

    def __call__(self, *args: Any) -> Any:
        """The dispatcher's call, or the Python function's inside :func:`python_calls`."""
        if _inside and _calls.python:
            return self.py_func(*args)
        dispatcher = self._dispatcher
        return (self.dispatcher if dispatcher is None else dispatcher)(*args)

    def __reduce__(self) -> str:
        return self.__qualname__

    def __repr__(self) -> str:
        return f'<Jitted {self.__module__}.{self.__qualname__}>'


@functools.cache
def _numba():
    """numba, imported once its cache folder is set (``use_source_keyed_cache``)."""
    from softleg_control.compiled_cache import use_source_keyed_cache

    use_source_keyed_cache()
    import numba

    return numba


class LazyIntrinsic:
    """``numba.extending.intrinsic(function)``, built when a :class:`Jitted` calling it is.

    A module's global of this class is replaced by the intrinsic in that module's namespace
    before numba compiles a function of it (numba finds an intrinsic by identity).
    """

    def __init__(self, function: Callable) -> None:
        self.function = function
        self._built = None

    def build(self):
        """The numba intrinsic (numba imported)."""
        if self._built is None:
            _numba()
            from numba.extending import intrinsic as make

            self._built = make(self.function)
        return self._built


def intrinsic(function: Callable) -> LazyIntrinsic | None:
    """A :class:`LazyIntrinsic` of ``function``, or None without numba (no compiled path)."""
    return LazyIntrinsic(function) if NUMBA else None


def njit(function: Callable | None = None, **options: Any):
    """``numba.njit(function, **options)`` at its first use, or ``function`` without numba.

    Used bare (``@njit``) or with options (``@njit(cache=True)``), as numba's.
    """
    if not NUMBA:
        return (lambda compiled: compiled) if function is None else function
    if function is None:
        return lambda f: Jitted(f, options)
    return Jitted(function, options)


@contextlib.contextmanager
def python_calls() -> Iterator[None]:
    """Within this block every :class:`Jitted` this thread calls from Python runs as Python.

    The same results (no ``fastmath``: the differential tests), without importing numba or
    waiting for a kernel another thread compiles. Other threads, and kernels, are not affected.
    """
    global _inside
    outer = _calls.python
    _calls.python = True
    with _count:
        _inside += 1
    try:
        yield
    finally:
        with _count:
            _inside -= 1
        _calls.python = outer
