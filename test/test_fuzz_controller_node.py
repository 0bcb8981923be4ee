"""Property-based tests (hypothesis) of the live controller node over DDS.

The real :class:`ControllerNode` spun in this process, for the massless and the link-mass leg,
fed random joint states through a peer node (the strategies of ``test_fuzz_controller``, with
stamps a ``builtin_interfaces/Time`` can carry) and random parameter sets through
``set_parameters``. A mirror :class:`Controller` (the node's model, embedding and gains) receives
every message the node receives: each command must be the mirror's bit for bit, finite and
within ``max_displacement``; the node must never die; after every stream, control resumes; every
invalid parameter is refused with a reason naming it, every valid one applied.

Examples share one node per test (no per-example setup): the mirror follows the node's state
across examples. Derandomized, database-less profile; cases per property printed at the end.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_helpers import spin_until, wait_for_matching
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_fuzz_controller import (
    GAIN_FIELDS,
    JOINTS,
    NON_FINITE,
    any_positions,
    finite_positions,
    input_valid,
    invalid_value,
    other_names,
    swing,
    valid_value,
)

from softleg_control.control.controller import ENERGY_REFERENCES, Controller, Status
from softleg_control.control.regulators import REGULATORS
from softleg_control.errors import ParameterError
from softleg_control.ros.controller_node import NODE_NAME, ControllerNode

pytestmark = pytest.mark.ros

LIVE = settings(derandomize=True, database=None, deadline=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])

MS = 1_000_000                        # [ns]
NS = 1_000_000_000
COMMANDS = '/motor_displacement_controller/commands'
TIMEOUT = 20.0                        # [s] generous: the machine is shared
STATE_TIMEOUT = 30.0                  # [s] keeps the watchdog out of the way (one command per
#                                       joint state); the parameter test never sets it below:
MIN_STATE_TIMEOUT = 5.0
SEC_MIN, SEC_MAX = -2**31, 2**31 - 1  # builtin_interfaces/Time.sec is int32, nanosec uint32
T_MIN, T_MAX = SEC_MIN * NS, SEC_MAX * NS + NS - 1
LEGS = {
    'massless': [],
    'link_mass': [Parameter('leg.link_mass', value=0.15),
                  Parameter('leg.link_inertia', value=0.0015)],
}

CASES: Counter = Counter()
MESSAGES: Counter = Counter()
STATUSES: Counter = Counter()
OUTCOMES: Counter = Counter()        # (kind of change, accepted) of the parameter sets


@pytest.fixture(scope='module', autouse=True)
def report_case_counts(request):
    yield
    lines = [f'  {name}: {count} cases, {MESSAGES[name]} messages / parameter sets'
             for name, count in sorted(CASES.items())]
    lines.append('  statuses seen: ' + ', '.join(f'{Status(s).name} {n}'
                                                 for s, n in sorted(STATUSES.items())))
    lines.append('  parameter changes: ' + ', '.join(
        f'{kind} {"accepted" if ok else "refused"} {n}' for (kind, ok), n in sorted(
            OUTCOMES.items())))
    capture = request.config.pluginmanager.getplugin('capturemanager')
    with capture.global_and_fixture_disabled():
        print('\nfuzz cases per property (test_fuzz_controller_node):\n' + '\n'.join(lines))


class Live:
    """The controller node, a peer (joint states out, commands and states in), a mirror core."""

    def __init__(self, context, overrides):
        import rclpy
        self.executor = SingleThreadedExecutor(context=context)
        self.node = ControllerNode(context=context, parameter_overrides=[
            Parameter('state_timeout', value=STATE_TIMEOUT), *overrides])
        self.peer = rclpy.create_node('fuzz_controller_peer', context=context)
        for node in (self.node, self.peer):
            self.executor.add_node(node)
        self.publisher = self.peer.create_publisher(JointState, '/joint_states', 10)
        self.commands, self.states = [], []
        command_sub = self.peer.create_subscription(
            Float64MultiArray, COMMANDS, lambda m: self.commands.append(tuple(m.data)), 10)
        state_sub = self.peer.create_subscription(
            JointState, f'/{NODE_NAME}/state', self.states.append, 10)
        wait_for_matching(self.executor, [self.publisher, command_sub, state_sub], TIMEOUT)
        core = self.node.controller
        self.mirror = Controller(core.model, core.embedding, core.gains, core.joint_names)
        self.good = swing(core.model, 200)
        self.k = 0
        self.last_ns = None            # last stamp the controller accepted

    def send(self, names, positions, sec, nanosec):
        """Publish one joint state; check the command and state against the mirror's."""
        msg = JointState(name=list(names), position=[float(p) for p in positions])
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        t_ns = sec * NS + nanosec
        count, states = len(self.commands), len(self.states)
        self.publisher.publish(msg)
        assert spin_until(self.executor, lambda: len(self.commands) > count
                          and len(self.states) > states, TIMEOUT), f'no command at {t_ns} ns'
        assert len(self.commands) == count + 1 and len(self.states) == states + 1
        expected = self.mirror.step_joint_state(names, positions, t_ns)
        command, state = self.commands[-1], self.states[-1]
        gains = self.node.controller.gains
        assert command == expected.command, (names, positions, t_ns, expected)
        assert len(command) == len(JOINTS)
        assert all(math.isfinite(d) and abs(d) <= gains.max_displacement for d in command)
        status = dict(zip(state.name, state.position, strict=True))['status']
        assert status == float(expected.status)
        if expected.status is not Status.OK:
            assert command == (0.0, 0.0) and expected.reason
        if expected.status is not Status.BAD_INPUT and not (
                expected.status is Status.BAD_STAMP and t_ns == self.last_ns):
            self.last_ns = t_ns
        STATUSES[expected.status] += 1
        return expected

    def send_ns(self, names, positions, t_ns):
        return self.send(names, positions, *divmod(t_ns, NS))

    def next_good(self):
        x = self.good[self.k % len(self.good)]
        self.k += 1
        return x

    def close(self):
        for node in (self.node, self.peer):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()


