"""A floating-base description simulated on MuJoCo, its feet on a floor.

``softleg_sim.description`` with ``softleg_sim.engines.description``.

The robot is the planar quadruped's description (``softleg-urdf --robot quadruped``). Truth is
independent of the description's path: the quadruped's own hand-written plant
(:class:`~softleg_sim.quadruped.QuadrupedSimulation`, its MJCF written from its parameters, not
from the URDF) driven by the same commands; the energy of free oscillations; the feet held by
friction.
"""

import json
import math

import numpy as np
import pytest
import yaml

from softleg_control.description.quadruped import quadruped_urdf
from softleg_control.errors import ParameterError
from softleg_control.models.description import load_description
from softleg_control.models.quadruped import QuadrupedParameters
from softleg_sim.description import FOOT_VALUES, DescriptionSimulation, FloatingMeasurement
from softleg_sim.engines.native import PlantEffects
from softleg_sim.quadruped import QuadrupedSimulation, body_odometry
from softleg_sim.simulation import settings_from_parameters

RATE = 1000.0   # control rate [Hz]; one RK4 step of 1 ms per period on both plants


@pytest.fixture(scope='module')
def model():
    return load_description(quadruped_urdf())


def feet(m: FloatingMeasurement) -> np.ndarray:
    """Per foot ``(F_x, F_y, F_z, x, y, z)``, shape (4, 6)."""
    return np.array(m.feet).reshape(-1, len(FOOT_VALUES))


def test_the_description_runs_the_quadruped_plant(model):
    # Both plants are the same rigid bodies on the same contacts: the body (12 kg, 0.4 kg m^2),
    # every link 0.001 kg / 1e-5 kg m^2 at its middle (the quadruped's MIN_LINK_MASS, the
    # description's CONTACT_LINK_MASS), 1 mm foot spheres on the lower links in the same contact
    # pair, RK4 at 1 ms. They differ in the joints' layout (three base bodies against one) and in
    # the floor's height (the description's feet rest at z = -0.683 m, the quadruped's at 0), so
    # the trajectories differ by rounding carried through the contact solver alone: over 3 s
    # driven 1.6e-12 m, 4.0e-12 rad, 3.5e-10 N at most (measured); 1e-9 m and rad, and 1e-6 N,
    # leave it margin.
    quadruped = QuadrupedSimulation(QuadrupedParameters(), PlantEffects(), RATE)
    sim = DescriptionSimulation(model, PlantEffects(), RATE)
    floor = model.robot.foot_targets[0, 2]
    rng = np.random.default_rng(3)
    phases = rng.uniform(0.0, 2.0 * math.pi, 8)
    worst = np.zeros(3)
    while not sim.reached(3.0):
        t = sim.time
        command = 0.01 * np.sin(2.0 * math.pi * 1.5 * t + phases)   # every mode excited
        a, b = quadruped.step(command), sim.step(command)
        body = np.array(b.body) - (0.0, floor, 0.0)
        worst = np.maximum(worst, [np.max(np.abs(body - a.body)),
                                   np.max(np.abs(np.subtract(b.position, a.position))),
                                   np.max(np.abs(feet(b)[:, [0, 2]].ravel()
                                                 - np.array(a.foot_force)))])
    assert worst[0] < 1e-9 and worst[1] < 1e-9 and worst[2] < 1e-6, worst
    assert abs(a.body[0]) > 1e-3   # it moved: a millimetre of surge at least
    # the odometry of the base link is the quadruped's body odometry (REP 103, -psi about +y)
    orientation, linear = body_odometry(a.body, a.body_rate)
    np.testing.assert_allclose(b.odometry[3:7], orientation, atol=1e-9)
    np.testing.assert_allclose(b.odometry[7:10], linear, atol=1e-8)
    np.testing.assert_allclose(b.odometry[10:13], (0.0, -a.body_rate[2], 0.0), atol=1e-8)


@pytest.mark.parametrize('offset', [(0.0, 0.005, 0.0), (0.01, 0.0, 0.0), (0.0, 0.0, 0.01)],
                         ids=['heave', 'surge', 'pitch'])
