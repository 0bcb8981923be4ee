"""Metrics of a quadruped run, measured on its ground truth.

:func:`analyze_quadruped` (:class:`QuadrupedMetrics`) reads ``/body/odometry`` and
``/feet/contacts`` (:func:`~softleg_control.bags.reading.load_body`) over the steady state (the
last third of the run):

- amplitude: median of the positive turning points
  (:func:`~softleg_control.bags.signals.turning_points`) of the mode's dominant coordinate about
  the equilibrium, ``q_m - q*_m`` [m or rad], what the controller's ``amplitude_target`` names;
  period: median time between its upward crossings of ``q*_m``
  (:func:`~softleg_control.bags.signals.upward_period`) [s], beside the exact normal mode's at
  the target;
- model energy as for the leg (:func:`~softleg_control.bags.runs.model_energy_series`); true
  energy: the feet-pinned model's ``E(q, q_dot)`` at the ground-truth body state [J];
- distance to the manifold: each other body coordinate's largest ``|q_k - X_k(q_m, q_m_dot)|``
  (:func:`~softleg_control.bags.signals.manifold_deviation`); contamination: the other linear
  modes' share of the oscillation energy
  (:func:`~softleg_control.bags.signals.mode_contamination`);
- feet, over the whole run: the smallest normal force [N], the largest horizontal drift of a
  foot centre (slip) [m], the largest ``|F_x| / F_z``.

``report/quadruped_report.py`` applies the same functions over its hold window.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from softleg_control.bags.reading import BodySeries, Run, load_body
from softleg_control.bags.runs import (
    controller_parameters,
    model_energy_series,
    run_embedding,
    run_model,
)
from softleg_control.bags.signals import (
    manifold_deviation,
    mode_contamination,
    steady_mask,
    steady_oscillation,
    steady_stats,
)
from softleg_control.models.base import MechanicalModel
from softleg_control.models.quadruped import QuadrupedModel

__all__ = [
    'ROBOT',
    'QuadrupedMetrics',
    'analyze_quadruped',
    'bag_metrics',
]

ROBOT = QuadrupedModel.name
"""The controller's ``robot`` whose runs these metrics measure (the quadruped model's name)."""


@dataclass(frozen=True)
class QuadrupedMetrics:
    """What :func:`analyze_quadruped` reports on one quadruped run (NaN: not available).

    On the ground truth (``/body/odometry``, ``/feet/contacts``); "steady state" as for the
    leg, the last third of the run.

    Attributes
    ----------
    name, label : str
        Bag name; ``mode coordinate target unit`` (``heave z 0.01 m``; ``heave energy band``
        for a run without a target).
    mode, coordinate, unit : str
        The controller's mode, its dominant body coordinate and that one's unit (``m`` or
        ``rad``).
    target : float
        The controller's amplitude target (``unit``); 0 when it regulated the energy band.
    samples : int
        Odometry messages.
    duration : float
        Time from the first to the last odometry message [s].
    amplitude : float
        Median of the positive turning points of ``q_m - q*_m`` over the steady state
        (``unit``): the amplitude about the equilibrium, what ``target`` names.
    period : float
        Median time between upward crossings of ``q_m`` through ``q*_m`` over the steady
        state [s].
    exact_period : float
        Period of the exact normal mode of amplitude ``target`` [s]
        (:func:`~softleg_control.manifold.normal_modes.nnm_family`); NaN without a target.
    model_energy_mean, model_energy_min, model_energy_max : float
        The controller's model energy ``E(X, Xdot)`` over the steady state [J].
    true_energy_mean, true_energy_min, true_energy_max : float
        The feet-pinned model's energy ``E(q, q_dot)`` of the ground-truth body state over the
        steady state [J] (the legs' state follows from the pinned feet).
    units : dict of str to str
        Each body coordinate's unit, by name.
    deviations : dict of str to float
        Distance to the mode's manifold: each other body coordinate's largest deviation from the
        run's embedding ``X_k(q_m, q_m_dot)`` over the steady state (its unit).
    contamination : dict of str to float
        The other linear modes' share of the oscillation energy over the steady state
        (:func:`~softleg_control.bags.signals.mode_contamination`), by mode name.
    min_normal_force : float
        Smallest normal force of any foot over the run [N].
    slip : float
        Largest horizontal drift of a foot centre over the run [m].
    friction_ratio : float
        Largest ``|F_x| / F_z`` of any foot over the run.
    """

    name: str
    label: str
    mode: str
    coordinate: str
    unit: str
    target: float
    samples: int
    duration: float
    amplitude: float
    period: float
    exact_period: float
    model_energy_mean: float
    model_energy_min: float
    model_energy_max: float
    true_energy_mean: float
    true_energy_min: float
    true_energy_max: float
    units: dict[str, str]
    deviations: dict[str, float]
    contamination: dict[str, float]
    min_normal_force: float
    slip: float
    friction_ratio: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None), with ``robot: quadruped``."""
        def clean(value):
            if isinstance(value, dict):
                return {key: clean(item) for key, item in value.items()}
            return None if isinstance(value, float) and not math.isfinite(value) else value

        return dict(robot='quadruped', **clean(asdict(self)))


def analyze_quadruped(run: Run, body: BodySeries, model: MechanicalModel | None = None,
                      embedding=None) -> QuadrupedMetrics:
    """Metrics of one quadruped run (:class:`QuadrupedMetrics`) from its bag's arrays.

    Parameters
    ----------
    run : Run
        The bag's joint and controller states (:func:`~softleg_control.bags.reading.load_run`).
    body : BodySeries
        Its ground truth (:func:`~softleg_control.bags.reading.load_body`).
    model, embedding : optional
        The controller's model and embedding; :func:`~softleg_control.bags.runs.run_model`,
        :func:`~softleg_control.bags.runs.run_embedding` by default.
    """
    from softleg_control.manifold.normal_modes import nnm_family

    model = model if model is not None else run_model(run)
    params = controller_parameters(run)
    mode = params['mode']
    target = float(params.get('amplitude_target', 0.0))
    m = model.modal_index(mode)
    q0 = model.equilibrium()
    t = body.t
    steady = steady_mask(t)
    amplitude, period = steady_oscillation(t, body.q[m] - q0[m])
    exact_period = float(nnm_family(model, [target], mode=mode)[0].period) if target > 0.0 \
        else math.nan
    embedding = embedding if embedding is not None else run_embedding(run)
    q, q_dot = body.q[:, steady], body.q_dot[:, steady]
    te, model_energy, _ = model_energy_series(run, model)
    model_stats = steady_stats(te, model_energy)
    true_stats = steady_stats(t, model.energy(body.q, body.q_dot))
    contamination = mode_contamination(model, q, q_dot)
    contamination.pop(mode, None)
    coordinate, unit = model.coordinates[m], model.units[m]
    return QuadrupedMetrics(
        name=run.name, label=(f'{mode} {coordinate} {target:g} {unit}' if target > 0.0
                              else f'{mode} energy band'), mode=mode,
        coordinate=coordinate, unit=unit, target=target, samples=int(t.size),
        duration=float(t[-1]), amplitude=amplitude, period=period,
        exact_period=exact_period, model_energy_mean=model_stats[0],
        model_energy_min=model_stats[1], model_energy_max=model_stats[2],
        true_energy_mean=true_stats[0], true_energy_min=true_stats[1],
        true_energy_max=true_stats[2],
        units=dict(zip(model.coordinates, model.units, strict=True)),
        deviations=manifold_deviation(model, embedding, q, q_dot, m),
        contamination=contamination, min_normal_force=body.min_normal_force, slip=body.slip,
        friction_ratio=body.friction_ratio)


def bag_metrics(path: Path, run: Run) -> QuadrupedMetrics:
    """:func:`analyze_quadruped` of the bag at ``path`` read as ``run``, with its ground truth."""
    return analyze_quadruped(run, load_body(path))
