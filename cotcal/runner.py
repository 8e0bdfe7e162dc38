"""The only module that spawns processes: run LIGGGHTS on one rendered run directory.

A run counts as completed only if LIGGGHTS exited 0, its log holds the completion marker on a
line of its own, there is no ``ERROR`` line, and stderr shows no ``MPI_ABORT`` (the notes: errors
raised on one rank are lost from the log when stdout is redirected, hence ``stdbuf -oL``).
Failures are returned as a :class:`RunRecord`, not raised: one bad point never stops a campaign.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
import os
import select
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from cotcal.core_slots import core_slots
from cotcal.parsers.log import LogData, parse_log

DECK_NAME = "in.liggghts"
LOG_NAME = "log.liggghts"
LOG_TAIL_LINES = 20


@dataclass(frozen=True)
class RunnerSettings:
    """How to launch LIGGGHTS. Plain data, so it pickles to any executor."""

    executable: str
    timeout_s: float = 3600.0
    mpi_ranks: int = 1
    variables: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class RunRecord:
    """Outcome of one LIGGGHTS process."""

    returncode: int | None
    wall_s: float
    completed: bool
    reason: str
    log_tail: str
    errors: tuple[str, ...] = ()
    warnings: tuple[str, ...] = field(default_factory=tuple)
    #: the parsed log (or screen output), parsed once here and handed on to the measurement
    log: LogData | None = field(default=None, repr=False, compare=False)


#: Set on Ctrl-C / SIGTERM (by :mod:`cotcal.pipeline`): no new LIGGGHTS starts after it.
STOP = threading.Event()

# Children of every thread are tracked so Ctrl-C / SIGTERM can stop them (no orphans).
_LIVE: set[subprocess.Popen] = set()
_LIVE_LOCK = threading.Lock()


def terminate_all(grace_s: float = 2.0) -> None:
    """Stop every LIGGGHTS process this cotcal started (called on Ctrl-C / SIGTERM)."""
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for proc in procs:
        _signal_group(proc, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for proc in procs:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def build_argv(settings: RunnerSettings) -> list[str]:
    """Command line for one run; ``-screen`` goes to a file because ``-screen none`` segfaults."""
    argv = [settings.executable, "-in", DECK_NAME, "-log", LOG_NAME, "-echo", "log"]
    for name, value in settings.variables:
        argv += ["-var", name, value]
    if settings.mpi_ranks > 1:
        mpirun = shutil.which("mpirun") or "mpirun"
        argv = [mpirun, "--allow-run-as-root", "-np", str(settings.mpi_ranks), *argv]
    return _launch_prefix() + argv


#: Runs between setpriv and LIGGGHTS: if cotcal died after the fork but before setpriv armed the
#: death signal, the child's parent is already someone else and it must not start an orphan
#: (``kill -9`` during a spawn left a LIGGGHTS running: a test caught it on a loaded machine).
ORPHAN_GUARD = 'test "$PPID" = "$0" || exit 97; exec "$@"'

#: What ``stdbuf -oL`` does, without its own exec: preload coreutils' libstdbuf, which sets line
#: buffering on stdout when LIGGGHTS starts (rank-local error messages are lost otherwise).
LIBSTDBUF_PATHS = ("/usr/libexec/coreutils/libstdbuf.so", "/usr/lib/coreutils/libstdbuf.so")


@functools.cache
def _libstdbuf() -> str | None:
    return next((p for p in LIBSTDBUF_PATHS if os.path.exists(p)), None)


@functools.cache
def _tools() -> tuple[str | None, str | None, str | None]:
    return shutil.which("setpriv"), shutil.which("stdbuf"), shutil.which("sh")


def _launch_prefix() -> list[str]:
    """setpriv kills LIGGGHTS if cotcal itself is killed with -9 (no orphan keeps running), behind
    :data:`ORPHAN_GUARD`; line-buffered stdout through libstdbuf, or the stdbuf binary without it.
    The tools are looked up once per process (a PATH scan per run is ~0.3 ms)."""
    setpriv, stdbuf, sh = _tools()
    prefix = []
    if setpriv:
        prefix += [setpriv, "--pdeathsig", "KILL"]
        if sh:
            prefix += [sh, "-c", ORPHAN_GUARD, str(os.getpid())]
    if _libstdbuf() is None and stdbuf:
        prefix += [stdbuf, "-oL"]
    return prefix


#: Open MPI settings for a LIGGGHTS started without mpirun (a "singleton"). By default a singleton
#: forks an ``orted`` daemon and probes every point-to-point layer (UCX first): 0.37 s before the
#: deck's first line on this machine, 70 % of a repose run. ``ess_singleton_isolated`` skips the
#: daemon (nothing to talk to) and ``pml ob1`` the probing: 0.04 s, identical results (measured:
#: ``make bench``). Values already in the environment win, so a cluster's own setup is kept.
SINGLETON_MPI_ENV = {"OMPI_MCA_ess_singleton_isolated": "1", "OMPI_MCA_pml": "ob1"}


def launch_env(settings: RunnerSettings, session_tmp: str, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of one LIGGGHTS process: a private TMPDIR (Open MPI's session directory) and,
    for single-rank runs, :data:`SINGLETON_MPI_ENV` unless the caller's environment sets those keys.
    """
    env = dict(os.environ if base is None else base)
    env["TMPDIR"] = session_tmp
    libstdbuf = _libstdbuf()
    if libstdbuf is not None:
        env["LD_PRELOAD"] = ":".join(filter(None, (libstdbuf, env.get("LD_PRELOAD"))))
        env["_STDBUF_O"] = "L"
    if settings.mpi_ranks == 1:
        for key, value in SINGLETON_MPI_ENV.items():
            env.setdefault(key, value)
    return env


