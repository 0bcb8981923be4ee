"""Identification of a description robot: a 3-link tentacle with perturbed masses and a spring.

The truth ("hardware") is ``tentacle_urdf(3)`` with its links' masses and inertias scaled by
1.1, 0.9 and 1.05 (centres of mass kept), joint2's spring 3 % stiffer and 0.002 N m s/rad of
viscous damping on every joint (URDF ``<dynamics>``), simulated on MuJoCo with the ideal
profile. The identifier knows the nominal ``tentacle_urdf(3)`` (the prior) and the first link's
weighed mass (0.055 kg: the common scale of all masses, stiffnesses and damping is not
observable from positions and commands), and the bag of one ``softleg-experiment --excite``
run.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from softleg_control.description.tentacle import LINK_LENGTH, LINK_MASS, tentacle_urdf
from softleg_control.errors import IdentificationError
from softleg_control.identification.cli import main as identify_main
from softleg_control.identification.cli import recording_of_bag
from softleg_control.identification.description import DescriptionRegressor
from softleg_control.identification.excitation import ExcitationDesign
from softleg_control.identification.excite import run_excitation, spring_excitation
from softleg_control.identification.fit import identify
from softleg_control.models.description import NAMESPACE, load_description
from softleg_sim.profiles import load_profile
from softleg_sim.tools.experiment_cli import main as experiment

pytestmark = pytest.mark.unit

SCALES = {'link1': 1.1, 'link2': 0.9, 'link3': 1.05}
"""The truth's mass (and inertia) scale of each link."""

STIFFER = 1.03
"""joint2's spring stiffness in the truth over the nominal."""

DAMPING = 0.002
"""The truth's viscous damping on every joint [N m s/rad] (a damping ratio of about 2 % on the
slowest mode: 8.35 rad/s, about joint1 an inertia of about 0.006 kg m^2)."""

SECONDS = 20
"""Simulated excitation [s] (one segment and free decay of 15 s, and 5 s more): the errors
below come out 10 to 100 times inside their bounds, a longer run is not needed."""


ROBUST_SECONDS = 12
"""Simulated excitation [s] of the robustness runs: 11 s after the filter's edges, just above
the fit's 10 s (one to four minutes of wall time each at a load of 10 to 30)."""

HARDWARE_NOISE = load_profile('hardware').position_noise
"""Joint angle noise [rad] of the ``hardware`` profile, 0.2 mrad (its other effects are the
leg's)."""

PRIOR_STIFFNESS = 1.05
"""Every spring's stiffness in the wrong prior over the nominal (5 % off the truth's link1 and
link3 springs, 2 % off joint2's, which the truth has 3 % stiffer)."""


def truth_urdf() -> str:
    """The hardware tentacle (module docstring), by editing the nominal URDF's elements."""
    ET.register_namespace('softleg', NAMESPACE)
    root = ET.fromstring(tentacle_urdf(3))
    for link in root.findall('link'):
        scale = SCALES.get(link.get('name'))
        if scale is None:
            continue
        inertial = link.find('inertial')
        mass = LINK_MASS * scale
        inertial.find('mass').set('value', repr(mass))
        rod = mass * LINK_LENGTH ** 2 / 12.0        # a uniform rod about its centre
        inertial.find('inertia').set('ixx', repr(rod))
        inertial.find('inertia').set('iyy', repr(rod))
    for gazebo in root.findall('gazebo'):
        if gazebo.get('reference') == 'joint2':
            stiffness = gazebo.find('springStiffness')
            stiffness.text = repr(float(stiffness.text) * STIFFER)
    for joint in root.findall('joint'):
        ET.SubElement(joint, 'dynamics', damping=repr(DAMPING), friction='0.0')
    return ET.tostring(root, encoding='unicode')


def stiffer_prior() -> str:
    """The nominal tentacle with every spring's stiffness times :data:`PRIOR_STIFFNESS`."""
    ET.register_namespace('softleg', NAMESPACE)
    root = ET.fromstring(tentacle_urdf(3))
    for stiffness in root.iter('springStiffness'):
        stiffness.text = repr(float(stiffness.text) * PRIOR_STIFFNESS)
    return ET.tostring(root, encoding='unicode')


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """The truth's and the prior's URDF files."""
    folder = tmp_path_factory.mktemp('tentacle')
    truth, prior = folder / 'truth.urdf', folder / 'prior.urdf'
    truth.write_text(truth_urdf())
    prior.write_text(tentacle_urdf(3))
    return truth, prior


def test_the_truth_is_what_it_claims(files):
    truth = load_description(files[0])
    masses = truth.robot.model.body_mass[2:]
    np.testing.assert_allclose(masses, [0.055, 0.045, 0.0525], rtol=1e-12)
    nominal = load_description(tentacle_urdf(3)).joint_stiffness
    np.testing.assert_allclose(truth.joint_stiffness,
                               [nominal[0], nominal[1] * STIFFER, nominal[2]], rtol=1e-12)
    assert truth.damping == {'joint1': DAMPING, 'joint2': DAMPING, 'joint3': DAMPING}


