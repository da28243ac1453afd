"""Candidates: from free-parameter values to a validated run, or a reason it is infeasible.

A candidate is checked with the same code a run uses before it reaches the mesher: the strict
scene validation (k < 2 and every other field range), the submit-time fillet check, and the
geometry builder (degenerate overlap, a path between the end faces, the near-tangent rule). The
optimisation's :class:`~lmee_hpc.optimize.spec.Constraints` then decide whether a geometry that
built is acceptable. Pure geometry (NumPy): no gmsh, no DOLFINx.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from .. import RESULT_FORMAT_VERSION
from ..errors import GeometryInvalid, SpecInvalid
from ..spec.job import (RunPlan, canonical_json, family_params, run_id_of,
                        validate_scene)
from .spec import OptimizeSpec


@dataclass(frozen=True)
class Checked:
    """The outcome of checking one candidate.

    Attributes:
        values: free-parameter key → value (rounded as queued).
        plan: the run to queue (None when infeasible).
        reason: why the candidate is infeasible (None when feasible).
    """

    values: dict[str, float]
    plan: RunPlan | None
    reason: str | None = None

    @property
    def feasible(self) -> bool:
        return self.plan is not None


def round_value(spec: OptimizeSpec, key: str, x: float) -> float | int:
    """A proposed value as it is queued: integers exact, floats to the spec's significant
    digits (so a value reads well and a re-proposed point has the same run id)."""
    if spec.is_int(key):
        return int(round(x))
    return float(f"{x:.{spec.optimizer.significant_digits}g}")


def check(spec: OptimizeSpec, values: dict[str, float]) -> Checked:
    """Validate a candidate and build its run plan, or say why it is infeasible."""
    values = {k: round_value(spec, k, v) for k, v in values.items()}
    doc = json.loads(json.dumps(spec.scene_document()))
    paths = spec.paths()
    for key, v in values.items():
        doc[paths[key][0]][paths[key][1]] = v
    try:
        scene = validate_scene(doc)
    except SpecInvalid as exc:
        return Checked(values, None, f"spec: {exc.message.splitlines()[0]}")
    from ..geometry import build_scene

    try:
        built = build_scene(scene.geometry)
    except GeometryInvalid as exc:
        return Checked(values, None, f"geometry: {exc.message}")
    reason = _constraint_violation(spec, built)
    if reason:
        return Checked(values, None, reason)
    params = family_params(scene)
    names = spec.names()
    for key, v in values.items():
        params[names[key]] = v
    canon = canonical_json(scene.model_dump(mode="json"))
    return Checked(values, RunPlan(index=0, scene=scene, params=params, canonical=canon,
                                   run_id=run_id_of(canon),
                                   result_format=RESULT_FORMAT_VERSION))


def _constraint_violation(spec: OptimizeSpec, built: Any) -> str | None:
    c = spec.constraints
    adjusted = list(getattr(built, "adjusted", ()) or ())
    if c.adjusted_pairs == "forbid" and adjusted:
        p = adjusted[0]
        return (f"near-tangent rule moved {len(adjusted)} pair(s) (droplets {p.i} and {p.j}: "
                f"{p.distance_before:.4g} R → {p.distance_after:.4g} R); constraints."
                f"adjusted_pairs is 'forbid'")
    if not getattr(built, "percolates", True) or built.path is None:
        return None if built.family == "cylinder" else "geometry: no conducting path"
    if c.min_neck > 0 and built.path.neck_radii:
        a = min(built.path.neck_radii)
        if a < c.min_neck:
            return f"neck radius {a:.4g} R on the path is below constraints.min_neck = {c.min_neck} R"
    return None
