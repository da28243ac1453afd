"""Acceptance: on a cheap real scene whose optimum a grid gives, the optimiser finds it within
the grid's spacing in fewer runs than the grid.

Scene: sawtooth k = 1.7, n = 2 (three droplets), sharp necks, h = 0.6 R, λ_max = 1.1 in one step
(G is the secant), free θ ∈ [20°, 70°], objective min |G|. The grid (11 runs, 5° apart) is the
fixture data/sawtooth-theta-grid.csv, measured once (its header says how); it puts the optimum
at θ = 45° (G = 1.5991; 40° gives 1.6010, 50° 1.6281). Above θ ≈ 54° droplets 0 and 2 overlap
(2kcosθ < 2) and G jumps to ≈ 2, so the objective is not smooth: a fair test of a sampler.

Before trusting the fixture the test re-solves its best point. On the mesher that made it
(gmsh 4.8, Debian 12) the same mesh must give the same G to 1e-8 (solver tolerances are
1e-9 and tighter). Another gmsh makes another mesh from the same geometry. There the check is
the grid's resolution: G(45°) must stay below G(40°) and G(50°), so that the optimum the fixture
names is still the grid's optimum on that mesher.

Budget: 8 runs (the grid has 11). On a cubic interpolant of the fixture, seeds 0–19 of the
optimiser found θ within 5° of 45° in 20 of 20 cases with 8 runs, 19 of 20 with 6.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from lmee_hpc.optimize.driver import optimize
from lmee_hpc.optimize.spec import optimize_from_data
from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.query import query_rows
from lmee_hpc.worker import run_worker

pytestmark = [pytest.mark.serial, pytest.mark.slow]
FIXTURE = Path(__file__).resolve().parent / "data" / "sawtooth-theta-grid.csv"
SCENE = {"geometry": {"family": "sawtooth", "k": 1.7, "theta": 45.0, "n": 2, "a_min": 0.1},
         "loading": {"lambda_max": 1.1, "steps": 1}, "mesh": {"h": 0.6, "neck_fillet": 0.0}}
SPACING = 5.0
BUDGET = 8


def _grid() -> list[tuple[float, float]]:
    with open(FIXTURE) as f:
        return [(float(r[0]), float(r[1])) for r in csv.reader(f) if r and not r[0].startswith("#")]


def _solve(store, job_id=None):
    run_worker(store=store, idle_exit=True, lease_s=120, poll_s=0.05, install_signals=False,
               rich=False, job_ids=None if job_id is None else [job_id])
    return True


def test_optimiser_finds_the_grid_optimum_in_fewer_runs(store):
    import gmsh

    grid = _grid()
    assert len(grid) == 11 and [t for t, _ in grid] == [20.0 + SPACING * i for i in range(11)]
    i_best = min(range(len(grid)), key=lambda i: abs(grid[i][1]))
    theta_best, g_best = grid[i_best]
    assert theta_best == 45.0

    job, _ = job_from_data({"name": "grid-check", **SCENE})
    queue.submit(store, job, job.expand())
    _solve(store)
    (row,) = query_rows(store, jobs=["grid-check"])
    assert row["state"] == "DONE", row["failure_message"]
    if gmsh.__version__.startswith("4.8."):
        assert row["gauge_factor"] == pytest.approx(g_best, rel=1e-8)
    else:
        assert row["gauge_factor"] < min(grid[i_best - 1][1], grid[i_best + 1][1])

    spec = optimize_from_data({
        "name": "accept", **SCENE, "free": {"theta": {"low": 20.0, "high": 70.0}},
        # A tolerance nothing meets (G > 1.5 everywhere): the budget ends the search.
        "objective": {"kind": "min_abs_gauge_factor", "tolerance": 1e-6},
        "budget": {"evaluations": BUDGET}, "optimizer": {"seed": 0}})
    out = optimize(store, spec, work=lambda jid: _solve(store, jid))
    runs = out.history.candidates
    assert out.reason == "evaluations" and len(runs) == BUDGET < len(grid)
    assert all(c.state == "DONE" for c in runs), [c.failure_class for c in runs]
    best = out.answer.best
    assert abs(best.values["theta"] - theta_best) <= SPACING, \
        [(c.values["theta"], c.quantity) for c in runs]
    # No error estimate was asked for: the answer says it is judged by value alone.
    assert not out.answer.verified and best.error is None