@pytest.fixture(params=list(LEGS))
def live(request, ros_context):
    harness = Live(ros_context, LEGS[request.param])
    yield harness
    harness.close()


def clamp(t_ns):
    return min(max(t_ns, T_MIN), T_MAX)


LIVE_STAMPS = (0, 1, -1, T_MAX, T_MAX - 1, T_MIN, T_MIN + 1, NS, -NS)
stamp_specs = st.one_of(
    st.tuples(st.sampled_from(['repeat', 'forward', 'stale']), st.just(0)),
    st.tuples(st.just('back'), st.one_of(st.integers(1, 10**6), st.integers(1, 2**62))),
    st.tuples(st.just('absolute'), st.one_of(st.sampled_from(LIVE_STAMPS),
                                             st.integers(T_MIN, T_MAX))),
    # Not normalized: nanosec >= 1e9 (the node adds it as it is).
    st.tuples(st.just('raw'), st.tuples(st.integers(SEC_MIN, SEC_MAX - 5),
                                        st.integers(NS, 2**32 - 1))))
live_names = st.one_of(
    st.just(list(JOINTS)), st.just(list(reversed(JOINTS))), st.just([]),
    st.lists(st.one_of(st.sampled_from(JOINTS), other_names), max_size=4),
    st.permutations(list(JOINTS) + ['wheel']),
    # No NUL: a ROS string ends at the first one.
    st.lists(st.text(st.characters(blacklist_characters='\x00'), max_size=6), max_size=3))
live_events = st.lists(st.one_of(
    st.tuples(st.just('burst'), st.integers(1, 4)),
    st.tuples(st.just('raw'), live_names, st.lists(any_positions, max_size=4), stamp_specs),
    st.tuples(st.just('raw'), st.just(list(JOINTS)),
              st.tuples(any_positions, st.sampled_from(NON_FINITE)).map(list), stamp_specs),
    st.tuples(st.just('raw'), st.just(list(JOINTS)),
              st.lists(finite_positions, min_size=2, max_size=2), stamp_specs),
    st.tuples(st.just('stamp'), stamp_specs)), min_size=1, max_size=12)


