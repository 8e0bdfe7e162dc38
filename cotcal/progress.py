"""Progress of long work: a rich bar on a terminal, plain throttled lines in a log or CI.

Every line starts with ``[cotcal]`` and is flushed as soon as it is written::

    [cotcal] repose/bbd: 1620 runs (1500 to run, 120 reused)
    [cotcal] repose/bbd: 812/1620 done, 3 failed, elapsed 1m12s, ETA 1m10s
    [cotcal] repose/bbd: finished 1620/1620 (1500 run, 120 reused, 3 failed) in 2m24s

On stderr they appear only when progress is on (``--no-progress`` silences stderr) and stderr is
not a terminal (a terminal gets the rich bar instead). The same lines, time-stamped, are always
appended to ``progress.log`` of the campaign directory (:func:`campaign_log`), also under
``--no-progress``: the log of a long job is never silent.

Throttle (:class:`Throttle`): a progress line needs both :data:`INTERVAL_S` since the last line
and :data:`FRACTION` of the batch finished since; with nothing finishing, a heartbeat line comes
every :data:`HEARTBEAT_S`. A 6-minute batch thus writes about a dozen lines, a 20-second one two.
"""

from __future__ import annotations

import contextvars
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

PREFIX = "[cotcal]"
LOG_NAME = "progress.log"
#: At least this long between two progress lines of a batch …
INTERVAL_S = 30.0
#: … and at least this share of the batch finished in between …
FRACTION = 0.10
#: … unless nothing was written for this long (slow points: a heartbeat).
HEARTBEAT_S = 300.0

Clock = Callable[[], float]

_LOGS: contextvars.ContextVar[tuple[Path, ...]] = contextvars.ContextVar("cotcal_logs", default=())
_WRITE_LOCK = threading.Lock()


def format_duration(seconds: float) -> str:
    """``45s``, ``1m12s``, ``2h03m``."""
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


def start_line(description: str, total: int, to_run: int, reused: int) -> str:
    runs = "run" if total == 1 else "runs"
    return f"{PREFIX} {description}: {total} {runs} ({to_run} to run, {reused} reused)"


def progress_line(description: str, done: int, total: int, failed: int, elapsed: float,
                  eta: float | None) -> str:
    eta_text = format_duration(eta) if eta is not None else "?"
    return (f"{PREFIX} {description}: {done}/{total} done, {failed} failed, "
            f"elapsed {format_duration(elapsed)}, ETA {eta_text}")


def end_line(description: str, done: int, total: int, run: int, reused: int, failed: int,
             elapsed: float, stopped: bool = False) -> str:
    word = "stopped at" if stopped else "finished"
    return (f"{PREFIX} {description}: {word} {done}/{total} ({run} run, {reused} reused, "
            f"{failed} failed) in {format_duration(elapsed)}")


class Throttle:
    """Decides when the next progress line is due (see the module docstring)."""

    def __init__(self, total: int, clock: Clock = time.monotonic, *, interval: float | None = None,
                 fraction: float | None = None, heartbeat: float | None = None):
        fraction = FRACTION if fraction is None else fraction
        self.step = max(1, math.ceil(total * fraction - 1e-9))  # points between lines, >= 1
        self.interval = INTERVAL_S if interval is None else interval
        self.heartbeat = HEARTBEAT_S if heartbeat is None else heartbeat
        self.clock = clock
        self.last_time = clock()
        self.last_done = 0

    def due(self, done: int) -> bool:
        """True (and the line counted as written) when a line with ``done`` finished is due."""
        now = self.clock()
        since = now - self.last_time
        if (since >= self.interval and done - self.last_done >= self.step) or since >= self.heartbeat:
            self.last_time, self.last_done = now, done
            return True
        return False

    def wrote(self) -> None:
        """Another line was written just now (it resets the heartbeat)."""
        self.last_time = self.clock()


def _log_paths(extra: Path | None = None) -> tuple[Path, ...]:
    paths = _LOGS.get()
    if extra is not None:
        path = Path(extra) / LOG_NAME
        if path.resolve() not in {p.resolve() for p in paths}:
            paths = (*paths, path)
    return paths


@contextmanager
def campaign_log(directory: Path) -> Iterator[None]:
    """Append every line written inside (by this thread) to ``directory/progress.log`` too.

    Nested campaigns (``reproduce`` → one stage) write to every enclosing log.
    """
    paths = _log_paths(directory)
    token = _LOGS.set(paths)
    try:
        yield
    finally:
        _LOGS.reset(token)


def write_line(line: str, *, stderr: bool, log_dir: Path | None = None,
               logs: tuple[Path, ...] | None = None) -> None:
    """Write one finished line to stderr (if asked) and to the campaign logs: the active ones
    (:func:`campaign_log`) and ``log_dir``'s, or exactly ``logs`` when given."""
    with _WRITE_LOCK:
        if stderr:
            sys.stderr.write(line + "\n")
            sys.stderr.flush()
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
        for path in _log_paths(log_dir) if logs is None else logs:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                with open(path, "a", encoding="utf-8") as handle:
                    handle.write(f"{stamp} {line}\n")
            except OSError:
                pass  # a log that cannot be written never stops a campaign


def announce(text: str, *, enabled: bool, log_dir: Path | None = None) -> None:
    """A stage line, ``[cotcal] <text>``: on stderr when progress is on (terminal or not)."""
    write_line(f"{PREFIX} {text}", stderr=enabled, log_dir=log_dir)


def stderr_is_terminal() -> bool:
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


