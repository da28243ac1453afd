"""Rows for ``lmee query``: runs joined with their job membership and results, filtered in SQL.

Row keys (JSON output; also the ``--columns`` names): see :data:`ROW_KEYS`. ``params`` is the run's
family and swept parameters as one flat object; ``t_<stage>`` are the stage times in seconds.
``error_method`` says how ``error_estimate`` was obtained (:mod:`lmee_hpc.errorest`); a DONE run
without an estimate shows ``none`` (also in ``--where``). ``omega0_error``, ``dR_error`` and
``gauge_factor_error`` are the per-quantity estimates of the record (the method of each is in the
record's ``errors``), ``omega0_upper`` the dual upper bound of Ω0 (ohm) when it was asked for,
``cpu_time_s`` the run's CPU seconds summed over its ranks.
"""

from __future__ import annotations

import json
import math
from typing import Any, Iterable

from sqlalchemy import Float, String, Text, case, cast, func, select

from .engine import Store
from .models import CurvePoint, Job, JobRun, Result, Run
from .where import ColumnRef, WhereError, compile_where

#: Result columns (name → SQL column) available in rows and in --where.
RESULT_COLUMNS = {name: getattr(Result, name) for name in (
    "omega0", "omega0_dimless", "gauge_factor", "gamma", "gamma_path", "tortuosity", "n_necks",
    "n_droplets", "lambda_max", "dR_at_lambda_max", "secant_at_lambda_max", "error_estimate",
    "dofs", "cells", "h", "radius", "mu", "length", "ranks", "memory_peak_mb", "percolates",
    "wall_time_s")}
#: Error estimates of the three quantities and the dual bound of Ω0, read from the result's
#: record (``errors``, ``resistance_bounds``; lmee_hpc.errorest): NULL where there is none.
RECORD_COLUMNS = {
    "omega0_error": Result.record[("errors", "omega0", "error")].as_float(),
    "dR_error": Result.record[("errors", "dR_at_lambda_max", "error")].as_float(),
    "gauge_factor_error": Result.record[("errors", "gauge_factor", "error")].as_float(),
    "omega0_upper": Result.record[("resistance_bounds", "omega0", 1)].as_float(),
    "cpu_time_s": Result.record["cpu_time_s"].as_float(),
}
RESULT_COLUMNS.update(RECORD_COLUMNS)
RUN_COLUMNS = {"run_id": Run.run_id, "job_id": JobRun.job_id, "job": Job.name,
               "family": Run.family, "state": Run.state, "attempts": Run.attempts,
               "failure_class": Run.failure_class, "failure_message": Run.failure_message,
               "worker": Run.worker, "result_format": Run.result_format}
_STR_COLUMNS = {"run_id", "job_id", "job", "family", "state", "failure_class",
                "failure_message", "worker"}
#: How the error estimate was made; "none" for a DONE run without one (NULL in the table).
ERROR_METHOD = case((Run.state == "DONE", func.coalesce(Result.error_method, "none")),
                    else_=Result.error_method)

ROW_KEYS = (["run_id", "job_id", "job", "family", "params", "state", "attempts", "failure_class",
             "failure_message", "result_format"] + list(RESULT_COLUMNS)
            + ["error_method", "arrays_path"])

DEFAULT_TABLE_COLUMNS = ["run_id", "job", "family", "params", "state", "gauge_factor", "gamma",
                         "dR_at_lambda_max", "error_estimate", "error_method", "wall_time_s"]

#: Quantities of ``lmee query --stats``: G, γ_path, τ and ΔΩ/Ω0 at λ_max, plus Ω0.
STAT_COLUMNS_DEFAULT = ["gauge_factor", "gamma_path", "tortuosity", "dR_at_lambda_max", "omega0"]


def _resolver(param_keys: set[str]):
    def resolve(name: str) -> ColumnRef:
        if name in RESULT_COLUMNS:
            kind = "bool" if name == "percolates" else "num"
            return ColumnRef(RESULT_COLUMNS[name], kind)
        if name in RUN_COLUMNS:
            return ColumnRef(RUN_COLUMNS[name], "str" if name in _STR_COLUMNS else "num")
        if name == "error_method":
            return ColumnRef(ERROR_METHOD, "str")
        key = name[len("params."):] if name.startswith("params.") else name
        if key in param_keys or name.startswith("params."):
            def acc(kind: str, key=key):
                el = JobRun.params[key]
                return el.as_string() if kind == "str" else (
                    el.as_boolean() if kind == "bool" else el.as_float())
            return ColumnRef(json_accessor=acc)
        known = sorted([*RESULT_COLUMNS, "error_method"]) + sorted(RUN_COLUMNS)
        raise WhereError(f"--where: unknown name {name!r}. Columns: {', '.join(known)}; "
                         f"parameters: {', '.join(sorted(param_keys)) or '(none yet)'} "
                         f"(also as params.NAME)")
    return resolve