#: Memory-backed: a directory made and removed there costs microseconds, where on a busy disk's
#: journal an ``rmdir`` waited 4 ms (measured on ext4 with other runs writing dumps), on the
#: path between a run and its result.
MEMORY_TMP = "/dev/shm"


@functools.cache
def session_parent() -> str | None:
    """Where the per-run MPI session directories go: the user's TMPDIR if set, else
    :data:`MEMORY_TMP` when it is a writable directory, else the system default (None)."""
    if os.environ.get("TMPDIR"):
        return None  # tempfile's default follows TMPDIR
    return MEMORY_TMP if os.path.isdir(MEMORY_TMP) and os.access(MEMORY_TMP, os.W_OK | os.X_OK) else None


def tail(text: str, lines: int = LOG_TAIL_LINES) -> str:
    return "\n".join(text.rstrip("\n").splitlines()[-lines:])


def run_liggghts(run_dir: Path, settings: RunnerSettings) -> RunRecord:
    """Run ``in.liggghts`` inside ``run_dir``; stdout/stderr go to ``stdout.txt``/``stderr.txt``.

    A start-up failure of MPI itself (not of the deck) is retried once: see
    :data:`MPI_STARTUP_FAILURES`.
    """
    record = _run_once(Path(run_dir), settings)
    if not record.completed and any(m in record.log_tail for m in MPI_STARTUP_FAILURES):
        record = _run_once(Path(run_dir), settings)
    return record


#: Open MPI singleton start-up failures seen when two LIGGGHTS processes start at the same instant
#: and race for the same session directory ("mkdir ... /tmp/ompi.<host>.0: File exists"). Each
#: run gets its own TMPDIR to avoid the race; these markers catch what remains.
MPI_STARTUP_FAILURES = ("ompi_rte_init failed", "Unable to start a daemon", "ORTE_ERROR_LOG")


def _run_once(run_dir: Path, settings: RunnerSettings) -> RunRecord:
    argv = build_argv(settings)
    gate = PROCESS_GATE.get()
    started = gate.started if gate is not None else _no_gate
    with contextlib.ExitStack() as files:
        # made before the wait for a core, so that the wait ends in the spawn; closed (and the
        # MPI session directory removed) after the core is given back
        out = files.enter_context(open(run_dir / "stdout.txt", "wb"))
        err = files.enter_context(open(run_dir / "stderr.txt", "wb"))
        env = launch_env(settings, files.enter_context(
            tempfile.TemporaryDirectory(prefix="cotcal-mpi-", dir=session_parent())))
        with gate if gate is not None else contextlib.nullcontext(), core_slots(settings.mpi_ranks):
            if STOP.is_set():  # stopped while this run waited for a core: start nothing
                started()
                return RunRecord(None, 0.0, False, "interrupted before it started", "")
            ran = _run_in_slot(run_dir, argv, (out, err, env), settings.timeout_s, started)
    # judged (log read and parsed) after the core is given back to the next run
    return ran if isinstance(ran, RunRecord) else judge_run(run_dir, *ran, settings.timeout_s)


#: Longest wait of a thread handing its place on to the next run (:class:`ProcessGate`), s.
HANDOFF_S = 0.05


