"""The closed loop of a simulated leg and a controller in lockstep, one control period a step.

The order is the lockstep nodes' (:mod:`softleg_sim.ros.simulator_node`): measure the leg at
``t_k``, the controller steps on the measurement, its command is held over ``[t_k, t_{k+1})``
while the plant steps to ``t_{k+1}``. A command the simulator rejects leaves the last good one
in force, as on the node. No ROS, no bags: :func:`lockstep` yields each step's measurement and
controller output, and the callers record what they need (the headless experiment its bag
messages, the studies their rows). Its run ends at the duration, or at a fall or the
singularity (``sim.termination``).

:func:`lockstep_blocks` runs the same loop and hands its steps over as arrays, a block at a time
(the headless experiment records them so). On the native leg with a compiled controller
(:attr:`Controller.compiled <softleg_control.control.controller.Controller.compiled>`) it runs
the steps in one compiled call (:func:`_leg_block`: the plant's RK4 substep
:func:`~softleg_sim.engines.native.rk4_substep`, the simulation's own checks and measurement
(:mod:`softleg_sim.leg_checks`), the leg's control step
:func:`~softleg_control.models.leg_kernels.control_step`), and every step that call declines
(the first sample, a rejected command, a fall, the end) by :func:`lockstep` itself: the same
steps, bit for bit (``test/test_loop.py``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from softleg_control.control.kernels import DONE
from softleg_control.errors import CommandError, StateError
from softleg_control.jit import njit
from softleg_control.models.leg_kernels import COMMAND, control_step
from softleg_sim.engines.native import MOTOR_TIME_CONSTANT, JointPlant, rk4_substep
from softleg_sim.leg_checks import OK, command_accepted, measure, state_fault
from softleg_sim.simulation import JointMeasurement, Simulation

if TYPE_CHECKING:
    from softleg_control.control.controller import Controller, ControllerOutput

__all__ = ['LoopStep', 'LoopBlock', 'lockstep', 'lockstep_blocks', 'warm_up']


@dataclass(frozen=True, slots=True)
class LoopStep:
    """One control period of the loop, at ``t_k``.

    Attributes
    ----------
    measurement : JointMeasurement
        What the sensors reported at ``t_k`` (the controller's input).
    output : ControllerOutput
        The controller's step on it; ``output.command`` the motor displacements [rad] held
        over ``[t_k, t_{k+1})``.
    state : tuple of float
        The true joint state ``(x1, x2, x1_dot, x2_dot)`` [rad, rad/s] at ``t_k``.
    """

    measurement: JointMeasurement
    output: ControllerOutput
    state: tuple[float, ...]


def lockstep(sim: Simulation, controller: Controller, joint_names: Sequence[str],
             duration: float, *, answer_end: bool = True) -> Iterator[LoopStep]:
    """Run ``controller`` on ``sim`` until ``duration`` [s], one :class:`LoopStep` per period.

    Each step is yielded after the plant has moved on to ``t_{k+1}`` (so a caller that stops
    iterating leaves the loop at a period boundary, ready to go on).

    Parameters
    ----------
    sim : Simulation
        The simulated leg, at any step: the loop goes on from there.
    controller : Controller
        Stepped by ``controller.step_joint_state(joint_names, position, t_ns)``, as the
        controller node is on a joint state.
    joint_names : sequence of str
        Names of the measured joints, in the order of ``measurement.position``.
    duration : float
        Simulated time [s] at which the run ends (``sim.reached``; 0: never).
    answer_end : bool
        Whether the state at ``duration`` is measured and answered too (the lockstep nodes:
        ``t_0 .. t_N``, N + 1 steps) or left for a later run (``t_0 .. t_{N-1}``).

    Yields
    ------
    LoopStep
        The step at ``t_k``. The last one before a fall or the singularity is yielded too;
        then the loop ends with ``sim.termination`` set.
    """
    reached = sim.reached
    measure, control = sim.measure, controller.step_joint_state
    while answer_end or not reached(duration):
        m = measure()
        out = control(joint_names, m.position, m.t_ns)
        state = sim.state
        end = reached(duration)
        if not end:
            try:
                sim.set_command(out.command)
            except CommandError:
                pass  # the simulator node holds the last good command too
            try:
                sim.step()
            except StateError:
                end = True  # sim.termination says why
        yield LoopStep(m, out, state)
        if end:
            return


@dataclass(frozen=True, slots=True)
class LoopBlock:
    """Consecutive control periods of the loop as arrays, one row per step.

    Attributes
    ----------
    t_ns : ndarray
        Stamps ``t_k`` [ns], int64, shape (k,).
    joints : ndarray
        The measurements: positions [rad], rates [rad/s], efforts [N m] (joint order each),
        shape (k, 3 m).
    values : ndarray
        The controller outputs as :meth:`Controller.flat_values
        <softleg_control.control.controller.Controller.flat_values>`, shape (k, 5 n + m + 4):
        ``q, q_dot, X, X_dot, tau_q`` (NaN where not reached), the command, ``energy, tau_E,
        alpha, status``.
    state : ndarray
        The true joint state ``(x1, x2, x1_dot, x2_dot)`` [rad, rad/s], shape (k, 4).
    """

    t_ns: np.ndarray
    joints: np.ndarray
    values: np.ndarray
    state: np.ndarray


class _Rows:
    """A block being filled: the arrays of a :class:`LoopBlock` and the next free row."""

    def __init__(self, size: int, joints: int, width: int, values: int) -> None:
        self.count = 0
        self.t_ns = np.zeros(size, dtype=np.int64)
        self.joints = np.zeros((size, 3 * joints))
        self.out = np.zeros((size, width))
        self.values = values
        self.state = np.zeros((size, 4))

    def add(self, step: LoopStep, controller: Controller) -> None:
        i = self.count
        m = step.measurement
        self.t_ns[i] = m.t_ns
        self.joints[i] = m.position + m.velocity + m.effort
        self.out[i, :self.values] = controller.flat_values(step.output)
        self.state[i] = step.state
        self.count += 1

    def block(self) -> LoopBlock:
        k = self.count
        return LoopBlock(self.t_ns[:k], self.joints[:k], self.out[:k, :self.values],
                         self.state[:k])


def lockstep_blocks(sim: Simulation, controller: Controller, joint_names: Sequence[str],
                    duration: float, block: int, *,
                    answer_end: bool = True) -> Iterator[LoopBlock]:
    """:func:`lockstep`'s steps, ``block`` at a time (the last block may be shorter).

    Parameters as :func:`lockstep`; ``block`` >= 1 steps per :class:`LoopBlock`. Each block is
    yielded with the plant at the period after its last step.
    """
    end = round(duration * 1e9 / sim.period_ns) if duration > 0.0 else None
    n, m = len(controller.model.coordinates), len(controller.joint_names)
    compiled = (isinstance(sim, Simulation) and isinstance(sim.plant, JointPlant)
                and sim.plant.jit and controller.kernel is not None
                and controller.kernel[0] is control_step and list(joint_names) == list(
                    controller.joint_names))
    while True:
        rows = _Rows(block, m, controller.out.shape[0], 5 * n + m + 4)
        while rows.count < block:
            if compiled and controller.compiled and sim.termination is None:
                todo = block - rows.count
                if end is not None:
                    todo = min(todo, end - sim.step_index)
                if todo > 0 and _compiled_steps(sim, controller, rows, todo):
                    continue
            before = sim.step_index
            step = next(lockstep(sim, controller, joint_names, duration,
                                 answer_end=answer_end), None)
            if step is None:
                break
            rows.add(step, controller)
            if sim.step_index == before or sim.termination is not None:
                yield rows.block()
                return
        if rows.count:
            yield rows.block()
        if rows.count < block:
            return


def warm_up() -> None:
    """Load the compiled loop now (from numba's cache, or compile it), not in a run's first block.

    Three periods of the default leg with sensor noise through :func:`lockstep_blocks`: the
    argument types of every run's call. Numba's first use in a process also sets its compiler
    up; ``softleg-experiment`` pays for that here, before the runs' clocks start.
    """
    from softleg_control.control.controller import Controller
    from softleg_control.manifold.embedding import fit_embedding
    from softleg_control.models.leg import LegModel, LegParameters
    from softleg_sim.engines.native import PlantEffects

    model = LegModel(LegParameters())
    sim = Simulation(model.params, PlantEffects(position_noise=1e-4), 1000.0)
    controller = Controller(model, fit_embedding(model))
    for _ in lockstep_blocks(sim, controller, model.joints, 0.003, 10):
        pass


def _compiled_steps(sim: Simulation, controller: Controller, rows: _Rows, count: int) -> int:
    """Up to ``count`` steps in :func:`_leg_block`, into ``rows``; the Python objects updated."""
    effects = sim.plant.effects
    if sim.sensors[0]:
        sim.noise_ahead(count)
    m = sim.measure()
    measured = np.array(m.position + m.velocity + m.effort)
    state = np.array(sim.state + sim.motor + (sim.dissipated_energy,))
    command = np.array(sim.command)
    step, constants = controller.kernel
    at = rows.count
    settings = np.array([sim.dt, effects.push_time, effects.push_end, sim.fall_angle,
                         sim.displacement_limit])
    control = (constants, controller.tables, controller.gains_array, controller.law_kernel,
               controller.modal, controller.embedding.modal_equilibrium)
    done, noise_at = _leg_block(
        count, sim.step_index, sim.period_ns, sim.substeps, settings, sim.plant.constants,
        (sim.springs, sim.sensors, sim.noise), sim.noise_at, state, command, measured, control,
        controller.clock, controller.memory,
        (rows.t_ns[at:], rows.joints[at:], rows.out[at:], rows.state[at:]))
    if done:
        rows.count += done
        sim.stepped(done, state.tolist(), command.tolist(), measured.tolist(), noise_at)
    return done


@njit(cache=True)
def _leg_block(count, k, period_ns, substeps, settings, plant, sensing, noise_at, state, command,
               measured, control, clock, memory, rows):
    """Up to ``count`` lockstep periods of the native leg, from step ``k``; the number done.

    ``Simulation.step`` and ``Controller.step`` of :func:`lockstep`, compiled: for each period
    the control step on the measurement ``measured`` (``[p1, p2, v1, v2, e1, e2]``), the
    command's check (:func:`~softleg_sim.leg_checks.command_accepted`), the plant's RK4
    substeps with the fall and singularity checks (:func:`~softleg_sim.leg_checks.state_fault`),
    the next measurement (:func:`~softleg_sim.leg_checks.measure`, noise row ``noise_at`` on):
    the simulation's own checks and measurement. A period any of these declines or refuses is
    not done (``state``, ``command``, ``measured``, ``clock``, ``memory`` stay those before it)
    and ends the call; the caller takes it by :func:`lockstep`. Returns ``(done, noise_at)``.

    ``k``, ``period_ns`` [ns] and ``substeps`` are ints; ``settings`` the simulation's
    ``[dt [s], push time [s], push end [s], fall angle [rad], displacement limit [rad]]``;
    ``plant`` :attr:`JointPlant.constants`; ``sensing`` the simulation's ``(springs, sensors,
    noise)`` (:attr:`Simulation.springs`, :attr:`Simulation.sensors`, :attr:`Simulation.noise`);
    ``control`` the control step's leading arguments ``(constants, tables, gains, law, modal,
    modal_equilibrium)``, ``clock`` and ``memory`` its state; ``rows`` the block's ``(t_ns,
    joints, values, state)`` arrays from the first free row.
    """
    dt, push_time, push_end, fall_angle, displacement_limit = (
        settings[0], settings[1], settings[2], settings[3], settings[4])
    constants, tables, gains, law, modal, modal_equilibrium = control
    springs, sensors, noise = sensing
    t_out, joints_out, values_out, state_out = rows
    clock_new = clock.copy()
    memory_new = memory.copy()
    h = dt / substeps
    y = np.empty(2)
    done = 0
    while done < count:
        t_ns = k * period_ns
        y[0] = measured[0]
        y[1] = measured[1]
        clock_new[:] = clock
        memory_new[:] = memory
        out = values_out[done]
        if control_step(constants, tables, gains, law, modal, modal_equilibrium, y, t_ns,
                        clock_new, memory_new, out) != DONE:
            break
        c1 = out[COMMAND]
        c2 = out[COMMAND + 1]
        if not command_accepted(displacement_limit, c1, c2):
            break
        x1, x2, v1, v2, d1, d2, w = (state[0], state[1], state[2], state[3], state[4],
                                     state[5], state[6])
        if not plant[MOTOR_TIME_CONSTANT]:
            d1, d2 = c1, c2
        t = k * dt
        ok = True
        for i in range(substeps):
            tm = t + (i + 0.5) * h
            x1, x2, v1, v2, d1, d2, w = rk4_substep(plant, push_time <= tm < push_end, h, x1,
                                                    x2, v1, v2, d1, d2, w, c1, c2)
            if not (math.isfinite(x1 + x2 + v1 + v2 + d1 + d2 + w)
                    and state_fault(fall_angle, x1, x2) == OK):
                ok = False
                break
        if not ok:
            break
        clock[:] = clock_new
        memory[:] = memory_new
        t_out[done] = t_ns
        joints_out[done, :] = measured
        state_out[done, :] = state[:4]
        state[0], state[1], state[2], state[3] = x1, x2, v1, v2
        state[4], state[5], state[6] = d1, d2, w
        command[0] = c1
        command[1] = c2
        k += 1
        done += 1
        n1 = n2 = 0.0
        if sensors[0]:
            n1, n2 = noise[noise_at, 0], noise[noise_at, 1]
            noise_at += 1
        p1, p2, e1, e2 = measure(springs, sensors, n1, n2, x1, x2, d1, d2)
        measured[0], measured[1], measured[2], measured[3] = p1, p2, v1, v2
        measured[4], measured[5] = e1, e2
    return done, noise_at
