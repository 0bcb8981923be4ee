"""The n-link tentacle in closed loop: the PD term on the modes the controller resolves.

The 20-link tentacle (``tentacle_urdf(20)``) is the smallest of the issue's chains that the
controller of ``config/description.yaml`` (kp 400, kd 40 through ``M(q)``, a 50 Hz velocity
filter, 1 kHz) lost: its linear modes reach 3635 rad/s, far above the filter's cutoff (314
rad/s) and the control rate, and a PD term on all of them ran the tentacle into a joint limit
within 73 ms of a start 3 mrad off its manifold (0.07 to 0.23 s from rest with the energy law);
the 5- and 10-link tentacles held. The controller now acts on the modes the filter resolves
(:func:`~softleg_control.control.controller.resolved_projection`) and the simulation steps by
semi-implicit Euler short enough for the fastest mode (:data:`softleg_sim.description.EULER_STEP`:
the fixed base beyond RK4's step, :data:`~softleg_sim.description.RK4_STEP`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softleg_control.control.controller import Controller, ControllerGains, resolved_projection
from softleg_control.description.quadruped import quadruped_urdf
from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.errors import ParameterError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models import model_from_parameters
from softleg_control.models.description import load_description
from softleg_sim.description import EULER_STEP, RK4_STEP, DescriptionSimulation
from softleg_sim.engines.native import PlantEffects
from softleg_sim.loop import lockstep

LINKS = 20
TIP = 0.1
"""Tip link's angle [rad] along the linear first mode at the fit amplitude (bench_tentacle's)."""
EXACT_PERIOD = 1.7994997600481815
"""Period [s] of the exact first normal mode of amplitude A (tip 0.1 rad) at 20 links."""
CUTOFF = 50.0
"""``velocity_cutoff_hz`` of config/description.yaml [Hz]."""


@pytest.fixture(scope='module')
def tentacle():
    """``(model, embedding, A)``: the 20-link tentacle, its order-4 fit of mode 1 over 1.3 A."""
    model = load_description(tentacle_urdf(LINKS))
    shape = model.linear_modes().shapes[:, 0]
    amplitude = TIP * abs(shape[0]) / abs(shape.sum())
    return model, fit_embedding(model, 4, 1.3 * amplitude, 1), amplitude


def gains(model, **values) -> ControllerGains:
    """config/description.yaml's PD and filter; the energy law off unless ``values`` set it."""
    settings = dict(kp=400.0, kd=40.0, velocity_cutoff_hz=CUTOFF, max_displacement=0.5,
                    regulator='bang_bang', alpha=0.0, energy_reference='equilibrium',
                    energy_lower=1.0, energy_upper=2.0, **model.controller_defaults())
    settings.update(values)
    return ControllerGains(**settings)


@pytest.mark.parametrize('robot', ['leg', 'quadruped', 'spatial', 'tentacle3'])
def test_every_mode_of_the_robots_before_the_tentacles_is_resolved(robot):
    # P = I (None): their controller steps are the Python code they ran before, to the bit.
    # Fastest modes 12.7 (leg), 30.9 (quadruped), 77.4 (spatial), 188 rad/s (3 links) against
    # 2 pi 20 = 126 rad/s (config/softleg.yaml) and 2 pi 50 = 314 rad/s (the others).
    if robot == 'spatial':
        model, cutoff = load_description('robots/spatial_quadruped.urdf'), 50.0
    elif robot == 'tentacle3':
        model, cutoff = load_description(tentacle_urdf(3)), 50.0
    else:
        model = model_from_parameters({'robot': robot})
        cutoff = 20.0 if robot == 'leg' else 50.0
    first = model.linear_modes().frequencies[0]
    assert resolved_projection(model, first, cutoff) is None


