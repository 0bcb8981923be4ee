"""Mechanical models (numpy/scipy only): the model protocol and its instances.

:data:`MODELS` maps a model's name (the nodes' ``robot`` parameter, the embedding files'
``model``) to its class; adding a robot is one module and one entry here.
"""

from softleg_control.models.base import MechanicalModel
from softleg_control.models.description import DescriptionModel
from softleg_control.models.leg import LegModel
from softleg_control.models.quadruped import QuadrupedModel

__all__ = ['MODELS']

MODELS: dict[str, type[MechanicalModel]] = {
    'leg': LegModel,
    'quadruped': QuadrupedModel,
    'description': DescriptionModel,
}
"""Model name -> :class:`~softleg_control.models.base.MechanicalModel` subclass."""
