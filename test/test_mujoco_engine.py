"""The MuJoCo engines against the native plant and the feet-pinned quadruped model."""

import math

import mujoco
import numpy as np
import pytest

from softleg_control.errors import ParameterError
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import LEG_NAMES, QuadrupedModel, QuadrupedParameters
from softleg_sim.engines.mujoco import CONTACT_FRICTION_DAMPING, MujocoLeg, MujocoQuadruped
from softleg_sim.engines.native import JointPlant, PlantEffects
from softleg_sim.simulation import joint_state_from_polar

LEG = LegParameters()
DT = 1e-3

# The quadruped on MuJoCo needs mass on its links (a massless knee makes the contact-held leg
# chain infinitely stiff for RK4); 1 g links with their own model keep the comparison exact.
LIGHT = QuadrupedParameters(leg=LegParameters(link_mass=0.001, link_inertia=1e-5))


def _swing_state():
    """A 0.3 rad swing with some radial motion, joint state (x1, x2, x1_dot, x2_dot)."""
    model = LegModel(LEG)
    return joint_state_from_polar(model, 0.3, model.equilibrium_radius(), 0.0, 0.05)


@pytest.mark.parametrize('effects', [
    PlantEffects(),
    PlantEffects(damping=0.19),
    PlantEffects(damping=0.19, motor_time_constant=0.01, lower_link_mass=0.15,
                 upper_link_mass=0.15, lower_link_inertia=0.0015, upper_link_inertia=0.0015,
                 push_force_x=5.0, push_time=1.0, push_duration=0.2),
], ids=['ideal', 'damped', 'lag_links_push'])
def test_leg_agrees_with_the_native_plant(effects):
    # Same ODE, same RK4, same 1 ms step, same held commands (a slow sinusoid of 0.02 rad):
    # the engines differ only by MuJoCo's 1e-10 kg floor masses on massless links (relative
    # 3e-11 in M) and rounding. Measured 1.5e-10 rad (ideal), 5e-11 (damped), 4e-15 (links).
    native, engine = JointPlant(LEG, effects), MujocoLeg(LEG, effects)
    a = b = tuple(_swing_state()) + (0.0, 0.0, 0.0)
    error = 0.0
    for k in range(5000):
        t = k * DT
        command = (0.02 * math.sin(5.0 * t), -0.02 * math.cos(5.0 * t))
        a = native.advance(t, a, command, DT, 1)
        b = engine.advance(t, b, command, DT, 1)
        error = max(error, abs(a[0] - b[0]), abs(a[1] - b[1]))
    assert error < 1e-9
    assert b[4:6] == pytest.approx(a[4:6], abs=1e-9)
    # Dissipated work: trapezoid (MuJoCo) against RK4 quadrature (native) of the same power,
    # O(h^2) ~ 1e-7 relative over 5 s at h = 1 ms.
    assert b[6] == pytest.approx(a[6], rel=1e-6, abs=1e-12)
    assert engine.energy(*b[:6]) == pytest.approx(native.energy(*a[:6]), abs=1e-8)


def test_ideal_leg_conserves_mujoco_energy():
    # MuJoCo's own energy (gravity, tendon springs, kinetic) of the free ideal leg; RK4 at
    # 1 ms drifts ~3e-11 J over 5 s on the native plant (omega h = 0.013 for the radial mode);
    # measured here 1.7e-9 J of 20 J (MuJoCo evaluates mjData.energy inside its step).
    engine = MujocoLeg(LEG)
    state = tuple(_swing_state()) + (0.0, 0.0, 0.0)
    energy = engine.energy(*state[:6])
    assert engine.energy(*state[:6]) == pytest.approx(JointPlant(LEG).energy(*state[:6]),
                                                      abs=1e-9)
    drift = 0.0
    for k in range(5000):
        state = engine.advance(k * DT, state, (0.0, 0.0), DT, 1)
        drift = max(drift, abs(float(np.sum(engine.data.energy)) - energy))
    assert drift < 5e-9


