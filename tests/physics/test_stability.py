"""Stability of the accepted equilibria from the inertia of MUMPS's LDLᵀ factors."""

from __future__ import annotations

import pytest

from lmee_hpc.pipeline import run_scene

from .scenes import spec

pytestmark = pytest.mark.mpi  # the counts are global: also on 2 ranks


@pytest.mark.parametrize("lm_model", ["fluid_cavity", "soft_solid"])
def test_small_stretch_is_stable(lm_model):
    """A three-droplet chain at λ ≤ 1.2 is a stable equilibrium: the saddle-point Jacobian has
    exactly as many negative eigenvalues as active pressure constraints (elastomer and LM
    pressures, plus the cavity volume), so the excess is 0 — a miscount of either side by one
    dof would show here."""
    r = run_scene(spec({"family": "linear", "k": 1.7, "n": 2}, material={"lm_model": lm_model}))
    st = r.checks["stability"]
    assert st["checked"] is True
    assert st["max_negative_modes"] == 0
    assert st["first_unstable_lambda"] is None
    assert not any("unstable" in w for w in r.warnings)


def test_iterative_solver_does_not_claim_a_check():
    r = run_scene(spec({"family": "linear", "k": 1.7, "n": 2}, lambda_max=1.1, steps=1,
                       solver={"mechanics": "iterative"}))
    assert r.checks["stability"]["checked"] is False
