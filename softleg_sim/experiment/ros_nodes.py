"""One run with the three ROS 2 nodes in this process, talking over DDS.

:class:`~softleg_sim.ros.simulator_node.SimulatorNode`,
:class:`~softleg_control.ros.controller_node.ControllerNode` and the recorder
(:class:`~softleg_control.ros.recorder_node.Recorder`) spin in one
``rclpy.experimental.EventsExecutor`` (a faster lockstep than the ``SingleThreadedExecutor``),
talking over DDS as separate processes would. Order: recorder, then controller (its command and
state publishers matched with the recorder), then the simulator (it publishes ``t = 0`` once the
controller and the recorder subscribe to ``/joint_states``). Lockstep by default; the
simulator's ``mode: realtime`` paces it by the wall clock. A lockstep run ends when the
simulator reports the end and the recorder holds a command and a controller state for every
joint state. A realtime run is what the loop lived: it ends with whatever the recorder holds
once nothing more arrives, the lost joint states and the ones the controller did not answer
counted (:class:`~softleg_sim.experiment.runs.RunOutcome`): three nodes in one process without
real-time priority miss the 1 kHz deadlines on a busy machine, which is a measurement of the
run, not a failure of the experiment.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from softleg_control.bags.recording import DEFAULT_TOPICS, QUADRUPED_TOPICS
from softleg_control.errors import SoftlegError
from softleg_control.models import free_body
from softleg_control.topics import CLOCK, COMMANDS, CONTROLLER_STATE, JOINT_STATES
from softleg_sim.experiment.runs import STOP, Interrupted, RunOutcome, RunSpec

__all__ = ['run_ros']

def _overrides(flat: dict[str, Any]):
    from rclpy.parameter import Parameter

    return [Parameter(name, value=list(value) if isinstance(value, tuple) else value)
            for name, value in flat.items()]


def run_ros(spec: RunSpec, path: Path, context=None,
            progress: Callable[[float], None] = lambda t: None,
            timeout: float = 60.0, driver: Callable[[Any], Any] | None = None) -> RunOutcome:
    """Simulate and record one run with the three ROS nodes (see the module docstring).

    Parameters
    ----------
    spec : RunSpec
    path : Path
        Bag directory to create.
    context : rclpy.Context, optional
        An initialized context for the nodes (the default context otherwise).
    timeout : float
        Wall time [s] allowed for the nodes to match and, after that, between two joint states.
    driver : callable, optional
        ``driver(context)``: the node answering each joint state with a command in place of
        the controller (it publishes the commands alone and has an ``input_source``: the
        identification's :class:`~softleg_control.identification.excitation_node.ExcitationNode`).

    Raises
    ------
    SoftlegError
        If the nodes do not match, the run stalls or the recorder misses messages.
    """
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from softleg_control.ros.controller_node import ControllerNode
    from softleg_control.ros.recorder_node import Recorder
    from softleg_sim.ros.simulator_node import COMPLETE, SimulatorNode

    start = time.perf_counter()
    custom = [f'{key}={value}' for key, value in spec.custom_data().items()]
    topics = list(DEFAULT_TOPICS) + (list(QUADRUPED_TOPICS)
                                     if free_body(spec.simulator) else [])
    answers = (COMMANDS, CONTROLLER_STATE) if driver is None else (COMMANDS,)
    if driver is not None:
        topics = [CLOCK, JOINT_STATES, COMMANDS]
    nodes = [Recorder(context=context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('custom_data', value=custom),
        Parameter('topics', value=topics)])]   # no use_sim_time: see config/softleg.yaml
    executor = EventsExecutor(context=context)
    recorder = nodes[0]
    try:
        # the watchdog of the controller runs in simulated time: no spurious safe command
        nodes.append(ControllerNode(context=context, parameter_overrides=_overrides(
            dict(spec.controller, use_sim_time=True))) if driver is None else driver(context))
        _spin_until(executor, nodes, lambda: all(recorder.publisher_count(t) > 0
                                                 for t in answers),
                    timeout, 'the controller and the recorder did not match')
        # it publishes t = 0 once the controller and the recorder subscribe to its states
        # (wait_for_subscribers = 2, set by build_specs with the raised lockstep_timeout)
        simulator = SimulatorNode(context=context, parameter_overrides=_overrides(
            spec.simulator))
        nodes.append(simulator)
        for node in nodes:
            executor.add_node(node)
        rate = float(spec.simulator.get('rate', 1000.0))
        last, last_change = -1, time.monotonic()
        while not simulator.finished.done():
            executor.spin_until_future_complete(simulator.finished, timeout_sec=0.05)
            count = recorder.counts[JOINT_STATES]
            if count != last:
                if count // 1000 != last // 1000:
                    progress(count / rate)
                last, last_change = count, time.monotonic()
            elif time.monotonic() - last_change > timeout:
                raise SoftlegError(f'{spec.name}: no joint state for {timeout} s')
            if STOP.is_set():
                raise Interrupted(spec.name, count / rate)
            if recorder.failed.done():   # the bag cannot be written: the run stops
                raise SoftlegError(f'{spec.name}: {recorder.failed.result()}')
            _check_sources(spec, nodes[1:])
        result = simulator.finished.result()
        status = 'complete' if result == COMPLETE else str(result)

        # a complete run published the states t_0 .. t_N, each with its /clock
        published = simulator.sim.step_index + 1 if status == 'complete' else None

        def answered() -> bool:
            counts = recorder.counts
            if any(counts[JOINT_STATES] != counts[topic] for topic in answers):
                return False
            return published is None or counts[JOINT_STATES] == counts[CLOCK] == published

        if spec.simulator.get('mode') == 'realtime':
            _spin_quiet(executor, recorder, 0.5)
        else:
            _spin_until(executor, nodes, answered, 10.0,
                        f'{spec.name}: the recorder holds {recorder.counts} of {published} '
                        'published states')
            _spin_quiet(executor, recorder, 0.2)
    except BaseException:
        _destroy(executor, nodes)
        if not any(recorder.counts.values()):
            recorder.bag.remove()   # a failed start leaves no empty bag
        raise
    _destroy(executor, nodes)
    counts = recorder.counts
    lost = 0 if published is None else max(published - counts[JOINT_STATES], 0)
    return RunOutcome(counts[JOINT_STATES], time.perf_counter() - start, status,
                      simulator.timeouts, lost,
                      max(counts[JOINT_STATES] - counts[COMMANDS], 0))


def _check_sources(spec: RunSpec, nodes) -> None:
    """Stop the run when its controller or simulator hears a second publisher of its input.

    Another run's nodes on this ``ROS_DOMAIN_ID`` (or any other publisher of the loop's
    topics) would otherwise stall the lockstep loop or mix two runs in one bag.
    """
    for node in nodes:
        source = node.input_source
        if source.tracker.foreign:
            raise SoftlegError(
                f'{spec.name}: {node.get_name()} hears a second publisher on {source.topic} '
                f'({source.tracker.foreign} foreign messages): another run on ROS_DOMAIN_ID '
                f"{node.context.get_domain_id()}? Give each run its own domain")


def _destroy(executor, nodes) -> None:
    for node in reversed(nodes):
        if node in executor.get_nodes():
            executor.remove_node(node)
        node.destroy_node()  # the recorder closes its bag


def _spin_until(executor, nodes, predicate, timeout: float, what: str) -> None:
    for node in nodes:
        if node not in executor.get_nodes():
            executor.add_node(node)
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise SoftlegError(f'{what} within {timeout} s')
        if STOP.is_set():
            raise Interrupted(what, 0.0)
        executor.spin_once(timeout_sec=0.05)


def _spin_quiet(executor, recorder, quiet: float) -> None:
    """Spin until no message arrived for ``quiet`` [s] (nothing left in flight)."""
    total = sum(recorder.counts.values())
    deadline = time.monotonic() + quiet
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        now = sum(recorder.counts.values())
        if now != total:
            total, deadline = now, time.monotonic() + quiet
