"""The one ``main`` of every softleg node: init, build, spin until shutdown, clean up.

Signals: SIGINT and SIGTERM are handled by a thread of their own (woken through
``signal.set_wakeup_fd``, whichever thread the signal lands on), which asks the spin to stop;
the executor returns between two callbacks, the node is destroyed (the recorder closes its bag
there), then the context is shut down. Neither rclpy's handlers nor Python's default are left
in place: they shut the context down under a running callback and raise
``KeyboardInterrupt`` wherever the main thread happens to be (inside rclpy's handle and lock
bookkeeping too), which is how a busy node could fail to exit. Whatever the process is doing,
it ends within :data:`EXIT_GRACE` of the first signal: :data:`WATCH_MARGIN` before it, or at a
second signal, the watcher prints every thread's stack on stderr and ends the process (status
1); where the watcher cannot run (the main thread holding the GIL in a middleware call), a
watchdog process forked at start-up (:func:`_watchdog`), which the signal reaches without the
GIL, aborts it (SIGABRT: ``faulthandler`` prints the stacks) :data:`ABORT_MARGIN` before the
deadline. The node's destruction without a signal (the simulator's run complete) has the same
deadline (:func:`_arm_hard_deadline`). An exception
raised once the context is down (a callback failing on a dead handle) is the expected end of
a run and swallowed; while the context is up, every failure propagates. The nodes spin an
``rclpy.experimental.EventsExecutor`` (:func:`spin_events`) but the recorder, which drains its
queues in each callback and lost messages of its raw subscriptions on the events executor
(:func:`spin_single`). Once the node is built, ``gc.freeze()`` moves every start-up object
(modules, model, embedding) out of the garbage collector's generations, so that its
collections during the run walk only what the run allocates (shorter pauses of the loop).

Before anything starts, ``-h`` / ``--help`` prints the usage (the ``--ros-args`` form and the
node's declared parameters with their descriptions) and exits, and every ``--params-file`` is
read by :func:`softleg_control.config.read_parameter_file` (malformed YAML, a misspelled node
section, a file without ``ros__parameters``). What rcl would ignore on the command line is
refused too: a ``-p`` for a misspelled node (``-p softleg_controler:kp:=300``) and a ``-p`` value
of the wrong type (``kp:=high``, ``kp:=true``). Each refusal of the command line or of a
parameter is one line on stderr, ``PROG: error: ...``, and status 2 (:data:`USAGE_STATUS`).
"""

from __future__ import annotations

import contextlib
import faulthandler
import gc
import os
import select
import signal
import struct
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from softleg_control.config import NODE_NAMES, config_dir, did_you_mean, read_parameter_file
from softleg_control.errors import ConfigError, ParameterError, SoftlegError
from softleg_control.ros.parameters import (
    bare_node_name,
    command_line_parameters,
    use_command_line,
)

__all__ = ['ABORT_MARGIN', 'EXIT_GRACE', 'USAGE_STATUS', 'WATCH_MARGIN', 'declared_descriptors',
           'declared_parameters', 'hold_cpu_latency', 'run_node', 'spin_events', 'spin_single',
           'usage']


EXIT_GRACE = 1.9
"""Longest time [s, wall clock] from SIGINT or SIGTERM to the end of a node's process."""

WATCH_MARGIN = 0.3
"""Time [s] before :data:`EXIT_GRACE` at which the signal watcher ends a lingering process
itself (naming the signal), ahead of the watchdog process (:data:`ABORT_MARGIN`), which needs
neither the GIL nor the node's CPU time."""

ABORT_MARGIN = 0.2
"""Time [s] before :data:`EXIT_GRACE` at which the watchdog process aborts a lingering node,
left for its stacks to print and the process to end."""

USAGE_STATUS = 2
"""Exit status of a command line refused before the node runs (argparse's)."""

