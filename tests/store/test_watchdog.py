"""The worker's watchdog: a run whose budget has run out inside a call that does not return.

The pipeline checks ``solver.timeout_s`` between load-step attempts; a call into gmsh, MUMPS or
PETSc that never returns never gets back to that check, and the lease stays alive (the heartbeat
thread runs while ctypes-called C code has released the interpreter lock). The heartbeat thread
then fails the attempt with TIMEOUT, final, and ends the process. Here the blocked call is a
C ``sleep`` through ``ctypes.CDLL`` (which releases the lock, as gmsh's calls do) and ending
the process is recorded instead of done.
"""

from __future__ import annotations

import ctypes
import threading
import time

import pytest
from sqlalchemy import select

from lmee_hpc import worker
from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.models import FAILED, Run

pytestmark = pytest.mark.serial


def _claimed(store, timeout_s):
    job, _ = job_from_data({"name": "hang", "geometry": {"family": "linear", "n": 2},
                            "solver": {"timeout_s": timeout_s}})
    queue.submit(store, job, job.expand())
    c = queue.claim(store, "test", 0.6)
    assert c is not None
    return c


def test_a_call_that_does_not_return_is_stopped_after_its_budget(store, monkeypatch):
    monkeypatch.setattr(worker, "WATCHDOG_GRACE_S", 0.2)
    c = _claimed(store, timeout_s=0.3)
    exits = []
    ended = threading.Event()

    def exit_process(code):
        exits.append(code)
        ended.set()

    live = worker._Live()
    live.in_pipeline = True
    hb = worker._Heartbeat(store, c, live, exit_process=exit_process)
    hb.start()
    t0 = time.monotonic()
    ctypes.CDLL(None).sleep(2)  # the "hung" call, with the interpreter lock released
    assert ended.wait(10)
    hb.stop()
    assert exits == [worker._Heartbeat.WATCHDOG_EXIT]
    assert time.monotonic() - t0 < 10
    with store.read() as s:
        run = s.scalars(select(Run).where(Run.run_id == c.run_id)).one()
    assert run.state == FAILED and run.failure_class == "TIMEOUT"
    assert "solver.timeout_s = 0.3 s" in run.failure_message
    assert "did not return" in run.failure_message


def test_a_run_within_its_budget_is_left_alone(store):
    c = _claimed(store, timeout_s=3600.0)
    exits = []
    hb = worker._Heartbeat(store, c, worker._Live(), exit_process=exits.append)
    hb.start()
    time.sleep(0.5)
    hb.stop()
    assert exits == []
    with store.read() as s:
        assert s.scalar(select(Run.state).where(Run.run_id == c.run_id)) == "RUNNING"


def test_the_budget_is_read_from_the_claimed_scene(store):
    c = _claimed(store, timeout_s=123.0)
    assert worker._budget(c) == 123.0
    job, _ = job_from_data({"name": "nolimit", "geometry": {"family": "linear", "n": 2},
                            "solver": {"timeout_s": None}})
    queue.submit(store, job, job.expand())
    c2 = queue.claim(store, "test", 0.6)
    assert worker._budget(c2) is None
