"""The controller step's normal path, compiled by numba: the pieces every model's kernel shares.

:meth:`Controller.step <softleg_control.control.controller.Controller.step>` is Python; when the
model provides a compiled control step (:meth:`MechanicalModel.control_kernel
<softleg_control.models.base.MechanicalModel.control_kernel>`, the leg's in
:mod:`softleg_control.models.leg_kernels`), the controller runs that kernel on every sample and
the Python code only on the samples the kernel declines: the first sample, a stale or bad
stamp, bad input, a singular or refused state. The kernel does the same IEEE operations in the
same order as the Python path (``@njit``, no ``fastmath``), so its outputs equal the Python ones
to the last bit (``test/test_fuzz_controller.py``, any stream; ``test/test_loop.py``); the ROS
node and the headless runner (:func:`softleg_sim.loop.lockstep_blocks`, which calls the kernel
in its compiled loop) run this one code.

A model's kernel, :func:`control_step_of` on the model's own compiled maps (one text of the
step for every model: a model module supplies its maps and sizes only), is ``step(constants,
tables, gains, law, modal, modal_equilibrium, y, t_ns, clock, memory, out)`` and returns

- :data:`DONE`: the step is done, ``out`` holds its values (:data:`OUTPUT` layout) and
  ``memory`` the filter's and the law's new state, ``clock[0]`` the stamp;
- :data:`DECLINED`: nothing was changed; the Python path must take this sample.

Arguments (arrays float64 unless said):

- ``gains``: :func:`gains_array`: the :data:`GAINS` fields of :class:`ControllerGains`, then
  the energy law's ``params`` (from :data:`LAW_PARAMS` on);
- ``law``: the address (int) of the energy law's compiled twin, :attr:`EnergyLaw.kernel
  <softleg_control.control.energy_law.EnergyLaw.kernel>` (called through
  :func:`~softleg_control.control.energy_law.law_at`: one compiled step for every law);
- ``tables``: the embedding's Horner tables, :meth:`Embedding.horner_tables
  <softleg_control.manifold.embedding.Embedding.horner_tables>`;
- ``clock``: int64 ``[t_prev_ns, seeded]`` (``seeded`` 1 when the arrays hold the previous
  sample, 0 before the first one, 2 when the Python objects hold it: a stamp beyond int64);
- ``memory``: the velocity filter's ``[positions (m), velocities (m)]``, then the law's state
  (its ``memory`` floats);
- ``out``: :func:`output_size` values, :data:`OUTPUT` layout.
"""

from __future__ import annotations

import math

import numpy as np

from softleg_control.control.energy_law import law_at
from softleg_control.control.laws import saturate
from softleg_control.jit import njit

__all__ = ['GAINS', 'LAW_PARAMS', 'DONE', 'DECLINED', 'gains_array', 'output_size',
           'output_slices', 'control_step_of', 'views', 'start', 'screen', 'estimate',
           'reference', 'energy_action', 'generalized_forces', 'displacements', 'finish',
           'commit']

GAINS = ('kp', 'kd', 'velocity_cutoff_hz', 'max_displacement', 'state_timeout', 'min_knee_bend',
         'max_joint_angle')
"""The settings a kernel reads, the head of its ``gains`` array (then the law's ``params``)."""

(KP, KD, CUTOFF, MAX_DISPLACEMENT, STATE_TIMEOUT, MIN_KNEE_BEND, MAX_JOINT_ANGLE,
 LAW_PARAMS) = range(len(GAINS) + 1)

DONE = 0
"""The kernel did the step."""

DECLINED = 1
"""The kernel left the step, and every array, to the Python path."""

OUTPUT = ('q', 'q_dot', 'X', 'X_dot', 'tau_q', 'command', 'energy', 'tau_E', 'alpha', 'status',
          'dt', 'joint_rates', 'tau_joints', 'saturated')
