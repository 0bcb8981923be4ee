"""The paper's figures of recorded runs, as PNG files (matplotlib, imported when drawing).

:func:`write_figures`: the mode and its manifold over time (the paper's Fig. 4), the body's path
(Fig. 5a), the steady trajectories on the Eigenmanifold (Fig. 5b) and the energies with the band.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from softleg_control.bags.leg_metrics import true_energy_series
from softleg_control.bags.reading import Run
from softleg_control.bags.runs import (
    controller_parameters,
    model_energy_series,
    run_embedding,
    run_label,
    run_model,
    state_series,
)
from softleg_control.bags.signals import steady_mask

__all__ = [
    'write_figures',
]


def write_figures(runs: Sequence[Run], directory: str | Path) -> list[Path]:
    """The paper's figures for ``runs`` as PNG files in ``directory`` (created if missing).

    - ``fig4_<run>.png``: every coordinate over time (``theta`` and ``r`` for the leg), the
      non-modal ones with their manifold reference ``X`` (the paper's Fig. 4), one per run;
    - ``fig5a_cartesian.png``: the body's path in the sagittal plane, every run (Fig. 5a; for
      models with a ``body_position``);
    - ``fig5b_manifold.png``: the steady-state trajectories ``(x_m, x_m_dot, q_k)`` on the
      surface ``q_k = X_k(x_m, x_m_dot)`` of the first non-modal coordinate (Fig. 5b);
    - ``energy.png``: model and true energy over time with the band ``[E-, E+]``.

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use('Agg')

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if not runs:
        return []
    model = run_model(runs[0])
    embedding = run_embedding(runs[0])
    series = [state_series(run, model) for run in runs]
    written = _mode_figures(model, embedding, runs, series, directory)
    if hasattr(model, 'body_position'):
        written.append(_path_figure(model, runs, series, directory))
    written.append(_manifold_figure(model, embedding, runs, series, directory))
    written.append(_energy_figure(model, runs, directory))
    return written


def _mode_figures(model, embedding, runs: Sequence[Run], series, directory: Path) -> list[Path]:
    """``fig4_<run>.png`` of each run: the mode and its manifold over time (Fig. 4)."""
    import matplotlib.pyplot as plt

    modal = series[0].modal
    names, units = model.coordinates, model.units
    modal_name, modal_unit = names[modal], units[modal]
    others = [i for i in range(len(names)) if i != modal]

    written = []
    for run, state in zip(runs, series, strict=True):
        fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(10, 2.5 * len(names)))
        axes[0].plot(run.t, state.q[modal], lw=0.8)
        axes[0].set_ylabel(f'{modal_name} [{modal_unit}]')
        X, _ = (embedding.reference(state.q[modal], state.q_dot[modal]) if run.velocity.size
                else (None, None))
        for ax, i in zip(axes[1:], others, strict=True):
            ax.plot(run.t, state.q[i], lw=0.8, label=names[i])
            if f'X_{names[i]}' in run.state:
                ax.plot((run.state_t_ns - run.t_ns[0]) * 1e-9, run.state[f'X_{names[i]}'], '--',
                        lw=0.8, label=f'X({modal_name}, {modal_name}_dot)')
            elif X is not None:
                ax.plot(run.t, X[i], '--', lw=0.8, label=f'X({modal_name}, {modal_name}_dot), '
                        'refit')
            ax.set_ylabel(f'{names[i]} [{units[i]}]')
            ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small')  # off X
        axes[-1].set_xlabel('t [s]')
        axes[0].set_title(f'{run_label(run)}: the mode and its manifold')
        written.append(_save(fig, directory / f'fig4_{run.name}.png'))
    return written


def _path_figure(model, runs: Sequence[Run], series, directory: Path) -> Path:
    """``fig5a_cartesian.png``: the body's path in the sagittal plane (Fig. 5a)."""
    import matplotlib.pyplot as plt

    # one row per run on shared axes: the arcs nest (same circle, other amplitudes), and
    # the body moves far less up than sideways, so an equal aspect would flatten them
    fig, axes = plt.subplots(len(runs), 1, sharex=True, sharey=True, squeeze=False,
                             figsize=(7, 1.2 + 1.3 * len(runs)))
    for ax, run, state, color in zip(axes[:, 0], runs, series, _colors(len(runs)),
                                     strict=True):
        steady = steady_mask(run.t)
        px, py = model.body_position(*(q[steady] for q in state.q))
        ax.plot(px, py, lw=1.0, color=color)
        ax.set_ylabel('y [m]')
        ax.text(0.01, 0.9, run_label(run), transform=ax.transAxes, va='top',
                fontsize='small')
    axes[-1, 0].set_xlabel('x [m]')
    axes[0, 0].set_title('body path (steady state), one run per row')
    return _save(fig, directory / 'fig5a_cartesian.png')


