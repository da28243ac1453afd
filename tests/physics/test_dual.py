"""The dual (flux) bound of the resistance (lmee_hpc.physics.dual): Ω_h ≤ Ω ≤ Ω_up.

On meshes made by DOLFINx alone (tests/physics/scenes.py), whose liquid metal is a fixed
polyhedral bar of whole cubes, so the meshed geometry is the exact one:

* a straight bar of unit section: exact Ω = 6 (σ = R = 1) at rest and λ²·6 under the homogeneous
  stretch the mechanics gives it; the primal P2 potential and the RT2 flux are both exact
  there, so the bracket must close on the exact value (to the solvers' tolerances);
* the bent bar (re-entrant edges: the field is singular, neither discretisation is exact): the
  bracket of a coarse mesh must contain that of a mesh twice as fine, which contains the exact
  resistance of the same geometry; the upper bound is a true bound whatever its accuracy;
* a gmsh cylinder through the pipeline: the bound is reported per step, brackets the primal
  and on 2 ranks gives the serial numbers (its liquid metal then lies on one rank only: the
  other rank has no LM cells, which the primal and the dual must both survive).
"""

from __future__ import annotations

import pytest
from mpi4py import MPI

from lmee_hpc.pipeline import run_scene

from .scenes import spec, zigzag_voxel_scene


def _bracket(ms, mech=None, degree=2):
    from lmee_hpc.physics.dual import DualBound
    from lmee_hpc.physics.electrostatics import Electrostatics

    es = Electrostatics(ms, mech, degree=degree)
    dual = DualBound(es, degree=degree)
    lo = es.resistance()
    hi = dual.upper_bound()
    return es, dual, lo, hi


@pytest.mark.mpi
def test_bracket_closes_on_the_exact_straight_bar_at_rest_and_stretched():
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance

    ms = zigzag_voxel_scene(MPI.COMM_WORLD, bend=0.0)
    mech = Mechanics(ms)
    es, dual, lo, hi = _bracket(ms, mech)
    # the linear potential and the constant current are in both spaces: exact to the CG
    # tolerance (1e-10) and MUMPS round-off
    assert lo == pytest.approx(6.0, rel=1e-9) and hi == pytest.approx(6.0, rel=1e-9)
    history = [1.0]
    for lam in (1.15, 1.3):
        advance(mech, history[-1], lam, history, min_increment=1e-4, max_cutbacks=8)
        lo, hi = es.resistance(), dual.upper_bound()
        # homogeneous stretch of a prism: length λL, section A/λ, so Ω = λ²·6 (the Newton
        # tolerance 1e-9 bounds how far the discrete state is from homogeneous)
        assert lo == pytest.approx(6.0 * lam ** 2, rel=1e-7)
        assert hi == pytest.approx(6.0 * lam ** 2, rel=1e-7)
        assert lo <= hi * (1 + 1e-9)
    dual.destroy()
    es.destroy()
    mech.destroy()


@pytest.mark.mpi
def test_coarse_bracket_contains_the_fine_bracket_on_a_fixed_geometry():
    brackets = {}
    for n in (2, 4):
        es, dual, lo, hi = _bracket(zigzag_voxel_scene(MPI.COMM_WORLD, cells_per_r=n))
        brackets[n] = (lo, hi)
        dual.destroy()
        es.destroy()
    (lo2, hi2), (lo4, hi4) = brackets[2], brackets[4]
    assert lo2 < lo4 < hi4 < hi2, brackets
    # the gap closes under refinement (the re-entrant edges slow it to about h^{4/3}: at
    # least 2× per halving)
    assert (hi4 - lo4) < 0.5 * (hi2 - lo2)
    # …and is a meaningful interval, not a loose one: a few per cent at 2 cells per R
    assert (hi2 - lo2) / lo2 < 0.05


@pytest.mark.mpi
def test_pipeline_reports_the_bound_per_step_and_ranks_agree():
    s = spec({"family": "cylinder", "r": 0.5, "length": 3.0}, lambda_max=1.2, steps=2, h=0.6,
             outputs={"resistance_bounds": True})
    r = run_scene(s, MPI.COMM_WORLD)
    b = r.resistance_bounds
    lo0, hi0 = b["omega0"]
    assert lo0 == pytest.approx(r.omega0) and lo0 <= hi0 < lo0 * (1 + 1e-4)
    assert len(b["steps"]) == len(r.steps) == 2
    for st, rec in zip(b["steps"], r.steps):
        assert st["omega"][0] == rec.omega <= rec.omega_upper == st["omega"][1]
        assert st["dR"][0] <= rec.dR <= st["dR"][1]
    assert b["gauge_factor"][0] <= r.gauge_factor <= b["gauge_factor"][1]
    assert r.dofs["dual"] > r.dofs["electrostatics"]
    assert r.timings["dual"] > 0
    comm = MPI.COMM_WORLD
    ref = None
    if comm.size > 1 and comm.rank == 0:
        one = run_scene(s, MPI.COMM_SELF)
        ref = [one.resistance_bounds["omega0"][1]] + [x.omega_upper for x in one.steps]
    ref = comm.bcast(ref, root=0)
    if ref is not None:
        got = [hi0] + [x.omega_upper for x in r.steps]
        assert got == pytest.approx(ref, rel=1e-6)


def test_primal_path_unchanged_without_the_option():
    r = run_scene(spec({"family": "cylinder", "r": 0.5, "length": 3.0}, lambda_max=1.0, h=0.6))
    assert r.resistance_bounds == {} and "dual" not in r.dofs and "dual" not in r.timings