"""Layout of ``out``: ``n`` values each for ``q .. tau_q``, ``m`` for ``command``, one each for
``energy, tau_E, alpha, status`` (0.0, ``Status.OK``), ``dt`` [s], ``m`` joint rates, ``m`` joint
torques, ``saturated`` (1.0 if a displacement was clipped). Its head, ``q .. status``, is the
flat tuple of :meth:`Controller.state_values`."""


def gains_array(gains, params) -> np.ndarray:
    """The kernels' float64 ``gains``: the :data:`GAINS` of a :class:`ControllerGains`, ``params``.

    ``params`` the energy law's (:meth:`Regulator.parameters
    <softleg_control.control.energy_law.Regulator.parameters>`).
    """
    return np.array([getattr(gains, name) for name in GAINS] + list(params), dtype=np.float64)


def output_size(n: int, m: int) -> int:
    """Length of ``out`` for ``n`` coordinates and ``m`` joints (:data:`OUTPUT`)."""
    return output_slices(n, m)['saturated'] + 1


def output_slices(n: int, m: int) -> dict[str, slice | int]:
    """Where each :data:`OUTPUT` entry sits in ``out``: a slice for a vector, an index else."""
    sizes = dict.fromkeys(('q', 'q_dot', 'X', 'X_dot', 'tau_q'), n)
    sizes.update(dict.fromkeys(('command', 'joint_rates', 'tau_joints'), m))
    places: dict[str, slice | int] = {}
    at = 0
    for name in OUTPUT:
        size = sizes.get(name)
        places[name] = at if size is None else slice(at, at + size)
        at += 1 if size is None else size
    return places


def control_step_of(module: str, *, n: int, m: int, stiffness: int, margin, from_joints,
                    energy, mass_matrix, joint_torques):
    """The compiled control step on a model's maps: ``step(constants, tables, ...)`` above.

    Parameters
    ----------
    module : str
        The model module's ``__name__``, which binds the step as ``control_step`` (pickled by
        that name).
    n, m : int
        The model's coordinates and joints.
    stiffness : int
        Where the joints' common series stiffness [N m/rad] sits in ``constants``.
    margin, from_joints, energy, mass_matrix, joint_torques
        The model's compiled maps (:func:`~softleg_control.jit.njit`) on ``constants`` ``c``:
        ``margin(y)`` [rad] (the distance to the singularity, against ``min_knee_bend``),
        ``from_joints(c, y, y_dot, q, q_dot)``, ``energy(c, q, q_dot)`` [J] (NaN where refused),
        ``mass_matrix(c, q, mass)`` (``mass`` (n, n)), ``joint_torques(c, q, tau_q,
        tau_joints)``; each but ``energy`` returns False where the model's Python map raises.

    The step closes over these; numba compiles them into it (direct calls, as a step written
    out per model) and caches it keyed on this file and the closure's values, the maps by
    name: their own edits reach it by the source-keyed folder
    (:mod:`softleg_control.compiled_cache`, softleg's packages). Each model's step has a
    cache file of its own (numba numbers a file's entries without a lock across processes).
    """

    def control_step(c, tables, gains, law, modal, modal_equilibrium, y, t_ns, clock, memory,
                     out):
        q, q_dot, X, X_dot, tau_q, _, rates, tau_joints = views(out, n, m)
        dt = start(gains, y, t_ns, clock, memory, margin(y), rates)
        if dt < 0.0 or not (
                from_joints(c, y, rates, q, q_dot)
                and reference(tables, modal, modal_equilibrium, q[modal], q_dot[modal], X,
                              X_dot)):
            return DECLINED
        e = energy(c, X, X_dot)
        if math.isnan(e):
            return DECLINED
        tau_e, alpha, new_state = energy_action(law, gains, memory, m, e,
                                                q[modal] - modal_equilibrium, q_dot[modal], dt)
        mass = np.empty((n, n))
        if not mass_matrix(c, q, mass):
            return DECLINED
        generalized_forces(gains, mass, X, q, X_dot, q_dot, modal, tau_e, alpha, tau_q)
        if not joint_torques(c, q, tau_q, tau_joints):
            return DECLINED
        return finish(gains, out, n, m, np.full(m, c[stiffness]), e, tau_e, alpha, new_state,
                      dt, y, t_ns, clock, memory)

    control_step.__module__ = module
    control_step.__qualname__ = 'control_step_' + module.replace('.', '_')   # numba's file name
    control_step.__doc__ = (f'The controller\'s normal path on {module} ({n} coordinates, {m} '
                            'joints): :mod:`softleg_control.control.kernels`.')
    step = njit(cache=True)(control_step)
    step.__qualname__ = 'control_step'
    return step