_SIGNALS = {signal.SIGINT, signal.SIGTERM}
_stop_requests: list[Future] = []   # completed by the signal watcher
_stopped = threading.Event()        # set once a signal arrived


def spin_events(node: Node, until: Future | None = None,
                tick: Callable[[], float | None] | None = None) -> None:
    """Spin ``node`` on an ``rclpy.experimental.EventsExecutor`` until shutdown or ``until``.

    Also returns, between two callbacks, when SIGINT or SIGTERM reached a process run by
    :func:`run_node`. The events executor dispatches in C++ instead of rebuilding a wait set in
    Python per callback: several times the message rate of ``rclpy.spin`` (BENCHMARKS.md). Its
    ``spin_until_future_complete`` without a timeout does not return when the future is done
    (rclpy 7.1), hence the loop with a timeout.

    ``tick``: called by the spinning thread between two callbacks, it does what is due and
    returns the time [s] until it is due again (None: not before an event), which the spin
    waits for events at most: a periodic task without an rclpy timer (the realtime simulator's
    step): the events executor's timer wakes the spinning thread from a thread of its own and,
    on a busy machine, loses ticks; the spin's own wait does neither (BENCHMARKS.md, realtime).
    """
    executor = EventsExecutor(context=node.context)
    if tick is None:
        _spin(executor, node, until,
              lambda wake: executor.spin_until_future_complete(wake, timeout_sec=1.0))
        return

    def once(_) -> None:
        delay = tick()
        executor.spin_once(timeout_sec=1.0 if delay is None else min(delay, 1.0))
    _spin(executor, node, until, once)


def spin_single(node: Node, until: Future | None = None) -> None:
    """:func:`spin_events` with an ``rclpy.executors.SingleThreadedExecutor``.

    One ``spin_once`` per callback: this executor's ``spin_until_future_complete`` adds a done
    callback to the future at every callback it runs (rclpy 7.1), which a future living as
    long as the run piles up: the recorder grew by 220 MB in 10 minutes at 1 kHz, and the
    garbage collector's passes over the pile stalled it into losing messages (issue 13).
    """
    executor = SingleThreadedExecutor(context=node.context)
    _spin(executor, node, until, lambda _: executor.spin_once(timeout_sec=1.0))


def _spin(executor, node: Node, until: Future | None, spin_once: Callable[[Future], None]) -> None:
    """Spin ``executor`` with ``spin_once(wake)`` until ``wake``, ``until`` or a signal."""
    executor.add_node(node)
    wake = Future()
    wake.add_done_callback(lambda _: executor.wake())
    if until is not None:
        until.add_done_callback(lambda _: wake.done() or wake.set_result(None))
    _stop_requests.append(wake)
    try:
        while not wake.done() and not _stopped.is_set() and node.context.ok():
            spin_once(wake)
    finally:
        _stop_requests.remove(wake)
        executor.remove_node(node)


def _watch_signals(wakeup: int) -> None:
    """Thread: wait for SIGINT / SIGTERM, stop the spin, end the process if it lingers.

    ``wakeup`` is the read end of the pipe the watchdog (:func:`_watchdog`) passes each
    signal's number on to.
    """
    first = _next_signal(wakeup)
    _stopped.set()
    for wake in list(_stop_requests):
        if not wake.done():
            wake.set_result(None)
    name = signal.Signals(first).name
    grace = EXIT_GRACE - WATCH_MARGIN
    deadline = threading.Timer(grace, _force_exit, (f'still running {grace:g} s after {name}',))
    deadline.daemon = True
    deadline.start()
    second = _next_signal(wakeup)
    _force_exit(f'{signal.Signals(second).name} again')


def _next_signal(wakeup: int) -> int:
    while True:
        read = os.read(wakeup, 1)
        if not read:   # the watchdog is gone: no signal will come through again
            threading.Event().wait()
        if read[0] in _SIGNALS:
            return read[0]


