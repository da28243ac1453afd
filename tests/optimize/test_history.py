"""Error estimates of a candidate's quantity, and when two candidates are indistinguishable."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from lmee_hpc.optimize.history import Candidate, History, answer, error_of
from lmee_hpc.optimize.spec import optimize_from_data


def row(e=None, method=None, fit="secant over the first step", lam=1.1):
    return SimpleNamespace(error_estimate=e, error_method=method, gauge_fit=fit,
                           lambda_max=lam)


def test_error_of_G_from_the_dR_estimate_of_a_single_step():
    # G = ΔΩ/Ω0(λ₁)/(λ₁ − 1): an error e of ΔΩ/Ω0 is e/(λ₁ − 1) in G, exactly.
    e, note = error_of("gauge_factor", None, row(2e-4, "two_level(p=2)"),
                       {"quantity": "dR_at_lambda_max"})
    assert e == pytest.approx(2e-3, rel=1e-12) and "λ_max − 1" in note


def test_error_of_G_when_the_run_estimates_G_itself():
    e, _ = error_of("gauge_factor", None, row(0.03, "richardson", fit="quadratic"),
                    {"quantity": "gauge_factor"})
    assert e == 0.03


def test_no_error_of_G_from_a_fitted_slope():
    # With several steps G is a fitted slope: the ΔΩ/Ω0(λ_max) estimate says nothing about it.
    e, note = error_of("gauge_factor", None,
                       row(1e-4, "two_level(p=2)", fit="quadratic through the origin", lam=1.5),
                       {"quantity": "dR_at_lambda_max"})
    assert e is None and "no estimate of G" in note


def test_error_of_a_fitted_G_from_the_runs_own_estimate_of_G():
    # Two steps: G is the slope of the quadratic fit, fitted on both meshes of the two-level
    # estimate, whose G estimate the record carries (errors.gauge_factor).
    r = row(3.4e-4, "two_level(p=2)", fit="quadratic through the origin", lam=1.1)
    own = {"gauge_factor": {"error": 2.8e-3, "method": "two_level(p=2)"},
           "dR_at_lambda_max": {"error": 3.4e-4, "method": "two_level(p=2)"}}
    e, note = error_of("gauge_factor", None, r, {"quantity": "dR_at_lambda_max"}, own)
    assert e == 2.8e-3 and note == "two_level(p=2)"
    assert error_of("dR", 1.1, r, {"quantity": "dR_at_lambda_max"}, own)[0] == 3.4e-4
    assert error_of("dR", 1.05, r, {"quantity": "dR_at_lambda_max"}, own)[0] is None
    refused = {"gauge_factor": {"error": None, "method": "two_level(p=2)-refused: x"}}
    assert error_of("gauge_factor", None, r, {"quantity": "dR_at_lambda_max"}, refused)[0] \
        is None


@pytest.mark.parametrize("method, text", [(None, "not asked"),
                                          ("two_level(p=2)-refused: not-coarser", "refused")])
def test_missing_estimate_is_explicit(method, text):
    e, note = error_of("gauge_factor", None, row(None, method), {})
    assert e is None and text in note


def test_error_of_dR_only_at_lambda_max():
    r = row(1e-4, "two_level(p=2)", lam=1.2)
    assert error_of("dR", 1.2, r, {"quantity": "dR_at_lambda_max"})[0] == 1e-4
    assert error_of("dR", 1.1, r, {"quantity": "dR_at_lambda_max"})[0] is None


def _hist(tol, cands):
    spec = optimize_from_data({"name": "t", "geometry": {"family": "sawtooth", "n": 2},
                               "loading": {"lambda_max": 1.1, "steps": 1},
                               "free": {"theta": {"low": 20, "high": 70}},
                               "objective": {"kind": "gauge_factor", "target": 1.0,
                                             "tolerance": tol}})
    h = History(spec, "j", True, 0.0)
    for i, (q, e) in enumerate(cands):
        h.candidates.append(Candidate(i, 0, f"r{i}", {"theta": 20.0 + i}, "DONE", quantity=q,
                                      error=e, objective=abs(q - 1.0)))
    return h


def test_answer_best_tied_and_reached():
    h = _hist(0.05, [(1.20, 0.01), (1.02, 0.01), (0.97, 0.02), (1.10, 0.01)])
    a = answer(h)
    assert a.best.run_id == "r1"
    # |0.97 − 1| − |1.02 − 1| = 0.01 ≤ 0.01 + 0.02: cannot be ranked; 1.10 is 0.08 worse.
    assert [c.run_id for c in a.tied] == ["r2"]
    assert a.reached and a.verified  # 0.02 + 0.01 ≤ 0.05


def test_target_not_reached_when_the_error_interval_leaves_the_band():
    a = answer(_hist(0.05, [(1.04, 0.02)]))
    assert not a.reached  # 1.04 ± 0.02 reaches 1.06


def test_missing_estimate_judged_by_value_and_flagged():
    a = answer(_hist(0.05, [(1.04, None), (1.045, None)]))
    assert a.reached and not a.verified and a.tied == ()
