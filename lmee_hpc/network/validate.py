"""The network model against the finite elements on the same scenes, and the error estimate a
network run takes from that comparison (``lmee network validate``).

**Comparison.** For every finished finite-element run (``solver.model: fem``) of the given jobs,
the same scene (its stored canonical spec: the same droplets, near-tangent rule and backbone) is
run again with the network model and the given law, in-process, and compared run by run:

* ΔΩ/Ω0 at each λ of :data:`LAMS` reached by both curves (each curve is interpolated linearly in
  λ, with the point (1, 0) that both have), as the difference network − FEM;
* Ω0, as the relative difference (Ω0,net − Ω0,FEM)/Ω0,FEM;
* G, as the difference G_net − G_FEM.

Per family of scenes :func:`summarise` keeps, for each of those, the number of runs, the mean
signed difference (the bias of the network), the RMS and the worst absolute difference, and the
range of droplet counts compared. Scenes that do not percolate, and finite-element runs that did
not finish (a loss of stability before λ_max), are not compared: the validation speaks for the
scenes the finite elements could solve.

**Error estimate of a network run** (:func:`model_error`). A network run whose law has a stored
validation on its family takes, per quantity, the RMS difference measured there as its error:
ΔΩ/Ω0 at λ_max from the RMS at the λ of :data:`LAMS` (linear in λ between them, through 0 at
λ = 1; beyond the last validated λ in proportion to λ − 1, and flagged ``extrapolated``), G from
the RMS of ΔG, Ω0 from the relative RMS. Where the law's own fit error propagated to the run
(:mod:`.model`) is larger, that is kept. The RMS difference includes everything the network
leaves out (affine centres, isolated-pair links, the neighbours of a neck) and the finite
elements' own discretisation error (a few per cent at the validation meshes): it is the measured
accuracy of the model on scenes like the validated ones, not a bound, and it says nothing of
scenes far outside them (a run records how many droplets it has against the validated range).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections import defaultdict
from typing import Any

import numpy as np

from .. import __version__

__all__ = ["LAMS", "compare", "latest_validation", "list_validations", "model_error",
           "save_validation", "summarise"]

#: The stretches at which ΔΩ/Ω0 is compared (those of the validation jobs' curves).
LAMS = (1.1, 1.2, 1.3, 1.4, 1.5)


def _interp(curve: list[tuple[float, float]], lam: float) -> float | None:
    """ΔΩ/Ω0 at ``lam`` from a curve [(λ, ΔΩ/Ω0)] (linear; (1, 0) prepended), None beyond it."""
    pts = [(1.0, 0.0)] + sorted(p for p in curve if p[0] > 1.0 and p[1] is not None)
    if lam > pts[-1][0] + 1e-9:
        return None
    lx, ly = zip(*pts)
    return float(np.interp(lam, lx, ly))


def compare(store, jobs: list[str], law: str) -> list[dict[str, Any]]:
    """One row per finished finite-element run of ``jobs``: the same scene with the network
    model and ``law`` ("affine" or a stored law id), and the differences (see the module
    docstring). The law is looked up in ``store``."""
    from sqlalchemy import select

    from ..spec.job import RunSpec
    from ..store.models import Run
    from ..store.query import curve_rows, query_rows
    from .model import run_network

    rows = [r for r in query_rows(store, jobs=jobs, states=["DONE"])
            if (r["params"] or {}).get("solver.model", "fem") == "fem"]
    with store.read() as s:
        scenes = dict(s.execute(select(Run.run_id, Run.scene).where(
            Run.run_id.in_([r["run_id"] for r in rows]))).all())
    curves: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for p in curve_rows(store, jobs=jobs, states=["DONE"]):
        curves[p["run_id"]].append((p["lambda"], p["dR"]))
    out, seen = [], set()
    for r in rows:
        sc = json.loads(scenes[r["run_id"]])
        if (sc.get("solver", {}).get("model", "fem") != "fem" or r.get("percolates") is False
                or r["run_id"] in seen):
            continue
        seen.add(r["run_id"])
        spec = RunSpec.model_validate({**sc, "solver": {**sc.get("solver", {}),
                                                        "model": "network", "link_law": law}})
        res = run_network(spec, store=store, validated=False)
        net_curve = [(st.lam, st.dR) for st in res.steps]
        row = {"run_id": r["run_id"], "job_id": r["job_id"], "job": r["job"],
               "family": r["family"], "law": law, "n_droplets": r["n_droplets"],
               "params": {k: v for k, v in (r["params"] or {}).items() if k != "solver.model"},
               "omega0_fem": r["omega0"], "omega0_net": res.omega0,
               "G_fem": r["gauge_factor"], "G_net": res.gauge_factor,
               "est": res.error_estimate, "t_fem_s": r["wall_time_s"],
               "t_net_s": res.wall_time_s, "dR_fem": {}, "dR_net": {}}
        for lam in LAMS:
            f, n = _interp(curves[r["run_id"]], lam), _interp(net_curve, lam)
            if f is not None and n is not None:
                row["dR_fem"][lam], row["dR_net"][lam] = f, n
        out.append(row)
    return out


def _moments(diffs: list[float]) -> dict[str, Any]:
    d = np.array([v for v in diffs if v is not None and math.isfinite(v)])
    if not len(d):
        return {"n": 0}
    return {"n": int(len(d)), "bias": float(d.mean()), "rms": float(np.sqrt(np.mean(d * d))),
            "worst": float(np.abs(d).max())}


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per family: the moments (n, bias = mean of network − FEM, rms, worst |·|) of ΔΩ/Ω0 at
    each λ of :data:`LAMS`, of Ω0 (relative) and of G; the compared runs and jobs."""
    fams: dict[str, list] = defaultdict(list)
    for r in rows:
        fams[r["family"]].append(r)
    out = {}
    for fam, g in sorted(fams.items()):
        dR = {f"{lam:g}": _moments([r["dR_net"][lam] - r["dR_fem"][lam] for r in g
                                    if lam in r["dR_fem"]]) for lam in LAMS}
        out[fam] = {
            "dR": {k: v for k, v in dR.items() if v["n"]},
            "omega0_rel": _moments([(r["omega0_net"] - r["omega0_fem"]) / r["omega0_fem"]
                                    for r in g if r["omega0_fem"] and r["omega0_net"]
                                    and math.isfinite(r["omega0_net"])]),
            "G": _moments([r["G_net"] - r["G_fem"] for r in g
                           if r["G_net"] is not None and r["G_fem"] is not None]),
            "droplets": [min(r["n_droplets"] for r in g), max(r["n_droplets"] for r in g)],
            "runs": sorted(r["run_id"] for r in g),
            "jobs": sorted({r["job_id"] for r in g}),
        }
    return out


