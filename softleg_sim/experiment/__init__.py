"""The runs of ``softleg-experiment``, ``softleg-sweep`` and the studies, apart from their CLIs.

:mod:`~softleg_sim.experiment.runs` turns the config and the overrides into the runs' parameters
(:class:`~softleg_sim.experiment.runs.RunSpec`); :mod:`~softleg_sim.experiment.headless` runs
one without ROS (its topics recorded by :mod:`~softleg_sim.experiment.recorder`),
:mod:`~softleg_sim.experiment.ros_nodes` with the three ROS nodes.
"""