@njit(cache=True)
def views(out, n, m):
    """The vectors of ``out`` (:data:`OUTPUT`) for ``n`` coordinates and ``m`` joints.

    ``(q, q_dot, X, X_dot, tau_q, command, joint_rates, tau_joints)``, views into ``out``.
    """
    c = 5 * n
    r = c + m + 5
    return (out[0:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:4 * n], out[4 * n:c],
            out[c:c + m], out[r:r + m], out[r + m:r + 2 * m])


@njit(cache=True)
def start(gains, y, t_ns, clock, memory, bend, rates):
    """The step's checks and the filter's rates into ``rates``: ``dt`` [s], or -1.0 to decline.

    :func:`screen`, then ``bend`` (the model's margin to its singularity at ``y``, [rad]) at
    least ``min_knee_bend``, then :func:`estimate`.
    """
    dt = screen(gains, y, t_ns, clock)
    if dt < 0.0 or bend < gains[MIN_KNEE_BEND] or not estimate(gains, memory, y, dt, rates):
        return -1.0
    return dt


@njit(cache=True)
def screen(gains, y, t_ns, clock):
    """``dt`` [s] since the previous sample, or -1.0 where the Python path must judge ``y``.

    The checks of ``Controller.step`` before the filter: every ``|y_i| <= max_joint_angle``
    (NaN fails), a previous sample, a stamp after it, a gap within ``state_timeout``.
    """
    limit = gains[MAX_JOINT_ANGLE]
    for i in range(y.shape[0]):
        if not limit >= abs(y[i]):
            return -1.0
    if clock[1] != 1 or t_ns <= clock[0]:
        return -1.0
    dt = (t_ns - clock[0]) * 1e-9
    if dt > gains[STATE_TIMEOUT]:
        return -1.0
    return dt


@njit(cache=True)
def estimate(gains, memory, y, dt, rates):
    """The high-pass filter's rates [rad/s] of ``y`` into ``rates`` (``memory`` unchanged).

    ``VelocityEstimator.update``: ``a = exp(-2 pi fc dt)``, ``v = a v + (1 - a) / dt (x -
    x_old)``. Returns False where the Python path must judge (a cutoff that is not > 0).
    """
    cutoff = gains[CUTOFF]
    if not 0.0 < cutoff < math.inf:
        return False
    m = y.shape[0]
    a = math.exp(-2.0 * math.pi * cutoff * dt)
    gain = (1.0 - a) / dt
    for i in range(m):
        rates[i] = a * memory[m + i] + gain * (y[i] - memory[i])
    return True


@njit(cache=True)
def _horner(rows, u, w):
    """``sum_i u^i sum_j c_ij w^j`` by nested Horner (``embedding._horner`` on one table)."""
    total = 0.0
    for i in range(rows.shape[0]):
        inner = 0.0
        for j in range(rows.shape[1]):
            inner = inner * w + rows[i, j]
        total = total * u + inner
    return total