def save_validation(store, law_id: str, family: str, stats: dict[str, Any]) -> str:
    """Store one family's summary for ``law_id`` (idempotent: the same content is one row);
    returns the validation's id."""
    from ..store.models import LawValidationRecord
    key = json.dumps({"law": law_id, "family": family, "stats": stats}, sort_keys=True)
    vid = hashlib.sha256(key.encode()).hexdigest()[:16]
    with store.write() as s:
        if s.get(LawValidationRecord, vid) is None:
            s.add(LawValidationRecord(
                validation_id=vid, law_id=law_id, family=family, n_runs=len(stats["runs"]),
                jobs=stats["jobs"], code_version=__version__, stats=stats,
                created_at=time.time()))
    return vid


def latest_validation(store, law_id: str, family: str) -> dict[str, Any] | None:
    """The newest stored validation of ``law_id`` on ``family`` (id, n_runs, stats), or None."""
    from sqlalchemy import select

    from ..store.models import LawValidationRecord
    with store.read() as s:
        row = s.scalars(select(LawValidationRecord)
                        .where(LawValidationRecord.law_id == law_id,
                               LawValidationRecord.family == family)
                        .order_by(LawValidationRecord.created_at.desc())).first()
        if row is None:
            return None
        return {"validation_id": row.validation_id, "n_runs": row.n_runs, "stats": row.stats,
                "code_version": row.code_version}


