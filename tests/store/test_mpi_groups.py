"""``mpirun -n 2 lmee worker``: groups of K ranks, rank 0 claims and stores (stand-in pipeline)."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from svc import LMEE, env, lmee, write_job

pytestmark = [pytest.mark.serial,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not installed")]

MPI_ENV = dict(OMPI_ALLOW_RUN_AS_ROOT=1, OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1, OMPI_MCA_rmaps_base_oversubscribe=1)


@pytest.mark.parametrize("k,runs", [(1, 4), (2, 2)])
def test_groups_split_the_world(tmp_path, k, runs):
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    spec = write_job(tmp_path, name=f"g{k}", grid={"k": [1.5 + 0.05 * i for i in range(runs)]})
    assert lmee("submit", spec, "--db", url).returncode == 0
    r = subprocess.run(["mpirun", "-n", "2", "--oversubscribe", str(LMEE), "worker", "--db", url,
                        "--idle-exit", "--poll", "0.1", "--ranks-per-run", str(k),
                        "--pipeline", "standin:run_scene"],
                       env=env(**MPI_ENV), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = json.loads(lmee("query", "--db", url, "--format", "json").stdout)
    assert len(rows) == runs and {x["state"] for x in rows} == {"DONE"}
    assert {x["ranks"] for x in rows} == {k}            # the pipeline saw the group size
    assert {x["attempts"] for x in rows} == {1}


def test_ranks_per_run_must_divide(tmp_path):
    r = subprocess.run(["mpirun", "-n", "2", "--oversubscribe", str(LMEE), "worker", "--db",
                        f"sqlite:///{tmp_path / 'x.db'}", "--ranks-per-run", "3",
                        "--pipeline", "standin:run_scene"],
                       env=env(**MPI_ENV), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "does not divide" in r.stderr
