"""Any fixed-base description simulated on MuJoCo (``softleg_sim.description``).

Floating bases: ``test_floating_sim``.

The robot is the planar 3-link chain of ``test_description_model`` (its URDF written there by
hand, not shipped). Truth is independent of the plant: energy conservation with no damping
(tolerance from RK4's error at the step used), the free swing's period against the linear mode
frequency of the :class:`DescriptionModel` (``linear_modes``), and one damped, driven
trajectory against the model's own dynamics integrated by scipy.
"""

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_description_model import DAMPING, MASSIVE, three_link_urdf

from softleg_control.description.urdf import leg_urdf
from softleg_control.errors import CommandError, ParameterError, SingularStateError
from softleg_control.models.description import load_description
from softleg_control.models.leg import LegParameters
from softleg_sim.description import DescriptionSimulation
from softleg_sim.engines.native import PlantEffects
from softleg_sim.simulation import Simulation, settings_from_parameters

pytestmark = pytest.mark.unit

H = 1e-3   # the default control period and RK4 step [s]


def undamped() -> str:
    """The 3-link URDF without its <dynamics> (no damping, no friction)."""
    return re.sub(r'<dynamics[^>]*/>', '', three_link_urdf())


def viscous() -> str:
    """The 3-link URDF with its damping and no dry friction (a smooth right-hand side)."""
    return three_link_urdf().replace(' friction="0.1"', ' friction="0"')


@pytest.fixture(scope='module')
def free():
    return load_description(undamped())


def test_energy_is_conserved_without_damping(free):
    # RK4 on a linear oscillator of frequency w multiplies its energy by |R(i w h)|^2
    # = 1 - (w h)^6 / 72 + O((w h)^8) per step: over N steps the oscillation energy E - E*
    # loses at most N (w h)^6 / 72 of itself, with w the stiffest linear mode's (the bound
    # for all of the energy in that mode; 5.8e-6 J here, the drift seen 8e-8 J).
    q0 = free.equilibrium()
    sim = DescriptionSimulation(free, PlantEffects(), 1.0 / H, initial_state=(q0 + 0.05,
                                                                              np.zeros(3)))
    start, rest = sim.energy(), free.equilibrium_energy()
    assert start == pytest.approx(free.energy(q0 + 0.05, np.zeros(3)), rel=1e-12)
    energies = []
    while not sim.reached(2.0):
        sim.step()
        energies.append(sim.energy())
    w = free.linear_modes().frequencies[-1]
    bound = len(energies) * (w * H) ** 6 / 72.0 * (start - rest)
    assert np.max(np.abs(np.array(energies) - start)) < bound


def test_a_small_free_swing_has_the_linear_modes_period(free):
    # Start at q* + eps * shape_1 at rest: the first mode alone, at amplitude eps = 1e-3 rad.
    # Its period differs from 2 pi / w_1 by O(eps^2) (the nonlinearity, ~1e-6 relative) and by
    # RK4's phase error (w_1 h)^4 / 120 = 6e-8; the upward crossings are interpolated
    # linearly (error ~ (w_1 h)^2 / 8 of a step, 1e-8 s). Tolerance 1e-5 relative.
    modes = free.linear_modes()
    w1, shape = modes.frequencies[0], np.asarray(modes.shapes)[:, 0]
    shape = shape / np.max(np.abs(shape))
    q0 = free.equilibrium()
    sim = DescriptionSimulation(free, PlantEffects(), 1.0 / H,
                                initial_state=(q0 + 1e-3 * shape, np.zeros(3)))
    t, u = [], []
    m = int(np.argmax(np.abs(shape)))
    while not sim.reached(5.0):
        sim.step()
        t.append(sim.time)
        u.append(sim.state[m] - q0[m])
    t, u = np.array(t), np.array(u)
    up = np.flatnonzero((u[:-1] < 0.0) & (u[1:] >= 0.0))
    crossings = t[up] + (t[up + 1] - t[up]) * (-u[up]) / (u[up + 1] - u[up])
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert len(crossings) >= 5
    assert period == pytest.approx(2.0 * math.pi / w1, rel=1e-5)


ABSOLUTE_SPRINGS = """springs:
  - {name: a1, stiffness: 30.0, reference: 0.1, joints: {j1: 1.0}}
  - {name: a2, stiffness: 20.0, reference: 0.05, joints: {j1: 1.0, j2: 1.0}}
  - {name: a3, stiffness: 10.0, reference: 0.25, joints: {j1: 1.0, j2: 1.0, j3: 1.0}}
"""
"""Springs YAML on the links' absolute angles (``C`` lower-triangular ones, not ``I``)."""


