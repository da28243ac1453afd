"""The worker loop: claim a run, solve it with the pipeline on a group of MPI ranks, store it.

Under ``mpirun -n N lmee worker --ranks-per-run K`` the world communicator is split into N/K groups
of K consecutive ranks. In each group, rank 0 claims a run and broadcasts it; every rank of the
group calls ``pipeline(scene, group_comm, progress)`` (collective over the group); rank 0 stores
the result (SQL rows, then the HDF5 file) and keeps the lease alive from a heartbeat thread.

Signals: SIGTERM (Slurm pre-emption) and SIGINT stop the worker; a run in progress is released
back to the queue at once without counting the attempt. SIGKILL cannot be caught: the run's lease
expires and another worker takes it, with its attempt count raised.

Under Slurm (``SLURM_JOB_ID`` set) the claim records the worker's Slurm job id; once that job has
ended (cancelled, timed out, node failure) an idle worker or ``lmee status`` requeues the run
without waiting for the lease (:func:`lmee_hpc.slurm.reconcile`). An SQLite URL there draws a
warning: SQLite on a network file system is unsafe with many writers.
"""

from __future__ import annotations

import importlib
import logging
import os
import signal
import socket
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from . import slurm
from .store import keeper, queue
from .store.arrays import arrays_path, write_arrays
from .store.engine import Store, open_store
from .store.records import curve_rows, result_row
from .store.xdmf import write_xdmf

log = logging.getLogger("lmee_hpc.worker")

Pipeline = Callable[..., Any]

#: Exit code of a worker stopped by SIGTERM/SIGINT (128 + SIGTERM).
EXIT_TERMINATED = 143


class Terminated(BaseException):
    """Raised inside the pipeline by the SIGTERM/SIGINT handler (a BaseException, so the
    pipeline's own ``except Exception`` cannot swallow it)."""


def load_pipeline(ref: str | None = None) -> Pipeline:
    """The pipeline callable: ``module:function``, or by default ``lmee_hpc.pipeline.run_scene``
    (imported here, so PETSc/DOLFINx load only in workers)."""
    if ref is None:
        from .pipeline import run_scene  # noqa: PLC0415 - heavy, imported on demand
        return run_scene
    mod, _, fn = ref.partition(":")
    if not mod or not fn:
        raise ValueError(f"--pipeline {ref!r}: expected module:function")
    return getattr(importlib.import_module(mod), fn)


class _SerialComm:
    """Stand-in for a one-rank mpi4py communicator when mpi4py is missing."""

    rank, size = 0, 1

    def bcast(self, obj, root=0):
        return obj

    def gather(self, obj, root=0):
        return [obj]

    def Split(self, color=0, key=0):  # noqa: N802 - mpi4py's name
        return self

    def Barrier(self):  # noqa: N802
        pass

    def Free(self):  # noqa: N802
        pass


def world_comm():
    """``MPI.COMM_WORLD`` (mpi4py imported here, never by the CLI's read-only commands)."""
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover - mpi4py is part of the required stack
        return _SerialComm()
    return MPI.COMM_WORLD


@dataclass
class WorkerSummary:
    """What a worker did before it stopped."""

    done: int = 0
    failed: int = 0
    requeued: int = 0
    lost: int = 0
    released: int = 0
    reason: str = ""
    run_ids: list[str] = field(default_factory=list)


@dataclass
class _Live:
    """State shared between the main thread, the heartbeat thread and the signal handler."""

    progress: tuple[int, int, float] | None = None
    lost: threading.Event = field(default_factory=threading.Event)
    stop_requested: bool = False
    in_pipeline: bool = False


#: The watchdog's grace beyond a run's ``solver.timeout_s``, s: the pipeline checks its budget
#: between load-step attempts, so only a call that does not return gets this far
WATCHDOG_GRACE_S = 300.0


def _budget(claim: queue.Claim) -> float | None:
    """Wall-time budget of a claimed run: its ``solver.timeout_s`` (None: no limit)."""
    import json

    from .spec.scene import SolverOptions

    default = SolverOptions.model_fields["timeout_s"].default
    try:
        solver = json.loads(claim.scene).get("solver") or {}
    except (TypeError, ValueError):
        return default
    return solver.get("timeout_s", default)