class ProcessGate:
    """At most ``workers`` LIGGGHTS processes at once, each place handed straight on.

    A thread whose process has exited gives its place to a thread waiting for one, then waits
    (without the GIL) until that thread has started its process, for :data:`HANDOFF_S` at most.
    Without the wait it would go on to judge and measure its run at once, holding the GIL, and
    the woken thread could not start the next LIGGGHTS before that measurement ended or paused:
    measured, a woken thread waited through the whole of a 12 ms Python-bound measurement
    (median; the 5 ms switch interval does not reliably cut in). The thread that takes a place
    calls :meth:`started` as soon as its process is running (or will not run).
    """

    def __init__(self, workers: int):
        self._cond = threading.Condition(threading.Lock())
        self._workers = self._free = max(1, workers)
        self._waiting = 0
        self._starts = 0
        #: points taken by a thread whose process has not started yet (nor will: a stored result)
        self._prelude = 0
        self._measuring = 0
        self._thread = threading.local()

    def begin_point(self) -> None:
        """This thread has taken a point: it may start a process soon (see :meth:`begin_measure`)."""
        with self._cond:
            self._prelude += 1
            self._thread.in_prelude = True

    def end_point(self) -> None:
        """This thread is done with its point (its process, if any, has exited)."""
        with self._cond:
            self._leave_prelude()
            self._cond.notify_all()

    def _leave_prelude(self) -> None:
        if getattr(self._thread, "in_prelude", False):
            self._thread.in_prelude = False
            self._prelude -= 1

    def begin_measure(self, cores: int, ranks: int, nothing_left, spare_core: bool,
                      timeout: float) -> None:
        """Wait for a core that neither a process nor another measurement uses, then count this
        measurement on it (:meth:`end_measure` gives it back). Without a spare core (a job per
        core), only once no point is about to start a process (``nothing_left()``, none in its
        prelude or waiting for a place). After ``timeout`` s, or on STOP, it goes ahead anyway."""
        def idle() -> bool:
            return STOP.is_set() or (
                (spare_core or (nothing_left() and self._prelude == 0 and not self._waiting))
                and (self._workers - self._free) * ranks + self._measuring < cores)
        with self._cond:
            self._cond.wait_for(idle, timeout)
            self._measuring += 1

    def end_measure(self) -> None:
        with self._cond:
            self._measuring -= 1
            self._cond.notify_all()

    def __enter__(self) -> ProcessGate:
        with self._cond:
            self._waiting += 1
            try:
                while self._free == 0:
                    self._cond.wait()
            finally:
                self._waiting -= 1
            self._free -= 1
        return self

    def started(self) -> None:
        """The place taken is in use (or given up): a thread handing on need not wait longer."""
        with self._cond:
            self._starts += 1
            self._leave_prelude()
            self._cond.notify_all()

    def __exit__(self, *exc) -> None:
        with self._cond:
            self._free += 1
            if not self._waiting:
                self._cond.notify_all()  # a measurement waiting for an idle core
                return
            before = self._starts
            self._cond.notify_all()
            self._cond.wait_for(lambda: self._starts > before, HANDOFF_S)


#: The executor's bound on LIGGGHTS processes at once, set on each of its threads
#: (:class:`cotcal.pipeline.LocalExecutor` runs one thread more than processes, so that a finished
#: run's measurement overlaps the next run instead of holding up its core).
PROCESS_GATE: contextvars.ContextVar[ProcessGate | None] = contextvars.ContextVar(
    "cotcal_process_gate", default=None)


def _no_gate() -> None:
    pass


def _run_in_slot(run_dir: Path, argv: list[str], io: tuple, timeout_s: float,
                 started: Callable[[], None] = _no_gate) -> RunRecord | tuple[int | None, float, bool]:
    """Start LIGGGHTS with ``io = (stdout file, stderr file, environment)`` and wait for it:
    ``(returncode, wall_s, timed_out)``, or a record if it could not be started. ``started()``
    is called once the process runs (or cannot)."""
    out, err, env = io
    # Wall time and the time-out start once the cores are ours, not while waiting for them.
    start = time.monotonic()
    try:
        proc = subprocess.Popen(
            argv, cwd=run_dir, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
            start_new_session=True,  # Ctrl-C reaches cotcal only; cotcal stops the children
            env=env,
        )
    except OSError as exc:
        return RunRecord(None, 0.0, False, f"cannot start {argv[0]}: {exc.strerror}", "")
    finally:
        started()
    with _LIVE_LOCK:
        _LIVE.add(proc)
    try:
        timed_out = _wait_or_kill(proc, timeout_s)
    finally:
        with _LIVE_LOCK:
            _LIVE.discard(proc)
    return proc.returncode, time.monotonic() - start, timed_out


