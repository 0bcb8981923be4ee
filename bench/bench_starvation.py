"""Starvation, repeated: falls, control share and recovery of the loop starved by CPU hogs.

``python bench/bench_starvation.py [--runs 10] [--hogs-per-core 3]``

Each run is ``test/test_starvation.py``'s: the three processes realtime at 1 kHz at normal
priority (no ``SCHED_FIFO``), ``--hogs-per-core`` busy loops per core for 5 s from 3 s in, 5 s
after them. Prints per run the share of states stepped on a controller command before and
during the hogs, the time from the hogs' end to control back (judged, as the test does, only
where at least half the states were controlled before the hogs), whether the leg fell (the
simulator's exit status: 1 on a fall or the singularity) and whether ``/diagnostics`` said
ERROR with the cause; then the totals and the load (``os.getloadavg``). Target: no fall.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

import verdict  # noqa: E402
from test_starvation import figures, starvation  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=10)
    parser.add_argument('--hogs-per-core', type=int, default=3)
    args = parser.parse_args()
    falls, recoveries, said = 0, [], 0
    for k in range(1, args.runs + 1):
        with tempfile.TemporaryDirectory() as work:
            r = starvation(Path(work), args.hogs_per_core)
            f = figures(r)
        fell = r['code'] != 0
        falls += fell
        reported = any(m.startswith(('starved', 'late states'))
                       for ms in f['errors'].values() for _, m in ms)
        said += reported
        judged = f['before'] >= 0.5 and not math.isnan(f['recovery'])
        if judged:
            recoveries.append(f['recovery'])
        print(f'run {k}: {r["hogs"]} hogs; controlled {100 * f["before"]:.1f} % before, '
              f'{100 * f["during"]:.1f} % during; control back '
              + (f'{f["recovery"]:.3f} s after the hogs' if judged else 'not judged')
              + f'; {"FELL" if fell else "no fall"}; ERROR with the cause '
              f'{"yes" if reported else "no"}', flush=True)
    print(f'{args.runs} runs, {args.hogs_per_core} hogs per core: {falls} falls; ERROR said in '
          f'{said}; control back after p50 '
          f'{statistics.median(recoveries) if recoveries else math.nan:.3f} s, max '
          f'{max(recoveries) if recoveries else math.nan:.3f} s ({len(recoveries)} runs judged)')
    passed = falls == 0
    print(f'target: no fall  {verdict.verdict(passed)}')
    return 0 if passed else verdict.MISSED


if __name__ == '__main__':
    sys.exit(verdict.run(main))
