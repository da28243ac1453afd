"""Optimisation specs: strict validation naming the field; the committed schema is current."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lmee_hpc.errors import SpecInvalid
from lmee_hpc.optimize.spec import load_optimize, optimize_from_data, optimize_schema

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((REPO / "jobs" / "optimize").glob("*.yaml"))


def doc(**over):
    d = {"name": "t", "geometry": {"family": "sawtooth", "n": 2},
         "loading": {"lambda_max": 1.1, "steps": 1},
         "free": {"theta": {"low": 20, "high": 70}},
         "objective": {"kind": "gauge_factor", "target": 1.0}}
    d.update(over)
    return d


def test_minimal_spec_and_defaults():
    s = optimize_from_data(doc())
    assert s.n_initial() == 3 and s.optimizer.batch == 1 and s.budget.evaluations == 30
    assert s.names() == {"theta": "theta"} and not s.is_int("theta")
    assert s.objective.tolerance == 0.05 and s.constraints.adjusted_pairs == "forbid"


@pytest.mark.parametrize("over, field", [
    ({"free": {"thetta": {"low": 20, "high": 70}}}, "free.thetta"),
    ({"free": {"theta": {"low": 70, "high": 20}}}, "free.theta"),
    ({"free": {"n": {"low": 2, "high": 4.5}}}, "free.n: an integer field"),
    ({"free": {"mesh.h": {"low": 0.3, "high": 0.6}}}, "free.mesh.h"),
    ({"free": {"outputs.error_estimate": {"low": 0, "high": 1}}}, "not a number field"),
    ({"free": {}}, "free"),
    ({"objective": {"kind": "dR", "lam": 1.05, "target": 0.1}}, "objective.lam = 1.05"),
    ({"objective": {"kind": "gauge_factor", "target": 1.0, "tolrance": 0.1}}, "tolrance"),
    ({"objective": {"kind": "g", "target": 1.0}}, "objective"),
    ({"budget": {"evaluations": 0}}, "budget.evaluations"),
    ({"extra": 1}, "extra"),
    ({"optimizer": {"start_points": [{"theta": 80}]}},
     "optimizer.start_points[0].theta = 80.0: outside the bounds [20, 70]"),
    ({"optimizer": {"start_points": [{"theta": 30, "k": 1.7}]}},
     "optimizer.start_points[0]: give a value for each free parameter and nothing else "
     "(missing: -; not free: k)"),
    ({"optimizer": {"start_points": [{}]}}, "(missing: theta; not free: -)"),
])
def test_bad_specs_name_the_field(over, field):
    with pytest.raises(SpecInvalid) as e:
        optimize_from_data(doc(**over))
    assert field in e.value.message


def test_dR_objective_at_a_load_step():
    s = optimize_from_data(doc(loading={"lambda_max": 1.2, "steps": 2},
                               objective={"kind": "dR", "lam": 1.1, "target": 0.15}))
    assert s.objective.lam == 1.1


def test_identity_ignores_budget_and_batch_only():
    a = optimize_from_data(doc())
    b = optimize_from_data(doc(budget={"evaluations": 99}, optimizer={"batch": 4},
                               description="more"))
    c = optimize_from_data(doc(optimizer={"seed": 1}))
    assert a.optimization_id() == b.optimization_id() != c.optimization_id()


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_optimisations_are_valid(path):
    s = load_optimize(path)
    assert s.free and s.budget.evaluations >= 1


def test_committed_schema_is_current():
    committed = REPO / "schemas" / "optimize.schema.json"
    current = json.dumps(optimize_schema(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    assert committed.read_text(encoding="utf-8") == current, \
        "schemas/optimize.schema.json is stale: run `lmee schema` and commit it"
