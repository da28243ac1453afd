"""Study back-fill (lmee_hpc.store.studies): every level of a convergence study gets the study's
Richardson estimate when its last level is stored, on SQLite and PostgreSQL, with racing workers.

Hand computation for the default manufactured sequence f(h) = 0.3 + 0.05·h² (standin_levels) at
h = 0.3, 0.15, 0.075 (mesh.h = 0.3, ratio 2, 3 levels):

    f = 0.3045, 0.301125, 0.30028125
    f2 − f1 = 0.00084375, f3 − f2 = 0.003375  →  p = ln(0.003375/0.00084375)/ln 2 = 2
    f∞ = f1 + (f1 − f2)/(2² − 1) = 0.30028125 − 0.00028125 = 0.3
    errors |f_i − f∞| = 0.0045, 0.001125, 0.00028125 (levels 0, 1, 2)
"""

from __future__ import annotations

import threading
import time

import pytest
from sqlalchemy import select

from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue, studies
from lmee_hpc.store.models import Result
from lmee_hpc.store.query import curve_rows, query_rows
from lmee_hpc.store.records import curve_rows as crows, result_row
from lmee_hpc.worker import run_worker

import standin_levels
from svc import spawn_worker

pytestmark = pytest.mark.serial

H = [0.3, 0.15, 0.075]
EXPECTED = [0.0045, 0.001125, 0.00028125]


def _job(name="st", levels=3, lam=1.2, grid=None, **extra):
    doc = {"name": name, "geometry": {"family": "linear", "n": 2},
           "loading": {"lambda_max": lam, "steps": 2}, "mesh": {"h": 0.3},
           "convergence": {"levels": levels, "ratio": 2.0}, **extra}
    if grid:
        doc["sweep"] = {"grid": grid}
    job, _ = job_from_data(doc)
    return job


def _submit(store, **kw):
    job = _job(**kw)
    queue.submit(store, job, job.expand())
    return job


def _estimates(store, job_name):
    """{level: (error_estimate, error_method, error_detail)} of a job's DONE runs."""
    rows = query_rows(store, jobs=[job_name])
    with store.read() as s:
        recs = {r.run_id: r.record for r in s.execute(select(Result.run_id, Result.record))}
    return {r["params"]["level"]: (r["error_estimate"], r["error_method"],
                                   recs.get(r["run_id"], {}).get("error_detail"))
            for r in rows if r["state"] == "DONE"}


def _work(store, max_runs=None):
    return run_worker(store=store, pipeline=standin_levels.run_scene, idle_exit=True,
                      max_runs=max_runs, lease_s=5, rich=False, poll_s=0.05,
                      install_signals=False)


def test_three_level_study_backfilled_with_hand_computed_estimate(store):
    _submit(store)
    _work(store, max_runs=2)
    est = _estimates(store, "st")
    assert sorted(est) == [0, 1]
    assert all(e[0] is None and e[1] == "none" for e in est.values())  # study not complete
    _work(store)
    est = _estimates(store, "st")
    for level in range(3):
        value, method, detail = est[level]
        assert method == "richardson"
        assert value == pytest.approx(EXPECTED[level], rel=1e-9)
        assert detail["quantity"] == "dR_at_lambda_max"
        assert detail["order"] == pytest.approx(2.0, rel=1e-9)
        assert detail["limit"] == pytest.approx(0.3, rel=1e-12)
        assert detail["h"] == pytest.approx(H) and detail["study"]["level"] == level
    # idempotent: deriving the estimates again changes nothing
    assert studies.backfill_jobs(store, [_job().job_id()]) == 1
    assert _estimates(store, "st") == est
    # shown by query (--where on the method) and carried by the curve points
    rows = query_rows(store, where="error_method == 'richardson' and error_estimate < 0.002")
    assert sorted(r["params"]["level"] for r in rows) == [1, 2]
    pts = curve_rows(store, jobs=["st"])
    assert {p["error_method"] for p in pts} == {"richardson"}


def test_omega0_is_the_quantity_at_lambda_one(store):
    _submit(store, lam=1.0)
    _work(store)
    est = _estimates(store, "st")
    om = [standin_levels.OMEGA_INF * (1 + standin_levels.C * h * h) for h in H]
    for level in range(3):
        assert est[level][1] == "richardson"
        assert est[level][2]["quantity"] == "omega0"
        assert est[level][0] == pytest.approx(om[level] - standin_levels.OMEGA_INF, rel=1e-8)


@pytest.mark.parametrize("kind,code,words", [("wiggle", "non-monotone", "change sign"),
                                             ("steep", "order-out-of-range", "p = 8")])
def test_refused_study(store, monkeypatch, kind, code, words):
    monkeypatch.setenv("LMEE_STANDIN_LEVELS", kind)
    _submit(store)
    _work(store)
    est = _estimates(store, "st")
    assert len(est) == 3
    for value, method, detail in est.values():
        assert value is None
        assert method == f"richardson-refused: {code}"
        assert words in detail["reason"] and detail["values"] and detail["errors"] == [None] * 3