def test_one_multisine_per_spring_within_the_bounds_and_off_the_modes():
    prior = load_description(tentacle_urdf(3))
    design = ExcitationDesign(max_displacement=0.1, max_speed=1.5)
    excitation = spring_excitation(prior, design)
    modes = prior.linear_modes().frequencies / (2.0 * np.pi)   # 1.33, 10.9, 29.9 Hz
    sets = [{f for f, _, _ in channel} for channel in excitation.channels]
    assert len(sets) == 3 and all(len(s) >= 2 for s in sets)
    assert not (sets[0] & sets[1] or sets[0] & sets[2] or sets[1] & sets[2])
    for f in set().union(*sets):
        assert design.band[0] <= f <= design.band[1]
        assert all(abs(f - m) > design.avoid * m for m in modes)
    t = np.arange(0.0, 2.0 * excitation.period, 1e-4)
    d = excitation.command(t)
    speed = np.abs(np.gradient(d, 1e-4, axis=1)).max()
    assert d.shape == (3, t.size)
    assert np.abs(d).max() <= 0.1 and speed <= 1.5
    # one bound nearly reached (0.995 of it): the amplitudes are as large as allowed
    assert max(np.abs(d).max() / 0.1, speed / 1.5) > 0.99
    # the free decays: the motors at rest after each segment
    assert np.all(d[:, np.mod(t, excitation.period) >= design.segment] == 0.0)
    # each motor carries its own harmonics alone: the strongest line of spring j is in set j
    segment = t < design.segment
    frequencies = np.fft.rfftfreq(int(segment.sum()), 1e-4)
    for j in range(3):
        spectrum = np.abs(np.fft.rfft(d[j, segment]))
        assert min(abs(frequencies[np.argmax(spectrum)] - f) for f in sets[j]) < 0.06


def check_against_truth(identified, truth_file):
    """The issue's accuracy claims on the identified URDF ``identified`` (module docstring)."""
    # the identified URDF loads alone (its springs in it) as softleg-manifold takes it
    model = load_description(identified)
    truth = load_description(truth_file)
    # link masses (their scales) within 1 %: link1's is the known one
    np.testing.assert_allclose(model.robot.model.body_mass[2:],
                               truth.robot.model.body_mass[2:], rtol=1e-2)
    np.testing.assert_allclose(model.robot.model.body_inertia[2:, :2],
                               truth.robot.model.body_inertia[2:, :2], rtol=1e-2)
    # stiffness within 1 %, references at rest upright (0) within 1 mrad
    np.testing.assert_allclose(model.joint_stiffness, truth.joint_stiffness, rtol=1e-2)
    np.testing.assert_allclose(model.robot.reference, 0.0, atol=1e-3)
    # viscous damping within 10 %; no friction in the truth: what is fitted stays below
    # 1e-4 N m (a tenth of the damping's torque at 0.05 rad/s)
    for joint in truth.joints:
        assert model.damping[joint] == pytest.approx(DAMPING, rel=0.1)
        assert 0.0 <= model.friction[joint] < 1e-4
    # the identified model's linear frequencies within 0.5 % of the truth's
    np.testing.assert_allclose(model.linear_modes().frequencies,
                               truth.linear_modes().frequencies, rtol=5e-3)


def test_a_tentacle_with_perturbed_masses_is_recovered(files, tmp_path, capsys):
    truth_file, prior_file = files
    out = tmp_path / 'runs'
    assert experiment(['--robot-description', str(truth_file), '--excite', str(SECONDS),
                       '--out', str(out)]) == 0
    identified = tmp_path / 'identified.urdf'
    assert identify_main([str(out / 'excite'), '--robot-description', str(prior_file),
                          '--link-mass', '0.055', '--out', str(identified), '--report']) == 0
    report = capsys.readouterr().out
    assert 'mass_scale_link2' in report and 'frequency 3' in report
    assert identified.with_suffix('.png').stat().st_size > 0
    check_against_truth(identified, truth_file)


def excite(truth_file, prior_file, out, *extra):
    """``softleg-experiment --excite`` of the truth, the excitation designed on ``prior_file``."""
    assert experiment(['--robot-description', str(truth_file), '--excite', str(ROBUST_SECONDS),
                       '--set', f'controller.robot_description={prior_file}', '--out',
                       str(out), *extra]) == 0
    return out / 'excite'


def test_the_hardware_sensor_noise_on_the_tentacle(files, tmp_path):
    # 0.2 mrad of joint angle noise (the hardware profile's) over 12 s: the equations filtered
    # at the excitation's band edge (3.25 Hz) leave the light links' masses +0.60 % and
    # +0.43 % off (without that filter link2's scale was 0.81 for 0.9), the stiffnesses
    # +0.43 to +0.45 % (BENCHMARKS.md)
    truth_file, prior_file = files
    bag = excite(truth_file, prior_file, tmp_path / 'runs', '--set',
                 f'simulator.effects.position_noise={HARDWARE_NOISE!r}', '--seed', '5')
    identified = tmp_path / 'identified.urdf'
    assert identify_main([str(bag), '--robot-description', str(prior_file), '--link-mass',
                          '0.055', '--out', str(identified)]) == 0
    check_against_truth(identified, truth_file)


