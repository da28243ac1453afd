"""Helpers of the Slurm tests: submit through the real ``lmee slurm submit``, watch Slurm and the
database."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

from svc import LMEE, env, wait_for

HERE = Path(__file__).resolve().parent


class Cluster:
    """Submit lmee jobs to the test Slurm through the real ``lmee slurm submit`` and watch them.

    Every Slurm job it submits is cancelled at teardown.
    """

    def __init__(self, slurm: dict[str, str], tmp_path: Path):
        self.slurm = slurm
        self.tmp = tmp_path
        self.db = f"sqlite:///{tmp_path / 'lmee.db'}"
        self.results = tmp_path / "results"
        self.mark = tmp_path / "mark"
        self.mark.mkdir()
        self.submitted: list[str] = []
        # One compiled-forms cache for the whole session (the template puts it in results/cache).
        cache = Path(slurm["LMEE_TEST_SLURM_DIR"]) / "fenics-cache"
        cache.mkdir(exist_ok=True)
        self.results.mkdir()
        (self.results / "cache").symlink_to(cache)

    def env(self, **extra) -> dict[str, str]:
        """What the submitting shell exports; sbatch passes it on to the job."""
        e = env(**self.slurm, LMEE_STANDIN_MARK=self.mark, **extra)
        e["PYTHONPATH"] = os.pathsep.join([str(HERE), e["PYTHONPATH"]])
        return e

    def lmee(self, *args, timeout: float = 120, **extra) -> subprocess.CompletedProcess:
        """The real console script against this test's database, in the test's folder."""
        return subprocess.run([str(LMEE), *map(str, args), "--db", self.db], cwd=self.tmp,
                              env=self.env(**extra), capture_output=True, text=True,
                              timeout=timeout)

    def submit(self, ref, *args, pipeline: str | None = "standin:run_scene", **extra) -> str:
        """``lmee slurm submit REF ARGS`` (stand-in pipeline unless ``pipeline`` is None);
        returns the Slurm job id."""
        if pipeline:
            extra["LMEE_PIPELINE"] = pipeline
        r = self.lmee("slurm", "submit", ref, "--results", self.results, *args, **extra)
        assert r.returncode == 0, r.stdout + r.stderr
        rec = json.loads(next((self.results / "slurm").glob("*/slurm_jobs.json")).read_text())
        jid = rec[-1]["slurm_job_id"]
        self.submitted.append(jid)
        return jid

    def cmd(self, *args, check=True) -> str:
        r = subprocess.run([*map(str, args)], capture_output=True, text=True, timeout=60,
                           env=dict(os.environ, **self.slurm))
        if check:
            assert r.returncode == 0, f"{args}: {r.stderr}"
        return r.stdout

    def tasks(self, slurm_id: str, labels: bool = False) -> dict[str, str]:
        """{raw job id: state (or label, 1234_5)} of a job and all its array tasks (squeue)."""
        out = self.cmd("squeue", "-h", "-t", "all", "-j", slurm_id, "-o", "%A|%i|%T", check=False)
        return {line.split("|")[0]: line.split("|")[1 if labels else 2] for line in out.split()}

    def scancel(self, slurm_id: str, raw_id: str, *options: str) -> None:
        """scancel one task of a job, by its label: ``scancel <raw id>`` of an array task is
        refused by slurmctld 22.05 ("invalid JobId")."""
        self.cmd("scancel", *options, self.tasks(slurm_id, labels=True)[raw_id])

    def wait_ended(self, slurm_id: str, n_tasks: int, timeout: float = 120) -> dict[str, str]:
        """Wait until all ``n_tasks`` tasks of the job have ended; their states."""
        ended = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY"}

        def done():
            t = self.tasks(slurm_id)
            return t if len(t) == n_tasks and set(t.values()) <= ended else None
        return wait_for(done, timeout, 0.3)

    def cancel_all(self) -> None:
        if self.submitted:
            self.cmd("scancel", *self.submitted, check=False)


def runs(url: str):
    """All runs of the database, detached from their session."""
    from sqlalchemy import select

    from lmee_hpc.store import open_store
    from lmee_hpc.store.models import Run

    st = open_store(url, create=False)
    try:
        with st.read() as s:
            rows = list(s.scalars(select(Run).order_by(Run.seq)))
            s.expunge_all()
        return rows
    finally:
        st.dispose()


def wait_runs(url: str, pred, timeout: float = 120.0):
    """Poll the runs until ``pred(runs)`` holds; the runs."""
    end = time.time() + timeout
    while True:
        rs = runs(url) if Path(url.split(":///", 1)[1]).exists() else []
        if rs and pred(rs):
            return rs
        if time.time() > end:
            raise AssertionError(f"runs not as expected in {timeout} s: "
                                 f"{[(r.state, r.attempts, r.slurm_job) for r in rs]}")
        time.sleep(0.2)

