"""``lmee slurm submit`` against a real single-node Slurm (slurmctld + slurmd + munged of
``scripts/test-services.sh``; Slurm 22.05 on Debian 12, 24.11 on Debian 13).

Small jobs: the real solver on two tiny scenes, else the stand-in pipeline (``LMEE_PIPELINE``,
passed to the job through sbatch's environment). The test Slurm has KillWait=2 s and keeps
finished jobs in squeue for 5 minutes; there is no slurmdbd, so sacct reads the job completion
log (``sacct --completion``).
"""

from __future__ import annotations

import json
import time

import pytest

from svc import write_job

from slurmsvc import runs, wait_runs

pytestmark = [pytest.mark.slurm, pytest.mark.serial]

ENDED = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL"}


def _sacct_states(cluster, raw_ids) -> dict[str, str]:
    out = cluster.cmd("sacct", "--completion", "-n", "-P", "-j", ",".join(raw_ids),
                      "-o", "JobIDRaw,State")
    return {line.split("|")[0]: line.split("|")[1].split()[0] for line in out.split()}


def _slurm_log(cluster, name: str) -> str:
    return "\n".join(p.read_text() for p in sorted((cluster.results / "slurm" / name)
                                                   .glob("*.out")))


def _wait_mid_run(cluster):
    """The single run RUNNING, its pipeline started (the stand-in's mark file) a moment ago."""
    rs = wait_runs(cluster.db, lambda rs: rs[0].state == "RUNNING"
                   and (cluster.mark / "calls.txt").exists(), timeout=60)
    time.sleep(0.5)
    return rs


def test_real_job_all_runs_done_and_sacct_completed(cluster, tmp_path):
    spec = write_job(tmp_path, name="real", steps=2, grid={"k": [1.6, 1.8]},
                     geometry={"n": 2}, mesh={"h": 0.6})
    jid = cluster.submit(spec, "--workers", 2, "--time", "00:10:00", "--lease", 60,
                         pipeline=None)
    tasks = cluster.wait_ended(jid, 2, timeout=300)
    log = _slurm_log(cluster, "real")
    assert set(tasks.values()) == {"COMPLETED"}, log[-3000:]
    rs = runs(cluster.db)
    assert [r.state for r in rs] == ["DONE", "DONE"], log[-3000:]
    assert {r.slurm_job for r in rs} <= set(tasks)  # each run records the task that solved it
    assert _sacct_states(cluster, tasks) == {t: "COMPLETED" for t in tasks}
    # The worker warned once per task that SQLite is for one node only.
    assert log.count("SQLite on a network file system") == 2
    # lmee status shows the Slurm job and its state.
    r = cluster.lmee("status", "--results", cluster.results, "--format", "json")
    assert r.returncode == 0, r.stderr
    st = json.loads(r.stdout)
    assert st["jobs"][0]["DONE"] == 2
    assert [s["slurm_job"] for s in st["slurm"]] == [jid]
    assert {t["state"] for t in st["slurm"][0]["tasks"]} == {"COMPLETED"}
    r = cluster.lmee("status", "--results", cluster.results)
    assert jid in r.stdout and "COMPLETED" in r.stdout


def test_mpi_template_two_groups_in_one_allocation(cluster, tmp_path):
    spec = write_job(tmp_path, name="mpi", steps=2, grid={"k": [1.5, 1.6, 1.7, 1.8]})
    jid = cluster.submit(spec, "--nodes", 1, "--ntasks-per-node", 2, "--ranks-per-run", 1,
                         "--time", "00:05:00", "--lease", 30)
    tasks = cluster.wait_ended(jid, 1, timeout=120)
    assert tasks == {jid: "COMPLETED"}, _slurm_log(cluster, "mpi")[-3000:]
    rs = runs(cluster.db)
    assert {r.state for r in rs} == {"DONE"}
    # Two rank groups of one Slurm job shared the work.
    assert {r.slurm_job for r in rs} == {jid}
    assert {r.worker.split("/g")[1].split()[0] for r in rs} == {"0", "1"}


