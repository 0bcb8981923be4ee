"""REPORT.md section "The soft quadruped": each mode excited and held on MuJoCo (``make report``).

Runs ``softleg-experiment --robot quadruped --mode M`` for the three modes at the issue's
targets (heave 0.01 m, pitch 0.02 rad, sway 0.05 m: :data:`TARGETS`), reads each bag's joint
states, controller state, ``/body/odometry`` and ``/feet/contacts``, and checks on the ground
truth (the odometry):

- reached: a positive turning point of the modal coordinate within :data:`TOLERANCE` (5 %) of
  the target, at ``t_reach``;
- held: every positive turning point of the next :data:`HOLD` seconds within 5 % (the run must
  last that long);
- period: the median period of the held oscillation against the exact normal mode's
  (:func:`~softleg_control.manifold.normal_modes.nnm_family` at the target), within 2 %;
- on the manifold: each other body coordinate's largest deviation from the run's embedding
  ``X_k(x_m, x_m_dot)`` over the hold, below 10 % of that coordinate's excursion along the exact
  orbit (or 0.1 mm / 0.1 mrad where the orbit leaves it at rest);
- feet: the smallest normal force of any foot over the run > 0 (no foot leaves the floor), the
  largest horizontal drift of a foot centre (slip) below 1 mm.

and, in a second run per mode, a push on the body (:data:`PUSHES` at :data:`PUSH_TIME`): the
largest turning-point error after it and the time until the turning points are back in the band
for good (:data:`SETTLED` s at least), with the feet's checks.

The section is written between ``<!-- quadruped:begin -->`` and ``<!-- quadruped:end -->``
(other sections kept); figures go to ``--figures``: the body trajectories against the exact
normal modes, and the quadruped drawn over one period of each mode.

Usage::

    python -m report.quadruped_report --out runs/quadruped --report REPORT.md \
        --figures docs/figures/quadruped
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from report import section_parser
from report.paper_report import write_section
from softleg_control.bags.reading import load_body, load_run
from softleg_control.bags.runs import controller_parameters, run_embedding, run_model
from softleg_control.bags.signals import manifold_deviation, turning_points, upward_period
from softleg_control.errors import SoftlegError
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.tools.cli import command
from softleg_sim.engines.mujoco import CONTACT_FRICTION_DAMPING

BEGIN = '<!-- quadruped:begin -->'
END = '<!-- quadruped:end -->'

TARGETS = {'heave': 0.01, 'pitch': 0.02, 'sway': 0.05}
"""Amplitude targets of the modal coordinate per mode (z [m], psi [rad], x [m])."""

TOLERANCE = 0.05
"""Relative band of a reached and held amplitude."""

HOLD = 20.0
"""Time [s] the amplitude must stay in the band after it is reached."""

PERIOD_LIMIT = 0.02
"""Largest relative difference of the held period from the exact normal mode's."""

MANIFOLD_FRACTION = 0.1
"""Largest deviation from the manifold, as a fraction of the coordinate's excursion."""

MANIFOLD_FLOOR = 1e-4
"""Deviation limit [m or rad] of a coordinate the exact orbit leaves at rest."""

SLIP_LIMIT = 1e-3
"""Largest foot drift [m] of feet that do not slip."""

DURATION = 35.0
"""Simulated time of each run [s]: the slowest mode (sway) reaches its target in about 10 s."""

PUSHES = {'heave': (0.0, 20.0, 0.05), 'pitch': (5.0, 0.0, 0.1), 'sway': (5.0, 0.0, 0.1)}
"""Push on the body's centre per mode: ``(forward [N], up [N], duration [s])`` (the leg studies'
``effects.push_*``); a forward push on the centre of mass excites sway, not pitch."""

PUSH_TIME = 15.0
"""When the push starts [s] (every mode holds its target by then)."""

PUSH_RUN = 35.0
"""Simulated time of a push run [s]."""

SETTLED = 5.0
"""Time [s] the amplitude must stay in the band for the mode to count as recovered."""


