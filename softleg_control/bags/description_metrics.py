"""Metrics of a run of a robot given by its description, measured on its joint states.

A description's joint states (the spring angles ``y`` and their true rates) give its whole
state, ``q = C^+ y`` (a floating base's pose their least-squares fit;
:meth:`~softleg_control.models.base.MechanicalModel.from_joints`),
so :func:`analyze_description` (:class:`DescriptionMetrics`) needs nothing else of the bag. Over
the steady state (the last third of the run, :mod:`~softleg_control.bags.signals`):

- ``amplitude_reached``: median of the positive turning points
  (:func:`~softleg_control.bags.signals.turning_points`) of the modal coordinate about the
  equilibrium, ``q_m - q*_m`` (its unit), what the controller's ``amplitude_target`` names;
- ``period``: median time between its upward crossings of ``q*_m`` [s]; ``period_exact`` and
  ``energy_exact``: the exact normal mode's of amplitude ``amplitude_target``
  (:func:`~softleg_control.manifold.normal_modes.nnm_family`) [s], [J];
- ``energy``: mean of the model's mechanical energy ``E(q, q_dot)`` of the measured states,
  springs at zero motor displacement (the plant's rigid bodies are the model's, so this is the
  simulated robot's own energy) [J]; ``model_energy_*`` the controller's ``E(X, Xdot)``
  (:func:`~softleg_control.bags.runs.model_energy_series`);
- ``manifold_distance``: the largest of ``deviations``, each non-modal coordinate's largest
  ``|q_k - X_k(q_m, q_m_dot)|`` from the run's embedding
  (:func:`~softleg_control.bags.signals.manifold_deviation`; units of the coordinates, rad for
  revolute joints); ``contamination``: the other linear modes' share of the oscillation
  energy (:func:`~softleg_control.bags.signals.mode_contamination`).

A floating base's bag has its feet too (``/feet/contacts``, :func:`foot_metrics`), over the
whole run: ``min_normal_force``, the smallest floor force along z on any foot [N] (> 0: no
foot left the floor), and ``slip``, the largest horizontal distance of a foot's centre from
where it started [m] (NaN for a fixed base).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softleg_control.bags.codec import JointStateDecoder, jazzy_typestore
from softleg_control.bags.reading import Run, open_bag
from softleg_control.bags.recording import KNOWN_TOPICS
from softleg_control.bags.runs import (
    controller_parameters,
    model_energy_series,
    run_embedding,
    run_model,
    state_series,
)
from softleg_control.bags.signals import (
    manifold_deviation,
    mode_contamination,
    steady_mask,
    steady_oscillation,
    steady_stats,
)
from softleg_control.models.base import MechanicalModel
from softleg_control.models.description import DescriptionModel
from softleg_control.topics import FOOT_CONTACTS

__all__ = ['ROBOT', 'DescriptionMetrics', 'analyze_description', 'foot_metrics', 'bag_metrics',
           'target_line']

ROBOT = DescriptionModel.name
"""The controller's ``robot`` whose runs these metrics measure (the description model's name)."""


@dataclass(frozen=True)
class DescriptionMetrics:
    """What :func:`analyze_description` reports on one run (NaN: not available).

    Attributes
    ----------
    name, label : str
        Bag name; ``mode N coordinate target unit`` (``mode 1 j1 0.1 rad``).
    mode : int
        The mode's 1-based index in ascending linear frequency.
    coordinate, unit : str
        The modal coordinate and its unit (``rad`` or ``m``).
    target : float
        The controller's amplitude target (``unit``); 0 when it regulated the energy band.
    samples : int
        Joint states.
    duration : float
        Time from the first to the last joint state [s].
    amplitude_reached, period, period_exact, energy, energy_exact, manifold_distance : float
        Module docstring (``unit``, s, s, J, J, units of the coordinates).
    model_energy_mean, model_energy_min, model_energy_max : float
        The controller's ``E(X, Xdot)`` over the steady state [J].
    units : dict of str to str
        Each coordinate's unit, by name.
    deviations : dict of str to float
        Each non-modal coordinate's largest distance from the embedding (its unit).
    contamination : dict of str to float
        The other linear modes' share of the oscillation energy, by mode name (``mode N``,
        1-based, for a mode without one).
    min_normal_force, slip : float
        A floating base's smallest foot normal force [N] and largest foot drift [m] over the
        run (module docstring; NaN for a fixed base).
    """

    name: str
    label: str
    mode: int
    coordinate: str
    unit: str
    target: float
    samples: int
    duration: float
    amplitude_reached: float
    period: float
    period_exact: float
    energy: float
    energy_exact: float
    manifold_distance: float
    model_energy_mean: float
    model_energy_min: float
    model_energy_max: float
    units: dict[str, str]
    deviations: dict[str, float]
    contamination: dict[str, float]
    min_normal_force: float = math.nan
    slip: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None), with ``robot: description``."""
        def clean(value):
            if isinstance(value, dict):
                return {key: clean(item) for key, item in value.items()}
            return None if isinstance(value, float) and not math.isfinite(value) else value

        return dict(robot=ROBOT, **clean(asdict(self)))