def test_the_projection_keeps_the_resolved_modes_and_drops_the_others(tentacle):
    model, _, _ = tentacle
    modes = model.linear_modes()
    projection = resolved_projection(model, modes.frequencies[0], CUTOFF)
    kept = modes.frequencies <= 2.0 * math.pi * CUTOFF
    assert kept.sum() == 5   # 3.5, 27, 77, 152, 253 rad/s; the next 378
    for j, shape in enumerate(modes.shapes.T):
        expected = shape if kept[j] else np.zeros(LINKS)
        np.testing.assert_allclose(projection @ shape, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(projection @ projection, projection, rtol=0, atol=1e-12)


def test_a_live_cutoff_change_resolves_the_modes_anew(tentacle):
    # Rank of P = the modes up to 2 pi fc: 5 at 50 Hz (253 rad/s the last), 3 at 20 Hz (77
    # rad/s; 152 is beyond 126), none left out at 1 kHz (3635 rad/s < 6283): P = I, None.
    model, embedding, _ = tentacle
    controller = Controller(model, embedding, gains(model))
    assert round(np.trace(controller.projection)) == 5
    controller.gains = gains(model, velocity_cutoff_hz=20.0)
    assert round(np.trace(controller.projection)) == 3
    controller.gains = gains(model, velocity_cutoff_hz=1000.0)
    assert controller.projection is None


def test_the_resolved_step_is_the_pd_law_on_the_resolved_state(tentacle):
    # By hand with numpy: x = q* + P (q - q*), v = P q_dot, (X, Xd) the embedding's Horner
    # scheme (its array path) at (x_1, v_1), tau = M(q) P (kp (X - x) + kd (Xd - v)) + alpha
    # tau_E e_1, d = clip(tau / k, +-0.5). Equal to 1e-12 rad (values ~0.1 rad).
    model, embedding, amplitude = tentacle
    controller = Controller(model, embedding, gains(model, regulator='adaptive', alpha_max=1.0,
                                                    energy_lower=0.5, energy_upper=0.6))
    rest = model.equilibrium()
    rng = np.random.default_rng(4)
    for k in range(3):
        q = rest + 0.5 * amplitude * rng.standard_normal(LINKS) / math.sqrt(LINKS)
        out = controller.step(tuple(q.tolist()), 1_000_000 * k)
    assert out.status.name == 'OK'
    projection = controller.projection
    x = rest + projection @ (np.array(out.q) - rest)
    v = projection @ np.array(out.q_dot)
    X, Xd = (a[:, 0] for a in embedding.reference(np.array([x[0]]), np.array([v[0]])))
    np.testing.assert_allclose(out.X, X, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.X_dot, Xd, rtol=0, atol=1e-15)
    assert out.alpha != 0.0 and out.tau_E != 0.0
    tau = np.asarray(model.mass_matrix(out.q)) @ projection @ (400.0 * (X - x) + 40.0 * (Xd - v))
    tau[0] += out.alpha * out.tau_E
    np.testing.assert_allclose(out.tau_q, tau, rtol=0, atol=1e-12)
    raw = tau / np.array(model.joint_stiffness)
    np.testing.assert_allclose(out.command, np.clip(raw, -0.5, 0.5), rtol=0, atol=1e-12)
    assert out.saturated == bool(np.any(np.abs(raw) > 0.5))


def modal_energies(model, state, h: float = 0.0) -> np.ndarray:
    """Linear modal energies ``(w_j^2 eta_j^2 + eta_dot_j^2 - h w_j^2 eta_j eta_dot_j) / 2`` [J].

    Of ``(q, q_dot)``; ``h`` [s] a semi-implicit Euler plant's step: the energy that scheme
    keeps of each mode (:data:`softleg_sim.description.EULER_STEP`; its rates lag its positions
    by half a step, so that the plain ``h = 0`` energy of a mode near its stability bound swings
    by ``+-h w / 2`` of itself).
    """
    modes = model.linear_modes()
    inverse = np.linalg.inv(modes.shapes)
    n = len(model.coordinates)
    eta = inverse @ (np.array(state[:n]) - model.equilibrium())
    eta_dot = inverse @ np.array(state[n:])
    w2 = modes.frequencies ** 2
    return 0.5 * (w2 * eta ** 2 + eta_dot ** 2 - h * w2 * eta * eta_dot)


def test_the_pd_term_holds_the_tentacle_started_off_its_manifold(tentacle):
    # From rest at A/2 along the linear first mode plus 3 mrad of noise on every joint (every
    # mode excited), the PD term alone (no energy law) for 0.3 s: before, joint16 reached its
    # limit at 73 ms (RK4 steps of 0.2 ms: the loop, not the plant). The energy off the first
    # mode (the energy the plant's semi-implicit Euler keeps, modal_energies) is passive beyond
    # the resolved modes and damped in them: it never exceeds its start (by 1e-6 for the
    # coupling of the modes), the resolved modes 2-5 keep below 1e-3 of theirs by the end
    # (measured 4.3e-4), the passive ones never exceed theirs and keep 0.95-1 of it (measured
    # 0.981: the coupling; the free chain keeps 0.983 of its off-mode energy); no command
    # saturates (largest 0.26 rad; before, 0.5 from 10 ms on). Before the Euler plant, RK4 at h
    # omega_max <= 1 took a third of the passive modes' energy itself in 0.3 s.
    model, embedding, amplitude = tentacle
    rest = model.equilibrium()
    shape = model.mode(1).shape
    q0 = (rest + 0.5 * amplitude * shape / shape[0]
          + 0.003 * np.random.default_rng(1).standard_normal(LINKS))
    sim = DescriptionSimulation(model, PlantEffects(), 1000.0,
                                initial_state=(q0, np.zeros(LINKS)))
    controller = Controller(model, embedding, gains(model))
    steps = list(lockstep(sim, controller, model.joints, 0.3))
    assert sim.termination is None and len(steps) == 301
    assert all(s.output.status.name == 'OK' for s in steps[1:])
    assert sim.integrator == 'euler'
    energies = np.array([modal_energies(model, s.state, sim.dt / sim.substeps)
                         for s in steps])
    off, resolved, passive = (energies[:, modes].sum(axis=1)
                              for modes in (slice(1, None), slice(1, 5), slice(5, None)))
    assert max(off) <= (1.0 + 1e-6) * off[0], (max(off), off[0])
    assert resolved[-1] <= 1e-3 * resolved[0], (resolved[-1], resolved[0])
    assert max(passive) <= (1.0 + 1e-6) * passive[0]
    assert 0.95 * passive[0] <= passive[-1], (passive[-1], passive[0])
    assert max(np.max(np.abs(s.output.command)) for s in steps) < 0.4


def test_the_simulation_steps_within_the_fastest_mode():
    # omega_max of the 20 springs on the upright tentacle's mass: 3636.7 rad/s (the linear
    # modes' 3635.2 with gravity): beyond RK4_STEP at 1 ms (RK4 at h omega = 3.6 > 2 sqrt 2
    # would amplify that mode 4.4-fold a step), so semi-implicit Euler at EULER_STEP 1.8 -> h
    # <= 495 us, 3 steps per 1 ms period (h omega_max = 1.21 < 2). Free, from rest at A/2 along
    # the first mode for 0.5 s: the energy E - E* (9.3 mJ) swings by at most h omega_1 of
    # itself (+-h omega_1 / 2 about the kept one, h omega_1 = 1.16e-3; measured 5.8e-4).
    model = load_description(tentacle_urdf(LINKS))
    rest = model.equilibrium()
    shape = model.mode(1).shape
    q0 = rest + 0.006 * shape / shape[0]
    sim = DescriptionSimulation(model, PlantEffects(), 1000.0,
                                initial_state=(q0, np.zeros(LINKS)))
    assert 1e-3 * 3636.67 > RK4_STEP and sim.integrator == 'euler'
    assert sim.substeps == math.ceil(1e-3 * 3636.67 / EULER_STEP) == 3
    start, rest_energy = sim.energy(), model.equilibrium_energy()
    swing = []
    for _ in range(500):
        sim.step()
        swing.append(sim.energy() - start)
    omega_h = model.linear_modes().frequencies[0] * 1e-3 / 3
    assert np.max(np.abs(swing)) <= omega_h * (start - rest_energy)


def test_only_a_stiff_fixed_base_steps_by_euler():
    # The 3-link tentacle's fastest spring mode, 188 rad/s, gives h omega_max = 0.19 <=
    # RK4_STEP at the 1 ms max_substep: RK4, one step a period (the plant before). A floating
    # base (the planar quadruped, feet on the floor) keeps RK4 whatever its springs, and its
    # plant refuses Euler in one line.
    sim = DescriptionSimulation(load_description(tentacle_urdf(3)), PlantEffects(), 1000.0)
    assert (sim.integrator, sim.substeps) == ('rk4', 1)
    sim = DescriptionSimulation(load_description(quadruped_urdf()), PlantEffects(), 1000.0)
    assert sim.integrator == 'rk4'
    with pytest.raises(ParameterError, match='a floating base steps by RK4'):
        sim.plant.use_euler()


EXACT_PERIOD_50 = 2.82354
"""Period [s] of the exact first normal mode of the 50-link tentacle at amplitude A = 0.004741
rad on joint1 (tip 0.1 rad; ``nnm_family``, main at 36791c8, BENCHMARKS.md)."""


def test_the_fifty_link_tentacle_steps_at_the_bound_and_keeps_its_first_mode():
    # omega_max of the 50 springs: 14190.5 rad/s -> 8 semi-implicit Euler steps per 1 ms
    # period (h omega_max = 1.77 < 2; RK4 took 15 steps of 4 evaluations at h omega_max <= 1).
    # Free, from rest at a = A/2 along the linear first mode, over 3 s (past 3/4 of a period):
    # - the oscillation's energy E - E* (52 mJ) swings by at most h omega_1 = 2.8e-4 of itself
    #   (the rates half a step behind the positions; measured 1.39e-4);
    # - the half period between the downward and the upward crossing of joint1 lies between
    #   the exact normal mode's at A (2.82354 s: the tentacle softens) and the linear one's
    #   (2 pi / omega_1 = 2.82458 s), within 1e-5 relative of T(a) = T_0 + (T(A) - T_0) / 4
    #   (the amplitude's quadratic effect: 2.824318 s, T(A) given to 5e-6 s; the crossings'
    #   linear interpolation errs by (omega_1 h)^2 / 8 of a 1 ms sample, the start's lag of
    #   h/2 moves both alike); measured 2.824323 s (1.8e-6 off).
    model = load_description(tentacle_urdf(50))
    modes = model.linear_modes()
    rest, shape = model.equilibrium(), modes.shapes[:, 0]
    amplitude = TIP * abs(shape[0]) / abs(shape.sum())
    q0 = rest + 0.5 * amplitude * shape / shape[0]
    sim = DescriptionSimulation(model, PlantEffects(), 1000.0, initial_state=(q0, np.zeros(50)))
    assert sim.integrator == 'euler'
    assert sim.substeps == math.ceil(1e-3 * 14190.5 / EULER_STEP) == 8
    start = sim.energy()
    swing = start - model.equilibrium_energy()
    joint1, drift = [], []
    while not sim.reached(3.0):
        sim.step()
        joint1.append(sim.state[0] - rest[0])
        drift.append(sim.energy() - start)
    assert np.max(np.abs(drift)) <= modes.frequencies[0] * 1.25e-4 * swing
    x, t = np.array(joint1), 1e-3 * np.arange(1, len(joint1) + 1)
    down = np.flatnonzero((x[:-1] > 0.0) & (x[1:] <= 0.0))
    up = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    assert down.size == 1 and up.size == 1
    crossing = [t[i] + 1e-3 * x[i] / (x[i] - x[i + 1]) for i in (down[0], up[0])]
    period, linear = 2.0 * (crossing[1] - crossing[0]), 2.0 * math.pi / modes.frequencies[0]
    assert EXACT_PERIOD_50 < period < linear
    assert period == pytest.approx(linear + 0.25 * (EXACT_PERIOD_50 - linear), rel=1e-5)


def upward_crossings(t: np.ndarray, x: np.ndarray, period: float) -> np.ndarray:
    """Times [s] ``x`` crosses 0 upwards (interpolated), each over ``period / 2`` after the last.

    The stiff modes' ripple on ``x`` recrosses within milliseconds.
    """
    times: list[float] = []
    for i in np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0)):
        crossing = t[i] + (t[i + 1] - t[i]) * -x[i] / (x[i + 1] - x[i])
        if not times or crossing - times[-1] > 0.5 * period:
            times.append(crossing)
    return np.array(times)