def list_validations(store, law_id: str | None = None) -> list[dict[str, Any]]:
    """Stored validations (newest first), optionally of one law."""
    from sqlalchemy import select

    from ..store.models import LawValidationRecord
    q = select(LawValidationRecord).order_by(LawValidationRecord.created_at.desc())
    if law_id is not None:
        q = q.where(LawValidationRecord.law_id == law_id)
    with store.read() as s:
        return [{"validation_id": r.validation_id, "law_id": r.law_id, "family": r.family,
                 "n_runs": r.n_runs, "code_version": r.code_version, "stats": r.stats,
                 "created_at": r.created_at} for r in s.scalars(q).all()]


def _dR_rms_at(stats: dict[str, Any], lam: float) -> tuple[float | None, bool]:
    """RMS difference of ΔΩ/Ω0 at ``lam`` from the validated λ (linear, 0 at λ = 1); beyond
    the last one in proportion to λ − 1. Returns (rms, extrapolated)."""
    pts = sorted((float(k), v["rms"]) for k, v in stats.get("dR", {}).items()
                 if v.get("n", 0) >= 2)
    if not pts:
        return None, False
    if lam <= pts[-1][0] + 1e-9:
        lx, ly = zip(*([(1.0, 0.0)] + pts))
        return float(np.interp(lam, lx, ly)), False
    last_lam, last = pts[-1]
    return last * (lam - 1.0) / (last_lam - 1.0), True


def model_error(validation: dict[str, Any], lam_max: float, values: dict[str, float | None],
                fit: dict[str, float | None], n_droplets: int) -> dict[str, dict[str, Any]]:
    """The record's ``errors`` of a network run from a stored validation.

    Args:
        validation: :func:`latest_validation` of the run's law and family.
        lam_max: the run's last stretch.
        values: the run's omega0 (ohm), dR_at_lambda_max and gauge_factor.
        fit: the law's own error propagated to each quantity (None: none), kept where larger.
        n_droplets: the run's droplets, recorded against the validated range.
    """
    st = validation["stats"]
    lo, hi = st.get("droplets", [None, None])
    common = {"validation_id": validation["validation_id"], "n_runs": validation["n_runs"],
              "validated_droplets": [lo, hi], "n_droplets": n_droplets,
              "inside_validated_droplets": (lo is not None and lo <= n_droplets <= hi)}
    out: dict[str, dict[str, Any]] = {}
    for q, part, rel in (("omega0", "omega0_rel", True), ("gauge_factor", "G", False),
                         ("dR_at_lambda_max", "dR", False)):
        v = values.get(q)
        if v is None or not math.isfinite(v):
            continue
        extrapolated = False
        if q == "dR_at_lambda_max":
            rms, extrapolated = _dR_rms_at(st, lam_max)
            m = st.get("dR", {}).get(f"{min(LAMS, key=lambda x: abs(x - lam_max)):g}", {})
        else:
            m = st.get(part, {})
            rms = m.get("rms") if m.get("n", 0) >= 2 else None
            if rms is not None and rel:
                rms *= abs(v)
        f = fit.get(q)
        if rms is None and f is None:
            continue
        use_fit = rms is None or (f is not None and f > rms)
        err = f if use_fit else rms
        scale = abs(v) if rel else 1.0
        out[q] = {"value": v, "error": err,
                  "method": "law_fit_propagation" if use_fit else "validated_discrepancy",
                  "order": None, "limit": None, "uncertainty": None, "nested": False,
                  "reason": ("RMS difference network − FEM over the validated runs" if not
                             use_fit else "the law's fit error, larger than the validated RMS"),
                  "bias": None if m.get("bias") is None else m["bias"] * scale,
                  "worst": None if m.get("worst") is None else m["worst"] * scale,
                  "extrapolated": extrapolated, **common}
    return out