def analyze_description(run: Run, model: MechanicalModel | None = None,
                        embedding=None, feet: tuple[float, float] = (math.nan, math.nan)
                        ) -> DescriptionMetrics:
    """Metrics of one run of a description (:class:`DescriptionMetrics`) from its bag's arrays.

    Parameters
    ----------
    run : Run
        The bag's joint and controller states (:func:`~softleg_control.bags.reading.load_run`),
        with the joint rates.
    model, embedding : optional
        The controller's model and embedding; :func:`~softleg_control.bags.runs.run_model`,
        :func:`~softleg_control.bags.runs.run_embedding` by default.
    feet : pair of float
        ``(min_normal_force [N], slip [m])`` of a floating base (:func:`foot_metrics`).
    """
    from softleg_control.manifold.normal_modes import nnm_family

    model = model if model is not None else run_model(run)
    params = controller_parameters(run)
    chosen = model.mode(params.get('mode') or None, params.get('modal_coordinate') or None)
    m = chosen.modal
    target = float(params.get('amplitude_target', 0.0))
    series = state_series(run, model, m)
    q0 = model.equilibrium()
    t = run.t
    steady = steady_mask(t)
    amplitude, period = steady_oscillation(t, series.q[m] - q0[m])
    period_exact = energy_exact = math.nan
    if target > 0.0:
        orbit = nnm_family(model, [target], mode=chosen.index,
                           modal_coordinate=chosen.coordinate)[0]
        period_exact, energy_exact = float(orbit.period), float(orbit.energy)
    embedding = embedding if embedding is not None else run_embedding(run)
    q, q_dot = series.q[:, steady], series.q_dot[:, steady]
    te, model_energy, _ = model_energy_series(run, model)
    model_stats = steady_stats(te, model_energy)
    energy = float(np.mean(model.energy(q, q_dot))) if q.shape[1] else math.nan
    deviations = manifold_deviation(model, embedding, q, q_dot, m)
    shares = list(mode_contamination(model, q, q_dot).values())   # in mode order
    contamination = {name or f'mode {j + 1}': share for j, (name, share)
                     in enumerate(zip(model.linear_modes().names, shares, strict=True))
                     if j != chosen.index - 1}
    unit = model.units[m]
    return DescriptionMetrics(
        name=run.name,
        label=(f'mode {chosen.index} {chosen.coordinate} {target:g} {unit}' if target > 0.0
               else f'mode {chosen.index} energy band'),
        mode=chosen.index, coordinate=chosen.coordinate, unit=unit, target=target,
        samples=int(t.size), duration=float(t[-1]), amplitude_reached=amplitude,
        period=period, period_exact=period_exact, energy=energy, energy_exact=energy_exact,
        manifold_distance=max(deviations.values(), default=math.nan),
        model_energy_mean=model_stats[0], model_energy_min=model_stats[1],
        model_energy_max=model_stats[2],
        units=dict(zip(model.coordinates, model.units, strict=True)), deviations=deviations,
        contamination=contamination, min_normal_force=feet[0], slip=feet[1])


def foot_metrics(path: str | Path) -> tuple[float, float]:
    """``(min_normal_force [N], slip [m])`` of a bag's ``/feet/contacts`` (NaN: none there).

    Per foot ``<foot>_force_z`` and the centre ``<foot>_x``, ``<foot>_y`` (the simulator's
    :data:`softleg_sim.description.FOOT_VALUES`): the smallest ``force_z`` of any foot over
    the run, the largest ``hypot(x - x_0, y - y_0)`` from the first message's centre.
    """
    decode = JointStateDecoder(jazzy_typestore())
    rows: list[tuple[float, ...]] = []
    columns: tuple[list[int], list[int], list[int]] | None = None
    with open_bag(path, {FOOT_CONTACTS: KNOWN_TOPICS[FOOT_CONTACTS]}) as (reader, wanted, _):
        for _, _, raw in (reader.messages(connections=wanted) if wanted else ()):
            _, names, values, _, _ = decode(raw)
            if columns is None:
                feet = [n[:-len('_force_z')] for n in names if n.endswith('_force_z')]
                columns = tuple([names.index(f'{f}_{v}') for f in feet] for v in
                                ('force_z', 'x', 'y'))
            rows.append(tuple(values))
    if not rows or columns is None:
        return math.nan, math.nan
    values = np.array(rows)
    force, x, y = (values[:, c] for c in columns)
    return (float(np.min(force)),
            float(np.max(np.hypot(x - x[0], y - y[0]))))


def bag_metrics(path: Path, run: Run) -> DescriptionMetrics:
    """:func:`analyze_description` of the bag at ``path`` read as ``run``, with its feet."""
    return analyze_description(run, feet=foot_metrics(path))


def target_line(metrics: DescriptionMetrics) -> str:
    """One line on a run: amplitude and period against the exact normal mode's, the distance."""
    m = metrics
    feet = (f', feet: normal force >= {m.min_normal_force:.3f} N, drift '
            f'{1e3 * m.slip:.3f} mm' if math.isfinite(m.min_normal_force) else '')
    if not m.target > 0.0:
        return (f'{m.label}: {m.coordinate} amplitude {m.amplitude_reached:.5f} {m.unit}, '
                f'period {m.period:.4f} s{feet}')
    return (f'{m.label}: amplitude {m.amplitude_reached:.5f} {m.unit} against the target '
            f'{m.target:g} ({100 * (m.amplitude_reached / m.target - 1):+.1f} %), period '
            f'{m.period:.4f} s against the exact normal mode\'s {m.period_exact:.4f} s, '
            f'{m.manifold_distance:.3g} from the manifold, energy {m.energy:.5f} J '
            f'(exact {m.energy_exact:.5f} J){feet}')
