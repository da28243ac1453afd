"""Adaptive load stepping: reach every requested λ, never accept an unconverged state.

From the last accepted λ the stepper tries the whole way to the next reported λ. A failed attempt
(Newton not converged, NaN, linear-solver failure, or det F ≤ 0 anywhere) restores the last
accepted state and halves Δλ; after two easy successes in a row Δλ doubles again (never past the
next reported λ). When Δλ would fall below ``min_increment`` or the halvings of one step exceed
``max_cutbacks`` the run fails with a classified error naming λ.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from ..errors import ElementInverted, LinearSolverFailed, NewtonDiverged, RunTimeout


@dataclass
class StepStats:
    lam: float
    newton_iterations: int
    cutbacks: int
    substeps: int


def _rims(mech) -> tuple:
    return getattr(getattr(mech, "ms", None), "rims", ()) or ()


def _all_rounded(mech) -> bool:
    """Whether the meshed scene has necks and every one that can take a rim is rounded: a neck
    left sharp by the rim plan (a shallow crease, or no room for a rim) carries its reason, one
    sharp by ``mesh.neck_fillet: 0`` has none."""
    rims = _rims(mech)
    return bool(rims) and all(r.rho > 0.0 or getattr(r, "reason", "") for r in rims)


def _sharp_by_plan(mech) -> int:
    return sum(1 for r in _rims(mech) if r.rho <= 0.0 and getattr(r, "reason", ""))


def _remedies(mech) -> str:
    """What to change when cells fold: sharp necks first; where every neck is already rounded,
    the cells at the necks or the stretch."""
    if _all_rounded(mech):
        n = _sharp_by_plan(mech)
        what = ("every neck is rounded already" if not n else
                f"every neck that can take a rim is rounded already ({n} cannot: neck_rims "
                "says why)")
        return (f"{what}: refine the mesh at the necks (mesh.neck_refinement, or a smaller "
                "mesh.h) or lower lambda_max")
    return ("round the necks (mesh.neck_fillet), refine the mesh at necks "
            "(mesh.neck_refinement) or lower lambda_max")


def _attempt_detail(out) -> str:
    """The residual norms of the last failed attempt, and MUMPS's null pivots if it found any
    (a Jacobian that is numerically singular in those directions: Newton's corrections miss
    them, and the residual stops falling; a bifurcation or limit point of the path)."""
    text = f"; residuals {out.trace()}" if len(getattr(out, "residuals", ())) > 1 else ""
    n = getattr(out, "null_pivots", None)
    if n:
        text += (f"; MUMPS found {n} null pivot(s) in its last factorisation: the tangent "
                 f"stiffness is singular in {n} direction(s) there")
    return text


def _easy(out) -> bool:
    """Whether a converged attempt was well inside Newton's basin: it needed at most one
    factorisation (with factors reused while they pay, the iteration count says little), or,
    where factorisations are not counted, at most 4 iterations. Two easy steps in a row double
    the increment."""
    n = getattr(out, "factorisations", None)
    return n <= 1 if n is not None else out.iterations <= 4


def _can_detach(mech) -> bool:
    return (bool(getattr(mech, "cavity", False)) and getattr(mech, "lm_remesh", False)
            and not getattr(mech, "lm_detached", True))


def advance(mech, lam_from: float, lam_to: float, history: list[float], *, min_increment: float,
            max_cutbacks: int, deadline: float | None = None, check=None) -> StepStats:
    """Drive ``mech`` from the accepted state at ``lam_from`` to ``lam_to`` (collective).

    ``history`` holds the accepted λ values so far (for the predictor) and is extended in place.
    ``check``, if given, is called before every attempt (a worker raises from it when its run
    was cancelled or its lease lost, so a step with many cut-backs does not keep a dead run
    going).
    """
    lam = lam_from
    dlam = lam_to - lam_from
    its = cut = sub = 0
    easy = 0
    last_reason = ""
    fold = None
    while abs(lam_to - lam) > 1e-14 * max(1.0, abs(lam_to)):
        if deadline is not None and time.monotonic() > deadline:
            raise RunTimeout(f"wall-time budget exhausted at λ = {lam:.6g}", lam=lam)
        if check is not None:
            check()
        if abs(dlam) > abs(lam_to - lam):
            dlam = lam_to - lam
        target = lam + dlam
        prev2 = history[-2] if len(history) >= 2 else None
        mech.set_stretch(target)
        mech.initial_guess(target, history[-1], prev2)  # with the new grip values
        out = mech.newton()
        its += out.iterations
        inverted = False
        if out.converged:
            inverted = mech.min_det_f() <= 0.0
            if inverted:
                fold = mech.fold_site()  # of the last folded attempt, before it is undone
            if inverted and _can_detach(mech) and fold["phase"] == "liquid metal":
                # only the LM cells' map folds, the elastomer is sound: as where the extension
                # cannot follow, the LM interior leaves the mechanics and the electrostatics is
                # remeshed (Mechanics.detach_lm)
                mech.detach_lm()
                inverted = mech.min_det_f() <= 0.0
        if out.converged and not inverted:
            mech.accept()
            history.append(target)
            lam = target
            sub += 1
            easy = easy + 1 if _easy(out) else 0
            if easy >= 2:
                dlam *= 2.0
                easy = 0
            continue
        # failed attempt: back to the last accepted state, halve the increment
        last_reason = "inverted" if inverted else out.reason
        mech.restore()
        cut += 1
        easy = 0
        dlam *= 0.5
        if abs(dlam) < min_increment or cut > max_cutbacks:
            where = f"λ = {lam + 2 * dlam:.6g} (last accepted λ = {lam:.6g}, Δλ = {2 * dlam:.3g})"
            if last_reason == "inverted":
                site = ""
                if fold is not None and fold["at"] is not None:
                    at = ", ".join(f"{c + 0.0:.3f}" for c in fold["at"])
                    site = (f" (the most folded cell, det F = {fold['det_f']:.3g}, is in the "
                            f"{fold['phase']} at ({at}) R of the reference state)")
                raise ElementInverted(f"det F ≤ 0 in a converged state at {where}: elements "
                                      f"fold{site}; {_remedies(mech)}", lam=lam,
                                      **({"fold_site": fold} if fold is not None else {}))
            if last_reason == "extension":
                raise ElementInverted(f"the mechanics converged but the liquid-metal mesh cannot "
                                      f"follow its boundary without folding at {where}: "
                                      f"{_remedies(mech)}", lam=lam)
            if last_reason == "linear_solver":
                if getattr(mech, "solver_options", {}).get("mechanics") == "iterative":
                    what, hint = ("FGMRES + field-split AMG did not converge",
                                  "; try solver.mechanics = direct (MUMPS) or more load steps")
                else:
                    what, hint = "MUMPS factorisation/solve failed", ""
                raise LinearSolverFailed(f"{what} at {where}{hint}", lam=lam)
            raise NewtonDiverged(f"Newton did not converge at {where} after {cut} cut-backs "
                                 f"(last: {last_reason}, residual {out.residual:.3g}"
                                 f"{_attempt_detail(out)}); the "
                                 "state is near a limit point or the neck creases are too "
                                 "coarse for this stretch: try "
                                 + ("" if _all_rounded(mech) else
                                    "rounded necks (mesh.neck_fillet), ")
                                 + "a finer neck mesh (mesh.neck_refinement), a lower lambda_max, "
                                 "or for soft_solid a larger lm_ratio", lam=lam,
                                 reason=last_reason)
    return StepStats(lam=lam, newton_iterations=its, cutbacks=cut, substeps=sub)
