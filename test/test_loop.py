"""The compiled lockstep loop (``softleg_sim.loop.lockstep_blocks``) against ``lockstep`` itself.

``lockstep_blocks`` runs the native leg's periods in one compiled call (the plant's RK4 substep,
the measurement, the leg's compiled control step) and hands every period it declines to
``lockstep``. Both must give the same steps to the last bit: every stamp, measurement,
controller value and true state (compared as bytes, so -0.0 and NaN count), and the simulation
and the controller must end in the same state, whatever the block size and however the run
ends. Each case also checks that the compiled call did the bulk of the steps, so that an
equality reached by the Python path alone cannot pass for one.
"""

from __future__ import annotations

import numpy as np
import pytest

from softleg_control.control.controller import Controller, ControllerGains
from softleg_control.errors import FallError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel, LegParameters
from softleg_sim import loop
from softleg_sim.engines.native import PlantEffects
from softleg_sim.loop import lockstep, lockstep_blocks
from softleg_sim.profiles import load_profile
from softleg_sim.simulation import Simulation, joint_state_from_polar

NAMES = ('joint1', 'joint2')
HARDWARE = load_profile('hardware')   # noise, 14-bit encoder, motor lag, damping, friction


@pytest.fixture(scope='module', params=[0.0, 0.2], ids=['massless', 'link_mass'])
def leg(request):
    params = LegParameters(link_mass=request.param)
    model = LegModel(params)
    return params, model, fit_embedding(model, 4, 0.5)


def runs(leg, effects, duration, block, *, gains=None, initial=None, answer_end=True,
         displacement_limit=1.0, compiled=True):
    """The same run by ``lockstep`` and by ``lockstep_blocks``: both (steps, sim, controller)."""
    params, model, embedding = leg
    out = []
    for blocks in (False, True):
        sim = Simulation(params, effects, 1000.0, 7, initial,
                         displacement_limit=displacement_limit)
        controller = Controller(model, embedding, gains, compiled=compiled)
        if blocks:
            steps = list(lockstep_blocks(sim, controller, NAMES, duration, block,
                                         answer_end=answer_end))
            arrays = [np.concatenate([getattr(b, name) for b in steps])
                      for name in ('t_ns', 'joints', 'values', 'state')]
        else:
            steps = list(lockstep(sim, controller, NAMES, duration, answer_end=answer_end))
            arrays = [np.array([s.measurement.t_ns for s in steps], dtype=np.int64),
                      np.array([s.measurement.position + s.measurement.velocity
                                + s.measurement.effort for s in steps]),
                      np.array([controller.flat_values(s.output) for s in steps]),
                      np.array([s.state for s in steps])]
        out.append((arrays, sim, controller))
    return out


def assert_same(reference, blocks):
    (a, sim_a, ctrl_a), (b, sim_b, ctrl_b) = reference, blocks
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape and x.dtype == y.dtype
        assert x.tobytes() == y.tobytes()
    assert sim_a._state == sim_b._state and sim_a.command == sim_b.command
    assert sim_a.step_index == sim_b.step_index and sim_a.measure() == sim_b.measure()
    assert repr(sim_a.termination) == repr(sim_b.termination)
    assert ctrl_a.clock.tolist() == ctrl_b.clock.tolist()
    assert ctrl_a.memory.tobytes() == ctrl_b.memory.tobytes()


@pytest.fixture
def compiled_steps(monkeypatch):
    """Counts the steps the compiled call did."""
    done = []
    real = loop._compiled_steps

    def counting(*args):
        n = real(*args)
        done.append(n)
        return n

    monkeypatch.setattr(loop, '_compiled_steps', counting)
    return done


@pytest.mark.parametrize(('block', 'law'), [(1, 'bang_bang'), (7, 'bang_bang'),
                                           (1000, 'bang_bang'), (7, 'adaptive'),
                                           (50, 'continuous')])
def test_blocks_are_the_lockstep_steps_on_the_hardware_profile(leg, block, law, compiled_steps):
    # 2 s of the hardware profile from the config's start (noise rows drawn ahead, quantized
    # positions, lagged motors): 2001 steps; the first sample (no velocity yet) and the end
    # (answered, not stepped) go by lockstep, the 1999 between by the compiled call.
    reference, blocks = runs(leg, HARDWARE, 2.0, block, gains=ControllerGains(regulator=law),
                             initial=joint_state_from_polar(leg[1], 0.05, 0.6))
    assert_same(reference, blocks)
    assert len(reference[0][0]) == 2001 and sum(compiled_steps) == 1999


def test_blocks_equal_lockstep_through_a_push_and_without_the_end(leg, compiled_steps):
    # A 60 N push over [0.5, 0.6) s on the ideal plant, the end state left for a later run.
    effects = PlantEffects(push_force_x=60.0, push_time=0.5, push_duration=0.1)
    reference, blocks = runs(leg, effects, 1.5, 250, answer_end=False,
                             initial=joint_state_from_polar(leg[1], 0.1, 0.6))
    assert_same(reference, blocks)
    assert len(reference[0][0]) == 1500 and sum(compiled_steps) == 1499


