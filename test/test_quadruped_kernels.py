"""The quadruped's compiled control step against its Python float path, to the last bit."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from softleg_control.config import load_parameters
from softleg_control.control.controller import Controller, controller_from_parameters
from softleg_control.models import leg_kernels as lk
from softleg_control.models import quadruped_kernels as qk
from softleg_control.models.leg import LegParameters
from softleg_control.models.quadruped import QuadrupedModel, QuadrupedParameters
from softleg_sim.engines.native import PlantEffects
from softleg_sim.loop import lockstep
from softleg_sim.quadruped import QuadrupedSimulation

OUTPUTS = ('status', 'command', 'dt', 'joint_rates', 'q', 'q_dot', 'X', 'X_dot', 'energy',
           'tau_E', 'alpha', 'tau_q', 'tau_joints', 'saturated')


pytestmark = pytest.mark.robot('quadruped')


def _bits(value):
    return np.asarray(value, dtype=float).tobytes()


def test_hypot_is_cpythons():
    # Numba's math.hypot is the C library's, 1 ulp off CPython's for about 1 pair in 200
    # (measured 1137 of 200000 leg-like pairs): the port must give CPython's every time,
    # also at the edges (zero, subnormal, huge, infinite beats NaN).
    rng = np.random.default_rng(3)
    pairs = [(float(a), float(b)) for a, b in zip(rng.normal(0.0, 0.3, 20000),
                                                   rng.uniform(0.3, 0.7, 20000), strict=True)]
    pairs += [(0.0, 0.0), (-3.0, 4.0), (1e-320, 3e-321), (5e-324, 0.0), (1e300, 1e300),
              (math.inf, math.nan), (-math.inf, 1.0)]
    for a, b in pairs:
        assert _bits(qk.hypot(a, b)) == _bits(math.hypot(a, b)), (a, b)
    assert math.isnan(qk.hypot(math.nan, 1.0))


def test_compiled_maps_equal_their_python_text_and_the_numpy_path(model):
    # Random states about the equilibrium (within reach of every leg), joint angles off
    # the pinned feet by 1 mrad: each compiled map gives its own Python text's bits (no
    # fastmath; the model's float path is these maps), and the model's vectorised numpy path
    # (another text of the same maths) to rounding, 1e-12 relative.
    from softleg_control.jit import python_calls

    c = qk.constants(model)
    rng = np.random.default_rng(5)
    q_star = model.equilibrium()

    def maps(q, q_dot, tau, y, y_dot):
        body, rates, torques, mass = np.empty(3), np.empty(3), np.empty(8), np.empty((3, 3))
        assert qk.from_joints(c, y, y_dot, body, rates)
        assert qk.joint_torques(c, q, tau, torques)
        assert qk.mass_matrix(c, q, mass)
        return (np.r_[body, rates], qk.energy(c, q, q_dot), torques, mass, qk.margin(y))

    for _ in range(300):
        q = q_star + rng.normal(0.0, [0.02, 0.008, 0.02])
        q_dot, tau = rng.normal(0.0, 0.3, 3), rng.normal(0.0, 5.0, 3)
        y, y_dot = model.to_joints(q, q_dot)
        y = y + rng.normal(0.0, 1e-3, 8)
        compiled = maps(q, q_dot, tau, y, y_dot)
        with python_calls():
            python = maps(q, q_dot, tau, y, y_dot)
        assert [_bits(v) for v in compiled] == [_bits(v) for v in python]
        numpy_path = (np.r_[model.from_joints(y, y_dot)], model.energy(q, q_dot),
                      model.joint_torques(q, tau), model.mass_matrix(q), model.margin(y))
        for mine, theirs in zip(compiled, numpy_path, strict=True):
            assert np.allclose(mine, theirs, rtol=1e-12, atol=1e-12), (mine, theirs)


def test_compiled_maps_refuse_what_the_float_path_raises_on(model):
    # A straight front leg (z beyond 2 b = 0.7 m), a non-finite coordinate or force: the
    # Python maps raise, the compiled ones say no and the controller's Python path reports.
    c = qk.constants(model)
    straight, nan = np.array([0.0, 0.71, 0.0]), np.array([math.nan, 0.65, 0.0])
    for q in (straight, nan):
        assert math.isnan(qk.energy(c, q, np.zeros(3)))
        assert not qk.mass_matrix(c, q, np.empty((3, 3)))
        assert not qk.joint_torques(c, q, np.ones(3), np.empty(8))
    assert not qk.joint_torques(c, np.array(model.equilibrium()), np.array([1.0, math.inf, 0.0]),
                                np.empty(8))
    assert not qk.from_joints(c, np.full(8, math.nan), np.zeros(8), np.empty(3), np.empty(3))
    heavy = QuadrupedModel(QuadrupedParameters(leg=LegParameters(link_mass=0.01)))
    assert heavy.control_kernel() is None   # its maps are the numpy path's
    assert model.control_kernel()[0] is qk.control_step


def test_one_step_text_a_step_and_a_cache_file_per_model():
    # The leg's and the quadruped's steps are one function's text (kernels.control_step_of),
    # each bound in its own module (pickled by that reference) and cached in a file of its
    # own: numba numbers one file's entries without a lock across processes, so two models
    # compiling into one file at once could each load the other's code.
    assert lk.control_step.py_func.__code__ is qk.control_step.py_func.__code__
    for step in (lk.control_step, qk.control_step):
        assert pickle.loads(pickle.dumps(step)) is step
    files = {step.dispatcher._cache._cache_file._index_name
             for step in (lk.control_step, qk.control_step)}
    assert len(files) == 2


@pytest.mark.parametrize('law', ['adaptive', 'bang_bang'])
@pytest.mark.parametrize('mode', sorted(QuadrupedModel.runs.amplitudes))
def test_closed_loop_compiled_equals_python(mode, law):
    # The quadruped on MuJoCo (sensor noise 1e-4 rad) under the compiled controller for 1 s,
    # the Python controller (compiled=False) stepped on the same measurements: every output
    # of every step equal to the last bit (the same operations in the same order, and
    # CPython's hypot). The adaptive law on the experiment's settings (config/quadruped.yaml,
    # the mode's default amplitude target), but for sway on the file's band centre 79.10 J
    # (its normal mode of 0.05 m, 79.0997 J, alone takes about 11 CPU s to solve; the kernel
    # gets a target energy either way); the bang-bang law on an energy band above the
    # equilibrium's 79.05 J. Both pump (tau_E != 0) through much of the run.
    params = load_parameters('config/quadruped.yaml', 'softleg_controller')
    amplitude = QuadrupedModel.runs.amplitudes[mode]
    target = amplitude if law == 'adaptive' and mode != 'sway' else 0.0
    params.update(mode=mode, regulator=law, embedding_amplitude=2.0 * amplitude,
                  amplitude_target=target, alpha=2.0)
    compiled = controller_from_parameters(params)
    python = Controller(compiled.model, compiled.embedding, compiled.gains,
                        compiled.joint_names, compiled=False)
    assert compiled.compiled and not python.compiled
    sim = QuadrupedSimulation(QuadrupedParameters(), PlantEffects(position_noise=1e-4), 1000.0)
    pumped = 0
    for k, step in enumerate(lockstep(sim, compiled, QuadrupedModel.joints, 1.0)):
        m, out = step.measurement, step.output
        reference = python.step(m.position, m.t_ns)
        for name in OUTPUTS:
            assert _bits(getattr(out, name)) == _bits(getattr(reference, name)), (k, name)
        pumped += out.tau_E != 0.0
    assert k == 1000 and sim.termination is None
    assert pumped > 100
