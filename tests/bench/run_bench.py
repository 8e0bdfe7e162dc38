"""`make bench`: cotcal's overhead next to bare LIGGGHTS, parallel speed-up, parse throughput.

Not part of `make test` (timings are not assertions). Prints each row the moment it is measured
(a log or CI shows the bench advancing), then the whole table, and writes ``bench-results.json``
in the current directory.

1. one drop run: `cotcal` point execution (write, run, parse, measure, result.json) vs the bare
   `liggghts -in` time of the same rendered deck;
2. 8 drop points through the pipeline with 1 and 2 jobs (speed-up), and the same 8 decks run bare
   by `xargs -P` at the same parallelism (overhead ratio);
3. the whole `cotcal run drop` CLI campaign (22 runs, fits, plots, Python start-up) vs its decks
   run bare with `xargs -P 2`;
4. 12 repose runs (funnel, settle loop, heap silhouettes, audit PNG) vs bare, 1 and 2 jobs (the
   per-run ratio), and without the audit PNG;
5. dump parsing: a 200 k-atom, 2-frame text dump, MB/s and peak memory (one frame), beside
   np.loadtxt on the same atom block and the peer's reader (BENCH_PEER_READER) or its estimate;
6. the repose calibration of every case in CALIBRATION_CASES (cotton, sesbania): runs and wall
   time to a confirmed ±2 % for the sequential strategy (campaign seeds 0–2) and the paper
   strategy (seed 0 where affordable; BENCH_PAPER=0,1 adds cotton's), then the twin-recovery
   table (BENCH_TWINS=0 skips it; BENCH_CALIBRATION=0 skips the whole item);
7. where cotcal's per-run time goes: milliseconds per run and stage on the worker thread (spawn,
   the wait for LIGGGHTS, log parse, measurement and images, JSON writes), wall and CPU (thread
   time), drop and repose (``python tests/bench/stages.py`` prints these rows alone, with the
   functions of most own CPU), and on one job the time from a LIGGGHTS exit to the next spawn;
8. coverage of the sequential strategy's 90 % credible ranges on the fast tier (200 synthetic
   twins, `cotcal coverage`; table, intervals, rank histograms in ``bench-coverage/``;
   BENCH_COVERAGE=0 skips it).

Every ratio row has CPU columns beside the wall-clock ones (``_cpu_ratio``: CPU of the process
trees, ``_cpu_extra_ms_per_run``): on a machine shared with other work the wall ratios drift,
the CPU ones much less.

"Bare" LIGGGHTS is started with the same Open MPI singleton settings as cotcal's runner (the
fair baseline); the default start-up is reported beside it (``*_default_mpi_*``).
"""

from __future__ import annotations

import collections
import importlib
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from cotcal.config import load_case, resolve_executable  # noqa: E402
from cotcal.pipeline import LocalExecutor, run_points  # noqa: E402
from cotcal.runner import SINGLETON_MPI_ENV, RunnerSettings  # noqa: E402
from cotcal.vtests import drop  # noqa: E402
from tests.bench.specs import CASE, drop_specs, repose_specs  # noqa: E402
from tests.bench.stages import handoff_gaps, median_of, per_run_stages  # noqa: E402

WIDTH = 34  # key column of the rows printed as they come


class Rows(dict):
    """Bench results; every row is printed (and flushed) as soon as it is set."""

    def __init__(self, prefix: str = ""):
        super().__init__()
        self.prefix = prefix

    def __setitem__(self, key: str, value) -> None:
        super().__setitem__(key, value)
        print(f"{self.prefix + key:<{WIDTH}}  {value}", flush=True)

    def nest(self, key: str) -> Rows:
        """A sub-table stored under ``key`` whose rows print as ``key.row``."""
        child = Rows(f"{self.prefix}{key}.")
        dict.__setitem__(self, key, child)
        return child