def _handle_signals(name: str) -> None:
    """Main thread: route SIGINT and SIGTERM to :func:`_watch_signals` (nothing raised here).

    Python's C-level handler writes each signal's number into a pipe without the GIL; a
    forked watchdog process reads it (:func:`_watchdog`) and passes it on to the watcher
    thread. Forked before ``rclpy.init``, while the process holds no middleware threads.
    """
    wakeup, notify = os.pipe()          # signal numbers from the C-level handler
    relayed, relay = os.pipe()          # passed on by the watchdog to the watcher thread
    faulthandler.enable()               # SIGABRT from the watchdog dumps every stack
    sys.stdout.flush()
    sys.stderr.flush()
    parent = os.getpid()
    if os.fork() == 0:
        os.close(notify)
        os.close(relayed)
        _watchdog(name, parent, wakeup, relay)
    os.close(wakeup)
    os.close(relay)
    os.set_blocking(notify, False)
    signal.set_wakeup_fd(notify, warn_on_full_buffer=False)
    for number in _SIGNALS:
        signal.signal(number, lambda *_: None)   # the watcher acts; the main thread goes on
    threading.Thread(target=_watch_signals, args=(relayed,), name='signals',
                     daemon=True).start()


def _watchdog(name: str, parent: int, wakeup: int, relay: int) -> None:
    """The watchdog process: end ``parent`` within :data:`EXIT_GRACE` of its first signal.

    It needs nothing of the parent's, neither its GIL nor its CPU time: where the parent's
    main thread holds the GIL inside the middleware (a publish blocked on a dead reliable
    reader, Fast DDS's participant destruction spinning in ``rcl_node_fini``), no thread of it
    runs, not even the watcher's timer. :data:`ABORT_MARGIN` before the deadline it prints one
    line naming the signal, sends SIGABRT (the parent's ``faulthandler`` prints every thread's
    stack, the main thread's naming the call that hung) and, should that not end it, SIGKILL.
    It ends with the parent: the end of ``wakeup`` (the parent held its only writing end).
    Never returns.
    """
    signal.set_wakeup_fd(-1)
    for number in _SIGNALS:
        signal.signal(number, signal.SIG_IGN)   # a terminal's Ctrl-C reaches it too
    first, deadline = None, None
    while True:
        timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
        if not select.select([wakeup], [], [], timeout)[0]:
            break   # the deadline
        numbers = os.read(wakeup, 64)
        if not numbers:
            os._exit(0)   # the parent ended
        with contextlib.suppress(OSError):
            os.write(relay, numbers)
        if first is None and any(n in _SIGNALS for n in numbers):
            first = next(n for n in numbers if n in _SIGNALS)
            deadline = time.monotonic() + EXIT_GRACE - ABORT_MARGIN
    os.write(2, f'{name}: still running {EXIT_GRACE - ABORT_MARGIN:g} s after '
                f'{signal.Signals(first).name}: '
                f'ending the process (SIGABRT; its threads follow)\n'.encode())
    for kill, wait in ((signal.SIGABRT, 1.0), (signal.SIGKILL, 0.0)):
        with contextlib.suppress(ProcessLookupError):
            os.kill(parent, kill)
        end = time.monotonic() + wait
        while select.select([wakeup], [], [], max(0.0, end - time.monotonic()))[0]:
            if not os.read(wakeup, 64):
                os._exit(0)   # ended
    os._exit(0)


def _arm_hard_deadline() -> None:
    """End the process :data:`EXIT_GRACE` from now, whatever holds the GIL meanwhile.

    For the node's destruction without a signal. ``faulthandler``'s watchdog is a C thread: it
    runs while the main thread sits in a call into the middleware that holds the GIL (Fast
    DDS's participant destruction spinning inside ``rcl_node_fini``, where no Python thread
    runs again). When it fires it prints ``Timeout (0:00:01.900000)!`` and every thread's
    stack, the main thread's naming the call that hung (``destroy_node``, ``try_shutdown``),
    and exits with status 1.
    """
    faulthandler.dump_traceback_later(EXIT_GRACE, exit=True)


