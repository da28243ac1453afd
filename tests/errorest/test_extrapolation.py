"""The extrapolation estimators (lmee_hpc.errorest.extrapolation) on manufactured sequences:
Richardson (observed order), two-level (assumed order), least squares with an uncertainty."""

from __future__ import annotations

import numpy as np
import pytest

from lmee_hpc.errorest import extrapolate, least_squares, richardson

@pytest.mark.parametrize("r", [1.5, 2.0])
def test_manufactured_sequence_recovers_limit_and_order(r):
    h = [0.8 / r ** i for i in range(4)]
    f = [3.0 + 2.0 * x ** 2 for x in h]
    est = richardson(h, f)
    assert est.ok and est.method == "richardson", est.reason
    assert est.order == pytest.approx(2.0, abs=1e-10)
    assert est.limit == pytest.approx(3.0, abs=1e-10)
    for x, e in zip(h, est.errors):
        assert e == pytest.approx(2.0 * x ** 2, abs=1e-10)
    assert est.errors == sorted(est.errors, reverse=True)


def test_non_constant_ratio():
    h = [0.8, 0.5, 0.3]
    f = [3.0 + 2.0 * x ** 2 for x in h]
    est = richardson(h, f)
    assert est.ok, est.reason
    assert est.order == pytest.approx(2.0, abs=1e-8)
    assert est.limit == pytest.approx(3.0, abs=1e-10)


def test_order_of_the_given_levels_does_not_matter():
    h = [0.2, 0.45, 0.3]
    f = [3.0 + 2.0 * x ** 2 for x in h]
    est = richardson(h, f)
    assert est.ok and est.limit == pytest.approx(3.0, abs=1e-10)
    assert est.errors[0] == pytest.approx(2.0 * 0.2 ** 2, abs=1e-10)


def test_non_monotone_sequence_is_refused():
    est = richardson([0.8, 0.4, 0.2], [3.1, 2.9, 3.05])
    assert not est.ok and est.limit is None and est.order is None
    assert "non-monotone" in est.reason
    assert est.errors == [None, None, None]


def test_implausible_order_is_refused():
    # differences shrink by a factor 1000 per level: p = ln 1000 / ln 2 ≈ 10
    est = richardson([0.8, 0.4, 0.2], [4.0, 3.001, 3.000001])
    assert not est.ok and "outside the plausible range" in est.reason


def test_too_few_levels_and_two_level_estimate():
    assert "need 3" in richardson([0.8], [1.0]).reason
    assert "need 3" in richardson([0.8, 0.4], [5.0, 3.5]).reason
    h = [0.8, 0.4]
    est = richardson(h, [3.0 + 2.0 * x ** 2 for x in h], formal_order=2.0)
    assert est.ok and est.method == "two_level" and est.order == 2.0
    assert est.limit == pytest.approx(3.0, abs=1e-12)


def test_identical_values_are_refused():
    est = richardson([0.8, 0.4, 0.2], [1.0, 1.0, 1.0])
    assert not est.ok and "round-off" in est.reason


def test_least_squares_exact_data_recovers_order_and_limit():
    h = [0.6 / 2 ** i for i in range(4)]
    est = least_squares(h, [3.0 + 2.0 * x ** 2 for x in h])
    assert est.ok and est.method == "least_squares", est.reason
    assert est.order == pytest.approx(2.0, abs=1e-6)
    assert est.limit == pytest.approx(3.0, abs=1e-9)
    assert est.uncertainty == pytest.approx(0.0, abs=1e-9)
    assert est.errors[-1] == pytest.approx(2.0 * h[-1] ** 2, rel=1e-5)


def test_least_squares_noisy_non_monotone_data_gives_a_number_with_its_uncertainty():
    """f = 1 + 0.5 h² plus ±2 % of the first difference as noise: Richardson refuses the three
    finest (the differences change sign), the fit over six levels gives f∞ within its stated
    uncertainty and p near 2."""
    rng = np.random.default_rng(3)
    h = np.array([0.8, 0.6, 0.45, 0.34, 0.25, 0.19])
    clean = 1.0 + 0.5 * h ** 2
    noise = 0.02 * 0.5 * (h[0] ** 2 - h[1] ** 2) * rng.standard_normal(len(h))
    noise[-3:] = [4e-3, -4e-3, 4e-3]  # make the finest three non-monotone
    f = clean + noise
    assert not richardson(h[-3:], f[-3:]).ok
    est = least_squares(h, f)
    assert est.ok, est.reason
    assert 1.5 < est.order < 2.7
    assert est.uncertainty > 0
    # the true limit lies within 3 standard errors of the fitted one
    assert abs(est.limit - 1.0) < 3 * est.uncertainty + 1e-12
    assert extrapolate(h, f).method == "least_squares"


def test_least_squares_without_order_uses_the_formal_one_or_refuses():
    h = [0.8, 0.4, 0.2, 0.1]
    f = [1.0, 1.001, 0.9995, 1.0004]  # scatter, no trend
    assert not least_squares(h, f).ok
    est = least_squares(h, f, formal_order=2.0)
    assert est.ok and est.method == "least_squares(p fixed)" and est.order == 2.0
    assert est.uncertainty > 0


def test_least_squares_refusals():
    assert least_squares([0.4, 0.2, 0.1], [1.0, 1.1, 1.2]).code == "too-few-levels"
    assert least_squares([0.8, 0.4, 0.2, 0.1], [1.0] * 4).code == "no-difference"
    assert least_squares([0.8, 0.4, 0.4, 0.1], [1.0, 1.1, 1.2, 1.3]).code == "bad-mesh-sizes"
    assert least_squares([0.8, 0.4, 0.2, 0.1], [1.0, float("nan"), 1.2, 1.3]).code == \
        "non-finite"
