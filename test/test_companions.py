"""The layers above the maths find a robot's parts through its model, never by its name."""

from __future__ import annotations

import numpy as np
import pytest

from softleg_control.bags.animation import ChainScene, LegScene, QuadrupedScene, scene_class
from softleg_control.bags.reading import Run
from softleg_control.bags.visuals import description_visuals, leg_visuals, quadruped_visuals
from softleg_control.errors import ParameterError, RecordingError
from softleg_control.models import companion, robot_class
from softleg_control.models.description import DescriptionModel
from softleg_control.models.leg import LegModel
from softleg_control.models.quadruped import QuadrupedModel


def run_of(simulator):
    t = np.arange(3) * 1_000_000
    return Run('r', t, np.zeros((3, 2)), np.zeros((3, 2)), t, np.zeros((3, 2)), t, {},
               ('a', 'b'), {'simulator': simulator})


def test_the_robot_of_parameters_and_its_parts():
    assert robot_class({}) is LegModel   # the default robot
    assert robot_class({'robot': 'quadruped'}) is QuadrupedModel
    assert robot_class({'robot': 'quadruped', 'robot_description': '<robot/>'}) \
        is DescriptionModel   # a description wins over the name
    assert [companion(c, 'visuals') for c in (LegModel, QuadrupedModel, DescriptionModel)] \
        == [leg_visuals, quadruped_visuals, description_visuals]
    assert [scene_class(run_of(s)) for s in ({}, {'robot': 'quadruped'},
                                             {'robot_description': 'x.urdf'})] \
        == [LegScene, QuadrupedScene, ChainScene]
    assert QuadrupedScene.needs_body and not LegScene.needs_body
    for cls in (LegModel, QuadrupedModel, DescriptionModel):   # every declared part loads
        for kind in cls.companions:
            assert companion(cls, kind) is not None, (cls.name, kind)
    with pytest.raises(ParameterError, match="model must be one of .*, got 'tentacle'"):
        robot_class({'robot': 'tentacle'})


def test_a_model_without_a_part_or_with_a_broken_one_says_so():
    class Bare(LegModel):   # a plug-in with no scene of its own
        name = 'bare'
        companions = {'visuals': 'softleg_control.bags.nowhere:visuals'}

    assert companion(Bare, 'scene') is None
    with pytest.raises(ParameterError, match="model 'bare': its visuals "
                       "'softleg_control.bags.nowhere:visuals' cannot be loaded: "
                       'ModuleNotFoundError'):
        companion(Bare, 'visuals')


def test_a_scene_refuses_another_robots_run():
    with pytest.raises(RecordingError, match="LegScene draws another robot, this bag is of "
                       "robot 'quadruped'"):
        LegScene(run_of({'robot': 'quadruped'}))


@pytest.mark.ros
def test_each_node_declares_the_parameters_of_its_robot_only(ros_context, tmp_path):
    # MechanicalModel.parameter_groups: the leg leg.*, the quadruped leg.* and quadruped.*, a
    # description none (its URDF is its parameters)
    from rclpy.parameter import Parameter

    from softleg_control.description.tentacle import tentacle_urdf
    from softleg_control.ros.controller_node import ControllerNode
    from softleg_sim.ros.simulator_node import SimulatorNode

    urdf = tmp_path / 't2.urdf'
    urdf.write_text(tentacle_urdf(2))
    for robot, prefixes in (({'robot': 'leg'}, {'leg'}),
                            ({'robot': 'quadruped'}, {'leg', 'quadruped'}),
                            ({'robot_description': str(urdf)}, set())):
        for make in (ControllerNode, SimulatorNode):
            overrides = [Parameter(k, value=v) for k, v in robot.items()]
            if make is SimulatorNode and robot.get('robot') == 'quadruped':
                overrides += [Parameter('engine', value='mujoco'),
                              Parameter('profile', value='ideal')]
            if make is ControllerNode and robot.get('robot') == 'quadruped':
                # no band of 21-22 J; pitch, whose normal mode takes a fraction of sway's CPU
                overrides += [Parameter('regulator', value='adaptive'),
                              Parameter('mode', value='pitch'),
                              Parameter('amplitude_target', value=0.02),
                              Parameter('embedding_amplitude', value=0.04)]
            elif make is ControllerNode and robot.get('robot') != 'leg':
                overrides += [Parameter('regulator', value='adaptive'),
                              Parameter('amplitude_target', value=0.05),
                              Parameter('embedding_amplitude', value=0.1)]
            node = make(context=ros_context, parameter_overrides=overrides)
            try:
                groups = {name.partition('.')[0] for name in node._parameters
                          if name.partition('.')[0] in {'leg', 'quadruped'}}
            finally:
                node.destroy_node()
            assert groups == prefixes, (make.__name__, robot)