def _force_exit(reason: str) -> None:
    print(f'{reason}: ending the process; its threads were:', file=sys.stderr, flush=True)
    faulthandler.dump_traceback(all_threads=True)
    os._exit(1)


def declared_parameters(make_node: Callable[..., Node],
                        creates: str = '') -> tuple[str, dict[str, tuple[Any, str]]]:
    """The node's name and ``{parameter: (default, description)}`` as ``make_node`` declares.

    :func:`declared_descriptors` with each descriptor's description.
    """
    name, declared = declared_descriptors(make_node, creates)
    return name, {parameter: (value, descriptor.description)
                  for parameter, (value, descriptor) in declared.items()}


def declared_descriptors(make_node: Callable[..., Node], creates: str = ''
                         ) -> tuple[str, dict[str, tuple[Any, Any]]]:
    """The node's name and ``{parameter: (default, ParameterDescriptor)}`` it declares.

    The node is built in a private context without the command line (no log output), then
    destroyed; ``creates`` names a parameter that would create a file (the recorder's
    ``output``), pointed into a temporary directory for that (its default is then ``None``).
    """
    context = rclpy.Context()
    # No start-up logs: the default logger level lowered for this call alone (a --log-level in
    # the args would set the process's logging once for good: later nodes would log nothing).
    previous = rclpy.logging.get_logger_effective_level('')
    rclpy.logging.set_logger_level('', rclpy.logging.LoggingSeverity.FATAL)
    rclpy.init(context=context)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            overrides = [Parameter(creates, value=f'{tmp}/x')] if creates else []
            node = make_node(context=context, parameter_overrides=overrides)
            declared = {name: (None if name == creates else node.get_parameter(name).value,
                               node.describe_parameter(name))
                        for name in sorted(node._parameters)}
            name = node.get_name()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        rclpy.logging.set_logger_level('', previous)
    return name, declared


def usage(name: str, make_node: Callable[..., Node], creates: str = '') -> str:
    """Usage text of a node's console script: the ``--ros-args`` form and its parameters."""
    node_name, declared = declared_parameters(make_node, creates)
    rows = [f'  {parameter}{"" if value is None else f" = {value!r}"}: {description}'
            for parameter, (value, description) in declared.items()]
    return '\n'.join([
        f'usage: {name} [--ros-args [--params-file FILE] [-p {node_name}:NAME:=VALUE] ...]',
        f'       (ros2 run softleg <executable> --ros-args ...); node {node_name!r}.',
        'A plain -p NAME:=VALUE loses to the params file\'s node section: name the node.',
        'parameters:', *rows])


def _check_command_line(argv: list[str]) -> None:
    """Refuse what rcl would ignore in ``argv`` silently, before anything starts.

    Every ``--params-file`` is read (the checks of :func:`read_parameter_file`); a ``-p`` for a
    node named like one of softleg's without being it (``-p softleg_controler:kp:=300``) is
    refused with the name meant, as the same section of a file is.

    Raises
    ------
    ConfigError
        Naming the file or the argument.
    """
    for flag, value in zip(argv, argv[1:], strict=False):
        if flag == '--params-file':
            read_parameter_file(value)
    for given in command_line_parameters(argv):
        node = bare_node_name(given.node)
        if given.node and '*' not in given.node and node not in NODE_NAMES \
                and did_you_mean(node, NODE_NAMES):
            raise ConfigError(f'-p {given.text}: unknown node {node!r}'
                              f'{did_you_mean(node, NODE_NAMES)}')


DISCOVERY_PROFILE = 'fastdds_discovery.xml'
"""Fast DDS profile of the softleg nodes (in the config directory; its comment says why)."""


