"""The spatial soft quadruped and the URDF floating and planar base joints.

Checked against the independent model of ``test/spatial_quadruped_reference.py`` (own forward
and closed-form inverse kinematics, point-mass clusters, d'Alembert's equations; no URDF, no
MuJoCo): link poses, joint angles, potential, mass matrix, acceleration, the equilibrium, the
six body modes' frequencies (named by their shapes) and exact normal modes integrated by it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh
from spatial_quadruped_reference import Reference, rotation

from softleg_control.description.quadruped import quadruped_urdf
from softleg_control.description.spatial_quadruped import spatial_quadruped_urdf
from softleg_control.errors import DescriptionError, SingularStateError
from softleg_control.manifold import normal_modes
from softleg_control.models.description import load_description
from softleg_control.tools import manifold_cli, urdf_cli

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / 'robots' / 'spatial_quadruped.urdf'
BASE = ('base_x', 'base_y', 'base_z', 'base_roll', 'base_pitch', 'base_yaw')
POSE = np.array([0.01, 0.02, -0.01, 0.05, 0.03, 0.04])   # a base pose off every symmetry
RATES = np.array([0.1, -0.2, 0.3, 0.5, -0.4, 0.6])


@pytest.fixture(scope='module')
def model():
    return load_description(SHIPPED)


@pytest.fixture(scope='module')
def reference():
    return Reference()


def test_shipped_file_is_the_generators_and_the_tools(tmp_path):
    # robots/spatial_quadruped.urdf is `softleg-urdf --robot spatial_quadruped` (default
    # parameters): regenerate it with that command and --out robots/spatial_quadruped.urdf.
    out = tmp_path / 'sq.urdf'
    assert urdf_cli.main(['--robot', 'spatial_quadruped', '--out', str(out)]) == 0
    assert out.read_text() == SHIPPED.read_text() == spatial_quadruped_urdf()


def test_floating_base_coordinates_and_poses(model, reference):
    assert model.coordinates == BASE
    assert model.units == ('m',) * 3 + ('rad',) * 3
    assert len(model.joints) == 12                    # 12 series-elastic springs
    assert model.joint_stiffness == (13.0, 6.5, 6.5) * 4
    positions, quaternions = model.link_poses(POSE)
    base = model.links.index('base_link')
    # The body frame at (0, 0, H) + (x, y, z), turned by R = Rz(yaw) Ry(pitch) Rx(roll): the
    # quaternion (w, x, y, z) of that matrix, to rounding (1e-15).
    expected = np.array([0.0, 0.0, reference.height]) + POSE[:3]
    np.testing.assert_allclose(positions[base], expected, rtol=0, atol=1e-15)
    w, x, y, z = quaternions[base]
    matrix = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                       [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                       [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(matrix, rotation(POSE)[0], rtol=0, atol=1e-15)
    # The legs' joints by MuJoCo and Newton (1e-14 m at the feet) against the closed form:
    # joint errors ~ 1e-14 m / 0.1 m.
    angles, _ = model.to_joints(POSE, np.zeros(6))
    np.testing.assert_allclose(angles, reference.joints(POSE).ravel(), rtol=0, atol=1e-12)
    # The feet stay where the rest pose put them, on the ground.
    for leg, foot in enumerate(('front_left', 'front_right', 'hind_left', 'hind_right')):
        np.testing.assert_allclose(positions[model.links.index(f'{foot}_foot')],
                                   reference.feet[leg], rtol=0, atol=1e-13)


def test_dynamics_equal_the_independent_model(model, reference):
    # Potential: MuJoCo's masses of the massless helper links and feet, 1e-12 kg each at
    # z ~ 0.3 m, add ~4e-11 J (4e-12 relative). Mass matrix: the reference's central
    # differences (step 1e-6: truncation 1e-12, rounding 1e-10 relative). Acceleration: the
    # reference's second differences, 1e-9 relative.
    assert model.potential(POSE) == pytest.approx(float(reference.potential(POSE)[0]),
                                                  rel=1e-11)
    mass = np.asarray(model.mass_matrix(POSE))
    np.testing.assert_allclose(mass, reference.mass_matrix(POSE), rtol=0,
                               atol=1e-9 * np.max(np.abs(mass)))
    acceleration = np.asarray(model.acceleration(POSE, RATES))
    np.testing.assert_allclose(acceleration, reference.acceleration(POSE, RATES), rtol=0,
                               atol=1e-8 * np.max(np.abs(acceleration)))


def test_equilibrium_and_six_named_body_modes(model, reference):
    q_star = model.equilibrium()
    # Independent: Newton on the reference's gradient (rounding 2e-9 N over a stiffness >= 29
    # N/m or N m/rad: 1e-10); by the fore-aft and left-right mirror symmetry only z sags.
    expected = reference.equilibrium()
    np.testing.assert_allclose(q_star, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.delete(q_star, 2), 0.0, rtol=0, atol=1e-12)
    assert -0.02 < q_star[2] < -0.005                  # the body sags 9.4 mm under its weight
    modes = model.linear_modes()
    # Frequencies of the reference's K (Richardson, ~1e-8 relative) and M (1e-10): 1e-7.
    stiffness, mass = reference.stiffness(q_star), reference.mass_matrix(q_star)
    omega = np.sqrt(eigh(stiffness, mass, eigvals_only=True))
    np.testing.assert_allclose(modes.frequencies, omega, rtol=1e-7, atol=0)
    # Each mode by its shape: the coordinate of the largest kinetic-energy share, and the
    # coordinates the mirror symmetries let it couple to (surge-pitch, sway-roll; heave and
    # yaw alone). Shares below 1e-12 are zero to rounding.
    names = {'base_x': 'surge', 'base_y': 'sway', 'base_z': 'heave', 'base_roll': 'roll',
             'base_pitch': 'pitch', 'base_yaw': 'yaw'}
    partners = {'surge': {'base_pitch'}, 'pitch': {'base_x'}, 'sway': {'base_roll'},
                'roll': {'base_y'}, 'heave': set(), 'yaw': set()}
    found = []
    for j in range(6):
        share = modes.shares[:, j]
        name = names[BASE[int(np.argmax(share))]]
        found.append(name)
        assert share.max() > 0.97, (name, share)
        coupled = {BASE[i] for i in np.flatnonzero(share > 1e-12)} - {BASE[np.argmax(share)]}
        assert coupled <= partners[name], (name, share)
    assert found == ['surge', 'sway', 'yaw', 'heave', 'pitch', 'roll']
    np.testing.assert_allclose(modes.frequencies, [8.990955, 10.691643, 19.276391, 30.811705,
                                                    35.808612, 77.415542], rtol=1e-6)


def _integrate_half(reference, turn, period):
    """The reference's orbit from rest at ``turn`` over half a period (DOP853, rtol 1e-7).

    The reference's accelerations carry ~1e-9 relative noise (its differences): a tolerance
    near it only shrinks the steps; 1e-7 is 1e-3 of the 1e-4 the check asks.
    """
    def rhs(_, state):
        return np.concatenate([state[6:], reference.acceleration(state[:6], state[6:])])

    return solve_ivp(rhs, (0.0, 0.5 * period), np.concatenate([turn, np.zeros(6)]),
                     method='DOP853', rtol=1e-7, atol=1e-10, dense_output=True)


@pytest.mark.slow
@pytest.mark.parametrize('mode, amplitude', [(4, 0.01), (6, 0.03), (1, 0.005)])
def test_manifold_json_orbits_periodic_in_the_independent_model(capsys, reference, mode,
                                                                amplitude):
    # heave (4) by 1 cm, roll (6) by 0.03 rad and surge (1) by 5 mm: softleg-manifold's
    # turning points and periods, integrated by the reference, come to rest at the far
    # turning point half a period later (issue 19: rates there below 1e-4 of their peak).
    # The surge family's start orbit (7.8e-5 m) converges only at the integration's
    # rounding floor (issue 20: its residual stalls at ~1e-12 m/s, the steps above 1e-12).
    argv = ['--robot-description', str(SHIPPED), '--mode', str(mode), '--amplitude',
            str(amplitude), '--amplitudes', str(amplitude), '--json']
    assert manifold_cli.main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['coordinates'] == list(BASE)
    assert report['mode'] == mode
    assert report['modal_coordinate'] == {1: 'base_x', 4: 'base_z', 6: 'base_roll'}[mode]
    (orbit,) = report['normal_modes']
    turn = np.array([orbit['turn'][name] for name in BASE])
    far = np.array([orbit['far'][name] for name in BASE])
    assert orbit['amplitude'] == pytest.approx(amplitude, abs=1e-12)
    solution = _integrate_half(reference, turn, orbit['period'])
    rates = solution.sol(np.linspace(0.0, 0.5 * orbit['period'], 201))[6:]
    peak = np.max(np.abs(rates))
    assert np.max(np.abs(solution.y[6:, -1])) < 1e-4 * peak
    # ... at the reported far turning point (rates 1e-4 of the peak over a quarter period
    # move it by ~1e-5 of the swing)
    swing = np.max(np.abs(far - turn))
    np.testing.assert_allclose(solution.y[:6, -1], far, rtol=0, atol=1e-5 * swing)


def test_surge_start_orbit_converges_at_the_rounding_floor(model, reference):
    # Surge (mode 1) from the linear mode at its family's start, 0.02 of the 2^-8 m scale
    # (7.8e-5 m): the residual stalls at ~1e-12 m/s after two Newton steps while the steps
    # stay above 1e-12 (issue 20); Newton stops at the floor (8.6e-12 m/s, the step below
    # 1e-10), within the 12 iterations it used to run out of.
    shooter = normal_modes._Shooter(model, model.mode(1), True, 0.005)
    zeta = shooter.linear_guess(0.02)
    jac = shooter.jacobian(zeta, shooter.residual(zeta))
    zeta, _, iterations = shooter.correct(zeta, jac, np.eye(6)[0], 1e-12, 1.0)
    assert iterations < 12
    assert np.all(np.abs(shooter.residual(zeta)) <= shooter.floor(zeta))
    half, far, _ = shooter.segment(zeta)
    turn = shooter.start(zeta)[:6]
    assert turn[0] == pytest.approx(0.02 * 2.0 ** -8, rel=1e-15)
    # Periodic in the independent model: at rest half a period later (as the families above),
    # at the shooter's far turning point (to 1e-5 of the swing).
    solution = _integrate_half(reference, turn, 2.0 * half)
    rates = solution.sol(np.linspace(0.0, half, 201))[6:]
    assert np.max(np.abs(solution.y[6:, -1])) < 1e-4 * np.max(np.abs(rates))
    swing = np.max(np.abs(far[:6] - turn))
    np.testing.assert_allclose(solution.y[:6, -1], far[:6], rtol=0, atol=1e-5 * swing)


def test_floating_pitch_singularity_is_a_limit(model):
    pose = np.array([0.0, 0.0, 0.0, 0.0, 0.5 * math.pi, 0.0])
    with pytest.raises(SingularStateError, match="joint 'base_pitch' at 1.57"):
        model.check(pose)


def _planar(text: str) -> str:
    """The planar quadruped's URDF with its base chain as one URDF planar joint about -y."""
    start = text.index('<joint name="base_x"')
    end = text.index('</joint>', text.index('<joint name="base_pitch"')) + len('</joint>')
    joint = ('<joint name="base" type="planar"><parent link="odom"/><child link="base_link"/>'
             '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/></joint>')
    text = text[:start] + joint + text[end:]
    for link in ('base_x_link', 'base_z_link'):
        text = text.replace(f'<link name="{link}" />', '')
    return text


