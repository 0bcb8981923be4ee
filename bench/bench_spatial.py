"""The spatial soft quadruped from its description: equilibrium, modes, fits and an orbit, timed.

``robots/spatial_quadruped.urdf`` (``softleg-urdf --robot spatial_quadruped``: six base
coordinates of a URDF floating joint, twelve series-elastic leg joints found by inverse
kinematics), each part in wall and in CPU time of the process (the machine is shared: the CPU
time is what the load does not inflate):

1. ``load_description``; 2. ``equilibrium()``; 3. ``linear_modes()``;
4. ``acceleration`` of 300 states near the equilibrium (per sample);
5. ``fit_embedding(order 4)`` of surge (mode 1) at 0.1 m and of heave (mode 4) at 0.01 m;
6. ``nnm_family`` of one heave orbit of 0.01 m (Floquet multipliers included).

Usage: ``python bench/bench_spatial.py``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.description import load_description

ROBOT = Path(__file__).resolve().parents[1] / 'robots' / 'spatial_quadruped.urdf'


def timed(label: str, function, per: int = 1):
    """Run ``function``; print its wall and CPU time [s] (divided by ``per``) and the load."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = function()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f'{label}: wall {wall / per:.4g} s, CPU {cpu / per:.4g} s, load '
          f'{os.getloadavg()[0]:.1f}', flush=True)
    return out


def main() -> int:
    model = timed('load_description', lambda: load_description(ROBOT))
    q_star = timed('equilibrium', model.equilibrium)
    timed('linear_modes', model.linear_modes)
    states = q_star[:, None] + 1e-3 * np.random.default_rng(0).standard_normal((6, 300))
    timed('acceleration per sample', lambda: model.acceleration(states, 0.01 * states), 300)
    timed('fit_embedding surge (mode 1), order 4, 0.1 m',
          lambda: fit_embedding(model, order=4, amplitude=0.1, mode=1))
    timed('fit_embedding heave (mode 4), order 4, 0.01 m',
          lambda: fit_embedding(model, order=4, amplitude=0.01, mode=4))
    timed('nnm_family heave (mode 4), one orbit of 0.01 m',
          lambda: nnm_family(model, [0.01], mode=4))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