def bare_runs(deck_dirs: list[Path], exe: str, jobs: int, mpi_env: bool = True) -> float:
    """Wall time of running every deck with plain LIGGGHTS, `jobs` at a time (xargs -P).

    ``mpi_env``: with cotcal's Open MPI singleton settings (the fair baseline: the same process
    cotcal starts); False gives what a user typing ``liggghts -in`` gets by default.
    """
    for d in deck_dirs:
        for name in ("log.liggghts", "trajectory.txt", "final.dump"):
            (d / name).unlink(missing_ok=True)
    script = f'cd "$1" && exec {exe} -in in.liggghts -log log.liggghts > /dev/null 2>&1'
    env = {**os.environ, **(SINGLETON_MPI_ENV if mpi_env else {})}
    if not mpi_env:
        for key in SINGLETON_MPI_ENV:
            env.pop(key, None)
    cpu = tree_cpu()
    start = time.perf_counter()
    subprocess.run(["xargs", "-P", str(jobs), "-I{}", "sh", "-c", script, "_", "{}"],
                   input="\n".join(str(d) for d in deck_dirs), text=True, check=True, env=env)
    elapsed = time.perf_counter() - start
    LAST_CPU[0] = tree_cpu() - cpu
    return elapsed


def write_decks(specs, where: Path) -> list[Path]:
    dirs = []
    for spec in specs:
        d = where / spec.point_id
        d.mkdir(parents=True, exist_ok=True)
        for name, text in spec.files.items():
            (d / name).write_text(text)
        dirs.append(d)
    return dirs


