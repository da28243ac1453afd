"""Closed-form neck fillet (lmee_hpc.geometry.fillet): tangency, symmetry and small-ρ scaling."""

from __future__ import annotations

import math

import pytest

from lmee_hpc.geometry.fillet import neck_fillet


def test_fillet_circle_touches_both_spheres():
    """The fillet circle's centre is ri + ρ from cᵢ and rj + ρ from cⱼ (external tangency), its
    tangent points lie on either side of the neck plane, and its lowest point clears the neck."""
    d, ri, rj, rho = 1.3, 1.0, 0.6, 0.1
    f = neck_fillet(d, ri, rj, rho)
    assert math.hypot(f.s_f, f.r_f) == pytest.approx(ri + rho, abs=1e-12)
    assert math.hypot(f.s_f - d, f.r_f) == pytest.approx(rj + rho, abs=1e-12)
    assert f.s_ti < f.x_i < f.s_tj
    assert f.r_f - rho > f.a and f.volume > 0.0


def test_fillet_volume_is_symmetric_in_the_two_spheres():
    a = neck_fillet(1.3, 1.0, 0.6, 0.1).volume
    b = neck_fillet(1.3, 0.6, 1.0, 0.1).volume
    assert a == pytest.approx(b, rel=1e-12)


def test_fillet_volume_small_rho_limit():
    """For ρ → 0 the fillet fills the corner of the elastomer wedge at the neck edge, of
    opening 2β with tan β = a/xᵢ: cross-section ρ²(cot β − (π/2 − β)) on a ring of radius a
    (Pappus), so V/ρ² → 2πa(cot β − π/2 + β) = 1.97792 for k = 1.7. The closed form approaches
    it linearly in ρ (measured 3.4e-4 relative at ρ = 1e-4, 3.4e-3 at 1e-3)."""
    a = math.sqrt(1.0 - 0.85 ** 2)
    beta = math.atan(a / 0.85)
    limit = 2.0 * math.pi * a * (1.0 / math.tan(beta) - (math.pi / 2 - beta))
    assert neck_fillet(1.7, 1.0, 1.0, 1e-4).volume / 1e-8 == pytest.approx(limit, rel=1e-3)
    assert neck_fillet(1.7, 1.0, 1.0, 1e-3).volume / 1e-6 == pytest.approx(limit, rel=1e-2)


def test_no_neck_no_fillet():
    assert neck_fillet(2.0, 1.0, 1.0, 0.1) is None
    assert neck_fillet(0.2, 1.0, 0.5, 0.1) is None
    assert neck_fillet(1.7, 1.0, 1.0, 0.0) is None
