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

from pathlib import Path

from softleg_control.bags import leg_metrics
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.leg_metrics import RunMetrics
from softleg_control.bags.quadruped_metrics import QuadrupedMetrics
from softleg_control.bags.reading import Run, load_run
from softleg_control.bags.runs import controller_parameters
from softleg_control.models import companion, robot_class

__all__ = ['analyze_bag']

Metrics = RunMetrics | QuadrupedMetrics | DescriptionMetrics


def analyze_bag(path: str | Path, run: Run | None = None) -> Metrics:
    """The metrics of one bag: those of its controller's robot.

    The robot's ``metrics`` part (:func:`softleg_control.models.companion` of the controller
    parameters' :func:`~softleg_control.models.robot_class`: a description's when the
    controller was given a ``robot_description``); a robot without its own is measured on its
    joint states (:func:`softleg_control.bags.leg_metrics.bag_metrics`).

    ``run`` is the bag's :func:`~softleg_control.bags.reading.load_run` if already read.
    """
    run = run if run is not None else load_run(path)
    metrics = companion(robot_class(controller_parameters(run)), 'metrics')
    return (metrics or leg_metrics.bag_metrics)(path, run)