def test_scancel_term_releases_the_run_and_another_worker_finishes_it(cluster, tmp_path):
    spec = write_job(tmp_path, name="term", steps=8)
    jid = cluster.submit(spec, "--workers", 2, "--time", "00:05:00", "--lease", 60,
                         LMEE_STANDIN_SLEEP=0.5)
    rs = _wait_mid_run(cluster)
    holder = rs[0].slurm_job
    assert holder in cluster.tasks(jid)
    cluster.scancel(jid, holder, "--signal=TERM")
    rs = wait_runs(cluster.db, lambda rs: rs[0].state == "DONE", timeout=60)
    assert rs[0].attempts == 1  # a release does not count the attempt
    assert rs[0].slurm_job != holder  # the other array task finished it
    calls = (cluster.mark / "calls.txt").read_text().splitlines()
    assert len(calls) == 2 and len({c.split()[1] for c in calls}) == 2
    tasks = cluster.wait_ended(jid, 2)
    assert tasks[rs[0].slurm_job] == "COMPLETED"
    assert tasks[holder] in ENDED
    assert "released to the queue" in _slurm_log(cluster, "term")


def test_scancel_kill_requeues_before_the_lease_expires(cluster, tmp_path):
    """The holder cannot act on SIGTERM (stubborn pipeline, 15 s run), so Slurm's SIGKILL ends
    it with the lease still held; the idle second worker sees its Slurm job CANCELLED and
    requeues the run long before the 30 s lease would have expired."""
    spec = write_job(tmp_path, name="kill", steps=10)
    jid = cluster.submit(spec, "--workers", 2, "--time", "00:05:00", "--lease", 30,
                         pipeline="stubborn:run_scene", LMEE_STUBBORN_SLEEP=1.5,
                         LMEE_STANDIN_SLEEP=0.05)
    rs = _wait_mid_run(cluster)
    holder, lease_end = rs[0].slurm_job, rs[0].lease_expires_at
    assert len(cluster.tasks(jid)) == 2
    t_kill = time.time()
    cluster.scancel(jid, holder)
    rs = wait_runs(cluster.db, lambda rs: rs[0].slurm_job != holder, timeout=60)
    t_requeue = time.time()
    assert t_requeue < lease_end, (t_requeue - t_kill, lease_end - t_kill)
    rs = wait_runs(cluster.db, lambda rs: rs[0].state == "DONE", timeout=60)
    assert rs[0].attempts == 2  # the killed attempt counts
    tasks = cluster.wait_ended(jid, 2)
    assert tasks[holder] == "CANCELLED" and tasks[rs[0].slurm_job] == "COMPLETED"
    log = _slurm_log(cluster, "kill")
    assert "requeued 1 run(s) whose worker's Slurm job had ended" in log
    assert "released to the queue" not in log  # SIGTERM was ignored: this was the kill path


def test_scancel_kill_then_lmee_status_requeues_at_once(cluster, tmp_path):
    spec = write_job(tmp_path, name="status", steps=10)
    jid = cluster.submit(spec, "--workers", 1, "--time", "00:05:00", "--lease", 120,
                         pipeline="stubborn:run_scene", LMEE_STUBBORN_SLEEP=1.5)
    rs = _wait_mid_run(cluster)
    assert rs[0].slurm_job == jid
    lease_end = rs[0].lease_expires_at
    cluster.cmd("scancel", jid)
    cluster.wait_ended(jid, 1, timeout=30)
    r = cluster.lmee("status", "--results", cluster.results)
    assert r.returncode == 0, r.stderr
    assert "requeued 1 run(s) whose worker's Slurm job had ended" in r.stderr
    assert jid in r.stdout and "CANCELLED" in r.stdout
    rs = runs(cluster.db)
    assert rs[0].state == "QUEUED" and time.time() < lease_end
    assert f"Slurm job {jid}" in rs[0].failure_message and "CANCELLED" in rs[0].failure_message
    # Another worker, submitted by job name, finishes it.
    jid2 = cluster.submit("status", "--workers", 1, "--time", "00:05:00", "--lease", 30,
                          LMEE_STANDIN_SLEEP=0.05)
    assert cluster.wait_ended(jid2, 1) == {jid2: "COMPLETED"}
    rs = runs(cluster.db)
    assert rs[0].state == "DONE" and rs[0].attempts == 2 and rs[0].slurm_job == jid2
