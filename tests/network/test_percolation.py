"""Percolation of penetrable spheres in the network model (small sizes, fixed seeds).

Tolerances come from the sampling error: a spanning probability estimated from n samples has
standard error √(p(1 − p)/n); differences are tested at 3 combined standard errors (a fixed-seed
test that fails at random once in ~370 seeds sets). Reference: the continuum threshold
φ_c = 0.2896 (Lorenz & Ziff 2001) and the 3D conductivity exponent t ≈ 2.0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.network.percolation import (PHI_C, conductivity, crossing, fit_exponent,
                                          spanning_probability)


def _se(p, n):
    return math.sqrt(max(p * (1 - p), 0.25 / n) / n)  # floor: never zero at p = 0 or 1


def test_spanning_curves_cross_near_the_continuum_threshold():
    n = 150
    phis = [0.25, PHI_C, 0.33]
    small = [spanning_probability(p, 12.0, n, seed0=10_000)[0] for p in phis]
    large = [spanning_probability(p, 24.0, n, seed0=20_000)[0] for p in phis]
    # the larger cube's curve is steeper: below the threshold it spans less often, above more
    assert small[0] - large[0] > -3 * math.hypot(_se(small[0], n), _se(large[0], n))
    assert large[2] - small[2] > 3 * math.hypot(_se(small[2], n), _se(large[2], n))
    # at φ_c the spanning probability is (nearly) size independent: P_12 = P_24 within 3 SE
    assert abs(small[1] - large[1]) < 3 * math.hypot(_se(small[1], n), _se(large[1], n))
    c = crossing(phis, small, large)
    assert c is not None and 0.25 < c < 0.33


def test_conductivity_exponent_is_the_3d_value():
    # σ(φ) ∝ (φ − φ_c)^t on L = 20 R cubes, 4 seeds per point; tolerance 3 standard errors of
    # the fitted t (from the seed scatter of each σ); the bench (L = 50 R) gives 2.08 ± 0.05
    phis = [0.34, 0.36, 0.38, 0.40, 0.42, 0.45]
    sig, se = [], []
    for i, p in enumerate(phis):
        v = np.array([conductivity(p, 20.0, 900 + 10 * i + s) for s in range(4)])
        assert np.all(v > 0)
        sig.append(v.mean())
        se.append(v.std(ddof=1) / 2.0)
    t, t_se = fit_exponent(phis, sig, se)
    assert t == pytest.approx(2.0, abs=3 * t_se)
    assert t_se < 0.3  # the check has teeth: 3 SE stays below 1