def use_discovery_profile() -> None:
    """Make Fast DDS load :data:`DISCOVERY_PROFILE` unless a profile file is set already.

    With it participants announce themselves every 0.1 s, so two late peers meet within that
    instead of Fast DDS's 3 s. ``FASTRTPS_DEFAULT_PROFILES_FILE`` set by the user wins. Call
    before ``rclpy.init`` (the participant reads it then).
    """
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' not in os.environ:
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(config_dir() / DISCOVERY_PROFILE)


CPU_LATENCY_DEVICE = '/dev/cpu_dma_latency'
"""Linux's PM QoS device: a request of the CPUs' wake-up latency for the whole machine."""


def hold_cpu_latency(microseconds: int) -> int:
    """Ask Linux to keep every CPU's wake-up latency within ``microseconds`` [us].

    The request (PM QoS, :data:`CPU_LATENCY_DEVICE`) holds for the whole machine until the
    returned file descriptor is closed (``os.close``, or the end of the process). 0 keeps idle
    CPUs from halting: on a virtual machine an idle CPU may halt at once, and a thread woken on
    it then waits for the hypervisor, late for the loop (``BENCHMARKS.md``, realtime). It costs
    power.

    Raises
    ------
    OSError
        If the device is missing or not writable (it needs root, or a udev rule granting it).
    """
    fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
    try:
        os.write(fd, struct.pack('i', microseconds))
    except OSError:
        os.close(fd)
        raise
    return fd


def run_node(name: str, make_node: Callable[..., Node], args: list[str] | None = None,
             spin: Callable[[Node], int] | None = None, creates: str = '') -> int:
    """Run a node until shutdown; returns the process exit status.

    Parameters
    ----------
    name : str
        Name used in error messages (the node or tool name).
    make_node : callable
        Builds the node; a :class:`SoftlegError` or ``ParameterException`` it raises is
        printed on stderr (one line) and gives status 2 for a refused parameter or file
        (``ParameterError``, ``ConfigError``), 1 for another (an existing output).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``sys.argv`` when omitted).
    spin : callable, optional
        Spins the node and returns the exit status; :func:`spin_events` and status 0 by
        default.
    creates : str, optional
        The parameter naming a file the node creates (for :func:`usage`).
    """
    argv = sys.argv[1:] if args is None else list(args)
    ours = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '-h' in ours or '--help' in ours:
        print(usage(name, make_node, creates))
        return 0
    try:
        _check_command_line(argv)
        use_command_line(argv)
        if threading.current_thread() is threading.main_thread():
            _handle_signals(name)
        use_discovery_profile()
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except (SoftlegError, RuntimeError) as err:   # RuntimeError: rcl's RCLError on bad args
        print(f'{name}: error: {" ".join(str(err).split())}', file=sys.stderr)
        return USAGE_STATUS
    try:
        node = make_node()
    except (SoftlegError, ParameterException) as err:
        print(f'{name}: error: {" ".join(str(err).split())}', file=sys.stderr)
        rclpy.try_shutdown()
        return USAGE_STATUS if isinstance(err, (ConfigError, ParameterError,
                                                ParameterException)) else 1
    gc.freeze()
    status = 0
    try:
        if spin is None:
            spin_events(node)
        else:
            status = spin(node) or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A callback running when SIGINT/SIGTERM shut the context down fails on its dead
        # handles (RCLError on publish, RuntimeError on take): the expected end of a run.
        if node.context.ok():
            raise
    finally:
        _end(node)
    return status


def _end(node: Node) -> None:
    """Destroy ``node`` and shut the context down, within :data:`EXIT_GRACE` whatever hangs.

    After a signal the hard deadline runs already (from the signal); else it is armed here, for
    the destruction alone, and lifted once it is done.
    """
    signalled = _stopped.is_set()
    if not signalled:
        _arm_hard_deadline()
    node.destroy_node()
    rclpy.try_shutdown()
    if not signalled and not _stopped.is_set():
        faulthandler.cancel_dump_traceback_later()