def test_planar_joint_is_the_chain_it_stands_for():
    chain = load_description(quadruped_urdf())
    planar = load_description(_planar(quadruped_urdf()))
    # A planar joint about -y: x, z along the frame's axes, the rotation about -y (nose-up),
    # exactly the chain base_x, base_z, base_pitch of the planar quadruped.
    assert planar.coordinates == ('base_x', 'base_z', 'base_pitch')
    np.testing.assert_allclose(planar.equilibrium(), chain.equilibrium(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(planar.linear_modes().frequencies,
                               chain.linear_modes().frequencies, rtol=1e-10)
    np.testing.assert_allclose(planar.linear_modes().frequencies, [1.7500, 12.6674, 30.8914],
                               rtol=3e-5)


@pytest.mark.parametrize('change, message', [
    (lambda t: t.replace('<axis xyz="0 -1 0"/></joint>', '<axis xyz="0 1 1"/></joint>'),
     "joint 'base' <axis>: a planar joint's axis must lie along x, y or z"),
    (lambda t: t.replace('<link name="odom" />', '<link name="odom" /><link name="base_x_link"/>'),
     "joint 'base': its planar coordinates need the name 'base_x_link'"),
])
def test_bad_base_joints_one_line(change, message):
    with pytest.raises(DescriptionError, match=message) as err:
        load_description(change(_planar(quadruped_urdf())))
    assert '\n' not in str(err.value)