def param_keys(store: Store) -> set[str]:
    with store.read() as s:
        keys: set[str] = set()
        for ks in s.scalars(select(Job.param_keys)):
            keys.update(ks or [])
    return keys


def _filters(store: Store, session, jobs, families, states, where):
    from .queue import resolve_jobs

    conds = []
    if jobs:
        conds.append(JobRun.job_id.in_(resolve_jobs(session, jobs)))
    if families:
        conds.append(Run.family.in_(list(families)))
    if states:
        conds.append(Run.state.in_([s.upper() for s in states]))
    if where is not None:
        conds.append(compile_where(where, _resolver(param_keys(store))))
    return conds


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def query_rows(store: Store, jobs: Iterable[str] = (), families: Iterable[str] = (),
               states: Iterable[str] = (), where: str | None = None,
               limit: int | None = None, columns: list[str] | None = None,
               raw_json: bool = False) -> list[dict[str, Any]]:
    """Result rows (one per run and job it belongs to), in submission order.

    Args:
        store: the open database.
        jobs, families, states: filters (any of the given values).
        where: a filter in the grammar of :mod:`lmee_hpc.store.where`.
        limit: at most this many rows.
        columns: fetch only what these keys need (default: every key of :data:`ROW_KEYS`
            plus ``t_<stage>``); names that are not row keys are parameter names.
        raw_json: leave ``params`` as its JSON text (fast CSV output of large tables).

    Raises:
        WhereError: the ``where`` text is not in the filter grammar.
        NotFound: a job reference matches nothing.
    """
    want = None if columns is None else set(columns)
    fixed = {"run_id": Run.run_id, "job_id": JobRun.job_id, "job": Job.name,
             "family": Run.family, "state": Run.state}
    optional = {"attempts": Run.attempts, "failure_class": Run.failure_class,
                "failure_message": Run.failure_message, "result_format": Run.result_format,
                **RESULT_COLUMNS, "error_method": ERROR_METHOD, "arrays_path": Result.arrays_path}
    picked = {k: c for k, c in optional.items() if want is None or k in want}
    param_cols = set() if want is None else {c for c in want if c not in fixed and c not in
                                             optional and c != "params" and
                                             not c.startswith("t_")}
    need_params = want is None or "params" in want or bool(param_cols)
    need_timings = want is None or any(c.startswith("t_") for c in want)
    parse_params = need_params and (not raw_json or bool(param_cols))
    cols = [c.label(k) for k, c in fixed.items()] + [c.label(k) for k, c in picked.items()]
    if need_params:
        cols.append(cast(JobRun.params, Text).label("params"))
    if need_timings:
        cols.append(cast(Result.timings, Text).label("timings"))
    with store.read() as s:
        q = (select(*cols).select_from(JobRun).join(Run, Run.run_id == JobRun.run_id)
             .join(Job, Job.job_id == JobRun.job_id)
             .outerjoin(Result, Result.run_id == Run.run_id))
        for c in _filters(store, s, jobs, families, states, where):
            q = q.where(c)
        q = q.order_by(Job.created_at, JobRun.position)
        if limit:
            q = q.limit(limit)
        result = s.connection().execute(q)
        keys = list(result.keys())
        raw = result.fetchall()
    floats = [i for i, k in enumerate(keys) if k in RESULT_COLUMNS
              and k not in ("n_necks", "n_droplets", "dofs", "cells", "ranks", "percolates")]
    i_params = keys.index("params") if need_params else None
    i_timings = keys.index("timings") if need_timings else None
    loads = json.loads
    out = []
    for r in raw:
        if _INF in r or -_INF in r:  # JSON has no infinity: γ = ∞ is written "inf"
            r = [_finite(v) if isinstance(v, float) else v for v in r]
        d = dict(zip(keys, r))
        if i_params is not None:
            p = r[i_params]
            if isinstance(p, str):
                d["params"] = (loads(p) if p else {}) if parse_params else p
            else:
                d["params"] = p or {}
        if i_timings is not None:
            t = d.pop("timings")
            if t:
                for stage, v in (loads(t) if isinstance(t, str) else t).items():
                    d[f"t_{stage}"] = v
        out.append(d)
    return out


_INF = math.inf