@pytest.mark.slow
def test_doubled_sensor_noise_on_the_tentacle(files, tmp_path):
    # 0.4 mrad over 60 s (the issue's longest run; over 12 s link2's standard error is 0.54 %,
    # above the fit's 0.5 %, and it is refused): masses -0.22 % and -0.04 %, the refit with the
    # noise doubled again moves link2's by -0.38 % (the equation filter's doing: without it
    # 0.47 for 0.9)
    truth_file, prior_file = files
    out = tmp_path / 'runs'
    assert experiment(['--robot-description', str(truth_file), '--excite', '60', '--set',
                       f'controller.robot_description={prior_file}', '--set',
                       f'simulator.effects.position_noise={2.0 * HARDWARE_NOISE!r}', '--seed',
                       '5', '--out', str(out)]) == 0
    identified = tmp_path / 'identified.urdf'
    assert identify_main([str(out / 'excite'), '--robot-description', str(prior_file),
                          '--link-mass', '0.055', '--out', str(identified)]) == 0
    check_against_truth(identified, truth_file)


def test_stiffness_prior_5_percent_off_on_the_tentacle(files, tmp_path):
    # the prior's springs 5 % stiff: the excitation avoids its modes, not the truth's (2.5 %
    # higher frequencies, inside the 15 % left out around each), and the fit starts from it
    truth_file, _ = files
    prior_file = tmp_path / 'prior.urdf'
    prior_file.write_text(stiffer_prior())
    prior = load_description(prior_file)
    np.testing.assert_allclose(prior.joint_stiffness, PRIOR_STIFFNESS * np.asarray(
        load_description(tentacle_urdf(3)).joint_stiffness), rtol=1e-12)
    bag = excite(truth_file, prior_file, tmp_path / 'runs')
    identified = tmp_path / 'identified.urdf'
    assert identify_main([str(bag), '--robot-description', str(prior_file), '--link-mass',
                          '0.055', '--out', str(identified)]) == 0
    check_against_truth(identified, truth_file)


def test_too_short_a_run_is_refused(files, tmp_path, capsys):
    truth_file, prior_file = files
    out = tmp_path / 'runs'
    assert experiment(['--robot-description', str(truth_file), '--excite', '8',
                       '--out', str(out)]) == 0
    capsys.readouterr()
    identified = tmp_path / 'identified.urdf'
    assert identify_main([str(out / 'excite'), '--robot-description', str(prior_file),
                          '--out', str(identified)]) == 1
    err = capsys.readouterr().err.strip()
    # 8 s less the filter's edges, 0.5 s at either end
    assert len(err.splitlines()) == 1 and 'too short' in err and '7.00 s' in err
    assert not identified.exists()


def test_too_small_an_excitation_is_refused(files, tmp_path):
    # motors moving 1 mrad under 0.1 mrad of sensor noise: the noise's share of the filtered
    # accelerations' power is 0.1, a hundred times the bias the fit accepts (0.12 rad: 8e-6)
    truth_file, _ = files
    prior = load_description(tentacle_urdf(3))
    simulator = {'robot_description': str(truth_file), 'effects.position_noise': 1e-4,
                 'seed': 0}
    excitation = spring_excitation(prior, ExcitationDesign(max_displacement=0.001))
    run_excitation(simulator, excitation, 12.0, tmp_path / 'small')
    with pytest.raises(IdentificationError, match='excitation is too small'):
        identify([recording_of_bag(tmp_path / 'small')], DescriptionRegressor(prior))


def test_the_regressor_is_exact_on_the_inverse_dynamics():
    # sum_i s_i tau_i of the nominal links equals MuJoCo's inverse dynamics of the scaled truth
    import mujoco

    prior = load_description(tentacle_urdf(3))
    truth = load_description(truth_urdf()).robot.model
    regressor = DescriptionRegressor(prior)
    assert regressor.links == ('link1', 'link2', 'link3')
    rng = np.random.default_rng(1)
    q, v, a = (0.3 * rng.standard_normal((1, 3)) for _ in range(3))
    mine = np.tensordot(list(SCALES.values()), regressor.link_torques(q, v, a), axes=1)[0]
    data = mujoco.MjData(truth)
    data.qpos[:], data.qvel[:], data.qacc[:] = q[0], v[0], a[0]
    mujoco.mj_inverse(truth, data)
    np.testing.assert_allclose(mine, data.qfrc_inverse, rtol=1e-10, atol=1e-14)


def test_a_bad_known_mass_is_refused():
    with pytest.raises(IdentificationError, match='known mass'):
        DescriptionRegressor(load_description(tentacle_urdf(2)), known_mass=-1.0)
