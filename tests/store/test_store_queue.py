"""Store and queue semantics, on SQLite and on PostgreSQL (same tests, parametrised backend)."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import func, select, text

from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.engine import SchemaMismatch, open_store
from lmee_hpc.store.models import CurvePoint, Job, JobRun, Result, Run
from lmee_hpc.store.records import curve_rows, result_row

import standin

pytestmark = pytest.mark.serial  # subprocesses and databases: not under mpirun


def make_job(n=3, name="q", steps=3, max_attempts=3):
    ks = [round(1.5 + 0.4 * i / max(n, 1), 6) for i in range(n)]
    job, _ = job_from_data({"name": name, "geometry": {"family": "linear", "n": 2},
                            "loading": {"lambda_max": 1.2, "steps": steps},
                            "max_attempts": max_attempts, "sweep": {"grid": {"k": ks}}})
    return job, job.expand()


def count(store, model):
    with store.read() as s:
        return s.scalar(select(func.count()).select_from(model))


def state_of(store, run_id):
    with store.read() as s:
        return s.get(Run, run_id)


def finish(store, c):
    from lmee_hpc.spec.job import RunSpec

    res = standin.run_scene(RunSpec.model_validate_json(c.scene), _Comm())
    return queue.complete(store, c, result_row(res, None), curve_rows(res))


class _Comm:
    rank, size = 0, 1


def test_submit_is_idempotent(store):
    job, plans = make_job(4)
    r1 = queue.submit(store, job, plans)
    assert (r1.n_runs, r1.n_new, r1.job_existed) == (4, 4, False)
    r2 = queue.submit(store, job, plans)
    assert (r2.n_new, r2.job_existed) == (0, True)
    assert count(store, Run) == 4 and count(store, Job) == 1


def test_overlapping_job_links_existing_runs(store):
    job, plans = make_job(4)
    queue.submit(store, job, plans)
    other, oplans = job_from_data({"name": "other", "geometry": {"family": "linear", "n": 2},
                                   "loading": {"lambda_max": 1.2, "steps": 3},
                                   "sweep": {"grid": {"k": [plans[0].params["k"], 1.95]}}})[0], None
    oplans = other.expand()
    rep = queue.submit(store, other, oplans)
    assert (rep.n_runs, rep.n_new) == (2, 1)
    assert count(store, Run) == 5 and count(store, JobRun) == 6


def test_submit_is_one_transaction(store, monkeypatch):
    job, plans = make_job(3)
    real = queue.insert

    def exploding_insert(model):
        if model is JobRun:
            raise RuntimeError("simulated crash during submit")
        return real(model)

    monkeypatch.setattr(queue, "insert", exploding_insert)
    with pytest.raises(RuntimeError):
        queue.submit(store, job, plans)
    assert count(store, Job) == 0 and count(store, Run) == 0


def test_claims_are_distinct_and_fifo(store):
    job, plans = make_job(3)
    queue.submit(store, job, plans)
    got = [queue.claim(store, f"w{i}", 30) for i in range(4)]
    assert [c.run_id for c in got[:3]] == [p.run_id for p in plans]
    assert got[3] is None
    assert all(c.attempt == 1 for c in got[:3])


def test_complete_stores_scalars_and_curve(store):
    job, plans = make_job(1)
    queue.submit(store, job, plans)
    c = queue.claim(store, "w", 30)
    assert finish(store, c)
    run = state_of(store, c.run_id)
    assert run.state == "DONE" and run.attempts == 1
    assert count(store, Result) == 1 and count(store, CurvePoint) == 4
    with store.read() as s:
        r = s.get(Result, c.run_id)
        assert r.gamma == float("inf") and r.dofs == 170 and r.timings["mesh"] == 0.002


def test_expired_lease_requeues_and_stale_worker_cannot_store(store):
    job, plans = make_job(1)
    queue.submit(store, job, plans)
    a = queue.claim(store, "a", 0.2)
    time.sleep(0.3)
    b = queue.claim(store, "b", 30)  # reaps a's lease first
    assert b is not None and b.run_id == a.run_id and b.attempt == 2
    assert not queue.heartbeat(store, a)
    assert not finish(store, a)          # stale attempt: nothing stored
    assert finish(store, b)
    assert count(store, Result) == 1
    assert state_of(store, a.run_id).attempts == 2


def test_attempt_limit_fails_with_last_reason(store):
    job, plans = make_job(1, max_attempts=2)
    queue.submit(store, job, plans)
    for _ in range(2):
        assert queue.claim(store, "dying-worker", 0.1) is not None
        time.sleep(0.15)
    assert queue.claim(store, "w", 30) is None
    run = state_of(store, plans[0].run_id)
    assert run.state == "FAILED" and run.failure_class == "LEASE_EXPIRED"
    assert "dying-worker" in run.failure_message and "attempt limit 2" in run.failure_message


def test_heartbeat_extends_lease(store):
    job, plans = make_job(1)
    queue.submit(store, job, plans)
    c = queue.claim(store, "w", 0.5)
    for _ in range(4):
        time.sleep(0.2)
        assert queue.heartbeat(store, c, (1, 3, 1.1))
    assert queue.claim(store, "x", 30) is None
    assert state_of(store, c.run_id).progress_step == 1


def test_fail_classified_is_final_unexpected_is_retried(store):
    job, plans = make_job(2)
    queue.submit(store, job, plans)
    a, b = queue.claim(store, "w", 30), queue.claim(store, "w", 30)
    assert queue.fail(store, a, "NEWTON_DIVERGED", "at λ = 1.1") == "FAILED"
    assert queue.fail(store, b, "INTERNAL", "boom", retry=True) == "QUEUED"
    assert state_of(store, a.run_id).failure_class == "NEWTON_DIVERGED"
    assert "boom" in state_of(store, b.run_id).failure_message


def test_release_does_not_count_the_attempt(store):
    job, plans = make_job(1)
    queue.submit(store, job, plans)
    c = queue.claim(store, "w", 30)
    assert queue.release(store, c, "SIGTERM")
    run = state_of(store, c.run_id)
    assert run.state == "QUEUED" and run.attempts == 0


def test_cancel_and_retry_on_jobs_and_runs(store):
    job, plans = make_job(3)
    queue.submit(store, job, plans)
    running = queue.claim(store, "w", 30)
    assert queue.cancel(store, runs=[plans[2].run_id[:10]]) == 1
    assert queue.cancel(store, jobs=["q"]) == 2          # the queued one and the running one
    assert not queue.heartbeat(store, running)           # the worker learns at its next beat
    assert not finish(store, running)
    assert queue.retry(store, runs=[plans[0].run_id]) == 1
    assert queue.retry(store, jobs=[job.job_id()[:8]]) == 2
    with store.read() as s:
        assert set(s.scalars(select(Run.state))) == {"QUEUED"}
    with pytest.raises(queue.NotFound):
        queue.cancel(store, jobs=["nope"])


def test_job_counts_and_finished(store):
    job, plans = make_job(2)
    queue.submit(store, job, plans)
    c = queue.claim(store, "w", 30)
    finish(store, c)
    (row,) = queue.job_counts(store)
    assert (row["DONE"], row["QUEUED"], row["total"]) == (1, 1, 2)
    assert not queue.job_finished(store, [job.job_id()])


def test_foreign_tables_refused(db_url, tmp_path):
    from sqlalchemy import create_engine

    from lmee_hpc.store.engine import resolve_url
    eng = create_engine(resolve_url(db_url))
    with eng.begin() as c:  # what a pre-versioning lmee wrote: runs but no version table
        c.execute(text("CREATE TABLE runs (run_id VARCHAR(64) PRIMARY KEY, state VARCHAR(16))"))
    eng.dispose()
    with pytest.raises(SchemaMismatch, match="no lmee schema version"):
        open_store(db_url, tmp_path)


def test_sqlite_pragmas(tmp_path):
    st = open_store(f"sqlite:///{tmp_path / 'p.db'}", tmp_path)
    with st.engine.connect() as c:
        assert c.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert c.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert c.exec_driver_sql("PRAGMA busy_timeout").scalar() >= 1000
    st.dispose()


def test_mask_url():
    from lmee_hpc.store.engine import mask_text, mask_url
    url = "postgresql+psycopg://alice:s3cr3t@db.example:5432/lmee"
    assert "s3cr3t" not in mask_url(url) and "***" in mask_url(url)
    assert "s3cr3t" not in mask_text(f"failed for {url} with s3cr3t", url)
