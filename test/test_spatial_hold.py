"""The spatial quadruped's heave excited from rest and held on MuJoCo by the same controller.

One short headless closed loop (the experiment's cores in the lockstep order, no bag): the
description's floor (``<softleg:floor>``) under the feet, the robot's run settings of
``report/spatial_report.py``. The longer runs, the other modes and the push are the REPORT's.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from report.spatial_report import SETTINGS
from softleg_control.bags.signals import turning_points
from softleg_control.control.controller import controller_from_parameters
from softleg_sim.experiment.runs import build_specs
from softleg_sim.loop import lockstep
from softleg_sim.simulation import settings_from_parameters
from softleg_sim.tools.experiment_cli import _parser

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / 'robots' / 'spatial_quadruped.urdf'
HEAVE = 30.811705
"""The heave's linear frequency [rad/s] (``test/test_spatial_quadruped.py``, against the
independent model). The exact 3 mm heave's period, 0.20391 s (``nnm_family``), is 0.006 % off
its ``2 pi / 30.811705 = 0.203924 s``: the linear period stands in for it here."""


@pytest.mark.slow
def test_heave_from_rest_is_held_with_the_feet_down():
    argv = ['--robot-description', str(SHIPPED), '--mode', '4', '--amplitude', '0.003',
            '--backend', 'headless', '--duration', '2.5']
    for setting in SETTINGS:
        argv += ['--set', setting]
    (spec,) = build_specs(_parser().parse_args(argv))
    settings = settings_from_parameters(spec.simulator)
    sim = settings.simulation()
    controller = controller_from_parameters(spec.controller)
    z0 = controller.model.equilibrium()[2]
    t, z, lowest, drift = [], [], math.inf, 0.0
    start = np.array(sim.plant.foot_values()).reshape(-1, 6)[:, 3:5]
    for _ in lockstep(sim, controller, list(settings.joint_names), 2.5):
        feet = np.array(sim.plant.foot_values()).reshape(-1, 6)
        lowest = min(lowest, float(feet[:, 2].min()))
        drift = max(drift, float(np.linalg.norm(feet[:, 3:5] - start, axis=1).max()))
        t.append(sim.time)
        z.append(sim.plant.q[2] - z0)
    assert sim.termination is None
    t, z = np.array(t), np.array(z)
    times, peaks = turning_points(t, z)
    late = times > 1.5
    # From rest: the swing grows to the 3 mm target and stays there. Measured on the plant's
    # body over 1.5-3 s of a 3 s run with these settings: amplitude +3.5 % (the experiment's
    # own estimate, from the joint states, +2.3 % over 4-6 s), period -0.11 % of the exact;
    # the feet >= 6.79 N, drift 0.18 mm. Hence 5 % (the target's), 1 %, 5 N and 1 mm.
    amplitude = float(np.median(peaks[late]))   # the positive turning points
    assert abs(amplitude / 0.003 - 1.0) < 0.05, amplitude
    period = float(np.median(np.diff(times[late])))
    assert abs(period / (2.0 * math.pi / HEAVE) - 1.0) < 0.01, period
    # every foot on the floor (9.4 N each at rest, +-30 % by the heave) and within 1 mm
    assert lowest > 5.0 and drift < 1e-3, (lowest, drift)


def _read(bag: Path) -> dict[str, list]:
    """``{topic: [(bag time, message)]}`` of the bag."""
    from rosbags.highlevel import AnyReader

    from softleg_control.bags.codec import jazzy_typestore

    messages: dict[str, list] = {}
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        for connection, t, raw in reader.messages():
            messages.setdefault(connection.topic, []).append(
                (t, reader.deserialize(raw, connection.msgtype)))
    return messages


@pytest.mark.ros
@pytest.mark.slow
def test_heave_on_ros_is_the_headless_run_with_every_link_in_tf(tmp_path):
    # softleg-experiment on both backends, 0.4 s of the 3 mm heave from rest with the REPORT's
    # settings: the ROS lockstep nodes run the headless loop's cores in its order, so the
    # joint states and commands are the headless bag's to the bit; the ROS bag holds a joint
    # state, a /body/odometry and a command at each of the 401 stamps, and /tf at 100 Hz
    # (41) carrying every link of the description. Its chain from odom to base_link is the
    # base pose the model puts at that joint state (feet pinned: ``from_joints``; composed
    # through the six base joints: 8e-14 m over a 3 s run, 1e-12); the plant's own pose,
    # /body/odometry, lies within the feet's give in the floor's soft contact of it (2.5 um in
    # z at the first failing stamp of a 1e-12 check, 37 um at most over 3 s: 50 um).
    from softleg_control.description.urdf import Transform
    from softleg_control.models.description import load_description
    from softleg_sim.tools.experiment_cli import main

    common = ['--robot-description', str(SHIPPED), '--mode', '4', '--amplitude', '0.003',
              '--duration', '0.4', '--no-figures']
    for setting in SETTINGS:
        common += ['--set', setting]
    bags = {}
    for backend in ('headless', 'ros'):
        assert main(common + ['--backend', backend, '--out', str(tmp_path / backend)]) == 0
        bags[backend] = _read(tmp_path / backend / '4_0.003')
    ros, headless = bags['ros'], bags['headless']
    for topic in ('/joint_states', '/motor_displacement_controller/commands'):
        assert [t for t, _ in ros[topic]] == [t for t, _ in headless[topic]]
        assert len(ros[topic]) == 401
    for (_, a), (_, b) in zip(ros['/joint_states'], headless['/joint_states'], strict=True):
        assert list(a.position) == list(b.position) and list(a.velocity) == list(b.velocity)
    commands = [list(m.data) for _, m in ros['/motor_displacement_controller/commands']]
    assert commands == [list(m.data) for _, m in
                        headless['/motor_displacement_controller/commands']]
    assert np.abs(commands).max() > 1e-4   # the controller pumped the heave
    model = load_description(SHIPPED)
    links, states = model.links, dict(ros['/joint_states'])
    odometry = dict(ros['/body/odometry'])
    assert len(odometry) == 401 and len(ros['/tf']) == 41
    for t, msg in ros['/tf']:
        assert [s.child_frame_id for s in msg.transforms] == list(links[1:])
        chain = np.eye(4)
        for stamped in msg.transforms:
            tr, q = stamped.transform.translation, stamped.transform.rotation
            chain = chain @ Transform(stamped.header.frame_id, stamped.child_frame_id,
                                      (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)).matrix()
            if stamped.child_frame_id == 'base_link':
                break
        q, _ = model.from_joints(np.array(states[t].position), np.zeros(12))
        positions, _ = model.link_poses(q)
        np.testing.assert_allclose(chain[:3, 3], positions[links.index('base_link')], rtol=0,
                                   atol=1e-12)
        pose = odometry[t].pose.pose
        np.testing.assert_allclose(chain[:3, 3], [pose.position.x, pose.position.y,
                                                  pose.position.z], rtol=0, atol=5e-5)