class _Heartbeat(threading.Thread):
    """Renews the lease every lease/3 s; sets ``live.lost`` when the attempt is no longer ours.

    Beside it runs a lease keeper process (:mod:`lmee_hpc.store.keeper`), which renews the
    lease while a long call into MUMPS, PETSc or DOLFINx holds the interpreter lock and this
    thread cannot run.

    It is also the run's watchdog. The pipeline stops itself with TIMEOUT when its budget
    (``solver.timeout_s``) runs out between two load-step attempts, but a call that does not
    return (an OpenCASCADE boolean of 35 rims in gmsh was seen still running after 17
    minutes and 6.5 GB; gmsh releases the interpreter lock, so the lease stayed alive) never
    gets back to that check. ``WATCHDOG_GRACE_S`` after the budget, this thread fails the
    attempt with TIMEOUT (final: the same call would hang again) and ends the worker process
    with ``WATCHDOG_EXIT``, the only way to leave a call in C. The other runs stay in the
    queue for other workers; under mpirun the launcher ends the other ranks.
    """

    #: exit status of a worker ended by the watchdog
    WATCHDOG_EXIT = 75

    def __init__(self, store: Store, claim: queue.Claim, live: _Live,
                 exit_process: Callable[[int], None] = os._exit):
        super().__init__(daemon=True, name=f"heartbeat-{claim.run_id[:8]}")
        self.store, self.claim, self.live = store, claim, live
        self.halt = threading.Event()
        self.interval = max(0.05, claim.lease_s / 3.0)
        self.keeper = None
        budget = _budget(claim)
        self.deadline = (None if budget is None
                         else time.monotonic() + budget + WATCHDOG_GRACE_S)
        self.budget = budget
        self.exit_process = exit_process

    def start(self) -> None:
        super().start()
        self.keeper = keeper.start(self.store, self.claim.run_id, self.claim.token,
                                   self.claim.lease_s)

    def run(self) -> None:
        first = True
        while not self.halt.wait(0 if first else self.interval):
            try:
                ok = queue.heartbeat(self.store, self.claim, self.live.progress)
            except Exception as exc:  # a database hiccup: try again at the next beat
                log.warning("heartbeat of %s failed: %s", self.claim.run_id[:12], exc)
                first = False
                continue
            first = False
            if not ok and not self.halt.is_set():
                log.warning("run %s: lease lost or run cancelled; stopping it",
                            self.claim.run_id[:12])
                self.live.lost.set()
                return
            if self.deadline is not None and time.monotonic() > self.deadline \
                    and not self.halt.is_set():
                self._expire()
                return

    def _expire(self) -> None:
        """Fail the attempt with TIMEOUT and end the process (see the class docstring)."""
        message = (f"wall-time budget solver.timeout_s = {self.budget:g} s exhausted inside "
                   "a call that did not return (meshing, a factorisation or a solve; at "
                   f"{self._where()}): the worker was stopped; raise solver.timeout_s, or make "
                   "the scene smaller or coarser")
        log.error("run %s: %s", self.claim.run_id[:12], message)
        try:
            queue.fail(self.store, self.claim, "TIMEOUT", message, retry=False)
        finally:
            keeper.stop(self.keeper)
            self.exit_process(self.WATCHDOG_EXIT)

    def _where(self) -> str:
        p = self.live.progress
        return "the start of the run" if p is None or p[0] == 0 else \
            f"step {p[0] + 1}/{p[1]}, after λ = {p[2]:.6g}"

    def stop(self) -> None:
        self.halt.set()
        self.join(timeout=10)
        keeper.stop(self.keeper)
        self.keeper = None


