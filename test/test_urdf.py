"""The generated URDFs, read by a URDF parser from PyPI (yourdfpy), against the models.

yourdfpy's forward kinematics (``update_cfg`` then ``get_transform(child, parent)``: the pose of
``child`` in ``parent``) at the relative joint angles of ``joint_angles`` must put the body where
``LegModel.body_position`` says, and agree with ``transforms()`` joint by joint.
"""

import io
import math

import numpy as np
import pytest
import yourdfpy

from softleg_control.description.quadruped import (
    BASE_JOINTS,
    HIP_SPACING,
    quadruped_joint_angles,
    quadruped_transforms,
    quadruped_urdf,
)
from softleg_control.description.tentacle import LINK_LENGTH, tentacle_stiffness, tentacle_urdf
from softleg_control.description.urdf import (
    LEG_JOINTS,
    LEG_LINKS,
    joint_angles,
    leg_urdf,
    transforms,
)
from softleg_control.errors import StateError
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.description import load_description
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import LEG_NAMES, LEG_SIDES, QuadrupedParameters
from softleg_control.tools import urdf_cli

MASSIVE = LegParameters(link_mass=0.15, link_inertia=0.0015)
"""The leg with link masses of ``docs/MODEL.md`` section 8."""


def parse(urdf: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(urdf))


def set_state(robot: yourdfpy.URDF, x1: float, x2: float) -> None:
    robot.update_cfg(joint_angles(x1, x2))


def normal_mode_positions(model: LegModel) -> np.ndarray:
    """Absolute joint positions ``(x1, x2)`` along the exact normal mode through 0.3 rad."""
    orbit = nnm_family(model, [0.3])[0]
    return np.column_stack(model.polar_to_joint(orbit.theta, orbit.r))


def random_positions(count: int) -> np.ndarray:
    """Random leans ``theta`` in +-0.8 rad and knee bends ``phi`` in (0.05, pi - 0.05) rad."""
    rng = np.random.default_rng(12)
    theta = rng.uniform(-0.8, 0.8, count)
    phi = rng.uniform(0.05, math.pi - 0.05, count)
    return np.column_stack((theta + phi / 2, theta - phi / 2))


@pytest.fixture(scope='module', params=[LegParameters(), MASSIVE], ids=['massless', 'massive'])
def leg(request):
    return request.param


@pytest.fixture(scope='module')
def robot(leg):
    return parse(leg_urdf(leg))


def test_the_description_parses_and_validates(robot):
    assert robot.validate(), robot.errors
    assert robot.base_link == 'foot'
    assert sorted(robot.link_map) == sorted(LEG_LINKS)
    # Two revolute joints; the point body rides on the upper link (fixed hip_joint).
    assert robot.actuated_joint_names == list(LEG_JOINTS[:2])
    for joint, (parent, child), kind in zip(LEG_JOINTS, zip(LEG_LINKS[:-1], LEG_LINKS[1:],
                                                             strict=True),
                                            ('revolute', 'revolute', 'fixed'), strict=True):
        spec = robot.joint_map[joint]
        assert (spec.type, spec.parent, spec.child) == (kind, parent, child)
        if kind == 'revolute':
            np.testing.assert_array_equal(spec.axis, [0.0, 1.0, 0.0])


def test_joint_origins_follow_the_link_length():
    b = 0.42
    robot = parse(leg_urdf(LegParameters(link_length=b)))
    # The knee at the top of the lower link, the hip at the top of the upper link: (0, 0, b).
    for joint, height in zip(LEG_JOINTS, (0.0, b, b), strict=True):
        np.testing.assert_array_equal(robot.joint_map[joint].origin[:3, 3], [0.0, 0.0, height])
    for link in ('lower_link', 'upper_link'):
        (visual,) = robot.link_map[link].visuals
        assert visual.geometry.cylinder.length == b
        np.testing.assert_array_equal(visual.origin[:3, 3], [0.0, 0.0, b / 2])


