"""The bags of a robot given by its description: /robot_description, /tf and /softleg/energy.

Any chain, no code: a 3-link tentacle URDF (:mod:`softleg_control.description.tentacle`) is the
robot. Its ``/tf`` (:func:`softleg_control.description.frames.description_transforms`, from
MuJoCo's forward kinematics of the model) is checked against an independent URDF parser from
PyPI (yourdfpy's forward kinematics of the same text); the bag written by
:func:`softleg_control.bags.visuals.run_visuals` for a simulator given ``robot_description``
carries the description's text, every link's transform and the model's energy.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
import yourdfpy
from rosbags.highlevel import AnyReader

from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.recording import BagWriter
from softleg_control.bags.visuals import ENERGY_FIELDS, run_visuals
from softleg_control.description.frames import description_transforms
from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.description.urdf import Transform
from softleg_control.models.description import load_description

LINKS = 3


@pytest.fixture(scope='module')
def urdf_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('tentacle') / 'tentacle.urdf'
    path.write_text(tentacle_urdf(LINKS))
    return path


def read(bag):
    """``{topic: [(bag time, message)]}`` of the bag."""
    messages = {}
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        for connection, t, raw in reader.messages():
            messages.setdefault(connection.topic, []).append(
                (t, reader.deserialize(raw, connection.msgtype)))
    return messages


def test_the_transforms_are_the_urdf_parsers(urdf_file):
    # Every link but the root in its parent's frame at random joint angles within the limits
    # (+-pi/2): yourdfpy's get_transform(child, parent) of the same URDF and configuration.
    # Both are exact rotations and offsets of double precision: 1e-12.
    model = load_description(urdf_file)
    robot = yourdfpy.URDF.load(io.StringIO(urdf_file.read_text()))
    assert model.joints == tuple(f'joint{i}' for i in range(1, LINKS + 1))
    rng = np.random.default_rng(7)
    for y in rng.uniform(-1.4, 1.4, (20, LINKS)):
        robot.update_cfg(dict(zip(model.joints, y.tolist(), strict=True)))
        transforms = description_transforms(model, y)
        # the chain base -> link1 -> ... -> linkN, parents before children
        assert [(t.parent, t.child) for t in transforms] \
            == [('base', 'link1')] + [(f'link{i}', f'link{i + 1}') for i in range(1, LINKS)]
        for t in transforms:
            np.testing.assert_allclose(t.matrix(), robot.get_transform(t.child, t.parent),
                                       rtol=0, atol=1e-12)


def test_a_description_run_bag_carries_its_text_tf_and_energy(urdf_file, tmp_path):
    # Joint states of a swing written through run_visuals as the experiment writes them: the
    # description once at the first stamp (its text, whether given as a path or a text), /tf
    # of every stamp (tf_period_ns 0) composing to the tip the model's kinematics put there,
    # the energy overlay the model's energy of the state and the controller's band.
    model = load_description(urdf_file)
    simulator = {'robot_description': str(urdf_file), 'springs_file': ''}
    controller = {'energy_lower': 0.01, 'energy_upper': 0.02}
    t = np.arange(50) * 1_000_000
    phase = 2 * np.pi * np.arange(50) / 50
    y = 0.3 * np.outer(np.sin(phase), [1.0, 0.5, 0.25])
    y_dot = 0.3 * np.outer(np.cos(phase), [1.0, 0.5, 0.25])
    with BagWriter(tmp_path / 'bag') as bag:
        visuals = run_visuals(bag, simulator, controller, tf_period_ns=0)
        for stamp, position, rate in zip(t.tolist(), y, y_dot, strict=True):
            visuals.joint_state(stamp, position.tolist(), rate.tolist())
    messages = read(tmp_path / 'bag')
    ((stamp, description),) = messages['/robot_description']
    assert (stamp, description.data) == (0, urdf_file.read_text())
    assert [s for s, _ in messages['/tf']] == [s for s, _ in messages['/softleg/energy']] \
        == t.tolist()
    for i, (_, msg) in enumerate(messages['/tf']):
        chain = np.eye(4)
        for stamped in msg.transforms:
            tr, q = stamped.transform.translation, stamped.transform.rotation
            chain = chain @ Transform(stamped.header.frame_id, stamped.child_frame_id,
                                      (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)).matrix()
        q_i, _ = model.from_joints(y[i], np.zeros(LINKS))
        positions, _ = model.link_poses(np.asarray(q_i))
        np.testing.assert_allclose(chain[:3, 3], positions[-1], rtol=0, atol=1e-12)
    for i, (_, msg) in enumerate(messages['/softleg/energy']):
        assert tuple(msg.name) == ENERGY_FIELDS
        q_i, q_dot_i = model.from_joints(y[i], y_dot[i])
        assert msg.position[0] == pytest.approx(float(model.energy(q_i, q_dot_i)), rel=1e-12)
        assert tuple(msg.position[1:]) == (0.01, 0.02)
    assert np.ptp([m.position[0] for _, m in messages['/softleg/energy']]) > 1e-3  # it moves


def test_the_chain_scene_draws_the_links_where_the_urdf_puts_them(urdf_file, tmp_path):
    # A run of the tentacle by hand (Run of recorded arrays): the scene's segments are each
    # link's joint to the next one's and the last link on to its far end, (0, 0, L) in its
    # frame (a uniform rod: twice its centre L/2); yourdfpy's forward kinematics of the same
    # URDF, side on (x, z), to 1e-12. The strip of two frames is a picture (not blank).
    from softleg_control.bags.animation import ChainScene, still_strip
    from softleg_control.bags.reading import Run
    from softleg_control.description.tentacle import LINK_LENGTH

    model = load_description(urdf_file)
    t_ns = np.arange(100) * 10_000_000
    y = 0.5 * np.outer(np.sin(np.linspace(0.0, 2 * np.pi, 100)), [1.0, -0.5, 0.8])
    run = Run('tentacle', t_ns, y, np.zeros_like(y), np.array([], dtype=np.int64),
              np.zeros((0, LINKS)), t_ns, {'energy': np.linspace(0.0, 1.0, 100)},
              model.joints, {'simulator': {'robot_description': str(urdf_file)}})
    scene = ChainScene(run)
    robot = yourdfpy.URDF.load(io.StringIO(urdf_file.read_text()))
    try:
        for i in (0, 17, 60):
            robot.update_cfg(dict(zip(model.joints, y[i].tolist(), strict=True)))
            frames = [robot.get_transform(f'link{k}', 'base') for k in range(1, LINKS + 1)]
            joints = [f[:3, 3] for f in frames] + [(frames[-1] @ [0, 0, LINK_LENGTH, 1])[:3]]
            expected = [(joints[k], joints[k + 1]) for k in range(LINKS)]
            np.testing.assert_allclose(scene.segments(run.t[i]),
                                       np.array(expected)[:, :, [0, 2]], rtol=0, atol=1e-12)
    finally:
        scene.close()
    from PIL import Image

    strip = np.asarray(Image.open(still_strip(run, tmp_path / 'strip.png', [0.0, 0.5])))
    assert strip.shape[:2] == (480, 1280)
    assert (strip[..., :3] < 128).any()   # the links are drawn