class _Display:
    """Rich progress bars on a terminal, plain log lines otherwise."""

    def __init__(self, rich: bool):
        self.rich = rich
        self.progress = None
        self.task = None
        self.t0 = time.time()
        if rich:
            from rich.progress import (BarColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)
            self.progress = Progress(TextColumn("{task.fields[run]}"),
                                     TextColumn("{task.fields[family]:<11}"), BarColumn(),
                                     TextColumn("step {task.fields[step]}"),
                                     TextColumn("λ={task.fields[lam]:.3f}"), TimeElapsedColumn(),
                                     TimeRemainingColumn(), transient=False)
            self.progress.start()

    def start(self, claim: queue.Claim) -> None:
        self.t0 = time.time()
        if self.progress is not None:
            self.task = self.progress.add_task("run", total=None, run=claim.run_id[:12],
                                               family=claim.family, lam=1.0, step="-")
        else:
            log.info("run %s %s attempt %d: started %s", claim.run_id[:12], claim.family,
                     claim.attempt, _params_text(claim.params))

    def step(self, claim: queue.Claim, step: int, n: int, lam: float) -> None:
        elapsed = time.time() - self.t0
        eta = elapsed / step * (n - step) if step > 0 else float("nan")
        if self.progress is not None and self.task is not None:
            self.progress.update(self.task, completed=step, total=n, lam=lam,
                                 step=f"{step}/{n}")
        # Always in the run's log file; on the console only without progress bars.
        log.info("run %s %s step %d/%d λ=%.4f elapsed %.1fs eta %.1fs", claim.run_id[:12],
                 claim.family, step, n, lam, elapsed, eta,
                 extra={"console": self.progress is None})

    def end(self, claim: queue.Claim, outcome: str) -> None:
        elapsed = time.time() - self.t0
        if self.progress is not None and self.task is not None:
            self.progress.update(self.task, family=f"{claim.family} {outcome}")
            self.progress.stop_task(self.task)
        log.info("run %s %s: %s after %.1fs", claim.run_id[:12], claim.family, outcome, elapsed)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def _params_text(params: dict[str, Any]) -> str:
    return " ".join(f"{k}={v}" for k, v in params.items())


def _run_log(root: Path, run_id: str) -> Path:
    p = root / "logs" / f"{run_id}.log"
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _execute(pipeline: Pipeline, claim: queue.Claim, group, progress) -> tuple[Any, tuple]:
    """Run the pipeline on every rank of ``group``. Returns (result or None, outcome)."""
    from .errors import LmeeError
    from .spec.job import RunSpec

    try:
        scene = RunSpec.model_validate_json(claim.scene)
    except Exception as exc:
        return None, ("fail", "SPEC_INVALID", f"stored scene no longer validates: {exc}", False)
    try:
        result = pipeline(scene, group, progress=progress)
        return result, ("ok", None, None, False)
    except Terminated:
        raise
    except LmeeError as exc:
        return None, ("fail", exc.failure_class, exc.message, False)
    except Exception as exc:
        log.error("run %s: unexpected error\n%s", claim.run_id[:12], traceback.format_exc())
        return None, ("fail", "INTERNAL", f"{type(exc).__name__}: {exc}", True)


