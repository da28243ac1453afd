"""lmee_hpc.errorest.run: method labels, the study estimate, and the two-level hook of the pipeline
driven by a fake solver (no DOLFINx): numbers, refusal, a failed coarse solve, timings."""

from __future__ import annotations

import dataclasses
import math

import pytest

from lmee_hpc import errorest
from lmee_hpc.errors import Cancelled, NewtonDiverged
from lmee_hpc.spec import SceneSpec

import standin


class _Comm:
    rank, size = 0, 1


def _spec(estimate="two_level", lam=1.2, h=0.4, h_far=1.0):
    return SceneSpec.model_validate({"geometry": {"family": "linear", "n": 2},
                                     "loading": {"lambda_max": lam, "steps": 2},
                                     "mesh": {"h": h, "h_far": h_far},
                                     "outputs": {"error_estimate": estimate}})


def _fine(spec, dR=0.30):
    return dataclasses.replace(standin.run_scene(spec, _Comm()), dR_at_lambda_max=dR,
                               timings={"mesh": 1.0, "total": 4.0}, wall_time_s=4.0)


def _coarse(spec, dR, **change):
    return dataclasses.replace(_fine(spec, dR), dofs={"u": 20, "p": 5, "phi": 10}, **change)


def test_labels_fit_the_column():
    est = errorest.richardson([1, 2, 4], [1.0, 2.0, 1.5])
    assert errorest.method_label("richardson", est) == "richardson-refused: non-monotone"
    labels = [errorest.method_label("richardson", dataclasses.replace(est, code=c))
              for c in ("order-out-of-range", "no-difference", "too-few-levels")]
    labels.append(errorest.method_label(errorest.two_level_method(),
                                        failure="LINEAR_SOLVER_FAILED"))
    assert labels[-1] == "two_level-failed: LINEAR_SOLVER_FAILED"
    assert all(len(x) <= errorest.METHOD_WIDTH for x in labels)
    assert errorest.two_level_method() == "two_level(p=2)"
    nested = errorest.two_level_method(nested=True)
    assert nested == "two_level_nested(p=2)"
    long = dataclasses.replace(est, code="order-out-of-range")
    assert errorest.method_label(nested, long) == "nested-refused: order-out-of-range"
    assert errorest.method_label(nested, failure="LINEAR_SOLVER_FAILED") == \
        "nested-failed: LINEAR_SOLVER_FAILED"


def test_study_estimate_missing_value_is_refused():
    est, method = errorest.estimate([0.1, 0.2, 0.4], [1.0, None, 1.2], 3)
    assert not est.ok and method == "richardson-refused: missing-value"


def test_two_level_numbers_and_coarse_mesh():
    spec = _spec()
    seen = {}

    def solve(coarse_spec, scene, comm, timings=None):
        seen["spec"] = coarse_spec
        return _coarse(coarse_spec, 0.33, wall_time_s=1.5)

    res = errorest.two_level(spec, object(), _Comm(), _fine(spec), solve)
    c = seen["spec"]
    assert (c.mesh.h, c.mesh.h_far) == (0.8, 1.0)  # h × 2, h_far kept
    assert c.outputs.error_estimate == "none" and c.outputs.fields is False
    # f∞ = f_h + (f_h − f_2h)/(2² − 1) = 0.30 − 0.01 = 0.29: error 0.01
    assert res.error_estimate == pytest.approx(0.01)
    assert res.error_method == "two_level(p=2)"
    d = res.error_detail
    assert d["quantity"] == "dR_at_lambda_max" and d["values"] == [0.30, 0.33]
    assert d["limit"] == pytest.approx(0.29) and d["h"] == [0.4, 0.8]
    t = res.timings["error_estimate"]
    assert t >= 0 and res.timings["total"] == pytest.approx(4.0 + t) == res.wall_time_s


def test_two_level_h_far_raised_only_below_the_coarse_h():
    seen = {}

    def solve(coarse_spec, scene, comm, timings=None):
        seen["mesh"] = coarse_spec.mesh
        return _coarse(coarse_spec, 0.31)

    spec = _spec(h=0.6, h_far=1.0)
    errorest.two_level(spec, object(), _Comm(), _fine(spec), solve)
    assert (seen["mesh"].h, seen["mesh"].h_far) == (1.2, 1.2)


def test_lambda_one_uses_omega0():
    spec = _spec(lam=1.0)
    fine = dataclasses.replace(_fine(_spec()), lambda_max=1.0, omega0=2.0)
    res = errorest.two_level(spec, object(), _Comm(), fine,
                             lambda s, sc, c, timings=None: _coarse(_spec(), 0.3, omega0=2.3))
    assert res.error_detail["quantity"] == "omega0"
    assert res.error_estimate == pytest.approx(0.1)


