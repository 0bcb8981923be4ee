"""Robots from their descriptions (``softleg_control.models.description``).

Three kinds of truth: the closed-form leg and quadruped (their descriptions written by
``softleg-urdf``'s generators must give the same model), a planar 3-link robot whose URDF and
whose Lagrangian model are both written here by hand, independently of the loader, and the
documented facts of ``docs/MODEL.md``.
"""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.optimize import root

from softleg_control.control.controller import Controller, Status
from softleg_control.description.quadruped import quadruped_urdf
from softleg_control.description.urdf import leg_urdf
from softleg_control.errors import DescriptionError, SingularStateError, StateError
from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models import MODELS
from softleg_control.models.description import (
    DescriptionModel,
    DescriptionParameters,
    load_description,
)
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import QuadrupedModel, QuadrupedParameters

pytestmark = pytest.mark.unit

MASSIVE = LegParameters(link_mass=0.15, link_inertia=0.0015)

# ------------------------------------------------------------------ a 3-link robot, by hand

LENGTHS = (0.3, 0.25, 0.2)          # l_i [m]
MASSES = (0.5, 0.4, 0.3)            # m_i [kg], uniform rods: centre at l/2, I = m l^2 / 12
STIFFNESS = (30.0, 20.0, 10.0)      # k_i [N m/rad] on the relative joint angles
REFERENCES = (0.1, -0.05, 0.2)      # rest angles [rad]: the robot leans at rest
DAMPING = (0.01, 0.02, 0.03)        # [N m s/rad], read and exposed only
G = 9.81


def three_link_urdf(springs: bool = True) -> str:
    """A standing planar 3-link chain on revolute joints about +y (x forward, z up).

    Each link's frame sits at its lower joint with z along the link; the next joint at
    (0, 0, length). Springs in Gazebo's convention on each joint (relative angles).
    """
    parts = ['<?xml version="1.0"?>', '<robot name="three_link">', '<link name="ground"/>']
    parent = 'ground'
    for i, (length, m) in enumerate(zip(LENGTHS, MASSES, strict=True), start=1):
        inertia = m * length * length / 12.0
        parts.append(
            f'<link name="link{i}"><inertial><origin xyz="0 0 {length / 2!r}" rpy="0 0 0"/>'
            f'<mass value="{m!r}"/><inertia ixx="{inertia!r}" ixy="0" ixz="0" '
            f'iyy="{inertia!r}" iyz="0" izz="1e-9"/></inertial>'
            f'<collision><geometry><cylinder radius="0.01" length="{length!r}"/></geometry>'
            f'</collision></link>')
        offset = 0.0 if i == 1 else LENGTHS[i - 2]
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="0 0 {offset!r}" rpy="0 0 0"/>'
            f'<axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="{2.0 * i!r}" '
            f'velocity="5"/><dynamics damping="{DAMPING[i - 1]!r}" friction="0.1"/></joint>')
        if springs:
            parts.append(f'<gazebo reference="j{i}"><springStiffness>{STIFFNESS[i - 1]!r}'
                         f'</springStiffness><springReference>{REFERENCES[i - 1]!r}'
                         f'</springReference></gazebo>')
        parent = f'link{i}'
    parts.append('</robot>')
    return '\n'.join(parts) + '\n'


def three_link_mjcf() -> str:
    """The same robot in MJCF (joint stiffness / springref)."""
    body, close = '', ''
    z = 0.0
    for i, (length, m) in enumerate(zip(LENGTHS, MASSES, strict=True), start=1):
        inertia = m * length * length / 12.0
        body += (f'<body name="link{i}" pos="0 0 {z!r}"><joint name="j{i}" type="hinge" '
                 f'axis="0 1 0" stiffness="{STIFFNESS[i - 1]!r}" '
                 f'springref="{REFERENCES[i - 1]!r}" damping="{DAMPING[i - 1]!r}" '
                 f'range="-2.5 2.5" limited="true"/>'
                 f'<inertial pos="0 0 {length / 2!r}" mass="{m!r}" '
                 f'diaginertia="{inertia!r} {inertia!r} 1e-9"/>')
        close += '</body>'
        z = length
    return (f'<mujoco model="three_link"><compiler angle="radian"/>'
            f'<worldbody>{body}{close}</worldbody></mujoco>')


