"""Start-up: the controller answers before numba loads, then switches to the kernel seamlessly.

The node answers with the Python step while a thread loads the compiled one, and runs that from
the next joint state on (``softleg_control.ros.controller_node``, start-up). The two steps give
the same floats (the differential tests), and the switch carries the velocity filter's and the
law's memory over, so every command equals a compiled-only controller's, bit for bit, whichever
step the switch falls on. An embedding fitted at start-up is cached and loaded the next time.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
from dataclasses import replace
from pathlib import Path

import pytest

from softleg_control.control.controller import Controller, ControllerGains, Status
from softleg_control.jit import NUMBA, python_calls
from softleg_control.manifold import embedding_cache
from softleg_control.models.leg import LegModel

MS = 1_000_000                 # [ns]
TIMEOUT = 30.0                 # [s] generous: the machine is shared
GAINS = ControllerGains(state_timeout=30.0)   # no watchdog command on a loaded machine

needs_numba = pytest.mark.skipif(not NUMBA, reason='the compiled step needs numba')


def stream(model, n):
    """Joint angles and stamps: a swing below the band (the law injects), 1 ms apart.

    With a gap beyond ``state_timeout`` (STALE: the filter restarts), a NaN (BAD_INPUT) and a
    repeated stamp (BAD_STAMP).
    """
    r_star = model.equilibrium_radius()
    samples, t_ns = [], 3 * 10**9 + 11
    for i in range(n):
        theta = 0.12 * math.sin(4.9e-3 * i) + 0.01
        x = model.polar_to_joint(theta, r_star - 0.002 * math.cos(9.8e-3 * i))
        t_ns += round(GAINS.state_timeout * 1e9) + MS if i == n // 3 else MS
        samples.append((x, t_ns))
    samples[n // 2] = ((math.nan, x[1]), samples[n // 2][1])
    samples[2 * n // 3 + 1] = (samples[2 * n // 3 + 1][0], samples[2 * n // 3][1])
    return samples


@needs_numba
@pytest.mark.parametrize('regulator', ['bang_bang', 'adaptive'])
@pytest.mark.parametrize('switch', [0, 1, 2, 17, 66, 67, 100, 101, 134, 135, 199])
def test_a_switch_to_the_kernel_at_any_step_gives_the_compiled_only_commands(
        leg_model, embedding, regulator, switch):
    gains = replace(GAINS, regulator=regulator)
    compiled = Controller(leg_model, embedding, gains)
    late = Controller(leg_model, embedding, gains, compiled=False)
    statuses, pushed = set(), False
    for i, (x, t_ns) in enumerate(stream(leg_model, 200)):
        if i == switch:
            assert not late.compiled
            late.use_kernel(late.load_kernel())
            assert late.compiled
        if late.compiled:
            b = late.step(x, t_ns)
        else:
            with python_calls():   # as the node's Python step, before the kernel loads
                b = late.step(x, t_ns)
        a = compiled.step(x, t_ns)
        statuses.add(a.status)
        pushed |= any(c != 0.0 for c in a.command)
        # bit for bit: command, state message values (NaN where not reached), status
        assert b.command == a.command, i
        assert [v if v == v else 'nan' for v in late.flat_values(b)] == \
               [v if v == v else 'nan' for v in compiled.flat_values(a)], i
    # the stream reached the law and each declined kind the memory must survive
    assert {Status.OK, Status.FIRST_SAMPLE, Status.STALE, Status.BAD_INPUT,
            Status.BAD_STAMP} <= statuses
    assert pushed


@needs_numba
@pytest.mark.ros
def test_the_node_switches_to_the_kernel_between_two_states_commands_unchanged(
        ros_context, leg_model, embedding, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from ros_helpers import spin_until, wait_for_matching
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from softleg_control.ros.compiled_start import SWITCH_INTERVAL
    from softleg_control.ros.controller_node import ControllerNode

    interval = sys.getswitchinterval()
    path = embedding.save(tmp_path / 'leg.yaml')
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('state_timeout', value=GAINS.state_timeout),
        Parameter('embedding_file', value=str(path))])
    # Hold the loading thread until 40 states were answered by the Python step.
    release = threading.Event()
    load = node.controller.load_kernel
    node.controller.load_kernel = lambda: release.wait(TIMEOUT) and load()
    executor = SingleThreadedExecutor(context=ros_context)
    peer = rclpy.create_node('startup_test_peer', context=ros_context)
    try:
        for n in (node, peer):
            executor.add_node(n)
        publisher = peer.create_publisher(JointState, '/joint_states', 10)
        commands = []
        subscription = peer.create_subscription(
            Float64MultiArray, '/motor_displacement_controller/commands',
            lambda msg: commands.append(tuple(msg.data)), 10)
        wait_for_matching(executor, [publisher, subscription], timeout=TIMEOUT)
        paths = []
        for i, ((x1, x2), t_ns) in enumerate(stream(leg_model, 200)):
            if i == 40:
                assert set(paths) == {'loading'}
                # the loading thread (started at the first tick of the node's steady timer,
                # which a busy machine may not have run yet) holds the interpreter at most this
                # long at a time
                assert spin_until(executor, lambda: node._compiled_start._thread is not None,
                                  TIMEOUT)
                assert sys.getswitchinterval() == min(interval, SWITCH_INTERVAL)
                release.set()
                assert spin_until(executor, lambda: node.step_path == 'compiled', TIMEOUT)
                assert sys.getswitchinterval() == interval
            paths.append(node.step_path)
            msg = JointState(name=['joint1', 'joint2'], position=[x1, x2])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
            count = len(commands)
            publisher.publish(msg)
            assert spin_until(executor, lambda n=count: len(commands) > n, TIMEOUT), i
        assert paths.count('loading') == 40 and paths.count('compiled') == 160
        assert node.controller.compiled
        assert ('step', 'compiled') in node._diagnostic_status()[2]
    finally:
        release.set()
        for n in (node, peer):
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()
    core = Controller(leg_model, embedding, GAINS)
    expected = [core.step(x, t_ns).command for x, t_ns in stream(leg_model, 200)]
    assert commands == expected   # bit for bit, before, at and after the switch


FIRST_ANSWER = r'''
import json, sys
import rclpy
from rclpy.parameter import Parameter
from softleg_control.ros.controller_node import ControllerNode
from softleg_control.models.leg import LegModel

rclpy.init()
node = ControllerNode(parameter_overrides=[Parameter('embedding_file', value=sys.argv[1])])
model = LegModel()
x = model.polar_to_joint(0.01, model.equilibrium_radius())
outs = [node._step_joint_state(('joint1', 'joint2'), x, t) for t in (10**9, 10**9 + 10**6)]
heavy = sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'llvmlite', 'scipy'})
print(json.dumps({'heavy': heavy, 'status': [o.status.name for o in outs],
                  'path': node.step_path}))
node.destroy_node()
rclpy.shutdown()
'''


def test_the_first_answers_import_neither_numba_nor_scipy(embedding, tmp_path):
    path = embedding.save(tmp_path / 'leg.yaml')
    done = subprocess.run([sys.executable, '-c', FIRST_ANSWER, str(path)], capture_output=True,
                          text=True, timeout=300, check=False,
                          env=dict(os.environ, ROS_DOMAIN_ID=str(200 + os.getpid() % 30)))
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result['heavy'] == []
    assert result['status'] == ['FIRST_SAMPLE', 'OK']   # the Python step answered both
    assert result['path'] == ('loading' if NUMBA else 'python')


def test_a_fitted_embedding_is_cached_under_every_setting(leg_model, embedding, tmp_path,
                                                          monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    settings = {'robot': 'leg', 'kp': 400.0, 'joint_names': ['joint1', 'joint2']}
    path = embedding_cache.cache_path(settings)
    assert path.parent == tmp_path / 'softleg' / 'embeddings'
    # any setting's change, and a named file's content, give another key
    assert embedding_cache.cache_path({**settings, 'kp': 400.5}) != path
    springs = tmp_path / 'springs.yaml'
    springs.write_text('a: 1\n')
    with_file = embedding_cache.cache_path({**settings, 'springs_file': str(springs)})
    springs.write_text('a: 2\n')
    assert embedding_cache.cache_path({**settings, 'springs_file': str(springs)}) != with_file
    assert embedding_cache.cache_path(dict(reversed(settings.items()))) == path
    embedding_cache.store(embedding, path)
    assert [p.name for p in path.parent.iterdir()] == [path.name]   # no partial file left
    # the loaded embedding steers exactly as the fitted one
    from softleg_control.manifold.embedding import Embedding

    a = Controller(leg_model, embedding, GAINS, compiled=False)
    b = Controller(leg_model, Embedding.load(path), GAINS, compiled=False)
    for x, t_ns in stream(leg_model, 120):
        assert a.step(x, t_ns).command == b.step(x, t_ns).command


@pytest.mark.ros
def test_the_node_fits_once_then_loads_the_cached_embedding(ros_context, tmp_path, monkeypatch):
    from rclpy.parameter import Parameter

    from softleg_control.ros.controller_node import ControllerNode

    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    overrides = [Parameter('embedding_amplitude', value=0.4)]   # a quick fit: no task domain
    first = ControllerNode(context=ros_context, parameter_overrides=overrides)
    cached = list((tmp_path / 'softleg' / 'embeddings').iterdir())
    assert len(cached) == 1
    cached[0].write_text(cached[0].read_text().replace('"residual"', '"residual" ', 1))
    second = ControllerNode(context=ros_context, parameter_overrides=overrides)
    # loaded from the file (its mark survived), equal to the fit
    assert cached[0].read_text().count('"residual" ') == 1
    assert second.controller.embedding.to_dict() == first.controller.embedding.to_dict()
    third = ControllerNode(context=ros_context, parameter_overrides=[
        *overrides, Parameter('embedding_cache', value=False)])
    assert third.controller.embedding.to_dict() == first.controller.embedding.to_dict()
    cached[0].write_text('{')   # a damaged file: fitted again and replaced
    fourth = ControllerNode(context=ros_context, parameter_overrides=overrides)
    assert fourth.controller.embedding.to_dict() == first.controller.embedding.to_dict()
    assert Path(cached[0]).read_text() != '{'
    # a model of another package (its code not in the key) is fitted, not cached
    values = {name: p.value for name, p in first.get_parameters_by_prefix('').items()}
    controller, source = first._build_controller(values, PluginLeg())
    assert source == 'fitted' and len(list(cached[0].parent.iterdir())) == 1
    assert controller.embedding.to_dict() == first.controller.embedding.to_dict()
    for node in (first, second, third, fourth):
        node.destroy_node()


class PluginLeg(LegModel):
    """The leg as a plug-in would give it: a class outside softleg_control."""


@needs_numba
@pytest.mark.ros
def test_the_simulator_switches_to_the_compiled_integrator_states_unchanged(
        ros_context, monkeypatch):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from ros_helpers import spin_until
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from softleg_sim.engines import native
    from softleg_sim.ros import simulator_node

    # Count the Python integrator's substeps (its dispatcher built first, from the original).
    assert native.rk4_substep.dispatcher is not None
    python_substeps = []
    substep = native.rk4_substep.py_func
    monkeypatch.setattr(native.rk4_substep, 'py_func',
                        lambda *args: python_substeps.append(1) or substep(*args))
    release = threading.Event()
    warm_up = simulator_node._warm_up
    monkeypatch.setattr(simulator_node, '_warm_up',
                        lambda sim: (lambda step: lambda: release.wait(TIMEOUT) and step())(
                            warm_up(sim)))
    sim_node = simulator_node.SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in {
            'profile': 'hardware', 'seed': 5, 'rate': 500.0, 'duration': 0.2,
            'lockstep_timeout': TIMEOUT, 'initial.theta': 0.1}.items()])
    headless = sim_node.settings.simulation()   # the same run, compiled from its first step

    def policy(msg):   # deterministic: pushes with the swing
        theta = 0.5 * (msg.position[0] + msg.position[1])
        return [0.02 * math.sin(20.0 * theta), -0.01 * theta]

    peer = rclpy.create_node('startup_sim_peer', context=ros_context)
    publisher = peer.create_publisher(Float64MultiArray, simulator_node.COMMANDS, 10)
    states, paths, counts = [], [], []

    def on_state(msg):
        states.append(msg)
        paths.append(sim_node.step_path)
        counts.append(len(python_substeps))
        if len(states) != 41:   # the 41st is answered once the compiled integrator loaded
            publisher.publish(Float64MultiArray(data=policy(msg)))
    peer.create_subscription(JointState, simulator_node.JOINT_STATES, on_state, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        for node in (sim_node, peer):
            executor.add_node(node)
        assert spin_until(executor, lambda: len(states) == 41, TIMEOUT)
        release.set()
        assert spin_until(executor, lambda: sim_node.step_path == 'compiled', TIMEOUT)
        publisher.publish(Float64MultiArray(data=policy(states[40])))
        assert spin_until(executor, sim_node.finished.done, TIMEOUT)
        spin_until(executor, lambda: False, 0.2)   # what is still in flight
    finally:
        release.set()
        for node in (sim_node, peer):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
    # 0.2 s at 500 Hz: states 0 .. 100; the first 41 stepped in Python, the rest compiled
    assert len(states) == 101 and sim_node.timeouts == 0
    assert paths == ['loading'] * 41 + ['compiled'] * 60
    # state k was stepped in Python up to the 41st (each period's substeps), compiled after
    assert 0 < counts[1] < counts[2] < counts[40] == counts[41] == counts[-1]
    for msg in states:   # bit for bit the compiled-only run's
        measurement = headless.measure()
        assert (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, tuple(msg.position),
                tuple(msg.velocity), tuple(msg.effort)) == (
            measurement.t_ns, measurement.position, measurement.velocity, measurement.effort)
        headless.step(policy(msg))


@needs_numba
def test_python_calls_run_the_python_function_in_their_thread_alone():
    import pickle

    from softleg_control.control import laws
    from softleg_control.jit import njit

    @njit
    def mix(a, b):
        return a * 3.0 + b / 7.0

    expected = mix(1.25, 0.5)   # compiled: the dispatcher built here, from the original
    python = []
    original = mix.py_func
    mix.py_func = lambda a, b: python.append(1) or original(a, b)
    other = []
    with python_calls():
        assert mix(1.25, 0.5) == expected and len(python) == 1
        thread = threading.Thread(target=lambda: other.append(mix(1.25, 0.5)))
        thread.start()
        thread.join()
        with python_calls():   # nested blocks: still Python after the inner one
            pass
        assert mix(1.25, 0.5) == expected and len(python) == 2
    assert other == [expected] and len(python) == 2   # the other thread ran it compiled
    assert mix(1.25, 0.5) == expected and len(python) == 2
    assert pickle.loads(pickle.dumps(laws.in_window)) is laws.in_window   # by reference
