"""``run.lock``: one tmps process writes a run folder at a time.

The lock file holds the writer's pid, host and start time. A second ``tmps run`` or
``--resume`` into a folder whose lock names a live process fails at once, naming it; a lock
left by a process that is gone (killed, machine restarted) is taken over with a message. A
lock from another host is treated as live: this machine cannot see that process.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from pathlib import Path

from tmps.errors import TmpsError

NAME = "run.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def holder(root) -> dict | None:
    """The live writer of ``root`` ({pid, host, started}) or None (no lock, or a stale one)."""
    path = Path(root) / NAME
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if info.get("host") != socket.gethostname() or _alive(int(info.get("pid", -1))):
        return info
    return None


def refuse_if_held(root, what: str) -> None:
    info = holder(root)
    if info is not None:
        raise TmpsError(f"{root} is being written by tmps pid {info['pid']} on {info['host']} (started "
                        f"{info['started']}); {what} would clash with it: wait for it to end or stop it "
                        f"(kill {info['pid']})")


class RunLock:
    """``with RunLock(root):`` holds ``root/run.lock`` for this process (see the module docstring)."""

    def __init__(self, root):
        self.path = Path(root) / NAME
        self.held = False

    def __enter__(self):
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                refuse_if_held(self.path.parent, "this run")
                try:
                    old = json.loads(self.path.read_text())
                    print(f"tmps: taking over the lock of pid {old.get('pid')} (started {old.get('started')}), "
                          "which is gone", file=sys.stderr)
                except (OSError, ValueError):
                    print("tmps: taking over an unreadable lock", file=sys.stderr)
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as fh:
                json.dump({"pid": os.getpid(), "host": socket.gethostname(),
                           "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}, fh)
            self.held = True
            return self
        raise TmpsError(f"{self.path}: could not take the lock")

    def __exit__(self, *exc):
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False
