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


@pytest.mark.mpi
def test_electrostatics_direct_matches_iterative():
    """MUMPS Cholesky and CG + BoomerAMG (rtol 1e-10) solve the same potential: Ω0 and ΔΩ/Ω0
    agree to 1e-8 relative (CG's tolerance on the residual, times the condition of these
    small systems, leaves the energy within about 1e-10; measured 4e-12 on the reference
    chain). ``auto`` takes the direct solver at this size."""
    results = {}
    for kind in ("auto", "iterative"):
        s = spec({"family": "linear", "k": 1.7, "n": 1}, lambda_max=1.1, steps=1, h=0.5,
                 solver={"electrostatics": kind})
        results[kind] = run_scene(s)
    d, i = results["auto"], results["iterative"]
    assert d.solver_options["electrostatics"] == "mumps cholesky"
    assert "electro_rtol" not in d.solver_options  # a tolerance the direct solve has not
    assert i.solver_options["electrostatics"] == "cg+boomeramg"
    assert d.omega0_dimless == pytest.approx(i.omega0_dimless, rel=1e-8)
    assert d.dR_at_lambda_max == pytest.approx(i.dR_at_lambda_max, rel=1e-8)


def test_electrostatics_choice_is_checked_and_left_out_of_the_id_at_its_default():
    from pydantic import ValidationError

    s = spec({"family": "linear", "k": 1.7, "n": 1})
    assert "electrostatics" not in s.model_dump(mode="json")["solver"]
    iterative = spec({"family": "linear", "k": 1.7, "n": 1},
                     solver={"electrostatics": "iterative"})
    assert iterative.model_dump(mode="json")["solver"]["electrostatics"] == "iterative"
    with pytest.raises(ValidationError, match="electrostatics"):
        spec({"family": "linear", "k": 1.7, "n": 1}, solver={"electrostatics": "lu"})