def run_worker(url: str | None = None, results_root: str | Path | None = None, *,
               pipeline: Pipeline | None = None, max_runs: int | None = None,
               idle_exit: bool = False, lease_s: float = 60.0, ranks_per_run: int = 1,
               job_ids: Iterable[str] | None = None, poll_s: float = 2.0,
               rich: bool | None = None, comm=None, store: Store | None = None,
               install_signals: bool = True, slurm_sweep_s: float | None = None
               ) -> WorkerSummary:
    """Claim and execute runs until told to stop.

    Collective over ``comm`` (default ``MPI.COMM_WORLD``): every rank must call it.

    Args:
        url: database URL (default ``$LMEE_DB`` or ``sqlite:///lmee.db``).
        results_root: folder for HDF5 files and run logs.
        pipeline: ``f(scene, comm, progress=None) -> RunResult``; default
            ``lmee_hpc.pipeline.run_scene``.
        max_runs: stop after this many runs per group (None: no limit).
        idle_exit: stop once no run (of ``job_ids``) is queued or running anywhere.
        lease_s: lease length, s; renewed every lease_s/3 s.
        ranks_per_run: ranks per group (must divide the world size).
        job_ids: only take runs of these jobs.
        poll_s: wait between claims when the queue is empty, s.
        rich: Rich progress bars (default: when stderr is a terminal and one group).
        comm: the communicator to split (default the world).
        store: an open store to use instead of ``url``.
        install_signals: handle SIGTERM/SIGINT (main thread only).
        slurm_sweep_s: where ``squeue`` exists, an idle worker asks Slurm at most this often
            whether the Slurm jobs holding running runs have ended, and requeues their runs
            (:func:`lmee_hpc.slurm.reconcile`); default lease_s/4 within 5–60 s; 0: never.

    Returns:
        A summary; ``reason`` is 'max-runs', 'idle', 'terminated' or 'pipeline-missing'.
    """
    comm = comm if comm is not None else world_comm()
    if ranks_per_run < 1 or comm.size % ranks_per_run:
        raise ValueError(f"--ranks-per-run {ranks_per_run} must divide the number of ranks "
                         f"({comm.size})")
    color = comm.rank // ranks_per_run
    group = comm.Split(color, comm.rank) if comm.size > 1 else comm
    groot = group.rank == 0
    job_ids = list(job_ids) if job_ids is not None else None
    n_groups = comm.size // ranks_per_run
    in_slurm = slurm.current_job()  # (SLURM_JOB_ID, label) or None
    worker_id = f"{socket.gethostname()}:{os.getpid()}" + (f"/g{color}" if n_groups > 1 else "") \
        + (f" slurm {in_slurm[1]}" if in_slurm else "")
    slurm_job = in_slurm[0] if in_slurm else None

    if pipeline is None:
        pipeline = load_pipeline()
    own_store = store is None and groot
    if groot and store is None:
        store = open_store(url, results_root)
    if in_slurm and comm.rank == 0 and store.dialect == "sqlite":
        log.warning("worker under Slurm: " + slurm.SQLITE_WARNING.format(url=store.masked_url()))
    if slurm_sweep_s is None:
        slurm_sweep_s = min(60.0, max(5.0, lease_s / 4))
    next_sweep = time.time() if groot and slurm_sweep_s > 0 and slurm.available() else None
    if rich is None:
        rich = sys.stderr.isatty() and n_groups == 1
    display = _Display(rich) if groot else None
    live = _Live()
    summary = WorkerSummary()

    def on_signal(signum, _frame):
        live.stop_requested = True
        log.warning("worker %s: %s received, stopping", worker_id, signal.Signals(signum).name)
        if live.in_pipeline:
            raise Terminated(signal.Signals(signum).name)

    old = {}
    if install_signals and threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGINT):
            old[sig] = signal.signal(sig, on_signal)

    # network runs look up their stored link law (solver.link_law) in this worker's database
    env_db = os.environ.get("LMEE_DB")
    if groot:
        os.environ["LMEE_DB"] = store.url
    try:
        runs = 0
        while True:
            msg: Any = None
            if groot:
                if live.stop_requested:
                    msg = "stop:terminated"
                elif max_runs is not None and runs >= max_runs:
                    msg = "stop:max-runs"
                else:
                    c = queue.claim(store, worker_id, lease_s, job_ids, slurm_job)
                    if c is None and next_sweep is not None and time.time() >= next_sweep:
                        next_sweep = time.time() + slurm_sweep_s
                        if _slurm_sweep(store, slurm_job):
                            c = queue.claim(store, worker_id, lease_s, job_ids, slurm_job)
                    if c is not None:
                        msg = c
                    elif idle_exit and queue.pending_count(store, job_ids) == 0:
                        msg = "stop:idle"
                    else:
                        msg = "idle"
            msg = group.bcast(msg, root=0) if group.size > 1 else msg
            if isinstance(msg, str):
                if msg.startswith("stop:"):
                    summary.reason = msg[5:]
                    break
                _sleep(poll_s, live)
                continue
            claim: queue.Claim = msg
            runs += 1
            _one_run(store, pipeline, claim, group, groot, display, live, summary)
            if live.stop_requested:
                summary.reason = "terminated"
                break
    finally:
        if groot:
            if env_db is None:
                os.environ.pop("LMEE_DB", None)
            else:
                os.environ["LMEE_DB"] = env_db
        for sig, h in old.items():
            signal.signal(sig, h)
        if display is not None:
            display.close()
        if own_store and store is not None:
            store.dispose()
        if group is not comm:
            group.Free()
    return summary


def _slurm_sweep(store: Store, own_job: str | None) -> int:
    """Requeue runs held by Slurm jobs that have ended (not waiting for their leases)."""
    n = slurm.reconcile(store, exclude=[own_job] if own_job else [])
    if n:
        log.warning("requeued %d run(s) whose worker's Slurm job had ended", n)
    return n


def _sleep(seconds: float, live: _Live) -> None:
    end = time.time() + seconds
    while time.time() < end and not live.stop_requested:
        time.sleep(min(0.1, end - time.time()) if end > time.time() else 0)