def _wait_or_kill(proc: subprocess.Popen, timeout_s: float) -> bool:
    """Wait for ``proc``; kill its group after ``timeout_s``. True if it was killed for that.

    ``Popen.wait(timeout)`` polls with sleeps of up to 50 ms (~25 ms lost per run), and a
    ``threading.Timer`` costs ~2 ms a run to start (the new thread must be scheduled while the
    fresh LIGGGHTS takes a core). A pidfd becomes readable when the process exits: one blocking
    ``poll`` with the time-out, no thread, no sleeps (Linux >= 5.3; the timer otherwise).
    """
    try:
        pidfd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):
        pidfd = None
    if pidfd is None:
        expired = threading.Event()

        def expire() -> None:
            expired.set()
            _signal_group(proc, signal.SIGKILL)

        timer = threading.Timer(timeout_s, expire)
        timer.daemon = True
        timer.start()
        try:
            proc.wait()
        finally:
            timer.cancel()
        return expired.is_set()
    try:
        poller = select.poll()
        poller.register(pidfd, select.POLLIN)
        expired = not poller.poll(max(0, math.ceil(timeout_s * 1000)))
        if expired:
            _signal_group(proc, signal.SIGKILL)
        proc.wait()
        return expired
    finally:
        os.close(pidfd)


def thermo_problem(log) -> str:
    """Silent failures LIGGGHTS does not report: lost particles and NaN/inf thermo values.

    With ``boundary f`` LIGGGHTS deletes particles that leave the domain without any error
    (exit 0), so the ``Atoms`` column is compared with its maximum (insertion only adds).
    A repose log holds ~60 short runs: every value is checked at once, and the run-by-run loop
    (which names the first problem) runs only when one is found.
    """
    import numpy as np

    columns = [values for run in log.runs for values in run.values()]
    if not columns or np.isfinite(np.concatenate(columns)).all():
        atoms = [run["Atoms"] for run in log.runs if len(run.get("Atoms", ())) > 0]
        if not atoms:
            return ""
        counts = np.array([len(a) for a in atoms])
        ends = np.cumsum(counts)
        flat = np.concatenate(atoms)
        if not (flat[ends - 1] < np.maximum.reduceat(flat, ends - counts)).any():
            return ""
    for run in log.runs:
        for name, values in run.items():
            if not np.all(np.isfinite(values)):
                return f"simulation diverged: non-finite {name} in the thermo output"
        atoms = run.get("Atoms")
        if atoms is not None and len(atoms) and atoms[-1] < atoms.max():
            return (f"particles lost: {int(atoms.max())} → {int(atoms[-1])} atoms "
                    "(left the domain or blew apart)")
    return ""


def judge_run(run_dir: Path, returncode: int | None, wall: float, timed_out: bool,
              timeout_s: float) -> RunRecord:
    """Decide whether a finished process completed, from its exit status and its files."""
    log_path = run_dir / LOG_NAME
    log_text = log_path.read_text(errors="replace") if log_path.exists() else ""
    stdout_text = (run_dir / "stdout.txt").read_text(errors="replace")
    stderr_text = (run_dir / "stderr.txt").read_text(errors="replace")
    log = parse_log(log_text or stdout_text)
    # Rank-local errors reach only stdout (not the log) under MPI_Abort.
    errors = list(log.errors)
    if "ERROR" in stdout_text:
        errors += [line for line in stdout_text.splitlines()
                   if line.startswith("ERROR") and line not in log.errors]
    log_tail = tail(log_text or stdout_text)
    if stderr_text.strip():
        log_tail += "\n--- stderr ---\n" + tail(stderr_text, 8)
    if timed_out:
        reason = f"timeout after {timeout_s:g} s"
    elif returncode is not None and returncode < 0:
        reason = f"killed by signal {-returncode}"
    elif errors:
        reason = errors[0].strip()
    elif "MPI_ABORT" in stderr_text:
        reason = "MPI_ABORT (see stderr.txt)"
    elif returncode != 0:
        reason = f"exit code {returncode}"
    elif not log.completed:
        reason = "completion marker missing from the log (truncated run?)"
    else:
        reason = thermo_problem(log)
    return RunRecord(
        returncode=returncode,
        wall_s=wall,
        completed=not reason,
        reason=reason,
        log_tail=log_tail,
        errors=tuple(errors),
        warnings=tuple(log.warnings),
        log=log,
    )
