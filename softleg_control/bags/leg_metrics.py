"""Metrics of a run on its joint states: the leg's, and every robot's without metrics of its own.

Over the steady state (the last third of the run, :mod:`~softleg_control.bags.signals`):

- swing: amplitude, period and transient time of the modal coordinate
  (:func:`~softleg_control.bags.signals.swing_metrics`);
- model energy: :func:`~softleg_control.bags.runs.model_energy_series`;
- true energy: the simulated robot's mechanical energy (its own rigid body, links and the
  profile's unmodelled extras included, springs at zero motor displacement) of the measured state
  with the simulator's true joint rates, from the run's simulator parameters in the bag; NaN
  where the bag has neither [J];
- manifold tracking error: ``q_k - X_k(x_m, x_m_dot)`` of the first non-modal coordinate (``r``
  for the leg) in the steady state, with ``X`` as the controller computed it (its state topic),
  else from an embedding fitted to the model;
- energy injected by ``tau_E``: ``sum x_m_dot alpha tau_E dt`` over the run [J], the work of the
  energy action on the modal coordinate (from the controller's state topic).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softleg_control.bags.reading import Run
from softleg_control.bags.runs import (
    model_energy_series,
    run_embedding,
    run_label,
    run_model,
    state_series,
)
from softleg_control.bags.signals import (
    injected_energy,
    steady_mask,
    steady_stats,
    swing_metrics,
    tracking_error,
)
from softleg_control.models import robot_class
from softleg_control.models.base import MechanicalModel
from softleg_control.models.leg import LegModel

__all__ = [
    'RunMetrics',
    'analyze',
    'bag_metrics',
    'true_energy',
    'true_energy_series',
]


@dataclass(frozen=True)
class RunMetrics:
    """Everything :func:`analyze` reports on one run (NaN: not available in the bag).

    Attributes
    ----------
    name, label : str
        Bag name; ``alpha = ...`` label.
    alpha : float
        The run's energy gain [N m] (NaN if unknown).
    samples : int
        Joint states.
    duration : float
        Time from the first to the last joint state [s].
    amplitude, period, transient_time : float
        :class:`~softleg_control.bags.signals.SwingMetrics` of the modal coordinate [rad], [s],
        [s].
    model_energy_mean, model_energy_min, model_energy_max : float
        Model energy ``E(X, Xdot)`` over the steady state [J] (module docstring).
    model_energy_source : str
        ``controller`` (its state topic) or ``joint_states`` (recomputed).
    true_energy_mean, true_energy_min, true_energy_max : float
        The simulated robot's true mechanical energy over the steady state [J].
    tracking_rms, tracking_max : float
        ``q_k - X_k`` of :attr:`tracking_coordinate` over the steady state (its units).
    tracking_coordinate, tracking_unit : str
        The first non-modal coordinate (``r`` for the leg) and its unit (``m``).
    tracking_source : str
        ``controller`` (its X) or ``refit`` (an embedding fitted again to the model).
    energy_injected : float
        Work of the energy action ``alpha tau_E`` on the modal coordinate over the run [J].
    """

    name: str
    label: str
    alpha: float
    samples: int
    duration: float
    amplitude: float
    period: float
    transient_time: float
    model_energy_mean: float
    model_energy_min: float
    model_energy_max: float
    model_energy_source: str
    true_energy_mean: float
    true_energy_min: float
    true_energy_max: float
    tracking_rms: float
    tracking_max: float
    tracking_coordinate: str
    tracking_unit: str
    tracking_source: str
    energy_injected: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None)."""
        return {key: (None if isinstance(value, float) and not math.isfinite(value) else value)
                for key, value in asdict(self).items()}


