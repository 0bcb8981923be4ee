"""Mechanical models (numpy/scipy only): the model protocol, its instances and their registry.

:data:`MODELS` maps a built-in model's name (the nodes' ``robot`` parameter, the embedding files'
``model``) to its class; adding a robot to softleg is one module and one entry here. Models from
outside the tree register through the entry-point group :data:`ENTRY_POINT_GROUP`
(``softleg.models``) of their own package, e.g. in its ``setup.cfg``::

    [options.entry_points]
    softleg.models =
        my_robot = my_package.my_module:MyRobot

and :func:`model_class` finds them beside the built-ins (a built-in name wins). Every node, tool
and file reader resolves a model's name through :func:`model_class` and rebuilds a model from its
name and parameters through :func:`build_model`; the layers above find the robot of a run's
parameters through :func:`robot_class` and its parts (visuals, scene, metrics) through
:func:`companion`, never by its name.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import import_module
from typing import Any

from softleg_control.errors import ParameterError
from softleg_control.models.base import MechanicalModel
from softleg_control.models.description import DescriptionModel
from softleg_control.models.leg import LegModel
from softleg_control.models.quadruped import QuadrupedModel

__all__ = ['MODELS', 'DEFAULT_ROBOT', 'ENTRY_POINT_GROUP', 'available_models', 'model_class',
           'build_model', 'model_from_parameters', 'robot_class', 'free_body', 'companion']

MODELS: dict[str, type[MechanicalModel]] = {
    'leg': LegModel,
    'quadruped': QuadrupedModel,
    'description': DescriptionModel,
}
"""Built-in model name -> :class:`~softleg_control.models.base.MechanicalModel` subclass."""

DEFAULT_ROBOT = 'leg'
"""The ``robot`` of parameters that name none (the paper's leg)."""

ENTRY_POINT_GROUP = 'softleg.models'
"""Entry-point group of the models of other packages (name -> MechanicalModel subclass)."""


def available_models() -> list[str]:
    """Names of every model: the built-ins and the installed plug-ins, sorted."""
    return sorted(set(MODELS) | {ep.name for ep in _plugins()})


def _plugins(**selection: str):
    """The installed entry points of :data:`ENTRY_POINT_GROUP` matching ``selection``.

    ``importlib.metadata`` is imported here, not with the module: a built-in model needs none of
    its many modules, a node's start-up less.
    """
    from importlib.metadata import entry_points

    return entry_points(group=ENTRY_POINT_GROUP, **selection)


def model_class(name: str) -> type[MechanicalModel]:
    """The model class registered as ``name`` (a built-in, else an installed plug-in).

    Raises
    ------
    ParameterError
        If no model has that name (the message lists the available ones), or the plug-in
        cannot be loaded or is no MechanicalModel subclass.
    """
    if isinstance(name, str) and name in MODELS:
        return MODELS[name]
    found = list(_plugins(name=name)) if isinstance(name, str) else []
    if not found:
        raise ParameterError(f'model must be one of {available_models()}, got {name!r}')
    try:
        cls = found[0].load()
    except Exception as err:   # a plug-in's import may fail in any way: name it, keep going
        raise ParameterError(f'model {name!r}: cannot load the plug-in {found[0].value!r}: '
                             f'{type(err).__name__}: {err}') from None
    if not (isinstance(cls, type) and issubclass(cls, MechanicalModel)):
        raise ParameterError(f'model {name!r}: the plug-in {found[0].value!r} is {cls!r}, not '
                             f'a MechanicalModel subclass')
    return cls


def build_model(name: str, parameters: Any) -> MechanicalModel:
    """The model ``name`` of its parameters: a ``Parameters`` instance or its fields' mapping.

    ``cls(cls.Parameters(**parameters))`` (a mapping as ``dataclasses.asdict(model.params)``
    writes it): how an embedding file or a cache rebuilds the model it was made for.

    Raises
    ------
    ParameterError
        If the model is unknown or a parameter is invalid.
    """
    cls = model_class(name)
    if not isinstance(parameters, cls.Parameters):
        if not isinstance(parameters, Mapping):
            raise ParameterError(f'{name} parameters must be {cls.Parameters.__name__} or a '
                                 f'mapping, got {parameters!r}')
        try:
            parameters = cls.Parameters(**parameters)
        except TypeError as err:
            raise ParameterError(f'{name} parameters: {err}') from None
    return cls(parameters)


def model_from_parameters(params: Mapping[str, Any]) -> MechanicalModel:
    """The model named by ``robot`` (default ``leg``) from flat node parameters.

    ``robot_description`` (a URDF/MJCF text or path), when not empty, builds the model from
    that description instead (:func:`softleg_control.models.description.load_description`,
    with ``springs_file`` if set).

    Raises
    ------
    ParameterError
        If ``robot`` names no model or a model parameter is invalid.
    """
    description = params.get('robot_description') or ''
    if description:
        from softleg_control.models.description import load_description

        return load_description(description, springs=params.get('springs_file') or None)
    return model_class(params.get('robot', DEFAULT_ROBOT)).from_parameters(params)


def robot_class(params: Mapping[str, Any]) -> type[MechanicalModel]:
    """The model class of the robot that flat node parameters describe (no model is built).

    A description's (:class:`DescriptionModel`) when ``robot_description`` is set, else the
    class of ``robot`` (default :data:`DEFAULT_ROBOT`).

    Raises
    ------
    ParameterError
        If ``robot`` names no model.
    """
    if params.get('robot_description'):
        return DescriptionModel
    return model_class(params.get('robot', DEFAULT_ROBOT))


def free_body(params: Mapping[str, Any]) -> bool:
    """Whether the robot of flat node parameters has a free body (``free_body``).

    Its class's :attr:`~softleg_control.models.base.MechanicalModel.free_body`; a description's
    own (a floating base stands on its feet), which builds its model.

    Raises
    ------
    ParameterError
        If ``robot`` names no model or the description is malformed.
    """
    if params.get('robot_description'):
        return model_from_parameters(params).free_body
    return robot_class(params).free_body


def companion(cls: type[MechanicalModel], kind: str) -> Any:
    """The part ``kind`` of a robot (:attr:`MechanicalModel.companions`), or None if it has none.

    Raises
    ------
    ParameterError
        If the declared ``module:attribute`` cannot be imported (one line naming it).
    """
    target = cls.companions.get(kind)
    if target is None:
        return None
    module, _, attribute = target.partition(':')
    try:
        return getattr(import_module(module), attribute)
    except (ImportError, AttributeError) as err:
        raise ParameterError(f'model {cls.name!r}: its {kind} {target!r} cannot be loaded: '
                             f'{type(err).__name__}: {err}') from None
