"""submit → worker → query → report through the real ``lmee`` console script and the real
solver pipeline, on tiny scenes (linear chain, k = 1.7, n = 2, λ_max = 1.2, 2 steps, h = 0.6).

Skipped while ``lmee_hpc.pipeline`` does not import.
"""

from __future__ import annotations

import importlib
import json
import shutil

import pytest
import yaml

from svc import LMEE, env, lmee

pytestmark = pytest.mark.serial  # subprocesses and databases: not under mpirun


def _pipeline_error() -> str | None:
    try:
        mod = importlib.import_module("lmee_hpc.pipeline")
    except Exception as exc:  # noqa: BLE001 - any import failure means "not there yet"
        return f"lmee_hpc.pipeline does not import yet ({type(exc).__name__}: {exc})"
    if not hasattr(mod, "run_scene"):
        return "lmee_hpc.pipeline has no run_scene yet"
    return None


_why = _pipeline_error()
needs_pipeline = pytest.mark.skipif(_why is not None, reason=_why or "")

TINY = {"name": "tiny", "geometry": {"family": "linear", "k": 1.7, "n": 2},
        "loading": {"lambda_max": 1.2, "steps": 2}, "mesh": {"h": 0.6}}


def _spec(folder, **change):
    doc = json.loads(json.dumps(TINY))
    doc.update(change)
    p = folder / f"{doc['name']}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


@needs_pipeline
def test_submit_worker_query_report(tmp_path):
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    spec = _spec(tmp_path)
    r = lmee("submit", spec, "--db", url, cwd=tmp_path)
    assert r.returncode == 0 and "1 new runs" in r.stdout, r.stderr
    r = lmee("worker", "--db", url, "--idle-exit", "--lease", "30", cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = json.loads(lmee("query", "--db", url, "--format", "json", cwd=tmp_path).stdout)
    assert len(rows) == 1
    row = rows[0]
    assert row["state"] == "DONE", row
    assert row["params"]["k"] == 1.7 and row["lambda_max"] == pytest.approx(1.2)
    assert row["omega0"] > 0 and row["dofs"] > 0 and row["wall_time_s"] > 0
    assert 0 < row["dR_at_lambda_max"] < 1.0
    pts = json.loads(lmee("query", "--db", url, "--curves", "--format", "json",
                          cwd=tmp_path).stdout)
    assert [p["lambda"] for p in pts] == pytest.approx([1.0, 1.1, 1.2])
    assert pts[0]["dR"] == pytest.approx(0.0, abs=1e-12)
    assert (tmp_path / "results" / "logs" / f"{row['run_id']}.log").exists()
    assert row["arrays_path"] and (tmp_path / "results" / "arrays").is_dir()
    out = tmp_path / "report"
    for kind in ("curves", "gamma"):
        r = lmee("report", kind, "--db", url, "--out", out, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    assert list(out.glob("curves-tiny-*.png")) and list(out.glob("curves-tiny-*.csv"))
    assert (out / "gamma.png").exists() and (out / "gamma.csv").exists()


@needs_pipeline
def test_run_command_prints_results(tmp_path):
    spec = _spec(tmp_path, name="tiny-run")
    r = lmee("run", spec, "--db", f"sqlite:///{tmp_path / 'lmee.db'}", cwd=tmp_path,
             timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "DONE" in r.stdout and "tiny-run" in r.stdout


@needs_pipeline
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not installed")
def test_mpi_worker_two_ranks_per_run(tmp_path):
    import subprocess

    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    spec = _spec(tmp_path, name="tiny-mpi")
    assert lmee("submit", spec, "--db", url, cwd=tmp_path).returncode == 0
    r = subprocess.run(["mpirun", "-n", "2", "--oversubscribe", str(LMEE), "worker", "--db", url,
                        "--idle-exit", "--ranks-per-run", "2", "--lease", "30"],
                       cwd=tmp_path, env=env(OMPI_ALLOW_RUN_AS_ROOT=1,
                                             OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = json.loads(lmee("query", "--db", url, "--format", "json", cwd=tmp_path).stdout)
    assert rows[0]["state"] == "DONE" and rows[0]["ranks"] == 2
