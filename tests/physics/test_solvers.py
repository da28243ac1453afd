"""The iterative mechanics solver (FGMRES + Schur field split with GAMG) against MUMPS.

Both solve the same nonlinear equations to the same Newton tolerance (rtol 1e-9 on the residual),
so the accepted states differ by about the Newton tolerance times the condition of the problem;
1e-6 relative on ΔΩ/Ω0 is the bar the issue sets and leaves three orders of margin over what is
measured (≈ 1e-14 on this scene). Run serially and on 2 ranks (the index sets and the
rigid-body near-nullspace are built per rank).
"""

from __future__ import annotations

import pytest

from lmee_hpc.physics import linear
from lmee_hpc.pipeline import run_scene

from .scenes import spec


@pytest.mark.parametrize("lm_model", [pytest.param("fluid_cavity", marks=pytest.mark.mpi),
                                      "soft_solid"])
def test_iterative_matches_direct(lm_model):
    results = {}
    for kind in ("direct", "iterative"):
        s = spec({"family": "linear", "k": 1.5, "n": 2}, lambda_max=1.15, steps=1, h=0.5,
                 material={"lm_model": lm_model}, solver={"mechanics": kind})
        results[kind] = run_scene(s)
    d, i = results["direct"], results["iterative"]
    assert d.solver_options["mechanics"] == "direct"
    assert i.solver_options["mechanics"] == "iterative"
    assert i.solver_options["pc_type"].startswith("fieldsplit")
    assert i.dR_at_lambda_max == pytest.approx(d.dR_at_lambda_max, rel=1e-6)
    assert i.steps[-1].stress == pytest.approx(d.steps[-1].stress, rel=1e-6)
    assert i.steps[-1].krylov_iterations > 0


def test_auto_picks_by_size():
    assert linear.choose("auto", 10_000) == "direct"
    assert linear.choose("auto", linear.AUTO_ITERATIVE_DOFS + 1) == "iterative"
    assert linear.choose("direct", 10 ** 9) == "direct"
    with pytest.raises(ValueError, match="solver.mechanics"):
        linear.choose("gmres", 10)