def curve_rows(store: Store, jobs: Iterable[str] = (), families: Iterable[str] = (),
               states: Iterable[str] = (), where: str | None = None) -> list[dict[str, Any]]:
    """Curve points of the selected runs: run_id, job_id, params, step, lambda, dR (ΔΩ/Ω0),
    omega (ohm), stress (nominal, Pa), stress_dimless (P/μ), the run's error_estimate and
    error_method, and where the run asked for ``outputs.resistance_bounds`` the dual upper bound
    omega_upper (ohm; ``omega`` is the lower one) and the interval dR_low … dR_high of ΔΩ/Ω0
    (None otherwise)."""
    with store.read() as s:
        q = (select(JobRun.job_id, JobRun.params, CurvePoint.run_id, CurvePoint.step,
                    CurvePoint.lam, CurvePoint.dR, CurvePoint.omega, CurvePoint.stress,
                    CurvePoint.stress_dimless, Result.error_estimate, ERROR_METHOD)
             .select_from(JobRun).join(Run, Run.run_id == JobRun.run_id)
             .join(Job, Job.job_id == JobRun.job_id)
             .outerjoin(Result, Result.run_id == Run.run_id)
             .join(CurvePoint, CurvePoint.run_id == Run.run_id))
        for c in _filters(store, s, jobs, families, states, where):
            q = q.where(c)
        q = q.order_by(Job.created_at, JobRun.position, CurvePoint.step)
        rows = s.execute(q).all()
    bounds = _step_bounds(store, {r[2] for r in rows})
    out = []
    for r in rows:
        b = bounds.get(r[2], {})
        lo_hi = b.get(round(r[4], 12), {})
        out.append({"run_id": r[2], "job_id": r[0], "params": r[1], "step": r[3],
                    "lambda": r[4], "dR": _finite(r[5]), "omega": _finite(r[6]),
                    "stress": _finite(r[7]), "stress_dimless": _finite(r[8]),
                    "error_estimate": _finite(r[9]), "error_method": r[10],
                    "omega_upper": lo_hi.get("omega_upper"), "dR_low": lo_hi.get("dR_low"),
                    "dR_high": lo_hi.get("dR_high")})
    return out


def _step_bounds(store: Store, run_ids: set[str]) -> dict[str, dict[float, dict[str, float]]]:
    """Per run and λ, the dual bound of Ω and the interval of ΔΩ/Ω0 (record
    ``resistance_bounds``; only runs that asked for them)."""
    if not run_ids:
        return {}
    path = Result.record["resistance_bounds"]
    with store.read() as s:
        found = s.execute(select(Result.run_id, path).where(Result.run_id.in_(run_ids))).all()
    out: dict[str, dict[float, dict[str, float]]] = {}
    for rid, b in found:
        if isinstance(b, str):
            b = json.loads(b) if b and b != "null" else None
        if not isinstance(b, dict) or "omega0" not in b:
            continue
        per = {1.0: {"omega_upper": b["omega0"][1], "dR_low": 0.0, "dR_high": 0.0}}
        for st in b.get("steps", []):
            per[round(st["lambda"], 12)] = {"omega_upper": st["omega"][1],
                                            "dR_low": st["dR"][0], "dR_high": st["dR"][1]}
        out[rid] = per
    return out


# t_{0.975, ν} for the 95 % confidence interval of a mean from ν + 1 samples.
_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def t975(dof: int) -> float:
    """Student t quantile 0.975 for ``dof`` degrees of freedom (normal 1.960 beyond 120)."""
    if dof <= 0:
        return math.nan
    if dof <= len(_T975):
        return _T975[dof - 1]
    return 2.000 if dof <= 60 else (1.980 if dof <= 120 else 1.960)


#: z of the two-sided 95 % normal interval (Wilson interval of the percolation probability).
_Z95 = 1.959964


def wilson95(k: int, n: int) -> tuple[float | None, float | None]:
    """Wilson score 95 % interval of a binomial proportion k/n (None, None for n = 0).

    Unlike p ± 1.96·√(p(1−p)/n) it stays inside [0, 1] and is not empty at k = 0 or k = n,
    which matters for the few seeds of a small ensemble.
    """
    if n <= 0:
        return None, None
    p, z2 = k / n, _Z95 * _Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = _Z95 / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def _percolates(row: dict[str, Any]) -> bool:
    # NULL (deterministic families, or rows fetched without the column) counts as percolating:
    # only a random sample can fail to percolate, and then it says so.
    return row.get("percolates") is not False