@njit(cache=True)
def reference(tables, modal, modal_equilibrium, x_m, x_m_dot, X, X_dot):
    """``Embedding.reference``: the full ``(X, X_dot)`` of the modal state into ``X``, ``X_dot``.

    ``tables = (indices, x_rows, x_dot_rows)`` of :meth:`Embedding.horner_tables`. Returns
    False for a non-finite modal state (the Python path refuses it).
    """
    if not (math.isfinite(x_m) and math.isfinite(x_m_dot)):
        return False
    indices, x_rows, x_dot_rows = tables
    u = x_m - modal_equilibrium
    w = x_m_dot * x_m_dot
    X[modal] = x_m
    X_dot[modal] = x_m_dot
    for k in range(indices.shape[0]):
        i = indices[k]
        X[i] = _horner(x_rows[k], u, w)
        X_dot[i] = x_m_dot * _horner(x_dot_rows[k], u, w)
    return True


@njit(cache=True)
def energy_action(law, gains, memory, m, energy, theta, theta_dot, dt):
    """``(tau_E, alpha [N m], new_state)`` of the energy law at address ``law``, ``m`` joints.

    ``law(params, state, new_state, energy, theta, theta_dot, dt)`` (:func:`.law_at`) on ``params =
    gains[LAW_PARAMS:]``, ``state = memory[2 m:]`` and ``new_state`` a copy of it
    (:mod:`softleg_control.control.energy_law`); ``new_state`` is the law's state after the
    step, for :func:`commit`.
    """
    state = memory[2 * m:]
    new_state = state.copy()
    tau_e, alpha = law_at(law)(gains[LAW_PARAMS:], state, new_state, energy, theta,
                                theta_dot, dt)
    return tau_e, alpha, new_state


@njit(cache=True)
def generalized_forces(gains, mass, X, q, X_dot, q_dot, modal, tau_E, alpha, tau_q):
    """``tau_q = M(q) (kp (X - q) + kd (X_dot - q_dot)) + alpha tau_E e_modal`` into ``tau_q``.

    Row sums from 0 in column order, as ``sum(map(operator.mul, row, accel))``.
    """
    n = q.shape[0]
    kp = gains[KP]
    kd = gains[KD]
    accel = np.empty(n)
    for i in range(n):
        accel[i] = kp * (X[i] - q[i]) + kd * (X_dot[i] - q_dot[i])
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += mass[i, j] * accel[j]
        tau_q[i] = total
    tau_q[modal] += alpha * tau_E


@njit(cache=True)
def displacements(gains, tau_joints, stiffness, command):
    """Displacements ``tau_i / k_i`` [rad] clipped to ``max_displacement``; whether any was."""
    limit = gains[MAX_DISPLACEMENT]
    clipped = False
    for i in range(tau_joints.shape[0]):
        raw = tau_joints[i] / stiffness[i]
        d = saturate(raw, limit)
        clipped = clipped or d != raw
        command[i] = d
    return clipped


@njit(cache=True)
def finish(gains, out, n, m, stiffness, energy, tau_E, alpha, new_state, dt, y, t_ns, clock,
           memory):
    """The step's end; returns :data:`DONE`.

    The displacements of ``out``'s joint torques by ``stiffness`` [N m/rad]
    (:func:`displacements`), the scalars of ``out`` (``status`` OK), then :func:`commit`.
    """
    _, _, _, _, _, command, rates, tau_joints = views(out, n, m)
    clipped = displacements(gains, tau_joints, stiffness, command)
    at = 5 * n + m
    out[at] = energy
    out[at + 1] = tau_E
    out[at + 2] = alpha
    out[at + 3] = 0.0
    out[at + 4] = dt
    out[at + 5 + 2 * m] = 1.0 if clipped else 0.0
    commit(y, t_ns, rates, new_state, clock, memory)
    return DONE


@njit(cache=True)
def commit(y, t_ns, rates, new_state, clock, memory):
    """Make the sample the previous one: ``memory = [y, rates, new_state]``, ``clock = t_ns``."""
    m = y.shape[0]
    for i in range(m):
        memory[i] = y[i]
        memory[m + i] = rates[i]
    for i in range(new_state.shape[0]):
        memory[2 * m + i] = new_state[i]
    clock[0] = t_ns
    clock[1] = 1
