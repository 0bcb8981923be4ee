"""The joint-space plant against the paper's polar model, energy balance, effects, stepping."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from softleg_control.config import config_file, load_parameters
from softleg_control.errors import (
    CommandError,
    ConfigError,
    FallError,
    ParameterError,
    SingularStateError,
    StateError,
)
from softleg_control.models.leg import LINK_CENTRE, LegBody, LegModel, LegParameters
from softleg_sim.engines.native import JointPlant, PlantEffects
from softleg_sim.profiles import EFFECT_NAMES, load_profile, override_effects
from softleg_sim.simulation import Simulation, joint_state_from_polar, settings_from_parameters

MODEL = LegModel(LegParameters())
LEG = MODEL.params
R_STAR = MODEL.equilibrium_radius()
HEAVY_LINKS = PlantEffects(lower_link_mass=0.4, lower_link_inertia=0.004, upper_link_mass=0.3,
                           upper_link_inertia=0.003)
LINKED = LegParameters(link_mass=0.15, link_inertia=0.0015)
"""The leg with link masses of docs/MODEL.md section 8 (known to its controller)."""
LINKED_MODEL = LegModel(LINKED)


def polar_states(n: int, seed: int = 1):
    """``n`` polar states (theta, r), (theta_dot, r_dot) spread over the working range."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield ((rng.uniform(-0.6, 0.6), rng.uniform(0.5, 0.69)),
               (rng.uniform(-2.0, 2.0), rng.uniform(-1.0, 1.0)))


def run(sim: Simulation, steps: int, command=None) -> np.ndarray:
    """Joint states (x1, x2, x1_dot, x2_dot) at t_0 .. t_steps, one row per step."""
    rows = [sim.state]
    for _ in range(steps):
        sim.step(command)
        rows.append(sim.state)
    return np.array(rows)


def paper_rhs(y, tau):
    """The paper's polar equations with generalized torques (docs/MODEL.md section 2).

    Written here independently of the model's joint-space route::

        theta_ddot = -2 r_dot theta_dot / r + g sin(theta) / r - 2 gamma theta / r^2
                     + tau_theta / (m r^2)
        r_ddot     = r theta_dot^2 - g cos(theta)
                     - gamma (Upsilon(r) - Upsilon0) / sqrt(4 b^2 - r^2) + tau_r / m
    """
    theta, r, theta_dot, r_dot = y
    tau_theta, tau_r = tau
    b, g, m, gamma = LEG.link_length, LEG.gravity, LEG.mass, LEG.gamma
    upsilon = math.acos(1.0 - r * r / (2.0 * b * b))
    theta_ddot = (-2.0 * r_dot * theta_dot / r + g * math.sin(theta) / r
                  - 2.0 * gamma * theta / (r * r) + tau_theta / (m * r * r))
    r_ddot = (r * theta_dot * theta_dot - g * math.cos(theta)
              - gamma * (upsilon - LEG.rest_knee_angle) / math.sqrt(4.0 * b * b - r * r)
              + tau_r / m)
    return [theta_dot, r_dot, theta_ddot, r_ddot]