def true_energy_series(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """The simulated robot's true mechanical energy over time: ``(t [s], E [J])``.

    Built from the run's simulator parameters (``custom_data``: leg, profile, effects) and the
    measured joint angles with the simulator's true joint rates; the springs at zero motor
    displacement (the robot's own mechanical energy, comparable with the model energy). NaN
    when the bag lacks the simulator's parameters or the joint rates, and for robots other than
    the leg (the quadruped's contacts and body are not in its joint states; its ground truth is
    :func:`~softleg_control.bags.reading.load_body`).
    """
    if 'simulator' not in run.parameters or not run.velocity.size \
            or robot_class(run.parameters['simulator']) is not LegModel:
        return run.t, np.full(run.t.shape, np.nan)
    (x1, x2), (v1, v2) = run.position.T, run.velocity.T
    return run.t, true_energy(run.parameters['simulator'])(x1, x2, v1, v2)


def true_energy(simulator: Mapping[str, Any]) -> Callable:
    """``energy(x1, x2, x1_dot, x2_dot) -> E`` [J] of the robot the ``simulator`` parameters build.

    The simulated leg's mechanical energy (leg, profile, effects; springs at zero motor
    displacement) of joint angles [rad] and rates [rad/s], numpy-vectorized: the true energy of
    :func:`true_energy_series` and of the bags' ``/softleg/energy``. Built once per parameters
    in a process (:data:`_TRUE_ENERGIES`): every headless run of the same robot asks for it.
    """
    from softleg_sim.simulation import settings_from_parameters

    key = json.dumps(dict(simulator), sort_keys=True, default=repr)
    energy = _TRUE_ENERGIES.get(key)
    if energy is None:
        body = settings_from_parameters(dict(simulator)).simulation().plant.body

        def energy(x1, x2, v1, v2):
            return body.kinetic_energy(x1, x2, v1, v2, xp=np) + body.potential(x1, x2, xp=np)

        if len(_TRUE_ENERGIES) >= 64:
            _TRUE_ENERGIES.pop(next(iter(_TRUE_ENERGIES)))
        _TRUE_ENERGIES[key] = energy
    return energy


_TRUE_ENERGIES: dict[str, Callable] = {}
"""The :func:`true_energy` of the last 64 simulator parameters (as sorted JSON) seen."""


def analyze(run: Run, model: MechanicalModel | None = None, embedding=None) -> RunMetrics:
    """Metrics of one run (definitions in the module docstring).

    Parameters
    ----------
    run : Run
    model : MechanicalModel, optional
        The controller's model; :func:`~softleg_control.bags.runs.run_model` by default.
    embedding : Embedding, optional
        For the tracking error when the bag holds no controller state;
        :func:`~softleg_control.bags.runs.run_embedding` by default.
    """
    model = model if model is not None else run_model(run)
    series = state_series(run, model)
    modal = series.modal
    names = model.coordinates
    tracked = next(c for i, c in enumerate(names) if i != modal)
    t = run.t
    swing = swing_metrics(t, series.q[modal])
    te, model_energy, model_energy_source = model_energy_series(run, model)
    _, true_energy = true_energy_series(run)
    if f'X_{tracked}' in run.state and tracked in run.state:
        ts = (run.state_t_ns - run.t_ns[0]) * 1e-9
        steady = steady_mask(ts)
        rms, worst = tracking_error(run.state[tracked][steady],
                                    run.state[f'X_{tracked}'][steady])
        tracking_source = 'controller'
    elif run.velocity.size:
        embedding = embedding if embedding is not None else run_embedding(run)
        steady = steady_mask(t)
        X, _ = embedding.reference(series.q[modal][steady], series.q_dot[modal][steady])
        rms, worst = tracking_error(series.q[names.index(tracked)][steady],
                                    X[names.index(tracked)])
        tracking_source = 'refit'
    else:
        rms = worst = math.nan
        tracking_source = 'none'
    rate = f'{names[modal]}_dot'
    if {rate, 'alpha', 'tau_E'} <= run.state.keys():
        injected = injected_energy(run.state_t_ns * 1e-9, run.state[rate],
                                   run.state['alpha'] * run.state['tau_E'])
    else:
        injected = math.nan
    alpha = run.parameters.get('run', {}).get('alpha',
                                              run.parameters.get('controller', {}).get('alpha'))
    model_stats = steady_stats(te, model_energy)
    true_stats = steady_stats(t, true_energy)
    return RunMetrics(
        name=run.name, label=run_label(run),
        alpha=float(alpha) if alpha is not None else math.nan,
        samples=int(t.size), duration=float(t[-1]),
        amplitude=swing.amplitude, period=swing.period, transient_time=swing.transient_time,
        model_energy_mean=model_stats[0], model_energy_min=model_stats[1],
        model_energy_max=model_stats[2], model_energy_source=model_energy_source,
        true_energy_mean=true_stats[0], true_energy_min=true_stats[1],
        true_energy_max=true_stats[2], tracking_rms=rms, tracking_max=worst,
        tracking_coordinate=tracked, tracking_unit=model.units[names.index(tracked)],
        tracking_source=tracking_source, energy_injected=injected)


def bag_metrics(path: Path, run: Run) -> RunMetrics:
    """:func:`analyze` of the bag at ``path`` read as ``run``: the joint states hold it all."""
    return analyze(run)
