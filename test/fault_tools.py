"""Test tools, not part of the product: the three console scripts as processes, and their bags.

Used by ``test_faults.py``, ``test_soak.py``, ``soak.py``, ``test_realtime.py``,
``test_clean_exit.py`` and ``test_node_shutdown.py``. Every process is started in the
caller's DDS domain (``ROS_DOMAIN_ID`` of the environment given, discovery on this host) with
``config/softleg.yaml`` and its output in a log file; :class:`Processes` kills whatever is still
running when its ``with`` block ends.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'softleg.yaml'
SCRIPTS = {'simulator': 'softleg-simulator', 'controller': 'softleg-controller',
           'recorder': 'softleg-record'}
FIFO: bool | None = None
"""Whether the last ``fifo`` start got ``SCHED_FIFO`` (None: none asked yet)."""
PLANT, LOOP, RECORDER = 10, 5, 3
"""``SCHED_FIFO`` priorities of the simulator (it stands for hardware, whose physics a loaded
computer cannot starve), of the loop's other processes (controller, relay), and of the recorder
(below the loop: at the controller's priority, its chunk writes stalled the controller 20 to 40
ms every flush_period)."""
BAND = (21.0, 22.0)
"""The config's energy band [E-, E+] [J]."""
STARTED = 'publishing the state at t = 0'
"""What the simulator logs when it publishes its first state."""


def start_script(executable: str, *ros_args: str, env=None,
                 exit_grace: float | None = None) -> subprocess.Popen:
    """Start the console script ``executable`` of this environment on the config's parameters.

    ``config/softleg.yaml`` then ``ros_args``; stdout and stderr together on one text pipe.
    ``exit_grace`` [s]: the script's own ``main`` runs (through ``python -c``) with this
    :data:`~softleg_control.ros.node_main.EXIT_GRACE`, so that a clean shutdown slowed down by
    a loaded machine is not cut short by the deadline (tests of the shutdown, not of its time).
    """
    path = Path(sys.executable).with_name(executable)
    assert path.is_file(), f'{executable} is not installed beside {sys.executable}'
    command = [str(path)]
    if exit_grace is not None:
        (entry,) = entry_points(group='console_scripts', name=executable)
        command = [sys.executable, '-c', (
            'import sys; from softleg_control.ros import node_main; '
            f'node_main.EXIT_GRACE = {float(exit_grace)!r}; '
            f'from {entry.module} import {entry.attr}; sys.exit({entry.attr}())')]
    return subprocess.Popen(
        [*command, '--ros-args', '--params-file', str(CONFIG), *ros_args],
        env=env or os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)