def test_leg_plant_interface_matches_the_native_one():
    effects = PlantEffects(damping=0.19, lower_link_mass=0.15, upper_link_mass=0.1)
    native, engine = JointPlant(LEG, effects), MujocoLeg(LEG, effects)
    state = (0.6, -0.4, 0.3, -0.2, 0.01, -0.02, 0.02, 0.0)
    # Rates: mj_forward against the native closed form (same Lagrangian).
    np.testing.assert_allclose(engine.rates(False, *state), native.rates(False, *state),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(engine.mass_matrix(0.6, -0.4), native.mass_matrix(0.6, -0.4),
                               rtol=1e-9)
    assert engine.potential(0.6, -0.4, 0.01, -0.02) == pytest.approx(
        native.potential(0.6, -0.4, 0.01, -0.02), abs=1e-9)
    assert engine.spring_torque(0.6, -0.4, 0.01, -0.02) == native.spring_torque(
        0.6, -0.4, 0.01, -0.02)
    assert engine.substeps(1e-3, 5e-4) == native.substeps(1e-3, 5e-4) == 2
    assert '<compiler angle="radian"/>' in engine.mjcf


@pytest.fixture(scope='module')
def light():
    return QuadrupedModel(LIGHT)


def test_quadruped_stands_at_the_model_equilibrium(light):
    # Started at the pinned model's q* with the feet where the model pins them. The contact
    # is soft: a foot loaded by F = 29.5 N sinks r = F R / k (the soft constraint at rest),
    # k = 1 / timeconst^2 = 2.5e5 1/s^2, R = (1 - d) / d A with d = 0.9999 and A = 286 1/kg
    # the foot's inverse mass along the normal (0.01 kg foot, the 1 g links' rotation): r =
    # 3.4e-6 m (MuJoCo's efc_R, efc_KBIP), and the undamped heave rings about the sunk pose
    # with the same amplitude, so |z - z*| <= 2 r + preload (1e-7 m) < 1e-5 m.
    q = light.equilibrium()
    y, _ = light.to_joints(q, np.zeros(3))
    sim = MujocoQuadruped(LIGHT)
    sim.reset(y, q)
    start = sim.state()
    worst = np.zeros(3)
    for _ in range(2000):
        sim.advance(np.zeros(8), DT, 1)
        worst = np.maximum(worst, np.abs(sim.data.qpos[:3] - q))
    end = sim.state()
    assert worst[1] < 1e-5
    assert worst[0] < 1e-5 and worst[2] < 1e-5
    # Each foot carries a quarter of the robot: (M + 8 ml) g / 4 + m_f g (pinned feet, no
    # lean at this link mass to 1e-4 N), and stays put.
    load = (LIGHT.body_mass + 8 * 0.001) * 9.81 / 4 + 0.01 * 9.81
    np.testing.assert_allclose(end.foot_force[1::2], load, rtol=0.02)
    np.testing.assert_allclose(end.foot_position, start.foot_position, atol=1e-5)
    # The spring angles report the model's pose.
    np.testing.assert_allclose(end.y, y, atol=1e-4)


def test_quadruped_sways_near_the_model_frequency(light):
    # From rest 0.01 m along the model's sway mode (feet on the ground where the model pins
    # them), the free, undamped quadruped keeps swaying; its frequency from the first and
    # third zero crossing of x - x* (one full period) against the model's linear 1.7469 rad/s
    # (1 g links). Measured -0.3 %: the 1 mm spherical feet roll (the foot centre moves
    # rho dx1) and the contacts give a little; a 1 % band.
    q0 = light.equilibrium()
    modes = light.linear_modes()
    shape = modes.shapes[:, 0] / modes.shapes[0, 0]
    q = q0 + 0.01 * shape
    y, _ = light.to_joints(q, np.zeros(3))
    sim = MujocoQuadruped(LIGHT)
    sim.reset(y, q)
    x = np.empty(8000)
    for k in range(x.size):
        sim.advance(np.zeros(8), DT, 1)
        x[k] = sim.data.qpos[0] - q0[0]
    t = DT * np.arange(1, x.size + 1)
    i = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    crossings = t[i] - x[i] * DT / (x[i + 1] - x[i])
    assert crossings.size >= 4
    omega = 2.0 * math.pi / (crossings[2] - crossings[0])
    assert omega == pytest.approx(modes.frequency('sway'), rel=0.01)
    # Still swaying at the end: the amplitude of the last half period is within 5 % of 0.01 m.
    assert np.max(np.abs(x[i[-2]:i[-1]])) == pytest.approx(0.01, rel=0.05)


def _on_linear_mode(model, mode, amplitude):
    """The state at rest ``amplitude`` along ``mode``'s linear shape (modal coordinate)."""
    modes = model.linear_modes()
    i = model.modes[mode]
    q = model.equilibrium() + amplitude * modes.shapes[:, i] / modes.shapes[i, i]
    y, _ = model.to_joints(q, np.zeros(3))
    return y, q


def test_quadruped_foot_creep_is_the_velocity_product_over_the_friction_damping(light):
    # MuJoCo's friction rows set the contact point's tangential acceleration J qacc = -b v_t
    # and leave out the velocity-product term J_dot q_dot, so the stuck foot's contact point
    # moves at v_t = (J_dot q_dot)_t / b on average. The pitch mode at 0.02 rad (30.9 rad/s,
    # the links swing +-0.023 rad: |x_dot|^2 b sin x1 ~ 0.06 m/s^2 does not average out)
    # makes it largest. Independent truth: MuJoCo's J_dot (mj_jacDot) at the contact point
    # over two seconds (62 periods) after a one-second transient; measured 0.8 % apart. With
    # solref's own b = 2 / timeconst = 1000 1/s the creep was 2.5 times this (59 um/s in the
    # closed loop), below 3e-5 m/s now.
    y, q = _on_linear_mode(light, 'pitch', 0.02)
    sim = MujocoQuadruped(LIGHT)
    sim.reset(y, q)
    model, data = sim.model, sim.data
    lower = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, 'front_left_lower')
    jac, jac_dot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    rows = []
    for k in range(3000):
        sim.advance(np.zeros(8), DT, 1)
        if k >= 1000:
            point = data.contact.pos[0]
            mujoco.mj_jac(model, data, jac, None, point, lower)
            mujoco.mj_jacDot(model, data, jac_dot, None, point, lower)
            rows.append(((jac @ data.qvel)[0], (jac_dot @ data.qvel)[0]))
    velocity, velocity_product = np.mean(rows, axis=0)
    assert velocity == pytest.approx(velocity_product / CONTACT_FRICTION_DAMPING, rel=0.03)
    assert 1e-5 < abs(velocity) < 3e-5


