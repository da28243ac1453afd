"""The optimisation loop in-process, with a stand-in pipeline whose optimum is known."""

from __future__ import annotations

import collections

import pytest
from sqlalchemy import func, select

from lmee_hpc.optimize.driver import optimize, propose, start_design
from lmee_hpc.optimize.history import load
from lmee_hpc.optimize.spec import optimize_from_data
from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import queue
from lmee_hpc.store.models import Job, JobRun, Result, Run
from lmee_hpc.worker import run_worker

import standin_opt

pytestmark = pytest.mark.serial


def spec(**over):
    d = {"name": "opt", "geometry": {"family": "sawtooth", "k": 1.6, "n": 2},
         "loading": {"lambda_max": 1.1, "steps": 1}, "mesh": {"h": 0.6},
         "free": {"theta": {"low": 20, "high": 70}, "k": {"low": 1.4, "high": 1.9}},
         "objective": {"kind": "gauge_factor", "target": 1.0, "tolerance": 0.01},
         "budget": {"evaluations": 14}, "optimizer": {"batch": 3}}
    d.update(over)
    return optimize_from_data(d)


def worker(store, log=None):
    def work(job_id):
        s = run_worker(store=store, pipeline=standin_opt.run_scene, idle_exit=True, lease_s=5,
                       max_runs=1, poll_s=0.02, job_ids=[job_id], install_signals=False,
                       rich=False)
        if log is not None:
            log.append(s.done)
        return True
    return work


def test_optimisation_reaches_target_with_candidates_as_runs(store, monkeypatch):
    monkeypatch.setenv("LMEE_STANDIN_ERR", "1e-4")
    sp = spec(budget={"evaluations": 40})
    out = optimize(store, sp, work=worker(store))
    assert out.reason == "target"
    b = out.answer.best
    # |G − 1| + e ≤ 0.01 with G = 1 + ((θ − 47)/20)² + 4(k − 1.6)²: θ within 2° of 47, k
    # within 0.05 of 1.6; e = 1e-4/(1.1 − 1) = 1e-3 (the secant's error).
    assert b.error == pytest.approx(1e-3) and b.objective + b.error <= 0.01
    assert abs(b.values["theta"] - 47) < 2 and abs(b.values["k"] - 1.6) < 0.05
    hist = load(store, sp)
    with store.read() as s:
        job = s.get(Job, hist.job_id)
        assert job.name == "opt" and job.n_runs == len(hist.candidates)
        assert s.scalar(select(func.count()).select_from(Result)) == len(hist.candidates)
        params = [p for (p,) in s.execute(select(JobRun.params).order_by(JobRun.position))]
    assert [p["batch"] for p in params] == sorted(p["batch"] for p in params)
    sizes = collections.Counter(p["batch"] for p in params)
    assert set(sizes.values()) <= {1, 2, 3} and sizes[0] == 3  # batches of --batch 3
    # Starting again does nothing new: the target is reached, no run is queued.
    again = optimize(store, sp, work=worker(store))
    assert again.reason == "target" and again.queued == 0
    assert len(load(store, sp).candidates) == len(hist.candidates)


def test_budget_stops_and_a_larger_budget_continues(store):
    sp = spec(budget={"evaluations": 5}, optimizer={"batch": 2})
    out = optimize(store, sp, work=worker(store))
    assert out.reason == "evaluations" and len(out.history.candidates) == 5
    first = [c.run_id for c in out.history.candidates]
    more = optimize(store, spec(budget={"evaluations": 9}, optimizer={"batch": 2}),
                    work=worker(store))
    ids = [c.run_id for c in more.history.candidates]
    assert len(ids) == 9 == len(set(ids)) and ids[:5] == first


def test_proposals_are_a_function_of_the_database(store):
    sp = spec(budget={"evaluations": 7})
    optimize(store, sp, work=worker(store))
    h = load(store, sp)
    a, _ = propose(sp, h, 3, [])
    b, _ = propose(sp, h, 3, [])
    assert [c.values for c in a] == [c.values for c in b]
    assert {c.plan.run_id for c in a}.isdisjoint(c.run_id for c in h.candidates)


