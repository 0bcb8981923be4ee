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