@dataclass(frozen=True)
class ModeResult:
    """What one mode's run shows (units of the modal coordinate unless said)."""

    mode: str
    coordinate: str
    unit: str
    target: float
    reached_at: float
    held_min: float
    held_max: float
    held: bool
    period: float
    exact_period: float
    deviations: dict[str, tuple[float, float]]
    min_normal_force: float
    slip: float
    friction_ratio: float
    duration: float

    @property
    def reached(self) -> bool:
        """Whether a turning point came within the band."""
        return math.isfinite(self.reached_at)

    @property
    def period_ok(self) -> bool:
        """Whether the held period is within :data:`PERIOD_LIMIT` of the exact one."""
        return abs(self.period / self.exact_period - 1.0) <= PERIOD_LIMIT

    @property
    def on_manifold(self) -> bool:
        """Whether every other coordinate stays within its limit."""
        return all(dev <= limit for dev, limit in self.deviations.values())

    @property
    def feet_ok(self) -> bool:
        """Every foot loaded throughout and none drifting a millimetre."""
        return self.min_normal_force > 0.0 and self.slip < SLIP_LIMIT

    @property
    def verdict(self) -> bool:
        """Every check passed."""
        return self.reached and self.held and self.period_ok and self.on_manifold \
            and self.feet_ok


def run_mode(mode: str, out: Path, duration: float, backend: str, push: bool = False) -> Path:
    """Run the experiment for ``mode`` at its target (and its push); returns the bag directory.

    Raises
    ------
    SoftlegError
        If the experiment fails.
    """
    from softleg_sim.tools.experiment_cli import main as experiment

    folder = out / (f'{mode}_push' if push else mode)
    extra = []
    if push:
        fx, fz, length = PUSHES[mode]
        extra = [f'--set=simulator.effects.{name}={value!r}' for name, value in (
            ('push_force_x', fx), ('push_force_y', fz), ('push_time', PUSH_TIME),
            ('push_duration', length))]
    status = experiment(['--robot', 'quadruped', '--mode', mode, '--amplitude',
                         str(TARGETS[mode]), '--duration', str(duration), '--backend', backend,
                         '--out', str(folder), '--overwrite', '--no-figures'] + extra)
    if status != 0:
        raise SoftlegError(f'softleg-experiment of the {mode} mode failed (status {status})')
    return folder / f'{mode}_{TARGETS[mode]:g}'


def evaluate(bag: Path):
    """The :class:`ModeResult` of one run's bag, with what the figures need."""
    run = load_run(bag)
    body = load_body(bag)
    model = run_model(run)
    mode = controller_parameters(run)['mode']
    target = float(controller_parameters(run)['amplitude_target'])
    m = model.modal_index(mode)
    q0 = model.equilibrium()
    t = body.t
    u = body.q[m] - q0[m]
    up_t, up = turning_points(t, u)
    inside = np.abs(up / target - 1.0) <= TOLERANCE
    reached_at = float(up_t[np.argmax(inside)]) if inside.any() else math.nan
    window = (t >= reached_at) & (t <= reached_at + HOLD) if inside.any() else t < 0
    held_peaks = up[(up_t >= reached_at) & (up_t <= reached_at + HOLD)] if inside.any() \
        else np.empty(0)
    held = bool(inside.any() and t[-1] >= reached_at + HOLD and held_peaks.size
                and np.all(np.abs(held_peaks / target - 1.0) <= TOLERANCE))
    period = upward_period(t[window], u[window], 0.05 * target)
    (orbit,) = nnm_family(model, [target], mode=mode)
    deviations = {}
    for name, deviation in manifold_deviation(model, run_embedding(run), body.q[:, window],
                                              body.q_dot[:, window], m).items():
        k = model.coordinates.index(name)
        excursion = float(np.max(np.abs(orbit.q[k] - q0[k])))
        deviations[name] = (deviation, max(MANIFOLD_FRACTION * excursion, MANIFOLD_FLOOR))
    result = ModeResult(mode, model.coordinates[m], model.units[m], target, reached_at,
                        float(held_peaks.min()) if held_peaks.size else math.nan,
                        float(held_peaks.max()) if held_peaks.size else math.nan, held,
                        period, orbit.period, deviations, body.min_normal_force, body.slip,
                        body.friction_ratio, float(t[-1]))
    return result, dict(t=t, q=body.q, q_dot=body.q_dot, window=window, orbit=orbit, q0=q0,
                        model=model, modal=m)