def test_rejected_commands_are_held_as_by_lockstep(leg, compiled_steps):
    # displacement_limit 0.01 rad, below the commands of a 3 cm radial error (~0.36 rad): the
    # simulator refuses them and holds the last good one; the compiled call declines each such
    # period and lockstep takes it, so the steps are lockstep's.
    _, model, _ = leg
    reference, blocks = runs(leg, PlantEffects(), 0.2, 50, displacement_limit=0.01,
                             initial=joint_state_from_polar(model, 0.0, 0.57))
    assert_same(reference, blocks)
    commands = reference[0][2][:, 10:12]
    assert np.abs(commands).max() > 0.01   # commands were refused


def test_a_fall_ends_both_loops_at_the_same_step(leg, compiled_steps):
    # Thrown at 5 rad/s from 1 rad with the PD gains off the leg passes the fall angle 1.2 rad
    # within 0.05 s: the period whose plant step fails is declined by the compiled call, and
    # lockstep's step ends the run with the same FallError. The compiled call did every step
    # controlled normally (status OK, column 15) but that last one; the others (the first
    # sample, a manifold reference beyond the leg's reach at this swing) went by lockstep.
    _, model, _ = leg
    gains = ControllerGains(kp=0.0, kd=0.0, alpha=0.0)
    reference, blocks = runs(leg, PlantEffects(), 1.0, 1000, gains=gains,
                             initial=joint_state_from_polar(model, 1.0, 0.6, 5.0))
    assert_same(reference, blocks)
    assert isinstance(blocks[1].termination, FallError)
    status = reference[0][2][:, 15]
    assert 1 < len(status) < 100 and np.count_nonzero(status == 0.0) > 20
    assert sum(compiled_steps) == np.count_nonzero(status[:-1] == 0.0)


def test_a_python_only_controller_runs_every_step_by_lockstep(leg, compiled_steps):
    # A controller without its kernel: lockstep_blocks gives lockstep's steps, none compiled.
    reference, blocks = runs(leg, HARDWARE, 0.3, 100, compiled=False,
                             initial=joint_state_from_polar(leg[1], 0.05, 0.6))
    assert_same(reference, blocks)
    assert sum(compiled_steps) == 0


def test_the_checks_and_the_measurement_compiled_are_their_python_text():
    # The Simulation runs the Python text of softleg_sim.leg_checks, the block loop the
    # compiled code: on the boundaries (theta exactly the fall angle 1.2 rad: accepted; phi
    # exactly KNEE_BEND_LIMIT or pi - KNEE_BEND_LIMIT: accepted; a hair beyond: refused; NaN:
    # a fall) and on measurements with noise and quantization, the two agree to the bit.
    from softleg_sim.leg_checks import (
        FALL,
        OK,
        SINGULAR,
        command_accepted,
        measure,
        python,
        state_fault,
    )
    from softleg_sim.stepping import KNEE_BEND_LIMIT

    fall, bend = 1.2, KNEE_BEND_LIMIT
    cases = [((fall, fall + 0.3, fall - 0.3), OK), ((fall, 1.3, 1.1 + 1e-15), FALL),
             ((fall, 0.5 * bend, -0.5 * bend), OK), ((fall, 0.01, -0.0099), SINGULAR),
             ((fall, 0.5 * (np.pi - bend), -0.5 * (np.pi - bend)), OK),
             ((fall, 1.6, -1.6), SINGULAR), ((fall, float('nan'), 0.0), FALL)]
    for args, expected in cases:
        assert state_fault(*args) == python(state_fault)(*args) == expected, args
    for args, expected in [((1.0, 1.0, -1.0), True), ((1.0, 1.0 + 1e-16, 0.0), True),
                           ((1.0, 1.0000001, 0.0), False), ((1.0, 0.0, float('inf')), False),
                           ((1.0, float('nan'), 0.0), False)]:
        assert command_accepted(*args) == python(command_accepted)(*args) == expected, args
    rng = np.random.default_rng(3)
    springs, sensors = (25.0, 0.22, -0.22), (1e-3, 2 * np.pi / 2 ** 14)
    for row in rng.normal(size=(200, 6)).tolist():
        args = (springs, sensors, *row)
        compiled, text = measure(*args), python(measure)(*args)
        assert np.array(compiled).tobytes() == np.array(text).tobytes()
    # without sensors the angles are the true ones, the torques k (d - (x - x_rest))
    assert measure(springs, (0.0, 0.0), 9.0, 9.0, 0.3, -0.2, 0.1, 0.0) == (
        0.3, -0.2, 25.0 * (0.1 - (0.3 - 0.22)), 25.0 * (0.0 - (-0.2 + 0.22)))


def test_a_simulation_built_and_measured_imports_no_numba():
    # The Simulation runs the checks' and the measurement's Python text: validating settings
    # (which builds one, its check and its first measurement, noise and encoder included)
    # leaves numba unimported, as the nodes' start-up needs.
    import subprocess
    import sys

    code = ('import sys\n'
            'from softleg_sim.simulation import settings_from_parameters\n'
            "sim = settings_from_parameters({'profile': 'hardware'}).simulation()\n"
            'm = sim.measure()\n'
            "print('numba' in sys.modules, sim.sensors[0] > 0, sim.sensors[1] > 0)\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ['False', 'True', 'True']
