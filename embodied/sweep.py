"""Replicates and parameter sweeps: ``embodied sweep`` and ``embodied report``.

A sweep runs every combination of ``--grid`` values (or of a TOML sweep file's
``[grid]`` table) with ``--seeds`` replicates, one run folder each, on local worker
processes (``--workers``, default the number of cores) or on a Ray cluster (``--backend
ray --address ...``; ``pip install -e '.[ray]'`` in a clone). Replicate k of every
condition uses the same seed, derived with ``SeedSequence(sweep_seed).spawn`` from k alone (a paired
design), never from worker identity or time, so a sweep gives the same numbers on any
backend and with any number of workers.

The sweep folder holds ``sweep.json`` (the plan), one run folder per run
(``runs/c<condition>-r<replicate>/``), and what :func:`report` makes from the folders
alone: ``results.csv`` (one row per run: parameters, seed, status, final and
time-averaged metrics, wall time), ``summary.csv`` (per condition: mean and 95 %
interval over seeds) and ``<metric>.png`` (per condition over time, needs matplotlib).

A failed run is reported with its error and retried once; running the same sweep again
skips finished runs and resumes interrupted ones from their checkpoints. The sweep folder
is locked for the life of the sweep and every run folder for the life of its run, so a
second sweep (or run) on the same folder is refused before it touches anything.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import math
import multiprocessing
import os
import shutil
import signal
import sys
import tarfile
import tempfile
import time
import traceback
import warnings
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from embodied.args import Parser, path_arg
from embodied.config import ConfigError, dotted, load_toml, parse_set, refuse_second_value
from embodied.lock import LOCK_NAME, FolderLock
from embodied.record import make_folder, write_table

__all__ = ["Plan", "make_plan", "report", "report_main", "run_sweep", "sweep_main"]

NO_MATPLOTLIB = (
    "plots: none written: matplotlib is not installed "
    "(pip install matplotlib, or the [plots] extra: pip install -e '.[plots]')"
)

# two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom (then ~normal)
_T975 = [
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
]


def run_seed(sweep_seed: int, replicate: int) -> int:
    """Seed of replicate k: a child of the sweep seed by index.

    The child's 63 bits are rounded to the nearest double (at most 53 significant bits),
    so that the seed reads back exactly in any JSON or CSV reader that parses numbers as
    doubles (JavaScript, spreadsheets, pandas' float columns). Until configuration
    integers stopped passing through a float, every sweep run was in fact seeded with this
    rounded value while sweep.json recorded the unrounded one; rounding here keeps those
    runs bit for bit, and :func:`same_plan` lets their folders resume.
    """
    ss = np.random.SeedSequence(sweep_seed).spawn(replicate + 1)[replicate]
    child = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
    return min(int(float(child)), _LARGEST_DOUBLE_SEED)


_LARGEST_DOUBLE_SEED = 2**63 - 2**10  # the largest double below 2**63 (run.seed's bound)


def same_plan(old: Plan, new: Plan) -> bool:
    """Whether two plans are the same sweep; a plan written before :func:`run_seed`
    rounded its seeds (its runs used the rounded ones) equals its rounded form."""
    new = json.loads(json.dumps(new))
    if old == new:
        return True
    runs = old.get("runs")
    if not isinstance(runs, list) or not all(
        isinstance(r, dict) and isinstance(r.get("seed"), int) for r in runs
    ):
        return False
    rounded = [{**r, "seed": min(int(float(r["seed"])), _LARGEST_DOUBLE_SEED)} for r in runs]
    return {**old, "runs": rounded} == new


Plan = dict[str, Any]


def make_plan(
    scenario: str,
    grid: dict[str, list[Any]],
    seeds: int,
    sweep_seed: int = 0,
    fixed: dict[str, Any] | None = None,
    batch: int = 1,
) -> Plan:
    """The runs of a sweep, in a fixed order (conditions in grid order, then replicates).

    With ``batch`` K > 1 each condition's replicates run K at a time as one batch
    (:mod:`embodied.batch`): replicates bK .. bK + K - 1 share a process and a world.

    Raises:
        ConfigError: ``batch`` is below 1 or does not divide ``seeds``.
    """
    if batch < 1:
        raise ConfigError("--batch", batch, "an integer >= 1")
    if seeds % batch:
        raise ConfigError("--batch", batch, f"a divisor of --seeds ({seeds})")
    keys = list(grid)
    conditions = [
        dict(zip(keys, values, strict=True))
        for values in itertools.product(*(grid[k] for k in keys))
    ] or [{}]
    runs = []
    for c, cond in enumerate(conditions):
        for r in range(seeds):
            runs.append(
                {
                    "index": len(runs),
                    "condition": c,
                    "replicate": r,
                    "params": cond,
                    "seed": run_seed(sweep_seed, r),
                    "folder": f"runs/c{c:03d}-r{r:03d}",
                }
            )
    plan = {
        "format": 1,
        "scenario": scenario,
        "grid": grid,
        "seeds": seeds,
        "sweep_seed": sweep_seed,
        "fixed": dict(fixed or {}),
        "conditions": conditions,
        "runs": runs,
    }
    if batch > 1:  # absent otherwise, so an unbatched plan reads as before
        plan["batch"] = batch
    return plan


def _overrides(plan: Plan, run: dict[str, Any]) -> dict[str, Any]:
    return {**plan["fixed"], **run["params"], "run.seed": run["seed"]}


def _validate(plan: Plan, scenario: Any) -> None:
    """Every condition's configuration is valid, and batchable if the plan batches
    (raises ConfigError before any run)."""
    from embodied.batch import check_batchable
    from embodied.sensors import ir_tables

    for cond in plan["conditions"]:
        cfg = scenario.config({**plan["fixed"], **cond})
        if cfg.run.steps < 1:
            raise ConfigError("run.steps", cfg.run.steps, "at least 1 in a sweep (no metrics)")
        scenario.build_arena(cfg)
        if cfg.sensors.ir.model == "table":
            ir_tables(cfg)  # a table that cannot be read fails every run
        if plan.get("batch", 1) > 1:
            check_batchable(scenario, [cfg] * plan["batch"])


def _execute_batch(scenario_ref: Any, overrides: list[dict[str, Any]], outs: list[str]) -> dict:
    """Run one batch of replicates (:func:`embodied.batch.run_batch`); never raises."""
    from embodied.batch import run_batch
    from embodied.scenario import get_scenario

    t0 = time.perf_counter()
    if _STOPPING is not None and _STOPPING.is_set():
        return {"runs": [{"status": "skipped", "error": None, "wall_time_s": 0.0}] * len(outs)}
    try:
        sc = get_scenario(scenario_ref) if isinstance(scenario_ref, str) else scenario_ref
        res = run_batch(sc, [sc.config(o) for o in overrides], [Path(o) for o in outs], force=True)
        _orphaned()
        wall = time.perf_counter() - t0
        return {
            "runs": [
                {"status": s["status"], "error": s.get("error"), "wall_time_s": wall}
                for s in res.summaries
            ]
        }
    except Exception as exc:  # reported, retried once
        err = {
            "status": "failed",
            "error": f"{type(exc).__name__}: {exc}",
            "wall_time_s": time.perf_counter() - t0,
            "traceback": traceback.format_exc(limit=5),
        }
        return {"runs": [err] * len(outs)}


class _SweepStop:
    """SIGINT or SIGTERM to a local sweep (a signal handler, and the sweep's stop flag).

    The first signal is noted and passed on, as SIGTERM, to the worker processes, whose
    runs stop at their next step with a checkpoint (the runner's own handling); no
    further run starts. A run that comes back interrupted because its worker got a
    signal itself (Ctrl-C reaches the whole process group) stops the sweep the same way.
    Before, the main process died of SIGTERM and its workers ran on, orphaned, to the
    end of their runs; the same command now resumes the sweep where it stopped."""

    def __init__(self, quiet: bool = True) -> None:
        self.signum: int | None = None
        self.event = multiprocessing.get_context().Event()  # read by the workers
        self.quiet = quiet

    def __call__(self, signum: int, frame: Any = None) -> None:
        if self.signum is None:
            self.signum = signum
            self.event.set()
            self.pass_on()
            if not self.quiet:  # os.write: safe from a handler, unlike print
                os.write(2, STOPPING.encode())

    def pass_on(self) -> None:
        """SIGTERM to every worker: a running run stops (later signals it ignores), an
        idle worker ignores it. Sent again while the sweep waits, for a run that had
        not yet set up its handler the first time."""
        for child in multiprocessing.active_children():
            with contextlib.suppress(OSError):
                os.kill(child.pid, signal.SIGTERM)


def _stop_on_signals(stop: _SweepStop) -> contextlib.AbstractContextManager[None]:
    """Route SIGINT and SIGTERM of the main process to ``stop`` while a sweep runs."""
    from embodied.runner import handling

    return handling({signal.SIGINT: stop, signal.SIGTERM: stop})


PR_SET_PDEATHSIG = 1  # prctl(2)
STOPPING = (
    "stopping: each running run stops at its next step, with a checkpoint (a run still "
    "compiling its kernels first finishes that); no further run starts\n"
)
COLD = (
    "the runs compile numba's kernels before their first steps (once per machine, "
    "cached from then on); a sweep shows no progress until a run ends"
)


_STOPPING: Any = None  # in a pool worker, the sweep's stop event
_SWEEP_PID = 0  # in a pool worker, the sweep's process


def _worker_init(stopping: Any = None) -> None:
    """A pool worker ignores SIGINT and SIGTERM between runs (the runner handles them
    during a run, and the sweep passes them on), starts no run once the sweep is
    stopping (``stopping``, an event), and on Linux gets SIGTERM when the sweep's
    process dies, even of SIGKILL: a run then stops with its checkpoint and the worker
    exits after it (:func:`_orphaned`), an idle worker at once."""
    global _STOPPING, _SWEEP_PID
    _STOPPING, _SWEEP_PID = stopping, os.getppid()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _between_runs)
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    _orphaned()  # the sweep died before prctl


def _between_runs(signum: int, frame: Any) -> None:
    """A worker's signal handler between runs: ignored, unless the sweep is gone."""
    _orphaned()


def _orphaned() -> None:
    """End a pool worker whose sweep process is gone (its result has no reader)."""
    if _SWEEP_PID and os.getppid() != _SWEEP_PID:
        os._exit(1)


def _status(folder: Path) -> str:
    try:
        return json.loads((folder / "summary.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return "checkpointed" if (folder / "checkpoint.pkl").exists() else "new"


def _execute(scenario_ref: Any, overrides: dict[str, Any], out: str, resume: bool) -> dict:
    """Run one run into ``out``; never raises (errors come back in the result)."""
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    t0 = time.perf_counter()
    if _STOPPING is not None and _STOPPING.is_set():
        return {"status": "skipped", "error": None, "wall_time_s": 0.0}
    try:
        sc = get_scenario(scenario_ref) if isinstance(scenario_ref, str) else scenario_ref
        cfg = sc.config(overrides)
        res = run_scenario(
            sc,
            cfg,
            RunOptions(
                out=Path(out),
                resume=resume,
                force=not resume,
                no_rrd=True,
                quiet=True,
                warm_up=False,
            ),
        )
        s = res.summary
        _orphaned()
        return {
            "status": s["status"],
            "error": s.get("error"),
            "wall_time_s": time.perf_counter() - t0,
        }
    except Exception as exc:  # reported, retried once
        return {
            "status": "failed",
            "error": f"{type(exc).__name__}: {exc}",
            "wall_time_s": time.perf_counter() - t0,
            "traceback": traceback.format_exc(limit=5),
        }


def _extract(data: bytes, folder: Path) -> None:
    """Unpack a run folder's tar archive into ``folder``, refusing any member that is not
    a plain file or folder inside it. ``extractall(filter="data")`` does this from Python
    3.11.4 (and 3.12) on; 3.11.0 to 3.11.3 lack the ``filter`` argument, so the check is
    made here on every version."""
    root = folder.resolve()
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        members = tar.getmembers()
        for m in members:
            target = (root / m.name).resolve()
            if not (m.isfile() or m.isdir()) or (target != root and root not in target.parents):
                raise ValueError(f"unsafe member {m.name!r} in a run archive")
        if hasattr(tarfile, "data_filter"):
            tar.extractall(folder, members=members, filter="data")
        else:  # Python < 3.11.4: the members were checked above
            tar.extractall(folder, members=members)


def _execute_packed(scenario_ref: Any, overrides: dict[str, Any], packed: bytes | None) -> dict:
    """Ray worker: run in a temporary folder, send the folder back as a tar archive."""
    tmp = Path(tempfile.mkdtemp(prefix="embodied-ray-"))
    out = tmp / "run"
    resume = packed is not None
    if packed:
        out.mkdir()
        _extract(packed, out)
    result = _execute(scenario_ref, overrides, str(out), resume)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        if out.exists():
            tar.add(out, arcname=".")
    shutil.rmtree(tmp, ignore_errors=True)
    return {**result, "archive": buf.getvalue()}


def _pack(folder: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(folder, arcname=".")
    return buf.getvalue()


class _Progress:
    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.quiet = total, quiet
        self.done = self.failed = self.running = 0
        self.slots = 1
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last: tuple[int, int, int] | None = None

    def show(self, final: bool = False) -> None:
        """One progress line: rewritten in place on a terminal; in a log, a line only when
        the counts change, so a log reads as one line per finished run."""
        if self.quiet:
            return
        counts = (self.done, self.failed, self.running)
        if not self.tty and counts == self.last:
            return
        self.last = counts
        el = time.perf_counter() - self.t0
        left = self.total - self.done - self.failed
        eta = (
            el / max(1, self.done + self.failed) * left if self.done + self.failed else float("nan")
        )
        running = min(self.running, self.slots)
        queued = f", {self.running - running} queued" if self.running > running else ""
        line = (
            f"sweep: {self.done}/{self.total} done, {running} running{queued}, {self.failed} failed"
            f", {el:.0f} s" + (f", ETA {eta:.0f} s" if math.isfinite(eta) and left else "")
        )
        if self.tty:
            sys.stderr.write("\r" + line + "\033[K" + ("\n" if final else ""))
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()


def _connect_ray(address: str | None, quiet: bool = False) -> Any:
    """Import Ray and connect to ``address`` (a ``ray://host:10001`` client address, a
    cluster's ``host:6379``, or None for a new local Ray); errors are one line. Says
    that it is connecting (unless ``quiet``), and each retry: Ray's client server can
    take 40 s to report a failed start."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--backend",
            "ray",
            "needs Ray, which is not installed; install it with "
            "pip install -e '.[ray]' in this project's clone",
        ) from None
    if ray.is_initialized():
        return ray
    kwargs: dict[str, Any] = {"log_to_driver": False}
    if address is None:
        kwargs["include_dashboard"] = False
    elif address.startswith("ray://"):
        try:
            import grpc  # noqa: F401  (Ray's client needs ray[client]'s grpcio)
        except ImportError:
            raise ConfigError(
                "--address",
                address,
                "a ray:// address needs Ray's client: pip install 'ray[client]' "
                "(the [ray] extra includes it)",
            ) from None
    # Ray's client server starts a Python process per client, and on a loaded machine the
    # first start can miss its deadline ("Initialization failure from server"): try again
    tries = 3 if address is not None and address.startswith("ray://") else 1
    if not quiet:
        print(f"connecting to {address or 'a new local Ray'} ...", file=sys.stderr, flush=True)
    for attempt in range(tries):
        try:
            ray.init(address=address, **kwargs)
            return ray
        except Exception as exc:  # ConnectionError, ValueError, grpc errors: all one line
            if attempt + 1 < tries and "Initialization failure" in str(exc):
                if not quiet:
                    print(
                        f"Ray's client server did not start in time; trying again "
                        f"({attempt + 2} of {tries})",
                        file=sys.stderr,
                        flush=True,
                    )
                time.sleep(2.0)
                continue
            _ray_refused(address, exc)
    raise AssertionError("unreachable")  # every try returns or raises


def _ray_refused(address: str | None, exc: Exception) -> NoReturn:
    """The one-line error for a Ray that could not be reached."""
    where = address or "a new local Ray"
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    raise ConfigError(
        "--address", where, f"a reachable Ray cluster (connecting failed: {msg})"
    ) from None


def run_sweep(
    plan: Plan,
    out: Path,
    *,
    scenario: Any = None,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    force: bool = False,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run (or continue) a sweep into ``out``; returns the report's summary.

    Raises:
        ConfigError: the plan is invalid or ``out`` holds a different sweep.
    """
    from embodied.scenario import get_scenario

    sc = scenario if scenario is not None else get_scenario(plan["scenario"])
    if plan.get("batch", 1) > 1 and backend != "local":
        raise ConfigError("--batch", plan["batch"], "1 with --backend ray (batches run locally)")
    _validate(plan, sc)
    if out.is_dir():
        _check_folder(out, plan, force)  # before the lock file: a refusal leaves no trace
    ray = _connect_ray(address, quiet) if backend == "ray" else None  # before anything is written
    make_folder(out)
    with FolderLock(out):  # one sweep per folder; each run also locks its own folder
        return _run_sweep_locked(plan, out, sc, scenario, workers, backend, ray, force, quiet)


def read_plan(out: Path, option: str = "FOLDER", hint: str = "") -> Plan:
    """``out/sweep.json``, the sweep's plan.

    Raises:
        ConfigError: it is missing, not JSON, or not a plan (an object with its runs).
    """
    path = out / "sweep.json"
    try:
        plan = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(option, str(out), "a sweep folder (no sweep.json there)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else "not JSON"
        raise ConfigError(
            option, str(out), f"a sweep folder with a readable sweep.json ({why}{hint})"
        ) from None
    if not isinstance(plan, dict) or not isinstance(plan.get("runs"), list):
        raise ConfigError(
            option, str(out), f"a sweep folder whose sweep.json is a sweep's plan (it is not{hint})"
        )
    return plan


def _check_folder(out: Path, plan: Plan, force: bool) -> None:
    """Refuse an ``out`` that holds something other than this sweep (unless ``force``)."""
    if (out / "sweep.json").exists():
        if force:
            return
        old = read_plan(out, "--out", "; use --force to replace it")
        if not same_plan(old, plan):
            raise ConfigError(
                "--out",
                str(out),
                "a new folder or the same sweep (it holds a "
                "different sweep.json; use --force to replace it)",
            )
    elif any(f.name != LOCK_NAME for f in out.iterdir()) and not force:
        raise ConfigError(
            "--out",
            str(out),
            "an empty or new folder, or a sweep folder (use --force to run the sweep here "
            "beside what it holds)",
        )


def _run_sweep_locked(
    plan: Plan,
    out: Path,
    sc: Any,
    scenario: Any,
    workers: int | None,
    backend: str,
    ray: Any,
    force: bool,
    quiet: bool,
) -> dict[str, Any]:
    _check_folder(out, plan, force)  # again, now that no other process can change it
    plan_path = out / "sweep.json"
    plan_path.write_text(json.dumps(plan, indent=2) + "\n")
    ref = sc if scenario is not None else plan["scenario"]
    todo = []
    for run in plan["runs"]:
        st = _status(out / run["folder"])
        if st != "completed":
            todo.append((run, st))
    prog = _Progress(len(plan["runs"]), quiet)
    prog.done = len(plan["runs"]) - len(todo)
    failures: dict[int, str] = {}
    attempts: dict[int, int] = {}
    stop = _SweepStop(quiet)
    if backend != "ray" and not quiet and todo:
        from embodied.warmup import cache_is_cold

        if cache_is_cold():
            print(COLD, file=sys.stderr, flush=True)

    def submit(run: dict[str, Any], st: str) -> Any:
        folder = out / run["folder"]
        folder.parent.mkdir(parents=True, exist_ok=True)
        resume = st in ("checkpointed", "interrupted") and (folder / "checkpoint.pkl").exists()
        attempts[run["index"]] = attempts.get(run["index"], 0) + 1
        prog.running += 1
        if backend == "ray":
            packed = _pack(folder) if resume else None
            return remote.remote(ref, _overrides(plan, run), packed)
        return pool.submit(_execute, ref, _overrides(plan, run), str(folder), resume)

    def finish(run: dict[str, Any], result: dict[str, Any]) -> bool:
        prog.running -= 1
        folder = out / run["folder"]
        if "archive" in result:
            if folder.exists():
                shutil.rmtree(folder)
            folder.mkdir(parents=True)
            _extract(result["archive"], folder)
        if result["status"] == "completed":
            prog.done += 1
            failures.pop(run["index"], None)
            return True
        if result["status"] == "skipped":  # the sweep was stopping: left for the resume
            return True
        failures[run["index"]] = result.get("error") or result["status"]
        if result["status"] == "interrupted" and backend != "ray":
            stop(signal.SIGINT)
        if result["status"] == "failed" and attempts[run["index"]] < 2 and stop.signum is None:
            return False  # retry once
        if result["status"] == "failed":
            prog.failed += 1
            _note_failure(folder, result)
        return True

    if backend == "ray":
        remote = ray.remote(_execute_packed)
        prog.slots = max(1, int(ray.cluster_resources().get("CPU", 1)))
        pending = {submit(run, st): run for run, st in todo}
        prog.show()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref_ in ready:
                run = pending.pop(ref_)
                if not finish(run, ray.get(ref_)):
                    pending[submit(run, "failed")] = run
            prog.show()
    elif plan.get("batch", 1) > 1:
        n = workers or os.cpu_count() or 1
        prog.slots = n * plan["batch"]  # a worker steps a batch's replicates together
        with (
            _stop_on_signals(stop),
            ProcessPoolExecutor(
                max_workers=n, initializer=_worker_init, initargs=(stop.event,)
            ) as pool,
        ):
            _run_batches(plan, out, ref, todo, pool, prog, failures, attempts, stop)
    else:
        prog.slots = workers or os.cpu_count() or 1
        with (
            _stop_on_signals(stop),
            ProcessPoolExecutor(
                max_workers=prog.slots, initializer=_worker_init, initargs=(stop.event,)
            ) as pool,
        ):
            pending = {submit(run, st): run for run, st in todo}
            prog.show()
            while pending:
                ready, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for fut in ready:
                    run = pending.pop(fut)
                    if not finish(run, fut.result()):
                        pending[submit(run, "failed")] = run
                _drop_unstarted(pending, stop, prog)
                prog.show()
    prog.show(final=True)
    summary = report(out)
    if stop.signum is not None:  # the runs the stop interrupted are not failures
        summary["interrupted"] = signal.Signals(stop.signum).name
        failures = {i: e for i, e in failures.items() if e != "interrupted"}
    if failures and not quiet:
        for idx, err in sorted(failures.items()):
            print(f"run {idx} ({plan['runs'][idx]['folder']}) failed: {err}", file=sys.stderr)
    return summary


def _drop_unstarted(pending: dict[Any, Any], stop: _SweepStop, prog: Any) -> None:
    """Once the sweep is stopping, cancel the runs (or batches) that the pool has not
    handed to a worker (those it has, the workers skip) and pass the stop on again."""
    if stop.signum is None:
        return
    stop.pass_on()
    for fut in [f for f in pending if f.cancel()]:
        runs = pending.pop(fut)
        prog.running -= len(runs) if isinstance(runs, list) else 1


def _run_batches(
    plan: Plan,
    out: Path,
    ref: Any,
    todo: list[tuple[dict[str, Any], str]],
    pool: ProcessPoolExecutor,
    prog: Any,
    failures: dict[int, str],
    attempts: dict[int, int],
    stop: _SweepStop,
) -> None:
    """Run the batches that hold an unfinished run, each again from its start (a batch
    is not resumable), a failed batch retried once."""
    k = plan["batch"]
    unfinished = {run["index"] for run, _ in todo}
    batches = []
    for start in range(0, len(plan["runs"]), k):
        runs = plan["runs"][start : start + k]
        if any(r["index"] in unfinished for r in runs):
            batches.append(runs)
            prog.done -= sum(r["index"] not in unfinished for r in runs)

    def submit(runs: list[dict[str, Any]]) -> Any:
        for r in runs:
            (out / r["folder"]).parent.mkdir(parents=True, exist_ok=True)
            attempts[r["index"]] = attempts.get(r["index"], 0) + 1
        prog.running += len(runs)
        return pool.submit(
            _execute_batch,
            ref,
            [_overrides(plan, r) for r in runs],
            [str(out / r["folder"]) for r in runs],
        )

    pending = {submit(b): b for b in batches}
    prog.show()
    while pending:
        ready, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
        for fut in ready:
            runs = pending.pop(fut)
            prog.running -= len(runs)
            results = fut.result()["runs"]
            if any(r["status"] == "interrupted" for r in results):
                stop(signal.SIGINT)
            failed = any(r["status"] == "failed" for r in results)
            if failed and attempts[runs[0]["index"]] < 2 and stop.signum is None:
                pending[submit(runs)] = runs
                continue
            for run, result in zip(runs, results, strict=True):
                if result["status"] == "skipped":
                    continue
                if result["status"] == "completed":
                    prog.done += 1
                    failures.pop(run["index"], None)
                else:
                    failures[run["index"]] = result.get("error") or result["status"]
                    prog.failed += result["status"] == "failed"
                    if result["status"] == "failed":
                        _note_failure(out / run["folder"], result)
        _drop_unstarted(pending, stop, prog)
        prog.show()


def _note_failure(folder: Path, result: dict[str, Any]) -> None:
    """A run that failed before its runner wrote a summary (a configuration its world
    refused, a crash) gets one saying so, so that the report counts it as failed and
    results.csv names the error; a summary the runner wrote is left as it is."""
    path = folder / "summary.json"
    if path.exists():
        return
    folder.mkdir(parents=True, exist_ok=True)
    keep = ("status", "error", "wall_time_s")
    path.write_text(json.dumps({k: result.get(k) for k in keep}, indent=2) + "\n")


# ----------------------------------------------------------------------------- report


def read_metrics(folder: Path) -> list[dict[str, float]]:
    try:
        with open(folder / "metrics.csv", newline="") as f:
            return [
                {k: float(v) for k, v in r.items() if v not in ("", None)}
                for r in csv.DictReader(f)
            ]
    except (OSError, ValueError):
        return []


def mean_ci(values: list[float]) -> tuple[float, float, float]:
    """(mean, lower, upper) of a 95 % t interval; NaNs ignored. One value has no
    interval (NaN bounds, not a zero-width one that reads as certainty)."""
    v = np.array([x for x in values if x == x], dtype=float)
    if len(v) == 0:
        return (math.nan, math.nan, math.nan)
    m = float(v.mean())
    if len(v) < 2:
        return (m, math.nan, math.nan)
    t = _T975[min(len(v) - 1, len(_T975)) - 1] if len(v) - 1 <= len(_T975) else 1.96
    h = t * float(v.std(ddof=1)) / math.sqrt(len(v))
    return (m, m - h, m + h)


def mean_band(
    runs: Sequence[list[dict[str, float]]], name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int] | None:
    """Mean and 95 % interval of one metric over runs, row by row (over the rows all runs
    have): ``(steps, time_s, ci, n_runs)`` with ``ci`` (K, 3) of mean, low, high; None if
    no run has the metric."""
    runs = [r for r in runs if r and name in r[0]]
    if not runs:
        return None
    k = min(len(r) for r in runs)
    vals = np.array([[row.get(name, math.nan) for row in r[:k]] for r in runs])
    ci = np.array([mean_ci(list(vals[:, j])) for j in range(k)])
    steps = np.array([row["step"] for row in runs[0][:k]])
    times = np.array([row["time_s"] for row in runs[0][:k]])
    return steps, times, ci, len(runs)


def report(out: Path, metrics: Sequence[str] | None = None) -> dict[str, Any]:
    """Aggregate a sweep folder into results.csv, summary.csv and plots, from files alone."""
    plan = read_plan(out)
    rows = []
    series: dict[int, list[list[dict[str, float]]]] = {}
    for run in plan["runs"]:
        folder = out / run["folder"]
        m = read_metrics(folder)
        try:
            s = json.loads((folder / "summary.json").read_text())
        except (OSError, ValueError):
            s = {"status": "missing"}
        row: dict[str, Any] = {
            "run": run["index"],
            "condition": run["condition"],
            "replicate": run["replicate"],
            "seed": run["seed"],
        }
        row.update({f"param:{k}": v for k, v in run["params"].items()})
        row.update(
            {
                "status": s.get("status"),
                "error": s.get("error") or "",
                "wall_time_s": s.get("wall_time_s"),
            }
        )
        if m:
            last = m[-1]
            for k, v in last.items():
                if k not in ("step", "time_s"):
                    row[f"final:{k}"] = v
            with warnings.catch_warnings():  # a measure undefined all run: NaN, no warning
                warnings.simplefilter("ignore", RuntimeWarning)
                for k in last:
                    if k not in ("step", "time_s"):
                        row[f"mean:{k}"] = float(np.nanmean([r.get(k, math.nan) for r in m]))
            row["steps"] = int(last["step"])
        rows.append(row)
        series.setdefault(run["condition"], []).append(m if s.get("status") == "completed" else [])
    columns = {k for runs in series.values() for m in runs if m for k in m[0]} - {"step", "time_s"}
    unknown = [k for k in metrics or () if columns and k not in columns]
    if unknown:
        raise ConfigError(
            "--metric",
            unknown[0],
            "a column of the runs' metrics.csv: " + ", ".join(sorted(columns)),
        )
    cols = write_table(out / "results.csv", rows)
    keys = [k for k in cols if k.startswith(("final:", "mean:"))]
    summary_rows = []
    for c, cond in enumerate(plan["conditions"]):
        mine = [r for r in rows if r["condition"] == c]
        srow: dict[str, Any] = {
            "condition": c,
            **{f"param:{k}": v for k, v in cond.items()},
            "runs": len(mine),
            "completed": sum(r["status"] == "completed" for r in mine),
        }
        done = [r for r in mine if r["status"] == "completed"]  # a partial run's last row
        for k in keys:  # is from an earlier step than a finished run's: not averaged in
            vals = [r[k] for r in done if r.get(k) not in (None, "")]
            m, lo, hi = mean_ci(vals)
            srow[k], srow[k + ":ci_low"], srow[k + ":ci_high"] = m, lo, hi
            # the runs the mean is over: a measure undefined in a run (NaN) is left out
            srow[k + ":n"] = sum(v == v for v in vals)
        summary_rows.append(srow)
    write_table(out / "summary.csv", summary_rows)
    plotted, undefined = _plots(out, plan, series, metrics)
    note = None
    if plotted == [NO_MATPLOTLIB]:
        plotted, note = [], NO_MATPLOTLIB
    return {
        "plot_note": note,
        "runs": len(rows),
        "completed": sum(r["status"] == "completed" for r in rows),
        "failed": sum(r["status"] == "failed" for r in rows),
        "summary": summary_rows,
        "plots": plotted,
        "unplotted": undefined,
    }


def _label(cond: dict[str, Any]) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in cond.items()) or "all runs"


def _plots(
    out: Path,
    plan: Plan,
    series: dict[int, list[list[dict[str, float]]]],
    metrics: Sequence[str] | None,
) -> tuple[list[str], list[str]]:
    """One PNG per metric: (files written, metrics left out because no run has a value
    of them, as a scenario's measure before its first window; an empty plot says nothing)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return [NO_MATPLOTLIB], []
    first = next((m for runs in series.values() for m in runs if m), [])
    if not first:
        return [], []
    names = (
        list(metrics)
        if metrics
        else ["mean_performance", *[k for k in first[0] if k.startswith("external_")][:3]]
    )
    written, undefined = [], []
    for name in names:
        bands = {c: mean_band(runs, name) for c, runs in sorted(series.items())}
        bands = {c: b for c, b in bands.items() if b is not None and np.isfinite(b[2][:, 0]).any()}
        if not bands:
            undefined.append(name)
            continue
        fig, ax = plt.subplots(figsize=(6, 3.6))
        for c, (steps, _, ci, used) in bands.items():
            label = _label(plan["conditions"][c]) + f" (n={used})"
            if len(steps) < 2:  # one row: the interval as an error bar (a band needs two)
                err = np.abs(ci[:, 1:] - ci[:, :1]).T
                ax.errorbar(steps, ci[:, 0], yerr=err, fmt="o", capsize=4, label=label)
                continue
            ax.plot(steps, ci[:, 0], label=label)
            ax.fill_between(steps, ci[:, 1], ci[:, 2], alpha=0.2)
        ax.set_xlabel("step")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path.name)
    return written, undefined


# ----------------------------------------------------------------------------- CLI


def _parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``key=v1,v2`` items to {key: [v1, v2]} (values read as TOML, else strings)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not raw.strip() or not key.strip():
            raise ConfigError("--grid", item, "key=v1,v2,... e.g. exchange.rate=0.05,0.1")
        values = [parse_set([f"v={v}"])["v"] for v in raw.split(",")]
        if len({repr(v) for v in values}) < len(values):
            raise ConfigError("--grid", item, "each value once (a repeated value repeats runs)")
        grid[key.strip()] = values
    return grid


def read_sweep_file(
    path: str | Path,
) -> tuple[dict[str, list[Any]], dict[str, Any], int | None, int | None]:
    """Read a ``--file`` sweep: ``(grid, fixed keys, seeds, sweep_seed)``.

    The file has an optional top-level ``seeds`` and ``sweep_seed`` (integers), a
    ``[grid]`` table whose leaves are non-empty lists (every combination runs) and a
    ``[set]`` table of keys fixed for every run; both tables take dotted keys or nested
    tables, as ``--config`` does::

        seeds = 10
        [grid]
        exchange.rate = [0.05, 0.1]
        exchange.protocol = ["pgta", "none"]
        [set]
        run.steps = 20000
    """
    try:
        doc = load_toml(path)
    except ConfigError as exc:
        raise ConfigError("--file", exc.value, exc.allowed) from None
    unknown = sorted(set(doc) - {"seeds", "sweep_seed", "grid", "set"})
    if unknown:
        raise ConfigError(
            unknown[0], doc[unknown[0]], "not a sweep file key (seeds, sweep_seed, [grid], [set])"
        )
    for name in ("grid", "set"):
        if not isinstance(doc.get(name, {}), dict):
            raise ConfigError(name, doc[name], f"a table ([{name}]) of configuration keys")
    grid = dotted(doc.get("grid", {}))
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise ConfigError(f"grid.{k}", v, "a non-empty list of values")
    counts: list[int | None] = []
    for name, lo in (("seeds", 1), ("sweep_seed", 0)):
        v = doc.get(name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
            raise ConfigError(name, v, f"an integer >= {lo}")
        counts.append(v)
    return grid, dotted(doc.get("set", {})), counts[0], counts[1]


def sweep_main(argv: Sequence[str]) -> int:
    from embodied.scenario import get_scenario

    p = Parser(
        prog="embodied sweep",
        description="run every combination of --grid values with --seeds replicates, one "
        "run folder each, then aggregate them (as embodied report does)",
    )
    p.add_argument("scenario", help="a scenario name (embodied list)")
    p.add_argument(
        "--seeds", type=int, help="replicates per condition (default: the file's seeds, else 5)"
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="values of one key (repeatable; all combinations are run)",
    )
    p.add_argument(
        "--file",
        metavar="SWEEP.toml",
        type=path_arg,
        help="TOML sweep file: [grid] of lists (dotted keys or nested tables), optional "
        "[set] of fixed keys, seeds, sweep_seed (see README)",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="a key fixed for every run"
    )
    p.add_argument("--steps", type=int, help="run.steps of every run (default: the scenario's)")
    p.add_argument("--robots", type=int, help="robots.count of every run (default: the scenario's)")
    p.add_argument("--sweep-seed", type=int, help="root of the runs' seeds (default 0)")
    p.add_argument("--out", type=path_arg, required=True, help="sweep folder")
    p.add_argument("--workers", type=int, help="local worker processes (default: cores)")
    p.add_argument(
        "--batch",
        type=int,
        default=1,
        metavar="K",
        help="run each condition's replicates K at a time as one world (one process per "
        "batch; K divides --seeds; default 1; see README)",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local worker processes, or a Ray cluster (pip install 'embodied[ray]'; "
        "default local)",
    )
    p.add_argument(
        "--address", help="with --backend ray: the cluster's address (default: start a local Ray)"
    )
    p.add_argument("--force", action="store_true", help="replace a different sweep in --out")
    p.add_argument(
        "--quiet", action="store_true", help="print nothing but errors and plots not written"
    )
    a = p.parse_args(list(argv))
    try:
        if a.seeds is not None and a.seeds < 1:
            raise ConfigError("--seeds", a.seeds, "an integer >= 1")
        if a.workers is not None and a.workers < 1:
            raise ConfigError("--workers", a.workers, "an integer >= 1")
        if a.batch < 1:
            raise ConfigError("--batch", a.batch, "an integer >= 1")
        if a.sweep_seed is not None and a.sweep_seed < 0:
            raise ConfigError("--sweep-seed", a.sweep_seed, "an integer >= 0")
        if a.steps is not None and a.steps < 1:
            raise ConfigError("--steps", a.steps, "an integer >= 1 (steps of every run)")
        if a.address is not None and a.backend != "ray":
            raise ConfigError("--address", a.address, "used with --backend ray only")
        if a.batch > 1 and a.backend != "local":
            raise ConfigError("--batch", a.batch, "1 with --backend ray (batches run locally)")
        sc = get_scenario(a.scenario)
        grid = _parse_grid(a.grid)
        fixed = parse_set(a.set)
        for opt, key in (("steps", "run.steps"), ("robots", "robots.count")):
            if getattr(a, opt) is not None:
                refuse_second_value(fixed, key, opt, getattr(a, opt))
        seeds, sweep_seed = 5, 0
        if a.file:  # the command line's --grid, --set, --seeds and --sweep-seed win
            file_grid, file_fixed, file_seeds, file_seed = read_sweep_file(a.file)
            grid = {**file_grid, **grid}
            fixed = {**file_fixed, **fixed}
            seeds = file_seeds if file_seeds is not None else seeds
            sweep_seed = file_seed if file_seed is not None else sweep_seed
        seeds = a.seeds if a.seeds is not None else seeds
        sweep_seed = a.sweep_seed if a.sweep_seed is not None else sweep_seed
        if a.steps is not None:
            fixed["run.steps"] = a.steps
        if a.robots is not None:
            fixed["robots.count"] = a.robots
        plan = make_plan(sc.name, grid, seeds, sweep_seed, fixed, batch=a.batch)
        if not a.quiet:
            keys = [*dotted(fixed), *grid]
            lines = (
                w for c in plan["conditions"] for w in sc.warnings(sc.config({**fixed, **c}), keys)
            )
            for line in dict.fromkeys(lines):
                print(f"warning: {line}", file=sys.stderr)
        summary = run_sweep(
            plan,
            a.out,
            workers=a.workers,
            backend=a.backend,
            address=a.address,
            force=a.force,
            quiet=a.quiet,
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not a.quiet:
        _print_summary(summary, a.out)
    else:  # files the user may count on that were not written
        for line in (summary.get("plot_note"), _unplotted(summary)):
            if line:
                print(line, file=sys.stderr)
    if "interrupted" in summary:
        print(
            f"sweep stopped by {summary['interrupted']}: {summary['completed']} of "
            f"{summary['runs']} runs completed; the same command resumes it",
            file=sys.stderr,
        )
        return 128 + signal.Signals[summary["interrupted"]].value
    return 0 if summary["failed"] == 0 else 1


def _print_summary(summary: dict[str, Any], out: Path) -> None:
    print(f"{summary['completed']}/{summary['runs']} runs completed, {summary['failed']} failed")
    for s in summary["summary"]:
        params = {k[6:]: v for k, v in s.items() if k.startswith("param:")}
        if not s["completed"]:
            print(f"  condition {s['condition']} {_label(params)}: no run completed yet")
            continue
        m = s.get("final:mean_performance", math.nan)
        lo, hi = (
            s.get("final:mean_performance:ci_low", math.nan),
            s.get("final:mean_performance:ci_high", math.nan),
        )
        n = s["completed"]
        spread = f"[{lo:.3f}, {hi:.3f}] over {n} runs" if n > 1 else "(one run: no interval)"
        print(
            f"  condition {s['condition']} {_label(params)}: final mean performance "
            f"{m:.3f} {spread}"
        )
    print(f"results: {out / 'results.csv'}, summary: {out / 'summary.csv'}")
    if summary.get("plot_note"):
        print(summary["plot_note"])
    elif summary.get("plots"):
        print("plots: " + ", ".join(str(out / p) for p in summary["plots"]))
    if line := _unplotted(summary):
        print(line)


def _unplotted(summary: dict[str, Any]) -> str | None:
    """The line naming the measures left unplotted (:func:`_plots`), if any."""
    if not summary.get("unplotted"):
        return None
    return (
        "not plotted, undefined in every run so far (docs/scenarios.md says when each "
        "measure is defined): " + ", ".join(summary["unplotted"])
    )


def report_main(argv: Sequence[str]) -> int:
    p = Parser(prog="embodied report", description=report.__doc__)
    p.add_argument("folder", metavar="FOLDER", type=path_arg, help="a sweep folder")
    p.add_argument(
        "--metric",
        action="append",
        help="a metrics.csv column to plot (repeatable; default: mean_performance and up "
        "to three of the scenario's external measures)",
    )
    a = p.parse_args(list(argv))
    try:
        summary = report(a.folder, a.metric)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _print_summary(summary, a.folder)
    return 0
