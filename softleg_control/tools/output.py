"""The one rule of every softleg tool for the paths it writes (no ROS).

An output folder (``--out`` of the experiment, ``--figures``) and the folder of an output file
(``--out`` of the rollout, ``--json FILE``, ``--save``, ``--plot``) are created with their
parents when missing, as ``mkdir -p`` does; an existing path of the other kind (a file given
as a folder, a folder given as a file) is refused, and so is a folder that cannot be created.
Each refusal is one :class:`~softleg_control.errors.OutputError` naming the path.

Every file a tool writes (summaries, tables, figures, YAML, JSON) goes first to a temporary
name in its own folder and is renamed over its path only once complete (:func:`replacing`,
:func:`write_text`): a reader never sees half a file, a failed write leaves the earlier file as
it was and no empty one. A write that fails (a full disk, a vanished folder) is one
:class:`~softleg_control.errors.OutputError` naming the path and the free space left
(:func:`write_failure`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from softleg_control.errors import OutputError

__all__ = ['output_folder', 'output_file', 'replacing', 'write_text', 'write_failure',
           'free_space']


def output_folder(path: str | os.PathLike) -> Path:
    """``path`` as an existing folder, created with its parents when missing.

    Raises
    ------
    OutputError
        If ``path`` is a file or cannot be created.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f'{str(path)!r} is a file, not a folder')
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f'cannot create the folder {str(path)!r}: {err.strerror}') from err
    return path


def output_file(path: str | os.PathLike) -> Path:
    """``path`` as a file to write, its folder created with its parents when missing.

    Raises
    ------
    OutputError
        If ``path`` is a folder, or its folder is a file or cannot be created.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f'{str(path)!r} is a folder, not a file')
    output_folder(path.parent)
    return path


def free_space(path: str | os.PathLike) -> str:
    """The free space of the file system holding ``path`` (or its nearest existing parent).

    Text such as ``'1.2 MB free'``; ``'free space unknown'`` when no parent can be read.
    """
    path = Path(os.path.abspath(path))
    for folder in (path, *path.parents):
        try:
            free = shutil.disk_usage(folder).free
        except OSError:
            continue
        for unit, size in (('GB', 1e9), ('MB', 1e6), ('kB', 1e3)):
            if free >= size:
                return f'{free / size:.1f} {unit} free'
        return f'{free} bytes free'
    return 'free space unknown'


def write_failure(path: str | os.PathLike, err: OSError) -> str:
    """One line on a write to ``path`` that failed with ``err``: the path, why, the free space."""
    reason = err.strerror or str(err) or type(err).__name__
    return f'cannot write {str(path)!r}: {reason} ({free_space(path)})'


@contextlib.contextmanager
def replacing(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; renamed over ``path`` when the block ends.

    The temporary name keeps the suffix (``.NAME.PID.tmp.png``: matplotlib picks the format
    from it). It is flushed to the disk before the rename; on any error it is removed and
    ``path`` left as it was.

    Raises
    ------
    OutputError
        If ``path`` cannot be used (:func:`output_file`), the block fails with an ``OSError``,
        or it wrote nothing.
    """
    path = output_file(path)
    partial = path.with_name(f'.{path.stem}.{os.getpid()}.tmp{path.suffix}')
    try:
        yield partial
        with partial.open('rb') as stream:
            if os.fstat(stream.fileno()).st_size == 0:
                raise OutputError(f'nothing written to {str(path)!r}; left as it was')
            os.fsync(stream.fileno())
        os.replace(partial, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            partial.unlink(missing_ok=True)
        raise OutputError(write_failure(path, err)) from err
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`replacing`; returns the path.

    Raises
    ------
    OutputError
        As :func:`replacing`.
    """
    with replacing(path) as partial:
        partial.write_text(text, 'utf8')
    return Path(path)