class ThreeLink:
    """The 3-link chain's Lagrangian, by hand (absolute angles ``phi = cumsum(q)``).

    Link ``k``'s centre ``p_k = sum_{i<k} l_i u(phi_i) + c_k u(phi_k)``, ``u = (sin, cos)``
    (x, z). With ``a_ki = l_i (i < k), c_k (i = k)``: ``M_ij = H_ij cos(phi_i - phi_j) +
    delta_ij I_i``, ``H_ij = sum_k m_k a_ki a_kj``, and Lagrange's equations

        sum_j M_ij phi_ddot_j + H_ij sin(phi_i - phi_j) phi_dot_j^2 = g G_i sin(phi_i) + Q_i

    with ``G_i = sum_k m_k a_ki`` and ``Q`` the springs' torques mapped to absolute angles
    (``Q_phi = T^-T Q_q``, ``T = dphi/dq`` the lower-triangular ones).
    """

    def __init__(self):
        n = len(LENGTHS)
        a = np.zeros((n, n))
        for k in range(n):
            a[k, :k] = LENGTHS[:k]
            a[k, k] = LENGTHS[k] / 2.0
        m = np.array(MASSES)
        self.h = np.einsum('k,ki,kj->ij', m, a, a)
        self.gravity = m @ a
        self.inertia = m * np.array(LENGTHS) ** 2 / 12.0
        self.t = np.tril(np.ones((n, n)))
        self.k = np.array(STIFFNESS)
        self.q0 = np.array(REFERENCES)

    def mass_phi(self, phi):
        return self.h * np.cos(phi[:, None] - phi[None, :]) + np.diag(self.inertia)

    def mass(self, q):
        return self.t.T @ self.mass_phi(self.t @ q) @ self.t

    def potential(self, q):
        phi = self.t @ q
        return G * self.gravity @ np.cos(phi) + 0.5 * self.k @ (q - self.q0) ** 2

    def acceleration(self, q, q_dot):
        phi, phi_dot = self.t @ q, self.t @ q_dot
        force_phi = (G * self.gravity * np.sin(phi)
                     - (self.h * np.sin(phi[:, None] - phi[None, :])) @ phi_dot ** 2)
        force_q = self.t.T @ force_phi + self.k * (self.q0 - q)
        return np.linalg.solve(self.mass(q), force_q)

    def static_torque(self, q):
        return self.acceleration(q, np.zeros(3))

    def equilibrium(self):
        return root(self.static_torque, self.q0, tol=1e-15).x

    def stiffness(self, q):
        """``K = d^2 V/dq^2``: springs plus gravity, ``-g G_i cos(phi_i)`` in absolute angles."""
        phi = self.t @ q
        return np.diag(self.k) + self.t.T @ np.diag(-G * self.gravity * np.cos(phi)) @ self.t

    def frequencies(self):
        q = self.equilibrium()
        return np.sqrt(scipy.linalg.eigh(self.stiffness(q), self.mass(q), eigvals_only=True))


@pytest.fixture(scope='module')
def three_link():
    return load_description(three_link_urdf())


# ------------------------------------------------------------------ built-ins from descriptions


@pytest.mark.parametrize('params, facts', [
    (LegParameters(), (4.908222, 12.667383)),
    (MASSIVE, (4.778915, 11.628184)),
], ids=['leg', 'link_mass_leg'])
def test_the_legs_from_their_descriptions(params, facts):
    model = load_description(leg_urdf(params))
    closed = LegModel(params)
    assert model.coordinates == ('foot_joint', 'knee_joint')
    assert model.joints == ('joint1', 'joint2')
    frequencies = model.linear_modes().frequencies
    # The documented facts, to the 7 digits given: 1e-6 relative.
    np.testing.assert_allclose(frequencies, facts, rtol=1e-6)
    # Exactly: in joint angles x at rest the kinetic term's derivatives vanish, so
    # K = diag(k - G1 cos x1, k - G2 cos x2) and M = [[m11, h cos phi], [h cos phi, m22]]
    # (docs/MODEL.md section 8) give omega^2 as the generalized eigenvalues.
    body = closed.body
    x1, x2 = closed.polar_to_joint(*closed.equilibrium())
    stiffness = np.diag([body.stiffness - body.gravity_1 * math.cos(x1),
                         body.stiffness - body.gravity_2 * math.cos(x2)])
    coupling = body.h * math.cos(x1 - x2)
    mass = np.array([[body.m11, coupling], [coupling, body.m22]])
    exact = np.sqrt(scipy.linalg.eigh(stiffness, mass, eigvals_only=True))
    np.testing.assert_allclose(frequencies, exact, rtol=1e-10)
    # The equilibrium in the common space, the spring (absolute link) angles y = (x1, x2).
    y, _ = model.to_joints(model.equilibrium(), np.zeros(2))
    np.testing.assert_allclose(y, closed.polar_to_joint(*closed.equilibrium()), rtol=0,
                               atol=1e-10)
    assert model.equilibrium_energy() == pytest.approx(closed.equilibrium_energy(), abs=1e-9)


