"""Run every benchmark script ``bench/bench_*.py`` in turn (``make bench``).

Each script prints its own results; pass names to run a subset:
``python bench/run.py manifold controller``.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str]) -> int:
    here = Path(__file__).resolve().parent
    scripts = sorted(here.glob('bench_*.py'))
    if argv:
        scripts = [s for s in scripts if s.stem.removeprefix('bench_') in argv]
    print(f'machine: {platform.processor() or platform.machine()}, {platform.python_version()}, '
          f'numpy {np.__version__}')
    failed = []
    for script in scripts:
        print(f'\n=== {script.stem} ===', flush=True)
        if subprocess.run([sys.executable, str(script)]).returncode != 0:
            failed.append(script.stem)
    if failed:
        print(f'\nfailed: {", ".join(failed)}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
