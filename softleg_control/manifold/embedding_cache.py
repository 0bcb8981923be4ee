"""A user cache of fitted embeddings, keyed by everything the fit depends on (no ROS).

Fitting an embedding at start-up takes seconds (the normal-mode family that sets the fit
domain, scipy's integrators); the controller node stores what it fitted here and, at its next
start with the same parameters, loads it instead. A file is named by the SHA-256 of

- the settings given (the node's parameters: JSON of the sorted items), with the bytes of every
  setting that names a file (a URDF, a springs file), and
- the path and bytes of every ``.py`` file of :mod:`softleg_control` (the fit's code: any edit
  gives a new key, as :mod:`softleg_control.compiled_cache` does for numba),

so a stored embedding is never stale. Files are JSON (:meth:`Embedding.save`), written to a
temporary name and renamed: a node reading concurrently sees a whole file or none.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from softleg_control.errors import EmbeddingError
from softleg_control.manifold.embedding import Embedding

__all__ = ['cache_folder', 'cache_path', 'store']


def cache_folder() -> Path:
    """``$XDG_CACHE_HOME/softleg/embeddings`` (``~/.cache/softleg/embeddings``)."""
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return base / 'softleg' / 'embeddings'


def _sources_digest() -> bytes:
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob('*.py')):
        digest.update(str(path.relative_to(root)).encode() + b'\0' + path.read_bytes() + b'\0')
    return digest.digest()


def cache_path(settings: Mapping[str, Any]) -> Path:
    """Where the embedding fitted with ``settings`` (JSON-serializable values) is kept."""
    digest = hashlib.sha256(_sources_digest())
    items = sorted(settings.items())
    digest.update(json.dumps(items, default=repr).encode())
    for _, value in items:
        if isinstance(value, str) and value and '\n' not in value and os.path.isfile(value):
            digest.update(b'\0' + Path(value).read_bytes())
    return cache_folder() / f'{digest.hexdigest()[:32]}.json'


def store(embedding: Embedding, path: Path) -> None:
    """Write ``embedding`` to ``path`` whole (a temporary file renamed).

    Raises
    ------
    EmbeddingError
        If the folder cannot be created or written.
    """
    partial = path.with_name(f'.{path.stem}.{os.getpid()}.json')
    try:
        embedding.save(partial)
        os.replace(partial, path)
    except OSError as err:
        raise EmbeddingError(f'could not write embedding {str(path)!r}: {err}') from None
    finally:
        partial.unlink(missing_ok=True)
