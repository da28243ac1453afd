"""The load stepper's inner loop: a cancelled run stops inside a load step, not only between
reported steps; a stalled step advises only what the scene does not have already.

The worker raises ``Cancelled`` from its progress callback once the run's lease is lost or the
run is cancelled; the inner loops (the attempts of one load step, the continuation of the
capillary reference) call a ``check`` before every attempt, so a step with many cut-backs or a
slow reference state does not keep a dead run going for minutes.
"""

from __future__ import annotations

import types

import pytest

from lmee_hpc.errors import Cancelled, NewtonDiverged
from lmee_hpc.physics import capillarity
from lmee_hpc.physics.mechanics import Mechanics, NewtonOutcome
from lmee_hpc.physics.stepping import _easy, advance


class _Stalling:
    """A mechanics stand-in whose Newton never converges (every attempt is cut back)."""

    def __init__(self):
        self.attempts = 0
        self.capillarity = types.SimpleNamespace(cap=types.SimpleNamespace(tension=1.0,
                                                                           pressures=[2.0]),
                                                 scale=lambda f: None)
        self.timings = {}

    def initial_guess(self, *a):
        pass

    def set_stretch(self, lam):
        pass

    def set_lm_pressures(self, p):
        pass

    def newton(self):
        self.attempts += 1
        return types.SimpleNamespace(converged=False, iterations=3, reason="stalled",
                                     residual=1.0)

    def restore(self):
        pass


def _cancel_after(n):
    calls = []

    def check():
        calls.append(1)
        if len(calls) > n:
            raise Cancelled("lease lost or run cancelled")
    return check, calls


def test_the_stepper_checks_before_every_attempt():
    mech = _Stalling()
    check, calls = _cancel_after(3)
    with pytest.raises(Cancelled):
        advance(mech, 1.0, 1.1, [1.0], min_increment=1e-9, max_cutbacks=40, check=check)
    assert mech.attempts == 3 and len(calls) == 4  # stopped at the 4th attempt, not at 40


def test_without_a_check_the_stepper_runs_to_its_cutback_limit():
    mech = _Stalling()
    with pytest.raises(NewtonDiverged):
        advance(mech, 1.0, 1.1, [1.0], min_increment=1e-9, max_cutbacks=5)
    assert mech.attempts == 6


def test_the_capillary_reference_checks_before_every_continuation_step():
    mech = _Stalling()
    check, calls = _cancel_after(2)
    with pytest.raises(Cancelled):
        capillarity.settle(mech, check=check)
    assert mech.attempts == 2 and len(calls) == 3


@pytest.mark.parametrize("rho,advised", [(0.15, False), (0.0, True)])
def test_a_stalled_step_advises_rounded_necks_only_where_a_neck_is_sharp(rho, advised):
    mech = _Stalling()
    mech.ms = types.SimpleNamespace(rims=(types.SimpleNamespace(rho=0.15),
                                          types.SimpleNamespace(rho=rho)))
    with pytest.raises(NewtonDiverged) as err:
        advance(mech, 1.0, 1.1, [1.0], min_increment=1e-9, max_cutbacks=2)
    assert ("mesh.neck_fillet" in err.value.message) is advised
    assert "mesh.neck_refinement" in err.value.message


def test_a_stalled_step_reports_its_residuals_and_null_pivots():
    # The last failed attempt's residual norms and MUMPS's null pivots are in the message, so
    # a plateau (a singular tangent) reads differently from slow convergence.
    mech = _Stalling()
    res = [1.3e-3, 2.2e-5] + [2.1e-5] * 9
    mech.newton = lambda: NewtonOutcome(False, 10, res[-1], "stalled", res, null_pivots=1)
    with pytest.raises(NewtonDiverged) as err:
        advance(mech, 1.0, 1.1, [1.0], min_increment=1e-9, max_cutbacks=2)
    msg = err.value.message
    assert "residuals 0.0013 → … → 2.1e-05 → 2.1e-05 → 2.1e-05 → 2.1e-05" in msg
    assert "MUMPS found 1 null pivot(s)" in msg
    mech.newton = lambda: NewtonOutcome(False, 10, res[-1], "stalled", res, null_pivots=0)
    with pytest.raises(NewtonDiverged) as err:
        advance(mech, 1.0, 1.1, [1.0], min_increment=1e-9, max_cutbacks=2)
    assert "null pivot" not in err.value.message


