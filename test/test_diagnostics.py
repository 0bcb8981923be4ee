"""The deadline counters of softleg_control.diagnostics on synthetic event sequences (no ROS)."""

import math

import numpy as np
import pytest

from softleg_control.diagnostics import (
    DurationHistogram,
    LoopStatistics,
    StateStatistics,
)
from softleg_control.errors import ParameterError

P = 1_000_000   # 1 kHz period [ns]
T0 = 5_000_000_000   # wall time of the first state [ns]


def run(answers, ticks=100, lateness=lambda k: 0):
    """The report of states k = 0..ticks-1 published at T0 + k P + lateness(k).

    ``answers(k)``: arrival offsets [ns], after that publication, of the commands arriving in
    state k's window.
    """
    stats = LoopStatistics(P)
    for k in range(ticks):
        published = T0 + k * P + lateness(k)
        stats.published(published, k * P)
        for offset in answers(k):
            stats.command_received(published + offset)
    return stats.report(T0 + ticks * P)


def test_every_state_answered_in_time_is_fresh_with_its_age():
    report = run(lambda k: [200_000 + 1000 * (k % 7)])
    assert (report.ticks, report.fresh_commands, report.late_commands,
            report.missing_commands) == (100, 99, 0, 0)
    ages = [0.2 + 0.001 * (k % 7) for k in range(99)]
    # quantiles are the upper edge of their 10 us bin, capped by the largest value: all the
    # ages (200..206 us) share one bin
    assert report.command_age_p50_ms == pytest.approx(max(ages))
    assert report.command_age_p99_ms == pytest.approx(max(ages))
    assert report.command_age_max_ms == pytest.approx(max(ages))
    assert report.fresh_share == 1.0
    assert (report.overruns, report.wall_lag_ms, report.tick_lateness_p99_ms) == (0, 0.0, 0.0)


def test_a_controller_skipping_every_tenth_state_gives_ten_percent_missing():
    report = run(lambda k: [] if k % 10 == 9 else [300_000], ticks=1001)
    assert report.ticks - 1 == 1000
    assert report.missing_commands == 100
    assert report.fresh_commands == 900
    assert report.late_commands == 0


def test_a_stall_answered_from_a_queue_counts_the_backlog_late_with_its_ages():
    # states 10..14 get no answer in their windows; in window 15 the controller answers the
    # five of them, oldest first, then state 15 itself
    def answers(k):
        if 10 <= k < 15:
            return []
        if k == 15:
            return [100_000 * (i + 1) for i in range(6)]
        return [50_000]

    report = run(answers, ticks=30)
    assert (report.fresh_commands, report.late_commands, report.missing_commands) == (24, 5, 0)
    # the late ages: answer i (i = 0..4) of state 10 + i arrives at 15 P + (i + 1) 0.1 ms
    late_ages = [(15 - (10 + i)) * 1.0 + 0.1 * (i + 1) for i in range(5)]
    assert report.command_age_max_ms == pytest.approx(max(late_ages))


def test_a_stall_with_the_newest_state_only_leaves_the_skipped_ones_missing():
    report = run(lambda k: [] if 10 <= k < 15 else [50_000], ticks=30)
    assert (report.fresh_commands, report.late_commands, report.missing_commands) == (24, 0, 5)


def test_a_pipelined_answer_in_the_next_window_counts_late():
    # state k's answer comes 1.2 periods later, in state k+1's window, before state k+1's own
    # answer; state k+1's answer never comes: alternating states are answered late
    def answers(k):
        return [] if k % 2 == 0 else [200_000]

    report = run(answers, ticks=11)
    # windows 0, 2, 4, 6, 8 are empty; 1, 3, ... hold one command: taken as fresh
    assert (report.fresh_commands, report.late_commands, report.missing_commands) == (5, 0, 5)

    def two(k):
        return [] if k % 2 == 0 else [200_000, 300_000]

    report = run(two, ticks=11)
    assert (report.fresh_commands, report.late_commands, report.missing_commands) == (5, 5, 0)
    assert report.command_age_max_ms == pytest.approx(1.2)


def test_late_ticks_count_overruns_and_the_wall_lag():
    lateness = {20: 300_000, 21: 1_000_000, 22: 2_500_000}
    report = run(lambda k: [100_000], ticks=23, lateness=lambda k: lateness.get(k, 0))
    assert report.overruns == 2
    assert report.wall_lag_ms == pytest.approx(2.5)
    assert report.sim_time_s == pytest.approx(22 * 1e-3)
    assert report.wall_time_s == pytest.approx(23 * 1e-3)
    assert report.tick_lateness_p99_ms == pytest.approx(2.5)
    assert report.tick_lateness_p50_ms == pytest.approx(0.01)   # 0 ns: the first bin's edge