def _manifold_figure(model, embedding, runs: Sequence[Run], series, directory: Path) -> Path:
    """``fig5b_manifold.png``: the steady trajectories on the Eigenmanifold (Fig. 5b)."""
    import matplotlib.pyplot as plt

    modal = series[0].modal
    names, units = model.coordinates, model.units
    modal_name, modal_unit = names[modal], units[modal]
    others = [i for i in range(len(names)) if i != modal]
    rate_label = f'{modal_name}_dot [{modal_unit}/s]'

    fig = plt.figure(figsize=(9, 6.5))
    # drawn in call order, the trajectories over the surface (mplot3d would sort them under it)
    ax = fig.add_subplot(projection='3d', computed_zorder=False)
    first = others[0]
    # the surface over the fit domain, cut to 1.3x the runs' steady swing: the orbits fill it
    swing = max(np.nanmax(np.abs(state.q[modal][steady_mask(run.t)]
                                 - embedding.modal_equilibrium))
                for run, state in zip(runs, series, strict=True))
    amplitude = min(embedding.amplitude, 1.3 * swing) if swing > 0 else embedding.amplitude
    radius, angle = np.meshgrid(np.linspace(0.0, 1.0, 41), np.linspace(0.0, 2 * np.pi, 121))
    grid_u = embedding.modal_equilibrium + amplitude * radius * np.cos(angle)
    grid_rate = embedding.frequency * amplitude * radius * np.sin(angle)
    ax.plot_surface(grid_u, grid_rate, embedding.reference(grid_u, grid_rate)[0][first],
                    cmap='Greys', alpha=0.3, linewidth=0, antialiased=True, rcount=41,
                    ccount=121, zorder=1)
    for run, state, color in zip(runs, series, _colors(len(runs)), strict=True):
        steady = steady_mask(run.t)
        rate = (state.q_dot[modal] if run.velocity.size
                else _state_on(run, f'{modal_name}_dot'))
        ax.plot(state.q[modal][steady], rate[steady], state.q[first][steady], lw=1.4,
                color=color, label=run_label(run), zorder=3)
    ax.set_xlabel(f'{modal_name} [{modal_unit}]')
    ax.set_ylabel(rate_label)
    ax.set_zlabel(f'{names[first]} [{units[first]}]')
    ax.set_title('steady trajectories on the Eigenmanifold (grey)')
    ax.legend(loc='upper left', bbox_to_anchor=(1.08, 1.0), fontsize='small')
    return _save(fig, directory / 'fig5b_manifold.png')


def _energy_figure(model, runs: Sequence[Run], directory: Path) -> Path:
    """``energy.png``: model and true energy over time with the band ``[E-, E+]``."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4))
    drawn = ['model energy E(X, Xdot)']
    for run in runs:
        te, energy, _ = model_energy_series(run, model)
        line, = ax.plot(te, energy, lw=0.8, label=f'{run_label(run)}: E(X, Xdot)')
        t_true, true_energy = true_energy_series(run)
        if np.any(np.isfinite(true_energy)):
            ax.plot(t_true, true_energy, lw=0.6, ls='--', color=line.get_color(),
                    label=f'{run_label(run)}: true')
            drawn[1:] = ['true energy (dashed)']
    params = controller_parameters(runs[0])
    band = [key for key in ('energy_lower', 'energy_upper') if key in params]
    for key in band:
        ax.axhline(float(params[key]), color='k', ls=':', lw=1.0)
    if band:
        drawn.append('the band [E-, E+] (dotted)')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('energy [J]')
    ax.set_title(', '.join(drawn[:-1]) + ' and ' + drawn[-1] if len(drawn) > 1 else drawn[0])
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='x-small')  # off the data
    return _save(fig, directory / 'energy.png')


def _state_on(run: Run, name: str) -> np.ndarray:
    """Controller state ``name`` at the joint state stamps (NaN where there is none)."""
    out = np.full(run.t_ns.shape, np.nan)
    if name in run.state:
        index = np.searchsorted(run.t_ns, run.state_t_ns)
        ok = index < run.t_ns.size
        out[index[ok]] = run.state[name][ok]
    return out


def _colors(n: int) -> list:
    """``n`` distinct colours in run order (viridis, its too-light end left out)."""
    import matplotlib

    return [matplotlib.colormaps['viridis'](x) for x in np.linspace(0.0, 0.85, max(n, 1))][:n]


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    from softleg_control.tools.output import replacing

    fig.tight_layout()
    try:
        with replacing(path) as partial:
            fig.savefig(partial, dpi=110)
    finally:
        plt.close(fig)
    return path
