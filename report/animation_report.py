"""REPORT.md section "Seeing the robot": a still strip and the animation of a run (make report).

Draws the demo sweep's alpha 0.5 bag (:mod:`softleg_control.bags.animation`): a GIF of a few
seconds of the steady swing at a reduced frame rate (small enough for a repository: a few hundred
KB), and a strip of frames over one swing period, side by side; with ``--quadruped-bag`` also a
GIF of a quadruped run (its body at the ``/body/odometry`` pose). The section reports the
frames, the file size and the time it took to render, measured.

Usage::

    python -m report.animation_report --bag runs/demo/alpha_0.5 --report REPORT.md \
        --figures docs/figures/animation [--quadruped-bag runs/demo-quadruped/sway/sway_0.05]
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from report import section_parser
from report.paper_report import write_section
from softleg_control.bags.animation import AnimationResult, animate, still_strip
from softleg_control.bags.leg_metrics import analyze
from softleg_control.bags.reading import load_body, load_run
from softleg_control.bags.runs import run_label
from softleg_control.errors import SoftlegError
from softleg_control.tools.cli import command

__all__ = ['BEGIN', 'END', 'animation_section', 'quadruped_paragraph', 'main']

BEGIN = '<!-- animation:begin -->'
END = '<!-- animation:end -->'

STRIP_FRAMES = 5
"""Frames of the strip, spread over one swing period."""


def animation_section(label: str, result: AnimationResult, strip: Path, strip_times,
                      period: float, start: float, length: float, report_dir: Path) -> str:
    """The Markdown of the section (paths relative to the report's folder)."""
    movie = Path(os.path.relpath(result.path, report_dir)).as_posix()
    still = Path(os.path.relpath(strip, report_dir)).as_posix()
    times = ', '.join(f'{t:.2f}' for t in strip_times)
    return f"""## Seeing the robot

![frames of the {label} run over one swing period]({still})

The {label} run of the demo sweep, drawn from its bag: frames at t = {times} s (one swing
period, {period:.3f} s), left to right. **[The animation]({movie})**: {length:g} s of the steady
swing from t = {start:g} s, {result.frames} frames at {result.fps:g} fps, real time
(x{result.speed:g}), {result.size / 1024:.0f} KiB, rendered in {result.render_time:.1f} s by

    softleg-analyze BAG --animate FILE --start {start:g} --length {length:g} --fps {result.fps:g}

What a frame shows: the foot pinned at the origin, the two segments (blue) at the recorded joint
angles, the body (orange disc) at the hip; the springs in series with the motors (green zigzag
arcs from the motor's square, at the spring's rest angle moved by the motor displacement, to
the link: the arc spans the spring's deflection); the Eigenmanifold reference as a grey ghost,
the leg at `(theta, X_r)` of the controller state (the leg tracks it within a millimetre, so
the ghost is a halo around the leg); the energy bar, the controller's model energy `E(X)`
against the band `[E-, E+]` (yellow) with the true energy as an orange tick; the time.

The same run in Foxglove: open the bag (it carries `/robot_description` and `/tf`) and import
the layout `docs/foxglove/softleg.json`; live, `softleg-experiment --backend headless --live`
and a Foxglove WebSocket connection to `ws://localhost:8765` (README, "Seeing the robot").

"""


def quadruped_paragraph(mode: str, result: AnimationResult, start: float, length: float,
                        report_dir: Path) -> str:
    """The Markdown of the quadruped's animation (paths relative to the report's folder)."""
    movie = Path(os.path.relpath(result.path, report_dir)).as_posix()
    return f"""**[The soft quadruped]({movie})**, the {mode} mode of the quadruped section's run:
{length:g} s from t = {start:g} s, {result.frames} frames at {result.fps:g} fps, real time
(x{result.speed:g}), {result.size / 1024:.0f} KiB, rendered in {result.render_time:.1f} s by the
same command. Side on: the body (orange bar between the hips) at its true pose from
`/body/odometry`, each leg's two links (blue) at the recorded spring angles less the body pitch,
the right legs pale behind the left ones (the planar model moves them alike), the floor; the
Eigenmanifold's body as a grey ghost (the controller state's reference for the coordinates the
mode prescribes, its estimate of the mode's own); the time and the model energy.

"""


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Write the animation, the strip and the section; returns the exit status."""
    parser = section_parser('animation', __doc__, runs=False)
    parser.add_argument('--bag', type=Path, default=Path('runs/demo/alpha_0.5'))
    parser.add_argument('--start', type=float, default=10.0, help='first frame [s]')
    parser.add_argument('--length', type=float, default=4.0, help='simulated time shown [s]')
    parser.add_argument('--fps', type=float, default=12.5, help='frames per second')
    parser.add_argument('--quadruped-bag', type=Path, default=None,
                        help='also animate this quadruped bag (same start, length, fps)')
    args = parser.parse_args(argv)
    try:
        run = load_run(args.bag)
        period = analyze(run).period
        if not math.isfinite(period):
            raise SoftlegError(f'{str(args.bag)!r}: no swing period to spread the strip over')
        figures = args.report.parent / args.figures
        stem = args.bag.name
        result = animate(run, figures / f'{stem}.gif', fps=args.fps, start=args.start,
                         duration=args.length)
        times = args.start + period * np.arange(STRIP_FRAMES) / STRIP_FRAMES
        strip = still_strip(run, figures / f'{stem}_strip.png', times)
        section = animation_section(run_label(run), result, strip, times, period, args.start,
                                    args.length, args.report.parent)
        if args.quadruped_bag is not None:
            quadruped = load_run(args.quadruped_bag)
            walk = animate(quadruped, figures / f'quadruped_{args.quadruped_bag.name}.gif',
                           fps=args.fps, start=args.start, duration=args.length,
                           body=load_body(args.quadruped_bag))
            section += quadruped_paragraph(quadruped.parameters['controller'].get('mode', ''),
                                           walk, args.start, args.length, args.report.parent)
            print(f'wrote {walk.path} ({walk.frames} frames, {walk.size / 1024:.0f} KiB, '
                  f'{walk.render_time:.1f} s)')
        write_section(args.report, BEGIN, END, section)
    except (SoftlegError, OSError) as err:
        print(f'animation_report: error: {err}', file=sys.stderr)
        return 1
    print(f'wrote {args.report} (animation section), {result.path} ({result.frames} frames, '
          f'{result.size / 1024:.0f} KiB, {result.render_time:.1f} s) and {strip}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
