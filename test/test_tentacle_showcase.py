"""The shipped soft tentacle: its file is the generator's, its first mode rises from rest.

One short headless run of ``report.tentacle_report`` on ``robots/tentacle_5.urdf`` (module
fixture, :data:`DURATION` s) serves the run's checks and the section writer's.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from report.tentacle_report import BEGIN, END, ROBOT, approach, main, run_showcase
from softleg_control.bags.reading import load_run
from softleg_control.bags.signals import turning_points
from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.tools.urdf_cli import main as urdf_main

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / ROBOT

DURATION = 2.0
"""Simulated time [s]: two periods of the first mode (0.9345 s at 0.1 rad)."""


def test_the_shipped_tentacle_is_the_generators(tmp_path):
    # robots/tentacle_5.urdf is softleg-urdf --tentacle 5 (gravity 9.81 of the installed
    # softleg.yaml): regenerate it with `softleg-urdf --tentacle 5 --out robots/tentacle_5.urdf`.
    assert SHIPPED.read_text() == tentacle_urdf(5)
    out = tmp_path / 'tentacle.urdf'
    assert urdf_main(['--tentacle', '5', '--out', str(out)]) == 0
    assert out.read_text() == SHIPPED.read_text()


def test_setup_installs_the_shipped_robots():
    # setup.py's data_files put robots/*.urdf under share/softleg/robots (colcon builds it;
    # test_install_layout checks the install space under make colcon-test).
    text = (ROOT / 'setup.py').read_text()
    assert "(f'share/{PACKAGE}/robots', sorted(glob('robots/*.urdf')))" in text


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('tentacle')
    return run_showcase(SHIPPED, out, DURATION, 0.1)


def test_the_first_mode_rises_from_rest_to_its_target(bag):
    # Measured (headless, deterministic): the first state is the equilibrium, exactly 0 on
    # every joint; the first state off it at t = 2 ms is 2.1e-22 rad (the embedding's fit
    # round-off at the origin, 1.08e-18 rad, commanded by the PD term); then the adaptive
    # law's push alpha sign(u_dot), alpha = k_P (E* - E) ~ 2 * 0.015 = 0.03 N m at first,
    # grows the swing: u = joint1 reaches 0.09 rad at t = 1.130 s, its first turning point
    # is 0.10618 rad at 1.212 s (+6.2 %), the next (2.144 s) is beyond a 2 s run.
    # Tolerances: the seed below 1e-12 rad (a round-off, not an offset), t_90 within one and
    # a half periods (1.4 s), the first peak within 10 % above the target and at least 0.1.
    run = load_run(bag)
    assert run.joint_names == ('joint1', 'joint2', 'joint3', 'joint4', 'joint5')
    assert np.all(run.position[0] == 0.0) and np.all(run.velocity[0] == 0.0)
    rise = approach(run)
    assert 0.0 < rise.seed_time <= 0.01 and 0.0 < rise.seed_size < 1e-12
    assert 0.0 < rise.reference_offset < 1e-12   # measured 1.08e-18 rad: X(0, 0) of the fit
    assert 0.9 < rise.t_90 < 1.4
    assert 0.1 <= rise.first_peak < 0.11
    assert math.isnan(rise.settled_at)   # the only turning point is outside the 1 % band
    times, peaks = turning_points(run.t, run.position[:, 0])
    assert peaks.size == 1 and times[0] == pytest.approx(1.212, abs=0.01)


def test_the_section_writer_replaces_its_section_and_keeps_the_others(bag, tmp_path):
    report = tmp_path / 'REPORT.md'
    report.write_text('# report\n\n<!-- other:begin -->\nkept\n<!-- other:end -->\n')
    args = ['--reuse', '--out', str(bag.parent), '--report', str(report), '--no-figures']
    assert main(args) == 0
    assert main(args) == 0   # written again in place, not appended
    text = report.read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    assert '<!-- other:begin -->\nkept\n<!-- other:end -->' in text
    section = text.split(BEGIN)[1].split(END)[0]
    rise = approach(load_run(bag))
    assert f'| time to 90 % of the target | {rise.t_90:.3f} s |' in section
    assert f'| first turning point (overshoot) | {rise.first_peak:.5f} rad | 0.1 rad |' \
        in section
    assert f'{rise.seed_size:.1e} rad' in section
