"""How a run gets its error estimates: the quantities, the methods, and the two-level estimate.

Every stored run that asked for an estimate, or is a level of a convergence study, carries one
estimate per quantity in its record's ``errors`` (:data:`QUANTITIES`: Ω0 in ohm, ΔΩ/Ω0 at λ_max,
the gauge factor G; each ``{value, error, method, order, limit, uncertainty, nested, reason}``),
and the headline one (:func:`quantity`: ΔΩ/Ω0 at λ_max, or Ω0 for λ_max = 1) in the columns
``error_estimate`` and ``error_method``. The methods:

* ``"richardson"``: the run is a level of a convergence study of three levels. When the study's
  last level is stored, :mod:`lmee_hpc.store.studies` extrapolates the stored levels with
  :func:`~lmee_hpc.errorest.extrapolation.richardson` (observed order) and writes ``|f_i − f∞|``
  into every level, in the same transaction.
* ``"least_squares"``: a study of four or more levels, fitted by
  :func:`~lmee_hpc.errorest.extrapolation.least_squares`; ``uncertainty`` is the standard error
  of f∞ from the fit's residual.
* ``"two_level(p=…)"``: a two-level estimate with an assumed order p (:data:`FORMAL_ORDER`),
  from a two-level study or because the scene asked for it (``outputs.error_estimate:
  two_level``, see :func:`two_level`). ``"two_level_nested(p=…)"``: the same from a nested
  pair (the run's mesh has ``mesh.refine ≥ 1``; its coarse level is the same mesh refined once
  less). A run inside a convergence study never makes its own coarse solve: the study wins
  (``JobSpec.expand`` drops the option).
* ``"<method>-refused: <code>"``: the estimator refused (``code`` is
  :attr:`~lmee_hpc.errorest.extrapolation.Richardson.code`, e.g. ``non-monotone``,
  ``order-out-of-range``, ``no-difference``); no number.
* ``"two_level-failed: <FAILURE_CLASS>"``: the coarse solve of a two-level estimate failed (the
  run itself stands); no number. A nested two-level estimate without a number is labelled
  ``"nested-refused: <code>"`` or ``"nested-failed: <FAILURE_CLASS>"``.
* NULL (shown ``none``): no estimate was asked for, the study is not complete yet, or the
  sample does not percolate (Ω = ∞: nothing to estimate).

The long reason and the numbers behind the headline estimate (levels, values, order, limit) are
in the record's ``error_detail``.

This module imports NumPy only (through the estimators); :func:`two_level` is handed the solver
function by the pipeline, so nothing here imports DOLFINx.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any, Callable, Sequence

from .extrapolation import Richardson, extrapolate, richardson

if TYPE_CHECKING:  # pragma: no cover
    from ..result import RunResult
    from ..spec.scene import SceneSpec

#: The estimated quantities (result attributes) and their units.
QUANTITIES = {"omega0": "ohm", "dR_at_lambda_max": "1", "gauge_factor": "1"}

#: Order assumed by every two-level estimate. The resistance is computed from P2 potentials on a
#: straight-sided (P1) tetrahedral geometry: the potential's own energy error is O(h⁴), but the
#: faceted LM surface is O(h²) away from the true sphere/cylinder surface, so the geometry error
#: of Ω0 — and of ΔΩ/Ω0 and G through the P2/P1 mechanics (energy error O(h²)) — is O(h²) once
#: the meshes are asymptotic. Nested studies of the reference scenes observe p ≈ 2 for all three
#: (docs/accuracy.md); where the order is lower the two-level number under-estimates the error,
#: by (2² − 1)/(2^p − 1) (≈ 2 at p = 1.3): an order of magnitude, not a bound.
FORMAL_ORDER = 2.0

#: Coarsening factor of the two-level estimate's second mesh (its h is COARSEN × h).
COARSEN = 2.0

#: Width of the ``error_method`` column (``results.error_method``, VARCHAR(40)).
METHOD_WIDTH = 40


def two_level_method(order: float = FORMAL_ORDER, nested: bool = False) -> str:
    """The method label of a two-level estimate with assumed order ``order``."""
    return f"two_level{'_nested' if nested else ''}(p={order:g})"


def study_method(n_levels: int, order: float = FORMAL_ORDER, nested: bool = False) -> str:
    """The method label of a study of ``n_levels`` levels (before any refusal)."""
    if n_levels == 2:
        return two_level_method(order, nested)
    return "least_squares" if n_levels >= 4 else "richardson"


def method_label(base: str, est: Richardson | None = None, failure: str | None = None) -> str:
    """``base``, ``base-refused: <code>`` or ``<method>-failed: <class>``, cut to the column
    width. A nested two-level estimate that has no number is labelled ``nested-refused: …`` /
    ``nested-failed: …`` (its full name and the code would not fit the column)."""
    head = "nested" if base.startswith("two_level_nested") else None
    if failure is not None:
        label = f"{head or base.split('(')[0]}-failed: {failure}"
    elif est is not None and not est.ok:
        label = f"{head or base}-refused: {est.code or 'refused'}"
    else:
        label = base
    return label[:METHOD_WIDTH]


def quantity(lambda_max: float | None) -> str:
    """Name of the headline quantity: ``dR_at_lambda_max``, or ``omega0`` when λ_max = 1."""
    return "omega0" if lambda_max is None or lambda_max == 1.0 else "dR_at_lambda_max"


def estimate(h: Sequence[float], values: Sequence[float | None], n_planned: int | None = None,
             nested: bool = False) -> tuple[Richardson, str]:
    """Error estimate of every level of a study from the levels' mesh sizes and values.

    Args:
        h: mesh size of each level (``mesh.h``, or ``mesh.h``/2^refine for nested levels, in R).
        values: the quantity on each level (None: missing, refused).
        n_planned: the study's planned number of levels; 2 selects the two-level estimate with
            :data:`FORMAL_ORDER`, 3 the observed-order Richardson extrapolation, 4 or more the
            least-squares fit.
        nested: the levels refine one mesh (labels a two-level estimate ``two_level_nested``).

    Returns:
        (the estimator's outcome, the ``error_method`` label).
    """
    n = len(h) if n_planned is None else min(n_planned, len(h))
    base = study_method(2 if (n_planned == 2 or len(h) == 2) else n, nested=nested)
    if any(v is None for v in values):
        est = Richardson(ok=False, reason="the quantity is missing on some level",
                         code="missing-value", errors=[None] * len(values), h=list(h),
                         values=[math.nan if v is None else v for v in values])
    elif n_planned == 2 or len(h) == 2:
        est = richardson(h, values, formal_order=FORMAL_ORDER)
    else:
        est = extrapolate(h, values)
    return est, method_label(base, est)


def entry(est: Richardson, label: str, i: int, nested: bool = False, **extra: Any
          ) -> dict[str, Any]:
    """The record's per-quantity estimate of level ``i``: value, error and how they were had."""
    d = {"value": est.values[i] if i < len(est.values) else None,
         "error": est.errors[i] if est.ok and i < len(est.errors) else None,
         "method": label, "order": est.order, "limit": est.limit,
         "uncertainty": est.uncertainty, "nested": nested, "reason": est.reason,
         "h": est.h, "values": est.values}
    d.update(extra)
    return {k: _finite(v) for k, v in d.items()}


def estimate_all(h: Sequence[float], rows: Sequence[Any], n_planned: int | None = None,
                 nested: bool = False) -> dict[str, tuple[Richardson, str]]:
    """:func:`estimate` of every quantity of :data:`QUANTITIES` (rows: objects or dicts with
    those attributes, one per level in the order of ``h``). G is left out when no level has it
    (λ_max = 1 scenes)."""
    out = {}
    for name in QUANTITIES:
        vals = [_get(r, name) for r in rows]
        if name != "omega0" and all(v is None for v in vals):
            continue
        if name == "dR_at_lambda_max" and all(v == 0.0 for v in vals):
            continue  # λ_max = 1: no load step
        out[name] = estimate(h, vals, n_planned, nested)
    return out


def _get(row: Any, name: str) -> float | None:
    v = row.get(name) if isinstance(row, dict) else getattr(row, name, None)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) \
        and math.isfinite(v) else None