def test_joint_angles_are_the_relative_map_of_the_absolute_ones():
    # Lower link 0.3 rad forward, upper link 0.2 rad back: the knee bends by phi = 0.5 rad.
    assert joint_angles(0.3, -0.2) == {'foot_joint': 0.3, 'knee_joint': -0.2 - 0.3}
    with pytest.raises(StateError, match='x2 must be finite, got nan'):
        joint_angles(0.1, float('nan'))
    with pytest.raises(StateError, match="x1 must be a number, got 'a'"):
        transforms(LegParameters(), 'a', 0.0)


def test_body_at_a_hand_computed_state():
    # b = 0.35 m, x = (0.3, -0.2) rad: p = b (sin 0.3 + sin(-0.2), cos 0.3 + cos(-0.2))
    # = 0.35 (0.2955202 - 0.1986693, 0.9553365 + 0.9800666) = (0.0338978, 0.6773911) m.
    # Forward lean of the lower link puts the body forward (+x); the paper's y is the URDF's z.
    robot = parse(leg_urdf())
    set_state(robot, 0.3, -0.2)
    pose = robot.get_transform('body', 'foot')
    np.testing.assert_allclose(pose[:3, 3], [0.0338978066, 0.0, 0.6773910734], rtol=0,
                               atol=1e-10)
    # The body rides on the upper link (fixed hip_joint): its frame leans by x2 = -0.2 rad.
    np.testing.assert_allclose(pose[:3, :3], [[math.cos(-0.2), 0.0, math.sin(-0.2)],
                                              [0.0, 1.0, 0.0],
                                              [-math.sin(-0.2), 0.0, math.cos(-0.2)]],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize('source', ['normal_mode', 'random'])
def test_forward_kinematics_puts_the_body_where_the_model_says(leg, robot, source):
    model = LegModel(leg)
    positions = normal_mode_positions(model) if source == 'normal_mode' else \
        random_positions(200)
    worst = 0.0
    for x1, x2 in positions:
        set_state(robot, float(x1), float(x2))
        body = robot.get_transform('body', 'foot')[:3, 3]
        px, py = model.body_position(*model.joint_to_polar(float(x1), float(x2)))
        worst = max(worst, float(np.max(np.abs(body - [px, 0.0, py]))))
    assert worst <= 1e-9


def test_transforms_agree_with_the_parsers_forward_kinematics(leg, robot):
    worst = 0.0
    for x1, x2 in np.vstack((normal_mode_positions(LegModel(leg))[::16], random_positions(50))):
        set_state(robot, float(x1), float(x2))
        chain = transforms(leg, float(x1), float(x2))
        assert [(t.parent, t.child) for t in chain] == list(zip(LEG_LINKS[:-1], LEG_LINKS[1:],
                                                                strict=True))
        total = np.eye(4)
        for t in chain:
            assert math.isclose(np.linalg.norm(t.rotation), 1.0, abs_tol=1e-15)
            worst = max(worst, np.max(np.abs(t.matrix() - robot.get_transform(t.child,
                                                                              t.parent))))
            total = total @ t.matrix()
        worst = max(worst, np.max(np.abs(total - robot.get_transform('body', 'foot'))))
    assert worst <= 1e-12


def test_link_masses_appear_as_inertials():
    robot = parse(leg_urdf(MASSIVE))
    body = robot.link_map['body'].inertial
    assert body.mass == 3.0
    np.testing.assert_array_equal(body.inertia, np.zeros((3, 3)))  # a point mass
    for link in ('lower_link', 'upper_link'):
        inertial = robot.link_map[link].inertial
        assert inertial.mass == 0.15
        # Centre of mass at b/2 = 0.175 m along the link; a thin rod along z: Il about x and y.
        np.testing.assert_array_equal(inertial.origin[:3, 3], [0.0, 0.0, 0.175])
        np.testing.assert_array_equal(inertial.inertia, np.diag([0.0015, 0.0015, 0.0]))
    massless = parse(leg_urdf())
    assert massless.link_map['foot'].inertial is None
    for link in ('lower_link', 'upper_link'):
        assert massless.link_map[link].inertial is None


def test_springs_and_motors_are_in_the_description():
    leg = LegParameters(stiffness=30.0, rest_knee_angle=2.5)
    urdf = leg_urdf(leg)
    # phi0 / 2 = (pi - 2.5) / 2 = 0.3207963 rad
    rest = (math.pi - 2.5) / 2
    assert f'spring 1 (stiffness k = 30.0 N m/rad, at rest at {rest!r} rad)' in urdf
    assert f'spring 2 (stiffness k = 30.0 N m/rad, at rest at {-rest!r} rad)' in urdf
    assert 'foot_joint = x1, knee_joint = x2 - x1' in urdf
    # ... and as the softleg extension, which the description model reads as it is.
    model = load_description(urdf)
    assert model.joints == ('joint1', 'joint2') and model.joint_stiffness == (30.0, 30.0)
    np.testing.assert_allclose(model.linear_modes().frequencies,
                               LegModel(leg).linear_modes().frequencies, rtol=1e-8)


def test_cli_prints_and_writes_the_urdf(tmp_path, capsys):
    assert urdf_cli.main(['--link-mass', '0.15', '--link-inertia', '0.0015']) == 0
    assert capsys.readouterr().out == leg_urdf(MASSIVE)
    out = tmp_path / 'urdf' / 'softleg.urdf'
    assert urdf_cli.main(['--link-length', '0.4', '--out', str(out)]) == 0
    assert out.read_text() == leg_urdf(LegParameters(link_length=0.4))
    assert capsys.readouterr().out == ''


def test_cli_reads_the_parameter_file(tmp_path, capsys):
    params = tmp_path / 'leg.yaml'
    params.write_text('/**:\n  ros__parameters:\n    leg:\n      mass: 2.0\n'
                      'softleg_simulator:\n  ros__parameters:\n    leg:\n      link_mass: 0.1\n')
    assert urdf_cli.main(['--params-file', str(params)]) == 0
    assert capsys.readouterr().out == leg_urdf(LegParameters(mass=2.0, link_mass=0.1))


def test_cli_reports_a_bad_parameter(capsys):
    assert urdf_cli.main(['--mass', '-1']) == 1
    assert 'leg.mass must be > 0, got -1.0' in capsys.readouterr().err


# ------------------------------------------------------------------------------- the quadruped

QUADRUPED = QuadrupedParameters(leg=MASSIVE)


def pinned_spring_angles(body: QuadrupedParameters, q) -> list[float]:
    """Spring angles ``y = x + psi`` of the legs with the feet pinned at ``(s a, 0)``.

    The hip relative to its foot, ``p = (x + s a cos psi - s a, z + s a sin psi)``, is the
    single leg's ``r (sin theta, cos theta)``: ``theta = atan2(px, pz)``, ``r = |p|``, and the
    leg model's ``polar_to_joint`` gives the absolute link angles.
    """
    x, z, psi = q
    leg = LegModel(body.leg)
    y = []
    for side in LEG_SIDES:
        a = side * body.hip_offset
        px, pz = x + a * math.cos(psi) - a, z + a * math.sin(psi)
        x1, x2 = leg.polar_to_joint(math.atan2(px, pz), math.hypot(px, pz))
        y += [x1 + psi, x2 + psi]
    return y


def body_poses(count: int) -> np.ndarray:
    """Random body poses ``(x, z, psi)`` around the rest pose ``(0, 0.6527 m, 0)``.

    The longest leg, ``|p| <= hypot(0.05 + 0.3 (1 - cos 0.15), 0.62 + 0.3 sin 0.15) = 0.667 m``,
    stays short of the straight leg's ``2 b = 0.7 m``.
    """
    rng = np.random.default_rng(9)
    return np.column_stack((rng.uniform(-0.05, 0.05, count), rng.uniform(0.5, 0.62, count),
                            rng.uniform(-0.15, 0.15, count)))


@pytest.fixture(scope='module')
def quadruped():
    return parse(quadruped_urdf(QUADRUPED))


def test_the_quadruped_parses_and_validates(quadruped):
    assert quadruped.validate(), quadruped.errors
    assert quadruped.base_link == 'odom'
    legs = [f'{leg}_{joint}_joint' for leg in LEG_NAMES for joint in ('hip', 'knee', 'foot')]
    assert quadruped.actuated_joint_names == list(BASE_JOINTS) + legs
    # 4 base frames (odom, two helpers, base_link) and 3 per leg
    assert len(quadruped.link_map) == 4 + 3 * 4
    assert quadruped.joint_map['base_pitch'].type == 'continuous'
    np.testing.assert_array_equal(quadruped.joint_map['base_pitch'].axis, [0.0, -1.0, 0.0])


def test_quadruped_joint_angles_are_relative():
    q = (0.01, 0.6, 0.1)
    y = [0.4, -0.2, 0.5, -0.1, 0.3, -0.3, 0.2, -0.4]
    angles = quadruped_joint_angles(q, y)
    assert (angles['base_x'], angles['base_z'], angles['base_pitch']) == q
    # hind_left: y1 = 0.3, y2 = -0.3 -> hip y2 = -0.3, knee y1 - y2 = 0.6, foot psi - y1 = -0.2
    assert angles['hind_left_hip_joint'] == -0.3
    assert angles['hind_left_knee_joint'] == 0.3 - -0.3
    assert angles['hind_left_foot_joint'] == 0.1 - 0.3
    with pytest.raises(StateError, match='spring angles y must be 8 values'):
        quadruped_joint_angles(q, y[:7])
    with pytest.raises(StateError, match='body coordinate psi must be finite, got inf'):
        quadruped_joint_angles((0.0, 0.6, math.inf), y)


def test_quadruped_kinematics_puts_hips_and_feet_where_the_model_says(quadruped):
    a = QUADRUPED.hip_offset
    worst_foot = worst_hip = worst_turn = 0.0
    for q in body_poses(100):
        x, z, psi = q
        quadruped.update_cfg(quadruped_joint_angles(q, pinned_spring_angles(QUADRUPED, q)))
        base = quadruped.get_transform('base_link', 'odom')
        # base_link at (x, 0, z); nose-up psi is a rotation by -psi about +y:
        # R_y(-psi) (1, 0, 0) = (cos psi, 0, sin psi), the nose rises.
        np.testing.assert_allclose(base[:3, 3], [x, 0.0, z], rtol=0, atol=1e-15)
        np.testing.assert_allclose(base[:3, 0], [math.cos(psi), 0.0, math.sin(psi)], rtol=0,
                                   atol=1e-15)
        for leg, side in zip(LEG_NAMES, LEG_SIDES, strict=True):
            lateral = 0.5 * HIP_SPACING * (1.0 if leg.endswith('left') else -1.0)
            hip = quadruped.get_transform(f'{leg}_upper_link', 'odom')[:3, 3]
            expected = [x + side * a * math.cos(psi), lateral, z + side * a * math.sin(psi)]
            worst_hip = max(worst_hip, np.max(np.abs(hip - expected)))
            foot = quadruped.get_transform(f'{leg}_foot', 'odom')
            worst_foot = max(worst_foot, np.max(np.abs(foot[:3, 3] - [side * a, lateral, 0.0])))
            worst_turn = max(worst_turn, np.max(np.abs(foot[:3, :3] - np.eye(3))))
    assert worst_hip <= 1e-12
    assert worst_foot <= 1e-9
    assert worst_turn <= 1e-12  # the feet stay upright


def test_quadruped_transforms_agree_with_the_parsers_forward_kinematics(quadruped):
    worst = 0.0
    for q in body_poses(20):
        y = pinned_spring_angles(QUADRUPED, q)
        quadruped.update_cfg(quadruped_joint_angles(q, y))
        chain = quadruped_transforms(QUADRUPED, q, y)
        # one transform per URDF joint: every link but the root is a child exactly once
        assert sorted(t.child for t in chain) == sorted(set(quadruped.link_map) - {'odom'})
        for t in chain:
            worst = max(worst, np.max(np.abs(t.matrix() - quadruped.get_transform(t.child,
                                                                                  t.parent))))
    assert worst <= 1e-12


def test_quadruped_inertials():
    robot = parse(quadruped_urdf(QUADRUPED))
    body = robot.link_map['base_link'].inertial
    assert body.mass == 12.0
    np.testing.assert_array_equal(body.inertia, np.diag([0.0, 0.4, 0.4]))
    for leg in LEG_NAMES:
        for link in ('upper_link', 'lower_link'):
            inertial = robot.link_map[f'{leg}_{link}'].inertial
            assert inertial.mass == 0.15
            # Each centre at c = b/2 above the link's lower end = 0.175 m below its upper end.
            np.testing.assert_array_equal(inertial.origin[:3, 3], [0.0, 0.0, -0.175])
            np.testing.assert_array_equal(inertial.inertia, np.diag([0.0015, 0.0015, 0.0]))
        assert robot.link_map[f'{leg}_foot'].inertial is None


def test_cli_writes_the_quadruped(tmp_path, capsys):
    assert urdf_cli.main(['--robot', 'quadruped', '--hip-offset', '0.25']) == 0
    assert capsys.readouterr().out == quadruped_urdf(QuadrupedParameters(hip_offset=0.25))
    params = tmp_path / 'quadruped.yaml'
    params.write_text('softleg_simulator:\n  ros__parameters:\n    robot: quadruped\n'
                      '    quadruped:\n      body_mass: 10.0\n')
    assert urdf_cli.main(['--params-file', str(params)]) == 0
    assert capsys.readouterr().out == quadruped_urdf(QuadrupedParameters(body_mass=10.0))
    params.write_text('softleg_simulator:\n  ros__parameters:\n    robot: hexapod\n')
    assert urdf_cli.main(['--params-file', str(params)]) == 1
    assert ("robot must be one of ['leg', 'quadruped', 'spatial_quadruped'], got 'hexapod'"
            in capsys.readouterr().err)
    assert urdf_cli.main(['--robot', 'quadruped', '--pitch-inertia', '0']) == 1
    assert 'quadruped.pitch_inertia must be > 0, got 0.0' in capsys.readouterr().err


# ------------------------------------------------------------------------- complete descriptions


@pytest.mark.parametrize('argv', [[], ['--link-mass', '0.15', '--link-inertia', '0.0015'],
                                  ['--robot', 'quadruped'], ['--tentacle', '4']],
                         ids=['leg', 'link_mass_leg', 'quadruped', 'tentacle'])
def test_every_written_description_is_a_model_as_it_is(tmp_path, argv):
    out = tmp_path / 'robot.urdf'
    assert urdf_cli.main([*argv, '--out', str(out)]) == 0
    model = load_description(out)
    assert np.all(model.linear_modes().frequencies > 0.0)
    assert parse(out.read_text()).validate()


def test_the_tentacle_stands_upright_on_its_springs():
    # One link: k = g m L, the rod's inertia about its foot m L^2 / 3 and the gravity moment
    # m g L / 2, so omega^2 = (k - m g L / 2) / (m L^2 / 3) = 3 g / (2 L).
    one = load_description(tentacle_urdf(1))
    assert one.linear_modes().frequencies[0] == pytest.approx(
        math.sqrt(3 * 9.81 / (2 * LINK_LENGTH)), rel=1e-9)
    for n in (2, 6):
        model = load_description(tentacle_urdf(n))
        assert model.coordinates == model.joints == tuple(f'joint{i}' for i in range(1, n + 1))
        np.testing.assert_allclose(model.equilibrium(), 0.0, atol=1e-12)   # upright
        assert model.joint_stiffness == (tentacle_stiffness(n),) * n
        assert model.linear_modes().frequencies[0] > 0.0


def test_cli_refuses_a_directory_and_a_bad_tentacle(tmp_path, capsys):
    assert urdf_cli.main(['--out', str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err == (f'softleg-urdf: error: --out {str(tmp_path)!r} is a directory: give a file '
                   'name\n')
    assert urdf_cli.main(['--tentacle', '0']) == 1
    assert 'tentacle links must be an integer >= 1, got 0' in capsys.readouterr().err
    assert urdf_cli.main(['--tentacle', '3', '--robot', 'leg']) == 1
    assert 'give one robot' in capsys.readouterr().err
