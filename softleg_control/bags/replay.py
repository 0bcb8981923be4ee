"""Replay of a recorded run: the controller core again on the recorded joint states.

A node that ran the same core on every joint state, in order, is reproduced to rounding
(:func:`replay`, :class:`ReplayResult`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from softleg_control.bags.reading import Run
from softleg_control.bags.runs import run_controller
from softleg_control.errors import RecordingError

__all__ = [
    'ReplayResult',
    'replay',
]


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay`.

    Attributes
    ----------
    steps : int
        Joint states replayed.
    compared : int
        Commands compared.
    reference : str
        What the replayed commands were compared with: ``commands`` (the command topic, one per
        joint state, in order) or ``state`` (``d1 .. dm`` of the controller state, by stamp).
    max_abs_difference : float
        Largest ``|d_replayed - d_recorded|`` [rad].
    reproduced : bool
        Whether every command was reproduced to ``tolerance``.
    tolerance : float
        [rad].
    """

    steps: int
    compared: int
    reference: str
    max_abs_difference: float
    reproduced: bool
    tolerance: float


def replay(run: Run, controller_factory: Callable[[], Any] | None = None,
           tolerance: float = 1e-12) -> ReplayResult:
    """Run the controller core again on the recorded joint states and compare the commands.

    The replayed controller gets the joint angles and stamps exactly as recorded, so a node that
    ran the same core on every joint state, in order, is reproduced to rounding (here: exactly).

    Parameters
    ----------
    run : Run
    controller_factory : callable, optional
        Returns a fresh :class:`~softleg_control.control.controller.Controller`; by default
        one built
        from the run's leg, controller parameters and embedding.
    tolerance : float
        Largest accepted difference [rad].

    Raises
    ------
    RecordingError
        If the bag has neither one command per joint state nor the controller state.
    """
    if controller_factory is None:
        controller = run_controller(run)
    else:
        controller = controller_factory()
    m = len(controller.joint_names)
    replayed = np.empty((run.t_ns.size, m))
    for k, (t_ns, position) in enumerate(zip(run.t_ns.tolist(), run.position.tolist(),
                                             strict=True)):
        replayed[k] = controller.step(position, t_ns).command
    displacements = [f'd{i + 1}' for i in range(m)]
    if run.command.shape[0] == run.t_ns.size:
        reference, recorded = 'commands', run.command
    elif set(displacements) <= run.state.keys():
        index = np.searchsorted(run.t_ns, run.state_t_ns)
        if np.any(index >= run.t_ns.size) or np.any(run.t_ns[np.minimum(
                index, run.t_ns.size - 1)] != run.state_t_ns):
            raise RecordingError(f'{run.name}: controller state stamps do not match joint states')
        reference = 'state'
        replayed = replayed[index]
        recorded = np.column_stack([run.state[name] for name in displacements])
    else:
        raise RecordingError(
            f'{run.name}: {run.command.shape[0]} commands for {run.t_ns.size} joint states and '
            'no controller state: nothing to compare the replay with')
    difference = float(np.max(np.abs(replayed - recorded))) if recorded.size else math.nan
    return ReplayResult(int(run.t_ns.size), int(recorded.shape[0]), reference, difference,
                        bool(recorded.size) and difference <= tolerance, tolerance)