def test_the_quadruped_from_its_description():
    model = load_description(quadruped_urdf())
    closed = QuadrupedModel()
    assert model.coordinates == ('base_x', 'base_z', 'base_pitch')
    assert model.joints == closed.joints
    # The facts to their 4 decimals, and the closed form (1.7500044 ...) to 1e-9 relative.
    np.testing.assert_allclose(model.linear_modes().frequencies, (1.7500, 12.6674, 30.8914),
                               rtol=0, atol=5e-5)
    np.testing.assert_allclose(model.linear_modes().frequencies,
                               closed.linear_modes().frequencies, rtol=1e-9)
    y, _ = model.to_joints(model.equilibrium(), np.zeros(3))
    y_closed, _ = closed.to_joints(closed.equilibrium(), np.zeros(3))
    np.testing.assert_allclose(y, y_closed, rtol=0, atol=1e-10)


@pytest.mark.parametrize('leg', [LegParameters(), MASSIVE], ids=['massless', 'link_mass'])
def test_the_quadrupeds_reduced_dynamics_are_the_closed_forms(leg):
    # The pinned feet hang at z_f below base_z = 0 in the rest pose, so the closed form's body
    # height is z = base_z - z_f (x and pitch coincide). At states with velocity this checks
    # M_r = A^T M A, the bias and the curvature term A_dot q_dot together (Kane's equations
    # of the closed form against MuJoCo's reduced dynamics).
    body = QuadrupedParameters(leg=leg)
    model = load_description(quadruped_urdf(body))
    closed = QuadrupedModel(body)
    foot_z = model.robot.foot_targets[0, 2]
    rng = np.random.default_rng(3)
    q_star = np.array([0.0, 0.6527, 0.0])
    for _ in range(5):
        q = q_star + rng.uniform(-0.03, 0.03, 3)
        v = rng.uniform(-0.5, 0.5, 3)
        mine = q - np.array([0.0, -foot_z, 0.0])
        np.testing.assert_allclose(model.mass_matrix(mine), closed.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(model.acceleration(mine, v), closed.acceleration(q, v),
                                   rtol=0, atol=1e-7)
        np.testing.assert_allclose(model.to_joints(mine, v)[0], closed.to_joints(q, v)[0],
                                   atol=1e-12)
        # Least-norm spring torques of a generalized force: one A = dy/dq, one answer.
        tau = rng.uniform(-5.0, 5.0, 3)
        np.testing.assert_allclose(model.joint_torques(mine, tau), closed.joint_torques(q, tau),
                                   atol=1e-9)
        (back, back_dot) = model.from_joints(*closed.to_joints(q, v))
        np.testing.assert_allclose(back, mine, atol=1e-10)
        np.testing.assert_allclose(back_dot, v, atol=1e-9)


def test_the_legs_dynamics_are_the_closed_forms():
    for params in (LegParameters(), MASSIVE):
        model, closed = load_description(leg_urdf(params)), LegModel(params)
        rng = np.random.default_rng(5)
        for _ in range(10):
            polar = (rng.uniform(-0.3, 0.3), rng.uniform(0.5, 0.68))
            polar_dot = (rng.uniform(-2, 2), rng.uniform(-1, 1))
            (x1, x2), (v1, v2) = closed.to_joints(polar, polar_dot)
            q, q_dot = np.array([x1, x2 - x1]), np.array([v1, v2 - v1])
            a1, a2 = closed.body.joint_acceleration(x1, x2, v1, v2)
            np.testing.assert_allclose(model.acceleration(q, q_dot), [a1, a2 - a1], rtol=1e-9,
                                       atol=1e-9)
            assert model.energy(q, q_dot) == pytest.approx(closed.energy(polar, polar_dot),
                                                           abs=1e-9)


def test_the_legs_embedding_from_its_description_is_the_closed_forms():
    # The description's modal coordinate is foot_joint = x1, not theta: the two fits are
    # polynomials of the same invariant manifold in different charts. Compared in the joint
    # space: at samples (theta, theta_dot), the closed form predicts (x1, x2, x1_dot, x2_dot);
    # the description's embedding at that (x1, x1_dot) must predict the same x2 and x2_dot.
    # Both fits converge to the exact manifold as A^(order + 1): order 8 over 0.04 rad.
    leg, model = LegModel(), load_description(leg_urdf())
    closed = fit_embedding(leg, order=8, amplitude=0.04)
    mine = fit_embedding(model, order=8, amplitude=0.04)
    assert mine.coordinates == ('foot_joint', 'knee_joint')
    rng = np.random.default_rng(7)
    omega = leg.linear_frequency()
    theta, theta_dot = rng.uniform(-0.02, 0.02, 300), omega * rng.uniform(-0.02, 0.02, 300)
    r, r_dot = closed(theta, theta_dot)
    (x1, x2), (v1, v2) = leg.to_joints((theta, r), (theta_dot, r_dot))
    knee, knee_dot = mine(x1, v1)
    assert np.max(np.abs(x1 + knee - x2)) <= 1e-9
    assert np.max(np.abs(v1 + knee_dot - v2)) <= 1e-9


# ------------------------------------------------------------------ a robot nobody here wrote


def test_the_three_link_robot_against_its_hand_written_lagrangian(three_link):
    hand = ThreeLink()
    assert three_link.coordinates == ('j1', 'j2', 'j3')
    assert three_link.joints == ('j1', 'j2', 'j3')
    np.testing.assert_allclose(three_link.equilibrium(), hand.equilibrium(), rtol=0, atol=1e-6)
    np.testing.assert_allclose(three_link.equilibrium(), hand.equilibrium(), rtol=0,
                               atol=1e-11)   # what it really reaches
    np.testing.assert_allclose(three_link.linear_modes().frequencies, hand.frequencies(),
                               rtol=1e-5)
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, v = rng.uniform(-0.6, 0.6, 3), rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(three_link.mass_matrix(q), hand.mass(q), atol=1e-10)
        np.testing.assert_allclose(three_link.acceleration(q, v), hand.acceleration(q, v),
                                   rtol=1e-8, atol=1e-8)
        assert three_link.potential(q) == pytest.approx(hand.potential(q), abs=1e-10)


def test_every_reported_orbit_is_periodic_under_the_hand_written_model(three_link):
    hand = ThreeLink()
    orbits = nnm_family(three_link, [0.05, -0.05, 0.15])
    assert len(orbits) == 3
    for orbit in orbits:
        def rhs(_, state):
            return np.concatenate([state[3:], hand.acceleration(state[:3], state[3:])])

        start = np.concatenate([orbit.q_turn, np.zeros(3)])
        path = solve_ivp(rhs, (0.0, orbit.period / 2), start, rtol=1e-12, atol=1e-12,
                         dense_output=True)
        peak = np.max(np.abs(path.sol(np.linspace(0, orbit.period / 2, 400))[3:]))
        # A brake orbit is at rest again at half its period, at the far turning point.
        assert np.max(np.abs(path.y[3:, -1])) < 1e-4 * peak
        np.testing.assert_allclose(path.y[:3, -1], orbit.q_far, atol=1e-6)


def test_mjcf_and_urdf_of_one_robot_are_one_model(three_link):
    mjcf = load_description(three_link_mjcf())
    assert mjcf.coordinates == three_link.coordinates
    np.testing.assert_allclose(mjcf.linear_modes().frequencies,
                               three_link.linear_modes().frequencies, rtol=1e-10)
    np.testing.assert_allclose(mjcf.equilibrium(), three_link.equilibrium(), atol=1e-12)
    assert mjcf.damping == dict(zip(('j1', 'j2', 'j3'), DAMPING, strict=True))


def test_springs_from_a_yaml_file_over_several_joints(tmp_path):
    # The leg's springs as a YAML beside a spring-less URDF: the same model as the extension.
    params = LegParameters()
    urdf = leg_urdf(params)
    bare = '\n'.join(line for line in urdf.splitlines() if 'softleg:' not in line
                     or 'xmlns' in line)
    half = 0.5 * params.rest_knee_bend
    springs = tmp_path / 'springs.yaml'
    springs.write_text(
        f'gravity: 9.81\nsprings:\n'
        f'  - {{name: joint1, stiffness: 25.0, reference: {half!r}, joints: {{foot_joint: 1}}}}\n'
        f'  - {{name: joint2, stiffness: 25.0, reference: {-half!r},\n'
        f'     joints: {{foot_joint: 1.0, knee_joint: 1.0}}}}\n')
    path = tmp_path / 'leg.urdf'
    path.write_text(bare)
    model = load_description(path, springs)
    np.testing.assert_allclose(model.linear_modes().frequencies,
                               load_description(urdf).linear_modes().frequencies, rtol=1e-12)


def test_joint_data_limits_and_margin(three_link):
    joints = three_link.description_joints
    assert [j.effort for j in joints] == [2.0, 4.0, 6.0]
    assert [(j.lower, j.upper) for j in joints] == [(-2.5, 2.5)] * 3
    assert three_link.friction == {'j1': 0.1, 'j2': 0.1, 'j3': 0.1}
    # y = q here (one spring per joint): the nearest limit to (0.1, 2.4, 0) is j2's, 0.1 away.
    assert three_link.margin((0.1, 2.4, 0.0)) == pytest.approx(0.1, abs=1e-12)
    with pytest.raises(SingularStateError, match="joint 'j2' at 2.5 rad is at or beyond"):
        three_link.check((0.0, 2.5, 0.0))
    with pytest.raises(StateError, match='must be finite'):
        three_link.check((0.0, float('nan'), 0.0))
    # The leg's knee limit (-pi, 0) is its straight-leg singularity: margin = the knee bend.
    leg = load_description(leg_urdf())
    assert leg.margin((0.5, 0.2)) == pytest.approx(0.3, abs=1e-12)


def test_broadcast_arrays_are_the_samples_one_by_one(three_link):
    rng = np.random.default_rng(2)
    q, v = rng.uniform(-0.5, 0.5, (3, 4, 2)), rng.uniform(-1, 1, (3, 1, 2))
    tau = rng.uniform(-1, 1, (3, 4, 2))
    acc = three_link.acceleration(q, v, tau)
    mass = three_link.mass_matrix(q)
    assert acc.shape == (3, 4, 2) and mass.shape == (4, 2, 3, 3)
    assert three_link.potential(q).shape == (4, 2)
    for i in range(4):
        for j in range(2):
            np.testing.assert_array_equal(acc[:, i, j], three_link.acceleration(
                tuple(q[:, i, j]), tuple(v[:, 0, j]), tuple(tau[:, i, j])))
            np.testing.assert_array_equal(mass[i, j], three_link.mass_matrix(q[:, i, j]))


def test_joint_maps_are_each_others_inverse():
    model = load_description(leg_urdf())
    q, v = np.array([0.3, -0.7]), np.array([0.4, -1.0])
    y, y_dot = model.to_joints(q, v)
    np.testing.assert_allclose(y, [0.3, -0.4], atol=1e-15)   # x2 = foot + knee
    back, back_dot = model.from_joints(y, y_dot)
    np.testing.assert_allclose(back, q, atol=1e-15)
    np.testing.assert_allclose(back_dot, v, atol=1e-15)
    # Virtual work: tau_q = C^T tau_y.
    tau_y = model.joint_torques(q, (1.5, -0.5))
    np.testing.assert_allclose(model.spring_matrix.T @ tau_y, (1.5, -0.5), atol=1e-14)


def test_the_model_is_a_registered_plug_in_with_a_hashable_identity(three_link):
    assert MODELS['description'] is DescriptionModel
    again = DescriptionModel(DescriptionParameters(three_link_urdf()))
    assert hash(again.params) == hash(three_link.params) and again.params == three_link.params
    embedding = fit_embedding(three_link, order=2, amplitude=0.05)
    assert Embedding.from_dict(embedding.to_dict()) == embedding


# ------------------------------------------------------------------ bad input: one line each


@pytest.mark.parametrize('text, message', [
    ('<robot', 'robot description is not XML'),
    ('<sdf/>', 'must be a URDF <robot> or an MJCF <mujoco>, got <sdf>'),
    (three_link_urdf().replace('type="revolute"', 'type="spherical"', 1),
     "joint 'j1': type must be one of"),
    (three_link_urdf().replace('<springStiffness>30.0', '<springStiffness>-3', 1),
     "<gazebo> spring 'j1': stiffness must be > 0, got '-3'"),
    (three_link_urdf().replace('<springReference>0.1', '<springReference>abc', 1),
     "<gazebo> spring 'j1': reference must be a number, got 'abc'"),
    (three_link_urdf().replace('<gazebo reference="j2">', '<gazebo reference="j9">'),
     "spring 'j9': no non-fixed joint named 'j9'"),
    (three_link_urdf(springs=False), 'has no springs'),
    (three_link_urdf().replace('<gazebo reference="j3">', '<gazebo reference="j2">'),
     "spring 'j2' declared twice"),
    (three_link_urdf().replace('lower="-2.5" upper="2.5" effort="2.0"',
                               'lower="1" upper="-1" effort="2.0"'),
     "joint 'j1' <limit>: lower 1.0 > upper -1.0"),
    (re.sub(r'(<link name="link3">)<inertial>.*?</inertial>', r'\1', three_link_urdf()),
     "joint 'j3' moves no mass"),
    ('<mujoco><worldbody><body><freejoint name="f"/><geom size="0.1"/></body></worldbody>'
     '</mujoco>', "MJCF joint 'f': free and ball joints are not supported"),
])
def test_malformed_descriptions_name_the_element(text, message):
    with pytest.raises(DescriptionError, match=message) as error:
        load_description(text)
    assert '\n' not in str(error.value)


def test_springs_that_leave_a_joint_free_are_refused():
    urdf = three_link_urdf().replace(
        '<gazebo reference="j3"><springStiffness>10.0</springStiffness><springReference>0.2'
        '</springReference></gazebo>', '')
    with pytest.raises(DescriptionError, match=r'do not determine the joints .* rank 2 < 3'):
        load_description(urdf)


@pytest.mark.parametrize('springs, message', [
    ('springs: {a: 1}\n', 'springs must be a list'),
    ('sprongs: []\n', "unknown keys \\['sprongs'\\]"),
    ('springs:\n  - {name: s, stiffness: 1, reference: 0}\n', 'each spring needs'),
    ('springs:\n  - {name: s, stiffness: 0, reference: 0, joints: {j1: 1}}\n',
     "springs YAML spring 's': stiffness must be > 0"),
    ('[unclosed\n', 'springs YAML is not YAML'),
    ('feet: [nope]\n', "foot 'nope': no link of that name"),
    ('feet: [link3]\n', r"feet \['link3'\] leave no leg joint"),
])
def test_malformed_springs_name_the_entry(springs, message):
    with pytest.raises(DescriptionError, match=message) as error:
        load_description(three_link_urdf(springs='feet' in springs), springs)
    assert '\n' not in str(error.value)


def test_a_missing_file_is_one_line(tmp_path):
    with pytest.raises(DescriptionError, match="cannot read the robot description '.*nope"):
        load_description(tmp_path / 'nope.urdf')


def test_damped_motion_is_not_in_the_model(three_link):
    # Conservative: energy is kept along a trajectory although the URDF has damping.
    q0 = three_link.equilibrium() + 0.2

    def rhs(_, state):
        return three_link.state_derivative(state)

    path = solve_ivp(rhs, (0.0, 1.0), np.concatenate([q0, np.zeros(3)]), rtol=1e-11,
                     atol=1e-11)
    energies = [three_link.energy(s[:3], s[3:]) for s in path.y.T]
    assert max(energies) - min(energies) < 1e-8
    assert math.isclose(three_link.gravity, 9.81)


def test_softleg_manifold_reads_a_description_and_its_springs(tmp_path):
    # The 3-link robot as a spring-less URDF plus a springs YAML, through the console tool.
    urdf, springs = tmp_path / 'three_link.urdf', tmp_path / 'springs.yaml'
    urdf.write_text(three_link_urdf(springs=False))
    springs.write_text('springs:\n' + ''.join(
        f'  - {{name: j{i}, stiffness: {k!r}, reference: {r!r}, joints: {{j{i}: 1.0}}}}\n'
        for i, (k, r) in enumerate(zip(STIFFNESS, REFERENCES, strict=True), start=1)))
    done = subprocess.run(
        [sys.executable, '-m', 'softleg_control.tools.manifold_cli', '--robot-description',
         str(urdf), '--springs', str(springs), '--amplitudes', '0.05', '--json'],
        capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    hand = ThreeLink()
    names = ('j1', 'j2', 'j3')
    assert data['coordinates'] == list(names) and data['mode'] == 1
    equilibrium = [data['equilibrium']['coordinates'][name] for name in names]
    np.testing.assert_allclose(equilibrium, hand.equilibrium(), rtol=0, atol=1e-6)
    np.testing.assert_allclose([m['frequency'] for m in data['linear_modes']],
                               hand.frequencies(), rtol=1e-5)
    (orbit,) = data['normal_modes']
    modal = data['modal_coordinate']
    assert math.isclose(orbit['turn'][modal] - data['equilibrium']['coordinates'][modal],
                        orbit['amplitude'], abs_tol=1e-12)
    turn = np.array([orbit['turn'][name] for name in names])
    path = solve_ivp(lambda _, s: np.concatenate([s[3:], hand.acceleration(s[:3], s[3:])]),
                     (0.0, orbit['period'] / 2), np.concatenate([turn, np.zeros(3)]),
                     rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(path.y[3:, -1])) < 1e-4 * np.max(np.abs(path.y[3:]))


def test_the_controller_runs_on_a_description():
    # Controller.step on the leg's description, along a swing: every step OK, the energy it
    # reports the model's on the manifold point it tracks, the command finite.
    leg, model = LegModel(), load_description(leg_urdf())
    controller = Controller(model, fit_embedding(model, 4, 0.3))
    theta_star, r_star = leg.equilibrium()
    for i in range(200):
        y = leg.polar_to_joint(theta_star + 0.2 * math.sin(5e-3 * i), r_star)
        out = controller.step(y, i * 1_000_000)
        if i == 0:
            continue
        assert out.status is Status.OK, out.reason
        assert all(math.isfinite(c) for c in out.command)
        assert out.energy == pytest.approx(model.energy(out.X, out.X_dot), abs=1e-12)


def test_the_leg_in_mjcf_with_a_fixed_tendon_spring():
    # MJCF's own springs: joint1 as the foot joint's stiffness/springref, joint2 (on the upper
    # link's absolute angle, foot + knee) as a fixed tendon's stiffness/springlength. The
    # massless lower link needs MuJoCo's boundmass/boundinertia in MJCF, as the loader sets
    # them for URDF.
    p = LegParameters()
    half, b = 0.5 * p.rest_knee_bend, p.link_length
    mjcf = f'''<mujoco model="leg"><compiler angle="radian" boundmass="1e-12"
      boundinertia="1e-12"/><option gravity="0 0 -{p.gravity!r}"/>
      <worldbody><body name="lower"><joint name="foot_joint" type="hinge" axis="0 1 0"
          stiffness="{p.stiffness!r}" springref="{half!r}" range="-1.5708 1.5708"/>
        <body name="upper" pos="0 0 {b!r}"><joint name="knee_joint" type="hinge" axis="0 1 0"
            range="-3.14159 0"/>
          <body name="body" pos="0 0 {b!r}"><inertial pos="0 0 0" mass="{p.mass!r}"
              diaginertia="1e-12 1e-12 1e-12"/></body></body></body></worldbody>
      <tendon><fixed name="joint2" stiffness="{p.stiffness!r}" springlength="{-half!r}">
        <joint joint="foot_joint" coef="1"/><joint joint="knee_joint" coef="1"/></fixed>
      </tendon></mujoco>'''
    model = load_description(mjcf)
    assert model.joints == ('foot_joint', 'joint2')
    np.testing.assert_allclose(model.spring_matrix, [[1.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(model.linear_modes().frequencies, (4.908222, 12.667383),
                               rtol=1e-6)
