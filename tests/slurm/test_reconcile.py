"""Slurm job states and the requeue of runs whose worker's Slurm job has ended, with fake
``squeue``/``sacct`` scripts on PATH (no Slurm needed); the worker's Slurm identity and its
SQLite warning."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from sqlalchemy import select

from lmee_hpc import slurm
from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.models import Run
from lmee_hpc.worker import run_worker

import standin
from svc import spawn_worker

pytestmark = pytest.mark.serial


def fake_slurm(folder: Path, monkeypatch, squeue: str = "", sacct: str = "",
               completion: str = "", only_path: bool = False) -> Path:
    """squeue/sacct that print fixed lines (sacct -X: ``sacct``; --completion: ``completion``;
    empty output exits 1, as Slurm does for unknown ids) and log their arguments to calls.log."""
    bin_ = folder / "fakebin"
    bin_.mkdir(exist_ok=True)
    log = folder / "calls.log"
    for name, body in (("squeue", squeue), ("sacct", None)):
        if name == "sacct":
            script = (f'#!/bin/sh\necho "sacct $*" >> {log}\n'
                      f'case "$*" in *--completion*) out="{completion}";; *) out="{sacct}";; esac\n'
                      '[ -n "$out" ] || exit 1\nprintf "%b\\n" "$out"\n')
        else:
            script = (f'#!/bin/sh\necho "squeue $*" >> {log}\nout="{body}"\n'
                      '[ -n "$out" ] || exit 1\nprintf "%b\\n" "$out"\n')
        (bin_ / name).write_text(script)
        (bin_ / name).chmod(0o755)
    path = str(bin_) if only_path else f"{bin_}{os.pathsep}{os.environ['PATH']}"
    monkeypatch.setenv("PATH", path)
    return log


def _submit(store, n=1, steps=2, name="rc", max_attempts=3):
    job, _ = job_from_data({"name": name, "geometry": {"family": "linear", "n": 2},
                            "loading": {"lambda_max": 1.2, "steps": steps},
                            "max_attempts": max_attempts,
                            "sweep": {"grid": {"k": [1.5 + 0.1 * i for i in range(n)]}}})
    queue.submit(store, job, job.expand())
    return job


def _run(store, run_id):
    with store.read() as s:
        return s.get(Run, run_id)


def test_current_job_from_the_environment():
    assert slurm.current_job({}) is None
    assert slurm.current_job({"SLURM_JOB_ID": "77"}) == ("77", "77")
    assert slurm.current_job({"SLURM_JOB_ID": "78", "SLURM_ARRAY_JOB_ID": "70",
                              "SLURM_ARRAY_TASK_ID": "3"}) == ("78", "70_3")


def test_job_states_squeue_then_sacct_then_completion_log(tmp_path, monkeypatch):
    log = fake_slurm(tmp_path, monkeypatch,
                     squeue="71|70|70_1|RUNNING\\n70|70|70_[2-3]|PENDING",
                     completion="80|80|CANCELLED by 0")
    st = slurm.job_states(["70", "80", "99"])
    assert [j.label for j in st["70"]] == ["70_1", "70_[2-3]"]
    assert st["80"] == [slurm.SlurmJob("80", "80", "80", "CANCELLED")] and st["80"][0].ended
    assert st["99"] == []
    calls = log.read_text().splitlines()
    # One squeue for all ids; sacct only for those squeue did not know; the accounting database
    # first (here "disabled": exit 1), then the completion log.
    assert calls[0].startswith("squeue -h -t all -j 70,80,99")
    assert "-X" in calls[1] and "80,99" in calls[1] and "--completion" in calls[2]
    assert slurm.summary(st["70"]) == "RUNNING 70_1, PENDING 70_[2-3]"
    assert slurm.summary([]) == "-"
    many = [slurm.SlurmJob(str(i), "1", f"1_{i}", "COMPLETED" if i < 4 else "RUNNING")
            for i in range(6)]
    assert slurm.summary(many) == "COMPLETED ×4, RUNNING ×2"


def test_no_slurm_commands_means_no_states_and_no_calls(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # neither squeue nor sacct
    assert slurm.job_states(["5"]) == {"5": []}
    assert not slurm.available()


def test_reconcile_requeues_runs_of_ended_jobs_only(store, tmp_path, monkeypatch):
    _submit(store, n=3)
    a = queue.claim(store, "h:1 slurm 41", 300, slurm_job="41")   # its job was cancelled
    b = queue.claim(store, "h:2 slurm 42", 300, slurm_job="42")   # still completing: wait
    c = queue.claim(store, "h:3", 300)                            # not under Slurm
    log = fake_slurm(tmp_path, monkeypatch, squeue="41|41|41|CANCELLED\\n42|42|42|COMPLETING")
    assert queue.slurm_holders(store) == ["41", "42"]
    assert slurm.reconcile(store) == 1
    ra = _run(store, a.run_id)
    assert ra.state == "QUEUED" and ra.slurm_job is None and ra.worker is None
    assert "Slurm job 41" in ra.failure_message and "CANCELLED" in ra.failure_message
    assert _run(store, b.run_id).state == "RUNNING" and _run(store, c.run_id).state == "RUNNING"
    # The stale worker of 41 can no longer store anything.
    assert not queue.heartbeat(store, a)
    # Its own job is never asked about.
    log.unlink()
    assert slurm.reconcile(store, exclude=["42"]) == 0
    assert not log.exists()  # no holder left to ask about: no Slurm command at all


def test_reconcile_fails_the_run_at_the_attempt_limit(store, tmp_path, monkeypatch):
    _submit(store, max_attempts=1)
    a = queue.claim(store, "h:1", 300, slurm_job="51")
    fake_slurm(tmp_path, monkeypatch, squeue="51|51|51|NODE_FAIL")
    assert slurm.reconcile(store) == 1
    r = _run(store, a.run_id)
    assert r.state == "FAILED" and r.failure_class == "SLURM_JOB_ENDED"
    assert "NODE_FAIL" in r.failure_message and "attempt limit 1" in r.failure_message


def test_reconcile_without_squeue_does_nothing(store, tmp_path, monkeypatch):
    _submit(store)
    a = queue.claim(store, "h:1", 300, slurm_job="61")
    monkeypatch.setenv("PATH", str(tmp_path))
    assert slurm.reconcile(store) == 0
    assert _run(store, a.run_id).state == "RUNNING"


def test_idle_worker_sweep_requeues_and_finishes_a_dead_workers_run(store, tmp_path,
                                                                    monkeypatch):
    _submit(store)
    dead = queue.claim(store, "h:1 slurm 71", 300, slurm_job="71")
    fake_slurm(tmp_path, monkeypatch, squeue="71|71|71|TIMEOUT")
    monkeypatch.setenv("SLURM_JOB_ID", "72")
    s = run_worker(store=store, pipeline=standin.run_scene, idle_exit=True, lease_s=300,
                   rich=False, poll_s=0.05, install_signals=False)
    assert (s.done, s.reason) == (1, "idle")
    r = _run(store, dead.run_id)
    assert r.state == "DONE" and r.attempts == 2 and r.slurm_job == "72"
    assert r.worker.endswith(" slurm 72")


def test_worker_under_slurm_warns_once_about_sqlite(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    from lmee_hpc.store import open_store

    st = open_store(url, tmp_path / "results")
    _submit(st, n=2)
    st.dispose()
    p = spawn_worker(url, tmp_path / "results", "--idle-exit", "--poll", "0.05",
                     SLURM_JOB_ID="90", SLURM_ARRAY_JOB_ID="89", SLURM_ARRAY_TASK_ID="1")
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err[-2000:]
    assert err.count("SQLite on a network file system") == 1
    assert "PostgreSQL" in err
    st = open_store(url, tmp_path / "results")
    with st.read() as s:
        rows = s.execute(select(Run.slurm_job, Run.worker)).all()
    st.dispose()
    assert {r[0] for r in rows} == {"90"} and all(r[1].endswith(" slurm 89_1") for r in rows)
    # Outside Slurm: no warning.
    q = spawn_worker(url, tmp_path / "results", "--idle-exit", "--poll", "0.05")
    _, err = q.communicate(timeout=120)
    assert q.returncode == 0 and "SQLite on a network" not in err
