"""A node's compiled code loaded in a thread while the node already answers with Python.

numba's import and its cache take most of a node's start-up. A node that has compiled code
(the controller's kernel, the simulator's integrator) answers meanwhile with the Python those
functions are written in, which gives the same floats (no ``fastmath``; the differential tests),
each call inside :func:`softleg_control.jit.python_calls` (:meth:`CompiledStart.python`), and
uses the compiled code once :class:`CompiledStart` reports it loaded, between two callbacks.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from softleg_control.jit import python_calls

__all__ = ['POLL', 'SWITCH_INTERVAL', 'CompiledStart']

POLL = 0.05
"""Period [s, steady clock] at which a node looks whether its compiled code has loaded."""

SWITCH_INTERVAL = 0.0005
"""Python's thread switch interval [s] while the thread loads (``sys.setswitchinterval``): a
callback waits about this long at most for the interpreter the loading thread holds, where
Python's 5 ms default would make a realtime node's ticks late."""


_loading = {'threads': 0, 'interval': 0.0}   # in the process; the interval before the first
_lock = threading.Lock()


class CompiledStart:
    """``load()`` in a thread once ``node`` spins, then ``done(result, seconds)`` on its executor.

    ``result`` is what ``load`` returned, or the exception it raised (numba's errors are of many
    kinds: the node logs it and goes on in Python). The thread starts at the first tick of a
    timer on the steady clock (``/clock`` may not run yet; a node built for ``--help`` never
    spins), which then polls it (the events executor has no guard conditions): ``done`` runs
    between two callbacks, so the node switches at a step boundary. The process's switch
    interval is :data:`SWITCH_INTERVAL` meanwhile; the node calls :meth:`close` when it is
    destroyed (a load still running is then ignored).
    """

    def __init__(self, node: Node, load: Callable[[], Any],
                 done: Callable[[Any, float], None]) -> None:
        self._load, self._done = load, done
        self._thread: threading.Thread | None = None
        self._result: tuple = ()
        self._shortened = False
        self._timer = node.create_timer(POLL, self._poll,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    @staticmethod
    def python(function: Callable) -> Callable:
        """``function`` with every compiled function it calls run as Python (while loading)."""
        def call(*args: Any) -> Any:
            with python_calls():
                return function(*args)
        return call

    def _poll(self) -> None:
        if self._thread is None:
            self._shorten(True)
            self._thread = threading.Thread(target=self._run, name='compiled_start', daemon=True)
            self._thread.start()
        elif self._result:
            self.close()
            self._done(*self._result)

    def close(self) -> None:
        """Stop polling; the switch interval back once no other node of the process loads."""
        self._timer.cancel()
        self._shorten(False)

    def _shorten(self, shorten: bool) -> None:
        with _lock:
            if shorten == self._shortened:
                return
            self._shortened = shorten
            if shorten and not _loading['threads']:
                _loading['interval'] = sys.getswitchinterval()
                sys.setswitchinterval(min(_loading['interval'], SWITCH_INTERVAL))
            _loading['threads'] += 1 if shorten else -1
            if not shorten and not _loading['threads']:
                sys.setswitchinterval(_loading['interval'])

    def _run(self) -> None:
        start = time.monotonic()
        try:
            result = self._load()
        except Exception as err:   # numba's errors are of many kinds: reported, not raised
            result = err
        self._result = (result, time.monotonic() - start)



