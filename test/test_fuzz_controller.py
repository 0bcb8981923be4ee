"""Property-based tests (hypothesis) of the controller core: any joint state stream, any gains.

Joint states of every shape (wrong, missing, duplicated, extra or no names; positions of any
length with NaN, +-inf, +-1e308, huge and tiny values; stamps negative, near 2**63, repeated,
going back, past ``state_timeout``), interleaved with a good swing, into
:meth:`Controller.step_joint_state` for the massless leg and the link-mass leg. The expected
status of each message comes from an independent model of the rules in the module docstring of
``softleg_control.control.controller`` (:func:`expected_kind`); the state claims are checked by
differential runs against controllers that never saw the messages the rules say are dropped, or
fresh ones seeded with the sample the rules say restarts the filter.

The profile is derandomized and database-less, so every run draws the same cases; the number
each property ran is printed at the end of the module (``-s`` not needed).
"""

from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import asdict, fields

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from softleg_control.control.controller import (
    ENERGY_REFERENCES,
    Controller,
    ControllerGains,
    Status,
)
from softleg_control.control.regulators import REGULATORS
from softleg_control.errors import ParameterError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel, LegParameters

settings.register_profile(
    'softleg-fuzz', derandomize=True, database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
FUZZ = settings.get_profile('softleg-fuzz')
FULL = os.environ.get('SOFTLEG_FUZZ') == 'full'
"""Every property's full count of examples (``make fuzz``); ``make test`` runs a third of them."""


def examples(count: int) -> int:
    """Examples of a property: ``count`` with :data:`FULL`, a third of it otherwise."""
    return count if FULL else count // 3

MS = 1_000_000                       # [ns]
JOINTS = ('joint1', 'joint2')
INT64_MAX = 2**63 - 1
GAIN_FIELDS = {spec.name: spec for spec in fields(ControllerGains)}
POSITIVE = ('velocity_cutoff_hz', 'max_displacement', 'state_timeout', 'min_knee_bend',
            'max_joint_angle')
STATELESS = tuple(sorted(name for name, law in REGULATORS.items() if law.memory == 0))
# amplitude_target != 0 costs a normal-mode family (0.05..1.3 s, cached per value): the stream
# properties draw it from these; the gains properties below draw any value.
AMPLITUDE_TARGETS = (0.0, 0.1)

CASES: Counter = Counter()           # property -> cases run
STATUSES: Counter = Counter()        # statuses the stream properties produced


@pytest.fixture(scope='module', autouse=True)
def report_case_counts(request):
    yield
    lines = [f'  {name}: {count} cases' for name, count in sorted(CASES.items())]
    lines.append('  statuses seen: ' + ', '.join(f'{Status(s).name} {n}'
                                                 for s, n in sorted(STATUSES.items())))
    capture = request.config.pluginmanager.getplugin('capturemanager')
    with capture.global_and_fixture_disabled():
        print('\nfuzz cases per property (test_fuzz_controller):\n' + '\n'.join(lines))
    if len(CASES) == 7:                  # the whole module ran: every status was reached
        # but BAD_STATE: a joint stream reaches it no more since absurd positions are bad input
        # (the model refusing a derived quantity is test_controller's embedding-failure test).
        assert set(STATUSES) == set(Status) - {Status.BAD_STATE}, STATUSES


MODELS = {
    'massless': LegModel(),
    'link_mass': LegModel(LegParameters(link_mass=0.15, link_inertia=0.0015)),
}


@pytest.fixture(scope='module', params=list(MODELS))
def leg(request):
    """``(model, embedding)`` of each leg, the embedding fitted once per module."""
    model = MODELS[request.param]
    return model, fit_embedding(model, 4, 0.35)


def swing(model, n):
    """Joint angles of a small swing around the equilibrium, one per ms."""
    r_star = model.equilibrium_radius()
    return [model.polar_to_joint(0.05 * math.sin(4.9e-3 * i) + 0.01,
                                 r_star - 0.002 * math.cos(9.8e-3 * i)) for i in range(n)]


# ----------------------------------------------------------------------------- strategies

EXTREMES = (1e308, -1e308, 1.7976931348623157e308, 1e300, -1e300, 1e20, -1e20, 1e6, -1e6,
            1e-300, -1e-300, 5e-324, 0.0, -0.0, math.pi, -math.pi, 10.0)
NON_FINITE = (math.nan, math.inf, -math.inf)

finite_positions = st.one_of(st.sampled_from(EXTREMES),
                             st.floats(-10.0, 10.0),
                             st.floats(allow_nan=False, allow_infinity=False))
any_positions = st.one_of(finite_positions, st.sampled_from(NON_FINITE),
                          st.floats(allow_nan=True, allow_infinity=True))
other_names = st.sampled_from(['wheel', 'joint3', 'Joint1', 'joint1 ', '', 'joint_1'])
names_strategy = st.one_of(
    st.just(list(JOINTS)), st.just(list(reversed(JOINTS))), st.just([]),
    st.lists(st.one_of(st.sampled_from(JOINTS), other_names), max_size=5),
    st.permutations(list(JOINTS) + ['wheel']),
    st.lists(st.text(max_size=6), max_size=4))

STAMP_EXTREMES = (0, 1, -1, INT64_MAX, INT64_MAX - 1, -2**63, 2**62, -2**62,
                  (2**31 - 1) * 10**9 + 999_999_999, -(2**31) * 10**9)

# A stamp relative to the last accepted one ('forward' stays within state_timeout, 'stale' is
# past it), or absolute.
stamp_specs = st.one_of(
    st.tuples(st.sampled_from(['repeat', 'forward', 'stale']), st.just(0)),
    st.tuples(st.just('back'), st.one_of(st.integers(1, 10**6), st.integers(1, 2**64))),
    st.tuples(st.just('absolute'), st.one_of(st.sampled_from(STAMP_EXTREMES),
                                             st.integers(-2**63, INT64_MAX))))

good_event = st.tuples(st.just('burst'), st.integers(1, 8))    # of good samples
# Any names and positions (mostly malformed, sometimes valid by chance), any stamp.
raw_event = st.tuples(st.just('raw'), names_strategy,
                      st.lists(any_positions, max_size=5), stamp_specs)
# The right joints in any order with a bad position of one of them, or a length mismatch.
malformed_event = st.one_of(
    st.tuples(st.just('raw'), st.just(list(JOINTS)),
              st.tuples(any_positions, st.sampled_from(NON_FINITE)).map(list), stamp_specs),
    st.tuples(st.just('raw'), st.permutations(list(JOINTS) + ['wheel']),
              st.lists(finite_positions, min_size=0, max_size=5).filter(lambda p: len(p) != 3),
              stamp_specs),
    st.tuples(st.just('raw'), st.just(['joint1', 'joint2', 'joint1']),
              st.lists(finite_positions, min_size=3, max_size=3), stamp_specs))
# The right joints with finite positions (outliers included) and any stamp.
outlier_event = st.tuples(st.just('raw'), st.just(list(JOINTS)),
                          st.lists(finite_positions, min_size=2, max_size=2), stamp_specs)
# A good sample with a bad stamp.
good_bad_stamp_event = st.tuples(st.just('stamp'), stamp_specs)

events = st.lists(st.one_of(good_event, good_event, raw_event, malformed_event, outlier_event,
                            good_bad_stamp_event), min_size=1, max_size=25).map(
    lambda evs: [e for ev in evs for e in ([('good',)] * ev[1] if ev[0] == 'burst' else [ev])])


def valid_value(name):
    """Values of gain ``name`` that pass its own rules (range, and > 0 where required)."""
    low, high = GAIN_FIELDS[name].metadata['range']
    inner = st.floats(low, high, exclude_min=name in POSITIVE or name == 'window_upper',
                      exclude_max=name == 'window_lower')
    edges = [v for v in (low, high)
             if not (v == 0.0 and (name in POSITIVE or name in ('window_lower', 'window_upper')))]
    return st.one_of(inner, st.sampled_from(edges)) if edges else inner


@st.composite
def valid_gains_kwargs(draw, amplitudes=None):
    """Keyword arguments of a valid :class:`ControllerGains` (every field drawn)."""
    kwargs = {}
    for name in GAIN_FIELDS:
        if name in ('regulator', 'energy_lower', 'energy_upper', 'amplitude_target',
                    'energy_reference'):
            continue   # drawn below, or (energy_reference) the default absolute band
        kwargs[name] = draw(valid_value(name))
    low = draw(st.floats(0.0, 1e4, exclude_max=True))
    kwargs['energy_lower'] = low
    kwargs['energy_upper'] = draw(st.floats(low, 1e4, exclude_min=True))
    kwargs['amplitude_target'] = draw(valid_value('amplitude_target') if amplitudes is None
                                      else st.sampled_from(amplitudes))
    kwargs['regulator'] = draw(st.sampled_from(sorted(REGULATORS)))
    return kwargs


@st.composite
def stream_gains(draw, regulators=None):
    """Gains for a stream: the defaults with one regulator, or every field drawn."""
    regulators = sorted(REGULATORS) if regulators is None else regulators
    regulator = draw(st.sampled_from(regulators))
    if draw(st.booleans()):
        kwargs = draw(valid_gains_kwargs(AMPLITUDE_TARGETS))
        kwargs['regulator'] = regulator
        # The swing's joints reach 1.2 rad: a bound above pi keeps the good samples good.
        kwargs['max_joint_angle'] = draw(st.floats(math.pi, 1e3))
        return ControllerGains(**kwargs)
    return ControllerGains(regulator=regulator)


def controller(model, embedding, gains):
    """A controller, or None when the model refuses the gains (amplitude target unreachable)."""
    try:
        return Controller(model, embedding, gains)
    except ParameterError as err:
        assert gains.amplitude_target != 0.0 and 'amplitude_target' in str(err), err
        return None


# ----------------------------------------------------------------------------- the rules


def input_valid(names, positions, bound=2.0 * math.pi):
    """Whether a joint state passes input validation (the docstring's BAD_INPUT rules).

    ``bound``: the gains' ``max_joint_angle`` [rad].
    """
    if len(names) != len(positions):
        return False
    if any(list(names).count(joint) != 1 for joint in JOINTS):
        return False
    values = [positions[list(names).index(joint)] for joint in JOINTS]
    return all(math.isfinite(v) and abs(v) <= bound for v in values)


def expected_kind(valid, t_ns, last_ns, timeout):
    """What the rules say a message does: ``(status or 'advance', whether it seeds the filter)``.

    ``'advance'`` is OK, SINGULAR or BAD_STATE (the state is advanced in each case).
    """
    if not valid:
        return Status.BAD_INPUT, False
    if last_ns is None:
        return Status.FIRST_SAMPLE, True
    if t_ns == last_ns:
        return Status.BAD_STAMP, False
    if t_ns < last_ns:
        return Status.BAD_STAMP, True
    if (t_ns - last_ns) * 1e-9 > timeout:
        return Status.STALE, True
    return 'advance', False


class Stream:
    """Turns drawn events into concrete joint states, tracking the last accepted stamp."""

    def __init__(self, model, gains, start_ns):
        self.good = swing(model, 64)
        self.k = 0
        self.gains = gains
        self.start_ns = start_ns
        self.last_ns = None

    def stamp(self, spec):
        kind, value = spec
        last = self.start_ns if self.last_ns is None else self.last_ns
        timeout_ns = self.gains.state_timeout * 1e9
        if kind == 'repeat':
            return last
        if kind == 'forward':
            return last + max(1, min(MS, int(timeout_ns * 0.5)))
        if kind == 'stale':
            return last + int(timeout_ns * 1.01) + 1
        if kind == 'back':
            return last - value
        return value

    def message(self, event):
        """``(names, positions, t_ns)`` of ``event`` (a good one advances the swing)."""
        if event[0] == 'good':
            x = self.good[self.k % len(self.good)]
            self.k += 1
            names, positions = list(JOINTS), list(x)
            t_ns = (self.start_ns if self.last_ns is None else self.last_ns + MS)
        elif event[0] == 'stamp':
            names, positions = list(JOINTS), list(self.good[self.k % len(self.good)])
            t_ns = self.stamp(event[1])
        else:
            _, names, positions, spec = event
            t_ns = self.stamp(spec)
        return names, positions, t_ns

    def expect(self, names, positions, t_ns):
        kind, seeds = expected_kind(
            input_valid(names, positions, self.gains.max_joint_angle), t_ns, self.last_ns,
            self.gains.state_timeout)
        if kind is not Status.BAD_INPUT and not (kind is Status.BAD_STAMP and not seeds):
            self.last_ns = t_ns
        return kind, seeds


def check_output(out, gains, t_ns):
    """The invariants of every output."""
    assert out.t_ns == t_ns
    assert isinstance(out.status, Status)
    assert isinstance(out.command, tuple) and len(out.command) == len(JOINTS)
    for d in out.command:
        assert isinstance(d, float) and math.isfinite(d), out
        assert -gains.max_displacement <= d <= gains.max_displacement, out
    if out.status is Status.OK:
        assert out.reason == ''
    else:
        assert out.command == (0.0, 0.0) and out.safe, out
        assert isinstance(out.reason, str) and out.reason.strip(), out
    STATUSES[out.status] += 1


def same_output(a, b):
    """Equal outputs, NaN equal to NaN (every field: status, reason, command, state)."""
    da, db = asdict(a), asdict(b)
    da.pop('t_ns'), db.pop('t_ns')

    def same(x, y):
        if isinstance(x, tuple):
            return len(x) == len(y) and all(same(u, v) for u, v in zip(x, y, strict=True))
        if isinstance(x, float) and isinstance(y, float):
            return x == y or (math.isnan(x) and math.isnan(y))
        return x == y

    return all(same(da[key], db[key]) for key in da)


start_stamps = st.one_of(st.just(0), st.sampled_from(STAMP_EXTREMES[:8]),
                         st.integers(-2**63, INT64_MAX))


# ----------------------------------------------------------------------------- properties


@settings(FUZZ, max_examples=examples(250))
@given(gains=stream_gains(), start_ns=start_stamps, stream=events)
def test_any_joint_state_stream_gives_bounded_finite_commands_and_the_expected_status(
        leg, gains, start_ns, stream):
    model, embedding = leg
    sut = controller(model, embedding, gains)
    if sut is None:
        return
    CASES['any stream: invariants and status'] += 1
    s = Stream(model, gains, start_ns)
    for event in stream:
        names, positions, t_ns = s.message(event)
        kind, seeds = s.expect(names, positions, t_ns)
        out = sut.step_joint_state(names, positions, t_ns)
        check_output(out, gains, t_ns)
        if kind == 'advance':
            assert out.status in (Status.OK, Status.SINGULAR, Status.BAD_STATE), out
        else:
            assert out.status is kind, (out, kind)
            if kind is Status.BAD_STAMP:
                assert ('clock jumped back' in out.reason) is seeds, out.reason


@settings(FUZZ, max_examples=examples(250))
@given(gains=stream_gains(), start_ns=start_stamps, stream=events)
def test_the_compiled_step_is_the_python_step_bit_for_bit(leg, gains, start_ns, stream):
    # The compiled step (softleg_control.control.kernels, the leg's in models/leg_kernels.py)
    # does the Python step's operations in its order and declines every sample it cannot
    # control normally to the Python code: on any stream every output equals that of the
    # Python-only controller, every field (the repr of a float round-trips it exactly, -0.0
    # and NaN included): so is the filter state each keeps, which every later output reads.
    model, embedding = leg
    sut = controller(model, embedding, gains)
    if sut is None:
        return
    python = Controller(model, embedding, gains, compiled=False)
    assert sut.kernel is not None and not python.compiled   # every law has its compiled twin
    assert sut.compiled is (sut.projection is None)   # a projected PD term runs in Python
    CASES['compiled = Python, bit for bit' + (' (compiled)' if sut.compiled else '')] += 1
    s = Stream(model, gains, start_ns)
    for event in stream:
        names, positions, t_ns = s.message(event)
        s.expect(names, positions, t_ns)
        out = sut.step_joint_state(names, positions, t_ns)
        assert repr(out) == repr(python.step_joint_state(names, positions, t_ns))


@settings(FUZZ, max_examples=examples(250))
@given(gains=stream_gains(), start_ns=start_stamps, stream=events)
def test_dropped_messages_leave_the_state_unchanged(leg, gains, start_ns, stream):
    # BAD_INPUT and a repeated stamp leave the state unchanged: a controller that never saw
    # those messages gives the same output, every field, for every other message.
    model, embedding = leg
    sut = controller(model, embedding, gains)
    if sut is None:
        return
    oracle = Controller(model, embedding, gains)
    CASES['dropped messages: state unchanged'] += 1
    s = Stream(model, gains, start_ns)
    for event in stream:
        names, positions, t_ns = s.message(event)
        kind, seeds = s.expect(names, positions, t_ns)
        out = sut.step_joint_state(names, positions, t_ns)
        check_output(out, gains, t_ns)
        if kind is Status.BAD_INPUT or (kind is Status.BAD_STAMP and not seeds):
            assert out.status is kind
            continue
        expected = oracle.step_joint_state(names, positions, t_ns)
        assert same_output(out, expected), (out, expected)


@settings(FUZZ, max_examples=examples(250))
@given(gains=stream_gains(STATELESS), start_ns=start_stamps, stream=events)
def test_a_restarted_filter_forgets_everything_before(leg, gains, start_ns, stream):
    # FIRST_SAMPLE, a clock jump back and STALE seed the filter from the sample: from there on
    # the controller is a fresh one whose first sample that was (stateless regulators; a law
    # with state, the adaptive one's integral, keeps it by design).
    model, embedding = leg
    sut = controller(model, embedding, gains)
    if sut is None:
        return
    CASES['restarted filter: like a fresh controller'] += 1
    s = Stream(model, gains, start_ns)
    fresh = None
    for event in stream:
        names, positions, t_ns = s.message(event)
        kind, seeds = s.expect(names, positions, t_ns)
        out = sut.step_joint_state(names, positions, t_ns)
        check_output(out, gains, t_ns)
        if seeds:
            fresh = Controller(model, embedding, gains)
            first = fresh.step_joint_state(names, positions, t_ns)
            assert first.status is Status.FIRST_SAMPLE and out.status is kind
            assert out.command == first.command == (0.0, 0.0)
        elif fresh is not None:
            expected = fresh.step_joint_state(names, positions, t_ns)
            assert same_output(out, expected), (out, expected)


@settings(FUZZ, max_examples=examples(150))
@given(gains=stream_gains(), bad=st.lists(st.one_of(malformed_event, good_bad_stamp_event
                                                    .filter(lambda e: e[1][0] == 'repeat')),
                                          min_size=1, max_size=10))
def test_good_swing_after_dropped_messages_is_controlled_normally(leg, gains, bad):
    # Malformed messages and repeated stamps in the middle of a good swing: every good message
    # after them gets the command it gets without them, and the swing (inside the leg's reach,
    # within state_timeout) gets normal (OK) commands after the first sample.
    model, embedding = leg
    gains = ControllerGains(**{**asdict(gains), 'state_timeout': 0.1, 'min_knee_bend': 0.1,
                               'velocity_cutoff_hz': 20.0})
    sut = controller(model, embedding, gains)
    if sut is None:
        return
    clean = Controller(model, embedding, gains)
    CASES['good swing after dropped messages: OK'] += 1
    good = swing(model, 10)
    t = [i * MS for i in range(len(good))]
    for i, x in enumerate(good[:5]):
        assert same_output(sut.step_joint_state(JOINTS, x, t[i]), clean.step(x, t[i]))
    for event in bad:
        if event[0] == 'stamp':
            out = sut.step_joint_state(JOINTS, good[4], t[4])
            assert out.status is Status.BAD_STAMP
        else:
            out = sut.step_joint_state(event[1], event[2], t[4] + 1)
            assert out.status is Status.BAD_INPUT
        check_output(out, gains, out.t_ns)
    for i, x in enumerate(good[5:], start=5):
        out = sut.step_joint_state(list(reversed(JOINTS)), list(reversed(x)), t[i])
        assert same_output(out, clean.step(x, t[i]))
        assert out.status is Status.OK, out


# ----------------------------------------------------------------------------- gains


@settings(FUZZ, max_examples=examples(400))
@given(kwargs=valid_gains_kwargs())
def test_valid_gains_construct(kwargs):
    CASES['valid gains construct'] += 1
    gains = ControllerGains(**kwargs)
    for name, value in kwargs.items():
        assert getattr(gains, name) == value
        if name != 'regulator':
            assert type(getattr(gains, name)) is float
    assert ControllerGains.from_parameters({**kwargs, 'robot': 'leg'}) == gains


def out_of_range(name):
    low, high = GAIN_FIELDS[name].metadata['range']
    below = st.one_of(st.floats(max_value=low, exclude_max=True, allow_infinity=False),
                      st.just(math.nextafter(low, -math.inf)))
    above = st.one_of(st.floats(min_value=high, exclude_min=True, allow_infinity=False),
                      st.just(math.nextafter(high, math.inf)))
    return st.one_of(below, above)


def invalid_value(name):
    """Values gain ``name`` refuses on its own (whatever the other fields)."""
    if name == 'energy_reference':
        return st.one_of(st.text(max_size=12).filter(lambda s: s not in ENERGY_REFERENCES),
                         st.sampled_from([None, 0, 'Absolute', ['absolute']]))
    if name == 'regulator':
        return st.one_of(st.text(max_size=12).filter(lambda s: s not in REGULATORS),
                         st.sampled_from([None, 0, 1.5, b'bang_bang', 'Bang_bang',
                                          ' bang_bang', ['bang_bang'], {}, {'bang_bang'}]))
    values = [out_of_range(name), st.sampled_from(NON_FINITE),
              st.sampled_from(['1.0', None, True, False, [1.0], (1.0,), 1j, {}])]
    if name in POSITIVE or name in ('window_lower', 'window_upper'):
        values.append(st.sampled_from([0.0, -0.0, 0]))
    return st.one_of(values)


@settings(FUZZ, max_examples=examples(400))
@given(data=st.data(), kwargs=valid_gains_kwargs(), name=st.sampled_from(list(GAIN_FIELDS)))
def test_invalid_gain_raises_parameter_error_naming_it(data, kwargs, name):
    CASES['invalid gain: ParameterError naming it'] += 1
    value = data.draw(invalid_value(name), label='value')
    with pytest.raises(ParameterError) as err:
        ControllerGains(**{**kwargs, name: value})
    assert str(err.value).startswith(f'{name} must '), str(err.value)


@settings(FUZZ, max_examples=examples(200))
@given(kwargs=valid_gains_kwargs(), low=st.floats(0.0, 1e4), below=st.floats(0.0, 1e4))
def test_empty_energy_band_raises_naming_both_ends(kwargs, low, below):
    CASES['E- >= E+: ParameterError naming both'] += 1
    upper = min(low, below)              # E+ <= E-, both in range
    with pytest.raises(ParameterError, match='energy_lower must be < energy_upper') as err:
        ControllerGains(**{**kwargs, 'energy_lower': low, 'energy_upper': upper})
    assert repr(low) in str(err.value) and repr(upper) in str(err.value)


# ----------------------------------------------------------------------------- found bugs


@pytest.mark.parametrize('outlier', [(1e308, -1e308), (1e308, None), (None, -1e307),
                                     (7.0, None), (None, -6.3)])
def test_an_absurd_finite_joint_state_is_bad_input_and_control_goes_on(leg, outlier):
    # Found by this file: one finite but absurd sample (1e308 rad) overflowed the velocity
    # filter to inf and, one sample later, NaN for good. Positions beyond max_joint_angle
    # (2 pi) are refused as bad input, the state untouched: the next good sample is controlled
    # exactly as if the outlier had never come.
    model, embedding = leg
    c, clean = Controller(model, embedding), Controller(model, embedding)
    good = swing(model, 20)
    for i, x in enumerate(good[:10]):
        c.step(x, i * MS)
        clean.step(x, i * MS)
    x = good[10]
    bad = tuple(x[j] if v is None else v for j, v in enumerate(outlier))
    out = c.step(bad, 10 * MS)
    assert out.status is Status.BAD_INPUT and 'max_joint_angle' in out.reason
    for i, x in enumerate(good[10:], start=10):
        assert same_output(c.step(x, i * MS), clean.step(x, i * MS))