def test_mumps_counts_the_null_pivots_of_a_singular_matrix():
    # INFOG(28) of the LDLᵀ factorisation that DirectSolver sets up (ICNTL(24) = 1): a
    # symmetric 4×4 matrix of rank 3 has one null pivot, the regular one none.
    from mpi4py import MPI
    from petsc4py import PETSc

    from lmee_hpc.physics.linear import DirectSolver

    def factorised(diag):
        A = PETSc.Mat().createAIJ([4, 4], nnz=2, comm=MPI.COMM_SELF)
        for i, d in enumerate(diag):
            A.setValue(i, i, d)
        A.setValue(0, 1, 0.5)
        A.setValue(1, 0, 0.5)
        A.assemble()
        s = DirectSolver(MPI.COMM_SELF, f"test_null_{len(diag)}_{int(diag[2])}_")
        s.set_operator(A)
        s.ksp.setUp()
        return s

    assert factorised([2.0, 1.0, 0.0, -1.0]).null_pivots() == 1
    assert factorised([2.0, 1.0, 3.0, -1.0]).null_pivots() == 0


def test_a_plateau_is_stalled_steady_linear_convergence_is_not():
    from lmee_hpc.physics.mechanics import Mechanics

    # Measured: the sharp-necked reference chain at λ = 1.673 (a plateau past its instability)
    # and the plane-strain horseshoe at λ = 1.188 (rate ≈ 0.43, Newton's rate at a nearly
    # singular tangent, after an overshoot).
    plateau = [1e-6, 6e-7, 5e-7, 4.5e-7, 4.2e-7, 4e-7, 3.9e-7, 3.9e-7, 3.2e-7, 3.5e-7, 3.3e-7]
    linear = [7.5e-6, 9e-4, 6e-4, 4e-4, 2.6e-4, 1.7e-4, 1.1e-4, 5.6e-5, 2.4e-5, 1e-5, 4.3e-6]
    assert Mechanics.stalled(plateau)
    assert not Mechanics.stalled(linear)
    assert not Mechanics.stalled(plateau[:10])  # before STALL_IT iterations
    assert not Mechanics.stalled(plateau[:10] + [9e-10])  # converging


# ----------------------------------------------------------------------- reuse of the factors
#: residual norms of one load level of the reference chain (k = 1.7, n = 4, λ 1.9 → 2.0) on the
#: factors of the accepted state at λ = 1.9, measured: a chord iteration, no factorisation
_CHORD_TRACE = [8.7e-02, 8.4e-03, 3.8e-04, 1.5e-05, 8.5e-07, 7.9e-08, 9.3e-09, 1.2e-09,
                1.6e-10, 2.3e-11]


def test_newton_keeps_factors_while_they_are_cheaper_than_new_ones():
    """The rule behind each reuse: at the measured chord rates of the reference chain (0.05–0.2
    per iteration) the old factors reach the tolerance in fewer iterations than a
    factorisation (worth FACTOR_COST = 12) and the fresh iterations would cost; a slow rate, a
    rising or NaN residual, or too few iterations left call for new factors."""
    keep = Mechanics.keep_factors
    target = 1e-9 * _CHORD_TRACE[0]
    for it in range(1, len(_CHORD_TRACE) - 1):
        assert keep(_CHORD_TRACE[it], _CHORD_TRACE[it - 1], target, 25 - it), it
    # rate 0.6 from 1e-2 to 1e-10: 36 iterations against 12 + 4
    assert not keep(6e-3, 1e-2, 1e-10, 24)
    # rate 0.3 would do it in 15.3 iterations (12 + 3.3 fresh: kept), but only 10 are left
    assert keep(3e-3, 1e-2, 3e-11, 24)
    assert not keep(3e-3, 1e-2, 3e-11, 10)
    assert not keep(1.1e-2, 1e-2, 1e-10, 24)
    assert not keep(float("nan"), 1e-2, 1e-10, 24)
    assert keep(1e-11, 1e-2, 1e-10, 0)  # converged: nothing to decide


def test_a_step_is_easy_by_its_factorisations_when_they_are_counted():
    """Δλ doubles after two easy steps. With factors reused across iterations and load levels
    the iteration count says little; an attempt that converged on at most one factorisation is
    easy. Where factorisations are not counted the old rule (≤ 4 iterations) holds."""
    assert _easy(NewtonOutcome(True, 10, 1e-12, "converged", factorisations=0))
    assert _easy(NewtonOutcome(True, 6, 1e-12, "converged", factorisations=1))
    assert not _easy(NewtonOutcome(True, 4, 1e-12, "converged", factorisations=2))
    assert _easy(NewtonOutcome(True, 4, 1e-12, "converged"))
    assert not _easy(NewtonOutcome(True, 5, 1e-12, "converged"))
