"""The bags Foxglove shows: /robot_description, /tf and /softleg/energy in a run's bag.

A headless run (the ROS backend's and the recorder's counts: test_experiment, test_recorder_node)
is read back with rosbags: the topics and their counts, the URDF is the run's leg's and parses
(yourdfpy), the chained transforms put the body where the model says, and the energy overlay is
the analysis's true energy and the controller's band.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
import yourdfpy
from rosbags.highlevel import AnyReader

from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.leg_metrics import true_energy_series
from softleg_control.bags.reading import load_run
from softleg_control.bags.visuals import ENERGY_FIELDS, TF_PERIOD_NS, VISUAL_TOPICS
from softleg_control.config import leg_parameters
from softleg_control.description.urdf import LEG_LINKS, Transform, leg_urdf
from softleg_control.models.leg import LegModel
from softleg_sim.tools.experiment_cli import main

DURATION = 0.5  # s at 1 kHz: states t_0 .. t_500
STATES = 501


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('visuals')
    assert main(['--backend', 'headless', '--duration', str(DURATION), '--alpha', '0.5',
                 '--seed', '3', '--no-figures', '--out', str(out),
                 '--set', 'leg.link_length=0.37']) == 0
    return out / 'alpha_0.5'


def read(bag):
    """``{topic: [(bag time, message)]}`` and ``{topic: msgtype}`` of the bag."""
    messages, types = {}, {}
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        for connection, t, raw in reader.messages():
            types[connection.topic] = connection.msgtype
            messages.setdefault(connection.topic, []).append(
                (t, reader.deserialize(raw, connection.msgtype)))
    return messages, types


def test_topics_and_counts(bag):
    messages, types = read(bag)
    # /tf and the energy at t_0 and every TF_PERIOD_NS after it
    every = -(-STATES * 1_000_000 // TF_PERIOD_NS)
    assert {topic: len(m) for topic, m in messages.items()} == {
        '/clock': STATES, '/joint_states': STATES,
        '/motor_displacement_controller/commands': STATES, '/softleg_controller/state': STATES,
        '/robot_description': 1, '/tf': every, '/softleg/energy': every}
    assert {t: types[t] for t in VISUAL_TOPICS} == dict(VISUAL_TOPICS)
    assert messages['/robot_description'][0][0] == 0  # at the first joint state


def test_the_description_is_the_run_leg(bag):
    messages, _ = read(bag)
    run = load_run(bag)
    leg = leg_parameters(run.parameters['simulator'])
    assert leg.link_length == 0.37
    urdf = messages['/robot_description'][0][1].data
    assert urdf == leg_urdf(leg)
    robot = yourdfpy.URDF.load(io.StringIO(urdf))
    assert set(robot.link_map) == set(LEG_LINKS)


def test_the_transforms_put_the_body_where_the_model_says(bag):
    messages, _ = read(bag)
    run = load_run(bag)
    leg = leg_parameters(run.parameters['simulator'])
    model = LegModel(leg)
    by_stamp = dict(zip(run.t_ns.tolist(), run.position, strict=True))
    expected_stamps = list(range(0, STATES * 1_000_000, TF_PERIOD_NS))
    assert [t for t, _ in messages['/tf']] == expected_stamps
    for t, msg in messages['/tf']:
        chain = np.eye(4)
        frames = []
        for stamped in msg.transforms:
            stamp = stamped.header.stamp.sec * 1_000_000_000 + stamped.header.stamp.nanosec
            assert stamp == t
            frames.append((stamped.header.frame_id, stamped.child_frame_id))
            tr, q = stamped.transform.translation, stamped.transform.rotation
            chain = chain @ Transform(stamped.header.frame_id, stamped.child_frame_id,
                                      (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)).matrix()
        assert frames == list(zip(LEG_LINKS[:-1], LEG_LINKS[1:], strict=True))
        (theta, r), _ = model.from_joints(tuple(by_stamp[t]), (0.0, 0.0))
        px, py = model.body_position(theta, r)
        np.testing.assert_allclose(chain[:3, 3], [px, 0.0, py], rtol=0, atol=1e-9)
        # The point body rides on the upper link (the URDF's fixed hip_joint): R_y(x2).
        x2 = by_stamp[t][1]
        np.testing.assert_allclose(chain[:3, :3], [[np.cos(x2), 0.0, np.sin(x2)], [0.0, 1.0, 0.0],
                                                   [-np.sin(x2), 0.0, np.cos(x2)]],
                                   rtol=0, atol=1e-9)


def test_the_energy_overlay_is_the_true_energy_and_the_band(bag):
    messages, _ = read(bag)
    run = load_run(bag)
    t, energy = true_energy_series(run)
    at = {stamp: e for stamp, e in zip(run.t_ns.tolist(), energy, strict=True)}
    controller = run.parameters['controller']
    for stamp, msg in messages['/softleg/energy']:
        assert tuple(msg.name) == ENERGY_FIELDS
        true, lower, upper = msg.position
        assert true == pytest.approx(at[stamp], rel=0, abs=1e-12)
        assert (lower, upper) == (controller['energy_lower'], controller['energy_upper'])
    assert np.ptp([m.position[0] for _, m in messages['/softleg/energy']]) > 0.0  # it moves


def test_a_quadruped_bag_carries_its_description_and_the_body_pose(quadruped_bag):
    from softleg_control.description.quadruped import quadruped_urdf
    from softleg_control.models.quadruped import quadruped_parameters

    messages, _ = read(quadruped_bag)   # 0.1 s: 101 states
    assert len(messages['/robot_description']) == 1
    assert len(messages['/tf']) == -(-101 * 1_000_000 // TF_PERIOD_NS)
    simulator = load_run(quadruped_bag).parameters['simulator']
    urdf = messages['/robot_description'][0][1].data
    assert urdf == quadruped_urdf(quadruped_parameters(simulator))
    links = set(yourdfpy.URDF.load(io.StringIO(urdf)).link_map)
    odometry = {t: m.pose.pose for t, m in messages['/body/odometry']}
    for t, msg in messages['/tf']:
        chain, frames = {'odom': np.eye(4)}, set()
        for stamped in msg.transforms:
            tr, q = stamped.transform.translation, stamped.transform.rotation
            parent, child = stamped.header.frame_id, stamped.child_frame_id
            frames |= {parent, child}
            chain[child] = chain[parent] @ Transform(parent, child, (tr.x, tr.y, tr.z),
                                                     (q.x, q.y, q.z, q.w)).matrix()
        assert frames == links  # every link of the URDF moved by /tf
        pose = odometry[t]
        p, o = pose.position, pose.orientation
        expected = Transform('odom', 'base_link', (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        np.testing.assert_allclose(chain['base_link'], expected.matrix(), rtol=0, atol=1e-9)


def test_the_ros_backend_quadruped_bag_has_the_headless_tf(tmp_path):
    # The ROS backend's recorder computes the quadruped's /tf from /joint_states and
    # /body/odometry paired by stamp; the headless backend from the loop's own pose. Lockstep
    # runs measure the same states (1e-12 rad, test_quadruped_sim), so the two bags carry the
    # same description and, at the same stamps, the same transforms: 1e-12 (the pose's psi
    # goes through the odometry's quaternion and back).
    common = ['--robot', 'quadruped', '--mode', 'pitch', '--duration', '0.05', '--no-figures']
    for backend in ('headless', 'ros'):
        assert main(common + ['--backend', backend, '--out', str(tmp_path / backend)]) == 0
    bags = {b: read(next(p for p in (tmp_path / b).iterdir() if p.is_dir()))[0]
            for b in ('headless', 'ros')}
    headless, ros = bags['headless'], bags['ros']
    assert ros['/robot_description'][0][1].data == headless['/robot_description'][0][1].data
    assert [t for t, _ in ros['/tf']] == [t for t, _ in headless['/tf']] \
        == list(range(0, 51 * 1_000_000, TF_PERIOD_NS))
    for (_, a), (_, b) in zip(ros['/tf'], headless['/tf'], strict=True):
        assert [(s.header.frame_id, s.child_frame_id) for s in a.transforms] \
            == [(s.header.frame_id, s.child_frame_id) for s in b.transforms]
        values = [[[v.x, v.y, v.z] + [q.x, q.y, q.z, q.w] for v, q in
                   ((s.transform.translation, s.transform.rotation) for s in m.transforms)]
                  for m in (a, b)]
        np.testing.assert_allclose(values[0], values[1], rtol=0, atol=1e-12)


def test_the_odometry_pairing_takes_either_order_and_stays_bounded(tmp_path):
    # BagVisuals fed as the recorder feeds it, two topics from two queues: the joint states
    # of 0.1 s all ahead of their odometry, then the odometry ahead; /tf the same bytes as
    # the experiment's direct joint_state(..., body) of the same samples. Joint states whose
    # odometry never comes wait at most PAIRING_LIMIT.
    import math

    from softleg_control.bags.codec import MessageEncoder
    from softleg_control.bags.recording import BagWriter
    from softleg_control.bags.visuals import PAIRING_LIMIT, run_visuals
    from softleg_control.description.quadruped import JOINT_NAMES

    encoder = MessageEncoder()
    samples = []
    for i in range(300):
        psi = 0.01 * math.sin(0.05 * i)
        body = (0.001 * i, 0.6, psi)
        y = [0.4 + psi if k % 2 == 0 else -0.4 + psi for k in range(8)]
        samples.append((i * 1_000_000, body, y))
    simulator = {'robot': 'quadruped'}

    def tf_of(feed, name):
        with BagWriter(tmp_path / name) as bag:
            visuals = run_visuals(bag, simulator, with_body=True)
            feed(visuals)
        messages, _ = read(tmp_path / name)
        return [(t, m.transforms) for t, m in messages.get('/tf', [])], visuals

    def joint_cdr(t, y):
        return encoder.joint_state(t, JOINT_NAMES, y)

    def odometry_cdr(t, body):
        x, z, psi = body
        return encoder.odometry(t, (x, 0.0, z), (0.0, -math.sin(psi / 2), 0.0,
                                                 math.cos(psi / 2)), (0, 0, 0), (0, 0, 0))

    def direct(visuals):
        for t, body, y in samples:
            visuals.joint_state(t, y, (), body)

    def queued(visuals):   # blocks of 100 samples: odometry first, joints first, odometry
        topics = [(joint_cdr, visuals.joint_state_cdr, 2), (odometry_cdr, visuals.odometry_cdr, 1)]
        for start in range(0, 300, 100):
            for make, take, column in (topics if start == 100 else topics[::-1]):
                for sample in samples[start:start + 100]:
                    take(make(sample[0], sample[column]))

    expected, _ = tf_of(direct, 'direct')
    got, visuals = tf_of(queued, 'queued')
    assert [t for t, _ in got] == [t for t, _ in expected] == list(range(0, 300_000_000,
                                                                         TF_PERIOD_NS))
    for (_, a), (_, b) in zip(got, expected, strict=True):
        for s, r in zip(a, b, strict=True):
            assert (s.header.frame_id, s.child_frame_id) == (r.header.frame_id, r.child_frame_id)
            np.testing.assert_allclose(
                [getattr(s.transform.translation, c) for c in 'xyz']
                + [getattr(s.transform.rotation, c) for c in 'xyzw'],
                [getattr(r.transform.translation, c) for c in 'xyz']
                + [getattr(r.transform.rotation, c) for c in 'xyzw'], rtol=0, atol=1e-15)
    assert visuals._waiting == ({}, {})   # everything paired or past

    def joints_only(visuals):
        for i in range(PAIRING_LIMIT + 500):
            visuals.joint_state_cdr(joint_cdr(i * 1_000_000, samples[0][2]))

    nothing, visuals = tf_of(joints_only, 'joints_only')
    assert nothing == []
    assert len(visuals._waiting[0]) == PAIRING_LIMIT
    assert min(visuals._waiting[0]) == 500 * 1_000_000   # the oldest dropped


def test_transform_values_are_the_transforms_numbers():
    # the block path's /tf numbers (transform_values) are those of transforms() row by row,
    # bit for bit: angles of both signs, zeros (-0.0 too), past pi, tiny; a NaN is refused as
    # by transforms()
    from softleg_control.description.urdf import transform_values, transforms
    from softleg_control.errors import StateError
    from softleg_control.models.leg import LegParameters

    leg = LegParameters(link_length=0.37)
    rng = np.random.default_rng(4)
    x1 = np.concatenate([rng.uniform(-4.0, 4.0, 500), [0.0, -0.0, 1e-300, np.pi, -7.5]])
    x2 = np.concatenate([rng.uniform(-4.0, 4.0, 500), [-0.0, 0.0, -1e-300, -np.pi, 9.25]])
    values = transform_values(leg, x1, x2)
    expected = [[x for tr in transforms(leg, a, b) for x in (*tr.translation, *tr.rotation)]
                for a, b in zip(x1.tolist(), x2.tolist(), strict=True)]
    assert values.tobytes() == np.array(expected).tobytes()
    with pytest.raises(StateError, match='x2 must be finite'):
        transform_values(leg, np.array([0.1, 0.2]), np.array([0.3, np.nan]))
