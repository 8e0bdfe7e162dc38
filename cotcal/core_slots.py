"""Machine-wide core slots: LIGGGHTS processes of several cotcal processes share the cores.

Each cotcal chooses its own ``--jobs``; two campaigns (or two test workers) at ``--jobs 2`` on a
2-core machine would run four LIGGGHTS processes at once, each at half speed, and time-outs set
for one process per core would fire. With ``COTCAL_SLOTS_DIR`` set to a directory they all see,
every LIGGGHTS process first takes one of ``COTCAL_SLOTS`` (default: the cores) slot files with
``flock``; the kernel releases a slot when its holder exits, even on ``kill -9``. Unset, nothing
is locked and nothing is waited for.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Iterator
from pathlib import Path

SLOTS_DIR_ENV = "COTCAL_SLOTS_DIR"
SLOTS_ENV = "COTCAL_SLOTS"
#: Poll interval while every slot is taken (a run lasts 0.1 s at the least).
POLL_S = 0.01


def slot_count(environ=os.environ) -> int:
    text = environ.get(SLOTS_ENV, "")
    try:
        return max(1, int(text)) if text else max(1, os.cpu_count() or 1)
    except ValueError:
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def core_slots(cores: int = 1, environ=os.environ) -> Iterator[None]:
    """Hold ``cores`` slots (at most all of them) for the body; a no-op without ``COTCAL_SLOTS_DIR``."""
    where = environ.get(SLOTS_DIR_ENV)
    if not where:
        yield
        return
    directory = Path(where)
    directory.mkdir(parents=True, exist_ok=True)
    total = slot_count(environ)
    wanted = min(max(1, cores), total)
    held: list[int] = []
    try:
        # One acquirer at a time: a process waiting for its second slot never blocks another
        # that holds one (no hold-and-wait between acquirers), and waiting is first come, first served.
        with _locked(directory / "gate"):
            while len(held) < wanted:
                for index in range(total):
                    if len(held) == wanted:
                        break
                    fd = _try_lock(directory / f"slot-{index}")
                    if fd is not None:
                        held.append(fd)
                if len(held) < wanted:
                    time.sleep(POLL_S)
        yield
    finally:
        for fd in held:
            os.close(fd)  # closing the descriptor releases its lock


def _try_lock(path: Path) -> int | None:
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)
