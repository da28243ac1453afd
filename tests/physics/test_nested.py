"""Nested levels (mesh.refine) on the straight cylinder: the expected order, and the error
estimators against the exact resistance L/(σπr²).

Electrostatics only (λ_max = 1): the cylinder r = 0.5 R, L = 3 R, meshed once at h = 0.6 R
(h_far = 2 R) and refined 0, 1, 2 times. Straight cells lose O(h²) of the section to faceting,
so Ω0 must converge at order 2; curved (second-order) cells on the same nested levels at order
4 (their surface error is O(h⁴) on a smooth surface; the P2 potential's energy error too).
Measured on Debian 12: straight p = 2.10, curved p = 3.98; Richardson's error of the finest
level is 0.93× (straight) and 1.01× (curved) the true one.
"""

from __future__ import annotations

import math

import pytest
from mpi4py import MPI

from lmee_hpc.errorest import FORMAL_ORDER, richardson
from lmee_hpc.pipeline import run_scene

from .scenes import spec

EXACT = 3.0 / (math.pi * 0.25)  # Ω0·σR of the straight cylinder


def _levels(order):
    out = []
    for refine in range(3):
        r = run_scene(spec({"family": "cylinder", "r": 0.5, "length": 3.0}, lambda_max=1.0,
                           h=0.6, mesh={"h_far": 2.0, "refine": refine, "order": order}),
                      MPI.COMM_WORLD)
        assert r.h == pytest.approx(0.6 / 2 ** refine)
        if refine:  # every new surface node reached the cylinder: no warning
            assert r.checks["refinement"]["partly_snapped"] == 0
            assert r.checks["refinement"]["snapped"] > 0
            assert not [w for w in r.warnings if w.startswith("mesh.refine")]
        out.append(r.omega0_dimless)
    return [0.6, 0.3, 0.15], out


@pytest.mark.mpi
@pytest.mark.parametrize("order, p_expected", [(1, 2.0), (2, 4.0)])
def test_nested_cylinder_converges_at_the_expected_order(order, p_expected):
    h, f = _levels(order)
    est = richardson(h, f)
    assert est.ok, est.reason
    # the order of the geometry error, within 0.3 (the coarsest level, r/h < 1, is not quite
    # asymptotic)
    assert est.order == pytest.approx(p_expected, abs=0.3)
    true = [abs(v - EXACT) for v in f]
    assert true[0] > true[1] > true[2]
    # the estimator, validated on this small case: Richardson's error of the finest level and
    # the two-level estimate a run at level 1 gets from level 0 both within 1.5× of the truth
    assert est.errors[2] == pytest.approx(true[2], rel=0.5)
    if order == 1:  # the assumed order 2 is the true one only for straight cells
        two = richardson(h[:2], f[:2], formal_order=FORMAL_ORDER)
        assert two.errors[1] == pytest.approx(true[1], rel=0.5)
