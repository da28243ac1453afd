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


def test_auto_picks_direct_while_it_fits():
    gb = 1e9
    # 364 k dofs: measured 4.3 GB on 1 rank; planned 16 kB per dof = 5.8 GB
    assert linear.direct_bytes_per_rank(363_776, 1) == pytest.approx(5.82 * gb, rel=1e-3)
    assert linear.choose("auto", 363_776, 1, available=22 * gb) == "direct"
    assert linear.choose("auto", 363_776, 1, available=8 * gb) == "iterative"
    # two ranks halve the plan; beyond the measured sizes the fill grows like n^{4/3}
    assert linear.choose("auto", 363_776, 2, available=8 * gb) == "direct"
    assert linear.direct_bytes_per_rank(3_200_000, 1) == pytest.approx(
        2 * 8 * linear.direct_bytes_per_rank(400_000, 1), rel=1e-12)
    assert linear.choose("auto", 12_000_000, 64, available=4 * gb) == "iterative"
    assert linear.choose("auto", 10_000) == "direct"  # no limit known
    assert linear.choose("iterative", 10) == "iterative"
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
    assert d.solver_options["auto"].startswith("direct: MUMPS planned at 0.")  # mechanics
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