def test_the_first_mode_rises_from_rest_and_holds_its_band(tentacle):
    # config/description.yaml's controller (adaptive law, kp 400, kd 40, 50 Hz filter) on the
    # band E - E* = dE (1 +- 2 %), dE = (omega_1 A / |v_1|)^2 / 2 = 0.034177 J the linear mode's
    # of A = 0.011521 rad on joint1 (tip 0.1 rad), from rest for 10 s. Held over the last three
    # cycles: half the swing of joint1 within 5 % of A (the band's +-2 % in energy is +-1 % in
    # amplitude; measured +4.1 %, +4.0 % on the RK4 plant before), the period within 2 % of the
    # exact normal mode's of amplitude A, 1.79950 s (nnm_family, main at 36791c8: its energy
    # E - E* = 0.034192 J lies in the band; the linear 2 pi / omega_1 is 1.80016 s), measured
    # -0.16 % (-0.22 % before).
    model, embedding, amplitude = tentacle
    modes = model.linear_modes()
    omega, shape = modes.frequencies[0], modes.shapes[:, 0]
    swing = 0.5 * (omega * amplitude / abs(shape[0])) ** 2
    controller = Controller(model, embedding, gains(
        model, regulator='adaptive', alpha_max=10.0, adaptation_kp=2.0, adaptation_ki=1.5,
        energy_lower=0.98 * swing, energy_upper=1.02 * swing))
    sim = DescriptionSimulation(model, PlantEffects(), 1000.0)
    rest = model.equilibrium()
    joint1 = np.array([s.state[0] - rest[0] for s in lockstep(sim, controller, model.joints,
                                                               10.0)])
    assert sim.termination is None and joint1.size == 10001
    period = 2.0 * math.pi / omega
    t = 1e-3 * np.arange(joint1.size)
    crossings = upward_crossings(t, joint1, period)[-4:]
    assert crossings.size == 4 and crossings[0] > 2.5   # 2.85 s: after the rise
    np.testing.assert_allclose(np.diff(crossings), EXACT_PERIOD, rtol=0.02)
    last = joint1[t >= crossings[0]]
    assert abs(0.5 * (last.max() - last.min()) / amplitude - 1.0) <= 0.05