@pytest.mark.parametrize('springs', ['per joint', 'absolute angles'])
def test_a_damped_driven_trajectory_is_the_models_dynamics(tmp_path, springs):
    # The model is conservative; the plant adds the joints' viscous damping D (URDF
    # <dynamics damping>) and the displacement d of each spring shifts its reference:
    #   M q_ddot = Q(q, q_dot) + C^T K d - D q_dot
    # integrated by scipy (DOP853, rtol = atol = 1e-12) from the model's acceleration with
    # those forces as tau; springs on each joint (Gazebo's, C = I) or on the absolute angles
    # (a springs YAML, C lower-triangular: the plant's tendons). The plant is RK4 on these
    # very equations iff its error falls as h^4: measured 2.3e-7 / 9.0e-10 rad (per joint) and
    # 3.2e-8 / 1.2e-10 rad (absolute) at h = 1 / 0.25 ms over 1 s, ratios 256 and 256. So:
    # the ratio within [128, 512] and the error at 0.25 ms below 5e-9 rad.
    if springs == 'per joint':
        model = load_description(viscous())
    else:
        urdf, yaml_file = tmp_path / 'bare.urdf', tmp_path / 'springs.yaml'
        urdf.write_text(three_link_urdf(springs=False).replace(' friction="0.1"',
                                                               ' friction="0"'))
        yaml_file.write_text(ABSOLUTE_SPRINGS)
        model = load_description(urdf, yaml_file)
        assert model.joints == ('a1', 'a2', 'a3')
        np.testing.assert_array_equal(model.spring_matrix, np.tril(np.ones((3, 3))))
    q0 = model.equilibrium() + np.array([0.1, -0.05, 0.08])
    v0 = np.array([0.2, 0.0, -0.3])
    d = np.array([0.05, -0.04, 0.03])
    drive = model.spring_matrix.T @ (np.array(model.joint_stiffness) * d)
    damping = np.array(DAMPING)

    def rhs(_, s):
        q, q_dot = s[:3], s[3:]
        return np.concatenate([q_dot, model.acceleration(q, q_dot, drive - damping * q_dot)])

    errors = []
    for h in (1e-3, 2.5e-4):
        sim = DescriptionSimulation(model, PlantEffects(), 1.0 / H, initial_command=d,
                                    initial_state=(q0, v0), max_substep=h)
        start = sim.energy()   # springs at the held motor positions: conservative but for D
        times, states = [], []
        while not sim.reached(1.0):
            sim.step()
            times.append(sim.time)
            states.append(sim.state)
        truth = solve_ivp(rhs, (0.0, times[-1]), np.concatenate([q0, v0]), method='DOP853',
                          t_eval=times, rtol=1e-12, atol=1e-12)
        errors.append(float(np.max(np.abs(np.array(states)[:, :3] - truth.y[:3].T))))
    assert 128.0 < errors[0] / errors[1] < 512.0
    assert errors[1] < 5e-9
    # the damping did work (MuJoCo's energy with the motors held falls, > 1 mJ in 1 s)
    assert sim.energy() < start - 1e-3


@pytest.mark.parametrize('params, effects', [
    (LegParameters(), PlantEffects()), (MASSIVE, PlantEffects()),
    (LegParameters(), PlantEffects(damping=0.19))], ids=['massless', 'links', 'damped'])
def test_the_legs_description_simulates_as_the_native_leg_engine(params, effects):
    # Two engines, one robot: the leg's URDF (softleg-urdf's, its springs on the absolute
    # link angles) on MuJoCo against the native joint-space plant of the closed-form leg,
    # both RK4 at 1 ms, from the same state under the same driven commands for 3 s; the
    # hardware profile's damping 0.19 N m s/rad on the springs' angles (the leg's joints) in
    # both. The description's massless links weigh MASS_BOUND (a relative change ~1e-10):
    # they agree to 1.9e-11 rad (massless) / 6.9e-12 rad (links) measured; tolerance 1e-10.
    model = load_description(leg_urdf(params))
    native = Simulation(params, effects, 1.0 / H)
    q, q_dot = model.from_joints(np.array(native.state[:2]), np.array(native.state[2:]))
    sim = DescriptionSimulation(model, effects, 1.0 / H, initial_state=(q, q_dot))
    worst, start, swing = 0.0, np.array(native.state[:2]), 0.0
    for k in range(3000):
        t = k * H
        command = (0.05 * math.sin(6.0 * t), -0.03 * math.cos(4.0 * t))
        a, b = native.step(command), sim.step(command)
        worst = max(worst, float(np.max(np.abs(np.subtract(a.position, b.position)))))
        np.testing.assert_allclose(b.effort, a.effort, rtol=0, atol=1e-8)
        swing = max(swing, float(np.max(np.abs(np.array(a.position) - start))))
    assert worst < 1e-10
    assert swing > 0.05   # it moved: the driven leg swings by more than 0.05 rad