def detail(est: Richardson, name: str, **extra: Any) -> dict[str, Any]:
    """The record's ``error_detail``: what was estimated, from what, and why not."""
    d = {"quantity": name, "method": est.method, "order": est.order, "limit": est.limit,
         "h": est.h, "values": est.values, "errors": est.errors, "reason": est.reason,
         "uncertainty": est.uncertainty}
    d.update(extra)
    return {k: _finite(v) for k, v in d.items()}


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def two_level(spec: "SceneSpec", scene, comm, result: "RunResult",
              solve: Callable[..., "RunResult"]) -> "RunResult":
    """Attach two-level error estimates to ``result`` when ``spec.outputs.error_estimate`` asks.

    Solves the same scene (the geometry already built) again on a coarser mesh and sets, for
    each quantity f of :data:`QUANTITIES`, the error ``|f_h − f∞| = |f_h − f_2h|/(2^p − 1)``
    with p = :data:`FORMAL_ORDER` (two-level Richardson) in ``result.errors``; the headline
    quantity also in ``error_estimate`` / ``error_method``. The coarse mesh:

    * **nested** (``mesh.refine ≥ 1``): the run's own gmsh mesh refined once less, so the two
      levels are nested and their ratio is exactly 2 (method ``two_level_nested(p=2)``). This
      is the estimate to use: its difference is discretisation error, not mesh noise.
    * **remeshed** (``mesh.refine = 0``): a new gmsh mesh with h_c = 2h. The far-field size
      h_far is kept (only raised to h_c where it would be finer than the surface size, so the
      size field still grows away from the LM). The difference then carries the mesh
      generator's noise, and the far field is not coarsened at all: ΔΩ/Ω0 and G, which the
      mechanics of the whole elastomer set, can be badly under-estimated (docs/accuracy.md).

    The coarse solve's wall time is ``timings["error_estimate"]`` and is included in
    ``timings["total"]`` / ``wall_time_s``, so error against cost stays visible.

    Refused per quantity (``…-refused: <code>``, no number) when both levels give the same value
    (``no-difference``), or when a remeshed coarse mesh has no fewer dofs than the run's
    (``not-coarser``: for h ≳ 0.5 R the mesh is set by the neck refinement and h_far, not by h).
    A failed coarse solve leaves the run as it is, with ``two_level-failed: <class>``.
    Collective over ``comm`` (the coarse solve is). No-op unless asked.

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
    mesh = spec.mesh
    nested = mesh.refine >= 1
    base = two_level_method(nested=nested)
    h_f = mesh.h_effective
    h_c = COARSEN * h_f
    if nested:
        # the same base mesh: the rim cap of the refined run, also on its coarse level
        coarse_mesh = mesh.model_copy(update={"refine": mesh.refine - 1,
                                              "rim_size": mesh.rim_cap})
        extra: dict[str, Any] = {"refine": [mesh.refine, mesh.refine - 1]}
    else:
        coarse_mesh = mesh.model_copy(update={"h": h_c, "h_far": max(mesh.h_far, h_c)})
        extra = {"h_far": [mesh.h_far, coarse_mesh.h_far]}
    budget = spec.solver.timeout_s
    remaining = None if budget is None else budget - result.wall_time_s
    t0 = time.perf_counter()
    try:
        if remaining is not None and remaining <= 0:
            from ..errors import RunTimeout
            raise RunTimeout("no time left in solver.timeout_s for the coarse solve")
        coarse_spec = spec.model_copy(update={
            "mesh": coarse_mesh,
            "outputs": spec.outputs.model_copy(update={"fields": False, "error_estimate": "none",
                                                       "resistance_bounds": False}),
            "solver": spec.solver.model_copy(update={"timeout_s": remaining})})
        coarse = solve(coarse_spec, scene, comm, timings={})
    except Cancelled:
        raise
    except LmeeError as exc:
        seconds = time.perf_counter() - t0
        label = method_label(base, failure=exc.failure_class)
        for q in _quantities(result):
            est = Richardson(ok=False, reason=f"coarse solve at h = {h_c:g} R failed: {exc}",
                             code=exc.failure_class, errors=[None, None], h=[h_f, h_c],
                             values=[_num(_get(result, q)), math.nan])
            result.errors[q] = entry(est, label, 0, nested=nested)
            if q == name:
                result.error_method = label
                result.error_detail = detail(est, name, coarse_wall_time_s=seconds, **extra)
        result.warnings.append(f"two-level error estimate: coarse solve at h = {h_c:g} R "
                               f"failed: {exc}")
        _add_time(result, seconds)
        return result
    seconds = time.perf_counter() - t0
    n_fine, n_coarse = sum(result.dofs.values()), sum(coarse.dofs.values())
    refused = []
    for q in _quantities(result):
        values = [_num(_get(result, q)), _num(_get(coarse, q))]
        if not nested and n_coarse >= n_fine:
            est = Richardson(ok=False, code="not-coarser", errors=[None, None], h=[h_f, h_c],
                             values=values,
                             reason=f"the mesh at h = {h_c:g} R has {n_coarse} dofs, not fewer "
                                    f"than the run's {n_fine}: h no longer sets the mesh (neck "
                                    f"refinement and h_far do), so the difference would be "
                                    f"mesh noise")
        else:
            est = richardson([h_f, h_c], values, formal_order=FORMAL_ORDER)
        label = method_label(base, est)
        result.errors[q] = entry(est, label, 0, nested=nested)
        if not est.ok:
            refused.append(f"{q}: {est.reason}")
        if q == name:
            result.error_estimate = est.errors[0] if est.ok else None
            result.error_method = label
            result.error_detail = detail(est, name, coarse_wall_time_s=seconds,
                                         coarse_dofs=dict(coarse.dofs), coarse_cells=coarse.cells,
                                         nested=nested, **extra)
    if refused:
        result.warnings.append("two-level error estimate refused for " + "; ".join(refused))
    _add_time(result, seconds)
    return result


def _quantities(result: "RunResult") -> list[str]:
    """The quantities a result can be estimated for (G needs a load step)."""
    if result.lambda_max is None or result.lambda_max == 1.0:
        return ["omega0"]
    return list(QUANTITIES)


def _num(v: float | None) -> float:
    return math.nan if v is None else v


def _add_time(result: "RunResult", seconds: float) -> None:
    result.timings["error_estimate"] = seconds
    result.timings["total"] = result.timings.get("total", result.wall_time_s) + seconds
    result.wall_time_s = result.timings["total"]


__all__ = ["COARSEN", "FORMAL_ORDER", "METHOD_WIDTH", "QUANTITIES", "detail", "entry",
           "estimate", "estimate_all", "method_label", "quantity", "study_method", "two_level",
           "two_level_method"]
