"""Animations of a bag: frame times, what a frame draws, the files (GIF via Pillow), refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib import animation as mpl_animation
from PIL import Image

from softleg_control.bags.animation import SIZE, LegScene, animate, frame_times, still_strip
from softleg_control.bags.reading import load_run
from softleg_control.errors import RecordingError
from softleg_control.models.leg import LegModel
from softleg_control.tools.analyze_cli import main as analyze
from softleg_sim.tools.experiment_cli import main as experiment

DPI = 40  # small frames: the test is about content and counts, not looks


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('anim')
    assert experiment(['--backend', 'headless', '--duration', '0.6', '--alpha', '0.5',
                       '--no-figures', '--out', str(out)]) == 0
    return out / 'alpha_0.5'


@pytest.fixture(scope='module')
def run(bag):
    return load_run(bag)


def test_frame_times_are_real_time_at_speed_one(run):
    end = float(run.t[-1])
    times = frame_times(run, fps=10.0)
    assert len(times) == math.floor(end * 10.0 + 1e-9) + 1
    np.testing.assert_allclose(np.diff(times), 0.1, rtol=0, atol=1e-12)
    twice = frame_times(run, fps=10.0, speed=2.0)
    assert len(twice) == math.floor(end * 5.0 + 1e-9) + 1  # half the frames, 0.2 s apart
    np.testing.assert_allclose(np.diff(twice), 0.2, rtol=0, atol=1e-12)
    part = frame_times(run, fps=10.0, start=0.2, duration=0.3)
    np.testing.assert_allclose(part, [0.2, 0.3, 0.4, 0.5], rtol=0, atol=1e-12)
    with pytest.raises(RecordingError, match='speed must be > 0, got 0'):
        frame_times(run, fps=10.0, speed=0.0)
    with pytest.raises(RecordingError, match='no frame'):
        frame_times(run, fps=10.0, start=5.0)


def test_a_frame_draws_the_recorded_leg_and_its_reference(run):
    scene = LegScene(run)
    try:
        model = LegModel(scene.leg)
        for t in (0.1, 0.25, 0.5):  # (the first controller state has no theta yet)
            scene.draw(t)
            i = int(np.flatnonzero(run.t <= t + 1e-12)[-1])
            (theta, r), _ = model.from_joints(tuple(run.position[i]), (0.0, 0.0))
            body = np.array(model.body_position(theta, r))
            np.testing.assert_allclose(scene._body.center, body, rtol=0, atol=1e-12)
            x, y = scene._leg.get_data()
            np.testing.assert_allclose([x[-1], y[-1]], body, rtol=0, atol=1e-12)
            # the ghost's hip is the body at (theta, X_r) of the controller state
            j = int(np.flatnonzero(run.state_t_ns - run.t_ns[0] <= t * 1e9 + 1e-3)[-1])
            gx, gy = scene._ghost.get_data()
            ghost = model.body_position(run.state['theta'][j], run.state['X_r'][j])
            np.testing.assert_allclose([gx[-1], gy[-1]], ghost, rtol=0, atol=1e-12)
            assert scene._bar.get_y() + scene._bar.get_height() == pytest.approx(
                run.state['energy'][j], abs=1e-12)
            assert scene._clock.get_text().startswith(f't = {t:5.2f} s')
    finally:
        scene.close()


def test_the_gif_has_the_frames_at_the_rate(run, tmp_path):
    result = animate(run, tmp_path / 'leg.gif', fps=10.0, speed=2.0, dpi=DPI)
    with Image.open(result.path) as image:
        assert image.format == 'GIF'
        assert image.n_frames == result.frames == len(frame_times(run, 10.0, 2.0))
        assert image.info['duration'] == 100  # ms per frame at 10 fps
        assert image.size == (round(SIZE[0] * DPI), round(SIZE[1] * DPI))
    assert result.size == result.path.stat().st_size > 0


def test_a_still_strip_puts_the_frames_side_by_side(run, tmp_path):
    path = still_strip(run, tmp_path / 'strip.png', [0.0, 0.2, 0.4], dpi=DPI)
    with Image.open(path) as image:
        assert image.size == (3 * round(SIZE[0] * DPI), round(SIZE[1] * DPI))


def test_refusals(run, tmp_path, monkeypatch):
    with pytest.raises(RecordingError, match=r"the suffix must be one of \['.gif', '.mp4'\]"):
        animate(run, tmp_path / 'leg.avi')
    monkeypatch.setattr(mpl_animation.writers, 'is_available', lambda name: False)
    with pytest.raises(RecordingError, match='.mp4 needs an ffmpeg executable on PATH'):
        animate(run, tmp_path / 'leg.mp4')


def test_the_cli_writes_the_animation(bag, tmp_path, capsys):
    target = tmp_path / 'cli.gif'
    assert analyze([str(bag), '--animate', str(target), '--fps', '5', '--length', '0.4']) == 0
    assert 'cli.gif: 3 frames at 5 fps (x1)' in capsys.readouterr().err
    assert analyze([str(bag), str(bag), '--animate', str(target)]) == 1
    assert '--animate draws one bag, got 2' in capsys.readouterr().err


def test_a_quadruped_frame_draws_the_body_pose_and_the_legs(quadruped_bag):
    # The drawn feet against MuJoCo's own foot centres (/feet/contacts: geom_xpos, its forward
    # kinematics of the same state, independent of the drawing's geometry): 2e-16 m measured;
    # the hips at the odometry pose and the links of length b to 1e-12 m.
    from softleg_control.bags.animation import QuadrupedScene
    from softleg_control.bags.reading import load_body
    from softleg_control.models.quadruped import LEG_NAMES, LEG_SIDES

    run, body = load_run(quadruped_bag), load_body(quadruped_bag)
    scene = QuadrupedScene(run, body)
    try:
        a, b = scene.params.hip_offset, scene.params.leg.link_length
        for t in (0.0, 0.05, 0.1):
            scene.draw(t)
            i = int(np.flatnonzero(run.t <= t + 1e-12)[-1])
            assert body.t_ns[i] == body.feet_t_ns[i] == run.t_ns[i]
            x, z, psi = body.q[:, i]
            points = scene.leg_points(t)
            for k, leg in enumerate(LEG_NAMES):
                hip, knee, foot = points[leg]
                np.testing.assert_allclose(hip, [x + LEG_SIDES[k] * a * math.cos(psi),
                                                 z + LEG_SIDES[k] * a * math.sin(psi)],
                                           rtol=0, atol=1e-12)
                assert np.hypot(*(knee - hip)) == pytest.approx(b, abs=1e-12)
                assert np.hypot(*(foot - knee)) == pytest.approx(b, abs=1e-12)
                np.testing.assert_allclose(foot, body.foot_position[i, k], rtol=0, atol=1e-12)
                np.testing.assert_allclose(np.column_stack(scene.legs[leg].get_data()),
                                           points[leg], rtol=0, atol=0)
            bar = np.column_stack(scene._bar.get_data())
            np.testing.assert_allclose(bar, [points['hind_left'][0], points['front_left'][0]],
                                       rtol=0, atol=0)
            assert scene._clock.get_text().startswith(f't = {t:5.2f} s')
    finally:
        scene.close()


def test_the_cli_animates_a_quadruped_bag(quadruped_bag, tmp_path, capsys):
    from softleg_control.bags.reading import load_body

    target = tmp_path / 'quadruped.gif'
    assert analyze([str(quadruped_bag), '--animate', str(target), '--fps', '20']) == 0
    assert 'quadruped.gif: 3 frames at 20 fps (x1)' in capsys.readouterr().err
    with Image.open(target) as image:
        assert image.n_frames == 3 and image.info['duration'] == 50
    run = load_run(quadruped_bag)
    with pytest.raises(RecordingError, match='draws the body at its /body/odometry pose'):
        animate(run, tmp_path / 'no_body.gif')
    strip = still_strip(run, tmp_path / 'strip.png', [0.0, 0.1], dpi=DPI,
                        body=load_body(quadruped_bag))
    with Image.open(strip) as image:
        assert image.size == (2 * round(SIZE[0] * DPI), round(SIZE[1] * DPI))


def test_the_report_section_shows_the_leg_and_the_quadruped(quadruped_bag, tmp_path):
    from report.animation_report import main as animation_report

    assert experiment(['--backend', 'headless', '--duration', '6.0', '--alpha', '0.5',
                       '--no-figures', '--out', str(tmp_path / 'leg')]) == 0
    report = tmp_path / 'REPORT.md'
    report.write_text('# Report\n\n<!-- animation:begin -->\n<!-- animation:end -->\n')
    assert animation_report(['--bag', str(tmp_path / 'leg' / 'alpha_0.5'), '--report',
                             str(report), '--figures', 'fig', '--start', '0', '--length', '0.1',
                             '--fps', '20', '--quadruped-bag', str(quadruped_bag)]) == 0
    text = report.read_text()
    movie = f'fig/quadruped_{quadruped_bag.name}.gif'
    assert '## Seeing the robot' in text and '(fig/alpha_0.5.gif)' in text
    assert f'**[The soft quadruped]({movie})**, the pitch mode' in text
    assert '0.1 s from t = 0 s, 3 frames at 20 fps' in text
    with Image.open(tmp_path / movie) as image:
        assert image.n_frames == 3