@dataclass(frozen=True)
class PushResult:
    """What one mode's push run shows."""

    mode: str
    push: tuple[float, float, float]
    largest_error: float
    recovery: float
    min_normal_force: float
    slip: float

    @property
    def recovered(self) -> bool:
        """Back in the band and held there for :data:`SETTLED` s before the run ends."""
        return math.isfinite(self.recovery)


def _turning_points(body, model, mode: str):
    """Times [s] and values of the positive turning points of ``q_m - q*_m``."""
    m = model.modal_index(mode)
    return (body.t, *turning_points(body.t, body.q[m] - model.equilibrium()[m]))


def evaluate_push(bag: Path) -> PushResult:
    """The :class:`PushResult` of a push run's bag (after :data:`PUSH_TIME`)."""
    run = load_run(bag)
    body = load_body(bag)
    model = run_model(run)
    params = controller_parameters(run)
    mode, target = params['mode'], float(params['amplitude_target'])
    push = PUSHES[mode]
    t, times, peaks = _turning_points(body, model, mode)
    end = PUSH_TIME + push[2]
    after = np.flatnonzero(times >= end)
    errors = np.abs(peaks[after] / target - 1.0)
    bad = after[errors > TOLERANCE]
    first = after[0] if not bad.size else bad[-1] + 1
    recovery = (float(times[first] - end) if first < times.size
                and t[-1] - times[first] >= SETTLED else math.nan)
    return PushResult(mode, push, float(errors.max()) if errors.size else math.nan,
                      max(recovery, 0.0), body.min_normal_force, body.slip)


# ----------------------------------------------------------------- figures


def trajectory_figure(path: Path, evaluated) -> Path:
    """Per mode: each other coordinate against the modal one over the hold, exact orbit over."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11.0, 7.0), layout='constrained')
    panels = figure.subplots(2, len(evaluated), squeeze=False)
    for column, (result, data) in enumerate(evaluated):
        model, m, q0, orbit = data['model'], data['modal'], data['q0'], data['orbit']
        w = data['window']
        others = [k for k in range(3) if k != m]
        for row, k in enumerate(others):
            axes = panels[row][column]
            axes.plot(data['q'][m][w] - q0[m], data['q'][k][w] - q0[k], color='tab:blue',
                      linewidth=0.6, label='MuJoCo (hold)')
            axes.plot(orbit.q[m] - q0[m], orbit.q[k] - q0[k], color='black', linewidth=1.2,
                      linestyle='--', label='exact normal mode')
            axes.set_xlabel(f'{model.coordinates[m]} - {model.coordinates[m]}* '
                            f'[{model.units[m]}]')
            axes.set_ylabel(f'{model.coordinates[k]} - {model.coordinates[k]}* '
                            f'[{model.units[k]}]')
            axes.set_title(f'{result.mode}: {model.coordinates[k]} on the manifold')
            axes.grid(True, alpha=0.3)
            if row == 0 and column == 0:
                axes.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path


def picture_figure(path: Path, evaluated, scale: float = 3.0) -> Path:
    """The quadruped over one period of each mode, the motion exaggerated ``scale`` times."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(12.0, 4.0), layout='constrained')
    panels = figure.subplots(1, len(evaluated), squeeze=False)[0]
    for axes, (result, data) in zip(panels, evaluated, strict=True):
        model, q0, orbit = data['model'], data['q0'], data['orbit']
        params = model.params
        b, a = params.leg.link_length, params.hip_offset
        samples = np.linspace(0, orbit.t.size - 1, 9)[:-1].astype(int)
        colours = [f'C{i}' for i in range(len(samples))]
        for colour, i in zip(colours, samples, strict=True):
            q = q0 + scale * (orbit.q[:, i] - q0)
            x, z, psi = q
            x1, x2 = model.link_angles(q)
            for leg, side in enumerate((1.0, 1.0, -1.0, -1.0)):
                if leg % 2:
                    continue   # left and right legs coincide in the plane
                foot = np.array([side * a, 0.0])
                knee = foot + b * np.array([math.sin(x1[leg]), math.cos(x1[leg])])
                hip = knee + b * np.array([math.sin(x2[leg]), math.cos(x2[leg])])
                axes.plot(*np.array([foot, knee, hip]).T, color=colour, linewidth=1.0)
            ends = np.array([[x - a * math.cos(psi), z - a * math.sin(psi)],
                             [x + a * math.cos(psi), z + a * math.sin(psi)]])
            axes.plot(*ends.T, color=colour, linewidth=3.0)
        axes.axhline(0.0, color='grey', linewidth=0.8)
        axes.set_aspect('equal')
        axes.set_title(f'{result.mode}, {result.target:g} {result.unit} (motion x{scale:g}), '
                       f'T = {orbit.period:.3f} s')
        axes.set_xlabel('x [m]')
        axes.set_ylabel('z [m]')
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path