@pytest.mark.parametrize('mode, amplitude, loss', [
    ('heave', 0.01, 3e-4), ('pitch', 0.02, 5e-4), ('sway', 0.02, 5e-4)])
def test_passive_quadruped_loses_little_energy_to_its_contacts(light, mode, amplitude, loss):
    # The free, undamped quadruped from rest along each linear mode (0.107, 0.078, 0.0078 J
    # above the equilibrium at these amplitudes) over 2 s: only the contacts dissipate (the
    # critically damped normal rows ringing, the friction rows' creep F_t v_t). Measured
    # 2.55e-4 J (heave), 3.65e-4 J (pitch; 8.14e-4 J with solref's friction damping of
    # 1000 1/s), 3.82e-4 J (sway; 3.89e-4 J before).
    y, q = _on_linear_mode(light, mode, amplitude)
    sim = MujocoQuadruped(LIGHT)
    sim.reset(y, q)
    start = sim.energy()
    for _ in range(2000):
        sim.advance(np.zeros(8), DT, 1)
    assert 0.0 < start - sim.energy() < loss


def test_quadruped_step_is_refused_beyond_the_friction_stability_limit(light):
    sim = MujocoQuadruped(LIGHT)
    with pytest.raises(ParameterError, match='quadruped step'):
        sim.advance(np.zeros(8), 2e-3, 1)


def test_quadruped_state_reads_the_joints_and_the_contact_forces(light):
    # Mid-pitch (0.02 rad along the linear mode, 50 steps on): the spring angles are
    # y1 = q_hip + q_knee, y2 = q_hip, and each foot's force is MuJoCo's own contact force
    # (mj_contactForce, in the contact frame) rotated to the world, frame^T f, the foot's
    # (F_x, F_z): one sum of three products in both, equal to rounding.
    y, q = _on_linear_mode(light, 'pitch', 0.02)
    sim = MujocoQuadruped(LIGHT)
    sim.reset(y, q)
    for _ in range(50):
        sim.advance(np.full(8, 0.01), DT, 1)
    s, model, data = sim.state(), sim.model, sim.data
    hip, knee = data.qpos[3::2], data.qpos[4::2]
    np.testing.assert_array_equal(s.y, np.stack([hip + knee, hip], -1).ravel())
    np.testing.assert_array_equal(s.q, data.qpos[:3])
    assert data.ncon == 4
    local = np.zeros(6)
    for i, geom in enumerate(data.contact.geom2):
        leg = [model.geom(f'{name}_foot').id for name in LEG_NAMES].index(geom)
        mujoco.mj_contactForce(model, data, i, local)
        world = data.contact.frame[i].reshape(3, 3).T @ local[:3]
        np.testing.assert_allclose(s.foot_force[2 * leg:2 * leg + 2], world[::2], rtol=0,
                                   atol=1e-12)
        np.testing.assert_array_equal(s.foot_position[2 * leg:2 * leg + 2],
                                      data.geom_xpos[geom, ::2])
    assert min(s.foot_force[1::2]) > 0.0