class BatchProgress:
    """Progress of one batch of points: start line, throttled progress lines, closing line.

    ``enabled``: progress on stderr at all (``--no-progress`` turns it off). On a terminal the
    rich bar shows it, elsewhere the plain lines do; the lines always go to the campaign logs.
    ``lines=False`` keeps the bar but writes no lines (callers that report a loop of small batches
    themselves). ``tty`` and ``clock`` are for tests.
    """

    def __init__(self, total: int, description: str, *, reused: int = 0, enabled: bool = True,
                 lines: bool = True, tty: bool | None = None, clock: Clock = time.monotonic,
                 heartbeat_poll_s: float = 5.0):
        self.total, self.description = total, description
        self.done = self.failed = self.run_now = self.cached = 0
        self.clock = clock
        self.start = clock()
        tty = stderr_is_terminal() if tty is None else tty
        self.bar_enabled = enabled and tty and total > 0
        self.lines = lines and total > 0
        self.lines_to_stderr = enabled and not tty
        self.throttle = Throttle(total, clock)
        self._logs = _log_paths()  # now: the heartbeat thread does not see this thread's context
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._closed = False
        if self.lines:
            self._write(start_line(description, total, total - reused, reused))
            if heartbeat_poll_s > 0:
                threading.Thread(target=self._beat, args=(heartbeat_poll_s,), daemon=True,
                                 name="cotcal-progress").start()
        if self.bar_enabled:
            self._start_bar()

    def _start_bar(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("failed {task.fields[failed]} · running {task.fields[running]}"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), transient=False,
            console=Console(stderr=True),  # rich's default is stdout, which --json owns
        )
        self._bar.start()
        self._task = self._bar.add_task(self.description, total=self.total, failed=0, running=0)

    def _write(self, line: str) -> None:
        write_line(line, stderr=self.lines_to_stderr, logs=self._logs)

    def eta(self) -> float | None:
        """Remaining time from the pace of the points run now (reused ones come back at once)."""
        if self.run_now == 0:
            return None
        return (self.clock() - self.start) / self.run_now * (self.total - self.done)

    def update(self, result: dict, running: int = 0) -> None:
        with self._lock:
            self.done += 1
            if result.get("status") != "ok":
                self.failed += 1
            if result.get("cached"):
                self.cached += 1
            else:
                self.run_now += 1
            if self.bar_enabled:
                self._bar.update(self._task, advance=1, failed=self.failed, running=running)
            if self.lines and self.done < self.total:
                self._maybe_line()

    def _maybe_line(self) -> None:
        if self.throttle.due(self.done):
            self._write(progress_line(self.description, self.done, self.total, self.failed,
                                      self.clock() - self.start, self.eta()))

    def tick(self) -> None:
        """A heartbeat check with nothing finished (called every few seconds by a thread)."""
        with self._lock:
            if self.lines and not self._closed:
                self._maybe_line()

    def _beat(self, poll: float) -> None:
        while not self._stop.wait(poll):
            self.tick()

    def close(self, stopped: bool = False) -> None:
        """The closing line; ``stopped``: the batch ended early (Ctrl-C, an error)."""
        self._stop.set()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self.bar_enabled:
                self._bar.stop()
            if self.lines:
                self._write(end_line(self.description, self.done, self.total, self.run_now,
                                     self.cached, self.failed, self.clock() - self.start,
                                     stopped))


class LoopProgress:
    """Progress lines of the loop as a whole: the batches are too small (16–20 runs, hundreds
    of them) for a start and a closing line each.

    Wraps an evaluator: a line whenever the stage changes (initial → batch → verify …) and a
    running count against the ``--max-runs`` budget, throttled like a batch's lines
    (:class:`cotcal.progress.Throttle`), and :meth:`close` with the outcome; on stderr unless
    ``enabled`` is False (or stderr is a terminal: the batches' bars), always in
    ``OUT/progress.log``.
    """

    def __init__(self, evaluate: Callable[[str, list[dict]], list[dict]], out: Path, max_runs: int,
                 enabled: bool = True, *,
                 clock: Callable[[], float] = time.monotonic, tty: bool | None = None):
        self.evaluate, self.out, self.max_runs, self.clock = evaluate, Path(out), max_runs, clock
        self.stderr = enabled and not (stderr_is_terminal() if tty is None else tty)
        self.throttle = Throttle(max_runs, clock)
        self.start = clock()
        self.stage: str | None = None
        self.done = self.failed = 0

    def _write(self, text: str) -> None:
        write_line(f"{PREFIX} repose/sequential: {text}", stderr=self.stderr,
                       log_dir=self.out)
        self.throttle.wrote()

    def __call__(self, stage: str, rows: list[dict]) -> list[dict]:
        if stage != self.stage:
            self.stage = stage
            self._write(f"stage {stage} after {self.done} runs")
        done = self.evaluate(stage, rows)
        self.done += len(done)
        self.failed += sum(1 for r in done if r.get("status") != "ok")
        if self.throttle.due(self.done):
            self._write(f"{self.done} runs done (budget {self.max_runs}), {self.failed} failed, "
                        f"elapsed {format_duration(self.clock() - self.start)}")
        return done

    def note(self, text: str) -> None:
        """A line of the strategy's own (e.g. the runs a verification predicts it needs)."""
        self._write(text)

    def close(self, status: str) -> None:
        self._write(f"{status} after {self.done} runs ({self.failed} failed) in "
                    f"{format_duration(self.clock() - self.start)}")