def test_free_oscillations_keep_their_energy_and_feet(model, offset):
    # Released from the equilibrium offset by 5 mm up, 1 cm forward or 0.01 rad nose-up, no
    # damping, the motors at zero. The plant's energy counts bodies, gravity and springs, not
    # the contacts: the feet first sink ~3 um into the floor (385 uJ into the contacts within
    # 20 ms = 10 contact time constants), then the contact stores E_c = sum F_z (sink) / 2 (a
    # linear contact spring), which E + E_c adds back. What remains is the friction dimensions'
    # dissipation of the feet's creep (mujoco engine docstring): 0.1 to 0.9 % of the oscillation
    # energy over 10 s measured, so 1 % over 5 s bounds it with margin, and nothing is gained.
    q0 = model.equilibrium()
    q = q0 + np.array(offset)
    oscillation = float(model.energy(q, np.zeros(3)) - model.equilibrium_energy())
    sim = DescriptionSimulation(model, PlantEffects(), RATE, initial_state=(q, np.zeros(3)))
    rest = model.robot.foot_targets[:, 2] + 1e-7   # FLOOR_PRELOAD: the floor's top at rest
    start = feet(sim.measure())
    totals, slip, lowest = [], 0.0, math.inf
    while not sim.reached(5.0):
        m = sim.step()
        f = feet(m)
        totals.append(sim.energy() + 0.5 * float(np.sum(f[:, 2] * (rest - f[:, 5]))))
        slip = max(slip, float(np.max(np.hypot(f[:, 3] - start[:, 3], f[:, 4] - start[:, 4]))))
        lowest = min(lowest, float(np.min(f[:, 2])))
    settled = np.array(totals[50:])
    assert np.ptp(settled) < 0.01 * oscillation, (np.ptp(settled), oscillation)
    assert settled.max() <= settled[0] + 0.002 * oscillation   # no gain beyond E_c's ripple
    # the swing moves the body by 5 to 10 mm; the feet creep by tens of micrometres at most
    assert slip < 1e-3 and lowest > 0.0, (slip, lowest)
    assert np.max(np.abs(np.array(m.body) - q0)) > 1e-3   # it still oscillates


def test_settings_build_a_floating_base_that_measures_its_body(model):
    # Through the simulator's settings: at rest at the equilibrium, the model's coordinates
    # measured, the spring angles those the model pins the feet to, each foot carrying a
    # quarter of the weight: (12 + 8 x 0.001) kg x 9.81 m/s^2 / 4 = 29.45 N, to the contacts'
    # first-step transient (the foot starts at zero depth: 29.44 N seen, 0.1 N allowed).
    settings = settings_from_parameters({'robot_description': quadruped_urdf()})
    sim = settings.simulation()
    assert isinstance(sim, DescriptionSimulation) and model.free_body
    m = sim.measure()
    np.testing.assert_allclose(m.body, model.equilibrium(), atol=1e-12)
    y, _ = model.to_joints(model.equilibrium(), np.zeros(3))
    np.testing.assert_allclose(m.position, y, atol=1e-9)
    f = feet(m)
    np.testing.assert_allclose(f[:, 2], 12.008 * 9.81 / 4, atol=0.1)
    np.testing.assert_allclose(f[:, 5], model.robot.foot_targets[:, 2], atol=1e-9)
    assert sim.foot_fields[:6] == tuple(f'front_left_foot_{v}' for v in FOOT_VALUES)
    assert len(sim.foot_fields) == 24
    # the odometry's position is the base link's: its z the base_z coordinate
    assert m.odometry[2] == pytest.approx(model.equilibrium()[1], abs=1e-12)


def test_a_floating_base_runs_on_its_models_adaptive_gains(model, tmp_path):
    # config/description.yaml sets no adaptive gains: the experiment's controller takes the
    # model's (FLOATING_ADAPTATION, 50 N/J and 5 N/(J s), for a floating base; the law's 2 and
    # 1.5 for a fixed one, the tentacle), unless --set gives them.
    from softleg_control.control.controller import ControllerGains
    from softleg_control.description.tentacle import tentacle_urdf
    from softleg_control.models.description.model import FLOATING_ADAPTATION
    from softleg_sim.experiment.runs import build_specs
    from softleg_sim.tools.experiment_cli import _parser

    def gains(text, robot, *extra):
        urdf = tmp_path / f'{len(text)}.urdf'
        urdf.write_text(text)
        (spec,) = build_specs(_parser().parse_args(
            ['--robot-description', str(urdf), '--mode', '1', '--amplitude', '0.01', *extra]))
        merged = {**robot.controller_defaults(), **spec.controller}
        g = ControllerGains.from_parameters(merged)
        return g.adaptation_kp, g.adaptation_ki

    assert FLOATING_ADAPTATION == {'adaptation_kp': 50.0, 'adaptation_ki': 5.0}
    planar = quadruped_urdf()
    assert gains(planar, model) == (50.0, 5.0)
    assert gains(planar, model, '--set', 'controller.adaptation_kp=2.0') == (2.0, 5.0)
    tentacle = tentacle_urdf(3)
    assert gains(tentacle, load_description(tentacle)) == (2.0, 1.5)


def test_planar_feet_blocks_are_inverted_on_their_nonzero_part(model):
    # A planar leg's 3 x 3 foot block (hip, knee, foot pivot) has a zero row across the plane
    # (y) and the pivot's zero column: its pseudo-inverse is the inverse of the 2 x 2 left, in
    # the transposed places. The joints and A = d(joints)/dq equal the SVD path's (the same
    # Newton to 1e-14 m: 1e-13 leaves margin) at 20 poses about the equilibrium.
    rows, columns, others = model._kept
    assert rows.tolist() == [0, 2] and columns.tolist() == [0, 1] and others.sum() == 5
    svd = load_description(quadruped_urdf())
    svd._kept = None
    rng = np.random.default_rng(3)
    for q in (model.equilibrium()[:, None] + 5e-3 * rng.standard_normal((3, 20))).T:
        joints, a = model._joint_map(q)
        joints_svd, a_svd = svd._joint_map(q)
        np.testing.assert_allclose(joints, joints_svd, rtol=0, atol=1e-13)
        np.testing.assert_allclose(a, a_svd, rtol=0, atol=1e-13 * np.abs(a_svd).max())