def tree_cpu() -> float:
    """CPU seconds so far of this process (every thread) and of its waited-for children."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


#: CPU seconds of the process tree (this process and its children) in the last timed call of
#: :func:`bare_runs` or :func:`pipeline_time`: what the ratio rows' ``_cpu`` columns compare.
LAST_CPU = [0.0]


def pipeline_time(specs, exe: str, jobs: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cpu = tree_cpu()
        start = time.perf_counter()
        batch = run_points(specs, Path(tmp), RunnerSettings(exe), executor=LocalExecutor(jobs),
                           progress=False)
        elapsed = time.perf_counter() - start
        LAST_CPU[0] = tree_cpu() - cpu
        assert batch.n_failed == 0, [r["reason"] for r in batch.results]
    return elapsed


def best_of(n: int, fn) -> float:
    return min(fn() for _ in range(n))


#: A/B pairs per ratio row: the machine's speed drifts by tens of per cent within a minute when
#: other work shares it, so bare and cotcal are timed in turn (ABBA...) and the ratio is the
#: median of the pairs' ratios, with its range: not a best-of-3 of each taken minutes apart.
PAIRS = int(os.environ.get("BENCH_PAIRS", "11"))


def median_interval(values, confidence: float = 0.95) -> list[float] | None:
    """Distribution-free interval of the median: the order statistics ``(k, n + 1 - k)``, with
    the largest ``k`` whose coverage ``1 - 2 P(Binom(n, 1/2) < k)`` is still ``>= confidence``
    (n = 11 at 95 %: the 2nd and 10th, 98.8 %). None below n = 6, where no pair covers 95 %."""
    from scipy.stats import binom

    ordered = sorted(values)
    n = len(ordered)
    best = None
    for k in range(1, n // 2 + 1):
        if 1.0 - 2.0 * binom.cdf(k - 1, n, 0.5) >= confidence:
            best = k
    return None if best is None else [ordered[best - 1], ordered[n - best]]


def paired(rows: Rows, key: str, bare, cotcal, runs: int, pairs: int = PAIRS) -> None:
    """Rows ``key_bare_s``, ``key_cotcal_s`` (medians) and ``key_ratio`` (median of the pair
    ratios cotcal/bare, with ``key_ratio_range`` and ``key_ratio_ci95``, the median's
    distribution-free 95 % interval) from alternating runs of the two callables.

    CPU beside the wall time, which another load on the machine inflates: ``key_cpu_ratio``,
    the median pair ratio of the CPU of the process trees (cotcal: its process and children;
    bare: xargs, sh and LIGGGHTS), and ``key_cpu_extra_ms_per_run``, cotcal's extra CPU per run
    (median over the pairs; ``runs`` runs a call).
    """
    def timed(fn):
        wall = fn()
        return wall, LAST_CPU[0]

    bare(), cotcal()  # warm-up: imports, page cache
    a, b = [], []
    for i in range(pairs):
        if i % 2:
            b.append(timed(cotcal)), a.append(timed(bare))
        else:
            a.append(timed(bare)), b.append(timed(cotcal))
    ratios = [y[0] / x[0] for x, y in zip(a, b, strict=True)]
    rows[f"{key}_bare_s"] = round(statistics.median(x[0] for x in a), 3)
    rows[f"{key}_cotcal_s"] = round(statistics.median(y[0] for y in b), 3)
    rows[f"{key}_ratio"] = round(statistics.median(ratios), 3)
    rows[f"{key}_ratio_range"] = [round(min(ratios), 3), round(max(ratios), 3)]
    interval = median_interval(ratios)
    rows[f"{key}_ratio_ci95"] = None if interval is None else [round(v, 3) for v in interval]
    rows[f"{key}_cpu_ratio"] = round(statistics.median(y[1] / x[1] for x, y in zip(a, b, strict=True)), 3)
    rows[f"{key}_cpu_extra_ms_per_run"] = round(
        1e3 * statistics.median(y[1] - x[1] for x, y in zip(a, b, strict=True)) / runs, 2)


def _peer_reader():
    """The peer's dump reader, if ``BENCH_PEER_READER=module:function`` names one that is
    importable; else None. It is called with the dump's path and must read every frame (an
    iterator it returns is exhausted)."""
    module, _, name = os.environ.get("BENCH_PEER_READER", "").partition(":")
    try:
        read = getattr(importlib.import_module(module), name) if module and name else None
    except (ImportError, AttributeError):
        return None
    if read is None:
        return None

    def read_all(path: Path) -> None:
        result = read(path)
        if isinstance(result, Iterator):
            collections.deque(result, maxlen=0)

    return read_all


#: The peer (DEMcal's reader) against np.loadtxt on the same atom block, both measured in one
#: run on the issue's machine (#22): 14.5 MB/s against 25 MB/s, i.e. the peer is loadtxt-bound.
PEER_PER_LOADTXT = 14.5 / 25


def dump_throughput(out: dict | None = None, rounds: int = 5) -> dict:
    """Parse throughput of a 200 k-atom, 2-frame text dump, beside the bound of a loadtxt reader.

    MB/s of the whole file through ``iter_dump`` and of the last frame through
    ``read_last_frame``; ``np.loadtxt`` on the same file's last atom block (its lines, as a
    loadtxt-based reader hands them over); the peer's reader if importable (``_peer_reader``),
    else its estimate from np.loadtxt's figure. The readers take turns in each of ``rounds``
    rounds (a shared machine drifts): medians, and the median of the per-round ratios. Peak
    memory is traced Python/numpy memory (pandas' tokenizer buffers are not traced) and the
    rise of a fresh process's peak resident size while it reads the file.
    """
    from cotcal.parsers.dump import iter_dump, read_last_frame

    out = {} if out is None else out
    n = 200_000
    rng = np.random.default_rng(1)
    peer = _peer_reader()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.dump"
        with open(path, "w") as handle:
            for step in (0, 1000):
                handle.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n")
                handle.write("ITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n")
                handle.write("ITEM: ATOMS id type x y z vx vy vz radius\n")
                table = np.column_stack([np.arange(1, n + 1), np.ones(n), rng.random((n, 6)),
                                         np.full(n, 0.0025)])
                np.savetxt(handle, table, fmt=["%d", "%d"] + ["%.8g"] * 7)
        size_mb = path.stat().st_size / 1e6
        text = path.read_bytes()
        start = text.index(b"\n", text.rindex(b"ITEM: ATOMS")) + 1
        lines = text[start:].splitlines(keepends=True)
        block_mb = (len(text) - start) / 1e6
        frame_mb = (len(text) - text.rindex(b"ITEM: TIMESTEP")) / 1e6
        del text
        out["dump_mb"] = round(size_mb, 1)
        out["frames"] = sum(1 for _ in iter_dump(path))  # warm: imports, page cache
        times: dict[str, list[float]] = {"cotcal": [], "last_frame": [], "loadtxt": [], "peer": []}
        for _ in range(rounds):
            for key, run in (("cotcal", lambda: sum(1 for _ in iter_dump(path))),
                             ("last_frame", lambda: read_last_frame(path)),
                             ("loadtxt", lambda: np.loadtxt(lines, dtype=np.float64, comments=None, ndmin=2)),
                             ("peer", (lambda: peer(path)) if peer else None)):
                if run is not None:
                    t0 = time.perf_counter()
                    run()
                    times[key].append(time.perf_counter() - t0)
        lines.clear()
        median = statistics.median
        out["parse_s"] = round(median(times["cotcal"]), 3)
        out["mb_per_s"] = round(size_mb / median(times["cotcal"]), 1)
        out["last_frame_mb_per_s"] = round(frame_mb / median(times["last_frame"]), 1)
        out["loadtxt_block_mb"] = round(block_mb, 1)
        out["loadtxt_mb_per_s"] = round(block_mb / median(times["loadtxt"]), 1)
        pairs = zip(times["cotcal"], times["loadtxt"], strict=True)
        vs_loadtxt = median(size_mb / c / (block_mb / t) for c, t in pairs)  # MB/s over MB/s, per round
        out["vs_loadtxt"] = round(vs_loadtxt, 2)
        if peer:
            out["peer_mb_per_s"] = round(size_mb / median(times["peer"]), 1)
            out["vs_peer"] = round(median(p / c for c, p in zip(times["cotcal"], times["peer"], strict=True)), 2)
        else:
            out["peer"] = "no reader importable (set BENCH_PEER_READER=module:function); estimated"
            out["peer_estimate_mb_per_s"] = round(out["loadtxt_mb_per_s"] * PEER_PER_LOADTXT, 1)
            out["vs_peer_estimate"] = round(vs_loadtxt / PEER_PER_LOADTXT, 2)
        tracemalloc.start()
        for snapshot in iter_dump(path):
            del snapshot
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out["peak_mem_mb"] = round(peak / 1e6, 1)
        # VmHWM, the peak resident size of this process image (ru_maxrss would start from the
        # size of the forking bench process)
        probe = ("import re, sys; from cotcal.parsers.dump import iter_dump; import pandas; "
                 "hwm = lambda: int(re.search(r'VmHWM:\\s*(\\d+)', open('/proc/self/status').read())[1]); "
                 "r = hwm(); [None for _ in iter_dump(sys.argv[1])]; print(hwm() - r)")
        rise = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True, text=True,
                              cwd=ROOT, check=True).stdout
        out["peak_rss_rise_mb"] = round(int(rise) / 1e3, 1)
    out["one_frame_arrays_mb"] = round(n * 9 * 8 / 1e6, 1)
    out["one_frame_text_mb"] = round(frame_mb, 1)
    return out


#: The cases whose repose calibration the bench times (both strategies) and twin-tests.
CALIBRATION_CASES = {
    "cotton": {"file": ROOT / "cases" / "cotton.toml", "paper_sets": [],
               "twins": [["--truth", "pairs.residue-residue.cohesion_energy_density=700"],
                         ["--truth", "pairs.residue-residue.cohesion_energy_density=1100"]]},
    # the paper strategy designs all four factors: the seed's fixed restitution and (absent)
    # cohesion get ranges for it (the cohesion range is a token: 1 J/m³ is inert)
    "sesbania": {"file": ROOT / "cases" / "sesbania.toml",
                 "paper_sets": ["tests.repose.factors.restitution=[0.10,0.30]",
                                "tests.repose.factors.cohesion_energy_density=[0.0,1.0]"],
                 "twins": [["--truth", "pairs.sesbania-sesbania.rolling_friction=0.12",
                            "--truth", "pairs.sesbania-sesbania.static_friction=0.50"]]},
}


def _cotcal(args: list[str]) -> tuple[dict | None, float, str]:
    start = time.perf_counter()
    done = subprocess.run([str(ROOT / ".venv" / "bin" / "cotcal"), *args], capture_output=True,
                          text=True)
    wall = time.perf_counter() - start
    try:
        return json.loads(done.stdout), wall, done.stderr
    except json.JSONDecodeError:
        return None, wall, done.stderr


def calibration_strategies(exe: str, out: dict | None = None) -> dict:
    """LIGGGHTS runs and wall time to a verified angle within 2 % of the target, per case: the
    sequential strategy over 3 campaign seeds; the paper strategy for campaign seed 0 on the
    cases where it is affordable (BENCH_PAPER=<seeds> adds cotton's, ~6 min each), then the twin
    experiments (BENCH_TWINS=0 skips them).

    "Verified" means the verification's 95 % interval lies inside target ± 2 % (sequential), or
    for the paper strategy its verification mean and interval are reported against the same band.
    """
    out = {} if out is None else out
    for name, spec in CALIBRATION_CASES.items():
        if not spec["file"].exists():
            continue
        runs = [("sequential", s, ["--strategy", "sequential", "--seed", str(s)]) for s in (0, 1, 2)]
        paper_seeds = ["0"] if name != "cotton" else []
        paper_seeds += [s for s in os.environ.get("BENCH_PAPER", "").split(",") if s and name == "cotton"]
        for seed in paper_seeds:
            sets = [a for item in spec["paper_sets"] for a in ("--set", item)]
            runs.append(("paper", int(seed), ["--strategy", "paper", "--seed", seed, *sets]))
        for strategy, seed, extra in runs:
            print(f"# {name}: calibrate repose --strategy {strategy} --seed {seed} …", flush=True)
            with tempfile.TemporaryDirectory() as tmp:
                summary, wall, err = _cotcal(["calibrate", "repose", str(spec["file"]), "--out", tmp,
                                              "--jobs", "2", "--no-progress", "--json", *extra])
            key = f"{name}_{strategy}_{seed}"
            if summary is None:
                out[key] = {"error": err[-300:]}
                continue
            ver = summary.get("verification") or {}
            mean = ver.get("mean", ver.get("mean_deg"))
            total = summary.get("runs", {}).get("total")
            if total is None:  # the paper strategy counts per stage
                total = sum(v.get("total", 0) for v in summary.get("runs", {}).values() if isinstance(v, dict))
            ci = ver.get("ci_deg") or [math.nan, math.nan]
            target = summary.get("target_deg", math.nan)
            out[key] = {
                "status": summary.get("status"), "runs": total, "wall_s": round(wall, 1),
                "verify_runs": ver.get("n", ver.get("n_ok")), "verified_mean_deg": mean,
                "target_deg": target, "ci95_deg": ci, "rel_error_pct": ver.get("rel_error_pct"),
                "ci_inside_2pct": bool(target * 0.98 <= ci[0] and ci[1] <= target * 1.02),
                "noise_sd_deg": (summary.get("evidence") or {}).get("noise_sd_deg")
                or (summary.get("noise_floor") or {}).get("sd_deg"),
            }
        if os.environ.get("BENCH_TWINS", "1") == "0":
            continue
        for k, truth in enumerate(spec["twins"]):
            print(f"# {name}: twin repose {' '.join(truth[1::2])} …", flush=True)
            with tempfile.TemporaryDirectory() as tmp:
                summary, wall, err = _cotcal(["twin", "repose", str(spec["file"]), *truth, "--out", tmp,
                                              "--jobs", "2", "--no-progress", "--json"])
            if summary is None:
                out[f"{name}_twin_{k}"] = {"error": err[-300:]}
                continue
            out[f"{name}_twin_{k}"] = {
                "truth": summary["truth_given"], "verdict": summary["verdict"],
                "calibration_status": summary["calibration"]["status"],
                "runs": (summary["calibration"].get("runs") or {}).get("total"),
                "wall_s": round(wall, 1),
                "factors": {f: {"verdict": r["verdict"], "truth": r["truth"], "range": r["range"]}
                            for f, r in summary["factors"].items()}}
    return out


def coverage_fast_tier(out: dict | None = None, where: Path = Path("bench-coverage")) -> dict:
    """Share of synthetic twins whose truth lies in the reported 90 % range, per factor, with its
    95 % Clopper–Pearson interval (the fast tier of ``cotcal coverage``, issue #23)."""
    from cotcal.calibrate.coverage import FAST, run_coverage

    out = {} if out is None else out
    result = run_coverage(FAST, out=where)
    for f, row in result["coverage"].items():
        out[f] = {"inside": row["inside"], "n": row["n"], "coverage": round(row["coverage"], 3),
                  "ci95": [round(v, 3) for v in row["ci95"]], "identified": row["identified"],
                  "by_surface": {s: round(r["coverage"], 3) for s, r in row["by_surface"].items()},
                  "rank_histogram": result["rank_histogram"][f],
                  "rank_uniformity_p": result["rank_uniformity_p"][f]}
    out["goal_met"] = result["goal_met"]
    out["statuses"] = result["statuses"]
    out["cpu_s"], out["wall_s"] = result["cpu_s"], result["wall_s"]
    out["files"] = str(where / "coverage.json") + ", " + str(where / "rank_histogram.png")
    return out


def main() -> None:
    exe = resolve_executable()
    case = load_case(CASE)
    specs = drop_specs(case)
    report = Rows()
    report["cores"] = os.cpu_count()

    with tempfile.TemporaryDirectory() as tmp:
        one = write_decks(specs[:1], Path(tmp) / "one")
        report["one_run_bare_default_mpi_s"] = round(best_of(3, lambda: bare_runs(one, exe, 1, False)), 3)
        # a 0.1 s row: three times the pairs for the same CI width per minute of bench
        paired(report, "one_run", lambda: bare_runs(one, exe, 1), lambda: pipeline_time(specs[:1], exe, 1), 1,
               pairs=3 * PAIRS)
        dirs = write_decks(specs, Path(tmp) / "eight")
        # 0.4-0.8 s batches: three times the pairs too (their ratio spread 1.02-1.09 over
        # repeats of 11 pairs on 2 jobs)
        for jobs in (1, 2):
            paired(report, f"8_jobs{jobs}", lambda j=jobs: bare_runs(dirs, exe, j),
                   lambda j=jobs: pipeline_time(specs, exe, j), len(specs), pairs=3 * PAIRS)
    report["speedup_2_jobs"] = round(report["8_jobs1_cotcal_s"] / report["8_jobs2_cotcal_s"], 3)
    report["speedup_2_jobs_bare"] = round(report["8_jobs1_bare_s"] / report["8_jobs2_bare_s"], 3)

    # the whole CLI campaign, fresh, versus its own decks run bare at the same parallelism
    all_specs = [spec for s in drop.sweep_setups(case) for spec in s.sweep]
    for label, extra in (("campaign", []), ("campaign_noplots", ["--no-plots"])):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "campaign"
            start = time.perf_counter()
            subprocess.run([str(ROOT / ".venv" / "bin" / "cotcal"), "run", "drop", str(CASE),
                            "--out", str(out), "--jobs", "2", "--no-progress", *extra], check=True,
                           stdout=subprocess.DEVNULL)
            report[f"{label}_cotcal_s"] = round(time.perf_counter() - start, 3)
            decks = sorted(p for p in (out / "runs").iterdir())
            for d in decks:
                for name in list(d.iterdir()):
                    if name.name not in ("in.liggghts", "plate.stl"):
                        name.unlink()
            report["campaign_decks"] = len(decks)
            report[f"{label}_bare_s"] = round(bare_runs(decks, exe, 2), 3)
            report[f"{label}_ratio"] = round(report[f"{label}_cotcal_s"] / report[f"{label}_bare_s"], 3)
    report["sweep_points"] = len(all_specs)

    # heavier points: 12 repose runs (funnel, 12 cohesive spheres, settle loop, heap silhouettes,
    # audit PNG): the per-run ratio of issue #14 (target ≤ 1.05), serial and on 2 jobs
    rspecs, audit_off = repose_specs(), repose_specs(audit=False)
    with tempfile.TemporaryDirectory() as tmp:
        dirs = write_decks(rspecs, Path(tmp))
        report["repose12_bare_default_mpi_jobs2_s"] = round(best_of(3, lambda: bare_runs(dirs, exe, 2, False)), 3)
        for jobs in (1, 2):
            paired(report, f"repose12_jobs{jobs}", lambda j=jobs: bare_runs(dirs, exe, j),
                   lambda j=jobs: pipeline_time(rspecs, exe, j), len(rspecs))
        paired(report, "repose12_no_audit_jobs1", lambda: bare_runs(dirs, exe, 1),
               lambda: pipeline_time(audit_off, exe, 1), len(audit_off))
    # where the per-run time goes, stage by stage on the worker thread (median of 3 batches)
    stages = report.nest("per_run_ms")
    for label, batch in (("drop", specs), ("repose", rspecs), ("repose_no_audit", audit_off)):
        stages[label] = median_of([per_run_stages(batch, exe) for _ in range(3)])
    # the critical path between two runs on one job: from a LIGGGHTS exit to the next spawn
    handoff = report.nest("handoff_jobs1")
    for label, batch in (("drop", specs), ("repose", rspecs)):
        handoff[label] = handoff_gaps(batch, exe)
    dump_throughput(report.nest("dump"))
    if os.environ.get("BENCH_COVERAGE", "1") != "0":
        coverage_fast_tier(report.nest("coverage"))
    if os.environ.get("BENCH_CALIBRATION", "1") == "0":
        print("# calibrations skipped (BENCH_CALIBRATION=0)", flush=True)
    else:
        calibration_strategies(exe, report.nest("calibration"))

    print("\n# all rows", flush=True)
    width = max(len(k) for k in report)
    for key, value in report.items():
        print(f"{key:<{width}}  {value}")
    Path("bench-results.json").write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
