"""The quadruped report's verdicts can fail, and its section says which check did.

That its figures of a run are the analysis' is test_quadruped_analysis.py's (its heave run).
"""

from __future__ import annotations

import math
from dataclasses import replace

from report.paper_report import replace_between
from report.quadruped_report import (
    BEGIN,
    END,
    ModeResult,
    PushResult,
    section,
)

GOOD = ModeResult(mode='heave', coordinate='z', unit='m', target=0.01, reached_at=2.2,
                  held_min=0.0097, held_max=0.0101, held=True, period=0.4950,
                  exact_period=0.4956, deviations={'x': (5e-5, 1e-4), 'psi': (8e-6, 1e-4)},
                  min_normal_force=23.6, slip=4e-5, friction_ratio=0.05, duration=35.0)


def test_each_check_can_fail():
    assert GOOD.verdict
    failing = {
        'reached': replace(GOOD, reached_at=math.nan, held=False),
        'held': replace(GOOD, held=False),
        'period': replace(GOOD, period=0.4956 * 1.03),           # 3 % > 2 %
        'manifold': replace(GOOD, deviations={'x': (2e-4, 1e-4), 'psi': (0.0, 1e-4)}),
        'lift-off': replace(GOOD, min_normal_force=0.0),
        'slip': replace(GOOD, slip=1e-3),
    }
    for name, result in failing.items():
        assert not result.verdict, name


def test_section_names_the_failure_and_replaces_only_its_block(tmp_path):
    creeping = replace(GOOD, mode='pitch', coordinate='psi', unit='rad', target=0.02,
                       slip=2.07e-3)
    pushes = [PushResult('heave', (0.0, 20.0, 0.05), 0.12, 1.5, 20.0, 5e-5),
              PushResult('pitch', (5.0, 0.0, 0.1), 0.3, math.nan, 20.0, 5e-5)]
    text = section([GOOD, creeping], tmp_path / 'docs' / 'figures', tmp_path / 'REPORT.md',
                   35.0, 'headless', pushes)
    assert 'Not every check passes: pitch' in text
    assert 'drift 2.07 mm in 35 s (59 um/s)' in text
    rows = [line for line in text.splitlines() if line.startswith('| heave |')
            or line.startswith('| pitch |')]
    assert rows[0].endswith('| yes |') and rows[1].endswith('| **no** |')    # the modes
    assert rows[2].endswith('| yes |') and rows[3].endswith('| **no** |')    # the pushes
    assert '](docs/figures/trajectories.png)' in text
    report = 'intro\n' + replace_between('', BEGIN, END, 'PLACEHOLDER\n') + 'outro\n'
    updated = replace_between(report, BEGIN, END, text)
    assert updated.startswith('intro\n') and updated.rstrip().endswith('outro')
    assert 'PLACEHOLDER' not in updated and updated.count(BEGIN) == 1