def wait_started(simulator: subprocess.Popen, timeout: float) -> bool:
    """Read the piped output of ``simulator`` until :data:`STARTED` (at most ``timeout`` [s]).

    A simulator that never logs a line blocks the read: ``timeout`` bounds the lines' arrival,
    not a silent process.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = simulator.stdout.readline()
        if STARTED in line:
            return True
        if not line and simulator.poll() is not None:
            return False
    return False


def realtime_simulator(duration: float, *extra: str, wait: int = 2) -> list[str]:
    """ROS arguments of a realtime simulator at 1 kHz stopping after ``duration`` [s]."""
    return ['-p', 'softleg_simulator:mode:=realtime', '-p',
            f'softleg_simulator:duration:={float(duration)}', '-p',
            f'softleg_simulator:wait_for_subscribers:={wait}', *extra]


class Processes:
    """Named subprocesses of the console scripts (and test tools), killed at the end.

    Parameters
    ----------
    work : Path
        Folder of the logs (``<name>.log``).
    env : dict, optional
        Environment of the processes (default: this one; ``PYTHONUNBUFFERED`` set).
    """

    def __init__(self, work: Path, env: dict | None = None) -> None:
        self.work = Path(work)
        self.env = dict(env or os.environ, PYTHONUNBUFFERED='1')
        self.processes: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, object] = {}

    def start(self, name: str, script: str, *ros_args: str, fifo: int | None = None
              ) -> subprocess.Popen:
        """Start ``script`` (a console script, or a ``.py`` test tool) as process ``name``.

        A console script gets ``--ros-args --params-file config/softleg.yaml ros_args``; a
        ``.py`` tool gets ``ros_args`` as its own arguments. ``fifo``: run it under
        ``SCHED_FIFO`` at this priority (as ``chrt -f``) when this process may (:data:`FIFO`
        records whether it was granted), as a deployed realtime loop runs; the threads it
        creates inherit the policy.
        """
        if script.endswith('.py'):
            command = [sys.executable, str(Path(__file__).with_name(script)), *ros_args]
        else:
            command = [str(Path(sys.executable).with_name(script)), '--ros-args',
                       '--params-file', str(CONFIG), *ros_args]
        log = open(self.work / f'{name}.log', 'w')   # noqa: SIM115 - closed in __exit__
        self._logs[name] = log
        process = subprocess.Popen(command, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                   cwd=ROOT)
        self.processes[name] = process
        if fifo is not None:
            global FIFO
            FIFO = self.fifo(name, fifo)
        return process

    def fifo(self, name: str, priority: int) -> bool:
        """Every thread of process ``name`` under ``SCHED_FIFO`` ``priority``; whether allowed."""
        pid = self.processes[name].pid
        try:
            for task in Path(f'/proc/{pid}/task').iterdir():
                os.sched_setscheduler(int(task.name), os.SCHED_FIFO, os.sched_param(priority))
        except (PermissionError, ProcessLookupError, FileNotFoundError):
            return False
        return True

    def __getitem__(self, name: str) -> subprocess.Popen:
        return self.processes[name]

    def log(self, name: str) -> str:
        """The output of process ``name`` so far."""
        self._logs[name].flush()
        return (self.work / f'{name}.log').read_text(errors='replace')

    def interrupt(self, name: str, timeout: float = 10.0) -> int | None:
        """SIGINT to ``name``, wait up to ``timeout`` [s]; its return code (None: still up)."""
        process = self.processes[name]
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        try:
            return process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def kill(self, name: str) -> None:
        """SIGKILL to ``name`` and reap it."""
        process = self.processes[name]
        if process.poll() is None:
            process.kill()
        process.wait()

    def __enter__(self) -> Processes:
        return self

    def __exit__(self, *exc) -> None:
        for process in self.processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()
        for log in self._logs.values():
            log.close()


def wait_for_line(processes: Processes, name: str, text: str, timeout: float) -> bool:
    """Poll the log of ``name`` every 10 ms until it holds ``text`` (at most ``timeout`` [s])."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in processes.log(name):
            return True
        if processes[name].poll() is not None:
            return text in processes.log(name)
        time.sleep(0.01)
    return False


def rss_bytes(pid: int) -> int:
    """Resident set size of process ``pid`` [bytes] (``VmRSS`` of ``/proc/<pid>/status``)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) * 1024
    raise RuntimeError(f'no VmRSS for process {pid}')


def band_entry(t: np.ndarray, energy: np.ndarray, band=BAND) -> float:
    """First time in ``t`` from which ``energy`` stays in ``band`` to the end (NaN: never).

    Non-finite energies (safe commands) count as out of the band.
    """
    energy = np.asarray(energy, dtype=float)
    inside = np.isfinite(energy) & (energy >= band[0]) & (energy <= band[1])
    if not inside.size or not inside[-1]:
        return float('nan')
    outside = np.flatnonzero(~inside)
    return float(t[0] if not outside.size else t[outside[-1] + 1])


def stamps_contiguous(t_ns: np.ndarray, period_ns: int = 1_000_000) -> int:
    """Number of gaps (steps other than ``period_ns``) in the stamps ``t_ns`` [ns]."""
    return int(np.sum(np.diff(np.asarray(t_ns, dtype=np.int64)) != period_ns))
