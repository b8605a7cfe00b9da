"""Atomic writes: a temporary file in the same folder, fsync, then rename.

A reader (or a run killed at any moment) sees either the old file, the new
one, or none: never half a file.

Fault injection for the crash-safety tests: with ``TMPS_FAULT_KILL_AT=NAME``
in the environment, the process SIGKILLs itself after writing the temporary
file of ``NAME`` and before renaming it, the worst moment to die; with
``TMPS_FAULT_FULL_AT=NAME`` the write of ``NAME`` fails there as on a full
disk (OSError ENOSPC), the temporary file removed.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _file_mode()


@contextmanager
def atomic_path(path, keep_extension: bool = False):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success.

    ``keep_extension`` ends the temporary name in ``path``'s own extension
    (``.x.mp4.abc.tmp.mp4``), for writers that pick the format from it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = ".tmp" + (path.suffix if keep_extension else "")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes 0600; outputs are ordinary files
        if os.environ.get("TMPS_FAULT_KILL_AT") == path.name:
            os.kill(os.getpid(), signal.SIGKILL)
        if os.environ.get("TMPS_FAULT_FULL_AT") == path.name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text(path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(path, obj) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=_default) + "\n")


def _default(o):
    import numpy as np

    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