# ----------------------------------------------------------------- section


def _yes(ok: bool) -> str:
    return 'yes' if ok else '**no**'


def section(results: Sequence[ModeResult], figures: Path, report: Path, duration: float,
            backend: str, pushes: Sequence[PushResult] = ()) -> str:
    """The Markdown section (between the markers)."""
    rel = Path(os.path.relpath(figures, report.parent))
    lines = [
        '## The soft quadruped', '',
        'Four soft legs under one 12 kg body (`docs/MODEL.md` section 9) on MuJoCo, feet in '
        'frictional contact with the floor (the model pins them). Each mode is excited from '
        f'rest at the equilibrium by the same controller (`softleg-experiment --robot quadruped '
        f'--mode M --amplitude A`, {backend} backend, {duration:g} s at 1 kHz, ideal profile): '
        'the adaptive law on the energy of the exact normal mode of amplitude A, the mode\'s '
        'order-4 embedding, the generalized forces to the eight joints by least norm. Checked '
        'on the ground truth (`/body/odometry`, `/feet/contacts`); every verdict is computed '
        f'(`report/quadruped_report.py`): reached and held = every positive turning '
        f'point within {100 * TOLERANCE:g} % of A for {HOLD:g} s after the first one in the '
        f'band; period within {100 * PERIOD_LIMIT:g} % of the exact normal mode\'s; on the '
        f'manifold = each other body coordinate within {100 * MANIFOLD_FRACTION:g} % of its '
        'excursion along the exact orbit from the embedding `X(x_m, x_m_dot)` over the hold; '
        f'feet = every normal force > 0 and every foot centre within {1e3 * SLIP_LIMIT:g} mm of '
        'where it started.', '',
        '| mode | target | reached at [s] | held turning points | period / exact [s] | '
        'other coordinates: max deviation (limit) | min normal force [N] | slip [mm] | '
        'verdict |',
        '|---|---|---|---|---|---|---|---|---|']
    for r in results:
        devs = ', '.join(f'{name} {_scaled(dev, name)} ({_scaled(limit, name)})'
                         for name, (dev, limit) in r.deviations.items())
        lines.append(
            f'| {r.mode} | {r.coordinate} {r.target:g} {r.unit} | {r.reached_at:.2f} | '
            f'{r.held_min:.5f} .. {r.held_max:.5f} ({_yes(r.held)}) | {r.period:.4f} / '
            f'{r.exact_period:.4f} ({_yes(r.period_ok)}) | {devs} ({_yes(r.on_manifold)}) | '
            f'{r.min_normal_force:.2f} | {1e3 * r.slip:.3f} ({_yes(r.feet_ok)}) | '
            f'{_yes(r.verdict)} |')
    failed = [r.mode for r in results if not r.verdict]
    lines += ['', ('Every mode passes every check.' if not failed else
                   f'Not every check passes: {", ".join(failed)} (the table says which).')]
    creep = ', '.join(f'{r.mode} {1e6 * r.slip / r.duration:.0f} um/s' for r in results)
    lines.append(
        'The feet creep: MuJoCo\'s friction rows damp the contact point\'s tangential velocity '
        f'(`solreffriction`, b = {CONTACT_FRICTION_DAMPING:g} 1/s, elliptic cones) and leave out '
        'the legs\' velocity-product term `J_dot q_dot`, so a stuck foot moves at `(J_dot '
        f'q_dot)_t / b` (tested to 3 %; `softleg_sim/engines/mujoco.py`). The largest foot '
        f'drift of each run over its length: {creep} (with solref\'s own b = 1000 1/s the '
        'pitch run\'s feet drifted 2.07 mm, 59 um/s).')
    for r in results:
        if r.min_normal_force > 0.0 and r.slip >= SLIP_LIMIT:
            lines.append(
                f'The {r.mode} mode\'s feet stay loaded but drift {1e3 * r.slip:.2f} mm in '
                f'{r.duration:g} s ({1e6 * r.slip / r.duration:.0f} um/s) with the tangential '
                f'force at most {r.friction_ratio:.3f} of the normal one (friction coefficient '
                '1): not sliding, a creep of the soft contacts under the fast load oscillation.')
    if pushes:
        lines += ['', f'Pushes on the body\'s centre at t = {PUSH_TIME:g} s of a run of '
                  f'{PUSH_RUN:g} s (the leg studies\' `effects.push_*`): the largest error of a '
                  'turning point after the push, and the time from the end of the push until '
                  f'the turning points are back within {100 * TOLERANCE:g} % and stay there for '
                  f'the rest of the run (at least {SETTLED:g} s).', '',
                  '| mode | push: forward, up, duration | largest error after it | back in the '
                  'band after [s] | min normal force [N] | slip [mm] | verdict |',
                  '|---|---|---|---|---|---|---|']
        for p in pushes:
            ok = p.recovered and p.min_normal_force > 0.0 and p.slip < SLIP_LIMIT
            lines.append(
                f'| {p.mode} | {p.push[0]:g} N, {p.push[1]:g} N, {p.push[2]:g} s | '
                f'{100 * p.largest_error:.1f} % | {p.recovery:.2f} | {p.min_normal_force:.2f} | '
                f'{1e3 * p.slip:.3f} | {_yes(ok)} |')
    lines += ['',
              f'![body trajectories]({rel}/trajectories.png)', '',
              'Body trajectories over the hold (blue) against the exact normal mode of the '
              'target amplitude (dashed): the other two coordinates against the modal one.', '',
              f'![the quadruped moving]({rel}/quadruped.png)', '',
              'The quadruped along each exact normal mode (eight instants of one period, the '
              'motion exaggerated three times; front legs right, knees forward).', '',
              '']
    return '\n'.join(lines)