def stamp_of(h, spec):
    """``(sec, nanosec)`` of a stamp spec, relative to the last accepted stamp."""
    kind, value = spec
    last = 0 if h.last_ns is None else h.last_ns
    if kind == 'raw':
        return value
    t_ns = {'repeat': last, 'forward': last + MS, 'back': last - value,
            'stale': last + int(h.node.controller.gains.state_timeout * 1.01e9) + 1,
            'absolute': value}[kind]
    return divmod(clamp(t_ns), NS)


@settings(LIVE, max_examples=20)
@given(stream=live_events)
def test_random_joint_states_over_dds_get_the_cores_bounded_commands(live, stream):
    h = live
    CASES['live stream: commands = core, finite, bounded'] += 1
    for event in stream:
        if event[0] == 'burst':
            for _ in range(event[1]):
                x = h.next_good()
                h.send_ns(JOINTS, x, clamp(0 if h.last_ns is None else h.last_ns + MS))
        elif event[0] == 'stamp':
            h.send(JOINTS, h.good[h.k % len(h.good)], *stamp_of(h, event[1]))
        else:
            _, names, positions, spec = event
            out = h.send(names, positions, *stamp_of(h, spec))
            if not input_valid(names, positions):
                assert out.status is Status.BAD_INPUT
        MESSAGES['live stream: commands = core, finite, bounded'] += (
            event[1] if event[0] == 'burst' else 1)
    # Control resumes: the filter restarts (a first sample, a clock jump back, or a stale gap
    # near the int32 bottom), then a good swing 1 ms apart is controlled normally.
    if h.last_ns is None:
        start = 0
    elif h.last_ns - NS >= T_MIN:
        start = h.last_ns - NS
    else:
        start = h.last_ns + int(h.node.controller.gains.state_timeout * 1.01e9) + 1
    for i in range(4):
        out = h.send_ns(JOINTS, h.next_good(), start + i * MS)
        if i == 0:
            assert out.status in (Status.FIRST_SAMPLE, Status.BAD_STAMP, Status.STALE), out
    MESSAGES['live stream: commands = core, finite, bounded'] += 4
    assert out.status is Status.OK and out.command != (0.0, 0.0), out


READ_ONLY = {'leg.mass': st.floats(0.1, 10.0), 'embedding_order': st.just(6),
             'robot': st.just('leg'), 'joint_state_topic': st.just('/other'),
             'joint_names': st.just(['a', 'b'])}
CHOICES = {'regulator': sorted(REGULATORS), 'energy_reference': list(ENERGY_REFERENCES)}
"""The string gains and their values; every other gain is a double."""
DOUBLE_GAINS = [name for name in GAIN_FIELDS if name not in CHOICES]


def valid_live_value(name):
    if name in CHOICES:
        return st.sampled_from(CHOICES[name])
    if name == 'state_timeout':
        return st.floats(MIN_STATE_TIMEOUT, 60.0)
    if name == 'amplitude_target':
        return st.sampled_from([0.0, 0.1, 0.2])   # each costs a normal-mode family once
    return valid_value(name)


def wrong_type(name):
    if name in CHOICES:
        return st.sampled_from([1, 2.5, True, [1.0]])
    return st.sampled_from([1, 0, True, 'high', [1.0]])


@st.composite
def parameter_change(draw):
    kind = draw(st.sampled_from(['valid', 'valid', 'invalid', 'wrong_type', 'read_only',
                                 'undeclared']))
    if kind == 'undeclared':             # refused by name (atomic sets only: rclpy's
        #                                  non-atomic set_parameters raises in process)
        return draw(st.sampled_from(['kpp', 'alpah', 'leg.masss', 'Kp'])), 1.0, kind
    if kind == 'read_only':
        name = draw(st.sampled_from(sorted(READ_ONLY)))
        return name, draw(READ_ONLY[name]), kind
    name = draw(st.sampled_from(list(GAIN_FIELDS)))
    if kind == 'valid':
        return name, draw(valid_live_value(name)), kind
    if kind == 'wrong_type':
        return name, draw(wrong_type(name)), kind
    value = draw(invalid_value(name).filter(
        lambda v: isinstance(v, str) if name in CHOICES else isinstance(v, float)))
    return name, value, kind


