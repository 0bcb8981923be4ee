"""What every bench script says of a target and of a run that could not be measured.

- :func:`verdict` is the word beside a target: ``ok`` or ``MISSED``, with the 1-minute load
  average; a miss above one runnable process per core says ``MISSED at load X (targets are for
  a quiet machine)``: the targets are set on a quiet machine, a busy one misses them without
  the code having changed.
- :func:`run` runs a script's ``main`` and turns an exception (a run that did not complete:
  the number does not exist) into one line ``bench_NAME: failed: WHY`` on stderr and status
  :data:`FAILED`, apart from status 1 (a target missed); a longer message (a node's log) goes
  to a file that line names.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ['FAILED', 'MISSED', 'busy', 'load', 'run', 'verdict']

MISSED = 1
"""Exit status of a script that measured and missed a target."""
FAILED = 2
"""Exit status of a script whose run did not complete (nothing measured)."""


def load() -> float:
    """The 1-minute load average (runnable processes, averaged)."""
    return os.getloadavg()[0]


def busy(average: float | None = None) -> bool:
    """Whether the load average is above the number of cores (the targets assume it is not)."""
    return (load() if average is None else average) > (os.cpu_count() or 1)


def verdict(passed: bool) -> str:
    """The word beside a target, with the load average (module docstring).

    ``ok (load X)``, ``MISSED (load X)`` or, on a busy machine, ``MISSED at load X (targets
    are for a quiet machine)``.
    """
    average = load()
    if passed:
        return f'ok (load {average:.1f})'
    if busy(average):
        return f'MISSED at load {average:.1f} (targets are for a quiet machine)'
    return f'MISSED (load {average:.1f})'


def run(main: Callable[[], int], name: str | None = None) -> int:
    """Status of ``main()``; an exception becomes one line on stderr and :data:`FAILED`."""
    name = name or Path(sys.argv[0]).stem
    try:
        return main()
    except Exception as err:   # a bench reports whatever stopped it, in one line
        text = str(err).strip() or type(err).__name__
        first, _, rest = text.partition('\n')
        where = ''
        if rest:
            log = Path(tempfile.gettempdir()) / f'softleg-{name}.log'
            log.write_text(text + '\n')
            where = f' (full message in {log})'
        print(f'{name}: failed: {type(err).__name__}: {first}{where}', file=sys.stderr,
              flush=True)
        return FAILED
