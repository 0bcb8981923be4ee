"""Run every benchmark script ``bench/bench_*.py`` in turn (``make bench``).

Each script prints its own results; pass names to run a subset:
``python bench/run.py manifold controller``. The last lines name the benches that missed a
target (status 1: with the load average, and whether the load explains it) and those that could
not measure (any other status: each has said why in one line, :mod:`verdict`). Exit status 0,
1 when a target was missed, 2 when a bench failed.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
from verdict import FAILED, MISSED, busy, load

HERE = Path(__file__).resolve().parent


def main(argv: list[str], folder: Path = HERE) -> int:
    scripts = sorted(folder.glob('bench_*.py'))
    if argv:
        scripts = [s for s in scripts if s.stem.removeprefix('bench_') in argv]
    print(f'machine: {platform.processor() or platform.machine()}, {platform.python_version()}, '
          f'numpy {np.__version__}')
    missed, failed = [], []
    for script in scripts:
        print(f'\n=== {script.stem} ===', flush=True)
        status = subprocess.run([sys.executable, str(script)]).returncode
        if status == MISSED:
            missed.append(script.stem)
        elif status != 0:
            failed.append(f'{script.stem} (status {status})')
    average = load()
    if missed:
        why = ('targets are for a quiet machine' if busy(average) else
               'the machine is not busy')
        print(f'\nmissed a target at load {average:.1f} ({why}): {", ".join(missed)}')
    if failed:
        print(f'\nfailed (nothing measured; the reason is above): {", ".join(failed)}')
    return FAILED if failed else MISSED if missed else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