def test_failed_coarse_solve_keeps_the_run():
    spec = _spec()

    def solve(*a, **k):
        raise NewtonDiverged("step λ = 1.1 did not converge", lam=1.1)

    res = errorest.two_level(spec, object(), _Comm(), _fine(spec), solve)
    assert res.error_estimate is None
    assert res.error_method == "two_level-failed: NEWTON_DIVERGED"
    assert "did not converge" in res.error_detail["reason"] and res.warnings
    assert res.dR_at_lambda_max == 0.30


def test_cancel_during_the_coarse_solve_propagates():
    spec = _spec()

    def solve(*a, **k):
        raise Cancelled("lease lost")

    with pytest.raises(Cancelled):
        errorest.two_level(spec, object(), _Comm(), _fine(spec), solve)


def test_same_value_on_both_meshes_is_refused():
    spec = _spec()
    res = errorest.two_level(spec, object(), _Comm(), _fine(spec),
                             lambda s, sc, c, timings=None: _coarse(s, 0.30))
    assert res.error_estimate is None
    assert res.error_method == "two_level(p=2)-refused: no-difference"


def test_no_estimate_asked_is_a_no_op():
    spec = _spec(estimate="none")
    fine = _fine(spec)

    def solve(*a, **k):
        raise AssertionError("no coarse solve without outputs.error_estimate")

    res = errorest.two_level(spec, object(), _Comm(), fine, solve)
    assert res.error_method is None and res.error_estimate is None and res.wall_time_s == 4.0
    assert not math.isnan(res.dR_at_lambda_max)


def test_coarse_mesh_that_is_not_coarser_is_refused():
    spec = _spec()
    fine = _fine(spec)

    def solve(coarse_spec, scene, comm, timings=None):
        return dataclasses.replace(_fine(coarse_spec, dR=0.31),
                                   dofs={k: v + 1 for k, v in fine.dofs.items()})

    res = errorest.two_level(spec, object(), _Comm(), fine, solve)
    assert res.error_estimate is None
    assert res.error_method == "two_level(p=2)-refused: not-coarser"
    assert "not fewer" in res.error_detail["reason"]


def test_nested_two_level_uses_the_same_mesh_refined_once_less_and_estimates_every_quantity():
    spec = SceneSpec.model_validate({"geometry": {"family": "linear", "n": 2},
                                     "loading": {"lambda_max": 1.2, "steps": 2},
                                     "mesh": {"h": 0.6, "refine": 2},
                                     "outputs": {"error_estimate": "two_level"}})
    seen = {}

    def solve(coarse_spec, scene, comm, timings=None):
        seen["mesh"] = coarse_spec.mesh
        return _coarse(coarse_spec, 0.33, gauge_factor=1.86, omega0=2.3)

    fine = dataclasses.replace(_fine(spec), gauge_factor=1.89, omega0=2.0)
    res = errorest.two_level(spec, object(), _Comm(), fine, solve)
    m = seen["mesh"]
    assert (m.h, m.h_far, m.refine) == (0.6, 1.0, 1)  # same gmsh mesh, one refinement less
    assert res.error_method == "two_level_nested(p=2)"
    e = res.errors
    assert set(e) == {"omega0", "dR_at_lambda_max", "gauge_factor"}
    # |f_h − f_2h|/(2² − 1) for each
    assert e["gauge_factor"]["error"] == pytest.approx(0.01)
    assert e["dR_at_lambda_max"]["error"] == pytest.approx(0.01) == res.error_estimate
    assert e["omega0"]["error"] == pytest.approx(0.1)
    assert all(v["nested"] and v["method"] == "two_level_nested(p=2)" for v in e.values())
    assert e["gauge_factor"]["h"] == [0.15, 0.3]  # h/2^refine


def test_gauge_factor_estimate_refused_alone_when_it_does_not_move():
    spec = _spec()
    fine = dataclasses.replace(_fine(spec), gauge_factor=1.9)
    res = errorest.two_level(spec, object(), _Comm(), fine,
                             lambda s, sc, c, timings=None: _coarse(s, 0.33, gauge_factor=1.9))
    assert res.errors["gauge_factor"]["error"] is None
    assert res.errors["gauge_factor"]["method"] == "two_level(p=2)-refused: no-difference"
    assert res.error_estimate == pytest.approx(0.01)  # ΔΩ/Ω0 still has its number
    assert any("gauge_factor" in w for w in res.warnings)