def test_commands_before_the_first_state_and_timeouts():
    stats = LoopStatistics(P)
    stats.command_received(T0 - 10)
    stats.published(T0, 0)
    stats.command_timeout()
    stats.command_timeout()
    report = stats.report(T0)
    assert (report.ticks, report.fresh_commands, report.missing_commands,
            report.command_timeouts) == (1, 0, 0, 2)
    assert math.isnan(report.command_age_p50_ms) and math.isnan(report.fresh_share)


def test_key_values_name_every_required_key():
    keys = dict(run(lambda k: [100_000], ticks=3).key_values())
    for key in ('ticks', 'fresh_commands', 'late_commands', 'missing_commands',
                'command_age_p50_ms', 'command_age_p99_ms', 'wall_lag_ms', 'command_timeouts'):
        assert key in keys
    assert keys['ticks'] == '3' and keys['fresh_commands'] == '2'
    assert float(keys['command_age_p50_ms']) == pytest.approx(0.1)


def test_histogram_quantiles_match_numpy_to_the_resolution():
    rng = np.random.default_rng(1)
    values = rng.exponential(400_000, 5000).astype(int)
    hist = DurationHistogram(resolution_ns=10_000, limit_ns=1_000_000)
    for v in values:
        hist.add(int(v))
    for q in (0.5, 0.9, 0.99, 1.0):
        exact = np.quantile(values, q, method='inverted_cdf')
        if exact < 1_000_000:
            assert exact <= hist.quantile(q) <= exact + 10_000
        else:   # in the overflow bin: the maximum
            assert hist.quantile(q) == values.max()
    assert hist.count == 5000 and hist.max_ns == values.max()
    with pytest.raises(ParameterError, match='resolution_ns'):
        DurationHistogram(resolution_ns=0)
    with pytest.raises(ParameterError, match='period_ns'):
        LoopStatistics(0)


def test_controller_counters_drop_gaps_and_restarts():
    stats = StateStatistics()
    stamps = [0, 1, 2, 3, 5, 6, 10, 11, 0, 1, 2]   # gaps of 1 and 3; a restart at 0
    for i, k in enumerate(stamps):
        stats.handled(k * P, k * P + (P if i == 6 else 0), latency_ns=40_000 + i,
                      safe=i == 4)
    report = stats.report()
    assert report.states == len(stamps)
    assert report.dropped_states == 1 + 3
    assert report.safe_commands == 1
    assert report.state_age_p99_ms == pytest.approx(1.0)
    assert report.state_age_p50_ms == pytest.approx(0.01)   # 0 ns: the first bin's edge
    assert report.latency_max_ms == pytest.approx((40_000 + 10) * 1e-6)
    # all latencies in one 1 us bin: its edge capped by the maximum
    assert report.latency_p50_ms == report.latency_max_ms


def test_a_bags_diagnostics_are_read_back_and_tabled(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from softleg_control.bags.reading import load_diagnostics
    from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter
    from softleg_control.tools.analyze_cli import format_diagnostics
    from softleg_control.topics import DIAGNOSTICS

    def array(t_s, ticks):
        msg = DiagnosticArray(status=[
            DiagnosticStatus(name='softleg_simulator', values=[
                KeyValue(key='ticks', value=str(ticks)),
                KeyValue(key='wall_lag_ms', value='0.5')]),
            DiagnosticStatus(name='softleg_controller', values=[
                KeyValue(key='states', value=str(ticks - 1))])])
        msg.header.stamp.sec = t_s
        return serialize_message(msg)

    with BagWriter(tmp_path / 'bag') as bag:
        writer = bag.add_topic(DIAGNOSTICS, KNOWN_TOPICS[DIAGNOSTICS])
        for second in (1, 2):
            writer.write(array(second, 1000 * second + 1), 0)
    statuses = load_diagnostics(tmp_path / 'bag')
    assert statuses['softleg_simulator'] == [
        (1_000_000_000, {'ticks': '1001', 'wall_lag_ms': '0.5'}),
        (2_000_000_000, {'ticks': '2001', 'wall_lag_ms': '0.5'})]   # bag time = header stamp
    assert statuses['softleg_controller'][-1][1] == {'states': '2000'}
    table = format_diagnostics(['run1', 'run2'], [statuses, {}])
    lines = table.splitlines()
    assert lines[0].split() == ['softleg_simulator', 'run1', 'run2']
    assert lines[1].split() == ['ticks', '2001', '-']   # the last status: the run's totals
    assert 'softleg_controller' in table and lines[2].split() == ['wall_lag_ms', '0.5', '-']
    with BagWriter(tmp_path / 'none') as bag:
        bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
    assert load_diagnostics(tmp_path / 'none') == {}