def _one_run(store, pipeline, claim, group, groot, display, live, summary) -> None:
    from .errors import Cancelled

    live.lost.clear()
    live.progress = None
    hb = handler = None
    root_logger = logging.getLogger()
    if groot:
        log_path = _run_log(store.results_root, claim.run_id)
        handler = logging.FileHandler(log_path, encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        handler.setLevel(logging.INFO)
        root_logger.addHandler(handler)
        if root_logger.level > logging.INFO or root_logger.level == logging.NOTSET:
            root_logger.setLevel(logging.INFO)
        log.info("== run %s attempt %d on %s (pid %d); params %s", claim.run_id, claim.attempt,
                 socket.gethostname(), os.getpid(), _params_text(claim.params))
        hb = _Heartbeat(store, claim, live)
        hb.start()
        display.start(claim)

    def progress(step: int, n_steps: int, lam: float) -> None:
        # Called after every reported step, and again with the same values from the inner
        # loops (load-step attempts, the capillary reference) only to check for cancellation.
        now = (int(step), int(n_steps), float(lam))
        if now != live.progress:
            live.progress = now
            try:
                if step > 0:  # step 0: a check before the first step, nothing to show yet
                    display.step(claim, step, n_steps, lam)
            except Exception as exc:  # a display problem must never cost a run
                log.debug("progress display failed: %s", exc)
        # Aborting is only safe when the group is this rank alone; larger groups finish the run
        # and the store discards the result.
        if live.lost.is_set() and group.size == 1:
            raise Cancelled("lease lost or run cancelled")

    outcome = None
    try:
        live.in_pipeline = True
        try:
            if live.stop_requested:
                raise Terminated("stop requested before the run started")
            result, outcome = _execute(pipeline, claim, group, progress if groot else None)
        finally:
            live.in_pipeline = False
        outcomes = group.gather(outcome, root=0) if group.size > 1 else [outcome]
        if groot:
            _store_outcome(store, claim, result, outcomes, live, display, summary)
    except Terminated:
        if groot:
            if hb is not None:
                hb.stop()
            ok = queue.release(store, claim, "released on SIGTERM/SIGINT by its worker")
            summary.released += 1 if ok else 0
            display.end(claim, "released (back in the queue)" if ok else "lost")
            log.warning("run %s released to the queue", claim.run_id[:12])
        live.stop_requested = True
    finally:
        if hb is not None:
            hb.stop()
        if handler is not None:
            root_logger.removeHandler(handler)
            handler.close()


def _store_outcome(store, claim, result, outcomes, live, display, summary) -> None:
    failures = [o for o in outcomes if o and o[0] == "fail"]
    summary.run_ids.append(claim.run_id)
    if live.lost.is_set():
        summary.lost += 1
        display.end(claim, "lease lost or cancelled; result discarded")
        return
    if failures:
        _, fclass, message, retry = failures[0]
        state = queue.fail(store, claim, fclass, message, retry=retry)
        if state == "QUEUED":
            summary.requeued += 1
        elif state is None:
            summary.lost += 1
        else:
            summary.failed += 1
        display.end(claim, f"{fclass}: {message}" + (" (requeued)" if state == "QUEUED" else ""))
        log.info("run %s failed: %s: %s", claim.run_id[:12], fclass, message)
        return
    try:
        root = Path(claim.output_dir) if claim.output_dir else store.results_root / "arrays"
        h5 = str(write_arrays(arrays_path(root, claim.run_id), claim.run_id, result))
        if result.fields:  # outputs.fields: the XDMF views of them, beside the HDF5 file
            write_xdmf(Path(h5), claim.run_id)
        ok = queue.complete(store, claim, result_row(result, h5), curve_rows(result))
    except Exception as exc:
        log.error("run %s: storing the result failed\n%s", claim.run_id[:12],
                  traceback.format_exc())
        queue.fail(store, claim, "INTERNAL", f"storing the result failed: {exc}", retry=True)
        summary.requeued += 1
        display.end(claim, "store failed (requeued)")
        return
    if ok:
        summary.done += 1
        display.end(claim, "done")
    else:
        summary.lost += 1
        display.end(claim, "lease lost; result discarded")
