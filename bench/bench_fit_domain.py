"""The fit domain from the task: the link-mass leg with the node's defaults, on its manifold.

Issue 20 item 4. The simulated leg and the controller's model both have links of 0.15 kg and
0.0015 kg m^2 (``--set leg.link_mass=0.15 --set leg.link_inertia=0.0015``), everything else
the defaults (band ``[21, 22] J``), ``ideal`` profile, alpha 0.5 N m, 20 s, headless
``softleg-experiment``. For the fit domain from the task (``embedding_amplitude`` 0: 1.3 x the
swing of ``E+``) and the former fixed 0.5 rad and 0.35 rad: the RMS over the steady state (the
last third) of ``r - X_true(theta, theta_dot)``, the distance to the leg's true manifold
(order-6 embedding over 0.35 rad, as ``report/links_report.py``). Target: <= 0.3 mm with the
defaults.

Usage: ``python bench/bench_fit_domain.py``.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import verdict

from softleg_control.bags.reading import load_run
from softleg_control.bags.runs import state_series
from softleg_control.bags.signals import steady_mask
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel, LegParameters
from softleg_sim.tools.experiment_cli import main as experiment

LINKS = LegParameters(link_mass=0.15, link_inertia=0.0015)
TARGET = 0.3e-3
"""Largest RMS distance [m] to the true manifold with the defaults."""
DOMAINS = (0.0, 0.5, 0.35)
"""``embedding_amplitude`` values [rad] run (0: from the task)."""


def distance(bag: Path, truth) -> float:
    """RMS of ``r - X_true(theta, theta_dot)`` [m] over the steady state of a recorded run."""
    run = load_run(bag)
    series = state_series(run, LegModel(LINKS), modal=0)
    steady = steady_mask(run.t)
    gap = series.r[steady] - truth(series.theta[steady], series.theta_dot[steady])[0]
    return math.sqrt(float(np.mean(gap ** 2)))


def main() -> int:
    truth = fit_embedding(LegModel(LINKS), order=6, amplitude=0.35)
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for domain in DOMAINS:
            out = Path(folder) / f'domain_{domain}'
            argv = ['--alpha', '0.5', '--duration', '20', '--profile', 'ideal', '--backend',
                    'headless', '--out', str(out), '--no-figures',
                    '--set', f'leg.link_mass={LINKS.link_mass}',
                    '--set', f'leg.link_inertia={LINKS.link_inertia}',
                    '--set', f'controller.embedding_amplitude={domain}']
            if experiment(argv) != 0:
                raise RuntimeError(f'the run with embedding_amplitude {domain} failed')
            results[domain] = distance(out / 'alpha_0.5', truth)
    print()
    for domain, rms in results.items():
        label = 'from the task (default)' if domain == 0.0 else f'{domain:g} rad'
        print(f'fit domain {label:24s}: {1e3 * rms:.3f} mm RMS from the true manifold')
    passed = results[0.0] <= TARGET
    print(f'defaults: {1e3 * results[0.0]:.3f} mm (target <= {1e3 * TARGET:g} mm) '
          f'{verdict.verdict(passed)}')
    return 0 if passed else verdict.MISSED


if __name__ == '__main__':
    sys.exit(verdict.run(main))