def test_two_level_study_uses_the_formal_order(store):
    _submit(store, levels=2)
    _work(store)
    est = _estimates(store, "st")
    # f(0.3) = 0.3045, f(0.15) = 0.301125: f∞ = f1 + (f1 − f2)/3 = 0.3 exactly (p = 2 is right)
    assert est[0][1] == est[1][1] == "two_level(p=2)"
    assert est[0][0] == pytest.approx(0.0045) and est[1][0] == pytest.approx(0.001125)


def test_racing_completions_write_the_study_once(store, monkeypatch):
    """The last two levels are stored at the same moment by two threads; each transaction
    stays open for a while after deciding, so without the row locks (PostgreSQL) both would
    see the other level still RUNNING (not yet committed) and skip the study."""
    job = _submit(store)
    claims = [queue.claim(store, f"w{i}", 30) for i in range(3)]
    assert all(claims)
    by_id = {p.run_id: p for p in job.expand()}
    results = {c.run_id: standin_levels.run_scene(by_id[c.run_id].scene, _Comm()) for c in claims}

    def store_one(c):
        r = results[c.run_id]
        return queue.complete(store, c, result_row(r, None), crows(r))

    assert store_one(claims[0])
    written = []
    real_backfill = studies.backfill

    def slow_backfill(session, sts):
        n = real_backfill(session, sts)
        written.append(n)
        time.sleep(0.5)  # hold the transaction open: the other one must not decide meanwhile
        return n

    monkeypatch.setattr(studies, "backfill", slow_backfill)
    start = threading.Barrier(2)
    out = []

    def go(c):
        start.wait()
        out.append(store_one(c))

    threads = [threading.Thread(target=go, args=(c,)) for c in claims[1:]]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert out == [True, True]
    assert sorted(written) == [0, 1]  # exactly one of the two wrote the study
    est = _estimates(store, "st")
    assert [est[i][1] for i in range(3)] == ["richardson"] * 3
    assert [est[i][0] for i in range(3)] == pytest.approx(EXPECTED, rel=1e-9)


def test_two_worker_processes(store, db_url, tmp_path):
    """Two `lmee worker` processes share a 2-point × 3-level study; every level gets its
    estimate however the completions interleave."""
    _submit(store, grid={"k": [1.5, 1.7]})
    env = {"LMEE_STANDIN_SLEEP": "0.05"}
    procs = [spawn_worker(db_url, tmp_path / "results", "--idle-exit", "--lease", "10",
                          "--pipeline", "standin_levels:run_scene", **env) for _ in range(2)]
    try:
        for p in procs:
            p.wait(120)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert [p.returncode for p in procs] == [0, 0], [p.stderr.read()[-2000:] for p in procs]
    rows = query_rows(store, jobs=["st"])
    assert len(rows) == 6 and {r["state"] for r in rows} == {"DONE"}
    for r in rows:
        assert r["error_method"] == "richardson"
        assert r["error_estimate"] == pytest.approx(EXPECTED[r["params"]["level"]], rel=1e-9)


def test_shared_runs_keep_the_larger_study(store):
    """Job B (4 levels) reuses the 3 runs of job A (3 levels, same h0 and ratio): the shared
    runs end with B's estimate, whichever study is derived last."""
    job_a = _submit(store, name="a")
    _work(store)
    assert {e[2]["study"]["job_id"] for e in _estimates(store, "a").values()} == {job_a.job_id()}
    job_b = _submit(store, name="b", levels=4)
    _work(store)
    est_b = _estimates(store, "b")
    assert sorted(est_b) == [0, 1, 2, 3]
    assert {e[2]["study"]["job_id"] for e in est_b.values()} == {job_b.job_id()}
    assert {e[1] for e in est_b.values()} == {"least_squares"}  # four levels: the fit
    studies.backfill_jobs(store, [job_a.job_id()])  # A is outranked on the shared runs
    assert _estimates(store, "b") == est_b


def test_submit_reusing_done_levels_backfills(store):
    """A study whose levels were all solved by an earlier job (a plain sweep over mesh.h, the
    same scenes) gets its estimates at submit: no completion would trigger them."""
    plain, _ = job_from_data({"name": "plain", "geometry": {"family": "linear", "n": 2},
                              "loading": {"lambda_max": 1.2, "steps": 2},
                              "sweep": {"grid": {"mesh.h": H}}})
    queue.submit(store, plain, plain.expand())
    _work(store)
    assert {r["error_method"] for r in query_rows(store, jobs=["plain"])} == {"none"}
    rep = queue.submit(store, _job(), _job().expand())
    assert rep.n_new == 0
    est = _estimates(store, "st")
    assert [est[i][1] for i in range(3)] == ["richardson"] * 3
    assert [est[i][0] for i in range(3)] == pytest.approx(EXPECTED, rel=1e-9)


class _Comm:
    rank, size = 0, 1
