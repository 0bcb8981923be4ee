"""Analysis of recorded softleg runs: a bag in, its robot's metrics out (no ROS).

The analysis is split by concern: reading bags (:mod:`~softleg_control.bags.reading`), signal
processing on arrays (:mod:`~softleg_control.bags.signals`), a run's robot and controller
rebuilt from its parameters (:mod:`~softleg_control.bags.runs`), each robot's metrics
(:mod:`~softleg_control.bags.leg_metrics`, :mod:`~softleg_control.bags.quadruped_metrics`,
:mod:`~softleg_control.bags.description_metrics`),
the replay (:mod:`~softleg_control.bags.replay`) and the figures
(:mod:`~softleg_control.bags.figures`). This module picks the metrics of a bag's robot.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType

from softleg_control.bags import description_metrics, leg_metrics, quadruped_metrics
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.leg_metrics import RunMetrics
from softleg_control.bags.quadruped_metrics import QuadrupedMetrics
from softleg_control.bags.reading import Run, load_run
from softleg_control.bags.runs import controller_parameters

__all__ = ['ROBOT_METRICS', 'analyze_bag']

Metrics = RunMetrics | QuadrupedMetrics | DescriptionMetrics

ROBOT_METRICS: Mapping[str, Callable[[Path, Run], Metrics]] = MappingProxyType({
    quadruped_metrics.ROBOT: quadruped_metrics.bag_metrics,
    description_metrics.ROBOT: description_metrics.bag_metrics})
"""Robots (the controller's ``robot``) with metrics of their own: ``bag_metrics(path, run)``.

Every other robot's runs are measured on their joint states
(:func:`softleg_control.bags.leg_metrics.bag_metrics`).
"""


def analyze_bag(path: str | Path, run: Run | None = None) -> Metrics:
    """The metrics of one bag: those of its controller's robot (:data:`ROBOT_METRICS`).

    A controller given a ``robot_description`` ran the description's model, whatever its
    ``robot``.

    ``run`` is the bag's :func:`~softleg_control.bags.reading.load_run` if already read.
    """
    run = run if run is not None else load_run(path)
    params = controller_parameters(run)
    robot = description_metrics.ROBOT if params.get('robot_description') else params.get('robot')
    metrics = ROBOT_METRICS.get(robot, leg_metrics.bag_metrics)
    return metrics(path, run)