def test_dry_friction_of_the_description_dissipates_and_stops_the_swing():
    # The joints' <dynamics friction="0.1"> alone (damping removed): MuJoCo's frictionloss, a
    # friction force of magnitude at most f_j, so the energy never rises and what it loses is
    # at most the Coulomb work sum_j f_j sum_k |q_j(t_k+1) - q_j(t_k)| (the path at 1 kHz;
    # exact Coulomb friction would take all of it, MuJoCo's soft constraint takes 89 % here).
    # Without friction the same swing keeps its energy (the test above); with it the chain is
    # at rest within 3 s (joint rates 5e-5 rad/s measured).
    model = load_description(re.sub(r'damping="[^"]*"', 'damping="0"', three_link_urdf()))
    assert model.friction == {'j1': 0.1, 'j2': 0.1, 'j3': 0.1}
    q0 = model.equilibrium()
    sim = DescriptionSimulation(model, PlantEffects(), 1.0 / H,
                                initial_state=(q0 + np.array([0.05, 0.0, 0.0]), np.zeros(3)))
    friction = np.array([0.1, 0.1, 0.1])
    energies, work, q = [sim.energy()], 0.0, np.array(sim.state[:3])
    while not sim.reached(3.0):
        sim.step()
        q_next = np.array(sim.state[:3])
        work += float(friction @ np.abs(q_next - q))
        q = q_next
        energies.append(sim.energy())
    lost = energies[0] - energies[-1]
    assert np.max(np.diff(energies)) < 1e-9
    assert 0.85 * work < lost <= work
    assert np.max(np.abs(sim.state[3:])) < 1e-3


def test_the_measurement_is_the_springs_angles_by_name(free):
    settings = settings_from_parameters({'robot_description': undamped()})
    sim = settings.simulation()
    assert isinstance(sim, DescriptionSimulation)
    m = sim.measure()
    y = free.spring_matrix @ free.equilibrium()
    np.testing.assert_allclose(m.position, y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.effort, np.array(free.joint_stiffness)
                               * (free.robot.reference - y), rtol=0, atol=1e-9)
    assert settings.profile == 'ideal'
    assert settings.joint_names == free.joints == ('j1', 'j2', 'j3')
    assert settings.engine == 'mujoco'
    with pytest.raises(CommandError, match='3 entries'):
        sim.step((0.0, 0.0))


def test_only_the_sensor_effects_change_live(free):
    # Quantization to 1e-3 rad from the next measurement on (the spring angles rounded to the
    # encoder's grid); the leg's other effects are refused and leave the sensors as they were.
    sim = DescriptionSimulation(free, PlantEffects(), 1.0 / H)
    y = free.spring_matrix @ free.equilibrium()
    sim.set_effects(PlantEffects(encoder_resolution=1e-3))
    m = sim.step()
    np.testing.assert_allclose(m.position, np.round(np.array(sim.state[:3]) / 1e-3) * 1e-3,
                               rtol=0, atol=1e-15)
    assert np.max(np.abs(np.array(m.position) - y)) > 1e-6   # y is off the grid
    with pytest.raises(ParameterError, match=r"effects \['motor_time_constant'\]"):
        sim.set_effects(PlantEffects(motor_time_constant=0.01))
    assert sim.effects == PlantEffects(encoder_resolution=1e-3)


def test_a_joint_limit_ends_the_run(free):
    # Thrown at the 2.5 rad limit: the run ends with one error, every later step the same.
    q0 = free.equilibrium()
    q0[2] = 2.45
    sim = DescriptionSimulation(free, PlantEffects(), 1.0 / H,
                                initial_state=(q0, np.array([0.0, 0.0, 100.0])))
    with pytest.raises(SingularStateError, match='limit'):
        while not sim.reached(1.0):
            sim.step()
    with pytest.raises(SingularStateError):
        sim.step()


@pytest.mark.parametrize('params, message', [
    ({'robot_description': undamped(), 'effects.coulomb_friction': 0.1},
     r"effects \['coulomb_friction'\] are not simulated for a robot description"),
    ({'robot_description': undamped(), 'joint_names': ['a', 'b']}, 'must be 3 distinct'),
    ({'robot': 'description'}, "robot 'description' needs robot_description"),
])
def test_what_a_description_simulation_refuses_is_one_line(params, message):
    with pytest.raises(ParameterError, match=message) as err:
        settings_from_parameters(params)
    assert '\n' not in str(err.value)
