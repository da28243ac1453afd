"""Worker processes against one database: no run lost or repeated, SIGKILL and SIGTERM.

The workers are real ``lmee worker`` processes with the stand-in pipeline (``--pipeline``).
"""

from __future__ import annotations

import collections
import signal
import time

from sqlalchemy import func, select

import pytest

from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import open_store, queue
from lmee_hpc.store.models import Result, Run

from svc import spawn_worker, wait_for

pytestmark = pytest.mark.serial  # subprocesses and databases: not under mpirun


def _submit(url, tmp_path, n, steps=2, name="many"):
    ks = [round(1.0 + 0.9 * i / n, 8) for i in range(n)]
    job, _ = job_from_data({"name": name, "geometry": {"family": "linear", "n": 2},
                            "loading": {"lambda_max": 1.2, "steps": steps},
                            "sweep": {"grid": {"k": ks}}})
    st = open_store(url, tmp_path / "results")
    queue.submit(st, job, job.expand())
    return st


def _run(st, run_id=None):
    with st.read() as s:
        if run_id is None:
            return s.scalars(select(Run)).first()
        return s.get(Run, run_id)


def test_four_workers_hundred_runs_each_exactly_once(db_url, tmp_path):
    st = _submit(db_url, tmp_path, 100)
    mark = tmp_path / "mark"
    mark.mkdir()
    procs = [spawn_worker(db_url, tmp_path / "results", "--idle-exit", "--lease", "5",
                          "--poll", "0.05", LMEE_STANDIN_MARK=mark) for _ in range(4)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err[-2000:]
    calls = collections.Counter(line.split()[0] for line in (mark / "calls.txt").read_text()
                                .splitlines())
    assert len(calls) == 100 and set(calls.values()) == {1}
    pids = {line.split()[1] for line in (mark / "calls.txt").read_text().splitlines()}
    assert len(pids) >= 2  # the work was actually shared
    with st.read() as s:
        assert s.scalar(select(func.count()).select_from(Result)) == 100
        assert set(s.execute(select(Run.state, Run.attempts)).all()) == {("DONE", 1)}
    st.dispose()


def test_sigkill_costs_one_attempt_and_another_worker_finishes(db_url, tmp_path):
    st = _submit(db_url, tmp_path, 1, steps=4, name="kill")
    mark = tmp_path / "mark"
    mark.mkdir()
    a = spawn_worker(db_url, tmp_path / "results", "--lease", "1", "--max-runs", "1",
                     LMEE_STANDIN_SLEEP=0.5, LMEE_STANDIN_MARK=mark)
    wait_for(lambda: _run(st).state == "RUNNING" and (mark / "calls.txt").exists(), 30)
    a.send_signal(signal.SIGKILL)
    a.wait(timeout=10)
    assert _run(st).state == "RUNNING"  # nobody released it
    b = spawn_worker(db_url, tmp_path / "results", "--lease", "1", "--idle-exit", "--poll",
                     "0.1", LMEE_STANDIN_SLEEP=0.05, LMEE_STANDIN_MARK=mark)
    out, err = b.communicate(timeout=60)
    assert b.returncode == 0, err[-2000:]
    run = _run(st)
    assert run.state == "DONE" and run.attempts == 2
    with st.read() as s:
        assert s.scalar(select(func.count()).select_from(Result)) == 1
    assert len((mark / "calls.txt").read_text().splitlines()) == 2
    st.dispose()


def test_sigterm_releases_the_run_at_once(db_url, tmp_path):
    st = _submit(db_url, tmp_path, 1, steps=20, name="term")
    w = spawn_worker(db_url, tmp_path / "results", "--lease", "30", LMEE_STANDIN_SLEEP=1.0)
    wait_for(lambda: _run(st).state == "RUNNING", 30)
    time.sleep(0.3)
    t0 = time.time()
    w.send_signal(signal.SIGTERM)
    w.wait(timeout=25)
    # "At once" means well inside the 30 s lease, which a worker that only stopped heartbeating
    # would make the next claimant wait for; the bound is not a timing of the shutdown (a loaded
    # 2-core machine took 3.1 s for it, with Python's and the database driver's teardown).
    assert time.time() - t0 < 15.0
    assert w.returncode == 143
    run = _run(st)
    assert run.state == "QUEUED" and run.attempts == 0  # lease of 30 s not waited for
    assert "SIGTERM" in run.failure_message
    assert queue.claim(st, "next", 5) is not None      # claimable right away
    st.dispose()


def test_classified_failure_and_unexpected_error(db_url, tmp_path):
    st = open_store(db_url, tmp_path / "results")
    for steps, name in ((7, "diverges"), (9, "crashes")):
        job, _ = job_from_data({"name": name, "geometry": {"family": "linear"},
                                "loading": {"steps": steps}, "max_attempts": 2})
        queue.submit(st, job, job.expand())
    w = spawn_worker(db_url, tmp_path / "results", "--idle-exit", "--poll", "0.05")
    out, err = w.communicate(timeout=60)
    assert w.returncode == 0, err[-2000:]
    with st.read() as s:
        rows = {r.loading_steps if hasattr(r, "loading_steps") else r.scene.count('"steps":7'):
                (r.state, r.failure_class, r.attempts) for r in s.scalars(select(Run))}
    assert (("FAILED", "NEWTON_DIVERGED", 1) in rows.values()
            and ("FAILED", "INTERNAL", 2) in rows.values()), rows
    st.dispose()
