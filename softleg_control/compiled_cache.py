"""Where numba keeps softleg's compiled code: a folder keyed by the sources it compiles (no ROS).

numba's ``cache=True`` keys a cached function on its own file only, so a kernel that inlines a
function of another file (every model's control step, whose text is in
:mod:`softleg_control.control.kernels`, inlines that model's maps) would keep running the old
code after that other file changed. Here the cache folder is named
by a hash of every softleg source file that uses numba (directly, or through
:mod:`softleg_control.jit`): any edit to one of them gives a new,
empty folder, and every kernel is compiled afresh from the current sources. An energy law's
compiled twin (:mod:`softleg_control.control.energy_law`) is called through its address, never
inlined into a step: numba keys it on its own module's file, wherever that module lives, and
the softleg helpers it inlines key the folder.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ['use_source_keyed_cache']

_PACKAGES = ('softleg_control', 'softleg_sim')
"""The packages whose numba sources key the cache (siblings of this package)."""


def use_source_keyed_cache() -> Path:
    """Point numba's cache at ``BASE/softleg-<hash>`` and return that folder.

    ``BASE`` is ``$NUMBA_CACHE_DIR`` when the user set it (an inherited ``softleg-<hash>``
    folder's parent otherwise), else ``$XDG_CACHE_HOME/softleg`` (``~/.cache/softleg``).
    ``<hash>`` is the SHA-256 of the path and bytes of every ``.py`` file of
    :data:`_PACKAGES` that mentions numba or imports :mod:`softleg_control.jit`. Must run
    before numba compiles or loads a kernel: :mod:`softleg_control.jit` calls it before it
    imports numba.
    """
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((root / package).rglob('*.py')):
            data = path.read_bytes()
            if b'numba' in data or b'softleg_control.jit' in data:
                digest.update(str(path.relative_to(root)).encode() + b'\0' + data + b'\0')
    key = f'softleg-{digest.hexdigest()[:16]}'
    given = os.environ.get('NUMBA_CACHE_DIR')
    if given:
        base = Path(given).parent if Path(given).name.startswith('softleg-') else Path(given)
    else:
        base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'softleg'
    folder = base / key
    os.environ['NUMBA_CACHE_DIR'] = str(folder)   # read by numba at import, and by children
    config = sys.modules.get('numba.core.config')
    if config is not None:   # numba was imported first: set what its decorators will read
        config.CACHE_DIR = str(folder)
    return folder
