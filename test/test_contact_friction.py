"""The MuJoCo quadruped's feet against Coulomb's law: stuck inside the cone, sliding on it.

Standing on the floor with its motors at rest, the quadruped is pushed forward (10 N on the
body for 0.1 s, 0.2 s in). With friction to spare the tangential floor force of every loaded
foot stays inside the cone, ``|F_t| < mu F_n``, and the feet stay put; with a coefficient
below what the push demands the force rides the cone, ``|F_t| = mu F_n``, and the feet slide.
"""

from __future__ import annotations

import numpy as np
import pytest

from softleg_control.models.leg import LegParameters
from softleg_control.models.quadruped import QuadrupedModel, QuadrupedParameters
from softleg_sim.engines.mujoco import MujocoQuadruped
from softleg_sim.engines.native import PlantEffects

# 1 g links with their own model, as in test_mujoco_engine.py (a massless knee makes the
# contact-held leg chain infinitely stiff for RK4).
LIGHT = QuadrupedParameters(leg=LegParameters(link_mass=0.001, link_inertia=1e-5))
PUSH = PlantEffects(push_force_x=10.0, push_time=0.2, push_duration=0.1)

DEMAND = 0.0296
"""The largest ``|F_t| / F_n`` of a loaded foot under :data:`PUSH` when no foot slides
(measured with mu = 1: 0.029605). Far below the 10 N / (4 x 29.5 N) = 0.085 a rigid stance
would need: the push mostly accelerates the body, which the soft legs hold only in part."""


def pushed(friction: float, steps: int = 1000):
    """Per step: ``|F_t| / F_n`` of each loaded foot (NaN in the air) and each foot's slip [m]."""
    model = QuadrupedModel(LIGHT)
    q = model.equilibrium()
    y, _ = model.to_joints(q, np.zeros(3))
    sim = MujocoQuadruped(LIGHT, PUSH, friction=friction)
    sim.reset(y, q)
    start = np.array(sim.state().foot_position).reshape(4, 2)[:, 0]
    ratio, slip = np.empty((steps, 4)), np.empty((steps, 4))
    for k in range(steps):
        sim.advance(np.zeros(8), 1e-3, 1)
        state = sim.state()
        force = np.array(state.foot_force).reshape(4, 2)
        loaded = force[:, 1] > 1.0   # [N]: a foot on the floor
        ratio[k] = np.where(loaded, np.abs(force[:, 0]) / np.where(loaded, force[:, 1], 1.0),
                            np.nan)
        slip[k] = np.abs(np.array(state.foot_position).reshape(4, 2)[:, 0] - start)
    return ratio, slip


@pytest.mark.parametrize('friction', [1.0, 0.035])
def test_inside_the_cone_the_feet_stick(friction):
    ratio, slip = pushed(friction)
    # the same demand whatever the coefficient above it: friction is not binding
    assert np.nanmax(ratio) == pytest.approx(DEMAND, abs=5e-5)
    assert np.nanmax(ratio) < friction
    # the feet stay put: the 1 mm spheres roll and the soft contact creeps, by < 0.2 mm
    assert slip.max() < 2e-4
    assert not np.isnan(ratio).any()   # no foot leaves the floor


@pytest.mark.parametrize('friction', [0.025, 0.01])
def test_beyond_the_cone_the_force_is_mu_n_and_the_feet_slide(friction):
    ratio, slip = pushed(friction)
    # |F_t| <= mu F_n always (the elliptic cone), reached while sliding
    assert np.nanmax(ratio) <= friction * (1 + 1e-9)
    assert np.nanmax(ratio) >= friction * (1 - 1e-6)
    # the feet slide: 1.8 cm at mu = 0.025 (measured), a hundred times the stuck creep
    assert slip.max() > 1e-2
