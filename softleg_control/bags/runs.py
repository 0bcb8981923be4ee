"""A recorded run's robot and controller, rebuilt from the parameters in its bag.

The model, the embedding and the controller are the run's controller's (``robot`` and its
parameters in ``custom_data``, else the config's): the metrics are of its modal coordinate
(``theta`` for the leg), so a new robot needs a model and no change here.

- model energy: ``E(X, Xdot)``, the controller model's energy on the manifold at the modal
  state, what the regulator compares with the band ``[E-, E+]`` (the paper's comparison): the
  controller's own value from its state topic, else recomputed from the joint states [J]
  (:func:`model_energy_series`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from softleg_control.bags.reading import Run
from softleg_control.models.base import MechanicalModel

__all__ = [
    'StateSeries',
    'controller_parameters',
    'run_model',
    'run_embedding',
    'run_controller',
    'run_label',
    'state_series',
    'model_energy_series',
]


def _config_parameters(node_name: str) -> dict[str, Any]:
    from softleg_control.config import config_file, load_parameters
    from softleg_control.errors import ConfigError

    try:
        return load_parameters(config_file(), node_name)
    except ConfigError:
        return {}


def controller_parameters(run: Run) -> dict[str, Any]:
    """The controller node's flat parameters of a run: ``custom_data``, else the config's.

    Bags of the first release kept the leg only in the ``leg`` group: its ``leg.*`` fill in
    where the controller's own are absent.
    """
    if 'controller' in run.parameters:
        params = dict(run.parameters['controller'])
    else:
        params = _config_parameters('softleg_controller')
    if not any(name.startswith('leg.') for name in params):
        params.update({f'leg.{name}': value
                       for name, value in run.parameters.get('leg', {}).items()})
    return params


def run_model(run: Run) -> MechanicalModel:
    """The model of the run's controller (:func:`controller_parameters`: ``robot`` ...)."""
    from softleg_control.control.controller import model_from_parameters

    return model_from_parameters(controller_parameters(run))


def run_embedding(run: Run):
    """The Eigenmanifold embedding the run's controller used (its file, or fitted again)."""
    return run_controller(run).embedding


def run_controller(run: Run):
    """The run's controller as its node built it (leg and parameters of the run)."""
    from softleg_control.control.controller import controller_from_parameters

    params = controller_parameters(run)
    params.setdefault('joint_names', list(run.joint_names))
    return controller_from_parameters(params)


def run_label(run: Run) -> str:
    """The run's energy law as its figures and tables name it; the bag name when unknown.

    By what the law's record declares (:class:`~softleg_control.control.energy_law.EnergyLaw`):
    a law that targets a swing, by its target when one is set (``sway x 0.05 m (adaptive)``);
    a law of gain ``alpha`` by it (``alpha = 0.5 N m``); any other by its band
    (``adaptive, band [21.0, 22.0] J``).
    """
    from softleg_control.control.regulators import REGULATORS

    controller = run.parameters.get('controller', {})
    name = controller.get('regulator')
    law = REGULATORS.get(name)
    if law is not None and law.swing is not None:
        target = float(controller.get(law.swing, 0.0))
        if target > 0.0:
            model = run_model(run)
            m = model.modal_index(controller.get('mode'))
            return (f'{model.mode_name(m)} {model.coordinates[m]} {target:g} {model.units[m]} '
                    f'({name})')
    if law is not None and 'alpha' not in law.torques:
        return (f'{name}, band [{controller.get("energy_lower")}, '
                f'{controller.get("energy_upper")}] J')
    alpha = run.parameters.get('run', {}).get('alpha', controller.get('alpha'))
    return f'alpha = {alpha} N m' if alpha is not None else run.name


@dataclass(frozen=True, eq=False)
class StateSeries:
    """The model's state along the measured joint states.

    Attributes
    ----------
    coordinates : tuple of str
        The model's coordinate names; each is also an attribute (``series.theta``), as is its
        rate (``series.theta_dot``).
    q, q_dot : ndarray, shape (n, N)
        Coordinates and rates (rates NaN where the joint states carry none).
    modal : int
        Index of the controller's modal coordinate.
    """

    coordinates: tuple[str, ...]
    q: np.ndarray
    q_dot: np.ndarray
    modal: int

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith('_') or name in ('coordinates', 'q', 'q_dot', 'modal'):
            raise AttributeError(name)
        if name in self.coordinates:
            return self.q[self.coordinates.index(name)]
        if name.endswith('_dot') and name[:-4] in self.coordinates:
            return self.q_dot[self.coordinates.index(name[:-4])]
        raise AttributeError(name)


def state_series(run: Run, model: MechanicalModel, modal: int | None = None) -> StateSeries:
    """The run's joint states in the model's coordinates (rates from the recorded joint rates).

    ``modal`` defaults to the run's controller's mode.
    """
    if modal is None:
        modal = model.modal_index(controller_parameters(run).get('mode') or None)
    position = tuple(run.position.T)
    rates = run.velocity.size > 0
    velocity = tuple(run.velocity.T) if rates else tuple(np.zeros_like(run.position.T))
    q, q_dot = model.from_joints(position, velocity)
    q = np.asarray(q, dtype=float).reshape(len(model.coordinates), -1)
    q_dot = np.asarray(q_dot, dtype=float).reshape(q.shape)
    if not rates:
        q_dot = np.full_like(q, np.nan)
    return StateSeries(tuple(model.coordinates), q, q_dot, modal)


def model_energy_series(run: Run, model: MechanicalModel | None = None
                        ) -> tuple[np.ndarray, np.ndarray, str]:
    """Model energy ``E(X, Xdot)`` over time: ``(t [s], E [J], source)`` (module docstring).

    The controller's value (state topic ``energy``) where recorded; else ``E(X, Xdot)`` of the
    run's embedding at the measured modal state (needs the joint rates).
    """
    if 'energy' in run.state:
        return (run.state_t_ns - run.t_ns[0]) * 1e-9, run.state['energy'], 'controller'
    model = model if model is not None else run_model(run)
    if run.velocity.size:
        series = state_series(run, model)
        X, X_dot = run_embedding(run).reference(series.q[series.modal],
                                                series.q_dot[series.modal])
        return run.t, np.asarray(model.energy(X, X_dot)), 'joint_states'
    return run.t, np.full(run.t.shape, np.nan), 'none'
