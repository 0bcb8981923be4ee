"""The 60 s soak (``test/soak.py``): three processes in realtime, memory, loss, diagnostics, time.

Part of ``make realtime`` (about 80 s: 60 s of realtime, start-up and the bag's reading) and of
``make faults``; ``make soak`` runs the same for 10 minutes. One soak for the module.
"""

from __future__ import annotations

import pytest
from soak import report, soak

pytestmark = pytest.mark.realtime


@pytest.fixture(scope='module')
def figures(tmp_path_factory):
    figures = soak(60.0, warm_up=15.0, work=tmp_path_factory.mktemp('soak'))
    report(figures)
    return figures


def test_a_60_s_soak_meets_every_target(figures):
    assert figures['codes'] == {'controller': 0, 'recorder': 0, 'simulator': 0}
    assert figures['steps'] == 60_000
    assert figures['lost_per_topic'] == {'joint_states': 0, 'clock': 0, 'commands': 0,
                                         'controller_states': 0}
    assert figures['first_stamp_ns'] == 0
    # Growth over the 45 s after the warm-up, measured at load 9-16: simulator and controller
    # 0.0-0.1 MB, recorder 0.0-1.9 MB; the recorder grew 8.9 MB in 60 s while its executor
    # piled up a callback per message (node_main.spin_single)
    for name in ('simulator', 'controller', 'recorder'):
        assert figures['rss'][name]['growth_mb'] < 3.0, (name, figures['rss'][name])
    assert figures['steady'], figures['levels']
    # one status a second from each node over the 60 s (the timer is wall clock; generous)
    assert min(figures['statuses'].values()) >= 55, figures['statuses']
    assert abs(figures['sim_per_wall'] - 1) <= 0.005