def _scaled(value: float, name: str) -> str:
    unit = 'mrad' if name == 'psi' else 'mm'
    return f'{1e3 * value:.3f} {unit}'


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Run the three modes, write the section and the figures; returns the exit status."""
    parser = section_parser('quadruped', __doc__,
                            reuse='analyse the bags already in --out instead of running again')
    parser.add_argument('--duration', type=float, default=DURATION)
    parser.add_argument('--backend', choices=('headless', 'ros'), default='headless')
    args = parser.parse_args(argv)
    try:
        evaluated = []
        for mode in TARGETS:
            bag = (args.out / mode / f'{mode}_{TARGETS[mode]:g}' if args.reuse
                   else run_mode(mode, args.out, args.duration, args.backend))
            evaluated.append(evaluate(bag))
        pushes = [evaluate_push(args.out / f'{mode}_push' / f'{mode}_{TARGETS[mode]:g}'
                                if args.reuse else run_mode(mode, args.out, PUSH_RUN,
                                                            args.backend, push=True))
                  for mode in TARGETS]
        trajectory_figure(args.figures / 'trajectories.png', evaluated)
        picture_figure(args.figures / 'quadruped.png', evaluated)
        results = [r for r, _ in evaluated]
        write_section(args.report, BEGIN, END, section(results, args.figures, args.report,
                                                       args.duration, args.backend, pushes))
    except (SoftlegError, OSError) as err:
        print(f'quadruped_report: {err}', file=sys.stderr)
        return 1
    for r in results:
        print(f'{r.mode}: reached {r.reached_at:.2f} s, held {r.held}, period {r.period:.4f} / '
              f'{r.exact_period:.4f} s, deviations {r.deviations}, min normal '
              f'{r.min_normal_force:.2f} N, slip {1e3 * r.slip:.3f} mm: '
              f'{"pass" if r.verdict else "FAIL"}')
    for p in pushes:
        print(f'{p.mode} push {p.push}: largest error {100 * p.largest_error:.1f} %, back in '
              f'{p.recovery:.2f} s, min normal {p.min_normal_force:.2f} N, slip '
              f'{1e3 * p.slip:.3f} mm')
    print(f'wrote {args.report} and {args.figures}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
