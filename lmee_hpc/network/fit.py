"""Link laws from stored calibration runs (``lmee network fit --job CAL``).

Input: the DONE runs of a calibration job (families ``pair`` and ``contact``, see
:mod:`lmee_hpc.geometry.pair`), each a curve Ω(λ) of one link or one contact. For a pair run
with parameters (k, θ, q = ratio) and rim ρ (``mesh.neck_fillet``):

* c₀ = Ω_FE(1)/Ω₀(k, q), the finite-element resistance at λ = 1 over the proxy of
  :mod:`.law` (its k-dependence is kept, averaged over θ, q and ρ: at λ = 1 the angle does not
  matter);
* f(λ) = Ω_FE(λ)/Ω_FE(1) at every load step.

Two candidate laws for f are fitted and compared on held-back runs:

* **table**: multilinear interpolation on the grid of calibrated (k, θ, q, ρ, λ) values (axes
  with one value are held fixed and recorded in ``fixed``); it needs the full grid;
* **form**: ln f = Σₘ (λ − 1)ᵐ·(a₀ₘ + a₁ₘk + (a₂ₘ + a₃ₘk)c + (a₄ₘ + a₅ₘk)c²), m = 1, 2,
  c = cos²θ (12 coefficients by linear least squares; smooth in k and θ, exact at λ = 1);
  with :data:`QUADRATIC_K` or more k values each bracket gains a k² term (18 coefficients).

Held-back runs (``hold_back``, default: every interior θ value at an odd position of the sorted
θ list) are left out of a first fit of each kind; the relative error |f_law/f_FE − 1| at them is
the *held-back error*. The kind with the smaller held-back RMS is then refitted to every run and
stored, with its *calibration error* (the same measure over all runs) and the held-back error
of the first fit, by λ (RMS and max over the runs). A table cannot be fitted without the held-
back grid values, so for it the held-back fit uses the remaining grid (coarser in θ) and the
stored law the full grid. Contact runs give c₀,c and a table f_c(h/r, λ) the same way.
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import SpecInvalid
from ..geometry.graph import link_resistance
from .law import AXES, LinkState, TableLaw, contact_proxy

__all__ = ["CalPoint", "FitReport", "calibration_points", "fit_law", "form_eval"]

_VARY = ("k", "theta", "ratio", "rho")
#: the fitted form is quadratic in k when the calibration has at least this many k values
QUADRATIC_K = 5


@dataclass(frozen=True)
class CalPoint:
    """One calibration run: its parameters, Ω_FE(1) (1/(σR)) and its f(λ) curve."""

    run_id: str
    family: str
    params: dict[str, float]
    omega0: float
    lam: tuple[float, ...]
    f: tuple[float, ...]


def calibration_points(store, jobs) -> tuple[list[str], list[CalPoint]]:
    """(job ids, the DONE pair/contact runs of ``jobs`` (names or ids) as :class:`CalPoint`)."""
    from sqlalchemy import select

    from ..store.models import CurvePoint, JobRun, Result, Run
    from ..store.queue import resolve_jobs
    jobs = [jobs] if isinstance(jobs, str) else list(jobs)
    with store.read() as s:
        ids = resolve_jobs(s, jobs)
        rows = s.execute(select(Run.run_id, Run.family, Run.scene, Result.omega0_dimless)
                         .join(JobRun, JobRun.run_id == Run.run_id)
                         .join(Result, Result.run_id == Run.run_id)
                         .where(JobRun.job_id.in_(ids), Run.state == "DONE")
                         .order_by(JobRun.job_id, JobRun.position)).all()
        seen = set()
        rows = [r for r in rows if not (r[0] in seen or seen.add(r[0]))]
        curves: dict[str, list[tuple[float, float]]] = {}
        for rid, lam, omega in s.execute(select(CurvePoint.run_id, CurvePoint.lam,
                                                CurvePoint.omega)
                                         .where(CurvePoint.run_id.in_([r[0] for r in rows]))
                                         .order_by(CurvePoint.run_id, CurvePoint.step)):
            curves.setdefault(rid, []).append((lam, omega))
    out = []
    for rid, fam, scene, omega0 in rows:
        if fam not in ("pair", "contact"):
            continue
        sc = json.loads(scene)
        g = sc["geometry"]
        rho = float(sc.get("mesh", {}).get("neck_fillet", 0.0))
        pts = [(lam, om) for lam, om in curves.get(rid, []) if lam > 1.0 + 1e-12]
        om1 = [om for lam, om in curves.get(rid, []) if abs(lam - 1.0) < 1e-12]
        if not pts or not om1:
            continue
        params = ({"k": g["k"], "theta": g["theta"], "ratio": g.get("ratio", 1.0), "rho": rho}
                  if fam == "pair" else {"h_over_r": g["h"], "rho": rho})
        out.append(CalPoint(rid, fam, params, float(omega0), tuple(p[0] for p in pts),
                            tuple(p[1] / om1[0] for p in pts)))
    return ids[0], out


def form_eval(coef, k, theta, lam) -> np.ndarray:
    """f of the fitted form (module docstring) for arrays k, θ (degrees) and a scalar λ
    (12 coefficients: linear in k; 18: quadratic in k)."""
    coef = np.asarray(coef, float)
    x = _form_basis(np.asarray(k, float), np.asarray(theta, float), quadratic=coef.size == 18)
    a = coef.reshape(2, x.shape[1])
    t = lam - 1.0
    return np.exp(t * (x @ a[0]) + t * t * (x @ a[1]))


def _form_basis(k, theta, quadratic: bool = False):
    c = np.cos(np.radians(theta)) ** 2
    powers = (np.ones_like(k), k, k * k) if quadratic else (np.ones_like(k), k)
    return np.column_stack([kp * cp for cp in (np.ones_like(c), c, c * c) for kp in powers])


def _fit_form(pts: list[CalPoint]) -> list[float]:
    # quadratic in k once the calibration has the k values to fix it (k from 0.3 to 1.9:
    # the link law is not linear in k over that range)
    quadratic = len({p.params["k"] for p in pts}) >= QUADRATIC_K
    rows, y = [], []
    for p in pts:
        b = _form_basis(np.array([p.params["k"]]), np.array([p.params["theta"]]),
                        quadratic)[0]
        for lam, f in zip(p.lam, p.f):
            t = lam - 1.0
            rows.append(np.concatenate([t * b, t * t * b]))
            y.append(math.log(f))
    coef, *_ = np.linalg.lstsq(np.asarray(rows), np.asarray(y), rcond=None)
    return coef.tolist()


def _grid(pts: list[CalPoint]) -> tuple[dict[str, list[float]], dict[str, float], np.ndarray]:
    """(varying axes incl. λ, fixed axes, values) of the full grid; SpecInvalid if incomplete."""
    vals = {a: sorted({p.params[a] for p in pts}) for a in _VARY}
    lam = sorted({round(v, 12) for p in pts for v in p.lam})
    axes = {a: v for a, v in vals.items() if len(v) > 1}
    fixed = {a: v[0] for a, v in vals.items() if len(v) == 1}
    if len(axes.get("theta", [])) < 2 or len(axes.get("k", [])) < 2:
        raise SpecInvalid("the calibration needs at least two values of k and of θ")
    axes["lam"] = lam
    shape = tuple(len(v) for v in axes.values())
    grid = np.full(shape, np.nan)
    for p in pts:
        idx = tuple(axes[a].index(p.params[a]) for a in axes if a != "lam")
        for lam_v, f in zip(p.lam, p.f):
            grid[idx + (lam.index(round(lam_v, 12)),)] = f
    if np.isnan(grid).any():
        raise SpecInvalid(f"the calibration grid is incomplete ({int(np.isnan(grid).sum())} of "
                          f"{grid.size} (k, θ, …, λ) values missing: runs not DONE?)")
    # keep the storage order of law.AXES
    order = [a for a in AXES if a in axes]
    perm = [list(axes).index(a) for a in order]
    return {a: axes[a] for a in order}, fixed, np.transpose(grid, perm)


def _law(kind, pts, contact, scale_k, scale):
    if kind == "form":
        rho = sorted({p.params["rho"] for p in pts})
        ratio = sorted({p.params["ratio"] for p in pts})
        if len(rho) > 1 or len(ratio) > 1:
            raise SpecInvalid("the fitted form has no ρ or radius-ratio terms; calibrate one "
                              "value of each, or use --kind table")
        return TableLaw(kind="form", axes={"k": sorted({p.params["k"] for p in pts}),
                                           "theta": sorted({p.params["theta"] for p in pts}),
                                           "lam": sorted({v for p in pts for v in p.lam})},
                        values=_fit_form(pts), fixed={"rho": rho[0], "ratio": ratio[0]},
                        scale_k=scale_k, scale=scale, contact=contact)
    axes, fixed, values = _grid(pts)
    return TableLaw(kind="table", axes=axes, values=values.tolist(), fixed=fixed,
                    scale_k=scale_k, scale=scale, contact=contact)


def _errors(law: TableLaw, pts: list[CalPoint]) -> dict[str, Any]:
    by_lam: dict[float, list[float]] = {}
    for p in pts:
        st = LinkState(omega0=np.ones(1), k=np.array([p.params["k"]]),
                       theta=np.array([p.params["theta"]]), ratio=np.array([p.params["ratio"]]))
        for lam, f in zip(p.lam, p.f):
            fl = float(law.link_factor(st, lam, p.params["rho"])[0])
            by_lam.setdefault(round(lam, 12), []).append(fl / f - 1.0)
    lams = sorted(by_lam)
    allv = np.concatenate([np.abs(by_lam[v]) for v in lams]) if lams else np.zeros(0)
    return {"n": len(pts), "lam": lams,
            "rms": [float(np.sqrt(np.mean(np.square(by_lam[v])))) for v in lams],
            "max": [float(np.max(np.abs(by_lam[v]))) for v in lams],
            "rms_all": float(np.sqrt(np.mean(allv ** 2))) if allv.size else None,
            "max_all": float(allv.max()) if allv.size else None}


def _default_hold_back(pts) -> dict[str, list[float]]:
    th = sorted({p.params["theta"] for p in pts})
    return {"theta": th[1:-1:2]} if len(th) >= 4 else {}


@dataclass
class FitReport:
    law: TableLaw
    job_id: list[str]
    candidates: dict[str, dict[str, Any]]   # kind → {"held_back": ..., "calibration": ...}
    hold_back: dict[str, list[float]]


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=Path(__file__).resolve().parent, timeout=5)
        return out.stdout.strip() or None
    except Exception:  # pragma: no cover - not a checkout
        return None


def fit_law(store, job, kind: str = "auto",
            hold_back: dict[str, list[float]] | None = None) -> FitReport:
    """Fit (and compare) link laws from calibration jobs (``job``: a name/id or a list; module
    docstring); nothing is stored here (:func:`lmee_hpc.network.store.save_law` does)."""
    job_id, pts = calibration_points(store, job)
    pairs = [p for p in pts if p.family == "pair"]
    contacts = [p for p in pts if p.family == "contact"]
    if len(pairs) < 4:
        raise SpecInvalid(f"job {job!r} has {len(pairs)} finished pair runs; a link law needs "
                          "at least two k and two θ values")
    ks = sorted({p.params["k"] for p in pairs})
    scale = []
    for k in ks:
        sel = [p for p in pairs if p.params["k"] == k]
        q = np.array([p.params["ratio"] for p in sel])
        ri, rj = np.ones(len(sel)), q
        d = k * 0.5 * (ri + rj)
        prox = link_resistance(d, ri, rj)  # 1/(σR), R = radius of droplet 0 = 1
        scale.append(float(np.mean(np.array([p.omega0 for p in sel]) / prox)))
    contact: dict[str, Any] = {}
    if contacts:
        hs = sorted({p.params["h_over_r"] for p in contacts})
        lam = sorted({round(v, 12) for p in contacts for v in p.lam})
        vals = np.full((len(hs), len(lam)), np.nan)
        for p in contacts:
            for lv, f in zip(p.lam, p.f):
                vals[hs.index(p.params["h_over_r"]), lam.index(round(lv, 12))] = f
        c0 = [p.omega0 / float(contact_proxy(p.params["h_over_r"], 1.0)) for p in contacts
              if p.params["h_over_r"] > 0]
        if len(hs) >= 2 and not np.isnan(vals).any():
            contact = {"h_over_r": hs, "lam": lam, "values": vals.tolist(),
                       "scale": float(np.mean(c0)) if c0 else 1.0}
    hold = _default_hold_back(pairs) if hold_back is None else hold_back
    held = [p for p in pairs if any(p.params.get(a) in v for a, v in hold.items())]
    train = [p for p in pairs if p not in held]
    kinds = ["table", "form"] if kind == "auto" else [kind]
    cands: dict[str, dict[str, Any]] = {}
    for kd in kinds:
        try:
            first = _law(kd, train, contact, ks, scale)
            cands[kd] = {"held_back": _errors(first, held) if held else {"n": 0}}
        except SpecInvalid as exc:
            cands[kd] = {"error": str(exc)}
    usable = [kd for kd in kinds if "error" not in cands[kd]]
    if not usable:
        raise SpecInvalid("; ".join(f"{kd}: {cands[kd]['error']}" for kd in kinds))
    best = min(usable, key=lambda kd: cands[kd]["held_back"].get("rms_all") or 0.0)
    law = _law(best, pairs, contact, ks, scale)
    cal = _errors(law, pairs)
    cands[best]["calibration"] = cal
    for kd in usable:
        if kd != best:
            cands[kd]["calibration"] = _errors(_law(kd, pairs, contact, ks, scale), pairs)
    law.errors = {"calibration": cal, "held_back": cands[best]["held_back"]}
    law.provenance = {"calibration_jobs": job_id, "code_version": __version__,
                      "git_commit": _git_commit(), "fitted_at": time.strftime(
                          "%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
                      "runs": len(pairs), "contact_runs": len(contacts),
                      "held_back": {a: list(v) for a, v in hold.items()},
                      "chosen_over": [kd for kd in usable if kd != best]}
    return FitReport(law=law, job_id=job_id, candidates=cands, hold_back=hold)
