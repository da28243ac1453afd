"""``lmee slurm submit``: the rendered sbatch scripts, --dry-run, the SQLite warning, the Slurm
job id recorded from a fake ``sbatch`` on PATH, the Slurm part of ``lmee status``, the templates as
package data. (No real Slurm here: the fake prints an id; tests/slurm uses a real one.)"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lmee_hpc.cli import get_app
from lmee_hpc.cli.slurm import render, script_values

from svc import write_job

pytestmark = pytest.mark.serial

DATA = Path(__file__).resolve().parent / "data"
JOB_ID = "0123456789abcdef" * 4
FIXED = dict(job_name="sweep", job_ids=[JOB_ID], db_url="postgresql+psycopg://lmee:pw@dbhost/lmee",
             results=Path("/scratch/lmee-results"), workdir=Path("/home/u/lmee"),
             lmee="/home/u/lmee/.venv/bin/lmee", time_limit="02:00:00", partition="compute",
             account="proj42")


def invoke(*args, env=None):
    return CliRunner().invoke(get_app(), [str(a) for a in args], env=env)


@pytest.mark.parametrize("kind,extra,ref", [
    ("array", dict(workers=4, ranks_per_run=2), "slurm_array_ref.sbatch"),
    ("mpi", dict(nodes=2, ntasks_per_node=8, ranks_per_run=4), "slurm_mpi_ref.sbatch"),
])
def test_script_matches_reference(kind, extra, ref):
    text = render(kind, script_values(kind=kind, **FIXED, **extra))
    if os.environ.get("LMEE_REGEN_SLURM_REF"):
        (DATA / ref).write_text(text, encoding="utf-8")
    assert text == (DATA / ref).read_text(encoding="utf-8")
    assert "pw@" not in text and "lmee@dbhost" in text  # the password never reaches the script


def test_dry_run_prints_script_warns_and_touches_nothing(tmp_path, monkeypatch):
    spec = write_job(tmp_path, name="dry", grid={"k": [1.5, 1.6]})
    fake = tmp_path / "bin"
    fake.mkdir()
    marker = tmp_path / "sbatch-called"
    (fake / "sbatch").write_text(f"#!/bin/sh\ntouch {marker}\necho 1\n")
    (fake / "sbatch").chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake}{os.pathsep}{os.environ['PATH']}")
    db = tmp_path / "lmee.db"
    r = invoke("slurm", "submit", spec, "--workers", 3, "--dry-run", "--db", f"sqlite:///{db}")
    assert r.exit_code == 0, r.output
    assert "#SBATCH --array=0-2" in r.output
    assert "srun --ntasks=1" in r.output and "--idle-exit" in r.output
    assert "SQLite" in r.output and "PostgreSQL" in r.output  # the warning (stderr, mixed in)
    assert not marker.exists() and not db.exists()  # no sbatch call, no database written


def test_fake_sbatch_records_job_id(tmp_path, monkeypatch):
    spec = write_job(tmp_path, name="fake", grid={"k": [1.5, 1.6]})
    fake = tmp_path / "bin"
    fake.mkdir()
    args_file = tmp_path / "sbatch-args"
    (fake / "sbatch").write_text(f'#!/bin/sh\necho "$@" > {args_file}\necho "4242;cluster1"\n')
    (fake / "sbatch").chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.chdir(tmp_path)
    results = tmp_path / "results"
    r = invoke("slurm", "submit", spec, "--nodes", 1, "--ntasks-per-node", 4, "--ranks-per-run", 2,
               "--db", f"sqlite:///{tmp_path / 'lmee.db'}", "--results", results)
    assert r.exit_code == 0, r.output
    assert "submitted Slurm job 4242" in r.output
    assert args_file.read_text().startswith("--parsable ")
    rec = json.loads((results / "slurm" / "fake" / "slurm_jobs.json").read_text())
    assert [e["slurm_job_id"] for e in rec] == ["4242"]
    assert rec[0]["cluster"] == "cluster1" and rec[0]["kind"] == "mpi"
    script = Path(rec[0]["script"])
    assert script.exists() and "--ranks-per-run 2" in script.read_text()
    # A second submission by job name appends to the record.
    r = invoke("slurm", "submit", "fake", "--db", f"sqlite:///{tmp_path / 'lmee.db'}",
               "--results", results)
    assert r.exit_code == 0, r.output
    rec = json.loads((results / "slurm" / "fake" / "slurm_jobs.json").read_text())
    assert len(rec) == 2 and rec[1]["job_ids"] == rec[0]["job_ids"]


def test_no_sbatch_on_path(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    spec = write_job(tmp_path, name="nos")
    r = invoke("slurm", "submit", spec, "--db", f"sqlite:///{tmp_path / 'lmee.db'}")
    assert r.exit_code == 127
    assert "sbatch is not on PATH" in r.output


def test_ranks_must_divide(tmp_path):
    spec = write_job(tmp_path, name="div")
    r = invoke("slurm", "submit", spec, "--nodes", 1, "--ntasks-per-node", 3,
               "--ranks-per-run", 2, "--dry-run", "--db", f"sqlite:///{tmp_path / 'x.db'}")
    assert r.exit_code == 2
    assert "does not divide" in r.output


def test_status_shows_recorded_slurm_jobs_with_or_without_squeue(tmp_path, monkeypatch):
    spec = write_job(tmp_path, name="st", grid={"k": [1.5, 1.6]})
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "sbatch").write_text('#!/bin/sh\necho 5150\n')
    (fake / "sbatch").chmod(0o755)
    monkeypatch.setenv("PATH", str(fake))  # sbatch only: no squeue, no sacct
    monkeypatch.chdir(tmp_path)
    db, results = f"sqlite:///{tmp_path / 'lmee.db'}", tmp_path / "results"
    assert invoke("slurm", "submit", spec, "--workers", 2, "--db", db,
                  "--results", results).exit_code == 0
    r = invoke("status", "--db", db, "--results", results)
    assert r.exit_code == 0, r.output
    line = next(x for x in r.output.splitlines() if x.startswith("5150"))
    assert line.split()[1:3] == ["st", "array"] and line.split()[-1] == "-"
    # With squeue: the states of the array tasks.
    (fake / "squeue").write_text('#!/bin/sh\nprintf "5151|5150|5150_0|RUNNING\\n'
                                 '5150|5150|5150_1|PENDING\\n"\n')
    (fake / "squeue").chmod(0o755)
    r = invoke("status", "--db", db, "--results", results, "--format", "json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)["slurm"]
    assert [x["slurm_job"] for x in rows] == ["5150"]
    assert rows[0]["state"] == "RUNNING 5150_0, PENDING 5150_1"


def test_templates_are_package_data_of_a_normal_install(tmp_path):
    """A wheel (not an editable install) carries the templates, and scripts/slurm/ only links
    to them: one copy of each."""
    import shutil
    import subprocess
    import sys
    import zipfile

    repo = Path(__file__).resolve().parents[2]
    for kind in ("array", "mpi"):
        link = repo / "scripts" / "slurm" / f"{kind}.sbatch.tmpl"
        assert link.is_symlink()
        assert link.resolve() == repo / "lmee_hpc" / "cli" / "templates" / f"{kind}.sbatch.tmpl"
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(repo / name, src / name)
    shutil.copytree(repo / "lmee_hpc", src / "lmee_hpc",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                           "--no-build-isolation", "-w", str(tmp_path / "dist"), str(src)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheel = next((tmp_path / "dist").glob("lmee_hpc-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        for kind in ("array", "mpi"):
            name = f"lmee_hpc/cli/templates/{kind}.sbatch.tmpl"
            assert z.read(name).decode() == (repo / "scripts" / "slurm" /
                                             f"{kind}.sbatch.tmpl").read_text()