def stats(rows: list[dict[str, Any]], columns: list[str] | None = None,
          group_ignore: Iterable[str] = ("seed",)) -> list[dict[str, Any]]:
    """Ensemble statistics per parameter point.

    A parameter point is a job, family and the run's params without ``seed`` (the ensemble
    axis). Per point:

    * ``runs``: rows of the point in any state; ``done``: DONE runs; ``percolating``: DONE runs
      with ``percolates`` true (NULL counts as true);
    * ``percolation_probability`` = percolating / done, with its Wilson 95 % interval
      ``percolation_ci95_low`` / ``_high`` (:func:`wilson95`). Runs not DONE (queued, failed, …)
      are in neither count, so an unfinished ensemble does not bias it;
    * for every column c, over the percolating DONE runs with a finite value (n of them):
      ``c_mean``, ``c_std`` (sample, n − 1), ``c_sem`` = std/√n, the 95 % interval of the mean
      ``c_ci95_low`` / ``_high`` = mean ∓ t₀.₉₇₅(n − 1)·sem (Student t: seeds are few), and
      ``c_count`` = n. std, sem and the interval need n ≥ 2 (None otherwise).

    A non-percolating sample therefore counts in the denominator of the percolation probability
    but not in the statistics of G, ΔΩ/Ω0, γ_path or τ, which do not exist for it (Ω = ∞).
    """
    columns = columns or STAT_COLUMNS_DEFAULT
    ignore = set(group_ignore)
    groups: dict[str, dict[str, Any]] = {}
    for r in rows:
        point = {k: v for k, v in (r.get("params") or {}).items() if k not in ignore}
        key = json.dumps([r["job_id"], r["family"], point], sort_keys=True, default=str)
        g = groups.setdefault(key, {"job": r["job"], "job_id": r["job_id"], "family": r["family"],
                                    "params": point, "runs": 0, "done": 0, "percolating": 0,
                                    "values": {c: [] for c in columns}})
        g["runs"] += 1
        if r["state"] != "DONE":
            continue
        g["done"] += 1
        if not _percolates(r):
            continue
        g["percolating"] += 1
        for c in columns:
            v = r.get(c)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                g["values"][c].append(float(v))
    out = []
    for g in groups.values():
        if not g["done"]:
            continue
        lo, hi = wilson95(g["percolating"], g["done"])
        row = {"job": g["job"], "job_id": g["job_id"], "family": g["family"], "params": g["params"],
               "runs": g["runs"], "done": g["done"], "percolating": g["percolating"],
               "percolation_probability": g["percolating"] / g["done"],
               "percolation_ci95_low": lo, "percolation_ci95_high": hi}
        for c, vals in g["values"].items():
            n = len(vals)
            mean = sum(vals) / n if n else None
            std = (math.sqrt(sum((v - mean) ** 2 for v in vals) / (n - 1)) if n > 1 else None)
            sem = std / math.sqrt(n) if std is not None else None
            half = t975(n - 1) * sem if sem is not None else None
            row.update({f"{c}_mean": mean, f"{c}_std": std, f"{c}_sem": sem,
                        f"{c}_ci95_low": mean - half if half is not None else None,
                        f"{c}_ci95_high": mean + half if half is not None else None,
                        f"{c}_count": n})
        out.append(row)
    return out


def stats_long(points: list[dict[str, Any]], columns: list[str]) -> list[dict[str, Any]]:
    """:func:`stats` rows as one row per (parameter point, quantity), for a readable table:
    job, family, params, quantity, n, mean, std, sem, ci95_low, ci95_high; the point's
    percolation probability is the quantity ``percolation`` (n = DONE runs, mean = p, the
    interval Wilson's)."""
    out = []
    for p in points:
        base = {"job": p["job"], "family": p["family"], "params": p["params"]}
        out.append({**base, "quantity": "percolation", "n": p["done"],
                    "mean": p["percolation_probability"], "std": None, "sem": None,
                    "ci95_low": p["percolation_ci95_low"],
                    "ci95_high": p["percolation_ci95_high"]})
        for c in columns:
            out.append({**base, "quantity": c, "n": p[f"{c}_count"], "mean": p[f"{c}_mean"],
                        "std": p[f"{c}_std"], "sem": p[f"{c}_sem"],
                        "ci95_low": p[f"{c}_ci95_low"], "ci95_high": p[f"{c}_ci95_high"]})
    return out


def known_columns() -> list[str]:
    return ROW_KEYS


__all__ = ["ROW_KEYS", "RESULT_COLUMNS", "RUN_COLUMNS", "curve_rows", "query_rows", "stats",
           "stats_long", "t975", "wilson95", "WhereError", "Float", "String"]