def test_start_design_spans_the_bounds_and_rounds():
    sp = spec(optimizer={"initial": 8})
    pts = start_design(sp)
    assert len(pts) == 8
    th = sorted(p["theta"] for p in pts)
    # Sobol over 8 points: one per eighth of [20, 70] in each coordinate.
    assert [int((t - 20) // 6.25) for t in th] == list(range(8))
    assert all(len(f"{p['theta']:.10g}".replace(".", "").lstrip("0")) <= 6 for p in pts)


def test_given_start_points_come_first_and_once(store):
    # A known design is proposed before the Sobol points, rounded like any candidate, and a
    # second round does not propose it again. (Not the stand-in's optimum θ = 47°, k = 1.6,
    # which would end the optimisation at once.)
    sp = spec(optimizer={"initial": 2, "start_points": [{"theta": 30.0000001, "k": 1.5}]},
              budget={"evaluations": 3})
    pts = start_design(sp)
    assert pts[0] == {"theta": 30.0, "k": 1.5} and len(pts) == 3
    assert pts[1:] == start_design(spec(optimizer={"initial": 2}))
    out = optimize(store, sp, work=worker(store))
    assert [c.values for c in out.history.candidates] == pts
    assert spec(optimizer={"start_points": []}).optimization_id() == spec().optimization_id()
    assert sp.optimization_id() != spec(optimizer={"initial": 2}).optimization_id()


def test_infeasible_candidates_are_refused_not_queued(store):
    # Horseshoe θ1 < ~45° with θ2 = 30°: the path runs behind an end face (GEOMETRY_INVALID);
    # the geometry check refuses those before anything is queued.
    sp = optimize_from_data({
        "name": "hs", "geometry": {"family": "horseshoe", "theta2": 30},
        "loading": {"lambda_max": 1.1, "steps": 1},
        "free": {"theta1": {"low": 20, "high": 150}, "k1": {"low": 1.5, "high": 1.9}},
        "objective": {"kind": "min_abs_gauge_factor"},
        "budget": {"evaluations": 8}, "optimizer": {"batch": 4}})
    out = optimize(store, sp, work=worker(store))
    assert out.infeasible, "the bounds include invalid geometries"
    assert all("behind an end face" in c.reason or "near-tangent" in c.reason
               for c in out.infeasible)
    bad = {tuple(sorted(c.values.items())) for c in out.infeasible}
    queued = {tuple(sorted(c.values.items())) for c in out.history.candidates}
    assert not bad & queued and len(queued) == 8
    with store.read() as s:
        assert s.scalar(select(func.count()).select_from(Run)) == 8


def test_a_point_already_solved_is_reused(store):
    # An ordinary job ran the first start point already: the optimisation links that run.
    sp = spec(budget={"evaluations": 3})
    p0 = start_design(sp)[0]
    job, _ = job_from_data({"name": "earlier", "geometry": {"family": "sawtooth", "n": 2,
                                                            **p0},
                            "loading": {"lambda_max": 1.1, "steps": 1}, "mesh": {"h": 0.6}})
    queue.submit(store, job, job.expand())
    run_worker(store=store, pipeline=standin_opt.run_scene, idle_exit=True, lease_s=5,
               poll_s=0.02, install_signals=False, rich=False)
    done = []
    out = optimize(store, sp, work=worker(store, done))
    assert out.reused == 1 and out.queued == 2 and sum(done) == 2
    assert out.history.candidates[0].values == p0
    with store.read() as s:
        assert s.scalar(select(func.count()).select_from(Run)) == 3


def test_screening_stage_then_confirmation(store):
    # Screen on a coarser mesh (the stand-in ignores h: the screen's optimum is the same), then
    # the best 2 screened points start the main stage on the spec's own mesh.
    sp = spec(budget={"evaluations": 4}, optimizer={"batch": 2},
              screen={"overrides": {"mesh": {"h": 0.9}}, "evaluations": 10, "confirm": 2})
    out = optimize(store, sp, work=worker(store))
    assert out.screen is not None and len(out.screen.history.candidates) == 10
    scr = sorted(out.screen.history.scored(), key=lambda c: c.objective)
    main = out.history.candidates
    assert [c.values for c in main[:2]] == [scr[0].values, scr[1].values]
    assert len(main) == 4 and out.answer.best.objective <= scr[0].objective + 1e-12
    with store.read() as s:
        names = sorted(s.scalars(select(Job.name)))
        hs = {r.scene.count('"h":0.9') for r in s.scalars(select(Run))}
    assert names == ["opt", "opt.screen"] and hs == {0, 1}
    # Re-running continues both stages where they are: nothing new.
    again = optimize(store, sp, work=worker(store))
    assert again.queued == 0 and again.screen.queued == 0


def test_screen_overrides_are_validated_at_load():
    from lmee_hpc.errors import SpecInvalid

    with pytest.raises(SpecInvalid, match="screen.overrides: mesh.hh"):
        spec(screen={"overrides": {"mesh": {"hh": 0.9}}})
    with pytest.raises(SpecInvalid, match="overrides.meshes"):
        spec(screen={"overrides": {"meshes": {"h": 0.9}}})


def test_dR_objective_reads_the_curve_at_its_stretch(store):
    # ΔΩ/Ω0(1.1) = 0.1·G with λ_max = 1.2 in two steps; the run's estimate is of ΔΩ/Ω0 at
    # λ_max, so the candidates at λ = 1.1 have none, and say so.
    sp = spec(loading={"lambda_max": 1.2, "steps": 2},
              objective={"kind": "dR", "lam": 1.1, "target": 0.105, "tolerance": 0.002},
              budget={"evaluations": 30}, optimizer={"batch": 1})
    out = optimize(store, sp, work=worker(store))
    assert out.reason == "target"
    b = out.answer.best
    assert b.quantity == pytest.approx(0.1 * standin_opt.gauge(
        type("G", (), {"k": b.values["k"], "theta": b.values["theta"]})), rel=1e-9)
    assert abs(b.quantity - 0.105) <= 0.002 and b.error is None
    assert "no estimate of ΔΩ/Ω0 at λ = 1.1" in b.error_note and not out.answer.verified