def test_feet_off_one_level_are_refused_in_one_line():
    # The front-left hip 1 cm higher: that foot rests 1 cm above the others, no one floor.
    urdf = quadruped_urdf().replace('xyz="0.3 0.1 0.0"', 'xyz="0.3 0.1 0.01"', 1)
    with pytest.raises(ParameterError, match='one floor plane needs them level') as err:
        DescriptionSimulation(load_description(urdf), PlantEffects(), RATE)
    assert '\n' not in str(err.value)
    with pytest.raises(ParameterError, match='at most 0.001 s for a floating base'):
        DescriptionSimulation(load_description(quadruped_urdf()), PlantEffects(), RATE,
                              max_substep=2e-3)


@pytest.mark.ros
@pytest.mark.slow
def test_the_experiment_runs_the_floating_description_headless_and_on_ros(tmp_path):
    # softleg-experiment --robot-description (the quadruped's URDF) --mode 2 (heave, z)
    # --amplitude 0.01, 0.3 s on each backend: the ROS lockstep nodes give the headless loop's
    # joint states to the bit (same cores, same order), both bags carry /body/odometry and
    # /feet/contacts with every joint state, and the summary reports the feet: the smallest
    # normal force near a quarter of the weight (29.45 N; the heave's first 0.3 s moves it by
    # a few newtons: > 20 N), the drift well inside 1 mm (tens of micrometres: < 0.1 mm).
    from softleg_control.bags.description_metrics import foot_metrics
    from softleg_control.bags.reading import load_run
    from softleg_sim.tools.experiment_cli import main

    urdf = tmp_path / 'quadruped.urdf'
    urdf.write_text(quadruped_urdf())
    common = ['--robot-description', str(urdf), '--mode', '2', '--amplitude', '0.01',
              '--duration', '0.3', '--no-figures']
    runs = {}
    for backend in ('headless', 'ros'):
        out = tmp_path / backend
        assert main(common + ['--backend', backend, '--out', str(out)]) == 0
        (runs[backend],) = json.loads((out / 'summary.json').read_text())['runs']
        bag = out / '2_0.01'
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())
        counts = {e['topic_metadata']['name']: e['message_count'] for e in
                  info['rosbag2_bagfile_information']['topics_with_message_count']}
        for topic in ('/joint_states', '/body/odometry', '/feet/contacts'):
            assert counts[topic] == 301, (backend, topic)
    for run in runs.values():
        assert run['status'] == 'complete' and run['coordinate'] == 'base_z'
        assert 20.0 < run['min_normal_force'] < 40.0 and 0.0 < run['slip'] < 1e-4
        # the exact heave mode of 1 cm: its period beside the linear 2 pi / 12.667 = 0.4960 s
        assert run['period_exact'] == pytest.approx(0.4956, abs=1e-3)
        for key in ('amplitude_reached', 'period', 'manifold_distance', 'energy'):
            assert key in run
    ros, headless = (load_run(tmp_path / b / '2_0.01') for b in ('ros', 'headless'))
    np.testing.assert_allclose(ros.position, headless.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.command, headless.command, rtol=0, atol=1e-12)
    assert np.abs(ros.command).max() > 1e-4   # the controller pumped the heave
    assert foot_metrics(tmp_path / 'ros' / '2_0.01') == (runs['ros']['min_normal_force'],
                                                         runs['ros']['slip'])


def test_a_push_on_the_base_is_its_impulse(model):
    # 20 N forward on the base link for 10 ms, from rest: the impulse J = F dt = 0.2 N s moves
    # the whole robot's momentum by J (the feet's friction acts too, so the body alone takes
    # less). Right after the push the body moves forward at v <= J / M = 0.2 / 12 = 16.7 mm/s,
    # against nothing without it; the push is refused for a fixed base in one line.
    push = PlantEffects(push_force_x=20.0, push_time=0.1, push_duration=0.01)
    sim = DescriptionSimulation(model, push, RATE)
    still = DescriptionSimulation(model, PlantEffects(), RATE)
    start = feet(sim.measure())
    while not sim.reached(0.11):
        a, b = sim.step(), still.step()
    assert 0.2 * (0.2 / 12.0) < a.body_rate[0] - b.body_rate[0] < 0.2 / 12.0
    assert a.odometry[7] > 0.0
    while not sim.reached(0.5):
        sim.step()   # recovering: on its feet, the feet within a millimetre
    f = feet(sim.measure())
    assert np.min(f[:, 2]) > 0.0 and np.max(np.abs(f[:, 3:5] - start[:, 3:5])) < 1e-3
    refused = r"effects \['push_force_x', 'push_time', 'push_duration'\]"
    with pytest.raises(ParameterError, match=refused):
        DescriptionSimulation(load_description(three_link()), push, RATE)


def three_link() -> str:
    from test_description_model import three_link_urdf

    return three_link_urdf()
