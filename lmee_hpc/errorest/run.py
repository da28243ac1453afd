"""How a run gets its error estimate: the quantity, the method, and the two-level estimate.

Every stored run says how its ``error_estimate`` was obtained, in ``error_method``:

* ``"richardson"``: the run is a level of a convergence study (a job with ``convergence``, three
  or more levels). When the study's last level is stored, :mod:`lmee_hpc.store.studies` extrapolates
  the stored levels with :func:`~lmee_hpc.report.accuracy.richardson` (observed order) and writes
  ``|f_i − f∞|`` into every level, in the same transaction.
* ``"two_level(p=2)"``: a two-level estimate with the assumed order p (:data:`FORMAL_ORDER`),
  either from a two-level study or because the scene asked for it
  (``outputs.error_estimate: two_level``, see :func:`two_level`). A run inside a convergence
  study never makes its own coarse solve: the study wins (``JobSpec.expand`` drops the option).
* ``"<method>-refused: <code>"``: the estimator refused (``code`` is
  :attr:`~lmee_hpc.report.accuracy.Richardson.code`, e.g. ``non-monotone``,
  ``order-out-of-range``, ``no-difference``); ``error_estimate`` is NULL.
* ``"two_level-failed: <FAILURE_CLASS>"``: the coarse solve of a two-level estimate failed (the
  run itself stands); ``error_estimate`` is NULL.
* NULL (shown ``none``): no estimate was asked for, the study is not complete yet, or the
  sample does not percolate (Ω = ∞: nothing to estimate).

The long reason and the numbers behind an estimate (levels, values, order, limit) are in the
result record's ``error_detail``.

The quantity (:func:`quantity`): ΔΩ/Ω0 at λ_max (dimensionless); for λ_max = 1 scenes, which have
no load step, Ω0 in ohm. ``error_estimate`` carries the unit of that quantity.

This module imports NumPy only (through the estimator); :func:`two_level` is handed the solver
function by the pipeline, so nothing here imports DOLFINx.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any, Callable, Sequence

from .extrapolation import Richardson, richardson

if TYPE_CHECKING:  # pragma: no cover
    from ..result import RunResult
    from ..spec.scene import SceneSpec

#: Order assumed by every two-level estimate. The resistance is computed from P2 potentials on a
#: straight-sided (P1) tetrahedral geometry: the potential's own energy error is O(h⁴), but the
#: faceted LM surface is O(h²) away from the true sphere/cylinder surface, so the geometry error
#: of Ω0 — and of ΔΩ/Ω0 through the P2/P1 mechanics (energy error O(h²)) — is O(h²) once the
#: meshes are asymptotic. The three-level studies of docs/theory/accuracy.md observed
#: p ≈ 1.3–1.9 for Ω0 where they were asymptotic at all, so p = 2 can under-estimate the error
#: by up to about (2² − 1)/(2^1.3 − 1) ≈ 2: an order of magnitude, not a bound.
FORMAL_ORDER = 2.0

#: Coarsening factor of the two-level estimate's second mesh (its h is COARSEN × h).
COARSEN = 2.0

#: Width of the ``error_method`` column (``results.error_method``, VARCHAR(40)).
METHOD_WIDTH = 40


def two_level_method(order: float = FORMAL_ORDER) -> str:
    """The method label of a two-level estimate with assumed order ``order``."""
    return f"two_level(p={order:g})"


def method_label(base: str, est: Richardson | None = None, failure: str | None = None) -> str:
    """``base``, ``base-refused: <code>`` or ``base-failed: <class>``, cut to the column width."""
    if failure is not None:
        label = f"{base.split('(')[0]}-failed: {failure}"
    elif est is not None and not est.ok:
        label = f"{base}-refused: {est.code or 'refused'}"
    else:
        label = base
    return label[:METHOD_WIDTH]


def quantity(lambda_max: float | None) -> str:
    """Name of the estimated quantity: ``dR_at_lambda_max``, or ``omega0`` when λ_max = 1."""
    return "omega0" if lambda_max is None or lambda_max == 1.0 else "dR_at_lambda_max"


def estimate(h: Sequence[float], values: Sequence[float | None], n_planned: int | None = None
             ) -> tuple[Richardson, str]:
    """Error estimate of every level of a study from the levels' mesh sizes and values.

    Args:
        h: mesh size of each level (``mesh.h``, in R).
        values: the quantity on each level (None: missing, refused).
        n_planned: the study's planned number of levels; 2 selects the two-level estimate with
            :data:`FORMAL_ORDER`, otherwise the observed-order Richardson extrapolation.

    Returns:
        (the estimator's outcome, the ``error_method`` label).
    """
    two = n_planned == 2 or len(h) == 2
    base = two_level_method() if two else "richardson"
    if any(v is None for v in values):
        est = Richardson(ok=False, reason="the quantity is missing on some level",
                         code="missing-value", errors=[None] * len(values), h=list(h),
                         values=[math.nan if v is None else v for v in values])
    else:
        est = richardson(h, values, formal_order=FORMAL_ORDER if two else None)
    return est, method_label(base, est)


def detail(est: Richardson, name: str, **extra: Any) -> dict[str, Any]:
    """The record's ``error_detail``: what was estimated, from what, and why not."""
    d = {"quantity": name, "method": est.method, "order": est.order, "limit": est.limit,
         "h": est.h, "values": est.values, "errors": est.errors, "reason": est.reason}
    d.update(extra)
    return {k: _finite(v) for k, v in d.items()}


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def _value(result: "RunResult", name: str) -> float | None:
    v = getattr(result, name)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def two_level(spec: "SceneSpec", scene, comm, result: "RunResult",
              solve: Callable[..., "RunResult"]) -> "RunResult":
    """Attach a two-level error estimate to ``result`` when ``spec.outputs.error_estimate`` asks.

    Solves the same scene (the geometry already built) again on a coarser mesh, h_c = 2h, and
    sets ``error_estimate = |f_h − f∞| = |f_h − f_2h|/(2^p − 1)`` with p = :data:`FORMAL_ORDER`
    (two-level Richardson), ``error_method = "two_level(p=2)"``. The far-field size h_far is kept
    (only raised to h_c where it would be finer than the surface size, so the size field still
    grows away from the LM): the convergence studies whose orders justify p refine h alone with
    h_far fixed (``JobSpec.expand``), and the resistance lives on the LM mesh, which h sets. The
    coarse solve's wall time is ``timings["error_estimate"]`` and is included in
    ``timings["total"]`` / ``wall_time_s``, so error against cost stays visible.

    Refused (``error_method = "two_level(p=2)-refused: <code>"``, no number) when both levels
    give the same value (``no-difference``), or when the coarse mesh has no fewer dofs than the
    run's (``not-coarser``: for h ≳ 0.5 R the mesh is set by the neck refinement and h_far, not
    by h). A failed coarse solve leaves the run as it is, with ``error_method =
    "two_level-failed: <class>"``. Collective over ``comm`` (the coarse solve is). No-op unless
    asked.

    Args:
        spec: the run's scene spec.
        scene: the built geometry (:class:`~lmee_hpc.geometry.scene.Scene`).
        comm: the run's communicator.
        result: the fine run's result (modified in place and returned).
        solve: ``solve_scene(spec, scene, comm, timings=...)`` of the pipeline.
    """
    from ..errors import Cancelled, LmeeError

    if getattr(spec.outputs, "error_estimate", "none") != "two_level":
        return result
    name = quantity(result.lambda_max)
    base = two_level_method()
    mesh = spec.mesh
    h_c = COARSEN * mesh.h
    coarse_mesh = mesh.model_copy(update={"h": h_c, "h_far": max(mesh.h_far, h_c)})
    budget = spec.solver.timeout_s
    remaining = None if budget is None else budget - result.wall_time_s
    t0 = time.perf_counter()
    extra: dict[str, Any] = {"h_far": [mesh.h_far, coarse_mesh.h_far]}
    try:
        if remaining is not None and remaining <= 0:
            from ..errors import RunTimeout
            raise RunTimeout("no time left in solver.timeout_s for the coarse solve")
        coarse_spec = spec.model_copy(update={
            "mesh": coarse_mesh,
            "outputs": spec.outputs.model_copy(update={"fields": False,
                                                       "error_estimate": "none"}),
            "solver": spec.solver.model_copy(update={"timeout_s": remaining})})
        coarse = solve(coarse_spec, scene, comm, timings={})
    except Cancelled:
        raise
    except LmeeError as exc:
        seconds = time.perf_counter() - t0
        est = Richardson(ok=False, reason=f"coarse solve at h = {h_c:g} R failed: {exc}",
                         code=exc.failure_class, errors=[None, None], h=[mesh.h, h_c],
                         values=[_value(result, name), math.nan])
        result.error_method = method_label(base, failure=exc.failure_class)
        result.error_detail = detail(est, name, coarse_wall_time_s=seconds, **extra)
        result.warnings.append(f"two-level error estimate: {est.reason}")
        _add_time(result, seconds)
        return result
    seconds = time.perf_counter() - t0
    values = [_num(_value(result, name)), _num(_value(coarse, name))]
    n_fine, n_coarse = sum(result.dofs.values()), sum(coarse.dofs.values())
    if n_coarse >= n_fine:
        est = Richardson(ok=False, code="not-coarser", errors=[None, None], h=[mesh.h, h_c],
                         values=values,
                         reason=f"the mesh at h = {h_c:g} R has {n_coarse} dofs, not fewer than "
                                f"the run's {n_fine}: h no longer sets the mesh (neck refinement "
                                f"and h_far do), so the difference would be mesh noise")
    else:
        est = richardson([mesh.h, h_c], values, formal_order=FORMAL_ORDER)
    result.error_estimate = est.errors[0] if est.ok else None
    result.error_method = method_label(base, est)
    result.error_detail = detail(est, name, coarse_wall_time_s=seconds,
                                 coarse_dofs=dict(coarse.dofs), coarse_cells=coarse.cells, **extra)
    if not est.ok:
        result.warnings.append(f"two-level error estimate refused: {est.reason}")
    _add_time(result, seconds)
    return result


def _num(v: float | None) -> float:
    return math.nan if v is None else v


def _add_time(result: "RunResult", seconds: float) -> None:
    result.timings["error_estimate"] = seconds
    result.timings["total"] = result.timings.get("total", result.wall_time_s) + seconds
    result.wall_time_s = result.timings["total"]


__all__ = ["COARSEN", "FORMAL_ORDER", "METHOD_WIDTH", "detail", "estimate", "method_label",
           "quantity", "two_level", "two_level_method"]
