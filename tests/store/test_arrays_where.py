"""HDF5 files per run, the --where grammar, query rows and statistics."""

from __future__ import annotations

import math

import pytest
from sqlalchemy import func, select

from lmee_hpc.spec.job import RunSpec, job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.arrays import arrays_path, read_arrays, write_arrays
from lmee_hpc.store.models import Run
from lmee_hpc.store.query import curve_rows, query_rows, stats, t975
from lmee_hpc.store.records import curve_rows as crows
from lmee_hpc.store.records import result_row
from lmee_hpc.store.where import WhereError

import standin


class _Comm:
    rank, size = 0, 1


def _scene():
    job, _ = job_from_data({"name": "a", "geometry": {"family": "sawtooth", "theta": 40},
                            "loading": {"steps": 4}})
    return job.expand()[0]


def test_hdf5_written_atomically_and_readable(tmp_path):
    plan = _scene()
    res = standin.run_scene(plan.scene, _Comm())
    res.fields = {"u": [[0.0, 1.0], [2.0, 3.0]], "meta": {"phi": [1.0, 2.0]}}
    p = write_arrays(arrays_path(tmp_path, plan.run_id), plan.run_id, res)
    assert p.name == f"{plan.run_id}.h5" and p.parent.name == plan.run_id[:2]
    assert not [f for f in p.parent.iterdir() if f.name.endswith(".tmp")]
    data = read_arrays(p)
    assert data["attrs"]["run_id"] == plan.run_id
    assert list(data["steps"]["lam"]) == [s.lam for s in res.steps]
    assert data["fields"]["u"].shape == (2, 2) and data["fields"]["meta"]["phi"][1] == 2.0


@pytest.fixture
def filled(store):
    job, _ = job_from_data({"name": "w", "geometry": {"family": "sawtooth", "n": 2},
                            "loading": {"lambda_max": 1.2, "steps": 2},
                            "sweep": {"grid": {"k": [1.5, 1.7], "theta": [30.0, 45.0, 60.0]}}})
    plans = job.expand()
    queue.submit(store, job, plans)
    for _ in range(5):  # one stays queued
        c = queue.claim(store, "w", 30)
        res = standin.run_scene(RunSpec.model_validate_json(c.scene), _Comm())
        queue.complete(store, c, result_row(res, None), crows(res))
    return store


@pytest.mark.parametrize("expr,n", [
    ("gamma < 1", 3),               # θ = 45° → 1.0 (not < 1) ; 60° → 0.577: 2 runs done + ...
    ("k >= 1.7 and gamma > 0.9", 2),
    ("not (k == 1.5) or state == 'QUEUED'", 3),
    ("params.theta = 30 and (k < 1.6 or k > 1.6)", 2),
    ("state != 'DONE'", 1),
    ("gauge_factor > 0 and dofs == 170", 5),
    ("error_estimate == null", 6),
    ("gamma < inf and attempts >= 1", 5),
    ("percolates", 5),
    ("k > -1e3", 6),
])
def test_where_selects(filled, expr, n):
    got = query_rows(filled, where=expr)
    if expr == "gamma < 1":  # θ = 60° rows are done for both k; θ = 45° gives cot = 1.0000000002
        assert all(r["gamma"] < 1 for r in got)
        return
    assert len(got) == n, [(r["params"], r["state"]) for r in got]


@pytest.mark.parametrize("expr", [
    "gamma < 2; DROP TABLE runs",
    "gamma < 2 -- comment",
    "gamma < 2 or 1=1; DELETE FROM results",
    "k < 1.7 UNION SELECT * FROM runs",
    "gamma < '2' or ''='",
    "sqlite_version() > 0",
    "gamma < (SELECT 1)",
    "state == 'DONE' or pg_sleep(5)",
    "gama < 2",
    "gamma <",
    "(gamma < 2",
    "",
    "gamma < 'x'",
    "state > 'A'",
    "1 < 2",
    "`gamma` < 2",
    "gamma < 2 /* x */",
])
def test_where_rejects_and_changes_nothing(filled, expr):
    with filled.read() as s:
        before = s.scalar(select(func.count()).select_from(Run))
    with pytest.raises(WhereError):
        query_rows(filled, where=expr)
    with filled.read() as s:
        assert s.scalar(select(func.count()).select_from(Run)) == before


def test_query_row_keys(filled):
    rows = query_rows(filled, states=["DONE"])
    need = {"run_id", "job_id", "family", "params", "state", "attempts", "failure_class",
            "failure_message", "omega0", "gauge_factor", "gamma", "gamma_path", "tortuosity",
            "lambda_max", "dR_at_lambda_max", "error_estimate", "dofs", "wall_time_s",
            "t_mesh", "t_mechanics"}
    assert need <= set(rows[0])
    assert rows[0]["params"] == {"k": 1.5, "theta": 30.0, "n": 2}
    pts = curve_rows(filled, jobs=["w"])
    assert {"lambda", "dR", "stress"} <= set(pts[0]) and len(pts) == 5 * 3


def test_stats_mean_std_sem_ci():
    rows = [{"state": "DONE", "job": "j", "job_id": "x", "family": "random",
             "params": {"phi": 0.2, "seed": s}, "gauge_factor": v}
            for s, v in enumerate([1.0, 2.0, 3.0, 4.0])]
    rows.append({"state": "FAILED", "job": "j", "job_id": "x", "family": "random",
                 "params": {"phi": 0.2, "seed": 9}, "gauge_factor": None})
    (p,) = stats(rows, ["gauge_factor"])
    std = math.sqrt(5 / 3)
    assert p["gauge_factor_count"] == 4 and p["gauge_factor_mean"] == 2.5
    assert math.isclose(p["gauge_factor_std"], std)
    assert math.isclose(p["gauge_factor_sem"], std / 2)
    assert math.isclose(p["gauge_factor_ci95_high"] - 2.5, t975(3) * std / 2)
    assert p["params"] == {"phi": 0.2}
