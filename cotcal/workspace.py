"""Design points on disk, signac-style.

Each point lives in ``OUT/runs/<point_id>/`` where ``point_id`` is a hash of its rendered inputs
(deck + meshes + the virtual test that measures it). The directory stores its own parameters
(``params.json``); it is *done* iff ``result.json`` exists. Result files are written atomically
(temp file + rename), so a kill at any moment leaves either no result or a complete one.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import math
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cotcal.errors import CampaignLocked

PARAMS_NAME = "params.json"
RESULT_NAME = "result.json"
#: A finished, judged run whose measurement has not been written yet (:mod:`cotcal.pipeline`)
RUN_RECORD_NAME = "run.json"
RUNS_DIR = "runs"


@dataclass(frozen=True)
class PointSpec:
    """Everything needed to run and measure one design point.

    ``labels`` are the columns this point contributes to ``results.csv`` (factor values, setup,
    replicate, seed, phase); ``files`` maps file names in the run directory to their text.
    The point's identity (:attr:`point_id`) is its test, inputs, ``measure_options`` and
    ``measure_version``; ``output_options`` shape only what is written beside the result (audit
    images), so a point measured without them stays done when they change.

    ``measure_version``: bumped by a virtual test whenever its measurement of the same files
    changes (a new flank fit), so that a resumed campaign never mixes results of two extractors:
    its points get new directories and are run again. Version 1 leaves the hash as it was.
    """

    test: str
    labels: dict[str, Any]
    files: dict[str, str]
    measure_options: dict[str, Any] = field(default_factory=dict)
    output_options: dict[str, Any] = field(default_factory=dict)
    measure_version: int = 1

    @functools.cached_property
    def point_id(self) -> str:
        # cached: a batch asks for it ~7 times a run (a repose point's 26 kB of files: 30 µs a
        # hash); the fields are never changed once the spec is made
        digest = hashlib.sha1()
        digest.update(self.test.encode())
        if self.measure_version != 1:
            digest.update(f"measure_version={self.measure_version}".encode())
        digest.update(json.dumps(self.measure_options, sort_keys=True).encode())
        for name in sorted(self.files):
            digest.update(b"\0" + name.encode() + b"\0" + self.files[name].encode())
        return digest.hexdigest()[:12]


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    return value


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write JSON so that readers never see a partial file (rename is atomic on POSIX).

    No fsync: a killed cotcal loses nothing (the kernel still writes the file), and after a power
    cut a result.json left empty does not parse, so :func:`load_result` counts its point as not
    done and it is run again. Each fsync waits for the disk's flush (0.4-0.7 ms on the machine
    this was measured on, far more on a disk or VM with a slow flush), twice per run.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    text = json.dumps(_clean(payload), indent=2)  # one write: json.dump writes chunk by chunk
    with open(tmp, "w") as handle:
        handle.write(text)
    os.replace(tmp, path)


def write_text_atomic(path: Path, text: str) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    with open(path) as handle:
        return json.load(handle)


def point_dir(out_dir: Path, spec: PointSpec) -> Path:
    return Path(out_dir) / RUNS_DIR / spec.point_id


def load_result(run_dir: Path) -> dict | None:
    """The stored result of a point, or None if the point is not done."""
    path = Path(run_dir) / RESULT_NAME
    if not path.exists():
        return None
    try:
        return read_json(path)
    except (json.JSONDecodeError, OSError):
        return None  # unreadable = not done; it will be redone


class CampaignLock:
    """An exclusive lock on a campaign directory, so two cotcal processes cannot interleave."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / ".cotcal.lock"
        self._handle = None

    def __enter__(self) -> CampaignLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle = open(self.path, "a+")
        try:
            fcntl.flock(self._handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._handle.seek(0)
            holder = self._handle.read().strip() or "another process"
            self._handle.close()
            raise CampaignLocked(
                f"{self.path.parent} is in use by cotcal (pid {holder}); wait for it to finish "
                "or use another --out directory"
            ) from None
        self._handle.seek(0)
        self._handle.truncate()
        self._handle.write(str(os.getpid()))
        self._handle.flush()
        return self

    def __exit__(self, *exc) -> None:
        if self._handle:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
