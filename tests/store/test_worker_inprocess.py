"""The worker loop in-process: progress display, per-run logs, cancel of a running run."""

from __future__ import annotations

import threading
import time

import pytest
from sqlalchemy import select

from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.models import Run
from lmee_hpc.worker import run_worker

import standin

pytestmark = pytest.mark.serial


def _submit(store, steps=3, n=2, name="ip"):
    job, _ = job_from_data({"name": name, "geometry": {"family": "linear", "n": 2},
                            "loading": {"lambda_max": 1.2, "steps": steps},
                            "sweep": {"grid": {"k": [1.5 + 0.1 * i for i in range(n)]}}})
    queue.submit(store, job, job.expand())
    return job


@pytest.mark.parametrize("rich", [True, False])
def test_worker_runs_and_logs(store, rich):
    _submit(store)
    s = run_worker(store=store, pipeline=standin.run_scene, idle_exit=True, lease_s=5,
                   rich=rich, poll_s=0.05, install_signals=False)
    assert (s.done, s.reason) == (2, "idle")
    for rid in s.run_ids:
        text = (store.results_root / "logs" / f"{rid}.log").read_text()
        assert f"== run {rid} attempt 1" in text and "step 3/3" in text
    with store.read() as ses:
        assert {r.log_path is not None for r in ses.scalars(select(Run))} == {True}


def test_max_runs(store):
    _submit(store, n=3)
    s = run_worker(store=store, pipeline=standin.run_scene, max_runs=2, lease_s=5, rich=False,
                   install_signals=False)
    assert (s.done, s.reason) == (2, "max-runs")


def test_cancel_stops_a_running_run(store, monkeypatch):
    monkeypatch.setenv("LMEE_STANDIN_SLEEP", "0.2")
    job = _submit(store, steps=60, n=1)  # 60 steps of 0.2 s: the run alone would take 12 s

    def cancel_soon():
        time.sleep(0.8)
        queue.cancel(store, jobs=[job.name])

    threading.Thread(target=cancel_soon, daemon=True).start()
    t0 = time.time()
    s = run_worker(store=store, pipeline=standin.run_scene, idle_exit=True, lease_s=0.6,
                   rich=False, poll_s=0.05, install_signals=False)
    # Stopped after the cancel at 0.8 s, not at the run's end (12 s); the margin is for a loaded
    # machine (3.05 s measured under two test suites), not a timing of the cancel.
    assert time.time() - t0 < 8.0
    assert (s.done, s.lost) == (0, 1)
    with store.read() as ses:
        (run,) = ses.scalars(select(Run))
        assert run.state == "CANCELLED"