def type_ok(name, value):
    if name in CHOICES:
        return isinstance(value, str)
    return isinstance(value, float)


def core_verdict(gains, changes, model_check):
    """The gains the core makes of ``changes`` applied to ``gains``, or its error message."""
    try:
        candidate = replace(gains, **changes)
        model_check(candidate)
    except ParameterError as err:
        return None, str(err)
    return candidate, ''


@settings(LIVE, max_examples=50)
@given(changes=st.lists(parameter_change(), min_size=1, max_size=3,
                        unique_by=lambda c: c[0]), atomic=st.booleans())
def test_random_parameter_sets_valid_applied_invalid_refused_naming_the_parameter(
        live, changes, atomic):
    h = live
    CASES['live parameters: valid applied, invalid refused by name'] += 1
    MESSAGES['live parameters: valid applied, invalid refused by name'] += 1
    node, before = h.node, h.node.controller.gains
    declared = [c for c in changes if c[2] != 'undeclared']
    if not atomic and declared:
        changes = declared
    atomic = atomic or not declared
    parameters = [Parameter(name, value=value) for name, value, _ in changes]
    check = h.mirror.check_gains
    if atomic:
        result = node.set_parameters_atomically(parameters)
        OUTCOMES[('atomic ' + '+'.join(sorted({k for _, _, k in changes})),
                  result.successful)] += 1
        gain_changes = {n: v for n, v, _ in changes if n in GAIN_FIELDS}
        ok = (all(type_ok(n, v) for n, v in gain_changes.items())
              and not any(n in READ_ONLY or k == 'undeclared' for n, _, k in changes))
        expected, message = core_verdict(before, gain_changes, check) if ok else (None, '')
        if expected is None:
            assert not result.successful
            assert any(name in result.reason for name, _, _ in changes) or (
                'Wrong parameter type' in result.reason), result.reason
            assert node.controller.gains == before
        else:
            assert result.successful, (changes, result.reason)
            assert node.controller.gains == expected
    else:
        results = node.set_parameters(parameters)
        expected = before
        for (name, value, kind), result in zip(changes, results, strict=True):
            OUTCOMES[(kind, result.successful)] += 1
            if name in READ_ONLY:
                candidate, message = None, 'read-only'
            elif not type_ok(name, value):
                candidate, message = None, 'Wrong parameter type'
            else:
                candidate, message = core_verdict(expected, {name: value}, check)
            if candidate is None:
                assert not result.successful, (name, value)
                assert kind != 'valid' or 'energy_' in name or name.startswith('window_') or (
                    name == 'amplitude_target'), (name, value, result.reason)
                if message != 'Wrong parameter type':
                    assert name in result.reason, (name, value, result.reason)
            else:
                assert result.successful, (name, value, result.reason)
                expected = candidate
        assert node.controller.gains == expected
    h.mirror.gains = node.controller.gains
    assert asdict(node.controller.gains) == {
        name: node.get_parameter(name).value for name in GAIN_FIELDS}
    # The next good message gets the command of the core with the same gains.
    x = h.next_good()
    h.send_ns(JOINTS, x, 0 if h.last_ns is None else h.last_ns + MS)


def test_wrong_typed_parameter_is_refused_naming_it(live):
    before = live.node.controller.gains
    unnamed = []
    for name, value, expected in [('kp', 'high', 'double'), ('alpha', 1, 'double'),
                                  ('regulator', 2.5, 'string'),
                                  ('joint_names', 'joint1', 'string array')]:
        [result] = live.node.set_parameters([Parameter(name, value=value)])
        assert not result.successful and live.node.controller.gains == before
        if f'{name!r} of softleg_controller must be a {expected}, got' not in result.reason:
            unnamed.append((name, value, result.reason))
    assert not unnamed, unnamed