def polar_reference(theta, r, theta_dot, r_dot, duration, rate, tau=(0.0, 0.0)):
    """The paper's polar equations (:func:`paper_rhs`) integrated by DOP853 at 1e-12."""
    def rhs(_, y):
        return paper_rhs(y, tau(y) if callable(tau) else tau)
    t = np.arange(round(duration * rate) + 1) / rate
    sol = solve_ivp(rhs, (0.0, t[-1]), [theta, r, theta_dot, r_dot], method='DOP853',
                    t_eval=t, rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y.T


@pytest.mark.parametrize('initial, bound', [((0.3, 0.64, 0.0, 0.0), 5e-10),
                                            ((-0.1, 0.62, 0.8, -0.3), 5e-9)])
def test_ideal_plant_matches_the_polar_equations(initial, bound):
    # Same motion in two coordinate systems: joint-space Lagrangian (RK4, 10 substeps of 1 ms
    # per 10 ms period) mapped to (theta, r) versus the paper's equations. RK4's global error
    # O(h^4) depends on the motion: measured 1.6e-10 rad / 2.9e-10 m from rest at 0.3 rad,
    # 9.6e-10 rad / 2.7e-9 m for the state with radial motion (the faster radial mode).
    sim = Simulation(LEG, PlantEffects(), 100.0, 0, joint_state_from_polar(MODEL, *initial))
    joint = run(sim, 500)
    theta, r = MODEL.joint_to_polar(joint[:, 0], joint[:, 1])
    reference = polar_reference(*initial, 5.0, 100.0)
    assert np.max(np.abs(theta - reference[:, 0])) < bound
    assert np.max(np.abs(r - reference[:, 1])) < bound
    # The motion is not trivial: it swings and breathes.
    assert np.ptp(theta) > 0.15 and np.ptp(r) > 0.005


def test_displacement_acts_as_joint_torque_k_delta():
    # Constant motor displacements add the joint torque k * delta (docs/MODEL.md section 2). In
    # polar coordinates that is tau_q = J^-T k delta: from tau_x = J^T tau_q with
    # J = [[1/2, 1/2], [-s, s]], s = b sin(phi/2): tau_theta = tau1 + tau2,
    # tau_r = (tau2 - tau1) / (2 s).
    delta = (0.03, -0.02)
    k, b = LEG.stiffness, LEG.link_length

    def tau(y):
        r = y[1]
        s = b * math.sin(math.acos(r / (2.0 * b)))
        return k * (delta[0] + delta[1]), k * (delta[1] - delta[0]) / (2.0 * s)

    initial = (0.1, R_STAR, 0.0, 0.0)
    sim = Simulation(LEG, PlantEffects(), 100.0, 0, joint_state_from_polar(MODEL, *initial),
                     delta)
    joint = run(sim, 300)
    theta, r = MODEL.joint_to_polar(joint[:, 0], joint[:, 1])
    reference = polar_reference(*initial, 3.0, 100.0, tau)
    # Measured 2.1e-11 rad, 6.6e-11 m.
    assert np.max(np.abs(theta - reference[:, 0])) < 2e-10
    assert np.max(np.abs(r - reference[:, 1])) < 2e-10


def test_plant_accelerations_are_the_bodys_and_the_polar_models():
    # The plant's fast closure against LegBody.joint_acceleration (same sums: equal to 1e-12 at
    # 200 states) and, mapped to polar coordinates, against LegModel.acceleration of the leg
    # with link masses. From theta = (x1 + x2) / 2 and r = 2 b cos(phi / 2), phi = x1 - x2:
    # theta_ddot = (x1_ddot + x2_ddot) / 2, r_dot = -s phi_dot with s = b sin(phi / 2), so
    # r_ddot = -s phi_ddot - (b / 2) cos(phi / 2) phi_dot^2 = -s phi_ddot - r / 4 phi_dot^2.
    plant, body = JointPlant(LINKED), LegBody.of(LINKED)
    assert plant.body == body
    b = LINKED.link_length
    for q, q_dot in polar_states(200):
        (x1, x2), (v1, v2) = LINKED_MODEL.to_joints(q, q_dot)
        a1, a2, w1, w2, power = plant.rates(False, x1, x2, v1, v2, 0.0, 0.0, 0.0, 0.0)
        assert (w1, w2, power) == (0.0, 0.0, 0.0)
        assert (a1, a2) == pytest.approx(body.joint_acceleration(x1, x2, v1, v2), abs=1e-12)
        r = q[1]
        s, phi_dot = math.sqrt(b * b - 0.25 * r * r), v1 - v2
        polar = (0.5 * (a1 + a2), -s * (a1 - a2) - 0.25 * r * phi_dot * phi_dot)
        assert polar == pytest.approx(LINKED_MODEL.acceleration(q, q_dot), abs=1e-12)


def test_effects_add_their_torques_and_links_to_the_body():
    # Extra links of a profile sit on top of the leg's own: 0.15 kg + 0.4 kg on the lower link
    # and 0.15 + 0.3 on the upper make the body of LegBody.of(leg, extras). Every other effect
    # is a joint torque on it: tau_i = k d_i - c v_i - F_c tanh(v_i / v_s) + b (Fx cos x_i -
    # Fy sin x_i) (the spring's k (x_rest - x) is in joint_acceleration), dissipated power
    # sum_i c v_i^2 + F_c v_i tanh(v_i / v_s), motor speed (c_i - d_i) / tau_m clipped to 4 rad/s.
    e = replace(HEAVY_LINKS, damping=0.2, coulomb_friction=0.05, motor_time_constant=0.01,
                motor_rate_limit=4.0, push_force_x=7.0, push_force_y=-3.0)
    plant = JointPlant(LINKED, e)
    body = LegBody.of(LINKED, 0.4, 0.004, 0.3, 0.003)
    assert plant.body == body
    assert body.m22 == pytest.approx(LegBody.of(replace(LINKED, link_mass=0.45,
                                                        link_inertia=0.0045)).m22, abs=1e-15)
    k, b = LINKED.stiffness, LINKED.link_length
    for (q, q_dot), d, c in zip(polar_states(50, seed=2), [(0.02, -0.03)] * 25 + [(0.0, 0.1)] * 25,
                                [(0.021, -0.1)] * 25 + [(0.3, 0.1)] * 25, strict=True):
        (x1, x2), (v1, v2) = LINKED_MODEL.to_joints(q, q_dot)
        taus = [k * di - e.damping * v - e.coulomb_friction * math.tanh(v / e.coulomb_velocity)
                + b * (e.push_force_x * math.cos(x) - e.push_force_y * math.sin(x))
                for di, v, x in ((d[0], v1, x1), (d[1], v2, x2))]
        a1, a2, w1, w2, power = plant.rates(True, x1, x2, v1, v2, *d, *c)
        assert (a1, a2) == pytest.approx(body.joint_acceleration(x1, x2, v1, v2, *taus),
                                         abs=1e-12)
        assert power == pytest.approx(sum(
            e.damping * v * v + e.coulomb_friction * v * math.tanh(v / e.coulomb_velocity)
            for v in (v1, v2)), abs=1e-12)
        speeds = [max(-4.0, min(4.0, (ci - di) / 0.01)) for ci, di in zip(c, d, strict=True)]
        assert (w1, w2) == pytest.approx(speeds, abs=1e-12)


def test_the_leg_with_links_rests_at_its_equilibrium():
    # docs/MODEL.md section 8: the leg with 0.15 kg, 0.0015 kg m^2 links leans at
    # theta* = 0.0064179 rad, r* = 0.64949 m, energy 20.7210 J. A simulation left at rest there
    # (the default initial state) stays: the plant's forces vanish where the model's do (to
    # the root's ~1e-13 residual, ~1e-12 rad over 2 s).
    sim = Simulation(LINKED, PlantEffects(), 1000.0)
    theta0, r0 = LINKED_MODEL.joint_to_polar(*sim.state[:2])
    assert (theta0, r0) == pytest.approx((0.0064179, 0.64949), abs=5e-6)
    assert sim.energy() == pytest.approx(20.7210, abs=5e-5)
    joint = run(sim, 2000)
    assert np.max(np.abs(joint - joint[0])) < 1e-9


@pytest.mark.parametrize('leg, effects', [(LEG, PlantEffects()), (LEG, HEAVY_LINKS),
                                          (LINKED, PlantEffects()), (LINKED, HEAVY_LINKS)],
                         ids=['ideal', 'heavy_extras', 'leg_links', 'leg_links_and_extras'])
def test_energy_is_conserved_without_dissipation(leg, effects):
    # RK4 at h = 1 ms drifts ~1e-10 J over 5 s; a wrong Coriolis term would drift by far more
    # than 1e-8 J (it does work), so this also checks C(x, x_dot) against M(x), for the leg's
    # own links, the extras of a profile and both.
    sim = Simulation(leg, effects, 1000.0, 0, joint_state_from_polar(MODEL, 0.3, 0.63, 0.5, 0.2))
    energies = []
    for _ in range(5000):
        sim.step()
        energies.append(sim.energy())
    assert np.max(np.abs(np.array(energies) - energies[0])) < 1e-8


def test_ideal_energy_equals_the_polar_model_energy():
    x1, x2, x1_dot, x2_dot = joint_state_from_polar(MODEL, 0.2, 0.63, 0.4, -0.1)
    plant = JointPlant(LEG)
    assert plant.energy(x1, x2, x1_dot, x2_dot) == pytest.approx(
        MODEL.energy((0.2, 0.63), (0.4, -0.1)), abs=1e-12)
    # With the leg's own links the plant's energy is the model's too (one body).
    linked = JointPlant(LINKED)
    for q, q_dot in polar_states(20):
        x, v = LINKED_MODEL.to_joints(q, q_dot)
        assert linked.energy(*x, *v) == pytest.approx(LINKED_MODEL.energy(q, q_dot), abs=1e-12)
    # At rest at r*: docs/MODEL.md section 3 gives 19.763 J.
    assert plant.energy(*joint_state_from_polar(MODEL, 0.0, R_STAR)) == pytest.approx(
        19.763, abs=5e-4)


@pytest.mark.parametrize('leg', [LEG, LINKED], ids=['massless_leg', 'leg_links'])
def test_kinetic_energy_of_the_links_from_their_geometry(leg):
    # T from M(x) versus the kinetic energy of body, link centres and link rotations, with the
    # velocities of the points differentiated numerically (central differences, error ~1e-10).
    # Each link carries the leg's own mass and inertia plus the profile's extra.
    e = HEAVY_LINKS
    plant = JointPlant(leg, e)
    b, c = LEG.link_length, LINK_CENTRE * LEG.link_length
    x, v = np.array([0.6, -0.2]), np.array([0.7, -1.3])

    def points(x):
        knee = b * np.array([math.sin(x[0]), math.cos(x[0])])
        upper = np.array([math.sin(x[1]), math.cos(x[1])])
        return (knee + b * upper, c / b * knee, knee + c * upper)

    eps = 1e-6
    velocities = [(p - q) / (2 * eps) for p, q in zip(points(x + eps * v), points(x - eps * v),
                                                       strict=True)]
    masses = (leg.mass, leg.link_mass + e.lower_link_mass, leg.link_mass + e.upper_link_mass)
    expected = sum(0.5 * mass * float(u @ u) for mass, u in zip(masses, velocities, strict=True))
    expected += 0.5 * (leg.link_inertia + e.lower_link_inertia) * v[0] ** 2
    expected += 0.5 * (leg.link_inertia + e.upper_link_inertia) * v[1] ** 2
    assert plant.kinetic_energy(*x, *v) == pytest.approx(expected, rel=1e-8)


def test_energy_lost_equals_the_dissipated_work():
    # E(0) - E(t) = W(t), the integral of c (x1_dot^2 + x2_dot^2) + F_c x_dot tanh(x_dot / v_s):
    # both from the same RK4 run (W is an extra state), agreement to 1e-8 J; and W against a
    # trapezoid quadrature of the sampled power at 1 kHz (error ~ h^2, relative 1e-4).
    effects = replace(HEAVY_LINKS, damping=0.2, coulomb_friction=0.02)
    sim = Simulation(LEG, effects, 1000.0, 0, joint_state_from_polar(MODEL, 0.3, 0.63))
    e0 = sim.energy()
    power = []
    for _ in range(3000):
        x1_dot, x2_dot = sim.state[2:]
        power.append(sum(effects.damping * v * v + effects.coulomb_friction * v
                         * math.tanh(v / effects.coulomb_velocity) for v in (x1_dot, x2_dot)))
        sim.step()
        assert e0 - sim.energy() == pytest.approx(sim.dissipated_energy, abs=1e-8)
    assert sim.dissipated_energy > 0.3  # a good part of the 1.4 J of swing energy
    x1_dot, x2_dot = sim.state[2:]
    power.append(sum(effects.damping * v * v + effects.coulomb_friction * v
                     * math.tanh(v / effects.coulomb_velocity) for v in (x1_dot, x2_dot)))
    quadrature = np.trapezoid(power, dx=1e-3)
    assert sim.dissipated_energy == pytest.approx(quadrature, rel=1e-4)


def test_motor_first_order_lag():
    # d(t) = d_cmd (1 - exp(-t / tau_m)) for a step command from rest; RK4 with h = 1 ms on
    # z = h / tau_m = 0.05 errs by z^5 / 120 = 2.6e-9 per step, ~1e-7 of d_cmd after 100.
    sim = Simulation(LEG, PlantEffects(motor_time_constant=0.02), 1000.0)
    for k in range(1, 101):
        sim.step((0.01, -0.02))
        decay = 1.0 - math.exp(-k * 1e-3 / 0.02)
        assert sim.motor == pytest.approx((0.01 * decay, -0.02 * decay), abs=4e-9)


def test_motor_rate_limit():
    # Command far away: the lag asks (0.05 - d) / 0.02 >= 2 rad/s > 0.1 rad/s, so the motor
    # moves at the rate limit: d(t) = 0.1 t (exact for RK4, the rate is constant).
    sim = Simulation(LEG, PlantEffects(motor_time_constant=0.02, motor_rate_limit=0.1), 1000.0)
    for k in range(1, 101):
        sim.step((0.05, -0.05))
        assert sim.motor == pytest.approx((1e-4 * k, -1e-4 * k), abs=1e-12)


def test_spring_effort_follows_the_motor():
    sim = Simulation(LEG, PlantEffects(), 1000.0)
    measurement = sim.step((0.02, -0.01))
    x1, x2 = sim.state[:2]
    k, rest = LEG.stiffness, 0.5 * LEG.rest_knee_bend
    assert measurement.effort == pytest.approx(
        (k * (0.02 - (x1 - rest)), k * (-0.01 - (x2 + rest))), abs=1e-12)


def test_position_noise_statistics_and_seed():
    # At rest at the equilibrium the true state does not move; measured - true ~ N(0, sigma^2).
    # With n = 2 x 3000 samples the sample std is within 5 % (about 5 standard errors).
    sigma = 1e-3
    effects = PlantEffects(position_noise=sigma)
    sim = Simulation(LEG, effects, 1000.0, seed=7)
    errors = []
    for _ in range(3000):
        m = sim.step()
        errors.extend(np.subtract(m.position, sim.state[:2]))
        assert m.velocity == sim.state[2:]
    errors = np.array(errors)
    assert np.std(errors) == pytest.approx(sigma, rel=0.05)
    assert abs(np.mean(errors)) < 4 * sigma / math.sqrt(errors.size)


def test_same_seed_same_measurements_different_seed_different():
    effects = load_profile('hardware')
    runs = {}
    for name, seed in (('a', 3), ('b', 3), ('c', 4)):
        sim = Simulation(LEG, effects, 1000.0, seed, joint_state_from_polar(MODEL, 0.1, R_STAR))
        runs[name] = [sim.step((0.001 * (k % 7), 0.0)).position for k in range(200)]
    assert runs['a'] == runs['b']
    assert runs['a'] != runs['c']


def test_encoder_quantization():
    q = 2 * math.pi / 2 ** 14
    sim = Simulation(LEG, PlantEffects(encoder_resolution=q), 1000.0, 0,
                     joint_state_from_polar(MODEL, 0.2, R_STAR))
    for _ in range(200):
        m = sim.step()
        for measured, true in zip(m.position, sim.state[:2], strict=True):
            assert abs(measured / q - round(measured / q)) < 1e-9
            assert abs(measured - true) <= 0.5 * q + 1e-15


def test_push_gives_the_body_its_impulse():
    # A forward push F for a short D at rest at r*: theta_dot = F D / (m r*) (the polar
    # generalized force is tau_theta = F r cos(theta)), 10 N x 10 ms / (3 kg x 0.6527 m)
    # = 0.05107 rad/s; the springs act on theta ~ 3e-4 rad meanwhile (0.1 % effect), so 1 %.
    effects = PlantEffects(push_force_x=10.0, push_time=0.5, push_duration=0.01)
    sim = Simulation(LEG, effects, 1000.0)
    before = run(sim, 500)
    assert np.max(np.abs(before[:, 2:])) < 1e-12  # at rest until the push
    run(sim, 10)
    theta_dot, _ = MODEL.joint_to_polar_velocity(*sim.state)
    assert theta_dot == pytest.approx(10.0 * 0.01 / (LEG.mass * R_STAR), rel=0.01)


def test_fall_ends_the_run_and_keeps_a_finite_state():
    # Thrown at 4 rad/s from 0.9 rad (10 J of kinetic energy), the leg swings past 1 rad.
    sim = Simulation(LEG, PlantEffects(), 1000.0, 0,
                     joint_state_from_polar(MODEL, 0.9, R_STAR, 4.0), fall_angle=1.0)
    with pytest.raises(FallError, match='fell'):
        run(sim, 5000)
    assert sim.termination is not None
    assert all(math.isfinite(v) for v in sim.state)
    assert abs(MODEL.joint_to_polar(*sim.state[:2])[0]) <= 1.0
    with pytest.raises(FallError):
        sim.step()


def test_singularity_ends_the_run():
    # Thrown outward at 1 m/s from r = 0.69 m, the leg straightens (r = 2 b = 0.7 m) at once.
    sim = Simulation(LEG, PlantEffects(), 1000.0, 0,
                     joint_state_from_polar(MODEL, 0.0, 0.69, 0.0, 1.0))
    with pytest.raises(SingularStateError, match='singularity'):
        run(sim, 1000)
    assert all(math.isfinite(v) for v in sim.state)


@pytest.mark.parametrize('state, error', [
    ((math.nan, -0.3, 0.0, 0.0), StateError),
    ((0.3, 0.3, 0.0, 0.0), SingularStateError),
    ((1.6, 1.0, 0.0, 0.0), FallError),
])
def test_bad_initial_states_are_refused(state, error):
    with pytest.raises(error):
        Simulation(LEG, PlantEffects(), 100.0, 0, state)


@pytest.mark.parametrize('command', [(0.1,), (0.1, 0.2, 0.3), (math.nan, 0.0), (0.0, math.inf),
                                     (1.5, 0.0), 'ab', None])
def test_bad_commands_are_rejected_and_the_last_good_one_held(command):
    sim = Simulation(LEG, PlantEffects(), 100.0, displacement_limit=1.0)
    sim.set_command((0.01, 0.02))
    with pytest.raises(CommandError):
        sim.set_command(command)
    assert sim.command == (0.01, 0.02)
    with pytest.raises(CommandError):
        sim.step(command if command is not None else [None, 0.0])
    assert sim.step_index == 0  # nothing was stepped


def test_simulated_time_is_an_integer_number_of_periods():
    sim = Simulation(LEG, PlantEffects(), 300.0)
    assert sim.period_ns == 3333333
    stamps = [sim.measure().t_ns] + [sim.step().t_ns for _ in range(3)]
    assert stamps == [0, 3333333, 6666666, 9999999]
    # duration 0.01 s is round(0.01 / 3.333333 ms) = 3 steps.
    assert sim.reached(0.01) and not Simulation(LEG, PlantEffects(), 300.0).reached(0.01)
    assert not sim.reached(0.0)


def test_substeps_respect_max_substep_and_motor_lag():
    assert JointPlant(LEG).substeps(0.01, 1e-3) == 10
    assert JointPlant(LEG).substeps(1e-3, 1e-3) == 1
    assert JointPlant(LEG, PlantEffects(motor_time_constant=2.5e-4)).substeps(1e-3, 1e-3) == 4


def test_profiles_ideal_all_off_hardware_all_on():
    assert load_profile('ideal') == PlantEffects()
    hardware = load_profile('hardware')
    # Every effect of the hardware is on; the push is a disturbance input and stays off.
    for name in EFFECT_NAMES:
        if not name.startswith('push_'):
            assert getattr(hardware, name) > 0.0, name
    assert hardware.push_duration == 0.0


def test_profile_errors(tmp_path, monkeypatch):
    monkeypatch.setenv('SOFTLEG_CONFIG_DIR', str(tmp_path))
    (tmp_path / 'profile_typo.yaml').write_text('dampin: 0.1\n')
    (tmp_path / 'profile_negative.yaml').write_text('damping: -0.1\n')
    with pytest.raises(ConfigError, match='dampin'):
        load_profile('typo')
    with pytest.raises(ParameterError, match='damping'):
        load_profile('negative')
    with pytest.raises(ConfigError):
        load_profile('missing')
    with pytest.raises(ConfigError):
        load_profile('../etc')


def test_effect_overrides_and_settings():
    params = load_parameters(config_file(), 'softleg_simulator')
    settings = settings_from_parameters({**params, 'effects.damping': 0.5})
    assert settings.effects == replace(load_profile(settings.profile), damping=0.5)
    assert override_effects(PlantEffects(), {'leg.mass': 2.0}) == PlantEffects()
    with pytest.raises(ParameterError, match='effects.dampin'):
        override_effects(PlantEffects(), {'effects.dampin': 0.1})
    for bad in ({'mode': 'fast'}, {'rate': 0.0}, {'seed': -1}, {'initial.theta': 1.5},
                {'initial.r': 0.7}, {'lockstep_timeout': 0.0}, {'joint_names': ['a', 'a']},
                {'effects.motor_rate_limit': 1.0, 'effects.motor_time_constant': 0.0},
                {'initial_command': [2.0, 0.0]}):
        with pytest.raises(ParameterError):
            settings_from_parameters({**params, **bad})
    # r = 0 stands for the equilibrium leg length.
    x1, x2, *_ = settings_from_parameters({**params, 'initial.theta': 0.0}).initial_state()
    assert MODEL.joint_to_polar(x1, x2)[1] == pytest.approx(R_STAR, abs=1e-12)


@pytest.mark.parametrize('alpha', [0.2, 0.9])
def test_hardware_profile_keeps_the_paper_alphas_below_the_band(alpha):
    # The paper's experiment: with alpha in 0.2 .. 0.9 N m and E- = 21 J the energy never reached
    # 21 J; injection balanced dissipation on a steady swing growing with alpha. The shipped
    # controller config, closed on the hardware plant at 1 kHz from theta = 0.05 rad for 30 s:
    # in the last 10 s the regulator's energy E(X, Xdot) stays below 21 J (README calibration
    # table: max 20.00 J at 0.2, 20.83 J at 0.9), and the swing amplitude of the last 5 s equals
    # that of the 5 s before to 2 % (steady; amplitudes 0.11 and 0.24 rad, above the 0.1 rad
    # window edge at 0.2 and below the 0.28 rad of 21 J at 0.9).
    from softleg_control.control.controller import controller_from_parameters

    controller = controller_from_parameters(
        {**load_parameters(config_file(), 'softleg_controller'), 'alpha': alpha})
    settings = settings_from_parameters(load_parameters(config_file(), 'softleg_simulator'))
    assert settings.profile == 'hardware'
    sim = settings.simulation()
    energies, thetas = [], []
    while not sim.reached(30.0):
        m = sim.measure()
        out = controller.step(m.position, m.t_ns)
        energies.append(out.energy)
        thetas.append(0.5 * (sim.state[0] + sim.state[1]))
        sim.step(out.command)
    energies, thetas = np.array(energies[-10000:]), np.array(thetas)
    assert np.max(energies) < 20.95
    earlier, last = np.ptp(thetas[-10000:-5000]), np.ptp(thetas[-5000:])
    assert last == pytest.approx(earlier, rel=0.02)
    assert 0.2 < last < 0.56  # a swing beyond the gate (+-0.1 rad), short of 21 J's +-0.28 rad


@pytest.mark.parametrize('leg, effects', [
    (LEG, PlantEffects()),
    (LINKED, replace(load_profile('hardware'), motor_rate_limit=2.0, push_force_x=20.0,
                     push_force_y=-3.0, push_time=0.3, push_duration=0.1)),
])
def test_compiled_substeps_equal_the_python_closure_to_the_last_bit(leg, effects):
    # the same IEEE operations in the same order (no fastmath): bit for bit, pushes and motor
    # limits included, over 2 substeps per period of a swinging command
    fast, reference = JointPlant(leg, effects), JointPlant(leg, effects, jit=False)
    assert fast.jit and not reference.jit
    a = b = joint_state_from_polar(MODEL, 0.3, R_STAR, 0.5, 0.0) + (0.0, 0.0, 0.0)
    for k in range(1000):
        command = (0.05 * math.sin(0.01 * k), -0.05 * math.cos(0.013 * k))
        a = fast.advance(k * 1e-3, a, command, 5e-4, 2)
        b = reference.advance(k * 1e-3, b, command, 5e-4, 2)
        assert a == b, k
    assert a[6] > 0.0 if effects.damping else a[6] == 0.0
    # where the closure raises (the massless straight leg: det M = 0), so does the compiled path
    for plant in (JointPlant(LEG), JointPlant(LEG, jit=False)):
        with pytest.raises(ArithmeticError):
            plant.advance(0.0, (0.3, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0), 1e-3, 1)


def test_potential_defaults_to_zero_motor_displacement():
    # docs/MODEL.md section 2 with delta = 0 (massless links):
    # V(x) = m g b (cos x1 + cos x2) + k/2 (x1 - phi0/2)^2 + k/2 (x2 + phi0/2)^2
    plant = JointPlant(LEG)
    m, g, b, k = LEG.mass, LEG.gravity, LEG.link_length, LEG.stiffness
    half = 0.5 * LEG.rest_knee_bend
    for x1, x2 in ((0.9, -0.4), (0.3, -1.1)):
        expected = m * g * b * (math.cos(x1) + math.cos(x2)) + 0.5 * k * (
            (x1 - half) ** 2 + (x2 + half) ** 2)
        assert plant.potential(x1, x2) == pytest.approx(expected, rel=1e-14)
        assert plant.potential(x1, x2) == plant.potential(x1, x2, 0.0, 0.0)


def test_motor_rate_limit_both_ways():
    # as test_motor_rate_limit with the command mirrored: each motor is clipped on the other
    # side, d(t) = -/+ 0.1 t
    sim = Simulation(LEG, PlantEffects(motor_time_constant=0.02, motor_rate_limit=0.1), 1000.0)
    for k in range(1, 101):
        sim.step((-0.05, 0.05))
        assert sim.motor == pytest.approx((-1e-4 * k, 1e-4 * k), abs=1e-12)


def test_mass_matrix_gives_the_bodys_kinetic_energy():
    # M(x) = [[M11, h cos(phi)], [h cos(phi), M22]]: T = 1/2 x_dot^T M(x) x_dot is the body's
    plant = JointPlant(LINKED, HEAVY_LINKS)
    for x1, x2, v1, v2 in ((0.9, -0.4, 1.3, -0.7), (0.2, -1.2, -0.5, 2.0)):
        mass = np.array(plant.mass_matrix(x1, x2))
        body = plant.body
        np.testing.assert_allclose(mass, [[body.m11, body.h * math.cos(x1 - x2)],
                                          [body.h * math.cos(x1 - x2), body.m22]], rtol=1e-15)
        v = np.array([v1, v2])
        assert 0.5 * v @ mass @ v == pytest.approx(plant.kinetic_energy(x1, x2, v1, v2),
                                                   rel=1e-14)
