"""``lmee report optimize`` and ``lmee optimize --status`` from a finished optimisation; the
read-only paths import neither DOLFINx nor Optuna."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest
import yaml

from lmee_hpc.optimize.driver import optimize
from lmee_hpc.optimize.spec import load_optimize
from lmee_hpc.report.optimize import optimize_report
from lmee_hpc.worker import run_worker

import standin_opt
from svc import lmee

pytestmark = pytest.mark.serial


@pytest.fixture
def finished(store, tmp_path):
    p = tmp_path / "opt.yaml"
    p.write_text(yaml.safe_dump({
        "name": "rep", "geometry": {"family": "sawtooth", "k": 1.6, "n": 2},
        "loading": {"lambda_max": 1.1, "steps": 1},
        "free": {"theta": {"low": 20, "high": 70}, "k": {"low": 1.4, "high": 1.9}},
        "objective": {"kind": "gauge_factor", "target": 1.05, "tolerance": 0.02},
        "budget": {"evaluations": 9}, "optimizer": {"batch": 2}}))
    sp = load_optimize(p)
    optimize(store, sp, work=lambda j: run_worker(
        store=store, pipeline=standin_opt.run_scene, idle_exit=True, poll_s=0.02,
        job_ids=[j], install_signals=False, rich=False) and True)
    return p, sp


def test_report_writes_csv_and_figures(store, finished, tmp_path):
    _, sp = finished
    files = optimize_report(store, ["rep"], tmp_path / "out")
    from lmee_hpc.optimize.history import job_id_of

    stem = f"optimize-rep-{job_id_of(sp)[4:12]}"
    names = sorted(f.name for f in files)
    assert names == [f"{stem}-objective.png", f"{stem}-path.png", f"{stem}.csv"]
    rows = list(csv.DictReader(open(tmp_path / "out" / f"{stem}.csv")))
    assert [int(r["n"]) for r in rows] == list(range(1, len(rows) + 1))
    best = [float(r["best_so_far"]) for r in rows]
    assert best == sorted(best, reverse=True)  # never increases
    q = [float(r["quantity"]) for r in rows]
    assert min(abs(x - 1.05) for x in q) == pytest.approx(best[-1])
    assert all(float(r["error"]) == pytest.approx(1e-3) for r in rows)  # 1e-4/(1.1 − 1)
    for f in files:
        if f.suffix == ".png":
            assert f.stat().st_size > 10000


def test_status_shows_the_best_point(db_url, store, finished):
    p, _ = finished
    r = lmee("optimize", p, "--status", "--db", db_url)
    assert r.returncode == 0, r.stderr
    assert "best: " in r.stdout and "G = " in r.stdout and " ± 0.001" in r.stdout
    js = lmee("optimize", p, "--status", "--db", db_url, "--format", "json")
    import json

    summary = json.loads(js.stdout)["summary"]
    assert summary["best"]["error"] == pytest.approx(1e-3) and summary["evaluations"] <= 9


def test_read_only_paths_stay_light():
    code = ("import sys, lmee_hpc.cli.optimize, lmee_hpc.report.optimize, "
            "lmee_hpc.optimize.history; "
            "print(sorted(m for m in ('dolfinx', 'petsc4py', 'optuna', 'gmsh') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "[]", out.stderr


def test_query_best_from_the_database_alone(db_url, store, finished):
    r = lmee("query", "--best", "--job", "rep", "--db", db_url, "--format", "json")
    assert r.returncode == 0, r.stderr
    import json

    rows = json.loads(r.stdout)
    assert rows[0]["mark"] == "best" and rows[0]["job"] == "rep"
    assert {"k", "theta"} == set(rows[0]["params"]) and rows[0]["error"] == pytest.approx(1e-3)
    assert all(x["mark"] == "tied" for x in rows[1:])
    none = lmee("query", "--best", "--db", db_url, "--job", "nothing-like-it")
    assert none.returncode == 4
